# SPDX-License-Identifier: GPL-3.0-or-later
"""Is what is stored what was stored? Records of the stored model, to find hand edits.

An edit of the stored property made outside the extension (a pipeline
script, the Python console) keeps the token, so ``store.load``'s cache
would serve the model it replaced. Before an edit and after undo,
``store.verified`` compares what is stored with a record taken when the
model was written or parsed (:func:`record`, :func:`unchanged`): in layout 4
each packed embedding's five ID properties against a copy of them (its
arrays byte for byte, one ``memcmp`` each: at 128 keys 10 MB in ~1 ms,
against ~4 ms to checksum them), the rest of the model by checksum
(:func:`model_digest`, also the whole check of older layouts). An array
edited in place, replaced by another of the same bytes but another type, an
item added to a packed group or the embeddings reordered all differ.
"""

import zlib

import numpy as np

from .encoding import MAX_NODES, _LIST, _is_packed, listed

# (uid, key) -> {id(encoded embedding form): (form, _Packed record of the group stored from it)}
# of the forms the layer's latest write stored (see record)
_FORM_PACKS = {}
# (uid, key) -> {stored embedding name: _Packed} of the layer's latest record
_LAST_PACKS = {}


def forget(where=None, uid=None):
    """Drop the records kept for reuse: of one layer (``where``), of one data-block
    (``uid``), or all."""
    for table in (_FORM_PACKS, _LAST_PACKS):
        if where is not None:
            table.pop(where, None)
        elif uid is not None:
            for k in [k for k in table if k[0] == uid]:
                del table[k]
        else:
            table.clear()


def model_digest(entry):
    """Checksum of an entry's stored ``model`` subtree (every array, string and number).

    What :func:`unchanged` compares a stored model with when it is not layout 4
    with every embedding packed (:func:`record`). ``adler32`` over the
    arrays' memory (~0.35 ms per MB); each embedding's subtree is checksummed
    on its own and their checksums are mixed in.
    """
    value = entry.get("model") if hasattr(entry, "get") else None
    embeddings = listed(value.get("embeddings")) if hasattr(value, "get") else None
    if embeddings is None:
        return _digest(value, 1)
    budget = [MAX_NODES]
    h = 1
    for k in value.keys():
        h = zlib.adler32(k.encode(), h)
        if k != "embeddings":
            h = _digest(value[k], h, budget)
            continue
        sums = np.empty(len(embeddings), np.uint32)
        for i, sub in enumerate(embeddings):
            sums[i] = _digest(sub, 1, budget)
        h = zlib.adler32(sums.tobytes(), zlib.adler32(b"[%d" % len(sums), h))
    return h


class _Packed:
    """What one stored packed group (:func:`.encoding.pack`) holds, kept to tell it
    unchanged: its keys in order, its strings and integers, and each array's type
    code and bytes. The bytes are a ``bytearray``, which compares with a stored
    array by one ``memcmp`` (10 MB: 0.4 ms, against 3.3 ms to checksum them)."""

    __slots__ = ("keys", "values")

    def __init__(self, keys, values):
        self.keys, self.values = keys, values

    @classmethod
    def of(cls, group):
        """The record of a stored packed group (its arrays copied), or None when it is
        not one or holds anything but arrays, strings and integers."""
        if not _is_packed(group):
            return None
        keys = tuple(group.keys())
        values = []
        for k in keys:
            v = group[k]
            if hasattr(v, "typecode"):
                values.append((v.typecode, bytearray(v)))
            elif type(v) in (int, str):
                values.append(v)
            else:
                return None
        return cls(keys, tuple(values))

    def matches(self, group):
        """True when the stored ``group`` holds exactly what this record holds (the same
        keys, values and arrays; the reader does not depend on their order)."""
        try:
            if len(group) != len(self.keys):
                return False
            for k, want in zip(self.keys, self.values):
                v = group[k]
                if type(want) is tuple:
                    if want[1] != v or getattr(v, "typecode", None) != want[0]:
                        return False
                elif type(v) is not type(want) or v != want:
                    return False
        except (KeyError, TypeError):
            return False
        return True


class _Check:
    """What :func:`unchanged` compares a stored layout-4 model with: the checksum of all
    of it but the packed embeddings (:func:`_rest_digest`), the embeddings' stored
    names in order and one :class:`_Packed` record each."""

    __slots__ = ("rest", "names", "packs")

    def __init__(self, rest, names, packs):
        self.rest, self.names, self.packs = rest, names, packs


def _packed_model(entry):
    """(model group, embeddings group) of an entry whose embeddings are a group standing
    for their list (layout 4), else (model, None)."""
    model = entry.get("model") if hasattr(entry, "get") else None
    group = model.get("embeddings") if hasattr(model, "get") else None
    return (model, group) if hasattr(group, "keys") and _LIST in group.keys() else (model, None)


def _rest_digest(model, group):
    """adler32 of a stored model's items but its embeddings, and of its embeddings
    group's list marker (the embeddings' names and records are compared apart)."""
    budget = [MAX_NODES]
    h = 1
    for k in model.keys():
        h = zlib.adler32(k.encode(), h)
        h = _digest(model[k] if k != "embeddings" else group[_LIST], h, budget)
    return h


def record(where, entry, forms=None):
    """What is stored in an entry's ``model``, for :func:`unchanged` to tell an edit
    of the property made outside the extension (which keeps the token) later;
    ``where``: the layer's (data-block uid, entry key).

    Layout 4 with every embedding packed: a :class:`_Check` (the embeddings'
    arrays copied, compared by ``memcmp`` later); else :func:`model_digest`.
    ``forms``, the encoded embeddings the entry was just written from
    (``store.write_entry``): a group stored from a form already recorded takes
    that record without reading it (the same form always stores the same
    values), so what an edit wrote costs the embeddings it changed. Without
    ``forms`` (a parsed entry), a group equal to the record of the same name in
    the layer's previous record takes that record (kept once in memory). Only
    the records of what a layer stores now and of the states its caller keeps
    are kept (about one copy of the stored embeddings, plus what those states
    changed).
    """
    model, group = _packed_model(entry)
    if group is None:
        return model_digest(entry)
    names = tuple(k for k in group.keys() if k != _LIST)
    if forms is not None and len(forms) != len(names):
        forms = None
    last = _LAST_PACKS.get(where, {})
    known = _FORM_PACKS.get(where, {}) if forms is not None else {}
    written, packs = {}, []
    for i, name in enumerate(names):
        form = forms[i] if forms is not None else None
        hit = known.get(id(form)) if form is not None else None
        if hit is not None and hit[0] is form:
            rec = hit[1]
        else:
            sub = group[name]
            rec = last.get(name)
            if rec is None or not rec.matches(sub):
                rec = _Packed.of(sub)
                if rec is None:
                    return model_digest(entry)
        if form is not None:
            written[id(form)] = (form, rec)
        packs.append(rec)
    if forms is not None:
        _FORM_PACKS[where] = written          # the records of what is stored now, no older
    _LAST_PACKS[where] = dict(zip(names, packs))
    return _Check(_rest_digest(model, group), names, tuple(packs))


def unchanged(entry, check):
    """True when what ``entry`` stores is what :func:`record` found (``check``)."""
    if not isinstance(check, _Check):
        return check == model_digest(entry)
    model, group = _packed_model(entry)
    if group is None:
        return False
    names = tuple(k for k in group.keys() if k != _LIST)
    if names != check.names or _rest_digest(model, group) != check.rest:
        return False
    return all(rec.matches(group[n]) for n, rec in zip(names, check.packs))


def _digest(value, h, budget=None):
    """adler32 of a stored value, walked iteratively; past :data:`MAX_NODES` groups and
    items (counted in ``budget``, a one-item list, when given) only their count is
    mixed in (such data is refused unread anyway)."""
    stack, budget = [value], [MAX_NODES] if budget is None else budget
    while stack:
        v = stack.pop()
        budget[0] -= 1
        if budget[0] < 0:
            return zlib.adler32(b"...%d" % (len(stack) + MAX_NODES + 1), h)
        if isinstance(v, _Name):
            h = zlib.adler32(v.encode(), h)
        elif hasattr(v, "typecode"):
            h = zlib.adler32(b"%s%d" % (v.typecode.encode(), len(v)), h)
            # bpy: the buffer of an empty array makes adler32 restart from 1
            h = zlib.adler32(memoryview(v).cast("B"), h) if len(v) else h
        elif hasattr(v, "keys"):
            for k in reversed(list(v.keys())):
                stack.append(v[k])
                stack.append(_Name(k))
        elif isinstance(v, (list, tuple)):
            h = zlib.adler32(b"[%d" % len(v), h)
            stack.extend(reversed(v))
        else:
            h = zlib.adler32(repr(v).encode(), h)
    return h


class _Name(str):
    """A group key met while digesting (hashed before its value)."""
