# SPDX-License-Identifier: GPL-3.0-or-later
"""Errors of the Blender data side, in one place (all :class:`~..core.errors.TransientError`).

Operators turn each into one error report; none leaves anything changed."""

from ..core.errors import StorageError, TransientError


class SessionError(TransientError, ValueError):
    """A request on an animated layer cannot be done as asked (no GP object,
    no such layer, empty key drawings, ...); nothing was changed."""


class StoredDataError(StorageError):
    """The stored animation of a layer cannot be read; the message names the path.

    The stored data is never modified or deleted because of it. Built as
    ``StoredDataError(path, message)`` like StorageError, or with a message only.
    """

    def __init__(self, path, message=None):
        if message is None:
            path, message = "", path
        super().__init__(path, message)


class DrawingError(TransientError, ValueError):
    """A Grease Pencil drawing cannot be read or written as asked."""


class LayerError(TransientError, ValueError):
    """A layer cannot be created or placed as asked."""


class StoreError(TransientError, ValueError):
    """A value cannot be stored in an ID property (e.g. an integer beyond 32 bits)."""


class NewerDataError(StoredDataError):
    """The stored data was written by a newer Transient Embeddings: it is kept untouched."""


class OwnershipError(SessionError):
    """The layer the extension would write is not (only) its own; nothing was written."""


class MissingSourceError(SessionError):
    """The source layer of an animation is gone (retried: undo may bring it back)."""


class OperatorInputError(TransientError, ValueError):
    """An operator cannot run on the current selection, frame or input; nothing changed."""
