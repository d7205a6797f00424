"""
Event-driven integrator of the stick-slip dynamics (a Filippov system), exact in its events.

The motion is a sequence of phases (``model.Phase``): slip (``z_dot < V``, friction ``+mu*R``),
stick (``z_dot = V`` exactly, ``z = z0 + V*(tau - tau0)`` in closed form), overshoot
(``z_dot > V``, friction ``-mu*R``) and detachment (``R <= 0``, no friction). Inside a smooth
phase the state is advanced by adaptive DOP853 steps (``core.rk``, rtol = atol = 1e-12); each
phase boundary is an event function whose sign is checked at every accepted step, its root
bracketed on the step's dense output and found there by safeguarded Newton iterations, then
polished by Newton iterations on exact Runge-Kutta re-steps from the start of the step (below
rtol = 1e-10), so that event times are correct to about 1e-12 whatever the step or tick length
(at looser tolerances the dense output's root and state are kept: they are already closer than
the trajectory is accurate). The phase test at a step's end needs no extra evaluation (the
step returns the contact force there), and samples are read off the dense output (on numpy
arrays when a step holds many of them).
Each phase integrates its own field with the Stribeck law continued smoothly past ``z_dot = V``
(trial stages may cross it; the kink of ``|V - z_dot|`` would wreck the error control). Stick is
not integrated: its end is the first point, along ``z = z0 + V*(tau - tau0)``, where
``net_force_slip`` (stick-to-slip), ``net_force_overshoot`` (overshoot) or ``-R`` (detachment)
turns positive. These depend on ``z`` only, so their positive windows are found once per
parameter set, exactly and with no scan step (``stick_windows.window_arrays``, compiled; its
pure-Python oracle is ``stick.exit_windows``); the end of stick is the nearest window start ahead, and the stick-entry test is the same window lookup.
A step that starts on a boundary, moves inside and is outside again at its end is retried ten
times shorter, so that brief excursions (a short overshoot) are resolved, not skipped.

Two implementations of that one engine: ``advance``, ``step`` and ``simulate`` run the compiled
kernel (``core.kernel``, numba, cached on disk; ``warm_up`` compiles or loads it ahead of time),
the pure-Python ``_Engine`` here (``advance_reference``, ``simulate_reference``) is kept only as
the test oracle the kernel is checked against. Both take the field from ``core.field``.

Filippov's sliding condition on the switching line ``z_dot = V``: with ``F_req`` the force that
holds the slider (``model.required_stick_force``) the slip field there is
``z'' = -F_req + mu_s*R`` and the overshoot field is ``z'' = -F_req - mu_s*R`` (the Stribeck
coefficient is ``mu_s`` on both sides at zero relative speed). Sliding (stick) needs the slip
field to point up and the overshoot field down, i.e. ``|F_req| < mu_s*R``: exactly
``model.stick_holds``. A slip trajectory reaching ``z_dot = V`` therefore sticks if
``stick_holds(z)``, crosses into overshoot if ``net_force_overshoot(z) > 0`` and loses contact if
``R <= 0``; an overshoot trajectory coming down to ``V`` sticks if ``stick_holds(z)`` and
crosses into slip if ``net_force_slip(z) > 0``. On a window's boundary (a function exactly 0)
the side the slider moves to decides (``_first_exit``).

Each transition is one ``Event``; its kind names what happened: ``STICK_ONSET`` (into stick,
from slip, overshoot or a parameter change), ``STICK_TO_SLIP``, ``OVERSHOOT_START`` (into
overshoot from slip or stick), ``OVERSHOOT_END`` (overshoot to slip), ``DETACHMENT`` (into
detached from any phase) and ``CONTACT_REGAINED`` (detached to any phase; ``phase_after`` says
which). The number of events per call is bounded (``max_events``); reaching the bound is a
status on the result, not a hang, so a chattering (Zeno) sequence is reported.
"""

from __future__ import annotations

import bisect
import functools
import math
import sys
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from types import MappingProxyType

import numpy as np

from bistable_sim.core import field as _field_laws
from bistable_sim.core import rk
from bistable_sim.core.model import (
    Phase,
    contact_force,
    net_force_overshoot,
    net_force_slip,
)
from bistable_sim.core.params import Params

RTOL = 1e-12
ATOL = 1e-12
# Tolerance of the phase-consistency checks in ``reclassify``: states put on a phase boundary by
# an event (z_dot = V, R = 0, net force = 0) sit there to rounding and must keep their phase.
PHASE_TOL = 1e-12
DEFAULT_MAX_EVENTS = 10000
_FIRST_STEP = 0.05
_NEWTON_ITERATIONS = 2
# Below this rtol event roots found on the dense output are polished on exact re-steps.
_POLISH_RTOL = 1e-10
_MAX_STALLED = 50
# Excursions from a boundary shorter than this (relative to max(1, |tau|)) count as grazing.
_MIN_EXCURSION = 1e-12
_SHRINK = object()
# From this many samples in one step on, the dense output is evaluated on a numpy array at once.
_VECTOR_SAMPLES = 16

STATUS_OK = "ok"
STATUS_EVENT_LIMIT = "event_limit"
STATUS_STEP_FAILURE = "step_failure"


class EventKind(IntEnum):
    """Kind of an event; values equal the ``KIND_*`` constants of ``StickSlipEvent.msg``."""

    STICK_ONSET = 0
    STICK_TO_SLIP = 1
    OVERSHOOT_START = 2
    OVERSHOOT_END = 3
    DETACHMENT = 4
    CONTACT_REGAINED = 5
    COMMAND_APPLIED = 6
    RESET = 7
    STATUS = 8
    COMMAND_REJECTED = 9
    PARAMETERS_CHANGED = 10


@dataclass(frozen=True)
class State:
    """
    Dimensionless state of the slider: time ``tau``, position ``z``, velocity ``z_dot``, phase.

    ``step_hint`` is the integrator's proposed next step size (0 when unknown); it carries the
    step-size controller across calls and takes no part in comparisons.
    """

    tau: float
    z: float
    z_dot: float
    phase: Phase
    step_hint: float = field(default=0.0, compare=False, repr=False)


@dataclass(frozen=True)
class Event:
    """A phase transition at dimensionless time ``tau`` with the state and contact force ``R`` there."""

    kind: EventKind
    tau: float
    z: float
    z_dot: float
    contact_force: float
    phase_before: Phase
    phase_after: Phase


@dataclass(frozen=True)
class StepResult:
    """
    Result of ``advance``.

    ``samples`` has shape (k, 4), columns tau, z, z_dot, phase, one row per requested sample
    time (exact there; at an event time the state just after it). ``status`` is ``"ok"``,
    ``"event_limit"`` (``max_events`` reached: ``state.tau`` is then the last event's time,
    before the requested end) or ``"step_failure"``; ``message`` explains.
    """

    state: State
    events: list[Event]
    samples: np.ndarray
    status: str = STATUS_OK
    message: str = ""


@dataclass(frozen=True)
class Trajectory:
    """
    Result of ``simulate``: arrays of shape (k,) ``tau``, ``z``, ``z_dot``, ``phase``.

    The rows are at ``t_eval`` when given, else at the start, every accepted integrator step,
    both ends of each stick interval and every event (with the phase after it). ``sol`` is a
    ``DenseSolution`` when ``dense=True`` was asked, else None. ``status``/``message`` as in
    ``StepResult``.
    """

    tau: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    phase: np.ndarray
    events: list[Event]
    status: str
    message: str
    sol: DenseSolution | None = None

    @property
    def final_state(self) -> State:
        """Return the state at the last row."""
        return State(
            float(self.tau[-1]), float(self.z[-1]), float(self.z_dot[-1]), Phase(int(self.phase[-1]))
        )


class DenseSolution:
    """
    Continuous trajectory over ``[tau_start, tau_end]``: the dense output of every step.

    Calling it with times (any shape) returns an array of shape (..., 2): ``z``, ``z_dot``.
    Between events it is the 7th-order DOP853 interpolant, in stick the exact line.
    """

    def __init__(self, segments: list[tuple[float, float, object, Phase]], rows: np.ndarray | None = None) -> None:
        self._segments = segments
        self._starts = np.array([s[0] for s in segments])
        self._rows = rows

    @property
    def rows(self) -> np.ndarray | None:
        """Return the same pieces as ``core.kernel``'s dense segment rows when the kernel made them, else None."""
        return self._rows

    @property
    def segments(self) -> list[tuple[float, float, object, Phase]]:
        """Return the pieces ``(tau0, tau1, interpolant, phase)``; in stick the interpolant is ``(z0, V)``."""
        return self._segments

    @property
    def tau_start(self) -> float:
        """Return the first time covered."""
        return self._segments[0][0]

    @property
    def tau_end(self) -> float:
        """Return the last time covered."""
        return self._segments[-1][1]

    def __call__(self, tau: float | np.ndarray) -> np.ndarray:
        """Return ``(z, z_dot)`` at the given times (clipped to the covered interval)."""
        taus = np.asarray(tau, dtype=float)
        flat = taus.ravel()
        idx = np.clip(np.searchsorted(self._starts, flat, side="right") - 1, 0, len(self._segments) - 1)
        out = np.empty((flat.size, 2))
        for k, (t, i) in enumerate(zip(flat.tolist(), idx.tolist(), strict=True)):
            t0, t1, seg, _phase = self._segments[i]
            t = min(max(t, t0), t1)
            if isinstance(seg, rk.Dense):
                out[k] = seg(t)
            else:
                z0, v0 = seg
                out[k] = (z0 + v0 * (t - t0), v0)
        return out.reshape((*taus.shape, 2))


def _event_kind(before: Phase, after: Phase) -> EventKind:
    if before is Phase.DETACHED:
        return EventKind.CONTACT_REGAINED
    if after is Phase.DETACHED:
        return EventKind.DETACHMENT
    if after is Phase.STICK:
        return EventKind.STICK_ONSET
    if after is Phase.OVERSHOOT:
        return EventKind.OVERSHOOT_START
    if before is Phase.OVERSHOOT:
        return EventKind.OVERSHOOT_END
    return EventKind.STICK_TO_SLIP


def _phase_at_belt_speed(z: float, params: Params) -> Phase:
    """
    Return the phase a slider at ``z`` with ``z_dot = V`` takes (the Filippov rule).

    Detached where ``R < 0``, else slip where ``net_force_slip > 0``, overshoot where
    ``net_force_overshoot > 0``, else stick; on a boundary the side ahead (direction of ``V``)
    decides. The same exact test as the end of stick (``_Field.stick_exit``).
    """
    return _belt_phase(_stick_windows(params), z, params.V)


def classify(z: float, z_dot: float, params: Params) -> Phase:
    """
    Return the phase of a fresh state ``(z, z_dot)``.

    Detached when ``R <= 0``; else slip below the belt speed, overshoot above it, and on
    ``z_dot = V`` the Filippov rule (stick when static friction holds, else the side the net
    force pushes to).
    """
    if contact_force(z, z_dot, params) <= 0.0:
        return Phase.DETACHED
    if z_dot < params.V:
        return Phase.SLIP
    if z_dot > params.V:
        return Phase.OVERSHOOT
    return _phase_at_belt_speed(z, params)


def initial_state(z0: float, z_dot0: float, params: Params, *, tau0: float = 0.0) -> State:
    """Return the state at ``(z0, z_dot0)`` and time ``tau0`` with its phase classified."""
    for name, value in (("z0", z0), ("z_dot0", z_dot0), ("tau0", tau0)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    return State(float(tau0), float(z0), float(z_dot0), classify(z0, z_dot0, params))


def _consistent(state: State, params: Params) -> bool:
    z, v, V = state.z, state.z_dot, params.V
    R = contact_force(z, v, params)
    if state.phase is Phase.STICK:
        return (
            v == V
            and net_force_slip(z, params) <= PHASE_TOL
            and net_force_overshoot(z, params) <= PHASE_TOL
            and R > -PHASE_TOL
        )
    if state.phase is Phase.SLIP:
        return v <= V + PHASE_TOL and R > -PHASE_TOL
    if state.phase is Phase.OVERSHOOT:
        return v >= V - PHASE_TOL and R > -PHASE_TOL
    return R <= PHASE_TOL


def reclassify(state: State, params: Params) -> tuple[State, list[Event]]:
    """
    Re-evaluate the phase of ``state`` under (possibly new) parameters.

    A state whose phase still holds (to ``PHASE_TOL``) is returned unchanged with no event.
    Otherwise the velocity is kept (a slider stuck at an old belt speed moves at that speed and
    is now slipping or overshooting relative to the new one) and the phase is classified
    afresh, with one event at ``state.tau``.
    """
    if _consistent(state, params):
        return state, []
    if (
        state.phase is Phase.STICK
        and abs(state.z_dot - params.V) <= PHASE_TOL * (1.0 + params.V)
        and _phase_at_belt_speed(state.z, params) is Phase.STICK
    ):
        # A belt speed changed by rounding only: still stuck, at the new speed.
        return State(state.tau, state.z, params.V, Phase.STICK, state.step_hint), []
    if state.phase is Phase.STICK and state.z_dot == params.V:
        after = _phase_at_belt_speed(state.z, params)
    else:
        after = classify(state.z, state.z_dot, params)
    if after is state.phase:
        return state, []
    new = State(state.tau, state.z, state.z_dot, after, state.step_hint)
    event = Event(
        _event_kind(state.phase, after),
        state.tau,
        state.z,
        state.z_dot,
        contact_force(state.z, state.z_dot, params),
        state.phase,
        after,
    )
    return new, [event]


# Sign of the friction force in each smooth phase (``rk.step_friction``'s ``sign``).
_FRICTION_SIGN = MappingProxyType({Phase.SLIP: 1.0, Phase.OVERSHOOT: -1.0, Phase.DETACHED: 0.0})


class _Field:
    """
    The vector field, event functions and transitions of each phase for fixed parameters.

    Made once per ``advance`` call (the node's tick): the event functions are built and the
    stick exit windows (``_stick_windows``, cached per parameter set) fetched on first use only.
    """

    def __init__(self, p: Params) -> None:
        self.p = p
        zeta, alpha, n, V = p.zeta, p.alpha, p.n, p.V
        mu_k, dmu, d = p.mu_k, p.mu_s - p.mu_k, p.d
        # The arguments of ``rk.step_friction`` / ``rk.dense_friction`` after ``sign``.
        self.constants = (zeta, alpha, n, V, mu_k, dmu, d)

        def make(sign: float) -> Callable[[float, float], float]:
            # ``field.phase_acceleration``: the Stribeck law continued smoothly from the phase's
            # own side (Runge-Kutta stages that step across z_dot = V must not see its kink).
            sd, sdV, smk, sdmu = _field_laws.phase_constants(sign, V, p.mu_s, mu_k, d)
            law = _field_laws.phase_acceleration

            def accel(z: float, v: float) -> float:
                return law(z, v, zeta, alpha, n, sd, sdV, smk, sdmu)

            return accel

        self.accel = {Phase.SLIP: make(1.0), Phase.OVERSHOOT: make(-1.0), Phase.DETACHED: make(0.0)}
        self._R: Callable[[float, float], float] | None = None
        self._guards: dict[Phase, tuple[tuple[Callable, Callable, str], ...]] | None = None
        self._windows: _Windows | None = None

    @property
    def R(self) -> Callable[[float, float], float]:
        """Return the contact force ``R(z, z_dot)``."""
        if self._R is None:
            zeta, alpha, n = self.constants[:3]
            law = _field_laws.contact_force

            # ``field.contact_force`` is what ``rk.step_friction`` computes as ``R1`` (same
            # rounding): the engine tests a step's end with ``R1`` and the guards agree to the bit.
            def R(z: float, v: float) -> float:
                return law(z, v, zeta, alpha, n)

            self._R = R
        return self._R

    @property
    def guards(self) -> dict[Phase, tuple[tuple[Callable, Callable, str], ...]]:
        """Return each phase's boundaries ``(g, dg/dtau, which)``, ``g < 0`` inside the phase."""
        if self._guards is None:
            zeta, alpha, _n, V = self.constants[:4]
            R = self.R
            rate = _field_laws.contact_force_rate

            def dR(z: float, v: float, a: float) -> float:
                return rate(z, v, a, zeta, alpha)

            self._guards = {
                Phase.SLIP: (
                    (lambda z, v: v - V, lambda z, v, a: a, "v"),
                    (lambda z, v: -R(z, v), lambda z, v, a: -dR(z, v, a), "R"),
                ),
                Phase.OVERSHOOT: (
                    (lambda z, v: V - v, lambda z, v, a: -a, "v"),
                    (lambda z, v: -R(z, v), lambda z, v, a: -dR(z, v, a), "R"),
                ),
                Phase.DETACHED: ((R, dR, "R"),),
            }
        return self._guards

    def transition(self, phase: Phase, which: str, z: float, v: float) -> tuple[Phase, float]:
        """Return the phase after crossing boundary ``which`` of ``phase`` at ``(z, v)``, and the velocity."""
        p = self.p
        if phase is Phase.DETACHED:
            if v == p.V:
                return _belt_phase(self.stick_windows, z, p.V), v
            return (Phase.SLIP if v < p.V else Phase.OVERSHOOT), v
        if which == "R":
            return Phase.DETACHED, v
        v = p.V
        after = _belt_phase(self.stick_windows, z, p.V)
        if (after is Phase.SLIP and phase is Phase.SLIP) or (
            after is Phase.OVERSHOOT and phase is Phase.OVERSHOOT
        ):
            # Grazing the switching line from the side the field points back to: no transition.
            return phase, v
        return after, v

    @property
    def stick_windows(self) -> _Windows:
        """Return the stick exit windows of these parameters (``_stick_windows``), made on first use."""
        if self._windows is None:
            self._windows = _stick_windows(self.p)
        return self._windows

    def stick_exit(self, t0: float, z0: float, t_end: float) -> tuple[float, Phase] | None:
        """
        Return ``(tau, phase_after)`` of the end of a stick interval started at ``(t0, z0)``.

        None when stick lasts beyond ``t_end``. The exit is the first point from ``z0`` in the
        direction of ``V`` where ``net_force_slip``, ``net_force_overshoot`` or ``-R`` turns
        positive: the nearest start of one of their exact positive windows
        (``stick.exit_windows``), reached at ``tau = t0 + (z_exit - z0)/V``. There is no scan
        step, so a window of any width is found. With ``V = 0`` stick never ends unless the
        slider is already outside.
        """
        if t_end <= t0:
            return None
        hit = _first_exit(self.stick_windows, z0, self.p.V)
        if hit is None:
            return None
        z_exit, after = hit
        t = t0 if z_exit == z0 else t0 + (z_exit - z0) / self.p.V
        if t > t_end:
            return None
        return t, after


# Per exit phase, in priority order: the sorted starts and ends of the windows of ``z`` where its
# exit function is positive.
_Windows = tuple[tuple[tuple[float, ...], tuple[float, ...], Phase], ...]
_WINDOW_KEYS = (
    ("detachment", Phase.DETACHED),
    ("stick_to_slip", Phase.SLIP),
    ("overshoot", Phase.OVERSHOOT),
)


@functools.lru_cache(maxsize=256)
def _stick_windows(params: Params) -> _Windows:
    """
    Return the exit windows of ``params`` (``_window_arrays``) as tuples.

    A pure function of the frozen parameters, cached: a node ticking with unchanged parameters
    computes them once. Order (the priority when several functions turn positive at one point):
    detachment, stick-to-slip, overshoot, as in ``_phase_at_belt_speed``.
    """
    ws, we, wn = _window_arrays(params)
    return tuple(
        (tuple(ws[k, : wn[k]].tolist()), tuple(we[k, : wn[k]].tolist()), phase)
        for k, (_key, phase) in enumerate(_WINDOW_KEYS)
    )


def _first_exit(windows: _Windows, z0: float, V: float) -> tuple[float, Phase] | None:
    """
    Return ``(z_exit, phase_after)``: the first point from ``z0`` along ``V`` where stick fails.

    ``z_exit == z0`` when ``z0`` is already outside: inside a window, or on its boundary with
    the window just ahead (windows count as ``[a, b)`` for ``V > 0``, ``(a, b]`` for ``V < 0``,
    ``(a, b)`` for ``V = 0``). None when stick holds for good.
    """
    best: tuple[float, Phase] | None = None
    for starts, ends, phase in windows:
        if V > 0.0:
            j = bisect.bisect_right(ends, z0)
            if j == len(ends):
                continue
            z_exit = starts[j] if starts[j] > z0 else z0
            if best is None or z_exit < best[0]:
                best = (z_exit, phase)
        elif V < 0.0:
            j = bisect.bisect_left(starts, z0) - 1
            if j < 0:
                continue
            z_exit = ends[j] if ends[j] < z0 else z0
            if best is None or z_exit > best[0]:
                best = (z_exit, phase)
        else:
            j = bisect.bisect_left(starts, z0) - 1
            if j >= 0 and ends[j] > z0:
                return z0, phase
    return best


def _belt_phase(windows: _Windows, z: float, V: float) -> Phase:
    """Return the phase at ``z`` with ``z_dot = V``: stick unless ``_first_exit`` is at ``z`` itself."""
    hit = _first_exit(windows, z, V)
    return Phase.STICK if hit is None or hit[0] != z else hit[1]


def _dense_root(
    accel: Callable[[float, float], float], g: Callable, dg: Callable, d: rk.Dense,
    ta: float, tb: float, ga: float, gb: float,
) -> float:
    """
    Return the root of ``g`` along the dense output ``d`` in ``[ta, tb]`` (``ga < 0 <= gb``).

    Newton's method from the secant guess, kept inside the shrinking bracket (bisection when a
    Newton step leaves it), to ``1e-14`` in time.
    """
    t = ta + (tb - ta) * ga / (ga - gb)
    for _ in range(60):
        z, v = d(t)
        gt = g(z, v)
        if gt == 0.0:
            return t
        if gt < 0.0:
            ta = t
        else:
            tb = t
        slope = dg(z, v, accel(z, v))
        tn = t - gt / slope if slope != 0.0 else 0.5 * (ta + tb)
        tol = 1e-14 * max(1.0, abs(t))
        if abs(tn - t) <= tol and ta <= tn <= tb:
            return tn
        if not ta < tn < tb:
            tn = 0.5 * (ta + tb)
        if tb - ta <= tol:
            return tn
        t = tn
    return t


class _Engine:
    """
    The pure-Python engine: one run from a state to an end time (``advance_reference``, ``simulate_reference``).

    Kept only as the test oracle of the compiled kernel (``core.kernel.run`` is this loop,
    statement for statement); the public functions do not use it.
    """

    def __init__(
        self,
        params: Params,
        *,
        sample_taus: Sequence[float] | np.ndarray | None = None,
        record_steps: bool = False,
        dense: bool = False,
        max_events: int = DEFAULT_MAX_EVENTS,
        stop_on: frozenset[EventKind] = frozenset(),
        rtol: float = RTOL,
        atol: float = ATOL,
    ) -> None:
        _check_tolerances(rtol, atol)
        self.rtol = rtol
        self.atol = atol
        self.field = _Field(params)
        self.stop_on = stop_on
        self.stopped = False
        self.params = params
        at: list[float] = [] if sample_taus is None else np.asarray(sample_taus, dtype=float).ravel().tolist()
        if at != sorted(at) or not all(map(math.isfinite, at)):
            raise ValueError("sample_taus must be finite and ascending")
        self.samples_at = at
        self._samples_array: np.ndarray | None = None
        self.sample_index = 0
        # Rows tau, z, z_dot, phase of the samples written so far: ``samples[:n_samples]``.
        self.samples = np.empty((len(at), 4))
        self.n_samples = 0
        self.record_steps = record_steps
        self.rows: list[tuple[float, float, float, float]] = []
        self.dense = dense
        self.segments: list[tuple[float, float, object, Phase]] = []
        self.max_events = max_events
        self.events: list[Event] = []
        self.status = STATUS_OK
        self.message = ""
        self._event_dense: rk.Dense | None = None

    @property
    def samples_array(self) -> np.ndarray:
        """Return the sample times as an array (for the vectorised evaluations)."""
        if self._samples_array is None:
            self._samples_array = np.array(self.samples_at)
        return self._samples_array

    def _emit_dense(self, t1: float, d: rk.Dense, phase: Phase) -> None:
        """Write the samples with time < ``t1`` from the step's dense output ``d``."""
        at = self.samples_at
        i = self.sample_index
        if i >= len(at) or at[i] >= t1:
            return
        j = bisect.bisect_left(at, t1, i)
        out = self.samples
        k = self.n_samples
        if j - i >= _VECTOR_SAMPLES:
            taus = self.samples_array[i:j]
            rows = out[k : k + j - i]
            rows[:, 0] = taus
            rows[:, 1], rows[:, 2] = d.many(taus)
            rows[:, 3] = float(phase)
            k += j - i
        else:
            ph = float(phase)
            for m in range(i, j):
                tm = at[m]
                z, v = d(tm)
                out[k] = (tm, z, v, ph)
                k += 1
        self.n_samples = k
        self.sample_index = j

    def _emit_line(self, t1: float, t0: float, z0: float, slope: float, v: float, phase: Phase) -> None:
        """Write the samples with time < ``t1`` of the motion ``z = z0 + slope*(tau - t0)``, ``z_dot = v``."""
        at = self.samples_at
        i = self.sample_index
        if i >= len(at) or at[i] >= t1:
            return
        j = bisect.bisect_left(at, t1, i)
        out = self.samples
        k = self.n_samples
        if j - i >= _VECTOR_SAMPLES:
            rows = out[k : k + j - i]
            taus = self.samples_array[i:j]
            rows[:, 0] = taus
            rows[:, 1] = z0 + slope * (taus - t0)
            rows[:, 2] = v
            rows[:, 3] = float(phase)
            k += j - i
        else:
            ph = float(phase)
            for m in range(i, j):
                tm = at[m]
                out[k] = (tm, z0 + slope * (tm - t0), v, ph)
                k += 1
        self.n_samples = k
        self.sample_index = j

    def _add_event(self, event: Event) -> None:
        self.events.append(event)
        if event.kind in self.stop_on:
            self.stopped = True

    def _row(self, t: float, z: float, v: float, phase: Phase) -> None:
        if self.record_steps:
            self.rows.append((t, z, v, float(phase)))

    def run(self, state: State, tau_end: float) -> State:
        """Advance ``state`` to ``tau_end`` (or to the event bound) and return the final state."""
        p = self.params
        V = p.V
        state, ev = reclassify(state, p)
        self.events.extend(ev)
        t, z, v, phase = state.tau, state.z, state.z_dot, state.phase
        h = state.step_hint if state.step_hint > 0.0 else _FIRST_STEP
        self._row(t, z, v, phase)
        samples_at = self.samples_at
        n_at = len(samples_at)
        # Samples before the start (e.g. a t_eval that begins at tau0 exactly) come first.
        if self.sample_index < n_at and samples_at[self.sample_index] < t:
            self.sample_index = bisect.bisect_left(samples_at, t, self.sample_index)
        fld = self.field
        rtol, atol = self.rtol, self.atol
        step, step_factor, dense_friction = rk.step_friction, rk.step_factor, rk.dense_friction
        constants = fld.constants
        c_zeta, c_alpha, c_n, _, c_mu_k, c_dmu, c_d = constants  # passed one by one: cheaper than *
        safety, exponent = rk.SAFETY, rk.ERROR_EXPONENT
        min_factor, max_factor = rk.MIN_FACTOR, rk.MAX_FACTOR
        dense, record, rows = self.dense, self.record_steps, self.rows

        a_at: tuple[float, float] | None = None  # acceleration at the end of the last step
        # The last accepted full step of the controller: its size (0 when none) and error**exponent.
        h_prev = 0.0
        factor_prev = 1.0
        last_t = t
        stalled = 0
        while t < tau_end:
            stalled = stalled + 1 if t == last_t else 0
            last_t = t
            if stalled > _MAX_STALLED:
                self.status = STATUS_EVENT_LIMIT
                self.message = f"no progress at tau={t!r} in phase {phase.name}: grazing a phase boundary"
                break
            if len(self.events) >= self.max_events:
                self.status = STATUS_EVENT_LIMIT
                self.message = (
                    f"stopped at tau={t!r} after {len(self.events)} events (max_events={self.max_events}):"
                    " chattering or a Zeno sequence near a phase boundary"
                )
                break
            if phase is Phase.STICK:
                exit_ = fld.stick_exit(t, z, tau_end)
                t1 = tau_end if exit_ is None else exit_[0]
                t0, z0 = t, z
                self._emit_line(t1, t0, z0, V, V, phase)
                if dense:
                    self.segments.append((t0, t1, (z0, V), phase))
                z = z0 + V * (t1 - t0)
                t = t1
                v = V
                if exit_ is not None:
                    after = exit_[1]
                    self._add_event(
                        Event(_event_kind(phase, after), t, z, v, contact_force(z, v, p), phase, after)
                    )
                    phase = after
                self._row(t, z, v, phase)
                if self.stopped:
                    break
                continue
            sign = _FRICTION_SIGN[phase]
            phase_value = float(phase)
            if a_at is not None and a_at[0] == t:
                a = a_at[1]
            else:
                a = fld.accel[phase](z, v)
                h_prev = 0.0
            hit = None
            # The hot loop: steps inside one smooth phase until an event or the end.
            while t < tau_end:
                rejected = False
                while True:
                    hh = h if h < tau_end - t else tau_end - t
                    s = step(z, v, a, hh, rtol, atol, sign, c_zeta, c_alpha, c_n, V, c_mu_k, c_dmu, c_d)
                    err = s.error
                    if err <= 1.0:
                        if hh == h:
                            if err > 0.0:
                                factor = err**exponent
                                if h_prev > 0.0:
                                    # Gustafsson's predictive controller: anticipates errors that
                                    # grow along the trajectory (the Stribeck layer near z_dot = V).
                                    # ``(err/err_prev)**exponent`` from the stored power.
                                    predicted = (hh / h_prev) * factor / factor_prev
                                    factor_prev = factor
                                    if predicted < 1.0:
                                        factor *= predicted
                                else:
                                    factor_prev = factor
                                factor *= safety
                                if factor > max_factor:
                                    factor = max_factor
                                elif factor < min_factor:
                                    factor = min_factor
                                h_prev = hh
                            else:
                                factor = max_factor
                                h_prev = 0.0
                            h = hh * (factor if not rejected or factor < 1.0 else 1.0)
                        break
                    rejected = True
                    h = hh * step_factor(err)
                    if h < 1e-14 * max(1.0, abs(t)):
                        self.status = STATUS_STEP_FAILURE
                        self.message = f"step size underflow at tau={t!r} in phase {phase.name}"
                        return State(t, z, v, phase, h)
                t1 = tau_end if hh == tau_end - t else t + hh
                # Still inside the phase at the step's end (``R1``: the contact force there)?
                if sign > 0.0:
                    inside = s.v1 < V and s.R1 > 0.0
                elif sign < 0.0:
                    inside = s.v1 > V and s.R1 > 0.0
                else:
                    inside = s.R1 <= 0.0
                dense_out: rk.Dense | None = None
                if not inside:
                    self._event_dense = None
                    hit = self._first_event(phase, sign, t, s, t1)
                    if hit is _SHRINK:
                        h = 0.1 * hh
                        hit = None
                        continue
                    dense_out = self._event_dense
                if dense_out is None and (
                    dense or (self.sample_index < n_at and samples_at[self.sample_index] < t1)
                ):
                    dense_out = dense_friction(t, s, sign, *constants)
                if hit is not None:
                    break
                if dense_out is not None:
                    self._emit_dense(t1, dense_out, phase)
                    if dense:
                        self.segments.append((t, t1, dense_out, phase))
                t, z, v, a = t1, s.z1, s.v1, s.a1
                if record:
                    rows.append((t, z, v, phase_value))
            a_at = (t, a)
            if hit is None:
                continue
            te, ze, ve, which = hit
            if dense_out is not None:
                self._emit_dense(te, dense_out, phase)
                if dense:
                    self.segments.append((t, te, dense_out, phase))
            after, ve = fld.transition(phase, which, ze, ve)
            t, z, v = te, ze, ve
            if after is not phase:
                self._add_event(
                    Event(_event_kind(phase, after), t, z, v, contact_force(z, v, p), phase, after)
                )
                phase = after
            self._row(t, z, v, phase)
            if self.stopped:
                break
        final = State(t, z, v, phase, h)
        if self.status == STATUS_OK and not self.stopped:
            self._emit_line(math.nextafter(tau_end, math.inf), t, z, 0.0, v, phase)
        return final

    def _first_event(
        self, phase: Phase, sign: float, t: float, s: rk.RKStep, t1: float
    ) -> tuple[float, float, float, str] | object | None:
        """
        Return the earliest boundary crossing ``(tau, z, z_dot, which)`` inside the accepted step ``s``.

        ``_SHRINK`` when the step starts on a boundary, moves inside and is outside again at its
        end: the excursion must be resolved by a shorter step. The step's dense output, when it
        was needed, is left in ``_event_dense``.
        """
        best: tuple[float, float, float, str] | None = None
        accel = self.field.accel[phase]
        for g, dg, which in self.field.guards[phase]:
            g1 = g(s.z1, s.v1)
            if g1 < 0.0 or (phase is Phase.DETACHED and g1 == 0.0):
                continue
            g0 = g(s.z0, s.v0)
            if g0 >= 0.0:
                if dg(s.z0, s.v0, s.a0) <= 0.0 and s.h > _MIN_EXCURSION * max(1.0, abs(t)):
                    # On the boundary and moving inside (or not off it yet: an exact event root
                    # can make the rate exactly 0), yet outside again at the step's end: a short
                    # excursion (e.g. a brief overshoot): resolve it with a smaller step.
                    return _SHRINK
                te, ze, ve = t, s.z0, s.v0
            else:
                d = self._event_dense
                if d is None:
                    d = self._event_dense = rk.dense_friction(t, s, sign, *self.field.constants)
                root = t1 if g1 == 0.0 else _dense_root(accel, g, dg, d, t, t1, g0, g1)
                if self.rtol >= _POLISH_RTOL:
                    # Loose tolerances: the dense-output root and state are already closer than
                    # the trajectory itself is accurate.
                    te = root
                    ze, ve = d(te)
                else:
                    te, ze, ve = self._polish(accel, g, dg, sign, t, s, root, t1)
            if best is None or te < best[0]:
                best = (te, ze, ve, which)
        return best

    def _polish(
        self,
        accel: Callable[[float, float], float],
        g: Callable,
        dg: Callable,
        sign: float,
        t: float,
        s: rk.RKStep,
        root: float,
        t1: float,
    ) -> tuple[float, float, float]:
        """Refine an event time by Newton iterations on exact RK re-steps from the step start."""
        te = root
        ze, ve = self._restep(sign, s, te - t)
        for _ in range(_NEWTON_ITERATIONS):
            slope = dg(ze, ve, accel(ze, ve))
            if slope == 0.0 or not math.isfinite(slope):
                break
            tn = te - g(ze, ve) / slope
            if not t <= tn <= t1:
                break
            if abs(tn - te) <= 1e-14 * max(1.0, abs(te)):
                break
            te = tn
            ze, ve = self._restep(sign, s, te - t)
        return te, ze, ve

    def _restep(self, sign: float, s: rk.RKStep, dt: float) -> tuple[float, float]:
        if dt <= 0.0:
            return s.z0, s.v0
        r = rk.step_friction(s.z0, s.v0, s.a0, dt, self.rtol, self.atol, sign, *self.field.constants)
        return r.z1, r.v1


def _check_duration(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def advance_reference(
    state: State,
    dtau: float,
    params: Params,
    *,
    sample_taus: Sequence[float] | np.ndarray | None = None,
    max_events: int = DEFAULT_MAX_EVENTS,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> StepResult:
    """``advance`` on the pure-Python engine: the test oracle of the compiled kernel."""
    _check_duration("dtau", dtau)
    engine = _Engine(params, sample_taus=sample_taus, max_events=max_events, rtol=rtol, atol=atol)
    final = engine.run(state, state.tau + dtau)
    samples = engine.samples[: engine.n_samples]
    return StepResult(final, engine.events, samples, engine.status, engine.message)


def advance(
    state: State,
    dtau: float,
    params: Params,
    *,
    sample_taus: Sequence[float] | np.ndarray | None = None,
    max_events: int = DEFAULT_MAX_EVENTS,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> StepResult:
    """
    Advance ``state`` by ``dtau`` (dimensionless) under ``params``, exactly, whatever ``dtau``.

    The phase is re-evaluated first (``reclassify``: parameters may have changed since the
    previous call; its event, if any, comes first). ``sample_taus`` (ascending) are the times in
    ``(state.tau, state.tau + dtau]`` where the state is wanted; ``samples`` holds them, shape
    (k, 4). All events inside the interval are returned in order with their exact times.
    ``rtol``/``atol``: the Runge-Kutta error tolerances (defaults ``RTOL``, ``ATOL``).
    """
    _check_duration("dtau", dtau)
    _check_tolerances(rtol, atol)
    at = _sample_times(sample_taus)
    samples = np.empty((at.shape[0], 4))
    final, events, n_samples, _rows, _segs, status, message = _run_kernel(
        params, state, state.tau + dtau, at=at, samples=samples, ns=0, si=0,
        record=False, dense=False, max_events=max_events, stop_mask=0, rtol=rtol, atol=atol,
    )
    return StepResult(final, events, samples[:n_samples], status, message)


def step(state: State, dtau: float, params: Params) -> tuple[State, list[Event]]:
    """
    Advance ``state`` by ``dtau`` and return the new state and the events on the way.

    The node's real-time tick: ``advance`` without samples. When the event bound is hit the
    returned state is the last event's (earlier than ``state.tau + dtau``); use ``advance`` to
    see the status.
    """
    result = advance(state, dtau, params)
    return result.state, result.events


def simulate_reference(
    state0: State,
    tau_end: float,
    params: Params,
    *,
    t_eval: Sequence[float] | np.ndarray | None = None,
    dense: bool = False,
    max_events: int = 100000,
    stop_on: Collection[EventKind] = (),
    rtol: float = RTOL,
    atol: float = ATOL,
) -> Trajectory:
    """
    Integrate from ``state0`` to the absolute time ``tau_end`` (dimensionless) and return the trajectory.

    With ``t_eval`` (ascending, within ``[state0.tau, tau_end]``) the rows are exactly there;
    otherwise at the internal steps and events. ``dense=True`` adds a ``DenseSolution``.
    ``stop_on``: event kinds that end the run at their first occurrence (a Poincare section:
    the last row is then the event's state, and ``t_eval`` rows after it are missing).
    """
    if not math.isfinite(tau_end) or tau_end < state0.tau:
        raise ValueError(f"tau_end must be finite and >= state0.tau = {state0.tau!r}, got {tau_end!r}")
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float)
        if t_eval.size and (np.any(np.diff(t_eval) < 0) or t_eval[0] < state0.tau or t_eval[-1] > tau_end):
            raise ValueError("t_eval must be ascending and within [state0.tau, tau_end]")
    engine = _Engine(
        params,
        sample_taus=t_eval,
        record_steps=t_eval is None,
        dense=dense,
        max_events=max_events,
        stop_on=frozenset(stop_on), rtol=rtol, atol=atol,
    )
    if t_eval is not None and t_eval.size and t_eval[0] == state0.tau:
        start, _ = reclassify(state0, params)
        engine.samples[0] = (start.tau, start.z, start.z_dot, float(start.phase))
        engine.n_samples = engine.sample_index = 1
    engine.run(state0, tau_end)
    if t_eval is not None:
        rows = engine.samples[: engine.n_samples]
    else:
        rows = np.array(engine.rows, dtype=float).reshape(-1, 4)
    sol = DenseSolution(engine.segments) if dense and engine.segments else None
    return Trajectory(
        rows[:, 0],
        rows[:, 1],
        rows[:, 2],
        rows[:, 3].astype(np.int64),
        engine.events,
        engine.status,
        engine.message,
        sol,
    )


def simulate(
    state0: State,
    tau_end: float,
    params: Params,
    *,
    t_eval: Sequence[float] | np.ndarray | None = None,
    dense: bool = False,
    max_events: int = 100000,
    stop_on: Collection[EventKind] = (),
    rtol: float = RTOL,
    atol: float = ATOL,
) -> Trajectory:
    """
    Integrate from ``state0`` to the absolute time ``tau_end`` (dimensionless) and return the trajectory.

    With ``t_eval`` (ascending, within ``[state0.tau, tau_end]``) the rows are exactly there;
    otherwise at the internal steps and events. ``dense=True`` adds a ``DenseSolution``.
    ``stop_on``: event kinds that end the run at their first occurrence (a Poincare section:
    the last row is then the event's state, and ``t_eval`` rows after it are missing).
    """
    if not math.isfinite(tau_end) or tau_end < state0.tau:
        raise ValueError(f"tau_end must be finite and >= state0.tau = {state0.tau!r}, got {tau_end!r}")
    at = _EMPTY
    if t_eval is not None:
        at = np.ascontiguousarray(t_eval, dtype=float).ravel()
        if not at.flags.writeable:
            at = at.copy()
        if at.size and (np.any(np.diff(at) < 0) or at[0] < state0.tau or at[-1] > tau_end):
            raise ValueError("t_eval must be ascending and within [state0.tau, tau_end]")
        if not np.all(np.isfinite(at)):
            raise ValueError("sample_taus must be finite and ascending")
    _check_tolerances(rtol, atol)
    samples = np.empty((at.shape[0], 4))
    ns = 0
    if at.size and at[0] == state0.tau:
        start, _ = reclassify(state0, params)
        samples[0] = (start.tau, start.z, start.z_dot, float(start.phase))
        ns = 1
    mask = 0
    for kind in stop_on:
        mask |= 1 << kind
    _final, events, n_samples, kernel_rows, segs, status, message = _run_kernel(
        params, state0, tau_end, at=at, samples=samples, ns=ns, si=ns,
        record=t_eval is None, dense=dense, max_events=max_events, stop_mask=mask, rtol=rtol, atol=atol,
    )
    rows = samples[:n_samples] if t_eval is not None else kernel_rows
    sol = DenseSolution(_segments(segs), segs) if dense and segs.shape[0] else None
    return _frozen(
        Trajectory, tau=rows[:, 0], z=rows[:, 1], z_dot=rows[:, 2], phase=rows[:, 3].astype(np.int64),
        events=events, status=status, message=message, sol=sol,
    )


def next_event(
    state: State,
    params: Params,
    kinds: Collection[EventKind],
    *,
    tau_max: float,
    max_events: int = 100000,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> Event | None:
    """
    Return the first event of one of ``kinds`` within ``tau_max`` after ``state``, or None.

    A Poincare section without the trajectory: the last event of
    ``simulate(state, state.tau + tau_max, params, stop_on=kinds)`` when the run stopped there
    (None when it did not, or the integrator stopped first).
    """
    if not (math.isfinite(tau_max) and tau_max >= 0.0):
        raise ValueError(f"tau_max must be finite and >= 0, got {tau_max!r}")
    _check_tolerances(rtol, atol)
    mask = 0
    for kind in kinds:
        mask |= 1 << kind
    kernel = _load_kernel()
    h = state.step_hint if state.step_hint > 0.0 else _FIRST_STEP
    zeta, alpha, n, V, mu_s, mu_k, d, ws, we, wn = _kernel_constants(params)
    out = kernel.run(
        float(state.tau), float(state.z), float(state.z_dot), int(state.phase), float(h),
        float(state.tau + tau_max), float(rtol), float(atol), zeta, alpha, n, V, mu_s, mu_k, d,
        ws, we, wn, _EMPTY, 0, _NO_SAMPLES, 0, False, False, int(max_events), 0, mask, True,
    )
    if not out[11]:
        return None
    kind, te, ze, ve, R, before, after = out[8][-1].tolist()
    return _frozen(
        Event, kind=_KINDS[int(kind)], tau=te, z=ze, z_dot=ve, contact_force=R,
        phase_before=_PHASES[int(before)], phase_after=_PHASES[int(after)],
    )


_EMPTY = np.empty(0)
_NO_SAMPLES = np.empty((0, 4))
_PHASES = tuple(Phase)
_KINDS = tuple(EventKind)


def _check_tolerances(rtol: float, atol: float) -> None:
    if not (1e-15 <= rtol < 1.0 and 0.0 < atol < 1.0):
        raise ValueError(f"need rtol in [1e-15, 1) and atol in (0, 1), got rtol={rtol!r}, atol={atol!r}")


def _sample_times(sample_taus: Sequence[float] | np.ndarray | None) -> np.ndarray:
    if sample_taus is None:
        return _EMPTY
    at = np.ascontiguousarray(sample_taus, dtype=float).ravel()
    if not at.flags.writeable:  # a read-only array is another type to the compiled kernel
        at = at.copy()
    if at.size and (not np.all(np.isfinite(at)) or np.any(at[1:] < at[:-1])):
        raise ValueError("sample_taus must be finite and ascending")
    return at


@functools.lru_cache(maxsize=256)
def _window_arrays(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the stick exit windows as the kernel's arrays ``(starts (3, m), ends (3, m), counts (3,))``.

    Rows in ``_WINDOW_KEYS`` order. Compiled (``stick_windows.window_arrays``, ~10 us); the
    pure-Python ``stick.exit_windows`` is its oracle (the same windows to ~1e-15).
    """
    from bistable_sim.core import stick_windows

    return stick_windows.window_arrays(params)


@functools.lru_cache(maxsize=256)
def _kernel_constants(params: Params) -> tuple:
    """Return ``(zeta, alpha, n, V, mu_s, mu_k, d, ws, we, wn)``: what ``kernel.run`` needs of ``params``."""
    p = params
    return (p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d, *_window_arrays(params))


def _load_kernel():
    kernel = sys.modules.get("bistable_sim.core.kernel")
    if kernel is None:
        from bistable_sim.core import kernel
    return kernel


def _frozen(cls: type, **values: object) -> object:
    """Return an instance of the frozen dataclass ``cls`` with these field values (no ``__init__`` checks)."""
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


def _run_kernel(
    params: Params, state: State, tau_end: float, *, at: np.ndarray, samples: np.ndarray, ns: int, si: int,
    record: bool, dense: bool, max_events: int, stop_mask: int, rtol: float, atol: float,
) -> tuple[State, list[Event], int, np.ndarray, np.ndarray, str, str]:
    """
    Run ``core.kernel.run`` from ``state`` (reclassified first, in the kernel) and wrap its output.

    Returns ``(state, events, n_samples, rows, segments, status, message)``.
    """
    kernel = _load_kernel()
    h = state.step_hint if state.step_hint > 0.0 else _FIRST_STEP
    zeta, alpha, n, V, mu_s, mu_k, d, ws, we, wn = _kernel_constants(params)
    t, z, v, phase, h, code, ns, _si, ev, rows, segs, _stopped = kernel.run(
        float(state.tau), float(state.z), float(state.z_dot), int(state.phase), float(h), float(tau_end),
        float(rtol), float(atol), zeta, alpha, n, V, mu_s, mu_k, d,
        ws, we, wn, at, si, samples, ns, record, dense, int(max_events), 0, stop_mask, True,
    )
    phases, kinds = _PHASES, _KINDS
    events = [
        _frozen(
            Event, kind=kinds[int(kind)], tau=te, z=ze, z_dot=ve, contact_force=R,
            phase_before=phases[int(before)], phase_after=phases[int(after)],
        )
        for kind, te, ze, ve, R, before, after in ev.tolist()
    ]
    final_phase = phases[phase]
    status, message = STATUS_OK, ""
    if code == kernel.STATUS_EVENT_LIMIT:
        status = STATUS_EVENT_LIMIT
        message = (
            f"stopped at tau={t!r} after {len(events)} events (max_events={max_events}):"
            " chattering or a Zeno sequence near a phase boundary"
        )
    elif code == kernel.STATUS_STALLED:
        status = STATUS_EVENT_LIMIT
        message = f"no progress at tau={t!r} in phase {final_phase.name}: grazing a phase boundary"
    elif code == kernel.STATUS_STEP_FAILURE:
        status = STATUS_STEP_FAILURE
        message = f"step size underflow at tau={t!r} in phase {final_phase.name}"
    final = _frozen(State, tau=t, z=z, z_dot=v, phase=final_phase, step_hint=h)
    return final, events, ns, rows, segs, status, message


def _segments(segs: np.ndarray) -> list[tuple[float, float, object, Phase]]:
    """Return the kernel's dense segment rows as ``DenseSolution`` pieces."""
    out: list[tuple[float, float, object, Phase]] = []
    make = rk.Dense._make
    for row in segs.tolist():
        t0, t1, phase, h, z0, v0 = row[:6]
        if h == 0.0:
            out.append((t0, t1, (z0, v0), _PHASES[int(phase)]))
        else:
            out.append((t0, t1, make(t0, h, z0, v0, tuple(row[6:13]), tuple(row[13:20])), _PHASES[int(phase)]))
    return out


def warm_up() -> None:
    """
    Compile the kernel, or load it from numba's on-disk cache, before it is needed.

    Call it before a real-time loop (the node does, before its first tick): the first call of a
    compiled function otherwise compiles it there (about a second, or ~0.15 s from the cache).
    """
    p = Params()
    start = initial_state(2.0, 0.0, p)
    simulate(start, 12.0, p, dense=True, stop_on=(EventKind.STICK_ONSET,))
    advance(start, 1.0, p, sample_taus=[0.5, 1.0])
