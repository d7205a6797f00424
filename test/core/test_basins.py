"""Tests of the basin map (core.basins)."""

from __future__ import annotations

import numpy as np
import pytest

from bistable_sim.core import basins, orbits
from bistable_sim.core.params import Params

LABELS = basins.BASIN_LABELS


@pytest.fixture(scope="module")
def high_speed():
    p = Params(V=0.5)
    return p, basins.basin_context(p)


def test_context_has_the_orbit_and_both_sinks(high_speed):
    p, ctx = high_speed
    assert ctx.orbit_exit_z == pytest.approx(orbits.find_attractor(p).stick_to_slip_z, abs=1e-12)
    assert sorted(label for label, _ in ctx.sinks) == [LABELS["right"], LABELS["left"]]
    assert len(ctx.polygons) == 2


def test_classify_starts_inside_and_outside_the_cycles(high_speed):
    p, ctx = high_speed
    for name in ("right", "left"):
        c = orbits.find_slip_cycle(p, name)
        z_eq = c.equilibrium_z
        inside = z_eq + 0.5 * (c.z_max - z_eq)
        outside = z_eq + 1.3 * (c.z_max - z_eq)
        assert basins.classify_start(ctx, inside, 0.0) == LABELS[name]
        assert basins.classify_start(ctx, outside, 0.0) == LABELS["stick_slip_orbit"]
    # A start on the belt in the orbit's hold interval is on the orbit at once.
    assert basins.classify_start(ctx, 3.0, p.V) == LABELS["stick_slip_orbit"]


def test_low_speed_everything_reaches_the_orbit():
    """V = 0.1: both spirals are sources, the stick-slip orbit attracts every start (Fig. 5)."""
    labels = basins.basin_map(Params(V=0.1), np.linspace(-4, 5, 7), np.linspace(-1.0, 1.0, 3), processes=1)
    assert labels.shape == (3, 7)
    assert np.all(labels == LABELS["stick_slip_orbit"])


def test_parallel_map_equals_serial():
    p = Params(V=0.5)
    z = np.array([-3.0, -2.4, 0.0, 3.1, 3.3])
    v = np.array([-0.1, 0.0, 0.1])
    serial = basins.basin_map(p, z, v, processes=1)
    parallel = basins.basin_map(p, z, v, processes=2)
    np.testing.assert_array_equal(serial, parallel)
    assert serial[1, 1] == LABELS["left"] and serial[1, 3] == LABELS["right"]
    assert np.all(serial != LABELS["undetermined"])


def test_bad_grid_is_rejected():
    with pytest.raises(ValueError, match="finite"):
        basins.basin_map(Params(), [np.nan], [0.0], processes=1)
    with pytest.raises(ValueError, match="processes"):
        basins.basin_map(Params(), [0.0], [0.0], processes=0)
    for tau_max in (np.nan, np.inf, 0.0, -5.0):
        with pytest.raises(ValueError, match="tau_max must be finite and > 0"):
            basins.basin_map(Params(), [0.0], [0.0], processes=1, tau_max=tau_max)
