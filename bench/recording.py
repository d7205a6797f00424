"""
Issue 15's offline recording: 4 simulated hours at 200 Hz with 11 belt-speed commands, headless.

Runs ``sim.headless.run_to_bag`` (the node's runtime and recorder, with backpressure) and
prints what the bag holds against what the run produced: states (2,880,001 expected), events,
COMMAND_APPLIED events (11), messages dropped, the segments ``analyze_bag`` finds (12) and the
wall time. Last line: a JSON object.

    .venv/bin/python bench/recording.py [--hours H]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bistable_sim.analysis.session import analyze_bag
from bistable_sim.bag import reader
from bistable_sim.core.hybrid import EventKind
from bistable_sim.sim.headless import run, run_to_bag
from bistable_sim.sim.runtime import Action, Simulation

S = 1_000_000_000
SPEEDS = [0.33, 0.5, 0.1, 0.2, 0.33, 0.5, 0.1, 0.4, 0.33, 0.25, 0.1]


def simulation(hours: float) -> Simulation:
    end = round(hours * 3600 * S)
    step = end // (len(SPEEDS) + 1)
    actions = [Action(t_ns=(k + 1) * step, name="belt_speed", value=v) for k, v in enumerate(SPEEDS)]
    return Simulation({"sample_rate": 200.0, "belt_speed": 0.1}, actions=actions, end_ns=end)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--hours", type=float, default=4.0, help="simulated hours (4)")
    options = parser.parse_args(argv)
    t0 = time.monotonic()
    produced_states, produced_events = run(simulation(options.hours))
    t_run = time.monotonic() - t0
    with tempfile.TemporaryDirectory(prefix="bench_recording_") as tmp:
        bag = Path(tmp) / "four_hours"
        t1 = time.monotonic()
        status = run_to_bag(simulation(options.hours), bag)
        t_bag = time.monotonic() - t1
        states = reader.read_states(bag)
        events, _ = reader.read_events(bag)
        t2 = time.monotonic()
        analysis = analyze_bag(bag, with_model=False)
        t_analysis = time.monotonic() - t2
    applied = events[events["kind"] == int(EventKind.COMMAND_APPLIED)]
    result = {
        "simulated_hours": options.hours,
        "states_produced": int(produced_states.size),
        "states_in_bag": int(states.size),
        "events_produced": len(produced_events),
        "events_in_bag": int(events.size),
        "command_applied_in_bag": int(applied.size),
        "messages_dropped": int(status["messages_dropped"]),
        "recording_errors": int(status["errors"]),
        "states_identical": bool(states.size == produced_states.size
                                 and np.array_equal(states["z"], produced_states["z"])),
        "segments": len(analysis.segments),
        "segments_complete": sum(seg.steady.gaps.complete for seg in analysis.segments),
        "run_wall_s": t_run,
        "run_to_bag_wall_s": t_bag,
        "analyze_wall_s": t_analysis,
    }
    print(f"{options.hours:g} h at 200 Hz, 11 commands: {result['states_in_bag']} of {result['states_produced']} "
          f"states and {result['events_in_bag']} of {result['events_produced']} events in the bag "
          f"({result['command_applied_in_bag']} COMMAND_APPLIED), {result['messages_dropped']} dropped; "
          f"analyze_bag: {result['segments']} segments, {result['segments_complete']} without holes; "
          f"run {t_run:.1f} s, run_to_bag {t_bag:.1f} s, analyze_bag {t_analysis:.1f} s")
    print(json.dumps(result, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
