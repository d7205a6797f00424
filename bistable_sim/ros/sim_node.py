"""
Simulate the stick-slip vibration of the bi-stable mechanism in real time over ROS 2.

The node ``bistable_sim`` is I/O around one ``sim.runtime.Simulation``: every tick it asks the
run for the simulated time the wall clock says is due (``real_time_factor``: 1 real time, k
k-times faster, 0 as fast as possible) and publishes what comes back: ``state`` (SliderState,
``sample_rate`` samples per simulated second, each exact at its stamp) and ``events``
(StickSlipEvent: every phase change, applied or rejected command, parameter change, reset),
plus ``/clock`` and ``diagnostics``. It takes ``cmd/belt_speed`` and ``cmd/normal_load``
(std_msgs/Float64), the services ``reset`` (std_srvs/Trigger) and ``pause`` (std_srvs/SetBool)
and records everything to a rosbag2 MCAP bag. ``-p scenario:=FILE`` scripts the run (actions
at exact simulated times, ``sim.scenario``); ``-p exit_at_end:=true`` stops the node at its end.
Run it with ``sim_node --ros-args --params-file config/default.yaml``.
"""

from __future__ import annotations

import argparse
import collections
import datetime
import gc
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from bistable_sim_msgs.msg import RunParameters, SliderState, StickSlipEvent
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Header
from std_srvs.srv import SetBool, Trigger

from bistable_sim import __version__
from bistable_sim.bag import cdr, schemas
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recorder import BagRecorder, params_custom_data, qos_profile_yaml
from bistable_sim.core import hybrid
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import contact_force
from bistable_sim.ros import run_parameters
from bistable_sim.ros.foxglove_view import FoxgloveError, FoxgloveView, check_address
from bistable_sim.ros.pacing import NS_PER_S, Pacer
from bistable_sim.ros.parameters import (
    COMMANDED,
    PARAM_SPECS,
    check_parameter,
    descriptor,
    model_params,
)
from bistable_sim.sim import blocks
from bistable_sim.sim.records import EncodedOutput, encode_output, instant_record
from bistable_sim.sim.runtime import INTEGRATOR_ERROR, RUN_PARAMETERS, Output, Simulation
from bistable_sim.sim.scenario import Scenario, ScenarioError, load_scenario

NODE_NAME = "bistable_sim"
TICK_PERIOD_S = 0.01
TICK_PERIOD_NS = round(TICK_PERIOD_S * 1e9)
# Beyond this real-time factor, main()'s ticks come less often (up to MAX_TICK_PERIOD_S apart, in
# proportion to the factor): what a tick costs whatever its length (the executor's wait set, the
# bookkeeping of the run, the recorder's flush, /clock) is spread over more simulated time. At
# 1000x a tick still advances 50 s of simulated time and commands are served as they come.
FAST_FACTOR = 100.0
MAX_TICK_PERIOD_S = 0.05
# Computing time one tick may take while catching up or running as fast as possible.
TICK_BUDGET_S = 0.02
DIAGNOSTICS_PERIOD_S = 1.0
# main() hands the last this much before a tick's deadline to time.sleep rather than the executor [s].
SPIN_MARGIN_S = 0.002
DIAGNOSTIC_NAME = "bistable_sim: simulation"
# Falling behind the wall clock by more than this (wall time) turns diagnostics to WARN.
LAG_WARN_S = 0.1
# How long a normal stop waits for subscribers to acknowledge the last messages.
ACK_TIMEOUT_S = 1.0
# Bad commands logged one by one; beyond that, at most one warning per 5 s (all are counted).
UNTHROTTLED_REJECTIONS = 100

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
DEFAULT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = DEFAULT_QOS
# Requests queued per service: a burst of calls from clients is answered, not dropped (rclpy's
# default keeps 10).
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
# The longest one wait for the recorder's room blocks the executor [s]; then the tick ends and
# the next one tries again (commands and services are served in between).
RECORDER_WAIT_S = 0.05
# The bag's chunk size (uncompressed). What a SIGKILL may lose is bounded by the flushes
# (recording_queue_s), not by this: at real time a chunk is closed by every flush, long before
# it fills; faster than real time, a quarter of the chunks of 32 KiB saves ~0.07 ms of CPU per
# simulated second at 200 Hz (a chunk costs ~0.1 ms beyond its compression).
RECORDING_CHUNK_BYTES = 128 * 1024
# Command payloads that are not valid Float64 are kept (optionally) as raw bytes of this type.
MALFORMED_TYPE = "std_msgs/msg/UInt8MultiArray"


def ros_time(stamp_ns: int) -> Time:
    """Return ``builtin_interfaces/Time`` for a non-negative stamp in nanoseconds."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


class SimNode(Node):
    """
    The simulation node: parameters, commands and services in, ``sim.Simulation`` advanced, messages and a bag out.

    Every ``TICK_PERIOD_S`` of wall time (steady clock) the pacer names the simulated time due
    and the run returns the rows and events stamped up to it; they go out as CDR bytes
    (``sim.records``) and the same bytes go to the recorder, whose thread does the writing.
    Commands, services and parameter changes run in callbacks of the same mutually exclusive
    group and are handed to the run, which applies them at the next block boundary of
    simulated time; a scenario's actions it applies at their exact times.
    """

    def __init__(self, *, paced_by_caller: bool = False, **kwargs: Any) -> None:
        super().__init__(kwargs.pop("node_name", NODE_NAME), **kwargs)
        self._rejected_parameters = 0
        self._rejected_commands = 0
        self._values = self._declare_parameters()
        self.scenario: Scenario | None = None
        if self._values["scenario"]:
            self.scenario = load_scenario(self._values["scenario"])  # ScenarioError: main() reports it
            self._values.update(self.scenario.given)
            self.set_parameters([Parameter(k, value=v) for k, v in self.scenario.given.items()])

        self._state_pub = self.create_publisher(SliderState, "state", STATE_QOS)
        self._event_pub = self.create_publisher(StickSlipEvent, "events", EVENT_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        self._params_pub = self.create_publisher(RunParameters, run_parameters.TOPIC, run_parameters.QOS)
        # Topic names asked of rclpy once (each Publisher.topic_name is a call into rcl under the handle's lock).
        self._state_topic, self._event_topic = self._state_pub.topic_name, self._event_pub.topic_name
        self._clock_pub = None
        self._clock_topic = ""
        self._command_subs = {
            name: self.create_subscription(Float64, f"cmd/{name}",
                                           lambda data, name=name: self._on_command(name, data),
                                           COMMAND_QOS, raw=True)
            for name in COMMANDED
        }
        self.create_service(Trigger, "reset", self._on_reset, qos_profile=SERVICE_QOS)
        self.create_service(SetBool, "pause", self._on_pause, qos_profile=SERVICE_QOS)
        self._malformed_topics: set[str] = set()
        self._malformed_commands = 0
        self._backpressure_waits = 0
        self._recording_failure_reported = False

        self._paused = bool(self._values["start_paused"])
        self.done = False
        self.sim = Simulation({name: self._values[name] for name in RUN_PARAMETERS},
                              actions=self.scenario.actions if self.scenario else (),
                              end_ns=self.scenario.end_ns if self.scenario else None)
        self._pacer = Pacer(self._values["real_time_factor"], tick_budget_s=TICK_BUDGET_S,
                            sample_period_ns=self._sample_period_ns())
        self._lateness: collections.deque[int] = collections.deque(maxlen=10000)
        self._halt_reported = False
        self._published_states = 0
        self._published_events = 0
        self._published_ns = 0
        self._sent_wall_ns = 0
        self._clock_ns = 0
        # Ticks' outputs queued in the recorder, published once the file has them, oldest first:
        # (Output, EncodedOutput, the recorder's mark after them).
        self._held: collections.deque[tuple[Output, EncodedOutput, int]] = collections.deque()
        self._recorder: BagRecorder | None = None
        self._recorder_final: dict[str, Any] | None = None
        if self._values["publish_clock"]:
            self._start_clock()
        if self._values["record"]:
            self._start_recording()
        self._view = self._start_view()

        self.add_pre_set_parameters_callback(self._on_pre_set_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        # Compile the integrator kernel (or load it from numba's disk cache) before the first
        # tick, so that no JIT compile lands inside the real-time loop.
        warm_start = time.monotonic()
        hybrid.warm_up()
        blocks.warm_up()
        self.get_logger().info(f"integrator kernel ready in {time.monotonic() - warm_start:.3f} s")
        self._publish_parameters(0)
        if not self._paused:
            # Started paused, the first sample goes out with the first tick after the pause
            # ends: a subscriber that joins while the node waits gets every state.
            self._publish_output(self.sim.advance_to(0))
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        now = time.monotonic_ns()
        self._pacer.anchor(now, self.sim.t_ns)
        self._diag_wall_ns = now
        self._paced_by_caller = paced_by_caller
        self._tick_period_ns = TICK_PERIOD_NS
        self._set_tick_period()
        self._next_tick_ns = now + self._tick_period_ns
        # Ticks come from a timer of the executor, or, with paced_by_caller, from the caller's
        # loop (``run_due_tick``: main()). Diagnostics go out after a tick (never in its way),
        # or from their own timer while no tick runs (paused, finished).
        self._tick_timer = None if paced_by_caller else self.create_timer(TICK_PERIOD_S, self._on_tick, clock=steady)
        self._last_tick_ns = now
        self.ticks = 0  # ticks run_due_tick ran
        self.create_timer(DIAGNOSTICS_PERIOD_S / 4, self._on_diagnostics_timer, clock=steady)
        scenario = f", scenario {self.scenario.name!r} ({self.scenario.duration_s:g} s)" if self.scenario else ""
        p = self.sim.params
        self.get_logger().info(
            f"simulating at real_time_factor {self._values['real_time_factor']:g}, "
            f"sample_rate {self._values['sample_rate']:g} Hz, V={p.V:g}, n={p.n:g}{scenario}")

    # -- parameters -------------------------------------------------------------------------

    def _declare_parameters(self) -> dict[str, Any]:
        """Declare every parameter; an invalid override is rejected (warned, counted) for its default."""
        values: dict[str, Any] = {}
        for name, spec in PARAM_SPECS.items():
            described = descriptor(spec)
            try:
                value = self.declare_parameter(name, spec.default, described).value
                check_parameter(name, value)
            except (InvalidParameterTypeException, InvalidParameterValueException, ValueError) as err:
                self._reject_parameter(f"{err}; using the default {spec.default!r}")
                if not self.has_parameter(name):
                    self.declare_parameter(name, spec.default, described, ignore_override=True)
                else:
                    self.set_parameters([Parameter(name, value=spec.default)])
                value = spec.default
            values[name] = value
        try:
            model_params(values)
        except ValueError as err:
            self._reject_parameter(f"{err}; using the default mu_s and mu_k")
            for name in ("mu_s", "mu_k"):
                values[name] = PARAM_SPECS[name].default
                self.set_parameters([Parameter(name, value=values[name])])
        return values

    def _reject_parameter(self, message: str) -> None:
        self._rejected_parameters += 1
        self.get_logger().warning(f"rejected parameter: {message}")

    def _validate(self, parameters: Sequence[Parameter]) -> str | None:
        """Return why the parameter change is invalid, or None if it may be applied."""
        candidate = dict(self._values)
        for parameter in parameters:
            spec = PARAM_SPECS.get(parameter.name)
            if spec is None:
                continue
            if spec.read_only:
                return (f"{parameter.name} is read-only after start (give it with --ros-args -p "
                        f"{parameter.name}:=...), got {parameter.value!r}")
            try:
                candidate[parameter.name] = check_parameter(parameter.name, parameter.value)
            except ValueError as err:
                return str(err)
        try:
            model_params(candidate)
        except ValueError as err:
            return str(err)
        return None

    def _on_pre_set_parameters(self, parameters: list[Parameter]) -> list[Parameter]:
        # Runs before rclpy's own type and range checks, so every rejection is warned and counted.
        error = self._validate(parameters)
        if error is not None:
            self._reject_parameter(f"{error}; nothing changed")
        return parameters

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        error = self._validate(parameters)
        return SetParametersResult(successful=error is None, reason=error or "")

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        # The run applies model changes at the next block boundary of simulated time, each as a
        # PARAMETERS_CHANGED (COMMAND_APPLIED for belt_speed/normal_load) event.
        changed = {p.name: p.value for p in parameters if p.name in PARAM_SPECS}
        self._values.update(changed)
        for name, value in changed.items():
            if name in RUN_PARAMETERS:
                self.sim.command(name, value, source="parameter")
        if "omega" in changed or "sample_rate" in changed:
            self._pacer.set_sample_period(self._sample_period_ns())
        if "real_time_factor" in changed:
            now = time.monotonic_ns()
            self._pacer.set_real_time_factor(changed["real_time_factor"], now, self.sim.t_ns)
            self._set_tick_period()
            self._anchor(now)
        if "publish_clock" in changed:
            if changed["publish_clock"]:
                self._start_clock()
            elif self._clock_pub is not None:
                self.destroy_publisher(self._clock_pub)
                self._clock_pub = None
        if "record" in changed:
            if changed["record"] and self._recorder is None:
                self._start_recording()
            elif not changed["record"]:
                self._stop_recording()
                self._publish_held(0.0)  # the closed recorder wrote them
        if self._paused:
            self._publish_output(self.sim.flush())
        self.get_logger().info(f"parameters set: {changed} (the run applies them at t = "
                               f"{self.sim.frontier_ns / NS_PER_S:.9f} s)")

    def _sample_period_ns(self) -> int:
        return max(1, round(NS_PER_S / self._values["sample_rate"]))

    # -- recording --------------------------------------------------------------------------

    def _bag_folder(self) -> Path:
        name = self._values["bag_name"] or f"bistable_sim_{datetime.datetime.now():%Y%m%d_%H%M%S}"
        folder = Path(self._values["bag_dir"]) / name
        suffix = 1
        while folder.exists():
            folder = Path(self._values["bag_dir"]) / f"{name}_{suffix}"
            suffix += 1
        return folder

    def _recorded_topics(self) -> list[tuple[str, str, QoSProfile]]:
        topics = [
            (self._state_pub.topic_name, schemas.SLIDER_STATE, STATE_QOS),
            (self._event_pub.topic_name, schemas.STICK_SLIP_EVENT, EVENT_QOS),
            (self._diag_pub.topic_name, schemas.DIAGNOSTIC_ARRAY, DEFAULT_QOS),
            (self._params_pub.topic_name, schemas.RUN_PARAMETERS, run_parameters.QOS),
        ]
        topics += [(sub.topic_name, schemas.FLOAT64, COMMAND_QOS) for sub in self._command_subs.values()]
        if self._clock_pub is not None:
            topics.append((self._clock_pub.topic_name, schemas.CLOCK, DEFAULT_QOS))
        return topics

    def _start_recording(self) -> None:
        folder = self._bag_folder()
        custom = params_custom_data(
            {name: self.get_parameter(name).value for name in PARAM_SPECS}, __version__)
        if self.scenario is not None:
            custom["bistable_sim.scenario"] = Path(self.scenario.path).name
        try:
            recorder = BagRecorder(folder, custom_data=custom, chunk_size=RECORDING_CHUNK_BYTES,
                                   max_queued_bytes=round(self._values["recording_queue_mib"] * 2**20),
                                   max_unflushed_ns=round(self._values["recording_queue_s"] * NS_PER_S),
                                   producer_writes=True)
            for topic, msgtype, qos in self._recorded_topics():
                recorder.add_topic(topic, msgtype, qos_profile=_qos_yaml(qos))
        except (BagError, OSError) as err:
            self.get_logger().error(f"cannot record to {folder}: {err}; running without recording")
            self._recorder_final = {"path": str(folder), "errors": 1, "last_error": str(err)}
            return
        self._recorder = recorder
        self._malformed_topics = set()
        self._recording_failure_reported = False
        self.get_logger().info(f"recording to {folder}")
        print(f"bistable_sim: recording to {folder}", flush=True)

    def _stop_recording(self) -> None:
        if self._recorder is None:
            return
        status = self._recorder.close()
        self._recorder_final = status
        self._recorder = None
        self.get_logger().info(
            f"bag closed: {status['messages_written']} messages in {status['path']}, "
            f"{status['messages_dropped']} dropped, {status['errors']} errors")

    def _record(self, topic: str, data: bytes, log_time_ns: int) -> None:
        if self._recorder is not None:
            self._recorder.write(topic, data, log_time_ns)
        if self._view is not None:
            self._view.log(topic, data, log_time_ns)

    # -- the Foxglove live view and the parameter topic ---------------------------------------

    def _start_view(self) -> FoxgloveView | None:
        """Start the Foxglove live view if ``foxglove_port`` is set; a failure is logged, the node runs on."""
        port = self._values["foxglove_port"]
        if not port:
            return None
        try:
            address = check_address(self._values["foxglove_address"])
            view = FoxgloveView([(topic, msgtype) for topic, msgtype, _ in self._recorded_topics()],
                                port=port, address=address, name=self.get_fully_qualified_name())
        except (FoxgloveError, ValueError) as err:
            self.get_logger().error(f"no Foxglove live view: {err}")
            return None
        self.get_logger().info(f"Foxglove live view on ws://{address}:{view.port}")
        return view

    def _publish_parameters(self, stamp_ns: int) -> None:
        """Publish (latched) and record the whole parameter set in effect at ``stamp_ns``."""
        msg = run_parameters.run_parameters_message(self._values, self.sim.params, version=__version__,
                                                    segment=self.sim.segment, stamp_ns=stamp_ns)
        self._publish_message(self._params_pub, msg, stamp_ns)

    def _record_malformed(self, topic: str, data: bytes) -> None:
        """Keep a malformed command payload on ``<topic>/malformed`` as ``std_msgs/UInt8MultiArray`` (if enabled)."""
        if self._recorder is None or not self._values["record_malformed"]:
            return
        raw_topic = f"{topic}/malformed"
        store = schemas.shared_typestore()
        try:
            if raw_topic not in self._malformed_topics:
                self._recorder.add_topic(raw_topic, MALFORMED_TYPE, qos_profile=_qos_yaml(COMMAND_QOS))
                self._malformed_topics.add(raw_topic)
            array = store.types[MALFORMED_TYPE]
            layout = store.types["std_msgs/msg/MultiArrayLayout"]
            payload = store.serialize_cdr(array(layout=layout(dim=[], data_offset=0),
                                                data=np.frombuffer(bytes(data), dtype=np.uint8)), MALFORMED_TYPE)
        except (BagError, ValueError, TypeError) as err:
            self.get_logger().warning(f"cannot keep a malformed payload on {raw_topic}: {err}",
                                      throttle_duration_sec=5.0)
            return
        self._recorder.write(raw_topic, bytes(payload), self.sim.t_ns)

    def _start_clock(self) -> None:
        if self._clock_pub is None:
            self._clock_pub = self.create_publisher(Clock, "/clock", DEFAULT_QOS)
            self._clock_topic = self._clock_pub.topic_name
            if self._recorder is not None:
                self._recorder.add_topic(self._clock_topic, schemas.CLOCK,
                                         qos_profile=_qos_yaml(DEFAULT_QOS))

    # -- messages out -----------------------------------------------------------------------

    def _publish_output(self, out: Output) -> None:
        """
        Publish and record what the run produced, in stamp order (``sim.records.encode_output``).

        Held outputs go first (``_publish_held``, waiting ``RECORDER_WAIT_S`` for the file);
        if one is still held, so is this one, queued in the recorder behind it.
        """
        self._publish_held(RECORDER_WAIT_S)
        if not out:
            return
        encoded = encode_output(out.states, out.events, out.payloads, out.size)
        if self._held and self._recorder is not None:
            self._record_encoded(encoded)
            self._held.append((out, encoded, self._recorder.mark()))
            return
        self._send(out, encoded, record=True)

    def _publish_held(self, timeout_s: float, *, keep: int = 0) -> tuple[int | None, int]:
        """
        Publish the held outputs (``_advance_with_backpressure``) the file has, oldest first, all but the last ``keep``.

        For one the file does not have yet, waits at most ``timeout_s`` (``BagRecorder.sync``);
        still lacking it, it stays held with those after it. Returns the newest stamp and the
        number of events published (None, 0 for none).
        """
        recorder, held = self._recorder, self._held
        newest, events = None, 0
        while len(held) > keep:
            out, encoded, mark = held[0]
            if recorder is not None and not recorder.in_file(mark) and not recorder.sync(timeout_s):
                break
            held.popleft()
            self._send(out, encoded, record=False)
            if len(out.states):
                newest = self._published_ns
            events += len(out.events)
        return newest, events

    def _send(self, out: Output, encoded: EncodedOutput, *, record: bool) -> None:
        """
        Publish ``encoded`` (``out`` encoded), and with ``record`` then hand the same bytes to the recorder.

        The states are one buffer; each payload published is a slice of it and the recorder
        gets the same bytes in one item (``BagRecorder.write_interleaved``). States and events
        are published through their publishers' handles (``publish_raw``, what
        ``Publisher.publish`` does with bytes) inside one guard of each handle, in the order of
        ``encoded.events``. Everything is published before anything is handed on
        (``_sent_wall_ns``: the instant the last went out).
        """
        buffer, size, stamps = encoded.states, encoded.size, encoded.stamps_ns
        view, handle, event_handle = self._view, self._state_pub.handle, self._event_pub.handle
        # the payloads as bytes, one per state (numpy's tolist of void items: a fifth of slicing's cost)
        payloads = np.frombuffer(buffer, dtype=f"V{size}").tolist() if buffer else []
        publish, publish_event = handle.publish_raw, event_handle.publish_raw
        with handle, event_handle:
            lo = 0
            for position, payload, _stamp in encoded.events:
                if position > lo:
                    collections.deque(map(publish, payloads[lo:position]), maxlen=0)
                    lo = position
                publish_event(payload)
            if len(payloads) > lo:
                collections.deque(map(publish, payloads[lo:] if lo else payloads), maxlen=0)
        self._sent_wall_ns = time.monotonic_ns()
        if record and self._recorder is not None:
            self._record_encoded(encoded)
        if view is not None:
            state_topic, event_topic = self._state_topic, self._event_topic
            for lo, hi, payload, stamp in encoded.pieces():
                if payload is not None:
                    view.log(event_topic, payload, stamp)
                    continue
                for payload, stamp in zip(payloads[lo:hi], stamps[lo:hi].tolist(), strict=True):
                    view.log(state_topic, payload, stamp)
        self._published_states += len(out.states)
        self._published_events += len(out.events)
        if len(out.states):
            self._published_ns = int(stamps[-1])
        if out.events:
            changes = [e.stamp_ns for e in out.events if e.kind in _PARAMETER_KINDS]
            if changes:
                self._publish_parameters(max(changes))
        if self.sim.halted and not self._halt_reported:
            self._halt_reported = True
            self.get_logger().error(f"integrator: {self.sim.message}")

    def _record_encoded(self, encoded: EncodedOutput) -> None:
        """Queue ``encoded`` in the recorder as one item (``BagRecorder.write_interleaved``; before it is published: ``_advance_with_backpressure``)."""
        self._recorder.write_interleaved(self._state_topic, encoded.states, encoded.size, encoded.stamps_ns,
                                         self._event_topic, encoded.events)

    def _publish_message(self, publisher: Any, msg: Any, stamp: int) -> None:
        data = serialize_message(msg)
        publisher.publish(data)
        self._record(publisher.topic_name, data, stamp)

    # -- the tick ---------------------------------------------------------------------------

    def run_due_tick(self) -> float:
        """
        Run the tick if it is due (``paced_by_caller``); return the seconds until the next one is due.

        Ticks are due every ``TICK_PERIOD_S`` (longer beyond ``FAST_FACTOR``) on the steady clock from the anchor of the pacing
        (start, resume, factor change), so at real time each is due when a sample is: a caller
        that waits that long (e.g. ``spin_once(timeout_sec=...)``) runs it on time.
        """
        now = time.monotonic_ns()
        if now >= self._next_tick_ns:
            self.ticks += 1
            # the next tick a period on; one that is already due (this one ran late or long) runs
            # at once, and the ticks after it fall on the same phase again
            self._next_tick_ns += self._tick_period_ns
            self._on_tick()
            now = time.monotonic_ns()
            if self._next_tick_ns <= now:
                period = self._tick_period_ns
                self._next_tick_ns += (now - self._next_tick_ns) // period * period
        return max(0.0, (self._next_tick_ns - now) / NS_PER_S)

    def _set_tick_period(self) -> None:
        """
        Set the tick period for the real-time factor (``FAST_FACTOR``; ``run_due_tick`` only) and the pacer's budget with it.

        A tick may compute for two periods (at least ``TICK_BUDGET_S``), so that one keeping pace
        is never cut short by the budget.
        """
        factor = self._pacer.real_time_factor
        period = TICK_PERIOD_NS
        if self._paced_by_caller and factor > FAST_FACTOR:
            period = min(round(MAX_TICK_PERIOD_S * NS_PER_S), round(TICK_PERIOD_NS * factor / FAST_FACTOR))
        self._tick_period_ns = period
        self._pacer.tick_budget_ns = max(round(TICK_BUDGET_S * NS_PER_S), 2 * period)

    def start_pacing(self) -> None:
        """Anchor the pacing at this instant (``main``, just before its first tick): the ticks start from here."""
        now = time.monotonic_ns()
        self._anchor(now)
        self._diag_wall_ns = now

    def _anchor(self, wall_ns: int) -> None:
        """Anchor the pacing at ``wall_ns`` and the ticks with it (a tick a period later, on the sample grid)."""
        self._pacer.anchor(wall_ns, self.sim.t_ns)
        self._next_tick_ns = wall_ns + self._tick_period_ns
        if self._tick_timer is not None:
            self._tick_timer.reset()

    def _on_tick(self) -> None:
        start = time.monotonic_ns()
        if self._paused or self.done:
            if self._held and not self.done:  # held at the pause for a file that was slow to take them
                self._publish_held(0.0)
            return
        self._last_tick_ns = start
        was = self.sim.t_ns
        target = self._pacer.target(start, was)
        if target <= was and not self._held:
            return
        newest, events = self._advance_with_backpressure(target, start)
        if self.sim.status != hybrid.STATUS_OK and self.sim.message:
            self.get_logger().warning(f"integrator: {self.sim.message}", throttle_duration_sec=5.0)
        # /clock never runs ahead of the states published (a tick's output may be held for the file)
        clock_ns = self.sim.t_ns if not self._held else self._published_ns
        if self._clock_pub is not None and clock_ns > self._clock_ns:
            self._clock_ns = clock_ns
            data = cdr.encode_time(clock_ns)  # = serialize_message(Clock(clock=ros_time(clock_ns)))
            self._clock_pub.publish(data)
            self._record(self._clock_topic, data, clock_ns)
        end = time.monotonic_ns()
        lateness = self._pacer.record_tick(
            start_wall_ns=start, end_wall_ns=end, sim_advanced_ns=self.sim.t_ns - was,
            newest_sample_ns=newest, events=events, published_wall_ns=self._sent_wall_ns if newest is not None else None)
        self._lateness.append(lateness)
        if end - self._diag_wall_ns >= DIAGNOSTICS_PERIOD_S * NS_PER_S:
            self._on_diagnostics()
        if self._recorder is not None and not self._held:
            self._recorder.write_queued()  # held: the recorder's thread is writing them
        if self.sim.finished and self._values["exit_at_end"]:
            self.done = True
            self.get_logger().info(f"scenario finished at t = {self.sim.t_ns / NS_PER_S:.9f} s: stopping")

    def _advance_with_backpressure(self, target: int, start_wall_ns: int) -> tuple[int | None, int]:
        """
        Advance the run towards ``target`` and publish; return the newest sample's stamp and the event count published.

        Without recording: in one piece. With recording, nothing is published that the file
        could lose beyond ``recording_queue_s`` of simulated time (what a SIGKILL may lose), and
        the run never outruns the recorder's bounded queue (the backpressure; nothing dropped).
        A tick shorter than half that bound publishes, then queues its messages; the tick has
        them written after it (``BagRecorder.write_queued``, in this thread: no hand-over to the
        recorder's thread, whose wake-ups would contend for the GIL with the next tick). A
        longer one (faster than real time) queues its messages and holds them: the recorder's
        thread writes and flushes them while this thread publishes the previous tick's output,
        which the file has by then (``BagRecorder.in_file``; else ``sync``, waiting at most
        ``RECORDER_WAIT_S``). So the writing, most of it compression and file I/O outside the
        GIL, runs beside the publishing, and each tick's output goes out with the next tick.
        When the recorder has no room, or the file not a held output a short tick must publish
        first, after ``RECORDER_WAIT_S`` the tick ends there (counted in
        ``recording_backpressure_waits``) and the run stands.
        """
        recorder = self._recorder
        if recorder is None:
            out = self.sim.advance_to(target)
            self._publish_output(out)
            return (int(out.states["stamp_ns"][-1]) if len(out.states) else None), len(out.events)
        piece = max(1, round(self._values["recording_queue_s"] * NS_PER_S) // 2)
        short = target - self.sim.t_ns < piece
        if target <= self.sim.t_ns or short:
            newest, events = self._publish_held(RECORDER_WAIT_S)
            if self._held:
                self._backpressure_waits += 1
                return newest, events
            if target <= self.sim.t_ns:
                return newest, events
        if not recorder.has_room() and not recorder.wait_for_room(RECORDER_WAIT_S):
            self._backpressure_waits += 1
            return self._publish_held(0.0)
        out = self.sim.advance_to(target)
        if short:
            self._publish_output(out)
            return (int(out.states["stamp_ns"][-1]) if len(out.states) else None), len(out.events)
        keep = 0
        if out:
            encoded = encode_output(out.states, out.events, out.payloads, out.size)
            self._record_encoded(encoded)
            self._held.append((out, encoded, recorder.mark()))
            recorder.wake()
            keep = 1
        newest, events = self._publish_held(RECORDER_WAIT_S, keep=keep)
        if len(self._held) > keep:
            self._backpressure_waits += 1
        return newest, events

    # -- commands and services --------------------------------------------------------------

    def _on_command(self, name: str, data: bytes) -> None:
        topic = self._command_subs[name].topic_name
        try:
            # Valid means readable by both rclpy and rosbags (what reads the bag afterwards).
            value = deserialize_message(data, Float64).data
            schemas.shared_typestore().deserialize_cdr(bytes(data), schemas.FLOAT64)
        except Exception as err:  # a malformed payload is as much bad input as a bad value
            reason = f"malformed payload of {len(data)} bytes ({type(err).__name__}: {' '.join(str(err).split())})"
            self._malformed_commands += 1
            self._record_malformed(topic, data)
            self.sim.reject(name, float("nan"), reason)
        else:
            # Only valid messages are recorded under std_msgs/Float64.
            self._record(topic, data, self.sim.t_ns)
            reason = self.sim.command(name, value)
        if reason is None:
            self.get_logger().info(f"command {name} = {value!r}: applies at t = "
                                   f"{self.sim.frontier_ns / NS_PER_S:.9f} s")
        else:
            self._rejected_commands += 1
            current = getattr(self.sim.params, COMMANDED[name])
            message = f"rejected command on {topic}: {reason}; {name} stays {current!r}"
            if self._rejected_commands <= UNTHROTTLED_REJECTIONS:
                self.get_logger().warning(message)
            else:  # a flood of bad commands must not turn into a flood of log lines
                self.get_logger().warning(f"{message} ({self._rejected_commands} rejected so far)",
                                          throttle_duration_sec=5.0)
        if self._paused:
            self._publish_output(self.sim.flush())

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        halted = self.sim.halted
        t_ns = self.sim.frontier_ns
        self.sim.reset()
        if halted:  # it stood still: pace from where it stands
            self._anchor(time.monotonic_ns())
        if self._paused or halted:
            self._publish_output(self.sim.flush())
        response.success = True
        response.message = (f"reset to z={self._values['z0']!r}, z_dot={self._values['z_dot0']!r} at "
                            f"t={t_ns / NS_PER_S:.9f} s: segment {self.sim.segment + (0 if self._paused or halted else 1)}")
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        if request.data != self._paused:
            self._paused = request.data
            if self._paused:
                self._publish_output(self.sim.flush())
            else:
                self._anchor(time.monotonic_ns())
        response.success = True
        response.message = f"{'paused' if self._paused else 'running'} at t={self.sim.t_ns / NS_PER_S:.9f} s"
        self.get_logger().info(response.message)
        return response

    # -- diagnostics ------------------------------------------------------------------------

    def _on_diagnostics_timer(self) -> None:
        """Publish diagnostics when due and no tick has run for a while (paused, finished, halted)."""
        now = time.monotonic_ns()
        if now - self._diag_wall_ns >= DIAGNOSTICS_PERIOD_S * NS_PER_S and now - self._last_tick_ns > 2 * self._tick_period_ns:
            self._on_diagnostics()

    def _on_diagnostics(self) -> None:
        now = time.monotonic_ns()
        window = self._pacer.take_window(now - self._diag_wall_ns)
        self._diag_wall_ns = now
        wall_s = max(window.wall_ns, 1) / NS_PER_S
        lateness = np.array(self._lateness, dtype=np.float64) / 1e6
        self._lateness.clear()
        rtf = self._pacer.real_time_factor
        achieved = window.sim_ns / max(window.wall_ns, 1)
        lag_s = self._pacer.lag_ns / NS_PER_S
        sim = self.sim
        status = INTEGRATOR_ERROR if sim.halted and sim.status == INTEGRATOR_ERROR else sim.status
        problems = []
        if not self._paused and not sim.halted and not sim.finished and rtf > 0.0 and lag_s > LAG_WARN_S:
            problems.append(f"falling behind the wall clock by {lag_s:.3f} s")
        if sim.halted or sim.status != hybrid.STATUS_OK:
            problems.append(f"integrator: {sim.message}")
        rec = self.recording_status()
        if rec.get("errors"):
            problems.append(f"recording: {rec.get('last_error', '')}")
        if rec.get("messages_dropped"):
            problems.append(f"recording dropped {rec['messages_dropped']} messages")
        recording_failed = bool(rec.get("write_failed") or rec.get("messages_dropped"))
        if recording_failed and not self._recording_failure_reported:
            self._report_recording_failure(rec)
        values = {
            "real_time_factor_target": f"{rtf:g}",
            "real_time_factor_achieved": f"{achieved:.4f}",
            "lag_s": f"{lag_s:.6f}",
            "tick_lateness_mean_ms": f"{lateness.mean() if lateness.size else 0.0:.3f}",
            "tick_lateness_max_ms": f"{lateness.max() if lateness.size else 0.0:.3f}",
            "tick_lateness_p50_ms": f"{np.percentile(lateness, 50) if lateness.size else 0.0:.3f}",
            "tick_lateness_p99_ms": f"{np.percentile(lateness, 99) if lateness.size else 0.0:.3f}",
            "ticks": str(window.ticks),
            "tick_compute_mean_ms": f"{window.compute_ns / max(window.ticks, 1) / 1e6:.3f}",
            "events_per_second": f"{window.events / wall_s:.3f}",
            "states_published": str(self._published_states),
            "events_published": str(self._published_events),
            "rejected_commands": str(self._rejected_commands),
            "rejected_parameters": str(self._rejected_parameters),
            "paused": str(self._paused).lower(),
            "segment": str(sim.segment),
            "sim_time_s": f"{sim.t_ns / NS_PER_S:.9f}",
            "tau": repr(sim.state.tau),
            "phase": sim.state.phase.name,
            "belt_speed": repr(sim.params.V),
            "normal_load": repr(sim.params.n),
            "integrator_status": status,
            "scenario": self.scenario.name if self.scenario else "",
            "scenario_finished": str(sim.finished).lower(),
            "recording": "on" if self._recorder is not None else "off",
            "recording_path": str(rec.get("path", "")),
            "recording_messages_written": str(rec.get("messages_written", 0)),
            "recording_messages_queued": str(rec.get("messages_queued", 0)),
            "recording_messages_dropped": str(rec.get("messages_dropped", 0)),
            "recording_errors": str(rec.get("errors", 0)),
            "recording_bytes_queued": str(rec.get("bytes_queued", 0)),
            "recording_write_failed": str(bool(rec.get("write_failed"))).lower(),
            "recording_backpressure_waits": str(self._backpressure_waits),
            "malformed_commands": str(self._malformed_commands),
            "foxglove": "off" if self._view is None else f"ws://{self._view.address}:{self._view.port}",
        }
        diag = DiagnosticStatus(
            level=(DiagnosticStatus.ERROR if sim.halted or recording_failed
                   else DiagnosticStatus.WARN if problems else DiagnosticStatus.OK),
            name=DIAGNOSTIC_NAME,
            message="; ".join(problems) if problems else "running" if not self._paused else "paused",
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(header=Header(stamp=ros_time(sim.t_ns), frame_id=""), status=[diag])
        self._publish_message(self._diag_pub, msg, sim.t_ns)
        if problems and not self._paused:
            self.get_logger().warning("; ".join(problems), throttle_duration_sec=10.0)

    def _report_recording_failure(self, rec: dict[str, Any]) -> None:
        """
        Make a recording failure (the file cannot be written: messages dropped) an event, once per bag.

        A ``KIND_STATUS`` event with ``command`` "recording failed: <why>" and ``value`` the messages
        dropped so far goes out on ``events`` and to the recorder (into the bag if the device
        takes it again); the diagnostics turn ERROR and the log says it.
        """
        self._recording_failure_reported = True
        s, p = self.sim.state, self.sim.params
        record = instant_record(
            EventKind.STATUS, stamp_ns=self.sim.t_ns, segment=self.sim.segment, tau=s.tau, z=s.z, z_dot=s.z_dot,
            contact_force=contact_force(s.z, s.z_dot, p), phase_before=s.phase, phase_after=s.phase, params=p,
            command=f"recording failed: {rec.get('last_error', '')}"[:200],
            value=float(rec.get("messages_dropped", 0)))
        self._publish_output(Output(events=[record]))
        self.get_logger().error(f"recording failed: {rec.get('last_error', '')}; "
                                f"{rec.get('messages_dropped', 0)} messages dropped so far")

    def recording_status(self) -> dict[str, Any]:
        """Return the recorder's status (or the last one's final status, or {} when never recording)."""
        if self._recorder is not None:
            return self._recorder.status()
        return dict(self._recorder_final or {})

    def close(self) -> None:
        """
        Finish a normal stop: let subscribers acknowledge what was sent, then close the bag.

        Closing the bag writes metadata.yaml with the true counts; call this once spinning stopped.
        """
        self._publish_held(ACK_TIMEOUT_S)
        if self._held:
            self.get_logger().error(f"{sum(len(out.states) for out, _, _ in self._held)} states not published: "
                                    f"the recorder did not put them into the file within {ACK_TIMEOUT_S} s")
        for publisher in (self._state_pub, self._event_pub, self._diag_pub):
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        self._stop_recording()
        if self._view is not None:
            self._view.close()
            self._view = None


# Events after which the parameters in effect changed: the parameter topic is published again.
_PARAMETER_KINDS = frozenset({int(hybrid.EventKind.COMMAND_APPLIED), int(hybrid.EventKind.RESET),
                              int(hybrid.EventKind.PARAMETERS_CHANGED)})


def _qos_yaml(qos: QoSProfile) -> str:
    return qos_profile_yaml(
        history="keep_last" if qos.history == HistoryPolicy.KEEP_LAST else "keep_all",
        depth=qos.depth,
        reliability="reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
        durability="transient_local" if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
    )


def _parser() -> argparse.ArgumentParser:
    lines = [f"  {name} (default {spec.default!r}{', in ' + spec.interval() if isinstance(spec.default, float) else ''}"
             f"): {spec.description}" for name, spec in PARAM_SPECS.items()]
    return argparse.ArgumentParser(
        prog="sim_node",
        description=__doc__.strip().splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="ROS parameters (--ros-args -p NAME:=VALUE or --params-file FILE):\n" + "\n".join(lines)
        + "\n\nPublishes state (bistable_sim_msgs/SliderState), events (StickSlipEvent), /clock,"
        " diagnostics;\nsubscribes cmd/belt_speed and cmd/normal_load (std_msgs/Float64, see send_command);"
        "\nservices reset (std_srvs/Trigger) and pause (std_srvs/SetBool)."
        "\n\nexample: sim_node --ros-args --params-file config/default.yaml -p real_time_factor:=10.0"
        "\n         sim_node --ros-args -p scenario:=config/scenarios/paper_regimes.yaml -p exit_at_end:=true"
        "\n\nSIGINT and SIGTERM finish the current step and close the bag (metadata.yaml with the true"
        " counts).",
    )


def _executor() -> Any:
    """
    Return the executor main() spins: rclpy's EventsExecutor, or with ``BISTABLE_SIM_EXECUTOR=single`` the SingleThreadedExecutor.

    The same callbacks in the same thread (the loop's), one at a time, but an event-driven
    ``spin_once``: rclpy's SingleThreadedExecutor builds its wait set in Python on every call
    (~0.2 ms of CPU with this node's entities hot, ~0.6 ms between real-time ticks, one call per
    tick), the EventsExecutor (rclpy >= 9, experimental) ~0.02-0.08 ms.
    """
    if os.environ.get("BISTABLE_SIM_EXECUTOR") == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental.events_executor import EventsExecutor

    return EventsExecutor()


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; ``args`` are the command line (default ``sys.argv``)."""
    argv = list(sys.argv if args is None else args)
    _parser().parse_args(remove_ros_args(args=argv)[1:])
    stop = []

    def request_stop(signum: int, _frame: object) -> None:
        # Only a flag: the step in progress completes and the bag is closed by the main loop. A
        # second signal gets the default behaviour (the bag is then left for recover_bag).
        stop.append(signum)
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    try:
        try:
            node = SimNode(paced_by_caller=True)
        except ScenarioError as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
        executor = _executor()
        executor.add_node(node)
        # What start-up made (rclpy, the kernel, schemas) stays: the collector no longer walks it
        # on every full collection (a pause of milliseconds in the real-time loop otherwise).
        gc.collect()
        gc.freeze()
        # Pacing starts now, not when the node was made: what came between (the executor, the
        # collection above) would otherwise be lag that the first ticks catch up in a burst.
        node.start_pacing()
        served = node.ticks
        while not stop and not node.done and rclpy.ok():
            # Ticks on their deadline; commands, services and parameters in between, once after
            # each tick at least. The executor waits until SPIN_MARGIN_S before the deadline (its
            # own work around the wait takes a good part of a millisecond), time.sleep the rest.
            wait = node.run_due_tick()
            if wait > SPIN_MARGIN_S or served != node.ticks:
                served = node.ticks
                executor.spin_once(timeout_sec=min(max(0.0, wait - SPIN_MARGIN_S), 0.05))
            else:
                time.sleep(wait)
    finally:
        if node is not None:
            node.close()
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
