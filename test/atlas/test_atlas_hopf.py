"""atlas.hopf: core.bifurcation.find_hopf with its scan vectorised over many parameter sets, the same points."""

from __future__ import annotations

import numpy as np

from bistable_sim.atlas import hopf
from bistable_sim.core import bifurcation
from bistable_sim.core.params import Params


def test_same_points_as_find_hopf(monkeypatch):
    monkeypatch.setattr(hopf, "_CACHE", {})
    rng = np.random.default_rng(3)
    keys = [Params(alpha=float(a), zeta=float(z), n=float(n))
            for a, z, n in zip(rng.uniform(1.2, 5.0, 8), rng.choice([0.01, 0.05, 0.2], 8), rng.uniform(0.2, 4.0, 8),
                               strict=True)]
    keys += [Params(alpha=3.0, zeta=0.01, n=n) for n in (0.2, 1.0, 2.7, 4.0)]
    many = hopf.find_hopf_many(keys + keys[:3])
    ref = [bifurcation.find_hopf(p) for p in keys]
    assert many == ref + ref[:3]
    assert sum(map(len, ref)) >= 8


def test_samples_near_zero_or_beside_a_fold_come_from_core(monkeypatch):
    # At n = 2.75 (alpha 3) the equilibria fold in V; a wide margin makes many samples unsure.
    p = Params(alpha=3.0, zeta=0.01, n=2.75)
    ref = bifurcation.find_hopf(p)
    calls = []
    scan = bifurcation.hopf_scan_state
    monkeypatch.setattr(bifurcation, "hopf_scan_state", lambda q, V: calls.append(V) or scan(q, V))
    monkeypatch.setattr(hopf, "_CACHE", {})
    monkeypatch.setattr(hopf, "_MARGIN", 1e-2)
    assert hopf.find_hopf_many([p]) == [ref]
    assert 0 < len(calls) < hopf.SAMPLES


def test_results_are_kept_per_process(monkeypatch):
    monkeypatch.setattr(hopf, "_CACHE", {})
    p = Params(alpha=3.0, zeta=0.01, n=1.0)
    first = hopf.find_hopf_many([p])
    monkeypatch.setattr(hopf, "find_block_equilibria", None)  # not called again
    assert hopf.find_hopf_many([p]) == first
