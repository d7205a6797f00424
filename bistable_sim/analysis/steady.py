"""
Steady state of one segment: discard the transient, classify the motion, measure the orbit.

Classification, tried in this order on the samples and events of one segment:

- **stick-slip orbit** (``stick_slip_orbit``): the slider keeps sticking to the belt up to the end of the segment and
  the times between stick entries (events whose ``phase_after`` is stick, located exactly by
  the integrator) repeat: the last ``n_cycles`` periods, each the sum of ``q`` successive
  intervals (``q = 1..max_multiplicity``, the smallest that passes), have a relative spread
  ``(max - min)/mean < period_rtol``. The steady part starts at the earliest stick entry from
  which every later period is within ``period_rtol`` of the final one; the period is the mean
  over the steady part (exact event times, so good to ~1e-12).
- otherwise the motion after the last stick phase is pure slip. Its z extrema are located on
  the Poincare section ``z_dot = 0`` by cubic Hermite interpolation of (z, z_dot) between
  samples. **equilibrium** (decaying oscillation): the last half-cycle amplitude
  ``|z_k - z_{k-1}|`` of successive extrema is below ``amplitude_tol`` (or, without extrema,
  z spans less than ``amplitude_tol`` over the last half of the window and ``|z_dot|`` is that
  small); the steady part starts where the amplitude fell below it for good.
  **slip-only limit cycle** (``slip_limit_cycle``): the last ``n_cycles`` section periods and section values of z
  (maxima) have relative spreads below ``section_rtol``.
- **not converged**, with the reason (too few cycles, period not settled, growing or still
  decaying oscillation above the threshold).

Cycle-to-cycle spread (max - min of the last ``n_cycles`` periods) is reported as the
convergence measure. Everything is dimensionless (tau, z) except the ``*_ns`` stamps.

Holes in the recording (``analysis.gaps``: missing samples, phase changes without their event)
split the analysis: only the samples after the last hole are classified, nothing is
interpolated across a gap, and ``SteadyState.gaps`` says what was missing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from bistable_sim.analysis.gaps import Gaps, find_gaps, finite_records, last_intact
from bistable_sim.analysis.series import (
    PHASE_STICK,
    EventKind,
    EventSeries,
    StateSeries,
    json_ready,
)
from bistable_sim.core.attractors import Attractor

# The shared vocabulary (``core.attractors``): these names are the JSON values of ``analyze_bag``.
EQUILIBRIUM = Attractor.EQUILIBRIUM
STICK_SLIP = Attractor.STICK_SLIP_ORBIT
SLIP_CYCLE = Attractor.SLIP_LIMIT_CYCLE
NOT_CONVERGED = Attractor.NOT_CONVERGED
ATTRACTORS = tuple(Attractor)

_BOUNDARY_KINDS = (int(EventKind.COMMAND_APPLIED), int(EventKind.RESET), int(EventKind.STATUS),
                   int(EventKind.COMMAND_REJECTED), int(EventKind.PARAMETERS_CHANGED))


@dataclass(frozen=True)
class ConvergenceOptions:
    """
    Thresholds of the convergence tests (see the module docstring).

    ``period_rtol`` relative spread of stick-slip periods (exact events); ``section_rtol``
    relative spread of slip-cycle section periods and z (interpolated between samples);
    ``amplitude_tol`` half-cycle amplitude in z below which the motion is at rest;
    ``n_cycles`` the number of last periods compared; ``max_multiplicity`` the most stick
    phases per period looked for.
    """

    period_rtol: float = 1e-8
    section_rtol: float = 1e-4
    amplitude_tol: float = 1e-4
    n_cycles: int = 3
    max_multiplicity: int = 4

    def __post_init__(self) -> None:
        for name in ("period_rtol", "section_rtol", "amplitude_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not 2 <= self.n_cycles <= 1_000_000:
            raise ValueError(f"n_cycles must be in [2, 1000000], got {_short_int(self.n_cycles)}")
        if not 1 <= self.max_multiplicity <= 1000:
            raise ValueError(f"max_multiplicity must be in [1, 1000], got {_short_int(self.max_multiplicity)}")


def _short_int(value: int) -> str:
    """Return an integer for a message, with 3 significant digits beyond 15 digits."""
    text = str(abs(value)) if isinstance(value, int) else repr(value)
    if not isinstance(value, int) or len(text) <= 15:
        return repr(value)
    return f"{'-' if value < 0 else ''}{text[0]}.{text[1:3]}e+{len(text) - 1}"


@dataclass(frozen=True)
class SteadyState:
    """
    The measured steady state of a segment (dimensionless; ``None`` where not applicable).

    ``attractor`` one of ``ATTRACTORS``; ``reason`` the convergence test's verdict in words;
    ``tau_steady``/``t_steady_ns`` where the steady part starts; ``n_cycles`` periods in it;
    ``period`` [tau] and ``period_method`` (``"stick_events"`` or ``"poincare_section"``);
    ``period_spread`` max - min of the last periods [tau] and ``relative_spread``;
    ``multiplicity`` stick phases per period; the orbit's ``z``/``z_dot`` range,
    ``stick_fraction``, ``stick_onset_z``, ``stick_to_slip_z`` and ``min_contact_force`` over
    the steady part; ``z_equilibrium``, ``amplitude`` (last half-cycle), ``decay_ratio``
    (amplitude ratio per full cycle) and ``damped_period`` for slip motion; counts of
    overshoot starts and detachments in the segment and in its steady part; ``gaps`` the
    segment's holes (``analysis.gaps.Gaps``; the classification used only the samples after
    the last one).
    """

    attractor: Attractor
    reason: str
    tau_steady: float | None = None
    t_steady_ns: int | None = None
    n_cycles: int = 0
    period: float | None = None
    period_method: str | None = None
    period_spread: float | None = None
    relative_spread: float | None = None
    multiplicity: int | None = None
    z_min: float | None = None
    z_max: float | None = None
    z_dot_min: float | None = None
    z_dot_max: float | None = None
    stick_fraction: float | None = None
    stick_onset_z: float | None = None
    stick_to_slip_z: float | None = None
    min_contact_force: float | None = None
    z_equilibrium: float | None = None
    amplitude: float | None = None
    decay_ratio: float | None = None
    damped_period: float | None = None
    overshoots: int = 0
    detachments: int = 0
    overshoots_steady: int = 0
    detachments_steady: int = 0
    stick_intervals: np.ndarray = field(default_factory=lambda: np.empty((0, 2)), repr=False)
    gaps: Gaps | None = None

    def as_dict(self) -> dict:
        """Return the figures as JSON-ready builtins (stick intervals left out)."""
        values = asdict(self)
        values.pop("stick_intervals")
        values["gaps"] = None if self.gaps is None else self.gaps.as_dict()
        return json_ready(values)


def stick_intervals(states: StateSeries, events: EventSeries) -> np.ndarray:
    """
    Return the stick intervals of a segment as an array (j, 2) of [tau_on, tau_off].

    A stick phase starts at an event whose ``phase_after`` is stick and ends at the next event
    whose ``phase_before`` is stick (stick-to-slip, overshoot start or detachment). A phase
    already running at the first sample starts there; one still running at the end ends at
    the last sample.
    """
    if len(states) == 0:
        return np.empty((0, 2))
    intervals = []
    on = states.tau[0] if states.phase[0] == PHASE_STICK else None
    for i in range(len(events)):
        before, after = events.phase_before[i], events.phase_after[i]
        if on is not None and before == PHASE_STICK and after != PHASE_STICK:
            intervals.append((on, events.tau[i]))
            on = None
        elif on is None and after == PHASE_STICK and before != PHASE_STICK:
            on = events.tau[i]
    if on is not None:
        intervals.append((on, states.tau[-1]))
    return np.asarray(intervals, dtype=float).reshape(-1, 2)


def hermite_extrema(tau: np.ndarray, z: np.ndarray, z_dot: np.ndarray, *,
                    max_step: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Locate the extrema of z where ``z_dot`` changes sign between samples.

    Between samples i and i+1 z is the cubic Hermite interpolant of (z, z_dot); its derivative
    is a quadratic whose root in [0, 1] is the section crossing. Pairs of samples further apart
    than ``max_step`` (a gap in the recording) are not interpolated. Returns ``tau_x``, ``z_x``
    (shape (j,)) and ``is_max`` (bool, shape (j,): z_dot went from > 0 to <= 0).
    """
    v0, v1 = z_dot[:-1], z_dot[1:]
    idx = np.flatnonzero(((v0 > 0) & (v1 <= 0)) | ((v0 < 0) & (v1 >= 0)))
    idx = idx[tau[idx + 1] > tau[idx]]
    if max_step is not None:
        idx = idx[tau[idx + 1] - tau[idx] <= max_step]
    if idx.size == 0:
        empty = np.empty(0)
        return empty, empty, np.empty(0, dtype=bool)
    h = tau[idx + 1] - tau[idx]
    za, zb, va, vb = z[idx], z[idx + 1], v0[idx], v1[idx]
    a = 6.0 * za + 3.0 * h * va - 6.0 * zb + 3.0 * h * vb
    b = -6.0 * za - 4.0 * h * va + 6.0 * zb - 2.0 * h * vb
    c = h * va
    s_lin = va / (va - vb)
    disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
    # Of the two roots (stable form; a ~ 0 leaves r2 = -c/b), take the one in [0, 1] nearest the
    # linear-interpolation crossing; with none in [0, 1] (not expected), the linear crossing.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q = -0.5 * (b + np.copysign(disc, b))
        r1, r2 = q / a, c / q
        d1 = np.where(np.isfinite(r1) & (r1 >= 0.0) & (r1 <= 1.0), np.abs(r1 - s_lin), np.inf)
        d2 = np.where(np.isfinite(r2) & (r2 >= 0.0) & (r2 <= 1.0), np.abs(r2 - s_lin), np.inf)
    s = np.where(d1 < d2, r1, np.where(np.isfinite(d2), r2, s_lin))
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    z_x = h00 * za + h10 * h * va + h01 * zb + h11 * h * vb
    return tau[idx] + s * h, z_x, va > 0


def _refined_extreme(tau: np.ndarray, y: np.ndarray, phase: np.ndarray, *, largest: bool) -> float:
    """Return the extreme of sampled ``y``, refined by the parabola through a strict interior extremum."""
    i = int(np.argmax(y) if largest else np.argmin(y))
    best = float(y[i])
    if not (0 < i < y.size - 1 and phase[i - 1] == phase[i] == phase[i + 1]):
        return best
    t0, t1, t2 = tau[i - 1 : i + 2]
    y0, y1, y2 = y[i - 1 : i + 2]
    strict = (y1 > y0 and y1 > y2) if largest else (y1 < y0 and y1 < y2)
    den = (t1 - t0) * (y1 - y2) - (t1 - t2) * (y1 - y0)
    if not strict or den == 0.0:
        return best
    t_star = t1 - 0.5 * ((t1 - t0) ** 2 * (y1 - y2) - (t1 - t2) ** 2 * (y1 - y0)) / den
    d1, d2 = (y1 - y0) / (t1 - t0), (y2 - y1) / (t2 - t1)
    vertex = y0 + d1 * (t_star - t0) + (d2 - d1) / (t2 - t0) * (t_star - t0) * (t_star - t1)
    return float(max(best, vertex) if largest else min(best, vertex))


def _tau_to_ns(states: StateSeries, tau: float, omega: float) -> int:
    i = int(np.clip(np.searchsorted(states.tau, tau), 0, len(states) - 1))
    return int(states.stamp_ns[i] + round((tau - states.tau[i]) / omega * 1e9))


def _event_counts(events: EventSeries, tau_from: float) -> tuple[int, int, int, int]:
    over = events.kind == EventKind.OVERSHOOT_START
    det = events.kind == EventKind.DETACHMENT
    late = events.tau >= tau_from
    return int(over.sum()), int(det.sum()), int((over & late).sum()), int((det & late).sum())


def _periodic_match(entries: np.ndarray, options: ConvergenceOptions) -> tuple[int, np.ndarray] | None:
    """Return (q, periods) for the smallest multiplicity whose last periods agree, else None."""
    for q in range(1, options.max_multiplicity + 1):
        if entries.size < options.n_cycles * q + 1:
            return None
        last = entries[::-1][:: q][: options.n_cycles + 1][::-1]
        periods = np.diff(last)
        if (periods.max() - periods.min()) <= options.period_rtol * periods.mean():
            return q, periods
    return None


def _orbit_figures(states: StateSeries, events: EventSeries, tau0: float, tau1: float) -> dict:
    in_window = (states.tau >= tau0) & (states.tau <= tau1)
    tau, z, z_dot = states.tau[in_window], states.z[in_window], states.z_dot[in_window]
    phase, R = states.phase[in_window], states.contact_force[in_window]
    ev = (events.tau >= tau0) & (events.tau <= tau1)
    _, z_x, _ = hermite_extrema(tau, z, z_dot)
    z_candidates = np.concatenate([z, z_x, events.z[ev]])
    z_dot_ev, R_ev = events.z_dot[ev], events.contact_force[ev]
    return {
        "z_min": float(z_candidates.min()),
        "z_max": float(z_candidates.max()),
        "z_dot_min": float(np.min(np.append(z_dot_ev, _refined_extreme(tau, z_dot, phase, largest=False)))),
        "z_dot_max": float(np.max(np.append(z_dot_ev, _refined_extreme(tau, z_dot, phase, largest=True)))),
        "min_contact_force": float(np.min(np.append(R_ev, _refined_extreme(tau, R, phase, largest=False)))),
    }


def _stick_slip(states: StateSeries, events: EventSeries, intervals: np.ndarray, omega: float,
                options: ConvergenceOptions) -> SteadyState | str:
    """Measure a stick-slip orbit, or return why the stick phases are not periodic."""
    entering = (events.phase_after == PHASE_STICK) & (events.phase_before != PHASE_STICK)
    entering &= ~np.isin(events.kind, _BOUNDARY_KINDS)
    entry_idx = np.flatnonzero(entering)
    entries = events.tau[entry_idx]
    match = _periodic_match(entries, options)
    if match is None:
        need = options.n_cycles + 1
        if entries.size < need:
            return f"too few stick phases: {entries.size} stick onsets, need at least {need}"
        periods = np.diff(entries[-need:])
        spread = (periods.max() - periods.min()) / periods.mean()
        return (f"stick-slip period not settled: relative spread {spread:.3g} of the last "
                f"{options.n_cycles} periods > {options.period_rtol:g}")
    q, periods = match
    period_final = float(periods[-1])
    # Walk back while every period of q intervals stays within tolerance of the final one.
    j0 = entries.size - 1 - options.n_cycles * q
    while j0 - q >= 0 and abs((entries[j0] - entries[j0 - q]) - period_final) <= options.period_rtol * period_final:
        j0 -= q
    n_cycles = (entries.size - 1 - j0) // q
    tau0, tau1 = float(entries[j0]), float(entries[j0 + n_cycles * q])
    period = (tau1 - tau0) / n_cycles
    stuck = np.clip(np.minimum(intervals[:, 1], tau1) - np.maximum(intervals[:, 0], tau0), 0.0, None).sum()
    window_events = events.slice(int(entry_idx[j0]), len(events))
    exits = np.flatnonzero((window_events.kind == EventKind.STICK_TO_SLIP) & (window_events.tau <= tau1))
    over, det, over_s, det_s = _event_counts(events, tau0)
    return SteadyState(
        attractor=STICK_SLIP,
        reason=(f"converged: relative spread {(periods.max() - periods.min()) / periods.mean():.3g} of the "
                f"last {options.n_cycles} stick-slip periods <= {options.period_rtol:g}"),
        tau_steady=tau0, t_steady_ns=_tau_to_ns(states, tau0, omega), n_cycles=int(n_cycles),
        period=float(period), period_method="stick_events",
        period_spread=float(periods.max() - periods.min()),
        relative_spread=float((periods.max() - periods.min()) / periods.mean()), multiplicity=q,
        stick_fraction=float(stuck / (tau1 - tau0)),
        stick_onset_z=float(events.z[entry_idx[-1]]),
        stick_to_slip_z=float(window_events.z[exits[-1]]) if exits.size else None,
        overshoots=over, detachments=det, overshoots_steady=over_s, detachments_steady=det_s,
        stick_intervals=intervals, **_orbit_figures(states, events, tau0, tau1),
    )


def _slip_motion(states: StateSeries, events: EventSeries, intervals: np.ndarray, omega: float,
                 options: ConvergenceOptions) -> SteadyState:
    """Classify the pure-slip tail of a segment: equilibrium, slip cycle or not converged."""
    tau_from = float(intervals[-1, 1]) if intervals.size else float(states.tau[0])
    tail = states.tau >= tau_from
    tau, z, z_dot = states.tau[tail], states.z[tail], states.z_dot[tail]
    over, det, _, _ = _event_counts(events, -math.inf)
    common = {"overshoots": over, "detachments": det, "stick_intervals": intervals}

    def steady(attractor: str, reason: str, tau0: float, **figures: object) -> SteadyState:
        _, _, over_s, det_s = _event_counts(events, tau0)
        return SteadyState(attractor=attractor, reason=reason, tau_steady=tau0,
                           t_steady_ns=_tau_to_ns(states, tau0, omega), stick_fraction=0.0,
                           overshoots_steady=over_s, detachments_steady=det_s, **common, **figures)

    if tau.size < 3:
        return SteadyState(NOT_CONVERGED, f"too few samples after the last stick phase: {tau.size}", **common)
    tau_x, z_x, is_max = hermite_extrema(tau, z, z_dot)
    amplitudes = np.abs(np.diff(z_x))
    if z_x.size == 0:
        half = tau >= tau[0] + 0.5 * (tau[-1] - tau[0])
        span = float(np.ptp(z[half]))
        if span < options.amplitude_tol and abs(z_dot[-1]) < options.amplitude_tol:
            return steady(EQUILIBRIUM, f"converged: at rest, z spans {span:.3g} < {options.amplitude_tol:g} "
                          "with no oscillation", float(tau[half][0]), z_equilibrium=float(z[-1]),
                          amplitude=span, **_orbit_figures(states, events, float(tau[half][0]), float(tau[-1])))
        return SteadyState(NOT_CONVERGED, f"no oscillation and not at rest: z spans {span:.3g} over the "
                           "last half of the segment", **common)
    ratio = None
    if amplitudes.size >= 3:
        ratio = float(np.median(amplitudes[2:] / np.maximum(amplitudes[:-2], 1e-300)))
    damped = float(np.median(np.diff(tau_x[is_max]))) if is_max.sum() >= 2 else None
    if amplitudes.size >= 1 and amplitudes[-1] < options.amplitude_tol:
        big = np.flatnonzero(amplitudes >= options.amplitude_tol)
        k0 = int(big[-1] + 1) if big.size else 0
        tau0 = float(tau_x[k0])
        return steady(EQUILIBRIUM, f"converged: half-cycle amplitude {amplitudes[-1]:.3g} < "
                      f"{options.amplitude_tol:g} (decay ratio {ratio if ratio is not None else float('nan'):.3g} "
                      "per cycle)", tau0, z_equilibrium=float(0.5 * (z_x[-1] + z_x[-2])) if z_x.size > 1
                      else float(z_x[-1]), amplitude=float(amplitudes[-1]), decay_ratio=ratio,
                      damped_period=damped, **_orbit_figures(states, events, tau0, float(tau[-1])))
    maxima_tau, maxima_z = tau_x[is_max], z_x[is_max]
    need = options.n_cycles + 1
    if maxima_tau.size >= need:
        periods = np.diff(maxima_tau[-need:])
        scale = max(float(amplitudes[-2:].max()), options.amplitude_tol)
        p_spread = (periods.max() - periods.min()) / periods.mean()
        z_spread = np.ptp(maxima_z[-need:]) / scale
        if p_spread <= options.section_rtol and z_spread <= options.section_rtol:
            period_final = float(periods[-1])
            k0 = maxima_tau.size - need
            while k0 > 0 and abs(maxima_tau[k0] - maxima_tau[k0 - 1] - period_final) <= \
                    options.section_rtol * period_final and \
                    abs(maxima_z[k0 - 1] - maxima_z[-1]) <= options.section_rtol * scale:
                k0 -= 1
            tau0, tau1 = float(maxima_tau[k0]), float(maxima_tau[-1])
            n_cycles = maxima_tau.size - 1 - k0
            return steady(SLIP_CYCLE, f"converged: relative spreads of the last {options.n_cycles} Poincare "
                          f"section periods {p_spread:.3g} and z {z_spread:.3g} <= {options.section_rtol:g}",
                          tau0, n_cycles=int(n_cycles), period=(tau1 - tau0) / n_cycles,
                          period_method="poincare_section", period_spread=float(np.ptp(periods)),
                          relative_spread=float(p_spread), amplitude=float(amplitudes[-1]),
                          decay_ratio=ratio, **_orbit_figures(states, events, tau0, tau1))
    if ratio is not None and ratio < 1.0:
        more = math.log(options.amplitude_tol / amplitudes[-1]) / math.log(ratio)
        reason = (f"decaying oscillation (amplitude ratio {ratio:.4g} per cycle), amplitude "
                  f"{amplitudes[-1]:.3g} still above {options.amplitude_tol:g} (about {math.ceil(more)} "
                  "more cycles needed)")
    elif ratio is not None and ratio > 1.0:
        reason = f"growing oscillation (amplitude ratio {ratio:.4g} per cycle), amplitude {amplitudes[-1]:.3g}"
    else:
        reason = f"too few cycles: {maxima_tau.size} Poincare section crossings, need at least {need}"
    return SteadyState(NOT_CONVERGED, reason, amplitude=float(amplitudes[-1]) if amplitudes.size else None,
                       decay_ratio=ratio, damped_period=damped, **common)


def classify_segment(states: StateSeries, events: EventSeries, *, omega: float,
                     options: ConvergenceOptions | None = None, sample_interval_ns: float | None = None,
                     t_start_ns: int | None = None, t_end_ns: int | None = None) -> SteadyState:
    """
    Discard the transient of one segment and classify its steady state.

    ``states``/``events`` hold only this segment's records; ``omega`` [rad/s] converts tau to
    the stamps. Stick-slip is reported when stick phases go on to the end of the segment
    (the last one started at most one period before its end); otherwise the slip motion after
    the last stick phase is classified. See the module docstring for the tests.
    ``sample_interval_ns`` is the node's sample grid spacing if known (else the samples'
    median spacing), ``t_start_ns``/``t_end_ns`` the segment's bounds: holes are found with
    them (``analysis.gaps``) and only the samples after the last hole are classified.
    """
    states, events, bad_states, bad_events = finite_records(states, events)
    gaps = replace(find_gaps(states, events, interval_ns=sample_interval_ns, t_start_ns=t_start_ns,
                             t_end_ns=t_end_ns), nonfinite_samples=bad_states, nonfinite_events=bad_events)
    if len(states) == 0:
        return SteadyState(NOT_CONVERGED, f"no finite sample in the segment ({gaps.describe()})", gaps=gaps)
    result = _classify_intact(*last_intact(states, events, gaps), omega=omega,
                              options=options or ConvergenceOptions())
    if gaps.complete:
        return replace(result, gaps=gaps)
    reason = f"{result.reason} ({gaps.describe()}"
    if gaps.intact_from:
        reason += (f"; only the {len(states) - gaps.intact_from} samples after the last hole, from "
                   f"t = {states.stamp_ns[gaps.intact_from] * 1e-9:.6f} s, were analysed")
    return replace(result, gaps=gaps, reason=reason + ")")


def _classify_intact(states: StateSeries, events: EventSeries, *, omega: float,
                     options: ConvergenceOptions) -> SteadyState:
    intervals = stick_intervals(states, events)
    if intervals.size:
        result = _stick_slip(states, events, intervals, omega, options)
        if isinstance(result, SteadyState):
            if states.tau[-1] - intervals[-1, 0] <= 1.05 * result.period:
                return result
        elif _sticking_to_end(states, intervals):
            over, det, _, _ = _event_counts(events, -math.inf)
            return SteadyState(NOT_CONVERGED, result, overshoots=over, detachments=det,
                               stick_intervals=intervals)
    return _slip_motion(states, events, intervals, omega, options)


def _sticking_to_end(states: StateSeries, intervals: np.ndarray) -> bool:
    """Tell whether stick phases still recur near the end (the gap after the last is not long)."""
    if intervals.shape[0] < 2:
        return intervals.shape[0] == 1 and intervals[-1, 1] >= states.tau[-1]
    gaps = np.diff(intervals[:, 0])
    return bool(states.tau[-1] - intervals[-1, 0] <= 1.5 * gaps.max())
