# SPDX-License-Identifier: GPL-3.0-or-later
"""The check of the stored model before an edit, on long timelines (issue 27).

One layer of ``--keys`` keys (``bench_first_result.long_scene``: 10 frames
apart, every interval registered), the scene inside the middle interval.
Prints medians in ms (wall clock) of:

- ``store.verified``: what an edit (and undo) runs before trusting its cached
  model: each packed embedding's arrays compared byte for byte with the record
  of what was last written or parsed (``store.stored_check``);
- ``store.model_digest``: the checksum of the whole stored model the check
  compared before (adler32 over every array), for comparison;
- ``store.stored_check`` of an entry just parsed (after undo or file load:
  every embedding read, each record shared with the previous check when equal);
- ``sync.synced_fields``: an edit's key hashes (every key drawing's offsets
  and positions read) and with ``unchanged=True`` (the live check's records);
- ``edit_model`` with an edit that changes nothing but the token (what every
  edit pays on the Blender side besides its own work);

with the stored property's size, the machine's load before and after.

    .venv/py3.13-bpy5.3.0/bin/python bench/bench_store_check.py [--keys 8,128] [--runs 30]
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
_argv, sys.argv = sys.argv, sys.argv[:1]
sys.path.insert(0, HERE)
import bench_first_result as F  # noqa: E402  (loads the checkout and Blender)
from bench_key_check import registered_scene  # noqa: E402
sys.argv = _argv

import bpy  # noqa: E402

from transient_embeddings.grease_pencil import animated, session, store, sync  # noqa: E402

clock = time.perf_counter


def median_ms(fn, runs):
    fn()
    ts = []
    for _ in range(runs):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return 1e3 * float(np.median(ts))


def case(n_keys, runs):
    obj = registered_scene(n_keys)
    layer = animated.layers_of(obj)[0]
    data, key, entry, source = layer.data, layer.key, layer.entry, layer.source
    model = layer.model()
    out = {}
    out["verified (the check before an edit)"] = median_ms(lambda: store.verified(data, key, entry), runs)
    out["model_digest (the whole-model checksum it replaces)"] = median_ms(lambda: store.model_digest(entry), runs)
    out["stored_check of a parsed entry"] = median_ms(lambda: store.stored_check(data, key, entry), runs)
    out["synced_fields (key drawings read)"] = median_ms(lambda: sync.synced_fields(source, model), runs)
    out["synced_fields (unchanged: the live check's records)"] = median_ms(
        lambda: sync.synced_fields(source, model, unchanged=True), runs)
    out["edit_model of a no-op edit"] = median_ms(lambda: session.edit_model(obj, layer.name, lambda m: None), runs)
    out["stored property (MB)"] = F.stored_bytes(obj) / 1e6
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--keys", default="8,128")
    p.add_argument("--runs", type=int, default=30)
    args = p.parse_args(argv)
    F.B.package.register()
    print(f"bpy {bpy.app.version_string}, commit {F.commit()}, load before: {os.getloadavg()}")
    keys = [int(k) for k in args.keys.split(",")]
    res = {k: case(k, args.runs) for k in keys}
    names = list(res[keys[0]])
    print("| keys | " + " | ".join(names) + " |")
    print("|---:|" + "---:|" * len(names))
    for k in keys:
        print(f"| {k} | " + " | ".join(f"{res[k][n]:.2f}" for n in names) + " |")
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
