# SPDX-License-Identifier: GPL-3.0-or-later
"""Properties the interface keeps: tool settings, the active embedding, list rows.

- ``Scene.transient_settings`` (:class:`TRANSIENT_PG_settings`): the settings
  the sidebar's buttons pass to operators (registration, spacing, trace) and
  the overlay switches. Saved with the file, like ``tool_settings``.
- ``Object.transient_state`` (:class:`TRANSIENT_PG_object`): the *active
  embedding* of a Grease Pencil object, an index among the embeddings shown
  at the current frame (sorted by id), like ``active_material_index``.
  ``transient.shift``, ``set_spacing``, ``set_fade``, ``add_constraint``,
  ``remove_constraint``, ``warp_lattice`` and ``trace`` act on it.
- ``WindowManager.transient_ui`` (:class:`TRANSIENT_PG_ui`): rows of the
  embedding list, a copy of what the model holds (a UIList can only show an
  RNA collection). Runtime only: never saved, refreshed by
  :mod:`.embedding_list`.
"""

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       FloatVectorProperty, IntProperty, PointerProperty, StringProperty)

PREALIGN_ITEMS = (
    ('NONE', "None", "Local registration only (as in the paper)"),
    ('RIGID', "Rigid", "Global rigid alignment before the local registration"),
    ('SIMILARITY', "Similarity", "Global rigid alignment with uniform scale before the local registration"),
    ('AUTO', "Auto", "Rigid, or with uniform scale when the scale lowers the mean distance by 10% or more "
                     "(a destination drawn at another size)"),
)
#: What the Pre-alignment options say when the mouse rests on them.
PREALIGN_DESCRIPTION = ("Global alignment before the local registration. Auto (the default) tries "
                        "rigid and with uniform scale and keeps the scale only when it lowers the "
                        "mean distance by 10% or more")
COPY_ITEMS = (
    ('DESTINATION', "Destination", "The end key holds the destination strokes (the next key drawing)"),
    ('FORWARD', "Forward", "The end key holds the forward strokes carried by the registered lattice"),
)
SPACING_ITEMS = (
    ('LINEAR', "Linear", "Even spacing"),
    ('EASE_IN', "Ease In", "Slow out of the start key, accelerating"),
    ('EASE_OUT', "Ease Out", "Decelerating into the end key"),
    ('EASE_IN_OUT', "Ease In-Out", "Slow at both keys"),
    ('HALVES_START', "Halves to Start", "Each drawing halfway to the previous one, bunched toward the start key"),
    ('HALVES_END', "Halves to End", "Each drawing halfway to the next one, bunched toward the end key"),
)
FADE_ITEMS = (
    ('NONE', "None", "Cross-fade forward and backward strokes"),
    ('IN', "Fade In", "The strokes appear at the rate of the interpolation"),
    ('OUT', "Fade Out", "The strokes disappear at the rate of the interpolation"),
)
TRACE_ITEMS = (
    ('BREAKDOWN', "Breakdown", "The traced strokes become a breakdown: the embedding goes on"),
    ('NEW_EMBEDDING', "New Embedding", "The traced strokes end this embedding and start a new one"),
)
PLANE_ITEMS = (
    ('FRONT', "Front (X-Z)", "Grease Pencil's front plane"),
    ('SIDE', "Side (Y-Z)", "The right-view plane"),
    ('TOP', "Top (X-Y)", "The top-view plane"),
)


class TRANSIENT_PG_settings(bpy.types.PropertyGroup):
    """Scene-wide settings of the Transient sidebar."""

    use_selection: BoolProperty(
        name="Selected Destination",
        description="Register onto the selected strokes of the next key drawing "
                    "(all strokes when none is selected)",
        default=True)
    rigidity: IntProperty(
        name="Rigidity",
        description="Regularize repetitions N_r (more is more rigid)",
        default=10, min=0, soft_max=50)
    prealign: EnumProperty(name="Pre-alignment", items=PREALIGN_ITEMS, default='AUTO',
                           description=PREALIGN_DESCRIPTION)
    copy: EnumProperty(name="End Key Strokes", items=COPY_ITEMS, default='DESTINATION',
                       description="What the end key holds after registration")
    all_embeddings: BoolProperty(
        name="All Embeddings",
        description="Register every embedding keyed at the interval start (else the active one)",
        default=True)

    spacing_preset: EnumProperty(name="Spacing", items=SPACING_ITEMS, default='LINEAR',
                                 description="Spacing preset of the active embedding's segment")
    spacing_strength: FloatProperty(name="Strength", default=1.0, min=0.0, max=4.0,
                                    description="Strength of the spacing preset (0 is linear)")

    trace_mode: EnumProperty(name="Trace", items=TRACE_ITEMS, default='BREAKDOWN',
                             description="What the traced strokes become")
    trace_length: IntProperty(name="Length", default=0, min=0,
                              description="Frames of the traced interval (0: the length of the last one)")

    show_lattice: BoolProperty(name="Lattices", default=False,
                               description="Draw each shown embedding's lattice in its colour")
    show_onion: BoolProperty(name="Onion Skin", default=False,
                             description="Draw the inbetweens of neighbouring frames as thin lines")
    onion_frames: IntProperty(name="Frames", default=2, min=1, max=10,
                              description="Inbetweens drawn before and after the current frame")
    onion_opacity: FloatProperty(name="Opacity", default=0.35, min=0.0, max=1.0, subtype='FACTOR',
                                 description="Opacity of the nearest onion skin")


class TRANSIENT_PG_object(bpy.types.PropertyGroup):
    """Per-object interface state."""

    active_embedding: IntProperty(
        name="Active Embedding",
        description="Index of the active embedding among those shown at the current frame",
        default=0, min=0)


def _row_color(item):
    return tuple(item.get("rgb", (0.0, 0.0, 0.0)))


class TRANSIENT_PG_embedding_item(bpy.types.PropertyGroup):
    """One row of the embedding list (a copy of the model; never edited by hand)."""

    eid: IntProperty(name="Id")
    # Read-only in the interface: the swatch shows the model's colour (set as item["rgb"]).
    color: FloatVectorProperty(name="Colour", subtype='COLOR', size=3, min=0.0, max=1.0,
                               get=_row_color, description="Display colour of the embedding")
    n_strokes: IntProperty(name="Strokes")
    segment: IntProperty(name="Segment")
    fade: StringProperty(name="Fade")
    kinds: StringProperty(name="Keys", description="Kinds of the embedding's keys")


class TRANSIENT_PG_ui(bpy.types.PropertyGroup):
    """Runtime rows of the embedding list."""

    embeddings: CollectionProperty(type=TRANSIENT_PG_embedding_item)


classes = (
    TRANSIENT_PG_settings,
    TRANSIENT_PG_object,
    TRANSIENT_PG_embedding_item,
    TRANSIENT_PG_ui,
)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Scene.transient_settings = PointerProperty(type=TRANSIENT_PG_settings)
    bpy.types.Object.transient_state = PointerProperty(type=TRANSIENT_PG_object)
    bpy.types.WindowManager.transient_ui = PointerProperty(type=TRANSIENT_PG_ui)


def unregister():
    del bpy.types.WindowManager.transient_ui
    del bpy.types.Object.transient_state
    del bpy.types.Scene.transient_settings
    _unregister_classes()
