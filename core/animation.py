# SPDX-License-Identifier: GPL-3.0-or-later
"""The animation of a layer: intervals and transient embeddings (§3, Fig. 2–5).

A layer's animation (:class:`LayerAnimation`) is a sorted list of interval
boundaries ``b0 < b1 < … < bn`` (frames; ``bn`` ends the last interval) and
its embeddings (:mod:`.embedding`: keys, segments, constraints).

Every edit of the model builds a new state, validates it and only then
installs it (:meth:`LayerAnimation._install`), so an invalid request raises
:class:`AnimationError` and leaves the model unchanged; an edit made of
several steps runs in :meth:`LayerAnimation._transaction`.  Unchanged
embeddings keep their caches (ARAP factorizations, bilinear matrices); an
edited embedding is a new object that inherits only the cached results whose
inputs it still holds, so a cache can never be stale.

Displayed frames: an embedding's segment ``s`` covers the half-open frame
range ``[keys[s].frame, keys[s+1].frame)``, so at a boundary only the
embeddings that start there or have a breakdown there show, and end keys are
never displayed.  Frames before ``b0`` or at/after ``bn`` display nothing.

Where the rest lives: evaluation at a frame in :mod:`.evaluation`, the
edits in :mod:`.edits`, registration and tracing in :mod:`.matching`; the
value types are re-exported here.
"""

from contextlib import contextmanager

import numpy as np

from .edits import TRAJECTORY_SAMPLES, TRAJECTORY_TOLERANCE, Edits
from .embedding import (BREAKDOWN, END, FADES, KINDS, PALETTE, START, Constraint, Embedding, Key,
                        Segment, check_embedding, check_embedding_context, check_new_constraints,
                        frame_number)
from .errors import AnimationError, TransientError, brief
from .evaluation import Evaluation
from .lattice_edits import LatticeEdits
from .matching import Matching
from .pivot_edits import PivotEdits

__all__ = ["LayerAnimation", "Embedding", "Key", "Segment", "Constraint", "START", "BREAKDOWN",
           "END", "KINDS", "FADES", "PALETTE", "TRAJECTORY_SAMPLES", "TRAJECTORY_TOLERANCE"]


class LayerAnimation(Evaluation, Edits, Matching, LatticeEdits, PivotEdits):
    """The animation of one Grease Pencil layer (§3.2).

    Parameters
    ----------
    boundaries : sequence of int
        Strictly increasing interval boundaries; at least two.
    embeddings : sequence of Embedding
    plane : str
        Drawing plane of the layer ('FRONT', 'SIDE', 'TOP'); carried as data.
    next_id : int, optional

    The evaluation (:class:`~.evaluation.Evaluation`), the edits
    (:class:`~.edits.Edits`) and the matching of key drawings
    (:class:`~.matching.Matching`) are mixed in; this class holds the state,
    its validation and the one way to change it (:meth:`_install`, inside
    :meth:`_transaction` when an edit installs more than once).

    Examples
    --------
    >>> from transient_embeddings.core import Strokes
    >>> line = Strokes.from_polylines([[(0.0, 0.0), (1.0, 0.0)]])
    >>> model = LayerAnimation.from_key_drawings({1: line}, end_frame=11, cell_size=0.25)
    >>> model.boundaries, [e.key_frames for e in model.embeddings]
    ((1, 11), [[1, 11]])
    >>> model.move_boundary(11, 13).boundaries
    (1, 13)
    >>> model.evaluate(5).n_strokes
    1
    """

    def __init__(self, boundaries, embeddings=(), plane="FRONT", next_id=None):
        self.boundaries = tuple(frame_number(b, "boundary") for b in boundaries)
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
        candidate = object.__new__(type(self))
        candidate.boundaries = tuple(int(b) for b in boundaries)
        candidate.embeddings = tuple(embeddings)
        candidate.plane = self.plane
        candidate.next_id = self.next_id if next_id is None else int(next_id)
        # an embedding this validated state already holds was checked whole when
        # it came in (embeddings are immutable): only its place in the new
        # state (keys on boundaries, references) is checked again
        candidate.validate(checked=self.embeddings if self._is_validated() else ())
        before = {e.id: e for e in self.embeddings}
        for e in candidate.embeddings:
            if before.get(e.id) is not e:
                check_new_constraints(e, before.get(e.id))
        self.boundaries, self.embeddings, self.next_id = (
            candidate.boundaries, candidate.embeddings, candidate.next_id)
        self._validated = candidate._validated       # the same objects: this state is validated
        return self

    @contextmanager
    def _transaction(self):
        """Several installs as one edit: on an engine error the state before comes back.

        Examples
        --------
        >>> from transient_embeddings.core import AnimationError, Strokes
        >>> line = Strokes.from_polylines([[(0.0, 0.0), (1.0, 0.0)]])
        >>> model = LayerAnimation.from_key_drawings({1: line}, 11, 0.25)
        >>> try:
        ...     with model._transaction():
        ...         _ = model.add_interval(5)           # boundaries (1, 11, 16)
        ...         _ = model.move_boundary(16, 3)      # refused: it would cross 11
        ... except AnimationError as err:
        ...     print(err)
        frame 16 can move between 11 and None (exclusive), not to 3
        >>> model.boundaries
        (1, 11)
        """
        saved = self._state()
        validated = getattr(self, "_validated", None)
        try:
            yield self
        except TransientError:
            self.boundaries, self.embeddings, self.plane, self.next_id = saved
            self._validated = validated         # the state before, as validated as it was
            raise

    def copy(self):
        """An independent model sharing the (immutable) embeddings."""
        m = object.__new__(type(self))
        m.boundaries, m.embeddings, m.plane, m.next_id = self._state()
        if self._is_validated():
            m._validated = self._validated          # the same state objects
        return m

    def _is_validated(self):
        """Whether :meth:`validate` passed on this very state (the same objects)."""
        seen = getattr(self, "_validated", None)
        return seen is not None and all(x is y for x, y in zip(seen, self._state()))

    def validate(self, checked=()):
        """Raise AnimationError unless every structural invariant holds.

        A state already validated (the same boundaries, embeddings — immutable —,
        plane and next id objects, as after an engine edit's install) is not
        checked again: an edit's store validates the model its edit just
        validated (~9 ms per check at 128 keys).

        ``checked``: embeddings of a validated state this one is built from
        (:meth:`_install` passes the state before the edit).  Those found here
        (the same objects) were checked whole when they came in, so only their
        place in this state is checked (:func:`~.embedding.check_embedding_context`:
        keys on boundaries, constraint references); every other embedding —
        an edit's new ones, a loaded or foreign model's — gets the whole check.
        An edit thus validates what it changed, not the whole timeline.
        """
        state = self._state()
        if self._is_validated():
            return self
        b = self.boundaries
        if len(b) < 2:
            raise AnimationError("an animation needs at least one interval (two boundaries)")
        if any(b1 <= b0 for b0, b1 in zip(b, b[1:])):
            raise AnimationError(f"interval boundaries must strictly increase, got {brief(b)}")
        bset = set(b)
        ids = [e.id for e in self.embeddings]
        if len(set(ids)) != len(ids):
            raise AnimationError("embedding ids must be unique")
        if any(i >= self.next_id for i in ids):
            raise AnimationError("next_id must exceed every embedding id")
        by_id = {e.id: e for e in self.embeddings}
        known = {id(e) for e in checked}
        for e in self.embeddings:
            if id(e) in known:
                check_embedding_context(e, bset, by_id)
            else:
                check_embedding(e, bset, by_id)
        self._validated = state
        return self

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
