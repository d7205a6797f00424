"""
The simulation run without ROS: parameters, state, segment, actions at exact simulated times, records out.

``Simulation`` owns everything a run is made of: the parameter values (those of
``sim.parameters``), the model ``Params`` in effect, the integrator state, the reset counter
(segment) and the sample grid (``sim.timeline``). ``advance_to(t_ns)`` returns the SliderState
rows and StickSlipEvent records stamped in ``(last returned, t_ns]``: the sim node publishes and
records them, ``sim.headless`` writes them straight to a bag.

Determinism. Simulated time is cut into blocks of ``BLOCK_NS`` on a fixed grid (multiples of
``BLOCK_NS`` from t = 0) and at the time of every action; each piece is one
``core.hybrid.advance`` call. The cuts never depend on how far or how often ``advance_to`` is
asked to go: it computes whole blocks (at most one block beyond the time asked, kept until it
is due), so a run paced by the wall clock and one as fast as possible give the same bytes.
Scheduled actions (a scenario's) take effect exactly at their time. A stretch of blocks with no action inside is
integrated by one compiled call (``sim.blocks.run_blocks``) that makes the same kernel calls as
the block-by-block path (``reference=True``, ``hybrid.advance`` per block: the test oracle). A live command (topic,
service, parameter change) is queued at the *frontier*, the end of what is computed, and takes
effect there: the next block boundary. At an instant, actions come first, then the sample
stamped there (if the grid has one): a sample at an action's time shows its effect.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bistable_sim.bag.cdr import STATE_DTYPE
from bistable_sim.core import hybrid
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase, contact_force
from bistable_sim.core.params import Params, check_value
from bistable_sim.sim import blocks
from bistable_sim.sim.parameters import COMMANDED, MODEL_FIELDS, PARAM_SPECS, check_parameter, model_params
from bistable_sim.sim.records import (
    STATE_SIZE,
    EventRecord,
    encode_state_into,
    event_record,
    fill_state_rows,
    instant_record,
    located_records,
)
from bistable_sim.sim.timeline import NS_PER_S, Timeline

BLOCK_NS = 50_000_000
# Samples of one part up to which all are built at once when some are handed out (else only those).
_BUILT_WHOLE = 1024
RESET = "reset"
# Parameters the run itself uses; the others (pacing, recording, ...) belong to whoever drives it.
RUN_PARAMETERS = (*MODEL_FIELDS, *COMMANDED, "sample_rate", "z0", "z_dot0")
# Status of a run halted by an exception in the integrator (its own statuses are "ok", "event_limit", ...).
INTEGRATOR_ERROR = "error"


@dataclass(frozen=True)
class Action:
    """
    A change at simulated time ``t_ns``.

    ``name`` is ``"reset"``, a command (``belt_speed``, ``normal_load``) or a run parameter
    (``zeta``, ..., ``sample_rate``, ``z0``, ``z_dot0``); ``source`` says where it came from: ``"scenario"`` and ``"command"`` (a topic command) act
    on the run only; ``"parameter"`` (a ROS parameter set) also becomes the value a reset
    returns to.
    """

    t_ns: int
    name: str
    value: float | None = None
    source: str = "scenario"


@dataclass
class Output:
    """
    What the run produced over a stretch of time: state rows (``STATE_DTYPE``, (k,)) and events, each in time order.

    ``payloads``: the rows' SliderState CDR payloads back to back (``sim.records.encode_state_buffer``,
    ``size`` bytes each) when the run has them already, else None (``encode_output`` makes them).
    """

    states: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=STATE_DTYPE))
    events: list[EventRecord] = field(default_factory=list)
    payloads: bytes | None = None
    size: int = 0

    def __bool__(self) -> bool:
        return len(self.states) > 0 or len(self.events) > 0

    def extend(self, other: Output) -> None:
        """Append ``other`` (later in time) to this output."""
        if len(other.states):
            if not len(self.states):
                self.states, self.payloads, self.size = other.states, other.payloads, other.size
            else:
                joined = self.payloads is not None and other.payloads is not None and self.size == other.size
                self.payloads = self.payloads + other.payloads if joined else None
                self.states = np.concatenate([self.states, other.states])
        self.events.extend(other.events)


class _Rows:
    """
    Computed samples of one segment and parameter set not yet handed out, built into rows and payloads once.

    The SliderState rows (``fill_state_rows``) and their CDR payloads (``encode_state_into``) of
    the samples handed out are built straight into the output (``take_into``); those of the
    samples left over are built then too, once, into the part's own arrays (``rows``; ``wire``,
    (k, ``STATE_SIZE``) uint8) and copied out later. Both are elementwise, so parts of them are
    what building and encoding the parts would give, bit for bit. Until then more samples may
    be appended (``extend``).
    """

    __slots__ = ("params", "rows", "samples", "segment", "stamps", "wire")

    def __init__(self, stamps: np.ndarray, samples: np.ndarray, segment: int, params: Params) -> None:
        self.stamps = stamps
        self.samples = samples
        self.segment = segment
        self.params = params
        self.rows: np.ndarray | None = None
        self.wire: np.ndarray | None = None

    def extend(self, stamps: np.ndarray, samples: np.ndarray, segment: int, params: Params) -> bool:
        """Append later samples of the same segment and parameters if nothing is built yet; tell whether it did."""
        if self.rows is not None or segment != self.segment or params is not self.params:
            return False
        self.stamps = np.concatenate((self.stamps, stamps))
        self.samples = np.concatenate((self.samples, samples))
        return True

    def drop_last(self) -> None:
        """Forget the last sample (taken again after the actions at its instant)."""
        self.stamps, self.samples = self.stamps[:-1], self.samples[:-1]
        if self.rows is not None:
            self.rows, self.wire = self.rows[:-1], self.wire[:-1]

    def build(self) -> None:
        """Build the rows and payloads of all the samples (if not built yet)."""
        if self.rows is None:
            self.rows, self.wire = self._build(0, len(self.stamps))

    def take(self, count: int) -> tuple[np.ndarray, bytes]:
        """Hand out the first ``count`` rows (a view of those built, building them all first) and their payloads; the rest stay."""
        self.build()
        rows, payloads = self.rows[:count], self.wire[:count].tobytes()
        self._drop(count)
        return rows, payloads

    def take_into(self, count: int, rows: np.ndarray, wire: np.ndarray) -> None:
        """Hand out the first ``count`` rows into ``rows`` (``STATE_DTYPE``, (count,)) and their payloads into ``wire``; the rest stay."""
        if self.rows is None:
            self._fill(rows, wire, 0, count)
            if count < len(self.stamps):
                self.rows, self.wire = self._build(count, len(self.stamps))
            self.stamps, self.samples = self.stamps[count:], self.samples[count:]
        else:
            rows.view(np.uint8)[:] = self.rows[:count].view(np.uint8)  # the bytes: padding too (zero)
            wire[:] = self.wire[:count]
            self._drop(count)

    def _drop(self, count: int) -> None:
        self.stamps, self.samples = self.stamps[count:], self.samples[count:]
        self.rows, self.wire = self.rows[count:], self.wire[count:]

    def _build(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        rows = np.empty(stop - start, dtype=STATE_DTYPE)
        wire = np.empty((stop - start, STATE_SIZE), dtype=np.uint8)
        self._fill(rows, wire, start, stop)
        return rows, wire

    def _fill(self, rows: np.ndarray, wire: np.ndarray, start: int, stop: int) -> None:
        fill_state_rows(rows, self.samples[start:stop], self.stamps[start:stop], segment=self.segment,
                        params=self.params)
        encode_state_into(rows, wire)


class Simulation:
    """
    One simulation run (see the module docstring).

    ``values`` are parameter values by ``sim.parameters`` name (missing ones take their
    defaults; each is validated, ``ValueError`` naming it). ``actions`` are scheduled at their
    ``t_ns``; ``end_ns`` (e.g. a scenario's duration) is where the run stops. ``reference``:
    integrate block by block through ``hybrid.advance`` (the oracle of the compiled stretches;
    the same numbers, slower).
    """

    def __init__(self, values: Mapping[str, Any] | None = None, *, actions: Sequence[Action] = (),
                 end_ns: int | None = None, block_ns: int = BLOCK_NS, reference: bool = False) -> None:
        merged = {name: spec.default for name, spec in PARAM_SPECS.items()}
        merged.update(values or {})
        for name, value in merged.items():
            if name in PARAM_SPECS:
                check_parameter(name, value)
        self.values: dict[str, Any] = merged
        self.params: Params = model_params(merged)
        self.block_ns = int(block_ns)
        self.reference = bool(reference)
        self.end_ns = None if end_ns is None else int(end_ns)
        self.segment = 0
        self.state = hybrid.initial_state(merged["z0"], merged["z_dot0"], self.params)
        self.timeline = Timeline(base_ns=0, base_tau=self.state.tau, omega=self.params.omega,
                                 sample_rate=merged["sample_rate"])
        self.status = hybrid.STATUS_OK
        self.message = ""
        self.halted = False
        self.t_ns = 0
        self._frontier = 0
        self._order = itertools.count()
        self._schedule: list[tuple[int, int, Action]] = []
        self._samples: list[_Rows] = []
        self._wire = np.empty((0, STATE_SIZE), dtype=np.uint8)
        self._events: list[EventRecord] = []
        for action in actions:
            self.schedule(action)
        self._instant(0)

    # -- the public interface -------------------------------------------------------------

    @property
    def frontier_ns(self) -> int:
        """Return how far the run is computed [ns]: live commands take effect here."""
        return self._frontier

    @property
    def finished(self) -> bool:
        """Tell whether the run reached ``end_ns`` (never without one)."""
        return self.end_ns is not None and self.t_ns >= self.end_ns

    def schedule(self, action: Action) -> None:
        """Schedule ``action`` at its time (not before the frontier: a past time means the frontier)."""
        t = max(int(action.t_ns), self._frontier)
        bisect.insort(self._schedule, (t, next(self._order), action), key=lambda item: (item[0], item[1]))

    def command(self, name: str, value: float, *, source: str = "command") -> str | None:
        """
        Take a live command (``belt_speed``/``normal_load``) or parameter change; return why it is refused, else None.

        A valid one is queued at the frontier. A refused one changes nothing: a
        ``COMMAND_REJECTED`` event (``command`` = ``"<name>: <reason>"``, ``value`` as sent) is
        queued at the frontier instead.
        """
        reason = self._check(name, value)
        if reason is None:
            self.schedule(Action(self._frontier, name, value, source))
        else:
            self._emit(EventKind.COMMAND_REJECTED, self._frontier, self.state.phase,
                       command=f"{name}: {reason}", value=value)
        return reason

    def reject(self, name: str, value: float, reason: str) -> None:
        """Record that a command the driver could not even read (malformed payload) was refused."""
        self._emit(EventKind.COMMAND_REJECTED, self._frontier, self.state.phase,
                   command=f"{name}: {reason}", value=value)

    def reset(self) -> None:
        """Queue a reset at the frontier: back to ``z0``, ``z_dot0`` and the parameter values, next segment."""
        self.schedule(Action(self._frontier, RESET, None, "command"))

    def advance_to(self, t_ns: int) -> Output:
        """
        Run up to simulated time ``t_ns`` (clipped to ``end_ns``) and return what is stamped up to it.

        Computes whole blocks (what lies beyond ``t_ns`` is kept for the next call), applies the
        actions due on the way and returns the rows and events not returned before.
        """
        target = int(t_ns) if self.end_ns is None else min(int(t_ns), self.end_ns)
        if target > self._frontier or self._due(self._frontier):
            goal = max(target, self._frontier)
            if goal > self._frontier:
                goal = -(-goal // self.block_ns) * self.block_ns
                if self.end_ns is not None:
                    goal = min(goal, self.end_ns)
            self._compute(goal)
        self.t_ns = max(self.t_ns, min(target, self._frontier))
        return self._release(self.t_ns)

    def flush(self) -> Output:
        """Return everything computed so far (the run then stands at its frontier: e.g. on pause)."""
        return self.advance_to(self._frontier)

    # -- actions --------------------------------------------------------------------------

    def _check(self, name: str, value: Any) -> str | None:
        """Return why ``name = value`` cannot be applied now, or None."""
        if name == RESET:
            return None
        try:
            if name in COMMANDED:
                check_value(COMMANDED[name], value)
                self.params.replace(**{COMMANDED[name]: float(value)})
            elif name in RUN_PARAMETERS:
                check_parameter(name, value)
                if name in MODEL_FIELDS:
                    self.params.replace(**{name: value})
            else:
                return f"unknown command {name!r} (expected one of {', '.join([RESET, *RUN_PARAMETERS])})"
        except (TypeError, ValueError) as err:
            return str(err)
        return None

    def _due(self, t: int) -> bool:
        return bool(self._schedule) and self._schedule[0][0] <= t

    def _apply(self, action: Action, t: int) -> None:
        """Apply one action at instant ``t`` (the state is at ``t``) and emit its events."""
        reason = self._check(action.name, action.value)
        if reason is not None:  # a scheduled change that no longer fits (e.g. mu_k above a new mu_s)
            self._emit(EventKind.COMMAND_REJECTED, t, self.state.phase, command=f"{action.name}: {reason}",
                       value=math.nan if action.value is None else action.value)
            return
        name, before = action.name, self.state.phase
        if name == RESET:
            self.segment += 1
            self.params = self.params.replace(V=self.values["belt_speed"], n=self.values["normal_load"])
            self.state = hybrid.initial_state(self.values["z0"], self.values["z_dot0"], self.params,
                                              tau0=self.state.tau)
            self._rebase(t, first_k=0)
            if self.halted:
                self.halted, self.status, self.message = False, hybrid.STATUS_OK, ""
            self._emit(EventKind.RESET, t, before)
            return
        value = float(action.value)
        if name in ("z0", "z_dot0"):
            self.values[name] = value
            return
        if name == "sample_rate":
            self.values[name] = value
            self._rebase(t, first_k=self._first_k(t))
            return
        if name in COMMANDED:
            if action.source == "parameter":
                self.values[name] = value
            self.params = self.params.replace(**{COMMANDED[name]: value})
            kind = EventKind.COMMAND_APPLIED
        else:
            self.values[name] = value
            self.params = self.params.replace(**{name: value})
            kind = EventKind.PARAMETERS_CHANGED
        self.state, reclassified = hybrid.reclassify(self.state, self.params)
        self._emit(kind, t, before, command=name, value=value)
        for event in reclassified:
            self._events.append(event_record(event, stamp_ns=t, segment=self.segment, params=self.params))
        if name == "omega":
            self._rebase(t, first_k=self._first_k(t))

    def _first_k(self, t: int) -> int:
        """Return 0 when the grid still owes a sample at ``t`` (it is then taken on the new grid), else 1."""
        return 0 if self.timeline.stamp_of(self.timeline.next_k) == t else 1

    def _rebase(self, t: int, *, first_k: int) -> None:
        self.timeline.rebase(base_ns=t, base_tau=self.state.tau, omega=self.params.omega,
                             sample_rate=self.values["sample_rate"], first_k=first_k)

    def _emit(self, kind: EventKind, t: int, phase_before: int, *, command: str = "", value: float = 0.0) -> None:
        s = self.state
        self._events.append(instant_record(
            kind, stamp_ns=t, segment=self.segment, tau=s.tau, z=s.z, z_dot=s.z_dot,
            contact_force=contact_force(s.z, s.z_dot, self.params), phase_before=phase_before,
            phase_after=s.phase, params=self.params, command=command, value=value))

    # -- computing ------------------------------------------------------------------------

    def _instant(self, t: int) -> None:
        """At instant ``t`` (the state is there): the actions due, then the sample stamped ``t`` if any."""
        if self._due(t) and t > self.t_ns and self._samples and int(self._samples[-1].stamps[-1]) == t:
            # Live actions arrive after the sample at the frontier was taken; not handed out yet,
            # it is taken again after them, as at every instant.
            last = self._samples[-1]
            if len(last.stamps) > 1:
                last.drop_last()
            else:
                self._samples.pop()
            self.timeline.next_k -= 1
        while self._due(t):
            _, _, action = self._schedule.pop(0)
            self._apply(action, t)
        timeline = self.timeline
        # What timeline.take_until(t) hands out, without its arrays in the usual cases (stamps
        # grow with the index): nothing (the next sample is later), or just the sample at t.
        first = timeline.stamp_of(timeline.next_k)
        if first > t:
            return
        if first == t and timeline.stamp_of(timeline.next_k + 1) > t:
            timeline.next_k += 1
        else:
            stamps, _ = timeline.take_until(t)
            if not (len(stamps) and int(stamps[-1]) == t):
                return
        s = self.state
        self._add_samples(np.array([t], dtype=np.int64), np.array([[s.tau, s.z, s.z_dot, float(s.phase)]]),
                          self.segment, self.params)

    def _compute(self, goal: int) -> None:
        """Extend the frontier to ``goal`` piece by piece (block grid and action times)."""
        self._instant(self._frontier)
        while self._frontier < goal and not self.halted:
            a = self._frontier
            if not self.reference:
                end = goal
                if self._schedule and a < self._schedule[0][0] < end:
                    end = self._schedule[0][0]
                if self._stretch(a, end):
                    continue
            b = min((a // self.block_ns + 1) * self.block_ns, goal)
            if self._schedule and a < self._schedule[0][0] < b:
                b = self._schedule[0][0]
            reached = self._piece(a, b)
            self._frontier = reached
            if reached == b:
                self._instant(b)

    def _stretch(self, a: int, end: int) -> bool:
        """
        Integrate the blocks from ``a`` to ``end`` (no action inside) in one compiled call; tell whether any was done.

        The same kernel calls, samples and event stamps as ``_piece`` and ``_instant`` block by
        block; it stops before a block that does not end cleanly and leaves it to ``_piece``.
        With no action due at ``end``, the sample stamped there (if any) is the state at ``end``,
        taken by the kernel as at the inner block ends (as ``_instant(end)`` takes it).
        """
        bn = self.block_ns
        timeline = self.timeline
        at_end = not self._due(end)
        stamps, taus = timeline.take_until(end if at_end else end - 1)
        last_sample = at_end and len(stamps) > 0 and int(stamps[-1]) == end
        if end <= (a // bn + 1) * bn:
            # One block (real time: most stretches): the arrays below for one bound, built from scalars.
            first = int(np.searchsorted(stamps, a, side="right"))
            last = int(np.searchsorted(stamps, end, side="left"))
            target = timeline.tau_at(end)
            if last > first:
                target = max(target, float(taus[last - 1]))
            bounds = np.array([end], dtype=np.int64)
            starts = np.array([a], dtype=np.int64)
            lo, hi = np.array([first]), np.array([last])
            boundary = np.array([last_sample])
            targets = np.array([target])
        else:
            bounds = np.append(np.arange((a // bn + 1) * bn, end, bn, dtype=np.int64), np.int64(end))
            starts = np.empty_like(bounds)
            starts[0] = a
            starts[1:] = bounds[:-1]
            lo = np.searchsorted(stamps, starts, side="right")
            hi = np.searchsorted(stamps, bounds, side="left")
            boundary = np.zeros(len(bounds), dtype=bool)
            inner = hi[:-1] < len(stamps)
            boundary[:-1][inner] = stamps[hi[:-1][inner]] == bounds[:-1][inner]
            boundary[-1] = last_sample
            targets = np.maximum(timeline.tau_at(bounds), np.where(hi > lo, taus[np.maximum(hi - 1, 0)], -math.inf)
                                 if len(taus) else -math.inf)
        samples = np.empty((len(stamps), 4))
        s = self.state
        done, t, z, v, phase, h, ns, ev, ev_blocks = blocks.run_blocks(
            s.tau, s.z, s.z_dot, int(s.phase), s.step_hint, hybrid._FIRST_STEP, hybrid.RTOL, hybrid.ATOL,
            hybrid.DEFAULT_MAX_EVENTS, *hybrid._kernel_constants(self.params), targets, taus, lo, hi, boundary,
            samples)
        timeline.next_k -= len(stamps) - ns
        if done == 0:
            return False
        params, segment = self.params, self.segment
        if len(ev):
            # what _piece stamps them with, for all at once: ns_at(tau) within the event's block
            stamps_ev = np.minimum(np.maximum(timeline.ns_at(ev[:, 1]), starts[ev_blocks]), bounds[ev_blocks])
            codes = ev[:, [0, 5, 6]].astype(np.int64).T.tolist()
            self._events.extend(located_records(
                stamps_ev.tolist(), codes[0], *ev[:, 1:5].T.tolist(), codes[1], codes[2], segment=segment,
                params=params))
        if ns:
            self._add_samples(stamps[:ns], samples[:ns], segment, params)
        self.state = hybrid.State(t, z, v, Phase(phase), h)
        self.status, self.message = hybrid.STATUS_OK, ""
        self._frontier = int(bounds[done - 1])
        if done == len(bounds):
            self._instant(self._frontier)
        return True

    def _piece(self, a: int, b: int) -> int:
        """Integrate from ``a`` to ``b`` [ns] with the samples stamped in (a, b); return the time reached."""
        stamps, taus = self.timeline.take_until(b - 1)
        tau_end = max(float(self.timeline.tau_at(b)), float(taus[-1]) if len(taus) else -math.inf)
        try:
            result = hybrid.advance(self.state, _dtau_reaching(self.state.tau, tau_end), self.params,
                                    sample_taus=taus)
        except Exception as err:  # an integrator bug must not take the driver (node, recording) down
            self.timeline.next_k -= len(stamps)
            self._halt(INTEGRATOR_ERROR, f"{type(err).__name__}: {err}; reset to go on", a)
            return a
        for event in result.events:
            stamp = min(max(self.timeline.ns_at(event.tau), a), b)
            self._events.append(event_record(event, stamp_ns=stamp, segment=self.segment, params=self.params))
        kept = min(len(result.samples), len(stamps))
        if kept:
            self._add_samples(stamps[:kept], result.samples[:kept], self.segment, self.params)
        self.state = result.state
        self.status = result.status
        if result.status == hybrid.STATUS_OK and kept == len(stamps):
            self.message = ""
            return b
        self.timeline.next_k -= len(stamps) - kept
        offset = (self.state.tau - self.timeline.base_tau) / self.timeline.omega * NS_PER_S
        reached = min(max(self.timeline.base_ns + math.floor(offset), a), b)
        message = result.message or f"integrator returned {kept} samples for {len(stamps)} requested"
        if reached <= a:
            self._halt(result.status, f"{message}; no progress at t={a / NS_PER_S:.9f} s: reset to go on", a)
            return a
        self.message = message
        self._emit(EventKind.STATUS, reached, self.state.phase, command=message)
        return reached

    def _halt(self, status: str, message: str, t: int) -> None:
        self.halted, self.status, self.message = True, status, message
        self._emit(EventKind.STATUS, t, self.state.phase, command=message)

    def _add_samples(self, stamps: np.ndarray, samples: np.ndarray, segment: int, params: Params) -> None:
        """Keep computed samples (later than those kept) until they are handed out."""
        if not (self._samples and self._samples[-1].extend(stamps, samples, segment, params)):
            self._samples.append(_Rows(stamps, samples, segment, params))

    def _release(self, t: int) -> Output:
        """Hand out the rows (and their payloads) and events stamped up to ``t``."""
        out = Output()
        events = self._events
        n_events = 0
        while n_events < len(events) and events[n_events].stamp_ns <= t:
            n_events += 1
        if n_events:
            out.events = events[:n_events]
            del events[:n_events]
        counts: list[int] = []
        for part in self._samples:
            stamps = part.stamps
            count = len(stamps) if stamps[-1] <= t else int(np.searchsorted(stamps, t, side="right"))
            if count:
                counts.append(count)
            if count < len(stamps):
                break
        if not counts:
            return out
        parts = self._samples[:len(counts)]
        for part in parts:
            if part.rows is None and len(part.stamps) <= _BUILT_WHOLE:
                part.build()  # a few samples (real time): built once, handed out over several calls
        if len(parts) == 1 and parts[0].rows is not None:
            # built already (the lookahead of an earlier call): a view of its rows
            out.states, out.payloads = parts[0].take(counts[0])
        else:
            # the rows built in place into one array, their payloads into a buffer kept from call to call
            total = sum(counts)
            rows = np.empty(total, dtype=STATE_DTYPE)
            if len(self._wire) < total:
                self._wire = np.empty((total + total // 4, STATE_SIZE), dtype=np.uint8)
            wire = self._wire[:total]
            start = 0
            for part, count in zip(parts, counts, strict=True):
                part.take_into(count, rows[start:start + count], wire[start:start + count])
                start += count
            out.states, out.payloads = rows, wire.tobytes()
        out.size = STATE_SIZE
        del self._samples[:len(parts) - (len(parts[-1].stamps) > 0)]
        return out


def _dtau_reaching(tau0: float, tau_end: float) -> float:
    """Return the smallest ``dtau >= 0`` with ``tau0 + dtau >= tau_end`` in floating point."""
    dtau = max(0.0, tau_end - tau0)
    while tau0 + dtau < tau_end:
        dtau = math.nextafter(dtau, math.inf)
    return dtau
