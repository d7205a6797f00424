"""
The paper's reproduction: its cases and quoted claims, their computation, figures and summary.

``cases`` holds the paper's parameter sets, quotations and printed numbers (the one place copied
from its text), ``local`` recomputes the local analysis (Figs. 2, 3, 9), ``global_`` the phase
portraits, slip cycles, Fig. 10 branches and basins, ``plots`` draws the figures, ``summary`` sets
the paper's statements against the computed numbers and ``pipeline`` runs it all (worker pool,
progress, output files) for ``reproduce_paper``. Depends on ``core`` (and ``bag.paths`` for atomic
files); never imports rclpy.
"""
