"""
The node's in-band run parameters: the ``RunParameters`` message, its topic and its latched QoS.

The node publishes its whole parameter set on ``parameters`` (transient local, depth 1,
reliable: a subscriber that joins late, e.g. ``ros2 bag record``, still gets the latest set)
once at start and again on every change (a command, a reset, a parameter set), so any recorder
of the node's topics holds the run's parameters; ``analyze_bag`` reads them from there first.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from bistable_sim_msgs.msg import RunParameters
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from bistable_sim.core.params import Params
from bistable_sim.sim.records import FRAME_ID
from bistable_sim.sim.timeline import NS_PER_S

TOPIC = "parameters"
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)


def run_parameters_message(values: Mapping[str, Any], params: Params, *, version: str, segment: int,
                           stamp_ns: int) -> RunParameters:
    """
    Return the ``RunParameters`` message of the node's state at ``stamp_ns`` (simulated time).

    ``values`` are the node's ROS parameters (all of them go to ``parameters_json``);
    ``params`` the model in effect (its ``V`` and ``n`` may differ from the ``belt_speed`` and
    ``normal_load`` parameters after a command).
    """
    return RunParameters(
        header=Header(stamp=Time(sec=int(stamp_ns) // NS_PER_S, nanosec=int(stamp_ns) % NS_PER_S), frame_id=FRAME_ID), version=version, segment=segment,
        zeta=params.zeta, alpha=params.alpha, normal_load=params.n, belt_speed=params.V, mu_s=params.mu_s,
        mu_k=params.mu_k, d=params.d, omega=params.omega, h=params.h,
        sample_rate=float(values["sample_rate"]), z0=float(values["z0"]), z_dot0=float(values["z_dot0"]),
        parameters_json=json.dumps(dict(values), sort_keys=True),
    )
