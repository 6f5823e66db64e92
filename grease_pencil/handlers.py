# SPDX-License-Identifier: GPL-3.0-or-later
"""Every ``bpy.app.handlers`` entry of the extension, in one place (the top of the data side).

- ``frame_change_pre`` → :func:`.runtime.update_scene`: the live output of
  every animated layer (SPEC F9). Runs for ``scene.frame_set`` and for every
  frame of a headless ``render.render(animation=True)``; writes to the
  original data there are seen by the render of that frame.
- ``load_pre`` → the callbacks of :func:`subscribe_before_load` (modal tools give
  back their draw handlers and overlay claims).
- ``load_post`` → caches forgotten (a frame change the file read left open
  included), layout-1 files migrated, the keys in sync recorded (as after
  undo), full refresh.
- ``undo_post``/``redo_post`` → synced records forgotten, hand edits of the
  stored property picked up, dope-sheet moves pushed before their retime
  retimed (:func:`.live_keys.retime_moved_keys`, by the record stored in the
  entry), key drawings followed, full refresh (the output matches the
  restored model).
- ``depsgraph_update_post`` → keys moved in the dope sheet retime their
  boundaries, keyframe types changed there turn breakdowns into keys and
  back, and edited key drawings feed the model (:func:`.live_keys.follow`),
  only when an animated GP data-block was updated and not for the frame
  handler's own writes nor an edit's own (:func:`.state.take_own_edit`);
  a data-block that gained layers (an object joined into it) gives back the
  layers whose animation stayed with the other object
  (:func:`.runtime.release_joined`).
- subscribers (:func:`subscribe`): the interface's callbacks, called after
  each of the events above (and ``frame_change_post``); they replace
  handlers of their own.

Handlers never raise into Blender; what fails is printed and, for a layer,
recorded by :mod:`.state` (the panel shows it).
"""

import sys

import bpy
from bpy.app.handlers import persistent

from . import animated, live_keys, runtime, state, store, sync

_busy = False
_SUBSCRIBERS = []


def subscribe(callback):
    """Call ``callback()`` after every frame change, depsgraph update, undo, redo and load."""
    if callback not in _SUBSCRIBERS:
        _SUBSCRIBERS.append(callback)


def unsubscribe(callback):
    while callback in _SUBSCRIBERS:
        _SUBSCRIBERS.remove(callback)


_BEFORE_LOAD = []


def subscribe_before_load(callback):
    """Call ``callback()`` before a file loads (``load_pre``): what the interface and
    the running tools hold of the old file goes (e.g. a modal tool's draw handler)."""
    if callback not in _BEFORE_LOAD:
        _BEFORE_LOAD.append(callback)


def unsubscribe_before_load(callback):
    while callback in _BEFORE_LOAD:
        _BEFORE_LOAD.remove(callback)


@persistent
def on_load_pre(*_args):
    for callback in list(_BEFORE_LOAD):
        try:
            callback()
        except Exception as err:  # noqa: BLE001 - a handler must not raise
            print(f"Transient Embeddings: release before load failed: {err}", file=sys.stderr)


def _notify():
    for callback in list(_SUBSCRIBERS):
        try:
            callback()
        except Exception as err:  # noqa: BLE001 - a handler must not raise
            print(f"Transient Embeddings: interface refresh failed: {err}", file=sys.stderr)


def _guarded(what, fn, *args, **kwargs):
    """Run ``fn`` unless a handler of this module is already running (our own writes)."""
    global _busy
    if _busy:
        return
    _busy = True
    try:
        fn(*args, **kwargs)
    except Exception as err:  # noqa: BLE001 - a handler must not raise
        print(f"Transient Embeddings: {what} failed: {err}", file=sys.stderr)
    finally:
        _busy = False


def _refresh_all():
    scene = bpy.context.scene
    if scene is not None:
        runtime.update_scene(scene, full=True)


@persistent
def on_frame_change(scene, depsgraph=None):
    state.begin_frame_change()
    runtime.forget_shown()
    _guarded("frame update", runtime.update_scene, scene)


@persistent
def on_frame_change_post(*_args):
    state.end_frame_change()
    try:
        with animated.one_call():
            _notify()     # the interface may reuse what the frame handler found (runtime.shown_layer)
    finally:
        runtime.forget_shown()


@persistent
def on_load(*_args):
    runtime.forget_shown()
    store.invalidate()
    state.clear_all()
    runtime.migrate_all()
    with animated.one_call():     # each animated layer resolved once for the handler
        _guarded("refresh", _after_load)
        _notify()


def _after_load():
    """As after undo, the keys in sync are recorded by drawing pointer
    (:func:`.sync.pending_moves`), so the first dope-sheet move of the session is
    told from a delete plus an add like any later one (a file from before the
    stored record, :data:`.sync.FIELD`, has nothing else). Loading edits nothing."""
    scene = bpy.context.scene
    if scene is not None:
        for obj in runtime.animated_objects(scene):
            sync.pending_moves(obj)
    _refresh_all()


def _after_undo():
    """Undo and redo may bring back keys moved in the dope sheet and a key drawing the
    restored model does not follow yet (an undo step pushed before the live update
    ran): the moves are retimed as they were then (the record stored in the entry,
    :data:`.sync.FIELD`, into the same stored state) and the drawing is the truth."""
    scene = bpy.context.scene
    if scene is not None:
        for obj in runtime.animated_objects(scene):
            found = live_keys.layers_of(obj)    # each animated layer resolved once for the update
            live_keys.retime_moved_keys(obj, found)   # a dope-sheet move pushed before its retime
            live_keys.follow_key_types(obj, found)    # a keyframe type change pushed before it was followed
            live_keys.follow_key_drawings(obj, found)
    _refresh_all()


@persistent
def on_undo_redo(*_args):
    runtime.forget_shown()
    state.forget_live()          # drawings restored, maybe at the same address: write them whole
    state.forget_synced()
    state.forget_held_drawings()
    runtime.verify_all()
    with animated.one_call():
        _guarded("refresh", _after_undo)
        _notify()


def _follow_updates(scene, depsgraph):
    updated = sync.updated_data(depsgraph)
    for data in updated.values():
        if state.layers_added(data):      # an object joined into it, or first seen
            runtime.release_joined(data)
    for data in sync.updated_grease_pencils(depsgraph, updated).values():
        if state.take_own_write(data):
            continue   # the frame handler's own write of the output layer
        obj = sync.owner(scene, data)
        if obj is not None:
            live_keys.follow(obj, depsgraph)   # not the layers an edit just stored (its own write);
            # the key check reads the depsgraph's evaluated copy (no un-sharing from the undo step)


@persistent
def on_depsgraph_update(scene, depsgraph):
    if _busy:
        return
    runtime.forget_shown()
    with animated.one_call():
        _guarded("key sync", _follow_updates, scene, depsgraph)
        _notify()


def _table():
    h = bpy.app.handlers
    return ((h.frame_change_pre, on_frame_change), (h.frame_change_post, on_frame_change_post),
            (h.load_pre, on_load_pre), (h.load_post, on_load), (h.undo_post, on_undo_redo), (h.redo_post, on_undo_redo),
            (h.depsgraph_update_post, on_depsgraph_update))


def _same(a, b):
    return getattr(a, "__module__", None) == getattr(b, "__module__", None) and \
        getattr(a, "__name__", None) == getattr(b, "__name__", None)


def register():
    """Add the handlers (idempotent; replaces stale copies from a reload of the module)."""
    for lst, fn in _table():
        for old in [f for f in lst if _same(f, fn)]:
            lst.remove(old)
        lst.append(fn)


def unregister():
    """Remove the handlers (idempotent)."""
    for lst, fn in _table():
        for old in [f for f in lst if _same(f, fn)]:
            lst.remove(old)


def handlers_registered():
    """True when every handler of this module is installed."""
    return all(any(f is fn for f in lst) for lst, fn in _table())


__all__ = ["subscribe", "unsubscribe", "subscribe_before_load", "unsubscribe_before_load", "on_load_pre", "register", "unregister", "handlers_registered",
           "on_frame_change", "on_load", "on_undo_redo", "on_depsgraph_update"]
