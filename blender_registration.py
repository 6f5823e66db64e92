# SPDX-License-Identifier: GPL-3.0-or-later
"""Registers every Blender-facing module in order, unregisters in mirror order."""

from . import cli, operators, preferences, ui
from .grease_pencil import active, handlers

#: Registration order: the preferences (everything reads them), what is active
#: on an object (operators and the interface read it), the data side's
#: handlers, the operators, the interface (which refers to operators), the CLI
#: command.
MODULES = (preferences, active, handlers, operators, ui, cli)


def register():
    for module in MODULES:
        module.register()


def unregister():
    for module in reversed(MODULES):
        module.unregister()
