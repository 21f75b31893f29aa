"""Figures of a flown mission: the ground track over the path with the wind, the altitude and the airspeed.

Each function draws into the caller's axes (``ax=None``: a new figure) and returns the figure
(:mod:`fwctl.plotting.figure`); :func:`mission_figures` writes the three files of ``fwctl mission --plot``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fwctl.model.state import Obs, X
from fwctl.plotting.figure import axes_or_new, save_figure

__all__ = ["mission_figures", "path_polyline", "plot_ground_track", "plot_mission_channel"]


def path_polyline(legs: Any, step: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """North and east [m] of points along the legs' geometry (lines between their ends, arcs sampled).

    Parameters
    ----------
    legs : sequence of fwctl.guidance.Leg
        The mission's legs.
    step : float
        Spacing of the points on arcs [m].
    """
    ns: list[float] = []
    es: list[float] = []
    for leg in legs:
        seg = leg.segment
        if seg.kind == "line":
            end = seg.end
            n1, e1 = (end.rn, end.re) if end is not None else (seg.rn + 100 * math.cos(seg.chi),
                                                                seg.re + 100 * math.sin(seg.chi))  # fmt: skip
            ns += [seg.rn, n1]
            es += [seg.re, e1]
            continue
        sweep = min(seg.sweep, 2 * math.pi)
        b0 = math.atan2(es[-1] - seg.ce, ns[-1] - seg.cn) if ns else math.pi  # from the last point's bearing
        k = max(int(seg.radius * sweep / step), 8)
        b = b0 + seg.direction * np.linspace(0.0, sweep, k)
        ns += list(seg.cn + seg.radius * np.cos(b))
        es += list(seg.ce + seg.radius * np.sin(b))
    return np.asarray(ns), np.asarray(es)


def _title(res: Any) -> str:
    return f"{res.aircraft} / {res.controller} / {res.guidance} ({res.longitudinal}) / {res.spec.name}: {res.verdict}"


def plot_ground_track(res: Any, ax: Axes | None = None) -> Figure:
    """North over east [m]: the path, the flown track, the waypoints and the steady wind (an arrow).

    Parameters
    ----------
    res : fwctl.sim.mission.MissionResult
        The flown mission.
    ax : Axes, optional
        Where to draw (default: a new figure).
    """
    fig, ax = axes_or_new(ax, (7, 7))
    tr = res.trajectory
    pn, pe = path_polyline(res.legs)
    ax.plot(pe, pn, "k--", lw=1, label="path")
    ax.plot(tr.x[:, X.PE], tr.x[:, X.PN], lw=1.5, label="flown")
    wps = res.spec.waypoints
    if wps:
        ax.plot([w.e for w in wps], [w.n for w in wps], "ko", ms=5, label="waypoints")
    wn, we = float(res.spec.steady_wind[0]), float(res.spec.steady_wind[1])
    if math.hypot(wn, we) > 0:
        span = max(np.ptp(tr.x[:, X.PN]), np.ptp(tr.x[:, X.PE]), 100.0)
        scale = 0.15 * span / math.hypot(wn, we)
        n0, e0 = float(np.min(tr.x[:, X.PN])), float(np.min(tr.x[:, X.PE]))
        ax.annotate("", xy=(e0 + we * scale, n0 + wn * scale), xytext=(e0, n0),
                    arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 2})  # fmt: skip
        ax.text(e0, n0, f" wind {math.hypot(wn, we):.1f} m/s", color="tab:red", va="top")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best")
    ax.set_title(_title(res), fontsize=9)
    return fig


def plot_mission_channel(res: Any, channel: str, ax: Axes | None = None) -> Figure:
    """``"altitude"`` [m] or ``"airspeed"`` [m/s] over time, flown and referenced."""
    if channel not in ("altitude", "airspeed"):
        raise ValueError(f"channel must be 'altitude' or 'airspeed', got {channel!r}")
    fig, ax = axes_or_new(ax, (8, 3.5))
    tr = res.trajectory
    y = -tr.x[:, X.PD] if channel == "altitude" else tr.y[:, Obs.VA]
    ax.plot(tr.t, y, label="flown")
    ax.plot(tr.t, tr.ref[:, 0 if channel == "altitude" else 2], "k--", lw=1, label="reference")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("altitude [m]" if channel == "altitude" else "airspeed [m/s]")
    ax.legend(loc="best")
    ax.set_title(_title(res), fontsize=9)
    return fig


def mission_figures(res: Any, out_dir: str | Path) -> list[Path]:
    """Write ``ground_track.png``, ``altitude.png`` and ``airspeed.png`` of a mission result into ``out_dir``."""
    out = Path(out_dir)
    return [save_figure(plot_ground_track(res), out / "ground_track.png", dpi=110),
            save_figure(plot_mission_channel(res, "altitude"), out / "altitude.png", dpi=110, tight=True),
            save_figure(plot_mission_channel(res, "airspeed"), out / "airspeed.png", dpi=110, tight=True)]  # fmt: skip
