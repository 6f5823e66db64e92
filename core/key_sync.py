# SPDX-License-Identifier: GPL-3.0-or-later
"""Dope-sheet sync: what the source keys say happened to the interval boundaries.

§3.2: an animated layer's interval boundaries are the frames of its key
drawings. When the artist moves, adds or deletes keys in the dope sheet, the
model has to follow. This module decides *what* happened and *what to do*;
the Blender data side only gathers the keys (frame, drawing identity, type)
and applies the plan to a model copy inside one edit.

Keys are given as ``[(frame, drawing id, keyframe type)]`` sorted by frame;
the boundaries ``B`` are the model's (``B[-1]`` is the end, which needs no key).

- *moved*: a key drawing now at another frame, recognized by the identity of
  its drawing against the last state seen in sync (``recorded``:
  ``((frame, drawing id), ...)``); without such a record (after undo or file
  load) keys are taken as moved when there are exactly as many keys as
  boundaries before the end (pairs in order).
- *added*: keys that are no boundary (or that are the end).
- *deleted*: boundaries before the end without a key.

Moves must keep the order of the keys, else they count as a delete and an
add. After the last key moves, the end moves by the same amount (the last
interval keeps its length).
"""

from .embedding import BREAKDOWN, END, START
from .errors import AnimationError
from .stroke_owners import keys_at

__all__ = ["frame_sets", "match_keys", "reordered", "detect", "pure_moves", "retime", "apply_sync",
           "key_type_changes"]


def frame_sets(key_frames, boundaries):
    """(added, deleted) sorted frame lists, by frame numbers only (cheap).

    >>> frame_sets([1, 5, 9], (1, 9, 13))
    ([5], [])
    """
    s, b = set(key_frames), set(boundaries[:-1])
    return sorted(s - b), sorted(b - s)


def _id_moves(recorded, keys):
    """(moved, added, used recorded frames) by drawing identity, order not checked."""
    by_id = {}
    for f, p in recorded:
        by_id.setdefault(p, []).append(f)
    moved, added, used, pending = [], [], set(), []
    for f, p, _ in keys:
        if f in [x for x in by_id.get(p, []) if x not in used]:  # an instance still at its frame
            used.add(f)
            continue
        pending.append((f, p))
    for f, p in pending:
        cands = [x for x in by_id.get(p, []) if x not in used]
        if cands:
            used.add(cands[0])
            moved.append((cands[0], f))
        else:
            added.append(f)
    moved.sort()
    return moved, added, used


def _reorders(moved, used):
    """True when the moves change the order of the keys (or land on a kept one)."""
    news = [n for _, n in moved]
    kept = sorted(used - {o for o, _ in moved})
    seq = sorted(moved + [(k, k) for k in kept])
    return any(b[1] <= a[1] for a, b in zip(seq, seq[1:])) or bool(set(news) & set(kept))


def match_keys(recorded, keys):
    """(moved, added, deleted) between recorded ``((frame, id), ...)`` and current keys.

    ``moved`` is ``[(old frame, new frame)]`` sorted; a move that would change
    the order of the keys makes every move a delete plus an add.

    >>> match_keys(((1, 10), (13, 11)), [(1, 10, 'KEYFRAME'), (15, 11, 'KEYFRAME')])
    ([(13, 15)], [], [])
    """
    moved, added, used = _id_moves(recorded, keys)
    deleted = sorted({f for f, _ in recorded} - used)
    if _reorders(moved, used):
        added = sorted(set(added) | {n for _, n in moved})
        deleted = sorted(set(deleted) | {o for o, _ in moved})
        moved = []
    return moved, sorted(added), deleted


def reordered(recorded, keys):
    """[(old frame, new frame)]: key drawings moved past a neighbour (by identity), or [].

    Syncing them as a delete plus an add would remove the embeddings keyed
    there and split others; :func:`apply_sync` refuses them instead.

    >>> reordered(((1, 10), (13, 11), (25, 12)), [(1, 10, 'KEYFRAME'), (25, 12, 'KEYFRAME'),
    ...                                           (30, 11, 'KEYFRAME')])
    [(13, 30)]
    """
    moved, _, used = _id_moves(recorded, keys)
    return moved if moved and _reorders(moved, used) else []


def detect(keys, boundaries, recorded=None):
    """{'moved': [(old, new)], 'added': [frames], 'deleted': [frames]} (module docstring).

    ``recorded`` is used only when it was taken while the keys matched these
    boundaries. Key drawings moved past a neighbour are also listed under
    ``'reordered'`` (:func:`reordered`; only then is the entry there).

    >>> detect([(1, 7, 'KEYFRAME'), (15, 8, 'KEYFRAME')], (1, 13, 25))
    {'moved': [(13, 15)], 'added': [], 'deleted': []}
    """
    frames = [k[0] for k in keys]
    bounds = list(boundaries[:-1])
    if frames == bounds:
        return {"moved": [], "added": [], "deleted": []}
    crossed = []
    if recorded is not None and [f for f, _ in recorded] == bounds:
        moved, added, deleted = match_keys(recorded, keys)
        crossed = reordered(recorded, keys)
    elif len(frames) == len(bounds):
        moved = [(a, b) for a, b in zip(bounds, frames) if a != b]
        added, deleted = [], []
    else:
        moved = []
        added, deleted = frame_sets(frames, boundaries)
    out = {"moved": moved, "added": added, "deleted": deleted}
    if crossed:
        out["reordered"] = crossed
    return out


def pure_moves(keys, boundaries, recorded):
    """The moves to retime automatically, or None.

    Only when the keys changed by moves alone (same drawings, same order)
    since a record taken in sync — the dope sheet's grab; anything else is
    left for the artist to sync explicitly.
    """
    if recorded is None or [f for f, _ in recorded] != list(boundaries[:-1]):
        return None
    if [k[0] for k in keys] == list(boundaries[:-1]):
        return None
    moved, added, deleted = match_keys(recorded, keys)
    return moved if moved and not added and not deleted else None


def retime(model, moved):
    """Apply ``moved`` [(old boundary, new frame)] to ``model`` in place.

    Steps go in an order where each is valid (right movers right to left,
    then left movers left to right); the end follows the last key.

    Raises
    ------
    AnimationError
        The moves would change the order of the intervals.
    """
    if not moved:
        return model
    mapping = dict(moved)
    b = list(model.boundaries)
    last_key = b[-2]
    if last_key in mapping:
        mapping[b[-1]] = b[-1] + mapping[last_key] - last_key
    news = [mapping.get(x, x) for x in b]
    if any(y <= x for x, y in zip(news, news[1:])):
        raise AnimationError("the moved keys would change the order of the intervals")
    for x in reversed([x for x in b if mapping.get(x, x) > x]):
        model.move_boundary(x, mapping[x])
    for x in [x for x in b if mapping.get(x, x) < x]:
        model.move_boundary(x, mapping[x])
    return model


def apply_sync(model, report, drawings, cell_size, types=None):
    """Bring ``model``'s boundaries in line with the keys of ``report`` (in place).

    In this order: moved keys retime their boundaries; deleted keys remove
    their interval (an embedding starting there is deleted); added keys,
    earliest first (``drawings``: {frame: Strokes} of their key drawings,
    ``types``: {frame: keyframe type}):

    - inside an interval, so that the key shows exactly its drawing
      (:mod:`.key_drawings`): a ``BREAKDOWN`` key splits the embeddings
      spanning it there (their new breakdown keys take the drawing's
      strokes); any other key splits with end keys — the embeddings end
      there and new ones start from the drawing, inheriting the remaining
      transformation (SPEC F2); strokes no lattice covers become a new
      static embedding;
    - before the first boundary an interval is added in front, at or after
      the end the end moves to the key and a new last interval follows (one
      previous-interval-length long); a non-empty drawing becomes a new
      static embedding there.

    A report listing keys moved past a neighbour (``'reordered'``) is refused.

    Returns ``{'removed_embeddings': [ids], 'created_embeddings': [ids]}``.
    """
    from .key_drawings import feed   # key_drawings builds on this module's neighbours
    if report.get("reordered"):
        old, new = report["reordered"][0]
        raise AnimationError(
            f"the key at frame {old} was moved to {new}, past its neighbour: intervals keep their "
            "order, and syncing it as a deleted and a new key would remove its embeddings; move it "
            "back (or delete it, then draw the new key)")
    types = types or {}
    out = {"removed_embeddings": [], "created_embeddings": []}
    retime(model, report["moved"])
    for f in sorted(report["deleted"], reverse=True):
        before = {e.id for e in model.embeddings}
        model.remove_interval(f)
        out["removed_embeddings"] += sorted(before - {e.id for e in model.embeddings})
    for f in sorted(report["added"]):
        b = model.boundaries
        drawing = drawings.get(f)
        before = {e.id for e in model.embeddings}
        if b[0] < f < b[-1] and f not in b:
            if types.get(f) == "BREAKDOWN":
                model.split_interval(f)
                if drawing is not None:
                    feed(model, f, drawing, end_keys="NONE", cell_size=cell_size)
            else:
                model.split_interval(f, make_end_keys=True)
                if drawing is not None:
                    rep = feed(model, f, drawing, end_keys="ALL", cell_size=cell_size)
                    for eid in rep["emptied"]:       # made by this split, given no stroke
                        if eid not in before:
                            model.remove_embedding(eid)
        else:
            if f < b[0]:
                model.add_interval(b[0] - f, before=True)
            elif f >= b[-1]:
                if f > b[-1]:
                    model.move_boundary(b[-1], f)
                model.add_interval(f - model.boundaries[-2])
            if drawing is not None and drawing.n_points:
                model.add_embedding(f, drawing, cell_size)
        after = {e.id for e in model.embeddings}
        out["created_embeddings"] += sorted(after - before)
        out["removed_embeddings"] += sorted(before - after)
    return out


def key_type_changes(model, keys):
    """[(frame, 'KEY' | 'BREAKDOWN')] where the dope sheet's keyframe type of a
    source key (``keys``: ``[(frame, drawing id, type)]``, in sync with the
    boundaries) says otherwise than the model (Fig. 4a): a ``BREAKDOWN`` key
    where embeddings end on end keys and others start, any other type where
    the embeddings hold breakdowns and none starts. The first key never counts.

    The answer is kept on the model for its embeddings tuple and the types
    asked about (embeddings are values: an edit installs a new tuple), so
    asking again at every update costs a comparison of the types.
    """
    types = tuple((k[0], k[2]) for k in keys[1:])
    memo = getattr(model, "_key_types_memo", None)
    if memo is not None and memo[0] is model.embeddings and memo[1] == types:
        return list(memo[2])
    out = []
    for f, t in types:
        kinds = {e.keys[i].kind for e, i in keys_at(model, f)}
        if t == "BREAKDOWN" and START in kinds and END in kinds and BREAKDOWN not in kinds:
            out.append((f, "BREAKDOWN"))
        elif t != "BREAKDOWN" and BREAKDOWN in kinds and START not in kinds:
            out.append((f, "KEY"))
    model._key_types_memo = (model.embeddings, types, tuple(out))
    return out
