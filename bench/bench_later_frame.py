# SPDX-License-Identifier: GPL-3.0-or-later
"""A later frame on the Table 1 case, many times: ``scene.frame_set`` over the
inbetweens 2..10 once every cache is built (animate, register, one scrub),
repeated ``--loops`` times; prints the median per frame (wall clock and the
thread's CPU time, less sensitive to a shared machine) and the load.

Meant for a sampling profiler (nothing here times the extension's inner calls)::

    python bench/bench_later_frame.py --loops 300
    py-spy record -r 400 -f raw -o out.txt -- python bench/bench_later_frame.py --loops 400
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", type=int, default=100)
    args = parser.parse_args()
    sys.argv = sys.argv[:1]
    import bench_first_result as F   # noqa: E402  (loads the package, imports bpy)
    import bpy
    import drawings as D
    F.B.package.register()
    a, b = F.case_keys("table1")
    F.B.fresh_scene(a, b, 1, 11)
    assert bpy.ops.transient.animate_layer(cell_size=D.TABLE1_CELL) == {'FINISHED'}
    assert bpy.ops.transient.register() == {'FINISHED'}
    scene = bpy.context.scene
    for f in range(2, 11):
        scene.frame_set(f)
    wall, cpu = [], []
    for _ in range(args.loops):
        for f in range(2, 11):
            t0, c0 = time.perf_counter(), time.thread_time()
            scene.frame_set(f)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
    print(f"a later frame, median of {len(wall)}: wall {1e3 * np.median(wall):.3f} ms, "
          f"thread CPU {1e3 * np.median(cpu):.3f} ms; load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
