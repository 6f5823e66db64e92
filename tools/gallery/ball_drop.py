# SPDX-License-Identifier: GPL-3.0-or-later
"""Gallery: the ball drop, three variants from one first key (paper Fig. 15).

One rough ball drawn high up (the same key drawing for all three), then,
by shift-and-trace with breakdowns (``transient.shift`` the next key's
lattice, ``transient.trace`` a breakdown there, ``transient.set_spacing``):

- light: ease-in on the fall, slightly stretched by the speed, a slight
  squash on contact, a high rebound with ease-out;
- heavy: strongly accelerated, no deformation at all, a low rebound and a
  second small hop;
- cartoony: a large stretch before and after contact and a large squash on
  it (squash and stretch), a middle rebound.

    python tools/gallery/ball_drop.py [--small] [--out DIR]
    blender -b --python tools/gallery/ball_drop.py -- [--small] [--out DIR]
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gallery_common as G  # noqa: E402

NAME = "ball_drop"
TITLE = "BALL DROP (FIG. 15): ONE FIRST KEY, THREE SEQUENCES OF TRACED BREAKDOWNS"
GROUND_Y = -1.0
START = (-0.9, 1.45)
RADIUS = 0.32
#: Every variant ends (holds its last drawing) at this frame.
END = 33

#: Per variant: the fall (frames, spacing strength), then the breakdowns as
#: (frames after the previous one, size (sx, sy) relative to the first key,
#: x drift, height of the bottom above the ground as a fraction of the drop
#: or None for on the ground, spacing preset of the segment leading there).
VARIANTS = {
    "Light": dict(fall=(12, 'EASE_IN', 1.0), contact=(0.94, 1.07), steps=[
        (2, (1.1, 0.9), 0.30, None, 'LINEAR'),          # slight squash
        (2, (0.95, 1.06), 0.36, 0.05, 'LINEAR'),        # leaving, slightly stretched
        (12, (1.0, 1.0), 0.75, 0.8, 'EASE_OUT'),        # high rebound
    ]),
    "Heavy": dict(fall=(9, 'EASE_IN', 2.5), contact=(1.0, 1.0), steps=[
        (3, (1.0, 1.0), 0.32, 0.16, 'EASE_OUT'),        # low rebound
        (3, (1.0, 1.0), 0.36, None, 'EASE_IN'),         # down again
        (2, (1.0, 1.0), 0.40, 0.04, 'EASE_OUT'),        # a last small hop
        (2, (1.0, 1.0), 0.42, None, 'EASE_IN'),         # at rest
    ]),
    "Cartoony": dict(fall=(11, 'EASE_IN', 1.0), contact=(0.7, 1.45), steps=[
        (2, (1.65, 0.55), 0.30, None, 'LINEAR'),        # large squash
        (2, (0.72, 1.45), 0.40, 0.08, 'LINEAR'),        # large stretch leaving the ground
        (3, (0.95, 1.05), 0.55, 0.35, 'EASE_OUT'),      # round again on the way up
        (8, (1.0, 1.0), 0.85, 0.6, 'EASE_OUT'),         # rebound
    ]),
}


def first_key(seed=4):
    """The rough ball (7 overlapping jittered strokes) every variant starts from."""
    import drawings as D
    ball = D.rough_ball(START, RADIUS, seed=seed, n_strokes=7)
    return ball.with_point_attr("radius", ball.point_attrs["radius"] * 1.6)


def variant(g, name, spec, key):
    obj = g.new_object(name)
    g.ground(obj, GROUND_Y, START[0] - 0.5, START[0] + 1.6)
    g.draw_key(obj, "Ball", 1, key)
    g.select(obj, "Ball", 1)
    g.op("animate_layer")                            # one static embedding, frames 1..13
    length, preset, strength = spec["fall"]
    if 1 + length != 13:
        g.op("move_boundary", frame=13, new_frame=1 + length)
    drop = (START[1] - RADIUS) - GROUND_Y
    frame, x0 = 1, START[0]
    g.shift_box(obj, "Ball", frame, spec["contact"], center=(x0 + 0.25, 0.0), bottom=GROUND_Y)
    g.op("set_spacing", preset=preset, strength=strength)
    frame += length
    for i, (n, size, dx, height, seg_preset) in enumerate(spec["steps"]):
        g.op("trace", mode='BREAKDOWN', length=n)    # the drawing at `frame` becomes a breakdown
        bottom = GROUND_Y if height is None else GROUND_Y + height * drop
        g.shift_box(obj, "Ball", frame, size, center=(x0 + dx, 0.0), bottom=bottom)
        if seg_preset != 'LINEAR':
            g.op("set_spacing", preset=seg_preset, strength=1.0)
        frame += n
    g.op("trace", mode='BREAKDOWN', length=max(1, END - frame))   # hold the last drawing
    return obj


def build(g, args):
    key = first_key()
    objects = [variant(g, name, spec, key) for name, spec in VARIANTS.items()]
    notes = []
    for o in objects:
        e = g.model(o, "Ball").embeddings[0]
        notes.append(f"{o.name}: keys " + ", ".join(f"{k.frame} {k.kind.lower()}" for k in e.keys))
    return {"objects": objects, "notes": notes, "columns": 11,
            "headings": ["(A) LIGHT: EASE IN, SLIGHT DEFORMATION, HIGH REBOUND",
                         "(B) HEAVY: ACCELERATED, NO DEFORMATION, LOW REBOUND",
                         "(C) CARTOONY: LARGE SQUASH AND STRETCH"]}


if __name__ == "__main__":
    G.exit_with(G.main(NAME, TITLE, build))
