"""
Live view of the node in Foxglove: a Foxglove WebSocket server fed with the bytes the node publishes.

``FoxgloveView`` starts a foxglove-sdk server (its own ``foxglove.Context``, so nothing else
logs into it) bound to ``host`` (127.0.0.1 unless told otherwise) and advertises one channel
per topic with the topic's ROS 2 schema (``ros2msg``, the same text as in the bag) and
message encoding ``cdr``. ``log`` hands the CDR payload the node published to the server,
which queues it per client (``backlog`` messages, the oldest dropped first) and sends it from
its own thread: a slow or vanished client never blocks the caller.

Import-light: needs ``foxglove-sdk`` but not rclpy, so it is tested without a node.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Sequence
from typing import Any

from bistable_sim.bag.schemas import MESSAGE_ENCODING, SCHEMA_ENCODING, mcap_schema

DEFAULT_ADDRESS = "127.0.0.1"
DEFAULT_BACKLOG = 1024
LAYOUT = "config/foxglove/bistable_sim.json"
"""The Foxglove layout shipped with the package (relative to the repository or share folder)."""


class FoxgloveError(Exception):
    """The live view cannot start: bad address or port, port in use, foxglove-sdk missing."""


def check_port(port: object) -> int:
    """Return ``port`` if it is a TCP port in [1, 65535]; ``ValueError`` naming the value otherwise."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ValueError(f"foxglove_port must be an integer in [1, 65535] (0: off), got {port!r}")
    return port


def check_address(address: object) -> str:
    """Return ``address`` if it is an IPv4/IPv6 address literal; ``ValueError`` naming the value otherwise."""
    try:
        ipaddress.ip_address(str(address))
    except ValueError:
        raise ValueError(f"foxglove_address must be an IP address such as 127.0.0.1 or 0.0.0.0, "
                         f"got {address!r}") from None
    return str(address)


class FoxgloveView:
    """
    A Foxglove WebSocket server advertising ``topics`` (``(topic, msgtype)`` pairs) with CDR payloads.

    Raises ``FoxgloveError`` if the server cannot start (address, port in use, no foxglove-sdk).
    """

    def __init__(self, topics: Sequence[tuple[str, str]], *, port: int, address: str = DEFAULT_ADDRESS,
                 name: str = "bistable_sim", backlog: int = DEFAULT_BACKLOG) -> None:
        try:
            check_port(port)
            check_address(address)
        except ValueError as err:
            raise FoxgloveError(str(err)) from err
        try:
            import foxglove
        except ImportError as err:
            raise FoxgloveError(f"the live view needs foxglove-sdk ({err})") from err
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=address, port=port, context=self._context,
                                                 message_backlog_size=backlog)
        except Exception as err:  # the SDK raises its own RuntimeError subclasses for bind failures
            raise FoxgloveError(f"cannot serve Foxglove on {address}:{port}: {err}") from err
        self.address = address
        self._port = int(self._server.port)
        self._channels: dict[str, Any] = {}
        self._logged = 0
        for topic, msgtype in topics:
            self.add_topic(topic, msgtype)

    @property
    def port(self) -> int:
        """Return the port the server listens on."""
        return self._port

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Advertise ``topic`` carrying ``msgtype`` (a type of ``bag.schemas``); again: nothing happens."""
        import foxglove

        if topic in self._channels:
            return
        schema = foxglove.Schema(name=msgtype, encoding=SCHEMA_ENCODING, data=mcap_schema(msgtype).encode("utf-8"))
        self._channels[topic] = foxglove.Channel(topic, message_encoding=MESSAGE_ENCODING, schema=schema,
                                                 context=self._context)

    def log(self, topic: str, payload: bytes, log_time_ns: int) -> None:
        """Send one CDR payload of ``topic`` to the subscribed clients; never blocks (unknown topics are ignored)."""
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(payload, log_time=log_time_ns)
            self._logged += 1

    def status(self) -> dict[str, Any]:
        """Return ``{"address", "port", "topics", "messages_logged"}`` for diagnostics."""
        return {"address": self.address, "port": self.port, "topics": sorted(self._channels),
                "messages_logged": self._logged}

    def close(self) -> None:
        """Stop the server; idempotent."""
        if self._server is not None:
            self._server.stop()
            self._server = None


def layout(namespace: str = "") -> Any:
    """
    Return the Foxglove layout of the node's topics (``foxglove.layouts.Layout``).

    Left: z, z_dot, R (``contact_force``) and the stick flag over time, one plot each, on a
    synced time axis; right: the phase portrait (z_dot against z) above the events table.
    ``namespace`` prefixes the topics (``/robot1`` -> ``/robot1/state``).
    """
    import foxglove.layouts as fl

    state, events = f"{namespace.rstrip('/')}/state", f"{namespace.rstrip('/')}/events"

    def over_time(field: str, label: str, step: bool = False) -> Any:
        series = fl.PlotSeries(value=f"{state}.{field}", label=label, timestamp_method="headerStamp",
                               line_interpolation="step" if step else None)
        return fl.SplitItem(content=fl.PlotPanel(title=label, config=fl.PlotConfig(
            paths=[series], is_synced=True, x_axis_val="timestamp", show_legend=False, y_axis_label=label)))

    time_plots = fl.SplitContainer(direction="column", items=[
        over_time("z", "z"), over_time("z_dot", "z_dot"), over_time("contact_force", "R (contact force)"),
        over_time("stick", "stick", step=True)])
    portrait = fl.PlotPanel(title="phase portrait: z_dot against z", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{state}.z_dot", x_value_path=f"{state}.z", label="z_dot(z)")],
        x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(value=f"{state}.z", enabled=True), time_range="all",
        x_axis_label="z", y_axis_label="z_dot", show_legend=False))
    table = fl.TablePanel(title="events", config=fl.TableConfig(topic_path=events))
    right = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=2, content=portrait),
                                                          fl.SplitItem(proportion=1, content=table)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=time_plots), fl.SplitItem(proportion=1, content=right)]))
