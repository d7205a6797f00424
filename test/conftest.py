"""
Test-wide environment: DDS on loopback only and a ROS domain of this run's own.

The domain is claimed with an exclusive lock file, so parallel test runs on one machine never
share a domain (and never see each other's nodes).
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
from pathlib import Path

from bistable_sim.ros.testing import claim_domain

# A suite started in the background of a non-interactive shell (`cmd &` in a script) gets SIGINT
# ignored (POSIX), every child inherits that, and Python then installs no KeyboardInterrupt
# handler: the Ctrl-C tests (atlas interrupt, sim_node SIGINT) need the ordinary disposition.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

REPO = Path(__file__).resolve().parent.parent

_domain_lock = None


def pytest_configure(config) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    global _domain_lock
    if "BISTABLE_SIM_TEST_DOMAIN" not in os.environ:
        domain, _domain_lock = claim_domain()
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ["BISTABLE_SIM_TEST_DOMAIN"] = os.environ["ROS_DOMAIN_ID"]
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    log_dir = Path(tempfile.gettempdir()) / f"bistable_sim_ros_log_{os.getpid()}"
    os.environ.setdefault("ROS_LOG_DIR", str(log_dir))
    os.environ.setdefault("HOME", tempfile.gettempdir())


def pytest_unconfigure(config) -> None:
    global _domain_lock
    if _domain_lock is not None:
        _domain_lock.close()  # releases the domain; closing also avoids a ResourceWarning at exit
        _domain_lock = None
