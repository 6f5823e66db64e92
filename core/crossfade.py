# SPDX-License-Identifier: GPL-3.0-or-later
"""Cross-fading weights of forward and backward strokes (§6 "Cross-fading").

An inbetween at ``t = S(f)`` shows the start key's strokes carried forward by
``T(t)`` and the end key's strokes carried backward by ``T(t)^-1``.  To limit
ghosting the two sets are cross-faded in *thickness* (the stroke radius is
multiplied by the weight), not in opacity.

Default cross-fade
------------------
::

    w_forward(t)  = 1                        for t <= 1/2
                  = (1 - (2 t - 1)^2)^2      for t >  1/2
    w_backward(t) = w_forward(1 - t)

The paper prints the two halves the other way round (``(1 - (2(t - 1/2))^2)^2``
on ``[0, 1/2]`` and 1 otherwise).  Taken literally that would show the end
key's strokes at full thickness at ``t = 0`` and the start key's strokes
fading in — the opposite of the behaviour the paper describes.  The formula
above is the one that satisfies the invariants that decide:

* at ``t = 0`` only forward strokes show (``w_forward = 1``, ``w_backward = 0``),
* at ``t = 1`` only backward strokes show,
* at every ``t`` one set is at full thickness (``max(w_f, w_b) == 1``), both
  at ``t = 1/2``; the fade is C1 (zero slope where it leaves 1).

No cross-fade when the end key holds no strokes
-----------------------------------------------
Then there is nothing to fade into: forward strokes stay at full thickness
over the whole interval (``w_forward = 1``, ``w_backward = 0``).

Fade tags
---------
A segment tagged as fading in or out switches to the *linear* cross-fade, so
strokes appear or disappear at the rate of the interpolation (following the
spacing chart; §6: "we use linear cross-fading in the latter case"), and
cross-fading is on even when the end key holds no strokes: this is how parts
hidden at one key (occluded, or absent from the other drawing) appear or
vanish instead of popping.  The rule kept is that *a key frame shows that
key's drawing, whatever the tags*: at ``t = 0`` the forward strokes are at
full thickness and the backward ones absent, at ``t = 1`` the reverse.

* ``'OUT'``: the forward strokes thin linearly to zero, ``w_forward = 1 - t``;
  the end key's strokes, if any, grow linearly from zero, ``w_backward = t``.
  With an empty end key the strokes are gone at the end key.
* ``'IN'``: the mirror (time reversed, forward and backward swapped): the
  end key's strokes grow linearly from zero, ``w_backward = t``, while the
  forward strokes thin linearly to zero, ``w_forward = 1 - t``.

The linear cross-fade is its own mirror, so both tags give the same weights;
the tag says which set the segment is about (the part that goes, or the part
that comes), the weights never hide a key's own drawing at its key.
(Earlier versions weighted both sets ``1 - t`` under 'OUT' and ``t`` under
'IN', which showed the next key's strokes at full thickness on a fade-out's
start key and hid a fade-in's start key drawing.)
"""

import numpy as np

from .errors import TransientError

#: Fade tags accepted by :func:`crossfade_weights`.
FADES = ("NONE", "IN", "OUT")
#: The tags that switch to the linear cross-fade (both: a key shows its drawing).
_LINEAR = ("IN", "OUT")


def _forward(t):
    x = 2.0 * t - 1.0
    return np.where(t <= 0.5, 1.0, (1.0 - x * x) ** 2)


def crossfade_weights(t, fade="NONE", has_backward=True):
    """Thickness weights of the forward and backward strokes at ``t``.

    Parameters
    ----------
    t : float or array_like of float
        Interpolation parameter ``t = S(f)``; clamped to ``[0, 1]`` (NaN stays
        NaN).
    fade : {'NONE', 'IN', 'OUT'}
        Fade tag of the segment (linear cross-fade, see the module docstring).
    has_backward : bool
        False when the end key holds no strokes: no cross-fade (forward 1,
        backward 0) unless a fade tag is set.

    Returns
    -------
    (w_forward, w_backward) : float64 arrays of ``t``'s shape
        Multipliers of the forward and backward stroke radii, in ``[0, 1]``.

    Raises
    ------
    TransientError
        Unknown fade tag.

    Examples
    --------
    >>> wf, wb = crossfade_weights([0.0, 0.5, 1.0])
    >>> wf.tolist(), wb.tolist()
    ([1.0, 1.0, 0.0], [0.0, 1.0, 1.0])
    """
    if fade not in FADES:
        raise TransientError(f"unknown fade tag {fade!r}; use one of {', '.join(FADES)}")
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    if fade in _LINEAR:
        return 1.0 - t, t.copy()
    if not has_backward:
        return np.ones_like(t), np.zeros_like(t)
    return _forward(t), _forward(1.0 - t)
