"""The simulated time line without ROS: the sample grid handed out in chunks, re-basing."""

from __future__ import annotations

import numpy as np

from bistable_sim.sim.timeline import Timeline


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
