"""atlas.engine: a Ctrl-C that arrives while a block is being written waits for the write to finish."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from bistable_sim.atlas import engine, store
from bistable_sim.atlas.grid import parse_grid

from .conftest import read_store


def test_ctrl_c_during_a_write_lets_it_finish(tmp_path, monkeypatch):
    spec = parse_grid(["V=0.1,0.3", "n=1"], [], [1])
    out = tmp_path / "atlas.zarr"
    store.create_store(out, spec, attractors=False)
    write = store.StoreWriter.write
    seen = []

    def interrupted_write(self, index, result):
        os.kill(os.getpid(), signal.SIGINT)  # delivered now: the handler runs before the next line
        seen.append(index)
        write(self, index, result)

    monkeypatch.setattr(store.StoreWriter, "write", interrupted_write)
    with pytest.raises(KeyboardInterrupt):
        engine.run_blocks(spec, out, client=None, attractors=False)
    assert seen == [(0, 0)]
    raw = read_store(out)
    assert raw["chunk_writes"].tolist() == [[1], [0]]
    assert np.isfinite(raw["chunk_written_at"][0, 0]) and np.isnan(raw["chunk_written_at"][1, 0])
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
