"""The atlas's one error class."""

from __future__ import annotations


class AtlasError(Exception):
    """A user mistake or an unusable store/cluster; the message is one line for ``error: ...``."""
