"""Issue 15 item 10 (and the output paths of item 6): the smaller CLI defects, each reproduced first."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bistable_sim.analysis import report as report_module
from bistable_sim.cli import analyze_bag, recover_bag, reproduce_paper
from bistable_sim.cli import model as model_cli
from bistable_sim.sim.headless import run_to_bag
from bistable_sim.sim.runtime import Simulation


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli") / "run"
    run_to_bag(Simulation({"belt_speed": 0.1, "z0": 0.1}, end_ns=30_000_000_000), folder)
    return folder


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


def test_eigen_sweep_keeps_zetas_that_print_alike(capsys):
    """Before: 1e-7 and 1.000001e-7 both became the key '1e-07' and one was lost."""
    assert model_cli.main(["eigen-sweep", "--num", "2", "--zetas", "1e-7,1.000001e-7,0,0.01", "--json"]) == 0
    zetas = json.loads(capsys.readouterr().out)["zetas"]
    assert list(zetas) == ["1e-07", "1.000001e-07", "0", "0.01"]
    assert all(float(key) in (1e-7, 1.000001e-7, 0.0, 0.01) for key in zetas)


@pytest.mark.parametrize(("t_end", "dt", "samples"), [("10", "3", 5), ("9", "3", 4), ("0.3", "0.1", 4)])
def test_simulate_ends_at_t_end(capsys, t_end, dt, samples):
    """Before: --dt 3 --t-end 10 ended at tau 9."""
    assert model_cli.main(["simulate", "--t-end", t_end, "--dt", dt, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["final"]["tau"] == float(t_end) and data["samples"] == samples


HUGE = "1" + "0" * 300


@pytest.mark.parametrize("argv", [
    (model_cli.main, ["simulate", "--t-end", "10", "--dt", "1e-300"]),
    (model_cli.main, ["hopf", "--samples", HUGE]),
    (model_cli.main, ["hopf", "--samples", "1" + "0" * 5000]),
    (model_cli.main, ["sweep", "--param", "V", "--start", "0.1", "--stop", "1", "--num", HUGE]),
    (model_cli.main, ["cycle-branch", "--num", "-" + HUGE]),
    (model_cli.main, ["equilibria", "--V", "x" * 400]),
    (reproduce_paper.main, ["--jobs", HUGE]),
], ids=["dt", "samples", "samples-5000-digits", "num", "branch-num", "junk-float", "jobs"])
def test_no_300_digit_numbers_in_errors(capsys, argv):
    main, args = argv
    assert main(args) == 2
    line = _one_line(capsys)
    assert len(line) < 160 and "0" * 20 not in line, line


def test_analyze_bag_cycles_huge(bag, capsys):
    assert analyze_bag.main([str(bag), "--cycles", "-" + HUGE]) == 2
    line = _one_line(capsys)
    assert len(line) < 160, line


def test_progress_bar_only_on_a_terminal(bag, capsys, monkeypatch):
    """Before: 12.8 KB of redraws went into a non-terminal stderr for a big bag."""
    monkeypatch.setattr(analyze_bag, "PROGRESS_MIN_MESSAGES", 1)
    assert analyze_bag.main([str(bag), "--json", "--no-model"]) == 0
    assert capsys.readouterr().err == ""
    bar = reproduce_paper.Progress(3)
    bar.advance("x")
    bar.close()
    assert capsys.readouterr().err == ""


def test_empty_output_names_are_errors(bag, capsys, tmp_path, monkeypatch):
    """Before: --report "" silently wrote nothing."""
    monkeypatch.chdir(tmp_path)
    assert analyze_bag.main([str(bag), "--report", ""]) == 2
    assert "--report" in _one_line(capsys)
    assert reproduce_paper.main(["--quick", "--out", ""]) == 2
    assert "--out" in _one_line(capsys)
    assert recover_bag.main([str(bag), "-o", ""]) == 1
    assert "empty" in _one_line(capsys)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where", ["/proc/x", "/sys/x"])
def test_recover_bag_unwritable_output_is_one_line(bag, capsys, where):
    """Before: an OSError traceback."""
    assert recover_bag.main([str(bag), "-o", where]) == 1
    assert "cannot create" in _one_line(capsys)


def test_report_is_written_atomically(bag, tmp_path, capsys, monkeypatch):
    out = tmp_path / "report"

    def broken(*_args, **_kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report_module.plots, "forces", broken)
    assert analyze_bag.main([str(bag), "--no-model", "--report", str(out)]) == 1
    _one_line(capsys)
    # The figures written before the failure are complete files; no report.md, no temporary file.
    assert sorted(p.name for p in out.iterdir()) == ["phase_segment_0.png", "time_series.png"]
    monkeypatch.undo()
    assert analyze_bag.main([str(bag), "--no-model", "--report", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["forces.png", "phase_segment_0.png", "report.md",
                                                     "time_series.png"]
    (tmp_path / "file").write_text("")
    assert analyze_bag.main([str(bag), "--no-model", "--report", str(tmp_path / "file" / "r")]) == 1
    assert "cannot create the folder" in _one_line(capsys)
    assert not any(Path(tmp_path).glob("**/.*tmp*"))
