# SPDX-License-Identifier: GPL-3.0-or-later
"""The articulated arm of the paper's Fig. 13 (no bpy): an upper arm and a
forearm meeting at the elbow, drawn in any pose.

Each part is a rough outline around its bone plus one *bone stroke* along
it; the forearm's bone stroke starts exactly at the elbow where the upper
arm's ends, so "the forearm stays connected at the elbow" is measured on
those two stroke points (:func:`elbow_gap`).  Tests and the gallery build
their scenes from :func:`arm_pose`.
"""

import numpy as np

import drawings

UPPER, FORE = 1.0, 0.8          # bone lengths (the arm's length is their sum)
WIDTH_UPPER, WIDTH_FORE = 0.2, 0.16
ARM_LENGTH = UPPER + FORE


def _capsule(a, b, width):
    """s in [0, 1] -> points around the capsule of bone a -> b (closed)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.hypot(*(b - a))
    n = np.array([-d[1], d[0]])
    r = width / 2
    th = np.linspace(np.pi / 2, -np.pi / 2, 12)[:, None]
    along = np.linspace(0.0, 1.0, 20)[:, None]
    ring = np.concatenate([a + r * n + along * (b - a),
                           b + r * (np.cos(th) * d + np.sin(th) * n),
                           b - r * n + along * (a - b),
                           a - r * (np.cos(th) * d + np.sin(th) * n)])
    return drawings._polyline_curve(ring, closed=True)


def joints(shoulder_angle=0.0, elbow_angle=0.0, shoulder=(0.0, 0.0)):
    """(shoulder, elbow, wrist) (3, 2) of a pose: the upper arm turned by
    ``shoulder_angle`` from +x, the forearm by ``elbow_angle`` more (radians)."""
    s = np.asarray(shoulder, float)
    e = s + UPPER * np.array([np.cos(shoulder_angle), np.sin(shoulder_angle)])
    a = shoulder_angle + elbow_angle
    w = e + FORE * np.array([np.cos(a), np.sin(a)])
    return np.stack([s, e, w])


def arm_pose(shoulder_angle=0.0, elbow_angle=0.0, seed=0, jitter=0.004, n_outline=4):
    """The arm in a pose: (Strokes, number of upper-arm strokes).

    Strokes in order: the upper arm's outline strokes, its bone stroke
    (shoulder -> elbow), the forearm's outline strokes, its bone stroke
    (elbow -> wrist).  The bone strokes are exact straight lines.
    """
    rng = np.random.default_rng(seed)
    s, e, w = joints(shoulder_angle, elbow_angle)
    polylines, radii = [], []
    for a, b, width in ((s, e, WIDTH_UPPER), (e, w, WIDTH_FORE)):
        pl, rr = drawings.rough_contour(_capsule(a, b, width), n_outline, rng, jitter=jitter,
                                        spacing=0.02, arc=0.35)
        polylines += pl
        radii += rr
        bone = a + np.linspace(0.0, 1.0, 21)[:, None] * (b - a)
        polylines.append(bone)
        radii.append(np.full(len(bone), 0.008))
    return drawings.to_strokes(polylines, radii), n_outline + 1


def bone_ends(strokes, n_upper):
    """(upper arm's bone end at the elbow, forearm's bone start at the elbow),
    from strokes ordered as :func:`arm_pose` makes them (or a carried copy)."""
    off = strokes.offsets
    upper_end = strokes.points[off[n_upper] - 1]
    fore_start = strokes.points[off[strokes.n_strokes - 1]]
    return upper_end, fore_start


def elbow_gap(upper, fore):
    """Distance between the upper arm's and the forearm's bone strokes at the
    elbow, as a fraction of the arm's length: ``upper`` and ``fore`` are the
    two parts' strokes (each as :func:`arm_pose` orders its part: outline
    strokes then the bone stroke)."""
    p = upper.points[upper.offsets[-1] - 1]       # the upper bone's last point
    q = fore.points[fore.offsets[-2]]              # the forearm bone's first point
    return float(np.hypot(*(p - q))) / ARM_LENGTH
