# SPDX-License-Identifier: GPL-3.0-or-later
"""Gallery: a walk cycle from two extremes, four embeddings, breakdowns at the passing position
(paper Fig. 16a).

Two rough key drawings of a walker in place, the contact positions (left
leg forward, then right leg forward); the first is repeated at the end of
the cycle. With the operators:

- ``transient.new_embedding`` divides each extreme into four embeddings
  (body, arms, left leg, right leg), the same decomposition throughout;
- each part is turned roughly onto its pose in the other extreme
  (``transient.shift``) and registered onto it (``transient.register`` on
  the selected strokes);
- at the passing position of each step ``transient.split_interval`` adds
  a breakdown, then the body is raised (``transient.shift``) and each leg is
  warped (``transient.warp_lattice``: the hip pinned under the body, the
  foot dragged) into a straight supporting leg and a bent swinging one; two
  more breakdowns around it put the swinging foot up and down.

    python tools/gallery/walk_cycle.py [--small] [--out DIR]
    blender -b --python tools/gallery/walk_cycle.py -- [--small] [--out DIR]
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gallery_common as G  # noqa: E402

NAME = "walk_cycle"
TITLE = "WALK CYCLE (FIG. 16A): 2 EXTREMES, 4 EMBEDDINGS, BREAKDOWNS AT THE PASSING POSITION"
STEP = 12
HIP = (0.0, 1.0)
#: Contact position, left leg forward: (hip, knee, ankle, toe) of each leg, arms (shoulder, elbow, hand).
FRONT_LEG = [(0.0, 1.0), (0.2, 0.56), (0.36, 0.1), (0.5, 0.16)]
BACK_LEG = [(0.0, 1.0), (-0.16, 0.54), (-0.4, 0.16), (-0.3, 0.02)]
FRONT_ARM = [(0.04, 1.62), (0.16, 1.36), (0.32, 1.2)]
BACK_ARM = [(0.04, 1.62), (-0.1, 1.36), (-0.24, 1.16)]
#: Passing position: the supporting leg straight under the body, the swinging one bent.
PASS_RISE = 0.07
#: Around it: the body lowest just after contact, highest before the next one.
DOWN, UP = 0.03, 0.03
SUPPORT = {"knee": (0.03, 0.58), "foot": (0.02, 0.08)}
SWING = {"knee": (0.16, 0.62), "foot": (-0.06, 0.3)}


def walker(legs_front, seed, stroke_counts=(5, 3, 2, 3)):
    """A rough walker in a contact position; ``legs_front`` names the leg that is forward."""
    d = G.Drawing()
    n_head, n_torso, n_arm, n_leg = stroke_counts
    d.add("body", G.rough(G.ellipse((0.1, 1.95), 0.17, 0.2), n_head, seed, jitter=0.006, arc=0.45))
    d.add("body", G.rough(G.polyline([(0.07, 1.74), (0.04, 1.4), (0.0, 1.0)]), n_torso, seed + 1,
                          closed=False, jitter=0.008, arc=0.85, radius=0.016))
    d.add("body", G.rough(G.smooth_closed([(-0.12, 1.0), (0.0, 0.92), (0.12, 1.0), (0.0, 1.06)]), 2,
                          seed + 2, jitter=0.004, arc=0.7))                   # the hips
    back = "right" if legs_front == "left" else "left"
    for k, (side, pts) in enumerate(((legs_front, FRONT_LEG), (back, BACK_LEG))):
        d.add(f"leg_{side}", G.rough(G.polyline(pts), n_leg, seed + 10 + k, closed=False, jitter=0.008,
                                     arc=0.8, radius=0.015))
    for k, pts in enumerate((FRONT_ARM, BACK_ARM)):
        d.add("arms", G.rough(G.polyline(pts), n_arm, seed + 20 + k, closed=False, jitter=0.006, arc=0.85))
    return d


def turn(a, b):
    """Angle from the hip-to-ankle direction of leg ``a`` to that of ``b``."""
    va = (a[2][0] - a[0][0], a[2][1] - a[0][1])
    vb = (b[2][0] - b[0][0], b[2][1] - b[0][1])
    return math.atan2(vb[1], vb[0]) - math.atan2(va[1], va[0])


def raise_body(g, obj, frame, ids, dy):
    """Split at ``frame`` and move the body and arms of the breakdown up by ``dy``."""
    g.select(obj, "Walk", frame)
    g.op("split_interval", frame=frame)
    for part in ("body", "arms"):
        e = g.model(obj, "Walk").embedding(ids[part])
        pts = e.keys[e.key_index(frame)].strokes.points
        c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        g.shift_box(obj, "Walk", frame - 1, center=(c[0], c[1] + dy), eid=ids[part])


def passing(g, obj, frame, ids, support, swing):
    """Split at the passing position and pose it: body up, support leg straight, swing leg bent."""
    raise_body(g, obj, frame, ids, PASS_RISE)
    before = frame - 1
    for part, rest, pose in ((support, FRONT_LEG, SUPPORT), (swing, BACK_LEG, SWING)):
        eid = ids[part]
        # points on the leg's strokes (the lattice covers the strokes, not their very ends)
        top = (rest[0][0] + 0.1 * (rest[1][0] - rest[0][0]), rest[0][1] + 0.1 * (rest[1][1] - rest[0][1]))
        hip = (top[0], top[1] + PASS_RISE)
        g.activate(obj, "Walk", before, eid)
        # the hip pinned under the raised body, then the knee and the foot dragged
        drags = [(top, hip), (rest[1], pose["knee"]), (rest[2], pose["foot"])]
        g.drag_points(obj, "Walk", eid, frame, drags)


def extremes(g, name):
    """The walker's two extremes (the first again at the end of the cycle), divided into
    the same four embeddings, each part registered onto its pose in the next extreme:
    (object, {frame: Drawing}, {frame: {part: embedding id}})."""
    obj = g.new_object(name)
    g.ground(obj, 0.0, -0.8, 0.9)
    f1, f2, f3 = 1, 1 + STEP, 1 + 2 * STEP
    draws = {f1: walker("left", 41), f2: walker("right", 42, (5, 3, 2, 4)), f3: None}
    draws[f3] = draws[f1]                              # the cycle: the first extreme again
    for f, d in draws.items():
        g.draw_key(obj, "Walk", f, d.strokes())
    g.select(obj, "Walk", 1)
    g.op("animate_layer")
    g.op("move_boundary", frame=f3 + STEP, new_frame=f3 + 1)    # the cycle ends on its first drawing

    # four embeddings per extreme (before registering onto them: see flour_sack.py)
    ids = {}
    for f in (f1, f2):
        ids[f] = {"body": g.embedding_ids(obj, "Walk", f)[0]}
        for part in ("arms", "leg_left", "leg_right"):
            g.select_strokes(obj, "Walk", f, draws[f].indices(part))
            g.select(obj, "Walk", f)
            g.op("new_embedding")
            ids[f][part] = obj.transient_state.active_embedding_id
        g.clear_selection(obj, "Walk", f)

    for f, nxt in ((f1, f2), (f2, f3)):
        front, back = legs(f)
        for part, angle in (("body", None), ("arms", None), (front, turn(FRONT_LEG, BACK_LEG)),
                            (back, turn(BACK_LEG, FRONT_LEG))):
            g.place_and_register(obj, "Walk", f, eid=ids[f][part], destination=draws[nxt].indices(part),
                                 angle=angle, prealign='NONE', rigidity=10)
    return obj, draws, ids


def legs(f):
    """(front leg, back leg) of the step starting at extreme ``f``."""
    return ("leg_left", "leg_right") if f == 1 else ("leg_right", "leg_left")


def build(g, args):
    obj, draws, ids = extremes(g, "Walker")
    f1, f2, f3 = 1, 1 + STEP, 1 + 2 * STEP
    for f in (f1, f2):
        # the passing position: the front leg now supports, the back one swings through
        front, back = legs(f)
        passing(g, obj, f + STEP // 2, ids[f], support=front, swing=back)
        raise_body(g, obj, f + 3, ids[f], -DOWN)        # around it: the down position
        raise_body(g, obj, f + 9, ids[f], UP)           # and the up position

    m = g.model(obj, "Walk")
    notes = [f"embedding {e.id}: keys " + ", ".join(f"{k.frame} {k.kind.lower()}" for k in e.keys)
             + f" ({e.keys[0].strokes.n_strokes} strokes)" for e in m.embeddings]
    return {"objects": [obj], "notes": notes, "columns": 12, "frames": list(range(f1, f3)),
            "headings": ["EXTREMES 1, 13 (1 AGAIN AT 25, NOT SHOWN: THE CYCLE LOOPS); BREAKDOWNS 4, 7 (PASSING), 10, 16, 19, 22"]}


if __name__ == "__main__":
    G.exit_with(G.main(NAME, TITLE, build))
