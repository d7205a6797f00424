"""
bistable_atlas run/plot: store contents, bad input, and cross-checks against bistable_model.

The cross-checks: along n = 1 the right spiral turns from source to sink between the grid speeds
around the Hopf speed of ``bistable_model hopf``; at V = 0.5 the number of equilibria drops from
3 to 1 between the loads around the n-fold of ``bistable_model fold``; at V = 0.1, 0.33, 0.5 the
attractor figures from the ``right`` start equal ``bistable_model orbit``'s.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg
import numpy as np
import pytest

from bistable_sim.atlas import block, store
from bistable_sim.atlas.equilibria import KIND_CODES
from bistable_sim.atlas.regimes import Regime
from bistable_sim.cli import model
from bistable_sim.cli.atlas import main
from bistable_sim.core import orbits
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params

from .conftest import read_store


def model_json(capsys, *argv):
    capsys.readouterr()
    assert model.main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_store_layout_and_attributes(serial_small):
    import xarray as xr

    ds = xr.open_zarr(serial_small, consolidated=False)
    assert ds.attractor.dims == ("V", "n", "start")
    assert list(ds.start.values) == list(block.STARTS)
    assert list(ds.equilibrium.values) == ["left", "saddle", "right"]
    assert ds.equilibrium_kind.dims == ("V", "n", "equilibrium")
    assert ds.regime.dims == ("V", "n")
    assert np.allclose(ds.V.values, [0.05, 0.15, 0.25]) and np.allclose(ds.n.values, [0.8, 1.6, 2.4, 3.2])
    assert ds.attractor.attrs["flag_meanings"].split()[:3] == ["not_converged", "equilibrium", "stick_slip_orbit"]
    assert ds.regime.attrs["flag_meanings"].split() == [r.value for r in Regime]
    attrs = ds.attrs
    assert attrs["format"] == store.FORMAT and attrs["engine"] == block.ENGINE
    assert json.loads(attrs["versions"])["zarr"] == "3.1.6"
    assert json.loads(attrs["params"])["zeta"] == 0.01 and "V" not in json.loads(attrs["params"])
    assert json.loads(attrs["grid_spec"])["chunk"] == [1, 2]
    raw = read_store(serial_small)
    assert (raw["chunk_writes"] == 1).all()
    assert np.isin(raw["regime"], [r.code for r in Regime]).all()
    assert np.isin(raw["attractor"], [a.code for a in Attractor]).all()
    assert set(raw["equilibrium_count"].ravel().tolist()) == {1, 3}
    orbit = raw["attractor"] == Attractor.STICK_SLIP_ORBIT.code
    assert orbit.any() and (raw["status"][orbit] == 0).all() and (raw["events"][orbit] >= 2).all()
    assert np.isnan(raw["attractor_equilibrium_z"][orbit]).all()


def test_points_agree_with_core(serial_small):
    raw = read_store(serial_small)
    V, n = raw["V"], raw["n"]
    for i, j in [(0, 0), (2, 1), (2, 3)]:
        p = Params(V=float(V[i]), n=float(n[j]))
        z0, z_dot0 = orbits.default_start(p)
        assert abs(raw["start_z"][i, j, 0] - z0) < 1e-12 and raw["start_z_dot"][i, j, 0] == z_dot0
        for s in range(3):
            ref = orbits.find_attractor(p, float(raw["start_z"][i, j, s]), float(raw["start_z_dot"][i, j, s]))
            assert Attractor(ref.attractor).code == raw["attractor"][i, j, s]
            if ref.period is not None:
                assert raw["period"][i, j, s] == ref.period
                assert raw["stick_fraction"][i, j, s] == ref.stick_fraction


def test_hopf_speed_along_n_1(tmp_path, capsys):
    hopf = model_json(capsys, "hopf", "--n", "1")["hopf"]
    V_h = next(h["V"] for h in hopf if h["equilibrium"] == "right" and h["direction"] == "stabilizing")
    out = tmp_path / "hopf.zarr"
    assert main(["run", "--grid", "V=0.30:0.33:31", "--fixed", "n=1", "--equilibria-only", "--serial",
                 "--out", str(out)]) == 0
    raw = read_store(out)
    kinds = raw["equilibrium_kind"][:, 2]
    source, sink = KIND_CODES["spiral_source"], KIND_CODES["spiral_sink"]
    assert set(kinds.tolist()) == {source, sink}
    change = int(np.flatnonzero(kinds == sink)[0])
    assert (kinds[:change] == source).all() and (kinds[change:] == sink).all()
    assert raw["V"][change - 1] < V_h < raw["V"][change]
    assert np.allclose(raw["hopf_V"][:, 2], V_h, rtol=0, atol=1e-12)
    assert (raw["regime"] == Regime.NOT_COMPUTED.code).all()


def test_fold_in_n_at_V_0_5(tmp_path, capsys):
    folds = model_json(capsys, "fold", "--V", "0.5")["folds"]
    n_fold = next(f["value"] for f in folds if f["param"] == "n")
    out = tmp_path / "fold.zarr"
    assert main(["run", "--grid", "n=2.72:2.80:9", "--fixed", "V=0.5", "--equilibria-only", "--serial",
                 "--out", str(out)]) == 0
    raw = read_store(out)
    count = raw["equilibrium_count"]
    assert set(count.tolist()) == {1, 3}
    drop = int(np.flatnonzero(count == 1)[0])
    assert (count[:drop] == 3).all() and (count[drop:] == 1).all()
    assert raw["n"][drop - 1] < n_fold < raw["n"][drop]


def test_orbit_figures_equal_bistable_model(tmp_path, capsys):
    out = tmp_path / "orbit.zarr"
    assert main(["run", "--grid", "V=0.1,0.33,0.5", "--fixed", "n=1", "--serial", "--out", str(out)]) == 0
    raw = read_store(out)
    right = block.STARTS.index("right")
    for i, V in enumerate((0.1, 0.33, 0.5)):
        ref = model_json(capsys, "orbit", "--V", str(V), "--n", "1")
        assert ref["attractor"] == "stick_slip_orbit"
        assert raw["attractor"][i, right] == Attractor.STICK_SLIP_ORBIT.code
        for key in block.ORBIT_FIGURES:
            assert raw[key][i, right] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), (V, key)
        assert raw["overshoot"][i, right] == int(ref["overshoot"])
    assert raw["regime"].tolist() == [Regime.STICK_SLIP_ONLY.code, Regime.STICK_SLIP_AND_RIGHT_SINK.code,
                                      Regime.STICK_SLIP_AND_TWO_SINKS.code]


def _tree(path: Path) -> dict[str, float]:
    return {str(p): p.stat().st_mtime_ns for p in sorted(path.rglob("*"))} if path.exists() else {}


@pytest.mark.parametrize(
    ("argv", "code", "fragment"),
    [
        (["--grid", "V=0.1:1"], 2, "malformed grid spec"),
        (["--grid", "speed=0.1:1:3"], 2, "unknown parameter 'speed'"),
        (["--grid", "V=0.1:80:3"], 2, "V must be finite and in [0, 50]"),
        (["--grid", "V=0.1:1:3", "--fixed", "alpha=0.2"], 2, "alpha must be finite and in (1, 100]"),
        (["--grid", "V=0.1:1:3", "--serial", "--workers", "2"], 2, "--serial excludes"),
        (["--grid", "V=0.1:1:3", "--chunk", "0"], 2, "must be in [1, 100000]"),
    ],
)
def test_bad_input_writes_nothing(tmp_path, capsys, argv, code, fragment):
    out = tmp_path / "atlas.zarr"
    assert main(["run", *argv, "--out", str(out)]) == code
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and fragment in err and "\n" not in err
    assert not out.exists()


def test_existing_or_foreign_out_is_not_touched(tmp_path, capsys, serial_small):
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    before = _tree(foreign)
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--out", str(foreign)]) == 1
    assert "is not an atlas store" in capsys.readouterr().err
    assert _tree(foreign) == before
    before = _tree(serial_small)
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--out", str(serial_small)]) == 1
    assert "exists; pass --resume" in capsys.readouterr().err
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--resume", "--out", str(serial_small)]) == 1
    assert "another grid" in capsys.readouterr().err
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--resume", "--out", str(tmp_path / "none.zarr")]) == 1
    assert "no atlas" in capsys.readouterr().err
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--out", str(tmp_path / "missing" / "a.zarr")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert _tree(serial_small) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_out(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--out", str(locked / "a.zarr")]) == 1
    assert "not writable" in capsys.readouterr().err


def test_unreachable_scheduler_writes_nothing(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "atlas.zarr"
    assert main(["run", "--grid", "V=0.1:1:3", "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cannot reach the scheduler") and "\n" not in err
    assert not out.exists()


def test_plot_writes_the_maps(tmp_path, serial_small, capsys):
    assert main(["plot", str(serial_small), "--out", str(tmp_path / "maps")]) == 0
    names = sorted(p.name for p in (tmp_path / "maps").glob("*.png"))
    assert names == ["period_map.png", "regime_map.png", "stick_fraction_map.png"]
    for name in names:
        image = mpimg.imread(tmp_path / "maps" / name)
        assert image.shape[0] > 300 and image.std() > 0.05


def test_plot_slices_a_3d_atlas(tmp_path, capsys):
    out = tmp_path / "cube.zarr"
    assert main(["run", "--grid", "V=0.1:0.5:3", "n=1:3:3", "alpha=2.5:3.5:3", "--equilibria-only", "--serial",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["plot", str(out), "--out", str(tmp_path / "maps")]) == 2
    assert "choose a 2-D slice with --at" in capsys.readouterr().err
    assert main(["plot", str(out), "--out", str(tmp_path / "maps"), "--at", "alpha=9"]) == 2
    assert "alpha must be in the grid's range [2.5, 3.5]" in capsys.readouterr().err
    assert main(["plot", str(out), "--out", str(tmp_path / "maps"), "--at", "alpha=3"]) == 0
    assert (tmp_path / "maps" / "regime_map.png").stat().st_size > 0
    assert main(["plot", str(tmp_path / "none.zarr"), "--out", str(tmp_path / "x")]) == 1


def test_out_under_a_file(tmp_path, capsys):
    (tmp_path / "plain").write_text("x")
    assert main(["run", "--grid", "V=0.1:1:3", "--serial", "--out", str(tmp_path / "plain" / "a.zarr")]) == 1
    assert "is not a folder" in capsys.readouterr().err


def test_malformed_scheduler_address(tmp_path, capsys):
    out = tmp_path / "a.zarr"
    assert main(["run", "--grid", "V=0.1:1:3", "--scheduler", "udp://x", "--out", str(out)]) == 1
    assert "must be tcp://HOST:PORT" in capsys.readouterr().err
    assert not out.exists()


def test_paper_cuts_lie_on_matching_slices():
    from bistable_sim.atlas.plot import paper_cuts

    ranges = {"V": (0.05, 1.0), "n": (0.3, 3.5), "alpha": (1.5, 4.0)}
    cuts = paper_cuts(Params(), "V", "n", ranges)
    assert [(axis, value) for axis, value, _ in cuts] == [("V", 1.0), ("n", 0.5)]
    assert paper_cuts(Params(alpha=2.5), "V", "n", ranges) == []  # the paper's alpha is 3
    assert paper_cuts(Params(), "V", "n", {"V": (0.6, 1.0), "n": (1.5, 3.5)}) == []  # n = 1, V = 0.5 off the slice
    assert [c[0] for c in paper_cuts(Params(V=0.5), "alpha", "n", ranges)] == ["n", "alpha"]
    assert paper_cuts(Params(), "V", None, ranges) == []
