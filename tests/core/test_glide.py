# SPDX-License-Identifier: GPL-3.0-or-later
"""The gliding warp and pins in the engine (§4.1-4.2, §6 "Vector registration"; SPEC F3, F4).

A rough fish at frame 1 and, as the next key drawing, a re-stroked copy
bent and moved (tools/drawings.py, the Table 1 generator at a smaller
size); the lattice cell is 0.1 (about 1/25 of the drawing's size).
"""

import numpy as np
import pytest

import drawings as D
from transient_embeddings.core import storage
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.embedding import Segment
from transient_embeddings.core.errors import AnimationError, RegistrationError, StorageError
from transient_embeddings.core.registration import (GLIDE_PREALIGN_OPTIONS, Glide, mean_nearest_distance,
                                                    register_arrays)
from transient_embeddings.core.spacing import SpacingChart
from transient_embeddings.core.strokes import Strokes
from transient_embeddings.core.warp import LatticeWarp, WarpPreview

H = 0.1


@pytest.fixture(scope="module")
def case():
    src = D.rough_fish(seed=1)
    dst = D.restroke(D.rough_fish(seed=2, bend=0.12, angle=0.1, offset=(0.3, 0.15)), seed=3)
    return src, dst


def new_model(src):
    return LayerAnimation.from_key_drawings({1: src}, end_frame=13, cell_size=H)


def size(strokes):
    lo, hi = strokes.bounds()
    return float(np.max(np.asarray(hi) - np.asarray(lo)))


def carried(model, eid=0, key=1):
    """(N, 2) forward strokes of segment 0 carried to its end key."""
    e = model.embedding(eid)
    _, B, _ = e._carrier(0, "fwd")
    return B @ e.keys[key].V


# -- Glide ------------------------------------------------------------------------------

def test_a_glide_step_is_the_registration_from_that_lattice(case):
    src, dst = case
    model = new_model(src)
    e = model.embeddings[0]
    glide = model.glide(e.id, 1, dst)
    V0 = e.keys[1].V + (0.2, 0.1)
    got = glide(V0)
    pts = src.resampled_points(H / 2)
    emb = e.lattice.embed(pts)
    want = register_arrays(e.lattice.cell_corners, e.lattice.corners, emb.cell, emb.uv,
                           dst.resampled_points(H / 2), V0, 10, "RIGID",
                           prealign_options=GLIDE_PREALIGN_OPTIONS)
    assert np.array_equal(got.V, want.V)
    assert got.prealign_mode == "RIGID"


def test_gliding_drag_lands_no_worse_than_register_from_the_same_start(case):
    src, dst = case
    model = new_model(src)
    e = model.embeddings[0]
    warp = LatticeWarp(e.lattice, e.keys[1].V)
    glide = model.glide(e.id, 1, dst)
    # the artist drags the middle of the drawing roughly where it went, gliding on the way
    c = e.lattice.corners.mean(axis=0)
    assert warp.begin_drag(c)
    for k in range(1, 6):
        glide(warp.drag_to(c + k / 5 * np.array([0.3, 0.15])))
    warp.end_drag(c + (0.3, 0.15))
    start = warp.V.copy()
    warp.set_corners(glide(warp.V).V)
    dest = dst.resampled_points(H / 2)
    glided = mean_nearest_distance(e.lattice.apply(e.lattice.embed(src.points), warp.V), dest)
    reg = model.copy()
    reg.set_key_lattice(e.id, 13, start, carry_strokes=False)
    reg.register(e.id, 1, dst)
    registered = mean_nearest_distance(carried(reg), dest)
    before = mean_nearest_distance(e.lattice.apply(e.lattice.embed(src.points), start), dest)
    assert glided <= registered * 1.02 and glided < 0.5 * before


def test_set_corners_moves_the_drag_pins_with_the_lattice(case):
    src, _ = case
    e = new_model(src).embeddings[0]
    warp = LatticeWarp(e.lattice, e.keys[1].V)
    c = e.lattice.corners.mean(axis=0)
    warp.drag(c, c + (0.1, 0.0))
    W = warp.V + (0.05, -0.02)
    warp.set_corners(W)
    assert np.allclose(warp.pins[0][2], c + (0.15, -0.02), atol=1e-9)
    assert np.array_equal(warp.V, W)


# -- pins -------------------------------------------------------------------------------

def test_a_pin_is_honoured_by_register(case):
    src, dst = case
    model = new_model(src)
    e = model.embeddings[0]
    source = src.points[len(src.points) // 3]
    target = source + (0.5, 0.4)          # far off what the strokes would do
    assert model.add_pin(e.id, 1, source, target) == 0
    model.register(e.id, 1, dst)
    e = model.embeddings[0]
    at = e.lattice.apply(e.lattice.embed(source[None]), e.keys[1].V)[0]
    assert np.hypot(*(at - target)) <= 0.005 * size(dst)
    free = new_model(src)
    free.register(0, 1, dst)
    e0 = free.embeddings[0]
    assert np.hypot(*(e0.lattice.apply(e0.lattice.embed(source[None]), e0.keys[1].V)[0] - target)) > 0.2


def test_a_pin_is_honoured_by_gliding(case):
    src, dst = case
    model = new_model(src)
    e = model.embeddings[0]
    source = src.points[0]
    target = source + (0.3, 0.5)
    model.add_pin(e.id, 1, source, target)
    V = model.glide(e.id, 1, dst)(e.keys[1].V).V
    at = e.lattice.apply(e.lattice.embed(source[None]), V)[0]
    assert np.hypot(*(at - target)) <= 0.005 * size(dst)


def test_pins_of_a_breakdown_are_in_its_own_space(case):
    src, dst = case
    model = new_model(src)
    model.split_interval(7)
    e = model.embeddings[0]
    assert e.keys[1].kind == "BREAKDOWN"
    # a point as drawn at the breakdown, pinned where the end key's drawing has it
    source = e.lattice.apply(e.lattice.embed(src.points[:1]), e.keys[1].V)[0]
    target = source + (0.4, 0.0)
    model.add_pin(e.id, 7, source, target)
    model.register(e.id, 7, dst)
    e = model.embeddings[0]
    rest = e.lattice.apply(e.lattice.embed_deformed(source[None], e.keys[1].V), e.lattice.corners)
    at = e.lattice.apply(e.lattice.embed(rest), e.keys[2].V)[0]
    assert np.hypot(*(at - target)) <= 0.005 * size(dst)


def test_pin_edits_and_their_refusals(case):
    src, _ = case
    model = new_model(src)
    p = src.points[5]
    model.add_pin(0, 1, p, p + 0.1)
    model.add_pin(0, 1, p + 0.01, p)
    assert model.embeddings[0].segments[0].pins.shape == (2, 4)
    model.move_pin(0, 1, 1, (2.0, 3.0))
    assert tuple(model.embeddings[0].segments[0].pins[1, 2:]) == (2.0, 3.0)
    model.remove_pin(0, 1, 0)
    assert np.allclose(model.embeddings[0].segments[0].pins, [[*(p + 0.01), 2.0, 3.0]])
    before = storage.to_dict(model)
    for call, message in (
            (lambda: model.add_pin(0, 1, (50.0, 50.0), (0.0, 0.0)), "outside the lattice"),
            (lambda: model.add_pin(0, 1, (np.nan, 0.0), (0.0, 0.0)), "NaN"),
            (lambda: model.add_pin(0, 1, p, (0.0, np.inf)), "NaN"),
            (lambda: model.add_pin(0, 1, (1.0, 2.0, 3.0), (0.0, 0.0)), r"one \(x, y\) point"),
            (lambda: model.add_pin(0, 13, p, p), "start or breakdown key"),
            (lambda: model.remove_pin(0, 1, 3), "no pin 3"),
            (lambda: model.remove_pin(0, 1, -1), "no pin -1"),
            (lambda: model.move_pin(0, 1, 0, (np.nan, 0.0)), "NaN"),
            (lambda: model.set_pins(0, 1, [[50.0, 50.0, 0.0, 0.0]]), "outside the lattice")):
        with pytest.raises(AnimationError, match=message):
            call()
    assert storage.to_dict(model) == before
    assert model.clear_pins(0, 1) == 1
    assert len(model.embeddings[0].segments[0].pins) == 0


def test_pins_stay_through_spacing_edits_and_go_with_a_split(case):
    src, _ = case
    model = new_model(src)
    p = src.points[5]
    model.add_pin(0, 1, p, p + 0.1)
    model.set_fade(0, 0, "IN")
    assert len(model.embeddings[0].segments[0].pins) == 1
    model.split_interval(7)
    assert all(len(sg.pins) == 0 for sg in model.embeddings[0].segments)


def test_pins_round_trip_and_entries_without_pins_load(case):
    src, _ = case
    model = new_model(src)
    p = src.points[5]
    model.add_pin(0, 1, p, p + 0.1)
    d = storage.to_dict(model)
    assert d["embeddings"][0]["segments"][0]["pins"] == [*p, *(p + 0.1)]
    back = storage.from_dict(d)
    assert np.array_equal(back.embeddings[0].segments[0].pins, model.embeddings[0].segments[0].pins)
    del d["embeddings"][0]["segments"][0]["pins"]          # saved before pins existed
    assert len(storage.from_dict(d).embeddings[0].segments[0].pins) == 0
    d["embeddings"][0]["segments"][0]["pins"] = [1.0, 2.0, 3.0]
    with pytest.raises(StorageError, match=r"segments\[0\]\.pins"):
        storage.from_dict(d)
    with pytest.raises(AnimationError, match="pins must be"):
        LayerAnimation(model.boundaries, [model.embeddings[0].replace(
            segments=(Segment(SpacingChart(1, 13), "NONE", [[np.nan, 0, 0, 0]]),))])


def test_glide_refuses_pins_outside_the_lattice_and_empty_input(case):
    src, dst = case
    e = new_model(src).embeddings[0]
    pts = src.resampled_points(H / 2)
    with pytest.raises(RegistrationError, match="outside the lattice"):
        Glide(e.lattice, pts, dst.points, pins=(np.array([[50.0, 50.0]]), np.array([[0.0, 0.0]])))
    with pytest.raises(RegistrationError, match="no stroke points"):
        Glide(e.lattice, pts, np.zeros((0, 2)))
    with pytest.raises(AnimationError, match="no stroke to register"):
        new_model(src).glide(0, 1, Strokes.empty())


# -- the preview --------------------------------------------------------------------------

def test_warp_preview_is_what_the_stored_warp_shows(case):
    src, _ = case
    model = new_model(src)
    e = model.embeddings[0]
    preview = WarpPreview(model, e.id, 0)
    assert preview.frames == [4, 7, 10]
    V = e.keys[1].V + (0.2, 0.1)
    key = preview.key_lines(V)
    seg = src.segments()
    assert np.allclose(key, (e.lattice.apply(e.lattice.embed(src.points), V))[seg].reshape(-1, 2), atol=1e-12)
    stored = model.copy()
    stored.set_key_lattice(e.id, 13, V)
    for f, lines in preview.inbetween_lines(V):
        want = stored.evaluate(f)     # one embedding, no end-key strokes: the forward strokes
        assert np.allclose(lines, want.points[want.segments()].reshape(-1, 2), atol=1e-9)
    assert storage.to_dict(model) == storage.to_dict(new_model(src))   # nothing stored


def test_warp_preview_follows_constraints(case):
    src, _ = case
    model = new_model(src)
    model.add_constraint(0, src.points[10])
    e = model.embeddings[0]
    preview = WarpPreview(model, e.id, 0)
    V = e.keys[1].V + (0.1, -0.2)
    stored = model.copy()
    stored.set_key_lattice(e.id, 13, V)
    for f, lines in preview.inbetween_lines(V):
        want = stored.evaluate(f)
        assert np.allclose(lines, want.points[want.segments()].reshape(-1, 2), atol=1e-9)
