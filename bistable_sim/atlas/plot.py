"""
Maps of an atlas: the regime map (categorical colours, legend), period and stick-fraction heat maps.

A 2-D slice is drawn: the atlas's grid axes minus those fixed with ``--at NAME=VALUE`` (nearest
grid value). ``V`` goes on the horizontal axis when it is one of the two. Overlaid where they fall
on the slice: the Hopf points of the spirals (``core.bifurcation.find_hopf``, what ``bistable_model
hopf`` prints) as a function of the other axis, and the folds in ``n``, ``alpha`` or ``V``
(``core.bifurcation.find_folds``, ``bistable_model fold``), and the paper's one-parameter cuts
(Figs. 2, 3, 10: ``paper_cuts``) as dashed lines where they lie on the slice.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim.analysis import paper
from bistable_sim.atlas import store as atlas_store
from bistable_sim.atlas.block import STARTS
from bistable_sim.atlas.errors import AtlasError
from bistable_sim.atlas.grid import parse_fixed
from bistable_sim.atlas.regimes import Regime
from bistable_sim.core import bifurcation
from bistable_sim.core.params import Params

OVERLAY_SAMPLES = 48
FIGURES = ("regime_map.png", "period_map.png", "stick_fraction_map.png")
_LABELS = {
    "V": "belt speed V", "n": "normal load n", "alpha": "pre-compression alpha", "zeta": "damping zeta",
    "mu_s": "static friction mu_s", "mu_k": "kinetic friction mu_k", "d": "Stribeck decay d",
}


def _slice(ds: Any, names: Sequence[str], at: Sequence[str]) -> tuple[Any, dict[str, float]]:
    chosen: dict[str, float] = {}
    for text in at:
        name, value = parse_fixed(text)
        if name not in names:
            raise AtlasError(f"--at {text!r}: {name!r} is not a grid axis of this atlas (axes: {', '.join(names)})")
        values = ds[name].values
        lo, hi = float(values.min()), float(values.max())
        if not lo <= value <= hi:
            raise AtlasError(f"--at {text!r}: {name} must be in the grid's range [{lo:g}, {hi:g}], got {value:g}")
        ds = ds.sel({name: value}, method="nearest")
        chosen[name] = float(ds[name].values)
    left = [n for n in names if n not in chosen]
    if len(left) > 2:
        raise AtlasError(
            f"the atlas has {len(left)} free grid axes ({', '.join(left)}); choose a 2-D slice with --at NAME=VALUE"
        )
    return ds, chosen


def overlay_points(
    base: Params, x: str, y: str | None, x_values: np.ndarray, y_values: np.ndarray
) -> list[tuple[float, float, str]]:
    """
    Return ``(x, y, label)`` of the Hopf points and folds on the (x, y) plane (``core.bifurcation``).

    For each axis that is ``V`` (Hopf points) or a fold parameter (``n``, ``alpha``, ``V``), the points
    are searched along that axis's range at up to ``OVERLAY_SAMPLES`` values of the other axis.
    """
    marks: list[tuple[float, float, str]] = []
    planes = [(x, y, x_values, y_values)] + ([(y, x, y_values, x_values)] if y is not None else [])
    for axis, other, values, other_values in planes:
        lo, hi = float(values.min()), float(values.max())
        samples = [None] if other is None else np.linspace(
            float(other_values.min()), float(other_values.max()), min(OVERLAY_SAMPLES, len(other_values))
        )
        for value in samples:
            p = base if value is None else base.replace(**{other: float(value)})
            found: list[tuple[float, str]] = []
            if axis == "V" and hi > max(lo, 0.01):
                found += [(h.V, f"Hopf ({h.equilibrium} spiral)")
                          for h in bifurcation.find_hopf(p, V_min=max(lo, 0.01), V_max=hi, samples=200)]
            if axis in bifurcation.FOLD_PARAMS:
                found += [(f.value, f"fold ({f.merging})") for f in bifurcation.find_folds(p, axis, low=lo, high=hi)]
            for where, label in found:
                on_other = 0.5 if value is None else float(value)
                marks.append((where, on_other, label) if axis == x else (on_other, where, label))
    return marks


def paper_cuts(base: Params, x: str, y: str | None, ranges: dict[str, tuple[float, float]]) -> list[tuple[str, float, str]]:
    """
    Return the paper's one-parameter cuts that lie on the (x, y) slice: ``(axis, value of the other, label)``.

    The cuts (``analysis.paper``): versus ``V`` at the paper's parameters (Figs. 2a, 3, 10), versus
    ``n`` and versus ``alpha`` at ``V = 0.5`` (Figs. 2b, 2c). A cut lies on the slice when it varies
    one of its axes, the other axis's range holds its value, and every other parameter of the slice
    equals the cut's.
    """
    if y is None:
        return []
    fold = paper.PAPER_PARAMS.replace(V=paper.FOLD_V)
    cuts = (("V", paper.PAPER_PARAMS, "Figs. 2a, 3, 10"), ("n", fold, "Fig. 2b"), ("alpha", fold, "Fig. 2c"))
    found = []
    for axis, params, label in cuts:
        if axis not in (x, y):
            continue
        other = y if axis == x else x
        value = getattr(params, other)
        lo, hi = ranges[other]
        same = all(
            math.isclose(getattr(base, name), getattr(params, name), rel_tol=1e-12, abs_tol=1e-12)
            for name in ("zeta", "alpha", "n", "V", "mu_s", "mu_k", "d") if name not in (x, y)
        )
        if same and lo <= value <= hi:
            found.append((axis, value, f"paper's cut ({label})"))
    return found


def _draw_cuts(ax: Any, cuts: list[tuple[str, float, str]], x: str) -> None:
    for (axis, value, label), style in zip(cuts, ("--", "-.", ":"), strict=False):
        draw = ax.axhline if axis == x else ax.axvline
        draw(value, color="black", linestyle=style, linewidth=1.0, label=label)


_MARKERS = {"Hopf (right spiral)": ("o", "black"), "Hopf (left spiral)": ("s", "dimgray"),
            "Hopf (single spiral)": ("D", "black")}


def _draw_overlays(ax: Any, marks: list[tuple[float, float, str]]) -> None:
    for label in sorted({m[2] for m in marks}):
        marker, colour = _MARKERS.get(label, ("x", "crimson"))
        xs = [m[0] for m in marks if m[2] == label]
        ys = [m[1] for m in marks if m[2] == label]
        ax.plot(xs, ys, marker=marker, color=colour, markersize=3.5, linestyle="none", label=label,
                markerfacecolor="none" if marker != "x" else colour)


def _mesh(ds: Any, x: str, y: str | None, data: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xs = ds[x].values
    ys = ds[y].values if y is not None else np.array([0.0, 1.0])
    if y is None:
        data = np.vstack([data, data])
    return xs, ys, data


def plot_atlas(path: Path, out: Path, *, at: Sequence[str] = (), start: str = "right") -> list[Path]:
    """Draw the regime, period and stick-fraction maps of the atlas at ``path`` into ``out``; return the files."""
    if not path.exists():
        raise AtlasError(f"{str(path)!r} does not exist")
    attrs = atlas_store.read_attrs(path)
    if start not in STARTS:
        raise AtlasError(f"--start must be one of {', '.join(STARTS)}, got {start!r}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    ds = atlas_store.open_atlas(path)
    spec, _attractors = atlas_store.spec_of(path)
    ds, chosen = _slice(ds, spec.names, at)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise AtlasError(f"cannot create the folder {str(out)!r}: {err.strerror}") from None
    free = [n for n in spec.names if n not in chosen]
    x = "V" if "V" in free else free[0]
    y = next((n for n in free if n != x), None)
    order = [d for d in (y, x) if d is not None]
    base = Params(**{**json.loads(attrs["params"]), **chosen, **{n: getattr(Params(), n) for n in free}})
    where = ", ".join(f"{k} = {v:g}" for k, v in {**json.loads(attrs["params"]), **chosen}.items()
                      if k not in ("omega", "h"))
    written: list[Path] = []

    regime = ds["regime"].transpose(*order).values
    members = list(Regime)
    colours = plt.get_cmap("tab20")(np.linspace(0, 1, 20))[: len(members)]
    cmap = ListedColormap(colours).with_extremes(bad="white")
    norm = BoundaryNorm(np.arange(len(members) + 1) - 0.5, len(members))
    fig, ax = plt.subplots(figsize=(8.4, 5.2), dpi=100)
    xs, ys, data = _mesh(ds, x, y, np.ma.masked_invalid(regime))
    ax.pcolormesh(xs, ys, np.ma.masked_invalid(data), cmap=cmap, norm=norm, shading="nearest")
    marks = overlay_points(base, x, y, ds[x].values, ds[y].values if y else np.array([0.0]))
    ranges = {n: (float(ds[n].values.min()), float(ds[n].values.max())) for n in free}
    cuts = paper_cuts(base, x, y, ranges)
    _draw_overlays(ax, marks)
    _draw_cuts(ax, cuts, x)
    present = sorted({int(v) for v in regime[np.isfinite(regime)].ravel()})
    handles = [Patch(color=colours[c], label=Regime.from_code(c).description) for c in present]
    if np.isnan(regime).any():
        handles.append(Patch(facecolor="white", edgecolor="gray", label="not computed yet"))
    mark_handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + mark_handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5, frameon=False)
    ax.set_xlim(xs.min(), xs.max())
    if y is not None:
        ax.set_ylim(ys.min(), ys.max())
        ax.set_ylabel(_LABELS[y])
    else:
        ax.set_yticks([])
    ax.set_xlabel(_LABELS[x])
    ax.set_title(f"Regimes\n{where}", fontsize=9)
    fig.tight_layout()
    written.append(out / FIGURES[0])
    fig.savefig(written[-1])
    plt.close(fig)

    for name, label, filename in (("period", "period of the attractor (tau)", FIGURES[1]),
                                  ("stick_fraction", "stick fraction", FIGURES[2])):
        values = ds[name].sel(start=start).transpose(*order).values
        fig, ax = plt.subplots(figsize=(7.4, 5.2), dpi=100)
        xs, ys, data = _mesh(ds, x, y, values)
        finite = data[np.isfinite(data)]
        mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(data), cmap="viridis", shading="nearest",
                             vmin=float(finite.min()) if finite.size else None,
                             vmax=float(finite.max()) if finite.size else None)
        fig.colorbar(mesh, ax=ax, label=f"{label}; blank: equilibrium or not computed")
        _draw_overlays(ax, marks)
        _draw_cuts(ax, cuts, x)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7.5)
        ax.set_xlim(xs.min(), xs.max())
        if y is not None:
            ax.set_ylim(ys.min(), ys.max())
            ax.set_ylabel(_LABELS[y])
        else:
            ax.set_yticks([])
        ax.set_xlabel(_LABELS[x])
        ax.set_title(f"{label.capitalize()} from the start '{start}'\n{where}", fontsize=9)
        fig.tight_layout()
        written.append(out / filename)
        fig.savefig(written[-1])
        plt.close(fig)
    return written
