# SPDX-License-Identifier: GPL-3.0-or-later
"""Gallery: a flame splitting into smaller flames, topology changes at keys (paper Fig. 1).

Five rough key drawings: one flame swaying, then (third key) two flames,
swaying, then (fifth key) three. Each key drawing is its own embedding
(``transient.animate_layer``), living for one interval only. Where the
flame splits, the drawing that splits is divided first (``transient.new_embedding``
on the strokes of each side), and each part is registered onto the flame it
becomes (``transient.register`` on the selected strokes of the next key,
after a rough ``transient.shift`` onto it): the transient embeddings carry
the topology change, no stroke is matched to another.

    python tools/gallery/flame.py [--small] [--out DIR]
    blender -b --python tools/gallery/flame.py -- [--small] [--out DIR]
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gallery_common as G  # noqa: E402

NAME = "flame"
TITLE = "FLAME (FIG. 1): 5 KEYS, 1 -> 2 FLAMES AT THE 3RD KEY, 2 -> 3 AT THE 5TH"
STEP = 8
#: Per key: the flames as (base x, height, width, lean (tip offset / height), phase).
KEYS = [
    [(0.0, 1.6, 0.75, -0.12, 0.0)],
    [(0.05, 1.75, 0.8, 0.16, 1.0)],
    [(-0.28, 1.35, 0.55, -0.1, 2.0), (0.42, 1.0, 0.45, 0.14, 0.5)],
    [(-0.3, 1.5, 0.55, 0.12, 1.5), (0.45, 1.15, 0.45, -0.1, 2.5)],
    [(-0.32, 1.3, 0.5, -0.1, 0.7), (0.3, 0.8, 0.32, -0.12, 1.7), (0.72, 0.7, 0.28, 0.15, 2.2)],
]


def flame_outline(x0, h, w, lean, phase, scale=1.0, lift=0.0):
    """Control points of a flame's closed outline (a round base, a pointed, curling tip)."""
    import numpy as np
    pts = np.array([(0.0, 0.0), (0.42, 0.08), (0.52, 0.3), (0.38, 0.55), (0.22, 0.75), (0.0, 1.0),
                    (-0.12, 0.72), (-0.34, 0.52), (-0.5, 0.3), (-0.42, 0.08)])
    pts[:, 0] *= w * scale
    pts[:, 1] = pts[:, 1] * h * scale + lift * h
    y = pts[:, 1] / h
    pts[:, 0] += lean * h * y ** 2 + 0.04 * np.sin(5 * y + phase)   # sway, a wavy edge
    pts[:, 0] += x0
    return pts


def drawing(flames, seed):
    d = G.Drawing()
    for i, (x0, h, w, lean, phase) in enumerate(flames):
        d.add(f"f{i}", G.rough(G.smooth_closed(flame_outline(x0, h, w, lean, phase)), 6, seed + 10 * i,
                               jitter=0.012, arc=0.4, radius=0.013))
        d.add(f"f{i}", G.rough(G.smooth_closed(flame_outline(x0, h, w, lean, phase, 0.45, 0.12)), 3,
                               seed + 10 * i + 5, jitter=0.008, arc=0.5, radius=0.011))
    return d


def sides(d, part, x):
    """Stroke indices of ``part`` left and right of ``x`` (by their mean x)."""
    s = d.strokes()
    left, right = [], []
    for i in d.indices(part):
        p = s.points[s.offsets[i]:s.offsets[i + 1]]
        (left if p[:, 0].mean() < x else right).append(i)
    return left, right


def separate(g, obj, frame, indices):
    g.select_strokes(obj, "Flame", frame, indices)
    g.select(obj, "Flame", frame)
    g.op("new_embedding")
    g.clear_selection(obj, "Flame", frame)
    return obj.transient_state.active_embedding_id


def build(g, args):
    obj = g.new_object("Flame")
    frames = [1 + STEP * i for i in range(len(KEYS))]
    draws = {f: drawing(flames, 31 + 7 * i) for i, (f, flames) in enumerate(zip(frames, KEYS))}
    for f, d in draws.items():
        g.draw_key(obj, "Flame", f, d.strokes())
    g.select(obj, "Flame", 1)
    g.op("animate_layer")                       # one embedding per key drawing, one interval each
    f1, f2, f3, f4, f5 = frames

    # divide what splits (before registering onto those frames: see flour_sack.py)
    first = {f: g.embedding_ids(obj, "Flame", f)[0] for f in frames}
    left2, right2 = sides(draws[f2], "f0", 0.1)          # the one flame: its two sides
    right_2 = separate(g, obj, f2, right2)
    flame1_3 = separate(g, obj, f3, draws[f3].indices("f1"))
    flame1_4 = separate(g, obj, f4, draws[f4].indices("f1"))
    left4, right4 = sides(draws[f4], "f1", 0.45)        # the right flame: its two sides
    right_4 = separate(g, obj, f4, right4)

    plan = [
        (f1, first[f1], None),                                   # one flame -> one flame
        (f2, first[f2], draws[f3].indices("f0")),                # left side -> the big flame
        (f2, right_2, draws[f3].indices("f1")),                  # right side -> the new one
        (f3, first[f3], draws[f4].indices("f0")),
        (f3, flame1_3, draws[f4].indices("f1")),
        (f4, first[f4], draws[f5].indices("f0")),
        (f4, flame1_4, draws[f5].indices("f1")),                 # the right flame splits again
        (f4, right_4, draws[f5].indices("f2")),
    ]
    for frame, eid, dest in plan:
        g.place_and_register(obj, "Flame", frame, eid=eid, destination=dest, rigidity=4)
        g.op("set_spacing", preset='EASE_IN_OUT', strength=0.5)

    m = g.model(obj, "Flame")
    notes = ["key drawings: " + ", ".join(f"{f}: {len(KEYS[i])} flame(s), {draws[f].strokes().n_strokes} "
                                          "strokes" for i, f in enumerate(frames))]
    notes += [f"embedding {e.id}: frames {e.start_frame}-{e.end_frame}, "
              f"{e.keys[0].strokes.n_strokes} strokes" for e in m.embeddings]
    return {"objects": [obj], "notes": notes, "columns": 10,
            "headings": ["KEYS 1, 9, 17, 25, 33: EVERY EMBEDDING LIVES ONE INTERVAL; "
                         "SPLITTING DRAWINGS DIVIDED INTO EMBEDDINGS"]}


if __name__ == "__main__":
    G.exit_with(G.main(NAME, TITLE, build))
