# SPDX-License-Identifier: GPL-3.0-or-later
"""The first full result against Blender's Interpolate, in one run (issue 27; headless bpy).

What an animator waits for after drawing two keys is the first *full*
result: Animate Layer, Register, and every inbetween shown once.  Both
tools run in this process on fresh files (:func:`bench_interpolate.fresh_scene`),
medians of ``--runs`` runs (7) after one warm-up, in ms, the compared range
fixed at inbetweens 2–10 (keys at 1 and 11):

- the built-in: ``grease_pencil.interpolate_sequence`` (C++), the whole run
  (9 inbetween drawings written) and per frame (/ 9);
- ours, split per step: ``transient.animate_layer`` (engine, store, first
  refresh, the key-drawing check the update after it runs),
  ``transient.register`` (pre-alignment, the registration, the rest of
  the engine, the Blender data side) and the first showing of inbetweens
  2–10 two ways: the first bake (``bake.bake`` of 2..10, what
  ``transient.bake`` runs; split into the factorization, the carriers, the
  node solves, the writes and the checksums) or, on another fresh file, a
  first scrub (``scene.frame_set`` 2..10, no bake); then a later frame (a
  second pass of the scrub: the per-frame cost once every cache is built)
  and the whole-animation bake (``transient.bake``'s default range, the
  held interval after the last key included);
- the issue's ratios: end to end (animate + register + first bake, and with
  the first scrub) over the built-in's whole run (goal <= 2, aiming at 1),
  animate + register over it (goal <= 1.5), a later frame over the
  built-in's per frame (goal <= 0.3) and a frame update (goal <= 1 ms), the
  first scrub's per frame over the bake's.

Cases: ``table1`` (the Table 1 keys of :mod:`bench_interpolate`: 284 strokes,
11,386 points, ~750 cells), ``large`` (those keys tiled 2 x 2: 4x the
strokes, points and cells, 1,136 strokes) and ``long`` (one layer of
``--keys`` keys, 10 frames apart, alternately a rough fish of 34 strokes and
that fish bent, moved and stroked again, every interval registered:
animate, registering every interval and one interval, Set Spacing, the idle
update a stroke or selection triggers and a whole depsgraph update with the
handler, a frame change, the stored property's size, and the memory one undo
step of Set Spacing adds to the process).

Prints the machine, the versions, the load (uptime) and the commit.

    .venv/py3.13-bpy5.3.0/bin/python bench/bench_first_result.py [--cases table1,large,long]
        [--runs N] [--keys 8,128] [--clock wall|process]

``--clock process`` measures the CPU time of this process (steadier while other
work shares the cores, and fair for the engine rows and the built-in, which run
on one thread; but Blender evaluates the data-block after our writes on worker
threads, so a frame update reads about twice its wall time: the user waits for
the wall clock, the default).
"""

import argparse
import itertools
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, HERE)
import bench_interpolate as B  # noqa: E402  (loads the package, imports bpy)
from timing import Timed, undo_step_mb  # noqa: E402

import bpy  # noqa: E402
import drawings as D  # noqa: E402

from transient_embeddings.core import arap, edits, embedding, lattice, matching, registration  # noqa: E402
from transient_embeddings.core.strokes import Strokes  # noqa: E402
from transient_embeddings.grease_pencil import bake as gp_bake  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io, live_keys, runtime, store  # noqa: E402

LAYER = B.LAYER
KEY_A, KEY_B = 1, 11
FIRST, LAST = 2, 10          # the compared range: inbetweens 2-10
clock = time.perf_counter


def tiled(strokes, step, n=4):
    """``n`` copies of a drawing on a grid ``step`` apart (strokes, points and cells x n)."""
    cols = int(np.ceil(np.sqrt(n)))
    return Strokes.concatenate([strokes.with_points(strokes.points + step * np.array([i % cols, i // cols]))
                                for i in range(n)])


def case_keys(name):
    a, b = B.keys()
    if name == "large":
        lo, hi = a.bounds()
        step = 1.15 * float(np.max(np.asarray(hi) - np.asarray(lo)))
        a, b = tiled(a, step), tiled(b, step)      # same offsets: the built-in still pairs by index
    return a, b


def timed(fn):
    t0 = clock()
    out = fn()
    return clock() - t0, out


class Registrations:
    """Collects the ``timings`` of every engine registration (``core.registration.register``)."""

    def __enter__(self):
        self.timings = []
        self.saved = matching.register_lattice

        def wrapped(*args, **kwargs):
            r = self.saved(*args, **kwargs)
            self.timings.append(dict(r.timings))
            return r
        matching.register_lattice = wrapped
        return self

    def __exit__(self, *exc):
        matching.register_lattice = self.saved


def first_result(name, runs):
    """Rows {measure: [seconds per run]} of one two-key case."""
    a, b = case_keys(name)
    n_in = LAST - FIRST + 1
    rows = {}

    def add(k, v):
        rows.setdefault(k, []).append(v)

    animate_parts = ((edits.Edits, "from_key_drawings"), (lattice.Lattice, "from_strokes"),
                     (store, "model_form"), (runtime, "refresh_entry"), (live_keys, "follow_key_drawings"))
    register_parts = ((matching.Matching, "register_many"), (registration, "auto_prealignment"),
                      (registration, "prealignment"), (store, "stored_check"), (store, "model_form"),
                      (runtime, "refresh_entry"))
    bake_parts = ((arap.ARAPFactor, "__init__"), (arap.ARAPInterpolation, "_build_nodes"),
                  (embedding.Embedding, "_carrier"), (drawing_io, "write_drawing"),
                  (drawing_io, "drawing_checksum"))
    cell = D.TABLE1_CELL
    for run in range(runs + 1):
        keep = run > 0
        # -- the built-in
        obj = B.fresh_scene(a, b, KEY_A, KEY_B)
        with bpy.context.temp_override(object=obj, active_object=obj):
            t, res = timed(lambda: bpy.ops.grease_pencil.interpolate_sequence())
        assert res == {'FINISHED'}, res
        made = sum(1 for f in obj.data.layers[LAYER].frames if KEY_A < f.frame_number < KEY_B)
        assert made == n_in, made
        if keep:
            add("built-in: interpolate_sequence, whole run", t)

        # -- ours: animate, register, first bake of 2..10
        obj = B.fresh_scene(a, b, KEY_A, KEY_B)
        with Timed(*animate_parts, clock=clock) as pa:
            t_anim, res = timed(lambda: bpy.ops.transient.animate_layer(cell_size=cell))
        assert res == {'FINISHED'}, res
        with Timed(*register_parts, clock=clock) as pr, Registrations() as regs:
            t_reg, res = timed(lambda: bpy.ops.transient.register())
        assert res == {'FINISHED'}, res
        with Timed(*bake_parts, clock=clock) as pb:
            t_bake, n = timed(lambda: gp_bake.bake(obj, LAYER, FIRST, LAST))
        assert n == n_in, n
        if keep:
            add("animate", t_anim)
            add("  engine (from_key_drawings)", sum(pa.times["from_key_drawings"]))
            add("    of which lattices (Lattice.from_strokes)", sum(pa.times["from_strokes"]))
            add("  store encode (model_form)", sum(pa.times["model_form"]))
            add("  first refresh (refresh_entry)", sum(pa.times["refresh_entry"]))
            add("  key-drawing check after it (follow_key_drawings)", sum(pa.times["follow_key_drawings"]))
            add("register", t_reg)
            add("  engine (register_many)", sum(pr.times["register_many"]))
            tim = regs.timings[0] if regs.timings else {}
            add("    pre-alignment", sum(pr.times["auto_prealignment"]) + sum(pr.times["prealignment"]))
            add("    registration pushes + regularize",
                tim.get("push", 0.0) + tim.get("regularize", 0.0))
            add("    registration tree + set-up + embed",
                tim.get("tree", 0.0) + tim.get("setup", 0.0) + tim.get("embed", 0.0))
            add("  store check records (stored_check)", sum(pr.times["stored_check"]))
            # labels of their own: rows are keyed by label (Animate's would take these runs too)
            add("  store encode (model_form) of Register", sum(pr.times["model_form"]))
            add("  refresh (refresh_entry) of Register", sum(pr.times["refresh_entry"]))
            add("first bake of 2..10", t_bake)
            add("  factorization (ARAPFactor)", sum(pb.times["__init__"]))
            add("  node solves (_build_nodes)", sum(pb.times["_build_nodes"]))
            add("  carriers (Embedding._carrier)", sum(pb.times["_carrier"]))
            add("  writes (write_drawing)", sum(pb.times["write_drawing"]))
            add("  checksums (drawing_checksum)", sum(pb.times["drawing_checksum"]))
            add("animate + register", t_anim + t_reg)
            add("end to end: animate + register + first bake", t_anim + t_reg + t_bake)

        # -- ours: animate, register, first scrub 2..10 (no bake), a later pass
        obj = B.fresh_scene(a, b, KEY_A, KEY_B)
        t_anim, _ = timed(lambda: bpy.ops.transient.animate_layer(cell_size=cell))
        t_reg, _ = timed(lambda: bpy.ops.transient.register())
        scene = bpy.context.scene
        scrub = []
        for f in range(FIRST, LAST + 1):
            t, _ = timed(lambda: scene.frame_set(f))
            scrub.append(t)
        later = []
        for _ in range(3):
            for f in range(FIRST, LAST + 1):
                t, _ = timed(lambda: scene.frame_set(f))
                later.append(t)
        # the whole animation's bake (the default range: the held interval included)
        t_all, n_all = timed(lambda: gp_bake.bake(obj, LAYER))
        if keep:
            add("first scrub of 2..10 (frame_set, no bake)", sum(scrub))
            add("  its first frame", scrub[0])
            add("end to end: animate + register + first scrub", t_anim + t_reg + sum(scrub))
            add("a later frame (frame_set, median)", float(np.median(later)))
            add(f"bake of the whole animation ({n_all} frames, after the scrub)", t_all)
    return a, b, {k: 1e3 * float(np.median(v)) for k, v in rows.items()}


def report_first(name, a, b, med):
    n_in = LAST - FIRST + 1
    lat = lattice.Lattice.from_strokes(a, D.TABLE1_CELL)
    print(f"\n## case {name}: {a.n_strokes} + {b.n_strokes} strokes, {a.n_points} + {b.n_points} points, "
          f"{lat.n_cells} cells; keys at {KEY_A} and {KEY_B}, inbetweens {FIRST}-{LAST}")
    width = max(len(k) for k in med) + 2
    print(f"| {'measure (median)':<{width}} | {'ms':>9} |")
    print(f"|{'-' * (width + 2)}|{'-' * 10}:|")
    for k, v in med.items():
        print(f"| {k:<{width}} | {v:9.2f} |")
    builtin = med["built-in: interpolate_sequence, whole run"]
    per = builtin / n_in
    bake_pf = med["first bake of 2..10"] / n_in
    scrub_pf = med["first scrub of 2..10 (frame_set, no bake)"] / n_in
    print(f"built-in per frame: {per:.3f} ms")
    print(f"ratio end to end (animate + register + first bake) / built-in: "
          f"{med['end to end: animate + register + first bake'] / builtin:.2f} (goal <= 2, aim 1)")
    print(f"ratio end to end with the first scrub instead / built-in: "
          f"{med['end to end: animate + register + first scrub'] / builtin:.2f}")
    print(f"ratio animate + register / built-in: {med['animate + register'] / builtin:.2f} (goal <= 1.5)")
    print(f"ratio a later frame / built-in per frame: {med['a later frame (frame_set, median)'] / per:.2f} "
          f"(goal <= 0.3); a frame update {med['a later frame (frame_set, median)']:.2f} ms (goal <= 1)")
    print(f"first scrub per frame / first bake per frame: {scrub_pf:.2f} / {bake_pf:.2f} ms = "
          f"{scrub_pf / bake_pf:.2f} (goal <= 1)")


# -- a long timeline --------------------------------------------------------------------------

def long_keys():
    """The long case's two drawings: a rough fish of 34 strokes (1,982 points; 128
    Table 1 keys would pass the 500,000 points a data-block may hold) and the
    same fish bent, moved and stroked again."""
    a = D.rough_fish(seed=1)
    return a, D.second_key(a)


def long_scene(n_keys):
    """A fresh file whose layer holds ``n_keys`` keys 10 frames apart
    (alternately the two drawings of :func:`long_keys`); the scene at frame 1."""
    a, b = long_keys()
    obj = B.fresh_scene(a, b, 1, 11)          # the first two keys, then the others
    layer = obj.data.layers[LAYER]
    for i in range(2, n_keys):
        drawing_io.write_drawing(layer.frames.new(1 + 10 * i).drawing, a if i % 2 == 0 else b)
    bpy.context.scene.frame_set(1)
    return obj


def stored_bytes(obj):
    """Bytes of the stored property: its arrays' items, strings and numbers (8 each)."""
    def size(v):
        if hasattr(v, "typecode"):                       # IDPropertyArray
            return len(v) * {"f": 4, "i": 4, "b": 1}.get(v.typecode, 8)
        if hasattr(v, "keys") and hasattr(v, "values"):  # IDPropertyGroup / dict
            return sum(len(k) + size(x) for k, x in v.items())
        if isinstance(v, (str, bytes)):
            return len(v)
        if isinstance(v, (list, tuple)) or (hasattr(v, "__len__") and hasattr(v, "__getitem__")):
            return sum(size(x) for x in v)
        return 8
    return size(obj.data[store.PROP])


def median_ms(fn, runs, setup=None):
    ts = []
    for _ in range(runs):
        if setup is not None:
            setup()
        t, _ = timed(fn)
        ts.append(t)
    return 1e3 * float(np.median(ts))


def long_timeline(n_keys, runs):
    obj = long_scene(n_keys)
    scene = bpy.context.scene
    out = {}
    t, res = timed(lambda: bpy.ops.transient.animate_layer())
    assert res == {'FINISHED'}, res
    out["animate"] = 1e3 * t
    mid = 1 + 10 * (n_keys // 2 - 1)
    regs = []
    t0 = clock()
    for i in range(n_keys - 1):
        scene.frame_set(1 + 10 * i)
        t, res = timed(lambda: bpy.ops.transient.register())
        assert res == {'FINISHED'}, res
        regs.append(t)
    out["register every interval (s)"] = clock() - t0
    out["register one interval (median)"] = 1e3 * float(np.median(regs))
    scene.frame_set(mid + 3)
    presets = itertools.cycle(["EASE_IN", "EASE_OUT"])
    out["Set Spacing"] = median_ms(lambda: bpy.ops.transient.set_spacing(preset=next(presets)), runs)

    def idle():
        # what the depsgraph handler runs for the object after a stroke or selection edit
        live_keys.retime_moved_keys(obj)
        live_keys.follow_key_types(obj)
        live_keys.follow_key_drawings(obj)
    idle()
    out["idle update (retime + key types + key drawings)"] = median_ms(idle, 3 * runs)

    def tagged():
        obj.data.update_tag()
        bpy.context.view_layer.update()
    out["depsgraph update with the handler (update_tag + view_layer.update)"] = median_ms(tagged, 3 * runs)
    frames = iter(range(10 ** 6))
    for f in range(mid + 1, mid + 10):
        scene.frame_set(f)
    out["frame change (median)"] = median_ms(lambda: scene.frame_set(mid + 1 + next(frames) % 9), 3 * runs)
    out["stored property (MB)"] = stored_bytes(obj) / 1e6
    out["undo memory per Set Spacing step (MB)"] = undo_step_mb(
        lambda: bpy.ops.transient.set_spacing(preset=next(presets)), 4 * runs, warm=2 * runs)
    return out


def commit():
    try:
        rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return rev + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "?"


def main(argv=None):
    global clock
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="table1,large,long")
    p.add_argument("--runs", type=int, default=int(os.environ.get("BENCH_RUNS", "7")))
    p.add_argument("--keys", default="8,128", help="key counts of the long case")
    p.add_argument("--clock", choices=("wall", "process"), default="wall")
    args = p.parse_args(argv)
    clock = time.process_time if args.clock == "process" else time.perf_counter
    B.package.register()
    with open("/proc/uptime") as f:
        up = float(f.read().split()[0])
    print(f"# bench_first_result: commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"machine: {B.machine()} (uptime {up / 60:.0f} min)")
    print(f"medians of {args.runs} runs after a warm-up, {args.clock} clock")
    for name in args.cases.split(","):
        if name == "long":
            a, b = long_keys()
            print(f"\n## case long: one layer of keys 10 frames apart, alternately {a.n_strokes} and {b.n_strokes} "
                  f"strokes ({a.n_points} and {b.n_points} points), every interval registered; ms unless noted")
            keys = [int(k) for k in args.keys.split(",")]
            res = {k: long_timeline(k, max(3, args.runs // 2)) for k in keys}
            cols = list(res[keys[0]])
            print("| keys | " + " | ".join(cols) + " |")
            print("|---:|" + "---:|" * len(cols))
            for k in keys:
                print(f"| {k} | " + " | ".join(f"{res[k][c]:.2f}" for c in cols) + " |")
            print(f"load average after: {'{:.2f} {:.2f} {:.2f}'.format(*os.getloadavg())}")
        else:
            a, b, med = first_result(name, args.runs)
            report_first(name, a, b, med)
            print(f"load average after: {'{:.2f} {:.2f} {:.2f}'.format(*os.getloadavg())}")


if __name__ == "__main__":
    main()
