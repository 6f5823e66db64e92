# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import utils


class TRANSIENT_OT_match_speed(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Match the active constraint's speed across the key at the current frame
    (C1 timing): a breakdown of the active embedding, or its start key where the
    constraint is chained from an earlier embedding.  Both sides' spacing is
    adjusted next to the key; the stored charts stay, so turning it off gives
    them back"""
    bl_idname = "transient.match_speed"
    bl_label = "Match Speed"

    enable: BoolProperty(name="Match Speed", default=True,
                         description="Match the point's speed across the key (off: the charts as they are)")

    def execute(self, context):
        try:
            obj, name, model, e, s, c, frame = tu.active_constraint(context)
            if e.keys[s].frame != frame:
                raise utils.OperatorInputError(
                    f"frame {frame} is not a key of embedding {e.id}: go to a breakdown, or to its start "
                    f"key where the constraint is chained from an earlier embedding")
            session.edit_model(obj, name, lambda m: m.set_match_speed(e.id, c.id, frame, self.enable))
        except TransientError as err:
            return utils.cancel(self, err)
        state = "matched" if self.enable else "no longer matched"
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id}'s speed {state} at frame {frame}")
        return {'FINISHED'}
