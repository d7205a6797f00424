"""
Hopf points in V, folds in n, alpha and V, and the Fig. 2/3 sweeps.

Computed against the paper (mu_s = 0.6, mu_k = 0.3, d = 20, alpha = 3, n = 1):

- Hopf, zeta = 0.01: right spiral at V = 0.3155371865, left at V = 0.3408383576. The paper's
  Section 10 says V ~ 3.2 (right) and ~ 3.5 (left): ten times too large, while its own regimes
  (V = 0.1, 0.33, 0.5, Sections 5-8) agree with the computed values. zeta = 0.05: 0.2350014239
  and 0.2604527056. zeta = 0: no Hopf point at all (the trace is d*(mu_s-mu_k)*exp(-d*V)*R > 0,
  tending to 0 from above), as Fig. 3 shows ("merged at Re = 0").
- Conclusions: "the disparity in velocity ... increased with an increase in damping ratio":
  computed gap 0.025302 (zeta = 0.01) and 0.025451 (zeta = 0.05), larger but only by 0.6 %.
- Fold in n (V = 0.5): 2.7678130568, left spiral and saddle merge (paper: "at n = 2.7").
- Fold in alpha (n = 1, V = 0.5): 2.0158185814 (paper: "in the range alpha < 2 there is just
  one spiral"); at V = 0.1 it is 2.1444698779.
- Fold in V (n = 1, alpha = 3): 1.9424e-4; below it only the right equilibrium exists.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bistable_sim.core.bifurcation import (
    eigenvalue_real_parts,
    equilibrium_branches,
    find_folds,
    find_hopf,
    lyapunov_coefficient,
    slip_lyapunov_coefficient,
)
from bistable_sim.core.equilibria import (
    equilibrium_positions,
    equilibrium_residual,
    equilibrium_slope,
    find_equilibria,
    label_equilibria,
)
from bistable_sim.core.params import Params


def spiral_trace(p: Params, name: str) -> float:
    eq = label_equilibria(find_equilibria(p))[name]
    return float(np.trace(eq.jacobian))


@pytest.mark.parametrize(
    ("zeta", "expected"),
    [
        (0.01, {"right": 0.31553718650778, "left": 0.34083835755985}),
        (0.05, {"right": 0.23500142392678, "left": 0.26045270558401}),
    ],
)
def test_hopf_points_of_the_papers_parameters(zeta, expected):
    p = Params(zeta=zeta)
    points = find_hopf(p)
    assert [h.equilibrium for h in points] == ["right", "left"]
    for h in points:
        assert h.V == pytest.approx(expected[h.equilibrium], abs=1e-10)
        assert h.direction == "stabilizing"
        at = p.replace(V=h.V)
        # Trace zero at the Hopf point, opposite signs just around it.
        assert abs(spiral_trace(at, h.equilibrium)) < 1e-10
        assert spiral_trace(p.replace(V=h.V - 1e-6), h.equilibrium) > 0.0
        assert spiral_trace(p.replace(V=h.V + 1e-6), h.equilibrium) < 0.0
        eq = label_equilibria(find_equilibria(at))[h.equilibrium]
        assert eq.eigenvalues[0].imag == pytest.approx(h.frequency, rel=1e-9)
        assert eq.z == pytest.approx(h.z, abs=1e-9)


def test_hopf_points_do_not_depend_on_the_grid():
    coarse = find_hopf(Params(), samples=23)
    fine = find_hopf(Params(), samples=1000)
    assert len(coarse) == len(fine) == 2
    for a, b in zip(coarse, fine, strict=True):
        assert a.V == pytest.approx(b.V, abs=1e-11)


def test_right_spiral_turns_stable_first_and_gap_grows_with_damping():
    gaps = []
    for zeta in (0.01, 0.05):
        named = {h.equilibrium: h.V for h in find_hopf(Params(zeta=zeta))}
        assert named["right"] < named["left"]
        gaps.append(named["left"] - named["right"])
    assert gaps[1] > gaps[0]
    assert gaps == pytest.approx([0.02530117, 0.02545128], abs=1e-7)


def test_undamped_spirals_never_turn_stable():
    # zeta = 0: trace = d*(mu_s-mu_k)*exp(-d*V)*R > 0 for all V; Fig. 3 shows Re -> 0, no crossing.
    assert find_hopf(Params(zeta=0.0)) == []
    for V in (0.5, 1.0, 3.0):
        for name in ("left", "right"):
            assert spiral_trace(Params(zeta=0.0, V=V), name) > 0.0


def test_no_stribeck_drop_means_no_hopf():
    # mu_s = mu_k: the trace -zeta*(z^2 + mu*z)/(z^2+1) does not depend on V.
    assert find_hopf(Params(mu_s=0.4, mu_k=0.4)) == []


def test_single_equilibrium_hopf():
    # Paper, Fig. 8 (n = 3): source at V = 0.1, sink at V = 0.5; computed Hopf at V = 0.37050753.
    (h,) = find_hopf(Params(n=3.0))
    assert h.equilibrium == "single"
    assert h.V == pytest.approx(0.3705075298, abs=1e-9)
    assert abs(spiral_trace(Params(n=3.0, V=h.V), "single")) < 1e-10


def test_hopf_search_range_is_validated():
    with pytest.raises(ValueError, match="V_min"):
        find_hopf(Params(), V_min=1.0, V_max=0.5)
    with pytest.raises(ValueError, match="V_min"):
        find_hopf(Params(), V_min=math.nan)
    assert find_hopf(Params(), V_min=0.4, V_max=1.0) == []


def count(p: Params) -> int:
    return len(equilibrium_positions(p))


@pytest.mark.parametrize(
    ("param", "base", "expected"),
    [
        ("n", Params(V=0.5), 2.767813056847),
        ("n", Params(V=0.1), 2.335928559406),
        ("alpha", Params(V=0.5), 2.015818581409),
        ("alpha", Params(V=0.1), 2.144469877859),
        ("V", Params(), 1.94243894887e-4),
    ],
)
def test_folds_of_the_papers_parameters(param, base, expected):
    (fold,) = find_folds(base, param)
    assert fold.value == pytest.approx(expected, abs=1e-11)
    assert fold.merging == "left+saddle"
    at = base.replace(**{param: fold.value})
    # g and g' vanish together at the fold.
    assert abs(equilibrium_residual(fold.z, at)) < 1e-10
    assert abs(equilibrium_slope(fold.z, at)) < 1e-10
    # The root count changes across it (n and V: 3 below, 1 above; alpha: 1 below, 3 above).
    below, above = (
        count(base.replace(**{param: fold.value - 1e-9})),
        count(base.replace(**{param: fold.value + 1e-9})),
    )
    assert sorted((below, above)) == [1, 3]


def bisect_count_change(p: Params, param: str, low: float, high: float) -> float:
    """Locate a root-count change by bisection on the count alone (independent of find_folds)."""
    c_low = count(p.replace(**{param: low}))
    for _ in range(60):
        mid = 0.5 * (low + high)
        if count(p.replace(**{param: mid})) == c_low:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def test_folds_agree_with_bisection_on_the_root_count():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        base = Params(
            zeta=0.01,
            alpha=rng.uniform(1.5, 8.0),
            n=rng.uniform(0.0, 4.0),
            V=rng.uniform(0.0, 1.0),
            mu_s=0.6,
            mu_k=rng.uniform(0.0, 0.6),
        )
        for param, (low, high) in (("n", (0.0, 50.0)), ("alpha", (1.0 + 1e-9, 20.0)), ("V", (0.0, 50.0))):
            values = [low, *(f.value for f in find_folds(base, param)), high]
            for a, b in itertools.pairwise(values):
                # Between consecutive folds the count is constant.
                mids = np.linspace(a, b, 7)[1:-1]
                assert len({count(base.replace(**{param: float(m)})) for m in mids}) == 1
            for f in find_folds(base, param):
                span = min(1e-3, 0.5 * f.value)  # stays inside the valid range (V >= 0)
                located = bisect_count_change(base, param, f.value - span, f.value + span)
                assert located == pytest.approx(f.value, abs=1e-10)
                checked += 1
    assert checked > 10


@pytest.mark.parametrize("V", [0.0, 0.05, 0.5])
def test_no_fold_in_alpha_without_load_only_a_crossing(V):
    # n = 0: g = -s*(z + mu0), roots -mu0 and +-sqrt(alpha^2-1) for every alpha: three roots on
    # both sides of alpha = sqrt(1 + mu0^2), where -sqrt(alpha^2-1) crosses -mu0 (transcritical).
    # The fold cubic is z*(z + mu0)^2: its double root is that crossing and is not a fold.
    p = Params(n=0.0, V=V)
    mu0 = p.mu_k + (p.mu_s - p.mu_k) * math.exp(-p.d * V)
    assert find_folds(p, "alpha") == []
    crossing = math.sqrt(1.0 + mu0 * mu0)
    assert count(p.replace(alpha=crossing - 1e-6)) == 3
    assert count(p.replace(alpha=crossing + 1e-6)) == 3
    at = p.replace(alpha=crossing)
    assert abs(equilibrium_residual(-mu0, at)) < 1e-15
    assert abs(equilibrium_slope(-mu0, at)) < 1e-12


def test_fold_in_alpha_for_small_load_is_simple():
    # n = 0.05 unfolds the crossing into one genuine fold (computed alpha = 1.2015103020).
    p = Params(n=0.05, V=0.5)
    (fold,) = find_folds(p, "alpha")
    assert fold.value == pytest.approx(1.2015103020306, abs=1e-11)
    assert count(p.replace(alpha=fold.value - 1e-9)) == 1
    assert count(p.replace(alpha=fold.value + 1e-9)) == 3


def test_no_friction_or_no_stribeck_drop_gives_no_folds():
    assert find_folds(Params(mu_s=0.0, mu_k=0.0), "n") == []
    assert find_folds(Params(mu_s=0.0, mu_k=0.0), "alpha") == []
    assert find_folds(Params(mu_s=0.5, mu_k=0.5), "V") == []


def test_fold_arguments_are_validated():
    with pytest.raises(ValueError, match="param"):
        find_folds(Params(), "zeta")
    with pytest.raises(ValueError, match="range"):
        find_folds(Params(), "n", low=3.0, high=1.0)
    assert find_folds(Params(V=0.5), "n", low=0.0, high=2.0) == []


def test_equilibrium_branches_versus_n_fig2b():
    values = np.linspace(0.0, 4.0, 81)
    b = equilibrium_branches(Params(V=0.5), "n", values)
    three = values < 2.767813056847
    assert np.array_equal(b["count"], np.where(three, 3, 1))
    assert np.all(np.isnan(b["saddle"][~three])) and np.all(np.isfinite(b["saddle"][three]))
    # Paper: the right spiral moves right, away from the origin, as n grows.
    right = np.where(three, b["right"], b["single"])
    assert np.all(np.diff(right) > 0.0)


def test_equilibrium_branches_versus_alpha_fig2c():
    values = np.linspace(1.05, 5.0, 80)
    b = equilibrium_branches(Params(V=0.5), "alpha", values)
    assert np.array_equal(b["count"], np.where(values > 2.015818581409, 3, 1))


def test_eigenvalue_real_parts_fig3():
    V = np.linspace(0.02, 0.6, 30)
    parts = eigenvalue_real_parts(Params(), V, [0.0, 0.01, 0.05])
    assert set(parts) == {0.0, 0.01, 0.05}
    # zeta = 0 stays positive; damped spirals end negative, the right one first.
    assert np.all(parts[0.0]["left"] > 0.0) and np.all(parts[0.0]["right"] > 0.0)
    for zeta in (0.01, 0.05):
        left, right = parts[zeta]["left"][:, 0], parts[zeta]["right"][:, 0]
        assert left[0] > 0.0 and right[0] > 0.0 and left[-1] < 0.0 and right[-1] < 0.0
        assert np.argmax(right < 0.0) <= np.argmax(left < 0.0)
    assert np.all(np.isnan(parts[0.01]["single"]))


def normal_form_tensors(omega: float, c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # x' = -omega*y + c*x*(x^2+y^2), y' = omega*x + c*y*(x^2+y^2): r' = c*r^3, so with
    # Kuznetsov's normalisation <q, q> = 1 the coefficient is l1 = 2*c/omega.
    A = np.array([[0.0, -omega], [omega, 0.0]])
    hess = np.zeros((2, 2, 2))
    third = np.zeros((2, 2, 2, 2))
    third[0, 0, 0, 0] = 6.0 * c
    for idx in ((0, 1, 1), (1, 0, 1), (1, 1, 0)):
        third[(0, *idx)] = 2.0 * c
    third[1, 1, 1, 1] = 6.0 * c
    for idx in ((0, 0, 1), (0, 1, 0), (1, 0, 0)):
        third[(1, *idx)] = 2.0 * c
    return A, hess, third


@pytest.mark.parametrize(("omega", "c"), [(1.0, -1.0), (2.0, 0.3), (0.5, 0.05)])
def test_lyapunov_coefficient_of_the_normal_form(omega, c):
    assert lyapunov_coefficient(*normal_form_tensors(omega, c)) == pytest.approx(2.0 * c / omega, rel=1e-12)


def test_lyapunov_coefficient_matches_guckenheimer_holmes_with_quadratic_terms():
    # x' = -w*y + f, y' = w*x + g; Guckenheimer & Holmes (3.4.11):
    # 16a = f_xxx + f_xyy + g_xxy + g_yyy + (f_xy(f_xx+f_yy) - g_xy(g_xx+g_yy) - f_xx g_xx + f_yy g_yy)/w,
    # and l1 = 2*a/w (Kuznetsov's normalisation, as for the normal form above).
    w = 1.7
    f_xx, f_xy, f_yy, f_xxx, f_xyy = 2.0, 0.5, -0.6, 0.3, -0.4
    g_xx, g_xy, g_yy, g_xxy, g_yyy = 1.4, -1.0, 0.4, 0.9, 0.2
    a = (
        f_xxx
        + f_xyy
        + g_xxy
        + g_yyy
        + (f_xy * (f_xx + f_yy) - g_xy * (g_xx + g_yy) - f_xx * g_xx + f_yy * g_yy) / w
    ) / 16.0
    A = np.array([[0.0, -w], [w, 0.0]])
    hess = np.array([[[f_xx, f_xy], [f_xy, f_yy]], [[g_xx, g_xy], [g_xy, g_yy]]])
    third = np.zeros((2, 2, 2, 2))
    third[0, 0, 0, 0] = f_xxx
    for idx in ((0, 1, 1), (1, 0, 1), (1, 1, 0)):
        third[(0, *idx)] = f_xyy
    for idx in ((0, 0, 1), (0, 1, 0), (1, 0, 0)):
        third[(1, *idx)] = g_xxy
    third[1, 1, 1, 1] = g_yyy
    assert lyapunov_coefficient(A, hess, third) == pytest.approx(2.0 * a / w, rel=1e-12)


def test_hopf_points_are_subcritical():
    # Paper (abstract, Sections 7-10): "subcritical Hopf-bifurcation", an unstable limit cycle
    # around each sink. Computed l1 > 0 at all four Hopf points: zeta = 0.01 right 0.49722, left
    # 0.37064; zeta = 0.05 right 2.48152, left 1.85663.
    expected = {0.01: {"right": 0.497223, "left": 0.370640}, 0.05: {"right": 2.481517, "left": 1.856634}}
    for zeta, named in expected.items():
        for h in find_hopf(Params(zeta=zeta)):
            assert h.criticality == "subcritical"
            assert h.first_lyapunov == pytest.approx(named[h.equilibrium], rel=1e-5)
            at = Params(zeta=zeta, V=h.V)
            # Independent of the finite-difference step.
            assert slip_lyapunov_coefficient(h.z, at, step=2e-3) == pytest.approx(h.first_lyapunov, rel=1e-6)
