"""
The records of a run: SliderState rows and StickSlipEvent records, built from the core's states, and their CDR bytes.

States are built in bulk as ``bag.cdr.STATE_DTYPE`` rows from the integrator's samples plus
the derived quantities of ``core.model``; events are ``EventRecord`` values. Both become CDR
payloads here (``bag.cdr`` for states, rosbags' serialiser for events), so the node and a
headless run publish and record the same bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from bistable_sim.bag.cdr import STATE_DTYPE, encode_buffer, encode_event, encode_states
from bistable_sim.bag.schemas import STICK_SLIP_EVENT, shared_typestore
from bistable_sim.core.hybrid import Event, EventKind
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params
from bistable_sim.units import NS_PER_S

FRAME_ID = "belt"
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
    rows["stamp_ns"] = stamps_ns
    rows["segment"] = segment
    rows["tau"] = samples[:, 0]
    rows["z"] = samples[:, 1]
    rows["z_dot"] = samples[:, 2]
    rows["x"] = params.h * samples[:, 1]
    rows["x_dot"] = (params.h * params.omega) * samples[:, 2]
    rows["belt_speed"] = params.V
    rows["normal_load"] = params.n
    phases = samples[:, 3].astype(np.uint8)
    rows["phase"] = phases
    rows["stick"] = phases == _STICK
    contact, friction, coefficient = derived_forces(samples[:, 1], samples[:, 2], phases, params)
    rows["contact_force"] = contact
    rows["friction_force"] = friction
    rows["friction_coefficient"] = coefficient
    return rows


def derived_forces(z: np.ndarray, z_dot: np.ndarray, phases: np.ndarray,
                   params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return contact force ``R``, friction force and friction coefficient, each shape (k,), for k states.

    The vectorised form of ``core.model.contact_force``, ``friction_force`` and
    ``friction_coefficient_in_phase`` (the paper's eqs. 5 and 11), equal to them to rounding
    (a test holds them together).
    """
    p = params
    zz = z * z
    spring = 1.0 - p.alpha / np.sqrt(zz + 1.0)
    contact = p.n - spring - p.zeta * z / (zz + 1.0) * z_dot
    mu = p.mu_k + (p.mu_s - p.mu_k) * np.exp(-p.d * np.abs(p.V - z_dot))
    held = p.zeta * zz / (zz + 1.0) * p.V + spring * z
    stick, detached, slip = phases == _STICK, phases == _DETACHED, phases == _SLIP
    # the phases are exclusive: each element is np.select's pick, with fewer temporaries
    kinetic = mu * contact
    friction = np.where(stick, held, np.where(detached, 0.0, np.where(slip, kinetic, -kinetic)))
    coefficient = np.where(stick, p.mu_s, np.where(detached, 0.0, mu))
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
