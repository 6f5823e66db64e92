# SPDX-License-Identifier: GPL-3.0-or-later
"""What an edit's validation costs on a long timeline, without Blender (issue 27).

One layer of ``--keys`` keys 10 frames apart, alternately the long case's
rough fish and that fish bent, moved and stroked again
(``bench_first_result.long_keys``), every interval registered; then a
spacing edit of the middle interval (``set_spacing``, what Set Spacing's
engine call is) timed ``--runs`` times, with the time spent in
``check_embedding`` (the whole check of one embedding) and
``check_embedding_context`` (an unchanged embedding's place in the new
state) and their call counts per edit.  CPU time (``time.process_time``)::

    python bench/bench_validate.py [ROOT] [--keys 128] [--runs 21]
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default=HERE)
    ap.add_argument("--keys", type=int, default=128)
    ap.add_argument("--runs", type=int, default=21)
    args = ap.parse_args()
    root = os.path.abspath(args.root)
    sys.path.insert(0, os.path.join(root, "tools"))
    import devpkg
    devpkg.load()
    import numpy as np
    import drawings as D
    from transient_embeddings.core import animation, embedding
    from transient_embeddings.core.animation import LayerAnimation
    from transient_embeddings.core.spacing import SpacingChart

    a = D.rough_fish(seed=1)
    b = D.second_key(a)
    frames = [1 + 10 * i for i in range(args.keys)]
    model = LayerAnimation.from_key_drawings({f: (a if i % 2 == 0 else b) for i, f in enumerate(frames)},
                                             frames[-1] + 10, D.TABLE1_CELL)
    for i, f in enumerate(frames[:-1]):
        eid = model.embeddings_starting(f)[0][0].id
        model.register(eid, f, b if i % 2 == 0 else a)

    spent = {"check_embedding": [0.0, 0], "check_embedding_context": [0.0, 0]}

    def counted(name, module):
        fn = getattr(module, name)

        def wrapped(*a, **k):
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[name][0] += time.process_time() - t0
                spent[name][1] += 1
        setattr(module, name, wrapped)
    for name in spent:
        if hasattr(embedding, name) and hasattr(animation, name):
            counted(name, animation)

    mid = frames[len(frames) // 2]
    e = model.embeddings_starting(mid)[0][0]
    chart0 = e.segments[0].spacing
    charts = [SpacingChart(chart0.f0, chart0.f1, [0.0, 1.0], [0.0, 1.0], [[s0, s1]])
              for s0, s1 in ((0.5, 1.5), (1.5, 0.5))]          # an ease in, an ease out
    times = []
    for r in range(args.runs):
        t0 = time.process_time()
        model.set_spacing(e.id, 0, charts[r % 2])
        times.append(time.process_time() - t0)
    print(f"{root}: {args.keys} keys, {len(model.embeddings)} embeddings; set_spacing median "
          f"{1e3 * np.median(times):.3f} ms CPU over {args.runs} edits")
    for name, (t, n) in spent.items():
        if n:
            print(f"  {name}: {1e3 * t / args.runs:.3f} ms, {n / args.runs:.0f} calls per edit")


if __name__ == "__main__":
    main()
