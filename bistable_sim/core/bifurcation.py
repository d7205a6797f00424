"""
Bifurcations of the slip equilibria: Hopf points in the belt speed, folds in ``n`` and ``alpha``.

All quantities are dimensionless. A Hopf point is a belt speed ``V`` where the trace of the
Jacobian at a spiral (``left``, ``right`` or ``single``, see ``label_equilibria``) crosses zero
while its determinant is positive; it is bracketed on a grid in ``V`` and refined with
``brentq``. A fold is a parameter value where two equilibria merge: ``g(z) = 0`` and
``g'(z) = 0`` together (``g`` is eq. 7, see ``core.equilibria``). Folds are located without
sweeps, from the structure of ``g``:

- in ``n``: the critical points ``z_c`` of ``g`` do not depend on ``n`` and ``g`` is linear in
  ``n``, so ``n_fold = s(z_c)*(1 + z_c/mu0)`` with ``s = 1 - alpha/sqrt(z^2+1)``;
- in ``alpha``: eliminating ``alpha = r^3/(1 - mu0*z)`` (from ``g' = 0``) from ``g = 0`` leaves
  the cubic ``z^3 + 2*mu0*z^2 - mu0^2*(n-1)*z + mu0*n = 0``; each real root with ``1 - mu0*z > 0``
  gives one fold ``alpha = (z^2+1)^(3/2)/(1 - mu0*z)`` (double roots of the cubic are
  transcritical crossings or cusps, not folds: the root count does not change there);
- in ``V`` (through ``mu0 = mu(V)``, monotone in ``V``): ``g' = 0`` gives
  ``mu0 = (1 - r^3/alpha)/z``, and ``g = 0`` then reads ``-s*z^2 + (1 - r^3/alpha)*(n - s) = 0``,
  bracketed on a grid (``scan_grid``) of the interval holding every equilibrium.

Roots come from ``brentq`` on monotone brackets, so both are exact to a few ulps.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from bistable_sim.core.equilibria import (
    Equilibrium,
    critical_points,
    equilibrium_friction,
    find_equilibria,
    label_equilibria,
    scan_grid,
    slip_jacobian,
)
from bistable_sim.core.model import friction_coefficient, slip_acceleration, spring_factor
from bistable_sim.core.params import Params
from bistable_sim.core.roots import brentq

FOLD_PARAMS = ("n", "alpha", "V")
# Default search ranges of find_folds (low, high).
FOLD_RANGES: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"n": (0.0, 50.0), "alpha": (1.0, 20.0), "V": (0.0, 50.0)}
)

_XTOL = 1.0e-14
_RTOL = 4.0 * np.finfo(float).eps


@dataclass(frozen=True)
class HopfPoint:
    """
    A belt speed ``V`` where the spiral ``equilibrium`` changes stability.

    ``frequency`` is the imaginary part of the eigenvalue there, a dimensionless angular
    frequency (radians per unit of ``tau = omega*t``). ``z`` is the equilibrium's position;
    ``direction`` is ``stabilizing`` when the spiral goes from source to sink as ``V`` grows.
    ``first_lyapunov`` is the first Lyapunov coefficient ``l1`` (``slip_lyapunov_coefficient``):
    ``criticality`` is ``subcritical`` (``l1 > 0``: an unstable cycle surrounds the sink) or
    ``supercritical`` (``l1 < 0``: a stable cycle surrounds the source).
    """

    equilibrium: str
    V: float
    frequency: float
    z: float
    direction: str
    first_lyapunov: float = math.nan
    criticality: str = ""

    def as_dict(self) -> dict[str, Any]:
        """Return the fields as a JSON-able dict (``first_lyapunov`` is ``None`` if unknown)."""
        return {
            "equilibrium": self.equilibrium,
            "V": self.V,
            "frequency": self.frequency,
            "z": self.z,
            "direction": self.direction,
            "first_lyapunov": self.first_lyapunov if math.isfinite(self.first_lyapunov) else None,
            "criticality": self.criticality,
        }


@dataclass(frozen=True)
class FoldPoint:
    """
    A value of parameter ``param`` where two equilibria merge at position ``z``.

    ``merging`` is ``left+saddle`` or ``saddle+right``: which pair meets (the third survives).
    """

    param: str
    value: float
    z: float
    merging: str

    def as_dict(self) -> dict[str, Any]:
        """Return the fields as a JSON-able dict."""
        return {"param": self.param, "value": self.value, "z": self.z, "merging": self.merging}


def _trace(eq: Equilibrium) -> float:
    return float(eq.jacobian[0, 0] + eq.jacobian[1, 1])


def _det(eq: Equilibrium) -> float:
    J = eq.jacobian
    return float(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0])


def lyapunov_coefficient(A: np.ndarray, hessian: np.ndarray, third: np.ndarray) -> float:
    """
    Return the first Lyapunov coefficient ``l1`` of a planar field at a Hopf point.

    ``A`` (2, 2) is the Jacobian with eigenvalues ``+-i*omega``; ``hessian`` (2, 2, 2) and
    ``third`` (2, 2, 2, 2) hold the second and third partial derivatives of each component
    (``[k, i, j]`` = d2 F_k / du_i du_j). Kuznetsov's invariant formula (Elements of Applied
    Bifurcation Theory, eq. 3.20), with ``A q = i*omega*q``, ``A^T p = -i*omega*p``, <p, q> = 1.
    For ``x' = -omega*y + f, y' = omega*x + g`` it is ``2*a/omega``, with Guckenheimer and Holmes's
    radial coefficient ``a`` (``r' = a*r^3`` on the centre manifold, their eq. 3.4.11).
    """
    omega = math.sqrt(float(np.linalg.det(A)))
    values, vectors = np.linalg.eig(A)
    q = vectors[:, int(np.argmax(values.imag))]
    values_t, vectors_t = np.linalg.eig(A.T)
    p = vectors_t[:, int(np.argmin(values_t.imag))]
    q = q / np.linalg.norm(q)
    p = p / np.conj(np.vdot(p, q))

    def B(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.einsum("kij,i,j->k", hessian, x, y)

    def C(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.einsum("kijl,i,j,l->k", third, x, y, w)

    qb = np.conj(q)
    eye = np.eye(2)
    value = (
        np.vdot(p, C(q, q, qb))
        - 2.0 * np.vdot(p, B(q, np.linalg.solve(A, B(q, qb))))
        + np.vdot(p, B(qb, np.linalg.solve(2j * omega * eye - A, B(q, q))))
    )
    return float(value.real) / (2.0 * omega)


def slip_lyapunov_coefficient(z: float, params: Params, *, step: float | None = None) -> float:
    """
    Return the first Lyapunov coefficient of the slip field at the equilibrium ``(z, 0)``.

    The Jacobian is analytic (``slip_jacobian``); second and third derivatives of the slip
    acceleration come from central differences with steps ``h`` and ``h/2`` combined by
    Richardson extrapolation (``h`` defaults to ``min(0.005, V/4)``, so that the stencil stays on
    the smooth slip side ``z_dot < V``); relative accuracy about ``1e-6``. Meaningful where the
    trace vanishes (a Hopf point).
    """
    h = min(5.0e-3, params.V / 4.0) if step is None else step
    if not h > 0.0:
        raise ValueError(f"the slip field is not smooth at z_dot = V = {params.V!r}")
    coarse, fine = _slip_lyapunov_at_step(z, params, h), _slip_lyapunov_at_step(z, params, h / 2.0)
    return (4.0 * fine - coarse) / 3.0


def _slip_lyapunov_at_step(z: float, params: Params, h: float) -> float:

    def a(dz: float, dv: float) -> float:
        return slip_acceleration(z + dz, dv, params)

    hess = np.zeros((2, 2, 2))
    third = np.zeros((2, 2, 2, 2))
    a0 = a(0.0, 0.0)
    hess[1, 0, 0] = (a(h, 0.0) - 2.0 * a0 + a(-h, 0.0)) / (h * h)
    hess[1, 1, 1] = (a(0.0, h) - 2.0 * a0 + a(0.0, -h)) / (h * h)
    hess[1, 0, 1] = hess[1, 1, 0] = (a(h, h) - a(h, -h) - a(-h, h) + a(-h, -h)) / (4.0 * h * h)
    h3 = 2.0 * h**3
    t000 = (a(2 * h, 0.0) - 2.0 * a(h, 0.0) + 2.0 * a(-h, 0.0) - a(-2 * h, 0.0)) / h3
    t111 = (a(0.0, 2 * h) - 2.0 * a(0.0, h) + 2.0 * a(0.0, -h) - a(0.0, -2 * h)) / h3
    # d3/dz2 dv and d3/dz dv2 by second differences of first differences.
    t001 = (a(h, h) - 2.0 * a(0.0, h) + a(-h, h) - a(h, -h) + 2.0 * a(0.0, -h) - a(-h, -h)) / h3
    t011 = (a(h, h) - 2.0 * a(h, 0.0) + a(h, -h) - a(-h, h) + 2.0 * a(-h, 0.0) - a(-h, -h)) / h3
    for i, j, k in itertools.product(range(2), repeat=3):
        ones = i + j + k
        third[1, i, j, k] = (t000, t001, t011, t111)[ones]
    return lyapunov_coefficient(slip_jacobian(z, 0.0, params), hess, third)


class _BranchLostError(Exception):
    """The tracked equilibrium vanished inside a Hopf bracket (a fold in ``V``)."""


def find_hopf(
    params: Params, *, V_min: float = 0.01, V_max: float = 5.0, samples: int = 400
) -> list[HopfPoint]:
    """
    Return the Hopf points of every spiral for ``V`` in ``[V_min, V_max]``, sorted by ``V``.

    The trace of the Jacobian is sampled at ``samples`` speeds (uniform in ``V``); a sign change
    between neighbours that have the same number of equilibria and the same named spiral with
    ``det J > 0`` is refined with ``brentq`` to ``|dV| < 1e-13``. Two crossings closer than the
    grid step may be missed.
    """
    if not (math.isfinite(V_min) and math.isfinite(V_max)) or not 0.0 <= V_min < V_max:
        raise ValueError(f"need 0 <= V_min < V_max, got V_min={V_min!r}, V_max={V_max!r}")
    if V_max > 50.0:
        raise ValueError(f"V_max must be in [0, 50], got {V_max!r}")
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples!r}")

    grid = np.linspace(V_min, V_max, samples)
    return hopf_points_from_scan(params, grid, [hopf_scan_state(params, float(V)) for V in grid])


# The scan's view of the equilibria at one speed: their number and each named one's (trace, det).
ScanState = tuple[int, dict[str, tuple[float, float]]]


def _labelled(params: Params, V: float) -> tuple[int, dict[str, Equilibrium]]:
    eqs = find_equilibria(params.replace(V=V))
    return len(eqs), label_equilibria(eqs)


def hopf_scan_state(params: Params, V: float) -> ScanState:
    """Return ``find_hopf``'s sample at speed ``V``: the number of equilibria and each named one's trace and det."""
    count, named = _labelled(params, V)
    return count, {name: (_trace(eq), _det(eq)) for name, eq in named.items()}


def hopf_points_from_scan(params: Params, grid: np.ndarray, states: Sequence[ScanState]) -> list[HopfPoint]:
    """
    Return ``find_hopf``'s points from its samples ``states`` at the speeds ``grid`` (``hopf_scan_state``).

    A caller that samples many parameter sets at once (the atlas, vectorised) passes its own
    states; the brackets are refined here exactly as ``find_hopf`` does.
    """
    samples = len(grid)
    labelled = functools.partial(_labelled, params)
    points: list[HopfPoint] = []
    for i in range(samples - 1):
        (count_a, named_a), (count_b, named_b) = states[i], states[i + 1]
        if count_a != count_b:
            continue
        for name in ("left", "right", "single"):
            if name not in named_a or name not in named_b:
                continue
            (ta, det_a), (tb, det_b) = named_a[name], named_b[name]
            if ta * tb > 0.0 or (ta == 0.0 and tb == 0.0):
                continue
            if det_a <= 0.0 or det_b <= 0.0:
                continue

            def trace_at(V: float, name: str = name, count: int = count_a) -> float:
                n_eq, named = labelled(V)
                if n_eq != count:
                    raise _BranchLostError
                return _trace(named[name])

            try:
                V_h = brentq(trace_at, float(grid[i]), float(grid[i + 1]), xtol=_XTOL, rtol=_RTOL)
            except _BranchLostError:
                continue
            eq = labelled(V_h)[1][name]
            l1 = slip_lyapunov_coefficient(eq.z, params.replace(V=V_h))
            criticality = "subcritical" if l1 > 0.0 else "supercritical" if l1 < 0.0 else "degenerate"
            points.append(
                HopfPoint(
                    equilibrium=name,
                    V=V_h,
                    frequency=math.sqrt(_det(eq)),
                    z=eq.z,
                    direction="stabilizing" if ta > 0.0 else "destabilizing",
                    first_lyapunov=l1,
                    criticality=criticality,
                )
            )
    # A zero exactly on a grid node is found from both sides.
    unique: list[HopfPoint] = []
    for p in sorted(points, key=lambda p: (p.equilibrium, p.V)):
        if unique and unique[-1].equilibrium == p.equilibrium and abs(unique[-1].V - p.V) < 1e-12:
            continue
        unique.append(p)
    return sorted(unique, key=lambda p: p.V)


def _cubic_simple_roots(coeffs: Sequence[float]) -> list[float]:
    """
    Return the simple real roots of the monic cubic ``z^3 + c2*z^2 + c1*z + c0``, by bracketing.

    A double root (zero to rounding at a critical point of the cubic) is left out: on the fold
    curve it marks a transcritical crossing (e.g. ``n = 0``) or a cusp, where the root count of
    eq. 7 does not change.
    """
    c2, c1, c0 = coeffs

    def f(z: float) -> float:
        return ((z + c2) * z + c1) * z + c0

    def scale(z: float) -> float:
        return abs(z) ** 3 + abs(c2) * z * z + abs(c1 * z) + abs(c0)

    bound = 1.0 + max(abs(c2), abs(c1), abs(c0))
    crit: list[float] = []
    disc = 4.0 * c2 * c2 - 12.0 * c1
    if disc > 0.0:
        sq = math.sqrt(disc)
        crit = sorted(((-2.0 * c2 - sq) / 6.0, (-2.0 * c2 + sq) / 6.0))
    eps = 64.0 * np.finfo(float).eps
    double = [c for c in crit if abs(f(c)) <= eps * scale(c)]
    roots = []
    for a, b in itertools.pairwise([-bound, *crit, bound]):
        if a in double or b in double:
            continue
        if f(a) * f(b) < 0.0:
            roots.append(brentq(f, a, b, xtol=1e-15, rtol=_RTOL))
    return sorted(roots)


def _merging(z: float, alpha: float, mu0: float) -> str:
    # h(z) = r^3 - alpha*(1 - mu0*z) falls through its left zero (g's local minimum, between the
    # left spiral and the saddle) and rises through its right one (g's local maximum).
    h_slope = 3.0 * z * math.sqrt(z * z + 1.0) + alpha * mu0
    return "left+saddle" if h_slope < 0.0 else "saddle+right"


def _folds_in_speed(params: Params) -> list[FoldPoint]:
    """Return the folds in ``V`` over its whole valid range [0, 50] (see the module docstring)."""
    alpha, n = params.alpha, params.n
    mu_hi, mu_lo = params.mu_s, friction_coefficient(50.0, params)
    if mu_hi == mu_lo:
        return []

    def phi(z: float) -> float:
        s = spring_factor(z, alpha)
        return -s * z * z + (1.0 - (z * z + 1.0) ** 1.5 / alpha) * (n - s)

    bound = alpha + mu_hi * (n + 1.0) + 1.0
    grid = scan_grid(-bound, bound)
    values = [phi(float(z)) for z in grid]
    folds = []
    for i in range(len(grid) - 1):
        if values[i] * values[i + 1] >= 0.0 and values[i] != 0.0:
            continue
        z = float(grid[i]) if values[i] == 0.0 else brentq(phi, grid[i], grid[i + 1], xtol=_XTOL, rtol=_RTOL)
        if z == 0.0:
            continue
        mu0 = (1.0 - (z * z + 1.0) ** 1.5 / alpha) / z
        if not mu_lo <= mu0 <= mu_hi:
            continue
        ratio = (mu0 - params.mu_k) / (params.mu_s - params.mu_k)
        V = 0.0 if ratio >= 1.0 else -math.log(ratio) / params.d
        folds.append(FoldPoint("V", V, z, _merging(z, alpha, mu0)))
    return sorted(folds, key=lambda f: f.value)


def find_folds(
    params: Params, param: str, *, low: float | None = None, high: float | None = None
) -> list[FoldPoint]:
    """
    Return the folds in ``param`` (``n``, ``alpha`` or ``V``) within ``[low, high]``, sorted by value.

    The other parameters are those of ``params``. Defaults: ``n`` in [0, 50], ``alpha`` in
    (1, 20], ``V`` in [0, 50]. With ``mu0 = mu(V) = 0`` eq. 7 does not depend on ``n`` and the
    only fold in ``alpha`` is the pitchfork at ``alpha = 1``, outside the valid range: both give
    no folds. With ``mu_s = mu_k`` eq. 7 does not depend on ``V``: no folds in ``V``.
    """
    if param not in FOLD_PARAMS:
        raise ValueError(f"param must be one of {', '.join(FOLD_PARAMS)}, got {param!r}")
    default_low, default_high = FOLD_RANGES[param]
    low = default_low if low is None else low
    high = default_high if high is None else high
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ValueError(f"need a finite range low <= high for {param}, got [{low!r}, {high!r}]")
    if param == "V":
        return [f for f in _folds_in_speed(params) if low <= f.value <= high]
    mu0 = equilibrium_friction(params)
    if mu0 == 0.0:
        return []
    folds: list[FoldPoint] = []
    if param == "n":
        alpha = params.alpha
        for z in critical_points(alpha, mu0):
            value = spring_factor(z, alpha) * (1.0 + z / mu0)
            if low <= value <= high:
                folds.append(FoldPoint("n", value, z, _merging(z, alpha, mu0)))
    else:
        n = params.n
        for z in _cubic_simple_roots((2.0 * mu0, -mu0 * mu0 * (n - 1.0), mu0 * n)):
            lever = 1.0 - mu0 * z
            if lever <= 0.0:
                continue
            value = (z * z + 1.0) ** 1.5 / lever
            if value > 1.0 and low < value <= high:
                folds.append(FoldPoint("alpha", value, z, _merging(z, value, mu0)))
    return sorted(folds, key=lambda f: f.value)


def equilibrium_branches(params: Params, param: str, values: Sequence[float]) -> dict[str, np.ndarray]:
    """
    Return the equilibria versus one parameter (the paper's Fig. 2).

    ``param`` is any ``Params`` field (Fig. 2 uses ``V``, ``n``, ``alpha``). Returns arrays of
    shape ``(len(values),)``: ``values``, and the position ``z`` of ``left``, ``saddle``,
    ``right`` and ``single`` (NaN where that equilibrium does not exist), and ``count``.
    """
    names = ("left", "saddle", "right", "single")
    out = {name: np.full(len(values), np.nan) for name in names}
    count = np.zeros(len(values), dtype=int)
    for i, value in enumerate(values):
        eqs = find_equilibria(params.replace(**{param: float(value)}))
        count[i] = len(eqs)
        for name, eq in label_equilibria(eqs).items():
            out[name][i] = eq.z
    out["values"] = np.asarray(values, dtype=float)
    out["count"] = count
    return out


def eigenvalue_real_parts(
    params: Params, V_values: Sequence[float], zetas: Sequence[float]
) -> dict[float, dict[str, np.ndarray]]:
    """
    Return the real parts of the eigenvalues at each spiral versus ``V`` (the paper's Fig. 3).

    For every damping ratio in ``zetas``: a dict from ``left``, ``right``, ``single`` to an array
    of shape ``(len(V_values), 2)`` (both eigenvalues, larger first; NaN where absent).
    """
    result: dict[float, dict[str, np.ndarray]] = {}
    for zeta in zetas:
        per = {name: np.full((len(V_values), 2), np.nan) for name in ("left", "right", "single")}
        for i, V in enumerate(V_values):
            eqs = find_equilibria(params.replace(zeta=float(zeta), V=float(V)))
            for name, eq in label_equilibria(eqs).items():
                if name in per:
                    per[name][i] = [eq.eigenvalues[0].real, eq.eigenvalues[1].real]
        result[float(zeta)] = per
    return result
