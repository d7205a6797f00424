"""
Time the stick exit windows per parameter set: the pure-Python oracle against the compiled path.

Parameter sets spread like an atlas block (alpha = 3, zeta = 0.01, V in [0, 2] x n in [0, 3],
plus a random spread over the valid ranges), warm (compiled code loaded first). Per set, in
microseconds of CPU time (best of ``REPEATS`` rounds): ``stick.exit_windows`` (the oracle, what
``hybrid._window_arrays`` called before), ``stick_windows.window_arrays`` (one set per call, what
``hybrid._window_arrays`` calls now, uncached), ``stick_windows.window_arrays_many`` (all sets in
one call) and the first call in this process (loading the compiled code from numba's cache).
The last line is a JSON object with the figures and the load average.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from bistable_sim.core import stick
from bistable_sim.core.params import Params

REPEATS = 3
ORACLE_SETS = 200


def parameter_sets(count: int, seed: int = 0) -> list[Params]:
    """Half an atlas-like V x n spread at alpha = 3, zeta = 0.01; half random over the valid ranges."""
    rng = np.random.default_rng(seed)
    half = count // 2
    out = [
        Params(alpha=3.0, zeta=0.01, V=float(V), n=float(n))
        for V, n in zip(rng.uniform(0.0, 2.0, half), rng.uniform(0.0, 3.0, half), strict=True)
    ]
    for _ in range(count - half):
        out.append(Params(
            zeta=float(10.0 ** rng.uniform(-4, 1)), alpha=float(10.0 ** rng.uniform(0.001, 2)),
            n=float(10.0 ** rng.uniform(-3, 3)), V=float(rng.uniform(0.0, 50.0)),
            mu_s=float(rng.uniform(0.0, 10.0)), mu_k=0.0,
        ))
    return out


def per_set_us(fn, items) -> float:
    """Return the best CPU time per item in microseconds of ``fn(item)`` over ``REPEATS`` rounds."""
    best = float("inf")
    for _ in range(REPEATS):
        start = time.process_time()
        for item in items:
            fn(item)
        best = min(best, time.process_time() - start)
    return best / len(items) * 1e6


def main() -> int:
    start = time.perf_counter()
    from bistable_sim.core import stick_windows

    stick_windows.window_arrays(Params())
    first_call_ms = (time.perf_counter() - start) * 1e3

    params = parameter_sets(4096)
    prms = np.array([[p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d] for p in params])
    oracle = per_set_us(stick.exit_windows, params[: ORACLE_SETS // 2] + params[-ORACLE_SETS // 2 :])
    single = per_set_us(stick_windows.window_arrays, params)
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.process_time()
        stick_windows.window_arrays_many(prms)
        best = min(best, time.process_time() - t0)
    many = best / len(params) * 1e6
    load = os.getloadavg()
    print(f"stick exit windows per parameter set (CPU, warm; load average {load[0]:.2f}):")
    print(f"  stick.exit_windows (pure-Python oracle)      {oracle:10.1f} us")
    print(f"  stick_windows.window_arrays (one set a call) {single:10.1f} us")
    print(f"  stick_windows.window_arrays_many ({len(params)} sets) {many:8.1f} us")
    print(f"  first call in this process (import + cache load) {first_call_ms:.0f} ms wall")
    print(json.dumps({
        "oracle_us": round(oracle, 1),
        "compiled_single_us": round(single, 2),
        "compiled_batch_us": round(many, 2),
        "speedup_single": round(oracle / single, 1),
        "first_call_ms": round(first_call_ms, 1),
        "sets": len(params),
        "load_average_1min": round(load[0], 2),
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
