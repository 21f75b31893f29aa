"""A verdict per run, read from the signals over the run's final window, with its evidence.

Verdicts, in the order they are tested (the first that applies wins):

``diverged``
    The harness stopped the run (non-finite state, ground, stall, attitude); the detail gives its reason.
``limit cycle``
    A tracking error (altitude, course, airspeed) or an input oscillates, sustained, over the final window:
    its linearly detrended signal, over the cycle window, crosses zero at least ``min_crossings`` times at
    regular intervals (coefficient of variation of the half periods at most ``max_period_cv``), a sinusoid
    at the period of those crossings explains at least ``min_fit`` of its variance, its amplitude is above
    the channel's threshold, and the window's second half keeps at least ``min_decay_ratio`` of the first
    half's RMS (not decaying). Evidence: channel, period [s], amplitude, and the input most on its limit.
    Turbulence and sensor noise give irregular crossings and a poor sinusoid fit: over 24 s windows of the
    Aerosonde in moderate turbulence (LQR altitude error, 7 seeds; MPC course error) the fit explained at most
    76 % of the variance, against 96 % for the limit cycle of the 30 %-heavier Aerosonde's PID altitude hold.
``saturated``
    An input sits on a position limit (within 0.5 % of its span, :func:`fwctl.sim.metrics.saturation`)
    for more than ``saturation_share`` of the final window. Evidence: the input and its share.
``not settled``
    A tracked channel is still moving at the end: over the final window its mean error or its linear
    trend exceeds the band: 2 % of the commanded step, at least the channel's floor and at least
    ``scatter_factor`` times the error's standard deviation over the window (turbulence makes the error
    wander; a steady creep of total change T has a standard deviation of T / sqrt(12), so 3 sigma still
    flags it). Evidence: channel, mean error, trend, band.
``settled``
    None of the above.

The final window is the last ``window_fraction`` of the run, at least ``window_min`` seconds; the cycle
window the last ``cycle_window_fraction``, at least ``cycle_window_min`` seconds (longer, to see several
periods).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.sim.metrics import CHANNELS, INPUT_NAMES, channel_series, saturation

__all__ = ["VERDICTS", "Verdict", "VerdictSettings", "judge"]

VERDICTS: tuple[str, ...] = ("settled", "not settled", "limit cycle", "saturated", "diverged")

_UNITS = {"altitude": "m", "course": "rad", "airspeed": "m/s"}


@dataclass(frozen=True)
class VerdictSettings:
    """Thresholds of :func:`judge`.

    Attributes
    ----------
    window_fraction : float
        Final window as a fraction of the run [-].
    window_min : float
        Shortest final window [s].
    cycle_window_fraction : float
        Cycle window as a fraction of the run [-].
    cycle_window_min : float
        Shortest cycle window [s].
    min_crossings : int
        Zero crossings of the detrended signal that make a cycle (6 = three periods).
    max_period_cv : float
        Largest coefficient of variation of the intervals between crossings of a cycle [-].
    min_fit : float
        Smallest share of the detrended signal's variance explained by a sinusoid at the crossings' period [-].
    min_decay_ratio : float
        RMS of the window's second half over its first half at or above which the oscillation is
        sustained [-].
    amplitude : dict of str to float
        Smallest cycle amplitude per tracked channel [m, rad, m/s].
    input_amplitude : float
        Smallest cycle amplitude of an input, as a fraction of its span [-].
    saturation_share : float
        Share of the final window above which an input on its limit makes the run ``saturated`` [-].
    settle_fraction : float
        Settling band as a fraction of the commanded step [-].
    settle_floor : dict of str to float
        Smallest settling band per tracked channel [m, rad, m/s] (also the band of channels without a step).
    scatter_factor : float
        The settling band is at least this many standard deviations of the error over the window [-].
    """

    window_fraction: float = 0.25
    window_min: float = 5.0
    cycle_window_fraction: float = 0.4
    cycle_window_min: float = 10.0
    min_crossings: int = 6
    max_period_cv: float = 0.25
    min_fit: float = 0.85
    min_decay_ratio: float = 0.7
    amplitude: dict[str, float] = field(default_factory=lambda: {"altitude": 0.5, "course": math.radians(0.5),
                                                                 "airspeed": 0.25})
    input_amplitude: float = 0.02
    saturation_share: float = 0.2
    settle_fraction: float = 0.02
    settle_floor: dict[str, float] = field(default_factory=lambda: {"altitude": 0.5, "course": math.radians(0.5),
                                                                    "airspeed": 0.2})
    scatter_factor: float = 3.0

    def __post_init__(self) -> None:
        for name in ("window_fraction", "cycle_window_fraction", "max_period_cv", "min_fit", "min_decay_ratio",
                     "input_amplitude", "saturation_share", "settle_fraction"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < v <= 1.0):
                raise ValueError(f"VerdictSettings.{name} must be in (0, 1], got {v!r}")
        if not 0.0 <= self.scatter_factor < math.sqrt(12.0):
            raise ValueError(f"VerdictSettings.scatter_factor must be in [0, sqrt(12)), got {self.scatter_factor!r}")
        if not (self.window_min > 0.0 and self.cycle_window_min > 0.0):
            raise ValueError(f"VerdictSettings.window_min must be positive, got {self.window_min!r}")
        if int(self.min_crossings) < 2:
            raise ValueError(f"VerdictSettings.min_crossings must be >= 2, got {self.min_crossings!r}")
        for d in (self.amplitude, self.settle_floor):
            if set(d) != set(CHANNELS) or not all(v > 0.0 for v in d.values()):
                raise ValueError(f"VerdictSettings: thresholds needed for {sorted(CHANNELS)}, positive; got {d!r}")


@dataclass(frozen=True)
class Verdict:
    """The verdict of one run.

    Attributes
    ----------
    verdict : str
        One of :data:`VERDICTS`.
    detail : str
        One sentence with the evidence (e.g. ``"altitude cycles: period 6.1 s, amplitude 1.9 m; delta_e on
        its limit 31 % of the final window"``).
    evidence : dict
        The same evidence as numbers (SI units, radians): ``window_s`` ([t0, t1]) and per verdict
        ``channel``, ``period_s``, ``amplitude``, ``input``, ``share``, ``mean_error``, ``trend``, ``reason``.
    """

    verdict: str
    detail: str
    evidence: dict[str, Any]


def _crossings(t: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Times of the sign changes of x (linear interpolation)."""
    s = np.signbit(x)
    idx = np.flatnonzero(s[1:] != s[:-1])
    if len(idx) == 0:
        return np.zeros(0)
    x0, x1 = x[idx], x[idx + 1]
    frac = np.where(x1 != x0, x0 / (x0 - x1), 0.5)
    return t[idx] + frac * (t[idx + 1] - t[idx])


def _cycle(t: NDArray[np.float64], x: NDArray[np.float64], amp_min: float, st: VerdictSettings
           ) -> tuple[float, float] | None:
    """(period [s], amplitude) of a sustained regular oscillation of x over t, or None."""
    if len(t) < 8:
        return None
    p = np.polyfit(t - t[0], x, 1)
    d = x - np.polyval(p, t - t[0])
    amp = math.sqrt(2.0) * float(np.sqrt(np.mean(d**2)))  # a sine's amplitude from its RMS
    if amp < amp_min:
        return None
    tc = _crossings(t, d)
    if len(tc) < st.min_crossings:
        return None
    half = np.diff(tc)
    if float(np.std(half)) > st.max_period_cv * float(np.mean(half)):
        return None
    period = 2.0 * float(np.mean(half))
    ph = 2.0 * np.pi * (t - t[0]) / period
    basis = np.column_stack([np.sin(ph), np.cos(ph)])
    coef, *_ = np.linalg.lstsq(basis, d, rcond=None)
    if float(np.sum((d - basis @ coef) ** 2)) > (1.0 - st.min_fit) * float(np.sum(d**2)):
        return None
    mid = len(d) // 2
    r1, r2 = float(np.sqrt(np.mean(d[:mid] ** 2))), float(np.sqrt(np.mean(d[mid:] ** 2)))
    if r1 <= 0.0 or r2 / r1 < st.min_decay_ratio:
        return None
    return period, amp


def _fmt(channel: str, v: float) -> str:
    return f"{math.degrees(v):.3g} deg" if channel == "course" else f"{v:.3g} {_UNITS[channel]}"


def judge(traj: Any, settings: VerdictSettings = VerdictSettings()) -> Verdict:
    """The verdict of a run (see the module docstring for the rules).

    Parameters
    ----------
    traj : Trajectory
        The run.
    settings : VerdictSettings
        Thresholds.

    Returns
    -------
    Verdict
    """
    t = traj.t
    if traj.diverged:
        return Verdict("diverged", f"diverged at t = {t[-1]:.1f} s: {traj.reason}",
                       {"reason": traj.reason, "t": float(t[-1])})
    dur = float(t[-1] - t[0])
    t0 = float(t[-1] - min(dur, max(settings.window_min, settings.window_fraction * dur)))
    w = t >= t0
    ev: dict[str, Any] = {"window_s": [t0, float(t[-1])]}
    sat = saturation(traj, since=t0)
    share, worst = max((sat[nm]["position"], nm) for nm in INPUT_NAMES)
    sat_note = f"; {worst} on its limit {100 * share:.0f} % of the final window" if share > 0.01 else ""
    # limit cycle, over the (longer) cycle window: tracking errors first, then the inputs
    tc0 = float(t[-1] - min(dur, max(settings.cycle_window_min, settings.cycle_window_fraction * dur)))
    wc = t >= tc0
    tw = t[wc]
    ev["cycle_window_s"] = [tc0, float(t[-1])]
    for ch in CHANNELS:
        y, ref = channel_series(traj, ch)
        cyc = _cycle(tw, (ref - y)[wc], settings.amplitude[ch], settings)
        if cyc is not None:
            ev.update(channel=ch, period_s=cyc[0], amplitude=cyc[1], input=worst, share=share)
            return Verdict("limit cycle", f"{ch} cycles: period {cyc[0]:.3g} s, amplitude {_fmt(ch, cyc[1])}{sat_note}",
                           ev)
    span = np.where(traj.u_max - traj.u_min > 0, traj.u_max - traj.u_min, 1.0)
    for i, nm in enumerate(INPUT_NAMES):
        cyc = _cycle(tw, traj.u[wc, i] / span[i], settings.input_amplitude, settings)
        if cyc is not None:
            ev.update(channel=nm, period_s=cyc[0], amplitude=cyc[1] * span[i], input=worst, share=share)
            return Verdict("limit cycle", f"{nm} cycles: period {cyc[0]:.3g} s, amplitude {100 * cyc[1]:.2g} % of "
                           f"its span{sat_note}", ev)
    tw = t[w]
    if share > settings.saturation_share:
        ev.update(input=worst, share=share)
        return Verdict("saturated", f"{worst} on its limit {100 * share:.0f} % of the final window", ev)
    for ch, ref_idx in CHANNELS.items():
        y, ref = channel_series(traj, ch)
        err = (ref - y)[w]
        st = traj.reference.step_of(ref_idx) if traj.reference is not None else None
        band = max(settings.settle_floor[ch], settings.settle_fraction * abs(st[1]) if st else 0.0,
                   settings.scatter_factor * float(np.std(err)))
        mean = float(np.mean(err))
        trend = float(np.polyfit(tw - tw[0], err, 1)[0] * (tw[-1] - tw[0])) if len(tw) > 2 else 0.0
        if abs(mean) > band or abs(trend) > band:
            ev.update(channel=ch, mean_error=mean, trend=trend, band=band)
            return Verdict("not settled", f"{ch} still moving: mean error {_fmt(ch, mean)}, trend {_fmt(ch, trend)} "
                           f"over the final {tw[-1] - tw[0]:.0f} s (band {_fmt(ch, band)})", ev)
    return Verdict("settled", "every channel within its band over the final window" + sat_note, ev)
