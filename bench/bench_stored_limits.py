# SPDX-License-Identifier: GPL-3.0-or-later
"""Loading files at and past the stored-model limits (core.storage.LIMITS, issue 19).

For each case a file is written, then opened twice in this process: once with
the extension registered (its ``load_post`` parses every stored model and
writes the first frame) and once without (Blender's own read of the same
file); the difference is the extension's share. Then three frame changes
(the slowest printed: the first factorizes every embedding shown). Times are
CPU seconds of this process (``time.process_time``): on a shared machine the
wall clock measures the neighbours.

    .venv/py3.13-bpy5.3.0/bin/python bench/bench_stored_limits.py [--cases a,b]

Cases at the limits (read): ``embeddings`` (one layer, 200 embeddings of two
keys), ``keys`` (one embedding of 500 keys), ``layers`` (32 animated layers). Past them (refused before anything is built): ``entries-3000``,
``keys-50000``, ``nested-1000``.
"""

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tools"))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "blender"))
import devpkg  # noqa: E402

package = devpkg.load()
import bpy  # noqa: E402

import scenes  # noqa: E402
from transient_embeddings.core import storage  # noqa: E402
from transient_embeddings.core.spacing import SpacingChart  # noqa: E402
from transient_embeddings.grease_pencil import session, store  # noqa: E402


def _embeddings(plain, n):
    m = plain["model"]
    base = m["embeddings"]
    m["embeddings"] = [dict(base[i % len(base)], id=i) for i in range(n)]
    m["next_id"] = n


def _keys(plain, n):
    m = plain["model"]
    e = dict(m["embeddings"][0])
    k0, k1 = e["keys"]
    e["keys"] = [dict(k0, frame=1)] + [dict(k1, frame=f, kind="BREAKDOWN") for f in range(2, n)] + \
        [dict(k1, frame=n, kind="END")]
    seg = e["segments"][0]
    e["segments"] = [dict(seg, spacing=SpacingChart.linear(f, f + 1).to_dict()) for f in range(1, n)]
    m["embeddings"], m["boundaries"] = [e], list(range(1, n + 1))


def _nested(plain, depth):
    deep = 1
    for _ in range(depth):
        deep = {"g": deep}
    plain["model"]["embeddings"][0]["name"] = deep


CASES = {
    "embeddings": (lambda p: _embeddings(p, storage.LIMITS["embeddings"]), 1),
    "keys": (lambda p: _keys(p, storage.LIMITS["keys"]), 1),
    "layers": ("animate", storage.LIMITS["layers"]),
    "entries-3000": (None, 3000),
    "keys-50000": (lambda p: _keys(p, 50_000), 1),
    "nested-1000": (lambda p: _nested(p, 1000), 1),
}


def write_case(name, path):
    grow, copies = CASES[name]
    package.register()
    obj = scenes.animated_balls()
    if grow == "animate":        # that many real layers, each animated
        for i in range(1, copies):
            scenes.add_key_layer(obj, f"Layer {i}", scenes.ball_keys())
            bpy.context.scene.frame_set(1)
            assert bpy.ops.transient.animate_layer() == {'FINISHED'}
        grow, copies = None, 1
    layers = obj.data[store.PROP]["layers"]
    plain = store.decode(layers["L0"])
    if grow is not None:
        grow(plain)
        layers["L0"] = plain
    for i in range(1, copies):
        layers[f"L{i}"] = plain
    bpy.ops.wm.save_as_mainfile(filepath=path)
    package.unregister()


def open_timed(path, registered):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if registered:
        package.register()
    t0 = time.process_time()
    bpy.ops.wm.open_mainfile(filepath=path)
    load = time.process_time() - t0
    frames = []
    for f in (2, 7, 14):
        t0 = time.process_time()
        bpy.context.scene.frame_set(f)
        frames.append(time.process_time() - t0)
    said = ""
    if registered:
        try:
            session.get_model(bpy.data.objects["GP"], "Lines")
            said = "read"
        except Exception as err:  # noqa: BLE001 - the refusal is the result
            said = f"refused ({len(str(err))} chars): {str(err)[:90]}"
        package.unregister()
    return load, max(frames), said


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=",".join(CASES))
    args = p.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="transient_limits_")
    print(f"CPU seconds of this process (the machine is shared: wall time is not ours); load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'case':<14}{'load s':>8}{'Blender s':>11}{'ours s':>8}{'frame ms':>10}  result")
    for name in args.cases.split(","):
        path = os.path.join(tmp, f"{name}.blend")
        write_case(name, path)
        bare, _, _ = open_timed(path, registered=False)
        load, frame, said = open_timed(path, registered=True)
        print(f"{name:<14}{load:8.3f}{bare:11.3f}{load - bare:8.3f}{frame * 1e3:10.1f}  {said}", flush=True)


if __name__ == "__main__":
    main()
