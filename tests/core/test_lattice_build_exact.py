# SPDX-License-Identifier: GPL-3.0-or-later
"""The lattice build's fast paths give exactly what they replace (issue 27).

``Lattice.from_points`` / ``from_strokes`` claim cells on a dense table
(segments within a cell or between edge-adjacent cells without traversal),
grow them on a dense occupancy grid (``grid.build``) and number the corners
of sorted cells without sorting.  Each test compares them with the code they
replace, kept here as the reference (the build of main at 301411b: every
segment traversed by sorting its crossing times, ``grid.grow`` with the
original joining loop, corners numbered by ``np.unique``): the same cells,
corners, cell corners and refusals, bit for bit, on the Table 1 keys, the
tiled fish of the large bench case, the drawings of ``tools/drawings.py`` and
small or degenerate inputs (one point, straight lines, strokes along grid
lines, points on or next to grid lines, huge coordinates).
"""

import importlib.util
import pathlib

import numpy as np
import pytest
from scipy.spatial import cKDTree

import drawings as D
from transient_embeddings.core import Strokes, grid
from transient_embeddings.core.errors import LatticeError
from transient_embeddings.core.lattice import MAX_CELLS, Lattice


# the random polylines of the traversal's test (long jumps, ends on grid lines and
# corners, random walks, axis-parallel runs along grid lines)
_spec = importlib.util.spec_from_file_location(
    "_fast_paths_exact", pathlib.Path(__file__).with_name("test_fast_paths_exact.py"))
_fast_paths = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_fast_paths)
_polylines = _fast_paths._polylines


# -- the reference: the build as it was ------------------------------------------
def _ref_covered(q, seg, isolated):
    keys = [grid.encode(np.floor(q[isolated]).astype(np.int64))]
    if len(seg):
        a, b = q[seg[:, 0]], q[seg[:, 1]]
        lo_k = np.floor(np.minimum(a, b)) + 1
        n = np.maximum(np.ceil(np.maximum(a, b)) - 1 - lo_k + 1, 0).astype(np.int64)
        keys.append(grid.encode(grid._traverse_sorted(a, b, lo_k, n, np.arange(len(a)))))
    return np.unique(np.concatenate(keys))


def _ref_join_cells(cells, cell_size, max_cells):
    index = grid.CellIndex(cells)
    labels, k = grid.components(cells, index)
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
        path = grid._l_path(near[bi], cells[bi])
        n_added += len(path)
        if n + n_added > max_cells:
            raise grid.too_many_cells(n + n_added, cell_size, max_cells, at_least=True)
        added.append(path)
        nb = index.find((path[:, None, :] + grid.NEIGHBOUR_OFFSETS[None]).reshape(-1, 2))
        touched = np.unique(np.concatenate([labels[nb[nb >= 0]], labels[[bi]]]))
        touched = touched[~in_s[touched]]
        in_s[touched] = True
        new = np.concatenate([path, cells[np.isin(labels, touched)]])
    return np.concatenate(added)


def _ref_grow(seed, cell_size, max_cells, connect, fill_holes):
    cells = grid.decode(np.unique(grid.encode(seed)))
    if len(cells) > max_cells:
        raise grid.too_many_cells(len(cells), cell_size, max_cells)
    if connect:
        cells = np.concatenate([cells, _ref_join_cells(cells, cell_size, max_cells)])
    if fill_holes:
        cells = np.concatenate([cells, grid.hole_cells(cells, cell_size, max_cells)])
    return cells[np.argsort(grid.encode(cells), kind="stable")]


def _ref_numbering(c):
    _, first = np.unique(grid.encode(c), return_index=True)
    c = c[np.sort(first)]
    ij = (c[:, None, :] + grid.CORNER_OFFSETS[None]).reshape(-1, 2)
    _, first, inv = np.unique(grid.encode(ij), return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(first), np.int64)
    rank[order] = np.arange(len(first), dtype=np.int64)
    return c, rank[inv.reshape(-1)].reshape(len(c), 4), ij[first[order]]


def _ref_build(points, segments, h, origin=None, fill_holes=True, max_cells=MAX_CELLS, connect=True):
    """(cells, cell_corners, corner_grid, corners) of the old from_points, or its error message."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    seg = np.asarray(segments, np.int64).reshape(-1, 2)
    try:
        if origin is None:
            lo, hi = p.min(axis=0), p.max(axis=0)
            n = np.maximum(np.ceil((hi - lo) / h + 0.5), 1.0)
            origin = 0.5 * (lo + hi) - 0.5 * n * h
        o = np.asarray(origin, np.float64)
        q = (p - o) / h
        if connect:
            grid.check_extent(q, h, max_cells)
        if np.any(np.abs(q) > grid.COORD_LIMIT - 2):
            raise LatticeError("far")
        isolated = np.ones(len(p), bool)
        isolated[seg.reshape(-1)] = False
        if len(seg):
            a, b = q[seg[:, 0]], q[seg[:, 1]]
            lo_k = np.floor(np.minimum(a, b)) + 1
            n = np.maximum(np.ceil(np.maximum(a, b)) - 1 - lo_k + 1, 0).astype(np.int64)
            lower = int(max(n[:, 0].max(), n[:, 1].max())) + 1
            if lower > max_cells:
                raise grid.too_many_cells(lower, h, max_cells, at_least=True)
        keys = _ref_covered(q, seg, isolated)
        if len(keys) > max_cells:
            raise grid.too_many_cells(len(keys), h, max_cells, at_least=True)
        cells = _ref_grow(grid.decode(keys), h, max_cells, connect, fill_holes)
    except LatticeError as err:
        return str(err)
    cells, cell_corners, corner_grid = _ref_numbering(cells)
    return cells, cell_corners, corner_grid, o + h * corner_grid.astype(np.float64)


def _check_same(points, segments, h, **kw):
    ref = _ref_build(points, segments, h, **kw)
    try:
        lat = Lattice.from_points(points, segments, h, **kw)
    except LatticeError as err:
        assert str(err) == ref or (ref == "far" and "cells from the lattice origin" in str(err))
        return None
    assert not isinstance(ref, str), f"the reference refused: {ref}"
    for got, want in zip((lat.cells, lat.cell_corners, lat.corner_grid, lat.corners), ref):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    return lat


def _check_strokes(s, h, **kw):
    lat = _check_same(s.points, s.segments(), h, **kw)
    if lat is not None:
        assert Lattice.from_strokes(s, h, **kw).equals(lat)
    return lat


# -- drawings ----------------------------------------------------------------------
def _keys():
    return list(D.table1_keys())


def test_table1_keys_and_the_tiled_large_case():
    for s in _keys():
        lat = _check_strokes(s, D.TABLE1_CELL)
        assert 700 < lat.n_cells < 800
        lo, hi = s.bounds()
        step = 1.15 * float(np.max(hi - lo))
        tiled = Strokes.concatenate([s.with_points(s.points + step * np.array([i % 2, i // 2]))
                                     for i in range(4)])
        _check_strokes(tiled, D.TABLE1_CELL)


def test_the_fish_of_the_long_case():
    from transient_embeddings.core.lattice import default_cell_size
    a = D.rough_fish(seed=1)
    b = D.second_key(a)
    for h in (default_cell_size([a, b]), D.TABLE1_CELL):
        for s in (a, b):
            _check_strokes(D.as_stored(s), h)


@pytest.mark.parametrize("h", [0.02, 0.054, 0.11, 0.3, 1.7])
def test_drawings_of_the_tools_at_several_cell_sizes(h):
    shapes = [D.rough_ball(seed=3), D.rough_ball(radius=0.2, squash=0.5, seed=4),
              D.rough_fish(seed=2, bend=0.2, angle=0.7, offset=(3.3, -1.2)),
              D.restroke(D.rough_fish(seed=6), seed=1), D.table1_drawing(seed=4)]
    for s in shapes:
        _check_strokes(s, h)
        _check_strokes(s, h, fill_holes=False)
        _check_strokes(s, h, connect=False)
        _check_strokes(s, h, origin=(0.0, 0.0))


# -- small and degenerate inputs ----------------------------------------------------
def _cases():
    line = np.stack([np.linspace(-2, 3, 40), np.full(40, 1.0)], axis=1)
    yield "one point", [[0.3, 0.7]], [], 1.0
    yield "one point on a corner", [[2.0, -3.0]], [], 1.0
    yield "two equal points", [[0.5, 0.5], [0.5, 0.5]], [[0, 1]], 1.0
    yield "a straight line on a grid line", line, [[i, i + 1] for i in range(39)], 1.0
    yield "a straight line between grid lines", line + [0, 0.5], [[i, i + 1] for i in range(39)], 1.0
    yield "a long diagonal through corners", [[0, 0], [50, 50]], [[0, 1]], 1.0
    yield "a vertical segment", [[0.25, -7.5], [0.25, 9.5]], [[0, 1]], 0.5
    sq = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]], float)
    yield "a square along cell boundaries", sq, [[i, i + 1] for i in range(4)], 1.0
    yield "a ring with a hole", sq * 2 + 0.5, [[i, i + 1] for i in range(4)], 1.0
    yield "two blobs far apart", [[0, 0], [0.4, 0.4], [30, 12], [30.4, 12.3]], [[0, 1], [2, 3]], 1.0
    yield "isolated points only", [[0, 0], [5.5, 0.5], [2.5, 7.5]], [], 1.0
    rng = np.random.default_rng(11)
    g = rng.integers(-6, 6, size=(300, 2)).astype(float)
    yield "every point on a grid corner", g, np.stack([np.arange(299), np.arange(1, 300)], 1), 1.0
    near = g + rng.choice([-1, 1], size=g.shape) * rng.choice([1e-5, 1e-6, 1e-7, 1e-12, 0.0], size=g.shape)
    yield "points next to grid lines", near, np.stack([np.arange(299), np.arange(1, 300)], 1), 1.0
    walk = np.cumsum(rng.normal(size=(400, 2)) * 0.4, axis=0)
    for big in (1e5, 2.0 ** 20 - 3, 2.0 ** 20 + 7, 3e8):
        yield f"huge coordinates {big:g}", walk + big, np.stack([np.arange(399), np.arange(1, 400)], 1), 1.0
    yield "tiny cells", walk * 1e-6, np.stack([np.arange(399), np.arange(1, 400)], 1), 1e-7


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
def test_small_and_degenerate_inputs(case):
    _, p, seg, h = case
    p = np.asarray(p, float)
    seg = np.asarray(seg, np.int64).reshape(-1, 2)
    for origin in (None, (0.0, 0.0), (0.5, -0.25)):
        for fill, connect in ((True, True), (False, True), (True, False)):
            _check_same(p, seg, h, origin=origin, fill_holes=fill, connect=connect)


@pytest.mark.parametrize("seed", range(6))
def test_random_strokes_and_refusals(seed):
    rng = np.random.default_rng(100 + seed)
    for kind in range(4):
        lines = [_polylines(rng, kind, int(rng.integers(0, 60))) for _ in range(int(rng.integers(1, 12)))]
        s = Strokes.from_polylines(lines)
        cyc = Strokes(s.points, s.offsets, s.point_attrs, {"cyclic": rng.random(s.n_strokes) < 0.5})
        for h in (0.37, 1.0, 2.5):
            _check_strokes(cyc, h, origin=(0.0, 0.0))
            _check_strokes(cyc, h)
            for max_cells in (1, 5, 40, 200):          # refused at each stage, with the same message
                _check_same(cyc.points, cyc.segments(), h, max_cells=max_cells)


# -- the parts ---------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_covered_cells_are_those_of_traversing_every_segment(seed):
    rng = np.random.default_rng(seed)
    for kind in range(4):
        q = _polylines(rng, kind, int(rng.integers(1, 3000)))
        if seed % 2:
            q = q + rng.choice([0.0, 1e-7, -1e-9, 1e-13], size=q.shape)
        seg = np.stack([np.arange(len(q) - 1), np.arange(1, len(q))], axis=1)
        seg = seg[rng.random(len(seg)) < 0.9]
        isolated = np.ones(len(q), bool)
        isolated[seg.reshape(-1)] = False
        got = grid.covered_cells(q, seg, isolated, 1.0, 10 ** 9, False)
        np.testing.assert_array_equal(got, _ref_covered(q, seg, isolated))


def _blobs(rng):
    """Random cell sets: scattered blobs with holes, several components."""
    occ = rng.random((int(rng.integers(1, 40)), int(rng.integers(1, 40)))) < rng.uniform(0.15, 0.8)
    ij = np.argwhere(occ).astype(np.int64) + rng.integers(-50, 50, size=2)
    return ij if len(ij) else np.array([[0, 0]], np.int64)


@pytest.mark.parametrize("seed", range(4))
def test_build_is_grow(seed):
    rng = np.random.default_rng(seed)
    for _ in range(12):
        cells = grid.decode(np.unique(grid.encode(_blobs(rng))))
        for connect, fill in ((True, True), (True, False), (False, True)):
            want = _ref_grow(cells, 1.0, MAX_CELLS, connect, fill)
            np.testing.assert_array_equal(grid.build(cells, 1.0, MAX_CELLS, connect, fill), want)
            np.testing.assert_array_equal(grid.grow(np.zeros((0, 2), np.int64), cells, 1.0,
                                                    MAX_CELLS, connect, fill), want)
            limit = len(want) - 1
            if limit >= len(cells):
                with pytest.raises(LatticeError) as ref:
                    _ref_grow(cells, 1.0, limit, connect, fill)
                with pytest.raises(LatticeError) as got:
                    grid.build(cells, 1.0, limit, connect, fill)
                assert str(got.value) == str(ref.value)


@pytest.mark.parametrize("seed", range(4))
def test_corners_of_sorted_cells_are_numbered_as_by_unique(seed):
    rng = np.random.default_rng(seed)
    for _ in range(30):
        cells = grid.decode(np.unique(grid.encode(_blobs(rng))))
        lat = Lattice(cells, 0.5, (0.25, -1.0))
        c, cc, cg = _ref_numbering(cells)
        np.testing.assert_array_equal(lat.cells, c)
        np.testing.assert_array_equal(lat.cell_corners, cc)
        np.testing.assert_array_equal(lat.corner_grid, cg)
        perm = rng.permutation(len(cells))                # any other order: the general path
        lat = Lattice(cells[perm], 0.5)
        for got, want in zip((lat.cells, lat.cell_corners, lat.corner_grid), _ref_numbering(cells[perm])):
            np.testing.assert_array_equal(got, want)


def test_segments_are_those_of_the_stroke_index():
    rng = np.random.default_rng(2)
    lengths = rng.integers(0, 5, size=60)
    lengths[:3] = 0                                        # empty strokes first and last
    lengths[-2:] = 0
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    s = Strokes(rng.normal(size=(offsets[-1], 2)), offsets, stroke_attrs={"cyclic": rng.random(60) < 0.5})
    idx = np.arange(s.n_points - 1)
    same = s.stroke_index[:-1] == s.stroke_index[1:]
    want = np.stack([idx[same], idx[same] + 1], axis=1)
    np.testing.assert_array_equal(s.segments(close_cyclic=False), want)
    assert s.segments().dtype == np.int64


def test_extra_points_are_those_of_hypot():
    from transient_embeddings.core.strokes import _extra_points
    rng = np.random.default_rng(9)
    n = 20000
    k = rng.integers(0, 40, n).astype(float)
    base = np.array([[3.0, 4.0], [5.0, 12.0], [1.0, 0.0], [0.0, 1.0], [8.0, 15.0]])[rng.integers(0, 5, n)]
    spacing = 0.0137
    d = base / np.hypot(base[:, 0], base[:, 1])[:, None] * (k * spacing)[:, None]   # lengths ~ k spacings
    d *= 1 + rng.choice([0.0, 1e-16, -1e-16, 3e-16, 1e-13, -1e-13], size=(n, 1))
    d[:n // 4] = rng.normal(size=(n // 4, 2)) * rng.choice([1e-3, 1.0, 30.0], size=(n // 4, 1))
    for dx, dy, sp in ((d[:, 0], d[:, 1], spacing), (d[:, 0] * 1e155, d[:, 1] * 1e155, spacing * 1e155),
                       (d[:, 0] * 1e-160, d[:, 1] * 1e-160, 1e-150), (d[:, 0], -d[:, 1], 1.0)):
        want = np.maximum(np.ceil(np.hypot(dx, dy) / sp).astype(np.int64) - 1, 0)
        np.testing.assert_array_equal(_extra_points(dx.copy(), dy.copy(), sp), want)


def _quads(rng, n):
    """Deformed cells: squares, sheared, folded, flat and huge or tiny ones."""
    base = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    q = base[None] + rng.normal(size=(n, 4, 2)) * rng.choice([0.0, 0.05, 0.4, 1.5], size=(n, 1, 1))
    q *= rng.choice([1e-9, 1.0, 1e6], size=(n, 1, 1))
    q[: n // 8, 2] = q[: n // 8, 1]                             # a corner doubled
    q[n // 8: n // 4] = q[n // 8: n // 4, :1]                   # one point
    return q + rng.normal(size=(n, 1, 2)) * 10


def test_quad_coefficients_and_boxes_are_those_of_the_row_formulas():
    from transient_embeddings.core.bilinear import cross2, quad_coeffs
    from transient_embeddings.core.lattice import _quad_boxes
    q = _quads(np.random.default_rng(4), 4000)
    a, b, c, d = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    m = 0.25 * (a + b + c + d)
    size = np.maximum(np.maximum(np.abs(a - m), np.abs(b - m)), np.maximum(np.abs(c - m), np.abs(d - m)))
    size = np.maximum(np.maximum(size[:, 0], size[:, 1]), 1e-300)
    e, f, g = b - a, d - a, a - b + c - d
    gxf, exf, exg = cross2(g, f), cross2(e, f), cross2(e, g)
    jac = np.stack([exf, exf + exg, exf + gxf, exf + exg + gxf])
    one = np.all(jac > 0, axis=0) | np.all(jac < 0, axis=0)
    want = np.concatenate([a, e, f, g, size[:, None], gxf[:, None], exf[:, None],
                           one.astype(np.float64)[:, None]], axis=1)
    np.testing.assert_array_equal(quad_coeffs(q), want)
    centres, radius, lo, hi = _quad_boxes(q)
    np.testing.assert_array_equal(centres, m)
    np.testing.assert_array_equal(radius, np.sqrt(np.max(np.stack(
        [np.sum((x - m) ** 2, axis=1) for x in (a, b, c, d)]), axis=0)))
    np.testing.assert_array_equal(lo, np.minimum(np.minimum(a, b), np.minimum(c, d)))
    np.testing.assert_array_equal(hi, np.maximum(np.maximum(a, b), np.maximum(c, d)))


def test_find_floored_is_find_of_the_clipped_cells():
    rng = np.random.default_rng(8)
    for cells in (_blobs(rng), _blobs(rng) * 5000, np.array([[3, -7]])):     # table, keys, one cell
        cells = grid.decode(np.unique(grid.encode(cells)))
        index = grid.CellIndex(cells)
        lo, hi = cells.min(axis=0) - 3, cells.max(axis=0) + 3
        f = np.floor(rng.uniform(lo, hi + 1, size=(5000, 2)))
        f[:50] = rng.choice([-1e300, -2.0 ** 40, -2.0 ** 31 - 1, 2.0 ** 31 + 1, 2.0 ** 35, 1e300], size=(50, 2))
        f[50:60] = cells[:1]
        for g in (f, f[60:], f[:0]):
            want = index.find(np.clip(g, -(1 << 31), 1 << 31).astype(np.int64))
            np.testing.assert_array_equal(index.find_floored(g), want)


def test_one_point_and_empty_strokes():
    rng = np.random.default_rng(12)
    lengths = rng.choice([0, 1, 1, 2, 3, 7], size=80)
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    pts = np.cumsum(rng.normal(size=(offsets[-1], 2)) * 0.7, axis=0)
    s = Strokes(pts, offsets, stroke_attrs={"cyclic": rng.random(80) < 0.5})
    for h in (0.5, 1.0, 3.0):
        _check_strokes(s, h)
        _check_strokes(s, h, connect=False, fill_holes=False)
