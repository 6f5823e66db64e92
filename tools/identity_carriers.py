# SPDX-License-Identifier: GPL-3.0-or-later
"""Measure where a per-layer identity survives: the table in docs/ownership.md.

Plain bpy, no extension. Each candidate carrier tags three layers of object
``A`` (and two of ``B``) with distinct values; each event runs in its own
Python (a join may abort Blender) and reports, for every layer, the value it
reads back. Run with each supported Blender::

    .venv/py3.13-bpy5.3.0/bin/python tools/identity_carriers.py
    .venv/py3.11-bpy5.0.1/bin/python tools/identity_carriers.py

Prints one row per carrier: per event ``kept`` (every layer reads its own
value), ``lost``, ``moved`` (values on other layers), ``copied`` (a
duplicate reads the original's value), or ``crash`` (the Python died), with
the number of runs out of ``RUNS`` for the join events.
"""

import json
import os
import subprocess
import sys
import tempfile

CARRIERS = ("layer_attribute", "viewlayer_render", "parent_bone", "drawing_attribute", "name")
EVENTS = ("rename", "move", "into_group", "remove_other", "duplicate", "parent", "undo", "save_reload",
          "join_into_plain", "join_plain_into", "join_both")
RUNS = 3

CHILD = r'''
import json, sys, bpy
carrier, event, path = sys.argv[-3:]
bpy.ops.wm.read_factory_settings(use_empty=True)
TAG = ".te "

def set_tag(d, layer, value):
    if carrier == "layer_attribute":
        attr = d.attributes.get("tag") or d.attributes.new("tag", "INT", "LAYER")
        i = [l.name for l in d.layers].index(layer.name)
        attr.data[i].value = value
    elif carrier == "viewlayer_render":
        layer.viewlayer_render = f"{TAG}{value}"
    elif carrier == "parent_bone":
        layer.parent_bone = f"{TAG}{value}"
    elif carrier == "drawing_attribute":
        for f in layer.frames:
            f.drawing.attributes.new(f"{TAG}{value}", "INT8", "CURVE")
    elif carrier == "name":
        layer.name = f"{layer.name}{TAG}{value}"

def tags(d):
    out = {}
    attr = d.attributes.get("tag")
    for i, l in enumerate(d.layers):
        if carrier == "layer_attribute":
            v = attr.data[i].value if attr is not None else 0
        elif carrier in ("viewlayer_render", "parent_bone", "name"):
            s = getattr(l, "parent_bone" if carrier == "parent_bone" else
                        "viewlayer_render" if carrier == "viewlayer_render" else "name")
            digits = s.split(TAG)[-1].split(".")[0] if TAG in s else ""
            v = int(digits) if digits.isdigit() else 0
        else:
            names = [n for f in l.frames for n in f.drawing.attributes.keys() if n.startswith(TAG)]
            v = int(names[0][len(TAG):]) if names else 0
        out[l.name] = v
    return out

def make(name, layer_names, base, tagged=True):
    d = bpy.data.grease_pencils.new(name)
    o = bpy.data.objects.new(name, d)
    bpy.context.scene.collection.objects.link(o)
    for i, n in enumerate(layer_names):
        l = d.layers.new(n)
        l.frames.new(1).drawing.add_strokes([3])
    if tagged:
        for i, l in enumerate(list(d.layers)):
            set_tag(d, l, base + i)
    return o

def join(active, other):
    bpy.context.view_layer.objects.active = active
    for o in (active, other):
        o.select_set(True)
    with bpy.context.temp_override(active_object=active, object=active,
                                   selected_objects=[active, other], selected_editable_objects=[active, other]):
        assert bpy.ops.object.join() == {"FINISHED"}

a = make("A", ["L0", "L1", "L2"], 101, tagged=event not in ("join_plain_into",))
d = a.data
class Layers:  # the layers by the names they were made with (the name carrier renames them)
    def __getitem__(self, n):
        return next(l for l in d.layers if l.name.split(TAG)[0] == n)
named = Layers()
def by_value():  # {value: name} after the event, names as the layers are called now
    return tags(d)
if event == "rename":
    named["L1"].name = "Renamed"
elif event == "move":
    d.layers.move(named["L0"], "UP"); d.layers.move(named["L2"], "DOWN")
elif event == "into_group":
    g = d.layer_groups.new("Group")
    d.layers.move_to_layer_group(named["L1"], g)
elif event == "remove_other":
    d.layers.remove(named["L0"])
elif event == "duplicate":
    d.layers.active = named["L1"]
    with bpy.context.temp_override(object=a, active_object=a):
        bpy.ops.grease_pencil.layer_duplicate(empty_keyframes=False)
elif event == "parent":
    empty = bpy.data.objects.new("Empty", None)
    bpy.context.scene.collection.objects.link(empty)
    empty.location = (1.0, 2.0, 0.0)
    named["L1"].parent = empty
elif event == "undo":
    bpy.context.view_layer.objects.active = a
    bpy.ops.ed.undo_push(message="tagged")
    named["L1"].name = "Renamed"
    bpy.ops.ed.undo_push(message="renamed")
    bpy.ops.ed.undo()
    d = bpy.data.grease_pencils["A"]
elif event == "save_reload":
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    d = bpy.data.grease_pencils["A"]
elif event == "join_into_plain":
    b = make("B", ["M0", "L1"], 0, tagged=False)
    join(b, a)
    d = b.data
elif event == "join_plain_into":
    b = make("B", ["M0", "M1"], 201)
    join(a, b)
    d = a.data
elif event == "join_both":
    b = make("B", ["M0", "L1"], 201)
    join(a, b)
    d = a.data
print("RESULT " + json.dumps(tags(d)))
'''

#: What each layer should read after each event ({layer name now: value}).
BEFORE = {"L0": 101, "L1": 102, "L2": 103}


def expected(event):
    if event == "rename":
        return {"L0": 101, "Renamed": 102, "L2": 103}
    if event == "remove_other":
        return {"L1": 102, "L2": 103}
    if event == "join_into_plain":
        return {"M0": 0, "L1": 0, "L0": 101, "L1.001": 102, "L2": 103}
    if event == "join_plain_into":
        return {"L0": 0, "L1": 0, "L2": 0, "M0": 201, "M1": 202}
    if event == "join_both":
        return {**BEFORE, "M0": 201, "L1.001": 202}
    return dict(BEFORE)


def verdict(carrier, event, got):
    want = expected(event)
    if carrier == "name":   # the name carries the tag: compare by tag, names changed by design
        want_values = sorted(v for v in want.values() if v)
        got_values = sorted(v for v in got.values() if v)
        if event == "rename":
            return "lost" if 102 not in got_values else "kept"
        return "kept" if got_values == want_values else ("copied" if event == "duplicate" else "lost")
    if event == "duplicate":
        copies = [v for n, v in got.items() if n not in want]
        base = all(got.get(n) == v for n, v in want.items())
        return ("copied" if copies and copies[0] == 102 else "kept") if base else "moved"
    if got == want:
        return "kept"
    if set(v for v in got.values() if v) >= set(v for v in want.values() if v):
        return "moved"
    return "lost"


def run(carrier, event, tmp):
    path = os.path.join(tmp, f"{carrier}_{event}.blend")
    script = os.path.join(tmp, "child.py")
    with open(script, "w") as f:
        f.write(CHILD)
    p = subprocess.run([sys.executable, script, carrier, event, path], capture_output=True, text=True,
                       timeout=300)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    if p.returncode != 0 or not line:
        return "crash"
    return verdict(carrier, event, json.loads(line[0][7:]))


def main():
    import bpy
    print(f"bpy {bpy.app.version_string}")
    print("| carrier | " + " | ".join(EVENTS) + " |")
    print("|---" * (len(EVENTS) + 1) + "|")
    with tempfile.TemporaryDirectory() as tmp:
        for carrier in CARRIERS:
            cells = []
            for event in EVENTS:
                runs = RUNS if event.startswith("join") else 1
                results = [run(carrier, event, tmp) for _ in range(runs)]
                if runs == 1:
                    cells.append(results[0])
                else:
                    cells.append(", ".join(f"{r} {results.count(r)}/{runs}"
                                           for r in dict.fromkeys(results)))
            print(f"| {carrier} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
