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
from .spacing import CLAMP_EPS, with_key_steps
from .strokes import RADIUS, Strokes


def _checked_kernel():
    """scipy's CSR matrix-vector kernel (what ``csr_matrix @ vector`` calls; a private
    name), when this scipy has it with the arguments :func:`_carry` passes and it
    gives the right values on a small matrix (exact in binary); else None (the
    public product then)."""
    try:
        from scipy.sparse import csr_matrix
        from scipy.sparse._sparsetools import csr_matvec
        B = csr_matrix(np.array([[1.5, -2.0, 0.0], [0.0, 0.25, 3.0]]))
        x = np.array([0.5, -1.0, 2.0])
        y = np.zeros(2)
        csr_matvec(2, 3, B.indptr, B.indices, B.data, x, y)
        return csr_matvec if np.array_equal(y, [2.75, 5.75]) else None
    except Exception:  # noqa: BLE001  (another scipy layout or signature: the public product)
        return None


_matvec = _checked_kernel()

__all__ = ["Evaluation"]


def _shown(e, s, cid):
    """``(embedding, segment, constraint id)`` of what shows on segment ``s`` of
    ``e``: its split's parent interval while it is an unedited half."""
    link = e.segments[s].link
    return (link.parent, 0, cid) if link is not None else (e, s, cid)


def _carry(B, V):
    """``B @ V`` (N, 2) of a CSR matrix ``B`` (N, K) and corners ``V`` (K, 2), one
    column at a time: scipy's one-vector product sums each row's entries in the
    same order as its many-vector one (the same values, bit for bit), ~20 %
    faster for two columns (the per-frame product placing every point, §5)."""
    VT = np.ascontiguousarray(V.T)
    M, N = B.shape
    if _matvec is not None and B.format == "csr" and VT.dtype == np.float64 == B.dtype:
        # the kernel scipy's ``B @ v`` runs (the same call, the same values), without
        # its dispatch (~10 us a frame): y += B v into zeros, one column at a time
        y = np.zeros((2, M))
        _matvec(M, N, B.indptr, B.indices, B.data, VT[0], y[0])
        _matvec(M, N, B.indptr, B.indices, B.data, VT[1], y[1])
        out = np.empty((M, 2))
        out[:, 0] = y[0]
        out[:, 1] = y[1]
        return out
    out = np.empty((M, 2))
    out[:, 0] = B @ VT[0]
    out[:, 1] = B @ VT[1]
    return out


def _crossfade(t, fade, has_backward):
    """``crossfade_weights(t, fade, has_backward)`` of one float ``t`` as two floats,
    the same values bit for bit (Python's float ``**`` rounds as numpy's 0-d one;
    checked by tests/core/test_evaluation_fast.py), without building 0-d arrays on
    every frame (§6)."""
    if fade == "NONE" and has_backward:
        t = min(max(float(t), 0.0), 1.0)     # as np.clip: NaN stays NaN
        return _forward(t), _forward(1.0 - t)
    wf, wb = crossfade_weights(t, fade, has_backward)
    return float(wf), float(wb)


def _forward(t):
    """:func:`.crossfade._forward` of one float."""
    if t <= 0.5:
        return 1.0
    x = 2.0 * t - 1.0
    return (1.0 - x * x) ** 2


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
        if lc.active[ls] and lc.weight(ls) <= 0.0:
            return None        # weight 0 is off: the follower is on its own trajectory
        if lc.active[ls] and lc.weight(ls) < 1.0:
            held = self._soft_leader_point(le, ls, lc.id, frame)
            if held is not None:
                return held
        if not lc.active[ls]:
            return None
        return self.constraint_path_point(le, ls, lc, self.timing(le, ls)(frame))

    def constraint_path_point(self, e, s, c, t):
        """(2,) where constraint ``c`` of ``e`` is at ``t`` on segment ``s``: its
        trajectory ``D(t)`` (§5.2), or, for a pivot whose trajectory is not
        edited, its default path exactly (beyond the paper, §8.2: the
        trajectory is a Bézier fit of it, :mod:`.pivot`)."""
        pv = e.pivot_of(s)
        if pv is not None and pv.constraint == c.id:
            interp = e.interpolation(s)
            if interp.exact:
                return interp.pivot_point(t)
        return c.trajectories[s](t)

    # -- C1 timing across keys (beyond the paper, §8.2) ---------------------------
    def speed_joins(self, e, s):
        """Where segment ``s`` of ``e`` has its speed matched, per key.

        ``e`` may be a split's parent interval (:class:`~.embedding.SplitLink`):
        its keys are looked up in the model's embedding of the same id.  A
        side that is an unedited half of a split is its parent interval
        (what shows there), so a split changes no matched speed.

        Returns
        -------
        (start, end) : each None or ``(left, right, frame)``, both sides
            ``(embedding, segment, constraint id)``: the two sides of the key
            at the segment's start (end) whose constrained point's speed is
            matched there — a breakdown whose :attr:`~.embedding.Key.match_speed`
            names a constraint, or a chain across embeddings whose later
            constraint has :attr:`~.embedding.Constraint.match_speed`.
        """
        memo = self._joins_memo()
        hit = memo.get(("joins", id(e), s))
        if hit is not None and hit[0] is e:      # the same object, not one that reused its id
            return hit[1]
        start = end = None
        owner = self._embedding_or_none(e.id)
        ids = {c.id for c in e.constraints}
        i = None if owner is None else owner.key_index(e.keys[s].frame)
        j = None if owner is None else owner.key_index(e.keys[s + 1].frame)
        if i is not None and i > 0 and owner.keys[i].match_speed in ids:
            cid = owner.keys[i].match_speed
            start = (_shown(owner, i - 1, cid), (e, s, cid), e.keys[s].frame)
        elif i == 0:
            for c in owner.constraints:
                if c.match_speed and c.chain_prev is not None and c.id in ids:
                    a = self._embedding_or_none(c.chain_prev[0])
                    if a is not None and c.chain_prev[1] in {x.id for x in a.constraints}:
                        start = (_shown(a, a.n_segments - 1, c.chain_prev[1]), (e, s, c.id), e.keys[s].frame)
                        break
        if j is not None and j < owner.n_segments and owner.keys[j].match_speed in ids:
            cid = owner.keys[j].match_speed
            end = ((e, s, cid), _shown(owner, j, cid), e.keys[s + 1].frame)
        elif j is not None and j == owner.n_segments:
            end = next((((e, s, x.chain_prev[1]), _shown(b, 0, x.id), e.keys[s + 1].frame) for b in self.embeddings
                        for x in b.constraints if x.match_speed and x.chain_prev is not None
                        and x.chain_prev[0] == e.id and x.chain_prev[1] in ids), None)
        memo[("joins", id(e), s)] = (e, (start, end))
        return start, end

    def _embedding_or_none(self, eid):
        return next((x for x in self.embeddings if x.id == eid), None)

    def _joins_memo(self):
        """Per-state memo of :meth:`speed_joins` and :meth:`timing` (the
        embeddings are immutable: a new state is a new tuple)."""
        memo = getattr(self, "_timing_memo", None)
        if memo is None or memo[0] is not self.embeddings:
            memo = (self.embeddings, {})
            self._timing_memo = memo
        return memo[1]

    def matched_step(self, left, right, k):
        """Arc length per frame both sides of a matched key take, or None.

        ``left``, ``right`` are ``(embedding, segment, constraint id)`` on
        either side of the key at frame ``k``; each
        side's natural step is its trajectory's length times its chart's S step
        over the frame next to the key (trajectories are uniform in arc
        length, §5.2).  Both sides adapt to the geometric mean of the two.
        A side that cannot adapt — one frame long, or an unedited half of a
        split showing a parent interval that goes on across the key (already
        C1 there) — keeps the step it shows and the other side takes it.  The
        geometric mean is what makes an eased key coherent: an ease to a near
        stop on one side brings the other side down to the same slow speed
        (both sides ease into the key), rather than being averaged away.
        None when a trajectory is static, the constraint is off on a side or
        follows a leader, or no side can adapt.
        """
        (ea, sa, ca), (eb, sb, cb) = left, right
        xa, xb = ea.constraint(ca), eb.constraint(cb)
        if not (xa.active[sa] and xb.active[sb]) or xa.leader is not None or xb.leader is not None:
            return None         # the point is not on its own trajectory there
        ta, tb = xa.trajectories[sa], xb.trajectories[sb]
        if ta is None or tb is None or ta.length == 0.0 or tb.length == 0.0:
            return None
        Sa, Sb = ea.segments[sa].spacing, eb.segments[sb].spacing
        free_a = Sa.f1 == k and Sa.f1 - Sa.f0 >= 2
        free_b = Sb.f0 == k and Sb.f1 - Sb.f0 >= 2
        if not (free_a or free_b):
            return None
        Ta = Sa if Sa.f1 == k else self.timing(ea, sa)
        Tb = Sb if Sb.f0 == k else self.timing(eb, sb)
        da = ta.length * (float(Ta(k)) - float(Ta(k - 1)))
        db = tb.length * (float(Tb(k + 1)) - float(Tb(k)))
        step = float(np.sqrt(da * db)) if free_a and free_b else db if free_a else da
        # a side reaches the step by moving only its tick next to the key: no
        # further than (almost) its next tick, so the step is at most that
        # for both sides (and a side that cannot adapt sets it)
        room = 1.0 - 2.0 * CLAMP_EPS
        if free_a:
            step = min(step, room * ta.length * (1.0 - float(Sa(k - 2))))
        if free_b:
            step = min(step, room * tb.length * float(Sb(k + 2)))
        return step

    def timing(self, e, s):
        """The chart that times segment ``s`` of ``e`` (SpacingChart).

        Its stored chart, unless a key of it has its speed matched
        (:meth:`speed_joins`): then the chart with its S step over the frame
        next to that key set to :meth:`matched_step` divided by the
        trajectory's length (:func:`.spacing.with_key_steps`), so the
        constrained point covers the same arc length per frame on both sides
        of the key (C1 timing, beyond the paper §8.2).  Derived on every
        state from the stored charts: turning it off gives the stored chart
        back exactly, and a retime re-derives it.  ``e`` may be a split's
        parent interval (see :meth:`speed_joins`).
        """
        seg = e.segments[s]
        memo = self._joins_memo()
        hit = memo.get(("timing", id(e), s))
        if hit is not None and hit[0] is e:
            return hit[1]
        start, end = self.speed_joins(e, s)
        steps = []
        for join, mine in ((start, 1), (end, 0)):
            step = None if join is None else self.matched_step(*join)
            if step is not None:
                me = join[mine]
                step /= me[0].constraint(me[2]).trajectories[me[1]].length
            steps.append(step)
        chart = seg.spacing if steps == [None, None] else with_key_steps(seg.spacing, *steps)
        memo[("timing", id(e), s)] = (e, chart)
        return chart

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
            t = float(self.timing(e, s)(frame))
        if any(c.weights or c.slide for c in e.constraints):
            return self._soft_or_sliding_lattice(e, s, t, frame), t
        active = tuple(c.id for c in e.constraints if c.active[s])
        if not active and (t == 0.0 or (e.keys[s + 1].frame == self.boundaries[-1] and e._static(s))):
            # the interpolation's endpoint (§5: V(0) = V_s), exactly and without
            # building it: a key frame shown right after an edit needs no
            # factorization.  The interval held after the last key, between two
            # equal keys, is a hold: every target G_j(t) is P_j V_s and the mean
            # follows no path, so V(t) = V_s at every t, no solve (and a bake
            # shares one drawing among its frames, as after the end).  A static
            # interval between two key drawings keeps its solve (equal to V_s
            # to ~1e-13), so its baked frames stay drawings of their own, each
            # touched up alone (``grease_pencil/bake.py``)
            return e.keys[s].V, t
        interp = e.interpolation(s, active)
        return interp(t, self._targets(e, s, t, frame, active)), t

    def _soft_or_sliding_lattice(self, e, s, t, frame):
        """V(t) of segment ``s`` of ``e``, some of whose constraints are soft or
        sliding (beyond the paper §8.2): one at weight 0 is off there, the
        hard fixed ones are the interpolation's rows, the others blended on
        top (:meth:`_blended_lattice`)."""
        active = tuple(c.id for c in e.constraints if c.active[s] and c.weight(s) > 0.0)
        extra = tuple(c.id for c in e.constraints if c.id in active and (c.weight(s) < 1.0 or c.slide))
        if extra:
            return self._blended_lattice(e, s, t, frame, active, extra)[0]
        if t == 0.0 and not active:
            return e.keys[s].V          # the interpolation's endpoint, as without weights
        return e.interpolation(s, active)(t, self._targets(e, s, t, frame, active))

    def _blended_lattice(self, e, s, t, frame, active, extra, weights=None):
        """(V(t), rows, blend) of segment ``s`` with soft or sliding constraints
        ``extra`` among ``active`` (:mod:`.constraint_blend`): the path under the
        hard ones, then the small bordered solves of the others.  ``weights``
        overrides the extra constraints' weights (the overlay's free position)."""
        base = tuple(i for i in active if i not in extra)
        V_base = e.interpolation(s, base)(t, self._targets(e, s, t, frame, base))
        blend = e.constraint_blend(s, base, extra)
        if weights is None:
            weights = [e.constraint(i).weight(s) for i in extra]
        if not any(weights):
            return V_base, None, blend
        V, rows = blend.apply(V_base, self._targets(e, s, t, frame, extra), weights)
        return V, rows, blend

    def _soft_leader_point(self, le, ls, cid, frame):
        """Where a soft leader's point is at ``frame`` (pulled only part of the way
        to its trajectory, beyond the paper §8.2): its followers stay on it.  None
        while that point is being evaluated already (leaders that follow each
        other: the trajectory is used)."""
        busy = self.__dict__.setdefault("_soft_leaders", set())
        key = (le.id, cid)
        if key in busy:
            return None
        busy.add(key)
        try:
            pull = self.constraint_pull(le, ls, cid, frame)
        finally:
            busy.discard(key)
        return None if pull is None else pull[1]

    def constraint_pull(self, e, s, cid, frame):
        """(free, held) positions (2,) of a soft or sliding constraint's point at
        ``frame``: in the path without it (weight 0) and in the path shown (a
        sliding constraint's material point of the frame); None for a hard,
        fixed or inactive one (the overlay joins the two, beyond the paper §8.2)."""
        c = e.constraint(cid)
        if e.segments[s].link is not None or not c.active[s] or c.weight(s) <= 0.0 \
                or (c.weight(s) >= 1.0 and not c.slide):
            return None
        t = float(self.timing(e, s)(frame))
        active = tuple(x.id for x in e.constraints if x.active[s] and x.weight(s) > 0.0)
        extra = tuple(x.id for x in e.constraints if x.id in active and (x.weight(s) < 1.0 or x.slide))
        V, rows, blend = self._blended_lattice(e, s, t, frame, active, extra)
        k = extra.index(cid)
        held = blend.position(rows[k], V)
        w = [0.0 if i == cid else e.constraint(i).weight(s) for i in extra]
        V0, rows0, _ = self._blended_lattice(e, s, t, frame, active, extra, w)
        free = blend.position(rows[k], V0)
        return free, held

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
        wf, wb = _crossfade(t, seg.fade, bwd.n_strokes > 0)
        if e._backward_is_copy(s):
            # The later key holds the forward strokes as carried there (a trace
            # or a split of a static drawing): both sets coincide at every t,
            # so one set at the larger weight looks the same at half the cost.
            wf, wb = max(wf, wb), 0.0
        with_f, with_b = bool(wf > 0 and fwd.n_strokes), bool(wb > 0 and bwd.n_strokes)
        if not (with_f or with_b):
            return Strokes.empty(fwd)
        # the backward carrier (embedding the end key's strokes in its lattice)
        # is built on the first frame that shows them, not at the start key
        # where an edit leaves the user; what the frames share (the stroke
        # sets joined, their matrices stacked) is built once per embedding
        B, shown, radii = e._frame_layout(s, with_f, with_b)
        weights = ((wf,) if with_f else ()) + ((wb,) if with_b else ())
        if len(radii) == 1:
            radius = radii[0] * weights[0]
        elif any(r.dtype != np.float64 for r in radii):
            radius = np.concatenate([r * w for r, w in zip(radii, weights)])
        else:   # each set's radii times its weight, straight into the joined array
            radius = np.empty(sum(len(r) for r in radii))
            start = 0
            for r, w in zip(radii, weights):
                np.multiply(r, w, out=radius[start:start + len(r)])
                start += len(r)
        return Strokes(_carry(B, V), shown.offsets, {**shown.point_attrs, RADIUS: radius}, shown.stroke_attrs,
                       validate=False)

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
        """What the output layer shows at ``frame``: :meth:`evaluate` at
        :meth:`shown_frame` (the last key held after the end, so a render of
        any frame of the scene matches the source the preview keeps out of it)."""
        return self.evaluate(self.shown_frame(frame), hidden=hidden)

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
