# SPDX-License-Identifier: GPL-3.0-or-later
"""C1 timing across keys (beyond the paper §8.2, issue 29): a constrained
point's speed (arc length of its trajectory per frame) matched at a key."""

import numpy as np
import pytest

from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.spacing import SpacingChart
from transient_embeddings.core.storage import from_dict, to_dict
from test_animation import H, ball, shift_V


def chained(d0=1.0, d1=3.0, frames=(0, 10, 20), presets=("LINEAR", "LINEAR"), match=True):
    """Two embeddings, a constraint chained (G1) across the key at frames[1];
    the point moves ~d0 over the first interval, ~d1 over the second."""
    f0, fk, f1 = frames
    model = LayerAnimation.from_key_drawings({f0: ball(seed=1), fk: ball(d0, 0.0, seed=2)},
                                             end_frame=f1, cell_size=H)
    e0, e1 = (model.embeddings_starting(f)[0][0].id for f in (f0, fk))
    model.set_key_lattice(e0, fk, shift_V(model.embedding(e0), dx=d0))
    model.set_key_lattice(e1, f1, shift_V(model.embedding(e1), dx=d1, dy=0.2 * d1))
    for eid, p in zip((e0, e1), presets):
        sp = model.embedding(eid).segments[0].spacing
        model.set_spacing(eid, 0, SpacingChart.from_preset(sp.f0, sp.f1, p))
    c0 = model.add_constraint(e0, model.embedding(e0).keys[0].strokes.points[3])
    c1 = model.chain_constraint(e0, c0, e1, g1=True, match_speed=match)
    return model, (e0, c0), (e1, c1), fk


def speeds(model, a, b, fk):
    """Arc length per frame of the point one frame before and one frame after the key."""
    p = [model.constraint_point(*a, fk - 1), model.constraint_point(*b, fk),
         model.constraint_point(*b, fk + 1)]
    return float(np.hypot(*(p[1] - p[0]))), float(np.hypot(*(p[2] - p[1])))


@pytest.mark.parametrize("d0, d1, frames, presets", [
    (1.0, 3.0, (0, 10, 20), ("LINEAR", "LINEAR")),
    (3.0, 1.0, (0, 6, 20), ("LINEAR", "LINEAR")),
    (1.0, 2.0, (0, 12, 17), ("EASE_IN", "LINEAR")),
    (2.0, 1.0, (0, 8, 20), ("LINEAR", "EASE_OUT")),
    (1.0, 3.0, (0, 10, 18), ("EASE_OUT", "LINEAR")),       # eased into the key on one side only
    (1.5, 1.0, (0, 9, 21), ("EASE_IN_OUT", "EASE_IN_OUT")),
    (4.0, 1.0, (0, 20, 24), ("EASE_OUT", "LINEAR")),         # a strong ease meets a short linear side
    (1.0, 3.0, (0, 2, 9), ("LINEAR", "LINEAR")),             # two frames: one tick serves the key
    (1.0, 3.0, (0, 3, 5), ("LINEAR", "EASE_IN")),
])
def test_speed_is_continuous_at_a_matched_chain_key(d0, d1, frames, presets):
    off = chained(d0, d1, frames, presets, match=False)
    model, a, b, fk = chained(d0, d1, frames, presets)
    v0, v1 = speeds(model, a, b, fk)
    assert abs(v0 - v1) <= 0.05 * max(v0, v1), (v0, v1)
    # the keys' positions and frames stay; S = 0, 1 at the keys
    assert np.allclose(model.constraint_point(*a, fk), off[0].constraint_point(*off[1], fk), atol=1e-9)
    for e, s in ((model.embedding(a[0]), 0), (model.embedding(b[0]), 0)):
        S = model.timing(e, s)
        assert (S(S.f0), S(S.f1)) == (0.0, 1.0) and (S.f0, S.f1) == tuple(e.key_frames)
    assert min(v0, v1) > 0


def test_the_issue_case_jumps_one_to_three_without_it():
    before, after = speeds(*chained(1.0, 3.0, (0, 10, 20), match=False))
    assert 2.5 < after / before < 3.5


def test_only_the_ticks_next_to_the_key_move():
    model, a, b, fk = chained(1.0, 3.0, (0, 10, 20), ("EASE_IN", "EASE_OUT"))
    for e, near in ((model.embedding(a[0]), -2), (model.embedding(b[0]), 1)):
        stored, timed = e.segments[0].spacing, model.timing(e, 0)
        moved = np.flatnonzero(stored.ticks != timed.ticks)
        assert moved.tolist() == [len(stored.ticks) + near if near < 0 else near]


def test_turning_it_off_restores_the_charts_and_inbetweens_exactly():
    model, a, b, fk = chained()
    ref, *_ = chained(match=False)
    model.set_match_speed(b[0], b[1], fk, on=False)
    for e, r in zip(model.embeddings, ref.embeddings):
        assert model.timing(e, 0) == e.segments[0].spacing == r.segments[0].spacing
    for f in (fk - 1, fk + 1, fk + 4):
        assert np.array_equal(model.evaluate(f).points, ref.evaluate(f).points)


def test_a_breakdown_key_matches_its_two_segments():
    model = LayerAnimation.from_key_drawings({0: ball(seed=1)}, end_frame=16, cell_size=H)
    eid = model.embeddings[0].id
    model.set_key_lattice(eid, 16, shift_V(model.embedding(eid), dx=4.0))
    cid = model.add_constraint(eid, model.embedding(eid).keys[0].strokes.points[3])
    model.split_interval(4)
    e = model.embedding(eid)
    model.set_spacing(eid, 0, SpacingChart.linear(0, 4))          # edited: its own chart now
    model.set_spacing(eid, 1, SpacingChart.from_preset(4, 16, "EASE_OUT"))
    v = lambda m: speeds(m, (eid, cid), (eid, cid), 4)
    v0, v1 = v(model)
    assert abs(v0 - v1) > 0.3 * max(v0, v1)
    model.set_match_speed(eid, cid, 4)
    v0, v1 = v(model)
    assert model.embedding(eid).keys[1].match_speed == cid
    assert abs(v0 - v1) <= 0.05 * max(v0, v1), (v0, v1)


def test_retime_keeps_the_speeds_matched():
    model, a, b, fk = chained(1.0, 3.0, (0, 10, 20))
    model.move_boundary(20, 26)
    assert abs(np.subtract(*speeds(model, a, b, fk))) <= 0.05 * max(speeds(model, a, b, fk))
    model.move_boundary(fk, fk + 3)
    v0, v1 = speeds(model, a, b, fk + 3)
    assert abs(v0 - v1) <= 0.05 * max(v0, v1), (v0, v1)


def test_stored_and_old_forms_load():
    model, a, b, fk = chained()
    d = to_dict(model)
    back = from_dict(d)
    assert back.embedding(b[0]).constraint(b[1]).match_speed
    assert np.array_equal(back.evaluate(fk + 1).points, model.evaluate(fk + 1).points)
    old = to_dict(chained(match=False)[0])
    old["schema"] = 2
    assert not from_dict(old).embedding(b[0]).constraint(b[1]).match_speed


def test_a_split_is_invisible_until_edited_with_speeds_matched():
    model, a, b, fk = chained(1.0, 3.0, (0, 10, 20))
    frames = range(0, 20)
    before = [model.evaluate(f).points for f in frames]
    model.split_interval(14)
    for f, p in zip(frames, before):
        assert np.array_equal(model.evaluate(f).points, p), f


def test_refused_without_a_chain():
    model, a, b, fk = chained(match=False)
    from transient_embeddings.core.errors import AnimationError
    with pytest.raises(AnimationError, match="not chained"):
        model.set_match_speed(a[0], a[1], 0)


def broken_down_matched():
    """One embedding 0 -> 16 broken down at 4, both halves edited, speed matched at 4."""
    model = LayerAnimation.from_key_drawings({0: ball(seed=1)}, end_frame=16, cell_size=H)
    eid = model.embeddings[0].id
    model.set_key_lattice(eid, 16, shift_V(model.embedding(eid), dx=4.0, dy=1.0))
    cid = model.add_constraint(eid, model.embedding(eid).keys[0].strokes.points[3])
    model.split_interval(4)
    model.set_spacing(eid, 0, SpacingChart.from_preset(0, 4, "EASE_IN"))
    model.set_spacing(eid, 1, SpacingChart.from_preset(4, 16, "EASE_OUT"))
    model.set_match_speed(eid, cid, 4)
    return model, eid, cid


@pytest.mark.parametrize("at, end_keys", [(10, False), (2, False), (10, True), (13, False)])
def test_splits_next_to_a_matched_breakdown_change_no_frame(at, end_keys):
    model, eid, cid = broken_down_matched()
    before = [model.evaluate(f).points for f in range(0, 17)]
    model.split_interval(at, make_end_keys=end_keys)
    for f, p in zip(range(0, 17), before):
        assert np.array_equal(model.evaluate(f).points, p), f


def test_removing_the_breakdown_drops_its_match():
    model, eid, cid = broken_down_matched()
    model.remove_interval(4)
    e = model.embedding(eid)
    assert e.key_frames == [0, 16] and model.timing(e, 0) == e.segments[0].spacing


def test_undo_is_a_state_the_model_copies_carry():
    model, eid, cid = broken_down_matched()
    saved = model.copy()
    model.set_match_speed(eid, cid, 4, on=False)
    assert model.embedding(eid).keys[1].match_speed is None
    assert saved.embedding(eid).keys[1].match_speed == cid
    assert saved.timing(saved.embedding(eid), 1) != saved.embedding(eid).segments[1].spacing


def test_with_key_steps_keeps_the_ends_and_other_ticks():
    from transient_embeddings.core.spacing import with_key_steps
    sp = SpacingChart.from_preset(3, 13, "EASE_IN_OUT")
    out = with_key_steps(sp, 0.05, 0.03)
    assert (out.f0, out.f1) == (3, 13) and out(3) == 0.0 and out(13) == 1.0
    assert out(4) == 0.05 and abs((1.0 - out(12)) - 0.03) < 1e-15
    assert np.array_equal(out.ticks[2:-2], sp.ticks[2:-2])
    assert np.all(np.diff(out(np.linspace(3, 13, 1001))) > 0)
    assert with_key_steps(SpacingChart.linear(0, 1), 0.3) == SpacingChart.linear(0, 1)
    # asked for more than the next tick allows: clamped inside, still increasing
    big = with_key_steps(sp, 0.9)
    assert sp.ticks[2] > big(4) > 0.99 * sp.ticks[2]


def test_the_spacing_chart_marks_the_matched_ticks():
    from transient_embeddings import spacing_chart
    model, a, b, fk = chained(1.0, 3.0, (0, 10, 20))
    ea, eb = model.embedding(a[0]), model.embedding(b[0])
    assert spacing_chart.matched_frames(model, ea, 0) == (9,)
    assert spacing_chart.matched_frames(model, eb, 0) == (11,)
    values, frames, bbox = spacing_chart.embedding_chart(model, eb, 0, 12)
    assert np.array_equal(values, model.timing(eb, 0).ticks)
    geom = spacing_chart.chart_geometry(values, frames, bbox, matched=(11,))
    lay = spacing_chart.chart_layout(bbox)
    assert len(geom["matched"]) == 2 and np.allclose(geom["matched"][:, 1], lay.y_top - values[1] * lay.length)
    off, *_ = chained(1.0, 3.0, (0, 10, 20), match=False)
    assert spacing_chart.matched_frames(off, off.embedding(b[0]), 0) == ()


def test_removing_the_constraint_or_its_chain_drops_the_match():
    model, eid, cid = broken_down_matched()
    model.remove_constraint(eid, cid)
    assert model.embedding(eid).keys[1].match_speed is None
    model, a, b, fk = chained()
    model.remove_constraint(*a)
    c = model.embedding(b[0]).constraint(b[1])
    assert c.chain_prev is None and not c.match_speed
