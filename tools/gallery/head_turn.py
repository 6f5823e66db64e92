# SPDX-License-Identifier: GPL-3.0-or-later
"""Gallery: a head turn with ears fading in and out (paper Fig. 18).

Three rough key drawings of a head turning from three-quarter left through
front to three-quarter right. The first key also holds the rim of the far
ear peeking out behind the head (every key frame shows its key drawing,
whatever the fade tags: docs/exact_edits.md).
With the operators:

- ``transient.new_embedding`` separates the head's outline, the face and
  each ear into embeddings of their own at the first two keys;
- ``transient.register`` (on the selected strokes of the next key) matches
  each part onto its counterpart, the outline and the face separately, so
  the face slides across the head;
- the hidden ear of the first key is registered onto the ear the front view
  shows, tagged *fade in* (``transient.set_fade``); the near ear of the
  front view is shifted behind the head (``transient.shift``) and tagged
  *fade out*.

    python tools/gallery/head_turn.py [--small] [--out DIR]
    blender -b --python tools/gallery/head_turn.py -- [--small] [--out DIR]
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gallery_common as G  # noqa: E402

NAME = "head_turn"
TITLE = "HEAD TURN (FIG. 18): 3 KEYS, 4 EMBEDDINGS PER KEY, EARS FADING IN AND OUT"
R = 0.5
#: (frame, facing angle (0: front, negative: to the viewer's left), seed)
#: Registration rigidity per part: the face keeps its shape as it slides across the head.
RIGIDITY = {"outline": 5, "face": 30, "ear_right": 10, "ear_left": 10}
#: Pre-alignment of the registrations (rigid: the face turns a little as it slides).
PREALIGN = "RIGID"
KEYS = [(1, -math.radians(48), 21), (13, 0.0, 22), (25, math.radians(48), 23)]


def head(theta, seed, hidden_ears=False):
    """A rough head facing ``theta``: outline, face (eyes, nose, mouth, brows), ears.

    A feature at longitude ``phi`` on the head sits at ``x = R sin(phi)``;
    an ear (at ``theta -+ 90°``) is drawn when it is in view
    (``cos(phi) > -0.2``), or, with ``hidden_ears``, as the rim of it that
    peeks out behind the head's edge (a key shows its own drawing, so what
    the key holds of a hidden ear is what can be seen of it).
    """
    import numpy as np
    d = G.Drawing()
    d.add("outline", G.rough(G.ellipse((0, 0), R * 0.92, R * 1.05), 7, seed, jitter=0.01, arc=0.4))
    d.add("outline", G.rough(G.polyline([(-0.35, -0.72), (-0.2, -0.55)]), 2, seed + 1, closed=False,
                             jitter=0.006, arc=0.9))                     # neck
    d.add("outline", G.rough(G.polyline([(0.35, -0.72), (0.2, -0.55)]), 2, seed + 2, closed=False,
                             jitter=0.006, arc=0.9))

    def at(phi, y):
        return np.array([R * 0.92 * math.sin(phi), y])

    for k, side in enumerate((-1, 1)):                                   # eyes and brows
        phi = theta + side * 0.38
        if math.cos(phi) < 0.1:
            continue
        c = at(phi, 0.1)
        w = 0.07 * max(math.cos(phi), 0.3)
        d.add("face", G.rough(G.ellipse(c, w, 0.045), 2, seed + 10 + k, jitter=0.004, arc=0.8,
                              radius=0.011))
        d.add("face", G.rough(G.polyline([c + (-w - 0.02, 0.09), c + (0, 0.11), c + (w + 0.02, 0.09)]),
                              1, seed + 20 + k, closed=False, jitter=0.004, arc=1.0, radius=0.011))
    n = at(theta, -0.05)                                                 # nose
    tip = n + (0.12 * math.sin(theta), -0.06)
    d.add("face", G.rough(G.polyline([n + (0, 0.1), tip, n + (-0.02 * math.copysign(1, theta or 1), -0.08)]),
                          2, seed + 30, closed=False, jitter=0.004, arc=0.9, radius=0.012))
    m = at(theta * 0.9, -0.3)                                            # mouth
    w = 0.13 * max(math.cos(theta), 0.45)
    d.add("face", G.rough(G.polyline([m + (-w, 0.01), m + (0, -0.03), m + (w, 0.01)]), 2, seed + 40,
                          closed=False, jitter=0.004, arc=0.9, radius=0.012))
    for k, (side, part) in enumerate(((1, "ear_right"), (-1, "ear_left"))):
        phi = theta + side * math.pi / 2
        visible = math.cos(phi) > -0.2
        if not (visible or hidden_ears):
            continue
        if not visible:                             # the rim peeking out behind the head's edge
            c = np.array([math.copysign(R * 0.92 + 0.012, math.sin(phi)), 0.0])
            d.add(part, G.rough(G.ellipse(c, 0.018, 0.09), 2, seed + 50 + k, jitter=0.003, arc=0.6,
                                radius=0.008))
            continue
        c = at(phi, 0.0)
        if abs(math.sin(phi)) > 0.9:                # on the silhouette: sticking out sideways
            c = c + (math.copysign(0.06, c[0]), 0)
        w = 0.07 + 0.04 * abs(math.sin(phi))
        d.add(part, G.rough(G.ellipse(c, w, 0.13), 3, seed + 50 + k, jitter=0.005, arc=0.7,
                            radius=0.012))
    return d


def build(g, args):
    obj = g.new_object("Head")
    draws = {}
    for frame, theta, seed in KEYS:
        draws[frame] = head(theta, seed, hidden_ears=(frame == 1))
        g.draw_key(obj, "Head", frame, draws[frame].strokes())
    g.select(obj, "Head", 1)
    g.op("animate_layer")                     # one embedding per key drawing: 1-13, 13-25, 25-37
    g.op("move_boundary", frame=37, new_frame=33)

    # the parts, each its own embedding (before any registration: see flour_sack.py)
    ids = {}
    for frame, parts in ((1, ("face", "ear_right", "ear_left")), (13, ("face", "ear_right", "ear_left"))):
        ids[frame] = {"outline": g.embedding_ids(obj, "Head", frame)[0]}
        for part in parts:
            g.select_strokes(obj, "Head", frame, draws[frame].indices(part))
            g.select(obj, "Head", frame)
            g.op("new_embedding")
            ids[frame][part] = obj.transient_state.active_embedding_id
        g.clear_selection(obj, "Head", frame)

    # three-quarter left -> front: every part onto its counterpart; the hidden ear fades in
    for part in ("outline", "face", "ear_right", "ear_left"):
        g.place_and_register(obj, "Head", 1, eid=ids[1][part], destination=draws[13].indices(part),
                             rigidity=RIGIDITY[part], prealign=PREALIGN)
        g.op("set_spacing", preset='EASE_IN_OUT', strength=1.0)
    g.op("set_fade", mode='IN')                # the active embedding: the far ear

    # front -> three-quarter right: the right ear goes behind the head and fades out
    for part in ("outline", "face", "ear_left"):
        g.place_and_register(obj, "Head", 13, eid=ids[13][part], destination=draws[25].indices(part),
                             rigidity=RIGIDITY[part], prealign=PREALIGN)
        g.op("set_spacing", preset='EASE_IN_OUT', strength=1.0)
    hidden = head(KEYS[2][1], 0, hidden_ears=True).strokes().subset(
        head(KEYS[2][1], 0, hidden_ears=True).indices("ear_right")).points
    c = 0.5 * (hidden.min(axis=0) + hidden.max(axis=0))
    g.shift_box(obj, "Head", 13, (0.7, 1.0), center=tuple(c), eid=ids[13]["ear_right"])
    g.op("set_spacing", preset='EASE_IN_OUT', strength=1.0)
    g.op("set_fade", mode='OUT')

    m = g.model(obj, "Head")
    notes = [f"embedding {e.id}: frames {e.start_frame}-{e.end_frame}, {e.keys[0].strokes.n_strokes} "
             f"strokes, fade {e.segments[0].fade.lower()}" for e in m.embeddings]
    return {"objects": [obj], "notes": notes, "columns": 8,
            "headings": ["KEYS 1, 13, 25; FAR EAR FADES IN (1-13), NEAR EAR FADES OUT (13-25)"]}


if __name__ == "__main__":
    G.exit_with(G.main(NAME, TITLE, build))
