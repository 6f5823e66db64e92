# SPDX-License-Identifier: GPL-3.0-or-later
"""What a stored model may declare (core.storage.LIMITS): counted from lengths alone
before anything is built, and messages that stay short whatever the data holds."""

import copy

import pytest

from transient_embeddings.core import storage
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.embedding import check_embedding
from transient_embeddings.core.errors import AnimationError, StorageError, brief

from test_storage import populated_model


def test_declared_counts_are_the_model_counts():
    model = populated_model()
    d = storage.to_dict(model)
    assert storage.declared(d) == storage.counts(model)
    assert storage.declared(storage.to_dict(model, lists=False)) == storage.counts(model)
    c = storage.counts(model)
    assert c["layers"] == 1 and c["intervals"] == len(model.boundaries) - 1
    assert c["keys"] == sum(len(e.keys) for e in model.embeddings)
    assert c["points"] == sum(k.strokes.n_points for e in model.embeddings for k in e.keys)
    assert c["constraints"] == 1
    assert c["trajectories"] == sum(len(e.segments) for e in model.embeddings if e.constraints)


def test_a_form_past_a_limit_is_refused_before_anything_is_built(monkeypatch):
    d = storage.to_dict(populated_model())
    e = d["embeddings"][0]
    e["keys"] = [dict(e["keys"][0], frame=f, kind="BREAKDOWN") for f in range(50_000)]

    def built(*_):
        raise AssertionError("an embedding was built")

    monkeypatch.setattr(storage, "_embedding_from", built)
    with pytest.raises(StorageError) as info:
        storage.from_dict(d)
    message = str(info.value)
    assert message.startswith("embeddings[0].keys: at least 50,000 keys")
    assert f"{storage.LIMITS['keys']:,}" in message and len(message) < 200


@pytest.mark.parametrize("name, grow", [
    ("embeddings", lambda d: d["embeddings"].extend([d["embeddings"][0]] * 600)),
    ("intervals", lambda d: d.__setitem__("boundaries", list(range(5000)))),
    ("points", lambda d: d["embeddings"][0]["keys"][0]["strokes"].__setitem__("points", [0.0] * 1_200_000)),
    ("cells", lambda d: d["embeddings"][0]["lattice"].__setitem__("cells", [0] * 1_200_000)),
])
def test_each_limit_names_its_list(name, grow):
    d = copy.deepcopy(storage.to_dict(populated_model()))
    grow(d)
    with pytest.raises(StorageError, match=f"{name}, above the limit of {storage.LIMITS[name]:,}") as info:
        storage.from_dict(d)
    assert len(str(info.value)) < 200


def test_limits_are_a_table_over_the_whole_data_block():
    total = {name: limit for name, limit in storage.LIMITS.items()}
    assert storage.over_limits(total) == []
    total["keys"] += 1
    assert storage.over_limits(total) == ["keys"]


def test_messages_list_a_count_and_the_first_items():
    assert brief([1, 5]) == "[1, 5]"
    assert brief(list(range(100_000))) == "[0, 1, 2, 3, 4, … (100,000 in all)]"
    model = populated_model()
    e = model.embeddings[0]
    # a model whose boundaries list runs to 100,000 frames: the refusal stays short
    with pytest.raises(AnimationError) as info:
        LayerAnimation(list(range(100_000)) + [0])
    assert len(str(info.value)) < 200 and "(100,001 in all)" in str(info.value)
    with pytest.raises(AnimationError) as info:
        check_embedding(e, set(), {e.id: e})
    assert "are not on an interval boundary" in str(info.value) and len(str(info.value)) < 200
