# SPDX-License-Identifier: GPL-3.0-or-later
"""Register's fast paths (issue 27) give the very values of the code they replace."""

import numpy as np
from scipy.spatial import cKDTree

from transient_embeddings.core import nearest, prealign, registration


def _strokes_like(n, seed):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(scale=0.01, size=(n, 2)), axis=0) + [3.0, -2.0]


def test_bounded_nearest_is_the_plain_query():
    dest = _strokes_like(3000, 1)
    tree = nearest.destination_tree_for(dest)
    rng = np.random.default_rng(2)
    q = dest[rng.integers(0, len(dest), 700)] + rng.normal(scale=0.02, size=(700, 2))
    q[:50] += 1.0                                  # some far beyond any bound
    d0, i0 = tree.query(q)
    for bound in (1e-4, 0.01, 0.05, 10.0, 0.0, np.nan, np.inf):
        d, i = nearest.nearest(tree, q, bound)
        assert np.array_equal(d, d0) and np.array_equal(i, i0)
    assert nearest.mean_nearest_distance(q, tree, bound=0.01) == float(np.mean(d0))


def test_complex_offsets_are_the_broadcast():
    x = _strokes_like(513, 3)
    o = np.array([0.123456789, -7.654321])
    assert np.array_equal(prealign._minus(x, o), x - o)
    assert np.array_equal(prealign._plus(x, o), x + o)
    assert np.array_equal(prealign._minus(x[::3], o), x[::3] - o)      # not contiguous: copied first
    z = registration._complex_rows(x)
    assert z.shape == (513, 1) and np.array_equal(z[:, 0].real, x[:, 0]) and np.array_equal(z[:, 0].imag, x[:, 1])


def test_nearest_map_pixels_are_the_clipped_floor():
    pts = _strokes_like(2000, 4)
    centre = np.array([pts[:, 0].mean(), pts[:, 1].mean()])
    m = prealign._NearestMap(pts, centre, 0.3, 80)
    q = _strokes_like(900, 5)
    g = np.floor((q - m.lo) * m.inv)
    np.clip(g, 0, m.size - 1, out=g)
    assert np.array_equal(m._pixels(q), np.matmul(g, [float(m.size), 1.0]).astype(np.intp))


def test_unweighted_mean_is_numpy_mean():
    d = np.random.default_rng(6).random((13, 128))
    assert np.array_equal(prealign._mean(d, None), d.mean(axis=1))


def test_push_matches_the_pairwise_formula():
    """The push's per-cell rigid maps (complex views) equal the (x, y) formula they replaced."""
    from transient_embeddings.core.lattice import Lattice
    from transient_embeddings.core.strokes import Strokes
    pts = _strokes_like(400, 7)
    lat = Lattice.from_strokes(Strokes.from_polylines([pts]), 0.05)
    emb = lat.embed(pts)
    V = lat.corners + np.random.default_rng(8).normal(scale=0.004, size=lat.corners.shape)
    cc = lat.cell_corners
    positions = registration.bilinear_operator(cc, emb.cell, emb.uv, lat.n_corners) @ V
    tree = nearest.destination_tree_for(pts + [0.01, -0.02])
    got = registration.push(V, cc, emb.cell, positions, tree)
    # the replaced code, step for step
    _, nn = tree.query(positions)
    q = tree.data[nn]
    corners = V[cc]
    ref = 0.25 * (corners[:, 0] + corners[:, 1] + corners[:, 2] + corners[:, 3])
    o = ref[emb.cell]
    px, py, qx, qy = positions[:, 0] - o[:, 0], positions[:, 1] - o[:, 1], q[:, 0] - o[:, 0], q[:, 1] - o[:, 1]

    def total(x):
        return np.bincount(emb.cell, weights=x, minlength=len(cc))
    sw = np.bincount(emb.cell, minlength=len(cc)).astype(float)
    cos, sin, _, p_star, q_star = nearest.fit_from_sums(
        sw, np.stack([total(px), total(py)], axis=1), np.stack([total(qx), total(qy)], axis=1),
        total(px * qx + py * qy), total(px * qy - py * qx), total(px * px + py * py), total(qx * qx + qy * qy))
    local = corners - ref[:, None, :] - p_star[:, None, :]
    moved = np.empty_like(corners)
    moved[..., 0] = cos[:, None] * local[..., 0] - sin[:, None] * local[..., 1]
    moved[..., 1] = sin[:, None] * local[..., 0] + cos[:, None] * local[..., 1]
    moved += q_star[:, None, :] + ref[:, None, :]
    empty = sw <= 0
    moved[empty] = corners[empty]
    want = registration._CornerAverage(cc, len(V))(moved)
    assert np.array_equal(got, want)
    assert np.array_equal(registration.push(V, cc, emb.cell, positions, tree, bound=0.01), want)


def test_decimate_per_cell_is_the_integer_formula():
    rng = np.random.default_rng(9)
    for n_cells, n, k in ((1, 50, 4), (752, 19162, 4), (300, 5000, 3), (40, 7000, 7), (5, 3, 4)):
        cell = rng.integers(0, n_cells, n)
        order = np.argsort(cell, kind="stable")
        counts = np.bincount(cell, minlength=n_cells)
        sc = cell[order]
        rank = np.arange(n) - (np.cumsum(counts) - counts)[sc]
        keep = (rank == 0) | (rank * k // counts[sc] != (rank - 1) * k // counts[sc])
        want = np.sort(order[keep])
        got = registration.decimate_per_cell(cell, k, n_cells)
        assert got.dtype == want.dtype and np.array_equal(got, want)


def test_cell_areas_are_the_shoelace_of_rolled_corners():
    rng = np.random.default_rng(10)
    V = rng.normal(size=(60, 2))
    cc = rng.integers(0, 60, (40, 4))
    q = V[cc]
    x, y = q[..., 0], q[..., 1]
    want = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    assert np.array_equal(registration._cell_areas(V, cc), want)


def test_regularizer_is_the_where_formula():
    """The all-cells-defined shortcut gives the rotations np.where gave (and a shrunk cell still the identity)."""
    from transient_embeddings.core.lattice import Lattice
    from transient_embeddings.core.strokes import Strokes
    lat = Lattice.from_strokes(Strokes.from_polylines([_strokes_like(300, 11)]), 0.04)
    reg = registration.Regularizer(lat.corners, lat.cell_corners)
    rng = np.random.default_rng(12)
    for shrink in (False, True):
        V = lat.corners + rng.normal(scale=0.003, size=lat.corners.shape)
        if shrink:
            V[lat.cell_corners[0]] = V[lat.cell_corners[0, 0]]    # one cell collapsed to a point
        x = V[:, 0] + 1j * V[:, 1]
        c = reg.n_cells
        rhs = np.empty(2 * c, complex)
        for _ in range(10):
            mv = reg._M @ x
            ab = mv[:c]
            r = np.abs(ab)
            has = r > reg._tiny
            rhs[:c] = np.where(has, ab / np.where(has, r, 1.0), 1.0)
            rhs[c:] = mv[c:]
            x = reg._A @ rhs
        assert np.array_equal(reg(V, 10), np.stack([x.real, x.imag], axis=1))


def test_rigid_fits_of_samples_is_the_where_formula():
    rng = np.random.default_rng(13)
    x = rng.normal(size=(128, 2))
    c = np.array([x[:, 0].mean(), x[:, 1].mean()])
    xcT = np.ascontiguousarray(prealign._homogeneous(x - c).T)
    spp = float(np.sum(x * x))
    Q = rng.normal(size=(5, 128, 2))
    Q[3] = 0.25                                   # all targets at one point: no rotation
    S = np.matmul(xcT, Q)
    a, b = S[:, 0, 0] + S[:, 1, 1], S[:, 0, 1] - S[:, 1, 0]
    r = np.hypot(a, b)
    has = r > prealign.DEGENERATE * (spp + (Q * Q).sum(axis=(1, 2)))
    rs = np.where(has, r, 1.0)
    cos, sin = np.where(has, a / rs, 1.0), np.where(has, b / rs, 0.0)
    for sel in (slice(None), [0, 1, 2, 4]):       # with and without the degenerate trial
        A = prealign._rigid_fits_of_samples(xcT, c, spp, Q[sel])
        assert np.array_equal(A[:, 0, 0], cos[sel]) and np.array_equal(A[:, 1, 0], sin[sel])
        q_star = S[sel, 2] * (1.0 / 128)
        assert np.array_equal(A[:, 0, 2], q_star[:, 0] - cos[sel] * c[0] + sin[sel] * c[1])


def test_nearest_map_walk_is_the_row_major_search():
    pts = _strokes_like(3000, 14)
    centre = np.array([pts[:, 0].mean(), pts[:, 1].mean()])
    m = prealign._NearestMap(pts, centre, 0.6, 80)
    q = _strokes_like(1000, 15)
    for walk in (1, 2, 3):
        idx = m.nearest.take(m._pixels(q))
        cand = idx[:, None] + np.arange(-walk, walk + 1)
        np.clip(cand, 0, len(m.x) - 1, out=cand)
        dx = np.take(m.x, cand) - q[:, 0, None]
        dy = np.take(m.y, cand) - q[:, 1, None]
        best = np.argmin(dx * dx + dy * dy, axis=1)
        want = np.take(cand.ravel(), np.arange(len(idx)) * cand.shape[1] + best)
        assert np.array_equal(m(q, walk), want)
    q[::7] = q[::7].round(2)                     # ties between candidates: the first one, as before
    assert np.array_equal(m(q, 0), m.nearest.take(m._pixels(q)))


def test_regularizer_rest_cells_are_the_broadcast():
    from transient_embeddings.core.lattice import Lattice
    from transient_embeddings.core.strokes import Strokes
    lat = Lattice.from_strokes(Strokes.from_polylines([_strokes_like(300, 16)]), 0.04)
    reg = registration.Regularizer(lat.corners * 1.7 + [0.3, -5.1], lat.cell_corners)
    rest = (lat.corners * 1.7 + [0.3, -5.1])[lat.cell_corners]
    r = rest - 0.25 * (rest[:, 0] + rest[:, 1] + rest[:, 2] + rest[:, 3])[:, None, :]
    assert np.array_equal(reg._tiny, 1e-9 * np.sum(r * r, axis=(1, 2)))
    rz = (r[..., 0] + 1j * r[..., 1]).ravel()
    assert np.array_equal(reg._M.data[:len(rz)], np.conj(rz))
