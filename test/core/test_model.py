"""
Model functions (friction, forces, vector fields, stick condition) and the stick-phase net force.

Paper, Section 10 and Fig. 9 (n = 1, zeta = 0.01), against the computed model:

- "For alpha <= 3, the curve just crossed F_net = 0 one time on the right-hand side of the right
  spiral." Computed (stick-to-slip zeros of F_req - mu_s*R): true at V = 0.1 (one zero,
  z = 3.3859029 > right spiral 3.1684) and V = 0.33, but alpha = 3 is at the edge: a second pair
  of zeros (a small slip window left of the saddle) appears for alpha > 3.00316 (V = 0.1),
  3.00126 (V = 0.33), 2.99985 (V = 0.5), 2.96258 (V = 5, Fig. 9's caption). At V = 0.5, alpha = 3
  the zeros are -1.4877211, -1.4643770, 3.3818566; at V = 5: -1.6852061, -1.3120760, 3.3363606.
- Overshoot: "the onset of overshoot ... is in the range u1 in [mu_s, sqrt(alpha^2-1)]". That is
  exact for n = 0, zeta = 0 (zeros at mu_s and +-sqrt(alpha^2-1)), but overshoot force is also
  positive far left, z < -sqrt(alpha^2-1) (n = 1, V = 0.5: z < -3.3919729).
- "The maximum friction force was always dominant in the range of possible overshoot" (n = 1,
  zeta = 0.01, V = 0.5, alpha = 3): true, but only just: max of -F_req - mu_s*R on
  [0.6, 2.828] is -0.0039886 at z = 1.47265 (V = 0.1: -0.0023653). Overshoot from stick becomes
  possible for alpha > 3.00813 (V = 0.5), 3.00482 (V = 0.1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.core.equilibria import equilibrium_positions, scan_grid
from bistable_sim.core.model import (
    Phase,
    acceleration,
    contact_force,
    detached_acceleration,
    energy,
    friction_coefficient,
    friction_coefficient_in_phase,
    friction_force,
    net_force_overshoot,
    net_force_slip,
    overshoot_acceleration,
    required_stick_force,
    slip_acceleration,
    stick_contact_force,
    stick_holds,
    tangential_force,
)
from bistable_sim.core.params import Params
from bistable_sim.core.stick import (
    contact_zeros_in_stick,
    fnet_zeros,
    hold_intervals,
    max_overshoot_force,
    stick_force_bound,
)


def test_friction_coefficient_stribeck_curve():
    p = Params()
    assert friction_coefficient(0.0, p) == p.mu_s
    assert friction_coefficient(0.05, p) == pytest.approx(0.3 + 0.3 * math.exp(-1.0), rel=1e-15)
    assert friction_coefficient(-0.05, p) == friction_coefficient(0.05, p)
    assert friction_coefficient(10.0, p) == pytest.approx(p.mu_k, abs=1e-15)


def test_forces_match_the_physical_equation_1():
    # SI units: spring k, free length a0, dashpot c, pivot height h, load N (eqs. 1-3).
    m, k, c, h, a0, N = 0.2, 20.0, 0.04, 0.05, 0.15, 1.0
    omega = math.sqrt(k / m)
    p = Params(zeta=c / (m * omega), alpha=a0 / h, n=N / (k * h), omega=omega, h=h)
    for x, x_dot in [(0.03, -0.2), (-0.11, 0.05), (0.2, 0.4), (0.0, 1.0)]:
        a = math.hypot(x, h)
        a_dot = x * x_dot / a
        F = k * (a - a0) + c * a_dot
        tangential = F * x / a
        normal = N - F * h / a
        z, z_dot = x / h, x_dot / (omega * h)
        assert k * h * tangential_force(z, z_dot, p) == pytest.approx(tangential, rel=1e-12, abs=1e-14)
        assert k * h * contact_force(z, z_dot, p) == pytest.approx(normal, rel=1e-12)


def test_phase_vector_fields():
    p = Params()
    z, z_dot = 1.3, -0.4
    T, R = tangential_force(z, z_dot, p), contact_force(z, z_dot, p)
    mu = friction_coefficient(p.V - z_dot, p)
    assert slip_acceleration(z, z_dot, p) == pytest.approx(-T + mu * R, rel=1e-15)
    assert overshoot_acceleration(z, z_dot, p) == pytest.approx(-T - mu * R, rel=1e-15)
    assert detached_acceleration(z, z_dot, p) == -T
    assert acceleration(z, z_dot, Phase.SLIP, p) == slip_acceleration(z, z_dot, p)
    assert acceleration(z, z_dot, Phase.OVERSHOOT, p) == overshoot_acceleration(z, z_dot, p)
    assert acceleration(z, z_dot, Phase.DETACHED, p) == detached_acceleration(z, z_dot, p)
    assert acceleration(z, p.V, Phase.STICK, p) == 0.0
    assert friction_force(z, z_dot, Phase.DETACHED, p) == 0.0
    assert friction_force(z, p.V, Phase.STICK, p) == required_stick_force(z, p)
    assert friction_coefficient_in_phase(p.V, Phase.STICK, p) == p.mu_s
    assert friction_coefficient_in_phase(z_dot, Phase.DETACHED, p) == 0.0


def test_energy_conserved_without_damping_and_dissipated_with_it():
    # Detached motion: dE/dtau = grad E . (z_dot, a) = -zeta*z^2*z_dot^2/(z^2+1).
    rng = np.random.default_rng(5)
    for zeta in (0.0, 0.3):
        p = Params(zeta=zeta, alpha=2.5)
        for _ in range(20):
            z, z_dot = rng.uniform(-4.0, 4.0), rng.uniform(-2.0, 2.0)
            step = 1e-6
            dE_dz = (energy(z + step, z_dot, p.alpha) - energy(z - step, z_dot, p.alpha)) / (2 * step)
            dE_dzd = (energy(z, z_dot + step, p.alpha) - energy(z, z_dot - step, p.alpha)) / (2 * step)
            rate = dE_dz * z_dot + dE_dzd * detached_acceleration(z, z_dot, p)
            assert rate == pytest.approx(-zeta * z * z * z_dot * z_dot / (z * z + 1.0), abs=1e-8)


def test_net_forces_and_stick_condition_agree():
    rng = np.random.default_rng(6)
    for _ in range(300):
        p = Params(alpha=rng.uniform(1.1, 6.0), n=rng.uniform(0.0, 3.0), V=rng.uniform(0.0, 2.0))
        z = rng.uniform(-6.0, 6.0)
        R = stick_contact_force(z, p)
        slip, over = net_force_slip(z, p), net_force_overshoot(z, p)
        assert slip + over == pytest.approx(-2.0 * p.mu_s * R, abs=1e-12)
        assert stick_holds(z, p) == (R > 0.0 and slip <= 0.0 and over <= 0.0)


def test_fnet_zeros_have_tiny_residuals():
    rng = np.random.default_rng(9)
    for _ in range(15):
        mu_s = rng.uniform(0.1, 1.0)
        p = Params(
            zeta=rng.uniform(0.0, 0.2),
            alpha=rng.uniform(1.1, 6.0),
            n=rng.uniform(0.0, 3.0),
            V=rng.uniform(0.0, 5.0),
            mu_s=mu_s,
            mu_k=rng.uniform(0.0, mu_s),
        )
        zeros = fnet_zeros(p)
        bound = stick_force_bound(p)
        for z in zeros["stick_to_slip"]:
            assert abs(net_force_slip(z, p)) < 1e-12 and abs(z) < bound
        for z in zeros["overshoot"]:
            assert abs(net_force_overshoot(z, p)) < 1e-12 and abs(z) < bound
        # Outside the bound both forces have the sign of their leading term -+z.
        for z in (-bound, bound):
            assert math.copysign(1.0, net_force_slip(z, p)) == math.copysign(1.0, z)
            assert math.copysign(1.0, net_force_overshoot(z, p)) == -math.copysign(1.0, z)


@pytest.mark.parametrize("V", [0.0, 0.3, 4.0])
def test_undamped_net_force_zeros_are_equilibria_with_static_friction(V):
    # zeta = 0: F_req - mu_s*R = -g(z) and -F_req - mu_s*R = -g(-z), with g eq. 7 at mu0 = mu_s.
    p = Params(zeta=0.0, V=V)
    static = Params(zeta=0.0, mu_s=p.mu_s, mu_k=p.mu_s)
    roots = equilibrium_positions(static)
    zeros = fnet_zeros(p)
    np.testing.assert_allclose(zeros["stick_to_slip"], roots, atol=1e-12)
    np.testing.assert_allclose(zeros["overshoot"], sorted(-z for z in roots), atol=1e-12)


@pytest.mark.parametrize("alpha", [1.5, 3.0, 5.0])
def test_overshoot_range_closed_form_without_load(alpha):
    # n = 0, zeta = 0: -F_req - mu_s*R = -(1 - alpha/r)*(z - mu_s), positive on
    # (mu_s, sqrt(alpha^2-1)) -- the paper's range -- and also on z < -sqrt(alpha^2-1).
    p = Params(zeta=0.0, n=0.0, alpha=alpha)
    root = math.sqrt(alpha * alpha - 1.0)
    expected = sorted([-root, p.mu_s, root]) if p.mu_s < root else sorted([-root, root, p.mu_s])
    np.testing.assert_allclose(fnet_zeros(p)["overshoot"], expected, atol=1e-12)


def test_papers_fig9_one_crossing_only_up_to_alpha_near_3():
    for alpha in (2.0, 2.5, 2.9):
        p = Params(alpha=alpha, V=5.0)
        (z,) = fnet_zeros(p)["stick_to_slip"]
        assert z > max(equilibrium_positions(p))
    # alpha = 3: one crossing at V = 0.1, three at V = 0.5 and at V = 5 (Fig. 9's caption).
    np.testing.assert_allclose(fnet_zeros(Params(V=0.1))["stick_to_slip"], [3.3859028641], atol=1e-9)
    np.testing.assert_allclose(
        fnet_zeros(Params(V=0.5))["stick_to_slip"], [-1.4877210867, -1.4643770428, 3.3818565770], atol=1e-9
    )
    np.testing.assert_allclose(
        fnet_zeros(Params(V=5.0))["stick_to_slip"], [-1.6852060746, -1.3120760137, 3.3363605938], atol=1e-9
    )


def test_close_pair_of_zeros_is_resolved():
    # alpha just above the V = 0.5 threshold 2.99985105: the two left zeros are ~1e-3 apart.
    zeros = fnet_zeros(Params(V=0.5, alpha=2.99986))["stick_to_slip"]
    assert len(zeros) == 3
    assert 0.0 < zeros[1] - zeros[0] < 0.01


def test_overshoot_ruled_out_for_the_papers_parameters_by_a_small_margin():
    z, value = max_overshoot_force(Params(V=0.5))
    assert value == pytest.approx(-0.0039885557, abs=1e-9)
    assert z == pytest.approx(1.4726466, abs=1e-5)
    grid = np.linspace(0.6, math.sqrt(8.0), 20001)
    assert value >= max(net_force_overshoot(float(x), Params(V=0.5)) for x in grid) - 1e-12
    # A slightly stiffer pre-compression makes overshoot from stick possible.
    assert max_overshoot_force(Params(V=0.5, alpha=3.1))[1] > 0.0


def test_hold_intervals_match_stick_holds():
    for p in (Params(), Params(V=0.5), Params(alpha=4.0), Params(n=0.2, alpha=2.0)):
        intervals = hold_intervals(p)
        for z in np.linspace(-8.0, 8.0, 801):
            inside = any(a < z < b for a, b in intervals)
            on_edge = any(abs(z - e) < 1e-9 for ab in intervals for e in ab)
            if not on_edge:
                assert inside == stick_holds(float(z), p)
    # Default parameters: one interval between the overshoot and the stick-to-slip zeros.
    (interval,) = hold_intervals(Params())
    assert interval == pytest.approx((-3.3879261381, 3.3859028641), abs=1e-9)


def test_contact_in_stick_is_lost_only_for_light_load():
    # R = n - 1 + alpha/r - zeta*z*V/(z^2+1) > 0 for n >= 1 (paper, Section 4).
    assert contact_zeros_in_stick(Params()) == []
    zeros = contact_zeros_in_stick(Params(n=0.5, zeta=0.0))
    # n = 0.5, zeta = 0: R = 0 where alpha/r = 0.5, r = 6: z = +-sqrt(35).
    np.testing.assert_allclose(zeros, [-math.sqrt(35.0), math.sqrt(35.0)], atol=1e-12)


def test_wide_parameter_ranges_stay_cheap_and_exact():
    # alpha = 100, n = 1000: the bound is ~1e4; the grid is relative beyond |z| = 25.
    p = Params(alpha=100.0, n=1000.0, mu_s=10.0, mu_k=5.0, V=50.0, zeta=10.0)
    zeros = fnet_zeros(p)
    assert zeros["stick_to_slip"] == pytest.approx([9589.582885609], rel=1e-12)
    for z in zeros["stick_to_slip"]:
        assert abs(net_force_slip(z, p)) < 1e-12 * abs(z)
    for z in zeros["overshoot"]:
        assert abs(net_force_overshoot(z, p)) < 1e-12 * abs(z)
    # alpha = 100, n = 0.5: zeros near +-100 and near the origin, all found.
    assert len(fnet_zeros(Params(alpha=100.0, n=0.5))["stick_to_slip"]) == 3


def test_scan_grid_spacing():
    grid = scan_grid(-1000.0, 30.0, step=1e-2, inner=25.0, ratio=1e-3)
    assert grid[0] == -1000.0 and grid[-1] == 30.0
    assert np.all(np.diff(grid) > 0.0)
    inner = grid[np.abs(grid) <= 25.0]
    assert np.max(np.diff(inner)) <= 1e-2 + 1e-12
    outer = grid[grid < -25.0]
    assert np.max(np.diff(outer) / np.abs(outer[1:])) <= 1.0e-3 * (1.0 + 1e-9)
    assert len(grid) < 12000
