# SPDX-License-Identifier: GPL-3.0-or-later
"""What the modal viewport tools share (warp lattice, edit cells, edit
trajectory, edit spacing): their own POST_VIEW draw handler, the mouse taken
to the drawing plane, the navigation / confirm / cancel keys, the status text
and the "runs in the 3D viewport" check; and the click location of the
operators a toolbar tool runs at the mouse (:class:`MouseLocationInvoke`).

Each tool keeps its own module-level ``preview`` state and
``preview_geometry()`` (what tests and the overlay read); this module only
holds the plumbing around them.
"""

import sys

import bpy
import numpy as np

from .. import overlay_claims, viewport_draw
from ..core.errors import TransientError
from ..grease_pencil import handlers, session
from . import utils

#: Events a modal tool passes through to the viewport (view navigation).
NAVIGATION_EVENTS = frozenset({'MIDDLEMOUSE', 'WHEELUPMOUSE', 'WHEELDOWNMOUSE', 'TRACKPADPAN', 'TRACKPADZOOM'})
#: Keys that confirm a modal tool (on press).
CONFIRM_EVENTS = frozenset({'RET', 'NUMPAD_ENTER', 'SPACE'})
#: Keys that cancel a modal tool (on press).
CANCEL_EVENTS = frozenset({'ESC', 'RIGHTMOUSE'})


def is_navigation(event):
    """True for the view-navigation events a modal tool passes through."""
    return event.type in NAVIGATION_EVENTS


def is_confirm(event):
    """True when ``event`` presses Enter, numpad Enter or Space."""
    return event.type in CONFIRM_EVENTS and event.value == 'PRESS'


def is_cancel(event):
    """True when ``event`` presses Esc or the right mouse button."""
    return event.type in CANCEL_EVENTS and event.value == 'PRESS'


def in_viewport(context):
    """True when ``context`` is a 3D viewport's window region (it has region data)."""
    return context.area is not None and context.area.type == 'VIEW_3D' and context.region_data is not None


def mouse_to_plane(context, event, obj, layer, plane):
    """Drawing-plane point under the mouse, or None when the view ray misses the plane.

    Returns
    -------
    (2,) float64 array or None
        The point of ``layer``'s drawing plane ``plane`` hit by the view ray
        through ``event``'s mouse position in ``context``'s region.
    """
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


def preview_target(state):
    """(object, layer) a tool's ``preview`` state ``{'object', 'layer', ...}`` draws
    on, or (None, None) when there is no state or they are gone."""
    obj = bpy.data.objects.get(state["object"]) if state is not None else None
    layer = obj.data.layers.get(state["layer"]) if obj is not None and obj.type == 'GREASEPENCIL' else None
    return (obj, layer) if layer is not None else (None, None)


def draw_callback(geometry):
    """A POST_VIEW draw handler drawing ``geometry()`` -> (lines, points) with
    :func:`..viewport_draw.draw_geometry`; it never raises (a draw handler must not)."""
    def draw():
        try:
            region = bpy.context.region
            if region is not None:
                viewport_draw.draw_geometry(*geometry(), (region.width, region.height))
        except Exception:  # noqa: BLE001 - a draw handler must not raise
            pass
    return draw


class ModalTool:
    """Mixin of the modal viewport tools: the viewport check, the draw handler
    and modal handler added at the start and removed at the end, the overlay
    layers the tool draws live claimed from the overlay meanwhile, the status
    text, the mouse in the drawing plane (``self._obj``, ``self._layer``,
    ``self._plane``)."""

    #: What the tool does in the viewport, for "<label> <verb> in the 3D viewport".
    viewport_verb = "runs"
    #: Overlay layers (``ui.overlay.layer_name``) the tool draws itself while it runs:
    #: claimed for ``self._obj``/``self._layer`` by :meth:`_begin_modal`, released by :meth:`_end_modal`.
    overlay_claims = ()
    #: The module holding the tool's ``preview`` state (the tool's own module).
    _preview_module = __name__

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls._preview_module = cls.__module__

    def _require_viewport(self, context):
        """True in a 3D viewport; otherwise reports why the tool does not start."""
        if in_viewport(context):
            return True
        self.report({'ERROR'}, f"{self.bl_label} {self.viewport_verb} in the 3D viewport")
        return False

    def _begin_modal(self, context, draw):
        """Claim :attr:`overlay_claims`, add the tool's POST_VIEW draw handler ``draw``
        and the modal handler; the run is listed for :func:`release_all`."""
        if self.overlay_claims:
            overlay_claims.claim(self.bl_idname, self._obj.name, self._layer.name, self.overlay_claims)
        self._handle = bpy.types.SpaceView3D.draw_handler_add(draw, (), 'WINDOW', 'POST_VIEW')
        _RUNNING[id(self)] = self
        context.window_manager.modal_handler_add(self)

    def cancel(self, context):
        """Blender drops the running tool (its window closes, a file loads): the draw
        handler, the overlay claims, the tool's preview state and the status bar are
        given back. Nothing is stored (what a run stored before stays, one undo step)."""
        self._release()
        self._end_modal(context)

    def _release(self):
        """Remove the draw handler and the claims, forget the tool's module-level
        ``preview`` (each tool keeps one: see the module docstring); no context needed."""
        _RUNNING.pop(id(self), None)
        overlay_claims.release(self.bl_idname)
        handle, self._handle = getattr(self, "_handle", None), None
        if handle is not None:
            bpy.types.SpaceView3D.draw_handler_remove(handle, 'WINDOW')
        module = sys.modules.get(self._preview_module)
        if module is not None and getattr(module, "preview", None) is not None:
            module.preview = None

    def _set_status(self, context, text):
        """Show ``text`` in the status bar (None: Blender's own) and redraw the area."""
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        self._tag_redraw(context)

    def _tag_redraw(self, context):
        """Redraw the tool's area (when there is one)."""
        if context.area is not None:
            context.area.tag_redraw()

    def _end_modal(self, context):
        """Remove the draw handler, give the overlay its layers, the status bar and
        the header back, redraw."""
        _RUNNING.pop(id(self), None)
        overlay_claims.release(self.bl_idname)
        handle, self._handle = getattr(self, "_handle", None), None
        if handle is not None:
            bpy.types.SpaceView3D.draw_handler_remove(handle, 'WINDOW')
        if context is None:
            return
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        if context.area is not None:
            if hasattr(context.area, "header_text_set"):
                context.area.header_text_set(None)
            context.area.tag_redraw()

    def _abort(self, context, err):
        """End the run after an unexpected error ``err`` in the tool's own code: the
        tool's handlers and claims are given back (its ``_finish(cancelled=True)``,
        at least :meth:`_end_modal`), the error reported; returns {'CANCELLED'}."""
        try:
            self._finish(context, cancelled=True)
        except Exception:  # noqa: BLE001 - the run ends whatever happens
            pass
        self._end_modal(context)
        self.report({'ERROR'}, f"{self.bl_label} stopped: {err or type(err).__name__}")
        return {'CANCELLED'}

    def _navigate_or_finish(self, context, event):
        """{'PASS_THROUGH'} for view navigation, ``self._finish`` on cancel or
        confirm, None for any other event (the tool's own)."""
        if is_navigation(event):
            return {'PASS_THROUGH'}
        if is_cancel(event):
            return self._finish(context, cancelled=True)
        if is_confirm(event):
            return self._finish(context, cancelled=False)
        return None

    def _point(self, context, event):
        """Drawing-plane point under the mouse (:func:`mouse_to_plane`), or None."""
        return mouse_to_plane(context, event, self._obj, self._layer, self._plane)


#: The runs of modal tools between :meth:`ModalTool._begin_modal` and their end (by id).
_RUNNING = {}


def running():
    """The modal tool runs that still hold a draw handler (oldest first)."""
    return list(_RUNNING.values())


def release_all(*_args):
    """Give back what every running tool holds (draw handlers, overlay claims, previews):
    the ``load_pre`` backstop (:func:`..grease_pencil.handlers.subscribe_before_load`)
    for a tool Blender drops without calling its ``cancel``. Never raises."""
    for tool in running():
        try:
            tool._release()
        except Exception:  # noqa: BLE001 - a handler must not raise
            _RUNNING.pop(id(tool), None)


def register():
    handlers.subscribe_before_load(release_all)


def unregister():
    release_all()
    handlers.unsubscribe_before_load(release_all)


# -- a click's location (a toolbar tool's click on an operator that takes a point) --

def in_viewport_region(context):
    """True when ``context`` is a 3D viewport's main region (a tool's click, a key in
    the view), not its sidebar or header (a button)."""
    region = getattr(context, "region", None)
    return (region is not None and region.type == 'WINDOW' and getattr(context, "region_data", None) is not None
            and getattr(context.space_data, "type", None) == 'VIEW_3D')


def is_tool_click(context, event):
    """True when ``event`` (given to ``invoke``) is a left-button press in a 3D viewport's
    main region: a toolbar tool's click, which a drag or paint tool takes as its first
    press (a sidebar button, a shortcut or the search menu give no such press)."""
    return (getattr(event, "type", None) == 'LEFTMOUSE' and getattr(event, "value", None) == 'PRESS'
            and in_viewport_region(context))


class MouseLocationInvoke(utils.CursorLocationInvoke):
    """Mixin: ``invoke`` fills an unset ``location`` with the point under the mouse
    in the drawing plane when invoked in a 3D viewport (a toolbar tool's click),
    else (a sidebar button, the search menu) with the 3D cursor."""

    def invoke(self, context, event):
        if self.properties.is_property_set("location") or not in_viewport_region(context):
            return utils.CursorLocationInvoke.invoke(self, context, event)
        obj = utils.gp_object(context)
        name = utils.animated_layer_name(obj)
        try:
            if name is None:
                raise utils.OperatorInputError("the active layer is not animated; use Animate Layer first")
            plane = session.get_model(obj, name).plane
            point = mouse_to_plane(context, event, obj, obj.data.layers[name], plane)
            if point is None:
                raise utils.OperatorInputError("the view looks along the drawing plane: turn the view "
                                               "to click on it")
        except TransientError as err:
            return utils.cancel(self, err)
        self.location = tuple(point)
        return self.execute(context)
