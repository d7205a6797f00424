"""
The paper's reproduction as one run: every figure, ``summary.json``, ``summary.md`` and ``gallery.md``.

``reproduce(out, settings, jobs=...)`` computes the local analysis and Fig. 3 in this process and
the rest (Figs. 2 and 9, the phase portraits, each drawn where it is computed, the Fig. 10
branches and the basin map in rows) on a pool of ``jobs`` worker processes, merges the basin
rows, writes the remaining figures and the summaries into ``out`` and returns the summary dict. ``FULL`` and ``QUICK`` are the two resolutions
(``reproduce_paper`` and ``reproduce_paper --quick``). Jobs are top-level functions of plain
arguments so that spawned workers can run them.
"""

from __future__ import annotations

import json
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.bag.paths import write_text_atomic
from bistable_sim.jsonable import json_ready
from bistable_sim.paper import cases as paper_cases
from bistable_sim.paper import global_ as paper_global
from bistable_sim.paper import local as paper
from bistable_sim.paper import plots as paper_plots
from bistable_sim.paper import summary as paper_summary

BASIN_V = 0.5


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


# Jobs run in worker processes: top-level functions of plain arguments.

def _portrait_job(key: str, tau_end: float, out: str) -> tuple[str, dict[str, Any], str]:
    """Compute one case's phase portrait, draw its figure into ``out``; return the data and the figure's name."""
    case = next(c for c in paper_cases.CASES if c.key == key)
    data = paper_global.phase_portrait(case, case.params(), tau_end=tau_end)
    return key, data, paper_plots.plot_portrait(data, Path(out) / f"{key}_portrait.png").name


def _fig2_job(num: int, out: str) -> str:
    """Compute and draw Fig. 2 (equilibria versus V, n, alpha) into ``out``; return the figure's name."""
    base = paper_cases.PAPER_PARAMS
    fig2 = paper.fig2_data(base, num=num)
    return paper_plots.plot_fig2(fig2, base.as_dict(), Path(out) / "fig2_equilibria.png").name


def _fig9_job(num: int, out: str) -> str:
    """Compute and draw Fig. 9 (the stick-phase net forces) into ``out``; return the figure's name."""
    base = paper_cases.PAPER_PARAMS
    fig9 = paper.fig9_data(base, num=num)
    eq_z = [row["z"] for row in paper.equilibria_table(base.replace(V=paper_cases.FIG9_V))]
    return paper_plots.plot_fig9(fig9, eq_z, Path(out) / "fig9_net_force.png").name


def _branch_job(around: str, num: int) -> tuple[str, dict[str, Any]]:
    return around, paper_global.cycle_amplitudes(paper_cases.PAPER_PARAMS, around, num=num)


def _basin_job(row0: int, z: list[float], z_dot: list[float]) -> tuple[int, np.ndarray, list[str]]:
    codes, labels = paper_global.basin_codes(paper_cases.PAPER_PARAMS.replace(V=BASIN_V), np.asarray(z), np.asarray(z_dot))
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


def reproduce(out: Path, settings: Settings, *, jobs: int, progress: ProgressBar | None = None) -> dict[str, Any]:
    """
    Compute every figure and the summary, write them into ``out`` and return the summary dict.

    Heavy parts (portraits, Fig. 10 branches, basin rows) run on ``jobs`` processes.
    """
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    base = paper_cases.PAPER_PARAMS
    nz, nv = settings.basin_shape
    basin_z = np.linspace(*BASIN_Z, nz)
    basin_v = np.linspace(*BASIN_Z_DOT, nv)
    rows_per_job = max(2, nv // 10)
    chunks = [(i, basin_v[i:i + rows_per_job]) for i in range(0, nv, rows_per_job)]
    total = 4 + len(paper_cases.CASES) + 3 + len(chunks) + 2
    done = 0

    def advance(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress.stage(label)
            progress(done, total)

    figures: list[str] = []

    executor: ProcessPoolExecutor | None = None
    pending: dict[str, list[Future[Any]]] = {}
    portrait_args = [(c.key, settings.tau_end, str(out)) for c in paper_cases.CASES]
    if jobs > 1:
        executor = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))
        pending["fig2"] = [executor.submit(_fig2_job, settings.fig2_num, str(out))]
        pending["fig9"] = [executor.submit(_fig9_job, settings.fig9_num, str(out))]
        pending["portraits"] = [executor.submit(_portrait_job, *a) for a in portrait_args]
        pending["branches"] = [executor.submit(_branch_job, name, settings.branch_num) for name in ("left", "right")]
        pending["basins"] = [executor.submit(_basin_job, i, basin_z.tolist(), v.tolist()) for i, v in chunks]

    def collect(name: str, job: Callable[..., Any], args: list[tuple[Any, ...]], label: Callable[[Any], str]) -> list[Any]:
        results = []
        if executor is not None:
            for fut in pending[name]:
                res = fut.result()
                results.append(res)
                advance(label(res))
        else:
            for a in args:
                res = job(*a)
                results.append(res)
                advance(label(res))
        return results

    try:
        local = paper.local_summary(base)
        advance("local analysis")
        figures += collect("fig2", _fig2_job, [(settings.fig2_num, str(out))], lambda r: "Fig. 2")
        V, parts = paper.fig3_data(base, num=settings.fig3_num)
        figures.append(paper_plots.plot_fig3(V, parts, local["hopf"], out / "fig3_eigenvalues.png").name)
        advance("Fig. 3")
        figures += collect("fig9", _fig9_job, [(settings.fig9_num, str(out))], lambda r: "Fig. 9")

        drawn = collect("portraits", _portrait_job, portrait_args, lambda r: f"portrait {r[0]}")
        portraits = {key: data for key, data, _name in drawn}
        figures += [name for _key, _data, name in drawn]
        orbits, cycles, trajectories = {}, {}, {}
        for case in paper_cases.CASES:
            data = portraits[case.key]
            orbits[case.key] = data["orbit_summary"]
            cycles[case.key] = data["cycle_summary"]
            trajectories[case.key] = paper_global.trajectory_stats(data)

        branches = dict(collect("branches", _branch_job, [(n, settings.branch_num) for n in ("left", "right")],
                                lambda r: f"Fig. 10 {r[0]} branch"))
        figures.append(paper_plots.plot_fig10(branches, out / "fig10_cycle_amplitude.png").name)
        advance("Fig. 10")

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
    results = json_ready(results)
    rows = paper_summary.compare(results)
    results["comparisons"] = rows
    results["discrepancies"] = [row["topic"] for row in rows if not row["agrees"]]
    results["figures"] = figures
    results["wall_time_s"] = time.monotonic() - t_start
    write_text_atomic(out / "summary.json", json.dumps(results, indent=1, allow_nan=False) + "\n")
    advance("summary.json")
    write_text_atomic(out / "summary.md", paper_summary.summary_markdown(results, rows))
    write_text_atomic(out / "gallery.md", paper_summary.gallery_markdown(results, rows))
    advance("summary.md, gallery.md")
    return results
