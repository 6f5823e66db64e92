# SPDX-License-Identifier: GPL-3.0-or-later
"""What the one proposal left out of the product would bring to bench_interpolate.

NOT the product: a change applied here by monkeypatching so that its
saving is measured in the same side-by-side run as :mod:`bench_interpolate`.
Of the three measured first, W1 (the store encodes numpy arrays, no list
round trip: ``storage.to_dict(lists=False)``) and W2 (the backward carrier
is built on the first frame that shows it: ``Evaluation.evaluate_embedding``)
are now in the product; left:

W3 ``LayerAnimation.lattice_at`` returns the start key's lattice at t = 0
   when no constraint is active, without building the ARAP interpolation
   (factorization, key angles).

W3 does not remove work: it moves it to the first inbetween frame shown
(one frame update of several ms instead of < 1 ms, once per edit), so this
script also prints the bake, which then pays it.  And it changes the output
at t = 0 by rounding (on the Table 1 lattice the ARAP solve at t = 0 is V0
only to ~1e-13): the outputs are checked equal to the unpatched ones within
1e-9 at every frame, not bit for bit — one reason it is not in the product.

Run: ``.venv/py3.13-bpy5.3.0/bin/python bench/whatif_interpolate.py [W3]``.
"""

import sys

import numpy as np

import bench_interpolate as B
from transient_embeddings.core import animation
from transient_embeddings.grease_pencil import store


_lattice_at = animation.LayerAnimation.lattice_at


def lattice_at(self, e, s, frame=None, t=None):                       # W3
    if t is None:
        t = float(e.segments[s].spacing(frame))
    if t == 0.0 and not any(c.active[s] for c in e.constraints):
        return e.keys[s].V, t
    return _lattice_at(self, e, s, frame, t)


def _same(x, y):
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    if isinstance(x, list):
        return isinstance(y, list) and len(x) == len(y) and all(_same(u, v) for u, v in zip(x, y))
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return np.asarray(x).dtype == np.asarray(y).dtype and np.array_equal(x, y)
    return x == y


def patch(which=("W3",)):
    a, b = B.keys()
    model = animation.LayerAnimation.from_key_drawings({B.KEY_A: a, B.KEY_B: b}, 21, B.D.TABLE1_CELL)
    eid = model.embeddings_starting(B.KEY_A)[0][0].id
    model.register(eid, B.KEY_A, b)
    store._FORMS.clear()
    before = store.model_form(model)
    frames = [model.copy().evaluate(f) for f in range(B.KEY_A, B.KEY_B + 1)]
    if "W3" in which:
        animation.LayerAnimation.lattice_at = lattice_at
    store._FORMS.clear()
    assert _same(store.model_form(model), before), "the stored form changed"
    for f, want in zip(range(B.KEY_A, B.KEY_B + 1), frames):
        got = model.copy().evaluate(f)
        assert got.equals(want) or (np.array_equal(got.offsets, want.offsets)
                                    and np.allclose(got.points, want.points, atol=1e-9)), f"frame {f} differs"
    store._FORMS.clear()


if __name__ == "__main__":
    chosen = [w for w in ("W3",) if w in sys.argv[1:]] or ["W3"]
    patch(chosen)
    print(f"WHAT-IF ({' + '.join(chosen)} applied by monkeypatching; outputs checked equal within 1e-9):")
    B.main()
