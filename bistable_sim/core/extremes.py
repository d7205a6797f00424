"""
The ranges of a dense trajectory, compiled: ``z``, ``z_dot`` extremes and the smallest contact force.

All quantities are dimensionless. ``segment_extremes`` is ``orbits._segment_extremes`` (the
pure-Python definition, kept as the test oracle) statement for statement, over the kernel's dense
segment rows (``core.kernel``: t0, t1, phase, h, z0, v0, 7 Horner coefficients of z, 7 of z_dot;
in stick h = 0 and the segment is the line ``z0 + v0*(tau - t0)``): per smooth segment nine
samples, ``brentq`` on sign changes of ``z_dot`` and of the acceleration between them, and the
contact force minimised by scipy's bounded Brent method around the smallest sample; per stick
segment its end points and the stick contact force minimised over its span. ``brentq`` is
``core.roots.brentq`` and ``_bounded_minimum`` is ``scipy.optimize.minimize_scalar(method=
"bounded")`` transcribed operation for operation, so the figures are the same to the last bit
(``test/core/test_extremes.py`` compares them). A root that does not converge is reported by
``status`` (the caller then runs the Python definition, which raises as before).
"""

from __future__ import annotations

import math

import numpy as np

from bistable_sim.core.kernel_field import contact_force, jit, phase_acceleration

SLIP = 0
STICK = 1
OVERSHOOT = 2
DETACHED = 3
STATUS_OK = 0
STATUS_NO_CONVERGENCE = 1

_EPS = float(np.finfo(float).eps)
_RTOL = 4 * _EPS
_BRENT_MAXITER = 100
_XTOL = 1e-14
_XATOL = 1e-12
_MIN_MAXITER = 500
_SQRT_EPS = math.sqrt(2.2e-16)
_GOLDEN_MEAN = 0.5 * (3.0 - math.sqrt(5.0))


@jit
def _lt_min(a: float, b: float) -> float:
    """Python's ``min(a, b)``: ``b`` only if ``b < a``."""
    return b if b < a else a


@jit
def _gt_max(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``b`` only if ``b > a``."""
    return b if b > a else a


@jit
def _dense_z(row: np.ndarray, tau: float) -> float:
    x = (tau - row[0]) / row[3]
    y = 1.0 - x
    return row[4] + ((((((row[6] * x + row[7]) * y + row[8]) * x + row[9]) * y + row[10]) * x + row[11]) * y + row[12]) * x


@jit
def _dense_v(row: np.ndarray, tau: float) -> float:
    x = (tau - row[0]) / row[3]
    y = 1.0 - x
    return row[5] + ((((((row[13] * x + row[14]) * y + row[15]) * x + row[16]) * y + row[17]) * x + row[18]) * y + row[19]) * x


@jit
def _sign(x: float) -> float:
    """``copysign(1, x)``, as ``core.roots.brentq`` compares signs."""
    return math.copysign(1.0, x)


@jit
def _root_function(kind: int, row: np.ndarray, t: float, prm: np.ndarray, pc: np.ndarray) -> float:
    """``kind`` 0: ``z_dot`` of the segment at ``t``; 1: the phase's acceleration there."""
    if kind == 0:
        return _dense_v(row, t)
    return phase_acceleration(_dense_z(row, t), _dense_v(row, t), prm[0], prm[1], prm[2], pc[0], pc[1], pc[2], pc[3])


@jit
def _brentq(kind: int, row: np.ndarray, prm: np.ndarray, pc: np.ndarray, a: float, b: float) -> tuple[float, bool]:
    """``core.roots.brentq(f, a, b, xtol=1e-14)``; returns ``(root, converged)``."""
    xtol = _XTOL
    rtol = _RTOL
    xpre, xcur = a, b
    xblk = fblk = spre = scur = 0.0
    fpre = _root_function(kind, row, xpre, prm, pc)
    fcur = _root_function(kind, row, xcur, prm, pc)
    if fpre == 0.0:
        return xpre, True
    if fcur == 0.0:
        return xcur, True
    if _sign(fpre) == _sign(fcur):
        return math.nan, False
    for _ in range(_BRENT_MAXITER):
        if fpre != 0.0 and fcur != 0.0 and _sign(fpre) != _sign(fcur):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur, True
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _root_function(kind, row, xcur, prm, pc)
    return xcur, False


@jit
def _min_function(stick: bool, row: np.ndarray, x: float, prm: np.ndarray) -> float:
    """In stick the contact force at ``z = x`` with ``z_dot = V``; else the force along the segment at ``tau = x``."""
    if stick:
        return contact_force(x, prm[3], prm[0], prm[1], prm[2])
    return contact_force(_dense_z(row, x), _dense_v(row, x), prm[0], prm[1], prm[2])


@jit
def _np_sign(x: float) -> float:
    """``np.sign`` of a float (NaN stays NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return math.nan


@jit
def _np_maximum(a: float, b: float) -> float:
    """``np.maximum`` of two floats (NaN propagates)."""
    if math.isnan(a) or math.isnan(b):
        return math.nan
    return a if a >= b else b


@jit
def _bounded_minimum(stick: bool, row: np.ndarray, prm: np.ndarray, x1: float, x2: float) -> float:
    """``scipy.optimize.minimize_scalar(f, bounds=(x1, x2), method="bounded", options={"xatol": 1e-12}).fun``."""
    xatol = _XATOL
    maxfun = _MIN_MAXITER
    sqrt_eps = _SQRT_EPS
    golden_mean = _GOLDEN_MEAN
    a, b = x1, x2
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = _min_function(stick, row, x, prm)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = 1
        if abs(e) > tol1:
            golden = 0
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if (abs(p) < abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = _np_sign(xm - xf) + (1.0 if (xm - xf) == 0 else 0.0)
                    rat = tol1 * si
            else:
                golden = 1
        if golden:
            if xf >= xm:
                e = a - xf
            else:
                e = b - xf
            rat = golden_mean * e
        si = _np_sign(rat) + (1.0 if rat == 0 else 0.0)
        x = xf + si * _np_maximum(abs(rat), tol1)
        fu = _min_function(stick, row, x, prm)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfun:
            break
    return fx


@jit
def _phase_constants(phase: int, V: float, mu_s: float, mu_k: float, d: float, out: np.ndarray) -> None:
    """``field.phase_constants`` of the phase's friction sign (slip +1, overshoot -1, detached 0)."""
    sign = 1.0 if phase == SLIP else -1.0 if phase == OVERSHOOT else 0.0
    sign_d = sign * d
    out[0] = sign_d
    out[1] = sign_d * V
    out[2] = sign * mu_k
    out[3] = sign * (mu_s - mu_k)


@jit
def segment_extremes(segs: np.ndarray, prm: np.ndarray) -> tuple[float, float, float, float, float, int]:
    """
    Return ``(z_min, z_max, z_dot_min, z_dot_max, min_contact_force, status)`` over the segments.

    ``segs``: the kernel's dense segment rows, shape (k, 20); ``prm``: zeta, alpha, n, V, mu_s,
    mu_k, d. ``status`` is ``STATUS_OK`` or ``STATUS_NO_CONVERGENCE`` (a root search did not converge).
    """
    z_lo, z_hi = math.inf, -math.inf
    v_lo, v_hi = math.inf, -math.inf
    R_lo = math.inf
    zeta, alpha, n, V = prm[0], prm[1], prm[2], prm[3]
    pc = np.empty(4)
    ts = np.empty(9)
    zs = np.empty(9)
    vs = np.empty(9)
    for s in range(segs.shape[0]):
        row = segs[s]
        t0, t1 = row[0], row[1]
        if t1 <= t0:
            continue
        phase = int(row[2])
        if phase == STICK:
            z0, Vs = row[4], row[5]
            za, zb = z0, z0 + Vs * (t1 - t0)
            z_lo = _lt_min(_lt_min(z_lo, za), zb)
            z_hi = _gt_max(_gt_max(z_hi, za), zb)
            v_lo = _lt_min(v_lo, Vs)
            v_hi = _gt_max(v_hi, Vs)
            fun = _bounded_minimum(True, row, prm, _lt_min(za, zb), _gt_max(za, zb))
            R_lo = _lt_min(_lt_min(_lt_min(R_lo, contact_force(za, V, zeta, alpha, n)),
                                   contact_force(zb, V, zeta, alpha, n)), fun)
            continue
        _phase_constants(phase, V, prm[4], prm[5], prm[6], pc)
        # np.linspace(t0, t1, 9)
        delta = t1 - t0
        step = delta / 8
        for i in range(9):
            if step == 0:
                ts[i] = (i / 8) * delta + t0
            else:
                ts[i] = i * step + t0
        ts[8] = t1
        for i in range(9):
            zs[i] = _dense_z(row, ts[i])
            vs[i] = _dense_v(row, ts[i])
        for i in range(9):
            z, v = zs[i], vs[i]
            z_lo = _lt_min(z_lo, z)
            z_hi = _gt_max(z_hi, z)
            v_lo = _lt_min(v_lo, v)
            v_hi = _gt_max(v_hi, v)
            R_lo = _lt_min(R_lo, contact_force(z, v, zeta, alpha, n))
        for i in range(8):
            ta, tb = ts[i], ts[i + 1]
            za, va, zb, vb = zs[i], vs[i], zs[i + 1], vs[i + 1]
            if va * vb < 0.0:
                tc, ok = _brentq(0, row, prm, pc, ta, tb)
                if not ok:
                    return z_lo, z_hi, v_lo, v_hi, R_lo, STATUS_NO_CONVERGENCE
                z = _dense_z(row, tc)
                z_lo = _lt_min(z_lo, z)
                z_hi = _gt_max(z_hi, z)
            aa = phase_acceleration(za, va, zeta, alpha, n, pc[0], pc[1], pc[2], pc[3])
            ab = phase_acceleration(zb, vb, zeta, alpha, n, pc[0], pc[1], pc[2], pc[3])
            if aa * ab < 0.0:
                tc, ok = _brentq(1, row, prm, pc, ta, tb)
                if not ok:
                    return z_lo, z_hi, v_lo, v_hi, R_lo, STATUS_NO_CONVERGENCE
                v = _dense_v(row, tc)
                v_lo = _lt_min(v_lo, v)
                v_hi = _gt_max(v_hi, v)
        # int(np.argmin([...])): the first smallest, or the first NaN
        i_min = 0
        best = contact_force(zs[0], vs[0], zeta, alpha, n)
        if not math.isnan(best):
            for i in range(1, 9):
                r = contact_force(zs[i], vs[i], zeta, alpha, n)
                if math.isnan(r):
                    i_min = i
                    break
                if r < best:
                    best = r
                    i_min = i
        lo, hi = ts[max(0, i_min - 1)], ts[min(8, i_min + 1)]
        R_lo = _lt_min(R_lo, _bounded_minimum(False, row, prm, lo, hi))
    return z_lo, z_hi, v_lo, v_hi, R_lo, STATUS_OK
