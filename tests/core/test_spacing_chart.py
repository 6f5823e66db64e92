# SPDX-License-Identifier: GPL-3.0-or-later
"""The spacing chart's layout beside an embedding (spacing_chart.py, §5.1, Fig. 11):
geometry, hit-testing, the inverse map, and the edit the modal tool installs."""

import numpy as np
import pytest

from transient_embeddings import spacing_chart as sc
from transient_embeddings.core.errors import SpacingError
from transient_embeddings.core.spacing import CLAMP_EPS, SpacingChart

BBOX = (np.array([1.0, -0.5]), np.array([3.0, 1.5]))      # a 2 x 2 box


def ease(f0=1, f1=13):
    return SpacingChart.from_preset(f0, f1, "EASE_IN_OUT")


def test_the_chart_stands_left_of_the_box_start_key_at_the_top():
    lay = sc.chart_layout(BBOX)
    assert lay.x == pytest.approx(1.0 - sc.GAP * 2.0) and lay.x < BBOX[0][0]
    assert lay.y_top == pytest.approx(1.5) and lay.length == pytest.approx(2.0)
    ch = ease()
    g = sc.chart_geometry(ch.ticks, ch.frames, BBOX, current_frame=4)
    # one bar from key to key, t = 0 at the top, t = 1 at the bottom
    assert np.allclose(g["bar"], [[lay.x, 1.5], [lay.x, -0.5]])
    # one tick per inner frame at height S(f), key ticks twice as long
    assert g["ticks"].shape == (2 * 11, 2) and g["keys"].shape == (4, 2)
    assert np.array_equal(g["ticks"][0::2, 1], lay.y_top - ch.ticks[1:-1] * lay.length)
    assert np.allclose(g["ticks"][1::2, 0] - g["ticks"][0::2, 0], 2 * lay.half)
    assert np.allclose(g["keys"][1::2, 0] - g["keys"][0::2, 0], 4 * lay.half)
    assert np.array_equal(g["tick_points"][:, 1], g["ticks"][0::2, 1])
    assert g["key_points"].shape == (2, 2) and np.array_equal(g["frames"], np.arange(1, 14))
    # the current frame's tick and point are highlighted; none off the chart
    assert g["current"].shape == (2, 2) and g["current"][0, 1] == pytest.approx(1.5 - 2.0 * ch(4))
    assert g["current_point"].shape == (1, 2) and g["active"].shape == (0, 2)
    off = sc.chart_geometry(ch.ticks, ch.frames, BBOX, current_frame=40, active_frame=5)
    assert off["current"].shape == (0, 2) and off["current_point"].shape == (0, 2)
    assert off["active"].shape == (2, 2)


def test_a_flat_or_empty_box_still_gets_a_chart():
    flat = (np.array([0.0, 0.0]), np.array([4.0, 0.0]))
    lay = sc.chart_layout(flat)
    assert lay.length == pytest.approx(sc.MIN_HEIGHT * 4.0)
    point = sc.chart_layout((np.zeros(2), np.zeros(2)))
    assert point.length > 0 and np.isfinite(point.x)
    with pytest.raises(SpacingError, match="as many values as frames"):
        sc.chart_geometry([0.0, 1.0], [1, 2, 3], BBOX)


def test_pick_tick_finds_the_nearest_inner_tick_within_the_radius():
    ch = ease()
    g = sc.chart_geometry(ch.ticks, ch.frames, BBOX)
    lay = sc.chart_layout(BBOX)
    for i, f in enumerate(range(2, 13)):
        assert sc.pick_tick(ch.ticks, ch.frames, BBOX, g["tick_points"][i]) == f
        # anywhere along the tick, and a little beside it
        assert sc.pick_tick(ch.ticks, ch.frames, BBOX, g["tick_points"][i] + (0.9 * lay.half, 0.0)) == f
    # the key ticks never move; far away or NaN picks nothing
    assert sc.pick_tick(ch.ticks, ch.frames, BBOX, g["key_points"][0] + (0, 0.2)) is None
    assert sc.pick_tick(ch.ticks, ch.frames, BBOX, (lay.x + 1.0, 0.5)) is None
    assert sc.pick_tick(ch.ticks, ch.frames, BBOX, (np.nan, 0.5)) is None
    assert sc.pick_tick([0.0, 1.0], [1, 2], BBOX, (lay.x, 0.5)) is None
    # the radius
    p = g["tick_points"][5] + (lay.half + 0.02, 0.0)
    assert sc.pick_tick(ch.ticks, ch.frames, BBOX, p, radius=0.01) is None
    assert sc.pick_tick(ch.ticks, ch.frames, BBOX, p, radius=0.03) == 7


def test_value_at_inverts_the_tick_heights_and_clamps():
    t = np.linspace(0.0, 1.0, 17)
    y = sc.tick_y(BBOX, t)
    assert np.allclose([sc.value_at(BBOX, v) for v in y], t, atol=1e-15)
    assert sc.value_at(BBOX, 10.0) == 0.0 and sc.value_at(BBOX, -10.0) == 1.0
    assert sc.tick_y(BBOX, 0.0) == pytest.approx(1.5)


def test_clamped_value_follows_set_ticks_rule_in_float32():
    ch = ease()
    lo, hi = ch(4), ch(6)
    gap = hi - lo
    for want, asked in ((lo + CLAMP_EPS * gap, -3.0), (hi - CLAMP_EPS * gap, 0.99), (0.5 * (lo + hi), 0.5 * (lo + hi))):
        v = sc.clamped_value(ch, 5, asked)
        assert v == float(np.float32(v)) and lo < v < hi
        assert v == pytest.approx(want, abs=1e-7)
        assert ch.set_tick(5, v)(5) == v                       # a tick is reproduced exactly
    with pytest.raises(SpacingError, match="strictly between the keys"):
        sc.clamped_value(ch, 1, 0.1)


def test_draw_lists_map_every_role_to_world_points():
    ch = ease()
    g = sc.chart_geometry(ch.ticks, ch.frames, BBOX, current_frame=3, active_frame=3)
    lines, points = sc.draw_lists(g, lambda p: np.c_[p[:, 0], np.zeros(len(p)), p[:, 1]], (1.0, 0.0, 0.0))
    assert [len(pts) for _, pts, _ in lines] == [2, 22, 4, 2, 2]
    assert all(pts.dtype == np.float32 and pts.shape[1] == 3 for _, pts, _ in lines + points)
    assert lines[0][0] == (1.0, 0.0, 0.0, 1.0) and lines[3][0][:3] == sc.CURRENT_RGB
    assert np.allclose(lines[1][1][:, [0, 2]], g["ticks"]) and len(points) == 2
