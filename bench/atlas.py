"""
Throughput of the parameter atlas (``bistable_atlas run``) with 1 and 2 Dask workers.

The map of the issue is 256 x 256 points, V in [0.05, 2.0] x n in [0.2, 4.0], at alpha = 3,
zeta = 0.01. It is measured on its stride-``STRIDE`` subsample (every ``STRIDE``-th V and n of
that grid, so the mix of cheap and costly points is the map's), once on a LocalCluster of 1
worker process and once of 2; the rate counts the compute phase only (cluster start-up and store
creation excluded; both are printed), and the workers' CPU time per point (equal for 1 and 2 workers
when the work divides cleanly: then a scaling below 2 means the cores were not free; the load
average is printed). ``seconds_256x256`` is 65,536 points at the 2-worker rate
unless ``--full`` computes the whole map (then it is that run's measured time). Also timed: the
equilibria of a 4,096-point block, vectorised (``atlas.equilibria``) vs a loop over
``core.equilibria.find_equilibria``. The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bistable_sim.atlas import block, engine, store
from bistable_sim.atlas.equilibria import find_block_equilibria
from bistable_sim.atlas.grid import Axis, make_grid
from bistable_sim.core.equilibria import find_equilibria
from bistable_sim.core.params import Params

V_AXIS = np.linspace(0.05, 2.0, 256)
N_AXIS = np.linspace(0.2, 4.0, 256)
FIXED = {"alpha": 3.0, "zeta": 0.01}
STRIDE = 32


def time_run(axes: list[Axis], workers: int, chunk: list[int]) -> dict:
    spec = make_grid(axes, FIXED, chunk)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "atlas.zarr"
        start = time.perf_counter()
        client = engine.connect(None, workers)
        started = time.perf_counter() - start
        try:
            store.create_store(out, spec, attractors=True)
            cpu_before = sum(client.run(time.process_time).values())
            summary = engine.run_blocks(spec, out, client=client)
            cpu = sum(client.run(time.process_time).values()) - cpu_before
        finally:
            engine.close(client)
    return {"workers": workers, "points": summary.points_computed, "seconds": summary.seconds,
            "points_per_second": summary.points_per_second, "cluster_start_s": started,
            "worker_cpu_s_per_point": cpu / summary.points_computed}


def time_equilibria(k: int = 4096) -> dict:
    rng = np.random.default_rng(0)
    V, n = rng.uniform(0.05, 2.0, k), rng.uniform(0.2, 4.0, k)
    start = time.perf_counter()
    find_block_equilibria(0.01, 3.0, n, V, 0.6, 0.3, 20.0)
    block = time.perf_counter() - start
    start = time.perf_counter()
    for i in range(k):
        find_equilibria(Params(V=float(V[i]), n=float(n[i])))
    loop = time.perf_counter() - start
    return {"us_per_point_vectorised": 1e6 * block / k, "us_per_point_core_loop": 1e6 * loop / k,
            "speedup": loop / block}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--full", action="store_true", help="also compute the whole 256 x 256 map on 2 workers")
    args = parser.parse_args(argv)
    eq = time_equilibria()
    print(f"equilibria of 4096 points: {eq['us_per_point_vectorised']:.1f} us/point vectorised, "
          f"{eq['us_per_point_core_loop']:.1f} us/point looping core ({eq['speedup']:.1f}x)")
    sub = [Axis("V", tuple(V_AXIS[::STRIDE].tolist())), Axis("n", tuple(N_AXIS[::STRIDE].tolist()))]
    load_before = os.getloadavg()[0]
    # One point per block: the points' costs differ by 10x, small tasks keep both workers busy.
    runs = [time_run(sub, w, [1]) for w in (1, 2)]
    load_after = os.getloadavg()[0]
    print(f"{'workers':>8} {'points':>7} {'seconds':>8} {'points/s':>9} {'worker CPU s/point':>19} "
          f"{'cluster start s':>16}")
    for r in runs:
        print(f"{r['workers']:>8} {r['points']:>7} {r['seconds']:>8.2f} {r['points_per_second']:>9.3f} "
              f"{r['worker_cpu_s_per_point']:>19.3f} {r['cluster_start_s']:>16.2f}")
    scaling = runs[1]["points_per_second"] / runs[0]["points_per_second"]
    result = {
        "grid": "V=0.05:2.0:256 n=0.2:4.0:256, alpha=3, zeta=0.01",
        "subsample": f"V and n of every {STRIDE}-th grid line ({len(sub[0].values)} x {len(sub[1].values)} points)",
        "load_average_before_after": [load_before, load_after],
        "engine": block.ENGINE,
        "points_per_second_1_worker": runs[0]["points_per_second"],
        "points_per_second_2_workers": runs[1]["points_per_second"],
        "scaling_2_workers": scaling,
        "worker_cpu_s_per_point_1_2": [runs[0]["worker_cpu_s_per_point"], runs[1]["worker_cpu_s_per_point"]],
        # what 2 workers would give on 2 free cores: twice the points per worker CPU second
        "cpu_bound_scaling_2_workers": 2.0 * runs[0]["worker_cpu_s_per_point"] / runs[1]["worker_cpu_s_per_point"],
        "seconds_256x256": 256 * 256 / runs[1]["points_per_second"],
        "seconds_256x256_basis": "extrapolated from the 2-worker rate on the subsample",
        "equilibria": eq,
    }
    if args.full:
        full = time_run([Axis("V", tuple(V_AXIS.tolist())), Axis("n", tuple(N_AXIS.tolist()))], 2, [16])
        result["seconds_256x256"] = full["seconds"]
        result["seconds_256x256_basis"] = "measured: the whole map on 2 workers"
    print(f"1-minute load average {load_before:.2f} before, {load_after:.2f} after (2 cores: above 2, other "
          "processes compete with the workers)")
    print(f"scaling with 2 workers: {scaling:.2f}x; 256 x 256 map: {result['seconds_256x256']:.0f} s "
          f"({result['seconds_256x256_basis']})")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
