# SPDX-License-Identifier: GPL-3.0-or-later
"""Matching key drawings: pose-to-pose registration and tracing (§4).

Pose-to-pose (§4.2): the strokes of a key are registered onto the next key
drawing (:func:`~.registration.register`); the next key's lattice becomes
the registered one and each destination stroke goes to the one embedding
whose registered lattice covers it best.  Shift-and-trace (§4.1): the
strokes an embedding carries to its end key become a breakdown key (or the
start of a new embedding) there.  Gliding (:meth:`Matching.glide`): the
registration prepared once and re-run from a lattice being warped.  Pins
(``Segment.pins``, :meth:`Matching.add_pin` and the others): correspondences
of a segment that its registration and gliding honour (§8.2, beyond the
paper).  :class:`Matching` holds these methods of
:class:`~.animation.LayerAnimation` (mixed into it); each runs as one
transaction (``LayerAnimation._transaction``).
"""

import numpy as np

from .edits import static_trajectory
from .embedding import BREAKDOWN, END, START, Key, Segment, frame_number
from .errors import AnimationError, TransientError
from .lattice import LatticeEmbedding
from .registration import Glide, destination_tree_for, register as register_lattice, roughness
from .validate import finite_points
from .spacing import SpacingChart
from .strokes import Strokes

__all__ = ["Matching"]


def _point(value, what):
    """(1, 2) float64 of one finite (x, y), else AnimationError."""
    try:
        p = np.asarray(value, dtype=np.float64).reshape(1, 2)
    except (TypeError, ValueError):
        raise AnimationError(f"{what} must be one (x, y) point, got {value!r}") from None
    return finite_points(p, AnimationError, what, 1)


class _Corners:
    """A lattice as :meth:`Matching._assign_strokes` reads a Registration (``.V``)."""

    __slots__ = ("V",)

    def __init__(self, V):
        self.V = V


class Matching:
    """Registration and tracing of :class:`~.animation.LayerAnimation`."""

    def register(self, eid, frame, destination, n_regularize=10, prealign="AUTO",
                 copy="DESTINATION", spacing=None, reset=False, warp=None):
        """Pose-to-pose (§4.2): register the strokes of the key of ``eid`` at
        ``frame`` onto ``destination`` (Strokes of the next key drawing).

        The next key's lattice becomes the registered lattice and its strokes
        become ``destination`` (``copy='DESTINATION'``) or the forward strokes
        carried by the result (``'FORWARD'``).  The registration starts from
        the next key's current lattice (plastic deformation: an earlier
        Register or Shift is its start), or with ``reset`` from this key's
        own lattice — start over: the result a first Register gives, whatever
        was done since.  The segment's pins are honoured either way.
        ``warp``: the global warp after an 'AUTO' pre-alignment
        (:func:`~.registration.register`; ``None``: its default, on).
        Returns the Registration.
        """
        return self.register_many([eid], frame, destination, n_regularize, prealign, copy, spacing,
                                  reset, warp)[eid]

    def register_many(self, eids, frame, destination, n_regularize=10, prealign="AUTO",
                      copy="DESTINATION", spacing=None, reset=False, warp=None):
        """Register several embeddings keyed at ``frame`` onto one destination.

        Each destination stroke goes to the end key of the one embedding whose
        registered lattice covers it best (largest share of its points inside
        the lattice; ties to the nearest registered source) — never to two
        (SPEC F4).  The destination is resampled and its tree built once per
        resampling spacing, for every embedding alike.  ``reset`` as in
        :meth:`register`.  The pre-alignment never spins a drawing: its
        candidates are compared up to the drawings' own roughness
        (:func:`~.prealign.roughness` of the key's strokes and of the
        destination).  ``warp`` as in :meth:`register`.  Returns {embedding id: Registration}.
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
        trees = {}   # resampling spacing -> (destination points, their tree): one per spacing
        rough = []   # the destination's roughness, measured when a registration needs it

        def noise_of(k):
            def noise():
                if not rough:
                    rough.append(roughness(destination.points, destination.stroke_index))
                return max(rough[0], roughness(k.points, k.stroke_index))
            return noise
        for e in embs:
            i = e.key_index(frame)
            if i is None or e.keys[i].kind == END:
                raise AnimationError(f"embedding {e.id} has no start or breakdown key at frame {frame}")
            nk = e.keys[i + 1]
            step = e.lattice.cell_size / 2 if spacing is None else spacing
            src = self._registration_source(e, i, step)
            pins = self._registration_pins(e, i)
            try:
                if step not in trees:
                    dest = destination.resampled_points(step)
                    # register_lattice refuses non-finite points itself (no tree then)
                    trees[step] = (dest, destination_tree_for(dest) if np.isfinite(dest).all() else None)
                dest, tree = trees[step]
                results[e.id] = register_lattice(e.lattice, src, dest, V_init=e.keys[i].V if reset else nk.V,
                                                 n_regularize=n_regularize, prealign=prealign,
                                                 pins=pins, destination_tree=tree,
                                                 noise=noise_of(e.keys[i].strokes), warp=warp,
                                                 source_embedding=self._source_embedding(e, i, src))
            except TransientError as err:
                raise AnimationError(f"registration of embedding {e.id} failed: {err}") from None
            sources[e.id] = e
            idx[e.id] = i
        # assign destination strokes
        owner = self._assign_strokes(embs, results, destination)
        with self._transaction():
            for e in embs:
                i = idx[e.id]
                V = results[e.id].V
                self.set_key_lattice(e.id, e.keys[i + 1].frame, V, carry_strokes=False)
                if copy == "DESTINATION":
                    sel = np.flatnonzero(owner == e.id)
                    # every stroke (one embedding): the destination itself, not a copy of it
                    mine = destination if len(sel) == destination.n_strokes else destination.subset(sel)
                else:
                    cur = self.embedding(e.id)
                    fwd, Bf, _ = cur._carrier(i, "fwd")
                    mine = fwd.with_points(Bf @ V)
                self.set_key_strokes(e.id, e.keys[i + 1].frame, mine)
        return results

    @staticmethod
    def _registration_source(e, i, step):
        """(N, 2) rest-lattice points of key ``i``'s strokes resampled every ``step``."""
        k = e.keys[i]
        if k.strokes.n_points == 0:
            raise AnimationError(f"embedding {e.id} has no stroke at frame {k.frame} to register")
        src = k.strokes.resampled_points(step)
        if k.kind != START:  # rest-lattice coordinates of a breakdown's strokes
            src = e.lattice.apply(e.lattice.embed_deformed(src, k.V), e.lattice.corners)
        return src

    @staticmethod
    def _source_embedding(e, i, src):
        """``e.lattice.embed(src)`` for a start key's resampled strokes (the
        registration's own first step), its first rows — the stroke vertices
        (``Strokes.resampled_points``) — kept for the forward carrier
        (:meth:`~.embedding.Embedding.keep_start_embedding`: the first frame
        shown after Register need not embed them again); None otherwise (the
        registration embeds, and refuses non-finite points, itself)."""
        k = e.keys[i]
        if k.kind != START or not np.isfinite(src).all():
            return None
        emb = e.lattice.embed(src)
        n = k.strokes.n_points
        e.keep_start_embedding(LatticeEmbedding(emb.cell[:n], emb.uv[:n], emb.outside[:n]))
        return emb

    @staticmethod
    def _registration_pins(e, i):
        """``(rest points (P, 2), targets (P, 2))`` of segment ``i``'s pins, or None."""
        P = e.segments[i].pins
        if not len(P):
            return None
        src = P[:, :2]
        if e.keys[i].kind != START:
            src = e.lattice.apply(e.lattice.embed_deformed(src, e.keys[i].V), e.lattice.corners)
        return np.asarray(src, dtype=np.float64), np.array(P[:, 2:], dtype=np.float64)

    def glide(self, eid, frame, destination, n_regularize=10, spacing=None, pins=None):
        """A :class:`~.registration.Glide` of the segment of ``eid`` starting at
        ``frame`` onto ``destination`` (Strokes of the next key drawing).

        The registration :meth:`register_many` runs, prepared once (source
        embedding, destination tree, pins) for re-running from a lattice being
        warped (§4.2 plastic start, SPEC F3/F4's gliding warp).  ``pins``
        (P, 4), default the segment's own, are the pins it honours.
        """
        frame = self._check_boundary(frame)
        e = self.embedding(eid)
        i = e.key_index(frame)
        if i is None or e.keys[i].kind == END:
            raise AnimationError(f"embedding {e.id} has no start or breakdown key at frame {frame}")
        if destination.n_points == 0:
            raise AnimationError("the destination drawing has no stroke to register onto")
        step = e.lattice.cell_size / 2 if spacing is None else spacing
        if pins is not None:
            e = e.replace(segments=e.segments[:i] + (e.segments[i].replace(pins=pins),) + e.segments[i + 1:])
        try:
            return Glide(e.lattice, self._registration_source(e, i, step),
                         destination.resampled_points(step), pins=self._registration_pins(e, i),
                         n_regularize=n_regularize)
        except TransientError as err:
            raise AnimationError(f"registration of embedding {e.id} failed: {err}") from None

    def set_glided_key(self, eid, frame, V, destination):
        """Store a glide's result like :meth:`register` with ``copy='DESTINATION'``:
        the next key's lattice becomes ``V`` and its strokes the destination
        strokes this embedding covers best among the embeddings arriving there
        (:meth:`_assign_strokes`). ``frame`` is the segment's start key."""
        frame = self._check_boundary(frame)
        e = self.embedding(eid)
        i = e.key_index(frame)
        if i is None or e.keys[i].kind == END:
            raise AnimationError(f"embedding {e.id} has no start or breakdown key at frame {frame}")
        end = e.keys[i + 1].frame
        rivals = [x for x in self.embeddings if x.id != e.id and x.key_index(end) not in (None, 0)]
        embs = [e] + rivals
        Vs = {x.id: _Corners(x.keys[x.key_index(end)].V) for x in rivals}
        Vs[e.id] = _Corners(np.asarray(V, dtype=np.float64))
        owner = self._assign_strokes(embs, Vs, destination) if destination.n_strokes else []
        with self._transaction():
            self.set_key_lattice(e.id, end, V, carry_strokes=False)
            self.set_key_strokes(e.id, end, destination.subset(np.flatnonzero(np.asarray(owner) == e.id)))
        return self

    # -- pins (beyond the paper, §8.2) ----------------------------------------
    def _pin_segment(self, eid, frame):
        e = self.embedding(eid)
        i = e.key_index(self._check_boundary(frame))
        if i is None or e.keys[i].kind == END:
            raise AnimationError(f"embedding {eid} has no start or breakdown key at frame {frame}; "
                                 "pins belong to the segment a registration starts from")
        return e, i

    def add_pin(self, eid, frame, source, target):
        """Pin ``source`` (start key's space, inside its lattice) of the segment of
        ``eid`` starting at ``frame`` to ``target`` (the next key drawing's space).
        Returns the pin's index."""
        e, i = self._pin_segment(eid, frame)
        src = _point(source, "pin source")
        tgt = _point(target, "pin target")
        if e.lattice.embed_deformed(src, e.keys[i].V).outside[0]:
            raise AnimationError(f"pin source ({src[0, 0]:.4g}, {src[0, 1]:.4g}) is outside the lattice "
                                 f"of embedding {eid} at frame {e.keys[i].frame}")
        seg = e.segments[i]
        pins = np.concatenate([seg.pins, np.concatenate([src, tgt], axis=1)])
        self._set_pins(e, i, pins)
        return len(pins) - 1

    def move_pin(self, eid, frame, index, target):
        """Move the target of pin ``index`` of the segment of ``eid`` starting at ``frame``."""
        e, i = self._pin_segment(eid, frame)
        pins = np.array(e.segments[i].pins)
        index = self._pin_index(pins, index, eid, e.keys[i].frame)
        pins[index, 2:] = _point(target, "pin target")[0]
        self._set_pins(e, i, pins)
        return self

    def remove_pin(self, eid, frame, index):
        """Remove pin ``index`` of the segment of ``eid`` starting at ``frame``."""
        e, i = self._pin_segment(eid, frame)
        pins = e.segments[i].pins
        index = self._pin_index(pins, index, eid, e.keys[i].frame)
        self._set_pins(e, i, np.delete(pins, index, axis=0))
        return self

    def set_pins(self, eid, frame, pins):
        """Replace the pins (P, 4) of the segment of ``eid`` starting at ``frame``
        (each source must lie in the key's lattice, as :meth:`add_pin` checks)."""
        e, i = self._pin_segment(eid, frame)
        try:
            P = np.asarray(pins, dtype=np.float64).reshape(-1, 4)
        except (TypeError, ValueError):
            raise AnimationError("pins must be rows (source x, source y, target x, target y)") from None
        if not np.all(np.isfinite(P)):
            raise AnimationError("pins must be finite numbers")
        if len(P) and np.any(e.lattice.embed_deformed(P[:, :2], e.keys[i].V).outside):
            raise AnimationError(f"a pin source is outside the lattice of embedding {eid} "
                                 f"at frame {e.keys[i].frame}")
        self._set_pins(e, i, P)
        return self

    def clear_pins(self, eid, frame):
        """Remove every pin of the segment of ``eid`` starting at ``frame``; returns how many."""
        e, i = self._pin_segment(eid, frame)
        n = len(e.segments[i].pins)
        self._set_pins(e, i, None)
        return n

    @staticmethod
    def _pin_index(pins, index, eid, frame):
        try:
            j = int(index)
        except (TypeError, ValueError, OverflowError):
            raise AnimationError(f"pin index must be an integer, got {index!r}") from None
        if j != index or not 0 <= j < len(pins):
            raise AnimationError(f"embedding {eid} has {len(pins)} pin(s) at frame {frame}; "
                                 f"there is no pin {index}")
        return j

    def _set_pins(self, e, i, pins):
        segs = list(e.segments)
        segs[i] = segs[i].replace(pins=pins)
        self._install(self.boundaries, self._replace_embedding(self.embeddings, e.replace(segments=segs)))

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
        static embedding, and each constraint is chained into it (as a split
        with end keys does, §5.2).  Returns (traced Strokes, embedding id holding them).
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
        length = seg_len if not length else frame_number(length, "length")
        if length < 1:
            raise AnimationError("the traced interval must last at least one frame")
        with self._transaction():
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
                                          trajectories=c.trajectories + (static_trajectory(p),),
                                          edited=c.edited + (False,),
                                          weights=c.weights_of([*range(len(c.active)), len(c.active) - 1])))
                self._install(self.boundaries, self._replace_embedding(
                    self.embeddings, e.replace(keys=keys, segments=segs, constraints=cons)))
                return traced, eid
            self.set_key_strokes(eid, end, traced)
            new_id = self.add_embedding(end, traced, e.lattice.cell_size)
            self._chain_into(eid, new_id)
            return traced, new_id

    def _chain_into(self, eid, new_id):
        """Chain each constraint of ``eid`` into ``new_id`` (which starts at its
        end) at the point where its trajectory ends, as a split does (§5.2);
        a point outside the new lattice is left unchained."""
        e, b = self.embedding(eid), self.embedding(new_id)
        for c in e.constraints:
            p = c.trajectories[-1].end
            if b.lattice.embed(p[None]).outside[0]:
                continue
            cid = self.add_constraint(new_id, p, leader=c.leader, chain_prev=(eid, c.id))
            if not c.active[-1]:
                self.set_constraint_active(new_id, cid, 0, False)
