"""Thin command-line entry points (argparse); the numerics live in ``bistable_sim.core``."""
