"""
Equilibria of the slip phase, their Jacobian, eigenvalues and kind (the paper's Section 3).

All quantities are dimensionless. An equilibrium is a point ``(z, 0)`` of the smooth slip
vector field ``(z_dot, -T(z, z_dot) + mu(V - z_dot) * R(z, z_dot))``; with ``z_dot = 0`` the
friction coefficient is ``mu0 = mu(V)`` and the equilibria are the real roots of the paper's
eq. 7,

    g(z) = -(1 - alpha/sqrt(z^2+1))*z + mu0*(n - (1 - alpha/sqrt(z^2+1))) = 0.

Root finding is exact bracketing, not a guess near the paper's values. With ``r = sqrt(z^2+1)``,
``g'(z) = -1 + alpha*(1 - mu0*z)/r^3``, so ``g'`` has the sign of ``-h`` with
``h(z) = r^3 - alpha*(1 - mu0*z)``. ``h`` is convex, hence has at most two zeros (the critical
points of ``g``); ``g`` is monotone between them and has at most three roots. Each monotone piece
with a sign change holds exactly one root, found with ``brentq``. ``g`` is ``+inf`` at ``-inf`` and
``-inf`` at ``+inf``, and every root lies in ``|z| <= alpha + mu0*(n+1) + 1`` (for larger ``|z|``
the term ``-z`` dominates).
"""

from __future__ import annotations

import importlib
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from bistable_sim.core.model import contact_force, friction_coefficient, spring_factor
from bistable_sim.core.params import Params
from bistable_sim.core.roots import brentq

EQUILIBRIUM_KINDS = (
    "saddle",
    "spiral_source",
    "spiral_sink",
    "node_source",
    "node_sink",
    "center",
    "degenerate",
)

# brentq tolerances: the roots are resolved to a few ulps.
_XTOL = 1.0e-15
_RTOL = 4.0 * np.finfo(float).eps


@dataclass(frozen=True)
class Equilibrium:
    """
    One equilibrium ``(z, 0)`` of the slip vector field.

    ``kind`` is one of ``EQUILIBRIUM_KINDS``: ``saddle`` (det J < 0), ``spiral_*`` (complex
    eigenvalues), ``node_*`` (real eigenvalues of one sign), ``center`` (complex eigenvalues with
    trace exactly zero, e.g. ``zeta = 0`` and ``mu_s = mu_k``), ``degenerate`` (det J = 0, a fold).
    ``jacobian`` has shape (2, 2); ``contact_force`` is ``R`` at the equilibrium.
    """

    z: float
    kind: str
    eigenvalues: tuple[complex, complex]
    jacobian: np.ndarray = field(repr=False, compare=False)
    contact_force: float

    def as_dict(self) -> dict[str, Any]:
        """Return ``{"z", "kind", "eigenvalues": [[re, im], [re, im]], "contact_force"}`` (JSON-able)."""
        return {
            "z": self.z,
            "kind": self.kind,
            "eigenvalues": [[lam.real, lam.imag] for lam in self.eigenvalues],
            "contact_force": self.contact_force,
        }


def equilibrium_friction(params: Params) -> float:
    """Return ``mu0 = mu(V)``, the friction coefficient at rest (``z_dot = 0``)."""
    return friction_coefficient(params.V, params)


def equilibrium_residual(z: float, params: Params) -> float:
    """Return the left-hand side ``g(z)`` of the paper's eq. 7 (the slip acceleration at ``(z, 0)``)."""
    s = spring_factor(z, params.alpha)
    return -s * z + equilibrium_friction(params) * (params.n - s)


def equilibrium_slope(z: float, params: Params) -> float:
    """Return ``g'(z) = -1 + alpha*(1 - mu0*z)/(z^2+1)^(3/2)``; ``-g'`` is ``det J`` at ``(z, 0)``."""
    r = math.sqrt(z * z + 1.0)
    return -1.0 + params.alpha * (1.0 - equilibrium_friction(params) * z) / (r * r * r)


def critical_points(alpha: float, mu0: float) -> list[float]:
    """
    Return the zeros of ``h(z) = (z^2+1)^(3/2) - alpha*(1 - mu0*z)``: the critical points of ``g``.

    ``h`` is convex, so there are none or two (sorted; a tangential zero counts as none). Between
    the two, ``g`` increases (the saddle lies there); outside, it decreases. ``mu0 >= 0``.
    """

    def h(z: float) -> float:
        return (z * z + 1.0) ** 1.5 - alpha * (1.0 - mu0 * z)

    # h'(z) = 3*z*r + alpha*mu0 vanishes where z^2*(z^2+1) = (alpha*mu0/3)^2, z <= 0.
    c = alpha * mu0 / 3.0
    z_min = -math.sqrt(2.0 * c * c / (1.0 + math.sqrt(1.0 + 4.0 * c * c)))
    if h(z_min) >= 0.0:
        return []
    zeros = []
    for direction in (-1.0, 1.0):
        step = 1.0
        far = z_min + direction * step
        while h(far) <= 0.0:
            step *= 2.0
            far = z_min + direction * step
        a, b = sorted((z_min, far))
        zeros.append(brentq(h, a, b, xtol=_XTOL, rtol=_RTOL))
    return sorted(zeros)


def root_bound(params: Params) -> float:
    """Return ``B`` such that every root of eq. 7 lies in ``(-B, B)``."""
    return params.alpha + equilibrium_friction(params) * (params.n + 1.0) + 1.0


def equilibrium_positions(params: Params) -> list[float]:
    """Return all real roots of eq. 7, sorted (one, three, or two exactly at a fold)."""
    mu0 = equilibrium_friction(params)
    bound = root_bound(params)
    crit = critical_points(params.alpha, mu0)
    breaks = [-bound, *crit, bound]

    def g(z: float) -> float:
        return equilibrium_residual(z, params)

    roots: list[float] = []
    for c in crit:
        if g(c) == 0.0:
            roots.append(c)
    for a, b in itertools.pairwise(breaks):
        ga, gb = g(a), g(b)
        if ga * gb < 0.0:
            roots.append(brentq(g, a, b, xtol=_XTOL, rtol=_RTOL))
    return sorted(roots)


def scan_grid(
    low: float, high: float, *, step: float = 2.0e-3, inner: float = 25.0, ratio: float = 1.0e-3
) -> np.ndarray:
    """
    Return sorted sample points (shape (k,)) covering ``[low, high]`` for bracketing zeros.

    Spacing is ``step`` where ``|z| <= inner`` and relative (``|dz| = ratio*|z|``) beyond, so that
    wide bounds (large ``alpha`` or ``n``) cost thousands of points, not millions.
    """
    pieces = [np.array([low, high])]
    a, b = max(low, -inner), min(high, inner)
    if a < b:
        pieces.append(np.linspace(a, b, math.ceil((b - a) / step) + 1))
    if high > inner:
        start = max(low, inner)
        count = math.ceil(math.log(high / start) / math.log1p(ratio)) + 1
        pieces.append(np.geomspace(start, high, max(count, 2)))
    if low < -inner:
        end = -min(high, -inner)
        count = math.ceil(math.log(-low / end) / math.log1p(ratio)) + 1
        pieces.append(-np.geomspace(end, -low, max(count, 2)))
    return np.unique(np.concatenate(pieces))


def slip_jacobian(z: float, z_dot: float, params: Params) -> np.ndarray:
    """
    Return the Jacobian (shape (2, 2)) of the slip vector field at ``(z, z_dot)``, ``z_dot <= V``.

    The field is ``(z_dot, a)`` with ``a = -T + mu(V - z_dot)*R``; the derivative of ``mu`` is the
    slip-side one, ``d(mu_s - mu_k)*exp(-d*(V - z_dot))`` (the paper's eqs. 8-9).
    """
    zeta, alpha = params.zeta, params.alpha
    q = z * z + 1.0
    r = math.sqrt(q)
    s = 1.0 - alpha / r
    ds = alpha * z / (q * r)
    mu = friction_coefficient(params.V - z_dot, params)
    dmu = params.d * (params.mu_s - params.mu_k) * math.exp(-params.d * (params.V - z_dot))
    R = contact_force(z, z_dot, params)
    dT_dz = 2.0 * zeta * z * z_dot / (q * q) + s + ds * z
    dT_dzd = zeta * z * z / q
    dR_dz = -ds - zeta * z_dot * (1.0 - z * z) / (q * q)
    dR_dzd = -zeta * z / q
    j21 = -dT_dz + mu * dR_dz
    j22 = -dT_dzd + dmu * R + mu * dR_dzd
    return np.array([[0.0, 1.0], [j21, j22]])


def classify(jacobian: np.ndarray) -> str:
    """Return the kind of a planar equilibrium from the trace and determinant of its Jacobian."""
    trace = float(jacobian[0, 0] + jacobian[1, 1])
    det = float(jacobian[0, 0] * jacobian[1, 1] - jacobian[0, 1] * jacobian[1, 0])
    if det < 0.0:
        return "saddle"
    if det == 0.0:
        return "degenerate"
    if trace * trace < 4.0 * det:
        if trace == 0.0:
            return "center"
        return "spiral_source" if trace > 0.0 else "spiral_sink"
    return "node_source" if trace > 0.0 else "node_sink"


def eigenvalues_of(jacobian: np.ndarray) -> tuple[complex, complex]:
    """Return the two eigenvalues of a (2, 2) matrix, larger real part (then imaginary part) first."""
    trace = complex(jacobian[0, 0] + jacobian[1, 1])
    det = complex(jacobian[0, 0] * jacobian[1, 1] - jacobian[0, 1] * jacobian[1, 0])
    root = np.sqrt(trace * trace / 4.0 - det)
    first, second = trace / 2.0 + root, trace / 2.0 - root
    if (second.real, second.imag) > (first.real, first.imag):
        first, second = second, first
    return complex(first), complex(second)


def equilibrium_at(z: float, params: Params) -> Equilibrium:
    """Return the :class:`Equilibrium` at root ``z`` of eq. 7 (Jacobian, eigenvalues, kind, R)."""
    jac = slip_jacobian(z, 0.0, params)
    return Equilibrium(
        z=z,
        kind=classify(jac),
        eigenvalues=eigenvalues_of(jac),
        jacobian=jac,
        contact_force=contact_force(z, 0.0, params),
    )


def find_equilibria(params: Params) -> list[Equilibrium]:
    """
    Return every equilibrium of the slip phase, sorted by ``z``.

    Eq. 7 assumes contact; an equilibrium with ``contact_force <= 0`` is not one of the full
    (detaching) system. At rest ``R = n - 1 + alpha/sqrt(z^2+1)``, positive whenever ``n >= 1``.
    """
    return [equilibrium_at(z, params) for z in equilibrium_positions(params)]


def label_equilibria(equilibria: list[Equilibrium]) -> dict[str, Equilibrium]:
    """
    Name the equilibria by position: ``left``/``saddle``/``right`` for three, ``single`` for one.

    Exactly at a fold (two roots, one of them double) they are ``left`` and ``right``.
    """
    eqs = sorted(equilibria, key=lambda e: e.z)
    if len(eqs) == 1:
        return {"single": eqs[0]}
    if len(eqs) == 2:
        return {"left": eqs[0], "right": eqs[1]}
    if len(eqs) == 3:
        return {"left": eqs[0], "saddle": eqs[1], "right": eqs[2]}
    return {}


# The bifurcation and stick-phase functions live in their own modules (which import this one);
# they are also reachable here, as docs/CONTRACTS.md lists them under core.equilibria.
_REEXPORTS: Mapping[str, str] = MappingProxyType({
    "find_hopf": "bistable_sim.core.bifurcation",
    "find_folds": "bistable_sim.core.bifurcation",
    "HopfPoint": "bistable_sim.core.bifurcation",
    "FoldPoint": "bistable_sim.core.bifurcation",
    "fnet_zeros": "bistable_sim.core.stick",
})


def __getattr__(name: str) -> Any:
    """Resolve the names of ``_REEXPORTS`` lazily (avoids an import cycle)."""
    if name in _REEXPORTS:
        return getattr(importlib.import_module(_REEXPORTS[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
