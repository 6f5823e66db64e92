# SPDX-License-Identifier: GPL-3.0-or-later
"""Evaluation of a layer's animation at a frame (§5, §6 "Cross-fading").

Per displayed embedding and frame: the spacing chart gives t (§5.1), the
constraint trajectories give the targets D(t) (§5.2; a follower takes its
leader's position while the leader covers the frame), one ARAP solve gives
the lattice V(t) (§5, Appendix A), and one sparse bilinear product per
stroke set carries the forward and backward strokes, their radius scaled by
the cross-fade weights (§6).  No factorization happens here: the
interpolations are cached on the embeddings (:mod:`.embedding`).

:class:`Evaluation` holds these methods of
:class:`~.animation.LayerAnimation` (mixed into it); they read the model
and never change it.
"""

import numpy as np

from .crossfade import crossfade_weights
from .errors import AnimationError
from .strokes import RADIUS, Strokes

__all__ = ["Evaluation"]


class Evaluation:
    """The per-frame evaluation of :class:`~.animation.LayerAnimation`."""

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
        timed by the leader's spacing (§5.2 hierarchical constraints).

        Past the leader's end key the constraint chained from it (D1(0) =
        D0(1), e.g. the one a split with new embeddings continues it with)
        leads on; a linked segment of the leader is its parent interval's
        (:class:`~.embedding.SplitLink`)."""
        try:
            le = self.embedding(ref[0])
            lc = le.constraint(ref[1])
        except AnimationError:
            return None
        ls = le.segment_at(frame)
        if ls is None:
            if frame >= le.end_frame:
                for e2 in self.embeddings:
                    if e2.start_frame != le.end_frame:     # a chain goes forward in time
                        continue
                    for c2 in e2.constraints:
                        if c2.chain_prev == tuple(ref):
                            p = self._leader_position((e2.id, c2.id), frame)
                            if p is not None:
                                return p
            # the leader's end key: its trajectory ends there
            if frame == le.end_frame:
                return lc.trajectories[-1].end
            return None
        link = le.segments[ls].link
        if link is not None:
            le, ls = link.parent, 0
            try:
                lc = le.constraint(lc.id)
            except AnimationError:
                return None
        if not lc.active[ls]:
            return None
        return lc.trajectories[ls](le.segments[ls].spacing(frame))

    def lattice_at(self, e, s, frame=None, t=None):
        """(V(t) (K, 2), t) of segment ``s`` of embedding ``e`` at a frame (or a given t).

        A segment linked to the interval a split made it from
        (:class:`~.embedding.SplitLink`) is that interval's path at the
        frame (``t`` is then the parent's ``S(f)``), its corners carried into
        ``e``'s lattice when ``e`` has another one; a given ``t`` without a
        frame is the segment's own parameter (its own path).
        """
        seg = e.segments[s]
        link = seg.link
        if link is not None and frame is not None:
            V, t = self.lattice_at(link.parent, 0, frame)
            if link.corners is not None:
                V = link.parent.lattice.apply(link.corners, V)
            return V, t
        if t is None:
            t = float(seg.spacing(frame))
        active = tuple(c.id for c in e.constraints if c.active[s])
        if t == 0.0 and not active:
            # the interpolation's endpoint (§5: V(0) = V_s), exactly and without
            # building it: a key frame shown right after an edit needs no factorization
            return e.keys[s].V, t
        interp = e.interpolation(s, active)
        return interp(t, self._targets(e, s, t, frame, active)), t

    def evaluate_embedding(self, e, s, frame, t=None):
        """Cross-faded strokes of segment ``s`` of ``e`` at ``frame`` (Strokes).

        Forward strokes (key s) and backward strokes (key s+1) are both
        carried by V(t): the symmetric ARAP interpolation makes the inverse
        transformation T(t)⁻¹ land on the same lattice (§5, Appendix A).
        Their radius is scaled by the cross-fade weights (§6); a set whose
        weight is zero is left out.  A segment linked to the interval a
        split made it from shows what that interval shows at ``frame``
        (:class:`~.embedding.SplitLink`: a split is invisible until edited).
        """
        link = e.segments[s].link
        if link is not None:
            return self.evaluate_embedding(link.parent, 0, frame)
        V, t = self.lattice_at(e, s, frame, t)
        seg = e.segments[s]
        fwd, Bf, rf = e._carrier(s, "fwd")
        bwd = e.keys[s + 1].strokes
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
            # the backward carrier (embedding the end key's strokes in its
            # lattice) is built on the first frame that shows them, not at the
            # start key where an edit leaves the user
            bwd, Bb, rb = e._carrier(s, "bwd")
            parts.append(Strokes(Bb @ V, bwd.offsets, {**bwd.point_attrs, RADIUS: rb * wb},
                                 bwd.stroke_attrs, validate=False))
        if not parts:
            return Strokes.empty(fwd)
        return Strokes.concatenate(parts)

    def evaluate(self, frame, hidden=()):
        """Strokes to display at ``frame`` (every embedding covering it), as one Strokes.

        ``hidden``: ids of embeddings left out (the preview's hide / solo;
        display only: a hidden leader still leads its followers).

        Per frame this is spacing evaluations, one ARAP solve per embedding
        and sparse gathers; no factorization (caches live on the embeddings).
        """
        frame = float(frame)
        parts = [self.evaluate_embedding(e, s, frame) for e, s in self.embeddings_at(frame)
                 if e.id not in hidden]
        parts = [p for p in parts if p.n_strokes]
        if not parts:
            return Strokes.empty()
        return Strokes.concatenate(parts)
