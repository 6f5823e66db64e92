# SPDX-License-Identifier: GPL-3.0-or-later
"""Pins of the active embedding's segment: correspondences its registration honours.

A pin holds a point of the segment's start key (``source``, in that key's
space: where its strokes are drawn) to a point of the next key drawing
(``target``). ``transient.register`` and the gliding ``transient.warp_lattice``
honour them (:func:`..core.registration.register`'s ``pins``); they are
stored with the segment (``Segment.pins`` (P, 4)) and drawn by the warp tool,
whose drags move their targets.
"""

import bpy
import numpy as np
from bpy.props import FloatVectorProperty, IntProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import utils


def _segment(context):
    """(object, layer name, model, embedding, segment index) of the active segment."""
    return utils.active_segment(context)


class TRANSIENT_OT_add_pin(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Pin a point of the active embedding's start key to a point of the next key drawing;
    Register and the gliding warp honour it (default: the 3D cursor, pinned where the
    lattice now carries it; drag its target with Warp Lattice)"""
    bl_idname = "transient.add_pin"
    bl_label = "Add Pin"

    source: FloatVectorProperty(name="Source", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                description="Point of the start key (drawing plane), inside its lattice")
    target: FloatVectorProperty(name="Target", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                description="Where it must land in the next key drawing (default: where "
                                            "the next key's lattice carries it now)")

    def invoke(self, context, event):
        if not self.properties.is_property_set("source"):
            try:
                obj, name = utils.target(context)
                plane = session.get_model(obj, name).plane
            except TransientError as err:
                return utils.cancel(self, err)
            self.source = utils.world_to_plane(obj, obj.data.layers[name], plane, context.scene.cursor.location)
        return self.execute(context)

    def execute(self, context):
        try:
            obj, name, model, e, s = _segment(context)
            size = utils.drawing_size(e.keys[s].V)
            source = utils.plane_vector(self.source, "the pin source", size)
            if self.properties.is_property_set("target"):
                target = utils.plane_vector(self.target, "the pin target", size)
            else:   # where the next key's lattice carries the source now: nothing moves yet
                emb = e.lattice.embed_deformed(np.array([source]), e.keys[s].V)
                if emb.outside[0]:
                    raise utils.OperatorInputError(
                        f"the pin source ({source[0]:.4g}, {source[1]:.4g}) is outside the lattice of "
                        f"embedding {e.id} at frame {e.keys[s].frame}")
                target = tuple(e.lattice.apply(emb, e.keys[s + 1].V)[0])
            index = session.edit_model(obj, name, lambda m: m.add_pin(e.id, e.keys[s].frame, source, target))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: pin {index} from ({source[0]:.4g}, {source[1]:.4g}) "
                              f"to ({target[0]:.4g}, {target[1]:.4g})")
        return {'FINISHED'}


class TRANSIENT_OT_remove_pin(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Remove a pin of the active embedding's segment"""
    bl_idname = "transient.remove_pin"
    bl_label = "Remove Pin"

    index: IntProperty(name="Index", min=0, description="Position of the pin in the segment's list")

    def execute(self, context):
        try:
            obj, name, _, e, s = _segment(context)
            session.edit_model(obj, name, lambda m: m.remove_pin(e.id, e.keys[s].frame, self.index))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: removed pin {self.index}")
        return {'FINISHED'}


class TRANSIENT_OT_clear_pins(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Remove every pin of the active embedding's segment"""
    bl_idname = "transient.clear_pins"
    bl_label = "Clear Pins"

    def execute(self, context):
        try:
            obj, name, _, e, s = _segment(context)
            if not len(e.segments[s].pins):
                # nothing to do is not an error (as Blender's own clear operators): say so, change nothing
                self.report({'INFO'}, f"Embedding {e.id} has no pin at frame {e.keys[s].frame}: nothing cleared")
                return {'CANCELLED'}
            n = session.edit_model(obj, name, lambda m: m.clear_pins(e.id, e.keys[s].frame))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: removed {n} pin(s)")
        return {'FINISHED'}
