# SPDX-License-Identifier: GPL-3.0-or-later
"""The check of the stored model before an edit (store.verified, store.stored_check).

An edit compares what is stored with records of what was last written or
parsed: each packed embedding's arrays byte for byte (no checksum of the
whole model), the embeddings an edit left alone taking the records of the
forms they were stored from. These tests make sure that shortcut still finds
every hand edit of the stored property (a pipeline script's: the token stays)
before an edit builds on the model it cached: in the embeddings an edit
touches or leaves alone, in place or replaced, in the model's other fields,
after undo, and that an unreadable hand edit is refused with no change.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0). Equalities are exact.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from transient_embeddings.core import storage  # noqa: E402
from transient_embeddings.grease_pencil import encoding, session, store, store_check  # noqa: E402
import harness  # noqa: E402  (tests/blender/harness.py)
import scenes  # noqa: E402

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)

LAYER = "Lines"


def new_scene():
    obj = scenes.animated_balls()
    bpy.context.scene.frame_set(7)
    return obj


def entry(obj):
    return store.find_entry(obj.data, LAYER)[1]


def groups(obj):
    """{stored name: packed group} of the layer's embeddings, in order."""
    g = entry(obj)["model"]["embeddings"]
    return {k: g[k] for k in g.keys() if k != encoding._LIST}


def untouched(obj):
    """The stored name of an embedding Set Spacing at frame 7 leaves alone, and the
    name of the one it changes."""
    active = {f"e{e.id}" for e, _ in session.get_model(obj, LAYER).embeddings_at(7)}
    names = list(groups(obj))
    changed = [n for n in names if n in active]
    others = [n for n in names if n not in active]
    assert others and changed
    return others[0], changed[0]


def stored_model(obj):
    return storage.to_dict(store.parse(entry(obj)))


def model_now(obj):
    return storage.to_dict(session.get_model(obj, LAYER))


class Spy:
    """Records what :func:`.store.verified` answers while it is installed."""

    def __enter__(self):
        self.answers, self.real = [], store.verified

        def spy(*args, **kwargs):
            ok = self.real(*args, **kwargs)
            self.answers.append(ok)
            return ok
        store.verified = spy
        return self

    def __exit__(self, *exc):
        store.verified = self.real


def picked_up(obj, edit):
    """Run ``edit()`` (a hand edit), then Set Spacing: the check before it finds the
    hand edit (the cached model is dropped and the stored one parsed) and the edit
    is built on it; returns (the stored model right after the hand edit, after
    Set Spacing)."""
    edit()
    hand = stored_model(obj)
    assert hand != model_now(obj)                  # the cached model does not hold it yet
    with Spy() as spy:
        assert bpy.ops.transient.set_spacing(preset='EASE_OUT') == {'FINISHED'}
    assert spy.answers[:1] == [False]              # found before the edit
    after = stored_model(obj)
    assert after == model_now(obj)                 # what is cached is what is stored
    return hand, after


def embedding(plain, name):
    """The plain stored embedding of stored name ``name``."""
    return next(e for e in plain["embeddings"] if f"e{e['id']}" == name)


def _f_values(group):
    return np.array(group["f"], dtype=np.float32)


def test_an_in_place_edit_of_an_array_an_edit_leaves_alone_is_picked_up():
    """The stored float32 array of an embedding Set Spacing does not touch, changed in
    place (same property, same length): found before the edit, kept by it."""
    obj = new_scene()
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}   # records from a write
    other, _ = untouched(obj)
    g = groups(obj)[other]
    v = _f_values(g)
    k = int(np.argmax(v != 0))

    def edit():
        groups(obj)[other]["f"][k] = float(v[k]) + 0.25
    hand, after = picked_up(obj, edit)
    assert _f_values(groups(obj)[other])[k] == np.float32(v[k] + 0.25)   # not overwritten
    assert embedding(hand, other) == embedding(after, other)        # left as the hand edit made it


def test_an_in_place_edit_of_the_embedding_an_edit_changes_is_picked_up():
    obj = new_scene()
    _, changed = untouched(obj)
    v = _f_values(groups(obj)[changed])
    k = int(np.argmax(v != 0))

    def edit():
        groups(obj)[changed]["f"][k] = float(v[k]) * 0.5 + 0.125
    picked_up(obj, edit)


def test_a_replaced_array_of_the_same_bytes_but_another_type_is_found():
    """The int32 array replaced by a float32 one holding the same bytes (a checksum of
    bytes alone would not see it): found, so the edit parses the stored model."""
    obj = new_scene()
    other, _ = untouched(obj)
    g = groups(obj)[other]
    ints = np.array(g["i"], dtype=np.int32)
    assert ints.size
    g["i"] = np.frombuffer(ints.tobytes(), np.float32).copy()
    key = store.find_entry(obj.data, LAYER)[0]
    assert store.verified(obj.data, key, entry(obj)) is False


def test_a_hand_edit_of_the_models_other_fields_is_picked_up():
    obj = new_scene()
    m = entry(obj)["model"]
    assert "next_id" in m.keys()
    n = m["next_id"]

    def edit():
        entry(obj)["model"]["next_id"] = n + 7
    picked_up(obj, edit)
    assert session.get_model(obj, LAYER).next_id == n + 7


def test_an_extra_item_in_a_packed_embedding_is_found():
    obj = new_scene()
    other, _ = untouched(obj)
    groups(obj)[other]["extra"] = 1              # an item the reader ignores: still a change
    key = store.find_entry(obj.data, LAYER)[0]
    assert store.verified(obj.data, key, entry(obj)) is False


def test_reordered_embeddings_are_found():
    """The stored embeddings' order is the model's: moving one to the end is an edit."""
    obj = new_scene()
    first = next(iter(groups(obj)))
    g = entry(obj)["model"]["embeddings"]
    kinds = {"f": np.float32, "d": np.float64, "i": np.int32}
    moved = {k: np.array(v, dtype=kinds[v.typecode]) if hasattr(v, "typecode") else v
             for k, v in g[first].items()}
    key = store.find_entry(obj.data, LAYER)[0]
    check = store._RECORDS[(store.state.uid(obj.data), key, store.token(entry(obj)))]
    record = dict(zip(check.names, check.packs))[first]
    del g[first]
    g[first] = moved                            # the same values, now last
    assert list(groups(obj))[-1] == first
    assert record.matches(groups(obj)[first])   # only the order changed
    assert store.verified(obj.data, key, entry(obj)) is False


def test_after_undo_a_hand_edit_of_an_untouched_embedding_is_picked_up():
    """Undo brings back a state this session wrote (its records reused) or parses
    it (records copied, shared with the previous check): a hand edit then is still
    found before the next edit."""
    obj = new_scene()
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    bpy.ops.ed.undo_push(message="ease in")
    assert bpy.ops.ed.undo() == {'FINISHED'}
    other, _ = untouched(obj)
    v = _f_values(groups(obj)[other])
    k = int(np.argmax(v != 0))

    def edit():
        groups(obj)[other]["f"][k] = float(v[k]) + 1.0
    picked_up(obj, edit)
    assert _f_values(groups(obj)[other])[k] == np.float32(v[k] + 1.0)
    store.invalidate()                             # parsed from scratch: the same again
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    k2 = (k + 1) % v.size
    w = float(_f_values(groups(obj)[other])[k2])

    def edit2():
        groups(obj)[other]["f"][k2] = w + 2.0
    picked_up(obj, edit2)
    assert _f_values(groups(obj)[other])[k2] == np.float32(w + 2.0)


def test_an_unreadable_hand_edit_of_an_untouched_embedding_refuses_the_edit_and_changes_nothing():
    obj = new_scene()
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    other, _ = untouched(obj)
    harness.edit_packed(groups(obj)[other], '"fade":"NONE"', '"fade":"BOGUS"')
    kept = obj.data[store.PROP].to_dict()
    with pytest.raises(RuntimeError, match=r"model\.embeddings\[\d+\]"):
        bpy.ops.transient.set_spacing(preset='EASE_OUT')
    assert obj.data[store.PROP].to_dict() == kept


def test_records_of_untouched_embeddings_are_shared_not_copied_per_edit():
    """An edit records only the embeddings it wrote: the others keep the record
    objects of the check before (memory grows with what an edit touches)."""
    obj = new_scene()
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    key = store.find_entry(obj.data, LAYER)[0]
    uid = store.state.uid(obj.data)
    first = store._RECORDS[(uid, key, store.token(entry(obj)))]
    assert bpy.ops.transient.set_spacing(preset='EASE_OUT') == {'FINISHED'}
    second = store._RECORDS[(uid, key, store.token(entry(obj)))]
    assert isinstance(first, store_check._Check) and isinstance(second, store_check._Check)
    other, changed = untouched(obj)
    a, b = dict(zip(first.names, first.packs)), dict(zip(second.names, second.packs))
    assert a[other] is b[other] and a[changed] is not b[changed]


def test_records_are_let_go_with_their_layer_and_on_invalidate():
    """A record holds a copy of the stored arrays: removing the animation drops its
    layer's records, and forgetting every cached model (a file loads) drops them all."""
    obj = new_scene()
    uid = store.state.uid(obj.data)
    key = store.find_entry(obj.data, LAYER)[0]
    assert any(k[:2] == (uid, key) for k in store._RECORDS)
    store.remove_entry(obj.data, key)
    assert not any(k[:2] == (uid, key) for k in store._RECORDS)
    new_scene()
    assert store._RECORDS
    store.invalidate()
    assert not store._RECORDS
