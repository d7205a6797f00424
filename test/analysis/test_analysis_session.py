"""Whole-bag analysis on bags the simulation runtime writes headless (the node's very records)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from bistable_sim.analysis import AnalysisError, plots
from bistable_sim.analysis.plots import envelope, stick_spans_s
from bistable_sim.analysis.progress import ProgressBar
from bistable_sim.analysis.report import predicted_curves, summary_text, write_report
from bistable_sim.analysis.session import analyze_bag, params_from_metadata
from bistable_sim.analysis.steady import EQUILIBRIUM, STICK_SLIP, ConvergenceOptions
from bistable_sim.core.equilibria import find_equilibria
from bistable_sim.core.orbits import find_attractor, find_slip_cycle
from bistable_sim.core.params import Params
from bistable_sim.sim.headless import run_to_bag
from bistable_sim.sim.runtime import Action, Simulation

S = 1_000_000_000

PAPER_ACTIONS = [Action(60 * S, "belt_speed", 0.33), Action(120 * S, "belt_speed", 0.5)]


@pytest.fixture(scope="module")
def paper_bag(tmp_path_factory):
    sim = Simulation({"belt_speed": 0.1, "z0": 0.1, "sample_rate": 200.0}, actions=PAPER_ACTIONS, end_ns=180 * S)
    folder = tmp_path_factory.mktemp("bags") / "paper"
    run_to_bag(sim, folder)
    return folder


@pytest.fixture(scope="module")
def paper_analysis(paper_bag):
    return analyze_bag(paper_bag)


def test_paper_speeds_are_stick_slip_with_the_model_period(paper_analysis):
    segs = paper_analysis.segments
    assert [s.segment.params.V for s in segs] == [0.1, 0.33, 0.5]
    for seg in segs:
        assert seg.steady.attractor == STICK_SLIP, seg.steady.reason
        s = seg.segment
        model = find_attractor(s.params, z0=s.z0, z_dot0=s.z_dot0)
        assert model.attractor == "stick_slip_orbit"
        assert seg.steady.period == pytest.approx(model.period, rel=1e-9)
        assert seg.steady.stick_to_slip_z == pytest.approx(model.stick_to_slip_z, rel=1e-9)
        assert seg.steady.stick_fraction == pytest.approx(model.stick_fraction, rel=1e-8)
        assert seg.steady.z_max == pytest.approx(model.z_max, rel=1e-6)
        assert seg.steady.min_contact_force == pytest.approx(model.min_contact_force, rel=1e-6)
        assert seg.attractor_agrees is True
        assert seg.comparison["period"]["relative_difference"] < 1e-9
        assert seg.steady.overshoots == 0 and seg.steady.detachments == 0


def test_stick_shading_spans_are_the_stick_phases_in_seconds(paper_analysis):
    seg = paper_analysis.segments[0]
    spans = np.array(stick_spans_s(paper_analysis.states, seg))
    steady = spans[spans[:, 0] >= seg.steady.t_steady_ns * 1e-9][:-1]
    stick_s = seg.steady.stick_fraction * seg.steady.period / seg.segment.params.omega
    np.testing.assert_allclose(steady[:, 1], stick_s, rtol=1e-9)
    np.testing.assert_allclose(np.diff(steady[:, 0]), seg.steady.period / seg.segment.params.omega, rtol=1e-9)


def test_json_object_has_the_documented_keys(paper_analysis):
    data = json.loads(json.dumps(paper_analysis.as_dict(), allow_nan=False))
    keys = {"t_start_ns", "t_end_ns", "belt_speed", "normal_load", "attractor", "period", "z_min", "z_max",
            "stick_fraction", "stick_onset_z", "stick_to_slip_z", "min_contact_force", "predicted"}
    # The documented keys, exactly spelt, plus the extras analyze_bag adds (and nothing unlisted).
    extras = {"index", "cause", "period_s", "z_dot_min", "z_dot_max", "reason", "steady", "initial_state",
              "n_samples", "params", "predicted_attractor", "attractor_agrees", "comparison", "gaps"}
    assert len(data["segments"]) == 3
    for seg in data["segments"]:
        assert set(seg) == keys | extras
        assert seg["predicted"]["attractor"] == "stick_slip_orbit"
        assert {"equilibria", "unstable_cycles"} <= set(seg["predicted"])
    assert [s["t_start_ns"] for s in data["segments"]] == [0, 60_000_000_000, 120_000_000_000]
    # V = 0.33 has one sink (right), V = 0.5 two: each has its unstable cycle.
    assert [len(s["predicted"]["unstable_cycles"]) for s in data["segments"]] == [0, 1, 2]


def test_equilibrium_inside_the_unstable_cycle_and_reset(tmp_path):
    params = Params(V=0.5, zeta=0.05)
    z_eq = find_equilibria(params)[-1].z
    cycle = find_slip_cycle(params, "right")
    z0 = z_eq + 0.5 * (cycle.z_max - z_eq)
    sim = Simulation({"belt_speed": 0.5, "zeta": 0.05, "z0": z0},
                     actions=[Action(40 * S, "belt_speed", 0.1), Action(60 * S, "reset")], end_ns=100 * S)
    bag = tmp_path / "eq"
    run_to_bag(sim, bag)
    analysis = analyze_bag(bag, options=ConvergenceOptions(amplitude_tol=1e-3))
    segs = analysis.segments
    assert [s.segment.cause for s in segs] == ["start", "belt_speed", "reset"]
    assert [s.steady.attractor for s in segs] == [EQUILIBRIUM, STICK_SLIP, EQUILIBRIUM]
    assert all(s.attractor_agrees for s in segs)
    eq = find_equilibria(params)[-1]
    re, im = eq.eigenvalues[0].real, abs(eq.eigenvalues[0].imag)
    for seg in (segs[0], segs[2]):
        assert seg.steady.z_equilibrium == pytest.approx(eq.z, abs=1e-5)
        assert seg.steady.damped_period == pytest.approx(2 * np.pi / im, rel=1e-5)
        assert seg.steady.decay_ratio == pytest.approx(np.exp(2 * np.pi * re / im), rel=1e-4)
    assert segs[2].segment.params.V == 0.5
    (ax,) = plots.phase_portrait(analysis, segs[0]).axes
    assert f"measured rest point z = {segs[0].steady.z_equilibrium:.4f}" in _legend_labels(ax)
    # The last half-cycle amplitude is ~3e-5: a threshold of 1e-6 is not reached in 40 s.
    strict = analyze_bag(bag, with_model=False, options=ConvergenceOptions(amplitude_tol=1e-6))
    assert strict.segments[0].steady.attractor == "not_converged"
    assert "decaying oscillation" in strict.segments[0].steady.reason
    assert strict.segments[0].prediction is None


def test_report_and_summary(paper_analysis, tmp_path):
    path = write_report(paper_analysis, tmp_path / "report")
    text = path.read_text()
    for name in ("phase_segment_0.png", "phase_segment_2.png", "time_series.png", "forces.png"):
        assert (tmp_path / "report" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({name})" in text
    assert text.count("| stick_slip_orbit | stick_slip_orbit |") == 3
    assert "Poincare section" in text and "period_rtol" in text
    # Equilibria tables: the saddle's two real eigenvalues, a spiral's complex pair.
    saddle = next(line for line in text.splitlines() if line.startswith("| saddle |"))
    lam1, lam2 = (float(v) for v in saddle.split("|")[4].split(","))
    assert lam1 > 0 > lam2
    assert any(line.startswith("| right |") and "±" in line for line in text.splitlines())
    summary = summary_text(paper_analysis)
    rows = [line for line in summary.splitlines() if "stick_slip_orbit" in line]
    assert len(rows) == 3 and "0.33" in rows[1]


def _legend_labels(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def test_report_figures_have_labelled_axes_and_legends(paper_analysis):
    seg = paper_analysis.segments[2]
    orbit, cycles = predicted_curves(seg)
    portrait = plots.phase_portrait(paper_analysis, seg, predicted_orbit=orbit, cycles=cycles)
    (ax,) = portrait.axes
    assert ax.get_xlabel() and ax.get_ylabel()
    labels = _legend_labels(ax)
    assert {"measured: stick_slip_orbit", "predicted attractor", "unstable cycle (left)", "unstable cycle (right)",
            "belt speed V = 0.5"} <= set(labels)
    assert sum(label.startswith(("left:", "saddle:", "right:")) for label in labels) == 3
    series = plots.time_series(paper_analysis).axes
    forces = plots.forces(paper_analysis).axes
    for ax in (*series, *forces):
        assert ax.get_ylabel() and "segment start (command / reset)" in _legend_labels(ax)
    assert series[-1].get_xlabel() and forces[-1].get_xlabel()
    assert "belt speed V" in _legend_labels(series[1])
    assert any(label.startswith("stick (") for label in _legend_labels(series[1]))
    assert "R = 0 (detachment below)" in _legend_labels(forces[0])


def test_stick_coverage_is_the_exact_share_of_each_bin():
    spans = [(0.5, 1.0), (2.0, 0.25), (3.75, 0.5)]
    edges, share = plots.stick_coverage(spans, 0.0, 5.0, bins=5)
    np.testing.assert_allclose(edges, [0, 1, 2, 3, 4, 5])
    np.testing.assert_allclose(share, [0.5, 0.5, 0.25, 0.25, 0.25], rtol=1e-12)


def test_dense_stick_phases_are_shaded_by_their_share_of_time(paper_analysis):
    # About 60 stick phases of ~0.5 s in 180 s: single shades would alias.
    dense = plots.time_series(paper_analysis).axes
    assert "stick (shade: share of time stuck)" in _legend_labels(dense[0])
    (image,) = dense[0].get_images()
    assert 0.0 < float(image.get_array().max()) <= 1.0
    wide = plots.time_series(paper_analysis, min_width_share=0.0).axes
    assert "stick (slider on the belt)" in _legend_labels(wide[0]) and not wide[0].get_images()


def test_params_from_metadata_requires_every_field():
    good = {"bistable_sim.params": json.dumps({**Params().as_dict(), "sample_rate": 200.0})}
    params, node = params_from_metadata(good)
    assert params == Params() and node == {"sample_rate": 200.0}
    with pytest.raises(AnalysisError, match=r"custom_data key 'bistable_sim\.params' is missing"):
        params_from_metadata({})
    with pytest.raises(AnalysisError, match="lacks the parameters zeta"):
        params_from_metadata({"bistable_sim.params": json.dumps({"V": 0.1})})
    with pytest.raises(AnalysisError, match="not valid JSON"):
        params_from_metadata({"bistable_sim.params": "{"})
    node_style = {**Params().as_dict(), "belt_speed": 0.33, "normal_load": 2.0, "z0": 3.2}
    del node_style["V"], node_style["n"]
    params, node = params_from_metadata({"bistable_sim.params": json.dumps(node_style)})
    assert (params.V, params.n) == (0.33, 2.0) and node == {"z0": 3.2}
    with pytest.raises(AnalysisError, match=r"gives V twice: V=0\.1, belt_speed=0\.33"):
        params_from_metadata({"bistable_sim.params": json.dumps({**node_style, "V": 0.1})})
    with pytest.raises(AnalysisError, match="alpha must be"):
        params_from_metadata({"bistable_sim.params": json.dumps({**Params().as_dict(), "alpha": 0.5})})


def test_envelope_keeps_every_extreme():
    x = np.linspace(0.0, 100.0, 200_001)
    y = np.sin(x) + 1e-3 * x
    y[12345] = 7.0
    xs, ys = envelope(x, y, 1000)
    assert xs.size <= 1000 and np.all(np.diff(xs) >= 0)
    assert ys.max() == 7.0 and ys.min() == y.min()


def test_progress_bar_draws_only_on_change():
    stream = io.StringIO()
    bar = ProgressBar(stream, width=10)
    bar.stage("reading")
    for done in (0, 1, 1, 50, 100):
        bar(done, 100)
    bar.close()
    assert stream.getvalue().count("\r") == 4
    assert stream.getvalue().endswith("[##########] 100%\n")
    quiet = io.StringIO()
    ProgressBar(quiet, enabled=False)(5, 10)
    assert quiet.getvalue() == ""
