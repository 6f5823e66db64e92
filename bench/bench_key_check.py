# SPDX-License-Identifier: GPL-3.0-or-later
"""The live key check on long timelines (issue 27): what every stroke or selection costs.

One layer of 8 / 32 / 128 keys (``bench_first_result.long_scene``: 10 frames
apart, every interval registered), the scene inside the middle interval.
Prints medians in ms (CPU time of this process, ``time.process_time``):

- the idle update the depsgraph handler runs after a stroke or selection,
  split: retime (``retime_moved_keys``), key types (``follow_key_types``), key
  drawings (``follow_key_drawings``: every key drawing compared with the
  shape last seen equal), and the key drawings read from the depsgraph's
  copy of the data-block (``follow_key_drawings(obj, depsgraph=...)``, what
  the handler does when it passes its depsgraph);
- the first idle update after an edit (Set Spacing: a new embeddings tuple);
- an edit's key hashes (``sync.synced_fields``; with ``unchanged=True``, the
  records of the live check taken without reading the drawings);

and the undo memory one undo step costs after a key check, in MB (resident
memory growth per ``ed.undo_push``; reading an original drawing's arrays
through RNA un-shares them from the undo step, which then stores them again).

    .venv/py3.13-bpy5.3.0/bin/python bench/bench_key_check.py [--keys 8,32,128] [--runs 15]
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
_argv, sys.argv = sys.argv, sys.argv[:1]
sys.path.insert(0, HERE)
import bench_first_result as F  # noqa: E402  (loads the checkout and Blender)
from timing import undo_step_mb  # noqa: E402
sys.argv = _argv

import bpy  # noqa: E402

from transient_embeddings.grease_pencil import animated, live_keys, sync  # noqa: E402

clock = time.process_time


def median_ms(fn, runs, setup=None):
    fn()
    ts = []
    for _ in range(runs):
        if setup is not None:
            setup()
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return 1e3 * float(np.median(ts))


def undo_mb(fn, steps=6):
    """Resident memory growth per undo step when ``fn`` runs before each push."""
    return undo_step_mb(fn, steps)


def registered_scene(n_keys):
    """``bench_first_result.long_scene(n_keys)`` animated, every interval registered,
    the scene inside the middle interval; returns the object."""
    obj = F.long_scene(n_keys)
    scene = bpy.context.scene
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    for i in range(n_keys - 1):
        scene.frame_set(1 + 10 * i)
        assert bpy.ops.transient.register() == {'FINISHED'}
    scene.frame_set(1 + 10 * (n_keys // 2 - 1) + 3)
    return obj


def case(n_keys, runs):
    obj = registered_scene(n_keys)
    out = {}
    out["retime"] = median_ms(lambda: live_keys.retime_moved_keys(obj), runs)
    out["key types"] = median_ms(lambda: live_keys.follow_key_types(obj), runs)
    out["key drawings"] = median_ms(lambda: live_keys.follow_key_drawings(obj), runs)

    def idle():
        live_keys.retime_moved_keys(obj)
        live_keys.follow_key_types(obj)
        live_keys.follow_key_drawings(obj)
    out["idle update"] = median_ms(idle, runs)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    out["key drawings (depsgraph copy)"] = median_ms(lambda: live_keys.follow_key_drawings(obj, depsgraph=depsgraph),
                                                     runs)
    presets = iter(["EASE_IN", "EASE_OUT"] * (runs + 4))
    out["first idle after Set Spacing"] = median_ms(
        idle, max(3, runs // 3), setup=lambda: bpy.ops.transient.set_spacing(preset=next(presets)))
    layer = animated.layers_of(obj)[0]
    out["synced_fields (an edit's key hashes)"] = median_ms(lambda: sync.synced_fields(layer.source, layer.model()),
                                                            runs)
    out["synced_fields(unchanged=True)"] = median_ms(
        lambda: sync.synced_fields(layer.source, layer.model(), unchanged=True), runs)
    out["undo MB/step: nothing"] = undo_mb(lambda: None)
    out["undo MB/step: key check (originals)"] = undo_mb(lambda: live_keys.follow_key_drawings(obj))
    out["undo MB/step: key check (depsgraph copy)"] = undo_mb(
        lambda: live_keys.follow_key_drawings(obj, depsgraph=bpy.context.evaluated_depsgraph_get()))
    out["undo MB/step: synced_fields"] = undo_mb(lambda: sync.synced_fields(layer.source, layer.model()))
    out["undo MB/step: synced_fields(unchanged=True)"] = undo_mb(
        lambda: sync.synced_fields(layer.source, layer.model(), unchanged=True))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--keys", default="8,32,128")
    p.add_argument("--runs", type=int, default=15)
    args = p.parse_args()
    keys = [int(k) for k in args.keys.split(",")]
    F.B.package.register()
    rows = {n: case(n, args.runs) for n in keys}
    print(f"Blender {bpy.app.version_string}, numpy {np.__version__}, {os.cpu_count()} cores, "
          f"load {' '.join(f'{x:.2f}' for x in os.getloadavg())}, process clock, medians of {args.runs}")
    names = list(rows[keys[0]])
    print("| measure | " + " | ".join(f"{n} keys" for n in keys) + " |")
    print("|---|" + "---:|" * len(keys))
    for name in names:
        print(f"| {name} | " + " | ".join(f"{rows[n][name]:.2f}" for n in keys) + " |")


if __name__ == "__main__":
    main()
