"""
Analyse a recorded bag: what the mechanism did in each segment of constant commands.

Per segment: the attractor reached, its period and amplitude, stick fraction, stick-slip
positions and minimum contact force, set against the model's prediction.

Prints a summary table, or JSON with ``--json``; ``--report DIR`` also writes a Markdown report
with PNG figures. Exit codes: 0 done, 1 the bag cannot be read or analysed (or stdout was closed),
2 bad options.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

from bistable_sim.analysis import AnalysisError
from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.analysis.report import summary_text, write_report
from bistable_sim.analysis.session import analyze_bag
from bistable_sim.analysis.steady import ConvergenceOptions
from bistable_sim.bag import BagError
from bistable_sim.bag.reader import open_bag
from bistable_sim.cli.common import CliParser, UsageError, finite_float, integer, report_error

EXIT_BAD_INPUT = 1
EXIT_OUTPUT_CLOSED = 1
PROGRESS_MIN_MESSAGES = 100_000


def build_parser() -> CliParser:
    """Return the ``analyze_bag`` argument parser."""
    parser = CliParser(prog="analyze_bag", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", help="bag folder (with metadata.yaml) or .mcap file")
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


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``analyze_bag``; return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        options = ConvergenceOptions(period_rtol=args.period_rtol, section_rtol=args.section_rtol,
                                     amplitude_tol=args.amplitude_tol, n_cycles=args.cycles)
        if args.report is not None and not args.report.strip():
            raise UsageError("--report needs a folder name, got an empty string")
    except (UsageError, ValueError) as err:
        return report_error(str(err))
    try:
        show = args.progress == "always" or (
            args.progress == "auto" and sys.stderr.isatty()
            and open_bag(args.bag).message_count >= PROGRESS_MIN_MESSAGES)
        bar = ProgressBar(sys.stderr, enabled=show)
        analysis = analyze_bag(args.bag, options=options, with_model=not args.no_model, progress=bar)
        report = write_report(analysis, args.report) if args.report else None
    except (BagError, AnalysisError) as err:
        return _error(str(err))
    except OSError as err:
        return _error(f"cannot write the report into {args.report}: {err}")
    try:
        if args.json:
            print(json.dumps(analysis.as_dict(), indent=2, allow_nan=False))
        else:
            print(summary_text(analysis))
            if report is not None:
                print(f"report: {report}")
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (``analyze_bag BAG | head``): stop quietly, as a filter does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OUTPUT_CLOSED
    return 0


if __name__ == "__main__":
    sys.exit(main())
