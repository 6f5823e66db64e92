# SPDX-License-Identifier: GPL-3.0-or-later
"""Bake: every inbetween as a GP ``GENERATED`` keyframe of the output layer (SPEC F9).

A baked layer renders and exports without the extension. The frame-change
handler leaves a baked output layer alone. Semantics: any later edit of the
animation (``session.edit_model``, ``apply_sync``, an automatic retime)
clears the bake and returns the layer to the live preview; ``baked`` in
``layer_status`` then reads False. ``stale_bake`` is True while a bake no
longer matches the stored model or the source keys (e.g. keys moved in the
dope sheet on a baked layer, which is not retimed automatically).

Each frame of the range gets a keyframe. A frame whose strokes equal the
previous frame's (holds, frames after the end) shares the previous frame's
drawing (``frames.copy(..., instance_drawing=True)``); otherwise the
previous frame is copied and overwritten through the write record of the
previous write, which keeps the stroke layout and writes only the values
that differ (positions, radii: the rest stays shared with the previous
frame's drawing in Blender's memory).

Touch-ups. A baked layer is an artist's to fix: unlocked, a baked frame can
be redrawn by hand. So the bake records a checksum of every baked frame's
drawing (:data:`SUMS`, one int32 per frame of the range, computed from the
values written; held frames share a drawing and its checksum; selecting
strokes changes none), and whatever
clears the bake first moves the frames whose drawing no longer matches —
with their frame numbers and keyframe types, instanced frames still sharing
one drawing — to a new plain layer ``'<source> (touch-ups)'`` directly above
the output (:func:`keep_touch_ups`), which the extension never writes again.
A bake stored before checksums existed has none: its frames are cleared as
before.
"""

import numpy as np

from . import drawing_io, layers, output, ownership, runtime, state, store, visibility
from .animated import current_frame, takes_layer
from .errors import SessionError

#: Entry field: int32 checksum of each baked frame's drawing, frames a..b of ``baked_range``.
SUMS = "baked_sums"


#: Most memory the drawings of one bake may take, bytes (also at most half of
#: the memory available when the bake starts).
MAX_BAKE_BYTES = 2 * 2 ** 30
#: Memory per baked point: position, radius, opacity and the other point
#: attributes Blender keeps, with a margin (measured ~40 bytes on bpy 5.3).
BYTES_PER_POINT = 64
#: Memory per baked keyframe, a held one (sharing its drawing) included.
BYTES_PER_FRAME = 1024
#: Most frames one bake writes (~70 minutes at 24 fps): each is a keyframe and
#: an evaluation, so a bake of a million held frames would run for minutes.
MAX_BAKE_FRAMES = 100_000


def resolve_range(model, frame_start, frame_end):
    """(a, b) inclusive: (0, 0) means the animated range [b0, bn] (bn holds the last
    key, and Blender holds that frame to the end: renders are never blank).

    Refuses (SessionError) a reversed range, frames outside Blender's range
    and a bake whose drawings would need more memory than
    :func:`memory_limit` (the message gives the estimate).
    """
    if frame_start == 0 and frame_end == 0:
        a, b = model.boundaries[0], model.boundaries[-1]
    else:
        a, b = int(frame_start), int(frame_end)
    if b < a:
        raise SessionError(f"the bake range ends ({b}) before it starts ({a})")
    if a < layers.FRAME_MIN or b > layers.FRAME_MAX:
        raise SessionError(f"the bake range {a}..{b} leaves Blender's frame range "
                           f"({layers.FRAME_MIN}..{layers.FRAME_MAX})")
    if b - a + 1 > MAX_BAKE_FRAMES:
        raise SessionError(f"the bake range {a}..{b} holds {b - a + 1} frames; a bake writes at most "
                           f"{MAX_BAKE_FRAMES} (bake a shorter range)")
    need, limit = estimate_bytes(model, a, b), memory_limit()
    if need > limit:
        raise SessionError(f"baking frames {a}..{b} would need about {need / 2 ** 30:.1f} GiB "
                           f"(at most {limit / 2 ** 30:.1f} GiB); bake a shorter range")
    return a, b


def estimate_bytes(model, a, b):
    """Bytes the drawings of a bake of frames [a, b] would take.

    Inside each interval every frame holds its own drawing with the forward
    and backward strokes of the embeddings shown there; frames outside
    ``[b0, bn)`` share one drawing. An upper bound, within ~2x.
    """
    bounds = model.boundaries
    total = (b - a + 1) * BYTES_PER_FRAME
    for k in range(len(bounds) - 1):
        lo, hi = max(a, bounds[k]), min(b, bounds[k + 1] - 1)
        if hi < lo:
            continue
        points = sum(e.keys[s].strokes.n_points + e.keys[s + 1].strokes.n_points
                     for e, s in model.embeddings_at(bounds[k]))
        total += (hi - lo + 1) * points * BYTES_PER_POINT
    return total


def memory_limit():
    """:data:`MAX_BAKE_BYTES`, or half the memory available now when that is less."""
    try:
        with open("/proc/meminfo", "rb") as f:
            data = f.read()
        at = data.index(b"MemAvailable:") + len(b"MemAvailable:")     # one line read, not ~50
        available = int(data[at:data.index(b"\n", at)].split()[0]) * 1024
    except (OSError, IndexError, ValueError):
        return MAX_BAKE_BYTES
    return min(MAX_BAKE_BYTES, available // 2)


def touch_up_layer_name(source_name):
    return f"{source_name} (touch-ups)"


def checksums(out, a, b):
    """(b - a + 1,) int32 checksums of the drawings of ``out`` at frames a..b (0 where
    there is no keyframe); one per drawing, held frames sharing it share its value."""
    sums = np.zeros(b - a + 1, np.int32)
    seen = {}
    for f in out.frames:
        n, drawing = f.frame_number, f.drawing
        if drawing is None or not a <= n <= b:
            continue
        pointer = drawing.as_pointer()
        if pointer not in seen:
            seen[pointer] = drawing_io.drawing_checksum(drawing)
        sums[n - a] = seen[pointer]
    return sums


def touched_frames(out, entry):
    """[frame numbers] of ``out`` whose drawing is not what the bake wrote there
    (in frame order); [] when the bake recorded no checksums (an older file)."""
    sums = entry.get(SUMS) if hasattr(entry, "get") else None
    rng = entry.get("baked_range") if hasattr(entry, "get") else None
    if sums is None or not hasattr(sums, "typecode") or rng is None or len(rng) != 2:
        return []
    a, b = int(rng[0]), int(rng[1])
    sums = np.asarray(sums, np.int64)
    if len(sums) != b - a + 1:
        return []
    out_sums, seen, touched = {}, {}, []
    for f in out.frames:
        n, drawing = f.frame_number, f.drawing
        if drawing is None:
            continue
        pointer = drawing.as_pointer()
        if pointer not in seen:
            seen[pointer] = drawing_io.drawing_checksum(drawing)
        out_sums[n] = seen[pointer]
        if not a <= n <= b or sums[n - a] != out_sums[n]:
            touched.append(n)
    return touched


def keep_touch_ups(obj, entry, source, out):
    """Move the touched-up frames of a baked ``out`` to a new layer above it; returns
    (the new layer's name, [frame numbers]) or (None, []) when none was touched.

    Each frame keeps its number and keyframe type; frames that shared one
    drawing still share it; the touch-ups layer gets an empty keyframe where
    the output's next frame was, so each drawing shows exactly where it showed.
    The layer is a plain one (no identity, unlocked, shown and rendered like the output):
    the extension never writes it again.
    """
    touched = touched_frames(out, entry)
    if not touched:
        return None, []
    grease_pencil = obj.data
    drawing_io.check_editable(grease_pencil, "layer stack")
    numbers = [f.frame_number for f in out.frames]
    kinds = {f.frame_number: f.keyframe_type for f in out.frames}
    pointers = {f.frame_number: f.drawing.as_pointer() for f in out.frames if f.drawing is not None}
    name = layers.unique_layer_name(grease_pencil, touch_up_layer_name(source.name))
    keep, _ = layers.ensure_output_layer(obj, source, name)
    output.disown(grease_pencil, keep)                     # a plain layer: no identity, unlocked
    layers.move_layer_above(grease_pencil, keep, out)
    first = {}
    for n in touched:
        p = pointers[n]
        if p in first:
            keep.frames.copy(first[p], n, instance_drawing=True)
        else:
            keep.frames.new(n).drawing = layers.frame_at(out, n).drawing    # a copy of the content
            first[p] = n
        layers.set_keyframe_type(keep, n, kinds[n])
    moved = set(touched)
    for n, nxt in zip(numbers[:-1], numbers[1:]):
        if n in moved and nxt not in moved:
            layers.ensure_drawing(keep, nxt, kinds[nxt])      # shown up to where the output's next frame was
    viewlayer = ownership.source_viewlayer(source, entry)
    if keep.viewlayer_render != viewlayer:
        keep.viewlayer_render = viewlayer
    if keep.opacity != out.opacity:
        keep.opacity = out.opacity                          # the source's own, not the preview's dimming
    return keep.name, touched


def mark_baked(entry, a, b, sums=None):
    """Record a bake of frames a..b (``sums``: :func:`checksums` of what it wrote)."""
    store.set_fields(entry, baked=1, baked_range=[int(a), int(b)], baked_token=store.token(entry) or "")
    if sums is not None:
        store.set_fields(entry, **{SUMS: np.asarray(sums, np.int32)})


#: The bake fields of an entry that shows the live preview (no bake).
LIVE_FIELDS = {"baked": 0, "baked_range": [0, 0], "baked_token": ""}


def mark_live(entry):
    store.set_fields(entry, **LIVE_FIELDS)
    if hasattr(entry, "get") and SUMS in entry:
        del entry[SUMS]


def frames_text(frames):
    """'7', '7, 9' or '7, 9, 10, ... (14 frames)'."""
    frames = list(frames)
    text = ", ".join(str(f) for f in frames[:8])
    return text + (f", ... ({len(frames)} frames)" if len(frames) > 8 else "")


def clear(obj, entry, source, out):
    """Remove the baked frames of ``out``; the ones touched up by hand since the bake are
    moved first to a layer '<source> (touch-ups)' above it (:func:`keep_touch_ups`).
    Returns the sentence saying so, or None."""
    name, frames = keep_touch_ups(obj, entry, source, out)
    output.clear_frames(out)
    if not name:
        return None
    return (f"baked frame(s) {frames_text(frames)} of '{source.name}' were touched up by hand: "
            f"moved to layer '{name}' (the extension never writes it)")


# -- the operations (``layer``: an AnimatedLayer, or ``obj, layer_name``) -------------------

@takes_layer
def check_bake(layer, frame_start=0, frame_end=0):
    """Raise what :func:`bake` would raise before writing anything; returns (a, b).

    Lets a caller baking several layers refuse them all before baking any.
    """
    layer.check_editable()
    model = layer.model(verify=True)
    source = layer.require_source()
    if layer.out is not None:
        output.check_output(layer.out, source)
    return resolve_range(model, frame_start, frame_end)


@takes_layer
def bake(layer, frame_start=0, frame_end=0, progress=None):
    """Bake every frame of the range as GENERATED keyframes of the output layer.

    (0, 0) is the animated range ``[b0, bn]`` (``bn`` gets an empty drawing so
    nothing holds past the end); otherwise the inclusive range given (the
    last baked frame then holds). ``progress(i, n)`` is called after each
    frame. The frame handler leaves a baked layer alone; any later edit
    clears the bake. Returns the number of frames baked.
    """
    layer.check_editable()
    model = layer.model()
    source, entry = layer.require_source(), layer.entry
    a, b = resolve_range(model, frame_start, frame_end)
    out = output.ensure_output(layer.obj, entry, source, full=True, out=layer.out)
    kept = clear(layer.obj, entry, source, out) if store.int_field(entry, "baked") else None
    sums = np.zeros(b - a + 1, np.int32)      # checksums(out, a, b), from the values written
    try:
        n = output.bake_frames(out, model, layer.plane(model), a, b, progress,
                               hidden=visibility.hidden_ids(entry, model), sums=sums)
    except BaseException:
        output.clear_frames(out)
        mark_live(entry)
        runtime.refresh_layer(layer, current_frame(), model=model)
        raise
    mark_baked(entry, a, b, sums)
    store.say_kept(layer.data, layer.key, kept)
    state.clear_failure(layer.data, layer.key)
    return n


@takes_layer
def baked_range(layer):
    """(a, b), the inclusive frames of the layer's bake, or None when the layer is live.

    ``bake(layer, a, b)`` bakes the same frames again (a bake of the whole
    animation ends on ``bn``, the last key held, either way).
    """
    if not store.int_field(layer.entry, "baked"):
        return None
    a, b = (int(v) for v in layer.entry["baked_range"])
    return a, b


@takes_layer
def clear_bake(layer):
    """Remove the baked keyframes and return to the live preview."""
    layer.check_editable()
    kept = None
    if layer.out is not None and store.int_field(layer.entry, "baked"):
        kept = clear(layer.obj, layer.entry, layer.require_source(), layer.out)
    mark_live(layer.entry)
    runtime.refresh_layer(layer, current_frame())
    store.say_kept(layer.data, layer.key, kept)
