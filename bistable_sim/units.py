"""
Time units at the ROS and bag boundary: integer nanoseconds (``*_ns``), the one ``NS_PER_S``.

The core is dimensionless (``tau``); a run's ``omega`` turns ``tau`` into seconds, and
timestamps in messages, bags and analyses are integer nanoseconds so that they never round.
"""

from __future__ import annotations

NS_PER_S = 1_000_000_000
