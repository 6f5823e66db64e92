# SPDX-License-Identifier: GPL-3.0-or-later
"""docs/operators.md: the reference of every ``transient.*`` operator, generated.

What each entry says comes from the code, never from a hand-kept list:

- label, tooltip, options and every property (type, default, range,
  description, enum items) from the registered operators' RNA;
- where the operator is in the interface from the source of every module of
  ``ui/``: the ``draw`` of each panel and menu and the ``draw_item`` of each
  list (read with :mod:`ast`, following the helpers they call, so a button
  drawn only in some states is found too, with the properties it sets), the
  toolbar tools (``ui.tools.TOOLS``) and the keymap entries.

Regenerate with ``make operators-doc``; ``--check`` exits 1 when the committed
file differs (``tests/blender/test_operators_doc.py`` runs the same check)::

    .venv/py3.13-bpy5.3.0/bin/python tools/operators_doc.py [--check] [PATH]

The text is the same on every supported Blender (nothing in it depends on
the bpy version: floats are printed to 6 significant digits, the
float32 storage of RNA taken out).
"""

import ast
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DOC = os.path.join(ROOT, "docs", "operators.md")
sys.path.insert(0, HERE)

#: RNA limits that mean "no bound".
INT_LIMIT = 2 ** 31 - 1
FLOAT_LIMIT = 3.0e38
#: Readable names of the tools' context modes.
MODE_NAMES = {'EDIT_GREASE_PENCIL': "Edit", 'PAINT_GREASE_PENCIL': "Draw"}

HEADER = """\
# Operator reference

Every operator of the extension, as Blender registers it. **Generated** by
`make operators-doc` (`tools/operators_doc.py`) from the operators' RNA and
the source of `ui/`: do not edit by hand; `tests/blender/test_operators_doc.py`
fails when this file differs from what the code generates.

From a script every operator is `bpy.ops.transient.<name>(...)` with its
properties as keyword arguments; it acts on the active Grease Pencil object's
active layer (and, where it says so, on its *active embedding*: see the
[manual](manual.md)). A property marked *hidden* is not shown in the redo
panel; *not remembered* (`SKIP_SAVE`) means a new run starts from the
default instead of the last value used. A button that sets a property is
listed with the value it passes ("the panel's *Rigidity*": the field drawn
above it). The engine's Python API (`core/`) is in [api.md](api.md).
"""


# -- numbers and values ------------------------------------------------------------------

def fmt_number(value, kind):
    if kind == 'INT' or isinstance(value, bool):
        return str(int(value)) if not isinstance(value, bool) else str(value)
    text = f"{float(value):.6g}"
    return text if text != "-0" else "0"


def fmt_default(prop):
    kind = prop.type
    if kind == 'ENUM':
        if prop.is_enum_flag:
            return "{" + ", ".join(f"'{v}'" for v in sorted(prop.default_flag)) + "}"
        return f"'{prop.default}'" if prop.default else "—"
    if kind == 'STRING':
        return f'"{prop.default}"'
    if kind in ('POINTER', 'COLLECTION'):
        return "—"
    if getattr(prop, "array_length", 0):
        return "(" + ", ".join(fmt_number(v, kind) for v in prop.default_array) + ")"
    return fmt_number(prop.default, kind)


def fmt_range(prop):
    """'min … max' of a number property (soft range in brackets when narrower), or '—'."""
    if prop.type not in ('INT', 'FLOAT'):
        return "—"
    limit = INT_LIMIT if prop.type == 'INT' else FLOAT_LIMIT

    def bounds(lo, hi):
        lo = None if lo <= -limit else fmt_number(lo, prop.type)
        hi = None if hi >= limit else fmt_number(hi, prop.type)
        if lo is None and hi is None:
            return None
        return f"{lo if lo is not None else '−∞'} … {hi if hi is not None else '∞'}"
    hard = bounds(prop.hard_min, prop.hard_max)
    soft = bounds(prop.soft_min, prop.soft_max)
    if soft is not None and soft != hard:
        return f"{hard or 'any'} (slider {soft})"
    return hard or "—"


def fmt_type(prop):
    kind = prop.type.lower()
    if prop.type == 'ENUM':
        kind = "enum set" if prop.is_enum_flag else "enum"
    elif prop.type in ('POINTER', 'COLLECTION'):
        kind = f"{kind} of `{prop.fixed_type.identifier}`"
    length = getattr(prop, "array_length", 0)
    if length:
        kind += f" × {length}"
    subtype = getattr(prop, "subtype", 'NONE')
    if subtype not in ('NONE', '', None):
        kind += f" ({subtype.lower()})"
    return kind


def one_line(text):
    return " ".join(str(text).split()).replace("|", "\\|")


def fmt_description(prop):
    parts = [one_line(prop.description) or "—"]
    if parts[0] != "—" and parts[0][-1] not in ".!?)":
        parts[0] += "."
    if prop.type == 'ENUM':
        items = [f"`'{i.identifier}'` {one_line(i.name)}" + (f": {one_line(i.description)}" if i.description else "")
                 for i in prop.enum_items]
        if items:
            parts.append("Items: " + "; ".join(items) + ".")
    flags = []
    if prop.is_hidden:
        flags.append("hidden")
    if prop.is_skip_save:
        flags.append("not remembered")
    if flags:
        parts.append("*" + ", ".join(flags) + "*")
    return " ".join(parts)


def properties(rna):
    return [p for p in rna.properties if p.identifier != "rna_type"]


def property_rows(rna, prefix="", inherited=()):
    """Table rows of ``rna``'s properties; a collection's item fields follow it
    (without the ``name`` every PropertyGroup has, which differs between Blenders)."""
    rows = []
    for p in properties(rna):
        if p.identifier in inherited:
            continue
        rows.append(f"| `{prefix}{p.identifier}` | {fmt_type(p)} | {fmt_default(p)} | {fmt_range(p)} | "
                    f"{fmt_description(p)} |")
        if p.type == 'COLLECTION':   # the fields of one item
            import bpy
            base = {q.identifier for q in bpy.types.PropertyGroup.bl_rna.properties}
            rows += property_rows(p.fixed_type, prefix=f"{prefix}{p.identifier}[].", inherited=base)
    return rows


# -- where in the interface (the source of ui/) -----------------------------------------------

def _operator_call(node):
    """The bl_idname of ``<layout>.operator("transient.x", ...)``, else None."""
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "operator"
            and node.args and isinstance(node.args[0], ast.Constant)
            and str(node.args[0].value).startswith("transient.")):
        return node.args[0].value
    return None


def _constants(node, env):
    """The possible constant values of an expression (a literal, a loop variable over
    literals, ``a if c else b`` of literals), or None."""
    if isinstance(node, ast.Constant):
        return [node.value]
    if isinstance(node, ast.Name) and node.id in env:
        return env[node.id]
    if isinstance(node, ast.IfExp):
        a, b = _constants(node.body, env), _constants(node.orelse, env)
        return a + b if a is not None and b is not None else None
    return None


def _loop_env(node, env):
    """Loop variables bound to the literal tuples a ``for`` iterates over."""
    out = dict(env)
    rows = node.iter.elts if isinstance(node.iter, (ast.Tuple, ast.List)) else None
    names = node.target.elts if isinstance(node.target, ast.Tuple) else [node.target]
    if rows is None or not all(isinstance(n, ast.Name) for n in names):
        return out
    values = [[] for _ in names]
    for row in rows:
        items = row.elts if isinstance(row, ast.Tuple) else [row]
        if len(items) != len(names) or not all(isinstance(i, ast.Constant) for i in items):
            return dict(env)
        for k, item in enumerate(items):
            values[k].append(item.value)
    out.update({n.id: v for n, v in zip(names, values)})
    return out


class _Reader:
    """Walks the ``draw`` functions of one ui module, following the helpers they call."""

    def __init__(self, tree, buttons):
        self.functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
        self.class_methods = {c.name: _methods(c) for c in _classes(tree)}
        self.buttons = buttons        # shared, in reading order: [where, bl_idname, text node,
        #                               icon node, env, [(prop, node, env)]]
        self.lists = {}               # UIList idname -> where it is drawn

    def walk(self, fn, where, methods, stack=()):
        if fn.name in stack:
            return
        self._body(fn.body, where, methods, {}, {}, stack + (fn.name,))

    def _body(self, body, where, methods, env, ops, stack):
        for node in body:
            self._node(node, where, methods, env, ops, stack)

    def _button(self, call, where, env):
        kw = {k.arg: k.value for k in call.keywords}
        button = [where, _operator_call(call), kw.get("text"), kw.get("icon"), env, []]
        self.buttons.append(button)
        return button

    def _node(self, node, where, methods, env, ops, stack):
        if isinstance(node, ast.For):
            self._body(node.body, where, methods, _loop_env(node, env), ops, stack)
            return
        if isinstance(node, ast.Assign):
            targets = node.targets[0]
            pairs = (list(zip(targets.elts, node.value.elts))
                     if isinstance(targets, ast.Tuple) and isinstance(node.value, ast.Tuple)
                     else [(targets, node.value)])
            for target, value in pairs:
                if _operator_call(value):
                    button = self._button(value, where, env)
                    if isinstance(target, ast.Name):
                        ops[target.id] = button
                    continue
                if isinstance(target, ast.Attribute):
                    base = target.value
                    if _operator_call(base):
                        button = self._button(base, where, env)
                    elif isinstance(base, ast.Name) and base.id in ops:
                        button = ops[base.id]
                    else:
                        button = None
                    if button is not None:
                        button[5].append((target.attr, value, env))
                        continue
                self._node(value, where, methods, env, ops, stack)
            return
        if _operator_call(node):
            self._button(node, where, env)
            return
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and f.attr == "template_list" and node.args \
                    and isinstance(node.args[0], ast.Constant):
                self.lists[node.args[0].value] = where
            helper = None
            if isinstance(f, ast.Name):                      # a helper function of the module
                helper = self.functions.get(f.id)
            elif isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
                owner = f.value.id                           # self._x(), cls._x(), Panel._x()
                helper = (methods if owner in ("self", "cls") else self.class_methods.get(owner, {})).get(f.attr)
            if helper is not None:
                self.walk(helper, where, methods, stack)
        for child in ast.iter_child_nodes(node):
            self._node(child, where, methods, env, ops, stack)


# -- a button as text ------------------------------------------------------------------------

def _value(node, env, labels):
    """What a button passes to a property: a constant, a panel field, a preference."""
    consts = _constants(node, env)
    if consts is not None:
        return " / ".join(repr(c) for c in dict.fromkeys(consts))
    if isinstance(node, ast.Attribute):
        base = node.value
        if isinstance(base, ast.Name) and base.id == "settings" and node.attr in labels["settings"]:
            return f"the panel's *{labels['settings'][node.attr]}*"
        if isinstance(base, ast.Call) and isinstance(base.func, ast.Attribute) \
                and base.func.attr == "get" and node.attr in labels["preferences"]:
            return f"the preference *{labels['preferences'][node.attr]}*"
    return "the row's"


def _text(button, label):
    """The button's text (the operator's ``label`` when it gives none)."""
    _, _, text, icon, env, _ = button
    if text is None:
        return f"**{label}**"
    consts = _constants(text, env)
    if consts is None:
        return f"one button per row (*{label}*)"
    if consts == [""]:
        icons = _constants(icon, env) if icon is not None else None
        return "the icon button " + " / ".join(f"`{i}`" for i in dict.fromkeys(icons or ["?"]))
    return " / ".join(f"**{c}**" for c in dict.fromkeys(consts))


def _classes(tree):
    return [n for n in tree.body if isinstance(n, ast.ClassDef)]


def _class_attr(cls, name, classes=None):
    """A constant class attribute, looked up in the bases of the same module too."""
    for node in cls.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets) \
                and isinstance(node.value, ast.Constant):
            return node.value.value
    for base in cls.bases:
        if classes and isinstance(base, ast.Name) and base.id in classes:
            value = _class_attr(classes[base.id], name, classes)
            if value is not None:
                return value
    return None


def _methods(cls):
    return {n.name: n for n in cls.body if isinstance(n, ast.FunctionDef)}


def _bases(cls):
    return {b.attr if isinstance(b, ast.Attribute) else getattr(b, "id", "") for b in cls.bases}


def _parse(module):
    with open(os.path.join(ROOT, "ui", f"{module}.py"), encoding="utf-8") as f:
        return ast.parse(f.read())


def ui_locations(bpy, package, labels_of):
    """{bl_idname: [lines]}: every place of the interface that runs the operator."""
    from importlib import import_module
    panels = import_module(f"{package.__name__}.ui.panels")
    tools = import_module(f"{package.__name__}.ui.tools")
    keymaps = import_module(f"{package.__name__}.ui.keymaps")
    settings = import_module(f"{package.__name__}.ui.properties").TRANSIENT_PG_settings
    prefs = import_module(f"{package.__name__}.preferences").TRANSIENT_AP_preferences
    labels = {"settings": {p.identifier: p.name for p in properties(settings.bl_rna)},
              "preferences": {p.identifier: p.name for p in properties(prefs.bl_rna)}}
    places = {}
    # every module of ui/: its syntax tree, a reader, its classes (a panel's parent may
    # live in another module)
    names = sorted(f[:-3] for f in os.listdir(os.path.join(ROOT, "ui")) if f.endswith(".py") and f != "__init__.py")
    modules = [(name, _parse(name)) for name in names]
    buttons = []
    readers = {name: _Reader(tree, buttons) for name, tree in modules}
    classes = {c.name: c for _, tree in modules for c in _classes(tree)}

    def kind(cls, base, method):
        return base in _bases(cls) and method in _methods(cls)

    # sidebar panels: the path of labels down from the tab
    def path(cls):
        parent = _class_attr(cls, "bl_parent_id", classes)
        up = path(classes[parent]) if parent in classes else [f"Sidebar (N) ▸ {panels.CATEGORY} tab"]
        return up + [_class_attr(cls, "bl_label", classes)]
    for name, tree in modules:
        for cls in _classes(tree):
            if kind(cls, "Panel", "draw"):
                readers[name].walk(_methods(cls)["draw"], " ▸ ".join(path(cls)) + " panel", _methods(cls))
    lists = {k: v for r in readers.values() for k, v in r.lists.items()}

    # menus: the dope sheet's submenu is appended to the menus its module lists (MENUS)
    for name, tree in modules:
        appended = getattr(import_module(f"{package.__name__}.ui.{name}"), "MENUS", ())
        parents = " and ".join("the right-click menu" if m.endswith("_context_menu")
                               else f"the *{getattr(bpy.types, m).bl_label}* menu" for m in appended)
        for cls in _classes(tree):
            if kind(cls, "Menu", "draw"):
                label = _class_attr(cls, "bl_label", classes)
                where = (f"Dope Sheet (Grease Pencil mode, an animated layer active) ▸ {parents} ▸ {label}"
                         if parents else f"the *{label}* menu")
                readers[name].walk(_methods(cls)["draw"], where, _methods(cls))

    # rows of the UI lists, where the panels draw them
    for name, tree in modules:
        for cls in _classes(tree):
            idname = _class_attr(cls, "bl_idname", classes)
            if kind(cls, "UIList", "draw_item") and idname in lists:
                readers[name].walk(_methods(cls)["draw_item"], f"{lists[idname]}: each row of the list",
                                   _methods(cls))

    for button in buttons:
        where, idname = button[0], button[1]
        line = f"{where}: {_text(button, labels_of(idname))}"
        sets = [f"`{prop}` = {_value(node, env, labels)}" for prop, node, env in button[5]]
        if sets:
            line += " (" + ", ".join(sets) + ")"
        places.setdefault(idname, []).append(line)

    modes = " and ".join(MODE_NAMES.get(m, m) for m in tools.MODES)
    for _, label, idname, _, _, settings in tools.TOOLS:
        line = f"Toolbar (T) of the Grease Pencil {modes} modes: the **{label}** tool (a click in the viewport runs it"
        line += f"; its header shows {', '.join(f'`{s}`' for s in settings)})" if settings else ")"
        places.setdefault(idname, []).append(line)

    for node in (n for _, tree in modules for n in ast.walk(tree)):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "new" \
                and len(node.args) >= 2 and all(isinstance(a, ast.Constant) for a in node.args[:2]) \
                and str(node.args[0].value).startswith("transient."):
            idname, key = node.args[0].value, node.args[1].value
            mods = [k.arg.capitalize() for k in node.keywords
                    if k.arg in ("ctrl", "alt", "shift", "oskey") and getattr(k.value, "value", False)]
            keymap_names = ", ".join(f"*{n}*" for n in keymaps.KEYMAP_NAMES)
            places.setdefault(idname, []).append(
                f"Shortcut **{' '.join(mods + [key])}** in the viewport (keymaps {keymap_names}: "
                f"the ones this Blender has)")
    return {k: list(dict.fromkeys(v)) for k, v in places.items()}


# -- the document -------------------------------------------------------------------------------

def short_place(line):
    """The index's name of a place: 'sidebar ▸ <panel>', 'toolbar', 'dope sheet', the shortcut."""
    if line.startswith("Sidebar"):
        return "sidebar ▸ " + line.split(" panel")[0].split(" ▸ ")[-1]
    if line.startswith("Shortcut"):
        return line.split("**")[1]
    return line.split(" ")[0].replace("Dope", "dope").replace("Toolbar", "toolbar") + (
        " sheet" if line.startswith("Dope") else "")

def operator_names(bpy):
    """Identifiers of the registered ``transient.*`` operators, sorted."""
    return sorted(n for n in dir(bpy.ops.transient) if not n.startswith("_"))


def generate():
    """The text of docs/operators.md (the extension must be registered)."""
    import bpy
    import devpkg
    package = devpkg.load()
    names = operator_names(bpy)
    rnas = {n: getattr(bpy.ops.transient, n).get_rna_type() for n in names}
    places = ui_locations(bpy, package, lambda idname: rnas[idname.split(".", 1)[1]].name)
    lines = [HEADER, "| operator | label | in the interface |", "|---|---|---|"]
    for n in names:
        short = ", ".join(dict.fromkeys(short_place(p) for p in places.get(f"transient.{n}", []))) or "Python only"
        lines.append(f"| [`transient.{n}`](#transient{n}) | {rnas[n].name} | {short} |")
    for n in names:
        rna = rnas[n]
        cls = getattr(bpy.types, f"TRANSIENT_OT_{n}")
        options = ", ".join(o.capitalize() for o in sorted(getattr(cls, "bl_options", set())))
        lines += ["", f"## transient.{n}", "", f"**{rna.name}**: {one_line(rna.description)}", "",
                  f"`bpy.ops.transient.{n}(...)`; options: {options or 'none'}.", "", "Where:", ""]
        lines += [f"- {p}" for p in places.get(f"transient.{n}", [])] or \
                 ["- no button, menu entry or shortcut: run it from Python"]
        rows = property_rows(rna)
        lines += [""]
        if rows:
            lines += ["| property | type | default | range | description |", "|---|---|---|---|---|"] + rows
        else:
            lines += ["No properties."]
    return "\n".join(lines) + "\n"


def main(argv):
    check = "--check" in argv
    paths = [a for a in argv if not a.startswith("--")]
    path = paths[0] if paths else DOC
    import bpy
    import devpkg
    package = devpkg.load()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    package.register()
    try:
        text = generate()
    finally:
        package.unregister()
    if check:
        with open(path, encoding="utf-8") as f:
            same = f.read() == text
        print(f"{path}: {'up to date' if same else 'differs from the code: run make operators-doc'}")
        return 0 if same else 1
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    print(f"wrote {path} ({text.count(chr(10) + '## ')} operators)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
