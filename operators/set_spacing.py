# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import EnumProperty, FloatProperty

from ..core.errors import TransientError
from ..core.spacing import SpacingChart
from ..grease_pencil import session
from ..enum_items import SPACING_ITEMS
from . import utils


class TRANSIENT_OT_set_spacing(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Give the active embedding's current segment a spacing preset (timing of the
    inbetweens between its two keys)"""
    bl_idname = "transient.set_spacing"
    bl_label = "Set Spacing"

    preset: EnumProperty(name="Preset", items=SPACING_ITEMS, default='LINEAR',
                         description="Spacing preset")
    strength: FloatProperty(name="Strength", default=1.0, min=0.0, soft_max=4.0,
                            description="Strength of the preset (0 is linear; eases at most 4)")

    def execute(self, context):
        try:
            obj, name, model, e, s = utils.active_segment(context)
            sp = e.segments[s].spacing
            chart = SpacingChart.from_preset(sp.f0, sp.f1, self.preset, self.strength)
            session.edit_model(obj, name, lambda m: m.set_spacing(e.id, s, chart))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}, frames {sp.f0}-{sp.f1}: {self.preset.lower()} spacing")
        return {'FINISHED'}
