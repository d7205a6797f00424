"""
The paper's cases and claims: its parameter sets, the statements it makes and the numbers it prints.

The one place where anything is copied from the paper's text: each quotation in
``PAPER_STATEMENTS`` and each number in ``PAPER_NUMBERS`` carries its section or figure. The
rest of ``bistable_sim.paper`` computes our counterparts (``local``, ``global_``), draws them
(``plots``) and sets them side by side (``summary``). All quantities are dimensionless.

The paper's simulations use ``zeta = 0.01``, ``alpha = 3``, ``n = 1`` (Section 5) and the belt
speeds ``V = 0.1, 0.33, 0.5`` (one per stability regime of the spirals); the single-equilibrium
case of Fig. 8 uses ``n = 3``.
"""

from __future__ import annotations

from dataclasses import dataclass

from bistable_sim.core.params import Params

PAPER_PARAMS = Params(zeta=0.01, alpha=3.0, n=1.0, V=0.1)
FIG3_ZETAS = (0.0, 0.01, 0.05)
FIG9_ALPHAS = (2.0, 2.5, 3.0, 3.5, 4.0)
FIG9_V = 0.5
# Belt speed of the paper's fold diagrams in n and alpha (Fig. 2b, 2c captions).
FOLD_V = 0.5


@dataclass(frozen=True)
class Case:
    """One of the paper's simulated parameter sets: a figure label, a regime name, ``n`` and ``V``."""

    key: str
    figure: str
    regime: str
    n: float
    V: float

    def params(self, base: Params = PAPER_PARAMS) -> Params:
        """Return ``base`` with this case's ``n`` and ``V``."""
        return base.replace(n=self.n, V=self.V)


CASES: tuple[Case, ...] = (
    Case("fig5", "Fig. 5", "source/source", 1.0, 0.1),
    Case("fig6", "Fig. 6", "source/sink", 1.0, 0.33),
    Case("fig7", "Fig. 7", "sink/sink", 1.0, 0.5),
    Case("fig8a", "Fig. 8a", "single source", 3.0, 0.1),
    Case("fig8b", "Fig. 8b", "single sink", 3.0, 0.5),
)

# The paper's statements that the summary sets against computed numbers (verbatim quotes).
PAPER_STATEMENTS: dict[str, str] = {
    "equilibria_count": (
        "Section 3 (Fig. 2a): \"the number of fixed points is independent of velocity, but their "
        "location may slightly change in the low range velocities\""
    ),
    "fold_n": "Section 3 (Fig. 2b, V = 0.5, alpha = 3): \"at n = 2.7, the saddle and the left spiral points vanish\"",
    "fold_alpha": (
        "Section 3 (Fig. 2c, n = 1, V = 0.5): \"In the range alpha < 2 there is just one spiral point, "
        "for larger alpha, one saddle (middle dashed line) and another spiral appear\""
    ),
    "hopf": (
        "Section 10: \"The Hopf-bifurcation occurred for the right spiral at V ~ 3.2, while the left "
        "one was still unstable (Figures 3 and 10). Increasing the belt velocity to V ~ 3.5, both "
        "spirals experienced Hopf-bifurcation.\""
    ),
    "hopf_order": (
        "Section 3 (Fig. 3): \"the spiral located on the right side (u1 > 0) became stable sooner "
        "than the one on the left\""
    ),
    "hopf_undamped": (
        "Section 3 (Fig. 3): \"Only for the undamped system (zeta = 0) the real part of the "
        "eigenvalues merged at Re[lambda] = 0\""
    ),
    "hopf_gap": (
        "Section 11: \"the disparity in velocity corresponding to the two bifurcations increased "
        "with an increase in damping ratio\""
    ),
    "regimes": (
        "Section 5: \"three different velocities, i.e., V = 0.1, 0.33 and 0.5, were chosen to "
        "observe Hopf-bifurcation\"; Section 3: (1) two spiral sources, (2) a source on the left "
        "and a sink on the right, (3) two spiral sinks"
    ),
    "fig8": (
        "Section 9 (Fig. 8, alpha = 3, n = 3): \"For relatively low belt velocity (V = 0.1) the "
        "system yielded a spiral source\"; \"for V = 0.5 ... the spiral source transformed to a "
        "spiral sink\""
    ),
    "bendixson": (
        "Section 6: \"since the divergence of the state vector in the vicinity of the equilibrium "
        "points was sign definite, i.e., ... = j22 < 0, the existence of any limit cycle for "
        "unstable spirals was ruled out\""
    ),
    "fnet": (
        "Section 10 (Fig. 9): \"For alpha <= 3, the curve just crossed the thick horizontal dashed "
        "line one time (F_net = 0) on the right-hand side of the right spiral\""
    ),
    "fig9_V": "Fig. 9 caption: \"n = 1, zeta = 0.01 and V = 5\"",
    "overshoot": (
        "Section 10: \"the onset of overshoot during the transient response, if occurs, is in the "
        "range of u1 in [mu_s, sqrt(alpha^2 - 1)] and u2 = V\"; \"the maximum friction force was "
        "always dominant in the range of possible overshoot (Figure 9). Consequently, the "
        "possibility of overshoot was ruled out\""
    ),
    "detachment": (
        "Section 4, eq. 18: \"detachment does not happen as long as the velocity of the oscillator "
        "is in the following range: |z_dot| <= 300\""
    ),
    "dominant": (
        "Section 10: \"no matter what the initial condition was, the oscillator was going to "
        "experience steady-state oscillation around the right-hand side equilibrium point\""
    ),
    "cycles_sizes": (
        "Section 8 (Fig. 7, V = 0.5): \"there were two unstable limit cycles ... each enclosing "
        "one of the spiral sinks, with the limit cycle on the right was slightly larger\""
    ),
    "fig10": (
        "Section 10 (Fig. 10): \"the amplitude of the both limit cycles decreased as the belt "
        "slowed down until the limit cycles vanished and the origins became unstable, i.e., "
        "Hopf-bifurcation happened\""
    ),
    "fig10_caption": "Fig. 10 caption: \"Evolution of the stable limit cycle around the (a) left spiral; (b) right spiral\"",
}

# Numbers the paper prints, each with where it prints them; compared with ours below.
PAPER_NUMBERS: dict[str, tuple[float, str]] = {
    "fold_n": (2.7, "Section 3, Fig. 2b"),
    "fold_alpha": (2.0, "Section 3, Fig. 2c"),
    "hopf_right": (3.2, "Section 10"),
    "hopf_left": (3.5, "Section 10"),
    "fig9_V": (5.0, "Fig. 9 caption"),
    "fig9_V_text": (0.5, "Section 10"),
    "detachment_speed": (300.0, "Section 4, eq. 18"),
}
# The paper prints these to one decimal, possibly truncated (2.77 printed as 2.7): agreement means
# within one unit of the last digit.
TEXT_PRECISION = 0.1
