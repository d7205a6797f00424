"""
Time ``Simulation.advance_to`` per call as the sim node calls it at high real-time factors, in CPU time.

A run built from the parameter defaults (``config/default.yaml``'s values) at ``--sample-rate``,
advanced in steps of ``--step-s`` simulated seconds (57.5 s: the node's tick at 1150x; the
default step ends inside a block, so each call joins the lookahead of the call before, as the
node's do), each output then encoded as the node does (``encode_output`` with the run's payloads,
and ``pieces()``). Outputs are held for two calls, as the node holds a tick's output while
the next is computed. Per call, best of ``--repeats`` rounds of ``--calls`` calls:
``time.thread_time`` of ``advance_to`` and of ``encode_output`` + ``pieces``, states and events
handed out, and minor page faults in ``advance_to``. The last line is a JSON object with the
figures and the load average.

    .venv/bin/python bench/advance.py [--step-s 57.5123] [--sample-rate 200] [--calls 200] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from collections.abc import Sequence

from bistable_sim.sim.records import encode_output
from bistable_sim.sim.runtime import Simulation
from bistable_sim.sim.timeline import NS_PER_S


def one_round(step_ns: int, sample_rate: float, calls: int) -> dict[str, float]:
    """Run ``calls`` calls after a first one; return the per-call figures."""
    sim = Simulation({"sample_rate": sample_rate})
    sim.advance_to(step_ns)
    held: list[object] = []
    advance = encode = 0.0
    states = events = faults = 0
    for i in range(2, calls + 2):
        f0 = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
        t0 = time.thread_time()
        out = sim.advance_to(i * step_ns)
        t1 = time.thread_time()
        faults += resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - f0
        encoded = encode_output(out.states, out.events, out.payloads, out.size)
        encoded.pieces()
        t2 = time.thread_time()
        held = [*held[-1:], (out, encoded)]
        advance += t1 - t0
        encode += t2 - t1
        states += len(out.states)
        events += len(out.events)
    return {"advance_to_ms": 1e3 * advance / calls, "encode_output_pieces_ms": 1e3 * encode / calls,
            "states": states / calls, "events": events / calls, "minor_faults": faults / calls}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--step-s", type=float, default=57.5123, help="simulated seconds per call")
    parser.add_argument("--sample-rate", type=float, default=200.0, help="state samples per simulated second")
    parser.add_argument("--calls", type=int, default=200, help="calls per round")
    parser.add_argument("--repeats", type=int, default=3, help="rounds (the best is reported)")
    options = parser.parse_args(argv)
    step_ns = round(options.step_s * NS_PER_S)
    rounds = [one_round(step_ns, options.sample_rate, options.calls) for _ in range(options.repeats)]
    best = min(rounds, key=lambda r: r["advance_to_ms"])
    print(f"advance_to {best['advance_to_ms']:.3f} ms per call of {options.step_s} simulated s "
          f"({best['states']:.0f} states, {best['events']:.1f} events), encode_output + pieces "
          f"{best['encode_output_pieces_ms']:.3f} ms, {best['minor_faults']:.1f} minor faults per call "
          f"(best of {options.repeats} x {options.calls} calls)")
    print(json.dumps({**{k: round(v, 4) for k, v in best.items()}, "step_s": options.step_s,
                      "sample_rate": options.sample_rate, "calls": options.calls, "repeats": options.repeats,
                      "load_average_1min": os.getloadavg()[0]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
