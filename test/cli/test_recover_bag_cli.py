"""Tests of the recover_bag command: exit codes, per-topic counts, JSON, and the entry point."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bistable_sim.bag import cdr, reader, schemas
from bistable_sim.bag.recorder import BagRecorder
from bistable_sim.cli.recover_bag import main

REPO = Path(__file__).resolve().parents[2]
N = 4000


@pytest.fixture
def killed_bag(tmp_path):
    """Record a bag, then cut its MCAP file in the middle and drop metadata.yaml, as SIGKILL would."""
    folder = tmp_path / "run"
    states = np.zeros(N, dtype=cdr.STATE_DTYPE)
    states["z"] = np.arange(N)
    store = schemas.typestore()
    float64 = store.types[schemas.FLOAT64]
    with BagRecorder(folder) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        rec.add_topic("/cmd/belt_speed", schemas.FLOAT64)
        for i, payload in enumerate(cdr.encode_states(states)):
            rec.write("/state", payload, i)
            if i % 100 == 0:
                rec.write(
                    "/cmd/belt_speed", bytes(store.serialize_cdr(float64(data=1.0), schemas.FLOAT64)), i
                )
    mcap = folder / "run_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: int(mcap.stat().st_size * 0.6)])
    (folder / "metadata.yaml").unlink()
    return folder


def test_text_output_lists_topics(killed_bag, capsys):
    assert main([str(killed_bag)]) == 0
    out = capsys.readouterr().out
    states = reader.read_states(killed_bag.parent / "run_recovered")
    cmds = len(reader.read_topic(killed_bag.parent / "run_recovered", "/cmd/belt_speed"))
    assert 0 < states.size < N
    assert (
        out.splitlines()[0]
        == f"recovered {states.size + cmds} messages into {killed_bag.parent / 'run_recovered'}"
    )
    lines = {line.split()[0]: int(line.split()[1]) for line in out.splitlines()[1:3]}
    assert lines == {"/state": states.size, "/cmd/belt_speed": cmds}
    assert "cut off at byte" in out


def test_json_output(killed_bag, tmp_path, capsys):
    assert main([str(killed_bag), "--output", str(tmp_path / "out"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["dst"] == str(tmp_path / "out")
    assert data["topics"]["/state"] == reader.read_states(tmp_path / "out").size
    assert data["messages"] == sum(data["topics"].values())
    assert data["files"][0]["complete"] is False and data["bytes_lost"] > 0


def test_bad_input_exits_1(tmp_path, killed_bag, capsys):
    assert main([str(tmp_path / "missing")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: bag ") and "does not exist" in err and "Traceback" not in err
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("x")
    assert main([str(killed_bag), "-o", str(tmp_path / "taken")]) == 1
    assert "already exists" in capsys.readouterr().err


def test_bad_options_exit_2(capsys):
    assert main([]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    assert main(["a", "--bogus"]) == 2
    assert "unrecognized arguments" in capsys.readouterr().err


def test_entry_point_runs_as_a_process(killed_bag):
    done = subprocess.run(
        [sys.executable, "-m", "bistable_sim.cli.recover_bag", str(killed_bag), "--json"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["topics"]["/state"] > 0
