# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import EnumProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from ..enum_items import FADE_ITEMS
from . import utils


class TRANSIENT_OT_set_fade(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Tag the active embedding's current segment as fading in, out, or cross-fading"""
    bl_idname = "transient.set_fade"
    bl_label = "Set Fade"

    mode: EnumProperty(name="Fade", items=FADE_ITEMS, default='NONE', description="Fade of the segment")

    def execute(self, context):
        try:
            obj, name, model, e, s = utils.active_segment(context)
            session.edit_model(obj, name, lambda m: m.set_fade(e.id, s, self.mode))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}, segment {s}: fade {self.mode.lower()}")
        return {'FINISHED'}
