# SPDX-License-Identifier: GPL-3.0-or-later
"""Keeping an animation's boundaries in line with its source layer's keyframes.

The interval boundaries of an animated layer are the frames of its key
drawings (SPEC §2): every boundary but the last (the end of the animation)
should have a source keyframe. *Source keys* are the keyframes of the
source layer of any type but ``GENERATED`` (hold-end markers excluded).

Detection (:func:`report`): the source keys ``S`` are compared with the
boundaries ``B`` (``B[-1]`` is the end, which needs no key):

- *moved*: a key drawing now at another frame. Recognized by the identity
  of its drawing (``drawing.as_pointer()``, stable when a keyframe moves)
  against the last state seen in sync, recorded in memory; without such a
  record (after undo or file load) the keys are taken as moved when there
  are exactly as many keys as boundaries before the end (pairs in order).
- *added*: source keys that are no boundary (or that are the end).
- *deleted*: boundaries before the end without a source key.

Automatic retiming (:func:`on_depsgraph_update`, a ``depsgraph_update_post``
handler): when the keys of a layer in sync changed only by moves (same
drawings, same order) — the dope sheet's grab — the boundaries follow
(``move_boundary``, spacing stretches) and the output is refreshed, from
inside the handler. Everything else (added or deleted keys, moves of a
baked layer) is only flagged: ``layer_status()['unsynced']`` lists it and
:func:`apply` brings the model in line. The handler does nothing more than
compare frame numbers unless a Grease Pencil data-block with an animation
was updated, and ignores the updates its own writes cause.

After the last key moves, the end moves by the same amount (the last
interval keeps its length).
"""

import sys

import bpy
from bpy.app.handlers import persistent

from ..core.errors import TransientError
from . import drawing_io, layers, ownership, store

# (data uid, entry key) -> (token, ((frame, drawing pointer), ...)) of the last
# state seen in sync.
_SYNCED = {}
_busy = False


def forget():
    _SYNCED.clear()


def after_undo():
    """Undo/redo replace every drawing: the in-memory records are meaningless."""
    _SYNCED.clear()


def source_keys(layer):
    """[(frame, drawing pointer, keyframe type)] of the source keys, sorted."""
    out = []
    for f in layer.frames:
        if f.keyframe_type == "GENERATED":
            continue
        drawing = f.drawing
        if drawing is None:
            continue  # hold-end marker (5.0 files)
        out.append((f.frame_number, drawing.as_pointer(), f.keyframe_type))
    return out


def _record(grease_pencil, key, tok, keys):
    _SYNCED[(store._uid(grease_pencil), key)] = (tok, tuple((f, p) for f, p, _ in keys))


def note_synced(grease_pencil, key, entry, layer, model):
    """Record the current keys as the reference when they match the boundaries."""
    keys = source_keys(layer)
    if [k[0] for k in keys] == list(model.boundaries[:-1]):
        _record(grease_pencil, key, store.token(entry), keys)
        return True
    return False


def frame_sets(keys, model):
    """(added, deleted) frames, by frame numbers only (cheap)."""
    s = {k[0] for k in keys}
    b = set(model.boundaries[:-1])
    return sorted(s - b), sorted(b - s)


def report(grease_pencil, key, entry, layer, model):
    """{'moved': [(old, new)], 'added': [frames], 'deleted': [frames]} (see module docstring)."""
    keys = source_keys(layer)
    frames = [k[0] for k in keys]
    bounds = list(model.boundaries[:-1])
    if frames == bounds:
        return {"moved": [], "added": [], "deleted": []}
    rec = _SYNCED.get((store._uid(grease_pencil), key))
    if rec is not None and [f for f, _ in rec[1]] == bounds:
        moved, added, deleted = _match(rec[1], keys)
    elif len(frames) == len(bounds):
        moved = [(a, b) for a, b in zip(bounds, frames) if a != b]
        added, deleted = [], []
    else:
        moved = []
        added, deleted = frame_sets(keys, model)
    # a moved key landing on the end counts as a move (the end moves with it)
    return {"moved": moved, "added": added, "deleted": deleted}


def _match(old, keys):
    """Moves by drawing identity between the recorded keys and the current ones."""
    by_ptr = {}
    for f, p in old:
        by_ptr.setdefault(p, []).append(f)
    old_frames = {f for f, _ in old}
    moved, added, used = [], [], set()
    pending = []
    for f, p, _ in keys:
        cands = [x for x in by_ptr.get(p, []) if x not in used]
        if f in cands:  # an instance still at its frame
            used.add(f)
            continue
        pending.append((f, p))
    for f, p in pending:
        cands = [x for x in by_ptr.get(p, []) if x not in used]
        if cands:
            used.add(cands[0])
            moved.append((cands[0], f))
        else:
            added.append(f)
    deleted = sorted(old_frames - used)
    moved.sort()
    # moves must keep the order of keys, else they are a delete + add
    news = [n for _, n in moved]
    kept = sorted(used - {o for o, _ in moved})
    seq = sorted([(o, n) for o, n in moved] + [(k, k) for k in kept])
    if any(b[1] <= a[1] for a, b in zip(seq, seq[1:])) or set(news) & set(kept):
        added = sorted(set(added) | set(news))
        deleted = sorted(set(deleted) | {o for o, _ in moved})
        moved = []
    return moved, sorted(added), deleted


def retime(model, moved):
    """Apply ``moved`` [(old boundary, new frame)] to ``model`` in an order where
    every step is valid (right movers right to left, then left movers left
    to right); the end follows the last key. Raises AnimationError."""
    if not moved:
        return model
    mapping = dict(moved)
    b = list(model.boundaries)
    last_key = b[-2]
    if last_key in mapping:
        mapping[b[-1]] = b[-1] + mapping[last_key] - last_key
    news = [mapping.get(x, x) for x in b]
    if any(y <= x for x, y in zip(news, news[1:])):
        from ..core.errors import AnimationError
        raise AnimationError("the moved keys would change the order of the intervals")
    right = [x for x in b if mapping.get(x, x) > x]
    left = [x for x in b if mapping.get(x, x) < x]
    for x in reversed(right):
        model.move_boundary(x, mapping[x])
    for x in left:
        model.move_boundary(x, mapping[x])
    return model


# -- handler --------------------------------------------------------------------------

def _updated_grease_pencils(depsgraph):
    out = {}
    for update in depsgraph.updates:
        id_ = update.id
        if isinstance(id_, bpy.types.GreasePencil) or (
                isinstance(id_, bpy.types.Object) and id_.type == 'GREASEPENCIL'):
            data = id_.original if isinstance(id_, bpy.types.GreasePencil) else id_.original.data
            if data is not None and store.PROP in data:
                out[store._uid(data)] = data
    return out


def _owner(scene, grease_pencil):
    for obj in scene.objects:
        if obj.type == 'GREASEPENCIL' and obj.data == grease_pencil:
            return obj
    return None


def check_object(obj, auto=True):
    """Compare keys with boundaries for every animated layer of ``obj``; retime
    pure moves when ``auto``. Returns the number of layers retimed."""
    from . import runtime, session
    grease_pencil = obj.data
    try:
        items = store.entries(grease_pencil)
    except TransientError:
        return 0
    done = 0
    for key, entry in items:
        try:
            layer = ownership.source_layer(grease_pencil, entry)
        except TransientError:
            layer = None
        if layer is None or not hasattr(entry, "get"):
            continue
        name = layer.name
        if runtime.failure(grease_pencil, key, entry) is not None:
            continue
        try:
            model = store.load(grease_pencil, key, entry)
        except TransientError:
            continue
        keys = source_keys(layer)
        frames = [k[0] for k in keys]
        if frames == list(model.boundaries[:-1]):
            _record(grease_pencil, key, store.token(entry), keys)
            continue
        if not auto or store.int_field(entry, "baked"):
            continue
        rec = _SYNCED.get((store._uid(grease_pencil), key))
        if rec is None or [f for f, _ in rec[1]] != list(model.boundaries[:-1]):
            continue
        moved, added, deleted = _match(rec[1], keys)
        if added or deleted or not moved:
            continue
        try:
            session.edit_model(obj, name, lambda m: retime(m, moved))
        except TransientError as err:
            print(f"Transient Embeddings: could not retime layer '{name}': {err}", file=sys.stderr)
            continue
        entry = store.entry_by_key(grease_pencil, key)
        _record(grease_pencil, key, store.token(entry), source_keys(layer))
        done += 1
    return done


@persistent
def on_depsgraph_update(scene, depsgraph):
    global _busy
    if _busy:
        return
    try:
        datas = _updated_grease_pencils(depsgraph)
    except Exception:  # noqa: BLE001
        return
    if not datas:
        return
    _busy = True
    try:
        for data in datas.values():
            obj = _owner(scene, data)
            if obj is not None:
                check_object(obj)
    except Exception as err:  # noqa: BLE001 - a handler must not raise
        print(f"Transient Embeddings: key sync failed: {err}", file=sys.stderr)
    finally:
        _busy = False


# -- apply ------------------------------------------------------------------------------

def _same_as_previous(layer, frame, plane):
    """True when the key drawing at ``frame`` is an unchanged copy of the key before it."""
    prev = [f.frame_number for f in layer.frames if f.frame_number < frame and f.drawing is not None
            and f.keyframe_type != "GENERATED"]
    if not prev:
        return False
    a = layers.frame_at(layer, frame).drawing
    b = layers.frame_at(layer, prev[-1]).drawing
    return drawing_io.drawing_fingerprint(a) == drawing_io.drawing_fingerprint(b)
