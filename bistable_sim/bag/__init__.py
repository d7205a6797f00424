"""
MCAP / rosbag2 bags in and out, with no rclpy.

``schemas`` turns ``msg_schemas/msg/*.msg`` into MCAP schemas and a rosbags typestore,
``cdr`` encodes and decodes SliderState payloads with numpy, ``recorder`` writes bags from a
writer thread, ``reader`` reads states, events and metadata back, ``recover`` rebuilds a bag
cut off by SIGKILL or a full disk. Every failure is a ``BagError``.
"""

from __future__ import annotations

from bistable_sim.bag.errors import BagError

__all__ = ["BagError"]
