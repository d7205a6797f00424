"""
Periodic orbits of the stick-slip dynamics: the stable stick-slip orbit and the unstable slip cycles.

All quantities are dimensionless (tau = omega*t, z = x/h, forces in units of k*h).

*Stick-slip orbit.* Located as a fixed point of the return map ``P`` on the section
``z_dot = V`` at stick onset, parametrised by ``z``: from a stick onset at ``z`` the hybrid
integrator (``core.hybrid``) runs to the next stick onset ``P(z)``; the fixed point is found by
safeguarded secant iterations on ``P(z) - z`` (a map step where onsets lie in different hold
intervals), started once the trajectory's stick episodes have settled (``attractor_details``).
Its nontrivial Floquet multiplier is ``P'(z*)`` (central finite difference). Every onset inside a
hold interval rides the belt to the same stick-to-slip point (the root of ``net_force_slip``), so
``P`` is locally constant and the multiplier is exactly 0: the stick segment collapses the
neighbourhood of the orbit to a point in one period.

*Slip-only cycles.* Around a spiral sink born at the subcritical Hopf point an unstable limit cycle
of the smooth slip field exists while it stays below the belt speed. It is found by shooting on
the Poincare section ``z_dot = 0``, ``z > z_eq`` (the cycle's rightmost point, crossed downward):
the return map ``A -> P(A) - z_eq`` of the amplitude ``A = z - z_eq`` is scanned on a geometric
grid from small ``A`` and the first sign change of ``P(A) - A - z_eq`` bracketed by Brent's method.
The Floquet multiplier ``P'(A*)`` is computed by finite differences and, independently, as
``exp(integral of div f over one period)`` (Liouville's formula in the plane).

*Results* are frozen dataclasses whose ``as_dict()`` is the JSON form the CLIs print: ``Orbit``
(the fields ``ORBIT_KEYS``, from ``find_attractor``), ``StickSlipOrbit`` (``stick_slip_orbit``: plus
the stick and slip times and the events of one period), ``AttractorDetails`` (``attractor_details``:
plus the start, the reason when not converged and the sink's name), ``SlipCycle``
(``find_slip_cycle``) and ``CycleBranch`` of ``CyclePoint`` (``cycle_branch``). Not converging is a
result (``Attractor.NOT_CONVERGED``, no figures, a ``message``), not an exception.
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from bistable_sim.core import bifurcation, equilibria, hybrid, rk
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.hybrid import EventKind, State
from bistable_sim.core.model import Phase, contact_force, stick_contact_force
from bistable_sim.core.params import Params
from bistable_sim.core.roots import brentq


def _minimize_scalar(*args: Any, **kwargs: Any) -> Any:
    """``scipy.optimize.minimize_scalar``, imported on first use (scipy.optimize takes ~0.3 s to import)."""
    from scipy.optimize import minimize_scalar

    return minimize_scalar(*args, **kwargs)


# The keys of an ``Orbit``'s dict form (``Orbit.as_dict``): the ``bistable_model orbit --json`` contract.
ORBIT_KEYS = (
    "attractor",
    "period",
    "z_min",
    "z_max",
    "z_dot_min",
    "z_dot_max",
    "stick_fraction",
    "stick_onset_z",
    "stick_to_slip_z",
    "min_contact_force",
    "overshoot",
    "floquet_multiplier",
)
FIXED_POINT_TOL = 1e-11
_ONSET_HORIZON = 2000.0  # tau allowed between two stick onsets
_ATTRACTOR_HORIZON = 30000.0
_CHUNK = 200.0
_SINK_RADIUS = 1e-3
_FD_STEP = 1e-6
_SLIP_RTOL = 1e-12
_OVERSHOOT_TOL = 1e-9
_EXIT_TOL = 1e-9  # stick exits closer than this (relative) are one hold interval's end


class OrbitError(Exception):
    """An orbit could not be located (no return to the section, no convergence)."""


# ---------------------------------------------------------------------------------------------
# Result types
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Orbit:
    """
    An attractor and its figures: the fields ``ORBIT_KEYS`` (what ``find_attractor`` returns).

    ``attractor`` is one of the ``Attractor`` names. For ``stick_slip_orbit`` every figure is set
    (``stick_to_slip_z`` None only if the orbit never leaves the belt); for ``equilibrium``
    ``z_min == z_max`` is the rest position and ``period``, ``stick_onset_z``, ``stick_to_slip_z``,
    ``floquet_multiplier`` are None; for ``not_converged`` every figure is None. ``period`` in tau,
    ``stick_fraction`` the share of the period spent sticking, ``min_contact_force`` the least ``R``
    along the orbit, ``overshoot`` whether ``z_dot`` exceeds ``V``.
    """

    attractor: Attractor
    period: float | None
    z_min: float | None
    z_max: float | None
    z_dot_min: float | None
    z_dot_max: float | None
    stick_fraction: float | None
    stick_onset_z: float | None
    stick_to_slip_z: float | None
    min_contact_force: float | None
    overshoot: bool | None
    floquet_multiplier: float | None

    def __post_init__(self) -> None:
        # A name read back from JSON ("stick_slip_orbit") becomes the enum member; others raise.
        object.__setattr__(self, "attractor", Attractor(self.attractor))

    def as_dict(self) -> dict[str, Any]:
        """Return ``{key: value}`` for ``ORBIT_KEYS``, in that order (the ``bistable_model orbit --json`` keys)."""
        return {key: getattr(self, key) for key in ORBIT_KEYS}

    def as_orbit(self) -> Orbit:
        """Return the ``ORBIT_KEYS`` fields alone, as an ``Orbit`` (drops a subclass's extra fields)."""
        return Orbit(**{key: getattr(self, key) for key in ORBIT_KEYS})

    @classmethod
    def not_converged(cls) -> Orbit:
        """Return the ``not_converged`` orbit: no figures."""
        return Orbit(Attractor.NOT_CONVERGED, *(None,) * (len(ORBIT_KEYS) - 1))


@dataclass(frozen=True)
class StickSlipOrbit(Orbit):
    """
    The stick-slip orbit (``stick_slip_orbit``): the ``Orbit`` fields plus the split of its period.

    ``stick_time`` + ``slip_time`` = ``period``; ``events`` are the ``EventKind`` names along one
    period, from the stick onset ``stick_onset_z`` to the next.
    """

    stick_time: float
    slip_time: float
    events: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        """Return ``ORBIT_KEYS``, then ``stick_time``, ``slip_time``, ``events`` (a list)."""
        return super().as_dict() | {"stick_time": self.stick_time, "slip_time": self.slip_time,
                                    "events": list(self.events)}


@dataclass(frozen=True)
class AttractorDetails(Orbit):
    """
    The attractor reached from a start (``attractor_details``): the ``Orbit`` fields and more.

    ``z0``, ``z_dot0``: the start; ``message``: why it is ``not_converged`` (empty otherwise);
    ``equilibrium``: for an equilibrium, the sink's name (``left``, ``right``) or ``stuck`` (held
    at rest by static friction with the belt stopped), else None; ``stick_time``, ``slip_time``,
    ``events``: those of the ``StickSlipOrbit``, None for other attractors.
    """

    z0: float
    z_dot0: float
    message: str = ""
    equilibrium: str | None = None
    stick_time: float | None = None
    slip_time: float | None = None
    events: tuple[str, ...] | None = None

    @classmethod
    def of(cls, orbit: Orbit, z0: float, z_dot0: float, *, message: str = "",
           equilibrium: str | None = None) -> AttractorDetails:
        """Return ``orbit`` (its ``StickSlipOrbit`` fields too) reached from ``(z0, z_dot0)``."""
        extra: dict[str, Any] = {}
        if isinstance(orbit, StickSlipOrbit):
            extra = {"stick_time": orbit.stick_time, "slip_time": orbit.slip_time, "events": orbit.events}
        return cls(**{key: getattr(orbit, key) for key in ORBIT_KEYS}, z0=z0, z_dot0=z_dot0, message=message,
                   equilibrium=equilibrium, **extra)

    def as_dict(self) -> dict[str, Any]:
        """
        Return ``ORBIT_KEYS``, the stick-slip orbit's extras, ``z0``, ``z_dot0``, ``message``, ``equilibrium``.

        Only the fields that apply: ``stick_time``, ``slip_time``, ``events`` for the stick-slip
        orbit, ``equilibrium`` for an equilibrium. A ``not_converged`` result lists the start and
        the message first.
        """
        start = {"z0": self.z0, "z_dot0": self.z_dot0, "message": self.message}
        if self.attractor is Attractor.NOT_CONVERGED:
            return start | super().as_dict()
        out = super().as_dict()
        if self.events is not None:
            out |= {"stick_time": self.stick_time, "slip_time": self.slip_time, "events": list(self.events)}
        out |= start
        if self.equilibrium is not None:
            out["equilibrium"] = self.equilibrium
        return out


@dataclass(frozen=True)
class SlipCycle:
    """
    The unstable slip-only limit cycle around a sink (``find_slip_cycle``).

    ``z_max`` is its rightmost point (on the section ``z_dot = 0``), ``period`` in tau;
    ``floquet_multiplier`` is ``P'(A*)`` by finite differences (None when the return map is
    undefined on both sides), ``floquet_multiplier_liouville`` the same from the divergence
    integral; ``equilibrium_z`` the sink inside; ``min_contact_force`` the least ``R`` along it.
    """

    z_min: float
    z_max: float
    z_dot_min: float
    z_dot_max: float
    period: float
    floquet_multiplier: float | None
    floquet_multiplier_liouville: float
    equilibrium_z: float
    min_contact_force: float

    def as_dict(self) -> dict[str, Any]:
        """Return the fields as ``{name: value}``, in field order (the ``bistable_model cycle --json`` keys)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class CyclePoint:
    """One point of a ``CycleBranch``: the slip cycle at belt speed ``V``."""

    V: float
    cycle: SlipCycle

    def as_dict(self) -> dict[str, Any]:
        """Return ``{"V": V}`` followed by the cycle's keys."""
        return {"V": self.V, **self.cycle.as_dict()}


@dataclass(frozen=True)
class CycleBranch:
    """
    The slip cycle around ``around`` followed in ``V`` (``cycle_branch``).

    From the stabilising Hopf point ``V_hopf`` to ``V_end``, where it stops being slip-only
    (``end_reason`` says why); both None (and ``points`` empty) when there is no such Hopf point.
    """

    around: str
    V_hopf: float | None
    V_end: float | None
    end_reason: str
    points: tuple[CyclePoint, ...]

    def as_dict(self) -> dict[str, Any]:
        """Return ``{"around", "V_hopf", "V_end", "end_reason", "points": [CyclePoint.as_dict(), ...]}``."""
        return {"around": self.around, "V_hopf": self.V_hopf, "V_end": self.V_end, "end_reason": self.end_reason,
                "points": [p.as_dict() for p in self.points]}


@dataclass(frozen=True)
class _Extremes:
    """The ranges of ``z`` and ``z_dot`` and the least contact force over a dense trajectory."""

    z_min: float
    z_max: float
    z_dot_min: float
    z_dot_max: float
    min_contact_force: float


# ---------------------------------------------------------------------------------------------
# Stick-slip orbit
# ---------------------------------------------------------------------------------------------


def onset_return(z_onset: float, params: Params, *, dense: bool = False) -> hybrid.Trajectory:
    """
    Run from a stick onset at ``(z_onset, V)`` (tau = 0) to the next stick onset.

    Returns the trajectory; its last event is that next ``STICK_ONSET`` (the return map's value
    is its ``z``). Raises ``OrbitError`` when there is none within the horizon.
    """
    start = State(0.0, z_onset, params.V, Phase.STICK)
    tr = hybrid.simulate(start, _ONSET_HORIZON, params, dense=dense, stop_on=(EventKind.STICK_ONSET,))
    if not tr.events or tr.events[-1].kind is not EventKind.STICK_ONSET or tr.status != "ok":
        raise OrbitError(f"no stick onset within tau={_ONSET_HORIZON:g} after onset at z={z_onset!r}")
    return tr


def onset_map(z_onset: float, params: Params) -> float:
    """Return ``P(z)``: the position of the next stick onset after one at ``z`` (the return map)."""
    return onset_return(z_onset, params).events[-1].z


def _onset_step(z_onset: float, params: Params) -> tuple[float, float]:
    """Return ``(P(z), exit)``: the next stick onset and where the stick from ``z`` ended."""
    events = onset_return(z_onset, params).events
    return events[-1].z, events[0].z


def _same_point(a: float, b: float) -> bool:
    """Tell whether two stick exits are the same hold interval's end (to the event tolerance)."""
    return abs(a - b) <= _EXIT_TOL * (1.0 + abs(a))


def locate_stick_slip_orbit(z_guess: float, params: Params, *, max_iter: int = 50) -> float:
    """
    Return the fixed point ``z*`` of the stick-onset return map ``P`` reached from ``z_guess``.

    Secant iterations on ``F(z) = P(z) - z`` to ``|F| <= 1e-11 * (1 + |z|)``, safeguarded: a
    secant step is taken only when the last two onsets left the belt at the same point (they lie
    in the same hold interval, where ``F`` is linear) and ``|F|`` decreased; otherwise the next
    iterate is ``P(z)``, the trajectory followed to its next onset (across transient stick
    episodes in another hold interval). ``OrbitError`` when they do not converge.
    """
    z0 = z_guess
    p0, exit0 = _onset_step(z0, params)
    f0 = p0 - z0
    if abs(f0) <= FIXED_POINT_TOL * (1.0 + abs(z0)):
        return z0
    z1 = p0
    for _ in range(max_iter):
        p1, exit1 = _onset_step(z1, params)
        f1 = p1 - z1
        if abs(f1) <= FIXED_POINT_TOL * (1.0 + abs(z1)):
            return z1
        if _same_point(exit0, exit1) and abs(f1) < abs(f0) and f1 != f0:
            z2 = z1 - f1 * (z1 - z0) / (f1 - f0)
        else:
            z2 = p1
        z0, f0, exit0, z1 = z1, f1, exit1, z2
    raise OrbitError(f"stick-onset fixed point not converged after {max_iter} iterations near z={z1!r}")


def _segment_extremes(sol: hybrid.DenseSolution, params: Params) -> _Extremes:
    """
    Return z and z_dot ranges and the minimum contact force over a dense trajectory.

    Compiled (``core.kernel_extremes``) on the kernel's segment rows (``sol.rows``, or the pieces
    rebuilt as rows); ``_python_segment_extremes`` is the definition, the test oracle (the same
    figures, bit for bit) and the fallback where a piece does not fit the row layout or a root
    does not converge (it then raises as before).
    """
    from bistable_sim.core import kernel_extremes

    rows = sol.rows if sol.rows is not None else kernel_extremes.segment_rows(sol.segments)
    if rows is not None:
        p = params
        e, ok = kernel_extremes.extremes(rows, p.V, p.zeta, p.alpha, p.n, p.mu_s, p.mu_k, p.d)
        if ok:
            return _Extremes(float(e[0]), float(e[1]), float(e[2]), float(e[3]), float(e[4]))
    return _python_segment_extremes(sol, params)


def _python_segment_extremes(sol: hybrid.DenseSolution, params: Params) -> _Extremes:
    """``_segment_extremes`` in pure Python: the definition, the test oracle of ``core.kernel_extremes``."""
    z_lo, z_hi = math.inf, -math.inf
    v_lo, v_hi = math.inf, -math.inf
    R_lo = math.inf
    fld = hybrid._Field(params)
    for t0, t1, seg, phase in sol.segments:
        if t1 <= t0:
            continue
        if phase is Phase.STICK:
            z0, V = seg
            za, zb = z0, z0 + V * (t1 - t0)
            z_lo, z_hi = min(z_lo, za, zb), max(z_hi, za, zb)
            v_lo, v_hi = min(v_lo, V), max(v_hi, V)
            res = _minimize_scalar(
                lambda z: stick_contact_force(z, params),
                bounds=(min(za, zb), max(za, zb)),
                method="bounded",
                options={"xatol": 1e-12},
            )
            R_lo = min(R_lo, stick_contact_force(za, params), stick_contact_force(zb, params), res.fun)
            continue
        accel = fld.accel[phase]
        ts = np.linspace(t0, t1, 9).tolist()
        pts = [seg(t) for t in ts]
        for z, v in pts:
            z_lo, z_hi = min(z_lo, z), max(z_hi, z)
            v_lo, v_hi = min(v_lo, v), max(v_hi, v)
            R_lo = min(R_lo, contact_force(z, v, params))
        for i in range(8):
            ta, tb = ts[i], ts[i + 1]
            (za, va), (zb, vb) = pts[i], pts[i + 1]
            if va * vb < 0.0:
                tc = brentq(lambda t, seg=seg: seg(t)[1], ta, tb, xtol=1e-14)
                z = seg(tc)[0]
                z_lo, z_hi = min(z_lo, z), max(z_hi, z)
            aa, ab = accel(za, va), accel(zb, vb)
            if aa * ab < 0.0:
                tc = brentq(lambda t, seg=seg, accel=accel: accel(*seg(t)), ta, tb, xtol=1e-14)
                v = seg(tc)[1]
                v_lo, v_hi = min(v_lo, v), max(v_hi, v)
        i_min = int(np.argmin([contact_force(z, v, params) for z, v in pts]))
        lo, hi = ts[max(0, i_min - 1)], ts[min(8, i_min + 1)]
        res = _minimize_scalar(
            lambda t, seg=seg: contact_force(*seg(t), params),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12},
        )
        R_lo = min(R_lo, float(res.fun))
    return _Extremes(z_lo, z_hi, v_lo, v_hi, R_lo)


def stick_slip_orbit(z_guess: float, params: Params) -> StickSlipOrbit:
    """
    Locate the stick-slip orbit through the stick onset near ``z_guess`` and measure it.

    Returns a ``StickSlipOrbit`` (attractor ``stick_slip_orbit``); ``OrbitError`` when it cannot
    be located.
    """
    z_star = locate_stick_slip_orbit(z_guess, params)
    tr = onset_return(z_star, params, dense=True)
    period = tr.events[-1].tau
    stick_time = 0.0
    t_on = 0.0
    for ev in tr.events:
        if ev.phase_before is Phase.STICK:
            stick_time += ev.tau - t_on
        if ev.phase_after is Phase.STICK:
            t_on = ev.tau
    exits = [ev.z for ev in tr.events if ev.kind is EventKind.STICK_TO_SLIP]
    ext = _segment_extremes(tr.sol, params)
    delta = _FD_STEP * max(1.0, abs(z_star))
    multiplier = (onset_map(z_star + delta, params) - onset_map(z_star - delta, params)) / (2.0 * delta)
    # The dense output is good to ~1e-11: a maximum that close to V is the stick itself.
    overshoot = (
        any(ev.phase_after is Phase.OVERSHOOT for ev in tr.events)
        or ext.z_dot_max > params.V + _OVERSHOOT_TOL
    )
    return StickSlipOrbit(
        attractor=Attractor.STICK_SLIP_ORBIT,
        period=period,
        z_min=ext.z_min,
        z_max=ext.z_max,
        z_dot_min=ext.z_dot_min,
        z_dot_max=ext.z_dot_max,
        stick_fraction=stick_time / period,
        stick_onset_z=z_star,
        stick_to_slip_z=exits[0] if exits else None,
        min_contact_force=ext.min_contact_force,
        overshoot=bool(overshoot),
        floquet_multiplier=multiplier,
        stick_time=stick_time,
        slip_time=period - stick_time,
        events=tuple(ev.kind.name for ev in tr.events),
    )


# ---------------------------------------------------------------------------------------------
# Slip-only limit cycles
# ---------------------------------------------------------------------------------------------


class _SlipReturn:
    """One turn of the smooth slip field from ``(z0, 0)`` back to the section ``z_dot = 0`` (downward)."""

    __slots__ = ("period", "pieces", "reason", "v_max", "z1")

    def __init__(self) -> None:
        self.z1 = math.nan
        self.period = math.nan
        self.v_max = -math.inf
        self.reason = ""
        self.pieces: list[tuple[float, float, rk.Dense]] = []


def slip_return(
    z0: float, params: Params, *, z_fence: float, keep: bool = False, tau_max: float = 200.0
) -> _SlipReturn:
    """
    Follow the slip field from ``(z0, 0)`` (rightmost point of a turn) to the next such crossing.

    Pure Python: the test oracle of the compiled turn ``core.slip_kernel.turn`` (which
    ``slip_cycle_or_reason`` and ``cycle_polygon`` use), the same numbers bit for bit.

    The turn is abandoned (``reason`` set, ``z1`` NaN) when ``z_dot`` reaches ``V`` (the slider
    would stick: not a slip-only orbit), the contact force vanishes, ``z`` passes ``z_fence``
    (the saddle: the turn left the well), or ``tau_max`` is exceeded. The crossing time is
    polished by Newton iterations on exact RK re-steps. ``keep`` stores the dense pieces.
    """
    out = _SlipReturn()
    accel = hybrid._Field(params).accel[Phase.SLIP]
    V = params.V
    t, z, v, h = 0.0, z0, 0.0, 0.05
    a = accel(z, v)
    left_section = False
    right_side = z0 > z_fence
    while t < tau_max:
        s = rk.step(accel, z, v, a, h, _SLIP_RTOL, _SLIP_RTOL)
        h_next = h * rk.step_factor(s.error)
        if s.error > 1.0:
            h = h_next
            continue
        if s.v1 >= V:
            out.reason = "touches the belt speed (z_dot reaches V): the slider would stick"
            return out
        if contact_force(s.z1, s.v1, params) <= 0.0:
            out.reason = "loses contact"
            return out
        if (s.z1 < z_fence) if right_side else (s.z1 > z_fence):
            out.reason = "leaves the well (passes the saddle)"
            return out
        crossing = left_section and v > 0.0 >= s.v1
        if s.v1 < 0.0:
            left_section = True
        dense = rk.Dense(accel, t, s) if keep or crossing else None
        out.v_max = max(out.v_max, s.v1)
        if crossing:
            tc = brentq(lambda x, d=dense: d(x)[1], t, t + s.h, xtol=1e-15, rtol=1e-15)
            zc, vc = dense(tc)
            for _ in range(3):
                r = rk.step(accel, z, v, a, tc - t, _SLIP_RTOL, _SLIP_RTOL)
                zc, vc = r.z1, r.v1
                ac = accel(zc, vc)
                if ac == 0.0:
                    break
                dt = -vc / ac
                tc += dt
                if abs(dt) < 1e-15:
                    break
            if keep:
                out.pieces.append((t, tc, dense))
            out.z1, out.period = zc, tc
            return out
        if keep:
            out.pieces.append((t, t + s.h, dense))
        # the interior maximum of z_dot, where the acceleration changes sign downward
        if a > 0.0 >= s.a1:
            d = dense if dense is not None else rk.Dense(accel, t, s)
            tm = brentq(lambda x, d=d: accel(*d(x)), t, t + s.h, xtol=1e-14)
            out.v_max = max(out.v_max, d(tm)[1])
        t, z, v, a = t + s.h, s.z1, s.v1, s.a1
        h = h_next
    out.reason = f"no return to the section within tau={tau_max:g}"
    return out


@functools.lru_cache(maxsize=1024)
def _named_equilibria(params: Params) -> Mapping[str, equilibria.Equilibrium]:
    """
    Return the equilibria of ``params`` by name (``left``, ``saddle``, ``right``; one alone is both sides).

    Cached per parameter set (read-only): the set-up of a slip cycle, an attractor search, the
    kernel's context and the cycle polygon of one parameter set all ask for it.
    """
    named = equilibria.label_equilibria(equilibria.find_equilibria(params))
    if "single" in named:
        named = {"left": named["single"], "right": named["single"]}
    return types.MappingProxyType(named)


def _fence(named: Mapping[str, equilibria.Equilibrium], around: str) -> float:
    """Return the z a turn around ``around`` must not cross: the saddle, or far away."""
    if "saddle" in named and named["left"] is not named["right"]:
        return named["saddle"].z
    eq = named[around]
    return eq.z - 1e3 if around == "right" else eq.z + 1e3


def _divergence_integral(pieces: list[tuple[float, float, rk.Dense]], params: Params) -> float:
    """Return the integral over the pieces of ``d(z'')/d(z_dot)`` (5-point Gauss-Legendre per piece)."""
    nodes, weights = np.polynomial.legendre.leggauss(5)
    total = 0.0
    for t0, t1, d in pieces:
        half = 0.5 * (t1 - t0)
        for x, w in zip(nodes.tolist(), weights.tolist(), strict=True):
            z, v = d(t0 + half * (x + 1.0))
            total += w * half * float(equilibria.slip_jacobian(z, v, params)[1, 1])
    return total


def find_slip_cycle(
    params: Params, around: str, *, amplitudes: Sequence[float] | None = None
) -> SlipCycle | None:
    """
    Locate the unstable slip-only limit cycle around the ``left`` or ``right`` spiral sink.

    Returns the ``SlipCycle``, or None when there is none (the ``reason`` is given by ``slip_cycle_or_reason``). With one equilibrium both names
    mean it.
    """
    cycle, _reason = slip_cycle_or_reason(params, around, amplitudes=amplitudes)
    return cycle


def _sink_setup(params: Params, around: str) -> tuple[equilibria.Equilibrium | None, float, str]:
    """Return ``(sink, fence, "")`` for a slip-cycle search around ``around``, or ``(None, nan, reason)``."""
    if around not in ("left", "right"):
        raise ValueError(f"around must be 'left' or 'right', got {around!r}")
    named = _named_equilibria(params)
    if around not in named:
        return None, math.nan, "no equilibria"
    eq = named[around]
    if eq.kind not in ("spiral_sink", "node_sink"):
        return None, math.nan, f"the {around} equilibrium (z={eq.z:.6g}) is a {eq.kind}: no unstable cycle around it"
    return eq, _fence(named, around), ""


def _amplitude_grid(amplitudes: Sequence[float] | None) -> np.ndarray:
    if amplitudes is None:
        return np.geomspace(1e-4, 4.0, 60)
    return np.ascontiguousarray(np.asarray(list(amplitudes), dtype=float).ravel())


def _scan_outcome(
    code: int, A: float, turn: int, props: np.ndarray | None, around: str, grid: np.ndarray
) -> tuple[SlipCycle | None, str]:
    """Return ``(cycle, "")`` or ``(None, reason)`` from ``slip_kernel.scan``'s codes (the Python path's words)."""
    from bistable_sim.core import slip_kernel as sk

    if code == sk.SCAN_FOUND and props is not None:
        values = dict(zip(sk.PROPERTY_NAMES, props.tolist(), strict=True))
        if not math.isfinite(values["floquet_multiplier"]):
            values["floquet_multiplier"] = None
        return SlipCycle(**values), ""
    if code == sk.SCAN_FIRST_TURN_INVALID:
        return None, f"the turn of amplitude {A:.4g} around the {around} sink {sk.turn_reason(turn)}"
    if code == sk.SCAN_STILL_SHRINKING:
        return None, (
            f"no slip-only cycle around the {around} sink: the turns still shrink up to amplitude "
            f"{A:.6g}, beyond which the turn {sk.turn_reason(turn)}"
        )
    if code == sk.SCAN_ONE_SIGN:
        return None, f"the return map keeps one sign up to amplitude {grid[-1]:.4g}: no cycle found"
    if turn == sk.TURN_ROOT_FAILED:
        raise ValueError("f(a) and f(b) must have different signs")
    raise RuntimeError(f"Failed to converge after 100 iterations, value is {A}")


def slip_cycle_or_reason(
    params: Params, around: str, *, amplitudes: Sequence[float] | None = None
) -> tuple[SlipCycle | None, str]:
    """
    Return ``(cycle, "")`` as ``find_slip_cycle`` does, or ``(None, reason)``.

    Compiled (``core.slip_kernel``: the scan, the root find and the properties);
    ``_python_slip_cycle_or_reason`` is its test oracle, the same results bit for bit.
    """
    from bistable_sim.core import slip_kernel as sk

    eq, fence, reason = _sink_setup(params, around)
    if eq is None:
        return None, reason
    grid = _amplitude_grid(amplitudes)
    if grid.size == 0:
        raise IndexError("no amplitudes to scan")
    k = sk.param_vector(params)
    code, A, turn = sk.scan(eq.z, fence, grid, sk.TAU_MAX, k)
    props = None
    if code == sk.SCAN_FOUND:
        props = np.empty(sk.N_PROPERTIES)
        if not sk.properties(eq.z, A, fence, sk.TAU_MAX, k, props):
            code = sk.SCAN_ROOT_FAILED
    return _scan_outcome(int(code), float(A), int(turn), props, around, grid)


def find_slip_cycles(
    params: Sequence[Params],
    around: str,
    *,
    hints: Sequence[float | None] | None = None,
    width: float = 0.05,
    chain: bool | Sequence[int] = False,
    sinks: Sequence[tuple[float, float] | None] | None = None,
    workers: int | None = None,
    fd_multiplier: bool = True,
) -> list[tuple[SlipCycle | None, str]]:
    """
    Return ``slip_cycle_or_reason(p, around)`` for each parameter set ``p``, computed in parallel.

    ``hints``: per parameter set, the amplitude ``z_max - equilibrium_z`` of a nearby set's cycle
    (a grid neighbour's) or None: the scan goes on from a shrinking turn at ``hint*(1 - width)``
    (``slip_kernel.scan_near``), else runs whole. ``chain``: ``params`` are in map order (each
    next to its neighbour, e.g. along V): a set without a hint starts from the previous set's
    amplitude (its cycle's, or where its turns stopped being slip-only); the sets are then split
    into contiguous runs, one per parallel task; or ``chain`` = the lengths of those runs (summing
    to ``len(params)``), each chained on its own in order (so a result depends on its run's sets
    only, not on the thread count or on what else is in the call; the runs then go one after
    another). Without hints and ``chain`` the results are
    ``slip_cycle_or_reason``'s to the bit; with them the amplitude agrees to the scan's
    tolerances (1e-13; the no-cycle limit to 1e-10 relative), the finite-difference multiplier
    to ~1e-8 relative (it amplifies the return map's rounding by 1/FD step), and a cycle below
    the warm start's bracket would be missed. ``sinks``: per set, ``(equilibrium_z, fence)`` of
    the sink when the caller has located it already (``fence``: the saddle's z, or ``z -+ 1e3``
    with one equilibrium, as ``_fence``), None where there is no sink (reason ``"not a sink"``);
    default: ``find_equilibria`` per set, the reasons as ``slip_cycle_or_reason``'s.
    ``workers``: numba threads (default all cores). ``fd_multiplier`` False: each cycle's
    ``floquet_multiplier`` is None, its two finite-difference turns skipped (the other figures and
    every reason the same, to the bit).
    """
    return find_slip_cycles_and_polygons(
        params, around, hints=hints, width=width, chain=chain, sinks=sinks, workers=workers,
        fd_multiplier=fd_multiplier, points=0,
    )[0]


def find_slip_cycles_and_polygons(
    params: Sequence[Params],
    around: str,
    *,
    hints: Sequence[float | None] | None = None,
    width: float = 0.05,
    chain: bool | Sequence[int] = False,
    sinks: Sequence[tuple[float, float] | None] | None = None,
    workers: int | None = None,
    fd_multiplier: bool = True,
    points: int = 400,
) -> tuple[list[tuple[SlipCycle | None, str]], list[np.ndarray | None]]:
    """
    Return ``find_slip_cycles``'s list and each cycle's ``cycle_polygon`` (``points`` samples; None: no cycle).

    The polygon comes from the turn that measured the cycle (``slip_kernel.properties_and_polygon``),
    the very turn ``cycle_polygon`` repeats: the same array to the bit, without that second turn.
    The fence is the one the cycle was located with (``sinks``, or ``_fence``), as
    ``cycle_polygon``'s. Arguments as ``find_slip_cycles``'s; ``points`` 0: no polygons (all None).
    """
    from bistable_sim.core import slip_kernel as sk

    if int(points) != points or points < 0:
        raise ValueError(f"points must be an integer >= 0, got {points!r}")
    points = int(points)
    plist = list(params)
    N = len(plist)
    if hints is not None and len(hints) != N:
        raise ValueError(f"hints has {len(hints)} entries for {N} parameter sets")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    ks = np.zeros((N, sk.K_SIZE))
    z_eq = np.zeros(N)
    fence = np.zeros(N)
    look = np.zeros(N, dtype=np.bool_)
    reasons = [""] * N
    if sinks is not None and len(sinks) != N:
        raise ValueError(f"sinks has {len(sinks)} entries for {N} parameter sets")
    if around not in ("left", "right"):
        raise ValueError(f"around must be 'left' or 'right', got {around!r}")
    for i, p in enumerate(plist):
        ks[i] = sk.param_vector(p)
        if sinks is None:
            eq, f, reasons[i] = _sink_setup(p, around)
            if eq is not None:
                z_eq[i], fence[i], look[i] = eq.z, f, True
        elif sinks[i] is None:
            reasons[i] = "not a sink"
        else:
            z_eq[i], fence[i] = sinks[i]
            look[i] = True
    h = np.array([math.nan if v is None else float(v) for v in hints], dtype=float) if hints is not None else np.full(N, math.nan)
    grid = _amplitude_grid(None)
    codes = np.empty(N, dtype=np.int64)
    amplitudes = np.empty(N)
    turns = np.empty(N, dtype=np.int64)
    props = np.empty((N, sk.N_PROPERTIES))
    shapes = np.empty((N, points, 2))
    import numba

    threads = numba.get_num_threads()
    if workers is not None:
        numba.set_num_threads(min(workers, numba.config.NUMBA_NUM_THREADS))
    try:
        if isinstance(chain, bool):
            runs = min(N, 8 * numba.get_num_threads()) if chain else 0
            sk.locate_many(ks, z_eq, fence, look, h, float(width), runs, grid, sk.TAU_MAX, codes, amplitudes, turns, props,
                           shapes, bool(fd_multiplier))
        else:
            for run in _runs(chain, N):
                sk.locate_many(ks[run], z_eq[run], fence[run], look[run], h[run], float(width), 1, grid, sk.TAU_MAX,
                               codes[run], amplitudes[run], turns[run], props[run], shapes[run], bool(fd_multiplier))
    finally:
        numba.set_num_threads(threads)
    out: list[tuple[SlipCycle | None, str]] = []
    polygons: list[np.ndarray | None] = []
    for i in range(N):
        if not look[i]:
            out.append((None, reasons[i]))
        else:
            out.append(_scan_outcome(int(codes[i]), float(amplitudes[i]), int(turns[i]), props[i], around, grid))
        polygons.append(shapes[i] if points and out[-1][0] is not None else None)
    return out, polygons


def _runs(lengths: Sequence[int], N: int) -> list[slice]:
    """Return the contiguous runs of ``find_slip_cycles``'s ``chain`` lengths (each >= 1, summing to ``N``)."""
    out = []
    start = 0
    for length in lengths:
        if int(length) != length or length < 1:
            raise ValueError(f"chain run lengths must be integers >= 1, got {length!r}")
        out.append(slice(start, start + int(length)))
        start += int(length)
    if start != N:
        raise ValueError(f"chain run lengths sum to {start} for {N} parameter sets")
    return out


def _python_slip_cycle_or_reason(
    params: Params, around: str, *, amplitudes: Sequence[float] | None = None
) -> tuple[SlipCycle | None, str]:
    """``slip_cycle_or_reason`` in pure Python (``slip_return`` turns): the test oracle of ``core.slip_kernel``."""
    eq, fence, reason = _sink_setup(params, around)
    if eq is None:
        return None, reason
    z_eq = eq.z
    grid = list(amplitudes) if amplitudes is not None else np.geomspace(1e-4, 4.0, 60).tolist()

    def gap(A: float) -> float:
        r = slip_return(z_eq + A, params, z_fence=fence)
        return r.z1 - z_eq - A

    prev_A, prev_gap = None, None
    for A in grid:
        r = slip_return(z_eq + A, params, z_fence=fence)
        if not math.isfinite(r.z1):
            if prev_A is None or prev_gap is None or prev_gap > 0.0:
                return None, f"the turn of amplitude {A:.4g} around the {around} sink {r.reason}"
            # Between a shrinking turn and an invalid one: bisect for a sign change or the
            # amplitude where the turns stop being slip-only.
            lo, hi = prev_A, A
            while hi - lo > 1e-10 * max(1.0, hi):
                mid = 0.5 * (lo + hi)
                rm = slip_return(z_eq + mid, params, z_fence=fence)
                if not math.isfinite(rm.z1):
                    hi, r = mid, rm
                elif rm.z1 - z_eq - mid < 0.0:
                    lo = mid
                else:
                    A_star = brentq(gap, lo, mid, xtol=1e-13, rtol=1e-14)
                    return _slip_cycle_properties(z_eq, A_star, fence, params), ""
            return None, (
                f"no slip-only cycle around the {around} sink: the turns still shrink up to amplitude "
                f"{lo:.6g}, beyond which the turn {r.reason}"
            )
        g = r.z1 - z_eq - A
        if g > 0.0 and prev_gap is not None and prev_gap < 0.0:
            A_star = brentq(gap, prev_A, A, xtol=1e-13, rtol=1e-14)
            return _slip_cycle_properties(z_eq, A_star, fence, params), ""
        prev_A, prev_gap = A, g
    return None, f"the return map keeps one sign up to amplitude {grid[-1]:.4g}: no cycle found"


def _difference(up: float, down: float, centre: float, delta: float) -> float | None:
    """Return the derivative of the return map from its values at ``centre +- delta`` (one-sided near an end)."""
    if math.isfinite(up) and math.isfinite(down):
        return (up - down) / (2.0 * delta)
    if math.isfinite(up):
        return (up - centre) / delta
    if math.isfinite(down):
        return (centre - down) / delta
    return None


def _slip_cycle_properties(z_eq: float, A: float, fence: float, params: Params) -> SlipCycle:
    r = slip_return(z_eq + A, params, z_fence=fence, keep=True)
    delta = _FD_STEP * max(1.0, A) if A > 1e-3 else 1e-3 * A
    up = slip_return(z_eq + A + delta, params, z_fence=fence).z1
    down = slip_return(z_eq + A - delta, params, z_fence=fence).z1
    ext = _python_segment_extremes(
        hybrid.DenseSolution([(t0, t1, d, Phase.SLIP) for t0, t1, d in r.pieces]), params
    )
    return SlipCycle(
        z_min=ext.z_min,
        z_max=z_eq + A,
        z_dot_min=ext.z_dot_min,
        z_dot_max=max(ext.z_dot_max, r.v_max),
        period=r.period,
        floquet_multiplier=_difference(up, down, z_eq + A, delta),
        floquet_multiplier_liouville=math.exp(_divergence_integral(r.pieces, params)),
        equilibrium_z=z_eq,
        min_contact_force=ext.min_contact_force,
    )


def cycle_polygon(params: Params, around: str, cycle: SlipCycle, *, points: int = 400) -> np.ndarray:
    """
    Return the slip cycle as a closed polygon, shape (points, 2): ``z``, ``z_dot``.

    Compiled (``slip_kernel.polygon``); ``_python_cycle_polygon`` is its test oracle.
    """
    from bistable_sim.core import slip_kernel as sk

    named = _named_equilibria(params)
    return sk.polygon(cycle.z_max, _fence(named, around), sk.TAU_MAX, sk.param_vector(params), int(points))


def _python_cycle_polygon(params: Params, around: str, cycle: SlipCycle, *, points: int = 400) -> np.ndarray:
    """``cycle_polygon`` in pure Python (``slip_return``): the test oracle of ``slip_kernel.polygon``."""
    named = _named_equilibria(params)
    r = slip_return(cycle.z_max, params, z_fence=_fence(named, around), keep=True)
    starts = np.array([p[0] for p in r.pieces])
    taus = np.linspace(0.0, r.period, points, endpoint=False)
    idx = np.clip(np.searchsorted(starts, taus, side="right") - 1, 0, len(r.pieces) - 1)
    return np.array([r.pieces[i][2](t) for t, i in zip(taus.tolist(), idx.tolist(), strict=True)])


def inside_polygon(polygon: np.ndarray, z: np.ndarray, z_dot: np.ndarray) -> np.ndarray:
    """Tell, for each point, whether it lies inside the closed ``polygon`` (even-odd ray casting)."""
    x = np.asarray(z, dtype=float)[..., None]
    y = np.asarray(z_dot, dtype=float)[..., None]
    xa, ya = polygon[:, 0], polygon[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    straddle = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = xa + (y - ya) * (xb - xa) / (yb - ya)
    return np.count_nonzero(straddle & (x < x_cross), axis=-1) % 2 == 1


def cycle_branch(
    params: Params,
    around: str,
    *,
    num: int = 24,
    V_max: float = 5.0,
    progress: Callable[[int, int], None] | None = None,
) -> CycleBranch:
    """
    Follow the unstable slip cycle around ``around`` versus ``V``, from its Hopf point up.

    The branch starts at the stabilising Hopf point of that spiral (``core.bifurcation``) and
    ends at ``V_end``, where the cycle stops being slip-only (it touches ``z_dot = V``) or leaves
    the well; ``V_end`` is found by bisection to 1e-6. ``num`` speeds in between (uniform in
    ``sqrt(V - V_hopf)``, as the amplitude grows like it) are returned as ``points``, a
    ``CyclePoint`` per speed where the cycle was found.
    ``progress(done, total)`` is called after each of them. The branch ends either where the
    cycle would touch the belt speed or where it reaches the saddle (a homoclinic loop: the
    period grows without bound); ``end_reason`` says which.
    """
    hopf = [
        h
        for h in bifurcation.find_hopf(params, V_max=V_max)
        if h.direction == "stabilizing" and (h.equilibrium == around or h.equilibrium == "single")
    ]
    if not hopf:
        return CycleBranch(around, None, None, "no stabilising Hopf point", ())
    V_h = hopf[0].V

    def exists(V: float) -> bool:
        return find_slip_cycle(params.replace(V=V), around) is not None

    V_lo, V_hi = V_h * (1.0 + 1e-6) + 1e-9, None
    step = 0.05
    V = V_lo
    while V < V_max:
        V_next = min(V_max, V + step)
        if not exists(V_next):
            V_hi = V_next
            break
        V = V_next
        step *= 1.5
    if V_hi is None:
        V_end, reason = V_max, f"cycle still slip-only at V_max={V_max:g}"
    else:
        lo, hi = V, V_hi
        while hi - lo > 1e-6:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if exists(mid) else (lo, mid)
        V_end = lo
        reason = slip_cycle_or_reason(params.replace(V=hi), around)[1]
    s = np.linspace(0.0, math.sqrt(V_end - V_h), num + 1)[1:]
    points = []
    for k, V in enumerate((V_h + s * s).tolist()):
        V = min(max(V, V_lo), V_end)
        c = find_slip_cycle(params.replace(V=V), around)
        if c is not None:
            points.append(CyclePoint(V, c))
        if progress is not None:
            progress(k + 1, num)
    return CycleBranch(around, V_h, V_end, reason, tuple(points))


# ---------------------------------------------------------------------------------------------
# Attractors
# ---------------------------------------------------------------------------------------------


def _cycle_of(params: Params, name: str, cycles: Mapping[str, SlipCycle | None] | None) -> SlipCycle | None:
    """Return ``cycles[name]`` when the caller passed it (precomputed), else ``find_slip_cycle(params, name)``."""
    if cycles is not None and name in cycles:
        return cycles[name]
    return find_slip_cycle(params, name)


def default_start(
    params: Params, *, cycles: Mapping[str, SlipCycle | None] | None = None
) -> tuple[float, float]:
    """
    Return the default start of ``find_attractor``: near the right equilibrium, outside any cycle.

    ``(z_eq + offset, 0)`` with ``offset`` 0.05, or 1.25 times the slip cycle's reach plus 0.05
    when the right equilibrium is a sink enclosed by an unstable cycle. ``cycles``: precomputed
    ``find_slip_cycle(params, name)`` by name (``left``, ``right``; None: no cycle), as in
    ``attractor_details``.
    """
    named = _named_equilibria(params)
    if "right" not in named:
        return 0.0, 0.0
    eq = named["right"]
    offset = 0.05
    cycle = _cycle_of(params, "right", cycles)
    if cycle is not None:
        offset += 1.25 * (cycle.z_max - eq.z)
    return eq.z + offset, 0.0


def _rest_orbit(z: float, stick_fraction: float, contact_force: float) -> Orbit:
    """Return the ``equilibrium`` orbit of a slider at rest at ``z``."""
    return Orbit(
        attractor=Attractor.EQUILIBRIUM,
        period=None,
        z_min=z,
        z_max=z,
        z_dot_min=0.0,
        z_dot_max=0.0,
        stick_fraction=stick_fraction,
        stick_onset_z=None,
        stick_to_slip_z=None,
        min_contact_force=contact_force,
        overshoot=False,
        floquet_multiplier=None,
    )


def _equilibrium_result(eq: equilibria.Equilibrium) -> Orbit:
    """Return the orbit of a trajectory that converges to the sink ``eq`` (slipping: ``stick_fraction`` 0)."""
    return _rest_orbit(eq.z, 0.0, eq.contact_force)


def _rest_result(z: float, params: Params) -> Orbit:
    """Return the orbit of a slider held at rest by static friction (belt stopped, ``V = 0``)."""
    return _rest_orbit(z, 1.0, stick_contact_force(z, params))


def find_attractor(params: Params, z0: float | None = None, z_dot0: float | None = None) -> Orbit:
    """
    Return the attractor reached from ``(z0, z_dot0)`` as an ``Orbit`` (the fields ``ORBIT_KEYS``).

    See ``attractor_details`` (the same with the start, a ``message`` and, per attractor, more
    fields); ``attractor`` is ``not_converged`` when it could not be classified.
    """
    return attractor_details(params, z0, z_dot0).as_orbit()


def _repeated_exit(exits: list[float]) -> int:
    """Return how many stick episodes ago the last exit point occurred before (0: never)."""
    for back in range(1, len(exits)):
        if _same_point(exits[-1], exits[-1 - back]):
            return back
    return 0


def attractor_details(
    params: Params,
    z0: float | None = None,
    z_dot0: float | None = None,
    *,
    tau_max: float | None = None,
    cycles: Mapping[str, SlipCycle | None] | None = None,
) -> AttractorDetails:
    """
    Return the attractor reached from ``(z0, z_dot0)`` (default: ``default_start``) as ``AttractorDetails``.

    The trajectory is followed with the hybrid integrator until its stick episodes settle, it
    enters the region inside the unstable slip cycle of a sink (it then converges to that sink:
    ``equilibrium``, with the equilibrium's z), or it comes within 1e-3 of a sink (a tenth of its
    slip cycle's reach if smaller), where the linearisation decides. Every onset inside one hold
    interval rides the belt to the same stick-to-slip point, so the stick episodes have settled
    when two consecutive ones leave the belt at the same point: the next onset is then on the
    stick-slip orbit, which is located from it as the fixed point of the onset return map. Earlier
    episodes are transients (e.g. at V = 0.5 a stick left of the saddle ends in the narrow slip
    window of ``F_net`` near z = -1.48 and re-sticks at once in the next hold interval).

    With the belt stopped (``V = 0``) a slider that sticks stays at rest there: ``equilibrium``
    at that z (``equilibrium`` ``stuck``, ``stick_fraction`` 1).

    Fields: ``ORBIT_KEYS``, plus ``z0``, ``z_dot0`` (the start), ``message`` (empty unless not
    converged) and, for an equilibrium, ``equilibrium`` (its name), for the stick-slip orbit
    ``stick_time``, ``slip_time``, ``events``. Numerical trouble is a status, not an exception:
    ``attractor`` is ``not_converged`` (all other ``ORBIT_KEYS`` None) and ``message`` says why when
    nothing is reached within tau = 30000, the integration fails, the stick episodes cycle through
    several hold intervals (a multi-stick orbit, not located here), or the fixed point is not found.
    A stable slip-only cycle is not looked for: none was found in a scan of the paper's parameter
    ranges, and such a start ends as ``not_converged``. ``tau_max``: the horizon (default 30000).
    ``cycles``: the slip cycles of these parameters when the caller has them already (e.g. from
    ``find_slip_cycles`` over a map), ``{name: find_slip_cycle(params, name)}`` for ``left``/``right``
    (None: no cycle); a sink not named there is looked up as usual.
    """
    if tau_max is None:
        tau_max = _ATTRACTOR_HORIZON
    if z0 is None or z_dot0 is None:
        dz, dv = default_start(params, cycles=cycles)
        z0 = dz if z0 is None else z0
        z_dot0 = dv if z_dot0 is None else z_dot0
    state = hybrid.initial_state(z0, z_dot0, params)

    def reached(orbit: Orbit, equilibrium: str | None = None) -> AttractorDetails:
        return AttractorDetails.of(orbit, z0, z_dot0, equilibrium=equilibrium)

    def not_converged(message: str) -> AttractorDetails:
        return AttractorDetails.of(Orbit.not_converged(), z0, z_dot0, message=message)

    named = _named_equilibria(params)
    sinks = {k: e for k, e in named.items() if e.kind in ("spiral_sink", "node_sink")}
    polygons = {}
    # Within this distance of a sink the linearisation decides: a tenth of its slip cycle's
    # reach, or 1e-3 when no slip-only cycle bounds its basin.
    radius = {}
    for name, eq in sinks.items():
        cycle = _cycle_of(params, name, cycles)
        radius[name] = _SINK_RADIUS
        if cycle is not None:
            polygons[name] = cycle_polygon(params, name, cycle)
            radius[name] = min(_SINK_RADIUS, 0.1 * (cycle.z_max - eq.z))
    exits: list[float] = []  # where each stick episode so far ended
    while state.tau < tau_max:
        tr = hybrid.simulate(state, state.tau + _CHUNK, params, stop_on=(EventKind.STICK_ONSET,))
        if tr.status != "ok":
            return not_converged(f"integration stopped near tau={tr.final_state.tau:g}: {tr.message}")
        exits += [ev.z for ev in tr.events if ev.phase_before is Phase.STICK and ev.phase_after is not Phase.STICK]
        if tr.events and tr.events[-1].kind is EventKind.STICK_ONSET:
            back = _repeated_exit(exits)
            if back == 1:
                try:
                    return reached(stick_slip_orbit(tr.events[-1].z, params))
                except OrbitError as err:
                    return not_converged(str(err))
            if back > 1:
                return not_converged(
                    f"the stick episodes cycle through {back} hold intervals (stick exits at "
                    f"{', '.join(f'{z:.9g}' for z in exits[-back:])}): a multi-stick orbit, not located"
                )
        if params.V == 0.0 and tr.final_state.phase is Phase.STICK:
            # The belt is stopped: a stuck slider stays where it is for ever.
            return reached(_rest_result(tr.final_state.z, params), "stuck")
        slip = tr.phase == Phase.SLIP
        for name, poly in polygons.items():
            if np.any(inside_polygon(poly, tr.z[slip], tr.z_dot[slip])):
                return reached(_equilibrium_result(sinks[name]), name)
        for name, eq in sinks.items():
            if tr.phase[-1] == Phase.SLIP and math.hypot(tr.z[-1] - eq.z, tr.z_dot[-1]) < radius[name]:
                return reached(_equilibrium_result(eq), name)
        state = tr.final_state
    return not_converged(f"no attractor identified within tau={tau_max:g} from z0={z0!r}, z_dot0={z_dot0!r}")
