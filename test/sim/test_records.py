"""The records the run builds (``sim.records``): derived forces against core.model, CDR payloads against rclpy's own."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bistable_sim_msgs.msg import SliderState, StickSlipEvent
from rclpy.serialization import deserialize_message, serialize_message

from bistable_sim.bag.cdr import STATE_DTYPE, encode_states
from bistable_sim.core import model
from bistable_sim.core.hybrid import Event, EventKind
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params
from bistable_sim.ros.sim_node import ros_time
from bistable_sim.sim.records import (
    EventRecord,
    derived_forces,
    encode_events,
    encode_events_one_by_one,
    event_record,
    fill_state_rows,
    located_records,
    state_rows,
)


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


def straightforward_state_rows(samples, stamps, *, segment, params):
    """Build the rows field by field with np.where (the code the in-place build replaced): the reference."""
    p = params
    z, z_dot, phases = samples[:, 1], samples[:, 2], samples[:, 3].astype(np.uint8)
    zz = z * z
    spring = 1.0 - p.alpha / np.sqrt(zz + 1.0)
    contact = p.n - spring - p.zeta * z / (zz + 1.0) * z_dot
    mu = p.mu_k + (p.mu_s - p.mu_k) * np.exp(-p.d * np.abs(p.V - z_dot))
    held = p.zeta * zz / (zz + 1.0) * p.V + spring * z
    stick, detached, slip = phases == Phase.STICK, phases == Phase.DETACHED, phases == Phase.SLIP
    kinetic = mu * contact
    rows = np.zeros(len(samples), dtype=STATE_DTYPE)
    rows["stamp_ns"] = stamps
    rows["segment"] = segment
    rows["tau"], rows["z"], rows["z_dot"] = samples[:, 0], z, z_dot
    rows["x"] = p.h * z
    rows["x_dot"] = (p.h * p.omega) * z_dot
    rows["belt_speed"], rows["normal_load"] = p.V, p.n
    rows["phase"] = phases
    rows["stick"] = stick
    rows["contact_force"] = contact
    rows["friction_force"] = np.where(stick, held, np.where(detached, 0.0, np.where(slip, kinetic, -kinetic)))
    rows["friction_coefficient"] = np.where(stick, p.mu_s, np.where(detached, 0.0, mu))
    return rows


@pytest.mark.parametrize("params", [Params(), Params(zeta=0.05, alpha=1.5, n=0.2, V=0.5, mu_s=1.0, mu_k=0.1, d=3.0)])
@pytest.mark.parametrize("phases", ["all", "slip and stick"])
@pytest.mark.parametrize("n", [1, 10, 1000])  # field by field below records._FEW, in eight-byte words above
def test_rows_built_in_place_are_the_straightforward_ones_bit_for_bit(params, phases, n):
    rng = np.random.default_rng(8)
    samples = np.column_stack([rng.uniform(0, 1e4, n), rng.uniform(-5, 5, n), rng.uniform(-2, 2, n),
                               rng.integers(0, 4 if phases == "all" else 2, n).astype(float)])
    samples[samples[:, 3] == Phase.STICK, 2] = params.V
    stamps = rng.integers(0, 2**62, n)
    expected = straightforward_state_rows(samples, stamps, segment=7, params=params)
    # the padding bytes too: zero in both
    assert state_rows(samples, stamps, segment=7, params=params).tobytes() == expected.tobytes()
    garbage = np.frombuffer(rng.bytes((n + 9) * STATE_DTYPE.itemsize), dtype=STATE_DTYPE).copy()
    fill_state_rows(garbage[4:-5], samples, stamps, segment=7, params=params)
    assert garbage[4:-5].tobytes() == expected.tobytes()
    fill_state_rows(garbage[:0], samples[:0], stamps[:0], segment=7, params=params)
    with pytest.raises(ValueError, match="contiguous STATE_DTYPE"):
        fill_state_rows(garbage[:n + 1], samples, stamps, segment=7, params=params)


def test_located_records_and_the_batch_encoder_equal_the_one_by_one_forms():
    params = Params(V=0.25, n=1.25)
    rng = np.random.default_rng(2)
    columns = ([int(s) for s in rng.integers(0, 10**12, 50)], [int(k) for k in rng.integers(0, 3, 50)],
               *(rng.normal(size=50).tolist() for _ in range(4)), [int(p) for p in rng.integers(0, 4, 50)],
               [int(p) for p in rng.integers(0, 4, 50)])
    records = located_records(*columns, segment=3, params=params)
    expected = [event_record(Event(kind=EventKind(kind), tau=tau, z=z, z_dot=v, contact_force=f, phase_before=b,
                                   phase_after=a), stamp_ns=stamp, segment=3, params=params)
                for stamp, kind, tau, z, v, f, b, a in zip(*columns, strict=True)]
    assert records == expected and [r.as_dict() for r in records] == [e.as_dict() for e in expected]
    assert [tuple(map(type, r.as_dict().values())) for r in records] == [
        tuple(map(type, e.as_dict().values())) for e in expected]
    assert hash(records[0]) == hash(expected[0]) and repr(records) == repr(expected)
    assert [list(vars(r).items()) for r in records] == [list(vars(e).items()) for e in expected]
    mixed = [*records[:5], EventRecord(stamp_ns=5, segment=1, kind=int(EventKind.COMMAND_REJECTED), tau=0.0, z=1.0,
                                       z_dot=0.0, contact_force=0.5, phase_before=0, phase_after=0, belt_speed=0.1,
                                       normal_load=1.0, command="belt_speed: déjà", value=math.nan), *records[5:]]
    assert encode_events(mixed) == encode_events_one_by_one(mixed)
