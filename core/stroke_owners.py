# SPDX-License-Identifier: GPL-3.0-or-later
"""Which embedding holds a stroke of a key drawing (§4: strokes are grouped into embeddings).

Grease Pencil strokes carry no stable identity, so a stroke is recognized by
its positions: a key drawing holds float32 positions and the model keeps them
widened to float64 exactly, so a stroke of the drawing and its copy in a key
of the model have the same :func:`stroke_keys` entry; any edit of the stroke
changes it.
"""

import numpy as np

from .animation import END, START
from .errors import AnimationError

__all__ = ["stroke_keys", "key_owners", "selection_plan", "continuation", "stroke_distance"]


def stroke_keys(strokes):
    """One hashable key per stroke: its positions as float32 bytes.

    >>> from transient_embeddings.core.strokes import Strokes
    >>> s = Strokes.from_polylines([np.zeros((2, 2)), np.ones((3, 2))])
    >>> [len(k) for k in stroke_keys(s)]
    [16, 24]
    """
    pts = np.ascontiguousarray(strokes.points, dtype=np.float32)
    o = strokes.offsets
    return [pts[a:b].tobytes() for a, b in zip(o[:-1].tolist(), o[1:].tolist())]


def key_owners(model, frame):
    """{stroke key: (embedding id, key kind, stroke index)} of every key at ``frame``.

    A key drawing feeds the start and breakdown keys at its frame; an end key
    there only holds a copy of its strokes (after Register or Trace), so a
    stroke both hold belongs to the start or breakdown key (live key
    drawings, ``docs/live_keys.md``).
    """
    keys = [(e, e.keys[i]) for e in model.embeddings
            for i in [e.key_index(frame)] if i is not None]
    out = {}
    for e, key in sorted(keys, key=lambda ek: ek[1].kind == END):   # end keys last
        for j, k in enumerate(stroke_keys(key.strokes)):
            out.setdefault(k, (e.id, key.kind, j))
    return out


def selection_plan(model, frame, selected):
    """What making a new embedding of ``selected`` strokes of the key drawing at ``frame`` means.

    Returns ``('NEW', None, None)`` when no embedding holds any of them (they
    become a new static embedding), or ``('SEPARATE', eid, indices)`` when
    they are some of the start-key strokes of embedding ``eid`` (``indices``
    into that key's strokes).

    Raises
    ------
    AnimationError
        The selection mixes embeddings or new strokes, holds a breakdown of an
        embedding starting earlier, or is all of one embedding's strokes.
    """
    found = key_owners(model, frame)
    hits = [found.get(k) for k in stroke_keys(selected)]
    if all(h is None for h in hits):
        return "NEW", None, None
    eids = {h[0] for h in hits if h is not None}
    if None in hits or len(eids) > 1:
        raise AnimationError("the selection mixes strokes of several embeddings or new strokes; select "
                             "strokes of one embedding, or only strokes no embedding holds")
    eid = eids.pop()
    if any(h[1] != START for h in hits):
        raise AnimationError(f"the selected strokes are a breakdown of embedding {eid}, which starts "
                             f"earlier; split the interval with new embeddings at frame {frame} first")
    own = sorted({h[2] for h in hits})
    if len(own) == model.embedding(eid).keys[0].strokes.n_strokes:
        raise AnimationError(f"select the strokes to separate in the key drawing at frame {frame} (Edit "
                             f"Mode): with all of embedding {eid}'s strokes selected there is "
                             "nothing to separate")
    return "SEPARATE", eid, own


def _most_shared(strokes, candidates):
    """The candidates [(embedding, Strokes)] sharing the most strokes with
    ``strokes`` (ties kept; none when no candidate shares one)."""
    mine = set(stroke_keys(strokes))
    counts = [(len(mine.intersection(stroke_keys(other))), e) for e, other in candidates]
    best = max((n for n, _ in counts), default=0)
    return [e for n, e in counts if n == best] if best else []


def continuation(model, eid, frame):
    """The embedding shown at ``frame`` that continues embedding ``eid`` across keys.

    Walking key to key toward ``frame``: the successor of an embedding is
    the one starting at its end key that shares the most strokes with that
    end key (after Register or Trace the end key holds copies of the next
    key drawing); its predecessor is the one ending at its start key whose
    end key shares the most strokes with that start key.

    Returns
    -------
    (Embedding or None, list of int)
        The embedding reached (None when the walk stops: no embedding
        shares a stroke, or several share as many — their ids are the
        second item), and the ids the walk could not choose between.
    """
    e = model.embedding(eid)
    for _ in range(len(model.embeddings)):
        if e.segment_at(frame) is not None:
            return e, []
        if frame >= e.end_frame:
            found = _most_shared(e.keys[-1].strokes, [(x, x.keys[0].strokes) for x in model.embeddings
                                                      if x.start_frame == e.end_frame])
        else:
            found = _most_shared(e.keys[0].strokes, [(x, x.keys[-1].strokes) for x in model.embeddings
                                                     if x.end_frame == e.start_frame])
        if len(found) != 1:
            return None, sorted(x.id for x in found)
        e = found[0]
    return None, []


def stroke_distance(strokes, point):
    """Distance from ``point`` (2,) to the nearest segment of ``strokes`` (inf when empty).

    Every polyline segment counts (a stroke drawn with few points is as near
    as it looks); a one-point stroke counts as its point.

    >>> from transient_embeddings.core.strokes import Strokes
    >>> s = Strokes.from_polylines([[(0.0, 0.0), (2.0, 0.0)], [(5.0, 5.0)]])
    >>> float(stroke_distance(s, (1.0, 1.0)))
    1.0
    """
    P = np.asarray(strokes.points, dtype=np.float64)[:, :2]
    if not len(P):
        return np.inf
    q = np.asarray(point, dtype=np.float64).reshape(2)
    a, b = P[:-1], P[1:]
    same = strokes.stroke_index[:-1] == strokes.stroke_index[1:]
    a, b = a[same], b[same]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    seg = np.hypot(*(a + t[:, None] * ab - q).T)
    return float(min(seg.min(initial=np.inf), np.hypot(*(P - q).T).min()))
