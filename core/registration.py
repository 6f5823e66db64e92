# SPDX-License-Identifier: GPL-3.0-or-later
"""Pose-to-pose vector registration (§4.2, §6 "Vector registration", Fig. 14).

Finds the target lattice ``V*`` (K, 2) that carries an embedding's source
strokes onto a destination drawing.  It adapts the as-rigid-as-possible image
registration of Sýkora, Dingliana and Collins (2009) to vector strokes:

*push* (Fig. 14, steps 1-2)
    Every current source point is paired with its nearest destination point
    (a :class:`scipy.spatial.cKDTree` query).  Each cell independently takes
    the closest rigid transform of its source points onto their partners (the
    closed-form 2D fit of Schaefer et al. 2006), applied to its four current
    corners; connectivity is restored by averaging each corner over the cells
    sharing it.
*regularize* (Fig. 14, steps 3-4), repeated ``n_regularize`` times (N_r = 10)
    Each rest cell (axis-aligned, ``Lattice.corners``) is rigidly fitted onto
    its current four corners, and the corners are averaged again.  More
    repetitions make the lattice more rigid.

The paper runs both phases once for interactive use (the vector
correspondences are direct, no need to iterate as in the raster version).
Beyond the paper, the defaults iterate: ``n_push=3`` rounds (:data:`N_PUSH`),
each a push then ``n_regularize`` repetitions, on a source decimated to at
most 4 evenly spread points per cell (:data:`MAX_POINTS_PER_CELL`,
:func:`decimate_per_cell`).  Why: on a destination that was re-stroked
(strokes split, reversed, re-segmented, jittered, another stroke count) and
bent, one push leaves the mean nearest-point distance at ~0.37 of the
rigid-only result (the test fixture; 0.36-0.72 over six other seeds and
bends), three rounds at ~0.28 (0.26-0.67) — the requirement is a third.
Rough drawings overdraw every stroked cell (the Table 1 drawing holds ~38
points per stroked cell), so the decimated push pairs ~1.1k points instead
of 11.4k and is several times cheaper: three rounds cost less than the
paper's one (Table 1: a mean distance 0.023 against 0.035; the times are in
``docs/performance.md``).  ``n_push=1, max_points_per_cell=None`` is the paper's algorithm.
Tried and not kept: reverse nearest pairs in every round (``symmetric``:
0.32 instead of 0.28 on the fixture, and a query of every destination point
per round); fewer repetitions in the early rounds (5, 5, 10: 0.29, a little
cheaper, and N_r would no longer be the rigidity of every round).  Two
rounds give 0.30 (little margin), a fourth 0.275 for another round's cost.

Also beyond the paper (§8.2):

* ``prealign='RIGID' | 'SIMILARITY'`` — a global ICP alignment of the whole
  starting lattice before the local phases, robust to large rotations (13
  starts are tried on a pixel map of the destination, the best two refined,
  the best one finished on exact pairs: see :func:`prealignment`); it
  samples every source point, not the push's decimation;
* ``prealign='AUTO'`` (what pose-to-pose uses) — rigid, with the uniform
  scale kept only when it lowers the mean distance by 10%
  (:func:`auto_prealignment`); the similarity search runs only when the
  scale estimated from the rigid fit is more than 2.5% away from 1, so a
  destination of the same size costs about what 'RIGID' does;
* ``pins`` — pinned correspondences honoured with a large weight;
* ``max_distance`` — correspondences farther than this are ignored (outlier
  robustness; the paper uses every correspondence, so the default is ``None``);
* ``symmetric`` — reverse nearest pairs in the push (off by default).

Everything is vectorized over points and cells: per-cell fits are sums
grouped by cell with :func:`numpy.bincount`, never a Python loop over cells.

The algorithm works on arrays (``cell_corners`` (C, 4), rest corners (K, 2),
the source points' cell (N,) and bilinear ``uv`` (N, 2)) through
:func:`register_arrays`; :func:`register` is the same on a ``Lattice``.

Pre-alignment ``'AUTO'`` (the operator's default) is rigid, keeping a
uniform scale only when it lowers the mean distance by 10% or more
(:func:`auto_prealignment`).

Performance: ``bench/bench_core.py`` times the Table 1 case (the numbers
and the command are in ``docs/performance.md``).  Choices behind them: the
destination tree is built unbalanced with loose nodes (twice as fast to
build, and its queries were faster, not slower); queries run on one thread
(with ``workers=-1`` an 11k query was no faster and small queries paid for
the thread start-up); a regularize repetition is two sparse products of one complex column
(:class:`Regularizer`); ``mean_distance`` (another full query) is computed
only when read; small (n, 2) reductions use column operations or matmuls
(numpy's ``x.mean(axis=0)`` on (n, 2) arrays is ~15x slower).
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from .bilinear import bilinear_matrix as bilinear_operator, bilinear_weights
from .errors import RegistrationError
from .validate import finite_points

#: Global pre-alignment modes (beyond the paper, §8.2).
PREALIGN_MODES = ("NONE", "RIGID", "SIMILARITY", "AUTO")

#: 'AUTO' keeps the similarity pre-alignment only when its mean distance is
#: at least this fraction below the rigid one's (see :func:`auto_prealignment`).
AUTO_SCALE_GAIN = 0.10

#: 'AUTO' runs the similarity search only when the scale estimated from the
#: rigid fit is more than this relative distance away from 1.
AUTO_SCALE_TOLERANCE = 0.025

#: Similarity ICP iterations (exact pairs) of that estimate.
AUTO_PROBE_ITERATIONS = 3

#: Source samples on which 'AUTO' compares the pre-alignments.
AUTO_CHECK_POINTS = 512

#: Source samples of :meth:`Registration.estimate_mean_distance` (what an
#: operator reports): a sample instead of another full query (docs/performance.md).
ESTIMATE_POINTS = 2048

#: Default regularize repetitions N_r (§6 "Vector registration").
N_REGULARIZE = 10

#: Weight of a pinned correspondence relative to a cell's source points, and
#: of a pinned cell in the corner averages (see :func:`push`).  A pin then
#: ends within a few 1e-4 of its conflict with the strokes (measured:
#: 6e-5 units for a pin dragged 1.5 cells off matching strokes, cell 0.1),
#: and the per-cell sums stay far from cancellation.
PIN_WEIGHT = 1.0e4

#: Trial rotations of the global pre-alignment (every 30°).
PREALIGN_TRIALS = 12

#: Source points (evenly spread) handed to the global pre-alignment, which
#: samples at most a few hundred of them.
PREALIGN_POINTS = 2048

#: Default push + regularize rounds (beyond the paper, which runs one; see
#: the module docstring).
N_PUSH = 3

#: Default per-cell source decimation of the push (see :func:`decimate_per_cell`).
MAX_POINTS_PER_CELL = 4

#: Points per leaf of the destination tree (see :func:`destination_tree_for`).
TREE_LEAF_SIZE = 32


@dataclass
class Registration:
    """Result of :func:`register`.

    Attributes
    ----------
    V : (K, 2) float64
        Registered lattice corners (the target transformation T*).
    prealign_matrix : (2, 3) float64
        Affine ``[L | t]`` of the global pre-alignment, ``x -> L @ x + t``,
        applied to ``V_init`` before the local phases (identity for 'NONE').
    timings : dict of str -> float
        Seconds spent in ``'prealign'``, ``'push'`` (nearest-neighbour query
        and per-cell fits), ``'regularize'``, ``'tree'`` (building the
        destination tree; 0 when it was passed in), ``'setup'`` (bilinear
        operator, averaging and regularize operators), ``'embed'``
        (:func:`register` only: embedding the source points and pins, ~0
        when ``source_embedding`` was passed) and ``'total'`` (the whole
        call).  ``'distance'`` is added when :attr:`mean_distance` is first
        read (it is not part of ``'total'``).
    prealign_mode : str
        The pre-alignment applied: 'NONE', 'RIGID' or 'SIMILARITY' (for
        ``prealign='AUTO'``, the one it chose).
    prealign_distances : dict of str -> float
        ``prealign='AUTO'`` only: the mean distance of the source samples
        after each candidate pre-alignment, ``{'RIGID': d, 'SIMILARITY': d}``
        (see :func:`auto_prealignment`); empty otherwise.
    mean_distance : float
        Mean distance from every registered source point (all of them, even
        with ``max_points_per_cell``) to its nearest destination point.  It
        costs one more nearest-neighbour query of all source points (more
        than the decimated pushes), so it is computed on first access and
        cached; registration itself never needs it.
    """

    V: np.ndarray
    prealign_matrix: np.ndarray
    timings: dict = field(default_factory=dict)
    _measure: object = field(default=None, repr=False, compare=False)
    _mean_distance: object = field(default=None, repr=False, compare=False)
    prealign_mode: str = "NONE"
    prealign_distances: dict = field(default_factory=dict)
    _estimate: object = field(default=None, repr=False, compare=False)

    @property
    def mean_distance(self):
        """float: see the class docstring (lazy, cached)."""
        if self._mean_distance is None:
            if self._measure is None:
                return float("nan")
            t0 = time.perf_counter()
            self._mean_distance = float(self._measure())
            self.timings["distance"] = time.perf_counter() - t0
            self._measure = None
            self._estimate = None
        return self._mean_distance

    def estimate_mean_distance(self, n_samples=ESTIMATE_POINTS):
        """:attr:`mean_distance` over at most ``n_samples`` evenly spread source points.

        The same measure on every ``N / n_samples``-th registered source
        point (stroke order), so a tenth of the cost for the Table 1 case;
        it is :attr:`mean_distance` itself when that was already read or
        when there are no more points than ``n_samples``.  For reports.
        """
        if self._mean_distance is not None:
            return self._mean_distance
        if self._estimate is None:
            return self.mean_distance
        value = self._estimate(int(n_samples))
        if value is None:            # no more points than samples: the exact mean
            return self.mean_distance
        return float(value)


# ---------------------------------------------------------------------------
# Small array helpers
# ---------------------------------------------------------------------------
def _as_tree(tree_or_points):
    if isinstance(tree_or_points, cKDTree):
        return tree_or_points
    return destination_tree_for(tree_or_points)


def destination_tree_for(destination_points):
    """A :class:`cKDTree` of (M, 2) destination points, built for speed.

    ``balanced_tree=False, compact_nodes=False`` builds about twice as fast as
    the defaults for stroke points with no measurable cost on queries, and
    leaves of :data:`TREE_LEAF_SIZE` points instead of 16 are faster again
    (numbers in docs/performance.md).  Build it once and pass it as ``destination_tree`` to reuse
    it across calls (continuous registration while the user drags).
    """
    pts = np.ascontiguousarray(destination_points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        raise RegistrationError("the destination has no stroke points: select destination strokes")
    return cKDTree(pts, leafsize=TREE_LEAF_SIZE, balanced_tree=False, compact_nodes=False)


def mean_nearest_distance(points, tree_or_points, workers=1):
    """Mean distance from each of ``points`` (N, 2) to its nearest destination point.

    Parameters
    ----------
    points : (N, 2) array_like of float
    tree_or_points : cKDTree or (M, 2) array_like
        The destination, as a tree or as points (a tree is then built).
    workers : int
        Threads of the query (see :func:`register`).

    Returns
    -------
    float
        NaN when there are no points.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return float("nan")
    d, _ = _as_tree(tree_or_points).query(pts, workers=workers)
    return float(np.mean(d))


#: Relative size under which a fit's cross-covariance counts as zero (all
#: targets coincide, or all points do): the rotation is then the identity
#: instead of the direction of rounding noise.
DEGENERATE = 1e-12


def _fit_from_sums(sw, sp_, sq, sdot, scross, spp, sqq, similarity=False):
    """Batched closed-form 2D fit from weighted sums (Schaefer et al. 2006).

    For each group with weights w_i, points p_i and targets q_i, given
    ``sw = sum w``, ``sp_ = sum w p``, ``sq = sum w q``, ``sdot = sum w p.q``,
    ``scross = sum w p x q``, ``spp = sum w |p|^2`` and ``sqq = sum w |q|^2``,
    returns ``(cos, sin, scale, p_star, q_star)`` of the transform
    ``x -> scale R (x - p*) + q*`` minimising ``sum w |T p - q|^2`` (scale 1
    unless ``similarity``; then ``scale = |(a, b)| / sum w |p^|^2``, Umeyama).
    The angle is ``atan2(b, a)`` with ``a = sum w p^ . q^``,
    ``b = sum w p^ x q^`` over centred points (never a reflection), formed
    as a normalized (cos, sin) pair.  A group with zero weight, or whose
    ``|(a, b)|`` is below :data:`DEGENERATE` times ``spp + sqq`` (no spread),
    gets the identity rotation and only translates.  Use coordinates near
    the groups (local frames) so the sums do not cancel.
    """
    ok = sw > 0
    inv = np.where(ok, 1.0 / np.where(ok, sw, 1.0), 0.0)
    p_star = sp_ * inv[..., None]
    q_star = sq * inv[..., None]
    a = sdot - sw * (p_star[..., 0] * q_star[..., 0] + p_star[..., 1] * q_star[..., 1])
    b = scross - sw * (p_star[..., 0] * q_star[..., 1] - p_star[..., 1] * q_star[..., 0])
    r = np.hypot(a, b)
    has = r > DEGENERATE * (spp + sqq)
    rs = np.where(has, r, 1.0)
    cos = np.where(has, a / rs, 1.0)
    sin = np.where(has, b / rs, 0.0)
    scale = np.ones_like(sw)
    if similarity:
        var = spp - sw * (p_star[..., 0] ** 2 + p_star[..., 1] ** 2)
        good = has & (var > DEGENERATE * spp)
        scale = np.where(good, r / np.where(good, var, 1.0), 1.0)
    return cos, sin, scale, p_star, q_star


class _CornerAverage:
    """Averages per-cell corner positions (C, 4, 2) onto the K shared corners.

    Cell ``c`` contributes with weight ``omega[c]`` (1, or :data:`PIN_WEIGHT`
    for a cell holding a pin), so ``V[k] = sum omega_c x_ck / sum omega_c``.
    """

    def __init__(self, cell_corners, n_corners, omega=None):
        self.flat = np.asarray(cell_corners, dtype=np.int64).ravel()
        self.k = int(n_corners)
        c = len(cell_corners)
        self.omega = np.ones(c) if omega is None else np.asarray(omega, dtype=np.float64)
        self.w4 = np.repeat(self.omega, 4)
        den = np.bincount(self.flat, weights=self.w4, minlength=self.k)
        if np.any(den <= 0):
            raise RegistrationError("some lattice corners belong to no cell; rebuild the lattice")
        self.inv = 1.0 / den

    def __call__(self, x):
        x = x.reshape(-1, 2)
        out = np.empty((self.k, 2))
        out[:, 0] = np.bincount(self.flat, weights=x[:, 0] * self.w4, minlength=self.k) * self.inv
        out[:, 1] = np.bincount(self.flat, weights=x[:, 1] * self.w4, minlength=self.k) * self.inv
        return out


@dataclass
class Pins:
    """Pinned correspondences embedded in the rest lattice (beyond the paper, §8.2).

    Attributes
    ----------
    cell : (P,) int64
        Cell holding each pin's rest position.
    uv : (P, 2) float64
        Bilinear coordinates of each pin in its cell.
    targets : (P, 2) float64
        Where each pin must end.
    """

    cell: np.ndarray
    uv: np.ndarray
    targets: np.ndarray

    def positions(self, V, cell_corners):
        """(P, 2) current pin positions in the lattice ``V``."""
        w = bilinear_weights(self.uv)
        return np.einsum("pk,pkd->pd", w, V[cell_corners[self.cell]])

    def cell_weights(self, n_cells, pin_weight=PIN_WEIGHT):
        """(C,) averaging weight of each cell: ``pin_weight`` where a pin is, else 1."""
        omega = np.ones(n_cells)
        omega[self.cell] = pin_weight
        return omega


# ---------------------------------------------------------------------------
# The two local phases (§6, Fig. 14)
# ---------------------------------------------------------------------------
def push(V, cell_corners, cell, positions, destination, *, max_distance=None, pins=None,
         pin_weight=PIN_WEIGHT, average=None, workers=1, symmetric=False):
    """Push phase (Fig. 14, steps 1-2): per-cell rigid fits to nearest destination points.

    Parameters
    ----------
    V : (K, 2) float64
        Current lattice corners.
    cell_corners : (C, 4) int64
    cell : (N,) int64
        Cell of each source point.
    positions : (N, 2) float64
        Current source positions (bilinear in ``V``).
    destination : cKDTree or (M, 2) array_like
        Destination points (pass a tree to reuse it).
    max_distance : float, optional
        Correspondences farther than this are ignored (weight 0).  ``None``
        (the paper) keeps all.  A few cell sizes (e.g. ``2 * cell_size``)
        makes the push robust to source strokes with no counterpart in the
        destination, which would otherwise drag their cells onto the nearest
        unrelated strokes (a cell left without any pair keeps its corners).
    pins : Pins, optional
        Pinned correspondences.  Each pin is one more pair (its current
        position -> its target) in its cell's fit, weighted
        ``pin_weight * (1 + source weight of the cell)`` so it dominates the
        cell's fit; its cell also counts ``pin_weight`` times in the corner
        average so the pinned cell keeps its fit.
    pin_weight : float
    average : callable, optional
        A prepared corner averager (internal; built when omitted).
    workers : int
        Threads of the nearest-neighbour query (see :func:`register`).
    symmetric : bool
        Also pair every destination point with its nearest current source
        point (beyond the paper).  One-way nearest neighbours leave parts of
        the destination that no source point is closest to unmatched — a
        stretched tail, a bent end; the reverse pairs pull the nearest cells
        out to them.

    Returns
    -------
    (K, 2) float64
        The pushed corners.  A cell with no (remaining) source point keeps
        its current corners and still counts in the average, which damps the
        motion of corners at the border of empty regions.
    """
    V = np.asarray(V, dtype=np.float64)
    cell_corners = np.asarray(cell_corners, dtype=np.int64)
    n_cells = len(cell_corners)
    tree = _as_tree(destination)
    if max_distance is None:
        dist, nn = tree.query(positions, workers=workers)
        w = None
    else:
        dist, nn = tree.query(positions, distance_upper_bound=max_distance, workers=workers)
        found = np.isfinite(dist)
        w = found.astype(np.float64)
        nn = np.where(found, nn, 0)
    q = np.take(tree.data, nn, axis=0)
    p = positions
    cells = cell
    if symmetric:
        back = cKDTree(positions, balanced_tree=False, compact_nodes=False)
        if max_distance is None:
            _, src = back.query(tree.data, workers=workers)
            wr = None
        else:
            dr, src = back.query(tree.data, distance_upper_bound=max_distance, workers=workers)
            ok = np.isfinite(dr)
            src = np.where(ok, src, 0)
            wr = ok.astype(np.float64)
        p = np.concatenate([p, np.take(positions, src, axis=0)])
        q = np.concatenate([q, tree.data])
        cells = np.concatenate([cell, np.take(cell, src)])
        if w is not None or wr is not None:
            w = np.concatenate([np.ones(len(cell)) if w is None else w,
                                np.ones(len(src)) if wr is None else wr])
    if pins is not None and len(pins.cell):
        n_c = np.bincount(cells, weights=w, minlength=n_cells)
        wp = pin_weight * (1.0 + n_c[pins.cell])
        p = np.concatenate([p, pins.positions(V, cell_corners)])
        q = np.concatenate([q, pins.targets])
        w = np.concatenate([np.ones(len(cells)) if w is None else w, wp])
        cells = np.concatenate([cells, pins.cell])
    # Each cell works in a local frame centred on its current corners, so the
    # grouped moment sums do not cancel (coordinates far from the origin).
    corners = np.take(V, cell_corners, axis=0)                     # (C, 4, 2)
    # (the centroids as sums of the four corners: mean(axis=1) is ~10x slower)
    ref = 0.25 * (corners[:, 0] + corners[:, 1] + corners[:, 2] + corners[:, 3])
    o = np.take(ref, cells, axis=0)
    px, py = p[:, 0] - o[:, 0], p[:, 1] - o[:, 1]
    qx, qy = q[:, 0] - o[:, 0], q[:, 1] - o[:, 1]

    def total(x):
        return np.bincount(cells, weights=x if w is None else x * w, minlength=n_cells)

    sw = np.bincount(cells, weights=w, minlength=n_cells)
    sp_ = np.stack([total(px), total(py)], axis=1)
    sq = np.stack([total(qx), total(qy)], axis=1)
    cos, sin, _, p_star, q_star = _fit_from_sums(
        sw, sp_, sq, total(px * qx + py * qy), total(px * qy - py * qx),
        total(px * px + py * py), total(qx * qx + qy * qy))
    local = corners - ref[:, None, :] - p_star[:, None, :]
    moved = np.empty_like(corners)
    moved[..., 0] = cos[:, None] * local[..., 0] - sin[:, None] * local[..., 1]
    moved[..., 1] = sin[:, None] * local[..., 0] + cos[:, None] * local[..., 1]
    moved += q_star[:, None, :] + ref[:, None, :]
    # Cells without any correspondence: the identity, i.e. their current corners.
    empty = sw <= 0
    if np.any(empty):
        moved[empty] = corners[empty]
    if average is None:
        omega = None if pins is None else pins.cell_weights(n_cells, pin_weight)
        average = _CornerAverage(cell_corners, len(V), omega)
    return average(moved)


class Regularizer:
    """Precomputed regularize phase of one lattice (Fig. 14, steps 3-4).

    One repetition fits each rest cell rigidly onto its current corners
    (closed form: with rest corners r_ck centred on their centroid,
    ``a = sum_k r_ck . x_ck``, ``b = sum_k r_ck x x_ck``, angle
    ``atan2(b, a)``; centring ``x`` is unnecessary since ``sum_k r_ck = 0``),
    places it on the centroid m_c of the current corners and averages the
    corners over the cells sharing them (cell weights ``omega``)::

        V'_j = sum_{c ∋ j} omega_c (R_c r_cj + m_c) / sum_{c ∋ j} omega_c

    Points are complex numbers ``x + iy`` here: ``a + ib = sum_k conj(r_ck)
    x_ck``, the rotation is ``z_c = (a + ib) / |a + ib|`` and ``R_c r_cj =
    z_c r_cj``.  Everything linear in V is then one complex sparse matrix
    built once: ``M`` (2C, K) gives the sums ``a + ib`` and the centroids,
    ``A`` (K, 2C) averages the rotated rest corners and the centroids, so a
    repetition is two sparse products of one complex column and a few (C,)
    vector operations (about half the time of the same in real (x, y)
    columns).

    Parameters
    ----------
    rest_corners : (K, 2) float64
        Rest corners V0.
    cell_corners : (C, 4) int64
    cell_weights : (C,) float64, optional
        Averaging weight of each cell (1 by default; pinned cells weigh
        :data:`PIN_WEIGHT`).
    """

    def __init__(self, rest_corners, cell_corners, cell_weights=None):
        V0 = np.asarray(rest_corners, dtype=np.float64)
        cc = np.asarray(cell_corners, dtype=np.int64)
        n_cells, k = len(cc), len(V0)
        omega = np.ones(n_cells) if cell_weights is None else np.asarray(cell_weights, dtype=np.float64)
        rest = V0[cc]
        r = rest - 0.25 * (rest[:, 0] + rest[:, 1] + rest[:, 2] + rest[:, 3])[:, None, :]    # (C, 4, 2)
        rz = (r[..., 0] + 1j * r[..., 1]).ravel()
        cols = cc.ravel()
        w4 = np.repeat(omega, 4)
        den = np.bincount(cols, weights=w4, minlength=k)
        if np.any(den <= 0):
            raise RegistrationError("some lattice corners belong to no cell; rebuild the lattice")
        wa = w4 / den[cols]
        # Rows [0, C): sum conj(r) x, [C, 2C): centroid (each 4 entries).
        indices = np.concatenate([cols, cols])
        indptr = np.arange(0, 8 * n_cells + 1, 4)
        values = np.concatenate([np.conj(rz), np.full(4 * n_cells, 0.25 + 0j)])
        self._M = sp.csr_matrix((values, indices, indptr), shape=(2 * n_cells, k))
        # The average is the transpose pattern, weighted omega_c / den_j.
        self._A = sp.csr_matrix((np.concatenate([wa * rz, wa + 0j]), indices, indptr),
                                shape=(2 * n_cells, k)).T.tocsr()
        # A current cell shrunk below 1e-9 of its rest size has no defined
        # rotation (its a, b are rounding noise): it keeps the identity.
        self._tiny = 1e-9 * np.sum(r * r, axis=(1, 2))
        self.n_cells = n_cells
        self.n_corners = k

    def __call__(self, V, n_iterations=N_REGULARIZE):
        """Run ``n_iterations`` repetitions from corners V (K, 2); returns new (K, 2)."""
        V = np.array(V, dtype=np.float64)
        if int(n_iterations) <= 0:
            return V
        c = self.n_cells
        x = V[:, 0] + 1j * V[:, 1]
        rhs = np.empty(2 * c, dtype=np.complex128)
        for _ in range(int(n_iterations)):
            mv = self._M @ x
            ab = mv[:c]
            r = np.abs(ab)
            has = r > self._tiny
            rhs[:c] = np.where(has, ab / np.where(has, r, 1.0), 1.0)    # the rotations z_c
            rhs[c:] = mv[c:]
            x = self._A @ rhs
        return np.stack([x.real, x.imag], axis=1)


def regularize(V, rest_corners, cell_corners, n_iterations=N_REGULARIZE, cell_weights=None, operator=None):
    """Regularize phase (Fig. 14, steps 3-4), repeated ``n_iterations`` times (N_r).

    Each rest cell is rigidly fitted (closed form) onto its current four
    corners, then the corners are averaged over the cells sharing them; more
    repetitions restore more of the rest shape (more rigid).

    Parameters
    ----------
    V : (K, 2) float64
        Current corners (after the push).
    rest_corners : (K, 2) float64
        Rest corners V0 (``Lattice.corners``).
    cell_corners : (C, 4) int64
    n_iterations : int
        N_r (default 10); 0 returns a copy of ``V``.
    cell_weights : (C,) float64, optional
        Averaging weight of each cell (see :class:`Regularizer`).
    operator : Regularizer, optional
        A prepared operator of this lattice (skips the set-up).

    Returns
    -------
    (K, 2) float64
    """
    if operator is None:
        operator = Regularizer(rest_corners, cell_corners, cell_weights)
    return operator(V, n_iterations)


# ---------------------------------------------------------------------------
# Global pre-alignment (beyond the paper, §8.2)
# ---------------------------------------------------------------------------
def _rows_affine(cos, sin, scale, p_star, q_star):
    """(T, 2, 3) affines ``x -> s R (x - p*) + q*``."""
    n = np.shape(cos)[0]
    A = np.empty((n, 2, 3))
    A[:, 0, 0] = scale * cos
    A[:, 0, 1] = -scale * sin
    A[:, 1, 0] = scale * sin
    A[:, 1, 1] = scale * cos
    A[:, 0, 2] = q_star[:, 0] - A[:, 0, 0] * p_star[:, 0] - A[:, 0, 1] * p_star[:, 1]
    A[:, 1, 2] = q_star[:, 1] - A[:, 1, 0] * p_star[:, 0] - A[:, 1, 1] * p_star[:, 1]
    return A


def _strided(n, k):
    """At most k indices spread evenly over range(n), increasing, first and last included."""
    n, k = int(n), max(int(k), 1)
    if n <= k:
        return np.arange(n)
    if k == 1:
        return np.zeros(1, np.int64)
    # round(i (n - 1) / (k - 1)) in integers; the step exceeds 1, so no repeats.
    return (np.arange(k, dtype=np.int64) * (2 * (n - 1)) + (k - 1)) // (2 * (k - 1))


def _centroid(x):
    """(2,) mean of points x (n, 2) (column means: ``x.mean(axis=0)`` is ~15x slower)."""
    return np.array([x[:, 0].mean(), x[:, 1].mean()])


def _max_radius(x, c):
    """Largest distance from points x (n, 2) to c (2,)."""
    return float(np.sqrt(np.max((x[:, 0] - c[0]) ** 2 + (x[:, 1] - c[1]) ** 2)))


class _NearestMap:
    """Approximate nearest-point lookups on a pixel grid (for the ICP trials).

    The points are rasterized into a ``size`` x ``size`` grid over the square
    ``centre -+ half``; the exact Euclidean distance transform
    (:func:`scipy.ndimage.distance_transform_edt`, with indices) gives every
    pixel its nearest occupied pixel, hence one point.  A lookup is then a
    floor and a gather (far cheaper than a :class:`cKDTree` query); the
    point found is within about a pixel diagonal of the true nearest one,
    and queries outside the square are clamped to its border.

    Parameters
    ----------
    points : (M, 2) float64
        M >= 1.
    centre : (2,) float64
    half : float
        Half side of the square (> 0).
    size : int
        Pixels per side (at least 2).
    """

    def __init__(self, points, centre, half, size):
        self.x, self.y = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
        self.size = max(int(size), 2)
        self.lo = np.asarray(centre, dtype=np.float64) - half
        self.inv = self.size / (2.0 * half)
        owner = np.full(self.size * self.size, -1, np.int64)
        owner[self._pixels(points)] = np.arange(len(points))
        empty = (owner < 0).reshape(self.size, self.size)
        ind = distance_transform_edt(empty, return_distances=False, return_indices=True)
        self.nearest = owner[(ind[0] * self.size + ind[1]).ravel()]

    def _pixels(self, q):
        g = (q - self.lo) * self.inv
        np.floor(g, out=g)
        np.clip(g, 0, self.size - 1, out=g)
        return np.matmul(g, [float(self.size), 1.0]).astype(np.intp)

    def __call__(self, q, walk=0):
        """(n,) int64 index of (about) the nearest point of each of ``q`` (n, 2).

        ``walk > 0`` also tries the ``walk`` points before and after the one
        found, in the points' order, and keeps the nearest: for stroke
        points these are the neighbours along the stroke, which removes most
        of the pixel error (never worse; ~2x the cost of a plain lookup).
        """
        idx = np.take(self.nearest, self._pixels(q))
        if walk > 0:
            cand = idx[:, None] + np.arange(-int(walk), int(walk) + 1)
            np.clip(cand, 0, len(self.x) - 1, out=cand)
            # per-coordinate (n, k) arrays: ops on (n, k, 2) arrays are ~5x slower
            dx = np.take(self.x, cand) - q[:, 0, None]
            dy = np.take(self.y, cand) - q[:, 1, None]
            best = np.argmin(dx * dx + dy * dy, axis=1)
            idx = np.take(cand.ravel(), np.arange(len(idx)) * cand.shape[1] + best)
        return idx


def _inverse_affines(A):
    """(T, 2, 3) inverses of the affines A (T, 2, 3) (non-singular linear parts)."""
    L = A[:, :, :2]
    det = L[:, 0, 0] * L[:, 1, 1] - L[:, 0, 1] * L[:, 1, 0]
    inv = np.empty_like(A)
    inv[:, 0, 0] = L[:, 1, 1] / det
    inv[:, 0, 1] = -L[:, 0, 1] / det
    inv[:, 1, 0] = -L[:, 1, 0] / det
    inv[:, 1, 1] = L[:, 0, 0] / det
    inv[:, 0, 2] = -inv[:, 0, 0] * A[:, 0, 2] - inv[:, 0, 1] * A[:, 1, 2]
    inv[:, 1, 2] = -inv[:, 1, 0] * A[:, 0, 2] - inv[:, 1, 1] * A[:, 1, 2]
    return inv


def _distances(X, Q):
    """(T, n) distances between points X and Q (T, n, 2)."""
    D = X - Q
    D *= D
    return np.sqrt(np.matmul(D, np.ones(2)))


def _homogeneous(x):
    """(n, 3) points x (n, 2) with a column of ones: ``xh @ A[t].T`` applies affine t."""
    return np.concatenate([x, np.ones((len(x), 1))], axis=1)


def _pair_sums(P, Q, w, n_t):
    """Moment sums of :func:`_fit_from_sums` over pairs P -> Q, for n_t trials.

    Parameters
    ----------
    P, Q : (n, 2) shared by every trial, or (T, n, 2)
    w : (T, n) or (n,) float64, or None (every weight 1)
    n_t : int

    Returns
    -------
    tuple
        ``(sw, sp, sq, sdot, scross, spp, sqq)`` of shapes (T,), (T, 2),
        (T, 2), (T,), (T,), (T,), (T,).  Batched products (``w @ P``,
        ``P^T (w Q)``): these arrays are small, and numpy's reductions over
        the middle axis of (T, n, 2) arrays are several times slower.
    """
    n = P.shape[-2]
    if w is None:
        wr, sw, Qw = np.ones((1, n)), float(n), Q
    else:
        wr, sw, Qw = w[..., None, :], w.sum(axis=-1), Q * w[..., None]
    M = np.matmul(np.swapaxes(P, -1, -2), Qw)                      # sum w p q^T
    sums = (sw, np.matmul(wr, P)[..., 0, :], np.matmul(wr, Q)[..., 0, :], M[..., 0, 0] + M[..., 1, 1],
            M[..., 0, 1] - M[..., 1, 0], np.matmul(wr, P * P)[..., 0, :].sum(axis=-1),
            (Qw * Q).sum(axis=(-1, -2)))
    shapes = ((n_t,), (n_t, 2), (n_t, 2), (n_t,), (n_t,), (n_t,), (n_t,))
    return tuple(s if np.shape(s) == shape else np.broadcast_to(s, shape) for s, shape in zip(sums, shapes))


def _rigid_fits_of_samples(xcT, c, spp, Q):
    """(T, 2, 3) closed-form rigid fits of shared samples onto Q (T, n, 2), unit weights.

    The common case of :func:`_icp` in few operations (the general path,
    :func:`_pair_sums` then :func:`_fit_from_sums`, gives the same fits).
    ``xcT`` (3, n) holds the samples centred on their centroid ``c`` (2,)
    and a row of ones, so one product gives ``sum x^ q^T`` (with
    ``sum x^ = 0`` no centring of q is needed) and ``sum q``; ``spp`` is
    ``sum |x|^2`` for the degeneracy test of :func:`_fit_from_sums`.
    """
    S = np.matmul(xcT, Q)                                           # (T, 3, 2)
    a = S[:, 0, 0] + S[:, 1, 1]
    b = S[:, 0, 1] - S[:, 1, 0]
    r = np.hypot(a, b)
    has = r > DEGENERATE * (spp + (Q * Q).sum(axis=(1, 2)))
    rs = np.where(has, r, 1.0)
    cos = np.where(has, a / rs, 1.0)
    sin = np.where(has, b / rs, 0.0)
    A = np.empty((len(Q), 2, 3))
    A[:, 0, 0] = A[:, 1, 1] = cos
    A[:, 0, 1] = -sin
    A[:, 1, 0] = sin
    q_star = S[:, 2] * (1.0 / xcT.shape[1])
    A[:, 0, 2] = q_star[:, 0] - cos * c[0] + sin * c[1]
    A[:, 1, 2] = q_star[:, 1] - sin * c[0] - cos * c[1]
    return A


def _similarity_sums(xhT, sx2, Q, yhT, sy2, P):
    """Moment sums of :func:`_fit_from_sums` for the pairs of similarity ICP, unit weights.

    The forward pairs are shared samples x -> Q (T, n, 2), the reverse pairs
    source partners P (T, m, 2) -> shared destination samples y.  ``xhT``
    (3, n) and ``yhT`` (3, m) hold x and y with a row of ones, ``sx2`` and
    ``sy2`` their squared norms: two batched products give every cross sum
    (the general path, :func:`_pair_sums` twice then adding, takes about
    fifteen numpy calls an iteration).
    """
    n_t = len(Q)
    S1 = np.matmul(xhT, Q)                                          # (T, 3, 2): sum x q^T, sum q
    S2 = np.matmul(yhT, P)                                          # (T, 3, 2): sum y p^T, sum p
    Qf, Pf = Q.reshape(n_t, -1), P.reshape(n_t, -1)
    sw = np.full(n_t, float(xhT.shape[1] + yhT.shape[1]))
    sp = xhT[:2].sum(axis=1)[None, :] + S2[:, 2]
    sq = S1[:, 2] + yhT[:2].sum(axis=1)[None, :]
    sdot = S1[:, 0, 0] + S1[:, 1, 1] + S2[:, 0, 0] + S2[:, 1, 1]
    # sum p x y = sum (p_x y_y - p_y y_x): S2 holds y p^T, so its transpose's cross term
    scross = S1[:, 0, 1] - S1[:, 1, 0] + S2[:, 1, 0] - S2[:, 0, 1]
    spp = sx2 + np.einsum("ti,ti->t", Pf, Pf)
    sqq = np.einsum("ti,ti->t", Qf, Qf) + sy2
    return sw, sp, sq, sdot, scross, spp, sqq


def _icp(A, x, y, forward, backward, iterations, tolerance, similarity, max_distance, pins):
    """Batched ICP of samples x (n, 2) from affines A (T, 2, 3).

    ``forward(X)`` pairs the moved samples X (T, n, 2) with destination
    points: returns distances (T, n) and partners (T, n, 2).  For
    'SIMILARITY', ``backward(A, x, X, y)`` pairs destination samples y
    (m, 2) with source points: returns distances (T, m) in the destination
    frame and the unmoved source partners (T, m, 2).  Every iteration
    scores the current affines (mean pair distance; for similarity the mean
    of both directions) and fits new ones to the pairs (closed form).  Stops after
    ``iterations`` fits or when no trial's score decreased by more than
    ``tolerance`` (relative).  Returns each trial's best affine and score.
    """
    n_t = len(A)
    best_A = A.copy()
    best = np.full(n_t, np.inf)
    xh = _homogeneous(x)
    unweighted = max_distance is None and pins is None
    plain = not similarity and unweighted
    if plain:
        c = _centroid(x)
        xcT = np.ascontiguousarray(_homogeneous(x - c).T)
        spp = float(np.sum(x * x))
    fast = similarity and unweighted    # similarity sums in two products
    if fast:
        xhT = np.ascontiguousarray(xh.T)
        yhT = np.ascontiguousarray(_homogeneous(y).T)
        sx2, sy2 = float(np.sum(x * x)), float(np.sum(y * y))
    for it in range(iterations + 1):
        X = np.matmul(xh, A.transpose(0, 2, 1))                     # (T, n, 2)
        d, Q = forward(X)
        w = None if max_distance is None else (d <= max_distance).astype(np.float64)
        score = _mean(d, w)
        if not plain and not fast:
            sums = [_pair_sums(x, Q, w, n_t)]
        n_pairs = len(x)
        if similarity:
            dd, back = backward(A, x, X, y)
            wb = None if max_distance is None else (dd <= max_distance).astype(np.float64)
            score = 0.5 * (score + _mean(dd, wb))
            if not fast:
                sums.append(_pair_sums(back, y, wb, n_t))
            n_pairs += len(y)
        better = score < best
        gain = np.where(np.isfinite(best), best - score, np.inf)
        best_A[better] = A[better]
        best = np.where(better, score, best)
        if it == iterations or np.all(gain <= tolerance * np.maximum(score, 1e-300)):
            break
        if plain:
            A = _rigid_fits_of_samples(xcT, c, spp, Q)
            continue
        if fast:
            A = _rows_affine(*_fit_from_sums(*_similarity_sums(xhT, sx2, Q, yhT, sy2, back),
                                             similarity=True))
            continue
        if pins is not None:
            # each pin weighs as much as all the pairs together
            sums.append(_pair_sums(pins[0], pins[1], np.full(len(pins[0]), float(n_pairs)), n_t))
        total = [sum(parts) for parts in zip(*sums)] if len(sums) > 1 else sums[0]
        A = _rows_affine(*_fit_from_sums(*total, similarity=similarity))
    return best_A, best


def prealignment(points, destination, mode="RIGID", *, n_trials=PREALIGN_TRIALS, n_samples=128,
                 n_coarse_iterations=10, n_refine_samples=256, max_iterations=10, n_finalists=2,
                 n_exact_samples=128, n_exact_iterations=4, grid_size=80, walk=2, tolerance=1e-3,
                 max_distance=None, pins=None, workers=1):
    """Global ICP pre-alignment of the source onto the destination (beyond the paper, §8.2).

    Iterates nearest-neighbour pairing and the closed-form rigid (or, for
    'SIMILARITY', Umeyama-style uniform-scale) fit of the *original* source
    points onto their partners.  To survive large rotations it starts from
    the source as it is and from ``n_trials`` rotations about the source
    centroid with the centroids matched (and, for 'SIMILARITY', the RMS radii
    matched).  Coarse to fine, on fixed evenly spread samples (every
    ``N / k``-th point: deterministic, and spread along the strokes):

    1. all trials at once on ``n_samples`` source points for
       ``n_coarse_iterations``, paired through a pixel map of the
       destination (:class:`_NearestMap`, ``grid_size`` pixels a side:
       a gather instead of a tree query);
    2. the ``n_finalists`` best trials on ``n_refine_samples`` points through
       the same map, each lookup refined by ``walk`` points along the
       destination's point order (its strokes), until the mean distance
       stops decreasing by more than ``tolerance`` (relative) or after
       ``max_iterations``;
    3. the best finalist on ``n_exact_samples`` points with exact pairs
       (tree queries) for at most ``n_exact_iterations``, same early exit.
       Starting within a fraction of the point spacing, an exact (rotated,
       moved) copy of the source is recovered to rounding.

    An ICP iteration costs about the same whatever the sample count here
    (numpy call overhead), so the stages are sized in iterations; this is
    several times cheaper than running every trial's ICP on tree queries of
    1024 points (times of the Table 1 case: ``docs/performance.md``).

    For 'SIMILARITY' the pairs and the score are symmetric (source->destination
    and destination->source): with one-way pairs a shrinking source always
    lowers the distance.  The reverse pairs of stages 1-2 come from a map of
    the refine samples, looked up at the destination samples mapped back by
    each trial's inverse (nearest neighbours commute with similarities).
    'RIGID' uses one-way pairs (the destination may hold strokes the source
    lacks).

    Parameters
    ----------
    points : (N, 2) float64
        Current source points (N >= 1).
    destination : cKDTree or (M, 2) array_like
    mode : {'RIGID', 'SIMILARITY'}
    n_trials : int
        Trial rotations besides the source as it is (every 360° / n_trials).
    n_samples, n_coarse_iterations : int
        Stage 1 samples and ICP iterations.
    n_refine_samples, max_iterations, n_finalists : int
        Stage 2 samples, iteration cap, and trials kept for it.
    n_exact_samples, n_exact_iterations : int
        Stage 3 samples and iteration cap.
    grid_size : int
        Pixels a side of the nearest-point maps.
    walk : int
        Neighbours (each way, in point order) a stage 2 lookup also tries.
    tolerance : float
        Relative decrease of the mean distance under which ICP stops.
    max_distance : float, optional
        Pairs farther than this are ignored (outliers).
    pins : tuple of ((P, 2), (P, 2)), optional
        Current pin positions and their targets; each pin weighs as much as
        all the sample pairs together, so pins steer the global fit.
    workers : int
        Threads of the tree queries.

    Returns
    -------
    (2, 3) float64
        Affine ``[L | t]``, ``x -> L @ x + t``.
    """
    if mode not in ("RIGID", "SIMILARITY"):
        raise RegistrationError(f"prealign must be 'RIGID' or 'SIMILARITY' here, not {mode!r}")
    similarity = mode == "SIMILARITY"
    tree = _as_tree(destination)
    dst = tree.data
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        raise RegistrationError("the source has no points to align")
    o = _centroid(dst)  # numerical origin
    dst_c = dst - o
    pin_pairs = _shifted_pins(pins, o)

    xs = pts[_strided(len(pts), n_samples)] - o
    ys = dst_c[_strided(len(dst_c), n_samples)]
    xr = pts[_strided(len(pts), n_refine_samples)] - o
    yr = dst_c[_strided(len(dst_c), n_refine_samples)]
    c_s, c_d, c_r = _centroid(xs), _centroid(ys), _centroid(xr)
    s0 = 1.0
    if similarity:
        rs = np.sqrt(np.mean((xs[:, 0] - c_s[0]) ** 2 + (xs[:, 1] - c_s[1]) ** 2))
        rd = np.sqrt(np.mean((ys[:, 0] - c_d[0]) ** 2 + (ys[:, 1] - c_d[1]) ** 2))
        s0 = rd / rs if rs > 0 and rd > 0 else 1.0

    # The destination map covers a disc about its centroid holding both
    # drawings, wherever a trial turns the source.
    r_src, r_dst = _max_radius(xr, c_r), _max_radius(dst_c, c_d)
    half = 1.1 * max(r_dst, s0 * r_src)
    dmap = _NearestMap(dst_c, c_d, half if half > 0 else 1.0, grid_size)

    def forward_map(walk):
        def forward(X):
            Q = np.take(dst_c, dmap(X.reshape(-1, 2), walk), axis=0).reshape(X.shape)
            return _distances(X, Q), Q
        return forward

    if similarity:
        half_s = 1.1 * max(r_src, r_dst / s0)
        smap = _NearestMap(xr, c_r, half_s if half_s > 0 else 1.0, grid_size)

    def back_map(walk):
        if not similarity:
            return None

        def backward(A, x, X, y):
            # nearest refine sample of A^-1 y: |A p - y| = s |p - A^-1 y| for a similarity
            Y = np.matmul(_homogeneous(y), _inverse_affines(A).transpose(0, 2, 1))
            P = np.take(xr, smap(Y.reshape(-1, 2), walk), axis=0).reshape(Y.shape)
            s = np.sqrt(np.abs(A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]))
            return s[:, None] * _distances(Y, P), P
        return backward

    theta = 2 * np.pi * np.arange(n_trials) / max(n_trials, 1)
    n_t = len(theta) + 1
    cos = np.concatenate([[1.0], np.cos(theta)])
    sin = np.concatenate([[0.0], np.sin(theta)])
    scale = np.concatenate([[1.0], np.full(len(theta), s0)])
    p_star = np.tile(c_s, (n_t, 1))
    q_star = np.concatenate([c_s[None], np.tile(c_d, (len(theta), 1))])
    A0 = _rows_affine(cos, sin, scale, p_star, q_star)       # trial 0: the source as it is
    common = dict(similarity=similarity, max_distance=max_distance, pins=pin_pairs)
    A, score = _icp(A0, xs, ys, forward_map(0), back_map(0), n_coarse_iterations, tolerance, **common)
    keep = np.argsort(score, kind="stable")[:max(int(n_finalists), 1)]
    A, score = _icp(A[keep], xr, yr, forward_map(walk), back_map(walk), max_iterations, tolerance, **common)
    best = int(np.argmin(score))
    return _exact_stage(A[best], pts, o, dst_c, tree, similarity, n_exact_samples, n_exact_iterations,
                        tolerance, max_distance, pin_pairs, workers)


def _shifted_pins(pins, o):
    """Pin pairs ((P, 2), (P, 2)) moved by ``-o`` (the shifted frame), or None."""
    if pins is None or not len(pins[0]):
        return None
    return (np.asarray(pins[0], float).reshape(-1, 2) - o, np.asarray(pins[1], float).reshape(-1, 2) - o)


def _exact_stage(A, pts, o, dst_c, tree, similarity, n_samples, iterations, tolerance, max_distance,
                 pins, workers):
    """Stage 3 of :func:`prealignment`: ICP on exact pairs (tree queries) from one affine A (2, 3).

    Everything is in the frame shifted by ``o`` (the destination centroid:
    ``A``, ``dst_c``, ``pins``); ``pts`` and ``tree`` are not shifted.
    Returns the (2, 3) affine back in the original frame.
    """
    xe = pts[_strided(len(pts), n_samples)] - o
    ye = dst_c[_strided(len(dst_c), n_samples)]

    def forward_tree(X):
        d, nn = tree.query(X.reshape(-1, 2) + o, workers=workers)
        return d.reshape(X.shape[:2]), np.take(dst_c, nn, axis=0).reshape(X.shape)

    def back_tree(A, x, X, y):
        dd, nearest = cKDTree(X[0]).query(y, workers=workers)     # one trial
        return dd[None], x[nearest][None]

    A, _ = _icp(np.asarray(A, dtype=np.float64).reshape(1, 2, 3), xe, ye, forward_tree,
                back_tree if similarity else None, iterations, tolerance, similarity=similarity,
                max_distance=max_distance, pins=pins)
    A = A[0]
    # Back from the shifted frame: x -> L (x - o) + t + o.
    out = A.copy()
    out[:, 2] = A[:, 2] + o - A[:, :2] @ o
    return out


def auto_prealignment(points, destination, *, gain=AUTO_SCALE_GAIN, scale_tolerance=AUTO_SCALE_TOLERANCE,
                      n_check_samples=AUTO_CHECK_POINTS, max_distance=None, pins=None, workers=1, **options):
    """Rigid or similarity pre-alignment, whichever fits (beyond the paper, §8.2).

    A destination drawn at another size (a character walking away) is
    matched far better with the scale: on re-stroked fish scaled 0.6-1.6x
    the rigid pre-alignment ends, after the local phases, 1.1-2.8x farther
    than the similarity one.  On a destination of the same size the scale
    estimate only follows the drawing's bends and roughness (0.95 for a
    bent tail), and keeping it ends up to 1.5x farther than rigid.  So:

    1. the rigid pre-alignment (:func:`prealignment`, 'RIGID');
    2. the scale estimated from it: :data:`AUTO_PROBE_ITERATIONS` symmetric
       similarity ICP iterations on exact pairs, started from the rigid fit
       (the *probe*, itself a similarity candidate);
    3. only when that estimate is more than ``scale_tolerance`` (2.5%) away
       from 1, the whole similarity search (:func:`prealignment`,
       'SIMILARITY': a rigid fit in the wrong place or turned wrongly — the
       source laid into part of a larger destination — does not lead the
       probe to the right scale, but it does move it far from 1: at least
       5% on every scaled case measured, at most 3% on unscaled ones);
    4. the scale is kept only when the similarity candidate (the search's
       when it ran, else the probe) lowers the mean distance from
       ``n_check_samples`` evenly spread source points to their nearest
       destination points by at least ``gain`` (10%) relative to the rigid
       fit; else the rigid fit.  The distance is one-way, like
       :attr:`Registration.mean_distance`: shrinking the source lowers it a
       little by itself, which the margin absorbs.

    A destination at the same size then costs the rigid pre-alignment plus
    the probe and the comparison; a scaled one also the similarity search
    (``bench/bench_core.py`` prints both).

    Parameters
    ----------
    points : (N, 2) float64
        Current source points (N >= 1).
    destination : cKDTree or (M, 2) array_like
    gain : float
        Relative decrease of the mean distance the scale must bring.
    scale_tolerance : float
        Relative distance of the probe's scale to 1 under which the
        similarity search is skipped.
    n_check_samples : int
        Source samples of the comparison (exact tree queries).
    max_distance, pins, workers, **options
        As in :func:`prealignment`.

    Returns
    -------
    matrix : (2, 3) float64
        The affine kept, ``x -> L @ x + t``.
    mode : str
        'RIGID' or 'SIMILARITY'.
    distances : dict of str -> float
        The mean distance after the rigid fit and after the similarity
        candidate (the search's when it ran, else the probe's).
    """
    unknown = set(options) - _PREALIGN_OPTIONS
    if unknown:
        raise RegistrationError(f"unknown pre-alignment option(s): {', '.join(sorted(unknown))}")
    tree = _as_tree(destination)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    common = dict(max_distance=max_distance, pins=pins, workers=workers, **options)
    rigid = prealignment(pts, tree, "RIGID", **common)
    o = _centroid(tree.data)
    shifted = rigid.copy()
    shifted[:, 2] = rigid[:, 2] + rigid[:, :2] @ o - o
    probe = _exact_stage(shifted, pts, o, tree.data - o, tree, True, options.get("n_exact_samples", 128),
                         AUTO_PROBE_ITERATIONS, options.get("tolerance", 1e-3), max_distance,
                         _shifted_pins(pins, o), workers)
    similar = probe
    scale = np.sqrt(abs(np.linalg.det(probe[:, :2])))
    if not (abs(scale - 1.0) <= scale_tolerance):
        # the search, not the probe: the probe may have found a one-way
        # distance lower by shrinking into part of the destination
        similar = prealignment(pts, tree, "SIMILARITY", **common)
    x = pts[_strided(len(pts), n_check_samples)]
    X = np.matmul(_homogeneous(x), np.stack([rigid, similar]).transpose(0, 2, 1))     # (2, n, 2)
    d, _ = tree.query(X.reshape(-1, 2), workers=workers)
    d = d.reshape(2, -1)
    d_rigid, d_sim = (float(v) for v in _mean(d, None if max_distance is None
                                              else (d <= max_distance).astype(np.float64)))
    keep_scale = d_sim <= (1.0 - float(gain)) * d_rigid and d_sim < d_rigid   # (both 0: rigid)
    return (similar if keep_scale else rigid), ("SIMILARITY" if keep_scale else "RIGID"), \
        {"RIGID": d_rigid, "SIMILARITY": d_sim}


#: Keyword options of :func:`prealignment` that :func:`auto_prealignment` passes on.
_PREALIGN_OPTIONS = frozenset(("n_trials", "n_samples", "n_coarse_iterations", "n_refine_samples",
                               "max_iterations", "n_finalists", "n_exact_samples", "n_exact_iterations",
                               "grid_size", "walk", "tolerance"))


def _mean(d, w):
    """(T,) mean of d (T, n) over the pairs with w > 0 (all when w is None), inf if none."""
    if w is None:
        return d.mean(axis=1)
    sw = w.sum(axis=1)
    return np.where(sw > 0, np.sum(np.where(w > 0, d, 0.0), axis=1) / np.maximum(sw, 1e-300), np.inf)


def _fit_batched(P, Q, w, similarity):
    """(T, 2, 3) closed-form fits of P (T, n, 2) onto Q with weights w (T, n) or None (all 1)."""
    n_t = max(len(P) if np.ndim(P) == 3 else 1, len(Q) if np.ndim(Q) == 3 else 1)
    return _rows_affine(*_fit_from_sums(*_pair_sums(P, Q, w, n_t), similarity=similarity))


# ---------------------------------------------------------------------------
# Source decimation (optional speed-up)
# ---------------------------------------------------------------------------
def decimate_per_cell(cell, max_points, n_cells=None):
    """Indices of at most ``max_points`` source points per cell, evenly spread.

    Within each cell the points keep their order (stroke order) and every
    ``count / max_points``-th one is kept, so several strokes crossing a cell
    stay represented.  Returns sorted (n,) int64 indices.
    """
    cell = np.asarray(cell, dtype=np.int64).reshape(-1)
    k = int(max_points)
    if k < 1:
        raise RegistrationError("max_points_per_cell must be at least 1")
    if len(cell) == 0:
        return np.zeros(0, np.int64)
    n_cells = int(n_cells or cell.max() + 1)
    # stable sort by cell; numpy radix-sorts 16-bit keys (~10x faster than int64)
    key = cell.astype(np.uint16) if n_cells <= 1 << 16 else cell
    order = np.argsort(key, kind="stable")
    counts = np.bincount(cell, minlength=n_cells)
    starts = np.cumsum(counts) - counts
    sc = cell[order]
    rank = np.arange(len(cell)) - starts[sc]
    cnt = counts[sc]
    bin_now = rank * k // cnt
    bin_prev = (rank - 1) * k // cnt
    keep = (rank == 0) | (bin_now != bin_prev)
    return np.sort(order[keep])


# ---------------------------------------------------------------------------
# Entry points
# ---------------------------------------------------------------------------
def _finite_points(x, what):
    return finite_points(x, RegistrationError, what, hint="; fix or delete those strokes")


def register_arrays(cell_corners, rest_corners, cell, uv, destination_points, V_init=None,
                    n_regularize=N_REGULARIZE, prealign="NONE", pins=None, destination_tree=None, *,
                    n_push=N_PUSH, max_distance=None, pin_weight=PIN_WEIGHT,
                    max_points_per_cell=MAX_POINTS_PER_CELL,
                    workers=1, prealign_options=None, symmetric=False):
    """:func:`register` on plain arrays (the algorithm; no ``Lattice`` needed).

    Parameters
    ----------
    cell_corners : (C, 4) int64
        Corner indices of each cell, counter-clockwise c0..c3.
    rest_corners : (K, 2) float64
        Rest corners V0.
    cell : (N,) int64
        Rest-lattice cell of each source point.
    uv : (N, 2) float64
        Bilinear coordinates of each source point in its cell.
    destination_points : (M, 2) array_like or None
        ``None`` only when ``destination_tree`` is given.
    pins : Pins, optional
        Pins already embedded (cell, uv, targets).

    Other parameters are those of :func:`register`.
    """
    t_start = time.perf_counter()
    timings = {"prealign": 0.0, "push": 0.0, "regularize": 0.0, "tree": 0.0, "setup": 0.0}
    cell_corners = np.asarray(cell_corners, dtype=np.int64)
    V0 = _finite_points(rest_corners, "rest lattice corners")
    K = len(V0)
    if K == 0 or cell_corners.ndim != 2 or cell_corners.shape[1] != 4 or len(cell_corners) == 0:
        raise RegistrationError("the lattice has no cells; build the embedding's lattice first")
    if cell_corners.min() < 0 or cell_corners.max() >= K:
        raise RegistrationError("lattice cell corners index outside the corner array")
    cell = np.asarray(cell, dtype=np.int64).reshape(-1)
    uv = _finite_points(uv, "source bilinear coordinates")
    if len(cell) == 0:
        raise RegistrationError("the embedding has no stroke points to register; add strokes to it first")
    if len(uv) != len(cell):
        raise RegistrationError(f"{len(cell)} source cells but {len(uv)} bilinear coordinates")
    if cell.min() < 0 or cell.max() >= len(cell_corners):
        raise RegistrationError("a source point's cell is outside the lattice; re-embed the strokes")
    if prealign not in PREALIGN_MODES:
        raise RegistrationError(f"prealign must be one of {PREALIGN_MODES}, not {prealign!r}")
    if int(n_regularize) < 0 or int(n_push) < 0:
        raise RegistrationError("n_regularize and n_push must be 0 or more")
    if max_distance is not None and not (np.isfinite(max_distance) and max_distance > 0):
        raise RegistrationError("max_distance must be a positive distance (or None to keep every match)")
    if V_init is None:
        V = V0.copy()
    else:
        V = _finite_points(V_init, "starting lattice corners (V_init)")
        if V.shape != V0.shape:
            raise RegistrationError(
                f"V_init has shape {V.shape} but the lattice has {K} corners; "
                "pass the corners of this embedding's lattice (or None to start at rest)")
        V = V.copy()

    # Destination and its tree.
    if destination_tree is not None:
        if not isinstance(destination_tree, cKDTree) or destination_tree.m != 2:
            raise RegistrationError("destination_tree must be a 2D scipy.spatial.cKDTree")
        if destination_tree.n == 0:
            raise RegistrationError("the destination has no stroke points: select destination strokes")
        if not np.all(np.isfinite(destination_tree.data)):
            raise RegistrationError("destination points have NaN or infinite coordinates")
        n_given = None if destination_points is None else len(np.asarray(destination_points).reshape(-1, 2))
        if n_given is not None and n_given != destination_tree.n:
            raise RegistrationError("destination_tree was built on other points than destination_points")
        tree = destination_tree
    else:
        if destination_points is None:
            raise RegistrationError("give destination points (or a destination_tree)")
        dst = _finite_points(destination_points, "destination points")
        if len(dst) == 0:
            raise RegistrationError("the destination has no stroke points: select destination strokes")
        t0 = time.perf_counter()
        tree = destination_tree_for(dst)
        timings["tree"] = time.perf_counter() - t0

    # The source through the lattice (sparse bilinear operator), maybe decimated.
    t0 = time.perf_counter()
    if max_points_per_cell is None:
        cell_used, uv_used = cell, uv
    else:
        used = decimate_per_cell(cell, max_points_per_cell, len(cell_corners))
        cell_used, uv_used = cell[used], uv[used]
    B = bilinear_operator(cell_corners, cell_used, uv_used, K)

    if pins is not None:
        omega = pins.cell_weights(len(cell_corners), pin_weight)
    else:
        omega = None
    local = int(n_push) > 0
    average = _CornerAverage(cell_corners, K, omega) if local else None
    regularizer = Regularizer(V0, cell_corners, omega) if local and int(n_regularize) > 0 else None
    timings["setup"] = time.perf_counter() - t0

    matrix = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    mode, distances = prealign, {}
    positions = None
    if prealign != "NONE":
        # The global fit weighs every source point alike, so it samples all of
        # them, not the per-cell decimation of the push (which weighs cells
        # alike: a rigid fit of a bent drawing then lands ~10% farther).
        t0 = time.perf_counter()
        sub = _strided(len(cell), PREALIGN_POINTS)
        pre_points = bilinear_operator(cell_corners, cell[sub], uv[sub], K) @ V
        pin_pairs = None if pins is None else (pins.positions(V, cell_corners), pins.targets)
        if prealign == "AUTO":
            matrix, mode, distances = auto_prealignment(pre_points, tree, max_distance=max_distance,
                                                        pins=pin_pairs, workers=workers,
                                                        **(prealign_options or {}))
        else:
            matrix = prealignment(pre_points, tree, prealign, max_distance=max_distance, pins=pin_pairs,
                                  workers=workers, **(prealign_options or {}))
        V = V @ matrix[:, :2].T + matrix[:, 2]
        timings["prealign"] = time.perf_counter() - t0

    for _ in range(int(n_push)):
        t0 = time.perf_counter()
        if positions is None:
            positions = B @ V
        V = push(V, cell_corners, cell_used, positions, tree, max_distance=max_distance, pins=pins,
                 pin_weight=pin_weight, average=average, workers=workers, symmetric=symmetric)
        t1 = time.perf_counter()
        if regularizer is not None:
            V = regularizer(V, n_regularize)
        timings["push"] += t1 - t0
        timings["regularize"] += time.perf_counter() - t1
        positions = None

    timings["total"] = time.perf_counter() - t_start
    V_final = V

    def measure():
        B_all = B if max_points_per_cell is None else bilinear_operator(cell_corners, cell, uv, K)
        return mean_nearest_distance(B_all @ V_final, tree, workers=workers)

    def estimate(n_samples):
        if len(cell) <= n_samples:
            return None
        sub = _strided(len(cell), n_samples)
        return mean_nearest_distance(bilinear_operator(cell_corners, cell[sub], uv[sub], K) @ V_final, tree,
                                     workers=workers)

    return Registration(V=V, prealign_matrix=matrix, timings=timings, _measure=measure,
                        prealign_mode=mode, prealign_distances=distances, _estimate=estimate)


def register(lattice, source_points, destination_points, V_init=None, n_regularize=N_REGULARIZE,
             prealign="NONE", pins=None, destination_tree=None, *, n_push=N_PUSH, max_distance=None,
             pin_weight=PIN_WEIGHT, source_embedding=None, max_points_per_cell=MAX_POINTS_PER_CELL,
             workers=1, prealign_options=None, symmetric=False):
    """Register an embedding's strokes onto a destination drawing (§4.2, §6, Fig. 14).

    Parameters
    ----------
    lattice : Lattice
        The embedding's lattice; its rest corners ``lattice.corners`` (K, 2)
        are the source cells the regularize phase restores.
    source_points : (N, 2) array_like of float
        The embedding's stroke points in the rest lattice (densifying them,
        e.g. with ``Strokes.resampled_points``, is the caller's choice).
    destination_points : (M, 2) array_like of float
        Destination stroke points; pass densified strokes
        (``Strokes.resampled_points(spacing)``) so long segments count.
        May be ``None`` when ``destination_tree`` is given.
    V_init : (K, 2) array_like, optional
        Starting deformed lattice (plastic deformation, continuous
        registration); default the rest corners.  The source starts at its
        bilinear image in ``V_init``.
    n_regularize : int
        N_r, regularize repetitions (default 10; more is more rigid).
    prealign : {'NONE', 'RIGID', 'SIMILARITY', 'AUTO'}
        Global ICP alignment of the whole ``V_init`` before the local phases
        (see :func:`prealignment`); its affine is ``Registration.prealign_matrix``.
        'AUTO' computes both and keeps the scale only when it lowers the
        mean distance by 10% (:func:`auto_prealignment`); the mode applied
        is ``Registration.prealign_mode``.
    pins : tuple of ((P, 2), (P, 2)), optional
        ``(pin_points, pin_targets)``: rest-lattice positions and where they
        must end.  Honoured in the push with weight ``pin_weight`` (see
        :func:`push`) and in the global step.  Pins must lie in the lattice.
    destination_tree : cKDTree, optional
        A tree of the destination points to reuse (see
        :func:`destination_tree_for`); continuous registration re-uses one.
    n_push : int
        Push + regularize rounds, each with ``n_regularize`` repetitions;
        default :data:`N_PUSH` = 3 (beyond the paper, see the module
        docstring; 1 is the paper), 0 skips the local phases (global
        pre-alignment only).
    max_distance : float, optional
        Ignore correspondences farther than this (outliers); ``None`` keeps
        all as in the paper.  A few cell sizes is a good value.
    pin_weight : float
    source_embedding : LatticeEmbedding, optional
        ``lattice.embed(source_points)`` computed beforehand (skips embedding;
        ``source_points`` is then ignored and may be ``None``).  Points the
        lattice flags ``outside`` are used with their extrapolated (u, v).
    max_points_per_cell : int or None
        Push with at most this many evenly spread source points per cell
        (:func:`decimate_per_cell`); default :data:`MAX_POINTS_PER_CELL` =
        4, ``None`` uses every point as in the paper.  The pre-alignment
        samples every point either way, and ``mean_distance`` is measured on
        every point.
    workers : int
        Threads for the tree queries.  Default 1: on a 2-core machine
        ``workers=-1`` made an 11k-point query no faster and added thread
        start-up to small queries.
    prealign_options : dict, optional
        Extra keyword arguments of :func:`prealignment` (``n_trials``, ...).
    symmetric : bool
        Also pair every destination point with its nearest source point in
        each push (see :func:`push`); off by default.

    Returns
    -------
    Registration

    Raises
    ------
    RegistrationError
        Empty source or destination, NaN/inf coordinates, a ``V_init`` of the
        wrong shape, pins outside the lattice, bad options.

    Examples
    --------
    >>> from transient_embeddings.core.lattice import Lattice
    >>> from transient_embeddings.core.strokes import Strokes
    >>> strokes = Strokes.from_polylines([[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]])
    >>> h = 0.25
    >>> lattice = Lattice.from_strokes(strokes, h)
    >>> destination = strokes.with_points(strokes.points + [0.1, 0.05])   # the next key, moved
    >>> reg = register(lattice, strokes.points, destination.resampled_points(h / 2))
    >>> V_star = reg.V                       # (K, 2) registered corners
    >>> V_star.shape == lattice.corners.shape
    True
    """
    t_start = time.perf_counter()
    if source_embedding is None:
        src = _finite_points(source_points, "source points")
        if len(src) == 0:
            raise RegistrationError("the embedding has no stroke points to register; add strokes to it first")
        source_embedding = lattice.embed(src)
    pin_set = None
    if pins is not None:
        try:
            pin_points, pin_targets = pins
        except (TypeError, ValueError):
            raise RegistrationError("pins must be a pair (pin_points (P, 2), pin_targets (P, 2))") from None
        pin_points = _finite_points(pin_points, "pin points")
        pin_targets = _finite_points(pin_targets, "pin targets")
        if len(pin_points) != len(pin_targets):
            raise RegistrationError(f"{len(pin_points)} pin points but {len(pin_targets)} pin targets")
        if len(pin_points):
            emb = lattice.embed(pin_points)
            outside = getattr(emb, "outside", None)
            if outside is not None and np.any(outside):
                raise RegistrationError(
                    f"{int(np.count_nonzero(outside))} pin(s) lie outside the lattice; "
                    "move them onto the embedding or add cells under them")
            pin_set = Pins(np.asarray(emb.cell, np.int64), np.asarray(emb.uv, np.float64), pin_targets)
    t_embed = time.perf_counter() - t_start
    result = register_arrays(lattice.cell_corners, lattice.corners,
                             source_embedding.cell, source_embedding.uv, destination_points, V_init, n_regularize, prealign, pin_set, destination_tree,
                             n_push=n_push, max_distance=max_distance, pin_weight=pin_weight,
                             max_points_per_cell=max_points_per_cell, workers=workers,
                             prealign_options=prealign_options, symmetric=symmetric)
    result.timings["embed"] = t_embed
    result.timings["total"] = time.perf_counter() - t_start
    return result
