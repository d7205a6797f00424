"""Grid specs: parsing, validation against the parameter ranges, blocks."""

from __future__ import annotations

import numpy as np
import pytest

from bistable_sim.atlas.errors import AtlasError
from bistable_sim.atlas.grid import parse_axis, parse_grid


def test_range_and_list_axes():
    axis = parse_axis("V=0.05:2.0:256")
    assert axis.name == "V" and len(axis.values) == 256
    assert axis.values[0] == 0.05 and axis.values[-1] == 2.0
    assert np.allclose(np.diff(axis.values), (2.0 - 0.05) / 255)
    assert parse_axis("n=1,2.5,3").values == (1.0, 2.5, 3.0)
    assert parse_axis("alpha=3:3:1").values == (3.0,)


def test_grid_blocks_cover_every_point_once():
    spec = parse_grid(["V=0.1:0.5:5", "n=1:3:3"], ["zeta=0.05"], [2])
    assert spec.shape == (5, 3) and spec.chunk == (2, 2) and spec.block_shape == (3, 2)
    assert spec.base_params().zeta == 0.05
    seen = np.zeros(spec.shape, dtype=int)
    for index in spec.blocks():
        slices = spec.block_slices(index)
        seen[slices] += 1
        points = spec.block_points(index)
        assert set(points) == {"V", "n"}
        assert len(points["V"]) == seen[slices].size
    assert (seen == 1).all()


def test_default_chunk_is_about_256_points_or_whole_V_lines():
    assert parse_grid(["n=1:2:300", "alpha=2:3:300"]).chunk == (16, 16)
    assert parse_grid(["n=1:2:3"]).chunk == (3,)
    # with V: whole V-lines, about 512 points a block
    assert parse_grid(["V=0.1:1:3"]).chunk == (3,)
    assert parse_grid(["V=0.1:1:256", "n=1:2:256"]).chunk == (256, 2)
    assert parse_grid(["n=1:2:256", "V=0.1:1:256"]).chunk == (2, 256)
    assert parse_grid(["V=0.1:1:48", "n=1:2:36", "alpha=2:3:5"]).chunk == (48, 10, 1)
    assert parse_grid(["V=0.1:1:2000", "n=1:2:3"]).chunk == (512, 1)
    assert parse_grid(["V=0.1:1:20", "n=1:2:3", "alpha=2:3:40"]).chunk == (20, 3, 8)


@pytest.mark.parametrize(
    ("grids", "fixed", "fragment"),
    [
        (["V=0.1:1"], [], "NAME=LO:HI:COUNT"),
        (["V"], [], "NAME=VALUE"),
        (["V=a:1:3"], [], "malformed number 'a'"),
        (["V=0.1:1:x"], [], "malformed point count"),
        (["V=0.1:1:0"], [], "point count must be in [1, 100000]"),
        (["V=1:0.1:4"], [], "need LO < HI"),
        (["V=0.1:0.2:1"], [], "one point needs LO == HI"),
        (["V=0.3,0.2"], [], "must increase"),
        (["V=0.1,,0.2"], [], "malformed grid spec"),
        (["omega=1:2:3"], [], "unknown parameter 'omega'"),
        (["speed=1:2:3"], [], "unknown parameter 'speed'"),
        (["V=0.1:60:4"], [], "V must be finite and in [0, 50], got 60.0"),
        (["alpha=0.5:3:4"], [], "alpha must be finite and in (1, 100]"),
        (["V=nan:1:3"], [], "V must be finite"),
        (["V=0.1:1:3", "V=0.1:1:3"], [], "grid axis twice"),
        (["V=0.1:1:3"], ["V=0.3"], "both a grid axis and --fixed"),
        (["V=0.1:1:3"], ["n=-1"], "n must be finite and in [0, 1000]"),
        (["V=0.1:1:3"], ["zeta=0.1", "zeta=0.2"], "fixed twice"),
        (["mu_k=0.1:0.8:3"], [], "mu_k must be in [0, mu_s]"),
        ([], [], "at least one --grid axis"),
    ],
)
def test_bad_specs_are_one_line_errors(grids, fixed, fragment):
    with pytest.raises(AtlasError) as err:
        parse_grid(grids, fixed)
    message = str(err.value)
    assert fragment in message
    assert "\n" not in message


def test_bad_chunk():
    with pytest.raises(AtlasError, match="one length or one per axis"):
        parse_grid(["V=0.1:1:3", "n=1:2:3"], [], [1, 2, 3])
