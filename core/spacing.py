# SPDX-License-Identifier: GPL-3.0-or-later
"""Spacing charts (§5.1, Fig. 11; §6 "Spacing & trajectories").

A spacing chart is the monotonically increasing remapping
``S : [f0, f1] -> [0, 1]`` of an interval between two contiguous keys
(``f0 < f1`` integer frames).  ``t = S(f)`` drives the ARAP interpolation
``V(S(f))``, the cross-fade and the constrained trajectories ``D(S(f))``.

Representation
--------------
The continuous function itself is stored (never only its ticks), as a
piecewise cubic Hermite on the *normalized* domain ``u = (f - f0) / (f1 - f0)``:

``knots`` : (K,) float64
    ``u_0 = 0 < u_1 < ... < u_{K-1} = 1``.
``values`` : (K,) float64
    ``s_0 = 0 < s_1 < ... < s_{K-1} = 1``, ``S`` at the knots.
``slopes`` : (K-1, 2) float64
    ``dS/du`` at the left and right end of every knot interval (>= 0).  Within
    one chart built from ticks these agree at every inner knot (S is C1); the
    only place they may differ is the joint of :func:`merge` (two charts edited
    independently meet with a kink, kept exactly rather than smoothed away).

Each interval's cubic is evaluated in power form about its left knot, so a
knot evaluates exactly to its value (ticks are reproduced bit for bit) and the
linear chart evaluates exactly to ``u``.  Each interval is checked to be
monotone (the derivative quadratic of its cubic is >= 0 on the whole
interval, which is the Fritsch–Carlson necessary-and-sufficient condition),
so S is strictly increasing.

Because the function lives on ``u``, retiming (:meth:`SpacingChart.retimed`)
only changes ``f0, f1``: S is stretched linearly (§5.1) and the ticks are
re-derived; retiming back reproduces the ticks bit for bit.

Ticks and Fritsch–Carlson
-------------------------
The ticks are ``S`` at the integer frames ``f0..f1`` (derived, §5.1).  Editing
ticks (:meth:`~SpacingChart.set_tick`, :meth:`~SpacingChart.with_ticks`,
presets) rebuilds S as the monotone piecewise cubic through the ticks of
Fritsch & Carlson 1980 [FC80], with the *harmonic-mean slope rule*
(Fritsch & Butland 1984, the rule of PCHIP): at an inner tick the slope is the
weighted harmonic mean of the two adjacent secants,
``m_k = 3 (h_{k-1} + h_k) / ((2 h_k + h_{k-1}) / d_{k-1} + (h_k + 2 h_{k-1}) / d_k)``,
which never exceeds three times either secant, so every interval's
``(alpha, beta) = (m_k / d_k, m_{k+1} / d_k)`` lies in the square ``[0, 3]^2``
inside the Fritsch–Carlson monotonicity region.  The end slopes use the
three-point one-sided formula clamped to ``[0, 3 d]``.

Outside ``[f0, f1]`` a chart evaluates to 0 before ``f0`` and 1 after ``f1``
(clamped), so a held drawing stays at its key.

Presets (Blender's easing vocabulary)
-------------------------------------
Like Blender's F-curve easing: ``EASE_IN`` is slow near the *start* key (the
drawings bunch near ``f0`` and the motion accelerates), ``EASE_OUT`` is slow
near the *end* key, ``EASE_IN_OUT`` both.  With ``p = 1 + strength`` the ticks
are ``x**p`` (ease in), ``1 - (1 - x)**p`` (ease out) and the two halves of
ease-in then ease-out joined at ``(1/2, 1/2)`` (ease in-out), ``x = k / n``.
``strength = 0`` is linear, ``1`` a classic quadratic ease, larger is
stronger, up to :data:`MAX_EASE_STRENGTH` (4, quintic); S is strictly monotone
for every strength in that range (intervals longer than ~1500 frames at the
maximum strength would have ticks closer than double precision next to the
end key and are refused with a message asking for a lower strength).
``HALVES_END`` puts every tick halfway from the previous one to the end key (0, 1/2, 3/4, 7/8, ..., then 1
at ``f1``) — drawings "on halves" bunched toward the end key [Wil01];
``HALVES_START`` is its mirror.  For halves ``strength`` in ``[0, 1]`` blends
from linear (0) to exact halves (1); larger values count as 1.
"""

import bisect
import math
import numbers
from typing import Callable, NamedTuple

import numpy as np

from .errors import SpacingError

#: Largest easing strength: ticks ``x**5`` (Blender's strongest polynomial
#: ease, quintic).  Stronger eases would squeeze the ticks next to a key below
#: double precision near 1 (the last ease-out gap is ``(1/n)**(1 + strength)``).
MAX_EASE_STRENGTH = 4.0

#: Halves need ``f1 - f0`` at most this (``1 - 2**-k`` stops being
#: distinguishable from 1 in double precision past ~53 frames).
MAX_HALVES_FRAMES = 48

#: ``set_tick(..., clamp=True)`` keeps a tick at least ``CLAMP_EPS`` times the
#: gap between its neighbours away from each of them.
CLAMP_EPS = 1e-3

#: Knots closer than this (in ``u``) to a split point are taken as the split
#: point itself (guards against ulp-wide intervals after repeated edits).
_SNAP = 1e-14

#: Tolerance of the per-interval monotonicity check (relative to the secant).
_MONO_TOL = 1e-9


class SpacingPreset(NamedTuple):
    """One preset chart (§6 "Spacing & trajectories"): how its ticks are made,
    and how the interface names it.

    ``ticks(n, strength)`` returns the (n + 1,) ticks of an interval of ``n``
    frames at ``strength > 0`` (raising :class:`SpacingError` past the preset's
    limits); ``key`` is the key that picks it in ``transient.edit_spacing``.
    """
    label: str
    description: str
    key: str
    ticks: Callable


def _ease(shape):
    """Preset ticks ``shape(x, p)`` at ``x = k / n``, ``p = 1 + strength`` (module docstring)."""
    def ticks(n, strength):
        if strength > MAX_EASE_STRENGTH:
            raise SpacingError(f"ease strength {strength} is above the maximum {MAX_EASE_STRENGTH}")
        return shape(np.arange(n + 1) / n, 1.0 + strength)
    return ticks


def _halves(toward_start):
    """Ticks on halves toward the end key (or its mirror), blended with linear below strength 1."""
    def ticks(n, strength):
        if n > MAX_HALVES_FRAMES:
            raise SpacingError(f"halves need an interval of at most {MAX_HALVES_FRAMES} frames "
                               f"(got {n}); use an ease preset for long intervals")
        w = min(strength, 1.0)
        halves = np.concatenate([1.0 - 0.5 ** np.arange(n), [1.0]])
        if toward_start:
            halves = 1.0 - halves[::-1]
        x = np.arange(n + 1) / n
        return halves if w == 1.0 else (1.0 - w) * x + w * halves
    return ticks


#: name -> :class:`SpacingPreset`: the one table the presets, the interface's
#: enum items and the Edit Spacing keys and status text come from. Adding a
#: preset is one entry here (and its test).
SPACING_PRESETS = {
    "LINEAR": SpacingPreset("Linear", "Even spacing", "1",
                            lambda n, strength: np.arange(n + 1) / n),
    "EASE_IN": SpacingPreset("Ease In", "Slow out of the start key, accelerating", "2",
                             _ease(lambda x, p: x ** p)),
    "EASE_OUT": SpacingPreset("Ease Out", "Decelerating into the end key", "3",
                              _ease(lambda x, p: 1.0 - (1.0 - x) ** p)),
    "EASE_IN_OUT": SpacingPreset(
        "Ease In-Out", "Slow at both keys", "4",
        _ease(lambda x, p: np.where(x <= 0.5, 0.5 * (2.0 * x) ** p, 1.0 - 0.5 * (2.0 * (1.0 - x)) ** p))),
    "HALVES_START": SpacingPreset(
        "Halves to Start", "Each drawing halfway to the previous one, bunched toward the start key",
        "Shift H", _halves(toward_start=True)),
    "HALVES_END": SpacingPreset(
        "Halves to End", "Each drawing halfway to the next one, bunched toward the end key",
        "H", _halves(toward_start=False)),
}

#: Presets accepted by :meth:`SpacingChart.from_preset`, in the interface's order.
PRESETS = tuple(SPACING_PRESETS)


def _frame(value, name):
    """An integer frame number from an int or an integral float."""
    if isinstance(value, bool):
        raise SpacingError(f"{name} must be an integer frame, got {value!r}")
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer():
        return int(value)
    raise SpacingError(f"{name} must be an integer frame, got {value!r}")


def _fritsch_carlson_slopes(x, y):
    """Monotone slopes at strictly increasing data (harmonic-mean rule).

    Parameters
    ----------
    x, y : (K,) float64, both strictly increasing, K >= 2

    Returns
    -------
    (K,) float64 slopes ``dy/dx`` >= 0 with every interval's
    ``(alpha, beta)`` in ``[0, 3]^2`` (Fritsch & Carlson 1980).
    """
    h = np.diff(x)
    d = np.diff(y) / h
    m = np.empty(len(x))
    if len(x) == 2:
        m[:] = d[0]
        return m
    h0, h1 = h[:-1], h[1:]
    d0, d1 = d[:-1], d[1:]
    m[1:-1] = 3.0 * (h0 + h1) / ((2.0 * h1 + h0) / d0 + (h1 + 2.0 * h0) / d1)
    # One-sided three-point ends, written so that equal secants give the
    # secant exactly (the linear chart stays exactly linear).
    m[0] = d[0] + h[0] * (d[0] - d[1]) / (h[0] + h[1])
    m[-1] = d[-1] + h[-1] * (d[-1] - d[-2]) / (h[-1] + h[-2])
    m[0] = min(max(m[0], 0.0), 3.0 * d[0])
    m[-1] = min(max(m[-1], 0.0), 3.0 * d[-1])
    return m


def _monotone_intervals(knots, values, slopes):
    """(K-1,) bool: the Hermite cubic of each interval is non-decreasing.

    With ``alpha = m0 / d``, ``beta = m1 / d`` the derivative is ``d q(t)``,
    ``q(t) = (3a + 3b - 6) t^2 + (6 - 4a - 2b) t + a``, checked at both ends
    and at its vertex when the vertex is inside ``(0, 1)``.
    """
    d = np.diff(values) / np.diff(knots)
    a = slopes[:, 0] / d
    b = slopes[:, 1] / d
    qa = 3.0 * a + 3.0 * b - 6.0
    qb = 6.0 - 4.0 * a - 2.0 * b
    ok = (a >= -_MONO_TOL) & (b >= -_MONO_TOL)
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = -qb / (2.0 * qa)
        inside = (qa > 0) & (tv > 0) & (tv < 1)
        qv = a - qb * qb / (4.0 * qa)
    ok &= ~inside | (qv >= -_MONO_TOL)
    return ok


def _power_coefficients(knots, values, slopes):
    """(K-1, 4) float64 ``c`` with ``S = c0 + tau (c1 + tau (c2 + tau c3))``,
    ``tau = u - u_k``, on each interval (the Hermite cubic in power form; the
    linear chart gets ``c = (u_k, 1, 0, 0)`` and evaluates exactly to ``u``)."""
    h = np.diff(knots)
    d = np.diff(values) / h
    m0, m1 = slopes[:, 0], slopes[:, 1]
    return np.stack([values[:-1], m0, (3.0 * d - 2.0 * m0 - m1) / h, (m0 + m1 - 2.0 * d) / (h * h)], axis=1)


class SpacingChart:
    """Monotone spacing function ``S : [f0, f1] -> [0, 1]`` (§5.1).

    Immutable: every edit returns a new chart.

    Parameters
    ----------
    f0, f1 : int
        Frames of the two contiguous keys, ``f0 < f1``.
    knots, values : (K,) array_like of float, optional
        The Hermite data on ``u = (f - f0) / (f1 - f0)`` (see the module
        docstring); both omitted gives the linear chart.
    slopes : (K-1, 2) or (K,) array_like of float, optional
        ``dS/du`` at both ends of each interval, or one slope per knot (C1).

    Raises
    ------
    SpacingError
        Frames not integers or not increasing; data not strictly increasing
        from 0 to 1, non-finite, negative slopes or a non-monotone interval.

    Examples
    --------
    >>> s = SpacingChart.from_preset(1, 9, 'EASE_IN')
    >>> bool(s.ticks[1] - s.ticks[0] < s.ticks[-1] - s.ticks[-2])
    True
    >>> s.retimed(1, 17).retimed(1, 9) == s
    True
    """

    __slots__ = ("_f0", "_f1", "_knots", "_values", "_slopes", "_coef", "_py")

    def __init__(self, f0, f1, knots=None, values=None, slopes=None):
        f0, f1 = _frame(f0, "f0"), _frame(f1, "f1")
        if not f0 < f1:
            raise SpacingError(f"a spacing chart needs f0 < f1, got [{f0}, {f1}]")
        if knots is None and values is None and slopes is None:
            knots, values, slopes = [0.0, 1.0], [0.0, 1.0], [[1.0, 1.0]]
        if knots is None or values is None or slopes is None:
            raise SpacingError("give knots, values and slopes together (or none for linear)")
        try:
            k = np.array(knots, dtype=np.float64).reshape(-1)
            v = np.array(values, dtype=np.float64).reshape(-1)
            m = np.array(slopes, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise SpacingError(f"spacing chart data must be numbers: {err}") from None
        if m.ndim == 1 and len(m) == len(k):
            m = np.stack([m[:-1], m[1:]], axis=1)
        self._f0, self._f1 = f0, f1
        self._knots, self._values, self._slopes = k, v, m
        self._validate()
        self._coef = _power_coefficients(k, v, m)
        for a in (k, v, m, self._coef):
            a.setflags(write=False)
        # Python floats for the scalar fast path of __call__.
        self._py = (k.tolist(), [tuple(c) for c in self._coef.tolist()])

    def _validate(self):
        k, v, m = self._knots, self._values, self._slopes
        if len(k) < 2 or v.shape != k.shape:
            raise SpacingError(f"spacing chart needs >= 2 knots and as many values "
                               f"(got {len(k)} knots, {len(v)} values)")
        if m.shape != (len(k) - 1, 2):
            raise SpacingError(f"spacing chart slopes must have shape ({len(k) - 1}, 2), got {m.shape}")
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(v)) and np.all(np.isfinite(m))):
            raise SpacingError("spacing chart data contain NaN or infinite numbers")
        if k[0] != 0.0 or k[-1] != 1.0 or np.any(np.diff(k) <= 0):
            raise SpacingError("spacing chart knots must increase strictly from 0 to 1")
        if v[0] != 0.0 or v[-1] != 1.0 or np.any(np.diff(v) <= 0):
            raise SpacingError("spacing chart values must increase strictly from 0 to 1")
        if np.any(m < 0):
            raise SpacingError("spacing chart slopes must be >= 0")
        bad = np.flatnonzero(~_monotone_intervals(k, v, m))
        if len(bad):
            raise SpacingError(f"spacing chart is not monotone on knot interval {int(bad[0])} "
                               f"(slopes too steep for its values)")

    # -- construction -------------------------------------------------------
    @classmethod
    def linear(cls, f0, f1):
        """The identity chart ``S(f) = (f - f0) / (f1 - f0)`` (Fig. 11a)."""
        return cls(f0, f1)

    @classmethod
    def from_ticks(cls, f0, f1, ticks):
        """Fritsch–Carlson chart through ``ticks`` at frames ``f0..f1``.

        Parameters
        ----------
        ticks : (f1 - f0 + 1,) array_like of float
            Strictly increasing from exactly 0 to exactly 1.
        """
        return cls(f0, f1).with_ticks(ticks)

    @classmethod
    def from_preset(cls, f0, f1, preset, strength=1.0):
        """A preset chart (§6 "Spacing & trajectories"); see the module docstring.

        Parameters
        ----------
        f0, f1 : int
        preset : str
            One of :data:`PRESETS`.
        strength : float
            ``>= 0``; 0 is linear.  Eases: at most :data:`MAX_EASE_STRENGTH`.
            Halves: values above 1 count as 1.

        Raises
        ------
        SpacingError
            Unknown preset, bad strength, or halves over more than
            :data:`MAX_HALVES_FRAMES` frames.
        """
        f0, f1 = _frame(f0, "f0"), _frame(f1, "f1")
        if not f0 < f1:
            raise SpacingError(f"a spacing chart needs f0 < f1, got [{f0}, {f1}]")
        if preset not in PRESETS:
            raise SpacingError(f"unknown spacing preset {preset!r}; use one of {', '.join(PRESETS)}")
        try:
            strength = float(strength)
        except (TypeError, ValueError):
            raise SpacingError(f"preset strength must be a number, got {strength!r}") from None
        if not (math.isfinite(strength) and strength >= 0):
            raise SpacingError(f"preset strength must be >= 0, got {strength}")
        n = f1 - f0
        if preset == "LINEAR" or strength == 0:
            return cls(f0, f1)
        ticks = np.array(SPACING_PRESETS[preset].ticks(n, strength), dtype=float)
        ticks[0], ticks[-1] = 0.0, 1.0
        if np.any(np.diff(ticks) <= 0):
            raise SpacingError(f"{preset} at strength {strength:g} is too strong for {n} frames "
                               f"(ticks closer than double precision); lower the strength")
        return cls(f0, f1).with_ticks(ticks)

    # -- read-only data -------------------------------------------------------
    @property
    def f0(self):
        """int, frame of the start key."""
        return self._f0

    @property
    def f1(self):
        """int, frame of the end key."""
        return self._f1

    @property
    def knots(self):
        """(K,) float64 read-only Hermite knots on ``u``."""
        return self._knots

    @property
    def values(self):
        """(K,) float64 read-only values of S at the knots."""
        return self._values

    @property
    def slopes(self):
        """(K-1, 2) float64 read-only ``dS/du`` at both ends of each interval."""
        return self._slopes

    @property
    def frames(self):
        """(f1 - f0 + 1,) int64 the integer frames ``f0..f1``."""
        return np.arange(self._f0, self._f1 + 1, dtype=np.int64)

    @property
    def ticks(self):
        """(f1 - f0 + 1,) float64 ``S(f)`` at the integer frames (§5.1)."""
        return self(self.frames)

    @property
    def is_linear(self):
        """True when S is the identity on ``u`` (within 1e-12)."""
        return bool(np.all(np.abs(self._values - self._knots) <= 1e-12)
                    and np.all(np.abs(self._slopes - 1.0) <= 1e-12))

    # -- evaluation -----------------------------------------------------------
    def __call__(self, f):
        """``t = S(f)``.

        Parameters
        ----------
        f : float or array_like of float
            Frames (real, sub-frames allowed).  Before ``f0`` the result is 0,
            after ``f1`` it is 1 (clamped); NaN gives NaN.

        Returns
        -------
        float for a scalar ``f``, else float64 array of ``f``'s shape.
        """
        if isinstance(f, numbers.Real):
            return self._scalar(float(f))
        f = np.asarray(f, dtype=np.float64)
        k = self._knots
        u = np.clip((f - self._f0) / float(self._f1 - self._f0), 0.0, 1.0)
        i = np.clip(np.searchsorted(k, u, side="right") - 1, 0, len(k) - 2)
        c = self._coef[i]
        tau = u - k[i]
        y = c[..., 0] + tau * (c[..., 1] + tau * (c[..., 2] + tau * c[..., 3]))
        return np.where(u >= 1.0, 1.0, y)

    def _scalar(self, f):
        # Same operations in the same order as the array path (bitwise equal).
        k, coef = self._py
        u = (f - self._f0) / float(self._f1 - self._f0)
        if u != u:
            return u
        if u >= 1.0:
            return 1.0
        u = max(u, 0.0)
        i = min(max(bisect.bisect_right(k, u) - 1, 0), len(k) - 2)
        c0, c1, c2, c3 = coef[i]
        tau = u - k[i]
        return c0 + tau * (c1 + tau * (c2 + tau * c3))

    def _u_slope(self, u):
        """``dS/du`` (left, right) at a point ``u`` inside ``(0, 1)``.

        Returns ``(j, m_left, m_right)`` with ``j`` the index of a knot equal
        (within :data:`_SNAP`) to ``u``, else ``None``.
        """
        k, m = self._knots, self._slopes
        j = int(np.argmin(np.abs(k - u)))
        if abs(k[j] - u) <= _SNAP:
            return j, float(m[j - 1, 1]), float(m[j, 0])
        i = int(np.clip(np.searchsorted(k, u, side="right") - 1, 0, len(k) - 2))
        c = self._coef[i]
        tau = u - k[i]
        ds = float(c[1] + tau * (2.0 * c[2] + tau * 3.0 * c[3]))
        return None, ds, ds

    # -- edits ----------------------------------------------------------------
    def retimed(self, f0, f1):
        """The same S stretched linearly over ``[f0, f1]`` (§5.1, Fig. 11c).

        Only the frame range changes; the ticks are re-derived at the new
        integer frames, and retiming back reproduces the old ticks exactly.
        """
        return SpacingChart(f0, f1, self._knots, self._values, self._slopes)

    def edited(self, preset="NONE", strength=1.0, ticks=()):
        """What ``transient.edit_spacing`` installs: this chart (or ``preset`` on
        its frames) with the ``(frame, value)`` ``ticks`` set, rebuilt once
        through every tick (Fritsch–Carlson).

        Parameters
        ----------
        preset : str
            ``'NONE'`` (keep this chart) or one of :data:`PRESETS`.
        strength : float
            The preset's strength.
        ticks : iterable of (int, float)
            ``(frame, value)`` pairs, frames strictly between the keys; a later
            pair for the same frame wins.

        Raises
        ------
        SpacingError
            A frame not strictly inside, or values that do not increase strictly.
        """
        base = self if preset == "NONE" else SpacingChart.from_preset(self.f0, self.f1, preset, strength)
        ticks = list(ticks)
        if not ticks:
            return base
        values = base.ticks.copy()
        for frame, value in ticks:
            frame = int(frame)
            if not base.f0 < frame < base.f1:
                raise SpacingError(f"only ticks strictly between the keys can move: frame {frame} "
                                   f"is not inside ({base.f0}, {base.f1})")
            values[frame - base.f0] = float(value)
        return base.with_ticks(values)

    def with_ticks(self, values):
        """Fritsch–Carlson chart through new ticks at every frame ``f0..f1``.

        Parameters
        ----------
        values : (f1 - f0 + 1,) array_like of float
            Strictly increasing, first exactly 0 and last exactly 1.

        Raises
        ------
        SpacingError
            Wrong length, non-finite, not strictly increasing or wrong ends.
        """
        n = self._f1 - self._f0
        try:
            y = np.array(values, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise SpacingError("ticks must be numbers") from None
        if len(y) != n + 1:
            raise SpacingError(f"expected {n + 1} ticks for frames {self._f0}..{self._f1}, got {len(y)}")
        if not np.all(np.isfinite(y)):
            raise SpacingError("ticks contain NaN or infinite values")
        if y[0] != 0.0 or y[-1] != 1.0:
            raise SpacingError(f"the first tick must be 0 and the last 1 (got {y[0]} and {y[-1]})")
        bad = np.flatnonzero(np.diff(y) <= 0)
        if len(bad):
            f = self._f0 + int(bad[0]) + 1
            raise SpacingError(f"ticks must increase strictly: S({f}) = {y[bad[0] + 1]} is not "
                               f"above S({f - 1}) = {y[bad[0]]}")
        x = np.arange(n + 1) / n
        return SpacingChart(self._f0, self._f1, x, y, _fritsch_carlson_slopes(x, y))

    def set_tick(self, frame, value, clamp=False):
        """Move one tick; S is rebuilt through the current ticks (§5.1).

        Parameters
        ----------
        frame : int
            Strictly inside ``(f0, f1)``.
        value : float
            Must satisfy ``S(frame - 1) < value < S(frame + 1)``.
        clamp : bool
            Instead of raising, clamp ``value`` into
            ``[prev + CLAMP_EPS * gap, next - CLAMP_EPS * gap]`` with
            ``gap = next - prev`` (:data:`CLAMP_EPS`).

        Raises
        ------
        SpacingError
            Frame not strictly inside, or (without ``clamp``) a value outside
            the open range allowed by the neighbouring ticks.
        """
        frame = _frame(frame, "frame")
        if not self._f0 < frame < self._f1:
            raise SpacingError(f"only ticks strictly between the keys can move: frame {frame} "
                               f"is not inside ({self._f0}, {self._f1})")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise SpacingError(f"tick value must be a number, got {value!r}") from None
        if not math.isfinite(value):
            raise SpacingError("tick value must be finite")
        ticks = self.ticks
        k = frame - self._f0
        lo, hi = float(ticks[k - 1]), float(ticks[k + 1])
        if clamp:
            gap = hi - lo
            value = min(max(value, lo + CLAMP_EPS * gap), hi - CLAMP_EPS * gap)
        elif not lo < value < hi:
            raise SpacingError(f"tick at frame {frame} must lie strictly between "
                               f"S({frame - 1}) = {lo:.6g} and S({frame + 1}) = {hi:.6g}; got {value:.6g}")
        ticks[k] = value
        return self.with_ticks(ticks)

    def split(self, frame):
        """Two renormalized charts on ``[f0, frame]`` and ``[frame, f1]`` (§5.1).

        ``left(f) = S(f) / S(frame)``, ``right(f) = (S(f) - S(frame)) / (1 - S(frame))``,
        as exact restrictions of the piecewise cubic (a knot is inserted at the
        split point with its value and slope), so
        ``left(f) * S(frame) == S(f)`` to rounding.

        Raises
        ------
        SpacingError
            ``frame`` not an integer strictly inside ``(f0, f1)``.
        """
        frame = _frame(frame, "frame")
        if not self._f0 < frame < self._f1:
            raise SpacingError(f"split frame {frame} must be strictly inside ({self._f0}, {self._f1})")
        k, v, m = self._knots, self._values, self._slopes
        us = (frame - self._f0) / float(self._f1 - self._f0)
        j, ml, mr = self._u_slope(us)
        if j is not None:
            us, ss = float(k[j]), float(v[j])
            kl, vl, sl = k[:j + 1], v[:j + 1], m[:j]
            kr, vr, sr = k[j:], v[j:], m[j:]
        else:
            ss = self._scalar(float(frame))
            i = int(np.searchsorted(k, us, side="right") - 1)
            kl = np.concatenate([k[:i + 1], [us]])
            vl = np.concatenate([v[:i + 1], [ss]])
            sl = np.concatenate([m[:i], [[m[i, 0], ml]]])
            kr = np.concatenate([[us], k[i + 1:]])
            vr = np.concatenate([[ss], v[i + 1:]])
            sr = np.concatenate([[[mr, m[i, 1]]], m[i + 1:]])
        kl, vl = kl / us, vl / ss
        kl[-1] = vl[-1] = 1.0
        kr, vr = (kr - us) / (1.0 - us), (vr - ss) / (1.0 - ss)
        kr[0] = vr[0] = 0.0
        kr[-1] = vr[-1] = 1.0
        left = SpacingChart(self._f0, frame, kl, vl, sl * (us / ss))
        right = SpacingChart(frame, self._f1, kr, vr, sr * ((1.0 - us) / (1.0 - ss)))
        return left, right

    @classmethod
    def merge(cls, left, right, at=None):
        """Join two abutting charts (breakdown removal, §5.1); see :func:`merge`."""
        return merge(left, right, at)

    # -- comparison and storage ----------------------------------------------
    def __eq__(self, other):
        if not isinstance(other, SpacingChart):
            return NotImplemented
        return (self._f0 == other._f0 and self._f1 == other._f1
                and np.array_equal(self._knots, other._knots)
                and np.array_equal(self._values, other._values)
                and np.array_equal(self._slopes, other._slopes))

    def __hash__(self):
        return hash((self._f0, self._f1, self._knots.tobytes(), self._values.tobytes(),
                     self._slopes.tobytes()))

    def __repr__(self):
        kind = "linear" if self.is_linear else f"{len(self._knots)} knots"
        return f"SpacingChart([{self._f0}, {self._f1}], {kind})"

    def to_dict(self):
        """Plain values: ``{'f0': int, 'f1': int, 'knots': [...], 'values': [...],
        'slopes': [[left, right], ...]}`` (floats round-trip exactly)."""
        return {"f0": self._f0, "f1": self._f1, "knots": self._knots.tolist(),
                "values": self._values.tolist(), "slopes": self._slopes.tolist()}

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict`; raises :class:`SpacingError` on bad data."""
        if not isinstance(d, dict):
            raise SpacingError(f"a stored spacing chart must be a dict, got {type(d).__name__}")
        missing = [key for key in ("f0", "f1", "knots", "values", "slopes") if key not in d]
        if missing:
            raise SpacingError(f"stored spacing chart lacks {', '.join(missing)}")
        slopes = d["slopes"]
        try:
            if np.asarray(slopes, dtype=np.float64).ndim != 2:
                raise SpacingError("stored spacing chart slopes must be a list of [left, right] pairs")
        except (TypeError, ValueError):
            raise SpacingError("stored spacing chart slopes must be numbers") from None
        return cls(d["f0"], d["f1"], d["knots"], d["values"], slopes)


def _removable(k, v, m, j):
    """Inner knot ``j`` joins two pieces of one same cubic (can be dropped)."""
    c = _power_coefficients(k[[j - 1, j + 1]], v[[j - 1, j + 1]], np.array([[m[j - 1, 0], m[j, 1]]]))[0]
    tau = k[j] - k[j - 1]
    s = c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))
    ds = c[1] + tau * (2.0 * c[2] + tau * 3.0 * c[3])
    scale = max(1.0, abs(m[j - 1, 1]))
    return bool(abs(s - v[j]) <= 1e-13 and abs(ds - m[j - 1, 1]) <= 1e-11 * scale
                and abs(ds - m[j, 0]) <= 1e-11 * scale)


def merge(left, right, at=None):
    """Join two abutting spacing charts into one (breakdown removal, §5.1).

    The result lives on ``[left.f0, right.f1]`` with ``S = at * left`` on the
    left part and ``S = at + (1 - at) * right`` on the right part.  The joint
    knot is dropped when both sides are pieces of one cubic (so
    ``merge(*chart.split(f), at=chart(f))`` gives back ``chart`` to 1e-12);
    otherwise it is kept, with a kink if the slopes differ.

    Parameters
    ----------
    left, right : SpacingChart
        ``left.f1 == right.f0``.
    at : float, optional
        The value of S at the joint, in ``(0, 1)``; defaults to the time
        fraction of the joint, ``(left.f1 - left.f0) / (right.f1 - left.f0)``.

    Raises
    ------
    SpacingError
        Charts that do not abut, or ``at`` outside ``(0, 1)``.
    """
    if not (isinstance(left, SpacingChart) and isinstance(right, SpacingChart)):
        raise SpacingError("merge needs two spacing charts")
    if left.f1 != right.f0:
        raise SpacingError(f"charts do not abut: left ends at frame {left.f1}, right starts at {right.f0}")
    a = (left.f1 - left.f0) / float(right.f1 - left.f0)
    if at is None:
        at = a
    try:
        at = float(at)
    except (TypeError, ValueError):
        raise SpacingError(f"merge value must be a number, got {at!r}") from None
    if not 0.0 < at < 1.0:
        raise SpacingError(f"merge value at the joint must be inside (0, 1), got {at}")
    k = np.concatenate([left.knots * a, a + (1.0 - a) * right.knots[1:]])
    v = np.concatenate([left.values * at, at + (1.0 - at) * right.values[1:]])
    m = np.concatenate([left.slopes * (at / a), right.slopes * ((1.0 - at) / (1.0 - a))])
    k[-1] = v[-1] = 1.0
    j = len(left.knots) - 1
    if _removable(k, v, m, j):
        k = np.delete(k, j)
        v = np.delete(v, j)
        m = np.concatenate([m[:j - 1], [[m[j - 1, 0], m[j, 1]]], m[j + 1:]])
    return SpacingChart(left.f0, right.f1, k, v, m)


def with_key_steps(chart, start_step=None, end_step=None):
    """The chart with its step over the frame next to a key set (C1 timing, §8.2).

    Matching a constrained point's speed across a key (:mod:`.evaluation`,
    ``match_speed``) asks each side's chart for a given ``S`` step over the
    frame next to the key: ``S(f0 + 1) = start_step`` and / or
    ``1 - S(f1 - 1) = end_step``.  Only the tick next to that key moves
    (clamped :data:`CLAMP_EPS` of the gap inside its neighbours, so S stays
    strictly increasing), S is rebuilt through the ticks (Fritsch–Carlson is
    local: only the two intervals beside the moved tick change) and the slope
    at the key is set to that frame's secant, so the speed at the key equals
    the step.  Every other tick, the frames and ``S = 0, 1`` at the keys stay.
    A one-frame chart has no tick to move and comes back as it is; a
    two-frame chart asked for both steps keeps the end step (its one inner
    tick serves both keys).

    Parameters
    ----------
    chart : SpacingChart
    start_step, end_step : float or None
        ``S`` steps in ``(0, 1)``; None leaves that key alone.

    Returns
    -------
    SpacingChart
    """
    n = chart.f1 - chart.f0
    if n < 2 or (start_step is None and end_step is None):
        return chart
    ticks = chart.ticks.copy()

    def clamp(v, lo, hi):
        gap = hi - lo
        return min(max(float(v), lo + CLAMP_EPS * gap), hi - CLAMP_EPS * gap)
    if start_step is not None:
        ticks[1] = clamp(start_step, 0.0, ticks[2])
    if end_step is not None:
        ticks[-2] = clamp(1.0 - end_step, ticks[-3], 1.0)
    out = SpacingChart.from_ticks(chart.f0, chart.f1, ticks)
    slopes = np.array(out.slopes)
    if start_step is not None:
        slopes[0, 0] = (ticks[1] - ticks[0]) * n
    if end_step is not None:
        slopes[-1, 1] = (ticks[-1] - ticks[-2]) * n
    return SpacingChart(chart.f0, chart.f1, out.knots, out.values, slopes)
