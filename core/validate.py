# SPDX-License-Identifier: GPL-3.0-or-later
"""The shared check of point arrays: shape (N, 2) and finite coordinates.

Every engine module takes drawing-plane points or lattice corners as
(N, 2) arrays and refuses NaN or infinite coordinates before any work, each
with its own typed error (``core/errors.py``).  :func:`finite_points` is that check, parameterised by the error
class, so the modules word the refusal the same way.
"""

import numpy as np

__all__ = ["finite_points"]


def finite_points(points, error, what="points", rows=None, hint=""):
    """``points`` as an (N, 2) float64 array of finite coordinates, else ``error``.

    Parameters
    ----------
    points : (N, 2) array_like of float
    error : type
        The :class:`~.errors.TransientError` subclass to raise.
    what : str
        What the points are, for the message ("stroke points", "V1 corner
        positions", ...).
    rows : int, optional
        The number N of rows required (default: any).
    hint : str
        Appended to the message about non-finite coordinates (what to do).

    Returns
    -------
    (N, 2) float64
        ``points`` itself when it already is such an array (no copy).  An
        empty input (of any shape) gives a (0, 2) array unless ``rows`` asks
        for more.

    Raises
    ------
    error
        Not convertible to floats, not of shape (N, 2) (or (rows, 2)), or
        some coordinate is NaN or infinite (the count and the first row are
        named).

    Examples
    --------
    >>> finite_points([[0, 1], [2, 3]], ValueError)
    array([[0., 1.],
           [2., 3.]])
    >>> finite_points([[0, 1], [2, float("nan")]], ValueError, "corners")
    Traceback (most recent call last):
    ...
    ValueError: 1 of the 2 corners have NaN or infinite (non-finite) coordinates (first at index 1)
    """
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{what} must be an array of (x, y) coordinates") from None
    if p.size == 0 and not rows:
        return p.reshape(0, 2)
    if p.ndim != 2 or p.shape[1] != 2 or (rows is not None and len(p) != rows):
        want = "(N, 2)" if rows is None else f"({rows}, 2)"
        raise error(f"{what} must have shape {want}, got {p.shape}")
    if np.isfinite(p).all():                # fast path: a row-wise test is ~10x slower
        return p
    bad = ~np.isfinite(p).all(axis=1)
    raise error(f"{int(bad.sum())} of the {len(p)} {what} have NaN or infinite (non-finite) "
                f"coordinates (first at index {int(np.flatnonzero(bad)[0])}){hint}")
