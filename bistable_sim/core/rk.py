"""
Scalar Dormand-Prince 8(5,3) Runge-Kutta steps with dense output, for a 2-D autonomous system.

The system is ``z' = v, v' = accel(z, v)``. Pure Python with plain floats: for a system of two
unknowns a hand-written step costs a few tens of microseconds, far less than the per-step
overhead of ``scipy.integrate.solve_ivp``. The coefficients, the error estimate (the combined
5th/3rd order estimator) and the 7th-order dense output are those of Hairer, Norsett and
Wanner, *Solving Ordinary Differential Equations I* (2nd ed., 1993), Section II.10 (code
DOP853), as tabulated in ``scipy/integrate/_ivp/dop853_coefficients.py`` (BSD licence).
"""

from __future__ import annotations

import math
from collections.abc import Callable

Accel = Callable[[float, float], float]

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0

_C = (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778)
_A = (
    (),
    ((0, 0.05260015195876773),),
    ((0, 0.0197250569845379), (1, 0.0591751709536137)),
    ((0, 0.02958758547680685), (2, 0.08876275643042054)),
    ((0, 0.2413651341592667), (2, -0.8845494793282861), (3, 0.924834003261792)),
    ((0, 0.037037037037037035), (3, 0.17082860872947386), (4, 0.12546768756682242)),
    ((0, 0.037109375), (3, 0.17025221101954405), (4, 0.06021653898045596), (5, -0.017578125)),
    ((0, 0.03709200011850479), (3, 0.17038392571223998), (4, 0.10726203044637328), (5, -0.015319437748624402), (6, 0.008273789163814023)),
    ((0, 0.6241109587160757), (3, -3.3608926294469414), (4, -0.868219346841726), (5, 27.59209969944671), (6, 20.154067550477894), (7, -43.48988418106996)),
    ((0, 0.47766253643826434), (3, -2.4881146199716677), (4, -0.590290826836843), (5, 21.230051448181193), (6, 15.279233632882423), (7, -33.28821096898486), (8, -0.020331201708508627)),
    ((0, -0.9371424300859873), (3, 5.186372428844064), (4, 1.0914373489967295), (5, -8.149787010746927), (6, -18.52006565999696), (7, 22.739487099350505), (8, 2.4936055526796523), (9, -3.0467644718982196)),
    ((0, 2.273310147516538), (3, -10.53449546673725), (4, -2.0008720582248625), (5, -17.9589318631188), (6, 27.94888452941996), (7, -2.8589982771350235), (8, -8.87285693353063), (9, 12.360567175794303), (10, 0.6433927460157636)),
    ((0, 0.054293734116568765), (5, 4.450312892752409), (6, 1.8915178993145003), (7, -5.801203960010585), (8, 0.3111643669578199), (9, -0.1521609496625161), (10, 0.20136540080403034), (11, 0.04471061572777259)),
    ((0, 0.056167502283047954), (6, 0.25350021021662483), (7, -0.2462390374708025), (8, -0.12419142326381637), (9, 0.15329179827876568), (10, 0.00820105229563469), (11, 0.007567897660545699), (12, -0.008298)),
    ((0, 0.03183464816350214), (5, 0.028300909672366776), (6, 0.053541988307438566), (7, -0.05492374857139099), (10, -0.00010834732869724932), (11, 0.0003825710908356584), (12, -0.00034046500868740456), (13, 0.1413124436746325)),
    ((0, -0.42889630158379194), (5, -4.697621415361164), (6, 7.683421196062599), (7, 4.06898981839711), (8, 0.3567271874552811), (12, -0.0013990241651590145), (13, 2.9475147891527724), (14, -9.15095847217987)),
)
_E3 = ((0, -0.18980075407240762), (5, 4.450312892752409), (6, 1.8915178993145003), (7, -5.801203960010585), (8, -0.4226823213237919), (9, -0.1521609496625161), (10, 0.20136540080403034), (11, 0.02265179219836082))
_E5 = ((0, 0.01312004499419488), (5, -1.2251564463762044), (6, -0.4957589496572502), (7, 1.6643771824549864), (8, -0.35032884874997366), (9, 0.3341791187130175), (10, 0.08192320648511571), (11, -0.022355307863886294))
_D = (
    ((0, -8.428938276109013), (5, 0.5667149535193777), (6, -3.0689499459498917), (7, 2.38466765651207), (8, 2.117034582445028), (9, -0.871391583777973), (10, 2.2404374302607883), (11, 0.6315787787694688), (12, -0.08899033645133331), (13, 18.148505520854727), (14, -9.194632392478356), (15, -4.436036387594894)),
    ((0, 10.427508642579134), (5, 242.28349177525817), (6, 165.20045171727028), (7, -374.5467547226902), (8, -22.113666853125306), (9, 7.733432668472264), (10, -30.674084731089398), (11, -9.332130526430229), (12, 15.697238121770845), (13, -31.139403219565178), (14, -9.35292435884448), (15, 35.81684148639408)),
    ((0, 19.985053242002433), (5, -387.0373087493518), (6, -189.17813819516758), (7, 527.8081592054236), (8, -11.57390253995963), (9, 6.8812326946963), (10, -1.0006050966910838), (11, 0.7777137798053443), (12, -2.778205752353508), (13, -60.19669523126412), (14, 84.32040550667716), (15, 11.99229113618279)),
    ((0, -25.69393346270375), (5, -154.18974869023643), (6, -231.5293791760455), (7, 357.6391179106141), (8, 93.40532418362432), (9, -37.45832313645163), (10, 104.0996495089623), (11, 29.8402934266605), (12, -43.53345659001114), (13, 96.32455395918828), (14, -39.17726167561544), (15, -149.72683625798564)),
)
_B = _A[12]


class RKStep:
    """
    One trial step of DOP853 from ``(z0, v0)`` over ``h``.

    ``z1, v1, a1`` are the solution and acceleration at the end, ``error`` the scaled error norm
    (the step is acceptable when it is <= 1), ``kz``/``kv`` the 13 stage derivatives kept for
    the dense output.
    """

    __slots__ = ("a0", "a1", "error", "h", "kv", "kz", "v0", "v1", "z0", "z1")

    def __init__(
        self, z0: float, v0: float, a0: float, h: float, z1: float, v1: float, a1: float,
        error: float, kz: list[float], kv: list[float],
    ) -> None:
        self.z0, self.v0, self.a0, self.h = z0, v0, a0, h
        self.z1, self.v1, self.a1 = z1, v1, a1
        self.error, self.kz, self.kv = error, kz, kv


def step(accel: Accel, z0: float, v0: float, a0: float, h: float, rtol: float, atol: float) -> RKStep:
    """Take one DOP853 step of size ``h`` from ``(z0, v0)`` with ``a0 = accel(z0, v0)``."""
    kz = [v0]
    kv = [a0]
    A = _A
    for i in range(1, 12):
        dz = 0.0
        dv = 0.0
        for j, a in A[i]:
            dz += a * kz[j]
            dv += a * kv[j]
        vi = v0 + h * dv
        kz.append(vi)
        kv.append(accel(z0 + h * dz, vi))
    dz = 0.0
    dv = 0.0
    for j, b in _B:
        dz += b * kz[j]
        dv += b * kv[j]
    z1 = z0 + h * dz
    v1 = v0 + h * dv
    a1 = accel(z1, v1)
    kz.append(v1)
    kv.append(a1)
    e5z = e5v = e3z = e3v = 0.0
    for j, e in _E5:
        e5z += e * kz[j]
        e5v += e * kv[j]
    for j, e in _E3:
        e3z += e * kz[j]
        e3v += e * kv[j]
    sz = atol + rtol * max(abs(z0), abs(z1))
    sv = atol + rtol * max(abs(v0), abs(v1))
    e5z /= sz
    e5v /= sv
    e3z /= sz
    e3v /= sv
    err5 = e5z * e5z + e5v * e5v
    err3 = e3z * e3z + e3v * e3v
    if err5 == 0.0 and err3 == 0.0:
        error = 0.0
    else:
        error = abs(h) * err5 / math.sqrt((err5 + 0.01 * err3) * 2.0)
    return RKStep(z0, v0, a0, h, z1, v1, a1, error, kz, kv)


def step_factor(error: float) -> float:
    """Return the factor by which to scale the step size after a step with this error norm."""
    if error == 0.0:
        return MAX_FACTOR
    return min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * error**ERROR_EXPONENT))


class Dense:
    """
    The 7th-order continuous extension of one accepted DOP853 step.

    ``__call__(tau)`` gives ``(z, v)`` at ``tau`` in ``[t0, t0 + h]``; exact (to rounding) at both
    ends. Costs three extra acceleration evaluations to build.
    """

    __slots__ = ("fv", "fz", "h", "t0", "v0", "z0")

    def __init__(self, accel: Accel, t0: float, s: RKStep) -> None:
        h = s.h
        kz = list(s.kz)
        kv = list(s.kv)
        z0, v0 = s.z0, s.v0
        for i in range(13, 16):
            dz = 0.0
            dv = 0.0
            for j, a in _A[i]:
                dz += a * kz[j]
                dv += a * kv[j]
            vi = v0 + h * dv
            kz.append(vi)
            kv.append(accel(z0 + h * dz, vi))
        ddz = s.z1 - z0
        ddv = s.v1 - v0
        fz = [ddz, h * s.v0 - ddz, 2.0 * ddz - h * (s.v1 + s.v0)]
        fv = [ddv, h * s.a0 - ddv, 2.0 * ddv - h * (s.a1 + s.a0)]
        for row in _D:
            cz = 0.0
            cv = 0.0
            for j, d in row:
                cz += d * kz[j]
                cv += d * kv[j]
            fz.append(h * cz)
            fv.append(h * cv)
        self.t0, self.h, self.z0, self.v0 = t0, h, z0, v0
        self.fz = fz[::-1]
        self.fv = fv[::-1]

    def __call__(self, tau: float) -> tuple[float, float]:
        """Return ``(z, v)`` at ``tau`` (inside the step)."""
        x = (tau - self.t0) / self.h
        y = 1.0 - x
        z = 0.0
        v = 0.0
        for i in range(7):
            z += self.fz[i]
            v += self.fv[i]
            if i % 2 == 0:
                z *= x
                v *= x
            else:
                z *= y
                v *= y
        return self.z0 + z, self.v0 + v
