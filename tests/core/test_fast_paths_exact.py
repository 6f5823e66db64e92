# SPDX-License-Identifier: GPL-3.0-or-later
"""The engine's fast paths give exactly what they replace (issue 27).

Each test compares a fast path with the plain computation it stands for,
written out here: the same cells, the same points, bit for bit.
"""

import numpy as np
import pytest
from scipy import sparse
from scipy.sparse.csgraph import connected_components

from transient_embeddings.core import Strokes, grid


def _segment_cells_sorted(a, b):
    """Every segment's cells by sorting all its crossing times (the reference)."""
    lo_k = np.floor(np.minimum(a, b)) + 1
    n = np.maximum(np.ceil(np.maximum(a, b)) - 1 - lo_k + 1, 0).astype(np.int64)
    cells = grid._traverse_sorted(a, b, lo_k, n, np.arange(len(a)))
    return np.unique(grid.encode(cells)), lo_k, n


def _polylines(rng, kind, m):
    if kind == 0:      # long jumps: many crossings
        return rng.normal(size=(m + 1, 2)) * rng.uniform(0.5, 20)
    if kind == 1:      # ends on grid lines and corners
        return np.round(rng.normal(size=(m + 1, 2)) * 8) / rng.choice([1, 2, 4])
    if kind == 2:      # a random walk of short steps (a drawing)
        return np.cumsum(rng.normal(size=(m + 1, 2)) * rng.uniform(0.05, 2), axis=0)
    p = rng.integers(-5, 5, size=(m + 1, 2)).astype(float)   # axis-parallel runs along lines
    p[:, rng.integers(2)] += rng.choice([0.0, 0.5])
    return p


@pytest.mark.parametrize("seed", range(8))
def test_traverse_gives_the_cells_of_sorting_every_segment(seed):
    rng = np.random.default_rng(seed)
    for kind in range(4):
        p = _polylines(rng, kind, int(rng.integers(1, 2000)))
        a, b = p[:-1], p[1:]
        ref, lo_k, n = _segment_cells_sorted(a, b)
        counts = np.bincount(np.minimum(n.sum(axis=1), 3), minlength=4)
        got = np.unique(grid.encode(grid.traverse(a, b, lo_k, n)))
        np.testing.assert_array_equal(got, ref, err_msg=f"kind {kind}, crossings 0/1/2/3+: {counts}")


def test_pair_graph_has_the_components_of_the_coo_graph():
    rng = np.random.default_rng(3)
    for n in (1, 2, 50, 700):
        m = int(rng.integers(0, 2 * n))
        src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
        coo = sparse.coo_matrix((np.ones(m, np.int8), (src, dst)), shape=(n, n)).tocsr()
        k0, lab0 = connected_components(coo, directed=False)
        k1, lab1 = connected_components(grid.pair_graph(src, dst, n), directed=False)
        assert k0 == k1
        np.testing.assert_array_equal(lab0, lab1)


def _resampled_reference(s, spacing):
    seg = s.segments()
    if len(seg) == 0:
        return s.points.copy()
    a, b = s.points[seg[:, 0]], s.points[seg[:, 1]]
    n_extra = np.maximum(np.ceil(np.hypot(*(b - a).T) / spacing).astype(np.int64) - 1, 0)
    total = int(n_extra.sum())
    if total == 0:
        return s.points.copy()
    owner = np.repeat(np.arange(len(seg)), n_extra)
    rank = np.arange(total) - np.repeat(np.cumsum(n_extra) - n_extra, n_extra) + 1
    w = (rank / (n_extra[owner] + 1))[:, None]
    return np.concatenate([s.points, a[owner] * (1 - w) + b[owner] * w])


def test_resampled_points_are_those_of_the_plain_formula():
    rng = np.random.default_rng(5)
    lines = [np.cumsum(rng.normal(size=(int(rng.integers(1, 60)), 2)) * 0.1, axis=0) for _ in range(40)]
    s = Strokes.from_polylines(lines)
    cyclic = Strokes(s.points, s.offsets, s.point_attrs,
                     {**s.stroke_attrs, "cyclic": (np.arange(s.n_strokes) % 2).astype(bool)})
    for strokes in (s, cyclic, Strokes.from_polylines([[(0.0, 0.0)], [(1.0, 1.0), (1.0, 1.0)]])):
        for spacing in (1e-3, 0.02, 0.1, 1.0, 100.0):
            got, ref = strokes.resampled_points(spacing), _resampled_reference(strokes, spacing)
            assert got.shape == ref.shape
            np.testing.assert_array_equal(got, ref)


def test_the_forward_carrier_after_register_is_the_one_embedded_afresh(monkeypatch):
    from transient_embeddings.core.animation import LayerAnimation
    from transient_embeddings.core.embedding import InputCache
    from transient_embeddings.core.lattice import Lattice

    rng = np.random.default_rng(7)
    lines = [np.cumsum(rng.normal(size=(30, 2)) * 0.05, axis=0) + rng.uniform(0, 1, 2) for _ in range(12)]
    a = Strokes.from_polylines(lines)
    b = a.with_points(a.points * 1.05 + [0.1, 0.02])
    model = LayerAnimation.from_key_drawings({1: a, 11: b}, 21, 0.1)
    eid = model.embeddings_starting(1)[0][0].id
    model.register(eid, 1, b)
    e = model.embedding(eid)
    calls = []
    embed = Lattice.embed

    def counted(self, points):
        calls.append(len(points))
        return embed(self, points)
    monkeypatch.setattr(Lattice, "embed", counted)
    strokes, B, radius = e._carrier(0, "fwd")
    assert calls == []                                  # the registration's embedding was kept
    fresh = e.replace()
    fresh._cache, fresh._memo = InputCache(), {}
    strokes0, B0, radius0 = fresh._carrier(0, "fwd")
    assert calls == [a.n_points]
    assert (B != B0).nnz == 0 and np.array_equal(B.indices, B0.indices) and np.array_equal(B.data, B0.data)
    np.testing.assert_array_equal(radius, radius0)
    np.testing.assert_array_equal(model.evaluate(5).points, fresh_model_points(model, eid, fresh))


def fresh_model_points(model, eid, fresh):
    m = model.copy()
    m.embeddings = tuple(fresh if x.id == eid else x for x in m.embeddings)
    return m.evaluate(5).points


def test_the_carry_column_by_column_is_the_many_vector_product():
    from transient_embeddings.core.evaluation import _carry

    rng = np.random.default_rng(11)
    for n, k in ((0, 5), (1, 4), (500, 37), (20000, 900)):
        rows = np.repeat(np.arange(n), 4)
        B = sparse.csr_matrix((rng.uniform(-0.5, 1.5, 4 * n), (rows, rng.integers(0, k, 4 * n))), shape=(n, k))
        V = rng.normal(size=(k, 2)) * rng.uniform(0.1, 1e3)
        got = _carry(B, V)
        assert got.flags.c_contiguous and got.shape == (n, 2)
        np.testing.assert_array_equal(got, B @ V)
        np.testing.assert_array_equal(_carry(B, np.asfortranarray(V)), B @ V)


def _polar_reference(P0, P1):
    """The polar angles on (T, 3, 2) gathered corners, as first written."""
    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    def dot(u, v):
        return u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]
    e1, e2 = P0[:, 1] - P0[:, 0], P0[:, 2] - P0[:, 0]
    f1, f2 = P1[:, 1] - P1[:, 0], P1[:, 2] - P1[:, 0]
    c = cross(e1, f2) + cross(f1, e2)
    s = dot(f1, e2) - dot(f2, e1)
    det0, det1 = cross(e1, e2), cross(f1, f2)
    proper = ((det0 > 0) & (det1 > 0)) | ((det0 < 0) & (det1 < 0))
    sigma = np.where(proper & (det0 < 0), -1.0, 1.0)
    theta = np.arctan2(sigma * s, sigma * c)
    theta = np.where(proper, theta, theta - np.pi * np.rint(theta / np.pi))
    scale2 = (dot(e1, e1) + dot(e2, e2)) * (dot(f1, f1) + dot(f2, f2))
    defined = s * s + c * c > 1e-24 * scale2
    theta = np.where(defined, theta, 0.0)
    return theta, np.where(proper, 2.0 * np.pi, np.pi), defined, 0.5 * np.abs(cross(e1, e2))


@pytest.mark.parametrize("seed", range(4))
def test_polar_angles_and_areas_on_corner_rows_are_those_of_gathered_corners(seed):
    from transient_embeddings.core import arap
    from transient_embeddings.core.lattice import Lattice

    rng = np.random.default_rng(seed)
    lat = Lattice(rng.integers(0, 12, size=(60, 2)), 0.5)
    tri = lat.triangles
    V0 = lat.corners + rng.normal(size=lat.corners.shape) * 0.05
    V1 = V0 @ np.array([[0.0, -1.0], [1.0, 0.0]]) * rng.uniform(0.5, 2) + rng.normal(size=V0.shape) * 0.2
    V1[: len(V1) // 4] = V1[0]                       # collapsed and folded triangles too
    theta, period, defined, area = _polar_reference(V0[tri], V1[tri])
    got = arap.polar_angles(tri, V0, V1)
    for x, y in zip(got, (theta, period, defined)):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(arap.triangle_areas(tri, V0), area)
    interp = arap.ARAPInterpolation(tri, V0, V1, V_rest=lat.corners)
    X0 = (V0[tri] - ((V0[tri][:, 0] + V0[tri][:, 1] + V0[tri][:, 2]) * (1.0 / 3.0))[:, None])
    np.testing.assert_array_equal(arap._centred(*arap._corner_rows(V0, tri)), X0.view(np.complex128)[..., 0])
    assert interp.theta.shape == theta.shape
