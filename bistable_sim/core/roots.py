"""
Brent's root finder on a bracket, without importing ``scipy.optimize`` (about 0.3 s to import).

``brentq`` is scipy's ``scipy.optimize.brentq`` (Brent 1973, as in scipy's
``scipy/optimize/Zeros/brentq.c``) transcribed operation for operation: the same iterates, the
same result to the last bit (``test/core/test_roots.py`` compares them), the same arguments,
defaults and errors. The command-line tools that only need roots start without scipy.optimize.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

_EPS = float(np.finfo(float).eps)
XTOL = 2e-12
RTOL = 4 * _EPS
MAXITER = 100


def brentq(
    f: Callable[..., float],
    a: float,
    b: float,
    args: tuple[Any, ...] = (),
    xtol: float = XTOL,
    rtol: float = RTOL,
    maxiter: int = MAXITER,
) -> float:
    """
    Return a root of ``f`` in ``[a, b]`` (``f(a)`` and ``f(b)`` of opposite signs) by Brent's method.

    Converged when the bracket half-width is below ``(xtol + rtol*|x|)/2``. Raises ``ValueError``
    for a bad bracket or tolerance and ``RuntimeError`` after ``maxiter`` iterations, as scipy does.
    """
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < RTOL:
        raise ValueError(f"rtol too small ({rtol:g} < {RTOL:g})")
    if maxiter < 0:
        raise ValueError("maxiter must be >= 0")
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre = float(f(xpre, *args))
    fcur = float(f(xcur, *args))
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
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
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)  # interpolate
            else:
                dpre = (fpre - fcur) / (xpre - xcur)  # extrapolate
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre = scur  # good short step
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
        fcur = float(f(xcur, *args))
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {xcur}")
