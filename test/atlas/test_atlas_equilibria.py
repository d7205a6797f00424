"""The vectorised equilibria agree with core.equilibria point by point."""

from __future__ import annotations

import numpy as np

from bistable_sim.atlas.equilibria import KIND_CODES, SLOTS, find_block_equilibria
from bistable_sim.core.equilibria import find_equilibria, label_equilibria
from bistable_sim.core.params import Params

KIND_NAMES = {code: kind for kind, code in KIND_CODES.items()}


def test_block_equilibria_match_core():
    rng = np.random.default_rng(13)
    k = 400
    cols = {
        "zeta": rng.uniform(0.0, 0.2, k), "alpha": rng.uniform(1.05, 6.0, k), "n": rng.uniform(0.1, 5.0, k),
        "V": rng.uniform(0.0, 3.0, k), "mu_s": rng.uniform(0.4, 0.8, k), "mu_k": rng.uniform(0.1, 0.4, k),
        "d": rng.uniform(1.0, 40.0, k),
    }
    block = find_block_equilibria(**cols)
    counts = set()
    for i in range(k):
        p = Params(**{name: float(v[i]) for name, v in cols.items()})
        eqs = find_equilibria(p)
        named = label_equilibria(eqs)
        counts.add(len(eqs))
        assert block.count[i] == len(eqs)
        if "single" in named:
            slots = [j for j in range(3) if np.isfinite(block.z[i, j])]
            assert len(slots) == 1 and slots[0] in (0, 2)
            named = {SLOTS[slots[0]]: named["single"]}
        for j, slot in enumerate(SLOTS):
            if slot not in named:
                assert np.isnan(block.z[i, j]) and block.kind[i, j] == -1
                continue
            eq = named[slot]
            assert abs(block.z[i, j] - eq.z) <= 1e-13 * max(1.0, abs(eq.z))
            assert KIND_NAMES[int(block.kind[i, j])] == eq.kind
            lam = eq.eigenvalues[0]
            assert abs(block.eig_real[i, j] - lam.real) <= 1e-11 and abs(block.eig_imag[i, j] - lam.imag) <= 1e-11
            assert abs(block.contact_force[i, j] - eq.contact_force) <= 1e-12
    assert counts == {1, 3}  # the sample covers both cases


def test_single_equilibrium_continues_its_branch():
    # Beyond the n-fold at V = 0.5 (left and saddle merge) the survivor is the right branch.
    low, high = find_block_equilibria(0.01, 3.0, np.array([2.7, 2.85]), 0.5, 0.6, 0.3, 20.0).z
    assert np.isfinite(low).all()
    assert np.isnan(high[:2]).all() and abs(high[2] - low[2]) < 0.1
