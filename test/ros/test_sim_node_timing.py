"""The node's time bookkeeping without ROS: the sample grid and the wall-clock pacing."""

from __future__ import annotations

import numpy as np

from bistable_sim.ros.pacing import NS_PER_S, Pacer
from bistable_sim.ros.timeline import Timeline


def test_samples_handed_out_in_ragged_chunks_are_the_exact_grid_once_each():
    timeline = Timeline(base_ns=0, base_tau=0.0, omega=10.0, sample_rate=300.0)
    rng = np.random.default_rng(3)
    t, got = 0, []
    for _ in range(2000):
        t += int(rng.integers(0, 20_000_000))
        stamps, taus = timeline.take_until(t)
        assert np.all(stamps <= t)
        np.testing.assert_array_equal(taus, 10.0 * (stamps * 1e-9))
        got.append(stamps)
    stamps = np.concatenate(got)
    k = np.arange(stamps.size)
    np.testing.assert_array_equal(stamps, np.rint(k * (1e9 / 300.0)).astype(np.int64))
    assert timeline.stamp_of(int(k[-1]) + 1) > t


def test_sample_at_the_very_end_of_a_tick_is_included():
    timeline = Timeline(base_ns=0, base_tau=0.0, omega=10.0, sample_rate=200.0)
    stamps, _ = timeline.take_until(10_000_000)
    np.testing.assert_array_equal(stamps, [0, 5_000_000, 10_000_000])
    stamps, _ = timeline.take_until(10_000_000)
    assert stamps.size == 0


def test_rebase_continues_tau_with_the_new_omega_and_rate():
    timeline = Timeline(base_ns=0, base_tau=0.0, omega=10.0, sample_rate=100.0)
    timeline.take_until(1_000_000_000)
    tau = timeline.tau_at(1_234_567_890)
    timeline.rebase(base_ns=1_234_567_890, base_tau=tau, omega=20.0, sample_rate=50.0, first_k=1)
    stamps, taus = timeline.take_until(1_234_567_890 + 100_000_000)
    np.testing.assert_array_equal(stamps, [1_254_567_890, 1_274_567_890, 1_294_567_890, 1_314_567_890,
                                           1_334_567_890])
    np.testing.assert_allclose(taus, tau + 20.0 * (stamps - 1_234_567_890) * 1e-9, rtol=0, atol=1e-12)
    assert abs(timeline.ns_at(float(taus[2])) - stamps[2]) <= 1


def test_anchored_pacing_has_no_drift_over_a_long_jittery_run():
    pacer = Pacer(2.5, sample_period_ns=5_000_000)
    pacer.anchor(wall_ns=7_000, sim_ns=0)
    rng = np.random.default_rng(0)
    wall, sim = 7_000, 0
    for _ in range(100_000):  # about 1000 s of 10 ms ticks with scheduling jitter
        wall += 10_000_000 + int(rng.integers(-3_000_000, 3_000_000))
        target = pacer.target(wall, sim)
        pacer.record_tick(start_wall_ns=wall, end_wall_ns=wall + 500_000, sim_advanced_ns=target - sim,
                          newest_sample_ns=target, events=0)
        sim = target
    assert sim == round((wall - 7_000) * 2.5)
    assert pacer.lag_ns == 0


def test_a_slow_simulation_is_capped_per_tick_reports_its_lag_and_catches_up_without_skipping():
    pacer = Pacer(100.0, tick_budget_s=0.02, sample_period_ns=5_000_000)
    pacer.anchor(wall_ns=0, sim_ns=0)
    wall, sim = 0, 0
    for _ in range(50):  # the machine computes 50 simulated seconds per wall second: half the factor
        target = pacer.target(wall, sim)
        compute = max(1, (target - sim) // 50)
        pacer.record_tick(start_wall_ns=wall, end_wall_ns=wall + compute, sim_advanced_ns=target - sim,
                          newest_sample_ns=target, events=0)
        sim, wall = target, wall + max(compute, 10_000_000)
    assert pacer.lag_ns > 0.4 * wall, "the lag must grow and be reported"
    assert pacer.chunk_ns <= 2 * 50 * 20_000_000, "a tick must stay within about its computing budget"
    for _ in range(2000):  # now 1000x: it catches up with every due sample, none skipped
        asked = wall
        target = pacer.target(asked, sim)
        compute = max(1, (target - sim) // 1000)
        pacer.record_tick(start_wall_ns=wall, end_wall_ns=wall + compute, sim_advanced_ns=target - sim,
                          newest_sample_ns=target, events=0)
        sim, wall = target, wall + max(compute, 10_000_000)
    assert pacer.lag_ns == 0
    assert sim == round(asked * 100.0), "after catching up the simulation is exactly where the anchor says"


def test_as_fast_as_possible_chunks_grow_to_the_computing_budget():
    pacer = Pacer(0.0, tick_budget_s=0.02, sample_period_ns=5_000_000)
    sim, wall = 0, 0
    for _ in range(40):
        target = pacer.target(wall, sim)
        compute = (target - sim) // 200  # 200 simulated seconds per wall second
        pacer.record_tick(start_wall_ns=wall, end_wall_ns=wall + compute, sim_advanced_ns=target - sim,
                          newest_sample_ns=target, events=0)
        sim, wall = target, wall + compute
    assert abs(pacer.chunk_ns - 200 * 20_000_000) <= 0.05 * 200 * 20_000_000
    assert pacer.lag_ns == 0


def test_lateness_is_from_the_newest_sample_due_to_its_publication():
    pacer = Pacer(2.0)
    pacer.anchor(wall_ns=1_000, sim_ns=0)
    assert pacer.wall_due(20_000_000) == 1_000 + 10_000_000
    lateness = pacer.record_tick(start_wall_ns=11_000_000, end_wall_ns=13_000_000, sim_advanced_ns=20_000_000,
                                 newest_sample_ns=20_000_000, events=3)
    assert lateness == 13_000_000 - 10_001_000
    window = pacer.take_window(NS_PER_S)
    assert (window.ticks, window.events, window.lateness_max_ns, window.sim_ns) == (1, 3, lateness, 20_000_000)
    assert pacer.take_window(NS_PER_S).ticks == 0
