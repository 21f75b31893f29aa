"""Figures of a Monte-Carlo campaign: the histogram of one metric over the runs, per controller."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fwctl.plotting.figure import axes_or_new

__all__ = ["metric_values", "plot_metric_histogram"]


def metric_values(records: Sequence[Mapping[str, Any]], controller: str, metric: str) -> list[float]:
    """The finite values of ``metric`` over the campaign's ``ok`` records of runs where ``controller`` did not
    diverge (record layout of :mod:`fwctl.studies.campaign_store`, task result of
    :func:`fwctl.studies.montecarlo.montecarlo_task`)."""
    rows = [r["result"]["controllers"][controller] for r in records
            if r.get("status") == "ok" and controller in r["result"]["controllers"]]  # fmt: skip
    vals = [row.get(metric) for row in rows if not row["diverged"]]
    return [float(v) for v in vals if v is not None and math.isfinite(v)]


def plot_metric_histogram(records: Sequence[Mapping[str, Any]], controllers: Sequence[str], metric: str,
                          ax: Axes | None = None) -> Figure:  # fmt: skip
    """Histogram (20 bins, one colour per controller) of ``metric`` over the runs (:func:`metric_values`).

    Parameters
    ----------
    records : sequence of dict
        The campaign's records (:func:`fwctl.studies.campaign_store.load_results`).
    controllers : sequence of str
        The controllers to draw.
    metric : str
        A metric of the task result, e.g. ``altitude_rms_error`` (its unit is the metric's).
    ax : Axes, optional
        Axes to draw into; default those of a new 7 x 4 in figure.

    Returns
    -------
    Figure
        The figure of the axes.
    """
    fig, ax = axes_or_new(ax, (7, 4))
    for name in controllers:
        vals = metric_values(records, name, metric)
        if vals:
            ax.hist(vals, bins=20, alpha=0.5, label=name)
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    ax.legend()
    fig.tight_layout()
    return fig
