"""
Live demo: run the sim node through the paper's three belt-speed regimes, record, analyse.

The node (``sim_node``, a subprocess on loopback DDS in a ROS domain of its own) starts at
``V = 0.5`` from ``z0`` inside the unstable slip cycle around the right sink (the cycle from
``core.orbits.find_slip_cycle``), where the motion decays to the sink. Commands then switch the
belt speed to 0.1 (two spiral sources: stick-slip), 0.33 (source/sink: stick-slip outside the
cycle) and 0.5 (two sinks: stick-slip outside the cycles), each held for a fixed stretch of
simulated time read from the node's clock (``send_command resume`` answers with it). Then SIGINT
closes the bag, ``analyze_bag --report`` analyses it, and the script prints each segment's
classification next to the planned one and where the report is. Exit code 0 when every segment
is classified as planned and as the model predicts.

``--quick`` runs shorter segments at a higher real-time factor (for the test).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from bistable_sim.cli import analyze_bag
from bistable_sim.core import orbits
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.paper.cases import PAPER_PARAMS
from bistable_sim.ros import send_command, testing

# Where in the unstable cycle around the right sink the run starts (fraction of its reach).
INSIDE_FRACTION = 0.2
NODE_START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class Step:
    """One segment of the plan: the belt speed, how long it runs [s simulated], the expected attractor."""

    V: float
    duration_s: float
    expected: str
    what: str


@dataclass(frozen=True)
class Settings:
    """Real-time factor, sample rate and segment lengths of a run."""

    real_time_factor: float
    sample_rate: float
    inside_s: float
    regime_s: float


FULL = Settings(real_time_factor=25.0, sample_rate=100.0, inside_s=170.0, regime_s=40.0)
QUICK = Settings(real_time_factor=50.0, sample_rate=100.0, inside_s=150.0, regime_s=25.0)


def regime(V: float) -> str:
    """Return the stability of the spirals at belt speed ``V`` (paper's parameters), e.g. ``source/sink``."""
    named = label_equilibria(find_equilibria(PAPER_PARAMS.replace(V=V)))
    kinds = [named[k].kind.split("_")[-1] for k in ("left", "right", "single") if k in named]
    return "/".join(kinds)


def plan(settings: Settings) -> tuple[float, list[Step]]:
    """Return the start position ``z0`` (inside the right cycle at V = 0.5) and the segments."""
    cycle = orbits.find_slip_cycle(PAPER_PARAMS.replace(V=0.5), "right")
    if cycle is None:
        raise RuntimeError("no unstable cycle around the right sink at V = 0.5")
    z0 = cycle["equilibrium_z"] + INSIDE_FRACTION * (cycle["z_max"] - cycle["equilibrium_z"])
    steps = [
        Step(0.5, settings.inside_s, "equilibrium", "start inside the unstable cycle: decays to the right sink"),
        Step(0.1, settings.regime_s, "stick_slip", "regime 1, two spiral sources"),
        Step(0.33, settings.regime_s, "stick_slip", "regime 2, left source / right sink"),
        Step(0.5, settings.regime_s, "stick_slip", "regime 3, two sinks (outside their cycles)"),
    ]
    return z0, steps


def claim_domain() -> tuple[int, TextIO | None]:
    """
    Return ``ROS_DOMAIN_ID`` (the environment's if set, else a free one) and the lock that holds it.

    Free domains are claimed with the same lock files as the test suite (``conftest.py``).
    """
    if "ROS_DOMAIN_ID" in os.environ:
        return int(os.environ["ROS_DOMAIN_ID"]), None
    return testing.claim_domain()


def node_command(z0: float, settings: Settings, bag_dir: Path) -> list[str]:
    """Return the command line that starts the sim node with the demo's parameters."""
    script = Path(sys.executable).parent / "sim_node"
    prefix = [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.ros.sim_node"]
    p = PAPER_PARAMS
    values = {
        "zeta": p.zeta, "alpha": p.alpha, "normal_load": p.n, "belt_speed": 0.5, "z0": z0, "z_dot0": 0.0,
        "real_time_factor": settings.real_time_factor, "sample_rate": settings.sample_rate,
    }
    args = [arg for name, value in values.items() for arg in ("-p", f"{name}:={float(value)!r}")]
    return [*prefix, "--ros-args", *args, "-p", f"bag_dir:={bag_dir}", "-p", "bag_name:=bag"]


def _quiet(fn: Any, argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = fn(argv)
    return code, out.getvalue(), err.getvalue()


def sim_time(timeout: float) -> float:
    """Return the node's simulated time [s], asked with ``send_command resume`` (a no-op while running)."""
    code, out, err = _quiet(send_command.main, ["--timeout", str(timeout), "resume"])
    match = re.search(r"at t=([0-9.eE+-]+) s", out)
    if code != 0 or match is None:
        raise RuntimeError(f"could not read the node's clock: {(err or out).strip()}")
    return float(match.group(1))


def command(V: float) -> float:
    """Set the belt speed, wait for the node to confirm it (``send_command belt-speed``); return when [s simulated]."""
    code, out, err = _quiet(send_command.main, ["--timeout", "20", "belt-speed", repr(float(V))])
    match = re.search(r"applied at t = ([0-9.eE+-]+) s", out)
    if code != 0 or match is None:
        raise RuntimeError(f"belt-speed {V} failed: {(err or out).strip()}")
    return float(match.group(1))


class ProgressLine:
    """One line on stderr: a bar over the planned segments, the simulated time, the wall time, the step."""

    def __init__(self, segments: int, stream: TextIO = sys.stderr) -> None:
        self.segments = segments
        self.start = time.monotonic()
        self.stream = stream
        self.t_sim = 0.0
        self.fraction = 0.0

    def show(self, text: str, t_sim: float | None = None, *, fraction: float | None = None) -> None:
        """Redraw the line; ``fraction`` of the plan done and ``t_sim`` keep their last values when None."""
        self.t_sim = self.t_sim if t_sim is None else t_sim
        self.fraction = self.fraction if fraction is None else min(1.0, fraction)
        sim = f" sim t {self.t_sim:6.1f} s"
        width = 20
        filled = round(width * self.fraction)
        self.stream.write(f"\rdemo [{'#' * filled}{'.' * (width - filled)}]{sim} wall "
                          f"{time.monotonic() - self.start:5.1f} s  {text:<52}")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        self.stream.write("\n")
        self.stream.flush()


def wait_until(t_start: float, duration: float, rtf: float, progress: ProgressLine, label: str,
               done: int) -> float:
    """Wait until the node's clock reaches ``t_start + duration`` [s simulated]; return the time read last."""
    t_target = t_start + duration

    def share(t: float) -> float:
        return (done + min(1.0, max(0.0, (t - t_start) / duration))) / progress.segments

    t = sim_time(NODE_START_TIMEOUT_S)
    while t < t_target:
        progress.show(label, t, fraction=share(t))
        # the node runs rtf simulated seconds per wall second; look again at most 1 s later
        time.sleep(min(1.0, max(0.05, (t_target - t) / rtf)))
        t = sim_time(10.0)
    progress.show(label, t, fraction=share(t))
    return t


def run_node(z0: float, steps: list[Step], settings: Settings, out: Path, progress: ProgressLine) -> Path:
    """Start the node, drive it through ``steps``, stop it; return the bag folder."""
    bag_dir = out / "bags"
    if (bag_dir / "bag").exists():
        shutil.rmtree(bag_dir / "bag")
    bag_dir.mkdir(parents=True, exist_ok=True)
    log = open(out / "node.log", "w")
    env = dict(os.environ)
    node = subprocess.Popen(node_command(z0, settings, bag_dir), stdout=log, stderr=subprocess.STDOUT, env=env)
    try:
        progress.show("starting the node")
        for i, step in enumerate(steps):
            t_start = 0.0
            if i > 0:
                progress.show(f"belt speed -> {step.V:g}")
                t_start = command(step.V)
            wait_until(t_start, step.duration_s, settings.real_time_factor, progress,
                       f"segment {i + 1}/{len(steps)}: V = {step.V:g}, {step.what[:24]}", i)
        progress.show("stopping the node (SIGINT)")
        node.send_signal(signal.SIGINT)
        code = node.wait(timeout=STOP_TIMEOUT_S)
        if code != 0:
            raise RuntimeError(f"sim_node exited with {code}; see {out / 'node.log'}")
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()
        log.close()
    return bag_dir / "bag"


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
    parser.add_argument("--quick", action="store_true", help="shorter segments, faster clock (for tests)")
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
    z0, steps = plan(settings)
    progress = ProgressLine(len(steps))
    try:
        bag = run_node(z0, steps, settings, out, progress)
        progress.show("analyze_bag --report")
        result = analyse(bag, out / "report")
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        progress.close()
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        if lock is not None:
            lock.close()
    progress.show("done")
    progress.close()
    rows = check(result, steps)
    (out / "demo.json").write_text(json.dumps({"z0": z0, "settings": settings.__dict__, "rows": rows}, indent=1))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f"demo: start z0 = {z0:.4f} inside the right unstable cycle at V = 0.5; real-time factor "
              f"{settings.real_time_factor:g}; bag {bag}")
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
