"""run_scenario: a scenario headless into a bag, byte-identical run to run; one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from bistable_sim.bag.reader import read_events, read_metadata, read_states
from bistable_sim.cli.run_scenario import main

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "config" / "scenarios" / "paper_regimes.yaml"


def raw_payloads(folder: Path, topic: str) -> list[bytes]:
    with Reader(folder) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [bytes(raw) for _, _, raw in reader.messages(connections=connections)]


def test_two_runs_write_byte_identical_states(tmp_path, capsys):
    assert main([str(PAPER), "--out", str(tmp_path / "a"), "--sample-rate", "50"]) == 0
    out = capsys.readouterr()
    assert out.out.startswith("run_scenario: paper_regimes: 150 s simulated in ") and out.err == ""
    assert main([str(PAPER), "--out", str(tmp_path / "b"), "--sample-rate", "50", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["simulated_s"] == 150.0 and summary["topics"]["/state"] == 150 * 50 + 1
    a, b = raw_payloads(tmp_path / "a", "/state"), raw_payloads(tmp_path / "b", "/state")
    assert len(a) == 7501 and a == b
    assert raw_payloads(tmp_path / "a", "/events") == raw_payloads(tmp_path / "b", "/events")
    states = read_states(tmp_path / "a")
    assert states["stamp_ns"][-1] == 150_000_000_000
    _, commands = read_events(tmp_path / "a")
    assert commands.count("belt_speed") == 2 and commands.count("normal_load") == 1
    meta = read_metadata(tmp_path / "a")
    assert meta["params"]["sample_rate"] == 50.0 and meta["custom_data"]["bistable_sim.scenario"] == PAPER.name


@pytest.mark.parametrize(("argv", "code", "start"), [
    (["nope.yaml", "--out", "x"], 1, "error: cannot read scenario 'nope.yaml'"),
    ([str(PAPER), "--out", "x", "--sample-rate", "0"], 1, "error: sample_rate must be finite and in (0, 10000], got 0.0"),
    ([str(PAPER)], 2, "error: the following arguments are required: --out"),
])
def test_bad_input_is_one_line(tmp_path, capsys, argv, code, start):
    assert main(argv) == code
    err = capsys.readouterr().err
    assert err.startswith(start) and err.count("\n") == 1


def test_an_existing_bag_is_not_overwritten(tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("keep")
    assert main([str(PAPER), "--out", str(tmp_path / "taken")]) == 1
    assert capsys.readouterr().err.startswith("error: cannot write the bag")
    assert (tmp_path / "taken" / "file").read_text() == "keep"


def test_a_bad_scenario_names_its_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 10.0\nactions:\n  - {t: 20.0, belt_speed: 0.2}\n")
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 1
    assert capsys.readouterr().err == (f"error: {bad}:3: actions[0]: t must be finite and in [0, duration = 10] s, "
                                       "got 20.0\n")
    assert not (tmp_path / "out").exists()
