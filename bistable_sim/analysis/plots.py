"""
Figures of an analysed recording (matplotlib, Agg backend); no numerics beyond what display needs.

Each function takes results already computed (``session.BagAnalysis``, curves from
``compare``) and returns a ``Figure``; ``report`` saves them. Long recordings are drawn
through a min/max envelope of at most ``max_points`` points per line, which keeps every
extreme visible; stick phases too narrow to shade one by one are shown as their share of
time per bin (``stick_coverage``).
"""

from __future__ import annotations

from types import MappingProxyType

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.colors import LinearSegmentedColormap, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from bistable_sim.analysis.series import StateSeries
from bistable_sim.analysis.session import BagAnalysis, SegmentAnalysis
from bistable_sim.analysis.steady import EQUILIBRIUM

_MARKERS = {"saddle": "x", "spiral_source": "P", "node_source": "P", "spiral_sink": "o", "node_sink": "o"}


def envelope(x: np.ndarray, y: np.ndarray, max_points: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """
    Decimate a line to at most ``max_points`` points keeping each bucket's min and max.

    ``x``, ``y`` shape (k,); returns two arrays of equal length <= ``max_points`` (+2).
    """
    k = x.size
    if k <= max_points:
        return x, y
    size = -(-k // (max_points // 2))
    buckets = -(-k // size)
    padded = np.concatenate([y, np.full(buckets * size - k, y[-1])]).reshape(buckets, size)
    base = np.arange(buckets) * size
    i_lo = np.minimum(base + padded.argmin(axis=1), k - 1)
    i_hi = np.minimum(base + padded.argmax(axis=1), k - 1)
    order = np.sort(np.column_stack([i_lo, i_hi]), axis=1).ravel()
    return x[order], y[order]


def _seconds(stamp_ns: np.ndarray | int) -> np.ndarray:
    return np.asarray(stamp_ns, dtype=np.float64) * 1e-9


def stick_spans_s(states: StateSeries, seg: SegmentAnalysis) -> list[tuple[float, float]]:
    """Return a segment's stick intervals as ``(start_s, width_s)`` on the recording's time line."""
    sl = seg.segment.state_slice
    tau, t = states.tau[sl], _seconds(states.stamp_ns[sl])
    intervals = seg.steady.stick_intervals
    if intervals.size == 0 or tau.size < 2:
        return []
    t_on = np.interp(intervals[:, 0], tau, t)
    t_off = np.interp(intervals[:, 1], tau, t)
    return list(zip(t_on.tolist(), (t_off - t_on).tolist(), strict=True))


def phase_portrait(analysis: BagAnalysis, seg: SegmentAnalysis, *,
                   predicted_orbit: np.ndarray | None = None,
                   cycles: list[tuple[str, np.ndarray]] = (), max_points: int = 20000) -> Figure:
    """
    Draw one segment in the (z, z_dot) plane.

    The transient in grey, the steady part in colour, the predicted attractor's orbit
    (``predicted_orbit``, shape (k, 2)) dashed, the predicted unstable slip cycles
    (``cycles``: label and (k, 2) polygon) dotted, the equilibria marked by kind, the belt
    speed ``z_dot = V`` as a line. At most ``max_points`` samples of each part are drawn
    (the transient thinned evenly, the steady part's last ones).
    """
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.add_subplot()
    sl = seg.segment.state_slice
    tau, z, z_dot = analysis.states.tau[sl], analysis.states.z[sl], analysis.states.z_dot[sl]
    steady_from = seg.steady.tau_steady if seg.steady.tau_steady is not None else np.inf
    early = np.flatnonzero(tau < steady_from)
    late = np.flatnonzero(tau >= steady_from)[-max_points:]
    if early.size:
        early = early[:: max(1, early.size // max_points)]
        ax.plot(z[early], z_dot[early], color="0.7", lw=0.6, label="transient")
    if late.size:
        ax.plot(z[late], z_dot[late], color="C0", lw=1.2, label=f"measured: {seg.steady.attractor}")
    if seg.steady.z_equilibrium is not None and seg.steady.attractor == EQUILIBRIUM:
        # At rest the steady part is a dot under the equilibrium's marker: ring it.
        ax.plot(seg.steady.z_equilibrium, 0.0, "o", mfc="none", mec="C0", mew=1.5, ms=14,
                label=f"measured rest point z = {seg.steady.z_equilibrium:.4f}")
    if predicted_orbit is not None and predicted_orbit.size:
        ax.plot(predicted_orbit[:, 0], predicted_orbit[:, 1], "--", color="C3", lw=1.0,
                label="predicted attractor")
    for label, polygon in cycles:
        closed = np.vstack([polygon, polygon[:1]])
        ax.plot(closed[:, 0], closed[:, 1], ":", color="C2", lw=1.5, label=f"unstable cycle ({label})")
    if seg.prediction is not None:
        for eq in seg.prediction.equilibria:
            ax.plot(eq["z"], 0.0, _MARKERS.get(eq["kind"], "s"), color="k", ms=7,
                    mfc="none" if eq["kind"].endswith("source") else "k", label=f"{eq['label']}: {eq['kind']}")
    ax.axhline(seg.segment.params.V, color="C1", lw=0.8, ls="-.", label=f"belt speed V = {seg.segment.params.V:g}")
    ax.set_xlabel("z = x/h [-]")
    ax.set_ylabel("z_dot = dz/dtau [-]")
    ax.set_title(f"segment {seg.segment.index}: V = {seg.segment.params.V:g}, n = {seg.segment.params.n:g}")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return fig


# Read-only: the same style draws a line and its legend handle.
_COMMAND_STYLE = MappingProxyType({"color": "C3", "lw": 0.8, "ls": "--"})
_STICK_STYLE = MappingProxyType({"color": "C1", "alpha": 0.25, "lw": 0})
_BELT_STYLE = MappingProxyType({"color": "C1", "lw": 0.8, "ls": "-."})
# Transparent (never stuck) to the stick colour at twice its shading alpha (always stuck).
_STICK_CMAP = LinearSegmentedColormap.from_list("stick_share", [to_rgba("C1", 0.0), to_rgba("C1", 0.5)])


def _mark_commands(ax: object, analysis: BagAnalysis) -> None:
    for seg in analysis.segments[1:]:
        ax.axvline(seg.segment.t_start_ns * 1e-9, **_COMMAND_STYLE)


def _command_proxy() -> Line2D:
    """Return a legend handle for the segment-start lines (a command or a reset)."""
    return Line2D([], [], **_COMMAND_STYLE, label="segment start (command / reset)")


def stick_coverage(spans: list[tuple[float, float]], t0: float, t1: float, *,
                   bins: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the share of each of ``bins`` equal time bins of [t0, t1] spent stuck.

    ``spans`` are disjoint ``(start_s, width_s)`` in time order (``stick_spans_s``). Returns the
    bin edges, shape (bins + 1,), and the fractions in [0, 1], shape (bins,): the exact stick
    time in each bin (the cumulative stick time is piecewise linear between the span ends).
    """
    starts = np.array([a for a, _ in spans], dtype=float)
    widths = np.array([w for _, w in spans], dtype=float)
    knots = np.column_stack([starts, starts + widths]).ravel()
    before = np.concatenate([[0.0], np.cumsum(widths)[:-1]])
    stuck = np.column_stack([before, before + widths]).ravel()
    edges = np.linspace(t0, t1, bins + 1)
    cumulative = np.interp(edges, knots, stuck, left=0.0, right=float(widths.sum()))
    return edges, np.clip(np.diff(cumulative) / np.diff(edges), 0.0, 1.0)


def time_series(analysis: BagAnalysis, *, max_points: int = 20000, min_width_share: float = 1 / 250) -> Figure:
    """
    Draw z and z_dot against time, stick intervals shaded and segment starts (commands, resets) marked.

    Stick intervals are shaded one by one when they are wide; when the typical (median) one
    is narrower than ``min_width_share`` of the time axis (a few pixels), single shades would
    alias into false bands, so the shading shows the share of time stuck per time bin instead
    (``stick_coverage``).
    """
    fig = Figure(figsize=(10.0, 6.0), layout="constrained")
    ax_z, ax_v = fig.subplots(2, 1, sharex=True)
    st = analysis.states
    t = _seconds(st.stamp_ns)
    ax_z.plot(*envelope(t, st.z, max_points), lw=0.6, color="C0", label="z = x/h")
    ax_v.plot(*envelope(t, st.z_dot, max_points), lw=0.6, color="C0", label="z_dot = dz/dtau")
    spans = [span for seg in analysis.segments for span in stick_spans_s(st, seg)]
    t0, t1 = float(t[0]), float(t[-1])
    narrow = bool(spans) and float(np.median([w for _, w in spans])) < min_width_share * (t1 - t0)
    coverage = stick_coverage(spans, t0, t1) if narrow else None
    for ax in (ax_z, ax_v):
        if spans:
            lo, hi = ax.get_ylim()
            if coverage is None:
                ax.broken_barh(spans, (lo, hi - lo), **_STICK_STYLE)
            else:
                edges, fraction = coverage
                ax.imshow(fraction[None, :], extent=(edges[0], edges[-1], lo, hi), aspect="auto",
                          cmap=_STICK_CMAP, vmin=0.0, vmax=1.0, interpolation="nearest", zorder=0.5)
            ax.set_ylim(lo, hi)
        _mark_commands(ax, analysis)
        ax.grid(alpha=0.3)
    for seg in analysis.segments:
        ax_v.hlines(seg.segment.params.V, seg.segment.t_start_ns * 1e-9, seg.segment.t_end_ns * 1e-9,
                    **_BELT_STYLE)
    stick_label = "stick (slider on the belt)" if coverage is None else "stick (shade: share of time stuck)"
    extra = [Patch(**_STICK_STYLE, label=stick_label)] if spans else []
    if len(analysis.segments) > 1:
        extra.append(_command_proxy())
    for ax, more in ((ax_z, []), (ax_v, [Line2D([], [], **_BELT_STYLE, label="belt speed V")])):
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(handles=[*handles, *more, *extra], fontsize=7, loc="upper left", framealpha=0.9)
    ax_z.set_ylabel("position z = x/h [-]")
    ax_v.set_ylabel("velocity z_dot [-]")
    ax_v.set_xlabel("simulated time t [s]")
    ax_z.set_title("position and velocity of the slider")
    return fig


def forces(analysis: BagAnalysis, *, max_points: int = 20000) -> Figure:
    """Draw the contact force R (dimensionless, force / (k h)) and the friction coefficient in effect against time."""
    fig = Figure(figsize=(10.0, 5.0), layout="constrained")
    ax_r, ax_mu = fig.subplots(2, 1, sharex=True)
    st = analysis.states
    t = _seconds(st.stamp_ns)
    ax_r.plot(*envelope(t, st.contact_force, max_points), lw=0.6, color="C2", label="contact force R")
    ax_r.axhline(0.0, color="k", lw=0.8, label="R = 0 (detachment below)")
    ax_mu.plot(*envelope(t, st.friction_coefficient, max_points), lw=0.6, color="C4",
               label="friction coefficient in effect")
    for ax in (ax_r, ax_mu):
        _mark_commands(ax, analysis)
        ax.grid(alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        extra = [_command_proxy()] if len(analysis.segments) > 1 else []
        ax.legend(handles=[*handles, *extra], fontsize=7, loc="lower left", framealpha=0.9)
    ax_r.set_ylabel("R = force / (k h) [-]")
    ax_mu.set_ylabel("friction coefficient mu [-]")
    ax_mu.set_xlabel("simulated time t [s]")
    ax_r.set_title("normal contact force and friction coefficient")
    return fig
