# SPDX-License-Identifier: GPL-3.0-or-later
"""Which embeddings a layer shows, and removing one (SPEC F9; §3.1).

Display: hide, show or solo embeddings in the live output and bake
(the entry's ``display`` group, :mod:`.visibility`); display only, never
part of the model. Removal: an embedding's motion removed, its strokes
kept as static embeddings or erased from its key drawings in the same
edit. Each function takes an animated layer (an
:class:`~.animated.AnimatedLayer`, or ``obj, layer_name``).
"""

import numpy as np

from ..core import key_drawings, stroke_owners
from ..core.errors import TransientError
from . import bake, drawing_io, layers, output, runtime, store, visibility
from .animated import current_frame, takes_layer
from .edit import edit_model
from .errors import SessionError
from .key_io import own_key_drawing


@takes_layer(check=False)
def embedding_display(layer):
    """(hidden ids, solo id or -1) of a layer's preview (see :mod:`.visibility`)."""
    return visibility.state(layer.entry)


@takes_layer(check=False)
def hidden_embeddings(layer, model):
    """frozenset of the ids of ``model``'s embeddings the layer's live output
    leaves out (hidden, or not the solo one; see :mod:`.visibility`): what the
    output evaluates without (``model.evaluate(frame, hidden=hidden)``)."""
    return visibility.hidden_ids(layer.entry, model)


@takes_layer
def set_embedding_display(layer, mode, eid=-1):
    """Hide, show or solo one embedding in the live output and bake, or show all.

    ``mode``: 'HIDE' / 'SHOW' (embedding ``eid``), 'SOLO' (``eid`` alone),
    'SHOW_ALL'. Display only (saved with the file, never in the model). A
    bake of the layer is cleared (back to the live preview, which shows the
    new state); the output is rewritten. Returns the hidden ids now in effect.
    """
    layer.check_editable()
    entry = layer.entry
    model = layer.model()
    if mode not in ("HIDE", "SHOW", "SOLO", "SHOW_ALL"):
        raise SessionError(f"unknown display mode {mode!r}; use HIDE, SHOW, SOLO or SHOW_ALL")
    hidden, solo = visibility.state(entry)
    if mode != "SHOW_ALL":
        model.embedding(eid)
    if mode == "HIDE":
        if solo == eid:
            solo = -1
        hidden = set(hidden) | {eid}
    elif mode == "SHOW":
        hidden = set(hidden) - {eid}
        if solo >= 0 and solo != eid:
            hidden = {e.id for e in model.embeddings} - {solo, eid}
            solo = -1
    elif mode == "SOLO":
        solo = eid
    else:
        hidden, solo = set(), -1
    if store.int_field(entry, "baked"):
        if layer.out is not None:
            source = layer.require_source()
            output.check_output(layer.out, source)
            store.say_kept(layer.data, layer.key, bake.clear(layer.obj, entry, source, layer.out))
        bake.mark_live(entry)
    visibility.set_state(entry, hidden, solo)
    runtime.refresh_layer(layer, current_frame(), raise_errors=False, model=model, keep_record=True)
    return sorted(visibility.hidden_ids(entry, model))


def _owned_strokes(layer, model, e):
    """{frame: (drawing Strokes, [indices of e's strokes in it])} of e's start and
    breakdown key drawings (strokes recognized by their positions)."""
    source = layer.require_source()
    plane = layer.plane(model)
    found = {}
    for k in e.keys[:-1]:
        fr = layers.frame_at(source, k.frame)
        if fr is None or fr.drawing is None or not k.strokes.n_strokes:
            continue
        try:
            drawing = drawing_io.read_drawing(fr.drawing, plane)
        except TransientError as err:
            raise SessionError(f"layer '{layer.name}', key drawing at frame {k.frame}: {err}") from None
        idx = np.flatnonzero(stroke_owners.drawing_owners(model, k.frame, drawing)[0] == e.id)
        if len(idx):
            found[k.frame] = (drawing, idx.tolist())
    return found


@takes_layer
def remove_embedding(layer, eid, delete_strokes=False):
    """Remove the motion of embedding ``eid`` (followers fall back to their own trajectories).

    Without ``delete_strokes`` its start and breakdown strokes become static
    embeddings again (what its key drawings show stays; see
    :meth:`..core.edits.Edits.remove_motion`). With it they
    are also erased from those key drawings, in the same edit, and the model
    follows the erased drawings exactly as after an erase by hand
    (:func:`..core.key_drawings.feed`, ``docs/live_keys.md``): the embedding
    goes, and end keys that copied those drawings lose the erased strokes.
    Returns the ids of the static embeddings made (none with ``delete_strokes``).
    """
    model = layer.model()
    e = model.embedding(eid)
    erase = _owned_strokes(layer, model, e) if delete_strokes else {}

    def fn(m):
        if not delete_strokes:
            return m.remove_motion(eid, keep_strokes=True)
        for f, (drawing, idx) in sorted(erase.items()):
            key_drawings.feed(m, f, drawing.subset(np.setdiff1d(np.arange(drawing.n_strokes), idx)),
                              hold_cleared=False)
        if any(x.id == eid for x in m.embeddings):
            m.remove_embedding(eid)
        return []

    def source_edit(m, result):
        layer.check_editable()
        source = layer.require_source()
        for f, (_, idx) in erase.items():
            drawing_io.remove_strokes(own_key_drawing(source, f), idx)

    return edit_model(layer, fn, source_edit=source_edit if erase else None)
