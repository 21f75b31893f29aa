"""Figures of the robustness study (:mod:`fwctl.studies.robustness`): margins over the perturbed set
(:func:`plot_robustness`) and the linear prediction beside the nonlinear flight (:func:`plot_linear_vs_nonlinear`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from fwctl.plotting.figure import figure_or_new

if TYPE_CHECKING:
    from fwctl.studies.robustness import LinearVsNonlinear, PerturbedMargins

__all__ = ["plot_linear_vs_nonlinear", "plot_robustness"]


def plot_robustness(result: PerturbedMargins, fig: Figure | None = None) -> Figure:
    """Histograms over the perturbed set: simultaneous disk gain margin, Ms, smallest phase margin.

    Parameters
    ----------
    result : PerturbedMargins
        :func:`fwctl.studies.robustness.perturbed_margins`'s result.
    fig : Figure, optional
        Figure to draw into (1 x 3 axes are added); default a new 14 x 4 in figure.

    Returns
    -------
    Figure
        The figure.
    """
    fig = figure_or_new(fig, (14, 4))
    axes = fig.subplots(1, 3)
    panels = (("simultaneous_gain_db", "simultaneous disk gain margin [dB]", None),
              ("Ms", "Ms (input sensitivity peak) [-]", 2.0),
              ("min_abs_phase_margin_deg", "smallest |phase margin| over the inputs [deg]", 45.0))  # fmt: skip
    for ax, (key, label, limit) in zip(axes, panels, strict=True):
        vals = {c: [x[key] for x in r.runs if "error" not in x and math.isfinite(x[key])]
                for c, r in result.controllers.items()}  # fmt: skip
        pooled = [v for vs in vals.values() for v in vs]
        bins = np.histogram_bin_edges(pooled, bins=40) if pooled else 10
        for i, (c, r) in enumerate(result.controllers.items()):
            if vals[c]:
                ax.hist(vals[c], bins=bins, alpha=0.6, color=f"C{i}", label=c)
            ax.axvline(r.nominal[key], color=f"C{i}", ls="--", lw=1)
        if limit is not None:
            ax.axvline(limit, color="r", ls=":", lw=1.2, label="requirement")
        ax.set_xlabel(label)
        ax.set_ylabel("perturbed aircraft")
        ax.legend(fontsize=8)
    fig.suptitle(f"{result.aircraft}: margins of the nominal designs on {result.runs} perturbed aircraft "
                 "(dashed: nominal)", fontsize=10)  # fmt: skip
    fig.tight_layout()
    return fig


def plot_linear_vs_nonlinear(result: LinearVsNonlinear, fig: Figure | None = None) -> Figure:
    """The channels of :func:`fwctl.studies.robustness.linear_vs_nonlinear`: nonlinear flight, linear prediction,
    reference.

    Parameters
    ----------
    result : LinearVsNonlinear
        :func:`fwctl.studies.robustness.linear_vs_nonlinear`'s result.
    fig : Figure, optional
        Figure to draw into (3 x 1 axes are added); default a new 9 x 8 in figure.

    Returns
    -------
    Figure
        The figure.
    """
    units = {"altitude": ("h [m]", 1.0), "course": ("chi [deg]", 180 / math.pi), "airspeed": ("Va [m/s]", 1.0)}
    fig = figure_or_new(fig, (9, 8))
    axes = fig.subplots(3, 1, sharex=True)
    t = result.t
    for ax, (name, ch) in zip(axes, result.channels.items(), strict=True):
        lab, s = units[name]
        ax.plot(t, ch.nonlinear * s, label="nonlinear 6-DOF flight")
        ax.plot(t, ch.linear * s, "--", label="linear closed loop")
        ax.plot(t, ch.reference * s, "k:", lw=1, label="reference")
        ax.set_ylabel(lab)
        ax.set_title(f"{name}: linear - nonlinear RMS {ch.rms_difference * s:.3g}, max "
                     f"{ch.max_difference * s:.3g} {lab.split('[')[1].rstrip(']')}", fontsize=9)  # fmt: skip
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{result.aircraft} / {result.controller} / {result.scenario}: linear prediction and "
                 "nonlinear flight", fontsize=10)  # fmt: skip
    fig.tight_layout()
    return fig
