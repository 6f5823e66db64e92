# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from .. import preferences
from . import utils


class TRANSIENT_OT_set_preview(bpy.types.Operator):
    """Show the inbetweens over dimmed key drawings, or the key drawings alone. While
    on, renders show the inbetweens only: the source layer is kept out of every view
    layer's render (stored in the file), and only the viewport shows it dimmed"""
    bl_idname = "transient.set_preview"
    bl_label = "Inbetween Preview"
    bl_options = {'REGISTER', 'UNDO'}

    enabled: BoolProperty(name="Enabled", default=True, description="Show the inbetween preview")

    @classmethod
    def poll(cls, context):
        if not utils.poll_object(cls, context):
            return False
        try:
            if not session.animated_layers(utils.gp_object(context)):
                cls.poll_message_set("The object has no animated layer")
                return False
        except TransientError:
            return False
        return True

    def execute(self, context):
        obj = utils.gp_object(context)
        try:
            if obj is None:
                raise utils.OperatorInputError("select a Grease Pencil object first")
            session.set_preview(obj, self.enabled, dim=preferences.get(context).source_dim)
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, "Inbetween preview on" if self.enabled else "Inbetween preview off")
        return {'FINISHED'}
