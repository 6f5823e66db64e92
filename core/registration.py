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
  starts are tried on a pixel map of the destination, the best and the
  least turned of those as good refined, the least turned of those as good
  finished on exact pairs — a symmetric drawing is never spun: see
  :func:`prealignment`, :func:`~.prealign.least_turn`); it samples every
  source point, not the push's decimation;
* ``prealign='AUTO'`` (what pose-to-pose uses) — rigid, with the uniform
  scale kept only when it lowers the mean distance by 10%
  (:func:`auto_prealignment`); the similarity search runs only when the
  scale estimated from the rigid fit is more than 2.5% away from 1, so a
  destination of the same size costs about what 'RIGID' does;
* ``keep_scale`` (default on) — the regularize phase restores rest cells
  of the pre-alignment's uniform scale, so a scaled destination keeps its
  scale instead of the rigidity pulling the cells back to their rest size
  (the benchmark's 1.6x scale: residual at the end key 3.78% -> 0.17% of
  the drawing's diagonal, ``docs/performance.md`` "Matching II-b");
* ``warp`` (default on, ``prealign='AUTO'`` only) — the paper's §8.2 "global
  non-rigid registration prior to our more local ARAP registration": when
  the pre-alignment leaves the source farther than :data:`WARP_REACH` (a
  quarter cell) from the destination, a global polynomial warp (an affine,
  then a quadratic, by symmetric ICP: :func:`warp_refinement`) follows it;
  it is kept when it lowers the symmetric distance by :data:`WARP_GAIN`
  (25%) and folds no cell, and the local phases then restore *its* cells
  (and run one round fewer, :data:`WARP_ROUNDS`).  The benchmark's bend and
  squash: residual 1.77% -> 0.17% and 4.12% -> 0.10%.  Not with pins (the
  warp does not weigh them) nor an explicit 'RIGID' / 'SIMILARITY' (the
  artist asked for that motion; gliding too);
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
(:func:`auto_prealignment`), then the global warp where it helps
(``warp``).

Performance: ``bench/bench_core.py`` times the Table 1 case (the numbers
and the command are in ``docs/performance.md``).  Choices behind them: the
destination tree is built unbalanced with loose nodes (twice as fast to
build, and its queries were faster, not slower); queries run on one thread
(with ``workers=-1`` an 11k query was no faster and small queries paid for
the thread start-up); a regularize repetition is two sparse products of one complex column
(:class:`Regularizer`); ``mean_distance`` (another full query) is computed
only when read; small (n, 2) reductions use column operations or matmuls
(numpy's ``x.mean(axis=0)`` on (n, 2) arrays is ~15x slower); adding an
offset to (n, 2) points is one complex addition (:func:`_complex_rows`,
``prealign._minus``: numpy's broadcast over rows of two is ~10x slower);
queries of points already near the destination (after a pre-alignment, the
report's estimate, the warp's trials) search within a bound first
(:func:`~.nearest.nearest`, the same pairs).  Every such fast path gives the
very values of the code it replaced (``tests/core/test_register_fast_paths.py``;
``bench/bench_engine.py --compare`` and ``bench/bench_register_parts.py``
check a whole registration).
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .bilinear import bilinear_matrix as bilinear_operator, bilinear_weights, csr_of_parts
from .errors import RegistrationError
from .nearest import as_tree, destination_tree_for, fit_from_sums, mean_nearest_distance, nearest  # noqa: F401
from .prealign import (PREALIGN_MODES, PREALIGN_POINTS, auto_prealignment, prealignment,  # noqa: F401
                       roughness, strided)
from .validate import finite_points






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



#: Default push + regularize rounds (beyond the paper, which runs one; see
#: the module docstring).
N_PUSH = 3

#: Default per-cell source decimation of the push (see :func:`decimate_per_cell`).
MAX_POINTS_PER_CELL = 4

#: Whether ``prealign='AUTO'`` tries the global warp (see :func:`register`).
USE_WARP = True
#: The global warp's ICP phases ``(degree, most iterations)``: an affine, then a
#: quadratic (see :func:`warp_refinement`).  Measured on the benchmark's
#: cases (``bench/bench_residual.py``): the quadratic alone lands squash at
#: 1.03% (the affine first: 0.10%); the affine alone leaves bend at 1.77%.
WARP = ((1, 8), (2, 12))
#: Source and destination samples of the warp's ICP (512: the same quality, ~2x the cost).
WARP_POINTS = 256
#: The warp's ICP stops when an iteration lowers the distance by less than this fraction.
WARP_STEP = 0.02
#: Over-relaxation of the warp's ICP steps (1: plain ICP; a step that does not
#: lower the distance is retried plain).  ICP creeps along a valley: 2 takes
#: the Table 1 case in 6 distance evaluations instead of 11, as close.
WARP_RELAX = 2.0
#: The global warp is tried only when the pre-alignment leaves the source
#: farther than this many cell sizes from the destination (its mean
#: distance): nearer, the local phases finish the match alone.  Measured:
#: turns 0.06, scale 0.09, topology 0.13, Table 1 0.34, bend 0.58, squash 0.83.
WARP_REACH = 0.25
#: The warp is kept only when it lowers the symmetric mean distance by this
#: fraction (measured: bend 0.82, squash 0.91, Table 1 0.55).
WARP_GAIN = 0.25
#: Push rounds a kept warp stands for (a push of the whole drawing at once;
#: the third local round after it changed no residual by 0.01%).
WARP_ROUNDS = 1

#: Keep the pre-alignment's uniform scale through the local phases (the
#: regularize phase restores rest cells of that scale; see :func:`register`).
KEEP_SCALE = True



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
    warped : bool
        True when the global polynomial warp (``warp``, :func:`warp_refinement`)
        was kept: the local phases then started from it and restored its cells.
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
    warped: bool = False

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
         pin_weight=PIN_WEIGHT, average=None, workers=1, symmetric=False, bound=None):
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
    bound : float, optional
        Where most nearest distances are expected to lie: the query searches
        within it first (:func:`~.nearest.nearest`; the same pairs either way).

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
    tree = as_tree(destination)
    if max_distance is None:
        dist, nn = nearest(tree, positions, bound, workers)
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
    # (the centroids as sums of the four corners, in complex views: mean(axis=1)
    # is ~10x slower, sums of (C, 2) slices ~2x)
    cz = _complex_rows(corners)[..., 0]                            # (C, 4)
    ref = (cz[:, 0] + cz[:, 1] + cz[:, 2] + cz[:, 3]).view(np.float64).reshape(-1, 2)
    ref *= 0.25
    o = np.take(ref, cells, axis=0)
    px, py = p[:, 0] - o[:, 0], p[:, 1] - o[:, 1]
    qx, qy = q[:, 0] - o[:, 0], q[:, 1] - o[:, 1]

    def total(x):
        return np.bincount(cells, weights=x if w is None else x * w, minlength=n_cells)

    sw = np.bincount(cells, weights=w, minlength=n_cells)
    sp_ = np.stack([total(px), total(py)], axis=1)
    sq = np.stack([total(qx), total(qy)], axis=1)
    cos, sin, _, p_star, q_star = fit_from_sums(
        sw, sp_, sq, total(px * qx + py * qy), total(px * qy - py * qx),
        total(px * px + py * py), total(qx * qx + qy * qy))
    # (C, 4) and (C, 1) complex views of the corners and offsets: the same
    # additions as on (x, y) pairs, without numpy's slow broadcast over pairs
    ref_z = _complex_rows(ref)
    local = _complex_rows(corners)[..., 0] - ref_z - _complex_rows(p_star)      # (C, 4)
    lx, ly = local.real, local.imag
    moved = np.empty_like(corners)
    moved[..., 0] = cos[:, None] * lx - sin[:, None] * ly
    moved[..., 1] = sin[:, None] * lx + cos[:, None] * ly
    moved_z = moved.view(np.complex128)[..., 0]                                  # shares moved
    moved_z += _complex_rows(q_star) + ref_z
    # Cells without any correspondence: the identity, i.e. their current corners.
    empty = sw <= 0
    if np.any(empty):
        moved[empty] = corners[empty]
    if average is None:
        omega = None if pins is None else pins.cell_weights(n_cells, pin_weight)
        average = _CornerAverage(cell_corners, len(V), omega)
    return average(moved)


def _complex_rows(x):
    """x (..., 2) float64 viewed as (..., 1) complex ``x + iy`` (a copy only if x is not contiguous).

    Adding or subtracting such views is the same two float operations per
    point as on the pairs, ~10x faster than numpy's broadcasts over pairs.
    """
    return np.ascontiguousarray(x, dtype=np.float64).view(np.complex128)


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
        rest = np.take(V0, cc, axis=0)
        # the centres, and rest - centre[:, None, :] (C, 4, 2), as complex views (see _complex_rows)
        rz4 = _complex_rows(rest)[..., 0]
        centre = (rz4[:, 0] + rz4[:, 1] + rz4[:, 2] + rz4[:, 3]).view(np.float64)
        centre *= 0.25
        r = (rz4 - centre.view(np.complex128)[:, None]).view(np.float64).reshape(rest.shape)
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
        self._M = csr_of_parts(values, indices, indptr, (2 * n_cells, k))
        # The average is the transpose pattern, weighted omega_c / den_j.
        self._A = csr_of_parts(np.concatenate([wa * rz, wa + 0j]), indices, indptr,
                               (2 * n_cells, k)).T.tocsr()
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
            if has.all():                 # the common case: the same quotients, fewer calls
                np.divide(ab, r, out=rhs[:c])
            else:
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
    cnt = counts[sc].astype(np.float64)
    # bin rank * k // cnt, in floats (exact: the quotient is below k, and when
    # it is not a whole number it is at least 1 / cnt below the next one, far
    # more than its rounding; numpy's integer division is ~3x slower)
    step = rank * float(k)
    bin_now = np.floor(step / cnt)
    step -= k
    bin_prev = np.floor(step / cnt)
    keep = (rank == 0) | (bin_now != bin_prev)
    mask = np.zeros(len(cell), bool)      # the kept indices in increasing order (np.sort's)
    mask[order[keep]] = True
    return np.flatnonzero(mask)


# ---------------------------------------------------------------------------
# Entry points
# ---------------------------------------------------------------------------
def _monomials(x, degree):
    """(N, M) the monomials of (x, y) up to ``degree`` (1, x, y, x², xy, y², ...)."""
    cols = [np.ones(len(x))]
    for d in range(1, int(degree) + 1):
        for k in range(d + 1):
            cols.append(x[:, 0] ** (d - k) * x[:, 1] ** k)
    return np.stack(cols, axis=1)


class PolynomialWarp:
    """A global polynomial warp ``x -> sum_m c_m phi_m((x - o) / r)`` (degree 1: an affine)."""

    def __init__(self, degree, origin, radius, coefficients):
        self.degree, self.origin, self.radius, self.coefficients = int(degree), origin, float(radius), coefficients

    def __call__(self, x):
        return _monomials((np.asarray(x, np.float64) - self.origin) / self.radius, self.degree) @ self.coefficients


def warp_refinement(points, tree, degrees=WARP, n_samples=None, workers=1):
    """A global polynomial ICP from where the pre-alignment left the source (beyond the paper, §8.2).

    Both ways: every sampled source point is paired with its nearest
    destination point and every sampled destination point with its nearest
    source point (a one-way fit shrinks onto the destination), and the
    least-squares polynomial warp of the pairs is taken, phase by phase (an
    affine first, so a large stretch is caught before the quadratic terms
    bend anything); a phase stops early when an iteration lowers the
    distance by less than :data:`WARP_STEP`.  Each step is over-relaxed by
    :data:`WARP_RELAX` and retried plain when that does not lower the
    distance.  Cost: ~0.4 ms an iteration at 256 samples (two tree queries
    and a tree of the moved samples).

    Parameters
    ----------
    points : (N, 2) float64
        Source points after the pre-alignment.
    tree : cKDTree
        The destination.
    degrees : sequence of (int, int)
        Phases ``(degree, most iterations)`` (1: affine, 2: quadratic), each
        iterated until it lowers the distance by less than :data:`WARP_STEP`.

    Returns
    -------
    (PolynomialWarp, float, float)
        The warp to apply after the pre-alignment, and the symmetric mean
        distance (mean of both directed means) of the samples before and
        after it.
    """
    n_samples = WARP_POINTS if n_samples is None else n_samples
    x = points[strided(len(points), n_samples)]
    y = tree.data[strided(tree.n, n_samples)]
    o = x.mean(axis=0)
    xo = _complex_rows(x) - complex(o[0], o[1])          # x - o, as complex views
    xo = xo.view(np.float64)
    r = float(np.sqrt(np.mean(np.sum(xo ** 2, axis=1)))) or 1.0
    top = max(d for d, _ in degrees)
    X = _monomials(xo / r, top)
    coef = np.zeros((X.shape[1], 2))
    coef[0] = o
    coef[1, 0] = coef[2, 1] = r
    warp = PolynomialWarp(top, o, r, coef)

    def cost(warp, pairs=None):
        xa = X @ warp.coefficients          # warp(x): the samples' monomials are X
        b1 = b2 = None
        if pairs is not None:
            # the last pairs bound the nearest distances: each sample's old
            # partner is as far as that at most (the searches prune from it)
            b1, b2 = _farthest(xa, pairs[0]), _farthest(y, xa.take(pairs[1], axis=0))
        d1, i1 = nearest(tree, xa, b1, workers)
        d2, i2 = nearest(cKDTree(xa, balanced_tree=False, compact_nodes=False), y, b2, workers)
        # the means (np.mean's values without its wrappers)
        return 0.5 * (np.add.reduce(d1) / len(d1) + np.add.reduce(d2) / len(d2)), i1, i2
    before, i1, i2 = cost(warp)
    after = before
    XtX = X.T @ X
    dst = tree.data
    for degree, n_iterations in degrees:
        m = (int(degree) + 1) * (int(degree) + 2) // 2
        Xm, eye = X[:, :m], np.eye(m)
        XmT = Xm.T
        for _ in range(int(n_iterations)):
            # normal equations of the pairs both ways (m x m, m <= 6; lstsq's SVD costs ~50x more)
            Xb = Xm.take(i2, axis=0)
            lhs = XtX[:m, :m] + Xb.T @ Xb
            lhs += 1e-9 * lhs.trace() * eye
            q1 = dst.take(i1, axis=0)
            rhs = XmT @ q1 + Xb.T @ y
            new = np.zeros_like(coef)
            new[:m] = np.linalg.solve(lhs, rhs)
            # over-relaxed step (ICP creeps along a valley: the steps keep their direction)
            trial = PolynomialWarp(top, o, r, warp.coefficients + WARP_RELAX * (new - warp.coefficients))
            c, j1, j2 = cost(trial, (q1, i2))
            if WARP_RELAX != 1.0 and c >= after:
                trial = PolynomialWarp(top, o, r, new)
                c, j1, j2 = cost(trial, (q1, i2))
            if c < after:
                warp, i1, i2 = trial, j1, j2
            step = c < after * (1.0 - WARP_STEP)
            after = min(after, c)
            if not step:
                break
    return warp, before, after


def _farthest(a, b):
    """A little more than the largest distance between paired points a, b (n, 2)
    (a search bound: see :func:`~.nearest.nearest`)."""
    D = a - b
    D *= D
    return float(np.sqrt(np.max(D[:, 0] + D[:, 1]))) * (1.0 + 1e-9) + 1e-300


def _cell_size(V0, cell_corners):
    """The side of a rest cell (the lattice is square)."""
    return float(np.hypot(*(V0[cell_corners[0, 1]] - V0[cell_corners[0, 0]])))


def _cell_areas(V, cell_corners):
    """(C,) signed areas of the cells of corners V (shoelace over c0..c3)."""
    q = np.take(V, cell_corners, axis=0)
    x, y = q[..., 0], q[..., 1]
    nxt = np.take(V, cell_corners[:, _NEXT_CORNER], axis=0)      # np.roll(q, -1, axis=1), ~5x cheaper
    return 0.5 * np.sum(x * nxt[..., 1] - nxt[..., 0] * y, axis=1)


#: Each cell corner's successor, counter-clockwise (c0 -> c1 -> c2 -> c3 -> c0).
_NEXT_CORNER = np.array([1, 2, 3, 0])


def prealign_scale(matrix):
    """The uniform scale of a pre-alignment affine (2, 3): ``sqrt(|det L|)`` (1 for a rigid one)."""
    L = np.asarray(matrix, np.float64)[:, :2]
    return float(np.sqrt(abs(L[0, 0] * L[1, 1] - L[0, 1] * L[1, 0])))


def _finite_points(x, what):
    return finite_points(x, RegistrationError, what, hint="; fix or delete those strokes")


def register_arrays(cell_corners, rest_corners, cell, uv, destination_points, V_init=None,
                    n_regularize=N_REGULARIZE, prealign="NONE", pins=None, destination_tree=None, *,
                    n_push=N_PUSH, max_distance=None, pin_weight=PIN_WEIGHT,
                    max_points_per_cell=MAX_POINTS_PER_CELL,
                    workers=1, prealign_options=None, symmetric=False, noise=0.0, keep_scale=None, warp=None):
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
    keep_scale = KEEP_SCALE if keep_scale is None else bool(keep_scale)
    warp = USE_WARP if warp is None else bool(warp)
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
    timings["setup"] = time.perf_counter() - t0

    matrix = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    mode, distances = prealign, {}
    positions = None
    B_pre = None
    # Registered points lie near the destination: their queries search within
    # half a cell first (the same pairs, cheaper; see nearest.nearest).  Before
    # the local phases only after a global pre-alignment.
    near = 0.5 * _cell_size(V0, cell_corners)
    if prealign != "NONE":
        # The global fit weighs every source point alike, so it samples all of
        # them, not the per-cell decimation of the push (which weighs cells
        # alike: a rigid fit of a bent drawing then lands ~10% farther).
        t0 = time.perf_counter()
        sub = strided(len(cell), PREALIGN_POINTS)
        B_pre = bilinear_operator(cell_corners, cell[sub], uv[sub], K)
        pre_points = B_pre @ V
        pin_pairs = None if pins is None else (pins.positions(V, cell_corners), pins.targets)
        options = {"noise": noise, **(prealign_options or {})}
        if prealign == "AUTO":
            matrix, mode, distances = auto_prealignment(pre_points, tree, max_distance=max_distance,
                                                        pins=pin_pairs, workers=workers, **options)
        else:
            matrix = prealignment(pre_points, tree, prealign, max_distance=max_distance, pins=pin_pairs,
                                  workers=workers, **options)
        V = V @ matrix[:, :2].T + matrix[:, 2]
        timings["prealign"] = time.perf_counter() - t0

    # The regularize phase restores the rest cells, scaled by the pre-alignment's
    # uniform scale with keep_scale (a scaled destination keeps its scale), or
    # the cells as the global warp left them.
    rest = V0 * prealign_scale(matrix) if keep_scale and mode == "SIMILARITY" else V0
    warped = False
    if (warp and prealign == "AUTO" and pins is None and local
            and distances.get(mode, np.inf) > WARP_REACH * _cell_size(V0, cell_corners)):
        t0 = time.perf_counter()
        f, before, after = warp_refinement(pre_points @ matrix[:, :2].T + matrix[:, 2], tree, WARP,
                                           workers=workers)
        if after < (1.0 - WARP_GAIN) * before:
            W = f(V)
            if np.all(_cell_areas(W, cell_corners) * np.sign(_cell_areas(V, cell_corners)) > 0):
                V, warped = W, True
                rest = W if keep_scale else V0
        timings["prealign"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    regularizer = (Regularizer(rest, cell_corners, omega)
                   if local and int(n_regularize) > 0 else None)
    timings["setup"] += time.perf_counter() - t0

    rounds = int(n_push) - WARP_ROUNDS if warped and int(n_push) > WARP_ROUNDS else int(n_push)
    for _ in range(rounds):
        t0 = time.perf_counter()
        if positions is None:
            positions = B @ V
        V = push(V, cell_corners, cell_used, positions, tree, max_distance=max_distance, pins=pins,
                 pin_weight=pin_weight, average=average, workers=workers, symmetric=symmetric,
                 bound=None if prealign == "NONE" else near)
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
        return mean_nearest_distance(B_all @ V_final, tree, workers=workers, bound=near)

    def estimate(n_samples):
        if len(cell) <= n_samples:
            return None
        if B_pre is not None and n_samples == PREALIGN_POINTS:
            B_sub = B_pre          # the pre-alignment's samples: the same evenly spread points
        else:
            sub = strided(len(cell), n_samples)
            B_sub = bilinear_operator(cell_corners, cell[sub], uv[sub], K)
        return mean_nearest_distance(B_sub @ V_final, tree, workers=workers, bound=near)

    return Registration(V=V, prealign_matrix=matrix, timings=timings, _measure=measure,
                        prealign_mode=mode, prealign_distances=distances, _estimate=estimate, warped=warped)


def register(lattice, source_points, destination_points, V_init=None, n_regularize=N_REGULARIZE,
             prealign="NONE", pins=None, destination_tree=None, *, n_push=N_PUSH, max_distance=None,
             pin_weight=PIN_WEIGHT, source_embedding=None, max_points_per_cell=MAX_POINTS_PER_CELL,
             workers=1, prealign_options=None, symmetric=False, noise=0.0, keep_scale=None, warp=None):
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
    keep_scale : bool or None
        The regularize phase restores rest cells scaled by the
        pre-alignment's uniform scale (:func:`prealign_scale`); ``None``
        (the default) is :data:`KEEP_SCALE` (True); after a kept warp, the
        cells as the warp left them.  False restores the rest cells
        themselves (the rigidity then pulls a scaled or warped drawing back
        toward its own shape).
    warp : bool or None
        ``prealign='AUTO'`` only, without pins: the global polynomial warp
        after the pre-alignment (see the module docstring and
        :func:`warp_refinement`); ``None`` (the default) is :data:`USE_WARP` (True).
        ``Registration.warped`` says whether it was kept.
    noise : float
        The drawings' own noise (:func:`~.prealign.roughness`): pre-alignment
        candidates whose mean distances differ by less are equally good, and
        the smallest turn among them wins, then the scale nearest 1 (SPEC
        F4: never spin a symmetric drawing).  0 (the default here) keeps the
        lowest mean distance; pose-to-pose passes the drawings' roughness (a
        callable, evaluated only when a candidate turns less than the best).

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
                             prealign_options=prealign_options, symmetric=symmetric, noise=noise,
                             keep_scale=keep_scale, warp=warp)
    result.timings["embed"] = t_embed
    result.timings["total"] = time.perf_counter() - t_start
    return result


#: Registrations a glide runs when a warp step is confirmed (:meth:`Glide.settle`),
#: each from the last one's result: on the test ball the second round lowers the
#: mean distance ~18% (0.0214 -> 0.0175; Register from the same start: 0.0203),
#: a third ~3% more.  A mouse move runs one.
GLIDE_SETTLE = 2

#: The glide's pre-alignment: a rigid ICP from where the warp left the lattice
#: only (no trial rotations: the artist's placement is the start, not a guess;
#: so no turn to choose, and the refinement keeps the 10 iterations a mouse
#: move affords).
GLIDE_PREALIGN_OPTIONS = {"n_trials": 0, "n_finalists": 1, "max_iterations": 10}


class Glide:
    """Registration prepared once, re-run from a lattice being warped (§4.2, §6).

    The gliding warp (SPEC F3/F4): after every step of the interactive warp
    the registration runs again from the current lattice — the paper's
    plastic deformation, "the registration starts from the deformed
    lattice" — so the carried strokes glide onto the next key drawing while
    the artist drags.  What does not change between steps is done here once:
    the source points' embedding in the rest lattice, the destination tree
    and the pins' embedding; each call is :func:`register_arrays` from
    ``V_init`` with a rigid ICP pre-alignment started only where the warp
    left the lattice (:data:`GLIDE_PREALIGN_OPTIONS`: no trial rotations,
    the artist's placement is the start; without it a local-only glide ends
    ~1.8x farther from a turned destination than Register does, with it
    the same).

    Parameters
    ----------
    lattice : Lattice
    source_points : (N, 2) array_like of float
        The embedding's stroke points in the rest lattice.
    destination_points : (M, 2) array_like of float
        The next key drawing, densified.
    pins : tuple of ((P, 2), (P, 2)), optional
        ``(rest points, targets)`` as in :func:`register`.
    n_regularize, n_push, max_points_per_cell
        As in :func:`register`.
    prealign : {'RIGID', 'NONE', 'SIMILARITY'}
    prealign_options : dict, optional
        Of :func:`prealignment`; default :data:`GLIDE_PREALIGN_OPTIONS`.

    Raises
    ------
    RegistrationError
        As :func:`register` (empty or non-finite input, pins outside the lattice).

    Examples
    --------
    >>> from transient_embeddings.core.lattice import Lattice
    >>> from transient_embeddings.core.strokes import Strokes
    >>> strokes = Strokes.from_polylines([[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]])
    >>> lattice = Lattice.from_strokes(strokes, 0.25)
    >>> glide = Glide(lattice, strokes.resampled_points(0.125), strokes.resampled_points(0.125) + 0.05)
    >>> V = glide(lattice.corners + 0.04).V   # one step from where the warp left the lattice
    >>> bool(np.abs(V - (lattice.corners + 0.05)).max() < 0.01)
    True
    """

    def __init__(self, lattice, source_points, destination_points, pins=None, n_regularize=N_REGULARIZE,
                 n_push=N_PUSH, max_points_per_cell=MAX_POINTS_PER_CELL, prealign="RIGID",
                 prealign_options=None):
        src = _finite_points(source_points, "source points")
        if len(src) == 0:
            raise RegistrationError("the embedding has no stroke points to register; add strokes to it first")
        dst = _finite_points(destination_points, "destination points")
        if len(dst) == 0:
            raise RegistrationError("the destination has no stroke points: select destination strokes")
        self.lattice = lattice
        self.source = lattice.embed(src)
        self.destination = dst
        self.tree = destination_tree_for(dst)
        self.pins = None
        if pins is not None:
            points, targets = (_finite_points(p, w) for p, w in zip(pins, ("pin points", "pin targets")))
            if len(points) != len(targets):
                raise RegistrationError(f"{len(points)} pin points but {len(targets)} pin targets")
            if len(points):
                emb = lattice.embed(points)
                if np.any(emb.outside):
                    raise RegistrationError(
                        f"{int(np.count_nonzero(emb.outside))} pin(s) lie outside the lattice; "
                        "move them onto the embedding or add cells under them")
                self.pins = Pins(np.asarray(emb.cell, np.int64), np.asarray(emb.uv, np.float64),
                                 np.array(targets))
        if prealign not in PREALIGN_MODES or prealign == "AUTO":
            raise RegistrationError(f"a glide's prealign must be 'NONE', 'RIGID' or 'SIMILARITY', not {prealign!r}")
        if int(n_regularize) < 0 or int(n_push) < 0:
            raise RegistrationError("n_regularize and n_push must be 0 or more")
        self.n_regularize, self.n_push = int(n_regularize), int(n_push)
        self.prealign = prealign
        self.prealign_options = dict(GLIDE_PREALIGN_OPTIONS if prealign_options is None else prealign_options)
        # what register_arrays sets up per call, once (it depends on no lattice position)
        cc, K = lattice.cell_corners, lattice.n_corners
        cell, uv = np.asarray(self.source.cell, np.int64), np.asarray(self.source.uv, np.float64)
        if max_points_per_cell is not None:
            used = decimate_per_cell(cell, max_points_per_cell, len(cc))
            cell, uv = cell[used], uv[used]
        self._cell = cell
        self._B = bilinear_operator(cc, cell, uv, K)
        sub = strided(len(self.source.cell), PREALIGN_POINTS)
        self._B_pre = bilinear_operator(cc, np.asarray(self.source.cell, np.int64)[sub],
                                        np.asarray(self.source.uv, np.float64)[sub], K)
        omega = None if self.pins is None else self.pins.cell_weights(len(cc))
        self._average = _CornerAverage(cc, K, omega)
        self._omega = omega
        self._regularizer = Regularizer(lattice.corners, cc, omega) if self.n_regularize > 0 else None

    def __call__(self, V_init):
        """The registered corners from ``V_init`` (K, 2), as a :class:`Registration`.

        The same result as :func:`register_arrays` with these inputs, its
        per-call set-up done once in the constructor.
        """
        t_start = time.perf_counter()
        cc = self.lattice.cell_corners
        V = _finite_points(V_init, "starting lattice corners (V_init)")
        if V.shape != self.lattice.corners.shape:
            raise RegistrationError(f"V_init has shape {V.shape} but the lattice has "
                                    f"{self.lattice.n_corners} corners")
        matrix = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        if self.prealign != "NONE":
            pin_pairs = None if self.pins is None else (self.pins.positions(V, cc), self.pins.targets)
            matrix = prealignment(self._B_pre @ V, self.tree, self.prealign, pins=pin_pairs,
                                  **self.prealign_options)
            V = V @ matrix[:, :2].T + matrix[:, 2]
        regularizer = self._regularizer
        if regularizer is not None and self.prealign == "SIMILARITY" and KEEP_SCALE:
            # as register_arrays: the local phases keep the pre-alignment's scale
            regularizer = Regularizer(self.lattice.corners * prealign_scale(matrix), cc, self._omega)
        for _ in range(self.n_push):
            V = push(V, cc, self._cell, self._B @ V, self.tree, pins=self.pins, average=self._average)
            if regularizer is not None:
                V = regularizer(V, self.n_regularize)
        V_final = V
        lattice, source, tree = self.lattice, self.source, self.tree

        def measure():
            B_all = bilinear_operator(cc, source.cell, source.uv, lattice.n_corners)
            return mean_nearest_distance(B_all @ V_final, tree)

        return Registration(V=V, prealign_matrix=matrix, timings={"total": time.perf_counter() - t_start},
                            _measure=measure, prealign_mode=self.prealign)

    def settle(self, V_init, rounds=GLIDE_SETTLE):
        """(K, 2) corners after ``rounds`` registrations, each from the last one's result
        (what a confirmed warp step stores)."""
        V = V_init
        for _ in range(int(rounds)):
            V = self(V).V
        return V
