"""
The atlas grid: axes ``NAME=LO:HI:COUNT`` (or ``NAME=V1,V2,...``), fixed values, chunking.

Grid parameters are the dimensionless fields of ``core.params.Params`` (``GRID_PARAMS``). Every
value is checked against ``PARAM_RANGES`` where it enters, and ``mu_k <= mu_s`` at every grid
corner (the constraint is linear, so the corners decide). The grid is the outer product of the
axes in the order given; it is cut into blocks of ``chunk`` points per axis, which are both the
Dask tasks and the Zarr chunks (by default whole V-lines, ``default_chunks``).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bistable_sim.atlas.errors import AtlasError
from bistable_sim.core.params import Params, check_value, describe_range

GRID_PARAMS = ("zeta", "alpha", "n", "V", "mu_s", "mu_k", "d")
MAX_AXIS_POINTS = 100_000
MAX_POINTS = 100_000_000
# Points per block when --chunk is not given: about this many (the Dask task size) ...
BLOCK_POINTS = 256
# ... or, with V on an axis, whole V-lines (up to this many points) and about this many points: a
# block's points along V share their Hopf scan and chain their slip-cycle searches (atlas.block).
V_BLOCK_POINTS = 512

_NAME = re.compile(r"^\s*([A-Za-z_]\w*)\s*=\s*(.*?)\s*$")


@dataclass(frozen=True)
class Axis:
    """One grid axis: a parameter name and its increasing values (dimensionless)."""

    name: str
    values: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """Return ``{"name", "values"}`` (JSON-able)."""
        return {"name": self.name, "values": list(self.values)}


def _split(text: str, what: str) -> tuple[str, str]:
    match = _NAME.match(text)
    if match is None:
        raise AtlasError(f"malformed {what} {text!r}: expected NAME=VALUE")
    name, rest = match.groups()
    if name not in GRID_PARAMS:
        raise AtlasError(f"unknown parameter {name!r} in {what} {text!r}; allowed: {', '.join(GRID_PARAMS)}")
    return name, rest


def _number(name: str, text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise AtlasError(f"malformed number {text!r} in {spec!r}") from None
    try:
        return check_value(name, value)
    except ValueError as err:
        raise AtlasError(f"{err} (in {spec!r})") from None


def parse_axis(text: str) -> Axis:
    """
    Parse ``NAME=LO:HI:COUNT`` (``COUNT`` evenly spaced values, ends included) or ``NAME=V1,V2,...``.

    ``LO < HI`` unless ``COUNT`` is 1 (then ``LO == HI``); listed values must increase. Raises
    :class:`AtlasError` with a one-line message naming the bad part and the allowed range.
    """
    name, rest = _split(text, "grid spec")
    if ":" in rest:
        parts = rest.split(":")
        if len(parts) != 3:
            raise AtlasError(f"malformed grid spec {text!r}: expected NAME=LO:HI:COUNT")
        lo, hi = _number(name, parts[0], text), _number(name, parts[1], text)
        try:
            count = int(parts[2])
        except ValueError:
            raise AtlasError(f"malformed point count {parts[2]!r} in {text!r}: expected an integer") from None
        if not 1 <= count <= MAX_AXIS_POINTS:
            raise AtlasError(f"point count must be in [1, {MAX_AXIS_POINTS}], got {count} in {text!r}")
        if count == 1 and lo != hi:
            raise AtlasError(f"one point needs LO == HI, got {text!r}")
        if count > 1 and not lo < hi:
            raise AtlasError(f"need LO < HI in {text!r}")
        values = np.linspace(lo, hi, count)
    else:
        items = [item for item in rest.split(",")]
        if not rest or any(not item.strip() for item in items):
            raise AtlasError(f"malformed grid spec {text!r}: expected NAME=LO:HI:COUNT or NAME=V1,V2,...")
        values = np.array([_number(name, item, text) for item in items])
        if len(values) > MAX_AXIS_POINTS:
            raise AtlasError(f"point count must be in [1, {MAX_AXIS_POINTS}], got {len(values)} in {text!r}")
        if np.any(np.diff(values) <= 0.0):
            raise AtlasError(f"listed values must increase in {text!r}")
    return Axis(name, tuple(float(v) for v in values))


def parse_fixed(text: str) -> tuple[str, float]:
    """Parse ``NAME=VALUE`` (a parameter held fixed over the grid)."""
    name, rest = _split(text, "fixed value")
    return name, _number(name, rest, text)


def default_chunk(ndim: int) -> int:
    """Return the block length per axis when none is given and V is not an axis: about ``BLOCK_POINTS`` points a block."""
    return max(1, round(BLOCK_POINTS ** (1.0 / max(ndim, 1))))


def default_chunks(axes: Sequence[Axis]) -> list[int]:
    """
    Return the block lengths when none are given.

    With ``V`` on an axis: the whole ``V`` axis (at most ``V_BLOCK_POINTS`` values), then the
    other axes in order as long as the block stays within ``V_BLOCK_POINTS`` points; otherwise
    ``default_chunk`` on every axis.
    """
    names = [a.name for a in axes]
    if "V" not in names:
        return [default_chunk(len(axes))] * len(axes)
    budget = V_BLOCK_POINTS
    chunk = [1] * len(axes)
    v = names.index("V")
    chunk[v] = min(len(axes[v].values), budget)
    budget //= chunk[v]
    for i, axis in enumerate(axes):
        if i != v:
            chunk[i] = max(1, min(len(axis.values), budget))
            budget //= chunk[i]
    return chunk


@dataclass(frozen=True)
class GridSpec:
    """
    A validated grid: ``axes`` (the store's dimensions, in order), ``fixed`` values, ``chunk``.

    Parameters neither on an axis nor fixed take the ``Params`` defaults (the paper's values).
    """

    axes: tuple[Axis, ...]
    fixed: tuple[tuple[str, float], ...]
    chunk: tuple[int, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Axis names, in order."""
        return tuple(a.name for a in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values per axis."""
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        """Number of grid points."""
        return math.prod(self.shape)

    @property
    def block_shape(self) -> tuple[int, ...]:
        """Number of blocks per axis."""
        return tuple(-(-n // c) for n, c in zip(self.shape, self.chunk, strict=True))

    def base_params(self) -> Params:
        """Return ``Params`` with the fixed values (defaults elsewhere; axis fields at their defaults)."""
        return Params(**dict(self.fixed))

    def blocks(self) -> Iterator[tuple[int, ...]]:
        """Yield every block index (C order)."""
        yield from itertools.product(*(range(b) for b in self.block_shape))

    def block_slices(self, index: Sequence[int]) -> tuple[slice, ...]:
        """Return the grid slices covered by block ``index``."""
        return tuple(
            slice(i * c, min((i + 1) * c, n)) for i, c, n in zip(index, self.chunk, self.shape, strict=True)
        )

    def block_points(self, index: Sequence[int]) -> dict[str, np.ndarray]:
        """Return ``{name: values}`` of every point of block ``index`` (each shape (k,), C order)."""
        slices = self.block_slices(index)
        values = [np.asarray(a.values)[s] for a, s in zip(self.axes, slices, strict=True)]
        mesh = np.meshgrid(*values, indexing="ij")
        return {a.name: m.ravel() for a, m in zip(self.axes, mesh, strict=True)}

    def as_dict(self) -> dict[str, Any]:
        """Return the spec as plain data (stored in the atlas's attributes)."""
        return {"axes": [a.as_dict() for a in self.axes], "fixed": dict(self.fixed), "chunk": list(self.chunk)}

    def to_json(self) -> str:
        """Return :meth:`as_dict` as canonical JSON."""
        return json.dumps(self.as_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> GridSpec:
        """Rebuild a spec from :meth:`as_dict` (validated again)."""
        axes = [Axis(a["name"], tuple(float(v) for v in a["values"])) for a in data["axes"]]
        return make_grid(axes, dict(data["fixed"]), list(data["chunk"]))


def make_grid(axes: Sequence[Axis], fixed: Mapping[str, float], chunk: Sequence[int] | None = None) -> GridSpec:
    """
    Validate axes, fixed values and chunk lengths together and return the :class:`GridSpec`.

    Checks: at least one axis, no parameter twice, no more than ``MAX_POINTS`` points, every value
    in its range, ``mu_k <= mu_s`` at every corner, chunk lengths >= 1 (one for all axes or one each).
    """
    if not axes:
        raise AtlasError("need at least one --grid axis")
    names = [a.name for a in axes]
    for name in names:
        if names.count(name) > 1:
            raise AtlasError(f"parameter {name!r} is given as a grid axis twice")
        if name in fixed:
            raise AtlasError(f"parameter {name!r} is both a grid axis and --fixed")
    for axis in axes:
        for v in axis.values:
            try:
                check_value(axis.name, v)
            except ValueError as err:
                raise AtlasError(str(err)) from None
    size = math.prod(len(a.values) for a in axes)
    if size > MAX_POINTS:
        raise AtlasError(f"the grid has {size} points; at most {MAX_POINTS} are allowed")
    base = dict(fixed)
    for name, value in base.items():
        if name not in GRID_PARAMS:
            raise AtlasError(f"unknown parameter {name!r}; allowed: {', '.join(GRID_PARAMS)}")
        try:
            base[name] = check_value(name, value)
        except ValueError as err:
            raise AtlasError(str(err)) from None
    for corner in itertools.product(*((a.values[0], a.values[-1]) for a in axes)):
        try:
            Params(**base, **dict(zip(names, corner, strict=True)))
        except ValueError as err:
            where = ", ".join(f"{k}={v:g}" for k, v in zip(names, corner, strict=True))
            raise AtlasError(f"{err} at the grid corner {where}") from None
    if chunk is None or len(chunk) == 0:
        chunk = default_chunks(axes)
    elif len(chunk) == 1:
        chunk = list(chunk) * len(axes)
    if len(chunk) != len(axes):
        raise AtlasError(f"--chunk needs one length or one per axis ({len(axes)}), got {len(chunk)}")
    for c in chunk:
        if not isinstance(c, int) or not 1 <= c <= MAX_AXIS_POINTS:
            raise AtlasError(f"chunk length must be an integer in [1, {MAX_AXIS_POINTS}], got {c!r}")
    chunk = [min(c, len(a.values)) for c, a in zip(chunk, axes, strict=True)]
    return GridSpec(tuple(axes), tuple(sorted(base.items())), tuple(chunk))


def parse_grid(grids: Sequence[str], fixed: Sequence[str] = (), chunk: Sequence[int] | None = None) -> GridSpec:
    """Parse ``--grid`` and ``--fixed`` texts and validate them (:func:`make_grid`)."""
    axes = [parse_axis(text) for text in grids]
    values: dict[str, float] = {}
    for text in fixed:
        name, value = parse_fixed(text)
        if name in values:
            raise AtlasError(f"parameter {name!r} is fixed twice")
        values[name] = value
    return make_grid(axes, values, chunk)


def describe(name: str) -> str:
    """Return ``name`` with its allowed range, for help texts."""
    return f"{name} in {describe_range(name)}"
