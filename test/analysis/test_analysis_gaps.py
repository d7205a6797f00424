"""Issue 15 item 2: holes in a recording (dropped samples or events) split the analysis, never bridged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bistable_sim.analysis.gaps import find_gaps, grid_interval_ns
from bistable_sim.analysis.series import events_from_records, states_from_records
from bistable_sim.analysis.session import analyze_bag, analyze_series
from bistable_sim.analysis.steady import NOT_CONVERGED, STICK_SLIP, hermite_extrema
from bistable_sim.core.params import Params
from bistable_sim.sim.headless import run as run_headless
from bistable_sim.sim.headless import write_bag
from bistable_sim.sim.runtime import Simulation

PARAMS = Params(V=0.1)
RATE = 200.0


@pytest.fixture(scope="module")
def run():
    states, records = run_headless(Simulation({"belt_speed": PARAMS.V, "sample_rate": RATE, "z0": 0.1},
                                              end_ns=200_000_000_000))
    events = [e.as_dict() for e in records]
    intact = analyze_series(states_from_records(states), events_from_records(events), PARAMS,
                            with_model=False, sample_interval_ns=1e9 / RATE)[0].steady
    assert intact.attractor == STICK_SLIP and intact.gaps.complete
    return states, events, intact


def _drop(states, events, state_windows, event_windows):
    t = states["stamp_ns"] * 1e-9
    keep = np.ones(states.size, bool)
    for a, b in state_windows:
        keep &= ~((t >= a) & (t < b))
    kept_events = [e for e in events if not any(a <= e["stamp_ns"] * 1e-9 < b for a, b in event_windows)]
    return states[keep], kept_events


def _analyse(states, events):
    return analyze_series(states_from_records(states), events_from_records(events), PARAMS, with_model=False,
                          sample_interval_ns=1e9 / RATE)[0].steady


def test_bridged_gap_is_not_interpolated(run):
    """Between two samples 70 tau apart the Hermite cubic invents an extremum far outside the data."""
    states, events, _ = run
    # Keep every sample only in short bursts, as a recorder that drops most of its queue does.
    t = states["stamp_ns"] * 1e-9
    keep = (t < 100) | (np.mod(t - 100, 7.0) < 0.05)
    damaged = _analyse(states[keep], events)
    last = states["stamp_ns"][keep][-1]
    assert damaged.gaps.missing_samples == int((~keep & (states["stamp_ns"] < last)).sum())
    assert len(damaged.gaps.spans) == 14 and "14 gaps in the samples" in damaged.reason
    # Before: "converged", z in [-0.709, 6.857] although the samples lie in [2.827, 3.443].
    if damaged.attractor != NOT_CONVERGED:
        recorded = states[keep]["z"][states[keep]["stamp_ns"] >= damaged.t_steady_ns]
        assert damaged.z_min >= recorded.min() - 1e-6 and damaged.z_max <= recorded.max() + 1e-6
    # The helper itself refuses to interpolate across more than the allowed step.
    s = states[keep]
    tau_x, _, _ = hermite_extrema(s["tau"], s["z"], s["z_dot"], max_step=1.5 * PARAMS.omega / RATE)
    assert np.all(np.diff(s["tau"])[np.searchsorted(s["tau"], tau_x) - 1] <= 1.5 * PARAMS.omega / RATE)


@pytest.mark.parametrize("seed", range(6))
def test_random_drops_never_give_a_wrong_converged_result(run, seed):
    states, events, intact = run
    rng = np.random.default_rng(seed)
    windows = [(a, a + rng.uniform(0.5, 15.0)) for a in rng.uniform(0.0, 190.0, 5)]
    event_windows = [(a, a + rng.uniform(0.5, 15.0)) for a in rng.uniform(0.0, 190.0, 5)]
    kept_states, kept_events = _drop(states, events, windows, event_windows)
    damaged = _analyse(kept_states, kept_events)
    assert not damaged.gaps.complete and "gap" in damaged.reason
    if damaged.attractor != NOT_CONVERGED:
        assert damaged.attractor == intact.attractor
        assert damaged.period == pytest.approx(intact.period, rel=1e-9)
        assert damaged.z_min == pytest.approx(intact.z_min, abs=1e-6)
        assert damaged.z_max == pytest.approx(intact.z_max, abs=1e-6)
        assert damaged.stick_fraction == pytest.approx(intact.stick_fraction, rel=1e-6)


def test_lost_events_are_found_from_the_phases(run):
    states, events, _ = run
    late = [e for e in events if e["stamp_ns"] * 1e-9 > 150]
    victim = late[len(late) // 2]
    kept = [e for e in events if e is not victim]
    damaged = _analyse(states, kept)
    assert damaged.gaps.spans == () and damaged.gaps.unrecorded_transitions == 1
    first_after = int(np.searchsorted(states["tau"], victim["tau"]))
    assert damaged.gaps.transition_stamps_ns == (int(states["stamp_ns"][first_after]),)
    assert "1 phase change without a recorded event" in damaged.reason
    assert damaged.tau_steady is None or damaged.tau_steady >= victim["tau"]


def test_grid_interval_and_edges():
    stamps = np.arange(0, 1000, 5, dtype=np.int64) * 1_000_000
    assert grid_interval_ns(stamps) == 5_000_000 and grid_interval_ns(stamps, 5e6) == 5_000_000
    # The node's rate was changed at runtime: the samples' own spacing is the grid.
    assert grid_interval_ns(stamps, 1e6) == 5_000_000
    assert grid_interval_ns(stamps[:1]) is None


def test_gaps_in_json_and_text(run, tmp_path):
    states, events, intact = run
    kept_states, kept_events = _drop(states, events, [(50.0, 52.0)], [])
    bag = tmp_path / "gappy"
    write_bag(bag, kept_states, kept_events, {"belt_speed": PARAMS.V, "sample_rate": RATE})
    analysis = analyze_bag(bag, with_model=False)
    seg = json.loads(json.dumps(analysis.as_dict(), allow_nan=False))["segments"][0]
    assert seg["gaps"]["gaps"] == 1 and seg["gaps"]["missing_samples"] == 400 and not seg["gaps"]["complete"]
    assert seg["gaps"]["spans"] == [[int(49.995e9), int(52e9), 400]]
    assert seg["attractor"] == STICK_SLIP and seg["period"] == pytest.approx(intact.period, rel=1e-9)
    from bistable_sim.analysis.report import summary_text
    assert "1 gap in the samples (400 missing" in summary_text(analysis)
    intact_bag = tmp_path / "intact"
    write_bag(intact_bag, states, events, {"belt_speed": PARAMS.V, "sample_rate": RATE})
    seg = analyze_bag(intact_bag, with_model=False).as_dict()["segments"][0]
    assert seg["gaps"]["complete"] and seg["gaps"]["interval_ns"] == 5_000_000


def test_find_gaps_counts_the_ends(run):
    states, events, _ = run
    s = states_from_records(states[(states["stamp_ns"] >= int(10e9)) & (states["stamp_ns"] <= int(150e9))])
    gaps = find_gaps(s, events_from_records(events), interval_ns=5e6, t_start_ns=0, t_end_ns=int(200e9))
    assert gaps.missing_at_start == 1999 and gaps.missing_at_end == 9999 and gaps.holes == 0


@pytest.mark.parametrize("damage", ["all", "first", "some", "event"])
def test_non_finite_records_are_left_out_and_reported(run, tmp_path, capsys, damage):
    """Issue 15 item 7: NaN states in a bag gave a ValueError traceback from the model's initial state."""
    from bistable_sim.cli.analyze_bag import main

    states, events, intact = run
    states, events = states.copy(), [dict(e) for e in events]
    if damage == "all":
        states["z"][:] = np.nan
    elif damage == "first":
        states["z"][0] = states["z_dot"][0] = np.nan
    elif damage == "some":
        states["z"][5000:5010] = np.nan
        states["z_dot"][6000] = np.inf
    else:
        events[3]["z"] = float("nan")
    bag = tmp_path / damage
    write_bag(bag, states, events, {"belt_speed": PARAMS.V, "sample_rate": RATE})
    assert main([str(bag), "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    seg = json.loads(out)["segments"][0]
    expected = {"all": (40001, 0), "first": (1, 0), "some": (11, 0), "event": (0, 1)}[damage]
    assert (seg["gaps"]["nonfinite_samples"], seg["gaps"]["nonfinite_events"]) == expected
    assert "non-finite values left out" in seg["reason"]
    if damage == "all":
        assert seg["attractor"] == NOT_CONVERGED and seg["predicted"] is None
    else:
        assert seg["attractor"] == STICK_SLIP and seg["period"] == pytest.approx(intact.period, rel=1e-9)
        assert seg["z_min"] == pytest.approx(intact.z_min, abs=1e-6)
        assert seg["predicted"]["attractor"] == "stick_slip_orbit"
