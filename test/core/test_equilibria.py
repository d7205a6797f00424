"""
Equilibria of the slip phase: roots of eq. 7, Jacobian, eigenvalues and kinds.

Paper (Section 3, Figs. 2a and 3), zeta = 0.01, alpha = 3, n = 1: three equilibria for every V,
two spirals around a saddle. Computed: V = 0.1 -> z = -2.3653 (spiral source), -0.5497
(saddle), 3.1684 (spiral source); V = 0.33 -> left source (Re = +9.1e-4), right sink
(Re = -1.25e-3); V = 0.5 -> both sinks. This matches the paper's three regimes at V = 0.1,
0.33, 0.5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.core.equilibria import (
    EQUILIBRIUM_KINDS,
    classify,
    critical_points,
    eigenvalues_of,
    equilibrium_friction,
    equilibrium_positions,
    equilibrium_residual,
    equilibrium_slope,
    find_equilibria,
    label_equilibria,
    root_bound,
    slip_jacobian,
)
from bistable_sim.core.model import slip_acceleration
from bistable_sim.core.params import Params


def random_params(rng: np.random.Generator, count: int) -> list[Params]:
    out = []
    for _ in range(count):
        mu_s = rng.uniform(0.0, 1.5)
        out.append(
            Params(
                zeta=rng.uniform(0.0, 0.5),
                alpha=1.0 + rng.exponential(3.0),
                n=rng.uniform(0.0, 6.0),
                V=rng.uniform(0.0, 2.0),
                mu_s=mu_s,
                mu_k=rng.uniform(0.0, mu_s),
                d=rng.uniform(0.1, 40.0),
            )
        )
    return out


PARAM_SETS = random_params(np.random.default_rng(1234), 300)


def quartic_roots(p: Params) -> list[float]:
    """
    Return the roots of eq. 7 by an independent route.

    With r = sqrt(z^2+1), eq. 7 reads alpha*(z + mu0) = r*(z - mu0*(n-1)); squaring gives a
    quartic whose real roots that satisfy the unsquared sign condition are the equilibria.
    """
    mu0 = equilibrium_friction(p)
    a, c = p.alpha, mu0 * (p.n - 1.0)
    # (z^2+1)*(z-c)^2 - a^2*(z+mu0)^2
    poly = np.polymul([1.0, 0.0, 1.0], np.polymul([1.0, -c], [1.0, -c]))
    poly = np.polysub(poly, a * a * np.polymul([1.0, mu0], [1.0, mu0]))
    roots = []
    for z in np.roots(poly):
        if abs(z.imag) > 1e-7:
            continue
        z = z.real
        lhs, rhs = a * (z + mu0), math.sqrt(z * z + 1.0) * (z - c)
        if lhs * rhs >= 0.0:
            roots.append(z)
    return sorted(roots)


def test_residual_equals_slip_acceleration_at_rest():
    p = Params()
    for z in np.linspace(-6.0, 6.0, 41):
        assert equilibrium_residual(z, p) == pytest.approx(slip_acceleration(z, 0.0, p), abs=1e-15)


@pytest.mark.parametrize("index", range(0, 300, 3))
def test_roots_have_tiny_residual_and_match_the_quartic(index):
    p = PARAM_SETS[index]
    roots = equilibrium_positions(p)
    assert 1 <= len(roots) <= 3
    for z in roots:
        assert abs(equilibrium_residual(z, p)) < 1e-12
        assert abs(z) < root_bound(p)
    independent = quartic_roots(p)
    # Near a fold the quartic's double root is ill-conditioned; skip only those sets.
    if any(abs(equilibrium_slope(z, p)) < 1e-4 for z in roots):
        return
    assert len(independent) == len(roots)
    np.testing.assert_allclose(roots, independent, atol=1e-7)


def test_root_count_matches_a_dense_sign_scan():
    for p in PARAM_SETS[1::3]:
        bound = root_bound(p)
        grid = np.linspace(-bound, bound, 20001)
        g = np.array([equilibrium_residual(z, p) for z in grid])
        changes = int(np.sum(g[:-1] * g[1:] < 0.0))
        assert changes == len(equilibrium_positions(p))


def test_critical_points_are_where_the_slope_vanishes():
    for p in PARAM_SETS[:100]:
        mu0 = equilibrium_friction(p)
        crit = critical_points(p.alpha, mu0)
        assert len(crit) in (0, 2)
        for z in crit:
            assert abs(equilibrium_slope(z, p)) < 1e-12
        if crit:
            # g increases between its critical points, decreases outside.
            mid = 0.5 * (crit[0] + crit[1])
            assert equilibrium_slope(mid, p) > 0.0
            assert equilibrium_slope(crit[0] - 1.0, p) < 0.0
            assert equilibrium_slope(crit[1] + 1.0, p) < 0.0


@pytest.mark.parametrize("alpha", [1.01, 1.5, 3.0, 7.0, 40.0])
def test_no_friction_closed_form(alpha):
    # mu0 = 0: g = -s*z, roots 0 (saddle, det = 1 - alpha < 0) and +-sqrt(alpha^2-1), where with
    # zeta = 0 the Jacobian is [[0, 1], [-(alpha^2-1)/alpha^2, 0]]: centres of frequency
    # sqrt(alpha^2-1)/alpha.
    p = Params(zeta=0.0, alpha=alpha, mu_s=0.0, mu_k=0.0)
    eqs = find_equilibria(p)
    root = math.sqrt(alpha * alpha - 1.0)
    np.testing.assert_allclose([e.z for e in eqs], [-root, 0.0, root], rtol=1e-13, atol=1e-14)
    assert [e.kind for e in eqs] == ["center", "saddle", "center"]
    freq = root / alpha
    for e in (eqs[0], eqs[2]):
        assert e.eigenvalues[0].real == 0.0
        assert e.eigenvalues[0].imag == pytest.approx(freq, rel=1e-12)
        assert e.eigenvalues[1].imag == pytest.approx(-freq, rel=1e-12)
    assert eqs[1].eigenvalues[0].real == pytest.approx(math.sqrt(alpha - 1.0), rel=1e-12)
    assert eqs[1].eigenvalues[1].real == pytest.approx(-math.sqrt(alpha - 1.0), rel=1e-12)


@pytest.mark.parametrize(("mu", "n"), [(0.3, 1.0), (0.6, 1.0), (0.3, 2.0), (0.1, 0.0)])
def test_constant_friction_undamped_is_conservative(mu, n):
    # zeta = 0 and mu_s = mu_k: the slip field has no z_dot dependence, trace J = 0 exactly, so
    # spirals are centres with frequency sqrt(-g'(z)), saddles have eigenvalues +-sqrt(g'(z)).
    p = Params(zeta=0.0, mu_s=mu, mu_k=mu, n=n)
    for e in find_equilibria(p):
        slope = equilibrium_slope(e.z, p)
        assert e.jacobian[1, 1] == 0.0
        if slope < 0.0:
            assert e.kind == "center"
            assert e.eigenvalues[0].imag == pytest.approx(math.sqrt(-slope), rel=1e-12)
        else:
            assert e.kind == "saddle"
            assert e.eigenvalues[0].real == pytest.approx(math.sqrt(slope), rel=1e-12)


@pytest.mark.parametrize("alpha", [1.2, 3.0, 9.0])
def test_residual_closed_form_at_unit_load(alpha):
    # n = 1: g(z) = -(1 - alpha/r)*z + mu0*alpha/r, so g(-mu0) = mu0 for every alpha.
    p = Params(alpha=alpha, n=1.0, V=0.2)
    mu0 = equilibrium_friction(p)
    assert equilibrium_residual(-mu0, p) == pytest.approx(mu0, rel=1e-14)


def finite_difference_jacobian(z: float, z_dot: float, p: Params, step: float = 1e-6) -> np.ndarray:
    def field(u: np.ndarray) -> np.ndarray:
        return np.array([u[1], slip_acceleration(u[0], u[1], p)])

    u0 = np.array([z, z_dot])
    cols = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = step
        cols.append((field(u0 + e) - field(u0 - e)) / (2.0 * step))
    return np.column_stack(cols)


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(7)
    for p in PARAM_SETS[:120]:
        z = rng.uniform(-5.0, 5.0)
        # Stay on the slip side, away from the kink at z_dot = V.
        z_dot = p.V - rng.uniform(0.01, 2.0)
        J = slip_jacobian(z, z_dot, p)
        fd = finite_difference_jacobian(z, z_dot, p)
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7)


def test_jacobian_matches_the_papers_eq9():
    rng = np.random.default_rng(8)
    for p in PARAM_SETS[:60]:
        u1 = rng.uniform(-4.0, 4.0)
        u2 = p.V - rng.uniform(0.0, 1.0)
        q = 1.0 + u1 * u1
        a, xi = p.alpha, p.zeta
        mu = p.mu_k + (p.mu_s - p.mu_k) * math.exp(-p.d * (p.V - u2))
        j21 = (
            -1.0
            - u1**2 * a / q**1.5
            + a / math.sqrt(q)
            + 2.0 * u1**3 * u2 / q**2 * xi
            - 2.0 * u1 * u2 / q * xi
            + mu * (2.0 * u1**2 * u2 / q**2 * xi - u1 * a / q**1.5 - u2 / q * xi)
        )
        j22 = (
            -(u1**2) / q * xi
            + p.d
            * (p.mu_s - p.mu_k)
            * math.exp(-p.d * (p.V - u2))
            * (p.n - 1.0 + a / math.sqrt(q) - u1 * u2 / q * xi)
            - u1 / q * mu * xi
        )
        J = slip_jacobian(u1, u2, p)
        assert J[0, 0] == 0.0 and J[0, 1] == 1.0
        assert J[1, 0] == pytest.approx(j21, rel=1e-12, abs=1e-12)
        assert J[1, 1] == pytest.approx(j22, rel=1e-12, abs=1e-12)


def test_jacobian_entry_at_equilibrium_is_the_slope():
    # det J = -j21 = -g'(z): saddles are where g increases.
    for p in PARAM_SETS[:60]:
        for e in find_equilibria(p):
            assert e.jacobian[1, 0] == pytest.approx(equilibrium_slope(e.z, p), rel=1e-10, abs=1e-12)


def test_eigenvalues_agree_with_numpy():
    for p in PARAM_SETS[:60]:
        for e in find_equilibria(p):
            ours = sorted(e.eigenvalues, key=lambda v: (v.real, v.imag))
            ref = sorted(np.linalg.eigvals(e.jacobian), key=lambda v: (v.real, v.imag))
            np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
            assert e.kind in EQUILIBRIUM_KINDS


@pytest.mark.parametrize(
    ("matrix", "kind"),
    [
        ([[0.0, 1.0], [2.0, 0.5]], "saddle"),
        ([[0.0, 1.0], [-1.0, 0.5]], "spiral_source"),
        ([[0.0, 1.0], [-1.0, -0.5]], "spiral_sink"),
        ([[0.0, 1.0], [-1.0, 3.0]], "node_source"),
        ([[0.0, 1.0], [-1.0, -3.0]], "node_sink"),
        ([[0.0, 1.0], [-1.0, 0.0]], "center"),
        ([[0.0, 1.0], [0.0, -1.0]], "degenerate"),
    ],
)
def test_classify(matrix, kind):
    assert classify(np.array(matrix)) == kind


def test_eigenvalues_of_orders_larger_real_part_first():
    first, second = eigenvalues_of(np.array([[0.0, 1.0], [2.0, 1.0]]))
    assert first == pytest.approx(2.0) and second == pytest.approx(-1.0)


@pytest.mark.parametrize(
    ("V", "kinds"),
    [
        (0.1, ["spiral_source", "saddle", "spiral_source"]),
        (0.33, ["spiral_source", "saddle", "spiral_sink"]),
        (0.5, ["spiral_sink", "saddle", "spiral_sink"]),
    ],
)
def test_papers_three_regimes(V, kinds):
    # Paper, Sections 6-8: source/saddle/source at V = 0.1, source/saddle/sink at 0.33,
    # sink/saddle/sink at 0.5 (zeta = 0.01, alpha = 3, n = 1). Reproduced.
    eqs = find_equilibria(Params(V=V))
    assert [e.kind for e in eqs] == kinds
    if V == 0.1:
        # Section 6 applies Bendixson with "divergence = j22 < 0" at the sources; the divergence
        # at the spirals is the trace, computed +0.94135 (left) and +0.72312 (right): positive,
        # as it must be at a source. The sign in the text is a slip.
        traces = [float(np.trace(e.jacobian)) for e in (eqs[0], eqs[2])]
        np.testing.assert_allclose(traces, [0.9413486424, 0.7231229385], atol=1e-9)
    # Section 4: no detachment at the equilibria (R > 0 for n >= 1).
    assert all(e.contact_force > 0.5 for e in eqs)


def test_default_equilibria_values():
    # zeta = 0.01, alpha = 3, n = 1, V = 0.1; the paper gives no numbers, only Fig. 2a
    # (left near -2.4, saddle near -0.5, right near 3.2).
    eqs = find_equilibria(Params())
    np.testing.assert_allclose(
        [e.z for e in eqs], [-2.36529919442, -0.54968688182, 3.16843315111], atol=1e-10
    )


def test_three_equilibria_for_every_belt_speed_above_a_tiny_fold():
    # Paper, Fig. 2a: "the number of fixed points is independent of velocity" (n = 1, alpha = 3,
    # plotted from V ~ 0.01). Computed: true for V > 1.9424e-4; at V = 0, mu0 = mu_s = 0.6 and
    # only the right equilibrium exists (left spiral and saddle merge at V = 1.9424e-4, see
    # test_bifurcation).
    for V in np.linspace(0.001, 5.0, 101):
        assert len(find_equilibria(Params(V=float(V)))) == 3
    assert len(find_equilibria(Params(V=0.0))) == 1


def test_single_equilibrium_for_heavy_load():
    # Paper, Fig. 8 (n = 3, alpha = 3): one equilibrium, "a spiral source for V = 0.1", a sink at
    # V = 0.5. Computed: at V = 0.1 it is a NODE source (real eigenvalues 1.5887 and 0.6388:
    # trace^2 > 4 det because the Stribeck term d*(mu_s-mu_k)*exp(-d*V)*R is large); it is a
    # spiral source at V = 0.3 and a spiral sink at V = 0.5.
    (low,) = find_equilibria(Params(n=3.0, V=0.1))
    assert low.kind == "node_source"
    np.testing.assert_allclose([v.real for v in low.eigenvalues], [1.5887025337, 0.6387567955], atol=1e-9)
    assert [e.kind for e in find_equilibria(Params(n=3.0, V=0.3))] == ["spiral_source"]
    assert [e.kind for e in find_equilibria(Params(n=3.0, V=0.5))] == ["spiral_sink"]


def test_label_equilibria():
    three = find_equilibria(Params())
    names = label_equilibria(three)
    assert list(names) == ["left", "saddle", "right"]
    assert names["saddle"].kind == "saddle"
    one = find_equilibria(Params(n=3.0))
    assert list(label_equilibria(one)) == ["single"]
    assert label_equilibria([]) == {}


def test_as_dict_is_json_shaped():
    e = find_equilibria(Params())[0]
    d = e.as_dict()
    assert set(d) == {"z", "kind", "eigenvalues", "contact_force"}
    assert d["eigenvalues"][0] == [e.eigenvalues[0].real, e.eigenvalues[0].imag]
    assert d["eigenvalues"][1][1] == pytest.approx(-d["eigenvalues"][0][1])


def test_contract_names_are_reachable_from_equilibria():
    import bistable_sim.core.bifurcation as bifurcation
    import bistable_sim.core.equilibria as equilibria
    import bistable_sim.core.stick as stick

    assert equilibria.find_hopf is bifurcation.find_hopf
    assert equilibria.find_folds is bifurcation.find_folds
    assert equilibria.fnet_zeros is stick.fnet_zeros
    with pytest.raises(AttributeError):
        _ = equilibria.no_such_name
