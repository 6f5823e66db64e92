# SPDX-License-Identifier: GPL-3.0-or-later
"""Square lattices (F1; paper §4, §6 "Strokes & lattices", Appendix A).

Tolerances: positions reproduced through a lattice to 1e-9 (absolute, for
drawings of size ~10); "inside" means the lattice's own INSIDE_TOL (1e-9 cell).
"""

import numpy as np
import pytest

from transient_embeddings.core import grid
from transient_embeddings.core import lattice as lm
from transient_embeddings.core.bilinear import quad_coeffs
from transient_embeddings.core.errors import LatticeError
from transient_embeddings.core.lattice import (MAX_CELLS, Lattice, LatticeEmbedding,
                                               bilinear_weights, inverse_bilinear)
from transient_embeddings.core.strokes import Strokes

ROUND_TRIP = 1e-9


def sample_segments(points, segments, n=400):
    """n + 1 points per segment, ends included."""
    t = np.linspace(0.0, 1.0, n + 1)[None, :, None]
    a = points[segments[:, 0]][:, None, :]
    b = points[segments[:, 1]][:, None, :]
    return (a + t * (b - a)).reshape(-1, 2)


def grid_block(i0, i1, j0, j1):
    jj, ii = np.mgrid[j0:j1 + 1, i0:i1 + 1]
    return np.stack([ii.ravel(), jj.ravel()], axis=1)


def cell_set(lat):
    return set(map(tuple, lat.cells.tolist()))


def bend(V, centre, amount=1.2, rot=0.7):
    """Smooth large bend, fold-free: the lattice is wrapped on an arc of
    ``amount`` radians (rows become concentric arcs, cells trapezoids, as
    in a bent arm), with a slight varying stretch, then rotated by ``rot``."""
    d = V - centre
    radius0 = max(np.ptp(d[:, 0]) / amount, 1.5 * np.abs(d[:, 1]).max())
    theta = d[:, 0] * (1.0 + 0.1 * np.sin(d[:, 0])) / radius0
    radius = radius0 - d[:, 1]
    x = radius * np.sin(theta)
    y = radius0 - radius * np.cos(theta)
    c, s = np.cos(rot), np.sin(rot)
    return centre + np.stack([c * x - s * y, s * x + c * y], axis=1)


def random_strokes(rng, n_strokes=30, n_pts=25, spread=4.0):
    polys = []
    for _ in range(n_strokes):
        c = rng.uniform(-spread, spread, 2)
        steps = rng.normal(0, 0.15, (n_pts, 2)).cumsum(axis=0)
        polys.append(c + steps)
    return Strokes.from_polylines(polys)


def embedded_samples(lat, rng, n=2000):
    """Points inside the rest lattice (random cell, random u, v) with their uv."""
    cell = rng.integers(0, lat.n_cells, n)
    uv = rng.uniform(0, 1, (n, 2))
    uv[:50] = np.round(uv[:50])            # some exactly on corners / borders
    return LatticeEmbedding(cell, uv)


# --------------------------------------------------------------------------
# conventions
# --------------------------------------------------------------------------
def test_conventions_of_corners_cells_and_triangles():
    cells = [[0, 0], [1, 0], [1, 1], [3, -2], [2, -2], [2, -1], [2, 0]]
    lat = Lattice(cells, 0.5, origin=(1.0, -2.0))
    assert lat.cells.dtype == np.int64 and lat.cells.shape == (7, 2)
    assert lat.corner_grid.dtype == np.int64 and lat.cell_corners.dtype == np.int64
    assert lat.triangles.dtype == np.int64 and lat.triangles.shape == (14, 3)
    np.testing.assert_array_equal(lat.corners, lat.origin + lat.cell_size * lat.corner_grid)
    offsets = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(lat.corner_grid[lat.cell_corners],
                                  lat.cells[:, None, :] + offsets[None])
    assert len(np.unique(lat.corner_grid, axis=0)) == lat.n_corners
    np.testing.assert_array_equal(lat.triangles[0::2], lat.cell_corners[:, [0, 1, 2]])
    np.testing.assert_array_equal(lat.triangles[1::2], lat.cell_corners[:, [0, 2, 3]])
    # counter-clockwise, area h^2 / 2 each
    np.testing.assert_allclose(lat.triangle_areas(), 0.125, rtol=0, atol=1e-15)
    # arrays are read-only values
    with pytest.raises(ValueError):
        lat.corners[0, 0] = 1.0


def test_constructor_keeps_first_occurrence_order_and_rebuilds_identically():
    lat = Lattice([[2, 0], [0, 0], [1, 0], [0, 0], [2, 0]], 1.0)
    np.testing.assert_array_equal(lat.cells, [[2, 0], [0, 0], [1, 0]])
    # corners numbered by first appearance in cell_corners, row by row
    assert lat.cell_corners[0].tolist() == [0, 1, 2, 3]
    again = Lattice(lat.cells, lat.cell_size, lat.origin)
    np.testing.assert_array_equal(again.cell_corners, lat.cell_corners)
    np.testing.assert_array_equal(again.corner_grid, lat.corner_grid)
    assert again.equals(lat)


def test_edges_and_triangle_neighbors_on_a_block():
    lat = Lattice(grid_block(0, 1, 0, 1), 1.0)           # 2 x 2 cells
    e = lat.edges()
    assert e.shape == (12, 2) and np.all(e[:, 0] < e[:, 1])
    assert len(np.unique(e, axis=0)) == 12
    d = np.linalg.norm(lat.corners[e[:, 0]] - lat.corners[e[:, 1]], axis=1)
    np.testing.assert_allclose(d, 1.0)
    assert lat.edges(diagonals=True).shape == (16, 2)
    nb = lat.triangle_neighbors()
    assert nb.dtype == np.int64 and nb.shape == (8, 2)       # 4 diagonals + 4 inner sides
    assert np.all(nb[:, 0] < nb[:, 1])
    for s, t in nb:
        assert len(set(lat.triangles[s]) & set(lat.triangles[t])) == 2
    # every pair of triangles sharing two corners is listed
    tri = [set(t) for t in lat.triangles.tolist()]
    brute = {(s, t) for s in range(8) for t in range(s + 1, 8) if len(tri[s] & tri[t]) == 2}
    assert brute == set(map(tuple, nb.tolist()))
    assert set(map(tuple, lat.cell_neighbors().tolist())) == {(0, 1), (2, 3), (0, 2), (1, 3)}


def test_components_of_a_disconnected_lattice():
    lat = Lattice([[5, 5], [0, 0], [1, 0], [6, 5], [1, 1], [0, 3]], 1.0)
    labels = lat.components()
    assert labels.tolist() == [0, 1, 1, 0, 1, 2]
    assert lat.n_components == 3 and not lat.is_connected()
    assert Lattice([[0, 0], [0, 1]], 1.0).is_connected()
    # corner contact is not a connection
    assert not Lattice([[0, 0], [1, 1]], 1.0).is_connected()


# --------------------------------------------------------------------------
# coverage of segments (§6 "Strokes & lattices")
# --------------------------------------------------------------------------
def assert_covers(lat, points, segments, n=400):
    s = sample_segments(points, segments, n)
    emb = lat.embed(s)
    assert emb.n_outside == 0, s[emb.outside][:5]
    # a sample strictly inside a grid cell must have exactly that cell
    q = lat.grid_coords(s)
    frac = q - np.floor(q)
    clear = np.all((frac > 1e-7) & (frac < 1 - 1e-7), axis=1)
    idx = lat.find_cells(np.floor(q[clear]).astype(np.int64))
    assert np.all(idx >= 0)


@pytest.mark.parametrize("connect", [True, False])
def test_every_point_of_every_segment_lies_in_a_cell(connect):
    rng = np.random.default_rng(1)
    pts = rng.uniform(-3, 3, (60, 2))
    seg = np.stack([np.arange(59), np.arange(1, 60)], axis=1)
    for h in (0.37, 1.0, 0.05):
        lat = Lattice.from_points(pts, seg, h, connect=connect, fill_holes=False)
        assert_covers(lat, pts, seg)


def test_segments_through_corners_and_along_grid_lines():
    # origin 0, h 1: integer coordinates are grid lines / corners
    pts = np.array([
        [0.5, 0.5], [3.5, 3.5],            # exact diagonal through corners
        [0.0, 0.0], [4.0, 4.0],            # diagonal from corner to corner
        [0.0, 5.0], [4.0, 5.0],            # along a grid line
        [6.0, 0.0], [6.0, 4.0],            # vertical grid line
        [0.5, 8.5], [3.5, 5.5],            # anti-diagonal through corners
        [1e-9, 10.0], [4.0, 14.0 - 1e-9],  # near-diagonal grazing corners
        [7.0, 7.0], [7.0, 7.0],            # zero-length on a corner
        [10.0, 0.3], [10.0 + 3e-12, 9.7],  # almost vertical on a grid line
    ])
    seg = np.arange(len(pts)).reshape(-1, 2)
    lat = Lattice.from_points(pts, seg, 1.0, origin=(0.0, 0.0), connect=False, fill_holes=False)
    assert_covers(lat, pts, seg, n=4000)
    # the supercover claims one cell at each corner crossing, not three
    diag = Lattice.from_points(pts[:2], [[0, 1]], 1.0, origin=(0, 0), connect=False,
                               fill_holes=False)
    assert cell_set(diag) == {(0, 0), (1, 1), (2, 2), (3, 3)}
    row = Lattice.from_points([[0.5, 0.5], [3.5, 0.5]], [[0, 1]], 1.0, origin=(0, 0),
                              connect=False, fill_holes=False)
    assert cell_set(row) == {(0, 0), (1, 0), (2, 0), (3, 0)}
    # connected, the diagonal needs one extra cell per corner crossing
    diag_c = Lattice.from_points(pts[:2], [[0, 1]], 1.0, origin=(0, 0), fill_holes=False)
    assert diag_c.is_connected() and diag_c.n_cells == 7


def test_random_near_diagonal_segments_through_corners():
    rng = np.random.default_rng(7)
    k = rng.integers(-20, 20, (200, 2)).astype(float)
    d = rng.integers(1, 6, 200)
    sign = rng.choice([-1.0, 1.0], (200, 2))
    a = k + rng.normal(0, 1e-10, (200, 2))
    b = k + sign * d[:, None] + rng.normal(0, 1e-10, (200, 2))
    pts = np.concatenate([a, b]) * 0.3 + 0.3 * 0.5      # corners of a 0.3 grid at 0.15 offset
    seg = np.stack([np.arange(200), np.arange(200, 400)], axis=1)
    lat = Lattice.from_points(pts, seg, 0.3, origin=(0.15, 0.15), connect=False,
                              fill_holes=False)
    assert_covers(lat, pts, seg, n=2000)


def test_from_strokes_covers_cyclic_closing_segments_and_is_connected():
    rng = np.random.default_rng(3)
    s = random_strokes(rng)
    s.stroke_attrs["cyclic"] = (np.arange(s.n_strokes) % 3 == 0)
    lat = Lattice.from_strokes(s, 0.4)
    assert lat.is_connected()
    assert_covers(lat, s.points, s.segments())
    assert lat.n_cells <= MAX_CELLS


def test_one_point_and_zero_length_strokes():
    s = Strokes.from_polylines([[(0.2, 0.2)], [(5.0, 5.0), (5.0, 5.0)], [(2.0, -3.0)]])
    lat = Lattice.from_strokes(s, 1.0)
    assert lat.is_connected()
    assert lat.embed(s.points).n_outside == 0
    alone = Lattice.from_strokes(Strokes.from_polylines([[(3.0, 4.0)]]), 0.5)
    assert alone.n_cells == 1
    np.testing.assert_allclose(alone.cell_centers()[0], [3.0, 4.0])
    zero = Lattice.from_strokes(Strokes.from_polylines([[(3.0, 4.0), (3.0, 4.0)]]), 0.5)
    assert zero.n_cells == 1
    # a point exactly on a grid line (explicit origin) is still inside
    on_line = Lattice.from_points([[1.0, 1.0]], None, 1.0, origin=(0, 0))
    assert on_line.n_cells == 1 and on_line.embed([[1.0, 1.0]]).n_outside == 0


def test_default_origin_centres_the_drawing_with_a_margin():
    rng = np.random.default_rng(4)
    for h in (0.1, 0.7, 3.0):
        p = rng.uniform(-5, 2, (50, 2))
        o = Lattice.default_origin(p, h)
        q = (p - o) / h
        n = np.maximum(np.ceil(np.ptp(p, axis=0) / h + 0.5), 1)
        assert np.all(q >= 0.25 - 1e-12) and np.all(q <= n - 0.25 + 1e-12)
        lat = Lattice.from_points(p, None, h)
        np.testing.assert_array_equal(lat.origin, o)
        assert lat.embed(p).n_outside == 0


def test_builds_are_deterministic_and_sorted():
    rng = np.random.default_rng(5)
    s = random_strokes(rng, 12)
    a = Lattice.from_strokes(s, 0.3)
    b = Lattice.from_strokes(s.subset(np.arange(s.n_strokes)[::-1]), 0.3, origin=a.origin)
    assert a.equals(b)
    keys = a.cells[:, 0] * 10 ** 6 + a.cells[:, 1]
    assert np.all(np.diff(keys) > 0)


# --------------------------------------------------------------------------
# connectivity (§6 "each new lattice is enforced to be connected")
# --------------------------------------------------------------------------
@pytest.mark.parametrize("gap", [1, 2, 5, 17])
def test_two_blobs_in_a_row_are_joined_with_exactly_the_gap(gap):
    # blob A covers cells x in [0, 2], blob B starts at x = 3 + gap (same rows)
    a = [[0.1, 0.2], [2.9, 0.2], [2.9, 1.8], [0.1, 1.8]]
    x0 = 3 + gap
    b = [[x0 + 0.1, 0.2], [x0 + 1.9, 0.2], [x0 + 1.9, 1.8]]
    s = Strokes.from_polylines([a, b])
    unjoined = Lattice.from_strokes(s, 1.0, origin=(0, 0), connect=False, fill_holes=False)
    assert unjoined.n_components == 2
    lat = Lattice.from_strokes(s, 1.0, origin=(0, 0), fill_holes=False)
    assert lat.is_connected()
    assert lat.n_cells - unjoined.n_cells == gap
    assert cell_set(unjoined) <= cell_set(lat)


def test_scattered_blobs_are_joined_with_few_cells():
    rng = np.random.default_rng(11)
    centres = rng.integers(-40, 40, (12, 2))
    pts = np.concatenate([c + rng.uniform(0.1, 2.9, (4, 2)) for c in centres])
    seg = np.concatenate([np.stack([np.arange(4 * k, 4 * k + 3), np.arange(4 * k + 1, 4 * k + 4)],
                                   axis=1) for k in range(12)])
    base = Lattice.from_points(pts, seg, 1.0, origin=(0, 0), connect=False, fill_holes=False)
    lat = Lattice.from_points(pts, seg, 1.0, origin=(0, 0), fill_holes=False)
    assert lat.is_connected()
    assert cell_set(base) <= cell_set(lat)
    # upper bound: a minimum spanning tree of the components under the Manhattan
    # distance between their nearest cells, each edge costing (distance - 1) cells
    labels = base.components()
    k = labels.max() + 1
    dist = np.full((k, k), np.inf)
    for i in range(k):
        for j in range(k):
            if i != j:
                ci, cj = base.cells[labels == i], base.cells[labels == j]
                dist[i, j] = np.abs(ci[:, None, :] - cj[None, :, :]).sum(axis=2).min()
    in_tree, cost = {0}, 0
    while len(in_tree) < k:
        d, j = min((dist[i, j], j) for i in in_tree for j in range(k) if j not in in_tree)
        in_tree.add(j)
        cost += d - 1
    assert lat.n_cells - base.n_cells <= cost


def test_corner_touching_cells_joined_by_one_cell():
    lat = Lattice.from_points([[0.5, 0.5], [1.5, 1.5]], None, 1.0, origin=(0, 0))
    assert lat.is_connected() and lat.n_cells == 3


# --------------------------------------------------------------------------
# hole filling
# --------------------------------------------------------------------------
def test_square_outline_gets_its_hole_filled():
    ring = [[0.5, 0.5], [6.5, 0.5], [6.5, 6.5], [0.5, 6.5], [0.5, 0.5]]
    s = Strokes.from_polylines([ring])
    filled = Lattice.from_strokes(s, 1.0, origin=(0, 0))
    hollow = Lattice.from_strokes(s, 1.0, origin=(0, 0), fill_holes=False)
    assert hollow.n_cells == 24 and filled.n_cells == 49
    assert cell_set(filled) == set(map(tuple, grid_block(0, 6, 0, 6).tolist()))


# --------------------------------------------------------------------------
# adding cells (§6 "add contiguous empty cells")
# --------------------------------------------------------------------------
def assert_prefix(old, new):
    np.testing.assert_array_equal(new.cells[:old.n_cells], old.cells)
    np.testing.assert_array_equal(new.corner_grid[:old.n_corners], old.corner_grid)
    np.testing.assert_array_equal(new.corners[:old.n_corners], old.corners)
    np.testing.assert_array_equal(new.cell_corners[:old.n_cells], old.cell_corners)
    np.testing.assert_array_equal(new.triangles[:old.n_triangles], old.triangles)


def test_with_cells_keeps_a_prefix_and_requires_contact():
    rng = np.random.default_rng(8)
    lat = Lattice.from_strokes(random_strokes(rng, 6), 0.5)
    border = lat.cells[np.argmax(lat.cells[:, 0])]
    extra = [border + [1, 0], border + [2, 0], border + [2, 1], tuple(lat.cells[0])]
    big = lat.with_cells(extra)
    assert_prefix(lat, big)
    assert big.n_cells == lat.n_cells + 3 and big.is_connected()
    assert lat.with_cells(lat.cells[:3]) is lat
    with pytest.raises(LatticeError, match="not edge-connected"):
        lat.with_cells([border + [2, 0]])                  # a gap of one cell
    small = Lattice([[0, 0], [1, 0]], 1.0)
    with pytest.raises(LatticeError, match="not edge-connected"):
        small.with_cells([[2, 1]])                         # corner contact only
    with pytest.raises(LatticeError, match="not edge-connected"):
        small.with_cells([[0, 1], [3, 0]])                 # one of two is off
    assert_prefix(small, small.with_cells([[2, 0], [2, 1]]))   # connected through each other


def test_with_rect_adds_cells_and_connects():
    lat = Lattice(grid_block(0, 2, 0, 1), 1.0)
    rect = lat.cells_in_rect((3.0, 0.0), (5.0, 2.0))
    assert set(map(tuple, rect.tolist())) == set(map(tuple, grid_block(3, 4, 0, 1).tolist()))
    near = lat.with_rect((3.0, 0.0), (5.0, 2.0))
    assert_prefix(lat, near)
    assert near.n_cells == 10 and near.is_connected()
    far = lat.with_rect((10.2, 5.2), (11.8, 6.8))          # 2 x 2 cells, away from the lattice
    assert_prefix(lat, far)
    assert far.is_connected()
    assert {(10, 5), (11, 6)} <= cell_set(far)
    # gap from (2, 1) to (10, 5) is 12 in Manhattan distance: 11 path cells
    assert far.n_cells == 6 + 4 + 11
    with pytest.raises(LatticeError):
        lat.with_rect((10.2, 5.2), (11.8, 6.8), connect=False)
    # a degenerate rectangle gives the cell holding it
    assert lat.cells_in_rect((0.5, 0.5), (0.5, 0.5)).tolist() == [[0, 0]]


def test_with_points_extends_to_new_strokes():
    rng = np.random.default_rng(9)
    s = random_strokes(rng, 5)
    lat = Lattice.from_strokes(s, 0.5)
    t = random_strokes(np.random.default_rng(10), 5, spread=8.0)
    big = lat.with_strokes(t)
    assert_prefix(lat, big)
    assert big.is_connected()
    assert_covers(big, t.points, t.segments())
    assert_covers(big, s.points, s.segments())
    assert lat.with_strokes(s) is lat                       # already covered


# --------------------------------------------------------------------------
# embedding in the rest lattice
# --------------------------------------------------------------------------
def test_embed_apply_round_trip_in_the_rest_lattice():
    rng = np.random.default_rng(12)
    s = random_strokes(rng)
    lat = Lattice.from_strokes(s, 0.25)
    pts = np.concatenate([s.points, lat.corners, lat.apply(embedded_samples(lat, rng))])
    emb = lat.embed(pts)
    assert emb.n_outside == 0
    assert np.all((emb.uv >= -lm.INSIDE_TOL) & (emb.uv <= 1 + lm.INSIDE_TOL))
    assert np.abs(lat.apply(emb) - pts).max() < ROUND_TRIP
    B = lat.bilinear_matrix(emb)
    assert B.shape == (len(pts), lat.n_corners) and B.format == "csr"
    assert np.all(np.diff(B.indptr) == 4)
    V = bend(lat.corners, lat.corners.mean(axis=0))
    np.testing.assert_allclose(B @ V, lat.apply(emb, V), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(B.sum(axis=1)).ravel(), 1.0, atol=1e-12)


def test_outside_points_are_reported_and_reproduced():
    lat = Lattice(grid_block(0, 3, 0, 3), 0.5, origin=(1.0, 2.0))
    inside = np.array([[1.2, 2.2], [2.9, 3.9], [1.0, 2.0], [3.0, 4.0]])   # incl. outer corners
    outside = np.array([[0.0, 0.0], [3.0 + 1e-6, 3.0], [100.0, -50.0], [2.0, 4.5]])
    pts = np.concatenate([inside, outside])
    emb = lat.embed(pts)
    assert emb.n_outside == 4
    np.testing.assert_array_equal(emb.outside, [False] * 4 + [True] * 4)
    assert np.all((emb.cell >= 0) & (emb.cell < lat.n_cells))
    assert np.abs(lat.apply(emb) - pts).max() < ROUND_TRIP * 100     # |p| ~ 100
    c, uv, out = emb                                              # unpacks like a tuple
    assert c is emb.cell and uv is emb.uv and out.sum() == 4 and len(emb) == 8
    # the cell given to an outside point is one next to it
    assert emb.cell[5] in lat.find_cells([[3, 1], [3, 2]])


def test_embedding_helpers():
    lat = Lattice(grid_block(0, 1, 0, 1), 1.0)
    emb = lat.embed([[0.5, 0.5], [1.5, 1.5], [9.0, 9.0]])
    sub = emb.subset(np.array([2, 0]))
    assert sub.cell.tolist() == [emb.cell[2], emb.cell[0]] and sub.n_outside == 1
    both = LatticeEmbedding.concatenate([emb, sub])
    assert len(both) == 5 and both.n_outside == 2
    np.testing.assert_allclose(emb.weights(), bilinear_weights(emb.uv))
    assert len(lat.embed(np.zeros((0, 2)))) == 0
    with pytest.raises(LatticeError):
        Lattice(grid_block(0, 0, 0, 0), 1.0).apply(emb)       # cells of another lattice


# --------------------------------------------------------------------------
# embedding in a deformed lattice (inverse bilinear, [Qui10], Appendix A)
# --------------------------------------------------------------------------
def test_embed_deformed_with_rest_corners_matches_embed():
    rng = np.random.default_rng(13)
    s = random_strokes(rng, 10)
    lat = Lattice.from_strokes(s, 0.3)
    pts = np.concatenate([s.points, rng.uniform(-8, 8, (300, 2))])
    a = lat.embed(pts)
    b = lat.embed_deformed(pts, lat.corners)
    np.testing.assert_array_equal(a.outside, b.outside)
    assert np.abs(lat.apply(b, lat.corners) - pts).max() < ROUND_TRIP


def test_round_trip_in_a_strongly_bent_and_rotated_lattice():
    rng = np.random.default_rng(14)
    s = random_strokes(rng, 30)
    lat = Lattice.from_strokes(s, 0.3)
    V = bend(lat.corners, lat.corners.mean(axis=0), amount=1.5, rot=2.0)
    assert np.all(lat.triangle_areas(V) > 0)                        # no fold
    ref = embedded_samples(lat, rng, 4000)
    P = lat.apply(ref, V)
    emb = lat.embed_deformed(P, V)
    assert emb.n_outside == 0
    assert np.abs(lat.apply(emb, V) - P).max() < ROUND_TRIP
    # fold-free: the same cell and (u, v) are found away from borders
    clear = np.all((ref.uv > 1e-6) & (ref.uv < 1 - 1e-6), axis=1)
    np.testing.assert_array_equal(emb.cell[clear], ref.cell[clear])
    np.testing.assert_allclose(emb.uv[clear], ref.uv[clear], atol=1e-9)
    B = lat.bilinear_matrix(emb)
    np.testing.assert_allclose(B @ V, lat.apply(emb, V), rtol=0, atol=1e-12)


def test_round_trip_with_non_convex_and_parallelogram_cells():
    lat = Lattice(grid_block(0, 5, 0, 4), 1.0)
    rng = np.random.default_rng(15)
    V = lat.corners @ np.array([[1.0, 0.0], [0.6, 1.0]])            # shear: parallelograms
    V = V.copy()
    inner = np.flatnonzero(np.all((lat.corner_grid > 0) & (lat.corner_grid < [6, 5]), axis=1))
    pushed = inner[[0, 5, 9]]
    V[pushed] += np.array([[0.9, 0.85], [-0.95, -0.8], [0.85, -0.9]])   # darts
    quads = V[lat.cell_corners]
    e1 = np.roll(quads, -1, axis=1) - quads
    e2 = np.roll(e1, -1, axis=1)
    turn = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    non_convex = np.any(turn < 0, axis=1) & np.any(turn > 0, axis=1)
    assert non_convex.sum() >= 3
    ref = embedded_samples(lat, rng, 3000)
    P = lat.apply(ref, V)
    emb = lat.embed_deformed(P, V)
    # where non-convex cells overlap their neighbours a point may be found in
    # another cell; it must still be reproduced exactly
    assert np.abs(lat.apply(emb, V) - P).max() < ROUND_TRIP
    assert emb.n_outside == 0


def test_nearly_degenerate_lattice_round_trip():
    lat = Lattice(grid_block(0, 3, 0, 3), 1.0)
    V = lat.corners * np.array([1.0, 1e-6])                         # squashed flat
    rng = np.random.default_rng(16)
    ref = embedded_samples(lat, rng, 500)
    P = lat.apply(ref, V)
    emb = lat.embed_deformed(P, V)
    assert emb.n_outside == 0
    assert np.abs(lat.apply(emb, V) - P).max() < ROUND_TRIP


def test_outside_points_in_a_deformed_lattice():
    rng = np.random.default_rng(17)
    lat = Lattice(grid_block(0, 7, 0, 3), 0.5)
    V = bend(lat.corners, lat.corners.mean(axis=0), amount=1.5, rot=0.4)
    ref = embedded_samples(lat, rng, 500)
    inside = lat.apply(ref, V)
    # outside: pushed away from the lattice along its outward normals / far away
    centre = V.mean(axis=0)
    far = centre + rng.normal(0, 1, (40, 2)) * 40
    rim = lat.apply(LatticeEmbedding(rng.integers(0, lat.n_cells, 60),
                                     rng.uniform(-0.5, 1.5, (60, 2))), V)
    emb_rim = lat.embed_deformed(rim, V)
    pts = np.concatenate([inside, far, rim])
    emb = lat.embed_deformed(pts, V)
    assert emb.n_outside == 40 + emb_rim.n_outside
    assert not emb.outside[:500].any() and emb.outside[500:540].all()
    assert emb_rim.n_outside > 0
    assert np.all((emb.cell >= 0) & (emb.cell < lat.n_cells))
    err = np.abs(lat.apply(emb, V) - pts).max(axis=1)
    assert err[:500].max() < ROUND_TRIP
    assert err.max() < 1e-7                                      # |p| up to ~150
    # an outside point's (u, v) lies outside its cell's unit square
    uv = emb.uv[emb.outside]
    assert np.all(np.any((uv < -lm.INSIDE_TOL) | (uv > 1 + lm.INSIDE_TOL), axis=1))


def _embed_deformed_by_definition(lat, pts, V):
    """Reference (test only): every point solved in every cell, the deepest
    accepting cell wins, ties to the lower index; -1 where none accepts."""
    n, c = len(pts), lat.n_cells
    quads = np.repeat(V[lat.cell_corners][None], n, axis=0).reshape(-1, 4, 2)
    uv, inside = inverse_bilinear(np.repeat(pts, c, axis=0), quads)
    uv, inside = uv.reshape(n, c, 2), inside.reshape(n, c)
    depth = np.minimum(np.minimum(uv[..., 0], 1 - uv[..., 0]), np.minimum(uv[..., 1], 1 - uv[..., 1]))
    depth = np.where(inside, depth, -np.inf)
    cell = np.argmax(depth, axis=1)                       # first maximum: the lower index
    found = inside.any(axis=1)
    return np.where(found, cell, -1), uv[np.arange(n), cell]


def test_embed_deformed_matches_its_definition_in_folded_and_non_convex_lattices():
    rng = np.random.default_rng(18)
    lat = Lattice(grid_block(0, 9, 0, 3), 1.0)
    V = lat.corners.copy()
    x = V[:, 0]
    V[:, 0] = np.where(x > 5, 10 - x, x)                    # folded back over itself
    V[:, 1] += np.where(x > 5, 0.3, 0.0)
    V += rng.normal(0, 0.3, V.shape)                        # and a few non-convex cells
    assert np.sum(quad_coeffs(V[lat.cell_corners])[:, 11] == 0) >= 3
    ref = embedded_samples(lat, rng, 1500)
    pts = np.concatenate([lat.apply(ref, V), rng.uniform(-2, 12, (300, 2))])
    want_cell, want_uv = _embed_deformed_by_definition(lat, pts, V)
    emb = lat.embed_deformed(pts, V)
    assert np.array_equal(emb.outside, want_cell < 0)
    inside = want_cell >= 0
    assert np.array_equal(emb.cell[inside], want_cell[inside])
    np.testing.assert_allclose(emb.uv[inside], want_uv[inside], rtol=0, atol=1e-12)
    assert np.abs(lat.apply(emb, V) - pts).max() < ROUND_TRIP


# --------------------------------------------------------------------------
# degenerate input and limits (SPEC §6 reliability rules)
# --------------------------------------------------------------------------
def test_degenerate_inputs_raise_lattice_error():
    good = Strokes.from_polylines([[(0, 0), (1, 1)]])
    with pytest.raises(LatticeError, match="no stroke points"):
        Lattice.from_strokes(Strokes.empty(), 0.5)
    with pytest.raises(LatticeError, match="no stroke points"):
        Lattice.from_points(np.zeros((0, 2)), None, 0.5)
    for h in (0, -1.0, np.nan, np.inf, "big"):
        with pytest.raises(LatticeError, match="cell size"):
            Lattice.from_strokes(good, h)
    bad = Strokes(np.array([[0.0, 0.0], [np.nan, 1.0]]), [0, 2], validate=False)
    with pytest.raises(LatticeError, match="NaN"):
        Lattice.from_strokes(bad, 0.5)
    lat = Lattice.from_strokes(good, 0.5)
    with pytest.raises(LatticeError, match="NaN"):
        lat.embed([[np.nan, 0.0]])
    with pytest.raises(LatticeError, match="NaN"):
        lat.embed_deformed([[np.inf, 0.0]], lat.corners)
    with pytest.raises(LatticeError):
        lat.embed_deformed([[0.0, 0.0]], lat.corners[:-1])
    with pytest.raises(LatticeError):
        Lattice([], 1.0)
    with pytest.raises(LatticeError):
        Lattice([[0.5, 0]], 1.0)
    with pytest.raises(LatticeError):
        Lattice.from_points([[0, 0], [1, 1]], [[0, 2]], 0.5)
    with pytest.raises(LatticeError):
        Lattice.from_points([[0, 0]], None, 0.5, origin=(np.nan, 0))


def test_over_max_cells_is_refused_fast_with_an_actionable_message():
    # a 1e6-wide drawing with a 1e-6 cell would need >1e12 cells: the lower
    # bound refuses it before anything of that size is allocated
    huge = Strokes.from_polylines([[(0.0, 0.0), (1e6, 1e6)], [(0.0, 1e6)]])
    with pytest.raises(LatticeError) as err:
        Lattice.from_strokes(huge, 1e-6)
    msg = str(err.value)
    assert "cell size" in msg and "250,000" in msg and "larger" in msg
    assert any(ch.isdigit() for ch in msg.split("need")[1])
    # isolated points far apart (no segment) are refused as fast when connecting
    with pytest.raises(LatticeError, match="larger cell size"):
        Lattice.from_points([[0, 0], [1e9, 0]], None, 1e-3)
    # refusals at each stage with a small limit
    ring = Strokes.from_polylines([[[0, 0], [30, 0], [30, 30], [0, 30], [0, 0]]])
    with pytest.raises(LatticeError, match="would need"):
        Lattice.from_strokes(ring, 1.0, max_cells=100)             # coverage > 100
    ok = Lattice.from_strokes(ring, 1.0, max_cells=200, fill_holes=False)
    assert ok.n_cells <= 200
    with pytest.raises(LatticeError, match="would need"):
        Lattice.from_strokes(ring, 1.0, max_cells=200)             # hole filling > 200
    # four dots at the corners of a 40-cell square: the extent bound (81) passes,
    # the joining paths (3 x 39) do not
    dots = Strokes.from_polylines([[(0.5, 0.5)], [(40.5, 0.5)], [(0.5, 40.5)], [(40.5, 40.5)]])
    with pytest.raises(LatticeError, match="would need"):
        Lattice.from_strokes(dots, 1.0, origin=(0, 0), max_cells=100)  # joining paths
    assert Lattice.from_strokes(dots, 1.0, origin=(0, 0), max_cells=121).n_cells == 121
    lat = Lattice.from_strokes(dots, 1.0, origin=(0, 0), connect=False)
    assert lat.n_cells == 4
    with pytest.raises(LatticeError, match="would need"):
        lat.cells_in_rect((0, 0), (1e4, 1e4))
    # for a single straight stroke the bound is tight: the suggested size fits
    line = Strokes.from_polylines([[(0.0, 0.0), (1e6, 0.7e6)]])
    with pytest.raises(LatticeError) as err:
        Lattice.from_strokes(line, 1.0)
    h = float(str(err.value).split("about ")[1].split(" ")[0])
    assert Lattice.from_strokes(line, h).n_cells <= MAX_CELLS


def test_overdrawn_scribble_beyond_the_traversal_limit_is_refused(monkeypatch):
    monkeypatch.setattr(grid, "MAX_TRAVERSAL", 1000)
    back_and_forth = np.tile([[0.0, 0.0], [10.0, 0.0]], (100, 1))
    with pytest.raises(LatticeError, match="larger cell size"):
        Lattice.from_points(back_and_forth, np.stack([np.arange(199), np.arange(1, 200)], 1), 0.1)


def test_points_far_from_an_explicit_origin_are_refused():
    with pytest.raises(LatticeError, match="origin"):
        Lattice.from_points([[1e300, 0.0]], None, 1.0, origin=(0, 0))
    lat = Lattice(grid_block(0, 1, 0, 1), 1.0)
    emb = lat.embed([[1e300, -1e300]])                 # embedding never refuses a point
    assert emb.n_outside == 1 and 0 <= emb.cell[0] < lat.n_cells
