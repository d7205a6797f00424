"""
Figures of the paper's reproduction: matplotlib only, from the data of ``paper`` and ``paper_global``.

Each ``plot_*`` function takes the data computed elsewhere and a path, draws one figure with
labelled axes and a legend, saves it as PNG and returns the path. No numerics here.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D

from bistable_sim.bag.paths import make_output_dir, save_figure_atomic

DPI = 90
ZETA_COLORS = {0.0: "tab:red", 0.01: "tab:blue", 0.05: "black"}
KIND_MARKERS = {
    "saddle": ("x", "black"),
    "spiral_source": ("P", "tab:red"),
    "node_source": ("P", "tab:orange"),
    "spiral_sink": ("o", "tab:green"),
    "node_sink": ("o", "tab:olive"),
    "center": ("D", "tab:gray"),
    "degenerate": ("D", "tab:gray"),
}
KIND_LABELS = {
    "saddle": "saddle",
    "spiral_source": "spiral source",
    "node_source": "node source",
    "spiral_sink": "spiral sink",
    "node_sink": "node sink",
    "center": "center",
    "degenerate": "degenerate",
}


def _save(fig: plt.Figure, path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    make_output_dir(path.parent)
    try:
        save_figure_atomic(fig, path, dpi=DPI)
    finally:
        plt.close(fig)
    return path


def plot_fig2(data: dict[str, dict[str, np.ndarray]], params: dict[str, float], path: str | os.PathLike[str]) -> Path:
    """Draw Fig. 2: equilibria versus ``V``, ``n`` and ``alpha`` (spirals solid, saddle dashed)."""
    fig, axes = plt.subplots(1, 3, figsize=(11.5, 3.8), constrained_layout=True)
    titles = {
        "V": f"(a) versus V (n = {params['n']:g}, alpha = {params['alpha']:g})",
        "n": f"(b) versus n (V = 0.5, alpha = {params['alpha']:g})",
        "alpha": f"(c) versus alpha (n = {params['n']:g}, V = 0.5)",
    }
    styles = {
        "left": ("tab:blue", "-", "left spiral"),
        "saddle": ("black", "--", "saddle"),
        "right": ("tab:red", "-", "right spiral"),
        "single": ("tab:purple", "-", "single spiral"),
    }
    for ax, (param, branches) in zip(axes, data.items(), strict=True):
        x = branches["values"]
        for name, (color, style, label) in styles.items():
            z = branches[name]
            if np.any(np.isfinite(z)):
                ax.plot(x, z, style, color=color, label=label)
        ax.set_xlabel(param)
        ax.set_ylabel("equilibrium position z")
        ax.set_title(titles[param], fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Fig. 2 counterpart: equilibria (zeta = {params['zeta']:g})", fontsize=10)
    return _save(fig, path)


def plot_fig3(V: np.ndarray, parts: dict[float, dict[str, np.ndarray]], hopf: dict[str, dict[str, Any]],
              path: str | os.PathLike[str]) -> Path:
    """
    Draw Fig. 3: the largest real part of each spiral's eigenvalues versus ``V`` per damping ratio.

    Panel (a) is the whole range, panel (b) zooms on the zero crossings (the Hopf speeds, thin
    vertical lines).
    """
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.2), constrained_layout=True)
    for ax in axes:
        for zeta, per in parts.items():
            color = ZETA_COLORS.get(zeta, "tab:gray")
            ax.plot(V, per["left"][:, 0], "-*", color=color, ms=6, markevery=8,
                    label=f"left spiral, zeta = {zeta:g}")
            ax.plot(V, per["right"][:, 0], "--o", color=color, ms=4, mfc="none", markevery=8,
                    label=f"right spiral, zeta = {zeta:g}")
            for name, V_h in hopf.get(f"{zeta:g}", {}).items():
                if V_h is not None and name in ("left", "right"):
                    ax.axvline(V_h, color=color, lw=0.6, alpha=0.7)
        ax.axhline(0.0, color="gray", lw=0.8)
        ax.set_xlabel("belt speed V")
        ax.set_ylabel("max Re(lambda) at the spiral")
        ax.grid(alpha=0.3)
    axes[0].set_title("(a) all speeds", fontsize=9)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[1].set_xlim(0.15, float(V[-1]))
    axes[1].set_ylim(-0.03, 0.06)
    hopf_lines = [Line2D([], [], color=ZETA_COLORS.get(zeta, "tab:gray"), lw=0.6,
                         label=f"Hopf speeds, zeta = {zeta:g}: "
                               + ", ".join(f"{name} {V_h:.4f}" for name, V_h in hopf.get(f"{zeta:g}", {}).items()
                                           if V_h is not None and name in ("left", "right")))
                  for zeta in parts if any(v is not None for v in hopf.get(f"{zeta:g}", {}).values())]
    if hopf_lines:
        axes[1].legend(handles=hopf_lines, fontsize=7, loc="upper right")
    axes[1].set_title("(b) near the zero crossings (thin vertical lines: Hopf speeds)", fontsize=9)
    fig.suptitle("Fig. 3 counterpart: real parts of the spirals' eigenvalues, alpha = 3, n = 1", fontsize=10)
    return _save(fig, path)


def plot_fig9(data: dict[str, Any], equilibria_z: Sequence[float], path: str | os.PathLike[str]) -> Path:
    """Draw Fig. 9: the stick-phase net forces versus ``z`` for several ``alpha`` (both sides)."""
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.0), constrained_layout=True)
    z = data["z"]
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, len(data["alphas"])))
    for i, alpha in enumerate(data["alphas"]):
        axes[0].plot(z, data["slip"][i], color=colors[i], label=f"alpha = {alpha:g}")
        axes[1].plot(z, data["overshoot"][i], color=colors[i], label=f"alpha = {alpha:g}")
    for ax, title in zip(
        axes,
        ("(a) F_net = F_req - mu_s R  (> 0: stick-to-slip)", "(b) -F_req - mu_s R  (> 0: overshoot)"),
        strict=True,
    ):
        ax.axhline(0.0, color="black", lw=1.5, ls="--")
        for zq in equilibria_z:
            ax.axvline(zq, color="gray", lw=0.6, ls=":")
        ax.set_xlabel("z (stuck: z_dot = V)")
        ax.set_ylabel("net force (units of k h)")
        ax.set_title(title, fontsize=9)
        ax.set_ylim(-3.0, 2.0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Fig. 9 counterpart: stick-phase net force, n = 1, zeta = 0.01, V = {data['V']:g}"
                 " (dotted: equilibria at alpha = 3)", fontsize=10)
    return _save(fig, path)


def _mark_equilibria(ax: plt.Axes, equilibria: Sequence[dict[str, Any]]) -> list[Line2D]:
    handles = []
    seen = set()
    for eq in equilibria:
        marker, color = KIND_MARKERS.get(eq["kind"], ("D", "gray"))
        ax.plot([eq["z"]], [0.0], marker=marker, color=color, ms=10, mew=2, ls="none", zorder=6)
        if eq["kind"] not in seen:
            seen.add(eq["kind"])
            handles.append(Line2D([], [], marker=marker, color=color, ms=8, mew=2, ls="none",
                                  label=KIND_LABELS.get(eq["kind"], eq["kind"])))
    return handles


def _zoom(ax: plt.Axes, data: dict[str, Any], cycle: dict[str, Any]) -> None:
    """Add an inset that magnifies a small unstable ``cycle`` with the trajectories near it."""
    cz, cv = np.asarray(cycle["z"]), np.asarray(cycle["z_dot"])
    pad_z, pad_v = 0.6 * np.ptp(cz), 0.6 * np.ptp(cv)
    inset = ax.inset_axes((0.57, 0.04, 0.27, 0.36))
    for tr in data["trajectories"]:
        inset.plot(tr["z"], tr["z_dot"], color="tab:gray", lw=0.5, alpha=0.7)
    inset.plot(cz, cv, color="tab:orange", lw=2.0)
    for eq in data["equilibria"]:
        marker, color = KIND_MARKERS.get(eq["kind"], ("D", "gray"))
        inset.plot([eq["z"]], [0.0], marker=marker, color=color, ms=5, ls="none")
    inset.set_xlim(cz.min() - pad_z, cz.max() + pad_z)
    inset.set_ylim(cv.min() - pad_v, cv.max() + pad_v)
    inset.set_title("zoom: unstable cycle", fontsize=7)
    inset.tick_params(labelsize=6)
    ax.indicate_inset_zoom(inset, edgecolor="gray")


def plot_portrait(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """
    Draw one phase portrait (Figs. 5-8): equilibria by kind, separatrices, trajectories, orbits.

    ``data`` is ``paper_global.phase_portrait``'s dict.
    """
    fig, ax = plt.subplots(figsize=(8.6, 4.8), constrained_layout=True)
    handles: list[Line2D] = []
    for k, tr in enumerate(data["trajectories"]):
        ax.plot(tr["z"], tr["z_dot"], color="tab:gray", lw=0.5, alpha=0.7)
        ax.plot([tr["z"][0]], [tr["z_dot"][0]], "k.", ms=7)
        if k == 0:
            handles.append(Line2D([], [], color="tab:gray", lw=0.8, marker=".", mfc="k", mec="k",
                                  label="trajectories (dot: start)"))
    for k, sep in enumerate(data["separatrices"]):
        ax.plot(sep["z"], sep["z_dot"], "--", color="tab:purple", lw=1.0)
        if k == 0:
            handles.append(Line2D([], [], color="tab:purple", ls="--", label="saddle separatrices"))
    orbit = data.get("orbit")
    if orbit is not None:
        ax.plot(orbit["z"], orbit["z_dot"], color="tab:blue", lw=2.0)
        handles.append(Line2D([], [], color="tab:blue", lw=2.0, label=f"stick-slip orbit (T = {orbit['period']:.3f})"))
    for k, cyc in enumerate(data["cycles"]):
        ax.plot(cyc["z"], cyc["z_dot"], color="tab:orange", lw=2.6)
        if k == 0:
            handles.append(Line2D([], [], color="tab:orange", lw=2.6, label="unstable limit cycle"))
    handles += _mark_equilibria(ax, data["equilibria"])
    V = data["params"]["V"]
    ax.axhline(V, color="tab:green", lw=0.8, ls=":")
    handles.append(Line2D([], [], color="tab:green", ls=":", label=f"belt speed V = {V:g}"))
    ax.set_xlim(*data["window"][0])
    ax.set_ylim(*data["window"][1])
    (z_lo, z_hi), _ = data["window"]
    small = [c for c in data["cycles"] if np.ptp(c["z"]) < 0.04 * (z_hi - z_lo)]
    if small:
        _zoom(ax, data, small[0])
    ax.set_xlabel("z = x/h")
    ax.set_ylabel("z_dot")
    p = data["params"]
    ax.set_title(f"{data['figure']} counterpart ({data['regime']}): V = {p['V']:g}, n = {p['n']:g}, "
                 f"alpha = {p['alpha']:g}, zeta = {p['zeta']:g}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, path)


def plot_fig10(branches: dict[str, dict[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Draw Fig. 10: the amplitude of the unstable slip cycles versus ``V`` for both spirals."""
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0), constrained_layout=True)
    for ax, name, letter in zip(axes, ("left", "right"), ("a", "b"), strict=True):
        br = branches.get(name)
        if br is not None and len(br["V"]):
            ax.plot(br["V"], br["amplitude"], "o-", ms=3, color="tab:orange", label="unstable cycle amplitude")
        if br is not None and br.get("hopf") is not None:
            ax.axvline(br["hopf"], color="black", ls="--", lw=0.8, label=f"Hopf V = {br['hopf']:.4f}")
        ax.set_xlabel("belt speed V")
        ax.set_ylabel("amplitude (z_max - z_min)/2")
        ax.set_title(f"({letter}) around the {name} spiral", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 10 counterpart: unstable limit cycles, zeta = 0.01, alpha = 3, n = 1", fontsize=10)
    return _save(fig, path)


def plot_basins(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Draw the basin map: the attractor reached from each start on a grid of ``(z, z_dot)``."""
    fig, ax = plt.subplots(figsize=(6.8, 4.8), constrained_layout=True)
    labels = list(data["labels"])
    codes = np.asarray(data["codes"])
    palette = ["tab:blue", "tab:orange", "tab:purple", "tab:red", "tab:gray", "tab:olive"]
    cmap = ListedColormap(palette[:max(len(labels), 1)])
    extent = (data["z"][0], data["z"][-1], data["z_dot"][0], data["z_dot"][-1])
    ax.imshow(codes, origin="lower", extent=extent, aspect="auto", cmap=cmap, vmin=-0.5,
              vmax=len(labels) - 0.5, interpolation="nearest")
    handles = []
    for code, label in enumerate(labels):
        share = float(np.mean(codes == code))
        if share > 0.0:
            handles.append(Line2D([], [], marker="s", ls="none", ms=9, color=cmap(code),
                                  label=f"{label} ({100 * share:.2f}%)"))
    handles += _mark_equilibria(ax, data["equilibria"])
    for cyc in data.get("cycles", []):
        ax.plot(cyc["z"], cyc["z_dot"], color="white", lw=1.2)
    ax.set_xlabel("initial z")
    ax.set_ylabel("initial z_dot")
    p = data["params"]
    ax.set_title(f"Basins of attraction, V = {p['V']:g}, n = {p['n']:g} (white: unstable cycles)", fontsize=9)
    ax.legend(handles=handles, fontsize=7, loc="lower left")
    return _save(fig, path)

