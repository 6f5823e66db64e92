# SPDX-License-Identifier: GPL-3.0-or-later
"""Register's engine on the Table 1 case of ``bench_engine.py``, split into parts (issue 27).

The keys of ``bench/bench_engine.py`` (Table 1, the second bent, moved and
re-stroked, float32 as Blender stores them) at frames 1 and 11; each run
registers a fresh copy of the animated model (``register_many``, the
operator's defaults) and then takes the operator's report
(``Registration.estimate_mean_distance``).  Prints the median time of each
part (``--clock process|wall``) and what must not change between versions:
the pre-alignment mode, its distances, whether the warp was kept, the
report's mean distance and a digest of the registered corners::

    python bench/bench_register_parts.py [ROOT] [--runs 15] [--clock process] [--loop N]

``--loop N`` only repeats register + report N times (for a sampling
profiler such as py-spy).
"""

import argparse
import hashlib
import os
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default=HERE)
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--clock", choices=("process", "wall"), default="process")
    ap.add_argument("--loop", type=int, default=0)
    args = ap.parse_args()
    root = os.path.abspath(args.root)
    sys.path.insert(0, os.path.join(root, "tools"))
    sys.path.insert(0, os.path.join(root, "bench"))
    import devpkg
    devpkg.load()
    import numpy as np
    import drawings as D
    from timing import Timed
    from transient_embeddings.core import matching, prealign, registration
    from transient_embeddings.core.animation import LayerAnimation

    a, b = D.table1_keys()
    model = LayerAnimation.from_key_drawings({1: a, 11: b}, 21, D.TABLE1_CELL)
    eid = model.embeddings_starting(1)[0][0].id

    def run():
        m = model.copy()
        res = m.register_many([eid], 1, b)
        return res[eid], res[eid].estimate_mean_distance()

    if args.loop:
        for _ in range(args.loop):
            run()
        return
    clock = time.process_time if args.clock == "process" else time.perf_counter
    targets = [(matching.Matching, "register_many"), (registration, "register_arrays"),
               (registration, "auto_prealignment"), (prealign, "prealignment"), (prealign, "_exact_stage"),
               (registration, "warp_refinement"), (registration, "push"),
               (registration.Regularizer, "__call__"), (matching, "destination_tree_for"),
               (matching, "roughness"),
               (registration.Registration, "estimate_mean_distance")]
    rows = {}
    run()                                              # warm-up
    for _ in range(args.runs):
        with Timed(*targets, clock=clock) as T:
            t0 = clock()
            r, est = run()
            total = clock() - t0
        rows.setdefault("register + report", []).append(total)
        for k, v in T.times.items():
            rows.setdefault(k, []).append(sum(v))
    print(f"{root}: {args.clock} ms, median of {args.runs} (load {os.getloadavg()[0]:.2f})")
    for k, v in rows.items():
        print(f"  {k:26s} {1e3 * np.median(v):7.2f}")
    digest = hashlib.sha1(np.ascontiguousarray(r.V).tobytes()).hexdigest()[:16]
    print(f"  mode {r.prealign_mode}, distances {r.prealign_distances!r}, warped {r.warped}")
    print(f"  report mean distance {est!r} ({est:.3g}); corners sha1 {digest}")


if __name__ == "__main__":
    main()
