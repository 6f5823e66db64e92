# SPDX-License-Identifier: GPL-3.0-or-later
"""Side by side with Blender's own Interpolate, in one run (headless bpy).

Table-1-sized keys (SPEC §5): the 284 rough strokes of
``tools/drawings.table1_drawing`` at frame 1, and the same fish bent, moved
and stroked again (284 strokes, none split, so that the built-in can pair
strokes by index) at frame 11: 9 inbetweens.  Each run starts from a fresh
file; medians of :data:`RUNS` runs (after one warm-up), printed in ms:

- the built-in: ``bpy.ops.grease_pencil.interpolate_sequence`` (C++),
  the whole run (9 inbetween drawings written as keyframes);
- ours: ``transient.animate_layer`` then ``transient.register`` (its
  default pre-alignment), each split into the engine and the Blender data
  side (``store.model_form`` encode, ID-property assign, the first refresh);
  and ``transient.register`` with each pre-alignment;
- per frame: the built-in's whole run / 9 against our bake of the 9
  inbetween frames / 9.

Then the two ratios the issue asks for — animate + register over the
built-in's whole run (target <= 2), our per-frame bake over the built-in's
per-frame time — the like-for-like one (animate + register + bake of the 9
inbetweens: the built-in's run writes them all), and the machine with its
load average (other work on a 2-core machine slows both sides, unequally).

Run: ``.venv/py3.13-bpy5.3.0/bin/python bench/bench_interpolate.py`` (and
with ``.venv/py3.11-bpy5.0.1/bin/python``).  ``BENCH_RUNS=11`` takes medians
of more runs; ``BENCH_CLOCK=process`` measures the CPU time of the process
instead of the wall clock (steadier while other work shares the machine).
"""

import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tools"))
sys.path.insert(0, HERE)
import devpkg  # noqa: E402
from timing import Timed as _Timed  # noqa: E402

package = devpkg.load()
import bpy  # noqa: E402
import drawings as D  # noqa: E402
import scipy  # noqa: E402

from transient_embeddings.core import edits, matching  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import bake, handlers, runtime, session, state, store  # noqa: E402

RUNS = int(os.environ.get("BENCH_RUNS", "5"))   # BENCH_RUNS=11 on a busy machine
#: BENCH_CLOCK=process times the CPU of this process instead of the wall clock:
#: much steadier while other work shares the cores (both sides run on one thread).
CLOCK_NAME = "process" if os.environ.get("BENCH_CLOCK") == "process" else "wall"
clock = time.process_time if CLOCK_NAME == "process" else time.perf_counter
KEY_A, KEY_B = 1, 11
LAYER = "Lines"


def keys():
    return D.table1_keys(stored=False)


def fresh_scene(a, b, key_a=KEY_A, key_b=KEY_B):
    """A new file with one GP object whose active layer holds the two keys
    (at frames ``key_a`` and ``key_b``; the scene at ``key_a``)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    store.invalidate()
    state.clear_all()
    handlers.register()
    data = bpy.data.grease_pencils.new("Bench")
    obj = bpy.data.objects.new("Bench", data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    layer = data.layers.new(LAYER)
    data.layers.active = layer
    dio.write_drawing(layer.frames.new(key_a).drawing, a)
    dio.write_drawing(layer.frames.new(key_b).drawing, b)
    bpy.context.scene.frame_set(key_a)
    return obj


def Timed(*targets):
    """:class:`timing.Timed` on this script's clock (``BENCH_CLOCK``)."""
    return _Timed(*targets, clock=clock)


def timed(fn):
    t0 = clock()
    out = fn()
    return clock() - t0, out


def machine():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    extra = f", OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']}" if os.environ.get("OPENBLAS_CORETYPE") else ""
    if hasattr(os, "getloadavg"):   # other work on the machine shows in both columns, not equally
        extra += ", load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    return (f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, "
            f"bpy {bpy.app.version_string}, numpy {np.__version__}, scipy {scipy.__version__}{extra}")


def main():
    package.register()
    modes = [m.identifier for m in
             bpy.ops.transient.register.get_rna_type().properties["prealign"].enum_items if m.identifier != "NONE"]
    a, b = keys()
    n_inbetweens = KEY_B - KEY_A - 1
    rows = {}

    def add(name, seconds):
        rows.setdefault(name, []).append(seconds)

    parts_timed = ((store, "model_form"), (store, "write_entry"), (runtime, "refresh_entry"),
                   (edits.Edits, "from_key_drawings"), (matching.Matching, "register_many"))
    for run in range(RUNS + 1):
        obj = fresh_scene(a, b)
        with bpy.context.temp_override(object=obj, active_object=obj):
            t, res = timed(lambda: bpy.ops.grease_pencil.interpolate_sequence())
        assert res == {'FINISHED'}, res
        made = sum(1 for f in obj.data.layers[LAYER].frames if KEY_A < f.frame_number < KEY_B)
        assert made == n_inbetweens, made
        if run:
            add("builtin", t)

        obj = fresh_scene(a, b)
        with Timed(*parts_timed) as parts:
            t_anim, res = timed(lambda: bpy.ops.transient.animate_layer(cell_size=D.TABLE1_CELL))
            assert res == {'FINISHED'}, res
            t_reg, res = timed(lambda: bpy.ops.transient.register())
            assert res == {'FINISHED'}, res
        t_bake, n = timed(lambda: bake.bake(obj, LAYER, KEY_A + 1, KEY_B - 1))
        assert n == n_inbetweens, n
        if run:
            add("animate", t_anim)
            add("register", t_reg)
            add("animate + register", t_anim + t_reg)
            add("bake", t_bake)
            add("animate + register + bake (every inbetween written)", t_anim + t_reg + t_bake)
            fk, enc, assign, refresh = (parts.times[k] for k in
                                        ("from_key_drawings", "model_form", "write_entry", "refresh_entry"))
            add("animate: engine (from_key_drawings)", fk[0])
            add("animate: store encode (model_form)", enc[0])
            add("animate: first refresh", refresh[0])
            add("register: engine (register_many)", parts.times["register_many"][0])
            add("register: store encode (model_form)", enc[1])
            add("register: ID-property assign", assign[1])
            add("register: first refresh", refresh[1])
        for mode in modes:
            obj = fresh_scene(a, b)
            bpy.ops.transient.animate_layer(cell_size=D.TABLE1_CELL)
            t, res = timed(lambda: bpy.ops.transient.register(prealign=mode))
            assert res == {'FINISHED'}, res
            if run:
                add(f"register, prealign='{mode}'", t)

    med = {k: 1e3 * float(np.median(v)) for k, v in rows.items()}
    builtin = med["builtin"]
    print(f"Table-1-sized keys: {a.n_strokes} + {b.n_strokes} strokes, {a.n_points} + {b.n_points} points, "
          f"frames {KEY_A} and {KEY_B} ({n_inbetweens} inbetweens); medians of {RUNS} runs, one process, "
          f"{CLOCK_NAME} clock")
    print(f"machine: {machine()}")
    width = max(len(k) for k in med) + 2
    print(f"{'measure (median)':<{width}} {'ms':>9}")
    for k, v in med.items():
        print(f"{k:<{width}} {v:9.3f}")
    ratio = med["animate + register"] / builtin
    per_frame = (med["bake"] / n_inbetweens) / (builtin / n_inbetweens)
    print(f"ratio animate + register / built-in whole run: {ratio:.2f} (target <= 2)")
    print(f"ratio our per-frame bake / built-in per frame: {per_frame:.2f} "
          f"({med['bake'] / n_inbetweens:.3f} ms against {builtin / n_inbetweens:.3f} ms)")
    # the built-in's run writes all 9 drawings; ours shows one frame until a
    # bake or the frame changes: the like-for-like whole run adds the bake
    print(f"ratio animate + register + bake / built-in whole run: "
          f"{med['animate + register + bake (every inbetween written)'] / builtin:.2f}")


if __name__ == "__main__":
    main()
