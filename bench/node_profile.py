"""
Profile the sim node's CPU where users run it: ``sim_node.main()`` in this process, for a while.

Runs ``sim_node.main`` (the real loop: ``run_due_tick``, ``executor.spin_once``, the 2 ms sleep)
with ``config/default.yaml`` and the given parameters for ``--seconds`` of wall time, then stops it
with SIGINT as a user would. Reports the CPU time of each thread of the process (``/proc``; the
Fast DDS threads, the recorder's, the main loop's) per simulated second and per tick, and with
``--cprofile`` the main thread's functions (cProfile inflates what it measures: use its shares,
and the CPU figures of a run without it). Last line JSON.

    .venv/bin/python bench/node_profile.py [--seconds 20] [--split] [--cprofile] [-p sample_rate:=500.0 ...]

``--split`` adds the main thread's CPU in ``spin_once``, the tick and its parts; every run prints
the tick lateness (as the node counts it) and where its p99 tail comes from (late start, slow publication,
after a flush or diagnostics, the spin_once before it overrunning its timeout).
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import io
import json
import os
import pstats
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

from bistable_sim.ros import testing

REPO = Path(__file__).resolve().parent.parent
# A ROS domain of our own (the test suite's lock files), DDS on loopback only, as bench/node.py.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
if "ROS_DOMAIN_ID" not in os.environ:
    _domain, _lock = testing.claim_domain()
    os.environ["ROS_DOMAIN_ID"] = str(_domain)

from bistable_sim.ros import sim_node  # noqa: E402 - the domain must be chosen first


def thread_cpu() -> dict[str, float]:
    """Return the CPU time [s] (user + system) of each thread of this process, by name (Python's, else comm:tid)."""
    out: dict[str, float] = collections.defaultdict(float)
    tick = os.sysconf("SC_CLK_TCK")
    names = {t.native_id: t.name for t in threading.enumerate()}
    for task in Path("/proc/self/task").iterdir():
        try:
            tid = int(task.name)
            name = names.get(tid) or f"{(task / 'comm').read_text().strip()}:{tid}"
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[name] += (int(fields[11]) + int(fields[12])) / tick
    return dict(out)


def wrap_executor(wrap: object) -> None:
    """Have main()'s executor made through ``wrap(executor)`` (sim_node._executor, or SingleThreadedExecutor before it)."""
    make = getattr(sim_node, "_executor", None)
    if make is None:  # a sim_node of before the EventsExecutor: main() makes a SingleThreadedExecutor
        make = sim_node.SingleThreadedExecutor
        sim_node.SingleThreadedExecutor = lambda: wrap(make())
    else:
        sim_node._executor = lambda: wrap(make())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="wall time the node runs [s]")
    parser.add_argument("--warm", type=float, default=3.0, help="wall time before measuring starts [s]")
    parser.add_argument("--cprofile", action="store_true", help="profile the main thread with cProfile")
    parser.add_argument("--split", action="store_true",
                        help="the main thread's CPU in spin_once, the tick and its parts (thread_time around each)")
    parser.add_argument("--top", type=int, default=40, help="functions listed (by internal time)")
    parser.add_argument("-p", dest="params", action="append", default=[], help="NAME:=VALUE, a node parameter")
    options = parser.parse_args(argv)
    params = {"sample_rate": "500.0", "real_time_factor": "1.0"}
    for item in options.params:
        key, _, value = item.partition(":=")
        params[key] = value
    with tempfile.TemporaryDirectory(prefix="node_profile_") as tmp:
        args = ["sim_node", "--ros-args", "--params-file", str(REPO / "config" / "default.yaml"),
                "-p", f"bag_dir:={tmp}", "-p", "bag_name:=profile"]
        for key, value in params.items():
            args += ["-p", f"{key}:={value}"]
        marks: dict[str, object] = {}
        profile = cProfile.Profile(time.thread_time) if options.cprofile else None
        original_init = sim_node.SimNode.__init__

        def init(self: sim_node.SimNode, *a: object, **k: object) -> None:
            original_init(self, *a, **k)
            marks["node"] = self

        sim_node.SimNode.__init__ = init  # type: ignore[method-assign]

        def driver() -> None:
            while "node" not in marks:
                time.sleep(0.05)
            time.sleep(options.warm)
            node = marks["node"]
            marks["start"] = (time.monotonic(), time.process_time(), thread_cpu(), node.sim.t_ns, node.ticks)
            marks["profiling"] = True
            time.sleep(options.seconds)
            marks["end"] = (time.monotonic(), time.process_time(), thread_cpu(), node.sim.t_ns, node.ticks)
            marks["profiling"] = False
            os.kill(os.getpid(), signal.SIGINT)

        if profile is not None:
            # cProfile profiles the thread that enables it: enable it in the main thread from the
            # tick (run_due_tick is called by main()'s loop) once the driver says so.
            original_tick = sim_node.SimNode.run_due_tick
            state = {"on": False}

            def run_due_tick(self: sim_node.SimNode) -> float:
                if marks.get("profiling") and not state["on"]:
                    state["on"] = True
                    profile.enable()
                elif not marks.get("profiling") and state["on"]:
                    state["on"] = False
                    profile.disable()
                return original_tick(self)

            sim_node.SimNode.run_due_tick = run_due_tick  # type: ignore[method-assign]
        split: dict[str, list[float]] = {}
        if options.split:
            from bistable_sim.bag.recorder import BagRecorder
            from bistable_sim.sim.records import EncodedOutput  # noqa: F401
            from bistable_sim.sim.runtime import Simulation

            def timed(owner: type, name: str, label: str) -> None:
                inner = getattr(owner, name)
                cell = split.setdefault(label, [0.0, 0])

                def wrapper(*a: object, **k: object) -> object:
                    if not marks.get("profiling"):
                        return inner(*a, **k)
                    t0 = time.thread_time()
                    try:
                        return inner(*a, **k)
                    finally:
                        cell[0] += time.thread_time() - t0
                        cell[1] += 1

                setattr(owner, name, wrapper)

            cell = split.setdefault("executor.spin_once", [0.0, 0])

            def timed_executor(made: object) -> object:
                inner = made.spin_once

                class Timed:
                    def __getattr__(self, name: str) -> object:
                        return getattr(made, name)

                    def spin_once(self, timeout_sec: float | None = None) -> None:
                        if not marks.get("profiling"):
                            return inner(timeout_sec=timeout_sec)
                        t0 = time.thread_time()
                        try:
                            return inner(timeout_sec=timeout_sec)
                        finally:
                            cell[0] += time.thread_time() - t0
                            cell[1] += 1

                return Timed()

            wrap_executor(timed_executor)
            timed(sim_node.SimNode, "_on_tick", "SimNode._on_tick")
            timed(sim_node.SimNode, "_on_diagnostics", "  SimNode._on_diagnostics")
            timed(BagRecorder, "write_queued", "  BagRecorder.write_queued")
            timed(Simulation, "advance_to", "  Simulation.advance_to")
            timed(sim_node.SimNode, "_send", "  SimNode._send")
            timed(sim_node, "encode_output", "  encode_output")
            timed(sim_node.SimNode, "_record_encoded", "  SimNode._record_encoded")
        # The tail: per tick, how late it started (from its deadline), how long to its publication,
        # what happened in it (a flush, diagnostics) and how long the spin_once before it overran.
        ticks_seen: list[tuple[float, float, float, bool, bool, float]] = []
        last_spin = [0.0]
        overruns: list[float] = []
        original_run_due_tick = sim_node.SimNode.run_due_tick

        def run_due_tick(self: sim_node.SimNode) -> float:
            deadline = self._next_tick_ns
            before = self.ticks
            flushed = self._recorder._flushed if self._recorder is not None else 0
            diag = self._diag_wall_ns
            start = time.monotonic_ns()
            wait = original_run_due_tick(self)
            if marks.get("profiling") and self.ticks != before and self._pacer.window.ticks:
                late = self._lateness[-1] / 1e6 if self._lateness else 0.0
                ticks_seen.append((late, (start - deadline) / 1e6, (self._sent_wall_ns - start) / 1e6,
                                   self._recorder is not None and self._recorder._flushed != flushed,
                                   self._diag_wall_ns != diag, last_spin[0]))
            return wait

        def overrun_executor(made: object) -> object:
            inner = made.spin_once

            class Overrun:
                def __getattr__(self, name: str) -> object:
                    return getattr(made, name)

                def spin_once(self, timeout_sec: float | None = None) -> None:
                    t0 = time.monotonic()
                    try:
                        return inner(timeout_sec=timeout_sec)
                    finally:
                        last_spin[0] = (time.monotonic() - t0 - (timeout_sec or 0.0)) * 1e3
                        if marks.get("profiling"):
                            overruns.append(last_spin[0])

            return Overrun()

        sim_node.SimNode.run_due_tick = run_due_tick  # type: ignore[method-assign]
        wrap_executor(overrun_executor)
        thread = threading.Thread(target=driver, daemon=True)
        thread.start()
        sim_node.main(args)
        if profile is not None:
            profile.disable()
        wall0, _, cpu0, sim0, ticks0 = marks["start"]
        wall1, _, cpu1, sim1, ticks1 = marks["end"]
    sim_s = (sim1 - sim0) / 1e9
    ticks = ticks1 - ticks0
    per_thread = {name: cpu1.get(name, 0.0) - cpu0.get(name, 0.0) for name in cpu1}
    total = sum(per_thread.values())
    print(f"{wall1 - wall0:.1f} s wall, {sim_s:.2f} s simulated, {ticks} ticks; load {os.getloadavg()}")
    print(f"process CPU {total * 1e3 / sim_s:.1f} ms per simulated s ({total * 1e3 / max(ticks, 1):.3f} ms per tick)")
    for name, cpu in sorted(per_thread.items(), key=lambda kv: -kv[1]):
        if cpu > 0:
            print(f"  {name:24s} {cpu * 1e3 / sim_s:8.1f} ms per simulated s")
    tail: dict[str, float] = {}
    if ticks_seen:
        import numpy as np

        late = np.array([t[0] for t in ticks_seen])
        p99 = float(np.percentile(late, 99))
        worst = [t for t in ticks_seen if t[0] >= p99]
        tail = {"lateness_p50_ms": float(np.median(late)), "lateness_p99_ms": p99, "lateness_max_ms": float(late.max()),
                "tail_ticks": len(worst), "tail_start_delay_mean_ms": float(np.mean([t[1] for t in worst])),
                "tail_to_publication_mean_ms": float(np.mean([t[2] for t in worst])),
                "tail_after_flush_tick": sum(1 for i, t in enumerate(ticks_seen) if t[0] >= p99 and i
                                             and ticks_seen[i - 1][3]),
                "tail_with_diagnostics_before": sum(1 for i, t in enumerate(ticks_seen) if t[0] >= p99 and i
                                                    and ticks_seen[i - 1][4]),
                "tail_spin_overrun_mean_ms": float(np.mean([t[5] for t in worst])),
                "all_start_delay_p99_ms": float(np.percentile([t[1] for t in ticks_seen], 99)),
                "all_to_publication_p99_ms": float(np.percentile([t[2] for t in ticks_seen], 99)),
                "flush_ticks": sum(1 for t in ticks_seen if t[3]),
                "spin_overrun_p50_ms": float(np.median(overruns)) if overruns else 0.0,
                "spin_overrun_p99_ms": float(np.percentile(overruns, 99)) if overruns else 0.0,
                "spin_overrun_max_ms": float(np.max(overruns)) if overruns else 0.0,
                "spin_overruns_over_1ms": sum(1 for o in overruns if o > 1.0), "spins": len(overruns)}
        print("lateness (ms) p50 {lateness_p50_ms:.3f} p99 {lateness_p99_ms:.3f} max {lateness_max_ms:.3f}; the "
              "{tail_ticks} ticks at or above p99: started {tail_start_delay_mean_ms:.3f} ms after their deadline, "
              "published {tail_to_publication_mean_ms:.3f} ms after starting (mean), {tail_after_flush_tick} right "
              "after a flushing tick, {tail_with_diagnostics_before} right after diagnostics, spin_once before "
              "them overran {tail_spin_overrun_mean_ms:.3f} ms; all ticks: start delay p99 "
              "{all_start_delay_p99_ms:.3f} ms, to publication p99 {all_to_publication_p99_ms:.3f} ms; spin_once "
              "overran its timeout by p50 {spin_overrun_p50_ms:.3f} p99 {spin_overrun_p99_ms:.3f} max "
              "{spin_overrun_max_ms:.3f} ms, {spin_overruns_over_1ms} of {spins} by more than 1 ms".format(**tail))
    for label, (cpu, calls) in split.items():
        print(f"  {label:32s} {cpu * 1e3 / sim_s:8.1f} ms per simulated s, {calls} calls, "
              f"{cpu * 1e6 / max(calls, 1):7.1f} us per call")
    if profile is not None:
        stream = io.StringIO()
        stats = pstats.Stats(profile, stream=stream)
        stats.sort_stats("tottime").print_stats(options.top)
        stats.sort_stats("cumulative").print_stats(options.top)
        print(stream.getvalue())
    print(json.dumps({
        "load_average_1min": os.getloadavg()[0], "sim_s": sim_s, "ticks": ticks, "wall_s": wall1 - wall0,
        "cpu_ms_per_sim_s": total * 1e3 / sim_s, "cpu_ms_per_tick": total * 1e3 / max(ticks, 1),
        "threads_ms_per_sim_s": {k: v * 1e3 / sim_s for k, v in per_thread.items() if v > 0},
        "params": params, "tail": tail, "split_ms_per_sim_s": {k.strip(): v[0] * 1e3 / sim_s for k, v in split.items()},
    }, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
