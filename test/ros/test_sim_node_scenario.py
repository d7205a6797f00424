"""
The node driven by a scenario gives the headless run's records, whatever the pacing.

``sim_node -p scenario:=FILE -p exit_at_end:=true`` at real_time_factor 20 (a subprocess over
real DDS) and ``run_scenario FILE`` (no ROS) must record the same SliderState and
StickSlipEvent arrays; a bad scenario stops the node before it runs, in one line.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bistable_sim.bag.reader import read_events, read_states
from bistable_sim.cli.run_scenario import main as run_scenario

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "config" / "scenarios" / "paper_regimes.yaml"


def sim_node_command() -> list[str]:
    script = Path(sys.prefix) / "bin" / "sim_node"
    return [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.ros.sim_node"]


@pytest.mark.parametrize(("factor", "executor"), [(20.0, ""), (1000.0, ""), (20.0, "single")])
def test_node_at_factor_20_records_what_the_headless_run_records(tmp_path, factor, executor):
    # at 1000x main()'s ticks come 50 ms apart (FAST_FACTOR) and each is written before it is published;
    # main() spins rclpy's EventsExecutor, or with BISTABLE_SIM_EXECUTOR=single the SingleThreadedExecutor
    args = [*sim_node_command(), "--ros-args", "-p", f"scenario:={SCENARIO}", "-p", "exit_at_end:=true",
            "-p", f"real_time_factor:={factor}", "-p", "sample_rate:=200.0", "-p", f"bag_dir:={tmp_path}",
            "-p", "bag_name:=live", "-p", "publish_clock:=false"]
    env = {**os.environ, "BISTABLE_SIM_EXECUTOR": executor}
    # 150 s simulated at 20x is 7.5 s of wall time; the bound only guards against a hang
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "scenario finished at t = 150.000000000 s" in done.stdout + done.stderr
    assert run_scenario([str(SCENARIO), "--out", str(tmp_path / "headless"), "--sample-rate", "200"]) == 0
    live, headless = read_states(tmp_path / "live"), read_states(tmp_path / "headless")
    assert len(live) == len(headless) == 150 * 200 + 1
    for name in headless.dtype.names:
        np.testing.assert_array_equal(live[name], headless[name], err_msg=name)
    live_events, live_commands = read_events(tmp_path / "live")
    events, commands = read_events(tmp_path / "headless")
    assert live_commands == commands
    for name in events.dtype.names:
        np.testing.assert_array_equal(live_events[name], events[name], err_msg=name)


def test_a_bad_scenario_stops_the_node_before_it_runs(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 10.0\nactions:\n  - {t: 5.0, belt_speed: 0.2, speed: 1}\n")
    done = subprocess.run([*sim_node_command(), "--ros-args", "-p", f"scenario:={bad}", "-p", f"bag_dir:={tmp_path}"],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1] == f"error: {bad}:3: actions[0]: unknown key 'speed' (expected t, " \
        "reset or one of belt_speed, normal_load, zeta, alpha, mu_s, mu_k, d, omega, h)"
    assert not any(tmp_path.glob("bistable_sim_*")), "nothing recorded"
