# SPDX-License-Identifier: GPL-3.0-or-later
"""Where the animation of a layer is stored: a custom property on the GP data-block.

This is the one file that reads and writes the stored model (SPEC §3:
"persisting the model as custom properties on the GP data-block") and the
one cache of loaded models.

Layout
------
``grease_pencil_data["transient_embeddings"]`` (:data:`PROP`)::

    {"version": 4,
     "preview": {"enabled": 0/1, "dim": float},
     "layers": {"L0": ENTRY, "L1": ENTRY, ...}}
    ENTRY = {"name": str,              # source layer name (follows renames)
             "output": str,            # output layer name (display only)
             "source_id": int,         # identities of the two layers (ownership.py);
             "output_id": int,         #   0: none (the layer is gone)
             "plane": "FRONT" | "SIDE" | "TOP",
             "token": str,             # new random hex string at every save
             "model": MODEL,           # core.storage.to_dict form, encoded, embeddings packed (below)
             "baked": 0/1, "baked_range": [a, b], "baked_token": str,
             "baked_sums": [int32, ...],  # one checksum per baked frame (bake.py: touch-ups)
             "source_saved": 0/1, "source_opacity": float, "source_hide": 0/1,
             "source_render_saved": 0/1, "source_viewlayer": str,  # preview bookkeeping
             "display": {"hidden": [id, ...], "solo": id},   # hide / solo (display.py)
             "end_key_edit": {"layer_id", "embedding", "frame", "name"},  # end_key.py
             "synced_keys": [frame, hash, ...]}  # keys last in sync (sync.py)

Every field is one row of :data:`.fields.FIELDS` (its type, whether an edit
carries it, the room that writes it, the layout that added it).

Layout 1 (files of 0.1) had no identities; layout 2 (0.2) kept them in a
``LAYER``-domain attribute, which Blender's object join corrupts; layout 3
keeps them in the layers' tags (:mod:`.layers`). :func:`.ownership.migrate`
upgrades both in place when such a file loads (an older extension refuses
a newer layout rather than misreading it). Layout 4 stores MODEL's
embeddings packed: ``model.embeddings`` is the group ``{"__list__": 1,
"e<id>": PACKED, ...}`` (in the model's order), each PACKED five ID
properties (:func:`pack`: a JSON text and one float32, float64 and int32
array) instead of the ~80 groups and arrays of the plain tree. Blender
allocates and copies every ID property of the data-block each time it
re-evaluates it (every frame the handler writes; at 128 keys ~10,000
properties cost ~3.5 ms, one array of the same 10 MB 0.5 ms), and an edit
then replaces only the embeddings it changed (:func:`write_entry`), which
Blender's undo shares with the step before. Layout-3 entries (a list of
plain trees) are read as they are and packed by their next edit. Every field is checked for
its type (:func:`check_entry`) before any is used, so a hand-edited or
corrupted entry gives a :class:`StoredDataError` naming its path.

Layers live under generated keys (``L0``, ``L1``...) with their name inside
the entry, not under their name: ID-property names are limited to 63 bytes
while layer names are not, and a rename then touches one string.

Encoding of MODEL (:func:`encode` / :func:`decode`): dicts become groups,
lists (and numpy arrays) of numbers become numeric ID-property arrays.
Float arrays whose every value is a float32 (key strokes read from
drawings: positions, depth, radius, opacity) are stored as float32 arrays,
the others as doubles; both read back as the same float64 values, bit for
bit. Half the bytes matters beyond file size: Blender copies the whole
data-block, custom properties included, every time it re-evaluates it —
on every frame the handler writes. Integer arrays are 32-bit, so an
integer outside int32 is refused with :class:`StoreError` rather than
stored wrong. Lists of lists/dicts become
ID-property lists (which hold numbers or groups, not strings, and not both:
:func:`write_entry` turns Blender's TypeError into :class:`StoreError`).
``None`` (which ID properties cannot hold) is stored as the group
``{"__none__": 1}``; booleans as 0/1. An empty list becomes an
empty int array and reads back as ``[]``. Checked on bpy 5.0.1 and 5.3.0:
every value round-trips exactly (tests/blender/test_store.py).

Cache
-----
:func:`load` keeps up to :data:`CACHE_DEPTH` models per (data-block
``session_uid``, entry key), keyed by token. A cached model is used only
when its token is the stored one, so undo, redo and file load (which bring
back other tokens) are picked up, and undoing then redoing an edit reuses
both models without parsing. Failures are cached too (by token), so
unreadable data is parsed once, not on every frame. Code that edits the
property in place without changing the token must call :func:`invalidate`.

:func:`model_form` keeps the encoded forms of the last :data:`FORM_CACHE`
embeddings and key stroke sets it stored, more for a model of many
embeddings (by identity: they are immutable), so an edit encodes only the
parts it replaced.

Each cached model comes with a record of what was stored when it was
written or parsed (:func:`stored_check`), which :func:`verified` compares
with what is stored before an edit and after undo: each packed embedding's
arrays byte for byte against a copy (one ``memcmp`` each), the rest of the
model by checksum. The embeddings an edit leaves alone keep the records
of the forms they were stored from, so recording a write reads only what
it changed, and the records of one layer's states share what they hold
alike (memory: about one copy of the stored embeddings per layer, plus
what the edits of the cached states changed).
"""

import hashlib
import secrets
import sys
from collections import OrderedDict

import numpy as np

from ..core import storage
from ..core.errors import StorageError
from ..core.strokes import Strokes
from . import state, store_check
from .encoding import MAX_DEPTH, MAX_NODES, _LIST, _model_values, declared_view, decode, encode, listed, pack  # noqa: F401
from .errors import NewerDataError, StoreError, StoredDataError
from .fields import FIELDS, PROP, Field, check_entry, float_field, int_field, str_field  # noqa: F401
from .state import _note, add_note, clear_notes, notes, say_kept, take_kept  # noqa: F401 (the layers' notes)
from .store_check import model_digest  # noqa: F401 (older layouts' check; tests read it)

#: Version of the layout above (the model inside has its own schema number).
#: Layout 4 stores each embedding packed (:func:`pack`) under ``model.embeddings``.
VERSION = 4
#: Models kept per layer (undo/redo steps served from memory).
CACHE_DEPTH = 8


# -- the property --------------------------------------------------------------

def root(grease_pencil):
    """The stored group, or None."""
    return grease_pencil.get(PROP)


def _check_root(group, name):
    if group is None:
        return None
    if not hasattr(group, "keys") or not hasattr(group, "get"):
        raise StoredDataError(PROP, f"the stored data of '{name}' is not a Transient Embeddings "
                                    f"layout (a {type(group).__name__}, not a group)")
    version = group.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version > VERSION:
        raise NewerDataError(f"{PROP}.version", f"layout {version} was saved by a newer Transient "
                                                f"Embeddings (this one reads up to {VERSION}); "
                                                "update the extension")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise StoredDataError(f"{PROP}.version", f"missing or not a positive integer ({version!r})")
    if "layers" not in group or not hasattr(group["layers"], "keys"):
        raise StoredDataError(f"{PROP}.layers", "missing or not a group")
    return group


def layout_version(grease_pencil):
    """The layout version of the stored property (0 when there is none or it is unreadable)."""
    group = root(grease_pencil)
    version = group.get("version") if hasattr(group, "get") else None
    return version if isinstance(version, int) and not isinstance(version, bool) else 0


def set_layout_version(grease_pencil, version):
    root(grease_pencil)["version"] = int(version)


def carried_fields(entry):
    """{field: plain value} of an entry's fields an edit carries into its next
    version (:data:`FIELDS` with ``carried``; not the model, token or bake checksums)."""
    return {k: decode(entry[k]) for k, f in FIELDS.items() if f.carried and k in entry}


def entries(grease_pencil):
    """[(key, entry group)] of the stored layers; raises StoredDataError on a broken layout."""
    group = _check_root(root(grease_pencil), grease_pencil.name)
    if group is None:
        return []
    n = len(group["layers"])
    if n > storage.LIMITS["layers"]:
        raise StoredDataError(f"{PROP}.layers", f"{n:,} animated layers, above the limit of "
                                                f"{storage.LIMITS['layers']:,} a Grease Pencil "
                                                "data-block may hold")
    out = []
    for key in group["layers"].keys():
        entry = group["layers"][key]
        out.append((key, entry))
    return out


def entry_name(entry):
    """The source layer name of an entry, or None when the entry is not a group with a name."""
    if not hasattr(entry, "get"):
        return None
    name = entry.get("name")
    return name if isinstance(name, str) else None


def find_entry(grease_pencil, layer_name):
    """(key, entry) whose stored source name is ``layer_name``, or (None, None).

    By the stored name only; :func:`.ownership.find_entry` finds an entry by
    its source layer's identity (renamed sources included).
    """
    for key, entry in entries(grease_pencil):
        if entry_name(entry) == layer_name:
            return key, entry
    return None, None


def entry_by_key(grease_pencil, key):
    """The entry stored under ``key`` (re-fetched: writes replace entries), or None."""
    group = _check_root(root(grease_pencil), grease_pencil.name)
    return group["layers"].get(key) if group is not None else None


def token(entry):
    t = entry.get("token") if hasattr(entry, "get") else None
    return t if isinstance(t, str) else None


def new_token():
    return secrets.token_hex(8)


def ensure_root(grease_pencil):
    group = grease_pencil.get(PROP)
    if group is None:
        grease_pencil[PROP] = {"version": VERSION, "preview": {"enabled": 0, "dim": 0.0}, "layers": {}}
        group = grease_pencil[PROP]
    _check_root(group, grease_pencil.name)
    return group


def new_key(grease_pencil):
    layers = ensure_root(grease_pencil)["layers"]
    i = 0
    while f"L{i}" in layers:
        i += 1
    return f"L{i}"


#: Encoded forms kept for the next store: embeddings and key stroke sets (most
#: recent last; the embeddings' records and counts too). :func:`model_form`
#: keeps more for a model of many embeddings: all of its own, each with its
#: key stroke sets (at 128 keys, 127 embeddings hold 254).
FORM_CACHE = 256
_FORMS = OrderedDict()   # id(object) -> (object, encoded form)
_NO_STROKES = Strokes.empty()


def _cached_form(obj):
    slot = _FORMS.get(id(obj))
    return slot[1] if slot is not None and slot[0] is obj else None


def _remember_form(obj, form):
    _FORMS[id(obj)] = (obj, form)
    _FORMS.move_to_end(id(obj))


class _ModelView:
    """What :func:`..core.storage.to_dict` reads of a model, with some embeddings only."""

    __slots__ = ("plane", "next_id", "boundaries", "embeddings")

    def __init__(self, model, embeddings):
        self.plane, self.next_id, self.boundaries = model.plane, model.next_id, model.boundaries
        self.embeddings = embeddings


class _KeyView:
    __slots__ = ("frame", "kind", "V", "strokes", "key", "match_speed")

    def __init__(self, key, strokes):
        self.frame, self.kind, self.V, self.strokes = key.frame, key.kind, key.V, strokes
        self.match_speed = key.match_speed
        self.key = key      # the real key (a split's parent interval refers to it)


class _EmbeddingView:
    """An embedding for :func:`..core.storage.to_dict` whose key stroke sets already
    encoded are left out (``reused``: key index -> their encoded form)."""

    __slots__ = ("id", "name", "color", "lattice", "keys", "segments", "constraints", "reused")

    def __init__(self, e):
        self.id, self.name, self.color, self.lattice = e.id, e.name, e.color, e.lattice
        self.segments, self.constraints = e.segments, e.constraints
        self.reused, keys = {}, []
        for i, k in enumerate(e.keys):
            form = _cached_form(k.strokes)
            if form is not None:
                self.reused[i] = form
                k = _KeyView(k, _NO_STROKES)
            keys.append(k)
        self.keys = tuple(keys)


def model_form(model):
    """The encoded stored form of a model (computed before anything is written).

    Embeddings, keys and stroke sets are immutable and an edit makes new
    objects of the ones it changes (core/animation.py), so the encoded forms
    of the embeddings and key stroke sets stored before are reused: an edit
    encodes only what it changed (e.g. a registration: the lattice and the
    strokes of the end key, not the start key's strokes).
    """
    embeddings = list(model.embeddings)
    forms = {id(e): _cached_form(e) for e in embeddings}
    todo = [e for e in embeddings if forms[id(e)] is None]
    views = [_EmbeddingView(e) for e in todo]
    try:
        plain = storage.to_dict(_ModelView(model, views), lists=False)
        fresh = plain.pop("embeddings")
        if len(fresh) != len(todo):
            raise IndexError("embeddings")
        form = encode(plain)
        index = {id(e): i for i, e in enumerate(embeddings)}
        for e, view, d in zip(todo, views, fresh):
            enc = encode(d, f"model.embeddings[{index[id(e)]}]")
            for i, reused in view.reused.items():
                enc["keys"][i]["strokes"] = reused
            for i, k in enumerate(e.keys):
                _remember_form(k.strokes, enc["keys"][i]["strokes"])
            forms[id(e)] = enc
    except (AttributeError, KeyError, IndexError, TypeError):
        # core's stored form reads or holds more than these views know: no reuse
        return encode(storage.to_dict(model, lists=False))
    for e in embeddings:
        _remember_form(e, forms[id(e)])
    while len(_FORMS) > max(FORM_CACHE, 4 * len(embeddings)):
        _FORMS.popitem(last=False)
    form["embeddings"] = [forms[id(e)] for e in embeddings] if embeddings else encode([])
    return form


def derived_token(tok, what):
    """The token of the state ``what`` makes of the stored state ``tok`` (the same
    every time: a retime finished again after undo is the same stored state)."""
    return hashlib.blake2b(f"{tok}\0{what}".encode(), digest_size=8).hexdigest()


def write_entry(grease_pencil, key, fields, tok=None):
    """Create or replace the entry ``key`` with ``fields`` (a dict; 'model' already encoded,
    its embeddings a list of encoded forms as :func:`model_form` makes them).

    The embeddings are stored packed (:func:`pack`) under names of their ids in a
    group standing for their list. When the entry stored now is the one this
    module last wrote under its token (undo steps included), only the
    embeddings whose forms changed are packed and replaced and the small
    fields rewritten: the others' ID properties are left as they are, so an
    edit costs, and Blender's undo step holds, what it changed (ID properties
    rewritten with the same values are not shared between undo steps). Else,
    or when anything goes wrong on the way, the whole entry is replaced (built
    before the old one goes). The token ``tok`` is set (default: a new random
    one); returns it.
    """
    layers = ensure_root(grease_pencil)["layers"]
    fields = dict(fields)
    fields["token"] = tok or new_token()
    model = fields.get("model")
    forms = model.get("embeddings") if isinstance(model, dict) else None
    if not isinstance(forms, list):
        forms = None
    names = _embedding_names(forms) if forms is not None else None
    uid = state.uid(grease_pencil)
    old = layers.get(key)
    record = _STORED.get((uid, key))
    prev = record.get(token(old)) if record is not None and old is not None else None
    if prev is None or forms is None or not _write_in_place(old, fields, names, forms, prev):
        stored = fields
        if forms is not None:
            stored = dict(fields)
            stored["model"] = dict(model)
            stored["model"]["embeddings"] = {_LIST: 1, **{n: pack(f) for n, f in zip(names, forms)}}
        try:
            layers[key] = stored
        except (TypeError, ValueError, OverflowError) as err:
            # raised while building the new property, before the old one is replaced
            raise StoreError(f"the animation cannot be stored: {err}") from None
    _WRITTEN.clear()              # only the latest write is recorded from its forms (stored_check)
    if forms is not None:
        _WRITTEN[(uid, key, fields["token"])] = forms
        slot = _STORED.setdefault((uid, key), OrderedDict())
        slot[fields["token"]] = (names, tuple(forms))
        slot.move_to_end(fields["token"])
        while len(slot) > CACHE_DEPTH:
            slot.popitem(last=False)
    else:
        _STORED.pop((uid, key), None)
    return fields["token"]


def _embedding_names(forms):
    """Stored names of encoded embeddings: ``e<id>`` (positions if ids repeat)."""
    names = [f"e{f.get('id')}" if isinstance(f, dict) else "" for f in forms]
    if len(set(names)) != len(names) or "" in names:
        names = [f"p{i}" for i in range(len(forms))]
    return tuple(names)


def _assign(group, k, v):
    if k in group and not isinstance(v, (int, float, str)):
        # bpy 5.0.1/5.3.0: a buffer assigned onto an existing array property is
        # copied into it at its old length (see set_fields); groups are made whole
        del group[k]
    group[k] = v


def _write_in_place(entry, fields, names, forms, prev):
    """Write ``fields`` over ``entry`` replacing only the embeddings whose forms are
    not the ones stored (``prev``: (names, forms) written under its token).
    False (nothing to rely on: the caller replaces the whole entry) when the
    stored layout or order does not allow it or a write fails."""
    mg = entry.get("model")
    eg = mg.get("embeddings") if hasattr(mg, "get") else None
    if not (hasattr(eg, "keys") and _LIST in eg.keys()):
        return False
    old_names, old_forms = prev
    if [k for k in eg.keys() if k != _LIST] != list(old_names):
        return False
    old = dict(zip(old_names, old_forms))
    kept = [n for n in names if n in old]
    wanted = set(names)
    if [n for n in old_names if n in wanted] != kept or list(names[:len(kept)]) != kept:
        return False      # reordered, or inserted before a kept one: the list is rewritten
    model = fields["model"]
    try:
        for k in [k for k in entry.keys() if k not in fields]:
            del entry[k]
        for k, v in fields.items():
            if k not in ("model", "token"):
                _assign(entry, k, v)
        for k in [k for k in mg.keys() if k not in model]:
            del mg[k]
        for k, v in model.items():
            if k != "embeddings":
                _assign(mg, k, v)
        gone = set(old_names) - set(names)
        for n in old_names:
            if n in gone:
                del eg[n]
        for n, f in zip(names, forms):
            if old.get(n) is not f:
                eg[n] = pack(f)          # in place when the name is stored, else appended
        entry["token"] = fields["token"]
    except (TypeError, ValueError, OverflowError, KeyError):
        return False
    return True


def set_fields(entry, **fields):
    """Assign plain fields of an entry (no token change: display bookkeeping only)."""
    for k, v in fields.items():
        value = encode(v, k)
        if isinstance(value, np.ndarray) and k in entry:
            # bpy 5.0.1/5.3.0: a buffer assigned onto an existing array property of
            # the same type is copied into it at its old length (and a longer int
            # array corrupts memory); a new property is made whole
            del entry[k]
        entry[k] = value


def remove_entry(grease_pencil, key):
    group = root(grease_pencil)
    uid = state.uid(grease_pencil)
    _STORED.pop((uid, key), None)
    store_check.forget((uid, key))
    for k in [k for k in _RECORDS if k[:2] == (uid, key)]:
        del _RECORDS[k]
    if group is not None and key in group["layers"]:
        del group["layers"][key]
        if not len(group["layers"]):
            del grease_pencil[PROP]  # nothing animated: no trace left (preview state resets)


# -- cache ------------------------------------------------------------------------

_CACHE = {}
# (uid, key, token) -> what was stored when the model was parsed or written (stored_check)
_RECORDS = {}
# (uid, key, token) -> the encoded embedding forms write_entry just stored (taken by remember)
_WRITTEN = {}
# (uid, key) -> {token: (names, encoded embedding forms)} of what write_entry stored under a token
_STORED = {}


def stored_check(grease_pencil, key, entry, forms=None):
    """What is stored in an entry's ``model`` (:func:`.store_check.record`: a record
    of each packed embedding, else :func:`model_digest`), for :func:`verified`;
    ``forms``: the encoded embeddings the entry was just written from."""
    return store_check.record((state.uid(grease_pencil), key), entry, forms)


def invalidate(grease_pencil=None):
    """Forget cached models (of one data-block, or all)."""
    if grease_pencil is None:
        _CACHE.clear()
        _FORMS.clear()
        _COUNTS.clear()
        _RECORDS.clear()        # they hold copies of the stored arrays (store_check)
        store_check.forget()
        _EMBEDDING_COUNTS.clear()
        _WRITTEN.clear()
        _STORED.clear()
        return
    uid = state.uid(grease_pencil)
    for k in [k for k in _CACHE if k[0] == uid]:
        del _CACHE[k]
    for k in [k for k in _RECORDS if k[0] == uid]:
        del _RECORDS[k]
    for k in [k for k in _COUNTS if k[0] == uid]:
        del _COUNTS[k]
    for k in [k for k in _STORED if k[0] == uid]:
        del _STORED[k]
    store_check.forget(uid=uid)
    for k in [k for k in _EMBEDDING_COUNTS if k[0] == uid]:
        del _EMBEDDING_COUNTS[k]


def remember(grease_pencil, key, tok, model, entry=None):
    """Cache ``model`` as the one stored under ``tok``; with the stored ``entry``
    also the record of what is stored (:func:`stored_check`; see :func:`load`'s ``verify``)."""
    uid = state.uid(grease_pencil)
    slot = _CACHE.setdefault((uid, key), OrderedDict())
    slot[tok] = model
    slot.move_to_end(tok)
    if entry is not None:
        _RECORDS[(uid, key, tok)] = stored_check(grease_pencil, key, entry, _WRITTEN.pop((uid, key, tok), None))
    while len(slot) > CACHE_DEPTH:
        old, _ = slot.popitem(last=False)
        _RECORDS.pop((uid, key, old), None)


# (uid, key) -> (token, what the entry's stored model declares: core.storage.declared, or its error)
_COUNTS = {}


def _declared(grease_pencil, key, entry):
    """The counts an entry's stored model declares (cached by token), or the
    StorageError naming the list that passes a limit on its own."""
    k, tok = (state.uid(grease_pencil), key), token(entry)
    hit = _COUNTS.get(k)
    if hit is None or hit[0] != tok:
        model = entry.get("model") if hasattr(entry, "get") else None
        try:
            counts = storage.declared(declared_view(model)) if model is not None else {}
        except StorageError as err:
            counts = err
        hit = _COUNTS[k] = (tok, counts)
    return hit[1]


def _over_budget(grease_pencil, key, counts):
    """(limit name, total) of the first limit of :data:`..core.storage.LIMITS` that
    ``counts`` and the other entries of the data-block pass together, or None."""
    total = dict(counts)
    for k, entry in entries(grease_pencil):
        other = _declared(grease_pencil, k, entry) if k != key else None
        if isinstance(other, dict):
            for name, n in other.items():
                total[name] = total.get(name, 0) + n
    over = storage.over_limits(total)
    return (over[0], total[over[0]]) if over else None


#: (uid, entry key) -> {id(embedding): (embedding, its counts)} of the model the layer's
#: budget was last checked for (embeddings are immutable)
_EMBEDDING_COUNTS = {}


def check_budget(grease_pencil, key, model):
    """Raise StoreError when storing ``model`` under ``key`` would make the data-block's
    animated layers hold more than :data:`..core.storage.LIMITS` allow (checked before
    anything is written, so the file always loads again)."""
    where = (state.uid(grease_pencil), key)
    known, counted = _EMBEDDING_COUNTS.get(where, {}), {}

    def of(e):          # an edit counts again only the embeddings it made
        hit = known.get(id(e))
        if hit is None or hit[0] is not e:
            hit = (e, storage.embedding_counts(e))
        counted[id(e)] = hit
        return hit[1]
    over = _over_budget(grease_pencil, key, storage.counts(model, of))
    if key is not None:                 # a layer being animated has no entry yet
        _EMBEDDING_COUNTS[where] = counted
    if over is not None:
        name, n = over
        raise StoreError(f"the animated layers of '{grease_pencil.name}' would hold {n:,} {name}, "
                         f"above the limit of {storage.LIMITS[name]:,} a Grease Pencil data-block may "
                         "hold; nothing was changed")


def _check_declared(grease_pencil, key, entry):
    """StoredDataError before an entry is parsed when what it declares, alone or with
    the data-block's other entries, passes :data:`..core.storage.LIMITS`."""
    name = entry_name(entry)
    where = f"layer '{name}'" if name is not None else f"{PROP}.layers.{key}"
    counts = _declared(grease_pencil, key, entry)
    if isinstance(counts, StorageError):
        raise StoredDataError(f"{where}: model.{counts.path}", str(counts)[len(counts.path) + 2:])
    over = _over_budget(grease_pencil, key, counts)
    if over is not None:
        raise StoredDataError(where, f"the animated layers of '{grease_pencil.name}' hold {over[1]:,} "
                                     f"{over[0]} together, above the limit of "
                                     f"{storage.LIMITS[over[0]]:,} a Grease Pencil data-block may hold")


def verified(grease_pencil, key, entry):
    """Check the cached model of an entry against what is stored (after undo, before an
    edit; not per frame); True when the cached model may be used.

    An edit of the property made outside the extension (which keeps the
    token) no longer matches the record taken when the model was cached
    (:func:`stored_check`: every packed embedding's arrays compared byte for
    byte, ~0.8 ms for 127 embeddings and 10 MB, the rest checksummed):
    the cached model is then dropped, so :func:`load` parses the edit rather
    than ignore it, and that is noted once (:func:`notes`). A cached failure
    is dropped too (the fields may have been fixed). Raises StoredDataError
    when a field has the wrong type.
    """
    tok = token(entry)
    uid = state.uid(grease_pencil)
    slot = _CACHE.get((uid, key))
    if tok is None or slot is None or tok not in slot:
        return False
    if isinstance(slot[tok], StorageError):
        del slot[tok]   # a failure is parsed again: the fields may have been fixed
        return False
    check_entry(key, entry)
    stored = _RECORDS.get((uid, key, tok))
    if stored is not None and not store_check.unchanged(entry, stored):
        del slot[tok]
        _RECORDS.pop((uid, key, tok), None)
        _STORED.pop((uid, key), None)     # what is stored is no longer what was written
        _note(uid, key, "the stored animation was edited outside the extension; that edit is used")
        return False
    return True


def load(grease_pencil, key, entry, verify=False):
    """The model of an entry (cached by token).

    With ``verify`` the cached model is first checked against what is stored
    (:func:`verified`: an edit of the property made outside the extension is
    parsed, not ignored).

    Raises
    ------
    StoredDataError
        The entry cannot be read; the stored data is not touched.
    """
    if verify:
        verified(grease_pencil, key, entry)
    tok = token(entry)
    uid = state.uid(grease_pencil)
    slot = _CACHE.get((uid, key))
    if tok is not None and slot is not None and tok in slot:
        hit = slot[tok]
        slot.move_to_end(tok)
        if isinstance(hit, StorageError):
            raise hit
        return hit
    try:
        check_entry(key, entry)
        _check_declared(grease_pencil, key, entry)
        model, repaired = _parse(entry)
    except StoredDataError as err:
        if tok is not None:   # no record: a failure is parsed again on verify
            remember(grease_pencil, key, tok, err)
        raise
    if repaired:
        _note(uid, key,
            f"{repaired} NaN or infinite stroke value(s) (radius, opacity...) of the stored "
            "animation were repaired; the next edit stores the repair")
    if tok is not None:
        remember(grease_pencil, key, tok, model, entry)
    return model


def parse(entry):
    """Model of an entry without the cache; StoredDataError naming the path."""
    return _parse(entry)[0]


def _parse(entry):
    """(model, number of non-finite attribute values repaired)."""
    if not hasattr(entry, "get"):
        raise StoredDataError("layers", "an entry is not a group")
    name = entry_name(entry)
    where = f"layer '{name}'" if name is not None else "a layer entry"
    if token(entry) is None:
        raise StoredDataError(f"{where}: token", "missing")
    if "model" not in entry:
        raise StoredDataError(f"{where}: model", "missing")
    try:
        plain = _model_values(entry["model"], f"{where}: model")
        repaired = storage.repair_attributes(plain)
    except StoredDataError:
        raise
    except (TypeError, ValueError, KeyError, AttributeError) as err:
        raise StoredDataError(f"{where}: model", f"unreadable ({err})") from None
    try:
        return storage.from_dict(plain), repaired
    except StorageError as err:
        raise StoredDataError(f"{where}: model.{err.path.lstrip('.')}" if err.path else f"{where}: model",
                           str(err)[len(err.path) + 2:] if err.path else str(err)) from None
