"""
The one vocabulary of attractor names, shared by the core, the CLIs, the bag analysis and the atlas.

``Attractor`` values are the strings that appear in JSON output and reports; ``code`` is the
small integer used in arrays (batch kernel results, Zarr atlases with CF ``flag_values`` /
``flag_meanings``). Codes are part of the on-disk format: never renumber, only append.
"""

from __future__ import annotations

from enum import StrEnum


class Attractor(StrEnum):
    """What a trajectory settles on."""

    NOT_CONVERGED = "not_converged"
    EQUILIBRIUM = "equilibrium"
    STICK_SLIP_ORBIT = "stick_slip_orbit"
    SLIP_LIMIT_CYCLE = "slip_limit_cycle"

    @property
    def code(self) -> int:
        """Integer code of this attractor in arrays and stores (stable across versions)."""
        return _CODES[self]

    @classmethod
    def from_code(cls, code: int) -> Attractor:
        """Return the attractor whose integer code is ``code`` (``ValueError`` for an unknown code)."""
        for member, value in _CODES.items():
            if value == code:
                return member
        raise ValueError(f"unknown attractor code {code!r}; known: {sorted(_CODES.values())}")


_CODES: dict[Attractor, int] = {
    Attractor.NOT_CONVERGED: 0,
    Attractor.EQUILIBRIUM: 1,
    Attractor.STICK_SLIP_ORBIT: 2,
    Attractor.SLIP_LIMIT_CYCLE: 3,
}


def flag_attributes() -> dict[str, object]:
    """CF-convention attributes (``flag_values``, ``flag_meanings``) describing the integer codes."""
    members = sorted(_CODES, key=_CODES.__getitem__)
    return {"flag_values": [_CODES[m] for m in members], "flag_meanings": " ".join(m.value for m in members)}
