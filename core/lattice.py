# SPDX-License-Identifier: GPL-3.0-or-later
"""Square lattices that embed strokes (§4, §6 "Strokes & lattices", Appendix A).

Every embedding stores its strokes in a square lattice built axis-aligned at
its start key (§4).  The lattice covers every stroke *segment*, is enforced
connected through shared cell edges, may be completed with contiguous empty
cells (hole filling, support for constraints away from strokes) and has an
adjustable cell size (§6 "Strokes & lattices").  Points are embedded by a cell
index and bilinear coordinates (u, v); in a deformed lattice the coordinates
come from inverse bilinear interpolation [Qui10], the same (u, v) that give
the four non-zero entries of a constraint row C_p (Appendix A).  The
bilinear maps live in :mod:`.bilinear`, the cell-set toolkit the builders
use (traversal, joining, holes) in :mod:`.grid`.

Conventions
-----------
``cells`` : (C, 2) int64
    Integer grid coordinates (i along x, j along y) of each cell, unique.
``corner_grid`` : (K, 2) int64 and ``corners`` : (K, 2) float64
    ``corners = origin + cell_size * corner_grid`` — the rest positions V0.
``cell_corners`` : (C, 4) int64
    Corners at grid (i, j), (i+1, j), (i+1, j+1), (i, j+1): counter-clockwise
    in the y-up drawing plane.
``triangles`` : (2C, 3) int64
    Rows 2c and 2c+1 are [c0, c1, c2] and [c0, c2, c3] of cell c.
Bilinear coordinates
    p = (1-u)(1-v) c0 + u(1-v) c1 + u v c2 + (1-u) v c3.

Order.  ``Lattice(cells, ...)`` keeps the caller's order (first occurrence of
each cell), and numbers corners by first appearance in ``cell_corners`` read
row by row; so a stored lattice rebuilt from its cells gets back exactly the
same corner indices, and :meth:`Lattice.with_cells` keeps the old cells and
corners as a prefix.  The builders (:meth:`Lattice.from_strokes`,
:meth:`Lattice.from_points`) sort the cells they produce by (i, j).

Limits.  :data:`MAX_CELLS` bounds the cells of a built lattice; a request
over it raises :class:`LatticeError` before any large allocation (a lower
bound on the cell count is computed from the drawing's extent first).

Speed.  :meth:`Lattice.embed` is one gather in a dense table from grid cell
to row (:class:`.grid.CellIndex`); :meth:`Lattice.embed_deformed` finds the
candidate cells of each point through a grid hash of the deformed cells'
bounding boxes (:func:`.grid.box_candidates`, about 1.5 cells a point) and
solves the inverse bilinear map on coefficient rows
(:func:`.bilinear.inverse_bilinear_rows`).  Measured times:
``docs/performance.md``.
"""

import numpy as np
from scipy.spatial import cKDTree

from . import grid
from .arap import triangle_adjacency
from .bilinear import (INSIDE_TOL, bilinear_matrix, bilinear_weights, cross2, inverse_bilinear,  # noqa: F401
                       inverse_bilinear_rows, outside_amount_uv, quad_coeff_rows, quad_coeffs)
from .errors import LatticeError
from .outside import check_offsets, extrapolate, extrapolate_runs
from .validate import finite_points

__all__ = ["MAX_CELLS", "INSIDE_TOL", "Lattice", "LatticeEmbedding",
           "bilinear_weights", "inverse_bilinear"]

#: Largest number of cells a lattice built here may have.  At the paper's
#: worst case (753 cells, Table 1) this leaves more than two orders of
#: magnitude; a finer request is refused with a message asking for a larger
#: cell size.
MAX_CELLS = 250_000


# --------------------------------------------------------------------------
# Embedding
# --------------------------------------------------------------------------
class LatticeEmbedding:
    """Points expressed in a lattice: a cell and bilinear (u, v) each (§4).

    Parameters
    ----------
    cell : (N,) array_like of int
        Index of the cell of each point.
    uv : (N, 2) array_like of float
        Bilinear coordinates in that cell; outside points carry extrapolated
        coordinates (outside [0, 1]^2) that still reproduce them.
    outside : (N,) array_like of bool, optional
        True where the point lies in no cell (default: none).

    Unpacks like a tuple: ``cell, uv, outside = embedding``.
    """

    __slots__ = ("cell", "uv", "outside")

    def __init__(self, cell, uv, outside=None):
        self.cell = np.ascontiguousarray(cell, dtype=np.int64).reshape(-1)
        self.uv = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 2)
        n = len(self.cell)
        self.outside = (np.zeros(n, bool) if outside is None
                        else np.ascontiguousarray(outside, dtype=bool).reshape(-1))
        if len(self.uv) != n or len(self.outside) != n:
            raise LatticeError(f"embedding arrays disagree: {n} cells, {len(self.uv)} uv, "
                               f"{len(self.outside)} outside flags")

    @property
    def n_outside(self):
        """Number of points that lie in no cell."""
        return int(np.count_nonzero(self.outside))

    @property
    def n_points(self):
        return len(self.cell)

    def __len__(self):
        return len(self.cell)

    def __iter__(self):
        return iter((self.cell, self.uv, self.outside))

    def weights(self):
        """(N, 4) float64 bilinear weights, see :func:`bilinear_weights`."""
        return bilinear_weights(self.uv)

    def subset(self, index):
        """The embedding of ``points[index]`` (index: int array or bool mask)."""
        return LatticeEmbedding(self.cell[index], self.uv[index], self.outside[index])

    @staticmethod
    def concatenate(parts):
        """Join embeddings in one lattice, in order."""
        parts = list(parts)
        if not parts:
            return LatticeEmbedding(np.zeros(0, np.int64), np.zeros((0, 2)))
        return LatticeEmbedding(np.concatenate([p.cell for p in parts]),
                                np.concatenate([p.uv for p in parts]),
                                np.concatenate([p.outside for p in parts]))

    def __repr__(self):
        return f"LatticeEmbedding({len(self)} points, {self.n_outside} outside)"


# --------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------
#: Default cell size: the larger side of the key drawings' joint bounding box
#: divided by this (about 24 cells across the drawing).
CELLS_ACROSS = 24


def default_cell_size(drawings):
    """Cell size for new embeddings when none is given.

    Rule: the larger side of the joint bounding box of the key drawings
    (a list of :class:`~.strokes.Strokes`) divided by :data:`CELLS_ACROSS`
    (24), rounded to two significant digits (so it reads well in the UI);
    when the drawings have no extent (a single point) four times their
    largest radius, at least 1e-3; 0 without any point.
    """
    pts = [s.points for s in drawings if s.n_points]
    if not pts:
        return 0.0
    p = np.concatenate(pts)
    side = float(np.max(p.max(axis=0) - p.min(axis=0)))
    if side > 0 and np.isfinite(side):
        h = side / CELLS_ACROSS
        digits = 1 - int(np.floor(np.log10(h)))
        return float(round(h, digits))
    radii = [np.max(s.point_attrs["radius"]) for s in drawings
             if s.n_points and "radius" in s.point_attrs]
    return max(4.0 * float(max(radii)) if radii else 0.0, 1e-3)


def _check_cell_size(cell_size):
    try:
        h = float(cell_size)
    except (TypeError, ValueError):
        raise LatticeError(f"the cell size must be a number, got {cell_size!r}") from None
    if not np.isfinite(h) or h <= 0:
        raise LatticeError(f"the cell size must be a positive finite number, got {cell_size!r}")
    return h


def _origin_around(lo, hi, h):
    """:meth:`Lattice.default_origin` of points with column extremes lo, hi (2,)."""
    n = np.maximum(np.ceil((hi - lo) / h + 0.5), 1.0)
    return 0.5 * (lo + hi) - 0.5 * n * h


def _check_points(points, what="points"):
    return finite_points(points, LatticeError, what)


def _check_origin(origin):
    o = np.asarray(origin, dtype=np.float64).reshape(-1)
    if o.shape != (2,) or not np.all(np.isfinite(o)):
        raise LatticeError(f"the lattice origin must be two finite numbers, got {origin!r}")
    return o


def _check_segments(segments, n_points):
    if segments is None:
        return np.zeros((0, 2), np.int64)
    s = np.asarray(segments)
    if s.size == 0:
        return np.zeros((0, 2), np.int64)
    if s.ndim != 2 or s.shape[1] != 2 or not np.issubdtype(s.dtype, np.integer):
        raise LatticeError(f"segments must be an (M, 2) integer array, got {s.dtype} {s.shape}")
    s = s.astype(np.int64)
    if s.min() < 0 or s.max() >= n_points:
        raise LatticeError(f"segment indices must lie in 0..{n_points - 1}")
    return s


def _quad_boxes(quads):
    """Centres (C, 2), radii (C,) (largest corner distance from the centre) and
    bounding boxes lo, hi (C, 2) of quads (C, 4, 2).

    Column by column: operations on the strided (C, 2) corner views make
    numpy loop over rows of two (several times slower, the same values).
    """
    n = len(quads)
    centres, lo, hi = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    r2 = None
    for k in (0, 1):
        q0, q1, q2, q3 = quads[:, 0, k], quads[:, 1, k], quads[:, 2, k], quads[:, 3, k]
        m = centres[:, k]
        np.multiply(0.25, q0 + q1 + q2 + q3, out=m)
        d2 = [(q - m) ** 2 for q in (q0, q1, q2, q3)]
        r2 = d2 if r2 is None else [x + y for x, y in zip(r2, d2)]
        np.minimum(np.minimum(q0, q1), np.minimum(q2, q3), out=lo[:, k])
        np.maximum(np.maximum(q0, q1), np.maximum(q2, q3), out=hi[:, k])
    radius = np.sqrt(np.maximum(np.maximum(r2[0], r2[1]), np.maximum(r2[2], r2[3])))
    return centres, radius, lo, hi


# --------------------------------------------------------------------------
# Corner numbering
# --------------------------------------------------------------------------
def _number_corners(c):
    """Cells without repeats (first occurrence kept, in order), their corners
    numbered by first appearance in ``cell_corners`` read row by row.

    Returns
    -------
    cells (C, 2), cell_corners (C, 4), corner_grid (K, 2) : int64
    """
    _, first = np.unique(grid.encode(c), return_index=True)
    if len(first) != len(c):
        c = c[np.sort(first)]
    n = len(c)
    ij = (c[:, None, :] + grid.CORNER_OFFSETS[None]).reshape(-1, 2)
    _, first, inv = np.unique(grid.encode(ij), return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(first), np.int64)
    rank[order] = np.arange(len(first), dtype=np.int64)
    return c, rank[inv.reshape(-1)].reshape(n, 4), ij[first[order]]


def _number_sorted_corners(c):
    """:func:`_number_corners`' cell_corners and corner_grid for cells sorted
    by (i, j) without repeats (what the builders make and a stored lattice
    holds), on a dense table over their bounding box; None for other cells
    or a large box.

    In (i, j) order a corner is first met at the first of its cells: cell
    (i, j)'s corner (i, j) is new unless cell (i-1, j-1), (i-1, j) or
    (i, j-1) is present, (i+1, j) unless (i, j-1) is, (i+1, j+1) always,
    (i, j+1) unless (i-1, j) or (i-1, j+1) is; the new corners, read row by
    row, are numbered in turn.  No sort.
    """
    n = len(c)
    k = grid.encode(c)
    if n > 1 and not np.all(k[1:] > k[:-1]):
        return None
    i0, j0 = int(c[0, 0]) - 1, int(c[:, 1].min()) - 1
    w, h = int(c[-1, 0]) - i0 + 2, int(c[:, 1].max()) - j0 + 2
    if w * h > 4 * n + 65536:
        return None
    flat = (c[:, 0] - i0) * h + (c[:, 1] - j0)
    occ = np.zeros(w * h, bool)
    occ[flat] = True
    left = np.take(occ, flat - h)
    below = np.take(occ, flat - 1)
    new = np.empty((n, 4), bool)
    new[:, 0] = ~(left | below | np.take(occ, flat - h - 1))
    new[:, 1] = ~below
    new[:, 2] = True
    new[:, 3] = ~(left | np.take(occ, flat - h + 1))
    at = (flat[:, None] + np.array([0, h, h + 1, 1])).reshape(-1)   # corners in the same table
    first = at[new.reshape(-1)]
    ids = np.empty(w * h, np.int64)
    ids[first] = np.arange(len(first), dtype=np.int64)
    return (np.take(ids, at).reshape(n, 4),
            np.stack([first // h + i0, first % h + j0], axis=1))


# --------------------------------------------------------------------------
# Lattice
# --------------------------------------------------------------------------
class Lattice:
    """A square lattice of edge-connected cells (§4, §6 "Strokes & lattices").

    Parameters
    ----------
    cells : (C, 2) array_like of int
        Grid coordinates (i, j) of the cells; duplicates are dropped keeping
        the first occurrence, and the order is kept (so a stored lattice
        rebuilt from its cells has the same cell and corner indices).
    cell_size : float
        Side h of a cell, > 0.
    origin : (2,) array_like of float
        Position of grid point (0, 0).

    Attributes
    ----------
    cell_size : float
    origin : (2,) float64
    cells : (C, 2) int64
    corner_grid : (K, 2) int64
        Integer grid coordinates of the corners, numbered by first
        appearance in ``cell_corners``.
    corners : (K, 2) float64
        Rest positions V0 = ``origin + cell_size * corner_grid``.
    cell_corners : (C, 4) int64
        Corners (i,j), (i+1,j), (i+1,j+1), (i,j+1) of each cell (CCW).
    triangles : (2C, 3) int64
        [c0, c1, c2] and [c0, c2, c3] of each cell (both CCW), rows 2c, 2c+1.

    All arrays are read-only; a lattice is a value.  The constructor does not
    require connectivity (see :meth:`is_connected`); the builders guarantee it.

    Examples
    --------
    >>> lat = Lattice([[0, 0], [1, 0]], 1.0)
    >>> lat.n_cells, lat.n_corners
    (2, 6)
    >>> lat.cell_corners.tolist()
    [[0, 1, 2, 3], [1, 4, 5, 2]]
    """

    def __init__(self, cells, cell_size, origin=(0.0, 0.0)):
        h = _check_cell_size(cell_size)
        o = _check_origin(origin)
        c = grid.check_cells(cells)
        if len(c) == 0:
            raise LatticeError("a lattice needs at least one cell")
        numbered = _number_sorted_corners(c)
        if numbered is None:
            c, cell_corners, corner_grid = _number_corners(c)
        else:
            cell_corners, corner_grid = numbered
        n = len(c)
        tri = np.empty((2 * n, 3), np.int64)
        tri[0::2] = cell_corners[:, [0, 1, 2]]
        tri[1::2] = cell_corners[:, [0, 2, 3]]
        self.cell_size = h
        self.origin = o
        self.cells = c
        self.corner_grid = corner_grid
        self.corners = o + h * corner_grid.astype(np.float64)
        self.cell_corners = cell_corners
        self.triangles = tri
        for arr in (self.origin, self.cells, self.corner_grid, self.corners,
                    self.cell_corners, self.triangles):
            arr.flags.writeable = False
        self._cache = {}

    # -- sizes ---------------------------------------------------------------
    @property
    def n_cells(self):
        return len(self.cells)

    @property
    def n_corners(self):
        return len(self.corners)

    @property
    def n_triangles(self):
        return len(self.triangles)

    def __repr__(self):
        return (f"Lattice({self.n_cells} cells, {self.n_corners} corners, "
                f"cell_size={self.cell_size:g}, origin=({self.origin[0]:g}, {self.origin[1]:g}))")

    def equals(self, other):
        """Exact equality of cell size, origin and cells (in order)."""
        return (isinstance(other, Lattice) and self.cell_size == other.cell_size
                and np.array_equal(self.origin, other.origin)
                and np.array_equal(self.cells, other.cells))

    # -- cached structures ---------------------------------------------------
    def _index(self):
        if "index" not in self._cache:
            self._cache["index"] = grid.CellIndex(self.cells)
        return self._cache["index"]

    def find_cells(self, ij):
        """Index of grid cells in this lattice.

        Parameters
        ----------
        ij : (N, 2) array_like of int
            Grid coordinates.

        Returns
        -------
        (N,) int64
            Row in :attr:`cells`, or -1 where the lattice has no such cell.
        """
        return self._index().find(np.asarray(ij, dtype=np.int64).reshape(-1, 2))

    def grid_coords(self, points):
        """(N, 2) float64 ``(points - origin) / cell_size`` (grid units)."""
        return grid.to_grid(np.asarray(points, dtype=np.float64).reshape(-1, 2), self.origin,
                            self.cell_size)

    def cell_centers(self, V=None):
        """(C, 2) float64 mean of each cell's four corners (rest if V is None)."""
        V = self.corners if V is None else self._check_V(V)
        return V[self.cell_corners].mean(axis=1)

    def triangle_areas(self, V=None):
        """(2C,) float64 signed areas of :attr:`triangles` (positive = CCW).

        In the rest lattice every entry is ``cell_size**2 / 2`` (the weights
        W of Appendix A).
        """
        V = self.corners if V is None else self._check_V(V)
        a, b, c = (V[self.triangles[:, k]] for k in range(3))
        return 0.5 * cross2(b - a, c - a)

    def bounds(self, V=None):
        """(2, 2) float64 ``[[xmin, ymin], [xmax, ymax]]`` of the corners."""
        V = self.corners if V is None else self._check_V(V)
        return np.stack([V.min(axis=0), V.max(axis=0)])

    def edges(self, diagonals=False):
        """Unique lattice edges.

        Parameters
        ----------
        diagonals : bool
            Also include each cell's triangulation diagonal (c0, c2).

        Returns
        -------
        (E, 2) int64
            Corner index pairs ``(a, b)`` with ``a < b``, in order of first
            appearance (cell by cell: sides c0c1, c1c2, c2c3, c3c0[, c0c2]).
        """
        cc = self.cell_corners
        pairs = [cc[:, [0, 1]], cc[:, [1, 2]], cc[:, [2, 3]], cc[:, [3, 0]]]
        if diagonals:
            pairs.append(cc[:, [0, 2]])
        e = np.stack(pairs, axis=1).reshape(-1, 2)
        e = np.sort(e, axis=1)
        key = e[:, 0] * self.n_corners + e[:, 1]
        _, first = np.unique(key, return_index=True)
        return e[np.sort(first)]

    def triangle_neighbors(self):
        """Pairs of triangles sharing an edge (for the ARAP module, §5/App. A).

        Returns
        -------
        (E, 2) int64
            Triangle index pairs ``(s, t)`` with ``s < t``, sorted; each
            interior edge (cell sides between two cells and cell diagonals)
            appears once.  In a square lattice an edge has at most two
            triangles.
        """
        if "tri_nb" not in self._cache:
            pairs = triangle_adjacency(self.triangles)
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
            pairs.flags.writeable = False
            self._cache["tri_nb"] = pairs
        return self._cache["tri_nb"]

    def cell_neighbors(self):
        """(P, 2) int64 pairs of edge-adjacent cells ``(a, b)``, a's right or top neighbour b."""
        return grid.adjacent_pairs(self.cells, self._index())

    def components(self):
        """Edge-connected components of the cells.

        Returns
        -------
        (C,) int64
            Component label of each cell, numbered 0.. by first cell.
        """
        if "components" not in self._cache:
            self._cache["components"] = grid.components(self.cells, self._index())
        return self._cache["components"][0].copy()

    @property
    def n_components(self):
        self.components()
        return self._cache["components"][1]

    def is_connected(self):
        """True when all cells are joined through shared edges (§6)."""
        return self.n_components == 1

    # -- builders ------------------------------------------------------------
    @staticmethod
    def default_origin(points, cell_size):
        """Origin that centres the drawing in the grid with a margin.

        Rule: along each axis the drawing's extent w is covered by
        ``n = ceil(w / h + 1/2)`` cells (at least one) centred on the
        drawing's bounding box, so there is a margin of at least h/4 between
        the drawing and the outer grid lines on every side.  Points on an
        inner grid line belong to the cells on both sides of it.

        Parameters
        ----------
        points : (N, 2) array_like of float, N >= 1
        cell_size : float

        Returns
        -------
        (2,) float64
        """
        h = _check_cell_size(cell_size)
        p = _check_points(points)
        if len(p) == 0:
            raise LatticeError("there are no points to place a lattice around")
        return _origin_around(grid.column_min(p), grid.column_max(p), h)

    @classmethod
    def from_strokes(cls, strokes, cell_size, origin=None, fill_holes=True,
                     max_cells=MAX_CELLS, connect=True):
        """Axis-aligned lattice covering every stroke segment (§4, §6).

        Parameters
        ----------
        strokes : core.strokes.Strokes
            Segments come from ``strokes.segments()`` (cyclic strokes
            closed); one-point strokes claim the cell they lie in.
        cell_size : float
            Cell side h (the §6 "adjustable cell size").
        origin : (2,) array_like of float, optional
            Grid origin; default :meth:`default_origin`.
        fill_holes : bool
            Add the empty cells enclosed by the lattice.
        max_cells : int
            Refuse (LatticeError) lattices with more cells.
        connect : bool
            Join components with paths of cells (on by default: §6 requires
            connected lattices; off only for inspection).

        Returns
        -------
        Lattice
            Cells sorted by (i, j).

        Raises
        ------
        LatticeError
            No point, non-finite coordinates, bad cell size, too many cells.
        """
        pts = getattr(strokes, "points", None)
        if pts is None or not hasattr(strokes, "segments"):
            raise LatticeError("from_strokes expects a Strokes object")
        h = _check_cell_size(cell_size)
        p = _check_points(pts)
        if len(p) == 0:
            raise LatticeError("there are no stroke points to build a lattice around")
        # a Strokes' segments index its points by construction: no check; the
        # points no segment uses are those of one-point strokes
        isolated = np.zeros(len(p), bool)
        isolated[strokes.offsets[:-1][np.diff(strokes.offsets) == 1]] = True
        return cls._built(p, strokes.segments(), h, origin, fill_holes, max_cells, connect, isolated)

    @classmethod
    def from_points(cls, points, segments, cell_size, origin=None, fill_holes=True,
                    max_cells=MAX_CELLS, connect=True):
        """Axis-aligned lattice covering explicit segments and points (§6).

        Parameters
        ----------
        points : (N, 2) array_like of float
        segments : (M, 2) array_like of int or None
            Point index pairs; every cell a segment crosses is claimed
            (exact supercover, see :func:`grid.traverse`).  Points used by no
            segment claim the cell they lie in.
        cell_size, origin, fill_holes, max_cells, connect
            As in :meth:`from_strokes`.

        Returns
        -------
        Lattice
        """
        h = _check_cell_size(cell_size)
        p = _check_points(points)
        if len(p) == 0:
            raise LatticeError("there are no stroke points to build a lattice around")
        seg = _check_segments(segments, len(p))
        return cls._built(p, seg, h, origin, fill_holes, max_cells, connect)

    @classmethod
    def _built(cls, p, seg, h, origin, fill_holes, max_cells, connect, isolated=None):
        """:meth:`from_points` on checked points p (N >= 1), segments and cell
        size; ``isolated`` (N,) bool marks the points no segment uses (found
        from the segments when None)."""
        lo, hi = grid.column_min(p), grid.column_max(p)
        o = _origin_around(lo, hi, h) if origin is None else _check_origin(origin)
        q = grid.to_grid(p, o, h)
        # (x - o) / h is monotone in x: the columns' extremes of q without a pass over q
        bounds = ((lo - o) / h, (hi - o) / h)
        if connect:
            grid.check_extent(q, h, max_cells, bounds=bounds)
        if max(-float(bounds[0].min()), float(bounds[1].max())) > grid.COORD_LIMIT - 2:
            raise LatticeError(
                f"the points lie more than {grid.COORD_LIMIT:,} cells from the lattice origin; "
                f"use a larger cell size or an origin nearer the drawing")
        if isolated is None:
            isolated = np.ones(len(p), bool)
            isolated[seg.reshape(-1)] = False
        keys = grid.covered_cells(q, seg, isolated, h, max_cells, False, bounds=bounds)
        cells = grid.build(grid.decode(keys), h, max_cells, connect, fill_holes)
        return cls(cells, h, o)

    # -- adding cells ("add contiguous empty cells", §6) -----------------------
    def with_cells(self, extra_cells, max_cells=MAX_CELLS):
        """This lattice plus the given cells.

        Parameters
        ----------
        extra_cells : (A, 2) array_like of int
            Grid cells to add; those already present are ignored.
        max_cells : int

        Returns
        -------
        Lattice
            Its first ``n_cells`` cells and first ``n_corners`` corners are
            this lattice's, in the same order (arrays keyed by corner can be
            extended); new cells follow in the given order.

        Raises
        ------
        LatticeError
            Some added cell is not edge-connected to this lattice (through
            the other added cells), or the result has too many cells.
        """
        extra = grid.check_cells(extra_cells)
        if len(extra) == 0:
            return self
        new = extra[self.find_cells(extra) < 0]
        if len(new) == 0:
            return self
        _, first = np.unique(grid.encode(new), return_index=True)
        new = new[np.sort(first)]
        if self.n_cells + len(new) > max_cells:
            raise grid.too_many_cells(self.n_cells + len(new), self.cell_size, max_cells)
        union = np.concatenate([self.cells, new])
        labels, _ = grid.components(union)
        reached = np.zeros(labels.max() + 1, bool)
        reached[labels[:self.n_cells]] = True
        lost = ~reached[labels[self.n_cells:]]
        if np.any(lost):
            i, j = new[np.flatnonzero(lost)[0]]
            raise LatticeError(
                f"{int(lost.sum())} of the {len(new)} added cells are not edge-connected to the "
                f"lattice (e.g. cell ({i}, {j})); add cells that share an edge with it, or use "
                f"with_rect(..., connect=True)")
        return Lattice(union, self.cell_size, self.origin)

    def with_joined_cells(self, extra_cells, max_cells=MAX_CELLS):
        """This lattice plus some grid cells, joined to it by the shortest paths of
        cells where they do not touch it (old cells and corners first, as
        :meth:`with_cells`); the brush of §6's "add contiguous empty cells"."""
        return self._extended(grid.check_cells(extra_cells), True, False, max_cells)

    def without_cells(self, rows):
        """This lattice less some of its cells (§6 "Strokes & lattices": adjustable lattices).

        Parameters
        ----------
        rows : (R,) array_like of int
            Rows of :attr:`cells` to drop.

        Returns
        -------
        lattice : Lattice
            The other cells in their order (same origin and cell size).
        corner_map : (K',) int64
            This lattice's index of each of its corners (arrays keyed by
            corner are carried as ``V[corner_map]``).

        Raises
        ------
        LatticeError
            No cell would be left, or the cells left are not edge-connected.
        """
        drop = np.zeros(self.n_cells, bool)
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if len(rows) and (rows.min() < 0 or rows.max() >= self.n_cells):
            raise LatticeError(f"cell rows must lie in 0..{self.n_cells - 1}")
        drop[rows] = True
        if drop.all():
            raise LatticeError("a lattice needs at least one cell; every cell would go")
        rest = Lattice(self.cells[~drop], self.cell_size, self.origin)
        if not rest.is_connected():
            raise LatticeError(f"removing these {int(drop.sum())} cells would split the lattice in "
                               f"{rest.n_components} parts; a lattice must stay edge-connected")
        index = grid.CellIndex(self.corner_grid)   # corners as grid points: same lookup
        return rest, index.find(rest.corner_grid)

    def cells_in_rect(self, lo, hi, max_cells=MAX_CELLS):
        """Grid cells of this lattice's grid overlapping a rectangle.

        Parameters
        ----------
        lo, hi : (2,) array_like of float
            Opposite corners of the rectangle in drawing coordinates (any order).

        Returns
        -------
        (R, 2) int64
            Every cell whose square overlaps the rectangle (a degenerate
            rectangle gives the cells containing it), sorted by (j, i);
            whether already in the lattice or not.
        """
        a, b = _check_points(np.stack([np.ravel(lo), np.ravel(hi)]), "rectangle corners")
        qa, qb = self.grid_coords(np.minimum(a, b))[0], self.grid_coords(np.maximum(a, b))[0]
        if np.any(np.abs(np.concatenate([qa, qb])) > grid.COORD_LIMIT - 2):
            raise LatticeError("the rectangle lies too far from the lattice for this cell size")
        i0, j0 = np.floor(qa).astype(np.int64)
        i1 = max(int(np.ceil(qb[0])) - 1, int(i0))
        j1 = max(int(np.ceil(qb[1])) - 1, int(j0))
        count = (i1 - i0 + 1) * (j1 - j0 + 1)
        if count > max_cells:
            raise grid.too_many_cells(int(count), self.cell_size, max_cells)
        jj, ii = np.mgrid[j0:j1 + 1, i0:i1 + 1]
        return np.stack([ii.ravel(), jj.ravel()], axis=1).astype(np.int64)

    def with_rect(self, lo, hi, connect=True, fill_holes=False, max_cells=MAX_CELLS):
        """This lattice plus every cell of a rectangle (§6 "add contiguous empty cells").

        Parameters
        ----------
        lo, hi : (2,) array_like of float
            Rectangle corners in drawing coordinates.
        connect : bool
            Join the rectangle to the lattice with a path of cells when they
            do not touch (else raise LatticeError, as :meth:`with_cells`).
        fill_holes : bool
            Also add the empty cells the new cells enclose.
        max_cells : int

        Returns
        -------
        Lattice
            Old cells and corners first (see :meth:`with_cells`).
        """
        rect = self.cells_in_rect(lo, hi, max_cells)
        if not connect and not fill_holes:
            return self.with_cells(rect, max_cells)
        return self._extended(rect, connect, fill_holes, max_cells)

    def with_points(self, points, segments=None, connect=True, fill_holes=True,
                    max_cells=MAX_CELLS):
        """This lattice extended to cover more segments/points (§4.1, §6).

        New strokes drawn at the start key of an embedding make its lattice
        grow ("trivially extended to cover the new strokes", §4.1); the old
        cells and corners keep their indices (see :meth:`with_cells`).

        Parameters
        ----------
        points : (N, 2) array_like of float
        segments : (M, 2) array_like of int or None
        connect, fill_holes, max_cells
            As in :meth:`from_points`.

        Returns
        -------
        Lattice
        """
        p = _check_points(points)
        if len(p) == 0:
            return self
        seg = _check_segments(segments, len(p))
        q = self.grid_coords(p)
        if connect:
            grid.check_extent(q, self.cell_size, max_cells, self.corner_grid)
        if np.any(np.abs(q) > grid.COORD_LIMIT - 2):
            raise LatticeError("the points lie too far from the lattice for this cell size")
        isolated = np.ones(len(p), bool)
        isolated[seg.reshape(-1)] = False
        # when connecting, the size lower bound uses the extent of lattice + points
        keys = grid.covered_cells(q, seg, isolated, self.cell_size, max_cells, connect,
                              extent_points=self.corner_grid if connect else None)
        return self._extended(grid.decode(keys), connect, fill_holes, max_cells)

    def with_strokes(self, strokes, connect=True, fill_holes=True, max_cells=MAX_CELLS):
        """:meth:`with_points` for a :class:`~core.strokes.Strokes`."""
        return self.with_points(strokes.points, strokes.segments(), connect=connect,
                                fill_holes=fill_holes, max_cells=max_cells)

    def _extended(self, seed, connect, fill_holes, max_cells):
        cells = grid.grow(self.cells, seed, self.cell_size, max_cells, connect, fill_holes)
        if len(cells) == self.n_cells:
            return self
        if not connect:
            return self.with_cells(cells[self.n_cells:], max_cells)
        return Lattice(cells, self.cell_size, self.origin)

    # -- embedding (§4, Appendix A) ------------------------------------------
    def _check_V(self, V):
        V = np.asarray(V, dtype=np.float64)
        if V.ndim != 2 or V.shape[0] != self.n_corners:
            raise LatticeError(f"corner positions must be a ({self.n_corners}, d) array, "
                               f"got shape {V.shape}")
        if not np.all(np.isfinite(V)):
            raise LatticeError("corner positions have NaN or infinite coordinates")
        return V

    def embed(self, points):
        """Embed points in the rest (axis-aligned) lattice (§4).

        The cell is found by flooring grid coordinates and a binary search on
        sorted cell keys; (u, v) is the fractional part.  A point within
        :data:`INSIDE_TOL` of a border goes to a neighbouring cell that owns
        that border when the floored cell is absent.  A point in no cell is
        flagged ``outside`` and given the cell with the nearest centre, with
        extrapolated (u, v) — :meth:`apply` still returns it exactly.

        Parameters
        ----------
        points : (N, 2) array_like of float

        Returns
        -------
        LatticeEmbedding
        """
        p = _check_points(points)
        n = len(p)
        if n == 0:
            return LatticeEmbedding(np.zeros(0, np.int64), np.zeros((0, 2)))
        q = self.grid_coords(p)
        f = np.floor(q)
        cell = self._index().find_floored(f)
        miss = np.flatnonzero(cell < 0)
        if len(miss):
            ij = np.clip(f[miss], -(1 << 31), 1 << 31).astype(np.int64)
            frac = q[miss] - f[miss]
            lo_x, hi_x = frac[:, 0] <= INSIDE_TOL, frac[:, 0] >= 1 - INSIDE_TOL
            lo_y, hi_y = frac[:, 1] <= INSIDE_TOL, frac[:, 1] >= 1 - INSIDE_TOL
            any_x = np.ones(len(miss), bool)
            for dx, cx in ((0, any_x), (-1, lo_x), (1, hi_x)):
                for dy, cy in ((0, any_x), (-1, lo_y), (1, hi_y)):
                    if dx == 0 and dy == 0:
                        continue
                    todo = (cell[miss] < 0) & cx & cy
                    if np.any(todo):
                        cell[miss[todo]] = self.find_cells(ij[todo] + np.array([dx, dy]))
        outside = cell < 0
        if np.any(outside):
            if "centre_tree" not in self._cache:
                self._cache["centre_tree"] = cKDTree(self.cells + 0.5)
            tree = self._cache["centre_tree"]
            _, nearest = tree.query(grid.clip_for_query(q[outside], tree), k=1)
            cell[outside] = nearest
        uv = q - np.take(self.cells, cell, axis=0)   # take: ~5x faster than cells[cell]
        return LatticeEmbedding(cell, uv, outside)

    def embed_deformed(self, points, V, offsets=None):
        """Embed points in the lattice deformed to corner positions V (§4, App. A).

        Candidate cells of each point are the cells whose deformed bounding
        box (widened by a rounding slack) holds it, found through a grid
        hash of the boxes (:func:`grid.box_candidates`; no tree, no loop over
        points).  In each candidate the (u, v) come from inverse bilinear
        interpolation [Qui10] (both roots, Newton-polished, see
        :func:`inverse_bilinear`), accepted when in ``[-tol, 1 + tol]^2`` with
        ``tol = INSIDE_TOL``.  Among accepting cells the one where the point
        is deepest inside wins, ties going to the lower cell index (folded
        lattices may hold a point in several cells).  A cell's bilinear image
        of the unit square lies in the convex hull of its corners, so the
        boxes miss no accepting cell.

        A point in no cell is flagged ``outside``; among its nearest cells
        (by deformed centre) the one whose extended bilinear map reaches it
        with (u, v) closest to the unit square is used, so :meth:`apply`
        reproduces it.  Should no nearby cell's extension reach it (possible
        only next to strongly non-parallelogram cells), the nearest cell and
        the Newton least-squares (u, v) are kept.

        With ``offsets`` the points are strokes, and the cells of each run of
        consecutive outside points of a stroke are chosen together
        (:func:`.outside.extrapolate_runs`): near cells whose extensions agree, so
        the run moves with the lattice as one piece.  Chosen one by one, two
        consecutive points may take cells that meet in the deformed lattice
        but lie apart at rest (two prongs of a squeezed tail); as the
        lattice moves between key and rest those cells part, and the stroke
        zig-zags.  Inside points are embedded as without offsets.

        Cost: the candidates come from a grid hash of the boxes (about 1.5
        boxes a point), not from tree radius queries (several times
        slower); points outside every cell cost more
        (:func:`.outside.extrapolate`: nearest cells by centre, 8 then 64; with
        ``offsets``, one vectorized step per position in the longest run:
        the squash benchmark's end key, 1,517 points of which 394 outside,
        takes 6 ms instead of 2.5 ms, a 20,000-point stroke wholly outside
        1.1 s instead of 0.04 s).  Times: ``docs/performance.md``.

        Parameters
        ----------
        points : (N, 2) array_like of float
        V : (K, 2) array_like of float
            Deformed corner positions.
        offsets : (S + 1,) array_like of int, optional
            Stroke offsets of the points (``Strokes.offsets``) when they are
            strokes; without them every outside point is extrapolated on
            its own (loose points: lattice corners, a picked point).

        Returns
        -------
        LatticeEmbedding
        """
        p = _check_points(points)
        V = self._check_V(V)
        if offsets is not None:
            offsets = check_offsets(offsets, len(p))
        if V.shape[1] != 2:
            raise LatticeError(f"corner positions must be ({self.n_corners}, 2), got {V.shape}")
        n = len(p)
        if n == 0:
            return LatticeEmbedding(np.zeros(0, np.int64), np.zeros((0, 2)))
        quads = np.take(V, self.cell_corners, axis=0)         # (C, 4, 2)
        rows = quad_coeff_rows(quads)                           # (12, C)
        co = rows.T                                             # (C, 12), no copy
        centres, radius, lo, hi = _quad_boxes(quads)
        slack = 1e-9 * max(float(np.abs(V).max()), float(radius.max()), 1e-300)
        lo -= slack
        hi += slack
        pi, ci = grid.box_candidates(p, lo, hi)
        cell = np.full(n, -1, np.int64)
        uv = np.full((n, 2), np.nan)
        if len(pi):
            c = np.take(rows, ci, axis=1)                          # (12, pairs) rows
            hx = np.take(p[:, 0], pi)
            hx -= c[0]
            hy = np.take(p[:, 1], pi)
            hy -= c[1]
            u, v, ok = inverse_bilinear_rows(hx, hy, c)
            del c, hx, hy                    # (12 + 2) x pairs floats: a smaller peak for what follows
            inside = np.flatnonzero(ok & (outside_amount_uv(u, v) <= INSIDE_TOL))
            pi, ci, u, v = pi[inside], ci[inside], u[inside], v[inside]
            # most points are accepted by one cell; only the others need ranking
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
            if offsets is None:
                idx = np.flatnonzero(outside)
                cell[idx], uv[idx] = extrapolate(self.n_cells, p[idx], co, cKDTree(centres))
            else:
                extrapolate_runs(self.cells, p, outside, offsets, cell, uv, co, cKDTree(centres))
        return LatticeEmbedding(cell, uv, outside)

    def apply(self, embedding, V=None):
        """Positions of embedded points in a lattice with corners V (§4, Fig. 2).

        Parameters
        ----------
        embedding : LatticeEmbedding
        V : (K, d) array_like of float, optional
            Corner positions (default: the rest corners V0).

        Returns
        -------
        (N, d) float64
            ``sum_k w_k(u, v) V[cell_corners[cell, k]]``.
        """
        V = self.corners if V is None else self._check_V(V)
        idx = self._checked_cells(embedding)
        w = bilinear_weights(embedding.uv)
        return np.einsum("nk,nkd->nd", w, V[self.cell_corners[idx]])

    def bilinear_matrix(self, embedding):
        """Sparse bilinear interpolation matrix B with ``B @ V == apply(embedding, V)``.

        Each row holds the four weights of Appendix A's constraint row C_p.

        Parameters
        ----------
        embedding : LatticeEmbedding

        Returns
        -------
        scipy.sparse.csr_matrix, shape (N, K), float64
            Exactly 4 stored entries per row (a weight may be 0).
        """
        idx = self._checked_cells(embedding)
        return bilinear_matrix(self.cell_corners, idx, embedding.uv, self.n_corners)

    def _checked_cells(self, embedding):
        if not isinstance(embedding, LatticeEmbedding):
            raise LatticeError("expected a LatticeEmbedding")
        idx = embedding.cell
        if len(idx) and (idx.min() < 0 or idx.max() >= self.n_cells):
            raise LatticeError(f"embedding refers to cell {int(idx.max())} but the lattice has "
                               f"{self.n_cells} cells; it was made for another lattice")
        return idx

