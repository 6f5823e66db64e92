# SPDX-License-Identifier: GPL-3.0-or-later
"""Points outside a deformed lattice (F1: handled explicitly, never dropped).

:meth:`.Lattice.embed_deformed` gives a point in no deformed cell a cell and
an extrapolated bilinear (u, v) — a preimage under the cell's extended map,
so :meth:`.Lattice.apply` reproduces it. Point by point
(:func:`extrapolate`), or, for stroke points, run by run
(:func:`extrapolate_runs`) so that a stroke leaving the lattice keeps its
shape as the lattice moves.

Arrays: ``p`` (N, 2) points; ``co`` (C, 12) per-cell bilinear coefficients
(:func:`.bilinear.quad_coeffs`); ``ctree`` a :class:`scipy.spatial.cKDTree`
of the deformed cell centres; ``cells`` (C, 2) int grid coordinates.
"""

import numpy as np

from . import grid
from .bilinear import inverse_bilinear_rows, least_squares_uv, outside_amount_uv
from .errors import LatticeError

__all__ = ["extrapolate", "extrapolate_runs", "check_offsets", "outside_runs"]


def extrapolate(n_cells, p, co, ctree):
    """Cell and extrapolated (u, v) of points lying in no deformed cell.

    Tries the 8, then 64 cells with the nearest deformed centres, then
    every cell, and keeps per point the preimage closest to its cell's
    unit square (ties: the nearer cell).  A bilinear map extended past
    its cell folds, so a far point may lie beyond the fold of the nearest
    cells; points no cell reaches get the nearest cell and a
    least-squares (u, v).
    """
    n = len(p)
    cell = np.full(n, -1, np.int64)
    uv = np.full((n, 2), np.nan)
    todo = np.arange(n)
    pq = grid.clip_for_query(p, ctree)
    coT = np.ascontiguousarray(co.T)
    for k in (8, 64, n_cells):
        k = min(k, n_cells)
        for chunk in np.array_split(todo, max(1, (len(todo) * k) // grid.CHUNK + 1)):
            if len(chunk) == 0:
                continue
            nb = np.asarray(ctree.query(pq[chunk], k=k)[1], dtype=np.int64).reshape(-1, k)
            c = np.take(coT, nb.reshape(-1), axis=1)
            u, v, ok = inverse_bilinear_rows(np.repeat(p[chunk, 0], k) - c[0],
                                              np.repeat(p[chunk, 1], k) - c[1], c)
            amount = np.where(ok, outside_amount_uv(u, v), np.inf).reshape(-1, k)
            kk = amount.argmin(axis=1)                # first minimum: the nearer cell
            rows = np.arange(len(chunk))
            found = np.isfinite(amount[rows, kk])
            at = (rows * k + kk)[found]
            cell[chunk[found]] = nb[found, kk[found]]
            uv[chunk[found], 0] = u[at]
            uv[chunk[found], 1] = v[at]
        todo = todo[cell[todo] < 0]
        if len(todo) == 0 or k == n_cells:
            break
    if len(todo):
        c0 = np.asarray(ctree.query(pq[todo], k=1)[1], dtype=np.int64).reshape(-1)
        cell[todo] = c0
        uv[todo] = least_squares_uv(p[todo], co[c0])
    return cell, uv

def extrapolate_runs(cells, p, outside, offsets, cell, uv, co, ctree, k=8, reach_weight=0.25):
    """Embed the outside points of strokes run by run, in place in ``cell``, ``uv``.

    Each maximal run of consecutive outside points of a stroke
    (:func:`outside_runs`) chooses its points' cells together, among the
    ``k`` cells with the nearest deformed centres of each point, by
    dynamic programming along the run (Viterbi), minimizing

        sum_i  reach_weight * reach_i  +  sum_i |X_i - X_{i+1}|,

    ``reach_i`` the distance (L-infinity, cell units) of point i's (u, v)
    from its cell's unit square, ``X_i = cells[cell_i] + uv_i`` its
    position in the rest lattice (grid units); the sum runs over the
    run's segments and the segments joining it to its inside neighbours
    in the stroke.  A run staying in one cell, or passing through
    neighbouring cells, has the rest length of its stroke; switching
    between cells that meet in the deformed lattice but lie apart at rest
    adds that gap, which is the jump the stroke would show as the lattice
    moves between the two.  Every (u, v) is a preimage under its cell's
    extended bilinear map (:func:`.bilinear.inverse_bilinear_rows`), so
    :meth:`.Lattice.apply` reproduces the points as :func:`extrapolate` does; a
    run with a point no candidate reaches is extrapolated point by point
    (:func:`extrapolate`).

    On the squash benchmark (``bench/bench_quality.py``) the strokes keep
    their shape for any ``reach_weight`` from 0.05 to 1; at 4 the tail
    tears again (the distance wins over the rest length, as point by
    point).
    """
    first, last, before, after = outside_runs(outside, offsets)
    length = last - first + 1
    idx = np.flatnonzero(outside)                       # run points, run after run
    run = np.repeat(np.arange(len(first)), length)
    k = min(k, len(cells))
    nb = np.asarray(ctree.query(grid.clip_for_query(p[idx], ctree), k=k)[1], np.int64).reshape(-1, k)
    c = np.take(np.ascontiguousarray(co.T), nb.reshape(-1), axis=1)
    u, v, ok = inverse_bilinear_rows(np.repeat(p[idx, 0], k) - c[0], np.repeat(p[idx, 1], k) - c[1], c)
    reach = np.where(ok, outside_amount_uv(u, v), np.inf).reshape(-1, k)
    u, v = np.where(ok, u, 0.0).reshape(-1, k), np.where(ok, v, 0.0).reshape(-1, k)
    # rest grid positions of the candidates (n, k), x and y apart (the same
    # values as an (n, k, 2) array, in fewer and cheaper operations)
    Xx, Xy = np.take(cells[:, 0], nb) + u, np.take(cells[:, 1], nb) + v

    def rest(i):
        """Rest grid positions (x, y) of the inside points ``i`` (the runs' neighbours)."""
        c = cell[i]
        return cells[c, 0] + uv[i, 0], cells[c, 1] + uv[i, 1]
    # forward pass over the positions j in the runs, every run at once
    # (runs longest first, so the runs still going at j are a prefix: their
    # costs are the first rows of ``cost``, kept in that order)
    R = len(first)
    order = np.argsort(-length, kind="stable")
    # going[j]: number of runs longer than j
    going = np.searchsorted(-length[order], -np.arange(1, int(length.max()) + 1), side="right")
    start = np.concatenate([[0], np.cumsum(length)[:-1]])      # run r's first row in idx
    first_row = start[order]
    cost = np.zeros((R, k))
    back = np.zeros((len(idx), k), np.int64)
    for j, m in enumerate(going):
        a = first_row[:m] + j
        node = reach_weight * reach[a]
        if j == 0:
            step = np.zeros((m, k))
            bi = before[order]
            b = np.flatnonzero(bi >= 0)
            p_in = bi[b]
            Ix, Iy = rest(p_in)
            step[b] = np.hypot(Xx[a[b]] - Ix[:, None], Xy[a[b]] - Iy[:, None])
            cost[:m] = node + step
        else:
            jump = np.hypot(Xx[a][:, None, :] - Xx[a - 1][:, :, None],
                            Xy[a][:, None, :] - Xy[a - 1][:, :, None])
            total = cost[:m, :, None] + jump                      # (run, from, to)
            back[a] = total.argmin(axis=1)
            cost[:m] = node + np.take_along_axis(total, back[a][:, None, :], axis=1)[:, 0]
    cost_sorted, cost = cost, np.empty_like(cost)
    cost[order] = cost_sorted                                   # back to run order
    end = start + length - 1
    b = after >= 0
    Ix, Iy = rest(after[b])
    cost[b] += np.hypot(Xx[end[b]] - Ix[:, None], Xy[end[b]] - Iy[:, None])
    pick = np.zeros(len(idx), np.int64)
    pick[end] = cost.argmin(axis=1)
    for j in range(len(going) - 1, 0, -1):
        a = first_row[:going[j]] + j
        pick[a - 1] = back[a, pick[a]]
    rows = np.arange(len(idx))
    cell[idx] = nb[rows, pick]
    uv[idx, 0] = u[rows, pick]
    uv[idx, 1] = v[rows, pick]
    lost = ~np.isfinite(cost.min(axis=1))[run]
    if np.any(lost):
        rest = idx[lost]
        cell[rest], uv[rest] = extrapolate(len(cells), p[rest], co, ctree)

def check_offsets(offsets, n_points):
    o = np.asarray(offsets)
    if o.ndim != 1 or len(o) == 0 or not np.issubdtype(o.dtype, np.integer):
        raise LatticeError(f"stroke offsets must be an (S + 1,) integer array, got {o.dtype} {o.shape}")
    o = o.astype(np.int64)
    if o[0] != 0 or o[-1] != n_points or np.any(np.diff(o) < 0):
        raise LatticeError(f"stroke offsets must rise from 0 to the {n_points} points")
    return o

def outside_runs(outside, offsets):
    """Maximal runs of consecutive outside points within strokes.

    Parameters
    ----------
    outside : (N,) bool
    offsets : (S + 1,) int64
        Stroke offsets (strokes are read open: a cyclic stroke's runs at its
        two ends stay two runs).

    Returns
    -------
    first, last : (R,) int64
        First and last point of each run, in point order.
    before, after : (R,) int64
        The inside point just before / after the run in its stroke, -1 at a
        stroke end.
    """
    n = len(outside)
    lengths = np.diff(offsets)
    stroke_start = np.zeros(n, bool)
    stroke_start[offsets[:-1][lengths > 0]] = True
    stroke_end = np.zeros(n, bool)
    stroke_end[offsets[1:][lengths > 0] - 1] = True
    prev_out = np.zeros(n, bool)
    prev_out[1:] = outside[:-1]
    next_out = np.zeros(n, bool)
    next_out[:-1] = outside[1:]
    first = np.flatnonzero(outside & (stroke_start | ~prev_out))
    last = np.flatnonzero(outside & (stroke_end | ~next_out))
    before = np.where(stroke_start[first], -1, first - 1)
    after = np.where(stroke_end[last], -1, last + 1)
    return first, last, before, after
