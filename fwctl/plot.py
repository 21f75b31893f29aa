"""Plots of closed-loop runs with matplotlib (Agg backend; files only, never a window)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fwctl.model.state import INPUT_NAMES, Obs  # noqa: E402
from fwctl.sim.metrics import channel_series  # noqa: E402

__all__ = ["plot_runs", "plot_inputs"]

_UNITS = {"altitude": ("h [m]", 1.0), "course": ("chi [deg]", 180 / math.pi), "airspeed": ("Va [m/s]", 1.0),
          "sideslip": ("beta [deg]", 180 / math.pi)}  # fmt: skip


def plot_runs(trajs: Sequence[Any], path: str | Path, title: str = "") -> Path:
    """References against responses (altitude, course, airspeed, sideslip, bank) and inputs against limits.

    Several trajectories (e.g. one per controller on the same scenario) share the axes.
    """
    path = Path(path)
    fig, axes = plt.subplots(5, 2, figsize=(12, 12), sharex=True)
    left = ["altitude", "course", "airspeed", "sideslip"]
    for tr in trajs:
        lbl = tr.controller + (" (diverged)" if tr.diverged else "")
        for ax, name in zip(axes[:4, 0], left, strict=True):
            y, ref = channel_series(tr, name)
            ax.plot(tr.t, y * _UNITS[name][1], label=lbl)
        axes[4, 0].plot(tr.t, np.degrees(tr.x[:, 6]), label=lbl)
        for i in range(4):
            ax = axes[i, 1]
            scale = 1.0 if i == 3 else 180 / math.pi
            ax.plot(tr.t, tr.u[:, i] * scale, label=lbl)
        axes[4, 1].plot(tr.t, np.degrees(tr.y[:, Obs.ALPHA]), label=lbl)
    tr0 = trajs[0]
    for ax, name in zip(axes[:4, 0], left, strict=True):
        _, ref = channel_series(tr0, name)
        ax.plot(tr0.t, ref * _UNITS[name][1], "k--", lw=1, label="reference")
        ax.set_ylabel(_UNITS[name][0])
    axes[4, 0].set_ylabel("phi [deg]")
    for i in range(4):
        ax = axes[i, 1]
        scale = 1.0 if i == 3 else 180 / math.pi
        for lim in (tr0.u_min[i], tr0.u_max[i]):
            ax.axhline(lim * scale, color="r", ls=":", lw=1)
        ax.set_ylabel(INPUT_NAMES[i] + (" [-]" if i == 3 else " [deg]"))
    axes[4, 1].set_ylabel("alpha [deg]")
    axes[4, 0].set_xlabel("t [s]")
    axes[4, 1].set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title or f"{tr0.aircraft}: {tr0.scenario}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_inputs(tr: Any, path: str | Path) -> Path:
    """Inputs against their limits for one run."""
    return plot_runs([tr], path, title=f"{tr.aircraft}: {tr.scenario} ({tr.controller})")
