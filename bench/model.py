"""
Time each ``bistable_model`` subcommand of the local analysis (issue: well under a second each).

Runs every subcommand in this process (no interpreter start-up) at the paper's parameters and at
the edges of the allowed ranges, best of five, and prints a table; the last line is a JSON object
with the figures in milliseconds.
"""

from __future__ import annotations

import contextlib
import io
import json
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


def main() -> None:
    figures: dict[str, float] = {}
    print(f"{'subcommand':<22} {'case':<6} {'best of 5 [ms]':>14}")
    for command in COMMANDS:
        for case, extra in CASES.items():
            seconds = time_command([*command, *extra])
            key = f"{' '.join(command)} [{case}]"
            figures[key] = round(seconds * 1e3, 2)
            print(f"{' '.join(command):<22} {case:<6} {seconds * 1e3:14.2f}")
    print(json.dumps({"max_ms": max(figures.values()), "ms": figures}))


if __name__ == "__main__":
    main()
