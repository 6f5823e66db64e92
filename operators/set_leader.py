# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import IntProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import utils


class TRANSIENT_OT_set_leader(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Choose the embedding the active constraint's point follows (its leader):
    one whose lattice covers the point at the current frame; -1 releases it"""
    bl_idname = "transient.set_leader"
    bl_label = "Set Leader"

    leader_id: IntProperty(name="Leader", default=-1, min=-1,
                           description="Id of the leader embedding (-1: follow none)")

    def execute(self, context):
        try:
            obj, name, model, e, _, c, frame = tu.active_constraint(context)
            if self.leader_id < 0:
                session.edit_model(obj, name, lambda m: m.set_leader(e.id, c.id, None))
                self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} follows no leader")
                return {'FINISHED'}
            point = model.constraint_point(e.id, c.id, frame)
            found = {x.id: x for x in tu.leader_candidates(model, e, frame, point)}
            if not found:
                raise tu.no_leader_error(obj, name, frame, point)
            if self.leader_id not in found:
                ids = ", ".join(str(i) for i in found) or "none"
                raise utils.OperatorInputError(
                    f"embedding {self.leader_id} does not cover constraint {c.id} at frame {frame} "
                    f"(leaders possible here: {ids})")
            leader = found[self.leader_id]

            def edit(m):
                lc = tu.leader_constraint(m, leader, frame, point)
                m.set_leader(e.id, c.id, (leader.id, lc))
                return lc

            lc = session.edit_model(obj, name, edit)
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} follows embedding {leader.id} "
                              f"(its constraint {lc})")
        return {'FINISHED'}
