# SPDX-License-Identifier: GPL-3.0-or-later
"""Edits of an embedding's lattice after it is built (§6 "Strokes & lattices", SPEC F1).

§6: "We provide an additional tool to add contiguous empty cells inside an
embedding, which is particularly useful to fill in lattices (enforcing
their rigidity through interpolation), or to provide support for
constraints away from strokes. The size of lattice cells may also be
adjusted to capture fine details."  Here, as methods of
:class:`~.animation.LayerAnimation` (mixed into it):

- :meth:`LatticeEdits.edit_cells` — a brush over the rest lattice (the
  start key's axis-aligned grid) adds cells (kept edge-connected), removes
  cells (never ones carrying strokes at any key, which would break F1's
  coverage, nor ones holding a constraint) or fills the holes it touches.
  The lattice keeps its key deformations: old corners keep their positions
  at every key, new corners are placed there as rigidly as possible (the
  warp tool's ARAP solve with every old corner held, started from the
  nearest cell's extended bilinear map).
- :meth:`LatticeEdits.set_cell_size` — the lattice rebuilt at another cell
  size over what the old one covered (start-key strokes, cells, constraint
  points), the old transformation carried to it: each new corner goes where
  the old lattice's map takes it at every key.
- :meth:`LatticeEdits.rest_location` — a point seen at a frame, taken back
  to the start key (where the brush works).
- :meth:`LatticeEdits.remove_motion` — an embedding's motion removed, its
  strokes static again (or gone with it).
- :meth:`LatticeEdits.evaluate_visible` — :meth:`~.evaluation.Evaluation.evaluate`
  leaving some embeddings out (the preview's hide / solo; display only:
  a hidden leader still leads its followers).

Every edit builds a new embedding and installs it; a refused edit raises
:class:`~.errors.AnimationError` and changes nothing.
"""

import numpy as np

from . import grid
from .edits import _as_animation_error, _with_endpoints
from .arap import BilinearConstraints
from .bilinear import bilinear_weights
from .errors import AnimationError
from .lattice import MAX_CELLS, Lattice
from .strokes import Strokes
from .warp import arap_deform

__all__ = ["LatticeEdits", "CELL_MODES", "shrunk_to_strokes"]

#: Modes of :meth:`LatticeEdits.edit_cells`.
CELL_MODES = ("ADD", "REMOVE", "FILL")


def _disk_cells(lattice, centers, radius):
    """(R, 2) int64 grid cells of ``lattice``'s grid whose square meets a disk of
    ``radius`` around any of ``centers`` (N, 2) (rest coordinates; a radius 0
    gives the cell holding each centre)."""
    h = lattice.cell_size
    q = lattice.grid_coords(centers)
    r = float(radius) / h
    if np.any(np.abs(q) + r > grid.COORD_LIMIT - 2):
        raise AnimationError("the brush lies too far from the lattice for this cell size")
    n = int(np.ceil(r)) + 1
    di, dj = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
    offsets = np.stack([di.ravel(), dj.ravel()], axis=1)
    base = np.floor(q).astype(np.int64)
    cand = (base[:, None, :] + offsets[None]).reshape(-1, 2)
    centre = np.repeat(q, len(offsets), axis=0)
    # distance from the centre to the nearest point of the candidate's square
    d = np.maximum(np.maximum(cand - centre, centre - (cand + 1)), 0.0)
    near = np.hypot(d[:, 0], d[:, 1]) <= r
    cells = cand[near]
    if len(cells) > MAX_CELLS:
        raise grid.too_many_cells(len(cells), h, MAX_CELLS)
    return grid.decode(np.unique(grid.encode(cells)))


def _carried_corners(old, new_corners, keys):
    """(K_new, 2) corners of each key for rest points ``new_corners`` (M, 2): where
    the old lattice's map at that key takes them (extended outside it by the
    nearest rest cell's bilinear map)."""
    carrier = old.embed(new_corners)
    return [old.apply(carrier, k.V) for k in keys]


def _extended_keys(old, new, keys):
    """Key corners of ``new`` (``old``'s cells and corners a prefix, more cells added).

    Old corners keep their position at every key. The new corners are placed
    as rigidly as possible: at each key the added cells are deformed by the
    warp tool's ARAP solve (:func:`.warp.arap_deform`, §4.1) towards their
    rest shape with every old corner they touch held where that key has it,
    starting from the nearest cell's extended bilinear map. Only the added
    cells' triangles enter the solve: a triangle of an old cell has all its
    corners held, so its energy cannot change. So a large brush over a bent
    lattice continues the bend instead of folding (each new corner taken
    from its nearest cell alone does fold there).
    """
    K0, C0 = old.n_corners, old.n_cells
    guesses = _carried_corners(old, new.corners[K0:], keys)
    cc = new.cell_corners[C0:]                     # the added cells
    used = np.unique(cc)
    local = np.full(new.n_corners, -1, np.int64)
    local[used] = np.arange(len(used))
    tri = local[new.triangles[2 * C0:]]
    lcc = local[cc]
    # each held (old) corner as a corner of one added cell holding it: a unit row of C
    corner = cc.reshape(-1)
    old_slot = np.flatnonzero(corner < K0)
    held, first = np.unique(corner[old_slot], return_index=True)
    pick = old_slot[first]
    weights = np.zeros((len(pick), 4))
    weights[np.arange(len(pick)), pick % 4] = 1.0
    bc = BilinearConstraints(lcc[pick // 4], weights)
    free = used[used >= K0]                         # the new corners, in index order
    rest = new.corners[used]
    areas = 0.5 * new.cell_size ** 2 * np.ones(len(tri))
    out, factor = [], None
    for i, (k, guess) in enumerate(zip(keys, guesses)):
        if i == 0:
            out.append(new.corners)
            continue
        start = np.empty((len(used), 2))
        start[local[held]] = k.V[held]
        start[local[free]] = guess[free - K0]
        V, factor = arap_deform(tri, areas, rest, bc, k.V[held], factor=factor, V_init=start)
        full = np.concatenate([k.V, guess])
        full[free] = V[local[free]]
        out.append(full)
    return out


def _stroke_cells(e):
    """(C,) bool: the cells of ``e`` that carry strokes at some key.

    Every key's strokes are taken back to the rest lattice (a start key's are
    there; a breakdown's or end key's are embedded in that key's deformed
    lattice and mapped to rest) and every cell a stroke *segment* crosses
    there counts (the coverage F1 requires).
    """
    lat = e.lattice
    carried = np.zeros(lat.n_cells, bool)
    for k in e.keys:
        s = k.strokes
        if s.n_points == 0:
            continue
        if k.kind == "START":
            rest = s.points
        else:
            rest = lat.apply(lat.embed_deformed(s.points, k.V, offsets=s.offsets))
        q = lat.grid_coords(rest)
        seg = s.segments()
        isolated = np.ones(len(q), bool)
        isolated[seg.reshape(-1)] = False
        keys = grid.covered_cells(q, seg, isolated, lat.cell_size, 50 * MAX_CELLS, connect=False)
        rows = lat.find_cells(grid.decode(keys))
        carried[rows[rows >= 0]] = True
    return carried


def _carried_to(e, new):
    """``e`` on lattice ``new`` (same grid), keeping its motion: each new corner
    goes, at every key, where the old lattice's map takes it; constraints keep
    their points, flags and trajectories (endpoints set on the carried points)."""
    old = e.lattice
    Vs = _carried_corners(old, new.corners, e.keys)
    keys = [k.replace(V=new.corners if i == 0 else V) for i, (k, V) in enumerate(zip(e.keys, Vs))]
    cons = []
    for c in e.constraints:
        pe = new.embed(np.reshape(e.constraint_position(c, old.corners), (1, 2)))
        c2 = c.replace(cell=int(pe.cell[0]), uv=pe.uv[0])
        idx, w = new.cell_corners[c2.cell], bilinear_weights(c2.uv[None])[0]
        tr = [_with_endpoints(t, w @ keys[s].V[idx], w @ keys[s + 1].V[idx])
              for s, t in enumerate(c.trajectories)]
        cons.append(c2.replace(trajectories=tr))
    return e.replace(lattice=new, keys=keys, constraints=cons)


def shrunk_to_strokes(e, drawn):
    """``e`` whose start key lost strokes, on a lattice rebuilt over what it still holds.

    The new lattice (same grid) covers its start-key strokes, the cells its
    other keys' strokes cross (F1 coverage), the cells the artist added with
    Edit Cells — those of the lattice that one built over ``drawn`` (the
    start key's strokes before) lacks — and its constraint points; its motion
    is carried as :meth:`LatticeEdits.set_cell_size` does (§6).

    Parameters
    ----------
    e : Embedding
        With its remaining start-key strokes.
    drawn : Strokes
        Its start-key strokes before (what its lattice was built over).
    """
    old = e.lattice
    h = old.cell_size
    with _as_animation_error():
        base = Lattice.from_strokes(drawn, h, origin=old.origin)
        have = {tuple(c) for c in base.cells.tolist()}
        added = np.array([c not in have for c in map(tuple, old.cells.tolist())], bool)
        keep = added | _stroke_cells(e)
        points = [old.origin + h * (old.cells[keep] + 0.5)]
        points += [np.reshape(e.constraint_position(c, old.corners), (1, 2)) for c in e.constraints]
        new = Lattice.from_strokes(e.keys[0].strokes, h, origin=old.origin)
        new = new.with_points(np.concatenate(points), fill_holes=True)
    return _carried_to(e, new)


class LatticeEdits:
    """The lattice edits of :class:`~.animation.LayerAnimation` (§6 "Strokes & lattices")."""

    #: What New Embedding does to the embedding it separates strokes from (``Edits.separate_strokes``).
    _shrunk_to_strokes = staticmethod(shrunk_to_strokes)

    def rest_location(self, eid, location, frame=None):
        """(2,) start-key position of a point seen at ``frame`` (default: the start key).

        The point is embedded in the embedding's lattice as shown at that
        frame (inverse bilinear, extrapolated outside the lattice by the
        nearest cell) and mapped to the rest lattice.
        """
        e = self.embedding(eid)
        p = np.asarray(location, dtype=np.float64).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise AnimationError("a location is two finite coordinates")
        if frame is None or frame == e.start_frame:
            return p
        s = e.segment_at(frame)
        if s is None:
            if frame != e.end_frame:
                raise AnimationError(f"embedding {eid} is not shown at frame {frame}")
            V = e.keys[-1].V
        else:
            V, _ = self.lattice_at(e, s, frame)
        return e.lattice.apply(e.lattice.embed_deformed(p[None], V))[0]

    def brush_cells(self, eid, centers, radius):
        """(R, 2) grid cells of embedding ``eid``'s grid under a brush.

        Parameters
        ----------
        centers : (N, 2) array_like of float
            Brush positions at the start key (rest coordinates).
        radius : float
            Brush radius (>= 0, drawing-plane units).
        """
        e = self.embedding(eid)
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        if len(c) == 0 or not np.all(np.isfinite(c)):
            raise AnimationError("the brush needs at least one finite position")
        r = float(radius)
        if not np.isfinite(r) or r < 0:
            raise AnimationError(f"the brush radius must be a finite number >= 0, got {radius!r}")
        return _disk_cells(e.lattice, c, r)

    def edit_cells(self, eid, mode, cells):
        """Add, remove or fill cells of an embedding's lattice (§6); returns the change.

        Parameters
        ----------
        eid : int
        mode : {'ADD', 'REMOVE', 'FILL'}
            ADD: the cells not in the lattice yet, joined to it by the
            shortest paths of cells when they do not touch it (a lattice
            stays edge-connected). REMOVE: the cells of the lattice, refused
            when one carries strokes at some key (F1: the lattice covers
            every stroke segment), holds a constraint, or when the rest would
            not be edge-connected. FILL: the holes of the lattice (empty
            cells it encloses) that the cells touch, whole.
        cells : (R, 2) array_like of int
            Grid cells (see :meth:`brush_cells`).

        Returns
        -------
        int
            Cells added (ADD, FILL) or removed (REMOVE); the edit is refused
            (AnimationError) rather than changing nothing silently.
        """
        if mode not in CELL_MODES:
            raise AnimationError(f"the cell mode must be one of {', '.join(CELL_MODES)}, got {mode!r}")
        e = self.embedding(eid)
        lat = e.lattice
        with _as_animation_error():
            cells = grid.check_cells(cells)
        if mode == "REMOVE":
            return self._remove_cells(e, cells)
        if mode == "FILL":
            holes = grid.hole_cells(lat.cells)
            if len(holes) == 0:
                raise AnimationError(f"the lattice of embedding {eid} has no hole to fill")
            labels, _ = grid.components(holes)
            hit = grid.CellIndex(holes).find(cells)
            touched = np.unique(labels[hit[hit >= 0]])
            if len(touched) == 0:
                raise AnimationError(f"no hole of embedding {eid}'s lattice is under the brush "
                                     f"({len(holes)} hole cell(s) elsewhere)")
            cells = holes[np.isin(labels, touched)]
        if len(cells) == 0 or np.all(lat.find_cells(cells) >= 0):
            raise AnimationError(f"every cell under the brush is already in embedding {eid}'s lattice")
        with _as_animation_error():
            new = lat.with_joined_cells(cells)
        keys = [k.replace(V=V) for k, V in zip(e.keys, _extended_keys(lat, new, e.keys))]
        self._install(self.boundaries, self._replace_embedding(
            self.embeddings, e.replace(lattice=new, keys=keys)))
        return new.n_cells - lat.n_cells

    def _remove_cells(self, e, cells):
        lat = e.lattice
        rows = lat.find_cells(cells)
        rows = np.unique(rows[rows >= 0])
        if len(rows) == 0:
            raise AnimationError(f"no cell of embedding {e.id}'s lattice is under the brush")
        with _as_animation_error():
            carried = np.flatnonzero(_stroke_cells(e)[rows])
        if len(carried):
            i, j = lat.cells[rows[carried[0]]]
            raise AnimationError(
                f"{len(carried)} of the {len(rows)} cells under the brush carry strokes of embedding "
                f"{e.id} (e.g. cell ({i}, {j})); a lattice must cover its strokes at every key, so no "
                "cell was removed: brush only over empty cells")
        held = [c.id for c in e.constraints if c.cell in set(rows.tolist())]
        if held:
            raise AnimationError(f"the cells under the brush hold constraint(s) {held} of embedding "
                                 f"{e.id}; remove the constraint(s) first")
        with _as_animation_error():
            new, corner_map = lat.without_cells(rows)
        keys = [k.replace(V=k.V[corner_map]) if i else k.replace(V=new.corners)
                for i, k in enumerate(e.keys)]
        cell_map = new.find_cells(lat.cells)
        cons = [c.replace(cell=int(cell_map[c.cell])) for c in e.constraints]
        self._install(self.boundaries, self._replace_embedding(
            self.embeddings, e.replace(lattice=new, keys=keys, constraints=cons)))
        return len(rows)

    def set_cell_size(self, eid, cell_size):
        """Rebuild an embedding's lattice at another cell size (§6), keeping its motion.

        The new lattice (same grid origin) covers the start key's strokes
        (every segment, holes filled), what the old cells covered (sampled
        inside each old cell at most half a cell of either size apart) and
        the constraint points. Each new corner is embedded in the old rest
        lattice and goes, at every key, where the old lattice's map takes
        it (outside the old cells: the nearest cell's map, extended).
        Constraints keep their points and trajectories (endpoints set on
        the carried points). Key strokes are kept as they are; breakdown and
        end strokes are embedded in the new key lattices. Returns the new
        cell count.
        """
        e = self.embedding(eid)
        old = e.lattice
        if e.keys[0].strokes.n_points == 0:
            raise AnimationError(f"embedding {eid} holds no stroke at its start key (frame "
                                 f"{e.start_frame}): draw there first, then set its cell size")
        try:
            h = float(cell_size)
        except (TypeError, ValueError):
            raise AnimationError(f"the cell size must be a number, got {cell_size!r}") from None
        if not np.isfinite(h) or h <= 0:
            raise AnimationError(f"the cell size must be a positive finite number, got {cell_size!r}")
        if abs(h - old.cell_size) <= 1e-6 * old.cell_size:    # equal as the interface's float32 holds it
            raise AnimationError(f"embedding {eid}'s cells are already {h:g} wide")
        n = int(np.ceil(2.0 * old.cell_size / h)) if h < old.cell_size else 2
        if old.n_cells * n * n > 4 * MAX_CELLS:
            raise AnimationError(f"a cell size of {h:g} would need more than {MAX_CELLS:,} cells for "
                                 f"embedding {eid}; use a larger cell size")
        a = (np.arange(n) + 0.5) / n
        uu, vv = np.meshgrid(a, a, indexing="ij")
        inside = (old.cells[:, None, :] + np.stack([uu.ravel(), vv.ravel()], axis=1)[None]).reshape(-1, 2)
        support = old.origin + old.cell_size * inside
        points = [e.constraint_position(c, old.corners) for c in e.constraints]
        start = e.keys[0].strokes
        with _as_animation_error():
            new = Lattice.from_strokes(start, h, origin=old.origin)
            new = new.with_points(np.concatenate([support] + [np.reshape(p, (1, 2)) for p in points]),
                                  fill_holes=True)
        self._install(self.boundaries, self._replace_embedding(self.embeddings, _carried_to(e, new)))
        return new.n_cells

    def remove_motion(self, eid, keep_strokes=True):
        """Remove an embedding's motion (F2: removing an embedding affects no other).

        The embedding goes (:meth:`~.edits.Edits.remove_embedding`: followers
        of it fall back to their own trajectories). With ``keep_strokes``
        each of its start and breakdown keys' strokes — what its key drawings
        show — becomes a static embedding over that key's segment (a fresh
        axis-aligned lattice of the same cell size), as Animate Layer makes
        them; the end key's strokes go with the motion. Returns the new ids.
        """
        e = self.embedding(eid)
        new = []
        with self._transaction():
            self.remove_embedding(eid)
            if keep_strokes:
                for s in range(e.n_segments):
                    k = e.keys[s]
                    if k.strokes.n_points:
                        new.append(self.add_embedding(k.frame, k.strokes, e.lattice.cell_size,
                                                      end_frame=e.keys[s + 1].frame,
                                                      color=e.color if s == 0 else None))
        return new

    def shown_frame(self, frame):
        """The frame whose evaluation the output shows at ``frame`` (an int or float).

        Inside ``[b0, bn)`` the frame itself; from ``bn`` on the last key
        ``b(n-1)``, held to the end as the source layer holds its last key;
        before ``b0`` the frame itself (nothing is shown there, nor does the
        source show a key before its first).
        """
        bounds = self.boundaries
        return bounds[-2] if frame >= bounds[-1] and len(bounds) > 1 else frame

    def evaluate_shown(self, frame, hidden=()):
        """What the output layer shows at ``frame``: :meth:`evaluate_visible` at
        :meth:`shown_frame` (the last key held after the end, so a render of
        any frame of the scene matches the source the preview keeps out of it)."""
        return self.evaluate_visible(self.shown_frame(frame), hidden)

    def evaluate_visible(self, frame, hidden=()):
        """:meth:`~.evaluation.Evaluation.evaluate` without the embeddings whose ids are in
        ``hidden`` (display only: their constraints still lead their followers)."""
        hidden = set(hidden)
        if not hidden:
            return self.evaluate(frame)
        frame = float(frame)
        parts = [self.evaluate_embedding(e, s, frame) for e, s in self.embeddings_at(frame)
                 if e.id not in hidden]
        parts = [p for p in parts if p.n_strokes]
        return Strokes.concatenate(parts) if parts else Strokes.empty()
