# SPDX-License-Identifier: GPL-3.0-or-later
"""Gallery: the bowing walk, from the walk cycle's extremes with one constrained trajectory
(paper Fig. 16b).

The same two extremes and the same four embeddings as ``walk_cycle.py``
(Fig. 16a), registered the same way; then, instead of three breakdowns per
step, a very different animation:

- one breakdown per step (``transient.split_interval`` at the passing
  position) where the body and the arms are turned forward about the hips
  (``transient.shift``): the walker bows down between the steps;
- the hips of the body are constrained to stay on the legs (a straight
  guide stroke sketched into their trajectory, ``transient.sketch_trajectory``);
- the head is constrained (``transient.add_constraint`` on the body): its
  trajectory is shaped into a bowing arc with its Bézier handles
  (``transient.edit_trajectory``): a loop, the head swinging forward and
  over the top as it bows down, and back underneath as it rises; it is chained into the next step's body
  (``transient.chain_constraint``), whose trajectory is picked
  (``transient.select_constraint``) and shaped the same way.

The trajectory and the head's position at each inbetween are drawn on a
plain "Trajectories" layer. Extra checks: the head follows its trajectory
at every inbetween, and it moves differently from the same walk without
the constraint (a copy of the model with it removed).

    python tools/gallery/walk_bowing.py [--small] [--out DIR]
    blender -b --python tools/gallery/walk_bowing.py -- [--small] [--out DIR]
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gallery_common as G  # noqa: E402
import walk_cycle as W  # noqa: E402

NAME = "walk_bowing"
TITLE = "BOWING WALK (FIG. 16B): THE WALK CYCLE'S EXTREMES, 1 BREAKDOWN PER STEP, A CONSTRAINED HEAD"
#: The bow at the passing position: turned forward about the hips (radians), lowered by.
BOW, BOW_DROP = -math.radians(38), 0.04
#: The head and the hips (centres of their outlines in the extremes, ``walk_cycle.walker``).
HEAD, HIPS = (0.1, 1.95), (0.0, 0.99)
#: The head's trajectory handles, offsets from each segment's endpoints (drawing plane):
#: down to the bow, forward and up first, dropping into the bow from above; back up,
#: back and down first, rising into the extreme from below.
HANDLES = (((0.45, 0.15), (0.15, 0.3)), ((-0.2, -0.15), (0.05, -0.25)))
#: Limits of the checks (fractions of the drawing's size): on the trajectory, off the free path.
ON_PATH, OFF_FREE = 1e-3, 0.02


def bow(g, obj, frame, ids):
    """Split at ``frame`` and turn the body and the arms of the breakdown forward about the hips."""
    import numpy as np
    g.select(obj, "Walk", frame)
    g.op("split_interval", frame=frame)
    hip = g.point_at_key(obj, "Walk", ids["body"], frame, W.HIP)
    ca, sa = math.cos(BOW), math.sin(BOW)
    R = np.array([[ca, -sa], [sa, ca]])
    for part in ("body", "arms"):
        g.activate(obj, "Walk", frame - 1, ids[part])
        e = g.model(obj, "Walk").embedding(ids[part])
        c = e.keys[e.key_index(frame)].V.mean(axis=0)       # Shift turns about the lattice centre
        offset = hip + R @ (c - hip) - c + np.array([0.0, -BOW_DROP])
        g.op("shift", offset=tuple(map(float, offset)), angle=float(BOW), scale=(1.0, 1.0))


def hold_hips(g, obj, frame, eid):
    """Constrain the hips of the body (embedding ``eid``, the step starting at ``frame``)
    and make each segment's trajectory the straight line between the keys (a straight
    guide sketched, ``transient.sketch_trajectory``): the hips stay on the legs while the
    head swings."""
    import numpy as np
    g.activate(obj, "Walk", frame, eid)
    g.op("add_constraint", location=HIPS)
    cid = g.active_constraint(obj, eid)
    for s, at in enumerate((frame, frame + W.STEP // 2)):
        tr = g.model(obj, "Walk").embedding(eid).constraint(cid).trajectories[s]
        g.sketch_trajectory(obj, "Walk", at, eid, tr.start + (tr.end - tr.start) * np.linspace(0, 1, 12)[:, None])


def head_trajectory(g, obj, frame, eid):
    """Shape the head's trajectory of the step starting at ``frame`` into the bowing arc
    (:data:`HANDLES`: both handles of each segment, from its endpoints). The path makes a
    loop, over the top on the way down and underneath on the way back, so the handles are
    free (not aligned): it turns a corner at the breakdown and at the extremes."""
    import numpy as np
    m = g.model(obj, "Walk")
    c = m.embedding(eid).constraint(g.active_constraint(obj, eid))
    for s, (at, (leave, arrive)) in enumerate(zip((frame, frame + W.STEP // 2), HANDLES)):
        tr = c.trajectories[s]
        g.activate(obj, "Walk", at, eid)
        g.op("edit_trajectory", start_handle=tuple(map(float, tr.start + np.array(leave))),
             end_handle=tuple(map(float, tr.end + np.array(arrive))), aligned=False)


def head_path(m, ids, cids, frames):
    """{frame: (head position, position on its trajectory)} over inbetweens ``frames``."""
    out = {}
    for f in frames:
        key = max(k for k in ids if k <= f)
        e = m.embedding(ids[key]["body"])
        s = e.segment_at(f)
        c = e.constraint(cids[key])
        t = e.segments[s].spacing(f)
        out[f] = (m.constraint_point(e.id, c.id, f), c.trajectories[s](t))
    return out


def build(g, args):
    import numpy as np
    obj, draws, ids = W.extremes(g, "Bowing")
    f1, f2, f3 = 1, 1 + W.STEP, 1 + 2 * W.STEP
    for f in (f1, f2):
        bow(g, obj, f + W.STEP // 2, ids[f])

    # the hips held where the keys put them (a straight guide sketched into their trajectory),
    # then the head: constrained, on a bowing arc, chained into the next step
    m_free = g.model(obj, "Walk").copy()                # the walk as it is, for the comparison
    for f in (f1, f2):
        hold_hips(g, obj, f, ids[f]["body"])
    cids = {}
    g.activate(obj, "Walk", f1, ids[f1]["body"])
    g.op("add_constraint", location=HEAD)
    cids[f1] = g.active_constraint(obj, ids[f1]["body"])
    g.activate(obj, "Walk", f1 + W.STEP // 2, ids[f1]["body"])   # the last segment: its end key is 13
    g.op("chain_constraint", use_g1=False)          # the head turns a corner there: no G1
    head_trajectory(g, obj, f1, ids[f1]["body"])
    g.activate(obj, "Walk", f2, ids[f2]["body"])
    g.op("select_constraint", location=tuple(map(float, g.model(obj, "Walk").constraint_point(
        ids[f1]["body"], cids[f1], f2))))
    cids[f2] = g.active_constraint(obj, ids[f2]["body"])
    head_trajectory(g, obj, f2, ids[f2]["body"])
    obj.data.layers.remove(obj.data.layers["Guide"])

    frames = list(range(f1, f3))
    g.draw_trajectories(obj, "Walk", frames)

    # checks: on its trajectory at every inbetween, and not the walk without the constraint
    m = g.model(obj, "Walk")
    inbetweens = [f for f in frames if f not in (f1, f2, f1 + W.STEP // 2, f2 + W.STEP // 2)]
    size = float(np.max(np.ptp(draws[f1].strokes().points, axis=0)))
    on = head_path(m, ids, cids, inbetweens)
    dev = {f: float(np.hypot(*(p - q))) / size for f, (p, q) in on.items()}
    free = {}
    for f in inbetweens:
        key = max(k for k in ids if k <= f)
        e = m_free.embedding(ids[key]["body"])
        rest = m.embedding(ids[key]["body"]).constraint(cids[key])
        V, _ = m_free.lattice_at(e, e.segment_at(f), f)
        free[f] = float(np.hypot(*(on[f][0] - e.constraint_position(rest, V)))) / size
    far = max(free, key=free.get)
    checks = [
        ("head on its trajectory", max(dev.values()) <= ON_PATH,
         f"largest distance of the constrained head from its trajectory over {len(inbetweens)} inbetweens "
         f"{max(dev.values()):.1e} x the drawing's size (limit {ON_PATH:g})"),
        ("head bows off the free walk", free[far] >= OFF_FREE,
         f"largest distance from where the head goes without the constraint {free[far]:.3f} x the "
         f"drawing's size (frame {far}; at least {OFF_FREE:g})"),
    ]
    notes = [f"embedding {e.id}: keys " + ", ".join(f"{k.frame} {k.kind.lower()}" for k in e.keys)
             + f" ({e.keys[0].strokes.n_strokes} strokes)"
             + "".join(f", constraint {c.id}" + (" chained" if c.chain_prev else "")
                       + (" edited" if any(c.edited) else "") for c in e.constraints)
             for e in m.embeddings]
    return {"objects": [obj], "notes": notes, "columns": 12, "frames": frames, "checks": checks,
            "headings": ["EXTREMES 1, 13; BREAKDOWNS 7, 19 (BOWED); BLUE: THE HEAD'S PATH, RED: EACH FRAME"]}


if __name__ == "__main__":
    G.exit_with(G.main(NAME, TITLE, build))
