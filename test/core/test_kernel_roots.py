"""core.kernel_roots: the compiled Brent root finder and bounded minimiser give roots.brentq's and scipy's iterates."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from bistable_sim.core import kernel_roots as kr
from bistable_sim.core.roots import brentq


def _f(x: float, c: float, k: float) -> float:
    return math.tanh(k * (x - c)) + 0.1 * (x - c) ** 3 - 1e-3 * math.sin(7 * x)


def _brent(f, a: float, b: float, xtol: float, rtol: float, maxiter: float = 100.0) -> tuple[int, float]:
    st = kr.new_state()
    status = kr.brent_start(st, a, f(a), b, f(b), xtol, rtol, maxiter)
    while status == kr.EVAL:
        status = kr.brent_feed(st, f(st[kr.X]))
    return status, st[kr.X]


def test_brent_gives_roots_brentq_bit_for_bit():
    rng = np.random.default_rng(1)
    compared = 0
    for _ in range(200):
        c, k = rng.uniform(-3, 3), rng.uniform(0.1, 5)

        def f(x, c=c, k=k):
            return _f(x, c, k)

        if f(-5.0) * f(5.0) >= 0:
            continue
        for xtol, rtol in ((2e-12, kr.RTOL_MIN), (1e-15, 1e-15), (1e-6, 1e-10)):
            status, root = _brent(f, -5.0, 5.0, xtol, rtol)
            assert status == kr.DONE
            assert root == brentq(f, -5.0, 5.0, xtol=xtol, rtol=rtol)
            compared += 1
    assert compared > 300


def test_brent_ends_bad_bracket_and_iteration_limit():
    assert _brent(lambda x: x - 1.0, 1.0, 2.0, 1e-12, kr.RTOL_MIN) == (kr.DONE, 1.0)
    assert _brent(lambda x: x - 2.0, 1.0, 2.0, 1e-12, kr.RTOL_MIN) == (kr.DONE, 2.0)
    assert _brent(lambda x: x * x + 1.0, -1.0, 1.0, 1e-12, kr.RTOL_MIN)[0] == kr.BAD_BRACKET
    assert _brent(lambda x: x**3 - 0.1, -1.0, 1.0, 1e-12, kr.RTOL_MIN, maxiter=2.0)[0] == kr.NOT_CONVERGED


def test_fminbound_gives_scipy_bounded_minimum_bit_for_bit():
    rng = np.random.default_rng(2)
    for _ in range(200):
        c, k = rng.uniform(-1, 1), rng.uniform(0.5, 4)
        lo, hi = sorted(rng.uniform(-2, 2, size=2))

        def f(x, c=c, k=k):
            return math.cosh(k * (x - c)) + 0.3 * math.sin(3 * x)

        for xatol in (1e-12, 1e-5):
            st = kr.new_state()
            status = kr.fminbound_start(st, lo, hi, xatol, 500.0)
            while status == kr.EVAL:
                status = kr.fminbound_feed(st, f(st[kr.X]))
            ref = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
            assert status == kr.DONE
            assert (st[kr.X], st[kr.FX]) == (ref.x, ref.fun)
