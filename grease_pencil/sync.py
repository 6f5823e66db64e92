# SPDX-License-Identifier: GPL-3.0-or-later
"""Source keys versus interval boundaries: gathering them and applying the plan.

What a change of the source keys means (moved, added, deleted) and what to
do about it is decided by :mod:`..core.key_sync`; this module gathers the
keys of a source layer (frame, drawing pointer, type) and remembers the keys
last seen in sync (:mod:`.state`), which tell a dope-sheet move from a
delete plus an add. *Source keys* are the keyframes of the source layer of
any type but ``GENERATED`` (hold-end markers excluded).

Automatic retiming: :func:`pending_moves` lists the layers of an object
whose keys changed by moves alone since they were last in sync (the dope
sheet's grab); the ``depsgraph_update_post`` handler
(:mod:`.handlers`) retimes them through the facade. The dope sheet pushes
its undo step before that handler runs, so the keys last in sync are also
stored in the entry (:data:`FIELD`, by drawing shape hash: pointers do not
survive undo), and undo, redo and every edit finish such a move alike
(:func:`moves_of`). Everything else
(added or deleted keys, moves of a baked layer) is only flagged:
``layer_status()['unsynced']`` lists it and ``live_keys.apply_sync`` brings
the model in line.
"""

import zlib

import bpy
import numpy as np

from ..core import key_drawings, key_sync
from ..core.errors import TransientError
from . import drawing_io, layers, ownership, state, store
from .errors import SessionError

#: ``keyframe_type`` enum value -> identifier (``foreach_get`` reads the values).
_KEY_TYPES = {item.value: item.identifier
              for item in bpy.types.GreasePencilFrame.bl_rna.properties["keyframe_type"].enum_items}


_GENERATED = next(v for v, name in _KEY_TYPES.items() if name == "GENERATED")


def _numbers_and_types(layer):
    """(frame numbers, keyframe types) of every frame of ``layer``, in order, as lists
    of ints: two bulk reads, not two attribute reads per frame."""
    frames = layer.frames
    n = len(frames)
    numbers = np.empty(n, np.int32)
    types = np.empty(n, np.int32)
    if n:
        frames.foreach_get("frame_number", numbers)
        frames.foreach_get("keyframe_type", types)
    return numbers.tolist(), types.tolist()


def _frames(layer):
    """(frame, frame number, keyframe type) of every frame of ``layer``, in order."""
    numbers, types = _numbers_and_types(layer)
    return zip(layer.frames, numbers, [_KEY_TYPES[t] for t in types])


def source_drawings(layer):
    """[(frame, drawing, keyframe type)] of the source keys, sorted (the drawing
    itself, not its pointer: what reading the key drawings starts from)."""
    numbers, types = _numbers_and_types(layer)
    return [(n, d, _KEY_TYPES[t]) for f, n, t in zip(layer.frames, numbers, types) if t != _GENERATED
            for d in (f.drawing,) if d is not None]         # else a hold-end marker (5.0 files)


def key_types(layer):
    """[(frame, None, keyframe type)] of the frames of ``layer`` but ``GENERATED`` ones,
    in two bulk reads (no frame's drawing read): the source keys and, in 5.0
    files, hold-end markers, which only :func:`source_drawings` tells apart. So
    what holds for none of these frames (no key-type change), or needs them to
    be the boundaries, holds for the source keys too; anything else is checked
    on :func:`source_drawings`."""
    numbers, types = _numbers_and_types(layer)
    return [(n, None, _KEY_TYPES[t]) for n, t in zip(numbers, types) if t != _GENERATED]


def source_keys(layer, drawings=None):
    """[(frame, drawing pointer, keyframe type)] of the source keys, sorted
    (``drawings``: :func:`source_drawings` of ``layer``, when already read)."""
    if drawings is not None:
        return [(n, d.as_pointer(), t) for n, d, t in drawings]
    numbers, types = _numbers_and_types(layer)
    return [(n, d.as_pointer(), _KEY_TYPES[t]) for f, n, t in zip(layer.frames, numbers, types) if t != _GENERATED
            for d in (f.drawing,) if d is not None]         # else a hold-end marker (5.0 files)


def key_signature(layer, drawings=None):
    """((frame, drawing pointer, keyframe type, points, strokes), ...) of the source keys:
    O(1) reads per key drawing (no stroke data), what :func:`.state.take_own_edit`
    compares to tell an edit's own update from one that added or erased strokes
    (``drawings``: :func:`source_drawings` of ``layer``, when already read)."""
    out = []
    for f, drawing, kind in source_drawings(layer) if drawings is None else drawings:
        strokes = len(drawing.curve_offsets) - 1        # cheaper than domain_size("CURVE")
        out.append((f, drawing.as_pointer(), kind, drawing.attributes.domain_size("POINT"), max(strokes, 0)))
    return tuple(out)


def read_keys(source, frames, plane, layer_name):
    """{frame: Strokes} of the source's key drawings at ``frames``; a drawing that
    cannot be read raises :class:`SessionError` naming the layer and the frame."""
    drawings = {}
    for f in frames:
        try:
            drawings[f] = drawing_io.read_drawing(layers.frame_at(source, f).drawing, plane)
        except TransientError as err:
            raise SessionError(f"layer '{layer_name}', key drawing at frame {f}: {err}") from None
    return drawings


def note_synced(grease_pencil, key, entry, layer, model, keys=None):
    """Record the current keys as the reference when they match the boundaries
    (``keys``: :func:`source_keys` of ``layer``, when already read)."""
    keys = source_keys(layer) if keys is None else keys
    if [k[0] for k in keys] == list(model.boundaries[:-1]):
        state.record_synced(grease_pencil, key, store.token(entry), keys)
        return True
    return False


def frame_sets(keys, model):
    """(added, deleted) frames, by frame numbers only (cheap)."""
    return key_sync.frame_sets([k[0] for k in keys], model.boundaries)


def report(grease_pencil, key, entry, layer, model):
    """{'moved': [(old, new)], 'added': [frames], 'deleted': [frames]} (:func:`..core.key_sync.detect`)."""
    return key_sync.detect(source_keys(layer), model.boundaries, state.synced(grease_pencil, key))


#: Entry field: the source keys the stored model was last stored in sync with,
#: ``[frame, drawing shape hash, ...]`` (:func:`synced_fields`). Undo and file load
#: renew every drawing pointer; this record still tells a dope-sheet move from a
#: delete plus an add there, the way the in-memory record does live.
FIELD = "synced_keys"


class _Shape:
    """A key drawing's shape as read (:func:`_shape_bytes`): its pointer, the shown
    keys' Strokes objects it was found equal to (``holder``), its ``sizes`` (points,
    strokes, has radii) and its offsets, positions and radii as raw bytes (a
    bytearray, never changed: ``blob == view`` of a fresh read is one memcmp)."""

    __slots__ = ("pointer", "holder", "sizes", "blob", "_hash")

    def __init__(self, pointer, holder, sizes, blob):
        self.pointer, self.holder, self.sizes, self.blob, self._hash = pointer, holder, sizes, blob, None

    def hash(self):
        """:func:`key_hash` of the drawing as read (computed once)."""
        if self._hash is None:
            self._hash = _bytes_hash(self.blob, self.sizes)
        return self._hash


class _Scratch:
    """The buffer the shape reads go to, as bytes and as 4-byte ints and floats
    (memoryviews: slicing one costs less than a numpy view), ``words`` long."""

    __slots__ = ("words", "array", "bytes", "ints", "floats")

    def __init__(self, words, keep=None):
        self.words = words
        self.array = np.empty(words, np.int32)
        self.bytes = memoryview(self.array).cast("B")
        self.ints = self.bytes.cast("i")
        self.floats = self.bytes.cast("f")
        if keep is not None:
            self.ints[:len(keep)] = keep


#: The scratch buffer (replaced by a larger one on demand).
_SCRATCH = [_Scratch(1 << 16)]


def _shape_bytes(drawing, radii=True):
    """(sizes, bytes) of a drawing's shape: ``sizes`` (points N, strokes S, has radii),
    the bytes its offsets (S + 1,) int32, positions (N, 3) float32 and radii (N,)
    float32 (when it has them and ``radii``), read in at most three bulk copies
    into one buffer.

    What :func:`.drawing_io.shape_arrays` returns, compared as one bytes object
    (an exact check: equal sizes and bytes, equal arrays). N is the last offset
    (a curves invariant), so the only size read is the offsets' length. The
    bytes are a memoryview of the scratch buffer, valid until the next read:
    ``bytearray(...)`` keeps them, and a bytearray compares with it by memcmp.
    """
    buf = _SCRATCH[0]
    curve_offsets = drawing.curve_offsets
    o = len(curve_offsets)                 # S + 1
    if o < 2:                              # no stroke: offsets [0], as shape_arrays has them
        buf.ints[0] = 0
        return (0, 0, False), buf.bytes[:4]
    if buf.words < o:
        buf = _SCRATCH[0] = _Scratch(2 * o)
    curve_offsets.foreach_get("value", buf.ints[:o])
    n = buf.ints[o - 1]
    if not n:
        return (0, o - 1, False), buf.bytes[:4 * o]
    attributes = drawing.attributes
    radius = None
    if radii:
        try:
            radius = attributes["radius"]      # half the cost of .get when it is there
        except KeyError:
            pass
    p = o + 3 * n
    end = p + n if radius is not None else p
    if buf.words < end:
        buf = _SCRATCH[0] = _Scratch(2 * end, buf.ints[:o])
    attributes["position"].data.foreach_get("vector", buf.floats[o:p])
    if radius is not None:
        radius.data.foreach_get("value", buf.floats[p:end])
    return (n, o - 1, radius is not None), buf.bytes[:4 * end]


def _bytes_hash(blob, sizes):
    """:func:`key_hash` from :func:`_shape_bytes` (its positions and offsets)."""
    n, s, _ = sizes
    view = memoryview(blob)
    o = 4 * (s + 1)
    h = zlib.adler32(view[:o], zlib.adler32(view[o:o + 12 * n]))
    return h - (1 << 32) if h >= 1 << 31 else h


def key_hash(drawing):
    """A drawing's identity across undo: adler32 of its positions and offsets (int32)."""
    sizes, blob = _shape_bytes(drawing, radii=False)
    return _bytes_hash(blob, sizes)


def _key_hashes(layer, keys, unchanged=False):
    """[(frame, drawing shape hash)] of ``keys`` (:func:`source_drawings` of ``layer``).

    A key drawing whose offsets and positions are those of the shape last seen
    at its frame by the live check (:func:`changed_key_drawings`, any layer of
    the data-block; the same drawing) takes that shape's hash, computed once:
    two bulk reads and a bytes comparison per key, the checksum only for the
    drawings that changed. ``unchanged``: the caller knows the key drawings
    were not written since that check (see :func:`synced_fields`): a record of
    the same drawing, point and stroke counts is taken without reading it.
    """
    tables = state.held_records(layer.id_data)
    out = []
    for f, drawing, _ in keys:
        pointer = drawing.as_pointer()
        if unchanged:
            counts = (drawing.attributes.domain_size("POINT"), max(len(drawing.curve_offsets) - 1, 0))
            rec = next((r for r in (t.get(f) for t in tables)
                        if r is not None and r.pointer == pointer and r.sizes[:2] == counts), None)
            if rec is not None:
                out.append((f, rec.hash()))
                continue
        sizes, blob = _shape_bytes(drawing, radii=False)
        rec = None
        for records in tables:
            rec = records.get(f)
            if rec is not None and rec.pointer == pointer and rec.sizes[:2] == sizes[:2] and \
                    rec.blob.startswith(blob):     # offsets and positions: the record's first bytes
                break
            rec = None
        out.append((f, _bytes_hash(blob, sizes) if rec is None else rec.hash()))
    return out


def _hashed_keys(layer):
    """[(frame, drawing shape hash, keyframe type)] of the source keys, sorted."""
    keys = source_drawings(layer)
    return [(f, h, t) for (f, h), (_, _, t) in zip(_key_hashes(layer, keys), keys)]


def synced_fields(layer, model, unchanged=False, drawings=None):
    """{FIELD: [frame, hash, ...]} when the source keys are in sync with the model's
    boundaries (what :func:`moves_of` reads after undo), else {} (the record kept).

    Each key drawing is read (offsets and positions) and compared with the live
    check's record of it (:func:`_key_hashes`); reading an original drawing's
    arrays un-shares them from the undo step, which then stores every key
    drawing again. ``unchanged`` True (opt-in, the caller's knowledge: no key
    drawing written since the live check last found them agreeing with the
    model, ``state.agreed``, and the edit writes none, as
    :func:`.state.note_own_edit` already assumes for the edit's own update)
    takes the recorded hash of each key whose drawing, point and stroke counts
    are those recorded, reading none of them. ``drawings``: :func:`source_drawings`
    of ``layer``, when already read.
    """
    keys = source_drawings(layer) if drawings is None else drawings
    if [k[0] for k in keys] != list(model.boundaries[:-1]):
        return {}
    return {FIELD: [x for f, h in _key_hashes(layer, keys, unchanged) for x in (f, h)]}


def stored_record(entry):
    """((frame, hash), ...) of an entry's :data:`FIELD`, or None."""
    value = entry.get(FIELD) if hasattr(entry, "get") else None
    if not hasattr(value, "typecode") or value.typecode != "i" or len(value) % 2:
        return None
    flat = np.asarray(value).tolist()
    return tuple(zip(flat[0::2], flat[1::2]))


def moves_of(grease_pencil, key, entry, layer, model, baked=False, keys=None):
    """The dope-sheet moves pending on one layer, or None (:func:`..core.key_sync.pure_moves`).

    Keys changed by moves alone since they were last seen in sync: by drawing
    pointer while Blender runs (:mod:`.state`), after undo, redo or file load by
    the record stored in the entry (:data:`FIELD`), so both decide alike. A
    layer found in sync is recorded; a baked one has none pending unless
    ``baked`` (an edit, which clears the bake, finishes them). ``keys``:
    :func:`source_keys` of ``layer``, when already read.
    """
    keys = source_keys(layer) if keys is None else keys
    bounds = list(model.boundaries[:-1])
    if [k[0] for k in keys] == bounds:
        state.record_synced(grease_pencil, key, store.token(entry), keys)
        return None
    if store.int_field(entry, "baked") and not baked:
        return None
    recorded = state.synced(grease_pencil, key)
    if recorded is not None and [f for f, _ in recorded] == bounds:
        return key_sync.pure_moves(keys, model.boundaries, recorded)
    stored = stored_record(entry)
    if stored is None or [f for f, _ in stored] != bounds or len(stored) != len(keys):
        return None
    return key_sync.pure_moves(_hashed_keys(layer), model.boundaries, stored)


def pending_moves(obj):
    """[(entry key, source layer name, moves)] of the layers of ``obj`` to retime.

    Layers whose keys changed by moves alone since they were last in sync
    (:func:`moves_of`), and that are neither baked nor paused; a layer found
    in sync is recorded.
    """
    grease_pencil = obj.data
    try:
        items = store.entries(grease_pencil)
    except TransientError:
        return []
    out = []
    for key, entry in items:
        if not hasattr(entry, "get"):
            continue
        try:
            layer = ownership.source_layer(grease_pencil, entry)
            if layer is None or state.failure(grease_pencil, key, store.token(entry)) is not None:
                continue
            model = store.load(grease_pencil, key, entry)
        except TransientError:
            continue
        moved = moves_of(grease_pencil, key, entry, layer, model)
        if moved:
            out.append((key, layer.name, moved))
    return out


def updated_data(depsgraph):
    """{uid: data-block} of the (original) GP data-blocks a depsgraph update touched."""
    out = {}
    for update in depsgraph.updates:
        id_ = update.id
        if isinstance(id_, bpy.types.GreasePencil) or (
                isinstance(id_, bpy.types.Object) and id_.type == 'GREASEPENCIL'):
            data = id_.original if isinstance(id_, bpy.types.GreasePencil) else id_.original.data
            if data is not None:
                out[state.uid(data)] = data
    return out


def updated_grease_pencils(depsgraph, updated=None):
    """{uid: data-block} of the animated GP data-blocks a depsgraph update touched
    (``updated``: :func:`updated_data` of it, when already read)."""
    updated = updated_data(depsgraph) if updated is None else updated
    return {u: data for u, data in updated.items() if store.PROP in data}


def owner(scene, grease_pencil):
    """The first object of ``scene`` using ``grease_pencil``, or None."""
    for obj in scene.objects:
        if obj.type == 'GREASEPENCIL' and obj.data == grease_pencil:
            return obj
    return None


def changed_key_drawings(grease_pencil, key, entry, layer, model, plane, keys=None, evaluated=None):
    """[(frame, Strokes)] of the key drawings at boundaries that differ from what the
    model holds there (:func:`..core.key_drawings.same_strokes`).

    A drawing last seen equal to the same stroke sets of the model
    (:func:`.state.held_drawings`: per frame the shown keys' Strokes objects,
    which an edit that leaves them alone keeps; the same drawing; the same
    positions, radii and offsets) costs three bulk reads into one buffer and
    one bytes comparison (:func:`_shape_bytes`). The Strokes shown at a frame
    are looked up only where an embedding with a key there is not one of the
    embeddings the records were taken with (:func:`_moved_frames`): elsewhere
    they are the same objects. Another drawing is read whole and compared
    once. Only for layers whose keys are in sync with the boundaries;
    ``keys``: :func:`source_drawings` of ``layer`` when already read.

    ``evaluated``: the data-block's copy in a depsgraph just evaluated
    (``depsgraph.id_eval_get(grease_pencil)``, modifiers not applied: equal to
    the original bit for bit), whose key drawings the bulk reads then go to.
    Reading an original drawing's arrays through RNA un-shares them from the
    undo step, which then stores every key drawing again; the copy's are
    not stored. A drawing that differs from its record is read from the
    original (and recorded from it).
    """
    bounds = set(model.boundaries[:-1])
    embeddings = model.embeddings
    held = state.held_drawings(grease_pencil, key)
    records = {} if held is None else held[1]
    moved = () if held is None or held[0] is embeddings else _moved_frames(held[0], embeddings)
    keys = source_drawings(layer) if keys is None else keys
    copies = {} if evaluated is None else _copies(evaluated, layer.name, bounds)
    kept, out = {}, []
    try:
        for f, drawing, _ in keys:
            if f not in bounds:
                continue
            pointer = drawing.as_pointer()
            copy = copies.get(f, drawing)
            sizes, blob = _shape_bytes(copy)
            rec = records.get(f)
            holder = rec.holder if rec is not None and f not in moved else _holder(model, f)
            if rec is not None and rec.pointer == pointer and rec.sizes == sizes and rec.blob == blob and \
                    (holder is rec.holder or (len(rec.holder) == len(holder) and
                                              all(a is b for a, b in zip(rec.holder, holder)))):
                kept[f] = rec
                continue
            strokes = drawing_io.read_drawing(drawing, plane)
            if key_drawings.same_strokes(model, f, strokes):
                if copy is not drawing:
                    sizes, blob = _shape_bytes(drawing)
                kept[f] = _Shape(pointer, holder, sizes, bytearray(blob))
            else:
                out.append((f, strokes))
    finally:
        # every record kept holds the Strokes these embeddings show at its frame
        state.record_held_drawings(grease_pencil, key, embeddings, kept)
    out.sort(key=lambda fs: fs[0])
    return out


def note_keys_read(grease_pencil, key, source, model, drawings):
    """Record key drawings just read whole as held, in the records
    :func:`changed_key_drawings` keeps (e.g. by Animate, whose first update then
    checks them with three bulk reads each instead of reading them whole again).

    ``drawings``: {frame: Strokes} read from the key drawings of ``source``
    (with the model's plane), nothing written to them since; ``model``: the
    model as stored, the object the next check is given. A frame is recorded
    only where ``model`` holds exactly those strokes
    (:func:`..core.key_drawings.same_strokes`), as the check records it.
    Returns the frames recorded.
    """
    bounds = set(model.boundaries[:-1])
    held = state.held_drawings(grease_pencil, key)
    records = dict(held[1]) if held is not None and held[0] is model.embeddings else {}
    done = []
    for f, drawing, _ in source_drawings(source):
        strokes = drawings.get(f)
        if f in bounds and strokes is not None and key_drawings.same_strokes(model, f, strokes):
            sizes, blob = _shape_bytes(drawing)
            records[f] = _Shape(drawing.as_pointer(), _holder(model, f), sizes, bytearray(blob))
            done.append(f)
    state.record_held_drawings(grease_pencil, key, model.embeddings, records)
    return done


def _copies(evaluated, name, frames):
    """{frame: drawing} of the keys at ``frames`` on layer ``name`` of the evaluated copy."""
    copy = evaluated.layers.get(name)
    if copy is None:
        return {}
    out = {}
    for f, number, kind in _frames(copy):
        if number in frames and kind != "GENERATED":
            drawing = f.drawing
            if drawing is not None:
                out[number] = drawing
    return out


def _holder(model, frame):
    """The Strokes objects of the keys shown at ``frame`` (start and breakdown keys)."""
    return tuple(e.keys[i].strokes for e, i in key_drawings.shown_keys(model, frame))


def _moved_frames(before, after):
    """{frame} of every key of the embeddings in one of the tuples ``before``, ``after``
    and not (the same object) in the other: at any other frame the embeddings with
    a key there are the same objects in both, so are the Strokes they show (the
    keys are sorted by embedding id, :func:`..core.stroke_owners.keys_at`)."""
    ids = {id(e) for e in before}
    ids_after = {id(e) for e in after}
    return {k.frame for e in before if id(e) not in ids_after for k in e.keys} | \
        {k.frame for e in after if id(e) not in ids for k in e.keys}
