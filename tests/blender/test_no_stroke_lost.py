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
from transient_embeddings.grease_pencil import active as gctx  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import end_key, key_io, session, store  # noqa: E402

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
    assert key_io.selected_stroke_indices(obj_(), LAYER, 1).tolist() == [ball.n_strokes]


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


# -- 2. touched-up bakes are kept --------------------------------------------------------------------

OUT = LAYER + " (inbetweens)"
TOUCH = LAYER + " (touch-ups)"


def touched_up_bake(frame=7):
    """The balls baked; the output unlocked and a stroke added to baked frame ``frame``
    by hand. Returns the touched drawing's fingerprint."""
    scenes.animated_balls()
    assert bpy.ops.transient.bake() == {'FINISHED'}
    out = obj_().data.layers[OUT]
    out.lock = False
    drawing = out.get_frame_at(frame).drawing
    fix = drawings.rough_ball((0.2, 0.2), 0.1, seed=7, n_strokes=1)
    dio.write_drawing(drawing, Strokes.concatenate([dio.read_drawing(drawing), fix]))
    bpy.context.view_layer.update()
    return fingerprint(frame, OUT)


def test_the_bake_records_the_checksums_of_its_drawings_read_back():
    """The sums a bake stores come from the values it wrote (no read back): they are
    what :func:`.bake.checksums` reads from the baked drawings, so an untouched bake
    has no touched-up frame."""
    from transient_embeddings.grease_pencil import bake
    scenes.animated_balls()
    assert bpy.ops.transient.bake() == {'FINISHED'}
    out = obj_().data.layers[OUT]
    (_, entry), = store.entries(obj_().data)
    a, b = (int(v) for v in entry["baked_range"])
    assert list(entry[bake.SUMS]) == list(bake.checksums(out, a, b))
    assert bake.touched_frames(out, entry) == []


def touch_ups():
    """{frame: (keyframe type, fingerprint or None when empty)} of the touch-ups layer, or None."""
    keep = obj_().data.layers.get(TOUCH)
    if keep is None:
        return None
    return {f.frame_number: (f.keyframe_type, dio.drawing_fingerprint(f.drawing)
                             if f.drawing.attributes.domain_size("CURVE") else None) for f in keep.frames}


def set_fade_reports():
    from transient_embeddings.operators.set_fade import TRANSIENT_OT_set_fade
    import harness
    activate(4, 0)
    op = harness.FakeOperator(TRANSIENT_OT_set_fade, mode='IN')
    assert op.execute(bpy.context) == {'FINISHED'}
    return [text for _, text in op.reports]


def test_an_edit_clearing_a_bake_keeps_the_touched_up_frame_and_says_so():
    touched = touched_up_bake(7)
    reports = set_fade_reports()
    assert not session.layer_status(obj_(), LAYER)["baked"]
    assert touch_ups() == {7: ('GENERATED', touched), 8: ('GENERATED', None)}   # shown at 7 only
    assert any("frame(s) 7 " in r and TOUCH in r for r in reports)
    assert any("frame(s) 7 " in n for n in session.layer_notes(obj_(), LAYER))
    keep = obj_().data.layers[TOUCH]
    assert keep.prev_node == obj_().data.layers[OUT] and not keep.lock
    assert session.source_layer_name(obj_(), keep) == TOUCH        # a plain layer: not owned
    assert keep.viewlayer_render == ""                              # renders (the source's own setting)


def test_touch_ups_survive_undo_redo_and_reload(tmp_path):
    touched = touched_up_bake(7)
    bpy.ops.ed.undo_push(message="touched up")
    activate(4, 0)
    assert bpy.ops.transient.set_fade(mode='IN') == {'FINISHED'}
    bpy.ops.ed.undo_push(message="set fade")
    kept = touch_ups()
    assert kept[7] == ('GENERATED', touched)
    bpy.ops.ed.undo()
    assert touch_ups() is None and fingerprint(7, OUT) == touched     # the touched bake is back
    bpy.ops.ed.redo()
    assert touch_ups() == kept
    path = str(tmp_path / "touch_ups.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert touch_ups() == kept
    assert bpy.ops.transient.set_fade(mode='NONE') == {'FINISHED'}      # a later edit leaves it alone
    assert touch_ups() == kept


def test_a_touched_up_bake_reloaded_is_still_recognized(tmp_path):
    touched = touched_up_bake(7)
    path = str(tmp_path / "baked.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert bpy.ops.transient.clear_bake() == {'FINISHED'}
    assert touch_ups()[7] == ('GENERATED', touched)


def test_held_frames_sharing_a_touched_drawing_move_together():
    """Frames after the end share one baked drawing (instanced): a touch-up there shows at
    every one of them, so all move and still share it; untouched frames are cleared."""
    scenes.animated_balls()
    assert bpy.ops.transient.bake(frame_start=20, frame_end=30) == {'FINISHED'}
    out = obj_().data.layers[OUT]
    out.lock = False
    assert out.get_frame_at(27).drawing.user_count > 1
    fix = drawings.rough_ball((0.2, 0.2), 0.1, seed=7, n_strokes=1)
    dio.write_drawing(out.get_frame_at(27).drawing, fix)
    shared = [f.frame_number for f in out.frames if f.drawing.user_count > 1]
    assert bpy.ops.transient.clear_bake() == {'FINISHED'}
    kept = obj_().data.layers[TOUCH]
    assert [f.frame_number for f in kept.frames] == shared
    assert len({f.drawing.as_pointer() for f in kept.frames}) == 1


def test_selecting_strokes_of_a_baked_frame_is_no_touch_up():
    scenes.animated_balls()
    assert bpy.ops.transient.bake() == {'FINISHED'}
    out = obj_().data.layers[OUT]
    dio.select_strokes(out.get_frame_at(7).drawing, np.ones(out.get_frame_at(7).drawing.attributes.domain_size("CURVE"), bool))
    assert bpy.ops.transient.clear_bake() == {'FINISHED'}
    assert touch_ups() is None


def test_remove_animation_of_a_touched_up_bake_keeps_the_touch_up():
    touched = touched_up_bake(7)
    assert bpy.ops.transient.remove_animation() == {'FINISHED'}
    assert OUT not in obj_().data.layers and touch_ups()[7] == ('GENERATED', touched)


# -- 3. strokes on the end-key layer are kept ----------------------------------------------------

END = LAYER + " (end key)"
KEPT = LAYER + " (end key) kept"


def end_key_layer_with_strokes_elsewhere(new_key):
    """Edit End Key of embedding 0 (end frame 13); the artist also draws on the end-key
    layer at frame 20 (on the blank key after the end key, or at a new key there).
    Returns the fingerprint of what was drawn there."""
    scenes.animated_balls()
    activate(4, 0)
    assert bpy.ops.transient.edit_end_key() == {'FINISHED'}
    end = obj_().data.layers[END]
    extra = drawings.rough_ball((2.0, 2.0), 0.3, seed=9, n_strokes=2)
    drawing = end.frames.new(20).drawing if new_key else end.get_frame_at(20).drawing
    dio.write_drawing(drawing, extra)
    return fingerprint(20, END)


def run(cls):
    import harness
    op = harness.FakeOperator(cls)
    assert op.execute(bpy.context) == {'FINISHED'}
    return [text for _, text in op.reports]


@pytest.mark.parametrize("new_key", [False, True])
@pytest.mark.parametrize("how", ["apply", "cancel"])
def test_apply_and_cancel_end_key_keep_other_strokes_of_the_end_key_layer(how, new_key):
    from transient_embeddings.operators import end_key as ops
    drawn = end_key_layer_with_strokes_elsewhere(new_key)
    end_strokes = model().embedding(0).keys[-1].strokes
    reports = run(ops.TRANSIENT_OT_apply_end_key if how == "apply" else ops.TRANSIENT_OT_cancel_end_key)
    assert end_key.end_key_edit(obj_(), LAYER) is None
    kept = obj_().data.layers.get(KEPT)
    assert kept is not None and END not in obj_().data.layers
    assert not kept.lock and kept.viewlayer_render == ""
    assert session.source_layer_name(obj_(), kept) == KEPT          # a plain layer, not owned
    assert fingerprint(20, KEPT) == drawn
    at = 20 if new_key else 14                                           # the blank key after the end key
    assert [f.frame_number for f in kept.frames if f.drawing.attributes.domain_size("CURVE")] == [at]
    assert any(KEPT in r and f"frame(s) {at}:" in r for r in reports)
    assert model().embedding(0).keys[-1].strokes.equals(end_strokes)   # the end key as it was
    activate(4, 0)
    assert bpy.ops.transient.edit_end_key() == {'FINISHED'}              # a new edit can start


def test_remove_animation_during_an_end_key_edit_keeps_other_strokes():
    drawn = end_key_layer_with_strokes_elsewhere(True)
    assert bpy.ops.transient.remove_animation() == {'FINISHED'}
    assert fingerprint(20, KEPT) == drawn and END not in obj_().data.layers
