"""Heat maps of the envelope map (:mod:`fwctl.studies.envelope_map`, ``fwctl envelope --plot``).

Not :mod:`fwctl.design.envelope` (the controllers' limits). One figure per quantity (:data:`QUANTITIES`):
trim feasibility (which limit stops the trim), throttle, and the short-period, Dutch-roll and CAP levels. The
horizontal axis is the airspeed; the vertical one the altitude (one panel per flight-path angle) when the map has
several altitudes, else the flight-path angle. Infeasible cells are hatched; the level-flight stall and top speeds
per altitude are drawn over altitude maps.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle
from numpy.typing import NDArray

from fwctl.plotting.figure import figure_or_new, save_figure

if TYPE_CHECKING:
    from fwctl.studies.envelope_map import EnvelopeMap, MapPoint

__all__ = ["QUANTITIES", "plot_envelope_map", "save_envelope_figures"]

#: The quantities a figure shows, by name: (title, file stem).
QUANTITIES: dict[str, tuple[str, str]] = {
    "feasibility": ("trim feasibility (the limit a trim exceeds)", "feasibility"),
    "throttle": ("trim throttle [%]", "throttle"),
    "short_period": ("short-period level (MIL-F-8785C damping)", "short_period_level"),
    "dutch_roll": ("Dutch-roll level (MIL-F-8785C)", "dutch_roll_level"),
    "cap": ("CAP level (MIL-STD-1797A)", "cap_level"),
}
#: Feasibility classes: (label, colour), in the order of their codes 0, 1, ...
_FEASIBILITY = (
    ("feasible", "#4caf50"),
    ("alpha > alpha_max", "#ff9800"),
    ("elevator limit", "#9c27b0"),
    ("full throttle", "#e53935"),
    ("idle throttle", "#1e88e5"),
    ("aileron / rudder limit", "#795548"),
    ("no trim (not converged)", "#424242"),
)
_LEVEL_COLOURS = ("#4caf50", "#ffeb3b", "#ff9800", "#e53935")  # levels 1, 2, 3, 4


def _feasibility_code(p: MapPoint, delta_t_min: float) -> int:
    ex = p.limits_exceeded
    if p.feasible:
        return 0
    if p.delta_t is None:
        return 6
    for key, code in (("alpha", 1), ("delta_e", 2)):
        if key in ex:
            return code
    if "delta_t" in ex:
        return 4 if p.delta_t < delta_t_min else 3
    return 5


def _edges(c: NDArray[np.float64], half: float) -> NDArray[np.float64]:
    """Cell edges around centres ``c`` (midpoints; +-``half`` for a single centre)."""
    if len(c) == 1:
        return np.array([c[0] - half, c[0] + half])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def _value(q: str, p: MapPoint, delta_t_min: float) -> float:
    if q == "feasibility":
        return float(_feasibility_code(p, delta_t_min))
    if q == "throttle":
        return math.nan if p.delta_t is None else 100.0 * p.delta_t
    if q == "cap":
        return math.nan if p.cap_level is None else float(p.cap_level)
    m = p.modes.get(q)
    return math.nan if m is None else float(m.level)


def plot_envelope_map(emap: EnvelopeMap, quantity: str, fig: Figure | None = None) -> Figure:
    """One heat map of the envelope map.

    Parameters
    ----------
    emap : EnvelopeMap
        :func:`fwctl.studies.envelope_map.envelope_map`'s result.
    quantity : str
        One of :data:`QUANTITIES`.
    fig : Figure, optional
        Figure to draw into (one axes per panel are added); default a new figure sized to the grid.

    Returns
    -------
    Figure
        The figure.
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; valid: {', '.join(QUANTITIES)}")
    va = np.asarray(emap.va, dtype=float)
    alts = np.asarray(emap.altitude, dtype=float)
    gams = np.degrees(np.asarray(emap.gamma, dtype=float))
    by_alt = len(alts) > 1
    delta_t_min = emap.throttle_range[0]
    vals = emap.grid(lambda p: _value(quantity, p, delta_t_min))  # (n_alt, n_gamma, n_va)
    feas = emap.grid(lambda p: 1.0 if p.feasible else 0.0)
    panels = list(range(len(gams))) if by_alt else [None]
    ncols = min(len(panels), 3)
    nrows = math.ceil(len(panels) / ncols)
    fig = figure_or_new(fig, (max(7.0, 0.55 * len(va) * ncols + 2.5), 1.2 + nrows * max(3.0, 0.45 * len(alts) + 1.5)
                              if by_alt else max(3.2, 0.45 * len(gams) + 2.0)))  # fmt: skip
    fig.set_layout_engine("constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    xe = _edges(va, 0.5)
    if by_alt:
        ye, yc, ylabel = _edges(alts, 50.0), alts, "altitude h [m]"
    else:
        ye, yc, ylabel = _edges(gams, 0.5), gams, "flight-path angle gamma [deg]"
    if quantity == "feasibility":
        cmap = ListedColormap([c for _, c in _FEASIBILITY])
        norm = BoundaryNorm(np.arange(len(_FEASIBILITY) + 1) - 0.5, cmap.N)
    elif quantity == "throttle":
        cmap, norm = "viridis", None
    else:
        cmap = ListedColormap(list(_LEVEL_COLOURS))
        norm = BoundaryNorm([0.5, 1.5, 2.5, 3.5, 4.5], cmap.N)
    mesh: Any = None
    for k, ax in enumerate(axes):
        if k >= len(panels):
            ax.set_visible(False)
            continue
        j = panels[k]
        Z = vals[:, j, :] if by_alt else vals[0, :, :]
        F = feas[:, j, :] if by_alt else feas[0, :, :]
        ax.set_facecolor("#e0e0e0")
        if quantity == "throttle":  # the actuator's range; an infeasible trim's throttle beyond it saturates
            lo_t, hi_t = 100.0 * emap.throttle_range[0], 100.0 * emap.throttle_range[1]
            mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(Z), cmap=cmap, shading="flat", vmin=lo_t, vmax=hi_t)
        else:
            mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(Z), cmap=cmap, norm=norm, shading="flat")
        for r in range(Z.shape[0]):
            for c in range(Z.shape[1]):
                if F[r, c] < 0.5 and quantity != "feasibility":
                    ax.add_patch(Rectangle((xe[c], ye[r]), xe[c + 1] - xe[c], ye[r + 1] - ye[r], fill=False,
                                           hatch="///", edgecolor="#555555", linewidth=0.0))  # fmt: skip
                if len(va) <= 20 and np.isfinite(Z[r, c]) and quantity != "feasibility":
                    txt = f"{Z[r, c]:.0f}"
                    ax.text(va[c], yc[r], txt, ha="center", va="center", fontsize=7,
                            color="white" if quantity == "throttle" and Z[r, c] < 50.0 else "black")  # fmt: skip
        if by_alt:
            b = emap.boundaries
            for attr, style, label in (("stall_va", "k--", "stall speed (level flight)"),
                                       ("max_va", "k:", "top speed (level flight)")):  # fmt: skip
                xs = [getattr(x, attr) for x in b]
                pts = [(v, x.altitude) for v, x in zip(xs, b, strict=True) if v is not None]
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], style, linewidth=1.5, marker="o",
                            markersize=3, label=label)  # fmt: skip
            ax.set_xlim(xe[0], xe[-1])
            ax.set_ylim(ye[0], ye[-1])
            ax.set_title(f"gamma = {gams[j]:g} deg", fontsize=9)
        ax.set_xlabel("airspeed Va [m/s]")
        ax.set_ylabel(ylabel)
    used = axes[: len(panels)]
    handles: list[Any] = []
    if quantity == "feasibility":
        present = {int(v) for v in vals[np.isfinite(vals)].ravel()}
        handles = [Patch(facecolor=c, label=lbl) for i, (lbl, c) in enumerate(_FEASIBILITY) if i in present]
    elif quantity == "throttle":
        cb = fig.colorbar(mesh, ax=list(used), shrink=0.9)
        cb.set_label("throttle delta_t [%] (beyond its range: saturated colour)")
        handles = [Patch(facecolor="#e0e0e0", hatch="///", edgecolor="#555555", label="infeasible trim")]
    else:
        n_lvl = 3 if quantity == "cap" else 4  # a CAP outside the Level-2 band is level 3: no level 4
        handles = [Patch(facecolor=c, label=f"level {i + 1}") for i, c in enumerate(_LEVEL_COLOURS[:n_lvl])]
        handles.append(Patch(facecolor="#e0e0e0", hatch="///", edgecolor="#555555", label="infeasible trim"))
        handles.append(Patch(facecolor="#e0e0e0", label="no mode / CAP"))
    if by_alt:
        handles += [h for h in used[0].get_legend_handles_labels()[0]]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    title, _ = QUANTITIES[quantity]
    fig.suptitle(f"{emap.aircraft}: {title}", fontsize=11)
    return fig


def save_envelope_figures(emap: EnvelopeMap, out_dir: str | Path) -> list[Path]:
    """Every figure of :data:`QUANTITIES` into ``out_dir`` as ``<aircraft>_envelope_<quantity>.png``.

    Parameters
    ----------
    emap : EnvelopeMap
        The map.
    out_dir : str or Path
        Directory (created if needed).
    """
    out = Path(out_dir)
    return [save_figure(plot_envelope_map(emap, q), out / f"{emap.aircraft}_envelope_{stem}.png", dpi=100)
            for q, (_, stem) in QUANTITIES.items()]  # fmt: skip
