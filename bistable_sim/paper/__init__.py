"""
The paper's reproduction: its cases and quoted claims, their computation, figures and summary.

``local`` holds the paper's parameter sets and quotations and recomputes the local analysis
(Figs. 2, 3, 9), ``global_`` the phase portraits, slip cycles, Fig. 10 branches and basins,
``plots`` draws the figures, ``summary`` sets the paper's statements against the computed numbers.
Depends only on ``core`` (and ``bag.paths`` for atomic files); never imports rclpy.
"""
