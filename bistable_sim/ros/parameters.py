"""
The sim node's ROS parameter descriptors; the parameters themselves are ``sim.parameters``'.

Names, defaults, ranges and validation live in ``bistable_sim.sim.parameters`` (no rclpy), so a
headless run and the node accept exactly the same values; this module adds what only ROS needs.
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

from bistable_sim.sim.parameters import (
    COMMANDED,
    MODEL_FIELDS,
    PARAM_SPECS,
    ParamSpec,
    check_parameter,
    model_params,
)

__all__ = ["COMMANDED", "MODEL_FIELDS", "PARAM_SPECS", "ParamSpec", "check_parameter", "descriptor",
           "model_params"]


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Return the ROS parameter descriptor of ``spec``: description, read-only flag, range of a float."""
    described = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if isinstance(spec.default, float):
        described.additional_constraints = f"finite, in {spec.interval()}"
        described.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)]
    return described
