"""
The node's topics recorded by a recorder that is not ours, and watched live in Foxglove.

An rclpy subscriber records every topic of the node through rosbags' writer the way ``ros2 bag
record`` does (raw CDR in reception order, each stamped with its receive time); a Foxglove
WebSocket client (subprotocol ``foxglove.sdk.v1``) subscribes to the node's live view of
``/state``. The run is a scenario (a command at an exact simulated time) started paused
(``start_paused``) until both listen: the foreign bag gives the same ``analyze_bag`` segments
as the node's own bag, with the parameters from the parameter topic, the node's bag conforms,
and every state seen in Foxglove decodes to the bag's state of that stamp.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from bistable_sim_msgs.msg import RunParameters, SliderState, StickSlipEvent
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool

from bistable_sim.bag import cdr, conformance, reader, schemas
from bistable_sim.cli.analyze_bag import main as analyze_main
from bistable_sim.ros.testing import FoxgloveSubscriber, free_port, spin_until

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
TIMEOUT_S = 180.0
SCENARIO = """\
name: interop
description: two belt speeds, for the foreign-recorder and Foxglove tests
parameters: {belt_speed: 0.1, sample_rate: 50.0}
initial: {z: 3.2, z_dot: 0.0}
duration: 40.0
actions:
  - {t: 20.0, belt_speed: 0.33}
"""
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TOPICS = {"/state": (SliderState, schemas.SLIDER_STATE, RELIABLE),
          "/events": (StickSlipEvent, schemas.STICK_SLIP_EVENT, RELIABLE),
          "/diagnostics": (DiagnosticArray, schemas.DIAGNOSTIC_ARRAY, RELIABLE),
          "/parameters": (RunParameters, schemas.RUN_PARAMETERS, LATCHED),
          "/clock": (Clock, schemas.CLOCK, RELIABLE)}


class ForeignRecorder:
    """Records the node's topics with rosbags' writer: raw CDR, reception order, receive-time log stamps."""

    def __init__(self, folder: Path) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("foreign_recorder", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        store = schemas.typestore()
        self.writer = RosbagsWriter(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {topic: self.writer.add_connection(topic, msgtype, typestore=store)
                            for topic, (_, msgtype, _) in TOPICS.items()}
        self.counts = dict.fromkeys(TOPICS, 0)
        self.subscriptions = [
            self.node.create_subscription(cls, topic, lambda data, topic=topic: self._on_message(topic, data),
                                          qos, raw=True)
            for topic, (cls, _, qos) in TOPICS.items()]
        self.pause = self.node.create_client(SetBool, "/pause")

    def _on_message(self, topic: str, data: bytes) -> None:
        self.writer.write(self.connections[topic], time.time_ns(), data)
        self.counts[topic] += 1

    def spin_until(self, predicate, what: str) -> None:
        spin_until(self.executor, predicate, TIMEOUT_S, what)

    def close(self) -> None:
        self.writer.close()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_node(folder: Path, scenario: Path, port: int) -> subprocess.Popen:
    script = Path(sys.prefix) / "bin" / "sim_node"
    args = [str(script), "--ros-args", "--params-file", str(REPO / "config" / "default.yaml"),
            "-p", f"bag_dir:={folder}", "-p", "bag_name:=own", "-p", f"scenario:={scenario}",
            "-p", "exit_at_end:=true", "-p", "start_paused:=true", "-p", "real_time_factor:=4.0",
            "-p", f"foxglove_port:={port}"]
    with (folder / "node.log").open("w") as log:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=folder)


def analysis(path: Path, capsys) -> dict:
    assert analyze_main([str(path), "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def test_foreign_recorder_and_foxglove_see_what_the_node_records(tmp_path, capsys):
    scenario = tmp_path / "interop.yaml"
    scenario.write_text(SCENARIO)
    port = free_port()
    proc = start_node(tmp_path, scenario, port)
    recorder = ForeignRecorder(tmp_path / "foreign")
    viewer = FoxgloveSubscriber(port, "/state", timeout=TIMEOUT_S)
    viewer.start()
    try:
        recorder.spin_until(lambda: all(s.get_publisher_count() > 0 for s in recorder.subscriptions)
                            and recorder.counts["/parameters"] == 1 and recorder.pause.service_is_ready(),
                            "the node's publishers, its latched parameters and its pause service")
        assert viewer.subscribed.wait(TIMEOUT_S) and viewer.error is None, viewer.error
        future = recorder.pause.call_async(SetBool.Request(data=False))
        recorder.spin_until(future.done, "the node to start")
        recorder.spin_until(lambda: proc.poll() is not None, "the scenario to end")
        assert proc.returncode == 0, (tmp_path / "node.log").read_text()[-2000:]
    finally:
        viewer.stop.set()
        recorder.close()
        if proc.poll() is None:
            proc.kill()
    viewer.join(TIMEOUT_S)
    own = tmp_path / "own"
    assert conformance.check_rosbag2(own) == []
    mine, theirs = analysis(own, capsys), analysis(tmp_path / "foreign", capsys)
    assert theirs["params_source"] == "topic" and theirs["warnings"] == []
    assert mine["params"] == theirs["params"]
    assert len(mine["segments"]) == 2
    for a, b in zip(mine["segments"], theirs["segments"], strict=True):
        for key in ("index", "cause", "t_start_ns", "t_end_ns", "belt_speed", "attractor", "n_samples"):
            assert a[key] == b[key], key
        assert a["period"] == pytest.approx(b["period"], rel=1e-9, abs=0)
    # The live view: the very bytes of the bag's states (decoded), under their stamps.
    states = reader.read_states(own)
    by_stamp = {int(s): i for i, s in enumerate(states["stamp_ns"])}
    assert viewer.channel["schemaName"] == schemas.SLIDER_STATE and viewer.channel["encoding"] == "cdr"
    assert len(viewer.frames) > 100
    assert {sub for sub, _, _ in viewer.frames} == {1}
    decoded = cdr.decode_states([payload for _, _, payload in viewer.frames])
    for (_, log_time, _), row in zip(viewer.frames, decoded, strict=True):
        i = by_stamp[int(row["stamp_ns"])]
        assert log_time == row["stamp_ns"]
        assert row == states[list(cdr.STATE_DTYPE.names)][i]
