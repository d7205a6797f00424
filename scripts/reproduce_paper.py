"""Reproduce the paper's figures and numbers (``reproduce_paper``); see ``bistable_sim.cli.reproduce_paper``."""

from __future__ import annotations

from bistable_sim.cli.reproduce_paper import main

if __name__ == "__main__":
    raise SystemExit(main())
