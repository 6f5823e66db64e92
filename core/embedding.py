# SPDX-License-Identifier: GPL-3.0-or-later
"""The value types of an animation: keys, segments, constraints, embeddings (§3.1).

An :class:`Embedding` is a square lattice (its topology, and its
axis-aligned rest corners at the start key) and a sequence of keys — a
start key, optional breakdown keys and an end key (Fig. 2c) — each lined up
with an interval boundary and holding the lattice corners ``V`` there and
the key's own strokes: a start key's strokes go forward, a breakdown's both
ways, an end key's backward (an end key may be empty).  Each key-to-key
*segment* has a spacing chart (§5.1) and a fade tag (§6 "Cross-fading");
each :class:`Constraint` has a Bézier trajectory per segment (§5.2).

A split (Fig. 4a) links both halves to the interval they were split from
(:class:`SplitLink`): until a half is edited it shows exactly what the
interval showed (``docs/exact_edits.md``).  An embedding checks its links
against its segments' inputs when it is built and drops a stale one, so any
edit of a half makes it use its own keys.

Value semantics: :class:`Key`, :class:`Segment`, :class:`Constraint` and
:class:`Embedding` are never modified in place; ``replace`` builds a new
one.  An embedding caches its engine results (ARAP interpolations and
factorizations, bilinear matrices of its key strokes) by the objects they
are computed from (:class:`InputCache`), so an edited embedding inherits
exactly the results that are still valid.

:func:`check_embedding` is the structural validation of one embedding inside
its animation (``LayerAnimation.validate`` runs it on every edit).
"""

import bisect

import numpy as np
import scipy.sparse as sp

from .arap import CONSTRAINT_RCOND, ARAPInterpolation, BilinearConstraints
from .bilinear import bilinear_weights
from .constraint_blend import ConstraintBlend, ExtraRow
from .errors import AnimationError, brief
from .pivot import PATHS as PIVOT_PATHS, Pivot, pivot_interpolation
from .spacing import SpacingChart
from .strokes import RADIUS, Strokes

__all__ = ["START", "BREAKDOWN", "END", "KINDS", "FADES", "PALETTE", "frame_number", "Key",
           "Segment", "SplitLink", "Constraint", "Embedding", "InputCache", "check_embedding",
           "check_embedding_context",
           "CONSTRAINT_SEPARATION", "check_new_constraints"]

START, BREAKDOWN, END = "START", "BREAKDOWN", "END"
KINDS = (START, BREAKDOWN, END)
FADES = ("NONE", "IN", "OUT")

#: Two constraints of one embedding closer than this many cell sizes (at the
#: start key) are the same point: the second one is refused.
CONSTRAINT_SEPARATION = 1e-3

#: Display colours given to new embeddings in turn (linear RGB).
PALETTE = (
    (0.90, 0.20, 0.20), (0.20, 0.65, 0.25), (0.20, 0.40, 0.90), (0.95, 0.60, 0.10),
    (0.60, 0.25, 0.80), (0.10, 0.70, 0.70), (0.85, 0.30, 0.60), (0.50, 0.50, 0.15),
)


def frame_number(value, what="frame"):
    """An integer frame from an int-like value, else AnimationError."""
    try:
        f = int(value)
    except (TypeError, ValueError, OverflowError):
        raise AnimationError(f"{what} must be an integer frame, got {value!r}") from None
    if f != value:
        raise AnimationError(f"{what} must be an integer frame, got {value!r}")
    return f


class _Value:
    """A value type: ``replace(**fields)`` builds a new one, nothing changes in place."""

    __slots__ = ()

    def replace(self, **kw):
        d = {k: getattr(self, k) for k in self.__slots__}
        d.update(kw)
        return type(self)(**d)


class Key(_Value):
    """One key of an embedding, lined up with an interval boundary.

    Parameters
    ----------
    frame : int
    kind : {'START', 'BREAKDOWN', 'END'}
    V : (K, 2) float64
        Lattice corner positions at this key (the rest corners at a start key).
        Kept read-only (a writeable array is copied first).
    strokes : Strokes
        The key's own strokes, in drawing-plane coordinates.
    match_speed : int or None
        At a breakdown, the id of the constraint whose speed is matched across
        the key (C1 timing, beyond the paper §8.2: both segments' charts are
        adjusted there when evaluated, see :meth:`.evaluation.Evaluation.timing`);
        None (the default) leaves the two charts as they are.
    """

    __slots__ = ("frame", "kind", "V", "strokes", "match_speed")

    def __init__(self, frame, kind, V, strokes, match_speed=None):
        self.frame = int(frame)
        self.match_speed = None if match_speed is None else int(match_speed)
        self.kind = kind
        V = np.asarray(V, dtype=np.float64)
        if V.flags.writeable:           # a key owns its corners: a caller's array may change
            V = V.copy()
            V.flags.writeable = False
        self.V = V
        self.strokes = strokes


class Segment(_Value):
    """What lives between two keys: the spacing chart, the fade tag and the pins.

    Parameters
    ----------
    spacing : SpacingChart
    fade : {'NONE', 'IN', 'OUT'}
    pins : (P, 4) array_like of float, optional
        Pinned correspondences of the segment's registration (beyond the
        paper, §8.2; :func:`.registration.register`'s ``pins``): per row the
        source ``(x, y)`` in the start key's space (the key's strokes as
        drawn) and the target ``(x, y)`` in the next key drawing's.  Kept
        read-only; default none.  A split or merge of the segment drops them
        (their target space is another key).
    share : float, optional
        The segment's share of the motion, in frames: None (the default)
        means its length.  A split at ``f`` gives the two halves
        ``share * S(f)`` and ``share * (1 - S(f))``, so removing the key
        between two segments joins their charts at
        ``S = share_left / (share_left + share_right)`` — the S(f) of the
        split that made that key, whatever was retimed since (§5.1).
    link : SplitLink, optional
        Set by a split while the segment is unedited: it is then evaluated
        as the interval it was split from (see :class:`SplitLink`).
    pivot : Pivot, optional
        The segment's pivot transform (beyond the paper, §8.2;
        :mod:`.pivot`): one of the embedding's constraints whose point
        carries the segment's rigid part, and its default path.  Default
        none (the lattice mean on a straight line, SPEC F5).
    """

    __slots__ = ("spacing", "fade", "pins", "share", "link", "pivot")

    def __init__(self, spacing, fade="NONE", pins=None, share=None, link=None, pivot=None):
        self.pivot = pivot
        self.spacing = spacing
        self.fade = fade
        P = np.zeros((0, 4)) if pins is None else np.array(pins, dtype=np.float64).reshape(-1, 4)
        P.flags.writeable = False
        self.pins = P
        self.share = None if share is None else float(share)
        self.link = link

    def share_or_length(self):
        """The share of the motion (:attr:`share`), its length when none is stored."""
        return self.share if self.share is not None else float(self.spacing.f1 - self.spacing.f0)


class SplitLink(_Value):
    """The interval an unedited half of a split still shows (§3.2, Fig. 4a; §5.2).

    ARAP interpolation is not transitive (§5.2) and a breakdown holds one
    stroke set (Fig. 2b), so two halves interpolated from the breakdown's
    lattice and strokes would show other strokes than the interval did.
    Until a half is edited it is evaluated as its ``parent``: the parent's
    ARAP path and constraints at the parent's ``t = S(f)``, cross-fading the
    parent's key strokes — every frame shows exactly what it showed before
    the split.  Its own keys, chart and trajectories (what the paper's
    split makes) take over at its first edit.

    Parameters
    ----------
    parent : Embedding
        The interval split, as a one-segment embedding (its two keys, its
        segment, its constraints with one entry each).
    corners : LatticeEmbedding, optional
        The owner's rest corners in the parent's lattice, when the owner has
        another lattice (a split with new embeddings: the new embedding's
        fresh lattice rides on the old one); None when the lattices are the
        same object.
    inputs : tuple, optional
        What the owner's segment was made of when the link was set (its
        keys' lattices and strokes, chart, fade, pins, constraints; see
        :func:`segment_inputs`).  None until an :class:`Embedding` adopts
        the link; an embedding whose segment differs from them drops it,
        so any edit of a half (a key's lattice or strokes, the spacing,
        the fade, a constraint, the lattice, a retime of its keys) makes
        it use its own data.
    """

    __slots__ = ("parent", "corners", "inputs")

    def __init__(self, parent, corners=None, inputs=None):
        self.parent = parent
        self.corners = corners
        self.inputs = inputs

    @property
    def frames(self):
        """(f0, f1) of the parent interval."""
        return self.parent.keys[0].frame, self.parent.keys[1].frame

    def same_parent(self, other):
        """True when ``other`` (a SplitLink) shows the same parent interval (the
        same object, or one of equal content, e.g. after a save and reload)."""
        p, q = self.parent, other.parent
        if p is q:
            return True
        if not p.lattice.equals(q.lattice) or p.segments[0].spacing != q.segments[0].spacing \
                or p.segments[0].fade != q.segments[0].fade or p.segments[0].pivot != q.segments[0].pivot:
            return False
        return all(a.frame == b.frame and a.kind == b.kind and np.array_equal(a.V, b.V)
                   and a.strokes.equals(b.strokes) for a, b in zip(p.keys, q.keys))


def _trajectory_bytes(tr):
    return None if tr is None else np.asarray(tr.control_points).tobytes()


def segment_inputs(e, s):
    """What segment ``s`` of ``e`` is made of, as ``(objects, values)``.

    ``objects`` (compared by identity: they are never modified in place)
    are the lattice and the two keys' corners and strokes; ``values``
    (compared by value) the key frames, the chart, the fade, the pins and
    every constraint's location, flags, leader and trajectory on ``s``.
    """
    k0, k1, seg = e.keys[s], e.keys[s + 1], e.segments[s]
    objects = (e.lattice, k0.V, k0.strokes, k1.V, k1.strokes)
    values = (k0.frame, k1.frame, seg.spacing, seg.fade, seg.pins.tobytes(), _soft_sliding(e, s), tuple(
        (c.id, c.cell, c.uv.tobytes(), c.active[s], c.edited[s], c.leader,
         _trajectory_bytes(c.trajectories[s])) for c in e.constraints), seg.pivot)
    return objects, values


def _soft_sliding(e, s):
    """The soft weights and slide paths of segment ``s``'s constraints, as
    segment inputs (``()`` when every constraint is hard and fixed)."""
    return tuple((c.id, c.weight(s), c.slide) for c in e.constraints if c.weights or c.slide)


def _same_inputs(a, b):
    return all(x is y for x, y in zip(a[0], b[0])) and a[1] == b[1]


class Constraint(_Value):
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
    edited : tuple of bool, one per segment, optional
        Whether the user shaped the trajectory of each segment (tangents
        dragged, a sketch, a G1 alignment).  An unedited trajectory is the
        fit of the point's default ARAP path and is refit whenever the
        embedding's constraints or keys change (``Edits._refit``); an
        edited one keeps its handles.  Default: none edited.
    match_speed : bool
        With ``chain_prev``: the point's speed is matched across the key
        where the chain meets (C1 timing, beyond the paper §8.2; the charts
        of both sides are adjusted when evaluated, see
        :meth:`.evaluation.Evaluation.timing`).  Default False.
    weights : tuple of float, one per segment, optional
        Soft constraint weight in [0, 1] of each segment (beyond the paper,
        §8.2, :mod:`.constraint_blend`): 1 is the hard constraint, 0 the
        path as if the constraint were off.  Default: all 1.
    slide : (n, 2) float or None
        A sliding constraint's path: the material points (rest lattice
        positions, a polyline through the constraint's point) it may hold,
        the one nearest its target at each frame
        (:func:`.constraint_blend.slide_path`).  Default None (a fixed point).
    """

    __slots__ = ("id", "cell", "uv", "active", "trajectories", "chain_prev", "leader", "edited",
                 "match_speed", "weights", "slide")

    def __init__(self, id, cell, uv, active, trajectories, chain_prev=None, leader=None, edited=None,
                 match_speed=False, weights=None, slide=None):
        self.weights = None if weights is None else tuple(float(w) for w in weights)
        if self.weights is not None and all(w == 1.0 for w in self.weights):
            self.weights = None
        self.slide = None if slide is None else tuple(
            (float(x), float(y)) for x, y in np.asarray(slide, dtype=np.float64).reshape(-1, 2))
        self.match_speed = bool(match_speed)
        self.id = int(id)
        self.cell = int(cell)
        self.uv = np.asarray(uv, dtype=np.float64).reshape(2)
        self.active = tuple(bool(a) for a in active)
        self.trajectories = tuple(trajectories)
        self.chain_prev = None if chain_prev is None else (int(chain_prev[0]), int(chain_prev[1]))
        self.leader = None if leader is None else (int(leader[0]), int(leader[1]))
        self.edited = (False,) * len(self.active) if edited is None else tuple(bool(x) for x in edited)

    def weight(self, s):
        """Soft weight of segment ``s`` (1.0: hard)."""
        return 1.0 if self.weights is None else self.weights[s]

    def weights_of(self, segments):
        """``weights`` for a new list of segment indices (slices and copies of
        this constraint's segments, as an edit rearranges them), None when all 1."""
        return None if self.weights is None else tuple(self.weights[s] for s in segments)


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
        ``len(keys) - 1`` of them.  A segment's :class:`SplitLink` is adopted
        (its inputs recorded) when it has none yet, and dropped when the
        segment is no longer made of the inputs it recorded.
    constraints : sequence of Constraint
    name : str
    """

    __slots__ = ("id", "color", "lattice", "keys", "segments", "constraints", "name", "_cache", "_memo")

    def __init__(self, id, color, lattice, keys, segments, constraints=(), name=""):
        self.id = int(id)
        self.color = tuple(float(c) for c in color)
        self.lattice = lattice
        self.keys = tuple(keys)
        self.constraints = tuple(constraints)
        self.segments = tuple(segments)
        if any(sg.link is not None for sg in self.segments):
            self.segments = self._checked_links()
        if any(sg.pivot is not None for sg in self.segments):
            self.segments = self._checked_pivots()
        self.name = str(name)
        self._cache = InputCache()
        # per-segment results of this object (its inputs never change): what a
        # frame update looks up, without building the input-cache keys
        self._memo = {}

    def replace(self, **kw):
        """A new embedding with some fields changed.

        It inherits the cached engine results whose inputs it still holds
        (the same lattice, key corners and key strokes; see
        :class:`InputCache`), so a result can never be stale: an edit that
        changes a key's lattice or strokes recomputes what depends on that
        key only, and a new lattice recomputes everything.
        """
        d = {k: getattr(self, k) for k in self.__slots__ if k not in ("_cache", "_memo")}
        d.update(kw)
        new = Embedding(**d)
        new._cache = self._cache.kept(new._inputs())
        return new

    def _checked_links(self):
        """The segments with their split links adopted (inputs recorded) or,
        where the segment is no longer what it was linked with, dropped."""
        out = []
        for s, sg in enumerate(self.segments):
            if sg.link is not None:
                try:
                    now = segment_inputs(self, s)
                except (IndexError, AttributeError, TypeError):
                    now = None      # malformed: check_embedding reports it
                if now is None:
                    sg = sg.replace(link=None)
                elif sg.link.inputs is None:
                    sg = sg.replace(link=sg.link.replace(inputs=now))
                elif not _same_inputs(sg.link.inputs, now):
                    sg = sg.replace(link=None)
            out.append(sg)
        return tuple(out)

    def _checked_pivots(self):
        """The segments without the pivots whose constraint is gone (removed, or
        left behind by a split with new embeddings): a pivot is one of the
        embedding's constraints."""
        ids = {c.id for c in self.constraints}
        return tuple(sg.replace(pivot=None) if sg.pivot is not None and sg.pivot.constraint not in ids
                     else sg for sg in self.segments)

    def pivot_of(self, s, active_ids=None):
        """The :class:`~.pivot.Pivot` of segment ``s`` when its constraint is
        active there (among ``active_ids``, default the active ones), else None."""
        pv = self.segments[s].pivot
        if pv is None:
            return None
        if active_ids is None:
            active_ids = tuple(c.id for c in self.constraints if c.active[s])
        return pv if pv.constraint in active_ids else None

    def _pivot_interpolation(self, s, active_ids, pivot):
        """The :class:`~.pivot.PivotInterpolation` of segment ``s`` (cached by its
        inputs like :meth:`interpolation`; the factorization is the same one)."""
        cons = [self.constraint(i) for i in active_ids]
        where = tuple((c.cell, float(c.uv[0]), float(c.uv[1])) for c in cons)
        pc = self.constraint(pivot.constraint)
        exact = not pc.edited[s] and pc.leader is None
        lat, V0, V1 = self.lattice, self.keys[s].V, self.keys[s + 1].V
        values = where + (("pivot", tuple(active_ids).index(pivot.constraint), pivot.path, exact),)
        interp = self._cache.get("pivot", (lat, V0, V1), values)
        if interp is None:
            # the segment's ARAP interpolation without the pivot (its factor, rows and angles)
            segs = self.segments[:s] + (self.segments[s].replace(pivot=None),) + self.segments[s + 1:]
            plain = self.replace(segments=segs).interpolation(s, active_ids)
            self._cache.put("factor", (lat,), where, plain.factor)
            interp = pivot_interpolation(plain, values[-1][1], pivot.path, exact, lat.corners)
            self._cache.put("pivot", (lat, V0, V1), values, interp)
        return interp

    def _inputs(self):
        """ids of the objects the engine caches of this embedding may depend on."""
        return ({id(self.lattice)} | {id(k.V) for k in self.keys}
                | {id(k.strokes) for k in self.keys})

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
        frames = self._memo.get("frames")
        if frames is None:      # the keys never change (see ``_memo``)
            frames = self._memo["frames"] = tuple(k.frame for k in self.keys)
        if frame < frames[0] or frame >= frames[-1]:
            return None
        # bisect_right is searchsorted(side="right") over the sorted frames, without
        # building an array per call (every embedding, every frame, §5)
        return bisect.bisect_right(frames, frame) - 1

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
        return self.lattice.cell_corners[cells], bilinear_weights(uv)

    def constraint_position(self, c, V):
        """(2,) position of constraint ``c`` in a lattice with corners V (K, 2)."""
        idx, w = self.constraint_rows([c])
        return w[0] @ V[idx[0]]

    # -- engine (cached by their inputs, see InputCache) ---------------------
    def interpolation(self, s, active_ids=None):
        """The ARAP interpolation of segment ``s`` under the given active constraints.

        Built once per (key lattices, constraint locations) and cached; the
        factorization, which depends on the lattice and the constraint
        locations only, is shared by every segment (§5, Appendix A).
        """
        if active_ids is None:
            active_ids = tuple(c.id for c in self.constraints if c.active[s])
        memo = self._memo.get(("arap", s, active_ids))
        if memo is not None:
            return memo
        pivot = self.pivot_of(s, active_ids)
        if pivot is not None:       # beyond the paper (§8.2): the rigid part about the pivot
            memo = self._memo[("arap", s, active_ids)] = self._pivot_interpolation(s, active_ids, pivot)
            return memo
        cons = [self.constraint(i) for i in active_ids]
        where = tuple((c.cell, float(c.uv[0]), float(c.uv[1])) for c in cons)
        lat, V0, V1 = self.lattice, self.keys[s].V, self.keys[s + 1].V
        interp = self._cache.get("arap", (lat, V0, V1), where)
        if interp is None:
            rows = self.constraint_rows(cons)
            bc = None if rows is None else BilinearConstraints(*rows)
            interp = ARAPInterpolation(lat.triangles, V0, V1, constraints=bc, V_rest=lat.corners,
                                       factor=self._cache.get("factor", (lat,), where))
            self._cache.put("factor", (lat,), where, interp.factor)
            self._cache.put("arap", (lat, V0, V1), where, interp)
        self._memo[("arap", s, active_ids)] = interp
        return interp

    def constraint_blend(self, s, base_ids, extra_ids):
        """The soft and sliding constraints ``extra_ids`` of segment ``s`` on top
        of its interpolation under the hard ones ``base_ids``
        (:class:`~.constraint_blend.ConstraintBlend`, beyond the paper §8.2).

        Cached like the interpolations: it depends on the lattice, the base's
        factor and the constraints' locations and slide paths, not on
        the keys or the weights.
        """
        memo = self._memo.get(("blend", s, base_ids, extra_ids))
        if memo is not None:
            return memo
        interp = self.interpolation(s, base_ids)
        base = [self.constraint(i) for i in base_ids]
        extra = [self.constraint(i) for i in extra_ids]
        where = (tuple((c.cell, float(c.uv[0]), float(c.uv[1])) for c in base),
                 tuple((c.cell, float(c.uv[0]), float(c.uv[1]), c.slide) for c in extra))
        blend = self._cache.get("blend", (self.lattice,), where)
        if blend is None:
            blend = self._cache.put("blend", (self.lattice,), where, ConstraintBlend(
                self.lattice, interp.factor, self.constraint_rows(base),
                [ExtraRow(c.cell, c.uv, c.slide) for c in extra]))
        self._memo[("blend", s, base_ids, extra_ids)] = blend
        return blend

    def _carrier_inputs(self, k):
        # a start key's strokes are embedded in the rest lattice, others in V
        return (self.lattice, k.strokes) if k.kind == START else (self.lattice, k.strokes, k.V)

    def _carrier(self, s, which):
        """(strokes, B, radius) of a segment: 'fwd' (key s) or 'bwd' (key s+1)
        strokes, their bilinear matrix (N, K) in that key's lattice and their
        radius (N,)."""
        memo = self._memo.get((which, s))
        if memo is not None:
            return memo
        k = self.keys[s] if which == "fwd" else self.keys[s + 1]
        inputs = self._carrier_inputs(k)
        hit = self._cache.get("carrier", inputs)
        if hit is None:
            if k.kind == START:
                emb = self._cache.get("start embedding", inputs)
                if emb is None:
                    emb = self.lattice.embed(k.strokes.points)
            else:
                emb = self.lattice.embed_deformed(k.strokes.points, k.V, offsets=k.strokes.offsets)
            hit = self._cache.put("carrier", inputs, (), (
                k.strokes, self.lattice.bilinear_matrix(emb).tocsr(), np.asarray(
                    k.strokes.point_attrs.get(RADIUS, np.full(k.strokes.n_points, 0.01)), float)))
        self._memo[(which, s)] = hit
        return hit

    def keep_start_embedding(self, embedding):
        """Keep ``embedding``, the start key's stroke points embedded in the rest
        lattice (what ``self.lattice.embed(self.keys[0].strokes.points)`` gives;
        a registration embeds them anyway, the vertices of its resampled
        source), for the forward carrier of segment 0 to use instead of
        embedding them again.  Kept by every edited embedding that keeps the
        lattice and the start key's strokes (:class:`InputCache`)."""
        k = self.keys[0]
        if k.kind == START and len(embedding.cell) == k.strokes.n_points:
            self._cache.put("start embedding", self._carrier_inputs(k), (), embedding)

    def _static(self, s):
        """True when segment ``s``'s two keys hold the same corners (a static
        interval: without constraints its ARAP path stays at them, §5)."""
        memo = self._memo.get(("static", s))
        if memo is None:
            V0, V1 = self.keys[s].V, self.keys[s + 1].V
            memo = self._memo[("static", s)] = V0 is V1 or bool(np.array_equal(V0, V1))
        return memo

    def _frame_layout(self, s, with_fwd, with_bwd):
        """What every frame of segment ``s`` showing the forward and/or backward
        strokes shares: ``(B, strokes, radii)`` with ``B`` the carriers' bilinear
        matrices stacked (N, K) (one product ``B @ V`` places every point, row
        for row the products of each set), ``strokes`` the sets joined
        (:meth:`.Strokes.concatenate`: offsets and attributes, the positions
        unused) and ``radii`` each set's radius (N_i,), to be scaled by its
        cross-fade weight (§6)."""
        key = ("layout", s, with_fwd, with_bwd)
        memo = self._memo.get(key)
        if memo is not None:
            return memo
        sets = [self._carrier(s, which) for which, on in (("fwd", with_fwd), ("bwd", with_bwd)) if on]
        if len(sets) == 1:
            strokes, B, r = sets[0]
            layout = (B, strokes, (r,))
        else:
            joined = Strokes.concatenate([Strokes(st.points, st.offsets, {**st.point_attrs, RADIUS: r},
                                                  st.stroke_attrs, validate=False) for st, _, r in sets])
            layout = (sp.vstack([B for _, B, _ in sets], format="csr"), joined, tuple(r for _, _, r in sets))
        self._memo[key] = layout
        return layout

    def _backward_is_copy(self, s):
        """True when key s+1's strokes are exactly key s's strokes carried to
        key s+1's lattice (same strokes and attributes, positions within
        1e-9 cell sizes)."""
        nxt = self.keys[s + 1]
        memo = self._memo.get(("copy", s))
        if memo is not None:
            return memo
        inputs = self._carrier_inputs(self.keys[s]) + (nxt.strokes, nxt.V)
        hit = self._cache.get("copy", inputs)
        if hit is None:
            fwd, Bf, _ = self._carrier(s, "fwd")
            bwd = nxt.strokes
            hit = self._cache.put("copy", inputs, (), (
                fwd.n_points > 0 and fwd.equals(bwd, points=False)
                and bool(np.abs(Bf @ nxt.V - bwd.points).max() <= 1e-9 * self.lattice.cell_size)))
        self._memo[("copy", s)] = hit
        return hit


class InputCache:
    """Engine results of an embedding, keyed by the inputs they come from.

    A key is a name, the input objects — compared by identity: lattices,
    key corner arrays and strokes are values, never modified in place — and
    plain hashable values (constraint locations).  An entry holds on to its
    input objects, so their ids cannot be reused while it exists.  An edited
    embedding keeps the entries whose input objects it still holds
    (:meth:`kept`), so there is no hand-kept list of what an edit
    invalidates.
    """

    __slots__ = ("_entries",)

    def __init__(self, entries=None):
        self._entries = {} if entries is None else entries

    def get(self, name, objects, values=()):
        """The cached result, or None."""
        hit = self._entries.get((name, tuple(map(id, objects)), values))
        return None if hit is None else hit[1]

    def put(self, name, objects, values, result):
        """Cache ``result`` and return it."""
        self._entries[(name, tuple(map(id, objects)), values)] = (tuple(objects), result)
        return result

    def kept(self, live):
        """A cache with the entries whose input objects all have ids in ``live`` (a set)."""
        return InputCache({k: v for k, v in self._entries.items() if live.issuperset(k[1])})

    def __len__(self):
        return len(self._entries)


def check_embedding(e, bset, by_id):
    """Raise AnimationError unless embedding ``e`` is well formed in its animation.

    Parameters
    ----------
    e : Embedding
    bset : set of int
        The animation's interval boundaries (every key must be on one).
    by_id : dict of int -> Embedding
        The animation's embeddings (chain and leader references must exist).
    """
    where = f"embedding {e.id}"
    keys = e.keys
    if len(keys) < 2:
        raise AnimationError(f"{where}: needs a start key and an end key")
    kinds = [k.kind for k in keys]
    if kinds[0] != START or kinds[-1] != END or any(k != BREAKDOWN for k in kinds[1:-1]):
        raise AnimationError(f"{where}: keys must be START, BREAKDOWN*, END, got {brief(kinds)}")
    frames = [k.frame for k in keys]
    if any(f1 <= f0 for f0, f1 in zip(frames, frames[1:])):
        raise AnimationError(f"{where}: key frames must strictly increase, got {brief(frames)}")
    missing = [f for f in frames if f not in bset]
    if missing:
        raise AnimationError(f"{where}: keys at {brief(missing)} are not on an interval boundary")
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
        if seg.pins.ndim != 2 or seg.pins.shape[1] != 4 or not np.all(np.isfinite(seg.pins)):
            raise AnimationError(f"{where}: segment {s} pins must be (P, 4) finite")
        if seg.share is not None and not (np.isfinite(seg.share) and seg.share > 0):
            raise AnimationError(f"{where}: segment {s} share must be a positive number")
        if seg.link is not None:
            _check_link(seg.link, frames[s], frames[s + 1], K, f"{where}: segment {s} link")
        if seg.pivot is not None and (not isinstance(seg.pivot, Pivot) or seg.pivot.path not in PIVOT_PATHS
                                      or seg.pivot.constraint not in [c.id for c in e.constraints]):
            raise AnimationError(f"{where}: segment {s} pivot must name one of its constraints and a path "
                                 f"in {PIVOT_PATHS}")
    cids = [c.id for c in e.constraints]
    if len(set(cids)) != len(cids):
        raise AnimationError(f"{where}: constraint ids must be unique")
    for c in e.constraints:
        if not 0 <= c.cell < e.lattice.n_cells or not np.all(np.isfinite(c.uv)):
            raise AnimationError(f"{where}: constraint {c.id} location is not in the lattice")
        if len(c.active) != len(e.segments) or len(c.trajectories) != len(e.segments) \
                or len(c.edited) != len(e.segments):
            raise AnimationError(f"{where}: constraint {c.id} needs one flag, one edited "
                                 f"flag and one trajectory per segment")
        if c.weights is not None and (len(c.weights) != len(e.segments) or not all(
                0.0 <= w <= 1.0 for w in c.weights)):
            raise AnimationError(f"{where}: constraint {c.id} needs one weight in [0, 1] per segment")
        if c.slide is not None and not (len(c.slide) >= 2 and np.all(np.isfinite(c.slide))):
            raise AnimationError(f"{where}: constraint {c.id} slide path must be two or more finite points")
        _check_references(c, e, by_id, where)


def check_embedding_context(e, bset, by_id):
    """Raise AnimationError unless an embedding already checked whole
    (:func:`check_embedding`) fits another animation state: its keys lie on
    the boundaries ``bset`` and its constraints' chain and leader references
    exist in ``by_id``.  These are the only checks of :func:`check_embedding`
    that read anything but ``e`` (immutable), in the same order and with the
    same messages, so for such an embedding the two raise alike.
    """
    where = f"embedding {e.id}"
    missing = [k.frame for k in e.keys if k.frame not in bset]
    if missing:
        raise AnimationError(f"{where}: keys at {brief(missing)} are not on an interval boundary")
    for c in e.constraints:
        _check_references(c, e, by_id, where)


def _check_references(c, e, by_id, where):
    """Raise AnimationError unless constraint ``c``'s chain and leader references exist."""
    for ref, what in ((c.chain_prev, "chained"), (c.leader, "leader")):
        if ref is None:
            continue
        other = by_id.get(ref[0])
        if other is None or ref[1] not in [x.id for x in other.constraints]:
            raise AnimationError(f"{where}: constraint {c.id} refers to a missing "
                                 f"{what} constraint {ref}")
        if what == "leader" and ref[0] == e.id:
            raise AnimationError(f"{where}: constraint {c.id} cannot lead itself")


def _check_link(link, f0, f1, K, where):
    """Raise AnimationError unless ``link`` is a split link a segment on frames
    ``[f0, f1]`` of an embedding with K corners can be evaluated by."""
    p = link.parent if isinstance(link, SplitLink) else None
    if not isinstance(p, Embedding) or len(p.keys) != 2 or len(p.segments) != 1 \
            or p.segments[0].link is not None:
        raise AnimationError(f"{where}: the parent must be a one-segment embedding")
    g0, g1 = link.frames
    if not g0 <= f0 < f1 <= g1:
        raise AnimationError(f"{where}: the parent interval {g0}..{g1} does not hold {f0}..{f1}")
    sp = p.segments[0].spacing
    if not isinstance(sp, SpacingChart) or (sp.f0, sp.f1) != (g0, g1) or p.segments[0].fade not in FADES:
        raise AnimationError(f"{where}: the parent's spacing must span frames {g0}..{g1}")
    Kp = p.lattice.n_corners
    for k in p.keys:
        if k.V.shape != (Kp, 2) or not np.all(np.isfinite(k.V)) or not isinstance(k.strokes, Strokes):
            raise AnimationError(f"{where}: the parent's keys must hold ({Kp}, 2) finite corners and strokes")
    for c in p.constraints:
        if not 0 <= c.cell < p.lattice.n_cells or len(c.active) != 1 or len(c.trajectories) != 1 \
                or len(c.edited) != 1 or c.trajectories[0] is None:
            raise AnimationError(f"{where}: the parent's constraint {c.id} is malformed")
    cm = link.corners
    if cm is None:
        if Kp != K:
            raise AnimationError(f"{where}: the parent's lattice has {Kp} corners, not {K}")
    elif len(cm) != K or (K and not (0 <= cm.cell.min() and cm.cell.max() < p.lattice.n_cells)) \
            or not np.all(np.isfinite(cm.uv)):
        raise AnimationError(f"{where}: the corner map must place {K} corners in the parent's lattice")


def check_new_constraints(e, before=None):
    """Raise AnimationError unless the constraints ``e`` gained can be met (§5.2, Appendix A).

    A constraint is *new* when ``before`` (the same embedding before the
    edit, or None) has none with its id at the same place in the same
    lattice: added, moved, chained, a follower, or carried by a trace or a
    split into a new lattice.  A new constraint is refused within
    :data:`CONSTRAINT_SEPARATION` cell sizes of another one of ``e`` (the
    message names it), or when the bilinear rows of all of ``e``'s
    constraints are dependent (rank-deficient ``C``, the criterion of the
    ARAP solve: more than four in one cell, …).  Constraints ``e`` already
    held are not judged again, so an older file keeps loading and editing.

    Parameters
    ----------
    e : Embedding
    before : Embedding or None
    """
    if not e.constraints:
        return
    same_lattice = before is not None and before.lattice is e.lattice
    old = {c.id: c for c in before.constraints} if same_lattice else {}
    new = [c for c in e.constraints
           if c.id not in old or old[c.id].cell != c.cell or not np.array_equal(old[c.id].uv, c.uv)]
    if not new:
        return
    P = np.array([e.constraint_position(c, e.lattice.corners) for c in e.constraints])
    ids = [c.id for c in e.constraints]
    tol = CONSTRAINT_SEPARATION * e.lattice.cell_size
    for c in new:
        i = ids.index(c.id)
        d = np.hypot(*(P - P[i]).T)
        d[i] = np.inf
        j = int(np.argmin(d))
        if d[j] <= tol:
            raise AnimationError(
                f"embedding {e.id} already has constraint {ids[j]} at ({P[j, 0]:.4g}, {P[j, 1]:.4g}) "
                f"(within {CONSTRAINT_SEPARATION:g} of a cell): select it (Select Constraint) "
                "instead of adding another there")
    idx, w = e.constraint_rows(e.constraints)
    C = BilinearConstraints(idx, w).matrix(e.lattice.n_corners)
    ev = np.linalg.eigvalsh((C @ C.T).toarray())
    if ev[-1] <= 0 or ev[0] <= CONSTRAINT_RCOND * ev[-1]:
        c = new[-1]
        near = [ids[k] for k in range(len(ids))
                if ids[k] != c.id and np.intersect1d(idx[k], idx[ids.index(c.id)]).size]
        raise AnimationError(
            f"constraint {c.id} of embedding {e.id} cannot be met together with constraint(s) "
            f"{', '.join(map(str, near)) or 'already there'} (their lattice cells hold more "
            "constraints than they have corners): move or remove one (Select Constraint)")
