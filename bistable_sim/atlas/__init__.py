"""
Parameter atlas: regime maps over a grid of model parameters, computed in blocks on Dask.

``grid`` parses and validates the grid spec, ``equilibria`` finds the equilibria of a whole block
at once with numpy, ``block`` computes every figure of a block of grid points (the one place that
calls the attractor engine), ``regimes`` is the one vocabulary of regime labels, ``store`` writes
the Zarr store chunk by chunk, ``engine`` maps the blocks over a Dask cluster (or serially),
``plot`` draws the maps. Nothing here imports rclpy; ``core`` never imports this package.
"""
