#!/usr/bin/env python3
"""Analyse a recorded bag (thin wrapper of ``bistable_sim.cli.analyze_bag``; see ``--help``)."""

from __future__ import annotations

import sys

from bistable_sim.cli.analyze_bag import main

if __name__ == "__main__":
    sys.exit(main())
