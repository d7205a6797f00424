"""
The batch kernel: many starts followed to their attractors in compiled code, in parallel (``prange``).

All quantities are dimensionless. ``classify`` follows each start with ``kernel.run`` in chunks of
``tau = 200`` exactly as ``orbits.attractor_details`` does with ``hybrid.simulate`` (each chunk
reclassifies its start, begins with the first trial step and stops at the first stick onset), and
applies the same tests in the same order after each chunk: settled stick episodes (the last exit
equals the one before: the stick-slip orbit; an earlier one: a multi-stick cycle), the belt
stopped with the slider stuck, a slip row inside the unstable cycle around a sink, the chunk's
end within the sink's radius; before all that, a start at rest shown to be trapped in the basin
of a sink with no slip cycle around it (``trapped``) is that sink's at once. ``core.batch``
prepares the per-parameter-set arrays;
``measure_orbits`` measures the orbits found (``orbits.stick_slip_orbit`` compiled, to the bit,
less its Floquet multiplier).

Outcome codes (``classify``'s ``outcome``): ``ORBIT`` (``onset_z`` the last stick onset, ``exit_z``
its hold interval's end), ``SINK`` (``sink`` the index of the sink), ``STUCK`` (belt stopped;
``onset_z`` where), ``HORIZON``, ``INTEGRATION``, ``MULTI_STICK``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from bistable_sim.core import kernel, kernel_extremes, slip_kernel
from bistable_sim.core.kernel_field import contact_force, jit, njit_parallel

ORBIT = 0
SINK = 1
STUCK = 2
HORIZON = 3
INTEGRATION = 4
MULTI_STICK = 5

CHUNK = 200.0
EXIT_TOL = 1e-9
_STOP_ONSET = 1 << 0  # EventKind.STICK_ONSET
# ``trapped``: margins on the computed turns (they are accurate to ~1e-12), the linearisation's
# finite-difference step, and the safety factor on the predicted time to the sink's radius.
TRAP_MARGIN = 1e-9
TRAP_FD_STEP = 1e-7
TRAP_TIME_FACTOR = 4.0


@jit
def inside_polygon(poly, m, z, v):
    """
    Tell whether ``(z, v)`` lies inside the closed polygon ``poly[:m]`` (even-odd rule, ``orbits.inside_polygon``).

    ``poly[m]`` holds the bounding box (z_min, z_max), ``poly[m + 1]`` (v_min, v_max): a point
    outside it is outside the polygon, with no edge to test.
    """
    if z < poly[m, 0] or z > poly[m, 1] or v < poly[m + 1, 0] or v > poly[m + 1, 1]:
        return False
    count = 0
    for i in range(m):
        xa = poly[i, 0]
        ya = poly[i, 1]
        j = i + 1 if i + 1 < m else 0
        xb = poly[j, 0]
        yb = poly[j, 1]
        if (ya > v) != (yb > v):
            x_cross = xa + (v - ya) * (xb - xa) / (yb - ya)
            if z < x_cross:
                count += 1
    return count % 2 == 1


@jit
def _same_point(a, b):
    return abs(a - b) <= EXIT_TOL * (1.0 + abs(a))


@jit
def _decay_rate(z_eq, kk):
    """Return ``-Re`` of the slip field's leading eigenvalue at the equilibrium ``(z_eq, 0)`` (finite differences)."""
    h = TRAP_FD_STEP * (1.0 + abs(z_eq))
    p = (slip_kernel._accel(z_eq + h, 0.0, kk) - slip_kernel._accel(z_eq - h, 0.0, kk)) / (2.0 * h)
    q = (slip_kernel._accel(z_eq, h, kk) - slip_kernel._accel(z_eq, -h, kk)) / (2.0 * h)
    disc = q * q + 4.0 * p  # eigenvalues of [[0, 1], [p, q]]: (q +- sqrt(disc)) / 2
    if disc < 0.0:
        return -0.5 * q
    return -0.5 * (q + math.sqrt(disc))


@jit
def trapped(z0, v0, z_eq, fence, kk, sink_r, tau_max):
    """
    Tell whether the start ``(z0, v0)`` is shown to end within ``sink_r`` of the sink ``z_eq`` before ``tau_max``.

    For a sink with no slip-only cycle around it (the caller's cycle search found none: the slip
    return map ``P`` on the section ``z_dot = 0``, ``z > z_eq``, has no fixed point but the sink).
    ``kk``: ``slip_kernel.param_vector``; ``fence``: the z the turns must not cross
    (``slip_kernel.turn``). Only a start at rest (``v0 = 0``, ``V > 0``) on the sink's side of the
    fence is tried: right of the sink its own turn (``slip_kernel.turn``) is the arc ``C`` from
    ``(a, 0)`` to ``(P(a), 0)``; left of it, its turn must reach the section slip-only (``z_dot``
    below ``V`` everywhere, interior maxima included) at ``a > z_eq``, and ``C`` is then the turn from
    ``(a, 0)``. The start is trapped when ``C`` is slip-only (``TURN_OK``: contact kept and the
    fence not crossed at every step; ``z_dot < V`` everywhere on it) and shrinks,
    ``z_eq < P(a) < a``, with ``TRAP_MARGIN`` on each inequality.

    Why this is sound: ``C`` with the section segment ``[P(a), a]`` bounds a region ``D`` around the
    sink that the flow enters across the segment (``z'' < 0`` there) and cannot leave across ``C``
    (orbits do not cross); ``D`` lies below ``z_dot = V`` (slip only: no stick, no overshoot), in
    contact and inside the fence, so its only equilibrium is the sink. By Poincare-Bendixson every
    orbit in ``D`` tends to the sink or to a periodic orbit in ``D``, which would cross the segment
    at a fixed point of ``P`` below ``a``: there is none, as the cycle search concluded (the
    premise of "no slip cycle"). So the trajectory ``follow`` would integrate converges to the
    sink in slip, and its chunk ends eventually come within ``sink_r``, where ``follow`` labels it
    that sink; no other test of ``follow`` can fire first (no stick episode in ``D``; the other
    sinks' cycles lie outside their separatrices). That this happens before ``tau_max`` (else
    ``follow`` says ``HORIZON``) is checked on the slower of the two contraction rates known, at
    the sink (the linearisation's leading eigenvalue) and on ``C`` (``ln(a/P(a))`` per its
    period): ``TRAP_TIME_FACTOR`` times the time to shrink from ``10*a`` to ``sink_r`` at that rate,
    plus two chunks, must be below ``tau_max``.
    """
    V = kk[0]
    if v0 != 0.0 or not V > 0.0:
        return False
    right_side = fence < z_eq
    if (z0 <= fence) if right_side else (z0 >= fence):
        return False
    segs = np.empty((1, kernel.SEGMENT_COLUMNS))
    v_limit = V - TRAP_MARGIN * (1.0 + V)
    a = z0
    if z0 < z_eq:
        code, a, _period, v_max, _m, segs = slip_kernel.turn(z0, fence, slip_kernel.TAU_MAX, kk, False, segs)
        if code != slip_kernel.TURN_OK or not v_max < v_limit:
            return False
    margin = TRAP_MARGIN * (1.0 + abs(z_eq))
    if not a > z_eq + margin:
        return False
    code, p_a, period, v_max, _m, segs = slip_kernel.turn(a, fence, slip_kernel.TAU_MAX, kk, False, segs)
    if code != slip_kernel.TURN_OK or not v_max < v_limit or not (z_eq + margin < p_a < a - margin):
        return False
    zeta, alpha, n = kk[1], kk[2], kk[3]
    if not (contact_force(a, 0.0, zeta, alpha, n) > 0.0 and contact_force(p_a, 0.0, zeta, alpha, n) > 0.0):
        return False
    rate = kernel_extremes.py_min(_decay_rate(z_eq, kk), math.log((a - z_eq) / (p_a - z_eq)) / period)
    if not rate > 0.0:
        return False
    needed = TRAP_TIME_FACTOR * math.log(10.0 * (a - z_eq) / sink_r) / rate + 2.0 * CHUNK
    return needed < tau_max


@jit
def follow(z0, v0, prm, ws, we, wn, sink_z, sink_r, n_sinks, polys, poly_n, known_exit, tau_max,
           sink_f, kk, trap):
    """
    Follow one start; return ``(outcome, sink, onset_z, exit_z, tau)`` (see the module docstring).

    ``prm``: zeta, alpha, n, V, mu_s, mu_k, d. ``sink_z``/``sink_r``: the sinks and their radii,
    ``polys[k, :poly_n[k]]`` the cycle around sink ``k`` (``poly_n[k] = 0``: none), followed by its
    bounding box (``inside_polygon``). ``known_exit``: the stick-to-slip point of a stick-slip
    orbit already found for these parameters (NaN: none); a stick onset that rides the belt to it
    is on that orbit, which ``attractor_details`` would confirm one period later (the same label).
    ``trap``: first try ``trapped`` for each sink with no cycle (``sink_f`` their fences, ``kk``
    ``slip_kernel.param_vector``); a trapped start is labelled (``tau`` 0) as the radius test
    would label it, with the first sink at that position (a single equilibrium is passed twice),
    unless one of them has a cycle. False: the chunks only (the reference).
    """
    zeta, alpha, n, V, mu_s, mu_k, d = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6]
    if trap:
        for k in range(n_sinks):
            if poly_n[k] != 0:
                continue
            first = -1
            for j in range(n_sinks):
                if sink_z[j] == sink_z[k]:
                    if poly_n[j] != 0:
                        first = -2
                        break
                    if first == -1:
                        first = j
            if first >= 0 and trapped(z0, v0, sink_z[k], sink_f[k], kk, sink_r[k], tau_max):
                return SINK, first, math.nan, math.nan, 0.0
    t = 0.0
    z = z0
    v = v0
    phase = kernel.classify(z, v, ws, we, wn, V, zeta, alpha, n)
    exits = np.empty(16)
    n_exits = 0
    at = np.empty(0)
    samples = np.empty((0, 4))
    while t < tau_max:
        t, z, v, phase, _h, status, _ns, _si, ev, rows, _segs, _stopped = kernel.run(
            t, z, v, phase, kernel.FIRST_STEP, t + CHUNK, 1e-12, 1e-12,
            zeta, alpha, n, V, mu_s, mu_k, d, ws, we, wn, at, 0, samples, 0,
            True, False, 100000, 0, _STOP_ONSET, True,
        )
        if status != kernel.STATUS_OK:
            return INTEGRATION, -1, math.nan, math.nan, t
        for k in range(ev.shape[0]):
            if ev[k, 5] == kernel.STICK and ev[k, 6] != kernel.STICK:
                if n_exits == exits.shape[0]:
                    grown = np.empty(2 * n_exits)
                    grown[:n_exits] = exits
                    exits = grown
                exits[n_exits] = ev[k, 2]
                n_exits += 1
        n_ev = ev.shape[0]
        if n_ev > 0 and ev[n_ev - 1, 0] == 0:
            back = 0
            for b in range(1, n_exits):
                if _same_point(exits[n_exits - 1], exits[n_exits - 1 - b]):
                    back = b
                    break
            if back == 1:
                return ORBIT, -1, ev[n_ev - 1, 2], exits[n_exits - 1], t
            if back > 1:
                return MULTI_STICK, -1, ev[n_ev - 1, 2], exits[n_exits - 1], t
            if V != 0.0 and not math.isnan(known_exit):
                found, z_exit, after = kernel.first_exit(ws, we, wn, z, V)
                if found and after == kernel.SLIP and _same_point(known_exit, z_exit):
                    return ORBIT, -1, z, z_exit, t
        if V == 0.0 and phase == kernel.STICK:
            return STUCK, -1, z, math.nan, t
        for k in range(n_sinks):
            m = poly_n[k]
            if m == 0:
                continue
            for r in range(rows.shape[0]):
                if rows[r, 3] == kernel.SLIP and inside_polygon(polys[k], m, rows[r, 1], rows[r, 2]):
                    return SINK, k, math.nan, math.nan, t
        for k in range(n_sinks):
            if phase == kernel.SLIP and math.hypot(z - sink_z[k], v) < sink_r[k]:
                return SINK, k, math.nan, math.nan, t
    return HORIZON, -1, math.nan, math.nan, t


@njit_parallel
def classify(starts, pidx, prms, wss, wes, wns, sink_zs, sink_rs, n_sinks, polys, poly_ns, sink_fs, kss,
             known_exits, tau_max, trap=True):
    """
    Follow every start (in parallel); return arrays ``outcome`` (int8), ``sink`` (int8), ``onset_z``, ``exit_z``.

    ``starts`` (N, 2); ``pidx`` (N,) the parameter set of each start, indexing the per-set arrays:
    ``prms`` (M, 7), windows ``wss``/``wes`` (M, 3, m), ``wns`` (M, 3), ``sink_zs``/``sink_rs`` (M, 2),
    ``n_sinks`` (M,), ``polys`` (M, 2, K, 2), ``poly_ns`` (M, 2), ``sink_fs`` (M, 2) the sinks' fences,
    ``kss`` (M, ``slip_kernel.K_SIZE``), ``known_exits`` (M,) (``follow``; ``trap`` False: without ``trapped``).
    """
    N = starts.shape[0]
    outcome = np.empty(N, dtype=np.int8)
    sink = np.empty(N, dtype=np.int8)
    onset_z = np.empty(N)
    exit_z = np.empty(N)
    for i in prange(N):
        j = pidx[i]
        o, s, zo, ze, _t = follow(
            starts[i, 0], starts[i, 1], prms[j], wss[j], wes[j], wns[j],
            sink_zs[j], sink_rs[j], n_sinks[j], polys[j], poly_ns[j], known_exits[j], tau_max,
            sink_fs[j], kss[j], trap,
        )
        outcome[i] = o
        sink[i] = s
        onset_z[i] = zo
        exit_z[i] = ze
    return outcome, sink, onset_z, exit_z


# ``orbits.stick_slip_orbit``'s constants: the onset map's horizon and fixed-point tolerance, the
# overshoot margin of the dense output, the secant's iteration limit.
ONSET_HORIZON = 2000.0
FIXED_POINT_TOL = 1e-11
OVERSHOOT_TOL = 1e-9
MAX_ITER = 50
_DETACHMENT = 4  # EventKind.DETACHMENT

# ``measure_orbits`` status codes.
ORBIT_OK = 0
ORBIT_FAILED = 1  # orbits.OrbitError: no onset within the horizon, or the fixed point not converged
ORBIT_FALLBACK = 2  # an extremum's root did not converge: measure it with orbits.stick_slip_orbit

# ``measure_orbits`` figure columns (``core.batch.FLOAT_FIELDS`` names, the orbit's own subset).
FIGURES = ("period", "stick_fraction", "z_min", "z_max", "z_dot_min", "z_dot_max", "min_contact_force")
N_FIGURES = len(FIGURES)


@jit
def _onset_return(z_onset, prm, ws, we, wn):
    """
    ``orbits.onset_return(z_onset, params, dense=True)`` as ``(ok, events, segments)``.

    The very ``kernel.run`` call of ``hybrid.simulate`` from ``State(0, z_onset, V, STICK)`` (first
    trial step, reclassified, stopping at the next stick onset), without the step rows (they take
    no part in the integration); ``ok`` as ``onset_return``'s check (status ok, the last event a
    stick onset).
    """
    zeta, alpha, n, V, mu_s, mu_k, d = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6]
    out = kernel.run(
        0.0, z_onset, V, kernel.STICK, kernel.FIRST_STEP, ONSET_HORIZON, 1e-12, 1e-12,
        zeta, alpha, n, V, mu_s, mu_k, d, ws, we, wn, np.empty(0), 0, np.empty((0, 4)), 0,
        False, True, 100000, 0, _STOP_ONSET, True,
    )
    status, ev, segs = out[5], out[8], out[10]
    n_ev = ev.shape[0]
    ok = status == kernel.STATUS_OK and n_ev > 0 and ev[n_ev - 1, 0] == 0
    return ok, ev, segs


@jit
def measure_orbit(z_guess, prm, ws, we, wn, figures):
    """
    Locate and measure the stick-slip orbit near the stick onset ``z_guess``; return ``(status, overshoot, detachment, events)``.

    ``orbits.stick_slip_orbit`` operation for operation (``locate_stick_slip_orbit``'s safeguarded
    secant on the onset map, then the period, stick time, extremes of the dense return from the
    fixed point: the same figures to the bit), less what ``core.batch`` does not report (the
    Floquet multiplier's two onset maps). Every onset map is run dense, so the fixed point's own
    run is the measured one (dense output takes no part in the integration). ``figures`` (7,)
    receives ``FIGURES``.
    """
    V = prm[3]
    z0 = z_guess
    ok, ev, segs = _onset_return(z0, prm, ws, we, wn)
    if not ok:
        return ORBIT_FAILED, False, False, 0
    p0 = ev[ev.shape[0] - 1, 2]
    exit0 = ev[0, 2]
    f0 = p0 - z0
    found = abs(f0) <= FIXED_POINT_TOL * (1.0 + abs(z0))
    if not found:
        z1 = p0
        for _ in range(MAX_ITER):
            ok, ev, segs = _onset_return(z1, prm, ws, we, wn)
            if not ok:
                return ORBIT_FAILED, False, False, 0
            p1 = ev[ev.shape[0] - 1, 2]
            exit1 = ev[0, 2]
            f1 = p1 - z1
            if abs(f1) <= FIXED_POINT_TOL * (1.0 + abs(z1)):
                found = True
                break
            if _same_point(exit0, exit1) and abs(f1) < abs(f0) and f1 != f0:
                z2 = z1 - f1 * (z1 - z0) / (f1 - f0)
            else:
                z2 = p1
            z0 = z1
            f0 = f1
            exit0 = exit1
            z1 = z2
    if not found:
        return ORBIT_FAILED, False, False, 0
    n_ev = ev.shape[0]
    period = ev[n_ev - 1, 1]
    stick_time = 0.0
    t_on = 0.0
    overshoot = False
    detachment = False
    for k in range(n_ev):
        if ev[k, 5] == kernel.STICK:
            stick_time += ev[k, 1] - t_on
        if ev[k, 6] == kernel.STICK:
            t_on = ev[k, 1]
        if ev[k, 6] == kernel.OVERSHOOT:
            overshoot = True
        if ev[k, 0] == _DETACHMENT:
            detachment = True
    ext, ok = kernel_extremes.extremes(segs, V, prm[0], prm[1], prm[2], prm[4], prm[5], prm[6])
    if not ok:
        return ORBIT_FALLBACK, False, False, 0
    figures[0] = period
    figures[1] = stick_time / period
    for k in range(5):
        figures[2 + k] = ext[k]
    overshoot = overshoot or ext[3] > V + OVERSHOOT_TOL
    detachment = ext[4] <= 0.0 or detachment
    return ORBIT_OK, overshoot, detachment, n_ev


@jit
def measure_orbits(onset_zs, sets, prms, wss, wes, wns):
    """
    ``measure_orbit`` for each ``onset_zs[g]`` with parameter set ``sets[g]`` (indexing ``prms`` etc.).

    Returns ``figures`` (G, 7) (``FIGURES``, NaN unless ok), ``status`` (G,) int8, ``overshoot``,
    ``detachment`` (G,) bool, ``events`` (G,) int64.
    """
    G = onset_zs.shape[0]
    figures = np.full((G, N_FIGURES), np.nan)
    status = np.empty(G, dtype=np.int8)
    overshoot = np.zeros(G, dtype=np.bool_)
    detachment = np.zeros(G, dtype=np.bool_)
    events = np.full(G, -1, dtype=np.int64)
    for g in range(G):
        j = sets[g]
        s, o, dt, ne = measure_orbit(onset_zs[g], prms[j], wss[j], wes[j], wns[j], figures[g])
        status[g] = s
        if s == ORBIT_OK:
            overshoot[g] = o
            detachment[g] = dt
            events[g] = ne
    return figures, status, overshoot, detachment, events
