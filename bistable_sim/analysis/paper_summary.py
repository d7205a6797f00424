"""
The paper's statements set against this package's numbers: comparison rows, discrepancies, Markdown.

``compare(results)`` reads the computed ``results`` (the dict that ``reproduce_paper`` writes to
``summary.json``: ``local`` from ``paper.local_summary`` and, when computed, ``orbits``,
``cycles``, ``cycle_branches``, ``trajectories`` and ``basins`` from ``paper_global``) and returns
one row per statement of ``paper.PAPER_STATEMENTS``: the quotation, our numbers as text, whether
they agree (decided here from the numbers, with the tolerance stated in the row) and the
figure that shows it. Rows that do not agree are the discrepancy list.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

from bistable_sim.analysis.paper import CASES, FIG3_ZETAS, PAPER_STATEMENTS
from bistable_sim.core.attractors import Attractor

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

Row = dict[str, Any]


def _row(topic: str, ours: str, agrees: bool, evidence: str, note: str = "") -> Row:
    return {"topic": topic, "paper": PAPER_STATEMENTS[topic], "ours": ours, "agrees": bool(agrees),
            "evidence": evidence, "note": note}


def _eq(results: dict[str, Any], key: str) -> dict[str, dict[str, Any]]:
    return {row["name"]: row for row in results["local"]["equilibria"][key]}


def _rows_local(results: dict[str, Any]) -> list[Row]:
    local = results["local"]
    rows: list[Row] = []

    lo, hi = local["equilibria_count_vs_V"]
    rows.append(_row("equilibria_count", f"{lo} to {hi} equilibria for V in [0.01, 1] (n = 1, alpha = 3)",
                     lo == hi, "fig2_equilibria.png (a)"))

    for topic, key, param in (("fold_n", "fold_n", "n"), ("fold_alpha", "fold_alpha", "alpha")):
        folds = local[key]
        paper_value = PAPER_NUMBERS[topic][0]
        if folds:
            f = folds[0]
            ok = abs(f["value"] - paper_value) < TEXT_PRECISION and f["merging"] == "left+saddle"
            ours = f"fold at {param} = {f['value']:.4f} (z = {f['z']:.4f}), {f['merging']} merge (V = 0.5)"
        else:
            ok, ours = False, f"no fold in {param}"
        rows.append(_row(topic, ours, ok, "fig2_equilibria.png (b, c)",
                         f"agreement: within {TEXT_PRECISION:g} of the printed {paper_value:g}"))

    hopf = local["hopf"]
    h = hopf["0.01"]
    right, left = h["right"], h["left"]
    p_right, p_left = PAPER_NUMBERS["hopf_right"][0], PAPER_NUMBERS["hopf_left"][0]
    ok = right is not None and left is not None and abs(right - p_right) < TEXT_PRECISION and abs(left - p_left) < TEXT_PRECISION
    ours = f"zeta = 0.01: right spiral V_H = {right:.4f}, left spiral V_H = {left:.4f}"
    note = (f"ratios paper/ours = {p_right / right:.2f} (right), {p_left / left:.2f} (left): the text's speeds "
            "are ten times ours, while the paper's own regimes V = 0.1, 0.33, 0.5 (Section 5, Figs. 5-7) "
            "bracket our Hopf speeds" if right and left else "")
    rows.append(_row("hopf", ours, ok, "fig3_eigenvalues.png, fig10_cycle_amplitude.png", note))

    order_ok = all(
        hopf[f"{z:g}"]["right"] is not None and hopf[f"{z:g}"]["left"] is not None
        and hopf[f"{z:g}"]["right"] < hopf[f"{z:g}"]["left"]
        for z in FIG3_ZETAS if z > 0.0
    )
    rows.append(_row("hopf_order", "; ".join(
        f"zeta = {z:g}: right {hopf[f'{z:g}']['right']:.4f} < left {hopf[f'{z:g}']['left']:.4f}"
        for z in FIG3_ZETAS if z > 0.0 and hopf[f"{z:g}"]["right"] is not None), order_ok, "fig3_eigenvalues.png"))

    undamped = hopf["0"]
    no_hopf = all(v is None for v in undamped.values())
    rows.append(_row("hopf_undamped",
                     "zeta = 0: no Hopf point for V in [0.01, 5]; max Re(lambda) at V = 5: "
                     f"{local['undamped_re_at_V5']:.2e}", no_hopf and local["undamped_re_at_V5"] >= 0.0,
                     "fig3_eigenvalues.png (b)", "Re(lambda) tends to 0 from above: the spirals stay sources"))

    gaps = {z: hopf[f"{z:g}"]["left"] - hopf[f"{z:g}"]["right"] for z in FIG3_ZETAS
            if z > 0.0 and hopf[f"{z:g}"]["left"] is not None and hopf[f"{z:g}"]["right"] is not None}
    zs = sorted(gaps)
    gap_ok = len(zs) >= 2 and all(gaps[a] < gaps[b] for a, b in itertools.pairwise(zs))
    rows.append(_row("hopf_gap", "; ".join(f"zeta = {z:g}: V_H(left) - V_H(right) = {gaps[z]:.5f}" for z in zs),
                     gap_ok, "fig3_eigenvalues.png",
                     f"the increase is {100 * (gaps[zs[-1]] / gaps[zs[0]] - 1):.1f}% from zeta = {zs[0]:g} "
                     f"to {zs[-1]:g}" if len(zs) >= 2 else ""))

    expected = {"fig5": ("spiral_source", "spiral_source"), "fig6": ("spiral_source", "spiral_sink"),
                "fig7": ("spiral_sink", "spiral_sink")}
    kinds = {key: (_eq(results, key)["left"]["kind"], _eq(results, key)["right"]["kind"]) for key in expected}
    rows.append(_row("regimes", "; ".join(f"V = {c.V:g}: left {kinds[c.key][0]}, right {kinds[c.key][1]}"
                                           for c in CASES if c.key in kinds),
                     kinds == expected, "fig5-7 portraits, fig3_eigenvalues.png"))

    single_a = _eq(results, "fig8a")["single"]
    single_b = _eq(results, "fig8b")["single"]
    lam = single_a["eigenvalues"]
    rows.append(_row("fig8", f"n = 3, V = 0.1: single {single_a['kind']} (eigenvalues {lam[0][0]:.4f}, "
                             f"{lam[1][0]:.4f}, imaginary parts {lam[0][1]:.1g}); V = 0.5: single {single_b['kind']}",
                     single_a["kind"] == "spiral_source" and single_b["kind"] == "spiral_sink",
                     "fig8a_portrait.png, fig8b_portrait.png",
                     "at V = 0.1 the eigenvalues are real: an unstable node, not a spiral"))

    traces = {name: _eq(results, "fig5")[name]["trace"] for name in ("left", "right")}
    rows.append(_row("bendixson", f"V = 0.1: divergence j22 = trace J = {traces['left']:.4f} (left), "
                                  f"{traces['right']:.4f} (right)",
                     all(t < 0.0 for t in traces.values()), "fig3_eigenvalues.png",
                     "the divergence is positive at the sources (that is what makes them sources); "
                     "Bendixson's argument needs only a fixed sign, so the conclusion stands"))

    fnet = local["fnet"]
    counts = {a: len(z["stick_to_slip"]) for a, z in fnet.items() if float(a) <= 3.0}
    extra = {a: z["stick_to_slip"] for a, z in fnet.items() if float(a) <= 3.0 and len(z["stick_to_slip"]) != 1}
    right_of_spiral = all(
        z["stick_to_slip"][-1] > _eq(results, "fig7")["right"]["z"] for a, z in fnet.items() if float(a) == 3.0
    )
    note = ""
    if extra:
        note = ("alpha = " + ", ".join(extra) + ": besides the crossing right of the right spiral, F_net touches "
                f"zero near z = {extra[next(iter(extra))][0]:.3f} (a window of width "
                f"{extra[next(iter(extra))][1] - extra[next(iter(extra))][0]:.4f}, max F_net there "
                f"{local['fnet_window_max']:.1e}): a near-tangency too small to see at the figure's scale")
    sims = results.get("trajectories")
    if extra and sims and "fig7" in sims:
        z_a, z_b = extra["3"][0], extra["3"][1]
        exits = [z for z in sims["fig7"]["stick_to_slip_z"] if z_a - 1e-9 <= z <= z_b + 1e-9]
        note += (f"; it matters: {len(exits)} stick phases of the V = 0.5 portrait trajectories end there "
                 f"(at z = {exits[0]:.4f}) and re-stick just after, before riding on to the right" if exits else "")
    rows.append(_row("fnet", "; ".join(f"alpha = {a}: {n} zero(s) of F_net" for a, n in counts.items())
                     + f" (V = 0.5); the last at z = {fnet['3']['stick_to_slip'][-1]:.4f} for alpha = 3",
                     all(n == 1 for n in counts.values()) and right_of_spiral, "fig9_net_force.png (a)", note))

    v5 = local["fnet_V5"]["stick_to_slip"]
    rows.append(_row("fig9_V", f"we plot V = {PAPER_NUMBERS['fig9_V_text'][0]:g} as in Section 10's text; at V = 5 "
                               f"F_net's zeros would be {', '.join(f'{z:.3f}' for z in v5)}",
                     PAPER_NUMBERS["fig9_V"][0] == PAPER_NUMBERS["fig9_V_text"][0], "fig9_net_force.png",
                     "the caption's V = 5 contradicts Section 10 (\"V = 0.5\") and the largest speed studied "
                     "(Section 4: V_max = 0.5): a slip of the text"))

    over = local["overshoot"]
    worst = max(over.values(), key=lambda o: o["value"])
    over_alpha = {a: z["overshoot"] for a, z in fnet.items() if any(0.0 < x for x in z["overshoot"])}
    note = (f"the margin is small ({worst['value']:.4f} at z = {worst['z']:.3f}); for alpha = "
            + ", ".join(over_alpha) + " the overshoot side crosses zero at z > 0: overshoot from stick becomes "
            "possible (Fig. 9b)") if over_alpha else f"margin {worst['value']:.4f}"
    sims = results.get("trajectories")
    sim_ok = True
    ours = ("max of -F_req - mu_s*R on [mu_s, sqrt(alpha^2-1)]: "
            + ", ".join(f"{k} {v['value']:.4f}" for k, v in over.items()))
    if sims:
        n_over = sum(t["overshoot_events"] for t in sims.values())
        where = sorted(z for t in sims.values() for z in t["overshoot_z"])
        sim_ok = n_over == 0
        ours += f"; overshoot events in the simulated trajectories: {n_over}"
        if where:
            zero = fnet["3"]["overshoot"]
            ours += (f", starting at z = {', '.join(f'{z:.3f}' for z in where)} (left of the overshoot-side zero "
                     f"z = {', '.join(f'{z:.3f}' for z in zero)} at alpha = 3, V = 0.5), outside the paper's range")
            note = ("overshoot is excluded on the paper's range (z > 0) but not on the far left: a slider released "
                    "at rest beyond the overshoot-side zero overshoots the belt in its transient (Fig. 7 portrait, "
                    "start left of the left spiral); Section 4's \"a slight overshoot might happen around the left "
                    "spiral\" admits it, the abstract's \"the occurrence of overshoot is impossible\" does not. "
                    + note)
    rows.append(_row("overshoot", ours, all(o["value"] < 0.0 for o in over.values()) and sim_ok,
                     "fig9_net_force.png (b)", note))
    return rows


def _rows_global(results: dict[str, Any]) -> list[Row]:
    rows: list[Row] = []
    sims = results.get("trajectories")
    orbits = results.get("orbits")
    if sims:
        min_R = min(t["min_contact_force"] for t in sims.values())
        max_v = max(t["max_abs_z_dot"] for t in sims.values())
        n_det = sum(t["detachment_events"] for t in sims.values())
        rows.append(_row("detachment", f"all simulated trajectories: min R = {min_R:.4f}, max |z_dot| = {max_v:.3f}, "
                                       f"detachment events {n_det}",
                         min_R > 0.0 and n_det == 0 and max_v < PAPER_NUMBERS["detachment_speed"][0],
                         "fig5-8 portraits", "R stays positive with a wide margin: detachment does not occur"))
    if orbits:
        parts, ok = [], True
        for case in CASES:
            orbit = orbits.get(case.key)
            if orbit is None:
                continue
            eqs = _eq(results, case.key)
            dominant = eqs.get("right", eqs.get("single"))
            around = orbit["attractor"] == Attractor.STICK_SLIP_ORBIT and orbit["z_min"] < dominant["z"] < orbit["z_max"]
            ok = ok and around
            parts.append(f"{case.key} (V = {case.V:g}, n = {case.n:g}): {orbit['attractor']} around z = "
                         f"{dominant['z']:.3f}" + ("" if around else " (NOT around the dominant spiral)"))
        if sims:
            ends = {k: t["ended"] for k, t in sims.items()}
            ok = ok and not any("stick-slip orbit (left)" in e for e in ends.values())
            parts.append("ends of the portrait trajectories: " + "; ".join(
                f"{k}: " + ", ".join(f"{v} x{n}" for v, n in sorted(e.items())) for k, e in ends.items()))
        basins = results.get("basins")
        note = ""
        if basins:
            note = "basin map V = 0.5: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in basins["shares"].items())
            at_rest = {k: v for k, v in basins["shares"].items() if k.startswith("sink")}
            if any(v > 0.0 for v in at_rest.values()):
                note += ("; taken literally (\"no matter what the initial condition\") the statement has exceptions: "
                         "starts inside the unstable cycles around the sinks come to rest there ("
                         + ", ".join(f"{k} {100 * v:.1f}% of the grid" for k, v in at_rest.items())
                         + "), as the paper's own Section 8 implies (unstable cycles enclosing the sinks)")
        rows.append(_row("dominant", "; ".join(parts), ok, "fig5-8 portraits, basins_V0.5.png", note))
    cycles = results.get("cycles")
    if cycles and "fig7" in cycles:
        c = cycles["fig7"]
        if c.get("left") and c.get("right"):
            al, ar = c["left"]["amplitude"], c["right"]["amplitude"]
            vl = c["left"]["z_dot_max"] - c["left"]["z_dot_min"]
            vr = c["right"]["z_dot_max"] - c["right"]["z_dot_min"]
            sl, sr = c["left"]["area"], c["right"]["area"]
            rows.append(_row("cycles_sizes", f"V = 0.5: enclosed area left {sl:.4f}, right {sr:.4f} (ratio {sr / sl:.3f}); "
                                             f"half z span left {al:.4f}, right {ar:.4f}; "
                                             f"z_dot span left {vl:.4f}, right {vr:.4f}",
                             sr > sl, "fig7_portrait.png, fig10_cycle_amplitude.png",
                             "larger judged by the enclosed area; the left cycle is wider in z, the right one "
                             "taller in z_dot" if (al > ar) != (vl > vr) else "larger judged by the enclosed area"))
    branches = results.get("cycle_branches")
    if branches:
        mono, parts = True, []
        for name, br in branches.items():
            amp = br["amplitude"]
            inc = all(b > a for a, b in itertools.pairwise(amp)) and len(amp) >= 2
            mono = mono and inc
            parts.append(f"{name}: from {amp[0]:.4f} at V = {br['V'][0]:.4f} to {amp[-1]:.4f} at V = {br['V'][-1]:.4f}"
                         f" (Hopf at {br['hopf']:.4f}, {'grows' if inc else 'not monotone'} with V)"
                         if amp else f"{name}: empty branch")
        rows.append(_row("fig10", "; ".join(parts), mono, "fig10_cycle_amplitude.png"))
        multipliers = [c[name]["floquet_multiplier"] for c in (cycles or {}).values() for name in c
                       if c.get(name) and c[name].get("floquet_multiplier") is not None]
        if multipliers:
            rows.append(_row("fig10_caption", "Floquet multipliers of the cycles: "
                                              + ", ".join(f"{m:.4f}" for m in multipliers),
                             all(m < 1.0 for m in multipliers), "fig10_cycle_amplitude.png",
                             "multipliers > 1: the cycles are unstable, as the paper's text says; the caption's "
                             "\"stable\" is a slip" if all(m > 1.0 for m in multipliers) else
                             "multipliers on both sides of 1: some cycles stable, some unstable"))
    return rows


def compare(results: dict[str, Any]) -> list[Row]:
    """Return the comparison rows (see the module docstring) for whatever ``results`` holds."""
    builders: list[Callable[[dict[str, Any]], list[Row]]] = [_rows_local, _rows_global]
    rows: list[Row] = []
    for build in builders:
        rows += build(results)
    return rows


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        return f"{value:.1e}" if 0.0 < abs(value) < 10.0 ** -digits else f"{value:.{digits}f}"
    return str(value)


def _cell(text: str) -> str:
    """Return ``text`` safe inside a Markdown table cell (pipes escaped)."""
    return text.replace("|", "\\|")


def summary_markdown(results: dict[str, Any], rows: list[Row]) -> str:
    """Return ``summary.md``: the numbers, then the paper-versus-package table and the discrepancies."""
    local = results["local"]
    out = ["# The paper reproduced by bistable_sim", "",
           "All numbers are dimensionless and computed by this package (`reproduce_paper`); the "
           "paper's statements are quoted with their section or figure. Parameters: "
           + ", ".join(f"{k} = {v:g}" for k, v in results["params"].items() if k not in ("omega", "h", "V"))
           + "; V (and n where stated) per case.", ""]
    out += ["## Equilibria", "", "| case | V | n | name | z | kind | Re(lambda) | Im(lambda) | R |",
            "|---|---|---|---|---|---|---|---|---|"]
    for case in CASES:
        for row in local["equilibria"][case.key]:
            lam = row["eigenvalues"][0]
            out.append(f"| {case.figure} | {case.V:g} | {case.n:g} | {row['name']} | {row['z']:.5f} | {row['kind']} | "
                       f"{lam[0]:+.5f} | {abs(lam[1]):.5f} | {row['contact_force']:.4f} |")
    out += ["", "## Bifurcations", "", "| quantity | ours | paper |", "|---|---|---|"]
    for key, label in (("fold_n", "fold in n (V = 0.5, alpha = 3)"), ("fold_alpha", "fold in alpha (V = 0.5, n = 1)")):
        for f in local[key]:
            out.append(f"| {label} | {f['value']:.6f} ({f['merging']}, z = {f['z']:.4f}) | "
                       f"{PAPER_NUMBERS[key][0]:g} ({PAPER_NUMBERS[key][1]}) |")
    for zeta, h in local["hopf"].items():
        for name in ("right", "left"):
            paper = (f"{PAPER_NUMBERS['hopf_' + name][0]:g} (Section 10)" if zeta == "0.01" else "Fig. 3 (no number)")
            out.append(f"| Hopf speed, {name} spiral, zeta = {zeta} | {_fmt(h[name], 6) if h[name] else 'none'} | {paper} |")
    orbits = results.get("orbits")
    if orbits:
        out += ["", "## Stick-slip orbits (the attractor from `find_attractor`'s default start near the right spiral)", "",
                "| case | regime | attractor | period | z range | amplitude | z_dot range | stick fraction | "
                "stick onset z | stick-to-slip z | min R | overshoot | Floquet multiplier |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for case in CASES:
            o = orbits.get(case.key)
            if o is None:
                continue
            out.append(f"| {case.figure} (V = {case.V:g}, n = {case.n:g}) | {case.regime} | {o['attractor']} | "
                       f"{_fmt(o['period'])} | [{_fmt(o['z_min'])}, {_fmt(o['z_max'])}] | {_fmt(o['amplitude'])} | "
                       f"[{_fmt(o['z_dot_min'])}, {_fmt(o['z_dot_max'])}] | {_fmt(o['stick_fraction'])} | "
                       f"{_fmt(o['stick_onset_z'])} | {_fmt(o['stick_to_slip_z'])} | {_fmt(o['min_contact_force'])} | "
                       f"{_fmt(o['overshoot'])} | {_fmt(o['floquet_multiplier'])} |")
        out += ["", "The paper gives no period, amplitude or stick fraction; it shows the orbits in Figs. 5-8."]
    cycles = results.get("cycles")
    if cycles:
        out += ["", "## Unstable limit cycles (slip only, around the sinks)", "",
                "| case | spiral | period | z range | amplitude | area | Floquet multiplier |",
                "|---|---|---|---|---|---|---|"]
        for case in CASES:
            for name, c in cycles.get(case.key, {}).items():
                if c is None:
                    continue
                out.append(f"| {case.figure} (V = {case.V:g}) | {name} | {_fmt(c['period'])} | "
                           f"[{_fmt(c['z_min'])}, {_fmt(c['z_max'])}] | {_fmt(c['amplitude'])} | "
                           f"{_fmt(c.get('area'))} | {_fmt(c.get('floquet_multiplier'))} |")
    branches = results.get("cycle_branches")
    if branches:
        out += ["", "## Unstable cycles versus V (Fig. 10)", "",
                "| spiral | Hopf V | last V with a slip-only cycle | amplitude there | why it ends |", "|---|---|---|---|---|"]
        for name, br in branches.items():
            amp = br["amplitude"][-1] if br["amplitude"] else None
            out.append(f"| {name} | {_fmt(br['hopf'])} | {_fmt(br['V_end'])} | {_fmt(amp)} | {_cell(br['end_reason'])} |")
    out += ["", "## Margins", "", "| quantity | ours | paper |", "|---|---|---|"]
    for key, o in local["overshoot"].items():
        out.append(f"| overshoot margin, max(-F_req - mu_s R) on [{o['low']:g}, {o['high']:.4f}], {key} | "
                   f"{o['value']:.5f} at z = {o['z']:.4f} | < 0 (Section 10) |")
    sims = results.get("trajectories")
    if sims:
        for key, t in sims.items():
            out.append(f"| detachment margin, min R along the {key} trajectories | {t['min_contact_force']:.4f} "
                       f"(max abs z_dot {t['max_abs_z_dot']:.3f}) | R > 0 for abs z_dot <= 300 (Section 4) |")
    out += ["", "## The paper's statements and ours", "", "| topic | paper | ours | agrees | evidence |",
            "|---|---|---|---|---|"]
    for row in rows:
        cells = [row["topic"], row["paper"], row["ours"], _fmt(row["agrees"]), row["evidence"]]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    out += ["", "## Discrepancies between the paper's text and the model", ""]
    bad = [row for row in rows if not row["agrees"]]
    if not bad:
        out.append("None found.")
    for i, row in enumerate(bad, 1):
        out.append(f"{i}. **{row['topic']}**: the paper: {row['paper']}. Ours: {row['ours']}. "
                   f"{row['note'] + '. ' if row['note'] else ''}Evidence: {row['evidence']}.")
    notes = [row for row in rows if row["agrees"] and row["note"]]
    if notes:
        out += ["", "## Notes on agreeing statements", ""]
        out += [f"- **{row['topic']}**: {row['note']}." for row in notes]
    return "\n".join(out) + "\n"


GALLERY = (
    ("fig2_equilibria.png", "Fig. 2: equilibria versus V, n and alpha (saddle dashed)"),
    ("fig3_eigenvalues.png", "Fig. 3: real parts of the spirals' eigenvalues versus V, zeta = 0, 0.01, 0.05"),
    ("fig5_portrait.png", "Fig. 5: V = 0.1, two spiral sources"),
    ("fig6_portrait.png", "Fig. 6: V = 0.33, left source, right sink in its unstable cycle"),
    ("fig7_portrait.png", "Fig. 7: V = 0.5, two sinks, each in an unstable cycle"),
    ("fig8a_portrait.png", "Fig. 8a: n = 3, V = 0.1, one (node) source"),
    ("fig8b_portrait.png", "Fig. 8b: n = 3, V = 0.5, one sink in its unstable cycle"),
    ("fig9_net_force.png", "Fig. 9: stick-phase net force versus z for several alpha"),
    ("fig10_cycle_amplitude.png", "Fig. 10: amplitude of the unstable cycles versus V"),
    ("basins_V0.5.png", "Basins of attraction at V = 0.5"),
)


def gallery_markdown(results: dict[str, Any], rows: list[Row], *, figure_dir: str = "docs/figures") -> str:
    """Return a short Markdown gallery of the figures with the key findings (numbers from ``results``)."""
    local = results["local"]
    h = local["hopf"]["0.01"]
    out = ["## Gallery: the paper reproduced", "",
           "Computed by `make paper` (`reproduce_paper`); the full side-by-side is `paper_out/summary.md`.", ""]
    cells = [f"![{caption}]({figure_dir}/{name})<br>{caption}" for name, caption in GALLERY]
    out += ["| | |", "|---|---|"]
    for i in range(0, len(cells), 2):
        pair = cells[i:i + 2] + [""] * (2 - len(cells[i:i + 2]))
        out.append(f"| {pair[0]} | {pair[1]} |")
    out += ["", "### What the package found", ""]
    p_right, p_left = PAPER_NUMBERS["hopf_right"][0], PAPER_NUMBERS["hopf_left"][0]
    out.append(f"- Hopf points (zeta = 0.01): right spiral V = {h['right']:.4f}, left V = {h['left']:.4f}; "
               f"the paper's Section 10 prints {p_right:g} and {p_left:g} ({p_right / h['right']:.1f} and "
               f"{p_left / h['left']:.1f} times ours), while its regimes V = 0.1, 0.33, 0.5 fit ours.")
    fn, fa = local["fold_n"], local["fold_alpha"]
    if fn and fa:
        out.append(f"- Folds at V = 0.5: n = {fn[0]['value']:.4f} (paper {PAPER_NUMBERS['fold_n'][0]:g}), "
                   f"alpha = {fa[0]['value']:.4f} (paper {PAPER_NUMBERS['fold_alpha'][0]:g}).")
    orbits = results.get("orbits") or {}
    if orbits:
        out.append("- Stick-slip orbit around the right spiral (from `find_attractor`'s default start): "
                   + "; ".join(f"V = {c.V:g}{', n = 3' if c.n != 1.0 else ''}: period {orbits[c.key]['period']:.3f}, "
                               f"stick fraction {orbits[c.key]['stick_fraction']:.3f}"
                               for c in CASES if c.key in orbits and orbits[c.key]["period"] is not None) + ".")
    cycles = (results.get("cycles") or {}).get("fig7") or {}
    if cycles.get("left") and cycles.get("right"):
        out.append(f"- Unstable cycles at V = 0.5: half z span {cycles['left']['amplitude']:.3f} (left), "
                   f"{cycles['right']['amplitude']:.3f} (right); Floquet multipliers "
                   f"{cycles['left']['floquet_multiplier']:.3f}, {cycles['right']['floquet_multiplier']:.3f}.")
    basins = results.get("basins")
    if basins:
        out.append("- Basins at V = 0.5: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in basins["shares"].items()) + ".")
    bad = [row["topic"] for row in rows if not row["agrees"]]
    out.append(f"- {len(bad)} discrepancies with the paper's text ({', '.join(bad)}): see `paper_out/summary.md`.")
    out += ["", "### How to run", "",
            "- `make paper`: all figures, `paper_out/summary.md` and `paper_out/summary.json`"
            + (f" ({results['wall_time_s']:.0f} s for the run that made these figures)." if "wall_time_s" in results else "."),
            "- `make demo`: the live version, the sim node driven through the three regimes, recorded and analysed "
            "(`demo_out/report/report.md`).", ""]
    return "\n".join(out)
