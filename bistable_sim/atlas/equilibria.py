"""
Equilibria of the slip phase for a whole block of parameter points at once (numpy, no loop per point).

The same mathematics as ``core.equilibria`` (the paper's eq. 7, ``g(z) = -s*z + mu0*(n - s)``,
``s = 1 - alpha/sqrt(z^2+1)``, ``mu0 = mu(V)``), written over arrays: the critical points of ``g``
are the zeros of the convex ``h(z) = (z^2+1)^(3/2) - alpha*(1 - mu0*z)``, ``g`` is monotone between
them, and each monotone piece with a sign change holds one root. Zeros are located by bisection
run to the last bit (every bracket halves until its ends are neighbouring floats), so the result
does not depend on a tolerance; it agrees with ``core.equilibria.find_equilibria`` to a few ulps
(a test checks it). Written here rather than in ``core`` because the core belongs to another
issue; it could move there.

Slots: three roots are ``left``, ``saddle``, ``right``. A single root goes to the slot of the
branch it continues: ``right`` if it lies right of both critical points, ``left`` if left of both;
with no critical points (``g`` monotone) by its sign (``z >= 0``: ``right``). Exactly at a fold (two
roots) they are ``left`` and ``right``, as in ``core.equilibria.label_equilibria``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bistable_sim.core.equilibria import EQUILIBRIUM_KINDS

SLOTS = ("left", "saddle", "right")
# Integer codes of the equilibrium kinds in the store (CF flag_values); -1 (the fill) = no equilibrium.
KIND_CODES = {kind: code for code, kind in enumerate(EQUILIBRIUM_KINDS)}
_BISECTIONS = 1100  # more than enough to reach adjacent floats from any finite bracket


def kind_flag_attributes() -> dict[str, object]:
    """CF ``flag_values`` / ``flag_meanings`` of ``KIND_CODES``."""
    return {"flag_values": list(KIND_CODES.values()), "flag_meanings": " ".join(KIND_CODES)}


@dataclass(frozen=True)
class BlockEquilibria:
    """
    Equilibria of ``k`` parameter points; arrays have shape (k, 3) over ``SLOTS`` (NaN / -1 if absent).

    ``eig_real``/``eig_imag``: the eigenvalue with the larger real part (then imaginary part).
    """

    count: np.ndarray  # (k,) int8
    z: np.ndarray
    kind: np.ndarray  # int8 codes of KIND_CODES, -1 where absent
    trace: np.ndarray
    det: np.ndarray
    eig_real: np.ndarray
    eig_imag: np.ndarray
    contact_force: np.ndarray


def _bisect(f, a: np.ndarray, b: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Return a zero of ``f`` in ``[a, b]`` where ``active`` (``f(a)``, ``f(b)`` of opposite signs); NaN elsewhere."""
    a, b = a.copy(), b.copy()
    fa = f(a)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (a + b)
        moving = active & (mid != a) & (mid != b)
        if not moving.any():
            break
        fm = f(mid)
        same = np.sign(fm) == np.sign(fa)
        a = np.where(moving & same, mid, a)
        fa = np.where(moving & same, fm, fa)
        b = np.where(moving & ~same, mid, b)
    root = np.where(np.abs(f(a)) <= np.abs(f(b)), a, b)
    exact = active & (f(a) == 0.0)
    root = np.where(exact, a, root)
    return np.where(active, root, np.nan)


def find_block_equilibria(
    zeta: np.ndarray,
    alpha: np.ndarray,
    n: np.ndarray,
    V: np.ndarray,
    mu_s: np.ndarray,
    mu_k: np.ndarray,
    d: np.ndarray,
) -> BlockEquilibria:
    """Return the equilibria, kinds and eigenvalues of each point (all inputs shape (k,), validated)."""
    zeta, alpha, n, V, mu_s, mu_k, d = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (zeta, alpha, n, V, mu_s, mu_k, d))
    )
    k = alpha.shape[0]
    mu0 = mu_k + (mu_s - mu_k) * np.exp(-d * np.abs(V))

    def h(z: np.ndarray) -> np.ndarray:
        return (z * z + 1.0) ** 1.5 - alpha * (1.0 - mu0 * z)

    def g(z: np.ndarray) -> np.ndarray:
        s = 1.0 - alpha / np.sqrt(z * z + 1.0)
        return -s * z + mu0 * (n - s)

    c = alpha * mu0 / 3.0
    z_hmin = -np.sqrt(2.0 * c * c / (1.0 + np.sqrt(1.0 + 4.0 * c * c)))
    has_crit = h(z_hmin) < 0.0
    crit = []
    for direction in (-1.0, 1.0):
        step = np.ones(k)
        far = z_hmin + direction * step
        grow = has_crit & (h(far) <= 0.0)
        while grow.any():
            step = np.where(grow, 2.0 * step, step)
            far = z_hmin + direction * step
            grow = has_crit & (h(far) <= 0.0)
        lo, hi = np.minimum(z_hmin, far), np.maximum(z_hmin, far)
        crit.append(_bisect(h, lo, hi, has_crit))
    c1, c2 = crit
    bound = alpha + mu0 * (n + 1.0) + 1.0
    # Pieces: [-B, c1], [c1, c2], [c2, B] with critical points, else [-B, B] (as the middle piece).
    lows = [np.where(has_crit, -bound, np.nan), np.where(has_crit, c1, -bound), np.where(has_crit, c2, np.nan)]
    highs = [np.where(has_crit, c1, np.nan), np.where(has_crit, c2, bound), np.where(has_crit, bound, np.nan)]
    roots = np.full((k, 3), np.nan)
    for j in range(3):
        a, b = lows[j], highs[j]
        ok = np.isfinite(a) & np.isfinite(b)
        ga, gb = np.where(ok, g(np.where(ok, a, 0.0)), 0.0), np.where(ok, g(np.where(ok, b, 0.0)), 0.0)
        active = ok & (ga * gb < 0.0)
        roots[:, j] = _bisect(g, np.where(ok, a, 0.0), np.where(ok, b, 0.0), active)
    # A critical point that is itself a root (exactly at a fold).
    for j, cp in ((0, c1), (2, c2)):
        on = has_crit & (g(np.where(has_crit, cp, 0.0)) == 0.0) & np.isnan(roots[:, j])
        roots[:, j] = np.where(on, cp, roots[:, j])
    found = np.isfinite(roots)
    count = found.sum(axis=1).astype(np.int8)
    z = np.full((k, 3), np.nan)
    ordered = np.sort(roots, axis=1)  # NaN last
    three = count == 3
    z[three] = ordered[three]
    two = count == 2
    z[two, 0], z[two, 2] = ordered[two, 0], ordered[two, 1]
    one = count == 1
    single = ordered[:, 0]
    right = np.where(has_crit, single > c2, single >= 0.0)
    z[one & right, 2] = single[one & right]
    z[one & ~right, 0] = single[one & ~right]

    present = np.isfinite(z)
    zz = np.where(present, z, 0.0)
    aa, zt, nn = alpha[:, None], zeta[:, None], n[:, None]
    q = zz * zz + 1.0
    r = np.sqrt(q)
    s = 1.0 - aa / r
    ds = aa * zz / (q * r)
    mu = mu0[:, None]
    dmu = (d * (mu_s - mu_k) * np.exp(-d * V))[:, None]
    R = nn - s
    j21 = -(s + ds * zz) + mu * (-ds)
    j22 = -(zt * zz * zz / q) + dmu * R + mu * (-zt * zz / q)
    trace = j22
    det = -j21
    kind = np.full((k, 3), -1, dtype=np.int8)
    spiral = trace * trace < 4.0 * det
    codes = np.select(
        [det < 0.0, det == 0.0, spiral & (trace == 0.0), spiral & (trace > 0.0), spiral,
         trace > 0.0],
        [KIND_CODES["saddle"], KIND_CODES["degenerate"], KIND_CODES["center"], KIND_CODES["spiral_source"],
         KIND_CODES["spiral_sink"], KIND_CODES["node_source"]],
        KIND_CODES["node_sink"],
    )
    kind[present] = codes[present]
    disc = trace * trace / 4.0 - det
    root = np.sqrt(np.abs(disc))
    eig_real = np.where(disc >= 0.0, trace / 2.0 + root, trace / 2.0)
    eig_imag = np.where(disc >= 0.0, 0.0, root)
    nan = ~present
    for arr in (trace, det, eig_real, eig_imag, R):
        arr[nan] = np.nan
    return BlockEquilibria(count, z, kind, trace, det, eig_real, eig_imag, R)
