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
  in the order a lattice keeps.
- :func:`box_candidates` — (point, box) pairs through a grid hash (the
  candidate cells of a deformed lattice), :func:`clip_for_query`.

Nothing here loops over points or cells in Python; the loops that exist run
over a handful of neighbour offsets, chunks of at least a million traversal
steps, or components.
"""

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .errors import LatticeError

__all__ = ["MAX_TRAVERSAL", "CHUNK", "COORD_LIMIT", "CORNER_OFFSETS", "NEIGHBOUR_OFFSETS",
           "encode", "decode", "CellIndex", "adjacent_pairs", "components", "too_many_cells",
           "traverse", "box_candidates", "clip_for_query", "check_extent", "covered_cells",
           "join_cells", "hole_cells", "grow", "check_cells"]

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
    # Pieces of a segment are the gaps between its sorted crossing times t in
    # [0, 1] (with 0 and 1 as ends).  Most segments of a drawing cross no grid
    # line, one or two: their pieces are known without sorting ((0, 1); (0, t)
    # and (t, 1); (0, t1), (t1, t2), (t2, 1) with t1 <= t2 the two times
    # ordered); only segments crossing three lines or more are sorted (one
    # lexsort by segment, then t).  The pieces and their midpoints are exactly
    # those of sorting every segment (the same times, the same arithmetic).
    cnt = n[:, 0] + n[:, 1]
    parts = []
    zero = cnt == 0
    if zero.any():
        z = np.flatnonzero(zero)
        parts.append(_midpoints(a, b, z, np.zeros(len(z)), np.ones(len(z))))
    one = np.flatnonzero(cnt == 1)
    if len(one):
        axis = (n[one, 1] == 1).astype(np.int64)            # the one axis crossed
        ax = np.take(a.reshape(-1), 2 * one + axis)
        bx = np.take(b.reshape(-1), 2 * one + axis)
        k = np.take(lo_k.reshape(-1), 2 * one + axis)
        t1 = (k - ax) / (bx - ax)
        lo_t, hi_t = np.zeros(len(one)), np.ones(len(one))
        first, second = t1 > lo_t, hi_t > t1                # t1 in [0, 1]: 0 <= t1 <= 1
        parts.append(_midpoints(a, b, one[first], lo_t[first], t1[first]))
        parts.append(_midpoints(a, b, one[second], t1[second], hi_t[second]))
    two = np.flatnonzero(cnt == 2)
    if len(two):
        parts.extend(_two_crossings(a, b, lo_k, n, two))
    many = np.flatnonzero(cnt >= 3)
    if len(many):
        parts.append(_traverse_sorted(a, b, lo_k, n, many))
    if not parts:
        return np.zeros((0, 2), np.int64)
    return np.concatenate(parts) if len(parts) > 1 else parts[0]


def _two_crossings(a, b, lo_k, n, two):
    """The cells of the pieces of segments ``two`` crossing exactly two grid
    lines (two x = k, two y = k, or one of each), without sorting."""
    nx = np.take(n[:, 0], two)
    ax1 = (nx == 0).astype(np.int64)            # the first line's axis: x unless both are y lines
    ax2 = (nx != 2).astype(np.int64)            # the second's: y unless both are x lines
    flat_a, flat_b, flat_k = a.reshape(-1), b.reshape(-1), lo_k.reshape(-1)
    times = []
    for axis, step in ((ax1, None), (ax2, nx != 1)):
        i = 2 * two + axis
        k = np.take(flat_k, i)
        if step is not None:
            k = k + step                        # the next line of the same axis
        ax = np.take(flat_a, i)
        times.append((k - ax) / (np.take(flat_b, i) - ax))
    t1, t2 = np.minimum(times[0], times[1]), np.maximum(times[0], times[1])
    zero, one = np.zeros(len(two)), np.ones(len(two))
    out = []
    for t0, t_1 in ((zero, t1), (t1, t2), (t2, one)):
        keep = t_1 > t0
        out.append(_midpoints(a, b, two[keep], t0[keep], t_1[keep]))
    return out


def _midpoints(a, b, s, t0, t1):
    """(P, 2) int64 cells holding the pieces t0..t1 of segments ``s``."""
    tm = 0.5 * (t0 + t1)
    a_s = np.take(a, s, axis=0)
    mid = a_s + tm[:, None] * (np.take(b, s, axis=0) - a_s)
    return np.floor(mid).astype(np.int64)


def _traverse_sorted(a, b, lo_k, n, which):
    """:func:`traverse` of the segments ``which`` by sorting every crossing time."""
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
    return np.floor(mid).astype(np.int64)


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
    s = 0.5 * float(np.median(ext))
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
    wy = np.take(w[:, 1], box)
    key = (np.take(i0[:, 0], box) + rank // wy) * ny + (np.take(i0[:, 1], box) + rank % wy)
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


def column_min(p):
    """(2,) minimum of each column of p (N, 2), N >= 1 (the same values as
    ``p.min(axis=0)``, which numpy computes ~30x slower on two columns)."""
    return np.array([p[:, 0].min(), p[:, 1].min()])


def column_max(p):
    """(2,) maximum of each column of p (N, 2), N >= 1 (see :func:`column_min`)."""
    return np.array([p[:, 0].max(), p[:, 1].max()])


def check_extent(q, cell_size, max_cells, extra=None):
    """Refuse, from the extent alone, drawings a connected lattice cannot hold.

    A connected set of cells spanning W columns and H rows has at least
    W + H - 1 cells.
    """
    ext = q if extra is None else np.concatenate([q, np.asarray(extra, dtype=np.float64)])
    extent = np.maximum(np.ceil(column_max(ext)) - np.floor(column_min(ext)), 1.0)
    lower = float(extent.sum() - 1)
    if lower > max_cells:
        raise too_many_cells(int(min(lower, 2.0 ** 62)), cell_size, max_cells, at_least=True)


def covered_cells(q, segments, isolated, cell_size, max_cells, connect, extent_points=None):
    """Sorted unique keys of every cell claimed by segments and isolated points.

    Refuses (LatticeError) from cheap lower bounds before traversing, and
    after each chunk as soon as the unique count passes ``max_cells``.
    ``extent_points`` (grid units) widen the extent used for the connected
    lower bound (an existing lattice being extended).
    """
    if connect:
        check_extent(q, cell_size, max_cells, extent_points)
    keys = [encode(np.floor(q[isolated]).astype(np.int64))] if np.any(isolated) else []
    if len(segments):
        a = np.take(q, segments[:, 0], axis=0)      # take: several times faster than q[idx]
        b = np.take(q, segments[:, 1], axis=0)
        lo = np.minimum(a, b)
        lo_k = np.floor(lo) + 1
        n = np.maximum(np.ceil(np.maximum(a, b)) - 1 - lo_k + 1, 0).astype(np.int64)
        # a straight segment visits distinct cells: >= max(nx, ny) + 1 of them
        lower = int(max(n[:, 0].max(), n[:, 1].max())) + 1
        if lower > max_cells:
            raise too_many_cells(lower, cell_size, max_cells, at_least=True)
        per = n[:, 0] + n[:, 1] + 1
        total = int(per.sum())
        if total > MAX_TRAVERSAL:
            raise LatticeError(
                f"the strokes cross about {total:,} lattice cells in all (counting overdrawn "
                f"cells again), more than the limit of {MAX_TRAVERSAL:,}; use a larger cell "
                f"size (about {cell_size * total / MAX_TRAVERSAL * 1.05:.3g} or more)")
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
    sizes = np.bincount(labels, minlength=k)
    start = int(np.argmax(sizes))
    in_s = np.zeros(k, bool)
    in_s[start] = True
    n = len(cells)
    dist = np.full(n, np.inf)
    near = np.zeros((n, 2), np.int64)
    new = cells[labels == start]
    added = []
    n_added = 0
    fcells = cells.astype(np.float64)
    while True:
        rem = np.flatnonzero(~in_s[labels])
        if len(rem) == 0:
            break
        d, j = cKDTree(new.astype(np.float64)).query(fcells[rem], k=1, p=1)
        better = d < dist[rem]
        dist[rem[better]] = d[better]
        near[rem[better]] = new[j[better]]
        bi = rem[int(np.argmin(dist[rem]))]
        path = _l_path(near[bi], cells[bi])
        n_added += len(path)
        if n + n_added > max_cells:
            raise too_many_cells(n + n_added, cell_size, max_cells, at_least=True)
        added.append(path)
        nb = index.find((path[:, None, :] + NEIGHBOUR_OFFSETS[None]).reshape(-1, 2))
        touched = np.unique(np.concatenate([labels[nb[nb >= 0]], labels[[bi]]]))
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
