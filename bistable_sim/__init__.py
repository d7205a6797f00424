"""Friction-induced stick-slip vibration of a bi-stable compliant mechanism, as a ROS 2 package."""

__version__ = "0.1.0"
