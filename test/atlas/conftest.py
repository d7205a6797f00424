"""Helpers of the atlas tests: the CLI in a subprocess, reading stores, comparing atlases."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bistable_sim.atlas import block

BIN = Path(sys.executable).parent
# A small V x n grid across the n-fold (one and three equilibria), in 6 chunks; cheap points (the
# cross-checks in test_atlas_cli cover sinks and slip cycles).
SMALL_GRID = ["--grid", "V=0.05:0.25:3", "n=0.8:3.2:4", "--chunk", "1", "2"]


def run_cli(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    """Run ``bistable_atlas`` in a subprocess (its own interpreter: Dask stays out of pytest's)."""
    return subprocess.run(
        [str(BIN / "bistable_atlas"), *args], capture_output=True, text=True, timeout=timeout, check=False,
        env={**os.environ, "PYTHONWARNINGS": "error"},
    )


def read_store(path: Path) -> dict[str, np.ndarray]:
    """Return every variable of the store as raw arrays (no CF decoding), plus ``attrs``."""
    import zarr

    group = zarr.open_group(str(path), mode="r")
    out = {name: np.asarray(group[name][...]) for name in group.array_keys()}
    out["attrs"] = dict(group.attrs)
    return out


def assert_same_results(a: Path, b: Path) -> None:
    """Check that the two atlases hold the same grid and the same values, point for point (NaN == NaN)."""
    ra, rb = read_store(a), read_store(b)
    assert ra["attrs"]["grid_spec"] == rb["attrs"]["grid_spec"]
    for name in block.VARIABLES:
        assert ra[name].dtype == rb[name].dtype, name
        assert np.array_equal(ra[name], rb[name], equal_nan=True), name


@pytest.fixture(scope="session")
def serial_small(tmp_path_factory) -> Path:
    """Compute the small grid serially: the reference of the cluster tests."""
    from bistable_sim.cli.atlas import main

    out = tmp_path_factory.mktemp("serial") / "atlas.zarr"
    assert main(["run", *SMALL_GRID, "--out", str(out), "--serial"]) == 0
    return out
