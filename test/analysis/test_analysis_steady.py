"""Known-answer tests of the steady-state classification on signals built in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.analysis.series import (
    PHASE_DETACHED,
    PHASE_OVERSHOOT,
    PHASE_SLIP,
    PHASE_STICK,
    EventKind,
    EventSeries,
    StateSeries,
    empty_events,
)
from bistable_sim.analysis.steady import (
    EQUILIBRIUM,
    NOT_CONVERGED,
    SLIP_CYCLE,
    STICK_SLIP,
    ConvergenceOptions,
    classify_segment,
    hermite_extrema,
    stick_intervals,
)

OMEGA = 10.0
DTAU = 0.05


def make_states(tau, z, z_dot, phase, R=None) -> StateSeries:
    tau = np.asarray(tau, dtype=float)
    n = tau.size
    R = np.ones(n) if R is None else np.asarray(R, dtype=float)
    return StateSeries(
        stamp_ns=np.round(tau / OMEGA * 1e9).astype(np.int64), segment=np.zeros(n, np.int64), tau=tau,
        z=np.asarray(z, float), z_dot=np.asarray(z_dot, float), contact_force=R, friction_force=np.zeros(n),
        friction_coefficient=np.zeros(n), belt_speed=np.full(n, 0.1), normal_load=np.ones(n),
        phase=np.asarray(phase, np.int64),
    )


def make_events(rows) -> EventSeries:
    """Rows of (kind, tau, z, z_dot, R, phase_before, phase_after)."""
    if not rows:
        return empty_events()
    kind, tau, z, z_dot, R, before, after = (np.asarray(c) for c in zip(*rows, strict=True))
    n = len(rows)
    return EventSeries(
        stamp_ns=np.round(tau / OMEGA * 1e9).astype(np.int64), segment=np.zeros(n, np.int64),
        kind=kind.astype(np.int64), tau=tau.astype(float), z=z.astype(float), z_dot=z_dot.astype(float),
        contact_force=R.astype(float), phase_before=before.astype(np.int64), phase_after=after.astype(np.int64),
        belt_speed=np.full(n, 0.1), normal_load=np.ones(n), value=np.zeros(n), command=("",) * n,
    )


class StickSlipSignal:
    """
    A closed-form stick-slip orbit.

    Stick ``z = z_on + V*s`` for ``Ts``, then the harmonic slip ``z = c + A*sin(theta)``, ``theta`` from ``theta0`` to ``2*pi - theta0`` at rate ``w``, with
    ``A*w*cos(theta0) = V`` so that position and velocity are continuous at both switches.
    """

    def __init__(self, V: float, A: float, w: float, c: float) -> None:
        self.V, self.A, self.w, self.c = V, A, w, c
        self.theta0 = math.acos(V / (A * w))
        self.Ts = 2 * A * math.sin(self.theta0) / V
        self.Tslip = (2 * math.pi - 2 * self.theta0) / w
        self.period = self.Ts + self.Tslip
        self.z_on = c - A * math.sin(self.theta0)

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        stick = s < self.Ts
        theta = self.theta0 + self.w * (s - self.Ts)
        z = np.where(stick, self.z_on + self.V * s, self.c + self.A * np.sin(theta))
        z_dot = np.where(stick, self.V, self.A * self.w * np.cos(theta))
        return z, z_dot, np.where(stick, PHASE_STICK, PHASE_SLIP)


def contact(z):
    return 2.0 - 0.1 * z


def stick_slip_recording(cycles, tau_extra=0.0):
    """Concatenate cycles (list of StickSlipSignal), each starting with stick at its onset."""
    starts = np.concatenate([[0.0], np.cumsum([c.period for c in cycles])])
    tau_end = starts[-1] + tau_extra
    tau = np.arange(0.0, tau_end, DTAU)
    z, z_dot, phase = np.zeros_like(tau), np.zeros_like(tau), np.zeros(tau.size, np.int64)
    rows = []
    for k, cyc in enumerate([*cycles, cycles[-1]]):
        t0 = starts[k] if k < len(cycles) else starts[-1]
        t1 = starts[k + 1] if k < len(cycles) else math.inf
        sel = (tau >= t0) & (tau < t1)
        z[sel], z_dot[sel], phase[sel] = cyc.at(tau[sel] - t0)
        if t0 < tau_end:
            rows.append((EventKind.STICK_ONSET, t0, cyc.z_on, cyc.V, contact(cyc.z_on), PHASE_SLIP, PHASE_STICK))
        z_off = cyc.z_on + cyc.V * cyc.Ts
        if t0 + cyc.Ts < tau_end:
            rows.append((EventKind.STICK_TO_SLIP, t0 + cyc.Ts, z_off, cyc.V, contact(z_off), PHASE_STICK, PHASE_SLIP))
    return make_states(tau, z, z_dot, phase, contact(z)), make_events(rows)


def test_hermite_extrema_locate_a_sine_to_high_accuracy():
    w = 1.3
    tau = np.arange(0.0, 30.0, DTAU)
    tau_x, z_x, is_max = hermite_extrema(tau, 2.0 + np.sin(w * tau), w * np.cos(w * tau))
    k = np.round((w * tau_x - math.pi / 2) / math.pi)
    # Cubic Hermite: crossing times good to O(h^3), values to O(h^4).
    np.testing.assert_allclose(tau_x, (math.pi / 2 + k * math.pi) / w, atol=5e-6)
    np.testing.assert_allclose(z_x, np.where(is_max, 3.0, 1.0), atol=1e-8)
    np.testing.assert_array_equal(is_max, k % 2 == 0)


def test_hermite_extrema_are_exact_for_a_parabola():
    # z_dot is linear: the Hermite derivative's quadratic degenerates, the root is exact.
    tau = np.arange(0.0, 2.0, 0.1)
    tau_x, z_x, is_max = hermite_extrema(tau, 1.0 - (tau - 0.737) ** 2, -2.0 * (tau - 0.737))
    np.testing.assert_allclose(tau_x, [0.737], rtol=1e-14)
    np.testing.assert_allclose(z_x, [1.0], rtol=1e-14)
    assert is_max.tolist() == [True]


def test_stick_intervals_pair_entries_and_exits():
    states, events = stick_slip_recording([StickSlipSignal(0.1, 0.3, 1.0, 3.0)] * 3, tau_extra=1.0)
    intervals = stick_intervals(states, events)
    cyc = StickSlipSignal(0.1, 0.3, 1.0, 3.0)
    assert intervals.shape == (4, 2)
    np.testing.assert_allclose(intervals[:3, 1] - intervals[:3, 0], cyc.Ts, rtol=1e-12)
    assert intervals[3, 1] == states.tau[-1]


def test_stick_slip_orbit_after_a_transient_is_measured_exactly():
    steady = StickSlipSignal(0.1, 0.3, 1.0, 3.0)
    transient = [StickSlipSignal(0.1, a, 1.0, 3.0) for a in (0.5, 0.42, 0.36, 0.32)]
    states, events = stick_slip_recording(transient + [steady] * 6, tau_extra=0.5 * steady.period)
    result = classify_segment(states, events, omega=OMEGA)
    assert result.attractor == STICK_SLIP, result.reason
    assert result.period == pytest.approx(steady.period, rel=1e-12)
    assert result.n_cycles == 6
    assert result.tau_steady == pytest.approx(sum(c.period for c in transient), rel=1e-12)
    assert result.stick_fraction == pytest.approx(steady.Ts / steady.period, rel=1e-9)
    assert result.stick_onset_z == pytest.approx(steady.z_on, rel=1e-12)
    assert result.stick_to_slip_z == pytest.approx(steady.z_on + steady.V * steady.Ts, rel=1e-12)
    assert result.z_max == pytest.approx(steady.c + steady.A, abs=1e-7)
    assert result.z_min == pytest.approx(steady.c - steady.A, abs=1e-7)
    assert result.z_dot_max == pytest.approx(steady.V, rel=1e-12)
    assert result.z_dot_min == pytest.approx(-steady.A * steady.w, abs=1e-5)
    assert result.min_contact_force == pytest.approx(contact(steady.c + steady.A), abs=1e-5)
    assert result.multiplicity == 1
    assert result.relative_spread < 1e-12


def test_alternating_stick_phases_give_a_period_two_orbit():
    a, b = StickSlipSignal(0.1, 0.3, 1.0, 3.0), StickSlipSignal(0.1, 0.34, 1.0, 3.0)
    states, events = stick_slip_recording([a, b] * 5, tau_extra=0.2)
    result = classify_segment(states, events, omega=OMEGA)
    assert result.attractor == STICK_SLIP, result.reason
    assert result.multiplicity == 2
    assert result.period == pytest.approx(a.period + b.period, rel=1e-12)


def test_stick_slip_still_settling_is_not_converged():
    cycles = [StickSlipSignal(0.1, 0.3 + 0.01 * 0.5**k, 1.0, 3.0) for k in range(8)]
    states, events = stick_slip_recording(cycles, tau_extra=0.2)
    result = classify_segment(states, events, omega=OMEGA)
    assert result.attractor == NOT_CONVERGED
    assert "not settled" in result.reason


def test_too_few_stick_phases_are_not_converged():
    cyc = StickSlipSignal(0.1, 0.3, 1.0, 3.0)
    states, events = stick_slip_recording([cyc, cyc], tau_extra=0.2)
    result = classify_segment(states, events, omega=OMEGA)
    assert result.attractor == NOT_CONVERGED
    assert "too few stick phases" in result.reason


def damped(tau, lam, w, A=0.2, z_eq=3.1):
    z = z_eq + A * np.exp(-lam * tau) * np.cos(w * tau)
    z_dot = -A * np.exp(-lam * tau) * (lam * np.cos(w * tau) + w * np.sin(w * tau))
    return make_states(tau, z, z_dot, np.zeros(tau.size, np.int64))


def test_decaying_oscillation_below_threshold_is_an_equilibrium():
    lam, w = 0.05, 1.0
    tau = np.arange(0.0, 250.0, DTAU)
    result = classify_segment(damped(tau, lam, w), empty_events(), omega=OMEGA)
    assert result.attractor == EQUILIBRIUM, result.reason
    assert result.z_equilibrium == pytest.approx(3.1, abs=1e-4)
    assert result.decay_ratio == pytest.approx(math.exp(-lam * 2 * math.pi / w), rel=1e-3)
    assert result.damped_period == pytest.approx(2 * math.pi / w, rel=1e-4)
    # The amplitude 2*A*exp(-lam*tau) falls below 1e-4 at tau = ln(4000)/lam = 166.
    assert 160.0 < result.tau_steady < 172.0
    assert result.stick_fraction == 0.0


def test_decaying_oscillation_above_threshold_is_not_converged():
    tau = np.arange(0.0, 60.0, DTAU)
    result = classify_segment(damped(tau, 0.05, 1.0), empty_events(), omega=OMEGA)
    assert result.attractor == NOT_CONVERGED
    assert "decaying oscillation" in result.reason
    # The same signal passes with a looser threshold: the test is the threshold, not the signal.
    loose = classify_segment(damped(tau, 0.05, 1.0), empty_events(), omega=OMEGA,
                             options=ConvergenceOptions(amplitude_tol=0.05))
    assert loose.attractor == EQUILIBRIUM


def test_growing_oscillation_is_not_converged():
    tau = np.arange(0.0, 100.0, DTAU)
    result = classify_segment(damped(tau, -0.01, 1.0), empty_events(), omega=OMEGA)
    assert result.attractor == NOT_CONVERGED
    assert "growing" in result.reason


def test_slider_at_rest_is_an_equilibrium():
    tau = np.arange(0.0, 20.0, DTAU)
    states = make_states(tau, np.full(tau.size, 3.13), np.zeros(tau.size), np.zeros(tau.size, np.int64))
    result = classify_segment(states, empty_events(), omega=OMEGA)
    assert result.attractor == EQUILIBRIUM
    assert result.z_equilibrium == 3.13


def test_slip_limit_cycle_period_from_the_poincare_section():
    w = 0.9
    tau = np.arange(0.0, 120.0, DTAU)
    z = 3.0 + 0.4 * np.cos(w * tau) + 0.05 * np.cos(2 * w * tau)
    z_dot = -0.4 * w * np.sin(w * tau) - 0.1 * w * np.sin(2 * w * tau)
    result = classify_segment(make_states(tau, z, z_dot, np.zeros(tau.size, np.int64)), empty_events(),
                              omega=OMEGA)
    assert result.attractor == SLIP_CYCLE, result.reason
    assert result.period_method == "poincare_section"
    assert result.period == pytest.approx(2 * math.pi / w, rel=1e-7)
    assert result.z_max == pytest.approx(3.45, abs=1e-7)
    assert result.z_min == pytest.approx(3.0 - 0.4 + 0.05, abs=1e-7)
    # Periodic from the start: the steady part starts at the first section crossing.
    assert result.tau_steady == pytest.approx(2 * math.pi / w, abs=1e-5)


def test_stick_slip_that_stops_sticking_is_judged_on_the_slip_tail():
    cyc = StickSlipSignal(0.1, 0.3, 1.0, 3.0)
    states, events = stick_slip_recording([cyc] * 5)
    t_end = states.tau[-1]
    tail = np.arange(t_end + DTAU, t_end + 200.0, DTAU)
    decay = damped(tail - tail[0], 0.08, 1.0, A=0.01, z_eq=3.0)
    joined = StateSeries(**{name: np.concatenate([getattr(states, name), getattr(decay, name)])
                            for name in StateSeries.__dataclass_fields__})
    keep = events.tau < t_end - cyc.period + 1e-9
    events = events.slice(0, int(keep.sum()))
    result = classify_segment(joined, events, omega=OMEGA)
    assert result.attractor == EQUILIBRIUM, result.reason


def test_options_are_validated():
    with pytest.raises(ValueError, match="period_rtol"):
        ConvergenceOptions(period_rtol=0.0)
    with pytest.raises(ValueError, match="n_cycles"):
        ConvergenceOptions(n_cycles=1)


def test_overshoot_and_detachment_events_are_counted_in_the_segment_and_its_steady_part():
    steady = StickSlipSignal(0.1, 0.3, 1.0, 3.0)
    transient = [StickSlipSignal(0.1, a, 1.0, 3.0) for a in (0.5, 0.42, 0.36, 0.32)]
    states, events = stick_slip_recording(transient + [steady] * 6, tau_extra=0.5 * steady.period)
    t_slip = transient[0].Ts + 0.1  # in the first cycle's slip phase (transient)
    t_late = sum(c.period for c in transient) + steady.Ts + 0.1  # in the steady part
    extra = [
        (EventKind.DETACHMENT, t_slip, 3.0, 0.0, 0.0, PHASE_SLIP, PHASE_DETACHED),
        (EventKind.CONTACT_REGAINED, t_slip + 0.1, 3.0, 0.0, 0.0, PHASE_DETACHED, PHASE_SLIP),
        (EventKind.OVERSHOOT_START, t_slip + 0.2, 3.0, 0.1, 1.0, PHASE_SLIP, PHASE_OVERSHOOT),
        (EventKind.OVERSHOOT_END, t_slip + 0.3, 3.0, 0.1, 1.0, PHASE_OVERSHOOT, PHASE_SLIP),
        (EventKind.OVERSHOOT_START, t_late, 3.0, 0.1, 1.0, PHASE_SLIP, PHASE_OVERSHOOT),
        (EventKind.OVERSHOOT_END, t_late + 0.1, 3.0, 0.1, 1.0, PHASE_OVERSHOOT, PHASE_SLIP),
    ]
    rows = [(events.kind[i], events.tau[i], events.z[i], events.z_dot[i], events.contact_force[i],
             events.phase_before[i], events.phase_after[i]) for i in range(len(events))]
    result = classify_segment(states, make_events(sorted(rows + extra, key=lambda r: r[1])), omega=OMEGA)
    assert result.attractor == STICK_SLIP, result.reason
    assert result.period == pytest.approx(steady.period, rel=1e-12)
    assert (result.overshoots, result.detachments) == (2, 1)
    assert (result.overshoots_steady, result.detachments_steady) == (1, 0)
