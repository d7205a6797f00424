"""send_command against a real sim node in a namespace: commands confirmed, services, failures."""

from __future__ import annotations

import itertools
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bistable_sim.ros import testing
from bistable_sim.ros.send_command import main

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
NAMESPACE = "/bench_a"
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def stamp(msg: SliderState) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    folder = tmp_path_factory.mktemp("send_command")
    script = Path(sys.prefix) / "bin" / "sim_node"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.ros.sim_node"]
    with (folder / "node.log").open("w") as log:
        proc = subprocess.Popen(
            [*command, "--ros-args", "-r", f"__ns:={NAMESPACE}", "-p", "record:=false", "-p", "publish_clock:=false"],
            stdout=log, stderr=subprocess.STDOUT, cwd=folder)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("send_command_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen = {"states": [], "events": []}
    node.create_subscription(SliderState, f"{NAMESPACE}/state", seen["states"].append, QOS)
    node.create_subscription(StickSlipEvent, f"{NAMESPACE}/events", seen["events"].append, QOS)

    def spin_until(predicate, timeout, what):
        testing.spin_until(executor, predicate, timeout, what, period=0.05)

    def spin_for(seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)

    try:
        spin_until(lambda: seen["states"], 30.0, "the first state")
        yield {"proc": proc, "seen": seen, "spin_until": spin_until, "spin_for": spin_for, "folder": folder}
    finally:
        try:
            testing.stop_node(proc)
        finally:
            executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert proc.returncode == 0


def test_belt_speed_is_confirmed_by_the_node(sim, capsys):
    assert main(["--node-namespace", NAMESPACE, "belt-speed", "0.33"]) == 0
    assert "belt_speed = 0.33 applied at t =" in capsys.readouterr().out
    sim["spin_until"](lambda: sim["seen"]["states"][-1].belt_speed == 0.33, 10.0, "V = 0.33 in state")


def test_normal_load_is_confirmed_by_the_node(sim, capsys):
    assert main(["--node-namespace", NAMESPACE, "normal-load", "1.5"]) == 0
    assert "normal_load = 1.5 applied" in capsys.readouterr().out
    sim["spin_until"](lambda: sim["seen"]["states"][-1].normal_load == 1.5, 10.0, "n = 1.5 in state")


@pytest.mark.parametrize(("argv", "reason"), [
    (["belt-speed", "nan"], "belt_speed = nan: V must be finite and in [0, 50], got nan"),
    (["belt-speed", "-inf"], "belt_speed = -inf: V must be finite and in [0, 50], got -inf"),
    (["normal-load", "-1e3"], "normal_load = -1000.0: n must be finite and in [0, 1000], got -1000.0"),
])
def test_a_rejected_value_is_the_nodes_answer_not_a_timeout(sim, capsys, argv, reason):
    # A long timeout: the answer (COMMAND_REJECTED) ends the wait, the timeout is never reached.
    assert main(["--node-namespace", NAMESPACE, "--timeout", "60", *argv]) == 1
    err = capsys.readouterr().err
    assert err == f"error: the node rejected {reason}\n"
    value = float(argv[1])
    sim["spin_until"](lambda: any(e.kind == StickSlipEvent.KIND_COMMAND_REJECTED and repr(e.value) == repr(value)
                                  for e in sim["seen"]["events"]), 10.0, "the COMMAND_REJECTED event")


def test_pause_stops_states_and_resume_restarts_them(sim, capsys):
    seen, spin_until = sim["seen"], sim["spin_until"]
    assert main(["--node-namespace", NAMESPACE, "pause"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("paused at t=")
    paused_ns = round(float(out.split("t=")[1].split()[0]) * 1e9)
    last_sample_ns = paused_ns // 5_000_000 * 5_000_000
    spin_until(lambda: stamp(seen["states"][-1]) >= last_sample_ns, 30.0, "the states sent before the pause")
    count = len(seen["states"])
    sim["spin_for"](0.5)  # a paused node must stay silent for this bounded window
    assert len(seen["states"]) == count and stamp(seen["states"][-1]) == last_sample_ns
    assert main(["--node-namespace", NAMESPACE, "resume"]) == 0
    assert "running at t=" in capsys.readouterr().out
    spin_until(lambda: len(seen["states"]) > count + 20, 30.0, "states after resume")
    stamps = [stamp(s) for s in seen["states"][count - 1:count + 20]]
    assert all(b - a == 5_000_000 for a, b in itertools.pairwise(stamps)), "no jump over the pause"


def test_reset_starts_a_new_segment_at_the_initial_state(sim, capsys):
    seen, spin_until = sim["seen"], sim["spin_until"]
    assert main(["--node-namespace", NAMESPACE, "reset"]) == 0
    assert "segment 1" in capsys.readouterr().out
    spin_until(lambda: any(e.kind == StickSlipEvent.KIND_RESET for e in seen["events"]), 30.0, "the RESET event")
    spin_until(lambda: seen["states"][-1].segment == 1, 30.0, "a state of segment 1")
    first = next(s for s in seen["states"] if s.segment == 1)
    assert first.z == 3.2 and first.z_dot == 0.0 and first.belt_speed == 0.1 and first.normal_load == 1.0


def test_no_node_is_a_timeout_error(capsys):
    assert main(["--node-namespace", "/nobody_here", "--timeout", "1", "reset"]) == 1
    assert "error: timed out after 1 s waiting for the service /nobody_here/reset" in capsys.readouterr().err


@pytest.mark.parametrize("timeout", ["-1", "0", "inf", "nan"])
def test_bad_timeout_is_a_one_line_error(capsys, timeout):
    assert main(["--timeout", timeout, "belt-speed", "0.2"]) == 1
    err = capsys.readouterr().err
    assert err == f"error: --timeout must be finite and > 0 (seconds), got {float(timeout)!r}\n"
