"""
Benchmark: one period of the stick-slip orbit at V = 0.1 (n = 1, alpha = 3, zeta = 0.01) by three methods.

1. ``core.hybrid`` (event-driven, exact stick, DOP853): the compiled kernel (``hybrid.next_event``,
   warmed up before timing) and, for comparison, the pure-Python engine it replaced
   (``hybrid.simulate_reference``, same numbers);
2. ``scipy.integrate.solve_ivp`` with terminal event functions (``direction`` set), one call per
   phase (what a Python user would write), methods RK45, DOP853 and LSODA (Radau and BDF were
   tried: at their cheapest passing settings 4x and 10x slower than LSODA on this non-stiff
   problem), ``atol`` = ``rtol`` or ``rtol/100``. The stick phase is integrated too (``z' = V``
   with the release as terminal event), about a tenth of solve_ivp's time per period;
3. a fixed-step switch model like the paper's (RK4 with a stick band ``|z_dot - V| < delta``,
   ``delta = h``, switching at step resolution).

Each method starts at the orbit's stick onset ``z*`` and returns the time of the next stick
onset: the period. Accuracy is the relative error of that period against the reference
(``core.hybrid`` at rtol = 1e-12, checked against solve_ivp DOP853 at rtol = 1e-13). For 1 and 2
the tolerance is swept and the cheapest setting within 1e-8 relative is kept (equal accuracy);
for 3 the step is halved until the period has 5 correct digits. Times are the best of several
repeats (process CPU time, seconds per period); the cheapest core.hybrid setting and the three
cheapest solve_ivp settings are timed again in alternation and solve_ivp gets the best of its
three. The last line printed is a JSON object.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable

from scipy.integrate import solve_ivp

from bistable_sim.core import hybrid, model, orbits
from bistable_sim.core.hybrid import EventKind, State
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params

TARGET = 1e-8
PARAMS = Params(V=0.1, n=1.0, alpha=3.0, zeta=0.01)


def best_time(fn: Callable[[], float], *, budget: float = 0.6, repeats: int = 5) -> tuple[float, float]:
    """
    Return ``(CPU seconds per call, result)``: best of ``repeats`` batches of about ``budget/repeats`` s.

    Process CPU time, not wall time: the machine is shared and both contenders are
    single-threaded, so time spent descheduled is left out of both.
    """
    t0 = time.process_time()
    result = fn()
    once = max(time.process_time() - t0, 1e-6)
    number = max(1, int(budget / repeats / once))
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(number):
            fn()
        best = min(best, (time.process_time() - t0) / number)
    return best, result


def period_hybrid(z_star: float, p: Params, rtol: float) -> float:
    """Return the period by the compiled engine: the time of the next stick onset (``hybrid.next_event``)."""
    start = State(0.0, z_star, p.V, Phase.STICK)
    return hybrid.next_event(start, p, (EventKind.STICK_ONSET,), tau_max=100.0, rtol=rtol, atol=rtol).tau


def period_reference(z_star: float, p: Params, rtol: float) -> float:
    """Return the period by the pure-Python engine (``hybrid.simulate_reference``: the previous one)."""
    start = State(0.0, z_star, p.V, Phase.STICK)
    tr = hybrid.simulate_reference(start, 100.0, p, stop_on=(EventKind.STICK_ONSET,), rtol=rtol, atol=rtol)
    return tr.events[-1].tau


def period_solve_ivp(z_star: float, p: Params, method: str, rtol: float, atol: float) -> float:
    """Return the period the straightforward way: one solve_ivp call per phase, each with a terminal event."""
    V = p.V

    def stick(_t, y):
        return [V, 0.0]

    def slip(_t, y):
        return [y[1], model.slip_acceleration(y[0], y[1], p)]

    def release(_t, y):
        return model.net_force_slip(y[0], p)

    release.terminal = True
    release.direction = 1

    def reach_belt(_t, y):
        return y[1] - V

    reach_belt.terminal = True
    reach_belt.direction = 1
    s = solve_ivp(stick, (0.0, 100.0), [z_star, V], method=method, events=release, rtol=rtol, atol=atol)
    t1, z1 = float(s.t_events[0][0]), float(s.y_events[0][0][0])
    s = solve_ivp(slip, (t1, t1 + 100.0), [z1, V], method=method, events=reach_belt, rtol=rtol, atol=atol)
    return float(s.t_events[0][0])


def period_switch_model(z_star: float, p: Params, h: float) -> float:
    """Fixed-step RK4 switch model: stuck while ``|z_dot - V| < delta`` and static friction holds."""
    V = p.V
    delta = h
    acc = model.slip_acceleration
    z, v, t = z_star, V, 0.0
    stuck = True
    left = False
    while t < 100.0:
        if stuck:
            z += V * h
            t += h
            if not model.stick_holds(z, p):
                stuck = False
                left = True
            continue
        k1v = acc(z, v, p)
        k2v = acc(z + 0.5 * h * v, v + 0.5 * h * k1v, p)
        k3v = acc(z + 0.5 * h * (v + 0.5 * h * k1v), v + 0.5 * h * k2v, p)
        k4v = acc(z + h * (v + 0.5 * h * k2v), v + h * k3v, p)
        z += h * (v + h * (k1v + 0.5 * k2v + 0.5 * k3v) / 3.0)
        z_next_v = v + h * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0
        t += h
        crossed = (v - V) * (z_next_v - V) <= 0.0 or abs(z_next_v - V) < delta
        v = z_next_v
        if left and crossed and v > V - delta and model.stick_holds(z, p):
            return t
    return math.nan


def main() -> int:
    p = PARAMS
    hybrid.warm_up()  # the compile (or cache load) is not part of a period
    t_setup = time.perf_counter()
    orbit = orbits.stick_slip_orbit(2.8, p)
    z_star = orbit.stick_onset_z
    reference = period_hybrid(z_star, p, 1e-12)
    check = period_solve_ivp(z_star, p, "DOP853", 1e-13, 1e-15)
    print(f"stick-slip orbit at V={p.V:g}: onset z*={z_star:.12f}, period {reference:.12f}"
          f" (solve_ivp DOP853 rtol=1e-13: {check:.12f}, rel. diff {abs(check - reference) / reference:.1e});"
          f" located in {time.perf_counter() - t_setup:.3f} s")
    print(f"target: period within {TARGET:g} relative; times are CPU seconds per period (best of 5)")

    def rel(value: float) -> float:
        return abs(value - reference) / reference

    rows = []
    for rtol in (1e-8, 3e-9, 1e-9):
        sec, value = best_time(lambda rtol=rtol: period_reference(z_star, p, rtol), budget=0.3)
        rows.append(("pure-Python engine", f"rtol={rtol:g}", rtol, sec, rel(value)))
    for rtol in (1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 1e-11, 1e-12):
        sec, value = best_time(lambda rtol=rtol: period_hybrid(z_star, p, rtol))
        rows.append(("core.hybrid", f"rtol={rtol:g}", rtol, sec, rel(value)))
    for method in ("RK45", "DOP853", "LSODA"):
        for ratio in (1e-2, 1.0):
            for rtol in (1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 1e-10):
                sec, value = best_time(
                    lambda rtol=rtol, method=method, ratio=ratio: period_solve_ivp(
                        z_star, p, method, rtol, ratio * rtol
                    ),
                    budget=0.3,
                )
                rows.append((f"solve_ivp {method}", f"rtol={rtol:g} atol={ratio:g}*rtol", rtol, sec, rel(value),
                             ratio * rtol))
    print(f"{'method':<18s} {'setting':<24s} {'s/period':>10s} {'rel. error':>11s}")
    for name, setting, _tol, sec, err, *_ in rows:
        print(f"{name:<18s} {setting:<24s} {sec:10.2e} {err:11.2e}")

    def cheapest(prefix: str, k: int = 1) -> list[tuple]:
        ok = [r for r in rows if r[0].startswith(prefix) and r[4] <= TARGET]
        return sorted(ok, key=lambda r: r[3])[:k]

    ours = cheapest("core.hybrid")[0]
    py = cheapest("pure-Python")[0]
    contenders = cheapest("solve_ivp", 3)
    # The machine is shared: time the chosen settings again in alternation, best of each; the
    # sweep's timings are noisy, so solve_ivp's three cheapest settings all get this chance.
    ours_fn = lambda: period_hybrid(z_star, p, ours[2])  # noqa: E731
    ivp_fns = [
        lambda r=r: period_solve_ivp(z_star, p, r[0].split()[1], r[2], r[5]) for r in contenders
    ]
    t_ours = math.inf
    t_ivp = [math.inf] * len(contenders)
    for _ in range(7):
        t_ours = min(t_ours, best_time(ours_fn, budget=0.15, repeats=1)[0])
        for i, fn in enumerate(ivp_fns):
            t_ivp[i] = min(t_ivp[i], best_time(fn, budget=0.15, repeats=1)[0])
    best = min(range(len(contenders)), key=lambda i: t_ivp[i])
    ours = (*ours[:3], t_ours, ours[4])
    ivp = (*contenders[best][:3], t_ivp[best], contenders[best][4], contenders[best][5])

    h = 1e-2
    fixed = None
    while h >= 1e-5:
        sec, value = best_time(lambda h=h: period_switch_model(z_star, p, h), budget=0.3, repeats=1)
        err = rel(value) if math.isfinite(value) else math.inf
        print(f"{'switch model RK4':<18s} {f'h={h:g}':<24s} {sec:10.2e} {err:11.2e}")
        if err <= 1e-5:
            fixed = (h, sec, err)
            break
        h /= 2.0
    speedup = ivp[3] / ours[3]
    print(f"at equal accuracy (<= {TARGET:g}): core.hybrid {ours[1]} {ours[3]:.2e} s vs {ivp[0]} {ivp[1]}"
          f" {ivp[3]:.2e} s: speedup x{speedup:.1f}")
    if fixed is not None:
        print(f"switch model needs h={fixed[0]:g} for 5 digits: {fixed[1]:.2e} s per period"
              f" (x{fixed[1] / ours[3]:.0f} slower than core.hybrid)")
    figures = {
        "V": p.V,
        "period_reference": reference,
        "period_solve_ivp_check": check,
        "target_rel_error": TARGET,
        "hybrid": {"rtol": ours[2], "seconds_per_period": ours[3], "rel_error": ours[4]},
        "solve_ivp": {"method": ivp[0].split()[1], "rtol": ivp[2], "atol": ivp[5],
                      "seconds_per_period": ivp[3], "rel_error": ivp[4]},
        "switch_model": None if fixed is None else {
            "h": fixed[0], "seconds_per_period": fixed[1], "rel_error": fixed[2]},
        "speedup_vs_solve_ivp": speedup,
        "pure_python": {"rtol": py[2], "seconds_per_period": py[3], "rel_error": py[4]},
        "speedup_vs_pure_python": py[3] / ours[3],
        "speedup_vs_switch_model": None if fixed is None else fixed[1] / ours[3],
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
