# SPDX-License-Identifier: GPL-3.0-or-later
"""Global pre-alignment of a registration (beyond the paper, §8.2).

Before the local push/regularize registration (:mod:`.registration`), the
source can be aligned with the destination as a whole: rigidly (trial
rotations, ICP on samples through a destination distance map, then exact
pairs), with a uniform scale (``'SIMILARITY'``), or ``'AUTO'`` — rigid,
keeping a scale only when it lowers the mean distance by
:data:`AUTO_SCALE_GAIN` or more (:func:`auto_prealignment`).

Defaults never spin a drawing (SPEC F4): a symmetric drawing (an egg, a
ball, a capsule, the letters O, H, S) fits its moved copy about as well
turned by its symmetry, so the candidate with the lowest cost is a coin
toss between the turn the artist drew and a spin.  Costs are therefore
compared only up to the drawings' own noise (:func:`roughness`: two
candidates whose mean distances differ by less than half of it,
:data:`TIE_FRACTION`, are equally good), and among the candidates as good
as the best the smallest turn wins, then the scale nearest 1
(:func:`least_turn`).
"""

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from .errors import RegistrationError
from .nearest import DEGENERATE, as_tree, fit_from_sums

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

#: Trial rotations of the global pre-alignment (every 30°).
PREALIGN_TRIALS = 12

#: Source points (evenly spread) handed to the global pre-alignment, which
#: samples at most a few hundred of them.
PREALIGN_POINTS = 2048

#: Fits whose turns differ by less than this (radians) turn alike for
#: :func:`least_turn` (one fit reached from two trials); the scale nearest
#: 1, then the score, decides among them.
TURN_TIE = np.radians(5.0)

#: Candidates whose mean distances differ by less than this fraction of the
#: drawings' roughness (:func:`roughness`) are equally good.  Measured on
#: rough ellipses, capsules, rounded rectangles, circles, O, H and S moved
#: and turned (``tests/core/test_no_spin.py``), fully converged fits a
#: symmetry apart differ by at most 0.21 of the roughness, while the
#: half-turned egg costs at least 2.5 times it more and the F 7 times; half
#: leaves a margin both ways, and keeps out trials still sliding towards a
#: fit (ICP converges slowly along a round shape: such a trial turns less
#: than the fit and may score within the whole roughness of it).
TIE_FRACTION = 0.5

#: Candidates of one turn whose scales differ by less than this (relative)
#: have the same scale for :func:`least_turn`; the lower score decides.
SCALE_TIE = 0.01

#: :func:`roughness` measures at most this many evenly spread points ...
ROUGHNESS_SAMPLES = 256
#: ... against at most this many (evenly spread) points of the drawing ...
ROUGHNESS_POINTS = 1024
#: ... looking for another stroke among this many nearest points.
ROUGHNESS_NEIGHBOURS = 8
#: A point whose nearest point of another stroke is farther than this
#: fraction of the drawing's diagonal lies on a line drawn once: no
#: roughness there.
ROUGHNESS_REACH = 0.05


# ---------------------------------------------------------------------------
# Global pre-alignment (beyond the paper, §8.2)
# ---------------------------------------------------------------------------
def roughness(points, stroke_index):
    """A drawing's roughness, from its own strokes (the noise of its costs; SPEC F4).

    A rough drawing goes over each line with several jittery strokes, so the
    distance from a point to the nearest point of *another* stroke is the
    spread of the strokes about the line — what two drawings of the same
    shape differ by however well they are aligned.  Returns the median of
    that distance over :data:`ROUGHNESS_SAMPLES` evenly spread points,
    counting 0 where no other stroke comes within :data:`ROUGHNESS_REACH` of
    the drawing's diagonal (a line drawn once), and at least half the
    median spacing of consecutive points of a stroke (the resolution of
    any distance measured on the drawing, clean or rough).

    Cheap on large drawings (~1 ms for the Table 1 drawing): the other
    stroke is found among the :data:`ROUGHNESS_NEIGHBOURS` nearest of
    :data:`ROUGHNESS_POINTS` evenly spread points, then its nearest point
    by walking along it (the points between two spread ones).

    Parameters
    ----------
    points : (N, 2) float64
    stroke_index : (N,) int64
        Stroke of each point (``Strokes.stroke_index``), non-decreasing.

    Returns
    -------
    float
        A distance in the drawing's units (0 for fewer than two points).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    sid = np.asarray(stroke_index, dtype=np.int64).reshape(-1)
    n = len(pts)
    if n < 2:
        return 0.0
    sub = strided(n, ROUGHNESS_POINTS)
    q = sub[strided(len(sub), ROUGHNESS_SAMPLES)]
    # the spacing at the sampled points (column operations: (n, 2) reductions are slow)
    nxt = np.minimum(q + 1, n - 1)
    along = (sid[nxt] == sid[q]) & (nxt != q)
    steps = np.hypot(pts[nxt, 0] - pts[q, 0], pts[nxt, 1] - pts[q, 1])[along]
    floor = 0.5 * float(np.median(steps)) if len(steps) else 0.0
    k = min(ROUGHNESS_NEIGHBOURS, len(sub))
    d, nn = cKDTree(pts[sub], balanced_tree=False, compact_nodes=False).query(pts[q], k=k)
    nn = sub[nn.reshape(len(q), k)]
    other = sid[nn] != sid[q][:, None]
    found = other.any(axis=1)
    hit = nn[np.arange(len(q)), np.argmax(other, axis=1)]          # a point of another stroke
    # its stroke's points about it (the spread points are ~n / len(sub) apart)
    walk = int(np.ceil(n / len(sub)))
    cand = np.clip(hit[:, None] + np.arange(-walk, walk + 1), 0, n - 1)
    gap = np.hypot(pts[cand, 0] - pts[q, 0, None], pts[cand, 1] - pts[q, 1, None])
    gap = np.where(sid[cand] == sid[hit][:, None], gap, np.inf).min(axis=1)
    x, y = pts[:, 0], pts[:, 1]
    reach = ROUGHNESS_REACH * float(np.hypot(x.max() - x.min(), y.max() - y.min()))
    gap = np.where(found & (gap <= reach), gap, 0.0)
    return max(float(np.median(gap)), floor)


def least_turn(A, score, tie):
    """Index of the candidate affine a pre-alignment keeps (SPEC F4: never spin).

    Among the candidates ``A`` (T, 2, 3) whose score (T,) is within
    ``tie`` of the best — equally good, up to the drawings' own noise —
    the smallest turn wins; fits turning within :data:`TURN_TIE` of it turn
    alike, and among them the scale nearest 1 wins (scales within
    :data:`SCALE_TIE` alike), then the lowest score.  ``tie = 0`` keeps
    the lowest score.  ``tie`` may be a callable giving it, called only
    when a candidate turns less than the best (or scales nearer 1): the
    drawings' noise then costs nothing when the best fit is also the least
    turned one.  The candidates must have converged (ICP slides
    slowly along a round shape: a trial still on its way to the best fit
    turns less than it and may score within the noise).
    """
    score = np.asarray(score, dtype=np.float64)
    best = int(np.argmin(score))
    if not np.isfinite(score[best]):
        return best
    turn = np.abs(np.arctan2(A[:, 1, 0], A[:, 0, 0]))
    off = 0.5 * np.abs(np.log(np.maximum(np.abs(A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]), 1e-300)))
    alike = turn <= turn[best] + TURN_TIE
    if not np.any((turn < turn[best] - TURN_TIE) | (alike & (off < off[best] - SCALE_TIE))):
        return best                         # no candidate turns less or scales nearer 1
    tie = tie() if callable(tie) else tie
    if not tie > 0:
        return best
    near = score <= score[best] + tie
    near &= turn <= np.min(turn[near]) + TURN_TIE
    near &= off <= np.min(off[near]) + SCALE_TIE
    return int(np.flatnonzero(near)[np.argmin(score[near])])


class _Once:
    """A noise (float, or a callable giving it) evaluated at most once; never negative."""

    def __init__(self, noise):
        self._noise, self._value = noise, None

    def __call__(self):
        if self._value is None:
            self._value = max(float(self._noise() if callable(self._noise) else self._noise), 0.0)
        return self._value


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


def strided(n, k):
    """At most k indices spread evenly over range(n), increasing, first and last included."""
    n, k = int(n), max(int(k), 1)
    if n <= k:
        return np.arange(n)
    if k == 1:
        return np.zeros(1, np.int64)
    # round(i (n - 1) / (k - 1)) in integers; the step exceeds 1, so no repeats.
    return (np.arange(k, dtype=np.int64) * (2 * (n - 1)) + (k - 1)) // (2 * (k - 1))


def _plus(x, o):
    """``x + o`` for points x (n, 2) and an offset o (2,), the same values.

    As one addition of complex numbers (x's rows viewed as x + iy: the
    same two float additions per row); numpy's broadcast over rows of two
    is ~10x slower (its inner loop runs over two numbers).  ``x`` is copied
    first only when it is not C-contiguous float64.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    return (x.view(np.complex128) + complex(o[0], o[1])).view(np.float64)


def _minus(x, o):
    """``x - o`` for points x (n, 2) and an offset o (2,), the same values (see :func:`_plus`)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    return (x.view(np.complex128) - complex(o[0], o[1])).view(np.float64)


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
        self._row = np.array([float(self.size), 1.0])
        owner = np.full(self.size * self.size, -1, np.int64)
        owner[self._pixels(points)] = np.arange(len(points))
        empty = (owner < 0).reshape(self.size, self.size)
        ind = distance_transform_edt(empty, return_distances=False, return_indices=True)
        self.nearest = owner[(ind[0] * self.size + ind[1]).ravel()]

    def _pixels(self, q):
        g = _minus(q, self.lo)
        g *= self.inv
        np.floor(g, out=g)
        np.maximum(g, 0, out=g)              # np.clip's values, without its wrappers
        np.minimum(g, self.size - 1, out=g)
        return np.matmul(g, self._row).astype(np.intp)

    def __call__(self, q, walk=0):
        """(n,) int64 index of (about) the nearest point of each of ``q`` (n, 2).

        ``walk > 0`` also tries the ``walk`` points before and after the one
        found, in the points' order, and keeps the nearest: for stroke
        points these are the neighbours along the stroke, which removes most
        of the pixel error (never worse; ~2x the cost of a plain lookup).
        """
        idx = self.nearest.take(self._pixels(q))
        if walk > 0:
            # candidates (k, n), one row per offset: per-coordinate arrays (ops on
            # (n, k, 2) arrays are ~5x slower), and rows of n broadcast faster
            # than rows of k; the first nearest in offset order, as before
            n = len(idx)
            cand = idx + np.arange(-int(walk), int(walk) + 1)[:, None]
            np.maximum(cand, 0, out=cand)
            np.minimum(cand, len(self.x) - 1, out=cand)
            dx = self.x.take(cand) - q[:, 0]
            dy = self.y.take(cand) - q[:, 1]
            dx *= dx
            dy *= dy
            dx += dy
            idx = cand.take(dx.argmin(axis=0) * n + np.arange(n))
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
    return np.sqrt(np.matmul(D, _ONES2))


_ONES2 = np.ones(2)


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
    if has.all():                   # the common case: np.where's values in fewer calls
        cos, sin = a / r, b / r
    else:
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
    ``tolerance`` (relative).  With ``pins`` the score also counts the
    mean distance of the moved pins to their targets.  Returns each trial's
    best affine and score.
    """
    n_t = len(A)
    best_A = A.copy()
    best = np.full(n_t, np.inf)
    xh = _homogeneous(x)
    unweighted = max_distance is None and pins is None
    plain = not similarity and unweighted
    if plain:
        c = _centroid(x)
        xcT = np.ascontiguousarray(_homogeneous(_minus(x, c)).T)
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
        if pins is not None:
            # a trial far from its pins is no match, however well the strokes fit
            Xp = np.matmul(_homogeneous(pins[0]), A.transpose(0, 2, 1))
            score = score + _distances(Xp, np.broadcast_to(pins[1], Xp.shape)).mean(axis=1)
        better = score < best
        gain = np.where(np.isfinite(best), best - score, np.inf)
        best_A[better] = A[better]
        best = np.where(better, score, best)
        if it == iterations or (gain <= tolerance * np.maximum(score, 1e-300)).all():
            break
        if plain:
            A = _rigid_fits_of_samples(xcT, c, spp, Q)
            continue
        if fast:
            A = _rows_affine(*fit_from_sums(*_similarity_sums(xhT, sx2, Q, yhT, sy2, back),
                                             similarity=True))
            continue
        if pins is not None:
            # each pin weighs as much as all the pairs together
            sums.append(_pair_sums(pins[0], pins[1], np.full(len(pins[0]), float(n_pairs)), n_t))
        total = [sum(parts) for parts in zip(*sums)] if len(sums) > 1 else sums[0]
        A = _rows_affine(*fit_from_sums(*total, similarity=similarity))
    return best_A, best


def prealignment(points, destination, mode="RIGID", *, n_trials=PREALIGN_TRIALS, n_samples=128,
                 n_coarse_iterations=10, n_refine_samples=256, max_iterations=30, n_finalists=2,
                 n_exact_samples=128, n_exact_iterations=4, grid_size=80, walk=2, tolerance=1e-3,
                 max_distance=None, pins=None, workers=1, noise=0.0, frame=None):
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
    2. the trial :func:`least_turn` keeps and the best-scoring others
       (``n_finalists`` in all) on ``n_refine_samples`` points through
       the same map, each lookup refined by ``walk`` points along the
       destination's point order (its strokes), until the mean distance
       stops decreasing by more than ``tolerance`` (relative) or after
       ``max_iterations``;
    3. the finalist :func:`least_turn` keeps on ``n_exact_samples`` points with exact pairs
       (tree queries) for at most ``n_exact_iterations``, same early exit.
       Starting within a fraction of the point spacing, an exact (rotated,
       moved) copy of the source is recovered to rounding.

    Which trials go on, and which one is finished, follows :func:`least_turn`:
    costs within :data:`TIE_FRACTION` of ``noise`` of the best are equal,
    and among equal ones the smallest turn wins, then the scale nearest 1 —
    a symmetric drawing is never spun (SPEC F4).  Stage 2 refines that
    trial of stage 1 and the best-scoring one.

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
    noise : float or callable
        The drawings' own noise (:func:`roughness`): mean distances closer
        than :data:`TIE_FRACTION` of it are equal; 0 keeps the lowest one.
        A callable is called (once) only when a candidate turns less than
        the best one.
    frame : tuple, optional
        ``_destination_frame(tree)`` computed by the caller (internal:
        :func:`auto_prealignment` shares it between its searches).

    Returns
    -------
    (2, 3) float64
        Affine ``[L | t]``, ``x -> L @ x + t``.
    """
    if mode not in ("RIGID", "SIMILARITY"):
        raise RegistrationError(f"prealign must be 'RIGID' or 'SIMILARITY' here, not {mode!r}")
    similarity = mode == "SIMILARITY"
    tree = as_tree(destination)
    dst = tree.data
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        raise RegistrationError("the source has no points to align")
    o, dst_c = _destination_frame(tree) if frame is None else frame
    pin_pairs = _shifted_pins(pins, o)

    xs = _minus(pts[strided(len(pts), n_samples)], o)
    ys = dst_c[strided(len(dst_c), n_samples)]
    xr = _minus(pts[strided(len(pts), n_refine_samples)], o)
    yr = dst_c[strided(len(dst_c), n_refine_samples)]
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
            Q = dst_c.take(dmap(X.reshape(-1, 2), walk), axis=0).reshape(X.shape)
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
    rough = _Once(noise)
    tie = _Once(lambda: TIE_FRACTION * rough())
    pick = least_turn(A, score, tie)
    order = np.argsort(score, kind="stable")
    keep = np.concatenate([[pick], order[order != pick]])[:max(int(n_finalists), 1)]
    A, score = _icp(A[keep], xr, yr, forward_map(walk), back_map(walk), max_iterations, tolerance, **common)
    best = least_turn(A, score, tie)
    return _exact_stage(A[best], pts, o, dst_c, tree, similarity, n_exact_samples, n_exact_iterations,
                        tolerance, max_distance, pin_pairs, workers)


def _destination_frame(tree):
    """``(o, dst_c)``: the destination's centroid (the numerical origin of the
    pre-alignment) and its points moved by ``-o``."""
    o = _centroid(tree.data)
    return o, _minus(tree.data, o)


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
    xe = _minus(pts[strided(len(pts), n_samples)], o)
    ye = dst_c[strided(len(dst_c), n_samples)]

    def forward_tree(X):
        d, nn = tree.query(_plus(X.reshape(-1, 2), o), workers=workers)
        return d.reshape(X.shape[:2]), dst_c.take(nn, axis=0).reshape(X.shape)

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
    if "noise" in options:   # evaluated once for both searches
        options["noise"] = _Once(options["noise"])
    tree = as_tree(destination)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    frame = _destination_frame(tree)       # shared by the searches and the probe
    common = dict(max_distance=max_distance, pins=pins, workers=workers, frame=frame, **options)
    rigid = prealignment(pts, tree, "RIGID", **common)
    o, dst_c = frame
    shifted = rigid.copy()
    shifted[:, 2] = rigid[:, 2] + rigid[:, :2] @ o - o
    probe = _exact_stage(shifted, pts, o, dst_c, tree, True, options.get("n_exact_samples", 128),
                         AUTO_PROBE_ITERATIONS, options.get("tolerance", 1e-3), max_distance,
                         _shifted_pins(pins, o), workers)
    similar = probe
    scale = np.sqrt(abs(np.linalg.det(probe[:, :2])))
    if not (abs(scale - 1.0) <= scale_tolerance):
        # the search, not the probe: the probe may have found a one-way
        # distance lower by shrinking into part of the destination
        similar = prealignment(pts, tree, "SIMILARITY", **common)
    x = pts[strided(len(pts), n_check_samples)]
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
                               "grid_size", "walk", "tolerance", "noise"))


def _mean(d, w):
    """(T,) mean of d (T, n) over the pairs with w > 0 (all when w is None), inf if none."""
    if w is None:
        return np.add.reduce(d, axis=1) / d.shape[1]     # d.mean(axis=1) without its wrappers
    sw = w.sum(axis=1)
    return np.where(sw > 0, np.sum(np.where(w > 0, d, 0.0), axis=1) / np.maximum(sw, 1e-300), np.inf)


def _fit_batched(P, Q, w, similarity):
    """(T, 2, 3) closed-form fits of P (T, n, 2) onto Q with weights w (T, n) or None (all 1)."""
    n_t = max(len(P) if np.ndim(P) == 3 else 1, len(Q) if np.ndim(Q) == 3 else 1)
    return _rows_affine(*fit_from_sums(*_pair_sums(P, Q, w, n_t), similarity=similarity))
