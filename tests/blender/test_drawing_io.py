# SPDX-License-Identifier: GPL-3.0-or-later
"""Reading and writing GP v3 drawings, fingerprints, output layers and keyframes.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0). Every test builds its
own scene from factory settings. Equalities are exact (bit for bit) unless a
tolerance is stated.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import transient_embeddings.grease_pencil.drawing_io as dio  # noqa: E402
import transient_embeddings.grease_pencil.layers as gl  # noqa: E402
from transient_embeddings.grease_pencil import compat  # noqa: E402
from transient_embeddings.core.errors import StrokeError  # noqa: E402
from transient_embeddings.core.strokes import Strokes  # noqa: E402
import scenes  # noqa: E402  (tests/blender/scenes.py)


@pytest.fixture
def gp_object():
    return scenes.new_gp_object()


def new_drawing(obj, layer_name="Lines", frame=1):
    layer = obj.data.layers.get(layer_name) or obj.data.layers.new(layer_name)
    return layer.frames.new(frame).drawing


def fill_drawing(drawing, lengths, seed=0):
    """Content written with the raw bpy API (not the module under test)."""
    rng = np.random.default_rng(seed)
    drawing.add_strokes([int(n) for n in lengths])
    n, s = int(np.sum(lengths)), len(lengths)
    a = drawing.attributes
    a["position"].data.foreach_set("vector", rng.normal(size=3 * n).astype(np.float32))
    values = {
        ("radius", "FLOAT", "POINT", "value"): rng.uniform(0.001, 0.1, n).astype(np.float32),
        ("opacity", "FLOAT", "POINT", "value"): rng.uniform(0, 1, n).astype(np.float32),
        ("vertex_color", "FLOAT_COLOR", "POINT", "color"): rng.uniform(0, 1, 4 * n).astype(np.float32),
        ("material_index", "INT", "CURVE", "value"): rng.integers(0, 4, s).astype(np.int32),
        ("cyclic", "BOOLEAN", "CURVE", "value"): rng.integers(0, 2, s).astype(bool),
        ("start_cap", "INT8", "CURVE", "value"): rng.integers(0, 2, s).astype(np.int8),
        ("end_cap", "INT8", "CURVE", "value"): rng.integers(0, 2, s).astype(np.int8),
        ("softness", "FLOAT", "CURVE", "value"): rng.uniform(0, 1, s).astype(np.float32),
        ("fill_color", "FLOAT_COLOR", "CURVE", "color"): rng.uniform(0, 1, 4 * s).astype(np.float32),
    }
    for (name, data_type, domain, prop), buf in values.items():
        a.new(name, data_type, domain).data.foreach_set(prop, buf)
    return drawing


def raw_positions(drawing):
    n = drawing.attributes.domain_size("POINT")
    buf = np.empty(3 * n, np.float32)
    drawing.attributes["position"].data.foreach_get("vector", buf)
    return buf.reshape(n, 3)


LENGTHS = [5, 1, 12, 3, 7]


@pytest.mark.parametrize("plane", sorted(dio.PLANES))
def test_round_trip_is_exact_on_every_plane(gp_object, plane):
    src = fill_drawing(new_drawing(gp_object), LENGTHS)
    before = dio.drawing_fingerprint(src)
    strokes = dio.read_drawing(src, plane)
    assert dio.drawing_fingerprint(src) == before  # reading changes nothing

    u, v, d = dio.PLANES[plane]
    pos = raw_positions(src)
    assert strokes.points.dtype == np.float64
    assert np.array_equal(strokes.points, pos[:, [u, v]].astype(np.float64))
    assert np.array_equal(strokes.point_attrs[dio.DEPTH], pos[:, d].astype(np.float64))
    assert np.array_equal(strokes.offsets, np.concatenate([[0], np.cumsum(LENGTHS)]))
    for name in ("radius", "opacity", "vertex_color"):
        assert name in strokes.point_attrs
    for name in ("material_index", "cyclic", "start_cap", "end_cap", "softness", "fill_color"):
        assert name in strokes.stroke_attrs
    assert strokes.point_attrs["vertex_color"].shape == (sum(LENGTHS), 4)
    assert strokes.stroke_attrs["cyclic"].dtype == np.bool_
    assert strokes.stroke_attrs["start_cap"].dtype == np.int8
    assert "curve_type" not in strokes.stroke_attrs

    dst = new_drawing(gp_object, "Out")
    dio.write_drawing(dst, strokes, plane)
    assert dio.read_drawing(dst, plane).equals(strokes)
    assert np.array_equal(raw_positions(dst), pos)
    # Written with the same attribute set as the source: byte-identical.
    assert dio.drawing_fingerprint(dst) == before
    assert {(a.name, a.domain, a.data_type) for a in dst.attributes} == \
        {(a.name, a.domain, a.data_type) for a in src.attributes}


def test_planes_map_view_axes_unmirrored():
    # u x v points toward the viewer of the named view (counter-clockwise stays so).
    toward_viewer = {"FRONT": (0, -1, 0), "SIDE": (1, 0, 0), "TOP": (0, 0, 1)}
    for plane, (u, v, d) in dio.PLANES.items():
        assert sorted((u, v, d)) == [0, 1, 2]
        eu, ev = np.eye(3)[u], np.eye(3)[v]
        assert np.array_equal(np.cross(eu, ev), toward_viewer[plane])


def test_writing_twice_gives_identical_drawings(gp_object):
    strokes = dio.read_drawing(fill_drawing(new_drawing(gp_object), LENGTHS, seed=3))
    a, b = new_drawing(gp_object, "A"), new_drawing(gp_object, "B")
    fill_drawing(b, [2, 2, 2], seed=9)  # previous content must not leak
    b.attributes.new("leftover", "FLOAT", "POINT")
    dio.write_drawing(a, strokes)
    dio.write_drawing(b, strokes)
    assert dio.drawing_fingerprint(a) == dio.drawing_fingerprint(b)
    assert "leftover" not in b.attributes
    # Writing the same strokes again into the same drawing changes nothing.
    fa = dio.drawing_fingerprint(a)
    dio.write_drawing(a, strokes)
    assert dio.drawing_fingerprint(a) == fa
    # Same stroke sizes, new values and one attribute fewer (the frame
    # handler's usual case: strokes are kept, values overwritten).
    moved = strokes.with_points((strokes.points + 0.5).astype(np.float32).astype(np.float64))
    moved.point_attrs["radius"] = strokes.point_attrs["radius"] * 2
    del moved.point_attrs["opacity"]
    dio.write_drawing(a, moved)
    assert dio.read_drawing(a).equals(moved)
    c = new_drawing(gp_object, "C")
    dio.write_drawing(c, moved)
    assert dio.drawing_fingerprint(a) == dio.drawing_fingerprint(c)


def test_a_write_record_sends_only_changed_values_and_matches_a_full_write(gp_object):
    base = dio.read_drawing(fill_drawing(new_drawing(gp_object), LENGTHS, seed=3))
    rec = dio.WriteRecord()
    live, ref = new_drawing(gp_object, "Live"), new_drawing(gp_object, "Ref")

    def step(strokes, plane="FRONT", expect=True):
        assert dio.write_drawing(live, strokes, plane, record=rec) is expect
        dio.write_drawing(ref, strokes, plane)
        assert dio.drawing_fingerprint(live) == dio.drawing_fingerprint(ref)

    def moved(dx, radius=1.0):
        s = base.with_points((base.points + dx).astype(np.float32).astype(np.float64))
        s.point_attrs["radius"] = base.point_attrs["radius"] * radius
        return s

    step(base)                                   # full write, record filled
    assert rec.valid
    step(moved(0.1, 2.0))                        # positions and radii only
    step(moved(0.1, 2.0), expect=False)          # the drawing already holds them
    step(moved(0.2, 2.0))                        # positions only
    other = moved(0.2, 2.0)
    other.stroke_attrs["material_index"] = other.stroke_attrs["material_index"] + 1
    step(other)                                  # one static attribute changed
    step(moved(0.2, 2.0).subset([0, 2, 3]))      # new stroke layout: full write
    sub = moved(0.2, 2.0).subset([0, 2, 3])
    step(sub.with_point_attr("w", np.ones(sub.n_points, np.float32)))   # a new attribute
    step(base, "TOP")                            # another plane: full write
    step(base, "TOP", expect=False)
    # changed behind the record's back with the counts kept: seen by the counts it
    # checks (an attribute added), not by values (those need clear())
    live.attributes.new("extra", "FLOAT", "POINT")
    step(moved(0.3), "TOP")
    assert "extra" not in live.attributes
    radius = live.attributes["radius"]
    radius.data.foreach_set("value", np.zeros(len(radius.data), np.float32))
    assert dio.write_drawing(live, moved(0.3), "TOP", record=rec) is False   # not seen
    rec.clear()
    step(moved(0.3), "TOP")                      # a cleared record writes everything
    # another drawing: never written through a record of this one
    dio.write_drawing(ref, moved(0.4), "TOP", record=rec)
    assert dio.read_drawing(ref, "TOP").equals(moved(0.4))
    assert dio.read_drawing(live, "TOP").equals(moved(0.3))
    # bad input through a matching record still changes nothing
    dio.write_drawing(live, moved(0.5), "TOP", record=rec)
    before = dio.drawing_fingerprint(live)
    short = moved(0.6)
    short.point_attrs["radius"] = short.point_attrs["radius"][:-1]
    with pytest.raises(StrokeError, match="radius"):
        dio.write_drawing(live, short, "TOP", record=rec)
    assert dio.drawing_fingerprint(live) == before


def test_a_record_follows_a_copied_frame_and_its_checksum_needs_no_read_back(gp_object, monkeypatch):
    """The bake's writes: each frame a copy of the previous one (``frames.copy``),
    written through the record that wrote the previous (only changed values are
    sent); the drawings equal full writes and the checksum from the record's
    buffers equals the one read back (a BYTE_COLOR attribute and an internal one read back)."""
    base = dio.read_drawing(fill_drawing(new_drawing(gp_object), LENGTHS, seed=3))
    base.point_attrs["tint"] = np.arange(4 * base.n_points, dtype=np.uint8).reshape(-1, 4)
    layer = gp_object.data.layers.new("Baked")
    rec = dio.WriteRecord()
    sent = []
    real_set = dio._set
    monkeypatch.setattr(dio, "_set", lambda attribute, *args: sent.append(attribute.name) or real_set(attribute, *args))
    sub = base.subset([0, 2])
    steps = [base, base.with_points(base.points + 0.25), sub, sub.with_points(sub.points - 1.0), sub]
    for f, strokes in enumerate(steps, start=1):
        if f == 1:
            drawing = layer.frames.new(f).drawing
        else:
            layer.frames.copy(f - 1, f)
            drawing = gl.frame_at(layer, f).drawing
            rec.follow_copy(drawing)
        if f == 5:
            drawing.attributes.new(".is_fill_guide", "BOOLEAN", "CURVE")   # a full write then
        sent.clear()
        dio.write_drawing(drawing, strokes, record=rec)
        if f in (2, 4):
            assert sent == []           # positions only (not through _set): the rest stays shared
        ref = new_drawing(gp_object, "Ref", f)
        dio.write_drawing(ref, strokes)
        assert dio.read_drawing(drawing).equals(dio.read_drawing(ref))
        if f < 5:
            assert dio.drawing_fingerprint(drawing) == dio.drawing_fingerprint(ref)
        assert dio.drawing_checksum(drawing, rec) == dio.drawing_checksum(drawing)
    assert ".is_fill_guide" in drawing.attributes
    # a record of another drawing, or a cleared one, reads the drawing back
    assert dio.drawing_checksum(ref, rec) == dio.drawing_checksum(ref)
    rec.clear()
    assert dio.drawing_checksum(drawing, rec) == dio.drawing_checksum(drawing)


def test_empty_drawing_and_clearing(gp_object):
    empty = new_drawing(gp_object)
    s = dio.read_drawing(empty)
    assert (s.n_strokes, s.n_points) == (0, 0)
    assert np.array_equal(s.offsets, [0])
    d = fill_drawing(new_drawing(gp_object, "Full"), LENGTHS)
    dio.write_drawing(d, Strokes.empty())
    assert d.attributes.domain_size("CURVE") == 0 and d.attributes.domain_size("POINT") == 0
    assert dio.read_drawing(d).n_strokes == 0
    assert {a.name for a in d.attributes} <= {"position", "curve_type"}


def test_one_point_strokes_survive_and_empty_strokes_are_dropped(gp_object):
    strokes = Strokes([[0, 0], [1, 2], [3, 4], [5, 6]], [0, 1, 1, 3, 3, 4],
                      point_attrs={"radius": np.array([0.1, 0.2, 0.3, 0.4])},
                      stroke_attrs={"material_index": np.array([0, 1, 2, 3, 4])})
    d = new_drawing(gp_object)
    dio.write_drawing(d, strokes)
    back = dio.read_drawing(d)
    assert np.array_equal(back.lengths, [1, 2, 1])
    assert np.array_equal(back.points, strokes.points)
    assert np.array_equal(back.stroke_attrs["material_index"], [0, 2, 4])
    assert np.array_equal(back.point_attrs["radius"], np.float32([0.1, 0.2, 0.3, 0.4]))
    assert np.array_equal(back.point_attrs[dio.DEPTH], np.zeros(4))  # depth defaults to 0


def test_fingerprint_sees_one_radius(gp_object):
    d = fill_drawing(new_drawing(gp_object), LENGTHS)
    before = dio.drawing_fingerprint(d)
    r = d.attributes["radius"]
    r.data[7].value = r.data[7].value * 2
    assert dio.drawing_fingerprint(d) != before
    r.data[7].value = r.data[7].value / 2
    assert dio.drawing_fingerprint(d) == before


def test_engine_dtypes_are_written_as_grease_pencil_types(gp_object):
    # What the engine hands back after arithmetic: float64, int64, ...
    strokes = Strokes(np.zeros((3, 2)), [0, 2, 3],
                      point_attrs={"radius": np.array([0.5, 0.25, 0.125]),
                                   "vertex_color": np.ones((3, 4)),
                                   "weight2": np.zeros((3, 2))},
                      stroke_attrs={"material_index": np.array([1, 2], np.int64),
                                    "start_cap": np.array([1, 0], np.int64),
                                    "cyclic": np.array([1, 0], np.int64),
                                    "tag": np.array([7, 8], np.int8)})
    d = new_drawing(gp_object)
    dio.write_drawing(d, strokes)
    kinds = {a.name: (a.domain, a.data_type) for a in d.attributes}
    assert kinds["radius"] == ("POINT", "FLOAT")
    assert kinds["vertex_color"] == ("POINT", "FLOAT_COLOR")
    assert kinds["weight2"] == ("POINT", "FLOAT2")
    assert kinds["material_index"] == ("CURVE", "INT")
    assert kinds["start_cap"] == ("CURVE", "INT8")  # Grease Pencil's own type, not INT
    assert kinds["cyclic"] == ("CURVE", "BOOLEAN")
    assert kinds["tag"] == ("CURVE", "INT8")
    back = dio.read_drawing(d)
    assert np.array_equal(back.point_attrs["radius"], strokes.point_attrs["radius"])
    assert np.array_equal(back.stroke_attrs["cyclic"], [True, False])


def test_data_types_recreate_ambiguous_types_exactly(gp_object):
    src = new_drawing(gp_object)
    src.add_strokes([4, 2])
    rng = np.random.default_rng(1)
    src.attributes.new("q", "QUATERNION", "POINT").data.foreach_set(
        "value", rng.normal(size=24).astype(np.float32))
    src.attributes.new("tint", "BYTE_COLOR", "CURVE").data.foreach_set(
        "color_srgb", (np.arange(8) * 31 / 255).astype(np.float32))
    src.attributes.new("m", "FLOAT4X4", "CURVE").data.foreach_set(
        "value", rng.normal(size=32).astype(np.float32))
    src.attributes.new("ij", "INT16_2D", "POINT").data.foreach_set(
        "value", rng.integers(-3000, 3000, 12).astype(np.int16))
    strokes = dio.read_drawing(src)
    assert strokes.stroke_attrs["tint"].dtype == np.uint8
    assert np.array_equal(strokes.stroke_attrs["tint"].ravel(), np.arange(8) * 31)
    assert strokes.stroke_attrs["m"].shape == (2, 4, 4)

    guessed = new_drawing(gp_object, "Guess")
    dio.write_drawing(guessed, strokes)
    assert guessed.attributes["q"].data_type == "FLOAT_COLOR"  # (N, 4) float alone is a colour

    exact = new_drawing(gp_object, "Exact")
    dio.write_drawing(exact, strokes, data_types=dio.attribute_types(src))
    assert dio.drawing_fingerprint(exact) == dio.drawing_fingerprint(src)
    # An existing attribute of the right shape keeps its type on rewrite.
    dio.write_drawing(exact, strokes)
    assert exact.attributes["q"].data_type == "QUATERNION"
    assert dio.drawing_fingerprint(exact) == dio.drawing_fingerprint(src)


def test_bad_input_leaves_the_drawing_untouched(gp_object):
    d = fill_drawing(new_drawing(gp_object), LENGTHS)
    before = dio.drawing_fingerprint(d)
    good = dio.read_drawing(d)
    short = Strokes(good.points, good.offsets, dict(good.point_attrs), dict(good.stroke_attrs), validate=False)
    short.point_attrs["radius"] = short.point_attrs["radius"][:-1]
    with pytest.raises(StrokeError, match="radius"):
        dio.write_drawing(d, short)
    odd = good.with_point_attr("phase", np.zeros(good.n_points, np.complex64))
    with pytest.raises(dio.DrawingError, match="phase"):
        dio.write_drawing(d, odd)
    with pytest.raises(dio.DrawingError, match="plane"):
        dio.write_drawing(d, good, plane="DIAGONAL")
    with pytest.raises(dio.DrawingError, match="both"):
        dio.write_drawing(d, Strokes(good.points, good.offsets, good.point_attrs,
                                     {**good.stroke_attrs, "radius": np.zeros(good.n_strokes)}))
    assert dio.drawing_fingerprint(d) == before


@pytest.mark.parametrize("plane", sorted(dio.PLANES))
@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_positions_are_refused_on_every_axis(gp_object, plane, axis, value):
    # the out-of-plane axis (depth) too: it never reaches the 2D points' check
    d = fill_drawing(new_drawing(gp_object), LENGTHS)
    pos = raw_positions(d).copy()
    pos[[4, 9], axis] = value                 # point 4 of stroke 0, point 3 of stroke 2
    d.attributes["position"].data.foreach_set("vector", pos.reshape(-1))
    with pytest.raises(dio.DrawingError, match=r"2 of 28 point\(s\) have a NaN or infinite "
                                               r"coordinate \(the first: point 4 of stroke 0"):
        dio.read_drawing(d, plane)
    loose = dio.read_drawing(d, plane, validate=False)    # read as it is when asked
    u, v, depth_axis = dio.PLANES[plane]
    got = loose.point_attrs[dio.DEPTH] if axis == depth_axis else loose.points[:, (u, v).index(axis)]
    assert np.isnan(got[4]) if np.isnan(value) else got[4] == value


def test_linked_and_evaluated_drawings_are_refused(gp_object, tmp_path):
    src = fill_drawing(new_drawing(gp_object), LENGTHS)
    strokes = dio.read_drawing(src)
    evaluated = gp_object.evaluated_get(bpy.context.evaluated_depsgraph_get())
    with pytest.raises(dio.DrawingError, match="evaluated"):
        dio.write_drawing(gl.drawing_at(evaluated.data.layers["Lines"], 1), strokes)

    path = str(tmp_path / "library.blend")
    bpy.data.libraries.write(path, {gp_object.data})
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with bpy.data.libraries.load(path, link=True) as (_, linked):
        linked.grease_pencils = ["GP"]
    data = bpy.data.grease_pencils["GP"]
    drawing = gl.drawing_at(data.layers["Lines"], 1)
    before = dio.drawing_fingerprint(drawing)
    assert dio.read_drawing(drawing).equals(strokes)  # reading linked data is fine
    with pytest.raises(dio.DrawingError, match="library"):
        dio.write_drawing(drawing, Strokes.empty())
    with pytest.raises(dio.DrawingError, match="library"):
        gl.ensure_drawing(data.layers["Lines"], 7)
    with pytest.raises(dio.DrawingError, match="library"):
        gl.ensure_layer_above(data, data.layers["Lines"], "Out")
    assert dio.drawing_fingerprint(drawing) == before
    assert len(data.layers) == 1 and len(data.layers["Lines"].frames) == 1


def test_non_poly_strokes_are_read_as_polylines_and_written_poly(gp_object):
    d = fill_drawing(new_drawing(gp_object), [4, 3])
    d.set_types(type='BEZIER', indices=[0])
    for name in ("handle_left", "handle_right"):
        d.attributes.new(name, "FLOAT_VECTOR", "POINT")
    assert d.attributes["curve_type"].data[0].value == 2  # BEZIER
    strokes = dio.read_drawing(d)
    assert not set(strokes.point_attrs) & dio.CURVE_SHAPE_ATTRIBUTES
    out = new_drawing(gp_object, "Out")
    dio.write_drawing(out, strokes)
    types = np.empty(2, np.int8)
    out.attributes["curve_type"].data.foreach_get("value", types)
    assert np.array_equal(types, [1, 1])  # POLY
    dio.write_drawing(d, strokes)  # rewriting in place drops the Bézier data
    assert "handle_left" not in d.attributes


def test_internal_attributes_are_not_read_and_reset_on_write(gp_object):
    d = fill_drawing(new_drawing(gp_object), [3, 2])
    d.attributes.new(".selection", "BOOLEAN", "CURVE").data.foreach_set("value", np.ones(2, bool))
    strokes = dio.read_drawing(d)
    assert ".selection" not in strokes.stroke_attrs
    dio.write_drawing(d, strokes)
    sel = np.empty(2, bool)
    d.attributes[".selection"].data.foreach_get("value", sel)
    assert not sel.any()


def test_frame_change_pre_handler_writes_what_the_depsgraph_shows(gp_object):
    # The pattern for the live preview: write in frame_change_pre, re-fetching
    # layer and drawing by name/frame every call (no cached bpy references).
    layer = gp_object.data.layers.new("Out")
    gl.ensure_drawing(layer, 0)
    scene = bpy.context.scene

    def handler(scene, depsgraph=None):
        out = gp_object.data.layers["Out"]
        n = scene.frame_current
        s = Strokes.from_polylines([np.stack([np.arange(n, dtype=float), np.zeros(n)], 1)])
        dio.write_drawing(gl.drawing_at(out, scene.frame_current), s)

    bpy.app.handlers.frame_change_pre.append(handler)
    try:
        for frame in (3, 7, 2):
            scene.frame_set(frame)
            evaluated = gp_object.evaluated_get(bpy.context.evaluated_depsgraph_get())
            drawing = gl.drawing_at(evaluated.data.layers["Out"], frame)
            assert drawing.attributes.domain_size("POINT") == frame
    finally:
        bpy.app.handlers.frame_change_pre.remove(handler)


# -- layers and keyframes ---------------------------------------------------------

def layer_order(data):
    return [layer.name for layer in data.layers]


def test_output_layer_sits_directly_above_its_source(gp_object):
    data = gp_object.data
    for name in ("Bottom", "Lines", "Top"):
        data.layers.new(name)
    group = data.layer_groups.new("Group")
    data.layers.new("Grouped", layer_group=group)
    lines = data.layers["Lines"]
    out, missing = gl.ensure_output_layer(gp_object, lines)
    assert missing == set()
    assert out.name == "Lines (inbetweens)"
    assert layer_order(data)[:4] == ["Bottom", "Lines", "Lines (inbetweens)", "Top"]
    assert out.prev_node == lines and gl.is_directly_above(out, lines)

    # Moved away by the user: put back; found by name, not duplicated.
    data.layers.move_top(out)
    again, _ = gl.ensure_output_layer(gp_object, lines)
    assert again == out and out.prev_node == lines
    assert len(data.layers) == 5

    # A source inside a group gets its output in the same group.
    grouped = data.layers["Grouped"]
    gout, _ = gl.ensure_output_layer(gp_object, grouped)
    assert gout.parent_group == group and gout.prev_node == grouped
    # And a layer can be moved out to the root stack above another.
    gl.move_layer_above(data, gout, data.layers["Bottom"])
    assert gout.parent_group is None and gout.prev_node == data.layers["Bottom"]

    data.layer_groups.new("Taken")
    with pytest.raises(gl.LayerError, match="group"):
        gl.ensure_layer_above(data, lines, "Taken")


def test_output_layer_copies_display_settings(gp_object):
    data = gp_object.data
    mask = data.layers.new("Mask")
    src = data.layers.new("Lines")
    src.blend_mode = 'MULTIPLY'
    src.opacity = 0.25
    src.tint_color = (1.0, 0.5, 0.0)
    src.tint_factor = 0.75
    src.use_lights = False
    src.radius_offset = 0.01
    src.pass_index = 4
    src.translation = (1.0, 2.0, 3.0)
    src.rotation = (0.1, 0.2, 0.3)
    src.scale = (2.0, 2.0, 1.0)
    src.use_masks = True
    assert compat.add_layer_mask(data, src, mask, gp_object) is not None
    src.mask_layers[0].invert = True
    out, missing = gl.ensure_output_layer(gp_object, src)
    assert missing == set()
    for name in gl.DISPLAY_SETTINGS:
        assert gl._value(getattr(out, name)) == gl._value(getattr(src, name)), name
    assert [(m.name, m.invert, m.hide) for m in out.mask_layers] == [("Mask", True, False)]
    assert gl._matrix(out.matrix_local) == gl._matrix(src.matrix_local)

    # Later edits of the source are synced; an up-to-date layer is not touched.
    src.opacity = 0.5
    src.mask_layers[0].invert = False
    assert gl.copy_layer_settings(src, out, gp_object) == set()
    assert out.opacity == 0.5 and not out.mask_layers[0].invert


@pytest.mark.skipif(compat.HAS_MASK_API, reason="masks are editable through RNA here")
def test_masks_without_the_object_are_reported_on_blender_5_0(gp_object):
    data = gp_object.data
    mask, src, out = data.layers.new("Mask"), data.layers.new("Lines"), data.layers.new("Out")
    assert compat.add_layer_mask(data, src, mask) is None  # operators need the object
    assert compat.add_layer_mask(data, src, mask, gp_object) is not None
    assert gl.copy_layer_settings(src, out) == {"mask_layers"}
    assert len(out.mask_layers) == 0
    assert gl.copy_layer_settings(src, out, gp_object) == set()
    assert [m.name for m in out.mask_layers] == ["Mask"]


def test_output_layer_of_a_parented_source_keeps_its_parent_inverse(gp_object):
    data = gp_object.data
    parent = bpy.data.objects.new("Parent", None)
    bpy.context.scene.collection.objects.link(parent)
    parent.location = (1.0, 2.0, 3.0)
    bpy.context.view_layer.update()
    src = data.layers.new("Lines")
    src.parent = parent
    gl.ensure_drawing(src, 1)
    gl.ensure_drawing(src, 5, "BREAKDOWN")
    parent.location = (5.0, -4.0, 0.5)  # the parent moved since the source was parented
    bpy.context.view_layer.update()

    # Plain parenting would recompute the inverse from the moved parent...
    plain = data.layers.new("Plain")
    assert "matrix_parent_inverse" in gl.copy_layer_settings(src, plain, gp_object)
    # ... the output layer copies it exactly, and has no frames of its own.
    out, missing = gl.ensure_output_layer(gp_object, src)
    assert missing == set()
    assert out.parent == parent
    assert gl._matrix(out.matrix_parent_inverse) == gl._matrix(src.matrix_parent_inverse)
    assert out.prev_node == src and len(out.frames) == 0
    assert data.layers.active != out


def test_keyframes_types_and_exact_frame_drawings(gp_object):
    layer = gp_object.data.layers.new("Lines")
    d1 = gl.ensure_drawing(layer, 1)
    gl.ensure_drawing(layer, 9, "BREAKDOWN")
    gl.ensure_drawing(layer, 5, "GENERATED")
    assert gl.keyframes(layer) == [gl.Keyframe(1, "KEYFRAME", False), gl.Keyframe(5, "GENERATED", False),
                                   gl.Keyframe(9, "BREAKDOWN", False)]
    assert gl.ensure_drawing(layer, 1) == d1  # existing key: same drawing, no new frame
    assert gl.frame_at(layer, 3) is None and gl.drawing_at(layer, 3) == d1
    assert gl.drawing_at(layer, 0) is None
    assert gl.set_keyframe_type(layer, 9, "KEYFRAME") and not gl.set_keyframe_type(layer, 4, "KEYFRAME")
    assert [k.keyframe_type for k in gl.keyframes(layer)] == ["KEYFRAME", "GENERATED", "KEYFRAME"]
    assert set(gl.KEYFRAME_TYPES) == {
        e.identifier for e in bpy.types.GreasePencilFrame.bl_rna.properties["keyframe_type"].enum_items}


def test_hold_end_markers_are_reported_and_refused(gp_object):
    layer = gp_object.data.layers.new("Lines")
    gl.ensure_drawing(layer, 1)
    bpy.context.scene.frame_set(10)
    gp_object.data.layers.active = layer
    with bpy.context.temp_override(object=gp_object, active_object=gp_object):
        bpy.ops.grease_pencil.insert_blank_frame(all_layers=False, duration=3)
    ends = [k.frame_number for k in gl.keyframes(layer, include_ends=True) if k.is_end]
    assert [k.frame_number for k in gl.keyframes(layer)] == [1, 10]
    if not ends:
        pytest.skip(f"Blender {bpy.app.version_string} made no hold-end marker")
    assert gl.drawing_at(layer, ends[0]) is None
    with pytest.raises(gl.LayerError, match="blank keyframe"):
        gl.ensure_drawing(layer, ends[0], "GENERATED")
    assert len(gl.keyframes(layer, include_ends=True)) == 3



def test_a_bakes_held_frame_check_is_exact_equality():
    from transient_embeddings.grease_pencil import output
    rng = np.random.default_rng(8)
    s = Strokes.from_polylines([rng.normal(size=(int(rng.integers(1, 400)), 2)) for _ in range(30)])
    moved = s.points.copy()
    moved[7] += 1e-12                              # off the strided sample: the full comparison tells
    for other, same in ((s, True), (s.with_points(s.points.copy()), True), (s.with_points(moved), False),
                        (s.with_points(s.points + 1.0), False), (s.subset(np.arange(29)), False),
                        (Strokes(s.points, s.offsets, {**s.point_attrs, "radius": s.point_attrs["radius"] * 2}),
                         False)):
        assert output._same_strokes(s, other) is same == s.equals(other)
