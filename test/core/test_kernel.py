"""
The compiled kernel against its oracle: generated stages, the field, and whole runs of the engine.

``core.kernel.run`` is the pure-Python ``hybrid._Engine`` loop compiled with numba; both take the
field from ``core.field``. These tests hold them to the same numbers, bit for bit, over slip,
stick, overshoot, detachment, samples, dense output, stop events, loose tolerances, parameter
changes and the event bound.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from bistable_sim.core import _dop853, field, hybrid, kernel_field, model, rk
from bistable_sim.core.hybrid import EventKind, Phase, State
from bistable_sim.core.params import Params

ROOT = Path(__file__).resolve().parents[2]


def _generator():
    spec = importlib.util.spec_from_file_location("gen_dop853_kernel", ROOT / "scripts" / "gen_dop853_kernel.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_stage_code_is_current():
    gen = _generator()
    assert Path(_dop853.__file__).read_text() == gen.render(), "run python scripts/gen_dop853_kernel.py"
    assert gen.main(["--check"]) == 0


@pytest.mark.parametrize("sign", [1.0, -1.0, 0.0])
def test_compiled_step_and_dense_output_equal_the_python_step_bit_for_bit(sign):
    p = Params(V=0.3)
    dmu = p.mu_s - p.mu_k
    c = field.phase_constants(sign, p.V, p.mu_s, p.mu_k, p.d)
    rng = np.random.default_rng(7)
    kz, kv, fz, fv = np.empty(16), np.empty(16), np.empty(7), np.empty(7)
    for _ in range(300):
        z0, v0, h = rng.uniform(-5, 5), rng.uniform(-1.5, 0.6), rng.uniform(1e-5, 0.5)
        a0 = field.phase_acceleration(z0, v0, p.zeta, p.alpha, p.n, *c)
        s = rk.step_friction(z0, v0, a0, h, 1e-10, 1e-10, sign, p.zeta, p.alpha, p.n, p.V, p.mu_k, dmu, p.d)
        got = _dop853.step(z0, v0, a0, h, 1e-10, 1e-10, p.zeta, p.alpha, p.n, *c, kz, kv)
        assert got == (s.z1, s.v1, s.a1, s.R1, s.error)
        d = rk.dense_friction(0.0, s, sign, p.zeta, p.alpha, p.n, p.V, p.mu_k, dmu, p.d)
        _dop853.dense(z0, v0, got[0], got[1], h, p.zeta, p.alpha, p.n, *c, kz, kv, fz, fv)
        assert tuple(fz) == d.fz and tuple(fv) == d.fv


def test_compiled_field_equals_the_field_and_the_model():
    p = Params(zeta=0.05, V=0.5)
    rng = np.random.default_rng(3)
    for z, v in rng.uniform(-6, 6, size=(200, 2)):
        assert kernel_field.contact_force(z, v, p.zeta, p.alpha, p.n) == field.contact_force(z, v, p.zeta, p.alpha, p.n)
        assert kernel_field.contact_force(z, v, p.zeta, p.alpha, p.n) == model.contact_force(z, v, p)
        assert kernel_field.tangential_force(z, v, p.zeta, p.alpha) == model.tangential_force(z, v, p)
        assert kernel_field.friction_coefficient(v, p.mu_s, p.mu_k, p.d) == model.friction_coefficient(v, p)
        assert kernel_field.contact_force_rate(z, v, 0.3, p.zeta, p.alpha) == field.contact_force_rate(
            z, v, 0.3, p.zeta, p.alpha
        )
        for sign in (1.0, -1.0, 0.0):
            c = field.phase_constants(sign, p.V, p.mu_s, p.mu_k, p.d)
            assert kernel_field.phase_acceleration(z, v, p.zeta, p.alpha, p.n, *c) == field.phase_acceleration(
                z, v, p.zeta, p.alpha, p.n, *c
            )
        # the continued law equals the model's on each phase's own side
        slip = field.phase_acceleration(z, -abs(v) + p.V, p.zeta, p.alpha, p.n, *field.phase_constants(
            1.0, p.V, p.mu_s, p.mu_k, p.d))
        assert slip == pytest.approx(model.slip_acceleration(z, -abs(v) + p.V, p), abs=1e-13)


def _same_trajectory(a: hybrid.Trajectory, b: hybrid.Trajectory) -> None:
    assert a.status == b.status and a.message == b.message
    assert a.events == b.events
    for name in ("tau", "z", "z_dot", "phase"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


CASES = [
    ("stick-slip V=0.1", Params(), (3.0, -0.5), 200.0),
    ("two sinks V=0.5", Params(V=0.5), (-3.5, 0.25), 150.0),
    ("n=3", Params(V=0.5, n=3.0), (2.0, 0.0), 150.0),
    ("overshoot", Params(mu_s=0.1, mu_k=0.05), (0.2, 0.0), 40.0),
    ("stick into overshoot", Params(mu_s=0.5, mu_k=0.3), (0.2, 0.1), 30.0),
    ("detachment", Params(zeta=0.0, n=0.0), (1.0, 0.0), 40.0),
    ("detachment with friction", Params(n=0.3, V=0.5), (3.5, 0.0), 60.0),
    ("no friction", Params(zeta=0.0, mu_s=0.0, mu_k=0.0), (2.0, 0.0), 60.0),
    ("belt stopped", Params(V=0.0), (2.0, -0.3), 60.0),
]


@pytest.mark.parametrize(("name", "p", "start", "tau_end"), CASES, ids=[c[0] for c in CASES])
def test_compiled_engine_equals_the_oracle(name, p, start, tau_end):
    s0 = hybrid.initial_state(*start, p)
    _same_trajectory(hybrid.simulate(s0, tau_end, p), hybrid.simulate_reference(s0, tau_end, p))
    taus = np.linspace(0.0, tau_end, 777)
    a = hybrid.simulate(s0, tau_end, p, t_eval=taus, dense=True)
    b = hybrid.simulate_reference(s0, tau_end, p, t_eval=taus, dense=True)
    _same_trajectory(a, b)
    fine = np.linspace(0.0, tau_end, 2001)
    np.testing.assert_array_equal(a.sol(fine), b.sol(fine))
    loose_a = hybrid.simulate(s0, tau_end, p, rtol=1e-8, atol=1e-8)
    loose_b = hybrid.simulate_reference(s0, tau_end, p, rtol=1e-8, atol=1e-8)
    _same_trajectory(loose_a, loose_b)
    stop = (EventKind.STICK_ONSET, EventKind.DETACHMENT)
    _same_trajectory(
        hybrid.simulate(s0, tau_end, p, stop_on=stop), hybrid.simulate_reference(s0, tau_end, p, stop_on=stop)
    )


@pytest.mark.parametrize(("name", "p", "start", "tau_end"), CASES, ids=[c[0] for c in CASES])
def test_compiled_ticks_equal_the_oracle_across_parameter_changes(name, p, start, tau_end):
    """The node's use: many short ``advance`` calls with samples, the parameters changed midway."""
    sa = sb = hybrid.initial_state(*start, p)
    changed = p.replace(V=p.V + 0.2)
    dt = tau_end / 40.0
    for k in range(40):
        q = p if k < 20 else changed
        taus = sa.tau + dt * np.arange(1, 8) / 7.0
        ra = hybrid.advance(sa, dt, q, sample_taus=taus)
        rb = hybrid.advance_reference(sb, dt, q, sample_taus=taus)
        assert ra.state == rb.state and ra.state.step_hint == rb.state.step_hint
        assert ra.events == rb.events and ra.status == rb.status
        np.testing.assert_array_equal(ra.samples, rb.samples)
        sa, sb = ra.state, rb.state


def test_event_bound_and_messages_equal_the_oracle():
    p = Params()
    s0 = hybrid.initial_state(3.0, -0.5, p)
    a = hybrid.advance(s0, 500.0, p, max_events=3)
    b = hybrid.advance_reference(s0, 500.0, p, max_events=3)
    assert a.status == b.status == "event_limit" and a.message == b.message
    assert len(a.events) == 3 and a.events == b.events and a.state == b.state


def test_periods_agree_with_the_oracle():
    p = Params()
    from bistable_sim.core import orbits

    z = orbits.find_attractor(p).stick_onset_z
    st = State(0.0, z, p.V, Phase.STICK)
    for rtol in (1e-12, 1e-9, 3e-9):
        a = hybrid.simulate(st, 100.0, p, stop_on=(EventKind.STICK_ONSET,), rtol=rtol, atol=rtol).events[-1].tau
        b = hybrid.simulate_reference(st, 100.0, p, stop_on=(EventKind.STICK_ONSET,), rtol=rtol, atol=rtol)
        assert math.isclose(a, b.events[-1].tau, rel_tol=1e-11)


def test_next_event_is_the_last_event_of_a_stopped_simulation():
    p = Params(V=0.5)
    s0 = hybrid.initial_state(-3.5, 0.25, p)
    kinds = (EventKind.STICK_ONSET,)
    tr = hybrid.simulate(s0, 50.0, p, stop_on=kinds)
    assert hybrid.next_event(s0, p, kinds, tau_max=50.0) == tr.events[-1]
    assert tr.events[-1].kind is EventKind.STICK_ONSET
    assert hybrid.next_event(s0, p, kinds, tau_max=1e-3) is None
    assert hybrid.next_event(s0, p, (EventKind.DETACHMENT,), tau_max=50.0) is None
    with pytest.raises(ValueError, match="tau_max"):
        hybrid.next_event(s0, p, kinds, tau_max=math.nan)
