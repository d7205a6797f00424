"""atlas.block's helpers: points as Params, the engine's fields taken from BatchResult."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from bistable_sim.atlas import block
from bistable_sim.core import batch
from bistable_sim.core.params import Params


def test_points_are_the_params_replace_would_make():
    base = Params(alpha=3.0, zeta=0.01)
    V = np.repeat(np.linspace(0.05, 2.0, 4), 3)
    n = np.tile(np.array([0.2, 1, 4]), 4)  # ints too
    made = block._params_list({"V": V, "n": n}, base)
    ref = [base.replace(V=float(V[i]), n=float(n[i])) for i in range(12)]
    assert made == ref
    assert [hash(p) for p in made] == [hash(p) for p in ref]
    assert all(p.__dict__ == q.__dict__ and type(p.n) is float for p, q in zip(made, ref, strict=True))


@pytest.mark.parametrize(("points", "fragment"), [
    ({"V": np.array([0.3, -1.0])}, "V must be finite and in"),
    ({"mu_k": np.array([0.3, 0.7])}, "mu_k must be in [0, mu_s]"),
    ({"n": np.array([1.0, np.nan])}, "n must be finite"),
])
def test_bad_points_raise_as_replace_does(points, fragment):
    with pytest.raises(ValueError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        block._params_list(points, Params())


def test_engine_fields_are_batch_results():
    assert block.ENGINE_FIELDS == tuple(f.name for f in fields(batch.BatchResult))
    stored = {block._STORE_NAMES.get(name, name) for name in block.ENGINE_FIELDS}
    assert stored <= set(block.VARIABLES) and stored <= {f.name for f in fields(block.BlockResult)}
    empty = block._not_computed(2)
    for name in block.ENGINE_FIELDS:
        dtype = np.dtype(block.VARIABLES[block._STORE_NAMES.get(name, name)][1])
        assert empty[name].dtype == dtype and empty[name].shape == (2, len(block.STARTS))
        assert (np.isnan(empty[name]) if dtype.kind == "f" else empty[name] == -1).all()


def _whole(spec):
    """Every figure of the grid ``spec``, block by block as the engine computes them."""
    from bistable_sim.atlas import engine

    out = {}
    for index in spec.blocks():
        result = engine.block_task(spec.block_points(index), spec.base_params(), False, engine.block_lead(spec, index))
        where = spec.block_slices(index)
        shape = tuple(s.stop - s.start for s in where)
        for name, value in result.as_dict().items():
            if name not in out:
                out[name] = np.zeros(spec.shape + value.shape[1:], dtype=value.dtype)
            out[name][where] = value.reshape(shape + value.shape[1:])
    return out


def test_slip_cycles_do_not_depend_on_the_blocks_and_agree_with_find_slip_cycle():
    from bistable_sim.atlas.grid import parse_grid
    from bistable_sim.core import orbits

    grid = ["V=0.05:2.0:40", "n=0.6,3.0"]
    fixed = ["alpha=3", "zeta=0.01"]
    whole = _whole(parse_grid(grid, fixed, [40, 2]))
    # blocks starting between chain anchors (7, 14, ...: CHAIN_LENGTH is 32) run the same chains
    cut = _whole(parse_grid(grid, fixed, [7, 1]))
    for name, value in whole.items():
        assert np.array_equal(value, cut[name], equal_nan=True), name
    # each chained cycle is find_slip_cycle's to the scan's tolerance
    found = 0
    for j, n in enumerate((0.6, 3.0)):
        for i, V in enumerate(np.linspace(0.05, 2.0, 40)):
            p = Params(alpha=3.0, zeta=0.01, V=float(V), n=n)
            for slot, around in ((0, "left"), (2, "right")):
                if whole["equilibrium_count"][i, j] == 1 and not np.isfinite(whole["equilibrium_z"][i, j, slot]):
                    continue
                cycle = orbits.find_slip_cycle(p, around)
                amplitude = whole["cycle_amplitude"][i, j, slot]
                if cycle is None:
                    assert np.isnan(amplitude), (V, n, around)
                    continue
                found += 1
                assert abs(amplitude - 0.5 * (cycle.z_max - cycle.z_min)) < 1e-12, (V, n, around)
            z0, _ = orbits.default_start(p)
            assert abs(whole["start_z"][i, j, 0] - z0) < 1e-12, (V, n)
    assert found >= 30


def test_engine_sinks_are_cores_to_a_few_ulps():
    from bistable_sim.atlas.equilibria import find_block_equilibria
    from bistable_sim.core import orbits

    # three equilibria with 0, 1 or 2 sinks, one equilibrium (a sink or not), both sides of the n-fold
    V = np.repeat([0.1, 0.33, 0.5, 1.2, 1.9], 4)
    n = np.tile([0.3, 1.0, 2.7, 3.9], 5)
    params = block._params_list({"V": V, "n": n}, Params(alpha=3.0, zeta=0.01))
    eq = find_block_equilibria(**{name: np.array([getattr(p, name) for p in params]) for name in block._COLUMNS})
    assert set(eq.count.tolist()) == {1, 3}
    given = block._engine_sinks(params, eq)
    counts = set()
    for p in params:
        named = orbits._named_equilibria(p)
        expected = [(name, named[name]) for name in ("left", "right")
                    if name in named and named[name].kind in ("spiral_sink", "node_sink")]
        got = given[p]
        counts.add((len(named), len(got)))
        assert [s.name for s in got] == [name for name, _ in expected], p
        for sink, (name, e) in zip(got, expected, strict=True):
            assert abs(sink.z - e.z) < 1e-12 and abs(sink.contact_force - e.contact_force) < 1e-12, p
            assert abs(sink.fence - orbits._fence(named, name)) < 1e-12, p
    assert len({got for _, got in counts}) >= 3  # points with 0, 1 and 2 sinks


def test_trapped_starts_change_nothing_the_atlas_stores(monkeypatch):
    """Two whole V-lines of the bench's map with and without the sink trap (``batch_kernel.trapped``): every array equal."""
    from bistable_sim.core import batch_kernel
    from bistable_sim.core.attractors import Attractor

    V = np.linspace(0.05, 2.0, 256)
    points = {"V": np.concatenate([V, V]), "n": np.repeat(np.linspace(0.2, 4.0, 256)[[32, 160]], 256)}
    base = Params(alpha=3.0, zeta=0.01)
    fast = block.compute_block(points, base).as_dict()
    classify = batch_kernel.classify
    monkeypatch.setattr(batch_kernel, "classify", lambda *args: classify(*args, False))
    slow = block.compute_block(points, base).as_dict()
    for name, value in fast.items():
        assert np.array_equal(value, slow[name], equal_nan=True), name
    # the left start reaches a left sink with no slip cycle around it (the trap's case) at many points
    left = block.STARTS.index("left")
    at_sink = fast["attractor"][:, left] == Attractor.EQUILIBRIUM.code
    assert np.sum(at_sink & np.isnan(fast["cycle_amplitude"][:, 0])) >= 100
