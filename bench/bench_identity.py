# SPDX-License-Identifier: GPL-3.0-or-later
"""The layer lookup of the frame handler (``runtime._layers``) and a full read of
the identities (``layers.layer_ids``), per call in microseconds, on an
animated object with 6 layers.

Run from a checkout's root (it loads that checkout), pinned and alternated
with another checkout to compare::

    taskset -c 1 .venv/py3.13-bpy5.3.0/bin/python bench/bench_identity.py
"""
import sys, time, os
sys.path.insert(0, os.path.join(os.getcwd(), "tools"))
sys.path.insert(0, os.path.join(os.getcwd(), "tests", "blender"))
import devpkg
pkg = devpkg.load()
import bpy, numpy as np
pkg.register()
import scenes
from transient_embeddings.grease_pencil import layers, ownership, store, runtime, state
obj = scenes.animated_balls()
for i in range(4):
    obj.data.layers.new(f"Hand {i}")
data = obj.data
key, entry = next(iter(store.entries(data)))
live = state.live(data, key)
def per_call(fn, n=20000):
    best = []
    for _ in range(7):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best.append((time.perf_counter() - t) / n * 1e6)
    return np.median(best)
runtime._layers(data, entry, live)
print(f"{os.path.basename(os.getcwd())}: layer_ids {per_call(lambda: layers.layer_ids(data)):.2f} us, "
      f"_layers (frame path) {per_call(lambda: runtime._layers(data, entry, live)):.2f} us, 6 layers")
