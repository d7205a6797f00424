"""Issue 15 item 1, recorder side: bounded queue with backpressure, true counters, bounded loss on SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from bistable_sim.bag import cdr, reader, schemas
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recorder import _BATCH as BATCH
from bistable_sim.bag.recorder import BagRecorder
from bistable_sim.bag.recover import recover_bag

REPO = Path(__file__).resolve().parents[2]
STEP_NS = 5_000_000  # 200 Hz


def payloads(n: int) -> list[bytes]:
    states = np.zeros(n, dtype=cdr.STATE_DTYPE)
    states["stamp_ns"] = np.arange(n, dtype=np.int64) * STEP_NS
    states["z"] = np.arange(n)
    return cdr.encode_states(states)


def test_backpressure_keeps_the_queue_bounded_and_drops_nothing(tmp_path):
    data = payloads(60_000)
    size = len(data[0])
    bound = 200 * size
    seen = []
    with BagRecorder(tmp_path / "bp", max_queued_bytes=bound, max_unflushed_ns=50 * STEP_NS) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        for i, payload in enumerate(data):
            if not rec.has_room():
                assert rec.wait_for_room(60.0)
            status = rec.status()
            seen.append(status["bytes_queued"])
            rec.write("/state", payload, i * STEP_NS)
    final = rec.status()
    assert final["messages_dropped"] == 0 and final["errors"] == 0
    assert final["messages_written"] == final["messages_flushed"] == len(data)
    assert max(seen) < bound + size
    np.testing.assert_array_equal(reader.read_states(tmp_path / "bp")["z"], np.arange(len(data)))


def test_counters_are_true_while_the_writer_is_busy(tmp_path):
    """Before: messages_written was updated only when the queue ran empty (644 of millions)."""
    data = payloads(10_000)
    rec = BagRecorder(tmp_path / "busy")
    rec.add_topic("/state", schemas.SLIDER_STATE)
    # Hold the writer inside its fourth batch: no sampling thread, so no dependence on scheduling.
    inside, release = threading.Event(), threading.Event()
    add_message = rec._writer.add_message
    calls = 0

    def held_add_message(*args, **kwargs):
        nonlocal calls
        calls += 1
        if calls == 3 * BATCH + 1:
            inside.set()
            release.wait(120.0)
        return add_message(*args, **kwargs)

    rec._writer.add_message = held_add_message
    try:
        for i, payload in enumerate(data):
            rec.write("/state", payload, i * STEP_NS)
        assert inside.wait(120.0)
        status = rec.status()
        # three whole batches are counted while the fourth is being written and more are queued
        assert status["messages_written"] == 3 * BATCH
        assert status["messages_queued"] == len(data) - 3 * BATCH - 1
    finally:
        release.set()
    assert rec.wait_for_room(120.0)
    status = rec.close()
    assert status["messages_written"] == len(data) and status["messages_dropped"] == 0
    np.testing.assert_array_equal(reader.read_states(tmp_path / "busy")["z"], np.arange(len(data)))


KILLED_FAST = """
import os, signal, sys
import numpy as np
from bistable_sim.bag import cdr, schemas
from bistable_sim.bag.recorder import _BATCH as BATCH
from bistable_sim.bag.recorder import BagRecorder
step = 5_000_000
n = 40_000
states = np.zeros(n, dtype=cdr.STATE_DTYPE)
states["z"] = np.arange(n)
payloads = cdr.encode_states(states)
rec = BagRecorder(sys.argv[1], max_unflushed_ns=100_000_000, flush_interval_s=10.0)
rec.add_topic("/state", schemas.SLIDER_STATE)
kill_at = int(sys.argv[2])
for i, payload in enumerate(payloads):
    if not rec.has_room():
        rec.wait_for_room(60.0)
    rec.write("/state", payload, i * step)
    if i == kill_at:
        os.kill(os.getpid(), signal.SIGKILL)
"""


def test_sigkill_as_fast_as_possible_loses_at_most_the_time_bound(tmp_path):
    for kill_at in (5_000, 23_457):
        folder = tmp_path / f"killed_{kill_at}"
        done = subprocess.run([sys.executable, "-c", KILLED_FAST, str(folder), str(kill_at)], cwd=REPO,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == -signal.SIGKILL, done.stderr
        assert not (folder / "metadata.yaml").exists()
        with pytest.raises(BagError, match="recover_bag"):
            reader.open_bag(folder)
        result = recover_bag(folder, tmp_path / f"rec_{kill_at}")
        z = reader.read_states(result.dst)["z"]
        np.testing.assert_array_equal(z, np.arange(z.size))
        # The messages not in the file (z.size .. kill_at) span at most the bound, 0.1 s of log
        # time: the recorder's bound runs from the oldest message not yet in the file to the
        # newest queued (before: measured from the last message in the file, one step more,
        # which a producer throttled at the bound reached under load: 0.105 s).
        lost_s = (kill_at - z.size) * STEP_NS * 1e-9
        assert z.size <= kill_at + 1 and lost_s <= 0.1, (z.size, lost_s)
    assert os.path.isdir(tmp_path)
