# SPDX-License-Identifier: GPL-3.0-or-later
"""How values are stored in ID properties: the encoding, packing and bounded reading.

The rules (which ID property holds which value, exactly) are those of
:mod:`.store`'s docstring; this module is its encoding half: :func:`encode`
(plain values -> ID-property-safe values), :func:`pack` (an encoded
embedding -> five ID properties, layout 4), and :func:`decode` /
:func:`_model_values` (stored values -> plain values, read iteratively and
refused past :data:`MAX_DEPTH` levels or :data:`MAX_NODES` items, packed
values included).
"""

import array
import json

import numpy as np

from .errors import StoreError, StoredDataError

_NONE = "__none__"
_INT32 = (-2 ** 31, 2 ** 31 - 1)


# -- encoding -------------------------------------------------------------------

def encode(value, path="model"):
    """ID-property-safe form of a plain value (see module docstring)."""
    if value is None:
        return {_NONE: 1}
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, dict):
        return {str(k): encode(v, f"{path}.{k}") for k, v in value.items()}
    if isinstance(value, np.ndarray):
        if value.ndim and value.dtype.kind in "biuf":
            return _numeric_property(value.reshape(-1), path)
        value = value.reshape(-1).tolist() if value.ndim else value.item()
    if isinstance(value, (list, tuple)):
        if not value:
            return np.zeros(0, np.int32)
        a = _numeric(value)
        if a is not None:
            return _numeric_property(a, path)
        return [encode(x, f"{path}[{i}]") for i, x in enumerate(value)]
    if isinstance(value, (np.integer, int)):
        v = int(value)
        if not _INT32[0] <= v <= _INT32[1]:
            raise StoreError(f"{path}: integer out of the 32-bit range ID properties hold")
        return v
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, str):
        return value
    raise StoreError(f"{path}: cannot store a {type(value).__name__}")


def _numeric_property(a, path):
    """The ID-property array storing the flat numeric array ``a`` exactly."""
    if a.size == 0:
        return np.zeros(0, np.int32)
    if a.dtype.kind == "f":
        a = np.ascontiguousarray(a, dtype=np.float64)
        with np.errstate(over="ignore"):   # beyond float32: inf, unequal, stays double
            single = a.astype(np.float32)
        # NaN never compares equal: such arrays stay doubles (exact either way)
        return single if np.array_equal(single, a) else a
    if a.dtype.kind == "b":
        return a.astype(np.int32)
    if a.min() < _INT32[0] or a.max() > _INT32[1]:
        raise StoreError(f"{path}: integer out of the 32-bit range ID properties hold")
    return a.astype(np.int32)


def _numeric(values):
    """A flat float64 or int64 array of a list of plain numbers, else None.

    One bulk conversion instead of a Python pass per element; lists holding
    bools, strings, None or nested lists are refused (they are encoded item
    by item).
    """
    first = values[0]
    if isinstance(first, bool) or not isinstance(first, (int, float, np.integer, np.floating)):
        return None
    if type(first) is float:
        # array('d') takes numbers only (TypeError on str, None, lists), 30 %
        # faster than numpy's type inference over a long list
        try:
            return np.frombuffer(array.array("d", values), np.float64)
        except (TypeError, OverflowError):
            return None
    try:
        a = np.asarray(values)
    except (ValueError, TypeError, OverflowError):
        return None
    if a.ndim != 1:
        return None
    if a.dtype.kind == "f":
        return a.astype(np.float64, copy=False)
    if a.dtype.kind in "iub":
        return a.astype(np.int64)
    return None  # strings, None, integers beyond int64: encoded item by item


# -- packed embeddings (layout 4) ---------------------------------------------------

#: Marks a group holding one packed value (:func:`pack`).
_PACK = "__pack__"
#: Marks a group standing for a list (its other items, in order): a stored list of
#: groups cannot be changed one item at a time, a group can (:func:`write_entry`).
_LIST = "__list__"
_ARRAY_KINDS = {"f": np.float32, "d": np.float64, "i": np.int32}


def pack(form):
    """One encoded value (:func:`encode`) as a group of five ID properties.

    ``{"__pack__": 1, "tree": str, "f": float32[], "d": float64[], "i": int32[]}``:
    ``tree`` is the JSON text of the value with every numeric array replaced by
    ``[kind, offset, length]`` into the array of its kind (a stored list never
    holds strings, so a list starting with one is such a reference). An
    embedding encodes to ~80 ID properties, each of which Blender allocates,
    copies on every re-evaluation of the data-block (every frame the handler
    writes), and writes anew into every undo step; packed it is five. The
    values read back are the encoded ones, bit for bit (JSON writes floats
    with ``repr``, NaN and infinities included).
    """
    parts = {k: [] for k in _ARRAY_KINDS}
    sizes = dict.fromkeys(_ARRAY_KINDS, 0)

    def tree(v):
        if isinstance(v, np.ndarray):
            kind = "f" if v.dtype == np.float32 else "d" if v.dtype.kind == "f" else "i"
            ref = [kind, sizes[kind], int(v.size)]
            parts[kind].append(v.reshape(-1))
            sizes[kind] += int(v.size)
            return ref
        if isinstance(v, dict):
            return {k: tree(x) for k, x in v.items()}
        if isinstance(v, list):
            return [tree(x) for x in v]
        return v
    text = json.dumps(tree(form), separators=(",", ":"))
    out = {_PACK: 1, "tree": text}
    for kind, dtype in _ARRAY_KINDS.items():
        out[kind] = np.concatenate(parts[kind]).astype(dtype, copy=False) if parts[kind] \
            else np.zeros(0, dtype)
    return out


def _is_packed(v):
    return hasattr(v, "keys") and _PACK in v.keys() and "tree" in v.keys()


def _packed_tree(v, where):
    """The JSON tree of a packed group (StoredDataError naming ``where`` when unreadable)."""
    text = v["tree"]
    if not isinstance(text, str):
        raise StoredDataError(_path_text(where), "a packed value without its text")
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as err:
        raise StoredDataError(_path_text(where), f"unreadable packed value ({err})") from None


def _unpack(v, arrays, where, nodes):
    """Plain values of a packed group (see :func:`_plain`); ``nodes`` a one-item
    list counting groups and items against :data:`MAX_NODES`."""
    flat = {}
    for kind in _ARRAY_KINDS:
        a = v.get(kind)
        if a is None:
            flat[kind] = np.zeros(0)
        elif hasattr(a, "typecode") or isinstance(a, np.ndarray):    # stored, or as packed
            flat[kind] = np.array(a, dtype=np.int64 if kind == "i" else np.float64)
        else:
            raise StoredDataError(_path_text((where, kind)), "not a numeric array")
    top = [None]
    stack = [(top, 0, _packed_tree(v, where), 0, where)]
    while stack:
        out, slot, x, depth, at = stack.pop()
        if isinstance(x, list) and x and isinstance(x[0], str):
            kind, o, n = (x + [None, None])[:3]
            a = flat.get(kind)
            if a is None or not all(isinstance(i, int) and not isinstance(i, bool) for i in (o, n)) \
                    or len(x) != 3 or o < 0 or n < 0 or o + n > len(a):
                raise StoredDataError(_path_text(at), f"a packed array reference out of range ({x!r})")
            part = a[o:o + n]
            out[slot] = part.copy() if arrays else part.tolist()
            continue
        if not isinstance(x, (dict, list)):
            out[slot] = x
            continue
        if depth >= MAX_DEPTH:
            raise StoredDataError(_path_text(at), f"groups nested more than {MAX_DEPTH} levels "
                                                  "deep; the stored data is not readable")
        nodes[0] += 1 + len(x)
        if nodes[0] > MAX_NODES:
            raise StoredDataError(_path_text(at), f"more than {MAX_NODES:,} stored groups and "
                                                  "items; the stored data is not readable")
        if isinstance(x, dict):
            if list(x) == [_NONE] and x[_NONE] == 1:
                out[slot] = None
                continue
            d = out[slot] = dict.fromkeys(x)
            for k, y in x.items():
                stack.append((d, k, y, depth + 1, (at, str(k))))
        else:
            lst = out[slot] = [None] * len(x)
            for i, y in enumerate(x):
                stack.append((lst, i, y, depth + 1, (at, f"[{i}]")))
    return top[0]


def listed(value):
    """The items of a stored list of groups: of a group standing for one (layout 4:
    ``{"__list__": 1, name: item, ...}``, in order) or of a list; None otherwise."""
    if hasattr(value, "keys") and _LIST in value.keys():
        return [value[k] for k in value.keys() if k != _LIST]
    return value if isinstance(value, list) else None


def declared_view(model):
    """What :func:`..core.storage.declared` reads of a stored model: its list and array
    lengths, packed embeddings read from their text (nothing is built)."""
    items = listed(model.get("embeddings")) if hasattr(model, "get") else None
    if items is None or isinstance(model.get("embeddings"), list):
        return model
    view = {k: model[k] for k in model.keys() if k != "embeddings"}
    view["embeddings"] = [_skeleton(e, (None, f"model.embeddings[{i}]")) if _is_packed(e) else e
                          for i, e in enumerate(items)]
    return view


def _skeleton(v, where):
    """A packed value's tree with each array reference a ``range`` of its length."""
    def walk(x):
        if isinstance(x, list) and x and isinstance(x[0], str):
            n = x[2] if len(x) == 3 and isinstance(x[2], int) else 0
            return range(max(n, 0))
        if isinstance(x, dict):
            return {k: walk(y) for k, y in x.items()}
        if isinstance(x, list):
            return [walk(y) for y in x]
        return x
    try:
        return walk(_packed_tree(v, where))
    except RecursionError:
        raise StoredDataError(_path_text(where), "unreadable packed value (nested too deep)") from None


#: How deep stored groups and lists may nest (a model needs 8 levels), and how many
#: groups, lists and their items reading one stored value may visit: a hand-made
#: or corrupted property is refused naming its path, instead of exhausting
#: Python's recursion or taking minutes (the model limits, core.storage.LIMITS,
#: need far fewer).
MAX_DEPTH = 32
MAX_NODES = 250_000


def _path_text(where):
    """'model.embeddings[0].name.g.…' of a path kept as (parent, part) links, short."""
    parts = []
    while where is not None:
        where, part = where
        parts.append(part)
    parts.reverse()
    if len(parts) > 8:
        parts = parts[:6] + [f"…({len(parts) - 8} more)…"] + parts[-2:]
    return "".join(p if p.startswith("[") or not i else "." + p for i, p in enumerate(parts))


def _plain(value, arrays, path):
    """Plain values of a stored value, read iteratively (no recursion), refused past
    :data:`MAX_DEPTH` levels or :data:`MAX_NODES` groups and items.

    IDPropertyGroups (and dicts) become dicts, lists stay lists; numeric arrays
    become lists, or with ``arrays`` float64 / int64 numpy copies (never views
    of Blender memory). ``{"__none__": 1}`` reads back as None.

    Raises
    ------
    StoredDataError
        Naming the path where the nesting or the size passes the bound.
    """
    top = [None]
    stack = [(top, 0, value, 0, (None, path))]
    nodes = [0]
    while stack:
        out, slot, v, depth, where = stack.pop()
        if hasattr(v, "typecode"):  # IDPropertyArray: one bulk copy
            if arrays and v.typecode in "fd":
                out[slot] = np.array(v, dtype=np.float64)
            elif arrays and v.typecode == "i":
                out[slot] = np.array(v, dtype=np.int64)
            else:
                out[slot] = np.asarray(v).tolist()
            continue
        group = hasattr(v, "keys")
        if not group and not isinstance(v, (list, tuple)):
            out[slot] = v
            continue
        if depth >= MAX_DEPTH:
            raise StoredDataError(_path_text(where), f"groups nested more than {MAX_DEPTH} levels "
                                                     "deep; the stored data is not readable")
        keys = list(v.keys()) if group else None
        nodes[0] += 1 + (len(keys) if group else len(v))
        if nodes[0] > MAX_NODES:
            raise StoredDataError(_path_text(where), f"more than {MAX_NODES:,} stored groups and "
                                                     "items; the stored data is not readable")
        if group and _is_packed(v):
            out[slot] = _unpack(v, arrays, where, nodes)
            continue
        if group and _LIST in keys:     # a list stored as a group (layout 4)
            items = [k for k in keys if k != _LIST]
            lst = out[slot] = [None] * len(items)
            for i, k in enumerate(items):
                stack.append((lst, i, v[k], depth + 1, (where, f"[{i}]")))
            continue
        if group:
            if keys == [_NONE] and _scalar(v[_NONE]) == 1:
                out[slot] = None
                continue
            d = out[slot] = dict.fromkeys(keys)     # the stored order
            for k in keys:
                stack.append((d, k, v[k], depth + 1, (where, str(k))))
        else:
            lst = out[slot] = [None] * len(v)
            for i in range(len(v)):
                stack.append((lst, i, v[i], depth + 1, (where, f"[{i}]")))
    return top[0]


def decode(value, path="value"):
    """Plain values (dicts, lists, ints, floats, str, None) from an ID property
    (StoredDataError naming ``path`` past the bounds of :func:`_plain`)."""
    return _plain(value, False, path)


def _model_values(value, path="model"):
    """Like :func:`decode`, but numeric arrays become numpy arrays (float64 / int64
    copies) instead of lists: what :func:`..core.storage.from_dict` reads in bulk,
    5x faster than lists."""
    return _plain(value, True, path)


def _scalar(v):
    return v if isinstance(v, (int, float, str)) else None
