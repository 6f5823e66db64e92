# SPDX-License-Identifier: GPL-3.0-or-later
"""The house, one way up: the extension's import graph, its layers and the
data side's rooms, checked by ``tests/core/test_layering.py`` and drawn into
``docs/architecture.md`` (``make architecture``).

    python tools/layering.py            # print the picture
    python tools/layering.py --write    # put it into docs/architecture.md

Parsed from the sources (no import, no bpy): every relative import, lazy
ones inside functions included. Inside ``grease_pencil/`` each room has a
tier of its own (:data:`ROOM_TIER`) and an import must go to a *strictly*
lower tier, so the data side reads top to bottom: handlers → facade → its
rooms → the stores of data. A new module of ``grease_pencil/`` gets a tier
here.
"""

import ast
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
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
    "grease_pencil.fields": 1,          # the typed fields of a stored entry
    "grease_pencil.encoding": 1,        # values <-> ID properties (encode, pack, bounded reads)
    "grease_pencil.state": 2,           # per-layer runtime state (uid)
    "grease_pencil.store_check": 2,     # records of what was stored (hand edits found)
    "grease_pencil.layers": 2,          # layers and keyframes
    "grease_pencil.store": 3,           # the model as a custom property
    "grease_pencil.ownership": 4,       # which layers are ours (found by identity)
    "grease_pencil.visibility": 4,      # which embeddings the output shows (hide / solo)
    "grease_pencil.output": 5,          # the only writer of output layers
    "grease_pencil.animated": 6,        # an animated layer resolved once per call
    "grease_pencil.preview": 6,
    "grease_pencil.runtime": 6,
    "grease_pencil.sync": 6,
    "grease_pencil.bake": 7,
    "grease_pencil.edit": 8,            # edit_model: build, validate, then store
    "grease_pencil.display": 10,       # hide / solo, removing an embedding
    "grease_pencil.end_key": 9,
    "grease_pencil.key_io": 9,          # source key drawings
    "grease_pencil.live_keys": 9,       # the model follows the source keys
    "grease_pencil.session": 11,        # the facade
    "grease_pencil.active": 12,         # what is active: object, layer, embedding, constraint
    "grease_pencil.guides": 13,
    "grease_pencil.handlers": 14,       # every bpy.app.handlers entry
}


#: What a room is for, in the picture.
ROOM_NOTES = {
    "handlers": "every bpy.app.handlers entry",
    "guides": "guide layers (sketched trajectories)",
    "active": "what is active: object, animated layer, embedding, constraint (Object.transient_state)",
    "session": "the facade",
    "end_key": "the end-key layer",
    "runtime": "the live output",
    "sync": "keys against boundaries",
    "ownership": "which layers are ours",
    "output": "the output layer: the only module that writes it",
    "fields": "the typed fields of a stored entry",
    "encoding": "values <-> ID properties",
    "animated": "an animated layer resolved once per call (AnimatedLayer)",
    "bake": "bake (touch-ups kept)",
    "edit": "edit_model: build, validate, then store",
    "display": "hide / solo, removing an embedding",
    "key_io": "source key drawings",
    "live_keys": "the model follows the source keys",
    "visibility": "which embeddings the output shows (hide / solo)",
    "store": "the model as a custom property",
    "store_check": "records of what was stored (hand edits found)",
    "state": "per-layer runtime state",
    "layers": "layers and keyframes",
    "drawing_io": "GP drawings <-> core strokes",
}


def modules():
    """{dotted module name: path} of the extension's own modules."""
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


MODULES = modules()


def imports(mod, path):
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


GRAPH = {m: imports(m, p) for m, p in MODULES.items()}


def layer(mod):
    """The layer of ``mod`` (:data:`LAYER`, or :data:`SHARED_ROOT` for root modules)."""
    return LAYER.get(mod.split(".")[0], SHARED_ROOT)


def file_of(mod):
    """``mod``'s path relative to the checkout."""
    return os.path.relpath(MODULES[mod], ROOT)


def circles(graph):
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



def upward_imports():
    """["a.py imports b.py, a higher layer"] for every import up the layers."""
    return [f"{file_of(m)} imports {file_of(d)}, a higher layer"
            for m, deps in sorted(GRAPH.items()) for d in sorted(deps)
            if not d.startswith(m + ".") and layer(d) > layer(m)]


def rooms_without_tier():
    """(grease_pencil/ files with no tier, tiers naming modules that are gone)."""
    rooms = sorted(m for m in MODULES if m.startswith("grease_pencil."))
    return [file_of(m) for m in rooms if m not in ROOM_TIER], sorted(set(ROOM_TIER) - set(rooms))


def imports_across_rooms():
    """["a.py (tier i) imports b.py (tier j)"] for every data-side import not strictly down."""
    return [f"{file_of(m)} (tier {ROOM_TIER[m]}) imports {file_of(d)} (tier {ROOM_TIER[d]})"
            for m, deps in sorted(GRAPH.items()) if m in ROOM_TIER
            for d in sorted(deps) if d in ROOM_TIER and ROOM_TIER[d] >= ROOM_TIER[m]]


def import_circles():
    """[[module, ...]] of modules that import each other in a circle."""
    found = circles({m: {d for d in deps if not d.startswith(m + ".")} for m, deps in GRAPH.items()})
    return [[file_of(m) for m in c] for c in found]


BEGIN, END = "<!-- house: generated by tools/layering.py -->", "<!-- house: end -->"


def picture():
    """The house, one way up, as a text picture: the layers top to bottom, and
    ``grease_pencil/``'s rooms by tier (each imports only rooms on lower lines)."""
    rows = [("blender_registration.py, __init__.py", "register in order, unregister in mirror order"),
            ("  ui/", "draws, dispatches by bl_idname, subscribes to handlers"),
            ("  operators/, cli.py", "gather input, call the facade, report"),
            ("  grease_pencil/", "Blender data only; a room imports only rooms on lower lines")]
    by_tier = {}
    for m, t in ROOM_TIER.items():
        by_tier.setdefault(t, []).append(m.split(".")[1])
    for t in sorted(by_tier, reverse=True):
        names = sorted(by_tier[t])
        rows.append(("    " + "  ".join(n + ".py" for n in names),
                     "; ".join(ROOM_NOTES[n] for n in names if n in ROOM_NOTES)))
    root = sorted(m + ".py" for m in MODULES if layer(m) == SHARED_ROOT)
    for i in range(0, len(root), 3):
        rows.append(("  " + "  ".join(root[i:i + 3]), "shared root modules (no data access)" if i == 0 else ""))
    rows.append(("  core/", "the engine, one concept per module (never bpy)"))
    width = max(len(a) for a, _ in rows) + 3
    return "```\n" + "\n".join((a.ljust(width) + b).rstrip() for a, b in rows) + "\n```"


def write_picture(path=os.path.join(ROOT, "docs", "architecture.md")):
    """Replace the block between :data:`BEGIN` and :data:`END` of ``path`` by :func:`picture`."""
    text = open(path, encoding="utf-8").read()
    a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
    new = text[:a] + "\n" + picture() + "\n" + text[b:]
    if new != text:
        with open(path, "w", encoding="utf-8") as f:
            f.write(new)
    return new != text


def main(argv):
    problems = upward_imports() + imports_across_rooms() + [" <-> ".join(c) for c in import_circles()]
    missing, stale = rooms_without_tier()
    problems += [f"{f} has no tier in tools/layering.py ROOM_TIER" for f in missing]
    problems += [f"ROOM_TIER names {m}, which is gone" for m in stale]
    if "--write" in argv:
        print("docs/architecture.md: " + ("picture updated" if write_picture() else "picture unchanged"))
    else:
        print(picture())
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
