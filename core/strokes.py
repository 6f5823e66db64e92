# SPDX-License-Identifier: GPL-3.0-or-later
"""Strokes as struct-of-arrays (§6 "Strokes & lattices").

A set of S polylines with N points in all is held as

``points`` : (N, 2) float64
    Positions in the drawing plane.
``offsets`` : (S + 1,) int64
    Stroke ``s`` owns ``points[offsets[s]:offsets[s + 1]]``; ``offsets[0] == 0``
    and ``offsets[-1] == N``.  Strokes may be empty (zero points).
``point_attrs`` : dict of str -> (N, ...) array
    Any per-point attribute carried along unchanged (``radius``, ``opacity``,
    ``depth`` — the out-of-plane coordinate —, ``vertex_color`` (N, 4), ...).
``stroke_attrs`` : dict of str -> (S, ...) array
    Any per-stroke attribute (``material_index``, ``cyclic``, caps, ...).

Nothing here loops over points in Python.
"""

import numpy as np

from .errors import StrokeError

#: Names with a meaning for the engine.  ``radius`` is what cross-fading
#: scales (§6 "Cross-fading": thickness, not opacity).
RADIUS = "radius"
OPACITY = "opacity"
CYCLIC = "cyclic"

#: Fill values used when concatenating strokes that lack an attribute.
DEFAULTS = {RADIUS: 0.01, OPACITY: 1.0, CYCLIC: False}


def _extra_points(dx, dy, spacing):
    """(M,) int64 ``max(ceil(hypot(dx, dy) / spacing) - 1, 0)``: the points to add
    inside segments (dx, dy) so that gaps are at most ``spacing``.

    ``np.hypot`` is ~10x slower than a square root; ``sqrt(dx² + dy²)``
    differs from it by a few units in the last place, so the ceiling is
    taken from the square root wherever the quotient is not within 1e-12
    (relative) of an integer, and from ``np.hypot`` elsewhere: the same
    counts.  (Squares that overflow, or a spacing so small that underflowing
    ones would matter, take ``np.hypot`` everywhere.)
    """
    with np.errstate(over="ignore", under="ignore"):
        s2 = dx * dx
        s2 += dy * dy
    if spacing >= 1e-140 and s2.max() < 1e300:
        r = np.sqrt(s2, out=s2)
        r /= spacing
        lo = np.ceil(r * (1 - 1e-12))
        odd = np.flatnonzero(lo != np.ceil(r * (1 + 1e-12)))
        if len(odd):
            lo[odd] = np.ceil(np.hypot(np.take(dx, odd), np.take(dy, odd)) / spacing)
    else:
        lo = np.ceil(np.hypot(dx, dy) / spacing)
    return np.maximum(lo.astype(np.int64) - 1, 0)


class Strokes:
    """A struct-of-arrays set of polylines.

    Parameters
    ----------
    points : (N, 2) array_like of float
    offsets : (S + 1,) array_like of int
    point_attrs : dict of str -> (N, ...) array_like, optional
    stroke_attrs : dict of str -> (S, ...) array_like, optional
    validate : bool
        Check shapes, offsets and finiteness (raises :class:`StrokeError`).

    Examples
    --------
    >>> s = Strokes.from_polylines([[(0, 0), (1, 0)], [(0, 1), (1, 1), (2, 1)]])
    >>> s.n_strokes, s.n_points
    (2, 5)
    """

    __slots__ = ("points", "offsets", "point_attrs", "stroke_attrs")

    def __init__(self, points, offsets, point_attrs=None, stroke_attrs=None, validate=True):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        self.offsets = np.ascontiguousarray(offsets, dtype=np.int64).reshape(-1)
        self.point_attrs = {k: np.asarray(v) for k, v in (point_attrs or {}).items()}
        self.stroke_attrs = {k: np.asarray(v) for k, v in (stroke_attrs or {}).items()}
        if validate:
            self.validate()

    # -- construction -----------------------------------------------------
    @classmethod
    def empty(cls, like=None):
        """No stroke; with ``like``, the same attribute names and trailing shapes."""
        pa, sa = {}, {}
        if like is not None:
            pa = {k: np.zeros((0,) + v.shape[1:], v.dtype) for k, v in like.point_attrs.items()}
            sa = {k: np.zeros((0,) + v.shape[1:], v.dtype) for k, v in like.stroke_attrs.items()}
        return cls(np.zeros((0, 2)), np.zeros(1, np.int64), pa, sa)

    @classmethod
    def from_polylines(cls, polylines, radius=None, **point_attrs):
        """Build from a list of (n_i, 2) arrays; ``radius`` is a scalar or (N,)."""
        polylines = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in polylines]
        lengths = np.array([len(p) for p in polylines], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        points = np.concatenate(polylines) if polylines else np.zeros((0, 2))
        pa = {k: np.broadcast_to(np.asarray(v, float), (len(points),)).copy()
              for k, v in point_attrs.items()}
        pa[RADIUS] = np.broadcast_to(
            np.asarray(DEFAULTS[RADIUS] if radius is None else radius, float), (len(points),)).copy()
        return cls(points, offsets, pa)

    def validate(self):
        """Raise :class:`StrokeError` unless every array is consistent and finite."""
        o = self.offsets
        if o.ndim != 1 or len(o) < 1 or o[0] != 0:
            raise StrokeError("stroke offsets must start at 0")
        if np.any(np.diff(o) < 0):
            raise StrokeError("stroke offsets must be non-decreasing")
        if o[-1] != len(self.points):
            raise StrokeError(f"stroke offsets end at {o[-1]} but there are {len(self.points)} points")
        if not np.all(np.isfinite(self.points)):
            bad = int(np.count_nonzero(~np.isfinite(self.points).all(axis=1)))
            raise StrokeError(f"{bad} stroke point(s) have NaN or infinite coordinates")
        for k, v in self.point_attrs.items():
            if v.shape[:1] != (len(self.points),):
                raise StrokeError(f"point attribute '{k}' has {v.shape[:1]} rows, expected {len(self.points)}")
        for k, v in self.stroke_attrs.items():
            if v.shape[:1] != (self.n_strokes,):
                raise StrokeError(f"stroke attribute '{k}' has {v.shape[:1]} rows, expected {self.n_strokes}")
        return self

    # -- sizes and indices --------------------------------------------------
    @property
    def n_points(self):
        return len(self.points)

    @property
    def n_strokes(self):
        return len(self.offsets) - 1

    @property
    def lengths(self):
        """(S,) int64 number of points of each stroke."""
        return np.diff(self.offsets)

    @property
    def stroke_index(self):
        """(N,) int64 index of the stroke owning each point."""
        return np.repeat(np.arange(self.n_strokes, dtype=np.int64), self.lengths)

    def cyclic(self):
        """(S,) bool, False where the ``cyclic`` attribute is absent."""
        c = self.stroke_attrs.get(CYCLIC)
        return np.zeros(self.n_strokes, bool) if c is None else c.astype(bool)

    def segments(self, close_cyclic=True):
        """(M, 2) int64 point-index pairs of every stroke segment.

        Consecutive points of a stroke form a segment; a cyclic stroke with
        at least three points also closes its last point onto its first.
        """
        n = self.n_points
        if n < 2:
            return np.zeros((0, 2), np.int64)
        # points i and i + 1 share a stroke unless a stroke starts at i + 1
        same = np.ones(n - 1, bool)
        starts = self.offsets[1:-1]
        same[starts[(starts > 0) & (starts < n)] - 1] = False
        first = np.flatnonzero(same)
        seg = np.empty((len(first), 2), np.int64)
        seg[:, 0] = first
        np.add(first, 1, out=seg[:, 1])
        if close_cyclic:
            close = self.cyclic() & (self.lengths >= 3)
            if np.any(close):
                first = self.offsets[:-1][close]
                last = self.offsets[1:][close] - 1
                seg = np.concatenate([seg, np.stack([last, first], axis=1)])
        return seg

    def resampled_points(self, spacing):
        """(M, 2) points covering every segment with gaps at most ``spacing``.

        The stroke vertices come first, then extra points placed evenly inside
        each segment longer than ``spacing`` (registration destinations and
        lattice coverage use this, so a long segment is never skipped).
        Isolated points (one-point strokes) are kept.
        """
        if spacing <= 0 or not np.isfinite(spacing):
            raise StrokeError("resampling spacing must be a positive number")
        seg = self.segments()
        if len(seg) == 0:
            return self.points.copy()
        # np.take and per-column arithmetic: several times faster than fancy
        # indexing and operations on (M, 2) arrays broadcast against (M, 1)
        # or (2,) ones (numpy then loops over rows of two), with the same values
        pts = self.points
        px, py = pts[:, 0], pts[:, 1]
        s0, s1 = seg[:, 0], seg[:, 1]
        dx = np.take(px, s1) - np.take(px, s0)
        dy = np.take(py, s1) - np.take(py, s0)
        n_extra = _extra_points(dx, dy, spacing)
        total = int(n_extra.sum())
        if total == 0:
            return pts.copy()
        long = np.flatnonzero(n_extra)
        cnt = np.take(n_extra, long)
        owner = np.repeat(long, cnt)
        rank = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt) + 1
        w = rank / (np.take(n_extra, owner) + 1)
        i0, i1 = np.take(s0, owner), np.take(s1, owner)
        out = np.empty((len(pts) + total, 2))
        out[:len(pts)] = pts
        extra = out[len(pts):]
        w0 = 1 - w
        for c, pc in ((0, px), (1, py)):
            np.add(np.take(pc, i0) * w0, np.take(pc, i1) * w, out=extra[:, c])
        return out

    def bounds(self):
        """(2, 2) float64 ``[[xmin, ymin], [xmax, ymax]]``; raises on no points."""
        if self.n_points == 0:
            raise StrokeError("there are no stroke points")
        return np.stack([self.points.min(axis=0), self.points.max(axis=0)])

    def size(self):
        """Diagonal of the bounding box (0 for fewer than one point)."""
        if self.n_points == 0:
            return 0.0
        b = self.bounds()
        return float(np.hypot(*(b[1] - b[0])))

    # -- derived sets ---------------------------------------------------------
    def copy(self):
        return Strokes(self.points.copy(), self.offsets.copy(),
                       {k: v.copy() for k, v in self.point_attrs.items()},
                       {k: v.copy() for k, v in self.stroke_attrs.items()}, validate=False)

    def with_points(self, points):
        """Same strokes and attributes (shared, not copied) at new positions (N, 2)."""
        points = np.asarray(points, dtype=np.float64)
        if points.shape != self.points.shape:
            raise StrokeError(f"expected points of shape {self.points.shape}, got {points.shape}")
        return Strokes(points, self.offsets, self.point_attrs, self.stroke_attrs, validate=False)

    def with_point_attr(self, name, values):
        """Same strokes with one per-point attribute replaced (others shared)."""
        pa = dict(self.point_attrs)
        pa[name] = np.asarray(values)
        return Strokes(self.points, self.offsets, pa, self.stroke_attrs, validate=False)

    def subset(self, stroke_indices):
        """The given strokes (in the given order) as a new :class:`Strokes`."""
        sel = np.asarray(stroke_indices, dtype=np.int64).reshape(-1)
        if sel.size and (sel.min() < 0 or sel.max() >= self.n_strokes):
            raise StrokeError(f"stroke index out of range 0..{self.n_strokes - 1}")
        lengths = self.lengths[sel]
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        # point gather: for each kept stroke, its range of points
        starts = np.repeat(self.offsets[:-1][sel] - offsets[:-1], lengths)
        pidx = np.arange(offsets[-1], dtype=np.int64) + starts
        return Strokes(self.points[pidx], offsets,
                       {k: v[pidx] for k, v in self.point_attrs.items()},
                       {k: v[sel] for k, v in self.stroke_attrs.items()}, validate=False)

    @staticmethod
    def concatenate(parts):
        """Join several sets; attributes are the union, missing ones filled
        with :data:`DEFAULTS` (or zeros) of the right trailing shape."""
        parts = [p for p in parts if p is not None]
        if not parts:
            return Strokes.empty()
        if len(parts) == 1:
            return parts[0]
        points = np.concatenate([p.points for p in parts])
        lens = np.concatenate([p.lengths for p in parts])
        offsets = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)

        def union(getter, count):
            out = {}
            names = {}
            for p in parts:
                for k, v in getter(p).items():
                    names.setdefault(k, v)
            for k, proto in names.items():
                chunks = []
                for p in parts:
                    v = getter(p).get(k)
                    if v is None:
                        v = np.full((count(p),) + proto.shape[1:], DEFAULTS.get(k, 0), proto.dtype)
                    chunks.append(v)
                out[k] = np.concatenate(chunks)
            return out

        return Strokes(points, offsets,
                       union(lambda p: p.point_attrs, lambda p: p.n_points),
                       union(lambda p: p.stroke_attrs, lambda p: p.n_strokes), validate=False)

    def equals(self, other, points=True):
        """Exact equality of every array (positions, offsets, attributes).

        With ``points=False`` the positions are not compared: the same
        strokes with the same attributes, anywhere.
        """
        if not isinstance(other, Strokes):
            return False
        if points and not np.array_equal(self.points, other.points):
            return False
        if not np.array_equal(self.offsets, other.offsets):
            return False
        for a, b in ((self.point_attrs, other.point_attrs), (self.stroke_attrs, other.stroke_attrs)):
            if a.keys() != b.keys() or any(not np.array_equal(a[k], b[k]) for k in a):
                return False
        return True

    def __repr__(self):
        return f"Strokes({self.n_strokes} strokes, {self.n_points} points, attrs={sorted(self.point_attrs)})"
