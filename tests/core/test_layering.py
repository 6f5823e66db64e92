# SPDX-License-Identifier: GPL-3.0-or-later
"""The house runs one way (docs/architecture.md, "The house, one way up").

Parsed from the sources (no import, no bpy): every relative import, lazy ones
inside functions included, must point down the picture below, and no modules
may import each other in a circle.  Inside ``grease_pencil/`` each room has a
tier of its own and an import must go to a *strictly* lower tier, so the data
side reads top to bottom: handlers → facade → its rooms → the stores of data.
A new module of ``grease_pencil/`` must be given a tier here; a failure names
the two files.
"""

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NOT_THE_EXTENSION = {"tests", "tools", "bench", "docs", "build", "wheels", "examples",
                     "demo_output", "gallery_output"}

# The package's layers, lowest first (STYLE.md, "The house, one way up").
LAYER = {"core": 0, "grease_pencil": 2, "operators": 3, "cli": 3, "ui": 4,
         "__init__": 5, "blender_registration": 5}
SHARED_ROOT = 1          # preferences, enum_items, viewport_draw, spacing_chart, ...

# grease_pencil/'s rooms: an import goes to a strictly lower tier.
ROOM_TIER = {
    "grease_pencil.errors": 0,
    "grease_pencil.compat": 0,
    "grease_pencil.drawing_io": 1,      # GP drawings <-> core strokes
    "grease_pencil.state": 2,           # per-layer runtime state (uid)
    "grease_pencil.layers": 2,          # layers and keyframes
    "grease_pencil.store": 3,           # the model as a custom property
    "grease_pencil.ownership": 4,       # which layers are ours, checked before writes
    "grease_pencil.display": 4,         # hide / solo
    "grease_pencil.preview": 5,
    "grease_pencil.bake": 5,
    "grease_pencil.runtime": 5,
    "grease_pencil.sync": 5,
    "grease_pencil.end_key": 6,
    "grease_pencil.session": 7,         # the facade
    "grease_pencil.context": 8,         # the interface's state of an object
    "grease_pencil.guides": 9,
    "grease_pencil.handlers": 10,       # every bpy.app.handlers entry
}


def _modules():
    out = {}
    for dirpath, dirnames, filenames in os.walk(ROOT):
        rel = os.path.relpath(dirpath, ROOT)
        top = rel.split(os.sep)[0]
        if rel != "." and (top in NOT_THE_EXTENSION or top.startswith((".", "_"))):
            dirnames[:] = []
            continue
        for name in filenames:
            if not name.endswith(".py"):
                continue
            parts = os.path.normpath(os.path.join(rel, name[:-3])).split(os.sep)
            parts = [p for p in parts if p != "."]
            if parts[-1] == "__init__" and len(parts) > 1:
                parts = parts[:-1]
            out[".".join(parts)] = os.path.join(dirpath, name)
    return out


MODULES = _modules()


def _imports(mod, path):
    """Modules of the package that ``mod`` imports (relative imports only)."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    package = mod.split(".") if path.endswith("__init__.py") and mod != "__init__" else mod.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if not (isinstance(node, ast.ImportFrom) and node.level > 0):
            continue
        base = package[:len(package) - (node.level - 1)]
        target = base + (node.module.split(".") if node.module else [])
        for alias in node.names:
            for cand in (".".join(target + [alias.name]), ".".join(target)):
                if cand in MODULES:
                    found.add(cand)
                    break
    found.discard(mod)
    return found


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _layer(mod):
    return LAYER.get(mod.split(".")[0], SHARED_ROOT)


def _file(mod):
    return os.path.relpath(MODULES[mod], ROOT)


def test_the_picture_finds_the_package():
    assert "core.arap" in MODULES and "grease_pencil.session" in MODULES
    assert "grease_pencil.store" in GRAPH["grease_pencil.session"]


def test_imports_point_down_the_layers():
    wrong = [f"{_file(m)} imports {_file(d)}, a higher layer"
             for m, deps in sorted(GRAPH.items()) for d in sorted(deps)
             if not d.startswith(m + ".") and _layer(d) > _layer(m)]
    assert not wrong, "\n".join(wrong)


def test_every_data_side_room_has_a_tier():
    rooms = sorted(m for m in MODULES if m.startswith("grease_pencil."))
    missing = [_file(m) for m in rooms if m not in ROOM_TIER]
    assert not missing, ("give these grease_pencil/ modules a tier in "
                         "tests/core/test_layering.py ROOM_TIER: " + ", ".join(missing))
    stale = sorted(set(ROOM_TIER) - set(rooms))
    assert not stale, "ROOM_TIER names modules that are gone: " + ", ".join(stale)


def test_data_side_rooms_import_strictly_down():
    wrong = [f"{_file(m)} (tier {ROOM_TIER[m]}) imports {_file(d)} (tier {ROOM_TIER[d]})"
             for m, deps in sorted(GRAPH.items()) if m in ROOM_TIER
             for d in sorted(deps) if d in ROOM_TIER and ROOM_TIER[d] >= ROOM_TIER[m]]
    assert not wrong, "\n".join(wrong)


def _circles(graph):
    """Strongly connected components of more than one module (iterative Tarjan)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_no_import_circle():
    graph = {m: {d for d in deps if not d.startswith(m + ".")} for m, deps in GRAPH.items()}
    found = _circles(graph)
    assert not found, "\n".join(" <-> ".join(_file(m) for m in c) for c in found)


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
])
def test_circle_finder(graph, expected):
    assert _circles(graph) == expected
