"""The node's wall-clock pacing without ROS (the sample grid is ``sim.timeline``'s, tested in test/sim)."""

from __future__ import annotations

import numpy as np

from bistable_sim.ros.pacing import NS_PER_S, Pacer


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


def test_lateness_ends_at_the_publication_when_the_tick_goes_on_after_it():
    pacer = Pacer(1.0)
    pacer.anchor(wall_ns=0, sim_ns=0)
    lateness = pacer.record_tick(start_wall_ns=10_000_000, end_wall_ns=10_900_000, sim_advanced_ns=10_000_000,
                                 newest_sample_ns=10_000_000, events=0, published_wall_ns=10_300_000)
    assert lateness == 300_000
    assert pacer.take_window(NS_PER_S).compute_ns == 900_000
