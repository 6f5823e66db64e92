# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty

from ..core.errors import TransientError
from ..core.spacing import SpacingChart
from ..grease_pencil import session
from ..enum_items import SPACING_ITEMS
from . import utils

ALL_EMBEDDINGS_DESCRIPTION = ("Give the spacing to every embedding shown at the current frame (each "
                              "over its own keys), not only the active one")


def spacing_targets(model, frame, active, segment, all_embeddings):
    """[(embedding, segment)] a spacing edit changes: the active one's segment, and
    with ``all_embeddings`` every other embedding shown at ``frame``, active first."""
    targets = [(active, segment)]
    if all_embeddings:
        targets += [(e, s) for e, s in utils.shown_embeddings(model, frame) if e.id != active.id]
    return targets


def install_spacing(model, charts):
    """Install ``[(embedding id, segment, chart)]`` on ``model`` (one edit)."""
    for eid, s, chart in charts:
        model.set_spacing(eid, s, chart)
    return model


class TRANSIENT_OT_set_spacing(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Give the active embedding's current segment a spacing preset (timing of the
    inbetweens between its two keys)"""
    bl_idname = "transient.set_spacing"
    bl_label = "Set Spacing"

    preset: EnumProperty(name="Preset", items=SPACING_ITEMS, default='LINEAR',
                         description="Spacing preset")
    strength: FloatProperty(name="Strength", default=1.0, min=0.0, soft_max=4.0,
                            description="Strength of the preset (0 is linear; eases at most 4)")
    all_embeddings: BoolProperty(name="All Embeddings", default=False,
                                 description=ALL_EMBEDDINGS_DESCRIPTION)

    def execute(self, context):
        try:
            obj, name, model, e, s = utils.active_segment(context)
            targets = spacing_targets(model, utils.current_frame(context), e, s, self.all_embeddings)
            charts = [(t.id, ts, SpacingChart.from_preset(t.segments[ts].spacing.f0, t.segments[ts].spacing.f1,
                                                          self.preset, self.strength))
                      for t, ts in targets]
            session.edit_model(obj, name, lambda m: install_spacing(m, charts))
        except TransientError as err:
            return utils.cancel(self, err)
        sp = e.segments[s].spacing
        more = f" and {len(targets) - 1} other embedding(s)" if len(targets) > 1 else ""
        self.report({'INFO'}, f"Embedding {e.id}, frames {sp.f0}-{sp.f1}{more}: {self.preset.lower()} spacing")
        return {'FINISHED'}
