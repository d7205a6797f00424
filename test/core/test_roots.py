"""core.roots.brentq: scipy's Brent root finder transcribed, the same result to the last bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from bistable_sim.core.roots import brentq


def test_same_roots_as_scipy_bit_for_bit():
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(400):
        c, k = rng.uniform(-3, 3), rng.uniform(0.1, 5)

        def f(x, c=c, k=k):
            return math.tanh(k * (x - c)) + 0.1 * (x - c) ** 3 - 1e-3 * math.sin(7 * x)

        if f(-5.0) * f(5.0) >= 0:
            continue
        for xtol, rtol in ((2e-12, 4 * np.finfo(float).eps), (1e-15, 1e-15), (1e-6, 1e-10)):
            assert brentq(f, -5.0, 5.0, xtol=xtol, rtol=rtol) == scipy_brentq(f, -5.0, 5.0, xtol=xtol, rtol=rtol)
            compared += 1
    assert compared > 600


def test_exact_roots_at_the_ends_and_extra_arguments():
    assert brentq(lambda x: x - 1.0, 1.0, 2.0) == 1.0
    assert brentq(lambda x: x - 2.0, 1.0, 2.0) == 2.0
    assert brentq(lambda x, a: x * x - a, 0.0, 3.0, args=(2.0,)) == pytest.approx(math.sqrt(2.0), abs=1e-12)


def test_errors_as_scipy():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="xtol"):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ValueError, match="rtol"):
        brentq(lambda x: x, -1.0, 1.0, rtol=1e-20)
    with pytest.raises(RuntimeError, match="converge"):
        brentq(lambda x: x**3 - 0.1, -1.0, 1.0, maxiter=2)
