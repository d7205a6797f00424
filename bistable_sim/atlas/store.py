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


class _ChunkFiles:
    """
    Whole chunks of one zarr 3 array written as zarr writes them, without its event loop.

    For arrays whose codecs are ``bytes`` (little-endian, or one-byte types) then ``zstd`` (what ``create_store``
    makes): a chunk is padded with the fill value to the chunk shape, encoded with numcodecs'
    ``Zstd`` at the array's level (the codec zarr's ``ZstdCodec`` runs), and written to a temporary
    file renamed onto its key (as zarr's ``LocalStore``); a chunk equal to the fill value everywhere
    is not stored (zarr's default ``write_empty_chunks=False``). The files are zarr's byte for byte
    (a test compares them). zarr's own path costs ~20 ms of CPU for an atlas block's 27 chunks,
    most of it its event loop; this ~2 ms.
    """

    def __init__(self, root: Path, array: Any) -> None:
        from numcodecs import Zstd

        meta = array.metadata
        self.root = root
        self.meta = meta
        self.shape = tuple(meta.chunk_grid.chunk_shape)
        self.dtype = np.dtype(array.dtype).newbyteorder("<")
        self.fill = meta.fill_value
        zstd_codec = meta.codecs[1]
        self.codec = Zstd(level=zstd_codec.level, checksum=zstd_codec.checksum)

    @staticmethod
    def supports(array: Any) -> bool:
        """Tell whether ``array``'s chunks can be written here: codecs ``bytes`` (little-endian), ``zstd``."""
        from zarr.codecs import BytesCodec, ZstdCodec

        codecs = array.metadata.codecs
        if len(codecs) != 2 or not isinstance(codecs[0], BytesCodec) or not isinstance(codecs[1], ZstdCodec):
            return False
        endian = codecs[0].endian
        # one-byte types have no byte order
        return endian.value == "little" if endian is not None else np.dtype(array.dtype).itemsize == 1

    def write(self, chunk: Sequence[int], data: np.ndarray) -> None:
        """Write ``data`` (at most the chunk shape; the rest is fill) as chunk ``chunk``."""
        if data.shape == self.shape:
            full = np.ascontiguousarray(data, dtype=self.dtype)
        else:
            full = np.full(self.shape, self.fill, dtype=self.dtype)
            full[tuple(slice(0, n) for n in data.shape)] = data
        path = self.root / self.meta.encode_chunk_key(tuple(chunk))
        fill = np.asarray(self.fill)
        empty = np.isnan(full).all() if fill.dtype.kind == "f" and np.isnan(fill) else bool((full == fill).all())
        if empty:
            path.unlink(missing_ok=True)
            return
        blob = self.codec.encode(full.tobytes())
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
        try:
            tmp.write_bytes(blob)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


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
        every = [*self.arrays.values(), self.writes, self.written_at]
        self._files: dict[str, _ChunkFiles] | None = None
        if all(_ChunkFiles.supports(a) for a in every):
            self._files = {a.basename: _ChunkFiles(Path(path) / a.basename, a) for a in every}

    def done(self) -> np.ndarray:
        """Return the finished-block mask, shape ``spec.block_shape``."""
        return np.asarray(self.writes[...]) > 0

    def write(self, index: Sequence[int], result: atlas_block.BlockResult) -> None:
        """Write block ``index``'s results, then count the write (``chunk_writes += 1``)."""
        slices = self.spec.block_slices(index)
        shape = tuple(s.stop - s.start for s in slices)
        where = tuple(slice(i, i + 1) for i in index)
        count = self._counts[where] + 1
        stamp = np.full(count.shape, time.time())
        if self._files is None:
            self._write_with_zarr(result, slices, shape, where, stamp)
        else:
            for name, (extra, _dtype, _attrs) in atlas_block.VARIABLES.items():
                data = getattr(result, name).reshape(shape + ((3,) if extra else ()))
                self._files[name].write(tuple(index) + ((0,) if extra else ()), data)
            self._files["chunk_written_at"].write(index, stamp)
        # The counter last: it is what marks the block finished.
        if self._files is None:
            self.writes[where] = count
        else:
            self._files["chunk_writes"].write(index, count)
        self._counts[where] = count

    def _write_with_zarr(
        self, result: atlas_block.BlockResult, slices: tuple[slice, ...], shape: tuple[int, ...],
        where: tuple[slice, ...], stamp: np.ndarray,
    ) -> None:
        """Write the block's data and time stamp through zarr (stores whose codecs ``_ChunkFiles`` does not know)."""
        import asyncio

        from zarr.core.sync import sync

        writes = [
            self.arrays[name].async_array.setitem(slices, getattr(result, name).reshape(shape + ((3,) if extra else ())))
            for name, (extra, _dtype, _attrs) in atlas_block.VARIABLES.items()
        ]
        writes.append(self.written_at.async_array.setitem(where, stamp))

        async def write_all() -> None:
            # One trip through zarr's event loop for all the variables (one at a time: ~2x the CPU).
            await asyncio.gather(*writes)

        sync(write_all())


def open_atlas(path: Path) -> Any:
    """Open an atlas as an ``xarray.Dataset`` (lazy; partial atlases read with missing values)."""
    import xarray as xr

    read_attrs(path)
    return xr.open_zarr(path, consolidated=False, zarr_format=3)
