# SPDX-License-Identifier: GPL-3.0-or-later
"""A stand-in for a Blender operator instance, so a modal tool's ``invoke`` and
``modal`` run headless with synthetic events (no bpy import: the Blender tests'
``harness`` and ``tools/manual_pictures.py`` both drive the real tools with it)."""

import types


class FakeOperator:
    """Stands in for an operator instance so its ``invoke``/``modal`` can run headless.

    ``props`` become attributes and count as set by the caller
    (``self.properties.is_property_set``; clear ``_set`` for "not set");
    unknown attributes resolve to the operator class's functions bound to
    this object; ``report`` calls are kept in ``reports`` as (set(kind), message).
    """

    def __init__(self, cls, **props):
        self._cls, self.reports = cls, []
        self._set = set(props)
        for k, v in props.items():
            setattr(self, k, v)
        self.properties = types.SimpleNamespace(is_property_set=lambda name: name in self._set)

    def report(self, kind, message):
        self.reports.append((set(kind), message))

    def __getattr__(self, name):
        attr = getattr(self._cls, name)
        return types.MethodType(attr, self) if isinstance(attr, types.FunctionType) else attr


class FakeCollection(list):
    """Stands in for an operator's CollectionProperty: ``add()`` appends an item
    holding ``defaults`` as attributes; ``clear()`` and ``remove(i)`` as Blender's."""

    def __init__(self, defaults=()):
        super().__init__()
        self._defaults = dict(defaults)

    def add(self):
        item = types.SimpleNamespace(**self._defaults)
        self.append(item)
        return item

    def clear(self):
        del self[:]

    def remove(self, i):
        del self[i]
