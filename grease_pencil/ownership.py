# SPDX-License-Identifier: GPL-3.0-or-later
"""Which layers the extension owns, found by identity, and the check before every write.

SPEC §6: the extension writes only layers it owns — the output layer it
created, holding only ``GENERATED`` frames — and follows a layer by
identity through renames and moves, never by name or position.

Identity: each animated source layer and each output layer carries a
random positive integer in the ``LAYER``-domain attribute
:data:`~.layers.LAYER_ID`; the stored entry keeps both as ``source_id`` and
``output_id`` (store layout 2; :func:`migrate` upgrades layout 1 files,
which named the layers only). A duplicated layer carries its original's
identity: the one still named as stored is the original, and the copy's
identity is cleared by :func:`resolve` — a copy of a source is a plain,
unanimated layer; a copy of an output is a plain layer the extension never
writes (delete it, or keep its frames).

Before every write of an output layer (live refresh, full or partial;
bake; clearing a bake; removal) :func:`check_output` refuses a layer that
holds any frame not of type ``GENERATED`` — a key someone drew there — and
nothing is written; the layer pauses with that message until the key is
gone. The output layer is locked (``lock``) so Blender itself refuses
drawing into it.

The end-key layer (:mod:`.end_key`: an end key's strokes shown for
redrawing) is owned the same way: an identity of its own, remembered in the
entry's ``end_key_edit`` group; it never renders (``viewlayer_render`` is
:data:`HIDDEN_FROM_RENDER`) and Remove Animation removes it.

Renders (SPEC F9): while the preview is on, the source layer's
``viewlayer_render`` names :data:`HIDDEN_FROM_RENDER`, a view layer no scene
has, so every render (on a machine without the extension too) shows the
inbetweens and no ghost of the source keys; the output layer renders in
the view layer the source had. Removing the animation or turning the
preview off restores the source's own value.
"""

from . import drawing_io, layers, store
from .errors import OwnershipError

#: Keyframe type of the live output frame and of baked frames.
GENERATED = "GENERATED"

#: ``viewlayer_render`` of a source layer while its inbetweens are shown:
#: no view layer has this name, so no render includes the layer.
HIDDEN_FROM_RENDER = "(source keys: not rendered, see Transient Embeddings)"




# -- finding the layers ---------------------------------------------------------------

def _lookup(grease_pencil, entry, field, name_field, ids):
    """(layer or None, found by name): by identity; by name only for layout 1."""
    value = store.int_field(entry, field)
    name = entry.get(name_field) if hasattr(entry, "get") else None
    name = name if isinstance(name, str) else None
    if value:
        try:
            return layers.find_layer(grease_pencil, value, name, ids), False
        except layers.LayerError as err:
            raise OwnershipError(str(err)) from None
    # layout 1 (not migrated yet, e.g. linked read-only data): by name only
    if name is None or store.layout_version(grease_pencil) >= 2:
        return None, False
    return grease_pencil.layers.get(name), True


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


def check_output(out, source=None):
    """Raise :class:`OwnershipError` unless ``out`` may be written (see module doc)."""
    if source is not None and out == source:
        raise OwnershipError(f"the output layer of '{source.name}' is the source layer itself; "
                             "nothing was written")
    for f in out.frames:
        if f.keyframe_type != GENERATED:
            raise OwnershipError(
                f"the output layer '{out.name}' holds a drawn key at frame {f.frame_number} "
                f"({f.keyframe_type.lower()}); the extension writes only generated frames, so the "
                "preview is paused: move that key to another layer or delete it")


# -- changes -------------------------------------------------------------------------------------

def new_output(obj, entry, source):
    """Create the output layer of an entry directly above ``source`` and own it.

    Never adopts an existing layer: when ``'<source> (inbetweens)'`` is taken,
    the new layer is ``'<source> (inbetweens).001'`` and so on. The layer is
    locked; its identity and name are stored in the entry.
    """
    grease_pencil = obj.data
    name = layers.unique_layer_name(grease_pencil, layers.output_layer_name(source.name))
    out, _ = layers.ensure_output_layer(obj, source, name)
    value = layers.new_layer_id(grease_pencil, taken=(store.int_field(entry, "source_id"),))
    layers.set_layer_id(grease_pencil, out, value)
    out.lock = True
    store.set_fields(entry, output=out.name, output_id=value)
    return out


def own_source(grease_pencil, source, taken=()):
    """Give ``source`` a fresh identity (animate_layer); returns it."""
    value = layers.new_layer_id(grease_pencil, taken)
    layers.set_layer_id(grease_pencil, source, value)
    return value


def resolve(grease_pencil, entry, source, out):
    """Bring the entry in line with its layers after renames and duplicates.

    The entry takes the source's current name; the output follows a renamed
    source (``'<new name> (inbetweens)'``, when that name is free and the
    output still had its default name); copies of the source or the output
    (same identity, another name) lose the identity. Assigns only what differs.
    """
    ids = layers.layer_ids(grease_pencil)
    for layer, field in ((source, "source_id"), (out, "output_id")):
        if layer is not None:
            for copy in layers.copies_of(grease_pencil, store.int_field(entry, field), layer, ids):
                layers.set_layer_id(grease_pencil, copy, 0)
    if source is None:
        return
    old = store.entry_name(entry)
    if old != source.name:
        store.set_fields(entry, name=source.name)
        if out is not None and old is not None and out.name == layers.output_layer_name(old):
            wanted = layers.output_layer_name(source.name)
            if grease_pencil.layers.get(wanted) is None and grease_pencil.layer_groups.get(wanted) is None:
                out.name = wanted
    if out is not None and entry.get("output") != out.name:
        store.set_fields(entry, output=out.name)


def hide_source_from_render(source, entry):
    """Keep ``source`` out of renders, remembering its own ``viewlayer_render``."""
    if source.viewlayer_render != HIDDEN_FROM_RENDER:
        if not entry.get("source_render_saved", 0):
            store.set_fields(entry, source_render_saved=1, source_viewlayer=source.viewlayer_render)
        source.viewlayer_render = HIDDEN_FROM_RENDER


def restore_source_render(source, entry):
    """Give ``source`` back its own ``viewlayer_render``."""
    if entry.get("source_render_saved", 0):
        value = store.str_field(entry, "source_viewlayer")
        if source.viewlayer_render != value:
            source.viewlayer_render = value
        store.set_fields(entry, source_render_saved=0)
    elif source.viewlayer_render == HIDDEN_FROM_RENDER:
        source.viewlayer_render = ""


def source_viewlayer(source, entry):
    """The view layer the source renders in when not hidden by the preview."""
    if entry.get("source_render_saved", 0):
        return store.str_field(entry, "source_viewlayer")
    value = source.viewlayer_render
    return "" if value == HIDDEN_FROM_RENDER else value


def release_output(grease_pencil, out):
    """Stop owning ``out``: its identity is cleared and it is unlocked."""
    layers.set_layer_id(grease_pencil, out, 0)
    out.lock = False


# -- layout 1 -> 2 ---------------------------------------------------------------------------------

def migrate(grease_pencil):
    """Upgrade a layout-1 property in place: give each entry's layers identities.

    A layout-1 entry named its layers only. The source is the layer with the
    stored name; the output the layer with the stored output name if it
    holds only ``GENERATED`` frames (a layer that merely took the name is never
    adopted: a new output is made at the next refresh). Returns True when
    something was upgraded; linked (read-only) data is left as it is and read
    by name. Raises what :func:`store.entries` raises on a broken layout.
    """
    if store.root(grease_pencil) is None or store.layout_version(grease_pencil) >= 2:
        return False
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
        fields = {"source_id": 0, "output_id": 0}
        if source is not None:
            fields["source_id"] = own_source(grease_pencil, source, taken)
            taken.add(fields["source_id"])
        if out is not None and out != source and only_generated(out):
            fields["output_id"] = own_source(grease_pencil, out, taken)
            taken.add(fields["output_id"])
            out.lock = True
        store.set_fields(entry, **fields)
    store.set_layout_version(grease_pencil, store.VERSION)
    return True
