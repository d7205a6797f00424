"""
Benchmark of the bag path: decode rates and ``analyze_bag`` on one hour of simulated time.

Writes (with ``core.hybrid`` and ``bag.recorder``, as the node records) a bag of one hour of
simulated time at ``sample_rate`` 200 Hz: the paper's belt speeds 0.1, 0.33 and 0.5, twenty
minutes each. Then measures, on that bag, the SliderState decode rate of the fast path
(``read_states(fast=True)``) and of rosbags (``fast=False``) in messages per second, and the
wall time and peak resident memory of ``analyze_bag BAG --json`` and of ``analyze_bag BAG
--report DIR`` run as subprocesses. Then converts the bag to rosbag2 sqlite3 storage with
``rosbags-convert`` and measures both decode rates on that copy too (the fast path reads the
sqlite3 blobs itself). Targets: fast path at least 10x rosbags; analyze_bag under 30 s and under
1 GiB. The last line printed is a JSON object with the figures.

    .venv/bin/python bench/bag.py [--minutes-per-speed 20] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bistable_sim.bag.reader import read_states
from bistable_sim.sim.headless import run_to_bag
from bistable_sim.sim.runtime import Action, Simulation

SAMPLE_RATE = 200.0
SPEEDS = (0.1, 0.33, 0.5)
GIB = 1024**3


def write_bag(folder: Path, minutes_per_speed: float) -> dict:
    """Simulate the three belt speeds for ``minutes_per_speed`` each and record them into ``folder``; return its figures."""
    duration = 60.0 * minutes_per_speed
    step_ns = round(duration * 1e9)
    actions = [Action((i + 1) * step_ns, "belt_speed", v) for i, v in enumerate(SPEEDS[1:])]
    sim = Simulation({"belt_speed": SPEEDS[0], "sample_rate": SAMPLE_RATE, "z0": 3.2, "z_dot0": 0.0},
                     actions=actions, end_ns=step_ns * len(SPEEDS))
    t0 = time.perf_counter()
    status = run_to_bag(sim, folder)
    t2 = time.perf_counter()
    size = sum(f.stat().st_size for f in folder.iterdir())
    topics = status["topics"]
    return {"simulated_s": duration * len(SPEEDS), "states": topics["/state"], "events": topics["/events"],
            "simulate_write_wall_s": t2 - t0, "bytes": size}


def decode_rate(folder: Path, fast: bool, repeats: int) -> tuple[float, np.ndarray]:
    """Return the best of ``repeats`` SliderState decode rates [messages/s] of one path, and its array."""
    best = float("inf")
    rows = np.empty(0)
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows = read_states(folder, fast=fast)
        best = min(best, time.perf_counter() - t0)
    return rows.size / best, rows


def run_measured(argv: list[str]) -> dict:
    """Run ``argv`` as a child; return its wall time, peak RSS (os.wait4 rusage) and exit code."""
    t0 = time.perf_counter()
    with open(os.devnull, "wb") as sink:
        proc = subprocess.Popen(argv, stdout=sink, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode() if proc.stderr else ""
    proc.stderr.close()
    return {"wall_s": wall, "peak_rss_bytes": usage.ru_maxrss * 1024, "exit_code": os.waitstatus_to_exitcode(status),
            "stderr_tail": err.strip().splitlines()[-1:] if err.strip() else []}


def main() -> int:
    """Write the bag, time analyze_bag and both decode paths, print the figures; the last line is JSON."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes-per-speed", type=float, default=20.0,
                        help="simulated minutes at each of the three belt speeds (default 20: one hour)")
    parser.add_argument("--keep", metavar="DIR", help="write the bag and report into DIR and keep them")
    parser.add_argument("--write-only", metavar="BAG", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.write_only:
        print(json.dumps(write_bag(Path(args.write_only), args.minutes_per_speed)))
        return 0
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_bag_"))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / "hour"
    for old in (bag, work / "report"):
        if old.exists():
            shutil.rmtree(old)
    try:
        # The bag is written, and analyze_bag measured, in child processes while this one is
        # still small: a forked child inherits its parent's peak RSS as its own starting peak.
        written = subprocess.run([sys.executable, __file__, "--write-only", str(bag), "--minutes-per-speed",
                                  str(args.minutes_per_speed)], capture_output=True, text=True, check=True)
        info = json.loads(written.stdout.strip().splitlines()[-1])
        print(f"bag: {info['states']} states, {info['events']} events, {info['simulated_s']:.0f} s simulated, "
              f"{info['bytes'] / 1e6:.1f} MB (simulated and written headless in "
              f"{info['simulate_write_wall_s']:.1f} s)", flush=True)
        cli = [sys.executable, "-m", "bistable_sim.cli.analyze_bag", str(bag)]
        plain = run_measured([*cli, "--json", "--progress", "never"])
        print(f"analyze_bag --json: {plain['wall_s']:.1f} s, peak {plain['peak_rss_bytes'] / 2**20:.0f} MiB, "
              f"exit {plain['exit_code']} (targets < 30 s, < 1024 MiB)", flush=True)
        report = run_measured([*cli, "--report", str(work / "report"), "--progress", "never"])
        print(f"analyze_bag --report: {report['wall_s']:.1f} s, peak {report['peak_rss_bytes'] / 2**20:.0f} MiB, "
              f"exit {report['exit_code']}", flush=True)
        fast_rate, fast_rows = decode_rate(bag, True, 3)
        print(f"fast path: {fast_rate:,.0f} messages/s", flush=True)
        slow_rate, slow_rows = decode_rate(bag, False, 1)
        print(f"rosbags:   {slow_rate:,.0f} messages/s", flush=True)
        identical = bool(np.array_equal(fast_rows, slow_rows))
        print(f"speed-up {fast_rate / slow_rate:.1f}x (target >= 10x); results identical: {identical}", flush=True)
        sqlite = work / "hour_sqlite3"
        if sqlite.exists():
            shutil.rmtree(sqlite)
        subprocess.run([str(Path(sys.executable).with_name("rosbags-convert")), "--src", str(bag), "--dst",
                        str(sqlite), "--dst-storage", "sqlite3"], check=True, capture_output=True)
        sqlite_fast, sqlite_fast_rows = decode_rate(sqlite, True, 3)
        sqlite_slow, sqlite_slow_rows = decode_rate(sqlite, False, 1)
        sqlite_identical = bool(np.array_equal(sqlite_fast_rows, sqlite_slow_rows)
                                and np.array_equal(sqlite_fast_rows, fast_rows))
        print(f"sqlite3 copy: fast path {sqlite_fast:,.0f} messages/s, rosbags {sqlite_slow:,.0f} messages/s "
              f"({sqlite_fast / sqlite_slow:.1f}x); identical to each other and to the MCAP bag: {sqlite_identical}",
              flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    figures = {
        **{f"bag_{k}": v for k, v in info.items()},
        "fast_path_msgs_per_s": fast_rate, "rosbags_msgs_per_s": slow_rate, "speedup": fast_rate / slow_rate,
        "fast_equals_rosbags": identical,
        "sqlite3_fast_path_msgs_per_s": sqlite_fast, "sqlite3_rosbags_msgs_per_s": sqlite_slow,
        "sqlite3_equals_mcap": sqlite_identical,
        "analyze_wall_s": plain["wall_s"], "analyze_peak_rss_bytes": plain["peak_rss_bytes"],
        "analyze_exit_code": plain["exit_code"],
        "analyze_report_wall_s": report["wall_s"], "analyze_report_peak_rss_bytes": report["peak_rss_bytes"],
        "analyze_report_exit_code": report["exit_code"],
        "targets_met": bool(fast_rate >= 10 * slow_rate and plain["wall_s"] < 30.0
                            and plain["peak_rss_bytes"] < GIB and plain["exit_code"] == 0),
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
