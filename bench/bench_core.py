# SPDX-License-Identifier: GPL-3.0-or-later
"""Engine benchmark on the paper's Table 1 case (no Blender needed).

A rough drawing of 284 strokes (11,386 points) in a lattice of ~753 cells,
N_r = 10, registered onto a re-stroked, bent and moved copy; then ARAP
interpolation (factorization, per-frame evaluation) and one frame of the
animation model.  Prints medians next to the paper's figures (single-threaded
C++, i7-4790K) and SPEC §5's targets, then how each cost grows when strokes
and cells grow 10x and 100x.

    python bench/bench_core.py [--quick]
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools"))
import drawings  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402
from transient_embeddings.core.arap import ARAPFactor, ARAPInterpolation  # noqa: E402
from transient_embeddings.core.lattice import Lattice  # noqa: E402
from transient_embeddings.core.registration import register  # noqa: E402
from transient_embeddings.core.strokes import Strokes  # noqa: E402


def median_ms(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def tiled(strokes, n):
    """n copies of a drawing side by side (n strokes and cells for n copies)."""
    if n == 1:
        return strokes
    cols = int(np.ceil(np.sqrt(n)))
    w = strokes.bounds()
    step = (w[1] - w[0]) * 1.15
    parts = [strokes.with_points(strokes.points + step * [i % cols, i // cols]) for i in range(n)]
    return Strokes.concatenate(parts)


def case(scale):
    src = tiled(drawings.table1_drawing(seed=1), scale)
    dst0 = drawings.rough_fish(seed=2, strokes_per_part=(120, 60, 24, 40, 40), spacing=0.03,
                               bend=0.12, angle=0.15, offset=(0.08, 0.05))
    dst = tiled(drawings.restroke(dst0, seed=3), scale)
    lat = Lattice.from_strokes(src, drawings.TABLE1_CELL)
    return src, dst, lat


def measure(scale, repeat):
    src, dst, lat = case(scale)
    out = {"strokes": src.n_strokes, "points": src.n_points, "cells": lat.n_cells,
           "corners": lat.n_corners}
    # registration, default settings (N_r = 10 per round; three push rounds on
    # 4 points per cell) and the paper's setting (one push on every point)
    regs = [register(lat, src.points, dst.points, n_regularize=10) for _ in range(repeat)]
    out["push"] = 1e3 * np.median([r.timings["push"] for r in regs])
    out["regularize"] = 1e3 * np.median([r.timings["regularize"] for r in regs])
    out["registration"] = 1e3 * np.median([r.timings["total"] for r in regs])
    paper = [register(lat, src.points, dst.points, n_regularize=10, n_push=1,
                      max_points_per_cell=None) for _ in range(repeat)]
    out["paper_push"] = 1e3 * np.median([r.timings["push"] for r in paper])
    out["paper_regularize"] = 1e3 * np.median([r.timings["regularize"] for r in paper])
    out["paper_registration"] = 1e3 * np.median([r.timings["total"] for r in paper])
    out["prealign"] = median_ms(lambda: register(lat, src.points, dst.points, prealign="RIGID"),
                                repeat) - out["registration"]
    out["prealign_auto"] = median_ms(lambda: register(lat, src.points, dst.points, prealign="AUTO"),
                                     repeat) - out["registration"]
    # what pose-to-pose runs (LayerAnimation.register: both drawings resampled
    # at h/2, prealign='AUTO' by default)
    h = drawings.TABLE1_CELL
    src_h, dst_h = src.resampled_points(h / 2), dst.resampled_points(h / 2)
    for mode in ("RIGID", "AUTO"):
        out[f"pose_{mode}"] = median_ms(lambda: register(lat, src_h, dst_h, prealign=mode), repeat)
    # the Register operator's engine call (LayerAnimation.register: the drawings'
    # roughness is measured only when a pre-alignment candidate turns less than the best)
    keys = LayerAnimation.from_key_drawings({0: src, 10: dst}, end_frame=20, cell_size=h)
    first = keys.embeddings_starting(0)[0][0].id
    out["pose_model"] = median_ms(lambda: keys.copy().register(first, 0, dst), repeat)
    V1 = regs[0].V
    # factorization: the ARAP system of this topology, default constraint
    interp = ARAPInterpolation(lat.triangles, lat.corners, V1, V_rest=lat.corners)
    out["factorization"] = median_ms(
        lambda: ARAPFactor(lat.triangles, interp.weights, None, n_corners=lat.n_corners), repeat)
    # per-key set-up (angles, interpolation nodes) and per-frame evaluation
    out["set_keys"] = median_ms(lambda: (interp.set_keys(lat.corners, V1), interp(0.5)), repeat)
    ts = np.linspace(0.05, 0.95, 10)
    out["solve10"] = median_ms(lambda: [interp(t) for t in ts], 5 * repeat)
    out["direct10"] = median_ms(lambda: [interp.solve(t) for t in ts], repeat)
    # one frame of the animation model (evaluate: spacing, solve, carry, cross-fade)
    model = LayerAnimation.from_key_drawings({0: src, 10: dst}, end_frame=20,
                                             cell_size=drawings.TABLE1_CELL)
    eid = model.embeddings_starting(0)[0][0].id
    model.set_key_lattice(eid, 10, V1)
    model.set_key_strokes(eid, 10, dst)
    model.evaluate(3)  # builds caches once
    frames = [1 + (i % 9) for i in range(20 * repeat)]
    it = iter(frames)
    out["evaluate"] = median_ms(lambda: model.evaluate(next(it)), len(frames))
    out["carry_points"] = model.evaluate(5).n_points
    return out


def main():
    quick = "--quick" in sys.argv
    repeat = 5 if quick else 21
    base = measure(1, repeat)
    print(f"Table 1 case: {base['strokes']} strokes, {base['points']} points, "
          f"{base['cells']} cells ({base['corners']} corners), N_r = 10; medians of {repeat} runs\n")
    rows = [
        ("push phase (paper: 1 push, all points)", "paper_push", 8.41, None),
        ("regularize phase (paper setting)", "paper_regularize", 1.81, None),
        ("registration total (paper setting)", "paper_registration", 10.22, 10.0),
        ("push, default (3 rounds, 4 pts/cell)", "push", None, None),
        ("regularize, default (3 x 10)", "regularize", None, None),
        ("registration total, default", "registration", 10.22, 10.0),
        ("  + RIGID pre-alignment", "prealign", None, None),
        ("  + AUTO pre-alignment", "prealign_auto", None, None),
        ("pose-to-pose call, RIGID (h/2 points)", "pose_RIGID", None, None),
        ("pose-to-pose call, AUTO (the default)", "pose_AUTO", None, None),
        ("LayerAnimation.register (operator)", "pose_model", None, None),
        ("factorization", "factorization", 5.55, 5.5),
        ("solve, 10 frames", "solve10", 0.90, 0.9),
        ("  (direct sparse solve, 10 frames)", "direct10", 0.90, None),
        ("new keys: angles + nodes", "set_keys", None, None),
        ("model.evaluate, one frame", "evaluate", None, 0.5),
    ]
    print(f"{'step':36s} {'ms (here)':>10s} {'paper ms':>9s} {'target ms':>10s}")
    for label, key, paper, target in rows:
        p = f"{paper:.2f}" if paper is not None else "-"
        t = f"<= {target:g}" if target is not None else "-"
        print(f"{label:36s} {base[key]:10.3f} {p:>9s} {t:>10s}")
    print(f"\n(one frame carries {base['carry_points']} points; solve per frame = "
          f"{base['solve10'] / 10:.4f} ms, target <= 0.09 ms)")
    if quick:
        return
    print("\nGrowth with 10x and 100x strokes and cells (ratio to the Table 1 case):")
    keys = ["push", "regularize", "registration", "factorization", "solve10", "evaluate"]
    print(f"{'scale':>6s} {'strokes':>8s} {'cells':>7s} " + " ".join(f"{k:>13s}" for k in keys))
    print(f"{1:6d} {base['strokes']:8d} {base['cells']:7d} " +
          " ".join(f"{base[k]:10.2f} ms" for k in keys))
    for scale in (10, 100):
        m = measure(scale, 3)
        print(f"{scale:6d} {m['strokes']:8d} {m['cells']:7d} " +
              " ".join(f"{m[k]:7.1f} ({m[k] / base[k]:4.0f}x)" for k in keys))


if __name__ == "__main__":
    main()
