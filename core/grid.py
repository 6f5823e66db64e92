# SPDX-License-Identifier: GPL-3.0-or-later
"""Cell sets on the integer grid: keys, lookups, traversal, joining, holes (§6).

The toolkit :class:`~.lattice.Lattice` builds and extends its cells with
(§6 "Strokes & lattices": a lattice covers every stroke segment, is
connected through shared cell edges and may be completed with contiguous
empty cells).  Cells are integer grid coordinates ``(i, j)``, (C, 2) int64;
nothing here knows about cell size, origin or corners.

- :func:`encode` / :func:`decode` — (C, 2) cells <-> (C,) int64 keys that
  sort like (i, j); :class:`CellIndex` — cell -> row lookups.
- :func:`adjacent_pairs`, :func:`components` — edge adjacency, components.
- :func:`covered_cells` (through :func:`traverse`) — every cell a set of
  segments crosses (an exact supercover), refusing over-large requests from
  cheap lower bounds first (:func:`check_extent`, :func:`too_many_cells`).
- :func:`join_cells` — paths that make a cell set edge-connected;
  :func:`hole_cells` — the empty cells it encloses; :func:`grow` — both,
  in the order a lattice keeps; :func:`build` — the same for a new
  lattice, on a dense occupancy grid when the cells' box is small.
- :func:`box_candidates` — (point, box) pairs through a grid hash (the
  candidate cells of a deformed lattice), :func:`clip_for_query`.

Nothing here loops over points or cells in Python; the loops that exist run
over a handful of neighbour offsets, chunks of at least a million traversal
steps, or components.
"""

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .errors import LatticeError

__all__ = ["MAX_TRAVERSAL", "CHUNK", "COORD_LIMIT", "CORNER_OFFSETS", "NEIGHBOUR_OFFSETS",
           "encode", "decode", "CellIndex", "adjacent_pairs", "components", "too_many_cells",
           "traverse", "box_candidates", "clip_for_query", "check_extent", "covered_cells",
           "join_cells", "hole_cells", "grow", "build", "check_cells"]

#: Most grid-traversal steps (stroke segment / grid line crossings, counted
#: with repetition) a build may take.  Drawings that pass this would need a
#: stroke to overdraw the same cells ~80 times on average at the lattice's
#: ``MAX_CELLS``.
MAX_TRAVERSAL = 20_000_000

CHUNK = 1 << 20                     # traversal steps handled per vectorized pass
_ENC_OFFSET = 1 << 30               # keys: ((i + off) << 32) | (j + off)
_ENC_LIMIT = (1 << 30) - 1          # |coordinate| that can be encoded
COORD_LIMIT = (1 << 30) - 8         # |cell coordinate| a lattice may use
CORNER_OFFSETS = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.int64)
NEIGHBOUR_OFFSETS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)


def encode(ij):
    """(N, 2) int64 grid coordinates (|x| <= _ENC_LIMIT) -> (N,) int64 keys.

    Keys order like (i, j) lexicographically.
    """
    ij = np.asarray(ij, dtype=np.int64).reshape(-1, 2)
    return ((ij[:, 0] + _ENC_OFFSET) << 32) | (ij[:, 1] + _ENC_OFFSET)


def decode(keys):
    keys = np.asarray(keys, dtype=np.int64)
    return np.stack([(keys >> 32) - _ENC_OFFSET, (keys & 0xFFFFFFFF) - _ENC_OFFSET], axis=1)


class CellIndex:
    """Grid coordinates -> cell row: a dense table over the cells' bounding
    rectangle when it is small (at most ``4 C + 65536`` entries; a lookup
    is then one gather), else a binary search on sorted keys (no dict)."""

    __slots__ = ("keys", "order", "lo", "shape", "table")

    def __init__(self, cells):
        k = encode(cells)
        self.order = np.argsort(k, kind="stable")
        self.keys = k[self.order]
        self.table = None
        if len(cells):
            lo = np.array([cells[:, 0].min(), cells[:, 1].min()])
            shape = np.array([cells[:, 0].max(), cells[:, 1].max()]) - lo + 1
            if shape[0] * shape[1] <= 4 * len(cells) + 65536:
                self.lo, self.shape = lo, shape
                self.table = np.full(int(shape[0] * shape[1]), -1, np.int64)
                self.table[(cells[:, 0] - lo[0]) * shape[1] + (cells[:, 1] - lo[1])] = np.arange(len(cells))

    def find_floored(self, f):
        """:meth:`find` of ``clip(f, -2^31, 2^31)`` as int64 for f (N, 2) float64
        floored grid coordinates (``np.floor`` of points in grid units), the
        same rows; with a dense table the index is formed in floats (exact:
        whole numbers far below 2^53), without the int64 cells."""
        if self.table is None or len(f) == 0:
            return self.find(np.clip(f, -(1 << 31), 1 << 31).astype(np.int64))
        i, j = f[:, 0] - float(self.lo[0]), f[:, 1] - float(self.lo[1])
        ok = (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])
        if ok.all():
            i *= self.shape[1]
            i += j
            return np.take(self.table, i.astype(np.int64))
        out = np.full(len(f), -1, np.int64)
        sel = np.flatnonzero(ok)
        out[sel] = np.take(self.table, (np.take(i, sel) * self.shape[1] + np.take(j, sel)).astype(np.int64))
        return out

    def find(self, ij):
        """(N, 2) int64 -> (N,) int64 row of each grid cell, -1 when absent."""
        ij = np.asarray(ij, dtype=np.int64).reshape(-1, 2)
        if len(ij) == 0 or len(self.keys) == 0:
            return np.full(len(ij), -1, np.int64)
        if self.table is not None:
            i, j = ij[:, 0] - self.lo[0], ij[:, 1] - self.lo[1]
            ok = (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])
            if ok.all():
                return np.take(self.table, i * self.shape[1] + j)
            out = np.full(len(ij), -1, np.int64)
            sel = np.flatnonzero(ok)
            out[sel] = np.take(self.table, np.take(i, sel) * self.shape[1] + np.take(j, sel))
            return out
        out = np.full(len(ij), -1, np.int64)
        ok = (np.abs(ij[:, 0]) <= _ENC_LIMIT) & (np.abs(ij[:, 1]) <= _ENC_LIMIT)
        k = encode(ij[ok])
        pos = np.minimum(np.searchsorted(self.keys, k), len(self.keys) - 1)
        hit = self.keys[pos] == k
        sub = np.full(len(k), -1, np.int64)
        sub[hit] = self.order[pos[hit]]
        out[ok] = sub
        return out


def adjacent_pairs(cells, index):
    """(P, 2) int64 rows of edge-adjacent cells (right and up neighbours)."""
    n = len(cells)
    rows = np.arange(n, dtype=np.int64)
    right = index.find(cells + NEIGHBOUR_OFFSETS[0])
    up = index.find(cells + NEIGHBOUR_OFFSETS[1])
    a = np.concatenate([rows[right >= 0], rows[up >= 0]])
    b = np.concatenate([right[right >= 0], up[up >= 0]])
    return np.stack([a, b], axis=1)


def components(cells, index=None):
    """Edge-connected components: (C,) int64 labels numbered by first cell, count."""
    n = len(cells)
    if n == 0:
        return np.zeros(0, np.int64), 0
    index = CellIndex(cells) if index is None else index
    pairs = adjacent_pairs(cells, index)
    k, lab = connected_components(pair_graph(pairs[:, 0], pairs[:, 1], n), directed=False)
    _, first = np.unique(lab, return_index=True)
    rank = np.empty(k, np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(k, dtype=np.int64)
    return rank[lab], int(k)


def pair_graph(src, dst, n):
    """(n, n) CSR graph with an edge src -> dst per pair (for ``connected_components``),
    built directly in CSR form (rows by a stable sort: ~2x faster than COO to CSR)."""
    order = np.argsort(src, kind="stable")
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    wide = max(n, len(src)) >= np.iinfo(np.int32).max     # int32 indices: no scan and copy in scipy
    kind = np.int64 if wide else np.int32
    # float64 values: what csgraph works on, so it converts nothing
    return sparse.csr_matrix((np.ones(len(src)), np.take(dst, order).astype(kind),
                              indptr.astype(kind)), shape=(n, n))


def too_many_cells(n, cell_size, max_cells, at_least=False):
    """LatticeError naming the cell count and a cell size that would fit."""
    suggest = cell_size * n / max_cells * 1.05
    need = f"at least {n:,}" if at_least else f"{n:,}"
    return LatticeError(
        f"a lattice with cell size {cell_size:.4g} would need {need} cells, more than the "
        f"limit of {max_cells:,}; use a larger cell size (about {suggest:.3g} or more)")


def traverse(a, b, lo_k, n):
    """Cells crossed by segments, in grid units (one vectorized pass).

    Each segment a->b is cut at every crossing with a grid line x = k or
    y = k.  Between two consecutive crossings the open piece lies inside a
    single open cell or on a single grid line, so the floor of its midpoint
    names a closed cell holding the whole piece; the union of those cells
    therefore covers the segment exactly (a "supercover" that claims only
    one of the cells at a corner crossing or along a grid line).

    Parameters
    ----------
    a, b : (M, 2) float64
        Segment ends in grid coordinates.
    lo_k : (M, 2) float64
        First grid line strictly after ``min(a, b)`` along each axis.
    n : (M, 2) int64
        Number of grid lines strictly between a and b along each axis.

    Returns
    -------
    (P, 2) int64
        Claimed cells, with repetitions.
    """
    i, j = _traverse_columns(a[:, 0], a[:, 1], b[:, 0], b[:, 1], lo_k[:, 0], lo_k[:, 1],
                             n[:, 0], n[:, 1])
    return np.stack([i, j], axis=1)


def _traverse_columns(ax, ay, bx, by, kx, ky, nx, ny):
    """:func:`traverse` on coordinate columns: (P,) int64 i and j of the claimed cells."""
    parts = [(np.floor(x).astype(np.int64), np.floor(y).astype(np.int64))
             for x, y in _piece_midpoints(ax, ay, bx, by, kx, ky, nx, ny)]
    if not parts:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _piece_midpoints(ax, ay, bx, by, kx, ky, nx, ny):
    """The pieces' midpoints of segments a -> b (coordinate columns), in parts:
    a list of (x, y) float64 arrays (floored, they name the claimed cells).

    Pieces of a segment are the gaps between its sorted crossing times t in
    [0, 1] (with 0 and 1 as ends).  Most segments of a drawing cross no grid
    line, one or two: with T1 <= T2 the first two times (1 where there is
    none) their pieces are (0, T1), (T1, T2) and (T2, 1), those of positive
    length, found in one pass without sorting; only segments crossing three
    lines or more are sorted (one lexsort by segment, then t).  The pieces
    and their midpoints are exactly those of sorting every segment (the
    same times, the same arithmetic: ``a + 0.5 (t0 + t1) (b - a)``).  Parts
    stay the size of the segments (no concatenation of all pieces).
    """
    cnt = nx + ny
    few = cnt <= 2
    parts = []
    if not few.all():
        m = np.flatnonzero(~few)
        a2, b2 = np.stack([ax[m], ay[m]], axis=1), np.stack([bx[m], by[m]], axis=1)
        k2, n2 = np.stack([kx[m], ky[m]], axis=1), np.stack([nx[m], ny[m]], axis=1)
        mid = _traverse_sorted(a2, b2, k2, n2, np.arange(len(m)), floor=False)
        parts.append((mid[:, 0], mid[:, 1]))
        f = np.flatnonzero(few)
        ax, ay, bx, by, kx, ky, nx, ny, cnt = (np.take(v, f) for v in (ax, ay, bx, by, kx, ky, nx, ny, cnt))
    if len(ax) == 0:
        return parts
    dx, dy = bx - ax, by - ay
    with np.errstate(divide="ignore", invalid="ignore"):      # times of absent lines: unused
        y_first = nx == 0                   # the first line's axis: x unless there is none
        tf = (np.where(y_first, ky, kx) - np.where(y_first, ay, ax)) / np.where(y_first, dy, dx)
        x_second = nx == 2                  # the second's: y unless both are x lines
        ts = ((np.where(x_second, kx, ky) + (nx != 1) - np.where(x_second, ax, ay))
              / np.where(x_second, dx, dy))
    two = cnt == 2
    t1 = np.where(two, np.minimum(tf, ts), np.where(cnt == 1, tf, 1.0))
    t2 = np.where(two, np.maximum(tf, ts), 1.0)
    for t0, t_1 in ((0.0, t1), (t1, t2), (t2, 1.0)):
        keep = t_1 > t0
        k = None if keep.all() else np.flatnonzero(keep)
        if k is not None and len(k) == 0:
            continue
        tm = 0.5 * (t0 + t_1)
        if k is None:
            parts.append((ax + tm * dx, ay + tm * dy))
        else:
            tm = np.take(tm, k)
            parts.append((np.take(ax, k) + tm * np.take(dx, k), np.take(ay, k) + tm * np.take(dy, k)))
    return parts


def _traverse_sorted(a, b, lo_k, n, which, floor=True):
    """:func:`traverse` of the segments ``which`` by sorting every crossing time
    (with ``floor=False`` the pieces' midpoints, unfloored)."""
    a, b, lo_k, n = a[which], b[which], lo_k[which], n[which]
    m = len(a)
    seg_ids = [np.arange(m, dtype=np.int64), np.arange(m, dtype=np.int64)]
    ts = [np.zeros(m), np.ones(m)]
    for axis in (0, 1):
        cnt = n[:, axis]
        total = int(cnt.sum())
        if total == 0:
            continue
        s = np.repeat(np.arange(m, dtype=np.int64), cnt)
        rank = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        k = lo_k[s, axis] + rank
        ts.append((k - a[s, axis]) / (b[s, axis] - a[s, axis]))
        seg_ids.append(s)
    seg = np.concatenate(seg_ids)
    t = np.concatenate(ts)
    order = np.lexsort((t, seg))
    seg, t = seg[order], t[order]
    piece = (seg[1:] == seg[:-1]) & (t[1:] > t[:-1])
    tm = 0.5 * (t[:-1][piece] + t[1:][piece])
    s = seg[:-1][piece]
    mid = a[s] + tm[:, None] * (b[s] - a[s])
    return np.floor(mid).astype(np.int64) if floor else mid


def box_candidates(p, lo, hi):
    """Pairs (point, box) with the point in the closed box, through a grid hash.

    The plane is cut into square buckets of side ``s`` (half the median box
    extent, doubled while the boxes would fill too many buckets); each box
    is listed in every bucket it overlaps (about 9 for most boxes), each
    point looks up its one bucket (about 2 boxes listed for a point inside
    a lattice), and those pairs are then tested against the boxes.
    Flooring is monotone, so a point inside a box always finds it.

    Parameters
    ----------
    p : (N, 2) float64
    lo, hi : (C, 2) float64
        Box corners, ``lo <= hi``.

    Returns
    -------
    pi, ci : (P,) int64
        Point and box of each pair, grouped by point in increasing order.
    """
    n, m = len(p), len(lo)
    ext = np.maximum(hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1])
    g0 = np.array([lo[:, 0].min(), lo[:, 1].min()])
    span = max(float(hi[:, 0].max() - g0[0]), float(hi[:, 1].max() - g0[1]))
    # the bucket side only sets the cost, never the pairs (any s lists each box in
    # every bucket it overlaps): a middle extent instead of the median (no mean
    # of the two middle values, ~10x cheaper)
    s = 0.5 * float(np.partition(ext, m // 2)[m // 2])
    if not (s > 0):
        s = max(float(ext.max()), span, 1e-300)
    s = max(s, span * 2.0 ** -30)               # bucket indices stay far within int64
    limit = 16 * (n + m) + 4096
    while True:
        inv = 1.0 / s                           # the same monotone map for boxes and points
        i0 = np.floor((lo - g0) * inv).astype(np.int64)
        i1 = np.floor((hi - g0) * inv).astype(np.int64)
        w = i1 - i0 + 1                               # buckets per box along x and y
        count = w[:, 0] * w[:, 1]
        if count.sum() <= limit:
            break
        s *= 2.0
    nx, ny = int(i1[:, 0].max()) + 1, int(i1[:, 1].max()) + 1
    # every (box, bucket) entry, grouped by bucket (radix sort on 16-bit keys)
    total = int(count.sum())
    box = np.repeat(np.arange(m, dtype=np.int64), count)
    rank = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    dx, dy = np.divmod(rank, np.take(w[:, 1], box))
    dx += np.take(i0[:, 0], box)
    dx *= ny
    dy += np.take(i0[:, 1], box)
    key = np.add(dx, dy, out=dx)
    order = np.argsort(key.astype(np.uint16) if nx * ny <= 1 << 16 else key, kind="stable")
    key, box = np.take(key, order), np.take(box, order)
    # each point's bucket
    gx = np.floor((p[:, 0] - g0[0]) * inv)
    gy = np.floor((p[:, 1] - g0[1]) * inv)
    if gx.min() >= 0 and gy.min() >= 0 and gx.max() < nx and gy.max() < ny:
        pts = None
        kp = gx.astype(np.int64) * ny + gy.astype(np.int64)
    else:
        pts = np.flatnonzero((gx >= 0) & (gx < nx) & (gy >= 0) & (gy < ny))
        kp = np.take(gx, pts).astype(np.int64) * ny + np.take(gy, pts).astype(np.int64)
    if nx * ny <= 4 * (total + n) + 4096:       # a dense bucket table
        counts = np.bincount(key, minlength=nx * ny)
        cnt = np.take(counts, kp)
        start = np.take(np.cumsum(counts) - counts, kp)
    else:
        start = np.searchsorted(key, kp, side="left")
        cnt = np.searchsorted(key, kp, side="right") - start
    # pairs, then the box test
    pi = np.repeat(np.arange(n, dtype=np.int64) if pts is None else pts, cnt)
    slot = np.repeat(start - np.cumsum(cnt) + cnt, cnt) + np.arange(len(pi), dtype=np.int64)
    ci = np.take(box, slot)
    px, py = np.take(p[:, 0], pi), np.take(p[:, 1], pi)
    ok = np.flatnonzero((px >= np.take(lo[:, 0], ci)) & (px <= np.take(hi[:, 0], ci))
                        & (py >= np.take(lo[:, 1], ci)) & (py <= np.take(hi[:, 1], ci)))
    return np.take(pi, ok), np.take(ci, ok)


def clip_for_query(p, tree):
    """Points pulled into a box around a cKDTree's data, so that distances to
    very far points stay finite (the nearest data point barely changes)."""
    lo, hi = tree.mins, tree.maxes
    span = float(np.max(hi - lo)) + 1.0
    return np.clip(p, lo - 1e6 * span, hi + 1e6 * span)


def sorted_unique(keys):
    """Sorted unique values of a 1-D int64 array (``np.unique``, ~3x faster on
    cell keys: a sort and a comparison of neighbours)."""
    k = np.sort(keys)
    if len(k) < 2:
        return k
    keep = np.empty(len(k), bool)
    keep[0] = True
    np.not_equal(k[1:], k[:-1], out=keep[1:])
    return k[keep]


def to_grid(p, origin, cell_size):
    """(N, 2) float64 ``(p - origin) / cell_size`` for p (N, 2) float64, the
    same values computed column by column (broadcasting the (2,) origin,
    numpy loops over rows of two: ~4x slower)."""
    q = np.empty(p.shape)
    np.subtract(p[:, 0], origin[0], out=q[:, 0])
    np.subtract(p[:, 1], origin[1], out=q[:, 1])
    q /= cell_size
    return q


def column_min(p):
    """(2,) minimum of each column of p (N, 2), N >= 1 (the same values as
    ``p.min(axis=0)``, which numpy computes ~30x slower on two columns)."""
    return np.array([p[:, 0].min(), p[:, 1].min()])


def column_max(p):
    """(2,) maximum of each column of p (N, 2), N >= 1 (see :func:`column_min`)."""
    return np.array([p[:, 0].max(), p[:, 1].max()])


def check_extent(q, cell_size, max_cells, extra=None, bounds=None):
    """Refuse, from the extent alone, drawings a connected lattice cannot hold.

    A connected set of cells spanning W columns and H rows has at least
    W + H - 1 cells.  ``bounds`` = (column_min(q), column_max(q)) when the
    caller has them (the same values, not computed again).
    """
    if bounds is None:
        ext = q if extra is None else np.concatenate([q, np.asarray(extra, dtype=np.float64)])
        lo, hi = column_min(ext), column_max(ext)
    else:
        lo, hi = bounds
        if extra is not None and len(extra):
            e = np.asarray(extra, dtype=np.float64)
            lo, hi = np.minimum(lo, column_min(e)), np.maximum(hi, column_max(e))
    extent = np.maximum(np.ceil(hi) - np.floor(lo), 1.0)
    lower = float(extent.sum() - 1)
    if lower > max_cells:
        raise too_many_cells(int(min(lower, 2.0 ** 62)), cell_size, max_cells, at_least=True)


def _dense_fits(cells_across, count):
    """Whether a dense table of ``cells_across`` (W * H) entries is cheap
    next to ``count`` cells or points (the rule of :class:`CellIndex`)."""
    return cells_across <= 4 * count + 65536


def covered_cells(q, segments, isolated, cell_size, max_cells, connect, extent_points=None,
                  bounds=None):
    """Sorted unique keys of every cell claimed by segments and isolated points.

    Refuses (LatticeError) from cheap lower bounds before traversing, and
    after each chunk as soon as the unique count passes ``max_cells``.
    ``extent_points`` (grid units) widen the extent used for the connected
    lower bound (an existing lattice being extended).  ``bounds`` =
    (column_min(q), column_max(q)) when the caller has them.

    A segment whose two ends floor to the same cell claims exactly that
    cell (its midpoint lies between its ends, so it floors there too), so
    only the others are traversed; when the points' floored bounding box is
    small (a drawing: a few thousand cells) the claimed cells are marked in
    a dense table over it instead of sorted (:func:`_covered_dense`).  Both
    give the cells of traversing every segment.
    """
    if bounds is None and len(q):
        bounds = (column_min(q), column_max(q))
    if connect:
        check_extent(q, cell_size, max_cells, extent_points, bounds=bounds)
    if len(q):
        lo, hi = np.floor(bounds[0]), np.floor(bounds[1])
        shape = hi - lo + 1
        if _dense_fits(float(shape[0] * shape[1]), len(q)):
            out = _covered_dense(q, segments, isolated, cell_size, max_cells, lo, shape)
            if out is not None:
                return out
    return _covered_sorted(q, segments, isolated, cell_size, max_cells)


def _segment_counts(a, b):
    """lo_k (first grid line after min(a, b)) and n (lines strictly between), per axis
    (elementwise: a and b may be (M, 2) or columns)."""
    lo_k = np.floor(np.minimum(a, b)) + 1
    n = np.maximum(np.ceil(np.maximum(a, b)) - 1 - lo_k + 1, 0).astype(np.int64)
    return lo_k, n


def _check_traversal(nx, ny, more, cell_size, max_cells, more_lines=0):
    """Refuse from the crossing counts nx, ny (M,) of segments (and ``more``
    traversal steps of other segments crossing at most ``more_lines`` lines
    along an axis): a straight segment visits at least max(nx, ny) + 1
    distinct cells; the traversal steps are capped.  Returns the number of
    steps."""
    lower = max(int(max(nx.max(), ny.max())) if len(nx) else 0, more_lines) + 1
    if lower > max_cells:
        raise too_many_cells(lower, cell_size, max_cells, at_least=True)
    total = int(nx.sum()) + int(ny.sum()) + len(nx) + more
    if total > MAX_TRAVERSAL:
        raise LatticeError(
            f"the strokes cross about {total:,} lattice cells in all (counting overdrawn "
            f"cells again), more than the limit of {MAX_TRAVERSAL:,}; use a larger cell "
            f"size (about {cell_size * total / MAX_TRAVERSAL * 1.05:.3g} or more)")
    return total


#: Points at least this far (in cells) from every grid line, within
#: :data:`_SAFE_RANGE` of the origin, are "clear" (:func:`_covered_dense`).
_CLEAR = 1e-6
_SAFE_RANGE = float(1 << 20)


def _covered_dense(q, segments, isolated, cell_size, max_cells, lo, shape):
    """:func:`covered_cells` on a dense table over the floored bounding box
    ``lo`` (2,), ``shape`` (2,) of q (rows of ``shape[1] + 1`` entries, so
    that flat indices of cells one apart differ by 1 or by a row only when
    the cells share an edge); None when it does not apply (more traversal
    steps than one chunk, so that refusals keep the chunked counts), and the
    caller takes the sorted path.

    Two kinds of segments are claimed without traversal, with exactly the
    cells traversal gives: a segment whose ends floor to the same cell
    claims that cell (its midpoint lies between its ends); a segment whose
    ends lie in edge-adjacent cells, both ends clear of the grid lines by
    :data:`_CLEAR` (``1e-6`` cells, with coordinates below ``2^20`` cells:
    rounding errors of the traversal's arithmetic stay below ``1e-8``), crosses
    one grid line, and its two pieces' midpoints floor to the ends' cells.
    """
    h = int(shape[1]) + 1
    qx, qy = q[:, 0], q[:, 1]
    fx, fy = np.floor(qx), np.floor(qy)
    flat = ((fx - lo[0]) * h + (fy - lo[1])).astype(np.int64)
    mark = np.zeros(int(shape[0]) * h, bool)
    if np.any(isolated):
        mark[flat[isolated]] = True
    if len(segments):
        s0, s1 = segments[:, 0], segments[:, 1]
        f0, f1 = np.take(flat, s0), np.take(flat, s1)
        step = f1 - f0
        claim = step == 0
        n_same = int(np.count_nonzero(claim))
        if max(-float(lo.min()), float(lo.max() + shape.max())) < _SAFE_RANGE:
            np.abs(step, out=step)
            clear = ((np.abs(qx - fx - 0.5) < 0.5 - _CLEAR) & (np.abs(qy - fy - 0.5) < 0.5 - _CLEAR))
            one = ((step == 1) | (step == h)) & np.take(clear, s0) & np.take(clear, s1)
            n_one = int(np.count_nonzero(one))
            claim |= one
        else:
            n_one = 0
        mark[f0[claim]] = True
        if n_one:
            mark[f1[claim]] = True
        rest = np.flatnonzero(~claim)
        i0, i1 = np.take(s0, rest), np.take(s1, rest)
        ax, ay, bx, by = np.take(qx, i0), np.take(qy, i0), np.take(qx, i1), np.take(qy, i1)
        kx, nx = _segment_counts(ax, bx)
        ky, ny = _segment_counts(ay, by)
        # the claimed segments' crossings: none, or one (two cells each)
        total = _check_traversal(nx, ny, n_same + 2 * n_one, cell_size, max_cells, int(n_one > 0))
        if total > CHUNK:
            return None
        for x, y in _piece_midpoints(ax, ay, bx, by, kx, ky, nx, ny):
            fx, fy = np.floor(x) - lo[0], np.floor(y) - lo[1]
            if min(fx.min(), fy.min()) < 0 or fx.max() >= shape[0] or fy.max() >= shape[1]:
                return None                 # rounding outside the box (not seen): sort instead
            mark[(fx * h + fy).astype(np.int64)] = True
    cells = np.flatnonzero(mark)
    if len(cells) > max_cells:
        raise too_many_cells(len(cells), cell_size, max_cells, at_least=True)
    return (((cells // h + (int(lo[0]) + _ENC_OFFSET)) << 32)
            | (cells % h + (int(lo[1]) + _ENC_OFFSET)))


def _covered_sorted(q, segments, isolated, cell_size, max_cells):
    """:func:`covered_cells` by sorting the claimed keys, in chunks of traversal steps."""
    keys = [encode(np.floor(q[isolated]).astype(np.int64))] if np.any(isolated) else []
    if len(segments):
        a = np.take(q, segments[:, 0], axis=0)      # take: several times faster than q[idx]
        b = np.take(q, segments[:, 1], axis=0)
        lo_k, n = _segment_counts(a, b)
        total = _check_traversal(n[:, 0], n[:, 1], 0, cell_size, max_cells)
        per = n[:, 0] + n[:, 1] + 1
        cum = np.cumsum(per)
        cuts = np.searchsorted(cum, np.arange(CHUNK, total, CHUNK), side="right")
        bounds = np.unique(np.concatenate([[0], cuts, [len(segments)]]))
        acc = sorted_unique(np.concatenate(keys)) if keys else np.zeros(0, np.int64)
        for s0, s1 in zip(bounds[:-1], bounds[1:]):
            part = encode(traverse(a[s0:s1], b[s0:s1], lo_k[s0:s1], n[s0:s1]))
            acc = sorted_unique(np.concatenate([acc, part]))
            if len(acc) > max_cells:
                raise too_many_cells(len(acc), cell_size, max_cells, at_least=True)
        return acc
    acc = sorted_unique(np.concatenate(keys))
    if len(acc) > max_cells:
        raise too_many_cells(len(acc), cell_size, max_cells, at_least=True)
    return acc


def _l_path(a, b):
    """(d-1, 2) int64 cells strictly between cells a and b on an L path (x first)."""
    dx, dy = int(b[0] - a[0]), int(b[1] - a[1])
    sx, sy = (1 if dx >= 0 else -1), (1 if dy >= 0 else -1)
    xs = a[0] + sx * np.arange(1, abs(dx) + 1, dtype=np.int64)
    ys = a[1] + sy * np.arange(1, abs(dy) + 1, dtype=np.int64)
    path = np.concatenate([np.stack([xs, np.full(len(xs), a[1])], axis=1),
                           np.stack([np.full(len(ys), b[0]), ys], axis=1)])
    return path[:-1].astype(np.int64)


def join_cells(cells, cell_size, max_cells):
    """Cells to add so that ``cells`` become one edge-connected set.

    Heuristic for the (NP-hard, rectilinear Steiner) minimum: Prim's
    algorithm over components.  Starting from the largest component S, the
    nearest cell b of any other component (Manhattan distance d, cKDTree
    with p=1, nearest-to-S distances updated incrementally) is linked to its
    nearest S cell a by an L-shaped path of d - 1 empty cells (every cell of
    a monotone path between the closest pair is provably empty).  The path,
    b's component and any component the path touches join S, and later
    links may start from earlier paths.  Two blobs in a row separated by a
    gap of g empty cells are joined with exactly g cells.

    Parameters
    ----------
    cells : (C, 2) int64
        Unique cells.

    Returns
    -------
    (A, 2) int64
        New cells (none of them in ``cells``), in the order they were added.

    Examples
    --------
    >>> join_cells(np.array([[0, 0], [3, 0]]), 1.0, 100).tolist()     # a gap of 2 cells
    [[1, 0], [2, 0]]
    """
    index = CellIndex(cells)
    labels, k = components(cells, index)
    if k <= 1:
        return np.zeros((0, 2), np.int64)

    def neighbour_labels(ij):
        rows = index.find(ij)
        return labels[rows[rows >= 0]]
    return _prim_join(cells, labels, k, neighbour_labels, cell_size, max_cells)


#: Most (S cell, remaining cell) pairs whose distances :func:`_prim_join`
#: computes all at once instead of building a tree.
_BRUTE_PAIRS = 1 << 16


def _prim_join(cells, labels, k, neighbour_labels, cell_size, max_cells):
    """:func:`join_cells`' loop over the k > 1 components ``labels`` (numbered
    by first cell) of ``cells``; ``neighbour_labels(ij)`` gives the labels
    of those grid cells ij that are among ``cells`` (any order).

    The nearest new S cell of each remaining cell is that of a cKDTree query
    (p=1).  When there are few pairs (at most :data:`_BRUTE_PAIRS`) the
    distances are computed exactly on all pairs instead (integers, as the
    tree's), and the tree is built only for a cell that gets linked while
    several S cells were nearest to it: asked for that one cell, the tree of
    the same S cells answers as it would have in the full query, so the
    paths are the same.
    """
    sizes = np.bincount(labels, minlength=k)
    start = int(np.argmax(sizes))
    in_s = np.zeros(k, bool)
    in_s[start] = True
    n = len(cells)
    dist = np.full(n, np.inf)
    near = np.zeros((n, 2), np.int64)
    tied = np.full(n, -1, np.int64)     # the round whose S cells tie as nearest (-1: none)
    rounds = []
    new = cells[labels == start]
    added = []
    n_added = 0
    fcells = cells.astype(np.float64)
    while True:
        rem = np.flatnonzero(~in_s[labels])
        if len(rem) == 0:
            break
        if len(new) * len(rem) <= _BRUTE_PAIRS:
            c = np.take(cells, rem, axis=0)
            D = (np.abs(new[:, 0, None] - c[None, :, 0]) + np.abs(new[:, 1, None] - c[None, :, 1]))
            dmin = D.min(axis=0)
            d = dmin.astype(np.float64)
            better = d < dist[rem]
            rb = rem[better]
            dist[rb] = d[better]
            near[rb] = np.take(new, D.argmin(axis=0)[better], axis=0)
            ties = np.count_nonzero(D == dmin, axis=0) > 1
            tied[rb] = np.where(ties[better], len(rounds), -1)
        else:
            d, j = cKDTree(new.astype(np.float64)).query(fcells[rem], k=1, p=1)
            better = d < dist[rem]
            dist[rem[better]] = d[better]
            near[rem[better]] = new[j[better]]
            tied[rem[better]] = -1
        rounds.append(new)
        bi = rem[int(np.argmin(dist[rem]))]
        if tied[bi] >= 0:
            src = rounds[tied[bi]]
            _, j = cKDTree(src.astype(np.float64)).query(fcells[[bi]], k=1, p=1)
            near[bi] = src[j[0]]
        path = _l_path(near[bi], cells[bi])
        n_added += len(path)
        if n + n_added > max_cells:
            raise too_many_cells(n + n_added, cell_size, max_cells, at_least=True)
        added.append(path)
        nb = neighbour_labels((path[:, None, :] + NEIGHBOUR_OFFSETS[None]).reshape(-1, 2))
        touched = np.unique(np.concatenate([nb, labels[[bi]]]))
        touched = touched[~in_s[touched]]
        in_s[touched] = True
        new = np.concatenate([path, cells[np.isin(labels, touched)]])
    return np.concatenate(added)


def hole_cells(cells, cell_size=1.0, max_cells=None):
    """Empty cells enclosed by ``cells`` (not 4-connected to outside the bbox).

    Same result as ``scipy.ndimage.binary_fill_holes`` with the 4-neighbour
    structure on the occupancy grid, computed on runs so that no dense grid
    over the bounding box is allocated: in each row the empty runs between
    two cells are graph nodes, runs of adjacent rows that overlap in x are
    linked, and a run is linked to "outside" when a neighbouring row is empty
    or has no cell left (right) of the run's start (end).  Runs not connected
    to outside are holes.

    Parameters
    ----------
    cells : (C, 2) int64
    cell_size, max_cells : float, int, optional
        When ``max_cells`` is given, refuse (LatticeError) before listing
        the holes if ``C + H`` would pass it.

    Returns
    -------
    (H, 2) int64
        Hole cells, sorted by (j, i).

    Examples
    --------
    >>> ring = np.array([[i, j] for i in range(3) for j in range(3) if (i, j) != (1, 1)])
    >>> hole_cells(ring).tolist()
    [[1, 1]]
    """
    order = np.lexsort((cells[:, 0], cells[:, 1]))
    x, y = cells[order, 0], cells[order, 1]
    gap = (y[1:] == y[:-1]) & (x[1:] - x[:-1] > 1)
    rs, re, ry = x[:-1][gap] + 1, x[1:][gap] - 1, y[:-1][gap]
    r = len(rs)
    if r == 0:
        return np.zeros((0, 2), np.int64)
    rows, first = np.unique(y, return_index=True)
    last = np.concatenate([first[1:] - 1, [len(y) - 1]])
    row_min, row_max = x[first], x[last]
    out = np.zeros(r, bool)
    for dr in (-1, 1):
        nbr = ry + dr
        pos = np.minimum(np.searchsorted(rows, nbr), len(rows) - 1)
        present = rows[pos] == nbr
        out |= ~present | (rs < row_min[pos]) | (re > row_max[pos])
    # runs are sorted by (row, start) and disjoint within a row, so ends sort too
    key_s = encode(np.stack([ry, rs], axis=1))
    key_e = encode(np.stack([ry, re], axis=1))
    lo = np.searchsorted(key_e, encode(np.stack([ry + 1, rs], axis=1)), side="left")
    hi = np.searchsorted(key_s, encode(np.stack([ry + 1, re], axis=1)), side="right")
    cnt = np.maximum(hi - lo, 0)
    src = np.repeat(np.arange(r, dtype=np.int64), cnt)
    dst = np.repeat(lo, cnt) + (np.arange(int(cnt.sum()), dtype=np.int64)
                                - np.repeat(np.cumsum(cnt) - cnt, cnt))
    src = np.concatenate([src, np.flatnonzero(out)])
    dst = np.concatenate([dst, np.full(int(out.sum()), r, np.int64)])
    _, lab = connected_components(pair_graph(src, dst, r + 1), directed=False)
    hole = lab[:r] != lab[r]
    if not np.any(hole):
        return np.zeros((0, 2), np.int64)
    length = (re - rs + 1)[hole]
    total = int(length.sum())
    if max_cells is not None and len(cells) + total > max_cells:
        raise too_many_cells(len(cells) + total, cell_size, max_cells)
    hx = np.repeat(rs[hole], length) + (np.arange(total, dtype=np.int64)
                                       - np.repeat(np.cumsum(length) - length, length))
    return np.stack([hx, np.repeat(ry[hole], length)], axis=1)




def check_cells(cells):
    c = np.asarray(cells)
    if c.size == 0:
        return np.zeros((0, 2), np.int64)
    if c.ndim != 2 or c.shape[1] != 2:
        raise LatticeError(f"cells must be an (C, 2) integer array, got shape {c.shape}")
    if not np.issubdtype(c.dtype, np.integer):
        cf = c.astype(np.float64)
        if not np.all(np.isfinite(cf)) or np.any(cf != np.round(cf)):
            raise LatticeError("cell coordinates must be integers")
        if np.any(np.abs(cf) > COORD_LIMIT):
            raise LatticeError(f"cell coordinates must lie within ±{COORD_LIMIT:,}")
        c = cf
    c = c.astype(np.int64)
    if np.any(np.abs(c) > COORD_LIMIT):
        raise LatticeError(f"cell coordinates must lie within ±{COORD_LIMIT:,}")
    return c



def grow(base, seed, cell_size, max_cells, connect, fill_holes):
    """``base`` cells first, then the new cells of ``seed`` plus joining paths
    and hole cells, those sorted by (i, j).

    Parameters
    ----------
    base : (B, 2) int64
        Unique cells kept first in their order.
    seed : (S, 2) int64
        Cells wanted (may overlap ``base``).

    Returns
    -------
    (B + X, 2) int64
    """
    base_keys = encode(base)
    seed_keys = sorted_unique(encode(seed))                 # np.setdiff1d's sorted unique values
    if len(base_keys):
        seed_keys = seed_keys[~np.isin(seed_keys, base_keys)]
    cells = np.concatenate([base, decode(seed_keys)])
    if len(cells) > max_cells:
        raise too_many_cells(len(cells), cell_size, max_cells)
    if connect:
        path = join_cells(cells, cell_size, max_cells)
        cells = np.concatenate([cells, path])
    if fill_holes:
        cells = np.concatenate([cells, hole_cells(cells, cell_size, max_cells)])
    tail = cells[len(base):]
    tail = tail[np.argsort(encode(tail), kind="stable")]
    return np.concatenate([base, tail])


_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], bool)     # edge neighbours


def build(cells, cell_size, max_cells, connect, fill_holes):
    """``grow(empty, cells, ...)`` for unique cells sorted by (i, j): the
    cells plus joining paths and hole cells, all sorted by (i, j).

    When the cells' bounding box is small (the rule of :class:`CellIndex`)
    the work is done on a dense occupancy grid over it, padded by one empty
    cell on every side: components and holes are the edge-connected
    (4-neighbour) components of the occupied and of the empty grid cells
    (``scipy.ndimage.label``; holes are the empty components apart from the
    one of the padding), and the result is read off the grid in (i, j)
    order.  The joining paths are those of :func:`join_cells` (the same
    loop, the same component numbering), so the cells are the same as
    :func:`grow`'s.

    Parameters
    ----------
    cells : (C, 2) int64
        Unique, sorted by (i, j) (``decode`` of sorted keys).

    Returns
    -------
    (X, 2) int64
    """
    n = len(cells)
    empty = np.zeros((0, 2), np.int64)
    if n == 0 or n > max_cells:
        return grow(empty, cells, cell_size, max_cells, connect, fill_holes)
    i0, j0 = int(cells[0, 0]) - 1, int(cells[:, 1].min()) - 1
    w, h = int(cells[-1, 0]) - i0 + 2, int(cells[:, 1].max()) - j0 + 2
    if not _dense_fits(w * h, n):
        return grow(empty, cells, cell_size, max_cells, connect, fill_holes)
    flat = (cells[:, 0] - i0) * h + (cells[:, 1] - j0)
    occ = np.zeros(w * h, bool)
    occ[flat] = True
    if connect:
        lab, k = ndimage.label(occ.reshape(w, h), _FOUR)
        if k > 1:
            labels = np.take(lab.reshape(-1), flat) - 1
            _, first = np.unique(labels, return_index=True)
            rank = np.empty(k, np.int64)
            rank[np.argsort(first, kind="stable")] = np.arange(k, dtype=np.int64)
            labels = rank[labels]                          # numbered by first cell
            table = np.full(w * h, -1, np.int64)
            table[flat] = labels

            def neighbour_labels(ij):
                got = np.take(table, (ij[:, 0] - i0) * h + (ij[:, 1] - j0))
                return got[got >= 0]
            path = _prim_join(cells, labels, k, neighbour_labels, cell_size, max_cells)
            occ[(path[:, 0] - i0) * h + (path[:, 1] - j0)] = True
            n += len(path)
    if fill_holes:
        lab, _ = ndimage.label(~occ.reshape(w, h), _FOUR)
        lab = lab.reshape(-1)
        hole = lab != lab[0]                               # not the padding's component
        hole &= ~occ
        total = int(np.count_nonzero(hole))
        if total:
            if max_cells is not None and n + total > max_cells:
                raise too_many_cells(n + total, cell_size, max_cells)
            occ |= hole
    out = np.flatnonzero(occ)
    return np.stack([out // h + i0, out % h + j0], axis=1)
