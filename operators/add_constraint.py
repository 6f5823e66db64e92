# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import modal, utils


class TRANSIENT_OT_add_constraint(modal.MouseLocationInvoke, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Constrain a point of the active embedding: its trajectory becomes an editable
    curve fitted to its current path; with Follow, the point follows the embedding
    under it (its leader) instead (default location: the point under the mouse in the
    viewport, else the 3D cursor)"""
    bl_idname = "transient.add_constraint"
    bl_label = "Add Constraint"

    location: tu.location_property()
    follow: BoolProperty(name="Follow", default=False, options={'SKIP_SAVE'},
                         description="The point follows the other embedding whose lattice covers it "
                                     "(the finest there), at that embedding's spacing (§5.2 hierarchical "
                                     "constraint)")

    def execute(self, context):
        try:
            obj, name, model, frame, e, _ = utils.active_here(context)
            location = utils.plane_vector(self.location, "the constraint location",
                                          utils.drawing_size(e.keys[0].V))
            rest = tu.rest_point(model, e, frame, location, "the constraint location")
            leader = None
            if self.follow:
                found = tu.leader_candidates(model, e, frame, location)
                if not found:
                    raise tu.no_leader_error(obj, name, frame, location)
                leader = found[0]

            def edit(m):
                if leader is None:
                    return m.add_constraint(e.id, rest), None
                lc = tu.leader_constraint(m, leader, frame, location)
                return m.add_follower(leader.id, lc, e.id, location=rest), lc

            cid, lc = session.edit_model(obj, name, edit)
            utils.set_active_constraint(obj, e.id, cid)
        except TransientError as err:
            return utils.cancel(self, err)
        follows = "" if leader is None else f", following embedding {leader.id} (its constraint {lc})"
        self.report({'INFO'}, f"Embedding {e.id}: constraint {cid} at "
                              f"({location[0]:.4g}, {location[1]:.4g}){follows}")
        return {'FINISHED'}
