"""
Run a scenario headless (no ROS, no DDS) as fast as the CPU allows and record it as the node would.

``run_scenario config/scenarios/paper_regimes.yaml --out bags/paper`` writes the rosbag2/MCAP
bag folder ``bags/paper`` (same topics, payloads and parameters as ``sim_node -p
scenario:=FILE`` records) and prints one summary line; ``analyze_bag bags/paper`` analyses it.
A progress line is drawn on stderr when it is a terminal. Exit codes: 0 done, 1 the scenario
is not valid or the bag cannot be written (one line ``error: ...``), 2 bad options.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.bag import BagError
from bistable_sim.cli.common import CliParser, parse_or_exit_code
from bistable_sim.core import hybrid
from bistable_sim.sim import blocks
from bistable_sim.sim.headless import run_to_bag
from bistable_sim.sim.parameters import PARAM_SPECS, check_parameter
from bistable_sim.sim.scenario import ScenarioError, load_scenario
from bistable_sim.sim.timeline import NS_PER_S

EXIT_BAD_INPUT = 1


def build_parser() -> CliParser:
    """Return the ``run_scenario`` argument parser."""
    parser = CliParser(prog="run_scenario", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", help="scenario YAML file (see config/scenarios/)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="bag folder to write (must not exist, or be empty)")
    parser.add_argument("--sample-rate", type=float, default=None, metavar="HZ",
                        help="state samples per simulated second, overriding the scenario's "
                             f"(in {PARAM_SPECS['sample_rate'].interval()})")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    return parser


def _error(message: str) -> int:
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_BAD_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """Run one scenario into a bag; return the exit code."""
    args = parse_or_exit_code(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        scenario = load_scenario(args.scenario)
        overrides = {}
        if args.sample_rate is not None:
            overrides["sample_rate"] = check_parameter("sample_rate", args.sample_rate)
    except (ScenarioError, ValueError) as err:
        return _error(err)
    sim = scenario.simulation(**overrides)
    bar = ProgressBar(enabled=sys.stderr.isatty())
    bar.stage(f"run_scenario {scenario.name}")
    # The compiled kernel is loaded from numba's disk cache (or compiled) first, as the node does
    # before its first tick: wall_s and real_time_factor are the run's, warm_up_s the loading.
    warm = time.perf_counter()
    hybrid.warm_up()
    blocks.warm_up()
    start = time.perf_counter()
    try:
        status = run_to_bag(sim, args.out, progress=bar,
                            extra_custom_data={"bistable_sim.scenario": Path(args.scenario).name})
    except (BagError, OSError) as err:
        bar.close()
        return _error(f"cannot write the bag {args.out!r}: {err}")
    wall = time.perf_counter() - start
    bar.close()
    simulated = sim.t_ns / NS_PER_S
    topics = status.get("topics", {})
    summary = {
        "scenario": scenario.name, "bag": str(args.out), "simulated_s": simulated,
        "wall_s": wall, "real_time_factor": simulated / wall if wall > 0 else None, "warm_up_s": start - warm,
        "messages": status.get("messages_written", 0), "topics": topics,
        "status": sim.status, "message": sim.message,
    }
    if status.get("errors"):
        return _error(f"recording to {args.out!r} failed: {status.get('last_error', '')}")
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"run_scenario: {scenario.name}: {simulated:g} s simulated in {wall:.2f} s wall "
              f"({summary['real_time_factor']:.0f}x real time), {summary['messages']} messages -> {summary['bag']}")
    if sim.halted:
        return _error(f"the simulation stopped at t = {simulated:.9f} s: {sim.message}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
