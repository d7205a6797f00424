"""
CPU time per atlas point of ``core.batch.find_attractors`` (the atlas's attractor stage), and where it goes.

The blocks are those of ``bistable_atlas run`` on the issue's map (V in [0.05, 2.0] x n in
[0.2, 4.0], 256 x 256, alpha = 3, zeta = 0.01): ``spread``, 8 x 8 points spread over the map (the
block of ``bench/atlas.py``'s per-part profile), and ``contiguous``, one 16 x 16 task of the full
map's chunking. Each block's equilibria and slip cycles are computed once by
``atlas.block.compute_block``; then ``find_attractors`` runs on its 3 starts per point exactly as the
atlas calls it (``workers=1``, ``cycles=`` passed in), in this process, alternately

* ``compiled``: today's path (the orbits found measured by ``batch_kernel.measure_orbits``),
* ``python_orbits``: the orbits measured by ``orbits.stick_slip_orbit`` instead (the path before
  ``measure_orbits``, with its Floquet multiplier),

``--repeat`` times each; CPU seconds (``time.process_time``, meaningful under load) per point,
the median and the best, and the CPU per part of the compiled path. Both paths must give the same
arrays (``identical``). The 1-minute load average is printed with the figures. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import Counter

import numpy as np

from bistable_sim.atlas import block
from bistable_sim.core import batch, batch_kernel
from bistable_sim.core.params import Params

V_AXIS = np.linspace(0.05, 2.0, 256)
N_AXIS = np.linspace(0.2, 4.0, 256)
BASE = Params(alpha=3.0, zeta=0.01)
BLOCKS = {
    "spread": (V_AXIS[4::32], N_AXIS[4::32]),
    "contiguous": (V_AXIS[96:112], N_AXIS[64:80]),
}


def block_inputs(V: np.ndarray, n: np.ndarray) -> tuple[list[Params], np.ndarray, dict]:
    """Return the ``(params, starts, cycles)`` the atlas passes to ``find_attractors`` for the block ``V`` x ``n``."""
    captured = {}
    original = batch.find_attractors

    def capture(params, starts, **kwargs):
        captured.update(params=list(params), starts=np.array(starts), cycles=kwargs.get("cycles"))
        return original(params, starts, **kwargs)

    vv, nn = np.meshgrid(V, n, indexing="ij")
    batch.find_attractors = capture
    try:
        block.compute_block({"V": vv.ravel(), "n": nn.ravel()}, BASE)
    finally:
        batch.find_attractors = original
    return captured["params"], captured["starts"], captured["cycles"]


def _python_orbits(onset_zs, sets, prms, wss, wes, wns):
    """``measure_orbits`` handing every orbit to ``orbits.stick_slip_orbit`` (``core.batch``'s fallback)."""
    G = onset_zs.shape[0]
    return (np.full((G, batch_kernel.N_FIGURES), np.nan), np.full(G, batch_kernel.ORBIT_FALLBACK, dtype=np.int8),
            np.zeros(G, dtype=bool), np.zeros(G, dtype=bool), np.full(G, -1, dtype=np.int64))


def run_once(inputs: tuple, mode: str, parts: Counter | None = None) -> tuple[float, batch.BatchResult]:
    """Return the CPU seconds of one ``find_attractors`` call in ``mode`` and its result."""
    params, starts, cycles = inputs
    real = batch_kernel.measure_orbits
    wrapped: list[tuple[object, str, object]] = []
    if mode == "python_orbits":
        batch_kernel.measure_orbits = _python_orbits
    if parts is not None:
        for module, name in ((batch, "_block_arrays"), (batch, "_classify"),
                             (batch_kernel, "measure_orbits")):
            original = getattr(module, name)

            def timed(*args, _original=original, _name=name, **kwargs):
                start = time.process_time()
                try:
                    return _original(*args, **kwargs)
                finally:
                    parts[_name] += time.process_time() - start

            wrapped.append((module, name, original))
            setattr(module, name, timed)
    batch._cached_sinks.cache_clear()
    try:
        start = time.process_time()
        result = batch.find_attractors(params, starts, workers=1, cycles=cycles)
        cpu = time.process_time() - start
    finally:
        for module, name, original in reversed(wrapped):
            setattr(module, name, original)
        batch_kernel.measure_orbits = real
    return cpu, result


def same(a: batch.BatchResult, b: batch.BatchResult) -> bool:
    return all(np.array_equal(x, getattr(b, name), equal_nan=x.dtype.kind == "f") for name, x in a.as_dict().items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each path per block (alternating)")
    args = parser.parse_args(argv)
    batch.warm_up()
    out: dict = {"grid": "V=0.05:2.0:256 n=0.2:4.0:256, alpha=3, zeta=0.01", "starts_per_point": len(block.STARTS),
                 "load_average_before": os.getloadavg()[0], "blocks": {}}
    for label, (V, n) in BLOCKS.items():
        inputs = block_inputs(V, n)
        k = len(inputs[0]) // len(block.STARTS)
        cpu: dict[str, list[float]] = {"compiled": [], "python_orbits": []}
        results = {}
        run_once(inputs, "compiled")  # first call of this block's shapes
        for _ in range(args.repeat):
            for mode in cpu:
                seconds, results[mode] = run_once(inputs, mode)
                cpu[mode].append(seconds)
        parts: Counter[str] = Counter()
        run_once(inputs, "compiled", parts)
        res = results["compiled"]
        figures = {
            "points": k,
            "identical": same(results["compiled"], results["python_orbits"]),
            "attractors": {"stick_slip_orbit": int(np.count_nonzero(res.attractor == 2)),
                           "equilibrium": int(np.count_nonzero(res.attractor == 1)),
                           "not_converged": int(np.count_nonzero(res.attractor == 0))},
            "load_average": os.getloadavg()[0],
        }
        for mode, values in cpu.items():
            figures[f"ms_per_point_{mode}_median"] = 1e3 * statistics.median(values) / k
            figures[f"ms_per_point_{mode}_best"] = 1e3 * min(values) / k
        figures["ms_per_point_parts_compiled"] = {name: 1e3 * s / k for name, s in parts.items()}
        out["blocks"][label] = figures
        print(f"{label} block, {k} points x {len(block.STARTS)} starts (load {figures['load_average']:.2f}): "
              f"find_attractors {figures['ms_per_point_compiled_median']:.3f} ms CPU/point "
              f"(best {figures['ms_per_point_compiled_best']:.3f}), with the orbits measured by "
              f"orbits.stick_slip_orbit {figures['ms_per_point_python_orbits_median']:.3f} "
              f"(best {figures['ms_per_point_python_orbits_best']:.3f}); identical: {figures['identical']}")
        for name, ms in figures["ms_per_point_parts_compiled"].items():
            print(f"    {name:<16} {ms:.3f} ms/point")
    out["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
