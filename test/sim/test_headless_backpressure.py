"""
Issue 15 item 1, offline: a headless recording waits for the recorder instead of dropping.

Before, ``analysis.synthetic.write_recording`` of 4 simulated hours at 200 Hz with 11
belt-speed commands left 1,011,247 of 2,880,001 states and 4 of the 11 COMMAND_APPLIED events
in the bag, silently (the recorder's queue bound). Here the queue bound is made tiny (1,000
messages, 64 KiB) so that the same loss would happen within minutes of simulated time; the
full 4 hours are ``bench/recording.py``.
"""

from __future__ import annotations

import threading

import numpy as np

from bistable_sim.analysis.session import analyze_bag
from bistable_sim.bag import cdr, reader, schemas
from bistable_sim.bag.recorder import BagRecorder
from bistable_sim.core.hybrid import EventKind
from bistable_sim.sim.headless import STATE_TOPIC, run_to_bag, write_output
from bistable_sim.sim.runtime import Action, Output, Simulation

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


def _states(first: int, count: int) -> np.ndarray:
    states = np.zeros(count, dtype=cdr.STATE_DTYPE)
    states["stamp_ns"] = (first + np.arange(count, dtype=np.int64)) * 5_000_000
    states["z"] = first + np.arange(count)
    return states


def test_a_block_waits_for_room_in_messages_while_the_writer_thread_is_busy(tmp_path):
    """
    Before: the producer waited for room in bytes only, then queued a block the message bound had no room for: dropped.

    Seen under load in ``test_tiny_queue_bound_loses_nothing`` (741 states dropped). Here the
    writer thread is held inside its first block, deterministically, with 800 of the
    recorder's 1,000 messages queued behind it, when the producer writes 500 more states; it is
    let go once the producer waits (the first wait on the recorder's room condition).
    """
    rec = BagRecorder(tmp_path / "held", max_queued=1000, max_queued_bytes=2**20)
    rec.add_topic(STATE_TOPIC, schemas.SLIDER_STATE)
    inside, release = threading.Event(), threading.Event()
    add_block = rec._writer.add_block

    def held_add_block(*args, **kwargs):
        if threading.current_thread() is rec._thread and not inside.is_set():
            inside.set()
            release.wait(120.0)
        return add_block(*args, **kwargs)

    class ReleasingCondition(threading.Condition):
        def wait(self, timeout=None):
            release.set()
            return super().wait(timeout)

    rec._writer.add_block = held_add_block
    rec._room = ReleasingCondition(rec._count_lock)
    try:
        write_output(rec, Output(states=_states(0, 100)))
        rec.wake()
        assert inside.wait(120.0)  # the thread holds the file, the 100 taken
        write_output(rec, Output(states=_states(100, 800)))
        assert rec.status()["messages_queued"] == 800
        write_output(rec, Output(states=_states(900, 500)))  # 800 + 500 > 1000: must wait, not drop
    finally:
        release.set()
    status = rec.close()
    assert status["messages_dropped"] == 0 and status["errors"] == 0
    np.testing.assert_array_equal(reader.read_states(tmp_path / "held")["z"], np.arange(1400))
