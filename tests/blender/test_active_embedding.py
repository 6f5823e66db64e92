# SPDX-License-Identifier: GPL-3.0-or-later
"""The active embedding is an identity, not a list position; Pick Embedding.

Before, the active embedding was an index among the embeddings shown at the
current frame: after separating strokes at frame 1 and scrubbing to 15,
``set_spacing`` failed with "the active embedding index 1 is out of range",
and at other frames the same index named another embedding.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import scenes  # noqa: E402
from transient_embeddings.grease_pencil import active as gp_active  # noqa: E402
from transient_embeddings.grease_pencil import session  # noqa: E402

LAYER = "Lines"


extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def gp():
    return bpy.data.objects["GP"]


def model():
    return session.get_model(gp(), LAYER)


@pytest.fixture
def separated():
    """Keys at 1 and 13; strokes 0 and 2 of key 1 separated into embedding 2 (active)."""
    scenes.animated_balls()
    bpy.context.scene.frame_set(1)
    scenes.select_strokes(gp(), LAYER, 1, [0, 2])
    assert bpy.ops.transient.new_embedding() == {'FINISHED'}
    new = model().embeddings[-1]
    assert gp().transient_state.active_embedding_id == new.id
    return new.id


def test_the_active_embedding_stays_itself_across_frames(separated):
    bpy.context.scene.frame_set(15)      # only embedding 1 (13 -> 25) is shown here: it acts
    assert bpy.ops.transient.set_spacing(preset='EASE_OUT') == {'FINISHED'}
    assert model().embedding(1).segments[0].spacing.to_dict() != model().embedding(0).segments[0].spacing.to_dict()
    assert gp().transient_state.active_embedding_id == separated
    bpy.context.scene.frame_set(7)       # embeddings 0 and 2 are shown: the index would say 0 or 1
    before = {e.id: e.segments[0].spacing.to_dict() for e in model().embeddings}
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    after = {e.id: e.segments[0].spacing.to_dict() for e in model().embeddings}
    assert [eid for eid in after if str(after[eid]) != str(before[eid])] == [separated]


def test_the_list_row_follows_the_active_embedding(separated):
    obj = gp()
    for f in (7, 15, 7):
        bpy.context.scene.frame_set(f)
        gp_active.follow_active_row(obj, model(), f)
    ids = [e.id for e, _ in gp_active.shown_embeddings(model(), 7)]
    assert ids[obj.transient_state.active_embedding] == separated
    assert obj.transient_state.active_embedding_id == separated
    # a click in the list makes that row's embedding the active one
    obj.transient_state.active_embedding = ids.index(0)
    assert obj.transient_state.active_embedding_id == 0


def test_pick_embedding_cycles_through_overlapping_ones(separated):
    bpy.context.scene.frame_set(7)
    m = model()
    e2 = m.embedding(separated)
    V, _ = m.lattice_at(e2, 0, 7)
    # the centre of one of its cells, in single precision as the operator receives it
    point = tuple(float(np.float32(x)) for x in V[e2.lattice.cell_corners[len(e2.lattice.cell_corners) // 2]].mean(axis=0))
    under = [e.id for e in gp_active.embeddings_under(m, 7, point)]
    assert separated in under
    picked = []
    for _ in range(len(under) + 1):
        assert bpy.ops.transient.pick_embedding(location=point) == {'FINISHED'}
        picked.append(gp().transient_state.active_embedding_id)
    assert sorted(set(picked)) == sorted(under)            # every overlapping one, in turn
    assert picked[len(under)] == picked[0]                 # and round again
    with pytest.raises(RuntimeError, match="no embedding shown at frame 7 covers"):
        bpy.ops.transient.pick_embedding(location=(50.0, 50.0))


def test_pick_embedding_is_undoable(separated):
    bpy.context.scene.frame_set(7)
    bpy.ops.ed.undo_push(message="before")
    m = model()
    e0 = m.embedding(0)
    V, _ = m.lattice_at(e0, 0, 7)
    point = tuple(float(np.float32(x)) for x in V[e0.lattice.cell_corners[0]].mean(axis=0))
    ids = [e.id for e in gp_active.embeddings_under(m, 7, point)]
    assert ids
    assert bpy.ops.transient.pick_embedding('EXEC_DEFAULT', True, location=point) == {'FINISHED'}
    picked = gp().transient_state.active_embedding_id
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert gp().transient_state.active_embedding_id == separated
    assert bpy.ops.ed.redo() == {'FINISHED'}
    assert gp().transient_state.active_embedding_id == picked
