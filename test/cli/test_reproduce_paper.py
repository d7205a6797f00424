"""
Tests of ``reproduce_paper``.

Every figure is written and readable, and summary.json's numbers are the ones the
``bistable_model`` subcommands print for the same parameters.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg
import numpy as np
import pytest

from bistable_sim.analysis import paper, paper_summary
from bistable_sim.cli import model
from bistable_sim.cli.reproduce_paper import main
from bistable_sim.core import basins
from bistable_sim.core.params import Params

EXPECTED_FIGURES = {
    "fig2_equilibria.png", "fig3_eigenvalues.png", "fig9_net_force.png", "fig10_cycle_amplitude.png",
    "basins_V0.5.png", *(f"{c.key}_portrait.png" for c in paper.CASES),
}
# Reproduced by bistable_atlas (the README gallery gives the commands), not by reproduce_paper.
ATLAS_FIGURES = {"atlas_regimes.png"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_out")
    code = main(["--out", str(out), "--quick"])
    assert code == 0
    return out, json.loads((out / "summary.json").read_text())


def model_json(capsys, argv):
    capsys.readouterr()
    code = model.main([*argv, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def case_args(case):
    return ["--V", str(case.V), "--n", str(case.n)]


def test_every_figure_is_a_readable_png_of_modest_size(run):
    out, summary = run
    assert set(summary["figures"]) == EXPECTED_FIGURES
    for name in EXPECTED_FIGURES:
        path = out / name
        image = mpimg.imread(path)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 300
        assert image.std() > 0.05  # not blank
        assert path.stat().st_size <= 150_000


def test_docs_figures_are_the_full_set_and_small():
    docs = Path(__file__).resolve().parents[2] / "docs" / "figures"
    assert {p.name for p in docs.glob("*.png")} == EXPECTED_FIGURES | ATLAS_FIGURES
    for path in docs.glob("*.png"):
        assert path.stat().st_size <= 150_000, path.name
        image = mpimg.imread(path)
        assert image.shape[0] > 300 and image.shape[1] > 500 and image.std() > 0.05, path.name


def test_summary_md_lists_the_discrepancies(run):
    out, summary = run
    text = (out / "summary.md").read_text()
    assert "## Discrepancies between the paper's text and the model" in text
    for topic in summary["discrepancies"]:
        assert f"**{topic}**" in text
    gallery = (out / "gallery.md").read_text()
    for name in EXPECTED_FIGURES:
        assert f"(docs/figures/{name})" in gallery
    assert {row["topic"] for row in summary["comparisons"]} <= set(paper.PAPER_STATEMENTS)


def test_equilibria_match_bistable_model(run, capsys):
    _, summary = run
    for case in paper.CASES:
        ours = summary["local"]["equilibria"][case.key]
        theirs = model_json(capsys, ["equilibria", *case_args(case)])["equilibria"]
        assert [(r["name"], r["kind"]) for r in ours] == [(r["name"], r["kind"]) for r in theirs]
        for a, b in zip(ours, theirs, strict=True):
            assert a["z"] == b["z"] and a["eigenvalues"] == b["eigenvalues"]


def test_hopf_speeds_match_bistable_model(run, capsys):
    _, summary = run
    for zeta in paper.FIG3_ZETAS:
        points = model_json(capsys, ["hopf", "--zeta", str(zeta)])["hopf"]
        expected = {p["equilibrium"]: p["V"] for p in points if p["direction"] == "stabilizing"}
        ours = {k: v for k, v in summary["local"]["hopf"][f"{zeta:g}"].items() if v is not None}
        assert ours == expected
    assert summary["local"]["hopf"]["0.01"]["right"] < 0.33 < summary["local"]["hopf"]["0.01"]["left"] < 0.5


def test_folds_match_bistable_model(run, capsys):
    _, summary = run
    for param in ("n", "alpha"):
        theirs = model_json(capsys, ["fold", "--param", param, "--V", str(paper.FOLD_V)])["folds"]
        assert summary["local"][f"fold_{param}"] == theirs


def test_net_force_zeros_and_overshoot_margin_match_bistable_model(run, capsys):
    _, summary = run
    for alpha in paper.FIG9_ALPHAS:
        theirs = model_json(capsys, ["fnet", "--V", str(paper.FIG9_V), "--alpha", str(alpha)])
        ours = summary["local"]["fnet"][f"{alpha:g}"]
        assert ours["stick_to_slip"] == theirs["stick_to_slip"]
        assert ours["overshoot"] == theirs["overshoot"]
    for case in paper.CASES:
        theirs = model_json(capsys, ["fnet", *case_args(case)])["overshoot_max"]
        ours = summary["local"]["overshoot"][case.key]
        assert ours["value"] == theirs["value"] and ours["z"] == theirs["z"]


def test_orbits_match_bistable_model(run, capsys):
    _, summary = run
    for case in paper.CASES:
        theirs = model_json(capsys, ["orbit", *case_args(case)])
        ours = summary["orbits"][case.key]
        for key, value in theirs.items():
            if isinstance(value, float):
                assert ours[key] == pytest.approx(value, rel=1e-9, abs=1e-12), (case.key, key)
            else:
                assert ours[key] == value, (case.key, key)
        assert ours["amplitude"] == pytest.approx(0.5 * (theirs["z_max"] - theirs["z_min"]), rel=1e-12)


def test_unstable_cycles_match_bistable_model(run, capsys):
    _, summary = run
    for case in paper.CASES:
        for name, ours in summary["cycles"][case.key].items():
            theirs = model_json(capsys, ["cycle", *case_args(case), "--around", name])["cycle"]
            if theirs is None:
                assert ours is None, (case.key, name)
                continue
            for key in ("z_min", "z_max", "period", "floquet_multiplier"):
                assert ours[key] == pytest.approx(theirs[key], rel=1e-9), (case.key, name, key)
    # the regimes: no cycle around a source, one around each sink
    assert summary["cycles"]["fig5"] == {"left": None, "right": None}
    assert summary["cycles"]["fig6"]["left"] is None and summary["cycles"]["fig6"]["right"] is not None
    assert all(summary["cycles"]["fig7"][k] is not None for k in ("left", "right"))


def test_comparisons_are_recomputed_from_the_numbers(run):
    _, summary = run
    rows = paper_summary.compare(summary)
    assert rows == summary["comparisons"]
    hopf = next(r for r in rows if r["topic"] == "hopf")
    right = summary["local"]["hopf"]["0.01"]["right"]
    assert not hopf["agrees"] and f"{right:.4f}" in hopf["ours"]
    fold = next(r for r in rows if r["topic"] == "fold_n")
    assert fold["agrees"] == (abs(summary["local"]["fold_n"][0]["value"] - 2.7) < 0.1)
    assert math.isfinite(summary["wall_time_s"])
    # Notes follow the numbers: the caption's "stable" against the multipliers, the sinks' basins.
    caption = next(r for r in rows if r["topic"] == "fig10_caption")
    multipliers = [c["floquet_multiplier"] for per in summary["cycles"].values() for c in per.values() if c]
    assert caption["agrees"] == all(m < 1.0 for m in multipliers)
    assert ("unstable" in caption["note"]) == all(m > 1.0 for m in multipliers)
    dominant = next(r for r in rows if r["topic"] == "dominant")
    for name, share in summary["basins"]["shares"].items():
        if name.startswith("sink") and share > 0.0:
            assert f"{name} {100 * share:.1f}% of the grid" in dominant["note"]


def test_bad_arguments_give_one_line_errors(tmp_path, capsys):
    assert main(["--jobs", "0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("error: --jobs")
    assert main(["--no-such-option"]) == 2
    capsys.readouterr()
    taken = tmp_path / "a_file"
    taken.write_text("")
    for out in (taken, taken / "sub"):
        assert main(["--quick", "--out", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"error: cannot write into the output folder '{out}'") and err.count("\n") == 1


def test_fig10_branch_matches_bistable_model(run, capsys):
    _, summary = run
    for around in ("left", "right"):
        ours = summary["cycle_branches"][around]
        theirs = model_json(capsys, ["cycle-branch", "--around", around, "--num", str(len(ours["V"]))])
        assert ours["hopf"] == theirs["V_hopf"] and ours["V_end"] == theirs["V_end"]
        assert ours["V"] == [p["V"] for p in theirs["points"]]
        assert ours["amplitude"] == pytest.approx([0.5 * (p["z_max"] - p["z_min"]) for p in theirs["points"]], rel=1e-9)
        assert ours["hopf"] == summary["local"]["hopf"]["0.01"][around]


def test_basin_shares_are_core_basin_map(run):
    _, summary = run
    b = summary["basins"]
    z = np.linspace(*b["z_range"], b["grid"][0])
    z_dot = np.linspace(*b["z_dot_range"], b["grid"][1])
    raw = basins.basin_map(Params(V=b["V"]), z, z_dot, processes=1)
    names = {basins.BASIN_LABELS["stick_slip_orbit"]: "stick-slip orbit (right)",
             basins.BASIN_LABELS["right"]: "sink (right)", basins.BASIN_LABELS["left"]: "sink (left)",
             basins.BASIN_LABELS["undetermined"]: "undetermined"}
    expected = {names[k]: float(np.mean(raw == k)) for k in names if np.any(raw == k)}
    assert b["shares"] == pytest.approx(expected, abs=1e-12)
    assert b["shares"]["stick-slip orbit (right)"] > 0.5  # the paper's dominant attractor
