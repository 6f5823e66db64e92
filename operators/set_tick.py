# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import FloatProperty, IntProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import utils


class TRANSIENT_OT_set_tick(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Set one tick of the active embedding's spacing chart: how far (0 to 1) the
    motion has gone at a frame between two keys"""
    bl_idname = "transient.set_tick"
    bl_label = "Set Spacing Tick"

    frame: IntProperty(name="Frame", **utils.FRAME_BOUNDS,
                       description="Frame strictly between the segment's keys (default: the current frame)",
                       options={'SKIP_SAVE'})
    value: FloatProperty(name="Value", min=0.0, max=1.0, precision=4,
                         description="S(frame): 0 at the earlier key, 1 at the later one")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        try:
            obj, name = utils.target(context)
            frame = utils.frame_property(self, context)
            value = utils.finite_vector([self.value], "the tick value")[0]
            model = session.get_model(obj, name)
            e, _ = utils.active_embedding(obj, model, utils.current_frame(context))
            s = e.segment_at(frame)
            if s is None:
                raise utils.OperatorInputError(
                    f"embedding {e.id} does not cover frame {frame} (frames {e.start_frame}-{e.end_frame})")
            chart = e.segments[s].spacing.set_tick(frame, value)
            session.edit_model(obj, name, lambda m: m.set_spacing(e.id, s, chart))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Embedding {e.id}: S({frame}) = {value:.4g}")
        return {'FINISHED'}
