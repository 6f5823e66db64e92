# SPDX-License-Identifier: GPL-3.0-or-later
"""The stored form in ID properties: exact round trips, encoding rules, the cache.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0). Equalities are exact.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import drawings as D  # noqa: E402

from transient_embeddings.core import storage  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402
from transient_embeddings.grease_pencil import store  # noqa: E402
from transient_embeddings.grease_pencil.errors import StoredDataError  # noqa: E402


@pytest.fixture
def data():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    store.invalidate()
    gp = bpy.data.grease_pencils.new("GP")
    obj = bpy.data.objects.new("GP", gp)
    bpy.context.scene.collection.objects.link(obj)
    return gp


def rich_model():
    """A model touching every stored field: breakdowns, constraints (fitted and
    static trajectories), chains, fades, eased spacing, float32/int/bool attributes."""
    a = D.rough_fish(seed=1)
    b = D.rough_fish(seed=2, bend=0.2, offset=(0.4, 0.1))
    m = LayerAnimation.from_key_drawings({1: a, 13: b}, 25, 0.13)
    m.register(0, 1, b)
    m.split_interval(7)
    c = m.add_constraint(0, a.points[5])
    m.set_fade(0, 0, "IN")
    m.chain_constraint(0, c, 1)
    m.separate_strokes(1, [0, 1, 2])
    return m


def test_model_round_trips_exactly(data):
    m = rich_model()
    plain = storage.to_dict(m)
    data[store.PROP] = {"x": store.model_form(m)}
    back = store.decode(data[store.PROP]["x"])
    assert back == plain                       # every float and int, bit for bit
    m2 = storage.from_dict(back)
    assert storage.to_dict(m2) == plain
    for f in range(0, 27):
        s, t = m.evaluate(f), m2.evaluate(f)
        assert np.array_equal(s.points, t.points) and np.array_equal(s.offsets, t.offsets)


def test_reused_embedding_forms_match_a_fresh_encoding(data):
    # model_form re-encodes only replaced embeddings; after every kind of edit
    # the stored form must be the full encoding of the new model
    m = rich_model()
    b = D.rough_fish(seed=2, bend=0.2, offset=(0.4, 0.1))
    edits = [lambda x: x.set_fade(0, 0, "OUT"), lambda x: x.move_boundary(13, 15),
             lambda x: x.register(0, 1, b), lambda x: x.remove_constraint(0, x.embedding(0).constraints[0].id),
             lambda x: x.split_interval(4), lambda x: x.remove_interval(4),
             lambda x: x.add_interval(5), lambda x: x.trace(x.embeddings[-1].id, "NEW_EMBEDDING")]
    for i, edit in enumerate(edits):
        data[f"m{i}a"] = store.model_form(m)
        m = m.copy()
        edit(m)
        m.validate()
        data[f"m{i}"] = store.model_form(m)
        assert store.decode(data[f"m{i}"]) == storage.to_dict(m), i
        assert storage.to_dict(store.parse({"token": "t", "model": data[f"m{i}"]})) == storage.to_dict(m)
    # and reuse happens: a fade edit of embedding 0 leaves the others' forms as they were
    first = store.model_form(m)
    m2 = m.copy()
    m2.set_fade(m.embeddings[0].id, 0, "IN")
    second = store.model_form(m2)
    assert second["embeddings"][0] is not first["embeddings"][0]
    assert all(a is b for a, b in zip(first["embeddings"][1:], second["embeddings"][1:]))
    # a registration onto the next key: only that key's strokes are encoded again
    m3 = m2.copy()
    m3.register(m2.embeddings[0].id, m2.embeddings[0].start_frame, D.rough_ball(seed=3))
    third = store.model_form(m3)
    keys2, keys3 = second["embeddings"][0]["keys"], third["embeddings"][0]["keys"]
    assert keys3[0]["strokes"] is keys2[0]["strokes"]              # the start key
    assert keys3[1]["strokes"] is not keys2[1]["strokes"]          # the registered key
    data["third"] = third
    assert store.decode(data["third"]) == storage.to_dict(m3)


def _stored(v):
    """(typecode, values) of every ID-property array of a stored subtree, nested like it."""
    if hasattr(v, "typecode"):
        return v.typecode, list(v)
    if hasattr(v, "keys"):
        return {k: _stored(v[k]) for k in v.keys()}
    if isinstance(v, (list, tuple)) or (hasattr(v, "__len__") and not isinstance(v, str)):
        return [_stored(x) for x in v]
    return v


def test_model_form_stores_what_the_plain_form_stores(data):
    # model_form encodes core's array form (no lists); the ID properties must be
    # those of the plain list form: same array types (float32, double, int32), same values
    m = rich_model()
    data["arrays"] = store.model_form(m)
    data["lists"] = store.encode(storage.to_dict(m))
    assert _stored(data["arrays"]) == _stored(data["lists"])


def test_round_trip_through_a_file(data, tmp_path):
    m = rich_model()
    key = store.new_key(data)
    store.write_entry(data, key, {"name": "Lines", "output": "Lines (inbetweens)", "plane": "FRONT",
                                  "model": store.model_form(m), "baked": 0})
    path = str(tmp_path / "s.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    gp = bpy.data.grease_pencils["GP"]
    k, entry = store.find_entry(gp, "Lines")
    assert k == key
    assert storage.to_dict(store.load(gp, k, entry)) == storage.to_dict(m)


@pytest.mark.parametrize("value", [
    [0.1, 1e300, -0.0, 5e-324, float(np.float32(1 / 3))],
    [1, -2, 2 ** 31 - 1, -2 ** 31],
    [], {}, "", "text", 0, -7, 2.5,
    [[1.0, 2.0], [3.0, 4.0]], [[[0.5, 1.5]] * 4] * 2,
    [{"a": 1}, {"b": [1.5, 2.5]}, {}],
    {"fit_error": None, "x": [None, None]},
    {"nested": {"deeper": {"list": [1, 2, 3]}}},
])
def test_encoding_round_trips(data, value):
    data["v"] = store.encode(value)
    assert store.decode(data["v"]) == value


def test_encoding_rules(data):
    data["b"] = store.encode([True, False])
    assert store.decode(data["b"]) == [1, 0]       # bools store as ints
    assert store.decode(store.encode(np.float32(0.1))) == float(np.float32(0.1))
    with pytest.raises(store.StoreError, match="32-bit"):
        store.encode([2 ** 31])
    with pytest.raises(store.StoreError, match="32-bit"):
        store.encode({"id": 2 ** 40})
    with pytest.raises(store.StoreError):
        store.encode({"x": object()})
    key = store.new_key(data)
    with pytest.raises(store.StoreError):   # Blender refuses mixed lists; nothing is written
        store.write_entry(data, key, {"name": "L", "x": store.encode([None, 1])})
    assert store.find_entry(data, "L") == (None, None)
    # float32 arrays where every value is a float32, doubles otherwise; same values back
    for i, (values, typecode) in enumerate((
            ([1.0, 2.0], "f"), ([0.1, 2.0], "d"), ([1.0, 1e300], "d"),
            ([float("inf"), -0.0, 0.5], "f"), ([float("nan"), 1.0], "d"),
            (np.float32([0.1, 0.3]), "f"), (np.array([0.1]), "d"), (np.array([5e-324, 1.0]), "d"))):
        data[f"f{i}"] = store.encode(values)       # new keys: see set_fields on reassigning
        assert data[f"f{i}"].typecode == typecode, values
        back = np.array(store.decode(data[f"f{i}"]), np.float64)
        want = np.asarray(values, np.float64)
        assert np.array_equal(back.view(np.int64), want.view(np.int64)), values   # bit for bit
    data["i"] = store.encode([1, 2])
    assert data["i"].typecode == "i"
    data["i64"] = store.encode(np.array([1, 2], np.int64))
    assert data["i64"].typecode == "i" and store.decode(data["i64"]) == [1, 2]
    data["b2"] = store.encode(np.array([True, False]))
    assert store.decode(data["b2"]) == [1, 0]
    data["e"] = store.encode(np.zeros((0, 2)))
    assert store.decode(data["e"]) == []
    with pytest.raises(store.StoreError, match="32-bit"):
        store.encode(np.array([2 ** 40]))
    for strict in ([0.5, "1"], [0.5, None]):     # never converted silently
        with pytest.raises((store.StoreError, TypeError)):
            data["m"] = store.encode(strict)
    # fields reassigned with other lengths are stored whole
    entry = store.ensure_root(data)
    store.set_fields(entry, r=[1.0, 2.0])
    store.set_fields(entry, r=[1.0, 2.0, 3.0], n=[1])
    store.set_fields(entry, n=[1, 2, 3, 4])
    assert store.decode(entry["r"]) == [1.0, 2.0, 3.0] and store.decode(entry["n"]) == [1, 2, 3, 4]


def test_cache_uses_tokens(data):
    m = rich_model()
    key = store.new_key(data)
    tok1 = store.write_entry(data, key, {"name": "L", "model": store.model_form(m)})
    entry = store.find_entry(data, "L")[1]
    first = store.load(data, key, entry)
    assert store.load(data, key, entry) is first           # cached
    m2 = m.copy()
    m2.move_boundary(13, 15)
    tok2 = store.write_entry(data, key, {"name": "L", "model": store.model_form(m2)})
    assert tok2 != tok1
    entry = store.find_entry(data, "L")[1]
    second = store.load(data, key, entry)
    assert 15 in second.boundaries and 13 not in second.boundaries
    # going back to the first token (what undo does) serves the first model again
    entry["model"] = store.model_form(m)
    entry["token"] = tok1
    assert store.load(data, key, entry) is first


def test_unreadable_entries(data):
    key = store.new_key(data)
    store.write_entry(data, key, {"name": "L", "model": {"schema": 1}})
    entry = store.find_entry(data, "L")[1]
    with pytest.raises(StoredDataError, match="layer 'L': model.plane"):
        store.load(data, key, entry)
    with pytest.raises(StoredDataError):   # failures are cached by token too
        store.load(data, key, entry)
    data[store.PROP]["layers"] = 5
    with pytest.raises(StoredDataError, match="layers"):
        store.entries(data)
    data[store.PROP] = {"version": store.VERSION + 1, "layers": {}}
    with pytest.raises(StoredDataError, match="newer"):
        store.entries(data)


def test_every_entry_field_is_one_row_of_the_table(data):
    """store.FIELDS is the one table of an entry's fields: the rooms' field names are
    rows of it, the layout in store's docstring lists each, check_entry checks each
    one's type, and an edit carries exactly the carried ones."""
    from transient_embeddings.grease_pencil import bake, end_key, sync, visibility
    for name in (bake.SUMS, visibility.FIELD, end_key.FIELD, sync.FIELD):
        assert name in store.FIELDS, name
    for name in store.FIELDS:
        assert f'"{name}"' in store.__doc__, name
    key = store.new_key(data)
    fields = {"name": "L", "output": "L (inbetweens)", "plane": "FRONT", "baked": 1,
              "baked_range": [3, 9], "baked_sums": np.arange(7, dtype=np.int32),
              "display": {"hidden": [2], "solo": -1}, "synced_keys": [1, 77, 13, 78]}
    store.write_entry(data, key, dict(fields, model={"schema": 1}))
    entry = store.entry_by_key(data, key)
    assert store.check_entry(key, entry) is entry
    carried = store.carried_fields(entry)
    assert set(carried) == {k for k in fields if store.FIELDS[k].carried}
    assert "baked_sums" not in carried and carried["synced_keys"] == [1, 77, 13, 78]
    for name, bad in (("display", 3), ("synced_keys", "x"), ("baked_range", [1, 2, 3])):
        store.set_fields(entry, **{name: bad})
        with pytest.raises(StoredDataError, match=rf"layers\.{key}\.{name}: expected"):
            store.check_entry(key, entry)
        store.set_fields(entry, **{name: fields[name]})
    store.check_entry(key, entry)
