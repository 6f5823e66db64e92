# SPDX-License-Identifier: GPL-3.0-or-later
"""Stored form: exact round trips, validation of corrupted forms, random edits."""

import copy
import json

import numpy as np
import pytest

import drawings
from transient_embeddings.core import storage
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.errors import StorageError, TransientError
from transient_embeddings.core.spacing import SpacingChart

from test_animation import fig5, H


def same_model(a, b):
    """Exact equality of two models through their stored forms and outputs."""
    return storage.to_dict(a) == storage.to_dict(b)


def populated_model():
    model, eg, er, eb = fig5()
    model.add_constraint(eb, model.embedding(eb).keys[0].strokes.points[5])
    model.set_spacing(eg, 0, SpacingChart.from_preset(0, 10, "EASE_OUT", 1.5))
    return model


def test_round_trip_is_exact():
    model = populated_model()
    d = storage.to_dict(model)
    json.dumps(d)                     # plain values only
    back = storage.from_dict(d)
    assert storage.to_dict(back) == d
    for f in range(-1, 31):
        a, b = model.evaluate(f), back.evaluate(f)
        assert a.equals(b), f


def test_round_trip_keeps_dtypes():
    model = populated_model()
    back = storage.from_dict(copy.deepcopy(storage.to_dict(model)))
    for ea, eb in zip(model.embeddings, back.embeddings):
        for ka, kb in zip(ea.keys, eb.keys):
            assert ka.strokes.equals(kb.strokes)
            for k, v in ka.strokes.point_attrs.items():
                assert kb.strokes.point_attrs[k].dtype == v.dtype


def _as_lists(v):
    if isinstance(v, dict):
        return {k: _as_lists(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_as_lists(x) for x in v]
    return v.tolist() if isinstance(v, np.ndarray) else v


def test_array_form_holds_the_same_values():
    # lists=False (what the Blender store encodes) differs only in holding
    # flat numpy arrays where the plain form holds lists; bools become int32
    model = populated_model()
    arrays = storage.to_dict(model, lists=False)
    assert _as_lists(arrays) == storage.to_dict(model)
    for e in arrays["embeddings"]:
        for k in e["keys"]:
            st = k["strokes"]
            assert st["points"].dtype == np.float64 and st["offsets"].dtype == np.int64
            for a in list(st["point_attrs"].values()) + list(st["stroke_attrs"].values()):
                assert a["data"].ndim == 1
                assert a["data"].dtype == (np.int32 if a["dtype"] == "|b1" else np.dtype(a["dtype"]))
    assert storage.to_dict(storage.from_dict(arrays)) == storage.to_dict(model)


def _corruptions(d):
    """(description, mutate(d)) pairs; each must raise StorageError."""
    def setp(path, value):
        def f(x):
            cur = x
            for p in path[:-1]:
                cur = cur[p]
            cur[path[-1]] = value
        return f

    def delp(path):
        def f(x):
            cur = x
            for p in path[:-1]:
                cur = cur[p]
            del cur[path[-1]]
        return f

    V = d["embeddings"][0]["keys"][1]["V"]
    ci = next(i for i, e in enumerate(d["embeddings"]) if e["constraints"])
    nan_V = list(V)
    nan_V[3] = float("nan")
    yield "future schema", setp(["schema"], 99)
    yield "schema string", setp(["schema"], "1")
    yield "missing boundaries", delp(["boundaries"])
    yield "boundaries not monotone", setp(["boundaries"], [0, 20, 10, 30])
    yield "boundaries of floats", setp(["boundaries"], [0.5, 10, 20, 30])
    yield "embeddings not a list", setp(["embeddings"], 3)
    yield "NaN in a lattice", setp(["embeddings", 0, "keys", 1, "V"], nan_V)
    yield "V too short", setp(["embeddings", 0, "keys", 1, "V"], V[:-2])
    yield "unknown key kind", setp(["embeddings", 0, "keys", 0, "kind"], "MIDDLE")
    yield "key off boundary", setp(["embeddings", 0, "keys", 1, "frame"], 7)
    yield "cells odd length", setp(["embeddings", 0, "lattice", "cells"],
                                   d["embeddings"][0]["lattice"]["cells"][:-1])
    yield "negative cell size", setp(["embeddings", 0, "lattice", "cell_size"], -1.0)
    yield "offsets past the points", setp(["embeddings", 0, "keys", 0, "strokes", "offsets"],
                                          d["embeddings"][0]["keys"][0]["strokes"]["offsets"][:-1] + [10 ** 6])
    yield "attribute rows", setp(["embeddings", 0, "keys", 0, "strokes", "point_attrs", "radius", "data"], [1.0])
    yield "bad dtype", setp(["embeddings", 0, "keys", 0, "strokes", "point_attrs", "radius", "dtype"], "<U8")
    yield "missing spacing", delp(["embeddings", 0, "segments", 0, "spacing"])
    yield "spacing garbage", setp(["embeddings", 0, "segments", 0, "spacing"], {"f0": "x"})
    yield "fade unknown", setp(["embeddings", 0, "segments", 0, "fade"], "SIDEWAYS")
    yield "constraint cell out of range", setp(["embeddings", ci, "constraints", 0, "cell"], 10 ** 6)
    yield "dangling chain", setp(["embeddings", ci, "constraints", 0, "chain_prev"], [77, 0])
    yield "trajectory garbage", setp(["embeddings", ci, "constraints", 0, "trajectories"], [{"a": 1}])
    yield "duplicate ids", setp(["embeddings", 1, "id"], d["embeddings"][0]["id"])
    yield "next_id too small", setp(["next_id"], 0)
    yield "not a dict", lambda x: x.clear()
    yield "colour of strings", setp(["embeddings", 0, "color"], ["r", "g", "b"])


def test_corrupted_forms_raise_storage_error_naming_the_path():
    d = storage.to_dict(populated_model())
    for name, mutate in _corruptions(d):
        bad = copy.deepcopy(d)
        mutate(bad)
        with pytest.raises(StorageError) as info:
            storage.from_dict(bad)
        assert str(info.value), name
    with pytest.raises(StorageError, match="newer"):
        storage.from_dict({**d, "schema": 99})
    with pytest.raises(StorageError):
        storage.from_dict("nonsense")
    with pytest.raises(StorageError):
        storage.from_dict(None)


def test_paths_name_the_offending_entry():
    d = storage.to_dict(populated_model())
    bad = copy.deepcopy(d)
    bad["embeddings"][1]["keys"][1]["V"][0] = float("inf")
    with pytest.raises(StorageError, match=r"embeddings\[1\]\.keys\[1\]\.V"):
        storage.from_dict(bad)


# -- seeded random operations --------------------------------------------------------
def _random_drawing(rng):
    n = int(rng.integers(1, 4))
    parts = [drawings.rough_ball((rng.uniform(-1, 1), rng.uniform(-1, 1)), rng.uniform(0.2, 0.5),
                                 seed=int(rng.integers(1 << 30)), n_strokes=int(rng.integers(2, 5)))
             for _ in range(n)]
    from transient_embeddings.core.strokes import Strokes
    return Strokes.concatenate(parts)


def _random_op(model, rng):
    b = model.boundaries
    embs = model.embeddings
    kind = rng.choice(["split", "split_end", "remove", "move", "add_int", "del_int", "shift",
                       "spacing", "tick", "fade", "constraint", "rm_constraint", "add_emb",
                       "rm_emb", "trace", "register", "separate"])
    e = embs[int(rng.integers(len(embs)))] if embs else None
    if kind == "split":
        f = int(rng.integers(b[0], b[-1]))
        model.split_interval(f)
    elif kind == "split_end":
        model.split_interval(int(rng.integers(b[0], b[-1])), make_end_keys=True)
    elif kind == "remove":
        model.remove_interval(int(rng.choice(b[:-1])))
    elif kind == "move":
        i = int(rng.integers(len(b)))
        model.move_boundary(b[i], b[i] + int(rng.integers(-4, 5)))
    elif kind == "add_int":
        model.add_interval(int(rng.integers(1, 8)), before=bool(rng.random() < 0.3))
    elif kind == "del_int":
        model.delete_empty_interval(int(rng.choice(b[:-1])))
    elif kind == "shift" and e is not None:
        k = int(rng.integers(1, len(e.keys)))
        V = e.keys[k].V + rng.normal(0, 0.05, e.keys[k].V.shape) + rng.normal(0, 0.3, 2)
        model.set_key_lattice(e.id, e.keys[k].frame, V)
    elif kind == "spacing" and e is not None:
        s = int(rng.integers(e.n_segments))
        sp = e.segments[s].spacing
        preset = str(rng.choice(["LINEAR", "EASE_IN", "EASE_OUT", "EASE_IN_OUT", "HALVES_START", "HALVES_END"]))
        model.set_spacing(e.id, s, SpacingChart.from_preset(sp.f0, sp.f1, preset, float(rng.uniform(0, 2))))
    elif kind == "tick" and e is not None:
        s = int(rng.integers(e.n_segments))
        sp = e.segments[s].spacing
        if sp.f1 - sp.f0 >= 2:
            f = int(rng.integers(sp.f0 + 1, sp.f1))
            model.set_spacing(e.id, s, sp.set_tick(f, float(rng.uniform(0, 1)), clamp=True))
    elif kind == "fade" and e is not None:
        model.set_fade(e.id, int(rng.integers(e.n_segments)), str(rng.choice(["NONE", "IN", "OUT"])))
    elif kind == "constraint" and e is not None:
        p = e.keys[0].strokes.points[int(rng.integers(e.keys[0].strokes.n_points))]
        model.add_constraint(e.id, p)
    elif kind == "rm_constraint" and e is not None and e.constraints:
        model.remove_constraint(e.id, e.constraints[0].id)
    elif kind == "add_emb":
        f = int(rng.choice(b[:-1]))
        model.add_embedding(f, _random_drawing(rng), H)
    elif kind == "rm_emb" and e is not None:
        model.remove_embedding(e.id)
    elif kind == "trace" and e is not None:
        model.trace(e.id, str(rng.choice(["BREAKDOWN", "NEW_EMBEDDING"])), int(rng.integers(0, 6)))
    elif kind == "register" and e is not None:
        k = int(rng.integers(len(e.keys) - 1))
        dest = _random_drawing(rng)
        model.register(e.id, e.keys[k].frame, dest, n_regularize=3, prealign="NONE")
    elif kind == "separate" and e is not None:
        n = e.keys[0].strokes.n_strokes
        if n >= 2:
            model.separate_strokes(e.id, rng.choice(n, size=int(rng.integers(1, n)), replace=False))
    return kind


def _check_invariants(model, rng):
    b = model.boundaries
    assert all(x < y for x, y in zip(b, b[1:]))
    for e in model.embeddings:
        assert all(k.frame in b for k in e.keys)
        for s, seg in enumerate(e.segments):
            sp = seg.spacing
            assert (sp.f0, sp.f1) == (e.keys[s].frame, e.keys[s + 1].frame)
            f = np.linspace(sp.f0, sp.f1, 64)
            assert np.all(np.diff(sp(f)) > 0)
    frames = list(range(b[0] - 1, b[-1] + 1))
    for f in rng.choice(frames, size=min(len(frames), 6), replace=False):
        out = model.evaluate(int(f))
        assert np.all(np.isfinite(out.points))
        for v in out.point_attrs.values():
            assert np.all(np.isfinite(v))


def test_random_operations_keep_invariants():
    rng = np.random.default_rng(20231)
    n_ops, done, refused = 0, {}, 0
    while n_ops < 2000:
        model = LayerAnimation.from_key_drawings(
            {0: _random_drawing(rng), int(rng.integers(4, 10)): _random_drawing(rng)},
            end_frame=16, cell_size=H)
        for _ in range(100):
            before = storage.to_dict(model)
            try:
                kind = _random_op(model, rng)
                done[kind] = done.get(kind, 0) + 1
            except TransientError:
                refused += 1
                assert storage.to_dict(model) == before   # refused: unchanged
            n_ops += 1
            _check_invariants(model, rng)
            if n_ops % 10 == 0:
                d = storage.to_dict(model)
                back = storage.from_dict(copy.deepcopy(d))
                assert storage.to_dict(back) == d
                f = int(rng.integers(model.boundaries[0], model.boundaries[-1]))
                assert back.evaluate(f).equals(model.evaluate(f))
    print(f"{n_ops} random edits: {done}, {refused} refused")
    assert len(done) >= 12
