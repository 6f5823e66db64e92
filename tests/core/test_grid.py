# SPDX-License-Identifier: GPL-3.0-or-later
"""The cell-set toolkit of lattices: lookups, candidate boxes, holes (paper §6).

Exact comparisons throughout (integer cells); the references are
``scipy.ndimage.binary_fill_holes`` and brute-force box tests.
"""

import numpy as np
from scipy import ndimage

from transient_embeddings.core import grid as gm

from test_lattice import grid_block


def test_hole_cells_match_binary_fill_holes():
    rng = np.random.default_rng(2)
    for trial in range(40):
        shape = tuple(rng.integers(3, 25, 2))
        occ = rng.random(shape) < rng.uniform(0.3, 0.8)
        if not occ.any():
            continue
        cells = np.argwhere(occ).astype(np.int64) + rng.integers(-50, 50, 2)
        expected = ndimage.binary_fill_holes(occ) & ~occ
        got = gm.hole_cells(cells)
        grid = np.zeros(shape, bool)
        loc = got - (cells.min(axis=0) - np.argwhere(occ).min(axis=0))
        grid[loc[:, 0], loc[:, 1]] = True
        assert np.array_equal(grid, expected), trial
        assert len(got) == expected.sum()
    # a diagonal (corner-only) gap does not let the outside in (4-connectivity)
    diamond = np.array([[1, 0], [0, 1], [2, 1], [1, 2]])
    assert gm.hole_cells(diamond).tolist() == [[1, 1]]


def test_box_candidates_are_exactly_the_boxes_holding_each_point():
    rng = np.random.default_rng(19)
    cases = []
    lo = rng.uniform(0, 10, (300, 2))
    cases.append((lo, lo + rng.uniform(0, 0.8, (300, 2))))            # typical boxes
    lo2 = lo.copy()
    cases.append((lo2, lo2 + np.where(np.arange(300)[:, None] < 3, 9.0, 0.3)))   # a few huge ones
    far = np.concatenate([lo[:150], lo[150:] + 1e6])                  # two clusters far apart
    cases.append((far, far + 0.5))
    cases.append((lo, lo.copy()))                                     # zero-size boxes
    for lo_, hi_ in cases:
        inner = lo_[rng.integers(0, len(lo_), 400)] + rng.uniform(0, 1, (400, 2)) * (hi_ - lo_)[
            rng.integers(0, len(lo_), 400)]
        pts = np.concatenate([inner, lo_[:50], hi_[:50], rng.uniform(-5, 15, (300, 2))])
        pi, ci = gm.box_candidates(pts, lo_, hi_)
        assert np.all(np.diff(pi) >= 0)
        inside = np.all((pts[:, None, :] >= lo_[None]) & (pts[:, None, :] <= hi_[None]), axis=2)
        want = set(zip(*np.nonzero(inside)))
        got = set(zip(pi.tolist(), ci.tolist()))
        assert got == set((int(a), int(b)) for a, b in want)


def test_cell_lookup_table_and_sorted_keys_agree():
    rng = np.random.default_rng(20)
    compact = grid_block(-3, 20, 5, 14)
    stairs = np.concatenate([np.stack([np.arange(400), np.arange(400)], 1),
                             np.stack([np.arange(400) + 1, np.arange(400)], 1)])   # a huge bounding box
    for cells in (compact, stairs):
        index = gm.CellIndex(cells)
        assert (index.table is not None) == (cells is compact)
        want = {tuple(c): i for i, c in enumerate(cells.tolist())}
        q = np.concatenate([cells, rng.integers(-10, 420, (2000, 2)), [[2 ** 40, 0], [-2 ** 40, 7]]])
        got = index.find(q)
        assert got.tolist() == [want.get(tuple(c), -1) for c in q.tolist()]


def _reference_traverse(a, b):
    """Cells of every piece between sorted crossing times, every segment sorted (the
    plain supercover :func:`grid.traverse` reproduces)."""
    lo_k = np.floor(np.minimum(a, b)) + 1
    n = np.maximum(np.ceil(np.maximum(a, b)) - 1 - lo_k + 1, 0).astype(np.int64)
    out = []
    for i in range(len(a)):
        ts = [0.0, 1.0]
        for axis in (0, 1):
            for r in range(n[i, axis]):
                k = lo_k[i, axis] + r
                ts.append((k - a[i, axis]) / (b[i, axis] - a[i, axis]))
        ts.sort()
        for t0, t1 in zip(ts, ts[1:]):
            if t1 > t0:
                tm = 0.5 * (t0 + t1)
                out.append(np.floor(a[i] + tm * (b[i] - a[i])).astype(np.int64))
    return np.array(out, np.int64).reshape(-1, 2), lo_k, n


def test_traverse_claims_the_cells_of_sorting_every_segment():
    # short segments (no or one crossing: the unsorted paths), long ones, segments
    # along and ending on grid lines, through corners, of length zero
    rng = np.random.default_rng(7)
    a = rng.uniform(-4, 4, (600, 2))
    b = a + rng.normal(0, 1, (600, 2)) * rng.choice([0.05, 0.4, 3.0], (600, 1))
    a[:40], b[:40] = np.round(a[:40]), np.round(a[:40]) + rng.integers(-3, 4, (40, 2))
    a[40:60, 1] = b[40:60, 1] = np.round(a[40:60, 1])
    b[60:80] = np.round(b[60:80])
    b[80:90] = a[80:90]
    a[90:100], b[90:100] = [0.5, 0.5], [1.5, 1.5]
    want, lo_k, n = _reference_traverse(a, b)
    got = gm.traverse(a, b, lo_k, n)
    key = lambda c: np.sort(gm.encode(c))   # noqa: E731 - the multiset of claimed cells
    assert np.array_equal(key(got), key(want))
    assert np.array_equal(gm.sorted_unique(gm.encode(got)), np.unique(gm.encode(want)))


def test_column_reductions_are_numpys():
    p = np.random.default_rng(3).normal(size=(50, 2))
    assert np.array_equal(gm.column_min(p), p.min(axis=0))
    assert np.array_equal(gm.column_max(p), p.max(axis=0))
