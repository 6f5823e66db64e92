# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
import numpy as np
from bpy.props import BoolProperty, FloatVectorProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import modal, utils

#: The trajectory edit in progress (one at a time), drawn by the operator's own
#: draw handler: {'object', 'layer', 'plane', 'cp' (n_seg, 4, 2), 'others'
#: [(2,) key, (2,) handle], 'color', 'drag'} or None.
preview = None

#: A press this close to a handle (in lattice cells, or in fractions of the
#: trajectory's length when that is larger) picks it.
PICK_CELLS = 0.75
PICK_LENGTH = 0.08


def preview_geometry():
    """(lines, points) of the edit in progress for :func:`..viewport_draw.draw_geometry`."""
    state = preview
    obj, layer = modal.preview_target(state)
    if layer is None:
        return [], []
    cp = np.asarray(state["cp"], dtype=np.float64)
    u = np.linspace(0.0, 1.0, 33)[:, None]
    w = np.concatenate([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u * u * (1 - u), u ** 3], axis=1)
    curve = np.concatenate([w @ seg for seg in cp])
    pairs = np.stack([curve[:-1], curve[1:]], axis=1).reshape(-1, 2)
    handles = [cp[0, 0], cp[0, 1], cp[-1, 3], cp[-1, 2]]
    handles += [p for pair in state["others"] for p in pair]
    to_world = lambda pts: utils.plane_to_world(obj, layer, state["plane"], np.reshape(pts, (-1, 2))).astype(np.float32)  # noqa: E731
    lines = [(tuple(state["color"]) + (1.0,), to_world(pairs), 2.0),
             ((1.0, 1.0, 1.0, 0.9), to_world(handles), 1.5)]
    points = [((1.0, 1.0, 1.0, 1.0), to_world([cp[0, 1], cp[-1, 2]]), 9.0),
              ((1.0, 0.6, 0.1, 1.0), to_world([cp[0, 0], cp[-1, 3]]), 7.0)]
    others = [pair[1] for pair in state["others"]]
    if others:
        points.append(((0.7, 0.7, 0.7, 1.0), to_world(others), 6.0))
    return lines, points


#: The operator's POST_VIEW draw handler (never raises).
_draw_preview = modal.draw_callback(lambda: preview_geometry())


class TRANSIENT_OT_edit_trajectory(modal.ModalTool, utils.AnimatedLayerOperator, bpy.types.Operator):
    """Drag the Bézier handles of the active constraint's trajectory at the current
    frame (its endpoints stay); the inbetweens follow while dragging. Release
    confirms, right-click or Esc cancels, A toggles aligned/free handles"""
    bl_idname = "transient.edit_trajectory"
    bl_label = "Edit Trajectory"
    bl_options = {'REGISTER', 'UNDO', 'BLOCKING'}
    #: It draws the trajectory being edited and its handles itself.
    overlay_claims = ("trajectories",)

    start_handle: FloatVectorProperty(name="Start Handle", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                      description="New position of the handle at the segment's first key "
                                                  "(drawing plane)")
    end_handle: FloatVectorProperty(name="End Handle", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                                    description="New position of the handle at the segment's last key "
                                                "(drawing plane)")
    aligned: BoolProperty(name="Aligned", default=True,
                          description="Keep the trajectory G1 where it meets another at a key (a "
                                      "breakdown or a chain) by turning the opposite handle")

    # -- the edit (also what a script or the redo panel runs) -------------------------
    def execute(self, context):
        sh = self.start_handle if self.properties.is_property_set("start_handle") else None
        eh = self.end_handle if self.properties.is_property_set("end_handle") else None
        return self._apply(context, sh, eh)

    def _handles(self, e, sh, eh):
        size = utils.drawing_size(e.keys[0].V)
        sh = None if sh is None else utils.plane_vector(sh, "the start handle", size)
        eh = None if eh is None else utils.plane_vector(eh, "the end handle", size)
        if sh is None and eh is None:
            raise utils.OperatorInputError("nothing to edit: give a start handle or an end handle")
        return sh, eh

    def _apply(self, context, sh, eh):
        try:
            obj, name, _, e, s, c, _ = tu.active_constraint(context)
            sh, eh = self._handles(e, sh, eh)
            session.edit_model(obj, name, lambda m: m.set_handles(e.id, c.id, s, sh, eh, aligned=self.aligned))
        except TransientError as err:
            return utils.cancel(self, err)
        follows = ("" if c.leader is None else
                   f"; it follows embedding {c.leader[0]}, so this path shows only where that one ends")
        self.report({'INFO'}, f"Embedding {e.id}: edited the trajectory of constraint {c.id} "
                              f"(frames {e.keys[s].frame}..{e.keys[s + 1].frame}){follows}")
        return {'FINISHED'}

    # -- interactive --------------------------------------------------------------
    def invoke(self, context, event):
        if not self._require_viewport(context):
            return {'CANCELLED'}
        try:
            obj, name, model, e, s, c, _ = tu.active_constraint(context)
        except TransientError as err:
            return utils.cancel(self, err)
        self._obj, self._name, self._layer = obj, name, obj.data.layers[name]
        self._plane, self._model = model.plane, model
        self._eid, self._cid, self._segment = e.id, c.id, s
        cp = c.trajectories[s].control_points
        self._cp0 = np.array(cp)
        self._handles_now = {"start": None, "end": None}
        self._drag = None
        length = c.trajectories[s].length
        self._pick = max(PICK_CELLS * e.lattice.cell_size, PICK_LENGTH * length)
        global preview
        preview = {"object": obj.name, "layer": name, "plane": self._plane, "cp": self._cp0,
                   "others": self._others(model), "color": e.color, "drag": None}
        self._begin_modal(context, _draw_preview)
        self._status(context)
        if getattr(event, "type", None) == 'LEFTMOUSE' and getattr(event, "value", None) == 'PRESS':
            self._press(self._point(context, event))
        return {'RUNNING_MODAL'}

    def _others(self, model):
        """[(key point, opposite handle)] of the trajectories meeting this one at its keys."""
        inc, out = model.trajectory_neighbours(self._eid, self._cid, self._segment)
        pairs = []
        for eid, cid, s in inc + out:
            cp = model.embedding(eid).constraint(cid).trajectories[s].control_points
            pairs.append((cp[-1, 3], cp[-1, 2]) if (eid, cid, s) in inc else (cp[0, 0], cp[0, 1]))
        return pairs

    def _status(self, context):
        kind = "aligned" if self.aligned else "free"
        self._set_status(context, f"Edit Trajectory ({kind} handles): drag a handle, release to confirm, "
                                  "A aligned/free, Esc/right-click cancel")

    def _press(self, point):
        if point is None:
            return
        cp = self._cp0 if preview is None else np.asarray(preview["cp"])
        d = {"start": np.hypot(*(cp[0, 1] - point)), "end": np.hypot(*(cp[-1, 2] - point))}
        which = min(d, key=d.get)
        if d[which] > self._pick:
            self.report({'WARNING'}, "Press on a handle of the trajectory to drag it")
            return
        self._drag = which
        handle = cp[0, 1] if which == "start" else cp[-1, 2]
        self._offset = handle - point        # the handle keeps its offset from the mouse

    def _candidate(self):
        """The model with the handles as dragged (not stored), or None when refused."""
        m = self._model.copy()
        sh, eh = self._handles_now["start"], self._handles_now["end"]
        m.set_handles(self._eid, self._cid, self._segment, sh, eh, aligned=self.aligned)
        return m

    def _move(self, context, point):
        self._handles_now[self._drag] = tuple(point + self._offset)
        try:
            m = self._candidate()
        except TransientError as err:
            self.report({'WARNING'}, str(err))
            return
        session.preview_model(self._obj, self._name, m)
        if preview is not None:
            preview["cp"] = np.array(m.embedding(self._eid).constraint(self._cid)
                                     .trajectories[self._segment].control_points)
            preview["others"] = self._others(m)
        self._tag_redraw(context)

    def _finish(self, context, cancelled):
        global preview
        preview = None
        self._end_modal(context)
        moved = {k: v for k, v in self._handles_now.items() if v is not None}
        if cancelled or not moved:
            try:
                session.refresh(self._obj, self._name)     # the stored inbetweens, exactly
            except TransientError:
                pass
            return {'CANCELLED'}
        # one store, one undo step; the redo panel repeats it from the properties
        if "start" in moved:
            self.start_handle = moved["start"]
        if "end" in moved:
            self.end_handle = moved["end"]
        result = self._apply(context, moved.get("start"), moved.get("end"))
        if result != {'FINISHED'}:
            try:
                session.refresh(self._obj, self._name)
            except TransientError:
                pass
        return result

    def modal(self, context, event):
        try:
            return self._modal(context, event)
        except Exception as err:  # noqa: BLE001 - a failing run gives the viewport back
            return self._abort(context, err)

    def _modal(self, context, event):
        result = self._navigate_or_finish(context, event)
        if result is not None:
            return result
        if event.type == 'A' and event.value == 'PRESS':   # not a confirm or cancel key
            self.aligned = not self.aligned
            self._status(context)
            return {'RUNNING_MODAL'}
        point = self._point(context, event)
        if event.type == 'LEFTMOUSE' and event.value == 'PRESS':
            self._press(point)
            return {'RUNNING_MODAL'}
        if event.type == 'LEFTMOUSE' and event.value == 'RELEASE' and self._drag is not None:
            if point is not None:
                self._move(context, point)
            self._drag = None
            return self._finish(context, cancelled=False)
        if event.type == 'MOUSEMOVE' and self._drag is not None and point is not None:
            self._move(context, point)
        return {'RUNNING_MODAL'}
