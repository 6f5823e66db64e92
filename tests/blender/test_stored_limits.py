# SPDX-License-Identifier: GPL-3.0-or-later
"""Any file is bounded (issue 19 §1): stored data past core.storage.LIMITS, nested
past store.MAX_DEPTH or too many layers is refused with a short message naming
its path, before anything is built; no traceback, no handler failure; an edit
that would pass a limit is refused before it is stored."""

import pytest

bpy = pytest.importorskip("bpy")

import scenes  # noqa: E402

from transient_embeddings.core import storage  # noqa: E402
from transient_embeddings.grease_pencil import session, state, store  # noqa: E402
from transient_embeddings.grease_pencil.errors import StoredDataError  # noqa: E402

pytestmark = pytest.mark.usefixtures("extension")


@pytest.fixture(scope="module")
def extension():
    yield from scenes.registered_extension()


def _entry(obj):
    return obj.data[store.PROP]["layers"]["L0"]


def _refused(obj, match):
    """The layer's stored data is refused with a short message matching ``match``;
    an operator says so without a traceback and a frame change records no bug."""
    store.invalidate()
    with pytest.raises(StoredDataError, match=match) as info:
        session.get_model(obj, "Lines")
    assert len(str(info.value)) < 300
    with pytest.raises(RuntimeError) as op:
        bpy.ops.transient.set_fade(mode='IN')
    assert "Traceback" not in str(op.value) and "Recursion" not in str(op.value)
    bpy.context.scene.frame_set(5)
    assert not state.unexpected_failures()
    return str(info.value)


def test_groups_nested_1000_deep_are_refused_naming_the_path():
    obj = scenes.animated_balls()
    plain = store.decode(_entry(obj))
    deep = 1
    for _ in range(1000):
        deep = {"g": deep}
    plain["model"]["embeddings"][0]["name"] = deep
    obj.data[store.PROP]["layers"]["L0"] = plain
    message = _refused(obj, r"model\.embeddings\[0\]\.name\.g\.g.*nested more than 32 levels")
    assert message.count(".g") < 10
    with pytest.raises(StoredDataError, match="nested"):
        store.decode(_entry(obj))
    store.model_digest(_entry(obj))           # iterative: no RecursionError
    bpy.ops.transient.remove_animation()      # the way to get rid of it still works
    assert store.PROP not in obj.data


def test_a_list_past_a_limit_is_refused_before_anything_is_built(monkeypatch):
    obj = scenes.animated_balls()
    plain = store.decode(_entry(obj))
    e = plain["model"]["embeddings"][0]
    e["keys"] = [dict(e["keys"][0], frame=f, kind="BREAKDOWN") for f in range(3000)]
    obj.data[store.PROP]["layers"]["L0"] = plain

    def built(*_):
        raise AssertionError("stored values were read")

    monkeypatch.setattr(store, "_model_values", built)
    message = _refused(obj, r"layer 'Lines': model\.embeddings\[0\]\.keys: at least 3,000 keys, "
                            rf"above the limit of {storage.LIMITS['keys']:,}")
    assert "BREAKDOWN" not in message


def test_too_many_layers_are_refused_by_count():
    obj = scenes.animated_balls()
    plain = store.decode(_entry(obj))
    for i in range(1, storage.LIMITS["layers"] + 1):
        obj.data[store.PROP]["layers"][f"L{i}"] = plain
    n = storage.LIMITS["layers"]
    with pytest.raises(StoredDataError, match=f"{n + 1} animated layers, above the limit of {n}"):
        session.animated_layers(obj)
    bpy.context.scene.frame_set(4)
    assert not state.unexpected_failures()


def test_layers_together_past_a_limit_are_refused(monkeypatch):
    obj = scenes.animated_balls()
    monkeypatch.setitem(storage.LIMITS, "embeddings", 3)   # the balls hold 2 embeddings
    obj.data[store.PROP]["layers"]["L1"] = store.decode(_entry(obj))
    _refused(obj, "the animated layers of 'GP' hold 4 embeddings together, above the limit of 3")


def test_an_edit_past_a_limit_is_refused_and_changes_nothing(monkeypatch):
    obj = scenes.animated_balls()
    before = storage.to_dict(session.get_model(obj, "Lines"))
    token = store.token(_entry(obj))
    monkeypatch.setitem(storage.LIMITS, "keys", 4)          # two embeddings of two keys
    with pytest.raises(RuntimeError, match="would hold 5 keys, above the limit of 4") as info:
        bpy.ops.transient.split_interval(frame=7)
    assert "Traceback" not in str(info.value)
    assert store.token(_entry(obj)) == token
    assert storage.to_dict(session.get_model(obj, "Lines")) == before
    scenes.add_key_layer(obj, "Ink", scenes.ball_keys())
    with pytest.raises(RuntimeError, match="would hold 8 keys"):
        bpy.ops.transient.animate_layer()
    assert session.animated_layers(obj) == ["Lines"]
