# SPDX-License-Identifier: GPL-3.0-or-later
"""Dope-sheet sync plan (core/key_sync.py): moves, adds, deletes, retiming, applying."""

import numpy as np
import pytest

from transient_embeddings.core import key_sync
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.errors import AnimationError
from transient_embeddings.core.strokes import Strokes


def keys(*pairs):
    return [(f, p, "KEYFRAME") for f, p in pairs]


def test_frame_sets_ignore_the_end():
    assert key_sync.frame_sets([1, 13, 25], (1, 13, 25)) == ([25], [])
    assert key_sync.frame_sets([1], (1, 13, 25)) == ([], [13])


def test_moves_are_recognized_by_drawing_identity():
    rec = ((1, 10), (13, 11))
    assert key_sync.match_keys(rec, keys((1, 10), (17, 11))) == ([(13, 17)], [], [])
    # an unknown drawing is an add, a missing one a delete
    assert key_sync.match_keys(rec, keys((1, 10), (9, 12))) == ([], [9], [13])


def test_moves_that_reorder_keys_become_delete_and_add():
    rec = ((1, 10), (13, 11), (25, 12))
    moved, added, deleted = key_sync.match_keys(rec, keys((1, 10), (26, 11), (25, 12)))
    assert moved == [] and added == [26] and deleted == [13]


def test_detect_pairs_in_order_without_a_record():
    assert key_sync.detect(keys((1, 5), (15, 6)), (1, 13, 25)) == \
        {"moved": [(13, 15)], "added": [], "deleted": []}
    assert key_sync.detect(keys((1, 5), (7, 6), (15, 9)), (1, 13, 25)) == \
        {"moved": [], "added": [7, 15], "deleted": [13]}


def test_pure_moves_only_from_a_record_in_sync():
    rec = ((1, 10), (13, 11))
    assert key_sync.pure_moves(keys((1, 10), (15, 11)), (1, 13, 25), rec) == [(13, 15)]
    assert key_sync.pure_moves(keys((1, 10), (13, 11)), (1, 13, 25), rec) is None     # in sync
    assert key_sync.pure_moves(keys((1, 10), (15, 12)), (1, 13, 25), rec) is None     # not a move
    assert key_sync.pure_moves(keys((1, 10), (15, 11)), (1, 13, 25), None) is None


def _model():
    s = Strokes.from_polylines([np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]])])
    return LayerAnimation.from_key_drawings({1: s, 13: s}, 25, 0.25)


def test_retime_moves_the_end_with_the_last_key_and_refuses_reordering():
    m = key_sync.retime(_model(), [(13, 17)])
    assert m.boundaries == (1, 17, 29)
    with pytest.raises(AnimationError, match="order"):
        key_sync.retime(_model(), [(1, 20)])


def test_apply_sync_adds_splits_and_removes():
    m = _model()
    s = Strokes.from_polylines([np.array([[0.0, 1.0], [1.0, 1.5]])])
    out = key_sync.apply_sync(m, {"moved": [], "added": [7], "deleted": []}, {7: s}, 0.25)
    assert m.boundaries == (1, 7, 13, 25) and len(out["created_embeddings"]) == 1
    out = key_sync.apply_sync(m, {"moved": [], "added": [], "deleted": [13]}, {}, 0.25)
    assert 13 not in m.boundaries and out["removed_embeddings"]


def test_a_key_moved_past_its_neighbour_is_refused_and_nothing_changes():
    """Issue 22 §4: syncing it as a delete plus an add removed its embeddings."""
    m = _model()
    rec = ((1, 10), (13, 11))
    keys = sorted([(13, 10, 'KEYFRAME'), (5, 11, 'KEYFRAME')])    # key 1 dragged past key 13
    rep = key_sync.detect(keys, m.boundaries, rec)
    assert rep["reordered"] == [(1, 13), (13, 5)]
    before = m.embeddings
    with pytest.raises(AnimationError, match="the key at frame 1 was moved to 13, past its neighbour"):
        key_sync.apply_sync(m, rep, {}, 0.25)
    assert m.embeddings is before and m.boundaries == (1, 13, 25)
    assert "reordered" not in key_sync.detect([(1, 10, 'KEYFRAME'), (15, 11, 'KEYFRAME')], m.boundaries, rec)
