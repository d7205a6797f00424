"""
Run nodes on this machine in a ROS domain of one's own, wait on an executor, watch the Foxglove view.

Shared by the tests (``test/conftest.py``, the ROS tests' probes, the Foxglove tests),
``bench/node.py`` and ``scripts/demo.py``. ``FoxgloveClient`` speaks just enough of the Foxglove
WebSocket protocol to check what the live view serves; ``free_port`` gives it a port.

A domain is claimed with an exclusive lock file in the temporary folder, held as long as the
returned file stays open, so parallel runs (test suites in several worktrees, a bench, the demo)
never share a domain and never see each other's nodes.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import signal
import socket
import struct
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

DOMAINS = range(1, 101)
FOXGLOVE_SUBPROTOCOL = "foxglove.sdk.v1"


def claim_domain() -> tuple[int, TextIO]:
    """
    Return a free ``ROS_DOMAIN_ID`` in [1, 100] and the open lock file that holds it.

    The search starts at a domain derived from the process id; closing the file frees the domain.
    Raises ``RuntimeError`` when every domain is taken.
    """
    lock_dir = Path(tempfile.gettempdir()) / "bistable_sim_domains"
    lock_dir.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAINS)
    for offset in range(len(DOMAINS)):
        domain = DOMAINS[(start + offset) % len(DOMAINS)]
        handle = open(lock_dir / f"{domain}.lock", "w")  # held open as long as the domain is used
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAINS.start}..{DOMAINS.stop - 1}")


def spin_until(executor: Any, predicate: Callable[[], bool], timeout: float, what: str,
               *, period: float = 0.02) -> None:
    """
    Spin ``executor`` (an rclpy executor) until ``predicate()`` holds.

    Raises ``TimeoutError`` naming ``what`` after ``timeout`` seconds; callers pass generous
    bounds, since a loaded machine may be slow.
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        executor.spin_once(timeout_sec=period)


def stop_node(process: subprocess.Popen[Any], *, timeout: float = 20.0) -> None:
    """
    Stop a node started as a subprocess: SIGINT (a clean shutdown that closes its bag), then wait.

    Waits ``timeout`` seconds for it to exit; a node still running after that (or when the wait is
    interrupted) is killed, so no process outlives its test.
    """
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=timeout)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)


def free_port() -> int:
    """Return a TCP port on 127.0.0.1 that was free a moment ago (the system picks it)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """
    A minimal client of the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``).

    It keeps the ``serverInfo`` message (``info``), the advertised channels by topic
    (``channels``) and every message data frame as ``(subscription id, log time ns, payload)``
    (``frames``); ``subscribe`` asks for a topic once it is advertised. The connection is retried
    for ``timeout`` seconds while the server is not yet listening (a node opens it while starting).
    """

    def __init__(self, port: int, *, timeout: float = 60.0) -> None:
        from websockets.sync.client import connect

        self.timeout = timeout
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._connection = connect(f"ws://127.0.0.1:{port}", subprotocols=[FOXGLOVE_SUBPROTOCOL],
                                           open_timeout=timeout, close_timeout=1)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.ws = self._connection.__enter__()
        if self.ws.subprotocol != FOXGLOVE_SUBPROTOCOL:
            self.close()
            raise ConnectionError(f"the server at port {port} speaks {self.ws.subprotocol!r}, not {FOXGLOVE_SUBPROTOCOL}")
        self.info: dict[str, Any] | None = None
        self.channels: dict[str, dict[str, Any]] = {}
        self.frames: list[tuple[int, int, bytes]] = []

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection."""
        self._connection.__exit__(None, None, None)

    def read(self, timeout: float) -> None:
        """Receive one message (``TimeoutError`` when none comes within ``timeout`` seconds) and keep it."""
        message = self.ws.recv(timeout=timeout)
        if isinstance(message, bytes):
            if message[0] != 0x01:
                raise ValueError(f"unexpected binary opcode {message[0]:#04x} (only message data, 0x01, expected)")
            sub, log_time = struct.unpack_from("<IQ", message, 1)
            self.frames.append((sub, log_time, message[13:]))
            return
        data = json.loads(message)
        if data["op"] == "serverInfo":
            self.info = data
        elif data["op"] == "advertise":
            self.channels.update({c["topic"]: c for c in data["channels"]})

    def wait(self, condition: Callable[[], bool], what: str) -> None:
        """Read messages until ``condition()`` holds; ``TimeoutError`` naming ``what`` after ``timeout`` seconds."""
        deadline = time.monotonic() + self.timeout
        while not condition():
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise TimeoutError(f"timed out after {self.timeout} s waiting for {what}")
            with contextlib.suppress(TimeoutError):
                self.read(min(left, 1.0))

    def subscribe(self, topic: str, sub_id: int) -> None:
        """Subscribe to ``topic`` under ``sub_id``, once the server has advertised it."""
        self.wait(lambda: topic in self.channels, f"the advertisement of {topic}")
        self.ws.send(json.dumps({"op": "subscribe",
                                 "subscriptions": [{"id": sub_id, "channelId": self.channels[topic]["id"]}]}))


class FoxgloveSubscriber(threading.Thread):
    """
    A ``FoxgloveClient`` in a thread: subscribes to ``topic`` once advertised, then keeps every frame.

    ``subscribed`` is set once the subscription is sent (or the thread failed: ``error`` holds
    why); ``channel`` is the topic's advertised channel; ``frames`` the message data frames so
    far. Set ``stop`` to end it.
    """

    def __init__(self, port: int, topic: str = "/state", *, timeout: float = 60.0) -> None:
        super().__init__(daemon=True)
        self.port, self.topic, self.timeout = port, topic, timeout
        self.subscribed = threading.Event()
        self.stop = threading.Event()
        self.channel: dict[str, Any] | None = None
        self.error: BaseException | None = None
        self._client: FoxgloveClient | None = None

    @property
    def frames(self) -> list[tuple[int, int, bytes]]:
        """The message data frames received so far: ``(subscription id, log time ns, payload)``."""
        return [] if self._client is None else self._client.frames

    def run(self) -> None:
        """Connect, subscribe, read until ``stop`` is set."""
        try:
            with FoxgloveClient(self.port, timeout=self.timeout) as client:
                self._client = client
                client.subscribe(self.topic, 1)
                self.channel = client.channels[self.topic]
                self.subscribed.set()
                while not self.stop.is_set():
                    with contextlib.suppress(TimeoutError):
                        client.read(0.5)
        except BaseException as err:  # reported by the caller
            self.error = err
        finally:
            self.subscribed.set()
