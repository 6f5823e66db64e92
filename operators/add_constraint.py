# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import FloatVectorProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import utils


class TRANSIENT_OT_add_constraint(utils.CursorLocationInvoke, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Constrain a point of the active embedding: its trajectory becomes an editable
    curve fitted to its current path (default location: the 3D cursor)"""
    bl_idname = "transient.add_constraint"
    bl_label = "Add Constraint"

    location: FloatVectorProperty(name="Location", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                  description="Point in the drawing plane, at the embedding's start key")

    def execute(self, context):
        try:
            obj, name = utils.target(context)
            model = session.get_model(obj, name)
            e, _ = utils.active_embedding(obj, model, utils.current_frame(context))
            location = utils.plane_vector(self.location, "the constraint location",
                                          utils.drawing_size(e.keys[0].V))
            cid = session.edit_model(obj, name, lambda m: m.add_constraint(e.id, location))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: constraint {cid} at "
                              f"({location[0]:.4g}, {location[1]:.4g})")
        return {'FINISHED'}
