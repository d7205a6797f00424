"""Issue 15 item 7: every console script with stdout closed or full, and bad ROS arguments: one line, no traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from bistable_sim.bag import cdr, schemas
from bistable_sim.bag.recorder import BagRecorder

BIN = Path(sys.executable).parent
SCRIPTS = ["sim_node", "send_command", "bistable_model", "analyze_bag", "recover_bag", "reproduce_paper", "bistable_atlas",
           "run_scenario"]


def _run(args: list[str], stdout: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """Run a console script with stdout closed (``>&-``) or on /dev/full."""
    redirect = {"closed": ">&-", "full": ">/dev/full"}[stdout]
    command = " ".join(f"'{a}'" for a in args) + f" {redirect}"
    return subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path, env={**os.environ, "ROS_LOG_DIR": str(tmp_path / "log")})


def _assert_one_line_error(done: subprocess.CompletedProcess[str], rc: int = 1) -> None:
    assert done.returncode == rc, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bags") / "tiny"
    with BagRecorder(folder) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        for payload in cdr.encode_states(__import__("numpy").zeros(10, dtype=cdr.STATE_DTYPE)):
            rec.write("/state", payload, 1)
    return folder


@pytest.mark.parametrize("stdout", ["closed", "full"])
@pytest.mark.parametrize("script", SCRIPTS)
def test_help_with_unwritable_stdout(script, stdout, tmp_path):
    done = _run([str(BIN / script), "--help"], stdout, tmp_path)
    _assert_one_line_error(done)
    assert "cannot write to stdout" in done.stderr


@pytest.mark.parametrize("stdout", ["closed", "full"])
@pytest.mark.parametrize("args", [["bistable_model", "equilibria", "--json"], ["bistable_model", "fnet"],
                                  ["recover_bag", "BAG", "-o", "OUT", "--json"], ["recover_bag", "BAG", "-o", "OUT"]],
                         ids=lambda a: "-".join(a))
def test_real_output_with_unwritable_stdout(args, stdout, tmp_path, bag):
    args = [str(BIN / args[0])] + [str(bag) if a == "BAG" else str(tmp_path / "out") if a == "OUT" else a
                                   for a in args[1:]]
    done = _run(args, stdout, tmp_path)
    _assert_one_line_error(done)


def test_broken_pipe_is_quiet(tmp_path):
    done = subprocess.run(["bash", "-c", f"'{BIN / 'bistable_model'}' sweep --param V --start 0.05 --stop 1 --num 3000 --json | head -c 10"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert "Traceback" not in done.stderr and done.stderr == "", done.stderr


@pytest.mark.parametrize(("ros_args", "needle"), [
    (["--ros-args", "--params-file", "/nonexistent.yaml"], "/nonexistent.yaml"),
    (["--ros-args", "--bogus"], "unknown ROS arguments: --bogus"),
    (["--ros-args", "--params-file", "BADYAML"], "bad.yaml"),
])
def test_sim_node_bad_ros_arguments(ros_args, needle, tmp_path):
    (tmp_path / "bad.yaml").write_text("x: [\n")
    args = [str(BIN / "sim_node")] + [str(tmp_path / "bad.yaml") if a == "BADYAML" else a for a in ros_args]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120, cwd=tmp_path,
                          env={**os.environ, "ROS_LOG_DIR": str(tmp_path / "log")})
    _assert_one_line_error(done, rc=2)
    assert needle in done.stderr and ", at /" not in done.stderr
    assert not (tmp_path / "bags").exists()
