# SPDX-License-Identifier: GPL-3.0-or-later
"""Ctrl+J (``object.join``) with animated Grease Pencil objects (issue 18).

Blender's join writes out of bounds for ``LAYER``-domain attributes
(docs/blender_join_bug.md); the extension carries none (the layer identity
is a tag in ``parent_bone``, :mod:`..grease_pencil.layers`). The joined
object's own animations keep animating; the layers that came from the
other object, whose stored property the join drops, are given back as
Remove Animation would (opacity and render setting restored, output layer
removed) and can be animated again. Each case runs in its own Python (a
join that goes wrong aborts Blender), three times, then changes frames,
saves and reloads.
"""

import json
import os
import subprocess
import sys

import pytest

bpy = pytest.importorskip("bpy")

TESTS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCRIPT = r'''
import json, sys
sys.path.insert(0, {tests!r})
import conftest  # noqa: F401  (loads the checkout as transient_embeddings)
import bpy, numpy as np
import drawings
import transient_embeddings as package
from transient_embeddings.grease_pencil import drawing_io as dio, layers as gl, ownership, store, state
CASE, PATH = {case!r}, {path!r}
bpy.ops.wm.read_factory_settings(use_empty=True)
package.register()



def new_object(name, animated, x=0.0):
    data = bpy.data.grease_pencils.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    layer = data.layers.new("Lines")
    data.layers.active = layer
    dio.write_drawing(layer.frames.new(1).drawing, drawings.rough_ball((x, 0.0), 0.5, seed=0))
    dio.write_drawing(layer.frames.new(13).drawing, drawings.rough_ball((x + 1.0, 0.3), 0.5, seed=1))
    layer.opacity = 0.8
    if animated:
        bpy.context.scene.frame_set(1)
        assert bpy.ops.transient.animate_layer() == {{'FINISHED'}}
    return obj


def out_points(obj, frame):
    bpy.context.scene.frame_set(frame)
    out = obj.data.layers.get("Lines (inbetweens)")
    return None if out is None else dio.read_drawing(out.frames[0].drawing).points.tolist()


def join(active, other):
    for o in bpy.context.scene.objects:
        o.select_set(o in (active, other))
    bpy.context.view_layer.objects.active = active
    with bpy.context.temp_override(active_object=active, object=active, selected_objects=[active, other],
                                   selected_editable_objects=[active, other]):
        assert bpy.ops.object.join() == {{'FINISHED'}}
    bpy.context.view_layer.update()          # what the next redraw does: the handlers run


def describe(obj):
    data = obj.data
    return {{"layers": {{l.name: {{"tag": gl.layer_id(data, l), "opacity": round(l.opacity, 6),
                                 "render": l.viewlayer_render, "lock": l.lock,
                                 "frames": [(f.frame_number, f.keyframe_type) for f in l.frames]}}
                        for l in data.layers}},
            "attribute": data.attributes.get(gl.LEGACY_LAYER_ID) is not None,
            "animated": [e.get("name") for _, e in store.entries(data)] if store.root(data) is not None else [],
            "released": state.released(data)}}


a = new_object("A", CASE in ("animated_into_plain", "two_animated"), x=0.0)
b = new_object("B", CASE in ("plain_into_animated", "two_animated"), x=3.0)
target, other = (a, b) if CASE == "two_animated" else (b, a)   # "X_into_Y": X joined into Y
before = out_points(target, 7)
join(target, other)
result = {{"joined": describe(target), "before": before, "after": out_points(target, 7)}}
for f in (1, 5, 13, 20, 7):
    bpy.context.scene.frame_set(f)
name = target.name
bpy.ops.wm.save_as_mainfile(filepath=PATH)
bpy.ops.wm.open_mainfile(filepath=PATH)
target = bpy.data.objects[name]
result["reloaded"] = describe(target)
result["reloaded_points"] = out_points(target, 7)
# the layer that came from the other object can be animated again
joined_in = "Lines.001"
target.data.layers.active = target.data.layers[joined_in]
bpy.context.view_layer.objects.active = target
bpy.context.scene.frame_set(1)
result["reanimate"] = sorted(bpy.ops.transient.animate_layer())
result["reanimated"] = describe(target)
print("RESULT " + json.dumps(result))
'''


def run_case(case, tmp_path):
    script = tmp_path / f"join_{case}.py"
    script.write_text(SCRIPT.format(tests=TESTS, case=case, path=str(tmp_path / f"{case}.blend")))
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, f"Blender died (rc {run.returncode}):\n{run.stderr[-3000:]}"
    line = [ln for ln in run.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, run.stdout[-2000:] + run.stderr[-2000:]
    return json.loads(line[0][7:])


def check_given_back(state, name):
    layer = state["layers"][name]
    assert layer["tag"] == 0 and layer["opacity"] == 0.8 and layer["render"] == "", layer


def check_no_attribute_and_no_stray_tags(state, owned):
    assert not state["attribute"]
    tagged = {n for n, l in state["layers"].items() if l["tag"]}
    assert tagged == set(owned), tagged


@pytest.mark.parametrize("run", range(3))
def test_animated_into_plain_gives_the_joined_layers_back(tmp_path, run):
    r = run_case("animated_into_plain", tmp_path)
    for state in (r["joined"], r["reloaded"]):
        assert state["animated"] == []
        assert set(state["layers"]) == {"Lines", "Lines.001"}   # the output layer is gone
        check_given_back(state, "Lines.001")
        check_no_attribute_and_no_stray_tags(state, ())
    assert r["joined"]["released"] == ["Lines.001"]
    assert r["reanimate"] == ["FINISHED"] and r["reanimated"]["animated"] == ["Lines.001"]


@pytest.mark.parametrize("run", range(3))
def test_plain_into_animated_keeps_animating(tmp_path, run):
    r = run_case("plain_into_animated", tmp_path)
    for state in (r["joined"], r["reloaded"]):
        assert state["animated"] == ["Lines"]
        assert ownership_marker(state["layers"]["Lines"]["render"])
        check_no_attribute_and_no_stray_tags(state, ("Lines", "Lines (inbetweens)"))
        assert state["layers"]["Lines.001"]["opacity"] == 0.8
    assert r["before"] and r["after"] == r["before"] and r["reloaded_points"] == r["before"]
    assert r["reanimate"] == ["FINISHED"]
    assert sorted(r["reanimated"]["animated"]) == ["Lines", "Lines.001"]


@pytest.mark.parametrize("run", range(3))
def test_two_animated_objects_the_target_keeps_animating(tmp_path, run):
    r = run_case("two_animated", tmp_path)
    for state in (r["joined"], r["reloaded"]):
        assert state["animated"] == ["Lines"]
        assert "Lines (inbetweens).001" not in state["layers"]      # the other's output is removed
        check_given_back(state, "Lines.001")
        check_no_attribute_and_no_stray_tags(state, ("Lines", "Lines (inbetweens)"))
    assert r["before"] and r["after"] == r["before"] and r["reloaded_points"] == r["before"]
    assert r["reanimate"] == ["FINISHED"]
    assert sorted(r["reanimated"]["animated"]) == ["Lines", "Lines.001"]


def ownership_marker(value):
    from transient_embeddings.grease_pencil import ownership
    return ownership.is_marker(value)
