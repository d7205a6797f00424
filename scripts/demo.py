"""
Live demo: the sim node runs a scenario through the paper's three belt-speed regimes, recorded and analysed.

The node (``sim_node -p scenario:=config/scenarios/demo_regimes.yaml -p exit_at_end:=true``, a
subprocess on loopback DDS in a ROS domain of its own) starts at ``V = 0.5`` inside the
unstable slip cycle around the right sink, where the motion decays to the sink; the scenario
then switches the belt speed to 0.1 (two spiral sources: stick-slip), 0.33 (source/sink:
stick-slip outside the cycle) and 0.5 (two sinks: stick-slip outside the cycles). Every switch
takes effect at its exact simulated time, so the recording, and the classification, are the
same in every run whatever the machine's load. When the scenario ends the node exits (closing
the bag), ``analyze_bag --report`` analyses it, and the script prints each segment's
classification next to the planned one and where the report is. Exit code 0 when every segment
is classified as planned and as the model predicts.

``--quick`` runs the shorter ``demo_regimes_quick.yaml`` at a higher real-time factor (for the test).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from bistable_sim.analysis.steady import EQUILIBRIUM, STICK_SLIP
from bistable_sim.cli import analyze_bag
from bistable_sim.core import orbits
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.paper.cases import PAPER_PARAMS
from bistable_sim.ros import testing
from bistable_sim.sim.scenario import Scenario, load_scenario

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "config" / "scenarios"
# Where in the unstable cycle around the right sink the run starts (fraction of its reach).
INSIDE_FRACTION = 0.2
# Wall time allowed beyond the scenario's duration / real-time factor (start-up, a loaded machine).
NODE_SLACK_S = 120.0
STOP_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class Step:
    """One segment of the plan: the belt speed, the expected attractor, what it shows."""

    V: float
    expected: str
    what: str


@dataclass(frozen=True)
class Settings:
    """The scenario file and the real-time factor of a run."""

    scenario: str
    real_time_factor: float


FULL = Settings(scenario="demo_regimes.yaml", real_time_factor=25.0)
QUICK = Settings(scenario="demo_regimes_quick.yaml", real_time_factor=50.0)
STEPS = [
    Step(0.5, EQUILIBRIUM, "start inside the unstable cycle: decays to the right sink"),
    Step(0.1, STICK_SLIP, "regime 1, two spiral sources"),
    Step(0.33, STICK_SLIP, "regime 2, left source / right sink"),
    Step(0.5, STICK_SLIP, "regime 3, two sinks (outside their cycles)"),
]


def regime(V: float) -> str:
    """Return the stability of the spirals at belt speed ``V`` (paper's parameters), e.g. ``source/sink``."""
    named = label_equilibria(find_equilibria(PAPER_PARAMS.replace(V=V)))
    kinds = [named[k].kind.split("_")[-1] for k in ("left", "right", "single") if k in named]
    return "/".join(kinds)


def plan(settings: Settings) -> tuple[Scenario, list[Step]]:
    """
    Return the scenario and its segments, checked against the model.

    The scenario's start must lie inside the unstable cycle around the right sink at V = 0.5 (at
    ``INSIDE_FRACTION`` of its reach, as its comment says) and its belt speeds be the steps'.
    """
    scenario = load_scenario(SCENARIOS / settings.scenario)
    cycle = orbits.find_slip_cycle(PAPER_PARAMS.replace(V=0.5), "right")
    if cycle is None:
        raise RuntimeError("no unstable cycle around the right sink at V = 0.5")
    z0 = cycle.equilibrium_z + INSIDE_FRACTION * (cycle.z_max - cycle.equilibrium_z)
    speeds = [scenario.values["belt_speed"], *(a.value for a in scenario.actions if a.name == "belt_speed")]
    if not math.isclose(scenario.values["z0"], z0, rel_tol=1e-9) or speeds != [s.V for s in STEPS]:
        raise RuntimeError(f"{scenario.path} does not start at z0 = {z0!r} with belt speeds "
                           f"{[s.V for s in STEPS]}: got z0 = {scenario.values['z0']!r}, {speeds}")
    return scenario, STEPS


def claim_domain() -> tuple[int, TextIO | None]:
    """
    Return ``ROS_DOMAIN_ID`` (the environment's if set, else a free one) and the lock that holds it.

    Free domains are claimed with the same lock files as the test suite (``conftest.py``).
    """
    if "ROS_DOMAIN_ID" in os.environ:
        return int(os.environ["ROS_DOMAIN_ID"]), None
    return testing.claim_domain()


def node_command(settings: Settings, bag_dir: Path) -> list[str]:
    """Return the command line that starts the sim node on the demo's scenario."""
    script = Path(sys.executable).parent / "sim_node"
    prefix = [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.ros.sim_node"]
    return [*prefix, "--ros-args", "-p", f"scenario:={SCENARIOS / settings.scenario}", "-p", "exit_at_end:=true",
            "-p", f"real_time_factor:={float(settings.real_time_factor)!r}",
            "-p", f"bag_dir:={bag_dir}", "-p", "bag_name:=bag"]


class ProgressLine:
    """One line on stderr: a bar over the scenario's duration (estimated from the wall clock), the wall time, the step."""

    def __init__(self, duration_s: float, real_time_factor: float, stream: TextIO = sys.stderr) -> None:
        self.duration_s = duration_s
        self.rtf = real_time_factor
        self.start = time.monotonic()
        self.stream = stream

    def show(self, text: str, *, done: bool = False) -> None:
        """Redraw the line."""
        wall = time.monotonic() - self.start
        fraction = 1.0 if done else min(1.0, wall * self.rtf / self.duration_s)
        width = 20
        filled = round(width * fraction)
        self.stream.write(f"\rdemo [{'#' * filled}{'.' * (width - filled)}] wall {wall:5.1f} s  {text:<40}")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        self.stream.write("\n")
        self.stream.flush()


def run_node(scenario: Scenario, settings: Settings, out: Path, progress: ProgressLine) -> Path:
    """Start the node on the scenario and wait for it to finish it and exit; return the bag folder."""
    bag_dir = out / "bags"
    if (bag_dir / "bag").exists():
        shutil.rmtree(bag_dir / "bag")
    bag_dir.mkdir(parents=True, exist_ok=True)
    limit = scenario.duration_s / settings.real_time_factor + NODE_SLACK_S
    with open(out / "node.log", "w") as log:
        node = subprocess.Popen(node_command(settings, bag_dir), stdout=log, stderr=subprocess.STDOUT,
                                env=dict(os.environ))
        try:
            deadline = time.monotonic() + limit
            while node.poll() is None:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"sim_node did not finish the scenario within {limit:.0f} s; "
                                       f"see {out / 'node.log'}")
                progress.show(f"scenario {scenario.name} ({scenario.duration_s:g} s simulated)")
                time.sleep(0.2)  # only the progress line's refresh: the run itself is on simulated time
            if node.returncode != 0:
                raise RuntimeError(f"sim_node exited with {node.returncode}; see {out / 'node.log'}")
        finally:
            if node.poll() is None:
                node.send_signal(signal.SIGINT)
                try:
                    node.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    node.kill()
                    node.wait()
    progress.show("scenario done", done=True)
    return bag_dir / "bag"


def _quiet(fn: Any, argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = fn(argv)
    return code, out.getvalue(), err.getvalue()


def analyse(bag: Path, report: Path) -> dict[str, Any]:
    """Run ``analyze_bag BAG --report REPORT --json`` and return its JSON."""
    code, out, err = _quiet(analyze_bag.main, [str(bag), "--report", str(report), "--json", "--progress", "never"])
    if code != 0:
        raise RuntimeError(f"analyze_bag failed: {err.strip()}")
    return json.loads(out)


def check(result: dict[str, Any], steps: list[Step]) -> list[dict[str, Any]]:
    """Return one row per planned segment: belt speed, regime, expected, measured, predicted, ok."""
    segments = result["segments"]
    rows = []
    for i, step in enumerate(steps):
        seg = segments[i] if i < len(segments) else None
        measured = None if seg is None else seg["attractor"]
        predicted = None if seg is None else seg["predicted_attractor"]
        V_ok = seg is not None and math.isclose(seg["belt_speed"], step.V)
        rows.append({
            "segment": i, "V": step.V, "regime": regime(step.V), "what": step.what, "expected": step.expected,
            "measured": measured, "predicted": predicted,
            "period": None if seg is None else seg["period"],
            "stick_fraction": None if seg is None else seg["stick_fraction"],
            "ok": V_ok and measured == step.expected and predicted == step.expected,
        })
    if len(segments) != len(steps):
        rows.append({"segment": len(steps), "V": None, "regime": "", "what": f"{len(segments)} segments recorded",
                     "expected": f"{len(steps)} segments", "measured": None, "predicted": None, "period": None,
                     "stick_fraction": None, "ok": False})
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the demo; return 0 when every segment is classified as planned, 1 otherwise."""
    parser = argparse.ArgumentParser(prog="demo", description=__doc__.strip().splitlines()[0])
    parser.add_argument("--out", default="demo_out", help="output folder (demo_out)")
    parser.add_argument("--quick", action="store_true", help="the shorter scenario, faster clock (for tests)")
    parser.add_argument("--json", action="store_true", help="print the per-segment rows as JSON")
    args = parser.parse_args(argv)
    settings = QUICK if args.quick else FULL
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        domain, lock = claim_domain()
    except (OSError, RuntimeError) as err:
        print(f"error: cannot start the demo in {str(out)!r}: {err}", file=sys.stderr)
        return 1
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    try:
        scenario, steps = plan(settings)
    except Exception as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    progress = ProgressLine(scenario.duration_s, settings.real_time_factor)
    try:
        bag = run_node(scenario, settings, out, progress)
        progress.show("analyze_bag --report", done=True)
        result = analyse(bag, out / "report")
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        progress.close()
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        if lock is not None:
            lock.close()
    progress.show("done", done=True)
    progress.close()
    rows = check(result, steps)
    z0 = scenario.values["z0"]
    (out / "demo.json").write_text(json.dumps({"z0": z0, "scenario": scenario.path, "settings": settings.__dict__,
                                               "rows": rows}, indent=1))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f"demo: scenario {scenario.name}: start z0 = {z0:.4f} inside the right unstable cycle at V = 0.5; "
              f"real-time factor {settings.real_time_factor:g}; bag {bag}")
        print(f"{'seg':>3} {'V':>5} {'regime':<14} {'expected':<12} {'measured':<14} {'model':<12} {'period':>8} ok")
        for r in rows:
            period = "-" if r["period"] is None else f"{r['period']:.4f}"
            print(f"{r['segment']:>3} {r['V'] if r['V'] is not None else '-':>5} {r['regime']:<14} "
                  f"{r['expected']:<12} {r['measured'] or '-':<14} {r['predicted'] or '-':<12} {period:>8} "
                  f"{'yes' if r['ok'] else 'NO'}")
        print(f"report: {out / 'report' / 'report.md'}")
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
