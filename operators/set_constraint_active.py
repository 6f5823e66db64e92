# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import utils


class TRANSIENT_OT_set_constraint_active(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Switch the active constraint on or off for every segment of its embedding
    from the current key on (off: the point follows its default path there)"""
    bl_idname = "transient.set_constraint_active"
    bl_label = "Constraint On/Off"

    active: BoolProperty(name="Active", default=True,
                         description="On: the point follows its trajectory; off: it is released")

    def execute(self, context):
        try:
            obj, name, _, e, s, c, _ = tu.active_constraint(context)
            session.edit_model(obj, name, lambda m: m.set_constraint_active(
                e.id, c.id, s, self.active, onwards=True))
        except TransientError as err:
            return utils.cancel(self, err)
        state = "on" if self.active else "off"
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} is {state} from frame "
                              f"{e.keys[s].frame} on")
        return {'FINISHED'}
