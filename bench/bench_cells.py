# SPDX-License-Identifier: GPL-3.0-or-later
"""Lattice edits on the paper's Table 1 case (no Blender needed): §6 "Strokes & lattices".

The Table 1 fish (284 strokes, ~753 cells) registered onto its bent, moved and
re-stroked copy 12 frames later (pose-to-pose, the end key holding the
destination's strokes). Prints the time of one edit of each kind (the engine
part of ``transient.edit_cells`` / ``transient.set_cell_size``) and, for a
cell-size change, the largest change of the inbetweens over every frame of
the interval against the bound (half the larger of the two cell sizes),
measured as point-set distances both ways (a key that was an exact copy of the
carried strokes may show both sets after the change, cross-faded).

    python bench/bench_cells.py
"""

import os
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tools"))
import devpkg  # noqa: E402

devpkg.load()
import drawings  # noqa: E402
from transient_embeddings.core.animation import LayerAnimation  # noqa: E402
from transient_embeddings.core.lattice_edits import _stroke_cells  # noqa: E402


def case():
    src = drawings.table1_drawing(seed=1)
    dst = drawings.restroke(drawings.rough_fish(seed=2, strokes_per_part=(120, 60, 24, 40, 40), spacing=0.03,
                                                bend=0.12, angle=0.15, offset=(0.08, 0.05)), seed=3)
    m = LayerAnimation.from_key_drawings({1: src, 13: dst}, end_frame=25, cell_size=drawings.TABLE1_CELL)
    m.register(0, 1, dst)
    return m


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, 1e3 * (time.perf_counter() - t0)


def distance(a, b):
    return max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max())


def main():
    m = case()
    e = m.embeddings[0]
    h = e.lattice.cell_size
    print(f"Table 1 case: {e.keys[0].strokes.n_strokes} strokes, {e.lattice.n_cells} cells of {h:g}; "
          f"end key {e.keys[-1].strokes.n_strokes} strokes")
    rows = []
    beside = e.lattice.corners.max(axis=0) * [1.0, 0.0] + [3 * h, float(e.lattice.corners[:, 1].mean())]
    cells = m.brush_cells(e.id, [beside], 3 * h)
    n, ms = timed(lambda: m.copy().edit_cells(e.id, "ADD", cells))
    rows.append((f"edit_cells ADD, a brush of radius 3 cells ({n} cells)", ms))
    free = np.flatnonzero(~_stroke_cells(e))
    target = None
    for row in free:
        try:
            e.lattice.without_cells([row])
            target = e.lattice.cells[row]
            break
        except Exception:  # noqa: BLE001 - a cell that would split the lattice
            continue
    if target is not None:
        n, ms = timed(lambda: m.copy().edit_cells(e.id, "REMOVE", [target]))
        rows.append(("edit_cells REMOVE, one empty cell (coverage checked at every key)", ms))
    frames = range(1, 13)
    before = {f: m.evaluate(f).points for f in frames}
    for factor in (0.5, 2.0):
        c = m.copy()
        _, ms = timed(lambda: c.set_cell_size(e.id, factor * h))
        worst = max(distance(c.evaluate(f).points, before[f]) for f in frames)
        bound = 0.5 * max(h, factor * h)
        rows.append((f"set_cell_size x{factor:g} ({c.embeddings[0].lattice.n_cells} cells): worst inbetween "
                     f"change {worst:.4f} = {worst / max(h, factor * h):.3f} of the larger cell "
                     f"(bound 0.5)", ms))
        assert worst <= bound
    for text, ms in rows:
        print(f"{text:<100s} {ms:8.1f} ms")


if __name__ == "__main__":
    main()
