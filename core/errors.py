# SPDX-License-Identifier: GPL-3.0-or-later
"""Typed errors of the engine.

Every error carries a message a user can act on; operators turn them into
``self.report({'ERROR'}, str(err))``.
"""


class TransientError(Exception):
    """Base class of every error raised by Transient Embeddings."""


class StrokeError(TransientError, ValueError):
    """Stroke arrays are malformed (shapes, offsets, non-finite values)."""


class LatticeError(TransientError, ValueError):
    """A lattice cannot be built or used as asked (too many cells, empty input...)."""


class RegistrationError(TransientError, ValueError):
    """Registration input is unusable (no source or no destination points...)."""


class InterpolationError(TransientError, ValueError):
    """ARAP interpolation input is unusable (mismatched lattices, bad constraints)."""


class SpacingError(TransientError, ValueError):
    """A spacing-chart edit would break strict monotonicity or its range."""


class TrajectoryError(TransientError, ValueError):
    """A trajectory cannot be fitted or edited as asked."""


class AnimationError(TransientError, ValueError):
    """An edit of the animation structure is invalid; the model is unchanged."""


class StorageError(TransientError, ValueError):
    """A stored form cannot be read; ``path`` names the offending entry."""

    def __init__(self, path, message):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


def brief(items, n=5):
    """A list for a message, kept short: all of a few items, else the first ``n``
    and the count (a message never grows with the data).

    >>> brief([1, 5])
    '[1, 5]'
    >>> brief(range(50000))
    '[0, 1, 2, 3, 4, … (50,000 in all)]'
    """
    items = list(items) if not hasattr(items, "__len__") or not hasattr(items, "__getitem__") else items
    if len(items) <= n:
        return "[" + ", ".join(repr(x) for x in items) + "]"
    head = ", ".join(repr(items[i]) for i in range(n))
    return f"[{head}, … ({len(items):,} in all)]"
