"""
Basins of attraction: which attractor each start of a grid of initial conditions reaches.

Labels (``BASIN_LABELS``): 0 the stick-slip orbit, 1 the right spiral sink, 2 the left spiral
sink, -1 undetermined within the horizon. ``basin_map`` hands the whole grid to the batch kernel
(``core.batch.find_attractors``: compiled, parallel over cores), which classifies each start as
``orbits.find_attractor`` does: the stick-slip orbit once two consecutive stick episodes leave
the belt at the same point, a sink once the trajectory enters the unstable slip cycle around it
(a planar trajectory cannot cross the cycle) or comes within its radius.

``basin_context`` and ``classify_start`` are the previous method, start by start (a stick onset
from which the slider rides the belt to the orbit's stick-to-slip point; inside a slip cycle;
within 1e-7 of a sink), kept as an independent check of the map (``reference=True`` runs it on
the pure-Python engine, the benchmark's reference).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from bistable_sim.core import batch, hybrid, orbits
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params

BASIN_LABELS: Mapping[str, int] = MappingProxyType({"stick_slip_orbit": 0, "right": 1, "left": 2, "undetermined": -1})
_CHUNK = 200.0
_EXIT_TOL = 1e-8


@dataclass(frozen=True)
class BasinContext:
    """
    The attractors of one parameter set, located once and shared by all starts.

    ``orbit_exit_z`` is the stick-to-slip position of the stick-slip orbit (None if there is
    none); ``sinks`` are ``(label, z)`` of the spiral sinks, ``polygons`` ``(label, ndarray (k, 2))``
    the slip cycles around them.
    """

    params: Params
    orbit_exit_z: float | None
    sinks: tuple[tuple[int, float], ...]
    polygons: tuple[tuple[int, np.ndarray], ...]


def basin_context(params: Params) -> BasinContext:
    """Locate the stick-slip orbit, the sinks and their slip cycles for ``params``."""
    try:
        orbit = orbits.attractor_details(params)
    except orbits.OrbitError:
        orbit = None
    exit_z = orbit.stick_to_slip_z if orbit and orbit.attractor is Attractor.STICK_SLIP_ORBIT else None
    named = orbits._named_equilibria(params)
    names = ["right"] if "right" in named and named.get("left") is named["right"] else ["right", "left"]
    sinks, polygons = [], []
    for name in names:
        eq = named.get(name)
        if eq is None or eq.kind not in ("spiral_sink", "node_sink"):
            continue
        label = BASIN_LABELS[name]
        sinks.append((label, eq.z))
        cycle = orbits.find_slip_cycle(params, name)
        if cycle is not None:
            polygons.append((label, orbits.cycle_polygon(params, name, cycle)))
    return BasinContext(params, exit_z, tuple(sinks), tuple(polygons))


def classify_start(
    ctx: BasinContext, z0: float, z_dot0: float, *, tau_max: float = 3000.0, reference: bool = False
) -> int:
    """
    Return the basin label of the start ``(z0, z_dot0)`` by the previous method (module docstring).

    ``reference``: integrate with the pure-Python engine (``hybrid.simulate_reference``).
    """
    p = ctx.params
    simulate = hybrid.simulate_reference if reference else hybrid.simulate
    field = hybrid._Field(p)
    state = hybrid.initial_state(z0, z_dot0, p)

    def rides_to_orbit(z_onset: float) -> bool:
        if ctx.orbit_exit_z is None or p.V == 0.0:
            return False
        exit_ = field.stick_exit(0.0, z_onset, 1e6)
        return exit_ is not None and abs(z_onset + p.V * exit_[0] - ctx.orbit_exit_z) < _EXIT_TOL

    if state.phase is Phase.STICK and rides_to_orbit(state.z):
        return BASIN_LABELS["stick_slip_orbit"]
    while state.tau < tau_max:
        tr = simulate(state, state.tau + _CHUNK, p, stop_on=(EventKind.STICK_ONSET,))
        if tr.status != "ok":
            return BASIN_LABELS["undetermined"]
        if tr.events and tr.events[-1].kind is EventKind.STICK_ONSET and rides_to_orbit(tr.events[-1].z):
            return BASIN_LABELS["stick_slip_orbit"]
        slip = tr.phase == Phase.SLIP
        for label, poly in ctx.polygons:
            if np.any(orbits.inside_polygon(poly, tr.z[slip], tr.z_dot[slip])):
                return label
        end = tr.final_state
        for label, z_eq in ctx.sinks:
            if math.hypot(end.z - z_eq, end.z_dot) < 1e-7:
                return label
        state = end
    return BASIN_LABELS["undetermined"]


def basin_map(
    params: Params,
    z_grid: Sequence[float] | np.ndarray,
    z_dot_grid: Sequence[float] | np.ndarray,
    *,
    processes: int | None = None,
    tau_max: float = 3000.0,
) -> np.ndarray:
    """
    Return the basin labels of a grid of starts, shape ``(len(z_dot_grid), len(z_grid))``.

    Element ``[i, j]`` is the label (``BASIN_LABELS``) of the start ``(z_grid[j], z_dot_grid[i])``.
    ``processes``: parallel workers of the batch kernel (default: all cores; 1 runs serially).
    """
    z_values = np.asarray(z_grid, dtype=float).ravel()
    z_dots = np.asarray(z_dot_grid, dtype=float).ravel()
    if not (np.all(np.isfinite(z_values)) and np.all(np.isfinite(z_dots))):
        raise ValueError("z_grid and z_dot_grid must be finite")
    if processes is not None and processes < 1:
        raise ValueError(f"processes must be >= 1, got {processes!r}")
    if not (math.isfinite(tau_max) and tau_max > 0.0):
        raise ValueError(f"tau_max must be finite and > 0, got {tau_max!r}")
    starts = np.column_stack([np.tile(z_values, z_dots.size), np.repeat(z_dots, z_values.size)])
    result = batch.find_attractors(params, starts, tau_max=tau_max, workers=processes)
    return labels_of(params, result).reshape(z_dots.size, z_values.size)


def labels_of(params: Params, result: batch.BatchResult) -> np.ndarray:
    """
    Return the basin label (``BASIN_LABELS``) of each start of a ``find_attractors`` result, int64 (N,).

    An equilibrium is named by the sink it is (right, left); a slider held at rest with the belt
    stopped, and every not-converged start, is undetermined.
    """
    labels = np.full(len(result), BASIN_LABELS["undetermined"], dtype=np.int64)
    labels[result.attractor == Attractor.STICK_SLIP_ORBIT.code] = BASIN_LABELS["stick_slip_orbit"]
    named = orbits._named_equilibria(params)
    names = ["right"] if "right" in named and named.get("left") is named["right"] else ["left", "right"]
    eq = result.attractor == Attractor.EQUILIBRIUM.code
    for name in names:
        sink = named.get(name)
        if sink is None:
            continue
        at_sink = eq & (np.abs(result.equilibrium_z - sink.z) <= 1e-9 * (1.0 + abs(sink.z)))
        labels[at_sink] = BASIN_LABELS[name]
    return labels
