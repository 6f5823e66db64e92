# SPDX-License-Identifier: GPL-3.0-or-later
"""Live preview: the handlers that write inbetweens into output layers (SPEC F9).

The frame-change handler writes, for every Grease Pencil object of the scene
with a stored animation and every animated layer that is neither paused nor
baked, the strokes of the frame (``model.evaluate(frame)``) into the output
layer's one *live* keyframe drawing, which sits at the animation's first
boundary ``b0``: before ``b0`` nothing shows, at and after the end
``model.evaluate`` is empty so the drawing is cleared. The source layer is
never written.

Per frame the handler does as little as it can (SPEC §5, a frame update
<= 1 ms): nothing when the drawing already holds this frame of this model
(same token, frame, plane and drawing); otherwise one evaluate and a write
of the values that changed (:class:`~.drawing_io.WriteRecord`: positions
and radii within an interval); display settings are copied again only
when the source's read differently. Every non-handler refresh (edits,
undo, redo, load, :func:`refresh_entry` with ``full``) forgets all that.

Handlers never raise into Blender. A layer that fails is recorded once (its
reason, printed once to stderr, and shown by ``session.layer_status``) and
paused; it resumes as soon as its stored token changes (an edit, undo,
redo, file load). ``load_post`` forgets every cache and refreshes,
``undo_post``/``redo_post`` refresh so the output matches the restored model.

Facts (bpy 5.0.1 and 5.3.0, checked by tests/blender/test_session.py):

- ``frame_change_pre`` runs for ``scene.frame_set`` and for every frame of a
  headless ``bpy.ops.render.render(animation=True)``; writes to the original
  data there are seen by the render of that frame.
- Everything (layers, frames, drawings) is re-fetched by name and frame
  number in each call; nothing survives undo or load.
"""

import sys
import traceback

import bpy
from bpy.app.handlers import persistent

from ..core.errors import TransientError
from . import drawing_io, layers, ownership, store
from .errors import SessionError
from .ownership import GENERATED

# (data uid, entry key) -> {"error": str, "token": str or None, "retry": bool}
_STATUS = {}
# messages of failures that were not TransientErrors (see record_failure)
_UNEXPECTED = []
# (data uid, entry key) -> _Live: what the handler last wrote for a layer
_LIVE = {}
_busy = False


class _Live:
    """What the handler last did for one animated layer, to skip repeated work.

    ``written``: (token, frame, plane, drawing pointer) of the last write — the
    same again means the drawing already holds that frame; ``record``: the
    :class:`~.drawing_io.WriteRecord` of the live drawing (only changed
    values are sent); ``settings``: the source's display settings as last
    copied to the output layer. Reset by every full refresh (edits, undo,
    redo, file load), so nothing survives a change the handler did not make.
    """

    __slots__ = ("written", "record", "settings")

    def __init__(self):
        self.written = None
        self.record = drawing_io.WriteRecord()
        self.settings = None


def _live(grease_pencil, key, reset=False):
    k = _skey(grease_pencil, key)
    state = _LIVE.get(k)
    if state is None or reset:
        state = _LIVE[k] = _Live()
    return state


def forget_live(grease_pencil=None, key=None):
    """Drop what the handler remembers of its writes (one layer, one data-block, or all)."""
    if grease_pencil is None:
        _LIVE.clear()
        return
    uid = store._uid(grease_pencil)
    for k in [k for k in _LIVE if k[0] == uid and (key is None or k[1] == key)]:
        del _LIVE[k]


# -- status ---------------------------------------------------------------------

def _skey(grease_pencil, key):
    return (store._uid(grease_pencil), key)


def record_failure(grease_pencil, key, entry, err):
    """Pause a layer because of ``err`` (printed once per token and message).

    An error that is not a :class:`~..core.errors.TransientError` is a bug:
    its traceback is printed and it is kept in :func:`unexpected_failures`.
    Ownership problems (a key drawn in the output layer, a missing source)
    are retried at every update, so the preview resumes once they are fixed.
    """
    k = _skey(grease_pencil, key)
    tok = store.token(entry) if hasattr(entry, "get") else None
    message = str(err) or type(err).__name__
    old = _STATUS.get(k)
    if old is None or old["token"] != tok or old["error"] != message:
        name = store.entry_name(entry) if entry is not None else key
        print(f"Transient Embeddings: layer '{name}' of '{grease_pencil.name}' paused: {message}",
              file=sys.stderr)
        if not isinstance(err, TransientError):
            traceback.print_exception(type(err), err, err.__traceback__, file=sys.stderr)
            _UNEXPECTED.append(f"{type(err).__name__}: {message}")
    _STATUS[k] = {"error": message, "token": tok,
                  "retry": isinstance(err, (ownership.OwnershipError, MissingSourceError))}


def unexpected_failures():
    """Messages of failures that were not TransientErrors (bugs), oldest first."""
    return list(_UNEXPECTED)


def failure(grease_pencil, key, entry):
    """The recorded failure message of a layer while it is still paused, else None."""
    st = _STATUS.get(_skey(grease_pencil, key))
    if st is None:
        return None
    if st["token"] != (store.token(entry) if hasattr(entry, "get") else None):
        del _STATUS[_skey(grease_pencil, key)]  # the stored data changed: try again
        return None
    return st["error"]


def _skip(grease_pencil, key, entry):
    """True while a layer is paused by a failure that is not retried at every update."""
    if failure(grease_pencil, key, entry) is None:
        return False
    return not _STATUS[_skey(grease_pencil, key)]["retry"]


def clear_failure(grease_pencil, key):
    _STATUS.pop(_skey(grease_pencil, key), None)


def clear_failures(grease_pencil):
    """Forget the failures of every layer of one data-block."""
    uid = store._uid(grease_pencil)
    for k in [k for k in _STATUS if k[0] == uid]:
        del _STATUS[k]


def clear_all():
    _STATUS.clear()
    _LIVE.clear()


# -- output layer ------------------------------------------------------------------

def output_layer(grease_pencil, entry):
    """The output layer of an entry, found by identity (see :mod:`.ownership`), or None."""
    return ownership.output_layer(grease_pencil, entry)


def ensure_output(obj, entry, source, full=False, state=None, out=None):
    """The output layer of an entry, created (without operators) if missing, checked.

    ``out`` is the output layer found by identity (None: look it up; missing:
    a new one is made, never an existing layer adopted). Raises
    :class:`~.ownership.OwnershipError` before anything is written when the
    layer holds a frame that is not ``GENERATED``. Display settings are
    copied from the source (assignments only where they differ), so an
    animated source transform or opacity is followed; while the preview dims
    the source, the output gets the source's original opacity, and it renders
    in the view layer the source renders in when not hidden from renders.
    ``full`` also puts the output directly above the source and locks it
    (done on every refresh, i.e. after every edit). With a handler ``state``
    and not ``full``, the copy (~20 us) is skipped while the source's
    settings read (~6 us) as they were at the last copy.
    """
    grease_pencil = obj.data
    if out is None:
        out = output_layer(grease_pencil, entry)
    if out is None:
        drawing_io.check_editable(grease_pencil, "Grease Pencil data")
        out = ownership.new_output(obj, entry, source)
        full = True
    ownership.check_output(out, source)
    if full:
        if not layers.is_directly_above(out, source):
            layers.move_layer_above(grease_pencil, out, source)
        if not out.lock:
            out.lock = True
    saved = store.int_field(entry, "source_saved")
    signature = None
    if state is not None:
        signature = (out.as_pointer(), saved, entry.get("source_opacity"),
                     entry.get("source_viewlayer"), layers.display_signature(source))
        if not full and signature == state.settings:
            return out
        state.settings = None
    layers.copy_layer_settings(source, out, obj, skip=("opacity", "viewlayer_render"))
    opacity = store.float_field(entry, "source_opacity", source.opacity) if saved else source.opacity
    if out.opacity != opacity:
        out.opacity = opacity
    viewlayer = ownership.source_viewlayer(source, entry)
    if out.viewlayer_render != viewlayer:
        out.viewlayer_render = viewlayer
    if state is not None:
        state.settings = signature
    return out


def _live_drawing(out, model, fix=True):
    """(drawing, fixed): the drawing of the live keyframe at ``b0`` (the only frame
    of the layer); ``fixed`` when frames had to be removed, moved or created."""
    b0 = model.boundaries[0]
    frames = out.frames
    if len(frames) == 1:
        frame = frames[0] if hasattr(frames, "__getitem__") else next(iter(frames))
        if frame.frame_number == b0 and frame.drawing is not None:
            return frame.drawing, False
    if not fix:
        return None, False
    return _fix_live_frames(out, b0), True


def _fix_live_frames(out, b0):
    """Keep one frame at ``b0`` (``check_output`` has made sure all are GENERATED)."""
    frames = out.frames
    drawing_io.check_editable(out, "layer")
    numbers = [f.frame_number for f in frames]
    keep = None
    for n in numbers:
        if keep is None and layers.frame_at(out, n) is not None:
            keep = n
        else:
            frames.remove(n)
    if keep is None:
        return layers.ensure_drawing(out, b0, GENERATED)
    if keep != b0:
        with layers.unlocked(out):
            frames.move(keep, b0)
    return layers.ensure_drawing(out, b0, GENERATED)


def write_frame(out, model, frame, plane, state=None, token=None):
    """Write the strokes of ``frame`` into the live drawing of ``out``.

    With a handler ``state`` (see :class:`_Live`) and the stored ``token``:
    nothing is evaluated or written when the drawing already holds this
    frame of this model, and otherwise only the values that changed are
    written (:class:`~.drawing_io.WriteRecord`).
    """
    drawing, fixed = _live_drawing(out, model)
    if state is None:
        if frame >= model.boundaries[0]:  # before b0 the live key is not shown yet
            drawing_io.write_drawing(drawing, model.evaluate(frame), plane)
        return
    if fixed:
        state.record.clear()
    done = (token, frame, plane, drawing.as_pointer())
    if token is not None and state.written == done:
        return
    state.written = None
    if frame >= model.boundaries[0]:
        drawing_io.write_drawing(drawing, model.evaluate(frame), plane, record=state.record)
    state.written = done


class MissingSourceError(SessionError):
    """The source layer of an animation is gone (retried: undo may bring it back)."""


def missing_source_error(entry):
    name = store.entry_name(entry)
    return MissingSourceError(f"the source layer '{name}' of an animation is missing; "
                        "undo its removal or remove its animation")


def refresh_entry(obj, key, entry, frame, full=True):
    """Load, check and place the output layer and write ``frame``; raises on failure.

    Both layers are found by identity; a renamed source or output is followed
    (:func:`.ownership.resolve`). ``full`` (every refresh but the frame
    handler's) also re-places the output layer, copies every display setting
    and rewrites the whole drawing, forgetting what the handler remembered
    of its last write.
    """
    grease_pencil = obj.data
    source, out = ownership.pair(grease_pencil, entry)
    if source is None:
        raise missing_source_error(entry)
    if full or source.name != entry.get("name") or (out is not None and out.name != entry.get("output")):
        ownership.resolve(grease_pencil, entry, source, out)
    model = store.load(grease_pencil, key, entry)
    state = _live(grease_pencil, key, reset=full)
    out = ensure_output(obj, entry, source, full=full, state=state, out=out)
    if store.int_field(entry, "baked"):
        state.written = None
        state.record.clear()
        return model
    write_frame(out, model, frame, store.str_field(entry, "plane") or model.plane, state,
                store.token(entry))
    return model


def _objects(scene):
    """GP objects of the scene with a stored animation, one per data-block."""
    seen = set()
    for obj in scene.objects:
        if obj.type != 'GREASEPENCIL':
            continue
        grease_pencil = obj.data
        if grease_pencil is None or store.PROP not in grease_pencil:
            continue
        uid = store._uid(grease_pencil)
        if uid in seen:
            continue
        seen.add(uid)
        yield obj


def update_scene(scene, frame=None, full=False):
    """Write every live animated layer of ``scene`` at ``frame`` (never raises)."""
    frame = scene.frame_current if frame is None else frame
    for obj in _objects(scene):
        update_object(obj, frame, full=full)


def update_object(obj, frame, full=False, only_key=None):
    """Write the live layers of one object (never raises; failures pause layers)."""
    grease_pencil = obj.data
    try:
        items = store.entries(grease_pencil)
    except TransientError as err:
        record_failure(grease_pencil, "", None, err)
        return
    except Exception as err:  # noqa: BLE001 - a handler must not raise
        record_failure(grease_pencil, "", None, err)
        return
    clear_failure(grease_pencil, "")
    for key, entry in items:
        if only_key is not None and key != only_key:
            continue
        if not hasattr(entry, "get") or store.int_field(entry, "baked"):
            if not hasattr(entry, "get"):
                record_failure(grease_pencil, key, None, SessionError("a stored layer entry is not a group"))
            continue
        if _skip(grease_pencil, key, entry):
            continue
        try:
            refresh_entry(obj, key, entry, frame, full=full)
            clear_failure(grease_pencil, key)
        except Exception as err:  # noqa: BLE001 - a handler must not raise
            record_failure(grease_pencil, key, entry, err)


# -- handlers -----------------------------------------------------------------------

@persistent
def on_frame_change(scene, depsgraph=None):
    global _busy
    if _busy:
        return
    _busy = True
    try:
        update_scene(scene)
    except Exception as err:  # noqa: BLE001
        print(f"Transient Embeddings: frame update failed: {err}", file=sys.stderr)
    finally:
        _busy = False


@persistent
def on_load(*_args):
    store.invalidate()
    clear_all()
    from . import sync
    sync.forget()
    _migrate_all()
    _refresh_all(full=True)


@persistent
def on_undo_redo(*_args):
    from . import sync
    sync.after_undo()
    _verify_all()
    _refresh_all(full=True)


def _migrate_all():
    """Upgrade layout-1 stored data of every GP data-block (never raises)."""
    for grease_pencil in bpy.data.grease_pencils:
        try:
            if store.PROP in grease_pencil:
                ownership.migrate(grease_pencil)
        except Exception as err:  # noqa: BLE001 - a handler must not raise
            print(f"Transient Embeddings: '{grease_pencil.name}' not upgraded: {err}", file=sys.stderr)


def _verify_all():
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
        except Exception:  # noqa: BLE001 - a handler must not raise
            continue


def _refresh_all(full):
    global _busy
    if _busy:
        return
    _busy = True
    try:
        scene = bpy.context.scene
        if scene is not None:
            update_scene(scene, full=full)
    except Exception as err:  # noqa: BLE001
        print(f"Transient Embeddings: refresh failed: {err}", file=sys.stderr)
    finally:
        _busy = False


def _handler_table():
    from . import sync
    h = bpy.app.handlers
    return ((h.frame_change_pre, on_frame_change), (h.load_post, on_load),
            (h.undo_post, on_undo_redo), (h.redo_post, on_undo_redo),
            (h.depsgraph_update_post, sync.on_depsgraph_update))


def _same(a, b):
    return getattr(a, "__module__", None) == getattr(b, "__module__", None) and \
        getattr(a, "__name__", None) == getattr(b, "__name__", None)


def register():
    """Add the handlers (idempotent; replaces stale copies from a reload of the module)."""
    for lst, fn in _handler_table():
        for old in [f for f in lst if _same(f, fn)]:
            lst.remove(old)
        lst.append(fn)


def unregister():
    """Remove the handlers (idempotent)."""
    for lst, fn in _handler_table():
        for old in [f for f in lst if _same(f, fn)]:
            lst.remove(old)


def handlers_registered():
    """True when every handler of this module is installed."""
    return all(any(f is fn for f in lst) for lst, fn in _handler_table())
