"""
The unstable slip-only cycles of ``core.orbits``, compiled with numba (``cache=True``).

All quantities are dimensionless. The functions here are ``orbits``' pure-Python ones (the test
oracle) statement for statement, on the kernel's DOP853 step and dense output (``core._dop853``,
generated; ``step_e3`` has ``rk.step``'s error estimate; the field ``core.field``) and the reverse-communication root finders of ``core.kernel_roots``:

- ``turn`` is ``orbits.slip_return``: one turn of the slip field from ``(z0, 0)`` back to the
  section ``z_dot = 0`` (downward), abandoned with a ``TURN_*`` code (``TURN_REASONS`` holds the
  same words as the Python reasons), the interior maximum of ``z_dot``, the crossing polished by
  Newton iterations on exact re-steps; dense pieces as rows of ``kernel``'s segment layout.
- ``scan`` is the amplitude scan and root find of ``orbits.slip_cycle_or_reason``.
- ``properties`` is ``orbits._slip_cycle_properties`` (extremes of the dense pieces with the
  bounded minimiser for the least contact force, the finite-difference and Liouville multipliers).
- ``polygon`` is ``orbits.cycle_polygon`` (``properties_and_polygon``: both from one turn); ``locate_many`` the scan (optionally warm-started
  from a neighbour's amplitude, ``scan_near``) and the properties of many parameter sets at once,
  in parallel (``prange``).

The parameters travel as one float array ``k`` (``param_vector``). The results equal the
pure-Python path's bit for bit (``test/core/test_slip_kernel.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from bistable_sim.core import _dop853
from bistable_sim.core import kernel_extremes as kx
from bistable_sim.core import kernel_roots as kr
from bistable_sim.core.field import phase_constants
from bistable_sim.core.kernel import SEGMENT_COLUMNS, _grow, dense_eval
from bistable_sim.core.kernel_field import contact_force, jit, njit_parallel, phase_acceleration
from bistable_sim.core.params import Params

# Step control of ``orbits.slip_return`` (``rk.step_factor``).
RTOL = 1e-12
FIRST_STEP = 0.05
SAFETY = 0.9
MIN_FACTOR = 1.0 / 3.0
MAX_FACTOR = 6.0
ERROR_EXPONENT = -1.0 / 8.0
FD_STEP = 1e-6
TAU_MAX = 200.0

TURN_OK = 0
TURN_TOUCHES_BELT = 1
TURN_LOSES_CONTACT = 2
TURN_LEAVES_WELL = 3
TURN_TIMEOUT = 4
TURN_ROOT_FAILED = 5  # a crossing's bracket was not one (rounding): Python raises ValueError

TURN_REASONS = {
    TURN_TOUCHES_BELT: "touches the belt speed (z_dot reaches V): the slider would stick",
    TURN_LOSES_CONTACT: "loses contact",
    TURN_LEAVES_WELL: "leaves the well (passes the saddle)",
}

SCAN_FOUND = 0
SCAN_FIRST_TURN_INVALID = 1  # amplitude = the grid point, turn = its code
SCAN_STILL_SHRINKING = 2  # amplitude = the largest shrinking turn, turn = the next one's code
SCAN_ONE_SIGN = 3  # amplitude = the grid's last point
SCAN_ROOT_FAILED = 4  # Brent's method did not converge (Python raises RuntimeError)
SCAN_NOT_A_SINK = 5  # locate_many only: no cycle looked for

# The ``properties`` row: columns of the ``SlipCycle`` fields, NaN for None.
PROPERTY_NAMES = (
    "z_min",
    "z_max",
    "z_dot_min",
    "z_dot_max",
    "period",
    "floquet_multiplier",
    "floquet_multiplier_liouville",
    "equilibrium_z",
    "min_contact_force",
)
N_PROPERTIES = len(PROPERTY_NAMES)

# k: V, zeta, alpha, n, sign_d, sign_dV, smu_k, sdmu (slip), d, mu_s, mu_k
K_SIZE = 11

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(5)


def param_vector(params: Params) -> np.ndarray:
    """Return the parameter array ``k`` of the slip field for ``params``."""
    sd, sdV, smk, sdmu = phase_constants(1.0, params.V, params.mu_s, params.mu_k, params.d)
    return np.array(
        [params.V, params.zeta, params.alpha, params.n, sd, sdV, smk, sdmu, params.d, params.mu_s, params.mu_k]
    )


def turn_reason(code: int, tau_max: float = TAU_MAX) -> str:
    """Return ``orbits.slip_return``'s reason for a ``TURN_*`` code (empty for ``TURN_OK``)."""
    if code == TURN_OK:
        return ""
    if code == TURN_TIMEOUT:
        return f"no return to the section within tau={tau_max:g}"
    return TURN_REASONS[code]


@jit
def _accel(z, v, k):
    return phase_acceleration(z, v, k[1], k[2], k[3], k[4], k[5], k[6], k[7])


@jit
def _step_factor(error):
    if error == 0.0:
        return MAX_FACTOR
    f = SAFETY * error**ERROR_EXPONENT
    return kx.py_min(MAX_FACTOR, kx.py_max(MIN_FACTOR, f))


@jit
def _dense_v(t0, h, z0, v0, fz, fv, tau):
    x = (tau - t0) / h
    y = 1.0 - x
    return v0 + ((((((fv[0] * x + fv[1]) * y + fv[2]) * x + fv[3]) * y + fv[4]) * x + fv[5]) * y + fv[6]) * x


@jit
def _dense_z(t0, h, z0, v0, fz, fv, tau):
    x = (tau - t0) / h
    y = 1.0 - x
    return z0 + ((((((fz[0] * x + fz[1]) * y + fz[2]) * x + fz[3]) * y + fz[4]) * x + fz[5]) * y + fz[6]) * x


@jit
def _store(segs, m, t0, t1, h, z0, v0, fz, fv):
    segs = _grow(segs, m)
    segs[m, 0] = t0
    segs[m, 1] = t1
    segs[m, 2] = 0.0
    segs[m, 3] = h
    segs[m, 4] = z0
    segs[m, 5] = v0
    segs[m, 6:13] = fz
    segs[m, 13:20] = fv
    return segs


@jit
def turn(z0, z_fence, tau_max, k, keep, segs, track_max=True):
    """
    Follow the slip field from ``(z0, 0)`` to the next downward crossing of ``z_dot = 0`` (``orbits.slip_return``).

    Returns ``(code, z1, period, v_max, m, segs)``: ``z1``, ``period`` NaN unless ``TURN_OK``;
    with ``keep`` the first ``m`` rows of ``segs`` (grown as needed) are the dense pieces.
    ``track_max`` False: the interior maxima of ``z_dot`` are not located (``v_max`` is then the
    largest step end's); they take no part in the step control or in ``code``, ``z1``, ``period``,
    which are the same to the bit, except that a maximum whose root find fails (``TURN_ROOT_FAILED``)
    is then not looked for.
    """
    V, zeta, alpha, n = k[0], k[1], k[2], k[3]
    sd, sdV, smk, sdmu = k[4], k[5], k[6], k[7]
    kz = np.empty(16)
    kv = np.empty(16)
    fz = np.empty(7)
    fv = np.empty(7)
    st = np.empty(kr.STATE_SIZE)
    t, z, v, h = 0.0, z0, 0.0, FIRST_STEP
    a = _accel(z, v, k)
    left_section = False
    right_side = z0 > z_fence
    v_max = -math.inf
    m = 0
    nan = math.nan
    while t < tau_max:
        z1, v1, a1, R1, error = _dop853.step_e3(z, v, a, h, RTOL, RTOL, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv)
        h_next = h * _step_factor(error)
        if error > 1.0:
            h = h_next
            continue
        if v1 >= V:
            return TURN_TOUCHES_BELT, nan, nan, v_max, m, segs
        if R1 <= 0.0:
            return TURN_LOSES_CONTACT, nan, nan, v_max, m, segs
        if (z1 < z_fence) if right_side else (z1 > z_fence):
            return TURN_LEAVES_WELL, nan, nan, v_max, m, segs
        crossing = left_section and v > 0.0 >= v1
        if v1 < 0.0:
            left_section = True
        turning = track_max and a > 0.0 >= a1
        if keep or crossing or turning:
            _dop853.dense(z, v, z1, v1, h, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv, fz, fv)
        v_max = kx.py_max(v_max, v1)
        if crossing:
            tb = t + h
            status = kr.brent_start(
                st, t, _dense_v(t, h, z, v, fz, fv, t), tb, _dense_v(t, h, z, v, fz, fv, tb), 1e-15, 1e-15, 100.0
            )
            while status == kr.EVAL:
                status = kr.brent_feed(st, _dense_v(t, h, z, v, fz, fv, st[kr.X]))
            if status != kr.DONE:
                return TURN_ROOT_FAILED, nan, nan, v_max, m, segs
            tc = st[kr.X]
            zc = _dense_z(t, h, z, v, fz, fv, tc)
            vc = _dense_v(t, h, z, v, fz, fv, tc)
            for _ in range(3):
                r = _dop853.step_e3(z, v, a, tc - t, RTOL, RTOL, zeta, alpha, n, sd, sdV, smk, sdmu, kz, kv)
                zc, vc = r[0], r[1]
                ac = _accel(zc, vc, k)
                if ac == 0.0:
                    break
                dt = -vc / ac
                tc += dt
                if abs(dt) < 1e-15:
                    break
            if keep:
                segs = _store(segs, m, t, tc, h, z, v, fz, fv)
                m += 1
            return TURN_OK, zc, tc, v_max, m, segs
        if keep:
            segs = _store(segs, m, t, t + h, h, z, v, fz, fv)
            m += 1
        if turning:
            tb = t + h
            fa = _accel(_dense_z(t, h, z, v, fz, fv, t), _dense_v(t, h, z, v, fz, fv, t), k)
            fb = _accel(_dense_z(t, h, z, v, fz, fv, tb), _dense_v(t, h, z, v, fz, fv, tb), k)
            status = kr.brent_start(st, t, fa, tb, fb, 1e-14, kr.RTOL_MIN, 100.0)
            while status == kr.EVAL:
                x = st[kr.X]
                status = kr.brent_feed(st, _accel(_dense_z(t, h, z, v, fz, fv, x), _dense_v(t, h, z, v, fz, fv, x), k))
            if status != kr.DONE:
                return TURN_ROOT_FAILED, nan, nan, v_max, m, segs
            v_max = kx.py_max(v_max, _dense_v(t, h, z, v, fz, fv, st[kr.X]))
        t, z, v, a = t + h, z1, v1, a1
        h = h_next
    return TURN_TIMEOUT, nan, nan, v_max, m, segs


@jit
def _z1(z0, z_fence, tau_max, k, segs):
    # The return point only: no interior maximum of z_dot (``turn``'s ``track_max``).
    r = turn(z0, z_fence, tau_max, k, False, segs, False)
    return r[0], r[1]


@jit
def _gap_root(z_eq, fence, tau_max, k, lo, hi, segs, st):
    # brentq(gap, lo, hi, xtol=1e-13, rtol=1e-14) with gap(A) = P(z_eq + A) - z_eq - A
    fa = _z1(z_eq + lo, fence, tau_max, k, segs)[1] - z_eq - lo
    fb = _z1(z_eq + hi, fence, tau_max, k, segs)[1] - z_eq - hi
    status = kr.brent_start(st, lo, fa, hi, fb, 1e-13, 1e-14, 100.0)
    while status == kr.EVAL:
        A = st[kr.X]
        status = kr.brent_feed(st, _z1(z_eq + A, fence, tau_max, k, segs)[1] - z_eq - A)
    return status == kr.DONE, st[kr.X]


@jit
def _scan_from(z_eq, fence, grid, start, have_prev, prev_A, prev_gap, tau_max, k, segs, st):
    # The loop of ``orbits.slip_cycle_or_reason`` over grid[start:], after the turn (prev_A, prev_gap).
    for i in range(start, grid.shape[0]):
        A = grid[i]
        code, z1 = _z1(z_eq + A, fence, tau_max, k, segs)
        if code == TURN_ROOT_FAILED:
            return SCAN_ROOT_FAILED, A, code
        if not math.isfinite(z1):
            if not have_prev or prev_gap > 0.0:
                return SCAN_FIRST_TURN_INVALID, A, code
            lo, hi = prev_A, A
            while hi - lo > 1e-10 * kx.py_max(1.0, hi):
                mid = 0.5 * (lo + hi)
                cm, zm = _z1(z_eq + mid, fence, tau_max, k, segs)
                if cm == TURN_ROOT_FAILED:
                    return SCAN_ROOT_FAILED, mid, cm
                if not math.isfinite(zm):
                    hi = mid
                    code = cm
                elif zm - z_eq - mid < 0.0:
                    lo = mid
                else:
                    ok, A_star = _gap_root(z_eq, fence, tau_max, k, lo, mid, segs, st)
                    if not ok:
                        return SCAN_ROOT_FAILED, A_star, TURN_OK
                    return SCAN_FOUND, A_star, TURN_OK
            return SCAN_STILL_SHRINKING, lo, code
        g = z1 - z_eq - A
        if g > 0.0 and have_prev and prev_gap < 0.0:
            ok, A_star = _gap_root(z_eq, fence, tau_max, k, prev_A, A, segs, st)
            if not ok:
                return SCAN_ROOT_FAILED, A_star, TURN_OK
            return SCAN_FOUND, A_star, TURN_OK
        have_prev = True
        prev_A, prev_gap = A, g
    return SCAN_ONE_SIGN, grid[grid.shape[0] - 1], TURN_OK


@jit
def scan(z_eq, fence, grid, tau_max, k):
    """
    Scan the return map's gap over ``grid`` and bracket its first sign change (``orbits.slip_cycle_or_reason``).

    Returns ``(code, amplitude, turn_code)``: ``SCAN_FOUND`` with the cycle's amplitude, or why
    there is none (see the ``SCAN_*`` codes) with the amplitude and turn code the reason names.
    """
    segs = np.empty((1, SEGMENT_COLUMNS))
    st = np.empty(kr.STATE_SIZE)
    return _scan_from(z_eq, fence, grid, 0, False, 0.0, 0.0, tau_max, k, segs, st)


@jit
def slip_divergence(z, z_dot, k):
    """Return ``d(z'')/d(z_dot)`` of the slip field (``equilibria.slip_jacobian``'s ``[1, 1]``, bit for bit)."""
    V, zeta, alpha, n, d, mu_s, mu_k = k[0], k[1], k[2], k[3], k[8], k[9], k[10]
    q = z * z + 1.0
    mu = mu_k + (mu_s - mu_k) * math.exp(-d * abs(V - z_dot))
    dmu = d * (mu_s - mu_k) * math.exp(-d * (V - z_dot))
    R = contact_force(z, z_dot, zeta, alpha, n)
    dT_dzd = zeta * z * z / q
    dR_dzd = -zeta * z / q
    return -dT_dzd + dmu * R + mu * dR_dzd


@jit
def properties(z_eq, A, fence, tau_max, k, out, fd_multiplier=True):
    """
    Write the ``PROPERTY_NAMES`` of the cycle of amplitude ``A`` into ``out`` (``orbits._slip_cycle_properties``).

    Returns False when a root of the extremes did not converge (the Python path raises there).
    ``fd_multiplier`` False: ``floquet_multiplier`` NaN, its two finite-difference turns skipped
    (the other properties the same, to the bit).
    """
    return properties_and_polygon(z_eq, A, fence, tau_max, k, out, fd_multiplier, np.empty((0, 2)))


@jit
def properties_and_polygon(z_eq, A, fence, tau_max, k, out, fd_multiplier, shape):
    """
    ``properties``, and the cycle's ``polygon`` (``shape``: (points, 2); 0 rows: none) from the same turn.

    ``polygon(z_eq + A, ...)`` repeats exactly that turn (``z_max`` is ``z_eq + A``), so ``shape``
    is its result to the bit.
    """
    segs = np.empty((64, SEGMENT_COLUMNS))
    code, _end, period, v_max, m, segs = turn(z_eq + A, fence, tau_max, k, True, segs)
    _sample(code, period, m, segs, shape)
    delta = FD_STEP * kx.py_max(1.0, A) if A > 1e-3 else 1e-3 * A
    up = math.nan
    down = math.nan
    if fd_multiplier:
        up = _z1(z_eq + A + delta, fence, tau_max, k, segs)[1]
        down = _z1(z_eq + A - delta, fence, tau_max, k, segs)[1]
    ext = kx.new_extremes()
    st = np.empty(kr.STATE_SIZE)
    div = 0.0
    ok = True
    for j in range(m):
        seg = segs[j]
        if not kx.segment_extremes(seg, k[0], k[1], k[2], k[3], k[9], k[10], k[8], ext, st):
            ok = False
        t0, t1 = seg[0], seg[1]
        half = 0.5 * (t1 - t0)
        for i in range(5):
            zz, vv = dense_eval(seg, t0 + half * (_GAUSS_NODES[i] + 1.0))
            div += _GAUSS_WEIGHTS[i] * half * slip_divergence(zz, vv, k)
    centre = z_eq + A
    if math.isfinite(up) and math.isfinite(down):
        fm = (up - down) / (2.0 * delta)
    elif math.isfinite(up):
        fm = (up - centre) / delta
    elif math.isfinite(down):
        fm = (centre - down) / delta
    else:
        fm = math.nan
    out[0] = ext[0]
    out[1] = z_eq + A
    out[2] = ext[2]
    out[3] = kx.py_max(ext[3], v_max)
    out[4] = period
    out[5] = fm
    out[6] = math.exp(div)
    out[7] = z_eq
    out[8] = ext[4]
    return ok


@jit
def polygon(z_max, fence, tau_max, k, points):
    """Return the cycle through ``(z_max, 0)`` sampled at ``points`` equal times, shape (points, 2) (``orbits.cycle_polygon``)."""
    segs = np.empty((64, SEGMENT_COLUMNS))
    code, _end, period, _v_max, m, segs = turn(z_max, fence, tau_max, k, True, segs)
    out = np.empty((points, 2))
    _sample(code, period, m, segs, out)
    return out


@jit
def _sample(code, period, m, segs, out):
    # The turn's dense pieces segs[:m] at out.shape[0] equal times over its period (NaN unless TURN_OK).
    points = out.shape[0]
    if points == 0:
        return
    if code != TURN_OK:
        out[:] = math.nan
        return
    step = period / points
    j = 0
    for i in range(points):
        tau = i * step + 0.0
        # searchsorted(starts, tau, side="right") - 1, clipped to [0, m - 1]
        while j + 1 < m and segs[j + 1, 0] <= tau:
            j += 1
        zz, vv = dense_eval(segs[j], tau)
        out[i, 0] = zz
        out[i, 1] = vv


@jit
def polygons(z_maxs, fences, tau_max, ks, points):
    """Return ``polygon`` of each cycle ``z_maxs[i]`` (fence ``fences[i]``, field ``ks[i]``), shape (P, points, 2)."""
    P = z_maxs.shape[0]
    out = np.empty((P, points, 2))
    for i in range(P):
        shape = polygon(z_maxs[i], fences[i], tau_max, ks[i], points)
        for r in range(points):
            out[i, r, 0] = shape[r, 0]
            out[i, r, 1] = shape[r, 1]
    return out


@jit
def scan_near(z_eq, fence, hint, width, grid, tau_max, k):
    """
    ``scan``, started from a neighbouring parameter set's amplitude ``hint`` (a warm start for maps).

    ``hint``: the neighbour's cycle amplitude, or the amplitude up to which its turns still
    shrank (``SCAN_STILL_SHRINKING``). When the turn at ``hint*(1 - width)`` is valid and shrinks,
    the scan goes on from there: ``hint*(1 + width)``, then the grid's points above it, exactly as
    ``scan`` would after that turn (root find, or bisection to where the turns stop being
    slip-only). Otherwise, or with a NaN ``hint``, the whole ``scan`` runs. The amplitude agrees with
    ``scan``'s to its tolerances (Brent's 1e-13, the bisection's 1e-10 relative), not to the bit,
    and the warm start assumes no smaller cycle lies below the bracket.
    """
    segs = np.empty((1, SEGMENT_COLUMNS))
    st = np.empty(kr.STATE_SIZE)
    if math.isfinite(hint) and hint > 0.0:
        lo = hint * (1.0 - width)
        hi = hint * (1.0 + width)
        c_lo, z_lo = _z1(z_eq + lo, fence, tau_max, k, segs)
        g_lo = z_lo - z_eq - lo
        if c_lo == TURN_OK and g_lo < 0.0:
            j = 0
            while j < grid.shape[0] and grid[j] <= hi:
                j += 1
            rest = np.empty(grid.shape[0] - j + 1)
            rest[0] = hi
            rest[1:] = grid[j:]
            return _scan_from(z_eq, fence, rest, 0, True, lo, g_lo, tau_max, k, segs, st)
    return _scan_from(z_eq, fence, grid, 0, False, 0.0, 0.0, tau_max, k, segs, st)


@njit_parallel
def locate_many(ks, z_eq, fence, look, hints, width, runs, grid, tau_max, codes, amplitudes, turns, props, shapes,
                fd_multiplier=True):
    """
    ``scan_near`` and ``properties`` for many parameter sets in parallel: row ``i`` of each array.

    ``ks`` (N, K_SIZE), ``z_eq``/``fence``/``hints`` (N,), ``look`` (N,) bool (False: not a sink,
    ``SCAN_NOT_A_SINK``), ``grid`` the amplitudes scanned (shared). ``runs`` > 0: the rows are in
    map order, split into that many contiguous runs (parallel tasks), and in a run a row without
    a hint takes the previous row's amplitude (found, or still shrinking) as its hint; 0: no
    chaining, every row on its own. Outputs:
    ``codes``, ``amplitudes``, ``turns`` (N,), ``props`` (N, N_PROPERTIES; NaN unless found), ``shapes``.
    ``fd_multiplier`` False: no finite-difference ``floquet_multiplier`` (NaN; ``properties``).
    ``shapes`` (N, points, 2), points >= 0: each found cycle's ``polygon`` (from its properties' turn,
    ``properties_and_polygon``; NaN elsewhere).
    """
    N = ks.shape[0]
    if runs > 0:
        for r in prange(runs):
            prev = math.nan
            for i in range((N * r) // runs, (N * (r + 1)) // runs):
                h = hints[i] if math.isfinite(hints[i]) else prev
                prev = _locate_row(
                    i, ks, z_eq, fence, look, h, width, grid, tau_max, codes, amplitudes, turns, props, fd_multiplier,
                    shapes[i],
                )
    else:
        for i in prange(N):
            _locate_row(
                i, ks, z_eq, fence, look, hints[i], width, grid, tau_max, codes, amplitudes, turns, props, fd_multiplier,
                shapes[i],
            )


@jit
def _locate_row(i, ks, z_eq, fence, look, hint, width, grid, tau_max, codes, amplitudes, turns, props, fd_multiplier,
                shape):
    # One row of locate_many; returns the amplitude a next row may start from (NaN: none).
    props[i, :] = math.nan
    shape[:] = math.nan
    if not look[i]:
        codes[i] = SCAN_NOT_A_SINK
        amplitudes[i] = math.nan
        turns[i] = TURN_OK
        return math.nan
    code, A, tc = scan_near(z_eq[i], fence[i], hint, width, grid, tau_max, ks[i])
    codes[i] = code
    amplitudes[i] = A
    turns[i] = tc
    if code == SCAN_FOUND and not properties_and_polygon(z_eq[i], A, fence[i], tau_max, ks[i], props[i], fd_multiplier,
                                                         shape):
        codes[i] = SCAN_ROOT_FAILED
        turns[i] = TURN_OK
    if code == SCAN_FOUND or code == SCAN_STILL_SHRINKING:
        return A
    return math.nan
