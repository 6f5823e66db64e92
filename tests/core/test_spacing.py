# SPDX-License-Identifier: GPL-3.0-or-later
"""Spacing charts (§5.1): monotone, through the ticks, exact retime, split/merge."""

import json

import numpy as np
import pytest

from transient_embeddings.core.errors import SpacingError
from transient_embeddings.core.spacing import (CLAMP_EPS, MAX_EASE_STRENGTH, PRESETS,
                                               SPACING_PRESETS, SpacingChart, merge)


def random_ticks(rng, n):
    """Strictly increasing ticks 0..1 with gaps spread over three decades."""
    gaps = 10.0 ** rng.uniform(-3, 0, n)
    y = np.concatenate([[0.0], np.cumsum(gaps)])
    y /= y[-1]
    y[-1] = 1.0
    return y


def random_charts(seed=0, count=150):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(1, 60))
        f0 = int(rng.integers(-50, 200))
        yield SpacingChart.from_ticks(f0, f0 + n, random_ticks(rng, n)), rng


def dense(chart, per_frame=40):
    return np.linspace(chart.f0, chart.f1, (chart.f1 - chart.f0) * per_frame + 1)


# -- basic shape ----------------------------------------------------------------
def test_linear_default():
    c = SpacingChart(3, 11)
    assert c.is_linear and c == SpacingChart.linear(3, 11)
    assert np.array_equal(c.ticks, np.arange(9) / 8)
    f = np.linspace(3, 11, 97)
    assert np.array_equal(c(f), (f - 3) / 8)


def test_monotone_on_random_tick_sets_and_through_ticks():
    for chart, _ in random_charts():
        s = chart(dense(chart))
        assert np.all(np.diff(s) > 0), chart
        assert s[0] == 0.0 and s[-1] == 1.0
        assert np.all((s >= 0) & (s <= 1))


def test_ticks_reproduced_exactly():
    rng = np.random.default_rng(1)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        y = random_ticks(rng, n)
        c = SpacingChart.from_ticks(10, 10 + n, y)
        assert np.array_equal(c.ticks, y)
        assert all(c(10 + k) == y[k] for k in range(n + 1))


def test_scalar_and_array_paths_agree_bitwise():
    for chart, _ in random_charts(seed=2, count=20):
        f = dense(chart, 7)
        assert np.array_equal(chart(f), np.array([chart(float(x)) for x in f]))


def test_outside_range_clamps_and_nan_propagates():
    c = SpacingChart.from_preset(5, 12, "EASE_IN_OUT")
    assert c(-100) == 0.0 and c(4.5) == 0.0 and c(12.5) == 1.0 and c(1e9) == 1.0
    assert np.array_equal(c(np.array([0.0, 20.0])), [0.0, 1.0])
    assert np.isnan(c(float("nan"))) and np.isnan(c(np.array([np.nan])))[0]


# -- retiming -------------------------------------------------------------------------
def test_retime_there_and_back_reproduces_ticks_exactly():
    rng = np.random.default_rng(3)
    for chart, _ in random_charts(seed=3, count=60):
        n = chart.f1 - chart.f0
        g0 = int(rng.integers(-20, 20))
        g1 = g0 + int(rng.integers(1, 3 * n + 5))
        back = chart.retimed(g0, g1).retimed(chart.f0, chart.f1)
        assert np.array_equal(back.ticks, chart.ticks)
        assert back == chart


def test_retime_stretch_gives_same_t_at_same_relative_time():
    c = SpacingChart.from_ticks(0, 6, [0, 0.05, 0.2, 0.5, 0.7, 0.95, 1])
    r = c.retimed(100, 124)
    rel = np.linspace(0, 1, 241)
    assert np.allclose(r(100 + 24 * rel), c(6 * rel), atol=1e-15, rtol=0)
    # ticks at the new integer frames are S at the same relative times
    assert np.allclose(r.ticks, c(np.arange(25) / 4), atol=1e-15, rtol=0)
    assert np.all(np.diff(r.ticks) > 0)


# -- tick editing -------------------------------------------------------------------------
def test_set_tick_replaces_one_tick_and_keeps_the_others():
    c = SpacingChart.from_preset(0, 8, "EASE_OUT")
    t = c.ticks
    new = c.set_tick(3, 0.5)
    expected = t.copy()
    expected[3] = 0.5
    assert np.array_equal(new.ticks, expected)
    assert np.array_equal(c.ticks, t)  # immutable: the old chart is unchanged
    assert np.all(np.diff(new(dense(new))) > 0)


def test_set_tick_rejects_values_outside_neighbours():
    c = SpacingChart(0, 4)
    for bad in (0.25, 0.75, 0.1, 0.9, float("nan"), float("inf")):
        with pytest.raises(SpacingError):
            c.set_tick(2, bad)
    with pytest.raises(SpacingError, match=r"between S\(1\) = 0.25 and S\(3\) = 0.75"):
        c.set_tick(2, 0.8)
    for frame in (0, 4, -1, 7):
        with pytest.raises(SpacingError, match="strictly"):
            c.set_tick(frame, 0.5)
    with pytest.raises(SpacingError):
        c.set_tick(2.5, 0.5)


def test_set_tick_clamp_rule():
    c = SpacingChart(0, 4)  # ticks 0, .25, .5, .75, 1
    gap = 0.5
    lo, hi = 0.25 + CLAMP_EPS * gap, 0.75 - CLAMP_EPS * gap
    assert c.set_tick(2, 0.9, clamp=True).ticks[2] == hi
    assert c.set_tick(2, -3.0, clamp=True).ticks[2] == lo
    assert c.set_tick(2, 0.25, clamp=True).ticks[2] == lo
    assert c.set_tick(2, 0.6, clamp=True).ticks[2] == 0.6


def test_with_ticks_validation():
    c = SpacingChart(0, 3)
    for bad in ([0, 0.5, 1], [0, 0.5, 0.4, 1], [0, 0.5, 0.5, 1], [0.1, 0.2, 0.3, 1],
                [0, 0.2, 0.3, 0.99], [0, np.nan, 0.5, 1], [0, 0.2, np.inf, 1]):
        with pytest.raises(SpacingError):
            c.with_ticks(bad)


# -- presets ---------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 8, 24])
def test_ease_shapes(n):
    ein = SpacingChart.from_preset(0, n, "EASE_IN").ticks
    eout = SpacingChart.from_preset(0, n, "EASE_OUT").ticks
    both = SpacingChart.from_preset(0, n, "EASE_IN_OUT").ticks
    d_in, d_out, d_both = np.diff(ein), np.diff(eout), np.diff(both)
    assert d_in[0] < d_in[-1]       # bunched at the start key, accelerating
    assert d_out[0] > d_out[-1]     # bunched at the end key
    if n > 2:
        assert d_both[0] < d_both[len(d_both) // 2] > d_both[-1]
    assert np.allclose(both + both[::-1], 1.0, atol=1e-15, rtol=0)
    assert np.allclose(ein + eout[::-1], 1.0, atol=1e-15, rtol=0)
    x = np.arange(n + 1) / n
    assert np.allclose(ein, x ** 2, atol=1e-15, rtol=0)  # strength 1: classic quadratic


def test_halves_exact():
    n = 8
    end = SpacingChart.from_preset(0, n, "HALVES_END").ticks
    expected = np.array([0, 1 / 2, 3 / 4, 7 / 8, 15 / 16, 31 / 32, 63 / 64, 127 / 128, 1])
    assert np.array_equal(end, expected)
    start = SpacingChart.from_preset(0, n, "HALVES_START").ticks
    assert np.array_equal(start, 1.0 - expected[::-1])
    for c in (SpacingChart.from_preset(3, 3 + n, p) for p in ("HALVES_END", "HALVES_START")):
        assert np.all(np.diff(c(dense(c))) > 0)
    with pytest.raises(SpacingError, match="at most"):
        SpacingChart.from_preset(0, 200, "HALVES_END")


@pytest.mark.parametrize("preset", PRESETS)
def test_strength_zero_is_linear(preset):
    c = SpacingChart.from_preset(2, 15, preset, strength=0.0)
    assert c.is_linear
    assert np.array_equal(c.ticks, np.arange(14) / 13)


@pytest.mark.parametrize("preset", ["EASE_IN", "EASE_OUT", "EASE_IN_OUT"])
def test_strength_grows_the_effect_and_stays_monotone(preset):
    firsts = []
    for strength in (0.5, 1.0, 2.0, 3.0, MAX_EASE_STRENGTH):
        for n in (1, 3, 17, 120, 400):
            c = SpacingChart.from_preset(0, n, preset, strength)
            s = c(dense(c, 20))
            assert np.all(np.diff(s) > 0), (strength, n)
        firsts.append(np.diff(SpacingChart.from_preset(0, 17, preset, strength).ticks))
    # stronger: more contrast between the slowest and the fastest spacing
    ratios = [d.max() / d.min() for d in firsts]
    assert all(a < b for a, b in zip(ratios, ratios[1:]))


@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_of_the_table_is_a_chart(preset):
    """One table entry is a preset: its ticks run 0 -> 1, strictly increasing, at
    every strength the interface offers; its label and key are its own."""
    entry = SPACING_PRESETS[preset]
    for strength in (0.5, 1.0, 2.0):
        for n in (1, 2, 12, 40):
            c = SpacingChart.from_preset(5, 5 + n, preset, strength)
            assert c.ticks[0] == 0.0 and c.ticks[-1] == 1.0
            assert np.all(np.diff(c.ticks) > 0) and np.all(np.diff(c(dense(c, 10))) > 0)
    others = [p for name, p in SPACING_PRESETS.items() if name != preset]
    assert entry.label and entry.key
    assert entry.label not in {p.label for p in others} and entry.key not in {p.key for p in others}


def test_edited_chart_is_the_preset_then_the_ticks():
    ch = SpacingChart.from_preset(1, 13, "EASE_IN_OUT")
    assert ch.edited() is ch
    assert ch.edited("LINEAR") == SpacingChart.linear(1, 13)
    assert ch.edited("HALVES_END") == SpacingChart.from_preset(1, 13, "HALVES_END")
    got = ch.edited("EASE_OUT", 2.0, [(4, 0.6), (5, 0.7), (4, 0.65)])
    want = SpacingChart.from_preset(1, 13, "EASE_OUT", 2.0).set_tick(4, 0.65).set_tick(5, 0.7)
    assert got == want and got(4) == 0.65
    with pytest.raises(SpacingError, match="strictly between the keys"):
        ch.edited("NONE", 1.0, [(13, 0.5)])
    with pytest.raises(SpacingError, match="increase strictly"):
        ch.edited("NONE", 1.0, [(4, 0.9)])


def test_preset_validation():
    with pytest.raises(SpacingError, match="unknown"):
        SpacingChart.from_preset(0, 5, "BOUNCE")
    for bad in (-0.1, float("nan"), MAX_EASE_STRENGTH * 2, "strong"):
        with pytest.raises(SpacingError):
            SpacingChart.from_preset(0, 5, "EASE_IN", bad)
    with pytest.raises(SpacingError, match="lower the strength"):
        SpacingChart.from_preset(0, 5000, "EASE_OUT", MAX_EASE_STRENGTH)


def test_halves_strength_blends_from_linear():
    half = SpacingChart.from_preset(0, 6, "HALVES_END", 0.5).ticks
    lin = np.arange(7) / 6
    full = SpacingChart.from_preset(0, 6, "HALVES_END", 1.0).ticks
    assert np.allclose(half, 0.5 * lin + 0.5 * full, atol=1e-15, rtol=0)
    assert np.array_equal(SpacingChart.from_preset(0, 6, "HALVES_END", 3.0).ticks, full)


# -- split / merge ---------------------------------------------------------------------------------
def check_split(chart, frame):
    left, right = chart.split(frame)
    sf = chart(frame)
    assert (left.f0, left.f1, right.f0, right.f1) == (chart.f0, frame, frame, chart.f1)
    fl = np.linspace(chart.f0, frame, 401)
    fr = np.linspace(frame, chart.f1, 401)
    assert np.max(np.abs(left(fl) * sf - chart(fl))) <= 1e-12
    assert np.max(np.abs(sf + (1 - sf) * right(fr) - chart(fr))) <= 1e-12
    assert left(chart.f0) == 0 and left(frame) == 1 and right(frame) == 0 and right(chart.f1) == 1
    return left, right, sf


def test_split_is_exact_restriction():
    for chart, rng in random_charts(seed=4, count=60):
        n = chart.f1 - chart.f0
        if n < 2:
            continue
        frame = chart.f0 + int(rng.integers(1, n))
        check_split(chart, frame)
        # after a retime the split point falls between knots
        r = chart.retimed(chart.f0, chart.f0 + 3 * n + 1)
        check_split(r, r.f0 + int(rng.integers(1, 3 * n + 1)))


def test_split_rejects_frames_outside():
    c = SpacingChart(0, 10)
    for bad in (0, 10, -2, 12, 3.5):
        with pytest.raises(SpacingError):
            c.split(bad)


def test_merge_of_split_reproduces_chart():
    for chart, rng in random_charts(seed=5, count=60):
        for chart2 in (chart, chart.retimed(chart.f0, chart.f0 + 2 * (chart.f1 - chart.f0) + 1)):
            n = chart2.f1 - chart2.f0
            if n < 2:
                continue
            frame = chart2.f0 + int(rng.integers(1, n))
            left, right = chart2.split(frame)
            m = merge(left, right, at=chart2(frame))
            assert (m.f0, m.f1) == (chart2.f0, chart2.f1)
            f = dense(chart2, 25)
            assert np.max(np.abs(m(f) - chart2(f))) <= 1e-12
            assert len(m.knots) == len(chart2.knots)
            assert np.max(np.abs(m.knots - chart2.knots)) <= 1e-12
            assert np.max(np.abs(m.ticks - chart2.ticks)) <= 1e-12
            assert SpacingChart.merge(left, right, at=chart2(frame)) == m


def test_merge_default_and_kink():
    a = SpacingChart(0, 4)
    b = SpacingChart(4, 12)
    m = merge(a, b)
    assert m.is_linear and (m.f0, m.f1) == (0, 12)
    # independently edited halves meet with a kink, still strictly monotone
    ein = SpacingChart.from_preset(0, 5, "EASE_IN", 2.0)
    eout = SpacingChart.from_preset(5, 9, "EASE_OUT", 2.0)
    k = merge(ein, eout, at=0.3)
    assert k(5) == pytest.approx(0.3, abs=1e-15)
    f = dense(k, 100)
    assert np.all(np.diff(k(f)) > 0)
    assert np.max(np.abs(k(np.linspace(0, 5, 51)) - 0.3 * ein(np.linspace(0, 5, 51)))) <= 1e-15
    fr = np.linspace(5, 9, 41)
    assert np.max(np.abs(k(fr) - (0.3 + 0.7 * eout(fr)))) <= 1e-15
    j = int(np.argmin(np.abs(k.knots - 5 / 9)))
    assert k.slopes[j - 1, 1] != k.slopes[j, 0]  # the kink is kept, not smoothed
    assert SpacingChart.from_dict(json.loads(json.dumps(k.to_dict()))) == k


def test_merge_validation():
    with pytest.raises(SpacingError, match="abut"):
        merge(SpacingChart(0, 4), SpacingChart(5, 9))
    for at in (0.0, 1.0, -0.5, float("nan")):
        with pytest.raises(SpacingError):
            merge(SpacingChart(0, 4), SpacingChart(4, 9), at=at)


# -- storage, equality, validation -------------------------------------------------------------------
def test_dict_round_trip_exact():
    for chart, _ in random_charts(seed=6, count=20):
        for c in (chart, chart.retimed(chart.f0 - 3, chart.f1 + 7)):
            d = json.loads(json.dumps(c.to_dict()))
            back = SpacingChart.from_dict(d)
            assert back == c and hash(back) == hash(c)
            assert np.array_equal(back.ticks, c.ticks)


def test_from_dict_rejects_bad_data():
    good = SpacingChart.from_preset(0, 4, "EASE_IN").to_dict()
    bad = [None, [], {}, dict(good, f0=4), dict(good, f1=2.5), dict(good, knots=good["knots"][:-1]),
           dict(good, values=[0, 0.5, 0.4, 0.8, 1]), dict(good, values=[0, 0.1, 0.2, 0.3, 0.9]),
           dict(good, slopes=[[1, 1]] * 3), dict(good, slopes=[[-1, 1]] + good["slopes"][1:]),
           dict(good, slopes=[[50.0, 50.0]] * 4), dict(good, knots=["a"] * 5),
           {k: v for k, v in good.items() if k != "slopes"}]
    for d in bad:
        with pytest.raises(SpacingError):
            SpacingChart.from_dict(d)


def test_constructor_rejects_non_monotone_interval():
    # alpha = beta = 4 is outside the Fritsch-Carlson region: the cubic overshoots
    with pytest.raises(SpacingError, match="monotone"):
        SpacingChart(0, 1, [0, 1], [0, 1], [[4, 4]])
    # the square [0, 3]^2 is inside it
    SpacingChart(0, 1, [0, 1], [0, 1], [[3, 3]])
    with pytest.raises(SpacingError):
        SpacingChart(5, 5)
    with pytest.raises(SpacingError):
        SpacingChart(0, 1.5)


def test_immutable_and_equality():
    c = SpacingChart.from_preset(0, 6, "EASE_IN")
    for a in (c.knots, c.values, c.slopes):
        with pytest.raises(ValueError):
            a[0] = 0.5
    assert c == SpacingChart.from_preset(0, 6, "EASE_IN")
    assert c != SpacingChart.from_preset(0, 6, "EASE_OUT")
    assert c != c.retimed(0, 7)
    assert len({c, SpacingChart.from_preset(0, 6, "EASE_IN")}) == 1
