# SPDX-License-Identifier: GPL-3.0-or-later
"""An edit validates what it changed (issue 27, long timelines).

``LayerAnimation._install`` checks whole only the embeddings an edit brings
in; the ones the validated state before it already held are checked for
their place in the new state (keys on boundaries, constraint references),
which are the only checks that read anything but the embedding itself.  A
model built from loaded or foreign data is checked whole, as before.
"""

import numpy as np
import pytest

from transient_embeddings.core import AnimationError, Strokes, animation
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.embedding import check_embedding, check_embedding_context
from transient_embeddings.core.spacing import SpacingChart


def _line(y=0.0):
    return Strokes.from_polylines([[(0.0, y), (1.0, y), (1.0, y + 1.0)]])


def _model(n_keys=6):
    frames = [1 + 10 * i for i in range(n_keys)]
    return LayerAnimation.from_key_drawings({f: _line(0.1 * i) for i, f in enumerate(frames)},
                                            frames[-1] + 10, 0.25)


@pytest.fixture
def counted(monkeypatch):
    calls = {"whole": [], "context": []}

    def whole(e, bset, by_id):
        calls["whole"].append(e.id)
        return check_embedding(e, bset, by_id)

    def context(e, bset, by_id):
        calls["context"].append(e.id)
        return check_embedding_context(e, bset, by_id)
    monkeypatch.setattr(animation, "check_embedding", whole)
    monkeypatch.setattr(animation, "check_embedding_context", context)
    return calls


def test_an_edit_checks_whole_only_the_embedding_it_changed(counted):
    model = _model()
    e = model.embeddings_starting(21)[0][0]
    sp = e.segments[0].spacing
    counted["whole"].clear()
    model.set_spacing(e.id, 0, SpacingChart(sp.f0, sp.f1, [0.0, 1.0], [0.0, 1.0], [[0.5, 1.5]]))
    assert counted["whole"] == [e.id]
    assert sorted(counted["context"]) == sorted(x.id for x in model.embeddings if x.id != e.id)
    # the stored model's validation of the same state checks nothing again, nor does a copy's edit
    counted["whole"].clear()
    counted["context"].clear()
    model.validate()
    m = model.copy()
    m.validate()
    assert counted == {"whole": [], "context": []}
    m.set_spacing(e.id, 0, sp)
    assert counted["whole"] == [e.id]


def test_a_model_built_from_data_is_checked_whole(counted):
    model = _model(4)
    counted["whole"].clear()
    copy = LayerAnimation(model.boundaries, model.embeddings, next_id=model.next_id)
    assert sorted(counted["whole"]) == sorted(e.id for e in model.embeddings)
    e = model.embeddings[1]
    bad = e.replace(keys=(e.keys[0], e.keys[1].replace(V=np.full_like(e.keys[1].V, np.nan))))
    with pytest.raises(AnimationError, match="key 1 lattice must be"):
        LayerAnimation(model.boundaries, [model.embeddings[0], bad] + list(model.embeddings[2:]))
    # an edit bringing a bad embedding in is refused and changes nothing
    before = copy.embeddings
    with pytest.raises(AnimationError, match="key 1 lattice must be"):
        copy._install(copy.boundaries, [copy.embeddings[0], bad] + list(copy.embeddings[2:]))
    assert copy.embeddings is before


def test_an_unchanged_embedding_off_the_boundaries_is_refused():
    model = _model(3)                         # keys 1, 11, 21; end 31
    held = model.embeddings
    with pytest.raises(AnimationError, match="keys at .* are not on an interval boundary") as err:
        model._install((1, 21, 31), held)
    e = next(x for x in held if 11 in x.key_frames)
    with pytest.raises(AnimationError) as whole:
        check_embedding(e, {1, 21, 31}, {x.id: x for x in held})
    assert str(err.value) == str(whole.value)
    assert model.embeddings is held and model.boundaries == (1, 11, 21, 31)


def test_an_unchanged_follower_of_a_removed_leader_is_refused():
    model = _model(3)
    leader, follower = model.embeddings[0], model.embeddings[1]
    cid = model.add_constraint(leader.id, (0.5, 0.0))
    model.add_follower(leader.id, cid, follower.id, location=(0.5, 0.1))
    embs = model.embeddings
    kept = [x for x in embs if x.id != leader.id]
    with pytest.raises(AnimationError, match="refers to a missing leader constraint") as err:
        model._install(model.boundaries, kept)
    f = next(x for x in kept if x.id == follower.id)
    by_id = {x.id: x for x in kept}
    with pytest.raises(AnimationError) as whole:
        check_embedding(f, set(model.boundaries), by_id)
    assert str(err.value) == str(whole.value)
    assert model.embeddings is embs


def test_a_rolled_back_transaction_leaves_the_state_before_validated(counted):
    model = _model(3)
    held = model.embeddings
    with pytest.raises(AnimationError):
        with model._transaction():
            model.add_interval(5)
            model.move_boundary(model.boundaries[-1], 3)
    assert model.embeddings is held and model.boundaries == (1, 11, 21, 31)
    counted["whole"].clear()
    model.validate()
    assert counted["whole"] == []
    model.set_fade(held[0].id, 0, "IN")
    assert counted["whole"] == [held[0].id]
