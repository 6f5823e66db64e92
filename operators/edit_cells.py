# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
import numpy as np
from bpy.props import CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty

from ..core.errors import TransientError
from ..core.lattice_edits import CELL_MODES
from ..grease_pencil import session
from . import modal, utils

#: The brush stroke in progress (one at a time), drawn by the operator's own draw handler:
#: {'object', 'layer', 'plane', 'corners': (4C, 2) cell corners at the current frame, 'mode'} or None.
preview = None

MODE_ITEMS = (
    ('ADD', "Add", "Add the cells under the brush (joined to the lattice by a path of cells "
                   "when they do not touch it)"),
    ('REMOVE', "Remove", "Remove the cells under the brush (refused where they carry strokes)"),
    ('FILL', "Fill", "Fill the holes of the lattice the brush touches"),
)
assert tuple(m[0] for m in MODE_ITEMS) == CELL_MODES

#: Colours of the cells being painted, per mode.
MODE_COLORS = {'ADD': (0.3, 0.9, 0.4, 1.0), 'REMOVE': (0.95, 0.3, 0.25, 1.0), 'FILL': (0.3, 0.6, 1.0, 1.0)}


def cell_outline(model, e, frame, cells):
    """(4C, 2) corners of grid ``cells`` of ``e``'s grid as shown at ``frame``
    (carried by the lattice there, extended outside it)."""
    lat = e.lattice
    ij = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    offs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    rest = lat.origin + lat.cell_size * (ij[:, None, :] + offs[None]).reshape(-1, 2)
    s = e.segment_at(frame)
    if s is None or frame == e.start_frame:
        return rest
    V, _ = model.lattice_at(e, s, frame)
    return lat.apply(lat.embed(rest), V)


def preview_geometry():
    """(lines, points) of the brush stroke in progress for :func:`..viewport_draw.draw_geometry`."""
    state = preview
    obj, layer = modal.preview_target(state)
    if layer is None or not len(state["corners"]):
        return [], []
    q = np.asarray(state["corners"], dtype=np.float64).reshape(-1, 4, 2)
    ends = np.stack([q, np.roll(q, -1, axis=1)], axis=2).reshape(-1, 2)
    pts = utils.plane_to_world(obj, layer, state["plane"], ends).astype(np.float32)
    return [(MODE_COLORS[state["mode"]], pts, 2.0)], []


#: The operator's POST_VIEW draw handler (never raises).
_draw_preview = modal.draw_callback(lambda: preview_geometry())


class TRANSIENT_PG_cell_dab(bpy.types.PropertyGroup):
    """One brush position of an Edit Cells stroke (drawing plane, at the current frame)."""

    location: FloatVectorProperty(name="Location", size=2,
                                  description="Brush position in the drawing plane, as seen at the "
                                              "current frame")


class TRANSIENT_OT_edit_cells(modal.ModalTool, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Paint the active embedding's lattice cells: add empty cells (support for constraints,
    rigidity), remove empty ones, or fill holes (click-drag; [ and ] change the brush size,
    Enter or release confirms, Esc or right-click cancels)"""
    bl_idname = "transient.edit_cells"
    bl_label = "Edit Cells"
    bl_options = {'REGISTER', 'UNDO', 'BLOCKING'}
    viewport_verb = "paints"

    mode: EnumProperty(items=MODE_ITEMS, name="Mode", default='ADD',
                       description="What the brush does to the cells it covers")
    location: FloatVectorProperty(name="Location", size=2, subtype='XYZ',
                                  description="Brush position in the drawing plane, as seen at the "
                                              "current frame")
    radius: FloatProperty(name="Radius", min=0.0, default=0.0,
                          description="Brush radius in drawing-plane units (0: the cell under the point)")
    path: CollectionProperty(type=TRANSIENT_PG_cell_dab, options={'HIDDEN', 'SKIP_SAVE'},
                             description="The brush positions of a stroke, in order (the tool records "
                                         "them; empty: the one position location)")

    # -- the edit (also what a script or the redo panel runs) -------------------------
    def _rest(self, model, e, frame, dab):
        """The brush position ``dab`` (seen at ``frame``) at the start key."""
        size = utils.drawing_size(e.keys[0].V)
        return model.rest_location(e.id, utils.plane_vector(dab, "the brush position", size), frame)

    def _brush(self, model, e, rest):
        size = utils.drawing_size(e.keys[0].V)
        radius = utils.finite_vector([self.radius], "the brush radius")[0]
        if radius > utils.MAX_MOVE * size:
            raise utils.OperatorInputError(f"a brush radius of {radius:g} is more than {utils.MAX_MOVE:g} "
                                           f"times the drawing's size ({size:.4g})")
        return model.brush_cells(e.id, rest, radius)

    def _cells(self, model, e, frame, dabs):
        return self._brush(model, e, [self._rest(model, e, frame, d) for d in dabs])

    def execute(self, context):
        try:
            obj, name, model, frame, e, _ = utils.active_here(context)
            dabs = [tuple(d.location) for d in self.path] or [tuple(self.location)]
            cells = self._cells(model, e, frame, dabs)
            n = session.edit_model(obj, name, lambda m: m.edit_cells(e.id, self.mode, cells))
        except TransientError as err:
            return utils.cancel(self, err)
        verb = {'ADD': "added", 'REMOVE': "removed", 'FILL': "filled"}[self.mode]
        self.report({'INFO'}, f"Embedding {e.id}: {n} cell(s) {verb}")
        return {'FINISHED'}

    # -- interactive --------------------------------------------------------------
    def invoke(self, context, event):
        if self.properties.is_property_set("location"):
            return self.execute(context)
        if not self._require_viewport(context):
            return {'CANCELLED'}
        try:
            obj, name, model, self._frame, e, _ = utils.active_here(context)
        except TransientError as err:
            return utils.cancel(self, err)
        self.path.clear()
        if not self.properties.is_property_set("radius"):
            self.radius = e.lattice.cell_size
        self._obj, self._layer, self._plane = obj, obj.data.layers[name], model.plane
        self._model, self._e, self._painting, self._rests = model, e, False, []
        global preview
        preview = {"object": obj.name, "layer": name, "plane": model.plane,
                   "corners": np.zeros((0, 2)), "mode": self.mode}
        self._begin_modal(context, _draw_preview)
        self._status(context)
        if modal.is_tool_click(context, event):   # the tool's click starts the paint
            return self.modal(context, event)
        return {'RUNNING_MODAL'}

    def _status(self, context):
        self._set_status(context, f"Edit Cells ({self.mode.title()}, radius {self.radius:.3g}): click-drag "
                                  "to paint, [ ] brush size, Enter/release confirm, Esc/right-click cancel")

    def _dab(self, context, point):
        try:
            rest = self._rest(self._model, self._e, self._frame, tuple(point))
            cells = self._brush(self._model, self._e, self._rests + [rest])
        except TransientError as err:
            self.report({'WARNING'}, str(err))
        else:
            self._rests.append(rest)      # each position taken to the start key once
            item = self.path.add()
            item.location = tuple(point)
            if preview is not None:
                preview["corners"] = cell_outline(self._model, self._e, self._frame, cells)
        self._tag_redraw(context)

    def _finish(self, context, cancelled):
        global preview
        preview = None
        self._end_modal(context)
        if cancelled or not len(self.path):
            return {'CANCELLED'}
        return self.execute(context)

    def modal(self, context, event):
        result = self._navigate_or_finish(context, event)
        if result is not None:
            return result
        if event.type in {'LEFT_BRACKET', 'RIGHT_BRACKET'} and event.value == 'PRESS':
            factor = 1.25 if event.type == 'RIGHT_BRACKET' else 0.8
            self.radius = max(self.radius * factor, 0.0)
            self._status(context)
            return {'RUNNING_MODAL'}
        point = self._point(context, event)
        if event.type == 'LEFTMOUSE' and event.value == 'PRESS':
            self._painting = True
            if point is not None:
                self._dab(context, point)
            return {'RUNNING_MODAL'}
        if event.type == 'LEFTMOUSE' and event.value == 'RELEASE' and self._painting:
            return self._finish(context, cancelled=False)
        if event.type == 'MOUSEMOVE' and self._painting and point is not None:
            last = np.array(self.path[-1].location) if len(self.path) else None
            if last is None or np.hypot(*(point - last)) >= 0.25 * max(self.radius, 1e-9):
                self._dab(context, point)
        return {'RUNNING_MODAL'}
