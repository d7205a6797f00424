"""
Numerical core: the model, its local analysis and the event-driven integrator.

Depends on numpy and scipy only; never imports rclpy, never reads a clock.
"""

from bistable_sim.core.model import Phase
from bistable_sim.core.params import PARAM_RANGES, Params

__all__ = ["PARAM_RANGES", "Params", "Phase"]
