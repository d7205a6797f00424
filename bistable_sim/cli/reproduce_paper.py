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
import math
import multiprocessing
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim.analysis import paper, paper_global, paper_plots, paper_summary
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.paths import write_text_atomic
from bistable_sim.cli.common import CliParser, integer, number_text, parse_or_exit_code, report_error

BASIN_V = 0.5
EXIT_CANNOT_WRITE = 1


@dataclass(frozen=True)
class Settings:
    """Resolution of the run: grid sizes, trajectory length, basin grid, Fig. 10 points."""

    fig2_num: int
    fig3_num: int
    fig9_num: int
    tau_end: float
    branch_num: int
    basin_shape: tuple[int, int]


FULL = Settings(fig2_num=201, fig3_num=241, fig9_num=801, tau_end=200.0, branch_num=20, basin_shape=(180, 120))
QUICK = Settings(fig2_num=41, fig3_num=61, fig9_num=161, tau_end=40.0, branch_num=4, basin_shape=(24, 12))
BASIN_Z = (-4.5, 5.5)
BASIN_Z_DOT = (-1.6, 0.5)


class Progress:
    """
    A one-line progress display on a stream: ``[done/total] last finished step, elapsed time``.

    Drawn only when the stream is a terminal (or ``enabled=True``): redraws into a log file or
    a pipe are noise.
    """

    def __init__(self, total: int, stream: Any = None, *, enabled: bool | None = None) -> None:
        self.total = total
        self.done = 0
        self.start = time.monotonic()
        self.stream = sys.stderr if stream is None else stream
        self.enabled = _is_terminal(self.stream) if enabled is None else enabled

    def advance(self, label: str) -> None:
        """Count one finished step and redraw the line."""
        self.done += 1
        if not self.enabled:
            return
        width = 24
        filled = round(width * self.done / self.total)
        line = (f"\rreproduce_paper [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} "
                f"{time.monotonic() - self.start:6.1f} s  {label:<38}")
        self.stream.write(line)
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled and self.done:
            self.stream.write("\n")
            self.stream.flush()


def _is_terminal(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def _plain(value: Any) -> Any:
    """Return ``value`` with numpy types as Python ones and non-finite floats as ``None`` (JSON)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


# Jobs run in worker processes: top-level functions of plain arguments.

def _portrait_job(key: str, tau_end: float) -> tuple[str, dict[str, Any]]:
    case = next(c for c in paper.CASES if c.key == key)
    return key, paper_global.phase_portrait(case, case.params(), tau_end=tau_end)


def _branch_job(around: str, num: int) -> tuple[str, dict[str, Any]]:
    return around, paper_global.cycle_amplitudes(paper.PAPER_PARAMS, around, num=num)


def _basin_job(row0: int, z: list[float], z_dot: list[float]) -> tuple[int, np.ndarray, list[str]]:
    codes, labels = paper_global.basin_codes(paper.PAPER_PARAMS.replace(V=BASIN_V), np.asarray(z), np.asarray(z_dot))
    return row0, codes, labels


def _merge_basins(parts: list[tuple[int, np.ndarray, list[str]]], shape: tuple[int, int]) -> tuple[np.ndarray, list[str]]:
    labels: list[str] = []
    for _, _, part_labels in parts:
        labels += [lab for lab in part_labels if lab not in labels]
    codes = np.zeros((shape[1], shape[0]), dtype=int)
    for row0, part, part_labels in parts:
        remap = np.array([labels.index(lab) for lab in part_labels])
        codes[row0:row0 + part.shape[0]] = remap[part]
    return codes, labels


def reproduce(out: Path, settings: Settings, *, jobs: int, progress: Progress | None = None) -> dict[str, Any]:
    """
    Compute every figure and the summary, write them into ``out`` and return the summary dict.

    Heavy parts (portraits, Fig. 10 branches, basin rows) run on ``jobs`` processes.
    """
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    base = paper.PAPER_PARAMS
    nz, nv = settings.basin_shape
    basin_z = np.linspace(*BASIN_Z, nz)
    basin_v = np.linspace(*BASIN_Z_DOT, nv)
    rows_per_job = max(2, nv // 10)
    chunks = [(i, basin_v[i:i + rows_per_job]) for i in range(0, nv, rows_per_job)]
    total = 4 + len(paper.CASES) + 3 + len(chunks) + 2
    progress = progress or Progress(total)
    progress.total = total
    figures: list[str] = []

    executor: ProcessPoolExecutor | None = None
    pending: dict[str, list[Future[Any]]] = {}
    if jobs > 1:
        executor = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))
        pending["portraits"] = [executor.submit(_portrait_job, c.key, settings.tau_end) for c in paper.CASES]
        pending["branches"] = [executor.submit(_branch_job, name, settings.branch_num) for name in ("left", "right")]
        pending["basins"] = [executor.submit(_basin_job, i, basin_z.tolist(), v.tolist()) for i, v in chunks]

    def collect(name: str, job: Callable[..., Any], args: list[tuple[Any, ...]], label: Callable[[Any], str]) -> list[Any]:
        results = []
        if executor is not None:
            for fut in pending[name]:
                res = fut.result()
                results.append(res)
                progress.advance(label(res))
        else:
            for a in args:
                res = job(*a)
                results.append(res)
                progress.advance(label(res))
        return results

    try:
        local = paper.local_summary(base)
        progress.advance("local analysis")
        fig2 = paper.fig2_data(base, num=settings.fig2_num)
        figures.append(paper_plots.plot_fig2(fig2, base.as_dict(), out / "fig2_equilibria.png").name)
        progress.advance("Fig. 2")
        V, parts = paper.fig3_data(base, num=settings.fig3_num)
        figures.append(paper_plots.plot_fig3(V, parts, local["hopf"], out / "fig3_eigenvalues.png").name)
        progress.advance("Fig. 3")
        fig9 = paper.fig9_data(base, num=settings.fig9_num)
        eq_z = [row["z"] for row in paper.equilibria_table(base.replace(V=paper.FIG9_V))]
        figures.append(paper_plots.plot_fig9(fig9, eq_z, out / "fig9_net_force.png").name)
        progress.advance("Fig. 9")

        portraits = dict(collect("portraits", _portrait_job, [(c.key, settings.tau_end) for c in paper.CASES],
                                 lambda r: f"portrait {r[0]}"))
        orbits, cycles, trajectories = {}, {}, {}
        for case in paper.CASES:
            data = portraits[case.key]
            figures.append(paper_plots.plot_portrait(data, out / f"{case.key}_portrait.png").name)
            orbits[case.key] = data["orbit_summary"]
            cycles[case.key] = data["cycle_summary"]
            trajectories[case.key] = paper_global.trajectory_stats(data)

        branches = dict(collect("branches", _branch_job, [(n, settings.branch_num) for n in ("left", "right")],
                                lambda r: f"Fig. 10 {r[0]} branch"))
        figures.append(paper_plots.plot_fig10(branches, out / "fig10_cycle_amplitude.png").name)
        progress.advance("Fig. 10")

        parts_b = collect("basins", _basin_job, [(i, basin_z.tolist(), v.tolist()) for i, v in chunks],
                          lambda r: f"basin rows {r[0] + 1}-{r[0] + r[1].shape[0]} of {nv}")
        codes, labels = _merge_basins(parts_b, settings.basin_shape)
        basin_params = base.replace(V=BASIN_V)
        cycle_polys = [c for c in portraits["fig7"]["cycles"]]
        basin_plot = {"z": basin_z, "z_dot": basin_v, "codes": codes, "labels": labels,
                      "equilibria": paper.equilibria_table(basin_params), "params": basin_params.as_dict(),
                      "cycles": cycle_polys}
        figures.append(paper_plots.plot_basins(basin_plot, out / "basins_V0.5.png").name)
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)

    results: dict[str, Any] = {
        "generated_by": {"command": "reproduce_paper", "quick": settings is QUICK},
        "params": {k: v for k, v in base.as_dict().items()},
        "local": local,
        "orbits": orbits,
        "cycles": cycles,
        "trajectories": trajectories,
        "cycle_branches": branches,
        "basins": {"V": BASIN_V, "grid": [nz, nv], "z_range": list(BASIN_Z), "z_dot_range": list(BASIN_Z_DOT),
                   "labels": labels, "shares": paper_global.basin_shares(codes, labels)},
    }
    results = _plain(results)
    rows = paper_summary.compare(results)
    results["comparisons"] = rows
    results["discrepancies"] = [row["topic"] for row in rows if not row["agrees"]]
    results["figures"] = figures
    results["wall_time_s"] = time.monotonic() - t_start
    write_text_atomic(out / "summary.json", json.dumps(results, indent=1, allow_nan=False) + "\n")
    progress.advance("summary.json")
    write_text_atomic(out / "summary.md", paper_summary.summary_markdown(results, rows))
    write_text_atomic(out / "gallery.md", paper_summary.gallery_markdown(results, rows))
    progress.advance("summary.md, gallery.md")
    return results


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
    progress = Progress(1)
    try:
        results = reproduce(out, settings, jobs=args.jobs, progress=progress)
    except OSError as err:
        progress.close()
        return _cannot_write(out, err)
    except BagError as err:
        progress.close()
        print(f"error: {' '.join(str(err).split())}", file=sys.stderr)
        return EXIT_CANNOT_WRITE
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
