# SPDX-License-Identifier: GPL-3.0-or-later
"""The embedding list: a UIList over rows copied from the model.

A UIList shows an RNA collection, and the embeddings live in the model, so
``WindowManager.transient_ui.embeddings`` holds one row per embedding shown
at the current frame on the active object's active animated layer (sorted by
id, the order the *active embedding* index counts in). :func:`refresh`
rewrites the rows when they differ; it runs from the handlers below (frame
change, depsgraph update, undo/redo, file load), never from ``draw``.
"""

import bpy

from ..core.errors import TransientError
from ..grease_pencil import display, handlers, session
from ..grease_pencil import active as gp_active

KIND_LETTERS = {"START": "S", "BREAKDOWN": "B", "END": "E"}


def _active_model(obj):
    """The model of the active object's active animated layer, or None (never raises)."""
    try:
        return gp_active.active_model(obj)
    except TransientError:
        return None


def rows(obj, frame, model=False):
    """[(eid, colour, strokes, segment, fade, kinds)] of the embeddings shown at ``frame``
    (``model``: that of the active animated layer when the caller already has it)."""
    if model is False:
        model = _active_model(obj)
    if model is None:
        return []
    return list(_rows(gp_active.shown_embeddings(model, frame))[0])


def _rows(shown):
    """(rows, rows rounded) of ``shown`` [(embedding, segment)]: an embedding never
    changes, so the rows of the embeddings and segments shown last are kept (a
    frame change within an interval shows the same ones, ~15 us a frame). Only
    the last: the entry keeps its embeddings alive (their ids stay theirs), and
    with them their carriers and factorizations, which undo states would
    otherwise have let go (64 entries added ~0.7 MB to every undo step of Set
    Spacing at 128 keys)."""
    key = tuple((id(e), s) for e, s in shown)
    hit = _ROWS.get(key)
    if hit is not None:
        return hit[1], hit[2]
    out = []
    for e, s in shown:
        kinds = " ".join(f"{KIND_LETTERS.get(k.kind, '?')}{k.frame}" for k in e.keys)
        out.append((e.id, tuple(e.color), e.keys[s].strokes.n_strokes, s, e.segments[s].fade, kinds))
    out = tuple(out)
    rounded = [(r[0], tuple(round(c, 6) for c in r[1])) + r[2:] for r in out]
    _ROWS.clear()
    _ROWS[key] = (tuple(e for e, _ in shown), out, rounded)
    return out, rounded


#: {((id(embedding), segment), ...): (the embeddings, rows, rows rounded)} of :func:`_rows`'s
#: last call (one entry).
_ROWS = {}


def _follow_active(obj, model, frame):
    """The list position follows the active embedding (an identity) across frames."""
    if model is None:
        return
    try:
        gp_active.follow_active_row(obj, model, frame)
    except (TransientError, AttributeError, RuntimeError):
        pass


def _current(collection):
    return [(r.eid, tuple(round(c, 6) for c in r.color), r.n_strokes, r.segment, r.fade, r.kinds)
            for r in collection]


def refresh(context=None):
    """Bring the rows in line with the active object and frame; True if rewritten."""
    context = context or bpy.context
    wm = getattr(context, "window_manager", None)
    ui = getattr(wm, "transient_ui", None) if wm is not None else None
    scene = getattr(context, "scene", None)
    if ui is None or scene is None:
        return False
    obj = gp_active.gp_object(context)
    model = _active_model(obj)          # the layer resolved once for both (~0.2 ms a frame)
    _follow_active(obj, model, scene.frame_current)
    want, rounded = _rows(gp_active.shown_embeddings(model, scene.frame_current)) if model is not None \
        else ((), [])
    pointer = ui.as_pointer()
    if _LAST.get(pointer) == rounded and len(ui.embeddings) == len(rounded):
        return False          # the rows this found or wrote last (only it writes them)
    _LAST.clear()
    if _current(ui.embeddings) != rounded:
        ui.embeddings.clear()
        for eid, color, n, s, fade, kinds in want:
            item = ui.embeddings.add()
            item["rgb"] = color
            item.eid, item.n_strokes, item.segment, item.fade, item.kinds = eid, n, s, fade, kinds
        if _current(ui.embeddings) == rounded:      # as read back (colours stored as float32)
            _LAST[pointer] = rounded
        return True
    _LAST[pointer] = rounded
    return False


#: {rows' owner pointer: the rows (rounded) :func:`refresh` last found or wrote there}:
#: a frame change showing the same embeddings reads none of them back (~25 us a
#: frame); forgotten before a file loads (another window manager, maybe at that address).
_LAST = {}


def forget():
    """Forget the rows last seen (a file loads: its window manager replaces this one)."""
    _LAST.clear()
    _ROWS.clear()


def _on_change():
    try:
        refresh()
    except Exception:  # noqa: BLE001 - called from handlers: must not raise into Blender
        pass


class TRANSIENT_UL_embeddings(bpy.types.UIList):
    """Embeddings shown at the current frame: colour, id, strokes, fade, keys."""

    bl_idname = "TRANSIENT_UL_embeddings"

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        swatch = row.row()
        swatch.ui_units_x = 1.2
        swatch.prop(item, "color", text="")
        row.label(text=f"Embedding {item.eid}")
        row.label(text=f"{item.n_strokes} strokes", icon='STROKE')
        fade_icon = {'IN': 'TRIA_UP', 'OUT': 'TRIA_DOWN'}.get(item.fade, 'BLANK1')
        row.label(text=item.kinds, icon=fade_icon)
        hidden = item.eid in _hidden(context)
        op = row.operator("transient.set_embedding_display", text="", emboss=False,
                          icon='HIDE_ON' if hidden else 'HIDE_OFF')
        op.mode, op.embedding = ('SHOW' if hidden else 'HIDE'), item.eid


def _hidden(context):
    """Ids of the embeddings the inbetweens leave out (hide / solo) on the active layer."""
    obj = gp_active.gp_object(context)
    name = gp_active.animated_layer_name(obj) if obj is not None else None
    if name is None:
        return set()
    try:
        model = session.get_model(obj, name)
        hidden, solo = display.embedding_display(obj, name)
    except TransientError:
        return set()
    ids = {e.id for e in model.embeddings}
    return ids - {solo} if solo in ids else set(hidden)


classes = (
    TRANSIENT_UL_embeddings,
)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    handlers.subscribe(_on_change)
    handlers.subscribe_before_load(forget)


def unregister():
    handlers.unsubscribe(_on_change)
    handlers.unsubscribe_before_load(forget)
    forget()
    _unregister_classes()
