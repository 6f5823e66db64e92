# SPDX-License-Identifier: GPL-3.0-or-later
"""What three changes outside the registration code would bring to bench_interpolate.

NOT the product: the changes proposed for files another engineer is
rewriting (``core/storage.py`` with ``grease_pencil/store.py``, and
``core/animation.py``), applied here by monkeypatching so that their saving
is measured in the same side-by-side run as :mod:`bench_interpolate`:

W1 ``storage.strokes_to_dict`` / ``storage._array`` keep numpy arrays
   instead of ``tolist()``: ``store.encode`` turns arrays into ID-property
   arrays directly (``_numeric_property``), without the list round trip
   (``tolist`` then ``array('d', list)``).  Checked here: the stored form
   is identical.
W2 ``LayerAnimation.evaluate_embedding`` builds the backward carrier (the
   end key's strokes embedded in the registered lattice: ``embed_deformed``
   of every destination point) only when the backward weight is above 0;
   the cross-fade test reads ``e.keys[s + 1].strokes.n_strokes``.  At the
   start key (where pose-to-pose leaves the user) it is not shown.
W3 ``LayerAnimation.lattice_at`` returns the start key's lattice at t = 0
   when no constraint is active, without building the ARAP interpolation
   (factorization, key angles).

W2 and W3 do not remove work: they move it to the first inbetween frame
shown (one frame update of several ms instead of < 1 ms, once per edit), so
this script also prints the bake, which then pays it.  The outputs are
checked equal to the unpatched ones at every frame.

Run: ``.venv/py3.13-bpy5.3.0/bin/python bench/whatif_interpolate.py [W1] [W2] [W3]``
(all three without arguments).
"""

import sys

import numpy as np

import bench_interpolate as B
from transient_embeddings.core import animation, storage
from transient_embeddings.core.crossfade import crossfade_weights
from transient_embeddings.core.strokes import Strokes
from transient_embeddings.grease_pencil import store


def _array(a):                                                        # W1
    a = np.asarray(a)
    data = a.astype(np.int32) if a.dtype == np.bool_ else a
    return {"dtype": a.dtype.str, "shape": list(a.shape[1:]), "data": data.reshape(-1)}


def strokes_to_dict(s):                                               # W1
    return {"points": s.points.reshape(-1), "offsets": s.offsets,
            "point_attrs": {k: _array(v) for k, v in s.point_attrs.items()},
            "stroke_attrs": {k: _array(v) for k, v in s.stroke_attrs.items()}}


def evaluate_embedding(self, e, s, frame, t=None):                    # W2
    V, t = self.lattice_at(e, s, frame, t)
    seg = e.segments[s]
    fwd, Bf, rf = e._carrier(s, "fwd")
    bwd = e.keys[s + 1].strokes
    wf, wb = crossfade_weights(t, seg.fade, bwd.n_strokes > 0)
    wf, wb = float(wf), float(wb)
    if e._backward_is_copy(s):
        wf, wb = max(wf, wb), 0.0
    parts = []
    if wf > 0 and fwd.n_strokes:
        parts.append(Strokes(Bf @ V, fwd.offsets, {**fwd.point_attrs, animation.RADIUS: rf * wf},
                             fwd.stroke_attrs, validate=False))
    if wb > 0 and bwd.n_strokes:
        bwd, Bb, rb = e._carrier(s, "bwd")
        parts.append(Strokes(Bb @ V, bwd.offsets, {**bwd.point_attrs, animation.RADIUS: rb * wb},
                             bwd.stroke_attrs, validate=False))
    if not parts:
        return Strokes.empty(fwd)
    return Strokes.concatenate(parts)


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


def patch(which=("W1", "W2", "W3")):
    a, b = B.keys()
    model = animation.LayerAnimation.from_key_drawings({B.KEY_A: a, B.KEY_B: b}, 21, B.D.TABLE1_CELL)
    eid = model.embeddings_starting(B.KEY_A)[0][0].id
    model.register(eid, B.KEY_A, b)
    store._FORMS.clear()
    before = store.model_form(model)
    frames = [model.copy().evaluate(f) for f in range(B.KEY_A, B.KEY_B + 1)]
    if "W1" in which:
        storage._array, storage.strokes_to_dict = _array, strokes_to_dict
    if "W2" in which:
        animation.LayerAnimation.evaluate_embedding = evaluate_embedding
    if "W3" in which:
        animation.LayerAnimation.lattice_at = lattice_at
    store._FORMS.clear()
    assert _same(store.model_form(model), before), "W1 changed the stored form"
    for f, want in zip(range(B.KEY_A, B.KEY_B + 1), frames):
        got = model.copy().evaluate(f)
        assert got.equals(want) or (np.array_equal(got.offsets, want.offsets)
                                    and np.allclose(got.points, want.points, atol=1e-9)), f"frame {f} differs"
    store._FORMS.clear()


if __name__ == "__main__":
    chosen = [w for w in ("W1", "W2", "W3") if w in sys.argv[1:]] or ["W1", "W2", "W3"]
    patch(chosen)
    print(f"WHAT-IF ({' + '.join(chosen)} applied by monkeypatching; outputs checked equal):")
    B.main()
