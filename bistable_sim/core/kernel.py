"""
The event-driven engine of ``core.hybrid``, compiled as a whole with numba (``cache=True``).

All quantities are dimensionless. ``run`` is the engine loop of ``hybrid._Engine.run`` (the
pure-Python test oracle) statement for statement: adaptive DOP853 steps of each smooth phase
(``core._dop853``, generated; the field is ``core.field``), Gustafsson's step controller, the
phase test at each step's end, event roots on the dense output by safeguarded Newton and polished
on exact re-steps below rtol = 1e-10, short excursions resolved by ten times shorter steps, stick
in closed form ending at the nearest exit-window start (``stick.exit_windows``, passed as
arrays), samples at requested times, the event bound and the no-progress guard. The two engines
give the same numbers (``test/core/test_kernel.py`` compares them).

Integer codes: phases as ``model.Phase`` (0 slip, 1 stick, 2 overshoot, 3 detached); event kinds
as ``hybrid.EventKind``; ``run``'s status ``STATUS_*`` below. Windows are three rows (detachment,
stick-to-slip, overshoot: the priority order) of sorted starts ``ws`` and ends ``we``, ``wn[k]``
of them valid. Event rows: kind, tau, z, z_dot, R, phase_before, phase_after. Dense segments:
t0, t1, phase, h, z0, v0, 7 Horner coefficients of z, 7 of z_dot (``rk.Dense``); in stick h = 0
and the segment is the line ``z0 + v0*(tau - t0)``.
"""

from __future__ import annotations

import math

import numpy as np

from bistable_sim.core import _dop853
from bistable_sim.core.kernel_field import (
    contact_force,
    contact_force_rate,
    jit,
    net_force_overshoot,
    net_force_slip,
    phase_acceleration,
)

SLIP = 0
STICK = 1
OVERSHOOT = 2
DETACHED = 3

STATUS_OK = 0
STATUS_EVENT_LIMIT = 1
STATUS_STALLED = 2
STATUS_STEP_FAILURE = 3

FIRST_STEP = 0.05
SAFETY = 0.9
MIN_FACTOR = 1.0 / 3.0
MAX_FACTOR = 6.0
ERROR_EXPONENT = -1.0 / 8.0
NEWTON_ITERATIONS = 2
POLISH_RTOL = 1e-10
MAX_STALLED = 50
MIN_EXCURSION = 1e-12
PHASE_TOL = 1e-12
EVENT_COLUMNS = 7
SEGMENT_COLUMNS = 20


@jit
def event_kind(before: int, after: int) -> int:
    """Return the ``EventKind`` code of a transition (``hybrid._event_kind``)."""
    if before == DETACHED:
        return 5
    if after == DETACHED:
        return 4
    if after == STICK:
        return 0
    if after == OVERSHOOT:
        return 2
    if before == OVERSHOOT:
        return 3
    return 1


@jit
def _bisect_right(a, m, x):
    lo, hi = 0, m
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@jit
def _bisect_left(a, lo, hi, x):
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@jit
def _window_phase(k):
    if k == 0:
        return DETACHED
    if k == 1:
        return SLIP
    return OVERSHOOT


@jit
def first_exit(ws, we, wn, z0, V):
    """Return ``(found, z_exit, phase_after)``: where stick fails first from ``z0`` along ``V`` (``hybrid._first_exit``)."""
    found = False
    best_z = 0.0
    best_ph = STICK
    for k in range(3):
        m = wn[k]
        if V > 0.0:
            j = _bisect_right(we[k], m, z0)
            if j == m:
                continue
            s = ws[k, j]
            ze = s if s > z0 else z0
            if not found or ze < best_z:
                found = True
                best_z = ze
                best_ph = _window_phase(k)
        elif V < 0.0:
            j = _bisect_left(ws[k], 0, m, z0) - 1
            if j < 0:
                continue
            e = we[k, j]
            ze = e if e < z0 else z0
            if not found or ze > best_z:
                found = True
                best_z = ze
                best_ph = _window_phase(k)
        else:
            j = _bisect_left(ws[k], 0, m, z0) - 1
            if j >= 0 and we[k, j] > z0:
                return True, z0, _window_phase(k)
    return found, best_z, best_ph


@jit
def belt_phase(ws, we, wn, z, V):
    """Return the phase at ``z`` with ``z_dot = V`` (``hybrid._belt_phase``)."""
    found, ze, ph = first_exit(ws, we, wn, z, V)
    if not found or ze != z:
        return STICK
    return ph


@jit
def classify(z, v, ws, we, wn, V, zeta, alpha, n):
    """Return the phase of a fresh state ``(z, v)`` (``hybrid.classify``)."""
    if contact_force(z, v, zeta, alpha, n) <= 0.0:
        return DETACHED
    if v < V:
        return SLIP
    if v > V:
        return OVERSHOOT
    return belt_phase(ws, we, wn, z, V)


@jit
def _consistent(z, v, phase, V, zeta, alpha, n, mu_s):
    R = contact_force(z, v, zeta, alpha, n)
    if phase == STICK:
        return (
            v == V
            and net_force_slip(z, V, zeta, alpha, n, mu_s) <= PHASE_TOL
            and net_force_overshoot(z, V, zeta, alpha, n, mu_s) <= PHASE_TOL
            and R > -PHASE_TOL
        )
    if phase == SLIP:
        return v <= V + PHASE_TOL and R > -PHASE_TOL
    if phase == OVERSHOOT:
        return v >= V - PHASE_TOL and R > -PHASE_TOL
    return R <= PHASE_TOL


@jit
def reclassify(z, v, phase, ws, we, wn, V, zeta, alpha, n, mu_s):
    """Return ``(z_dot, phase)`` re-evaluated under (possibly new) parameters (``hybrid.reclassify``)."""
    if _consistent(z, v, phase, V, zeta, alpha, n, mu_s):
        return v, phase
    if phase == STICK and abs(v - V) <= PHASE_TOL * (1.0 + V) and belt_phase(ws, we, wn, z, V) == STICK:
        return V, STICK
    if phase == STICK and v == V:
        return v, belt_phase(ws, we, wn, z, V)
    return v, classify(z, v, ws, we, wn, V, zeta, alpha, n)


@jit
def _sign_of(phase):
    if phase == SLIP:
        return 1.0
    if phase == OVERSHOOT:
        return -1.0
    return 0.0


@jit
def _guard(phase, which, z, v, V, zeta, alpha, n):
    """Return a boundary function of ``phase`` (negative inside); ``which`` 0: ``z_dot = V``, 1: ``R = 0``."""
    if phase == DETACHED:
        return contact_force(z, v, zeta, alpha, n)
    if which == 1:
        return -contact_force(z, v, zeta, alpha, n)
    if phase == SLIP:
        return v - V
    return V - v


@jit
def _guard_rate(phase, which, z, v, a, zeta, alpha):
    if phase == DETACHED:
        return contact_force_rate(z, v, a, zeta, alpha)
    if which == 1:
        return -contact_force_rate(z, v, a, zeta, alpha)
    if phase == SLIP:
        return a
    return -a


@jit
def dense_eval(seg, tau):
    """Return ``(z, z_dot)`` at ``tau`` of one dense segment row (see the module docstring)."""
    h = seg[3]
    if h == 0.0:
        return seg[4] + seg[5] * (tau - seg[0]), seg[5]
    x = (tau - seg[0]) / h
    y = 1.0 - x
    zz = seg[4] + ((((((seg[6] * x + seg[7]) * y + seg[8]) * x + seg[9]) * y + seg[10]) * x + seg[11]) * y + seg[12]) * x
    vv = seg[5] + ((((((seg[13] * x + seg[14]) * y + seg[15]) * x + seg[16]) * y + seg[17]) * x + seg[18]) * y + seg[19]) * x
    return zz, vv


@jit
def _dense_at(t0, h, z0, v0, fz, fv, tau):
    x = (tau - t0) / h
    y = 1.0 - x
    zz = z0 + ((((((fz[0] * x + fz[1]) * y + fz[2]) * x + fz[3]) * y + fz[4]) * x + fz[5]) * y + fz[6]) * x
    vv = v0 + ((((((fv[0] * x + fv[1]) * y + fv[2]) * x + fv[3]) * y + fv[4]) * x + fv[5]) * y + fv[6]) * x
    return zz, vv


@jit
def _dense_root(phase, which, t0, h, z0, v0, fz, fv, ta, tb, ga, gb, V, zeta, alpha, n, sd, sdV, smk, sdmu):
    t = ta + (tb - ta) * ga / (ga - gb)
    for _ in range(60):
        z, v = _dense_at(t0, h, z0, v0, fz, fv, t)
        gt = _guard(phase, which, z, v, V, zeta, alpha, n)
        if gt == 0.0:
            return t
        if gt < 0.0:
            ta = t
        else:
            tb = t
        slope = _guard_rate(phase, which, z, v, phase_acceleration(z, v, zeta, alpha, n, sd, sdV, smk, sdmu), zeta, alpha)
        tn = t - gt / slope if slope != 0.0 else 0.5 * (ta + tb)
        tol = 1e-14 * max(1.0, abs(t))
        if abs(tn - t) <= tol and ta <= tn <= tb:
            return tn
        if not ta < tn < tb:
            tn = 0.5 * (ta + tb)
        if tb - ta <= tol:
            return tn
        t = tn
    return t


@jit
def _restep(z0, v0, a0, dt, rtol, atol, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv):
    if dt <= 0.0:
        return z0, v0
    r = _dop853.step(z0, v0, a0, dt, rtol, atol, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv)
    return r[0], r[1]


@jit
def _grow(a, k):
    if k < a.shape[0]:
        return a
    b = np.empty((2 * a.shape[0] + 16, a.shape[1]))
    b[: a.shape[0]] = a
    return b


@jit
def run(
    t, z, v, phase, h, tau_end, rtol, atol,
    zeta, alpha, n, V, mu_s, mu_k, d,
    ws, we, wn,
    at, si, samples, ns,
    record, dense, max_events, n_events0, stop_mask, reclass,
):
    """
    Advance ``(t, z, v, phase)`` to ``tau_end`` (or an event bound) like ``hybrid._Engine.run``.

    ``h``: the first trial step (the state's step hint, or ``FIRST_STEP``). ``at``: ascending
    sample times, ``samples[ns:]`` filled from sample index ``si`` on. ``record``: a row at every
    step and event; ``dense``: the segments. ``max_events`` counts ``n_events0`` events already
    made; ``stop_mask`` has bit ``k`` set for each event kind ``k`` that ends the run. ``reclass``:
    re-evaluate the phase first (``reclassify``; its event, if any, is the first). Returns
    ``(t, z, v, phase, h, status, ns, si, events, rows, segments, stopped)`` (arrays trimmed).
    """
    events = np.empty((8, EVENT_COLUMNS))
    n_ev = 0
    rows = np.empty((64 if record else 1, 4))
    n_rows = 0
    segs = np.empty((16 if dense else 1, SEGMENT_COLUMNS))
    n_seg = 0
    kz = np.empty(16)
    kv = np.empty(16)
    kz2 = np.empty(16)
    kv2 = np.empty(16)
    fz = np.empty(7)
    fv = np.empty(7)
    n_at = at.shape[0]
    status = STATUS_OK
    stopped = False
    if reclass:
        v_new, after = reclassify(z, v, phase, ws, we, wn, V, zeta, alpha, n, mu_s)
        if after != phase:
            events[0, 0] = event_kind(phase, after)
            events[0, 1] = t
            events[0, 2] = z
            events[0, 3] = v
            events[0, 4] = contact_force(z, v, zeta, alpha, n)
            events[0, 5] = phase
            events[0, 6] = after
            n_ev = 1
        v = v_new
        phase = after
    if record:
        rows[0, 0] = t
        rows[0, 1] = z
        rows[0, 2] = v
        rows[0, 3] = phase
        n_rows = 1
    if si < n_at and at[si] < t:
        si = _bisect_left(at, si, n_at, t)

    have_a = False
    a_at_t = 0.0
    a_at = 0.0
    a = 0.0
    h_prev = 0.0
    factor_prev = 1.0
    last_t = t
    stalled = 0
    while t < tau_end:
        stalled = stalled + 1 if t == last_t else 0
        last_t = t
        if stalled > MAX_STALLED:
            status = STATUS_STALLED
            break
        if n_events0 + n_ev >= max_events:
            status = STATUS_EVENT_LIMIT
            break
        if phase == STICK:
            t1 = tau_end
            exited = False
            after = STICK
            if tau_end > t:
                found, z_exit, ph = first_exit(ws, we, wn, z, V)
                if found:
                    te = t if z_exit == z else t + (z_exit - z) / V
                    if te <= tau_end:
                        t1 = te
                        exited = True
                        after = ph
            t0 = t
            z0 = z
            # samples on the stick line (< t1)
            if si < n_at and at[si] < t1:
                j = _bisect_left(at, si, n_at, t1)
                for m in range(si, j):
                    tm = at[m]
                    samples[ns, 0] = tm
                    samples[ns, 1] = z0 + V * (tm - t0)
                    samples[ns, 2] = V
                    samples[ns, 3] = phase
                    ns += 1
                si = j
            if dense:
                segs = _grow(segs, n_seg)
                segs[n_seg, 0] = t0
                segs[n_seg, 1] = t1
                segs[n_seg, 2] = phase
                segs[n_seg, 3] = 0.0
                segs[n_seg, 4] = z0
                segs[n_seg, 5] = V
                segs[n_seg, 6:] = 0.0
                n_seg += 1
            z = z0 + V * (t1 - t0)
            t = t1
            v = V
            if exited:
                kind = event_kind(phase, after)
                events = _grow(events, n_ev)
                events[n_ev, 0] = kind
                events[n_ev, 1] = t
                events[n_ev, 2] = z
                events[n_ev, 3] = v
                events[n_ev, 4] = contact_force(z, v, zeta, alpha, n)
                events[n_ev, 5] = phase
                events[n_ev, 6] = after
                n_ev += 1
                if (stop_mask >> kind) & 1:
                    stopped = True
                phase = after
            if record:
                rows = _grow(rows, n_rows)
                rows[n_rows, 0] = t
                rows[n_rows, 1] = z
                rows[n_rows, 2] = v
                rows[n_rows, 3] = phase
                n_rows += 1
            if stopped:
                break
            continue

        sign = _sign_of(phase)
        sd = sign * d
        sdV = sd * V
        smk = sign * mu_k
        sdmu = sign * (mu_s - mu_k)
        if have_a and a_at_t == t:
            a = a_at
        else:
            a = phase_acceleration(z, v, zeta, alpha, n, sd, sdV, smk, sdmu)
            h_prev = 0.0
        hit = False
        have_dense = False
        te = 0.0
        ze = 0.0
        ve = 0.0
        which_hit = 0
        # step-start values of the last step (for the dense output)
        sz0 = z
        sv0 = v
        st0 = t
        shh = 0.0
        while t < tau_end:
            rejected = False
            failed = False
            while True:
                hh = h if h < tau_end - t else tau_end - t
                z1, v1, a1, R1, err = _dop853.step(z, v, a, hh, rtol, atol, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv)
                if err <= 1.0:
                    if hh == h:
                        if err > 0.0:
                            factor = err**ERROR_EXPONENT
                            if h_prev > 0.0:
                                predicted = (hh / h_prev) * factor / factor_prev
                                factor_prev = factor
                                if predicted < 1.0:
                                    factor *= predicted
                            else:
                                factor_prev = factor
                            factor *= SAFETY
                            if factor > MAX_FACTOR:
                                factor = MAX_FACTOR
                            elif factor < MIN_FACTOR:
                                factor = MIN_FACTOR
                            h_prev = hh
                        else:
                            factor = MAX_FACTOR
                            h_prev = 0.0
                        h = hh * (factor if not rejected or factor < 1.0 else 1.0)
                    break
                rejected = True
                if err == 0.0:
                    sf = MAX_FACTOR
                else:
                    sf = min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * err**ERROR_EXPONENT))
                h = hh * sf
                if h < 1e-14 * max(1.0, abs(t)):
                    failed = True
                    break
            if failed:
                status = STATUS_STEP_FAILURE
                break
            t1 = tau_end if hh == tau_end - t else t + hh
            if sign > 0.0:
                inside = v1 < V and R1 > 0.0
            elif sign < 0.0:
                inside = v1 > V and R1 > 0.0
            else:
                inside = R1 <= 0.0
            sz0 = z
            sv0 = v
            st0 = t
            shh = hh
            have_dense = False
            shrink = False
            if not inside:
                # the earliest boundary crossing inside the step (hybrid._Engine._first_event)
                nw = 1 if phase == DETACHED else 2
                for wi in range(nw):
                    which = 1 if phase == DETACHED else wi
                    g1 = _guard(phase, which, z1, v1, V, zeta, alpha, n)
                    if g1 < 0.0 or (phase == DETACHED and g1 == 0.0):
                        continue
                    g0 = _guard(phase, which, z, v, V, zeta, alpha, n)
                    if g0 >= 0.0:
                        if _guard_rate(phase, which, z, v, a, zeta, alpha) <= 0.0 and hh > MIN_EXCURSION * max(1.0, abs(t)):
                            shrink = True
                            break
                        cte = t
                        cze = z
                        cve = v
                    else:
                        if not have_dense:
                            _dop853.dense(z, v, z1, v1, hh, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv, fz, fv)
                            have_dense = True
                        if g1 == 0.0:
                            root = t1
                        else:
                            root = _dense_root(phase, which, t, hh, z, v, fz, fv, t, t1, g0, g1, V, zeta, alpha, n, sd, sdV, smk, sdmu)
                        if rtol >= POLISH_RTOL:
                            cte = root
                            cze, cve = _dense_at(t, hh, z, v, fz, fv, cte)
                        else:
                            cte = root
                            cze, cve = _restep(z, v, a, cte - t, rtol, atol, zeta, alpha, n, sd, sdV, smk, sdmu, kz2, kv2)
                            for _ in range(NEWTON_ITERATIONS):
                                slope = _guard_rate(
                                    phase, which, cze, cve,
                                    phase_acceleration(cze, cve, zeta, alpha, n, sd, sdV, smk, sdmu), zeta, alpha,
                                )
                                if slope == 0.0 or not math.isfinite(slope):
                                    break
                                tn = cte - _guard(phase, which, cze, cve, V, zeta, alpha, n) / slope
                                if not t <= tn <= t1:
                                    break
                                if abs(tn - cte) <= 1e-14 * max(1.0, abs(cte)):
                                    break
                                cte = tn
                                cze, cve = _restep(z, v, a, cte - t, rtol, atol, zeta, alpha, n, sd, sdV, smk, sdmu, kz2, kv2)
                    if not hit or cte < te:
                        hit = True
                        te = cte
                        ze = cze
                        ve = cve
                        which_hit = which
                if shrink:
                    hit = False
                    h = 0.1 * hh
                    continue
            if not have_dense and (dense or (si < n_at and at[si] < t1)):
                _dop853.dense(z, v, z1, v1, hh, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv, fz, fv)
                have_dense = True
            if hit:
                break
            if have_dense:
                if si < n_at and at[si] < t1:
                    j = _bisect_left(at, si, n_at, t1)
                    for m in range(si, j):
                        tm = at[m]
                        zm, vm = _dense_at(t, hh, z, v, fz, fv, tm)
                        samples[ns, 0] = tm
                        samples[ns, 1] = zm
                        samples[ns, 2] = vm
                        samples[ns, 3] = phase
                        ns += 1
                    si = j
                if dense:
                    segs = _grow(segs, n_seg)
                    segs[n_seg, 0] = t
                    segs[n_seg, 1] = t1
                    segs[n_seg, 2] = phase
                    segs[n_seg, 3] = hh
                    segs[n_seg, 4] = z
                    segs[n_seg, 5] = v
                    segs[n_seg, 6:13] = fz
                    segs[n_seg, 13:20] = fv
                    n_seg += 1
            t = t1
            z = z1
            v = v1
            a = a1
            if record:
                rows = _grow(rows, n_rows)
                rows[n_rows, 0] = t
                rows[n_rows, 1] = z
                rows[n_rows, 2] = v
                rows[n_rows, 3] = phase
                n_rows += 1
        if status == STATUS_STEP_FAILURE:
            break
        have_a = True
        a_at_t = t
        a_at = a
        if not hit:
            continue
        if have_dense:
            if si < n_at and at[si] < te:
                j = _bisect_left(at, si, n_at, te)
                for m in range(si, j):
                    tm = at[m]
                    zm, vm = _dense_at(st0, shh, sz0, sv0, fz, fv, tm)
                    samples[ns, 0] = tm
                    samples[ns, 1] = zm
                    samples[ns, 2] = vm
                    samples[ns, 3] = phase
                    ns += 1
                si = j
            if dense:
                segs = _grow(segs, n_seg)
                segs[n_seg, 0] = st0
                segs[n_seg, 1] = te
                segs[n_seg, 2] = phase
                segs[n_seg, 3] = shh
                segs[n_seg, 4] = sz0
                segs[n_seg, 5] = sv0
                segs[n_seg, 6:13] = fz
                segs[n_seg, 13:20] = fv
                n_seg += 1
        # the phase after crossing the boundary (hybrid._Field.transition)
        if phase == DETACHED:
            if ve == V:
                after = belt_phase(ws, we, wn, ze, V)
            else:
                after = SLIP if ve < V else OVERSHOOT
        elif which_hit == 1:
            after = DETACHED
        else:
            ve = V
            after = belt_phase(ws, we, wn, ze, V)
            if (after == SLIP and phase == SLIP) or (after == OVERSHOOT and phase == OVERSHOOT):
                after = phase
        t = te
        z = ze
        v = ve
        if after != phase:
            kind = event_kind(phase, after)
            events = _grow(events, n_ev)
            events[n_ev, 0] = kind
            events[n_ev, 1] = t
            events[n_ev, 2] = z
            events[n_ev, 3] = v
            events[n_ev, 4] = contact_force(z, v, zeta, alpha, n)
            events[n_ev, 5] = phase
            events[n_ev, 6] = after
            n_ev += 1
            if (stop_mask >> kind) & 1:
                stopped = True
            phase = after
        if record:
            rows = _grow(rows, n_rows)
            rows[n_rows, 0] = t
            rows[n_rows, 1] = z
            rows[n_rows, 2] = v
            rows[n_rows, 3] = phase
            n_rows += 1
        if stopped:
            break
    if status == STATUS_OK and not stopped and si < n_at:
        t_last = np.nextafter(tau_end, np.inf)
        j = _bisect_left(at, si, n_at, t_last)
        for m in range(si, j):
            samples[ns, 0] = at[m]
            samples[ns, 1] = z
            samples[ns, 2] = v
            samples[ns, 3] = phase
            ns += 1
        si = j
    return t, z, v, phase, h, status, ns, si, events[:n_ev], rows[:n_rows], segs[:n_seg], stopped
