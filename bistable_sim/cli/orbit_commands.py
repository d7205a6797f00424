"""
Subcommands of ``bistable_model`` for the nonsmooth dynamics: attractors, slip cycles, simulation.

``orbit`` (the attractor reached from a start), ``cycle`` (the unstable slip-only cycle around a
sink), ``cycle-branch`` (that cycle versus the belt speed, the paper's Fig. 10) and ``simulate``
(one trajectory of the event-driven integrator, optionally written to CSV or NPZ). All values
are dimensionless.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bistable_sim.cli.common import finite_float, integer, number_text
from bistable_sim.core.params import Params
from bistable_sim.jsonable import json_ready

if TYPE_CHECKING:
    from bistable_sim.core import hybrid, orbits

# The engine (core.hybrid, core.orbits, the compiled kernel) is imported by the subcommands that
# run it, not by bistable_model's start-up: ``equilibria`` and the other local analyses start
# without it.

# Upper limits of the options that set the amount of work (beyond them a run takes minutes).
MAX_T_END = 1.0e6
MAX_BRANCH_POINTS = 1000


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def _header(params: Params) -> str:
    return (
        f"V={params.V:g} n={params.n:g} alpha={params.alpha:g} zeta={params.zeta:g} "
        f"mu_s={params.mu_s:g} mu_k={params.mu_k:g} d={params.d:g}"
    )


def run_orbit(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """
    Locate the attractor reached from ``--z0 --z-dot0`` (default: near the right equilibrium).

    The JSON has exactly ``orbits.ORBIT_KEYS``. ``not_converged`` is a result, not an error (exit
    code 0): its reason is the text output's last line, or on stderr as ``not converged: ...``
    with ``--json``.
    """
    from bistable_sim.core import orbits

    details = orbits.attractor_details(params, args.z0, args.z_dot0)
    data = {k: (json_ready(v) if isinstance(v, float) else v) for k, v in details.as_orbit().as_dict().items()}
    lines = [_header(params)] + [f"{k:>20s}  {_fmt(v)}" for k, v in data.items()]
    if details.message:
        if args.json:
            print(f"not converged: {details.message}", file=sys.stderr)
        lines.append(f"{'message':>20s}  {details.message}")
    return data, "\n".join(lines)


def _cycle_json(cycle: orbits.SlipCycle | orbits.CyclePoint) -> dict[str, Any]:
    return {k: json_ready(v) for k, v in cycle.as_dict().items()}


def run_cycle(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """Locate the unstable slip-only cycle around the ``--around`` sink."""
    from bistable_sim.core import orbits

    cycle, reason = orbits.slip_cycle_or_reason(params, args.around)
    if cycle is None:
        return {"cycle": None, "reason": reason}, f"{_header(params)}\nno cycle: {reason}"
    data = {"cycle": _cycle_json(cycle)}
    lines = [_header(params), f"slip cycle around the {args.around} sink:"]
    lines += [f"{k:>30s}  {_fmt(v)}" for k, v in data["cycle"].items()]
    return data, "\n".join(lines)


def run_cycle_branch(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """Follow the slip cycle around ``--around`` versus V, from its Hopf point to where it ends."""
    if not 1 <= args.num <= MAX_BRANCH_POINTS:
        raise ValueError(f"--num must be in [1, {MAX_BRANCH_POINTS}], got {number_text(args.num)}")
    from bistable_sim.analysis.progress import ProgressBar
    from bistable_sim.core import orbits

    progress = ProgressBar(enabled=sys.stderr.isatty())
    progress.stage("cycle-branch")
    try:
        branch = orbits.cycle_branch(params, args.around, num=args.num, V_max=args.V_max, progress=progress)
    finally:
        progress.close()
    data = {
        "around": branch.around,
        "V_hopf": json_ready(branch.V_hopf),
        "V_end": json_ready(branch.V_end),
        "end_reason": branch.end_reason,
        "points": [_cycle_json(q) for q in branch.points],
    }
    lines = [
        _header(params),
        f"{args.around} cycle: Hopf at V={_fmt(data['V_hopf'])}, ends at V={_fmt(data['V_end'])}"
        f" ({data['end_reason']})",
        f"{'V':>10s} {'z_min':>10s} {'z_max':>10s} {'z_dot_max':>10s} {'period':>10s} {'multiplier':>10s}",
    ]
    for q in data["points"]:
        lines.append(
            " ".join(f"{_fmt(q[k]):>10.10s}" for k in ("V", "z_min", "z_max", "z_dot_max", "period",
                                                        "floquet_multiplier"))
        )
    return data, "\n".join(lines)


def _check_out_path(text: str) -> Path:
    """Return ``--out`` as a path, or raise ``ValueError`` before any work if it cannot be written."""
    path = Path(text)
    if path.suffix not in (".csv", ".npz"):
        raise ValueError(f"--out must end in .csv or .npz, got {text!r}")
    if path.is_dir():
        raise ValueError(f"--out {text!r} is a directory")
    if not path.parent.is_dir():
        raise ValueError(f"--out {text!r}: {str(path.parent)!r} is not an existing directory")
    return path


def _write_trajectory(path: Path, tr: hybrid.Trajectory) -> None:
    """Write the samples (and, for .npz, the events) to ``path``; ``ValueError`` if that fails."""
    try:
        _save_trajectory(path, tr)
    except OSError as err:
        raise ValueError(f"cannot write --out {str(path)!r}: {err.strerror or err}") from err


def _save_trajectory(path: Path, tr: hybrid.Trajectory) -> None:
    if path.suffix == ".csv":
        table = np.column_stack([tr.tau, tr.z, tr.z_dot, tr.phase])
        np.savetxt(path, table, delimiter=",", header="tau,z,z_dot,phase", comments="", fmt="%.17g")
    elif path.suffix == ".npz":
        ev = tr.events
        np.savez(
            path, tau=tr.tau, z=tr.z, z_dot=tr.z_dot, phase=tr.phase,
            event_kind=np.array([e.kind for e in ev], dtype=np.int64),
            event_tau=np.array([e.tau for e in ev]), event_z=np.array([e.z for e in ev]),
            event_z_dot=np.array([e.z_dot for e in ev]),
            event_contact_force=np.array([e.contact_force for e in ev]),
            event_phase_before=np.array([e.phase_before for e in ev], dtype=np.int64),
            event_phase_after=np.array([e.phase_after for e in ev], dtype=np.int64),
        )
    else:
        raise ValueError(f"--out must end in .csv or .npz, got {str(path)!r}")


def run_simulate(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """Integrate one trajectory and summarise it (events, phase counts, final state)."""
    if not 0.0 < args.t_end <= MAX_T_END:
        raise ValueError(f"--t-end must be in (0, {MAX_T_END:g}], got {args.t_end!r}")
    out = None if args.out is None else _check_out_path(args.out)
    t_eval = None
    if args.dt is not None:
        if not args.dt > 0.0:
            raise ValueError(f"--dt must be > 0, got {args.dt!r}")
        ratio = args.t_end / args.dt
        if not ratio <= 10_000_000:
            raise ValueError(f"--dt must be at least --t-end / 1e7 = {args.t_end / 1e7:.6g}, got {args.dt:.6g} "
                             f"({ratio:.3g} samples; at most 10000000)")
        count = math.floor(ratio + 1e-9)
        t_eval = np.arange(count + 1) * args.dt
        # The run ends at --t-end exactly, not at the last multiple of --dt before (or just after) it.
        t_eval = np.append(t_eval[t_eval < args.t_end * (1 - 1e-12)], args.t_end)
    from bistable_sim.core import hybrid

    state = hybrid.initial_state(args.z0, args.z_dot0, params)
    tr = hybrid.simulate(state, args.t_end, params, t_eval=t_eval)
    if out is not None:
        _write_trajectory(out, tr)
    final = tr.final_state
    counts = Counter(e.kind.name for e in tr.events)
    data = {
        "status": tr.status,
        "message": tr.message,
        "t_end": args.t_end,
        "initial": {"z": state.z, "z_dot": state.z_dot, "phase": state.phase.name},
        "final": {"tau": final.tau, "z": final.z, "z_dot": final.z_dot, "phase": final.phase.name},
        "samples": int(tr.tau.size),
        "z_min": float(tr.z.min()), "z_max": float(tr.z.max()),
        "z_dot_min": float(tr.z_dot.min()), "z_dot_max": float(tr.z_dot.max()),
        "event_counts": dict(sorted(counts.items())),
        "events": [
            {
                "kind": e.kind.name, "tau": e.tau, "z": e.z, "z_dot": e.z_dot,
                "contact_force": e.contact_force, "phase_before": e.phase_before.name,
                "phase_after": e.phase_after.name,
            }
            for e in tr.events
        ],
        "out": args.out,
    }
    lines = [
        _header(params),
        f"status {tr.status}{': ' + tr.message if tr.message else ''}",
        f"start z={state.z:g} z_dot={state.z_dot:g} ({state.phase.name}); "
        f"end tau={final.tau:.10g} z={final.z:.10g} z_dot={final.z_dot:.10g} ({final.phase.name})",
        f"{data['samples']} samples; events: "
        + (", ".join(f"{k} x{n}" for k, n in data["event_counts"].items()) or "none"),
    ]
    lines += [f"  {e['tau']:14.9f}  {e['kind']:<17s} z={e['z']:.9f}" for e in data["events"][:20]]
    if len(tr.events) > 20:
        lines.append(f"  ... {len(tr.events) - 20} more")
    if args.out:
        lines.append(f"wrote {args.out}")
    return data, "\n".join(lines)


def register(subparsers: argparse._SubParsersAction, parents: list[argparse.ArgumentParser]) -> None:
    """Add ``orbit``, ``cycle``, ``cycle-branch`` and ``simulate`` to ``subparsers``."""
    sub = subparsers.add_parser(
        "orbit", parents=parents, help="the attractor reached from a start (stick-slip orbit or sink)"
    )
    sub.add_argument("--z0", type=finite_float, default=None, help="start position (default: near the right equilibrium)")
    sub.add_argument("--z-dot0", dest="z_dot0", type=finite_float, default=None, help="start velocity (default 0)")
    sub.set_defaults(run=run_orbit)

    sub = subparsers.add_parser("cycle", parents=parents, help="the unstable slip-only cycle around a sink")
    sub.add_argument("--around", choices=("left", "right"), default="right", help="which equilibrium (right)")
    sub.set_defaults(run=run_cycle)

    sub = subparsers.add_parser(
        "cycle-branch", parents=parents, help="the slip cycle versus V, from its Hopf point (Fig. 10)"
    )
    sub.add_argument("--around", choices=("left", "right"), default="right", help="which equilibrium (right)")
    sub.add_argument("--num", type=integer, default=24, help="number of belt speeds on the branch, in [1, 1000] (24)")
    sub.add_argument("--V-max", dest="V_max", type=finite_float, default=5.0, help="highest V searched (5)")
    sub.set_defaults(run=run_cycle_branch)

    sub = subparsers.add_parser("simulate", parents=parents, help="one trajectory of the event-driven integrator")
    sub.add_argument("--t-end", dest="t_end", type=finite_float, required=True, help="end time tau, in (0, 1e6]")
    sub.add_argument("--z0", type=finite_float, default=2.5, help="start position (2.5)")
    sub.add_argument("--z-dot0", dest="z_dot0", type=finite_float, default=0.0, help="start velocity (0)")
    sub.add_argument("--dt", type=finite_float, default=None, help="sample spacing (default: the integrator's steps)")
    sub.add_argument("--out", default=None, help="write the samples to this .csv or .npz file")
    sub.set_defaults(run=run_simulate)
