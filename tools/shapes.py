# SPDX-License-Identifier: GPL-3.0-or-later
"""Seeded rough shapes with known rotational symmetry (tests of Register's
no-spin rule, SPEC F4; no bpy).

Each shape is drawn the way an animator sketches it (:func:`drawings.rough_contour`:
several overlapping jittery strokes per contour), about 1 unit wide and
centred on the origin.  :data:`SYMMETRY` gives the order n of each shape's
rotation group C_n (1: trivial, 2: a half turn maps it onto itself, 0: any
turn does, the circle); :func:`smallest_equivalent` is the smallest turn
equivalent to a given one under it.
"""

import numpy as np

import drawings as D

#: Jitter of every shape, relative to its 1-unit size.
JITTER = 0.012


def _arc(c, r, a0, a1):
    """Curve s in [0, 1] -> the arc of centre c, radius r from angle a0 to a1 (radians)."""
    c = np.asarray(c, float)

    def f(s):
        a = a0 + (a1 - a0) * np.asarray(s, float)
        return c + r * np.stack([np.cos(a), np.sin(a)], 1)
    return f


def _stadium(half_length, radius):
    """Closed curve of a capsule (two half circles joined by straight sides)."""
    n = 200
    a = np.linspace(-np.pi / 2, np.pi / 2, n)
    right = np.stack([half_length + radius * np.cos(a), radius * np.sin(a)], 1)
    return D._polyline_curve(np.concatenate([right, -right]), closed=True)


def _rounded_rectangle(w, h, r):
    n = 40
    pts = []
    for (cx, cy), a0 in (((w / 2 - r, h / 2 - r), 0.0), ((-w / 2 + r, h / 2 - r), np.pi / 2),
                         ((-w / 2 + r, -h / 2 + r), np.pi), ((w / 2 - r, -h / 2 + r), 1.5 * np.pi)):
        a = np.linspace(a0, a0 + np.pi / 2, n)
        pts.append(np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], 1))
    return D._polyline_curve(np.concatenate(pts), closed=True)


def _egg():
    """Closed egg: one end fuller than the other (no rotational symmetry)."""
    def f(s):
        a = 2 * np.pi * np.asarray(s, float)
        x = 0.5 * np.cos(a)
        return np.stack([x, 0.32 * np.sin(a) * (1 + 0.35 * np.cos(a))], 1)
    return f


# name -> (list of (curve, closed, strokes over it), symmetry order)
def _parts(name):
    line = D._polyline_curve
    if name == "ellipse":
        return [(D._ellipse((0, 0), 0.5, 0.3), True, 6)], 2
    if name == "circle":
        return [(D._ellipse((0, 0), 0.4, 0.4), True, 6)], 0
    if name == "capsule":
        return [(_stadium(0.3, 0.18), True, 6)], 2
    if name == "rounded_rectangle":
        return [(_rounded_rectangle(1.0, 0.6, 0.12), True, 7)], 2
    if name == "O":
        return [(D._ellipse((0, 0), 0.35, 0.5), True, 5), (D._ellipse((0, 0), 0.2, 0.34), True, 4)], 2
    if name == "H":
        return [(line([(-0.3, -0.5), (-0.3, 0.5)]), False, 3), (line([(0.3, -0.5), (0.3, 0.5)]), False, 3),
                (line([(-0.3, 0.0), (0.3, 0.0)]), False, 2)], 2
    if name == "S":
        return [(_arc((0, 0.22), 0.25, 0.1 * np.pi, 1.5 * np.pi), False, 3),
                (_arc((0, -0.22), 0.25, 1.1 * np.pi, 2.5 * np.pi), False, 3)], 2
    if name == "F":
        return [(line([(-0.25, -0.5), (-0.25, 0.5)]), False, 3), (line([(-0.25, 0.5), (0.3, 0.5)]), False, 2),
                (line([(-0.25, 0.05), (0.15, 0.05)]), False, 2)], 1
    if name == "egg":
        return [(_egg(), True, 6)], 1
    raise KeyError(name)


#: Every shape's rotation group order (1 trivial, 2 the half turn, 0 any turn).
SYMMETRY = {n: _parts(n)[1] for n in ("ellipse", "circle", "capsule", "rounded_rectangle", "O", "H", "S",
                                      "F", "egg")}


def rough_shape(name, seed):
    """The shape ``name`` drawn roughly (Strokes), seed ``seed``: each contour
    gone over with several overlapping jittery strokes."""
    rng = np.random.default_rng(seed)
    polylines, radii = [], []
    for curve, closed, n in _parts(name)[0]:
        if closed:
            pl, rr = D.rough_contour(curve, n, rng, jitter=JITTER, spacing=0.015, arc=0.35)
        else:
            pl, rr = _rough_line(curve, n, rng)
        polylines += pl
        radii += rr
    return D.to_strokes(polylines, radii)


def _rough_line(curve, n_strokes, rng, spacing=0.015):
    """An open line gone over end to end by ``n_strokes`` jittery strokes (each
    stops within 5% of either end), so the drawing keeps the line's symmetry."""
    total = np.sum(np.hypot(*np.diff(curve(np.linspace(0, 1, 400)), axis=0).T))
    polylines, radii = [], []
    for _ in range(n_strokes):
        a, b = rng.uniform(0.0, 0.05), rng.uniform(0.95, 1.0)
        n = max(2, int((b - a) * total / spacing))
        s = np.linspace(a, b, n)
        phase = rng.uniform(0, 2 * np.pi, 2)
        wob = np.stack([np.sin(3 * s * np.pi + phase[0]), np.cos(2 * s * np.pi + phase[1])], 1)
        polylines.append(curve(s) + JITTER * (wob + 0.3 * rng.standard_normal((n, 2))))
        radii.append(0.012 * (0.4 + 0.6 * np.sin(np.linspace(0.15, np.pi - 0.15, n))))
    return polylines, radii


def smallest_equivalent(turn_deg, order):
    """The smallest turn (degrees, in (-180, 180]) equivalent to ``turn_deg`` under C_order
    (0: every turn is equivalent, so 0)."""
    if order == 0:
        return 0.0
    step = 360.0 / order
    t = (turn_deg + step / 2) % step - step / 2
    return 180.0 if np.isclose(t, -180.0) else float(t)
