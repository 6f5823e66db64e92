# SPDX-License-Identifier: GPL-3.0-or-later
"""Toolbar tools of the 3D viewport (``bpy.utils.register_tool``): Pick
Embedding, Add Constraint, Edit Trajectory, Edit Spacing, Warp Lattice, Edit
Cells, in the Grease Pencil edit and draw modes.

Each tool only dispatches: its keymap invokes one ``transient.*`` operator by
its ``bl_idname`` on a left click in the viewport (the operator reads the
mouse, or runs its own modal tool from there). A tool whose operator is not
registered (an older build of the add-on) is left out, so registration never
depends on every operator existing. The context modes are the same names in
Blender 5.0 and 5.3 (``EDIT_GREASE_PENCIL``, ``PAINT_GREASE_PENCIL``); only
the draw mode's *keymap* was renamed (see :mod:`.keymaps`).
"""

import bpy

#: Tool context modes (Grease Pencil v3 edit and draw modes, Blender 5.0 and later).
MODES = ('EDIT_GREASE_PENCIL', 'PAINT_GREASE_PENCIL')

#: (id suffix, label, operator bl_idname, icon, description, operator properties shown
#: in the tool's header), in toolbar order. A click runs the operator with those
#: properties as the tool holds them.
TOOLS = (
    ("pick_embedding", "Pick Embedding", "transient.pick_embedding", "ops.generic.select",
     "Click an embedding's lattice to make it the active one; click again at the same "
     "place to cycle through overlapping ones", ()),
    ("add_constraint", "Add Constraint", "transient.add_constraint", "ops.generic.cursor",
     "Click a point of the active embedding to constrain it: its trajectory "
     "becomes an editable curve; with Follow it follows the embedding under it", ("follow",)),
    ("edit_trajectory", "Edit Trajectory", "transient.edit_trajectory", "ops.gpencil.primitive_curve",
     "Drag the Bézier handles of the active constraint's trajectory; the inbetweens follow",
     ("aligned",)),
    ("edit_spacing", "Edit Spacing", "transient.edit_spacing", "ops.sequencer.retime",
     "Drag the ticks of the active embedding's spacing chart, drawn beside it", ("all_embeddings",)),
    ("warp_lattice", "Warp Lattice", "transient.warp_lattice", "ops.gpencil.edit_bend",
     "Warp the active embedding's next key lattice: drag points, G/R/S, Enter confirms; "
     "with Glide the strokes glide onto the next key drawing", ("glide", "use_selection", "rigidity")),
    ("edit_cells", "Edit Cells", "transient.edit_cells", "ops.generic.select_paint",
     "Paint lattice cells of the active embedding: add, remove (not where strokes are) or "
     "fill holes", ("mode",)),
)

#: Tool classes registered by :func:`register` (removed by :func:`unregister`).
_registered = []


def operator_exists(idname):
    """True when the operator ``category.name`` is registered."""
    category, _, name = idname.partition(".")
    return getattr(bpy.types, f"{category.upper()}_OT_{name}", None) is not None


def _settings_drawer(operator, names):
    """The tool's ``draw_settings``: ``names`` of the operator's properties as the tool holds them."""
    def draw_settings(context, layout, tool):
        props = tool.operator_properties(operator)
        for name in names:
            layout.prop(props, name)
    return staticmethod(draw_settings)


def tool_class(suffix, label, operator, icon, description, settings, mode):
    """A ``WorkSpaceTool`` subclass for ``mode`` whose left click invokes ``operator``."""
    attrs = {
        "__doc__": description,
        "bl_space_type": 'VIEW_3D',
        "bl_context_mode": mode,
        "bl_idname": f"transient.{suffix}_tool",
        "bl_label": label,
        "bl_description": description,
        "bl_icon": icon,
        "bl_widget": None,
        "bl_keymap": ((operator, {"type": 'LEFTMOUSE', "value": 'PRESS'}, None),),
    }
    if settings:
        attrs["draw_settings"] = _settings_drawer(operator, settings)
    return type(f"TRANSIENT_TL_{suffix}_{mode.lower()}", (bpy.types.WorkSpaceTool,), attrs)


def register():
    for mode in MODES:
        first = True
        for cls in (tool_class(*spec, mode) for spec in TOOLS if operator_exists(spec[2])):
            # one group after the built-in tools, a separator before it
            bpy.utils.register_tool(cls, separator=first, group=False)
            _registered.append(cls)
            first = False


def unregister():
    while _registered:
        cls = _registered.pop()
        try:
            bpy.utils.unregister_tool(cls)
        except (ValueError, RuntimeError, KeyError):
            pass  # already gone (the tool system was reset first)
