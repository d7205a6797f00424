"""
Run nodes on this machine in a ROS domain of one's own, and wait on an executor for a condition.

Shared by the tests (``test/conftest.py`` and the ROS tests' probes), ``bench/node.py`` and
``scripts/demo.py``.

A domain is claimed with an exclusive lock file in the temporary folder, held as long as the
returned file stays open, so parallel runs (test suites in several worktrees, a bench, the demo)
never share a domain and never see each other's nodes.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

DOMAINS = range(1, 101)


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
