# SPDX-License-Identifier: GPL-3.0-or-later
"""Dope sheet entries (Grease Pencil mode): the Key menu and the context menu."""

import bpy

from ..grease_pencil import active as gp_active


class DOPESHEET_MT_transient(bpy.types.Menu):
    """Transient Embeddings: edit the intervals of the active animated layer"""
    bl_idname = "DOPESHEET_MT_transient"
    bl_label = "Transient Embeddings"

    def draw(self, context):
        layout = self.layout
        layout.operator("transient.split_interval", text="Insert Breakdown").make_end_keys = False
        layout.operator("transient.split_interval", text="Split Interval (New Embeddings)").make_end_keys = True
        layout.operator("transient.remove_interval", text="Remove Interval")
        layout.separator()
        layout.operator("transient.sync_dopesheet")


def _grease_pencil_mode(context):
    space = context.space_data
    return space is not None and getattr(space, "mode", None) == 'GPENCIL'


def draw_entries(self, context):
    """Appended to DOPESHEET_MT_key and DOPESHEET_MT_context_menu."""
    if not _grease_pencil_mode(context):
        return
    obj = gp_active.gp_object(context)
    if obj is None or gp_active.animated_layer_name(obj) is None:
        return
    layout = self.layout
    layout.separator()
    layout.menu("DOPESHEET_MT_transient")


MENUS = ("DOPESHEET_MT_key", "DOPESHEET_MT_context_menu")

classes = (
    DOPESHEET_MT_transient,
)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    for name in MENUS:
        getattr(bpy.types, name).append(draw_entries)


def unregister():
    for name in reversed(MENUS):
        getattr(bpy.types, name).remove(draw_entries)
    _unregister_classes()
