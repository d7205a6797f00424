"""
Reproduce the paper's figures and numbers with this package and put them side by side.

Writes into ``--out`` (default ``paper_out/``) the counterparts of Figs. 2, 3, 5-8, 9 and 10, a
basin map at V = 0.5, ``summary.json`` (every number computed), ``summary.md`` (the paper's
statements next to ours, and the discrepancies) and ``gallery.md`` (the figures with the key
findings, for the README). A progress line goes to stderr; ``--quick``
uses coarse grids and short runs (for tests); ``--json`` prints summary.json on stdout.
Exit codes: 0 done, 1 the output folder cannot be written, 2 bad options.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.bag.errors import BagError
from bistable_sim.cli.common import CliParser, integer, number_text, parse_or_exit_code, report_error
from bistable_sim.paper.pipeline import FULL, QUICK, reproduce

EXIT_CANNOT_WRITE = 1



def build_parser() -> CliParser:
    """Return the ``reproduce_paper`` argument parser."""
    parser = CliParser(prog="reproduce_paper", description=__doc__)
    parser.add_argument("--out", default="paper_out", help="output folder (paper_out)")
    parser.add_argument("--quick", action="store_true", help="coarse grids and short runs (for tests)")
    parser.add_argument("--jobs", type=integer, default=2, help="worker processes for the heavy parts (2)")
    parser.add_argument("--json", action="store_true", help="print summary.json on stdout")
    return parser


def _cannot_write(out: Path, err: OSError) -> int:
    """Report an output folder that cannot be written (``error: ...`` on stderr); return 1."""
    print(f"error: cannot write into the output folder {str(out)!r}: {err.strerror or err}", file=sys.stderr)
    return EXIT_CANNOT_WRITE


def main(argv: Sequence[str] | None = None) -> int:
    """
    Run ``reproduce_paper``; return the exit code.

    0 done; 1 the output folder cannot be written; 2 bad options (``error: ...`` on stderr).
    """
    args = parse_or_exit_code(build_parser(), argv)
    if isinstance(args, int):
        return args
    if not 1 <= args.jobs <= 64:
        return report_error(f"--jobs must be in [1, 64], got {number_text(args.jobs)}")
    if not args.out.strip():
        return report_error("--out needs a folder name, got an empty string")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        return _cannot_write(out, err)
    settings = QUICK if args.quick else FULL
    progress = ProgressBar(enabled=sys.stderr.isatty())
    try:
        results = reproduce(out, settings, jobs=args.jobs, progress=progress)
    except OSError as err:
        progress.close()
        return _cannot_write(out, err)
    except BagError as err:
        progress.close()
        return report_error(str(err), code=EXIT_CANNOT_WRITE)
    progress.close()
    if args.json:
        print(json.dumps(results, indent=1, allow_nan=False))
    else:
        bad = results["discrepancies"]
        print(f"wrote {len(results['figures'])} figures, summary.md, summary.json and gallery.md to {out}/ "
              f"in {results['wall_time_s']:.1f} s; {len(bad)} discrepancies with the paper's text: {', '.join(bad)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
