"""Tests of the event-driven stick-slip integrator (core.hybrid) and its DOP853 core (core.rk)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bistable_sim.core import hybrid, model, rk, stick, stick_windows
from bistable_sim.core.hybrid import EventKind, State
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params

PAPER = Params()  # V = 0.1, n = 1, alpha = 3, zeta = 0.01


def run_in_ticks(state: State, t_end: float, dtau: float, p: Params, taus: np.ndarray):
    """Advance in ticks of ``dtau`` as the node does, collecting samples and events."""
    samples, events = [], []
    k = 0
    while state.tau < t_end:
        k += 1
        end = min(k * dtau, t_end)
        want = taus[(taus > state.tau) & (taus <= end)]
        r = hybrid.advance(state, end - state.tau, p, sample_taus=want)
        assert r.status == "ok"
        samples.append(r.samples)
        events.extend(r.events)
        state = r.state
    return np.vstack(samples), events


def test_dop853_step_matches_harmonic_oscillator_closed_form():
    z, v, t, h = 1.0, 0.0, 0.0, 0.1
    accel = lambda z, v: -z  # noqa: E731
    while t < 10.0:
        h = min(h, 10.0 - t)
        s = rk.step(accel, z, v, -z, h, 1e-12, 1e-12)
        if s.error <= 1.0:
            dense = rk.Dense(accel, t, s)
            tm = t + 0.37 * h
            assert dense(tm)[0] == pytest.approx(math.cos(tm), abs=1e-10)
            assert dense(t + h) == pytest.approx((s.z1, s.v1), abs=1e-15)
            t, z, v = t + h, s.z1, s.v1
        h *= rk.step_factor(s.error)
    assert z == pytest.approx(math.cos(10.0), abs=1e-10)
    assert v == pytest.approx(-math.sin(10.0), abs=1e-10)


@pytest.mark.parametrize(("phase", "sign"), [(Phase.SLIP, 1.0), (Phase.OVERSHOOT, -1.0), (Phase.DETACHED, 0.0)])
def test_inline_step_equals_generic_step(phase, sign):
    p = PAPER
    accel = hybrid._Field(p).accel[phase]
    for z, dv, h in ((3.0, 0.2, 0.1), (-2.0, 0.5, 0.3), (0.5, 0.001, 0.02)):
        v = p.V - dv if phase is Phase.SLIP else p.V + dv  # inside the phase
        a = accel(z, v)
        generic = rk.step(accel, z, v, a, h, 1e-10, 1e-10)
        inline = rk.step_friction(z, v, a, h, 1e-10, 1e-10, sign, p.zeta, p.alpha, p.n, p.V, p.mu_k,
                                  p.mu_s - p.mu_k, p.d)
        assert inline.z1 == pytest.approx(generic.z1, abs=1e-14)
        assert inline.v1 == pytest.approx(generic.v1, abs=1e-14)
        assert inline.error == pytest.approx(generic.error, rel=1e-3, abs=1e-9)  # a difference of stages
        np.testing.assert_allclose(inline.kv, generic.kv, rtol=0, atol=1e-13)


@pytest.mark.parametrize(
    ("z", "z_dot", "params", "phase"),
    [
        (2.5, 0.0, PAPER, Phase.SLIP),
        (2.5, 0.5, PAPER, Phase.OVERSHOOT),
        (2.9, 0.1, PAPER, Phase.STICK),  # |F_req| < mu_s R there
        (3.6, 0.1, PAPER, Phase.SLIP),  # past the stick-to-slip point: net_force_slip > 0
        (4.0, 0.0, Params(n=0.0), Phase.DETACHED),  # R = alpha/sqrt(z^2+1) - 1 < 0
    ],
)
def test_initial_state_classifies_phase(z, z_dot, params, phase):
    assert hybrid.initial_state(z, z_dot, params).phase is phase


def test_initial_state_rejects_non_finite():
    with pytest.raises(ValueError, match="z0 must be finite"):
        hybrid.initial_state(math.nan, 0.0, PAPER)


def test_event_kinds_match_message_constants():
    msg = (Path(__file__).resolve().parents[2] / "msg_schemas/msg/StickSlipEvent.msg").read_text()
    for kind in EventKind:
        assert f"KIND_{kind.name}={kind.value}" in msg.replace(" ", "")


def test_stick_intervals_are_exactly_on_the_belt():
    p = PAPER
    s0 = hybrid.initial_state(2.5, 0.0, p)
    taus = np.linspace(0.0, 40.0, 4001)
    tr = hybrid.simulate(s0, 40.0, p, t_eval=taus)
    onsets = [e for e in tr.events if e.kind is EventKind.STICK_ONSET]
    exits = [e for e in tr.events if e.kind is EventKind.STICK_TO_SLIP]
    assert len(onsets) >= 3 and len(exits) >= 3
    stick = tr.phase == Phase.STICK
    assert np.all(tr.z_dot[stick] == p.V)
    for on in onsets:
        assert model.stick_holds(on.z, p)
        inside = stick & (tr.tau >= on.tau) & (tr.tau < on.tau + 1.0)
        np.testing.assert_allclose(tr.z[inside], on.z + p.V * (tr.tau[inside] - on.tau), rtol=0, atol=1e-13)
    for ex in exits:
        assert abs(model.net_force_slip(ex.z, p)) < 1e-12
        assert ex.z_dot == p.V
    # Slip in between: strictly below the belt speed.
    assert np.all(tr.z_dot[tr.phase == Phase.SLIP] < p.V)


def test_step_independence_of_ticks():
    p = PAPER
    s0 = hybrid.initial_state(2.5, 0.0, p)
    t_end = 30.0
    common = np.arange(1, 300) * 0.1
    ref = hybrid.simulate(s0, t_end, p, t_eval=common)
    for dtau in (1e-3, 1e-2, 0.1):
        samples, events = run_in_ticks(s0, t_end, dtau, p, common)
        np.testing.assert_array_equal(samples[:, 0], common)
        np.testing.assert_allclose(samples[:, 1], ref.z, rtol=0, atol=1e-9)
        np.testing.assert_allclose(samples[:, 2], ref.z_dot, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(samples[:, 3], ref.phase)
        assert [e.kind for e in events] == [e.kind for e in ref.events]
        np.testing.assert_allclose([e.tau for e in events], [e.tau for e in ref.events], rtol=0, atol=1e-9)


def test_one_long_tick_reports_all_events_in_order():
    p = PAPER
    s0 = hybrid.initial_state(2.5, 0.0, p)
    r = hybrid.advance(s0, 25.0, p, sample_taus=[5.0, 25.0])
    fine, events = run_in_ticks(s0, 25.0, 0.05, p, np.array([5.0, 25.0]))
    assert len(r.events) >= 3
    assert [e.kind for e in r.events] == [e.kind for e in events]
    taus = [e.tau for e in r.events]
    assert taus == sorted(taus)
    np.testing.assert_allclose(taus, [e.tau for e in events], rtol=0, atol=1e-10)
    np.testing.assert_allclose(r.samples, fine, rtol=0, atol=1e-10)
    assert r.state.tau == 25.0


def test_converges_to_tanh_regularisation():
    """A second method: friction mu*R*tanh((V - z')/eps) with a stiff solver, as eps -> 0."""
    p = PAPER
    t_end = 25.0
    te = np.linspace(0.0, t_end, 251)
    exact = hybrid.simulate(hybrid.initial_state(2.5, 0.0, p), t_end, p, t_eval=te)
    errors = []
    for eps in (1e-3, 1e-4):
        def f(_t, y, eps=eps):
            z, v = y
            mu = model.friction_coefficient(p.V - v, p)
            R = model.contact_force(z, v, p)
            return [v, -model.tangential_force(z, v, p) + mu * R * math.tanh((p.V - v) / eps)]

        sol = solve_ivp(f, (0.0, t_end), [2.5, 0.0], method="Radau", t_eval=te, rtol=1e-9, atol=1e-11)
        assert sol.status == 0
        errors.append(np.max(np.abs(sol.y[0] - exact.z)))
    # O(eps) convergence: ten times smaller eps, at least four times smaller error.
    assert errors[1] < errors[0] / 4
    assert errors[1] < 0.03


def test_energy_conserved_without_friction_and_damping():
    p = Params(zeta=0.0, mu_s=0.0, mu_k=0.0)
    tr = hybrid.simulate(hybrid.initial_state(2.0, 0.0, p), 60.0, p)
    kinds = {e.kind for e in tr.events}
    assert kinds == {EventKind.OVERSHOOT_START, EventKind.OVERSHOOT_END}
    energy = np.array([model.energy(z, v, p.alpha) for z, v in zip(tr.z, tr.z_dot, strict=True)])
    assert np.ptp(energy) < 1e-10


def test_detached_flight_conserves_energy_and_contact_is_regained():
    p = Params(zeta=0.0, n=0.0)
    tr = hybrid.simulate(hybrid.initial_state(1.0, 0.0, p), 40.0, p, dense=True)
    det = [e for e in tr.events if e.kind is EventKind.DETACHMENT]
    reg = [e for e in tr.events if e.kind is EventKind.CONTACT_REGAINED]
    assert len(det) >= 2 and len(reg) >= 2
    for e in det + reg:
        assert abs(e.contact_force) < 1e-12
    for a, b in zip(det, reg, strict=False):
        assert b.tau > a.tau
        inside = np.linspace(a.tau, b.tau, 50)
        zv = tr.sol(inside)
        energy = [model.energy(z, v, p.alpha) for z, v in zv]
        assert np.ptp(energy) < 1e-10  # along the 7th-order dense output
        assert all(model.contact_force(z, v, p) <= 1e-12 for z, v in zv)


def test_overshoot_with_weak_friction():
    p = Params(mu_s=0.1, mu_k=0.05)
    taus = np.linspace(0.0, 30.0, 3001)
    tr = hybrid.simulate(hybrid.initial_state(0.2, 0.0, p), 30.0, p, t_eval=taus)
    starts = [e for e in tr.events if e.kind is EventKind.OVERSHOOT_START]
    assert starts
    for e in starts:
        assert e.z_dot == p.V and model.net_force_overshoot(e.z, p) > 0
    assert np.all(tr.z_dot[tr.phase == Phase.OVERSHOOT] > p.V)
    assert np.all(tr.z_dot[tr.phase == Phase.SLIP] < p.V)


def test_parameter_change_releases_a_stuck_slider():
    p = PAPER
    stuck = hybrid.initial_state(2.9, 0.1, p)
    assert stuck.phase is Phase.STICK
    faster, ev = hybrid.reclassify(stuck, p.replace(V=0.2))
    assert faster.phase is Phase.SLIP and faster.z_dot == 0.1
    assert [e.kind for e in ev] == [EventKind.STICK_TO_SLIP]
    slower, ev = hybrid.reclassify(stuck, p.replace(V=0.05))
    assert slower.phase is Phase.OVERSHOOT
    assert [e.kind for e in ev] == [EventKind.OVERSHOOT_START]
    same, ev = hybrid.reclassify(stuck, p)
    assert same == stuck and ev == []
    # advance re-evaluates by itself: the command's event comes first, at the step boundary.
    r = hybrid.advance(stuck, 1.0, p.replace(V=0.2))
    assert r.events[0].kind is EventKind.STICK_TO_SLIP and r.events[0].tau == stuck.tau


def test_load_change_detaches():
    p = PAPER
    s = hybrid.initial_state(2.9, 0.1, p)
    lifted, ev = hybrid.reclassify(s, p.replace(n=0.0))
    assert lifted.phase is Phase.DETACHED and ev[0].kind is EventKind.DETACHMENT


def test_event_bound_is_a_status_not_a_hang():
    p = PAPER
    s0 = hybrid.initial_state(2.5, 0.0, p)
    r = hybrid.advance(s0, 100.0, p, max_events=3)
    assert r.status == "event_limit"
    assert len(r.events) == 3
    assert r.state.tau == r.events[-1].tau < 100.0
    assert "max_events" in r.message


def test_samples_exact_at_requested_times():
    p = PAPER
    s0 = hybrid.initial_state(2.5, 0.0, p)
    want = np.array([0.0125, 1.0, 3.3, 7.77, 10.0])
    r = hybrid.advance(s0, 10.0, p, sample_taus=want)
    assert r.samples.shape == (5, 4)
    np.testing.assert_array_equal(r.samples[:, 0], want)
    assert tuple(r.samples[-1, 1:3]) == (r.state.z, r.state.z_dot)
    ref = hybrid.simulate(s0, 10.0, p, dense=True)
    np.testing.assert_allclose(r.samples[:, 1:3], ref.sol(want), rtol=0, atol=1e-10)


def test_simulate_validates_arguments():
    s0 = hybrid.initial_state(2.5, 0.0, PAPER)
    with pytest.raises(ValueError, match="tau_end"):
        hybrid.simulate(s0, -1.0, PAPER)
    with pytest.raises(ValueError, match="dtau"):
        hybrid.advance(s0, math.inf, PAPER)


def test_phase_fields_match_the_model():
    p = PAPER
    fld = hybrid._Field(p)
    rng = np.random.default_rng(1)
    for z, dv in zip(rng.uniform(-4, 4, 50), rng.uniform(0.01, 2.0, 50), strict=True):
        below, above = p.V - dv, p.V + dv
        assert fld.accel[Phase.SLIP](z, below) == pytest.approx(model.slip_acceleration(z, below, p), abs=1e-14)
        assert fld.accel[Phase.OVERSHOOT](z, above) == pytest.approx(
            model.overshoot_acceleration(z, above, p), abs=1e-14
        )
        assert fld.accel[Phase.DETACHED](z, above) == pytest.approx(
            model.detached_acceleration(z, above, p), abs=1e-14
        )
        assert (hybrid._phase_at_belt_speed(z, p) is Phase.STICK) == model.stick_holds(z, p)


def test_stick_breaks_forward_into_overshoot():
    """With weaker static friction the compressed spring pushes a stuck slider past the belt."""
    p = Params(mu_s=0.5, mu_k=0.3)
    s0 = hybrid.initial_state(0.2, p.V, p)
    assert s0.phase is Phase.STICK
    tr = hybrid.simulate(s0, 20.0, p)
    first = tr.events[0]
    assert first.kind is EventKind.OVERSHOOT_START and first.phase_before is Phase.STICK
    assert abs(model.net_force_overshoot(first.z, p)) < 1e-12
    assert first.tau == pytest.approx((first.z - 0.2) / p.V, abs=1e-12)


def test_brief_overshoot_is_resolved_not_stalled():
    """From far left at V = 0.5 the stretched spring pulls the slider just past the belt speed."""
    p = PAPER.replace(V=0.5)
    tr = hybrid.simulate(hybrid.initial_state(-3.5, 0.25, p), 30.0, p, dense=True)
    assert tr.status == "ok"
    start, stick = tr.events[0], tr.events[1]
    assert (start.kind, stick.kind) == (EventKind.OVERSHOOT_START, EventKind.STICK_ONSET)
    assert stick.phase_before is Phase.OVERSHOOT
    assert model.net_force_overshoot(start.z, p) > 0.0
    assert model.stick_holds(stick.z, p)
    assert 0.0 < stick.tau - start.tau < 0.01
    between = np.linspace(start.tau, stick.tau, 12)[1:-1]
    assert np.all(tr.sol(between)[:, 1] > p.V)


def test_stopped_belt_comes_to_rest_where_static_friction_holds():
    p = PAPER.replace(V=0.0)
    tr = hybrid.simulate(hybrid.initial_state(4.0, 0.0, p), 100.0, p)
    assert [e.kind for e in tr.events] == [EventKind.STICK_ONSET]
    end = tr.final_state
    assert end.phase is Phase.STICK and end.z_dot == 0.0 and end.z == tr.events[0].z
    assert model.stick_holds(end.z, p)
    assert np.all(np.diff(tr.z[tr.tau <= tr.events[0].tau]) < 0)  # it slid back monotonically


def test_start_on_the_stick_to_slip_point_does_not_chatter():
    p = PAPER
    z_exit = brentq_root(lambda z: model.net_force_slip(z, p), 3.0, 3.6)
    for z in (math.nextafter(z_exit, 0.0), z_exit, math.nextafter(z_exit, 10.0)):
        r = hybrid.advance(hybrid.initial_state(z, p.V, p), 5.0, p)
        assert r.status == "ok"
        assert r.state.tau == 5.0
        # at most: slip starts at once, then one stick onset (the orbit's slip arc lasts 4.19)
        kinds = [e.kind for e in r.events]
        assert kinds in ([EventKind.STICK_ONSET], [EventKind.STICK_TO_SLIP, EventKind.STICK_ONSET])
        assert r.events[0].tau < 1e-12 or kinds == [EventKind.STICK_ONSET]


def brentq_root(f, a, b):
    from scipy.optimize import brentq

    return brentq(f, a, b, xtol=1e-15)


def test_steep_stribeck_law_does_not_overflow():
    p = PAPER.replace(d=1e4)
    tr = hybrid.simulate(hybrid.initial_state(2.5, 0.0, p), 30.0, p)
    assert tr.status == "ok"
    assert {e.kind for e in tr.events} == {EventKind.STICK_ONSET, EventKind.STICK_TO_SLIP}


def test_transient_overshoot_with_the_papers_parameters():
    """
    Left of z = -3.388 the stretched spring pulls forward harder than mu_s*R can hold.

    The paper (Sec. 10) bounds overshoot onsets to [mu_s, sqrt(alpha^2 - 1)] and rules overshoot
    out; a start at z = -4 reaches the belt speed beyond that range and overshoots for ~2.9.
    """
    p = PAPER
    tr = hybrid.simulate(hybrid.initial_state(-4.0, 0.0, p), 10.0, p)
    first, second = tr.events[:2]
    assert first.kind is EventKind.OVERSHOOT_START and first.z < -3.388
    assert model.net_force_overshoot(first.z, p) > 0.0
    assert second.kind is EventKind.STICK_ONSET and second.phase_before is Phase.OVERSHOOT
    assert second.tau - first.tau > 2.0


def test_unsorted_sample_times_are_rejected():
    s0 = hybrid.initial_state(2.5, 0.0, PAPER)
    with pytest.raises(ValueError, match="ascending"):
        hybrid.advance(s0, 1.0, PAPER, sample_taus=[0.5, 0.2])


def test_rounding_change_of_belt_speed_keeps_the_slider_stuck():
    stuck = hybrid.initial_state(2.9, 0.1, PAPER)
    q = PAPER.replace(V=0.1 + 1e-15)
    same, ev = hybrid.reclassify(stuck, q)
    assert ev == [] and same.phase is Phase.STICK and same.z_dot == q.V


@pytest.mark.parametrize(("phase", "sign"), [(Phase.SLIP, 1.0), (Phase.OVERSHOOT, -1.0), (Phase.DETACHED, 0.0)])
def test_inline_dense_output_and_contact_force_equal_the_generic_ones(phase, sign):
    p = PAPER
    fld = hybrid._Field(p)
    accel = fld.accel[phase]
    for z, dv, h in ((3.0, 0.2, 0.1), (-2.0, 0.5, 0.3), (0.5, 0.001, 0.02)):
        v = p.V - dv if phase is Phase.SLIP else p.V + dv
        s = rk.step_friction(z, v, accel(z, v), h, 1e-10, 1e-10, sign, *fld.constants)
        assert s.R1 == fld.R(s.z1, s.v1)  # bit for bit: the engine's phase test and the guards agree
        generic = rk.Dense(accel, 1.0, s)
        inline = rk.dense_friction(1.0, s, sign, *fld.constants)
        taus = 1.0 + h * np.linspace(0.0, 1.0, 23)
        for tau in taus:
            assert inline(tau) == pytest.approx(generic(tau), abs=1e-14)
        zs, vs = inline.many(taus)
        np.testing.assert_allclose(np.column_stack((zs, vs)), [inline(tau) for tau in taus], rtol=0, atol=1e-15)
        assert inline(1.0 + h) == pytest.approx((s.z1, s.v1), abs=1e-15)


def test_many_samples_per_step_equal_the_dense_solution():
    """Hundreds of samples per step (the vectorised path) match the per-step dense output."""
    p = PAPER
    s0 = hybrid.initial_state(2.5, 0.0, p)
    want = np.linspace(0.0, 12.0, 4801)[1:]  # about 100 per step, across slip, stick and events
    r = hybrid.advance(s0, 12.0, p, sample_taus=want)
    ref = hybrid.simulate(s0, 12.0, p, dense=True)
    assert r.status == "ok" and len(r.events) >= 2
    assert r.samples.shape == (4800, 4)
    np.testing.assert_array_equal(r.samples[:, 0], want)
    np.testing.assert_allclose(r.samples[:, 1:3], ref.sol(want), rtol=0, atol=1e-13)
    stuck = r.samples[:, 3] == float(Phase.STICK)
    assert stuck.any() and np.all(r.samples[stuck, 2] == p.V)
    assert tuple(r.samples[-1, 1:3]) == (r.state.z, r.state.z_dot)


def test_loose_tolerance_events_stay_accurate():
    """At rtol >= 1e-10 events take their state from the dense output: still on the boundary, close."""
    p = PAPER
    start = State(0.0, 2.837650479424, p.V, Phase.STICK)
    tight = hybrid.simulate(start, 100.0, p, stop_on=(EventKind.STICK_ONSET,))
    for rtol in (1e-8, 1e-9):
        loose = hybrid.simulate(start, 100.0, p, stop_on=(EventKind.STICK_ONSET,), rtol=rtol, atol=rtol)
        assert [e.kind for e in loose.events] == [e.kind for e in tight.events]
        onset = loose.events[-1]
        assert onset.z_dot == p.V
        assert onset.tau == pytest.approx(tight.events[-1].tau, rel=50 * rtol)
        assert onset.z == pytest.approx(tight.events[-1].z, abs=50 * rtol)


def _net_force_slip_zero(p: Params, a: float, b: float) -> float:
    """Return the zero of ``net_force_slip`` in ``[a, b]`` by bisection in 60-digit decimals (a reference)."""
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 60
        zv = Decimal(p.zeta) * Decimal(p.V)

        def f(z: Decimal) -> Decimal:
            q = z * z + 1
            sf = 1 - Decimal(p.alpha) / q.sqrt()
            return zv * z * z / q + sf * z - Decimal(p.mu_s) * (Decimal(p.n) - sf - zv * z / q)

        lo, hi = Decimal(a), Decimal(b)
        f_lo = f(lo)
        assert f_lo * f(hi) < 0
        for _ in range(120):
            mid = (lo + hi) / 2
            f_mid = f(mid)
            if (f_mid > 0) == (f_lo > 0):
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        return float(lo)


def test_narrow_slip_window_ends_stick_at_the_exact_zero():
    """A slip window of width 0.0057 near z = -1.48 ends a stick started at z = -3 (it was stepped over)."""
    p = Params(V=0.5, alpha=2.99986)
    window = stick.fnet_zeros(p)["stick_to_slip"][:2]
    assert 0.005 < window[1] - window[0] < 0.007
    z_exit = _net_force_slip_zero(p, -1.49, -1.476)
    assert not model.stick_holds(0.5 * (window[0] + window[1]), p)
    for start in (hybrid.initial_state(-3.0, 0.5, p), State(0.0, -3.0, 0.5, Phase.STICK)):
        assert start.phase is Phase.STICK
        tr = hybrid.simulate(start, 20.0, p)
        assert tr.status == "ok"
        first = tr.events[0]
        assert (first.kind, first.phase_before, first.phase_after) == (
            EventKind.STICK_TO_SLIP, Phase.STICK, Phase.SLIP
        )
        assert first.z == pytest.approx(z_exit, abs=1e-12)
        assert first.tau == pytest.approx((z_exit + 3.0) / p.V, abs=1e-12)
        assert first.z == -3.0 + p.V * first.tau
        # The slider drops behind the belt inside the window and sticks again just past it.
        second = tr.events[1]
        assert second.kind is EventKind.STICK_ONSET
        assert window[1] < second.z < window[1] + 0.01
        assert model.stick_holds(second.z, p)


def test_window_of_width_1e4_is_not_stepped_over():
    p = Params(V=0.5, alpha=2.99985105)  # just above the alpha where the window near z = -1.476 opens
    zeros = stick.fnet_zeros(p)["stick_to_slip"]
    a, b = zeros[:2]
    assert 0.5e-4 < b - a < 1.5e-4
    tr = hybrid.simulate(State(0.0, -3.0, p.V, Phase.STICK), 20.0, p)
    first = tr.events[0]
    assert first.kind is EventKind.STICK_TO_SLIP
    # The zero is ill-conditioned (slope ~4e-5): rounding of the force moves it by ~1e-11.
    assert first.z == pytest.approx(_net_force_slip_zero(p, a - 1e-6, 0.5 * (a + b)), abs=1e-10)
    assert tr.events[1].kind is EventKind.STICK_ONSET and b < tr.events[1].z < b + 1e-3


def test_stick_exit_is_independent_of_the_horizon():
    """Stick-exit time is the same whatever the tick: no scan whose steps depend on ``t_end``."""
    p = Params(V=0.5, alpha=2.99986)
    fld = hybrid._Field(p)
    whole = fld.stick_exit(0.0, -3.0, 100.0)
    assert whole is not None and whole[1] is Phase.SLIP
    assert fld.stick_exit(0.0, -3.0, whole[0]) == whole
    assert fld.stick_exit(0.0, -3.0, math.nextafter(whole[0], 0.0)) is None
    state, events = State(0.0, -3.0, p.V, Phase.STICK), []
    while not events:
        state, events = hybrid.step(state, 0.01, p)
    assert events[0].tau == pytest.approx(whole[0], abs=1e-12)


def test_start_on_a_window_boundary_takes_the_side_ahead():
    p = Params(V=0.5, alpha=2.99986)
    (a, b), _far = stick_windows.exit_windows(p)["stick_to_slip"]  # the engine's windows, to the bit
    fld = hybrid._Field(p)
    # At the window's start the slip side is just ahead: stick ends at once; an initial state
    # there is not stuck at all (the entry test and the exit agree).
    assert fld.stick_exit(1.0, a, 10.0) == (1.0, Phase.SLIP)
    assert hybrid.initial_state(a, p.V, p).phase is Phase.SLIP
    # At its end the window is behind: stick holds until the next window.
    assert hybrid.initial_state(b, p.V, p).phase is Phase.STICK
    t_exit, after = fld.stick_exit(1.0, b, 100.0)
    assert after is Phase.SLIP
    assert t_exit == 1.0 + (_far[0] - b) / p.V


def test_stick_at_zero_belt_speed_ends_only_outside():
    p = Params(V=0.0)
    fld = hybrid._Field(p)
    assert fld.stick_exit(0.0, 0.0, 1e9) is None
    assert fld.stick_exit(2.0, 4.0, 10.0) == (2.0, Phase.SLIP)
    assert fld.stick_exit(2.0, -4.0, 10.0) == (2.0, Phase.OVERSHOOT)


def test_friction_sign_table_is_read_only():
    with pytest.raises(TypeError):
        hybrid._FRICTION_SIGN[Phase.SLIP] = -1.0  # type: ignore[index]
