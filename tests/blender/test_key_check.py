# SPDX-License-Identifier: GPL-3.0-or-later
"""The live key check is exact at every key of a long layer (issue 27, long timelines).

``sync.changed_key_drawings`` compares each key drawing's offsets, positions
and radii, as bytes, with the shape last seen equal; these tests change one
key drawing far from the current frame in each way a script or multi-frame
edit can — one coordinate by one float32 step, one radius, the stroke split
alone (same points), the drawing replaced by an identical one — and check
that the very next check reports that key and no other; that an edit which
replaces one embedding reads no other key drawing whole again; and that the
key hashes an edit stores, the source keys and the key-type changes are the
ones the plain definitions give. Headless, bpy 5.0.1 and 5.3.0.
"""

import zlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import scenes  # noqa: E402
from transient_embeddings.core import key_sync  # noqa: E402
from transient_embeddings.core.strokes import Strokes  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import live_keys, ownership, session, state, sync  # noqa: E402

LAYER = "Lines"
KEYS = (1, 5, 9, 13, 17, 21)

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def _scene():
    """A layer of six keys (a rough ball moving right), animated; the scene at frame 3."""
    import drawings  # tools/
    obj = scenes.new_gp_object()
    scenes.add_key_layer(obj, LAYER, {f: drawings.rough_ball((0.2 * i, 0.05 * i), 0.5, squash=1 - 0.03 * i, seed=i)
                                      for i, f in enumerate(KEYS)})
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    bpy.context.scene.frame_set(3)
    return obj


def _check(obj):
    """[frames] the live check reports as changed (the records it leaves in place)."""
    data = obj.data
    key, entry = ownership.find_entry(data, LAYER)
    model = session.get_model(obj, LAYER)
    return [f for f, _ in sync.changed_key_drawings(data, key, entry, data.layers[LAYER], model, "FRONT")]


def _drawing(obj, frame):
    return obj.data.layers[LAYER].get_frame_at(frame).drawing


def _nudged(strokes, point=0, axis=0):
    """One coordinate of one point moved by one float32 step."""
    pts = np.array(strokes.points, np.float64)
    v = np.float32(pts[point, axis])
    pts[point, axis] = float(np.nextafter(v, np.float32(np.inf), dtype=np.float32))
    return strokes.with_points(pts)


def _edit_radius(obj, frame):
    data = _drawing(obj, frame).attributes["radius"].data
    r = np.empty(len(data), np.float32)
    data.foreach_get("value", r)
    r[len(r) // 2] *= 1.5
    data.foreach_set("value", r)


def _split_first_stroke(obj, frame):
    """The same points, one more stroke: the first stroke cut in two."""
    s = dio.read_drawing(_drawing(obj, frame))
    o = s.offsets
    cut = (o[0] + o[1]) // 2
    polylines = [s.points[o[0]:cut], s.points[cut:o[1]]] + [s.points[a:b] for a, b in zip(o[1:-1], o[2:])]
    before = dio.shape_arrays(_drawing(obj, frame))
    dio.write_drawing(_drawing(obj, frame), Strokes.from_polylines(polylines, radius=s.point_attrs["radius"]))
    after = dio.shape_arrays(_drawing(obj, frame))
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])   # offsets alone
    assert len(after[2]) == len(before[2]) + 1


@pytest.mark.parametrize("how", ["position", "radius", "split"])
def test_one_changed_key_drawing_far_from_the_frame_is_found(how):
    obj = _scene()
    assert _check(obj) == [] and _check(obj) == []       # records taken, then the fast path
    far = KEYS[-2]
    if how == "position":
        dio.write_drawing(_drawing(obj, far), _nudged(dio.read_drawing(_drawing(obj, far)), point=3, axis=1))
    elif how == "radius":
        _edit_radius(obj, far)
    else:
        _split_first_stroke(obj, far)
    assert _check(obj) == [far]
    assert _check(obj) == [far]                          # a changed drawing is not recorded as held


def test_the_model_follows_a_change_at_any_key():
    obj = _scene()
    bpy.context.view_layer.update()
    live_keys.follow_key_drawings(obj)
    far = KEYS[-1]
    before = session.get_model(obj, LAYER)
    moved = dio.read_drawing(_drawing(obj, far))
    moved = moved.with_points(moved.points + np.where(moved.stroke_index[:, None] == 0, 0.02, 0.0))
    dio.write_drawing(_drawing(obj, far), moved)
    assert live_keys.follow_key_drawings(obj) == 1
    after = session.get_model(obj, LAYER)
    assert after is not before and _check(obj) == []


def test_a_replaced_drawing_is_read_again(monkeypatch):
    """Another drawing with the very same shape at a key (a script's remove + new):
    not taken for the one recorded, read whole once; the others are not."""
    obj = _scene()
    _check(obj)
    layer = obj.data.layers[LAYER]
    old = _drawing(obj, 9).as_pointer()
    dio.write_drawing(layer.frames.new(100).drawing, dio.read_drawing(_drawing(obj, 9)))
    layer.frames.remove(9)
    layer.frames.move(100, 9)
    assert _drawing(obj, 9).as_pointer() != old
    reads = []
    real = dio.read_drawing
    monkeypatch.setattr(dio, "read_drawing", lambda d, *a, **k: reads.append(d.as_pointer()) or real(d, *a, **k))
    assert _check(obj) == []
    assert reads == [_drawing(obj, 9).as_pointer()]
    reads.clear()
    assert _check(obj) == [] and reads == []


def test_an_edit_of_one_embedding_reads_no_other_key_drawing(monkeypatch):
    """After Set Spacing on one interval the model has a new embeddings tuple; the
    Strokes shown at the other keys are the same objects, so their records stand."""
    obj = _scene()
    _check(obj)
    bpy.context.scene.frame_set(11)
    assert bpy.ops.transient.set_spacing(preset="EASE_IN") == {'FINISHED'}
    reads = []
    real = dio.read_drawing
    monkeypatch.setattr(dio, "read_drawing", lambda d, *a, **k: reads.append(d) or real(d, *a, **k))
    assert _check(obj) == []
    assert len(reads) <= 2, len(reads)       # at most the keys of the edited interval


def _plain_hash(drawing):
    positions, _, offsets = dio.shape_arrays(drawing)
    h = zlib.adler32(np.ascontiguousarray(offsets).tobytes(), zlib.adler32(np.ascontiguousarray(positions).tobytes()))
    return h - (1 << 32) if h >= 1 << 31 else h


def test_key_hashes_are_the_checksums_of_the_drawings():
    obj = _scene()
    layer = obj.data.layers[LAYER]
    model = session.get_model(obj, LAYER)
    state.forget_held_drawings()
    fresh = sync.synced_fields(layer, model)
    _check(obj)                                            # records: hashes from them
    dio.write_drawing(_drawing(obj, 13), _nudged(dio.read_drawing(_drawing(obj, 13))))
    expected = [x for f in KEYS for x in (f, _plain_hash(_drawing(obj, f)))]
    assert sync.synced_fields(layer, model)[sync.FIELD] == expected
    assert fresh[sync.FIELD][:6] == expected[:6] and fresh[sync.FIELD][7] != expected[7]
    empty = layer.frames.new(40).drawing
    assert sync.key_hash(empty) == _plain_hash(empty)


def test_source_keys_read_in_bulk_are_the_frames():
    obj = _scene()
    layer = obj.data.layers[LAYER]
    layer.frames[1].keyframe_type = "BREAKDOWN"
    layer.frames[2].keyframe_type = "EXTREME"
    layer.frames.new(30).keyframe_type = "GENERATED"
    plain = [(f.frame_number, f.drawing.as_pointer(), f.keyframe_type) for f in layer.frames
             if f.keyframe_type != "GENERATED" and f.drawing is not None]
    assert sync.source_keys(layer) == plain
    assert [(f, d.as_pointer(), t) for f, d, t in sync.source_drawings(layer)] == plain
    assert sync.key_types(layer) == [(f, None, t) for f, _, t in plain]


def test_key_type_changes_follow_the_types_and_the_model():
    obj = _scene()
    model = session.get_model(obj, LAYER)
    keys = sync.key_types(obj.data.layers[LAYER])
    assert key_sync.key_type_changes(model, keys) == []
    typed = [keys[0], (keys[1][0], None, "BREAKDOWN")] + keys[2:]
    assert key_sync.key_type_changes(model, typed) == [(5, "BREAKDOWN")]
    assert key_sync.key_type_changes(model, typed) == [(5, "BREAKDOWN")]     # memo
    assert key_sync.key_type_changes(model, keys) == []
    split = model.copy()
    split.split_interval(3)                                                 # breakdowns at 3
    at3 = [keys[0], (3, None, "KEYFRAME")] + keys[1:]
    assert key_sync.key_type_changes(split, at3) == [(3, "KEY")]            # another embeddings tuple
    assert key_sync.key_type_changes(split, [keys[0], (3, None, "BREAKDOWN")] + keys[1:]) == []
    assert key_sync.key_type_changes(model, typed) == [(5, "BREAKDOWN")]


def _evaluated(obj):
    """The data-block's copy in the depsgraph, as just evaluated (what the handler has)."""
    return bpy.context.evaluated_depsgraph_get().id_eval_get(obj.data)


def test_the_evaluated_copy_is_read_as_the_original():
    """Given the handler's depsgraph, the check reads its copy of the key drawings
    (modifiers not applied: an Offset modifier changes nothing there) and finds a
    change at any key as reading the originals does."""
    obj = _scene()
    mod = obj.modifiers.new("offset", "GREASE_PENCIL_OFFSET")
    mod.location = (0.5, 0.0, 0.0)
    bpy.context.scene.frame_set(KEYS[2])
    data = obj.data
    key, entry = ownership.find_entry(data, LAYER)

    def check(model, evaluated=None):
        return [f for f, _ in sync.changed_key_drawings(data, key, entry, data.layers[LAYER], model, "FRONT",
                                                        evaluated=evaluated)]
    model = session.get_model(obj, LAYER)
    assert check(model, _evaluated(obj)) == [] and check(model, _evaluated(obj)) == []
    for far in (KEYS[-1], KEYS[2]):          # another key, and the current frame's (modified) one
        model = session.get_model(obj, LAYER)
        dio.write_drawing(_drawing(obj, far), _nudged(dio.read_drawing(_drawing(obj, far)), point=1))
        assert check(model) == [far]         # the originals
        data.update_tag()
        evaluated = _evaluated(obj)          # (its update makes the model follow: a new model)
        assert session.get_model(obj, LAYER) is not model
        assert check(model, evaluated) == [far]
        assert check(session.get_model(obj, LAYER), evaluated) == []


def test_follow_with_the_depsgraph_feeds_the_model(monkeypatch):
    """``live_keys.follow(obj, depsgraph)`` as the handler would call it (the handler
    itself held off, so the update is this test's to follow)."""
    from transient_embeddings.grease_pencil import handlers
    obj = _scene()
    bpy.context.evaluated_depsgraph_get()
    monkeypatch.setattr(handlers, "_busy", True)          # the handler returns at once
    far = KEYS[-1]
    before = session.get_model(obj, LAYER)
    moved = dio.read_drawing(_drawing(obj, far))
    moved = moved.with_points(moved.points + np.where(moved.stroke_index[:, None] == 0, 0.02, 0.0))
    dio.write_drawing(_drawing(obj, far), moved)
    obj.data.update_tag()
    dg = bpy.context.evaluated_depsgraph_get()
    assert session.get_model(obj, LAYER) is before       # nobody followed yet
    live_keys.follow(obj, dg)
    assert session.get_model(obj, LAYER) is not before and _check(obj) == []


def test_keys_read_by_animate_are_recorded_as_held(monkeypatch):
    """What Animate read whole (``sync.note_keys_read``) is not read whole again by
    the next check; a frame whose strokes the model does not hold is not recorded."""
    obj = _scene()
    data = obj.data
    key, _ = ownership.find_entry(data, LAYER)
    layer = data.layers[LAYER]
    model = session.get_model(obj, LAYER)
    state.forget_held_drawings()
    read = sync.read_keys(layer, KEYS, "FRONT", LAYER)
    read[KEYS[1]] = read[KEYS[2]]                       # not what the model holds at KEYS[1]
    assert sync.note_keys_read(data, key, layer, model, read) == [f for f in KEYS if f != KEYS[1]]
    reads = []
    real = dio.read_drawing
    monkeypatch.setattr(dio, "read_drawing", lambda d, *a, **k: reads.append(d.as_pointer()) or real(d, *a, **k))
    assert _check(obj) == []
    assert reads == [_drawing(obj, KEYS[1]).as_pointer()]


def test_key_hashes_of_unchanged_drawings_read_none():
    """``synced_fields(..., unchanged=True)``: the live check's records give the hashes
    (the same as reading them); a drawing without a record is still read."""
    obj = _scene()
    layer = obj.data.layers[LAYER]
    model = session.get_model(obj, LAYER)
    _check(obj)
    exact = sync.synced_fields(layer, model)
    assert sync.synced_fields(layer, model, unchanged=True) == exact
    state.forget_held_drawings()
    assert sync.synced_fields(layer, model, unchanged=True) == exact
