"""
Local analysis of the model: equilibria, Hopf and fold points, stick-phase net-force zeros.

Subcommands print a table, or JSON with ``--json``; each takes the model parameters
``--zeta --alpha --n --V --mu-s --mu-k --d`` (dimensionless, defaults are the paper's).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from bistable_sim.cli.common import (
    CliParser,
    emit,
    finite_float,
    integer,
    number_text,
    params_from_args,
    params_parent,
    parse_or_exit_code,
    report_error,
)
from bistable_sim.core.bifurcation import (
    FOLD_PARAMS,
    FOLD_RANGES,
    eigenvalue_real_parts,
    equilibrium_branches,
    find_folds,
    find_hopf,
)
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.core.params import PARAM_RANGES, Params
from bistable_sim.core.stick import fnet_zeros, hold_intervals, max_overshoot_force

ORBIT_COMMANDS = "bistable_sim.cli.orbit_commands"
SWEEP_PARAMS = ("V", "n", "alpha", "zeta", "mu_s", "mu_k", "d")


def _json_float(value: float) -> float | None:
    """Return ``value``, or ``None`` where JSON has no number (NaN, infinities)."""
    return float(value) if math.isfinite(value) else None


def _header(params: Params) -> str:
    return "params: " + " ".join(f"{k}={v:g}" for k, v in params.as_dict().items())


def run_equilibria(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """List every equilibrium with its kind, eigenvalues and contact force."""
    eqs = find_equilibria(params)
    names = {id(eq): name for name, eq in label_equilibria(eqs).items()}
    rows = []
    lines = [_header(params), f"{'name':<7} {'z':>13} {'kind':<14} {'eigenvalues':<44} {'R':>10}"]
    for eq in eqs:
        row = eq.as_dict()
        row["name"] = names.get(id(eq), "")
        rows.append(row)
        lam = ", ".join(f"{v.real:+.6f}{v.imag:+.6f}j" for v in eq.eigenvalues)
        lines.append(f"{row['name']:<7} {eq.z:13.8f} {eq.kind:<14} {lam:<44} {eq.contact_force:10.6f}")
    return {"params": params.as_dict(), "equilibria": rows}, "\n".join(lines)


def run_hopf(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """List the belt speeds where a spiral changes stability (trace of J crosses zero)."""
    if not 2 <= args.samples <= 20000:
        raise ValueError(f"--samples must be in [2, 20000], got {number_text(args.samples)}")
    points = find_hopf(params, V_min=args.V_min, V_max=args.V_max, samples=args.samples)
    lines = [_header(params), f"Hopf points for V in [{args.V_min:g}, {args.V_max:g}]:"]
    if not points:
        lines.append("  none")
    lines += [
        f"  {p.equilibrium:<6} V = {p.V:.12f}  frequency = {p.frequency:.8f}  z = {p.z:.8f}"
        f"  ({p.direction}, {p.criticality}, l1 = {p.first_lyapunov:.6g})"
        for p in points
    ]
    data = {
        "params": params.as_dict(),
        "V_range": [args.V_min, args.V_max],
        "hopf": [p.as_dict() for p in points],
    }
    return data, "\n".join(lines)


def _in_param_range(option: str, name: str, value: float) -> float:
    """Return ``value`` if it lies in the closed range of parameter ``name``, else ``ValueError``."""
    low, high, _, _ = PARAM_RANGES[name]
    if not low <= value <= high:
        raise ValueError(f"{option} must be in [{low:g}, {high:g}] for {name}, got {value!r}")
    return value


def run_fold(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """List the values of ``n``, ``alpha`` and/or ``V`` where two equilibria merge."""
    which = [args.param] if args.param else list(FOLD_PARAMS)
    if (args.min is not None or args.max is not None) and len(which) != 1:
        raise ValueError("--min/--max need one --param (n, alpha or V)")
    folds = []
    lines = [_header(params)]
    for name in which:
        low, high = FOLD_RANGES[name]
        low = low if args.min is None else _in_param_range("--min", name, args.min)
        high = high if args.max is None else _in_param_range("--max", name, args.max)
        found = find_folds(params, name, low=low, high=high)
        folds += found
        lines.append(f"folds in {name} over [{low:g}, {high:g}]:")
        if not found:
            lines.append("  none")
        lines += [f"  {name} = {f.value:.12f}  at z = {f.z:.10f}  ({f.merging} merge)" for f in found]
    return {"params": params.as_dict(), "folds": [f.as_dict() for f in folds]}, "\n".join(lines)


def run_fnet(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """List the zeros of the stick-phase net force (where stick must end) on either side."""
    zeros = fnet_zeros(params)
    intervals = hold_intervals(params, zeros=zeros)
    # The paper's candidate range for overshoot onset (Section 10); empty when mu_s is larger.
    low, high = params.mu_s, math.sqrt(params.alpha**2 - 1.0)
    fmt = ", ".join
    lines = [
        _header(params),
        f"stick-to-slip (F_req - mu_s*R = 0) at z: {fmt(f'{z:.10f}' for z in zeros['stick_to_slip']) or 'none'}",
        f"overshoot (-F_req - mu_s*R = 0) at z:    {fmt(f'{z:.10f}' for z in zeros['overshoot']) or 'none'}",
        f"stick holds on: {fmt(f'[{a:.6f}, {b:.6f}]' for a, b in intervals) or 'nowhere'}",
    ]
    overshoot_max = None
    if low <= high:
        z_max, f_max = max_overshoot_force(params, low=low, high=high)
        overshoot_max = {"range": [low, high], "z": z_max, "value": f_max}
        lines.append(
            f"max of -F_req - mu_s*R on [{low:g}, {high:.6f}]: {f_max:.8f} at z = {z_max:.8f}"
            f" ({'overshoot possible' if f_max > 0.0 else 'no overshoot from stick'})"
        )
    else:
        lines.append(f"range [mu_s, sqrt(alpha^2-1)] = [{low:g}, {high:.6f}] is empty")
    data = {
        "params": params.as_dict(),
        "stick_to_slip": zeros["stick_to_slip"],
        "overshoot": zeros["overshoot"],
        "hold_intervals": [[_json_float(a), _json_float(b)] for a, b in intervals],
        "overshoot_max": overshoot_max,
    }
    return data, "\n".join(lines)


def _grid(args: argparse.Namespace) -> np.ndarray:
    if args.num < 2 or args.num > 100000:
        raise ValueError(f"--num must be in [2, 100000], got {number_text(args.num)}")
    return np.linspace(args.start, args.stop, args.num)


def run_sweep(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """Tabulate the equilibria versus one parameter (the paper's Fig. 2)."""
    values = _grid(args)
    for value in (values[0], values[-1]):
        params.replace(**{args.param: float(value)})
    branches = equilibrium_branches(params, args.param, values)
    names = ("left", "saddle", "right", "single")
    data: dict[str, Any] = {"params": params.as_dict(), "param": args.param}
    data["values"] = [float(v) for v in values]
    data["count"] = [int(c) for c in branches["count"]]
    for name in names:
        data[name] = [_json_float(z) for z in branches[name]]
    lines = [_header(params), f"{args.param:>12} " + " ".join(f"{name:>13}" for name in names)]
    for i, value in enumerate(values):
        cells = " ".join(
            f"{branches[name][i]:13.8f}" if math.isfinite(branches[name][i]) else f"{'-':>13}"
            for name in names
        )
        lines.append(f"{value:12.6g} {cells}")
    return data, "\n".join(lines)


def zeta_key(zeta: float) -> str:
    """Return the JSON key of a zeta: ``f"{zeta:g}"`` when that reads back as the same number, else ``repr``."""
    short = f"{zeta:g}"
    return short if float(short) == zeta else repr(float(zeta))


def run_eigen_sweep(args: argparse.Namespace, params: Params) -> tuple[dict[str, Any], str]:
    """Tabulate the real parts of the spirals' eigenvalues versus ``V`` (the paper's Fig. 3)."""
    V_values = _grid(args)
    for value in (V_values[0], V_values[-1]):
        params.replace(V=float(value))
    zetas = args.zetas
    for zeta in zetas:
        params.replace(zeta=zeta)
    parts = eigenvalue_real_parts(params, V_values, zetas)
    data: dict[str, Any] = {"params": params.as_dict(), "V": [float(v) for v in V_values], "zetas": {}}
    lines = [_header(params), f"{'zeta':>6} {'V':>10} {'Re left':>13} {'Re right':>13} {'Re single':>13}"]
    for zeta, per in parts.items():
        data["zetas"][zeta_key(zeta)] = {
            name: [[_json_float(a), _json_float(b)] for a, b in arr] for name, arr in per.items()
        }
        for i, V in enumerate(V_values):
            cells = " ".join(
                f"{per[name][i, 0]:13.8f}" if math.isfinite(per[name][i, 0]) else f"{'-':>13}"
                for name in ("left", "right", "single")
            )
            lines.append(f"{zeta_key(zeta):>6} {V:10.6g} {cells}")
    return data, "\n".join(lines)


def _zeta_list(text: str) -> list[float]:
    try:
        values = [finite_float(part) for part in text.split(",")]
    except argparse.ArgumentTypeError as err:
        raise argparse.ArgumentTypeError(f"need comma-separated finite numbers: {err}") from None
    return values


def register(subparsers: argparse._SubParsersAction, parents: list[argparse.ArgumentParser]) -> None:
    """Add this module's subcommands to ``subparsers``; ``parents`` carry the parameter options."""
    sub = subparsers.add_parser("equilibria", parents=parents, help="equilibria, kinds and eigenvalues")
    sub.set_defaults(run=run_equilibria)

    sub = subparsers.add_parser("hopf", parents=parents, help="belt speeds where a spiral changes stability")
    sub.add_argument(
        "--V-min", dest="V_min", type=finite_float, default=0.01, help="lowest belt speed (0.01)"
    )
    sub.add_argument("--V-max", dest="V_max", type=finite_float, default=5.0, help="highest belt speed (5)")
    sub.add_argument("--samples", type=integer, default=400, help="grid points used to bracket (400)")
    sub.set_defaults(run=run_hopf)

    sub = subparsers.add_parser(
        "fold", parents=parents, help="values of n, alpha or V where two equilibria merge"
    )
    sub.add_argument("--param", choices=FOLD_PARAMS, default=None, help="n, alpha or V (default: all three)")
    sub.add_argument("--min", type=finite_float, default=None, help="range start (n: 0, alpha: 1, V: 0)")
    sub.add_argument("--max", type=finite_float, default=None, help="range end (n: 50, alpha: 20, V: 50)")
    sub.set_defaults(run=run_fold)

    sub = subparsers.add_parser("fnet", parents=parents, help="zeros of the stick-phase net force")
    sub.set_defaults(run=run_fnet)

    sub = subparsers.add_parser("sweep", parents=parents, help="equilibria versus one parameter (Fig. 2)")
    sub.add_argument("--param", choices=SWEEP_PARAMS, required=True, help="parameter to sweep")
    sub.add_argument("--start", type=finite_float, required=True, help="first value")
    sub.add_argument("--stop", type=finite_float, required=True, help="last value")
    sub.add_argument("--num", type=integer, default=51, help="number of values (51)")
    sub.set_defaults(run=run_sweep)

    sub = subparsers.add_parser(
        "eigen-sweep", parents=parents, help="real parts of the spirals' eigenvalues versus V (Fig. 3)"
    )
    sub.add_argument("--start", type=finite_float, default=0.01, help="first V (0.01)")
    sub.add_argument("--stop", type=finite_float, default=0.6, help="last V (0.6)")
    sub.add_argument("--num", type=integer, default=60, help="number of speeds (60)")
    sub.add_argument(
        "--zetas", type=_zeta_list, default=[0.0, 0.01, 0.05], help="damping ratios (0,0.01,0.05)"
    )
    sub.set_defaults(run=run_eigen_sweep)


def build_parser() -> CliParser:
    """Return the ``bistable_model`` parser with this module's and the orbit subcommands."""
    parser = CliParser(prog="bistable_model", description=__doc__)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="command")
    parents = [params_parent()]
    register(subparsers, parents)
    if importlib.util.find_spec(ORBIT_COMMANDS) is not None:
        orbit_commands = importlib.import_module(ORBIT_COMMANDS)
        orbit_commands.register(subparsers, parents)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bistable_model``; return 0, or 2 after ``error: ...`` on stderr for bad input."""
    args = parse_or_exit_code(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        params = params_from_args(args)
        data, text = args.run(args, params)
    except ValueError as err:
        return report_error(str(err))
    try:
        emit(data, text, args.json)
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly, as Python's docs recommend.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
