# SPDX-License-Identifier: GPL-3.0-or-later
"""The interface: properties, sidebar panels, the embedding list,
dope sheet menus, the viewport overlay, keymaps and toolbar tools.

Interface code only draws and dispatches to ``transient.*`` operators.
"""

from . import embedding_list, keymaps, menus, overlay, panels, properties, tools

#: Registered in this order, unregistered in the reverse one.
_MODULES = (properties, embedding_list, panels, menus, overlay, keymaps, tools)


def register():
    for module in _MODULES:
        module.register()


def unregister():
    for module in reversed(_MODULES):
        module.unregister()
