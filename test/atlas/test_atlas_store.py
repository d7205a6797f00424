"""atlas.store: blocks written without zarr's event loop are the files zarr writes, byte for byte."""

from __future__ import annotations

import numpy as np

from bistable_sim.atlas import block, engine, store
from bistable_sim.atlas.grid import parse_grid

from .conftest import read_store


def _chunk_files(path):
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file() and "/c/" in str(p)}


def test_direct_chunk_writes_equal_zarrs(tmp_path):
    # 3 x 2 blocks, the last along each axis partial; the Hopf columns of some blocks all NaN (not stored)
    spec = parse_grid(["V=0.05:1.2:7", "n=0.8:3.2:3"], ["alpha=3", "zeta=0.01"], [3, 2])
    results = {index: engine.block_task(spec.block_points(index), spec.base_params(), False, engine.block_lead(spec, index))
               for index in spec.blocks()}
    paths = []
    for direct in (True, False):
        out = tmp_path / f"{direct}.zarr"
        store.create_store(out, spec, attractors=False)
        writer = store.StoreWriter(out, spec)
        assert writer._files is not None  # create_store's codecs
        if not direct:
            writer._files = None
        for index, result in results.items():
            writer.write(index, result)
        writer.write((0, 0), results[(0, 0)])  # a block written twice: counted twice
        paths.append(out)
    direct_files, zarr_files = (_chunk_files(p) for p in paths)
    stamps = {name for name in direct_files if name.startswith("chunk_written_at/")}
    assert set(direct_files) == set(zarr_files)
    assert {name for name in direct_files if name not in stamps} == {name for name in zarr_files if name not in stamps}
    for name in direct_files:
        if name not in stamps:
            assert direct_files[name] == zarr_files[name], name
    # attractors=False: their variables are fill everywhere, so zarr stores no chunk of them
    assert not any(name.startswith(("attractor/", "period/")) for name in direct_files)
    assert sum(name.startswith("equilibrium_z/") for name in direct_files) == 6
    a, b = (read_store(p) for p in paths)
    for name in block.VARIABLES:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
        expected = np.concatenate([np.concatenate([getattr(results[(i, j)], name).reshape(
            tuple(s.stop - s.start for s in spec.block_slices((i, j))) + getattr(results[(i, j)], name).shape[1:])
            for j in range(2)], axis=1) for i in range(3)], axis=0)
        assert np.array_equal(a[name], expected, equal_nan=True), name
    assert a["chunk_writes"].tolist() == b["chunk_writes"].tolist() == [[2, 1], [1, 1], [1, 1]]
    assert np.isfinite(a["chunk_written_at"]).all()
