# SPDX-License-Identifier: GPL-3.0-or-later
"""What the artist has active, for the operators and the interface: the active
Grease Pencil object, its animated layer, the active embedding and each
embedding's active constraint; drawing plane <-> world.

Both ``operators/`` and ``ui/`` use these (neither imports the other). The
state lives on the object, ``Object.transient_state``
(:class:`TRANSIENT_PG_object`, registered by :func:`register`): the *active
embedding* by id (it stays active across frames; ``active_embedding`` is its
row among those shown at the current frame, like ``active_material_index``)
and the *active constraint* of each embedding (``active_constraints``), which
the trajectory operators act on.
"""

import bpy
import numpy as np
from bpy.props import CollectionProperty, IntProperty, PointerProperty

from ..core import stroke_owners
from ..core.errors import TransientError
from . import runtime, session, state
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


def active_model(obj):
    """The model of the active animated layer of ``obj`` (:func:`animated_layer_name`), or
    None when that layer is not animated; StoredDataError when its entry is unreadable.

    At the end of a frame change the layer the frame handler just wrote (found by
    identity, its stored names current, its entry checked) is not resolved again
    (:func:`.runtime.shown_layer`): the same model.
    """
    if obj is None:
        return None
    hit = runtime.shown_layer(obj.data, obj.data.layers.active)
    if hit is not None:
        return hit[1]
    name = animated_layer_name(obj)
    return None if name is None else session.get_model(obj, name)


def current_frame(context):
    return int(context.scene.frame_current)


def shown_embeddings(model, frame):
    """[(embedding, segment)] shown at ``frame``, sorted by id: the rows of the
    embedding list; the active embedding indexes into it."""
    return sorted(model.embeddings_at(frame), key=lambda es: es[0].id)


def active_index(obj):
    state = getattr(obj, "transient_state", None)
    return 0 if state is None else int(state.active_embedding)


def active_id(obj):
    """The active embedding's id (-1: none chosen yet, the list position decides)."""
    state = getattr(obj, "transient_state", None)
    return -1 if state is None else int(getattr(state, "active_embedding_id", -1))


_SYNCING = [False]


def syncing():
    """True while the list position is being set to follow the active id (the
    position's update callback must then leave the id alone)."""
    return _SYNCING[0]


def active_embedding(obj, model, frame):
    """(embedding, segment index) of the object's active embedding at ``frame``.

    The active embedding is an identity (its id), which follows it across
    frames. Where it is not shown, the embedding shown there that continues
    it acts: its successor or predecessor across keys (the one sharing the
    most strokes with its end or start key, ``stroke_owners.continuation``),
    else the only one shown; when that is ambiguous the operator is refused,
    naming the choices. Before one was ever chosen (or once it is gone) the
    position in the embedding list decides.
    """
    shown = shown_embeddings(model, frame)
    if not shown:
        raise OperatorInputError(f"no embedding is shown at frame {frame}")
    eid = active_id(obj)
    if eid >= 0 and any(e.id == eid for e in model.embeddings):
        found = acting_embedding(model, eid, frame)
        if found is not None:
            return found
        ids = ", ".join(str(e.id) for e, _ in shown)
        raise OperatorInputError(f"the active embedding {eid} is not shown at frame {frame} and "
                                 f"no single embedding shown there continues it (shown: {ids}); "
                                 "pick one (Pick Embedding, or the Transient sidebar's embedding list)")
    i = active_index(obj)
    if not 0 <= i < len(shown):
        raise OperatorInputError(f"the active embedding index {i} is out of range: "
                                 f"{len(shown)} embedding(s) are shown at frame {frame}; "
                                 "pick one in the Transient sidebar's embedding list")
    return shown[i]


def acting_embedding(model, eid, frame):
    """(embedding, segment) acting for embedding ``eid`` at ``frame``: itself
    when shown, else its continuation across keys, else the only embedding
    shown; None when ambiguous."""
    shown = shown_embeddings(model, frame)
    e, _ = stroke_owners.continuation(model, eid, frame)
    if e is not None:
        return e, e.segment_at(frame)
    return shown[0] if len(shown) == 1 else None


def reset_active_embedding(obj):
    """No active embedding chosen: the first one shown acts (a new animation)."""
    state = getattr(obj, "transient_state", None)
    if state is None:
        return
    if getattr(state, "active_embedding_id", -1) != -1:
        state.active_embedding_id = -1
    if state.active_embedding != 0:
        _set_index(state, 0)


def set_active_embedding(obj, model, frame, eid):
    """Make embedding ``eid`` the active one (and its row, when it is shown at ``frame``)."""
    state = getattr(obj, "transient_state", None)
    if state is None:
        return
    if getattr(state, "active_embedding_id", -1) != eid:
        state.active_embedding_id = eid
    follow_active_row(obj, model, frame)


def follow_active_row(obj, model, frame):
    """Put the list position on the row of the embedding acting for the active
    one at ``frame`` (itself, or what continues it there; see :func:`active_embedding`)."""
    state = getattr(obj, "transient_state", None)
    eid = active_id(obj)
    if state is None or eid < 0 or not any(e.id == eid for e in model.embeddings):
        return
    acting = acting_embedding(model, eid, frame)
    if acting is None:
        return
    eid = acting[0].id
    ids = [e.id for e, _ in shown_embeddings(model, frame)]
    if eid in ids and state.active_embedding != ids.index(eid):
        _set_index(state, ids.index(eid))


def adopt_row(obj, frame):
    """The list position was set (a click in the list, a script): its embedding
    becomes the active one (or none, when the position names no row)."""
    state = getattr(obj, "transient_state", None)
    if state is None or syncing():
        return
    name = animated_layer_name(obj)
    eid = -1
    if name is not None:
        try:
            shown = shown_embeddings(session.get_model(obj, name), frame)
        except TransientError:
            shown = []
        i = int(state.active_embedding)
        if 0 <= i < len(shown):
            eid = shown[i][0].id
    if getattr(state, "active_embedding_id", -1) != eid:
        state.active_embedding_id = eid


def _set_index(state, i):
    _SYNCING[0] = True
    try:
        state.active_embedding = i
    finally:
        _SYNCING[0] = False


def active_constraint_id(obj, eid):
    """The active constraint's id of embedding ``eid`` (-1: none chosen)."""
    state = getattr(obj, "transient_state", None)
    for item in getattr(state, "active_constraints", ()):
        if item.eid == eid:
            return int(item.cid)
    return -1


def set_active_constraint(obj, eid, cid):
    """Make constraint ``cid`` the active constraint of embedding ``eid`` (one per embedding)."""
    state = getattr(obj, "transient_state", None)
    items = getattr(state, "active_constraints", None)
    if items is None:
        return
    for item in items:
        if item.eid == eid:
            if item.cid != cid:
                item.cid = cid
            return
    item = items.add()
    item.eid, item.cid = eid, cid


def active_constraint(obj, e):
    """The active constraint of embedding ``e``: the one chosen (a click in the
    list, a pick, the last one added), else its last constraint."""
    if not e.constraints:
        raise OperatorInputError(f"embedding {e.id} has no constraint; add one first (Add Constraint)")
    cid = active_constraint_id(obj, e.id)
    for c in e.constraints:
        if c.id == cid:
            return c
    return e.constraints[-1]


def embeddings_under(model, frame, location):
    """[embedding] shown at ``frame`` whose lattice there covers ``location``, by id."""
    p = np.asarray(location, dtype=np.float64).reshape(1, 2)
    out = []
    for e, s in shown_embeddings(model, frame):
        V, _ = model.lattice_at(e, s, frame)
        if not e.lattice.embed_deformed(p, V).outside[0]:
            out.append(e)
    return out


def covering_layers(obj, name, frame, location):
    """[(layer name, embedding id)] of the *other* animated layers of ``obj``
    whose embeddings shown at ``frame`` cover ``location`` (a point of layer
    ``name``'s drawing plane, carried through world space); never raises.

    A leader must be on its follower's layer (the constraint system is one
    layer's); this only lets a refusal say which layer holds what the artist
    sees under the point.
    """
    import mathutils
    layers = obj.data.layers
    out = []
    try:
        others = [n for n in session.animated_layers(obj) if n != name]
        world = mathutils.Vector(plane_to_world(obj, layers[name], session.get_model(obj, name).plane,
                                                location)[0])
    except (TransientError, KeyError):
        return out
    for other in others:
        try:
            model = session.get_model(obj, other)
            p = world_to_plane(obj, layers[other], model.plane, world)
            out += [(other, e.id) for e in embeddings_under(model, frame, p)]
        except (TransientError, KeyError):
            continue
    return out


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


def released_layers(obj):
    """Names of the layers of ``obj`` given back after an object was joined into it
    (their animation stayed with the other object: :func:`.runtime.release_joined`)."""
    return state.released(obj.data) if obj is not None and obj.data is not None else []


# -- the state on the object -----------------------------------------------------------

def _row_changed(state, context):
    scene = getattr(context, "scene", None)
    if scene is not None:
        adopt_row(state.id_data, scene.frame_current)


class TRANSIENT_PG_active_constraint(bpy.types.PropertyGroup):
    """The active constraint of one embedding (Object.transient_state.active_constraints)."""

    eid: IntProperty(name="Embedding")
    cid: IntProperty(name="Constraint")


class TRANSIENT_PG_object(bpy.types.PropertyGroup):
    """What is active on one Grease Pencil object (the operators act on it)."""

    active_embedding: IntProperty(
        name="Active Embedding",
        description="Row of the active embedding among those shown at the current frame",
        default=0, min=0, update=lambda self, context: _row_changed(self, context))
    active_embedding_id: IntProperty(
        name="Active Embedding Id",
        description="The active embedding (its id: it stays active across frames); -1: none chosen",
        default=-1, min=-1)
    active_constraints: CollectionProperty(
        type=TRANSIENT_PG_active_constraint,
        description="The active constraint of each embedding (the one trajectory tools act on)")


_CLASSES = (TRANSIENT_PG_active_constraint, TRANSIENT_PG_object)


def register():
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.transient_state = PointerProperty(type=TRANSIENT_PG_object)


def unregister():
    del bpy.types.Object.transient_state
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
