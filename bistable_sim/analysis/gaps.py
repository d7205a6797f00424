"""
Missing samples and unrecorded events in a segment: where the recording has holes.

The node samples the state on a regular grid (``sample_rate`` samples per simulated second,
``timeline``), so the samples a recording should hold are known. A hole is

- a **gap**: two consecutive samples further apart than 1.5 grid intervals (dropped messages,
  a filtered bag); ``round(spacing / interval) - 1`` samples are missing there;
- an **unrecorded transition**: two consecutive samples in different phases with no event
  between them (``(tau_i, tau_i+1]``); every phase change of the integrator is an event, so
  the event was lost.

Samples or events with a non-finite time, position, velocity (or contact force) are not
data: they are left out and counted (``nonfinite_samples``/``nonfinite_events``), so they
become gaps or unrecorded transitions in turn.

Samples missing before the first sample or after the last one of a segment (a recovered tail,
a segment whose end was lost) are counted too, as ``missing_at_start``/``missing_at_end``.
The steady-state analysis uses only the samples after the last hole (``last_intact``):
nothing is interpolated across a gap, and the result says how much was missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bistable_sim.analysis.series import EventSeries, StateSeries, json_ready

GAP_FACTOR = 1.5
"""A spacing above this many grid intervals is a gap (the grid rounds stamps to 1 ns)."""


@dataclass(frozen=True)
class Gaps:
    """
    The holes of one segment's recording.

    ``interval_ns`` the sample grid spacing used [ns] (None: fewer than two samples);
    ``spans`` the gaps as ``(t_before_ns, t_after_ns, missing)``: stamps of the samples either
    side and the number of grid samples missing between; ``missing_samples`` their sum;
    ``missing_at_start``/``missing_at_end`` grid samples missing between the segment's start
    (end) and its first (last) sample; ``unrecorded_transitions`` phase changes between two
    samples with no event there, with ``transition_stamps_ns`` the later sample's stamp;
    ``intact_from`` index of the first sample after the last hole (0: no hole), counted among
    the finite samples; ``nonfinite_samples``/``nonfinite_events`` records left out as not finite.
    """

    interval_ns: int | None
    spans: tuple[tuple[int, int, int], ...] = ()
    missing_samples: int = 0
    missing_at_start: int = 0
    missing_at_end: int = 0
    unrecorded_transitions: int = 0
    transition_stamps_ns: tuple[int, ...] = ()
    intact_from: int = 0
    nonfinite_samples: int = 0
    nonfinite_events: int = 0

    @property
    def holes(self) -> int:
        """Return the number of holes inside the segment (gaps and unrecorded transitions)."""
        return len(self.spans) + self.unrecorded_transitions

    @property
    def complete(self) -> bool:
        """Tell whether nothing at all is missing (no hole, nothing missing at either end, all finite)."""
        return (self.holes == 0 and self.missing_at_start == 0 and self.missing_at_end == 0
                and self.nonfinite_samples == 0 and self.nonfinite_events == 0)

    def describe(self) -> str:
        """Return the holes in words ("" when complete)."""
        parts = []
        if self.nonfinite_samples:
            parts.append(f"{self.nonfinite_samples} samples with non-finite values left out")
        if self.nonfinite_events:
            parts.append(f"{self.nonfinite_events} events with non-finite values left out")
        if self.spans:
            parts.append(f"{len(self.spans)} gap{'s' if len(self.spans) > 1 else ''} in the samples "
                         f"({self.missing_samples} missing, the longest "
                         f"{max(b - a for a, b, _ in self.spans) * 1e-9:.6g} s)")
        if self.unrecorded_transitions:
            parts.append(f"{self.unrecorded_transitions} phase change{'s' if self.unrecorded_transitions > 1 else ''}"
                         " without a recorded event")
        if self.missing_at_start:
            parts.append(f"{self.missing_at_start} samples missing at the start")
        if self.missing_at_end:
            parts.append(f"{self.missing_at_end} samples missing at the end")
        return "; ".join(parts)

    def as_dict(self) -> dict:
        """Return the holes as JSON-ready builtins (spans as lists ``[t_before_ns, t_after_ns, missing]``)."""
        return json_ready({
            "complete": self.complete,
            "interval_ns": self.interval_ns,
            "gaps": len(self.spans),
            "missing_samples": self.missing_samples,
            "missing_at_start": self.missing_at_start,
            "missing_at_end": self.missing_at_end,
            "unrecorded_transitions": self.unrecorded_transitions,
            "spans": [list(s) for s in self.spans],
            "transition_stamps_ns": list(self.transition_stamps_ns),
            "nonfinite_samples": self.nonfinite_samples,
            "nonfinite_events": self.nonfinite_events,
        })


def grid_interval_ns(stamp_ns: np.ndarray, known_ns: float | None = None) -> int | None:
    """
    Return the sample grid spacing [ns] of sorted stamps (shape (k,)).

    ``known_ns`` is the node's ``1e9 / sample_rate`` from the bag's metadata; it is used unless
    the median spacing of the samples differs from it by more than 1 % (``sample_rate`` was
    changed during the run), in which case the median spacing is. None for fewer than two
    distinct stamps.
    """
    diffs = np.diff(np.asarray(stamp_ns, dtype=np.int64))
    diffs = diffs[diffs > 0]
    if diffs.size == 0:
        return None if known_ns is None else round(known_ns)
    median = float(np.median(diffs))
    if known_ns is not None and known_ns > 0 and abs(median - known_ns) <= 0.01 * known_ns:
        return round(known_ns)
    return round(median)


def find_gaps(states: StateSeries, events: EventSeries, *, interval_ns: float | None = None,
              t_start_ns: int | None = None, t_end_ns: int | None = None) -> Gaps:
    """
    Find the holes of one segment (see the module docstring).

    ``states``/``events`` hold only the segment's records; ``interval_ns`` the node's grid
    spacing if known; ``t_start_ns``/``t_end_ns`` the segment's bounds (for samples missing at
    either end; the sample grid restarts at a segment's start, so up to one interval is normal).
    """
    interval = grid_interval_ns(states.stamp_ns, interval_ns)
    if interval is None or interval <= 0 or len(states) == 0:
        return Gaps(interval_ns=interval)
    stamps = np.asarray(states.stamp_ns, dtype=np.int64)
    spacing = np.diff(stamps)
    big = np.flatnonzero(spacing > GAP_FACTOR * interval)
    spans = tuple((int(stamps[i]), int(stamps[i + 1]), round(spacing[i] / interval) - 1) for i in big)

    phase = np.asarray(states.phase)
    changed = np.flatnonzero(phase[1:] != phase[:-1])
    lost: np.ndarray = np.empty(0, dtype=np.int64)
    if changed.size:
        ev_tau = np.sort(np.asarray(events.tau, dtype=float))
        tau = np.asarray(states.tau, dtype=float)
        between = (np.searchsorted(ev_tau, tau[changed + 1], side="right")
                   - np.searchsorted(ev_tau, tau[changed], side="right"))
        lost = changed[between == 0]
    # A transition lost inside a gap is that gap's; count only those between regular samples.
    lost = lost[~np.isin(lost, big)]

    def edge(distance: int) -> int:
        return max(0, round(distance / interval) - 1) if distance > GAP_FACTOR * interval else 0

    at_start = edge(int(stamps[0]) - t_start_ns) if t_start_ns is not None else 0
    at_end = edge(t_end_ns - int(stamps[-1])) if t_end_ns is not None else 0
    holes = np.concatenate([big, lost])
    return Gaps(
        interval_ns=interval, spans=spans, missing_samples=sum(s[2] for s in spans),
        missing_at_start=at_start, missing_at_end=at_end, unrecorded_transitions=int(lost.size),
        transition_stamps_ns=tuple(int(stamps[i + 1]) for i in lost),
        intact_from=int(holes.max() + 1) if holes.size else 0,
    )


def finite_records(states: StateSeries, events: EventSeries) -> tuple[StateSeries, EventSeries, int, int]:
    """Return the finite samples and events and how many of each were left out."""
    good_states, good_events = states.finite(), events.finite()
    dropped_states, dropped_events = int((~good_states).sum()), int((~good_events).sum())
    if dropped_states:
        states = states.take(good_states)
    if dropped_events:
        events = events.take(good_events)
    return states, events, dropped_states, dropped_events


def last_intact(states: StateSeries, events: EventSeries, gaps: Gaps) -> tuple[StateSeries, EventSeries]:
    """Return the samples after the last hole and the events from the first of them on."""
    if gaps.intact_from == 0:
        return states, events
    tail = states.slice(gaps.intact_from, len(states))
    first = np.flatnonzero(np.asarray(events.tau) >= tail.tau[0]) if len(events) else np.empty(0, dtype=int)
    start = int(first[0]) if first.size else len(events)
    return tail, events.slice(start, len(events))
