"""
Many starts (and parameter sets) integrated to their attractors in one call: ``find_attractors``.

All quantities are dimensionless. This is the entry point of basin maps (``core.basins``) and
parameter atlases: ``N`` starts ``(z0, z_dot0)``, each with its own parameter set or one shared,
are followed to the attractor ``core.orbits.find_attractor`` would report for them, and the
results come back as arrays of shape ``(N,)`` in a frozen ``BatchResult``.

Classification is ``orbits.attractor_details``'s, start for start (the same labels): the
trajectory is followed in chunks of ``tau = 200`` until its stick episodes settle (two
consecutive ones leave the belt at the same point: the stick-slip orbit), it enters the unstable
slip cycle around a sink or comes within the sink's radius (the equilibrium), or the horizon
``tau_max`` passes (not converged). The orbit of each parameter set is measured once
(``orbits.stick_slip_orbit``'s figures, compiled: ``batch_kernel.measure_orbits``, the same bits)
and shared by all starts that reach it.

Result arrays (``BatchResult``), one element per start:

``attractor`` int8
    ``core.attractors.Attractor`` code: 0 not_converged, 1 equilibrium, 2 stick_slip_orbit
    (3 slip_limit_cycle is not produced: no stable slip-only cycle is looked for).
``period``, ``stick_fraction``
    of the stick-slip orbit; NaN for an equilibrium (``stick_fraction`` 0, or 1 for a slider
    held at rest with the belt stopped) and where not converged.
``z_min``, ``z_max``, ``z_dot_min``, ``z_dot_max``, ``min_contact_force``
    ranges over the attractor (for an equilibrium ``z_min = z_max = equilibrium_z``,
    ``z_dot`` 0, the contact force there); NaN where not converged.
``equilibrium_z``
    the equilibrium's z (NaN unless ``attractor`` is equilibrium).
``overshoot``, ``detachment`` bool
    whether overshoot (``z_dot > V``) / loss of contact (``R <= 0``) occurs on the attractor.
``events`` int64
    phase-transition events along one period of the attractor (0 for an equilibrium, -1 where
    not converged).
``status`` int8 (``BatchStatus``)
    0 ok; 1 horizon: nothing identified within ``tau_max``; 2 integration: the integrator
    stopped (event limit or step failure); 3 multi_stick: the stick episodes cycle through
    several hold intervals (a multi-stick orbit, not located); 4 orbit: the fixed point of the
    onset map was not found. ``attractor`` is not_converged exactly where ``status != 0``.

``BatchResult.as_dict()`` returns the arrays by name (for ``xarray.Dataset`` / Zarr).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import multiprocessing
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params

if TYPE_CHECKING:
    from bistable_sim.core import orbits

DEFAULT_TAU_MAX = 30000.0


class BatchStatus(IntEnum):
    """Why a start was or was not classified (``BatchResult.status``)."""

    OK = 0
    HORIZON = 1
    INTEGRATION = 2
    MULTI_STICK = 3
    ORBIT = 4


@dataclass(frozen=True)
class BatchResult:
    """The attractor of each start: arrays of shape ``(N,)`` (see the module docstring)."""

    attractor: np.ndarray
    period: np.ndarray
    stick_fraction: np.ndarray
    z_min: np.ndarray
    z_max: np.ndarray
    z_dot_min: np.ndarray
    z_dot_max: np.ndarray
    min_contact_force: np.ndarray
    equilibrium_z: np.ndarray
    overshoot: np.ndarray
    detachment: np.ndarray
    events: np.ndarray
    status: np.ndarray

    def __len__(self) -> int:
        return int(self.attractor.shape[0])

    def as_dict(self) -> dict[str, np.ndarray]:
        """Return the arrays by field name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


FLOAT_FIELDS = (
    "period", "stick_fraction", "z_min", "z_max", "z_dot_min", "z_dot_max",
    "min_contact_force", "equilibrium_z",
)


def _empty(n: int) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {name: np.full(n, np.nan) for name in FLOAT_FIELDS}
    out["attractor"] = np.zeros(n, dtype=np.int8)
    out["overshoot"] = np.zeros(n, dtype=bool)
    out["detachment"] = np.zeros(n, dtype=bool)
    out["events"] = np.full(n, -1, dtype=np.int64)
    out["status"] = np.zeros(n, dtype=np.int8)
    return out


def _as_params(params: Params | Sequence[Params], n: int) -> list[Params]:
    if isinstance(params, Params):
        return [params] * n
    plist = list(params)
    if len(plist) != n:
        raise ValueError(f"params must be one Params or {n} of them (one per start), got {len(plist)}")
    for k, p in enumerate(plist):
        if not isinstance(p, Params):
            raise ValueError(f"params[{k}] must be a Params, got {type(p).__name__}")
    return plist


def _as_starts(starts: Any) -> np.ndarray:
    arr = np.asarray(starts, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"starts must have shape (N, 2) (z0, z_dot0), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("starts must be finite")
    return arr


def _status_of(message: str) -> BatchStatus:
    if message.startswith("integration stopped"):
        return BatchStatus.INTEGRATION
    if message.startswith("the stick episodes cycle"):
        return BatchStatus.MULTI_STICK
    if message.startswith("no attractor identified"):
        return BatchStatus.HORIZON
    return BatchStatus.ORBIT


def _row_from_details(d: orbits.AttractorDetails | orbits.StickSlipOrbit, p: Params) -> dict[str, Any]:
    """Return one start's result fields from ``orbits.attractor_details`` (or ``stick_slip_orbit``)."""
    kind = Attractor(d.attractor)
    row: dict[str, Any] = {name: math.nan for name in FLOAT_FIELDS}
    row.update(attractor=kind.code, overshoot=False, detachment=False, events=-1, status=BatchStatus.OK)
    if kind is Attractor.NOT_CONVERGED:
        row["status"] = _status_of(getattr(d, "message", ""))  # only attractor_details is ever not converged
        return row
    for key in ("z_min", "z_max", "z_dot_min", "z_dot_max", "min_contact_force", "stick_fraction"):
        row[key] = float(getattr(d, key))
    row["overshoot"] = bool(d.overshoot)
    row["detachment"] = bool(d.min_contact_force <= 0.0)
    if kind is Attractor.EQUILIBRIUM:
        row["equilibrium_z"] = float(d.z_min)
        row["events"] = 0
        row["period"] = math.nan
    else:
        row["period"] = float(d.period)
        row["events"] = len(d.events)
        row["detachment"] = row["detachment"] or "DETACHMENT" in d.events
    return row


def _reference_rows(args: tuple[list[Params], np.ndarray, float]) -> list[dict[str, Any]]:
    from bistable_sim.core import orbits

    plist, starts, tau_max = args
    return [
        _row_from_details(orbits.attractor_details(p, float(z0), float(v0), tau_max=tau_max), p)
        for p, (z0, v0) in zip(plist, starts, strict=True)
    ]


def _collect(rows: list[dict[str, Any]]) -> BatchResult:
    out = _empty(len(rows))
    for k, row in enumerate(rows):
        for key, value in row.items():
            out[key][k] = value
    return BatchResult(**out)


def find_attractors_reference(
    params: Params | Sequence[Params],
    starts: Any,
    *,
    tau_max: float = DEFAULT_TAU_MAX,
    workers: int | None = 1,
) -> BatchResult:
    """
    Return ``find_attractors``'s result computed start by start with ``orbits.attractor_details``.

    The reference the batch kernel is tested against (and the basins benchmark's "previous
    engine"); ``workers`` processes share the starts (default 1: this process).
    """
    arr = _as_starts(starts)
    plist = _as_params(params, arr.shape[0])
    _check_tau_max(tau_max)
    n = arr.shape[0]
    nw = max(1, min(workers or os.cpu_count() or 1, n))
    if nw == 1 or n < 2:
        return _collect(_reference_rows((plist, arr, tau_max)))
    bounds = np.linspace(0, n, nw * 4 + 1).astype(int)
    tasks = [(plist[a:b], arr[a:b], tau_max) for a, b in itertools.pairwise(bounds) if b > a]
    with multiprocessing.get_context("spawn").Pool(nw) as pool:
        parts = pool.map(_reference_rows, tasks, chunksize=1)
    return _collect([row for part in parts for row in part])


def _check_tau_max(tau_max: float) -> None:
    if not (math.isfinite(tau_max) and tau_max > 0.0):
        raise ValueError(f"tau_max must be finite and > 0, got {tau_max!r}")


@dataclass(frozen=True)
class Sink:
    """
    A sink (stable equilibrium) of one parameter set as its caller located it (``find_attractors(sinks=...)``).

    ``name``: ``left`` or ``right`` (a single equilibrium is both, as in ``core.orbits``: pass it
    twice, once by each name); ``z`` and ``contact_force``: the equilibrium's position and contact
    force ``R``; ``fence``: the z its slip cycle's turn must not cross, the saddle's z or, with one
    equilibrium, ``z - 1e3`` for ``right`` and ``z + 1e3`` for ``left`` (``orbits._fence``; the
    ``fence`` of ``orbits.find_slip_cycles(sinks=...)``).
    """

    name: str
    z: float
    contact_force: float
    fence: float


@dataclass(frozen=True)
class _Sink:
    """A sink of one parameter set as the kernel sees it (``orbits.attractor_details``'s set-up)."""

    z: float
    radius: float  # within this distance the linearisation decides
    contact_force: float
    cycle_z_max: float  # of the unstable slip cycle around it; NaN: none
    fence: float  # the z its cycle's turn must not cross (``orbits._fence``)
    polygon: np.ndarray | None = dataclasses.field(default=None, compare=False, repr=False)  # the cycle's, if given


@functools.lru_cache(maxsize=64)
def _cached_sinks(p: Params) -> tuple[_Sink, ...]:
    return _locate_sinks(p, None)


def _sinks(
    p: Params,
    cycles: Mapping[str, Any] | None = None,
    given: Sequence[Sink] | None = None,
    polygons: Mapping[str, np.ndarray] | None = None,
) -> tuple[_Sink, ...]:
    """
    Return the sinks of ``p`` as the kernel sees them; ``cycles``: its slip cycles by name, precomputed.

    ``given``: its sinks as the caller located them (``Sink``, in the order ``left``, ``right``),
    else those of ``orbits._named_equilibria`` (in its order). Without ``cycles`` the slip cycles
    are located here (``orbits.find_slip_cycle``) and, for core's sinks, the result is cached per
    parameter set (the last 64). ``polygons``: the cycles' ``orbits.cycle_polygon`` by name, given.
    """
    if given is not None:
        return _sinks_of(p, [(s.name, s.z, s.contact_force, s.fence) for s in given], cycles, polygons)
    if cycles is None:
        return _cached_sinks(p)
    return _locate_sinks(p, cycles, polygons)


def _locate_sinks(
    p: Params, cycles: Mapping[str, Any] | None, polygons: Mapping[str, np.ndarray] | None = None
) -> tuple[_Sink, ...]:
    from bistable_sim.core import orbits

    named = orbits._named_equilibria(p)
    found = [
        (name, eq.z, eq.contact_force, orbits._fence(named, name))
        for name, eq in named.items()
        if eq.kind in ("spiral_sink", "node_sink")
    ]
    return _sinks_of(p, found, cycles, polygons)


def _sinks_of(
    p: Params,
    found: Sequence[tuple[str, float, float, float]],
    cycles: Mapping[str, Any] | None,
    polygons: Mapping[str, np.ndarray] | None = None,
) -> tuple[_Sink, ...]:
    """
    Return ``_Sink``s of ``(name, z, contact force, fence)``: ``orbits.attractor_details``'s radius and cycle of each.

    ``polygons``: given cycle polygons by name (``_Sink.polygon``; kept only where there is a cycle).
    """
    from bistable_sim.core import orbits

    out = []
    for name, z, contact_force, fence in found:
        cycle = orbits._cycle_of(p, name, cycles)
        radius = orbits._SINK_RADIUS
        z_max = math.nan
        if cycle is not None:
            z_max = cycle.z_max
            radius = min(orbits._SINK_RADIUS, 0.1 * (cycle.z_max - z))
        polygon = polygons.get(name) if polygons and cycle is not None else None
        out.append(_Sink(z, radius, contact_force, z_max, fence, polygon))
    return tuple(out)


POLYGON_POINTS = 400  # orbits.cycle_polygon's


def _block_arrays(unique: Sequence[Params], sinks: Sequence[tuple[_Sink, ...]]) -> tuple[np.ndarray, ...]:
    """
    Return the per-parameter-set arrays of ``batch_kernel.classify`` for ``unique``, padded to common sizes.

    One compiled call each for the stick exit windows of all sets (``stick_windows.window_arrays_many``,
    row for row ``hybrid._window_arrays``) and for the cycle polygons of all their sinks
    (``slip_kernel.polygons``, each ``orbits.cycle_polygon``; a sink's ``polygon`` when given), each
    polygon followed by its bounding box (``batch_kernel.inside_polygon``); then the sinks' fences and each set's ``slip_kernel.param_vector``
    (``batch_kernel.trapped``).
    """
    from bistable_sim.core import slip_kernel, stick_windows

    M = len(unique)
    prms = np.array([[p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d] for p in unique], dtype=float)
    wss, wes, wns = stick_windows.window_arrays_many(prms)
    S = max([1] + [len(s) for s in sinks])
    sink_zs = np.zeros((M, S))
    sink_rs = np.zeros((M, S))
    sink_fs = np.zeros((M, S))
    n_sinks = np.array([len(s) for s in sinks], dtype=np.int64)
    where = []
    for j, set_sinks in enumerate(sinks):
        for k, sink in enumerate(set_sinks):
            sink_zs[j, k] = sink.z
            sink_rs[j, k] = sink.radius
            sink_fs[j, k] = sink.fence
            if not math.isnan(sink.cycle_z_max):
                where.append((j, k))
    kss = np.array([slip_kernel.param_vector(p) for p in unique]).reshape(M, slip_kernel.K_SIZE)
    points = POLYGON_POINTS if where else 0
    polys = np.zeros((M, S, points + 2, 2))
    poly_ns = np.zeros((M, S), dtype=np.int64)
    if where:
        jj, kk = (np.array(c, dtype=np.int64) for c in zip(*where, strict=True))
        shapes = np.empty((len(where), points, 2))
        todo = []
        for row, (j, k) in enumerate(where):
            given = sinks[j][k].polygon
            if given is None:
                todo.append(row)
            else:
                shapes[row] = given
        if todo:
            z_maxs = np.array([sinks[where[row][0]][where[row][1]].cycle_z_max for row in todo])
            fences = np.array([sinks[where[row][0]][where[row][1]].fence for row in todo])
            shapes[todo] = slip_kernel.polygons(z_maxs, fences, slip_kernel.TAU_MAX, kss[jj[todo]], points)
        polys[jj, kk, :points] = shapes
        polys[jj, kk, points, 0] = shapes[:, :, 0].min(axis=1)
        polys[jj, kk, points, 1] = shapes[:, :, 0].max(axis=1)
        polys[jj, kk, points + 1, 0] = shapes[:, :, 1].min(axis=1)
        polys[jj, kk, points + 1, 1] = shapes[:, :, 1].max(axis=1)
        poly_ns[jj, kk] = points
    return prms, wss, wes, wns, sink_zs, sink_rs, n_sinks, polys, poly_ns, sink_fs, kss


def _orbit_groups(pidx: np.ndarray, exit_z: np.ndarray, rows: np.ndarray) -> list[np.ndarray]:
    """Return the starts of ``rows`` grouped by parameter set and stick exit point (one orbit each)."""
    order = rows[np.lexsort((exit_z[rows], pidx[rows]))]
    groups: list[list[int]] = []
    for i in order.tolist():
        if groups:
            j = groups[-1][0]
            if pidx[j] == pidx[i] and abs(exit_z[i] - exit_z[j]) <= _GROUP_TOL * (1.0 + abs(exit_z[j])):
                groups[-1].append(i)
                continue
        groups.append([i])
    return [np.array(g) for g in groups]


_GROUP_TOL = 1e-9


def find_attractors(
    params: Params | Sequence[Params],
    starts: Any,
    *,
    tau_max: float = DEFAULT_TAU_MAX,
    workers: int | None = None,
    cycles: Mapping[Params, Mapping[str, Any]] | None = None,
    sinks: Mapping[Params, Sequence[Sink]] | None = None,
    polygons: Mapping[Params, Mapping[str, np.ndarray]] | None = None,
) -> BatchResult:
    """
    Return the attractor reached from each start, as arrays of shape ``(N,)``.

    ``params``: one ``Params`` for all starts or a sequence of ``N`` (one per start).
    ``starts``: array-like of shape ``(N, 2)``, columns ``z0``, ``z_dot0``.
    ``tau_max``: the horizon (dimensionless time) after which a start is not converged
    (``orbits.find_attractor`` uses 30000). ``workers``: threads of the compiled kernel (default:
    numba's, all cores). ``cycles``: per parameter set, its slip cycles by sink name when the caller
    has them already (``orbits.attractor_details``'s ``cycles``; e.g. ``orbits.find_slip_cycles`` over
    an atlas block), else they are located here. ``sinks``: per parameter set, its sinks (``Sink``,
    ``left`` then ``right``) when the caller has located them (e.g. an atlas block's vectorised
    equilibria), so that no ``core.equilibria`` search runs for it; with ``cycles`` for the same sets
    (by the same names) nothing is located here. The equilibrium results are then the caller's
    ``z`` and ``contact_force``; a set not in ``sinks`` gets ``orbits._named_equilibria``'s.
    ``polygons``: per parameter set, the ``orbits.cycle_polygon`` (400 points) of its ``cycles`` by
    sink name when the caller has them (``orbits.find_slip_cycles_and_polygons``), so that they are
    not traced again; they must be those polygons (the same arrays give the same results).
    Labels are those of ``orbits.find_attractor`` for the same start; the orbit of each parameter
    set and hold interval is measured once (``orbits.stick_slip_orbit``'s figures, from the first
    start that reached it). Raises ``ValueError`` for bad shapes or values; numerical trouble is
    ``status``, never an exception.
    """
    from bistable_sim.core import batch_kernel
    from bistable_sim.core.model import stick_contact_force

    arr = np.ascontiguousarray(_as_starts(starts))
    plist = _as_params(params, arr.shape[0])
    _check_tau_max(tau_max)
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    n = arr.shape[0]
    out = _empty(n)
    if n == 0:
        return BatchResult(**out)
    index: dict[Params, int] = {}
    pidx = np.array([index.setdefault(p, len(index)) for p in plist], dtype=np.int64)
    unique = list(index)
    kernel_sinks = [
        _sinks(p, None if cycles is None else cycles.get(p), None if sinks is None else sinks.get(p),
               None if polygons is None else polygons.get(p))
        for p in unique
    ]
    packed = _block_arrays(unique, kernel_sinks)
    import numba

    threads = numba.get_num_threads()
    if workers is not None:
        numba.set_num_threads(min(workers, numba.config.NUMBA_NUM_THREADS))
    try:
        outcome, sink, onset_z, exit_z = _classify(arr, pidx, packed, len(unique), float(tau_max))
    finally:
        numba.set_num_threads(threads)

    status = out["status"]
    status[outcome == batch_kernel.HORIZON] = BatchStatus.HORIZON
    status[outcome == batch_kernel.INTEGRATION] = BatchStatus.INTEGRATION
    status[outcome == batch_kernel.MULTI_STICK] = BatchStatus.MULTI_STICK
    eq_code, orbit_code = Attractor.EQUILIBRIUM.code, Attractor.STICK_SLIP_ORBIT.code
    for i in np.flatnonzero(outcome == batch_kernel.SINK).tolist():
        reached = kernel_sinks[pidx[i]][sink[i]]
        _fill_rest(out, i, eq_code, reached.z, 0.0, reached.contact_force)
    for i in np.flatnonzero(outcome == batch_kernel.STUCK).tolist():
        z = float(onset_z[i])
        _fill_rest(out, i, eq_code, z, 1.0, stick_contact_force(z, unique[pidx[i]]))
    groups = _orbit_groups(pidx, exit_z, np.flatnonzero(outcome == batch_kernel.ORBIT))
    firsts = np.array([int(g[0]) for g in groups], dtype=np.int64)
    prms, wss, wes, wns = packed[:4]
    figures, orbit_status, overshoot, detachment, events = batch_kernel.measure_orbits(
        onset_z[firsts], pidx[firsts], prms, wss, wes, wns
    )
    for g, group in enumerate(groups):
        if orbit_status[g] == batch_kernel.ORBIT_FAILED:
            status[group] = BatchStatus.ORBIT
            continue
        if orbit_status[g] == batch_kernel.ORBIT_FALLBACK:
            _measure_in_python(out, group, float(onset_z[firsts[g]]), unique[pidx[firsts[g]]])
            continue
        for k, name in enumerate(batch_kernel.FIGURES):
            out[name][group] = figures[g, k]
        out["overshoot"][group] = overshoot[g]
        out["detachment"][group] = detachment[g]
        out["events"][group] = events[g]
        out["attractor"][group] = orbit_code
    return BatchResult(**out)


def _measure_in_python(out: dict[str, np.ndarray], group: np.ndarray, onset_z: float, p: Params) -> None:
    """Fill ``group``'s rows from ``orbits.stick_slip_orbit`` (where the compiled measurement cannot)."""
    from bistable_sim.core import orbits

    try:
        orbit = orbits.stick_slip_orbit(onset_z, p)
    except orbits.OrbitError:
        out["status"][group] = BatchStatus.ORBIT
        return
    for key, value in _row_from_details(orbit, p).items():
        out[key][group] = value


_PILOT = 64


def _classify(
    arr: np.ndarray, pidx: np.ndarray, packed: tuple[np.ndarray, ...], M: int, tau_max: float
) -> tuple[np.ndarray, ...]:
    """
    Run ``batch_kernel.classify`` over the starts in a shuffled order (even work per thread).

    A parameter set with many starts first runs a pilot of ``_PILOT`` of them; the stick-slip
    orbit they find (its most common stick-to-slip point) lets the others stop at the first stick
    onset that rides to it (``batch_kernel.follow``): the same labels, one period sooner.
    """
    from bistable_sim.core import batch_kernel

    n = arr.shape[0]
    order = np.random.default_rng(0).permutation(n)
    known = np.full(M, np.nan)
    counts = np.bincount(pidx, minlength=M)
    pilot = np.zeros(n, dtype=bool)
    if np.any(counts >= 4 * _PILOT):
        taken = np.zeros(M, dtype=np.int64)
        for i in order.tolist():
            j = pidx[i]
            if counts[j] >= 4 * _PILOT and taken[j] < _PILOT:
                pilot[i] = True
                taken[j] += 1
    outcome = np.empty(n, dtype=np.int8)
    sink = np.empty(n, dtype=np.int8)
    onset_z = np.empty(n)
    exit_z = np.empty(n)
    first = order[pilot[order]]
    rest = order[~pilot[order]]
    for part in (first, rest):
        if part.size == 0:
            continue
        res = batch_kernel.classify(arr[part], pidx[part], *packed, known, tau_max)
        outcome[part], sink[part], onset_z[part], exit_z[part] = res
        if part is first:
            for j in range(M):
                hits = exit_z[part][(pidx[part] == j) & (res[0] == batch_kernel.ORBIT)]
                if hits.size:
                    values, freq = np.unique(np.round(hits, 9), return_counts=True)
                    centre = values[np.argmax(freq)]
                    known[j] = float(hits[np.argmin(np.abs(hits - centre))])
    return outcome, sink, onset_z, exit_z


def _fill_rest(out: dict[str, np.ndarray], i: int, code: int, z: float, stick_fraction: float, R: float) -> None:
    out["attractor"][i] = code
    out["z_min"][i] = out["z_max"][i] = out["equilibrium_z"][i] = z
    out["z_dot_min"][i] = out["z_dot_max"][i] = 0.0
    out["stick_fraction"][i] = stick_fraction
    out["min_contact_force"][i] = R
    out["detachment"][i] = R <= 0.0
    out["events"][i] = 0


def warm_up() -> None:
    """Compile the batch kernel, or load it from numba's disk cache, before it is needed."""
    from bistable_sim.core import slip_kernel

    find_attractors(Params(), np.array([[2.0, 0.0]]), tau_max=1.0, workers=1)
    slip_kernel.polygons(np.empty(0), np.empty(0), slip_kernel.TAU_MAX, np.empty((0, slip_kernel.K_SIZE)), POLYGON_POINTS)
