# SPDX-License-Identifier: GPL-3.0-or-later
"""A frame change taken apart: our handler, Blender's evaluation, the interface (issue 27; headless bpy).

A later frame of the live preview (every cache built) costs three things,
told apart by marker handlers installed around the extension's own
(``frame_change_pre`` first and last, ``frame_change_post`` first):

- the frame handler (``frame_change_pre``): evaluate the frame, write the
  values that changed into the live drawing (:mod:`grease_pencil.runtime`);
- Blender's evaluation after it (between ``frame_change_pre`` and
  ``frame_change_post``): the written data-block is re-evaluated, its copy
  for evaluation made again (every ID property included);
- the interface (``frame_change_post``): the embedding list's refresh.

Then what Blender's evaluation costs by what was written, our handlers
removed and a small handler writing instead: nothing, a bare
``update_tag``, the radii (``foreach_set``), positions and radii; and the
same with the stored property taken off the data-block (what its copy for
evaluation costs). Cases: ``table1`` (the Table 1 keys animated and
registered, frames 2..10) and ``long`` (``--keys`` keys of
:func:`bench_first_result.long_scene`, every interval registered, frames in
the middle). Medians in ms; the machine, versions, load and commit printed.

    .venv/py3.13-bpy5.3.0/bin/python bench/bench_frame_update.py [--cases table1,long] [--keys 128]
        [--runs 5] [--clock process|wall]
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_first_result as F  # noqa: E402  (loads the package, imports bpy)

import bpy  # noqa: E402
import drawings as D  # noqa: E402

from transient_embeddings.grease_pencil import handlers, store  # noqa: E402

clock = time.process_time


def table1_scene():
    a, b = F.case_keys("table1")
    obj = F.B.fresh_scene(a, b, F.KEY_A, F.KEY_B)
    bpy.ops.transient.animate_layer(cell_size=D.TABLE1_CELL)
    bpy.ops.transient.register()
    return obj, list(range(F.FIRST, F.LAST + 1))


def long_scene(n_keys):
    obj = F.long_scene(n_keys)
    scene = bpy.context.scene
    bpy.ops.transient.animate_layer()
    for i in range(n_keys - 1):
        scene.frame_set(1 + 10 * i)
        bpy.ops.transient.register()
    mid = 1 + 10 * (n_keys // 2 - 1)
    return obj, list(range(mid + 1, mid + 10))


def split(frames, runs):
    """{part: median ms} of frame changes through ``frames`` (after one pass)."""
    marks = {}
    hooks = [(bpy.app.handlers.frame_change_pre, "pre", False),
             (bpy.app.handlers.frame_change_post, "post", True)]
    installed = []
    for lst, name, first in hooks:
        def mark(*_args, _name=name):
            marks[_name] = clock()
        mark.__name__ = f"bench_mark_{name}"
        lst.insert(0, mark) if first else lst.append(mark)
        installed.append((lst, mark))
    scene = bpy.context.scene
    for f in frames:
        scene.frame_set(f)
    rows = {"our frame handler": [], "Blender's evaluation": [], "interface (embedding list)": [],
            "frame change (frame_set)": []}
    try:
        for _ in range(runs):
            for f in frames:
                t0 = clock()
                scene.frame_set(f)
                t1 = clock()
                rows["our frame handler"].append(marks["pre"] - t0)
                rows["Blender's evaluation"].append(marks["post"] - marks["pre"])
                rows["interface (embedding list)"].append(t1 - marks["post"])
                rows["frame change (frame_set)"].append(t1 - t0)
    finally:
        for lst, mark in installed:
            lst.remove(mark)
    return {k: 1e3 * float(np.median(v)) for k, v in rows.items()}


def evaluation_costs(obj, frames, runs):
    """{what is written in frame_change_pre: median ms of frame_set} with our handlers off."""
    handlers.unregister()
    out_layer = next(layer for layer in obj.data.layers if layer.name.endswith("(inbetweens)"))
    drawing = out_layer.frames[0].drawing
    n = drawing.attributes.domain_size("POINT")
    pos = np.empty(3 * n, np.float32)
    rad = np.empty(n, np.float32)
    drawing.attributes["position"].data.foreach_get("vector", pos)
    drawing.attributes["radius"].data.foreach_get("value", rad)

    def radii(*_args):
        drawing.attributes["radius"].data.foreach_set("value", rad)

    def both(*_args):
        drawing.attributes["position"].data.foreach_set("vector", pos)
        drawing.tag_positions_changed()
        radii()
    writers = {"nothing written": lambda *_a: None, "update_tag only": lambda *_a: obj.data.update_tag(),
               "radii written": radii, "positions and radii written": both}
    scene = bpy.context.scene
    out = {}
    for label in ("with the stored property", "without it"):
        if label == "without it":
            del obj.data[store.PROP]
        for name, fn in writers.items():
            if label == "without it" and name == "nothing written":
                continue
            bpy.app.handlers.frame_change_pre.append(fn)
            ts = []
            for _ in range(runs):
                for f in frames:
                    t0 = clock()
                    scene.frame_set(f)
                    ts.append(clock() - t0)
            bpy.app.handlers.frame_change_pre.remove(fn)
            out[f"{name}, {label}"] = 1e3 * float(np.median(ts))
    handlers.register()
    return out


def main(argv=None):
    global clock
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="table1,long")
    p.add_argument("--keys", type=int, default=128, help="key count of the long case")
    p.add_argument("--runs", type=int, default=5, help="passes over the frames")
    p.add_argument("--clock", choices=("wall", "process"), default="process")
    args = p.parse_args(argv)
    clock = time.process_time if args.clock == "process" else time.perf_counter
    F.B.package.register()
    print(f"# bench_frame_update: commit {F.commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"machine: {F.B.machine()}")
    print(f"medians of {args.runs} passes over 9 frames, {args.clock} clock, ms")
    for name in args.cases.split(","):
        obj, frames = table1_scene() if name == "table1" else long_scene(args.keys)
        label = "Table 1" if name == "table1" else f"long, {args.keys} keys"
        print(f"\n## {label}: frames {frames[0]}..{frames[-1]}")
        for k, v in {**split(frames, args.runs), **evaluation_costs(obj, frames, args.runs)}.items():
            print(f"| {k:<54} | {v:8.3f} |")
        print(f"load average after: {'{:.2f} {:.2f} {:.2f}'.format(*os.getloadavg())}")


if __name__ == "__main__":
    main()
