# SPDX-License-Identifier: GPL-3.0-or-later
"""The per-frame evaluation's fast paths give exactly what they replace (issue 27).

Each test compares a fast path of :mod:`transient_embeddings.core.evaluation`
or :mod:`~transient_embeddings.core.embedding` with the plain computation it
stands for, bit for bit.
"""

import numpy as np
import pytest
from scipy import sparse

from transient_embeddings.core import evaluation
from transient_embeddings.core.crossfade import crossfade_weights


def _times(rng):
    return np.concatenate([rng.random(20000), np.linspace(0.0, 1.0, 20001),
                           [-1.0, -0.0, 0.0, 0.5, np.nextafter(0.5, 1.0), 1.0, 2.0, np.nan]])


@pytest.mark.parametrize("fade", ["NONE", "IN", "OUT"])
@pytest.mark.parametrize("has_backward", [True, False])
def test_crossfade_of_one_float_is_crossfade_weights(fade, has_backward):
    for t in _times(np.random.default_rng(1)):
        got = evaluation._crossfade(float(t), fade, has_backward)
        want = tuple(float(w) for w in crossfade_weights(float(t), fade, has_backward))
        assert all(type(g) is float for g in got)
        np.testing.assert_array_equal(np.array(got).view(np.int64), np.array(want).view(np.int64))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("index_dtype", [np.int32, np.int64])
def test_carry_is_the_column_by_column_product(seed, index_dtype):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 3000)), int(rng.integers(4, 900))
    B = sparse.random(n, k, density=min(1.0, 4.0 / k), format="csr", random_state=seed)
    B.indices, B.indptr = B.indices.astype(index_dtype), B.indptr.astype(index_dtype)
    V = rng.normal(size=(k, 2)) * 10
    want = np.empty((n, 2))
    want[:, 0] = B @ np.ascontiguousarray(V[:, 0])
    want[:, 1] = B @ np.ascontiguousarray(V[:, 1])
    got = evaluation._carry(B, V)
    assert got.flags.c_contiguous and got.shape == (n, 2) and got.dtype == np.float64
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    np.testing.assert_array_equal(evaluation._carry(B, np.asfortranarray(V)), want)


def test_carry_without_the_kernel_is_the_same(monkeypatch):
    rng = np.random.default_rng(5)
    B = sparse.random(500, 60, density=0.07, format="csr", random_state=5)
    V = rng.normal(size=(60, 2))
    fast = evaluation._carry(B, V)
    monkeypatch.setattr(evaluation, "_matvec", None)
    np.testing.assert_array_equal(evaluation._carry(B, V), fast)
    np.testing.assert_array_equal(evaluation._carry(B.tocsc(), V), fast)


def test_the_kernel_is_used_only_when_it_computes_the_public_product(monkeypatch):
    # scipy's private kernel is checked once at import: this scipy has it ...
    assert evaluation._checked_kernel() is not None
    # ... and a scipy whose kernel takes other arguments (or has none) falls back
    import scipy.sparse._sparsetools as tools

    def other_signature(*args):
        raise TypeError("csr_matvec() takes 8 arguments")
    monkeypatch.setattr(tools, "csr_matvec", other_signature)
    assert evaluation._checked_kernel() is None
    monkeypatch.setattr(tools, "csr_matvec", lambda *args: None)   # runs, computes nothing
    assert evaluation._checked_kernel() is None
