# SPDX-License-Identifier: GPL-3.0-or-later
"""A gliding warp step on the paper's Table 1 case (SPEC F3/F4; no Blender needed).

The case of ``bench_core.py`` (284 strokes, 11,386 points, ~752 cells) as a
model: the rough drawing at frame 1, an end key at 13, the re-stroked, bent
and moved copy as the next key drawing.  ``transient.warp_lattice(glide=True)``
does per mouse move what one step here does:

1. ``LatticeWarp.drag_to`` — the interactive ARAP warp of the key lattice
   (warm-started, :data:`core.warp.INTERACTIVE_ITERATIONS` iterations);
2. ``Glide.__call__`` — the registration re-run from that lattice
   (plastic start: a rigid ICP from there, then the defaults: 3 push
   rounds, N_r = 10);
3. ``WarpPreview`` — the strokes carried to the next key and three
   inbetweens (one ARAP solve and one product each), what the tool draws.

The mouse sweeps from a lattice point to where the destination moved it, in
60 moves; each move is timed in CPU time (``time.process_time``, the
compute; other work on a shared machine lengthens the wall clock, printed
too).  Prints the median and p95 per part and for the whole step against
the 33 ms budget (30 steps per second), with the machine, the bpy version
when bpy imports, and the date.  Run pinned to one core::

    taskset -c 1 python bench/bench_glide.py [--quick]
"""

import os
import platform
import sys
import time

import numpy as np
import scipy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))
import devpkg  # noqa: E402

devpkg.load()
import drawings  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402
from transient_embeddings.core.warp import LatticeWarp, WarpPreview  # noqa: E402

BUDGET_MS = 33.0


def machine():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    try:
        import bpy
        blender = f"bpy {bpy.app.version_string}"
    except ImportError:
        blender = "no bpy"
    pinned = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = ", load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()) if hasattr(os, "getloadavg") else ""
    return (f"{cpu}, {os.cpu_count()} cores ({pinned} usable); Python {platform.python_version()}, "
            f"{blender}, numpy {np.__version__}, scipy {scipy.__version__}{load}")


def case():
    """(model, destination Strokes) of the Table 1 case (bench_core.case(1))."""
    src = drawings.table1_drawing(seed=1)
    dst0 = drawings.rough_fish(seed=2, strokes_per_part=(120, 60, 24, 40, 40), spacing=0.03,
                               bend=0.12, angle=0.15, offset=(0.08, 0.05))
    dst = drawings.restroke(dst0, seed=3)
    model = LayerAnimation.from_key_drawings({1: src}, end_frame=13, cell_size=drawings.TABLE1_CELL)
    return model, dst


def main():
    quick = "--quick" in sys.argv
    n_moves = 20 if quick else 60
    model, dst = case()
    e = model.embeddings[0]
    glide = model.glide(e.id, 1, dst)
    preview = WarpPreview(model, e.id, 0)
    warp = LatticeWarp(e.lattice, e.keys[1].V)
    start = e.lattice.corners.mean(axis=0)
    assert warp.begin_drag(start)
    path = [start + (i + 1) / n_moves * np.array([0.08, 0.05]) for i in range(n_moves)]
    parts = {"drag_to": [], "glide": [], "preview": [], "step": [], "wall": []}
    clock = time.process_time       # compute: other work on a shared machine adds wall time only
    for p in path:
        w0, t0 = time.perf_counter(), clock()
        V = warp.drag_to(p)
        t1 = clock()
        reg = glide(V)
        t2 = clock()
        preview.key_lines(reg.V)
        preview.inbetween_lines(reg.V)
        t3, w3 = clock(), time.perf_counter()
        parts["drag_to"].append(t1 - t0)
        parts["glide"].append(t2 - t1)
        parts["preview"].append(t3 - t2)
        parts["step"].append(t3 - t0)
        parts["wall"].append(w3 - w0)
    print(f"machine: {machine()}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"Table 1 case: {e.keys[0].strokes.n_strokes} strokes, {e.keys[0].strokes.n_points} points, "
          f"{e.lattice.n_cells} cells ({e.lattice.n_corners} corners); {n_moves} mouse moves of one "
          f"gliding drag, {len(preview.frames)} inbetweens drawn\n")
    print(f"{'part of a gliding step (CPU)':28s} {'median ms':>10s} {'p95 ms':>8s}")
    for name, label in (("drag_to", "ARAP warp (drag_to)"), ("glide", "registration (Glide)"),
                        ("preview", "carried strokes + inbetweens"), ("step", "whole step"),
                        ("wall", "whole step, wall clock")):
        ms = 1e3 * np.asarray(parts[name])
        print(f"{label:28s} {np.median(ms):10.2f} {np.percentile(ms, 95):8.2f}")
    step = 1e3 * np.asarray(parts["step"])
    print(f"\nbudget {BUDGET_MS:g} ms of compute per step (30 per second): "
          f"{'met' if np.percentile(step, 95) <= BUDGET_MS else 'NOT met'} at p95")
    print(f"mean distance after the drag: {reg.mean_distance:.4f} (cell {e.lattice.cell_size:g})")


if __name__ == "__main__":
    main()
