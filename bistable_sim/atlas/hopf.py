"""
Hopf points of many parameter sets at once: ``core.bifurcation.find_hopf`` with its scan vectorised.

``find_hopf`` samples the equilibria at 400 speeds ``V`` in [0.01, 5] (one ``find_equilibria``
call each, ~60 ms per parameter set) and refines each sign change of a spiral's trace by Brent's
method on ``core``'s equilibria. Here the 400 samples of every parameter set come from one call of
``atlas.equilibria.find_block_equilibria`` (vectorised over all of them), and the brackets are
refined by ``bifurcation.hopf_points_from_scan``, the very code ``find_hopf`` runs, so the points
are ``find_hopf``'s. The vectorised samples agree with ``core`` to a few ulps; only a sign of a
trace or det within ``_MARGIN`` of zero, or an equilibrium count beside a change of count (a fold
next to a sample), could differ, and those samples are taken from ``core`` instead
(``bifurcation.hopf_scan_state``). Results are kept per process (``_CACHE``): the blocks of a grid
share their parameter sets along ``V``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bistable_sim.atlas.equilibria import find_block_equilibria
from bistable_sim.core import bifurcation
from bistable_sim.core.params import Params

# find_hopf's defaults
V_MIN = 0.01
V_MAX = 5.0
SAMPLES = 400
_MARGIN = 1e-9
_CACHE: dict[Params, list[bifurcation.HopfPoint]] = {}
_CACHE_SIZE = 4096
_COLUMNS = ("zeta", "alpha", "n", "mu_s", "mu_k", "d")


def _states(params: Params, count: np.ndarray, trace: np.ndarray, det: np.ndarray) -> list[bifurcation.ScanState]:
    """Return ``find_hopf``'s samples of one parameter set from the vectorised equilibria (``core``'s where unsure)."""
    present = np.isfinite(trace)
    unsure = np.any(present & ((np.abs(trace) < _MARGIN) | (np.abs(det) < _MARGIN)), axis=1)
    change = count[1:] != count[:-1]
    unsure[1:] |= change
    unsure[:-1] |= change
    grid = np.linspace(V_MIN, V_MAX, SAMPLES)
    states: list[bifurcation.ScanState] = []
    tr, dt = trace.tolist(), det.tolist()
    for i, c in enumerate(count.tolist()):
        if unsure[i] or c not in (1, 2, 3):
            states.append(bifurcation.hopf_scan_state(params, float(grid[i])))
            continue
        t, d = tr[i], dt[i]
        if c == 3:
            named = {"left": (t[0], d[0]), "saddle": (t[1], d[1]), "right": (t[2], d[2])}
        elif c == 2:
            named = {"left": (t[0], d[0]), "right": (t[2], d[2])}
        else:
            slot = 2 if present[i, 2] else 0
            named = {"single": (t[slot], d[slot])}
        states.append((c, named))
    return states


def find_hopf_many(keys: Sequence[Params]) -> list[list[bifurcation.HopfPoint]]:
    """Return ``bifurcation.find_hopf(p)`` for each ``p`` of ``keys`` (their ``V`` is ignored)."""
    found = {p: _CACHE[p] for p in dict.fromkeys(keys) if p in _CACHE}
    todo = [p for p in dict.fromkeys(keys) if p not in found]
    if todo:
        grid = np.linspace(V_MIN, V_MAX, SAMPLES)
        cols = {name: np.repeat(np.array([getattr(p, name) for p in todo], dtype=float), SAMPLES) for name in _COLUMNS}
        eq = find_block_equilibria(V=np.tile(grid, len(todo)), **cols)
        count = eq.count.reshape(len(todo), SAMPLES)
        trace = eq.trace.reshape(len(todo), SAMPLES, 3)
        det = eq.det.reshape(len(todo), SAMPLES, 3)
        if len(_CACHE) + len(todo) > _CACHE_SIZE:
            _CACHE.clear()
        for j, p in enumerate(todo):
            found[p] = _CACHE[p] = bifurcation.hopf_points_from_scan(p, grid, _states(p, count[j], trace[j], det[j]))
    return [found[p] for p in keys]
