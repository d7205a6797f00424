"""
Wall-clock pacing of the simulation and the figures its diagnostics report.

Pure bookkeeping (the node passes in monotonic wall times), so it is tested without ROS.
Simulated time is anchored: ``due = sim_anchor + (wall - wall_anchor) * real_time_factor``,
so per-tick rounding never accumulates into drift. One tick advances at most ``chunk_ns`` of
simulated time, sized from the measured throughput to take about ``tick_budget_s`` of
computing, so that commands, services and messages keep flowing while the simulation catches
up. Simulated time is never skipped: a simulation that cannot keep up shows a growing
``lag_ns`` (reported in diagnostics) and catches up when it can. ``real_time_factor = 0`` runs
as fast as possible, one full chunk per tick.
"""

from __future__ import annotations

from dataclasses import dataclass

from bistable_sim.units import NS_PER_S

MAX_CHUNK_NS = 100 * NS_PER_S


@dataclass
class WindowStats:
    """Figures accumulated since the last diagnostics report (times in ns)."""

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
        tick_budget_s: float = 0.02,
        sample_period_ns: int = 5_000_000,
    ) -> None:
        self.real_time_factor = float(real_time_factor)
        self.tick_budget_ns = int(tick_budget_s * NS_PER_S)
        self.sample_period_ns = max(1, int(sample_period_ns))
        self.chunk_ns = 10 * self.sample_period_ns
        self.throughput = 0.0
        self.wall_anchor_ns = 0
        self.sim_anchor_ns = 0
        self.lag_ns = 0
        self.window = WindowStats()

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
        """Tell the pacer the sample period (the smallest chunk worth a tick)."""
        self.sample_period_ns = max(1, int(sample_period_ns))
        self.chunk_ns = max(self.chunk_ns, self.sample_period_ns)

    def target(self, wall_ns: int, sim_ns: int) -> int:
        """
        Return the simulated time [ns] this tick should reach at wall time ``wall_ns``.

        ``sim_ns`` is where the simulation stands. Updates ``lag_ns``: how far behind, in wall
        time, the simulation will still be after this tick.
        """
        if self.real_time_factor <= 0.0:
            self.lag_ns = 0
            return sim_ns + self.chunk_ns
        rtf = self.real_time_factor
        due = self.sim_anchor_ns + round((wall_ns - self.wall_anchor_ns) * rtf)
        reached = min(due, sim_ns + self.chunk_ns)
        self.lag_ns = max(0, round((due - reached) / rtf))
        return reached

    def wall_due(self, sim_ns: int) -> int:
        """Return the wall time [ns] at which simulated time ``sim_ns`` is due (real-time pacing only)."""
        return self.wall_anchor_ns + round((sim_ns - self.sim_anchor_ns) / self.real_time_factor)

    def record_tick(self, *, start_wall_ns: int, end_wall_ns: int, sim_advanced_ns: int,
                    newest_sample_ns: int | None, events: int, published_wall_ns: int | None = None) -> int:
        """
        Account one tick, update the chunk size from the measured throughput, return the tick's lateness [ns].

        Lateness is the wall time from the instant the tick's newest sample was due to the
        instant it was published (``published_wall_ns``, by default ``end_wall_ns``: the tick
        may go on after publishing, e.g. handing the messages to the recorder); at
        ``real_time_factor = 0`` nothing is due, and lateness is the tick's computing time.
        """
        compute = max(1, end_wall_ns - start_wall_ns)
        if self.real_time_factor > 0.0 and newest_sample_ns is not None:
            published = end_wall_ns if published_wall_ns is None else published_wall_ns
            lateness = max(0, published - self.wall_due(newest_sample_ns))
        else:
            lateness = compute
        w = self.window
        w.ticks += 1
        w.sim_ns += sim_advanced_ns
        w.lateness_sum_ns += lateness
        w.lateness_max_ns = max(w.lateness_max_ns, lateness)
        w.events += events
        w.compute_ns += compute
        if sim_advanced_ns > 0:
            rate = sim_advanced_ns / compute
            self.throughput = rate if self.throughput == 0.0 else 0.8 * self.throughput + 0.2 * rate
            wanted = int(self.throughput * self.tick_budget_ns)
            self.chunk_ns = max(self.sample_period_ns, min(wanted, 2 * self.chunk_ns, MAX_CHUNK_NS))
        return lateness

    def take_window(self, wall_elapsed_ns: int) -> WindowStats:
        """Return the statistics since the last call (over ``wall_elapsed_ns`` of wall time) and start a new window."""
        window = self.window
        window.wall_ns = wall_elapsed_ns
        self.window = WindowStats()
        return window
