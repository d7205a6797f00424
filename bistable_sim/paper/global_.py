"""
The paper's global analysis recomputed: phase portraits (Figs. 5-8), unstable cycles (Fig. 10), basins.

Every number comes from the core: trajectories from ``core.hybrid.simulate``, the stick-slip orbit
and the attractor of each start from ``core.orbits.find_attractor``, the unstable slip cycles from
``core.orbits.find_slip_cycle`` / ``cycle_polygon`` / ``cycle_branch``, the basin map from
``core.basins.basin_map``. The only integration done here is for drawing: the saddle's stable separatrices are the slip field followed backward in time
with ``scipy.integrate.solve_ivp`` (backward motion is unique only in slip, so they stop where
``z_dot`` reaches ``V``). Functions return plain dicts of arrays and floats; ``plots`` draws
them. All quantities are dimensionless.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from bistable_sim.core import basins, hybrid, orbits
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase, contact_force, slip_acceleration
from bistable_sim.core.params import Params
from bistable_sim.paper.cases import Case
from bistable_sim.paper.local import equilibria_table

SEPARATRIX_EPS = 1e-4
SEPARATRIX_TAU = 40.0
TRAJECTORY_DT = 0.05


def _orbit_summary(orbit: orbits.Orbit) -> dict[str, Any]:
    out = orbit.as_orbit().as_dict()
    out["amplitude"] = 0.5 * (orbit.z_max - orbit.z_min)
    return out


def _cycle_summary(cycle: orbits.SlipCycle) -> dict[str, Any]:
    keys = ("z_min", "z_max", "z_dot_min", "z_dot_max", "period", "floquet_multiplier", "equilibrium_z",
            "min_contact_force")
    out = {k: getattr(cycle, k) for k in keys}
    out["amplitude"] = 0.5 * (cycle.z_max - cycle.z_min)
    return out


def spiral_names(params: Params) -> list[str]:
    """Return the names (``left``/``right``, or ``right`` for a single one) of the spirals at ``params``."""
    named = label_equilibria(find_equilibria(params))
    return ["right"] if "single" in named else [k for k in ("left", "right") if k in named]


def polygon_area(polygon: np.ndarray) -> float:
    """Return the area enclosed by a closed polygon of shape (k, 2) (shoelace formula)."""
    x, y = polygon[:, 0], polygon[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def slip_cycles(params: Params) -> dict[str, dict[str, Any] | None]:
    """
    Return ``find_slip_cycle`` around each spiral (None where absent) with two sizes added.

    ``amplitude`` is half the z span; ``area`` the phase-plane area the cycle encloses (of
    ``orbits.cycle_polygon``).
    """
    out: dict[str, dict[str, Any] | None] = {}
    for name in spiral_names(params):
        cycle = orbits.find_slip_cycle(params, name)
        out[name] = None
        if cycle is not None:
            area = polygon_area(orbits.cycle_polygon(params, name, cycle, points=2000))
            out[name] = {**_cycle_summary(cycle), "area": area}
    return out


def stick_slip_orbit_path(params: Params, orbit: orbits.Orbit, *, points: int = 600) -> dict[str, np.ndarray]:
    """Return one period of the stick-slip ``orbit`` (from ``find_attractor``) as arrays ``z``, ``z_dot`` (points,)."""
    period = orbit.period
    start = hybrid.State(0.0, orbit.stick_onset_z, params.V, Phase.STICK)
    tr = hybrid.simulate(start, period, params, t_eval=np.linspace(0.0, period, points))
    return {"z": tr.z, "z_dot": tr.z_dot}


def _saddle_directions(params: Params) -> tuple[float, np.ndarray, np.ndarray] | None:
    named = label_equilibria(find_equilibria(params))
    if "saddle" not in named:
        return None
    saddle = named["saddle"]
    values, vectors = np.linalg.eig(saddle.jacobian)
    order = np.argsort(values.real)
    return saddle.z, vectors[:, order[1]].real, vectors[:, order[0]].real


def separatrices(params: Params, *, tau: float = SEPARATRIX_TAU, window: float = 12.0) -> list[dict[str, Any]]:
    """
    Return the saddle's four separatrices as ``{"kind", "z", "z_dot"}`` (empty without a saddle).

    Unstable ones: ``core.hybrid.simulate`` forward from the saddle displaced by ``1e-4`` along
    the unstable eigenvector. Stable ones: the slip field backward in time (``solve_ivp``,
    DOP853, rtol 1e-10) from the saddle displaced along the stable eigenvector, until ``z_dot``
    reaches ``V`` or ``|z|`` exceeds ``window``.
    """
    found = _saddle_directions(params)
    if found is None:
        return []
    z_s, v_unstable, v_stable = found
    out = []
    for sign in (1.0, -1.0):
        z0, v0 = z_s + sign * SEPARATRIX_EPS * v_unstable[0], sign * SEPARATRIX_EPS * v_unstable[1]
        tr = hybrid.simulate(hybrid.initial_state(z0, v0, params), tau, params,
                             t_eval=np.arange(0.0, tau, TRAJECTORY_DT))
        out.append({"kind": "unstable", "z": tr.z, "z_dot": tr.z_dot})

    def backward(_t: float, y: np.ndarray) -> list[float]:
        return [-y[1], -slip_acceleration(y[0], y[1], params)]

    def reaches_belt(_t: float, y: np.ndarray) -> float:
        return y[1] - params.V

    def leaves(_t: float, y: np.ndarray) -> float:
        return window - abs(y[0])

    reaches_belt.terminal = True  # type: ignore[attr-defined]
    leaves.terminal = True  # type: ignore[attr-defined]
    for sign in (1.0, -1.0):
        y0 = [z_s + sign * SEPARATRIX_EPS * v_stable[0], sign * SEPARATRIX_EPS * v_stable[1]]
        sol = solve_ivp(backward, (0.0, tau), y0, method="DOP853", rtol=1e-10, atol=1e-12,
                        max_step=TRAJECTORY_DT, events=(reaches_belt, leaves))
        out.append({"kind": "stable", "z": sol.y[0], "z_dot": sol.y[1]})
    return out


def default_starts(params: Params, cycles: dict[str, dict[str, Any] | None]) -> list[tuple[float, float]]:
    """
    Return the portrait's initial conditions ``(z0, z_dot0)``.

    A spread over the plane plus, around each unstable cycle, one start inside it (half its
    reach) and one just outside (1.3 times its reach).
    """
    named = label_equilibria(find_equilibria(params))
    right = named.get("right", named.get("single"))
    starts = [(right.z + 1.8, 0.0), (right.z - 0.25, -0.2), (0.0, -1.0), (right.z + 0.6, -1.6)]
    if "left" in named:
        left = named["left"]
        starts += [(left.z - 1.2, 0.0), (left.z + 0.2, 0.0), (named["saddle"].z + 0.3, 0.0)]
    else:
        starts += [(-1.5, 0.0), (right.z - 2.5, -0.5)]
    for cycle in cycles.values():
        if cycle is None:
            continue
        reach = cycle["z_max"] - cycle["equilibrium_z"]
        starts += [(cycle["equilibrium_z"] + 0.5 * reach, 0.0), (cycle["equilibrium_z"] + 1.3 * reach, 0.0)]
    return starts


def attractor_label(params: Params, attractor: orbits.Orbit) -> str:
    """
    Return a label for a ``find_attractor`` result: the attractor and the equilibrium it belongs to.

    ``stick-slip orbit (right)`` when the orbit encloses that equilibrium (``left``, ``single``
    likewise), ``sink (left)`` etc. for an equilibrium.
    """
    named = label_equilibria(find_equilibria(params))
    spirals = {k: e for k, e in named.items() if k != "saddle"}
    if attractor.attractor is Attractor.STICK_SLIP_ORBIT:
        inside = [k for k, e in spirals.items() if attractor.z_min < e.z < attractor.z_max]
        return f"stick-slip orbit ({inside[0] if inside else 'no spiral inside'})"
    if attractor.attractor is Attractor.EQUILIBRIUM:
        name = min(spirals, key=lambda k: abs(spirals[k].z - attractor.z_min))
        return f"sink ({name})"
    return str(attractor.attractor)


def identify(params: Params, start: tuple[float, float]) -> str:
    """
    Return ``attractor_label`` of the attractor reached from ``start``, or ``not identified``.

    ``find_attractor`` follows the trajectory past transient stick episodes itself; ``not
    identified`` when it reports ``not_converged`` (the summary counts these).
    """
    attractor = orbits.find_attractor(params, start[0], start[1])
    if attractor.attractor is Attractor.NOT_CONVERGED:
        return "not identified"
    return attractor_label(params, attractor)


def _trajectory(params: Params, start: tuple[float, float], tau_end: float) -> dict[str, Any]:
    state = hybrid.initial_state(start[0], start[1], params)
    tr = hybrid.simulate(state, tau_end, params, t_eval=np.arange(0.0, tau_end, TRAJECTORY_DT))
    R = np.array([contact_force(float(z), float(v), params) for z, v in zip(tr.z, tr.z_dot, strict=True)])
    end = identify(params, start)
    return {
        "start": list(start),
        "z": tr.z,
        "z_dot": tr.z_dot,
        "status": tr.status,
        "min_contact_force": float(R.min()),
        "max_abs_z_dot": float(np.abs(tr.z_dot).max()),
        "overshoot_events": sum(ev.phase_after is Phase.OVERSHOOT for ev in tr.events),
        "overshoot_z": [ev.z for ev in tr.events if ev.phase_after is Phase.OVERSHOOT],
        "stick_to_slip_z": [ev.z for ev in tr.events if ev.kind is EventKind.STICK_TO_SLIP],
        "detachment_events": sum(ev.kind is EventKind.DETACHMENT for ev in tr.events),
        "ended": end,
    }


def phase_portrait(case: Case, params: Params, *, tau_end: float = 200.0) -> dict[str, Any]:
    """
    Return the data of one phase portrait (Figs. 5-8) for ``case`` at ``params``.

    Keys: ``figure``, ``regime``, ``params``, ``equilibria`` (``paper.equilibria_table``),
    ``separatrices``, ``trajectories`` (from ``default_starts``, each with its end attractor and
    its minimum contact force), ``orbit`` (one period of the stick-slip attractor from the default
    start, with ``period``), ``orbit_summary`` (``find_attractor``'s numbers plus ``amplitude``),
    ``cycles`` (closed polygons of the unstable cycles), ``cycle_summary`` and ``window``.
    """
    attractor = orbits.find_attractor(params)
    orbit = None
    if attractor.attractor is Attractor.STICK_SLIP_ORBIT:
        orbit = {**stick_slip_orbit_path(params, attractor), "period": attractor.period}
    cycle_data = slip_cycles(params)
    polygons = []
    for name, cycle in cycle_data.items():
        if cycle is not None:
            poly = orbits.cycle_polygon(params, name, orbits.find_slip_cycle(params, name))
            polygons.append({"name": name, "z": np.append(poly[:, 0], poly[0, 0]),
                             "z_dot": np.append(poly[:, 1], poly[0, 1])})
    trajectories = [_trajectory(params, s, tau_end) for s in default_starts(params, cycle_data)]
    eqs = equilibria_table(params)
    z_lo = min([e["z"] for e in eqs] + [t["start"][0] for t in trajectories]) - 0.8
    z_hi = max([e["z"] for e in eqs] + [t["start"][0] for t in trajectories]) + 0.8
    v_lo = min(float(np.min(t["z_dot"])) for t in trajectories) - 0.1
    v_hi = max(float(np.max(t["z_dot"])) for t in trajectories) + 0.1
    return {
        "figure": case.figure,
        "regime": case.regime,
        "params": params.as_dict(),
        "equilibria": eqs,
        "separatrices": separatrices(params),
        "trajectories": trajectories,
        "orbit": orbit,
        "orbit_summary": _orbit_summary(attractor),
        "cycles": polygons,
        "cycle_summary": cycle_data,
        "window": ((z_lo, z_hi), (v_lo, max(v_hi, 2.0 * params.V))),
    }


def trajectory_stats(portrait: dict[str, Any]) -> dict[str, Any]:
    """
    Return the portrait trajectories' margins and ends.

    Min ``R``, max ``|z_dot|``, event counts, the positions where overshoot started
    (``overshoot_z``) and stick ended (``stick_to_slip_z``), and how many trajectories ended on
    each attractor (``ended``).
    """
    trs = portrait["trajectories"]
    return {
        "count": len(trs),
        "min_contact_force": min(t["min_contact_force"] for t in trs),
        "max_abs_z_dot": max(t["max_abs_z_dot"] for t in trs),
        "overshoot_events": int(sum(t["overshoot_events"] for t in trs)),
        "overshoot_z": sorted(z for t in trs for z in t["overshoot_z"]),
        "stick_to_slip_z": sorted(z for t in trs for z in t["stick_to_slip_z"]),
        "detachment_events": int(sum(t["detachment_events"] for t in trs)),
        "ended": dict(Counter(t["ended"] for t in trs)),
    }


def cycle_amplitudes(params: Params, around: str, *, num: int = 24) -> dict[str, Any]:
    """
    Return Fig. 10's branch: the unstable cycle around ``around`` versus ``V`` (``orbits.cycle_branch``).

    Keys: ``V`` and ``amplitude`` (half the z span) and ``z_min``/``z_max`` lists, ``hopf`` (the
    Hopf speed where the branch starts), ``V_end`` and ``end_reason`` (where it stops being slip-only).
    """
    branch = orbits.cycle_branch(params, around, num=num)
    pts = branch.points
    return {
        "V": [p.V for p in pts],
        "amplitude": [0.5 * (p.cycle.z_max - p.cycle.z_min) for p in pts],
        "z_min": [p.cycle.z_min for p in pts],
        "z_max": [p.cycle.z_max for p in pts],
        "hopf": branch.V_hopf,
        "V_end": branch.V_end,
        "end_reason": branch.end_reason,
    }


# core.basins labels -> the names used in the figures and the summary.
BASIN_NAMES = {
    basins.BASIN_LABELS["stick_slip_orbit"]: "stick-slip orbit (right)",
    basins.BASIN_LABELS["right"]: "sink (right)",
    basins.BASIN_LABELS["left"]: "sink (left)",
    basins.BASIN_LABELS["undetermined"]: "undetermined",
}


def basin_codes(params: Params, z: np.ndarray, z_dot: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """
    Return the basin of each start on the grid ``z`` x ``z_dot`` and the labels.

    ``core.basins.basin_map`` (in this process) classifies the starts; the codes, shape
    (len(z_dot), len(z)), index the returned labels (``BASIN_NAMES``: ``stick-slip orbit
    (right)``, ``sink (right)``, ``sink (left)``, ``undetermined``).
    """
    raw = basins.basin_map(params, z, z_dot, processes=1)
    labels = [BASIN_NAMES[k] for k in sorted(BASIN_NAMES, key=lambda k: (k < 0, k))]
    index = {k: labels.index(name) for k, name in BASIN_NAMES.items()}
    codes = np.vectorize(index.__getitem__, otypes=[int])(raw)
    return codes, labels


def basin_shares(codes: np.ndarray, labels: list[str]) -> dict[str, float]:
    """Return the share of the grid that each attractor takes (labels with a nonzero share)."""
    return {label: float(np.mean(codes == k)) for k, label in enumerate(labels) if np.any(codes == k)}

