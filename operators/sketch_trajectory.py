# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
import numpy as np
from bpy.props import BoolProperty, StringProperty

from ..core.errors import TransientError
from ..core.trajectory import BezierTrajectory
from ..grease_pencil import guides, session
from . import trajectory_utils as tu
from . import utils

#: Fitting tolerance of a sketched trajectory, in lattice cells (a hand-drawn
#: stroke wobbles: a tight fit would follow the wobble).
SKETCH_TOLERANCE = 0.05


class TRANSIENT_OT_sketch_trajectory(utils.AnimatedLayerOperator, bpy.types.Operator):
    """The selected stroke of a guide layer (a layer that is not animated) becomes the
    active constraint's trajectory at the current frame: mapped by a similarity onto
    the trajectory's endpoints, then fitted; the stroke is deleted or kept"""
    bl_idname = "transient.sketch_trajectory"
    bl_label = "Sketch Trajectory"

    delete_stroke: BoolProperty(name="Delete Stroke", default=True,
                                description="Delete the guide stroke once it is the trajectory")
    layer: StringProperty(name="Guide Layer", default="", options={'SKIP_SAVE'},
                          description="Layer holding the stroke (empty: the guide layer with a "
                                      "selected stroke)")

    def execute(self, context):
        try:
            obj, name, _, e, s, c, frame = tu.active_constraint(context)
            glayer, index, points = guides.selected_guide_stroke(obj, name, frame, self.layer)
            tr = c.trajectories[s]
            a, b = tr.start, tr.end
            # the end drawn nearer the trajectory's start is its start
            if (np.hypot(*(points[-1] - a)) + np.hypot(*(points[0] - b))
                    < np.hypot(*(points[0] - a)) + np.hypot(*(points[-1] - b))):
                points = points[::-1]
            new = BezierTrajectory.from_sketch(points, a, b, SKETCH_TOLERANCE * e.lattice.cell_size)

            def delete(m, result):
                guides.delete_guide_stroke(obj, glayer, frame, index)

            session.edit_model(obj, name, lambda m: m.set_trajectory(e.id, c.id, s, new),
                               source_edit=delete if self.delete_stroke else None)
        except TransientError as err:
            return utils.cancel(self, err)
        kept = "deleted" if self.delete_stroke else "kept"
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} follows the stroke of '{glayer}' "
                              f"(frames {e.keys[s].frame}..{e.keys[s + 1].frame}; the stroke is {kept})")
        return {'FINISHED'}
