"""
Every figure of a block of grid points: equilibria, Hopf status, slip cycles, attractors, regime.

Per point (dimensionless, as in ``core``):

* the equilibria in the slots ``left``/``saddle``/``right`` (``atlas.equilibria``, vectorised over
  the block): position, kind, contact force ``R``, the eigenvalue with the larger real part;
* the Hopf status of each spiral: the Hopf speed ``hopf_V`` of its branch nearest the point's
  ``V`` (``core.bifurcation.find_hopf`` over ``V`` in [0.01, 5] at the point's other parameters,
  its scan vectorised by ``atlas.hopf``; NaN if none) and its criticality;
* the unstable slip cycle around each sink (``core.orbits.find_slip_cycles``, compiled): its amplitude, half
  its z span (as in the paper's Fig. 10), NaN where there is none;
* from each documented start (``STARTS``) the attractor reached and its figures.

Starts (``STARTS``, the store's ``start`` coordinate), all at rest (``z_dot = 0``):

* ``right``: ``z_R + 0.05 + 1.25*(z_max of R's slip cycle - z_R)`` with ``R`` the right (or single)
  equilibrium, the cycle term 0 when it has none: exactly ``core.orbits.default_start``, i.e. what
  ``bistable_model orbit`` starts from;
* ``left``: the mirror image at the left (or single) equilibrium,
  ``z_L - 0.05 - 1.25*(z_L - z_min of L's slip cycle)``;
* ``far``: ``z = -B`` with ``B = alpha + mu(V)*(n + 1) + 1``, the bound beyond which there is no
  equilibrium: a large excursion left of everything.

``attractors_from_starts`` is the one place that runs the attractor engine,
``core.batch.find_attractors`` (all starts of the block in one call), so the engine behind that
interface (per-start ``orbits.attractor_details`` today, the compiled kernel next) can change
without touching the rest.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from bistable_sim.atlas import hopf as atlas_hopf
from bistable_sim.atlas.equilibria import KIND_CODES, SLOTS, find_block_equilibria
from bistable_sim.atlas.regimes import Regime, classify_regimes
from bistable_sim.core import batch, orbits
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params, check_value

STARTS = ("right", "left", "far")
START_OFFSET = 0.05
CYCLE_MARGIN = 1.25
ENGINE = "core.batch.find_attractors"
STARTS_DOC = (
    "all at rest (z_dot = 0). right: z_R + 0.05 + 1.25*(z_max of the slip cycle around R - z_R), R the right "
    "(or single) equilibrium, the cycle term 0 without a cycle (= core.orbits.default_start, the start of "
    "bistable_model orbit); left: the mirror image at the left (or single) equilibrium, "
    "z_L - 0.05 - 1.25*(z_L - z_min of its cycle); far: z = -(alpha + mu(V)*(n + 1) + 1), left of every equilibrium"
)
HOPF_CRITICALITY = ("subcritical", "supercritical", "degenerate")  # codes 0, 1, 2; -1: no Hopf point
_SINKS = (KIND_CODES["spiral_sink"], KIND_CODES["node_sink"])

# The engine's per-start fields (``core.batch.BatchResult``) under their store names.
_STORE_NAMES = {"equilibrium_z": "attractor_equilibrium_z"}
ENGINE_FIELDS = tuple(f.name for f in fields(batch.BatchResult))
# Per-start figures copied from the engine's result (float, NaN where not defined).
ORBIT_FIGURES = tuple(name for name in batch.FLOAT_FIELDS if name not in _STORE_NAMES)


@dataclass(frozen=True)
class BlockResult:
    """
    Results of ``k`` points.

    Shapes: (k,) per point, (k, 3) per equilibrium slot (``SLOTS``), (k, 3) per start
    (``STARTS``). Integer codes use -1 for "absent / not defined".
    """

    equilibrium_count: np.ndarray
    equilibrium_z: np.ndarray
    equilibrium_kind: np.ndarray
    equilibrium_contact_force: np.ndarray
    eigenvalue_real: np.ndarray
    eigenvalue_imag: np.ndarray
    hopf_V: np.ndarray  # noqa: N815 (the paper's V)
    hopf_criticality: np.ndarray
    cycle_amplitude: np.ndarray
    start_z: np.ndarray
    start_z_dot: np.ndarray
    attractor: np.ndarray
    period: np.ndarray
    stick_fraction: np.ndarray
    z_min: np.ndarray
    z_max: np.ndarray
    z_dot_min: np.ndarray
    z_dot_max: np.ndarray
    min_contact_force: np.ndarray
    overshoot: np.ndarray
    detachment: np.ndarray
    attractor_equilibrium_z: np.ndarray
    events: np.ndarray
    status: np.ndarray
    regime: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        """Return ``{variable name: array}``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


# name -> (extra dimension or None, dtype, attributes). The store's data variables, in order.
VARIABLES: dict[str, tuple[str | None, str, dict[str, Any]]] = {
    "equilibrium_count": (None, "int8", {"long_name": "number of equilibria (1 or 3; 2 exactly at a fold)"}),
    "equilibrium_z": ("equilibrium", "float64", {"long_name": "equilibrium position z (dimensionless)"}),
    "equilibrium_kind": ("equilibrium", "int8", {"long_name": "kind of the equilibrium"}),
    "equilibrium_contact_force": ("equilibrium", "float64", {"long_name": "contact force R at the equilibrium"}),
    "eigenvalue_real": ("equilibrium", "float64", {"long_name": "real part of the eigenvalue with the larger real part"}),
    "eigenvalue_imag": ("equilibrium", "float64", {"long_name": "imaginary part of that eigenvalue (>= 0)"}),
    "hopf_V": ("equilibrium", "float64", {"long_name": "Hopf speed of this spiral's branch nearest the point's V"}),
    "hopf_criticality": ("equilibrium", "int8", {"long_name": "criticality of that Hopf point"}),
    "cycle_amplitude": ("equilibrium", "float64", {"long_name": "half z span of the unstable slip cycle around the sink"}),
    "start_z": ("start", "float64", {"long_name": "start position z"}),
    "start_z_dot": ("start", "float64", {"long_name": "start velocity z_dot"}),
    "attractor": ("start", "int8", {"long_name": "attractor reached from the start"}),
    "period": ("start", "float64", {"long_name": "period of the attracting orbit (tau)"}),
    "stick_fraction": ("start", "float64", {"long_name": "fraction of the period spent sticking"}),
    "z_min": ("start", "float64", {"long_name": "smallest z on the attractor"}),
    "z_max": ("start", "float64", {"long_name": "largest z on the attractor"}),
    "z_dot_min": ("start", "float64", {"long_name": "smallest z_dot on the attractor"}),
    "z_dot_max": ("start", "float64", {"long_name": "largest z_dot on the attractor"}),
    "min_contact_force": ("start", "float64", {"long_name": "smallest contact force R on the attractor"}),
    "overshoot": ("start", "int8", {"long_name": "the attractor overshoots the belt (z_dot > V)"}),
    "detachment": ("start", "int8", {"long_name": "the attractor loses contact (min R <= 0)"}),
    "attractor_equilibrium_z": ("start", "float64", {"long_name": "z of the equilibrium reached (NaN otherwise)"}),
    "events": ("start", "int32", {"long_name": "phase-transition events along one period (-1: not converged)"}),
    "status": ("start", "int8", {"long_name": "why the start was or was not classified (core.batch.BatchStatus)"}),
    "regime": (None, "int8", {"long_name": "regime: which attractors coexist"}),
}


def _params_list(points: Mapping[str, np.ndarray], base: Params) -> list[Params]:
    """
    Return ``[base.replace(name=points[name][i], ...) for each point i]``, validated once per distinct value.

    ``Params.replace`` validates every field of every point (~65 us each, a fair part of the
    per-point budget); here each distinct value of a column is checked (``check_value``) and
    ``mu_k <= mu_s`` over the columns, then the instances are filled in directly: equal (and
    hashing equal) to what ``replace`` makes.
    """
    names = list(points)
    k = len(next(iter(points.values()))) if points else 0
    cols = {name: np.asarray(points[name], dtype=float).tolist() for name in names}
    for name in names:
        for value in set(cols[name]):
            check_value(name, value)
    mu_k = np.array(cols.get("mu_k", [base.mu_k] * k))
    mu_s = np.array(cols.get("mu_s", [base.mu_s] * k))
    bad = np.flatnonzero(mu_k > mu_s)
    if bad.size:
        i = int(bad[0])
        base.replace(**{name: cols[name][i] for name in names})  # raises replace's error
    fields = dict(base.__dict__)
    out = []
    for i in range(k):
        p = object.__new__(Params)
        p.__dict__.update(fields)
        p.__dict__.update({name: cols[name][i] for name in names})
        out.append(p)
    return out


def attractors_from_starts(
    params: Sequence[Params], starts: np.ndarray, cycles: Mapping[Params, Mapping[str, Any]] | None = None
) -> dict[str, np.ndarray]:
    """
    Return the attractor reached from each start and its figures; the one call into the engine.

    ``params``: ``m`` points, ``starts``: shape (m, 2) (``z``, ``z_dot``). The engine is
    ``core.batch.find_attractors`` in this process (``workers=1``: the block is already one task
    of the cluster). Returns arrays of shape (m,): its fields, with ``overshoot`` and
    ``detachment`` as int8 1/0 (-1 where not converged), and ``at_rest`` (bool: an equilibrium
    with stick fraction 1, the slider held by static friction with the belt stopped). ``cycles``:
    the points' slip cycles (``_slip_cycles``), passed on so that the engine finds none itself.
    """
    result = batch.find_attractors(list(params), np.asarray(starts, dtype=float), workers=1, cycles=cycles)
    out = result.as_dict()
    failed = out["attractor"] == Attractor.NOT_CONVERGED.code
    for key, value in out.items():
        dtype = VARIABLES[_STORE_NAMES.get(key, key)][1]
        if value.dtype == bool:  # a flag: 1/0, -1 where not converged
            value = np.where(failed, -1, value.astype(dtype))
        out[key] = value.astype(dtype)
    out["at_rest"] = (out["attractor"] == Attractor.EQUILIBRIUM.code) & (out["stick_fraction"] == 1.0)
    return out


def _not_computed(k: int) -> dict[str, np.ndarray]:
    """Return the engine's fields for ``k`` points with no attractors computed: NaN, or -1 for integer codes."""
    out = {}
    for name in ENGINE_FIELDS:
        dtype = np.dtype(VARIABLES[_STORE_NAMES.get(name, name)][1])
        out[name] = np.full((k, len(STARTS)), np.nan if dtype.kind == "f" else -1, dtype=dtype)
    return out


def _slip_cycles(params: Sequence[Params], count: np.ndarray, sink: np.ndarray) -> dict[Params, dict[str, Any]]:
    """
    Return ``{params: {"left": cycle | None, "right": ...}}``: the slip cycle around each sink of the block.

    ``core.orbits.find_slip_cycles`` (compiled, one call per side for the whole block, ``workers=1``:
    the block is already one task of the cluster), without neighbour hints, so each cycle is
    ``find_slip_cycle``'s to the bit. A single equilibrium is named ``left`` and ``right`` alike in
    ``core.orbits``; both are computed (``core.batch``'s set-up looks up both). These are passed on
    to ``batch.find_attractors(cycles=...)``, which therefore finds none itself.
    """
    wanted: dict[str, list[int]] = {"left": [], "right": []}
    for i in range(len(params)):
        if count[i] == 1:
            if sink[i, 0] or sink[i, 2]:
                wanted["left"].append(i)
                wanted["right"].append(i)
            continue
        if sink[i, 0]:
            wanted["left"].append(i)
        if sink[i, 2]:
            wanted["right"].append(i)
    cycles: dict[Params, dict[str, Any]] = {p: {} for p in params}
    for around, rows in wanted.items():
        if not rows:
            continue
        found = orbits.find_slip_cycles([params[i] for i in rows], around, workers=1)
        for i, (cycle, _reason) in zip(rows, found, strict=True):
            cycles[params[i]][around] = cycle
    return cycles


def _hopf_columns(params: Sequence[Params], eqs_z: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``hopf_V`` (float) and ``hopf_criticality`` (int8), shape (k, 3), computed once per V-line."""
    k = len(params)
    hopf_V = np.full((k, 3), np.nan)
    crit = np.full((k, 3), -1, dtype=np.int8)
    # The Hopf points depend on every parameter but V: one key per distinct rest.
    keys: list[Params] = []
    unique: dict[tuple[float, ...], Params] = {}
    for p in params:
        rest = tuple(v for name, v in p.__dict__.items() if name != "V")
        if rest not in unique:
            unique[rest] = p.replace(V=0.0)
        keys.append(unique[rest])
    found = dict(zip(unique.values(), atlas_hopf.find_hopf_many(list(unique.values())), strict=True))
    for i, p in enumerate(params):
        for point in found[keys[i]]:
            if point.equilibrium == "single":
                if count[i] != 1:
                    continue
                slot = 2 if np.isfinite(eqs_z[i, 2]) else 0
            else:
                slot = SLOTS.index(point.equilibrium)
            if not np.isfinite(eqs_z[i, slot]):
                continue
            if math.isnan(hopf_V[i, slot]) or abs(point.V - p.V) < abs(hopf_V[i, slot] - p.V):
                hopf_V[i, slot] = point.V
                crit[i, slot] = HOPF_CRITICALITY.index(point.criticality)
    return hopf_V, crit


def compute_block(points: Mapping[str, np.ndarray], base: Params, *, attractors: bool = True) -> BlockResult:
    """
    Compute every figure of a block of grid points.

    ``points``: ``{parameter name: values}``, each shape (k,), the grid coordinates of the block's
    points (C order); ``base``: the other parameters. ``attractors=False`` leaves the starts'
    figures undefined (regime ``not_computed``): equilibria, Hopf status and cycles only.
    """
    return _compute(_params_list(points, base), attractors)


def _compute(params: list[Params], attractors: bool) -> BlockResult:
    k = len(params)
    cols = {name: np.array([getattr(p, name) for p in params], dtype=float)
            for name in ("zeta", "alpha", "n", "V", "mu_s", "mu_k", "d")}
    eq = find_block_equilibria(**cols)
    hopf_V, hopf_crit = _hopf_columns(params, eq.z, eq.count)
    sink = np.isin(eq.kind, _SINKS)
    cycles = _slip_cycles(params, eq.count, sink)
    cycle_amplitude = np.full((k, 3), np.nan)
    reach_right = np.zeros(k)
    reach_left = np.zeros(k)
    for i, p in enumerate(params):
        for slot in (0, 2):
            if not sink[i, slot]:
                continue
            # core.orbits names a single equilibrium "right" and "left" alike.
            around = "left" if slot == 0 and eq.count[i] != 1 else "right"
            cycle = cycles[p][around]
            if cycle is None:
                continue
            cycle_amplitude[i, slot] = 0.5 * (cycle.z_max - cycle.z_min)
            if slot == 2:
                reach_right[i] = cycle.z_max - eq.z[i, 2]
            else:
                reach_left[i] = eq.z[i, 0] - cycle.z_min
    single = eq.count == 1
    z_single = np.where(np.isfinite(eq.z[:, 2]), eq.z[:, 2], eq.z[:, 0])
    z_right = np.where(single, z_single, eq.z[:, 2])
    z_left = np.where(single, z_single, eq.z[:, 0])
    if np.any(single):
        # A single equilibrium's cycle reach serves both starts.
        reach = np.where(single, reach_right + reach_left, 0.0)
        reach_right = np.where(single, reach, reach_right)
        reach_left = np.where(single, reach, reach_left)
    mu0 = cols["mu_k"] + (cols["mu_s"] - cols["mu_k"]) * np.exp(-cols["d"] * np.abs(cols["V"]))
    bound = cols["alpha"] + mu0 * (cols["n"] + 1.0) + 1.0
    start_z = np.stack([
        z_right + (START_OFFSET + CYCLE_MARGIN * reach_right),
        z_left - (START_OFFSET + CYCLE_MARGIN * reach_left),
        -bound,
    ], axis=1)
    start_z_dot = np.zeros((k, 3))
    figures: dict[str, np.ndarray]
    if attractors:
        flat = attractors_from_starts(
            [p for p in params for _ in STARTS], np.stack([start_z.ravel(), start_z_dot.ravel()], axis=1), cycles
        )
        figures = {key: value.reshape(k, len(STARTS)) for key, value in flat.items()}
        regime = classify_regimes(
            figures["attractor"], sink[:, 2], sink[:, 0] & ~single, single & (sink[:, 0] | sink[:, 2]),
            np.any(figures["at_rest"], axis=1),
        )
    else:
        figures = _not_computed(k)
        regime = np.full(k, Regime.NOT_COMPUTED.code, dtype=np.int8)
    return BlockResult(
        equilibrium_count=eq.count,
        equilibrium_z=eq.z,
        equilibrium_kind=eq.kind,
        equilibrium_contact_force=eq.contact_force,
        eigenvalue_real=eq.eig_real,
        eigenvalue_imag=eq.eig_imag,
        hopf_V=hopf_V,
        hopf_criticality=hopf_crit,
        cycle_amplitude=cycle_amplitude,
        start_z=start_z,
        start_z_dot=start_z_dot,
        **{_STORE_NAMES.get(name, name): figures[name] for name in ENGINE_FIELDS},
        regime=regime,
    )
