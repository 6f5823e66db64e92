# SPDX-License-Identifier: GPL-3.0-or-later
"""Guide layers: strokes the artist draws to shape a trajectory (§6 "Spacing &
trajectories": a sketched curve becomes a constraint's trajectory).

A guide layer is any layer of the object that is neither animated (a
source layer) nor an animation's output, so the live key-drawing rule does
not take its strokes in.  :func:`selected_guide_stroke` reads the one
selected stroke shown at a frame, in the animated layer's drawing plane;
:func:`delete_guide_stroke` is the stroke-writing edit that removes it.
"""

import numpy as np

from ..core.errors import TransientError
from . import active, drawing_io, layers, ownership, session
from .errors import OperatorInputError, SessionError

__all__ = ["guide_layers", "selected_guide_stroke", "delete_guide_stroke"]


def guide_layers(obj):
    """Names of the layers of ``obj`` that can hold guide strokes (in layer order)."""
    grease_pencil = obj.data
    animated = set(session.animated_layers(obj))
    return [la.name for la in grease_pencil.layers
            if la.name not in animated and ownership.source_of(grease_pencil, la) is None]


def _selected(layer, frame):
    """(drawing, (S,) bool selected strokes) of the drawing ``layer`` shows at ``frame``."""
    drawing = layers.drawing_at(layer, frame)
    if drawing is None:
        return None, np.zeros(0, bool)
    n = drawing.attributes.domain_size("CURVE")
    return drawing, drawing_io.selected_strokes(drawing, n)


def selected_guide_stroke(obj, animated_layer, frame, layer_name=""):
    """The one selected guide stroke shown at ``frame``, as points of the
    animated layer's drawing plane.

    Parameters
    ----------
    obj : Object
    animated_layer : str
        The animated layer whose plane the points are given in.
    frame : int
    layer_name : str
        The guide layer ('' : the first guide layer with a selected stroke).

    Returns
    -------
    (layer name, stroke index, (N, 2) float64 points)

    Raises
    ------
    OperatorInputError
        No selected stroke on a guide layer, several, or the named layer is animated.
    """
    grease_pencil = obj.data
    guides = guide_layers(obj)
    if layer_name:
        if grease_pencil.layers.get(layer_name) is None:
            raise OperatorInputError(f"'{obj.name}' has no layer '{layer_name}'")
        if layer_name not in guides:
            raise OperatorInputError(
                f"layer '{layer_name}' is animated (or an animation's output): draw the trajectory "
                "on a guide layer, a layer that is not animated")
        candidates = [layer_name]
    else:
        candidates = guides
    for name in candidates:
        drawing, sel = _selected(grease_pencil.layers[name], frame)
        idx = np.flatnonzero(sel)
        if len(idx) > 1:
            raise OperatorInputError(f"{len(idx)} strokes are selected on guide layer '{name}'; "
                                     "select the one stroke to use as the trajectory")
        if len(idx) == 1:
            break
    else:
        animated = [la.name for la in grease_pencil.layers if la.name not in guides
                    and _selected(la, frame)[1].any()]
        where = (f" (the selected stroke is on '{animated[0]}', which is animated)" if animated else "")
        raise OperatorInputError(
            f"no stroke is selected on a guide layer at frame {frame}{where}: draw the trajectory on "
            "a layer that is not animated and select it")
    model = session.get_model(obj, animated_layer)
    try:
        strokes = drawing_io.read_drawing(drawing, model.plane)
    except TransientError as err:
        raise SessionError(f"guide layer '{name}': {err}") from None
    i = int(idx[0])
    local = strokes.points[strokes.offsets[i]:strokes.offsets[i + 1]]
    depth = strokes.point_attrs.get("depth")
    d = None if depth is None else np.asarray(depth[strokes.offsets[i]:strokes.offsets[i + 1]], float)
    # guide layer plane -> world -> the animated layer's plane (their transforms may differ)
    world = active.plane_to_world(obj, grease_pencil.layers[name], model.plane, local, d)
    M = np.array(active.layer_matrix(obj, grease_pencil.layers[animated_layer]).inverted_safe())
    u, v, _ = drawing_io.PLANES[model.plane]
    loc = np.c_[world, np.ones(len(world))] @ M.T
    return name, i, np.stack([loc[:, u], loc[:, v]], 1)


def delete_guide_stroke(obj, layer_name, frame, index):
    """Remove stroke ``index`` of the drawing guide layer ``layer_name`` shows at ``frame``."""
    grease_pencil = obj.data
    if layer_name not in guide_layers(obj):
        raise SessionError(f"layer '{layer_name}' is not a guide layer; its strokes are left as they are")
    layer = grease_pencil.layers[layer_name]
    drawing = layers.drawing_at(layer, frame)
    if drawing is None or not 0 <= index < drawing.attributes.domain_size("CURVE"):
        raise SessionError(f"guide layer '{layer_name}' has no stroke {index} at frame {frame}")
    try:
        drawing_io.check_editable(grease_pencil, "Grease Pencil data")
        # a drawing shared with other keys keeps its stroke there (made single-user first)
        drawing = layers.own_drawing(layer, layer.get_frame_at(frame).frame_number)
    except TransientError as err:
        raise SessionError(str(err)) from None
    drawing.remove_strokes(indices=[int(index)])
