"""core.extremes: the compiled ranges of a dense trajectory equal orbits' Python definition to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from bistable_sim.core import extremes, hybrid, orbits
from bistable_sim.core.model import Phase, contact_force
from bistable_sim.core.params import Params

CASES = [Params(V=V, n=n, alpha=3.0, zeta=0.01) for V, n in ((0.1, 1.0), (0.33, 1.0), (0.5, 1.0), (1.0, 0.3), (2.0, 3.5))]


def _prm(p: Params) -> np.ndarray:
    return np.array([p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d])


def _trajectories(p: Params) -> list[hybrid.DenseSolution]:
    """Return the stick-slip orbit's period, the slip cycles, and free runs through every phase."""
    sols = []
    d = orbits.find_attractor(p)
    if d.attractor == "stick_slip_orbit":
        sols.append(orbits.onset_return(d.stick_onset_z, p, dense=True).sol)
    named = orbits._named_equilibria(p)
    for name in named:
        cycle = orbits.find_slip_cycle(p, name) if name != "saddle" else None
        if cycle is not None:
            r = orbits.slip_return(cycle.z_max, p, z_fence=orbits._fence(named, name), keep=True)
            sols.append(hybrid.DenseSolution([(t0, t1, dd, Phase.SLIP) for t0, t1, dd in r.pieces]))
    for z0, v0 in ((1.0, p.V + 4.0), (-3.0, -1.0), (0.5, p.V + 0.2)):
        tr = hybrid.simulate(hybrid.initial_state(z0, v0, p), 15.0, p, dense=True)
        sols.append(tr.sol)
    return sols


@pytest.mark.parametrize("p", CASES, ids=lambda p: f"V={p.V},n={p.n}")
def test_same_figures_as_the_python_definition_bit_for_bit(p):
    phases = set()
    for sol in _trajectories(p):
        phases |= {seg[3] for seg in sol.segments}
        assert orbits._segment_extremes(sol, p) == orbits._segment_extremes_python(sol, p)
        # the rows rebuilt from the pieces are the kernel's own rows
        if sol.rows is not None:
            assert np.array_equal(orbits._segment_rows(sol.segments), sol.rows)
    assert {Phase.SLIP, Phase.STICK} <= phases


def test_overshoot_and_detachment_segments_are_covered():
    phases = set()
    for zeta, z0, v0 in ((0.01, 1.0, 1.5), (1.0, 1.0, 6.0)):
        p = Params(V=0.5, n=0.3, alpha=3.0, zeta=zeta)
        tr = hybrid.simulate(hybrid.initial_state(z0, v0, p), 15.0, p, dense=True)
        phases |= {seg[3] for seg in tr.sol.segments}
        assert orbits._segment_extremes(tr.sol, p) == orbits._segment_extremes_python(tr.sol, p)
    assert {Phase.OVERSHOOT, Phase.DETACHED} <= phases


def test_bounded_minimum_is_scipys():
    p = Params(V=0.5, n=1.0, alpha=3.0, zeta=0.3)
    prm = _prm(p)
    row = np.zeros(20)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = np.sort(rng.uniform(-4.0, 4.0, 2))
        ref = minimize_scalar(lambda z: contact_force(z, p.V, p), bounds=(a, b), method="bounded",
                              options={"xatol": 1e-12})
        assert extremes._bounded_minimum(True, row, prm, a, b) == float(ref.fun)


def test_a_root_that_does_not_converge_falls_back_to_the_definition(monkeypatch):
    p = CASES[0]
    sol = _trajectories(p)[0]
    calls = []

    def python(s, q):
        calls.append(q)
        return {"fallback": True}

    monkeypatch.setattr(orbits, "_segment_extremes_python", python)
    monkeypatch.setattr(extremes, "segment_extremes", lambda rows, prm: (0.0,) * 5 + (extremes.STATUS_NO_CONVERGENCE,))
    assert orbits._segment_extremes(sol, p) == {"fallback": True} and calls == [p]
