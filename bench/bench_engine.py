# SPDX-License-Identifier: GPL-3.0-or-later
"""The engine's share of the first full result, without Blender (issue 27).

The Table 1 keys of ``bench_interpolate.keys`` (the second bent, moved and
re-stroked) at frames 1 and 11, as the operators run the engine: Animate
Layer (``LayerAnimation.from_key_drawings``), Register (``register_many``,
the operator's defaults) and the first evaluation of inbetweens 2..10
(``model.evaluate``, what the first bake and the first scrub compute).
Prints the median CPU time (``time.process_time``) of ``--runs`` fresh runs
per step.  ``--dump FILE`` writes every result (lattices, the registered
corners, the strokes of frames 2..10) to an ``.npz``; ``--compare FILE``
compares this tree's results with such a file (the largest difference per
array), so two versions are checked for the same inbetweens::

    python bench/bench_engine.py [ROOT] [--runs 15] [--dump F | --compare F] [--profile animate|register|bake]
"""

import argparse
import cProfile
import os
import pstats
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default=HERE)
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--dump")
    ap.add_argument("--compare")
    ap.add_argument("--profile")
    args = ap.parse_args()
    root = os.path.abspath(args.root)
    sys.path.insert(0, os.path.join(root, "tools"))
    import devpkg
    devpkg.load()
    import numpy as np
    import drawings as D
    from transient_embeddings.core.animation import LayerAnimation

    a, b = D.table1_keys()   # the points as Blender stores them (float32), as the operators read them

    def animate():
        return LayerAnimation.from_key_drawings({1: a, 11: b}, 21, D.TABLE1_CELL)

    def register(m):
        eid = m.embeddings_starting(1)[0][0].id
        return m.register_many([eid], 1, b)

    def bake(m):
        return [m.evaluate(f) for f in range(2, 11)]

    prof = cProfile.Profile() if args.profile else None
    times = {"animate": [], "register": [], "bake": []}

    def phase(name, fn, warm):
        """fn() timed (after the warm-up run) and profiled when ``--profile name``."""
        on = prof is not None and args.profile == name and not warm
        t0 = time.process_time()
        if on:
            prof.enable()
        out = fn()
        if on:
            prof.disable()
        if not warm:
            times[name].append(time.process_time() - t0)
        return out
    for run in range(args.runs + 1):       # the first run warms up
        m = phase("animate", animate, run == 0)
        phase("register", lambda: register(m), run == 0)
        phase("bake", lambda: bake(m), run == 0)
    med = {k: 1e3 * float(np.median(v)) for k, v in times.items()}
    print(f"{root}: CPU ms, median of {args.runs}: animate {med['animate']:.2f}, register "
          f"{med['register']:.2f}, evaluate 2..10 {med['bake']:.2f}, total {sum(med.values()):.2f}")
    if prof:
        pstats.Stats(prof).sort_stats(os.environ.get("S", "cumulative")).print_stats(int(os.environ.get("N", 40)))

    out = {}
    m = animate()
    for e in m.embeddings:
        out[f"lattice{e.id}_cells"] = e.lattice.cells
        out[f"lattice{e.id}_corners"] = e.lattice.corners
    res = register(m)
    for eid, r in res.items():
        out[f"registered{eid}_V"] = r.V
    for e in m.embeddings:
        for k in e.keys:
            out[f"emb{e.id}_key{k.frame}_V"] = k.V
            out[f"emb{e.id}_key{k.frame}_points"] = k.strokes.points
    for f, s in zip(range(2, 11), bake(m)):
        out[f"frame{f}_points"] = s.points
        out[f"frame{f}_offsets"] = s.offsets
        for name, v in s.point_attrs.items():
            out[f"frame{f}_{name}"] = v
    if args.dump:
        np.savez(args.dump, **out)
        print(f"wrote {len(out)} arrays to {args.dump}")
    if args.compare:
        ref = np.load(args.compare)
        worst, same = 0.0, 0
        for k in sorted(set(ref.files) | set(out)):
            if k not in ref.files or k not in out:
                print(f"  {k}: only in {'this tree' if k in out else 'the reference'}")
                worst = np.inf
                continue
            x, y = np.asarray(out[k]), ref[k]
            if x.shape != y.shape:
                print(f"  {k}: shape {x.shape} against {y.shape}")
                worst = np.inf
                continue
            d = float(np.max(np.abs(x.astype(np.float64) - y.astype(np.float64)))) if x.size else 0.0
            same += d == 0.0
            if d > 0:
                print(f"  {k}: max |difference| {d:.3g}")
            worst = max(worst, d)
        print(f"compared {len(ref.files)} arrays: {same} bit-identical, largest difference {worst:.3g}")


if __name__ == "__main__":
    main()
