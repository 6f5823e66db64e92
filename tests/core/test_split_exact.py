# SPDX-License-Identifier: GPL-3.0-or-later
"""Exact timeline edits (§3.2 Fig. 4, §5.2; SPEC F2, F8): a split is invisible
until edited, removing the boundary it made gives everything back, and a key
frame shows its key's drawing whatever the fade tags.

Property tests over seeded random cases: split frames, spacing (presets,
random ticks, halves), fade tags, populated or empty end keys, breakdowns or
new embeddings, constraints (edited and not) and followers.
"""

import numpy as np
import pytest

import drawings
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.spacing import PRESETS, SpacingChart
from transient_embeddings.core.errors import AnimationError
from transient_embeddings.core.storage import SCHEMA, from_dict, to_dict
from transient_embeddings.core.strokes import Strokes
from test_animation import H, shift_V

CASES = 24


def random_chart(rng, f0, f1):
    kind = rng.choice(["LINEAR", "PRESET", "TICKS", "HALVES"])
    if kind == "PRESET":
        return SpacingChart.from_preset(f0, f1, str(rng.choice(PRESETS[1:4])), float(rng.uniform(0.3, 2.5)))
    if kind == "HALVES" and f1 - f0 <= 48:
        return SpacingChart.from_preset(f0, f1, str(rng.choice(["HALVES_START", "HALVES_END"])),
                                        float(rng.uniform(0.5, 1.0)))
    if kind == "TICKS":
        ticks = np.concatenate([[0.0], np.sort(rng.uniform(0.02, 0.98, f1 - f0 - 1)), [1.0]])
        if np.all(np.diff(ticks) > 1e-6):
            return SpacingChart.from_ticks(f0, f1, ticks)
    return SpacingChart.linear(f0, f1)


def random_model(seed, follower=True):
    """Two registered embeddings (a body and an arm on it) over two or three
    intervals, random spacing and fades, constraints and a follower."""
    rng = np.random.default_rng(seed)
    body = drawings.rough_fish(scale=0.7, seed=seed)
    arm = drawings.rough_ball((0.9, 0.3), 0.25, seed=seed + 1)
    n_int = int(rng.integers(1, 3))
    frames = [0]
    for _ in range(n_int):
        frames.append(frames[-1] + int(rng.integers(6, 15)))
    model = LayerAnimation.from_key_drawings({0: Strokes.concatenate([body, arm])}, end_frame=frames[1],
                                             cell_size=H)
    eb = model.embeddings[0].id
    ea = model.separate_strokes(eb, np.arange(body.n_strokes, body.n_strokes + arm.n_strokes))
    for f in frames[2:]:
        model.add_interval(f - model.boundaries[-1])
    for eid in (eb, ea):
        for f in frames[2:]:
            model.trace(eid, "BREAKDOWN")
        e = model.embedding(eid)
        for i, k in enumerate(e.keys[1:], 1):
            V = shift_V(e, dx=rng.uniform(-0.6, 0.6) * i, dy=rng.uniform(-0.4, 0.4) * i,
                        angle=rng.uniform(-0.6, 0.6) * i, bend=rng.uniform(-0.3, 0.3))
            model.set_key_lattice(eid, k.frame, V, carry_strokes=True)
        e = model.embedding(eid)
        if rng.random() < 0.7:        # registered: the end key holds the next drawing's strokes
            end = e.keys[-1]
            carried = e.keys[0].strokes.with_points(
                e.lattice.apply(e.lattice.embed(e.keys[0].strokes.points), end.V))
            model.set_key_strokes(eid, end.frame, drawings.restroke(carried, seed=seed + eid, jitter=0.004,
                                                                    split_prob=0.0))
        e = model.embedding(eid)
        for s in range(e.n_segments):
            sp = e.segments[s].spacing
            model.set_spacing(eid, s, random_chart(rng, sp.f0, sp.f1))
            model.set_fade(eid, s, str(rng.choice(["NONE", "NONE", "IN", "OUT"])))
    if rng.random() < 0.7:
        e = model.embedding(eb)
        c = model.add_constraint(eb, e.keys[0].strokes.points[3])
        if rng.random() < 0.5:
            tr = model.embedding(eb).constraint(c).trajectories[0]
            cp = tr.control_points
            model.set_handles(eb, c, 0, start_handle=cp[0, 1] + rng.uniform(-0.2, 0.2, 2))
        if rng.random() < 0.6 and follower:
            model.add_follower(eb, c, ea)
    return model, rng


def assert_same_frames(a, b, frames, what):
    for f in frames:
        x, y = a.evaluate(f), b.evaluate(f)
        assert x.n_strokes == y.n_strokes, f"{what}: frame {f} shows {y.n_strokes} strokes, not {x.n_strokes}"
        assert np.array_equal(x.offsets, y.offsets), f"{what}: frame {f} stroke lengths differ"
        assert np.abs(x.points - y.points).max(initial=0) <= 1e-9, f"{what}: frame {f} positions differ"
        assert set(x.point_attrs) == set(y.point_attrs) and set(x.stroke_attrs) == set(y.stroke_attrs)
        for name in x.point_attrs:
            d = np.abs(np.asarray(x.point_attrs[name], float) - np.asarray(y.point_attrs[name], float))
            assert d.max(initial=0) <= 1e-9, f"{what}: frame {f} {name} differs"
        for name in x.stroke_attrs:
            assert np.array_equal(x.stroke_attrs[name], y.stroke_attrs[name]), f"{what}: frame {f} {name}"


def frames_of(model):
    return range(model.boundaries[0], model.boundaries[-1] + 1)


def inner_frame(model, rng):
    choices = [f for f in range(model.boundaries[0] + 1, model.boundaries[-1]) if f not in model.boundaries]
    return int(rng.choice(choices))


@pytest.mark.parametrize("seed", range(CASES))
def test_split_is_invisible_and_removal_gives_back(seed):
    model, rng = random_model(seed)
    before = model.copy()
    made = []
    for _ in range(int(rng.integers(1, 4))):
        f = inner_frame(model, rng)
        model.split_interval(f, make_end_keys=bool(rng.random() < 0.5))
        made.append(f)
        assert_same_frames(before, model, frames_of(before), f"split at {made}")
    # the key drawing a split writes is what the frame shows
    for f in made:
        held = [e.keys[i].strokes for e, i in model.embeddings_starting(f)]
        shown = model.evaluate(f)
        assert sum(s.n_strokes for s in held) == shown.n_strokes
    # stored and loaded: still invisible
    loaded = from_dict(to_dict(model))
    assert_same_frames(before, loaded, frames_of(before), "split, saved and loaded")
    for m in (model, loaded):
        for f in [made[i] for i in rng.permutation(len(made))]:
            m.remove_interval(f)
        assert m.boundaries == before.boundaries
        assert_same_frames(before, m, frames_of(before), "split then removed")
        assert len(m.embeddings) == len(before.embeddings)


@pytest.mark.parametrize("seed", range(8))
def test_a_split_inside_a_split_stays_invisible(seed):
    model, rng = random_model(100 + seed)
    before = model.copy()
    f = inner_frame(model, rng)
    model.split_interval(f, make_end_keys=bool(rng.random() < 0.5))
    g = inner_frame(model, rng)
    model.split_interval(g, make_end_keys=bool(rng.random() < 0.5))
    assert_same_frames(before, model, frames_of(before), "two splits")
    model.remove_interval(f)
    assert_same_frames(before, model, frames_of(before), "two splits, first removed")
    model.remove_interval(g)
    assert_same_frames(before, model, frames_of(before), "both removed")


def test_stroke_count_does_not_pile_up():
    """The issue's numbers: a frame showing n strokes shows n after a split (it
    showed more: the breakdown held both stroke sets)."""
    model, _ = random_model(3)
    for f in frames_of(model):
        n = model.evaluate(f).n_strokes
        m = model.copy()
        if f in m.boundaries:
            continue
        m.split_interval(f)
        assert [m.evaluate(g).n_strokes for g in frames_of(model)] == \
            [model.evaluate(g).n_strokes for g in frames_of(model)]
        assert m.evaluate(f).n_strokes == n


def edited_half_case():
    d0 = drawings.rough_fish(scale=0.8, seed=4)
    model = LayerAnimation.from_key_drawings({0: d0}, end_frame=12, cell_size=H)
    e = model.embeddings[0]
    model.set_key_lattice(e.id, 12, shift_V(e, dx=1.0, dy=0.4, angle=0.5, bend=0.4))
    model.set_spacing(e.id, 0, SpacingChart.from_preset(0, 12, "EASE_IN_OUT", 1.0))
    return model, e.id


def test_an_edited_half_uses_its_own_keys():
    model, eid = edited_half_case()
    chart = model.embedding(eid).segments[0].spacing
    model.split_interval(6)
    e = model.embedding(eid)
    assert all(sg.link is not None for sg in e.segments)
    # the breakdown holds what the frame shows
    assert np.abs(model.evaluate(6).points - e.keys[1].strokes.points).max() <= 1e-12
    V = e.keys[1].V + [0.1, 0.0]
    model.set_key_lattice(eid, 6, V)                 # both halves meet there: both edited
    e = model.embedding(eid)
    assert all(sg.link is None for sg in e.segments)
    # removal joins the charts at the stored S(6), not at the time fraction 6/12
    model.remove_interval(6)
    merged = model.embedding(eid).segments[0].spacing
    assert abs(merged(6) - chart(6)) <= 1e-12
    assert np.abs(merged.ticks - chart.ticks).max() <= 1e-9


def test_editing_one_half_keeps_the_other_linked():
    model, eid = edited_half_case()
    model.split_interval(4)
    before = model.copy()
    model.set_spacing(eid, 1, SpacingChart.linear(4, 12))
    e = model.embedding(eid)
    assert e.segments[0].link is not None and e.segments[1].link is None
    assert_same_frames(before, model, range(0, 5), "the unedited half")
    # retiming the far end leaves the first half as it was
    model.move_boundary(12, 14)
    assert model.embedding(eid).segments[0].link is not None
    assert_same_frames(before, model, range(0, 5), "after a retime of the other half")


def test_breakdown_removal_after_retime_joins_at_the_split_value():
    model, eid = edited_half_case()
    chart = model.embedding(eid).segments[0].spacing
    model.split_interval(3)
    model.move_boundary(3, 7)                           # both halves edited (their keys moved)
    assert all(sg.link is None for sg in model.embedding(eid).segments)
    model.remove_interval(7)
    merged = model.embedding(eid).segments[0].spacing
    assert abs(merged(7) - chart(3)) <= 1e-12          # the S(f) of the split, not 7/12


# -- fades: a key frame shows its key's drawing ---------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_key_frames_show_their_key_drawing_whatever_the_tags(seed):
    model, rng = random_model(200 + seed, follower=False)   # a follower is held where its leader is
    for e in model.embeddings:
        for s in range(e.n_segments):
            model.set_fade(e.id, s, str(rng.choice(["NONE", "IN", "OUT"])))
    for f in model.boundaries[:-1]:
        held = [e.keys[i].strokes for e, i in model.embeddings_starting(f)]
        held = [h for h in held if h.n_strokes]
        want = Strokes.concatenate(held) if held else Strokes.empty()
        out = model.evaluate(f)
        assert out.n_strokes == want.n_strokes
        assert np.abs(out.points - want.points).max(initial=0) <= 1e-9
        assert np.abs(out.point_attrs["radius"] - want.point_attrs["radius"]).max(initial=0) <= 1e-12


@pytest.mark.parametrize("fade", ["IN", "OUT"])
def test_fades_are_linear_cross_fades(fade):
    model, eid = edited_half_case()
    e = model.embedding(eid)
    end = e.keys[-1]
    carried = e.keys[0].strokes.with_points(e.lattice.apply(e.lattice.embed(e.keys[0].strokes.points), end.V))
    model.set_key_strokes(eid, 12, drawings.restroke(carried, seed=2, jitter=0.004, split_prob=0.0))
    model.set_spacing(eid, 0, SpacingChart.linear(0, 12))
    model.set_fade(eid, 0, fade)
    e = model.embedding(eid)
    rf = e.keys[0].strokes.point_attrs["radius"]
    rb = e.keys[1].strokes.point_attrs["radius"]
    nf = len(rf)
    for f in range(0, 12):
        t = f / 12
        r = model.evaluate(f).point_attrs["radius"]
        assert np.allclose(r[:nf], (1 - t) * rf, atol=1e-12)        # thins to zero
        if f:
            assert np.allclose(r[nf:], t * rb, atol=1e-12)          # grows from zero
        else:
            assert len(r) == nf                                      # the key's drawing alone
    # an empty end key: the strokes fade out to nothing
    model.set_key_strokes(eid, 12, Strokes.empty(e.keys[0].strokes))
    r = model.evaluate(9).point_attrs["radius"]
    assert np.allclose(r, 0.25 * rf, atol=1e-12)


def test_a_redrawn_breakdown_is_the_first_edit_of_both_halves():
    model, eid = edited_half_case()
    model.split_interval(6)
    drawn = model.embedding(eid).keys[1].strokes
    redrawn = drawings.restroke(drawn, seed=3, jitter=0.01, split_prob=0.0)
    model.set_key_strokes(eid, 6, redrawn)        # what a live edit of the breakdown drawing feeds
    e = model.embedding(eid)
    assert all(sg.link is None for sg in e.segments)
    out = model.evaluate(6)
    assert out.n_strokes == redrawn.n_strokes and np.abs(out.points - redrawn.points).max() <= 1e-9


def test_stored_links_shares_and_older_forms():
    from transient_embeddings.core.errors import StorageError
    model, eid = edited_half_case()
    old = to_dict(model)
    old["schema"] = 1                              # a file saved before splits were linked
    assert from_dict(old).embedding(eid).segments[0].link is None
    model.split_interval(6)
    d = to_dict(model)
    assert d["schema"] == SCHEMA and len(d["embeddings"][0]["parents"]) == 1
    assert [s["link"]["parent"] for s in d["embeddings"][0]["segments"]] == [0, 0]
    assert all("share" in s for s in d["embeddings"][0]["segments"])
    d["embeddings"][0]["segments"][1]["link"]["parent"] = 3
    with pytest.raises(StorageError, match=r"segments\[1\]\.link\.parent"):
        from_dict(d)
    d = to_dict(model)
    d["embeddings"][0]["segments"][0]["share"] = -1.0
    with pytest.raises(StorageError, match="share"):
        from_dict(d)


# -- breakdown <-> key (issue 21 §1) ----------------------------------------------------

@pytest.mark.parametrize("seed", range(12))
def test_breakdown_to_key_is_split_with_end_keys_and_back(seed):
    """A breakdown made a key is what split with end keys makes (stored alike, every
    frame the same); made a breakdown again, it is the breakdown split again."""
    model, rng = random_model(seed)
    before = model.copy()
    f = inner_frame(model, rng)
    with_breakdown = model.copy().split_interval(f)
    with_end_keys = model.copy().split_interval(f, make_end_keys=True)
    converted = with_breakdown.copy().breakdown_to_key(f)
    assert to_dict(converted) == to_dict(with_end_keys)
    assert_same_frames(before, converted, frames_of(before), "breakdown made a key")
    back = converted.copy().key_to_breakdown(f)
    assert same_but_ids(back, with_breakdown)
    assert_same_frames(before, back, frames_of(before), "key made a breakdown again")
    loaded = from_dict(to_dict(converted)).key_to_breakdown(f)        # saved and reloaded
    assert same_but_ids(loaded, with_breakdown)


def same_but_ids(a, b):
    """The same embeddings (ids aside: never reused) with the same keys, and every
    frame the same (later intervals may stay linked to what they showed)."""
    assert_same_frames(a, b, frames_of(a), "merged back")
    keys = [[(k.frame, k.kind) for k in e.keys] for e in a.embeddings]
    return a.boundaries == b.boundaries and keys == [[(k.frame, k.kind) for k in e.keys] for e in b.embeddings]


def test_an_edited_breakdown_becomes_a_key_holding_its_drawing():
    model, eid = edited_half_case()
    model.split_interval(6)
    V = model.embedding(eid).keys[1].V + [0.1, 0.0]
    model.set_key_lattice(eid, 6, V)                  # both halves edited
    before = model.copy()
    model.breakdown_to_key(6)
    assert len(model.embeddings) == 2
    assert_same_frames(before, model, frames_of(before), "an edited breakdown made a key")


def test_key_to_breakdown_is_refused_where_it_is_not_defined():
    model, eid = edited_half_case()
    with pytest.raises(AnimationError, match="no key with end keys"):
        model.key_to_breakdown(0)                     # the first key: nothing ends there
    model.split_interval(6, make_end_keys=True)
    edited = model.copy()
    new = [e for e in edited.embeddings if e.start_frame == 6][0]
    edited.set_spacing(new.id, 0, SpacingChart.from_preset(6, 12, "EASE_IN", 1.0))
    kept = to_dict(edited)
    with pytest.raises(AnimationError, match="edited since they were split"):
        edited.key_to_breakdown(6)
    assert to_dict(edited) == kept                    # nothing changed
    with pytest.raises(AnimationError, match="no breakdown key"):
        model.breakdown_to_key(6)
