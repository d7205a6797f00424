"""
The simulation run without ROS (numpy/scipy and ``bag`` only, no rclpy, no clock).

``runtime.Simulation`` is one run: parameters, state, segment, actions at exact simulated times,
the sample grid, the records. ``scenario`` reads the YAML files that script a run, ``headless``
drives a run as fast as possible into memory or a bag; the sim node (``ros.sim_node``) is I/O
around the same ``Simulation``.
"""
