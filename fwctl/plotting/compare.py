"""Figures of the controller comparison: the radar chart of the per-criterion scores (:func:`plot_radar`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fwctl.plotting.figure import axes_or_new

__all__ = ["plot_radar"]


def plot_radar(scores: Mapping[str, Sequence[float]], labels: Sequence[str], title: str = "",
               ax: Axes | None = None) -> Figure:  # fmt: skip
    """Radar chart of per-criterion scores in [0, 1] (outer = better; 1 = the best of these controllers).

    Parameters
    ----------
    scores : mapping of str to sequence of float
        Per controller, one score [-] per criterion, in the order of ``labels``
        (:func:`fwctl.studies.ranking.radar_scores`).
    labels : sequence of str
        A few words per criterion, written around the chart.
    title : str
        Axes title.
    ax : Axes, optional
        Polar axes to draw into; default those of a new 6.6 x 5.4 in figure.

    Returns
    -------
    Figure
        The figure of the axes.

    Raises
    ------
    ValueError
        If a controller's scores do not match the labels.
    """
    for ctrl, vals in scores.items():
        if len(vals) != len(labels):
            raise ValueError(f"{ctrl}: {len(vals)} scores for {len(labels)} criteria")
    new = ax is None
    fig, ax = axes_or_new(ax, (6.6, 5.4), projection="polar")
    ang = np.linspace(0.0, 2.0 * np.pi, len(labels), endpoint=False)
    for ctrl, vals in scores.items():
        closed = np.r_[vals, vals[:1]]
        ax.plot(np.r_[ang, ang[:1]], closed, lw=2, label=ctrl)
        ax.fill(np.r_[ang, ang[:1]], closed, alpha=0.08)
    ax.set_xticks(ang)
    ax.set_xticklabels([])
    for a, text in zip(ang, labels, strict=True):
        ha = "left" if math.cos(a) > 0.2 else ("right" if math.cos(a) < -0.2 else "center")
        ax.text(a, 1.1, text, ha=ha, va="center", fontsize=8)
    ax.set_yticks([0.25, 0.5, 0.75, 1.0])
    ax.set_yticklabels(["0.25", "0.5", "0.75", "best"], fontsize=7, color="#555")
    ax.set_ylim(0.0, 1.0)
    ax.set_title(title, fontsize=10, pad=18)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.32, -0.12), fontsize=9, frameon=False)
    if new:
        fig.subplots_adjust(left=0.16, right=0.86, top=0.86, bottom=0.1)
    return fig
