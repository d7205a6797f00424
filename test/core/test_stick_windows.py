"""Tests of the compiled stick exit windows (core.stick_windows) against the pure-Python oracle stick.exit_windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.core import hybrid, model, stick
from bistable_sim.core import stick_windows as sw
from bistable_sim.core.params import Params

FUNCTIONS = {
    "stick_to_slip": model.net_force_slip,
    "overshoot": model.net_force_overshoot,
    "detachment": lambda z, p: -model.stick_contact_force(z, p),
}
EPS = float(np.finfo(float).eps)


def _random_params(rng: np.random.Generator, count: int) -> list[Params]:
    """Parameter sets spread over the valid ranges of core.params (log-uniform where they are wide)."""
    out = []
    for i in range(count):
        wide = i % 2 == 0
        out.append(Params(
            zeta=float(10.0 ** rng.uniform(-4, 1)) if wide else float(rng.uniform(0.0, 0.2)),
            alpha=float(10.0 ** rng.uniform(0, 2)) if wide else float(rng.uniform(1.0 + 1e-6, 6.0)),
            n=float(10.0 ** rng.uniform(-3, 3)) if i % 4 == 0 else float(rng.uniform(0.0, 5.0)),
            V=float(rng.uniform(0.0, 50.0)) if i % 5 == 0 else float(rng.uniform(0.0, 2.0)),
            mu_s=float(rng.uniform(0.0, 10.0)) if i % 3 == 0 else float(rng.uniform(0.0, 2.0)),
            mu_k=0.0,
        ))
    return out


def _tolerance(key: str, z: float, p: Params) -> float:
    """How far an edge may lie from the oracle's: 1e-14 relative plus the zero's own uncertainty."""
    f = FUNCTIONS[key]
    h = 1e-7 * max(1.0, abs(z))
    slope = abs(f(z + h, p) - f(z - h, p)) / (2.0 * h)
    zv = p.zeta * p.V
    size = 1.0 + abs(z) + p.alpha + p.n + zv + p.mu_s * (1.0 + p.alpha + p.n + zv)
    noise = 16.0 * EPS * size
    return 1e-14 * max(1.0, abs(z)) + (noise / slope if slope > 0.0 else math.inf)


def _compare(p: Params) -> tuple[int, int]:
    """Assert the compiled windows equal the oracle's; return (edges, edges equal bit for bit)."""
    want = stick.exit_windows(p)
    got = sw.exit_windows(p)
    edges = same = 0
    for key in sw.KEYS:
        assert len(got[key]) == len(want[key]), (p, key, got[key], want[key])
        for w_got, w_want in zip(got[key], want[key], strict=True):
            for a, b in zip(w_got, w_want, strict=True):
                edges += 1
                same += a == b
                if not math.isfinite(b):
                    assert a == b, (p, key, got[key], want[key])
                else:
                    assert abs(a - b) <= _tolerance(key, b, p), (p, key, got[key], want[key])
    return edges, same


def test_window_rows_follow_hybrid_order():
    assert sw.KEYS == tuple(key for key, _phase in hybrid._WINDOW_KEYS)


def test_closed_form_coefficients_are_the_fft_of_the_theta_functions():
    rng = np.random.default_rng(3)
    theta = 2.0 * np.pi * np.arange(16) / 16
    for p in _random_params(rng, 60):
        for which, g in enumerate(stick._theta_functions(p)[key] for key in sw.KEYS):
            coef = np.fft.fft(g(theta)) / 16
            a, b = sw._fourier(which, p.zeta * p.V, p.alpha, p.n, p.mu_s)
            want_a = np.array([coef[0].real, *(2.0 * coef[1:4].real)])
            want_b = np.array([0.0, *(-2.0 * coef[1:4].imag)])
            scale = np.abs(coef).max()
            np.testing.assert_allclose(a, want_a, rtol=0.0, atol=1e-14 * scale)
            np.testing.assert_allclose(b, want_b, rtol=0.0, atol=1e-14 * scale)
            assert np.all(np.abs(coef[4:13]) < 1e-14 * scale)


def test_critical_angles_are_every_sign_change_of_the_derivative():
    rng = np.random.default_rng(4)
    grid = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 4001)[1:-1]
    ks = np.arange(1, 4)
    for p in _random_params(rng, 60):
        for which in range(3):
            zv = p.zeta * p.V
            a, b = sw._fourier(which, zv, p.alpha, p.n, p.mu_s)

            def slope(t, a=a, b=b):
                t = np.asarray(t, dtype=float)[..., None]
                return np.sum(ks * (b[1:] * np.cos(ks * t) - a[1:] * np.sin(ks * t)), axis=-1)

            out = np.empty(sw.MAX_NODES)
            angles = np.sort(out[: sw._critical_angles(which, zv, p.alpha, p.n, p.mu_s, out, 0)])
            scale = np.abs(np.concatenate([a, b])).sum()
            assert np.all(np.abs(slope(angles)) <= 1e-12 * scale)
            values = slope(grid)
            for i in np.flatnonzero(values[:-1] * values[1:] < 0.0):
                assert np.any((angles >= grid[i]) & (angles <= grid[i + 1])), (p, which, grid[i])


def test_windows_equal_the_oracle_over_many_parameter_sets():
    rng = np.random.default_rng(5)
    edges = same = 0
    for p in _random_params(rng, 1200):
        e, s = _compare(p)
        edges += e
        same += s
    assert edges > 4000
    assert same >= 0.9 * edges  # the rest differ by an ulp or two (their nodes are not the FFT's)


EDGE_CASES = {
    "default": Params(),
    "window of width 1e-5": Params(V=0.5, alpha=2.9998510488),
    "no belt speed, no damping": Params(V=0.0, zeta=0.0),
    "no damping": Params(zeta=0.0),
    "no belt speed": Params(V=0.0),
    "n = 0": Params(n=0.0),
    "n = 1: R -> 0 far out": Params(n=1.0),
    "n just below 1: detachment from |z| ~ 3e12": Params(n=1.0 - 1e-12),
    "n just above 1": Params(n=1.0 + 1e-12),
    "n below 1: detachment from |z| ~ 3e6": Params(n=1.0 - 1e-6),
    "mu_s = mu_k": Params(mu_s=0.3, mu_k=0.3),
    "mu_s = mu_k = 0": Params(mu_s=0.0, mu_k=0.0),
    "alpha just above 1": Params(alpha=1.0 + 1e-9),
    "largest everything": Params(alpha=100.0, n=1000.0, mu_s=10.0, mu_k=0.0, V=50.0, zeta=10.0),
    "largest but n = 0": Params(alpha=100.0, n=0.0, mu_s=10.0, mu_k=0.0, V=50.0, zeta=10.0),
    "heavy load": Params(n=1000.0),
    "alpha = 100, n near alpha - 1": Params(alpha=100.0, n=98.9, zeta=0.0, V=0.0),
    "largest damping at the smallest speed": Params(zeta=10.0, V=1e-12),
}


@pytest.mark.parametrize("p", EDGE_CASES.values(), ids=EDGE_CASES.keys())
def test_windows_equal_the_oracle_in_edge_cases(p):
    _compare(p)


def test_edge_cases_cover_unbounded_empty_and_far_windows():
    got = {name: sw.exit_windows(p) for name, p in EDGE_CASES.items()}
    default = got["default"]
    assert default["stick_to_slip"][-1][1] == math.inf and default["overshoot"][0][0] == -math.inf
    assert default["detachment"] == [] and got["n = 1: R -> 0 far out"]["detachment"] == []
    (a, b), (c, d) = got["n just below 1: detachment from |z| ~ 3e12"]["detachment"]
    assert a == -math.inf and d == math.inf and -4e12 < b < -2e12 and 2e12 < c < 4e12
    assert got["mu_s = mu_k"] == sw.exit_windows(Params(mu_s=0.3, mu_k=0.0))


def _tangency_alpha() -> float:
    """Return the alpha (V = 0.5) where the narrow stick-to-slip window near z = -1.476 opens (oracle)."""
    lo, hi = 2.99985, 2.9998510488
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if len(stick.exit_windows(Params(V=0.5, alpha=mid))["stick_to_slip"]) == 2:
            hi = mid
        else:
            lo = mid
    return hi


def test_windows_equal_the_oracle_at_a_tangency():
    alpha = _tangency_alpha()
    for rel in (1e-6, 1e-9, 1e-12, 1e-14, 0.0):
        for sign in (1.0, -1.0):
            p = Params(V=0.5, alpha=alpha * (1.0 + sign * rel) if rel else alpha)
            _compare(p)
    opened = sw.exit_windows(Params(V=0.5, alpha=alpha))["stick_to_slip"]
    assert len(opened) == 2 and opened[0][1] - opened[0][0] < 1e-6  # a double root, just split


def test_batch_rows_equal_single_sets():
    rng = np.random.default_rng(6)
    params = [*_random_params(rng, 150), *EDGE_CASES.values()]
    prms = np.array([[p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d] for p in params])
    ws, we, wn = sw.window_arrays_many(prms)
    m = max(1, int(wn.max()))
    assert ws.shape == we.shape == (len(params), 3, m) and wn.shape == (len(params), 3)
    for j, p in enumerate(params):
        one_s, one_e, one_n = sw.window_arrays(p)
        assert one_s.shape[1] == max(1, int(one_n.max()))
        np.testing.assert_array_equal(wn[j], one_n)
        np.testing.assert_array_equal(ws[j, :, : one_s.shape[1]], one_s)
        np.testing.assert_array_equal(we[j, :, : one_e.shape[1]], one_e)
        assert not ws[j, :, one_s.shape[1] :].any() and not we[j, :, one_e.shape[1] :].any()
    empty = sw.window_arrays_many(np.zeros((0, 7)))
    assert empty[0].shape == (0, 3, 1) and empty[2].shape == (0, 3)
    with pytest.raises(ValueError, match="shape"):
        sw.window_arrays_many(np.zeros((3, 4)))


def test_hybrid_uses_the_compiled_windows():
    p = Params(n=0.0, V=0.3)
    arrays = hybrid._window_arrays(p)
    for got, want in zip(arrays, sw.window_arrays(p), strict=True):
        np.testing.assert_array_equal(got, want)
    windows = hybrid._stick_windows(p)
    for k, ((starts, ends, phase), (key, want_phase)) in enumerate(zip(windows, hybrid._WINDOW_KEYS, strict=True)):
        assert phase is want_phase
        assert list(zip(starts, ends, strict=True)) == sw.exit_windows(p)[key]
        assert all(type(x) is float for x in (*starts, *ends)) and len(starts) == arrays[2][k]


def test_a_failed_search_falls_back_to_the_oracle(monkeypatch):
    p = Params(n=0.0)
    want = sw._oracle_arrays(p)
    compiled = sw.windows_many

    def failing(prms):
        status, ws, we, wn = compiled(prms)
        status[0] = sw.NOT_CONVERGED
        ws[0] = we[0] = 1.0  # garbage the fallback must not keep
        return status, ws, we, wn

    monkeypatch.setattr(sw, "windows_many", failing)
    for got, w in zip(sw.window_arrays(p), want, strict=True):
        np.testing.assert_array_equal(got, w)
    prms = np.array([[p.zeta, p.alpha, p.n, p.V, p.mu_s], [0.01, 3.0, 1.0, 0.1, 0.6]])
    ws, we, wn = sw.window_arrays_many(prms)
    np.testing.assert_array_equal(wn[0], want[2])
    np.testing.assert_array_equal(ws[0, :, : want[0].shape[1]], want[0])
    np.testing.assert_array_equal(we[0, :, : want[1].shape[1]], want[1])
    assert not ws[0, :, want[0].shape[1] :].any()
