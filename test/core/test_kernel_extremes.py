"""core.kernel_extremes: the compiled ranges of a dense trajectory equal orbits' Python definition to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from bistable_sim.core import hybrid, kernel_extremes, orbits
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params

CASES = [Params(V=V, n=n, alpha=3.0, zeta=0.01) for V, n in ((0.1, 1.0), (0.33, 1.0), (0.5, 1.0), (1.0, 0.3), (2.0, 3.5))]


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
        assert orbits._segment_extremes(sol, p) == orbits._python_segment_extremes(sol, p)
        # the rows rebuilt from the pieces are the kernel's own rows
        if sol.rows is not None:
            assert np.array_equal(kernel_extremes.segment_rows(sol.segments), sol.rows)
    assert {Phase.SLIP, Phase.STICK} <= phases


def test_overshoot_and_detachment_segments_are_covered():
    phases = set()
    for zeta, z0, v0 in ((0.01, 1.0, 1.5), (1.0, 1.0, 6.0)):
        p = Params(V=0.5, n=0.3, alpha=3.0, zeta=zeta)
        tr = hybrid.simulate(hybrid.initial_state(z0, v0, p), 15.0, p, dense=True)
        phases |= {seg[3] for seg in tr.sol.segments}
        assert orbits._segment_extremes(tr.sol, p) == orbits._python_segment_extremes(tr.sol, p)
    assert {Phase.OVERSHOOT, Phase.DETACHED} <= phases


def test_a_root_that_does_not_converge_falls_back_to_the_definition(monkeypatch):
    p = CASES[0]
    sol = _trajectories(p)[0]
    calls = []

    def python(s, q):
        calls.append(q)
        return {"fallback": True}

    monkeypatch.setattr(orbits, "_python_segment_extremes", python)
    monkeypatch.setattr(kernel_extremes, "extremes", lambda rows, *prm: (np.zeros(5), False))
    assert orbits._segment_extremes(sol, p) == {"fallback": True} and calls == [p]


def test_pieces_that_do_not_fit_the_row_layout_fall_back():
    p = CASES[2]
    sol = orbits.onset_return(orbits.find_attractor(p).stick_onset_z, p, dense=True).sol
    t0, t1, dense, phase = next(seg for seg in sol.segments if seg[3] is Phase.SLIP)
    moved = hybrid.DenseSolution([(0.5 * (t0 + t1), t1, dense, phase)])  # the interpolant starts earlier
    assert kernel_extremes.segment_rows(moved.segments) is None
    assert orbits._segment_extremes(moved, p) == orbits._python_segment_extremes(moved, p)
