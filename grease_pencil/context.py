# SPDX-License-Identifier: GPL-3.0-or-later
"""Context helpers of the operators and the interface: the active Grease Pencil
object, its animated layer, the active embedding, drawing plane <-> world.

Both ``operators/`` and ``ui/`` use these (neither imports the other). The
interface's property groups (``Object.transient_state``: the active
embedding) are read here by attribute, without importing ``ui``.
"""

import numpy as np

from ..core.errors import TransientError
from . import session
from .drawing_io import PLANES
from .errors import OperatorInputError


def gp_object(context):
    """The active Grease Pencil (v3) object, or None."""
    obj = getattr(context, "object", None) or getattr(context, "active_object", None)
    return obj if obj is not None and obj.type == 'GREASEPENCIL' else None


def layer_name(obj):
    """Name of the source layer the operators act on: the active layer, or the
    source of the active layer when that is an output layer; None without one."""
    layer = obj.data.layers.active
    if layer is None:
        return None
    try:
        return session.source_layer_name(obj, layer)
    except TransientError:
        return layer.name


def animated_layer_name(obj):
    """The active source layer's name if it is animated, else None (never raises)."""
    name = layer_name(obj)
    if name is None:
        return None
    try:
        return name if name in session.animated_layers(obj) else None
    except TransientError:
        return None


def current_frame(context):
    return int(context.scene.frame_current)


def shown_embeddings(model, frame):
    """[(embedding, segment)] shown at ``frame``, sorted by id: the rows of the
    embedding list; the active embedding indexes into it."""
    return sorted(model.embeddings_at(frame), key=lambda es: es[0].id)


def active_index(obj):
    state = getattr(obj, "transient_state", None)
    return 0 if state is None else int(state.active_embedding)


def active_embedding(obj, model, frame):
    """(embedding, segment index) of the object's active embedding at ``frame``."""
    shown = shown_embeddings(model, frame)
    if not shown:
        raise OperatorInputError(f"no embedding is shown at frame {frame}")
    i = active_index(obj)
    if not 0 <= i < len(shown):
        raise OperatorInputError(f"the active embedding index {i} is out of range: "
                                 f"{len(shown)} embedding(s) are shown at frame {frame}; "
                                 "pick one in the Transient sidebar's embedding list")
    return shown[i]


def reset_active_embedding(obj):
    """Make the first embedding shown the active one (a new animation)."""
    state = getattr(obj, "transient_state", None)
    if state is not None and state.active_embedding != 0:
        state.active_embedding = 0


def set_active_embedding(obj, model, frame, eid):
    """Make embedding ``eid`` the active one if it is shown at ``frame``."""
    ids = [e.id for e, _ in shown_embeddings(model, frame)]
    state = getattr(obj, "transient_state", None)
    if state is not None and eid in ids and state.active_embedding != ids.index(eid):
        state.active_embedding = ids.index(eid)


# -- drawing plane <-> world -----------------------------------------------------

def layer_matrix(obj, layer):
    """4x4 world matrix of a layer's drawings (object, parent and layer transforms)."""
    import mathutils
    if layer.parent is None:
        return obj.matrix_world @ layer.matrix_local
    parent = layer.parent
    world = parent.matrix_world
    if layer.parent_bone and parent.type == 'ARMATURE':
        bone = parent.pose.bones.get(layer.parent_bone)
        if bone is not None:
            world = world @ bone.matrix
    return mathutils.Matrix(world) @ layer.matrix_parent_inverse @ layer.matrix_local


def plane_to_world(obj, layer, plane, points, depth=None):
    """(N, 3) world positions of drawing-plane points (N, 2) (``depth`` (N,) or 0)."""
    u, v, d = PLANES[plane]
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    local = np.zeros((len(pts), 4))
    local[:, u] = pts[:, 0]
    local[:, v] = pts[:, 1]
    if depth is not None:
        local[:, d] = depth
    local[:, 3] = 1.0
    M = np.array(layer_matrix(obj, layer), dtype=np.float64)
    return (local @ M.T)[:, :3]


def world_to_plane(obj, layer, plane, world):
    """(2,) drawing-plane coordinates of a world position (its depth dropped)."""
    u, v, _ = PLANES[plane]
    M = layer_matrix(obj, layer).inverted_safe()
    local = M @ world
    return float(local[u]), float(local[v])
