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
from typing import Any

import numpy as np

from bistable_sim.core.equilibria import scan_grid
from bistable_sim.core.model import (
    net_force_overshoot,
    net_force_slip,
    stick_contact_force,
    stick_holds,
)
from bistable_sim.core.params import Params
from bistable_sim.core.roots import brentq


def _minimize_scalar(*args: Any, **kwargs: Any) -> Any:
    """``scipy.optimize.minimize_scalar``, imported on first use (scipy.optimize takes ~0.3 s to import)."""
    from scipy.optimize import minimize_scalar

    return minimize_scalar(*args, **kwargs)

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
        res = _minimize_scalar(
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
    res = _minimize_scalar(
        lambda z: -net_force_overshoot(z, params), bounds=(a, b), method="bounded", options={"xatol": 1e-12}
    )
    z_best, v_best = float(res.x), -float(res.fun)
    if v_best < values[i]:
        z_best, v_best = float(grid[i]), float(values[i])
    return z_best, v_best


# Samples per period for the Fourier coefficients of the exit functions in theta (degree <= 3).
_TRIG_SAMPLES = 16
_TRIG_DEGREE = 3
_NEWTON_POLISH = 4


def _theta_functions(params: Params) -> dict[str, Callable[[Any], Any]]:
    """
    Return the stick exit functions of ``theta`` (``z = tan(theta)``), each times ``cos(theta) >= 0``.

    With ``c = cos(theta)``, ``s = sin(theta)``: ``cos*F_req = zeta*V*s^2*c + s - alpha*s*c`` and
    ``R = n - 1 + alpha*c - zeta*V*s*c``, so ``cos*net_force_slip``, ``cos*net_force_overshoot`` and
    ``-R`` are trigonometric polynomials of degree <= 3 with the signs of the functions of ``z``.
    They accept floats or numpy arrays.
    """
    zv, alpha, n, mu_s = params.zeta * params.V, params.alpha, params.n, params.mu_s

    def force(s: Any, c: Any) -> Any:
        return zv * s * s * c + s - alpha * s * c

    def contact(s: Any, c: Any) -> Any:
        return (n - 1.0) * c + alpha * c * c - zv * s * c * c

    def slip(theta: Any) -> Any:
        s, c = np.sin(theta), np.cos(theta)
        return force(s, c) - mu_s * contact(s, c)

    def overshoot(theta: Any) -> Any:
        s, c = np.sin(theta), np.cos(theta)
        return -force(s, c) - mu_s * contact(s, c)

    def detachment(theta: Any) -> Any:
        s, c = np.sin(theta), np.cos(theta)
        return -(n - 1.0 + alpha * c - zv * s * c)

    return {"stick_to_slip": slip, "overshoot": overshoot, "detachment": detachment}


def _critical_angles(g: Callable[[Any], Any]) -> list[float]:
    """
    Return angles in ``(-pi/2, pi/2)`` that include every zero of ``g'`` (a trigonometric polynomial).

    The zeros of ``g'`` are the roots of a polynomial of degree 6 in ``w = exp(i*theta)``
    (coefficients from an FFT of ``g``); every root's angle is kept, raw and Newton-polished,
    since a spurious point costs one evaluation while a missed one could hide a zero.
    """
    m, deg = _TRIG_SAMPLES, _TRIG_DEGREE
    theta = 2.0 * np.pi * np.arange(m) / m
    coef = np.fft.fft(g(theta)) / m
    ks = np.arange(-deg, deg + 1)
    d1 = 1j * ks * coef[ks % m]  # coefficients of g' on exp(i*k*theta)
    scale = np.abs(d1).max()
    if scale == 0.0:
        return []
    d1[np.abs(d1) < 1e-14 * scale] = 0.0
    d2 = 1j * ks * d1
    nonzero = np.flatnonzero(d1)
    if nonzero.size < 2:
        return []
    roots = np.roots(d1[nonzero[-1] : nonzero[0] - 1 if nonzero[0] > 0 else None : -1])
    half = 0.5 * math.pi
    out: list[float] = []
    for w in roots:
        if w == 0.0:
            continue
        t = float(np.angle(w))
        candidates = [t]
        for _ in range(_NEWTON_POLISH):
            e = np.exp(1j * ks * t)
            slope = float(np.real(d2 @ e))
            if slope == 0.0:
                break
            t -= float(np.real(d1 @ e)) / slope
            if not math.isfinite(t):
                break
            candidates.append(t)
        out += [c for c in candidates if -half < c < half]
    return out


def _refine_in_z(f: Callable[[float], float], z: float) -> float:
    """Return the zero of ``f`` near ``z`` to ~1e-14 (relative) when a small bracket exists, else ``z``."""
    delta = 1e-11 * max(1.0, abs(z))
    a, b = z - delta, z + delta
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if fa * fb > 0.0:
        return z
    return brentq(f, a, b, xtol=1e-15, rtol=_RTOL)


def _positive_windows(g: Callable[[Any], Any], f: Callable[[float], float]) -> list[tuple[float, float]]:
    """
    Return the intervals of ``z`` where ``f`` is positive, sorted; ``g`` is ``f`` in ``theta`` (same sign).

    Between consecutive critical points ``g`` is monotone, so each sign change there is one zero
    (``brentq`` in ``theta``, then in ``z``); a window between two zeros contains a maximum, so
    none, however narrow, is missed. Unbounded ends are ``-inf``/``inf``.
    """
    half = 0.5 * math.pi
    nodes = sorted({-half, 0.0, half, *_critical_angles(g)})
    points = [(t, float(g(t))) for t in nodes]
    points = [(t, v) for t, v in points if v != 0.0]
    if not points:
        return []
    edges: list[float] = []
    for (ta, va), (tb, vb) in itertools.pairwise(points):
        if (va > 0.0) != (vb > 0.0):
            root = brentq(g, ta, tb, xtol=1e-16, rtol=_RTOL)
            edges.append(_refine_in_z(f, math.tan(root)))
    positive = points[0][1] > 0.0
    bounds = [-math.inf, *edges, math.inf]
    windows = []
    for a, b in itertools.pairwise(bounds):
        if positive and a < b:
            windows.append((a, b))
        positive = not positive
    return windows


def exit_windows(params: Params) -> dict[str, list[tuple[float, float]]]:
    """
    Return, per stick exit function, the intervals of ``z`` where it is positive (sorted, disjoint).

    Keys ``stick_to_slip`` (``net_force_slip > 0``), ``overshoot`` (``net_force_overshoot > 0``)
    and ``detachment`` (``R < 0`` on the belt). Exact, with no scan step: in ``theta = atan(z)``
    each function times ``cos(theta)`` is a trigonometric polynomial, whose critical points are
    polynomial roots (``_critical_angles``); the zeros are found between them to ~1e-14.
    Unbounded ends are ``-inf``/``inf``.

    This pure-Python version is the test oracle of the compiled ``stick_windows.window_arrays``
    (~100 times faster), which the engine uses (``hybrid._window_arrays``, ``_stick_windows``).
    """
    in_z = {
        "stick_to_slip": lambda z: net_force_slip(z, params),
        "overshoot": lambda z: net_force_overshoot(z, params),
        "detachment": lambda z: -stick_contact_force(z, params),
    }
    return {key: _positive_windows(g, in_z[key]) for key, g in _theta_functions(params).items()}
