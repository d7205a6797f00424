"""
The sim node as a subprocess over real DDS: rate, commands, bad input, clean stop, the bag, replay.

One node runs for the whole module (started by the ``scenario`` fixture); the tests drive it
in file order and the last one stops it with SIGINT and checks the bag against what the probe
received and against an offline replay with ``core.hybrid``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from bistable_sim.bag import schemas
from bistable_sim.bag.cdr import decode_states
from bistable_sim.bag.recover import recover_bag
from bistable_sim.core import hybrid
from bistable_sim.core.hybrid import EventKind
from bistable_sim.ros.parameters import model_params
from bistable_sim.ros.testing import spin_until

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "default.yaml"
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
SAMPLE_RATE = 100.0
_probe_ids = itertools.count()


def sim_node_command() -> list[str]:
    script = Path(sys.prefix) / "bin" / "sim_node"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "bistable_sim.ros.sim_node"]


def start_node(folder: Path, name: str, *params: str) -> subprocess.Popen:
    """Start sim_node with the default config, recording to ``folder/name``; output to ``folder/name.log``."""
    args = [*sim_node_command(), "--ros-args", "--params-file", str(CONFIG),
            "-p", f"bag_dir:={folder}", "-p", f"bag_name:={name}"]
    for param in params:
        args += ["-p", param]
    with (folder / f"{name}.log").open("w") as log:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=folder)


class Probe:
    """A test node in its own context that listens to the sim node and sends it commands."""

    def __init__(self, namespace: str = "") -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"probe_{next(_probe_ids)}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.states: list[tuple[int, SliderState]] = []
        self.events: list[StickSlipEvent] = []
        self.diagnostics: list[DiagnosticArray] = []
        prefix = f"{namespace}/" if namespace else "/"
        self.node.create_subscription(SliderState, f"{prefix}state",
                                      lambda m: self.states.append((time.monotonic_ns(), m)), RELIABLE)
        self.node.create_subscription(StickSlipEvent, f"{prefix}events", self.events.append, RELIABLE)
        self.node.create_subscription(DiagnosticArray, f"{prefix}diagnostics", self.diagnostics.append, RELIABLE)
        self.sent: list[tuple[str, float]] = []
        self.commands = {name: self.node.create_publisher(Float64, f"{prefix}cmd/{name}", RELIABLE)
                         for name in ("belt_speed", "normal_load")}

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        spin_until(self.executor, predicate, timeout, what, period=0.05)

    def send(self, name: str, value: float) -> None:
        publisher = self.commands[name]
        self.spin_until(lambda: publisher.get_subscription_count() > 0, 30.0, f"a subscriber of cmd/{name}")
        publisher.publish(Float64(data=value))
        self.sent.append((publisher.topic_name, value))

    def diagnostic(self, key: str) -> str | None:
        if not self.diagnostics:
            return None
        values = {kv.key: kv.value for kv in self.diagnostics[-1].status[0].values}
        return values.get(key)

    def close(self) -> None:
        """
        Destroy the probe once DDS has seen the sim node's writers go (call after the node exited).

        Fast DDS handles a remote participant's departure on its own threads; destroying this
        participant while that runs crashed the test process in destroy_node (twice in loaded
        full-suite runs). Waiting for no matched publisher takes that off the teardown; a node
        killed outright is only dropped at its lease's end, hence the long bound, and a probe
        that still sees publishers then is destroyed all the same.
        """
        subscriptions = list(self.node.subscriptions)
        with contextlib.suppress(TimeoutError):
            self.spin_until(lambda: all(s.get_publisher_count() == 0 for s in subscriptions), 30.0,
                            "the sim node's writers to go")
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def stamp_ns(msg: SliderState | StickSlipEvent) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def read_bag(folder: Path) -> dict:
    """Read a bag with rosbags: metadata counts, message counts, states (decoded), events, commands."""
    store = schemas.typestore()
    out: dict = {"counts": {}, "metadata_counts": {}, "events": [], "commands": [], "diagnostics": []}
    raw_states = []
    with Reader(folder) as reader:
        out["metadata_counts"] = {c.topic: c.msgcount for c in reader.connections if c.msgcount}
        for connection, _log_time, raw in reader.messages():
            out["counts"][connection.topic] = out["counts"].get(connection.topic, 0) + 1
            if connection.msgtype == schemas.SLIDER_STATE:
                raw_states.append(raw)
            elif connection.msgtype == schemas.STICK_SLIP_EVENT:
                out["events"].append(store.deserialize_cdr(raw, connection.msgtype))
            elif connection.msgtype == schemas.FLOAT64:
                out["commands"].append((connection.topic, store.deserialize_cdr(raw, connection.msgtype).data))
            elif connection.msgtype == schemas.DIAGNOSTIC_ARRAY:
                out["diagnostics"].append(store.deserialize_cdr(raw, connection.msgtype))
    metadata = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out["custom_data"] = metadata["custom_data"]
    states = decode_states(raw_states)
    out["states"] = states[np.argsort(states["stamp_ns"], kind="stable")]
    out["events"].sort(key=lambda e: (e.header.stamp.sec, e.header.stamp.nanosec))
    return out


def wait_exit(probe: Probe, proc: subprocess.Popen, timeout: float) -> int:
    probe.spin_until(lambda: proc.poll() is not None, timeout, "the sim node to exit")
    return proc.returncode


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim_node")
    proc = start_node(folder, "run", f"sample_rate:={SAMPLE_RATE}", "real_time_factor:=1.0")
    probe = Probe()
    try:
        probe.spin_until(lambda: len(probe.states) > 0, 30.0, "the first state")
        yield {"proc": proc, "probe": probe, "bag": folder / "run", "log": folder / "run.log"}
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        probe.close()


def test_help_prints_usage_without_ros():
    done = subprocess.run([*sim_node_command(), "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "real_time_factor" in done.stdout and "sample_rate" in done.stdout


def test_state_arrives_at_the_configured_rate_on_an_exact_grid(scenario):
    probe = scenario["probe"]
    start = len(probe.states)
    probe.spin_until(lambda: len(probe.states) >= start + 2 * SAMPLE_RATE, 30.0, "2 s of states")
    window = probe.states[start:]
    stamps = np.array([stamp_ns(m) for _, m in window])
    period = round(1e9 / SAMPLE_RATE)
    assert np.all(np.diff(stamps) == period), "state stamps must lie on the 1/sample_rate grid, none missing"
    taus = np.array([m.tau for _, m in window])
    np.testing.assert_allclose(taus, 10.0 * stamps * 1e-9, rtol=0, atol=1e-9)
    # How closely simulated time follows the wall clock is a figure of bench/node.py, not a test:
    # it depends on the machine's load. The pacing arithmetic is tested in test/ros/test_pacing.py.
    first = window[0][1]
    assert first.header.frame_id == "belt"
    assert math.isclose(first.x, 0.05 * first.z) and math.isclose(first.x_dot, 0.05 * 10.0 * first.z_dot)
    assert first.stick == (first.phase == SliderState.PHASE_STICK)


def test_belt_speed_command_is_applied_as_an_event_and_seen_in_state(scenario):
    probe = scenario["probe"]
    probe.send("belt_speed", 0.33)
    probe.spin_until(lambda: any(e.kind == EventKind.COMMAND_APPLIED and e.command == "belt_speed"
                                 for e in probe.events), 30.0, "the COMMAND_APPLIED event")
    event = next(e for e in probe.events if e.kind == EventKind.COMMAND_APPLIED)
    assert event.value == 0.33 and event.belt_speed == 0.33
    probe.spin_until(lambda: probe.states[-1][1].belt_speed == 0.33, 30.0, "a state with V = 0.33")
    # a sample at the command's instant shows it (the run applies actions first, then samples)
    before = [m for _, m in probe.states if stamp_ns(m) < stamp_ns(event)]
    after = [m for _, m in probe.states if stamp_ns(m) >= stamp_ns(event)]
    assert all(m.belt_speed == 0.1 for m in before) and all(m.belt_speed == 0.33 for m in after)


BAD_VALUES = [math.nan, math.inf, -1.0, 1e9]


def test_bad_commands_are_rejected_counted_and_change_nothing(scenario):
    probe = scenario["probe"]
    applied = sum(e.kind == EventKind.COMMAND_APPLIED for e in probe.events)
    before = probe.states[-1][1]
    for name in ("belt_speed", "normal_load"):
        for value in BAD_VALUES:
            probe.send(name, value)
    probe.spin_until(lambda: probe.diagnostic("rejected_commands") == "8", 30.0, "8 rejected commands")
    probe.spin_until(lambda: sum(e.kind == EventKind.COMMAND_REJECTED for e in probe.events) == 8, 30.0,
                     "8 COMMAND_REJECTED events")
    rejected = [e for e in probe.events if e.kind == EventKind.COMMAND_REJECTED]
    # (the two command topics are separate subscriptions: their relative order is not kept)
    assert sorted((e.command.split(":")[0], repr(e.value)) for e in rejected) == sorted(
        (name, repr(value)) for name in ("belt_speed", "normal_load") for value in BAD_VALUES)
    assert "belt_speed: V must be finite and in [0, 50], got nan" in [e.command for e in rejected]
    seen = len(probe.states)
    probe.spin_until(lambda: len(probe.states) > seen + 50, 30.0, "states after the bad commands")
    assert sum(e.kind == EventKind.COMMAND_APPLIED for e in probe.events) == applied
    last = probe.states[-1][1]
    assert (last.belt_speed, last.normal_load) == (before.belt_speed, before.normal_load)
    log = scenario["log"].read_text()
    assert "V must be finite and in [0, 50], got nan" in log
    assert "n must be finite and in [0, 1000], got 1000000000.0" in log


def test_bad_parameters_are_rejected_with_the_range_and_counted(scenario):
    probe = scenario["probe"]
    client = AsyncParameterClient(probe.node, "bistable_sim")
    assert client.wait_for_services(timeout_sec=10.0)
    bad = [
        Parameter("zeta", value=math.nan),
        Parameter("omega", value=math.inf),
        Parameter("h", value=-1.0),
        Parameter("sample_rate", value=1e9),
        Parameter("alpha", value="three"),
        Parameter("real_time_factor", value=2),
        Parameter("mu_k", value=0.9),
        Parameter("bag_dir", value="/elsewhere"),
    ]
    future = client.set_parameters(bad)
    probe.spin_until(future.done, 30.0, "the set_parameters response")
    results = future.result().results
    assert [r.successful for r in results] == [False] * len(bad)
    reasons = [r.reason for r in results]
    assert "zeta" in reasons[0] and "nan" in reasons[0]
    assert "mu_k must be in [0, mu_s]" in reasons[6]
    probe.spin_until(lambda: probe.diagnostic("rejected_parameters") == str(len(bad)), 30.0,
                     "the rejections in diagnostics")
    log = scenario["log"].read_text()
    assert "zeta must be finite and in [0, 10], got nan" in log
    assert "sample_rate must be finite and in (0, 10000], got 1000000000.0" in log
    assert "alpha must be a floating-point number in (1, 100], got str 'three'" in log
    got = client.get_parameters(["zeta", "omega", "h", "sample_rate", "alpha", "mu_k"])
    probe.spin_until(got.done, 30.0, "the get_parameters response")
    assert [v.double_value for v in got.result().values] == [0.01, 10.0, 0.05, SAMPLE_RATE, 3.0, 0.3]
    seen = len(probe.states)
    probe.spin_until(lambda: len(probe.states) > seen + 50, 30.0, "states after the bad parameters")


def test_zero_normal_load_is_accepted_and_detachment_reported(scenario):
    probe = scenario["probe"]
    probe.send("normal_load", 0.0)
    probe.spin_until(lambda: any(e.kind == EventKind.DETACHMENT for e in probe.events), 30.0, "a DETACHMENT event")
    detach = next(e for e in probe.events if e.kind == EventKind.DETACHMENT)
    assert detach.normal_load == 0.0 and detach.phase_after == SliderState.PHASE_DETACHED
    probe.spin_until(lambda: probe.states[-1][1].phase == SliderState.PHASE_DETACHED, 30.0, "a detached state")
    assert probe.states[-1][1].friction_force == 0.0 and probe.states[-1][1].friction_coefficient == 0.0
    probe.send("normal_load", 1.0)
    probe.spin_until(lambda: probe.states[-1][1].normal_load == 1.0, 30.0, "a state with n = 1")
    probe.spin_until(lambda: any(e.kind == EventKind.CONTACT_REGAINED for e in probe.events), 30.0,
                     "the CONTACT_REGAINED event")


def test_reset_starts_segment_1_from_the_initial_state(scenario):
    probe = scenario["probe"]
    client = probe.node.create_client(Trigger, "/reset")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    probe.spin_until(future.done, 30.0, "the reset response")
    assert future.result().success
    probe.spin_until(lambda: probe.states[-1][1].segment == 1, 30.0, "a state of segment 1")
    first = next(m for _, m in probe.states if m.segment == 1)
    assert (first.z, first.z_dot, first.belt_speed, first.normal_load) == (3.2, 0.0, 0.1, 1.0)
    # state and events are separate topics: DDS does not order deliveries across them
    probe.spin_until(lambda: any(e.kind == EventKind.RESET for e in probe.events), 30.0, "the RESET event")
    reset = next(e for e in probe.events if e.kind == EventKind.RESET)
    assert reset.segment == 1 and stamp_ns(reset) == stamp_ns(first) and reset.tau == first.tau
    probe.send("belt_speed", 0.5)
    probe.spin_until(lambda: probe.states[-1][1].belt_speed == 0.5, 30.0, "V = 0.5 in segment 1")
    start = len(probe.states)
    probe.spin_until(lambda: len(probe.states) >= start + 100, 30.0, "1 s more of segment 1")


def replay(states: np.ndarray, events: list, params) -> tuple[np.ndarray, list]:
    """Re-run one segment offline: its first sample is the initial state, commands at their event's tau."""
    state = hybrid.initial_state(float(states["z"][0]), float(states["z_dot"][0]), params,
                                 tau0=float(states["tau"][0]))
    rows = [(state.tau, state.z, state.z_dot, float(state.phase))]
    found = []
    taus = states["tau"]
    done = 1
    commands = [e for e in events if e.kind == EventKind.COMMAND_APPLIED]
    for command in [*commands, None]:
        end = taus[-1] if command is None else command.tau
        # a sample at a command's instant shows the command: it is taken after it
        upto = int(np.searchsorted(taus, end, side="right" if command is None else "left"))
        result = hybrid.advance(state, end - state.tau, params, sample_taus=taus[done:upto])
        assert result.status == hybrid.STATUS_OK, result.message
        rows.extend(map(tuple, result.samples))
        found.extend(result.events)
        done = upto
        state = result.state
        if command is not None:
            field = {"belt_speed": "V", "normal_load": "n"}[command.command]
            params = params.replace(**{field: command.value})
            state, reclassified = hybrid.reclassify(state, params)
            found.extend(reclassified)
            if done < len(taus) and taus[done] == command.tau:
                rows.append((state.tau, state.z, state.z_dot, float(state.phase)))
                done += 1
    return np.array(rows), found


def test_sigint_closes_the_bag_with_all_messages_and_replay_agrees(scenario):
    probe, proc = scenario["probe"], scenario["proc"]
    proc.send_signal(signal.SIGINT)
    assert wait_exit(probe, proc, 20.0) == 0
    bag = read_bag(scenario["bag"])
    assert bag["counts"] == bag["metadata_counts"], "metadata.yaml must hold the true counts"
    states = bag["states"]
    first = stamp_ns(probe.states[0][1])
    # Publishers wait for acknowledgement before the node exits: every recorded state from the
    # probe's first one on reaches the probe.
    expected = int(np.count_nonzero(states["stamp_ns"] >= first))
    probe.spin_until(lambda: len(probe.states) >= expected, 30.0, f"{expected} states at the probe")
    assert len(probe.states) == expected
    received = np.array([stamp_ns(m) for _, m in probe.states])
    np.testing.assert_array_equal(received, states["stamp_ns"][-expected:])
    np.testing.assert_array_equal([m.z for _, m in probe.states], states["z"][-expected:])
    # the events the probe got are the bag's last ones (its event subscription may match before or
    # after its state subscription: no cut at the first state's stamp)
    assert [e.tau for e in probe.events] == [e.tau for e in bag["events"]][-len(probe.events):]
    # Every command received, the rejected ones too (nan compares by its text; commands received
    # between the same two ticks share a log time, so their order in the bag is not kept).
    assert sorted((t, repr(v)) for t, v in bag["commands"]) == sorted((t, repr(v)) for t, v in probe.sent)
    assert bag["counts"]["/diagnostics"] >= 1
    custom = bag["custom_data"]
    assert custom["bistable_sim.version"]
    recorded = json.loads(custom["bistable_sim.params"])
    assert recorded["sample_rate"] == SAMPLE_RATE and recorded["belt_speed"] == 0.1

    assert set(states["segment"].tolist()) == {m.segment for _, m in probe.states} | {0}
    detached = False
    for segment in sorted(set(states["segment"].tolist())):
        seg_states = states[states["segment"] == segment]
        seg_events = [e for e in bag["events"] if e.segment == segment]
        rows, events = replay(seg_states, seg_events, model_params(recorded))
        assert rows.shape[0] == seg_states.shape[0]
        np.testing.assert_allclose(rows[:, 0], seg_states["tau"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rows[:, 1], seg_states["z"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rows[:, 2], seg_states["z_dot"], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(rows[:, 3].astype(int), seg_states["phase"])
        # The replay ends at the segment's last sample; the node's run went on to its stop (events
        # after that sample are in the bag: the stop is not on the sample grid).
        phase_events = [e for e in seg_events if e.kind not in (
            EventKind.COMMAND_APPLIED, EventKind.STATUS, EventKind.RESET, EventKind.COMMAND_REJECTED,
            EventKind.PARAMETERS_CHANGED) and e.tau <= seg_states["tau"][-1]]
        assert [e.kind for e in events] == [e.kind for e in phase_events]
        np.testing.assert_allclose([e.tau for e in events], [e.tau for e in phase_events], rtol=0, atol=1e-9)
        detached = detached or any(e.kind == EventKind.DETACHMENT for e in events)
    assert detached == (("/cmd/normal_load", 0.0) in probe.sent)


def test_sigterm_finishes_and_writes_metadata(tmp_path):
    proc = start_node(tmp_path, "term", "real_time_factor:=2.0")
    probe = Probe()
    try:
        probe.spin_until(lambda: len(probe.states) >= 100, 30.0, "100 states")
        proc.send_signal(signal.SIGTERM)
        assert wait_exit(probe, proc, 20.0) == 0
        bag = read_bag(tmp_path / "term")
        assert (tmp_path / "term" / "metadata.yaml").exists()
        log = (tmp_path / "term.log").read_text()
        assert bag["counts"] == bag["metadata_counts"], log
        first = stamp_ns(probe.states[0][1])
        expected = int(np.count_nonzero(bag["states"]["stamp_ns"] >= first))
        probe.spin_until(lambda: len(probe.states) >= expected, 30.0, f"{expected} states at the probe\n{log}")
        assert len(probe.states) == expected, log
        assert "bag closed" in log
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        probe.close()


def sigkill_after(folder: Path, name: str, states: int, *params: str) -> Probe:
    """Start the node recording to ``folder/name``, SIGKILL it once a probe received ``states`` states; return the (closed) probe."""
    proc = start_node(folder, name, *params)
    probe = Probe()
    try:
        probe.spin_until(lambda: len(probe.states) >= states, 60.0, f"{states} states")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        probe.close()
    return probe


def test_sigkill_faster_than_real_time_loses_nothing_that_was_published(tmp_path):
    # Faster than real time each tick's output is held until the recorder's thread has put it
    # into the file: whatever a subscriber received is in the recovered bag, byte for byte.
    probe = sigkill_after(tmp_path, "killfast", 3000, "real_time_factor:=10.0", "sample_rate:=200.0")
    last_received = stamp_ns(probe.states[-1][1])
    result = recover_bag(tmp_path / "killfast")
    bag = read_bag(result.dst)
    stamps = bag["states"]["stamp_ns"]
    assert np.all(np.diff(stamps) == 5_000_000), "the recovered states are the complete run up to the cut"
    assert stamps[-1] >= last_received, f"published up to {last_received}, the file has up to {stamps[-1]}"
    recorded = dict(zip(stamps.tolist(), bag["states"]["z"].tolist(), strict=True))
    received = [(stamp_ns(m), m.z) for _, m in probe.states]
    assert all(recorded[t] == z for t, z in received)


def test_sigkill_loses_at_most_the_last_tenth_of_a_second_and_recovers(tmp_path):
    probe = sigkill_after(tmp_path, "kill", 500, "real_time_factor:=1.0", "sample_rate:=500.0")
    last_received = stamp_ns(probe.states[-1][1])
    assert not (tmp_path / "kill" / "metadata.yaml").exists()
    result = recover_bag(tmp_path / "kill")
    bag = read_bag(result.dst)
    assert bag["counts"] == bag["metadata_counts"] and bag["counts"]["/state"] == result.topics["/state"]
    stamps = bag["states"]["stamp_ns"]
    assert np.all(np.diff(stamps) == 2_000_000), "the recovered states are the complete run up to the cut"
    lost_s = (last_received - stamps[-1]) * 1e-9
    assert lost_s <= 0.1, f"{lost_s:.3f} s of states lost"
    received = {stamp_ns(m): m.z for _, m in probe.states if stamp_ns(m) <= stamps[-1]}
    recorded = dict(zip(stamps.tolist(), bag["states"]["z"].tolist(), strict=True))
    assert all(recorded[t] == z for t, z in received.items())
    assert json.loads(bag["custom_data"]["bistable_sim.params"])["sample_rate"] == 500.0
