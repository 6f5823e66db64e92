# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
import numpy as np
from bpy.props import CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty

from .. import viewport_draw
from ..core.errors import TransientError
from ..core.warp import LatticeWarp
from ..grease_pencil import session
from . import utils

#: The warp in progress (one at a time), drawn by the operator's own draw handler:
#: {'object', 'layer', 'plane', 'lattice', 'V', 'color', 'pins', 'mode'} or None.
preview = None


def warp_lines(obj, layer, state):
    """(rgb, (2E, 3) lattice endpoints, (P, 3) pins) of the warp in progress."""
    lat = state["lattice"]
    edges = lat.edges()
    V = np.asarray(state["V"], dtype=np.float64)
    pts = utils.plane_to_world(obj, layer, state["plane"], V[edges].reshape(-1, 2)).astype(np.float32)
    pins = np.asarray(state["pins"], dtype=np.float64).reshape(-1, 2)
    pin_pts = utils.plane_to_world(obj, layer, state["plane"], pins).astype(np.float32)
    return tuple(state["color"]), pts, pin_pts



def preview_geometry():
    """(lines, points) of the warp in progress for :func:`..viewport_draw.draw_geometry`."""
    state = preview
    obj = bpy.data.objects.get(state["object"]) if state is not None else None
    layer = obj.data.layers.get(state["layer"]) if obj is not None and obj.type == 'GREASEPENCIL' else None
    if layer is None:
        return [], []
    rgb, pts, pins = warp_lines(obj, layer, state)
    return [(rgb + (1.0,), pts, 2.0)], ([((1.0, 1.0, 1.0, 1.0), pins, 8.0)] if len(pins) else [])


def _draw_preview():
    """The operator's POST_VIEW draw handler (never raises)."""
    try:
        lines, points = preview_geometry()
        region = bpy.context.region
        if region is not None:
            viewport_draw.draw_geometry(lines, points, (region.width, region.height))
    except Exception:  # noqa: BLE001 - a draw handler must not raise
        pass


class TRANSIENT_PG_warp_step(bpy.types.PropertyGroup):
    """One recorded step of a warp: a similarity of the whole lattice, or a drag."""

    kind: EnumProperty(items=(('AFFINE', "Affine", "Move, turn and scale the lattice"),
                              ('DRAG', "Drag", "Drag a lattice point; earlier ones stay pinned")),
                       name="Kind", default='DRAG')
    source: FloatVectorProperty(name="Source", size=2, description="Dragged point (drawing plane)")
    target: FloatVectorProperty(name="Target", size=2, description="Where it was left")
    offset: FloatVectorProperty(name="Offset", size=2)
    angle: FloatProperty(name="Angle", subtype='ANGLE')
    scale: FloatVectorProperty(name="Scale", size=2, default=(1.0, 1.0))


def replay(warp, steps):
    """Apply recorded steps to a :class:`LatticeWarp`; returns the final corners."""
    for i, step in enumerate(steps):
        size = utils.drawing_size(warp.V)
        if step.kind == 'AFFINE':
            scale = utils.scale_vector(step.scale, "a warp scale")
            angle = utils.finite_vector([step.angle], "a warp angle")[0]
            if abs(angle) > utils.MAX_ANGLE:
                raise utils.OperatorInputError(f"a warp angle of {angle:g} radians is not a turn")
            warp.apply_affine(utils.plane_vector(step.offset, "a warp offset", size), angle, scale)
        else:
            source = utils.finite_vector(step.source, "a warp point")
            if not warp.drag(source, utils.plane_vector(step.target, "a warp target", size)):
                raise utils.OperatorInputError(
                    f"warp step {i}: ({source[0]:.4g}, {source[1]:.4g}) is outside the lattice")
    return warp.V


def mouse_to_plane(context, event, obj, layer, plane):
    """Drawing-plane point under the mouse, or None when the view ray misses the plane."""
    from bpy_extras import view3d_utils
    from mathutils import Vector
    from mathutils.geometry import intersect_line_plane
    from ..grease_pencil.drawing_io import PLANES
    region, rv3d = context.region, context.region_data
    co = (event.mouse_region_x, event.mouse_region_y)
    origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, co)
    direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, co)
    M = utils.layer_matrix(obj, layer)
    d = PLANES[plane][2]
    normal = Vector(M.col[d][:3])
    hit = intersect_line_plane(origin, origin + direction, M.translation, normal)
    if hit is None:
        return None
    return np.array(utils.world_to_plane(obj, layer, plane, hit))


class TRANSIENT_OT_warp_lattice(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Warp the active embedding's next key lattice in the viewport: drag points
    (earlier ones stay pinned, the lattice bends as rigidly as possible), G/R/S to
    grab, rotate or scale it; Enter or click confirms, right-click or Esc cancels"""
    bl_idname = "transient.warp_lattice"
    bl_label = "Warp Lattice"
    bl_options = {'REGISTER', 'UNDO', 'BLOCKING'}

    steps: CollectionProperty(type=TRANSIENT_PG_warp_step, options={'HIDDEN', 'SKIP_SAVE'})

    # -- the edit (also what a script or the redo panel runs) -------------------------
    def _target(self, context):
        obj, name = utils.target(context)
        model = session.get_model(obj, name)
        e, s = utils.active_embedding(obj, model, utils.current_frame(context))
        return obj, name, model, e, e.keys[s + 1]

    def execute(self, context):
        try:
            obj, name, _, e, key = self._target(context)
            if not len(self.steps):
                raise utils.OperatorInputError("nothing to warp: no step was recorded")
            V = replay(LatticeWarp(e.lattice, key.V), self.steps)
            session.edit_model(obj, name, lambda m: m.set_key_lattice(e.id, key.frame, V))
        except TransientError as err:
            return utils.cancel(self, err)
        self.report({'INFO'}, f"Warped the lattice of embedding {e.id} at frame {key.frame} "
                              f"({len(self.steps)} step(s))")
        return {'FINISHED'}

    # -- interactive --------------------------------------------------------------
    def invoke(self, context, event):
        if context.area is None or context.area.type != 'VIEW_3D' or context.region_data is None:
            self.report({'ERROR'}, "Warp Lattice runs in the 3D viewport")
            return {'CANCELLED'}
        try:
            obj, name, model, e, key = self._target(context)
        except TransientError as err:
            return utils.cancel(self, err)
        self.steps.clear()
        self._obj, self._layer = obj, obj.data.layers[name]
        self._plane = model.plane
        self._warp = LatticeWarp(e.lattice, key.V)
        self._mode = 'WARP'          # or 'GRAB', 'ROTATE', 'SCALE'
        self._anchor = None          # plane point where G/R/S or a drag began
        self._shown = self._warp.V
        self._eid, self._key_frame = e.id, key.frame
        global preview
        preview = {"object": obj.name, "layer": name, "plane": self._plane, "lattice": e.lattice,
                   "V": self._shown, "color": e.color, "pins": [], "mode": self._mode}
        self._handle = bpy.types.SpaceView3D.draw_handler_add(_draw_preview, (), 'WINDOW', 'POST_VIEW')
        viewport_draw.claim_lattice(self.bl_idname, obj.name, name)
        context.window_manager.modal_handler_add(self)
        self._status(context)
        return {'RUNNING_MODAL'}

    def _status(self, context):
        if context.workspace is not None:
            context.workspace.status_text_set(
                f"Warp Lattice ({self._mode.title()}): drag points, G/R/S grab/rotate/scale, "
                "Enter/click confirm, Esc/right-click cancel")
        if context.area is not None:
            context.area.tag_redraw()

    def _show(self, context, V):
        self._shown = V
        if preview is not None:
            preview["V"] = V
            preview["pins"] = [p[2] for p in self._warp.pins]
            preview["mode"] = self._mode
        if context.area is not None:
            context.area.tag_redraw()

    def _affine(self, point):
        """(offset, angle, scale) of the running G/R/S from the anchor to ``point``."""
        c = self._warp.center
        a, p = self._anchor, point
        if self._mode == 'GRAB':
            return tuple(p - a), 0.0, (1.0, 1.0)
        if self._mode == 'ROTATE':
            angle = np.arctan2(*(p - c)[::-1]) - np.arctan2(*(a - c)[::-1])
            return (0.0, 0.0), float(angle), (1.0, 1.0)
        ra = np.hypot(*(a - c))
        s = float(np.hypot(*(p - c)) / ra) if ra > 1e-12 else 1.0
        return (0.0, 0.0), 0.0, (max(s, 1e-6),) * 2

    def _commit_affine(self, point):
        offset, angle, scale = self._affine(point)
        step = self.steps.add()
        step.kind, step.offset, step.angle, step.scale = 'AFFINE', offset, angle, scale
        self._warp.apply_affine(offset, angle, scale)

    def _finish(self, context, cancelled):
        global preview
        preview = None
        viewport_draw.release_lattice(self.bl_idname)
        handle, self._handle = getattr(self, "_handle", None), None
        if handle is not None:
            bpy.types.SpaceView3D.draw_handler_remove(handle, 'WINDOW')
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        if context.area is not None:
            context.area.tag_redraw()
        if cancelled:
            return {'CANCELLED'}
        if not len(self.steps):
            return {'CANCELLED'}
        return self.execute(context)

    def modal(self, context, event):
        if event.type in {'MIDDLEMOUSE', 'WHEELUPMOUSE', 'WHEELDOWNMOUSE', 'TRACKPADPAN', 'TRACKPADZOOM'}:
            return {'PASS_THROUGH'}
        if event.type in {'ESC', 'RIGHTMOUSE'} and event.value == 'PRESS':
            self._warp.cancel_drag()
            return self._finish(context, cancelled=True)
        point = mouse_to_plane(context, event, self._obj, self._layer, self._plane)
        if event.type in {'RET', 'NUMPAD_ENTER', 'SPACE'} and event.value == 'PRESS':
            if self._mode != 'WARP' and point is not None:
                self._commit_affine(point)
            if self._warp.dragging and point is not None:
                self._record_drag(point)
            return self._finish(context, cancelled=False)
        if event.type in {'G', 'R', 'S'} and event.value == 'PRESS' and not self._warp.dragging:
            if point is not None:
                self._mode = {'G': 'GRAB', 'R': 'ROTATE', 'S': 'SCALE'}[event.type]
                self._anchor = point
                self._status(context)
            return {'RUNNING_MODAL'}
        if event.type == 'LEFTMOUSE':
            if event.value == 'PRESS' and self._mode != 'WARP':
                if point is not None:
                    self._commit_affine(point)
                return self._finish(context, cancelled=False)
            if event.value == 'PRESS' and point is not None:
                try:
                    if not self._warp.begin_drag(point):
                        self.report({'WARNING'}, "Click inside the lattice to drag it")
                    self._anchor = point
                except TransientError as err:
                    self.report({'WARNING'}, str(err))
                return {'RUNNING_MODAL'}
            if event.value == 'RELEASE' and self._warp.dragging:
                if point is not None:
                    self._record_drag(point)
                else:
                    self._warp.cancel_drag()
                self._show(context, self._warp.V)
                return {'RUNNING_MODAL'}
        if event.type == 'MOUSEMOVE' and point is not None:
            try:
                if self._warp.dragging:
                    self._show(context, self._warp.drag_to(point))
                elif self._mode != 'WARP':
                    self._show(context, self._warp.affine(*self._affine(point)))
            except TransientError as err:
                self.report({'WARNING'}, str(err))
        return {'RUNNING_MODAL'}

    def _record_drag(self, point):
        step = self.steps.add()
        step.kind = 'DRAG'
        step.source = tuple(self._anchor)
        step.target = tuple(point)
        self._warp.end_drag(point)
