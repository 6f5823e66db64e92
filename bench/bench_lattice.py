# SPDX-License-Identifier: GPL-3.0-or-later
"""The lattice build and embedding, step by step, on the Table 1 keys (issue 27).

The two keys of ``bench_engine`` (Table 1's fish and its bent, moved,
re-stroked copy; float32 points as Blender stores them) at the Table 1 cell
size.  Prints, per key, the median time of ``--runs`` calls of
``Lattice.from_strokes`` and of its steps (the segments, the claimed cells
``grid.covered_cells``, the grown cells ``grid.build``, the ``Lattice``
constructor), then of what Register and the first frames call on a built
lattice (``embed`` of the resampled strokes, ``find_cells``, ``grid_coords``,
``bilinear_matrix``, ``Strokes.resampled_points``), with the machine's load.
``--clock process`` (the default; ``wall`` is the other) suits a loaded
machine::

    python bench/bench_lattice.py [ROOT] [--runs 300] [--clock process|wall]
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", nargs="?", default=HERE)
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--clock", choices=("process", "wall"), default="process")
    args = ap.parse_args()
    root = os.path.abspath(args.root)
    sys.path.insert(0, os.path.join(root, "tools"))
    import devpkg
    devpkg.load()
    import numpy as np
    import drawings as D
    from transient_embeddings.core import grid
    from transient_embeddings.core.lattice import MAX_CELLS, Lattice

    clock = time.process_time if args.clock == "process" else time.perf_counter
    keys = list(D.table1_keys())
    h = D.TABLE1_CELL

    def steps(s):
        """The steps of from_strokes, each a call of its own (for the split only)."""
        seg = s.segments()
        p = s.points
        o = Lattice.default_origin(p, h)
        q = (p - o) / h
        isolated = np.ones(len(p), bool)
        isolated[seg.reshape(-1)] = False
        keys_ = grid.covered_cells(q, seg, isolated, h, MAX_CELLS, True)
        cells = grid.decode(keys_)
        built = grid.build(cells, h, MAX_CELLS, True, True) if hasattr(grid, "build") else \
            grid.grow(np.zeros((0, 2), np.int64), cells, h, MAX_CELLS, True, True)
        lat = Lattice(built, h, o)
        return {
            "Lattice.from_strokes": lambda: Lattice.from_strokes(s, h),
            "  Strokes.segments": s.segments,
            "  grid.covered_cells": lambda: grid.covered_cells(q, seg, isolated, h, MAX_CELLS, True),
            "  grid.build (grow)": (lambda: grid.build(cells, h, MAX_CELLS, True, True)) if hasattr(grid, "build")
            else (lambda: grid.grow(np.zeros((0, 2), np.int64), cells, h, MAX_CELLS, True, True)),
            "  Lattice(cells)": lambda: Lattice(built, h, o),
            "Strokes.resampled_points(h/2)": lambda: s.resampled_points(h / 2),
            "Lattice.embed(resampled)": lambda: lat.embed(src),
            "Lattice.find_cells(cells)": lambda: lat.find_cells(built),
            "Lattice.grid_coords(points)": lambda: lat.grid_coords(p),
            "Lattice.bilinear_matrix": lambda: lat.bilinear_matrix(emb),
        }, lat

    rows = {}
    info = []
    for s in keys:
        table, lat = steps(s)
        src = s.resampled_points(h / 2)
        emb = lat.embed(src)
        info.append(f"{s.n_strokes} strokes, {s.n_points} points, {lat.n_cells} cells, "
                    f"{len(src)} resampled points")
        for name, fn in table.items():
            fn()                                            # warm
            ts = []
            for _ in range(args.runs):
                t0 = clock()
                fn()
                ts.append(clock() - t0)
            rows.setdefault(name, []).append(1e3 * float(np.median(ts)))
    print(f"{root}: {args.clock} clock, ms, median of {args.runs}; load {os.getloadavg()[0]:.2f}")
    for i, line in enumerate(info):
        print(f"  key {i + 1}: {line}")
    print(f"  {'':34s} {'key 1':>8s} {'key 2':>8s}")
    for name, (t1, t2) in rows.items():
        print(f"  {name:34s} {t1:8.3f} {t2:8.3f}")


if __name__ == "__main__":
    main()
