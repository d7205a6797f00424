"""
The generated bistable_sim_msgs types: fields and constants as in the .msg files, and DDS transport.

The cross-process test starts a publisher in a second interpreter (this venv's python, with the
test's ROS_DOMAIN_ID and loopback discovery inherited from conftest) and receives its
SliderState messages in a node of this process, on its own Context.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions

from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase

pytestmark = pytest.mark.ros

MSG_DIR = Path(__file__).resolve().parents[2] / "msg_schemas" / "msg"

# The one definition of the values the publisher sends for message number k; run in both
# processes, so the receiver knows exactly what to expect.
FIELDS_SOURCE = '''
import math

SEGMENT_BASE = 4_000_000_000  # close to the uint32 limit, to catch a narrowed type


def fields(k):
    stick = k % 2 == 1
    return {
        "segment": SEGMENT_BASE + k,
        "tau": 0.125 * k + 1.0 / 3.0,
        "z": -1.5 + 1e-9 * k,
        "z_dot": math.pi,
        "x": 2.5e-4 * k,
        "x_dot": -1.0e300,
        "contact_force": 0.7071067811865476,
        "friction_force": -5e-324,
        "friction_coefficient": 0.3 if stick else 0.2,
        "belt_speed": 1.2,
        "normal_load": 0.05 * (k + 1),
        "phase": 1 if stick else 2,
        "stick": stick,
    }
'''

PUBLISHER_SOURCE = (
    FIELDS_SOURCE
    + '''
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy

from bistable_sim_msgs.msg import SliderState


def main():
    topic, lifetime = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("interfaces_test_publisher")
    publisher = node.create_publisher(
        SliderState, topic, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    )
    count = 0

    def publish():
        nonlocal count
        msg = SliderState()
        msg.header.stamp.sec = count
        msg.header.stamp.nanosec = 999_999_999
        msg.header.frame_id = "belt"
        for name, value in fields(count).items():
            setattr(msg, name, value)
        publisher.publish(msg)
        count += 1

    node.create_timer(0.02, publish)
    end = time.monotonic() + lifetime
    try:
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    print(f"published {count}")


main()
'''
)

EXPECTED_FIELDS: dict = {}
exec(compile(FIELDS_SOURCE, "<fields>", "exec"), EXPECTED_FIELDS)

RECEIVE_TIMEOUT_S = 30.0
MESSAGES_WANTED = 5


def parse_msg(path: Path) -> tuple[list[tuple[str, str]], dict[str, int]]:
    """Return the ``(type, name)`` fields and the integer constants of a .msg file."""
    fields: list[tuple[str, str]] = []
    constants: dict[str, int] = {}
    for raw in path.read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        constant = re.fullmatch(r"\w+\s+([A-Z_][A-Z0-9_]*)\s*=\s*(\S+)", line)
        if constant:
            constants[constant.group(1)] = int(constant.group(2))
            continue
        type_name, name = line.split()
        fields.append((type_name, name))
    return fields, constants


def generated_type_name(msg_type: str) -> str:
    """Map a .msg field type to the name rosidl's ``get_fields_and_field_types`` reports."""
    return {"float64": "double", "float32": "float", "bool": "boolean", "byte": "octet"}.get(msg_type, msg_type)


@pytest.mark.parametrize("msg_class", [SliderState, StickSlipEvent], ids=lambda c: c.__name__)
def test_generated_type_matches_msg_file(msg_class: type) -> None:
    fields, constants = parse_msg(MSG_DIR / f"{msg_class.__name__}.msg")
    generated = msg_class.get_fields_and_field_types()
    assert list(generated) == [name for _, name in fields]
    for msg_type, name in fields:
        assert generated[name] == generated_type_name(msg_type), name
    assert constants, "the .msg file defines its constants"
    for name, value in constants.items():
        assert getattr(msg_class, name) == value, name


def test_phase_constants_equal_core_phase() -> None:
    assert SliderState.PHASE_SLIP == Phase.SLIP
    assert SliderState.PHASE_STICK == Phase.STICK
    assert SliderState.PHASE_OVERSHOOT == Phase.OVERSHOOT
    assert SliderState.PHASE_DETACHED == Phase.DETACHED
    _, constants = parse_msg(MSG_DIR / "SliderState.msg")
    assert {name.removeprefix("PHASE_") for name in constants} == {p.name for p in Phase}


def test_stick_slip_event_constants_and_round_trip() -> None:
    assert StickSlipEvent.KIND_STICK_ONSET == 0
    assert StickSlipEvent.KIND_STICK_TO_SLIP == 1
    assert StickSlipEvent.KIND_OVERSHOOT_START == 2
    assert StickSlipEvent.KIND_OVERSHOOT_END == 3
    assert StickSlipEvent.KIND_DETACHMENT == 4
    assert StickSlipEvent.KIND_CONTACT_REGAINED == 5
    assert StickSlipEvent.KIND_COMMAND_APPLIED == 6
    assert StickSlipEvent.KIND_RESET == 7
    assert StickSlipEvent.KIND_STATUS == 8
    assert [kind.name for kind in EventKind] == [
        name.removeprefix("KIND_") for name in parse_msg(MSG_DIR / "StickSlipEvent.msg")[1]
    ]
    for kind in EventKind:
        assert getattr(StickSlipEvent, f"KIND_{kind.name}") == kind.value

    event = StickSlipEvent(
        segment=7,
        kind=StickSlipEvent.KIND_COMMAND_APPLIED,
        tau=12.5,
        z=-0.25,
        z_dot=1.2,
        contact_force=0.4,
        phase_before=SliderState.PHASE_STICK,
        phase_after=SliderState.PHASE_SLIP,
        belt_speed=1.5,
        normal_load=0.1,
        command="belt_speed",
        value=1.5,
    )
    event.header.stamp.sec = 3
    event.header.frame_id = "belt"
    back = deserialize_message(serialize_message(event), StickSlipEvent)
    assert back == event
    assert back.command == "belt_speed"
    assert back.kind == StickSlipEvent.KIND_COMMAND_APPLIED


@pytest.fixture
def ros_context() -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def publisher_process(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str], str, Path]]:
    topic = f"/test_interfaces/state_{uuid.uuid4().hex[:12]}"
    log = tmp_path / "publisher.log"
    with log.open("w") as out:
        process = subprocess.Popen(
            [sys.executable, "-c", PUBLISHER_SOURCE, topic, str(RECEIVE_TIMEOUT_S + 30.0)],
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
            env=os.environ.copy(),
        )
    try:
        yield process, topic, log
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)


def test_slider_state_crosses_processes(
    ros_context: Context, publisher_process: tuple[subprocess.Popen[str], str, Path]
) -> None:
    process, topic, log = publisher_process
    node = rclpy.create_node("interfaces_test_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received: list[SliderState] = []
    node.create_subscription(
        SliderState,
        topic,
        received.append,
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
    )
    try:
        deadline = time.monotonic() + RECEIVE_TIMEOUT_S
        while len(received) < MESSAGES_WANTED and time.monotonic() < deadline:
            assert process.poll() is None, f"publisher exited early:\n{log.read_text()}"
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()

    assert len(received) >= MESSAGES_WANTED, (
        f"received {len(received)} of {MESSAGES_WANTED} messages in {RECEIVE_TIMEOUT_S} s on {topic}"
    )
    base = EXPECTED_FIELDS["SEGMENT_BASE"]
    numbers = [msg.segment - base for msg in received]
    assert numbers == list(range(numbers[0], numbers[0] + len(numbers))), "reliable, in order"
    for msg in received:
        k = msg.segment - base
        assert isinstance(msg, SliderState)
        assert msg.header.stamp.sec == k
        assert msg.header.stamp.nanosec == 999_999_999
        assert msg.header.frame_id == "belt"
        for name, value in EXPECTED_FIELDS["fields"](k).items():
            got = getattr(msg, name)
            # float64 travels bit for bit; exact comparison is the point
            assert got == value, (name, got, value)
        assert (msg.phase == SliderState.PHASE_STICK) == msg.stick
        assert msg.phase in (msg.PHASE_STICK, msg.PHASE_OVERSHOOT)
