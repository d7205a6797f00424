"""
Time each ``bistable_model`` subcommand of the local analysis (issue: well under a second each).

Runs every subcommand in this process (no interpreter start-up) at the paper's parameters and at
the edges of the allowed ranges, best of five, and prints a table. Then the first-call time of
``bistable_model equilibria`` and ``bistable_model orbit`` as separate processes (interpreter
start-up, imports and, for ``orbit``, the compiled kernel): cold (an empty numba cache: the
kernel is compiled) and warm (the cache that run left: the kernel is loaded), best of three for
warm. The last line is a JSON object with the figures in milliseconds (``first_call_s`` in
seconds).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time

from bistable_sim.cli import model

CASES = {
    "paper": [],
    "V0.5": ["--V", "0.5"],
    "n3": ["--n", "3"],
    "wide": ["--alpha", "100", "--n", "1000", "--mu-s", "10", "--mu-k", "5", "--V", "50", "--zeta", "10"],
}
COMMANDS = (["equilibria"], ["hopf"], ["fold", "--param", "n"], ["fold", "--param", "alpha"], ["fnet"])
REPEATS = 5


def time_command(argv: list[str]) -> float:
    """Return the best wall time in seconds of ``bistable_model ARGV --json`` over ``REPEATS`` runs."""
    best = float("inf")
    for _ in range(REPEATS):
        with contextlib.redirect_stdout(io.StringIO()):
            start = time.perf_counter()
            code = model.main([*argv, "--json"])
            best = min(best, time.perf_counter() - start)
        if code != 0:
            raise SystemExit(f"bistable_model {' '.join(argv)} failed with exit code {code}")
    return best


FIRST_CALLS = {"equilibria": ["equilibria", "--json"], "orbit": ["orbit", "--V", "0.1", "--json"]}


def first_call(argv: list[str], cache_dir: str) -> float:
    """Return the wall time in seconds of ``bistable_model ARGV`` in a fresh interpreter."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "bistable_sim.cli.model", *argv],
        env=env, check=True, capture_output=True, timeout=600,
    )
    return time.perf_counter() - start


def first_calls() -> dict[str, dict[str, float]]:
    """Return cold and warm first-call seconds of each ``FIRST_CALLS`` command."""
    out: dict[str, dict[str, float]] = {}
    for name, argv in FIRST_CALLS.items():
        with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
            cold = first_call(argv, cache)
            warm = min(first_call(argv, cache) for _ in range(3))
        out[name] = {"cold": round(cold, 3), "warm": round(warm, 3)}
        print(f"first call of bistable_model {' '.join(argv)}: cold {cold:.3f} s, warm {warm:.3f} s")
    return out


def main() -> None:
    figures: dict[str, float] = {}
    print(f"{'subcommand':<22} {'case':<6} {'best of 5 [ms]':>14}")
    for command in COMMANDS:
        for case, extra in CASES.items():
            seconds = time_command([*command, *extra])
            key = f"{' '.join(command)} [{case}]"
            figures[key] = round(seconds * 1e3, 2)
            print(f"{' '.join(command):<22} {case:<6} {seconds * 1e3:14.2f}")
    calls = first_calls()
    print(json.dumps({"max_ms": max(figures.values()), "ms": figures, "first_call_s": calls,
                      "load_average": list(os.getloadavg())}))


if __name__ == "__main__":
    main()
