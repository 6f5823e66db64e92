# SPDX-License-Identifier: GPL-3.0-or-later
"""Scenes the Blender tests build: a Grease Pencil object and key drawings."""

import bpy

from transient_embeddings.grease_pencil import drawing_io


def new_gp_object(name="GP"):
    """A fresh empty file holding one active Grease Pencil object."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    data = bpy.data.grease_pencils.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    return obj


def add_key_layer(obj, name, keys):
    """A new active layer of ``obj`` with key drawings ``{frame: Strokes}``."""
    layer = obj.data.layers.new(name)
    obj.data.layers.active = layer
    for frame, strokes in keys.items():
        drawing_io.write_drawing(layer.frames.new(frame).drawing, strokes)
    return layer


def ball_keys(frames=(1, 13)):
    """{frame: Strokes}: a rough ball at 1 and the ball moved and squashed at 13."""
    import drawings  # tools/
    balls = {1: drawings.rough_ball((0.0, 0.0), 0.5, seed=0),
             13: drawings.rough_ball((1.0, 0.3), 0.5, squash=0.8, seed=1)}
    return {f: balls[f] for f in frames}


def animated_balls(frames=(1, 13), layer_name="Lines"):
    """A fresh file: GP object ``GP`` whose layer holds :func:`ball_keys`, animated
    with the operator at frame 1 (the extension must be registered)."""
    obj = new_gp_object()
    add_key_layer(obj, layer_name, ball_keys(frames))
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    return obj
