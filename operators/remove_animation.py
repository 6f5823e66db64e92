# SPDX-License-Identifier: GPL-3.0-or-later
import bpy

from ..core.errors import TransientError
from ..grease_pencil import session
from . import utils


class TRANSIENT_OT_remove_animation(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Remove the animation of the active layer and its output layer; the key
    drawings are left as they are"""
    bl_idname = "transient.remove_animation"
    bl_label = "Remove Animation"

    @classmethod
    def poll(cls, context):
        # also when the stored data cannot be read: this is the way to clear it
        obj = utils.gp_object(context)
        if obj is not None and utils.not_editable(obj.data) is None and session.has_stored_data(obj) \
                and utils.animated_layer_name(obj) is None:
            if obj.data.layers.active is not None:
                return True
        return utils.poll_animated(cls, context)

    def invoke(self, context, event):
        return context.window_manager.invoke_confirm(self, event)

    def execute(self, context):
        try:
            obj = utils.gp_object(context)
            if obj is None:
                raise utils.OperatorInputError("select a Grease Pencil object first")
            name = utils.layer_name(obj)
            if name is None:
                raise utils.OperatorInputError("the Grease Pencil object has no active layer")
            said = session.remove_animation(obj, name)
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, said)
        return {'FINISHED'}
