"""
The atlas on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes.

Both from this venv, on 127.0.0.1, on random free ports (read from the scheduler file).

Checked: the cluster's atlas equals a LocalCluster run and a serial run point for point; killing a
worker mid-run still completes with the same result; interrupting the client (Ctrl-C) mid-run and
rerunning with ``--resume`` completes with the same result and recomputes no finished chunk (every
``chunk_writes`` counter is exactly 1 and the finished chunks keep their ``chunk_written_at``).
"Mid-run" is made certain without timing: one worker is frozen with SIGSTOP before the client
starts, so the tasks the scheduler gives it cannot finish (a frozen worker cannot hand them to the
other either); once the other has written a chunk it is frozen too, and nothing else finishes until
the test lets them go on.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import psutil
import pytest

from .conftest import BIN, SMALL_GRID, assert_same_results, read_store, run_cli

WAIT_S = 180.0


def wait_for(condition: Callable[[], bool], what: str, timeout: float = WAIT_S) -> None:
    """Poll ``condition`` until it holds (bounded: a generous timeout, never a fixed sleep)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


@dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen] = field(default_factory=list)
    logs: list[Path] = field(default_factory=list)


def _log_has(path: Path, text: str) -> bool:
    return path.exists() and text in path.read_text(errors="replace")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory) -> Iterator[Cluster]:
    """
    Start a scheduler and two single-threaded workers (no nanny: a killed worker stays dead).

    Shared by the module's tests; the worker-killing test comes last.
    """
    tmp_path = tmp_path_factory.mktemp("cluster")
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    scheduler_file = tmp_path / "scheduler.json"
    log = tmp_path / "scheduler.log"
    procs: list[subprocess.Popen] = []
    with log.open("w") as sink:
        procs.append(subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(scheduler_file)], stdout=sink, stderr=subprocess.STDOUT, env=env,
        ))
    try:
        wait_for(lambda: scheduler_file.exists() and scheduler_file.stat().st_size > 0, "the scheduler file")
        wait_for(lambda: "address" in scheduler_file.read_text(), "the scheduler address")
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        result = Cluster(address, procs[0], logs=[log])
        for i in range(2):
            wlog = tmp_path / f"worker{i}.log"
            with wlog.open("w") as sink:
                worker = subprocess.Popen(
                    [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                     "--host", "127.0.0.1", "--name", f"w{i}", "--local-directory", str(tmp_path / f"w{i}")],
                    stdout=sink, stderr=subprocess.STDOUT, env=env,
                )
            procs.append(worker)
            result.workers.append(worker)
            result.logs.append(wlog)
        for wlog in result.logs[1:]:
            wait_for(lambda wlog=wlog: _log_has(wlog, "Registered to"), f"{wlog.name} to register")
        yield result
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)
                proc.kill()
            proc.wait(timeout=60)


def chunks_written(path: Path) -> int:
    try:
        return int((read_store(path)["chunk_writes"] > 0).sum())
    except Exception:  # the store is being created
        return 0


def start_client(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(BIN / "bistable_atlas"), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONWARNINGS": "error"},
    )


def freeze(cluster: Cluster, workers: slice = slice(None)) -> None:
    for worker in cluster.workers[workers]:
        worker.send_signal(signal.SIGSTOP)


def thaw(cluster: Cluster) -> None:
    for worker in cluster.workers:
        if worker.poll() is None:
            worker.send_signal(signal.SIGCONT)


def start_mid_run(cluster: Cluster, out: Path) -> subprocess.Popen:
    """
    Start a client on ``cluster`` and return it frozen mid-run: one chunk written, not all.

    Every worker but the first is frozen before the client starts, so its tasks stay unfinished;
    once a first chunk is in the store, the first worker is frozen too. The caller thaws.
    """
    freeze(cluster, slice(1, None))
    client = start_client("run", *SMALL_GRID, "--out", str(out), "--scheduler", cluster.address)
    try:
        wait_for(lambda: chunks_written(out) >= 1 or client.poll() is not None, "a first chunk")
        freeze(cluster)
        assert client.poll() is None, client.communicate()
    except BaseException:
        thaw(cluster)
        if client.poll() is None:
            client.kill()
        raise
    return client


def test_cluster_equals_local_cluster_and_serial(cluster, tmp_path, serial_small):
    out = tmp_path / "cluster.zarr"
    done = run_cli("run", *SMALL_GRID, "--out", str(out), "--scheduler", cluster.address, "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["workers"] == 2 and summary["complete"] and summary["blocks_computed"] == 6
    assert_same_results(out, serial_small)
    local = tmp_path / "local.zarr"
    done = run_cli("run", *SMALL_GRID, "--out", str(local), "--workers", "2", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["workers"] == 2
    assert_same_results(local, serial_small)
    assert (read_store(out)["chunk_writes"] == 1).all()


def test_interrupted_client_resumes_without_recomputing(cluster, tmp_path, serial_small):
    out = tmp_path / "atlas.zarr"
    client = start_mid_run(cluster, out)
    try:
        client.send_signal(signal.SIGINT)
        # Thawed at once: the client stops writing at the interrupt, but cancelling its tasks and
        # closing its connection talk to the workers, which must not wait on frozen processes
        # (under load those comm timeouts added up past WAIT_S).
        thaw(cluster)
        _stdout, stderr = client.communicate(timeout=WAIT_S)
    finally:
        thaw(cluster)
        if client.poll() is None:
            client.kill()
    assert client.returncode == 130, stderr
    assert "interrupted:" in stderr and "--resume" in stderr
    before = read_store(out)
    finished = before["chunk_writes"] > 0
    assert 1 <= finished.sum() < finished.size
    assert (before["chunk_writes"] <= 1).all()
    done = run_cli("run", "--out", str(out), "--resume", "--scheduler", cluster.address, "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["blocks_skipped"] == finished.sum()
    assert summary["blocks_computed"] == finished.size - finished.sum()
    after = read_store(out)
    assert (after["chunk_writes"] == 1).all()  # no chunk written twice
    assert np.array_equal(after["chunk_written_at"][finished], before["chunk_written_at"][finished])
    assert_same_results(out, serial_small)


def test_ctrl_c_to_the_process_group_stops_only_the_client(tmp_path):
    # A terminal's Ctrl-C signals the whole foreground process group, the LocalCluster's worker
    # processes too: they ignore it (no traceback of theirs), the client stops and closes them.
    out = tmp_path / "atlas.zarr"
    client = subprocess.Popen(
        [str(BIN / "bistable_atlas"), "run", *SMALL_GRID, "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        env={**os.environ, "PYTHONWARNINGS": "error"},
    )
    children: list[psutil.Process] = []
    try:
        # Once the store exists the workers have registered: freeze one (its tasks stay unfinished).
        wait_for(lambda: out.exists() or client.poll() is not None, "the store")
        workers = [c for c in psutil.Process(client.pid).children() if "resource_tracker" not in " ".join(c.cmdline())]
        assert len(workers) == 2, workers
        workers[1].send_signal(signal.SIGSTOP)
        children = workers[1:]
        wait_for(lambda: chunks_written(out) >= 1 or client.poll() is not None, "a first chunk")
        children = psutil.Process(client.pid).children(recursive=True)
        for child in children:
            child.send_signal(signal.SIGSTOP)  # nothing else finishes
        assert client.poll() is None, client.communicate()
        os.killpg(client.pid, signal.SIGINT)
        for child in children:
            child.send_signal(signal.SIGCONT)
        _stdout, stderr = client.communicate(timeout=WAIT_S)
    finally:
        for child in children:
            if child.is_running():
                child.send_signal(signal.SIGCONT)
        if client.poll() is None:
            client.kill()
    assert client.returncode == 130, stderr
    assert "interrupted:" in stderr and "--resume" in stderr
    # (distributed may still log a closing comm's traceback at shutdown under load: not checked)
    assert "KeyboardInterrupt" not in stderr, stderr


def test_killing_a_worker_mid_run_still_completes(cluster, tmp_path, serial_small):
    out = tmp_path / "atlas.zarr"
    client = start_mid_run(cluster, out)
    try:
        assert chunks_written(out) < 6
        cluster.workers[0].kill()
        cluster.workers[0].wait(timeout=60)
        thaw(cluster)
        stdout, stderr = client.communicate(timeout=WAIT_S)
    finally:
        thaw(cluster)
        if client.poll() is None:
            client.kill()
    assert client.returncode == 0, stderr
    assert "atlas complete" in stdout
    assert_same_results(out, serial_small)
