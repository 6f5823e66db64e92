# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import FloatVectorProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import modal, utils


class TRANSIENT_OT_pick_embedding(modal.MouseLocationInvoke, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Make the embedding under a point of the drawing plane (at the current frame)
    the active one; picking again at the same place cycles through overlapping ones
    (default location: the point under the mouse in the viewport, else the 3D cursor)"""
    bl_idname = "transient.pick_embedding"
    bl_label = "Pick Embedding"

    location: FloatVectorProperty(name="Location", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                  description="Point in the drawing plane, as seen at the current frame")

    def execute(self, context):
        try:
            obj, name = utils.target(context)
            model = session.get_model(obj, name)
            frame = utils.current_frame(context)
            location = utils.finite_vector(self.location, "the location")
            under = utils.embeddings_under(model, frame, location)
            if not under:
                raise utils.OperatorInputError(
                    f"no embedding shown at frame {frame} covers ({location[0]:.4g}, {location[1]:.4g})")
            ids = [e.id for e in under]
            current = utils.active_id(obj)
            eid = ids[(ids.index(current) + 1) % len(ids)] if current in ids else ids[0]
            utils.set_active_embedding(obj, model, frame, eid)
        except TransientError as err:
            return utils.cancel(self, err)
        more = f" ({len(ids)} overlap here: pick again to cycle)" if len(ids) > 1 else ""
        self.report({'INFO'}, f"Embedding {eid} is active{more}")
        return {'FINISHED'}
