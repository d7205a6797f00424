"""
Wall-clock pacing of the simulation and the figures its diagnostics report.

Pure bookkeeping (the node passes in monotonic wall times), so it is tested without ROS.
Simulated time is anchored: ``target = sim_anchor + (wall - wall_anchor) * real_time_factor``,
so per-tick rounding never accumulates into drift. A tick advances at most ``max_chunk_wall_s``
of wall time's worth of simulated time, which keeps commands and messages flowing while the
simulation catches up; if it falls more than ``max_lag_s`` behind, the anchor is moved (the
lost time is counted as a resync and reported, never hidden). ``real_time_factor = 0`` runs
as fast as possible in chunks sized to take about ``fast_tick_s`` of computing each.
"""

from __future__ import annotations

from dataclasses import dataclass

NS_PER_S = 1_000_000_000


@dataclass
class WindowStats:
    """Figures accumulated since the last diagnostics report."""

    wall_ns: int = 0
    sim_ns: int = 0
    ticks: int = 0
    lateness_sum_ns: int = 0
    lateness_max_ns: int = 0
    events: int = 0
    compute_ns: int = 0


class Pacer:
    """Decide how far each tick advances simulated time and keep the pacing statistics."""

    def __init__(
        self,
        real_time_factor: float,
        *,
        max_chunk_wall_s: float = 0.1,
        max_lag_s: float = 1.0,
        fast_tick_s: float = 0.02,
        sample_period_ns: int = 5_000_000,
    ) -> None:
        self.real_time_factor = float(real_time_factor)
        self.max_chunk_wall_ns = int(max_chunk_wall_s * NS_PER_S)
        self.max_lag_ns = int(max_lag_s * NS_PER_S)
        self.fast_tick_ns = int(fast_tick_s * NS_PER_S)
        self.fast_chunk_ns = 10 * int(sample_period_ns)
        self.sample_period_ns = int(sample_period_ns)
        self.wall_anchor_ns = 0
        self.sim_anchor_ns = 0
        self.lag_ns = 0
        self.resyncs = 0
        self.lost_sim_ns = 0
        self.window = WindowStats()
        self.total_ticks = 0

    def anchor(self, wall_ns: int, sim_ns: int) -> None:
        """Tie simulated time ``sim_ns`` to wall time ``wall_ns`` (start, resume, factor change)."""
        self.wall_anchor_ns = int(wall_ns)
        self.sim_anchor_ns = int(sim_ns)
        self.lag_ns = 0

    def set_real_time_factor(self, factor: float, wall_ns: int, sim_ns: int) -> None:
        """Change the factor and re-anchor at the current instant."""
        self.real_time_factor = float(factor)
        self.anchor(wall_ns, sim_ns)

    def set_sample_period(self, sample_period_ns: int) -> None:
        """Tell the pacer the sample period (the smallest useful as-fast-as-possible chunk)."""
        self.sample_period_ns = max(1, int(sample_period_ns))
        self.fast_chunk_ns = max(self.fast_chunk_ns, self.sample_period_ns)

    def target(self, wall_ns: int, sim_ns: int) -> int:
        """
        Return the simulated time [ns] this tick should reach, from the wall time ``wall_ns``.

        ``sim_ns`` is where the simulation stands. Updates ``lag_ns`` (how far, in wall time,
        the simulation is behind after this tick) and re-anchors when the lag exceeds
        ``max_lag_s``.
        """
        if self.real_time_factor <= 0.0:
            self.lag_ns = 0
            return sim_ns + self.fast_chunk_ns
        rtf = self.real_time_factor
        due = self.sim_anchor_ns + round((wall_ns - self.wall_anchor_ns) * rtf)
        behind_wall = (due - sim_ns) / rtf
        if behind_wall > self.max_lag_ns:
            self.resyncs += 1
            lost = due - sim_ns - round(self.max_chunk_wall_ns * rtf)
            self.lost_sim_ns += lost
            self.sim_anchor_ns -= lost
            due -= lost
        cap = sim_ns + round(self.max_chunk_wall_ns * rtf)
        reached = min(due, cap)
        self.lag_ns = max(0, round((due - reached) / rtf))
        return reached

    def wall_due(self, sim_ns: int) -> int:
        """Return the wall time [ns] at which simulated time ``sim_ns`` is due (real-time pacing only)."""
        return self.wall_anchor_ns + round((sim_ns - self.sim_anchor_ns) / self.real_time_factor)

    def record_tick(self, *, start_wall_ns: int, end_wall_ns: int, sim_advanced_ns: int,
                    newest_sample_ns: int | None, events: int) -> int:
        """
        Account one tick and return its lateness [ns].

        Lateness is the wall time from the instant the tick's newest sample was due to the
        instant it was published (``end_wall_ns``); at ``real_time_factor = 0`` nothing is
        due, and lateness is the tick's computing time.
        """
        compute = end_wall_ns - start_wall_ns
        if self.real_time_factor > 0.0 and newest_sample_ns is not None:
            lateness = max(0, end_wall_ns - self.wall_due(newest_sample_ns))
        else:
            lateness = compute
        w = self.window
        w.ticks += 1
        w.sim_ns += sim_advanced_ns
        w.lateness_sum_ns += lateness
        w.lateness_max_ns = max(w.lateness_max_ns, lateness)
        w.events += events
        w.compute_ns += compute
        self.total_ticks += 1
        if self.real_time_factor <= 0.0 and compute > 0:
            scaled = int(self.fast_chunk_ns * self.fast_tick_ns / compute)
            self.fast_chunk_ns = max(self.sample_period_ns, min(scaled, 2 * self.fast_chunk_ns, 100 * NS_PER_S))
        return lateness

    def take_window(self, wall_elapsed_ns: int) -> WindowStats:
        """Return the statistics since the last call (over ``wall_elapsed_ns`` of wall time) and start a new window."""
        window = self.window
        window.wall_ns = wall_elapsed_ns
        self.window = WindowStats()
        return window
