"""
Where stick must end: zeros of the stick-phase net force (the paper's Section 10 and Fig. 9).

All quantities are dimensionless. While stuck (``z_dot = V``, ``mu = mu_s``) the slider holds
while both net forces are negative (``core.model``):

- ``net_force_slip = F_req - mu_s*R``: its zeros are where the spring-dashpot pulls the slider
  back off the belt (stick-to-slip);
- ``net_force_overshoot = -F_req - mu_s*R``: its zeros are where it pushes the slider ahead of
  the belt (overshoot onset).

``F_req = z + O(alpha + zeta*V)`` and ``R = n - 1 + O(1)`` for large ``|z|``, so every zero lies in
``|z| < B`` with ``B = alpha + zeta*V + mu_s*(n + 1 + zeta*V) + 1`` (see ``stick_force_bound``).
The zeros are bracketed on a grid of that interval (step 2e-3 for |z| <= 25, 0.1 % beyond) and refined with ``brentq``;
at grid nodes where ``|f|`` has a local minimum without a sign change, the extremum is located
with a bounded minimisation so that a pair of close zeros (a near-tangency) is not lost.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from bistable_sim.core.equilibria import scan_grid
from bistable_sim.core.model import (
    net_force_overshoot,
    net_force_slip,
    stick_holds,
)
from bistable_sim.core.params import Params

_XTOL = 1.0e-14
_RTOL = 4.0 * np.finfo(float).eps
_MAX_STEP = 2.0e-3


def stick_force_bound(params: Params) -> float:
    """Return ``B`` such that the zeros of both stick-phase net forces lie in ``(-B, B)``."""
    zv = params.zeta * params.V
    return max(params.alpha, params.alpha + zv + params.mu_s * (params.n + 1.0 + zv)) + 1.0


def _zeros(f: Callable[[float], float], low: float, high: float) -> list[float]:
    """Return the zeros of a smooth scalar ``f`` on ``[low, high]``, sorted."""
    grid = scan_grid(low, high, step=_MAX_STEP)
    count = len(grid)
    values = np.array([f(float(z)) for z in grid])
    brackets: list[tuple[float, float]] = []
    for i in range(count - 1):
        if values[i] == 0.0:
            brackets.append((grid[i], grid[i]))
        elif values[i] * values[i + 1] < 0.0:
            brackets.append((grid[i], grid[i + 1]))
    # Near-tangency: |f| has a local minimum at a node with no sign change on either side.
    for i in range(1, count - 1):
        a, b, c = abs(values[i - 1]), abs(values[i]), abs(values[i + 1])
        if not (b < a and b < c) or values[i - 1] * values[i + 1] <= 0.0 or values[i] * values[i + 1] <= 0.0:
            continue
        sign = 1.0 if values[i] > 0.0 else -1.0
        res = minimize_scalar(
            lambda z, sign=sign: sign * f(z),
            bounds=(float(grid[i - 1]), float(grid[i + 1])),
            method="bounded",
            options={"xatol": 1e-13},
        )
        z_ext = float(res.x)
        if sign * f(z_ext) < 0.0:
            brackets += [(grid[i - 1], z_ext), (z_ext, grid[i + 1])]
    zeros = []
    for a, b in brackets:
        zeros.append(float(a) if a == b else brentq(f, float(a), float(b), xtol=_XTOL, rtol=_RTOL))
    return sorted(set(zeros))


def fnet_zeros(params: Params) -> dict[str, list[float]]:
    """
    Return the zeros of the stick-phase net force on each side (sorted positions ``z``).

    ``stick_to_slip``: zeros of ``F_req - mu_s*R`` (slipping back); ``overshoot``: zeros of
    ``-F_req - mu_s*R`` (overshooting forward).
    """
    bound = stick_force_bound(params)
    return {
        "stick_to_slip": _zeros(lambda z: net_force_slip(z, params), -bound, bound),
        "overshoot": _zeros(lambda z: net_force_overshoot(z, params), -bound, bound),
    }


def contact_zeros_in_stick(params: Params) -> list[float]:
    """
    Return the positions where the contact force ``R`` vanishes while stuck (``z_dot = V``).

    With ``z = tan(theta)``, ``R = n - 1 + cos(theta)*(alpha - zeta*V*sin(theta))`` is smooth on
    the closed interval ``[-pi/2, pi/2]``, so zeros arbitrarily far out (``n`` just below 1) are
    bracketed on a grid in ``theta``.
    """
    n, alpha, zv = params.n, params.alpha, params.zeta * params.V

    def R(theta: float) -> float:
        return n - 1.0 + math.cos(theta) * (alpha - zv * math.sin(theta))

    half = 0.5 * math.pi * (1.0 - 1e-12)
    return [math.tan(theta) for theta in _zeros(R, -half, half)]


def hold_intervals(
    params: Params, *, zeros: dict[str, list[float]] | None = None
) -> list[tuple[float, float]]:
    """
    Return the intervals of ``z`` on which stick can hold (``stick_holds``), sorted.

    ``zeros`` is the result of ``fnet_zeros(params)`` when already computed. Unbounded ends
    are ``-inf``/``inf``; they occur only when stick holds far from the pivot.
    """
    zeros = fnet_zeros(params) if zeros is None else zeros
    cuts = sorted({*zeros["stick_to_slip"], *zeros["overshoot"], *contact_zeros_in_stick(params)})
    edges = [-math.inf, *cuts, math.inf]
    intervals: list[tuple[float, float]] = []
    for a, b in itertools.pairwise(edges):
        if math.isfinite(a) and math.isfinite(b):
            inside = 0.5 * (a + b)
        elif math.isfinite(b):
            inside = b - 1.0
        else:
            inside = a + 1.0 if math.isfinite(a) else 0.0
        if stick_holds(inside, params):
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    return intervals


def max_overshoot_force(
    params: Params, *, low: float | None = None, high: float | None = None
) -> tuple[float, float]:
    """
    Return ``(z, value)`` of the largest ``net_force_overshoot`` on ``[low, high]``.

    Defaults to the paper's candidate range for overshoot onset, ``[mu_s, sqrt(alpha^2 - 1)]``
    (Section 10). A negative value means static friction holds against forward push there.
    """
    low = params.mu_s if low is None else low
    high = math.sqrt(params.alpha**2 - 1.0) if high is None else high
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ValueError(f"need a finite range low <= high, got [{low!r}, {high!r}]")
    grid = scan_grid(low, high, step=_MAX_STEP)
    count = len(grid)
    values = np.array([net_force_overshoot(float(z), params) for z in grid])
    i = int(np.argmax(values))
    a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, count - 1)])
    if a == b:
        return a, float(values[i])
    res = minimize_scalar(
        lambda z: -net_force_overshoot(z, params), bounds=(a, b), method="bounded", options={"xatol": 1e-12}
    )
    z_best, v_best = float(res.x), -float(res.fun)
    if v_best < values[i]:
        z_best, v_best = float(grid[i]), float(values[i])
    return z_best, v_best
