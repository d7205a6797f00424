"""
Conversions between the numerical core's results and bistable_sim's ROS messages.

States go out in bulk as CDR payloads (``bag.cdr``), built from the integrator's samples
plus the derived quantities of ``core.model``; events and commands are low-rate and use
rclpy message objects.
"""

from __future__ import annotations

import numpy as np
from bistable_sim_msgs.msg import StickSlipEvent
from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from bistable_sim.bag.cdr import STATE_DTYPE
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params
from bistable_sim.units import NS_PER_S

FRAME_ID = "belt"


def ros_time(stamp_ns: int) -> Time:
    """Return ``builtin_interfaces/Time`` for a non-negative stamp in nanoseconds."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def stamp_ns(time: Time) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return time.sec * NS_PER_S + time.nanosec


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
    rows["stick"] = phases == Phase.STICK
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
    stick, detached, slip = phases == Phase.STICK, phases == Phase.DETACHED, phases == Phase.SLIP
    friction = np.select([stick, detached, slip], [held, 0.0, mu * contact], default=-mu * contact)
    coefficient = np.select([stick, detached], [p.mu_s, 0.0], default=mu)
    return contact, friction, coefficient


def state_row(tau: float, z: float, z_dot: float, phase: int, stamp: int, *, segment: int, params: Params) -> np.ndarray:
    """Build one SliderState row (shape (1,)) from a single state."""
    return state_rows(np.array([[tau, z, z_dot, float(phase)]]), np.array([stamp], dtype=np.int64),
                      segment=segment, params=params)


def event_message(
    kind: int,
    *,
    tau: float,
    z: float,
    z_dot: float,
    contact_force: float,
    phase_before: int,
    phase_after: int,
    stamp: int,
    segment: int,
    params: Params,
    command: str = "",
    value: float = 0.0,
) -> StickSlipEvent:
    """Build a StickSlipEvent; ``belt_speed``/``normal_load`` are those of ``params`` (in effect after it)."""
    return StickSlipEvent(
        header=Header(stamp=ros_time(stamp), frame_id=FRAME_ID),
        segment=segment,
        kind=int(kind),
        tau=float(tau),
        z=float(z),
        z_dot=float(z_dot),
        contact_force=float(contact_force),
        phase_before=int(phase_before),
        phase_after=int(phase_after),
        belt_speed=params.V,
        normal_load=params.n,
        command=command,
        value=float(value),
    )
