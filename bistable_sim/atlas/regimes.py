"""
The regime labels of the atlas: one enum, with stable integer codes for the store.

A point's regime names the attractors that coexist there: the stick-slip orbit if any start
reaches it, and every stable equilibrium (spiral or node sink; a sink attracts its
neighbourhood whether or not one of the documented starts ends in it). ``right``/``left`` are the
equilibrium slots of ``atlas.equilibria``; with a single equilibrium the sink is ``single``.
Points where some start did not converge are ``undetermined`` (the others say nothing about
that start's attractor); a stable slip-only limit cycle reached from any start makes the regime
``slip_limit_cycle``; with the belt stopped (``V = 0``) a slider held by static friction is
``at_rest``. ``not_computed`` marks an atlas made without attractors (``--equilibria-only``).
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from bistable_sim.core.attractors import Attractor


class Regime(StrEnum):
    """Which attractors coexist at a grid point."""

    UNDETERMINED = "undetermined"
    STICK_SLIP_ONLY = "stick_slip_only"
    STICK_SLIP_AND_RIGHT_SINK = "stick_slip_and_right_sink"
    STICK_SLIP_AND_LEFT_SINK = "stick_slip_and_left_sink"
    STICK_SLIP_AND_TWO_SINKS = "stick_slip_and_two_sinks"
    STICK_SLIP_AND_SINGLE_SINK = "stick_slip_and_single_sink"
    RIGHT_SINK_ONLY = "right_sink_only"
    LEFT_SINK_ONLY = "left_sink_only"
    TWO_SINKS = "two_sinks"
    SINGLE_SINK_ONLY = "single_sink_only"
    SLIP_LIMIT_CYCLE = "slip_limit_cycle"
    AT_REST = "at_rest"
    NOT_COMPUTED = "not_computed"

    @property
    def code(self) -> int:
        """Integer code of this regime in stores (stable: never renumber, only append)."""
        return _CODES[self]

    @property
    def description(self) -> str:
        """A short human-readable label (plot legends)."""
        return _DESCRIPTIONS[self]

    @classmethod
    def from_code(cls, code: int) -> Regime:
        """Return the regime whose code is ``code`` (``ValueError`` if unknown)."""
        for member, value in _CODES.items():
            if value == code:
                return member
        raise ValueError(f"unknown regime code {code!r}; known: {sorted(_CODES.values())}")


_CODES: dict[Regime, int] = {member: i for i, member in enumerate(Regime)}
_DESCRIPTIONS: dict[Regime, str] = {
    Regime.UNDETERMINED: "undetermined (a start did not converge)",
    Regime.STICK_SLIP_ONLY: "stick-slip only",
    Regime.STICK_SLIP_AND_RIGHT_SINK: "stick-slip + right sink",
    Regime.STICK_SLIP_AND_LEFT_SINK: "stick-slip + left sink",
    Regime.STICK_SLIP_AND_TWO_SINKS: "stick-slip + two sinks",
    Regime.STICK_SLIP_AND_SINGLE_SINK: "stick-slip + single sink",
    Regime.RIGHT_SINK_ONLY: "right sink only",
    Regime.LEFT_SINK_ONLY: "left sink only",
    Regime.TWO_SINKS: "two sinks",
    Regime.SINGLE_SINK_ONLY: "single sink only",
    Regime.SLIP_LIMIT_CYCLE: "stable slip limit cycle",
    Regime.AT_REST: "at rest (belt stopped)",
    Regime.NOT_COMPUTED: "attractors not computed",
}


def flag_attributes() -> dict[str, object]:
    """CF ``flag_values`` / ``flag_meanings`` of the regime codes."""
    members = sorted(_CODES, key=_CODES.__getitem__)
    return {"flag_values": [_CODES[m] for m in members], "flag_meanings": " ".join(m.value for m in members)}


def classify_regimes(
    attractor: np.ndarray, right_sink: np.ndarray, left_sink: np.ndarray, single: np.ndarray, at_rest: np.ndarray
) -> np.ndarray:
    """
    Return the regime codes (int8, shape (k,)) of ``k`` points.

    ``attractor``: ``Attractor`` codes, shape (k, starts); ``right_sink``/``left_sink``: a sink in
    that slot, ``single``: one equilibrium only, ``at_rest``: a start ended stuck with the belt
    stopped (all shape (k,), bool).
    """
    stick_slip = np.any(attractor == Attractor.STICK_SLIP_ORBIT.code, axis=1)
    failed = np.any(attractor == Attractor.NOT_CONVERGED.code, axis=1)
    cycle = np.any(attractor == Attractor.SLIP_LIMIT_CYCLE.code, axis=1)
    sink = right_sink | left_sink
    two = right_sink & left_sink
    choices = [
        (failed, Regime.UNDETERMINED),
        (cycle, Regime.SLIP_LIMIT_CYCLE),
        (at_rest, Regime.AT_REST),
        (stick_slip & ~sink, Regime.STICK_SLIP_ONLY),
        (stick_slip & single, Regime.STICK_SLIP_AND_SINGLE_SINK),
        (stick_slip & two, Regime.STICK_SLIP_AND_TWO_SINKS),
        (stick_slip & right_sink, Regime.STICK_SLIP_AND_RIGHT_SINK),
        (stick_slip & left_sink, Regime.STICK_SLIP_AND_LEFT_SINK),
        (single & sink, Regime.SINGLE_SINK_ONLY),
        (two, Regime.TWO_SINKS),
        (right_sink, Regime.RIGHT_SINK_ONLY),
        (left_sink, Regime.LEFT_SINK_ONLY),
    ]
    out = np.select([c for c, _ in choices], [r.code for _, r in choices], Regime.UNDETERMINED.code)
    return out.astype(np.int8)
