"""Figures of a linear design analysis (:class:`fwctl.design.analysis.report.Analysis`).

:func:`plot_bode` (loop transfer at each break point, crossovers marked), :func:`plot_nyquist` (one panel per
break point with the unit circle and the region the disk margin keeps the loop away from), :func:`plot_sigma`
(singular values of S and T at the actuator inputs, Ms and Mt marked), :func:`plot_poles` (closed-loop poles,
continuous-time equivalents, labelled by mode) each return their figure; :func:`save_analysis_figures` writes
all four into a directory.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fwctl.plotting.figure import axes_or_new, figure_or_new, save_figure

if TYPE_CHECKING:
    from fwctl.design.analysis.report import Analysis

__all__ = ["plot_bode", "plot_nyquist", "plot_sigma", "plot_poles", "save_analysis_figures"]


def _title(an: Analysis, what: str) -> str:
    c = an.condition
    return f"{an.aircraft} / {an.controller}: {what} (Va {c['Va']:g} m/s, h {c['altitude']:g} m, dt {an.dt:g} s)"


def plot_bode(an: Analysis, break_points: tuple[str, ...] | None = None, fig: Figure | None = None) -> Figure:
    """Bode diagram of the loop transfer at each break point (the other loops closed).

    Parameters
    ----------
    an : Analysis
        The analysis.
    break_points : tuple of str, optional
        Which loops (default: all analysed).
    fig : Figure, optional
        Figure to draw into (2 x 1 axes are added); default a new 9 x 7 in figure.

    Returns
    -------
    Figure
        The figure.
    """
    fig = figure_or_new(fig, (9, 7))
    am, ap = fig.subplots(2, 1, sharex=True)
    lo, hi = -200.0, 0.0
    for lr in an.loops:
        if break_points and lr.break_point not in break_points:
            continue
        m = lr.margins
        mag = 20 * np.log10(np.maximum(np.abs(lr.response), 1e-12))
        ph = np.degrees(np.unwrap(np.angle(lr.response)))
        ref = ph[int(np.argmin(np.abs(an.omega - m.crossover_rad_s)))] if math.isfinite(m.crossover_rad_s) else ph[0]
        ph -= 360.0 * math.ceil(ref / 360.0)  # the phase at the crossover within (-360, 0] deg
        pm = "inf" if not math.isfinite(m.phase_margin_deg) else f"{m.phase_margin_deg:.0f}"
        gm = "inf" if not math.isfinite(m.gain_margin_db) else f"{m.gain_margin_db:.1f}"
        (line,) = am.semilogx(an.omega, mag, label=f"{lr.break_point}: GM {gm} dB, PM {pm} deg")
        ap.semilogx(an.omega, ph, color=line.get_color())
        lo, hi = min(lo, float(ph.min())), max(hi, float(ph.max()))
        if math.isfinite(m.crossover_rad_s):
            am.plot(m.crossover_rad_s, 0.0, "o", color=line.get_color(), ms=5)
    am.axhline(0.0, color="k", lw=0.8)
    for k in range(math.floor((lo + 180.0) / 360.0), math.ceil((hi + 180.0) / 360.0) + 1):
        if lo - 20 <= -180.0 + 360.0 * k <= hi + 20:
            ap.axhline(-180.0 + 360.0 * k, color="k", lw=0.6, ls=":")
    ap.set_ylim(lo - 20.0, hi + 20.0)
    am.set_ylabel("|L| [dB]")
    ap.set_ylabel("phase of L [deg]")
    ap.set_xlabel("frequency [rad/s]")
    am.set_ylim(-60, 60)
    am.legend(fontsize=8, loc="lower left")
    am.grid(True, which="both", alpha=0.3)
    ap.grid(True, which="both", alpha=0.3)
    am.set_title(_title(an, "loop transfer at each break point"), fontsize=10)
    fig.tight_layout()
    return fig


def _disk_region(alpha: float) -> tuple[float, float] | None:
    """Centre and radius of the region {-1/f : f in the balanced disk of size alpha} of the Nyquist plane."""
    if alpha >= 2.0:
        return None
    g_min = (1 - alpha / 2) / (1 + alpha / 2)
    g_max = (1 + alpha / 2) / (1 - alpha / 2)
    a, b = -1.0 / g_min, -1.0 / g_max
    return 0.5 * (a + b), 0.5 * (b - a)


def plot_nyquist(an: Analysis, fig: Figure | None = None) -> Figure:
    """Nyquist plot of each loop, with the unit circle, -1 and the disk its disk margin keeps L away from.

    Parameters
    ----------
    an : Analysis
        The analysis.
    fig : Figure, optional
        Figure to draw into (one axes per loop, three to a row, are added); default a new figure of 4.2 x 4.0 in
        per panel.

    Returns
    -------
    Figure
        The figure.
    """
    n = len(an.loops)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig = figure_or_new(fig, (4.2 * cols, 4.0 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    t = np.linspace(0, 2 * np.pi, 200)
    for ax, lr in zip(axes.ravel(), an.loops, strict=False):
        L = lr.response
        ax.plot(L.real, L.imag, "C0", lw=1.2, label="L(jw), w > 0")
        ax.plot(L.real, -L.imag, "C0", lw=0.8, ls="--", alpha=0.6)
        ax.plot(np.cos(t), np.sin(t), "k:", lw=0.7)
        ax.plot(-1, 0, "r+", ms=10)
        reg = _disk_region(lr.disk.alpha)
        if reg is not None:
            c, r = reg
            ax.fill(c + r * np.cos(t), r * np.sin(t), color="r", alpha=0.2,
                    label=f"disk margin: alpha {lr.disk.alpha:.2f} (+-{lr.disk.gain_db:.1f} dB, "
                          f"+-{lr.disk.phase_deg:.0f} deg)")  # fmt: skip
        ax.set_xlim(-3, 1.5)
        ax.set_ylim(-2.25, 2.25)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"broken at {lr.break_point}", fontsize=10)
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(_title(an, "Nyquist"), fontsize=10)
    fig.tight_layout()
    return fig


def plot_sigma(an: Analysis, ax: Axes | None = None) -> Figure:
    """Singular values of the input sensitivity S and complementary sensitivity T over frequency.

    Parameters
    ----------
    an : Analysis
        The analysis.
    ax : Axes, optional
        Axes to draw into; default those of a new 9 x 5 in figure.

    Returns
    -------
    Figure
        The figure of the axes.
    """
    fig, ax = axes_or_new(ax, (9, 5))
    for k in range(an.sigma_S.shape[1]):
        ax.semilogx(an.omega, 20 * np.log10(an.sigma_S[:, k]), "C0", lw=1.4 if k == 0 else 0.8,
                    label="sigma(S)" if k == 0 else None)  # fmt: skip
        ax.semilogx(an.omega, 20 * np.log10(np.maximum(an.sigma_T[:, k], 1e-6)), "C1", lw=1.4 if k == 0 else 0.8,
                    label="sigma(T)" if k == 0 else None)  # fmt: skip
    ax.axhline(20 * math.log10(an.Ms), color="C0", ls="--", lw=0.8, label=f"Ms = {an.Ms:.2f}")
    ax.axhline(20 * math.log10(an.Mt), color="C1", ls="--", lw=0.8, label=f"Mt = {an.Mt:.2f}")
    ax.axhline(20 * math.log10(2.0), color="r", ls=":", lw=1.0, label="Ms requirement (2, 6 dB)")
    ax.set_ylim(-60, 20)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("singular value [dB]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(_title(an, "S and T at the actuator inputs"), fontsize=10)
    fig.tight_layout()
    return fig


def plot_poles(an: Analysis, zoom: float = 1.5, fig: Figure | None = None) -> Figure:
    """Closed-loop poles (continuous-time equivalents, both members of each pair), labelled by mode.

    Parameters
    ----------
    an : Analysis
        The analysis.
    zoom : float
        Half-width [1/s] of the right panel, a close-up of the slow poles (outer loops, integrators).
    fig : Figure, optional
        Figure to draw into (1 x 2 axes are added); default a new 13 x 5.5 in figure.

    Returns
    -------
    Figure
        The figure.
    """
    fig = figure_or_new(fig, (13, 5.5))
    axes = fig.subplots(1, 2)
    modes = sorted({p.mode for p in an.poles})
    colors = {m: f"C{i % 10}" for i, m in enumerate(modes)}
    lim = max([abs(p.real) for p in an.poles] + [abs(p.imag) for p in an.poles] + [1.0]) * 1.1
    for ax, L in zip(axes, (lim, zoom), strict=True):
        placed: list[tuple[float, float]] = []
        for p in an.poles:
            ax.plot([p.real, p.real], [p.imag, -p.imag], "x", color=colors[p.mode], ms=8, mew=2)
            if abs(p.real) <= L and abs(p.imag) <= 0.6 * L:  # stagger the labels of nearby poles
                k = sum(1 for q in placed if abs(q[0] - p.real) < 0.08 * L and abs(q[1] - p.imag) < 0.05 * L)
                placed.append((p.real, p.imag))
                ax.annotate(p.mode, (p.real, p.imag), textcoords="offset points", xytext=(4, 4 + 10 * k),
                            fontsize=7)  # fmt: skip
        for z in (0.35, 0.7):
            th = math.acos(z)
            for sgn in (1, -1):
                ax.plot([0, -L * math.cos(th)], [0, sgn * L * math.sin(th)], "k:", lw=0.6)
            ax.annotate(f"zeta {z}", (-0.55 * L * math.cos(th), 0.55 * L * math.sin(th)), fontsize=7, color="0.4")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlim(-L, 0.1 * L)
        ax.set_ylim(-0.6 * L, 0.6 * L)
        ax.set_xlabel("real [1/s]")
        ax.set_ylabel("imaginary [rad/s]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(_title(an, "closed-loop poles"), fontsize=9)
    axes[1].set_title(f"close-up |s| < {zoom:g} 1/s", fontsize=9)
    fig.tight_layout()
    return fig


def save_analysis_figures(an: Analysis, out_dir: str | Path) -> list[Path]:
    """All four figures into ``out_dir`` as ``<aircraft>_<controller>_{bode,nyquist,sigma,poles}.png``.

    Parameters
    ----------
    an : Analysis
        The analysis.
    out_dir : str or Path
        Directory (created if needed).
    """
    out = Path(out_dir)
    stem = f"{an.aircraft}_{an.controller}"
    figures = {"bode": plot_bode, "nyquist": plot_nyquist, "sigma": plot_sigma, "poles": plot_poles}
    return [save_figure(plot(an), out / f"{stem}_{kind}.png") for kind, plot in figures.items()]
