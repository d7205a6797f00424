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

Nothing is located in ``core.equilibria``: the slip cycles and the attractor engine get the sinks
from the block's vectorised equilibria (``_sink_sites``, ``_engine_sinks``).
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
from bistable_sim.atlas.equilibria import KIND_CODES, SLOTS, BlockEquilibria, find_block_equilibria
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
_COLUMNS = ("zeta", "alpha", "n", "V", "mu_s", "mu_k", "d")
# V-grid points per slip-cycle chain (``_slip_cycles``), counted from grid indices that are multiples of it.
CHAIN_LENGTH = 32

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
    params: Sequence[Params],
    starts: np.ndarray,
    cycles: Mapping[Params, Mapping[str, Any]] | None = None,
    sinks: Mapping[Params, Sequence[batch.Sink]] | None = None,
    polygons: Mapping[Params, Mapping[str, np.ndarray]] | None = None,
) -> dict[str, np.ndarray]:
    """
    Return the attractor reached from each start and its figures; the one call into the engine.

    ``params``: ``m`` points, ``starts``: shape (m, 2) (``z``, ``z_dot``). The engine is
    ``core.batch.find_attractors`` in this process (``workers=1``: the block is already one task
    of the cluster). Returns arrays of shape (m,): its fields, with ``overshoot`` and
    ``detachment`` as int8 1/0 (-1 where not converged), and ``at_rest`` (bool: an equilibrium
    with stick fraction 1, the slider held by static friction with the belt stopped). ``cycles``:
    the points' slip cycles (``_slip_cycles``), passed on so that the engine finds none itself;
    ``sinks``: their sinks (``_engine_sinks``), so that it locates no equilibria either;
    ``polygons``: the cycles' polygons (``_slip_cycles``), so that it traces none.
    """
    result = batch.find_attractors(
        list(params), np.asarray(starts, dtype=float), workers=1, cycles=cycles, sinks=sinks, polygons=polygons
    )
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


def chain_lead(V_values: Sequence[float], start: int) -> tuple[float, ...]:
    """
    Return the grid's ``V`` values from the chain anchor before grid index ``start`` up to it (excluded).

    Slip-cycle chains (``_slip_cycles``) run along ``V`` in runs of ``CHAIN_LENGTH`` grid points
    from indices that are multiples of it; a block that starts between two anchors computes the
    cycles of these points too (and drops them), so each chain is the one a block holding the whole
    ``V`` axis would run: the results do not depend on how the grid is cut into blocks.
    """
    return tuple(float(v) for v in V_values[start - start % CHAIN_LENGTH:start])


def _wanted(count: np.ndarray, sink: np.ndarray) -> dict[str, np.ndarray]:
    """Return, per side, which points have a sink there (a single equilibrium counts as both sides, as in core)."""
    single = count == 1
    any_sink = sink[:, 0] | sink[:, 2]
    return {"left": np.where(single, any_sink, sink[:, 0]), "right": np.where(single, any_sink, sink[:, 2])}


def _sink_sites(eq: BlockEquilibria) -> dict[str, np.ndarray]:
    """
    Return, per side, ``(z, fence)`` rows of each point's sink there (``orbits._sink_setup``'s, from the block's equilibria).

    ``fence``: the saddle's ``z``, or ``z -+ 1e3`` with one equilibrium (or two, exactly at a
    fold), as ``orbits._fence``. Shape (k, 2); rows without a sink there are not used.
    """
    single = eq.count == 1
    z_single = np.where(np.isfinite(eq.z[:, 2]), eq.z[:, 2], eq.z[:, 0])
    saddle = np.isfinite(eq.z[:, 1]) & ~single
    out = {}
    for side, slot, away in (("left", 0, 1e3), ("right", 2, -1e3)):
        z = np.where(single, z_single, eq.z[:, slot])
        out[side] = np.stack([z, np.where(saddle, eq.z[:, 1], z + away)], axis=1)
    return out


def _engine_sinks(params: Sequence[Params], eq: BlockEquilibria) -> dict[Params, list[batch.Sink]]:
    """Return each point's sinks for ``batch.find_attractors(sinks=...)``: ``left`` then ``right``, from the block's equilibria."""
    wanted = _wanted(eq.count, np.isin(eq.kind, _SINKS))
    sites = _sink_sites(eq)
    single = eq.count == 1
    slot_of = {"left": np.where(single & ~np.isfinite(eq.z[:, 0]), 2, 0),
               "right": np.where(single & ~np.isfinite(eq.z[:, 2]), 0, 2)}
    out: dict[Params, list[batch.Sink]] = {}
    for i, p in enumerate(params):
        out[p] = [
            batch.Sink(side, float(sites[side][i, 0]), float(eq.contact_force[i, slot_of[side][i]]),
                       float(sites[side][i, 1]))
            for side in ("left", "right") if wanted[side][i]
        ]
    return out


def _slip_cycles(
    params: Sequence[Params], eq: BlockEquilibria, lead: Sequence[float] = ()
) -> tuple[dict[Params, dict[str, Any]], dict[Params, dict[str, np.ndarray]]]:
    """
    Return ``{params: {"left": cycle | None, "right": ...}}``: the slip cycle around each sink of the block, and their polygons.

    The polygons: ``{params: {name: orbits.cycle_polygon of that cycle}}`` for the cycles found, from
    the turns that measured them (``orbits.find_slip_cycles_and_polygons``, the same arrays).
    ``core.orbits.find_slip_cycles`` (compiled, one call per side for the whole block, ``workers=1``:
    the block is already one task of the cluster), chained along ``V``: the points that share every
    other parameter form a ``V``-line (in increasing ``V``, after the ``lead`` points, see
    ``chain_lead``); it is cut into runs of ``CHAIN_LENGTH`` points from its start, and at each
    point without a sink on that side; in a run each cycle search starts from the previous point's
    amplitude (``chain``). The sinks and their fences are the block's equilibria (``_sink_sites``;
    within a few ulps of ``core.equilibria``'s), and the cycles' finite-difference Floquet
    multiplier is not computed (NaN; the atlas stores none). So each cycle agrees with
    ``find_slip_cycle``'s to the scan's tolerances (amplitude 1e-13 absolute, the no-cycle limit
    1e-10 relative); the results depend on the grid only, not on the block or the worker. A single equilibrium is named ``left`` and ``right``
    alike in ``core.orbits``; both are computed (``core.batch``'s set-up looks up both). These are
    passed on to ``batch.find_attractors(cycles=...)``, which therefore finds none itself.
    """
    k = len(params)
    everyone = list(params)
    wanted = _wanted(eq.count, np.isin(eq.kind, _SINKS))
    sites = _sink_sites(eq)
    if lead:
        lead_params = _lead_params(params, lead)
        if lead_params:
            cols = {name: np.array([getattr(p, name) for p in lead_params], dtype=float) for name in _COLUMNS}
            lead_eq = find_block_equilibria(**cols)
            lead_wanted = _wanted(lead_eq.count, np.isin(lead_eq.kind, _SINKS))
            lead_sites = _sink_sites(lead_eq)
            everyone += lead_params
            wanted = {side: np.concatenate([wanted[side], lead_wanted[side]]) for side in wanted}
            sites = {side: np.concatenate([sites[side], lead_sites[side]]) for side in sites}
    lines: dict[tuple[float, ...], list[int]] = {}
    for i, p in enumerate(everyone):
        lines.setdefault(tuple(v for name, v in p.__dict__.items() if name != "V"), []).append(i)
    cycles: dict[Params, dict[str, Any]] = {p: {} for p in params}
    polygons: dict[Params, dict[str, np.ndarray]] = {p: {} for p in params}
    for around, mask in wanted.items():
        rows: list[int] = []
        runs: list[int] = []
        for members in lines.values():
            members.sort(key=lambda i: everyone[i].V)
            previous = False
            for position, i in enumerate(members):
                if not mask[i]:
                    previous = False
                    continue
                if previous and position % CHAIN_LENGTH:
                    runs[-1] += 1
                else:
                    runs.append(1)
                rows.append(i)
                previous = True
        if not rows:
            continue
        sinks = [(z, fence) for z, fence in sites[around][rows].tolist()]
        found, shapes = orbits.find_slip_cycles_and_polygons(
            [everyone[i] for i in rows], around, chain=runs, sinks=sinks, fd_multiplier=False, workers=1,
            points=batch.POLYGON_POINTS,
        )
        for i, (cycle, _reason), shape in zip(rows, found, shapes, strict=True):
            if i < k:
                cycles[everyone[i]][around] = cycle
                if shape is not None:
                    polygons[everyone[i]][around] = shape
    return cycles, polygons


def _lead_params(params: Sequence[Params], lead: Sequence[float]) -> list[Params]:
    """Return the points of every ``V``-line of ``params`` at the ``lead`` speeds (validated once each)."""
    for v in lead:
        check_value("V", v)
    lines = {}
    for p in params:
        lines.setdefault(tuple(v for name, v in p.__dict__.items() if name != "V"), p)
    out = []
    for p in lines.values():
        for v in lead:
            q = object.__new__(Params)
            q.__dict__.update(p.__dict__)
            q.__dict__["V"] = float(v)
            out.append(q)
    return out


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


def compute_block(
    points: Mapping[str, np.ndarray], base: Params, *, attractors: bool = True, lead: Sequence[float] = ()
) -> BlockResult:
    """
    Compute every figure of a block of grid points.

    ``points``: ``{parameter name: values}``, each shape (k,), the grid coordinates of the block's
    points (C order); ``base``: the other parameters. ``attractors=False`` leaves the starts'
    figures undefined (regime ``not_computed``): equilibria, Hopf status and cycles only.
    ``lead``: the grid's ``V`` values before the block's back to a slip-cycle chain's start
    (``chain_lead``; empty: the block's ``V``-lines start chains).
    """
    return _compute(_params_list(points, base), attractors, lead)


def _compute(params: list[Params], attractors: bool, lead: Sequence[float] = ()) -> BlockResult:
    k = len(params)
    cols = {name: np.array([getattr(p, name) for p in params], dtype=float) for name in _COLUMNS}
    eq = find_block_equilibria(**cols)
    hopf_V, hopf_crit = _hopf_columns(params, eq.z, eq.count)
    sink = np.isin(eq.kind, _SINKS)
    cycles, polygons = _slip_cycles(params, eq, lead)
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
            [p for p in params for _ in STARTS], np.stack([start_z.ravel(), start_z_dot.ravel()], axis=1), cycles,
            _engine_sinks(params, eq), polygons,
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
