# SPDX-License-Identifier: GPL-3.0-or-later
"""Stored form of a layer animation: plain values with a schema version.

:func:`to_dict` turns a :class:`~.animation.LayerAnimation` into values that
Blender custom properties hold — dicts, lists of dicts, ints, floats, strings
and flat numeric lists — and :func:`from_dict` rebuilds it, validating every
entry first (types, shapes, finite numbers, indices in range, monotone
boundaries, keys on boundaries).  Errors are :class:`StorageError` naming the
offending path (``embeddings[2].keys[1].V``).  A round trip is exact: floats
are stored as Python floats (float64), other numeric arrays with their dtype.

Layout (schema 2)::

    {"schema": 2, "plane": "FRONT", "next_id": int, "boundaries": [int, ...],
     "embeddings": [{"id", "name", "color": [r, g, b],
                     "lattice": {"cell_size", "origin": [x, y],
                                 "cells": [i0, j0, i1, j1, ...],
                                 "corner_grid": [...]},
                     "keys": [{"frame", "kind", "V": [x0, y0, ...], "strokes": STROKES}],
                     "segments": [SEGMENT],
                     "constraints": [CONSTRAINT],
                     "parents": [PARENT]}]}                         # optional (schema 2)
    SEGMENT = {"spacing": SPACING, "fade",
               "pins": [sx, sy, tx, ty, ...],                       # optional
               "share": float,                                      # optional (schema 2)
               "link": {"parent": j, "cell": [...], "uv": [...]},   # optional (schema 2)
               "pivot": {"constraint": cid, "path": "SPIRAL"}}      # optional (pivots, §8.2)
    CONSTRAINT = {"id", "cell", "uv": [u, v], "active": [0/1, ...],
                  "trajectories": [TRAJECTORY, ...],
                  "chain_prev": [eid, cid] or [], "leader": [...] or [],
                  "edited": [0/1, ...] (optional, default none)}
    PARENT = {"lattice": LATTICE (optional: the embedding's own),
              "keys": [KEY or {"key": i}, ...two],       # i: one of the embedding's keys
              "segment": SEGMENT, "constraints": [CONSTRAINT]}
    STROKES = {"points": [...], "offsets": [...],
               "point_attrs": {name: ARRAY}, "stroke_attrs": {name: ARRAY}}
    ARRAY = {"dtype": "<f4", "shape": [trailing dims], "data": [...]}

Booleans are stored as 0/1 ints (Blender ID properties hold no bool arrays
on every supported version).

A segment's ``link`` (an unedited half of a split,
:class:`~.embedding.SplitLink`) points at one of its embedding's
``parents``: the interval it was split from, stored whole (its two keys, its
segment, its constraints with one entry each; the lattice when it is not the
embedding's own, with the embedding's corners in it as ``cell``/``uv``).
Schema 1 forms (no shares, no links) read through :data:`MIGRATIONS`.
"""

import numpy as np

from .animation import (Constraint, Embedding, FADES, KINDS, Key, LayerAnimation, Segment)
from .embedding import SplitLink
from .errors import StorageError, TransientError
from .lattice import Lattice, LatticeEmbedding
from .pivot import PATHS as PIVOT_PATHS, Pivot
from .spacing import SpacingChart
from .strokes import Strokes
from .trajectory import BezierTrajectory

SCHEMA = 3


def _schema_1_to_2(d):
    """Schema 2 adds optional fields only (a segment's ``share`` and ``link``,
    an embedding's ``parents``): a schema-1 form reads as it is.  Its
    segments have no share (their length stands in: a breakdown removal
    joins the charts at the time fraction, as it did) and no split link
    (splits made before show their breakdowns' own strokes)."""
    return dict(d, schema=2)


def _schema_2_to_3(d):
    """Schema 3 adds optional fields only (a breakdown key's and a chained
    constraint's ``match_speed``, C1 timing across keys): a schema-2 form
    reads as it is, matching no speed (its charts time it as they did)."""
    return dict(d, schema=3)


#: Upgrades of older stored forms: ``MIGRATIONS[v](d)`` returns the form of
#: version ``v + 1``.
MIGRATIONS = {1: _schema_1_to_2, 2: _schema_2_to_3}


#: What the stored models of one Grease Pencil data-block may hold in all (every
#: animated layer together, so a file of many layers is bounded too): limits that
#: keep reading a file within about a second and a frame change interactive
#: (``bench/bench_stored_limits.py``, docs/performance.md). :func:`declared`
#: counts them on a stored form before anything is built; an edit that would
#: pass them is refused before it is stored (``grease_pencil/store.py``).
LIMITS = {"layers": 32, "intervals": 500, "embeddings": 200, "keys": 500,
          "constraints": 200, "trajectories": 5_000, "strokes": 50_000,
          "points": 500_000, "cells": 500_000, "key corners": 1_000_000, "pins": 5_000}


def _length(v):
    """len() of a stored list or array, 0 for anything else (from_dict reports it)."""
    return len(v) if _is_sequence(v) else 0


def _item(d, key):
    return d[key] if _is_mapping(d) and key in d else None


def declared(d):
    """{limit name: count} of what a stored form declares, counted from list and array
    lengths alone (nothing is built; works on Blender ID properties as on dicts).

    Raises
    ------
    StorageError
        Naming the list that passes a limit of :data:`LIMITS` on its own, before
        the next one is counted (a count and the limit, never the items).

    >>> declared({"boundaries": [1, 13, 25], "embeddings": []})["intervals"]
    2
    """
    counts = dict.fromkeys(LIMITS, 0)
    counts["layers"] = 1

    def add(name, n, path):
        counts[name] += n
        if counts[name] > LIMITS[name]:
            raise StorageError(path, f"at least {counts[name]:,} {name}, above the limit of "
                                     f"{LIMITS[name]:,} a Grease Pencil data-block may hold")

    add("intervals", max(_length(_item(d, "boundaries")) - 1, 0), "boundaries")
    embeddings = _item(d, "embeddings")
    add("embeddings", _length(embeddings), "embeddings")
    for i in range(_length(embeddings)):
        e, path = embeddings[i], f"embeddings[{i}]"
        lattice = _item(e, "lattice")
        add("cells", _length(_item(lattice, "cells")) // 2, f"{path}.lattice.cells")
        corners = _length(_item(lattice, "corner_grid")) // 2
        keys = _item(e, "keys")
        add("keys", _length(keys), f"{path}.keys")
        add("key corners", corners * _length(keys), f"{path}.keys")
        for k in range(_length(keys)):
            strokes = _item(keys[k], "strokes")
            add("points", _length(_item(strokes, "points")) // 2, f"{path}.keys[{k}].strokes.points")
            add("strokes", max(_length(_item(strokes, "offsets")) - 1, 0), f"{path}.keys[{k}].strokes.offsets")
        segments = _item(e, "segments")
        for s in range(_length(segments)):
            add("pins", _length(_item(segments[s], "pins")) // 4, f"{path}.segments[{s}].pins")
        constraints = _item(e, "constraints")
        add("constraints", _length(constraints), f"{path}.constraints")
        for c in range(_length(constraints)):
            add("trajectories", _length(_item(constraints[c], "trajectories")),
                f"{path}.constraints[{c}].trajectories")
    return counts


def counts(model, of_embedding=None):
    """{limit name: count} of a LayerAnimation (what :func:`declared` reads of its stored form).

    ``of_embedding``: the function giving one embedding's counts (default
    :func:`embedding_counts`; a caller may pass a cached one: embeddings are
    immutable).
    """
    of_embedding = embedding_counts if of_embedding is None else of_embedding
    out = dict.fromkeys(LIMITS, 0)
    out.update(layers=1, intervals=len(model.boundaries) - 1, embeddings=len(model.embeddings))
    for e in model.embeddings:
        for name, n in of_embedding(e).items():
            out[name] += n
    return out


def embedding_counts(e):
    """{limit name: count} one embedding adds to :func:`counts` (the limits it counts in)."""
    return {"cells": e.lattice.n_cells, "keys": len(e.keys),
            "key corners": e.lattice.n_corners * len(e.keys),
            "points": sum(k.strokes.n_points for k in e.keys),
            "strokes": sum(k.strokes.n_strokes for k in e.keys),
            "pins": sum(len(sg.pins) for sg in e.segments),
            "constraints": len(e.constraints),
            "trajectories": sum(len(c.trajectories) for c in e.constraints)}


def over_limits(total):
    """The names of :data:`LIMITS` that the counts ``total`` pass, in table order."""
    return [name for name, limit in LIMITS.items() if total.get(name, 0) > limit]


# -- writing -------------------------------------------------------------------
def _flat(a, lists):
    """A numeric array flattened: a list of Python numbers, or (``lists`` False) a
    flat numpy array of the same values and dtype (what an encoder that takes
    arrays stores without the list round trip)."""
    a = np.asarray(a).reshape(-1)
    return a.tolist() if lists else a


def _array(a, lists=True):
    a = np.asarray(a)
    data = a.astype(np.int32) if a.dtype == np.bool_ else a
    return {"dtype": a.dtype.str, "shape": list(a.shape[1:]), "data": _flat(data, lists)}


def strokes_to_dict(s, lists=True):
    return {"points": _flat(s.points, lists),
            "offsets": _flat(s.offsets, lists),
            "point_attrs": {k: _array(v, lists) for k, v in s.point_attrs.items()},
            "stroke_attrs": {k: _array(v, lists) for k, v in s.stroke_attrs.items()}}


def _lattice_to_dict(lat, lists):
    return {"cell_size": float(lat.cell_size), "origin": lat.origin.tolist(),
            "cells": _flat(lat.cells, lists), "corner_grid": _flat(lat.corner_grid, lists)}


def _keys_to_list(keys, lists):
    out = [{"frame": k.frame, "kind": k.kind, "V": _flat(k.V, lists),
            "strokes": strokes_to_dict(k.strokes, lists)} for k in keys]
    for d, k in zip(out, keys):
        if k.match_speed is not None:       # optional (schema 3)
            d["match_speed"] = k.match_speed
    return out


def _segment_to_dict(sg, parents=None, lists=True):
    d = {"spacing": sg.spacing.to_dict(), "fade": sg.fade}
    if len(sg.pins):
        d["pins"] = _flat(sg.pins, lists)
    if sg.share is not None:
        d["share"] = float(sg.share)
    if sg.link is not None and parents is not None:
        link = {"parent": parents[id(sg.link.parent)]}
        if sg.link.corners is not None:
            link["cell"] = _flat(sg.link.corners.cell, lists)
            link["uv"] = _flat(sg.link.corners.uv, lists)
        d["link"] = link
    if sg.pivot is not None:        # optional: files from before pivots have none
        d["pivot"] = {"constraint": sg.pivot.constraint, "path": sg.pivot.path}
    return d


def _constraints_to_list(constraints):
    return [{"id": c.id, "cell": c.cell, "uv": c.uv.tolist(),
             "active": [int(a) for a in c.active],
             "trajectories": [t.to_dict() for t in c.trajectories],
             "chain_prev": list(c.chain_prev or ()), "leader": list(c.leader or ()),
             "edited": [int(x) for x in c.edited], **({"match_speed": 1} if c.match_speed else {}),
             **({"weights": list(c.weights)} if c.weights is not None else {}),
             **({"slide": [x for p in c.slide for x in p]} if c.slide is not None else {})}
            for c in constraints]


def _parent_to_dict(p, owner, lists):
    # a parent key the embedding holds itself (the usual case) is stored as its index;
    # an owner key may be a stand-in for the real one, held as its ``key``
    held = {id(getattr(k, "key", k)): i for i, k in enumerate(owner.keys)}
    keys = [{"key": held[id(k)]} if id(k) in held else _keys_to_list([k], lists)[0] for k in p.keys]
    d = {"keys": keys, "segment": _segment_to_dict(p.segments[0], lists=lists),
         "constraints": _constraints_to_list(p.constraints)}
    if p.lattice is not owner.lattice and not p.lattice.equals(owner.lattice):
        d["lattice"] = _lattice_to_dict(p.lattice, lists)   # (an equal lattice reads back as the owner's)
    return d


def _embedding_to_dict(e, lists=True):
    parents = {}
    for sg in e.segments:
        if sg.link is not None and id(sg.link.parent) not in parents:
            parents[id(sg.link.parent)] = (len(parents), sg.link.parent)
    index = {k: v[0] for k, v in parents.items()}
    d = {
        "id": e.id, "name": e.name, "color": list(e.color),
        "lattice": _lattice_to_dict(e.lattice, lists),
        "keys": _keys_to_list(e.keys, lists),
        "segments": [_segment_to_dict(sg, index, lists) for sg in e.segments],
        "constraints": _constraints_to_list(e.constraints),
    }
    if parents:
        d["parents"] = [_parent_to_dict(p, e, lists) for _, p in parents.values()]
    return d


def to_dict(model, lists=True):
    """Plain-value stored form of a LayerAnimation (see module docstring).

    ``lists=False`` gives the same form with the long numeric arrays (points,
    offsets, attribute data, cells, corner grid, key lattices) left as flat
    numpy arrays of the same values and dtypes instead of lists: for an
    encoder that stores arrays directly (``grease_pencil/store.py``), which
    saves the conversion to Python numbers and back.
    """
    return {"schema": SCHEMA, "plane": model.plane, "next_id": model.next_id,
            "boundaries": list(model.boundaries),
            "embeddings": [_embedding_to_dict(e, lists) for e in model.embeddings]}


# -- reading -------------------------------------------------------------------
def _get(d, key, path, kind=None):
    if not _is_mapping(d):
        raise StorageError(path, "expected a dictionary")
    if key not in d:
        raise StorageError(f"{path}.{key}", "missing")
    v = d[key]
    if kind is not None:
        _check_kind(v, kind, f"{path}.{key}")
    return v


def _is_mapping(d):
    return hasattr(d, "keys") and hasattr(d, "__getitem__") and not isinstance(d, (str, bytes))


def _is_sequence(v):
    return hasattr(v, "__len__") and hasattr(v, "__getitem__") and not isinstance(v, (str, bytes)) \
        and not _is_mapping(v)


def _check_kind(v, kind, path):
    ok = {"int": lambda x: isinstance(x, (int, np.integer)) and not isinstance(x, bool),
          "number": lambda x: isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool),
          "str": lambda x: isinstance(x, str),
          "dict": _is_mapping,
          "list": _is_sequence}[kind](v)
    if not ok:
        raise StorageError(path, f"expected {kind}, got {type(v).__name__}")
    if kind == "number" and not np.isfinite(float(v)):
        raise StorageError(path, "is not a finite number")


def _numbers(v, path, dtype=np.float64, length=None, multiple=1, finite=True):
    """A flat numeric array from a list (or Blender ID-property array), validated."""
    _check_kind(v, "list", path)
    try:
        a = np.asarray(v)
    except (TypeError, ValueError):
        raise StorageError(path, "expected a list of numbers") from None
    if a.size == 0:
        a = a.reshape(0)
    if a.ndim != 1:
        raise StorageError(path, "expected a flat list of numbers")
    if dtype is np.int64:
        if a.size and a.dtype.kind not in "iu":
            raise StorageError(path, "expected a list of integers")
        a = a.astype(np.int64)
    else:
        if a.size and a.dtype.kind not in "iuf":
            raise StorageError(path, "expected a list of numbers")
        a = a.astype(np.float64)
        if finite and not np.all(np.isfinite(a)):
            raise StorageError(path, "holds NaN or infinite values")
    if length is not None and a.size != length:
        raise StorageError(path, f"expected {length} values, got {a.size}")
    if a.size % multiple:
        raise StorageError(path, f"expected a multiple of {multiple} values, got {a.size}")
    return a


def _array_from(d, n, path):
    dtype_s = _get(d, "dtype", path, "str")
    try:
        dtype = np.dtype(dtype_s)
    except TypeError:
        raise StorageError(f"{path}.dtype", f"unknown dtype {dtype_s!r}") from None
    if dtype.kind not in "biuf":
        raise StorageError(f"{path}.dtype", f"unsupported dtype {dtype_s!r}")
    shape = [int(x) for x in _numbers(_get(d, "shape", path), f"{path}.shape", np.int64)]
    if any(x < 1 for x in shape):
        raise StorageError(f"{path}.shape", "dimensions must be positive")
    width = int(np.prod(shape)) if shape else 1
    if dtype.kind == "f":
        data = _numbers(_get(d, "data", path), f"{path}.data", finite=False, length=n * width)
        if np.any(np.isnan(data)):
            raise StorageError(f"{path}.data", "holds NaN values")
    else:
        data = _numbers(_get(d, "data", path), f"{path}.data", np.int64, length=n * width)
    return data.astype(dtype).reshape((n,) + tuple(shape))


def strokes_from_dict(d, path="strokes"):
    pts = _numbers(_get(d, "points", path), f"{path}.points", multiple=2).reshape(-1, 2)
    off = _numbers(_get(d, "offsets", path), f"{path}.offsets", np.int64)
    if off.size < 1 or off[0] != 0 or np.any(np.diff(off) < 0) or off[-1] != len(pts):
        raise StorageError(f"{path}.offsets", "must rise from 0 to the number of points")
    n_s = off.size - 1
    pa = {str(k): _array_from(v, len(pts), f"{path}.point_attrs.{k}")
          for k, v in _get(d, "point_attrs", path, "dict").items()}
    sa = {str(k): _array_from(v, n_s, f"{path}.stroke_attrs.{k}")
          for k, v in _get(d, "stroke_attrs", path, "dict").items()}
    for name, a in ((k, v) for k, v in d["point_attrs"].items()):
        if np.dtype(a["dtype"]) == np.bool_:
            pa[name] = pa[name].astype(bool)
    for name, a in ((k, v) for k, v in d["stroke_attrs"].items()):
        if np.dtype(a["dtype"]) == np.bool_:
            sa[name] = sa[name].astype(bool)
    return Strokes(pts, off, pa, sa, validate=False)


def _ref(v, path):
    a = _numbers(v, path, np.int64)
    if a.size == 0:
        return None
    if a.size != 2:
        raise StorageError(path, "expected [embedding id, constraint id] or []")
    return int(a[0]), int(a[1])


def _lattice_from(ld, lp):
    h = float(_get(ld, "cell_size", lp, "number"))
    if h <= 0:
        raise StorageError(f"{lp}.cell_size", "must be positive")
    origin = _numbers(_get(ld, "origin", lp), f"{lp}.origin", length=2)
    cells = _numbers(_get(ld, "cells", lp), f"{lp}.cells", np.int64, multiple=2).reshape(-1, 2)
    grid = _numbers(_get(ld, "corner_grid", lp), f"{lp}.corner_grid", np.int64, multiple=2).reshape(-1, 2)
    if len(cells) == 0:
        raise StorageError(f"{lp}.cells", "a lattice needs at least one cell")
    try:
        lat = Lattice(cells, h, origin)
    except TransientError as err:
        raise StorageError(lp, str(err)) from None
    if lat.n_cells != len(cells) or not np.array_equal(lat.corner_grid, grid):
        raise StorageError(f"{lp}.corner_grid", "does not match the cells (duplicate cells or "
                                                "corners out of order)")
    return lat


def _key_from(kd, K, kp):
    kind = _get(kd, "kind", kp, "str")
    if kind not in KINDS:
        raise StorageError(f"{kp}.kind", f"must be one of {KINDS}")
    V = _numbers(_get(kd, "V", kp), f"{kp}.V", length=2 * K).reshape(K, 2)
    match = kd["match_speed"] if "match_speed" in kd else None   # optional (schema 3)
    if match is not None:
        match = int(_get(kd, "match_speed", kp, "int"))
    return Key(int(_get(kd, "frame", kp, "int")), kind, V,
               strokes_from_dict(_get(kd, "strokes", kp, "dict"), f"{kp}.strokes"), match)


def _keys_from(items, K, path):
    return [_key_from(kd, K, f"{path}[{i}]") for i, kd in enumerate(items)]


def _segment_from(sd, sp, parents=None, K=0):
    fade = _get(sd, "fade", sp, "str")
    if fade not in FADES:
        raise StorageError(f"{sp}.fade", f"must be one of {FADES}")
    try:
        chart = SpacingChart.from_dict(_to_plain(_get(sd, "spacing", sp, "dict")))
    except TransientError as err:
        raise StorageError(f"{sp}.spacing", str(err)) from None
    except (TypeError, ValueError, KeyError, IndexError) as err:
        raise StorageError(f"{sp}.spacing", f"unreadable ({err})") from None
    pins = None   # optional (files saved before pins have none)
    if "pins" in sd:
        pins = _numbers(sd["pins"], f"{sp}.pins", multiple=4).reshape(-1, 4)
    share = None  # optional (schema 2): the segment's share of the motion
    if "share" in sd:
        share = float(_get(sd, "share", sp, "number"))
        if share <= 0:
            raise StorageError(f"{sp}.share", "must be positive")
    link = None   # optional (schema 2): an unedited half of a split
    if "link" in sd and parents is not None:
        lp = f"{sp}.link"
        j = int(_get(sd["link"], "parent", lp, "int"))
        if not 0 <= j < len(parents):
            raise StorageError(f"{lp}.parent", f"must be in 0..{len(parents) - 1}")
        corners = None
        if "cell" in sd["link"]:
            cell = _numbers(_get(sd["link"], "cell", lp), f"{lp}.cell", np.int64, length=K)
            uv = _numbers(_get(sd["link"], "uv", lp), f"{lp}.uv", length=2 * K).reshape(K, 2)
            corners = LatticeEmbedding(cell, uv)
        link = SplitLink(parents[j], corners)
    return Segment(chart, fade, pins, share, link, _pivot_from(sd, sp))


def _pivot_from(sd, sp):
    """A segment's optional pivot (beyond the paper, §8.2), or None; its
    constraint is checked with the embedding (``check_embedding``)."""
    if "pivot" not in sd:
        return None
    pp = f"{sp}.pivot"
    pd = _get(sd, "pivot", sp, "dict")
    path = _get(pd, "path", pp, "str")
    if path not in PIVOT_PATHS:
        raise StorageError(f"{pp}.path", f"must be one of {PIVOT_PATHS}")
    return Pivot(int(_get(pd, "constraint", pp, "int")), path)


def _constraints_from(items, lat, path):
    cons = []
    for j, cd in enumerate(items):
        cp = f"{path}[{j}]"
        cell = int(_get(cd, "cell", cp, "int"))
        if not 0 <= cell < lat.n_cells:
            raise StorageError(f"{cp}.cell", f"must be in 0..{lat.n_cells - 1}")
        uv = _numbers(_get(cd, "uv", cp), f"{cp}.uv", length=2)
        active = _numbers(_get(cd, "active", cp), f"{cp}.active", np.int64)
        trajs = []
        for t, td in enumerate(_get(cd, "trajectories", cp, "list")):
            try:
                trajs.append(BezierTrajectory.from_dict(_to_plain(td)))
            except TransientError as err:
                raise StorageError(f"{cp}.trajectories[{t}]", str(err)) from None
            except (TypeError, ValueError, KeyError, IndexError, AttributeError) as err:
                raise StorageError(f"{cp}.trajectories[{t}]", f"unreadable ({err})") from None
        # "edited" came after the first files: an entry without it has no edited trajectory
        edited = cd.get("edited") if hasattr(cd, "get") else None
        if edited is not None:
            edited = _numbers(edited, f"{cp}.edited", np.int64)
            if len(edited) != len(active):
                raise StorageError(f"{cp}.edited", f"needs {len(active)} flags, got {len(edited)}")
            edited = edited.astype(bool)
        # soft weights and sliding directions (beyond the paper §8.2) are optional: older
        # entries hold hard, fixed constraints
        weights = slide = None
        if "weights" in cd:
            weights = _numbers(_get(cd, "weights", cp), f"{cp}.weights", length=len(active))
            if np.any((weights < 0) | (weights > 1)):
                raise StorageError(f"{cp}.weights", "must be in [0, 1]")
        if "slide" in cd:
            slide = _numbers(_get(cd, "slide", cp), f"{cp}.slide")
            if len(slide) < 4 or len(slide) % 2:
                raise StorageError(f"{cp}.slide", "must be two or more points (x, y)")
        cons.append(Constraint(int(_get(cd, "id", cp, "int")), cell, uv, active.astype(bool), trajs,
                               _ref(_get(cd, "chain_prev", cp), f"{cp}.chain_prev"),
                               _ref(_get(cd, "leader", cp), f"{cp}.leader"), edited,
                               bool(_get(cd, "match_speed", cp, "int")) if "match_speed" in cd else False,
                               weights, slide))
    return cons


def _parent_from(pd, owner_lattice, owner_keys, eid, color, name, path):
    lat = owner_lattice
    if _is_mapping(pd) and "lattice" in pd:
        lat = _lattice_from(_get(pd, "lattice", path, "dict"), f"{path}.lattice")
        lat = owner_lattice if lat.equals(owner_lattice) else lat
    keys = []
    for i, kd in enumerate(_get(pd, "keys", path, "list")):
        kp = f"{path}.keys[{i}]"
        if _is_mapping(kd) and "key" in kd:
            j = int(_get(kd, "key", kp, "int"))
            if not 0 <= j < len(owner_keys) or lat is not owner_lattice:
                raise StorageError(f"{kp}.key", f"must be a key of the embedding (0..{len(owner_keys) - 1})")
            keys.append(owner_keys[j])
        else:
            keys.append(_key_from(kd, lat.n_corners, kp))
    seg = _segment_from(_get(pd, "segment", path, "dict"), f"{path}.segment")
    cons = _constraints_from(_get(pd, "constraints", path, "list"), lat, f"{path}.constraints")
    if len(keys) != 2 or any(len(c.active) != 1 or len(c.trajectories) != 1 for c in cons):
        raise StorageError(path, "a parent interval needs two keys and one entry per constraint")
    return Embedding(eid, color, lat, keys, [seg], cons, name)


def _embedding_from(d, path):
    eid = int(_get(d, "id", path, "int"))
    name = _get(d, "name", path, "str")
    color = _numbers(_get(d, "color", path), f"{path}.color", length=3)
    lat = _lattice_from(_get(d, "lattice", path, "dict"), f"{path}.lattice")
    K = lat.n_corners
    keys = _keys_from(_get(d, "keys", path, "list"), K, f"{path}.keys")
    parents = [_parent_from(pd, lat, keys, eid, color, name, f"{path}.parents[{j}]")
               for j, pd in enumerate(_get(d, "parents", path, "list") if "parents" in d else ())]
    segs = [_segment_from(sd, f"{path}.segments[{s}]", parents, K)
            for s, sd in enumerate(_get(d, "segments", path, "list"))]
    cons = _constraints_from(_get(d, "constraints", path, "list"), lat, f"{path}.constraints")
    for s, sg in enumerate(segs):       # (an embedding drops a pivot whose constraint is gone)
        if sg.pivot is not None and sg.pivot.constraint not in [c.id for c in cons]:
            raise StorageError(f"{path}.segments[{s}].pivot.constraint", "must be one of the embedding's "
                                                                          "constraints")
    return Embedding(eid, color, lat, keys, segs, cons, name)


def _to_plain(v):
    """Blender ID-property groups/arrays -> dicts/lists (plain values pass through).

    Flat numeric lists are left as they are (validation reads them in bulk);
    only containers of groups are walked.
    """
    if _is_mapping(v):
        return {str(k): _to_plain(v[k]) for k in v.keys()}
    if _is_sequence(v):
        if hasattr(v, "to_list") and hasattr(v, "typecode"):
            return v  # an ID-property array: numbers only, read in bulk later
        if len(v) and (_is_mapping(v[0]) or _is_sequence(v[0])):
            return [_to_plain(x) for x in v]
        return v
    return v


def repair_attributes(d):
    """Replace NaN and infinite values of the float stroke attributes of a stored form.

    Files saved before input was checked may hold a NaN radius or opacity
    (positions were always refused). Each such value becomes the median of
    the finite values of the same attribute in that stroke set (0 when none
    is finite), so :func:`from_dict` reads the file. Works in place on the
    plain form (``data`` lists or numpy arrays) and returns the number of
    values replaced; forms it does not recognise are left to
    :func:`from_dict` to report.
    """
    count = 0
    embeddings = d.get("embeddings") if _is_mapping(d) else None
    for e in embeddings if _is_sequence(embeddings) else ():
        keys = e.get("keys") if _is_mapping(e) else None
        for k in keys if _is_sequence(keys) else ():
            strokes = k.get("strokes") if _is_mapping(k) else None
            if not _is_mapping(strokes):
                continue
            for group in ("point_attrs", "stroke_attrs"):
                attrs = strokes.get(group)
                for a in attrs.values() if _is_mapping(attrs) else ():
                    if not _is_mapping(a) or "data" not in a or not str(a.get("dtype", "")).startswith(("<f", "f", ">f")):
                        continue
                    try:
                        data = np.asarray(a["data"], dtype=np.float64)
                    except (TypeError, ValueError):
                        continue
                    bad = ~np.isfinite(data)
                    if bad.any():
                        good = data[~bad]
                        data = data.copy()
                        data[bad] = float(np.median(good)) if good.size else 0.0
                        a["data"] = data
                        count += int(bad.sum())
    return count


def from_dict(d):
    """Rebuild a LayerAnimation from its stored form, validating everything.

    Raises
    ------
    StorageError
        Naming the offending path; nothing else escapes.
    """
    try:
        return _from_dict(d)
    except StorageError:
        raise
    except TransientError as err:
        raise StorageError("", str(err)) from None
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as err:
        raise StorageError("", f"unreadable stored animation ({type(err).__name__}: {err})") from None


def _from_dict(d):
    if not _is_mapping(d):
        raise StorageError("", "the stored animation must be a dictionary")
    version = _get(d, "schema", "", "int")
    if version > SCHEMA:
        raise StorageError("schema", f"version {version} was saved by a newer Transient Embeddings "
                                     f"(this one reads up to {SCHEMA}); update the extension")
    if version < 1:
        raise StorageError("schema", f"unknown version {version}")
    declared(d)       # sizes first: nothing is built for a form past the limits
    d = _to_plain(d)
    while version < SCHEMA:
        d = MIGRATIONS[version](d)
        version += 1
    plane = _get(d, "plane", "", "str")
    if plane not in ("FRONT", "SIDE", "TOP"):
        raise StorageError("plane", "must be FRONT, SIDE or TOP")
    boundaries = _numbers(_get(d, "boundaries", ""), "boundaries", np.int64)
    if boundaries.size < 2 or np.any(np.diff(boundaries) <= 0):
        raise StorageError("boundaries", "need at least two strictly increasing frames")
    embs = [_embedding_from(e, f"embeddings[{i}]")
            for i, e in enumerate(_get(d, "embeddings", "", "list"))]
    next_id = int(_get(d, "next_id", "", "int"))
    try:
        return LayerAnimation(boundaries.tolist(), embs, plane=plane, next_id=next_id)
    except TransientError as err:
        # name the embedding when the message does
        raise StorageError("embeddings", str(err)) from None
