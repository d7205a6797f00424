"""
The model of the mechanism: friction, forces and the vector field of each phase.

All quantities are dimensionless (the paper's eq. 4 and 11): time tau = omega*t, position
z = x/h, forces in units of k*h. Functions take scalars; the laws themselves (force, friction,
``R``) are written once in ``core.field``, which the integrators and the compiled kernel use too.
"""

from __future__ import annotations

import math
from enum import IntEnum

from bistable_sim.core import field
from bistable_sim.core.params import Params


class Phase(IntEnum):
    """Phase of motion; values equal the ``PHASE_*`` constants of ``SliderState.msg``."""

    SLIP = 0
    STICK = 1
    OVERSHOOT = 2
    DETACHED = 3


def spring_factor(z: float, alpha: float) -> float:
    """Return ``1 - alpha/sqrt(z^2+1)``: spring force per unit length along the spring."""
    return 1.0 - alpha / math.sqrt(z * z + 1.0)


def friction_coefficient(v_rel: float, params: Params) -> float:
    """
    Return the Stribeck friction coefficient at relative speed ``v_rel = V - z_dot``.

    ``mu = mu_k + (mu_s - mu_k) * exp(-d*|v_rel|)`` (the paper's eq. 5).
    """
    return field.friction_coefficient(v_rel, params.mu_s, params.mu_k, params.d)


def tangential_force(z: float, z_dot: float, params: Params) -> float:
    """
    Return the horizontal spring-dashpot force ``zeta*z^2/(z^2+1)*z_dot + (1-alpha/sqrt(z^2+1))*z``.

    It acts on the slider with a minus sign: ``z'' = -tangential_force + friction``.
    """
    return field.tangential_force(z, z_dot, params.zeta, params.alpha)


def contact_force(z: float, z_dot: float, params: Params) -> float:
    """Return the normal contact force ``R = n - (1-alpha/sqrt(z^2+1)) - zeta*z/(z^2+1)*z_dot`` (eq. 11)."""
    return field.contact_force(z, z_dot, params.zeta, params.alpha, params.n)


def slip_acceleration(z: float, z_dot: float, params: Params) -> float:
    """Return ``z''`` in slip (``z_dot < V``): friction ``mu*R`` pushes in the belt's direction."""
    mu = friction_coefficient(params.V - z_dot, params)
    return -tangential_force(z, z_dot, params) + mu * contact_force(z, z_dot, params)


def overshoot_acceleration(z: float, z_dot: float, params: Params) -> float:
    """Return ``z''`` in overshoot (``z_dot > V``): friction ``mu*R`` acts against the belt."""
    mu = friction_coefficient(params.V - z_dot, params)
    return -tangential_force(z, z_dot, params) - mu * contact_force(z, z_dot, params)


def detached_acceleration(z: float, z_dot: float, params: Params) -> float:
    """Return ``z''`` without contact (``R <= 0``): no friction."""
    return -tangential_force(z, z_dot, params)


def acceleration(z: float, z_dot: float, phase: Phase, params: Params) -> float:
    """Return ``z''`` in the given phase (0 in stick, where ``z_dot = V`` is held)."""
    if phase is Phase.SLIP:
        return slip_acceleration(z, z_dot, params)
    if phase is Phase.OVERSHOOT:
        return overshoot_acceleration(z, z_dot, params)
    if phase is Phase.DETACHED:
        return detached_acceleration(z, z_dot, params)
    return 0.0


def required_stick_force(z: float, params: Params) -> float:
    """
    Return the friction force needed to hold the slider on the belt at ``z`` (``z_dot = V``).

    ``F_req = zeta*z^2/(z^2+1)*V + (1-alpha/sqrt(z^2+1))*z``: positive when the spring-dashpot
    pulls the slider back (friction must push forward), negative when it pushes it forward.
    """
    return tangential_force(z, params.V, params)


def stick_contact_force(z: float, params: Params) -> float:
    """Return the contact force ``R`` while stuck at ``z`` (``z_dot = V``)."""
    return contact_force(z, params.V, params)


def net_force_slip(z: float, params: Params) -> float:
    """
    Return the paper's stick-phase net force on the slipping-back side, ``F_req - mu_s*R``.

    Stick holds on this side while it is negative; its zero is the stick-to-slip point (Fig. 9).
    """
    return field.net_force_slip(z, params.V, params.zeta, params.alpha, params.n, params.mu_s)


def net_force_overshoot(z: float, params: Params) -> float:
    """
    Return the stick-phase net force on the overshooting side, ``-F_req - mu_s*R``.

    Stick holds on this side while it is negative; its zero is where overshoot would start.
    """
    return field.net_force_overshoot(z, params.V, params.zeta, params.alpha, params.n, params.mu_s)


def stick_holds(z: float, params: Params) -> bool:
    """
    Tell whether static friction can keep the slider on the belt at position ``z``.

    Stick holds while contact is kept and the tangential spring-damper force stays within
    ``mu_s * R`` (the paper's eq. 4 with ``z_dot = V``).
    """
    R = stick_contact_force(z, params)
    return R > 0.0 and abs(required_stick_force(z, params)) <= params.mu_s * R


def friction_force(z: float, z_dot: float, phase: Phase, params: Params) -> float:
    """Return the friction force on the slider (positive in the belt's direction) in ``phase``."""
    if phase is Phase.STICK:
        return required_stick_force(z, params)
    if phase is Phase.DETACHED:
        return 0.0
    mu_R = friction_coefficient(params.V - z_dot, params) * contact_force(z, z_dot, params)
    return mu_R if phase is Phase.SLIP else -mu_R


def friction_coefficient_in_phase(z_dot: float, phase: Phase, params: Params) -> float:
    """Return the friction coefficient in effect: ``mu_s`` in stick, 0 detached, Stribeck else."""
    if phase is Phase.STICK:
        return params.mu_s
    if phase is Phase.DETACHED:
        return 0.0
    return friction_coefficient(params.V - z_dot, params)


def energy(z: float, z_dot: float, alpha: float) -> float:
    """
    Return the mechanical energy ``z_dot^2/2 + (sqrt(z^2+1) - alpha)^2/2`` (units of k*h^2).

    Conserved when ``zeta = 0`` and friction is absent (detached motion).
    """
    return 0.5 * z_dot * z_dot + 0.5 * (math.sqrt(z * z + 1.0) - alpha) ** 2
