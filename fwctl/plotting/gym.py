"""The fixed-wing-gym figure: median and 90th-percentile absolute errors over the scenarios against time, and the
share of scenarios finished by each time (:func:`plot_gym`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from fwctl.plotting.figure import figure_or_new

if TYPE_CHECKING:
    from fwctl.gym.benchmark import GymResult

__all__ = ["plot_gym"]


def plot_gym(results: Sequence[GymResult], fig: Figure | None = None) -> Figure:
    """Median (solid) and 90th-percentile (dashed) |error| over the scenarios vs time, and finished share.

    An episode's error is held at its last value after it ends (success ends an episode in band).

    Parameters
    ----------
    results : sequence of GymResult
        One benchmark result per controller (:func:`fwctl.gym.benchmark.run_benchmark`).
    fig : Figure, optional
        Figure to draw into (2 x 2 axes are added); default a new 12 x 8 in figure.

    Returns
    -------
    Figure
        The figure.
    """
    fig = figure_or_new(fig, (12, 8))
    axes = fig.subplots(2, 2, sharex=True)
    labels = (("roll", "|roll error| [deg]", 180 / math.pi), ("pitch", "|pitch error| [deg]", 180 / math.pi),
              ("Va", "|airspeed error| [m/s]", 1.0))  # fmt: skip
    for res in results:
        K = max(ep.steps for ep in res.episodes) + 1
        t = np.arange(K) * res.dt
        E = np.full((len(res.episodes), K, 3), np.nan)
        for i, ep in enumerate(res.episodes):
            E[i, : ep.steps + 1] = np.abs(ep.errors)
            E[i, ep.steps + 1 :] = np.abs(ep.errors[-1])
        for j, (ax, (_, ylab, sc)) in enumerate(zip(axes.flat[:3], labels, strict=True)):
            (line,) = ax.plot(t, np.median(E[:, :, j], axis=0) * sc, label=res.controller)
            ax.plot(t, np.percentile(E[:, :, j], 90, axis=0) * sc, "--", color=line.get_color(), lw=0.8)
            ax.set_ylabel(ylab)
        done = np.array([ep.steps for ep in res.episodes if ep.termination == "success"])
        axes[1, 1].plot(t, [100.0 * np.mean(done <= k) * len(done) / len(res.episodes) for k in range(K)],
                        label=res.controller)  # fmt: skip
    bands = (5.0, 5.0, 2.0)
    for ax, b in zip(axes.flat[:3], bands, strict=True):
        ax.axhline(b, color="k", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[1, 1].set_ylabel("scenarios ended in success [%]")
    axes[1, 1].grid(True, alpha=0.3)
    axes[1, 1].legend()
    axes[0, 0].legend(title="median (solid), 90th pct (dashed)")
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    n = len(results[0].episodes) if results else 0
    fig.suptitle(f"fixed-wing-gym attitude benchmark, Skywalker X8, {n} scenarios (dotted: goal bands)")
    fig.tight_layout()
    return fig
