"""
Issue 15 item 1, offline: a headless recording waits for the recorder instead of dropping.

Before, ``analysis.synthetic.write_recording`` of 4 simulated hours at 200 Hz with 11
belt-speed commands left 1,011,247 of 2,880,001 states and 4 of the 11 COMMAND_APPLIED events
in the bag, silently (the recorder's queue bound). Here the queue bound is made tiny (1,000
messages, 64 KiB) so that the same loss would happen within minutes of simulated time; the
full 4 hours are ``bench/recording.py``.
"""

from __future__ import annotations

import numpy as np

from bistable_sim.analysis.session import analyze_bag
from bistable_sim.bag import reader
from bistable_sim.core.hybrid import EventKind
from bistable_sim.sim.headless import run_to_bag
from bistable_sim.sim.runtime import Action, Simulation

S = 1_000_000_000
SPEEDS = [0.33, 0.5, 0.1, 0.2, 0.33, 0.5, 0.1, 0.4, 0.33, 0.25, 0.1]


def test_tiny_queue_bound_loses_nothing(tmp_path):
    end = 12 * 60 * S
    step = end // (len(SPEEDS) + 1)
    actions = [Action(t_ns=(k + 1) * step, name="belt_speed", value=v) for k, v in enumerate(SPEEDS)]
    sim = Simulation({"sample_rate": 200.0, "belt_speed": 0.1}, actions=actions, end_ns=end)
    status = run_to_bag(sim, tmp_path / "tiny", recorder_options={"max_queued": 1000, "max_queued_bytes": 65536})
    assert status["messages_dropped"] == 0 and status["errors"] == 0
    states = reader.read_states(tmp_path / "tiny")
    assert states.size == 12 * 60 * 200 + 1
    assert np.all(np.diff(states["stamp_ns"]) == 5_000_000)
    events, _ = reader.read_events(tmp_path / "tiny")
    applied = events[events["kind"] == int(EventKind.COMMAND_APPLIED)]
    assert list(applied["value"]) == SPEEDS and list(applied["stamp_ns"]) == [a.t_ns for a in actions]
    assert status["messages_written"] == states.size + events.size
    analysis = analyze_bag(tmp_path / "tiny", with_model=False)
    assert [seg.segment.params.V for seg in analysis.segments] == [0.1, *SPEEDS]
    assert all(seg.steady.gaps.complete for seg in analysis.segments)
