# SPDX-License-Identifier: GPL-3.0-or-later
"""Bilinear maps: weights, matrix and inverse (paper §4, Appendix A, [Qui10]).

Tolerances: preimages reproduce their points to 1e-12 (quads of size ~2).
"""

import numpy as np

from transient_embeddings.core.bilinear import bilinear_weights, inverse_bilinear, quad_coeffs


def test_bilinear_weights():
    w = bilinear_weights([[0, 0], [1, 0], [1, 1], [0, 1], [0.25, 0.5], [3.0, -2.0]])
    np.testing.assert_allclose(w[:4], np.eye(4))
    np.testing.assert_allclose(w[4], [0.375, 0.125, 0.125, 0.375])
    np.testing.assert_allclose(w.sum(axis=1), 1.0)


def test_inverse_bilinear_closed_form_cases():
    quads = np.array([
        [[0, 0], [2, 0], [2, 2], [0, 2]],                 # square
        [[0, 0], [2, 0], [3, 1], [1, 1]],                 # parallelogram (linear case)
        [[0, 0], [4, 0], [1, 1], [0, 4]],                 # non-convex (dart)
        [[0, 0], [1, 0], [1, 1e-7], [0, 1e-7]],           # nearly degenerate
        [[0, 0], [3, 1], [2, 4], [-1, 2]],                # general convex
    ], dtype=float)
    uv = np.array([[0.25, 0.5], [0.3, 0.9], [0.8, 0.1], [0.6, 0.4], [0.1, 0.7]])
    p = np.einsum("nk,nkd->nd", bilinear_weights(uv), quads)
    got, inside = inverse_bilinear(p, quads)
    assert inside.all()
    back = np.einsum("nk,nkd->nd", bilinear_weights(got), quads)
    assert np.abs(back - p).max() < 1e-12
    np.testing.assert_allclose(got[[0, 1, 4]], uv[[0, 1, 4]], atol=1e-12)
    # a point outside gets extrapolated coordinates that still reproduce it
    got, inside = inverse_bilinear([[3.0, 1.0]], quads[:1])
    assert not inside[0]
    np.testing.assert_allclose(got, [[1.5, 0.5]])


def test_quad_coefficients_flag_one_to_one_maps():
    quads = np.array([
        [[0, 0], [2, 0], [2, 2], [0, 2]],                 # square
        [[0, 0], [0, 2], [2, 2], [2, 0]],                 # clockwise square: still one-to-one
        [[0, 0], [4, 0], [1, 1], [0, 4]],                 # non-convex (dart)
        [[0, 0], [2, 0], [0, 2], [2, 2]],                 # bow tie
    ], dtype=float)
    co = quad_coeffs(quads)
    assert co[:, 11].tolist() == [1.0, 1.0, 0.0, 0.0]
    # a dart holds points with two preimages in the square (here (0.9, 0.665)
    # and (0.668, 0.433)): the far root of the quadratic is kept on a tie
    p = bilinear_weights([[0.9, 0.665]]) @ quads[2]
    uv, inside = inverse_bilinear(p, quads[2:3])
    assert inside[0]
    np.testing.assert_allclose(uv, [[0.9, 0.665]], atol=1e-12)
