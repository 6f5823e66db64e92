# SPDX-License-Identifier: GPL-3.0-or-later
"""Embedding value types and their input-keyed engine caches (§3.1, §5).

A cached result is reused exactly when its inputs (lattice, key corners, key
strokes, constraint locations) are the same objects, so the checks here are
identities (``is``); an interpolation reaches its end key to 1e-9.
"""

import numpy as np

from transient_embeddings.core.embedding import InputCache, Key

from test_animation import shift_V, two_key_model


def test_edits_that_keep_a_segment_inputs_keep_its_interpolation():
    model, eid = two_key_model()
    e = model.embedding(eid)
    interp, carrier = e.interpolation(0), e._carrier(0, "fwd")
    model.set_fade(eid, 0, "OUT")
    model.set_spacing(eid, 0, e.segments[0].spacing.retimed(e.start_frame, e.end_frame))
    model.move_boundary(e.end_frame, e.end_frame + 3)          # keys change frame only
    kept = model.embedding(eid)
    assert kept is not e
    assert kept.interpolation(0) is interp and kept._carrier(0, "fwd") is carrier


def test_a_new_key_lattice_rebuilds_what_depends_on_it_only():
    model, eid = two_key_model()
    e = model.embedding(eid)
    fwd, interp = e._carrier(0, "fwd"), e.interpolation(0)
    V = shift_V(e, dx=0.3, angle=0.2)
    model.set_key_lattice(eid, e.end_frame, V)
    new = model.embedding(eid)
    assert new._carrier(0, "fwd") is fwd                        # the start key did not change
    assert new.interpolation(0) is not interp
    assert np.abs(new.interpolation(0)(1.0) - new.keys[1].V).max() < 1e-9   # the new target
    assert interp.factor is new.interpolation(0).factor         # same lattice, same constraints


def test_a_key_owns_its_corners():
    V = np.zeros((4, 2))
    k = Key(0, "BREAKDOWN", V, None)
    V[0] = 1.0
    assert not k.V.flags.writeable and k.V[0, 0] == 0.0
    assert k.replace(frame=3).V is k.V                          # values are shared, not copied


def test_input_cache_keeps_entries_whose_inputs_are_live():
    a, b = np.zeros(2), np.ones(2)
    cache = InputCache()
    cache.put("x", (a,), (), "from a")
    cache.put("x", (a, b), (1,), "from a and b")
    assert cache.get("x", (a,)) == "from a" and cache.get("x", (a, b), (2,)) is None
    kept = cache.kept({id(a)})
    assert len(kept) == 1 and kept.get("x", (a,)) == "from a"


def test_backward_strokes_are_embedded_as_strokes():
    # end key strokes partly outside the end key's lattice: the carrier embeds
    # them with their stroke offsets (runs of outside points, core/lattice.py)
    model, eid = two_key_model()
    e = model.embedding(eid)
    k = e.keys[1]
    c = k.V.mean(axis=0)
    wide = k.strokes.with_points(c + (k.strokes.points - c) * [1.5, 1.0])
    model.set_key_strokes(eid, k.frame, wide)
    e = model.embedding(eid)
    emb = e.lattice.embed_deformed(wide.points, e.keys[1].V, offsets=wide.offsets)
    alone = e.lattice.embed_deformed(wide.points, e.keys[1].V)
    assert emb.n_outside > 0 and np.any(emb.cell != alone.cell)
    _, B, _ = e._carrier(0, "bwd")
    want = e.lattice.bilinear_matrix(emb)
    assert np.array_equal(B.indices, want.indices) and np.array_equal(B.data, want.data)
    assert np.abs(B @ e.keys[1].V - wide.points).max() < 1e-9
