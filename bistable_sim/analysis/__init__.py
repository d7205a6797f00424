"""
Offline analysis of recorded runs: segments, steady states, model comparison, reports.

Depends on ``core`` and ``bag``, never on rclpy. ``series`` holds the recorded arrays,
``segments`` splits a recording at commands and resets, ``steady`` classifies each segment's
steady state, ``compare`` hands its parameters to the core and sets measured against
predicted, ``session`` runs the whole analysis of a bag; ``plots`` and ``report`` present the
results (plotting is kept out of the numerics).
"""

from __future__ import annotations

from bistable_sim.analysis.series import AnalysisError

__all__ = ["AnalysisError"]
