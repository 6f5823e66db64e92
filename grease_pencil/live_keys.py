# SPDX-License-Identifier: GPL-3.0-or-later
"""The source keys are live (SPEC §6, ``docs/live_keys.md``): the model follows them.

What the ``depsgraph_update_post`` and undo handlers call (:mod:`.handlers`),
for every animated layer of an object, each resolved once for the update
(:func:`.animated.layers_of`): keys moved in the dope sheet retime their
boundaries (:func:`retime_moved_keys`), keyframe types changed there turn
breakdowns into keys and back (:func:`follow_key_types`), and edited key
drawings feed the model (:func:`follow_key_drawings`). :func:`follow` runs
the three, except on the layers whose update is an edit's own write
(:func:`.state.take_own_edit`). Everything else (added or deleted keys,
moves of a baked layer) is only flagged: ``layer_status()['unsynced']``
lists it, :func:`sync_report` says it and :func:`apply_sync` brings the
model in line.
"""

from ..core import key_drawings, key_sync
from ..core.errors import TransientError
from ..core.lattice import default_cell_size
from . import runtime, state, store, sync
from .animated import layers_of, print_refusal, takes_layer
from .edit import edit_model

#: (data uid, entry key) -> the token of a key-type change refused (noted once).
_REFUSED = {}


def follow(obj, depsgraph=None):
    """The model follows the source keys of every animated layer of ``obj`` (the
    depsgraph handler; never raises): layers whose update is an operator's
    edit's own write (their key drawings agreed with the model before it, and
    read the same keys, point and stroke counts as when it stored them) are
    left alone; the others are retimed, their key types and key drawings
    followed. ``depsgraph``: the one whose update this is (just evaluated),
    whose copy of the key drawings the check reads (:func:`follow_key_drawings`)."""
    found = [layer for layer in layers_of(obj)
             if not state.take_own_edit(layer.data, layer.key, lambda s=layer.source: sync.key_signature(s))]
    if found:
        retime_moved_keys(obj, found)
        follow_key_types(obj, found)
        follow_key_drawings(obj, found, depsgraph)


def _layers(obj, found):
    return layers_of(obj) if found is None else found


def _writable(obj, found):
    """The layers of :func:`_layers` whose data-block may be written (linked, override)."""
    for layer in _layers(obj, found):
        try:
            layer.check_editable()
        except TransientError:
            continue
        yield layer


def retime_moved_keys(obj, found=None):
    """Retime the layers of ``obj`` whose keys were moved in the dope sheet (pure
    moves since they were last in sync; see :func:`.sync.moves_of`).

    ``found``: the layers resolved for this update (default: every animated
    layer of ``obj``). A layer whose retime is refused is printed and left
    flagged as unsynced. Returns the number of layers retimed.
    """
    done = 0
    for layer in _layers(obj, found):
        try:
            if state.failure(layer.data, layer.key, store.token(layer.entry)) is not None:
                continue
            moved = sync.moves_of(layer.data, layer.key, layer.entry, layer.source, layer.model())
        except TransientError:
            continue
        if not moved:
            continue
        tok = store.derived_token(store.token(layer.entry), repr(moved))
        try:
            edit_model(layer, lambda m: None, token=tok)   # edit_model retimes them first
        except TransientError as err:
            print_refusal(f"could not retime layer '{layer.name}'", err)
            continue
        done += 1
    return done


def follow_key_types(obj, found=None):
    """Breakdown <-> key from the dope sheet's keyframe type (Fig. 4a).

    For every animated layer of ``obj`` whose keys are in sync with its
    boundaries (neither baked nor paused): a breakdown typed otherwise becomes a
    key with end keys (:meth:`..core.edits.Edits.breakdown_to_key`), a key
    typed ``BREAKDOWN`` merges its embeddings back
    (:meth:`..core.edits.Edits.key_to_breakdown`), each layer in one edit.
    A merge that is not well defined is refused: nothing changes and the
    panel notes why (once per stored state). Never raises. Returns the
    number of layers changed.
    """
    done = 0
    for layer in _writable(obj, found):
        try:
            entry = layer.entry
            if store.int_field(entry, "baked") or runtime.paused(layer.data, layer.key, entry) is not None:
                continue
            model = layer.model()
            bounds = list(model.boundaries[:-1])
            keys = sync.key_types(layer.source)            # no drawing read
            changes = key_sync.key_type_changes(model, keys) if [k[0] for k in keys] == bounds else None
            if changes is None or changes:                 # hold-end markers (5.0) among them?
                keys = sync.source_drawings(layer.source)
                if [k[0] for k in keys] != bounds:
                    continue
                changes = key_sync.key_type_changes(model, keys)
            if not changes:
                continue

            def convert(m, changes=changes):
                for f, kind in changes:
                    m.breakdown_to_key(f) if kind == "KEY" else m.key_to_breakdown(f)
            tok = store.derived_token(store.token(entry), repr(changes))
            where = (state.uid(layer.data), layer.key)
            if _REFUSED.get(where) == tok:
                continue
            try:
                edit_model(layer, convert, token=tok)
            except TransientError as err:
                _REFUSED[where] = tok
                store.add_note(layer.data, layer.key, f"the key type at frame(s) "
                               f"{', '.join(str(f) for f, _ in changes)} was not followed: {err}")
                continue
            done += 1
        except TransientError as err:
            print_refusal("could not follow key types", err)
    return done


def follow_key_drawings(obj, found=None, depsgraph=None):
    """Make the model follow edits of its key drawings (SPEC §6: key drawings are live).

    For every animated layer of ``obj`` whose keys are in sync with its
    boundaries (and that is not paused or linked): each key drawing that
    differs from what the model holds feeds the keys at its frame
    (:func:`..core.key_drawings.feed`), in one edit; what was re-assigned is
    noted once for the panel (``session.layer_notes``). Never raises (a
    refused feed pauses the layer). Returns the number of layers updated.

    ``depsgraph``: a depsgraph just evaluated (the handler's): the check reads
    the key drawings of its copy of the data-block, which equal the originals
    and whose reads cost the undo step nothing (:func:`.sync.changed_key_drawings`).
    """
    done = 0
    for layer in _writable(obj, found):
        key, entry = layer.key, layer.entry
        state.note_agreed(layer.data, key, False)
        try:
            if runtime.paused(layer.data, key, entry) is not None:
                continue
            model = layer.model()
            keys = sync.source_drawings(layer.source)
            if [k[0] for k in keys] != list(model.boundaries[:-1]):
                continue
            evaluated = None if depsgraph is None else depsgraph.id_eval_get(layer.data)
            changed = sync.changed_key_drawings(layer.data, key, entry, layer.source, model,
                                                layer.plane(model), keys=keys, evaluated=evaluated)
            if not changed:
                state.note_agreed(layer.data, key, True)
                continue
            said = []

            def fn(m, changed=changed, said=said):
                for f, strokes in changed:
                    line = key_drawings.describe(f, key_drawings.feed(m, f, strokes))
                    if line:
                        said.append(line)

            edit_model(layer, fn)
            state.note_agreed(layer.data, key, True)
            for line in said:
                store.add_note(layer.data, key, line)
            done += 1
        except TransientError as err:
            runtime.pause(layer.data, key, layer.entry, err)
    return done


# -- by hand: the Sync operator ------------------------------------------------------------

@takes_layer
def sync_report(layer):
    """{'moved': [(old, new)], 'added': [frames], 'deleted': [frames]}: the source
    keys (every type but GENERATED) compared with the model's boundaries
    (see :mod:`.sync` for how moves are recognized)."""
    return sync.report(layer.data, layer.key, layer.entry, layer.require_source(), layer.model())


@takes_layer
def apply_sync(layer):
    """Bring the model's boundaries in line with the source keys (one edit).

    In this order:

    1. moved keys retime their boundaries (spacing stretches; the end follows
       the last key);
    2. deleted keys: ``remove_interval`` at that boundary (an embedding
       starting there is deleted — listed in ``removed_embeddings``);
    3. added keys, earliest first, each showing exactly its drawing (see
       :func:`..core.key_sync.apply_sync`): inside an interval a
       ``BREAKDOWN`` key splits the embeddings spanning it (their breakdowns
       take the drawing), any other key splits them with end keys (new
       embeddings start from the drawing, inheriting the remaining
       transformation); strokes no lattice covers become a new static
       embedding. Before the first boundary a new interval is added in
       front; at or after the end the end moves to the key and a new last
       interval follows it (one previous-interval-length long), the
       drawing's strokes a new static embedding there.

    Returns the report with ``removed_embeddings`` and ``created_embeddings``
    added. Raises (changing nothing) when a step is impossible, e.g. deleting
    the only key.
    """
    layer.check_editable()
    model = layer.model()
    source = layer.require_source()
    plane = layer.plane(model)
    rep = sync.report(layer.data, layer.key, layer.entry, source, model)
    types = {f: t for f, _, t in sync.source_keys(source)}
    drawings = sync.read_keys(source, rep["added"], plane, layer.name)
    cell = (model.embeddings[0].lattice.cell_size if model.embeddings
            else default_cell_size([d for d in drawings.values() if d.n_points]) or 0.05)
    result = dict(rep, removed_embeddings=[], created_embeddings=[])

    def fn(m):
        result.update(key_sync.apply_sync(m, rep, drawings, cell, types))
        return result

    if not (rep["moved"] or rep["added"] or rep["deleted"]):
        return result
    return edit_model(layer, fn, finish_moves=False)
