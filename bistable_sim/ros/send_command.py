"""
Send a command to a running bistable_sim node (there is no ``ros2 topic pub`` without a ROS distribution).

``send_command belt-speed 0.33`` and ``send_command normal-load 1.5`` publish on
``cmd/belt_speed``/``cmd/normal_load`` and wait until the node answers: COMMAND_APPLIED (the
command took effect) or COMMAND_REJECTED (refused, with the reason, e.g. NaN or out of range);
``reset``, ``pause`` and ``resume`` call the node's services. Exit code 0 on success, 1 with
``error: ...`` on a refusal, a timeout or a bad ``--timeout``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
from bistable_sim_msgs.msg import StickSlipEvent
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TOPICS = {"belt-speed": "belt_speed", "normal-load": "normal_load"}


class CommandError(Exception):
    """The command could not be delivered, was refused by the node, or was not confirmed in time."""


def _same_value(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


class CommandClient:
    """A short-lived node that talks to one sim node in ``namespace``."""

    def __init__(self, namespace: str, timeout: float, *, args: list[str] | None = None) -> None:
        self.timeout = timeout
        self.prefix = namespace.rstrip("/") + "/" if namespace not in ("", "/") else "/"
        if not self.prefix.startswith("/"):
            self.prefix = "/" + self.prefix
        self.context = Context()
        rclpy.init(args=args, context=self.context)
        self.node = Node("send_command", context=self.context, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], what: str) -> None:
        """Spin until ``done()``, at most ``timeout`` seconds (each step of a command has its own)."""
        deadline = time.monotonic() + self.timeout
        while not done():
            if time.monotonic() > deadline:
                raise CommandError(f"timed out after {self.timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def send(self, name: str, value: float) -> StickSlipEvent:
        """Publish a command and return the node's COMMAND_APPLIED event for it (``CommandError`` if rejected)."""
        topic = f"{self.prefix}cmd/{name}"
        answers: list[StickSlipEvent] = []

        def on_event(event: StickSlipEvent) -> None:
            if event.kind == StickSlipEvent.KIND_COMMAND_APPLIED and event.command == name and (
                    _same_value(event.value, value)):
                answers.append(event)
            elif event.kind == StickSlipEvent.KIND_COMMAND_REJECTED and event.command.startswith(f"{name}: ") and (
                    _same_value(event.value, value)):
                answers.append(event)

        events = self.node.create_subscription(StickSlipEvent, f"{self.prefix}events", on_event, QOS)
        publisher = self.node.create_publisher(Float64, topic, QOS)
        self.spin_until(lambda: publisher.get_subscription_count() > 0 and events.get_publisher_count() > 0,
                        f"the sim node on {topic} (is it running, in namespace {self.prefix!r}?)")
        publisher.publish(Float64(data=value))
        self.spin_until(lambda: bool(answers), f"the node's answer to {name} = {value!r}")
        answer = answers[0]
        if answer.kind == StickSlipEvent.KIND_COMMAND_REJECTED:
            raise CommandError(f"the node rejected {name} = {value!r}: {answer.command.removeprefix(name + ': ')}")
        return answer

    def call(self, srv_type: type, name: str, request: object) -> object:
        """Call a service of the sim node and return its response."""
        client = self.node.create_client(srv_type, f"{self.prefix}{name}")
        self.spin_until(client.service_is_ready, f"the service {self.prefix}{name}")
        future = client.call_async(request)
        self.spin_until(future.done, f"the response of {self.prefix}{name}")
        return future.result()

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="send_command", description=__doc__.strip().splitlines()[0])
    parser.add_argument("--node-namespace", default="/", help="namespace of the sim node (default /)")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for each step: the node, then its answer (finite, > 0; default 10)")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (("belt-speed", "set the dimensionless belt speed V"),
                            ("normal-load", "set the dimensionless normal load n")):
        cmd = sub.add_parser(name, help=help_text)
        cmd.add_argument("value", type=float, help="the new value (dimensionless; the node checks its range)")
    sub.add_parser("reset", help="reset the simulation to its initial state (new segment)")
    sub.add_parser("pause", help="pause the simulation")
    sub.add_parser("resume", help="resume the simulation")
    return parser


def _value_after_dashes(args: list[str]) -> list[str]:
    """
    Put ``--`` before a command's value that starts with ``-`` (``-inf``, ``-1e3``).

    argparse takes ``-inf`` for an option; the value is the node's to judge (it answers
    COMMAND_REJECTED), so it must reach it.
    """
    for i, arg in enumerate(args[:-1]):
        if arg in TOPICS and args[i + 1].startswith("-") and args[i + 1] != "--":
            try:
                float(args[i + 1])
            except ValueError:
                return args
            return [*args[: i + 1], "--", *args[i + 1:]]
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Send one command; return 0 on success, 1 on failure."""
    full = list(sys.argv if argv is None else ["send_command", *argv])
    options = _parser().parse_args(_value_after_dashes(remove_ros_args(args=full)[1:]))
    if not (math.isfinite(options.timeout) and options.timeout > 0):
        print(f"error: --timeout must be finite and > 0 (seconds), got {options.timeout!r}", file=sys.stderr)
        return 1
    client = CommandClient(options.node_namespace, options.timeout, args=full)
    try:
        if options.command in TOPICS:
            event = client.send(TOPICS[options.command], options.value)
            print(f"{TOPICS[options.command]} = {options.value!r} applied at "
                  f"t = {event.header.stamp.sec + event.header.stamp.nanosec * 1e-9:.9f} s (tau = {event.tau!r})")
            return 0
        if options.command == "reset":
            response = client.call(Trigger, "reset", Trigger.Request())
        else:
            response = client.call(SetBool, "pause", SetBool.Request(data=options.command == "pause"))
        if not response.success:
            print(f"error: {options.command} refused: {response.message}", file=sys.stderr)
            return 1
        print(response.message)
        return 0
    except CommandError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        client.close()


if __name__ == "__main__":
    sys.exit(main())
