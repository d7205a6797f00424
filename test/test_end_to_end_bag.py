"""
End to end: the real sim node records a session, ``analyze_bag`` tells what the mechanism did.

The node runs as a subprocess (its console script) over DDS on loopback, faster than real
time; a listener in this process follows its states and events and sends the belt-speed
commands. The bag is then analysed and set against ``core.orbits.find_attractor`` started
from each segment's initial state. A second test resets the node (``send_command reset``),
kills it with SIGKILL, recovers the bag with ``recover_bag`` and analyses the recovered bag.
"""

from __future__ import annotations

import json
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
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from bistable_sim.analysis.session import analyze_bag
from bistable_sim.analysis.steady import EQUILIBRIUM, NOT_CONVERGED, STICK_SLIP
from bistable_sim.bag.reader import read_states
from bistable_sim.bag.recover import recover_bag
from bistable_sim.cli.analyze_bag import main as analyze_main
from bistable_sim.core.orbits import find_attractor
from bistable_sim.ros.testing import spin_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "config" / "default.yaml"
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)
REAL_TIME_FACTOR = 8.0
SAMPLE_RATE = 50.0
SEGMENT_S = 30.0  # simulated seconds per belt speed: transients last < 10 s, periods < 1 s


def start_node(folder: Path, name: str, *params: str) -> subprocess.Popen:
    """Start sim_node (paper defaults: zeta 0.01, alpha 3, n 1, V 0.1) recording to ``folder/name``."""
    script = Path(sys.prefix) / "bin" / "sim_node"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.ros.sim_node"]
    args = [*command, "--ros-args", "--params-file", str(CONFIG), "-p", f"bag_dir:={folder}",
            "-p", f"bag_name:={name}", "-p", f"real_time_factor:={REAL_TIME_FACTOR}",
            "-p", f"sample_rate:={SAMPLE_RATE}"]
    for param in params:
        args += ["-p", param]
    with (folder / f"{name}.log").open("w") as log:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=folder)


class Listener:
    """Follows the node's states and events in its own context and sends commands."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("e2e_listener", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.states: list[tuple[int, int]] = []  # (receipt monotonic ns, header stamp ns)
        self.events: list[StickSlipEvent] = []
        self.on_event: Callable[[StickSlipEvent], None] | None = None
        self.node.create_subscription(SliderState, "/state", self._state, QOS)
        self.node.create_subscription(StickSlipEvent, "/events", self._event, QOS)
        self.belt_speed = self.node.create_publisher(Float64, "/cmd/belt_speed", QOS)

    def _state(self, msg: SliderState) -> None:
        self.states.append((time.monotonic_ns(), msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))

    def _event(self, msg: StickSlipEvent) -> None:
        self.events.append(msg)
        if self.on_event is not None:
            self.on_event(msg)

    def sim_time_s(self) -> float:
        return self.states[-1][1] * 1e-9 if self.states else -1.0

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        spin_until(self.executor, predicate, timeout, what)

    def applied(self, value: float) -> bool:
        return any(e.kind == StickSlipEvent.KIND_COMMAND_APPLIED and e.value == value for e in self.events)

    def applied_at_s(self, value: float) -> float:
        """Return the simulated time at which ``belt_speed = value`` was applied (its COMMAND_APPLIED event)."""
        event = next(e for e in self.events if e.kind == StickSlipEvent.KIND_COMMAND_APPLIED and e.value == value)
        return event.header.stamp.sec + event.header.stamp.nanosec * 1e-9

    def command_after_stick_to_slip(self, value: float, timeout: float) -> None:
        """
        Send ``belt_speed = value`` as soon as a stick-to-slip event arrives.

        Sent early in the slip phase, the command finds the slider well away from the stick
        onset, where (for 0.33 -> 0.5) a tenth of the orbit's phases lead into the basin of the
        right sink instead of the stick-slip orbit; the model prediction decides either way.
        """
        self.spin_until(lambda: self.belt_speed.get_subscription_count() > 0, 30.0, "a cmd/belt_speed subscriber")

        def send(event: StickSlipEvent) -> None:
            if event.kind == StickSlipEvent.KIND_STICK_TO_SLIP and self.on_event is not None:
                self.on_event = None
                self.belt_speed.publish(Float64(data=value))

        self.on_event = send
        self.spin_until(lambda: self.applied(value), timeout, f"belt_speed {value} to be applied")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def listener():
    probe = Listener()
    yield probe
    probe.close()


def stop(proc: subprocess.Popen, sig: int, listener: Listener) -> int:
    proc.send_signal(sig)
    listener.spin_until(lambda: proc.poll() is not None, 30.0, "the sim node to exit")
    return proc.returncode


def check_against_model(seg) -> None:
    """Check that the measured attractor is the model's and a stick-slip period agrees to 1e-6."""
    s = seg.segment
    model = find_attractor(s.params, z0=s.z0, z_dot0=s.z_dot0)
    if model.attractor == "stick_slip_orbit":
        assert seg.steady.attractor == STICK_SLIP, seg.steady.reason
        assert seg.steady.period == pytest.approx(model.period, rel=1e-6)
        assert seg.steady.stick_to_slip_z == pytest.approx(model.stick_to_slip_z, rel=1e-6)
        assert seg.steady.stick_fraction == pytest.approx(model.stick_fraction, rel=1e-6)
    else:
        # Inside the unstable cycle of a sink: the oscillation decays (slowly at zeta = 0.01).
        assert model.attractor == EQUILIBRIUM
        assert seg.steady.attractor == EQUILIBRIUM or (
            seg.steady.attractor == NOT_CONVERGED and "decaying oscillation" in seg.steady.reason)


def test_session_at_three_belt_speeds_is_classified_as_the_model_predicts(tmp_path, listener, capsys):
    proc = start_node(tmp_path, "session")
    try:
        listener.spin_until(lambda: listener.sim_time_s() >= SEGMENT_S, 60.0, f"{SEGMENT_S} s of simulated time")
        # Each later segment lasts SEGMENT_S of simulated time from its command's COMMAND_APPLIED
        # event: under load the listener lags the node, and a command can apply well after the
        # listener sent it (before: a third segment of 2.84 s, too short to settle, at load 5).
        listener.command_after_stick_to_slip(0.33, 30.0)
        second = listener.applied_at_s(0.33) + SEGMENT_S
        listener.spin_until(lambda: listener.sim_time_s() >= second, 60.0, "the second segment")
        listener.command_after_stick_to_slip(0.5, 30.0)
        third = listener.applied_at_s(0.5) + SEGMENT_S
        listener.spin_until(lambda: listener.sim_time_s() >= third, 60.0, "the third segment")
        assert stop(proc, signal.SIGINT, listener) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    analysis = analyze_bag(tmp_path / "session")
    segs = analysis.segments
    assert [s.segment.params.V for s in segs] == [0.1, 0.33, 0.5]
    assert [s.segment.cause for s in segs] == ["start", "belt_speed", "belt_speed"]
    assert (analysis.params.zeta, analysis.params.alpha, analysis.params.n) == (0.01, 3.0, 1.0)
    for seg in segs:
        check_against_model(seg)
    # V = 0.1 and 0.33 always end on the stick-slip orbit from the previous one.
    assert segs[0].steady.attractor == STICK_SLIP and segs[1].steady.attractor == STICK_SLIP
    capsys.readouterr()
    assert analyze_main([str(tmp_path / "session"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    model_cli = Path(sys.prefix) / "bin" / "bistable_model"
    for seg in data["segments"]:
        if seg["attractor"] != STICK_SLIP:
            continue
        assert seg["comparison"]["period"]["relative_difference"] < 1e-6
        # The same figure from the user's command: bistable_model orbit from the segment's start.
        start = seg["initial_state"]
        done = subprocess.run([str(model_cli), "orbit", "--V", repr(seg["belt_speed"]), "--z0", repr(start["z"]),
                               "--z-dot0", repr(start["z_dot"]), "--json"],
                              capture_output=True, text=True, timeout=120, check=True)
        assert seg["period"] == pytest.approx(json.loads(done.stdout)["period"], rel=1e-6)


def test_bag_of_a_killed_node_is_recovered_and_analysed(tmp_path, listener):
    proc = start_node(tmp_path, "killed")
    try:
        listener.spin_until(lambda: listener.sim_time_s() >= 15.0, 60.0, "15 s of simulated time")
        script = Path(sys.prefix) / "bin" / "send_command"
        reset = subprocess.run([str(script), "reset"], capture_output=True, text=True, timeout=60, check=False)
        assert reset.returncode == 0, reset.stderr
        listener.spin_until(lambda: any(e.kind == StickSlipEvent.KIND_RESET for e in listener.events), 30.0,
                            "the reset event")
        t_reset = next(e for e in listener.events if e.kind == StickSlipEvent.KIND_RESET).header.stamp.sec
        listener.spin_until(lambda: listener.sim_time_s() >= t_reset + 15.0, 60.0, "15 s after the reset")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert not (tmp_path / "killed" / "metadata.yaml").exists()
    assert analyze_main([str(tmp_path / "killed")]) == 1
    result = recover_bag(tmp_path / "killed", tmp_path / "recovered")
    recovered = read_states(result.dst)
    # all but the last 0.1 s of simulated time before the newest state seen (the recorder's bound is in
    # log time, so the margin is too: a wall-clock margin would depend on the machine's load)
    newest = max(stamp for _, stamp in listener.states)
    received_early = {stamp for _, stamp in listener.states if stamp <= newest - 100_000_000}
    assert len(recovered) >= len(received_early)
    assert received_early <= set(recovered["stamp_ns"].tolist())
    analysis = analyze_bag(result.dst)
    assert [s.segment.cause for s in analysis.segments] == ["start", "reset"]
    assert analysis.segments[1].segment.z0 == 3.2 and analysis.segments[1].segment.z_dot0 == 0.0
    for seg in analysis.segments:
        assert seg.steady.attractor == STICK_SLIP, seg.steady.reason
        check_against_model(seg)
    assert np.all(np.diff(recovered["stamp_ns"]) > 0)
