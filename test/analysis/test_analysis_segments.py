"""Splitting a recording into segments at commands and resets."""

from __future__ import annotations

import numpy as np
import pytest

from bistable_sim.analysis.segments import split_segments
from bistable_sim.analysis.series import (
    AnalysisError,
    EventKind,
    events_from_records,
    json_ready,
    states_from_records,
)
from bistable_sim.core.params import Params

OMEGA = 10.0


def states(t_s: np.ndarray, V=0.1, n_load=1.0, segment=0):
    """Return samples at ``t_s``; ``V``, ``n_load``, ``segment`` are scalars or arrays like ``t_s``."""
    tau = OMEGA * t_s
    n = t_s.size
    return states_from_records({
        "stamp_ns": np.round(t_s * 1e9).astype(np.int64), "segment": np.broadcast_to(segment, n), "tau": tau,
        "z": np.sin(tau), "z_dot": np.cos(tau), "contact_force": np.ones(n), "friction_force": np.zeros(n),
        "friction_coefficient": np.zeros(n), "belt_speed": np.broadcast_to(V, n),
        "normal_load": np.broadcast_to(n_load, n), "phase": np.zeros(n),
    })


def event(t_s: float, kind: EventKind, command: str = "", value: float = 0.0, V: float = 0.1, n: float = 1.0):
    return {"stamp_ns": round(t_s * 1e9), "segment": 0, "kind": int(kind), "tau": OMEGA * t_s,
            "z": float(np.sin(OMEGA * t_s)), "z_dot": float(np.cos(OMEGA * t_s)), "contact_force": 1.0,
            "phase_before": 0, "phase_after": 0, "belt_speed": V, "normal_load": n, "command": command,
            "value": value}


T = np.arange(0, 2001) * 0.005  # 10 s at 200 Hz


def test_commands_split_and_update_params():
    evs = events_from_records([
        event(1.0, EventKind.STICK_ONSET),
        event(3.0, EventKind.COMMAND_APPLIED, "belt_speed", 0.33, V=0.33),
        event(6.0, EventKind.COMMAND_APPLIED, "normal_load", 2.0, V=0.33, n=2.0),
    ])
    # The samples at 3.0 and 6.0 s were taken after the commands: they carry the new values.
    segs = split_segments(states(T, V=np.where(T >= 3.0, 0.33, 0.1), n_load=np.where(T >= 6.0, 2.0, 1.0)),
                          evs, Params(V=0.1))
    assert [s.cause for s in segs] == ["start", "belt_speed", "normal_load"]
    assert [(s.params.V, s.params.n) for s in segs] == [(0.1, 1.0), (0.33, 1.0), (0.33, 2.0)]
    assert [s.t_start_ns for s in segs] == [0, 3_000_000_000, 6_000_000_000]
    assert [s.t_end_ns for s in segs] == [3_000_000_000, 6_000_000_000, 10_000_000_000]
    assert [s.n_samples for s in segs] == [600, 600, 801]
    assert segs[0].event_slice == slice(0, 1)
    # A segment starts from the state at its command event, exactly.
    assert segs[1].z0 == pytest.approx(np.sin(30.0)) and segs[1].tau0 == 30.0
    assert segs[0].z0 == 0.0 and segs[0].z_dot0 == 1.0


def test_a_sample_at_the_boundary_taken_before_the_command_stays_behind():
    evs = events_from_records([event(3.0, EventKind.COMMAND_APPLIED, "belt_speed", 0.33, V=0.33)])
    segs = split_segments(states(T, V=np.where(T > 3.0, 0.33, 0.1)), evs, Params(V=0.1))
    assert [s.n_samples for s in segs] == [601, 1400]
    evs = events_from_records([{**event(3.0, EventKind.RESET, V=0.1), "segment": 1}])
    segs = split_segments(states(T, segment=np.where(T > 3.0, 1, 0)), evs, Params(V=0.1))
    assert [s.n_samples for s in segs] == [601, 1400]


def test_simultaneous_commands_open_one_segment():
    evs = events_from_records([
        event(4.0, EventKind.COMMAND_APPLIED, "belt_speed", 0.5, V=0.5),
        event(4.0, EventKind.COMMAND_APPLIED, "normal_load", 3.0, V=0.5, n=3.0),
    ])
    segs = split_segments(states(T), evs, Params())
    assert len(segs) == 2
    assert segs[1].cause == "belt_speed+normal_load"
    assert (segs[1].params.V, segs[1].params.n) == (0.5, 3.0)


def test_reset_starts_a_segment_with_the_values_in_effect():
    evs = events_from_records([
        event(2.0, EventKind.COMMAND_APPLIED, "belt_speed", 0.5, V=0.5),
        event(5.0, EventKind.RESET, V=0.5, n=1.0),
    ])
    segs = split_segments(states(T), evs, Params())
    assert [s.cause for s in segs] == ["start", "belt_speed", "reset"]
    assert segs[2].params.V == 0.5


def test_command_at_the_first_instant_replaces_the_initial_params():
    evs = events_from_records([event(0.0, EventKind.COMMAND_APPLIED, "belt_speed", 0.2, V=0.2)])
    segs = split_segments(states(T), evs, Params(V=0.1))
    assert len(segs) == 1 and segs[0].params.V == 0.2


def test_empty_segment_is_an_error_naming_it():
    evs = events_from_records([
        event(4.001, EventKind.COMMAND_APPLIED, "belt_speed", 0.2, V=0.2),
        event(4.002, EventKind.COMMAND_APPLIED, "belt_speed", 0.3, V=0.3),
    ])
    with pytest.raises(AnalysisError, match=r"segment 1 \(belt_speed at t=4.001000 s\) is empty"):
        split_segments(states(T), evs, Params())


def test_unknown_command_and_bad_value_are_errors():
    with pytest.raises(AnalysisError, match="unknown command 'gain'"):
        split_segments(states(T), events_from_records([event(1.0, EventKind.COMMAND_APPLIED, "gain", 1.0)]),
                       Params())
    with pytest.raises(AnalysisError, match="V must be finite"):
        split_segments(states(T), events_from_records([event(1.0, EventKind.COMMAND_APPLIED, "belt_speed",
                                                             -1.0)]), Params())


def test_no_samples_is_an_error():
    with pytest.raises(AnalysisError, match="no SliderState samples"):
        split_segments(states(np.empty(0)), events_from_records([]), Params())


def test_records_are_checked_and_sorted():
    with pytest.raises(AnalysisError, match="no field 'segment'"):
        states_from_records({"stamp_ns": np.zeros(2)})
    shuffled = states(T[::-1].copy())
    assert np.all(np.diff(shuffled.stamp_ns) > 0)
    with pytest.raises(AnalysisError, match="2 command strings for 1 events"):
        arr = np.zeros(1, dtype=[(name, float) for name in
                                 ("stamp_ns", "segment", "kind", "tau", "z", "z_dot", "contact_force",
                                  "phase_before", "phase_after", "belt_speed", "normal_load", "value")])
        events_from_records(arr, ["a", "b"])


def test_json_ready_converts_numpy_and_non_finite():
    out = json_ready({"a": np.float64(1.5), "b": np.int32(3), "c": (np.nan, np.array([1, 2])), "d": 2j})
    assert out == {"a": 1.5, "b": 3, "c": [None, [1, 2]], "d": [0.0, 2.0]}


def test_a_parameter_change_from_the_runtime_opens_a_segment_with_the_new_value():
    from bistable_sim.sim.headless import run
    from bistable_sim.sim.records import events_array
    from bistable_sim.sim.runtime import Action, Simulation

    sim = Simulation({"sample_rate": 100.0}, actions=[Action(1_000_000_000, "zeta", 0.05),
                                                      Action(1_500_000_000, "belt_speed", 0.2)],
                     end_ns=2_000_000_000)
    rows, records = run(sim)
    columns, commands = events_array(records)
    segs = split_segments(states_from_records(rows), events_from_records(columns, commands), Params())
    assert [s.cause for s in segs] == ["start", "zeta", "belt_speed"]
    assert [(s.params.zeta, s.params.V) for s in segs] == [(0.01, 0.1), (0.05, 0.1), (0.05, 0.2)]
    assert [s.t_start_ns for s in segs] == [0, 1_000_000_000, 1_500_000_000]
    # the sample at the change's instant shows it (actions first, then the sample)
    assert rows["stamp_ns"][segs[1].state_slice.start] == 1_000_000_000
    assert [s.n_samples for s in segs] == [100, 50, 51]
