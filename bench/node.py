"""
Benchmark the sim node as users run it: a subprocess over real DDS, watched by a probe node.

Measures (1) the achieved real-time factor and the tick lateness (p50, p99) at real time with
sample_rate 500; (2) the highest real-time factor with recording on at sample_rate 200: the
capacity (real_time_factor 0, as fast as possible; also without recording, to show what
recording costs) and then a run at a set factor below it,
which counts as sustained when, after its start-up (until it first caught up), it keeps up for
20 windows of 1 s (lag under 0.1 s, nothing dropped from the bag);
(3) the command-to-effect latency (publish -> COMMAND_APPLIED event, publish -> first state
with the new belt speed) at real time; (4) the resident memory of the node over 30 minutes of
simulated time at the sustained factor; (5) next to the node's, the headless speed:
``run_scenario`` on ``config/scenarios/paper_regimes.yaml`` at sample_rate 200 (no ROS, no DDS,
the same bag), in simulated seconds per wall second (``headless_real_time_factor``, best of 3);
(6) the Foxglove live view's cost: real time at sample_rate 200 with ``foxglove_port`` set, the
achieved factor and tick lateness without a client and with a Foxglove WebSocket client
(subprotocol ``foxglove.sdk.v1``) subscribed to ``/state`` (``--foxglove-only`` runs just this).
Prints a table, and as its last line a JSON object.

    .venv/bin/python bench/node.py [--quick] [--headless-only | --node-only | --flat-out-only | --foxglove-only]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from bistable_sim.ros import testing

REPO = Path(__file__).resolve().parent.parent
SAMPLE_RATE = 200.0
STARTUP_WINDOWS = 10  # bench_sustained: the start-up ends by then, caught up or not
_lock = None


def claim_domain() -> None:
    """Use a ROS domain of our own (the test suite's lock files), DDS on loopback only."""
    global _lock
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    if "ROS_DOMAIN_ID" in os.environ:
        return
    domain, _lock = testing.claim_domain()
    os.environ["ROS_DOMAIN_ID"] = str(domain)


claim_domain()

import rclpy  # noqa: E402 - the domain must be chosen first
from bistable_sim_msgs.msg import SliderState, StickSlipEvent  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def sim_node_command() -> list[str]:
    script = Path(sys.prefix) / "bin" / "sim_node"
    return [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.ros.sim_node"]


def cpu_seconds(pid: int) -> float:
    """Return the CPU time (user + system, all threads) process ``pid`` has used so far [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


class Probe:
    """Listens to diagnostics (and optionally states and events) of the node under test."""

    def __init__(self, *, states: bool = False) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bench_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.diagnostics: list[dict[str, str]] = []
        self.events: list[tuple[int, StickSlipEvent]] = []
        self.states: list[tuple[int, float]] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, QOS)
        self.node.create_subscription(StickSlipEvent, "/events",
                                      lambda m: self.events.append((time.monotonic_ns(), m)), QOS)
        if states:
            self.node.create_subscription(SliderState, "/state",
                                          lambda m: self.states.append((time.monotonic_ns(), m.belt_speed)), QOS)
        self.command = self.node.create_publisher(Float64, "/cmd/belt_speed", QOS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        values = {kv.key: kv.value for kv in msg.status[0].values}
        values["level"] = str(msg.status[0].level[0])
        values["message"] = msg.status[0].message
        values["received_wall_s"] = str(time.monotonic())
        self.diagnostics.append(values)

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``done()``; raise after ``timeout`` seconds."""
        testing.spin_until(self.executor, done, timeout, what)

    def close(self) -> None:
        """Destroy the probe."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Run:
    """One sim_node subprocess with parameters, and a probe."""

    def __init__(self, folder: Path, name: str, *, states: bool = False, **params: object) -> None:
        args = [*sim_node_command(), "--ros-args", "--params-file", str(REPO / "config" / "default.yaml"),
                "-p", f"bag_dir:={folder}", "-p", f"bag_name:={name}"]
        for key, value in params.items():
            args += ["-p", f"{key}:={str(value).lower() if isinstance(value, bool) else value}"]
        with (folder / f"{name}.log").open("w") as log:
            self.proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, cwd=folder)
        self.probe = Probe(states=states)
        self.probe.spin_until(lambda: len(self.probe.diagnostics) >= 1, 60.0, f"diagnostics of {name}")

    def windows(self, count: int, timeout: float) -> list[dict[str, str]]:
        """Wait for the next ``count`` diagnostics windows and return them (each with the node's ``cpu_s`` on receipt)."""
        start = len(self.probe.diagnostics)
        got = start
        while got < start + count:
            self.probe.spin_until(lambda n=got: len(self.probe.diagnostics) > n, timeout,
                                  f"{count} diagnostics windows")
            for window in self.probe.diagnostics[got:]:
                window["cpu_s"] = str(cpu_seconds(self.proc.pid))
            got = len(self.probe.diagnostics)
        return self.probe.diagnostics[start:start + count]

    def stop(self) -> dict[str, str]:
        """Stop the node with SIGINT and return its last diagnostics."""
        self.proc.send_signal(signal.SIGINT)
        self.probe.spin_until(lambda: self.proc.poll() is not None, 60.0, "the node to exit")
        last = self.probe.diagnostics[-1]
        self.probe.close()
        return last


def figure(windows: list[dict[str, str]], key: str) -> np.ndarray:
    return np.array([float(w[key]) for w in windows])


def overall_factor(windows: list[dict[str, str]]) -> float:
    """Return simulated over wall time from the first to the last window (as the probe received them)."""
    sim = figure(windows, "sim_time_s")
    wall = figure(windows, "received_wall_s")
    return float((sim[-1] - sim[0]) / (wall[-1] - wall[0]))


def cpu_per_sim_s(windows: list[dict[str, str]]) -> float:
    """Return the node's CPU time per simulated second from the first to the last window [s/s]."""
    cpu, sim = figure(windows, "cpu_s"), figure(windows, "sim_time_s")
    return float((cpu[-1] - cpu[0]) / (sim[-1] - sim[0]))


def bench_real_time(folder: Path, seconds: int) -> dict[str, float]:
    run = Run(folder, "real_time", sample_rate=500.0, real_time_factor=1.0)
    try:
        run.windows(1, 30.0)  # start-up window
        windows = run.windows(seconds, seconds + 30.0)
    finally:
        run.stop()
    return {
        "real_time_achieved_rtf": overall_factor(windows),
        "real_time_tick_lateness_p50_ms": float(np.median(figure(windows, "tick_lateness_p50_ms"))),
        "real_time_tick_lateness_p99_ms": float(np.max(figure(windows, "tick_lateness_p99_ms"))),
        "real_time_tick_lateness_max_ms": float(np.max(figure(windows, "tick_lateness_max_ms"))),
        "real_time_lag_max_s": float(figure(windows, "lag_s").max()),
        "real_time_cpu_s_per_sim_s": cpu_per_sim_s(windows),
    }


def bench_capacity(folder: Path, seconds: int, *, record: bool) -> tuple[float, float]:
    """Return the factor as fast as possible at sample_rate 200 and the CPU time per simulated second."""
    run = Run(folder, f"capacity_{record}", sample_rate=200.0, real_time_factor=0.0, record=record)
    try:
        run.windows(1, 30.0)
        windows = run.windows(seconds, seconds + 30.0)
    finally:
        run.stop()
    return overall_factor(windows), cpu_per_sim_s(windows)


def bench_sustained(folder: Path, factor: float, sim_seconds: float, min_windows: int) -> dict[str, float]:
    """
    Run at ``factor`` with recording until ``sim_seconds`` of simulated time; memory on the way.

    The first windows are the start-up: the node starts behind (its first ticks are slow: the
    first publications, writes and compressions) and catches up. They end with the first window
    whose lag is 0 (at most ``STARTUP_WINDOWS``; reported as ``startup_windows`` and
    ``startup_lag_max_s``). The run then goes on for at least ``min_windows`` steady windows (1 s
    of wall time each): a high factor reaches ``sim_seconds`` in a few seconds, too short to tell
    a run that keeps pace from one catching up. The figures are the steady windows'.
    """
    run = Run(folder, f"sustained_{factor:g}", sample_rate=SAMPLE_RATE, real_time_factor=factor, record=True)
    try:
        windows: list[dict[str, str]] = []
        series: list[tuple[float, float]] = []
        startup: int | None = None
        while True:
            windows += run.windows(1, 30.0)
            sim_s = float(windows[-1]["sim_time_s"])
            series.append((round(sim_s, 1), round(rss_kib(run.proc.pid) / 1024.0, 2)))
            if startup is None and (float(windows[-1]["lag_s"]) == 0.0 or len(windows) == STARTUP_WINDOWS):
                startup = len(windows)
            if startup is not None and sim_s >= sim_seconds and len(windows) - startup >= max(2, min_windows):
                break
        rss_end = rss_kib(run.proc.pid)
    finally:
        last = run.stop()
    steady = windows[startup:]
    achieved = figure(steady, "real_time_factor_achieved")
    queued = figure(steady, "recording_messages_queued")
    return {
        "recorder_queue_max": float(queued.max()),
        "recorder_queue_last": float(queued[-1]),
        "states_in_bag": float(bag_state_count(folder / f"sustained_{factor:g}")),
        "factor": factor,
        "achieved_overall": overall_factor(steady),
        "achieved_window_min": float(achieved.min()),
        "achieved_window_max": float(achieved.max()),
        "startup_windows": startup,
        "startup_lag_max_s": float(figure(windows[:startup], "lag_s").max()),
        "steady_windows": len(steady),
        "lag_max_s": float(figure(steady, "lag_s").max()),
        "lag_last_s": float(figure(steady, "lag_s")[-1]),
        "dropped": float(last["recording_messages_dropped"]),
        "recording_errors": float(last["recording_errors"]),
        "messages_written": float(last["recording_messages_written"]),
        "sim_time_s": float(last["sim_time_s"]),
        "cpu_s_per_sim_s": cpu_per_sim_s(steady),
        "rss_first_window_mib": series[0][1],
        "rss_first_window_sim_s": series[0][0],
        "rss_at_end_mib": rss_end / 1024.0,
        "rss_series_sim_s_mib": series,
    }


def bench_latency(folder: Path, commands: int) -> dict[str, float]:
    run = Run(folder, "latency", states=True, sample_rate=200.0, real_time_factor=1.0)
    to_event: list[float] = []
    to_state: list[float] = []
    try:
        probe = run.probe
        probe.spin_until(lambda: probe.command.get_subscription_count() > 0, 30.0, "the command subscriber")
        for i in range(commands):
            value = 0.2 + 0.01 * i
            events_before, states_before = len(probe.events), len(probe.states)
            sent = time.monotonic_ns()
            probe.command.publish(Float64(data=value))
            probe.spin_until(lambda v=value, n=events_before: any(
                e.kind == StickSlipEvent.KIND_COMMAND_APPLIED and e.value == v for _, e in probe.events[n:]),
                10.0, "the COMMAND_APPLIED event")
            applied = next(t for t, e in probe.events[events_before:] if e.value == value)
            probe.spin_until(lambda v=value, n=states_before: any(s == v for _, s in probe.states[n:]),
                             10.0, "a state with the new belt speed")
            seen = next(t for t, s in probe.states[states_before:] if s == value)
            to_event.append((applied - sent) / 1e6)
            to_state.append((seen - sent) / 1e6)
    finally:
        run.stop()
    return {
        "command_to_event_p50_ms": float(np.median(to_event)),
        "command_to_event_max_ms": float(np.max(to_event)),
        "command_to_state_p50_ms": float(np.median(to_state)),
        "command_to_state_max_ms": float(np.max(to_state)),
    }


def bench_flat_out_recording(folder: Path, sim_seconds: float, kill_after_sim_s: float) -> dict[str, object]:
    """
    Issue 15: real_time_factor 0 with recording. The node runs as fast as the recorder keeps up.

    Figures: the achieved factor, messages dropped (must be 0), states published vs states in
    the bag, RSS over the run; then a second run killed with SIGKILL under the same load and
    recovered with recover_bag: the simulated time it holds against the newest ``/clock`` the
    probe had received before the kill (a lower bound of the node's time at the kill).
    """
    from rosgraph_msgs.msg import Clock

    from bistable_sim.bag import reader
    from bistable_sim.bag.recover import recover_bag

    run = Run(folder, "flat_out", sample_rate=SAMPLE_RATE, real_time_factor=0.0, record=True)
    windows: list[dict[str, str]] = []
    series: list[tuple[float, float]] = []
    try:
        while True:
            windows += run.windows(1, 60.0)
            sim_s = float(windows[-1]["sim_time_s"])
            series.append((round(sim_s, 1), round(rss_kib(run.proc.pid) / 1024.0, 2)))
            if sim_s >= sim_seconds and len(windows) >= 3:
                break
    finally:
        last = run.stop()
    from bistable_sim.bag import reader as bag_reader

    bag_states = bag_reader.read_states(folder / "flat_out")
    in_bag = int(bag_states.size)
    stamps = bag_states["stamp_ns"]
    # Every sample of the grid from 0 to the last one recorded (the node ran on after its last
    # diagnostics until SIGINT, so that window's states_published is a lower bound).
    grid_expected = int(stamps[-1] // round(1e9 / SAMPLE_RATE)) + 1 if in_bag else 0
    published = int(last["states_published"])
    rss = [mib for _, mib in series[1:]] or [series[0][1]]
    result: dict[str, object] = {
        "flat_out_achieved_factor": overall_factor(windows),
        "flat_out_sim_time_s": float(last["sim_time_s"]),
        "flat_out_dropped": int(last["recording_messages_dropped"]),
        "flat_out_recording_errors": int(last["recording_errors"]),
        "flat_out_states_published": published,
        "flat_out_states_in_bag": in_bag,
        "flat_out_states_on_the_grid_to_the_last": grid_expected,
        "flat_out_bag_contiguous": bool(in_bag and np.all(np.diff(stamps) == round(1e9 / SAMPLE_RATE))),
        "flat_out_messages_written": int(last["recording_messages_written"]),
        "flat_out_rss_min_mib": min(rss),
        "flat_out_rss_max_mib": max(rss),
        "flat_out_rss_series_sim_s_mib": series,
    }

    killed = Run(folder, "flat_out_killed", sample_rate=SAMPLE_RATE, real_time_factor=0.0, record=True)
    clock: list[int] = []
    killed.probe.node.create_subscription(
        Clock, "/clock", lambda m: clock.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec), QOS)
    try:
        killed.probe.spin_until(lambda: bool(clock) and clock[-1] >= kill_after_sim_s * 1e9, 300.0,
                                f"{kill_after_sim_s} s of simulated time")
        for _ in range(20):  # the newest clock before the kill
            killed.probe.executor.spin_once(timeout_sec=0.0)
        seen_ns = max(clock)
        killed.proc.send_signal(signal.SIGKILL)
        killed.proc.wait(timeout=60)
    finally:
        killed.probe.close()
    recovered = recover_bag(folder / "flat_out_killed", folder / "flat_out_killed_recovered")
    states = reader.read_states(recovered.dst)
    last_state_ns = int(states["stamp_ns"][-1]) if states.size else 0
    result.update({
        "kill_clock_seen_s": seen_ns / 1e9,
        "kill_recovered_states": int(states.size),
        "kill_recovered_last_state_s": last_state_ns / 1e9,
        "kill_lost_sim_s_vs_clock_seen": max(0.0, (seen_ns - last_state_ns) / 1e9),
        "kill_recovered_contiguous": bool(states.size == 0 or np.all(np.diff(states["stamp_ns"]) > 0)),
    })
    return result


def bag_state_count(bag: Path) -> int:
    """Return the number of SliderState messages that ``metadata.yaml`` of a closed bag counts."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return sum(t["message_count"] for t in info["topics_with_message_count"]
               if t["topic_metadata"]["type"] == "bistable_sim_msgs/msg/SliderState")


def highest_sustained(folder: Path, capacity: float, sim_seconds: float, min_windows: int) -> tuple[float, dict, list]:
    """
    Return the highest factor that keeps up (``keeps_up``), its run, and every ``(factor, kept up, figures)`` tried.

    From 0.8 times the capacity (rounded down to tens) upwards by 10 % while runs keep up, or
    downwards by 10 % until one does.
    """
    factor = max(1.0, float(int(0.8 * capacity / 10) * 10) or 0.8 * capacity)
    tried: list[tuple[float, bool]] = []
    best: tuple[float, dict] | None = None
    while True:
        run = bench_sustained(folder, factor, sim_seconds, min_windows)
        tried.append((factor, keeps_up(run), {key: run[key] for key in (
            "achieved_overall", "lag_max_s", "recorder_queue_max", "dropped", "recording_errors")}))
        if tried[-1][1]:
            best = (factor, run)
            if any(not ok for _, ok, _ in tried):
                break
            factor = float(int(factor * 1.1 / 10) * 10)
        elif best is not None or factor <= 10:
            break
        else:
            factor = float(int(factor * 0.9))
    factor, run = best if best is not None else (factor, run)
    return factor, run, tried


def keeps_up(run: dict[str, float]) -> bool:
    """
    Tell whether a run kept pace with nothing lost from the bag and the recorder keeping up.

    The simulation within 2 % of the factor with lag under 0.1 s; the recorder's backlog never
    above 0.1 s of messages (what a SIGKILL may lose; a growing backlog is also growing memory);
    no message dropped, no recording error.
    """
    backlog_limit = 0.1 * run["factor"] * SAMPLE_RATE
    return (not run["dropped"] and not run["recording_errors"]
            and run["recorder_queue_max"] <= backlog_limit
            and run["lag_max_s"] < 0.1 and run["achieved_overall"] >= 0.98 * run["factor"])


def bench_foxglove(folder: Path, seconds: int) -> dict[str, float]:
    """Real time at sample_rate 200 with the live view on: without a client, then with one subscribed to /state."""
    results: dict[str, float] = {}
    for client in (False, True):
        port = testing.free_port()
        run = Run(folder, f"foxglove_{client}", sample_rate=SAMPLE_RATE, real_time_factor=1.0, foxglove_port=port)
        viewer = testing.FoxgloveSubscriber(port, "/state") if client else None
        try:
            if viewer is not None:
                viewer.start()
                if not viewer.subscribed.wait(60.0) or viewer.error is not None:
                    raise RuntimeError(f"the Foxglove client did not subscribe to /state: {viewer.error}")
            run.windows(1, 30.0)
            start_frames = len(viewer.frames) if viewer else 0
            windows = run.windows(seconds, seconds + 30.0)
            frames = (len(viewer.frames) - start_frames) if viewer else 0
        finally:
            if viewer is not None:
                viewer.stop.set()
            run.stop()
        key = "with_client" if client else "no_client"
        results[f"foxglove_{key}_achieved_rtf"] = overall_factor(windows)
        results[f"foxglove_{key}_tick_lateness_p50_ms"] = float(np.median(figure(windows, "tick_lateness_p50_ms")))
        results[f"foxglove_{key}_tick_lateness_p99_ms"] = float(np.max(figure(windows, "tick_lateness_p99_ms")))
        if client:
            results["foxglove_client_states_per_s"] = frames / seconds
    return results


def print_flat_out(flat: dict[str, object]) -> None:
    """Print the flat-out recording figures as one line each."""
    print(f"real_time_factor 0 with recording: achieved {flat['flat_out_achieved_factor']:.1f}x over "
          f"{flat['flat_out_sim_time_s']:.0f} s simulated, {flat['flat_out_dropped']} dropped, "
          f"{flat['flat_out_states_in_bag']} states in the bag, of {flat['flat_out_states_on_the_grid_to_the_last']} "
          f"on the grid up to its last (contiguous: {flat['flat_out_bag_contiguous']}; >= "
          f"{flat['flat_out_states_published']} published at the last diagnostics), "
          f"RSS {flat['flat_out_rss_min_mib']:.1f}-{flat['flat_out_rss_max_mib']:.1f} MiB", flush=True)
    print(f"SIGKILL at >= {flat['kill_clock_seen_s']:.3f} s simulated (newest /clock seen): recovered "
          f"{flat['kill_recovered_states']} states up to {flat['kill_recovered_last_state_s']:.3f} s, "
          f"lost {flat['kill_lost_sim_s_vs_clock_seen']:.3f} s", flush=True)


def bench_headless(folder: Path, repeats: int = 3) -> dict[str, float]:
    """Run ``run_scenario`` on the paper-regimes scenario at sample_rate 200 as a subprocess; best of ``repeats``."""
    scenario = REPO / "config" / "scenarios" / "paper_regimes.yaml"
    script = Path(sys.executable).parent / "run_scenario"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "bistable_sim.cli.run_scenario"]
    factors, walls = [], []
    for k in range(repeats):
        done = subprocess.run([*command, str(scenario), "--out", str(folder / f"headless_{k}"), "--sample-rate",
                               str(SAMPLE_RATE), "--json"], capture_output=True, text=True, timeout=600, check=True)
        summary = json.loads(done.stdout)
        factors.append(summary["real_time_factor"])
        walls.append(summary["wall_s"])
    return {"headless_real_time_factor": max(factors), "headless_real_time_factor_runs": factors,
            "headless_wall_s_best": min(walls), "headless_simulated_s": summary["simulated_s"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter windows and 2 minutes of simulated time")
    parser.add_argument("--flat-out-only", action="store_true",
                        help="only the issue-15 run: real_time_factor 0 with recording, then SIGKILL and recover_bag")
    parser.add_argument("--headless-only", action="store_true", help="only the headless run_scenario figure")
    parser.add_argument("--node-only", action="store_true",
                        help="only the node's real-time, capacity, sustained and latency figures")
    parser.add_argument("--foxglove-only", action="store_true", help="only the Foxglove live-view figures")
    options = parser.parse_args(argv)
    if options.flat_out_only:
        with tempfile.TemporaryDirectory(prefix="bench_node_") as tmp:
            flat = bench_flat_out_recording(Path(tmp), 600.0 if options.quick else 3600.0, 120.0)
        print_flat_out(flat)
        print(json.dumps(flat, sort_keys=True))
        return 0
    window_s = 4 if options.quick else 10
    sim_seconds = 120.0 if options.quick else 1800.0
    results: dict[str, object] = {"cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="bench_node_") as tmp:
        t0 = time.monotonic()
        run_parts(options, Path(tmp), results, window_s, sim_seconds)
        results["bench_wall_s"] = time.monotonic() - t0
    print(json.dumps(results, sort_keys=True))
    return 0


def run_parts(
    options: argparse.Namespace, folder: Path, results: dict[str, object], window_s: float, sim_seconds: float
) -> None:
    """Run the parts of the benchmark that ``options`` select, adding their figures to ``results``."""
    if options.foxglove_only:
        results.update(bench_foxglove(folder, window_s))
        print_foxglove(results)
        return
    if not options.node_only:
        results.update(bench_headless(folder))
        print(f"headless (run_scenario paper_regimes, sample_rate 200): {results['headless_real_time_factor']:.1f} "
              f"simulated s per wall s (best of 3: "
              f"{', '.join(f'{f:.1f}' for f in results['headless_real_time_factor_runs'])})", flush=True)
    if options.headless_only:
        return
    results.update(bench_real_time(folder, window_s))
    print(f"real time, sample_rate 500: achieved factor {results['real_time_achieved_rtf']:.4f}, tick lateness "
          f"p50 {results['real_time_tick_lateness_p50_ms']:.2f} ms, p99 "
          f"{results['real_time_tick_lateness_p99_ms']:.2f} ms, CPU {results['real_time_cpu_s_per_sim_s'] * 1e3:.1f} ms "
          f"per simulated s", flush=True)
    capacity, capacity_cpu = bench_capacity(folder, window_s, record=True)
    results["capacity_rtf_sample_rate_200_recording"] = capacity
    results["capacity_cpu_s_per_sim_s_recording"] = capacity_cpu
    bare, bare_cpu = bench_capacity(folder, window_s, record=False)
    results["capacity_rtf_sample_rate_200_no_recording"] = bare
    results["capacity_cpu_s_per_sim_s_no_recording"] = bare_cpu
    print(f"as fast as possible, sample_rate 200: factor {capacity:.1f} recording ({capacity_cpu * 1e3:.3f} ms CPU "
          f"per simulated s), {bare:.1f} not recording ({bare_cpu * 1e3:.3f} ms)", flush=True)
    factor, sustained, tried = highest_sustained(folder, capacity, sim_seconds, 2 * window_s)
    results["sustained_rtf_sample_rate_200_recording"] = factor
    results["sustained_factors_tried"] = tried
    results["sustained_run"] = sustained
    series = sustained["rss_series_sim_s_mib"]
    results["rss_after_10min_sim_mib"] = next((mib for sim_s, mib in series if sim_s >= 600.0), None)
    results["rss_growth_mib"] = sustained["rss_at_end_mib"] - sustained["rss_first_window_mib"]
    print(f"sustained factor {factor:g} (achieved {sustained['achieved_overall']:.2f}, lag max "
          f"{sustained['lag_max_s']:.3f} s over {sustained['steady_windows']} windows of 1 s after a start-up of "
          f"{sustained['startup_windows']} (lag max {sustained['startup_lag_max_s']:.3f} s), {sustained['dropped']:g} dropped, "
          f"{sustained['states_in_bag']:g} states in the bag, recorder backlog max "
          f"{sustained['recorder_queue_max']:g}, CPU {sustained['cpu_s_per_sim_s'] * 1e3:.3f} ms per simulated s); RSS {sustained['rss_first_window_mib']:.1f} MiB at "
          f"{sustained['rss_first_window_sim_s']:.0f} s simulated, {sustained['rss_at_end_mib']:.1f} MiB at {sustained['sim_time_s']:.0f} s", flush=True)
    results.update(bench_latency(folder, 10 if options.quick else 20))
    print(f"command to event p50 {results['command_to_event_p50_ms']:.1f} ms (max "
          f"{results['command_to_event_max_ms']:.1f}), to state p50 {results['command_to_state_p50_ms']:.1f} ms "
          f"(max {results['command_to_state_max_ms']:.1f})", flush=True)
    if options.node_only:
        return
    flat = bench_flat_out_recording(folder, 600.0 if options.quick else 3600.0, 120.0)
    results.update(flat)
    print_flat_out(flat)
    results.update(bench_foxglove(folder, window_s))
    print_foxglove(results)


def print_foxglove(results: dict[str, object]) -> None:
    """Print the Foxglove figures: factor and lateness without and with a client."""
    print(f"Foxglove live view, real time, sample_rate 200: factor {results['foxglove_no_client_achieved_rtf']:.4f} "
          f"(lateness p50 {results['foxglove_no_client_tick_lateness_p50_ms']:.2f} ms, p99 "
          f"{results['foxglove_no_client_tick_lateness_p99_ms']:.2f} ms) without a client, "
          f"{results['foxglove_with_client_achieved_rtf']:.4f} (p50 {results['foxglove_with_client_tick_lateness_p50_ms']:.2f}"
          f" ms, p99 {results['foxglove_with_client_tick_lateness_p99_ms']:.2f} ms) with one receiving "
          f"{results['foxglove_client_states_per_s']:.0f} states/s", flush=True)


if __name__ == "__main__":
    sys.exit(main())
