"""Tests of the exact stick exit windows (core.stick.exit_windows) against the grid search and the model."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bistable_sim.core import model, stick
from bistable_sim.core.params import Params

CASES = [
    Params(),
    Params(V=0.5, alpha=2.99986),
    Params(V=0.0, zeta=0.0),
    Params(n=0.5),
    Params(n=0.0),
    Params(mu_s=0.5, mu_k=0.3),
    Params(n=3.0, alpha=5.0, V=2.0, zeta=0.05),
    Params(alpha=50.0, n=20.0, V=5.0, zeta=1.0),
]

FUNCTIONS = {
    "stick_to_slip": model.net_force_slip,
    "overshoot": model.net_force_overshoot,
    "detachment": lambda z, p: -model.stick_contact_force(z, p),
}


def _ends(windows: list[tuple[float, float]]) -> list[float]:
    return sorted(x for w in windows for x in w if math.isfinite(x))


@pytest.mark.parametrize("p", CASES)
def test_window_ends_are_the_zeros_of_the_grid_search(p):
    windows = stick.exit_windows(p)
    zeros = stick.fnet_zeros(p)
    for key in ("stick_to_slip", "overshoot"):
        np.testing.assert_allclose(_ends(windows[key]), zeros[key], rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(_ends(windows["detachment"]), stick.contact_zeros_in_stick(p), rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("p", CASES)
def test_functions_are_positive_inside_the_windows_and_negative_between(p):
    for key, windows in stick.exit_windows(p).items():
        f = FUNCTIONS[key]
        edges = [-math.inf, *(x for w in windows for x in w), math.inf]
        for a, b in itertools.pairwise(edges):
            if a == b:
                continue
            lo = a if math.isfinite(a) else min(b, 0.0) - 100.0
            hi = b if math.isfinite(b) else max(a, 0.0) + 100.0
            zs = np.linspace(lo, hi, 41)[1:-1]
            inside = (a, b) in windows
            values = np.array([f(float(z), p) for z in zs])
            assert np.all(values > 0.0) if inside else np.all(values < 0.0), (key, a, b)
        for a, b in windows:
            for z in (a, b):
                if math.isfinite(z):
                    assert abs(f(z, p)) < 1e-13 * max(1.0, abs(z))


def test_a_window_of_width_1e5_is_found():
    p = Params(V=0.5, alpha=2.9998510488)  # just above the alpha where it opens
    (a, b), far = stick.exit_windows(p)["stick_to_slip"]
    assert 1e-5 < b - a < 2e-5
    assert model.net_force_slip(0.5 * (a + b), p) > 1e-11
    assert far[1] == math.inf
    closed = stick.exit_windows(p.replace(alpha=2.99985))["stick_to_slip"]
    assert len(closed) == 1 and closed[0][1] == math.inf
