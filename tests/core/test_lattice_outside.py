# SPDX-License-Identifier: GPL-3.0-or-later
"""Strokes leaving a deformed lattice (F1 "out-of-lattice points are handled
explicitly"; ``Lattice.embed_deformed(..., offsets=...)``).

Tolerances: positions reproduced through a lattice to 1e-9 (absolute, for
drawings of size ~10), as in test_lattice.py.
"""

import numpy as np
import pytest

from transient_embeddings.core.errors import LatticeError
from transient_embeddings.core.lattice import Lattice
from transient_embeddings.core.strokes import Strokes

from test_lattice import bend, random_strokes

ROUND_TRIP = 1e-9


def fork():
    """Two prongs (rows j = 0 and j = 3, i = 0..4) joined by a spine at i = 0,
    and the lattice with the upper prong pulled down towards the lower one
    for x >= 2 (as a registration squeezes a tail): the prongs' tips lie
    0.6 apart in V, 2 apart at rest."""
    cells = [(i, 0) for i in range(5)] + [(0, 1), (0, 2)] + [(i, 3) for i in range(5)]
    lat = Lattice(cells, 1.0)
    g = lat.corner_grid
    V = lat.corners.copy()
    V[:, 1] -= np.where(g[:, 1] >= 3, 1.4 * np.clip(g[:, 0] - 0.0, 0, 2) / 2, 0.0)
    assert np.all(lat.triangle_areas(V) > 0)
    return lat, V


def fork_stroke():
    """From inside the lower tip out to the right, between the two tips,
    wavering about the line half-way between them (y = 1.3)."""
    x = np.arange(5.2, 7.0, 0.1)
    y = 1.3 + 0.05 * (-1.0) ** np.arange(len(x))
    return np.concatenate([[[4.9, 0.9], [5.05, 1.05]], np.stack([x, y], axis=1)])


def max_segment(points):
    return np.hypot(*np.diff(points, axis=0).T).max()


def test_a_run_of_outside_points_leaving_one_cell_stays_in_that_cell():
    lat, V = fork()
    pts = fork_stroke()
    offsets = np.array([0, len(pts)])
    alone = lat.embed_deformed(pts, V)
    emb = lat.embed_deformed(pts, V, offsets=offsets)
    np.testing.assert_array_equal(emb.outside, alone.outside)
    run = np.flatnonzero(emb.outside)
    assert len(run) == len(pts) - 1 and run[0] == 1
    tip = lat.find_cells([[4, 0]])[0]
    assert emb.cell[0] == tip
    # one cell for the run: the cell of its inside neighbour
    np.testing.assert_array_equal(emb.cell[run], np.full(len(run), tip))
    # point by point the run switches between the two tips ...
    assert len(set(alone.cell[run].tolist())) >= 2
    # ... and carried back to rest the stroke zig-zags across the gap; as a run
    # it keeps its shape (the lower prong is not deformed: exactly its shape)
    assert max_segment(lat.apply(alone, lat.corners)) > 4 * max_segment(pts)
    np.testing.assert_allclose(lat.apply(emb, lat.corners), pts, rtol=0, atol=ROUND_TRIP)
    for e in (emb, alone):
        np.testing.assert_allclose(lat.apply(e, V), pts, rtol=0, atol=ROUND_TRIP)


def test_a_run_between_two_inside_neighbours_and_a_stroke_wholly_outside():
    lat, V = fork()
    a = fork_stroke()
    back = np.concatenate([a, a[::-1][1:]])                 # out and back into the lower tip
    far = np.stack([np.linspace(8, 9, 12), 1.3 + 0.05 * (-1.0) ** np.arange(12)], axis=1)
    s = Strokes.from_polylines([back, far])
    emb = lat.embed_deformed(s.points, V, offsets=s.offsets)
    alone = lat.embed_deformed(s.points, V)
    np.testing.assert_array_equal(emb.outside, alone.outside)
    tip = lat.find_cells([[4, 0]])[0]
    first = emb.cell[:len(back)][emb.outside[:len(back)]]
    np.testing.assert_array_equal(first, np.full(len(first), tip))
    # the far stroke keeps one prong: its rest shape is its drawn shape up to a shift
    rest = lat.apply(emb, lat.corners)[len(back):]
    d = rest - far
    np.testing.assert_allclose(d, np.broadcast_to(d[0], d.shape), rtol=0, atol=ROUND_TRIP)
    np.testing.assert_allclose(lat.apply(emb, V), s.points, rtol=0, atol=ROUND_TRIP)


def strokes_leaving(lat, rng, n=20):
    """Random strokes, pushed away from the lattice's centre so that many
    leave it."""
    s = random_strokes(rng, n, n_pts=40, spread=5.0)
    c = lat.corners.mean(axis=0)
    return s.with_points(c + 1.6 * (s.points - c))


def test_inside_points_are_embedded_as_without_offsets():
    rng = np.random.default_rng(31)
    s = random_strokes(rng, 25)
    lat = Lattice.from_strokes(s, 0.4)
    V = bend(lat.corners, lat.corners.mean(axis=0), amount=1.4, rot=0.5)
    t = strokes_leaving(lat, rng)
    P = lat.apply(lat.embed(t.points), V)                    # the strokes bent with the lattice
    alone = lat.embed_deformed(P, V)
    emb = lat.embed_deformed(P, V, offsets=t.offsets)
    assert 0.2 * len(P) < emb.n_outside < 0.8 * len(P)
    np.testing.assert_array_equal(emb.outside, alone.outside)
    inside = ~emb.outside
    np.testing.assert_array_equal(emb.cell[inside], alone.cell[inside])
    np.testing.assert_array_equal(emb.uv[inside], alone.uv[inside])
    err = np.abs(lat.apply(emb, V) - P).max()
    assert err < ROUND_TRIP
    # carried back to rest the strokes are smooth: no segment grows past the
    # longest one drawn by more than the lattice's own stretch does
    rest = lat.apply(emb, lat.corners)
    same = t.stroke_index[1:] == t.stroke_index[:-1]
    seg_rest = np.hypot(*np.diff(rest, axis=0).T)[same]
    seg_drawn = np.hypot(*np.diff(t.points, axis=0).T)[same]
    assert seg_rest.max() < 3 * seg_drawn.max()


def test_in_an_affine_lattice_runs_move_as_points_do_and_rigid_motion_carries_rigidly():
    rng = np.random.default_rng(32)
    s = random_strokes(rng, 25)
    lat = Lattice.from_strokes(s, 0.4)
    A = np.array([[1.3, 0.4], [-0.2, 0.8]])
    V = lat.corners @ A.T + [2.0, -1.0]
    t = strokes_leaving(lat, rng)
    P = t.points @ A.T + [2.0, -1.0]
    emb = lat.embed_deformed(P, V, offsets=t.offsets)
    alone = lat.embed_deformed(P, V)
    assert emb.n_outside > 100
    np.testing.assert_array_equal(emb.outside, alone.outside)
    # in an affine lattice every cell's extension is the same map, so the
    # cells chosen (ties of the distance from a cell are common) carry the
    # points as point by point does, in any other affine lattice too
    B = np.array([[0.6, -0.9], [1.1, 0.3]])
    W = lat.corners @ B.T + [-5.0, 1.0]
    np.testing.assert_allclose(lat.apply(emb, W), lat.apply(alone, W), rtol=0, atol=ROUND_TRIP)
    np.testing.assert_allclose(lat.apply(emb, V), P, rtol=0, atol=ROUND_TRIP)
    # a rigid motion of the lattice moves every point, outside ones included, rigidly
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = lat.apply(emb, V @ R.T + [3.0, 4.0])
    np.testing.assert_allclose(moved, P @ R.T + [3.0, 4.0], rtol=0, atol=ROUND_TRIP)
    # and embedding in the moved lattice reproduces the moved points
    emb2 = lat.embed_deformed(moved, V @ R.T + [3.0, 4.0], offsets=t.offsets)
    np.testing.assert_allclose(lat.apply(emb2, V @ R.T + [3.0, 4.0]), moved, rtol=0, atol=ROUND_TRIP)


def test_offsets_must_match_the_points():
    lat, V = fork()
    pts = fork_stroke()
    for bad in ([0, len(pts) - 1], [1, len(pts)], [0, 5, 3, len(pts)], [[0, len(pts)]], [0.0, len(pts)]):
        with pytest.raises(LatticeError, match="offsets"):
            lat.embed_deformed(pts, V, offsets=np.array(bad))
    empty = lat.embed_deformed(np.zeros((0, 2)), V, offsets=[0])
    assert len(empty) == 0
