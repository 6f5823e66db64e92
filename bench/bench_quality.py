# SPDX-License-Identifier: GPL-3.0-or-later
"""Quality against the peer: our inbetweens and Blender's Interpolate Sequence
against a known ground-truth motion, headless, on the same keys.

Each case is a rough multi-stroke drawing A (``tools/drawings.rough_fish``,
34 strokes) moved by a known continuous family of motions ``M(p, t)``
(``M(p, 0) = p``) plus a translation ``t * MOVE``:

- ``turn 30`` / ``turn 150``: rotation by ``t * θ`` about the drawing's centre;
- ``bend``: ``y += t * b * (x - cx)²`` (a smooth non-rigid bend);
- ``squash``: volume-preserving, ``sy = 1 + t (s - 1)``, ``sx = 1 / sy``;
- ``scale``: uniform, ``1 + t (s - 1)`` about the centre;
- ``topology``: a small turn, with the lower fin's strokes dropped from the
  second key and three bubbles that only the second key has.

The second key B is ``M(·, 1)`` of A redrawn the way a next rough differs
(:func:`redraw`): strokes resampled, jittered, split, merged with a
neighbour, some reversed, then shuffled, so neither stroke order nor count is
shared with A.

Both tools run through Blender as a user would, keys at frames 1 and
``1 + N`` (``N`` intervals, ``N - 1`` inbetweens; both tools use linear
timing, so inbetween ``k`` is at ``t = k / N``):

- the built-in: ``bpy.ops.grease_pencil.interpolate_sequence()`` with its
  default settings (``type='LINEAR'``), the inbetweens read back from the
  layer;
- ours: ``transient.animate_layer`` on the layer, ``transient.register``
  (defaults: pre-alignment AUTO) at a frame inside the interval, then
  ``scene.frame_set(f)`` and the output layer's drawing read at each
  inbetween frame.

Errors, per inbetween, against the truth ``M(A, t)``: the symmetric Chamfer
distance (the mean of both directed mean nearest-point distances) between
strokes densified to ``diagonal / 400``, divided by the diagonal of A's
bounding box; "fit" after the best translation (the path of the drawing as a
whole is a convention: ours moves the lattice mean on a line, the truth
moves the centre on a line while turning), "raw" without.  Strokes only one
key has are compared on the side that has them: truth -> tool uses A's
dropped strokes for ``t <= 1/2`` and B's new strokes for ``t >= 1/2``; tool
-> truth uses every true stroke.  Two counts of strokes flying across the
drawing: ``fly``, points moving farther than the drawing's diameter between
consecutive inbetweens (strokes paired by index where the stroke structure
is unchanged); ``stray %``, drawn strokes whose mean distance to the truth
(after the best translation) is above 10 % of the diagonal.

    python bench/bench_quality.py [--small] [--cases a,b] [--frames N] [--images DIR | --no-images]

Pictures (``--images``, default ``docs/images/benchmarks``) need matplotlib
(development only: ``python -m pip install matplotlib`` into the venv; ``make
benchmarks`` does it); without it the table is still printed.
"""

import argparse
import os
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, HERE)
import bench_interpolate as B  # noqa: E402  (loads the package, imports bpy)

import bpy  # noqa: E402
import drawings as D  # noqa: E402
import figures  # noqa: E402

from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402

IMAGES = os.path.join(ROOT, "docs", "images", "benchmarks")
#: Translation of the whole drawing over the interval (added to every motion).
MOVE = np.array([0.4, 0.15])
#: Above this mean distance to the truth (fraction of the diagonal) a drawn stroke is a stray.
STRAY = 0.10
FRAMES, FRAMES_SMALL = 12, 4
SMALL_CASES = ("turn 30", "topology")


# -- motions -------------------------------------------------------------------------------

def _rot(p, c, angle):
    ca, sa = np.cos(angle), np.sin(angle)
    q = p - c
    return np.stack([ca * q[:, 0] - sa * q[:, 1], sa * q[:, 0] + ca * q[:, 1]], 1) + c


def motion(kind, amount):
    """``f(p, t, c)``: the family of motions of a case (``c`` the centre)."""
    if kind == "turn":
        core = lambda p, t, c: _rot(p, c, np.radians(amount) * t)  # noqa: E731
    elif kind == "bend":
        def core(p, t, c):
            q = p.copy()
            q[:, 1] += t * amount * (p[:, 0] - c[0]) ** 2
            return q
    elif kind == "squash":
        def core(p, t, c):
            sy = 1 + t * (amount - 1)
            return (p - c) * [1 / sy, sy] + c
    elif kind == "scale":
        core = lambda p, t, c: (p - c) * (1 + t * (amount - 1)) + c  # noqa: E731
    else:
        raise ValueError(kind)
    return lambda p, t, c: core(p, t, c) + t * MOVE


# -- drawings ------------------------------------------------------------------------------

def polylines(s):
    return [s.points[s.offsets[i]:s.offsets[i + 1]] for i in range(s.n_strokes)]


def redraw(lines, seed, jitter=0.008, split_prob=0.3, merge_prob=0.3, reverse_prob=0.5, resample=1.3):
    """The drawing stroked again, the way a next rough differs from the last.

    Resampled (another point spacing), jittered, strokes split in two, merged
    with the next stroke when its start is near (one stroke over both),
    reversed, and shuffled: neither order nor count matches the input.
    """
    rng = np.random.default_rng(seed)
    out = []
    for p in lines:
        seg = np.hypot(*np.diff(p, axis=0).T)
        cum = np.concatenate([[0], np.cumsum(seg)])
        s = np.linspace(0, cum[-1], max(2, int(len(p) / resample)))
        q = np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], 1)
        out.append(q + jitter * rng.standard_normal(q.shape))
    merged = []
    for q in out:
        if merged and rng.random() < merge_prob and np.hypot(*(merged[-1][-1] - q[0])) < 0.25:
            merged[-1] = np.concatenate([merged[-1], q])
        else:
            merged.append(q)
    pieces = []
    for q in merged:
        if len(q) > 8 and rng.random() < split_prob:
            k = int(rng.integers(4, len(q) - 4))
            pieces += [q[:k + 1], q[k:]]
        else:
            pieces.append(q)
    pieces = [q[::-1] if rng.random() < reverse_prob else q for q in pieces]
    order = rng.permutation(len(pieces))
    return [pieces[i] for i in order]


def strokes_of(lines, radius=0.01):
    return D.to_strokes(lines, [np.full(len(p), radius) for p in lines])


CASES = {
    # name: (motion kind, amount, dropped-from-B, new-in-B)
    "turn 30": ("turn", 30.0, False, False),
    "turn 150": ("turn", 150.0, False, False),
    "bend": ("bend", 0.35, False, False),
    "squash": ("squash", 0.6, False, False),
    "scale": ("scale", 1.6, False, False),
    "topology": ("turn", 20.0, True, True),
}


class Case:
    """The keys of one case and its truth at any t."""

    def __init__(self, name, seed=1):
        kind, amount, drop, add = CASES[name]
        self.name = name
        self.move = motion(kind, amount)
        a = D.rough_fish(seed=seed)            # 34 strokes: body 14, tail 6, eye 4, fins 5 + 5
        self.a = a
        lines = polylines(a)
        lo, hi = a.points.min(axis=0), a.points.max(axis=0)
        self.center = 0.5 * (lo + hi)
        self.diag = float(np.hypot(*(hi - lo)))
        self.diameter = self.diag
        n = len(lines)
        self.dropped = set(range(n - 5, n)) if drop else set()      # the lower fin
        self.kept = [i for i in range(n) if i not in self.dropped]
        # strokes only B has, drawn in A's frame then moved: three bubbles near the mouth
        self.new = []
        if add:
            for k, (d, r) in enumerate([((-1.25, 0.3), 0.09), ((-1.4, 0.6), 0.07), ((-1.3, 0.9), 0.05)]):
                self.new += polylines(D.rough_ball(d, r, seed=20 + k, n_strokes=2))
        self.lines = lines
        moved = [self.move(lines[i], 1.0, self.center) for i in self.kept]
        moved += [self.move(p, 1.0, self.center) for p in self.new]
        self.b = strokes_of(redraw(moved, seed=seed + 100))

    def truth(self, t, side="all"):
        """Polylines of the truth at t: every stroke (``side='all'``), or the
        strokes a key shown at t has (one-key strokes on their key's half)."""
        out = [self.move(self.lines[i], t, self.center) for i in self.kept]
        if side == "all" or t <= 0.5:
            out += [self.move(self.lines[i], t, self.center) for i in sorted(self.dropped)]
        if side == "all" or t >= 0.5:
            out += [self.move(p, t, self.center) for p in self.new]
        return out


# -- metrics -------------------------------------------------------------------------------

def densify(lines, h):
    """Points every ``h`` along each polyline (its ends kept)."""
    out = []
    for p in lines:
        if len(p) < 2:
            out.append(p)
            continue
        seg = np.hypot(*np.diff(p, axis=0).T)
        cum = np.concatenate([[0], np.cumsum(seg)])
        s = np.linspace(0, cum[-1], max(2, int(np.ceil(cum[-1] / h)) + 1))
        out.append(np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], 1))
    return np.concatenate(out) if out else np.zeros((0, 2))


def chamfer(p, q, tree_q=None, d=(0.0, 0.0)):
    """Symmetric Chamfer distance of point sets p + d and q (mean of both directed means)."""
    p = p + d
    tree_q = tree_q or cKDTree(q)
    a = tree_q.query(p)[0]
    b = cKDTree(p).query(q)[0]
    return 0.5 * (a.mean() + b.mean())


def best_translation(p, q, iters=20, sample=2000):
    """(d, distance): the translation of p (by ICP on both directions) that
    minimises the symmetric Chamfer distance to q; starts from 0 and from the
    centroid difference, keeps the best.  Runs on evenly strided samples of
    at most ``sample`` points of each set (the caller measures on all)."""
    p = p[::max(1, len(p) // sample)]
    q = q[::max(1, len(q) // sample)]
    tree_q = cKDTree(q)
    best = (np.zeros(2), chamfer(p, q, tree_q))
    for d in (np.zeros(2), q.mean(axis=0) - p.mean(axis=0)):
        for _ in range(iters):
            pd = p + d
            _, i = tree_q.query(pd)
            _, j = cKDTree(pd).query(q)
            step = 0.5 * ((q[i] - pd).mean(axis=0) + (q - pd[j]).mean(axis=0))
            d = d + step
            if np.hypot(*step) < 1e-6:
                break
        c = chamfer(p, q, tree_q, d)
        if c < best[1]:
            best = (d, c)
    return best


def frame_errors(case, t, drawn, h):
    """Errors of one inbetween (``drawn``: polylines) against the truth at t."""
    if not drawn:
        return {"raw": np.inf, "fit": np.inf, "p95": np.inf, "stray": 1.0, "n": 0}
    p = densify(drawn, h)
    shown = densify(case.truth(t, "shown"), h)
    every = densify(case.truth(t, "all"), h)
    tree_every = cKDTree(every)

    def sym(d):
        a = tree_every.query(p + d)[0]                 # tool -> every true stroke
        b = cKDTree(p + d).query(shown)[0]             # the strokes shown at t -> tool
        return 0.5 * (a.mean() + b.mean()), float(np.percentile(np.concatenate([a, b]), 95))
    d, _ = best_translation(p, shown)
    # the ICP answer (on samples) is kept only where it beats no translation on all points
    (raw, _), (fit, p95) = sym(np.zeros(2)), sym(d)
    if raw < fit:
        d, (fit, p95) = np.zeros(2), sym(np.zeros(2))
    per_stroke = [tree_every.query(densify([s], h) + d)[0].mean() for s in drawn]
    stray = float(np.mean(np.asarray(per_stroke) > STRAY * case.diag))
    return {"raw": raw / case.diag, "fit": fit / case.diag, "p95": p95 / case.diag, "stray": stray,
            "n": len(drawn)}


def flying(frames, diameter):
    """Points moving farther than ``diameter`` between consecutive drawings
    (pairs with the same stroke structure only): (flying points, points compared)."""
    n_fly = n = 0
    for s0, s1 in zip(frames, frames[1:]):
        if s0 is None or s1 is None or not np.array_equal(s0.offsets, s1.offsets):
            continue
        step = np.hypot(*(s1.points - s0.points).T)
        n_fly += int(np.sum(step > diameter))
        n += len(step)
    return n_fly, n


# -- the two tools, through Blender ----------------------------------------------------------

def run_builtin(case, frames):
    """{frame: Strokes} of ``interpolate_sequence`` (defaults) between keys 1 and 1 + frames."""
    obj = B.fresh_scene(case.a, case.b, key_b=1 + frames)
    with bpy.context.temp_override(object=obj, active_object=obj):
        res = bpy.ops.grease_pencil.interpolate_sequence()
    assert res == {'FINISHED'}, res
    layer = obj.data.layers[B.LAYER]
    out = {}
    for f in range(2, 1 + frames):
        fr = layer.get_frame_at(f)
        out[f] = dio.read_drawing(fr.drawing) if fr is not None and fr.frame_number == f else None
    return out


def run_ours(case, frames):
    """{frame: Strokes} of the output layer after animate_layer + register (defaults)."""
    obj = B.fresh_scene(case.a, case.b, key_b=1 + frames)
    res = bpy.ops.transient.animate_layer()
    assert res == {'FINISHED'}, res
    bpy.context.scene.frame_set(2)
    res = bpy.ops.transient.register()
    assert res == {'FINISHED'}, res
    out_layer = obj.data.layers[B.LAYER + " (inbetweens)"]
    out = {}
    for f in range(2, 1 + frames):
        bpy.context.scene.frame_set(f)
        fr = out_layer.get_frame_at(f)
        out[f] = dio.read_drawing(fr.drawing) if fr is not None else None
    return out


def evaluate(case, drawn, frames):
    h = case.diag / 400
    per = {}
    for f, s in drawn.items():
        t = (f - 1) / frames
        per[f] = frame_errors(case, t, polylines(s) if s is not None else [], h)
    fly, compared = flying([drawn[f] for f in sorted(drawn)], case.diameter)
    vals = lambda k: np.array([e[k] for e in per.values()])  # noqa: E731
    return {"per_frame": per, "mean": float(vals("fit").mean()), "max": float(vals("fit").max()),
            "raw_mean": float(vals("raw").mean()), "raw_max": float(vals("raw").max()),
            "p95": float(vals("p95").max()), "stray": float(vals("stray").mean()), "fly": fly, "fly_of": compared,
            "strokes": int(np.median(vals("n")))}


TOOLS = (("Blender Interpolate Sequence", run_builtin), ("Transient Embeddings", run_ours))
SHORT = {"Blender Interpolate Sequence": "built-in", "Transient Embeddings": "ours"}


def run(cases, frames, images=None, log=print):
    """Run every case with both tools; returns {case: {tool: result}} and writes pictures."""
    B.package.register()
    results = {}
    try:
        for name in cases:
            case = Case(name)
            results[name] = {}
            shown = {}
            for tool, fn in TOOLS:
                t0 = time.perf_counter()
                drawn = fn(case, frames)
                r = evaluate(case, drawn, frames)
                r["seconds"] = time.perf_counter() - t0
                results[name][tool] = r
                shown[tool] = drawn
            results[name]["_case"] = (case.a.n_strokes, case.b.n_strokes)
            if images:
                picture(case, shown, frames, os.path.join(images, f"{name.replace(' ', '_')}.png"), log)
    finally:
        B.package.unregister()
    return results


# -- output --------------------------------------------------------------------------------

def table(results):
    """The Markdown table: case x tool x error (fit and raw) mean / max, strays, flying points."""
    rows = ["| case | strokes A → B | tool | mean | max | raw mean | raw max | p95 | stray % | fly |",
            "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for name, by_tool in results.items():
        na, nb = by_tool["_case"]
        for tool, _ in TOOLS:
            r = by_tool[tool]
            rows.append(f"| {name} | {na} → {nb} | {tool} | {100 * r['mean']:.2f} % | {100 * r['max']:.2f} % | "
                        f"{100 * r['raw_mean']:.2f} % | {100 * r['raw_max']:.2f} % | {100 * r['p95']:.1f} % | "
                        f"{100 * r['stray']:.0f} | {r['fly']} / {r['fly_of']} |")
    return "\n".join(rows)


def picture(case, shown, frames, path, log=print):
    """Both tools' inbetweens at t = 1/4, 1/2, 3/4 (nearest frames) over the truth."""
    plt = figures.pyplot(f"picture for '{case.name}'", log)
    if plt is None:
        return None
    from matplotlib.collections import LineCollection
    ts = (0.25, 0.5, 0.75)
    fs = [1 + int(round(t * frames)) for t in ts]
    everything = [case.a.points, case.b.points] + [np.concatenate(case.truth(t)) for t in ts]
    for drawn in shown.values():
        everything += [drawn[f].points for f in fs if drawn.get(f) is not None and drawn[f].n_points]
    allp = np.concatenate(everything)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.04 * (hi - lo).max()
    span = hi - lo + 2 * pad
    panel_w = 3.4                                   # inches; panel height follows the drawing
    panel_h = max(panel_w * span[1] / span[0], 2.2)
    fig, axes = plt.subplots(2, 4, figsize=(4 * panel_w, 2 * panel_h + 0.8), dpi=80)
    colors = {"Blender Interpolate Sequence": "#c0392b", "Transient Embeddings": "#1f5fbf"}

    def draw(ax, lines, color, lw, alpha=1.0):
        ax.add_collection(LineCollection(lines, colors=color, linewidths=lw, alpha=alpha, capstyle="round"))

    def widths(s):
        """Line widths following each stroke's mean radius (the cross-fade thins strokes)."""
        r = s.point_attrs.get("radius")
        if r is None:
            return 0.9
        mean = np.add.reduceat(r, s.offsets[:-1]) / np.maximum(np.diff(s.offsets), 1)
        return np.clip(1.2 * mean / 0.01, 0.1, 2.0)

    for row, (tool, _) in enumerate(TOOLS):
        for col in range(4):
            ax = axes[row, col]
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
        ax = axes[row, 0]
        if row == 0:
            draw(ax, polylines(case.a), "black", 1.0)
            draw(ax, polylines(case.b), "#999999", 1.0)
            ax.set_title(f"keys: A ({case.a.n_strokes} strokes, black), B ({case.b.n_strokes}, grey)",
                         fontsize=9)
        else:
            ax.axis("off")
            ax.text(0.02, 0.5, f"{case.name}\n\nthick grey: truth M(A, t)\nblue: Transient Embeddings\n"
                    "red: Blender Interpolate\nSequence (defaults)\nline width: stroke radius\nerror: Chamfer / diagonal", fontsize=10, va="center",
                    transform=ax.transAxes)
        for col, (t, f) in enumerate(zip(ts, fs), start=1):
            ax = axes[row, col]
            draw(ax, case.truth(t, "shown"), "#bbbbbb", 4.0)
            s = shown[tool].get(f)
            if s is not None:
                draw(ax, polylines(s), colors[tool], widths(s))
            err = 100 * frame_errors(case, (f - 1) / frames, polylines(s) if s is not None else [],
                                     case.diag / 400)["fit"]
            ax.set_title(f"{SHORT[tool]}, t = {(f - 1) / frames:.2f}: error {err:.2f} %", fontsize=9,
                         color=colors[tool])
    fig.text(0.995, 0.005, f"bench/bench_quality.py: {B.machine()}; "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}", fontsize=6, ha="right", va="bottom",
             color="#666666")
    return figures.save(fig, path, "picture", log)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--small", action="store_true",
                   help=f"reduced size: cases {', '.join(SMALL_CASES)}, {FRAMES_SMALL} intervals, no pictures")
    p.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    p.add_argument("--frames", type=int, default=0, help=f"interval length N in frames (default {FRAMES})")
    p.add_argument("--images", default=None, help=f"folder for the pictures (default {IMAGES})")
    p.add_argument("--no-images", action="store_true", help="print the table only")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()] or (
        list(SMALL_CASES) if args.small else list(CASES))
    frames = args.frames or (FRAMES_SMALL if args.small else FRAMES)
    images = None if (args.no_images or (args.small and args.images is None)) else (args.images or IMAGES)
    t0 = time.perf_counter()
    results = run(cases, frames, images)
    print(f"\nQuality against the truth: keys at frames 1 and {1 + frames}, {frames - 1} inbetweens "
          f"(t = k/{frames}); error = symmetric Chamfer distance / diagonal, after the best translation "
          "(raw: without); seeds fixed")
    print(f"machine: {B.machine()}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(table(results))
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
