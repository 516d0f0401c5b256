"""The error of a bag that cannot be written or read."""

from __future__ import annotations

from ...errors import OperationError


class BagError(OperationError):
    """A bag that cannot be written (directory exists, unknown type, closed)."""
