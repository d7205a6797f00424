"""
The vector field, written once: force law, friction law and contact force ``R``.

All quantities are dimensionless (the paper's eq. 4 and 11). Plain ``math`` on floats, so that
the same source serves ``core.model``'s scalar functions, the pure-Python integrator (the test
oracle) and the compiled kernel (``core.kernel`` compiles these very functions with numba; the
generated Runge-Kutta stages call them). The arithmetic order is part of the definition: the
engines test phase boundaries with these values and must agree to the last bit.

The spring-damper factor ``u = zeta*z_dot*z/(z^2+1) + 1 - alpha/sqrt(z^2+1)`` carries both forces:
the tangential spring-dashpot force is ``u*z`` and the normal contact force is ``R = n - u``.
"""

from __future__ import annotations

import math

# Cap of the Stribeck exponent continued past z_dot = V: a trial stage far on the other side
# then gives a huge but finite force (the step is rejected) instead of an overflow.
EXP_CAP = 50.0


def spring_damper_factor(z: float, z_dot: float, zeta: float, alpha: float) -> float:
    """Return ``u = zeta*z_dot*z/(z^2+1) - alpha/sqrt(z^2+1) + 1`` (tangential force = ``u*z``, ``R = n - u``)."""
    q = z * z + 1.0
    return zeta * z_dot * z / q - alpha / math.sqrt(q) + 1.0


def tangential_force(z: float, z_dot: float, zeta: float, alpha: float) -> float:
    """Return the horizontal spring-dashpot force ``zeta*z^2/(z^2+1)*z_dot + (1-alpha/sqrt(z^2+1))*z``."""
    return spring_damper_factor(z, z_dot, zeta, alpha) * z


def contact_force(z: float, z_dot: float, zeta: float, alpha: float, n: float) -> float:
    """Return the normal contact force ``R = n - (1-alpha/sqrt(z^2+1)) - zeta*z/(z^2+1)*z_dot`` (eq. 11)."""
    return n - spring_damper_factor(z, z_dot, zeta, alpha)


def contact_force_rate(z: float, z_dot: float, z_ddot: float, zeta: float, alpha: float) -> float:
    """Return ``dR/dtau`` along a motion with velocity ``z_dot`` and acceleration ``z_ddot``."""
    zz = z * z
    q = zz + 1.0
    return -alpha * z / (q * math.sqrt(q)) * z_dot - zeta * ((1.0 - zz) / (q * q) * z_dot * z_dot + z / q * z_ddot)


def net_force_slip(z: float, V: float, zeta: float, alpha: float, n: float, mu_s: float) -> float:
    """Return the stick-phase net force on the slipping-back side ``F_req - mu_s*R`` at ``z_dot = V``."""
    return tangential_force(z, V, zeta, alpha) - mu_s * contact_force(z, V, zeta, alpha, n)


def net_force_overshoot(z: float, V: float, zeta: float, alpha: float, n: float, mu_s: float) -> float:
    """Return the stick-phase net force on the overshooting side ``-F_req - mu_s*R`` at ``z_dot = V``."""
    return -tangential_force(z, V, zeta, alpha) - mu_s * contact_force(z, V, zeta, alpha, n)


def friction_coefficient(v_rel: float, mu_s: float, mu_k: float, d: float) -> float:
    """Return the Stribeck coefficient ``mu_k + (mu_s - mu_k)*exp(-d*|v_rel|)`` at ``v_rel = V - z_dot`` (eq. 5)."""
    return mu_k + (mu_s - mu_k) * math.exp(-d * abs(v_rel))


def phase_acceleration(
    z: float, z_dot: float, zeta: float, alpha: float, n: float,
    sign_d: float, sign_dV: float, smu_k: float, sdmu: float,
) -> float:
    """
    Return ``z''`` of a smooth phase: ``-u*z + sign*mu*R`` with the Stribeck law continued smoothly.

    ``sign`` is +1 in slip, -1 in overshoot, 0 detached; the constants are ``sign_d = sign*d``,
    ``sign_dV = sign*d*V``, ``smu_k = sign*mu_k``, ``sdmu = sign*(mu_s - mu_k)`` (``phase_constants``).
    ``sign*mu = smu_k + sdmu*exp(sign*d*(z_dot - V))`` equals ``sign*(mu_k + dmu*exp(-d*|V - z_dot|))`` on
    the phase's own side and continues it past ``z_dot = V`` (Runge-Kutta stages that step across
    must not see the kink of ``|V - z_dot|``); the exponent is capped at ``EXP_CAP``.
    """
    u = spring_damper_factor(z, z_dot, zeta, alpha)
    x = sign_d * z_dot - sign_dV
    mu = smu_k + sdmu * math.exp(x if x < EXP_CAP else EXP_CAP)
    return mu * (n - u) - u * z


def phase_constants(sign: float, V: float, mu_s: float, mu_k: float, d: float) -> tuple[float, float, float, float]:
    """Return ``(sign_d, sign_dV, smu_k, sdmu)`` of ``phase_acceleration`` for friction sign ``sign``."""
    sign_d = sign * d
    return sign_d, sign_d * V, sign * mu_k, sign * (mu_s - mu_k)
