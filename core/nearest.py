# SPDX-License-Identifier: GPL-3.0-or-later
"""Nearest destination points and closed-form 2D fits (§6 "Vector registration").

What the registration's push (:mod:`.registration`) and the global
pre-alignment (:mod:`.prealign`) share: the destination's
:class:`scipy.spatial.cKDTree` built for speed, the mean nearest distance,
and the batched closed-form rigid / similarity fit of weighted point pairs
(Schaefer et al. 2006; Umeyama's scale).
"""

import numpy as np
from scipy.spatial import cKDTree

from .errors import RegistrationError

__all__ = ["TREE_LEAF_SIZE", "DEGENERATE", "as_tree", "destination_tree_for", "nearest",
           "mean_nearest_distance", "fit_from_sums"]

#: Points per leaf of the destination tree (see :func:`destination_tree_for`).
TREE_LEAF_SIZE = 32


def as_tree(tree_or_points):
    """``tree_or_points`` if it is a :class:`cKDTree`, else the destination tree of those points."""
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


def nearest(tree, points, bound=None, workers=1):
    """``tree.query(points)``: the distance (N,) and index (N,) of each point's nearest tree point.

    With ``bound`` the tree is searched within that distance first (the
    search prunes from the start: ~15% cheaper for points near the tree's
    points, e.g. registered source points, measured in
    ``bench/bench_register_parts.py``), then the points with none within it
    again without a bound: the same arrays as an unbounded query, whatever
    the bound.

    Parameters
    ----------
    tree : cKDTree
    points : (N, 2) float64
    bound : float, optional
        Where most nearest distances are expected to lie (> 0).
    workers : int
        Threads of the queries.
    """
    if bound is None or not bound > 0:        # (a NaN or empty bound: the plain query)
        return tree.query(points, workers=workers)
    d, nn = tree.query(points, distance_upper_bound=bound, workers=workers)
    miss = nn == tree.n
    if miss.any():
        d[miss], nn[miss] = tree.query(points[miss], workers=workers)
    return d, nn


def mean_nearest_distance(points, tree_or_points, workers=1, bound=None):
    """Mean distance from each of ``points`` (N, 2) to its nearest destination point.

    Parameters
    ----------
    points : (N, 2) array_like of float
    tree_or_points : cKDTree or (M, 2) array_like
        The destination, as a tree or as points (a tree is then built).
    workers : int
        Threads of the query (see :func:`register`).
    bound : float, optional
        Where most distances are expected to lie (see :func:`nearest`; the
        same mean either way).

    Returns
    -------
    float
        NaN when there are no points.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return float("nan")
    d, _ = nearest(as_tree(tree_or_points), pts, bound, workers)
    return float(np.mean(d))


#: Relative size under which a fit's cross-covariance counts as zero (all
#: targets coincide, or all points do): the rotation is then the identity
#: instead of the direction of rounding noise.
DEGENERATE = 1e-12


def fit_from_sums(sw, sp_, sq, sdot, scross, spp, sqq, similarity=False):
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
