"""
Compile the numba kernels once, into numba's disk cache, so that no later process compiles them.

``make setup`` runs this after installing the package: the first ``sim_node`` then loads its
kernel from the cache (about a second) instead of compiling it before its first tick (one to
three minutes on this machine, more under load), and the test suite, ``reproduce_paper`` and the
atlas workers start warm too. Each step calls the public entry point that a user's first run
calls, so whatever it compiles is what those runs need; a kernel changed later is recompiled by
numba on its first call (its cache is keyed on the source file).

Prints one line per step with its wall-clock seconds; a step that fails ends it with its traceback (exit 1).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


def _node() -> None:
    from bistable_sim.core import hybrid
    from bistable_sim.sim import blocks

    hybrid.warm_up()
    blocks.warm_up()


def _batch() -> None:
    from bistable_sim.core import batch

    batch.warm_up()


def _slip_cycles() -> None:
    from bistable_sim.core import orbits
    from bistable_sim.core.params import Params

    p = Params(V=0.5)
    orbits.find_slip_cycle(p, "right")
    orbits.find_slip_cycles([p, Params(V=0.6)], "right", workers=1)


def _atlas() -> None:
    import numpy as np

    from bistable_sim.atlas.block import compute_block
    from bistable_sim.core.params import Params

    compute_block({"V": np.array([0.1, 0.5]), "n": np.array([1.0, 1.0])}, Params(alpha=3.0, zeta=0.01))


STEPS: tuple[tuple[str, Callable[[], None]], ...] = (
    ("node kernel (core.hybrid, sim.blocks)", _node),
    ("batch kernel (core.batch)", _batch),
    ("slip cycles (core.slip_kernel)", _slip_cycles),
    ("atlas block (atlas.block)", _atlas),
)


def main() -> int:
    """Run every step; return 0."""
    total = time.perf_counter()
    print("compiling the numba kernels into their disk cache (once per install)", flush=True)
    for name, step in STEPS:
        start = time.perf_counter()
        step()
        print(f"  {name}: {time.perf_counter() - start:.1f} s", flush=True)
    print(f"kernels ready in {time.perf_counter() - total:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
