# SPDX-License-Identifier: GPL-3.0-or-later
"""No stroke an artist drew is lost, on any path (SPEC §6; issue 17).

Each case is a path that lost drawn strokes: identical pasted copies and
instanced key drawings under the operators that write key drawings, hand
fixes to baked frames under an edit that clears the bake, strokes drawn on
the end-key layer under Apply / Cancel End Key. Headless, bpy 5.0.1 and 5.3.0.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import drawings  # noqa: E402  (tools/)
import scenes  # noqa: E402  (tests/blender/scenes.py)
from transient_embeddings.core import key_drawings  # noqa: E402
from transient_embeddings.core.strokes import Strokes  # noqa: E402
from transient_embeddings.grease_pencil import context as gctx  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import session, store  # noqa: E402

LAYER = "Lines"


extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def obj_():
    return bpy.data.objects["GP"]


def layer():
    return obj_().data.layers[LAYER]


def model():
    store.invalidate(obj_().data)
    return session.get_model(obj_(), LAYER)


def key(frame):
    return dio.read_drawing(layer().get_frame_at(frame).drawing)


def fingerprint(frame, name=LAYER):
    return dio.drawing_fingerprint(obj_().data.layers[name].get_frame_at(frame).drawing)


def signature(s):
    """The strokes as a sorted list of their float32 positions."""
    pts = np.asarray(s.points, np.float32)
    return sorted(pts[a:b].tobytes() for a, b in zip(s.offsets[:-1].tolist(), s.offsets[1:].tolist()))


def draw(frame, strokes):
    """What a Grease Pencil tool does: new arrays in the key drawing, then its update."""
    dio.write_drawing(layer().get_frame_at(frame).drawing, strokes)
    obj_().data.update_tag()
    bpy.context.view_layer.update()


def activate(frame, eid):
    bpy.context.scene.frame_set(frame)
    gctx.set_active_embedding(obj_(), model(), frame, eid)


# -- 1. pasted copies: an embedding erases, selects and moves only its own copies -----------------

def pasted_copy_embedding():
    """Key 1 holds the ball and a paste in place of its stroke 0 (every attribute copied),
    the copy made its own embedding with New Embedding. Returns (strokes before the
    paste, the new embedding's id)."""
    scenes.animated_balls()
    ball = key(1)
    draw(1, ball.subset(np.r_[np.arange(ball.n_strokes), 0]))
    scenes.select_strokes(obj_(), LAYER, 1, [ball.n_strokes])
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.new_embedding() == {'FINISHED'}
    scenes.select_strokes(obj_(), LAYER, 1, [])
    m = model()
    copy = [e for e in m.embeddings if e.start_frame == 1 and e.keys[0].strokes.n_strokes == 1]
    assert len(copy) == 1
    return ball, copy[0].id


def test_remove_embedding_of_a_pasted_copy_erases_only_the_copy():
    ball, eid = pasted_copy_embedding()
    activate(4, eid)
    assert bpy.ops.transient.remove_embedding('EXEC_DEFAULT', True, delete_strokes=True) == {'FINISHED'}
    after = key(1)
    assert after.n_strokes == ball.n_strokes and signature(after) == signature(ball)
    m = model()
    assert eid not in [e.id for e in m.embeddings]
    assert key_drawings.same_strokes(m, 1, after)


def test_select_embedding_strokes_selects_one_of_two_identical_copies():
    ball, eid = pasted_copy_embedding()
    activate(4, eid)
    assert bpy.ops.transient.select_embedding_strokes() == {'FINISHED'}
    assert session.selected_stroke_indices(obj_(), LAYER, 1).tolist() == [ball.n_strokes]


def test_a_pasted_copy_keeps_its_embedding_when_its_drawing_is_redrawn():
    """Live key feeding: a later edit of the drawing feeds the keys again; the copy stays
    with the embedding made of it (it used to fall back to the first owner of its twin,
    which left the copy's embedding empty and removed it)."""
    ball, eid = pasted_copy_embedding()
    far = drawings.rough_ball((0.1, 0.1), 0.1, seed=5, n_strokes=1)
    draw(1, Strokes.concatenate([key(1), far]))
    m = model()
    assert m.embedding(eid).keys[0].strokes.n_strokes == 1
    assert key_drawings.same_strokes(m, 1, key(1))


def test_new_embedding_of_both_identical_copies_separates_both():
    scenes.animated_balls()
    ball = key(1)
    draw(1, ball.subset(np.r_[np.arange(ball.n_strokes), 0]))
    scenes.select_strokes(obj_(), LAYER, 1, [0, ball.n_strokes])
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.new_embedding() == {'FINISHED'}
    m = model()
    assert sorted(e.keys[0].strokes.n_strokes for e in m.embeddings if e.start_frame == 1) == \
        [2, ball.n_strokes - 1]


def test_shift_of_a_drawn_breakdown_moves_only_its_own_copy():
    """A drawn breakdown at 7 holds a copy of one of its strokes made its own embedding
    (New Embedding at 7 with end keys); Shift of the first embedding's breakdown moves
    its strokes in the drawing, not the other embedding's identical copy."""
    scenes.animated_balls()
    bpy.context.scene.frame_set(7)
    assert bpy.ops.transient.split_interval(frame=7) == {'FINISHED'}
    drawn = key(7)
    draw(7, drawn.subset(np.r_[np.arange(drawn.n_strokes), 0]))
    m = model()
    (e0, i), = [(e, e.key_index(7)) for e in m.embeddings if e.key_index(7) is not None]
    assert e0.keys[i].strokes.n_strokes == drawn.n_strokes + 1
    # the copy goes to an embedding of its own holding the same stroke at 7
    session.edit_model(obj_(), LAYER, lambda mm: mm.add_embedding(7, drawn.subset([0]), 0.05))
    session.edit_model(obj_(), LAYER, lambda mm: mm.set_key_strokes(
        e0.id, 7, mm.embedding(e0.id).keys[i].strokes.subset(np.arange(drawn.n_strokes))))
    before = key(7)
    activate(4, e0.id)
    assert bpy.ops.transient.shift(offset=(0.3, 0.0)) == {'FINISHED'}
    after = key(7)
    assert after.n_strokes == before.n_strokes
    moved = ~np.all(np.isclose(after.points, before.points), axis=1)
    sidx = before.stroke_index
    assert moved[sidx == 0].all() and not moved[sidx == drawn.n_strokes].any()   # one copy moved
    assert key_drawings.same_strokes(model(), 7, after)


# -- 1. instanced keys: a write through one key leaves the others as they were -------------------

def instanced_scene(frames=(1, 13), kinds=None):
    """Layer ``Lines``: the ball at the first frame, every other frame an instance of its
    drawing (what a linked duplicate in the dope sheet makes); animated."""
    obj = scenes.new_gp_object()
    scenes.add_key_layer(obj, LAYER, scenes.ball_keys((1,)))
    for f in frames[1:]:
        layer().frames.copy(1, f, instance_drawing=True)
    for f, kind in (kinds or {}).items():
        [fr for fr in layer().frames if fr.frame_number == f][0].keyframe_type = kind
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    assert layer().get_frame_at(1).drawing.user_count == len(frames)
    return obj


def test_remove_embedding_of_an_instanced_key_leaves_the_other_key():
    instanced_scene()
    before = fingerprint(1)
    m = model()
    (e13, _), = m.embeddings_starting(13)
    activate(13, e13.id)
    assert bpy.ops.transient.remove_embedding('EXEC_DEFAULT', True, delete_strokes=True) == {'FINISHED'}
    assert fingerprint(1) == before
    assert key(13).n_strokes == 0
    frames = {f.frame_number: f for f in layer().frames}
    assert frames[1].drawing.user_count == 1 and frames[13].keyframe_type == 'KEYFRAME'
    m = model()
    assert key_drawings.same_strokes(m, 1, key(1)) and key_drawings.same_strokes(m, 13, key(13))


def test_shift_of_an_instanced_drawn_breakdown_leaves_the_other_key():
    """A breakdown at 7 whose drawing is instanced at 19 (synced into the model): Shift of
    the breakdown moves the drawing at 7 only."""
    scenes.animated_balls()
    bpy.context.scene.frame_set(7)
    assert bpy.ops.transient.split_interval(frame=7) == {'FINISHED'}
    layer().frames.copy(7, 19, instance_drawing=True)
    assert bpy.ops.transient.sync_dopesheet() == {'FINISHED'}
    assert 19 in model().boundaries
    before19 = fingerprint(19)
    m = model()
    e0 = [e for e in m.embeddings if e.key_index(7) is not None and e.keys[e.key_index(7)].kind == "BREAKDOWN"][0]
    activate(4, e0.id)
    assert bpy.ops.transient.shift(offset=(0.3, 0.0)) == {'FINISHED'}
    assert fingerprint(19) == before19
    frames = {f.frame_number: f for f in layer().frames}
    assert frames[7].keyframe_type == 'BREAKDOWN' and frames[7].drawing.user_count == 1


def test_trace_into_an_instanced_empty_key_leaves_the_other_key_empty():
    obj = scenes.new_gp_object()
    scenes.add_key_layer(obj, LAYER, scenes.ball_keys((1, 13)))
    layer().frames.new(25)
    layer().frames.copy(25, 40, instance_drawing=True)
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    m = model()
    (e13, _), = m.embeddings_starting(13)
    activate(16, e13.id)
    assert bpy.ops.transient.trace(mode='BREAKDOWN') == {'FINISHED'}
    assert key(25).n_strokes > 0 and key(40).n_strokes == 0


def test_remove_interval_of_an_instanced_key_leaves_the_other_key():
    """Removing a key removes one user of the drawing: the other key keeps it (a guard:
    this already held)."""
    instanced_scene((1, 13, 25))
    before = fingerprint(1)
    assert bpy.ops.transient.remove_interval(frame=13) == {'FINISHED'}
    assert fingerprint(1) == before and fingerprint(25) == before
