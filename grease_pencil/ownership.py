# SPDX-License-Identifier: GPL-3.0-or-later
"""Which layers the extension owns, found by identity, and the check before every write.

SPEC §6: the extension writes only layers it owns — the output layer it
created, holding only ``GENERATED`` frames — and follows a layer by
identity through renames and moves, never by name or position.

Identity: each animated source layer and each output layer carries a
random positive integer in a reserved tag of its ``parent_bone`` field
(:data:`~.layers.ID_TAG`: Blender keeps it through renames, moves, undo,
save/reload and object join, and ignores it on a layer with no armature
parent); the stored entry keeps both as ``source_id`` and ``output_id``
(store layout 3 and later; :func:`migrate` upgrades layout 1 files, which named the
layers only, and :func:`.output.adopt` moves 0.2's ``LAYER``-domain attribute, which
Blender's join corrupts, into the tags). A layer that cannot carry a tag (parented to a bone, or
to an object that moved since: writing the field would move the layer)
has identity 0 and is found by its stored name. A duplicated layer carries
its original's identity: the one still named as stored is the original,
and the copy's identity is cleared by :func:`.output.resolve` — a copy of a source
is a plain, unanimated layer (its opacity and render setting given back);
a copy of an output is a plain layer the extension never writes (delete
it, or keep its frames).

A layer carrying a tag no entry of its data-block claims — the layers of an
object joined into another (Ctrl+J drops the joined object's stored
property), or of a file whose property is gone or unreadable — is given
back by :func:`.output.release_orphans`, as Remove Animation would: a source gets
its opacity, visibility and render setting back (kept in its render
marker, below), an output layer holding only generated frames is removed.

Before every write of an output layer (live refresh, full or partial;
bake; clearing a bake; removal) :func:`.output.check_output` refuses a layer that
holds any frame not of type ``GENERATED`` — a key someone drew there — and
nothing is written; the layer pauses with that message until the key is
gone. The output layer is locked (``lock``) so Blender itself refuses
drawing into it.

The end-key layer (:mod:`.end_key`: an end key's strokes shown for
redrawing) is owned the same way: an identity of its own, remembered in the
entry's ``end_key_edit`` group; it never renders (``viewlayer_render`` is
:data:`HIDDEN_FROM_RENDER`) and Remove Animation removes it.

Renders (SPEC F9): while the preview is on, the source layer's
``viewlayer_render`` starts with :data:`HIDDEN_FROM_RENDER`, a view layer no
scene has, so every render (on a machine without the extension too) shows
the inbetweens and no ghost of the source keys; the output layer renders in
the view layer the source had. The rest of that marker keeps, as JSON, what
the preview changed (the source's own opacity, visibility and view layer),
so the layer itself says how to give it back (:func:`render_marker`,
:func:`restore_from_marker`) even when the stored property is lost.
Removing the animation or turning the preview off restores the source's
own value.
"""

import json

from . import drawing_io, layers, store
from .errors import OwnershipError

#: Keyframe type of the live output frame and of baked frames.
GENERATED = "GENERATED"

#: ``viewlayer_render`` of a source layer while its inbetweens are shown:
#: no view layer has this name, so no render includes the layer.
HIDDEN_FROM_RENDER = "(source keys: not rendered, see Transient Embeddings)"




# -- finding the layers ---------------------------------------------------------------

def _lookup(grease_pencil, entry, field, name_field, ids):
    """(layer or None, found by name): by identity; by name when the entry stores
    none (layout 1, or a layer that cannot carry a tag) or when the tag gave
    way to a parent bone the artist set; never a layer carrying another identity."""
    value = store.int_field(entry, field)
    name = entry.get(name_field) if hasattr(entry, "get") else None
    name = name if isinstance(name, str) else None
    if value:
        try:
            layer = layers.find_layer(grease_pencil, value, name, ids)
            legacy = layers.legacy_layer_ids(grease_pencil) if layer is None else None
            if legacy is not None:     # 0.2 data not migrated yet (linked, or read in a panel's draw)
                layer = layers.find_layer(grease_pencil, value, name, legacy)
        except layers.LayerError as err:
            raise OwnershipError(str(err)) from None
        if layer is not None or name is None:
            return layer, False
        named = grease_pencil.layers.get(name)
        if named is not None and layers.bone_name(named) and not layers.layer_id(grease_pencil, named):
            return named, True         # its tag gave way to a parent bone: followed by name from now on
        return None, False
    if name is None:
        return None, False
    layer = grease_pencil.layers.get(name)
    if layer is not None and layers.layer_id(grease_pencil, layer):
        return None, False
    return layer, True


def source_layer(grease_pencil, entry, ids=None):
    """The source layer of an entry (by identity), or None when it is gone."""
    return _lookup(grease_pencil, entry, "source_id", "name", ids)[0]


def output_layer(grease_pencil, entry, ids=None):
    """The output layer of an entry (by identity), or None when it is gone."""
    out, by_name = _lookup(grease_pencil, entry, "output_id", "output", ids)
    if out is not None and by_name and not only_generated(out):
        return None   # layout 1 by name: never adopt a layer holding drawn keys
    return out


def pair(grease_pencil, entry):
    """(source, output) of an entry, with one read of the identities."""
    ids = layers.layer_ids(grease_pencil)
    return source_layer(grease_pencil, entry, ids), output_layer(grease_pencil, entry, ids)


def find_entry(grease_pencil, layer_name):
    """(key, entry) of the animation whose source layer is now called ``layer_name``.

    Found by identity (a renamed source answers to its new name), else by the
    stored name when that entry's source is gone; (None, None) otherwise.
    """
    ids = layers.layer_ids(grease_pencil)
    by_name = (None, None)
    for key, entry in store.entries(grease_pencil):
        try:
            source = source_layer(grease_pencil, entry, ids)
        except OwnershipError:
            source = None
        if source is not None:
            if source.name == layer_name:
                return key, entry
        elif store.entry_name(entry) == layer_name and by_name[0] is None:
            by_name = (key, entry)
    return by_name


def source_of(grease_pencil, layer):
    """The source layer name when ``layer`` is an output layer of an animation, or the
    end-key layer of one being edited (:mod:`.end_key`), else None."""
    try:
        items = store.entries(grease_pencil)
    except store.StoredDataError:
        return None
    ids = layers.layer_ids(grease_pencil)
    for _, entry in items:
        try:
            out = output_layer(grease_pencil, entry, ids)
            edit = entry.get("end_key_edit") if hasattr(entry, "get") else None
            end_id = store.int_field(edit, "layer_id") if edit is not None else 0
            if end_id and any(v == end_id and grease_pencil.layers[i] == layer for i, v in enumerate(ids)):
                out = layer    # the end-key layer (or a copy of it: the operators act on its animation)
            if out is not None and out == layer:
                source = source_layer(grease_pencil, entry, ids)
                return source.name if source is not None else None
        except OwnershipError:
            continue
    return None


# -- the check before writing -------------------------------------------------------------

def foreign_frames(out):
    """[(frame, type)] of the frames of ``out`` that are not ``GENERATED``."""
    return [(f.frame_number, f.keyframe_type) for f in out.frames if f.keyframe_type != GENERATED]


def only_generated(out):
    return all(f.keyframe_type == GENERATED for f in out.frames)



# -- changes -------------------------------------------------------------------------------------

def own_source(grease_pencil, source, taken=()):
    """Give ``source`` a fresh identity (animate_layer); returns it (0: the layer
    cannot carry one and is found by its name, :func:`.layers.can_carry_id`)."""
    value = layers.new_layer_id(grease_pencil, taken)
    return value if layers.set_layer_id(grease_pencil, source, value) else 0


def is_marker(value):
    """True when a ``viewlayer_render`` value is the extension's render marker."""
    return value.startswith(HIDDEN_FROM_RENDER)


def render_marker(entry, source):
    """The ``viewlayer_render`` of a previewed source: :data:`HIDDEN_FROM_RENDER`
    and, as JSON, its own opacity, visibility and view layer (what to give back)."""
    saved = store.int_field(entry, "source_saved")
    keep = {"opacity": store.float_field(entry, "source_opacity", source.opacity) if saved else source.opacity,
            "hide": bool(store.int_field(entry, "source_hide")) if saved else source.hide,
            "viewlayer": source_viewlayer(source, entry)}
    return f"{HIDDEN_FROM_RENDER} {json.dumps(keep, sort_keys=True)}"


def marker_settings(value):
    """{'opacity', 'hide', 'viewlayer'} kept in a render marker (None: none kept).

    A marker written before 0.3 (the bare :data:`HIDDEN_FROM_RENDER`) keeps
    nothing; a marker whose JSON does not read is treated the same.
    """
    if not is_marker(value):
        return None
    try:
        keep = json.loads(value[len(HIDDEN_FROM_RENDER):].strip() or "null")
    except ValueError:
        return None
    if not isinstance(keep, dict):
        return None
    out = {}
    opacity = keep.get("opacity")
    if isinstance(opacity, (int, float)) and not isinstance(opacity, bool) and 0.0 <= opacity <= 1.0:
        out["opacity"] = float(opacity)
    if isinstance(keep.get("hide"), bool):
        out["hide"] = keep["hide"]
    if isinstance(keep.get("viewlayer"), str) and not is_marker(keep["viewlayer"]):
        out["viewlayer"] = keep["viewlayer"]
    return out


def restore_from_marker(layer):
    """Give ``layer`` back what its render marker keeps (no marker: nothing changes).

    Returns True when the layer carried a marker. A marker that keeps
    nothing readable gives the layer every view layer (``''``).
    """
    value = layer.viewlayer_render
    if not is_marker(value):
        return False
    drawing_io.check_editable(layer, "layer")
    keep = marker_settings(value) or {}
    if "opacity" in keep and layer.opacity != keep["opacity"]:
        layer.opacity = keep["opacity"]
    if "hide" in keep and layer.hide != keep["hide"]:
        layer.hide = keep["hide"]
    layer.viewlayer_render = keep.get("viewlayer", "")
    return True


def hide_source_from_render(source, entry):
    """Keep ``source`` out of renders, remembering its own ``viewlayer_render``
    (in the entry and in the marker itself)."""
    if not is_marker(source.viewlayer_render) and not entry.get("source_render_saved", 0):
        store.set_fields(entry, source_render_saved=1, source_viewlayer=source.viewlayer_render)
    marker = render_marker(entry, source)
    if source.viewlayer_render != marker:
        source.viewlayer_render = marker


def restore_source_render(source, entry):
    """Give ``source`` back its own ``viewlayer_render``."""
    if entry.get("source_render_saved", 0):
        value = store.str_field(entry, "source_viewlayer")
        if source.viewlayer_render != value:
            source.viewlayer_render = value
        store.set_fields(entry, source_render_saved=0)
    elif is_marker(source.viewlayer_render):
        source.viewlayer_render = (marker_settings(source.viewlayer_render) or {}).get("viewlayer", "")


def source_viewlayer(source, entry):
    """The view layer the source renders in when not hidden by the preview."""
    if entry.get("source_render_saved", 0):
        return store.str_field(entry, "source_viewlayer")
    value = source.viewlayer_render
    if is_marker(value):
        return (marker_settings(value) or {}).get("viewlayer", "")
    return value


def claimed_ids(grease_pencil):
    """The identities the stored entries name (source, output, end-key layer), or
    None when the stored data or one of its entries cannot be read, or was
    written by a newer version (then no tag is an orphan: nothing is released
    until Remove Animation clears what cannot be read)."""
    if store.root(grease_pencil) is None:
        return set()
    try:
        items = store.entries(grease_pencil)
        for key, entry in items:
            store.check_entry(key, entry)
    except store.StoredDataError:
        return None
    out = set()
    for _, entry in items:
        out.update(store.int_field(entry, f) for f in ("source_id", "output_id"))
        edit = entry.get("end_key_edit")
        if edit is not None and hasattr(edit, "get"):
            out.add(store.int_field(edit, "layer_id"))
    out.discard(0)
    return out


def _upgrade_markers(grease_pencil):
    """Rewrite bare render markers (before 0.3) so they keep what to give back."""
    try:
        items = store.entries(grease_pencil)
    except store.StoredDataError:
        return
    for _, entry in items:
        try:
            source = source_layer(grease_pencil, entry)
        except OwnershipError:
            continue
        if source is not None and is_marker(source.viewlayer_render) and not marker_settings(
                source.viewlayer_render):
            hide_source_from_render(source, entry)


# -- layout 1 -> 2 ---------------------------------------------------------------------------------

def migrate(grease_pencil, adopted=None):
    """Upgrade what older versions stored, in place; True when something changed.

    0.2's ``LAYER``-domain identities move into the tags (the attribute is
    removed: Blender's join corrupts it); a layout-1 property gets identities
    (:func:`_migrate_layout1`); bare render markers get what to give back.
    Linked data is left as it is (and read as it is). The output layers a
    layout-1 entry adopts are appended to ``adopted`` (:func:`.output.migrate`
    locks them: this module finds layers, :mod:`.output` writes them). Raises
    what :func:`store.entries` raises on a broken layout.
    """
    changed = layers.migrate_layer_attribute(grease_pencil)
    if changed and store.root(grease_pencil) is not None:
        try:
            items = store.entries(grease_pencil)
        except store.StoredDataError:
            items = []
        for _, entry in items:     # a layer that could not take its tag: found by name from now on
            if hasattr(entry, "get"):
                for field in ("source_id", "output_id"):
                    if store.int_field(entry, field) in changed:
                        store.set_fields(entry, **{field: 0})
    if store.root(grease_pencil) is None:
        return changed is not None
    upgraded = _migrate_layout1(grease_pencil, adopted)
    version = store.layout_version(grease_pencil)
    if changed is not None or 0 < version < store.VERSION:
        try:
            drawing_io.check_editable(grease_pencil, "Grease Pencil data")
        except drawing_io.DrawingError:
            return upgraded          # linked: read as it is
        store.root(grease_pencil)    # raises on a broken layout before anything is written
        _upgrade_markers(grease_pencil)
        if 0 < version < store.VERSION:
            store.set_layout_version(grease_pencil, store.VERSION)
        return True
    return upgraded


def _migrate_layout1(grease_pencil, adopted=None):
    """Upgrade a layout-1 property in place: give each entry's layers identities.

    A layout-1 entry named its layers only. The source is the layer with the
    stored name; the output the layer with the stored output name if it
    holds only ``GENERATED`` frames (a layer that merely took the name is never
    adopted: a new output is made at the next refresh). Returns True when
    something was upgraded; linked (read-only) data is left as it is and read
    by name. Raises what :func:`store.entries` raises on a broken layout.
    """
    if store.root(grease_pencil) is None or store.layout_version(grease_pencil) >= 2:
        return False      # layout 2 and 3 store identities
    items = store.entries(grease_pencil)
    try:
        drawing_io.check_editable(grease_pencil, "Grease Pencil data")
    except drawing_io.DrawingError:
        return False
    taken = set()
    for _, entry in items:
        if not hasattr(entry, "get"):
            continue
        name, out_name = store.entry_name(entry), entry.get("output")
        source = grease_pencil.layers.get(name) if name is not None else None
        out = grease_pencil.layers.get(out_name) if isinstance(out_name, str) else None
        if out is not None and (out == source or not only_generated(out)):
            out = None
        fields = {}
        for field, layer in (("source_id", source), ("output_id", out)):
            fields[field] = layers.new_layer_id(grease_pencil, taken) if layer is not None else 0
            taken.add(fields[field])
        store.set_fields(entry, **fields)     # first: where writing is refused nothing is tagged
        for field, layer in (("source_id", source), ("output_id", out)):
            if layer is not None and not layers.set_layer_id(grease_pencil, layer, fields[field]):
                store.set_fields(entry, **{field: 0})   # found by its name
        if out is not None and adopted is not None:
            adopted.append(out)       # locked by output.migrate
    store.set_layout_version(grease_pencil, store.VERSION)
    return True
