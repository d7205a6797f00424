"""Tests of the ``bistable_model`` orbit subcommands (orbit, cycle, cycle-branch, simulate)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bistable_sim.cli.model import main
from bistable_sim.core import hybrid, model, orbits
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params


def run_json(capsys, argv):
    code = main([*argv, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_orbit_json_has_the_contract_keys(capsys):
    data = run_json(capsys, ["orbit"])
    assert tuple(data) == orbits.ORBIT_KEYS
    assert data["attractor"] == "stick_slip_orbit"
    assert data["overshoot"] is False
    assert data["z_min"] < data["stick_onset_z"] < data["stick_to_slip_z"] < data["z_max"]
    # Known relations of the stick segment (independent of how the orbit was located): it
    # leaves the belt at the zero of F_req - mu_s*R and lasts (z_exit - z_onset)/V.
    p = Params()
    assert abs(model.net_force_slip(data["stick_to_slip_z"], p)) < 1e-12
    assert model.stick_holds(data["stick_onset_z"], p)
    stick_time = (data["stick_to_slip_z"] - data["stick_onset_z"]) / p.V
    assert data["stick_fraction"] * data["period"] == pytest.approx(stick_time, rel=1e-12)
    assert data["z_dot_max"] == pytest.approx(p.V, abs=1e-9) and data["floquet_multiplier"] == pytest.approx(0.0, abs=1e-6)
    # scipy DOP853 with events at rtol 1e-12 gives 9.669459581775 (recomputed live in
    # test_orbits.test_period_agrees_with_solve_ivp_phase_by_phase).
    assert data["period"] == pytest.approx(9.669459581775, rel=1e-10)


def test_orbit_from_inside_the_cycle_is_the_equilibrium(capsys):
    cycle = run_json(capsys, ["cycle", "--V", "0.5", "--around", "right"])["cycle"]
    z0 = 0.5 * (cycle["equilibrium_z"] + cycle["z_max"])
    data = run_json(capsys, ["orbit", "--V", "0.5", "--z0", str(z0), "--z-dot0", "0"])
    assert data["attractor"] == "equilibrium"
    assert data["period"] is None
    assert data["z_min"] == pytest.approx(cycle["equilibrium_z"], abs=1e-12)


def test_orbit_after_transient_sticks_left_of_the_saddle(capsys):
    """The reported failure: from z0 = -1 at V = 0.5 (exit 2, fixed point not converged)."""
    data = run_json(capsys, ["orbit", "--V", "0.5", "--z0", "-1.0", "--z-dot0", "0"])
    assert tuple(data) == orbits.ORBIT_KEYS
    assert data["attractor"] == "stick_slip_orbit"
    default = orbits.find_attractor(Params(V=0.5))
    assert data["period"] == pytest.approx(default.period, rel=1e-9)
    assert data["stick_onset_z"] == pytest.approx(default.stick_onset_z, abs=1e-9)


def test_orbit_not_converged_is_a_status(capsys, monkeypatch):
    monkeypatch.setattr(orbits, "_ATTRACTOR_HORIZON", 1.0)
    monkeypatch.setattr(orbits, "_CHUNK", 0.5)
    code = main(["orbit", "--V", "0.5", "--z0", "-4", "--z-dot0", "0", "--json"])
    out = capsys.readouterr()
    assert code == 0
    data = json.loads(out.out)
    assert tuple(data) == orbits.ORBIT_KEYS
    assert data["attractor"] == "not_converged" and data["period"] is None
    assert out.err.startswith("not converged: no attractor identified within tau=1")
    assert main(["orbit", "--V", "0.5", "--z0", "-4", "--z-dot0", "0"]) == 0
    text = capsys.readouterr().out
    assert "not_converged" in text and "no attractor identified" in text


def test_cycle_none_with_reason(capsys):
    data = run_json(capsys, ["cycle", "--around", "right"])
    assert data["cycle"] is None and "spiral_source" in data["reason"]


def test_cycle_left_at_high_speed(capsys):
    data = run_json(capsys, ["cycle", "--around", "left", "--V", "0.5"])
    c = data["cycle"]
    for key in ("z_min", "z_max", "z_dot_max", "period", "floquet_multiplier"):
        assert isinstance(c[key], float)
    assert c["z_max"] < 0.0 and c["floquet_multiplier"] > 1.0


def test_cycle_branch_json(capsys):
    data = run_json(capsys, ["cycle-branch", "--around", "left", "--num", "2"])
    assert data["V_hopf"] < data["V_end"]
    assert [q["V"] for q in data["points"]] == sorted(q["V"] for q in data["points"])
    assert len(data["points"]) == 2


def test_simulate_writes_csv_and_npz(capsys, tmp_path):
    csv = tmp_path / "run.csv"
    data = run_json(capsys, ["simulate", "--t-end", "20", "--dt", "0.5", "--out", str(csv)])
    assert data["status"] == "ok"
    assert data["samples"] == 41
    assert csv.read_text().splitlines()[0] == "tau,z,z_dot,phase"
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape == (41, 4)
    np.testing.assert_allclose(table[:, 0], np.arange(41) * 0.5)
    # The file holds the integrator's samples exactly (%.17g round-trips a float64).
    p = Params()
    ref = hybrid.simulate(hybrid.initial_state(2.5, 0.0, p), 20.0, p, t_eval=np.arange(41) * 0.5)
    np.testing.assert_array_equal(table[:, 1], ref.z)
    np.testing.assert_array_equal(table[:, 2], ref.z_dot)
    np.testing.assert_array_equal(table[:, 3], ref.phase)
    assert set(table[:, 3].tolist()) == {0.0, 1.0}
    assert data["event_counts"] == {"STICK_ONSET": 2, "STICK_TO_SLIP": 2}
    assert data["final"]["tau"] == 20.0
    npz = tmp_path / "run.npz"
    data = run_json(capsys, ["simulate", "--t-end", "20", "--out", str(npz)])
    ref = hybrid.simulate(hybrid.initial_state(2.5, 0.0, p), 20.0, p)
    with np.load(npz) as f:
        assert f["event_kind"].tolist() == [0, 1, 0, 1]
        np.testing.assert_allclose(f["event_tau"], [e["tau"] for e in data["events"]], rtol=0, atol=0)
        for key in ("tau", "z", "z_dot", "phase"):
            np.testing.assert_array_equal(f[key], getattr(ref, key))
        assert f["tau"].size == data["samples"]
        np.testing.assert_array_equal(f["event_z"], [e.z for e in ref.events])
        assert f["event_phase_after"].tolist() == [1, 0, 1, 0]


def test_simulate_text_output(capsys):
    assert main(["simulate", "--t-end", "5"]) == 0
    assert "STICK_ONSET" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--t-end", "-1"],
        ["simulate", "--t-end", "5", "--out", "x.txt"],
        ["simulate", "--t-end", "5", "--z0", "nan"],
        ["orbit", "--V", "-1"],
        ["cycle", "--around", "middle"],
        ["cycle-branch", "--num", "0"],
        ["cycle-branch", "--num", "1001"],
        ["cycle-branch", "--num", "2.5"],
        ["cycle-branch", "--V-max", "inf"],
        ["cycle-branch", "--V-max", "60"],
        ["cycle", "--around", "saddle"],
        ["cycle-branch", "--around", "Left"],
        ["cycle-branch", "--around"],
        ["cycle", "--V", "nan"],
        ["orbit", "--z0", "nan"],
        ["orbit", "--z-dot0", "inf"],
        ["orbit", "--z0", "x"],
        ["orbit", "--alpha", "1"],
        ["simulate", "--t-end", "1e7"],
        ["simulate", "--t-end", "inf"],
        ["simulate", "--t-end", "5", "--dt", "0"],
        ["simulate", "--z0", "1"],
    ],
)
def test_bad_input_is_an_error_line(capsys, argv):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err


def test_simulate_bad_out_path_is_an_error_line_before_any_work(capsys, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(hybrid, "simulate", lambda *a, **k: calls.append(a))
    for out in (tmp_path / "missing" / "run.csv", tmp_path / "file.csv" / "run.npz"):
        (tmp_path / "file.csv").write_text("")
        assert main(["simulate", "--t-end", "5", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: --out") and "is not an existing directory" in err and err.count("\n") == 1
    directory = tmp_path / "dir.npz"
    directory.mkdir()
    assert main(["simulate", "--t-end", "5", "--out", str(directory)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert calls == []


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_simulate_write_failure_is_an_error_line(capsys, tmp_path, monkeypatch, suffix):
    def refuse(*_args, **_kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(np, "savetxt" if suffix == ".csv" else "savez", refuse)
    assert main(["simulate", "--t-end", "5", "--out", str(tmp_path / f"run{suffix}")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"error: cannot write --out {str(tmp_path / f'run{suffix}')!r}: Permission denied\n"


def test_orbit_json_is_the_orbit_as_dict(capsys):
    """The CLI's JSON round-trips to the core's result: ``Orbit(**json)`` equals ``find_attractor``'s."""
    data = run_json(capsys, ["orbit", "--V", "0.33"])
    back = orbits.Orbit(**data)
    assert back == orbits.find_attractor(Params(V=0.33)) and back.attractor is Attractor.STICK_SLIP_ORBIT
    assert json.loads(json.dumps(back.as_dict())) == data
    cycle = run_json(capsys, ["cycle", "--V", "0.5", "--around", "left"])["cycle"]
    assert orbits.SlipCycle(**cycle) == orbits.find_slip_cycle(Params(V=0.5), "left")
