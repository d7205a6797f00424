"""
Issue 15 on the node: backpressure instead of loss, bag names, malformed commands, service bursts, parameter segments.

An in-process ``SimNode`` (its own Context, real DDS, a namespace of its own) next to a probe.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rclpy
from bistable_sim_msgs.msg import StickSlipEvent
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from bistable_sim.analysis.session import analyze_bag
from bistable_sim.bag import reader, schemas
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.orbits import find_attractor
from bistable_sim.core.params import Params
from bistable_sim.ros.sim_node import SimNode
from bistable_sim.ros.testing import spin_until

pytestmark = pytest.mark.ros

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
_namespaces = itertools.count()


class Harness:
    def __init__(self, tmp_path: Path, **params: object) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.namespace = f"/nothing_lost_{next(_namespaces)}"
        overrides = [Parameter("bag_dir", value=str(tmp_path / "bags"))]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.sim = SimNode(context=self.context, namespace=self.namespace, parameter_overrides=overrides)
        self.probe = rclpy.create_node("probe", namespace=self.namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.probe)
        self.events: list[StickSlipEvent] = []
        self.diagnostics: list[dict[str, str]] = []
        self.probe.create_subscription(StickSlipEvent, "events", self.events.append, QOS)
        self.probe.create_subscription(DiagnosticArray, "diagnostics", self._on_diag, QOS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        status = msg.status[0]
        self.diagnostics.append({"level": int(status.level[0]), "message": status.message,
                                 **{kv.key: kv.value for kv in status.values}})

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        spin_until(self.executor, predicate, timeout, what)

    def close(self) -> dict:
        self.sim.close()
        status = self.sim.recording_status()
        self.executor.shutdown()
        self.sim.destroy_node()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.context)
        return status


@pytest.fixture
def harness(tmp_path):
    made = []

    def make(**params):
        made.append(Harness(tmp_path, **params))
        return made[-1]

    yield make
    for h in made:
        if h.context.ok():
            h.close()


def test_hundred_outstanding_resets_are_all_answered(harness):
    """Before: 12 of 100 calls from one client answered in 30 s (service queue depth 10)."""
    h = harness(record=False, real_time_factor=1.0)
    client = h.probe.create_client(Trigger, "reset", qos_profile=QoSProfile(depth=1000))
    h.spin_until(client.service_is_ready, 30.0, "the reset service")
    futures = [client.call_async(Trigger.Request()) for _ in range(100)]
    h.spin_until(lambda: all(f.done() for f in futures), 120.0, "100 reset answers")
    assert all(f.result().success for f in futures)
    h.spin_until(lambda: sum(e.kind == StickSlipEvent.KIND_RESET for e in h.events) >= 100, 60.0, "100 RESET events")


@pytest.mark.parametrize("name", ["../../escape", "a/b", "..", ".", "/abs"])
def test_bag_name_must_be_one_path_component(harness, tmp_path, name):
    """Before: -p bag_name:=../../escape wrote the bag outside bag_dir."""
    h = harness(bag_name=name, record=True)
    status = h.close()
    bags = tmp_path / "bags"
    made = [p for p in bags.iterdir()] if bags.exists() else []
    assert len(made) == 1 and made[0].parent == bags and made[0].name.startswith("bistable_sim_"), made
    assert not (tmp_path.parent / "escape").exists() and not (tmp_path / "escape").exists()
    assert status["messages_dropped"] == 0
    assert h.sim._rejected_parameters >= 1


def test_malformed_commands_are_not_recorded_under_float64(harness, tmp_path):
    """Before: 4,292 invalid payloads were recorded as std_msgs/Float64 and rosbags could not read them."""
    h = harness(bag_name="malformed", record=True, real_time_factor=1.0)
    pub = h.probe.create_publisher(Float64, "cmd/belt_speed", QOS)
    h.spin_until(lambda: pub.get_subscription_count() > 0, 30.0, "the command subscriber")
    good = Float64(data=0.2)
    # Payloads DDS carries (a CDR header) that are no Float64: too short, or a header of no known encoding.
    candidates = [b"\x00\x01\x00\x00", b"\x00\x01\x00\x00\x01\x02\x03", b"\x00\x01\x00\x00" + b"\x00" * 7,
                  b"\x00\x01\x00\x00\xff", b"\x00\x07\x00\x00" + b"\x00" * 8]
    bad = []
    for payload in candidates:
        try:
            pub.publish(payload)
        except Exception:  # Fast DDS refuses some payloads itself: they never reach the node
            continue
        bad.append(payload)
    assert len(bad) >= 3, bad
    pub.publish(good)
    h.spin_until(lambda: any(e.kind == StickSlipEvent.KIND_COMMAND_APPLIED and e.value == 0.2 for e in h.events),
                 30.0, "the valid command")
    h.spin_until(lambda: h.diagnostics and int(h.diagnostics[-1].get("malformed_commands", 0)) >= len(bad),
                 30.0, "malformed commands counted")
    h.close()
    bag = tmp_path / "bags" / "malformed"
    store = schemas.typestore()
    topic = f"{h.namespace}/cmd/belt_speed"
    values = [m.data for _, m in reader.read_topic(bag, topic)]
    assert values == [0.2]
    raw = reader.read_topic(bag, f"{topic}/malformed")
    assert [bytes(m.data) for _, m in raw] == bad
    assert store  # the typestore deserialised both topics above


def test_set_parameters_mu_k_starts_a_segment_compared_with_its_own_parameters(harness, tmp_path):
    """Before: the analysis compared with the start parameters (9.669 predicted vs 11.415 measured)."""
    h = harness(bag_name="mu_k", record=True, real_time_factor=0.0)
    h.spin_until(lambda: h.diagnostics and float(h.diagnostics[-1]["sim_time_s"]) > 5.0, 60.0, "5 s simulated")
    result = h.sim.set_parameters([Parameter("mu_k", value=0.2)])
    assert result[0].successful
    applied_s = h.sim.sim.frontier_ns / 1e9  # where the run applies it, however fast it runs
    h.spin_until(lambda: h.diagnostics and float(h.diagnostics[-1]["sim_time_s"]) > applied_s + 400.0, 120.0,
                 "400 s simulated with mu_k = 0.2")
    status = h.close()
    assert status["messages_dropped"] == 0
    analysis = analyze_bag(tmp_path / "bags" / "mu_k")
    last = analysis.segments[-1]
    assert last.segment.params.mu_k == 0.2 and last.segment.cause == "mu_k"
    expected = find_attractor(Params(mu_k=0.2))
    assert expected.period == pytest.approx(11.4153796, abs=1e-6)
    assert last.steady.attractor == Attractor.STICK_SLIP_ORBIT, last.steady.reason
    assert last.prediction.attractor.period == pytest.approx(last.steady.period, rel=1e-8)
    assert last.steady.period == pytest.approx(expected.period, rel=1e-8)


def test_flat_out_recording_drops_nothing_and_counts_true(harness, tmp_path):
    h = harness(bag_name="flat", record=True, real_time_factor=0.0, recording_queue_mib=1.0, recording_queue_s=0.1)
    h.spin_until(lambda: h.diagnostics and float(h.diagnostics[-1]["sim_time_s"]) > 300.0, 120.0, "300 s simulated")
    last = h.diagnostics[-1]
    status = h.close()
    assert status["messages_dropped"] == 0 and status["errors"] == 0
    states = reader.read_states(tmp_path / "bags" / "flat")
    assert np.all(np.diff(states["stamp_ns"]) == 5_000_000)
    assert states.size == h.sim._published_states
    assert int(last["recording_messages_written"]) > 0
    assert json.dumps(status)
