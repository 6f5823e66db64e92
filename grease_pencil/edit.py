# SPDX-License-Identifier: GPL-3.0-or-later
"""The one way to edit the model of an animated layer (the facade's ``session.edit_model``).

Build, validate, then store: ``fn`` edits a copy, the copy is validated
and encoded, the source keys change only in ``source_edit``, and only then
is anything written; a refused edit changes nothing (SPEC §6).
"""

from ..core import key_sync
from . import bake as _bake
from . import output, runtime, state, store, sync
from .animated import check_frames, current_frame, in_operator, takes_layer


@takes_layer
def edit_model(layer, fn, source_edit=None, finish_moves=True, token=None):
    """Edit the animation of a layer: ``fn(model_copy)`` then store it.

    Keys moved in the dope sheet and not yet retimed (:func:`.sync.moves_of`;
    its undo step was pushed before the ``depsgraph_update_post`` retime
    could run) are retimed first, in the same edit, so the stored state is
    one the artist saw; ``finish_moves`` False leaves them to ``fn``
    (``live_keys.apply_sync``). ``token``: the stored token (default: a new
    random one; ``live_keys.retime_moved_keys`` derives it from the state
    retimed, so a retime finished again after undo is the same stored state).

    The copy is validated and its stored form built; then
    ``source_edit(model_copy, result)`` runs, if given — the one place where
    an edit changes source keys (trace and split write a key drawing with
    ``key_io.write_key_drawing``, remove interval and retime call
    ``key_io.remove_key`` / ``key_io.move_key``) — and the model is stored (new
    token), a bake is cleared (back to the live preview) and the output
    layer is refreshed at the current frame (touched-up baked frames are
    kept on a layer of their own first, :func:`.bake.clear`). In an
    operator's call, on a layer whose key drawings were last found agreeing
    with the model (:func:`.state.agreed`: the edit keeps them agreeing),
    the output write is flagged as the edit's own (:func:`.state.note_own_edit`,
    with the source keys' signature), so the depsgraph update it causes
    does not re-check the key drawings. If
    ``fn``, the validation or ``source_edit`` raises (a TransientError,
    before writing anything), nothing changes. Returns ``fn``'s result.
    """
    grease_pencil, key, entry = layer.data, layer.key, layer.entry
    layer.check_editable()
    model = layer.model(verify=True)
    source, out = layer.require_source(), layer.out
    was_baked = bool(store.int_field(entry, "baked"))
    if was_baked and out is not None:
        output.check_output(out, source)   # the bake is cleared below: refuse before
    candidate = model.copy()
    # the source keys, read once: only source_edit changes them
    drawings = sync.source_drawings(source) if source is not None else None
    keys = sync.source_keys(source, drawings) if source is not None else None
    moves = sync.moves_of(grease_pencil, key, entry, source, model, baked=True, keys=keys) \
        if finish_moves and source is not None else None
    if moves:
        key_sync.retime(candidate, moves)
    result = fn(candidate)
    candidate.validate()
    check_frames(candidate.boundaries, "the edit")
    store.check_budget(grease_pencil, key, candidate)
    form = store.model_form(candidate)
    if source_edit is not None:
        source_edit(candidate, result)
        drawings = keys = None           # read again below
    fields = store.carried_fields(entry)
    fields.update(model=form, **_bake.LIVE_FIELDS)
    if source is not None:
        fields.update(sync.synced_fields(source, candidate, unchanged=source_edit is None and in_operator()
                                         and state.agreed(grease_pencil, key), drawings=drawings))
    kept = _bake.clear(layer.obj, entry, source, out) if was_baked and out is not None else None
    tok = store.write_entry(grease_pencil, key, fields, token)
    entry = store.entry_by_key(grease_pencil, key)
    store.remember(grease_pencil, key, tok, candidate, entry)
    layer.stored(entry, candidate)
    store.clear_notes(grease_pencil, key)
    store.say_kept(grease_pencil, key, kept)
    state.clear_failure(grease_pencil, key)
    writes = state.writes()
    runtime.refresh_layer(layer, current_frame(), raise_errors=False, model=candidate, keep_record=True)
    sync.note_synced(grease_pencil, key, entry, source, candidate, keys)
    if in_operator() and state.writes() != writes and state.agreed(grease_pencil, key):
        state.note_own_edit(grease_pencil, key, sync.key_signature(source, drawings))   # its update is its own
    return result
