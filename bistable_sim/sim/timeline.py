"""
The simulated time line: integer nanoseconds on ``/clock``, dimensionless ``tau`` and the sample grid.

Pure bookkeeping (no rclpy, no clock reads), so it is tested without ROS. Since the last
re-basing (start, reset, change of ``omega`` or ``sample_rate``) at ``base_ns``/``base_tau``,
``tau = base_tau + omega * (t_ns - base_ns) * 1e-9`` and sample ``k`` is stamped
``base_ns + round(k * 1e9 / sample_rate)``, so a stamp never accumulates rounding drift.
"""

from __future__ import annotations

import math

import numpy as np

from bistable_sim.units import NS_PER_S


class Timeline:
    """
    Map simulated time in nanoseconds to ``tau`` and enumerate the sample grid.

    ``next_k`` is the index of the next sample not yet handed out.
    """

    def __init__(self, *, base_ns: int, base_tau: float, omega: float, sample_rate: float) -> None:
        self.base_ns = int(base_ns)
        self.base_tau = float(base_tau)
        self.omega = float(omega)
        self.sample_rate = float(sample_rate)
        self.next_k = 0

    def rebase(self, *, base_ns: int, base_tau: float, omega: float, sample_rate: float, first_k: int) -> None:
        """Start a new grid at ``base_ns``/``base_tau``; its first sample handed out is ``first_k``."""
        self.base_ns = int(base_ns)
        self.base_tau = float(base_tau)
        self.omega = float(omega)
        self.sample_rate = float(sample_rate)
        self.next_k = int(first_k)

    def tau_at(self, t_ns: int | np.ndarray) -> float | np.ndarray:
        """Return ``tau`` at simulated time ``t_ns`` (scalar or array of int64)."""
        return self.base_tau + self.omega * ((t_ns - self.base_ns) * 1e-9)

    def ns_at(self, tau: float | np.ndarray) -> int | np.ndarray:
        """Return the simulated time [ns] of ``tau`` (scalar or float64 array: int64), rounded to the nearest nanosecond (ties to even)."""
        if isinstance(tau, np.ndarray):
            return self.base_ns + np.rint((tau - self.base_tau) / self.omega * NS_PER_S).astype(np.int64)
        return self.base_ns + round((tau - self.base_tau) / self.omega * NS_PER_S)

    def stamp_of(self, k: int | np.ndarray) -> int | np.ndarray:
        """Return the stamp [ns] of sample index ``k`` (scalar or int64 array)."""
        if isinstance(k, np.ndarray):
            return self.base_ns + np.rint(k * (NS_PER_S / self.sample_rate)).astype(np.int64)
        return self.base_ns + round(k * NS_PER_S / self.sample_rate)

    def last_index_until(self, t_ns: int) -> int:
        """Return the largest sample index whose stamp is at most ``t_ns`` (``next_k - 1`` if none)."""
        k = math.floor((t_ns - self.base_ns) * self.sample_rate / NS_PER_S) + 1
        while k >= self.next_k and self.stamp_of(k) > t_ns:
            k -= 1
        while self.stamp_of(k + 1) <= t_ns:
            k += 1
        return max(k, self.next_k - 1)

    def take_until(self, t_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """
        Hand out the samples stamped in ``(last handed out, t_ns]``.

        Returns ``(stamps_ns, taus)``, int64 and float64 arrays of shape (m,), and advances
        ``next_k`` past them.
        """
        last = self.last_index_until(t_ns)
        ks = np.arange(self.next_k, last + 1, dtype=np.int64)
        self.next_k = last + 1
        stamps = self.stamp_of(ks)
        return stamps, self.tau_at(stamps)
