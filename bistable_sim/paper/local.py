"""
The paper's local analysis recomputed: data of Figs. 2, 3 and 9 and the numbers quoted in Sections 3, 4 and 10.

Every function here calls the core (``core.equilibria``, ``core.bifurcation``, ``core.stick``,
``core.model``) and returns arrays or plain dicts; nothing is plotted (see ``plots``) and
nothing is copied from the paper's text (its cases and quotations are in ``cases``).
All quantities are dimensionless.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from bistable_sim.core.bifurcation import (
    eigenvalue_real_parts,
    equilibrium_branches,
    find_folds,
    find_hopf,
)
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.core.model import net_force_overshoot, net_force_slip
from bistable_sim.core.params import Params
from bistable_sim.core.stick import fnet_zeros, max_overshoot_force
from bistable_sim.paper.cases import CASES, FIG3_ZETAS, FIG9_ALPHAS, FIG9_V, FOLD_V, PAPER_PARAMS


def equilibria_table(params: Params) -> list[dict[str, Any]]:
    """Return the equilibria at ``params`` as dicts (``Equilibrium.as_dict`` plus ``name``), sorted by ``z``."""
    eqs = find_equilibria(params)
    names = {id(eq): name for name, eq in label_equilibria(eqs).items()}
    rows = []
    for eq in eqs:
        row = eq.as_dict()
        row["name"] = names.get(id(eq), "")
        row["trace"] = float(eq.jacobian[0, 0] + eq.jacobian[1, 1])
        rows.append(row)
    return rows


def fig2_data(
    params: Params = PAPER_PARAMS, *, num: int = 201, V_range: tuple[float, float] = (0.01, 1.0),
    n_range: tuple[float, float] = (0.0, 4.0), alpha_range: tuple[float, float] = (1.05, 5.0),
) -> dict[str, dict[str, np.ndarray]]:
    """
    Return the equilibrium branches of Fig. 2 versus ``V``, ``n`` and ``alpha``.

    Versus ``V`` at the ``n`` and ``alpha`` of ``params``; versus ``n`` and ``alpha`` at
    ``V = 0.5`` (the captions of Fig. 2b, 2c). Each value is ``core.bifurcation.equilibrium_branches``' dict of arrays of shape (num,).
    """
    fold_base = params.replace(V=FOLD_V)
    return {
        "V": equilibrium_branches(params, "V", np.linspace(*V_range, num)),
        "n": equilibrium_branches(fold_base, "n", np.linspace(*n_range, num)),
        "alpha": equilibrium_branches(fold_base, "alpha", np.linspace(*alpha_range, num)),
    }


def fig3_data(
    params: Params = PAPER_PARAMS, *, num: int = 241, V_range: tuple[float, float] = (0.01, 0.6),
    zetas: Sequence[float] = FIG3_ZETAS,
) -> tuple[np.ndarray, dict[float, dict[str, np.ndarray]]]:
    """Return ``(V, parts)``: the speeds (num,) and ``eigenvalue_real_parts`` for each damping ratio."""
    V = np.linspace(*V_range, num)
    return V, eigenvalue_real_parts(params, V, zetas)


def fig9_data(
    params: Params = PAPER_PARAMS, *, V: float = FIG9_V, alphas: Sequence[float] = FIG9_ALPHAS,
    z_range: tuple[float, float] = (-5.0, 5.0), num: int = 801,
) -> dict[str, Any]:
    """
    Return the stick-phase net forces of Fig. 9 versus ``z`` for several ``alpha``.

    ``F_net = F_req - mu_s*R`` (``model.net_force_slip``: stick ends where it reaches 0) and the
    overshoot side ``-F_req - mu_s*R`` (``model.net_force_overshoot``), each of shape
    (len(alphas), num), at belt speed ``V`` (the paper's caption says 5, its text 0.5). Also the
    zeros of both (``stick.fnet_zeros``) per alpha and the paper's overshoot range.
    """
    z = np.linspace(*z_range, num)
    slip = np.empty((len(alphas), num))
    over = np.empty((len(alphas), num))
    zeros = []
    for i, alpha in enumerate(alphas):
        p = params.replace(V=V, alpha=float(alpha))
        slip[i] = [net_force_slip(float(x), p) for x in z]
        over[i] = [net_force_overshoot(float(x), p) for x in z]
        zeros.append(fnet_zeros(p))
    return {"z": z, "alphas": np.asarray(alphas, dtype=float), "V": V, "slip": slip, "overshoot": over,
            "zeros": zeros}


def hopf_points(params: Params, zeta: float) -> dict[str, float | None]:
    """Return the stabilising Hopf speed of each spiral (``left``, ``right``, ``single``) at damping ``zeta``."""
    points = find_hopf(params.replace(zeta=zeta))
    out: dict[str, float | None] = {"left": None, "right": None, "single": None}
    for point in points:
        if point.direction == "stabilizing" and out.get(point.equilibrium) is None:
            out[point.equilibrium] = point.V
    return out


def overshoot_margin(params: Params) -> dict[str, float]:
    """
    Return the largest overshoot-side net force on the paper's range ``[mu_s, sqrt(alpha^2-1)]``.

    Negative means static friction holds the slider against the forward push everywhere on that
    range (``stick.max_overshoot_force``).
    """
    low, high = params.mu_s, math.sqrt(params.alpha**2 - 1.0)
    z, value = max_overshoot_force(params, low=low, high=high)
    return {"low": low, "high": high, "z": z, "value": value}


def fnet_window_max(params: Params) -> float | None:
    """
    Return the largest ``F_net`` between its first two zeros when it has more than one.

    A tiny positive value marks a near-tangency: a narrow window where stick cannot hold.
    """
    zeros = fnet_zeros(params)["stick_to_slip"]
    if len(zeros) < 2:
        return None
    z_a, z_b = zeros[0], zeros[1]
    return float(max(net_force_slip(float(z), params) for z in np.linspace(z_a, z_b, 401)))


def undamped_real_part(params: Params, V: float) -> float:
    """Return the largest real part of the spirals' eigenvalues with ``zeta = 0`` at belt speed ``V``."""
    eqs = label_equilibria(find_equilibria(params.replace(zeta=0.0, V=V)))
    return float(max(eq.eigenvalues[0].real for name, eq in eqs.items() if name != "saddle"))


def local_summary(params: Params = PAPER_PARAMS) -> dict[str, Any]:
    """
    Return the local analysis' numbers: equilibria per case, folds, Hopf speeds, net-force zeros.

    Keys: ``equilibria`` (case key -> table), ``fold_n`` and ``fold_alpha`` (``FoldPoint.as_dict``
    lists at ``V = 0.5``), ``hopf`` (zeta -> per-spiral speed), ``fnet`` (alpha -> zeros at
    ``V = 0.5``), ``fnet_V5`` (the same at ``V = 5``, the caption's value), ``fnet_window_max``
    (``fnet_window_max`` at ``V = 0.5``), ``undamped_re_at_V5`` (``undamped_real_part``), ``overshoot``
    (``overshoot_margin`` per case), ``equilibria_count_vs_V`` (min and max count on Fig. 2a's grid).
    """
    fold_base = params.replace(V=FOLD_V)
    branches_V = equilibrium_branches(params, "V", np.linspace(0.01, 1.0, 100))
    return {
        "equilibria": {case.key: equilibria_table(case.params(params)) for case in CASES},
        "equilibria_count_vs_V": [int(branches_V["count"].min()), int(branches_V["count"].max())],
        "fold_n": [f.as_dict() for f in find_folds(fold_base, "n")],
        "fold_alpha": [f.as_dict() for f in find_folds(fold_base, "alpha")],
        "hopf": {f"{zeta:g}": hopf_points(params, zeta) for zeta in FIG3_ZETAS},
        "fnet": {f"{a:g}": fnet_zeros(params.replace(V=FIG9_V, alpha=a)) for a in FIG9_ALPHAS},
        "fnet_V5": fnet_zeros(params.replace(V=5.0)),
        "fnet_window_max": fnet_window_max(params.replace(V=FIG9_V)),
        "undamped_re_at_V5": undamped_real_part(params, 5.0),
        "overshoot": {case.key: overshoot_margin(case.params(params)) for case in CASES},
    }
