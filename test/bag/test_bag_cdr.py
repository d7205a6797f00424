"""Tests of bistable_sim.bag.cdr against rosbags' (and, if built, rclpy's) CDR serialisation."""

from __future__ import annotations

import numpy as np
import pytest

from bistable_sim.bag import cdr, schemas
from bistable_sim.bag.errors import BagError


def random_states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    states = np.zeros(n, dtype=cdr.STATE_DTYPE)
    states["stamp_ns"] = rng.integers(-(2**31) * 10**9, (2**31 - 1) * 10**9, n)
    states["segment"] = rng.integers(0, 2**32, n, dtype=np.uint64)
    for name in cdr.FLOAT_FIELDS:
        states[name] = rng.normal(scale=10.0 ** rng.integers(-5, 5), size=n)
    states["phase"] = rng.integers(0, 4, n)
    states["stick"] = states["phase"] == 1
    return states


def rosbags_message(store, row, frame_id):
    types = store.types
    sec, nanosec = divmod(int(row["stamp_ns"]), 10**9)
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id
    )
    fields = {name: float(row[name]) for name in cdr.FLOAT_FIELDS}
    return types[schemas.SLIDER_STATE](
        header=header,
        segment=int(row["segment"]),
        phase=int(row["phase"]),
        stick=bool(row["stick"]),
        **fields,
    )


@pytest.mark.parametrize("frame_id", ["belt", "", "a", "ab", "abc", "abcd", "abcdefgh", "gürtel"])
def test_encode_equals_rosbags_serialize(frame_id):
    store = schemas.typestore()
    states = random_states(40, seed=len(frame_id))
    payloads = cdr.encode_states(states, frame_id)
    assert len(payloads) == len(states)
    for row, payload in zip(states, payloads, strict=True):
        expected = bytes(store.serialize_cdr(rosbags_message(store, row, frame_id), schemas.SLIDER_STATE))
        assert payload == expected


@pytest.mark.parametrize("frame_id", ["belt", "", "abc", "gürtel"])
def test_decode_inverts_encode_and_equals_rosbags(frame_id):
    store = schemas.typestore()
    states = random_states(300, seed=7)
    payloads = cdr.encode_states(states, frame_id)
    decoded = cdr.decode_states(payloads)
    assert decoded.dtype == cdr.STATE_DTYPE
    np.testing.assert_array_equal(decoded, states)
    msg = store.deserialize_cdr(payloads[5], schemas.SLIDER_STATE)
    assert msg.header.frame_id == frame_id
    assert msg.z_dot == states["z_dot"][5] and msg.segment == states["segment"][5]
    assert msg.stick == bool(states["stick"][5])


def test_encode_buffer_slices_are_the_payloads():
    states = random_states(10)
    buffer, size = cdr.encode_buffer(states)
    assert len(buffer) == 10 * size
    assert [buffer[i * size : (i + 1) * size] for i in range(10)] == cdr.encode_states(states)


def test_mixed_frame_ids_and_big_endian_fall_back_to_rosbags():
    store = schemas.typestore()
    states = random_states(6, seed=3)
    payloads = cdr.encode_states(states[:3], "belt") + cdr.encode_states(states[3:], "ab")
    msg = rosbags_message(store, states[5], "ab")
    payloads[5] = bytes(store.serialize_cdr(msg, schemas.SLIDER_STATE, little_endian=False))
    assert payloads[5][:4] == b"\x00\x00\x00\x00"
    np.testing.assert_array_equal(cdr.decode_states(payloads), states)


def test_trailing_padding_is_accepted():
    states = random_states(4)
    payloads = [p + b"\x00\x00" for p in cdr.encode_states(states)]
    np.testing.assert_array_equal(cdr.decode_states(payloads), states)


def test_bad_input_raises_bag_error():
    with pytest.raises(BagError, match="lacks the fields"):
        cdr.encode_states(np.zeros(3, dtype=[("stamp_ns", np.int64)]))
    with pytest.raises(BagError, match="NUL"):
        cdr.encode_states(random_states(1), "a\x00b")
    late = random_states(1)
    late["stamp_ns"] = 2**31 * 10**9
    with pytest.raises(BagError, match="int32 seconds"):
        cdr.encode_states(late)
    with pytest.raises(BagError, match="not a valid SliderState"):
        cdr.decode_states([b"\x00\x01\x00\x00\x01"])
    assert cdr.decode_states([]).shape == (0,)


def padding_mask(frame_id: str) -> np.ndarray:
    """Return True for the payload bytes no field covers (alignment padding)."""
    dtype = cdr.wire_dtype(len(frame_id.encode()))
    covered = np.zeros(dtype.itemsize, dtype=bool)
    for name in dtype.names:
        field, offset = dtype.fields[name][:2]
        covered[offset : offset + field.itemsize] = True
    return ~covered


def test_encode_equals_rclpy_serialize_message():
    # `make setup` builds the interface package: its absence is a failure here, not a skip.
    import bistable_sim_msgs.msg as msgs
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message

    states = random_states(20, seed=11)
    pad = padding_mask("belt")
    assert pad.sum() == 3
    payloads = cdr.encode_states(states, "belt")
    from_rclpy = []
    for row in states:
        msg = msgs.SliderState()
        sec, nanosec = divmod(int(row["stamp_ns"]), 10**9)
        msg.header.stamp = Time(sec=sec, nanosec=nanosec)
        msg.header.frame_id = "belt"
        msg.segment = int(row["segment"])
        for name in cdr.FLOAT_FIELDS:
            setattr(msg, name, float(row[name]))
        msg.phase = int(row["phase"])
        msg.stick = bool(row["stick"])
        from_rclpy.append(serialize_message(msg))
    for ours, theirs in zip(payloads, from_rclpy, strict=True):
        assert len(ours) == len(theirs)
        # Fast CDR leaves alignment padding uninitialised, so only the field bytes can match.
        ours_arr, theirs_arr = np.frombuffer(ours, np.uint8), np.frombuffer(theirs, np.uint8)
        np.testing.assert_array_equal(ours_arr[~pad], theirs_arr[~pad])
        assert not ours_arr[pad].any()
    np.testing.assert_array_equal(cdr.decode_states(from_rclpy), states)


def test_decode_matrix_decodes_rows_or_declines():
    states = random_states(8, seed=2)
    buffer, size = cdr.encode_buffer(states, "belt")
    rows = np.frombuffer(buffer, np.uint8).reshape(8, size)
    np.testing.assert_array_equal(cdr.decode_matrix(rows[:, :]), states)
    np.testing.assert_array_equal(cdr.decode_matrix(rows[::2]), states[::2])
    swapped = rows.copy()
    swapped[3, 1] = 0  # big-endian encapsulation in one row
    assert cdr.decode_matrix(swapped) is None
    mixed = rows.copy()
    mixed[5, 12:16] = [4, 0, 0, 0]  # another frame_id length in one row
    assert cdr.decode_matrix(mixed) is None
    assert cdr.decode_matrix(rows[:, :10]) is None
    assert cdr.decode_matrix(rows.astype(np.int16)) is None


def test_decode_into_decodes_in_place_and_reports_what_it_declined():
    store = schemas.typestore()
    states = random_states(9, seed=8)
    payloads = cdr.encode_states(states[:4], "belt") + cdr.encode_states(states[4:], "")
    size = len(payloads[0])
    assert {len(p) for p in payloads} == {size}  # two frame_id lengths, one size
    big = rosbags_message(store, states[6], "")
    payloads[6] = bytes(store.serialize_cdr(big, schemas.SLIDER_STATE, little_endian=False))[:size]
    # Each payload after 3 other bytes, every other row of a matrix: strided rows, payload at column 3.
    blob = b"".join(b"\xff" * 3 + p + b"\xee" * (3 + size) for p in payloads)
    rows = np.frombuffer(blob, np.uint8).reshape(18, 3 + size)[::2]
    wide = np.dtype([("log_time_ns", np.int64), *cdr.STATE_FIELDS], align=True)
    reordered = np.dtype([("stick", np.bool_), *cdr.STATE_FIELDS[:-1], ("extra", np.int8)])
    for out in (np.zeros(9, cdr.STATE_DTYPE), np.zeros(9, wide), np.zeros(9, reordered), np.zeros(18, wide)[::2]):
        done = cdr.decode_into(rows, out, start=3)
        np.testing.assert_array_equal(done, np.arange(9) != 6)
        np.testing.assert_array_equal(out[list(cdr.STATE_DTYPE.names)][done], states[done])
        assert out["stamp_ns"][6] == 0 and out["z"][6] == 0
    with pytest.raises(BagError, match="shape"):
        cdr.decode_into(rows, np.zeros(8, cdr.STATE_DTYPE), start=3)
    with pytest.raises(BagError, match="contiguous rows"):
        cdr.decode_into(rows[:, ::2], np.zeros(9, cdr.STATE_DTYPE))


@pytest.mark.parametrize("frame_id", ["belt", "", "a", "abc", "abcdefgh", "gürtel"])
def test_encode_event_equals_rosbags_serialize(frame_id):
    import random

    store = schemas.typestore()
    types = store.types
    rng = random.Random(len(frame_id))
    for _ in range(300):
        command = "".join(rng.choice("abz: ,é€") for _ in range(rng.randint(0, 23))) if rng.random() < 0.6 else ""
        stamp = rng.randint(-(2**31) * 10**9, (2**31 - 1) * 10**9)
        fields = {"segment": rng.randint(0, 2**32 - 1), "kind": rng.randint(0, 10),
                  **{name: rng.choice([rng.gauss(0.0, 10.0), float("nan"), float("-inf"), -0.0])
                     for name in ("tau", "z", "z_dot", "contact_force", "belt_speed", "normal_load", "value")},
                  "phase_before": rng.randint(0, 3), "phase_after": rng.randint(0, 3), "command": command}
        sec, nanosec = divmod(stamp, 10**9)
        msg = types[schemas.STICK_SLIP_EVENT](header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id), **fields)
        expected = bytes(store.serialize_cdr(msg, schemas.STICK_SLIP_EVENT))
        assert cdr.encode_event(stamp, frame_id, **fields) == expected


def test_encode_time_equals_rosbags_serialize_of_a_clock():
    store = schemas.typestore()
    types = store.types
    for stamp in (0, 1, 999_999_999, 10**9, 1_797_600_000_123_456_789, -1, -(2**31) * 10**9):
        sec, nanosec = divmod(stamp, 10**9)
        msg = types[schemas.CLOCK](clock=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec))
        assert cdr.encode_time(stamp) == bytes(store.serialize_cdr(msg, schemas.CLOCK))
    with pytest.raises(BagError, match="int32 seconds"):
        cdr.encode_time(2**31 * 10**9)
    with pytest.raises(BagError, match="int32 seconds"):
        cdr.encode_event(2**31 * 10**9, "belt", 0, 0, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, 0.0, "", 0.0)


@pytest.mark.parametrize("frame_id", ["belt", "", "a", "abc", "abcd", "abcdefgh", "gürtel"])
@pytest.mark.parametrize("one_segment", [True, False])
@pytest.mark.parametrize("n", [1, 60, 300])  # field by field below cdr._FEW, in columns of bytes above
def test_encode_into_writes_every_byte_of_a_reused_buffer(frame_id, one_segment, n):
    store = schemas.typestore()
    states = random_states(n, seed=3)
    if one_segment:
        states["segment"] = 123456789
    size = cdr.payload_size(frame_id)
    out = np.full((len(states), size), 0xAB, dtype=np.uint8)
    cdr.encode_into(states, out, frame_id)
    expected = [bytes(store.serialize_cdr(rosbags_message(store, row, frame_id), schemas.SLIDER_STATE))
                for row in states]
    assert out.tobytes() == b"".join(expected) and cdr.encode_buffer(states, frame_id) == (out.tobytes(), size)
    # a slice of a bigger buffer, and rows that are not STATE_DTYPE (the field-by-field path)
    big = np.full((len(states) + 5, size), 0xCD, dtype=np.uint8)
    fields = [(name, states.dtype.fields[name][0]) for name in reversed(cdr.STATE_DTYPE.names)]
    other = np.zeros(len(states), dtype=fields)
    for name in cdr.STATE_DTYPE.names:
        other[name] = states[name]
    cdr.encode_into(other, big[2:-3], frame_id)
    assert big[2:-3].tobytes() == out.tobytes() and (big[:2] == 0xCD).all() and (big[-3:] == 0xCD).all()
    with pytest.raises(BagError, match="must be a"):
        cdr.encode_into(states, out[:-1], frame_id)


@pytest.mark.parametrize("frame_id", ["belt", "", "abc", "gürtel"])
def test_encode_event_rows_equal_encode_event_one_by_one(frame_id):
    import random

    rng = random.Random(11)
    rows = []
    for _ in range(300):
        command = "".join(rng.choice("abz: ,é€") for _ in range(rng.randint(0, 23))) if rng.random() < 0.5 else ""
        rows.append((rng.randint(-(2**31) * 10**9, (2**31 - 1) * 10**9), rng.randint(0, 2**32 - 1),
                     rng.randint(0, 10), *(rng.choice([rng.gauss(0.0, 10.0), float("nan"), -0.0]) for _ in range(4)),
                     rng.randint(0, 3), rng.randint(0, 3), rng.gauss(0.0, 1.0), rng.gauss(1.0, 1.0), command,
                     rng.choice([rng.gauss(0.0, 10.0), float("inf")])))
    expected = [cdr.encode_event(row[0], frame_id, *row[1:]) for row in rows]
    assert cdr.encode_event_rows(rows, frame_id) == expected
    with pytest.raises(BagError, match="int32 seconds"):
        cdr.encode_event_rows([(2**31 * 10**9, *rows[0][1:])], frame_id)
