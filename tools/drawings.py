# SPDX-License-Identifier: GPL-3.0-or-later
"""Seeded rough drawings for tests, benchmarks and demos (no bpy).

Rough key drawings are made the way an animator sketches: every contour is
gone over with several short, overlapping, jittery strokes whose pressure
(radius) varies along the stroke.
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import devpkg  # noqa: E402

devpkg.load()
from transient_embeddings.core.strokes import Strokes  # noqa: E402


def rough_contour(curve, n_strokes, rng, jitter=0.01, spacing=0.02, closed=True, arc=0.45,
                  radius=0.012):
    """Strokes going over ``curve(s)`` (s in [0, 1] -> (n, 2)) roughly.

    Each stroke covers a random sub-arc of relative length ~``arc``; points
    are ``spacing`` apart on average, displaced by a smooth noise of size
    ``jitter``.
    """
    dense = curve(np.linspace(0, 1, 400))
    total = np.sum(np.hypot(*np.diff(dense, axis=0).T))
    polylines, radii = [], []
    for i in range(n_strokes):
        a0 = (i / n_strokes + rng.uniform(-0.05, 0.05)) if closed else rng.uniform(0, 1 - arc)
        length = arc * rng.uniform(0.7, 1.3)
        n = max(2, int(length * total / spacing))
        s = a0 + np.linspace(0, length, n)
        s = np.mod(s, 1.0) if closed else np.clip(s, 0, 1)
        p = curve(s)
        phase = rng.uniform(0, 2 * np.pi, 2)
        wob = np.stack([np.sin(7 * s * np.pi + phase[0]), np.cos(5 * s * np.pi + phase[1])], 1)
        p = p + jitter * (wob + 0.3 * rng.standard_normal(p.shape))
        polylines.append(p)
        radii.append(radius * (0.4 + 0.6 * np.sin(np.linspace(0.15, np.pi - 0.15, n))))
    return polylines, radii


def _ellipse(c, ax, ay, rot=0.0):
    c = np.asarray(c, float)
    R = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])

    def f(s):
        s = np.asarray(s) * 2 * np.pi
        return c + np.stack([ax * np.cos(s), ay * np.sin(s)], 1) @ R.T
    return f


def _polyline_curve(pts, closed=False):
    pts = np.asarray(pts, float)
    if closed:
        pts = np.concatenate([pts, pts[:1]])
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0], np.cumsum(seg)]) / seg.sum()

    def f(s):
        s = np.asarray(s, float)
        return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], 1)
    return f


def to_strokes(polylines, radii, opacity=1.0, material=0):
    s = Strokes.from_polylines(polylines)
    r = np.concatenate(radii).astype(np.float32)
    n = s.n_points
    return Strokes(s.points, s.offsets,
                   {"radius": r, "opacity": np.full(n, opacity, np.float32),
                    "depth": np.zeros(n, np.float32)},
                   {"material_index": np.full(s.n_strokes, material, np.int32),
                    "cyclic": np.zeros(s.n_strokes, bool)})


def rough_ball(center=(0.0, 0.0), radius=0.5, squash=1.0, seed=0, n_strokes=6):
    """A rough circle (a ball), ``squash`` < 1 flattens it vertically."""
    rng = np.random.default_rng(seed)
    pl, rr = rough_contour(_ellipse(center, radius / np.sqrt(squash), radius * squash),
                           n_strokes, rng, jitter=0.012 * radius, spacing=0.03 * radius,
                           arc=0.35)
    return to_strokes(pl, rr)


def rough_fish(scale=1.0, seed=0, strokes_per_part=(14, 6, 4, 5, 5), bend=0.0, offset=(0, 0),
               angle=0.0, spacing=0.02):
    """A rough fish: body, tail, eye, two fins; ``bend`` curls it, ``angle``
    turns it about the origin (radians), then ``offset`` moves it."""
    rng = np.random.default_rng(seed)
    n_body, n_tail, n_eye, n_fin1, n_fin2 = strokes_per_part
    parts = [
        (_ellipse((0, 0), 1.0, 0.45), n_body, True, 0.4),
        (_polyline_curve([(0.95, 0), (1.6, 0.45), (1.5, 0), (1.6, -0.45)], closed=True), n_tail, True, 0.45),
        (_ellipse((-0.55, 0.1), 0.09, 0.09), n_eye, True, 0.6),
        (_polyline_curve([(-0.1, 0.42), (0.25, 0.75), (0.45, 0.38)]), n_fin1, False, 0.7),
        (_polyline_curve([(0.0, -0.42), (0.3, -0.7), (0.4, -0.4)]), n_fin2, False, 0.7),
    ]
    pl, rr = [], []
    for curve, n, closed, arc in parts:
        if n <= 0:
            continue
        p, r = rough_contour(curve, n, rng, jitter=0.012, spacing=spacing, closed=closed, arc=arc)
        pl += p
        rr += r
    pl = [scale * bend_points(p, bend) for p in pl]
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    pl = [p @ R.T + np.asarray(offset, float) for p in pl]
    return to_strokes(pl, [r * scale for r in rr])


def bend_points(p, bend):
    """Bend points along x: y += bend * x² (a smooth non-rigid deformation)."""
    if bend == 0:
        return p
    q = p.copy()
    q[:, 1] += bend * p[:, 0] ** 2
    return q


def table1_drawing(seed=1):
    """The paper's Table 1 case: 284 rough strokes (11,386 points).

    With cell size :data:`TABLE1_CELL` the lattice has about 753 cells.
    """
    per = (120, 60, 24, 40, 40)
    return rough_fish(scale=1.0, seed=seed, strokes_per_part=per, spacing=0.03)


#: Cell size that gives the Table 1 drawing a lattice of about 753 cells.
TABLE1_CELL = 0.054


def second_key(strokes, seed=5, split_prob=0.0):
    """The benchmarks' second key of a drawing: bent (:func:`bend_points`, 0.12),
    moved by (0.3, 0.1) and stroked again (:func:`restroke`)."""
    return restroke(strokes.with_points(bend_points(strokes.points, 0.12) + [0.3, 0.1]), seed=seed,
                    split_prob=split_prob)


def as_stored(strokes):
    """``strokes`` with its points rounded to float32, as Blender stores them (what
    the operators read back)."""
    return strokes.with_points(strokes.points.astype(np.float32).astype(np.float64))


def table1_keys(stored=True):
    """The Table 1 keys of the benchmarks: :func:`table1_drawing` and its
    :func:`second_key`, with ``stored`` rounded as Blender stores them (:func:`as_stored`)."""
    a = table1_drawing()
    b = second_key(a)
    return (as_stored(a), as_stored(b)) if stored else (a, b)


def restroke(strokes, seed=0, jitter=0.01, split_prob=0.3, reverse_prob=0.5, resample=1.3):
    """The same drawing stroked again: strokes split, reversed, re-segmented
    (different point spacing) and jittered; a different stroke count."""
    rng = np.random.default_rng(seed)
    out, radii = [], []
    for i in range(strokes.n_strokes):
        p = strokes.points[strokes.offsets[i]:strokes.offsets[i + 1]]
        if len(p) < 2:
            continue
        seg = np.hypot(*np.diff(p, axis=0).T)
        cum = np.concatenate([[0], np.cumsum(seg)])
        n = max(2, int(len(p) / resample))
        s = np.linspace(0, cum[-1], n)
        q = np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], 1)
        q = q + jitter * rng.standard_normal(q.shape)
        pieces = [q]
        if len(q) > 6 and rng.random() < split_prob:
            k = rng.integers(3, len(q) - 3)
            pieces = [q[:k + 1], q[k:]]
        for piece in pieces:
            if rng.random() < reverse_prob:
                piece = piece[::-1]
            out.append(piece)
            radii.append(np.full(len(piece), 0.01))
    return to_strokes(out, radii)
