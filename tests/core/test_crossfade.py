# SPDX-License-Identifier: GPL-3.0-or-later
"""Cross-fading weights (§6 "Cross-fading", SPEC F8)."""

import numpy as np
import pytest

from transient_embeddings.core.crossfade import FADES, crossfade_weights
from transient_embeddings.core.errors import TransientError

T = np.linspace(0, 1, 10001)


def test_key_invariants():
    wf, wb = crossfade_weights([0.0, 0.5, 1.0])
    assert np.array_equal(wf, [1, 1, 0])   # t = 0: only forward strokes
    assert np.array_equal(wb, [0, 1, 1])   # t = 1: only backward strokes


def test_one_set_at_full_thickness_everywhere():
    wf, wb = crossfade_weights(T)
    assert np.all(np.maximum(wf, wb) == 1.0)
    assert np.all((wf >= 0) & (wf <= 1) & (wb >= 0) & (wb <= 1))
    assert np.all(np.diff(wf) <= 0) and np.all(np.diff(wb) >= 0)


def test_formula_and_symmetry():
    wf, wb = crossfade_weights(T)
    expected = np.where(T <= 0.5, 1.0, (1 - (2 * T - 1) ** 2) ** 2)
    assert np.allclose(wf, expected, atol=1e-15, rtol=0)
    assert np.allclose(wb, crossfade_weights(1 - T)[0], atol=1e-15, rtol=0)
    w, _ = crossfade_weights(0.75)
    assert float(w) == pytest.approx(0.5625, abs=1e-15)
    # C1 where the fade leaves 1: the slope just after t = 1/2 is ~0
    e = 1e-6
    assert (1.0 - crossfade_weights(0.5 + e)[0]) / e < 1e-5


def test_no_backward_strokes_means_no_crossfade():
    wf, wb = crossfade_weights(T, has_backward=False)
    assert np.all(wf == 1.0) and np.all(wb == 0.0)


def test_fade_tags_are_linear_cross_fades_that_show_the_key_at_the_key():
    for has_backward in (True, False):
        for fade in ("OUT", "IN"):      # mirrors of each other: the linear cross-fade is its own mirror
            wf, wb = crossfade_weights(T, fade, has_backward)
            assert np.array_equal(wf, 1 - T) and np.array_equal(wb, T)
            # time reversed, forward and backward swapped: the same weights
            rf, rb = crossfade_weights(1 - T, fade, has_backward)
            assert np.allclose(rb, wf, atol=1e-15) and np.allclose(rf, wb, atol=1e-15)
    for fade in FADES:                  # whatever the tag: the start key's drawing alone at t = 0
        wf, wb = crossfade_weights([0.0, 1.0], fade)
        assert np.array_equal(wf, [1, 0]) and np.array_equal(wb, [0, 1])


def test_broadcasting_clamping_and_validation():
    t = np.linspace(-0.5, 1.5, 12).reshape(3, 4)
    for fade in FADES:
        wf, wb = crossfade_weights(t, fade)
        assert wf.shape == wb.shape == (3, 4)
        assert np.all((wf >= 0) & (wf <= 1) & (wb >= 0) & (wb <= 1))
    wf, wb = crossfade_weights(np.array([-1.0, 2.0]))
    assert np.array_equal(wf, [1, 0]) and np.array_equal(wb, [0, 1])
    assert np.shape(crossfade_weights(0.3)[0]) == ()
    with pytest.raises(TransientError, match="fade"):
        crossfade_weights(0.5, "SIDEWAYS")
