# SPDX-License-Identifier: GPL-3.0-or-later
"""Undo lands only in states the artist saw (issue 19 §2).

A key moved in the dope sheet pushes its undo step before the extension's
``depsgraph_update_post`` retime runs, so that step holds the moved key and the
old boundaries. Undo and redo finish such a move the way the live handler did
(by the synced keys stored in the entry), into the same stored state; every
edit finishes pending moves first, in its own undo step."""

import pytest

bpy = pytest.importorskip("bpy")

import scenes  # noqa: E402

from transient_embeddings.core import storage  # noqa: E402
from transient_embeddings.grease_pencil import session, state, store, sync  # noqa: E402

LAYER = "Lines"

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def gp():
    return bpy.data.objects["GP"]


def model():
    return session.get_model(gp(), LAYER)


def entry():
    return store.find_entry(gp().data, LAYER)[1]


def keys():
    return [f.frame_number for f in gp().data.layers[LAYER].frames]


def seen():
    """What the artist sees of the layer: its model, keys and sync status."""
    status = session.layer_status(gp(), LAYER)
    return storage.to_dict(model()), keys(), status["unsynced"], status["baked"]


def op(name, **kwargs):
    assert getattr(bpy.ops.transient, name)('EXEC_DEFAULT', True, **kwargs) == {'FINISHED'}


def dope_sheet_move(frame, new_frame):
    """What the dope sheet's grab does: the key moves, the undo step is pushed, then
    the depsgraph update runs the handlers (the retime)."""
    gp().data.layers[LAYER].frames.move(frame, new_frame)
    bpy.ops.ed.undo_push(message="Move Keys")
    gp().data.update_tag()
    bpy.context.view_layer.update()


@pytest.fixture
def balls():
    scenes.animated_balls()
    bpy.ops.ed.undo_push(message="animated")
    return gp()


def test_undo_to_a_dope_sheet_move_shows_it_retimed(balls):
    dope_sheet_move(13, 15)
    moved = seen()
    assert model().boundaries == (1, 15, 27) and moved[2] == {"added": [], "deleted": []}
    retimed_token = store.token(entry())
    op("set_fade", mode='IN')
    after = seen()
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert seen() == moved                                  # not (1, 13, 25) with key 15 unsynced
    assert store.token(entry()) == retimed_token            # the same stored state as live
    assert bpy.ops.ed.redo() == {'FINISHED'}
    assert seen() == after
    assert bpy.ops.ed.undo() == {'FINISHED'} and seen() == moved
    assert not state.unexpected_failures()


def test_an_edit_finishes_a_pending_move_in_its_own_step(balls):
    before = seen()
    gp().data.layers[LAYER].frames.move(13, 16)       # no depsgraph update in between (a script)
    op("set_fade", mode='OUT')
    m = model()
    assert m.boundaries == (1, 16, 28) and m.embeddings[0].segments[0].fade == "OUT"
    assert session.layer_status(gp(), LAYER)["unsynced"] == {"added": [], "deleted": []}
    after = seen()
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert seen() == before
    assert bpy.ops.ed.redo() == {'FINISHED'}
    assert seen() == after                  # the step holds the retime with the fade


def test_a_baked_layer_is_retimed_by_the_next_edit_and_undo_shows_it_baked(balls):
    op("bake")
    dope_sheet_move(13, 15)
    baked = seen()
    assert baked[3] and model().boundaries == (1, 13, 25)     # a bake is not retimed live
    op("set_fade", mode='IN')
    assert model().boundaries == (1, 15, 27) and not session.layer_status(gp(), LAYER)["baked"]
    after = seen()
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert seen() == baked                                    # what the artist saw: baked, unsynced
    assert bpy.ops.ed.redo() == {'FINISHED'}
    assert seen() == after


def test_the_stored_record_tells_a_move_from_a_delete_and_an_add(balls):
    assert sync.stored_record(entry()) is not None
    layer = gp().data.layers[LAYER]
    state.forget_synced()                                     # as after undo: pointers are gone
    layer.frames.move(13, 15)
    m = model()
    assert sync.moves_of(gp().data, "L0", entry(), layer, m) == [(13, 15)]
    layer.frames.move(15, 13)
    layer.frames.remove(13)                                   # a delete and an add, same count
    import drawings
    from transient_embeddings.grease_pencil import drawing_io
    drawing_io.write_drawing(layer.frames.new(15).drawing, drawings.rough_ball((0.3, 0.0), 0.4, seed=7))
    assert sync.moves_of(gp().data, "L0", entry(), layer, m) is None


@pytest.mark.parametrize("case", ["file", "file_without_record", "frame_change_left_open"])
def test_the_first_move_after_opening_a_file_is_retimed(balls, tmp_path, case):
    """Issue 21 §4: the first dope-sheet move after load retimes like any later one,
    and the layer stays followed (a second move)."""
    path = str(tmp_path / "moved.blend")
    if case == "file_without_record":            # a file from before the stored record
        del entry()[sync.FIELD]
    bpy.ops.wm.save_as_mainfile(filepath=path)
    if case == "frame_change_left_open":         # a frame change the file read never ends
        state.begin_frame_change()
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
        bpy.ops.ed.undo_push(message="opened")
        dope_sheet_move(13, 15)
        assert model().boundaries == (1, 15, 27)
        assert session.layer_status(gp(), LAYER)["unsynced"] == {"added": [], "deleted": []}
        dope_sheet_move(15, 17)
        assert model().boundaries == (1, 17, 29)
    finally:
        state.end_frame_change()


# -- breakdown <-> key from the dope sheet's keyframe type (issue 21 §1) ---------------------

def dope_sheet_key_type(frame, kind):
    """What the dope sheet's Keyframe Type menu (R) does: the type changes, the undo
    step is pushed, then the depsgraph update runs the handlers."""
    layer = gp().data.layers[LAYER]
    [f for f in layer.frames if f.frame_number == frame][0].keyframe_type = kind
    gp().data.update_tag()                 # the operator tags the data before its step is pushed
    bpy.ops.ed.undo_push(message="Set Keyframe Type")
    gp().data.update_tag()
    bpy.context.view_layer.update()


def kinds_at(frame):
    m = model()
    return sorted(e.keys[i].kind for e in m.embeddings for i in [e.key_index(frame)] if i is not None)


def shown(frames=range(1, 26)):
    m = model()
    return [m.evaluate(f).points.copy() for f in frames]


def test_a_breakdown_typed_keyframe_becomes_a_key_with_end_keys(balls):
    op("split_interval", frame=7)                            # Insert Breakdown
    assert kinds_at(7) == ["BREAKDOWN"]
    as_breakdown, frames = seen(), shown()
    dope_sheet_key_type(7, 'KEYFRAME')
    assert kinds_at(7) == ["END", "START"] and len(model().embeddings) == 3
    assert all(abs(a - b).max(initial=0) < 1e-9 for a, b in zip(frames, shown()))   # nothing moved
    assert bpy.ops.ed.undo() == {'FINISHED'}                 # one step back: the breakdown
    assert seen() == as_breakdown
    assert not state.unexpected_failures()


def test_a_key_typed_breakdown_merges_its_split_back(balls):
    op("split_interval", frame=7, make_end_keys=True)        # Split with end keys
    as_key, frames = seen(), shown()
    assert kinds_at(7) == ["END", "START"]
    dope_sheet_key_type(7, 'BREAKDOWN')
    assert kinds_at(7) == ["BREAKDOWN"] and len(model().embeddings) == 2
    assert all(abs(a - b).max(initial=0) < 1e-9 for a, b in zip(frames, shown()))
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert seen() == as_key
    assert not state.unexpected_failures()


def test_a_key_that_cannot_merge_back_is_refused_with_a_message(balls):
    op("split_interval", frame=7, make_end_keys=True)        # Split with end keys
    new = [e.id for e in model().embeddings if e.start_frame == 7][0]
    m = model()
    session.edit_model(gp(), LAYER, lambda m: m.set_fade(new, 0, "IN"))   # the new half edited
    before = storage.to_dict(model())
    dope_sheet_key_type(7, 'BREAKDOWN')
    assert storage.to_dict(model()) == before               # nothing changed
    assert any("frame(s) 7 was not followed" in n for n in session.layer_notes(gp(), LAYER))
    assert session.layer_status(gp(), LAYER)["error"] is None
