# SPDX-License-Identifier: GPL-3.0-or-later
"""Add-on preferences: defaults of new animations, registration and preview.

A root module (as node_wrangler keeps ``preferences.py``): the data side,
the operators and the interface all read it through :func:`get`; none owns it.
"""

import bpy
from bpy.props import FloatProperty, IntProperty

#: The add-on's module name: ``transient_embeddings`` in a checkout,
#: ``bl_ext.<repository>.transient_embeddings`` once installed as an extension.
ADDON_ID = __package__


class TRANSIENT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    default_cell_size: FloatProperty(
        name="Default Cell Size",
        description="Lattice cell size of new animations, in drawing-plane units "
                    "(0: chosen from each drawing's size)",
        default=0.0, min=0.0, soft_max=1.0, precision=3, subtype='DISTANCE')
    default_rigidity: IntProperty(
        name="Default Rigidity",
        description="Regularize repetitions N_r of a pose-to-pose registration (more is more "
                    "rigid): the sidebar's Rigidity until a scene sets its own, and Register "
                    "run from a menu or search",
        default=10, min=0, soft_max=50, max=200)
    source_dim: FloatProperty(
        name="Preview Dimming",
        description="Opacity of the source key drawings while the inbetween preview is on",
        default=0.25, min=0.0, max=1.0, subtype='FACTOR')

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        col = layout.column()
        col.prop(self, "default_cell_size")
        col.prop(self, "default_rigidity")
        col.prop(self, "source_dim")


class _Defaults:
    """The preference defaults, for when the add-on entry is absent (scripts, tests)."""

    def __getattr__(self, name):
        prop = TRANSIENT_AP_preferences.bl_rna.properties.get(name) if hasattr(
            TRANSIENT_AP_preferences, "bl_rna") else None
        if prop is None:
            raise AttributeError(name)
        return prop.default


def get(context=None):
    """The add-on preferences, or their defaults when the add-on is not enabled
    through Blender's add-on manager (the package's register() called directly)."""
    prefs = (context or bpy.context).preferences
    addon = prefs.addons.get(ADDON_ID) if prefs is not None else None
    if addon is not None and addon.preferences is not None:
        return addon.preferences
    return _Defaults()


classes = (
    TRANSIENT_AP_preferences,
)


register, unregister = bpy.utils.register_classes_factory(classes)
