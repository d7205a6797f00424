"""The ``bistable_model`` command line: JSON shapes, tables, errors, extension point, speed."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

import pytest

from bistable_sim.cli import common
from bistable_sim.cli import model as cli
from bistable_sim.core.equilibria import equilibrium_positions, equilibrium_residual
from bistable_sim.core.params import Params


def run_json(capsys, *argv: str) -> dict:
    code = cli.main([*argv, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    return json.loads(out)


def test_equilibria_json(capsys):
    data = run_json(capsys, "equilibria")
    assert data["params"] == Params().as_dict()
    eqs = data["equilibria"]
    assert [e["kind"] for e in eqs] == ["spiral_source", "saddle", "spiral_source"]
    assert [e["name"] for e in eqs] == ["left", "saddle", "right"]
    assert [e["z"] for e in eqs] == sorted(e["z"] for e in eqs)
    for e in eqs:
        assert set(e) == {"z", "kind", "eigenvalues", "contact_force", "name"}
        assert abs(equilibrium_residual(e["z"], Params())) < 1e-12
        assert len(e["eigenvalues"]) == 2 and all(len(v) == 2 for v in e["eigenvalues"])


def test_equilibria_takes_parameter_options(capsys):
    argv = ["--n", "3", "--V", "0.5", "--mu-s", "0.7", "--mu-k", "0.2", "--d", "10", "--zeta", "0.02"]
    data = run_json(capsys, "equilibria", *argv)
    p = Params(n=3.0, V=0.5, mu_s=0.7, mu_k=0.2, d=10.0, zeta=0.02)
    assert data["params"] == p.as_dict()
    assert [e["z"] for e in data["equilibria"]] == pytest.approx(equilibrium_positions(p), abs=0.0)
    (single,) = run_json(capsys, "equilibria", "--n", "3")["equilibria"]
    assert single["name"] == "single"


def test_hopf_json(capsys):
    data = run_json(capsys, "hopf")
    names = [h["equilibrium"] for h in data["hopf"]]
    assert names == ["right", "left"]
    assert data["hopf"][0]["V"] == pytest.approx(0.31553718651, abs=1e-10)
    assert data["hopf"][1]["V"] == pytest.approx(0.34083835756, abs=1e-10)
    assert data["hopf"][0]["frequency"] == pytest.approx(0.99752121, abs=1e-7)
    assert {h["criticality"] for h in data["hopf"]} == {"subcritical"}
    assert data["hopf"][0]["first_lyapunov"] == pytest.approx(0.497223, rel=1e-5)


def test_hopf_single_and_range(capsys):
    data = run_json(capsys, "hopf", "--n", "3")
    assert [h["equilibrium"] for h in data["hopf"]] == ["single"]
    assert run_json(capsys, "hopf", "--V-min", "0.32", "--V-max", "0.4")["hopf"][0]["equilibrium"] == "left"
    assert run_json(capsys, "hopf", "--zeta", "0")["hopf"] == []


@pytest.mark.parametrize(("param", "value"), [("n", 2.767813056847), ("alpha", 2.015818581409)])
def test_fold_json(capsys, param, value):
    data = run_json(capsys, "fold", "--param", param, "--V", "0.5")
    (fold,) = data["folds"]
    assert set(fold) == {"param", "value", "z", "merging"}
    assert fold["param"] == param and fold["merging"] == "left+saddle"
    assert fold["value"] == pytest.approx(value, abs=1e-11)


def test_fold_in_belt_speed_json(capsys):
    (fold,) = run_json(capsys, "fold", "--param", "V", "--n", "1.5")["folds"]
    p = Params(n=1.5)
    assert len(equilibrium_positions(p.replace(V=fold["value"] - 1e-9))) == 1
    assert len(equilibrium_positions(p.replace(V=fold["value"] + 1e-9))) == 3


def test_fold_all_params_and_range(capsys):
    data = run_json(capsys, "fold", "--V", "0.5")
    assert [f["param"] for f in data["folds"]] == ["n", "alpha", "V"]
    assert run_json(capsys, "fold", "--param", "n", "--V", "0.5", "--max", "2.5")["folds"] == []


def test_fnet_json(capsys):
    data = run_json(capsys, "fnet", "--V", "0.5")
    assert data["stick_to_slip"] == pytest.approx([-1.4877210867, -1.4643770428, 3.3818565770], abs=1e-9)
    assert data["overshoot"] == pytest.approx([-3.3919729451], abs=1e-9)
    assert data["overshoot_max"]["value"] == pytest.approx(-0.0039885557, abs=1e-9)
    assert len(data["hold_intervals"]) == 2


def test_fnet_with_empty_overshoot_range(capsys):
    data = run_json(capsys, "fnet", "--alpha", "1.1")
    assert data["overshoot_max"] is None
    assert len(data["stick_to_slip"]) == 1


def test_sweeps_json(capsys):
    data = run_json(
        capsys, "sweep", "--param", "n", "--start", "0", "--stop", "4", "--num", "9", "--V", "0.5"
    )
    assert data["count"] == [3, 3, 3, 3, 3, 3, 1, 1, 1]
    assert data["saddle"][-1] is None and data["single"][-1] > 3.0
    data = run_json(
        capsys, "eigen-sweep", "--start", "0.1", "--stop", "0.5", "--num", "3", "--zetas", "0,0.01"
    )
    assert set(data["zetas"]) == {"0", "0.01"}
    right = data["zetas"]["0.01"]["right"]
    assert right[0][0] > 0.0 > right[-1][0]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["equilibria"], "spiral_source"),
        (["hopf"], "V = 0.315537186508"),
        (["fold", "--param", "alpha"], "alpha = 2.144469877859"),
        (["fnet"], "stick-to-slip"),
        (["sweep", "--param", "V", "--start", "0.1", "--stop", "0.2", "--num", "2"], "saddle"),
        (["eigen-sweep", "--num", "2"], "Re right"),
    ],
)
def test_human_tables(capsys, argv, needle):
    assert cli.main(argv) == 0
    out, err = capsys.readouterr()
    assert needle in out and err == ""
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["equilibria", "--alpha", "0.5"], "alpha must be finite and in (1, 100], got 0.5"),
        (["equilibria", "--zeta", "nan"], "zeta must be finite"),
        (["equilibria", "--V", "inf"], "V must be finite"),
        (["equilibria", "--n", "abc"], "invalid float value: 'abc'"),
        (["equilibria", "--mu-k", "0.9"], "mu_k must be in [0, mu_s]"),
        (["hopf", "--V-min", "2", "--V-max", "1"], "V_min"),
        (["hopf", "--V-max", "nan"], "--V-max"),
        (["hopf", "--samples", "1"], "--samples"),
        (["fold", "--param", "zeta"], "invalid choice"),
        (["fold", "--min", "1"], "--min/--max need one --param"),
        (["fold", "--param", "n", "--min", "3", "--max", "1"], "low <= high"),
        (["fold", "--param", "n", "--min", "-5"], "--min must be in [0, 1000] for n, got -5.0"),
        (["fold", "--param", "alpha", "--min", "0", "--max", "1"], "--min must be in [1, 100] for alpha"),
        (["fold", "--param", "V", "--max", "1e9"], "--max must be in [0, 50] for V"),
        (["fold", "--param", "n", "--max", "inf"], "--max"),
        (["fold", "--param", "n", "--min", "nan"], "--min"),
        (["fold", "--V", "nan"], "V must be finite"),
        (["fnet", "--alpha", "inf"], "alpha must be finite"),
        (["fnet", "--n", "-0.5"], "n must be finite and in [0, 1000], got -0.5"),
        (["fnet", "--d", "x"], "invalid float value: 'x'"),
        (["hopf", "--V-min", "-1"], "V_min"),
        (["hopf", "--V-max", "60"], "V_max must be in [0, 50]"),
        (["hopf", "--samples", "2.5"], "invalid int value"),
        (["hopf", "--d", "0"], "d must be finite and in (0, 10000], got 0.0"),
        (["equilibria", "--mu-s=-inf"], "mu_s must be finite"),
        (["equilibria", "--zeta", "-0.01"], "zeta must be finite and in [0, 10], got -0.01"),
        (["fold", "--param"], "expected one argument"),
        (["sweep", "--param", "alpha", "--start", "0.5", "--stop", "2"], "alpha must be finite"),
        (["sweep", "--param", "n", "--start", "0", "--stop", "1", "--num", "1"], "--num"),
        (["eigen-sweep", "--zetas", "0,x"], "comma-separated"),
        (["bogus"], "invalid choice"),
        ([], "required"),
        (["equilibria", "--unknown"], "unrecognized arguments"),
    ],
)
def test_bad_input_is_one_line_error_exit_2(capsys, argv, needle):
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("error: ") and err.endswith("\n") and err.count("\n") == 1
    assert needle in err
    assert "Traceback" not in err


def test_help_exits_zero(capsys):
    assert cli.main(["--help"]) == 0
    assert "equilibria" in capsys.readouterr().out
    assert cli.main(["hopf", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--V-min" in out and "--mu-s" in out and "--json" in out


def test_common_helpers_build_params():
    parser = common.CliParser()
    parser.add_argument("--extra", type=int, default=0)
    parent = common.params_parent()
    full = common.CliParser(parents=[parent])
    args = full.parse_args(["--alpha", "4", "--mu-s", "0.8"])
    assert common.params_from_args(args) == Params(alpha=4.0, mu_s=0.8)
    assert common.params_from_args(full.parse_args([])) == Params()
    with pytest.raises(common.UsageError):
        full.parse_args(["--zeta", "x"])
    with pytest.raises(argparse.ArgumentTypeError):
        common.finite_float("nan")


def test_emit(capsys):
    common.emit({"a": 1.5}, "text\n", as_json=True)
    assert json.loads(capsys.readouterr().out) == {"a": 1.5}
    common.emit({"a": 1.5}, "text\n", as_json=False)
    assert capsys.readouterr().out == "text\n"


def test_orbit_commands_are_subcommands():
    choices = next(a for a in cli.build_parser()._actions if a.dest == "command").choices
    assert {"equilibria", "hopf", "fold", "fnet", "orbit", "cycle", "cycle-branch", "simulate"} <= set(choices)


WIDE = ["--alpha", "100", "--n", "1000", "--mu-s", "10", "--mu-k", "5", "--V", "50", "--zeta", "10"]


@pytest.mark.parametrize("command", ["equilibria", "hopf", "fold", "fnet"])
@pytest.mark.parametrize("extra", [[], ["--V", "0.5"], ["--n", "3"], WIDE], ids=["paper", "V05", "n3", "wide"])
def test_each_subcommand_succeeds_over_the_parameter_ranges(capsys, command, extra):
    # Their speed (well under a second) is measured by bench/model.py, not asserted here.
    assert cli.main([command, *extra, "--json"]) == 0
    assert isinstance(json.loads(capsys.readouterr().out), dict)


def test_json_has_no_nan(capsys):
    cli.main(["sweep", "--param", "alpha", "--start", "1.5", "--stop", "3", "--num", "4", "--json"])
    text = capsys.readouterr().out
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert all(v is None or math.isfinite(v) for v in data["left"])


def test_real_process_errors_and_closed_pipe():
    command = [sys.executable, "-m", "bistable_sim.cli.model"]
    bad = subprocess.run(
        [*command, "equilibria", "--alpha", "0.5"], capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == "error: alpha must be finite and in (1, 100], got 0.5\n"
    # A reader that stops early (`| head -1`) gets no traceback.
    sweep = [*command, "sweep", "--param", "V", "--start", "0.01", "--stop", "5", "--num", "3000"]
    with subprocess.Popen(sweep, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
        assert proc.stdout.readline().startswith(b"params:")
        proc.stdout.close()
        stderr = proc.stderr.read().decode()
        proc.wait(timeout=60)
    assert "Traceback" not in stderr
    assert proc.returncode in (0, 1)


def test_equilibria_starts_without_the_engine():
    # What `bistable_model equilibria` imports decides its start-up time: not the event-driven
    # engine (core.hybrid, core.orbits), the compiled kernel (numba) or scipy.optimize.
    code = ("import runpy, sys; sys.argv = ['bistable_model', 'equilibria', '--json']\n"
            "try:\n    runpy.run_module('bistable_sim.cli.model', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "heavy = ('numba', 'scipy.optimize', 'bistable_sim.core.hybrid', 'bistable_sim.core.orbits', 'bistable_sim.analysis')\n"
            "print(sorted(m for m in sys.modules if m in heavy))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert done.stdout.splitlines()[-1] == "[]"
    assert json.loads("\n".join(done.stdout.splitlines()[:-1]))["equilibria"]
