"""The regime labels: one enum, stable codes, the documented rules."""

from __future__ import annotations

import numpy as np

from bistable_sim.atlas.regimes import Regime, classify_regimes, flag_attributes
from bistable_sim.core.attractors import Attractor

SS, EQ, NC, LC = (a.code for a in (Attractor.STICK_SLIP_ORBIT, Attractor.EQUILIBRIUM,
                                   Attractor.NOT_CONVERGED, Attractor.SLIP_LIMIT_CYCLE))


def test_codes_are_stable_and_described():
    assert [r.code for r in Regime] == list(range(len(Regime)))
    assert Regime.from_code(1) is Regime.STICK_SLIP_ONLY
    flags = flag_attributes()
    assert flags["flag_meanings"].split() == [r.value for r in Regime]
    assert all(r.description for r in Regime)


def test_rules():
    attractor = np.array([
        [SS, SS, SS], [SS, SS, EQ], [SS, EQ, EQ], [EQ, EQ, EQ], [SS, NC, SS], [LC, SS, SS], [SS, SS, SS],
        [EQ, EQ, EQ],
    ])
    right = np.array([False, True, True, True, True, False, True, False])
    left = np.array([False, False, True, True, False, False, False, False])
    single = np.array([False, False, False, False, False, False, True, False])
    rest = np.array([False, False, False, False, False, False, False, True])
    got = [Regime.from_code(int(c)) for c in classify_regimes(attractor, right, left, single, rest)]
    assert got == [
        Regime.STICK_SLIP_ONLY, Regime.STICK_SLIP_AND_RIGHT_SINK, Regime.STICK_SLIP_AND_TWO_SINKS,
        Regime.TWO_SINKS, Regime.UNDETERMINED, Regime.SLIP_LIMIT_CYCLE, Regime.STICK_SLIP_AND_SINGLE_SINK,
        Regime.AT_REST,
    ]
