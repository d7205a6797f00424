"""
The records of a run: SliderState rows and StickSlipEvent records, built from the core's states, and their CDR bytes.

States are built in bulk as ``bag.cdr.STATE_DTYPE`` rows from the integrator's samples plus
the derived quantities of ``core.model``; events are ``EventRecord`` values. Both become CDR
payloads here (``bag.cdr`` for states, rosbags' serialiser for events), so the node and a
headless run publish and record the same bytes.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

from bistable_sim.bag.cdr import (
    FLOAT_FIELDS,
    STATE_DTYPE,
    encode_buffer,
    encode_event,
    encode_event_rows,
    encode_into,
    encode_states,
    payload_size,
)
from bistable_sim.bag.schemas import STICK_SLIP_EVENT, shared_typestore
from bistable_sim.core.hybrid import Event, EventKind
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params
from bistable_sim.units import NS_PER_S

FRAME_ID = "belt"
STATE_SIZE = payload_size(FRAME_ID)
"""The size [bytes] of one SliderState payload of frame ``belt``."""
# Phase values as plain ints: an IntEnum member's attribute lookup costs more than a comparison of a few samples.
_SLIP, _STICK, _DETACHED = int(Phase.SLIP), int(Phase.STICK), int(Phase.DETACHED)



@dataclass(frozen=True)
class EventRecord:
    """
    One StickSlipEvent, field for field (``stamp_ns`` is the header stamp, simulated time [ns]).

    ``belt_speed``/``normal_load`` are those in effect after the event; ``command``/``value``
    as ``StickSlipEvent.msg`` describes them per kind.
    """

    stamp_ns: int
    segment: int
    kind: int
    tau: float
    z: float
    z_dot: float
    contact_force: float
    phase_before: int
    phase_after: int
    belt_speed: float
    normal_load: float
    command: str = ""
    value: float = 0.0

    def as_dict(self) -> dict[str, object]:
        """Return the fields as a dict (the keys of ``analysis.series.EVENT_FIELDS`` plus ``command``)."""
        return asdict(self)


_FIELD_NAMES = tuple(field.name for field in fields(EventRecord))
_EVENT_FIELDS = operator.attrgetter(*_FIELD_NAMES)


def located_records(stamps_ns: list[int], kinds: list[int], taus: list[float], z: list[float], z_dot: list[float],
                    contact_force: list[float], phase_before: list[int], phase_after: list[int], *, segment: int,
                    params: Params) -> list[EventRecord]:
    """
    Return the records of events the integrator located, from their fields as lists of Python numbers, in order.

    Equal to ``EventRecord(...)`` of each (``event_record``'s values). A frozen dataclass sets
    its fields one ``object.__setattr__`` at a time (some microseconds for thirteen): these
    are made with their ``__dict__`` filled directly instead (the fields in their order).
    """
    new = object.__new__
    base = {"stamp_ns": 0, "segment": int(segment), "kind": 0, "tau": 0.0, "z": 0.0, "z_dot": 0.0,
            "contact_force": 0.0, "phase_before": 0, "phase_after": 0, "belt_speed": float(params.V),
            "normal_load": float(params.n), "command": "", "value": 0.0}
    out = []
    for row in zip(stamps_ns, kinds, taus, z, z_dot, contact_force, phase_before, phase_after, strict=True):
        record = new(EventRecord)
        fields_of = record.__dict__
        fields_of.update(base)
        (fields_of["stamp_ns"], fields_of["kind"], fields_of["tau"], fields_of["z"], fields_of["z_dot"],
         fields_of["contact_force"], fields_of["phase_before"], fields_of["phase_after"]) = row
        out.append(record)
    return out


def event_record(event: Event, *, stamp_ns: int, segment: int, params: Params) -> EventRecord:
    """Return the record of an event the integrator located."""
    return EventRecord(
        stamp_ns=int(stamp_ns), segment=int(segment), kind=int(event.kind), tau=float(event.tau),
        z=float(event.z), z_dot=float(event.z_dot), contact_force=float(event.contact_force),
        phase_before=int(event.phase_before), phase_after=int(event.phase_after),
        belt_speed=float(params.V), normal_load=float(params.n),
    )


def instant_record(kind: EventKind, *, stamp_ns: int, segment: int, tau: float, z: float, z_dot: float,
                   contact_force: float, phase_before: int, phase_after: int, params: Params,
                   command: str = "", value: float = 0.0) -> EventRecord:
    """Return the record of an event the run makes itself (command, reset, parameter change, status)."""
    return EventRecord(
        stamp_ns=int(stamp_ns), segment=int(segment), kind=int(kind), tau=float(tau), z=float(z),
        z_dot=float(z_dot), contact_force=float(contact_force), phase_before=int(phase_before),
        phase_after=int(phase_after), belt_speed=float(params.V), normal_load=float(params.n),
        command=str(command), value=float(value),
    )


def state_rows(samples: np.ndarray, stamps_ns: np.ndarray, *, segment: int, params: Params) -> np.ndarray:
    """
    Build SliderState rows (``bag.cdr.STATE_DTYPE``, shape (k,)) from integrator samples.

    ``samples`` has shape (k, 4): tau, z, z_dot, phase, as ``core.hybrid.advance`` returns
    them; ``stamps_ns`` (k,) their simulated times. Physical fields: ``x = h*z``,
    ``x_dot = h*omega*z_dot``; forces and the friction coefficient are ``core.model``'s
    for the phase of each sample (``derived_forces``).
    """
    samples = np.asarray(samples, dtype=np.float64).reshape(-1, 4)
    rows = np.zeros(samples.shape[0], dtype=STATE_DTYPE)
    fill_state_rows(rows, samples, stamps_ns, segment=segment, params=params)
    return rows


# STATE_DTYPE as 13 eight-byte words: stamp_ns, segment (and padding), the ten float64, phase and stick (and padding).
_WORDS = STATE_DTYPE.itemsize // 8
_LAYOUT = [(name, STATE_DTYPE.fields[name][1]) for name in STATE_DTYPE.names]
_WORD_LAYOUT = _WORDS * 8 == STATE_DTYPE.itemsize and _LAYOUT == [
    ("stamp_ns", 0), ("segment", 8), *((name, 16 + 8 * i) for i, name in enumerate(FLOAT_FIELDS)),
    ("phase", 96), ("stick", 97)]


# The last word for each phase value: phase in its low byte, stick (phase == STICK) in the next (little-endian).
_PHASE_WORDS = np.arange(256, dtype=np.int64) | (np.arange(256) == _STICK).astype(np.int64) << 8


def fill_state_rows(rows: np.ndarray, samples: np.ndarray, stamps_ns: np.ndarray, *, segment: int,
                    params: Params) -> None:
    """
    Write ``state_rows(samples, stamps_ns, ...)`` into ``rows`` (``STATE_DTYPE``, shape (k,), contiguous, e.g. a slice).

    ``samples`` (k, 4) float64 as ``state_rows`` takes them. Every field is written; the
    padding bytes are zero as well (the rows may come from ``np.empty``).
    """
    k = samples.shape[0]
    if rows.shape != (k,) or rows.dtype != STATE_DTYPE or not rows.flags.c_contiguous:
        raise ValueError(f"rows must be a contiguous STATE_DTYPE array of shape ({k},), got {rows.dtype} {rows.shape}")
    if not k:
        return
    phases = samples[:, 3].astype(np.uint8)
    contact, friction, coefficient = derived_forces(samples[:, 1], samples[:, 2], phases, params)
    if not _WORD_LAYOUT or k < _FEW:
        _fill_fields(rows, samples, stamps_ns, phases, contact, friction, coefficient, segment, params)
        return
    # The rows as (k, 13) eight-byte words; the words holding segment and phase/stick are written
    # whole, so their padding is zero. Runs of bytes go as one void item per row (one copy each).
    words = rows.view(np.int64).reshape(k, _WORDS)
    floats = words.view(np.float64)
    words[:, 0] = stamps_ns
    words[:, 1] = np.uint32(segment)
    if samples.flags.c_contiguous:
        _void_column(words, 2, 3)[:] = _void_column(samples, 0, 3)
    else:
        floats[:, 2:5] = samples[:, :3]
    np.multiply(params.h, samples[:, 1], out=floats[:, 5])
    np.multiply(params.h * params.omega, samples[:, 2], out=floats[:, 6])
    floats[:, 7] = contact
    floats[:, 8] = friction
    floats[:, 9] = coefficient
    floats[:, 10] = params.V
    floats[:, 11] = params.n
    np.take(_PHASE_WORDS, phases, out=words[:, 12])


def _void_column(matrix: np.ndarray, start: int, count: int) -> np.ndarray:
    """View words ``start`` to ``start + count - 1`` of each row of ``matrix`` ((k, m), 8-byte items, contiguous) as one void item, (k,)."""
    return matrix[:, start:start + count].view(f"V{8 * count}")[:, 0]


# Below this many rows, field by field is faster (fewer numpy calls; each column write is short).
_FEW = 128


def _fill_fields(rows: np.ndarray, samples: np.ndarray, stamps_ns: np.ndarray, phases: np.ndarray,
                 contact: np.ndarray, friction: np.ndarray, coefficient: np.ndarray, segment: int,
                 params: Params) -> None:
    """Write the rows field by field (``fill_state_rows`` for a layout other than the 13 words)."""
    rows.view(np.uint8)[:] = 0
    rows["stamp_ns"] = stamps_ns
    rows["segment"] = segment
    rows["tau"] = samples[:, 0]
    rows["z"] = samples[:, 1]
    rows["z_dot"] = samples[:, 2]
    rows["x"] = params.h * samples[:, 1]
    rows["x_dot"] = (params.h * params.omega) * samples[:, 2]
    rows["belt_speed"] = params.V
    rows["normal_load"] = params.n
    rows["phase"] = phases
    rows["stick"] = phases == _STICK
    rows["contact_force"] = contact
    rows["friction_force"] = friction
    rows["friction_coefficient"] = coefficient


def derived_forces(z: np.ndarray, z_dot: np.ndarray, phases: np.ndarray,
                   params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return contact force ``R``, friction force and friction coefficient, each shape (k,), for k states.

    The vectorised form of ``core.model.contact_force``, ``friction_force`` and
    ``friction_coefficient_in_phase`` (the paper's eqs. 5 and 11), equal to them to rounding
    (a test holds them together).
    """
    p = params
    # The expressions of the docstring's functions, operation for operation, in as few buffers:
    # zz = z*z; spring = 1 - alpha/sqrt(zz + 1); contact = (n - spring) - zeta*z/(zz + 1)*z_dot;
    # mu = mu_k + (mu_s - mu_k)*exp(-d*|V - z_dot|); held = zeta*zz/(zz + 1)*V + spring*z.
    zz = np.multiply(z, z)
    zz1 = np.add(zz, 1.0)
    spring = np.sqrt(zz1)
    np.divide(p.alpha, spring, out=spring)
    np.subtract(1.0, spring, out=spring)
    contact = np.multiply(p.zeta, z)
    np.divide(contact, zz1, out=contact)
    np.multiply(contact, z_dot, out=contact)
    np.subtract(np.subtract(p.n, spring), contact, out=contact)
    mu = np.subtract(p.V, z_dot)
    np.abs(mu, out=mu)
    np.multiply(-p.d, mu, out=mu)
    np.exp(mu, out=mu)
    np.multiply(p.mu_s - p.mu_k, mu, out=mu)
    np.add(p.mu_k, mu, out=mu)
    held = np.multiply(p.zeta, zz, out=zz)
    np.divide(held, zz1, out=held)
    np.multiply(held, p.V, out=held)
    np.add(held, np.multiply(spring, z, out=zz1), out=held)
    # the phases are exclusive: stick holds, detached is free, slip is kinetic friction, overshoot its opposite
    stick, detached = phases == _STICK, phases == _DETACHED
    friction = np.multiply(mu, contact)
    kinetic = phases == _SLIP
    if not kinetic.all():
        np.negative(friction, out=friction, where=~kinetic)
    np.copyto(friction, 0.0, where=detached)
    np.copyto(friction, held, where=stick)
    coefficient = mu.copy()
    np.copyto(coefficient, 0.0, where=detached)
    np.copyto(coefficient, p.mu_s, where=stick)
    return contact, friction, coefficient


def state_row(tau: float, z: float, z_dot: float, phase: int, stamp: int, *, segment: int, params: Params) -> np.ndarray:
    """Build one SliderState row (shape (1,)) from a single state."""
    return state_rows(np.array([[tau, z, z_dot, float(phase)]]), np.array([stamp], dtype=np.int64),
                      segment=segment, params=params)


def encode_state_rows(rows: np.ndarray) -> list[bytes]:
    """Return the SliderState CDR payloads of ``rows`` (``STATE_DTYPE``), frame ``belt``."""
    return encode_states(rows, FRAME_ID)


def encode_events(records: Sequence[EventRecord]) -> list[bytes]:
    """Return the StickSlipEvent CDR payloads (little-endian, as rclpy publishes them) of ``records`` (``bag.cdr.encode_event``)."""
    return encode_event_rows(map(_EVENT_FIELDS, records), FRAME_ID)


def encode_events_one_by_one(records: Sequence[EventRecord]) -> list[bytes]:
    """Return ``encode_events(records)`` through ``bag.cdr.encode_event``, one call per record (what tests compare with)."""
    return [encode_event(e.stamp_ns, FRAME_ID, e.segment, e.kind, e.tau, e.z, e.z_dot, e.contact_force, e.phase_before,
                         e.phase_after, e.belt_speed, e.normal_load, e.command, e.value) for e in records]


def encode_events_reference(records: Sequence[EventRecord]) -> list[bytes]:
    """Return ``encode_events(records)`` through rosbags' serialiser (the reference the tests compare with)."""
    store = shared_typestore()
    msg_type = store.types[STICK_SLIP_EVENT]
    header_type = store.types["std_msgs/msg/Header"]
    time_type = store.types["builtin_interfaces/msg/Time"]
    payloads = []
    for e in records:
        sec, nanosec = divmod(int(e.stamp_ns), NS_PER_S)
        msg = msg_type(
            header=header_type(stamp=time_type(sec=sec, nanosec=nanosec), frame_id=FRAME_ID),
            segment=e.segment, kind=e.kind, tau=e.tau, z=e.z, z_dot=e.z_dot,
            contact_force=e.contact_force, phase_before=e.phase_before, phase_after=e.phase_after,
            belt_speed=e.belt_speed, normal_load=e.normal_load, command=e.command, value=e.value,
        )
        payloads.append(bytes(store.serialize_cdr(msg, STICK_SLIP_EVENT)))
    return payloads


def events_array(records: Sequence[EventRecord]) -> tuple[np.ndarray, list[str]]:
    """Return records as ``bag.reader.EVENTS_DTYPE``-like columns without log time: (structured array, commands)."""
    dtype = np.dtype([("stamp_ns", np.int64), ("segment", np.uint32), ("kind", np.uint8), ("tau", np.float64),
                      ("z", np.float64), ("z_dot", np.float64), ("contact_force", np.float64),
                      ("phase_before", np.uint8), ("phase_after", np.uint8), ("belt_speed", np.float64),
                      ("normal_load", np.float64), ("value", np.float64)])
    out = np.zeros(len(records), dtype=dtype)
    for i, e in enumerate(records):
        out[i] = (e.stamp_ns, e.segment, e.kind, e.tau, e.z, e.z_dot, e.contact_force, e.phase_before,
                  e.phase_after, e.belt_speed, e.normal_load, e.value)
    return out, [e.command for e in records]


@dataclass(frozen=True)
class EncodedOutput:
    """
    State rows and events as the CDR payloads published and recorded, and the order they go out in.

    ``states`` holds the n SliderState payloads back to back, ``size`` bytes each (payload ``i``
    is ``states[i*size:(i+1)*size]``), ``stamps_ns`` (n,) their stamps; ``events`` the
    StickSlipEvent payloads as ``(position, payload, stamp_ns)``, in order, each going out
    after the first ``position`` states.
    """

    states: bytes
    size: int
    stamps_ns: np.ndarray
    events: list[tuple[int, bytes, int]]

    def pieces(self) -> list[tuple[int, int, bytes | None, int]]:
        """Return the order: ``(lo, hi, None, 0)`` for states ``lo`` to ``hi - 1``, ``(i, i, payload, stamp_ns)`` for an event."""
        out: list[tuple[int, int, bytes | None, int]] = []
        lo = 0
        for position, payload, stamp in self.events:
            if position > lo:
                out.append((lo, position, None, 0))
                lo = position
            out.append((lo, lo, payload, stamp))
        n = len(self.stamps_ns)
        if n > lo:
            out.append((lo, n, None, 0))
        return out


def encode_state_buffer(rows: np.ndarray) -> tuple[bytes, int]:
    """Return the SliderState CDR payloads of ``rows`` (``STATE_DTYPE``, frame ``belt``) back to back, and their size."""
    return encode_buffer(rows, FRAME_ID)


def encode_state_into(rows: np.ndarray, out: np.ndarray) -> None:
    """Write the SliderState CDR payloads of ``rows`` (``STATE_DTYPE``, (k,), frame ``belt``) into ``out`` ((k, ``STATE_SIZE``) uint8)."""
    encode_into(rows, out, FRAME_ID)


_NO_STAMPS = np.zeros(0, dtype=np.int64)


def encode_output(states: np.ndarray, events: Sequence[EventRecord], payloads: bytes | None = None,
                  size: int = 0) -> EncodedOutput:
    """
    Encode state rows (``STATE_DTYPE``, in stamp order) and event records, merged in stamp order.

    Events come first on a tie (a sample at an event's time shows the state after it), events
    of one stamp in their given order. The node publishes and records in this order, a
    headless run records in it. ``payloads`` (``size`` bytes each): the rows' payloads already
    encoded (``encode_state_buffer``; ``sim.runtime.Output.payloads``), else they are encoded here.
    """
    if len(states):
        if payloads is None or len(payloads) != len(states) * size:
            payloads, size = encode_buffer(states, FRAME_ID)
        buffer = payloads
        stamps = np.asarray(states["stamp_ns"], dtype=np.int64)
    else:
        buffer, size, stamps = b"", 0, _NO_STAMPS
    if not events:
        return EncodedOutput(buffer, size, stamps, [])
    event_stamps = [e.stamp_ns for e in events]
    order = sorted(range(len(events)), key=event_stamps.__getitem__)
    payloads = encode_events(events)
    positions = np.searchsorted(stamps, [event_stamps[i] for i in order], side="left").tolist()
    return EncodedOutput(buffer, size, stamps,
                         [(position, payloads[i], event_stamps[i]) for position, i in zip(positions, order, strict=True)])
