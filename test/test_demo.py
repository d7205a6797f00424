"""
The live demo end to end: ``scripts/demo.py --quick`` as a subprocess (real node, real DDS, bag, analysis).

It must classify the start inside the unstable cycle as the sink and the three belt-speed
regimes as stick-slip, as the model predicts, and write the report. The node runs the
scenario ``demo_regimes_quick.yaml``: every belt-speed switch at its exact simulated time,
so the outcome does not depend on the machine's load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bistable_sim.bag.reader import read_events
from bistable_sim.core.hybrid import EventKind

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.slow
@pytest.mark.ros
def test_demo_classifies_the_regimes(tmp_path):
    out = tmp_path / "demo_out"
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "demo.py"), "--quick", "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=150, env=env, cwd=REPO,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = json.loads(proc.stdout)
    assert [(r["V"], r["measured"]) for r in rows] == [
        (0.5, "equilibrium"), (0.1, "stick_slip_orbit"), (0.33, "stick_slip_orbit"), (0.5, "stick_slip_orbit"),
    ]
    assert [r["regime"] for r in rows] == ["sink/sink", "source/source", "source/sink", "sink/sink"]
    assert all(r["predicted"] == r["measured"] for r in rows)
    # the stick-slip period shortens as the belt speeds up
    periods = [r["period"] for r in rows[1:]]
    assert periods[0] > periods[1] > periods[2] > 0.0
    report = out / "report" / "report.md"
    assert report.is_file() and report.stat().st_size > 0
    assert "demo [" in proc.stderr  # the progress line
    assert (out / "bags" / "bag" / "metadata.yaml").is_file()
    events, _ = read_events(out / "bags" / "bag")
    applied = events[events["kind"] == EventKind.COMMAND_APPLIED]
    assert applied["stamp_ns"].tolist() == [150_000_000_000, 175_000_000_000, 200_000_000_000]
    assert applied["value"].tolist() == [0.1, 0.33, 0.5]


@pytest.mark.ros
def test_demo_output_folder_that_cannot_be_made_is_a_one_line_error(tmp_path):
    taken = tmp_path / "a_file"
    taken.write_text("")
    proc = subprocess.run([sys.executable, str(REPO / "scripts" / "demo.py"), "--out", str(taken)],
                          capture_output=True, text=True, timeout=60, cwd=REPO)
    assert proc.returncode == 1
    assert proc.stderr.startswith(f"error: cannot start the demo in '{taken}'") and proc.stderr.count("\n") == 1
