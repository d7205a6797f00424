"""Validated model parameters (dimensionless, plus the physical scales)."""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

# name -> (low, high, low_inclusive, high_inclusive); read-only.
PARAM_RANGES: Mapping[str, tuple[float, float, bool, bool]] = MappingProxyType({
    "zeta": (0.0, 10.0, True, True),
    "alpha": (1.0, 100.0, False, True),
    "n": (0.0, 1000.0, True, True),
    "V": (0.0, 50.0, True, True),
    "mu_s": (0.0, 10.0, True, True),
    "mu_k": (0.0, 10.0, True, True),
    "d": (0.0, 1.0e4, False, True),
    "omega": (0.0, 1.0e4, False, True),
    "h": (0.0, 100.0, False, True),
})


def describe_range(name: str) -> str:
    """Return the allowed interval of parameter ``name`` in interval notation."""
    low, high, low_in, high_in = PARAM_RANGES[name]
    return f"{'[' if low_in else '('}{low:g}, {high:g}{']' if high_in else ')'}"


def check_value(name: str, value: Any) -> float:
    """
    Validate one parameter value and return it as a float.

    Any real number is accepted (Python or numpy ints and floats), bools are not. Raises
    ``ValueError`` naming the field, the value and the allowed range.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(
            f"{name} must be a finite number in {describe_range(name)}, got {value!r}"
        )
    try:
        value = float(value)
    except OverflowError:  # an int beyond the float range
        value = math.inf if value > 0 else -math.inf
    low, high, low_in, high_in = PARAM_RANGES[name]
    inside = (
        math.isfinite(value)
        and (value >= low if low_in else value > low)
        and (value <= high if high_in else value < high)
    )
    if not inside:
        raise ValueError(f"{name} must be finite and in {describe_range(name)}, got {value!r}")
    return value


@dataclass(frozen=True)
class Params:
    """
    Parameters of the mechanism.

    Dimensionless (the paper's eq. 4): ``zeta`` damping ratio c/(m*omega), ``alpha`` spring
    pre-compression ratio a0/h (> 1), ``n`` normal load N/(k*h), ``V`` belt speed
    v_b/(omega*h), ``mu_s``/``mu_k`` static and kinetic friction coefficients, ``d`` Stribeck
    decay rate. Physical scales for conversion: ``omega`` = sqrt(k/m) [rad/s], ``h`` pivot
    height [m]. Defaults are the paper's (V = 0.1: the low-speed stick-slip regime).
    """

    zeta: float = 0.01
    alpha: float = 3.0
    n: float = 1.0
    V: float = 0.1
    mu_s: float = 0.6
    mu_k: float = 0.3
    d: float = 20.0
    omega: float = 10.0
    h: float = 0.05

    def __post_init__(self) -> None:
        """Validate every field (``check_value``) and ``mu_k <= mu_s``; store the values as floats."""
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, check_value(field.name, getattr(self, field.name)))
        if self.mu_k > self.mu_s:
            raise ValueError(
                f"mu_k must be in [0, mu_s] = [0, {self.mu_s:g}], got {self.mu_k!r}"
            )

    def replace(self, **changes: float) -> Params:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """Return the parameters as a plain dict (field name -> value)."""
        return dataclasses.asdict(self)
