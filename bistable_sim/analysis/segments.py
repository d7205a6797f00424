"""
Split a recording into segments of constant commands.

A segment starts at the beginning of the recording (with the run's initial parameters) and
at every ``COMMAND_APPLIED``, ``PARAMETERS_CHANGED`` or ``RESET`` event; events sharing one header stamp (two commands
applied at the same instant) open a single segment. The parameters of a segment are the
initial ones updated by the commands so far: a ``belt_speed`` command sets ``V``, a
``normal_load`` command sets ``n``, a parameter change sets the ``Params`` field it names; a reset keeps the commanded values in effect after it
(the event's ``belt_speed`` and ``normal_load`` fields). Samples belong to the segment whose
start stamp is at or before their own stamp; a sample stamped exactly at a segment's start goes
to it only if its reset counter, belt speed and normal load are the new segment's (else it was
taken just before the command or reset).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from bistable_sim.analysis.series import AnalysisError, EventKind, EventSeries, StateSeries
from bistable_sim.core.params import Params

_BOUNDARY_KINDS = (int(EventKind.COMMAND_APPLIED), int(EventKind.RESET), int(EventKind.PARAMETERS_CHANGED))
_COMMAND_FIELDS = {"belt_speed": "V", "normal_load": "n"}
_MODEL_FIELDS = tuple(f.name for f in fields(Params) if f.name not in ("V", "n"))


@dataclass(frozen=True)
class Segment:
    """
    One stretch of constant parameters.

    ``t_start_ns``/``t_end_ns`` header stamps bounding it [ns]; ``params`` in effect;
    ``state_slice``/``event_slice`` index ranges into the recording's series; ``tau0``, ``z0``,
    ``z_dot0`` the state at its start (the boundary event's, else the first finite sample's;
    NaN if the segment has none);
    ``cause`` what opened it: ``"start"``, ``"reset"`` or the command names joined by ``+``.
    """

    index: int
    t_start_ns: int
    t_end_ns: int
    params: Params
    state_slice: slice
    event_slice: slice
    tau0: float
    z0: float
    z_dot0: float
    cause: str

    @property
    def n_samples(self) -> int:
        """Return the number of state samples in the segment."""
        return self.state_slice.stop - self.state_slice.start


def _apply(params: Params, events: EventSeries, indices: np.ndarray) -> tuple[Params, str]:
    causes = []
    changes: dict[str, float] = {}
    for i in indices:
        if events.kind[i] == EventKind.RESET:
            causes.append("reset")
            changes["V"] = float(events.belt_speed[i])
            changes["n"] = float(events.normal_load[i])
            continue
        command = events.command[i]
        if events.kind[i] == EventKind.PARAMETERS_CHANGED:
            if command not in _MODEL_FIELDS:
                raise AnalysisError(
                    f"PARAMETERS_CHANGED event at t={events.stamp_ns[i] * 1e-9:.6f} s names unknown parameter "
                    f"{command!r} (expected one of {', '.join(_MODEL_FIELDS)})"
                )
            causes.append(command)
            changes[command] = float(events.value[i])
            continue
        if command not in _COMMAND_FIELDS:
            raise AnalysisError(
                f"COMMAND_APPLIED event at t={events.stamp_ns[i] * 1e-9:.6f} s has unknown command "
                f"{command!r} (expected one of {sorted(_COMMAND_FIELDS)})"
            )
        causes.append(command)
        changes[_COMMAND_FIELDS[command]] = float(events.value[i])
    try:
        return params.replace(**changes), "+".join(causes)
    except ValueError as err:
        raise AnalysisError(f"command at t={events.stamp_ns[indices[0]] * 1e-9:.6f} s: {err}") from err


def _first_sample(states: StateSeries, events: EventSeries, t_start: int, params: Params,
                  event_index: int) -> int:
    """
    Return the index of the first sample of a segment opened at ``t_start`` by ``event_index``.

    A sample stamped exactly at the boundary was taken either just before the event or just
    after it; it belongs to the new segment only if it carries the new segment's reset counter,
    belt speed and normal load.
    """
    i = int(np.searchsorted(states.stamp_ns, t_start, side="left"))
    counter = events.segment[event_index]
    while i < len(states) and states.stamp_ns[i] == t_start and not (
        states.segment[i] == counter and states.belt_speed[i] == params.V and states.normal_load[i] == params.n
    ):
        i += 1
    return i


def split_segments(states: StateSeries, events: EventSeries, params: Params) -> list[Segment]:
    """
    Return the segments of a recording, in time order.

    ``params`` are the run's initial parameters. Raises ``AnalysisError`` for a recording
    without samples, an unknown command and a segment with no state sample.
    """
    if len(states) == 0:
        raise AnalysisError("the recording has no SliderState samples")
    boundary = np.flatnonzero(np.isin(events.kind, _BOUNDARY_KINDS))
    stamps = events.stamp_ns[boundary]
    groups = np.split(boundary, np.flatnonzero(np.diff(stamps) != 0) + 1) if boundary.size else []
    t_first = int(min(states.stamp_ns[0], events.stamp_ns[0] if len(events) else states.stamp_ns[0]))
    t_last = int(max(states.stamp_ns[-1], events.stamp_ns[-1] if len(events) else states.stamp_ns[-1]))

    starts = [(t_first, params, "start", None)]
    current = params
    for group in groups:
        current, cause = _apply(current, events, group)
        starts.append((int(events.stamp_ns[group[0]]), current, cause, int(group[-1])))
    if len(starts) > 1 and starts[1][0] == t_first and states.stamp_ns[0] >= t_first:
        # A command at the very first instant replaces the initial parameters.
        starts.pop(0)

    first = [0] + [_first_sample(states, events, t, p, i) for t, p, _, i in starts[1:]]
    first.append(len(states))
    segments = []
    for index, (t_start, seg_params, cause, event_index) in enumerate(starts):
        is_last = index + 1 == len(starts)
        t_end = t_last + 1 if is_last else starts[index + 1][0]
        s0, s1 = first[index], first[index + 1]
        e0, e1 = np.searchsorted(events.stamp_ns, [t_start, t_end], side="left")
        if s1 <= s0:
            raise AnalysisError(
                f"segment {index} ({cause} at t={t_start * 1e-9:.6f} s) is empty: no SliderState "
                f"sample before the next segment starts at t={t_end * 1e-9:.6f} s"
            )
        if event_index is None or not np.isfinite(
                [events.tau[event_index], events.z[event_index], events.z_dot[event_index]]).all():
            # The first sample with finite values (a non-finite record is not a start).
            ok = np.flatnonzero(np.isfinite(states.tau[s0:s1]) & np.isfinite(states.z[s0:s1])
                                & np.isfinite(states.z_dot[s0:s1]))
            i0 = s0 + int(ok[0]) if ok.size else s0
            tau0, z0, z_dot0 = states.tau[i0], states.z[i0], states.z_dot[i0]
        else:
            tau0, z0, z_dot0 = events.tau[event_index], events.z[event_index], events.z_dot[event_index]
        segments.append(Segment(
            index=index, t_start_ns=t_start, t_end_ns=int(states.stamp_ns[s1 - 1]) if is_last else t_end,
            params=seg_params, state_slice=slice(int(s0), int(s1)),
            event_slice=slice(int(e0), int(e1)), tau0=float(tau0), z0=float(z0), z_dot0=float(z_dot0),
            cause=cause,
        ))
    return segments
