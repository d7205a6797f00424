"""
The compiled slip cycles (core.slip_kernel, core.kernel_extremes) against the pure-Python oracle in core.orbits.

The compiled turn steps with the same arithmetic as ``orbits.slip_return`` (``rk.step_friction``,
``rk.dense_friction``) and the root finders are transcribed operation for operation, so the
public functions (compiled) and the ``_python_*`` oracles give the same numbers, bit for bit, and
the same reasons word for word, over a set of parameter points: around the Hopf points, the
paper's belt speeds, other loads, single-equilibrium cases and cases without a cycle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.core import bifurcation, kernel_extremes, orbits
from bistable_sim.core.params import Params

PAPER = Params()
_HOPF = {h.equilibrium: h.V for h in bifurcation.find_hopf(PAPER, V_max=5.0) if h.direction == "stabilizing"}

POINTS = [
    # just above and below each stabilising Hopf point (the cycle is born small)
    PAPER.replace(V=_HOPF["right"] + 1e-4),
    PAPER.replace(V=_HOPF["right"] - 1e-3),
    PAPER.replace(V=_HOPF["left"] + 1e-3),
    # the paper's belt speeds (no cycle, right only, both)
    PAPER.replace(V=0.1),
    PAPER.replace(V=0.33),
    PAPER.replace(V=0.5),
    # other loads, damping and pre-compression; n = 3: a single equilibrium
    PAPER.replace(V=0.5, n=0.5),
    PAPER.replace(V=0.5, n=3.0),
    PAPER.replace(V=0.5, zeta=0.05),
    PAPER.replace(V=0.5, alpha=2.0),
    PAPER.replace(V=1.2, n=2.0),  # left: the turns still shrink up to where they touch the belt
    PAPER.replace(V=2.0, n=0.5),
    PAPER.replace(V=0.1, n=3.0),  # a single node source
]


def _same(compiled, oracle) -> None:
    cycle, reason = compiled
    ref_cycle, ref_reason = oracle
    assert reason == ref_reason
    if ref_cycle is None:
        assert cycle is None
        return
    assert cycle is not None
    # bit for bit, every figure (period, z range, both Floquet multipliers, contact force)
    assert cycle == ref_cycle


@pytest.mark.parametrize("p", POINTS, ids=lambda p: f"V={p.V:.6g},n={p.n:g},zeta={p.zeta:g},alpha={p.alpha:g}")
def test_compiled_slip_cycles_equal_the_python_oracle(p):
    for around in ("left", "right"):
        _same(orbits.slip_cycle_or_reason(p, around), orbits._python_slip_cycle_or_reason(p, around))


@pytest.mark.parametrize(
    ("V", "around", "amplitudes", "words"),
    [
        (0.5, "right", [1e-4, 1e-3, 1e-2], "keeps one sign up to amplitude 0.01"),
        (0.5, "right", [2.0, 3.0], "the turn of amplitude 2 around the right sink touches the belt speed"),
        (0.5, "right", [3.0], "the turn of amplitude 3 around the right sink leaves the well (passes the saddle)"),
        (0.5, "left", [0.5, 1.0, 2.0], "the turn of amplitude 1 around the left sink touches the belt speed"),
        (0.5, "left", [1e-3, 0.2, 0.9, 1.5], ""),  # found between 0.2 and 0.9
    ],
)
def test_reasons_without_a_cycle_are_the_python_ones(V, around, amplitudes, words):
    p = PAPER.replace(V=V)
    compiled = orbits.slip_cycle_or_reason(p, around, amplitudes=amplitudes)
    _same(compiled, orbits._python_slip_cycle_or_reason(p, around, amplitudes=amplitudes))
    assert words in compiled[1]
    assert (compiled[0] is None) == bool(words)


def test_a_found_cycle_is_an_unstable_fixed_point_of_the_python_turn():
    p = PAPER.replace(V=0.5)
    c = orbits.find_slip_cycle(p, "right")
    named = orbits._named_equilibria(p)
    r = orbits.slip_return(c.z_max, p, z_fence=named["saddle"].z)
    assert r.period == c.period
    assert r.z1 == pytest.approx(c.z_max, abs=1e-12)
    assert c.floquet_multiplier > 1.0
    assert c.floquet_multiplier == pytest.approx(c.floquet_multiplier_liouville, rel=1e-6)


@pytest.mark.parametrize("V", [0.33, 0.5])
def test_compiled_polygon_equals_the_python_one(V):
    p = PAPER.replace(V=V)
    c = orbits.find_slip_cycle(p, "right")
    for points in (400, 57):
        np.testing.assert_array_equal(
            orbits.cycle_polygon(p, "right", c, points=points),
            orbits._python_cycle_polygon(p, "right", c, points=points),
        )


@pytest.mark.parametrize("p", [PAPER, PAPER.replace(V=0.5), PAPER.replace(V=0.5, n=3.0), PAPER.replace(V=1.2)],
                         ids=["V=0.1", "V=0.5", "V=0.5,n=3", "V=1.2"])
def test_compiled_extremes_of_a_stick_slip_period_equal_the_python_ones(p):
    z = orbits.find_attractor(p).stick_onset_z
    sol = orbits.onset_return(z, p, dense=True).sol
    assert any(phase == 1 for *_, phase in sol.segments)  # a stick segment is among them
    assert orbits._segment_extremes(sol, p) == orbits._python_segment_extremes(sol, p)


def test_batch_of_cycles_equals_one_at_a_time_and_hints_keep_the_cycle():
    ps = [PAPER.replace(V=V) for V in (0.1, 0.33, 0.4, 0.5, 0.8)] + [PAPER.replace(V=1.2, n=2.0)]
    for around in ("left", "right"):
        batch = orbits.find_slip_cycles(ps, around, workers=2)
        for p, got in zip(ps, batch, strict=True):
            _same(got, orbits.slip_cycle_or_reason(p, around))
        # a neighbour's amplitude as the hint: the same cycle to Brent's tolerance
        hints = [None] + [None if c is None else c.z_max - c.equilibrium_z for c, _ in batch[:-1]]
        near = orbits.find_slip_cycles(ps, around, hints=[None if h is None else 1.01 * h for h in hints])
        for (c, reason), (c_hint, reason_hint) in zip(batch, near, strict=True):
            if c is None:
                assert c_hint is None and reason_hint == reason
                continue
            for key in ("z_max", "period", "z_min", "floquet_multiplier_liouville"):
                assert getattr(c_hint, key) == pytest.approx(getattr(c, key), rel=1e-11)
            assert c_hint.floquet_multiplier == pytest.approx(c.floquet_multiplier, rel=1e-6)
    with pytest.raises(ValueError, match="hints"):
        orbits.find_slip_cycles(ps, "left", hints=[None])


def test_segment_rows_round_trip_the_dense_solution():
    p = PAPER.replace(V=0.5)
    sol = orbits.onset_return(orbits.find_attractor(p).stick_onset_z, p, dense=True).sol
    rows = kernel_extremes.segment_rows(sol.segments)
    assert rows.shape == (len(sol.segments), 20)
    taus = np.linspace(sol.tau_start, sol.tau_end, 101)[1:-1]
    from bistable_sim.core.kernel import dense_eval

    idx = np.searchsorted(rows[:, 0], taus, side="right") - 1
    got = np.array([dense_eval(rows[i], t) for i, t in zip(idx.tolist(), taus.tolist(), strict=True)])
    np.testing.assert_array_equal(got, sol(taus))
    assert math.isclose(rows[-1, 1], sol.tau_end)


def test_chained_scan_along_a_line_finds_the_same_cycles_and_limits():
    # In map order along V (both sides of both Hopf points, and past where the left cycle stops
    # being slip-only): each set starts from its neighbour's amplitude.
    ps = [PAPER.replace(V=float(V), n=n) for n in (1.0, 2.0) for V in np.linspace(0.3, 1.4, 23)]
    for around in ("left", "right"):
        plain = orbits.find_slip_cycles(ps, around)
        chained = orbits.find_slip_cycles(ps, around, chain=True, workers=2)
        assert sum(c is not None for c, _ in plain) >= 10
        assert any("still shrink" in r for _, r in plain) or around == "right"
        for (c, reason), (c_chain, reason_chain) in zip(plain, chained, strict=True):
            assert (c is None) == (c_chain is None)
            if c is None:
                assert reason_chain.split(" up to amplitude")[0] == reason.split(" up to amplitude")[0]
                continue
            assert c_chain.z_max == pytest.approx(c.z_max, rel=1e-12)
            assert c_chain.period == pytest.approx(c.period, rel=1e-11)


def test_sinks_located_by_the_caller_give_the_same_cycles():
    ps = [PAPER.replace(V=V) for V in (0.1, 0.4, 0.5)]
    sinks = []
    for p in ps:
        named = orbits._named_equilibria(p)
        eq = named["right"]
        sinks.append((eq.z, orbits._fence(named, "right")) if eq.kind.endswith("sink") else None)
    given = orbits.find_slip_cycles(ps, "right", sinks=sinks)
    assert given[0] == (None, "not a sink")
    assert given[1:] == orbits.find_slip_cycles(ps[1:], "right")
    with pytest.raises(ValueError, match="sinks"):
        orbits.find_slip_cycles(ps, "right", sinks=sinks[:1])


def test_chain_run_lengths_chain_each_run_on_its_own():
    ps = [PAPER.replace(V=float(V)) for V in np.linspace(0.3, 0.9, 7)]
    runs = orbits.find_slip_cycles(ps, "right", chain=[4, 3])
    assert runs == orbits.find_slip_cycles(ps[:4], "right", chain=[4]) + orbits.find_slip_cycles(ps[4:], "right", chain=[3])
    assert orbits.find_slip_cycles(ps, "right", chain=[1] * 7) == orbits.find_slip_cycles(ps, "right")
    # a run's first set has no neighbour before it: find_slip_cycle's result to the bit
    assert runs[4] == orbits.find_slip_cycles(ps[4:5], "right")[0]
    for bad, fragment in (([4, 2], "sum to 6"), ([7, 0], ">= 1"), ([3.5, 3.5], "integers")):
        with pytest.raises(ValueError, match=fragment):
            orbits.find_slip_cycles(ps, "right", chain=bad)


def test_locate_many_without_the_fd_multiplier_skips_only_it():
    """fd_multiplier=False: floquet_multiplier NaN, every other property and outcome the same bits."""
    from bistable_sim.core import slip_kernel as sk

    ps = [PAPER.replace(V=V) for V in (0.1, 0.33, 0.5, 0.8)] + [PAPER.replace(V=1.2, n=2.0)]
    for around in ("left", "right"):
        N = len(ps)
        ks = np.array([sk.param_vector(p) for p in ps])
        setups = [orbits._sink_setup(p, around) for p in ps]
        look = np.array([eq is not None for eq, _f, _r in setups])
        z_eq = np.array([eq.z if eq is not None else 0.0 for eq, _f, _r in setups])
        fence = np.array([f if eq is not None else 0.0 for eq, f, _r in setups])
        runs = []
        for flag in (True, False):
            out = (np.empty(N, dtype=np.int64), np.empty(N), np.empty(N, dtype=np.int64), np.empty((N, sk.N_PROPERTIES)))
            sk.locate_many(ks, z_eq, fence, look, np.full(N, np.nan), 0.05, 0, orbits._amplitude_grid(None),
                           sk.TAU_MAX, *out, np.empty((N, 0, 2)), flag)
            runs.append(out)
        (codes, amps, turns, props), (codes_f, amps_f, turns_f, props_f) = runs
        assert np.any(codes == sk.SCAN_FOUND)
        np.testing.assert_array_equal(codes, codes_f)
        np.testing.assert_array_equal(amps, amps_f)
        np.testing.assert_array_equal(turns, turns_f)
        fm = sk.PROPERTY_NAMES.index("floquet_multiplier")
        assert np.all(np.isnan(props_f[:, fm]))
        rest = [i for i in range(sk.N_PROPERTIES) if i != fm]
        np.testing.assert_array_equal(props[:, rest], props_f[:, rest])


def test_find_slip_cycles_without_the_fd_multiplier():
    ps = [PAPER.replace(V=V) for V in (0.1, 0.33, 0.5)] + [PAPER.replace(V=1.2, n=2.0)]
    for around in ("left", "right"):
        for chain in (False, [2, 2]):
            full = orbits.find_slip_cycles(ps, around, chain=chain, workers=1)
            light = orbits.find_slip_cycles(ps, around, chain=chain, workers=1, fd_multiplier=False)
            assert any(c is not None for c, _ in full)
            for (c, reason), (c_light, reason_light) in zip(full, light, strict=True):
                assert reason_light == reason
                if c is None:
                    assert c_light is None
                    continue
                assert c_light.floquet_multiplier is None
                assert c_light.as_dict() == {**c.as_dict(), "floquet_multiplier": None}


def test_polygons_kept_from_the_measuring_turn_are_cycle_polygons_to_the_bit():
    """find_slip_cycles_and_polygons: find_slip_cycles' list, and each cycle's cycle_polygon from the turn that measured it."""
    ps = [PAPER.replace(V=float(V), n=n) for n in (1.0, 2.0) for V in np.linspace(0.3, 1.4, 12)]
    for around in ("left", "right"):
        for kwargs in ({}, {"chain": [6, 6, 12], "fd_multiplier": False}):
            found, polygons = orbits.find_slip_cycles_and_polygons(ps, around, workers=1, **kwargs)
            assert found == orbits.find_slip_cycles(ps, around, workers=1, **kwargs)
            assert sum(c is not None for c, _ in found) >= 5
            for p, (cycle, _reason), polygon in zip(ps, found, polygons, strict=True):
                if cycle is None:
                    assert polygon is None
                    continue
                np.testing.assert_array_equal(polygon, orbits.cycle_polygon(p, around, cycle))
    assert orbits.find_slip_cycles_and_polygons(ps[:2], "right", points=0)[1] == [None, None]
    with pytest.raises(ValueError, match="points"):
        orbits.find_slip_cycles_and_polygons(ps[:2], "right", points=-1)
