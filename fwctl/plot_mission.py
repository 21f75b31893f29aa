"""Figures of a flown mission: the ground track over the path with the wind, the altitude and the airspeed.

Drawn with matplotlib's object API (:class:`matplotlib.figure.Figure`; no pyplot, no backend chosen here).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from fwctl.model.state import Obs, X

__all__ = ["mission_figures", "path_polyline"]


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
        if ns:  # start the arc at the bearing of the last point
            b0 = math.atan2(es[-1] - seg.ce, ns[-1] - seg.cn)
        else:
            b0 = math.pi
        k = max(int(seg.radius * sweep / step), 8)
        b = b0 + seg.direction * np.linspace(0.0, sweep, k)
        ns += list(seg.cn + seg.radius * np.cos(b))
        es += list(seg.ce + seg.radius * np.sin(b))
    return np.asarray(ns), np.asarray(es)


def mission_figures(res: Any, out_dir: str | Path) -> list[Path]:
    """Write ``ground_track.png``, ``altitude.png`` and ``airspeed.png`` of a :class:`~fwctl.sim.mission.MissionResult`.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tr = res.trajectory
    title = f"{res.aircraft} / {res.controller} / {res.guidance} ({res.longitudinal}) / {res.spec.name}: {res.verdict}"
    files = []
    fig = Figure(figsize=(7, 7))
    ax = fig.add_subplot(1, 1, 1)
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
    ax.set_title(title, fontsize=9)
    files.append(out / "ground_track.png")
    fig.savefig(files[-1], dpi=110)
    for name, col, ylab in (("altitude", 0, "altitude [m]"), ("airspeed", 2, "airspeed [m/s]")):
        fig = Figure(figsize=(8, 3.5))
        ax = fig.add_subplot(1, 1, 1)
        y = -tr.x[:, X.PD] if name == "altitude" else tr.y[:, Obs.VA]
        ax.plot(tr.t, y, label="flown")
        ax.plot(tr.t, tr.ref[:, col], "k--", lw=1, label="reference")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylab)
        ax.legend(loc="best")
        ax.set_title(title, fontsize=9)
        fig.tight_layout()
        files.append(out / f"{name}.png")
        fig.savefig(files[-1], dpi=110)
    return files
