# SPDX-License-Identifier: GPL-3.0-or-later
"""Live preview: which output layers to refresh, and refreshing one (SPEC F9).

What the handlers of :mod:`.handlers` call; the writes themselves are
:mod:`.output`'s (the only module that writes output layers). On a frame change
(:func:`update_scene`) it writes, for every Grease Pencil object of the scene
with a stored animation and every animated layer that is neither paused nor
baked, the strokes of the frame (``model.evaluate(frame)``, less the embeddings
hidden in the preview, :mod:`.visibility`) into the output
layer's one *live* keyframe drawing, which sits at the animation's first
boundary ``b0``: before ``b0`` nothing shows (nor does the source), at and
after the end ``bn`` the last key is held (``model.shown_frame``), as the
source layer holds its last key, so a render of any frame matches the
viewport with the preview off. The source layer is never written.

Per frame the handler does as little as it can (SPEC §5, a frame update
<= 1 ms): nothing when the drawing already holds this frame of this model
(same token, frame, plane and drawing); otherwise one evaluate and a write
of the values that changed (:class:`~.drawing_io.WriteRecord`: positions
and radii within an interval); display settings are copied again only
when the source's read differently. Every non-handler refresh (edits,
undo, redo, load, :func:`refresh_entry` with ``full``) forgets all that but
what an edit's refresh keeps (``keep_record``): the write record of the live
drawing, which only this extension writes, so an edit that leaves the
current frame as it was writes nothing there; undo, redo and load forget it
too (:func:`.state.forget_live`, :func:`.state.clear_all`: they restore
drawings, maybe at the same address).

Handlers never raise into Blender. A layer that fails is recorded once (its
reason, printed once to stderr, and shown by ``session.layer_status``) and
paused; it resumes as soon as its stored token changes (an edit, undo,
redo, file load). On ``load_post`` every cache is forgotten and every layer
refreshed; on ``undo_post``/``redo_post`` layers are refreshed so the output
matches the restored model (the handlers themselves: :mod:`.handlers`).

Facts (bpy 5.0.1 and 5.3.0, checked by tests/blender/test_session.py):

- ``frame_change_pre`` runs for ``scene.frame_set`` and for every frame of a
  headless ``bpy.ops.render.render(animation=True)``; writes to the original
  data there are seen by the render of that frame.
- Everything (layers, frames, drawings) is re-fetched by name and frame
  number in each call; nothing survives undo or load.
"""

import sys

import bpy

from ..core.errors import TransientError
from . import layers, output, ownership, state, store, visibility
from .errors import MissingSourceError, SessionError


def output_layer(grease_pencil, entry):
    """The output layer of an entry, found by identity (see :mod:`.ownership`), or None."""
    return ownership.output_layer(grease_pencil, entry)


def missing_source_error(entry):
    name = store.entry_name(entry)
    return MissingSourceError(f"the source layer '{name}' of an animation is missing; "
                        "undo its removal or remove its animation")


#: What the frame handler found in the frame change running, {(data-block pointer, layer
#: pointer): (key, model)} for the source and the output layer of every layer it wrote
#: (or found already written) whose entry's fields check (:func:`.store.check_entry`), for
#: the interface's refresh at the frame change's end (:func:`shown_layer`); emptied then
#: and by every other handler (:mod:`.handlers`). No Blender reference is kept.
_SHOWN = {}


def shown_layer(grease_pencil, layer):
    """(key, model) of the animated layer whose source or output is ``layer``, as the
    frame handler of the frame change running just found it (by identity, the stored
    names current, the entry checked), or None: the caller resolves it itself then."""
    if not _SHOWN or layer is None:
        return None
    return _SHOWN.get((grease_pencil.as_pointer(), layer.as_pointer()))


def forget_shown():
    """The frame change ended (or another handler runs): :func:`shown_layer` answers None."""
    _SHOWN.clear()


def _note_shown(grease_pencil, key, entry, model, source, out):
    if out is None or source.name != entry.get("name") or out.name != entry.get("output"):
        return        # a rename the next full resolution follows
    try:
        store.check_entry(key, entry)     # as resolving the layer would
    except TransientError:
        return
    data = grease_pencil.as_pointer()
    _SHOWN[(data, source.as_pointer())] = _SHOWN[(data, out.as_pointer())] = (key, model)


def refresh_entry(obj, key, entry, frame, full=True, found=None, model=None, checked=False,
                  keep_record=False):
    """Load, check and place the output layer and write ``frame``; raises on failure.

    Both layers are found by identity (``found``: the (source, output) the
    caller resolved for this call); a renamed source or output is followed
    (:func:`.output.resolve`). ``full`` (every refresh but the frame
    handler's) also re-places the output layer, copies every display setting
    and rewrites the whole drawing, forgetting what the handler remembered
    of its last write; with ``keep_record`` (an edit's refresh) only the
    values that differ from the last write are written (the live drawing's
    :class:`~.drawing_io.WriteRecord` is kept). ``model``: the entry's model
    when the caller holds it; ``checked``: the caller checked that the
    data-block may be edited.
    """
    grease_pencil = obj.data
    record = state.live(grease_pencil, key).record if full and keep_record else None
    live = state.live(grease_pencil, key, reset=full)
    if record is not None:
        live.record = record
    source, out = _layers(grease_pencil, entry, live) if found is None else found
    if source is None:
        raise missing_source_error(entry)
    if full:
        output.resolve(grease_pencil, entry, source, out)
    if model is None:
        model = store.load(grease_pencil, key, entry)
    out = output.ensure_output(obj, entry, source, full=full, live=live, out=out)
    if store.int_field(entry, "baked"):
        live.written = None
        live.record.clear()
        return model
    output.write_frame(out, model, frame, store.str_field(entry, "plane") or model.plane, live,
                       store.token(entry), visibility.hidden_ids(entry, model), checked=checked)
    if not full and live.layers is not None:
        _note_shown(grease_pencil, key, entry, model, source, out)
    return model


def refresh_layer(layer, frame, raise_errors=True, model=None, keep_record=False):
    """Refresh the output of an animated layer (``layer``: an
    :class:`~.animated.AnimatedLayer`) at ``frame``; a failure is recorded
    (``layer_status``) and raised if asked.

    After a successful store the edit stands even if the output cannot be
    written, so callers there pass ``raise_errors=False``. ``model``: the
    layer's model when the caller holds it (nothing is loaded again);
    ``keep_record``: an edit's refresh (see :func:`refresh_entry`).
    """
    try:
        refresh_entry(layer.obj, layer.key, layer.entry, frame, full=True,
                      found=(layer.source, layer.out), model=model, checked=layer.editable,
                      keep_record=keep_record)
    except TransientError as err:
        pause(layer.data, layer.key, layer.entry, err)
        if raise_errors:
            raise
        return
    state.clear_failure(layer.data, layer.key)


def _layers(grease_pencil, entry, live):
    """(source, output) by identity; on a frame change, where the layer count and
    the two layers' tags read as at the last lookup, straight from the positions
    found then (three reads, no search: a duplicate, removal or move changes the
    count or what those positions hold)."""
    wanted = (store.int_field(entry, "source_id"), store.int_field(entry, "output_id"))
    found = live.layers
    stack = grease_pencil.layers
    if found is not None and found[1] == wanted and len(stack) == found[0]:
        source, out = stack[found[2]], stack[found[3]]
        if source.parent_bone == found[4] and out.parent_bone == found[5]:
            return source, out
    source, out = ownership.pair(grease_pencil, entry)
    live.layers = None
    if source is not None and out is not None and all(wanted):
        live.layers = (len(stack), wanted, layers.layer_index(grease_pencil, source),
                       layers.layer_index(grease_pencil, out), source.parent_bone, out.parent_bone)
    return source, out


def pause(grease_pencil, key, entry, err):
    """Pause a layer's preview because of ``err`` (see :func:`.state.record_failure`)."""
    name = store.entry_name(entry) if entry is not None else None
    state.record_failure(grease_pencil, key, name or key, store.token(entry), err)


def paused(grease_pencil, key, entry):
    """The message pausing a layer's preview, or None."""
    return state.failure(grease_pencil, key, store.token(entry))


def animated_objects(scene):
    """GP objects of the scene with a stored animation, one per data-block."""
    seen = set()
    for obj in scene.objects:
        if obj.type != 'GREASEPENCIL':
            continue
        grease_pencil = obj.data
        if grease_pencil is None or store.PROP not in grease_pencil:
            continue
        uid = state.uid(grease_pencil)
        if uid in seen:
            continue
        seen.add(uid)
        yield obj


def update_scene(scene, frame=None, full=False):
    """Write every live animated layer of ``scene`` at ``frame`` (never raises)."""
    frame = scene.frame_current if frame is None else frame
    for obj in animated_objects(scene):
        update_object(obj, frame, full=full)


def update_object(obj, frame, full=False, only_key=None):
    """Write the live layers of one object (never raises; failures pause layers)."""
    grease_pencil = obj.data
    try:
        items = store.entries(grease_pencil)
    except Exception as err:  # noqa: BLE001 - a handler must not raise
        pause(grease_pencil, "", None, err)
        return
    state.clear_failure(grease_pencil, "")
    for key, entry in items:
        if only_key is not None and key != only_key:
            continue
        if not hasattr(entry, "get"):
            pause(grease_pencil, key, None, SessionError("a stored layer entry is not a group"))
            continue
        if store.int_field(entry, "baked") or state.skip(grease_pencil, key, store.token(entry)):
            continue
        try:
            refresh_entry(obj, key, entry, frame, full=full)
            state.clear_failure(grease_pencil, key)
        except Exception as err:  # noqa: BLE001 - a handler must not raise
            pause(grease_pencil, key, entry, err)


def migrate_all():
    """Bring every GP data-block of a loaded file in line (:func:`.output.adopt`:
    layout 1 and 0.2's layer attribute migrated, orphan tags given back; never raises)."""
    for grease_pencil in bpy.data.grease_pencils:
        try:
            released = output.adopt(grease_pencil)
        except Exception as err:  # noqa: BLE001 - called from handlers
            print(f"Transient Embeddings: '{grease_pencil.name}' not upgraded: {err}", file=sys.stderr)
            continue
        if released:
            print(f"Transient Embeddings: '{grease_pencil.name}': layers "
                  f"{', '.join(repr(n) for n in released)} carried an animation this file no longer "
                  "stores; they were given back (opacity, render setting) and can be animated again",
                  file=sys.stderr)


def release_joined(grease_pencil):
    """After layers were added to ``grease_pencil`` (an object joined into it): give back
    the layers whose animation stayed with the other object (:func:`.output.release_orphans`).

    Records a note for the panel naming them; never raises.
    """
    try:
        released = output.release_orphans(grease_pencil)
    except Exception as err:  # noqa: BLE001 - called from handlers
        print(f"Transient Embeddings: '{grease_pencil.name}': {err}", file=sys.stderr)
        return []
    if released:
        state.note_released(grease_pencil, released)
    return released


def verify_all():
    """Pick up edits of the stored property made outside the extension (never raises)."""
    for grease_pencil in bpy.data.grease_pencils:
        try:
            if store.PROP not in grease_pencil:
                continue
            for key, entry in store.entries(grease_pencil):
                try:
                    store.load(grease_pencil, key, entry, verify=True)
                except TransientError:
                    pass   # reported by the refresh that follows
        except Exception:  # noqa: BLE001 - called from handlers
            continue
