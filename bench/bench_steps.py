# SPDX-License-Identifier: GPL-3.0-or-later
"""Where the engine's time goes on the paper's Table 1 case (no Blender needed).

The steps ``bench_core.py`` reports as totals, taken apart: embedding
points in the rest and in a deformed lattice (§4, Appendix A), the phases
of :func:`register` (§4.2) with the defaults and with the paper's setting,
and the pose-to-pose call of the model (:meth:`LayerAnimation.register`:
resampling at h/2 and a RIGID pre-alignment).  Prints medians in ms;
``docs/performance.md`` keeps the numbers.

    python bench/bench_steps.py [--quick]
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_core import case, median_ms  # noqa: E402  (puts tools/ on the path, loads the package)
import drawings  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402
from transient_embeddings.core.registration import register  # noqa: E402


def main():
    repeat = 5 if "--quick" in sys.argv else 21
    src, dst, lat = case(1)
    rows = []
    rows.append(("Lattice.embed (rest lattice)", median_ms(lambda: lat.embed(src.points), repeat)))
    reg = register(lat, src.points, dst.points, n_regularize=10)
    inside = lat.apply(lat.embed(src.points), reg.V)
    rows.append(("Lattice.embed_deformed (points inside)",
                 median_ms(lambda: lat.embed_deformed(inside, reg.V), repeat)))
    for label, kw in (("register, defaults", {}),
                      ("register, paper (1 push, all points)",
                       {"n_push": 1, "max_points_per_cell": None})):
        regs = [register(lat, src.points, dst.points, n_regularize=10, **kw) for _ in range(repeat)]
        for phase in ("embed", "tree", "setup", "push", "regularize", "total"):
            rows.append((f"{label}: {phase}",
                         1e3 * float(np.median([r.timings[phase] for r in regs]))))
    fresh = [register(lat, src.points, dst.points, n_regularize=10) for _ in range(repeat)]
    reads = iter(fresh)
    rows.append(("Registration.mean_distance (first read)",
                 median_ms(lambda: next(reads).mean_distance, repeat)))

    def pose_to_pose():
        model = LayerAnimation.from_key_drawings({0: src, 10: dst}, end_frame=20,
                                                 cell_size=drawings.TABLE1_CELL)
        eid = model.embeddings_starting(0)[0][0].id
        t0 = time.perf_counter()
        r = model.register(eid, 0, dst)
        return 1e3 * (time.perf_counter() - t0), 1e3 * r.timings["prealign"]
    calls = [pose_to_pose() for _ in range(max(3, repeat // 3))]
    rows.append(("LayerAnimation.register (h/2, RIGID)", float(np.median([c[0] for c in calls]))))
    rows.append(("  of which the pre-alignment", float(np.median([c[1] for c in calls]))))
    print(f"Table 1 case: {src.n_strokes} strokes, {src.n_points} points, {lat.n_cells} cells, "
          f"{dst.n_points} destination points; medians of {repeat} runs\n")
    print(f"{'step':48s} {'ms':>8s}")
    for label, ms in rows:
        print(f"{label:48s} {ms:8.3f}")


if __name__ == "__main__":
    main()
