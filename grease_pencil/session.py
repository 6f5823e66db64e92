# SPDX-License-Identifier: GPL-3.0-or-later
"""The facade of the Blender data side: animate, remove, edit and status of animated layers.

Operators, panels and handlers resolve an animated layer once per call
(:func:`resolve`, an :class:`AnimatedLayer`: object, entry, source and
output found by identity, the model loaded once; it lives for that one
call only, Blender references die on undo and load; inside
:func:`one_call` every resolution of a layer returns the same value) and
pass it on:
:func:`get_model`, :func:`edit_model` (build, validate, then store),
:func:`refresh`, :func:`layer_status`. Each also takes ``(obj, layer_name)``
in its place and resolves it for that call (scripts, tests). The facade
itself: :func:`animate_layer`, :func:`remove_animation`, the layer's status
and notes, the preview.

The other operations live in their rooms, each taking the same layer value:
source key drawings in :mod:`.key_io`, the end-key edit in :mod:`.end_key`,
embedding display and removal in :mod:`.display`, bake in :mod:`.bake`,
the live keys and the Sync operator in :mod:`.live_keys`; the output layer
is written only by :mod:`.output`, the stored model is :mod:`.store`'s.

Rules every function keeps (SPEC §6):

- Bad input raises a :class:`~..core.errors.TransientError` subclass
  (:class:`SessionError`, :class:`StoredDataError`, or the engine's
  ``AnimationError``/``LatticeError``/...) with a message naming the
  problem, *before* anything is written: the model, the file and the source
  drawings are exactly as they were.
- Source key drawings change only through the operators whose job is to
  write strokes (:mod:`.key_io`); every other function leaves them
  byte-identical.
- None of them loses a stroke the artist drew (``docs/ownership.md``):
  identical copies are told apart by rank (:mod:`..core.stroke_owners`); a
  drawing instanced at several keys is made single-user before it is
  written through one key; whatever clears a bake first moves the frames
  touched up by hand to a layer ``'<source> (touch-ups)'``
  (:func:`.bake.keep_touch_ups`); Apply / Cancel End Key keep the end-key
  layer's other strokes (:func:`.end_key.finish`). What was kept is said in
  the layer's notes and by :func:`take_kept`, which the operators report.
- Stored data that cannot be read raises :class:`StoredDataError`, is shown
  by :func:`layer_status` and is never modified or deleted.
"""

import numpy as np

from ..core.animation import LayerAnimation
from ..core.errors import TransientError, brief
from ..core.lattice import default_cell_size
from . import animated, drawing_io, end_key, layers, output, ownership, preview, runtime, state, store, sync
from .animated import (AnimatedLayer, check_frames, check_object, current_frame, get_model,  # noqa: F401
                       one_call, resolve, takes_layer)
from .bake import clear as _clear_bake
from .edit import edit_model  # noqa: F401
from .errors import SessionError, StoredDataError
from .store import take_kept  # noqa: F401

__all__ = ["StoredDataError", "SessionError", "PROP", "DEFAULT_DIM", "AnimatedLayer", "resolve", "one_call",
           "animated_layers", "get_model", "edit_model", "animate_layer", "remove_animation", "refresh",
           "layer_status", "layer_notes", "set_preview", "preview_enabled", "preview_model",
           "has_stored_data", "source_layer_name", "check_frames", "take_kept"]

#: Custom property on the GP data-block (``obj.data``) holding every animation.
PROP = store.PROP

#: Source opacity factor while the preview is on, when neither ``dim`` nor the
#: add-on preference ``source_dim`` says otherwise.
DEFAULT_DIM = preview.DEFAULT_DIM

#: Length of the last interval when the layer has a single key.
SINGLE_KEY_LENGTH = 12


def _editable(grease_pencil):
    try:
        drawing_io.check_editable(grease_pencil, "Grease Pencil data")
    except drawing_io.DrawingError as err:
        raise SessionError(str(err)) from None


# -- queries -----------------------------------------------------------------------

def has_stored_data(obj):
    """True when ``obj`` is a GP object carrying the extension's property (readable or not)."""
    return getattr(obj, "type", None) == 'GREASEPENCIL' and obj.data is not None and PROP in obj.data


def source_layer_name(obj, layer):
    """The source layer name of ``layer``: its own, or its source's when it is an output layer."""
    grease_pencil = check_object(obj)
    return ownership.source_of(grease_pencil, layer) or layer.name


def animated_layers(obj):
    """Names of the source layers of ``obj`` with a stored animation, in stored order.

    Raises StoredDataError when the stored layout itself is unreadable.
    """
    grease_pencil = check_object(obj)
    ids = layers.layer_ids(grease_pencil)
    out = []
    for _, entry in store.entries(grease_pencil):
        try:
            source = ownership.source_layer(grease_pencil, entry, ids)
        except ownership.OwnershipError:
            source = None
        name = source.name if source is not None else store.entry_name(entry)
        if name is not None:
            out.append(name)
    return out


@takes_layer(check=False)
def layer_notes(layer):
    """Notes about a layer's stored data to show (NaN values repaired on load, an
    edit of the stored property made outside the extension picked up); they
    stay until the next edit stores the data again."""
    return store.notes(layer.data, layer.key)


# -- animate, remove, refresh ---------------------------------------------------------

def animate_layer(obj, layer, cell_size=0.0, plane="FRONT"):
    """Create the animation of a layer from its keyframes; returns the model.

    Intervals start at the layer's source keys (every keyframe type but
    GENERATED); the last interval ends one previous-interval-length after
    the last key (:data:`SINGLE_KEY_LENGTH` frames with a single key). Each
    non-empty key drawing becomes one static embedding holding all its
    strokes (SPEC F1). ``cell_size`` 0 picks :func:`default_cell_size`.
    Creates the output layer ``'<name> (inbetweens)'`` directly above and
    applies the object's preview state to the new pair.

    Raises (changing nothing)
    -------------------------
    SessionError
        Not a GP object, unknown layer or plane, an output layer, a layer
        already animated, no keyframe, only empty key drawings, NaN/inf
        coordinates, a layer named like the output layer already in use.
    LatticeError (via SessionError message)
        The lattice would exceed the cell limit (use a larger cell size).
    """
    grease_pencil = check_object(obj)
    animated.forget(obj)
    name = layer if isinstance(layer, str) else getattr(layer, "name", None)
    source = grease_pencil.layers.get(name) if isinstance(name, str) else None
    if source is None:
        raise SessionError(f"'{obj.name}' has no layer '{name}'")
    if plane not in drawing_io.PLANES:
        raise SessionError(f"unknown drawing plane {plane!r}; use one of {', '.join(drawing_io.PLANES)}")
    _editable(grease_pencil)
    output.migrate(grease_pencil)
    items = store.entries(grease_pencil)
    ids = layers.layer_ids(grease_pencil)
    for k, e in items:
        store.check_entry(k, e)
        src, out = ownership.source_layer(grease_pencil, e, ids), ownership.output_layer(grease_pencil, e, ids)
        if src is not None and src == source:
            raise SessionError(f"layer '{name}' is already animated; remove its animation first")
        if out is not None and out == source:
            raise SessionError(f"layer '{name}' is the output layer of '{src.name if src else '?'}'; "
                               "animate the source layer instead")

    keys = [k for k in sync.source_keys(source)]
    if not keys:
        raise SessionError(f"layer '{name}' has no keyframe; draw key drawings first")
    drawings = sync.read_keys(source, [f for f, _, _ in keys], plane, name)
    if not any(s.n_points for s in drawings.values()):
        raise SessionError(f"every key drawing of layer '{name}' is empty; draw something first")
    frames = sorted(drawings)
    end = frames[-1] + (frames[-1] - frames[-2] if len(frames) > 1 else SINGLE_KEY_LENGTH)
    check_frames(frames + [end], f"the animation of layer '{name}'")
    h = float(cell_size) if cell_size else default_cell_size(list(drawings.values()))
    if not np.isfinite(h) or h <= 0:
        raise SessionError(f"the cell size must be a positive number, got {cell_size!r}")
    try:
        model = LayerAnimation.from_key_drawings(drawings, end, h, plane=plane)
    except TransientError as err:
        raise SessionError(f"layer '{name}': {err}") from None
    store.check_budget(grease_pencil, None, model)
    form = store.model_form(model)

    group = store.ensure_root(grease_pencil)
    created_root = len(group["layers"]) == 0 and not items
    key = store.new_key(grease_pencil)
    old_id = layers.layer_id(grease_pencil, source, ids)
    fields = {"name": name, "output": "", "plane": plane, "model": form,
              "source_id": ownership.own_source(grease_pencil, source), "output_id": 0,
              "baked": 0, "baked_range": [0, 0], "baked_token": "",
              "source_saved": 0, "source_opacity": float(source.opacity),
              "source_hide": int(source.hide), "source_render_saved": 0, "source_viewlayer": "",
              **sync.synced_fields(source, model)}
    tok = store.write_entry(grease_pencil, key, fields)
    entry = group["layers"][key]
    try:
        output.new_output(obj, entry, source)
    except TransientError:
        store.remove_entry(grease_pencil, key)
        layers.set_layer_id(grease_pencil, source, old_id)
        raise
    if created_root or group.get("preview") is None:
        store.set_fields(group, preview={"enabled": 1, "dim": preview.dim_preference()})
    store.remember(grease_pencil, key, tok, model, entry)
    preview.apply_stored(grease_pencil, entry)
    runtime.refresh_layer(AnimatedLayer(obj, key, entry, source, None), current_frame(), raise_errors=False,
                          model=model)
    sync.note_synced(grease_pencil, key, entry, source, model)
    sync.note_keys_read(grease_pencil, key, source, model, drawings)   # the next key check reads them in bulk
    return model


def remove_animation(obj, layer_name):
    """Remove the stored animation and the output layer; the source is untouched
    (its opacity, visibility and render view layer are restored if the preview
    changed them). Returns a sentence saying what was removed.

    Works on unreadable stored data too (that is the way to get rid of it):
    a broken root removes the whole property; entries that cannot be read,
    when ``layer_name`` names none, are removed. Data saved by a newer
    version of the extension is refused and left untouched. An output layer
    holding a key someone drew is kept (no longer owned, unlocked) and said so.
    """
    grease_pencil = check_object(obj)
    _editable(grease_pencil)
    animated.forget(obj)
    try:
        items = store.entries(grease_pencil)
    except store.NewerDataError as err:
        raise SessionError(f"{err}; it is left as it is") from None
    except StoredDataError as err:
        _forget_all(grease_pencil)
        del grease_pencil[PROP]
        given = output.release_orphans(grease_pencil)   # the layers keep what to give back
        said = f"Removed the unreadable stored animation data of '{obj.name}' ({err})"
        return said + (f"; layers {', '.join(repr(n) for n in given)} given back" if given else "")
    key, entry = ownership.find_entry(grease_pencil, layer_name)
    if entry is None:
        broken = [k for k, e in items if not _readable(k, e)]
        if not broken:
            raise SessionError(f"layer '{layer_name}' of '{obj.name}' is not animated; "
                               "animate it first")
        for k in broken:
            store.remove_entry(grease_pencil, k)
        _forget_all(grease_pencil)
        output.release_orphans(grease_pencil)
        return f"Removed {len(broken)} unreadable stored animation(s) of '{obj.name}'"
    try:
        source, out = ownership.pair(grease_pencil, entry)
    except ownership.OwnershipError:
        source, out = None, None
    if source is not None:
        preview.restore_source(source, entry)
        layers.set_layer_id(grease_pencil, source, 0)
    said = f"Removed the animation of '{layer_name}'"
    if out is not None and out != source:
        if store.int_field(entry, "baked") and source is not None and ownership.only_generated(out):
            kept = _clear_bake(obj, entry, source, out)
            if kept:
                said += f"; {kept}"
        drawn = [f for f, _ in ownership.foreign_frames(out)]
        name = out.name
        if not output.remove(grease_pencil, out):
            said += f"; its output layer '{name}' holds drawn keys (frames {brief(drawn)}) and was kept"
    try:
        kept = end_key.kept_sentence(*end_key.finish(grease_pencil, entry))   # an end key being edited: its layer goes too
        if kept:
            said += f"; {kept}"
    except TransientError:
        pass
    store.remove_entry(grease_pencil, key)
    output.release_orphans(grease_pencil)   # a layer the lookup could not tell apart
    store.invalidate(grease_pencil)
    state.clear_failure(grease_pencil, key)
    state.forget_live(grease_pencil, key)
    return said


def _readable(key, entry):
    try:
        store.check_entry(key, entry)
        store.parse(entry)
    except StoredDataError:
        return False
    return True


def _forget_all(grease_pencil):
    store.invalidate(grease_pencil)
    state.forget_live(grease_pencil)
    state.clear_failures(grease_pencil)


def refresh(obj, layer_name=None, frame=None):
    """Write the output drawing(s) for ``frame`` now (default: the scene's current frame).

    Also recreates a missing output layer, puts it back directly above its
    source and copies the source's display settings. With a layer name (or
    an :class:`AnimatedLayer` as ``obj``), failures raise; for all layers
    they are recorded (``layer_status``).
    """
    if isinstance(obj, AnimatedLayer):
        runtime.refresh_layer(obj, current_frame(frame))
        return
    grease_pencil = check_object(obj)
    f = current_frame(frame)
    if layer_name is not None:
        runtime.refresh_layer(resolve(obj, layer_name), f)
        return
    for key, entry in store.entries(grease_pencil):
        try:
            runtime.refresh_entry(obj, key, entry, f, full=True)
        except TransientError as err:
            runtime.pause(grease_pencil, key, entry, err)
            continue
        state.clear_failure(grease_pencil, key)


@takes_layer(check=False)
def layer_status(layer):
    """State of an animated layer for the panel.

    Returns
    -------
    dict
        ``error``: str or None (unreadable data, a paused preview, a missing
        source); ``paused``: the live preview is paused by a failure;
        ``baked``: the output holds a bake; ``stale_bake``: that bake no
        longer matches the model or the source keys; ``unsynced``:
        ``{'added': [frames], 'deleted': [frames]}`` source keys vs
        boundaries (frame numbers only, cheap; moves show as both);
        ``output_layer``: its name.
    """
    grease_pencil, key, entry = layer.data, layer.key, layer.entry
    layer_name = layer.name
    status = {"error": None, "paused": False, "baked": bool(store.int_field(entry, "baked")),
              "stale_bake": False, "unsynced": {"added": [], "deleted": []},
              "output_layer": store.str_field(entry, "output") or layers.output_layer_name(layer_name)}
    try:
        store.check_entry(key, entry)
        model = layer.model()
    except StoredDataError as err:
        status["error"] = str(err)
        status["paused"] = True
        return status
    paused = runtime.paused(grease_pencil, key, entry)
    if paused is not None:
        status["error"], status["paused"] = paused, True
    source = layer.source
    if layer.pair_error is not None:
        status["error"] = status["error"] or str(layer.pair_error)
        return status
    if source is None:
        status["error"] = status["error"] or f"the source layer '{layer_name}' is missing"
        return status
    added, deleted = sync.frame_sets(sync.source_keys(source), model)
    status["unsynced"] = {"added": added, "deleted": deleted}
    if status["baked"]:
        status["stale_bake"] = bool(added or deleted) or store.str_field(entry, "baked_token") != store.token(entry)
    return status


# -- preview ---------------------------------------------------------------------------

def preview_enabled(obj):
    """(enabled, dim) of the object's preview state."""
    return preview.state(check_object(obj))


def set_preview(obj, enabled, dim=None):
    """Preview on: output layers shown, sources dimmed in the viewport and kept out
    of renders; off: sources only (see :mod:`.preview`).

    ``dim`` (default: the add-on preference ``source_dim``, else
    :data:`DEFAULT_DIM`) multiplies each source layer's own opacity; 0 hides
    the sources. Turning the preview off restores each source's original
    opacity, visibility and render view layer exactly.
    """
    grease_pencil = check_object(obj)
    _editable(grease_pencil)
    preview.set_state(grease_pencil, enabled, preview.dim_preference() if dim is None else float(dim))


@takes_layer
def preview_model(layer, model, frame=None):
    """Show ``model`` (an edited copy, not stored) in the output layer at ``frame``.

    What a modal tool shows while the user drags; nothing is stored. The
    next refresh (:func:`refresh`, a frame change, the edit stored at
    confirm) writes the stored model again, so cancelling restores exactly.
    """
    if store.int_field(layer.entry, "baked") or layer.out is None:
        return
    model.validate()
    live = state.live(layer.data, layer.key, reset=False)
    output.write_frame(layer.out, model, current_frame(frame), layer.plane(model), live, None)
