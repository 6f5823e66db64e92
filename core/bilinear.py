# SPDX-License-Identifier: GPL-3.0-or-later
"""Bilinear maps of lattice cells: weights, the sparse matrix, the inverse (§4, App. A).

A point in a cell with corners c0, c1, c2, c3 (counter-clockwise, see
:mod:`.lattice`) and bilinear coordinates (u, v) is

    p = (1-u)(1-v) c0 + u(1-v) c1 + u v c2 + (1-u) v c3,

the four weights of a constraint row C_p of Appendix A.  This module holds
that map in its three forms:

- :func:`bilinear_weights` — the (N, 4) weights of coordinates (u, v);
- :func:`bilinear_matrix` — the sparse (N, K) matrix B with ``B @ V`` the
  points in a lattice whose corners are V (one row per point, §6 "one sparse
  product per stroke set");
- :func:`inverse_bilinear` — (u, v) of points in given quads, the closed
  form of [Qui10] with Newton polishing, for any quad shape (convex,
  non-convex, parallelogram, nearly degenerate); :func:`quad_coeffs` (or
  its rows, :func:`quad_coeff_rows`) and :func:`inverse_bilinear_rows` are
  the same solve on precomputed per-cell coefficients (the hot loop of
  ``Lattice.embed_deformed``, on a few in-place buffers).

Nothing here loops over points in Python.
"""

import numpy as np
from scipy import sparse

from .errors import LatticeError

__all__ = ["INSIDE_TOL", "bilinear_weights", "bilinear_matrix", "inverse_bilinear",
           "quad_coeffs", "quad_coeff_rows", "inverse_bilinear_rows", "outside_amount_uv",
           "least_squares_uv", "cross2", "csr_of_parts"]

#: Tolerance, in cell units, for a point to count as inside a cell: a point
#: whose (u, v) lies in [-INSIDE_TOL, 1 + INSIDE_TOL]^2 is inside.  It makes a
#: point exactly on a border (or rounded across it) belong to the cell that
#: owns that border.
INSIDE_TOL = 1e-9


def bilinear_weights(uv):
    """Bilinear weights of the four cell corners (Appendix A, row C_p).

    Parameters
    ----------
    uv : (N, 2) array_like of float
        Bilinear coordinates in a cell.

    Returns
    -------
    (N, 4) float64
        ``[(1-u)(1-v), u(1-v), u v, (1-u) v]`` for corners c0, c1, c2, c3.
        Rows sum to 1 for any (u, v), also when extrapolating.

    Examples
    --------
    >>> bilinear_weights([[0.5, 0.0]])
    array([[0.5, 0.5, 0. , 0. ]])
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    u, v = uv[:, 0], uv[:, 1]
    u1, v1 = 1 - u, 1 - v
    w = np.empty((len(uv), 4))
    np.multiply(u1, v1, out=w[:, 0])
    np.multiply(u, v1, out=w[:, 1])
    np.multiply(u, v, out=w[:, 2])
    np.multiply(u1, v, out=w[:, 3])
    return w


def bilinear_matrix(cell_corners, cell, uv, n_corners):
    """Sparse bilinear interpolation matrix B, ``B @ V`` = the points in lattice V.

    Row n holds the four weights of point n (:func:`bilinear_weights`, the
    constraint row C_p of Appendix A) at the columns of its cell's corners.

    Parameters
    ----------
    cell_corners : (C, 4) array_like of int
        Corners c0..c3 of each cell (``Lattice.cell_corners``).
    cell : (N,) array_like of int
        Cell of each point.
    uv : (N, 2) array_like of float
        Bilinear coordinates of each point in its cell.
    n_corners : int
        K, the number of lattice corners.

    Returns
    -------
    scipy.sparse.csr_matrix, shape (N, K), float64
        Exactly 4 stored entries per row (a weight may be 0).

    Examples
    --------
    >>> B = bilinear_matrix([[0, 1, 2, 3]], [0], [[0.5, 0.5]], 4)
    >>> B.toarray()
    array([[0.25, 0.25, 0.25, 0.25]])
    """
    cell = np.asarray(cell, dtype=np.int64).reshape(-1)
    n = len(cell)
    w = bilinear_weights(uv)
    idx = np.take(np.asarray(cell_corners, dtype=np.int64), cell, axis=0)  # take: ~10x faster than [cell]
    return csr_of_parts(w.ravel(), idx.ravel(), np.arange(0, 4 * n + 1, 4), (n, int(n_corners)))


_INT32_MAX = np.iinfo(np.int32).max


def csr_of_parts(data, indices, indptr, shape):
    """``scipy.sparse.csr_matrix((data, indices, indptr), shape)`` with the index
    arrays handed over as int32 when the shape and the entry count allow it.

    scipy stores such a matrix with int32 indices anyway, but given int64 ones
    it first scans them (their minimum and maximum) and then copies them: for
    the bilinear matrices of a drawing (tens of thousands of rows) that is
    about 60 % of building the matrix.  The indices must lie within ``shape``
    (as every caller's do by construction); the matrix is the same.
    """
    if max(shape[0], shape[1], len(indices)) < _INT32_MAX:
        indices = np.asarray(indices).astype(np.int32, copy=False)
        indptr = np.asarray(indptr).astype(np.int32, copy=False)
    return sparse.csr_matrix((data, indices, indptr), shape=shape)


def cross2(a, b):
    """z component of the cross product of 2D vectors, ``a[..., 0] b[..., 1] - a[..., 1] b[..., 0]``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def quad_coeffs(quads):
    """Per-quad coefficients of the bilinear map, (n, 12) float64.

    ``P(u, v) = a + e u + f v + g u v`` for the quad (a, b, c, d) = (c0..c3).
    Columns: a (2), e = b - a (2), f = d - a (2), g = a - b + c - d (2); a
    size (largest corner offset from the quad centre) for tolerances; the
    per-quad parts of :func:`_quadratic`, ``g x f`` and ``e x f``; and 1.0
    where the map is one-to-one on the unit square, else 0.0 (its Jacobian
    ``e x f + u e x g + v g x f`` is affine in u and v, so it keeps a strict
    sign on the square when it does at the four corners: a convex quad).
    """
    return np.ascontiguousarray(quad_coeff_rows(quads).T)


def quad_coeff_rows(quads):
    """:func:`quad_coeffs` as (12, n) rows, one coefficient each (the layout of
    :func:`inverse_bilinear_rows`; ``.T`` is the (n, 12) table, the same values).
    """
    # column by column: operations on the strided (n, 2) corner views make
    # numpy loop over rows of two (quads.mean(axis=1) is slower still)
    out = np.empty((12, len(quads)))
    size = None
    for k in (0, 1):
        a, b, c, d = quads[:, 0, k], quads[:, 1, k], quads[:, 2, k], quads[:, 3, k]
        m = 0.25 * (a + b + c + d)
        sk = np.maximum(np.maximum(np.abs(a - m), np.abs(b - m)),
                        np.maximum(np.abs(c - m), np.abs(d - m)))
        size = sk if size is None else np.maximum(size, sk)
        out[k] = a
        np.subtract(b, a, out=out[2 + k])                     # e
        np.subtract(d, a, out=out[4 + k])                     # f
        out[6 + k] = a - b + c - d                            # g
    np.maximum(size, 1e-300, out=out[8])
    ex, ey, fx, fy, gx, gy = out[2:8]
    gxf, exf, exg = gx * fy - gy * fx, ex * fy - ey * fx, ex * gy - ey * gx
    out[9] = gxf
    out[10] = exf
    j1, j2 = exf + exg, exf + gxf                             # Jacobian at (1,0), (0,1)
    j3 = j1 + gxf                                             # at (1,1); exf at (0,0)
    out[11] = (((exf > 0) & (j1 > 0) & (j2 > 0) & (j3 > 0))
               | ((exf < 0) & (j1 < 0) & (j2 < 0) & (j3 < 0)))
    return out


def _quadratic(hx, hy, c):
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
    follows from v (:func:`_u_of_v`).

    Parameters
    ----------
    hx, hy : (n,) float64
        ``p - a`` for each point and the quad it is solved in.
    c : (12, n) float64
        :func:`quad_coeffs` of those quads, one row per coefficient
        (contiguous rows: these 1-D operations are the hot loop of
        :meth:`Lattice.embed_deformed`).

    Returns
    -------
    k2, k0, q : (n,) float64
        NaN in q where no real root exists.
    double : (n,) bool
    """
    # in place on a few buffers (the same operations, in the same order:
    # fresh temporaries of every step cost more than the arithmetic)
    k2 = c[9]
    k1 = np.multiply(hx, c[7])
    k1 += c[10]
    t = np.multiply(hy, c[6])
    k1 -= t                                            # e x f + h x g
    k0 = np.multiply(hx, c[3])
    k0 -= np.multiply(hy, c[2], out=t)                 # h x e
    k1k1 = np.multiply(k1, k1)
    k0k2 = np.multiply(k0, 4.0)
    k0k2 *= k2
    disc = np.subtract(k1k1, k0k2)
    # on the fold of the extended map the double root may round below 0
    # (masks and in-place updates: np.where is ~5x slower than arithmetic)
    np.abs(k0k2, out=t)
    t += k1k1
    t *= -1e-12
    real = disc > t
    np.maximum(disc, 0.0, out=disc)
    if not real.all():
        disc[~real] = np.nan
    q = np.sqrt(disc, out=disc)
    np.copysign(q, k1, out=q)
    q += k1
    q *= -0.5
    zero = q == 0
    return k2, k0, q, (zero & (k2 != 0)) if zero.any() else zero   # double: k1 = k0 = 0, v = 0


def _u_of_v(hx, hy, c, v):
    """u of the preimage with coordinate v: the projection of ``h - f v`` on ``e + g v``."""
    dx = np.multiply(c[6], v)
    dx += c[2]
    dy = np.multiply(c[7], v)
    dy += c[3]
    a = np.multiply(c[4], v)
    np.subtract(hx, a, out=a)
    a *= dx
    b = np.multiply(c[5], v)
    np.subtract(hy, b, out=b)
    b *= dy
    a += b
    dx *= dx
    dy *= dy
    dx += dy
    a /= dx
    return a


#: Residual (relative to the quad size) under which a bilinear preimage needs
#: no further Newton step.
_POLISHED = 1e-13


def _newton_polish(hx, hy, c, u, v, steps=2):
    """Newton steps on ``P(u, v) = p`` (1-D arrays, one quad per entry).

    Adaptive: an entry whose residual is already below :data:`_POLISHED`
    times its quad size (the closed-form roots usually are) takes no more
    step, the others up to ``steps``.

    Parameters
    ----------
    hx, hy : (n,) float64
        ``p - a``.
    c : (12, n) float64
        Quad coefficients, one row each (see :func:`_quadratic`).
    u, v : (n,) float64
        Starting coordinates; float64 arrays are updated in place (the
        callers pass their own fresh roots: no copies).

    Returns
    -------
    u, v : (n,) float64
    ok : (n,) bool
        (u, v) is finite and reproduces p to within ``1e-9`` of the quad size.
    """
    u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
    ok = None
    todo = slice(None)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for step in range(steps + 1):
            cc, uu, vv, hxx, hyy = c[:, todo], u[todo], v[todo], hx[todo], hy[todo]
            ex, ey, fx, fy, gx, gy, size = cc[2], cc[3], cc[4], cc[5], cc[6], cc[7], cc[8]
            # in place (the same operations): P(u, v) - p with dP/du = e + g v
            rx = np.multiply(gx, vv)
            rx += ex
            rx *= uu
            t = np.multiply(fx, vv)
            rx += t
            rx -= hxx
            ry = np.multiply(gy, vv)
            ry += ey
            ry *= uu
            ry += np.multiply(fy, vv, out=t)
            ry -= hyy
            res = np.multiply(rx, rx, out=t)             # squared (np.hypot is ~30x slower)
            res += np.multiply(ry, ry)
            size2 = size * size
            within = res <= 1e-18 * size2                # |r| <= 1e-9 size; False where NaN
            if ok is None:
                ok = within
            else:
                ok[todo] = within
            if step == steps:
                break
            more = np.flatnonzero(~(res <= _POLISHED * _POLISHED * size2))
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


def _inverse_bilinear_best(p, co, steps=2):
    """The preimage of each point nearest its quad's unit square, polished.

    Picks, of the two roots of :func:`_quadratic`, the one with the
    smaller :func:`_outside_amount` (inside when possible; the far root on a
    tie), polishes it with :func:`_newton_polish`, and falls back to the
    other root when the first does not reproduce the point.

    Parameters
    ----------
    p : (n, 2) float64
    co : (n, 12) float64
        :func:`quad_coeffs` of the quad each point is solved in.

    Returns
    -------
    uv : (n, 2) float64
        NaN where no root reproduces the point.
    ok : (n,) bool
    """
    c = np.ascontiguousarray(np.asarray(co, dtype=np.float64).T)
    u, v, ok = inverse_bilinear_rows(p[:, 0] - c[0], p[:, 1] - c[1], c, steps)
    return np.stack([u, v], axis=1), ok


def inverse_bilinear_rows(hx, hy, c, steps=2):
    """:func:`_inverse_bilinear_best` on ``h = p - a`` and coefficient rows c (12, n).

    The near root (:func:`_quadratic`) is tried first; the far one is only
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
        k2, k0, q, double = _quadratic(hx, hy, c)
        v = k0 / q
        if double.any():
            v[double] = 0.0
        u = _u_of_v(hx, hy, c, v)
        amount = outside_amount_uv(u, v)               # NaN where no near root: taken as inf
        held_far = np.zeros(len(u), bool)
        need = amount <= 0
        np.logical_not(need, out=need)
        need |= c[11] == 0
        far = np.flatnonzero(need)
        if 2 * len(far) > len(u):                      # most entries (points outside): no gathers
            amount[np.isnan(amount)] = np.inf
            vf = q / k2
            vf[double] = 0.0
            uf = _u_of_v(hx, hy, c, vf)
            af = outside_amount_uv(uf, vf)
            af[np.isnan(af)] = np.inf
            held_far = need & (af <= amount)
            u[held_far], v[held_far] = uf[held_far], vf[held_far]
        elif len(far):
            vf = q[far] / k2[far]
            vf[double[far]] = 0.0
            uf = _u_of_v(hx[far], hy[far], c[:, far], vf)
            af = outside_amount_uv(uf, vf)
            af[np.isnan(af)] = np.inf
            amount = amount[far]
            amount[np.isnan(amount)] = np.inf
            swap = af <= amount
            i = far[swap]
            u[i], v[i], held_far[i] = uf[swap], vf[swap], True
    u, v, ok = _newton_polish(hx, hy, c, u, v, steps)
    retry = np.flatnonzero(~ok)
    if len(retry):
        # fall back to the other root where it exists
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            q_r, d_r = q[retry], double[retry]
            vo = np.where(d_r, 0.0, np.where(held_far[retry], k0[retry] / q_r, q_r / k2[retry]))
            cr = c[:, retry]
            uo = _u_of_v(hx[retry], hy[retry], cr, vo)
        sel = np.flatnonzero(np.isfinite(uo) & np.isfinite(vo))
        if len(sel):
            r = retry[sel]
            ur, vr, okr = _newton_polish(hx[r], hy[r], cr[:, sel], uo[sel], vo[sel], steps)
            u[r], v[r], ok[r] = ur, vr, okr
    if not ok.all():
        bad = ~ok
        u[bad] = np.nan
        v[bad] = np.nan
    return u, v, ok


def outside_amount_uv(u, v):
    """L-infinity distance of (u, v) (1-D arrays) from the unit square (0 inside)."""
    a = np.negative(u)
    np.maximum(a, np.subtract(u, 1), out=a)
    b = np.negative(v)
    np.maximum(b, np.subtract(v, 1), out=b)
    np.maximum(b, 0.0, out=b)
    return np.maximum(a, b, out=a)


def _outside_amount(uv):
    """L-infinity distance of (u, v) from the unit square (0 inside)."""
    return np.maximum(np.maximum(-uv[..., 0], uv[..., 0] - 1),
                      np.maximum(np.maximum(-uv[..., 1], uv[..., 1] - 1), 0.0))


def least_squares_uv(p, co, steps=30):
    """(u, v) minimizing |P(u, v) - p| (Levenberg-Marquardt from the centre).

    Used only for points that no bilinear extension reaches.
    """
    ax, ay, ex, ey, fx, fy, gx, gy, size = co.T[:9]
    hx, hy = p[:, 0] - ax, p[:, 1] - ay
    u = np.full(len(p), 0.5)
    v = np.full(len(p), 0.5)
    lam = 1e-6 * size * size
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(steps):
            jux, juy = ex + gx * v, ey + gy * v
            jvx, jvy = fx + gx * u, fy + gy * u
            rx = ex * u + fx * v + gx * u * v - hx
            ry = ey * u + fy * v + gy * u * v - hy
            a11 = jux * jux + juy * juy + lam
            a12 = jux * jvx + juy * jvy
            a22 = jvx * jvx + jvy * jvy + lam
            b1 = -(jux * rx + juy * ry)
            b2 = -(jvx * rx + jvy * ry)
            det = a11 * a22 - a12 * a12
            du = (a22 * b1 - a12 * b2) / det
            dv = (a11 * b2 - a12 * b1) / det
            good = np.isfinite(du) & np.isfinite(dv)
            u = np.where(good, u + np.clip(du, -1, 1), u)
            v = np.where(good, v + np.clip(dv, -1, 1), v)
    return np.stack([u, v], axis=1)


def inverse_bilinear(points, quads, tol=INSIDE_TOL):
    """Inverse bilinear interpolation of points in quads [Qui10] (Appendix A).

    Parameters
    ----------
    points : (N, 2) array_like of float
    quads : (N, 4, 2) array_like of float
        Corners c0, c1, c2, c3 of the quad each point is solved in (any
        shape: convex, non-convex, parallelogram, nearly degenerate).
    tol : float
        Inside tolerance on (u, v).

    Returns
    -------
    uv : (N, 2) float64
        Bilinear coordinates with ``P(uv) == point``; when both preimages
        exist, the one inside [0, 1]^2 (or the nearest to it) is returned.
        NaN where the point has no preimage under the extended bilinear map.
    inside : (N,) bool
        ``uv`` exists and lies in ``[-tol, 1 + tol]^2``.

    Examples
    --------
    >>> q = [[[0, 0], [2, 0], [2, 2], [0, 2]]]
    >>> inverse_bilinear([[0.5, 1.0]], q)[0]
    array([[0.25, 0.5 ]])
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(quads, dtype=np.float64).reshape(-1, 4, 2)
    if len(p) != len(q):
        raise LatticeError(f"{len(p)} points but {len(q)} quads")
    if len(p) == 0:
        return np.zeros((0, 2)), np.zeros(0, bool)
    uv, ok = _inverse_bilinear_best(p, quad_coeffs(q))
    return uv, ok & (_outside_amount(uv) <= tol)
