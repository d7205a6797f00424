"""The one error class of the bag layer."""

from __future__ import annotations


class BagError(Exception):
    """A bag cannot be written, opened, read or recovered; the message says why and what to do."""
