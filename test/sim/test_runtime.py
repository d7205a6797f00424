"""The simulation run without ROS: exact action times, chunking independence, live commands, rejections, resets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.core import hybrid
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase
from bistable_sim.sim.headless import run
from bistable_sim.sim.records import encode_state_rows
from bistable_sim.sim.runtime import BLOCK_NS, Action, Output, Simulation

S = 1_000_000_000
ACTIONS = [Action(5 * S, "belt_speed", 0.33), Action(8 * S + 1234, "zeta", 0.02),
           Action(10 * S, "reset"), Action(12 * S + 2_500_000, "normal_load", 1.5)]


def collect(sim: Simulation, targets) -> tuple[np.ndarray, list]:
    rows, events = [], []
    for t in targets:
        out = sim.advance_to(t)
        # the payloads the run hands out with the rows (built once per stretch) are the rows' own
        assert out.payloads == (b"".join(encode_state_rows(out.states)) if len(out.states) else None)
        assert out.size * len(out.states) == (len(out.payloads) if len(out.states) else 0)
        rows.append(out.states)
        events.extend(out.events)
    return np.concatenate(rows), events


@pytest.mark.parametrize("step", [S, 37_123_457, 3 * BLOCK_NS + 1, 250_000])
def test_the_records_do_not_depend_on_how_far_each_call_goes(step):
    reference = run(Simulation({"sample_rate": 200.0}, actions=ACTIONS, end_ns=15 * S))
    rows, events = collect(Simulation({"sample_rate": 200.0}, actions=ACTIONS, end_ns=15 * S),
                           range(step, 15 * S + step, step))
    # compared as the CDR payloads published and recorded (the rows' padding bytes are not data)
    assert encode_state_rows(rows) == encode_state_rows(reference[0])
    assert events == reference[1]


def same_run(make, targets) -> None:
    """Assert that the compiled stretches and the block-by-block path give the same bytes."""
    from bistable_sim.sim.records import encode_events

    compiled = collect(make(False), targets)
    reference = collect(make(True), targets)
    assert encode_state_rows(compiled[0]) == encode_state_rows(reference[0])
    assert encode_events(compiled[1]) == encode_events(reference[1]) and compiled[1] == reference[1]


@pytest.mark.parametrize("sample_rate", [200.0, 333.3, 1000.0, 7.0])
@pytest.mark.parametrize("step", [S, 37_123_457, 120 * S])
def test_compiled_stretches_equal_the_block_by_block_path(sample_rate, step):
    actions = [*ACTIONS, Action(13 * S, "sample_rate", 50.0), Action(14 * S + 3, "omega", 1.5),
               Action(15 * S, "normal_load", 6.0), Action(19 * S, "normal_load", 1.0)]
    same_run(lambda reference: Simulation({"sample_rate": sample_rate}, actions=actions, end_ns=25 * S,
                                          reference=reference), range(step, 25 * S + step, step))


def test_compiled_stretches_equal_the_block_by_block_path_with_live_commands():
    def make(reference):
        sim = Simulation({"sample_rate": 200.0}, actions=ACTIONS, end_ns=15 * S, reference=reference)
        original = sim.advance_to

        def advance_to(t):  # a command arrives before some calls, as topic commands do
            if t % (3 * S) == 0:
                sim.command("belt_speed", 0.1 + t / S / 100)
            if t == 7 * S:
                sim.reset()
            return original(t)

        sim.advance_to = advance_to
        return sim

    same_run(make, range(500_000_000, 15 * S + 1, 500_000_000))


@pytest.mark.parametrize("step", [57_512_345_678, 4_321_000_001, 50 * BLOCK_NS])
def test_long_calls_with_lookahead_commands_resets_and_grid_changes_equal_the_block_by_block_path(step):
    # Calls as the node makes them at high real-time factors (tens of simulated seconds, ending
    # inside a block): the rows handed out join the lookahead kept from the call before, built
    # in place, with live commands, resets and sample-rate changes between calls.
    actions = [*ACTIONS, Action(13 * S, "sample_rate", 50.0), Action(30 * S + 7, "sample_rate", 333.3),
               Action(41 * S, "reset"), Action(60 * S + 1, "omega", 1.5)]

    def make(reference):
        sim = Simulation({"sample_rate": 200.0}, actions=actions, end_ns=240 * S, reference=reference)
        original, calls = sim.advance_to, iter(range(1000))

        def advance_to(t):
            call = next(calls)
            if call % 2 == 1:
                sim.command("belt_speed", 0.1 + call / 100)
            if call % 3 == 2:
                sim.reset()
            if call == 3:
                sim.command("sample_rate", 500.0, source="parameter")
            return original(t)

        sim.advance_to = advance_to
        return sim

    same_run(make, range(step, 240 * S + step, step))
    sim, count = make(False), 0
    for t in range(step, 240 * S + step, step):
        rows = sim.advance_to(t).states
        padding = rows.view(np.uint8).reshape(len(rows), -1)[:, [*range(12, 16), *range(98, 104)]]
        assert not padding.any()  # the rows' padding bytes are zero, as np.zeros leaves them
        count += len(rows)
    assert count > 40_000


def test_compiled_stretches_leave_an_unclean_block_to_the_block_by_block_path(monkeypatch):
    # One event per kernel call at most: most blocks with an event stop at the bound, a STATUS
    # event each; the compiled stretch hands each such block over and both paths agree.
    import functools

    monkeypatch.setattr(hybrid, "DEFAULT_MAX_EVENTS", 1)
    monkeypatch.setattr(hybrid, "advance", functools.partial(hybrid.advance, max_events=1))
    make = lambda reference: Simulation({"sample_rate": 200.0}, end_ns=20 * S, reference=reference)  # noqa: E731
    same_run(make, range(S, 20 * S + 1, S))
    _, events = run(make(False))
    assert any(e.kind == EventKind.STATUS for e in events)


def test_the_grid_is_exact_and_every_action_takes_effect_at_its_time():
    rows, events = run(Simulation({"sample_rate": 200.0}, actions=ACTIONS, end_ns=15 * S))
    stamps = rows["stamp_ns"]
    # one sample per 5 ms, none missing or repeated: at the reset's instant the sample is segment 1's first
    assert stamps[0] == 0 and stamps[-1] == 15 * S and len(rows) == 15 * 200 + 1
    assert np.all(np.diff(stamps) == 5_000_000)
    made = [(e.kind, e.stamp_ns, e.command, e.value) for e in events if e.kind >= EventKind.COMMAND_APPLIED]
    assert made == [(EventKind.COMMAND_APPLIED, 5 * S, "belt_speed", 0.33),
                    (EventKind.PARAMETERS_CHANGED, 8 * S + 1234, "zeta", 0.02),
                    (EventKind.RESET, 10 * S, "", 0.0),
                    (EventKind.COMMAND_APPLIED, 12 * S + 2_500_000, "normal_load", 1.5)]
    at = {e.kind: e for e in reversed(events) if e.kind >= EventKind.COMMAND_APPLIED}  # the first of each kind
    assert at[EventKind.COMMAND_APPLIED].tau == pytest.approx(50.0, abs=1e-12)
    # the sample at the command's instant shows the new belt speed; the one before the old
    i = int(np.searchsorted(stamps, 5 * S))
    assert (rows["belt_speed"][i - 1], rows["belt_speed"][i]) == (0.1, 0.33)
    # the reset: back to z0 at the initial belt speed, in segment 1, tau running on
    reset = at[EventKind.RESET]
    first = rows[(rows["segment"] == 1)][0]
    assert (first["stamp_ns"], first["z"], first["z_dot"], first["belt_speed"]) == (10 * S, 3.2, 0.0, 0.1)
    assert first["tau"] == reset.tau and reset.segment == 1
    # zeta is a run parameter: it outlives the reset
    assert np.all(rows["friction_coefficient"][rows["phase"] == Phase.STICK] == 0.6)


def test_the_located_events_are_the_integrators_own():
    sim = Simulation({"sample_rate": 50.0}, end_ns=20 * S)
    _, events = run(sim)
    state = hybrid.initial_state(3.2, 0.0, sim.params)
    direct = hybrid.advance(state, 200.0, sim.params)
    assert [e.kind for e in events] == [int(e.kind) for e in direct.events]
    np.testing.assert_allclose([e.tau for e in events], [e.tau for e in direct.events], rtol=0, atol=1e-9)


def test_a_live_command_takes_effect_at_the_frontier_and_a_bad_one_is_an_event():
    sim = Simulation({"sample_rate": 100.0})
    sim.advance_to(1_234_567_890)
    frontier = sim.frontier_ns
    assert frontier % BLOCK_NS == 0 and frontier >= sim.t_ns
    assert sim.command("belt_speed", 0.5) is None
    reason = sim.command("normal_load", math.nan)
    assert reason == "n must be finite and in [0, 1000], got nan"
    assert sim.command("belt_speed", -math.inf) == "V must be finite and in [0, 50], got -inf"
    out = sim.advance_to(2 * S)
    kinds = [(e.kind, e.stamp_ns) for e in out.events if e.kind >= EventKind.COMMAND_APPLIED]
    assert kinds == [(EventKind.COMMAND_REJECTED, frontier), (EventKind.COMMAND_REJECTED, frontier),
                     (EventKind.COMMAND_APPLIED, frontier)]
    rejected = [e for e in out.events if e.kind == EventKind.COMMAND_REJECTED]
    assert rejected[0].command == "normal_load: n must be finite and in [0, 1000], got nan"
    assert math.isnan(rejected[0].value) and rejected[1].value == -math.inf
    after = out.states[out.states["stamp_ns"] >= frontier]
    assert np.all(after["belt_speed"] == 0.5) and np.all(after["normal_load"] == 1.0)
    assert np.all(np.diff(out.states["stamp_ns"]) == 10_000_000), "the sample at the frontier is taken once"


def test_a_live_reset_gives_one_sample_at_its_instant():
    sim = Simulation({"sample_rate": 100.0})
    first = sim.advance_to(BLOCK_NS + 1)
    sim.reset()
    out = sim.advance_to(3 * BLOCK_NS)
    rows = np.concatenate([first.states, out.states])
    assert np.all(np.diff(rows["stamp_ns"]) == 10_000_000)
    at = rows[rows["stamp_ns"] == 2 * BLOCK_NS][0]
    assert (at["segment"], at["z"], at["z_dot"]) == (1, 3.2, 0.0)


def test_flush_hands_out_the_lookahead_and_then_commands_apply_at_once():
    sim = Simulation({"sample_rate": 200.0})
    sim.advance_to(BLOCK_NS + 15_000_001)
    out = sim.flush()
    assert sim.t_ns == sim.frontier_ns == 2 * BLOCK_NS and out.states["stamp_ns"][-1] == 2 * BLOCK_NS
    assert out.states["stamp_ns"][0] == BLOCK_NS + 20_000_000
    sim.reset()
    out = sim.flush()
    assert [e.kind for e in out.events] == [EventKind.RESET]
    assert out.states["segment"].tolist() == [1] and out.states["stamp_ns"].tolist() == [2 * BLOCK_NS]


def test_bad_values_are_refused_where_they_enter():
    with pytest.raises(ValueError, match="sample_rate must be finite and in"):
        Simulation({"sample_rate": 0.0})
    sim = Simulation()
    assert "unknown command 'gravity'" in sim.command("gravity", 1.0)
    assert sim.command("mu_k", 0.9) == "mu_k must be in [0, mu_s] = [0, 0.6], got 0.9"


def test_extend_keeps_the_payloads_of_the_rows():
    sim = Simulation({"sample_rate": 500.0})
    first, second = sim.advance_to(BLOCK_NS + 10_000_000), sim.advance_to(3 * BLOCK_NS)
    first.extend(second)
    assert first.payloads == b"".join(encode_state_rows(first.states)) and len(first.states) == 76
    bare = Output(states=second.states.copy())  # rows without payloads: the joined output has none
    bare.extend(sim.advance_to(4 * BLOCK_NS))
    assert bare.payloads is None and len(bare.states) == 45 + 25
