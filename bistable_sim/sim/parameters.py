"""
The simulation run's parameters (the sim node's ROS parameters): names, defaults, meanings, ranges, validation.

Model parameters keep the names of ``core.params.Params`` fields and its ranges, except the
two the paper varies by command: ``belt_speed`` (V) and ``normal_load`` (n). Validation
messages name the parameter, the value and the allowed range or type.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bistable_sim.bag.errors import BagError
from bistable_sim.bag.paths import check_name
from bistable_sim.core.params import PARAM_RANGES, Params

# ROS parameter -> Params field, for the two the paper varies by command.
COMMANDED = {"belt_speed": "V", "normal_load": "n"}
# ROS parameters that are Params fields of the same name.
MODEL_FIELDS = ("zeta", "alpha", "mu_s", "mu_k", "d", "omega", "h")


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: default, meaning, allowed interval (floats) and whether it is fixed at start."""

    default: float | bool | int | str
    description: str
    low: float = -math.inf
    high: float = math.inf
    low_inclusive: bool = True
    high_inclusive: bool = True
    read_only: bool = False

    def interval(self) -> str:
        """Return the allowed interval in interval notation."""
        return (f"{'[' if self.low_inclusive else '('}{self.low:g}, {self.high:g}"
                f"{']' if self.high_inclusive else ')'}")


def _model_spec(field: str, description: str) -> ParamSpec:
    low, high, low_in, high_in = PARAM_RANGES[field]
    return ParamSpec(getattr(Params(), field), description, low, high, low_in, high_in)


PARAM_SPECS: dict[str, ParamSpec] = {
    "zeta": _model_spec("zeta", "damping ratio c/(m*omega) [-]"),
    "alpha": _model_spec("alpha", "spring pre-compression ratio a0/h [-]"),
    "mu_s": _model_spec("mu_s", "static friction coefficient [-]"),
    "mu_k": _model_spec("mu_k", "kinetic friction coefficient, at most mu_s [-]"),
    "d": _model_spec("d", "Stribeck decay rate [-]"),
    "omega": _model_spec("omega", "natural frequency sqrt(k/m) [rad/s]; tau = omega*t"),
    "h": _model_spec("h", "pivot height above the contact line [m]; x = h*z"),
    "belt_speed": _model_spec("V", "belt speed V = v_b/(omega*h) [-], at start and after reset"),
    "normal_load": _model_spec("n", "normal load n = N/(k*h) [-], at start and after reset"),
    "z0": ParamSpec(3.2, "initial position z = x/h [-] (near the right equilibrium)", -100.0, 100.0),
    "z_dot0": ParamSpec(0.0, "initial velocity dz/dtau [-]", -100.0, 100.0),
    "sample_rate": ParamSpec(200.0, "state samples per second of simulated time [Hz]", 0.0, 10000.0,
                             low_inclusive=False),
    "real_time_factor": ParamSpec(1.0, "simulated seconds per wall second; 0 = as fast as possible",
                                  0.0, 10000.0),
    "publish_clock": ParamSpec(True, "publish /clock (rosgraph_msgs/Clock) for nodes on use_sim_time"),
    "record": ParamSpec(True, "record a rosbag2 MCAP bag of everything published and received"),
    "bag_dir": ParamSpec("bags", "folder that receives the bag folders", read_only=True),
    "bag_name": ParamSpec("", "bag folder name; empty: bistable_sim_YYYYmmdd_HHMMSS", read_only=True),
    "scenario": ParamSpec("", "scenario YAML file scripting the run (config/scenarios/); empty: none",
                          read_only=True),
    "exit_at_end": ParamSpec(False, "stop the node when the scenario's duration is reached"),
    "recording_queue_mib": ParamSpec(64.0, "recorder queue bound in MiB: the run waits for the recorder beyond it",
                                     1.0, 4096.0),
    "recording_queue_s": ParamSpec(0.1, "recorder bound in simulated seconds not yet in the file (what a SIGKILL "
                                   "may lose): the run waits for the recorder beyond it", 0.001, 3600.0),
    "record_malformed": ParamSpec(True, "record command payloads that are not valid Float64 on <topic>/malformed "
                                  "(std_msgs/UInt8MultiArray) instead of dropping them"),
    "start_paused": ParamSpec(False, "start paused (the pause service starts the run): lets recorders and viewers "
                              "connect first", read_only=True),
    "foxglove_port": ParamSpec(0, "Foxglove WebSocket live view on this TCP port; 0: off", 0, 65535,
                               read_only=True),
    "foxglove_address": ParamSpec("127.0.0.1", "address the Foxglove live view binds to (0.0.0.0: every "
                                  "interface)", read_only=True),
}


def check_parameter(name: str, value: Any) -> Any:
    """
    Validate one ROS parameter value of ``PARAM_SPECS`` and return it.

    Raises ``ValueError`` naming the parameter, the value and the allowed range or type.
    """
    spec = PARAM_SPECS[name]
    if isinstance(spec.default, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be a bool, got {value!r}")
        return value
    if isinstance(spec.default, str):
        if not isinstance(value, str):
            raise ValueError(f"{name} must be a string, got {value!r}")
        if name == "bag_name" and value:
            try:
                check_name(value)
            except BagError as err:
                raise ValueError(str(err)) from None
        return value
    if isinstance(spec.default, int):
        if isinstance(value, bool) or not isinstance(value, int) or not spec.low <= value <= spec.high:
            raise ValueError(f"{name} must be an integer in [{spec.low:g}, {spec.high:g}], got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, float):
        hint = f" (write {float(value)!r})" if isinstance(value, int) and not isinstance(value, bool) else ""
        raise ValueError(f"{name} must be a floating-point number in {spec.interval()}{hint}, "
                         f"got {type(value).__name__} {value!r}")
    inside = (math.isfinite(value)
              and (value >= spec.low if spec.low_inclusive else value > spec.low)
              and (value <= spec.high if spec.high_inclusive else value < spec.high))
    if not inside:
        raise ValueError(f"{name} must be finite and in {spec.interval()}, got {value!r}")
    return value


def model_params(values: dict[str, Any]) -> Params:
    """Build ``Params`` from ROS parameter values (``belt_speed`` -> V, ``normal_load`` -> n)."""
    fields = {name: values[name] for name in MODEL_FIELDS}
    fields.update({field: values[name] for name, field in COMMANDED.items()})
    return Params(**fields)
