# SPDX-License-Identifier: GPL-3.0-or-later
"""The output layer, in one home: the only module that writes output layers (SPEC §6, F9).

What the ownership promise (``docs/ownership.md``) is about, for the layer
``'<source> (inbetweens)'`` the extension creates:

- create it directly above its source and own it (:func:`new_output`: a
  fresh identity in its tag, locked; never an existing layer adopted);
- found by identity (:func:`.ownership.output_layer`; this module writes,
  :mod:`.ownership` finds), renamed with a renamed source (:func:`resolve`);
- checked before every write (:func:`check_output`: only ``GENERATED``
  frames, never the source itself);
- placed above the source, locked, its display settings copied from the
  source (:func:`ensure_output`);
- the live frame written (:func:`write_frame`, one ``GENERATED`` keyframe
  at ``b0``), baked frames written and cleared (:func:`bake_frames`,
  :func:`clear_frames`);
- shown and hidden by the preview (:func:`show`, :func:`hide`);
- given back on removal (:func:`remove`, :func:`disown`, :func:`release_orphans`
  for the layers of an object joined in, :func:`migrate` adopting a 0.1
  output).

``tests/blender/test_house.py`` greps the data side for writes of an output
layer anywhere else.
"""

import numpy as np

from . import drawing_io, layers, ownership, state, store
from .errors import OwnershipError
from .ownership import GENERATED, only_generated


# -- creating, finding, following ------------------------------------------------------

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
    if not layers.set_layer_id(grease_pencil, out, value):
        value = 0            # found by its name (a parented source whose parent moved)
    out.lock = True
    store.set_fields(entry, output=out.name, output_id=value)
    return out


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
                ownership.restore_from_marker(copy)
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


def migrate(grease_pencil):
    """:func:`.ownership.migrate`, then lock the output layers a layout-1 file's
    entries adopted (holding only generated frames). True when something changed."""
    adopted = []
    changed = ownership.migrate(grease_pencil, adopted)
    for out in adopted:
        out.lock = True
    return changed


# -- the check before writing -----------------------------------------------------------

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


# -- the live output ----------------------------------------------------------------------

def ensure_output(obj, entry, source, full=False, live=None, out=None):
    """The output layer of an entry, created (without operators) if missing, checked.

    ``out`` is the output layer found by identity (None: look it up; missing:
    a new one is made, never an existing layer adopted). Raises
    :class:`~.ownership.OwnershipError` before anything is written when the
    layer holds a frame that is not ``GENERATED``: checked whole on a full
    refresh; on a frame change the one live frame is checked where it is
    written (:func:`_live_drawing`), and every frame before any is added,
    moved or removed (:func:`_fix_live_frames`). Display settings are
    copied from the source (assignments only where they differ), so an
    animated source transform or opacity is followed; while the preview dims
    the source, the output gets the source's original opacity, and it renders
    in the view layer the source renders in when not hidden from renders.
    ``full`` also puts the output directly above the source and locks it
    (done on every refresh, i.e. after every edit). With a handler ``live``
    record and not ``full``, the copy (~20 us) is skipped while the source's
    settings read (~6 us) as they were at the last copy.
    """
    grease_pencil = obj.data
    if out is None:
        out = ownership.output_layer(grease_pencil, entry)
    if out is None:
        drawing_io.check_editable(grease_pencil, "Grease Pencil data")
        out = new_output(obj, entry, source)
        full = True
    if out == source:
        raise OwnershipError(f"the output layer of '{source.name}' is the source layer itself; "
                             "nothing was written")
    if full:
        check_output(out, source)
        if not layers.is_directly_above(out, source):
            layers.move_layer_above(grease_pencil, out, source)
        if not out.lock:
            out.lock = True
    saved = store.int_field(entry, "source_saved")
    signature = None
    if live is not None:
        signature = (out.as_pointer(), saved, entry.get("source_opacity"),
                     entry.get("source_viewlayer"), layers.display_signature(source))
        if not full and signature == live.settings:
            return out
        live.settings = None
    layers.copy_layer_settings(source, out, obj, skip=("opacity", "viewlayer_render"))
    opacity = store.float_field(entry, "source_opacity", source.opacity) if saved else source.opacity
    if out.opacity != opacity:
        out.opacity = opacity
    viewlayer = ownership.source_viewlayer(source, entry)
    if out.viewlayer_render != viewlayer:
        out.viewlayer_render = viewlayer
    if live is not None:
        live.settings = signature
    return out


def _live_drawing(out, model, fix=True):
    """(drawing, fixed): the drawing of the live keyframe at ``b0`` (the only frame
    of the layer); ``fixed`` when frames had to be removed, moved or created."""
    b0 = model.boundaries[0]
    frames = out.frames
    if len(frames) == 1:
        frame = frames[0] if hasattr(frames, "__getitem__") else next(iter(frames))
        if frame.frame_number == b0 and frame.drawing is not None:
            if frame.keyframe_type != GENERATED:   # the one frame written: never a drawn key
                check_output(out)
            return frame.drawing, False
    if not fix:
        return None, False
    return _fix_live_frames(out, b0), True


def _fix_live_frames(out, b0):
    """Keep one frame at ``b0``; refuses (OwnershipError) when a frame is not GENERATED."""
    check_output(out)
    frames = out.frames
    drawing_io.check_editable(out, "layer")
    numbers = [f.frame_number for f in frames]
    keep = None
    for n in numbers:
        if keep is None and layers.frame_at(out, n) is not None:
            keep = n
        else:
            frames.remove(n)
    if keep is None:
        return layers.ensure_drawing(out, b0, GENERATED)
    if keep != b0:
        with layers.unlocked(out):
            frames.move(keep, b0)
    return layers.ensure_drawing(out, b0, GENERATED)


def write_frame(out, model, frame, plane, live=None, token=None, hidden=frozenset(), checked=False):
    """Write the strokes of ``frame`` into the live drawing of ``out``.

    With a handler ``live`` record (:class:`~.state.Live`) and the stored ``token``:
    nothing is evaluated or written when the drawing already holds this
    frame of this model, and otherwise only the values that changed are
    written (:class:`~.drawing_io.WriteRecord`). ``checked``: the caller checked
    that the data-block may be edited, once for its call.
    """
    drawing, fixed = _live_drawing(out, model)
    frame = model.shown_frame(frame)   # from bn on the last key, held (renders never blank)
    if live is None:
        if frame >= model.boundaries[0]:  # before b0 the live key is not shown yet
            drawing_io.write_drawing(drawing, model.evaluate(frame, hidden=hidden), plane, checked=checked)
        return
    if fixed:
        live.record.clear()
    done = (token, frame, plane, drawing.as_pointer(), hidden)
    if token is not None and live.written == done:
        return
    live.written = None
    if frame >= model.boundaries[0]:
        drawing_io.write_drawing(drawing, model.evaluate(frame, hidden=hidden), plane,
                                 record=live.record, checked=checked)
        state.note_own_write(out.id_data)
    live.written = done


# -- bake -----------------------------------------------------------------------------------

def clear_frames(out):
    """Remove every frame of the output layer ``out`` (all must be GENERATED)."""
    check_output(out)
    drawing_io.check_editable(out, "layer")
    for n in [f.frame_number for f in out.frames]:
        out.frames.remove(n)


def bake_frames(out, model, plane, a, b, progress=None, hidden=frozenset(), sums=None):
    """Replace every frame of ``out`` with one GENERATED keyframe per frame of [a, b].

    Embeddings whose ids are in ``hidden`` (the preview's hide / solo,
    :mod:`.visibility`) are left out, as in the live output. ``sums``: a
    (b - a + 1,) int32 array, filled with the :func:`~.drawing_io.drawing_checksum`
    of each frame's drawing (from the values written, not read back; held
    frames share their drawing's).

    Refuses (:class:`~.ownership.OwnershipError`, nothing written) an ``out``
    holding a frame that is not GENERATED.
    """
    with layers.unlocked(out):
        return _bake_frames(out, model, plane, a, b, progress, hidden, sums)


def _bake_frames(out, model, plane, a, b, progress, hidden=frozenset(), sums=None):
    """Each frame that is not held is a copy of the previous one overwritten through
    one :class:`~.drawing_io.WriteRecord`: only the values that differ (positions,
    radii) are written, the rest stays shared with the previous frame's drawing."""
    clear_frames(out)
    n = b - a + 1
    prev_strokes, prev_frame = None, None
    record = drawing_io.WriteRecord()
    total = 0
    for i, f in enumerate(range(a, b + 1)):
        strokes = model.evaluate_shown(f, hidden)
        if prev_frame is not None and _same_strokes(strokes, prev_strokes):
            out.frames.copy(prev_frame, f, instance_drawing=True)
        else:
            if prev_frame is not None:
                out.frames.copy(prev_frame, f)
            drawing = layers.ensure_drawing(out, f)
            if prev_frame is not None:
                record.follow_copy(drawing)
            drawing_io.write_drawing(drawing, strokes, plane, record=record)
            if sums is not None:
                total = drawing_io.drawing_checksum(drawing, record)
        if sums is not None:
            sums[i] = total
        layers.set_keyframe_type(out, f, GENERATED)
        prev_strokes, prev_frame = strokes, f
        if progress is not None:
            progress(i + 1, n)
    return n


def _same_strokes(strokes, prev):
    """``strokes.equals(prev)``; a frame that moves is told from a strided sample of
    64 of its points (a full comparison of every array only when those agree)."""
    a, b = strokes.points, prev.points
    step = max(len(a) // 64, 1)
    if a.shape != b.shape or not np.array_equal(a[::step], b[::step]):
        return False
    return strokes.equals(prev)


# -- preview --------------------------------------------------------------------------------

def show(out, opacity, viewlayer):
    """The preview on: ``out`` shown at ``opacity`` (the source's own), rendering in ``viewlayer``."""
    if out.hide:
        out.hide = False
    if out.opacity != opacity:
        out.opacity = opacity
    if out.viewlayer_render != viewlayer:
        out.viewlayer_render = viewlayer


def hide(out):
    """The preview off: ``out`` hidden."""
    if not out.hide:
        out.hide = True


# -- giving it back ---------------------------------------------------------------------------

def remove(grease_pencil, out):
    """Remove the output layer when it holds only generated frames; else stop owning it
    (it holds a key someone drew: kept, unlocked). True when it was removed."""
    if only_generated(out):
        grease_pencil.layers.remove(out)
        return True
    disown(grease_pencil, out)
    return False


def disown(grease_pencil, layer):
    """Stop owning ``layer`` (an output, the end-key layer, a touch-ups layer): its
    identity is cleared and it is unlocked."""
    layers.set_layer_id(grease_pencil, layer, 0)
    layer.lock = False


def release_orphans(grease_pencil, claimed=None):
    """Give back every layer whose tag no stored entry claims; returns the names of
    those kept (not the output layers removed).

    Such layers come from an object joined into this one (Ctrl+J keeps the
    joined object's layers, tags included, but drops its stored property) or
    from a file whose property is gone. Like Remove Animation: a source gets
    what its render marker keeps (opacity, visibility, view layer) and loses
    its tag; a locked output holding only generated frames is removed; any
    other layer (an end-key layer, an unlocked output, a source shown as
    it is) only loses its tag and its render marker. Layers sharing one tag
    are an output and the copies the artist duplicated from it, which
    nothing can tell apart once no entry names them: all are kept (unlocked),
    as every copy of an output is a plain layer (:func:`resolve`). Linked and override
    data, and data the stored property cannot say anything about
    (unreadable or newer: :func:`claimed_ids` None), are left as they are.
    """
    ids = layers.layer_ids(grease_pencil)
    if not any(ids):
        return []
    claimed = ownership.claimed_ids(grease_pencil) if claimed is None else claimed
    if claimed is None:
        return []
    orphans = [(layer, value) for layer, value in zip(list(grease_pencil.layers), ids)
               if value and value not in claimed]
    if not orphans:
        return []
    try:
        drawing_io.check_editable(grease_pencil, "Grease Pencil data")
    except drawing_io.DrawingError:
        return []
    names = []
    for layer, value in orphans:
        if layer.lock and len(layer.frames) and only_generated(layer) and ids.count(value) == 1 \
                and not ownership.is_marker(layer.viewlayer_render):
            grease_pencil.layers.remove(layer)
            continue
        names.append(layer.name)
        ownership.restore_from_marker(layer)
        if layer.lock and any(f.keyframe_type == GENERATED for f in layer.frames):
            layer.lock = False    # an output holding a drawn key, or one of its copies: kept, no longer owned
        layers.set_layer_id(grease_pencil, layer, 0)
    return names


def adopt(grease_pencil):
    """Bring a loaded data-block in line with this version (:func:`migrate`), then
    give back orphan tags (:func:`release_orphans`); returns the names of the
    layers given back."""
    migrate(grease_pencil)
    return release_orphans(grease_pencil)
