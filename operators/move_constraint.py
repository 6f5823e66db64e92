# SPDX-License-Identifier: GPL-3.0-or-later
import bpy

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import modal, utils


class TRANSIENT_OT_move_constraint(modal.MouseLocationInvoke, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Move the active constraint to another point of its embedding (default: the point
    under the mouse in the viewport, else the 3D cursor); unedited trajectories are refit,
    edited ones keep their handles"""
    bl_idname = "transient.move_constraint"
    bl_label = "Move Constraint"

    location: tu.location_property()

    def execute(self, context):
        try:
            obj, name, model, e, _, c, frame = tu.active_constraint(context)
            location = utils.plane_vector(self.location, "the constraint location",
                                          utils.drawing_size(e.keys[0].V))
            rest = tu.rest_point(model, e, frame, location, "the constraint location")
            session.edit_model(obj, name, lambda m: m.move_constraint(e.id, c.id, rest))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} moved to "
                              f"({location[0]:.4g}, {location[1]:.4g})")
        return {'FINISHED'}
