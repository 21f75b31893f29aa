"""Plots of closed-loop runs: references against responses and inputs against their limits (:func:`plot_runs`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from fwctl.model.state import INPUT_NAMES, Obs, X
from fwctl.plotting.figure import figure_or_new
from fwctl.sim.metrics import channel_series

if TYPE_CHECKING:
    from fwctl.sim.harness import Trajectory

__all__ = ["plot_runs", "plot_inputs"]

_UNITS = {"altitude": ("h [m]", 1.0), "course": ("chi [deg]", 180 / math.pi), "airspeed": ("Va [m/s]", 1.0),
          "sideslip": ("beta [deg]", 180 / math.pi)}  # fmt: skip


def plot_runs(trajs: Sequence[Trajectory], title: str = "", fig: Figure | None = None) -> Figure:
    """References against responses (altitude, course, airspeed, sideslip, bank) and inputs against limits.

    Several trajectories (e.g. one per controller on the same scenario) share the axes.

    Parameters
    ----------
    trajs : sequence of Trajectory
        The runs (at least one); the first one's references and limits are drawn.
    title : str
        Figure title; default ``"<aircraft>: <scenario>"`` of the first run.
    fig : Figure, optional
        Figure to draw into (5 x 2 axes are added); default a new 12 x 12 in figure.

    Returns
    -------
    Figure
        The figure.

    Raises
    ------
    ValueError
        Without any trajectory.
    """
    if not trajs:
        raise ValueError("plot_runs needs at least one trajectory")
    fig = figure_or_new(fig, (12, 12))
    axes = fig.subplots(5, 2, sharex=True)
    left = ["altitude", "course", "airspeed", "sideslip"]
    for tr in trajs:
        lbl = tr.controller + (" (diverged)" if tr.diverged else "")
        for ax, name in zip(axes[:4, 0], left, strict=True):
            y, ref = channel_series(tr, name)
            ax.plot(tr.t, y * _UNITS[name][1], label=lbl)
        axes[4, 0].plot(tr.t, np.degrees(tr.x[:, X.PHI]), label=lbl)
        for i in range(4):
            ax = axes[i, 1]
            scale = 1.0 if i == 3 else 180 / math.pi
            ax.plot(tr.t, tr.u[:, i] * scale, label=lbl)
        axes[4, 1].plot(tr.t, np.degrees(tr.y[:, Obs.ALPHA]), label=lbl)
    tr0 = trajs[0]
    for ax, name in zip(axes[:4, 0], left, strict=True):
        _, ref = channel_series(tr0, name)
        # under the flights (zorder 1.9 < 2): a flight that settles on its reference stays seen, the dashes beside it
        ax.plot(tr0.t, ref * _UNITS[name][1], "k--", lw=1, label="reference", zorder=1.9)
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
    return fig


def plot_inputs(tr: Trajectory, fig: Figure | None = None) -> Figure:
    """:func:`plot_runs` of one run, titled with its controller."""
    return plot_runs([tr], title=f"{tr.aircraft}: {tr.scenario} ({tr.controller})", fig=fig)
