"""
Throughput of the parameter atlas (``bistable_atlas run``) with 1 and 2 Dask workers, and where a point's time goes.

The map of the issue is 256 x 256 points, V in [0.05, 2.0] x n in [0.2, 4.0], at alpha = 3,
zeta = 0.01. The scaling runs compute its every ``N_STRIDE``-th n-line whole (all 256 speeds, so
the slip-cycle chains along V see the map's own spacing), one V-line per task (``CHUNK``), on a
LocalCluster of 1 worker process and then of 2 (the atlas's default, one per core), and, unless
``--no-threads``, on 1 process with 2 threads. The runs do the same work: every worker has
imported the package, loaded the compiled kernels and emptied its caches before the clock starts
(``warm_up``), and each n-line is one task, so its Hopf scan is done once whatever the worker
count. The rate counts the compute phase (cluster start-up and store creation excluded, both
printed). Printed per run: the 1-minute load average before and after (``uptime``; on 2 cores a
load above ~2.2 during a 2-worker run means other processes took CPU from the workers, and the
scaling figure is then not the code's), the workers' CPU per point, and the client's CPU per
block and per point (scheduler, store writes: on a 2-core machine it is taken from the workers).
``seconds_256x256`` is 65,536 points at the 2-worker rate unless ``--full`` computes the whole map
(``FULL_CHUNK``; then it is that run's measured time).

Also printed: the CPU time per point of each part of ``atlas.block.compute_block`` on a block of
whole V-lines in this process (``profile_block``), the Dask round trip of an empty task, and the
equilibria of a 4,096-point block, vectorised (``atlas.equilibria``) vs a loop over
``core.equilibria.find_equilibria``. The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import os
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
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
N_STRIDE = 4
CHUNK = [256, 1]  # one V-line (256 points) per task: 64 tasks on the 256 x 64 subsample
FULL_CHUNK = [256, 2]  # the whole map in 128 tasks of 512 points


def warm_up() -> float:
    """
    Import the atlas, load the compiled kernels in this process (a worker) and empty its caches; return the seconds.

    A small block with attractors runs every compiled function an atlas point needs; the caches
    (Hopf scans, equilibria, contexts, windows) are then emptied so that every timed run starts
    from the same state.
    """
    start = time.perf_counter()
    from bistable_sim.core import batch, hybrid

    batch.warm_up()
    hybrid.warm_up()
    block.compute_block({"V": np.array([0.1, 0.33, 0.5, 1.2]), "n": np.array([1.0, 1.0, 1.0, 2.0])}, Params(**FIXED))
    clear_caches()
    return time.perf_counter() - start


def clear_caches() -> None:
    """Empty the per-process caches a block fills (so that runs do the same work)."""
    from bistable_sim.atlas import hopf
    from bistable_sim.core import batch, hybrid, orbits

    hopf._CACHE.clear()
    for module in (batch, orbits, hybrid):
        for value in list(vars(module).values()):
            cache = getattr(value, "__wrapped__", value) if not hasattr(value, "cache_clear") else value
            if callable(getattr(cache, "cache_clear", None)):  # the functools caches (under `wrap` too)
                cache.cache_clear()


def _noop() -> None:
    return None


def _client(workers: int, threads: int):
    if threads == 1:
        return engine.connect(None, workers)
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set(engine.QUIET_DASK):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True, host="127.0.0.1",
                               dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.ERROR)
        return Client(cluster)


def time_run(axes: list[Axis], workers: int, chunk: list[int], threads: int = 1) -> dict:
    spec = make_grid(axes, FIXED, chunk)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "atlas.zarr"
        start = time.perf_counter()
        client = _client(workers, threads)
        started = time.perf_counter() - start
        try:
            warm = client.run(warm_up)
            rounds = 100
            start = time.perf_counter()
            for _ in range(rounds):
                client.submit(_noop, pure=False).result()
            task_ms = 1e3 * (time.perf_counter() - start) / rounds
            store.create_store(out, spec, attractors=True)
            load_before = os.getloadavg()[0]
            cpu_before = sum(client.run(time.process_time).values())
            client_cpu = time.process_time()
            summary = engine.run_blocks(spec, out, client=client)
            client_cpu = time.process_time() - client_cpu
            cpu = sum(client.run(time.process_time).values()) - cpu_before
            load_after = os.getloadavg()[0]
        finally:
            engine.close(client)
    blocks = summary.blocks_computed
    return {"workers": workers, "threads": threads, "points": summary.points_computed, "blocks": blocks,
            "seconds": summary.seconds, "points_per_second": summary.points_per_second,
            "cluster_start_s": started, "warm_up_s": max(warm.values()),
            "worker_cpu_s_per_point": cpu / summary.points_computed,
            "client_cpu_ms_per_block": 1e3 * client_cpu / blocks,
            "client_cpu_ms_per_point": 1e3 * client_cpu / summary.points_computed, "task_round_trip_ms": task_ms,
            "load_average_before_after": [load_before, load_after]}


def profile_block(V: np.ndarray, n: np.ndarray) -> dict:
    """Return the CPU ms per point of each part of ``compute_block`` on the grid ``V`` x ``n`` (this process)."""
    from bistable_sim.core import batch, batch_kernel, hybrid, orbits

    warm_up()  # empties the caches, before `wrap` hides them
    spent: Counter[str] = Counter()
    calls: Counter[str] = Counter()
    patched: list[tuple[object, str, Callable]] = []

    def wrap(module: object, name: str, label: str) -> None:
        original = getattr(module, name, None)
        if original is None:  # renamed in core: that part is not shown
            return

        @functools.wraps(original)
        def timed(*args, **kwargs):
            start = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                spent[label] += time.process_time() - start
                calls[label] += 1

        patched.append((module, name, original))
        setattr(module, name, timed)

    parts = [
        (block, "find_block_equilibria", "equilibria (vectorised)"),
        (block, "_hopf_columns", "hopf columns (atlas.hopf, per V-line)"),
        # (the label as before: bench JSON keys stay; the block calls find_slip_cycles' variant that keeps the polygons)
        (orbits, "find_slip_cycles_and_polygons", "slip cycles (orbits.find_slip_cycles, compiled)"),
        (orbits, "find_slip_cycle", "slip cycles found one by one (should be 0 calls)"),
        (block, "attractors_from_starts", "attractors_from_starts (batch.find_attractors), all of it:"),
        (batch, "_sinks", "  batch._sinks: per parameter set, its sinks"),
        (batch, "_block_arrays", "  batch._block_arrays: windows + cycle polygons of the block"),
        (orbits, "cycle_polygon", "    orbits.cycle_polygon (one by one; should be 0 calls)"),
        (batch_kernel, "classify", "  batch_kernel.classify (compiled, 3 starts per point)"),
        (batch_kernel, "measure_orbits", "  batch_kernel.measure_orbits (compiled, the orbits found)"),
        (orbits, "stick_slip_orbit", "  orbits.stick_slip_orbit (fallback; should be ~0 calls)"),
        (hybrid, "_window_arrays", "hybrid._window_arrays (stick exit windows; all callers)"),
        (orbits, "_named_equilibria", "orbits._named_equilibria (all callers)"),
    ]
    for module, name, label in parts:
        wrap(module, name, label)
    vv, nn = np.meshgrid(V, n, indexing="ij")
    k = vv.size
    try:
        start = time.process_time()
        result = block.compute_block({"V": vv.ravel(), "n": nn.ravel()}, Params(**FIXED), lead=())
        total = time.process_time() - start
    finally:
        for module, name, original in reversed(patched):
            setattr(module, name, original)
    spec = make_grid([Axis("V", tuple(V.tolist())), Axis("n", tuple(n.tolist()))], FIXED, [len(V), len(n)])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "atlas.zarr"
        store.create_store(out, spec, attractors=True)
        writer = store.StoreWriter(out, spec)
        start = time.process_time()
        writer.write((0, 0), result)
        write = time.process_time() - start
    per_point = {label: 1e3 * spent[label] / k for module, name, label in parts if hasattr(module, name)}
    per_point["store write (one block)"] = 1e3 * write / k
    per_point["total compute_block"] = 1e3 * total / k
    return {"points": k, "ms_per_point": per_point, "calls": {label: calls[label] for label in per_point}}


def time_equilibria(k: int = 4096) -> dict:
    rng = np.random.default_rng(0)
    V, n = rng.uniform(0.05, 2.0, k), rng.uniform(0.2, 4.0, k)
    start = time.perf_counter()
    find_block_equilibria(0.01, 3.0, n, V, 0.6, 0.3, 20.0)
    block_s = time.perf_counter() - start
    start = time.perf_counter()
    for i in range(k):
        find_equilibria(Params(V=float(V[i]), n=float(n[i])))
    loop = time.perf_counter() - start
    return {"us_per_point_vectorised": 1e6 * block_s / k, "us_per_point_core_loop": 1e6 * loop / k,
            "speedup": loop / block_s}


def _print_runs(runs: list[dict]) -> None:
    print(f"{'processes':>9} {'threads':>7} {'points':>6} {'tasks':>5} {'seconds':>8} {'points/s':>9} "
          f"{'worker CPU ms/pt':>16} {'client CPU ms/task':>18} {'client ms/pt':>12} {'task trip ms':>12} "
          f"{'start s':>7} {'load before-after':>17}")
    for r in runs:
        load = r["load_average_before_after"]
        print(f"{r['workers']:>9} {r['threads']:>7} {r['points']:>6} {r['blocks']:>5} {r['seconds']:>8.2f} "
              f"{r['points_per_second']:>9.2f} {1e3 * r['worker_cpu_s_per_point']:>16.3f} "
              f"{r['client_cpu_ms_per_block']:>18.2f} {r['client_cpu_ms_per_point']:>12.3f} "
              f"{r['task_round_trip_ms']:>12.2f} {r['cluster_start_s']:>7.2f} {load[0]:>8.2f}-{load[1]:.2f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--full", action="store_true", help="also compute the whole 256 x 256 map on 2 workers")
    parser.add_argument("--full-only", action="store_true", help="only the whole 256 x 256 map on 2 workers")
    parser.add_argument("--no-threads", action="store_true", help="skip the 1-process, 2-thread run")
    parser.add_argument("--n-stride", type=int, default=N_STRIDE,
                        help=f"the scaling runs take every N-th n-line of the map (default {N_STRIDE})")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    full_axes = [Axis("V", tuple(V_AXIS.tolist())), Axis("n", tuple(N_AXIS.tolist()))]
    result: dict = {"grid": "V=0.05:2.0:256 n=0.2:4.0:256, alpha=3, zeta=0.01", "engine": block.ENGINE}
    if not args.full_only:
        eq = time_equilibria()
        print(f"equilibria of 4096 points: {eq['us_per_point_vectorised']:.1f} us/point vectorised, "
              f"{eq['us_per_point_core_loop']:.1f} us/point looping core ({eq['speedup']:.1f}x)")
        prof = profile_block(V_AXIS, N_AXIS[32::64])
        print(f"CPU per point of compute_block, one block of {prof['points']} points (4 whole V-lines) in this process:")
        for label, ms in prof["ms_per_point"].items():
            calls = prof["calls"].get(label)
            print(f"  {label:<62} {ms:8.3f} ms" + (f"  ({calls} calls)" if calls is not None else ""))
        sub = [full_axes[0], Axis("n", tuple(N_AXIS[::args.n_stride].tolist()))]
        configs = [(1, 1), (2, 1)] + ([] if args.no_threads else [(1, 2)])
        runs = [time_run(sub, w, CHUNK, t) for w, t in configs]
        _print_runs(runs)
        one, two = runs[0], runs[1]
        scaling = two["points_per_second"] / one["points_per_second"]
        result.update({
            "subsample": f"every {args.n_stride}-th n-line, all 256 V ({len(sub[0].values)} x {len(sub[1].values)} points), "
                         f"chunk {CHUNK}",
            "points_per_second_1_worker": one["points_per_second"],
            "points_per_second_2_workers": two["points_per_second"],
            "scaling_2_workers": scaling,
            "worker_cpu_s_per_point_1_2": [one["worker_cpu_s_per_point"], two["worker_cpu_s_per_point"]],
            # what 2 workers would give on 2 free cores: twice the points per worker CPU second
            "cpu_bound_scaling_2_workers": 2.0 * one["worker_cpu_s_per_point"] / two["worker_cpu_s_per_point"],
            "seconds_256x256": 256 * 256 / two["points_per_second"],
            "seconds_256x256_basis": "extrapolated: 65,536 points at the 2-worker rate on the subsample",
            # the same map if the 2 cores were free: the workers' and the client's CPU, on 2 cores
            "seconds_256x256_free_cores": 256 * 256 * (two["worker_cpu_s_per_point"]
                                                       + two["client_cpu_ms_per_point"] / 1e3) / 2,
            "runs": runs,
            "profile_ms_per_point": prof["ms_per_point"],
            "equilibria": eq,
        })
        if not args.no_threads:
            result["points_per_second_1_process_2_threads"] = runs[2]["points_per_second"]
        print(f"scaling with 2 workers: {scaling:.2f}x")
    if args.full or args.full_only:
        full = time_run(full_axes, 2, FULL_CHUNK)
        _print_runs([full])
        result["seconds_256x256"] = full["seconds"]
        result["seconds_256x256_basis"] = f"measured: the whole map on 2 workers, chunk {FULL_CHUNK}"
        result["full"] = full
    load_after = os.getloadavg()[0]
    result["load_average_before_after"] = [load_before, load_after]
    print(f"1-minute load average {load_before:.2f} before, {load_after:.2f} after (2 cores: above ~2.2, other "
          "processes compete with the workers)")
    print(f"256 x 256 map: {result['seconds_256x256']:.1f} s ({result['seconds_256x256_basis']})")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
