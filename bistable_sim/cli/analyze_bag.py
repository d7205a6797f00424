"""
Analyse a recorded bag: what the mechanism did in each segment of constant commands.

Per segment: the attractor reached, its period and amplitude, stick fraction, stick-slip
positions and minimum contact force, set against the model's prediction.

Bags: rosbag2 folders (MCAP or sqlite3 storage, split into several files or not), bare
``.mcap``/``.db3`` files and ROS 1 ``.bag`` files; a folder of such bags stands for all of them.
Several bags are analysed in parallel (one process per core) into one summary table, or with
``--json`` one object ``{"bags": [...]}`` holding each bag's object (one bag alone prints its
object as before); a bag that cannot be analysed is reported and the others still are.

The run's parameters come from the node's parameter topic, else the bag's metadata; ``--param
NAME=VALUE`` (repeatable) gives or overrides single ones. Disagreements between metadata and
messages are printed as ``warning:`` lines on stderr (and in the JSON's ``warnings``).

Prints a summary table, or JSON with ``--json``; ``--report DIR`` also writes a Markdown report
with PNG figures (``DIR/<bag name>/`` for several bags). Exit codes: 0 done, 1 a bag cannot be
read or analysed (or stdout was closed), 2 bad options.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from bistable_sim.analysis import AnalysisError
from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.analysis.report import summary_text, write_report
from bistable_sim.analysis.session import analyze_bag, many_summary_text, parse_param_overrides
from bistable_sim.analysis.steady import ConvergenceOptions
from bistable_sim.bag import BagError
from bistable_sim.bag.reader import is_bag, open_bag
from bistable_sim.cli.common import CliParser, UsageError, finite_float, integer, report_error

EXIT_BAD_INPUT = 1
EXIT_OUTPUT_CLOSED = 1
PROGRESS_MIN_MESSAGES = 100_000


def build_parser() -> CliParser:
    """Return the ``analyze_bag`` argument parser."""
    parser = CliParser(prog="analyze_bag", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", nargs="+",
                        help="bag folder (with metadata.yaml), .mcap, .db3 or ROS 1 .bag file, or a folder of bags")
    parser.add_argument("--namespace", metavar="NS",
                        help="the node's namespace, where a bag holds several nodes (e.g. /robot1)")
    parser.add_argument("--param", action="append", metavar="NAME=VALUE", default=[],
                        help="give or override one run parameter (zeta, alpha, n or normal_load, V or belt_speed, "
                             "mu_s, mu_k, d, omega, h); repeatable")
    parser.add_argument("--json", action="store_true", help="print the results as one JSON object")
    parser.add_argument("--report", metavar="DIR", help="write report.md and PNG figures into DIR")
    parser.add_argument("--no-model", action="store_true", help="skip the comparison with the model")
    parser.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                        help=f"progress bar on stderr (auto: on a terminal, for bags of {PROGRESS_MIN_MESSAGES} "
                             "messages or more)")
    defaults = ConvergenceOptions()
    group = parser.add_argument_group("convergence tests")
    group.add_argument("--period-rtol", type=finite_float, default=defaults.period_rtol, metavar="X",
                       help=f"stick-slip: relative spread of the last periods (default {defaults.period_rtol:g})")
    group.add_argument("--section-rtol", type=finite_float, default=defaults.section_rtol, metavar="X",
                       help=f"slip cycle: relative spread on the Poincare section (default {defaults.section_rtol:g})")
    group.add_argument("--amplitude-tol", type=finite_float, default=defaults.amplitude_tol, metavar="X",
                       help=f"equilibrium: half-cycle amplitude in z (default {defaults.amplitude_tol:g})")
    group.add_argument("--cycles", type=integer, default=defaults.n_cycles, metavar="N",
                       help=f"number of last periods compared (default {defaults.n_cycles})")
    return parser


def _error(message: str) -> int:
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_BAD_INPUT


def expand_bags(paths: Sequence[str]) -> list[Path]:
    """Return the bags named: each path that is a bag, and the bags inside each folder that is not one."""
    bags: list[Path] = []
    for text in paths:
        path = Path(text)
        inside = sorted(p for p in path.iterdir() if is_bag(p)) if path.is_dir() and not is_bag(path) else []
        bags.extend(inside or [path])
    return bags


def _analyse(path: Path, options: ConvergenceOptions, with_model: bool, namespace: str | None,
             overrides: dict[str, float], report_dir: Path | None, bar: Any = None) -> dict[str, Any]:
    """Analyse one bag; return ``{"json", "text", "report", "warnings"}`` or ``{"bag", "error"}`` (never raises for the bag)."""
    try:
        analysis = analyze_bag(path, options=options, with_model=with_model, progress=bar, namespace=namespace,
                               overrides=overrides)
    except (BagError, AnalysisError) as err:
        return {"bag": str(path), "error": " ".join(str(err).split())}
    report = None
    if report_dir is not None:
        try:
            report = str(write_report(analysis, report_dir))
        except BagError as err:
            return {"bag": str(path), "error": " ".join(str(err).split())}
        except OSError as err:
            return {"bag": str(path), "error": f"cannot write the report into {report_dir}: {err}"}
    return {"json": analysis.as_dict(), "text": summary_text(analysis), "report": report,
            "warnings": list(analysis.warnings)}


def _report_dirs(bags: list[Path], report: str | None) -> list[Path | None]:
    if report is None:
        return [None] * len(bags)
    if len(bags) == 1:
        return [Path(report)]
    names: list[Path | None] = []
    seen: dict[str, int] = {}
    for bag in bags:
        name = bag.stem if bag.is_file() else bag.name
        seen[name] = seen.get(name, 0) + 1
        names.append(Path(report) / (name if seen[name] == 1 else f"{name}_{seen[name]}"))
    return names


def _analyse_all(bags: list[Path], options: ConvergenceOptions, args: argparse.Namespace,
                 overrides: dict[str, float]) -> list[dict[str, Any]]:
    reports = _report_dirs(bags, args.report)
    common = (options, not args.no_model, args.namespace, overrides)
    workers = min(len(bags), os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_analyse, bag, *common, report) for bag, report in zip(bags, reports, strict=True)]
        return [f.result() for f in futures]


def _print(text: str) -> int:
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (``analyze_bag BAG | head``): stop quietly, as a filter does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OUTPUT_CLOSED
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``analyze_bag``; return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        options = ConvergenceOptions(period_rtol=args.period_rtol, section_rtol=args.section_rtol,
                                     amplitude_tol=args.amplitude_tol, n_cycles=args.cycles)
        if args.report is not None and not args.report.strip():
            raise UsageError("--report needs a folder name, got an empty string")
        overrides = parse_param_overrides(args.param)
    except (UsageError, ValueError) as err:
        return report_error(str(err))
    try:
        bags = expand_bags(args.bag)
    except OSError as err:
        return _error(f"cannot list {err.filename}: {err.strerror}")
    if len(bags) == 1:
        try:
            show = args.progress == "always" or (
                args.progress == "auto" and sys.stderr.isatty()
                and open_bag(bags[0]).message_count >= PROGRESS_MIN_MESSAGES)
        except BagError as err:
            return _error(str(err))
        bar = ProgressBar(sys.stderr, enabled=show)
        result = _analyse(bags[0], options, not args.no_model, args.namespace, overrides,
                          _report_dirs(bags, args.report)[0], bar)
        if "error" in result:
            return _error(result["error"])
        for warning in result["warnings"]:
            print(f"warning: {warning}", file=sys.stderr)
        if args.json:
            return _print(json.dumps(result["json"], indent=2, allow_nan=False))
        text = result["text"] + (f"\nreport: {result['report']}" if result["report"] else "")
        return _print(text)
    results = _analyse_all(bags, options, args, overrides)
    failed = 0
    for result in results:
        if "error" in result:
            failed += 1
            print(f"error: {result['bag']}: {result['error']}", file=sys.stderr)
        for warning in result.get("warnings", []):
            print(f"warning: {result['json']['bag']}: {warning}", file=sys.stderr)
    if args.json:
        listed = [r["json"] if "error" not in r else {"bag": r["bag"], "error": r["error"]} for r in results]
        code = _print(json.dumps({"n_bags": len(results), "n_failed": failed, "bags": listed}, indent=2,
                                 allow_nan=False))
    else:
        reports = [f"report: {r['report']}" for r in results if r.get("report")]
        code = _print("\n".join([many_summary_text(results), *reports]))
    return code or (EXIT_BAD_INPUT if failed else 0)


if __name__ == "__main__":
    sys.exit(main())
