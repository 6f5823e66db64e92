# SPDX-License-Identifier: GPL-3.0-or-later
"""The spacing chart drawn beside an embedding in the viewport (§5.1, Fig. 11).

A root module: pure numpy on engine values (no Blender data access). The
modal ``transient.edit_spacing`` and the persistent overlay both draw the
chart from here, computed from the model at draw time (so a key moved in
the dope sheet, which retimes the chart, is drawn with its new ticks).

Layout (drawing-plane coordinates, the plane of the layer's model)
------------------------------------------------------------------
A vertical bar to the left of a bounding box ``bbox`` (the active
embedding's lattice at the current frame): ``x = lo_x - GAP * size`` with
``size`` the larger side of the box; the bar is as tall as the box (at least
``MIN_HEIGHT * size``), centred on it. **The start key (t = 0) is at the top,
the end key (t = 1) at the bottom**, like a hand-drawn chart read downward:
a tick of value ``t`` sits at ``y = y_top - t * length``. One horizontal
tick per frame ``f0..f1`` at height ``S(f)``; the two key ticks are twice as
long, the current frame's tick is highlighted.

Functions (the signatures other modules call)
---------------------------------------------
``chart_layout(bbox) -> ChartLayout``
    ``bbox = (lo (2,), hi (2,))`` -> ``ChartLayout(x, y_top, length, half)``:
    the bar's x, its top (t = 0), its length and an inner tick's half width.
``chart_geometry(chart_values (F,), frames (F,), bbox, current_frame=None, active_frame=None, matched=()) -> dict``
    Segment endpoints ``(2M, 2)`` float64 (consecutive rows are one segment)
    under ``'bar'`` (key to key), ``'ticks'`` (inner frames), ``'keys'`` (the
    two key ticks), ``'current'`` (the current frame's tick, or empty),
    ``'active'`` (the tick being dragged, or empty), ``'matched'`` (the ticks
    next to a key whose speed is matched, C1 timing, or empty); points ``(P, 2)`` under
    ``'key_points'`` (the two key ends), ``'tick_points'`` (inner ticks on the
    bar, in frame order), ``'current_point'`` (0 or 1 row); and ``'frames'``
    ``(F,)`` int64.
``pick_tick(chart_values, frames, bbox, point (2,), radius=None) -> int | None``
    The inner frame (strictly between the keys: the key ticks never move)
    whose tick segment is nearest ``point``, if within ``radius`` (default
    ``PICK * length``); else None.
``value_at(bbox, y) -> float``
    The tick value ``t`` in ``[0, 1]`` at plane height ``y`` (clamped): the
    inverse of the layout's ``y_top - t * length``.
``tick_y(bbox, t) -> float or ndarray``
    Plane height of value(s) ``t``.
``embedding_chart(model, e, s, frame) -> (chart_values (F,), frames (F,), bbox)``
    The inputs above for segment ``s`` of embedding ``e`` of a
    :class:`~.core.animation.LayerAnimation`, bbox of ``V`` at ``frame``: the
    chart that times the segment (``model.timing``, a matched speed included).
``matched_frames(model, e, s) -> tuple of int``
    The frames next to a key of the segment whose speed is matched (the
    ticks C1 timing sets, drawn marked).
``draw_lists(geometry, to_world, rgb, width=2.0) -> (lines, points)``
    ``geometry`` mapped by ``to_world((N, 2)) -> (N, 3)`` into the lists
    :func:`.viewport_draw.draw_geometry` takes.
``clamped_value(chart, frame, value) -> float``
    ``value`` clamped by :meth:`~.core.spacing.SpacingChart.set_tick`'s rule
    (``S(f-1) < S(f) < S(f+1)``, :data:`~.core.spacing.CLAMP_EPS` of the gap
    from each neighbour), rounded to a float32 (what an operator property
    holds) without leaving the open range.
"""

from collections import namedtuple

import numpy as np

from .core.errors import SpacingError
from .core.spacing import CLAMP_EPS, SpacingChart

#: Gap between the bounding box and the bar, times the box's larger side.
GAP = 0.15
#: Shortest bar, times the box's larger side (a flat lattice still gets a chart).
MIN_HEIGHT = 0.5
#: Half width of an inner tick, times the bar's length (key ticks: twice).
TICK = 0.035
#: Default pick radius, times the bar's length.
PICK = 0.05

#: Colours: the current frame (Blender's playhead blue), the dragged tick, the key ends.
CURRENT_RGB = (0.3, 0.55, 1.0)
MATCHED_RGB = (0.35, 0.9, 0.45)
ACTIVE_RGB = (1.0, 0.6, 0.1)
KEY_RGB = (1.0, 1.0, 1.0)

ChartLayout = namedtuple("ChartLayout", "x y_top length half")


def chart_layout(bbox):
    """Where the chart goes beside ``bbox = (lo (2,), hi (2,))`` (see the module docstring)."""
    lo, hi = (np.asarray(b, dtype=np.float64).reshape(2) for b in bbox)
    side = hi - lo
    size = float(np.max(side))
    if not (np.isfinite(size) and size > 0):
        size = 1.0
        if not np.all(np.isfinite(lo)):
            lo = np.zeros(2)
        hi = lo
    length = max(float(side[1]) if np.isfinite(side[1]) else 0.0, MIN_HEIGHT * size)
    cy = 0.5 * float(lo[1] + hi[1])
    return ChartLayout(float(lo[0]) - GAP * size, cy + 0.5 * length, length, TICK * length)


def tick_y(bbox, t):
    """Plane height of tick value(s) ``t`` (start key at the top)."""
    lay = chart_layout(bbox)
    if np.ndim(t):
        return lay.y_top - np.asarray(t, dtype=np.float64) * lay.length
    return lay.y_top - float(t) * lay.length


def value_at(bbox, y):
    """The tick value ``t`` in ``[0, 1]`` at plane height ``y`` (clamped)."""
    lay = chart_layout(bbox)
    return float(min(max((lay.y_top - float(y)) / lay.length, 0.0), 1.0))


def _segments(x, y, half):
    """(2M, 2) endpoints of horizontal segments centred at ``(x, y_i)``."""
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    out = np.empty((2 * len(y), 2))
    out[0::2, 0], out[1::2, 0] = x - half, x + half
    out[0::2, 1] = out[1::2, 1] = y
    return out


def chart_geometry(chart_values, frames, bbox, current_frame=None, active_frame=None, matched=()):
    """The chart's segments and points by role (see the module docstring).

    Parameters
    ----------
    chart_values : (F,) array_like of float
        ``S(f)`` at ``frames`` (the chart's ticks, 0 first and 1 last).
    frames : (F,) array_like of int
        ``f0..f1``.
    bbox : ((2,), (2,))
        Lower and upper corner of the box the chart stands beside.
    current_frame, active_frame : int, optional
        Frame whose tick is highlighted as current / as being dragged.
    matched : iterable of int
        Frames whose tick a matched speed sets (:func:`matched_frames`).

    Returns
    -------
    dict of float64 arrays: ``'bar', 'ticks', 'keys', 'current', 'active'``
    (2M, 2) segment endpoints; ``'key_points', 'tick_points', 'current_point'``
    (P, 2); ``'frames'`` (F,) int64.
    """
    t = np.asarray(chart_values, dtype=np.float64).reshape(-1)
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    if len(t) != len(frames) or len(t) < 2:
        raise SpacingError(f"a chart needs as many values as frames, at least 2 (got {len(t)} and {len(frames)})")
    lay = chart_layout(bbox)
    y = lay.y_top - t * lay.length
    x = lay.x
    empty = np.zeros((0, 2))

    def one(frame, half):
        hit = np.flatnonzero(frames == frame) if frame is not None else []
        return _segments(x, y[hit[:1]], half) if len(hit) else empty

    hit = np.flatnonzero(frames == current_frame) if current_frame is not None else []
    return {
        "bar": np.array([[x, y[0]], [x, y[-1]]]),
        "ticks": _segments(x, y[1:-1], lay.half),
        "keys": _segments(x, y[[0, -1]], 2.0 * lay.half),
        "current": one(current_frame, 1.6 * lay.half),
        "active": one(active_frame, 1.6 * lay.half),
        "matched": _segments(x, y[np.isin(frames, list(matched)) & (np.arange(len(t)) % (len(t) - 1) != 0)],
                             1.3 * lay.half),
        "key_points": np.array([[x, y[0]], [x, y[-1]]]),
        "tick_points": np.stack([np.full(len(t) - 2, x), y[1:-1]], axis=1),
        "current_point": np.array([[x, y[hit[0]]]]) if len(hit) else empty,
        "frames": frames,
    }


def pick_tick(chart_values, frames, bbox, point, radius=None):
    """The inner frame whose tick is nearest ``point`` within ``radius``, or None.

    The distance is to the tick's segment; the key ticks are never picked.
    """
    t = np.asarray(chart_values, dtype=np.float64).reshape(-1)
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    if len(t) <= 2:
        return None
    p = np.asarray(point, dtype=np.float64).reshape(2)
    if not np.all(np.isfinite(p)):
        return None
    lay = chart_layout(bbox)
    r = PICK * lay.length if radius is None else float(radius)
    y = lay.y_top - t[1:-1] * lay.length
    dx = max(abs(p[0] - lay.x) - lay.half, 0.0)
    d = np.hypot(dx, p[1] - y)
    i = int(np.argmin(d))
    return int(frames[1 + i]) if d[i] <= r else None


def embedding_chart(model, e, s, frame):
    """(chart values (F,), frames (F,), bbox) of segment ``s`` of embedding ``e``
    at ``frame``: the ticks of the chart that times it (its spacing chart, or
    the one a matched speed derives from it, ``model.timing``), beside its
    lattice ``V`` at ``frame``."""
    sp = model.timing(e, s)
    V, _ = model.lattice_at(e, s, min(max(frame, sp.f0), sp.f1))
    V = np.asarray(V, dtype=np.float64).reshape(-1, 2)
    return sp.ticks, sp.frames, (V.min(axis=0), V.max(axis=0))


def matched_frames(model, e, s):
    """Frames of segment ``s`` of ``e`` whose tick a matched speed sets: the
    frame after its start key and / or before its end key (C1 timing,
    ``model.speed_joins``), when the segment has more than one frame."""
    if e.segments[s].link is not None:
        return ()           # an unedited half of a split shows its parent interval
    start, end = model.speed_joins(e, s)
    f0, f1 = e.keys[s].frame, e.keys[s + 1].frame
    if f1 - f0 < 2:
        return ()
    return tuple(f for f, j in ((f0 + 1, start), (f1 - 1, end)) if j is not None)


def draw_lists(geometry, to_world, rgb, width=2.0):
    """(lines, points) for :func:`.viewport_draw.draw_geometry`.

    ``to_world`` maps (N, 2) plane points to (N, 3) world points; ``rgb`` is the
    embedding's colour (bar and inner ticks); keys are white, the current
    frame blue, the dragged tick orange.
    """
    rgb = tuple(float(c) for c in rgb[:3])

    def w(key):
        pts = geometry[key]
        return np.asarray(to_world(pts), dtype=np.float32).reshape(-1, 3) if len(pts) else np.zeros((0, 3), np.float32)

    lines = [(rgb + (1.0,), w("bar"), width), (rgb + (1.0,), w("ticks"), width),
             (KEY_RGB + (1.0,), w("keys"), width + 1.0)]
    for key, col in (("matched", MATCHED_RGB), ("current", CURRENT_RGB), ("active", ACTIVE_RGB)):
        if len(geometry.get(key, ())):
            lines.append((col + (1.0,), w(key), width + 1.0))
    points = [(KEY_RGB + (1.0,), w("key_points"), 7.0)]
    if len(geometry["current_point"]):
        points.append((CURRENT_RGB + (1.0,), w("current_point"), 6.0))
    return lines, points


def clamped_value(chart, frame, value):
    """``value`` clamped as ``chart.set_tick(frame, value, clamp=True)`` does,
    then rounded to float32 inside the open range ``(S(f-1), S(f+1))``."""
    k = int(frame) - chart.f0
    ticks = chart.ticks
    if not 0 < k < len(ticks) - 1:
        raise SpacingError(f"only ticks strictly between the keys can move: frame {frame} "
                           f"is not inside ({chart.f0}, {chart.f1})")
    lo, hi = float(ticks[k - 1]), float(ticks[k + 1])
    gap = hi - lo
    v = min(max(float(value), lo + CLAMP_EPS * gap), hi - CLAMP_EPS * gap)
    v32 = float(np.float32(v))
    if not lo < v32 < hi:
        v32 = float(ticks[k])   # the gap is below float32 resolution: the tick stays
    return v32
