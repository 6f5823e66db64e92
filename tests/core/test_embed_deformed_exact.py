# SPDX-License-Identifier: GPL-3.0-or-later
"""``Lattice.embed_deformed``'s fast paths give exactly what they replace (issue 27).

The inverse bilinear solve works on a few in-place buffers
(:func:`bilinear.inverse_bilinear_rows`, ``_quadratic``, ``_u_of_v``,
``_newton_polish``, :func:`bilinear.outside_amount_uv`), the cell
coefficients are built as rows (:func:`bilinear.quad_coeff_rows`) and the
candidate cells' bucket side comes from a partition
(:func:`grid.box_candidates`).  Each test compares them with the code they
replace, kept here as the reference (main at 8892902): the same cells,
(u, v), flags and candidate pairs, bit for bit (NaN where NaN), on the
registered Table 1 end key, the squash benchmark's end key
(``bench/bench_residual.py``), random deformed, folded, non-convex and
collapsed lattices, points on cell edges and corners and points outside
every cell.
"""

import importlib.util
import pathlib

import numpy as np
import pytest

import drawings as D
from transient_embeddings.core import bilinear, grid
from transient_embeddings.core import lattice as lm
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.bilinear import INSIDE_TOL
from transient_embeddings.core.lattice import Lattice, LatticeEmbedding
from transient_embeddings.core.outside import check_offsets, extrapolate, extrapolate_runs
from transient_embeddings.core.strokes import Strokes


# -- the reference: the code as it was ------------------------------------------
def _ref_quad_coeffs(quads):
    """Per-quad coefficients of the bilinear map, (n, 12) float64.

    ``P(u, v) = a + e u + f v + g u v`` for the quad (a, b, c, d) = (c0..c3).
    Columns: a (2), e = b - a (2), f = d - a (2), g = a - b + c - d (2); a
    size (largest corner offset from the quad centre) for tolerances; the
    per-quad parts of :func:`_ref_quadratic`, ``g x f`` and ``e x f``; and 1.0
    where the map is one-to-one on the unit square, else 0.0 (its Jacobian
    ``e x f + u e x g + v g x f`` is affine in u and v, so it keeps a strict
    sign on the square when it does at the four corners: a convex quad).
    """
    # column by column: operations on the strided (n, 2) corner views make
    # numpy loop over rows of two (quads.mean(axis=1) is slower still)
    out = np.empty((len(quads), 12))
    size = None
    for k in (0, 1):
        a, b, c, d = quads[:, 0, k], quads[:, 1, k], quads[:, 2, k], quads[:, 3, k]
        m = 0.25 * (a + b + c + d)
        sk = np.maximum(np.maximum(np.abs(a - m), np.abs(b - m)),
                        np.maximum(np.abs(c - m), np.abs(d - m)))
        size = sk if size is None else np.maximum(size, sk)
        out[:, k] = a
        np.subtract(b, a, out=out[:, 2 + k])                  # e
        np.subtract(d, a, out=out[:, 4 + k])                  # f
        out[:, 6 + k] = a - b + c - d                         # g
    np.maximum(size, 1e-300, out=out[:, 8])
    ex, ey, fx, fy, gx, gy = (out[:, i] for i in range(2, 8))
    gxf, exf, exg = gx * fy - gy * fx, ex * fy - ey * fx, ex * gy - ey * gx
    out[:, 9] = gxf
    out[:, 10] = exf
    j1, j2 = exf + exg, exf + gxf                             # Jacobian at (1,0), (0,1)
    j3 = j1 + gxf                                             # at (1,1); exf at (0,0)
    out[:, 11] = (((exf > 0) & (j1 > 0) & (j2 > 0) & (j3 > 0))
                  | ((exf < 0) & (j1 < 0) & (j2 < 0) & (j3 < 0)))
    return out


def _ref_quadratic(hx, hy, c):
    """The two preimages of points under the bilinear maps of quads (App. A, [Qui10]).

    With ``h = p - a``, ``p = P(u, v)`` reads ``h = u (e + g v) + f v``.
    Crossing it with ``e + g v`` eliminates u and leaves
    ``k2 v^2 + k1 v + k0 = 0`` with ``k2 = g x f``, ``k1 = e x f + h x g``,
    ``k0 = h x e`` — the closed form of [Qui10].  The roots come from the
    cancellation-free formula: ``q / k2`` (the *far* root) and ``k0 / q``
    (the *near* root, the linear solution when the quad is a
    parallelogram, k2 = 0), with ``q = -(k1 + sign(k1) sqrt(disc)) / 2``;
    points on the fold of the extended map have a double root, and
    ``double`` marks the case k1 = k0 = 0 (both roots v = 0).  u then
    follows from v (:func:`_ref_u_of_v`).

    Parameters
    ----------
    hx, hy : (n,) float64
        ``p - a`` for each point and the quad it is solved in.
    c : (12, n) float64
        :func:`_ref_quad_coeffs` of those quads, one row per coefficient
        (contiguous rows: these 1-D operations are the hot loop of
        :meth:`Lattice.embed_deformed`).

    Returns
    -------
    k2, k0, q : (n,) float64
        NaN in q where no real root exists.
    double : (n,) bool
    """
    k2 = c[9]
    k1 = c[10] + hx * c[7] - hy * c[6]
    k0 = hx * c[3] - hy * c[2]
    k1k1, k0k2 = k1 * k1, 4.0 * k0 * k2
    disc = k1k1 - k0k2
    # on the fold of the extended map the double root may round below 0
    # (masks and in-place updates: np.where is ~5x slower than arithmetic)
    real = disc > -1e-12 * (k1k1 + np.abs(k0k2))
    np.maximum(disc, 0.0, out=disc)
    disc[~real] = np.nan
    q = -0.5 * (k1 + np.copysign(np.sqrt(disc), k1))
    return k2, k0, q, (q == 0) & (k2 != 0)             # double: k1 = k0 = 0, v = 0


def _ref_u_of_v(hx, hy, c, v):
    """u of the preimage with coordinate v: the projection of ``h - f v`` on ``e + g v``."""
    dx, dy = c[2] + c[6] * v, c[3] + c[7] * v
    return ((hx - c[4] * v) * dx + (hy - c[5] * v) * dy) / (dx * dx + dy * dy)




def _ref_newton_polish(hx, hy, c, u, v, steps=2):
    """Newton steps on ``P(u, v) = p`` (1-D arrays, one quad per entry).

    Adaptive: an entry whose residual is already below :data:`bilinear._POLISHED`
    times its quad size (the closed-form roots usually are) takes no more
    step, the others up to ``steps``.

    Parameters
    ----------
    hx, hy : (n,) float64
        ``p - a``.
    c : (12, n) float64
        Quad coefficients, one row each (see :func:`_ref_quadratic`).
    u, v : (n,) float64
        Starting coordinates.

    Returns
    -------
    u, v : (n,) float64
    ok : (n,) bool
        (u, v) is finite and reproduces p to within ``1e-9`` of the quad size.
    """
    u, v = np.array(u, dtype=np.float64), np.array(v, dtype=np.float64)
    ok = np.zeros(len(u), bool)
    todo = slice(None)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for step in range(steps + 1):
            cc, uu, vv, hxx, hyy = c[:, todo], u[todo], v[todo], hx[todo], hy[todo]
            ex, ey, fx, fy, gx, gy, size = cc[2], cc[3], cc[4], cc[5], cc[6], cc[7], cc[8]
            jux, juy = ex + gx * vv, ey + gy * vv        # dP/du
            rx = jux * uu + fx * vv - hxx                # P(u, v) - p
            ry = juy * uu + fy * vv - hyy
            res = rx * rx + ry * ry                      # squared (np.hypot is ~30x slower)
            size2 = size * size
            ok[todo] = res <= 1e-18 * size2              # |r| <= 1e-9 size; False where NaN
            if step == steps:
                break
            more = np.flatnonzero(~(res <= bilinear._POLISHED * bilinear._POLISHED * size2))
            if len(more) == 0:
                break
            todo = more if isinstance(todo, slice) else todo[more]
            cc, uu, vv = c[:, todo], u[todo], v[todo]
            ex, ey, fx, fy, gx, gy = cc[2], cc[3], cc[4], cc[5], cc[6], cc[7]
            jux, juy = ex + gx * vv, ey + gy * vv
            jvx, jvy = fx + gx * uu, fy + gy * uu        # dP/dv
            rx, ry = rx[more], ry[more]
            det = jux * jvy - juy * jvx
            du = (ry * jvx - rx * jvy) / det
            dv = (juy * rx - jux * ry) / det
            good = np.abs(du) + np.abs(dv) < 1e3         # False where NaN or inf
            u[todo] = np.where(good, uu + du, uu)
            v[todo] = np.where(good, vv + dv, vv)
    return u, v, ok


def _ref_inverse_bilinear_best(p, co, steps=2):
    """The preimage of each point nearest its quad's unit square, polished.

    Picks, of the two roots of :func:`_ref_quadratic`, the one with the
    smaller :func:`_ref_outside_amount` (inside when possible; the far root on a
    tie), polishes it with :func:`_ref_newton_polish`, and falls back to the
    other root when the first does not reproduce the point.

    Parameters
    ----------
    p : (n, 2) float64
    co : (n, 12) float64
        :func:`_ref_quad_coeffs` of the quad each point is solved in.

    Returns
    -------
    uv : (n, 2) float64
        NaN where no root reproduces the point.
    ok : (n,) bool
    """
    c = np.ascontiguousarray(np.asarray(co, dtype=np.float64).T)
    u, v, ok = _ref_inverse_bilinear_rows(p[:, 0] - c[0], p[:, 1] - c[1], c, steps)
    return np.stack([u, v], axis=1), ok


def _ref_inverse_bilinear_rows(hx, hy, c, steps=2):
    """:func:`_ref_inverse_bilinear_best` on ``h = p - a`` and coefficient rows c (12, n).

    The near root (:func:`_ref_quadratic`) is tried first; the far one is only
    formed where the near one is not inside the unit square or the quad is
    not one-to-one (a one-to-one map has a single preimage in the square,
    which then has the smallest outside amount, 0) — for a lattice most
    candidate pairs stop there.  On a tie the far root is kept.

    Returns
    -------
    u, v : (n,) float64
        NaN where no root reproduces the point.
    ok : (n,) bool
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        k2, k0, q, double = _ref_quadratic(hx, hy, c)
        v = k0 / q
        if double.any():
            v[double] = 0.0
        u = _ref_u_of_v(hx, hy, c, v)
        amount = _ref_outside_amount_uv(u, v)
        amount[np.isnan(amount)] = np.inf
        held_far = np.zeros(len(u), bool)
        need = (amount > 0) | (c[11] == 0)
        far = np.flatnonzero(need)
        if 2 * len(far) > len(u):                      # most entries (points outside): no gathers
            vf = q / k2
            vf[double] = 0.0
            uf = _ref_u_of_v(hx, hy, c, vf)
            af = _ref_outside_amount_uv(uf, vf)
            af[np.isnan(af)] = np.inf
            held_far = need & (af <= amount)
            u[held_far], v[held_far] = uf[held_far], vf[held_far]
        elif len(far):
            vf = q[far] / k2[far]
            vf[double[far]] = 0.0
            uf = _ref_u_of_v(hx[far], hy[far], c[:, far], vf)
            af = _ref_outside_amount_uv(uf, vf)
            af[np.isnan(af)] = np.inf
            swap = af <= amount[far]
            i = far[swap]
            u[i], v[i], held_far[i] = uf[swap], vf[swap], True
    u, v, ok = _ref_newton_polish(hx, hy, c, u, v, steps)
    retry = np.flatnonzero(~ok)
    if len(retry):
        # fall back to the other root where it exists
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            q_r, d_r = q[retry], double[retry]
            vo = np.where(d_r, 0.0, np.where(held_far[retry], k0[retry] / q_r, q_r / k2[retry]))
            cr = c[:, retry]
            uo = _ref_u_of_v(hx[retry], hy[retry], cr, vo)
        sel = np.flatnonzero(np.isfinite(uo) & np.isfinite(vo))
        if len(sel):
            r = retry[sel]
            ur, vr, okr = _ref_newton_polish(hx[r], hy[r], cr[:, sel], uo[sel], vo[sel], steps)
            u[r], v[r], ok[r] = ur, vr, okr
    u[~ok] = np.nan
    v[~ok] = np.nan
    return u, v, ok


def _ref_outside_amount_uv(u, v):
    """L-infinity distance of (u, v) (1-D arrays) from the unit square (0 inside)."""
    return np.maximum(np.maximum(-u, u - 1), np.maximum(np.maximum(-v, v - 1), 0.0))



def _ref_box_candidates(p, lo, hi):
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


def _ref_embed_deformed(lat, points, V, offsets=None):
    """``Lattice.embed_deformed`` as it was, on the reference pieces above."""
    p = np.asarray(points, np.float64)
    V = np.asarray(V, np.float64)
    n = len(p)
    if offsets is not None:
        offsets = check_offsets(offsets, n)
    quads = np.take(V, lat.cell_corners, axis=0)
    co = _ref_quad_coeffs(quads)
    centres, radius, lo, hi = lm._quad_boxes(quads)
    slack = 1e-9 * max(float(np.abs(V).max()), float(radius.max()), 1e-300)
    lo -= slack
    hi += slack
    pi, ci = _ref_box_candidates(p, lo, hi)
    cell = np.full(n, -1, np.int64)
    uv = np.full((n, 2), np.nan)
    if len(pi):
        c = np.take(np.ascontiguousarray(co.T), ci, axis=1)
        u, v, ok = _ref_inverse_bilinear_rows(np.take(p[:, 0], pi) - c[0], np.take(p[:, 1], pi) - c[1], c)
        inside = np.flatnonzero(ok & (_ref_outside_amount_uv(u, v) <= INSIDE_TOL))
        pi, ci, u, v = pi[inside], ci[inside], u[inside], v[inside]
        many = np.take(np.bincount(pi, minlength=n), pi) > 1
        if np.any(many):
            rank = np.flatnonzero(many)
            depth = np.minimum(np.minimum(u[rank], 1 - u[rank]), np.minimum(v[rank], 1 - v[rank]))
            order = rank[np.lexsort((ci[rank], -depth, pi[rank]))]
            first = np.ones(len(order), bool)
            first[1:] = pi[order[1:]] != pi[order[:-1]]
            keep = np.concatenate([np.flatnonzero(~many), order[first]])
            pi, ci, u, v = pi[keep], ci[keep], u[keep], v[keep]
        cell[pi] = ci
        uv[pi, 0] = u
        uv[pi, 1] = v
    outside = cell < 0
    if np.any(outside):
        from scipy.spatial import cKDTree
        if offsets is None:
            idx = np.flatnonzero(outside)
            cell[idx], uv[idx] = extrapolate(lat.n_cells, p[idx], co, cKDTree(centres))
        else:
            extrapolate_runs(lat.cells, p, outside, offsets, cell, uv, co, cKDTree(centres))
    return LatticeEmbedding(cell, uv, outside)


# -- helpers --------------------------------------------------------------------
def _same(a, b):
    """Bit for bit: equal values, NaN where NaN, the same signs of zeros."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype
    if a.dtype.kind == "f":
        assert np.array_equal(a, b, equal_nan=True)
        assert np.array_equal(np.signbit(a[~np.isnan(a)]), np.signbit(b[~np.isnan(b)]))
    else:
        assert np.array_equal(a, b)


def _assert_same_embedding(lat, p, V, offsets=None):
    got = lat.embed_deformed(p, V, offsets=offsets)
    want = _ref_embed_deformed(lat, p, V, offsets)
    _same(got.cell, want.cell)
    _same(got.uv, want.uv)
    _same(got.outside, want.outside)
    return got


def _quads(rng, n, scale=1.0):
    """Random quads of every kind: general (non-convex, crossed), parallelograms,
    collapsed edges and collapsed cells, at the given scale."""
    q = rng.normal(size=(n, 4, 2)) * scale
    q[: n // 4, 2] = q[: n // 4, 1] + q[: n // 4, 3] - q[: n // 4, 0]        # parallelograms
    q[n // 4: n // 3, 1] = q[n // 4: n // 3, 0]                              # a collapsed edge
    q[n // 3: n // 3 + 20] = q[n // 3: n // 3 + 20, :1]                       # a collapsed cell
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    q[-50:] = sq * scale + rng.integers(-3, 3, (50, 1, 2)) * scale            # unit squares
    return q


def _points_for(rng, q):
    """Points inside, on edges, on corners, near and far outside their quads."""
    n = len(q)
    uv = rng.uniform(-0.2, 1.2, (n, 2))
    k = rng.integers(0, 6, n)
    uv[k == 0] = np.round(uv[k == 0])                                         # corners
    uv[k == 1, 0] = np.round(uv[k == 1, 0])                                   # edges
    u, v = uv[:, :1], uv[:, 1:]
    p = (1 - u) * (1 - v) * q[:, 0] + u * (1 - v) * q[:, 1] + u * v * q[:, 2] + (1 - u) * v * q[:, 3]
    far = k == 5
    p[far] += rng.normal(size=(int(far.sum()), 2)) * 10 * np.abs(q).max()
    return p


def _block(i0, i1, j0, j1):
    return np.array([(i, j) for i in range(i0, i1) for j in range(j0, j1)], np.int64)


# -- the pieces -----------------------------------------------------------------
@pytest.mark.parametrize("scale", [1e-7, 1.0, 3e4])
def test_quad_coeff_rows_and_quad_coeffs_match_the_reference(scale):
    rng = np.random.default_rng(1)
    q = _quads(rng, 800, scale)
    want = _ref_quad_coeffs(q)
    _same(bilinear.quad_coeff_rows(q), np.ascontiguousarray(want.T))
    got = bilinear.quad_coeffs(q)
    _same(got, want)
    assert got.flags.c_contiguous


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e3])
def test_inverse_bilinear_rows_matches_the_reference(seed, scale):
    rng = np.random.default_rng(seed)
    q = _quads(rng, 3000, scale)
    p = _points_for(rng, q)
    c = _ref_quad_coeffs(q).T.copy()
    hx, hy = p[:, 0] - c[0], p[:, 1] - c[1]
    args = (hx.copy(), hy.copy(), c.copy())
    got = bilinear.inverse_bilinear_rows(*args)
    want = _ref_inverse_bilinear_rows(hx, hy, c)
    for x, y in zip(got, want):
        _same(x, y)
    # the inputs are left as they were
    _same(args[0], hx)
    _same(args[1], hy)
    _same(args[2], c)
    _same(bilinear.outside_amount_uv(got[0], got[1]), _ref_outside_amount_uv(got[0], got[1]))
    uv, ok = bilinear._inverse_bilinear_best(p, _ref_quad_coeffs(q))
    ruv, rok = _ref_inverse_bilinear_best(p, _ref_quad_coeffs(q))
    _same(uv, ruv)
    _same(ok, rok)


def test_inverse_bilinear_rows_on_nan_and_fold_inputs():
    # a point on the fold of a crossed quad (double root), NaN inputs, a point at the origin corner
    q = np.array([[[0, 0], [1, 0], [0, 1], [1, 1]],          # crossed (bow tie)
                  [[0, 0], [2, 0], [2, 2], [0, 2]],
                  [[0, 0], [0, 0], [0, 0], [0, 0]],
                  [[0, 0], [1, 0], [1, 1], [0, 1]]], float)
    p = np.array([[0.5, 0.5], [np.nan, 1.0], [0.0, 0.0], [0.0, 0.0]])
    c = _ref_quad_coeffs(q).T.copy()
    hx, hy = p[:, 0] - c[0], p[:, 1] - c[1]
    for x, y in zip(bilinear.inverse_bilinear_rows(hx, hy, c), _ref_inverse_bilinear_rows(hx, hy, c)):
        _same(x, y)


@pytest.mark.parametrize("seed", range(5))
def test_box_candidates_matches_the_reference(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 900))
    lo = rng.uniform(-5, 5, (m, 2))
    ext = rng.exponential(0.4, (m, 2)) * (rng.random((m, 1)) > 0.1)          # some boxes are points
    hi = lo + ext
    p = np.concatenate([rng.uniform(-7, 7, (4000, 2)), lo[: m // 2], hi[m // 2:],
                        np.stack([lo[:, 0], hi[:, 1]], 1)])                   # on box corners
    for pp in (p, p[(p > -5).all(1) & (p < 5).all(1)]):                       # with and without far points
        got, want = grid.box_candidates(pp, lo, hi), _ref_box_candidates(pp, lo, hi)
        _same(got[0], want[0])
        _same(got[1], want[1])
    got, want = grid.box_candidates(p, lo[:1], hi[:1]), _ref_box_candidates(p, lo[:1], hi[:1])
    _same(got[0], want[0])
    _same(got[1], want[1])


# -- embed_deformed ---------------------------------------------------------------
def _registered_end_key(a, b, frames, cell):
    m = LayerAnimation.from_key_drawings({1: a, 1 + frames: b}, 1 + 2 * frames, cell)
    eid = m.embeddings_starting(1)[0][0].id
    m.register_many([eid], 1, b)
    e = m.embedding(eid)
    return e.lattice, e.keys[-1]


def test_embed_deformed_matches_the_reference_on_the_table1_end_key():
    a, b = D.table1_keys()
    lat, k = _registered_end_key(a, b, 10, D.TABLE1_CELL)
    emb = _assert_same_embedding(lat, k.strokes.points, k.V, k.strokes.offsets)
    assert 0 < emb.outside.sum() < len(emb.outside)
    _assert_same_embedding(lat, k.strokes.points, k.V)
    _assert_same_embedding(lat, lat.corners, k.V)


def test_embed_deformed_matches_the_reference_on_the_squash_end_key():
    spec = importlib.util.spec_from_file_location(
        "_bench_residual", pathlib.Path(__file__).parents[2] / "bench" / "bench_residual.py")
    br = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(br)
    case = br.Case("squash")
    lat, k = _registered_end_key(case.a, case.b, 8, br.default_cell_size([case.a, case.b]))
    emb = _assert_same_embedding(lat, k.strokes.points, k.V, k.strokes.offsets)
    assert emb.outside.sum() > 0
    _assert_same_embedding(lat, k.strokes.points, k.V)


@pytest.mark.parametrize("seed", range(4))
def test_embed_deformed_matches_the_reference_on_random_deformed_lattices(seed):
    rng = np.random.default_rng(40 + seed)
    polys = [rng.uniform(-3, 3, 2) + rng.normal(0, 0.2, (30, 2)).cumsum(axis=0) for _ in range(25)]
    s = Strokes.from_polylines(polys)
    lat = Lattice.from_strokes(s, 0.5)
    V = lat.corners + rng.normal(0, [0.05, 0.15, 0.3, 0.6][seed], lat.corners.shape)
    pts = np.concatenate([s.points, lat.corners, rng.uniform(-8, 8, (500, 2))])
    offsets = np.concatenate([s.offsets, [len(pts)]])
    _assert_same_embedding(lat, pts, V, offsets)
    _assert_same_embedding(lat, pts, V)


def test_embed_deformed_matches_the_reference_on_folded_and_collapsed_lattices():
    rng = np.random.default_rng(18)
    lat = Lattice(_block(0, 9, 0, 3), 1.0)
    V = lat.corners.copy()
    x = V[:, 0]
    V[:, 0] = np.where(x > 5, 10 - x, x)                     # folded back over itself
    V[:, 1] += np.where(x > 5, 0.3, 0.0)
    V += rng.normal(0, 0.3, V.shape)                         # and non-convex cells
    cell = rng.integers(0, lat.n_cells, 1500)
    uv = rng.uniform(0, 1, (1500, 2))
    uv[:300] = np.round(uv[:300])                            # corners
    uv[300:600, 1] = np.round(uv[300:600, 1])                # edges
    on = lat.apply(LatticeEmbedding(cell, uv), V)
    pts = np.concatenate([on, rng.uniform(-2, 12, (300, 2))])
    _assert_same_embedding(lat, pts, V)
    _assert_same_embedding(lat, pts, V, [0, 700, 1500, len(pts)])
    # collapsed cells: a column of corners on top of each other, a cell squashed flat
    Vc = lat.corners.copy()
    Vc[Vc[:, 0] == 4, 0] = 3.0
    Vc[:, 1] *= np.where(Vc[:, 0] > 6, 1e-9, 1.0)
    pts = np.concatenate([lat.apply(LatticeEmbedding(cell, uv), Vc), rng.uniform(-2, 12, (300, 2))])
    _assert_same_embedding(lat, pts, Vc)
    # the rest corners (points on shared edges and corners: ties between cells)
    rest = np.concatenate([lat.corners, lat.apply(LatticeEmbedding(cell, uv))])
    _assert_same_embedding(lat, rest, lat.corners)
    # every point outside every cell
    far = rng.uniform(20, 40, (200, 2))
    emb = _assert_same_embedding(lat, far, V, [0, 100, 200])
    assert emb.outside.all()
