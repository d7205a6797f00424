"""
The stick exit windows of ``core.stick.exit_windows``, compiled with numba (``cache=True``).

All quantities are dimensionless. ``stick.exit_windows`` (pure Python, the test oracle) finds,
per exit function (``-R``, ``net_force_slip``, ``net_force_overshoot`` at ``z_dot = V``), the
intervals of ``z`` where it is positive: in ``theta = atan(z)`` each function times
``cos(theta)`` is a trigonometric polynomial ``g`` of degree <= 3; between consecutive critical
points of ``g`` it is monotone, so each sign change there is one zero (Brent in ``theta``, then
in ``z``), and a window between two zeros holds a maximum, so none is missed. The same steps
here, statement for statement (the same ``g``, the same nodes -pi/2, 0, pi/2 and critical angles,
the same two Brent searches with the same tolerances: ``core.kernel_roots``, which is
``roots.brentq`` operation for operation; the functions of ``z`` are ``core.field``'s, compiled),
except for how the critical angles are found, as numba has no ``np.fft``:

- the Fourier coefficients of ``g`` are written in closed form from ``(zeta*V, alpha, n, mu_s)``
  (``_fourier``; the oracle takes an FFT of 16 samples: the same numbers to ~1e-16);
- ``g'*(1+t^2)^3`` is a real polynomial of degree <= 6 in ``t = tan(theta/2)``, whose real
  roots in ``(-1, 1)`` are isolated through its derivatives and found by Brent
  (``_critical_angles``; the oracle takes ``np.roots`` of the polynomial in ``exp(i*theta)``,
  Newton-polished). No eigenvalue problem: ~10 us per parameter set instead of ~1.2 ms.

The critical angles only place the nodes between which the zeros are bracketed, so a window
edge moves by an ulp or two at most where its zero is well conditioned (mostly not at all), and
within the zero's own uncertainty (rounding of ``f`` over ``|f'|``) at a near-tangency
(``test/core/test_stick_windows.py`` compares with the oracle over many parameter sets).

Windows come as the kernel's arrays: ``starts``/``ends`` of shape ``(3, m)`` and ``counts (3,)``,
rows in ``hybrid._WINDOW_KEYS`` order (detachment, stick-to-slip, overshoot), zero-padded,
``m = max(1, most windows of one function)``; ``window_arrays_many`` does ``N`` parameter sets
in one call.
"""

from __future__ import annotations

import math

import numpy as np

from bistable_sim.core import kernel_roots as kr
from bistable_sim.core.kernel_field import contact_force, jit, net_force_overshoot, net_force_slip
from bistable_sim.core.params import Params

# Rows of the window arrays: ``hybrid._WINDOW_KEYS`` order, the kernel's ``_window_phase``.
DETACHMENT = 0
STICK_TO_SLIP = 1
OVERSHOOT = 2
KEYS = ("detachment", "stick_to_slip", "overshoot")

OK = 0
NOT_CONVERGED = 1  # a Brent search did not converge: ``stick.exit_windows`` raises RuntimeError

_DEGREE = 3  # stick._TRIG_DEGREE
_RTOL = 4.0 * float(np.finfo(float).eps)  # stick._RTOL
_MAXITER = 100  # roots.MAXITER
_HALF = 0.5 * math.pi
# Nodes per function: -pi/2, 0, pi/2 and the critical angles (the roots of a degree-6
# polynomial); hence at most MAX_NODES - 1 zeros and MAX_WINDOWS windows.
MAX_NODES = 3 + 2 * _DEGREE
MAX_WINDOWS = MAX_NODES // 2 + 1


@jit
def _theta_value(which, t, zv, alpha, n, mu_s):
    # stick._theta_functions: the exit function ``which`` times cos(theta), at theta = t.
    s = math.sin(t)
    c = math.cos(t)
    if which == DETACHMENT:
        return -(n - 1.0 + alpha * c - zv * s * c)
    force = zv * s * s * c + s - alpha * s * c
    contact = (n - 1.0) * c + alpha * c * c - zv * s * c * c
    if which == STICK_TO_SLIP:
        return force - mu_s * contact
    return -force - mu_s * contact


@jit
def _z_value(which, z, V, zeta, alpha, n, mu_s):
    # The exit function ``which`` of z (stick.exit_windows's ``in_z``).
    if which == DETACHMENT:
        return -contact_force(z, V, zeta, alpha, n)
    if which == STICK_TO_SLIP:
        return net_force_slip(z, V, zeta, alpha, n, mu_s)
    return net_force_overshoot(z, V, zeta, alpha, n, mu_s)


def _basis() -> np.ndarray:
    """
    Return ``B (2, 4, 7)``: ``(1+t^2)^3*cos(k*theta)`` and ``(1+t^2)^3*sin(k*theta)`` in ``t = tan(theta/2)``.

    Ascending powers of ``t``; ``cos(k*theta) + i*sin(k*theta) = (1+i*t)^(2k) / (1+t^2)^k``.
    """
    out = np.zeros((2, _DEGREE + 1, 2 * _DEGREE + 1))
    for k in range(_DEGREE + 1):
        power = np.array([1.0 + 0.0j])
        for _ in range(2 * k):
            power = np.convolve(power, [1.0, 1.0j])
        weight = np.array([1.0])
        for _ in range(_DEGREE - k):
            weight = np.convolve(weight, [1.0, 0.0, 1.0])
        full = np.convolve(weight, power)
        out[0, k, : full.size] = full.real
        out[1, k, : full.size] = full.imag
    return out


_BASIS = _basis()


@jit
def _fourier(which, zv, alpha, n, mu_s):
    """
    Return ``(a (4,), b (4,))``: ``g = a_0 + sum_k a_k*cos(k*theta) + b_k*sin(k*theta)``, ``k = 1..3``.

    With ``s^2*c = (c - cos 3t)/4``, ``s*c = sin 2t / 2``, ``c^2 = (1 + cos 2t)/2`` and
    ``s*c^2 = (s + sin 3t)/4``: ``cos*F_req = zv/4*cos t - zv/4*cos 3t + sin t - alpha/2*sin 2t``
    and ``cos*R = alpha/2 + (n-1)*cos t + alpha/2*cos 2t - zv/4*sin t - zv/4*sin 3t``.
    """
    a = np.zeros(_DEGREE + 1)
    b = np.zeros(_DEGREE + 1)
    if which == DETACHMENT:  # -(n - 1) - alpha*cos t + zv/2*sin 2t
        a[0] = -(n - 1.0)
        a[1] = -alpha
        b[2] = 0.5 * zv
    else:
        sign = 1.0 if which == STICK_TO_SLIP else -1.0  # +-cos*F_req - mu_s*cos*R
        a[0] = -mu_s * 0.5 * alpha
        a[1] = sign * 0.25 * zv - mu_s * (n - 1.0)
        b[1] = sign + mu_s * 0.25 * zv
        a[2] = -mu_s * 0.5 * alpha
        b[2] = -sign * 0.5 * alpha
        a[3] = -sign * 0.25 * zv
        b[3] = mu_s * 0.25 * zv
    return a, b


@jit
def _horner(coef, t):
    value = 0.0
    for i in range(coef.size - 1, -1, -1):
        value = value * t + coef[i]
    return value


@jit
def _critical_angles(which, zv, alpha, n, mu_s, out, start):
    """
    Write from ``out[start]`` on the angles in ``(-pi/2, pi/2)`` where ``g'`` changes sign (or is 0 at a node).

    Returns ``start`` plus how many.

    ``g'*(1+t^2)^3`` is a real polynomial ``P`` of degree <= 6 in ``t = tan(theta/2)``, ``|t| < 1``.
    Its real roots are isolated from the bottom up: each derivative ``P^(j)`` is monotone between
    consecutive roots of ``P^(j+1)``, so each sign change there is one root (Brent). Where ``g'``
    only touches 0, ``g`` stays monotone: such a point is not needed as a node.
    """
    a, b = _fourier(which, zv, alpha, n, mu_s)
    width = 2 * _DEGREE + 1
    chain = np.zeros((width, width))  # row j: the j-th derivative of P
    for k in range(1, _DEGREE + 1):
        for i in range(width):
            chain[0, i] += k * (b[k] * _BASIS[0, k, i] - a[k] * _BASIS[1, k, i])
    for j in range(1, width):
        for i in range(width - 1):
            chain[j, i] = (i + 1) * chain[j - 1, i + 1]
    top = -1
    for j in range(width):
        for i in range(width):
            if chain[j, i] != 0.0:
                top = j
    if top <= 0:  # P constant: g has no critical point
        return start
    st = np.zeros(kr.STATE_SIZE)
    roots = np.empty(width + 1)
    found = 0  # the roots of chain[top] (a nonzero constant): none
    nodes = np.empty(width + 2)
    values = np.empty(width + 2)
    for j in range(top - 1, -1, -1):
        nodes[0] = -1.0
        for i in range(found):
            nodes[i + 1] = roots[i]
        nodes[found + 1] = 1.0
        count = found + 2
        coef = chain[j]
        for i in range(count):
            values[i] = _horner(coef, nodes[i])
        found = 0
        for i in range(count - 1):
            if i > 0 and values[i] == 0.0:
                roots[found] = nodes[i]
                found += 1
            if values[i] * values[i + 1] < 0.0:
                status = kr.brent_start(st, nodes[i], values[i], nodes[i + 1], values[i + 1], 1e-17, _RTOL, _MAXITER)
                while status == kr.EVAL:
                    status = kr.brent_feed(st, _horner(coef, st[kr.X]))
                roots[found] = st[kr.X]
                found += 1
    count = start
    for i in range(found):
        t = 2.0 * math.atan(roots[i])
        if -_HALF < t < _HALF:
            out[count] = t
            count += 1
    return count


@jit
def _sort(x, count):
    # Sort x[:count] in place (insertion sort: at most MAX_NODES values; numba's np.sort takes
    # seconds to compile).
    for i in range(1, count):
        v = x[i]
        j = i - 1
        while j >= 0 and x[j] > v:
            x[j + 1] = x[j]
            j -= 1
        x[j + 1] = v


@jit
def _theta_root(st, which, ta, va, tb, vb, zv, alpha, n, mu_s):
    # brentq(g, ta, tb, xtol=1e-16, rtol=_RTOL): (converged, root).
    status = kr.brent_start(st, ta, va, tb, vb, 1e-16, _RTOL, _MAXITER)
    while status == kr.EVAL:
        status = kr.brent_feed(st, _theta_value(which, st[kr.X], zv, alpha, n, mu_s))
    return status == kr.DONE, st[kr.X]


@jit
def _refine_in_z(st, which, z, V, zeta, alpha, n, mu_s):
    # stick._refine_in_z: (converged, the zero of the function of z near z).
    delta = 1e-11 * max(1.0, abs(z))
    a = z - delta
    b = z + delta
    fa = _z_value(which, a, V, zeta, alpha, n, mu_s)
    fb = _z_value(which, b, V, zeta, alpha, n, mu_s)
    if fa == 0.0:
        return True, a
    if fb == 0.0:
        return True, b
    if fa * fb > 0.0:
        return True, z
    status = kr.brent_start(st, a, fa, b, fb, 1e-15, _RTOL, _MAXITER)
    while status == kr.EVAL:
        status = kr.brent_feed(st, _z_value(which, st[kr.X], V, zeta, alpha, n, mu_s))
    return status == kr.DONE, st[kr.X]


@jit
def _positive_windows(which, zeta, alpha, n, V, mu_s, starts, ends):
    """
    Write the windows where function ``which`` is positive into ``starts``/``ends``; return ``(status, count)``.

    ``stick._positive_windows``: nodes -pi/2, 0, pi/2 and the critical angles, sorted and
    distinct; each sign change between consecutive nodes (zero values dropped) is one zero.
    """
    zv = zeta * V
    nodes = np.empty(MAX_NODES)
    nodes[0] = -_HALF
    nodes[1] = 0.0
    nodes[2] = _HALF
    count = _critical_angles(which, zv, alpha, n, mu_s, nodes, 3)
    _sort(nodes, count)
    ts = np.empty(count)
    vs = np.empty(count)
    m = 0
    for i in range(count):
        t = nodes[i]
        if m > 0 and t == ts[m - 1]:
            continue
        if t == 0.0:
            t = 0.0  # the set {0.0, ...} of the oracle keeps +0.0
        v = _theta_value(which, t, zv, alpha, n, mu_s)
        ts[m] = t
        vs[m] = v
        m += 1
    p = 0
    for i in range(m):
        if vs[i] != 0.0:
            ts[p] = ts[i]
            vs[p] = vs[i]
            p += 1
    if p == 0:
        return OK, 0
    st = np.zeros(kr.STATE_SIZE)
    edges = np.empty(MAX_NODES + 1)
    edges[0] = -math.inf
    e = 1
    for i in range(p - 1):
        if (vs[i] > 0.0) != (vs[i + 1] > 0.0):
            ok, root = _theta_root(st, which, ts[i], vs[i], ts[i + 1], vs[i + 1], zv, alpha, n, mu_s)
            if not ok:
                return NOT_CONVERGED, 0
            ok, z = _refine_in_z(st, which, math.tan(root), V, zeta, alpha, n, mu_s)
            if not ok:
                return NOT_CONVERGED, 0
            edges[e] = z
            e += 1
    edges[e] = math.inf
    positive = vs[0] > 0.0
    windows = 0
    for i in range(e):
        a = edges[i]
        b = edges[i + 1]
        if positive and a < b:
            starts[windows] = a
            ends[windows] = b
            windows += 1
        positive = not positive
    return OK, windows


@jit
def _fill(zeta, alpha, n, V, mu_s, ws, we, wn):
    # All three functions of one parameter set into ws/we (3, MAX_WINDOWS), wn (3,); the status.
    for which in range(3):
        status, count = _positive_windows(which, zeta, alpha, n, V, mu_s, ws[which], we[which])
        if status != OK:
            return status
        wn[which] = count
    return OK


@jit
def windows_many(prms):
    """
    Return ``(status (N,), ws (N, 3, MAX_WINDOWS), we (N, 3, MAX_WINDOWS), wn (N, 3))`` for ``prms (N, >= 5)``.

    Columns of ``prms``: ``zeta, alpha, n, V, mu_s`` (the kernel's parameter vector; more
    columns, ``mu_k, d``, are ignored).
    """
    count = prms.shape[0]
    status = np.zeros(count, dtype=np.int64)
    ws = np.zeros((count, 3, MAX_WINDOWS))
    we = np.zeros((count, 3, MAX_WINDOWS))
    wn = np.zeros((count, 3), dtype=np.int64)
    for j in range(count):
        status[j] = _fill(prms[j, 0], prms[j, 1], prms[j, 2], prms[j, 3], prms[j, 4], ws[j], we[j], wn[j])
    return status, ws, we, wn


def _oracle_arrays(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # stick.exit_windows (raises as it does) as (starts (3, m), ends (3, m), counts (3,)).
    from bistable_sim.core.stick import exit_windows

    windows = exit_windows(params)
    m = max(1, *(len(windows[key]) for key in KEYS))
    ws = np.zeros((3, m))
    we = np.zeros((3, m))
    wn = np.zeros(3, dtype=np.int64)
    for k, key in enumerate(KEYS):
        for i, (a, b) in enumerate(windows[key]):
            ws[k, i] = a
            we[k, i] = b
        wn[k] = len(windows[key])
    return ws, we, wn


def window_arrays(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the stick exit windows of ``params`` as ``(starts (3, m), ends (3, m), counts (3,))``.

    The layout of ``hybrid._window_arrays`` (the kernel's): rows detachment, stick-to-slip,
    overshoot; ``m = max(1, most windows of one row)``, zero-padded. Compiled; where a Brent
    search does not converge the pure-Python ``stick.exit_windows`` decides (and raises).
    """
    status, ws, we, wn = windows_many(np.array([[params.zeta, params.alpha, params.n, params.V, params.mu_s]]))
    if status[0] != OK:
        return _oracle_arrays(params)
    m = max(1, int(wn.max()))
    return ws[0, :, :m].copy(), we[0, :, :m].copy(), wn[0]


def window_arrays_many(prms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the stick exit windows of ``N`` parameter sets: ``(starts (N, 3, m), ends (N, 3, m), counts (N, 3))``.

    ``prms (N, >= 5)``: rows ``zeta, alpha, n, V, mu_s[, mu_k, d]`` (``batch._Context.prm``),
    each a valid ``Params``. Row ``j`` equals ``window_arrays`` of that set, padded with zeros to
    ``m = max(1, most windows of one function over all sets)``.
    """
    prms = np.ascontiguousarray(prms, dtype=float)
    if prms.ndim != 2 or prms.shape[1] < 5:
        raise ValueError(f"prms must have shape (N, >= 5), got {prms.shape}")
    status, ws, we, wn = windows_many(prms)
    for j in np.flatnonzero(status != OK):
        zeta, alpha, n, V, mu_s = (float(x) for x in prms[j, :5])
        ows, owe, own = _oracle_arrays(Params(zeta=zeta, alpha=alpha, n=n, V=V, mu_s=mu_s, mu_k=0.0))
        ws[j] = 0.0
        we[j] = 0.0
        ws[j, :, : ows.shape[1]] = ows
        we[j, :, : owe.shape[1]] = owe
        wn[j] = own
    m = max(1, int(wn.max())) if len(wn) else 1
    return ws[:, :, :m].copy(), we[:, :, :m].copy(), wn


def exit_windows(params: Params) -> dict[str, list[tuple[float, float]]]:
    """Return ``stick.exit_windows(params)`` (the same dict of sorted intervals), computed compiled."""
    ws, we, wn = window_arrays(params)
    return {
        key: list(zip(ws[k, : wn[k]].tolist(), we[k, : wn[k]].tolist(), strict=True))
        for k, key in enumerate(KEYS)
    }
