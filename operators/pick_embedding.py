# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
import numpy as np
from bpy.props import FloatVectorProperty, IntVectorProperty

from ..core.errors import TransientError
from ..core.stroke_owners import stroke_distance
from ..grease_pencil import session
from ..grease_pencil.state import uid
from . import modal, utils

#: A second click within this many pixels of the previous one cycles (a viewport click) ...
SAME_PLACE_PIXELS = 5
#: ... or within this share of the drawing's size (a script's location).
SAME_PLACE_SHARE = 0.01

#: The last pick per Grease Pencil data-block: (frame, location, pixel or None, the
#: embedding it made active). A click memory, not data: undo and files leave it alone.
_LAST = {}


def _same_place(last, frame, location, pixel, size, picked):
    """True when this pick repeats the previous one: same frame, the embedding it
    made active still active, and the click within 5 pixels (1 % of the drawing's
    size when either click has no pixel position)."""
    if last is None or last[0] != frame or last[3] != picked:
        return False
    if pixel is not None and last[2] is not None:
        return float(np.hypot(*np.subtract(pixel, last[2]))) <= SAME_PLACE_PIXELS
    return float(np.hypot(*np.subtract(location, last[1]))) <= SAME_PLACE_SHARE * size


class TRANSIENT_OT_pick_embedding(modal.MouseLocationInvoke, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Make the embedding whose strokes are nearest a point of the drawing plane (among
    those whose lattice covers it at the current frame) the active one; a second click
    at the same place cycles through the overlapping ones (default location: the point
    under the mouse in the viewport, else the 3D cursor)"""
    bl_idname = "transient.pick_embedding"
    bl_label = "Pick Embedding"

    location: FloatVectorProperty(name="Location", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                  description="Point in the drawing plane, as seen at the current frame")
    pixel: IntVectorProperty(name="Pixel", size=2, default=(-1, -1), options={'SKIP_SAVE', 'HIDDEN'},
                             description="Where the click was in the viewport (-1: a script's pick)")

    def invoke(self, context, event):
        if event is not None and modal.in_viewport_region(context):
            self.pixel = (event.mouse_region_x, event.mouse_region_y)
        return modal.MouseLocationInvoke.invoke(self, context, event)

    def execute(self, context):
        try:
            obj, name = utils.target(context)
            model = session.get_model(obj, name)
            frame = utils.current_frame(context)
            location = utils.finite_vector(self.location, "the location")
            under = {e.id: e for e in utils.embeddings_under(model, frame, location)}
            if not under:
                raise utils.OperatorInputError(
                    f"no embedding shown at frame {frame} covers ({location[0]:.4g}, {location[1]:.4g})")
            shown = utils.shown_embeddings(model, frame)
            near = {e.id: stroke_distance(model.evaluate_embedding(e, s, frame), location)
                    for e, s in shown if e.id in under}
            ids = sorted(near, key=lambda i: (near[i], i))
            size = utils.drawing_size(np.concatenate([model.lattice_at(e, s, frame)[0] for e, s in shown]))
            pixel = tuple(self.pixel) if min(self.pixel) >= 0 else None
            key = uid(obj.data), name
            current = utils.active_id(obj)
            if _same_place(_LAST.get(key), frame, location, pixel, size, current) and current in ids:
                eid = ids[(ids.index(current) + 1) % len(ids)]
            else:
                eid = ids[0]
            utils.set_active_embedding(obj, model, frame, eid)
            _LAST[key] = (frame, tuple(location), pixel, eid)
        except TransientError as err:
            return utils.cancel(self, err)
        more = f" ({len(ids)} overlap here: click again at the same place to cycle)" if len(ids) > 1 else ""
        self.report({'INFO'}, f"Embedding {eid} is active{more}")
        return {'FINISHED'}
