"""
The atlas's Zarr store: an xarray Dataset written block by block, with per-chunk bookkeeping.

Layout: one dimension per grid axis (its values as the coordinate), plus ``equilibrium``
(``left``, ``saddle``, ``right``) and ``start`` (``STARTS``). Data variables are
``block.VARIABLES``; integer codes carry CF ``flag_values``/``flag_meanings`` and ``_FillValue``
-1 (absent, or not yet computed), floats NaN. The store is created with all metadata first
(``xarray.Dataset.to_zarr(compute=False)``), so it is readable while chunks are still missing;
each finished block is then written into its own chunk of every variable, and only after its data
``chunk_written_at`` (Unix time) is set and, last, ``chunk_writes`` (one int32 per block, dims
``block_<axis>``) incremented. A block counts as finished when ``chunk_writes > 0``;
``--resume`` skips those, so a chunk is computed more than once only if a crash came between its
data and its counter (its counter then shows it).
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim.atlas import block as atlas_block
from bistable_sim.atlas.equilibria import SLOTS, kind_flag_attributes
from bistable_sim.atlas.errors import AtlasError
from bistable_sim.atlas.grid import GridSpec
from bistable_sim.atlas.regimes import flag_attributes as regime_flags
from bistable_sim.core.attractors import flag_attributes as attractor_flags
from bistable_sim.core.batch import BatchStatus

FORMAT = "bistable_sim.atlas/1"
_VERSIONED = ("bistable_sim", "numpy", "scipy", "dask", "distributed", "xarray", "zarr")
_FLAGS = {
    "equilibrium_kind": kind_flag_attributes,
    "attractor": attractor_flags,
    "regime": regime_flags,
    "hopf_criticality": lambda: {
        "flag_values": list(range(len(atlas_block.HOPF_CRITICALITY))),
        "flag_meanings": " ".join(atlas_block.HOPF_CRITICALITY),
    },
    "overshoot": lambda: {"flag_values": [0, 1], "flag_meanings": "no yes"},
    "status": lambda: {"flag_values": [s.value for s in BatchStatus], "flag_meanings": " ".join(s.name.lower() for s in BatchStatus)},
    "detachment": lambda: {"flag_values": [0, 1], "flag_meanings": "no yes"},
}


def versions() -> dict[str, str]:
    """Return the versions of the package and the libraries that made the store."""
    out = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def check_out_path(path: Path, *, resume: bool) -> None:
    """
    Check that ``path`` can take a new atlas (``resume=False``) or holds one to resume; write nothing.

    Raises :class:`AtlasError`: the parent folder is missing or not writable; ``path`` exists (a new
    run never overwrites); ``path`` is not an atlas store; ``--resume`` of a missing store.
    """
    parent = path.absolute().parent
    if parent.exists() and not parent.is_dir():
        raise AtlasError(f"cannot write {str(path)!r}: {str(parent)!r} is not a folder")
    if not parent.is_dir():
        raise AtlasError(f"cannot write {str(path)!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise AtlasError(f"cannot write {str(path)!r}: the folder {str(parent)!r} is not writable")
    if resume:
        if not path.exists():
            raise AtlasError(f"no atlas at {str(path)!r} to resume")
        read_attrs(path)
        missing = [name for name in (*atlas_block.VARIABLES, "chunk_writes") if not (path / name / "zarr.json").exists()]
        if missing:
            raise AtlasError(f"{str(path)!r} lacks the variables {', '.join(missing)} (made by another version); "
                             "start a new atlas")
        if not os.access(path, os.W_OK | os.X_OK):
            raise AtlasError(f"cannot write {str(path)!r}: not writable")
        return
    if path.exists() or path.is_symlink():
        try:
            read_attrs(path)
        except AtlasError:
            raise AtlasError(f"{str(path)!r} exists and is not an atlas store; choose another --out") from None
        raise AtlasError(f"the atlas {str(path)!r} exists; pass --resume to finish it or choose another --out")


def read_attrs(path: Path) -> dict[str, Any]:
    """Return the atlas attributes of the store at ``path`` (:class:`AtlasError` if it is not one)."""
    meta = path / "zarr.json"
    try:
        attrs = json.loads(meta.read_text())["attributes"]
    except (OSError, ValueError, KeyError, TypeError):
        raise AtlasError(f"{str(path)!r} is not an atlas store (no readable zarr.json)") from None
    if not isinstance(attrs, dict) or attrs.get("format") != FORMAT:
        raise AtlasError(f"{str(path)!r} is not an atlas store (format is not {FORMAT!r})")
    return attrs


def spec_of(path: Path) -> tuple[GridSpec, bool]:
    """Return the grid spec and the ``attractors`` flag an existing atlas was made with."""
    attrs = read_attrs(path)
    try:
        return GridSpec.from_dict(json.loads(attrs["grid_spec"])), bool(attrs["attractors"])
    except (KeyError, ValueError, TypeError) as err:
        raise AtlasError(f"{str(path)!r} has an unreadable grid spec: {err}") from None


def create_store(path: Path, spec: GridSpec, *, attractors: bool, command: Sequence[str] = ()) -> None:
    """Create the store's metadata, coordinates and empty variables (``mode='w-'``: never overwrites)."""
    import dask.array as da
    import xarray as xr

    dims = spec.names
    coords: dict[str, Any] = {a.name: (a.name, np.asarray(a.values)) for a in spec.axes}
    coords["equilibrium"] = ("equilibrium", np.array(SLOTS, dtype=object))
    coords["start"] = ("start", np.array(atlas_block.STARTS, dtype=object))
    data_vars: dict[str, Any] = {}
    encoding: dict[str, dict[str, Any]] = {}
    for name, (extra, dtype, attrs) in atlas_block.VARIABLES.items():
        shape = spec.shape + ((3,) if extra else ())
        chunks = spec.chunk + ((3,) if extra else ())
        fill = -1 if dtype.startswith("int") else np.nan
        arr = da.full(shape, fill, dtype=dtype, chunks=chunks)
        var_attrs = dict(attrs)
        if name in _FLAGS:
            var_attrs.update(_FLAGS[name]())
        data_vars[name] = (dims + ((extra,) if extra else ()), arr, var_attrs)
        encoding[name] = {"chunks": chunks, "_FillValue": fill, "fill_value": fill}
    block_dims = tuple(f"block_{n}" for n in dims)
    ones = (1,) * len(dims)
    data_vars["chunk_writes"] = (
        block_dims, da.zeros(spec.block_shape, dtype="int32", chunks=ones),
        {"long_name": "times this block was written (0: not yet)"},
    )
    data_vars["chunk_written_at"] = (
        block_dims, da.full(spec.block_shape, np.nan, chunks=ones),
        {"long_name": "when this block was last written", "units": "seconds since 1970-01-01T00:00:00Z"},
    )
    encoding["chunk_writes"] = {"chunks": ones, "_FillValue": None}
    encoding["chunk_written_at"] = {"chunks": ones, "_FillValue": np.nan}
    ds = xr.Dataset(data_vars, coords=coords)
    base = spec.base_params()
    ds.attrs = {
        "format": FORMAT,
        "title": "bistable_sim parameter atlas",
        "grid_spec": spec.to_json(),
        "grid": " ".join(
            f"{a.name}={a.values[0]:g}:{a.values[-1]:g}:{len(a.values)}" for a in spec.axes
        ),
        "params": json.dumps({k: v for k, v in base.as_dict().items() if k not in dims}, sort_keys=True),
        "attractors": int(attractors),
        "engine": atlas_block.ENGINE,
        "starts": json.dumps(list(atlas_block.STARTS)),
        "starts_doc": atlas_block.STARTS_DOC,
        "regime_doc": "see bistable_sim.atlas.regimes",
        "versions": json.dumps(versions(), sort_keys=True),
        "command": " ".join(command),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    try:
        ds.to_zarr(path, mode="w-", compute=False, consolidated=False, encoding=encoding, zarr_format=3)
    except (OSError, ValueError) as err:
        raise AtlasError(f"cannot create {str(path)!r}: {err}") from None


class StoreWriter:
    """Write finished blocks into an existing atlas store (the client is the only writer)."""

    def __init__(self, path: Path, spec: GridSpec) -> None:
        import zarr

        self.spec = spec
        self.group = zarr.open_group(str(path), mode="r+", zarr_format=3)
        self.arrays = {name: self.group[name] for name in atlas_block.VARIABLES}
        self.writes = self.group["chunk_writes"]
        self.written_at = self.group["chunk_written_at"]
        # The client is the only writer: the counters are read once and kept here.
        self._counts = np.array(self.writes[...])

    def done(self) -> np.ndarray:
        """Return the finished-block mask, shape ``spec.block_shape``."""
        return np.asarray(self.writes[...]) > 0

    def write(self, index: Sequence[int], result: atlas_block.BlockResult) -> None:
        """Write block ``index``'s results, then count the write (``chunk_writes += 1``)."""
        import asyncio

        from zarr.core.sync import sync

        slices = self.spec.block_slices(index)
        shape = tuple(s.stop - s.start for s in slices)
        writes = [
            self.arrays[name].async_array.setitem(slices, getattr(result, name).reshape(shape + ((3,) if extra else ())))
            for name, (extra, _dtype, _attrs) in atlas_block.VARIABLES.items()
        ]

        where = tuple(slice(i, i + 1) for i in index)
        count = self._counts[where] + 1
        writes.append(self.written_at.async_array.setitem(where, np.full(count.shape, time.time())))

        async def write_all() -> None:
            # One trip through zarr's event loop for all the variables (one at a time: ~2x the CPU).
            await asyncio.gather(*writes)

        sync(write_all())
        # The counter last: it is what marks the block finished.
        self.writes[where] = count
        self._counts[where] = count


def open_atlas(path: Path) -> Any:
    """Open an atlas as an ``xarray.Dataset`` (lazy; partial atlases read with missing values)."""
    import xarray as xr

    read_attrs(path)
    return xr.open_zarr(path, consolidated=False, zarr_format=3)
