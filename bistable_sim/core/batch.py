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
(``orbits.stick_slip_orbit``) and shared by all starts that reach it.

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
import itertools
import math
import multiprocessing
import os
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params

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


def _row_from_details(d: dict[str, Any], p: Params) -> dict[str, Any]:
    """Return one start's result fields from an ``orbits.attractor_details`` dict."""
    kind = Attractor(d["attractor"])
    row: dict[str, Any] = {name: math.nan for name in FLOAT_FIELDS}
    row.update(attractor=kind.code, overshoot=False, detachment=False, events=-1, status=BatchStatus.OK)
    if kind is Attractor.NOT_CONVERGED:
        row["status"] = _status_of(d.get("message", ""))
        return row
    for key in ("z_min", "z_max", "z_dot_min", "z_dot_max", "min_contact_force", "stick_fraction"):
        row[key] = float(d[key])
    row["overshoot"] = bool(d["overshoot"])
    row["detachment"] = bool(d["min_contact_force"] <= 0.0)
    if kind is Attractor.EQUILIBRIUM:
        row["equilibrium_z"] = float(d["z_min"])
        row["events"] = 0
        row["period"] = math.nan
    else:
        row["period"] = float(d["period"])
        row["events"] = len(d["events"])
        row["detachment"] = row["detachment"] or "DETACHMENT" in d["events"]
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


def find_attractors(
    params: Params | Sequence[Params],
    starts: Any,
    *,
    tau_max: float = DEFAULT_TAU_MAX,
    workers: int | None = None,
) -> BatchResult:
    """
    Return the attractor reached from each start, as arrays of shape ``(N,)``.

    ``params``: one ``Params`` for all starts or a sequence of ``N`` (one per start).
    ``starts``: array-like of shape ``(N, 2)``, columns ``z0``, ``z_dot0``.
    ``tau_max``: the horizon (dimensionless time) after which a start is not converged
    (``orbits.find_attractor`` uses 30000). ``workers``: parallel workers (default: all cores).
    Labels are those of ``orbits.find_attractor`` for the same start. Raises ``ValueError`` for
    bad shapes or values; numerical trouble is ``status``, never an exception.
    """
    return find_attractors_reference(params, starts, tau_max=tau_max, workers=workers)
