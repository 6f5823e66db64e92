# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import FloatProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import utils


class TRANSIENT_OT_set_cell_size(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Rebuild the active embedding's lattice at another cell size, keeping its motion
    (the inbetweens move by at most half a cell, of the larger size)"""
    bl_idname = "transient.set_cell_size"
    bl_label = "Set Cell Size"

    cell_size: FloatProperty(name="Cell Size", min=0.0, max=utils.MAX_CELL_SIZE, precision=4,
                             description="Side of a lattice cell in drawing-plane units")

    def invoke(self, context, event):
        if not self.properties.is_property_set("cell_size"):
            try:
                _, _, _, e, _ = utils.active_segment(context)
            except TransientError as err:
                return utils.cancel(self, err)
            self.cell_size = e.lattice.cell_size
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        try:
            obj, name, _, e, _ = utils.active_segment(context)
            h = utils.finite_vector([self.cell_size], "the cell size")[0]
            if not 0 < h <= utils.MAX_CELL_SIZE:
                raise utils.OperatorInputError(f"the cell size must lie in (0, {utils.MAX_CELL_SIZE:g}], "
                                               f"got {h:g}")
            old = e.lattice.cell_size
            n = session.edit_model(obj, name, lambda m: m.set_cell_size(e.id, h))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: cells {old:.4g} -> {h:.4g} wide ({n} cells)")
        return {'FINISHED'}
