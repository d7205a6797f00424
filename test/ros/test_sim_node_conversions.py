"""The records the run builds (``sim.records``): derived forces against core.model, CDR payloads against rclpy's own."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from rclpy.serialization import deserialize_message, serialize_message

from bistable_sim.bag.cdr import encode_states
from bistable_sim.core import model
from bistable_sim.core.hybrid import EventKind
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params
from bistable_sim.ros.sim_node import ros_time
from bistable_sim.sim.records import EventRecord, derived_forces, encode_events, state_rows


@pytest.mark.parametrize("params", [Params(), Params(zeta=0.05, alpha=1.5, n=0.2, V=0.5, mu_s=1.0, mu_k=0.1, d=3.0)])
def test_derived_forces_equal_the_scalar_model_in_every_phase(params):
    rng = np.random.default_rng(5)
    z = rng.uniform(-5, 5, 400)
    z_dot = rng.uniform(-2, 2, 400)
    phases = rng.integers(0, 4, 400).astype(np.uint8)
    z_dot[phases == Phase.STICK] = params.V
    contact, friction, coefficient = derived_forces(z, z_dot, phases, params)
    for i in range(z.size):
        phase = Phase(int(phases[i]))
        assert math.isclose(contact[i], model.contact_force(z[i], z_dot[i], params), rel_tol=1e-14, abs_tol=1e-14)
        assert math.isclose(friction[i], model.friction_force(z[i], z_dot[i], phase, params),
                            rel_tol=1e-14, abs_tol=1e-14)
        assert math.isclose(coefficient[i], model.friction_coefficient_in_phase(z_dot[i], phase, params),
                            rel_tol=1e-14, abs_tol=1e-14)


def test_state_payloads_are_what_rclpy_serialises_and_decodes():
    params = Params(V=0.33, n=1.5, omega=12.0, h=0.04)
    samples = np.array([[1.0, 3.1, 0.2, Phase.SLIP], [1.5, 3.2, 0.33, Phase.STICK], [2.0, -1.0, 0.5, Phase.DETACHED]])
    stamps = np.array([1_000_000_000 // 12, 125_000_000, 3_000_000_123], dtype=np.int64)
    rows = state_rows(samples, stamps, segment=4, params=params)
    for payload, row in zip(encode_states(rows, "belt"), rows, strict=True):
        msg = deserialize_message(payload, SliderState)
        assert stamp_ns(msg.header.stamp) == row["stamp_ns"] and msg.header.frame_id == "belt"
        assert (msg.segment, msg.tau, msg.z, msg.z_dot, msg.phase) == (
            4, row["tau"], row["z"], row["z_dot"], row["phase"])
        assert msg.x == 0.04 * msg.z and msg.x_dot == 0.04 * 12.0 * msg.z_dot
        assert (msg.belt_speed, msg.normal_load) == (0.33, 1.5)
        assert msg.stick == (msg.phase == SliderState.PHASE_STICK)
        # rclpy leaves padding bytes uninitialised, so compare sizes and the decoded fields.
        assert len(serialize_message(msg)) == len(payload)
    stick = deserialize_message(encode_states(rows)[1], SliderState)
    assert stick.friction_coefficient == 0.6 and stick.friction_force == model.required_stick_force(3.2, params)
    detached = deserialize_message(encode_states(rows)[2], SliderState)
    assert detached.friction_force == 0.0 and detached.friction_coefficient == 0.0


def stamp_ns(time) -> int:
    return time.sec * 1_000_000_000 + time.nanosec


def test_event_payloads_are_what_rclpy_serialises_and_decodes():
    record = EventRecord(stamp_ns=1_250_000_000, segment=2, kind=int(EventKind.COMMAND_REJECTED), tau=12.5, z=3.0,
                         z_dot=0.1, contact_force=-0.1, phase_before=int(Phase.SLIP),
                         phase_after=int(Phase.DETACHED), belt_speed=0.5, normal_load=0.0,
                         command="belt_speed: V must be finite and in [0, 50], got nan", value=math.nan)
    payload = encode_events([record])[0]
    back = deserialize_message(payload, StickSlipEvent)
    assert back.kind == StickSlipEvent.KIND_COMMAND_REJECTED and back.command == record.command
    assert (back.belt_speed, back.normal_load, back.segment, back.phase_after) == (0.5, 0.0, 2, 3)
    assert math.isnan(back.value) and (back.tau, back.z, back.z_dot, back.contact_force) == (12.5, 3.0, 0.1, -0.1)
    assert stamp_ns(back.header.stamp) == 1_250_000_000 and ros_time(1_250_000_000).nanosec == 250_000_000
    assert back.header.frame_id == "belt"
    assert len(serialize_message(back)) == len(payload)  # rclpy leaves padding bytes uninitialised
