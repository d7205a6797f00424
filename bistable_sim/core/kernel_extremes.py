"""
Extremes of a dense trajectory, compiled: the ranges of ``z`` and ``z_dot`` and the least contact force.

All quantities are dimensionless. ``segment_extremes`` is ``orbits._segment_extremes`` for one
dense segment row in ``core.kernel``'s layout (t0, t1, phase, h, z0, v0, 7 + 7 Horner
coefficients; stick: h = 0 and the line ``z0 + v0*(tau - t0)``), operation for operation: nine
equally spaced samples per smooth segment, Brent's method (``kernel_roots``) on each sub-interval
where ``z_dot`` or the acceleration changes sign, scipy's bounded minimiser for the least contact
force around the smallest sample (in stick over the whole line); ``min``/``max`` with Python's
semantics (the second argument only if strictly smaller/larger). The running extremes live in a
length-5 array (``new_extremes``): z_min, z_max, z_dot_min, z_dot_max, min_contact_force. A root
that does not converge is reported (``extremes`` returns ``ok`` False; the caller then runs the
Python definition, which raises as before).
"""

from __future__ import annotations

import math

import numpy as np

from bistable_sim.core import kernel_roots as kr
from bistable_sim.core.kernel import dense_eval
from bistable_sim.core.kernel_field import contact_force, jit, phase_acceleration

Z_MIN, Z_MAX, Z_DOT_MIN, Z_DOT_MAX, MIN_CONTACT_FORCE = range(5)
XATOL = 1e-12
MAXFUN = 500.0


@jit
def new_extremes():
    """Return the running extremes before any segment: (inf, -inf, inf, -inf, inf)."""
    ext = np.empty(5)
    ext[0] = ext[2] = ext[4] = math.inf
    ext[1] = ext[3] = -math.inf
    return ext


@jit
def py_min(a, b):
    """Python's ``min(a, b)``: ``b`` only if ``b < a``."""
    return b if b < a else a


@jit
def py_max(a, b):
    """Python's ``max(a, b)``: ``b`` only if ``b > a``."""
    return b if b > a else a


@jit
def _accel(z, v, sign, V, zeta, alpha, n, mu_s, mu_k, d):
    # hybrid._Field.accel[phase]: field.phase_acceleration with field.phase_constants(sign, ...)
    sign_d = sign * d
    return phase_acceleration(z, v, zeta, alpha, n, sign_d, sign_d * V, sign * mu_k, sign * (mu_s - mu_k))


@jit
def segment_extremes(seg, V, zeta, alpha, n, mu_s, mu_k, d, ext, st):
    """Update ``ext`` with one dense segment row (see the module docstring); False if a root did not converge."""
    t0, t1 = seg[0], seg[1]
    if t1 <= t0:
        return True
    phase = int(seg[2])
    if seg[3] == 0.0:  # stick: the line at the belt's speed
        za = seg[4]
        vs = seg[5]
        zb = za + vs * (t1 - t0)
        ext[0] = py_min(py_min(ext[0], za), zb)
        ext[1] = py_max(py_max(ext[1], za), zb)
        ext[2] = py_min(ext[2], vs)
        ext[3] = py_max(ext[3], vs)
        status = kr.fminbound_start(st, min(za, zb), max(za, zb), XATOL, MAXFUN)
        while status == kr.EVAL:
            status = kr.fminbound_feed(st, contact_force(st[kr.X], V, zeta, alpha, n))
        R_lo = py_min(ext[4], contact_force(za, V, zeta, alpha, n))
        R_lo = py_min(R_lo, contact_force(zb, V, zeta, alpha, n))
        ext[4] = py_min(R_lo, st[kr.FX])
        return True
    sign = 1.0 if phase == 0 else (-1.0 if phase == 2 else 0.0)
    ts = np.empty(9)
    zs = np.empty(9)
    vs = np.empty(9)
    Rs = np.empty(9)
    step = (t1 - t0) / 8.0
    for i in range(9):
        ts[i] = i * step + t0
    ts[8] = t1
    for i in range(9):
        zz, vv = dense_eval(seg, ts[i])
        zs[i], vs[i] = zz, vv
        ext[0] = py_min(ext[0], zz)
        ext[1] = py_max(ext[1], zz)
        ext[2] = py_min(ext[2], vv)
        ext[3] = py_max(ext[3], vv)
        Rs[i] = contact_force(zz, vv, zeta, alpha, n)
        ext[4] = py_min(ext[4], Rs[i])
    for i in range(8):
        ta, tb = ts[i], ts[i + 1]
        if vs[i] * vs[i + 1] < 0.0:
            status = kr.brent_start(st, ta, dense_eval(seg, ta)[1], tb, dense_eval(seg, tb)[1], 1e-14, kr.RTOL_MIN, 100.0)
            while status == kr.EVAL:
                status = kr.brent_feed(st, dense_eval(seg, st[kr.X])[1])
            if status != kr.DONE:
                return False
            zz = dense_eval(seg, st[kr.X])[0]
            ext[0] = py_min(ext[0], zz)
            ext[1] = py_max(ext[1], zz)
        aa = _accel(zs[i], vs[i], sign, V, zeta, alpha, n, mu_s, mu_k, d)
        ab = _accel(zs[i + 1], vs[i + 1], sign, V, zeta, alpha, n, mu_s, mu_k, d)
        if aa * ab < 0.0:
            za, va = dense_eval(seg, ta)
            zb, vb = dense_eval(seg, tb)
            status = kr.brent_start(
                st, ta, _accel(za, va, sign, V, zeta, alpha, n, mu_s, mu_k, d),
                tb, _accel(zb, vb, sign, V, zeta, alpha, n, mu_s, mu_k, d), 1e-14, kr.RTOL_MIN, 100.0,
            )
            while status == kr.EVAL:
                zx, vx = dense_eval(seg, st[kr.X])
                status = kr.brent_feed(st, _accel(zx, vx, sign, V, zeta, alpha, n, mu_s, mu_k, d))
            if status != kr.DONE:
                return False
            vv = dense_eval(seg, st[kr.X])[1]
            ext[2] = py_min(ext[2], vv)
            ext[3] = py_max(ext[3], vv)
    i_min = 0
    for i in range(1, 9):
        if Rs[i] < Rs[i_min]:
            i_min = i
    status = kr.fminbound_start(st, ts[max(0, i_min - 1)], ts[min(8, i_min + 1)], XATOL, MAXFUN)
    while status == kr.EVAL:
        zx, vx = dense_eval(seg, st[kr.X])
        status = kr.fminbound_feed(st, contact_force(zx, vx, zeta, alpha, n))
    ext[4] = py_min(ext[4], st[kr.FX])
    return True


@jit
def extremes(segs, V, zeta, alpha, n, mu_s, mu_k, d):
    """Return ``(ext, ok)``: the extremes (``new_extremes`` layout) over all rows of ``segs``, ok unless a root failed."""
    ext = new_extremes()
    st = np.empty(kr.STATE_SIZE)
    for j in range(segs.shape[0]):
        if not segment_extremes(segs[j], V, zeta, alpha, n, mu_s, mu_k, d, ext, st):
            return ext, False
    return ext, True


def segment_rows(segments: list[tuple[float, float, object, object]]) -> np.ndarray | None:
    """
    Return ``hybrid.DenseSolution.segments`` as rows of ``core.kernel``'s segment layout, shape (N, 20).

    A smooth piece's ``rk.Dense`` gives ``t0, t1, phase, h, z0, v0`` and its Horner coefficients; a
    stick piece ``(z0, V)`` the row with ``h = 0``. None when a piece does not fit the layout (an
    interpolant that starts before its piece, as the pure-Python engine makes after an event).
    """
    from bistable_sim.core import rk
    from bistable_sim.core.kernel import SEGMENT_COLUMNS

    rows = np.zeros((len(segments), SEGMENT_COLUMNS))
    for i, (t0, t1, seg, phase) in enumerate(segments):
        rows[i, 0], rows[i, 1], rows[i, 2] = t0, t1, int(phase)
        if int(phase) == 1:
            rows[i, 4], rows[i, 5] = seg
        elif isinstance(seg, rk.Dense) and seg.t0 == t0:
            rows[i, 3], rows[i, 4], rows[i, 5] = seg.h, seg.z0, seg.v0
            rows[i, 6:13] = seg.fz
            rows[i, 13:20] = seg.fv
        else:
            return None
    return rows
