"""
``core.field`` compiled with numba: the same functions, the same source, for the compiled kernel.

Each function of ``core.field`` is compiled (``cache=True``) with its module globals replaced by
the compiled versions of the functions it calls, so that nested calls stay inside compiled code.
Importing this module imports numba (about 0.2 s); ``core.model`` and the pure-Python engine use
``core.field`` directly and never pay for it.

Compiled code is cached on disk (``jit``): numba writes it beside the source, or where that is
read-only (an installed package) in its user-wide cache directory; ``NUMBA_CACHE_DIR`` chooses
the place. Where no location is writable the functions are compiled in memory, every process.
"""

from __future__ import annotations

import types

from numba import njit

from bistable_sim.core import field

# In dependency order: a function is compiled after those it calls.
_NAMES = (
    "spring_damper_factor",
    "tangential_force",
    "contact_force",
    "contact_force_rate",
    "friction_coefficient",
    "phase_acceleration",
    "net_force_slip",
    "net_force_overshoot",
)


def jit(fn):
    """Compile ``fn`` with numba, cached on disk when some cache location is writable."""
    try:
        return njit(cache=True)(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return njit(fn)


def _compile() -> dict[str, object]:
    namespace = dict(vars(field))
    compiled: dict[str, object] = {}
    for name in _NAMES:
        py = getattr(field, name)
        clone = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__, py.__closure__)
        clone.__qualname__ = py.__qualname__
        clone.__module__ = py.__module__
        clone.__doc__ = py.__doc__
        jitted = jit(clone)
        namespace[name] = jitted
        compiled[name] = jitted
    return compiled


_FUNCTIONS = _compile()
spring_damper_factor = _FUNCTIONS["spring_damper_factor"]
tangential_force = _FUNCTIONS["tangential_force"]
contact_force = _FUNCTIONS["contact_force"]
contact_force_rate = _FUNCTIONS["contact_force_rate"]
friction_coefficient = _FUNCTIONS["friction_coefficient"]
phase_acceleration = _FUNCTIONS["phase_acceleration"]
net_force_slip = _FUNCTIONS["net_force_slip"]
net_force_overshoot = _FUNCTIONS["net_force_overshoot"]


def njit_parallel(fn):
    """Compile ``fn`` with numba's ``parallel=True`` (``prange``), cached on disk like ``jit``."""
    try:
        return njit(cache=True, parallel=True)(fn)
    except RuntimeError:
        return njit(parallel=True)(fn)
