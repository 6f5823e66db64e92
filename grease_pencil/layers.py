# SPDX-License-Identifier: GPL-3.0-or-later
"""Layers and frames of Grease Pencil v3 data: output layers, keyframes, drawings.

Functions that edit refuse linked and evaluated data (``DrawingError`` from
:func:`.drawing_io.check_editable`) and only assign values that differ.

Facts of the GP v3 Python API these helpers rely on (bpy 5.0.1 and 5.3.0):

- ``grease_pencil.layers`` lists layers bottom to top (index -1 is drawn on
  top); ``layer.next_node`` is the node directly *above* in the same group,
  ``prev_node`` the one below (either may be a layer group).
  ``layers.new(name, set_active=..., layer_group=...)`` always puts the new
  layer at the top of its group; ``layers.move(layer, 'UP'|'DOWN')`` steps
  it one node (a whole group counts as one node);
  ``layers.move_to_layer_group(layer, None)`` moves it to the root stack.
- ``layer.frames`` iterates keyframes sorted by frame number;
  ``frames.new(n)`` raises RuntimeError when a frame exists at ``n``;
  ``layer.get_frame_at(n)`` is the keyframe *shown* at ``n`` (the last one
  at or before it), or None. Frame numbers are clamped to -1048574.
- A ``GreasePencilFrame`` points into a hash map: adding/removing frames on
  that layer can move it, after which it reads garbage (``frame_number``
  came back 0 in our tests). Never keep a frame across frame edits; keep
  frame numbers. Drawings and layers survive other frames being added, but
  nothing survives undo, file load or removal: re-fetch by name and frame
  number every time (e.g. in each handler call).
- ``frame.frame_number`` and ``frame.drawing`` search every frame of every
  layer (O(all frames)) in RNA; cheap for hundreds of frames, not free.
- ``matrix_parent_inverse`` is read-only: assigning ``layer.parent`` (or
  ``parent_bone``) recomputes it from the parent's *current* world matrix.
  Only ``grease_pencil.layer_duplicate`` copies it exactly.
- ``frame.drawing = other_drawing`` copies the other drawing's content into
  the frame's own drawing (no sharing); ``frames.copy(a, b,
  instance_drawing=True)`` shares one drawing between two keys.
- Every RNA property assignment tags the data for update (and notifiers),
  even when the value is unchanged; from a ``depsgraph_update_post`` handler
  that re-triggers the handler. :func:`copy_layer_settings` only assigns
  what differs.
"""

import secrets
from collections import namedtuple
from contextlib import contextmanager

import bpy
import numpy as np

from .errors import LayerError
from . import compat
from .drawing_io import check_editable




#: SPEC §2: the output layer of an animated layer is ``<layer name> (inbetweens)``.
OUTPUT_SUFFIX = " (inbetweens)"

#: Frame keyframe types (``GreasePencilFrame.keyframe_type``).
KEYFRAME_TYPES = ("KEYFRAME", "BREAKDOWN", "MOVING_HOLD", "EXTREME", "JITTER", "GENERATED")

#: Layer display settings copied from a source layer to its output layer.
DISPLAY_SETTINGS = ("blend_mode", "opacity", "tint_color", "tint_factor", "radius_offset",
                    "use_lights", "pass_index", "translation", "rotation", "scale",
                    "use_masks", "viewlayer_render", "use_viewlayer_masks")

#: Blender's frame range (``MINAFRAME``/``MAXFRAME``): frames outside it are clamped by RNA.
FRAME_MIN, FRAME_MAX = -1048574, 1048574

#: The layer identity is a reserved tag in ``layer.parent_bone``:
#: ``ID_TAG + str(value)`` (positive int32; no tag: identity 0). Facts (bpy
#: 5.0.1 and 5.3.0, ``tools/identity_carriers.py``, table in
#: docs/ownership.md): Blender keeps the string through renames, moves (into
#: groups too), other layers' removal, undo, save/reload and object join
#: (Ctrl+J, either way), and ``layer_duplicate`` copies it into the copy.
#: It has no effect on a layer without an armature parent (the bone is
#: looked up only on an armature) and is shown only next to an armature
#: parent. Writing it recomputes ``matrix_parent_inverse`` of a parented
#: layer from the parent's current matrix, so it is written only where that
#: changes nothing (:func:`can_carry_id`); a layer parented to a bone keeps its bone and
#: no identity (it is followed by its name, :mod:`.ownership`).
ID_TAG = "Transient Embeddings layer #"

#: The ``LAYER``-domain INT attribute that held the identity up to 0.2
#: (store layout 2). Blender's object join writes out of bounds for every
#: ``LAYER``-domain attribute (docs/blender_join_bug.md), so it is no longer
#: written; :func:`migrate_layer_attribute` moves it into the tags.
LEGACY_LAYER_ID = ".transient_layer_id"

Keyframe = namedtuple("Keyframe", "frame_number keyframe_type is_end")
Keyframe.__doc__ = """One entry of ``layer.frames``; ``is_end`` marks a hold-end
(blank from here on) marker, which has no drawing (Blender 5.0 files)."""


def output_layer_name(source_name):
    return f"{source_name}{OUTPUT_SUFFIX}"


# -- frames -------------------------------------------------------------------

def keyframes(layer, include_ends=False):
    """[Keyframe] of a layer, sorted by frame number (one pass over the frames)."""
    out = [Keyframe(f.frame_number, f.keyframe_type, f.drawing is None) for f in layer.frames]
    return out if include_ends else [k for k in out if not k.is_end]


def frame_at(layer, frame_number):
    """The keyframe exactly at ``frame_number``, or None (held frames do not count)."""
    frame = layer.get_frame_at(frame_number)
    return frame if frame is not None and frame.frame_number == frame_number else None


def drawing_at(layer, frame_number):
    """The drawing shown at ``frame_number`` (held from an earlier key), or None."""
    frame = layer.get_frame_at(frame_number)
    return None if frame is None else frame.drawing


def ensure_drawing(layer, frame_number, keyframe_type=None):
    """The drawing of the keyframe at exactly ``frame_number``, created empty if absent.

    With ``keyframe_type`` ('GENERATED', 'BREAKDOWN', ...) the keyframe gets
    that type.

    Raises
    ------
    LayerError
        When a hold-end marker sits at ``frame_number`` (Blender 5.0): RNA
        can neither remove nor replace one (``frames.remove``/``new``/``copy``
        refuse or do nothing; only the ``insert_blank_frame`` operator at that
        scene frame replaces it).
    """
    frame = frame_at(layer, frame_number)
    if frame is None:
        check_editable(layer, "layer")
        try:
            frame = layer.frames.new(frame_number)
        except RuntimeError:
            # get_frame_at found no key here, so what exists is an end marker.
            raise LayerError(
                f"frame {frame_number} of layer '{layer.name}' ends a held drawing; "
                "insert a blank keyframe there in the dope sheet first") from None
    if keyframe_type is not None and frame.keyframe_type != keyframe_type:
        check_editable(layer, "layer")
        frame.keyframe_type = keyframe_type
    return frame.drawing


def own_drawing(layer, frame_number):
    """The drawing of the keyframe at exactly ``frame_number``, made single-user first.

    A drawing instanced at several keys (``frames.copy(..., instance_drawing=True)``,
    a linked duplicate in the dope sheet) changes at every key that shows it;
    before a drawing is written through one key, that key gets its own copy
    (same content, same keyframe type; ``frame.drawing = other`` copies) and
    the other keys keep the shared drawing. Returns None when there is no
    keyframe there. Raises LayerError when no other key showing the drawing
    can be found to copy it from (nothing is changed then).
    """
    frame = frame_at(layer, frame_number)
    if frame is None or frame.drawing is None:
        return None
    drawing = frame.drawing
    if drawing.user_count <= 1:
        return drawing
    pointer, kind, select = drawing.as_pointer(), frame.keyframe_type, frame.select
    other = next(((la, f.frame_number) for la in layer.id_data.layers for f in la.frames
                  if f.drawing is not None and f.drawing.as_pointer() == pointer
                  and not (la == layer and f.frame_number == frame_number)), None)
    if other is None:
        raise LayerError(f"the drawing at frame {frame_number} of layer '{layer.name}' is shared with "
                         "another key that cannot be found; make it single-user in the dope sheet first")
    check_editable(layer, "layer")
    layer.frames.remove(frame_number)
    copy = layer.frames.new(frame_number)
    copy.drawing = frame_at(*other).drawing            # a copy of the content, not shared
    copy = frame_at(layer, frame_number)
    if copy.keyframe_type != kind:
        copy.keyframe_type = kind
    if copy.select != select:
        copy.select = select
    return copy.drawing


@contextmanager
def unlocked(layer):
    """Unlock ``layer`` for frame edits and lock it again.

    Fact (bpy 5.0.1 and 5.3.0): on a locked layer ``frames.copy`` does
    nothing and ``frames.move`` removes the frame without adding it at the
    new number, while ``frames.new``/``remove`` work.
    """
    locked = layer.lock
    if locked:
        layer.lock = False
    try:
        yield layer
    finally:
        if locked:
            layer.lock = True


def remove_keyframe(layer, frame_number):
    """Remove the keyframe at exactly ``frame_number`` (its drawing goes with it).

    Returns False when there is none (held frames do not count); refuses
    linked and evaluated layers (DrawingError) before anything changes.
    """
    if frame_at(layer, frame_number) is None:
        return False
    check_editable(layer, "layer")
    layer.frames.remove(frame_number)
    return True


def move_keyframe(layer, frame_number, new_frame_number):
    """Move the keyframe at exactly ``frame_number`` (and its drawing) to ``new_frame_number``.

    Returns False when there is no keyframe at ``frame_number``.

    Raises
    ------
    LayerError
        ``new_frame_number`` already holds a keyframe or a hold-end marker
        (nothing is moved).
    DrawingError
        The layer is linked or evaluated.
    """
    if frame_at(layer, frame_number) is None:
        return False
    if new_frame_number == frame_number:
        return True
    if any(k.frame_number == new_frame_number for k in keyframes(layer, include_ends=True)):
        raise LayerError(f"layer '{layer.name}' already has a keyframe at frame {new_frame_number}")
    check_editable(layer, "layer")
    layer.frames.move(frame_number, new_frame_number)
    return True


def set_keyframe_type(layer, frame_number, keyframe_type):
    """Set the type of the keyframe at exactly ``frame_number``; False if there is none."""
    frame = frame_at(layer, frame_number)
    if frame is None:
        return False
    if frame.keyframe_type != keyframe_type:
        check_editable(layer, "layer")
        frame.keyframe_type = keyframe_type
    return True


# -- layer identity ----------------------------------------------------------------

def tag_value(text):
    """The identity in a ``parent_bone`` string (0: not a tag)."""
    if text.startswith(ID_TAG):
        digits = text[len(ID_TAG):]
        if digits.isdigit() and 0 < int(digits) < 2 ** 31:
            return int(digits)
    return 0


def bone_name(layer):
    """The layer's parent bone, '' when the field holds an identity tag instead."""
    text = layer.parent_bone
    return "" if tag_value(text) else text


def layer_ids(grease_pencil):
    """[int] identities of the layers in ``grease_pencil.layers`` order (0: none).

    One string read per layer (~0.2 us each; this runs on every frame change).
    """
    return [tag_value(layer.parent_bone) for layer in grease_pencil.layers]


def layer_index(grease_pencil, layer):
    """Position of ``layer`` in ``grease_pencil.layers``."""
    for i, other in enumerate(grease_pencil.layers):
        if other == layer:
            return i
    raise LayerError(f"layer '{layer.name}' is not a layer of '{grease_pencil.name}'")


def layer_id(grease_pencil, layer, ids=None):
    """The identity of ``layer`` (0: none)."""
    if ids is None:
        return tag_value(layer.parent_bone)
    return int(ids[layer_index(grease_pencil, layer)])


def can_carry_id(layer):
    """True when writing ``layer.parent_bone`` changes nothing the layer shows.

    Unparented: always. Parented: Blender recomputes the parent inverse from
    the parent's current matrix on every write of the field, so only when
    that gives the inverse the layer has (its parent has not moved since it
    was parented), and never while the field names a bone of an armature parent.
    """
    parent = layer.parent
    if parent is None:
        return True
    if bone_name(layer) and parent.type == 'ARMATURE':
        return False
    try:
        wanted = parent.matrix_world.inverted()
    except ValueError:       # a degenerate parent matrix
        return False
    have = layer.matrix_parent_inverse
    scale = max(1.0, max(abs(x) for row in wanted for x in row))
    return all(abs(a - b) <= 1e-6 * scale for ra, rb in zip(have, wanted) for a, b in zip(ra, rb))


def set_layer_id(grease_pencil, layer, value):
    """Give ``layer`` the identity ``value`` (0 clears it); True when it carries it.

    False, changing nothing, where the tag cannot be written without moving
    the layer (:func:`can_carry_id`).
    """
    text = f"{ID_TAG}{int(value)}" if value else ""
    if layer.parent_bone == text:
        return True
    if not value and not tag_value(layer.parent_bone):
        return True          # a real bone (or nothing): no identity to clear
    if not can_carry_id(layer):
        return False
    check_editable(layer, "layer")
    layer.parent_bone = text
    return True


def new_layer_id(grease_pencil, taken=()):
    """A fresh positive int32 identity no layer of ``grease_pencil`` carries."""
    used = set(layer_ids(grease_pencil)) | set(taken)
    while True:
        value = 1 + secrets.randbelow(2 ** 31 - 2)
        if value not in used:
            return value


def migrate_layer_attribute(grease_pencil):
    """Move identities held by :data:`LEGACY_LAYER_ID` into the tags and remove the attribute.

    Returns {old value: new value} of the layers whose identity changed
    (none, unless a layer could not carry its tag: then 0) or None when the
    attribute is absent. Linked data is left as it is (None).
    """
    attr = grease_pencil.attributes.get(LEGACY_LAYER_ID)
    if attr is None:
        return None
    try:
        check_editable(grease_pencil, "Grease Pencil data")
    except Exception:        # noqa: BLE001 - DrawingError: linked data is read as it is
        return None
    n = len(grease_pencil.layers)
    values = np.zeros(n, np.int32)
    if n and len(attr.data) == n:
        attr.data.foreach_get("value", values)
    changed = {}
    for layer, value in zip(grease_pencil.layers, values.tolist()):
        if value > 0 and not set_layer_id(grease_pencil, layer, value):
            changed[value] = 0
    grease_pencil.attributes.remove(grease_pencil.attributes[LEGACY_LAYER_ID])   # last: tags first
    return changed


def legacy_layer_ids(grease_pencil):
    """[int] identities held by :data:`LEGACY_LAYER_ID` (linked 0.2 data), or None."""
    attr = grease_pencil.attributes.get(LEGACY_LAYER_ID)
    n = len(grease_pencil.layers)
    if attr is None or len(attr.data) != n:
        return None
    values = np.zeros(n, np.int32)
    attr.data.foreach_get("value", values)
    return values.tolist()


def find_layer(grease_pencil, value, name=None, ids=None):
    """The layer carrying identity ``value``, or None.

    A duplicated layer carries its original's identity too: then the one
    named ``name`` (the stored name) is the original; when none is, the
    owner cannot be told and :class:`LayerError` says so.
    """
    if not value:
        return None
    ids = layer_ids(grease_pencil) if ids is None else ids
    count = ids.count(value)
    if count == 1:
        return grease_pencil.layers[ids.index(value)]
    if not count:
        return None
    hits = [i for i, v in enumerate(ids) if v == value]
    named = [i for i in hits if grease_pencil.layers[i].name == name]
    if len(named) == 1:
        return grease_pencil.layers[named[0]]
    names = ", ".join(f"'{grease_pencil.layers[i].name}'" for i in hits)
    raise LayerError(f"layers {names} all carry the identity of one animated layer (one was "
                     f"duplicated from the other); rename the original back to '{name}' or delete the copy")


def copies_of(grease_pencil, value, original, ids=None):
    """Layers other than ``original`` carrying identity ``value`` (duplicates of it)."""
    ids = layer_ids(grease_pencil) if ids is None else ids
    if not value or ids.count(value) < 2:
        return []
    return [grease_pencil.layers[i] for i, v in enumerate(ids)
            if v == value and grease_pencil.layers[i] != original]


def unique_layer_name(grease_pencil, name):
    """``name``, or ``name.001``, ``name.002``... when a layer or group has it."""
    def taken(n):
        return grease_pencil.layers.get(n) is not None or grease_pencil.layer_groups.get(n) is not None
    if not taken(name):
        return name
    i = 1
    while taken(f"{name}.{i:03d}"):
        i += 1
    return f"{name}.{i:03d}"


# -- layer order ----------------------------------------------------------------

def is_directly_above(layer, below):
    """True when ``layer`` is the node right above ``below`` in the same group."""
    return layer.prev_node == below


def move_layer_above(grease_pencil, layer, below):
    """Place ``layer`` directly above ``below`` (same group, next node up)."""
    if layer == below:
        raise LayerError(f"layer '{layer.name}' cannot be placed above itself")
    if layer.prev_node == below:
        return layer
    check_editable(grease_pencil, "layer stack")
    group = below.parent_group
    if layer.parent_group != group:
        grease_pencil.layers.move_to_layer_group(layer, group)
    node, above = below.next_node, False
    while node is not None:
        if node == layer:
            above = True
            break
        node = node.next_node
    direction = 'DOWN' if above else 'UP'
    for _ in range(len(grease_pencil.layers) + len(grease_pencil.layer_groups) + 1):
        if layer.prev_node == below:
            return layer
        grease_pencil.layers.move(layer, direction)
    raise LayerError(f"could not move layer '{layer.name}' above '{below.name}'")


def ensure_layer_above(grease_pencil, below, name):
    """The layer called ``name``, created if needed, directly above ``below``."""
    if grease_pencil.layer_groups.get(name) is not None:
        raise LayerError(f"'{name}' is already the name of a layer group; rename the group")
    layer = grease_pencil.layers.get(name)
    if layer is None:
        check_editable(grease_pencil, "layer stack")
        layer = grease_pencil.layers.new(name, set_active=False, layer_group=below.parent_group)
    return move_layer_above(grease_pencil, layer, below)


# -- display settings -------------------------------------------------------------

def _value(v):
    return v if isinstance(v, (str, bool, int, float)) or v is None else tuple(v)


def _matrix(m):
    return tuple(x for row in m for x in row)


def display_signature(layer):
    """What :func:`copy_layer_settings` copies from ``layer``, as a plain tuple.

    Reads only (~6 us): equal signatures mean a copy from this layer would
    copy the same values again. Objects are named, not kept (no reference
    to Blender data survives undo).
    """
    parent = layer.parent
    return (tuple(_value(getattr(layer, name)) for name in DISPLAY_SETTINGS),
            None if parent is None else parent.name_full, layer.parent_bone,
            tuple((m.name, m.invert, m.hide) for m in layer.mask_layers))


def copy_layer_settings(source, target, obj=None, skip=()):
    """Make ``target`` display like ``source``; return the settings it could not copy.

    Copies :data:`DISPLAY_SETTINGS` (except the names in ``skip``), the parent object and bone
    (never an identity tag: the target keeps its own, :data:`ID_TAG`), and the
    layer masks (names, invert, hide). Assigns only what differs, so it is
    safe to call from a depsgraph handler. Not copied: hide, lock, select,
    onion skinning, channel colour (the output layer's own state).

    Returns
    -------
    set of str
        ``'matrix_parent_inverse'`` when the parent inverses differ (it is
        read-only in RNA; recreate the layer with :func:`ensure_output_layer`
        to copy it), ``'mask_layers'`` when masks could not be edited (5.0
        without ``obj``).
    """
    missing = set()
    for name in DISPLAY_SETTINGS:
        if name in skip:
            continue
        value = getattr(source, name)
        if _value(getattr(target, name)) != _value(value):
            check_editable(target, "layer")
            setattr(target, name, value)
    if target.parent != source.parent:
        check_editable(target, "layer")
        target.parent = source.parent
    bone = bone_name(source)
    if bone_name(target) != bone and (bone or not tag_value(target.parent_bone)):
        check_editable(target, "layer")
        target.parent_bone = bone      # a bone replaces the target's identity tag
    if _matrix(target.matrix_parent_inverse) != _matrix(source.matrix_parent_inverse):
        missing.add("matrix_parent_inverse")

    grease_pencil = source.id_data
    wanted = [(m.name, m.invert, m.hide) for m in source.mask_layers if m.name != target.name]
    have = [(m.name, m.invert, m.hide) for m in target.mask_layers]
    if [w[0] for w in wanted] != [h[0] for h in have]:
        check_editable(target, "layer")
        if not compat.clear_layer_masks(target, obj):
            missing.add("mask_layers")
        else:
            for mask_name, _, _ in wanted:
                mask_layer = grease_pencil.layers.get(mask_name)
                if mask_layer is None or compat.add_layer_mask(grease_pencil, target, mask_layer, obj) is None:
                    missing.add("mask_layers")
                    break
    for mask, (_, invert, hide) in zip(target.mask_layers, wanted):
        if (mask.invert, mask.hide) != (invert, hide):
            check_editable(target, "layer")
        if mask.invert != invert:
            mask.invert = invert
        if mask.hide != hide:
            mask.hide = hide
    return missing


def _duplicate_empty(obj, source, name):
    """A copy of ``source`` (exact parent inverse, masks...) without frames, or None.

    Uses ``grease_pencil.layer_duplicate`` (works headless with a context
    override), which puts the copy directly above the active layer.
    """
    grease_pencil = obj.data
    before = {layer.as_pointer() for layer in grease_pencil.layers}
    previous = grease_pencil.layers.active
    grease_pencil.layers.active = source
    try:
        with bpy.context.temp_override(object=obj, active_object=obj):
            result = bpy.ops.grease_pencil.layer_duplicate(empty_keyframes=True)
    except RuntimeError:
        result = set()
    finally:
        if previous is not None:
            grease_pencil.layers.active = previous
    if 'FINISHED' not in result:
        return None
    layer = next((l for l in grease_pencil.layers if l.as_pointer() not in before), None)
    if layer is None:
        return None
    for number in [f.frame_number for f in layer.frames]:
        layer.frames.remove(number)
    layer.name = name
    layer.hide = False
    layer.lock = False
    return layer


def ensure_output_layer(obj, source, name=None):
    """The output layer of ``source``: directly above it, displayed like it.

    Parameters
    ----------
    obj : bpy.types.Object
        The Grease Pencil object owning ``source`` (needed for the operators
        that copy a parent inverse and, on 5.0, edit masks).
    source : bpy.types.GreasePencilLayer
    name : str, optional
        Defaults to :func:`output_layer_name` of the source.

    Returns
    -------
    (GreasePencilLayer, set of str)
        The layer, and the settings :func:`copy_layer_settings` could not copy.
        A new layer of a parented source is made by duplicating the source
        (the only way to copy its parent inverse); call from operators, not
        from frame-change handlers.
    """
    grease_pencil = obj.data
    name = name or output_layer_name(source.name)
    if grease_pencil.layer_groups.get(name) is not None:
        raise LayerError(f"'{name}' is already the name of a layer group; rename the group")
    layer = grease_pencil.layers.get(name)
    if layer is None:
        check_editable(grease_pencil, "layer stack")
    if layer is None and source.parent is not None:
        layer = _duplicate_empty(obj, source, name)
    if layer is None:
        layer = ensure_layer_above(grease_pencil, source, name)
    else:
        move_layer_above(grease_pencil, layer, source)
    return layer, copy_layer_settings(source, layer, obj)
