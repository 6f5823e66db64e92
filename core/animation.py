# SPDX-License-Identifier: GPL-3.0-or-later
"""Animation structure: intervals and transient embeddings (§3, Fig. 2–5).

A layer's animation (:class:`LayerAnimation`) is a sorted list of interval
boundaries ``b0 < b1 < … < bn`` (frames; ``bn`` ends the last interval) and
its embeddings.  An :class:`Embedding` is a square lattice (its topology, and
its axis-aligned rest corners at the start key) and a sequence of keys — a
start key, optional breakdown keys and an end key (Fig. 2c) — each lined up
with a boundary and holding the lattice corners ``V`` there and the key's own
strokes: a start key's strokes go forward, a breakdown's both ways, an end
key's backward (an end key may be empty).  Each key-to-key *segment* has a
spacing chart (§5.1), a fade tag (§6 "Cross-fading") and, per constraint, a
Bézier trajectory (§5.2).

Value semantics: :class:`Key`, :class:`Segment`, :class:`Constraint` and
:class:`Embedding` are never modified in place.  Every edit of the model
builds a new state, validates it and only then installs it, so an invalid
request raises :class:`AnimationError` and leaves the model unchanged.
Unchanged embeddings keep their caches (ARAP factorizations, bilinear
matrices); an edited embedding is a new object with empty caches, so a cache
can never be stale.

Displayed frames: an embedding's segment ``s`` covers the half-open frame
range ``[keys[s].frame, keys[s+1].frame)``, so at a boundary only the
embeddings that start there or have a breakdown there show, and end keys are
never displayed.  Frames before ``b0`` or at/after ``bn`` display nothing.
"""

import numpy as np

from .arap import ARAPInterpolation, BilinearConstraints
from .crossfade import crossfade_weights
from .errors import AnimationError, TransientError
from .lattice import Lattice
from .registration import register as register_lattice
from .spacing import SpacingChart, merge as merge_charts
from .strokes import RADIUS, Strokes
from .trajectory import BezierTrajectory, align_g1

START, BREAKDOWN, END = "START", "BREAKDOWN", "END"
KINDS = (START, BREAKDOWN, END)
FADES = ("NONE", "IN", "OUT")

#: Display colours given to new embeddings in turn (linear RGB).
PALETTE = (
    (0.90, 0.20, 0.20), (0.20, 0.65, 0.25), (0.20, 0.40, 0.90), (0.95, 0.60, 0.10),
    (0.60, 0.25, 0.80), (0.10, 0.70, 0.70), (0.85, 0.30, 0.60), (0.50, 0.50, 0.15),
)

#: Samples of the default ARAP path a constraint trajectory is fitted to.
TRAJECTORY_SAMPLES = 33
#: Fitting tolerance, as a fraction of the lattice cell size.
TRAJECTORY_TOLERANCE = 0.01


def _frame(value, what="frame"):
    """An integer frame from an int-like value, else AnimationError."""
    try:
        f = int(value)
    except (TypeError, ValueError, OverflowError):
        raise AnimationError(f"{what} must be an integer frame, got {value!r}") from None
    if f != value:
        raise AnimationError(f"{what} must be an integer frame, got {value!r}")
    return f


def _points_array(V, n, what):
    V = np.asarray(V, dtype=np.float64)
    if V.shape != (n, 2):
        raise AnimationError(f"{what} must have shape ({n}, 2), got {V.shape}")
    if not np.all(np.isfinite(V)):
        raise AnimationError(f"{what} has NaN or infinite coordinates")
    return V


class Key:
    """One key of an embedding, lined up with an interval boundary.

    Parameters
    ----------
    frame : int
    kind : {'START', 'BREAKDOWN', 'END'}
    V : (K, 2) float64
        Lattice corner positions at this key (the rest corners at a start key).
    strokes : Strokes
        The key's own strokes, in drawing-plane coordinates.
    """

    __slots__ = ("frame", "kind", "V", "strokes")

    def __init__(self, frame, kind, V, strokes):
        self.frame = int(frame)
        self.kind = kind
        self.V = np.asarray(V, dtype=np.float64)
        self.strokes = strokes

    def replace(self, **kw):
        d = {k: getattr(self, k) for k in self.__slots__}
        d.update(kw)
        return Key(**d)


class Segment:
    """What lives between two keys: the spacing chart and the fade tag."""

    __slots__ = ("spacing", "fade")

    def __init__(self, spacing, fade="NONE"):
        self.spacing = spacing
        self.fade = fade

    def replace(self, **kw):
        d = {k: getattr(self, k) for k in self.__slots__}
        d.update(kw)
        return Segment(**d)


class Constraint:
    """A point constraint of an embedding (§5.2, Appendix A).

    Parameters
    ----------
    id : int
        Unique within its embedding.
    cell : int
        Cell of the rest lattice holding the point.
    uv : (2,) float
        Bilinear coordinates of the point in that cell.
    active : tuple of bool, one per segment
        Whether the constraint drives the segment starting at each key.
    trajectories : tuple of BezierTrajectory, one per segment
        ``D(t)`` of each segment, uniformly parameterized by arc length.
    chain_prev : (embedding id, constraint id) or None
        The constraint of an earlier embedding this one continues (D1(0) = D0(1)).
    leader : (embedding id, constraint id) or None
        Hierarchical constraint: this point follows the leader's trajectory
        at the leader's spacing while the leader covers the frame.
    """

    __slots__ = ("id", "cell", "uv", "active", "trajectories", "chain_prev", "leader")

    def __init__(self, id, cell, uv, active, trajectories, chain_prev=None, leader=None):
        self.id = int(id)
        self.cell = int(cell)
        self.uv = np.asarray(uv, dtype=np.float64).reshape(2)
        self.active = tuple(bool(a) for a in active)
        self.trajectories = tuple(trajectories)
        self.chain_prev = None if chain_prev is None else (int(chain_prev[0]), int(chain_prev[1]))
        self.leader = None if leader is None else (int(leader[0]), int(leader[1]))

    def replace(self, **kw):
        d = {k: getattr(self, k) for k in self.__slots__}
        d.update(kw)
        return Constraint(**d)


class Embedding:
    """A transient embedding: a lattice carrying strokes from key to key (§3.1).

    Parameters
    ----------
    id : int
    color : (3,) float
        Display colour (lattice overlay, UI swatch).
    lattice : Lattice
        Topology and rest (axis-aligned) corners of the start key.
    keys : sequence of Key
        ``START, BREAKDOWN*, END`` with strictly increasing frames.
    segments : sequence of Segment
        ``len(keys) - 1`` of them.
    constraints : sequence of Constraint
    name : str
    """

    __slots__ = ("id", "color", "lattice", "keys", "segments", "constraints", "name", "_cache")

    def __init__(self, id, color, lattice, keys, segments, constraints=(), name=""):
        self.id = int(id)
        self.color = tuple(float(c) for c in color)
        self.lattice = lattice
        self.keys = tuple(keys)
        self.segments = tuple(segments)
        self.constraints = tuple(constraints)
        self.name = str(name)
        self._cache = {}

    def replace(self, **kw):
        """A new embedding with some fields changed (and fresh caches).

        ARAP factorizations depend only on the lattice topology, its rest
        areas and the constraint rows, so they carry over while the lattice
        stays the same object.
        """
        d = {k: getattr(self, k) for k in self.__slots__ if k != "_cache"}
        d.update(kw)
        new = Embedding(**d)
        if new.lattice is self.lattice:
            new._cache.update({k: v for k, v in self._cache.items() if k[0] == "factor"})
        return new

    # -- queries ------------------------------------------------------------
    @property
    def start_frame(self):
        return self.keys[0].frame

    @property
    def end_frame(self):
        return self.keys[-1].frame

    @property
    def key_frames(self):
        return [k.frame for k in self.keys]

    @property
    def n_segments(self):
        return len(self.segments)

    def key_index(self, frame):
        """Index of the key at ``frame``, or None."""
        for i, k in enumerate(self.keys):
            if k.frame == frame:
                return i
        return None

    def segment_at(self, frame):
        """Index ``s`` of the segment whose frames ``[f_s, f_{s+1})`` hold ``frame``, or None."""
        if frame < self.keys[0].frame or frame >= self.keys[-1].frame:
            return None
        frames = self.key_frames
        return int(np.searchsorted(frames, frame, side="right") - 1)

    def constraint(self, cid):
        for c in self.constraints:
            if c.id == cid:
                return c
        raise AnimationError(f"embedding {self.id} has no constraint {cid}")

    def constraint_rows(self, constraints):
        """Bilinear rows (corner indices (M, 4), weights (M, 4)) of constraints."""
        if not constraints:
            return None
        cells = np.array([c.cell for c in constraints], dtype=np.int64)
        uv = np.array([c.uv for c in constraints], dtype=np.float64)
        u, v = uv[:, 0], uv[:, 1]
        w = np.stack([(1 - u) * (1 - v), u * (1 - v), u * v, (1 - u) * v], axis=1)
        return self.lattice.cell_corners[cells], w

    def constraint_position(self, c, V):
        """(2,) position of constraint ``c`` in a lattice with corners V (K, 2)."""
        idx, w = self.constraint_rows([c])
        return w[0] @ V[idx[0]]

    # -- engine (cached per embedding object) --------------------------------
    def interpolation(self, s, active_ids=None):
        """The ARAP interpolation of segment ``s`` under the given active constraints.

        Built once per (segment, constraint set) and cached on this object.
        """
        if active_ids is None:
            active_ids = tuple(c.id for c in self.constraints if c.active[s])
        key = ("arap", s, tuple(active_ids))
        interp = self._cache.get(key)
        if interp is None:
            cons = [self.constraint(i) for i in active_ids]
            rows = self.constraint_rows(cons)
            bc = None if rows is None else BilinearConstraints(*rows)
            fkey = ("factor", tuple((c.cell, float(c.uv[0]), float(c.uv[1])) for c in cons))
            interp = ARAPInterpolation(self.lattice.triangles, self.keys[s].V, self.keys[s + 1].V,
                                       constraints=bc, V_rest=self.lattice.corners,
                                       factor=self._cache.get(fkey))
            self._cache[fkey] = interp.factor
            self._cache[key] = interp
        return interp

    def _carrier(self, s, which):
        """(strokes, B) of a segment: 'fwd' (key s) or 'bwd' (key s+1) strokes
        and their bilinear matrix (N, K) in that key's lattice."""
        key = ("carrier", s, which)
        hit = self._cache.get(key)
        if hit is None:
            k = self.keys[s] if which == "fwd" else self.keys[s + 1]
            if k.kind == START:
                emb = self.lattice.embed(k.strokes.points)
            else:
                emb = self.lattice.embed_deformed(k.strokes.points, k.V)
            hit = (k.strokes, self.lattice.bilinear_matrix(emb).tocsr(), np.asarray(
                k.strokes.point_attrs.get(RADIUS, np.full(k.strokes.n_points, 0.01)), float))
            self._cache[key] = hit
        return hit


    def _backward_is_copy(self, s):
        """True when key s+1's strokes are exactly key s's strokes carried to
        key s+1's lattice (same strokes and attributes, positions within
        1e-9 cell sizes)."""
        key = ("copy", s)
        hit = self._cache.get(key)
        if hit is None:
            fwd, Bf, _ = self._carrier(s, "fwd")
            bwd = self.keys[s + 1].strokes
            hit = (fwd.n_points > 0 and fwd.n_points == bwd.n_points
                   and np.array_equal(fwd.offsets, bwd.offsets)
                   and fwd.point_attrs.keys() == bwd.point_attrs.keys()
                   and fwd.stroke_attrs.keys() == bwd.stroke_attrs.keys()
                   and all(np.array_equal(v, bwd.point_attrs[k]) for k, v in fwd.point_attrs.items())
                   and all(np.array_equal(v, bwd.stroke_attrs[k]) for k, v in fwd.stroke_attrs.items())
                   and bool(np.abs(Bf @ self.keys[s + 1].V - bwd.points).max()
                            <= 1e-9 * self.lattice.cell_size))
            self._cache[key] = hit
        return hit


class LayerAnimation:
    """The animation of one Grease Pencil layer (§3.2).

    Parameters
    ----------
    boundaries : sequence of int
        Strictly increasing interval boundaries; at least two.
    embeddings : sequence of Embedding
    plane : str
        Drawing plane of the layer ('FRONT', 'SIDE', 'TOP'); carried as data.
    next_id : int, optional
    """

    def __init__(self, boundaries, embeddings=(), plane="FRONT", next_id=None):
        self.boundaries = tuple(_frame(b, "boundary") for b in boundaries)
        self.embeddings = tuple(embeddings)
        self.plane = str(plane)
        self.next_id = int(next_id if next_id is not None else
                           max([e.id for e in self.embeddings], default=-1) + 1)
        self.validate()

    # -- state handling -----------------------------------------------------
    def _state(self):
        return (self.boundaries, self.embeddings, self.plane, self.next_id)

    def _install(self, boundaries, embeddings, next_id=None):
        """Validate a new state and make it current (the only mutation point)."""
        candidate = LayerAnimation.__new__(LayerAnimation)
        candidate.boundaries = tuple(int(b) for b in boundaries)
        candidate.embeddings = tuple(embeddings)
        candidate.plane = self.plane
        candidate.next_id = self.next_id if next_id is None else int(next_id)
        candidate.validate()
        self.boundaries, self.embeddings, self.next_id = (
            candidate.boundaries, candidate.embeddings, candidate.next_id)
        return self

    def copy(self):
        """An independent model sharing the (immutable) embeddings."""
        m = LayerAnimation.__new__(LayerAnimation)
        m.boundaries, m.embeddings, m.plane, m.next_id = self._state()
        return m

    def validate(self):
        """Raise AnimationError unless every structural invariant holds."""
        b = self.boundaries
        if len(b) < 2:
            raise AnimationError("an animation needs at least one interval (two boundaries)")
        if any(b1 <= b0 for b0, b1 in zip(b, b[1:])):
            raise AnimationError(f"interval boundaries must strictly increase, got {list(b)}")
        bset = set(b)
        ids = [e.id for e in self.embeddings]
        if len(set(ids)) != len(ids):
            raise AnimationError("embedding ids must be unique")
        if any(i >= self.next_id for i in ids):
            raise AnimationError("next_id must exceed every embedding id")
        by_id = {e.id: e for e in self.embeddings}
        for e in self.embeddings:
            self._validate_embedding(e, bset, by_id)
        return self

    @staticmethod
    def _validate_embedding(e, bset, by_id):
        where = f"embedding {e.id}"
        keys = e.keys
        if len(keys) < 2:
            raise AnimationError(f"{where}: needs a start key and an end key")
        kinds = [k.kind for k in keys]
        if kinds[0] != START or kinds[-1] != END or any(k != BREAKDOWN for k in kinds[1:-1]):
            raise AnimationError(f"{where}: keys must be START, BREAKDOWN*, END, got {kinds}")
        frames = [k.frame for k in keys]
        if any(f1 <= f0 for f0, f1 in zip(frames, frames[1:])):
            raise AnimationError(f"{where}: key frames must strictly increase, got {frames}")
        missing = [f for f in frames if f not in bset]
        if missing:
            raise AnimationError(f"{where}: keys at {missing} are not on an interval boundary")
        K = e.lattice.n_corners
        for i, k in enumerate(keys):
            if k.V.shape != (K, 2) or not np.all(np.isfinite(k.V)):
                raise AnimationError(f"{where}: key {i} lattice must be ({K}, 2) finite")
            if not isinstance(k.strokes, Strokes):
                raise AnimationError(f"{where}: key {i} strokes must be Strokes")
        if not np.array_equal(keys[0].V, e.lattice.corners):
            raise AnimationError(f"{where}: the start key lattice must be the rest lattice")
        if len(e.segments) != len(keys) - 1:
            raise AnimationError(f"{where}: {len(keys) - 1} segments expected, got {len(e.segments)}")
        for s, seg in enumerate(e.segments):
            sp = seg.spacing
            if not isinstance(sp, SpacingChart) or (sp.f0, sp.f1) != (frames[s], frames[s + 1]):
                raise AnimationError(f"{where}: segment {s} spacing must span frames "
                                     f"{frames[s]}..{frames[s + 1]}")
            if seg.fade not in FADES:
                raise AnimationError(f"{where}: segment {s} fade must be one of {FADES}")
        cids = [c.id for c in e.constraints]
        if len(set(cids)) != len(cids):
            raise AnimationError(f"{where}: constraint ids must be unique")
        for c in e.constraints:
            if not 0 <= c.cell < e.lattice.n_cells or not np.all(np.isfinite(c.uv)):
                raise AnimationError(f"{where}: constraint {c.id} location is not in the lattice")
            if len(c.active) != len(e.segments) or len(c.trajectories) != len(e.segments):
                raise AnimationError(f"{where}: constraint {c.id} needs one flag and one "
                                     f"trajectory per segment")
            for ref, what in ((c.chain_prev, "chained"), (c.leader, "leader")):
                if ref is None:
                    continue
                other = by_id.get(ref[0])
                if other is None or ref[1] not in [x.id for x in other.constraints]:
                    raise AnimationError(f"{where}: constraint {c.id} refers to a missing "
                                         f"{what} constraint {ref}")
                if what == "leader" and ref[0] == e.id:
                    raise AnimationError(f"{where}: constraint {c.id} cannot lead itself")

    # -- queries ------------------------------------------------------------
    @property
    def frame_range(self):
        """(first, last) frames displaying something: ``(b0, bn - 1)``."""
        return self.boundaries[0], self.boundaries[-1] - 1

    def embedding(self, eid):
        for e in self.embeddings:
            if e.id == eid:
                return e
        raise AnimationError(f"there is no embedding {eid}")

    def interval_at(self, frame):
        """Index k of the interval ``[b_k, b_{k+1})`` holding ``frame``, or None."""
        b = self.boundaries
        if frame < b[0] or frame >= b[-1]:
            return None
        return int(np.searchsorted(b, frame, side="right") - 1)

    def embeddings_at(self, frame):
        """Embeddings displayed at ``frame`` with their segment index."""
        out = []
        for e in self.embeddings:
            s = e.segment_at(frame)
            if s is not None:
                out.append((e, s))
        return out

    def embeddings_starting(self, frame):
        """Embeddings with a start or breakdown key at ``frame`` (the segment starting there)."""
        found = ((e, e.key_index(frame)) for e in self.embeddings)
        return [(e, i) for e, i in found if i is not None and e.keys[i].kind != END]

    # -- evaluation (§5, §6 "Cross-fading") ------------------------------------
    def _targets(self, e, s, t, frame, active_ids):
        """(M, 2) constraint targets D(t) of segment s at ``frame``."""
        if not active_ids:
            return None
        out = np.empty((len(active_ids), 2))
        for i, cid in enumerate(active_ids):
            c = e.constraint(cid)
            out[i] = self._constraint_target(e, s, c, t, frame)
        return out

    def _constraint_target(self, e, s, c, t, frame):
        if c.leader is not None:
            leader_pos = self._leader_position(c.leader, frame)
            if leader_pos is not None:
                return leader_pos
        return c.trajectories[s](t)

    def _leader_position(self, ref, frame):
        """Position of a leader constraint at ``frame`` along its own trajectory,
        timed by the leader's spacing (§5.2 hierarchical constraints)."""
        try:
            le = self.embedding(ref[0])
            lc = le.constraint(ref[1])
        except AnimationError:
            return None
        ls = le.segment_at(frame)
        if ls is None:
            # the leader's end key: its trajectory ends there
            if frame == le.end_frame:
                return lc.trajectories[-1].end
            return None
        if not lc.active[ls]:
            return None
        return lc.trajectories[ls](le.segments[ls].spacing(frame))

    def lattice_at(self, e, s, frame=None, t=None):
        """V(t) (K, 2) of segment ``s`` of embedding ``e`` at a frame (or a given t)."""
        seg = e.segments[s]
        if t is None:
            t = float(seg.spacing(frame))
        active = tuple(c.id for c in e.constraints if c.active[s])
        interp = e.interpolation(s, active)
        return interp(t, self._targets(e, s, t, frame, active)), t

    def evaluate_embedding(self, e, s, frame, t=None):
        """Cross-faded strokes of segment ``s`` of ``e`` at ``frame`` (Strokes).

        Forward strokes (key s) and backward strokes (key s+1) are both
        carried by V(t): the symmetric ARAP interpolation makes the inverse
        transformation T(t)⁻¹ land on the same lattice (§5, Appendix A).
        Their radius is scaled by the cross-fade weights (§6); a set whose
        weight is zero is left out.
        """
        V, t = self.lattice_at(e, s, frame, t)
        seg = e.segments[s]
        fwd, Bf, rf = e._carrier(s, "fwd")
        bwd, Bb, rb = e._carrier(s, "bwd")
        wf, wb = crossfade_weights(t, seg.fade, bwd.n_strokes > 0)
        wf, wb = float(wf), float(wb)
        if e._backward_is_copy(s):
            # The later key holds the forward strokes as carried there (a trace
            # or a split of a static drawing): both sets coincide at every t,
            # so one set at the larger weight looks the same at half the cost.
            wf, wb = max(wf, wb), 0.0
        parts = []
        if wf > 0 and fwd.n_strokes:
            parts.append(Strokes(Bf @ V, fwd.offsets, {**fwd.point_attrs, RADIUS: rf * wf},
                                 fwd.stroke_attrs, validate=False))
        if wb > 0 and bwd.n_strokes:
            parts.append(Strokes(Bb @ V, bwd.offsets, {**bwd.point_attrs, RADIUS: rb * wb},
                                 bwd.stroke_attrs, validate=False))
        if not parts:
            return Strokes.empty(fwd)
        return Strokes.concatenate(parts)

    def evaluate(self, frame):
        """Strokes to display at ``frame`` (every embedding covering it), as one Strokes.

        Per frame this is spacing evaluations, one ARAP solve per embedding
        and sparse gathers; no factorization (caches live on the embeddings).
        """
        frame = float(frame)
        parts = [self.evaluate_embedding(e, s, frame) for e, s in self.embeddings_at(frame)]
        parts = [p for p in parts if p.n_strokes]
        if not parts:
            return Strokes.empty()
        return Strokes.concatenate(parts)

    # -- construction helpers -------------------------------------------------
    def _new_id(self):
        eid = self.next_id
        return eid, eid + 1

    def _make_embedding(self, eid, strokes, start, end, cell_size, color=None, lattice=None):
        if strokes.n_points == 0:
            raise AnimationError("an embedding needs at least one stroke point")
        if lattice is None:
            lattice = Lattice.from_strokes(strokes, cell_size)
        if color is None:
            color = PALETTE[eid % len(PALETTE)]
        keys = (Key(start, START, lattice.corners, strokes),
                Key(end, END, lattice.corners, Strokes.empty(strokes)))
        return Embedding(eid, color, lattice, keys, (Segment(SpacingChart(start, end)),))

    def _check_boundary(self, frame, what="frame"):
        frame = _frame(frame, what)
        if frame not in self.boundaries:
            raise AnimationError(f"{what} {frame} is not an interval boundary "
                                 f"(boundaries: {list(self.boundaries)})")
        return frame

    def _next_boundary(self, frame):
        i = self.boundaries.index(frame)
        if i + 1 >= len(self.boundaries):
            raise AnimationError(f"no interval starts at frame {frame} (it ends the animation)")
        return self.boundaries[i + 1]

    def _replace_embedding(self, embeddings, new):
        return tuple(new if e.id == new.id else e for e in embeddings)

    # -- editing operations (§3.2, Fig. 3–4) -------------------------------------
    @classmethod
    def from_key_drawings(cls, drawings, end_frame, cell_size, plane="FRONT"):
        """A static animation: one embedding per key drawing holding all its strokes.

        Parameters
        ----------
        drawings : dict of int -> Strokes
            Key frame -> its drawing (empty drawings get no embedding).
        end_frame : int
            End of the last interval (after every key frame).
        cell_size : float
        """
        frames = sorted(_frame(f, "key frame") for f in drawings)
        if not frames:
            raise AnimationError("there is no key drawing to animate")
        boundaries = frames + [_frame(end_frame, "end frame")]
        model = cls(boundaries, (), plane=plane)
        embeddings = []
        nid = 0
        for i, f in enumerate(frames):
            s = drawings[f]
            if s.n_points == 0:
                continue
            embeddings.append(model._make_embedding(nid, s, f, boundaries[i + 1], cell_size))
            nid += 1
        model._install(boundaries, embeddings, nid)
        return model

    def add_embedding(self, frame, strokes, cell_size, end_frame=None, color=None):
        """A new static embedding starting at boundary ``frame`` holding ``strokes``.

        It ends at the next boundary (or ``end_frame``, a later boundary).
        Returns its id.
        """
        frame = self._check_boundary(frame)
        end = self._next_boundary(frame) if end_frame is None else self._check_boundary(end_frame)
        if end <= frame:
            raise AnimationError("an embedding must end after it starts")
        try:
            strokes.validate()
        except TransientError as err:
            raise AnimationError(str(err)) from None
        eid, nid = self._new_id()
        e = self._make_embedding(eid, strokes, frame, end, cell_size, color)
        self._install(self.boundaries, self.embeddings + (e,), nid)
        return eid

    def separate_strokes(self, eid, stroke_indices, cell_size=None):
        """Move some start-key strokes of an embedding into a new embedding.

        The rest stay in their embedding (whose lattice is unchanged).  The new
        embedding gets a fresh axis-aligned lattice and the same keys as the
        old one, its corners carried through each key's transformation, so the
        moved strokes keep their motion; breakdown and end strokes stay with
        the old embedding.  Returns the new id.
        """
        e = self.embedding(eid)
        start = e.keys[0].strokes
        sel = np.unique(np.asarray(stroke_indices, dtype=np.int64))
        if sel.size == 0:
            raise AnimationError("select at least one stroke to separate")
        if sel.min() < 0 or sel.max() >= start.n_strokes:
            raise AnimationError(f"stroke index out of range 0..{start.n_strokes - 1}")
        if sel.size == start.n_strokes:
            raise AnimationError("every stroke is selected: the embedding would be empty")
        rest = np.setdiff1d(np.arange(start.n_strokes), sel)
        moved = start.subset(sel)
        cs = e.lattice.cell_size if cell_size is None else cell_size
        new_lat = Lattice.from_strokes(moved, cs)
        carrier = e.lattice.embed(new_lat.corners)
        keys = [Key(e.start_frame, START, new_lat.corners, moved)]
        for k in e.keys[1:]:
            keys.append(Key(k.frame, k.kind, e.lattice.apply(carrier, k.V), Strokes.empty(moved)))
        nid_e, nid = self._new_id()
        new = Embedding(nid_e, PALETTE[nid_e % len(PALETTE)], new_lat, keys,
                        [Segment(sg.spacing, sg.fade) for sg in e.segments])
        old = e.replace(keys=(e.keys[0].replace(strokes=start.subset(rest)),) + e.keys[1:])
        embs = self._replace_embedding(self.embeddings, old) + (new,)
        self._install(self.boundaries, embs, nid)
        return nid_e

    def remove_embedding(self, eid):
        """Remove one embedding; nothing else changes (Fig. 3c).

        Constraints chained from it keep their trajectories (chains are
        independent, §5.2); followers of it fall back to their own trajectories.
        """
        self.embedding(eid)
        embs = [self._drop_refs(e, {eid}) for e in self.embeddings if e.id != eid]
        self._install(self.boundaries, embs)

    def move_boundary(self, frame, new_frame):
        """Retime: move boundary ``frame`` to ``new_frame`` (Fig. 3b, §5.1).

        Keys on it follow; the spacing charts of the segments meeting there are
        stretched linearly (their ticks re-derived); nothing else moves.
        """
        frame = self._check_boundary(frame)
        new_frame = _frame(new_frame, "new frame")
        b = list(self.boundaries)
        i = b.index(frame)
        lo = b[i - 1] if i > 0 else None
        hi = b[i + 1] if i + 1 < len(b) else None
        if (lo is not None and new_frame <= lo) or (hi is not None and new_frame >= hi):
            raise AnimationError(f"frame {frame} can move between {lo} and {hi} (exclusive), "
                                 f"not to {new_frame}")
        if new_frame == frame:
            return self
        b[i] = new_frame
        self._install(b, [self._retimed(e, {frame: new_frame}) for e in self.embeddings])
        return self

    @staticmethod
    def _retimed(e, mapping):
        """Embedding with key frames mapped (old -> new) and charts stretched."""
        if not any(k.frame in mapping for k in e.keys):
            return e
        keys = tuple(k.replace(frame=mapping.get(k.frame, k.frame)) for k in e.keys)
        segs = tuple(sg.replace(spacing=sg.spacing.retimed(keys[s].frame, keys[s + 1].frame))
                     for s, sg in enumerate(e.segments))
        new = e.replace(keys=keys, segments=segs)
        # ARAP depends on V and constraints only: keep the factorizations.
        new._cache.update({k: v for k, v in e._cache.items() if k[0] in ("arap", "carrier", "copy")})
        return new

    def split_interval(self, frame, make_end_keys=False):
        """Split the interval holding ``frame`` at ``frame`` (Fig. 4a, §5.2).

        Every embedding spanning it gets a breakdown key there with the lattice
        V(S(f)) and the strokes it displays at f (cross-fade weights baked into
        their radius), so the motion looks the same; spacing charts and
        trajectories are split (De Casteljau).  Fades: the first half keeps
        the segment's tag; the second half keeps 'OUT' (its breakdown strokes
        already carry the faded thickness) and turns 'IN' into 'NONE' (they
        are already faded in at the split).  With ``make_end_keys`` the
        breakdowns become end keys and a new embedding starts at ``frame`` on a
        fresh axis-aligned lattice that inherits the remaining target
        transformation (beyond the paper's §6 limitation).
        """
        frame = _frame(frame)
        k = self.interval_at(frame)
        if k is None or frame in self.boundaries:
            raise AnimationError(f"frame {frame} is not strictly inside an interval")
        embs = []
        nid = self.next_id
        new_embs = []
        for e in self.embeddings:
            s = e.segment_at(frame)
            if s is None:
                embs.append(e)
                continue
            V_split, t = self.lattice_at(e, s, frame)
            shown = self.evaluate_embedding(e, s, frame)
            if shown.n_points == 0:
                shown = Strokes.empty(e.keys[s].strokes)
            left_sp, right_sp = e.segments[s].spacing.split(frame)
            fade = e.segments[s].fade
            left_seg = Segment(left_sp, fade)
            right_seg = Segment(right_sp, "OUT" if fade == "OUT" else "NONE")
            halves = [c.trajectories[s].split(t) for c in e.constraints]
            if not make_end_keys:
                keys = e.keys[:s + 1] + (Key(frame, BREAKDOWN, V_split, shown),) + e.keys[s + 1:]
                segs = e.segments[:s] + (left_seg, right_seg) + e.segments[s + 1:]
                cons = tuple(c.replace(active=c.active[:s] + (c.active[s],) * 2 + c.active[s + 1:],
                                       trajectories=c.trajectories[:s] + h + c.trajectories[s + 1:])
                             for c, h in zip(e.constraints, halves))
                embs.append(e.replace(keys=keys, segments=segs, constraints=cons))
                continue
            # breakdown -> end key of e + a new embedding from frame on
            keys = e.keys[:s + 1] + (Key(frame, END, V_split, shown),)
            cons = tuple(c.replace(active=c.active[:s + 1],
                                   trajectories=c.trajectories[:s] + (h[0],))
                         for c, h in zip(e.constraints, halves))
            embs.append(e.replace(keys=keys, segments=e.segments[:s] + (left_seg,), constraints=cons))
            if shown.n_points == 0:
                continue  # nothing shows at the split: the new embedding would be empty
            new_lat = Lattice.from_strokes(shown, e.lattice.cell_size)
            carrier = e.lattice.embed_deformed(new_lat.corners, V_split)
            nkeys = [Key(frame, START, new_lat.corners, shown)]
            for old in e.keys[s + 1:]:
                nkeys.append(Key(old.frame, old.kind, e.lattice.apply(carrier, old.V), old.strokes))
            nsegs = (right_seg,) + e.segments[s + 1:]
            ncons = []
            for c, h in zip(e.constraints, halves):
                p = h[1].start
                pe = new_lat.embed(p[None])
                if pe.outside[0]:
                    continue  # the constrained point left the drawing shown at the split
                ncons.append(Constraint(c.id, pe.cell[0], pe.uv[0], c.active[s:],
                                        (h[1],) + c.trajectories[s + 1:], chain_prev=(e.id, c.id),
                                        leader=c.leader))
            new_embs.append(Embedding(nid, PALETTE[nid % len(PALETTE)], new_lat, nkeys, nsegs,
                                      ncons))
            nid += 1
        b = sorted(self.boundaries + (frame,))
        self._install(b, tuple(embs) + tuple(new_embs), nid)
        return self

    def remove_interval(self, frame):
        """Remove the interval starting at boundary ``frame`` (Fig. 4b).

        Per embedding with a key there: an end key extends to the next
        boundary; a breakdown is removed and its neighbours reconnected
        (spacing merged, active constraints kept, trajectories refit on the
        new default ARAP path); an embedding starting there is deleted.
        """
        frame = self._check_boundary(frame)
        nxt = self._next_boundary(frame)
        if len(self.boundaries) <= 2:
            raise AnimationError("cannot remove the only interval; remove the animation instead")
        deleted = {e.id for e in self.embeddings if e.start_frame == frame}
        embs = []
        for e in self.embeddings:
            if e.id in deleted:
                continue
            i = e.key_index(frame)
            if i is None:
                embs.append(e)
            elif e.keys[i].kind == END:
                keys = e.keys[:-1] + (e.keys[-1].replace(frame=nxt),)
                last = e.segments[-1]
                segs = e.segments[:-1] + (last.replace(spacing=last.spacing.retimed(last.spacing.f0, nxt)),)
                new = e.replace(keys=keys, segments=segs)
                new._cache.update({k: v for k, v in e._cache.items() if k[0] in ("arap", "carrier", "copy")})
                embs.append(new)
            else:
                embs.append(self._without_breakdown(e, i))
        # references to deleted embeddings are dropped (chains independent)
        embs = [self._drop_refs(e, deleted) for e in embs]
        b = [x for x in self.boundaries if x != frame]
        self._install(b, embs)
        return self

    @staticmethod
    def _drop_refs(e, deleted):
        if not deleted or not any((c.chain_prev and c.chain_prev[0] in deleted) or
                                  (c.leader and c.leader[0] in deleted) for c in e.constraints):
            return e
        cons = tuple(c.replace(chain_prev=None if c.chain_prev and c.chain_prev[0] in deleted else c.chain_prev,
                               leader=None if c.leader and c.leader[0] in deleted else c.leader)
                     for c in e.constraints)
        return e.replace(constraints=cons)

    def _without_breakdown(self, e, i):
        """Embedding ``e`` without its breakdown key ``i``; segments i-1 and i merged."""
        left, right = e.segments[i - 1], e.segments[i]
        spacing = merge_charts(left.spacing, right.spacing)
        fade = left.fade if left.fade != "NONE" else right.fade
        keys = e.keys[:i] + e.keys[i + 1:]
        segs = e.segments[:i - 1] + (Segment(spacing, fade),) + e.segments[i + 1:]
        placeholder = [c.replace(active=c.active[:i - 1] + (c.active[i - 1] or c.active[i],) + c.active[i + 1:],
                                 trajectories=c.trajectories[:i - 1] + (c.trajectories[i - 1],)
                                 + c.trajectories[i + 1:])
                       for c in e.constraints]
        new = e.replace(keys=keys, segments=segs, constraints=placeholder)
        if placeholder:
            trajs = _default_trajectories(new, i - 1, placeholder)
            new = new.replace(constraints=[c.replace(trajectories=c.trajectories[:i - 1] + (tr,)
                                                     + c.trajectories[i:])
                                           for c, tr in zip(placeholder, trajs)])
        return new

    def add_interval(self, length, before=False):
        """Add an empty interval of ``length`` frames before the first or after the last."""
        length = _frame(length, "length")
        if length < 1:
            raise AnimationError("an interval must last at least one frame")
        b = list(self.boundaries)
        b = [b[0] - length] + b if before else b + [b[-1] + length]
        self._install(b, self.embeddings)
        return self

    def delete_empty_interval(self, frame):
        """Delete the interval starting at ``frame`` if no embedding spans it.

        The gap closes: later boundaries and keys move earlier by its length
        (a ripple delete).  The first or the last interval simply goes (its
        outer boundary is dropped; nothing moves).
        """
        frame = self._check_boundary(frame)
        nxt = self._next_boundary(frame)
        if any(e.segment_at(frame) is not None for e in self.embeddings):
            raise AnimationError(f"the interval at frame {frame} holds embeddings; "
                                 f"remove them or use remove interval")
        if len(self.boundaries) <= 2:
            raise AnimationError("cannot delete the only interval")
        if frame == self.boundaries[0]:
            self._install(self.boundaries[1:], self.embeddings)
            return self
        if nxt == self.boundaries[-1]:
            self._install(self.boundaries[:-1], self.embeddings)
            return self
        shift = nxt - frame
        mapping = {f: f - shift for f in self.boundaries if f >= nxt}
        b = [f for f in self.boundaries if f < nxt] + [f - shift for f in self.boundaries if f > nxt]
        self._install(b, [self._retimed(e, mapping) for e in self.embeddings])
        return self

    # -- key content ------------------------------------------------------------
    def set_key_lattice(self, eid, frame, V, carry_strokes=True):
        """Set the lattice target of a breakdown or end key (shift / registration, §4).

        With ``carry_strokes`` the key's strokes move with its lattice.
        Trajectory endpoints of the segments meeting at the key follow the
        constrained points (handles keep their shape).
        """
        e = self.embedding(eid)
        i = e.key_index(self._check_boundary(frame))
        if i is None:
            raise AnimationError(f"embedding {eid} has no key at frame {frame}")
        if i == 0:
            raise AnimationError("the start key's lattice is the rest lattice; shift a later key")
        V = _points_array(V, e.lattice.n_corners, "lattice corners")
        k = e.keys[i]
        strokes = k.strokes
        if carry_strokes and strokes.n_points:
            emb = e.lattice.embed_deformed(strokes.points, k.V)
            strokes = strokes.with_points(e.lattice.apply(emb, V))
        keys = e.keys[:i] + (k.replace(V=V, strokes=strokes),) + e.keys[i + 1:]
        cons = []
        for c in e.constraints:
            p = e.constraint_position(c, V)
            tr = list(c.trajectories)
            tr[i - 1] = _with_endpoints(tr[i - 1], None, p)
            if i < len(tr):
                tr[i] = _with_endpoints(tr[i], p, None)
            cons.append(c.replace(trajectories=tr))
        self._install(self.boundaries, self._replace_embedding(
            self.embeddings, e.replace(keys=keys, constraints=cons)))
        return self

    def set_key_strokes(self, eid, frame, strokes):
        """Replace the strokes of a key.

        At a start key the lattice grows to cover new strokes (new corners are
        carried through each later key by the nearest cell's map, §4.1); at
        breakdown and end keys the strokes are embedded in the key's deformed
        lattice (points outside it are carried by the nearest cell).
        """
        e = self.embedding(eid)
        i = e.key_index(self._check_boundary(frame))
        if i is None:
            raise AnimationError(f"embedding {eid} has no key at frame {frame}")
        try:
            strokes.validate()
        except TransientError as err:
            raise AnimationError(str(err)) from None
        if i == 0 and strokes.n_points == 0:
            raise AnimationError("a start key needs strokes; remove the embedding instead")
        lat = e.lattice
        keys = list(e.keys)
        if i == 0:
            try:
                lat = lat.with_strokes(strokes)
            except TransientError as err:
                raise AnimationError(str(err)) from None
            if lat.n_corners > e.lattice.n_corners:
                carrier = e.lattice.embed(lat.corners[e.lattice.n_corners:])
                keys = [k.replace(V=np.concatenate([k.V, e.lattice.apply(carrier, k.V)]))
                        for k in keys]
                keys[0] = keys[0].replace(V=lat.corners)
        keys[i] = keys[i].replace(strokes=strokes)
        self._install(self.boundaries, self._replace_embedding(
            self.embeddings, e.replace(lattice=lat, keys=keys)))
        return self

    def set_spacing(self, eid, segment, chart):
        """Install a spacing chart on a segment (it must span the segment's frames)."""
        e = self.embedding(eid)
        segment = self._segment_index(e, segment)
        sp = e.segments[segment].spacing
        if not isinstance(chart, SpacingChart) or (chart.f0, chart.f1) != (sp.f0, sp.f1):
            raise AnimationError(f"the spacing chart must span frames {sp.f0}..{sp.f1}")
        segs = list(e.segments)
        segs[segment] = segs[segment].replace(spacing=chart)
        new = e.replace(segments=segs)
        new._cache.update(e._cache)  # spacing does not enter the engine caches
        self._install(self.boundaries, self._replace_embedding(self.embeddings, new))
        return self

    def set_fade(self, eid, segment, fade):
        """Tag a segment as fading in, out, or not (§6)."""
        if fade not in FADES:
            raise AnimationError(f"fade must be one of {FADES}, got {fade!r}")
        e = self.embedding(eid)
        segment = self._segment_index(e, segment)
        segs = list(e.segments)
        segs[segment] = segs[segment].replace(fade=fade)
        new = e.replace(segments=segs)
        new._cache.update(e._cache)
        self._install(self.boundaries, self._replace_embedding(self.embeddings, new))
        return self

    @staticmethod
    def _segment_index(e, segment):
        try:
            s = int(segment)
        except (TypeError, ValueError):
            raise AnimationError(f"segment must be an index, got {segment!r}") from None
        if not 0 <= s < e.n_segments:
            raise AnimationError(f"embedding {e.id} has segments 0..{e.n_segments - 1}, not {segment}")
        return s

    # -- constraints (§5.2) ----------------------------------------------------
    def add_constraint(self, eid, location, leader=None, chain_prev=None):
        """Constrain the point at ``location`` (drawing plane, at the start key).

        Its trajectory on every segment is a Bézier fit (Schneider) to the
        point's current default ARAP path.  Returns the constraint id.
        """
        e = self.embedding(eid)
        loc = np.asarray(location, dtype=np.float64).reshape(-1)
        if loc.shape != (2,) or not np.all(np.isfinite(loc)):
            raise AnimationError("a constraint location is two finite coordinates")
        pe = e.lattice.embed(loc[None])
        if pe.outside[0]:
            raise AnimationError(f"({loc[0]:.4g}, {loc[1]:.4g}) is outside the lattice of "
                                 f"embedding {eid}; add cells there first")
        cid = max([c.id for c in e.constraints], default=-1) + 1
        c = Constraint(cid, pe.cell[0], pe.uv[0], (True,) * e.n_segments,
                       (None,) * e.n_segments, chain_prev=chain_prev, leader=leader)
        trajs = [_default_trajectories(e, s, [c])[0] for s in range(e.n_segments)]
        c = c.replace(trajectories=trajs)
        new = e.replace(constraints=e.constraints + (c,))
        self._install(self.boundaries, self._replace_embedding(self.embeddings, new))
        return cid

    def remove_constraint(self, eid, cid):
        e = self.embedding(eid)
        e.constraint(cid)
        new = e.replace(constraints=[c for c in e.constraints if c.id != cid])
        embs = self._replace_embedding(self.embeddings, new)
        embs = [self._drop_constraint_refs(x, (eid, cid)) for x in embs]
        self._install(self.boundaries, embs)
        return self

    @staticmethod
    def _drop_constraint_refs(e, ref):
        if not any(c.chain_prev == ref or c.leader == ref for c in e.constraints):
            return e
        return e.replace(constraints=[c.replace(chain_prev=None if c.chain_prev == ref else c.chain_prev,
                                                leader=None if c.leader == ref else c.leader)
                                      for c in e.constraints])

    def set_constraint_active(self, eid, cid, segment, active):
        e = self.embedding(eid)
        s = self._segment_index(e, segment)
        c = e.constraint(cid)
        act = list(c.active)
        act[s] = bool(active)
        new = e.replace(constraints=[x.replace(active=act) if x.id == cid else x for x in e.constraints])
        self._install(self.boundaries, self._replace_embedding(self.embeddings, new))
        return self

    def set_trajectory(self, eid, cid, segment, trajectory):
        """Replace a constraint's trajectory on one segment; its endpoints must
        stay on the constrained point at the two keys (only tangents change)."""
        e = self.embedding(eid)
        s = self._segment_index(e, segment)
        c = e.constraint(cid)
        p0 = e.constraint_position(c, e.keys[s].V)
        p1 = e.constraint_position(c, e.keys[s + 1].V)
        tol = 1e-6 * max(1.0, e.lattice.cell_size)
        if not isinstance(trajectory, BezierTrajectory):
            raise AnimationError("a trajectory must be a BezierTrajectory")
        if np.abs(trajectory.start - p0).max() > tol or np.abs(trajectory.end - p1).max() > tol:
            raise AnimationError("a trajectory must start and end on the constrained point at its keys")
        tr = list(c.trajectories)
        tr[s] = trajectory
        new = e.replace(constraints=[x.replace(trajectories=tr) if x.id == cid else x
                                     for x in e.constraints])
        new._cache.update(e._cache)  # trajectories only change D(t)
        self._install(self.boundaries, self._replace_embedding(self.embeddings, new))
        return self

    def chain_constraint(self, from_eid, from_cid, to_eid, g1=False):
        """Continue a constraint into a later embedding (§5.2 chaining).

        The new constraint of ``to_eid`` sits where the first one's trajectory
        ends (D1(0) = D0(1)); with ``g1`` both tangents are aligned at the key.
        Returns the new constraint id.
        """
        a = self.embedding(from_eid)
        ca = a.constraint(from_cid)
        b = self.embedding(to_eid)
        if b.start_frame != a.end_frame:
            raise AnimationError(f"embedding {to_eid} must start where embedding {from_eid} ends "
                                 f"(frame {a.end_frame})")
        saved = self.copy()
        try:
            cid = self.add_constraint(to_eid, ca.trajectories[-1].end, chain_prev=(from_eid, from_cid))
            if g1:
                self.align_chain_g1(to_eid, cid)
        except TransientError:
            self.boundaries, self.embeddings, self.plane, self.next_id = saved._state()
            raise
        return cid

    def align_chain_g1(self, eid, cid, mode="AVERAGE"):
        """Make a chained constraint G1 at the key where its chain meets (§5.2)."""
        b = self.embedding(eid)
        cb = b.constraint(cid)
        if cb.chain_prev is None:
            raise AnimationError(f"constraint {cid} of embedding {eid} is not chained")
        a = self.embedding(cb.chain_prev[0])
        ca = a.constraint(cb.chain_prev[1])
        inc, out = align_g1(ca.trajectories[-1], cb.trajectories[0], mode=mode)
        na = a.replace(constraints=[x.replace(trajectories=x.trajectories[:-1] + (inc,))
                                    if x.id == ca.id else x for x in a.constraints])
        na._cache.update(a._cache)
        nb = b.replace(constraints=[x.replace(trajectories=(out,) + x.trajectories[1:])
                                    if x.id == cb.id else x for x in b.constraints])
        nb._cache.update(b._cache)
        embs = self._replace_embedding(self._replace_embedding(self.embeddings, na), nb)
        self._install(self.boundaries, embs)
        return self

    def add_follower(self, leader_eid, leader_cid, follower_eid):
        """Hierarchical constraint (§5.2, Fig. 13): the follower's lattice point
        under the leader's constrained point (at the follower's start key)
        follows the leader's trajectory with the leader's spacing.  The
        constraint is hard: at the follower's later keys the point goes where
        the leader's is, even if the follower's key lattice put it elsewhere;
        deactivate it on a segment to release the follower there.  Returns
        the follower's constraint id."""
        self.embedding(leader_eid).constraint(leader_cid)   # both must exist
        fe = self.embedding(follower_eid)
        if leader_eid == follower_eid:
            raise AnimationError("an embedding cannot follow itself")
        p = self._leader_position((leader_eid, leader_cid), fe.start_frame)
        if p is None:
            raise AnimationError(f"the leader does not cover frame {fe.start_frame} where the follower starts")
        return self.add_constraint(follower_eid, p, leader=(leader_eid, leader_cid))

    # -- matching (§4) ------------------------------------------------------------
    def register(self, eid, frame, destination, n_regularize=10, prealign="AUTO",
                 copy="DESTINATION", spacing=None):
        """Pose-to-pose (§4.2): register the strokes of the key of ``eid`` at
        ``frame`` onto ``destination`` (Strokes of the next key drawing).

        The next key's lattice becomes the registered lattice (starting from
        its current one: plastic deformation) and its strokes become
        ``destination`` (``copy='DESTINATION'``) or the forward strokes
        carried by the result (``'FORWARD'``).  Returns the Registration.
        """
        return self.register_many([eid], frame, destination, n_regularize, prealign, copy, spacing)[eid]

    def register_many(self, eids, frame, destination, n_regularize=10, prealign="AUTO",
                      copy="DESTINATION", spacing=None):
        """Register several embeddings keyed at ``frame`` onto one destination.

        Each destination stroke goes to the end key of the one embedding whose
        registered lattice covers it best (largest share of its points inside
        the lattice; ties to the nearest registered source) — never to two
        (SPEC F4).  Returns {embedding id: Registration}.
        """
        frame = self._check_boundary(frame)
        if copy not in ("DESTINATION", "FORWARD"):
            raise AnimationError("copy must be 'DESTINATION' or 'FORWARD'")
        if destination.n_points == 0:
            raise AnimationError("the destination drawing has no stroke to register onto")
        embs = [self.embedding(i) for i in eids]
        if not embs:
            raise AnimationError("no embedding to register")
        results, sources, idx = {}, {}, {}
        for e in embs:
            i = e.key_index(frame)
            if i is None or e.keys[i].kind == END:
                raise AnimationError(f"embedding {e.id} has no start or breakdown key at frame {frame}")
            k, nk = e.keys[i], e.keys[i + 1]
            h = e.lattice.cell_size
            dest = destination.resampled_points(h / 2 if spacing is None else spacing)
            src_strokes = k.strokes
            if src_strokes.n_points == 0:
                raise AnimationError(f"embedding {e.id} has no stroke at frame {frame} to register")
            src = src_strokes.resampled_points(h / 2 if spacing is None else spacing)
            if k.kind != START:  # rest-lattice coordinates of a breakdown's strokes
                src = e.lattice.apply(e.lattice.embed_deformed(src, k.V), e.lattice.corners)
            try:
                results[e.id] = register_lattice(e.lattice, src, dest, V_init=nk.V,
                                                 n_regularize=n_regularize, prealign=prealign)
            except TransientError as err:
                raise AnimationError(f"registration of embedding {e.id} failed: {err}") from None
            sources[e.id] = e
            idx[e.id] = i
        # assign destination strokes
        owner = self._assign_strokes(embs, results, destination)
        saved = self.copy()
        try:
            for e in embs:
                i = idx[e.id]
                V = results[e.id].V
                self.set_key_lattice(e.id, e.keys[i + 1].frame, V, carry_strokes=False)
                if copy == "DESTINATION":
                    mine = destination.subset(np.flatnonzero(owner == e.id))
                else:
                    cur = self.embedding(e.id)
                    fwd, Bf, _ = cur._carrier(i, "fwd")
                    mine = fwd.with_points(Bf @ V)
                self.set_key_strokes(e.id, e.keys[i + 1].frame, mine)
        except TransientError:
            self.boundaries, self.embeddings, self.plane, self.next_id = saved._state()
            raise
        return results

    @staticmethod
    def _assign_strokes(embs, results, destination):
        """(S,) embedding id owning each destination stroke."""
        S = destination.n_strokes
        if len(embs) == 1:
            return np.full(S, embs[0].id)
        sidx = destination.stroke_index
        lengths = np.maximum(destination.lengths, 1)
        share = np.zeros((len(embs), S))
        dist = np.zeros((len(embs), S))
        for j, e in enumerate(embs):
            V = results[e.id].V
            pe = e.lattice.embed_deformed(destination.points, V)
            inside = (~pe.outside).astype(float)
            share[j] = np.bincount(sidx, inside, minlength=S) / lengths
            centre = V.mean(axis=0)
            d = np.hypot(*(destination.points - centre).T)
            dist[j] = np.bincount(sidx, d, minlength=S) / lengths
        score = share - 1e-9 * dist / (1.0 + dist.max())
        return np.array([e.id for e in embs])[np.argmax(score, axis=0)]

    def trace(self, eid, mode="BREAKDOWN", length=None):
        """Trace step of shift-and-trace (§4.1, Fig. 6).

        The interval after the embedding's end gets created (``length``
        frames, default the embedding's last segment's length) if the end is
        the last boundary.  'BREAKDOWN': the end key becomes a breakdown
        holding the embedded strokes carried to it, and the embedding extends
        to a new end key (static) at the next boundary.  'NEW_EMBEDDING': the
        carried strokes are copied to the end key and the start key of a new
        static embedding.  Returns (traced Strokes, embedding id holding them).
        """
        if mode not in ("BREAKDOWN", "NEW_EMBEDDING"):
            raise AnimationError("trace mode must be 'BREAKDOWN' or 'NEW_EMBEDDING'")
        e = self.embedding(eid)
        end = e.end_frame
        s = e.n_segments - 1
        fwd, Bf, _ = e._carrier(s, "fwd")
        traced = fwd.with_points(Bf @ e.keys[-1].V) if fwd.n_points else fwd
        if e.keys[-1].strokes.n_strokes:
            traced = e.keys[-1].strokes
        if traced.n_points == 0:
            raise AnimationError(f"embedding {eid} carries no stroke to trace")
        seg_len = e.segments[-1].spacing.f1 - e.segments[-1].spacing.f0
        length = seg_len if not length else _frame(length, "length")
        if length < 1:
            raise AnimationError("the traced interval must last at least one frame")
        saved = self.copy()
        try:
            b = list(self.boundaries)
            if end == b[-1]:
                b.append(end + length)
                self._install(b, self.embeddings)
            nxt = self._next_boundary(end)
            e = self.embedding(eid)
            if mode == "BREAKDOWN":
                last = e.keys[-1]
                keys = e.keys[:-1] + (Key(end, BREAKDOWN, last.V, traced),
                                      Key(nxt, END, last.V, Strokes.empty(traced)))
                segs = e.segments + (Segment(SpacingChart(end, nxt)),)
                cons = []
                for c in e.constraints:
                    p = e.constraint_position(c, last.V)
                    cons.append(c.replace(active=c.active + (c.active[-1],),
                                          trajectories=c.trajectories + (_static_trajectory(p),)))
                self._install(self.boundaries, self._replace_embedding(
                    self.embeddings, e.replace(keys=keys, segments=segs, constraints=cons)))
                return traced, eid
            self.set_key_strokes(eid, end, traced)
            new_id = self.add_embedding(end, traced, e.lattice.cell_size)
            return traced, new_id
        except TransientError:
            self.boundaries, self.embeddings, self.plane, self.next_id = saved._state()
            raise


# -- helpers -------------------------------------------------------------------
def _static_trajectory(p):
    return BezierTrajectory.static(np.asarray(p, dtype=np.float64))


def _with_endpoints(tr, start, end):
    """Trajectory with moved endpoints; the handles move with their endpoint."""
    cp = np.array(tr.control_points, dtype=np.float64)
    if start is not None:
        d = np.asarray(start) - cp[0, 0]
        cp[0, 0] += d
        cp[0, 1] += d
    if end is not None:
        d = np.asarray(end) - cp[-1, 3]
        cp[-1, 3] += d
        cp[-1, 2] += d
    return BezierTrajectory(cp)


def _default_trajectories(e, s, constraints):
    """Bézier fits (Schneider) to the default ARAP path of each constraint's
    point on segment ``s`` of ``e`` (§5.2), the path computed with the
    segment's other active constraints held on their trajectories."""
    others = [c for c in e.constraints
              if c.active[s] and c.trajectories[s] is not None and c.id not in {x.id for x in constraints}]
    interp = e.interpolation(s, tuple(c.id for c in others))
    ts = np.linspace(0.0, 1.0, TRAJECTORY_SAMPLES)
    idx, w = e.constraint_rows(constraints)
    paths = np.empty((len(constraints), len(ts), 2))
    for j, t in enumerate(ts):
        D = np.array([c.trajectories[s](t) for c in others]) if others else None
        V = interp(t, D)
        paths[:, j] = np.einsum("mk,mkd->md", w, V[idx])
    tol = TRAJECTORY_TOLERANCE * e.lattice.cell_size
    out = []
    for path in paths:
        if np.abs(path - path[0]).max() <= 1e-12:
            out.append(_static_trajectory(path[0]))
        else:
            out.append(BezierTrajectory.fit(path, tol))
    return out
