# SPDX-License-Identifier: GPL-3.0-or-later
"""The first showing of inbetweens 2-10, frame by frame: the first bake and the first scrub (issue 27; headless bpy).

On fresh files of the Table 1 case (:func:`bench_first_result.case_keys`,
keys at 1 and 11) after Animate Layer and Register: the first bake of
2..10 (``bake.bake``, timed per frame through its ``progress`` callback;
the first entry holds what the bake does before its first frame) and, on
another fresh file, the first scrub (``scene.frame_set`` 2..10) then a
second pass (a later frame). Each is split by step (the engine's
evaluation, the writes, the checksums; the frame handler, the interface's
refresh, the rest of ``frame_set`` being Blender's evaluation), medians of
``--runs`` runs after one warm-up, in ms. Prints the machine, versions, load
and commit: compare two trees by running this in each.

    .venv/py3.13-bpy5.3.0/bin/python bench/bench_first_showing.py [--runs 9] [--clock wall|process]
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_first_result as F  # noqa: E402  (loads the package, imports bpy)
from timing import Timed  # noqa: E402

import bpy  # noqa: E402
import drawings as D  # noqa: E402

from transient_embeddings.core import evaluation  # noqa: E402
from transient_embeddings.grease_pencil import bake as gp_bake  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io, runtime  # noqa: E402
from transient_embeddings.ui import embedding_list  # noqa: E402

FIRST, LAST = F.FIRST, F.LAST


def animated_scene(a, b):
    obj = F.B.fresh_scene(a, b, F.KEY_A, F.KEY_B)
    assert bpy.ops.transient.animate_layer(cell_size=D.TABLE1_CELL) == {'FINISHED'}
    assert bpy.ops.transient.register() == {'FINISHED'}
    return obj


def run(runs, clock):
    a, b = F.case_keys("table1")
    n = LAST - FIRST + 1
    parts = ((evaluation.Evaluation, "evaluate"), (drawing_io, "write_drawing"),
             (drawing_io, "drawing_checksum"), (runtime, "update_scene"), (embedding_list, "refresh"))
    rows = {}

    def add(k, v):
        rows.setdefault(k, []).append(1e3 * v)
    for r in range(runs + 1):
        keep = r > 0
        obj = animated_scene(a, b)
        marks = [clock()]
        with Timed(*parts, clock=clock) as T:
            assert gp_bake.bake(obj, F.LAYER, FIRST, LAST, progress=lambda i, m: marks.append(clock())) == n
        if keep:
            per = np.diff(marks)
            add("bake: before its first frame and the first frame", per[0])
            add("bake: each later frame (mean of 8)", per[1:].mean())
            add("bake: whole", marks[-1] - marks[0])
            add("bake: evaluate, first frame", T.times["evaluate"][0])
            add("bake: evaluate, a later frame (mean)", np.mean(T.times["evaluate"][1:]))
            add("bake: writes (all frames)", sum(T.times["write_drawing"]))
            add("bake: checksums (all frames)", sum(T.times["drawing_checksum"]))
        obj = animated_scene(a, b)
        scene = bpy.context.scene
        times = []
        with Timed(*parts, clock=clock) as T:
            for _ in range(2):
                for f in range(FIRST, LAST + 1):
                    t0 = clock()
                    scene.frame_set(f)
                    times.append(clock() - t0)
        if keep:
            handler, ui = T.times["update_scene"], T.times["refresh"]
            add("scrub: first frame", times[0])
            add("scrub: each later frame of the first pass (mean of 8)", np.mean(times[1:n]))
            add("scrub: whole first pass", sum(times[:n]))
            add("scrub: a frame of the second pass (median)", np.median(times[n:]))
            add("  of which the frame handler", np.median(handler[n:]))
            add("  of which the embedding list", np.median(ui[n:]))
            add("  of which Blender (the rest)", np.median(np.array(times[n:]) - handler[n:] - ui[n:]))
    return {k: float(np.median(v)) for k, v in rows.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--clock", choices=("wall", "process"), default="wall")
    args = ap.parse_args()
    clock = time.perf_counter if args.clock == "wall" else time.process_time
    F.B.package.register()
    print(f"# bench_first_showing: commit {F.commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"machine: {F.B.machine()}; clock {args.clock}; medians of {args.runs}")
    med = run(args.runs, clock)
    width = max(len(k) for k in med) + 2
    for k, v in med.items():
        print(f"| {k:<{width}} | {v:8.3f} |")
    n = LAST - FIRST + 1
    print(f"first scrub per frame / first bake per frame: "
          f"{med['scrub: whole first pass'] / med['bake: whole']:.3f} ({n} frames each)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
