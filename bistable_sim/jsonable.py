"""
JSON-ready values: the one conversion of results to what ``json.dumps(..., allow_nan=False)`` takes.

Every command that prints or writes JSON (``bistable_model``, ``analyze_bag``, ``reproduce_paper``)
passes its results through ``json_ready``: numpy scalars and arrays become Python numbers and
lists, tuples become lists, complex numbers ``[re, im]``, and NaN or infinite floats ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def json_ready(value: Any) -> Any:
    """Convert numpy scalars and arrays, tuples, complex and non-finite floats (to None) to JSON builtins."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, complex):
        return [json_ready(value.real), json_ready(value.imag)]
    return value
