"""
Recorded time series as plain numpy arrays: the slider's samples and the discrete events.

These are the analysis layer's inputs. They are built from the bag reader's output
(``bag.reader.read_states`` / ``read_events``) or directly from arrays in tests; nothing here
reads files. Times at the boundary are integer nanoseconds of simulated time (the header
stamps, ``t = tau/omega``); the dynamics use the dimensionless ``tau`` carried in each record.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase


class AnalysisError(Exception):
    """A recording cannot be analysed (missing data, inconsistent events, empty segment)."""


# The event kinds and phases are the core's (equal to the message constants), re-exported here.
PHASE_SLIP = int(Phase.SLIP)
PHASE_STICK = int(Phase.STICK)
PHASE_OVERSHOOT = int(Phase.OVERSHOOT)
PHASE_DETACHED = int(Phase.DETACHED)

STATE_FIELDS = (
    "stamp_ns", "segment", "tau", "z", "z_dot", "contact_force", "friction_force",
    "friction_coefficient", "belt_speed", "normal_load", "phase",
)
EVENT_FIELDS = (
    "stamp_ns", "segment", "kind", "tau", "z", "z_dot", "contact_force", "phase_before",
    "phase_after", "belt_speed", "normal_load", "value",
)


@dataclass(frozen=True)
class StateSeries:
    """
    Samples of ``SliderState``, sorted by time; every array has shape (k,).

    ``stamp_ns`` header stamp [ns of simulated time], ``segment`` reset counter, ``tau``
    dimensionless time, ``z``/``z_dot`` dimensionless position and velocity, ``contact_force``
    R, ``friction_force`` and ``friction_coefficient`` in effect, ``belt_speed`` V and
    ``normal_load`` n in effect, ``phase`` (``PHASE_*`` of ``SliderState.msg``).
    """

    stamp_ns: np.ndarray
    segment: np.ndarray
    tau: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    contact_force: np.ndarray
    friction_force: np.ndarray
    friction_coefficient: np.ndarray
    belt_speed: np.ndarray
    normal_load: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        _check_lengths(self)

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    def slice(self, start: int, stop: int) -> StateSeries:
        """Return the samples ``start:stop`` (views, no copy)."""
        return StateSeries(**{f.name: getattr(self, f.name)[start:stop] for f in fields(self)})

    def take(self, index: np.ndarray) -> StateSeries:
        """Return the samples selected by ``index`` (a bool mask or indices, shape (j,))."""
        return StateSeries(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def finite(self) -> np.ndarray:
        """Return the bool mask (k,) of samples whose tau, z, z_dot and contact force are all finite."""
        return (np.isfinite(self.tau) & np.isfinite(self.z) & np.isfinite(self.z_dot)
                & np.isfinite(self.contact_force))


@dataclass(frozen=True)
class EventSeries:
    """
    ``StickSlipEvent`` records, sorted by time; arrays have shape (k,), ``command`` is a tuple.

    Fields follow the message; ``stamp_ns`` is the header stamp and ``tau`` the exact event time.
    """

    stamp_ns: np.ndarray
    segment: np.ndarray
    kind: np.ndarray
    tau: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    contact_force: np.ndarray
    phase_before: np.ndarray
    phase_after: np.ndarray
    belt_speed: np.ndarray
    normal_load: np.ndarray
    value: np.ndarray
    command: tuple[str, ...]

    def __post_init__(self) -> None:
        _check_lengths(self)

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    def slice(self, start: int, stop: int) -> EventSeries:
        """Return the events ``start:stop``."""
        values = {f.name: getattr(self, f.name)[start:stop] for f in fields(self)}
        values["command"] = tuple(values["command"])
        return EventSeries(**values)

    def take(self, index: np.ndarray) -> EventSeries:
        """Return the events selected by ``index`` (a bool mask or indices, shape (j,))."""
        values = {f.name: getattr(self, f.name)[index] for f in fields(self) if f.name != "command"}
        picked = np.arange(len(self))[index]
        return EventSeries(**values, command=tuple(self.command[i] for i in picked))

    def finite(self) -> np.ndarray:
        """Return the bool mask (k,) of events whose tau, z and z_dot are all finite."""
        return np.isfinite(self.tau) & np.isfinite(self.z) & np.isfinite(self.z_dot)

    def of_kind(self, kind: EventKind) -> np.ndarray:
        """Return the indices (shape (j,)) of the events of one kind."""
        return np.flatnonzero(self.kind == int(kind))


def _check_lengths(series: StateSeries | EventSeries) -> None:
    lengths = {f.name: len(getattr(series, f.name)) for f in fields(series)}
    if len(set(lengths.values())) > 1:
        raise AnalysisError(f"{type(series).__name__} fields differ in length: {lengths}")


_STATE_DTYPES = {"stamp_ns": np.int64, "segment": np.int64, "phase": np.int64}
_EVENT_DTYPES = {"stamp_ns": np.int64, "segment": np.int64, "kind": np.int64,
                 "phase_before": np.int64, "phase_after": np.int64}


def _column(records: Any, name: str, dtype: Any) -> np.ndarray:
    try:
        column = records[name]
    except (KeyError, ValueError, IndexError) as err:
        raise AnalysisError(f"recorded data has no field {name!r}") from err
    return np.asarray(column, dtype=dtype)


def states_from_records(records: Any) -> StateSeries:
    """
    Build a ``StateSeries`` from a structured array or a mapping of columns.

    The records must have the fields of ``STATE_FIELDS`` (``stamp_ns`` the header stamp in ns);
    they are sorted by ``stamp_ns`` (stable, so equal stamps keep their recorded order).
    """
    columns = {name: _column(records, name, _STATE_DTYPES.get(name, np.float64)) for name in STATE_FIELDS}
    order = np.argsort(columns["stamp_ns"], kind="stable")
    if np.any(order != np.arange(order.size)):
        columns = {name: column[order] for name, column in columns.items()}
    return StateSeries(**columns)


def events_from_records(records: Any, commands: Sequence[str] | None = None) -> EventSeries:
    """
    Build an ``EventSeries`` from a structured array, a mapping of columns or a list of dicts.

    The records must have the fields of ``EVENT_FIELDS``; the ``command`` strings come from
    ``commands`` (one per record, as ``bag.reader.read_events`` returns them) or, when it is
    None, from a ``command`` field. Sorted by ``stamp_ns`` (stable: equal stamps keep their
    recorded order, which is the order the node emitted them).
    """
    names = (*EVENT_FIELDS, "command")
    if isinstance(records, Sequence) and not isinstance(records, np.ndarray):
        if records and not isinstance(records[0], Mapping):
            raise AnalysisError("event records must be mappings of field name to value")
        records = {name: [r[name] for r in records if name in r] for name in names}
        if commands is None and len(records["command"]) != len(records["stamp_ns"]):
            raise AnalysisError("recorded data has no field 'command'")
    columns = {name: _column(records, name, _EVENT_DTYPES.get(name, np.float64)) for name in EVENT_FIELDS}
    if commands is None:
        try:
            commands = records["command"]
        except (KeyError, ValueError, IndexError) as err:
            raise AnalysisError("recorded data has no field 'command'") from err
    command = [c.decode() if isinstance(c, bytes) else str(c) for c in commands]
    if len(command) != len(columns["stamp_ns"]):
        raise AnalysisError(f"{len(command)} command strings for {len(columns['stamp_ns'])} events")
    order = np.argsort(columns["stamp_ns"], kind="stable")
    columns = {name: column[order] for name, column in columns.items()}
    return EventSeries(**columns, command=tuple(command[i] for i in order))


def json_ready(value: Any) -> Any:
    """Convert numpy scalars and arrays, tuples, complex and non-finite floats (to None) to JSON builtins."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, complex):
        return [json_ready(value.real), json_ready(value.imag)]
    return value


def empty_events() -> EventSeries:
    """Return an ``EventSeries`` with no events."""
    return events_from_records([])
