# SPDX-License-Identifier: GPL-3.0-or-later
"""Register on the paper's Table 1 case, as the operator runs it (no Blender needed).

``LayerAnimation.register`` (the Register operator's engine call: both
drawings resampled at h/2, pre-alignment AUTO, the no-spin rule of SPEC F4)
of the rough 284-stroke drawing onto the re-stroked, bent and moved copy of
``bench_core.py``; prints the median CPU time (``time.process_time``) of
``RUNS`` calls.  ``ROOT`` is the checkout to time (default this one), so two
versions are compared by alternating runs, pinned to one core::

    taskset -c 1 python bench/bench_register.py [ROOT] [RUNS]
"""

import os
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.abspath(sys.argv[1]) if len(sys.argv) > 1 else HERE
sys.path.insert(0, os.path.join(ROOT, "tools"))
import devpkg  # noqa: E402

devpkg.load()
import numpy as np  # noqa: E402

import drawings  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402


def main():
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 40
    src = drawings.table1_drawing(seed=1)
    dst = drawings.restroke(drawings.rough_fish(seed=2, strokes_per_part=(120, 60, 24, 40, 40), spacing=0.03,
                                                bend=0.12, angle=0.15, offset=(0.08, 0.05)), seed=3)
    model = LayerAnimation.from_key_drawings({0: src, 10: dst}, 20, drawings.TABLE1_CELL)
    eid = model.embeddings_starting(0)[0][0].id
    times = []
    for _ in range(runs):
        m = model.copy()
        t0 = time.process_time()
        r = m.register(eid, 0, dst)
        times.append(time.process_time() - t0)
    print(f"{ROOT}: LayerAnimation.register median {1e3 * np.median(times):.2f} ms CPU over {runs} runs "
          f"(mean distance {r.mean_distance:.5f})")


if __name__ == "__main__":
    main()
