# SPDX-License-Identifier: GPL-3.0-or-later
"""Per-layer runtime state of the Blender data side, kept in memory only.

Nothing here is saved or survives a restart; everything is keyed by
``(data-block uid, entry key)`` (:func:`uid`: ``session_uid``, stable for a
data-block while Blender runs):

- *status*: why a layer's preview is paused (:func:`record_failure`); a
  failure is kept until the stored token changes (an edit, undo, redo, file
  load), except ownership problems, which are retried at every update;
- *live records* (:class:`Live`): what the frame handler last wrote, so a
  frame already shown costs nothing;
- *synced records*: the source keys as last seen in sync with the
  boundaries (frame and drawing pointer), which tell a dope-sheet move from
  a delete plus an add (:mod:`..core.key_sync`);
- *held drawings*: per layer, the model's embeddings and, per key frame,
  the shape (positions, radii, offsets, as raw bytes) of the key drawing
  as last seen equal to what those embeddings hold, so checking a key
  drawing for edits is three bulk reads and one bytes comparison
  (:mod:`..core.key_drawings`, :func:`.sync.changed_key_drawings`); and which data-blocks the frame handler
  itself just wrote, and which layers an edit just stored and refreshed
  (their next depsgraph update is not an edit of the key drawings).
"""

import sys
import traceback

from ..core.errors import TransientError
from .drawing_io import WriteRecord
from .errors import MissingSourceError, OwnershipError

# (uid, key) -> {"error": str, "token": str or None, "retry": bool}
_STATUS = {}
# messages of failures that were not TransientErrors (see record_failure)
_UNEXPECTED = []
# (uid, key) -> Live
_LIVE = {}
# (uid, key) -> (token, ((frame, drawing pointer), ...))
_SYNCED = {}
# (uid, key) -> (model embeddings, {frame: shape record of the key drawing there}): the key
# drawings last seen equal to what those embeddings hold (:func:`.sync.changed_key_drawings`)
_DRAWINGS = {}
# uids of data-blocks the frame handler wrote since the last depsgraph update
_OWN_WRITES = set()
# (uid, key) -> signature of the source keys when an edit stored the layer (note_own_edit)
_OWN_EDITS = {}
# (uid, key) of the layers whose key drawings were last found agreeing with the model
_AGREED = set()


def uid(grease_pencil):
    """The identity of a GP data-block for in-memory state (``session_uid``)."""
    return getattr(grease_pencil, "session_uid", None) or grease_pencil.as_pointer()


def _k(grease_pencil, key):
    return (uid(grease_pencil), key)


def _drop(table, grease_pencil, key=None):
    u = uid(grease_pencil)
    for k in [k for k in table if k[0] == u and (key is None or k[1] == key)]:
        del table[k]


# -- live records -------------------------------------------------------------------

class Live:
    """What the handler last did for one animated layer, to skip repeated work.

    ``written``: (token, frame, plane, drawing pointer, hidden embedding ids)
    of the last write — the same again means the drawing already holds that
    frame; ``record``: the
    :class:`~.drawing_io.WriteRecord` of the live drawing (only changed
    values are sent); ``settings``: the source's display settings as last
    copied to the output layer; ``layers``: (layer identities, (source id,
    output id), source position, output position) as last found — the same
    identities in the same places mean the same two layers. Reset by every
    full refresh (edits, undo, redo, file load), so nothing survives a
    change the handler did not make.
    """

    __slots__ = ("written", "record", "settings", "layers")

    def __init__(self):
        self.written = None
        self.record = WriteRecord()
        self.settings = None
        self.layers = None


def live(grease_pencil, key, reset=False):
    """The :class:`Live` record of a layer (a fresh one with ``reset``)."""
    k = _k(grease_pencil, key)
    state = _LIVE.get(k)
    if state is None or reset:
        state = _LIVE[k] = Live()
    return state


def forget_live(grease_pencil=None, key=None):
    """Drop what the handler remembers of its writes (one layer, one data-block, or all)."""
    if grease_pencil is None:
        _LIVE.clear()
    else:
        _drop(_LIVE, grease_pencil, key)


# -- status -------------------------------------------------------------------------

def record_failure(grease_pencil, key, name, token, err):
    """Pause layer ``key`` (source ``name``) because of ``err``; printed once per token and message.

    An error that is not a :class:`~..core.errors.TransientError` is a bug:
    its traceback is printed and kept in :func:`unexpected_failures`.
    """
    k = _k(grease_pencil, key)
    message = str(err) or type(err).__name__
    old = _STATUS.get(k)
    if old is None or old["token"] != token or old["error"] != message:
        print(f"Transient Embeddings: layer '{name}' of '{grease_pencil.name}' paused: {message}",
              file=sys.stderr)
        if not isinstance(err, TransientError):
            traceback.print_exception(type(err), err, err.__traceback__, file=sys.stderr)
            _UNEXPECTED.append(f"{type(err).__name__}: {message}")
    _STATUS[k] = {"error": message, "token": token,
                  "retry": isinstance(err, (OwnershipError, MissingSourceError))}


def unexpected_failures():
    """Messages of failures that were not TransientErrors (bugs), oldest first."""
    return list(_UNEXPECTED)


def failure(grease_pencil, key, token):
    """The recorded failure message of a layer while it is still paused, else None."""
    k = _k(grease_pencil, key)
    st = _STATUS.get(k)
    if st is None:
        return None
    if st["token"] != token:
        del _STATUS[k]  # the stored data changed: try again
        return None
    return st["error"]


def skip(grease_pencil, key, token):
    """True while a layer is paused by a failure that is not retried at every update."""
    if not _STATUS or failure(grease_pencil, key, token) is None:
        return False
    return not _STATUS[_k(grease_pencil, key)]["retry"]


def clear_failure(grease_pencil, key):
    if _STATUS:
        _STATUS.pop(_k(grease_pencil, key), None)


def clear_failures(grease_pencil):
    """Forget the failures of every layer of one data-block."""
    _drop(_STATUS, grease_pencil)


# -- synced records -----------------------------------------------------------------------

def record_synced(grease_pencil, key, token, keys):
    """Remember ``keys`` [(frame, drawing pointer, type)] as in sync under ``token``."""
    _SYNCED[_k(grease_pencil, key)] = (token, tuple((f, p) for f, p, _ in keys))


def synced(grease_pencil, key):
    """((frame, drawing pointer), ...) last seen in sync, or None."""
    rec = _SYNCED.get(_k(grease_pencil, key))
    return None if rec is None else rec[1]


def forget_synced():
    """Undo, redo and file load replace every drawing: the records are meaningless."""
    _SYNCED.clear()
    _OWN_EDITS.clear()
    _AGREED.clear()


# -- key drawings the model holds (live key drawings) ---------------------------------------

def held_drawings(grease_pencil, key):
    """(embeddings, {frame: shape record}) of a layer's key drawings last seen equal to
    what those embeddings (a model's ``embeddings`` tuple) hold, or None."""
    return _DRAWINGS.get(_k(grease_pencil, key))


def record_held_drawings(grease_pencil, key, embeddings, records):
    """Remember that the key drawings of ``records`` ({frame: shape record}, the
    record naming the drawing pointer, the shown keys' Strokes and the shape) equal
    what ``embeddings`` hold there (kept by reference: immutable; an edit installs a
    new tuple and keeps the Strokes objects of the keys it leaves alone)."""
    _DRAWINGS[_k(grease_pencil, key)] = (embeddings, records)


def held_drawing(grease_pencil, key, frame):
    """The shape record of the key drawing at ``frame`` last seen equal, or None."""
    held = _DRAWINGS.get(_k(grease_pencil, key))
    return None if held is None else held[1].get(frame)


def held_records(grease_pencil):
    """The {frame: shape record} of every layer of ``grease_pencil`` (for the key
    hashes of an edit, :func:`.sync.synced_fields`, which compare the drawing again)."""
    u = uid(grease_pencil)
    return [records for (v, _), (_, records) in _DRAWINGS.items() if v == u]


def forget_held_drawings():
    _DRAWINGS.clear()


_FRAME_CHANGE = [False]


def begin_frame_change():
    """A frame change starts (``frame_change_pre``): the handler's writes are noted."""
    _FRAME_CHANGE[0] = True


def end_frame_change():
    """A frame change ended (``frame_change_post``): later updates are someone else's."""
    _FRAME_CHANGE[0] = False
    _OWN_WRITES.clear()
    _OWN_EDITS.clear()
    _AGREED.clear()


#: How many times the extension wrote a live output drawing (:func:`note_own_write`).
_WRITES = [0]


def note_own_write(grease_pencil):
    """The extension wrote the live output of ``grease_pencil``: during a frame change
    the depsgraph update before it ends is the frame handler's own; outside one,
    an edit that wrote it flags its update (:func:`note_own_edit`)."""
    _WRITES[0] += 1
    if _FRAME_CHANGE[0]:
        _OWN_WRITES.add(uid(grease_pencil))


def writes():
    """The count of live output writes so far (an edit compares it before and after)."""
    return _WRITES[0]


def note_agreed(grease_pencil, key, agreed):
    """The live key check of a layer found its key drawings agreeing with the model (or
    made it follow them): ``agreed`` True; it could not check them (keys out of sync,
    paused, a refused feed): False."""
    if agreed:
        _AGREED.add(_k(grease_pencil, key))
    else:
        _AGREED.discard(_k(grease_pencil, key))


def agreed(grease_pencil, key):
    """True when the layer's key drawings were last found agreeing with the model (an
    edit of it then keeps them agreeing: its own update need not check them)."""
    return _k(grease_pencil, key) in _AGREED


def note_own_edit(grease_pencil, key, signature):
    """An edit (outside a frame change) stored a layer and wrote its output, with the
    source keys then reading ``signature`` (:func:`.sync.key_signature`): the
    depsgraph update that write causes is the edit's own, like the frame
    handler's (:func:`take_own_edit`). Kept until that update, the end of a
    frame change, undo, redo or file load."""
    if not _FRAME_CHANGE[0]:
        _OWN_EDITS[_k(grease_pencil, key)] = signature


def take_own_edit(grease_pencil, key, signature):
    """True (once) when an edit stored the layer last and its source keys still read
    ``signature()`` (the same keys, drawings, point and stroke counts; read only
    when an edit was noted): the update is the edit's own and its key drawings
    agree with the model. Anything else (a stroke added or erased) makes the
    next check a full one."""
    noted = _OWN_EDITS.pop(_k(grease_pencil, key), None)
    return noted is not None and noted == signature()


def take_own_write(grease_pencil):
    """True (once) when the last update of ``grease_pencil`` was the frame handler's write."""
    u = uid(grease_pencil)
    if u in _OWN_WRITES:
        _OWN_WRITES.discard(u)
        return True
    return False


#: {data-block uid: layer count last seen by the depsgraph handler}
_LAYER_COUNTS = {}

#: {data-block uid: [layer names given back after a join]}, for the panel
_RELEASED = {}


def layers_added(grease_pencil):
    """True when ``grease_pencil`` has more layers than when last asked (an object
    joined into it) or is asked about for the first time."""
    u = uid(grease_pencil)
    n = len(grease_pencil.layers)
    before = _LAYER_COUNTS.get(u)
    _LAYER_COUNTS[u] = n
    return before is None or n > before


def note_released(grease_pencil, names):
    """Remember the layers given back after a join (see :func:`released`)."""
    _RELEASED.setdefault(uid(grease_pencil), []).extend(n for n in names if n not in
                                                         _RELEASED.get(uid(grease_pencil), ()))


def released(grease_pencil):
    """Names of the layers of ``grease_pencil`` given back after a join in this session."""
    return list(_RELEASED.get(uid(grease_pencil), ()))


def clear_all():
    """Forget everything (file load), a frame change left open by the file read
    included: its noted writes would swallow the artist's first update."""
    _LAYER_COUNTS.clear()
    _RELEASED.clear()
    _FRAME_CHANGE[0] = False
    _STATUS.clear()
    _LIVE.clear()
    _SYNCED.clear()
    _DRAWINGS.clear()
    _OWN_WRITES.clear()
    _OWN_EDITS.clear()
    _AGREED.clear()


# -- notes about a layer's stored data, and what calls kept rather than delete ---------

_NOTES = {}


def notes(grease_pencil, key):
    """Notes about a layer's stored data (repairs, hand edits picked up), shown until
    the next edit stores the data again (:func:`clear_notes`)."""
    return list(_NOTES.get((uid(grease_pencil), key), ()))


def clear_notes(grease_pencil, key):
    _NOTES.pop((uid(grease_pencil), key), None)


def add_note(grease_pencil, key, text):
    """Note ``text`` for the panel (printed once; kept until the next edit)."""
    _note(uid(grease_pencil), key, text)


def _note(uid, key, text):
    print(f"Transient Embeddings: {text}", file=sys.stderr)
    _NOTES.setdefault((uid, key), []).append(text)


#: Sentences saying what a call kept rather than delete (touched-up baked frames, strokes
#: drawn on the end-key layer), for the operator that made it to report (:func:`take_kept`).
_KEPT = []


def say_kept(grease_pencil, key, said):
    """Note ``said`` (when any) for the layer's panel and for the operator to report."""
    if said:
        add_note(grease_pencil, key, said)
        _KEPT.append(said)


def take_kept():
    """The sentences of what the calls since the last take kept rather than delete
    (each also a note of its layer, :func:`notes`); clears them."""
    said = list(_KEPT)
    _KEPT.clear()
    return said
