# SPDX-License-Identifier: GPL-3.0-or-later
"""Viewport overlay (F9): lattices in their embedding's colour, onion skin of inbetweens.

Drawn with the ``gpu`` module from a ``SpaceView3D`` POST_VIEW draw handler,
for the active Grease Pencil object's active animated layer, and only when
the Overlay panel's switches are on (``Scene.transient_settings``). While a
tool draws a layer's lattice itself (``transient.warp_lattice`` with its own
draw handler, :func:`..viewport_draw.lattice_claimed`), the stored lattices
of that layer are left out.

:func:`geometry` gathers world-space line segments and points (pure numpy,
tested headless); :func:`..viewport_draw.draw_geometry` draws them with the current view
matrices (tested into an off-screen buffer where ``gpu.init()`` exists, i.e.
the bpy 5.3 module); :func:`draw`, the handler, is a no-op in background
mode and turns itself off (one message on stderr) if drawing ever fails.
"""

import sys

import bpy
import numpy as np

from .. import viewport_draw
from ..core.errors import TransientError
from ..grease_pencil import context as gp_context
from ..grease_pencil import session
from ..viewport_draw import draw_geometry

#: Onion colours (before, after the current frame), like Grease Pencil's own.
ONION_BEFORE = (0.15, 0.75, 0.25)
ONION_AFTER = (0.25, 0.45, 0.95)
LATTICE_WIDTH = 1.5
ONION_WIDTH = 1.0

_handle = None
_broken = None
# (frame) -> strokes segment endpoints in the plane, per model object.
_onion_cache = {"model": None, "frames": {}}


def _segments_2d(strokes):
    """(2M, 2) endpoints and (2M,) depths of every stroke segment."""
    seg = strokes.segments()
    if len(seg) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    depth = strokes.point_attrs.get("depth")
    d = np.zeros(len(seg) * 2) if depth is None else np.asarray(depth, dtype=np.float64)[seg].reshape(-1)
    return strokes.points[seg].reshape(-1, 2), d


def lattice_lines(obj, layer, model, frame):
    """[(rgb, (2E, 3) float32 world endpoints)] of the lattices shown at ``frame``."""
    out = []
    for e, s in gp_context.shown_embeddings(model, frame):
        V, _ = model.lattice_at(e, s, frame)
        edges = e.lattice.edges()
        pts = gp_context.plane_to_world(obj, layer, model.plane, V[edges].reshape(-1, 2))
        out.append((tuple(e.color), pts.astype(np.float32)))
    return out


def onion_lines(obj, layer, model, frame, n_frames, opacity=0.35):
    """[(rgba, (2M, 3) float32)] of the inbetweens at ``frame ± 1..n_frames``.

    The nearest frames are the most opaque; frames outside the animation are
    skipped. Stroke evaluations are cached per model and frame.
    """
    if _onion_cache["model"] is not model:
        _onion_cache["model"], _onion_cache["frames"] = model, {}
    cache = _onion_cache["frames"]
    lo, hi = model.frame_range
    out = []
    for k in range(1, int(n_frames) + 1):
        alpha = opacity * (1.0 - (k - 1) / max(int(n_frames), 1))
        for f, rgb in ((frame - k, ONION_BEFORE), (frame + k, ONION_AFTER)):
            if not lo <= f <= hi:
                continue
            if f not in cache:
                if len(cache) > 64:
                    cache.clear()
                cache[f] = _segments_2d(model.evaluate(f))
            pts2, depth = cache[f]
            if len(pts2):
                pts = gp_context.plane_to_world(obj, layer, model.plane, pts2, depth).astype(np.float32)
                out.append((rgb + (alpha,), pts))
    return out


def _target(context):
    obj = gp_context.gp_object(context)
    name = gp_context.animated_layer_name(obj) if obj is not None else None
    if name is None:
        return None
    layer = obj.data.layers.get(name)
    try:
        return obj, layer, session.get_model(obj, name)
    except TransientError:
        return None


def geometry(context):
    """(lines [(rgba, (2M, 3) float32, width)], points [(rgba, (P, 3) float32, size)]) to draw
    for the active object in ``context``, following the Overlay settings."""
    settings = getattr(context.scene, "transient_settings", None) if context.scene else None
    if settings is None or not (settings.show_lattice or settings.show_onion):
        return [], []
    target = _target(context)
    if target is None:
        return [], []
    obj, layer, model = target
    frame = context.scene.frame_current
    lines, points = [], []
    if settings.show_onion:
        lines += [(rgba, pts, ONION_WIDTH) for rgba, pts in
                  onion_lines(obj, layer, model, frame, settings.onion_frames, settings.onion_opacity)]
    if settings.show_lattice and not viewport_draw.lattice_claimed(obj.name, layer.name):
        lines += [(rgb + (0.8,), pts, LATTICE_WIDTH) for rgb, pts in lattice_lines(obj, layer, model, frame)]
    return lines, points


def draw():
    """The POST_VIEW draw handler (never raises; a no-op in background mode)."""
    global _broken
    if _broken is not None or bpy.app.background:
        return
    try:
        context = bpy.context
        lines, points = geometry(context)
        region = context.region
        draw_geometry(lines, points, (region.width, region.height))
    except Exception as err:  # noqa: BLE001 - a draw handler must not raise
        _broken = str(err) or type(err).__name__
        print(f"Transient Embeddings: viewport overlay turned off: {_broken}", file=sys.stderr)


def register():
    global _handle, _broken
    _broken = None
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(draw, (), 'WINDOW', 'POST_VIEW')


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
    _onion_cache["model"], _onion_cache["frames"] = None, {}
