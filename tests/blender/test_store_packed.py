# SPDX-License-Identifier: GPL-3.0-or-later
"""Layout 4: each embedding stored packed, an edit rewriting only what it changed.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0). Equalities are exact.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import drawings as D  # noqa: E402

from transient_embeddings.core import storage  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402
from transient_embeddings.grease_pencil import encoding, session, store  # noqa: E402
from transient_embeddings.grease_pencil.errors import StoredDataError  # noqa: E402
import harness  # noqa: E402  (tests/blender/harness.py)
import scenes  # noqa: E402
from test_store import data  # noqa: E402,F401  (the fixture: an empty file with one GP data-block)

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def model():
    a = D.rough_fish(seed=1)
    b = D.rough_fish(seed=2, bend=0.2, offset=(0.4, 0.1))
    m = LayerAnimation.from_key_drawings({1: a, 13: b, 25: a}, 37, 0.13)
    m.register(0, 1, b)
    m.add_constraint(0, a.points[5])
    m.set_fade(0, 0, "IN")
    return m


def addresses(entry):
    """{stored name: the address of its ID property} of an entry's embeddings."""
    group = entry["model"]["embeddings"]
    return {k: repr(group[k]).rsplit("address=", 1)[1] for k in group.keys() if k != encoding._LIST}


def test_packed_embeddings_round_trip_bit_for_bit(data):
    m = model()
    key = store.new_key(data)
    store.write_entry(data, key, {"name": "L", "model": store.model_form(m)})
    entry = store.find_entry(data, "L")[1]
    group = entry["model"]["embeddings"]
    assert [k for k in group.keys() if k != encoding._LIST] == [f"e{e.id}" for e in m.embeddings]
    e0 = group[f"e{m.embeddings[0].id}"]
    assert sorted(e0.keys()) == sorted([encoding._PACK, "tree", "f", "d", "i"])   # five ID properties
    assert storage.to_dict(store.parse(entry)) == storage.to_dict(m)            # every value, bit for bit
    assert store.decode(entry["model"]) == storage.to_dict(m)
    # what the limits count is read from the packed text, not built
    counts = storage.declared(encoding.declared_view(entry["model"]))
    assert counts == storage.counts(m)


def test_special_floats_and_none_survive_packing(data):
    form = store.encode({"a": [1.5, float("nan"), float("inf"), -0.0, 5e-324], "b": None, "c": [], "s": "x"})
    back = encoding._unpack(store.pack(form), True, (None, "v"), [0])
    assert np.array_equal(back["a"], [1.5, np.nan, np.inf, -0.0, 5e-324], equal_nan=True)
    assert np.signbit(back["a"][3]) and back["b"] is None and list(back["c"]) == [] and back["s"] == "x"


def test_an_edit_rewrites_only_the_embeddings_it_changed():
    """Set Spacing on one embedding replaces that embedding's stored group and no
    other (Blender's undo then shares the untouched ones with the step before);
    after undo the next edit still writes in place."""
    obj = scenes.animated_balls()
    bpy.context.scene.frame_set(7)
    entry = store.find_entry(obj.data, "Lines")[1]
    before = addresses(entry)
    assert len(before) >= 2
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    entry = store.find_entry(obj.data, "Lines")[1]
    after = addresses(entry)
    changed = [k for k in before if before[k] != after[k]]
    active = session.get_model(obj, "Lines").embeddings_at(7)
    assert len(changed) == 1 and list(after) == list(before)
    assert storage.to_dict(store.parse(entry)) == storage.to_dict(session.get_model(obj, "Lines"))
    assert changed[0] in {f"e{e.id}" for e, _ in active}
    bpy.ops.ed.undo_push(message="ease in")
    assert bpy.ops.ed.undo() == {'FINISHED'}
    entry = store.find_entry(obj.data, "Lines")[1]
    undone = addresses(entry)
    assert bpy.ops.transient.set_spacing(preset='EASE_OUT') == {'FINISHED'}
    entry = store.find_entry(obj.data, "Lines")[1]
    again = addresses(entry)
    assert [k for k in undone if undone[k] != again[k]] == changed


def test_a_layout_3_entry_loads_and_the_next_edit_packs_it():
    obj = scenes.animated_balls()
    bpy.context.scene.frame_set(7)
    entry = store.find_entry(obj.data, "Lines")[1]
    expected = storage.to_dict(session.get_model(obj, "Lines"))
    harness.unpack_stored_model(entry)          # every embedding a tree of groups in a list, as 0.3 stored it
    store.invalidate()
    entry = store.find_entry(obj.data, "Lines")[1]
    assert isinstance(entry["model"]["embeddings"], list)
    assert storage.to_dict(session.get_model(obj, "Lines")) == expected
    assert bpy.ops.transient.set_fade(mode='NONE') == {'FINISHED'}
    entry = store.find_entry(obj.data, "Lines")[1]
    assert encoding._LIST in entry["model"]["embeddings"].keys()
    assert storage.to_dict(store.parse(entry)) == storage.to_dict(session.get_model(obj, "Lines"))


@pytest.mark.parametrize("edit, match", [
    (lambda g: g.__setitem__("tree", "{not json"), "unreadable packed value"),
    (lambda g: g.__setitem__("tree", g["tree"].replace('["f",0,', '["f",999999999,', 1)), "out of range"),
    (lambda g: g.__setitem__("tree", g["tree"].replace('["f",0,', '["q",0,', 1)), "out of range"),
    (lambda g: g.__setitem__("tree", "[" * 100 + "]" * 100), "nested more than"),
    (lambda g: g.__setitem__("f", "text"), "not a numeric array"),
])
def test_a_corrupted_packed_embedding_is_refused_naming_it(data, edit, match):
    m = model()
    key = store.new_key(data)
    store.write_entry(data, key, {"name": "L", "model": store.model_form(m)})
    entry = store.find_entry(data, "L")[1]
    group = entry["model"]["embeddings"]
    edit(group[f"e{m.embeddings[0].id}"])
    with pytest.raises(StoredDataError, match=match) as err:
        store.parse(entry)
    assert "model.embeddings[0]" in str(err.value)
