"""
Model predictions for a segment and their comparison with what was measured.

A segment's parameters go to the core: ``core.equilibria.find_equilibria`` (equilibria with
their kinds), ``core.orbits.find_attractor`` started from the segment's initial state (the
same computation as ``bistable_model orbit``) and ``core.orbits.find_slip_cycle`` around
every sink (the unstable slip cycle bounding its basin). ``compare`` puts the measured
figures beside the predicted ones with the relative difference ``|m - p| / |p|`` (the
absolute difference where ``p = 0``). All quantities are dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bistable_sim.analysis.series import json_ready
from bistable_sim.analysis.steady import EQUILIBRIUM, SteadyState
from bistable_sim.core import hybrid
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.core.orbits import Orbit, SlipCycle, attractor_details, cycle_polygon, find_slip_cycle
from bistable_sim.core.params import Params

ORBIT_FIELDS = (
    "period", "z_min", "z_max", "z_dot_min", "z_dot_max", "stick_fraction", "stick_onset_z",
    "stick_to_slip_z", "min_contact_force",
)
SINK_KINDS = ("spiral_sink", "node_sink")


@dataclass(frozen=True)
class UnstableCycle:
    """The unstable slip cycle around one sink: its ``around`` label, the sink's ``z`` and the cycle."""

    around: str
    z_equilibrium: float
    cycle: SlipCycle

    def as_dict(self) -> dict[str, Any]:
        """Return ``{"around", "z_equilibrium"}`` followed by the ``SlipCycle``'s keys."""
        return {"around": self.around, "z_equilibrium": self.z_equilibrium, **self.cycle.as_dict()}


@dataclass(frozen=True)
class Prediction:
    """
    What the model predicts for one segment.

    ``attractor`` is ``find_attractor``'s ``Orbit`` (its dict form has the keys of ``bistable_model
    orbit --json``); ``equilibria`` the equilibria as dicts (``Equilibrium.as_dict()`` plus
    ``label``); ``unstable_cycles`` one ``UnstableCycle`` per sink whose slip cycle was found;
    ``message`` notes core trouble.
    """

    attractor: Orbit
    equilibria: list[dict[str, Any]]
    unstable_cycles: list[UnstableCycle] = field(default_factory=list)
    message: str = ""

    def as_dict(self) -> dict[str, Any]:
        """Return the prediction as JSON-ready builtins: the attractor's keys, then the lists."""
        return json_ready({**self.attractor.as_dict(), "equilibria": self.equilibria,
                           "unstable_cycles": [c.as_dict() for c in self.unstable_cycles],
                           "message": self.message})


def predict(params: Params, z0: float, z_dot0: float) -> Prediction:
    """
    Return the model's prediction for a segment run under ``params`` from ``(z0, z_dot0)``.

    When the core cannot classify the start, the attractor is ``not_converged`` and the
    ``message`` says why: that is a result, not a crash.
    """
    eqs = find_equilibria(params)
    labels = {id(eq): name for name, eq in label_equilibria(eqs).items()} if eqs else {}
    equilibria = [{**eq.as_dict(), "label": labels.get(id(eq), "")} for eq in eqs]
    messages = []
    details = attractor_details(params, z0, z_dot0)
    if details.message:
        messages.append(f"find_attractor: {details.message}")
    cycles = []
    for eq in eqs:
        if eq.kind not in SINK_KINDS:
            continue
        label = labels.get(id(eq), "")
        around = "right" if label == "single" else label
        cycle = find_slip_cycle(params, around)
        if cycle is None:
            messages.append(f"no unstable slip cycle found around the {label} sink (z = {eq.z:.6g})")
            continue
        cycles.append(UnstableCycle(around, eq.z, cycle))
    return Prediction(attractor=details.as_orbit(), equilibria=equilibria, unstable_cycles=cycles,
                      message="; ".join(messages))


def cycle_curve(params: Params, cycle: UnstableCycle, *, points: int = 400) -> np.ndarray:
    """Return an unstable slip cycle of ``Prediction.unstable_cycles`` as a closed polygon (points, 2) of (z, z_dot)."""
    return cycle_polygon(params, cycle.around, cycle.cycle, points=points)


def relative_difference(measured: float | None, predicted: float | None) -> float | None:
    """Return ``|m - p| / |p|`` (``|m - p|`` when ``p == 0``), or None if either is missing."""
    if measured is None or predicted is None:
        return None
    if not (math.isfinite(measured) and math.isfinite(predicted)):
        return None
    diff = abs(measured - predicted)
    return diff / abs(predicted) if predicted != 0.0 else diff


def _nearest_sink(equilibria: list[dict[str, Any]], z: float) -> dict[str, Any] | None:
    if not equilibria:
        return None
    return min(equilibria, key=lambda eq: abs(eq["z"] - z))


def compare(measured: SteadyState, prediction: Prediction) -> dict[str, dict[str, float | None]]:
    """
    Set measured figures beside predicted ones.

    Returns ``{name: {"measured", "predicted", "relative_difference"}}`` for the orbit figures
    of ``ORBIT_FIELDS`` and, for a measured equilibrium, its position, damped period and decay
    ratio per cycle against the nearest equilibrium's eigenvalues ``re ± i*im``
    (``2*pi/im`` and ``exp(2*pi*re/im)``).
    """
    rows: dict[str, dict[str, float | None]] = {}

    def put(name: str, m: float | None, p: float | None) -> None:
        m = None if m is None else float(m)
        p = None if p is None or not math.isfinite(float(p)) else float(p)
        rows[name] = {"measured": m, "predicted": p, "relative_difference": relative_difference(m, p)}

    for name in ORBIT_FIELDS:
        put(name, getattr(measured, name), getattr(prediction.attractor, name))
    if measured.attractor == EQUILIBRIUM and measured.z_equilibrium is not None:
        eq = _nearest_sink(prediction.equilibria, measured.z_equilibrium)
        if eq is not None:
            put("z_equilibrium", measured.z_equilibrium, eq["z"])
            re, im = eq["eigenvalues"][0]
            im = abs(im)
            if im > 0.0:
                put("damped_period", measured.damped_period, 2.0 * math.pi / im)
                put("decay_ratio", measured.decay_ratio, math.exp(2.0 * math.pi * re / im))
    return rows


def orbit_curve(params: Params, z0: float, z_dot0: float, period: float, *, samples: int = 400) -> np.ndarray:
    """
    Return one period of the trajectory through ``(z0, z_dot0)`` as an array (samples, 2) of (z, z_dot).

    Used to draw predicted cycles: started on a cycle it traces the cycle exactly.
    """
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be finite and > 0, got {period!r}")
    state = hybrid.initial_state(z0, z_dot0, params)
    taus = np.linspace(0.0, period, samples)
    trajectory = hybrid.simulate(state, period, params, t_eval=taus)
    return np.column_stack([trajectory.z, trajectory.z_dot])
