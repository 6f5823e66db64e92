# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
import numpy as np
from bpy.props import IntProperty

from ..core.errors import TransientError
from . import trajectory_utils as tu
from . import utils


class TRANSIENT_OT_select_constraint(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Make a constraint of the active embedding the active one (the one the
    trajectory tools act on): by id, or the one nearest a point of the drawing
    plane at the current frame"""
    bl_idname = "transient.select_constraint"
    bl_label = "Select Constraint"

    constraint_id: IntProperty(name="Constraint", default=-1, min=-1, options={'SKIP_SAVE'},
                               description="Id of the constraint (-1: the one nearest Location)")
    location: tu.location_property()

    def execute(self, context):
        try:
            obj, name, model, frame, e, _ = utils.active_here(context)
            if not e.constraints:
                raise utils.OperatorInputError(f"embedding {e.id} has no constraint")
            if self.constraint_id >= 0:
                cid = e.constraint(self.constraint_id).id
            else:
                p = np.array(utils.finite_vector(self.location, "the location"))
                d = [float(np.hypot(*(model.constraint_point(e.id, c.id, frame) - p))) for c in e.constraints]
                if min(d) > 2.0 * e.lattice.cell_size:
                    raise utils.OperatorInputError(
                        f"no constraint of embedding {e.id} is near ({p[0]:.4g}, {p[1]:.4g}) at frame {frame}")
                cid = e.constraints[int(np.argmin(d))].id
            utils.set_active_constraint(obj, e.id, cid)
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: constraint {cid} is active")
        return {'FINISHED'}
