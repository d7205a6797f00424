"""
The sim node in-process (its own Context, real DDS): parameter changes, /clock, falling behind, recording toggles.

Each test runs a ``SimNode`` in a namespace of its own next to a probe node on one executor.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
import yaml
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from bistable_sim.ros.sim_node import SimNode
from bistable_sim.ros.testing import spin_until

pytestmark = pytest.mark.ros

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
_namespaces = itertools.count()


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Harness:
    """A SimNode and a probe in one context; the probe keeps everything the node publishes."""

    def __init__(self, overrides: list[Parameter]) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.namespace = f"/inproc_{next(_namespaces)}"
        self.sim = SimNode(context=self.context, namespace=self.namespace, parameter_overrides=overrides)
        self.probe = rclpy.create_node("probe", namespace=self.namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.probe)
        self.states: list[SliderState] = []
        self.events: list[StickSlipEvent] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.clock: list[Clock] = []
        self.probe.create_subscription(SliderState, "state", self.states.append, QOS)
        self.probe.create_subscription(StickSlipEvent, "events", self.events.append, QOS)
        self.probe.create_subscription(DiagnosticArray, "diagnostics", self.diagnostics.append, QOS)
        self.probe.create_subscription(Clock, "/clock", self.clock.append, QOS)

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        spin_until(self.executor, predicate, timeout, what)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def more_states(self, count: int) -> list[SliderState]:
        start = len(self.states)
        self.spin_until(lambda: len(self.states) >= start + count, 30.0, f"{count} more states")
        return self.states[start:]

    def next_diagnostics(self) -> tuple[int, str, dict[str, str]]:
        start = len(self.diagnostics)
        self.spin_until(lambda: len(self.diagnostics) > start, 30.0, "diagnostics")
        status = self.diagnostics[-1].status[0]
        return status.level, status.message, {kv.key: kv.value for kv in status.values}

    def set(self, **values: object) -> list:
        return self.sim.set_parameters([Parameter(k, value=v) for k, v in values.items()])

    def close(self) -> None:
        self.sim.close()
        self.executor.shutdown()
        self.sim.destroy_node()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def harness():
    made: list[Harness] = []

    def make(**overrides: object) -> Harness:
        values = {"record": False, **overrides}
        h = Harness([Parameter(k, value=v) for k, v in values.items()])
        made.append(h)
        h.spin_until(lambda: len(h.states) > 0, 30.0, "the first state")
        return h

    yield make
    for h in made:
        h.close()


def test_model_parameter_change_lands_between_steps_and_is_reported(harness):
    h = harness()
    h.more_states(20)
    assert h.sim.set_parameters_atomically([Parameter("zeta", value=0.05), Parameter("d", value=10.0)]).successful
    changed = lambda: [e for e in h.events if e.kind == StickSlipEvent.KIND_PARAMETERS_CHANGED]  # noqa: E731
    h.spin_until(lambda: len(changed()) == 2, 30.0, "two PARAMETERS_CHANGED events")
    assert [(e.command, e.value) for e in changed()] == [("zeta", 0.05), ("d", 10.0)]
    assert stamp(changed()[0]) == stamp(changed()[1]), "one instant of simulated time"
    after = h.more_states(20)
    stamps = np.array([stamp(s) for s in h.states])
    assert np.all(np.diff(stamps) == 5_000_000), "no sample lost or repeated across the change"
    assert all(s.friction_coefficient <= 0.6 for s in after)
    assert h.sim.get_parameter("zeta").value == 0.05


def test_omega_change_keeps_tau_continuous_and_rescales_it(harness):
    h = harness()
    before = h.more_states(20)
    assert h.set(omega=20.0)[0].successful
    h.spin_until(lambda: any(e.kind == StickSlipEvent.KIND_PARAMETERS_CHANGED for e in h.events), 30.0,
                 "the PARAMETERS_CHANGED event")
    change = next(e for e in h.events if e.kind == StickSlipEvent.KIND_PARAMETERS_CHANGED)
    assert (change.command, change.value) == ("omega", 20.0)
    h.more_states(40)
    after = [s for s in h.states if stamp(s) > stamp(change)]
    tau = np.array([s.tau for s in before])
    np.testing.assert_allclose(np.diff(tau), 10.0 / 200.0, rtol=1e-9)
    np.testing.assert_allclose(np.diff([s.tau for s in after]), 20.0 / 200.0, rtol=1e-9)
    np.testing.assert_allclose([s.x_dot for s in after], [0.05 * 20.0 * s.z_dot for s in after])
    taus = np.array([s.tau for s in h.states])
    # Across the change: what is left of the old sample period at omega 10, then a full one at 20.
    assert np.all(np.diff(taus) > 0) and np.max(np.diff(taus)) <= 0.05 + 0.1 + 1e-9


def test_sample_rate_change_changes_the_grid(harness):
    h = harness()
    h.more_states(10)
    assert h.set(sample_rate=50.0)[0].successful
    # It applies at the run's frontier, which may be blocks ahead of the states received so far
    # (more under load): wait for 10 steps on the new grid, however many old ones come first.
    h.spin_until(lambda: np.count_nonzero(np.diff([stamp(s) for s in h.states]) == 20_000_000) >= 10, 30.0,
                 "10 states on the 50 Hz grid")
    # the change lands at one instant (the run's next block boundary): 5 ms steps up to it, 20 ms after
    steps = np.diff([stamp(s) for s in h.states])
    first = int(np.flatnonzero(steps == 20_000_000)[0])
    assert np.all(steps[:first - 1] == 5_000_000) and 0 < steps[first - 1] <= 20_000_000
    assert np.all(steps[first:] == 20_000_000)


def test_clock_drives_a_use_sim_time_node_and_can_be_switched_off(harness):
    h = harness()
    follower = rclpy.create_node("follower", namespace=h.namespace, context=h.context,
                                 parameter_overrides=[Parameter("use_sim_time", value=True)])
    try:
        h.spin_until(lambda: len(h.clock) > 10, 30.0, "/clock")
        h.executor.add_node(follower)
        h.spin_until(lambda: follower.get_clock().now().nanoseconds > 0, 30.0, "the follower's sim time")
        newest = stamp(h.more_states(5)[-1])
        h.spin_until(lambda: stamp_of_clock(h.clock[-1]) >= newest, 30.0, "/clock past the newest state")
        clocks = np.array([stamp_of_clock(c) for c in h.clock])
        assert np.all(np.diff(clocks) > 0)
        # the follower's time is a /clock value the node published (how far behind it is depends on load)
        h.spin_until(lambda: follower.get_clock().now().nanoseconds in {stamp_of_clock(c) for c in h.clock},
                     30.0, "the follower on a published /clock value")
        assert h.set(publish_clock=False)[0].successful
        h.spin_for(0.1)  # anything sent before the switch arrives in this bounded window
        count = len(h.clock)
        h.more_states(40)
        assert len(h.clock) == count, "no /clock after publish_clock:=false"
        assert h.set(publish_clock=True)[0].successful
        h.spin_until(lambda: len(h.clock) > count, 30.0, "/clock again")
    finally:
        h.executor.remove_node(follower)
        follower.destroy_node()


def stamp_of_clock(msg: Clock) -> int:
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


def test_a_factor_beyond_the_machine_is_reported_as_falling_behind(harness):
    h = harness()
    level, _, values = h.next_diagnostics()
    assert h.set(real_time_factor=5000.0)[0].successful
    h.next_diagnostics()
    level, message, values = h.next_diagnostics()
    # 5000 x 200 samples/s is beyond any machine: the lag must show (its size is the machine's, not tested)
    assert level == DiagnosticStatus.WARN and "falling behind the wall clock" in message
    assert float(values["lag_s"]) > 0.1
    assert 0.0 < float(values["real_time_factor_achieved"]) < 5000.0
    assert h.set(real_time_factor=1.0)[0].successful
    h.next_diagnostics()
    _, _, values = h.next_diagnostics()
    assert values["real_time_factor_target"] == "1"


def test_bad_startup_parameters_fall_back_to_their_defaults_and_are_counted(harness):
    h = harness(zeta=-1.0, omega=10, alpha="x", mu_k=0.9)
    assert [h.sim.get_parameter(n).value for n in ("zeta", "omega", "alpha", "mu_k", "mu_s")] == [
        0.01, 10.0, 3.0, 0.3, 0.6]
    _, _, values = h.next_diagnostics()
    assert values["rejected_parameters"] == "4"
    h.more_states(10)


def test_recording_can_be_switched_off_and_on_into_a_new_bag(harness, tmp_path):
    h = harness(record=True, bag_dir=str(tmp_path), bag_name="toggled")
    h.more_states(20)
    assert h.set(record=False)[0].successful
    info = yaml.safe_load((tmp_path / "toggled" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts[f"{h.namespace}/state"] >= 21
    _, _, values = h.next_diagnostics()
    assert values["recording"] == "off"
    assert h.set(record=True)[0].successful
    h.more_states(20)
    _, _, values = h.next_diagnostics()
    assert values["recording"] == "on" and values["recording_path"].startswith(str(tmp_path / "toggled_1"))
    h.sim.close()
    assert (tmp_path / "toggled_1" / "metadata.yaml").exists()


def test_read_only_and_unknown_values_change_nothing(harness):
    h = harness()
    result = h.set(bag_dir="/tmp/elsewhere")[0]
    assert not result.successful and "read-only" in result.reason
    result = h.set(real_time_factor=-1.0)[0]
    assert not result.successful
    _, _, values = h.next_diagnostics()
    assert values["rejected_parameters"] == "2" and values["real_time_factor_target"] == "1"


def test_an_unwritable_bag_dir_is_a_warning_not_a_crash(harness, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    h = harness(record=True, bag_dir=str(blocker))
    h.more_states(10)
    level, message, values = h.next_diagnostics()
    assert level == DiagnosticStatus.WARN and "recording" in message
    assert values["recording"] == "off" and values["recording_errors"] == "1"


def test_belt_speed_parameter_is_a_command_and_the_value_a_reset_returns_to(harness):
    h = harness()
    assert h.set(belt_speed=0.33)[0].successful
    h.spin_until(lambda: any(e.kind == StickSlipEvent.KIND_COMMAND_APPLIED for e in h.events), 30.0, "the command")
    assert [(e.command, e.value) for e in h.events if e.kind == StickSlipEvent.KIND_COMMAND_APPLIED] == [
        ("belt_speed", 0.33)]
    h.spin_until(lambda: h.states[-1].belt_speed == 0.33, 30.0, "V = 0.33 in state")
    request = Trigger.Request()
    client = h.probe.create_client(Trigger, "reset")
    future = client.call_async(request)
    h.spin_until(future.done, 30.0, "the reset")
    h.spin_until(lambda: h.states[-1].segment == 1, 30.0, "segment 1")
    assert h.states[-1].belt_speed == 0.33 and h.states[-1].normal_load == 1.0
