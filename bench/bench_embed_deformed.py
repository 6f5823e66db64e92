# SPDX-License-Identifier: GPL-3.0-or-later
"""``Lattice.embed_deformed`` of the registered end key, step by step (issue 27).

The Table 1 keys of ``bench_engine`` animated and registered as the
operators do; then the end key's strokes are embedded in the registered
lattice (what the first bake and the first scrub's first frame do,
``Embedding`` refit of the end key).  Prints the median time of ``--runs``
calls of ``embed_deformed`` (with the strokes' offsets) and of its steps
(the cell coefficients and boxes, ``grid.box_candidates``, the inverse
bilinear solve of the candidate pairs, the outside points'
``extrapolate_runs``) and the minor page faults per call, with the machine's load.  ``--save FILE`` writes the
inputs (rest cells, cell size, origin, V, points, offsets) to an ``.npz``::

    python bench/bench_embed_deformed.py [ROOT] [--runs 300] [--clock process|wall] [--save F]
"""

import argparse
import os
import resource
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default=HERE)
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--clock", choices=("process", "wall"), default="process")
    ap.add_argument("--save")
    args = ap.parse_args()
    root = os.path.abspath(args.root)
    sys.path.insert(0, os.path.join(root, "tools"))
    import devpkg
    devpkg.load()
    import numpy as np
    import drawings as D
    from scipy.spatial import cKDTree
    from transient_embeddings.core import grid
    from transient_embeddings.core.animation import LayerAnimation
    from transient_embeddings.core.bilinear import inverse_bilinear_rows, quad_coeffs
    from transient_embeddings.core import lattice as L
    from transient_embeddings.core.outside import extrapolate_runs

    clock = time.process_time if args.clock == "process" else time.perf_counter
    a, b = D.table1_keys()
    m = LayerAnimation.from_key_drawings({1: a, 11: b}, 21, D.TABLE1_CELL)
    eid = m.embeddings_starting(1)[0][0].id
    m.register_many([eid], 1, b)
    e = m.embedding(eid)
    k = e.keys[-1]
    lat, V, p, off = e.lattice, k.V, k.strokes.points, k.strokes.offsets
    if args.save:
        np.savez(args.save, cells=lat.cells, cell_size=lat.cell_size, origin=lat.origin,
                 V=V, points=p, offsets=off)

    quads = np.take(V, lat.cell_corners, axis=0)
    co = quad_coeffs(quads)
    centres, radius, lo, hi = L._quad_boxes(quads)
    pi, ci = grid.box_candidates(p, lo, hi)
    c = np.take(np.ascontiguousarray(co.T), ci, axis=1)
    hx, hy = np.take(p[:, 0], pi) - c[0], np.take(p[:, 1], pi) - c[1]
    emb = lat.embed_deformed(p, V, offsets=off)
    outside = emb.outside

    def outside_part():
        cell = np.where(outside, -1, emb.cell)
        uv = np.where(outside[:, None], np.nan, emb.uv)
        extrapolate_runs(lat.cells, p, outside, off, cell, uv, co, cKDTree(centres))

    table = {
        "embed_deformed(offsets)": lambda: lat.embed_deformed(p, V, offsets=off),
        "  quads + quad_coeffs": lambda: quad_coeffs(np.take(V, lat.cell_corners, axis=0)),
        "  _quad_boxes": lambda: L._quad_boxes(quads),
        "  grid.box_candidates": lambda: grid.box_candidates(p, lo, hi),
        "  gather coefficient rows": lambda: np.take(np.ascontiguousarray(co.T), ci, axis=1),
        "  inverse_bilinear_rows": lambda: inverse_bilinear_rows(hx, hy, c),
        "  extrapolate_runs (+ tree)": outside_part,
    }
    rows = {}
    for name, fn in table.items():
        fn()
        ts = []
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(args.runs):
            t0 = clock()
            fn()
            ts.append(clock() - t0)
        faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / args.runs
        rows[name] = (1e3 * float(np.median(ts)), faults)
    print(f"{root}: {args.clock} clock, ms, median of {args.runs}; load {os.getloadavg()[0]:.2f}")
    print(f"  {len(p)} points, {len(off) - 1} strokes, {lat.n_cells} cells, {len(pi)} candidate pairs, "
          f"{int(outside.sum())} outside")
    print(f"  {'':34s} {'ms':>8s} {'faults':>8s}  (minor page faults per call)")
    for name, (t, faults) in rows.items():
        print(f"  {name:34s} {t:8.3f} {faults:8.1f}")


if __name__ == "__main__":
    main()
