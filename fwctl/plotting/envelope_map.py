"""Heat maps of the envelope map (:mod:`fwctl.studies.envelope_map`, ``fwctl envelope --plot``).

Not :mod:`fwctl.design.envelope` (the controllers' limits). One figure per quantity (:data:`QUANTITIES`):
trim feasibility (which limit stops the trim), throttle, and the short-period, Dutch-roll and CAP levels. The
horizontal axis is the airspeed; the vertical one the altitude (one panel per flight-path angle) when the map has
several altitudes, else the flight-path angle. Infeasible cells are hatched; the level-flight stall and top speeds
per altitude are drawn over altitude maps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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
    from fwctl.studies.envelope_margins import EnvelopeMargins

__all__ = ["QUANTITIES", "plot_envelope_map", "plot_envelope_margins", "save_envelope_figures", "save_margin_figure"]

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


@dataclass(frozen=True)
class _Layout:
    fig: Figure
    axes: Any
    panels: list[int | None]
    by_alt: bool
    va: NDArray[np.float64]
    gams: NDArray[np.float64]
    xe: NDArray[np.float64]
    ye: NDArray[np.float64]
    yc: NDArray[np.float64]
    ylabel: str


def _layout(fig: Figure | None, va_: Any, alts_: Any, gamma_: Any) -> _Layout:
    """Panels (one per flight-path angle over airspeed x altitude, or one airspeed x flight-path angle) and cells."""
    va = np.asarray(va_, dtype=float)
    alts = np.asarray(alts_, dtype=float)
    gams = np.degrees(np.asarray(gamma_, dtype=float))
    by_alt = len(alts) > 1
    panels: list[int | None] = list(range(len(gams))) if by_alt else [None]
    ncols = min(len(panels), 3)
    nrows = math.ceil(len(panels) / ncols)
    fig = figure_or_new(fig, (max(7.0, 0.55 * len(va) * ncols + 2.5), 1.2 + nrows * max(3.0, 0.45 * len(alts) + 1.5)
                              if by_alt else max(3.2, 0.45 * len(gams) + 2.0)))  # fmt: skip
    fig.set_layout_engine("constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    if by_alt:
        ye, yc, ylabel = _edges(alts, 50.0), alts, "altitude h [m]"
    else:
        ye, yc, ylabel = _edges(gams, 0.5), gams, "flight-path angle gamma [deg]"
    return _Layout(fig, axes, panels, by_alt, va, gams, _edges(va, 0.5), ye, yc, ylabel)


def _hatch(ax: Any, xe: NDArray[np.float64], ye: NDArray[np.float64], r: int, c: int) -> None:
    ax.add_patch(Rectangle((xe[c], ye[r]), xe[c + 1] - xe[c], ye[r + 1] - ye[r], fill=False, hatch="///",
                           edgecolor="#555555", linewidth=0.0))  # fmt: skip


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
    lay = _layout(fig, emap.va, emap.altitude, emap.gamma)
    fig, axes, panels, by_alt = lay.fig, lay.axes, lay.panels, lay.by_alt
    va, gams, xe, ye, yc, ylabel = lay.va, lay.gams, lay.xe, lay.ye, lay.yc, lay.ylabel
    delta_t_min = emap.throttle_range[0]
    vals = emap.grid(lambda p: _value(quantity, p, delta_t_min))  # (n_alt, n_gamma, n_va)
    feas = emap.grid(lambda p: 1.0 if p.feasible else 0.0)
    if quantity == "feasibility":
        cmap = ListedColormap([c for _, c in _FEASIBILITY])
        norm = BoundaryNorm(np.arange(len(_FEASIBILITY) + 1) - 0.5, cmap.N)
    elif quantity == "throttle":
        cmap, norm = "viridis", None
    else:
        cmap = ListedColormap(list(_LEVEL_COLOURS))
        norm = BoundaryNorm([0.5, 1.5, 2.5, 3.5, 4.5], cmap.N)
    mesh: Any = None
    for k, ax in enumerate(axes[: len(panels)]):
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
                    _hatch(ax, xe, ye, r, c)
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


def plot_envelope_margins(margins: EnvelopeMargins, fig: Figure | None = None) -> Figure:
    """The cruise design's worst disk margin over the grid, its failing points and the design point.

    Colour: the smallest disk margin alpha over the actuator loops (0.2, about +-1.8 dB / +-11 deg, red; 1, about
    +-6 dB / +-53 deg, and above, green); each analysed cell is annotated with it, a cell that misses a requirement
    of ``fwctl analyze`` is framed in red and marked "fail"; infeasible cells are hatched; the design point is a star.

    Parameters
    ----------
    margins : EnvelopeMargins
        :func:`fwctl.studies.envelope_margins.envelope_margins`'s result.
    fig : Figure, optional
        Figure to draw into; default a new figure sized to the grid.

    Returns
    -------
    Figure
        The figure.
    """
    lay = _layout(fig, margins.va, margins.altitude, margins.gamma)
    fig, axes = lay.fig, lay.axes
    n_a, n_g, n_v = len(margins.altitude), len(margins.gamma), len(margins.va)
    pts = np.array(margins.points, dtype=object).reshape(n_a, n_g, n_v)
    mesh: Any = None
    for k, ax in enumerate(axes[: len(lay.panels)]):
        j = lay.panels[k]
        P = pts[:, j, :] if lay.by_alt else pts[0, :, :]
        Z = np.array([[np.nan if p.min_disk_alpha is None else p.min_disk_alpha for p in row] for row in P])
        ax.set_facecolor("#e0e0e0")
        mesh = ax.pcolormesh(lay.xe, lay.ye, np.ma.masked_invalid(Z), cmap="RdYlGn", vmin=0.2, vmax=1.0,
                             shading="flat")  # fmt: skip
        for r in range(P.shape[0]):
            for c in range(P.shape[1]):
                p = P[r, c]
                if not p.analysed:
                    _hatch(ax, lay.xe, lay.ye, r, c)
                    continue
                if not p.requirements_pass:
                    ax.add_patch(Rectangle((lay.xe[c], lay.ye[r]), lay.xe[c + 1] - lay.xe[c],
                                           lay.ye[r + 1] - lay.ye[r], fill=False, edgecolor="#b71c1c",
                                           linewidth=2.0))  # fmt: skip
                if n_v <= 20:
                    txt = f"{Z[r, c]:.2f}" + ("" if p.requirements_pass else "\nfail")
                    ax.text(lay.va[c], lay.yc[r], txt, ha="center", va="center", fontsize=7)
        d = margins.design
        dy = 0.0 if d is None else (d["altitude"] if lay.by_alt else math.degrees(d["gamma"]))
        if (
            d is not None
            and (not lay.by_alt or math.isclose(math.degrees(d["gamma"]), lay.gams[j]))
            and (lay.xe[0] <= d["va"] <= lay.xe[-1] and lay.ye[0] <= dy <= lay.ye[-1])
        ):
            ax.plot([d["va"]], [dy], marker="*", markersize=11, color="white", markeredgecolor="black", alpha=0.8,
                    linestyle="none", label="design point (cruise)")  # fmt: skip
        if lay.by_alt:
            ax.set_title(f"gamma = {lay.gams[j]:g} deg", fontsize=9)
        ax.set_xlim(lay.xe[0], lay.xe[-1])
        ax.set_ylim(lay.ye[0], lay.ye[-1])
        ax.set_xlabel("airspeed Va [m/s]")
        ax.set_ylabel(lay.ylabel)
    used = list(axes[: len(lay.panels)])
    cb = fig.colorbar(mesh, ax=used, shrink=0.9)
    cb.set_label("smallest disk margin alpha over the actuator loops [-]")
    handles: list[Any] = [
        Patch(facecolor="none", edgecolor="#b71c1c", linewidth=2.0, label="misses a requirement (fwctl analyze)"),
        Patch(facecolor="#e0e0e0", hatch="///", edgecolor="#555555", label="infeasible trim (not analysed)"),
    ]
    for ax in used:
        h, _ = ax.get_legend_handles_labels()
        if h:
            handles += h[:1]
            break
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    n_ok = sum(bool(p.requirements_pass) for p in margins.points if p.analysed)
    n_an = sum(p.analysed for p in margins.points)
    made = "designed at each grid point" if margins.design is None else "design made at cruise, across the envelope"
    fig.suptitle(f"{margins.aircraft}: the {margins.controller} {made}\n"
                 f"{n_ok} of {n_an} trimmed points meet every requirement", fontsize=11)  # fmt: skip
    return fig


def save_margin_figure(margins: EnvelopeMargins, out_dir: str | Path) -> Path:
    """:func:`plot_envelope_margins` into ``out_dir`` as ``<aircraft>_envelope_margins_<controller>.png``
    (``..._local.png`` for designs made at every grid point).

    Parameters
    ----------
    margins : EnvelopeMargins
        The margins.
    out_dir : str or Path
        Directory (created if needed).
    """
    local = "_local" if margins.design is None else ""
    name = f"{margins.aircraft}_envelope_margins_{margins.controller}{local}.png"
    return save_figure(plot_envelope_margins(margins), Path(out_dir) / name, dpi=100)
