"""Tests of the periodic orbits (core.orbits): stick-slip orbit, slip-only cycles, attractors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from bistable_sim.core import bifurcation, equilibria, hybrid, model, orbits, stick
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.params import Params

PAPER = Params()


@pytest.fixture(scope="module")
def orbit_01():
    return orbits.find_attractor(PAPER)


def test_orbit_keys_are_the_contract(orbit_01):
    assert type(orbit_01) is orbits.Orbit
    assert tuple(orbit_01.as_dict()) == orbits.ORBIT_KEYS
    assert orbit_01.attractor is Attractor.STICK_SLIP_ORBIT


def test_stick_slip_orbit_is_a_fixed_point_of_the_onset_map(orbit_01):
    z_star = orbit_01.stick_onset_z
    assert orbits.onset_map(z_star, PAPER) == pytest.approx(z_star, abs=1e-10)
    assert model.stick_holds(z_star, PAPER)
    # Stick-to-slip at the root of the net force on the slipping-back side (the paper's Fig. 9).
    root = brentq(lambda z: model.net_force_slip(z, PAPER), z_star, z_star + 2.0, xtol=1e-15)
    assert orbit_01.stick_to_slip_z == pytest.approx(root, abs=1e-12)
    stick_time = (orbit_01.stick_to_slip_z - z_star) / PAPER.V
    assert orbit_01.stick_fraction == pytest.approx(stick_time / orbit_01.period, rel=1e-12)
    assert orbit_01.overshoot is False
    assert orbit_01.z_dot_max == pytest.approx(PAPER.V, abs=1e-9)


def test_stick_collapses_the_neighbourhood(orbit_01):
    """Nearby onsets in the hold interval all return to the same point: multiplier 0."""
    z_star = orbit_01.stick_onset_z
    images = [orbits.onset_map(z_star + dz, PAPER) for dz in (-0.05, -0.01, 0.0, 0.01, 0.05)]
    assert np.ptp(images) < 1e-10
    assert abs(orbit_01.floquet_multiplier) < 1e-6


def test_period_agrees_with_a_long_simulation(orbit_01):
    """Second method: simulate long from elsewhere and time the late stick onsets."""
    tr = hybrid.simulate(hybrid.initial_state(-1.0, 0.0, PAPER), 300.0, PAPER)
    onsets = [e for e in tr.events if e.kind is EventKind.STICK_ONSET]
    assert len(onsets) > 10
    late = np.diff([e.tau for e in onsets[-5:]])
    np.testing.assert_allclose(late, orbit_01.period, rtol=0, atol=1e-9)
    assert onsets[-1].z == pytest.approx(orbit_01.stick_onset_z, abs=1e-10)
    # The orbit's ranges and the detachment margin against dense sampling of one period.
    t0 = onsets[-2].tau
    rows = hybrid.simulate(
        hybrid.State(t0, onsets[-2].z, PAPER.V, model.Phase.STICK), t0 + orbit_01.period, PAPER,
        t_eval=np.linspace(t0, t0 + orbit_01.period, 20001),
    )
    R = [model.contact_force(z, v, PAPER) for z, v in zip(rows.z, rows.z_dot, strict=True)]
    assert orbit_01.min_contact_force == pytest.approx(min(R), abs=1e-6)
    assert orbit_01.min_contact_force <= min(R) + 1e-12
    assert orbit_01.z_min == pytest.approx(rows.z.min(), abs=1e-6)
    assert orbit_01.z_max == pytest.approx(rows.z.max(), abs=1e-6)
    assert orbit_01.z_dot_min == pytest.approx(rows.z_dot.min(), abs=1e-6)


def test_every_start_reaches_the_same_orbit(orbit_01):
    named = equilibria.label_equilibria(equilibria.find_equilibria(PAPER))
    for z0, v0 in ((named["left"].z + 0.1, 0.0), (named["saddle"].z + 0.01, 0.0), (5.0, -1.0)):
        r = orbits.find_attractor(PAPER, z0, v0)
        assert tuple(r.as_dict()) == orbits.ORBIT_KEYS
        assert r.attractor == "stick_slip_orbit"
        assert r.period == pytest.approx(orbit_01.period, abs=1e-9)


@pytest.mark.parametrize("V", [0.33, 0.5])
def test_right_slip_cycle_is_an_unstable_fixed_point(V):
    p = PAPER.replace(V=V)
    c = orbits.find_slip_cycle(p, "right")
    assert c is not None
    named = equilibria.label_equilibria(equilibria.find_equilibria(p))
    r = orbits.slip_return(c.z_max, p, z_fence=named["saddle"].z)
    assert r.z1 == pytest.approx(c.z_max, abs=1e-9)
    assert r.period == pytest.approx(c.period, rel=1e-12)
    assert c.z_dot_max < V  # slip-only
    ring = orbits.cycle_polygon(p, "right", c, points=4000)
    assert c.z_min == pytest.approx(ring[:, 0].min(), abs=1e-5) and c.z_min <= ring[:, 0].min() + 1e-12
    assert c.z_dot_min == pytest.approx(ring[:, 1].min(), abs=1e-5)
    assert c.z_dot_max == pytest.approx(ring[:, 1].max(), abs=1e-5)
    assert c.z_min < c.equilibrium_z < c.z_max
    # Finite-difference multiplier against Liouville's formula exp(integral of div f).
    assert c.floquet_multiplier > 1.0
    assert c.floquet_multiplier == pytest.approx(c.floquet_multiplier_liouville, rel=1e-6)


def test_no_slip_cycle_around_a_source():
    cycle, reason = orbits.slip_cycle_or_reason(PAPER, "right")
    assert cycle is None and "spiral_source" in reason
    assert orbits.find_slip_cycle(PAPER.replace(V=0.33), "left") is None


def test_slip_cycle_born_at_hopf_with_the_linear_frequency():
    hopf = next(h for h in bifurcation.find_hopf(PAPER, V_max=1.0) if h.equilibrium == "right")
    p = PAPER.replace(V=hopf.V + 2e-4)
    c = orbits.find_slip_cycle(p, "right")
    assert c is not None
    assert c.z_max - c.equilibrium_z < 0.05
    assert c.period == pytest.approx(2.0 * math.pi / hopf.frequency, rel=1e-3)
    assert c.floquet_multiplier == pytest.approx(1.0, abs=0.01)


def test_attractor_inside_the_cycle_is_the_sink():
    p = PAPER.replace(V=0.5)
    c = orbits.find_slip_cycle(p, "right")
    inside = orbits.attractor_details(p, c.equilibrium_z + 0.5 * (c.z_max - c.equilibrium_z), 0.0)
    assert inside.attractor == "equilibrium" and inside.equilibrium == "right"
    assert inside.z_min == pytest.approx(c.equilibrium_z, abs=1e-12)
    outside = orbits.attractor_details(p)
    assert outside.attractor == "stick_slip_orbit"
    assert outside.overshoot is False
    assert outside.z0 > c.z_max


def test_inside_polygon():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    got = orbits.inside_polygon(square, np.array([0.5, 1.5, 0.5]), np.array([0.5, 0.5, -0.1]))
    assert got.tolist() == [True, False, False]


def test_cycle_branch_grows_from_the_hopf_point():
    calls = []
    b = orbits.cycle_branch(PAPER, "right", num=3, progress=lambda k, n: calls.append((k, n)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    hopf = next(h for h in bifurcation.find_hopf(PAPER) if h.equilibrium == "right")
    assert b.V_hopf == pytest.approx(hopf.V, abs=1e-12)
    assert b.V_end > b.V_hopf
    amplitudes = [q.cycle.z_max - q.cycle.z_min for q in b.points]
    assert len(amplitudes) == 3 and amplitudes == sorted(amplitudes)
    assert all(q.cycle.z_dot_max < q.V for q in b.points)
    assert orbits.find_slip_cycle(PAPER.replace(V=b.V_end + 1e-4), "right") is None
    # It ends at the saddle (a homoclinic loop), still below the belt speed.
    at_end = PAPER.replace(V=b.V_end)
    saddle = equilibria.label_equilibria(equilibria.find_equilibria(at_end))["saddle"].z
    last = b.points[-1]
    assert last.cycle.z_min == pytest.approx(saddle, abs=0.01) and last.cycle.z_dot_max < last.V
    assert last.cycle.period > 2.0 * b.points[0].cycle.period
    assert "saddle" in b.end_reason


def test_period_agrees_with_solve_ivp_phase_by_phase(orbit_01):
    """Independent method: scipy DOP853, one call per phase with terminal events, rtol 1e-12."""
    from scipy.integrate import solve_ivp

    p, V = PAPER, PAPER.V

    def release(_t, y):
        return model.net_force_slip(y[0], p)

    def reach_belt(_t, y):
        return y[1] - V

    release.terminal = reach_belt.terminal = True
    release.direction = reach_belt.direction = 1
    tol = {"rtol": 1e-12, "atol": 1e-14, "method": "DOP853"}
    z_star = orbit_01.stick_onset_z
    stick = solve_ivp(lambda _t, y: [V, 0.0], (0.0, 50.0), [z_star, V], events=release, **tol)
    t1, z1 = stick.t_events[0][0], stick.y_events[0][0][0]
    slip = solve_ivp(
        lambda _t, y: [y[1], model.slip_acceleration(y[0], y[1], p)], (t1, t1 + 50.0), [z1, V],
        events=reach_belt, **tol,
    )
    assert z1 == pytest.approx(orbit_01.stick_to_slip_z, abs=1e-10)
    assert slip.t_events[0][0] == pytest.approx(orbit_01.period, rel=1e-10)
    assert slip.y_events[0][0][0] == pytest.approx(z_star, abs=1e-9)


V05 = PAPER.replace(V=0.5)


@pytest.fixture(scope="module")
def orbit_05():
    return orbits.find_attractor(V05)


def test_transient_stick_left_of_the_saddle_is_followed_to_the_orbit(orbit_05):
    """
    A start whose first stick onsets are transients reaches the right stick-slip orbit.

    From z0 = -1 the slider sticks at z ~ -3.34, breaks free in the F_net window near -1.48 and
    re-sticks at once at ~ -1.45, then rides to the right orbit (the bug: OrbitError there).
    """
    tr = hybrid.simulate(hybrid.initial_state(-1.0, 0.0, V05), 30.0, V05)
    onsets = [e.z for e in tr.events if e.kind is EventKind.STICK_ONSET]
    window = [z for z in stick.fnet_zeros(V05)["stick_to_slip"] if z < 0.0]
    assert len(window) == 2 and onsets[0] < window[0] and window[1] < onsets[1] < 0.0
    got = orbits.attractor_details(V05, -1.0, 0.0)
    assert tuple(orbits.find_attractor(V05, -1.0, 0.0).as_dict()) == orbits.ORBIT_KEYS
    assert got.attractor == orbit_05.attractor == "stick_slip_orbit"
    assert got.message == ""
    assert got.period == pytest.approx(orbit_05.period, rel=1e-9)
    assert got.stick_onset_z == pytest.approx(orbit_05.stick_onset_z, abs=1e-9)
    assert got.stick_onset_z == pytest.approx(onsets[-1], abs=1e-9)


def test_locate_follows_the_map_from_a_transient_onset(orbit_05):
    """The first onset from z0 = -1 (left hold interval): the secant alone diverged there."""
    first = next(
        e.z for e in hybrid.simulate(hybrid.initial_state(-1.0, 0.0, V05), 30.0, V05).events
        if e.kind is EventKind.STICK_ONSET
    )
    assert orbits.locate_stick_slip_orbit(first, V05) == pytest.approx(orbit_05.stick_onset_z, abs=1e-9)


@pytest.mark.parametrize("z0", np.linspace(-4.0, -0.6, 9).tolist())
def test_starts_left_of_the_saddle_all_classify(z0, orbit_05):
    """Cross-check against a long simulation: late onsets on the orbit, or the state at the sink."""
    got = orbits.attractor_details(V05, z0, 0.0)
    assert got.attractor in ("stick_slip_orbit", "equilibrium"), got.message
    tr = hybrid.simulate(hybrid.initial_state(z0, 0.0, V05), 3000.0, V05)
    assert tr.status == "ok"
    onsets = [e for e in tr.events if e.kind is EventKind.STICK_ONSET and e.tau > 2000.0]
    if got.attractor == "stick_slip_orbit":
        assert got.period == pytest.approx(orbit_05.period, rel=1e-9)
        assert len(onsets) > 100
        assert onsets[-1].z == pytest.approx(got.stick_onset_z, abs=1e-9)
        np.testing.assert_allclose(np.diff([e.tau for e in onsets[-3:]]), got.period, rtol=1e-9)
    else:
        c = orbits.find_slip_cycle(V05, got.equilibrium)
        poly = orbits.cycle_polygon(V05, got.equilibrium, c)
        assert orbits.inside_polygon(poly, np.array([z0]), np.array([0.0]))[0]
        assert not onsets
        assert math.hypot(tr.final_state.z - got.z_min, tr.final_state.z_dot) < 1e-3


def test_no_attractor_within_the_horizon_is_a_status(monkeypatch):
    monkeypatch.setattr(orbits, "_ATTRACTOR_HORIZON", 1.0)
    monkeypatch.setattr(orbits, "_CHUNK", 0.5)
    got = orbits.attractor_details(V05, -4.0, 0.0)
    assert got.attractor == "not_converged"
    assert "tau=1" in got.message
    assert all(getattr(got, k) is None for k in orbits.ORBIT_KEYS if k != "attractor")
    assert tuple(orbits.find_attractor(V05, -4.0, 0.0).as_dict()) == orbits.ORBIT_KEYS


def test_slip_cycle_agrees_with_solve_ivp_shooting():
    """Independent method: scipy DOP853 (rtol 1e-12) from the cycle's rightmost point, one turn."""
    from scipy.integrate import solve_ivp

    p = V05
    c = orbits.find_slip_cycle(p, "right")

    def turn(z0: float) -> tuple[float, float, float]:
        def downward(_t, y):
            return y[1]

        downward.direction = -1
        sol = solve_ivp(
            lambda _t, y: [y[1], model.slip_acceleration(y[0], y[1], p)], (0.0, 1.5 * c.period),
            [z0, 0.0], method="DOP853", rtol=1e-12, atol=1e-13, events=downward, dense_output=True,
        )
        # The start itself is a downward crossing (t = 0); the next one closes the turn.
        (k,) = [i for i, t in enumerate(sol.t_events[0]) if t > 1.0]
        t_end = sol.t_events[0][k]
        v_max = max(sol.sol(np.linspace(0.0, t_end, 4001))[1])
        return sol.y_events[0][k][0], t_end, v_max

    z1, period, v_max = turn(c.z_max)
    assert z1 == pytest.approx(c.z_max, abs=1e-8)
    assert period == pytest.approx(c.period, rel=1e-9)
    assert v_max == pytest.approx(c.z_dot_max, abs=1e-6) and v_max < p.V
    # An unstable fixed point of the return map: turns just inside shrink, just outside grow.
    for dA, sign in ((-1e-4, -1.0), (1e-4, 1.0)):
        start = c.z_max + dA
        assert sign * (turn(start)[0] - start) > 0.0


@pytest.mark.parametrize(("z0", "z_dot0"), [(None, None), (2.5, 0.0), (-1.0, 0.8), (5.0, -1.0)])
def test_stopped_belt_ends_at_rest_where_static_friction_holds(z0, z_dot0):
    """V = 0: the slider comes to rest on the belt (was: not_converged after tau = 30000)."""
    p = PAPER.replace(V=0.0)
    got = orbits.attractor_details(p, z0, z_dot0)
    assert tuple(orbits.find_attractor(p, z0, z_dot0).as_dict()) == orbits.ORBIT_KEYS
    assert got.attractor == "equilibrium" and got.equilibrium == "stuck", got.message
    z = got.z_min
    assert got.z_max == z and model.stick_holds(z, p)
    assert got.min_contact_force == pytest.approx(model.stick_contact_force(z, p), rel=1e-15)
    # A long simulation from the same start ends stuck at the same place.
    tr = hybrid.simulate(hybrid.initial_state(got.z0, got.z_dot0, p), 500.0, p)
    assert tr.final_state.phase is model.Phase.STICK
    assert tr.final_state.z == pytest.approx(z, abs=1e-12)


def test_results_are_frozen_and_their_dicts_keep_the_keys(orbit_01):
    """The typed results: frozen, and ``as_dict`` gives the keys (and order) the CLIs print."""
    import dataclasses

    assert tuple(f.name for f in dataclasses.fields(orbits.Orbit)) == orbits.ORBIT_KEYS
    details = orbits.attractor_details(PAPER)
    assert isinstance(details, orbits.AttractorDetails) and details.as_orbit() == orbit_01
    assert tuple(details.as_dict()) == (*orbits.ORBIT_KEYS, "stick_time", "slip_time", "events", "z0", "z_dot0",
                                        "message")
    assert details.stick_time + details.slip_time == pytest.approx(details.period, rel=1e-15)
    assert details.as_dict()["events"] == list(details.events) == ["STICK_TO_SLIP", "STICK_ONSET"]
    ssorbit = orbits.stick_slip_orbit(orbit_01.stick_onset_z, PAPER)
    assert isinstance(ssorbit, orbits.StickSlipOrbit) and ssorbit.as_orbit() == orbit_01
    assert tuple(ssorbit.as_dict()) == (*orbits.ORBIT_KEYS, "stick_time", "slip_time", "events")
    cycle = orbits.find_slip_cycle(V05, "right")
    assert tuple(cycle.as_dict()) == ("z_min", "z_max", "z_dot_min", "z_dot_max", "period", "floquet_multiplier",
                                      "floquet_multiplier_liouville", "equilibrium_z", "min_contact_force")
    point = orbits.CyclePoint(0.5, cycle)
    branch = orbits.CycleBranch("right", 0.3, 0.6, "why", (point,))
    assert branch.as_dict() == {"around": "right", "V_hopf": 0.3, "V_end": 0.6, "end_reason": "why",
                                "points": [{"V": 0.5, **cycle.as_dict()}]}
    for result, name in ((orbit_01, "period"), (details, "message"), (ssorbit, "events"), (cycle, "z_max"),
                         (point, "V"), (branch, "points")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(result, name, None)


def test_dict_forms_of_an_equilibrium_and_of_no_convergence(monkeypatch):
    c = orbits.find_slip_cycle(V05, "right")
    inside = orbits.attractor_details(V05, c.equilibrium_z + 0.5 * (c.z_max - c.equilibrium_z), 0.0)
    assert inside.events is None and inside.stick_time is None
    assert tuple(inside.as_dict()) == (*orbits.ORBIT_KEYS, "z0", "z_dot0", "message", "equilibrium")
    assert inside.as_dict()["equilibrium"] == "right"
    monkeypatch.setattr(orbits, "_ATTRACTOR_HORIZON", 1.0)
    monkeypatch.setattr(orbits, "_CHUNK", 0.5)
    got = orbits.attractor_details(V05, -4.0, 0.0)
    # Not converged: the start and the reason first, then every figure None.
    assert got.as_dict() == {"z0": -4.0, "z_dot0": 0.0, "message": got.message,
                             **dict.fromkeys(orbits.ORBIT_KEYS), "attractor": Attractor.NOT_CONVERGED}
    assert tuple(got.as_dict()) == ("z0", "z_dot0", "message", *orbits.ORBIT_KEYS)
    assert got.as_orbit() == orbits.Orbit.not_converged()
