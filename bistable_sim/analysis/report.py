"""
Markdown report of an analysed recording, with PNG figures, written into a folder.

``write_report`` computes the curves to draw (predicted orbits and cycles, via ``compare``),
has ``plots`` draw them and writes ``report.md`` next to the images: a summary table, then per
segment the convergence verdict, measured versus predicted figures with relative differences,
the equilibria and unstable cycles, and the phase portrait; then the time series.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from bistable_sim.analysis import plots
from bistable_sim.analysis.compare import cycle_curve, orbit_curve
from bistable_sim.analysis.session import BagAnalysis, SegmentAnalysis
from bistable_sim.analysis.steady import STICK_SLIP
from bistable_sim.bag.paths import make_output_dir, save_figure_atomic, write_text_atomic

CONVERGENCE_TEXT = """\
Transient and convergence tests (dimensionless thresholds in the table below):
- stick-slip orbit: the times between exact stick-onset events repeat; the relative spread
  (max - min)/mean of the last `n_cycles` periods is below `period_rtol` (periods of up to
  `max_multiplicity` stick phases are tried). The steady part starts at the first onset from
  which every period is within `period_rtol` of the last; the period is its mean.
- slip motion after the last stick phase: extrema of z on the Poincare section z_dot = 0
  (cubic Hermite interpolation between samples). Equilibrium when the last half-cycle
  amplitude is below `amplitude_tol`; slip-only limit cycle when the last `n_cycles` section
  periods and maxima of z have relative spreads below `section_rtol`; otherwise not converged.
- cycle-to-cycle spread (max - min of the last periods) is the convergence measure reported.
"""


def _fmt(value: object, digits: int = 10) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.{digits}g}"
    return str(value)


def _eigenvalues(pairs: list[list[float]]) -> str:
    """Format two eigenvalues ``[[re, im], [re, im]]``: a complex pair as ``re ± im i``."""
    (re1, im1), (re2, im2) = pairs
    if im1 != 0.0 and re1 == re2 and im1 == -im2:
        return f"{re1:.6g} ± {abs(im1):.6g}i"
    return ", ".join(f"{re:.6g}" if im == 0.0 else f"{re:.6g}{im:+.6g}i" for re, im in pairs)


def _table(header: list[str], rows: list[list[object]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) if not isinstance(v, str) else v for v in row) + " |" for row in rows]
    return lines


def predicted_curves(seg: SegmentAnalysis) -> tuple[np.ndarray | None, list[tuple[str, np.ndarray]]]:
    """Return the predicted stick-slip orbit (k, 2) or None, and the unstable cycles as (label, polygon)."""
    if seg.prediction is None:
        return None, []
    params = seg.segment.params
    attractor = seg.prediction.attractor
    orbit = None
    if seg.predicted_attractor == STICK_SLIP and attractor.stick_onset_z is not None:
        orbit = orbit_curve(params, attractor.stick_onset_z, params.V, attractor.period)
    cycles = [(c.around, cycle_curve(params, c)) for c in seg.prediction.unstable_cycles]
    return orbit, cycles


def _segment_section(seg: SegmentAnalysis, image: str) -> list[str]:
    s, st = seg.segment, seg.steady
    lines = [
        f"## Segment {s.index}: {s.cause}, t = {s.t_start_ns * 1e-9:.6f} .. {s.t_end_ns * 1e-9:.6f} s",
        "",
        f"V = {s.params.V:g}, n = {s.params.n:g}, initial state z = {s.z0:.10g}, z_dot = {s.z_dot0:.10g} "
        f"(tau = {s.tau0:.10g}); {s.n_samples} samples.",
        "",
        f"Measured: **{st.attractor}** — {st.reason}.",
    ]
    if st.tau_steady is not None:
        steady = f"Steady part from t = {st.t_steady_ns * 1e-9:.6f} s (tau = {st.tau_steady:.10g})"
        if st.period is not None:
            steady += (f", {st.n_cycles} cycles; period from {st.period_method}, cycle-to-cycle spread "
                       f"{_fmt(st.period_spread, 3)} (relative {_fmt(st.relative_spread, 3)})")
        lines.append(steady + ".")
    lines.append(f"Overshoot starts: {st.overshoots} ({st.overshoots_steady} in the steady part); "
                 f"detachments: {st.detachments} ({st.detachments_steady} in the steady part).")
    if seg.prediction is not None:
        predicted = seg.prediction.attractor.attractor
        agree = {True: "agrees", False: "DISAGREES", None: "cannot be compared"}[seg.attractor_agrees]
        lines += ["", f"Predicted (`core.orbits.find_attractor` from the segment's initial state): "
                  f"**{predicted}** — measurement {agree}."]
        if seg.prediction.message:
            lines.append(f"Model notes: {seg.prediction.message}.")
        rows = [[name, c["measured"], c["predicted"], _fmt(c["relative_difference"], 3)]
                for name, c in seg.comparison.items()]
        lines += ["", *_table(["quantity", "measured", "predicted", "relative difference"], rows)]
        eq_rows = [[e["label"], e["z"], e["kind"], _eigenvalues(e["eigenvalues"]), e["contact_force"]]
                   for e in seg.prediction.equilibria]
        lines += ["", "Equilibria:", "", *_table(["name", "z", "kind", "eigenvalues", "R"], eq_rows)]
        if seg.prediction.unstable_cycles:
            cyc_rows = [[c.around, c.cycle.z_min, c.cycle.z_max, c.cycle.period, c.cycle.floquet_multiplier]
                        for c in seg.prediction.unstable_cycles]
            lines += ["", "Unstable slip cycles bounding the basins of the sinks:", "",
                      *_table(["around", "z_min", "z_max", "period", "Floquet multiplier"], cyc_rows)]
    lines += ["", f"![phase portrait of segment {s.index}]({image})", ""]
    return lines


def write_report(analysis: BagAnalysis, folder: str | os.PathLike[str], *, dpi: int = 110) -> Path:
    """
    Write ``report.md`` and its PNG figures into ``folder`` (created if needed); return the report's path.

    Each file is written under a temporary name and renamed when complete, ``report.md``
    last: a failed run leaves no partial file. ``bag.BagError`` when the folder or a file
    cannot be written.
    """
    out = make_output_dir(folder)
    lines = [f"# Analysis of `{analysis.path}`", "",
             "Run parameters: " + ", ".join(f"{k} = {v:g}" for k, v in analysis.params.as_dict().items()) + ".",
             f"{len(analysis.states)} state samples, {len(analysis.events)} events, "
             f"{len(analysis.segments)} segments.", "", CONVERGENCE_TEXT,
             *_table(["threshold", "value"], [[k, v] for k, v in vars(analysis.options).items()]), "",
             "## Summary", ""]
    rows = []
    for seg in analysis.segments:
        s, st = seg.segment, seg.steady
        period = seg.comparison.get("period", {})
        rows.append([s.index, f"{s.t_start_ns * 1e-9:.3f}-{s.t_end_ns * 1e-9:.3f}", s.params.V, s.params.n,
                     st.attractor, seg.prediction.attractor.attractor if seg.prediction else "-",
                     st.period, period.get("predicted"), _fmt(period.get("relative_difference"), 3),
                     st.stick_fraction])
    lines += _table(["segment", "t [s]", "V", "n", "measured", "predicted", "period", "predicted period",
                     "rel. diff.", "stick fraction"], rows)
    lines += ["", "Periods are dimensionless (tau = omega*t).", ""]
    for seg in analysis.segments:
        image = f"phase_segment_{seg.segment.index}.png"
        orbit, cycles = predicted_curves(seg)
        fig = plots.phase_portrait(analysis, seg, predicted_orbit=orbit, cycles=cycles)
        save_figure_atomic(fig, out / image, dpi=dpi)
        lines += _segment_section(seg, image)
    save_figure_atomic(plots.time_series(analysis), out / "time_series.png", dpi=dpi)
    save_figure_atomic(plots.forces(analysis), out / "forces.png", dpi=dpi)
    lines += ["## Time series", "", "![z and z_dot over time](time_series.png)", "",
              "![contact force and friction coefficient over time](forces.png)", ""]
    path = out / "report.md"
    write_text_atomic(path, "\n".join(lines))
    return path


def summary_text(analysis: BagAnalysis) -> str:
    """Return the plain-text summary table that ``analyze_bag`` prints (one row per segment)."""
    header = (f"{'seg':>3} {'t_start [s]':>12} {'t_end [s]':>12} {'V':>7} {'n':>7} {'attractor':<16} "
              f"{'period':>14} {'predicted':>14} {'rel.diff':>9} {'stick':>7} {'z_min':>9} {'z_max':>9} "
              f"{'R_min':>8}  model")
    lines = [f"bag: {analysis.path}", f"{len(analysis.states)} states, {len(analysis.events)} events, "
             f"{len(analysis.segments)} segments", header]
    notes = []
    for seg in analysis.segments:
        s, st = seg.segment, seg.steady
        period = seg.comparison.get("period", {})
        model = "-" if seg.prediction is None else str(seg.prediction.attractor.attractor)
        if seg.attractor_agrees is False:
            model += " (DISAGREES)"
        lines.append(
            f"{s.index:>3} {s.t_start_ns * 1e-9:>12.4f} {s.t_end_ns * 1e-9:>12.4f} {s.params.V:>7.4g} "
            f"{s.params.n:>7.4g} {st.attractor:<16} {_fmt(st.period, 10):>14} "
            f"{_fmt(period.get('predicted'), 10):>14} {_fmt(period.get('relative_difference'), 2):>9} "
            f"{_fmt(st.stick_fraction, 4):>7} {_fmt(st.z_min, 5):>9} {_fmt(st.z_max, 5):>9} "
            f"{_fmt(st.min_contact_force, 4):>8}  {model}"
        )
        notes.append(f"segment {s.index}: {st.reason}")
        if seg.prediction is not None and seg.prediction.message:
            notes.append(f"segment {s.index} model: {seg.prediction.message}")
    return "\n".join([*lines, "", *notes, "periods are dimensionless (tau = omega*t)"])
