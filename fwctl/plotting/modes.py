"""Figure of an excited mode: the nonlinear response beside the linear prediction (:func:`plot_mode_response`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from fwctl.model.excite import EXCITATIONS
from fwctl.model.state import INPUT_NAMES, STATE_NAMES, X
from fwctl.plotting.figure import figure_or_new

if TYPE_CHECKING:
    from fwctl.model.excite import ModeResponse

__all__ = ["plot_mode_response"]


def plot_mode_response(resp: ModeResponse, title: str = "", fig: Figure | None = None) -> Figure:
    """The state deviations of an excited mode (nonlinear solid, linear dashed) and the input that excites it.

    Longitudinal modes (short period, phugoid) show u, w, q, theta; lateral ones v, p, r, phi. Angles and rates
    in degrees and deg/s, speeds in m/s.

    Parameters
    ----------
    resp : ModeResponse
        :func:`fwctl.model.excite.excite`'s result.
    title : str
        Figure title.
    fig : Figure, optional
        Figure to draw into (5 x 1 axes are added); default a new 8 x 9 in figure.

    Returns
    -------
    Figure
        The figure.
    """
    idx = (X.U, X.W, X.Q, X.THETA) if resp.mode in ("short_period", "phugoid") else (X.V, X.P, X.R, X.PHI)
    fig = figure_or_new(fig, (8, 9))
    axes = fig.subplots(len(idx) + 1, 1, sharex=True)
    for ax, i in zip(axes, idx, strict=False):
        scale = 180 / math.pi if i in (X.Q, X.THETA, X.P, X.R, X.PHI) else 1.0
        unit = "deg" if i in (X.THETA, X.PHI) else ("deg/s" if scale != 1.0 else "m/s")
        ax.plot(resp.t, resp.dx_nonlinear[:, i] * scale, label="nonlinear")
        ax.plot(resp.t, resp.dx_linear[:, i] * scale, "--", label="linear")
        ax.set_ylabel(f"d{STATE_NAMES[i]} [{unit}]")
    axes[0].legend()
    ch = EXCITATIONS[resp.mode].channel
    axes[-1].plot(resp.t, np.degrees(resp.du[:, ch]), "k")
    axes[-1].set_ylabel(f"d{INPUT_NAMES[ch]} [deg]")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig
