# SPDX-License-Identifier: GPL-3.0-or-later
"""Scenes the Blender tests build: a Grease Pencil object and key drawings."""

import bpy
import numpy as np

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


def registered_extension():
    """Module fixture body: an empty file with the extension registered."""
    import transient_embeddings as package
    bpy.ops.wm.read_factory_settings(use_empty=True)
    package.register()
    yield
    package.unregister()


def select_strokes(obj, layer_name, frame, indices):
    """Select strokes ``indices`` of the key drawing shown at ``frame`` (``.selection``)."""
    drawing = obj.data.layers[layer_name].get_frame_at(frame).drawing
    n = drawing.attributes.domain_size("CURVE")
    attr = drawing.attributes.get(".selection") or drawing.attributes.new(".selection", 'BOOLEAN', 'CURVE')
    sel = np.zeros(drawing.attributes.domain_size(attr.domain), bool)
    if attr.domain == 'CURVE':
        sel[list(indices)] = True
    else:
        offsets = np.zeros(n + 1, np.int32)
        drawing.curve_offsets.foreach_get("value", offsets)
        for i in indices:
            sel[offsets[i]:offsets[i + 1]] = True
    attr.data.foreach_set("value", sel)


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


#: The arm's second pose (Fig. 13): turned at the shoulder and bent at the elbow.
ARM_POSE = (np.radians(50.0), np.radians(60.0))


def articulated_arm(layer_name="Arm", pose=ARM_POSE, register=True):
    """A fresh file: the articulated arm of Fig. 13 built through the operators
    (the extension must be registered).

    Layer ``layer_name`` holds the straight arm at frame 1 and the arm turned
    at the shoulder and bent at the elbow (``pose``: radians) at frame 13
    (``tools/arm.py``); it is animated, the forearm's strokes are separated
    into their own embedding at frame 1 (the active one), and with
    ``register`` both embeddings are registered pose to pose onto frame 13,
    the forearm with its elbow pinned (a capsule turned 110° fits as well
    turned -70°, end for end, and Register takes the smaller turn: the pin
    says which end is the elbow, as an animator would).

    Returns
    -------
    (object, upper arm's embedding id, forearm's embedding id, number of upper-arm strokes)
    """
    import arm  # tools/
    from transient_embeddings.grease_pencil import session
    straight, n_upper = arm.arm_pose(0.0, 0.0, seed=0)
    bent, _ = arm.arm_pose(*pose, seed=1)
    obj = new_gp_object()
    add_key_layer(obj, layer_name, {1: straight, 13: bent})
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    select_strokes(obj, layer_name, 1, range(n_upper, straight.n_strokes))
    assert bpy.ops.transient.new_embedding() == {'FINISHED'}
    select_strokes(obj, layer_name, 1, [])
    model = session.get_model(obj, layer_name)
    upper, fore = _arm_ids(model)
    if register:
        elbow = arm.joints(0.0, 0.0)[1]
        assert bpy.ops.transient.add_pin(source=tuple(elbow), target=tuple(arm.joints(*pose)[1])) == {'FINISHED'}
        assert bpy.ops.transient.register(all_embeddings=True, use_selection=False) == {'FINISHED'}
    return obj, upper, fore, n_upper


def _arm_ids(model):
    ids = sorted(e.id for e, _ in model.embeddings_starting(1))
    return ids[0], ids[-1]
