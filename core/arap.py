# SPDX-License-Identifier: GPL-3.0-or-later
"""ARAP interpolation of a lattice (§5, §5.2 and Appendix A).

The lattice of an embedding is triangulated (two counter-clockwise triangles
per cell, see ``core/lattice.py``) and its corner positions at the two keys of
an interval are ``V0`` and ``V1`` (K, 2).  The interpolated lattice ``V(t)``
is the normal-equation formulation of Baxter, Barla and Anjyo 2008 ("Rigid
shape interpolation using normal equations", [BBA08]) that Appendix A uses::

    V(t) = argmin_V  sum_j w_j || P_j V - G_j(t) ||^2   subject to  C V = D(t)

solved with Lagrange multipliers::

    [ L   C^T ] [ V ]   [ P^T W G(t) ]
    [ C   0   ] [ l ] = [    D(t)    ]        L = P^T W P.

Per triangle ``j`` (see :func:`rotation_angles`)
    ``P_j`` centres the triangle's three corners; ``A_j`` is the affine map
    taking the triangle in ``V0`` onto the one in ``V1`` (exact for three
    points), with polar decomposition ``A_j = R(theta_j) S_j`` (``S_j``
    symmetric), and Alexa's interpolant ``A_j(t) = R(t theta_j)((1-t) I + t S_j)``.
    The target is ``G_j(t) = A_j(t) P_j V0``.  Since ``S_j P_j V0 =
    R(-theta_j) P_j V1``, it is written without ``A_j`` or ``S_j``::

        G_j(t) = R(t theta_j) [ (1-t) P_j V0 + t R(-theta_j) P_j V1 ]
               = (1-t) R(t theta_j) P_j V0 + t R(-(1-t) theta_j) P_j V1,

    which needs only the angle and stays finite for folded or collapsed
    triangles (where ``A_j`` is singular or does not exist).

Symmetric formulation (§5, Appendix A last paragraph)
    [BBA08]'s symmetric energy adds the reverse-direction term
    ``|| P_j V - B_j(1-t) P_j V1 ||^2`` with ``B_j = A_j^-1 = R(-theta_j) S'_j``,
    ``S'_j = R S_j^-1 R^T``, ``B_j(s) = R(-s theta_j)((1-s) I + s S'_j)``.
    One checks ``B_j(1-t) A_j = A_j(t)``, so both terms have the *same*
    target ``G_j(t)`` and the symmetric normal equations ``2 L V = 2 P^T W G``
    are the ones above.  The formula for ``G_j`` is invariant under
    ``(V0, V1, theta, t) -> (V1, V0, -theta, 1-t)``; with weights that do not
    depend on the direction, an angle field that is exactly negated when the
    keys are swapped (it is, see :func:`rotation_angles`) and a default
    constraint path that is symmetric, ``V_{A->B}(t) = V_{B->A}(1-t)``.

Strokes (§5)
    Forward strokes are embedded in the lattice ``V0`` and backward strokes in
    ``V1``; bilinear coordinates in a cell do not depend on the corner
    positions, so both are carried by the same lattice ``V(t)``.  The
    forward transformation is ``T(t) = V(t) - V0``; the paper's inverse one,
    ``T(s)^-1 = V(1 - s) - V1`` with ``s`` running back from the end key, is
    at ``s = 1 - t`` the same lattice ``V(t)``, and by symmetry also the path
    of the reverse interpolation ``V_{B->A}(s)``.  So ``carry(B_forward, t)``
    and ``carry(B_backward, t)`` place both sets at time ``t``.

Weights (Appendix A: triangle areas)
    ``w_j`` is the area of triangle ``j`` in ``V_rest`` when it is given (the
    embedding's axis-aligned lattice), else the mean of its areas in ``V0`` and
    ``V1`` (unsigned, floored at 1e-6 of their mean so a corner touched only by
    collapsed triangles stays determined).  Weights are fixed when the
    interpolation is built: :meth:`ARAPInterpolation.set_keys` keeps them so
    the factorization is reused (the paper refactorizes only when topology or
    the constraint set change).

Constraints (§5.2)
    By default the mean of the corners follows the straight uniform path from
    its position in ``V0`` to the one in ``V1`` (one row of ``1/K``, per
    connected piece of the lattice).  Point constraints are bilinear rows
    (:class:`BilinearConstraints`) that replace the default; a lattice piece
    no constraint touches keeps its mean row.  ``D(t)`` comes from the
    caller's trajectories; when it is omitted, each constrained point moves on
    the straight uniform path between its key positions.

Factorization and per-frame work
    The system depends only on the triangles, the weights and the constraint
    rows; it is factorized once in an :class:`ARAPFactor` that interpolations
    of the same embedding share (SuperLU, ``MMD_AT_PLUS_A`` ordering, SPEC
    §5; LAPACK's banded Cholesky where the corners' bandwidth is small,
    :data:`BANDED_WORK`).  Rather than the bordered KKT matrix, whose dense
    mean row costs fill-in, one central corner per lattice piece is pinned, the symmetric
    positive definite rest is factorized, and the multipliers come from a
    small dense system (exact elimination; see :class:`ARAPFactor`).
    ``x`` and ``y`` decouple: every solve has two right-hand sides (handled
    as one complex number ``x + iy`` where convenient, ``L`` being real).

    ``V(t)`` is an entire function of ``t``.  For ``t`` in [0, 1],
    :meth:`ARAPInterpolation.__call__` evaluates it by barycentric
    interpolation between exact solves at Chebyshev-Lobatto nodes (0 and 1
    among them), computed once per pair of keys, after factoring out the
    common rotation ``exp(i t phase)`` so the degree depends on the spread of
    the angles only (3 nodes for a rigid turn, ~11 for the Table 1 case).
    The nodes (about ``degree`` direct solves) are built by the first
    evaluation after new keys, or by :meth:`ARAPInterpolation.precompute`;
    results never depend on the call history.
    It matches the direct solve to ~1e-15 relative on the Table 1 lattice
    (1e-13 at 100x the cells); a frame is one (nodes x K) product.
    :meth:`ARAPInterpolation.solve` is the direct evaluation (right-hand side
    from the per-triangle targets, one sparse solve); it serves ``t`` outside
    [0, 1] (any finite ``t`` is allowed: the path is extrapolated).
"""

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse import csgraph

from .bilinear import bilinear_weights, csr_of_parts
from .errors import InterpolationError
from .validate import finite_points

#: SuperLU ordering of the factorization (SPEC §5: ~4x faster than the
#: default COLAMD on the Table 1 KKT matrix; also the fastest here, on the
#: symmetric pinned block, see ARAPFactor).
PERMC_SPEC = "MMD_AT_PLUS_A"

#: Relative floor of triangle weights derived from key areas.
WEIGHT_FLOOR = 1e-6

#: Below this (relative) the conformal part of a triangle map vanishes and
#: its rotation is undefined (it inherits its neighbour's angle).
ANGLE_TOL = 1e-12

#: Constraint rows whose Gram matrix is worse conditioned than this are
#: refused as dependent (e.g. two constraints at the same point).
CONSTRAINT_RCOND = 1e-10

#: Most Chebyshev-Lobatto nodes of the fast path; beyond (rotations of more
#: than ~48 pi), frames use the direct solve.
MAX_NODES = 161

#: Right-hand sides per SuperLU solve call.
SOLVE_BLOCK = 8

#: The pinned matrix is factorized as a band (LAPACK's banded Cholesky) when
#: ``(bandwidth + 1)^2 K``, about its flops, is at most this: 3-4x faster than
#: SuperLU on the Table 1 lattice and on 4x it (bandwidths 32 and 69, corners
#: in grid order); a band fills with the square of its bandwidth, so larger
#: lattices (from about 6x the Table 1 cells) keep SuperLU's minimum-degree
#: ordering (times: ``docs/performance.md``).
BANDED_WORK = 3e7

_TWO_PI = 2.0 * np.pi


# ----------------------------------------------------------------------------
# Point constraints
# ----------------------------------------------------------------------------

class BilinearConstraints:
    """Point constraints as bilinear rows of ``C`` (§5.2, Appendix A).

    Row ``m`` of ``C`` has ``weights[m, k]`` at column ``corner_index[m, k]``,
    so that ``(C V)[m] = sum_k weights[m, k] V[corner_index[m, k]]``.  A point
    at bilinear coordinates (u, v) of a cell with corners c0..c3 (lattice
    order) has weights ``(1-u)(1-v), u(1-v), uv, (1-u)v``.

    Parameters
    ----------
    corner_index : (M, 4) array_like of int
        Corner indices (into the lattice's K corners) of each row.
    weights : (M, 4) array_like of float
        Finite coefficients of each row.

    Examples
    --------
    >>> c = BilinearConstraints.from_cells([[0, 1, 2, 3]], [0], [[0.5, 0.5]])
    >>> c.weights
    array([[0.25, 0.25, 0.25, 0.25]])
    """

    __slots__ = ("corner_index", "weights")

    def __init__(self, corner_index, weights):
        idx = np.asarray(corner_index)
        w = np.asarray(weights, dtype=np.float64)
        if idx.ndim != 2 or idx.shape[1] != 4 or w.shape != idx.shape:
            raise InterpolationError(
                f"constraints need (M, 4) corner indices and (M, 4) weights, got "
                f"{idx.shape} and {w.shape}")
        if idx.size and not np.issubdtype(idx.dtype, np.integer):
            raise InterpolationError("constraint corner indices must be integers")
        if not np.all(np.isfinite(w)):
            raise InterpolationError("constraint weights must be finite")
        self.corner_index = np.ascontiguousarray(idx, dtype=np.int64)
        self.weights = np.ascontiguousarray(w)
        self.corner_index.setflags(write=False)
        self.weights.setflags(write=False)

    #: (M, 4) bilinear weights of points at cell coordinates ``uv`` (M, 2).
    bilinear_weights = staticmethod(bilinear_weights)

    @classmethod
    def from_cells(cls, cell_corners, cell, uv):
        """Constraints at points given by cell index and bilinear coordinates.

        Parameters
        ----------
        cell_corners : (C, 4) array_like of int
            ``Lattice.cell_corners``.
        cell : (M,) array_like of int
            Cell of each point.
        uv : (M, 2) array_like of float
            Bilinear coordinates of each point in its cell.
        """
        cell_corners = np.asarray(cell_corners, dtype=np.int64).reshape(-1, 4)
        cell = np.asarray(cell, dtype=np.int64).reshape(-1)
        if np.any(cell < 0) or np.any(cell >= len(cell_corners)):
            raise InterpolationError("a constraint refers to a cell outside the lattice")
        return cls(cell_corners[cell], cls.bilinear_weights(uv))

    def __len__(self):
        return len(self.corner_index)

    @property
    def n_constraints(self):
        """Number M of constraint rows."""
        return len(self.corner_index)

    def matrix(self, n_corners):
        """``C`` as a scipy CSR matrix (M, K) (repeated corners are summed)."""
        m = len(self)
        if m and (self.corner_index.min() < 0 or self.corner_index.max() >= n_corners):
            raise InterpolationError(
                f"a constraint refers to a corner outside the lattice's {n_corners} corners")
        rows = np.repeat(np.arange(m, dtype=np.int64), 4)
        return sp.csr_matrix((self.weights.ravel(), (rows, self.corner_index.ravel())),
                             shape=(m, n_corners))

    def positions(self, V):
        """Constrained points ``C V`` (M, 2) in a lattice with corners ``V`` (K, 2)."""
        V = np.asarray(V, dtype=np.float64)
        return np.einsum("mk,mkd->md", self.weights, V[self.corner_index])

    def same_rows(self, other):
        """True when ``other`` defines exactly the same rows (same order)."""
        if other is None:
            return len(self) == 0
        return (self.corner_index.shape == other.corner_index.shape
                and np.array_equal(self.corner_index, other.corner_index)
                and np.array_equal(self.weights, other.weights))


def _as_constraints(constraints):
    if constraints is None:
        return None
    if not isinstance(constraints, BilinearConstraints):
        raise InterpolationError("constraints must be BilinearConstraints or None")
    return constraints if len(constraints) else None


# ----------------------------------------------------------------------------
# Topology helpers
# ----------------------------------------------------------------------------

def _check_triangles(triangles, n_corners=None):
    tri = np.asarray(triangles)
    if tri.ndim != 2 or tri.shape[1] != 3 or len(tri) == 0:
        raise InterpolationError(f"triangles must be a non-empty (T, 3) array, got {tri.shape}")
    if not np.issubdtype(tri.dtype, np.integer):
        raise InterpolationError("triangle corner indices must be integers")
    tri = np.ascontiguousarray(tri, dtype=np.int64)
    if tri.min() < 0:
        raise InterpolationError("triangles refer to negative corner indices")
    if n_corners is None:
        n_corners = int(tri.max()) + 1
    elif tri.max() >= n_corners:
        raise InterpolationError(
            f"triangles refer to corner {int(tri.max())} but the lattice has {n_corners} corners")
    if np.any((tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 0] == tri[:, 2])):
        raise InterpolationError("a triangle repeats a corner")
    used = np.zeros(n_corners, dtype=bool)
    used[tri.ravel()] = True
    if not used.all():
        raise InterpolationError(
            f"corner {int(np.flatnonzero(~used)[0])} belongs to no triangle; every lattice "
            "corner must belong to a cell")
    return tri, n_corners


def triangle_adjacency(triangles):
    """Pairs of triangles sharing an edge.

    Parameters
    ----------
    triangles : (T, 3) array_like of int

    Returns
    -------
    (P, 2) int64
        ``[a, b]`` with ``a < b`` for each pair of triangles with a common edge
        (an edge shared by more than two triangles links them in a chain).
    """
    tri = np.asarray(triangles, dtype=np.int64)
    n = len(tri)
    a = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    b = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    # each edge (min, max); np.minimum/np.maximum: sort(axis=1) on two columns is ~7x slower
    owner = np.tile(np.arange(n, dtype=np.int64), 3)
    key = np.minimum(a, b) * (int(tri.max()) + 1 if n else 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    same = key[1:] == key[:-1]
    first, second = owner[:-1][same], owner[1:][same]
    return np.stack([np.minimum(first, second), np.maximum(first, second)], axis=1)


def _triangle_graph(pairs, n):
    # float64 CSR, symmetric: what csgraph works on, so it converts nothing
    # (searches then run as directed, which is the same on a symmetric graph).
    rows = np.concatenate([pairs[:, 0], pairs[:, 1]])
    cols = np.concatenate([pairs[:, 1], pairs[:, 0]])
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))


def _corner_graph(tri, n_corners):
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    rows = np.concatenate([e[:, 0], e[:, 1]])
    cols = np.concatenate([e[:, 1], e[:, 0]])
    g = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_corners, n_corners))
    g.data[:] = 1.0      # edges shared by two triangles were summed
    return g


def _rem(x, period):
    """x reduced to [-period/2, period/2] (odd: _rem(-x) == -_rem(x))."""
    return x - period * np.rint(x / period)


def _path_sums(parent, values, stop):
    """Sum of ``values`` from each node up to its nearest ancestor-or-self
    with ``stop`` (or its root), by pointer jumping: O(T log depth).

    ``parent`` is -1 at roots.  Additions happen in an order fixed by the
    tree, so negating ``values`` negates the result exactly.
    """
    acc = values.copy()
    anc = parent.copy()
    done = stop | (anc < 0)
    todo = np.flatnonzero(~done)
    while len(todo):
        a = anc[todo]
        acc[todo] += acc[a]
        end = done[a]
        anc[todo] = anc[a]
        done[todo[end]] = True
        todo = todo[~end]
    return acc


def _nearest_marked(parent, marked):
    """Index of each node's nearest ancestor-or-self with ``marked`` (-1 if none)."""
    n = len(parent)
    hit = np.where(marked, np.arange(n), -1)
    anc = parent.copy()
    todo = np.flatnonzero(~marked & (anc >= 0))
    while len(todo):
        a = anc[todo]
        found = hit[a] >= 0
        hit[todo[found]] = hit[a[found]]
        todo, a = todo[~found], a[~found]
        anc[todo] = anc[a]
        todo = todo[anc[todo] >= 0]
    return hit


def _bfs_parents(graph, roots):
    """Breadth-first forest of ``graph`` from ``roots`` (one per piece):
    parent of each node, -1 at roots."""
    n = graph.shape[0]
    roots = np.asarray(roots, dtype=np.int64)
    if len(roots) == 1:
        _, pred = csgraph.breadth_first_order(graph, int(roots[0]), directed=True,
                                              return_predecessors=True)
    else:
        # A super-root (node n) with an edge to every root turns the forest
        # into a tree (the graph is symmetric, so directed search is enough).
        k = len(roots)
        indptr = np.concatenate([graph.indptr, [graph.indptr[-1] + k]])
        indices = np.concatenate([graph.indices, roots])
        g = csr_of_parts(np.ones(len(indices)), indices, indptr, (n + 1, n + 1))
        _, pred = csgraph.breadth_first_order(g, n, directed=True, return_predecessors=True)
        pred = pred[:n]
    parent = np.asarray(pred, dtype=np.int64)
    parent[(parent < 0) | (parent >= n)] = -1
    return parent


def _bfs_depth(graph, roots):
    """Breadth-first distance of every node to its piece's root (n,) (hop counts as
    floats; csgraph's unweighted search from all roots at once: each node is
    reached from its own piece's root only)."""
    return csgraph.dijkstra(graph, directed=True, indices=np.asarray(roots, dtype=np.int64),
                            unweighted=True, min_only=True)


def _central_corners(graph, n_pieces, piece):
    """One corner near the middle of each piece (double breadth-first sweep:
    the corner of least eccentricity to two far-apart corners).

    Pinning a central corner rather than an extreme one keeps the pinned
    solve as accurate as the bordered system (measured 25-80x better than
    pinning the first corner on the benchmark lattices).
    """
    def farthest(depth):
        order = np.lexsort((-depth, piece))
        is_first = np.ones(len(order), dtype=bool)
        is_first[1:] = piece[order[1:]] != piece[order[:-1]]
        return order[is_first]          # one per piece, in piece order

    first = np.unique(piece, return_index=True)[1]
    du = _bfs_depth(graph, farthest(_bfs_depth(graph, first)))
    dv = _bfs_depth(graph, farthest(du))
    score = np.maximum(du, dv) + 1e-3 * np.abs(du - dv)
    order = np.lexsort((score, piece))
    is_first = np.ones(len(order), dtype=bool)
    is_first[1:] = piece[order[1:]] != piece[order[:-1]]
    return order[is_first]


class _AngleTree:
    """Breadth-first spanning forest of the triangle graph (edge adjacency).

    Topology only.  Each connected piece is rooted at its first triangle with
    a proper, defined angle; the forest for the pieces' first triangles is
    cached (the usual case), others are built when a key pair needs them.
    """

    __slots__ = ("n", "graph", "n_pieces", "piece", "first", "_first_parent", "_other")

    def __init__(self, tri):
        self.n = len(tri)
        self.graph = _triangle_graph(triangle_adjacency(tri), self.n)
        self.n_pieces, self.piece = csgraph.connected_components(self.graph, directed=True,
                                                                 connection="weak")
        order = np.argsort(self.piece, kind="stable")
        start = np.searchsorted(self.piece[order], np.arange(self.n_pieces))
        self.first = order[start]
        self._first_parent = _bfs_parents(self.graph, self.first)
        self._other = (None, None)

    def parents(self, prio):
        """Parent of each triangle (-1 at roots); the root of a piece is its
        first triangle of lowest ``prio`` (so the forest depends only on the
        topology and ``prio``)."""
        if not prio[self.first].any():
            return self._first_parent
        first = np.lexsort((np.arange(self.n), prio, self.piece))
        is_first = np.ones(self.n, dtype=bool)
        is_first[1:] = self.piece[first[1:]] != self.piece[first[:-1]]
        roots = first[is_first]
        if self._other[0] is None or not np.array_equal(roots, self._other[0]):
            self._other = (roots, _bfs_parents(self.graph, roots))
        return self._other[1]

    def unwrap(self, theta, period, defined):
        """Consistent angles: each triangle takes the representative of its
        angle (modulo its period) closest to its tree parent's angle."""
        proper = defined & (period > 1.5 * np.pi)
        # Roots at proper triangles where possible, else at defined ones.
        parent = self.parents(np.where(proper, 0, np.where(defined, 1, 2)))
        if not proper.all():
            # Undefined triangles take the angle (and period) of their nearest
            # defined ancestor: their target is then their parent's.
            if not defined.all():
                src = _nearest_marked(parent, defined)
                none = src < 0
                src[none] = 0
                theta = np.where(none, 0.0, theta[src])
                period = np.where(none, _TWO_PI, period[src])
                proper = np.where(none, True, period > 1.5 * np.pi)
            root = parent < 0
            par = np.where(root, 0, parent)
            # Angles modulo 2 pi along chains of improper triangles.
            step_pi = np.where(root, theta, -_rem(theta[par] - theta, np.pi))
            resid = _path_sums(parent, np.where(proper, theta, step_pi), proper | root)
            step = np.where(proper, -_rem(resid[par] - theta, _TWO_PI), step_pi)
        else:
            root = parent < 0
            par = np.where(root, 0, parent)
            step = -_rem(theta[par] - theta, _TWO_PI)
        step = np.where(root, theta, step)
        out = _path_sums(parent, step, root)
        # A root turned more than a quarter may sit just past 180° while most
        # of its piece does not (a lattice turned 172°, bent ±10°): the piece
        # then turns the short way round, its median angle nearest 0 (odd in
        # theta, so swapping the keys still negates; ties aside).
        for r in np.flatnonzero(root & (np.abs(out) > 0.5 * np.pi)):
            m = self.piece == self.piece[r]
            turns = np.median(out[m]) - _TWO_PI * np.array([-1.0, 0.0, 1.0])
            out[m] -= _TWO_PI * (np.argmin(np.abs(turns)) - 1.0)
        return out


def polar_angles(triangles, V0, V1):
    """Per-triangle rotation angle of the polar decomposition, before unwrapping.

    For ``A = R(theta) S`` mapping triangle ``j`` of ``V0`` onto ``V1``, the
    rotation angle is that of the conformal part of ``A``:
    ``theta = atan2(s, c)`` with ``c = e1 x f2 + f1 x e2`` and
    ``s = f1 . e2 - f2 . e1`` (``e``, ``f`` the triangle's edges from its
    first corner in ``V0``, ``V1``), sign-corrected for clockwise triangles.
    Swapping ``V0`` and ``V1`` negates ``s`` and keeps ``c``, so the angle is
    exactly negated (ties at exactly ±180° aside).

    Rules for degenerate triangles (documented, never NaN):

    - *proper* (both areas non-zero with the same sign): ``S`` is positive
      definite, the angle is defined modulo 2 pi, taken in (-pi, pi];
    - *improper* (a reflection, or a triangle collapsed in either key):
      ``S`` is only symmetric and the angle is defined modulo pi (``theta`` and
      ``theta + pi`` both give a symmetric ``S``); the representative is
      chosen from the neighbours when unwrapping (taken in [-pi/2, pi/2] here);
    - *undefined* (the conformal part vanishes, e.g. a triangle collapsed to
      a point): the triangle takes its neighbour's angle.

    Returns
    -------
    theta : (T,) float64
    period : (T,) float64
        2 pi for proper triangles, pi otherwise.
    defined : (T,) bool
    """
    tri = np.asarray(triangles, dtype=np.int64)
    return _polar(*_corner_rows(np.asarray(V0, dtype=np.float64), tri),
                  *_corner_rows(np.asarray(V1, dtype=np.float64), tri))


def _corner_rows(V, tri):
    """(x, y), each (3, T): the coordinates of every triangle's corners i = 0, 1, 2
    as contiguous rows (gathered by ``np.take``: an (T, 3, 2) array's corner
    columns are strided, and numpy's arithmetic on them is ~10x slower)."""
    return np.take(V[:, 0], tri.T), np.take(V[:, 1], tri.T)


def _centred(x, y):
    """(T, 3) complex: each triangle's corners (rows of :func:`_corner_rows`) less
    their mean, ``(c0 + c1 + c2) / 3``, as x + iy."""
    out = np.empty((x.shape[1], 3), np.complex128)
    out.real = (x - ((x[0] + x[1] + x[2]) * (1.0 / 3.0))).T
    out.imag = (y - ((y[0] + y[1] + y[2]) * (1.0 / 3.0))).T
    return out


def _polar(x0, y0, x1, y1):
    """:func:`polar_angles` from the corner rows (:func:`_corner_rows`) of ``V0`` and
    ``V1``: the same operations on the same values as on (T, 3, 2) corners."""
    e1x, e1y, e2x, e2y = x0[1] - x0[0], y0[1] - y0[0], x0[2] - x0[0], y0[2] - y0[0]
    f1x, f1y, f2x, f2y = x1[1] - x1[0], y1[1] - y1[0], x1[2] - x1[0], y1[2] - y1[0]
    c = (e1x * f2y - e1y * f2x) + (f1x * e2y - f1y * e2x)
    s = (f1x * e2x + f1y * e2y) - (f2x * e1x + f2y * e1y)
    det0, det1 = e1x * e2y - e1y * e2x, f1x * f2y - f1y * f2x
    proper = ((det0 > 0) & (det1 > 0)) | ((det0 < 0) & (det1 < 0))
    sigma = np.where(proper & (det0 < 0), -1.0, 1.0)
    theta = np.arctan2(sigma * s, sigma * c)
    if not proper.all():
        theta = np.where(proper, theta, _rem(theta, np.pi))
    scale2 = (((e1x * e1x + e1y * e1y) + (e2x * e2x + e2y * e2y))
              * ((f1x * f1x + f1y * f1y) + (f2x * f2x + f2y * f2y)))
    defined = s * s + c * c > (ANGLE_TOL * ANGLE_TOL) * scale2
    if not defined.all():
        theta = np.where(defined, theta, 0.0)
    period = np.where(proper, _TWO_PI, np.pi)
    return theta, period, defined


def rotation_angles(triangles, V0, V1, tree=None):
    """Consistent per-triangle rotation angles from ``V0`` to ``V1`` (T,).

    The polar angles of :func:`polar_angles` are unwrapped across the
    triangle adjacency (shared edges) along a breadth-first spanning tree from
    a deterministic root per connected piece (its first triangle with a proper
    angle): each triangle takes the representative of its angle closest to
    its parent's, so neighbouring triangles never turn opposite ways round
    past 180° ([BBA08] §"consistent rotations").  The tree does not depend on
    the keys' order, so swapping ``V0`` and ``V1`` negates the result.

    Parameters
    ----------
    triangles : (T, 3) array_like of int
    V0, V1 : (K, 2) array_like of float
    tree : optional
        Precomputed topology (internal, reused by :class:`ARAPInterpolation`).
    """
    tri = np.asarray(triangles, dtype=np.int64)
    if tree is None:
        tree = _AngleTree(tri)
    theta, period, defined = polar_angles(tri, V0, V1)
    return tree.unwrap(theta, period, defined)


def triangle_areas(triangles, V):
    """Unsigned areas (T,) of the triangles in a lattice with corners ``V``."""
    x, y = _corner_rows(np.asarray(V, dtype=np.float64), np.asarray(triangles, dtype=np.int64).reshape(-1, 3))
    # (P1 - P0) x (P2 - P0) of the (T, 3, 2) corners P, on contiguous rows
    return 0.5 * np.abs((x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]))


# ----------------------------------------------------------------------------
# Factorization
# ----------------------------------------------------------------------------

class ARAPFactor:
    """The factorized ARAP system of one lattice topology (Appendix A).

    Solves the KKT system ``[[L, C^T], [C, 0]] [V; l] = [b; D]`` with
    ``L = P^T W P`` (``P`` centring each triangle's corners, ``W`` the
    triangle weights) and ``C`` the constraint rows (the default mean rows, or
    the point constraints plus the mean row of every lattice piece no
    constraint touches).  Depends neither on the keys nor on the targets, so
    every interpolation of an embedding with the same triangles, weights and
    constraint rows can share it.

    The KKT matrix is not factorized as such: ``L`` is singular only through
    the translations of each connected piece, so one central corner per piece
    is pinned and the resulting symmetric positive definite matrix is
    factorized by SuperLU (``MMD_AT_PLUS_A``, symmetric mode, no pivot
    search), or as a band by LAPACK's Cholesky when that is cheaper
    (:data:`BANDED_WORK`: lattices up to a few times Table 1's); the
    multipliers ``l`` and the pieces' translations ``c`` then solve a small
    dense (M_all + pieces) system.  This is the same solution
    (exact elimination, no penalty), with a factorization 1.4x (Table 1 size)
    to 4x (100x the cells) faster than the bordered KKT matrix, whose dense
    mean row costs fill-in.  Pinned solves only see right-hand sides whose
    total over each piece is zero (see :meth:`solve`), which keeps the
    accuracy of the bordered system.

    Parameters
    ----------
    triangles : (T, 3) array_like of int
    weights : (T,) array_like of float
        Positive finite triangle weights.
    constraints : BilinearConstraints, optional
    n_corners : int, optional
        K (default: largest triangle index + 1).

    Attributes
    ----------
    n_corners, n_triangles : int
    n_constraints : int
        Number M of point constraints (0 with the default constraint).
    C : scipy CSR (M_all, K)
        All constraint rows (point constraints first, then mean rows).
    n_factorizations : int
        Factorizations this object performed (always 1).
    """

    def __init__(self, triangles, weights, constraints=None, n_corners=None):
        tri, K = _check_triangles(triangles, n_corners)
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape != (len(tri),):
            raise InterpolationError(f"need {len(tri)} triangle weights, got {w.shape[0]}")
        if not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise InterpolationError("triangle weights must be positive and finite")
        constraints = _as_constraints(constraints)
        self.triangles = tri
        self.triangles.setflags(write=False)
        self.weights = np.ascontiguousarray(w)
        self.weights.setflags(write=False)
        self.n_corners = K
        self.n_triangles = len(tri)
        self.constraints = constraints
        self.n_factorizations = 0
        self._tree = None
        self._response = None

        graph = _corner_graph(tri, K)
        n_pieces, piece = csgraph.connected_components(graph, directed=True, connection="weak")
        self.n_pieces, self.piece = n_pieces, piece
        # Constraint rows: point constraints, then the mean row of each piece
        # no point constraint touches.
        if constraints is None:
            C_user = sp.csr_matrix((0, K))
            free = np.arange(n_pieces)
        else:
            C_user = constraints.matrix(K)
            self._check_rank(C_user)
            touched = np.zeros(n_pieces, dtype=bool)
            touched[piece[C_user.indices[C_user.data != 0]]] = True
            free = np.flatnonzero(~touched)
        self.n_constraints = C_user.shape[0]
        counts = np.bincount(piece, minlength=n_pieces).astype(np.float64)
        row_of_piece = np.full(n_pieces, -1, dtype=np.int64)
        row_of_piece[free] = np.arange(len(free))
        cols = np.flatnonzero(row_of_piece[piece] >= 0)
        # rows by a stable sort (columns increasing within a row): the CSR of
        # these COO entries (each (row, column) once), without the conversion
        mean_rows = row_of_piece[piece[cols]]
        by_row = np.argsort(mean_rows, kind="stable")
        mean_ptr = np.zeros(len(free) + 1, np.int64)
        np.cumsum(np.bincount(mean_rows, minlength=len(free)), out=mean_ptr[1:])
        C_mean = csr_of_parts(1.0 / counts[piece[cols[by_row]]], cols[by_row], mean_ptr, (len(free), K))
        self.C = sp.vstack([C_user, C_mean], format="csr") if len(C_user.data) else C_mean
        self.n_rows = self.C.shape[0]

        # L_p: L = sum_j w_j E_j^T (I - J/3) E_j with the rows and columns of
        # the pinned corners (a central corner of each piece) replaced by the
        # identity: SPD, and pinned solves need no gather/scatter.
        pinned = np.zeros(K, dtype=bool)
        pinned[_central_corners(graph, n_pieces, piece)] = True
        self._pinned = np.flatnonzero(pinned)
        e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        we = np.tile(w, 3) * (-1.0 / 3.0)
        free_e = ~(pinned[e[:, 0]] | pinned[e[:, 1]])
        diag = np.bincount(tri.ravel(), weights=np.repeat(w, 3), minlength=K) * (2.0 / 3.0)
        diag[pinned] = 1.0
        rows = np.concatenate([e[free_e, 0], e[free_e, 1], np.arange(K)])
        cols = np.concatenate([e[free_e, 1], e[free_e, 0], np.arange(K)])
        vals = np.concatenate([we[free_e], we[free_e], diag])
        self._band = self._lu = None
        bw = int(np.abs(rows - cols).max())
        if (bw + 1) ** 2 * K <= BANDED_WORK:
            self._band = self._factorize_band(rows, cols, vals, bw, K)
        else:
            self._lu = self._factorize(sp.csc_matrix((vals, (rows, cols)), shape=(K, K)))
        # Small system of the multipliers and the pieces' translations.
        self._single = n_pieces == 1
        self._counts = counts
        # C's entries row by row (as C.tocoo() lists them); sums by bincount:
        # the same sequential sums as np.add.at, ~10x faster
        C_row = np.repeat(np.arange(self.n_rows, dtype=np.int64), np.diff(self.C.indptr))
        C_col = self.C.indices.astype(np.int64)
        CN = np.bincount(C_row * n_pieces + piece[C_col], weights=self.C.data,
                         minlength=self.n_rows * n_pieces).reshape(self.n_rows, n_pieces)
        # C^T dense in Fortran order (C has no duplicate entries: CSR canonical)
        PCt = np.zeros((K, self.n_rows), order="F")
        PCt[C_col, C_row] = self.C.data
        self._balance(PCt)
        PCt[:, self.n_constraints:] = 0.0        # P of a mean row is exactly zero
        self._Z = self._pinned_solve(PCt, overwrite=True)                # G P C^T
        self._plain = self._single and self.n_constraints == 0
        m = self.n_rows
        small = np.zeros((m + n_pieces, m + n_pieces))
        small[:m, :m] = self.C @ self._Z
        small[:m, m:] = -CN
        small[m:, :m] = CN.T
        # Singular when a piece's translation is left free (e.g. its only
        # constraint rows sum to zero): judged on the equilibrated matrix.
        eq = small / np.abs(small).max(axis=1, keepdims=True).clip(min=1e-300)
        eq /= np.abs(eq).max(axis=0, keepdims=True).clip(min=1e-300)
        if not np.all(np.isfinite(small)) or np.linalg.cond(eq) > 1e12:
            raise InterpolationError(
                "the ARAP system is singular with these constraints: every lattice piece "
                "needs a constraint that fixes its position")
        self._small_inv = np.linalg.inv(small)
        # Right-hand side structure: b = Q0 @ e(t) (1-t) + Q1 @ e(t) t, with
        # Q0[tri[j, i], j] = w_j (centred V0 corner i of j) as x + iy; only
        # the values depend on the keys (see ARAPInterpolation.set_keys).
        slot_row = tri.ravel()
        self._slot_order = np.argsort(slot_row, kind="stable")
        cols = np.repeat(np.arange(len(tri), dtype=np.int64), 3)[self._slot_order]
        indptr = np.zeros(K + 1, dtype=np.int64)
        np.cumsum(np.bincount(slot_row, minlength=K), out=indptr[1:])
        nnz = 3 * len(tri)
        self._q_indices = np.concatenate([cols, cols])
        self._q_indptr = np.concatenate([indptr, indptr[1:] + nnz])
        if max(2 * K, 2 * nnz) < np.iinfo(np.int32).max:     # as scipy stores them (csr_of_parts)
            self._q_indices = self._q_indices.astype(np.int32)
            self._q_indptr = self._q_indptr.astype(np.int32)

    def _check_rank(self, C_user):
        gram = (C_user @ C_user.T).toarray()
        ev = np.linalg.eigvalsh(gram)
        if ev[-1] <= 0 or ev[0] <= CONSTRAINT_RCOND * ev[-1]:
            raise InterpolationError(
                "constraints are not independent (two constraints at the same point, an "
                "all-zero row, or more than four in one cell); remove the duplicate")

    def _factorize(self, L_p):
        try:
            lu = spla.splu(L_p, permc_spec=PERMC_SPEC, diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError as err:  # exactly singular
            raise InterpolationError(
                f"the ARAP system is singular ({err}); check the triangle weights") from None
        self.n_factorizations += 1
        return lu

    def _factorize_band(self, rows, cols, vals, bw, K):
        """Banded Cholesky factor (lower, LAPACK storage) of the pinned matrix
        given as (row, column, value) entries (duplicates summed) of bandwidth ``bw``."""
        lower = rows >= cols
        # the band's entries summed by bincount (the same sequential sums as np.add.at)
        ab = np.bincount((rows[lower] - cols[lower]) * K + cols[lower], weights=vals[lower],
                         minlength=(bw + 1) * K).reshape(bw + 1, K)
        try:
            band = sla.cholesky_banded(ab, lower=True, check_finite=False)
        except np.linalg.LinAlgError as err:  # not positive definite: exactly singular
            raise InterpolationError(
                f"the ARAP system is singular ({err}); check the triangle weights") from None
        self.n_factorizations += 1
        return band

    def _pinned_solve(self, f, overwrite=False):
        """``G f``: solve ``L`` with the pinned corners held at zero (K, R).

        Columns go to SuperLU in Fortran order, in blocks of at most
        ``SOLVE_BLOCK`` (wide blocks hit slow multi-threaded BLAS paths when
        the cores are busy).  ``overwrite``: ``f`` is a Fortran array that may
        be modified.
        """
        rhs = f if overwrite else np.array(f, order="F")
        rhs[self._pinned] = 0.0
        if self._band is not None:
            return sla.cho_solve_banded((self._band, True), rhs, overwrite_b=True, check_finite=False)
        R = rhs.shape[1]
        if R <= SOLVE_BLOCK:
            return self._lu.solve(rhs)
        out = np.empty_like(rhs)
        for i in range(0, R, SOLVE_BLOCK):
            out[:, i:i + SOLVE_BLOCK] = self._lu.solve(rhs[:, i:i + SOLVE_BLOCK])
        return out

    @property
    def tree(self):
        """Breadth-first spanning forest used to unwrap rotation angles."""
        if self._tree is None:
            self._tree = _AngleTree(self.triangles)
        return self._tree

    def matches(self, triangles, weights, constraints=None):
        """True when this factor serves these triangles, weights and constraints."""
        tri = np.asarray(triangles)
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        c = _as_constraints(constraints)
        same_c = (self.constraints is None and c is None) or (
            self.constraints is not None and self.constraints.same_rows(c))
        return (tri.shape == self.triangles.shape and np.array_equal(tri, self.triangles)
                and np.array_equal(w, self.weights) and same_c)

    def rhs_matrix(self, X0, Y1):
        """Sparse complex ``[Q0; Q1]`` (2K, T) of the per-triangle terms
        ``X0``, ``Y1`` (T, 3) (centred corners as x + iy)."""
        w = self.weights[:, None]
        data = np.concatenate([(w * X0).ravel()[self._slot_order],
                               (w * Y1).ravel()[self._slot_order]])
        return csr_of_parts(data, self._q_indices, self._q_indptr, (2 * self.n_corners, self.n_triangles))

    def _balance(self, f):
        """Remove from the Fortran array ``f`` (K, R), in place, its total over
        each piece (spread uniformly); returns those totals ``N^T f`` (pieces, R)."""
        if self._single:
            nf = f.sum(axis=0)[None, :]
            f -= nf * (1.0 / self.n_corners)
        else:
            nf = np.zeros((self.n_pieces, f.shape[1]))
            np.add.at(nf, self.piece, f)
            f -= (nf / self._counts[:, None])[self.piece]
        return nf

    def solve(self, b, D):
        """Solve the KKT system for right-hand sides ``b`` (K, R) and ``D``
        (M_all, R); returns ``V`` (K, R).

        With ``G`` the pinned solve, ``N`` the pieces' indicators and ``P``
        the projection removing each piece's total (spread uniformly):
        ``V = G P b - G P C^T l + N c`` where ``l`` and ``c`` solve
        ``[[C G P C^T, -C N], [N^T C^T, 0]] [l; c] = [C G P b - D; N^T b]``
        (``N^T (b - C^T l) = 0`` makes ``b - C^T l = P (b - C^T l)``).
        Pinned solves only ever see balanced right-hand sides, so no point
        source at a pinned corner amplifies rounding errors.  With the
        default constraint on a single piece this is ``l = N^T b`` and
        ``V = G P b + D - mean(G P b)``.
        """
        rhs = np.array(b, dtype=np.float64, order="F")
        nb = self._balance(rhs)
        y = self._pinned_solve(rhs, overwrite=True)
        if self._plain:
            y += D - y.sum(axis=0) * (1.0 / self.n_corners)
        else:
            m = self.n_rows
            lc = self._small_inv[:, :m] @ (self.C @ y - D)
            lc += self._small_inv[:, m:] @ nb
            y -= self._Z @ lc[:m]
            y += lc[m:][0] if self._single else lc[m:][self.piece]
        if not np.isfinite(y).all():
            raise InterpolationError("the ARAP solve produced non-finite values")
        return y

    def solve_targets(self, D):
        """``solve(0, D)`` without the sparse solve: the lattice that only the
        constraint targets ``D`` (M_all, R) shape, ``-G P C^T l + N c`` (K, R)."""
        m = self.n_rows
        lc = self._small_inv[:, :m] @ -np.asarray(D, dtype=np.float64)
        y = -(self._Z @ lc[:m])
        y += lc[m:][0] if self._single else lc[m:][self.piece]
        return y

    @property
    def response(self):
        """(K, M) corner positions per unit target of each point constraint
        (zero ARAP targets): ``V`` changes by ``response @ dD`` when the
        targets change by ``dD`` (M, 2)."""
        if self._response is None:
            m = self.n_constraints
            D = np.zeros((self.n_rows, m))
            D[np.arange(m), np.arange(m)] = 1.0
            self._response = np.ascontiguousarray(self.solve_targets(D))
            self._response.setflags(write=False)
        return self._response


# ----------------------------------------------------------------------------
# Interpolation
# ----------------------------------------------------------------------------

def _lobatto_nodes(n):
    """n + 1 Chebyshev-Lobatto nodes on [0, 1], increasing, 0 and 1 exact."""
    m = np.arange(n + 1)
    t = 0.5 * (1.0 + np.sin(np.pi * (2 * m - n) / (2.0 * n)))
    t[0], t[-1] = 0.0, 1.0
    w = np.where(m % 2 == 0, 1.0, -1.0)
    w[0] *= 0.5
    w[-1] *= 0.5
    return t, w


def _node_degree(spread):
    """Degree n (n + 1 nodes) interpolating ``exp(i t a)`` times an affine
    function of t on [0, 1] to machine precision for every ``|a| <= spread``:
    the smallest n with ``4 (spread/4)^(n+1) / (n+1)! < 1e-15`` (the
    Chebyshev bound; measured errors stay below 2e-14 relative), plus one."""
    if spread <= 0.0:
        return 2
    n = np.arange(1, 4 * MAX_NODES)
    lg = np.log(4.0) + (n + 1) * np.log(spread / 4.0) - np.cumsum(np.log(n + 1.0))
    ok = np.flatnonzero(lg < np.log(1e-15))
    return int(n[ok[0]]) + 1 if len(ok) else 4 * MAX_NODES


def _as_keys(V, K, name):
    return np.ascontiguousarray(finite_points(V, InterpolationError, f"{name} corner positions", K))


def _as_time(t):
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise InterpolationError(f"t must be a real number, got {t!r}") from None
    if not np.isfinite(t):
        raise InterpolationError(f"t must be finite, got {t}")
    return t


class ARAPInterpolation:
    """Symmetric, controllable ARAP interpolation of a lattice (§5, Appendix A).

    Parameters
    ----------
    triangles : (T, 3) array_like of int
        ``Lattice.triangles`` (counter-clockwise in the rest lattice).
    V0, V1 : (K, 2) array_like of float
        Corner positions at the interval's start and end keys.
    constraints : BilinearConstraints, optional
        Point constraints replacing the default mean constraint (§5.2).
    weights : (T,) array_like of float, optional
        Triangle weights; default areas of ``V_rest``, else the mean of the
        areas in ``V0`` and ``V1`` (see the module docstring).
    V_rest : (K, 2) array_like of float, optional
        The embedding's axis-aligned lattice, for the default weights.
    factor : ARAPFactor, optional
        A factor to reuse (e.g. another segment of the same embedding); its
        weights are the default ones.  Used when it matches the triangles,
        weights and constraints, else a new one is built.

    Attributes
    ----------
    V0, V1 : (K, 2) float64
        The keys (read-only by convention; change them with :meth:`set_keys`).
    theta : (T,) float64
        Consistent rotation angle of each triangle from ``V0`` to ``V1``.
    factor : ARAPFactor
        The shared factorization.
    n_factorizations : int
        Factorizations this interpolation caused (shared factors do not count).

    Raises
    ------
    InterpolationError
        Mismatched shapes, non-finite positions, bad triangles or weights,
        dependent constraints, a lattice collapsed in both keys without
        ``V_rest``.

    Examples
    --------
    >>> from transient_embeddings.core.lattice import Lattice
    >>> lattice = Lattice([[0, 0], [1, 0]], 1.0)
    >>> V0, V1 = lattice.corners, lattice.corners * [1.0, 0.5] + [2.0, 0.0]
    >>> interp = ARAPInterpolation(lattice.triangles, V0, V1, V_rest=lattice.corners)
    >>> V = interp(0.5)                      # (K, 2)
    >>> V.shape
    (6, 2)
    >>> B_forward = lattice.bilinear_matrix(lattice.embed([[0.5, 0.5], [1.5, 0.25]]))
    >>> P = interp.carry(B_forward, 0.5)     # (N, 2) = B_forward @ V
    >>> bool(np.allclose(P, B_forward @ V))
    True
    """

    def __init__(self, triangles, V0, V1, constraints=None, weights=None, V_rest=None,
                 factor=None):
        tri, K = _check_triangles(triangles, np.asarray(V0).shape[0] if np.ndim(V0) == 2 else None)
        V0 = _as_keys(V0, K, "V0")
        V1 = _as_keys(V1, K, "V1")
        if weights is None and V_rest is None and factor is not None:
            weights = factor.weights
        if weights is None:
            if V_rest is not None:
                weights = triangle_areas(tri, _as_keys(V_rest, K, "V_rest"))
                if not np.all(weights > 0):
                    raise InterpolationError(
                        "the rest lattice has a zero-area triangle; it must be axis-aligned "
                        "cells of positive size")
            else:
                weights = 0.5 * (triangle_areas(tri, V0) + triangle_areas(tri, V1))
                mean = float(np.mean(weights))
                if not mean > 0:
                    raise InterpolationError(
                        "every triangle collapses in both keys; pass V_rest (the rest "
                        "lattice) to weight them")
                weights = np.maximum(weights, WEIGHT_FLOOR * mean)
        constraints = _as_constraints(constraints)
        self._n_factorizations = 0
        if (factor is not None and factor.n_corners == K
                and factor.matches(tri, weights, constraints)):
            self.factor = factor
        else:
            self.factor = self._new_factor(tri, weights, constraints, K)
        self._unconstrained = None
        self.set_keys(V0, V1)

    def _new_factor(self, tri, weights, constraints, K):
        f = ARAPFactor(tri, weights, constraints, n_corners=K)
        self._n_factorizations += f.n_factorizations
        return f

    # -- structure ---------------------------------------------------------

    @property
    def triangles(self):
        return self.factor.triangles

    @property
    def weights(self):
        return self.factor.weights

    @property
    def constraints(self):
        return self.factor.constraints

    @property
    def n_corners(self):
        return self.factor.n_corners

    @property
    def n_constraints(self):
        """Number M of point constraints (0 with the default constraint)."""
        return self.factor.n_constraints

    @property
    def n_factorizations(self):
        """KKT factorizations this interpolation performed (reused factors do not count)."""
        return self._n_factorizations

    def set_keys(self, V0, V1):
        """New key positions (a new matching): no refactorization.

        Recomputes the consistent rotation angles and per-triangle terms; the
        weights stay those fixed at construction.
        """
        K = self.n_corners
        V0 = _as_keys(V0, K, "V0")
        V1 = _as_keys(V1, K, "V1")
        tri = self.triangles
        f = self.factor
        self.V0, self.V1 = V0, V1
        x0, y0 = _corner_rows(V0, tri)
        x1, y1 = _corner_rows(V1, tri)
        self.theta = f.tree.unwrap(*_polar(x0, y0, x1, y1))
        # Centred corners per triangle as complex numbers x + iy (T, 3).
        X0, X1 = _centred(x0, y0), _centred(x1, y1)
        rot = np.empty(len(tri), dtype=np.complex128)
        np.cos(self.theta, out=rot.real)
        np.sin(-self.theta, out=rot.imag)
        Y1 = X1 * rot[:, None]
        self._Q = f.rhs_matrix(X0, Y1)
        # Default constraint values at the keys (M_all, 2).
        self._D0 = f.C @ V0
        self._D1 = f.C @ V1
        # Fast path: common rotation and interpolation degree (nodes lazily).
        lo, hi = float(self.theta.min()), float(self.theta.max())
        self._phase = 0.5 * (lo + hi)
        self._degree = _node_degree(0.5 * (hi - lo))
        self._nodes = None

    def set_constraints(self, constraints):
        """Replace the point constraints (refactorizes when the rows change)."""
        constraints = _as_constraints(constraints)
        f = self.factor
        if not f.matches(f.triangles, f.weights, constraints):
            self.factor = self._new_factor(f.triangles, f.weights, constraints, f.n_corners)
            self.factor._tree = f._tree
            self.set_keys(self.V0, self.V1)

    def with_keys(self, V0, V1, constraints=None):
        """Another interpolation of the same lattice (e.g. the next segment of
        an embedding), sharing this factor when the constraint rows match."""
        constraints = _as_constraints(constraints)
        out = ARAPInterpolation.__new__(ARAPInterpolation)
        out._n_factorizations = 0
        out._unconstrained = None
        f = self.factor
        if f.matches(f.triangles, f.weights, constraints):
            out.factor = f
        else:
            out.factor = out._new_factor(f.triangles, f.weights, constraints, f.n_corners)
            out.factor._tree = f._tree
        out.set_keys(V0, V1)
        return out

    def reversed(self):
        """The interpolation from ``V1`` to ``V0`` (same factor):
        ``reversed()(1 - t) == self(t)``."""
        return self.with_keys(self.V1, self.V0, self.constraints)

    def unconstrained(self):
        """This interpolation with the default mean constraint instead of the
        point constraints (its path is what trajectories are fitted to)."""
        if self.constraints is None:
            return self
        if self._unconstrained is None:
            self._unconstrained = self.with_keys(self.V0, self.V1, None)
        u = self._unconstrained
        if not (u.V0 is self.V0 and u.V1 is self.V1):
            u.set_keys(self.V0, self.V1)
        return u

    # -- constraints -------------------------------------------------------

    def constraint_positions(self, V):
        """Point-constraint positions ``C V`` (M, 2) in a lattice ``V`` (K, 2)."""
        V = _as_keys(V, self.n_corners, "V")
        return self.factor.C[: self.n_constraints] @ V

    def linear_targets(self, t):
        """Default targets (M, 2): each constrained point on the straight
        uniform path between its key positions."""
        t = _as_time(t)
        m = self.n_constraints
        return (1.0 - t) * self._D0[:m] + t * self._D1[:m]

    def _check_targets(self, targets):
        m = self.n_constraints
        if m == 0:
            raise InterpolationError(
                "targets given but the interpolation has no point constraints")
        return finite_points(targets, InterpolationError, "targets", m)

    # -- evaluation --------------------------------------------------------

    def _rhs(self, ts, phase=0.0):
        """ARAP right-hand sides for times ``ts`` (S,) as complex (K, S)
        (x + iy), multiplied by ``exp(-i t phase)``."""
        ts = np.asarray(ts, dtype=np.float64)
        K = self.n_corners
        ang = np.multiply.outer(self.theta - phase, ts)              # (T, S)
        E = np.empty(ang.shape, dtype=np.complex128)
        np.cos(ang, out=E.real)
        np.sin(ang, out=E.imag)
        QE = self._Q @ E                                              # (2K, S)
        QE[:K] *= 1.0 - ts
        QE[K:] *= ts
        QE[:K] += QE[K:]
        return QE[:K]

    def _default_D(self, ts):
        ts = np.asarray(ts, dtype=np.float64)
        D = (np.multiply.outer(self._D0, 1.0 - ts) + np.multiply.outer(self._D1, ts))
        return D.transpose(0, 2, 1).reshape(len(self._D0), 2 * len(ts))  # (M_all, 2S)

    @staticmethod
    def _real_columns(b):
        """Complex (K, S) -> real (K, 2S) with columns x0, y0, x1, y1, ..."""
        return np.ascontiguousarray(b).view(np.float64)

    def solve(self, t, targets=None):
        """Direct evaluation of ``V(t)`` (K, 2): per-triangle targets, one
        sparse product for the right-hand side, one solve with two columns.

        Any finite ``t`` (outside [0, 1] the path is extrapolated).
        """
        t = _as_time(t)
        D = self._default_D([t])
        if targets is not None:
            D[: self.n_constraints] = self._check_targets(targets)
        return np.ascontiguousarray(self.factor.solve(self._real_columns(self._rhs([t])), D))

    def _build_nodes(self):
        """Exact solves at Chebyshev-Lobatto nodes of the ARAP part of
        ``V(t)`` with its common rotation factored out.

        ``L`` is real, so the solution is complex-linear in the right-hand
        side (x + iy): with ``phase`` the mid-range rotation angle,
        ``V(t) = exp(i t phase) W(t) + (1-t) V_D0 + t V_D1`` where ``W`` is
        driven only by ``exp(i t (theta_j - phase))`` and the constraint
        terms ``V_D0``, ``V_D1`` are the responses to the key targets.
        Interpolating ``W`` needs a degree set by the spread of the angles,
        not by the rotation itself (a rigid turn needs 3 nodes).
        """
        n, phase = self._degree, self._phase
        if n + 1 > MAX_NODES:
            self._nodes = False
            return
        tn, wn = _lobatto_nodes(n)
        f = self.factor
        sol = f.solve(self._real_columns(self._rhs(tn, phase)), np.zeros((f.n_rows, 2 * (n + 1))))
        # Stored real (n+1, 2K), x and y interleaved: a frame is a real
        # matrix-vector product (complex BLAS products wake OpenBLAS threads,
        # which costs milliseconds when frames are paced).
        # (the transpose moves x + iy pairs as complex items: ~7x faster than (K, n+1, 2) floats)
        W = np.ascontiguousarray(np.ascontiguousarray(sol).view(np.complex128).T).view(np.float64)
        VD = f.solve_targets(np.concatenate([self._D0, self._D1], axis=1))         # (K, 4)
        VD0 = np.ascontiguousarray(VD[:, :2])
        dVD = VD[:, 2:] - VD0
        self._nodes = (tn, wn, W, {float(x): i for i, x in enumerate(tn)}, phase, VD0, dVD)

    def precompute(self):
        """Build the node solutions of the fast path now (they are otherwise
        built by the first evaluation in [0, 1] after new keys)."""
        if self._nodes is None:
            self._build_nodes()
        return self

    def __call__(self, t, targets=None):
        """``V(t)`` (K, 2).

        Parameters
        ----------
        t : float
            Interpolation time, usually ``S(f)`` in [0, 1]; any finite value
            (outside [0, 1], :meth:`solve`).  The result depends only on the
            keys, constraints, ``t`` and ``targets``, never on earlier calls
            (bit for bit: previews, bakes and reloaded files agree).
        targets : (M, 2) array_like, optional
            ``D(t)``, the constrained points' positions at ``t``; default
            :meth:`linear_targets`.  Only with point constraints.
        """
        t = _as_time(t)
        if self._nodes is None and 0.0 <= t <= 1.0:
            self._build_nodes()
        if not (0.0 <= t <= 1.0 and self._nodes is not False):
            return self.solve(t, targets)
        tn, wn, W, index, phase, VD0, dVD = self._nodes
        i = index.get(t)
        if i is not None:
            w = W[i].copy()
        else:
            q = wn / (t - tn)
            q *= 1.0 / q.sum()
            w = q @ W
        if phase:
            w.view(np.complex128)[:] *= complex(np.cos(t * phase), np.sin(t * phase))
        V = w.reshape(-1, 2)
        V += VD0
        V += t * dVD
        if targets is not None:
            D = self._check_targets(targets)
            V += self.factor.response @ (D - self.linear_targets(t))
        return V

    def path(self, ts, targets=None):
        """``V`` at several times: (S, K, 2), each exactly ``self(t)``.

        Parameters
        ----------
        ts : (S,) array_like of float
        targets : (S, M, 2) array_like, optional
        """
        ts = np.asarray(ts, dtype=np.float64).reshape(-1)
        if targets is not None:
            m = self.n_constraints
            targets = np.asarray(targets, dtype=np.float64)
            if targets.shape != (len(ts), m, 2):
                raise InterpolationError(f"targets must be ({len(ts)}, {m}, 2), got "
                                         f"{targets.shape}")
        out = np.empty((len(ts), self.n_corners, 2))
        for k, t in enumerate(ts):        # per time: a handful of frames
            out[k] = self(t, None if targets is None else targets[k])
        return out

    def carry(self, B, t, targets=None):
        """Carry embedded points to time ``t``: ``B @ V(t)`` (N, 2).

        ``B`` is a bilinear matrix (N, K) (``lattice.bilinear_matrix``) of
        points embedded in ``V0`` (forward strokes) or in ``V1`` (backward
        strokes): both are carried by ``V(t)`` (see the module docstring).
        """
        if B.ndim != 2 or B.shape[1] != self.n_corners:
            raise InterpolationError(
                f"the bilinear matrix must have {self.n_corners} columns, got shape {B.shape}")
        return B @ self(t, targets)
