"""
Vectorised CDR encoding and decoding of ``bistable_sim_msgs/msg/SliderState`` payloads.

A SliderState has a fixed layout once its ``header.frame_id`` is known, so a batch of
messages that share a frame_id is one numpy structured array whose rows are the CDR payloads,
byte for byte what rosbags' ``serialize_cdr`` (and rclpy's ``serialize_message``) produce.

The layout (little-endian CDR, XCDR1): a 4-byte encapsulation header ``00 01 00 00``, then,
with alignment counted from the end of that header, ``int32 sec``, ``uint32 nanosec``,
``uint32`` string length ``L`` (including the NUL), the frame_id bytes and a NUL, ``uint32
segment`` aligned to 4, ten ``float64`` aligned to 8 (``tau`` ... ``normal_load``), then
``uint8 phase`` and ``bool stick``. Padding bytes are zero.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from functools import cache

import numpy as np

from bistable_sim.bag.errors import BagError
from bistable_sim.bag.schemas import SLIDER_STATE, shared_typestore
from bistable_sim.units import NS_PER_S

FLOAT_FIELDS = (
    "tau",
    "z",
    "z_dot",
    "x",
    "x_dot",
    "contact_force",
    "friction_force",
    "friction_coefficient",
    "belt_speed",
    "normal_load",
)

STATE_FIELDS: list[tuple[str, type]] = [
    ("stamp_ns", np.int64),
    ("segment", np.uint32),
    *((name, np.float64) for name in FLOAT_FIELDS),
    ("phase", np.uint8),
    ("stick", np.bool_),
]
STATE_DTYPE = np.dtype(STATE_FIELDS, align=True)
"""
One SliderState per row, its header stamp as integer nanoseconds.

``stamp_ns`` (int64): ``header.stamp`` as ``sec * 10**9 + nanosec``, simulated time on the
``/clock`` time line [ns]; ``segment`` (uint32); ``tau``, ``z``, ``z_dot`` (dimensionless
time, position, velocity); ``x`` [m], ``x_dot`` [m/s]; ``contact_force``, ``friction_force``
(units of k*h), ``friction_coefficient``, ``belt_speed``, ``normal_load`` (dimensionless), all
float64; ``phase`` (uint8, a ``core.model.Phase`` value) and ``stick`` (bool). The
``header.frame_id`` is not kept. Fields are aligned (``align=True``, so padded): select
fields by name, never by byte offset.
"""

ENCAPSULATION_LE = b"\x00\x01\x00\x00"
_INT32 = (-(2**31), 2**31 - 1)


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


@cache
def wire_dtype(frame_id_size: int, itemsize: int | None = None) -> np.dtype:
    """
    Return the structured dtype of one SliderState payload whose frame_id has ``frame_id_size`` bytes.

    ``frame_id_size`` excludes the NUL; ``itemsize`` (default: the minimal size) lets a
    batch of payloads with trailing padding be viewed too. Offsets include the 4-byte
    encapsulation header.
    """
    base = 4
    names: list[str] = ["encapsulation", "sec", "nanosec", "frame_id_len", "frame_id"]
    formats: list = [("u1", 4), "<i4", "<u4", "<u4", ("u1", frame_id_size + 1)]
    offsets = [0, base + 0, base + 4, base + 8, base + 12]
    pos = _align(12 + frame_id_size + 1, 4)
    names.append("segment")
    formats.append("<u4")
    offsets.append(base + pos)
    pos = _align(pos + 4, 8)
    for name in FLOAT_FIELDS:
        names.append(name)
        formats.append("<f8")
        offsets.append(base + pos)
        pos += 8
    names += ["phase", "stick"]
    formats += ["u1", "u1"]
    offsets += [base + pos, base + pos + 1]
    minimal = base + pos + 2
    if itemsize is None:
        itemsize = minimal
    if itemsize < minimal:
        raise BagError(
            f"itemsize must be at least {minimal} for a {frame_id_size}-byte frame_id, got {itemsize}"
        )
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": itemsize})


def _frame_id_bytes(frame_id: str) -> bytes:
    raw = frame_id.encode("utf-8")
    if b"\x00" in raw:
        raise BagError(f"frame_id must not contain NUL characters, got {frame_id!r}")
    return raw


def encode_buffer(states: np.ndarray, frame_id: str = "belt") -> tuple[bytes, int]:
    """
    Encode ``states`` (shape (n,), fields of ``STATE_DTYPE``) into one buffer of n payloads.

    Returns ``(buffer, size)``: payload ``i`` is ``buffer[i*size:(i+1)*size]``. Extra fields
    of ``states`` are ignored; a missing field or a stamp outside ROS time's int32 seconds
    raises ``BagError``.
    """
    states = np.asarray(states)
    size = payload_size(frame_id)
    out = np.empty((states.shape[0] if states.ndim == 1 else 0, size), dtype=np.uint8)
    encode_into(states, out, frame_id)
    return out.tobytes(), size


def payload_size(frame_id: str = "belt") -> int:
    """Return the size [bytes] of one SliderState payload with this ``frame_id``."""
    return wire_dtype(len(_frame_id_bytes(frame_id))).itemsize


@cache
def _wire_head(frame_id: bytes) -> tuple[int, int, int, np.ndarray]:
    """
    Return the constant parts of a payload's first 24 bytes for ``frame_id`` (at most 3 bytes, a 24-byte head).

    ``(word0, word1, word2, rest)``: the little-endian uint64 words at bytes 0, 8, 16 without
    ``sec`` (bits 32-63 of word 0) and ``nanosec`` (bits 0-31 of word 1), and for longer
    frame_ids ``rest``, the bytes from 16 up to ``segment`` (frame_id, NUL, padding).
    """
    pos = 12 + len(frame_id) + 1
    tail = np.frombuffer(frame_id + b"\x00" * (_align(pos, 4) - pos + 1), np.uint8)
    word0 = int.from_bytes(ENCAPSULATION_LE, "little")
    word1 = (len(frame_id) + 1) << 32
    padded = tail.tobytes() + b"\x00" * 8
    return word0, word1, int.from_bytes(padded[:8], "little"), tail


def encode_into(states: np.ndarray, out: np.ndarray, frame_id: str = "belt") -> None:
    """
    Write the SliderState CDR payloads of ``states`` (shape (n,), fields of ``STATE_DTYPE``) into ``out``.

    ``out`` is an (n, ``payload_size(frame_id)``) uint8 array with contiguous rows; every byte
    of it is written (padding zero), so it may come from ``np.empty`` or be reused. The bytes
    are ``encode_buffer``'s, and so rosbags' ``serialize_cdr``'s; errors as ``encode_buffer``.
    """
    if states.ndim != 1 or states.dtype.names is None:
        raise BagError(
            f"states must be a 1-d structured array with STATE_DTYPE fields, got {states.dtype} {states.shape}"
        )
    if states.dtype != STATE_DTYPE:
        missing = [name for name in STATE_DTYPE.names if name not in states.dtype.names]
        if missing:
            raise BagError(f"states lacks the fields {', '.join(missing)}")
    raw_id = _frame_id_bytes(frame_id)
    dtype = wire_dtype(len(raw_id))
    n = states.shape[0]
    if out.dtype != np.uint8 or out.shape != (n, dtype.itemsize) or (n and out.strides[1] != 1):
        raise BagError(f"out must be a ({n}, {dtype.itemsize}) uint8 array with contiguous rows, got "
                       f"{out.dtype} {out.shape}")
    if not n:
        return
    stamp = states["stamp_ns"].astype(np.int64)
    sec, nanosec = np.divmod(stamp, NS_PER_S)
    if sec.min() < _INT32[0] or sec.max() > _INT32[1]:
        raise BagError(f"stamp_ns must be within int32 seconds, got range [{stamp.min()}, {stamp.max()}] ns")
    if n < _FEW:
        _encode_fields(states, out, raw_id, dtype, sec, nanosec)
        return
    word0, word1, word2, tail = _wire_head(raw_id)
    # the head as little-endian words: encapsulation | sec << 32, nanosec | frame_id length << 32, frame_id ...
    np.bitwise_or(sec.view(np.uint64) << np.uint64(32), np.uint64(word0), out=_column(out, 0, "<u8"))
    np.bitwise_or(nanosec.view(np.uint64), np.uint64(word1), out=_column(out, 8, "<u8"))
    segment_at = dtype.fields["segment"][1]
    segment = states["segment"]
    if segment_at == 24 and segment.dtype == np.uint32 and segment[0] == segment[-1] and np.all(segment == segment[0]):
        # frame_id, NUL, padding and the one segment of them all: twelve constant bytes
        head = word2.to_bytes(8, "little") + int(segment[0]).to_bytes(4, "little")
        _column(out, 16, "V12")[:] = np.void(head)
    else:
        out[:, 16:segment_at] = tail
        _column(out, segment_at, "<u4")[:] = segment
    target = dtype.fields["tau"][1]  # the wire block: ten float64, phase, stick (uint8)
    if target > segment_at + 4:
        out[:, segment_at + 4:target] = 0
    source = _block_offset(states.dtype)
    if source is not None and states.flags.c_contiguous:
        # tau ... normal_load, phase, stick lie one after another in both layouts: one copy of the bytes
        rows = states.view(np.uint8).reshape(n, states.dtype.itemsize)
        _column(out, target, f"V{_BLOCK_SIZE}")[:] = _column(rows, source, f"V{_BLOCK_SIZE}")
    else:
        fields = out.view(dtype)[:, 0]
        for name in FLOAT_FIELDS:
            fields[name] = states[name]
        fields["phase"] = states["phase"]
        fields["stick"] = states["stick"].astype(bool)
    if dtype.itemsize > target + _BLOCK_SIZE:
        out[:, target + _BLOCK_SIZE:] = 0


# Below this many payloads, field by field is faster (fewer numpy calls; each column write is short).
_FEW = 128


def _encode_fields(states: np.ndarray, out: np.ndarray, raw_id: bytes, dtype: np.dtype, sec: np.ndarray,
                   nanosec: np.ndarray) -> None:
    """Write the payloads into ``out`` field by field (``encode_into`` for a few of them)."""
    fields = out.view(dtype)[:, 0]
    segment_at = dtype.fields["segment"][1]
    out[:, 16:segment_at] = _wire_head(raw_id)[3]  # frame_id, NUL and padding
    out[:, segment_at + 4:] = 0  # the padding before tau and after stick, if any
    fields["encapsulation"] = _ENCAPSULATION
    fields["sec"] = sec
    fields["nanosec"] = nanosec
    fields["frame_id_len"] = len(raw_id) + 1
    fields["segment"] = states["segment"]
    for name in FLOAT_FIELDS:
        fields[name] = states[name]
    fields["phase"] = states["phase"]
    fields["stick"] = states["stick"].astype(bool)


_ENCAPSULATION = np.frombuffer(ENCAPSULATION_LE, np.uint8)


def encode_states(states: np.ndarray, frame_id: str = "belt") -> list[bytes]:
    """
    Encode ``states`` (shape (n,), fields of ``STATE_DTYPE``) into n CDR payloads.

    All share ``frame_id``; the bytes equal rosbags' ``serialize_cdr`` of the same messages.
    """
    buffer, size = encode_buffer(states, frame_id)
    view = memoryview(buffer)
    return [bytes(view[i : i + size]) for i in range(0, len(buffer), size)]


@cache
def _event_head(frame_id_size: int) -> struct.Struct:
    """
    Return the struct of a StickSlipEvent payload up to its ``command`` string (frame_id of ``frame_id_size`` bytes).

    Encapsulation, ``sec``, ``nanosec``, frame_id length, frame_id and NUL, ``segment``,
    ``kind``, four float64, ``phase_before``, ``phase_after``, two float64 and the command's
    length; alignment counted from the end of the encapsulation, padding zero (``x``).
    """
    pos = 12 + frame_id_size + 1
    fmt = f"<4siII{frame_id_size + 1}s{_align(pos, 4) - pos}x"
    pos = _align(pos, 4) + 5  # segment, kind
    fmt += f"IB{_align(pos, 8) - pos}x"
    pos = _align(pos, 8) + 32 + 2  # tau, z, z_dot, contact_force, the two phases
    fmt += f"ddddBB{_align(pos, 8) - pos}x"
    pos = _align(pos, 8) + 16  # belt_speed, normal_load, then the command's length (aligned: pos % 8 == 0)
    return struct.Struct(fmt + "ddI")


@cache
def _event_tail(command_size: int, offset: int) -> struct.Struct:
    """Return the struct of the command bytes, NUL, padding and ``value`` after a command length ending at ``offset``."""
    pos = offset + command_size + 1
    return struct.Struct(f"<{command_size + 1}s{_align(pos, 8) - pos}xd")


def encode_event(stamp_ns: int, frame_id: str, segment: int, kind: int, tau: float, z: float, z_dot: float,
                 contact_force: float, phase_before: int, phase_after: int, belt_speed: float, normal_load: float,
                 command: str, value: float) -> bytes:
    """
    Return the CDR payload (little-endian) of one ``bistable_sim_msgs/msg/StickSlipEvent``, field by field.

    Byte for byte what rosbags' ``serialize_cdr`` gives (a test holds them together), in a few
    microseconds instead of some tens. The stamp must be within int32 seconds (``BagError``).
    """
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    if not _INT32[0] <= sec <= _INT32[1]:
        raise BagError(f"stamp_ns must be within int32 seconds, got {stamp_ns} ns")
    raw_id = _frame_id_bytes(frame_id)
    text = command.encode("utf-8")
    head = _event_head(len(raw_id))
    return (head.pack(ENCAPSULATION_LE, sec, nanosec, len(raw_id) + 1, raw_id, segment, kind, tau, z, z_dot,
                      contact_force, phase_before, phase_after, belt_speed, normal_load, len(text) + 1)
            + _event_tail(len(text), head.size - 4).pack(text, value))


def encode_event_rows(rows: Iterable[tuple], frame_id: str = "belt") -> list[bytes]:
    """
    Return ``encode_event`` of each row (its arguments after ``frame_id``, in order), one ``frame_id`` for all.

    A row is ``(stamp_ns, segment, kind, tau, z, z_dot, contact_force, phase_before, phase_after,
    belt_speed, normal_load, command, value)``; an empty command (the integrator's events) is
    packed by one struct. The same bytes as ``encode_event``, row by row.
    """
    raw_id = _frame_id_bytes(frame_id)
    head = _event_head(len(raw_id))
    empty = _event_without_command(len(raw_id))
    offset = head.size - 4
    id_len = len(raw_id) + 1
    low, high = _INT32
    out = []
    for stamp_ns, segment, kind, tau, z, z_dot, force, before, after, speed, load, command, value in rows:
        sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
        if not low <= sec <= high:
            raise BagError(f"stamp_ns must be within int32 seconds, got {stamp_ns} ns")
        if command:
            text = command.encode("utf-8")
            out.append(head.pack(ENCAPSULATION_LE, sec, nanosec, id_len, raw_id, segment, kind, tau, z, z_dot, force,
                                 before, after, speed, load, len(text) + 1)
                       + _event_tail(len(text), offset).pack(text, value))
        else:
            out.append(empty.pack(ENCAPSULATION_LE, sec, nanosec, id_len, raw_id, segment, kind, tau, z, z_dot, force,
                                  before, after, speed, load, 1, b"", value))
    return out


@cache
def _event_without_command(frame_id_size: int) -> struct.Struct:
    """Return the struct of a whole StickSlipEvent payload with an empty command (``_event_head`` and ``_event_tail``)."""
    head = _event_head(frame_id_size)
    return struct.Struct(head.format + _event_tail(0, head.size - 4).format.lstrip("<"))


def encode_time(stamp_ns: int) -> bytes:
    """Return the CDR payload of a message that is one ``builtin_interfaces/Time`` (``rosgraph_msgs/Clock``)."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    if not _INT32[0] <= sec <= _INT32[1]:
        raise BagError(f"stamp_ns must be within int32 seconds, got {stamp_ns} ns")
    return _TIME.pack(ENCAPSULATION_LE, sec, nanosec)


_TIME = struct.Struct("<4siI")

_BLOCK_FIELDS = (*FLOAT_FIELDS, "phase", "stick")
_BLOCK_SIZE = 8 * len(FLOAT_FIELDS) + 2
_ENCAPSULATION_LE_U4 = int.from_bytes(ENCAPSULATION_LE, "little")


def _column(rows: np.ndarray, offset: int, dtype: str) -> np.ndarray:
    """View the ``dtype`` value at byte ``offset`` of every row of ``rows`` (n, width), no copy."""
    item = np.dtype(dtype)
    return rows[:, offset : offset + item.itemsize].view(item)[:, 0]


@cache
def _block_offset(dtype: np.dtype) -> int | None:
    """
    Return the offset of ``tau`` in ``dtype`` if the wire's 82-byte block is laid out there too.

    That is ``tau`` ... ``normal_load`` (float64), ``phase`` (uint8), ``stick`` (bool), one after
    another without gaps; None otherwise.
    """
    fields = dtype.fields or {}
    if any(name not in fields for name in _BLOCK_FIELDS):
        return None
    start = fields["tau"][1]
    pos = start
    for name in _BLOCK_FIELDS:
        kind, offset = fields[name][:2]
        expected = np.dtype(np.bool_) if name == "stick" else np.dtype(np.uint8 if name == "phase" else "<f8")
        if offset != pos or kind != expected:
            return None
        pos += kind.itemsize
    return start


def _decode_layout(rows: np.ndarray, head: np.ndarray, wire: np.dtype, out: np.ndarray) -> None:
    """Decode ``rows`` (n, size), payloads of layout ``wire`` whose first 16 bytes are ``head``, into ``out``."""
    sec = _column(head, wire.fields["sec"][1], "<i4")
    nanosec = _column(head, wire.fields["nanosec"][1], "<u4")
    out["stamp_ns"] = sec.astype(np.int64) * NS_PER_S + nanosec
    out["segment"] = _column(rows, wire.fields["segment"][1], "<u4")
    target = _block_offset(out.dtype)
    if target is not None and out.flags.c_contiguous:
        # The ten floats, phase and stick are 82 contiguous bytes in both layouts: one memcpy
        # per row. CDR bools are bytes, any non-zero byte True: stored as 1.
        matrix = out.view(np.uint8).reshape(out.shape[0], out.dtype.itemsize)
        _column(matrix, target, f"V{_BLOCK_SIZE}")[:] = _column(rows, wire.fields["tau"][1], f"V{_BLOCK_SIZE}")
        if np.any(rows[:, wire.fields["stick"][1]] > 1):
            stick = matrix[:, target + _BLOCK_SIZE - 1]
            np.minimum(stick, 1, out=stick)
        return
    fields = rows.view(wire)[:, 0]
    for name in FLOAT_FIELDS:
        out[name] = fields[name]
    out["phase"] = fields["phase"]
    out["stick"] = fields["stick"] != 0


def decode_into(rows: np.ndarray, out: np.ndarray, *, start: int = 0) -> np.ndarray:
    """
    Decode SliderState payloads, ``rows[i, start:]`` for each row of ``rows``, into ``out[i]``.

    ``rows`` is an (n, width) uint8 array whose last axis is contiguous (rows may be strided,
    e.g. whole MCAP message records with the payload from column ``start``); ``out`` a 1-d
    array (n,) with the ``STATE_DTYPE`` fields (its other fields are left alone). Every payload
    that is little-endian CDR with a NUL-terminated frame_id is decoded from column views, a
    few numpy operations per frame_id length. Returns a bool mask (n,) of the rows decoded; the
    others (big-endian CDR, a malformed layout) are left as they were: decode those payloads
    with ``decode_states``.
    """
    if rows.ndim != 2 or rows.dtype != np.uint8 or (rows.shape[1] > 1 and rows.strides[1] != 1):
        raise BagError(f"rows must be a 2-d uint8 array with contiguous rows, got {rows.dtype} {rows.shape}")
    if out.shape != rows.shape[:1]:
        raise BagError(f"out must have shape ({rows.shape[0]},), got {out.shape}")
    payloads = rows[:, start:]
    size = payloads.shape[1]
    done = np.zeros(rows.shape[0], dtype=bool)
    if rows.shape[0] == 0 or size < 16:
        return done
    # Encapsulation, stamp and frame_id length: one pass over the rows, then contiguous.
    head = np.ascontiguousarray(payloads[:, :16])
    little = _column(head, 0, "<u4") == _ENCAPSULATION_LE_U4
    frame_id_len = _column(head, 12, "<u4")
    first = int(frame_id_len[0])
    if little.all() and np.all(frame_id_len == first):
        lengths = [first]
    else:
        lengths = np.unique(frame_id_len[little]).tolist()
    for length in lengths:
        if length < 1 or 16 + length > size:
            continue
        try:
            wire = wire_dtype(length - 1, size)
        except BagError:
            continue
        chosen = little & (frame_id_len == length) & (payloads[:, 16 + length - 1] == 0)
        if chosen.all():
            _decode_layout(payloads, head, wire, out)
        else:
            part = np.empty(int(chosen.sum()), dtype=STATE_DTYPE)
            _decode_layout(payloads[chosen], head[chosen], wire, part)
            for name in STATE_DTYPE.names:
                out[name][chosen] = part[name]
        done |= chosen
    return done


def decode_matrix(rows: np.ndarray) -> np.ndarray | None:
    """
    Decode an (n, size) uint8 array, one SliderState payload per row, into ``STATE_DTYPE``.

    Returns None (decode those payloads with ``decode_states`` instead) unless every row is
    little-endian CDR that ``decode_into`` decodes.
    """
    if rows.ndim != 2 or rows.dtype != np.uint8 or rows.shape[0] == 0 or rows.shape[1] < 16:
        return None
    out = np.empty(rows.shape[0], dtype=STATE_DTYPE)
    if rows.strides[1] != 1:
        rows = np.ascontiguousarray(rows)
    if not decode_into(rows, out).all():
        return None
    return out


def _decode_uniform(payloads: Sequence[bytes | memoryview]) -> np.ndarray | None:
    """Decode a batch sharing size, encapsulation and frame_id length; None if it does not."""
    size = len(payloads[0])
    if any(len(p) != size for p in payloads):
        return None
    rows = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), size)
    return decode_matrix(rows)


def _decode_each(payloads: Sequence[bytes | memoryview]) -> np.ndarray:
    store = shared_typestore()
    out = np.empty(len(payloads), dtype=STATE_DTYPE)
    for i, payload in enumerate(payloads):
        try:
            msg = store.deserialize_cdr(bytes(payload), SLIDER_STATE)
        except Exception as err:  # rosbags raises several exception types for malformed CDR
            raise BagError(f"payload {i} is not a valid SliderState CDR message: {err}") from err
        stamp = msg.header.stamp
        out[i] = (
            stamp.sec * NS_PER_S + stamp.nanosec,
            msg.segment,
            *(getattr(msg, name) for name in FLOAT_FIELDS),
            msg.phase,
            msg.stick,
        )
    return out


def decode_states(payloads: Sequence[bytes | memoryview]) -> np.ndarray:
    """
    Decode SliderState CDR payloads into a ``STATE_DTYPE`` array of shape (n,).

    A batch whose payloads share size and frame_id length is decoded in one numpy view; any
    other batch (mixed frame_ids, big-endian CDR) is deserialised message by message with
    rosbags, giving the same result more slowly. Malformed payloads raise ``BagError``.
    """
    if len(payloads) == 0:
        return np.empty(0, dtype=STATE_DTYPE)
    fast = _decode_uniform(payloads)
    if fast is not None:
        return fast
    return _decode_each(payloads)
