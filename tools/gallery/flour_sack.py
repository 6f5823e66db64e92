# SPDX-License-Identifier: GPL-3.0-or-later
"""Gallery: the flour sack jump with anticipation and follow-through (paper Fig. 17).

Pose-to-pose: three rough key drawings of a flour sack (standing, at the top
of the jump, landed), each drawn again with other strokes;
``transient.animate_layer`` makes one embedding per key drawing and
``transient.register`` matches each onto the next key. Then:

- anticipation: ``transient.split_interval`` adds a breakdown early in the
  jump and ``transient.shift`` crouches it (squashed, on the ground);
- two more breakdowns refine it: stretched at take-off and just before
  landing;
- follow-through: the last key's ears become a second embedding
  (``transient.new_embedding`` on the selected strokes); the body is held
  fixed while a breakdown of the ears is turned forward by a shift step, so
  they flop over and settle back.

    python tools/gallery/flour_sack.py [--small] [--out DIR]
    blender -b --python tools/gallery/flour_sack.py -- [--small] [--out DIR]
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gallery_common as G  # noqa: E402

NAME = "flour_sack"
TITLE = "FLOUR SACK JUMP (FIG. 17): 3 KEYS POSE TO POSE, ANTICIPATION, FOLLOW-THROUGH"
GROUND_Y = 0.0
W, H = 0.8, 1.0

#: The three key poses: (frame, x of the bottom centre, bottom y, (sx, sy), lean, seed, strokes per part).
POSES = [
    (1, 0.0, GROUND_Y, (1.0, 1.0), 0.0, 11, (7, 3, 2)),
    (13, 1.3, 0.9, (0.9, 1.12), 0.18, 12, (9, 2, 3)),
    (25, 2.6, GROUND_Y, (1.12, 0.86), -0.05, 13, (6, 3, 2)),
]


def sack(x, bottom, size, lean, seed, counts):
    """A rough flour sack: body outline, a fold under the top, two ears (corners tied up).

    Drawn about its bottom centre, scaled by ``size``, sheared by ``lean``
    (the top moves ``lean * height`` sideways), put at (x, bottom).
    """
    import numpy as np
    sx, sy = size

    def place(p):
        p = np.asarray(p, float)
        q = np.empty_like(p)
        q[:, 1] = p[:, 1] * sy + bottom
        q[:, 0] = p[:, 0] * sx + lean * p[:, 1] * sy + x
        return q

    body = [(-0.40, 0.00), (0.0, -0.02), (0.40, 0.00), (0.45, 0.35), (0.40, 0.75),
            (0.34, 0.95), (0.0, 0.90), (-0.34, 0.95), (-0.40, 0.75), (-0.45, 0.35)]
    n_body, n_fold, n_ear = counts
    d = G.Drawing()
    d.add("body", G.rough(G.smooth_closed(body), n_body, seed, jitter=0.012, arc=0.4), place)
    d.add("fold", G.rough(G.polyline([(-0.3, 0.80), (0.0, 0.76), (0.3, 0.80)]), n_fold, seed + 100,
                          closed=False, jitter=0.008, arc=0.8, radius=0.011), place)
    for side in (-1, 1):
        ear = [(side * 0.30, 0.92), (side * 0.46, 1.10), (side * 0.52, 1.02), (side * 0.40, 0.86)]
        d.add("ears", G.rough(G.smooth_closed(ear), n_ear, seed + 200 + side, jitter=0.006,
                              arc=0.7, radius=0.012), place)
    return d


def build(g, args):
    obj = g.new_object("Sack")
    g.ground(obj, GROUND_Y, -0.6, 3.3)
    drawings = {}
    for frame, x, bottom, size, lean, seed, counts in POSES:
        d = sack(x, bottom, size, lean, seed, counts)
        drawings[frame] = d
        g.draw_key(obj, "Sack", frame, d.strokes())
    g.select(obj, "Sack", 1)
    g.op("animate_layer")                      # one embedding per key drawing: 1-13, 13-25, 25-37
    # follow-through: the ears of the landed sack are a second embedding. Done before
    # registering onto frame 25: once the jump's end key holds a copy of that drawing,
    # New Embedding takes the ears for that copy and refuses (core/stroke_owners.py
    # key_owners lets the earlier embedding's end key win over the start key).
    ears = drawings[25].indices("ears")
    g.select_strokes(obj, "Sack", 25, ears)
    g.select(obj, "Sack", 25)
    g.op("new_embedding")                       # separated from the landed sack's embedding
    ear_id = obj.transient_state.active_embedding_id
    g.clear_selection(obj, "Sack", 25)
    g.place_and_register(obj, "Sack", 1)       # pose-to-pose: the standing sack onto the jump
    g.op("set_spacing", preset='EASE_OUT', strength=1.0)
    g.place_and_register(obj, "Sack", 13, rigidity=3)   # the jump onto the landing (a less rigid lattice: squashed)
    g.op("set_spacing", preset='EASE_IN', strength=1.0)

    # anticipation: a breakdown at 5, crouched on the ground before the jump
    g.select(obj, "Sack", 5)
    g.op("split_interval", frame=5)
    g.shift_box(obj, "Sack", 2, (1.18, 0.74), center=(-0.08, 0.0), bottom=GROUND_Y)
    g.op("set_spacing", preset='EASE_IN_OUT', strength=1.0)
    # take-off: stretched, just leaving the ground
    g.op("split_interval", frame=8)
    g.shift_box(obj, "Sack", 6, (0.85, 1.25), center=(0.25, 0.0), bottom=GROUND_Y + 0.05)
    # just before landing: stretched by the fall
    g.select(obj, "Sack", 22)
    g.op("split_interval", frame=22)
    g.shift_box(obj, "Sack", 14, (0.95, 1.06), center=(2.5, 0.0), bottom=GROUND_Y + 0.1)

    g.select(obj, "Sack", 29)
    g.op("split_interval", frame=29)            # both embeddings: a breakdown at 29 (held)
    # the ears go on down and forward, flattened, then settle back
    pts = drawings[25].strokes().subset(ears).points
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    g.shift_box(obj, "Sack", 26, (1.25, 0.7), center=(c[0] + 0.16, c[1] - 0.09),
                angle=-math.radians(14), eid=ear_id)
    g.op("set_spacing", preset='EASE_OUT', strength=1.0)
    g.activate(obj, "Sack", 30, ear_id)
    g.op("set_spacing", preset='EASE_IN_OUT', strength=1.0)   # back to rest at 37

    m = g.model(obj, "Sack")
    notes = [f"embedding {e.id}: keys " + ", ".join(f"{k.frame} {k.kind.lower()}" for k in e.keys)
             + f" ({e.keys[0].strokes.n_strokes} strokes)" for e in m.embeddings]
    notes.insert(0, "key drawings: " + ", ".join(f"{f}: {d.strokes().n_strokes} strokes"
                                                  for f, d in drawings.items()))
    return {"objects": [obj], "notes": notes, "columns": 9,
            "headings": ["KEYS 1, 13, 25 REGISTERED; BREAKDOWNS 5 (ANTICIPATION), 8, 22; "
                         "EARS HELD FOR FOLLOW-THROUGH 25-37"]}


if __name__ == "__main__":
    G.exit_with(G.main(NAME, TITLE, build))
