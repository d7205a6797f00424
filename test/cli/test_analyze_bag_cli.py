"""analyze_bag: output formats and one-line errors with exit codes for bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bistable_sim.bag.cdr import encode_states
from bistable_sim.bag.recorder import BagRecorder, params_custom_data
from bistable_sim.bag.schemas import CLOCK, SLIDER_STATE
from bistable_sim.cli.analyze_bag import main
from bistable_sim.core.params import Params
from bistable_sim.sim.headless import run, run_to_bag
from bistable_sim.sim.runtime import Action, Simulation

REPO = Path(__file__).resolve().parents[2]
S = 1_000_000_000


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    sim = Simulation({"belt_speed": 0.1, "z0": 0.1}, actions=[Action(30 * S, "belt_speed", 0.33)], end_ns=60 * S)
    folder = tmp_path_factory.mktemp("cli") / "run"
    run_to_bag(sim, folder)
    return folder


def error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    return lines[0]


def test_summary_table(bag, capsys):
    assert main([str(bag)]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.strip().startswith(("0 ", "1 "))]
    assert len(rows) == 2
    assert all("stick_slip" in row and "stick_slip_orbit" in row for row in rows)


def test_json_output(bag, capsys):
    assert main([str(bag), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    segs = data["segments"]
    assert [s["belt_speed"] for s in segs] == [0.1, 0.33]
    assert all(s["attractor"] == "stick_slip_orbit" and s["predicted_attractor"] == "stick_slip_orbit" for s in segs)
    assert all(abs(s["period"] - s["predicted"]["period"]) <= 1e-9 * s["period"] for s in segs)


def test_report_option(bag, tmp_path, capsys):
    assert main([str(bag), "--report", str(tmp_path / "out"), "--no-model"]) == 0
    assert f"report: {tmp_path / 'out' / 'report.md'}" in capsys.readouterr().out
    assert (tmp_path / "out" / "phase_segment_1.png").stat().st_size > 1000


def test_progress_always_goes_to_stderr(bag, capsys):
    assert main([str(bag), "--json", "--no-model", "--progress", "always"]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert "reading states" in captured.err and "100%" in captured.err


def test_missing_path(tmp_path, capsys):
    assert main([str(tmp_path / "nope")]) == 1
    assert error_line(capsys) == f"error: bag {tmp_path / 'nope'} does not exist"


def test_folder_that_is_not_a_bag(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    assert main([str(tmp_path)]) == 1
    assert "is not a bag" in error_line(capsys)


def test_truncated_file_suggests_recover_bag(bag, tmp_path, capsys):
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    mcap = next(cut.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    assert main([str(cut)]) == 1
    line = error_line(capsys)
    assert line.startswith("error: ") and "truncated" in line
    # the hint names the bag folder (recovering the file alone would write into the damaged bag)
    assert f"run `recover_bag {cut}`" in line


def test_bag_without_the_expected_topics(tmp_path, capsys):
    folder = tmp_path / "clock_only"
    with BagRecorder(folder, custom_data=params_custom_data(Params().as_dict(), "0.1.0")) as rec:
        rec.add_topic("/clock", CLOCK)
    assert main([str(folder)]) == 1
    line = error_line(capsys)
    assert "no topic of type bistable_sim_msgs/msg/SliderState" in line


def test_bag_of_two_nodes_is_refused(tmp_path, capsys):
    states, _ = run(Simulation(end_ns=S))
    folder = tmp_path / "two_nodes"
    with BagRecorder(folder, custom_data=params_custom_data(Params().as_dict(), "0.1.0")) as rec:
        for topic in ("/a/state", "/b/state"):
            rec.add_topic(topic, SLIDER_STATE)
            for payload, stamp in zip(encode_states(states), states["stamp_ns"], strict=True):
                rec.write(topic, payload, int(stamp))
    assert main([str(folder)]) == 1
    assert error_line(capsys) == (f"error: the bag has 2 topics of type {SLIDER_STATE} (/a/state, /b/state); "
                                  "analyze_bag analyses the recording of one node: choose it with --namespace "
                                  "(/a or /b)")


def test_bag_without_run_parameters(tmp_path, capsys):
    states, _ = run(Simulation(end_ns=S))
    folder = tmp_path / "noparams"
    with BagRecorder(folder) as rec:
        rec.add_topic("/state", SLIDER_STATE)
        for payload, stamp in zip(encode_states(states), states["stamp_ns"], strict=True):
            rec.write("/state", payload, int(stamp))
    assert main([str(folder)]) == 1
    assert "no run parameters" in error_line(capsys)


def test_empty_segment(tmp_path, capsys):
    # samples every 5 ms: none between the two commands, 1 ms apart
    actions = [Action(2_001_000_000, "belt_speed", 0.2), Action(2_002_000_000, "belt_speed", 0.3)]
    folder = tmp_path / "empty_seg"
    run_to_bag(Simulation({"sample_rate": 200.0}, actions=actions, end_ns=4 * S), folder)
    assert main([str(folder)]) == 1
    assert "segment 1 (belt_speed at t=2.001000 s) is empty" in error_line(capsys)


@pytest.mark.parametrize("argv", [["--bogus"], ["--cycles", "1"], ["--period-rtol", "nan"], []])
def test_bad_options_exit_2(bag, argv, capsys):
    assert main([str(bag), *argv] if argv else []) == 2
    assert error_line(capsys).startswith("error: ")


def test_script_is_a_thin_wrapper(bag):
    done = subprocess.run([sys.executable, str(REPO / "scripts" / "analyze_bag.py"), str(bag), "--json",
                           "--no-model"], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert len(json.loads(done.stdout)["segments"]) == 2
    bad = subprocess.run([sys.executable, str(REPO / "scripts" / "analyze_bag.py"), "/nonexistent/bag"],
                         capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode == 1 and bad.stderr.strip() == "error: bag /nonexistent/bag does not exist"


def test_closed_output_pipe_is_not_a_traceback(bag):
    read_end, write_end = os.pipe()
    os.close(read_end)  # as `analyze_bag BAG | true`: nobody reads
    try:
        done = subprocess.run([sys.executable, "-m", "bistable_sim.cli.analyze_bag", str(bag), "--no-model"],
                              stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120, check=False)
    finally:
        os.close(write_end)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr


def test_many_bags_in_parallel_one_table_one_json_and_a_broken_one(bag, tmp_path, capsys):
    folder = tmp_path / "bags"
    folder.mkdir()
    shutil.copytree(bag, folder / "first")
    shutil.copyfile(next(bag.glob("*.mcap")), folder / "second.mcap")
    (folder / "broken.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    (folder / "notes.txt").write_text("not a bag")
    assert main([str(folder)]) == 1
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [f"error: {folder / 'broken.mcap'}: {folder / 'broken.mcap'} is truncated "
                                         f"(no MCAP footer: the recording was cut off); run `recover_bag "
                                         f"{folder / 'broken.mcap'}` to rebuild a readable bag from its complete chunks"]
    rows = [line.split() for line in captured.out.splitlines()]
    assert captured.out.splitlines()[0] == "3 bags, 1 not analysed"
    assert [r[1] for r in rows if r[0].endswith(("first", "second.mcap"))] == ["0", "1", "0", "1"]

    assert main([str(folder / "first"), str(folder / "broken.mcap"), str(folder / "second.mcap"), "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert (data["n_bags"], data["n_failed"]) == (3, 1)
    first, broken, second = data["bags"]
    assert set(broken) == {"bag", "error"} and "truncated" in broken["error"]
    assert first["segments"] == second["segments"] and len(first["segments"]) == 2
    assert main([str(bag), "--json"]) == 0
    single = json.loads(capsys.readouterr().out)
    assert "bags" not in single and single["segments"] == first["segments"]


def test_many_bags_write_one_report_each(bag, tmp_path, capsys):
    assert main([str(bag), str(next(bag.glob("*.mcap"))), "--report", str(tmp_path / "out"), "--no-model"]) == 0
    out = capsys.readouterr().out
    reports = sorted(p.relative_to(tmp_path / "out") for p in (tmp_path / "out").glob("*/report.md"))
    assert reports == [Path("run") / "report.md", Path("run_0") / "report.md"]
    assert f"report: {tmp_path / 'out' / 'run' / 'report.md'}" in out
