"""
Rebuild a readable bag from a recording cut off by SIGKILL, a crash or a full disk.

Every complete chunk of the source's MCAP files is copied into a new bag folder (default
``<source>_recovered`` beside the source) with an index, a footer and a ``metadata.yaml``;
the source is left untouched. Prints the messages recovered per topic, or JSON with --json.
Exit codes: 0 recovered, 1 bad input (missing, not a bag, destination taken), 2 bad options.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recover import RecoverResult, recover_bag
from bistable_sim.cli.common import CliParser, UsageError, report_error

EXIT_BAD_INPUT = 1


def _parser() -> CliParser:
    parser = CliParser(prog="recover_bag", description=__doc__.split("\n\n")[0].strip())
    parser.add_argument("source", help="bag folder (with or without metadata.yaml) or a bare .mcap file")
    parser.add_argument(
        "-o", "--output", default=None, help="folder for the recovered bag (default: <source>_recovered)"
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    return parser


def _text(result: RecoverResult) -> str:
    lines = [f"recovered {result.messages} messages into {result.dst}"]
    width = max((len(t) for t in result.topics), default=0)
    lines += [f"  {topic:<{width}}  {count:>10d}" for topic, count in sorted(result.topics.items())]
    for f in result.files:
        if f.complete:
            lines.append(f"{f.source}: complete, {f.chunks} chunks")
        else:
            lost = f.source_bytes - f.stopped_at
            lines.append(
                f"{f.source}: cut off at byte {f.stopped_at} of {f.source_bytes} "
                f"({lost} bytes after the last complete chunk dropped; {f.stop_reason})"
            )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``recover_bag``; return the exit code."""
    try:
        args = _parser().parse_args(argv)
    except UsageError as err:
        return report_error(str(err))
    bar = ProgressBar(enabled=sys.stderr.isatty())
    bar.stage("recovering")
    try:
        result = recover_bag(args.source, args.output, progress=bar)
    except BagError as err:
        bar.close()
        return report_error(str(err), code=EXIT_BAD_INPUT)
    bar.close()
    if args.json:
        print(json.dumps(result.as_dict(), indent=2))
    else:
        print(_text(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
