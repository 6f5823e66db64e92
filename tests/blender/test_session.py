# SPDX-License-Identifier: GPL-3.0-or-later
"""The session facade on real GP data: animate, edit, scrub, sync, save/reload, undo, bake.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0); every test builds its
own scene from factory settings with rough drawings from tools/drawings.py
written through drawing_io. Tolerances are stated where a comparison is not
exact.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import drawings as D  # noqa: E402  (tools/, on sys.path through tests/conftest.py)
from scipy.spatial import cKDTree  # noqa: E402

import transient_embeddings.grease_pencil.drawing_io as dio  # noqa: E402
from transient_embeddings.core.errors import TransientError  # noqa: E402
from transient_embeddings.core.strokes import Strokes  # noqa: E402
from transient_embeddings.grease_pencil import bake, handlers, key_io, layers, live_keys, session, state, store  # noqa: E402
import harness  # noqa: E402  (tests/blender/harness.py)

OUT = "Lines (inbetweens)"


# -- scene helpers -------------------------------------------------------------------

def new_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    store.invalidate()
    state.clear_all()
    handlers.register()


def new_gp(name="GP"):
    data = bpy.data.grease_pencils.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    return obj


def add_key(obj, layer_name, frame, strokes, keyframe_type="KEYFRAME"):
    layer = obj.data.layers.get(layer_name) or obj.data.layers.new(layer_name)
    fr = layer.frames.new(frame)
    fr.keyframe_type = keyframe_type
    dio.write_drawing(fr.drawing, strokes)
    return layer


def key_a():
    return D.rough_fish(seed=1)


def key_b():
    """The fish in a new pose, stroked again (a different stroke count)."""
    moved = D.rough_fish(seed=1, bend=0.15, offset=(0.35, 0.15), angle=0.12)
    return D.restroke(moved, seed=3)


def pose_to_pose(obj, name="Lines", frames=(1, 13)):
    add_key(obj, name, frames[0], key_a())
    add_key(obj, name, frames[1], key_b())
    session.animate_layer(obj, name)
    return obj


def output_drawing(obj, frame, out=OUT):
    layer = obj.data.layers[out]
    fr = layer.get_frame_at(frame)
    return None if fr is None else fr.drawing


def output_strokes(obj, frame, out=OUT):
    d = output_drawing(obj, frame, out)
    return None if d is None else dio.read_drawing(d)


def source_fingerprints(obj, names=None):
    out = {}
    for layer in obj.data.layers:
        if layer.name.endswith(" (inbetweens)") or (names and layer.name not in names):
            continue
        for fr in layer.frames:
            if fr.drawing is not None:
                out[(layer.name, fr.frame_number)] = dio.drawing_fingerprint(fr.drawing)
    return out


def scrub_strokes(obj, frames, out=OUT):
    """{frame: Strokes of the output drawing shown there (None: nothing)}."""
    res = {}
    for f in frames:
        bpy.context.scene.frame_set(f)
        res[f] = output_strokes(obj, f, out)
    return res


def same_output(a, b, tol=1e-6):
    """Equal frames: same strokes and attributes, positions and radii within
    ``tol``. Not bit for bit: the engine's ARAP evaluation switches from
    direct solves to interpolation nodes after a few calls, so a frame's
    result depends on the evaluation history in the last bits (~1e-16)."""
    if a.keys() != b.keys():
        return False
    for f in a:
        x, y = a[f], b[f]
        if (x is None) != (y is None):
            return False
        if x is None:
            continue
        if not np.array_equal(x.offsets, y.offsets) or x.point_attrs.keys() != y.point_attrs.keys():
            return False
        if np.abs(x.points - y.points).max(initial=0) > tol:
            return False
        for k in x.point_attrs:
            if np.abs(x.point_attrs[k].astype(float) - y.point_attrs[k].astype(float)).max(initial=0) > tol:
                return False
        for k in x.stroke_attrs:
            if not np.array_equal(x.stroke_attrs[k], y.stroke_attrs[k]):
                return False
    return True


def mean_nn(a, b):
    return float(cKDTree(b).query(a)[0].mean())


@pytest.fixture
def scene():
    new_scene()
    yield
    handlers.unregister()


def test_the_handler_skips_work_already_done(scene):
    obj = pose_to_pose(new_gp())
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    m = session.get_model(obj, "Lines")
    calls = []
    real = m.evaluate
    m.evaluate = lambda f, hidden=(): calls.append(f) or real(f, hidden=hidden)
    try:
        bpy.context.scene.frame_set(5)
        bpy.context.scene.frame_set(5)            # the drawing holds frame 5 already
        assert calls == [5]
        bpy.context.scene.frame_set(6)
        assert calls == [5, 6]
        assert same_output({6: output_strokes(obj, 6)}, {6: real(6)})
        # the output drawing edited by hand: a full refresh rewrites it
        d = output_drawing(obj, 6)
        d.attributes["radius"].data.foreach_set("value", np.zeros(d.attributes.domain_size("POINT"), np.float32))
        session.refresh(obj, "Lines")
        assert same_output({6: output_strokes(obj, 6)}, {6: real(6)})
        # the live keyframe deleted: recreated and written whole at the next frame
        out = obj.data.layers[OUT]
        out.frames.remove(out.frames[0].frame_number)
        bpy.context.scene.frame_set(7)
        assert same_output({7: output_strokes(obj, 7)}, {7: real(7)})
        # an edit (new token) evaluates again even at the same frame
        session.edit_model(obj, "Lines", lambda mm: mm.set_fade(0, 0, "IN"))
        bpy.context.scene.frame_set(7)
        m2 = session.get_model(obj, "Lines")
        assert m2 is not m and same_output({7: output_strokes(obj, 7)}, {7: m2.evaluate(7)})
    finally:
        del m.evaluate
    # a static embedding: frames after the first write nothing (the drawing holds it)
    obj2 = new_gp("Static")
    add_key(obj2, "Lines", 1, key_a())
    session.animate_layer(obj2, "Lines")
    key = store.find_entry(obj2.data, "Lines")[0]
    bpy.context.scene.frame_set(3)
    record = state.live(obj2.data, key).record
    d = output_drawing(obj2, 3)
    assert dio.write_drawing(d, session.get_model(obj2, "Lines").evaluate(4), record=record) is False


# -- pose to pose -------------------------------------------------------------------------

def test_handlers_register_idempotently(scene):
    assert handlers.handlers_registered()
    handlers.register()
    assert sum(f is handlers.on_frame_change for f in bpy.app.handlers.frame_change_pre) == 1
    handlers.unregister()
    handlers.unregister()
    assert not handlers.handlers_registered()
    handlers.register()
    assert handlers.handlers_registered()


def test_animate_layer_builds_intervals_and_output(scene):
    obj = pose_to_pose(new_gp())
    m = session.get_model(obj, "Lines")
    assert m.boundaries == (1, 13, 25)          # end one previous-interval-length after
    assert [e.start_frame for e in m.embeddings] == [1, 13]
    names = [l.name for l in obj.data.layers]
    assert names.index(OUT) == names.index("Lines") + 1
    assert session.animated_layers(obj) == ["Lines"]
    st = session.layer_status(obj, "Lines")
    assert st == {"error": None, "paused": False, "baked": False, "stale_bake": False,
                  "unsynced": {"added": [], "deleted": []}, "output_layer": OUT}
    # a single key: 12 frames
    obj2 = new_gp("Two")
    add_key(obj2, "Solo", 5, D.rough_ball())
    assert session.animate_layer(obj2, "Solo").boundaries == (5, 17)


def test_pose_to_pose_scrub(scene):
    obj = pose_to_pose(new_gp())
    a, b = key_a(), key_b()
    assert a.n_strokes != b.n_strokes
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    m = session.get_model(obj, "Lines")
    e = m.embedding(0)
    # registered strokes (forward strokes carried to the end key) align with key b:
    # mean nearest-point distance below 2% of the drawing size
    V1, _ = m.lattice_at(e, 0, t=1.0)
    carried = e.lattice.apply(e.lattice.embed(e.keys[0].strokes.points), V1)
    size = b.size()
    assert mean_nn(carried, dest.points) < 0.02 * size
    assert mean_nn(dest.points, carried) < 0.02 * size

    radii = []
    for f in range(1, 25):
        bpy.context.scene.frame_set(f)
        s = output_strokes(obj, f)
        assert s is not None and s.n_points > 0, f"no inbetween at frame {f}"
        if f < 13:
            radii.append(float(s.point_attrs["radius"].sum()))
    # frame 1 is key a exactly (float32 positions; 1e-6 for the lattice round trip)
    bpy.context.scene.frame_set(1)
    s1 = output_strokes(obj, 1)
    src = key_io.key_strokes(obj, "Lines", 1)
    assert s1.n_strokes == src.n_strokes
    assert np.abs(s1.points - src.points).max() < 1e-6
    # cross-fade: thickness changes from frame to frame, both sets near the middle
    assert np.ptp(radii) > 0.05 * max(radii)
    bpy.context.scene.frame_set(8)
    assert output_strokes(obj, 8).n_strokes == a.n_strokes + b.n_strokes
    # frames 13..24: key b, static
    bpy.context.scene.frame_set(13)
    s13 = output_strokes(obj, 13)
    assert s13.n_strokes == b.n_strokes
    # before the first boundary nothing shows (nor does the source); from the end
    # on the last key is held, as the source holds it (issue 21 §3)
    bpy.context.scene.frame_set(0)
    assert output_drawing(obj, 0) is None
    bpy.context.scene.frame_set(30)
    s30 = output_strokes(obj, 30)
    assert s30.n_strokes == b.n_strokes and np.abs(s30.points - s13.points).max() < 1e-6


def test_shift_and_trace(scene):
    obj = new_gp()
    add_key(obj, "Lines", 1, key_a())
    session.animate_layer(obj, "Lines")
    c, s = np.cos(0.2), np.sin(0.2)
    R = np.array([[c, -s], [s, c]])

    def shift(m, frame):
        e = m.embedding(0)
        V = e.keys[-1].V @ R.T + [0.3, 0.1]
        m.set_key_lattice(0, frame, V)
        return V

    session.edit_model(obj, "Lines", lambda m: shift(m, 13))
    traced, eid = session.edit_model(obj, "Lines", lambda m: m.trace(0, "BREAKDOWN"))
    assert eid == 0
    rest = key_a().points.astype(np.float32).astype(np.float64)
    assert np.abs(traced.points - (rest @ R.T + [0.3, 0.1])).max() < 1e-5
    key_io.write_key_drawing(obj, "Lines", 13, traced, "BREAKDOWN")
    m = session.get_model(obj, "Lines")
    assert m.boundaries == (1, 13, 25)
    assert live_keys.sync_report(obj, "Lines") == {"moved": [], "added": [], "deleted": []}
    src13 = obj.data.layers["Lines"].frames
    assert [f.keyframe_type for f in src13] == ["KEYFRAME", "BREAKDOWN"]
    back = key_io.key_strokes(obj, "Lines", 13)
    assert np.abs(back.points - traced.points).max() < 1e-6
    bpy.context.scene.frame_set(13)
    assert np.abs(output_strokes(obj, 13).points - traced.points).max() < 1e-5
    bpy.context.scene.frame_set(7)
    mid = output_strokes(obj, 7).points
    assert 0.05 < np.abs(mid.mean(0) - rest.mean(0)).max() < 0.3   # on the way

    # second trace: a new embedding
    session.edit_model(obj, "Lines", lambda m: shift(m, 25))
    traced2, eid2 = session.edit_model(obj, "Lines", lambda m: m.trace(0, "NEW_EMBEDDING"))
    assert eid2 != 0
    key_io.write_key_drawing(obj, "Lines", 25, traced2)
    m = session.get_model(obj, "Lines")
    assert m.boundaries == (1, 13, 25, 37)
    assert m.embedding(eid2).start_frame == 25
    assert session.layer_status(obj, "Lines")["unsynced"] == {"added": [], "deleted": []}
    with pytest.raises(TransientError):   # never over an artist's drawing
        key_io.write_key_drawing(obj, "Lines", 25, traced2)


def test_split_remove_move_through_edit_model(scene):
    obj = pose_to_pose(new_gp())
    session.edit_model(obj, "Lines", lambda m: m.split_interval(7))
    assert session.get_model(obj, "Lines").boundaries == (1, 7, 13, 25)
    assert session.layer_status(obj, "Lines")["unsynced"] == {"added": [], "deleted": [7]}
    shown = session.get_model(obj, "Lines").evaluate(7)
    key_io.write_key_drawing(obj, "Lines", 7, shown, "BREAKDOWN")
    assert live_keys.sync_report(obj, "Lines") == {"moved": [], "added": [], "deleted": []}
    session.edit_model(obj, "Lines", lambda m: m.move_boundary(7, 9))
    assert session.get_model(obj, "Lines").boundaries == (1, 9, 13, 25)
    assert live_keys.sync_report(obj, "Lines") == {"moved": [(9, 7)], "added": [], "deleted": []}
    assert session.layer_status(obj, "Lines")["unsynced"] == {"added": [7], "deleted": [9]}
    session.edit_model(obj, "Lines", lambda m: m.move_boundary(9, 7))
    session.edit_model(obj, "Lines", lambda m: m.remove_interval(7))
    assert session.get_model(obj, "Lines").boundaries == (1, 13, 25)
    assert session.layer_status(obj, "Lines")["unsynced"] == {"added": [7], "deleted": []}
    # a bad edit changes nothing
    before = dict(obj.data[session.PROP]["layers"]["L0"])["token"]
    with pytest.raises(TransientError):
        session.edit_model(obj, "Lines", lambda m: m.move_boundary(13, 40))
    assert obj.data[session.PROP]["layers"]["L0"]["token"] == before


def test_move_and_remove_keys_with_the_model(scene):
    obj = pose_to_pose(new_gp())
    layer = obj.data.layers["Lines"]
    fp = source_fingerprints(obj)
    session.edit_model(obj, "Lines", lambda m: m.move_boundary(13, 16),
                       source_edit=lambda m, _: key_io.move_key(obj, "Lines", 13, 16))
    assert session.get_model(obj, "Lines").boundaries == (1, 16, 25)
    assert [k.frame_number for k in layers.keyframes(layer)] == [1, 16]
    assert source_fingerprints(obj) == {("Lines", 1): fp[("Lines", 1)], ("Lines", 16): fp[("Lines", 13)]}
    assert live_keys.sync_report(obj, "Lines") == {"moved": [], "added": [], "deleted": []}
    # onto a frame that holds a key: refused, model and keys as they were
    add_key(obj, "Lines", 20, D.rough_ball())
    tok = obj.data[session.PROP]["layers"]["L0"]["token"]
    fp = source_fingerprints(obj)
    with pytest.raises(TransientError, match="already has a keyframe at frame 20"):
        key_io.move_key(obj, "Lines", 16, 20)
    with pytest.raises(TransientError, match="already has a keyframe at frame 20"):
        session.edit_model(obj, "Lines", lambda m: m.move_boundary(16, 20),
                           source_edit=lambda m, _: key_io.move_key(obj, "Lines", 16, 20))
    assert obj.data[session.PROP]["layers"]["L0"]["token"] == tok
    assert source_fingerprints(obj) == fp
    assert key_io.move_key(obj, "Lines", 5, 6) is False          # no key at 5
    assert key_io.remove_key(obj, "Lines", 5) is False
    assert key_io.remove_key(obj, "Lines", 20) is True
    assert [k.frame_number for k in layers.keyframes(layer)] == [1, 16]
    # a refused model edit never reaches source_edit
    calls = []
    with pytest.raises(TransientError):
        session.edit_model(obj, "Lines", lambda m: m.remove_interval(5),
                           source_edit=lambda m, _: calls.append(key_io.remove_key(obj, "Lines", 16)))
    assert calls == [] and [k.frame_number for k in layers.keyframes(layer)] == [1, 16]
    session.edit_model(obj, "Lines", lambda m: m.remove_interval(16),
                       source_edit=lambda m, _: key_io.remove_key(obj, "Lines", 16))
    assert session.get_model(obj, "Lines").boundaries == (1, 25)
    assert [k.frame_number for k in layers.keyframes(layer)] == [1]
    with pytest.raises(TransientError, match="no layer 'Ink'"):
        key_io.remove_key(obj, "Ink", 1)


def test_moving_source_keys_retimes(scene):
    obj = pose_to_pose(new_gp())
    layer = obj.data.layers["Lines"]
    fp = source_fingerprints(obj)
    layer.frames.move(13, 16)                 # what the dope sheet grab does
    obj.data.update_tag()                     # frames.move does not tag; the grab does
    bpy.context.view_layer.update()           # runs depsgraph_update_post
    m = session.get_model(obj, "Lines")
    assert m.boundaries == (1, 16, 28)        # the end follows the last key
    assert m.embedding(0).end_frame == 16
    assert session.layer_status(obj, "Lines")["unsynced"] == {"added": [], "deleted": []}
    bpy.context.scene.frame_set(16)
    assert output_strokes(obj, 16).n_strokes == key_b().n_strokes
    moved = {(n, f + 3 if f == 13 else f): v for (n, f), v in fp.items()}
    assert source_fingerprints(obj) == moved  # moving keeps every drawing
    # the handler's own writes do not retrigger a retime
    tok = obj.data[session.PROP]["layers"]["L0"]["token"]
    for _ in range(3):
        bpy.context.view_layer.update()
        bpy.context.scene.frame_set(bpy.context.scene.frame_current + 1)
    assert obj.data[session.PROP]["layers"]["L0"]["token"] == tok
    # several keys at once, to the right: moved right to left
    layer.frames.move(16, 20)
    layer.frames.move(1, 17)
    obj.data.update_tag()
    bpy.context.view_layer.update()
    assert session.get_model(obj, "Lines").boundaries == (17, 20, 32)


def test_moving_keys_of_baked_layer_is_flagged_then_applied(scene):
    obj = pose_to_pose(new_gp())
    bake.bake(obj, "Lines")
    layer = obj.data.layers["Lines"]
    layer.frames.move(1, 3)
    obj.data.update_tag()
    bpy.context.view_layer.update()
    assert session.get_model(obj, "Lines").boundaries == (1, 13, 25)  # baked: not retimed
    st = session.layer_status(obj, "Lines")
    assert st["baked"] and st["stale_bake"]
    assert st["unsynced"] == {"added": [3], "deleted": [1]}
    assert live_keys.sync_report(obj, "Lines")["moved"] == [(1, 3)]
    live_keys.apply_sync(obj, "Lines")
    assert session.get_model(obj, "Lines").boundaries == (3, 13, 25)
    st = session.layer_status(obj, "Lines")
    assert not st["baked"] and not st["stale_bake"]


def test_apply_sync_added_and_deleted_keys(scene):
    obj = pose_to_pose(new_gp())
    ball = D.rough_ball(center=(0.2, 0.9), radius=0.2)
    add_key(obj, "Lines", 7, ball)
    assert live_keys.sync_report(obj, "Lines") == {"moved": [], "added": [7], "deleted": []}
    rep = live_keys.apply_sync(obj, "Lines")
    m = session.get_model(obj, "Lines")
    assert m.boundaries == (1, 7, 13, 25)
    assert rep["created_embeddings"]          # the drawing's strokes, by the lattices covering them
    for eid in rep["created_embeddings"]:
        new = m.embedding(eid)
        assert (new.start_frame, new.end_frame) == (7, 13)
    e0 = m.embedding(0)
    # a KEYFRAME drawn inside an interval ends the embeddings spanning it there (their
    # end keys take the drawing): frame 7 shows the drawing and nothing else
    assert e0.key_frames == [1, 7] and e0.keys[1].kind == "END"
    bpy.context.scene.frame_set(7)
    assert shown_equals_key(obj, 7)
    # a breakdown key adds no embedding
    add_key(obj, "Lines", 4, m.evaluate(4), "BREAKDOWN")
    rep = live_keys.apply_sync(obj, "Lines")
    assert rep["created_embeddings"] == [] and session.get_model(obj, "Lines").boundaries == (1, 4, 7, 13, 25)
    # a key after the end: the end moves to it, a new interval follows
    add_key(obj, "Lines", 30, D.rough_ball(seed=4))
    live_keys.apply_sync(obj, "Lines")
    assert session.get_model(obj, "Lines").boundaries == (1, 4, 7, 13, 30, 47)
    # deleting key 13 removes its interval; the embedding starting there is reported
    obj.data.layers["Lines"].frames.remove(13)
    assert live_keys.sync_report(obj, "Lines")["deleted"] == [13]
    before = {e.id for e in session.get_model(obj, "Lines").embeddings}
    rep = live_keys.apply_sync(obj, "Lines")
    after = {e.id for e in session.get_model(obj, "Lines").embeddings}
    assert rep["removed_embeddings"] == sorted(before - after) and len(rep["removed_embeddings"]) == 1
    assert session.get_model(obj, "Lines").boundaries == (1, 4, 7, 30, 47)
    assert session.layer_status(obj, "Lines")["unsynced"] == {"added": [], "deleted": []}


def shown_equals_key(obj, frame):
    """The output at ``frame`` shows exactly the source key drawing there (any stroke order)."""
    def keys(s):
        pts = np.ascontiguousarray(s.points, dtype=np.float32)
        return sorted(pts[a:b].tobytes() for a, b in zip(s.offsets[:-1], s.offsets[1:]))
    return keys(output_strokes(obj, frame)) == keys(key_io.key_strokes(obj, "Lines", frame))


def test_duplicated_key_shows_its_drawing(scene):
    obj = pose_to_pose(new_gp())
    obj.data.layers["Lines"].frames.copy(1, 5)   # an unchanged copy of key 1 (a KEYFRAME)
    rep = live_keys.apply_sync(obj, "Lines")
    assert rep["added"] == [5]
    m = session.get_model(obj, "Lines")
    assert m.embedding(0).end_frame == 5 and all(m.embedding(i).start_frame == 5
                                                  for i in rep["created_embeddings"])
    bpy.context.scene.frame_set(5)
    assert shown_equals_key(obj, 5)


# -- the source is never written ----------------------------------------------------------------

def test_source_untouched_by_non_writing_calls(scene):
    obj = pose_to_pose(new_gp())
    fp = source_fingerprints(obj)
    dest = key_io.key_strokes(obj, "Lines", 13)
    for call in (lambda: session.get_model(obj, "Lines"),
                 lambda: session.layer_status(obj, "Lines"),
                 lambda: session.refresh(obj),
                 lambda: session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest)),
                 lambda: session.set_preview(obj, True, 0.5),
                 lambda: session.set_preview(obj, False),
                 lambda: live_keys.sync_report(obj, "Lines"),
                 lambda: bake.bake(obj, "Lines"),
                 lambda: bake.clear_bake(obj, "Lines"),
                 lambda: session.edit_model(obj, "Lines", lambda m: m.set_fade(0, 0, "IN"))):
        call()
        assert source_fingerprints(obj) == fp
    for i in range(200):
        bpy.context.scene.frame_set(i % 40 - 5)
    assert source_fingerprints(obj) == fp
    session.remove_animation(obj, "Lines")
    assert source_fingerprints(obj) == fp
    assert OUT not in obj.data.layers and session.PROP not in obj.data


def test_key_strokes_selected_only(scene):
    obj = new_gp()
    add_key(obj, "Lines", 1, key_a())
    drawing = obj.data.layers["Lines"].frames[0].drawing
    # none selected is told apart from all selected
    assert key_io.selected_stroke_indices(obj, "Lines", 1).tolist() == []
    assert key_io.key_strokes(obj, "Lines", 1, selected_only=True).n_strokes == 0
    assert key_io.key_strokes(obj, "Lines", 1).n_strokes == key_a().n_strokes
    n = drawing.attributes.domain_size("CURVE")
    sel = np.zeros(n, bool)
    sel[[2, 5]] = True
    drawing.attributes.new(".selection", "BOOLEAN", "CURVE").data.foreach_set("value", sel)
    assert key_io.selected_stroke_indices(obj, "Lines", 1).tolist() == [2, 5]
    s = key_io.key_strokes(obj, "Lines", 1, selected_only=True)
    assert s.n_strokes == 2
    assert np.array_equal(s.points, key_a().subset([2, 5]).points.astype(np.float32).astype(float))
    sel[:] = True
    drawing.attributes[".selection"].data.foreach_set("value", sel)
    assert key_io.selected_stroke_indices(obj, "Lines", 1).tolist() == list(range(n))
    # a point selection selects its stroke
    drawing.attributes.remove(drawing.attributes[".selection"])
    psel = np.zeros(drawing.attributes.domain_size("POINT"), bool)
    psel[int(key_a().offsets[3]) + 1] = True
    drawing.attributes.new(".selection", "BOOLEAN", "POINT").data.foreach_set("value", psel)
    assert key_io.selected_stroke_indices(obj, "Lines", 1).tolist() == [3]
    with pytest.raises(TransientError):
        key_io.key_strokes(obj, "Lines", 2)
    with pytest.raises(TransientError):
        key_io.selected_stroke_indices(obj, "Lines", 2)


# -- bad input ------------------------------------------------------------------------------------

def test_bad_input_changes_nothing(scene):
    obj = new_gp()
    mesh = bpy.data.objects.new("Empty", None)
    with pytest.raises(TransientError, match="not a Grease Pencil"):
        session.animate_layer(mesh, "Lines")
    with pytest.raises(TransientError, match="not a Grease Pencil"):
        session.animate_layer(None, "Lines")
    obj.data.layers.new("Empty")
    with pytest.raises(TransientError, match="no keyframe"):
        session.animate_layer(obj, "Empty")
    obj.data.layers["Empty"].frames.new(1)
    with pytest.raises(TransientError, match="empty"):
        session.animate_layer(obj, "Empty")
    bad = key_a()
    pts = bad.points.copy()
    pts[3] = np.nan
    layer = obj.data.layers.new("NaN")
    fr = layer.frames.new(1)
    dio.write_drawing(fr.drawing, Strokes(pts, bad.offsets, validate=False))
    with pytest.raises(TransientError, match="frame 1"):
        session.animate_layer(obj, "NaN")
    add_key(obj, "Lines", 1, key_a())
    with pytest.raises(TransientError, match="cell"):
        session.animate_layer(obj, "Lines", cell_size=1e-4)       # over the cell limit
    with pytest.raises(TransientError):
        session.animate_layer(obj, "Lines", plane="DIAGONAL")
    with pytest.raises(TransientError, match="not animated"):
        session.get_model(obj, "Lines")
    assert session.PROP not in obj.data
    assert [l.name for l in obj.data.layers] == ["Empty", "NaN", "Lines"]
    session.animate_layer(obj, "Lines")
    with pytest.raises(TransientError, match="already animated"):
        session.animate_layer(obj, "Lines")
    with pytest.raises(TransientError, match="output layer"):
        session.animate_layer(obj, OUT)


# -- save, reload, corrupt data -------------------------------------------------------------

def test_save_reload_scrub_identical(scene, tmp_path):
    obj = pose_to_pose(new_gp())
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    frames = list(range(-1, 28))
    before = scrub_strokes(obj, frames)
    path = str(tmp_path / "anim.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert handlers.handlers_registered()      # persistent handlers survive the load
    obj = bpy.data.objects["GP"]
    assert same_output(scrub_strokes(obj, frames), before)
    assert session.layer_status(obj, "Lines")["error"] is None


def test_corrupt_property_is_reported_and_untouched(scene, tmp_path):
    obj = pose_to_pose(new_gp())
    path = str(tmp_path / "corrupt.blend")
    obj.data[session.PROP]["layers"]["L0"]["model"]["boundaries"] = "garbage"
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    obj = bpy.data.objects["GP"]
    stored = store.decode(obj.data[session.PROP])
    for f in range(0, 30):
        bpy.context.scene.frame_set(f)        # must not raise
    st = session.layer_status(obj, "Lines")
    assert st["paused"] and "boundaries" in st["error"]
    with pytest.raises(session.StoredDataError, match="boundaries"):
        session.get_model(obj, "Lines")
    with pytest.raises(session.StoredDataError):
        session.edit_model(obj, "Lines", lambda m: None)
    assert store.decode(obj.data[session.PROP]) == stored
    assert session.animated_layers(obj) == ["Lines"]
    # a layout from the future
    obj.data[session.PROP]["version"] = 99
    store.invalidate()
    bpy.context.scene.frame_set(3)
    with pytest.raises(session.StoredDataError, match="newer"):
        session.animated_layers(obj)


def test_failing_layer_pauses_once_and_resumes_on_new_token(scene, capsys):
    obj = pose_to_pose(new_gp())
    entry = obj.data[session.PROP]["layers"]["L0"]
    harness.unpack_stored_model(entry)["embeddings"][0]["keys"][0]["V"] = [1.0, 2.0]   # wrong length
    entry["token"] = "edited-elsewhere"
    for f in range(1, 6):
        bpy.context.scene.frame_set(f)
    err = capsys.readouterr().err
    assert err.count("paused") == 1
    st = session.layer_status(obj, "Lines")
    assert st["paused"] and "keys[0].V" in st["error"]
    session.remove_animation(obj, "Lines")
    session.animate_layer(obj, "Lines")
    bpy.context.scene.frame_set(5)
    assert not session.layer_status(obj, "Lines")["paused"]


# -- undo / redo ----------------------------------------------------------------------------

def test_undo_redo_restores_inbetweens(scene):
    obj = pose_to_pose(new_gp())
    frames = list(range(1, 26, 2))
    bpy.ops.ed.undo_push(message="animate")
    before = scrub_strokes(obj, frames)
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    bpy.ops.ed.undo_push(message="register")
    after = scrub_strokes(obj, frames)
    assert not same_output(after, before)
    bpy.ops.ed.undo()
    obj = bpy.data.objects["GP"]
    assert same_output(scrub_strokes(obj, frames), before)
    bpy.ops.ed.redo()
    obj = bpy.data.objects["GP"]
    assert same_output(scrub_strokes(obj, frames), after)


# -- bake and render ----------------------------------------------------------------------------

def _camera():
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.scene.collection.objects.link(cam)
    cam.data.type = 'ORTHO'
    cam.data.ortho_scale = 4.0
    cam.location = (0.3, -10.0, 0.0)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)   # looks along +Y at the XZ plane
    scene = bpy.context.scene
    scene.camera = cam
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.render.resolution_x = scene.render.resolution_y = 64
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = 'PNG'
    for obj in scene.objects:
        if obj.type == 'GREASEPENCIL' and not obj.data.materials:
            mat = bpy.data.materials.new("Ink")
            bpy.data.materials.create_gpencil_data(mat)
            mat.grease_pencil.color = (0.0, 0.0, 0.0, 1.0)
            obj.data.materials.append(mat)
    return cam


def _pixels(path):
    img = bpy.data.images.load(path)
    px = np.array(img.pixels[:], np.float32).reshape(img.size[1], img.size[0], img.channels)
    bpy.data.images.remove(img)
    return px


def _to_pixel(p):
    """(N, 2) drawing points (x, z) -> (row, col) in the 64x64 image of _camera()."""
    col = (p[:, 0] - 0.3) / 4.0 * 64 + 32
    row = p[:, 1] / 4.0 * 64 + 32                  # image rows go up (bottom first)
    return np.clip(row.astype(int), 0, 63), np.clip(col.astype(int), 0, 63)


def test_bake_then_render_workbench(scene, tmp_path):
    obj = pose_to_pose(new_gp())
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    calls = []
    n = bake.bake(obj, "Lines", progress=lambda i, k: calls.append((i, k)))
    assert n == 25 and calls[-1] == (25, 25)
    out = obj.data.layers[OUT]
    frames = [(f.frame_number, f.keyframe_type) for f in out.frames]
    assert frames == [(f, "GENERATED") for f in range(1, 26)]
    st = session.layer_status(obj, "Lines")
    assert st["baked"] and not st["stale_bake"]
    baked = {f: dio.drawing_fingerprint(out.get_frame_at(f).drawing) for f in range(1, 26)}
    for f in range(0, 30):
        bpy.context.scene.frame_set(f)      # the handler leaves the bake alone
    out = obj.data.layers[OUT]
    assert {f: dio.drawing_fingerprint(out.get_frame_at(f).drawing) for f in range(1, 26)} == baked
    # the baked frames are the live inbetweens
    session_model = session.get_model(obj, "Lines")
    live7 = session_model.evaluate(7)
    assert np.abs(dio.read_drawing(out.get_frame_at(7).drawing).points - live7.points).max() < 1e-6

    # render frame 7 with the sources hidden: the inbetween shows
    session.set_preview(obj, True, 0.0)
    _camera()
    scene_ = bpy.context.scene
    scene_.frame_set(7)
    shown = str(tmp_path / "shown.png")
    scene_.render.filepath = shown
    bpy.ops.render.render(write_still=True)
    obj.data.layers[OUT].hide = True
    empty = str(tmp_path / "empty.png")
    scene_.render.filepath = empty
    bpy.ops.render.render(write_still=True)
    a, b = _pixels(shown), _pixels(empty)
    diff = np.abs(a - b).max(axis=2) > 0.02   # black ink on a transparent film: alpha
    assert diff.sum() > 20
    rows, cols = _to_pixel(live7.points)
    assert diff[rows, cols].mean() > 0.5      # where the strokes are, pixels differ
    bg = np.ones_like(diff)
    bg[rows, cols] = False
    assert diff[bg].mean() < 0.2
    # an edit clears the bake and returns to the live preview
    obj.data.layers[OUT].hide = False
    session.edit_model(obj, "Lines", lambda m: m.set_fade(0, 0, "OUT"))
    st = session.layer_status(obj, "Lines")
    assert not st["baked"] and not st["stale_bake"]
    assert [f.frame_number for f in obj.data.layers[OUT].frames] == [1]


def test_headless_animation_render_runs_the_handler(scene, tmp_path):
    obj = pose_to_pose(new_gp())
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    session.set_preview(obj, True, 0.0)
    _camera()
    sc = bpy.context.scene
    sc.frame_start, sc.frame_end = 3, 9
    sc.frame_step = 6
    sc.render.filepath = str(tmp_path / "f_")
    sc.frame_set(1)
    bpy.ops.render.render(animation=True)
    anim = [_pixels(str(tmp_path / f"f_{f:04d}.png")) for f in (3, 9)]
    assert np.abs(anim[0] - anim[1]).max() > 0.02       # the inbetweens moved
    for f, px in zip((3, 9), anim):                      # same as stills after frame_set
        sc.frame_set(f)
        sc.render.filepath = str(tmp_path / f"still_{f}.png")
        bpy.ops.render.render(write_still=True)
        assert np.array_equal(_pixels(sc.render.filepath), px)


# -- preview ---------------------------------------------------------------------------------

def test_preview_dims_and_restores_exactly(scene):
    obj = pose_to_pose(new_gp())
    src = obj.data.layers["Lines"]
    session.set_preview(obj, False)
    src.opacity = 0.7
    out = obj.data.layers[OUT]
    assert out.hide and src.opacity == pytest.approx(0.7)
    original = src.opacity
    session.set_preview(obj, True, 0.5)
    assert not out.hide and src.opacity == pytest.approx(original * 0.5)
    session.set_preview(obj, True, 0.0)
    assert src.hide
    session.set_preview(obj, False)
    assert src.opacity == original and not src.hide and out.hide
    assert out.opacity == original            # the output keeps the original opacity
    with pytest.raises(TransientError):
        session.set_preview(obj, True, 2.0)
    session.set_preview(obj, True, 0.5)
    for f in (3, 4):
        bpy.context.scene.frame_set(f)
    assert out.opacity == original and src.opacity == pytest.approx(original * 0.5)


def test_layer_rename_is_followed(scene):
    obj = pose_to_pose(new_gp())
    obj.data.layers["Lines"].name = "Ink"
    assert session.animated_layers(obj) in (["Lines"], ["Ink"])
    assert session.get_model(obj, "Ink").boundaries == (1, 13, 25)
    assert session.animated_layers(obj) == ["Ink"]
    assert "Ink (inbetweens)" in obj.data.layers
    bpy.context.scene.frame_set(5)
    assert session.layer_status(obj, "Ink")["error"] is None
    assert output_drawing(obj, 5, "Ink (inbetweens)").attributes.domain_size("POINT") > 0
    # renamed while only the handlers see it
    obj.data.layers["Ink"].name = "Pen"
    bpy.context.scene.frame_set(6)
    assert session.animated_layers(obj) == ["Pen"]


def _duplicate(obj, linked):
    """``bpy.ops.object.duplicate`` of ``obj`` as the user runs it; returns (original, copy)."""
    before = set(bpy.data.objects)
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    with bpy.context.temp_override(active_object=obj, object=obj, selected_objects=[obj],
                                   selected_editable_objects=[obj]):
        assert bpy.ops.object.duplicate(linked=linked) == {'FINISHED'}
    (dup,) = set(bpy.data.objects) - before
    return obj, dup


@pytest.mark.parametrize("how", ["copy", "operator"])
def test_duplicated_object_animates_independently(scene, how):
    obj = pose_to_pose(new_gp())
    bpy.context.scene.frame_set(7)
    if how == "copy":
        dup = obj.copy()
        dup.data = obj.data.copy()
        bpy.context.scene.collection.objects.link(dup)
    else:
        obj, dup = _duplicate(obj, linked=False)
    assert dup.data != obj.data                                   # a full copy: its own data
    fp_obj = source_fingerprints(obj)
    dest = key_io.key_strokes(dup, "Lines", 13)
    session.edit_model(dup, "Lines", lambda m: m.register(0, 1, dest))
    for f in (7, 8, 7):
        bpy.context.scene.frame_set(f)
        a = output_strokes(obj, f)
        b = output_strokes(dup, f)
        assert a.n_strokes == key_a().n_strokes                       # obj: static
        assert b.n_strokes == key_a().n_strokes + key_b().n_strokes   # dup: registered
        assert np.abs(a.points[:100] - key_a().points[:100]).max() < 1e-6   # obj still static
        assert same_output({f: b}, {f: session.get_model(dup, "Lines").evaluate(f)})
    assert session.get_model(obj, "Lines").embedding(0).keys[-1].strokes.n_strokes == 0
    # edits of the original do not reach the copy either
    session.edit_model(obj, "Lines", lambda m: m.set_fade(0, 0, "IN"))
    assert session.get_model(dup, "Lines").embedding(0).segments[0].fade == "NONE"
    assert session.layer_status(dup, "Lines")["error"] is None
    assert source_fingerprints(obj) == fp_obj


def test_linked_duplicate_shares_one_animation(scene):
    obj = pose_to_pose(new_gp())
    obj, dup = _duplicate(obj, linked=True)
    assert dup.data == obj.data                                   # one data-block, one animation
    dest = key_io.key_strokes(dup, "Lines", 13)
    session.edit_model(dup, "Lines", lambda m: m.register(0, 1, dest))
    assert session.get_model(obj, "Lines") is session.get_model(dup, "Lines")
    calls = []
    m = session.get_model(obj, "Lines")
    real = m.evaluate
    m.evaluate = lambda f, hidden=(): calls.append(f) or real(f, hidden=hidden)
    try:
        bpy.context.scene.frame_set(9)
    finally:
        del m.evaluate
    assert calls == [9]                                           # written once, shown by both
    assert output_strokes(dup, 9).n_strokes == key_a().n_strokes + key_b().n_strokes
    assert session.layer_status(obj, "Lines")["error"] is None


# -- several layers, several objects -----------------------------------------------------

def test_several_layers_and_objects(scene):
    objs = []
    for name, off in (("A", 0.0), ("B", 3.0)):
        obj = new_gp(name)
        add_key(obj, "Lines", 1, D.rough_ball(center=(off, 0)))
        add_key(obj, "Lines", 9, D.rough_ball(center=(off + 1, 0.5), squash=0.7, seed=2))
        add_key(obj, "Fish", 5, D.rough_fish(offset=(off, 2)))
        add_key(obj, "Fish", 15, D.rough_fish(offset=(off + 0.5, 2), bend=0.2, seed=4))
        session.animate_layer(obj, "Lines")
        session.animate_layer(obj, "Fish", cell_size=0.1)
        objs.append(obj)
    for obj in objs:
        dest = key_io.key_strokes(obj, "Fish", 15)
        session.edit_model(obj, "Fish", lambda m: m.register(0, 5, dest))
    assert sorted(session.animated_layers(objs[0])) == ["Fish", "Lines"]
    for f in range(0, 30):
        bpy.context.scene.frame_set(f)
        for obj in objs:
            for name in ("Lines", "Fish"):
                m = session.get_model(obj, name)
                d = output_drawing(obj, f, name + " (inbetweens)")
                if f < m.boundaries[0]:
                    assert d is None
                    continue
                got = dio.read_drawing(d)
                want = m.evaluate(min(f, m.boundaries[-2]) if f >= m.boundaries[-1] else f)
                assert got.n_strokes == want.n_strokes
                if want.n_points:
                    assert np.abs(got.points - want.points).max() < 1e-5


# -- linked (read-only) data ----------------------------------------------------------------------

def test_linked_data_is_not_written(scene, tmp_path, capsys):
    obj = pose_to_pose(new_gp())
    dest = key_io.key_strokes(obj, "Lines", 13)
    session.edit_model(obj, "Lines", lambda m: m.register(0, 1, dest))
    bpy.context.scene.frame_set(4)
    lib = str(tmp_path / "lib.blend")
    bpy.ops.wm.save_as_mainfile(filepath=lib)
    new_scene()
    with bpy.data.libraries.load(lib, link=True) as (src, dst):
        dst.objects = ["GP"]
    linked = dst.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    assert linked.data.library is not None
    before = {k: v for k, v in source_fingerprints(linked).items()}
    out_before = dio.drawing_fingerprint(output_drawing(linked, 4))
    for f in range(1, 10):
        bpy.context.scene.frame_set(f)          # must not raise nor write
    assert source_fingerprints(linked) == before
    assert dio.drawing_fingerprint(output_drawing(linked, 4)) == out_before
    st = session.layer_status(linked, "Lines")
    assert st["paused"] and "library" in st["error"]
    assert capsys.readouterr().err.count("paused") == 1
    with pytest.raises(TransientError, match="library"):
        session.edit_model(linked, "Lines", lambda m: m.set_fade(0, 0, "IN"))
    strokes = key_io.key_strokes(linked, "Lines", 1)          # reading is fine
    for call in (lambda: key_io.move_key(linked, "Lines", 13, 15),
                 lambda: key_io.remove_key(linked, "Lines", 13),
                 lambda: key_io.write_key_drawing(linked, "Lines", 30, strokes),
                 lambda: session.set_preview(linked, False),
                 lambda: bake.bake(linked, "Lines"),
                 lambda: bake.clear_bake(linked, "Lines"),
                 lambda: live_keys.apply_sync(linked, "Lines"),
                 lambda: session.remove_animation(linked, "Lines"),
                 lambda: session.animate_layer(linked, "Lines")):
        with pytest.raises(TransientError, match="library|already animated"):
            call()
    assert source_fingerprints(linked) == before
    assert session.get_model(linked, "Lines").boundaries == (1, 13, 25)


def test_output_follows_source_display_settings(scene):
    obj = pose_to_pose(new_gp())
    obj.data.layers.new("Mask")
    src = obj.data.layers["Lines"]
    src.translation = (0.5, 0.0, 0.25)
    src.blend_mode = 'MULTIPLY'
    src.tint_factor = 0.3
    src.use_masks = True
    from transient_embeddings.grease_pencil import compat
    assert compat.add_layer_mask(obj.data, src, obj.data.layers["Mask"], obj) is not None
    session.edit_model(obj, "Lines", lambda m: m.set_fade(0, 0, "IN"))
    out = obj.data.layers[OUT]
    assert tuple(out.translation) == tuple(src.translation)
    assert out.blend_mode == 'MULTIPLY' and out.tint_factor == src.tint_factor
    assert [m.name for m in out.mask_layers] == ["Mask"] and out.use_masks
    src.translation = (0.0, 0.0, 1.0)           # an animated transform is followed per frame
    bpy.context.scene.frame_set(3)
    assert tuple(out.translation) == (0.0, 0.0, 1.0)
    names = [l.name for l in obj.data.layers]
    assert names.index(OUT) == names.index("Lines") + 1
