"""The node's parameter table: validation messages, descriptors, and config/default.yaml."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from bistable_sim.core.params import PARAM_RANGES, Params
from bistable_sim.ros.parameters import (
    COMMANDED,
    MODEL_FIELDS,
    PARAM_SPECS,
    check_parameter,
    descriptor,
    model_params,
)

CONFIG = Path(__file__).resolve().parents[2] / "config" / "default.yaml"


@pytest.mark.parametrize(("name", "value", "message"), [
    ("zeta", math.nan, "zeta must be finite and in [0, 10], got nan"),
    ("omega", math.inf, "omega must be finite and in (0, 10000], got inf"),
    ("h", -1.0, "h must be finite and in (0, 100], got -1.0"),
    ("sample_rate", 1e9, "sample_rate must be finite and in (0, 10000], got 1000000000.0"),
    ("alpha", 1.0, "alpha must be finite and in (1, 100], got 1.0"),
    ("belt_speed", -0.1, "belt_speed must be finite and in [0, 50], got -0.1"),
    ("real_time_factor", 2, "real_time_factor must be a floating-point number in [0, 10000] (write 2.0), got int 2"),
    ("alpha", "three", "alpha must be a floating-point number in (1, 100], got str 'three'"),
    ("z0", True, "z0 must be a floating-point number in [-100, 100], got bool True"),
    ("record", 1, "record must be a bool, got 1"),
    ("bag_dir", 3.0, "bag_dir must be a string, got 3.0"),
])
def test_bad_values_are_named_with_their_range(name, value, message):
    with pytest.raises(ValueError) as err:
        check_parameter(name, value)
    assert str(err.value) == message


def test_model_ranges_and_descriptors_are_those_of_params():
    for name in (*MODEL_FIELDS, *COMMANDED):
        field = COMMANDED.get(name, name)
        spec = PARAM_SPECS[name]
        assert (spec.low, spec.high, spec.low_inclusive, spec.high_inclusive) == PARAM_RANGES[field]
        assert spec.default == getattr(Params(), field)
        described = descriptor(spec)
        assert (described.floating_point_range[0].from_value, described.floating_point_range[0].to_value) == (
            spec.low, spec.high)
    assert descriptor(PARAM_SPECS["bag_dir"]).read_only and not descriptor(PARAM_SPECS["record"]).floating_point_range


def test_cross_field_rule_is_the_dataclass_one():
    values = {name: spec.default for name, spec in PARAM_SPECS.items()}
    assert model_params(values) == Params()
    with pytest.raises(ValueError, match=r"mu_k must be in \[0, mu_s\]"):
        model_params({**values, "mu_k": 0.7})


def test_default_yaml_holds_every_parameter_at_its_default_with_its_type():
    loaded = yaml.safe_load(CONFIG.read_text())["bistable_sim"]["ros__parameters"]
    assert set(loaded) == set(PARAM_SPECS)
    for name, value in loaded.items():
        assert type(value) is type(PARAM_SPECS[name].default), f"{name} must be written as {PARAM_SPECS[name].default!r}"
        assert check_parameter(name, value) == PARAM_SPECS[name].default
