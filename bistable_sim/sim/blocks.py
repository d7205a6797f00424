"""
Many blocks of a run in one compiled call: the loop ``Simulation`` makes over its block grid, without Python in between.

``Simulation`` integrates each block of simulated time with one ``core.hybrid.advance`` call
and takes the sample stamped at the block's end from the state there. ``run_blocks`` does the
same for a stretch of blocks with no action inside, calling ``core.kernel.run`` exactly as
``hybrid.advance`` does (the same first step, end time, sample times, event bound; the phase
re-evaluated at each start), so the numbers are the same to the bit; ``test/sim/test_runtime``
compares it with the block-by-block path on whole scenarios. It stops before the first block
that does not end cleanly (an event bound, a stall, missing samples): that block is left to the
block-by-block path, which reports it.
"""

from __future__ import annotations

import numpy as np

from bistable_sim.core import kernel
from bistable_sim.core.kernel_field import jit

_OK = kernel.STATUS_OK


@jit
def run_blocks(
    t, z, v, phase, h, first_step, rtol, atol, max_events,
    zeta, alpha, n, V, mu_s, mu_k, d, ws, we, wn,
    targets, at, lo, hi, boundary, samples,
):
    """
    Integrate blocks ``j = 0 .. len(targets) - 1`` from ``(t, z, v, phase)`` with step hint ``h``.

    Block ``j`` ends at the smallest ``t + dtau >= targets[j]`` and samples ``at[lo[j]:hi[j]]``;
    after it, if ``boundary[j]``, the state itself is the next sample (the one stamped at the
    block's end). Samples go to ``samples`` (rows tau, z, z_dot, phase) in order. Returns
    ``(blocks_done, t, z, v, phase, h, n_samples, events, event_blocks)``: the state after the
    last block done, the event rows (``kernel.run``'s columns) and the block of each.
    """
    events = np.empty((16, kernel.EVENT_COLUMNS))
    blocks = np.empty(16, dtype=np.int64)
    n_ev = 0
    ns = 0
    done = 0
    for j in range(targets.shape[0]):
        target = targets[j]
        dtau = max(0.0, target - t)
        while t + dtau < target:
            dtau = np.nextafter(dtau, np.inf)
        h0 = h if h > 0.0 else first_step
        a, b = lo[j], hi[j]
        t1, z1, v1, ph1, h1, code, ns1, _si, ev, _rows, _segs, _stopped = kernel.run(
            t, z, v, phase, h0, t + dtau, rtol, atol, zeta, alpha, n, V, mu_s, mu_k, d,
            ws, we, wn, at[a:b], 0, samples, ns, False, False, max_events, 0, 0, True,
        )
        if code != _OK or ns1 - ns != b - a:
            break
        if n_ev + ev.shape[0] > events.shape[0]:
            grown = np.empty((2 * (n_ev + ev.shape[0]), kernel.EVENT_COLUMNS))
            grown[:n_ev] = events[:n_ev]
            events = grown
            grown_blocks = np.empty(grown.shape[0], dtype=np.int64)
            grown_blocks[:n_ev] = blocks[:n_ev]
            blocks = grown_blocks
        for k in range(ev.shape[0]):
            events[n_ev] = ev[k]
            blocks[n_ev] = j
            n_ev += 1
        t, z, v, phase, h, ns = t1, z1, v1, ph1, h1, ns1
        if boundary[j]:
            samples[ns, 0] = t
            samples[ns, 1] = z
            samples[ns, 2] = v
            samples[ns, 3] = phase
            ns += 1
        done = j + 1
    return done, t, z, v, phase, h, ns, events[:n_ev], blocks[:n_ev]


def warm_up() -> None:
    """Compile ``run_blocks`` (or load it from numba's disk cache) on two blocks at the paper's parameters."""
    from bistable_sim.core import hybrid
    from bistable_sim.core.params import Params

    run_blocks(0.0, 2.0, 0.0, 0, 0.0, hybrid._FIRST_STEP, hybrid.RTOL, hybrid.ATOL, hybrid.DEFAULT_MAX_EVENTS,
               *hybrid._kernel_constants(Params()), np.array([0.5, 1.0]), np.array([0.25, 0.75]),
               np.array([0, 1], dtype=np.int64), np.array([1, 2], dtype=np.int64), np.array([True, False]),
               np.empty((3, 4)))
