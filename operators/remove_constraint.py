# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import IntProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import utils


class TRANSIENT_OT_remove_constraint(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Remove a constraint of the active embedding (by default its active one); its
    point follows the default path again"""
    bl_idname = "transient.remove_constraint"
    bl_label = "Remove Constraint"

    index: IntProperty(name="Index", min=-1, default=-1,
                       description="Position of the constraint in the active embedding's list "
                                   "(-1: the active constraint)")

    def execute(self, context):
        try:
            obj, name, model, e, _ = utils.active_segment(context)
            if self.index < 0:
                cid = utils.active_constraint(obj, e).id
            elif not 0 <= self.index < len(e.constraints):
                raise utils.OperatorInputError(
                    f"embedding {e.id} has {len(e.constraints)} constraint(s); no index {self.index}")
            else:
                cid = e.constraints[self.index].id
            session.edit_model(obj, name, lambda m: m.remove_constraint(e.id, cid))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: removed constraint {cid}")
        return {'FINISHED'}
