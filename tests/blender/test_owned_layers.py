# SPDX-License-Identifier: GPL-3.0-or-later
"""The extension writes only layers it owns; nothing out of range gets in; every
file stays loadable and clearable (SPEC §6, F9).

Each case was a bug of 0.1 (commit ed21b7b): hand-drawn layers overwritten
through the stored output name, the wrong layer adopted after a rename,
sources rendering under the inbetweens, out-of-range frames and magnitudes
accepted, NaN attributes stored, corrupted data that no operator could
clear. Headless, through the operators and handlers as a user or a script
reaches them.
"""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import drawings  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import layers as gl  # noqa: E402
from transient_embeddings.grease_pencil import bake, ownership, session, state, store  # noqa: E402
import harness  # noqa: E402  (tests/blender/harness.py)
import scenes  # noqa: E402

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures")
OUT = "Lines (inbetweens)"


extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def new_scene():
    obj = scenes.animated_balls()
    bpy.context.scene.frame_set(7)
    return obj


def gp():
    return bpy.data.objects["GP"]


def hand_layer(obj, name, frames=(1, 5, 9)):
    layer = obj.data.layers.new(name)
    for i, f in enumerate(frames):
        dio.write_drawing(layer.frames.new(f).drawing, drawings.rough_ball((3.0, 0.0), 0.2 + 0.1 * i, seed=9 + i))
    return layer


def fingerprint(layer):
    return [(f.frame_number, f.keyframe_type, dio.drawing_fingerprint(f.drawing)) for f in layer.frames]


def output(obj):
    return ownership.output_layer(obj.data, store.find_entry(obj.data, "Lines")[1]) \
        if store.find_entry(obj.data, "Lines")[1] is not None else None


def entry(obj, name="Lines"):
    return ownership.find_entry(obj.data, name)[1]


def expect_report(op, match, **kwargs):
    with pytest.raises(RuntimeError, match=match) as info:
        op(**kwargs)
    assert "Traceback" not in str(info.value)
    return str(info.value)


# -- 1. only owned layers are written -----------------------------------------------------

def test_a_layer_renamed_to_the_output_name_is_never_written():
    obj = new_scene()
    obj.data.layers.remove(obj.data.layers[OUT])
    sketch = hand_layer(obj, "Sketch")
    sketch.name = OUT
    before = fingerprint(obj.data.layers[OUT])
    bpy.context.scene.frame_set(8)
    assert fingerprint(obj.data.layers[OUT]) == before       # keys at 1, 5, 9 untouched
    out = output(obj)
    assert out is not None and out.name == OUT + ".001"       # a new output, not adopted
    assert out.frames[0].drawing.attributes.domain_size("POINT") > 0


def test_a_stored_output_name_equal_to_the_source_changes_nothing():
    obj = new_scene()
    before = fingerprint(obj.data.layers["Lines"])
    store.set_fields(entry(obj), output="Lines")
    for f in (3, 8, 12, 14):
        bpy.context.scene.frame_set(f)
    assert fingerprint(obj.data.layers["Lines"]) == before
    assert session.refresh(obj, "Lines") is None
    assert fingerprint(obj.data.layers["Lines"]) == before


def test_renaming_the_source_never_adopts_the_layer_in_between():
    obj = new_scene()
    other = hand_layer(obj, "Other", frames=(1, 7))
    # Other sits between the source and its output
    while other.prev_node != obj.data.layers["Lines"]:
        obj.data.layers.move(other, 'DOWN')
    before = fingerprint(other)
    obj.data.layers["Lines"].name = "Ink"
    obj.data.layers.active = obj.data.layers["Ink"]
    bpy.context.scene.frame_set(7)
    assert session.animated_layers(obj) == ["Ink"]
    assert bpy.ops.transient.split_interval(frame=7) == {'FINISHED'}
    assert bpy.ops.transient.remove_interval(frame=13) == {'FINISHED'}
    assert fingerprint(obj.data.layers["Other"]) == before
    assert 13 not in [f.frame_number for f in obj.data.layers["Ink"].frames]
    assert "Ink (inbetweens)" in obj.data.layers            # the output followed the rename


def test_identity_survives_rename_move_undo_and_reload(tmp_path):
    obj = new_scene()
    e = entry(obj)
    sid, oid = e["source_id"], e["output_id"]
    assert sid and oid and sid != oid
    assert store.layout_version(obj.data) == store.VERSION == 4
    assert obj.data.layers[OUT].lock
    group = obj.data.layer_groups.new("Group")
    obj.data.layers.move_to_layer_group(obj.data.layers["Lines"], group)
    obj.data.layers["Lines"].name = "Ink"
    obj.data.layers[OUT].name = "Generated"
    bpy.context.scene.frame_set(9)
    obj = gp()
    e = entry(obj, "Ink")
    assert gl.layer_id(obj.data, obj.data.layers["Ink"]) == sid
    assert ownership.output_layer(obj.data, e).name == "Generated"
    assert session.layer_status(obj, "Ink")["error"] is None
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.transient.set_fade(mode='IN') in ({'FINISHED'}, {'CANCELLED'})
    bpy.ops.ed.undo_push(message="after")
    bpy.ops.ed.undo()
    obj = gp()
    assert gl.layer_id(obj.data, obj.data.layers["Ink"]) == sid
    path = str(tmp_path / "ids.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    obj = gp()
    assert gl.layer_id(obj.data, obj.data.layers["Ink"]) == sid
    assert gl.layer_id(obj.data, obj.data.layers["Generated"]) == oid
    obj.data.layers.active = obj.data.layers["Ink"]
    assert bpy.ops.transient.remove_animation('EXEC_DEFAULT') == {'FINISHED'}
    assert "Generated" not in obj.data.layers                # renamed output found and removed
    assert obj.data.get(store.PROP) is None


def _duplicate(obj, layer):
    obj.data.layers.active = layer
    with bpy.context.temp_override(object=obj, active_object=obj):
        assert bpy.ops.grease_pencil.layer_duplicate(empty_keyframes=False) == {'FINISHED'}
    return obj.data.layers.active


def test_duplicated_source_and_output_are_plain_layers():
    obj = new_scene()
    copy = _duplicate(obj, obj.data.layers["Lines"])
    assert copy.name == "Lines.001"
    out_copy = _duplicate(obj, obj.data.layers[OUT])
    before = fingerprint(out_copy)
    bpy.context.scene.frame_set(4)
    bpy.context.scene.frame_set(10)
    assert session.animated_layers(obj) == ["Lines"]
    obj.data.layers.active = obj.data.layers["Lines"]
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    ids = gl.layer_ids(obj.data)
    names = [l.name for l in obj.data.layers]
    assert ids[names.index("Lines.001")] == 0 and ids[names.index(out_copy.name)] == 0
    assert fingerprint(obj.data.layers[out_copy.name]) == before   # never written
    obj.data.layers.active = obj.data.layers["Lines.001"]
    assert not bpy.ops.transient.set_spacing.poll()              # the copy is not animated


@pytest.mark.parametrize("how", ["unreadable", "ambiguous"])
def test_remove_animation_keeps_the_copies_of_an_output_it_cannot_tell_apart(how):
    # soak seed 4 (step 202): copies duplicated from the output carry its identity until
    # a refresh clears theirs; when the stored data became unreadable, or the original
    # output was renamed so none is named as stored, Remove Animation removed the output
    # and every copy with it (all locked, all generated frames), the artist's copies lost
    obj = new_scene()
    copies = [_duplicate(obj, obj.data.layers[OUT]) for _ in range(2)]
    kept = {c.name: fingerprint(c) for c in copies}
    if how == "unreadable":
        obj.data[store.PROP] = "x"
    else:
        obj.data.layers[OUT].name = "Renamed"
    obj.data.layers.active = obj.data.layers["Lines"]
    assert bpy.ops.transient.remove_animation() == {'FINISHED'}
    for name, before in kept.items():
        copy = obj.data.layers.get(name)
        assert copy is not None and fingerprint(copy) == before
        assert not copy.lock and gl.layer_id(obj.data, copy) == 0     # plain layers
    assert not any(gl.layer_ids(obj.data))


def test_remove_animation_of_unreadable_data_still_removes_a_lone_output():
    obj = new_scene()
    obj.data[store.PROP] = "x"
    obj.data.layers.active = obj.data.layers["Lines"]
    assert bpy.ops.transient.remove_animation() == {'FINISHED'}
    assert [l.name for l in obj.data.layers] == ["Lines"]


def test_a_key_drawn_in_the_output_is_reported_not_deleted():
    obj = new_scene()
    out = obj.data.layers[OUT]
    out.lock = False
    dio.write_drawing(out.frames.new(5).drawing, drawings.rough_ball((2.0, 0.0), 0.3, seed=4))
    drawn = dio.drawing_fingerprint(out.frames[1].drawing)
    bpy.context.scene.frame_set(8)
    frames = {f.frame_number: f for f in obj.data.layers[OUT].frames}
    assert 5 in frames and dio.drawing_fingerprint(frames[5].drawing) == drawn
    status = session.layer_status(obj, "Lines")
    assert status["paused"] and "drawn key at frame 5" in status["error"]
    expect_report(bpy.ops.transient.bake, "drawn key at frame 5")
    said = session.remove_animation(obj, "Lines")
    assert "was kept" in said
    assert OUT in obj.data.layers and not obj.data.layers[OUT].lock
    assert 5 in [f.frame_number for f in obj.data.layers[OUT].frames]


def test_the_preview_resumes_once_the_drawn_key_is_gone():
    obj = new_scene()
    out = obj.data.layers[OUT]
    out.frames.new(5)
    bpy.context.scene.frame_set(8)
    assert session.layer_status(obj, "Lines")["paused"]
    obj.data.layers[OUT].frames.remove(5)
    bpy.context.scene.frame_set(9)
    assert session.layer_status(obj, "Lines")["error"] is None


# -- 2. renders show the inbetweens only ----------------------------------------------------

def _render_alpha(obj):
    return int(np.count_nonzero(_render_mask(obj)))


def _render_mask(obj):
    """(96 * 96,) bool: the pixels a Workbench render of the current frame inks."""
    scene = bpy.context.scene
    if scene.camera is None:
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        cam.data.type, cam.data.ortho_scale = 'ORTHO', 3.0
        cam.location, cam.rotation_euler = (0.5, -10.0, 0.0), (1.5707963, 0.0, 0.0)
        scene.camera = cam
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 96
        scene.render.film_transparent = True
    if not obj.data.materials:
        mat = bpy.data.materials.new("ink")
        bpy.data.materials.create_gpencil_data(mat)
        obj.data.materials.append(mat)
    bpy.ops.render.render()
    path = os.path.join(bpy.app.tempdir or "/tmp", "owned_render.png")
    bpy.data.images["Render Result"].save_render(path, scene=scene)
    image = bpy.data.images.load(path)
    alpha = np.array(image.pixels[:]).reshape(-1, 4)[:, 3]
    bpy.data.images.remove(image)
    return alpha > 0.1


def test_the_source_is_kept_out_of_renders_and_restored():
    obj = new_scene()
    source = obj.data.layers["Lines"]
    assert ownership.is_marker(source.viewlayer_render)
    session.set_preview(obj, False)
    assert source.viewlayer_render == ""
    source.viewlayer_render = "ViewLayer"
    session.set_preview(obj, True)
    assert ownership.is_marker(source.viewlayer_render)
    assert obj.data.layers[OUT].viewlayer_render == "ViewLayer"
    bpy.context.scene.frame_set(7)
    assert _render_alpha(obj) > 0                    # the inbetweens render
    obj.data.layers[OUT].hide = True
    assert _render_alpha(obj) == 0                   # and nothing of the dimmed source
    obj.data.layers[OUT].hide = False
    assert bpy.ops.transient.bake() == {'FINISHED'}  # baked: the same
    bpy.context.scene.frame_set(7)
    assert _render_alpha(obj) > 0
    obj.data.layers[OUT].hide = True
    assert _render_alpha(obj) == 0
    obj.data.layers[OUT].hide = False
    assert bpy.ops.transient.remove_animation('EXEC_DEFAULT') == {'FINISHED'}
    assert obj.data.layers["Lines"].viewlayer_render == "ViewLayer"


def test_renders_are_never_blank_and_match_the_source_outside_the_inbetweens():
    """Issue 21 §3: at every frame of the scene the render shows what the source
    would (nothing before the first key, the last key held to the scene's end),
    live and baked, against a preview-off control; inside, the inbetweens."""
    obj = scenes.animated_balls()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 0, 60
    assert session.get_model(obj, "Lines").boundaries == (1, 13, 25)
    frames = (0, 1, 7, 13, 24, 25, 40, 60)

    def masks():
        out = {}
        for f in frames:
            scene.frame_set(f)
            out[f] = _render_mask(obj)
        return out

    live = masks()
    assert bpy.ops.transient.bake() == {'FINISHED'}
    baked = masks()
    assert bpy.ops.transient.clear_bake() == {'FINISHED'}
    session.set_preview(obj, False)
    control = masks()
    for f in frames:
        assert np.count_nonzero(baked[f] != live[f]) <= 2, f"frame {f}: the bake renders otherwise"
        if f == 0:
            assert not live[f].any() and not control[f].any()
        elif f == 7:
            assert live[f].any()                     # an inbetween, not the key the source holds
        else:                                        # the keys and from the end on: the source
            assert live[f].any(), f"frame {f} renders blank"
            assert np.count_nonzero(live[f] != control[f]) <= 0.02 * np.count_nonzero(control[f]), f
    assert np.count_nonzero(live[60] != live[13]) <= 2      # the last key, held


# -- 3. nothing out of range gets in -----------------------------------------------------------

def test_frames_outside_blenders_range_are_refused():
    obj = new_scene()
    with pytest.raises(session.SessionError, match="frame range"):
        session.edit_model(obj, "Lines", lambda m: m.move_boundary(25, 2_000_000))
    assert bpy.ops.transient.move_boundary(frame=25, new_frame=2_000_000) == {'FINISHED'}
    assert session.get_model(obj, "Lines").boundaries[-1] == gl.FRAME_MAX  # clamped, agreed
    assert bpy.ops.transient.move_boundary(frame=gl.FRAME_MAX, new_frame=25) == {'FINISHED'}
    before = session.get_model(obj, "Lines").boundaries
    bpy.context.scene.frame_set(14)
    expect_report(bpy.ops.transient.trace, "frame range", length=10 ** 8)
    assert session.get_model(obj, "Lines").boundaries == before
    expect_report(bpy.ops.transient.bake, "at most 100000", frame_start=-2 ** 31, frame_end=0)
    with pytest.raises(session.SessionError, match="frame range"):
        bake.check_bake(obj, "Lines", -2 ** 31, 0)


def test_bake_memory_is_bounded(monkeypatch):
    obj = new_scene()
    from transient_embeddings.grease_pencil import bake
    monkeypatch.setattr(bake, "MAX_BAKE_BYTES", 10_000)
    msg = expect_report(bpy.ops.transient.bake, "would need about")
    assert "GiB" in msg and not session.layer_status(obj, "Lines")["baked"]


def test_magnitudes_no_drawing_can_have_are_refused():
    new_scene()
    bpy.context.scene.frame_set(7)
    before = session.get_model(gp(), "Lines").embeddings[0].keys[1].V.copy()
    expect_report(bpy.ops.transient.shift, "times the drawing's size", offset=(float("inf"), 0.0))
    expect_report(bpy.ops.transient.shift, "between", scale=(1.0, float("inf")))
    expect_report(bpy.ops.transient.add_constraint, "times the drawing's size", location=(1e30, 0.0))
    assert np.array_equal(session.get_model(gp(), "Lines").embeddings[0].keys[1].V, before)


def test_rigidity_has_a_hard_bound():
    new_scene()
    bpy.context.scene.frame_set(5)
    op = bpy.ops.transient.register.get_rna_type()
    assert op.properties["rigidity"].hard_max <= 200
    assert bpy.ops.transient.register(rigidity=10 ** 6) == {'FINISHED'}


def test_nan_radius_is_refused_at_input_and_repaired_in_stored_files(tmp_path):
    obj = scenes.new_gp_object()
    layer = obj.data.layers.new("Lines")
    obj.data.layers.active = layer
    ball = drawings.rough_ball((0.0, 0.0), 0.5, seed=0)
    drawing = layer.frames.new(1).drawing
    dio.write_drawing(drawing, ball)
    radius = np.zeros(drawing.attributes.domain_size("POINT"), np.float32)
    drawing.attributes["radius"].data.foreach_get("value", radius)
    radius[3] = np.nan
    drawing.attributes["radius"].data.foreach_set("value", radius)
    expect_report(bpy.ops.transient.animate_layer, "NaN or infinite 'radius'")
    assert store.PROP not in obj.data
    radius[3] = 0.01
    drawing.attributes["radius"].data.foreach_set("value", radius)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    # a file of 0.1 that stored a NaN radius
    model = harness.unpack_stored_model(obj.data[store.PROP]["layers"]["L0"])
    data = model["embeddings"][0]["keys"][0]["strokes"]
    attr = data["point_attrs"]["radius"]["data"]
    values = np.array(attr, dtype=np.float64)
    values[5] = np.nan
    del data["point_attrs"]["radius"]["data"]
    data["point_attrs"]["radius"]["data"] = values
    path = str(tmp_path / "nan.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    obj = gp()
    assert session.layer_status(obj, "Lines")["error"] is None      # loads
    assert any("repaired" in n for n in session.layer_notes(obj, "Lines"))
    r = session.get_model(obj, "Lines").embeddings[0].keys[0].strokes.point_attrs["radius"]
    assert np.all(np.isfinite(r))
    obj.data.layers.active = obj.data.layers["Lines"]
    assert bpy.ops.transient.set_fade(mode='NONE') in ({'FINISHED'},)
    stored = store.decode(obj.data[store.PROP]["layers"]["L0"]["model"])["embeddings"][0]["keys"][0]["strokes"]
    assert np.all(np.isfinite(np.array(stored["point_attrs"]["radius"]["data"])))   # written back
    assert session.layer_notes(obj, "Lines") == []


# -- 4. corrupted stored data is always clearable ----------------------------------------------------

ENTRY_CORRUPTIONS = [
    ("source_opacity", "not a number", "source_opacity: expected a number"),
    ("output", 7, "output: expected a string"),
    ("baked", "yes", "baked: expected an integer"),
]


@pytest.mark.parametrize("field, value, message", ENTRY_CORRUPTIONS)
def test_wrong_typed_fields_give_a_clear_message_and_clear(field, value, message):
    obj = new_scene()
    entry(obj)[field] = value
    store.invalidate()
    for op in (bpy.ops.transient.set_fade, bpy.ops.transient.bake, bpy.ops.transient.register):
        expect_report(op, message)
    bpy.context.scene.frame_set(9)
    # the display-only output name is rewritten by the refresh; the others pause the layer
    assert session.layer_status(obj, "Lines")["error"] or entry(obj)["output"] == OUT
    assert not state.unexpected_failures()
    assert bpy.ops.transient.remove_animation('EXEC_DEFAULT') == {'FINISHED'}
    assert store.PROP not in obj.data and OUT not in obj.data.layers


def test_an_entry_that_is_not_a_group_is_clearable():
    obj = new_scene()
    obj.data[store.PROP]["layers"]["L0"] = 5
    store.invalidate()
    bpy.context.scene.frame_set(9)
    assert bpy.ops.transient.remove_animation.poll()
    assert bpy.ops.transient.remove_animation('EXEC_DEFAULT') == {'FINISHED'}
    assert store.PROP not in obj.data


ROOT_CORRUPTIONS = [5, "text", {"version": 2}, {"version": 0, "layers": {}},
                    {"version": "1", "layers": {}}, {"version": 1.0, "layers": {}}]


@pytest.mark.parametrize("root", ROOT_CORRUPTIONS, ids=repr)
def test_root_corruption_is_clearable(root):
    obj = new_scene()
    obj.data[store.PROP] = root
    store.invalidate()
    bpy.context.scene.frame_set(9)
    assert not state.unexpected_failures()
    expect_report(bpy.ops.transient.set_fade, "animated|stored")
    assert bpy.ops.transient.remove_animation.poll()
    assert bpy.ops.transient.remove_animation('EXEC_DEFAULT') == {'FINISHED'}
    assert store.PROP not in obj.data


def test_newer_data_is_refused_and_kept():
    obj = new_scene()
    obj.data[store.PROP]["version"] = store.VERSION + 1
    store.invalidate()
    kept = obj.data[store.PROP].to_dict()
    expect_report(bpy.ops.transient.remove_animation, "update the extension")
    assert obj.data[store.PROP].to_dict() == kept


def test_hand_edits_of_the_property_are_picked_up_before_an_edit():
    obj = new_scene()
    bpy.context.scene.frame_set(5)
    e = harness.stored_embeddings(obj.data[store.PROP]["layers"]["L0"])[0]
    linear = session.get_model(obj, "Lines").embeddings[0].segments[0].spacing.to_dict()
    harness.edit_packed(e, '"fade":"NONE"', '"fade":"OUT"')        # token unchanged
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}
    m = session.get_model(obj, "Lines")
    assert m.embeddings[0].segments[0].fade == "OUT"      # the hand edit was not overwritten
    assert str(m.embeddings[0].segments[0].spacing.to_dict()) != str(linear)


def test_a_hand_edit_of_an_embedding_an_edit_left_alone_is_picked_up():
    """After an edit only what it changed is checksummed again (the other
    embeddings keep the checksum of the form they were stored from); a hand
    edit of one it left alone is still picked up before the next edit."""
    obj = new_scene()
    bpy.context.scene.frame_set(5)
    assert bpy.ops.transient.set_spacing(preset='EASE_IN') == {'FINISHED'}       # embedding 0
    embs = harness.stored_embeddings(obj.data[store.PROP]["layers"]["L0"])
    assert len(embs) == 2
    harness.edit_packed(embs[1], '"fade":"NONE"', '"fade":"OUT"')  # token unchanged
    assert bpy.ops.transient.set_spacing(preset='EASE_OUT') == {'FINISHED'}
    m = session.get_model(obj, "Lines")
    assert m.embeddings[1].segments[0].fade == "OUT"      # the hand edit was not overwritten

def test_a_file_saved_by_0_1_loads_migrates_and_scrubs_identically():
    bpy.ops.wm.open_mainfile(filepath=os.path.join(FIXTURES, "legacy_ed21b7b.blend"))
    obj = gp()
    assert store.layout_version(obj.data) == store.VERSION
    e = entry(obj)
    assert e["source_id"] and e["output_id"]
    assert obj.data.layers[OUT].lock
    expected = np.load(os.path.join(FIXTURES, "legacy_ed21b7b.npz"))
    sketch = fingerprint(obj.data.layers["Sketch"])
    for f in range(1, 15):
        bpy.context.scene.frame_set(f)
        s = dio.read_drawing(obj.data.layers[OUT].frames[0].drawing)
        assert np.array_equal(s.points, expected[f"points_{f}"]), f
        assert np.array_equal(s.offsets, expected[f"offsets_{f}"]), f
        assert np.array_equal(s.point_attrs["radius"], expected[f"radius_{f}"]), f
    assert fingerprint(obj.data.layers["Sketch"]) == sketch


def open_without_handlers(fixture):
    """Open a fixture as if the extension were enabled after the file loaded."""
    from transient_embeddings.grease_pencil import handlers
    handlers.unregister()
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.join(FIXTURES, fixture))
    finally:
        handlers.register()


def test_a_file_saved_by_0_2_loads_migrates_and_scrubs_identically():
    """c6cd410 kept the identities in the LAYER-domain attribute Blender's join
    corrupts: on load they move into the layers' tags and the attribute goes."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(FIXTURES, "c6cd410.blend"))
    obj = gp()
    data = obj.data
    assert data.attributes.get(gl.LEGACY_LAYER_ID) is None and store.layout_version(data) == store.VERSION
    e = entry(obj, "Ink")
    out = data.layers["Ink (inbetweens)"]
    assert e["source_id"] == gl.layer_id(data, data.layers["Ink"]) > 0
    assert e["output_id"] == gl.layer_id(data, out) > 0 and out.lock
    assert gl.layer_id(data, data.layers["Sketch"]) == 0
    keep = ownership.marker_settings(data.layers["Ink"].viewlayer_render)
    assert keep == {"opacity": pytest.approx(0.8), "hide": False, "viewlayer": ""}
    expected = np.load(os.path.join(FIXTURES, "c6cd410.npz"))
    sketch = fingerprint(data.layers["Sketch"])
    for f in range(1, 15):
        bpy.context.scene.frame_set(f)
        s = dio.read_drawing(out.frames[0].drawing)
        assert np.array_equal(s.points, expected[f"points_{f}"]), f
        assert np.array_equal(s.offsets, expected[f"offsets_{f}"]), f
    assert fingerprint(data.layers["Sketch"]) == sketch
    session.remove_animation(obj, "Ink")
    ink = data.layers["Ink"]
    assert ink.opacity == pytest.approx(0.8) and ink.viewlayer_render == "" and gl.layer_id(data, ink) == 0
    assert "Ink (inbetweens)" not in [l.name for l in data.layers]


def test_a_0_2_file_reads_before_it_is_migrated(monkeypatch):
    """Enabled after the file loaded (no load handler ran): the attribute is read
    until a write is allowed, then migrated."""
    open_without_handlers("c6cd410.blend")
    obj = gp()
    assert obj.data.attributes.get(gl.LEGACY_LAYER_ID) is not None
    key, e = ownership.find_entry(obj.data, "Ink")
    assert e is not None and ownership.output_layer(obj.data, e).name == "Ink (inbetweens)"
    session.refresh(obj, "Ink")
    assert obj.data.attributes.get(gl.LEGACY_LAYER_ID) is None
    assert e["source_id"] == gl.layer_id(obj.data, obj.data.layers["Ink"]) > 0


@pytest.mark.parametrize("damage", ["version_string", "layers_not_a_group"])
def test_remove_animation_of_an_unreadable_root_gives_the_source_back(damage):
    """Issue 17 §4: the layers keep what to give back, so an unreadable property
    still restores the source's opacity and render setting and removes the output."""
    obj = new_scene()
    data = obj.data
    bpy.ops.transient.set_preview(enabled=False)
    data.layers["Lines"].opacity = 0.6
    bpy.ops.transient.set_preview(enabled=True)
    assert data.layers["Lines"].opacity == pytest.approx(0.6 * 0.25)
    if damage == "version_string":
        data[store.PROP]["version"] = "2"
    else:
        data[store.PROP]["layers"] = 3
    store.invalidate()
    assert bpy.ops.transient.remove_animation() == {'FINISHED'}
    assert store.PROP not in data
    src = data.layers["Lines"]
    assert src.opacity == pytest.approx(0.6) and src.viewlayer_render == "" and not src.hide
    assert [l.name for l in data.layers] == ["Lines"] and gl.layer_id(data, src) == 0


def test_a_file_whose_property_is_gone_gives_the_source_back(tmp_path):
    obj = new_scene()
    data = obj.data
    bpy.ops.transient.set_preview(enabled=False)
    data.layers["Lines"].opacity = 0.7
    bpy.ops.transient.set_preview(enabled=True)
    del data[store.PROP]                     # e.g. a script or another add-on cleared it
    path = str(tmp_path / "gone.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    data = gp().data
    src = data.layers["Lines"]
    assert src.opacity == pytest.approx(0.7) and src.viewlayer_render == ""
    assert [l.name for l in data.layers] == ["Lines"] and gl.layer_id(data, src) == 0


def test_a_0_1_file_reads_where_nothing_may_be_written(monkeypatch):
    """Enabled after the file loaded (no load handler ran) and asked from a panel's
    draw, where Blender refuses writes: the layout-1 entry is read by name."""
    open_without_handlers("legacy_ed21b7b.blend")
    obj = gp()
    assert store.layout_version(obj.data) == 1

    def refuse(*_a, **_k):
        raise AttributeError("Writing to ID classes in this context is not allowed")
    monkeypatch.setattr(store, "set_fields", refuse)
    status = session.layer_status(obj, "Lines")
    assert status["error"] is None and session.get_model(obj, "Lines").boundaries == (1, 13, 25)
    assert store.layout_version(obj.data) == 1          # nothing was written
    monkeypatch.undo()
    session.refresh(obj, "Lines")                       # where writing is allowed: upgraded
    assert store.layout_version(obj.data) == store.VERSION


@pytest.mark.parametrize("moved", [False, True])
def test_a_parented_source_never_moves_for_its_tag(moved):
    """Writing ``parent_bone`` recomputes a parented layer's parent inverse: the tag
    is written only where that changes nothing, else the layers go by name."""
    obj = scenes.new_gp_object()
    scenes.add_key_layer(obj, "Lines", scenes.ball_keys())
    empty = bpy.data.objects.new("Empty", None)
    bpy.context.scene.collection.objects.link(empty)
    empty.location = (1.0, 2.0, 0.5)
    bpy.context.view_layer.update()
    source = obj.data.layers["Lines"]
    source.parent = empty
    if moved:
        empty.location = (4.0, -1.0, 0.0)
        bpy.context.view_layer.update()
    inverse = [tuple(r) for r in source.matrix_parent_inverse]
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    data = obj.data
    source, out = data.layers["Lines"], data.layers[OUT]
    assert [tuple(r) for r in source.matrix_parent_inverse] == inverse
    assert [tuple(r) for r in out.matrix_parent_inverse] == inverse
    e = entry(obj)
    assert bool(e["source_id"]) == (not moved) and bool(e["output_id"]) == (not moved)
    bpy.context.scene.frame_set(7)
    assert dio.read_drawing(data.layers[OUT].frames[0].drawing).n_points > 0
    assert session.layer_status(obj, "Lines")["error"] is None
    session.remove_animation(obj, "Lines")
    assert [tuple(r) for r in data.layers["Lines"].matrix_parent_inverse] == inverse
    assert [l.name for l in data.layers] == ["Lines"]


def test_a_bone_set_after_animating_keeps_the_animation():
    """Parenting an animated source to an armature bone replaces its tag with the
    bone's name: the layers are followed by name from then on, no new output."""
    obj = new_scene()
    arm = bpy.data.armatures.new("Arm")
    rig = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='EDIT')
    bone = arm.edit_bones.new("Bone")
    bone.head, bone.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.context.view_layer.objects.active = obj
    source = obj.data.layers["Lines"]
    source.parent = rig
    source.parent_bone = "Bone"
    for f in (3, 8, 12):
        bpy.context.scene.frame_set(f)
    session.refresh(obj, "Lines")
    data = obj.data
    assert [l.name for l in data.layers] == ["Lines", OUT]
    assert data.layers[OUT].parent_bone == "Bone" and data.layers[OUT].parent == rig
    assert session.layer_status(obj, "Lines")["error"] is None
    assert dio.read_drawing(data.layers[OUT].frames[0].drawing).n_points > 0


def test_an_unreadable_entry_keeps_its_layers_on_load(tmp_path):
    """Data it cannot read is left as it is: a load does not give its layers back
    (Remove Animation does)."""
    obj = new_scene()
    obj.data[store.PROP]["layers"]["L0"]["source_opacity"] = "high"
    path = str(tmp_path / "broken.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    data = gp().data
    assert [l.name for l in data.layers] == ["Lines", OUT]
    assert gl.layer_id(data, data.layers["Lines"]) and ownership.is_marker(data.layers["Lines"].viewlayer_render)
    assert bpy.ops.transient.remove_animation() == {'FINISHED'}
    assert [l.name for l in data.layers] == ["Lines"] and data.layers["Lines"].viewlayer_render == ""
