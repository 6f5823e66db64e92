# SPDX-License-Identifier: GPL-3.0-or-later
import bpy

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import utils


class TRANSIENT_OT_reset_trajectory(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Put the active constraint's trajectory at the current frame back on its
    default path (the fit of the point's ARAP path; refit again when the
    constraints or keys change)"""
    bl_idname = "transient.reset_trajectory"
    bl_label = "Reset Trajectory"

    def execute(self, context):
        try:
            obj, name, _, e, s, c, _ = tu.active_constraint(context)
            session.edit_model(obj, name, lambda m: m.reset_trajectory(e.id, c.id, s))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} is on its default path "
                              f"(frames {e.keys[s].frame}..{e.keys[s + 1].frame})")
        return {'FINISHED'}
