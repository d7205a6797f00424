"""
Brent's root finder and scipy's bounded scalar minimiser for compiled code, by reverse communication.

numba code cannot pass a closure to a root finder, so each method is a small state machine on a
float array ``st``: ``*_start`` sets it up and returns ``EVAL`` (evaluate the function at
``st[X]`` and pass the value to ``*_feed``), ``DONE`` (the answer is in ``st[X]``; for the
minimiser the least value in ``st[FX]``) or an error code. The caller's loop is

    status = brent_start(st, a, f(a), b, f(b), xtol, rtol, maxiter)
    while status == EVAL:
        status = brent_feed(st, f(st[X]))

``brent_*`` is ``core.roots.brentq`` (scipy's ``brentq``) operation for operation, and
``fminbound_*`` scipy's ``minimize_scalar(method="bounded")`` (``_minimize_scalar_bounded``):
the same iterates, the same results to the last bit (``test/core/test_kernel_roots.py``).
"""

from __future__ import annotations

import math

import numpy as np

from bistable_sim.core.kernel_field import jit

EVAL = 0
DONE = 1
BAD_BRACKET = 2
NOT_CONVERGED = 3

X = 1  # where to evaluate next / the answer
FX = 4  # fminbound: the least value found
STATE_SIZE = 16

RTOL_MIN = 4.0 * float(np.finfo(float).eps)
_SQRT_EPS = math.sqrt(2.2e-16)
_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))

# brent state: 0 xpre, 1 xcur, 2 xblk, 3 fpre, 4 fcur, 5 fblk, 6 spre, 7 scur, 8 xtol, 9 rtol,
# 10 iterations done, 11 maxiter


def new_state() -> np.ndarray:
    """Return a fresh state array for either method."""
    return np.zeros(STATE_SIZE)


@jit
def _brent_advance(st):
    # The body of ``roots.brentq``'s loop up to the next evaluation of f.
    if st[10] >= st[11]:
        return NOT_CONVERGED
    st[10] += 1.0
    xpre, xcur, xblk = st[0], st[1], st[2]
    fpre, fcur, fblk = st[3], st[4], st[5]
    spre, scur = st[6], st[7]
    xtol, rtol = st[8], st[9]
    if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
        xblk = xpre
        fblk = fpre
        spre = scur = xcur - xpre
    if abs(fblk) < abs(fcur):
        xpre, xcur, xblk = xcur, xblk, xcur
        fpre, fcur, fblk = fcur, fblk, fcur
    delta = (xtol + rtol * abs(xcur)) / 2
    sbis = (xblk - xcur) / 2
    if fcur == 0.0 or abs(sbis) < delta:
        st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = xpre, xcur, xblk, fpre, fcur, fblk, spre, scur
        return DONE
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
    st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[7] = xpre, xcur, xblk, fpre, fcur, fblk, spre, scur
    return EVAL


@jit
def brent_start(st, a, fa, b, fb, xtol, rtol, maxiter):
    """Start Brent's method on ``[a, b]`` with ``fa = f(a)``, ``fb = f(b)``; see the module docstring."""
    st[0], st[1] = a, b
    st[2] = st[5] = st[6] = st[7] = 0.0
    st[3], st[4] = fa, fb
    st[8], st[9] = xtol, rtol
    st[10], st[11] = 0.0, maxiter
    if fa == 0.0:
        st[1] = a
        return DONE
    if fb == 0.0:
        return DONE
    if math.copysign(1.0, fa) == math.copysign(1.0, fb):
        return BAD_BRACKET
    return _brent_advance(st)


@jit
def brent_feed(st, fx):
    """Pass ``f(st[X])`` to Brent's method; returns the next status."""
    st[4] = fx
    return _brent_advance(st)


# fminbound state: 0 a, 1 x (next evaluation, then the answer xf), 2 b, 3 fu, 4 fx, 5 xf, 6 nfc,
# 7 fnfc, 8 fulc, 9 ffulc, 10 e, 11 rat, 12 xatol, 13 num, 14 maxfun, 15 started


@jit
def _fmin_next(st):
    # The loop test and the choice of the next point of ``_minimize_scalar_bounded``.
    a, b = st[0], st[2]
    xf, fx = st[5], st[4]
    nfc, fnfc, fulc, ffulc = st[6], st[7], st[8], st[9]
    e, rat = st[10], st[11]
    xm = 0.5 * (a + b)
    tol1 = _SQRT_EPS * abs(xf) + st[12] / 3.0
    tol2 = 2.0 * tol1
    if not abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        st[1] = xf
        return DONE
    golden = True
    if abs(e) > tol1:
        golden = False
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
                si = np.sign(xm - xf) + (1.0 if xm - xf == 0.0 else 0.0)
                rat = tol1 * si
        else:
            golden = True
    if golden:
        if xf >= xm:
            e = a - xf
        else:
            e = b - xf
        rat = _GOLDEN * e
    si = np.sign(rat) + (1.0 if rat == 0.0 else 0.0)
    st[1] = xf + si * max(abs(rat), tol1)
    st[10], st[11] = e, rat
    return EVAL


@jit
def fminbound_start(st, a, b, xatol, maxfun):
    """Start the bounded minimiser on ``[a, b]`` (``a <= b``, finite); returns ``EVAL``."""
    fulc = a + _GOLDEN * (b - a)
    st[0], st[2] = a, b
    st[1] = fulc
    st[5] = st[6] = st[8] = fulc
    st[3] = math.inf
    st[10] = st[11] = 0.0
    st[12] = xatol
    st[13] = 1.0
    st[14] = maxfun
    st[15] = 0.0
    return EVAL


@jit
def fminbound_feed(st, fu):
    """Pass ``f(st[X])`` to the minimiser; at ``DONE`` the minimiser is ``st[X]`` and its value ``st[FX]``."""
    if st[15] == 0.0:
        st[15] = 1.0
        st[4] = st[7] = st[9] = fu
        return _fmin_next(st)
    x = st[1]
    a, b = st[0], st[2]
    xf, fx = st[5], st[4]
    nfc, fnfc, fulc, ffulc = st[6], st[7], st[8], st[9]
    st[3] = fu
    st[13] += 1.0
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
    st[0], st[2], st[4], st[5], st[6], st[7], st[8], st[9] = a, b, fx, xf, nfc, fnfc, fulc, ffulc
    if st[13] >= st[14]:
        st[1] = xf
        return DONE
    return _fmin_next(st)
