"""
bistable_atlas: regime maps of the model over a parameter grid, computed on Dask, stored as Zarr.

  bistable_atlas run --grid V=0.05:2.0:256 n=0.2:4.0:256 [--fixed zeta=0.05] --out atlas.zarr
  bistable_atlas plot atlas.zarr --out DIR [--at alpha=3]
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from bistable_sim.analysis.progress import RateLine
from bistable_sim.atlas.errors import AtlasError
from bistable_sim.atlas.grid import GRID_PARAMS, parse_grid
from bistable_sim.cli.common import CliParser, parse_or_exit_code, report_error

EXIT_FAILURE = 1
EXIT_INTERRUPTED = 130


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid integer: {text!r}") from None
    if not 1 <= value <= 100_000:
        raise argparse.ArgumentTypeError(f"must be in [1, 100000], got {value}")
    return value


def build_parser() -> CliParser:
    """Return the parser of ``bistable_atlas`` (subcommands ``run`` and ``plot``)."""
    parser = CliParser(prog="bistable_atlas", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=CliParser)
    run = sub.add_parser("run", help="compute an atlas into a Zarr store")
    run.add_argument(
        "--grid", nargs="+", action="extend", default=[], metavar="NAME=LO:HI:COUNT",
        help=f"a grid axis (repeatable): NAME=LO:HI:COUNT or NAME=V1,V2,...; NAME in {', '.join(GRID_PARAMS)}",
    )
    run.add_argument("--fixed", nargs="+", action="extend", default=[], metavar="NAME=VALUE",
                     help="a parameter held fixed (others take the paper's defaults)")
    run.add_argument("--out", required=True, help="the Zarr store to create (never overwritten)")
    run.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                     help="an existing Dask scheduler (default: a LocalCluster, one worker process per core)")
    run.add_argument("--workers", type=_positive_int, default=None,
                     help="worker processes of the LocalCluster (default: one per core)")
    run.add_argument("--serial", action="store_true", help="compute in this process, without Dask")
    run.add_argument("--resume", action="store_true",
                     help="finish an interrupted atlas: skip its finished chunks (the grid is read from the store)")
    run.add_argument("--chunk", nargs="+", type=_positive_int, default=None, metavar="N",
                     help="grid points per block and axis (one for all axes, or one per axis)")
    run.add_argument("--equilibria-only", action="store_true",
                     help="equilibria, Hopf status and slip cycles only; no attractors (fast)")
    run.add_argument("--stop-after", type=_positive_int, default=None, metavar="K",
                     help="write at most K blocks, then stop (finish later with --resume)")
    run.add_argument("--json", action="store_true", help="print the run summary as JSON")
    plot = sub.add_parser("plot", help="draw the maps of an atlas")
    plot.add_argument("atlas", help="the Zarr store of bistable_atlas run")
    plot.add_argument("--out", required=True, help="folder for the PNG files (created if missing)")
    plot.add_argument("--at", nargs="+", action="extend", default=[], metavar="NAME=VALUE",
                      help="slice a higher-dimensional atlas at these grid values (nearest grid point)")
    plot.add_argument("--start", default="right", help="which start's period and stick fraction to map (right)")
    return parser


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from bistable_sim.atlas import engine, store

    if args.serial and (args.scheduler or args.workers):
        return report_error("--serial excludes --scheduler and --workers")
    if args.scheduler and args.workers:
        return report_error("--workers sizes the LocalCluster; it cannot be used with --scheduler")
    out = Path(args.out)
    try:
        if args.resume and not args.grid and not args.fixed and args.chunk is None:
            store.check_out_path(out, resume=True)
            spec, stored_attractors = store.spec_of(out)
            attractors = stored_attractors
        else:
            spec = parse_grid(args.grid, args.fixed, args.chunk)
            attractors = not args.equilibria_only
    except AtlasError as err:
        return report_error(str(err))
    line = RateLine("atlas", "points", enabled=sys.stderr.isatty())
    # A batch system's SIGTERM stops the run like Ctrl-C: finished chunks stay, --resume finishes.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        summary = engine.run_atlas(
            spec, out, scheduler=args.scheduler, workers=args.workers, serial=args.serial,
            resume=args.resume, attractors=attractors, progress=line, stop_after=args.stop_after,
            command=["bistable_atlas", *argv],
        )
    except AtlasError as err:
        line.close()
        report_error(str(err))
        return EXIT_FAILURE
    except KeyboardInterrupt:
        line.close()
        done = int(store.StoreWriter(out, spec).done().sum()) if out.exists() else 0
        total = len(list(spec.blocks()))
        print(f"interrupted: {done} of {total} chunks written to {out}; finish with --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
    line.close()
    if args.json:
        print(json.dumps({"out": str(out), **summary.as_dict()}, indent=2))
    else:
        state = "complete" if summary.complete else "incomplete (finish with --resume)"
        print(
            f"{summary.points_computed} points in {summary.seconds:.1f} s ({summary.points_per_second:.3g} points/s, "
            f"{summary.workers} worker(s)); {summary.blocks_skipped} chunks already done; atlas {state}: {out}"
        )
    return 0


def _plot(args: argparse.Namespace) -> int:
    from bistable_sim.atlas import plot

    try:
        written = plot.plot_atlas(Path(args.atlas), Path(args.out), at=args.at, start=args.start)
    except AtlasError as err:
        report_error(str(err))
        return EXIT_FAILURE if "not an atlas" in str(err) or "does not exist" in str(err) else 2
    for path in written:
        print(path)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``bistable_atlas``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_or_exit_code(build_parser(), argv)
    if isinstance(args, int):
        return args
    if args.command == "run":
        return _run(args, argv)
    return _plot(args)


if __name__ == "__main__":
    sys.exit(main())
