"""
Benchmark: a 512 x 512 basin map at V = 0.5 (n = 1, alpha = 3, zeta = 0.01) with the batch kernel.

``core.basins.basin_map`` (``core.batch.find_attractors``: compiled, ``prange`` over all cores)
classifies every start of the grid z in [-4.5, 5.5], z_dot in [-1.6, 0.5] (the paper's Fig. 7
window, the one of the previous measurement); the previous engine (``basins.classify_start`` on
the pure-Python integrator, the method the map used before the kernel) classifies a random
sample of 1,000 of the same starts. ``agreement`` is the fraction of sampled starts with the same
label (must be 1.0); ``speedup_vs_reference`` compares CPU time per start (all threads of the
map, all worker processes of the reference: the machine is shared, and CPU time is what a loaded
machine does not inflate much), the reference's attractors located once up front and its workers
started before the clock. The compile (or cache load)
is done before the clock starts and reported apart. The last line printed is a JSON
object. ``--size`` and ``--sample`` shrink the run for a quick look.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time

import numpy as np

from bistable_sim.core import basins, batch, hybrid
from bistable_sim.core.params import Params

PARAMS = Params(V=0.5, n=1.0, alpha=3.0, zeta=0.01)
Z_RANGE = (-4.5, 5.5)
Z_DOT_RANGE = (-1.6, 0.5)


def _reference_labels(args: tuple[basins.BasinContext, np.ndarray]) -> tuple[list[int], float]:
    ctx, starts = args
    t0 = time.process_time()
    labels = [basins.classify_start(ctx, float(z), float(v), reference=True) for z, v in starts]
    return labels, time.process_time() - t0


def _ready(_: int) -> int:
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--sample", type=int, default=1000)
    args = parser.parse_args(argv)
    p = PARAMS
    cores = os.cpu_count() or 1
    t0 = time.perf_counter()
    hybrid.warm_up()
    batch.warm_up()
    warm = time.perf_counter() - t0
    print(f"kernel compiled or loaded from cache in {warm:.2f} s; {cores} cores; load average {os.getloadavg()}")

    z = np.linspace(*Z_RANGE, args.size)
    z_dot = np.linspace(*Z_DOT_RANGE, args.size)
    basins.basin_map(p, z[:2], z_dot[:2])  # the per-parameter set-up (orbit, sinks, cycles) is not timed twice
    t0, c0 = time.perf_counter(), time.process_time()
    labels = basins.basin_map(p, z, z_dot)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = labels.size
    shares = {int(k): float(np.mean(labels == k)) for k in np.unique(labels)}
    print(f"{args.size}x{args.size} map: {seconds:.2f} s wall, {n / seconds:,.0f} starts/s; shares {shares}")

    rng = np.random.default_rng(20261215)
    pick = rng.choice(n, size=min(args.sample, n), replace=False)
    rows, cols = np.divmod(pick, args.size)
    starts = np.column_stack([z[cols], z_dot[rows]])
    chunks = np.array_split(starts, cores * 4)
    ctx = basins.basin_context(p)  # located once, as the previous map did, and not timed
    with multiprocessing.get_context("spawn").Pool(cores) as pool:
        pool.map(_ready, range(cores))  # the workers are up before the clock starts
        t0 = time.perf_counter()
        parts = pool.map(_reference_labels, [(ctx, c) for c in chunks], chunksize=1)
        ref_seconds = time.perf_counter() - t0
    reference = np.array([label for part, _ in parts for label in part])
    ref_cpu = sum(c for _, c in parts)
    got = labels[rows, cols]
    agreement = float(np.mean(reference == got))
    per_start_ref = ref_cpu / len(starts)
    per_start = cpu / n
    print(f"previous engine on {len(starts)} sampled starts ({cores} processes): {ref_seconds:.2f} s wall;"
          f" CPU per start {per_start_ref * 1e6:.0f} us vs {per_start * 1e6:.1f} us: x{per_start_ref / per_start:.0f};"
          f" agreement {agreement:.4f}")
    if agreement < 1.0:
        bad = np.flatnonzero(reference != got)
        for k in bad[:10].tolist():
            print(f"  disagree at z0={starts[k, 0]!r}, z_dot0={starts[k, 1]!r}: kernel {got[k]}, previous {reference[k]}")
    figures = {
        "grid": [args.size, args.size],
        "V": p.V,
        "seconds": seconds,
        "points_per_s": n / seconds,
        "warm_up_seconds": warm,
        "reference_sample": len(starts),
        "reference_seconds": ref_seconds,
        "cpu_seconds": cpu,
        "reference_cpu_seconds": ref_cpu,
        "speedup_vs_reference": per_start_ref / per_start,
        "agreement": agreement,
        "shares": {str(k): v for k, v in shares.items()},
        "cores": cores,
        "load_average": list(os.getloadavg()),
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
