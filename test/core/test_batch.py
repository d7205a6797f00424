"""core.batch.find_attractors: the batch entry point gives find_attractor's labels and numbers as arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bistable_sim.core import batch, orbits
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params

V05 = Params(V=0.5)


def assert_same(a: batch.BatchResult, b: batch.BatchResult) -> None:
    """Integer and bool arrays equal, floats to 1e-10 relative (the orbit located from another start)."""
    for name, x in a.as_dict().items():
        y = getattr(b, name)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-12, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)


def _starts_v05() -> np.ndarray:
    """Return starts at V = 0.5 that reach each attractor: inside both unstable cycles and outside."""
    named = orbits._named_equilibria(V05)
    out = [(named["right"].z + 0.1, 0.0), (named["left"].z + 0.1, 0.0), (3.0, -0.5), (-3.0, 0.2), (0.0, 0.0)]
    return np.array(out)


def test_result_arrays_have_documented_shapes_and_types() -> None:
    starts = _starts_v05()
    r = batch.find_attractors(V05, starts, workers=1)
    assert len(r) == len(starts)
    d = r.as_dict()
    assert set(d) == {f for f in batch.BatchResult.__dataclass_fields__}
    assert r.attractor.dtype == np.int8 and r.status.dtype == np.int8
    assert r.overshoot.dtype == bool and r.detachment.dtype == bool
    assert r.events.dtype == np.int64
    for name in batch.FLOAT_FIELDS:
        assert d[name].shape == (len(starts),) and d[name].dtype == np.float64


def test_labels_and_numbers_match_find_attractor() -> None:
    starts = _starts_v05()
    r = batch.find_attractors(V05, starts, workers=1)
    for k, (z0, v0) in enumerate(starts):
        ref = orbits.find_attractor(V05, float(z0), float(v0))
        assert Attractor.from_code(int(r.attractor[k])) == Attractor(ref.attractor)
        if ref.attractor == "stick_slip_orbit":
            assert r.period[k] == pytest.approx(ref.period, rel=1e-11)
            assert r.stick_fraction[k] == pytest.approx(ref.stick_fraction, rel=1e-9)
            assert r.z_max[k] == pytest.approx(ref.z_max, rel=1e-9)
            assert math.isnan(r.equilibrium_z[k])
            assert r.events[k] >= 2
        elif ref.attractor == "equilibrium":
            assert r.equilibrium_z[k] == pytest.approx(ref.z_min, abs=1e-12)
            assert math.isnan(r.period[k]) and r.events[k] == 0
    codes = set(r.attractor.tolist())
    assert {Attractor.EQUILIBRIUM.code, Attractor.STICK_SLIP_ORBIT.code} <= codes
    assert np.all(r.status == batch.BatchStatus.OK)


def test_one_parameter_set_per_start() -> None:
    plist = [Params(V=0.1), Params(V=0.5), Params(V=0.5, n=3.0)]
    starts = np.array([[1.0, 0.0], [3.0, -0.5], [2.0, 0.0]])
    r = batch.find_attractors(plist, starts, workers=1)
    for k, p in enumerate(plist):
        ref = orbits.find_attractor(p, *starts[k])
        assert int(r.attractor[k]) == Attractor(ref.attractor).code
        if ref.period is not None:
            assert r.period[k] == pytest.approx(ref.period, rel=1e-11)


def test_short_horizon_is_a_status_not_an_error() -> None:
    r = batch.find_attractors(V05, np.array([[3.0, -0.5]]), tau_max=1.0, workers=1)
    assert r.attractor[0] == Attractor.NOT_CONVERGED.code
    assert r.status[0] == batch.BatchStatus.HORIZON
    assert math.isnan(r.period[0]) and r.events[0] == -1


@pytest.mark.parametrize(
    ("params", "starts", "match"),
    [
        (V05, np.zeros((3,)), "shape"),
        (V05, np.array([[math.nan, 0.0]]), "finite"),
        ([V05, V05], np.zeros((3, 2)), "one per start"),
    ],
)
def test_bad_input_is_a_value_error(params, starts, match) -> None:
    with pytest.raises(ValueError, match=match):
        batch.find_attractors(params, starts, workers=1)


def test_bad_horizon_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="tau_max"):
        batch.find_attractors(V05, np.zeros((1, 2)), tau_max=-1.0)


def test_worker_processes_give_the_same_arrays() -> None:
    starts = _starts_v05()
    one = batch.find_attractors(V05, starts, workers=1).as_dict()
    two = batch.find_attractors(V05, starts, workers=2).as_dict()
    for name, arr in one.items():
        np.testing.assert_array_equal(arr, two[name], err_msg=name)
    assert_same(batch.find_attractors(V05, starts), batch.find_attractors_reference(V05, starts, workers=2))


def test_compiled_batch_equals_the_reference_on_a_few_hundred_starts():
    """Random starts over the Fig. 7 window at V = 0.5 (both sinks, their cycles, the orbit)."""
    rng = np.random.default_rng(11)
    starts = np.column_stack([rng.uniform(-4.5, 5.5, 300), rng.uniform(-1.6, 0.5, 300)])
    got = batch.find_attractors(V05, starts)
    ref = batch.find_attractors_reference(V05, starts, workers=2)
    assert_same(got, ref)
    assert set(got.attractor.tolist()) == {Attractor.EQUILIBRIUM.code, Attractor.STICK_SLIP_ORBIT.code}


def test_pilot_and_known_orbit_shortcut_give_the_same_labels(monkeypatch):
    """Enough starts for the pilot pass: the shortcut (stop at the onset riding to the orbit) changes nothing."""
    rng = np.random.default_rng(5)
    starts = np.column_stack([rng.uniform(-4.5, 5.5, 80), rng.uniform(-1.6, 0.5, 80)])
    plain = batch.find_attractors(V05, starts)
    monkeypatch.setattr(batch, "_PILOT", 8)
    shortcut = batch.find_attractors(V05, starts)
    assert_same(plain, shortcut)


def test_belt_stopped_slider_at_rest_and_detachment_flags():
    p = Params(V=0.0)
    r = batch.find_attractors(p, np.array([[2.9, 0.0], [1.0, -0.2]]), workers=1)
    for k, (z0, v0) in enumerate([(2.9, 0.0), (1.0, -0.2)]):
        ref = orbits.find_attractor(p, z0, v0)
        assert int(r.attractor[k]) == Attractor(ref.attractor).code
        if ref.attractor == "equilibrium":
            assert r.z_min[k] == pytest.approx(ref.z_min, abs=1e-12)
            assert r.stick_fraction[k] == ref.stick_fraction


def _python_orbit_measurement(onset_zs, sets, prms, wss, wes, wns):
    """``batch_kernel.measure_orbits`` that hands every orbit to ``orbits.stick_slip_orbit`` (today's path)."""
    from bistable_sim.core import batch_kernel

    G = onset_zs.shape[0]
    return (np.full((G, batch_kernel.N_FIGURES), np.nan), np.full(G, batch_kernel.ORBIT_FALLBACK, dtype=np.int8),
            np.zeros(G, dtype=bool), np.zeros(G, dtype=bool), np.full(G, -1, dtype=np.int64))


def test_compiled_orbit_measurement_is_stick_slip_orbits_to_the_bit(monkeypatch):
    """Over random atlas points (alpha = 3, zeta = 0.01) and V = 0.5 starts: every array equals orbits.stick_slip_orbit's path."""
    from bistable_sim.core import batch_kernel

    rng = np.random.default_rng(13)
    k = 40
    plist = [Params(alpha=3.0, zeta=0.01, V=float(v), n=float(n))
             for v, n in zip(rng.uniform(0.05, 2.0, k), rng.uniform(0.2, 4.0, k), strict=True)]
    plist = [p for p in plist for _ in range(3)] + [V05] * 40
    starts = np.column_stack([rng.uniform(-4.0, 4.5, len(plist)), rng.uniform(-0.5, 0.2, len(plist))])
    compiled = batch.find_attractors(plist, starts, workers=1)
    monkeypatch.setattr(batch_kernel, "measure_orbits", _python_orbit_measurement)
    batch._cached_sinks.cache_clear()
    python = batch.find_attractors(plist, starts, workers=1)
    assert np.count_nonzero(compiled.attractor == Attractor.STICK_SLIP_ORBIT.code) > 50
    for name, x in compiled.as_dict().items():
        np.testing.assert_array_equal(x, getattr(python, name), err_msg=name)  # NaN == NaN here


def test_measure_orbit_figures_equal_stick_slip_orbit():
    from bistable_sim.core import batch_kernel, hybrid

    for p in (Params(V=0.1), V05, Params(alpha=3.0, zeta=0.01, V=1.2, n=2.5)):
        r = orbits.attractor_details(p)
        assert r.attractor == "stick_slip_orbit"
        ref = orbits.stick_slip_orbit(r.stick_onset_z, p)
        prm = np.array([p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d])
        figures = np.empty(batch_kernel.N_FIGURES)
        status, overshoot, detachment, events = batch_kernel.measure_orbit(
            r.stick_onset_z, prm, *hybrid._window_arrays(p), figures
        )
        assert status == batch_kernel.ORBIT_OK
        assert figures.tolist() == [getattr(ref, name) for name in batch_kernel.FIGURES]
        assert (overshoot, events) == (ref.overshoot, len(ref.events))
        assert detachment == (ref.min_contact_force <= 0.0 or "DETACHMENT" in ref.events)


def test_block_arrays_are_the_per_set_windows_and_cycle_polygons():
    """One compiled call per kind over the block: row for row hybrid._window_arrays and orbits.cycle_polygon."""
    from bistable_sim.core import hybrid

    rng = np.random.default_rng(17)
    unique = [Params(alpha=3.0, zeta=0.01, V=float(v), n=float(n))
              for v, n in zip(rng.uniform(0.05, 2.0, 12), rng.uniform(0.2, 4.0, 12), strict=True)]
    unique += [V05, Params(V=0.1), Params(V=1.5, n=3.0)]
    sinks = [batch._sinks(p) for p in unique]
    prms, wss, wes, wns, sink_zs, sink_rs, n_sinks, polys, poly_ns = batch._block_arrays(unique, sinks)[:9]
    assert any(len(s) == 2 for s in sinks) and any(n > 0 for n in poly_ns.ravel())
    for j, p in enumerate(unique):
        assert prms[j].tolist() == [p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d]
        ws, we, wn = hybrid._window_arrays(p)
        np.testing.assert_array_equal(wns[j], wn)
        for row in range(3):
            np.testing.assert_array_equal(wss[j, row, : wn[row]], ws[row, : wn[row]])
            np.testing.assert_array_equal(wes[j, row, : wn[row]], we[row, : wn[row]])
        named = orbits._named_equilibria(p)
        names = [name for name, eq in named.items() if eq.kind in ("spiral_sink", "node_sink")]
        assert n_sinks[j] == len(names)
        for k, name in enumerate(names):
            assert sink_zs[j, k] == named[name].z
            cycle = orbits.find_slip_cycle(p, name)
            if cycle is None:
                assert poly_ns[j, k] == 0 and sink_rs[j, k] == orbits._SINK_RADIUS
                continue
            poly = orbits.cycle_polygon(p, name, cycle)
            m = poly_ns[j, k]
            np.testing.assert_array_equal(polys[j, k, :m], poly)
            assert polys[j, k, m].tolist() == [poly[:, 0].min(), poly[:, 0].max()]
            assert polys[j, k, m + 1].tolist() == [poly[:, 1].min(), poly[:, 1].max()]


def test_sinks_given_by_the_caller_equal_core_s(monkeypatch):
    """Sinks passed in as core locates them: the same arrays, with no core equilibria search."""
    rng = np.random.default_rng(19)
    plist = [Params(alpha=3.0, zeta=0.01, V=float(v), n=float(n))
             for v, n in zip(rng.uniform(0.05, 2.0, 16), rng.uniform(0.2, 4.0, 16), strict=True)]
    plist += [V05, Params(V=0.1)]
    given, cycles = {}, {}
    for p in plist:
        named = orbits._named_equilibria(p)
        given[p] = [batch.Sink(name, eq.z, eq.contact_force, orbits._fence(named, name))
                    for name, eq in named.items() if eq.kind in ("spiral_sink", "node_sink")]
        cycles[p] = {s.name: orbits.find_slip_cycle(p, s.name) for s in given[p]}
    assert any(len(s) == 2 for s in given.values()) and any(c is not None for cs in cycles.values() for c in cs.values())
    starts = np.column_stack([rng.uniform(-4.0, 4.5, 3 * len(plist)), np.zeros(3 * len(plist))])
    per_start = [p for p in plist for _ in range(3)]
    core = batch.find_attractors(per_start, starts, workers=1, cycles=cycles)

    def no_search(params):
        raise AssertionError("core equilibria searched")

    monkeypatch.setattr(orbits, "_named_equilibria", no_search)
    passed = batch.find_attractors(per_start, starts, workers=1, cycles=cycles, sinks=given)
    assert set(core.attractor.tolist()) >= {Attractor.EQUILIBRIUM.code, Attractor.STICK_SLIP_ORBIT.code}
    for name, x in core.as_dict().items():
        np.testing.assert_array_equal(x, getattr(passed, name), err_msg=name)


def _atlas_points(seed: int, count: int) -> list[Params]:
    rng = np.random.default_rng(seed)
    return [Params(alpha=3.0, zeta=0.01, V=float(v), n=float(n))
            for v, n in zip(rng.uniform(0.05, 2.0, count), rng.uniform(0.2, 4.0, count), strict=True)]


def _classify_both_ways(plist: list[Params], starts: list[list[tuple[float, float]]]):
    """Return ``batch_kernel.classify`` with and without ``trapped``, and the packed arrays, for ``starts[j]`` of ``plist[j]``."""
    from bistable_sim.core import batch_kernel

    sinks = [batch._sinks(p) for p in plist]
    packed = batch._block_arrays(plist, sinks)
    pidx = np.array([j for j, s in enumerate(starts) for _ in s], dtype=np.int64)
    arr = np.array([z for s in starts for z in s], dtype=float)
    known = np.full(len(plist), np.nan)
    fast = batch_kernel.classify(arr, pidx, *packed, known, batch.DEFAULT_TAU_MAX, True)
    slow = batch_kernel.classify(arr, pidx, *packed, known, batch.DEFAULT_TAU_MAX, False)
    return fast, slow, packed, arr, pidx


def test_trapped_starts_get_the_labels_of_the_chunked_path():
    """
    A few hundred random atlas points, starts at rest near each sink, beyond it and far: the same arrays with the trap as without.

    The trap (``batch_kernel.trapped``) labels a start at rest at once when its slip turns shrink
    inside the basin of a sink with no slip cycle; the reference follows it chunk by chunk until it
    comes within the sink's radius (1000-2000 tau at zeta = 0.01).
    """
    from bistable_sim.core import batch_kernel

    plist = _atlas_points(23, 200)
    starts = []
    for p in plist:
        rows = [(-(p.alpha + 0.6 * (p.n + 1.0) + 1.0), 0.0), (0.5, 0.0)]
        for s in batch._sinks(p):
            rows += [(s.z + dz, 0.0) for dz in (-0.6, -0.3, -0.05, 0.05, 0.3, 0.6)] + [(s.z + 0.05, 0.01)]
        starts.append(rows)
    fast, slow, packed, arr, pidx = _classify_both_ways(plist, starts)
    for a, b, name in zip(fast, slow, ("outcome", "sink", "onset_z", "exit_z"), strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)
    sink_zs, sink_rs, n_sinks, _polys, poly_ns, sink_fs, kss = packed[4:]
    caught = 0
    for i, (z0, v0) in enumerate(arr.tolist()):
        j = pidx[i]
        for k in range(n_sinks[j]):
            if poly_ns[j, k] == 0 and batch_kernel.trapped(z0, v0, sink_zs[j, k], sink_fs[j, k], kss[j], sink_rs[j, k],
                                                           batch.DEFAULT_TAU_MAX):
                caught += 1
                assert slow[0][i] == batch_kernel.SINK and sink_zs[j, slow[1][i]] == sink_zs[j, k]
    assert caught >= 200  # the trap is not vacuous: it labels a good part of the starts
    assert np.sum(slow[0] == batch_kernel.ORBIT) >= 200 and np.sum(slow[0] == batch_kernel.SINK) >= 400


def test_trap_holds_inside_an_unstable_slip_cycle_only():
    """Around a sink with a slip cycle: a start inside it is trapped, one outside (its turns grow) or moving is not."""
    from bistable_sim.core import batch_kernel, slip_kernel

    p = V05
    named = orbits._named_equilibria(p)
    kk = slip_kernel.param_vector(p)
    checked = 0
    for name in ("left", "right"):
        cycle = orbits.find_slip_cycle(p, name)
        if cycle is None:
            continue
        z_eq, fence = named[name].z, orbits._fence(named, name)
        A = cycle.z_max - z_eq
        assert batch_kernel.trapped(z_eq + 0.5 * A, 0.0, z_eq, fence, kk, 1e-3, batch.DEFAULT_TAU_MAX)
        assert not batch_kernel.trapped(z_eq + 1.02 * A, 0.0, z_eq, fence, kk, 1e-3, batch.DEFAULT_TAU_MAX)
        assert not batch_kernel.trapped(z_eq + 0.5 * A, 1e-3, z_eq, fence, kk, 1e-3, batch.DEFAULT_TAU_MAX)
        assert not batch_kernel.trapped(z_eq + 0.5 * A, 0.0, z_eq, fence, kk, 1e-3, 500.0)  # too slow for the horizon
        checked += 1
    assert checked
    far = -(p.alpha + 0.6 * (p.n + 1.0) + 1.0)
    z_eq, fence = named["left"].z, orbits._fence(named, "left")
    assert not batch_kernel.trapped(far, 0.0, z_eq, fence, kk, 1e-3, batch.DEFAULT_TAU_MAX)


def test_polygons_given_by_the_caller_give_the_same_arrays(monkeypatch):
    """Cycle polygons passed in (find_slip_cycles_and_polygons): the same arrays, and no polygon traced again."""
    from bistable_sim.core import slip_kernel

    plist = [*_atlas_points(29, 24), V05, Params(V=0.1)]
    cycles, polygons = {}, {}
    for p in plist:
        cycles[p], polygons[p] = {}, {}
        for name in ("left", "right"):
            (found,), (shape,) = orbits.find_slip_cycles_and_polygons([p], name, workers=1)
            cycles[p][name] = found[0]
            if shape is not None:
                polygons[p][name] = shape
    assert sum(len(v) for v in polygons.values()) >= 10
    rng = np.random.default_rng(31)
    per_start = [p for p in plist for _ in range(4)]
    starts = np.column_stack([rng.uniform(-4.0, 4.5, len(per_start)), rng.uniform(-0.5, 0.2, len(per_start))])
    traced = batch.find_attractors(per_start, starts, workers=1, cycles=cycles)
    monkeypatch.setattr(slip_kernel, "polygons", lambda *args: pytest.fail("a polygon traced again"))
    given = batch.find_attractors(per_start, starts, workers=1, cycles=cycles, polygons=polygons)
    assert set(traced.attractor.tolist()) >= {Attractor.EQUILIBRIUM.code, Attractor.STICK_SLIP_ORBIT.code}
    for name, x in traced.as_dict().items():
        np.testing.assert_array_equal(x, getattr(given, name), err_msg=name)
