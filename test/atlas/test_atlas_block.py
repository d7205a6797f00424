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
