"""
Run an atlas: map the grid's blocks over a Dask cluster (or serially) and write each as it finishes.

With no scheduler address a ``LocalCluster`` is started on this machine, one single-threaded
worker process per core (the block computation holds the GIL). With an address, the client joins
that cluster; its workers must import the same ``bistable_sim``. Each block is one task; Dask
retries the tasks of a worker that is lost. Results come back to the client, which is the only
writer of the store (so workers need no shared file system), in the order they finish.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim.atlas import store as atlas_store
from bistable_sim.atlas.block import BlockResult, chain_lead, compute_block
from bistable_sim.atlas.errors import AtlasError
from bistable_sim.atlas.grid import GridSpec
from bistable_sim.core.params import Params

# progress(points done, points in this run) after each block written
Progress = Callable[[int, int], None]
CONNECT_TIMEOUT_S = 10.0
# Dask's housekeeping turned down for the processes this module starts (the LocalCluster's
# scheduler, nannies and workers) and its client: on a 2-core machine the defaults (the workers'
# statistical profiler every 10 ms, event-loop ticks every 20 ms, the system and memory monitors
# every 0.1-0.5 s) cost ~80 ms CPU per second of an idle 2-worker cluster, ~13 ms with these.
QUIET_DASK = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.deploy.cluster-repr-interval": "10s",
}


@dataclass(frozen=True)
class RunSummary:
    """What a run did: blocks and points computed now, skipped (finished before), seconds, workers."""

    blocks_computed: int
    blocks_skipped: int
    points_computed: int
    seconds: float
    workers: int
    complete: bool

    @property
    def points_per_second(self) -> float:
        """Points computed per wall-clock second of the compute phase."""
        return self.points_computed / self.seconds if self.seconds > 0 else float("nan")

    def as_dict(self) -> dict[str, Any]:
        """Return the summary as plain data."""
        return {
            "blocks_computed": self.blocks_computed,
            "blocks_skipped": self.blocks_skipped,
            "points_computed": self.points_computed,
            "seconds": self.seconds,
            "points_per_second": self.points_per_second,
            "workers": self.workers,
            "complete": self.complete,
        }


def block_task(points: dict[str, np.ndarray], base: Params, attractors: bool, lead: tuple[float, ...] = ()) -> BlockResult:
    """Compute one block: the Dask task (a module-level function, so workers import it by name)."""
    return compute_block(points, base, attractors=attractors, lead=lead)


def block_lead(spec: GridSpec, index: Sequence[int]) -> tuple[float, ...]:
    """Return the ``V`` values block ``index`` needs before its own to start its slip-cycle chains (``block.chain_lead``)."""
    if "V" not in spec.names:
        return ()
    axis = spec.names.index("V")
    return chain_lead(spec.axes[axis].values, spec.block_slices(index)[axis].start)


def connect(scheduler: str | None, workers: int | None) -> Any:
    """Return a ``distributed.Client``: to ``scheduler``, or to a new ``LocalCluster`` of ``workers`` processes."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is None:
        count = workers if workers is not None else (os.cpu_count() or 1)
        # No dashboard; the scheduler's HTTP routes on a free loopback port (not 8787, which
        # another cluster on this machine may hold). The nannies hand the config to their workers.
        with _sigint_ignored_by_children(), dask.config.set(QUIET_DASK):
            cluster = LocalCluster(
                n_workers=count, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.ERROR,
            )
            return Client(cluster)
    _probe(scheduler)
    try:
        with dask.config.set(QUIET_DASK):
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        raise AtlasError(f"cannot reach the scheduler {scheduler!r}: {' '.join(str(err).split())}") from None


@contextlib.contextmanager
def _sigint_ignored_by_children() -> Iterator[None]:
    """
    Start the LocalCluster's worker processes with SIGINT ignored (inherited through exec).

    Ctrl-C reaches the whole foreground process group: without this each worker dies with its own
    KeyboardInterrupt traceback while the client is still writing. With it only the client
    stops: it cancels what is pending and closes the cluster, which ends its workers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _interrupt_deferred() -> Iterator[None]:
    """Let a block's write finish before Ctrl-C (or the CLI's SIGTERM) stops the run: no half-written chunk."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    handlers = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handlers[sig] = signal.signal(sig, lambda signum, _frame: caught.append(signum))
    try:
        yield
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    if caught:
        handler = handlers[caught[0]]
        if callable(handler):  # Python's default_int_handler raises KeyboardInterrupt
            handler(caught[0], None)
        else:  # SIG_DFL / SIG_IGN, restored: its own action
            signal.raise_signal(caught[0])


def _probe(address: str) -> None:
    """Fail fast (one TCP connect) when nothing listens at a ``tcp://HOST:PORT`` address."""
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(address if "://" in address else f"tcp://{address}")
        scheme, host, port = parts.scheme, parts.hostname, parts.port
    except ValueError:
        scheme, host, port = "", None, None
    if scheme != "tcp" or not host or port is None:
        raise AtlasError(f"the scheduler address must be tcp://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as err:
        raise AtlasError(f"cannot reach the scheduler {address!r}: {err.strerror or err}") from None


def close(client: Any) -> None:
    """Close the client and, if it started one, its LocalCluster."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


def run_blocks(
    spec: GridSpec,
    path: Path,
    *,
    client: Any | None,
    attractors: bool = True,
    progress: Progress | None = None,
    stop_after: int | None = None,
) -> RunSummary:
    """
    Compute the unfinished blocks of the atlas at ``path`` and write each as it finishes.

    ``client``: a ``distributed.Client``, or None to compute serially in this process.
    ``stop_after``: write at most this many blocks, then stop (a deliberate interruption;
    ``--resume`` finishes). Ctrl-C cancels what is pending; finished blocks stay written.
    """
    writer = atlas_store.StoreWriter(path, spec)
    done = writer.done()
    todo = [index for index in spec.blocks() if not done[index]]
    skipped = int(done.sum())
    if stop_after is not None:
        todo_run = todo[:stop_after]
    else:
        todo_run = todo
    sizes = {index: int(np.prod([s.stop - s.start for s in spec.block_slices(index)])) for index in todo_run}
    total = sum(sizes.values())
    base = spec.base_params()
    points_done = 0
    written = 0
    workers = 1
    start = time.perf_counter()
    if progress:
        progress(0, total)
    if client is None:
        for index in todo_run:
            result = block_task(spec.block_points(index), base, attractors, block_lead(spec, index))
            with _interrupt_deferred():
                writer.write(index, result)
            points_done += sizes[index]
            written += 1
            if progress:
                progress(points_done, total)
    else:
        from distributed import as_completed

        workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
        token = uuid.uuid4().hex[:12]
        futures = {}
        for index in todo_run:
            key = f"atlas-block-{token}-{'-'.join(map(str, index))}"
            future = client.submit(
                block_task, spec.block_points(index), base, attractors, block_lead(spec, index), key=key, pure=False
            )
            futures[future.key] = (future, index)
        try:
            # as_completed waits in 0.1 s slices, so Ctrl-C is raised here at once (checked: the CLI
            # exits 1.3-1.9 s after it, most of it closing a LocalCluster whose workers are busy).
            for future in as_completed([f for f, _ in futures.values()]):
                index = futures[future.key][1]
                with _interrupt_deferred():
                    writer.write(index, future.result())
                future.release()
                points_done += sizes[index]
                written += 1
                if progress:
                    progress(points_done, total)
        finally:
            client.cancel([f for f, _ in futures.values() if not f.done()])
    seconds = time.perf_counter() - start
    complete = bool(writer.done().all())
    return RunSummary(written, skipped, points_done, seconds, workers, complete)


def run_atlas(
    spec: GridSpec,
    path: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    resume: bool = False,
    attractors: bool = True,
    progress: Progress | None = None,
    stop_after: int | None = None,
    command: Sequence[str] = (),
) -> RunSummary:
    """
    Check the output, connect to the cluster, create (or reopen) the store and run every block.

    Every check comes before anything is written: a bad ``--out`` or an unreachable scheduler
    leaves the file system as it was. With ``resume`` the store must hold an atlas of the same
    grid spec and mode; its finished blocks are skipped.
    """
    atlas_store.check_out_path(path, resume=resume)
    if resume:
        stored, stored_attractors = atlas_store.spec_of(path)
        if stored != spec or stored_attractors != attractors:
            raise AtlasError(
                f"{str(path)!r} was made with another grid or mode ({atlas_store.read_attrs(path)['grid']}); "
                "resume with the same --grid, --fixed, --chunk and --equilibria-only"
            )
    client = None if serial else connect(scheduler, workers)
    try:
        if not resume:
            atlas_store.create_store(path, spec, attractors=attractors, command=command)
        return run_blocks(spec, path, client=client, attractors=attractors, progress=progress, stop_after=stop_after)
    finally:
        if client is not None:
            close(client)
