"""A verdict per run, read from its signals, with one evidence entry per finding.

Every check below runs on every run; each failing check is a *finding* ``{"verdict", "kind", "channel",
"value", "limit", "unit"}`` (SI units, radians). The run's verdict is the verdict of its worst finding, in the
order of :data:`VERDICTS` (``diverged`` worst), and ``settled`` if there is none; :attr:`Verdict.evidence`
lists every finding, worst first (by verdict, then by how far past its limit), and :attr:`Verdict.detail`
is the one-line summary. Signals: the tracking errors (altitude [m], course [rad], airspeed [m/s]), the
attitudes ``phi`` and ``theta`` [rad] and the applied inputs ``delta_e``, ``delta_a``, ``delta_r`` [rad],
``delta_t`` [-].

``diverged`` (kind ``diverged``)
    The harness stopped the run (non-finite state, ground, stall, attitude); the detail gives its reason.
``limit cycle`` (kind ``cycle``; value: amplitude, limit: the channel's cycle amplitude)
    An error, an attitude or an input oscillates, sustained and regular, over the cycle window: its detrended
    signal crosses zero at least ``min_crossings`` times at regular intervals (coefficient of variation of
    the half periods at most ``max_period_cv``), a sinusoid at that period explains at least ``min_fit`` of
    its variance, its amplitude is above the channel's threshold (``amplitude``, ``attitude_amplitude``,
    ``input_amplitude`` of the span) and its second half keeps ``min_decay_ratio`` of the first half's RMS.
    Turbulence and sensor noise give irregular crossings and a poor fit (at most 76 % of the variance
    explained over 24 s windows of the Aerosonde in moderate turbulence, against 96 % for the limit cycle of
    the 30 %-heavier Aerosonde's PID altitude hold). An input cycling faster than ``chatter_hz / 2`` (e.g. at
    two samples' period) is chattering, not a limit cycle.
``chattering`` (kinds ``reversals``, ``rate limit``)
    An actuator, over the final window, reverses direction by more than ``chatter_hysteresis`` (1 %) of its
    span more often than ``chatter_hz`` (10) times a second (:func:`~fwctl.sim.verdict_stats.reversal_rate`),
    or sits on its rate limit (within 0.5 % of it, :func:`fwctl.sim.metrics.saturation`) more than
    ``chatter_rate_share`` (10 %) of the time while reversing more than ``chatter_hz / 2`` times a second.
    Measured: the Aerosonde PID on EKF estimates reverses its elevator 16-19 times a second (14 deg peak to
    peak in calm air), the LQR's rudder in turbulence 14-17 times; the designs called settled reverse at most
    9 times a second (the LQR's rudder on EKF estimates in calm air).
``saturated`` (kinds ``position limit``, ``rate limit``)
    An input sits on a position limit (within 0.5 % of its span) or on its rate limit for more than
    ``saturation_share`` of the final window.
``lightly damped`` (kind ``damping``; value: zeta, limit: ``zeta_min``)
    A residual oscillation of an attitude or a tracking error, after the last commanded change, has a damping
    ratio below ``zeta_min``: the matrix-pencil modes (:func:`~fwctl.sim.verdict_stats.damped_modes`) of the
    signal from the end of the last step to the end of the run, a mode counting when its amplitude is at
    least the channel's threshold and ``mode_noise_factor`` times the detrended RMS over the final window (so
    that in turbulence only a ringing that stands out of the wander counts).
``not settled`` (kinds ``too short``, ``offset``, ``trend``, ``wander``)
    A tracked channel is not inside its band at the end. The band is fixed before the run: 2 %
    (``settle_fraction``) of the commanded step, at least the channel's floor (``settle_floor``).
    ``too short``: the run ends less than ``window_min`` after the last commanded change (a final window that
    would start during the change is shortened to start at its end otherwise). ``offset`` and
    ``trend``: the mean error or its change over the final window passes the band by more than its
    significance margin (:func:`~fwctl.sim.verdict_stats.drift_test`: 3 and 5 standard deviations of the
    detrended error over the noise window, the last ``noise_windows`` final windows, so that stationary
    turbulent wander is not read as a drift). ``wander``: the error's RMS over the final window exceeds the
    band plus the turbulence allowance, ``wander_allowance`` times the RMS over the run of the gust that drives
    the channel (body w for altitude, body v over the airspeed for course, body u for airspeed): an
    oscillation, regular or not, that the band does not hold.
``settled``
    None of the above.

The final window is the last ``window_fraction`` of the run, at least ``window_min`` seconds; the cycle
window the last ``cycle_window_fraction``, at least ``cycle_window_min`` seconds (longer, to see several
periods).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.state import Obs, Wind, X
from fwctl.sim.metrics import CHANNELS, INPUT_NAMES, channel_series, saturation
from fwctl.sim.verdict_stats import damped_modes, drift_test, reversal_rate, ringing

__all__ = ["VERDICTS", "Verdict", "VerdictSettings", "VerdictTally", "judge", "tally"]

#: The verdicts, worst first: a run's verdict is that of its worst finding.
VERDICTS: tuple[str, ...] = ("diverged", "limit cycle", "chattering", "saturated", "lightly damped", "not settled",
                             "settled")  # fmt: skip

_UNITS = {"altitude": "m", "course": "rad", "airspeed": "m/s", "phi": "rad", "theta": "rad", "delta_e": "rad",
          "delta_a": "rad", "delta_r": "rad", "delta_t": "-"}  # fmt: skip
_ANGLES = {"course", "phi", "theta", "delta_e", "delta_a", "delta_r"}
_ATTITUDES = {"phi": X.PHI, "theta": X.THETA}
_GUST = {"altitude": Wind.WG, "course": Wind.VG, "airspeed": Wind.UG}


def _thresholds(default: dict[str, float]):  # noqa: ANN202 - a dataclass field factory
    return field(default_factory=lambda: dict(default))


@dataclass(frozen=True)
class VerdictSettings:
    """Thresholds of :func:`judge` (module docstring).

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
    noise_windows : float
        Length of the noise window of the drift test, in final windows (>= 2) [-].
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
        Smallest cycle or mode amplitude per tracked channel [m, rad, m/s].
    attitude_amplitude : float
        Smallest cycle or mode amplitude of an attitude [rad].
    input_amplitude : float
        Smallest cycle amplitude of an input, as a fraction of its span [-].
    zeta_min : float
        Damping ratio below which a residual oscillation is lightly damped [-].
    mode_noise_factor : float
        A lightly damped mode's amplitude must also reach this many RMS of the detrended signal over the final
        window (the wander turbulence leaves), so that a mode fitted to the wander itself does not count [-].
    chatter_rate_share : float
        Share of the final window on the rate limit above which a reversing actuator chatters [-].
    chatter_hz : float
        Reversals per second above which an actuator chatters [1/s].
    chatter_hysteresis : float
        Smallest swing counted as a reversal, as a fraction of the span [-].
    saturation_share : float
        Share of the final window on a position or rate limit above which the run is ``saturated`` [-].
    settle_fraction : float
        Settling band as a fraction of the commanded step [-].
    settle_floor : dict of str to float
        Smallest settling band per tracked channel [m, rad, m/s] (also the band of channels without a step).
    wander_allowance : dict of str to float
        RMS error allowed beyond the band per RMS of the channel's gust: altitude [m per m/s] (i.e. [s]),
        course [rad per rad of v-gust / airspeed], airspeed [-].
    """

    window_fraction: float = 0.25
    window_min: float = 5.0
    cycle_window_fraction: float = 0.4
    cycle_window_min: float = 10.0
    noise_windows: float = 2.0
    min_crossings: int = 6
    max_period_cv: float = 0.25
    min_fit: float = 0.85
    min_decay_ratio: float = 0.7
    amplitude: dict[str, float] = _thresholds({"altitude": 0.5, "course": math.radians(0.5), "airspeed": 0.25})
    attitude_amplitude: float = math.radians(1.0)
    input_amplitude: float = 0.02
    zeta_min: float = 0.1
    mode_noise_factor: float = 4.0
    chatter_rate_share: float = 0.1
    chatter_hz: float = 10.0
    chatter_hysteresis: float = 0.01
    saturation_share: float = 0.2
    settle_fraction: float = 0.02
    settle_floor: dict[str, float] = _thresholds({"altitude": 0.5, "course": math.radians(0.5), "airspeed": 0.2})
    wander_allowance: dict[str, float] = _thresholds({"altitude": 2.0, "course": 2.0, "airspeed": 3.0})

    def __post_init__(self) -> None:
        for name in ("window_fraction", "cycle_window_fraction", "max_period_cv", "min_fit", "min_decay_ratio",
                     "input_amplitude", "saturation_share", "settle_fraction", "zeta_min",
                     "chatter_rate_share", "chatter_hysteresis"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < v <= 1.0):
                raise ValueError(f"VerdictSettings.{name} must be in (0, 1], got {v!r}")
        for name in ("window_min", "cycle_window_min", "attitude_amplitude", "chatter_hz", "mode_noise_factor"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"VerdictSettings.{name} must be positive, got {getattr(self, name)!r}")
        if not self.noise_windows >= 2.0:
            raise ValueError(f"VerdictSettings.noise_windows must be >= 2, got {self.noise_windows!r}")
        if int(self.min_crossings) < 2:
            raise ValueError(f"VerdictSettings.min_crossings must be >= 2, got {self.min_crossings!r}")
        for d in (self.amplitude, self.settle_floor):
            if set(d) != set(CHANNELS) or not all(v > 0.0 for v in d.values()):
                raise ValueError(f"VerdictSettings: thresholds needed for {sorted(CHANNELS)}, positive; got {d!r}")
        if set(self.wander_allowance) != set(CHANNELS) or not all(v >= 0.0 for v in self.wander_allowance.values()):
            raise ValueError(
                f"VerdictSettings.wander_allowance needs {sorted(CHANNELS)}, >= 0; got {self.wander_allowance!r}"
            )


@dataclass(frozen=True)
class Verdict:
    """The verdict of one run.

    Attributes
    ----------
    verdict : str
        One of :data:`VERDICTS`.
    detail : str
        One line: the worst finding with its numbers (e.g. ``"theta lightly damped: zeta 0.071 at 2.18 rad/s
        (limit 0.1)"``), then the other failing channels.
    evidence : list of dict
        One entry per finding, worst first: ``verdict``, ``kind``, ``channel``, ``value``, ``limit``, ``unit``
        (SI units, radians) and, for some kinds, more numbers (``period_s``, ``wn``, ``mean_error``, ...).
    windows : dict
        ``window_s``, ``cycle_window_s`` and ``noise_window_s`` ([t0, t1] [s]) the checks read.
    """

    verdict: str
    detail: str
    evidence: list[dict[str, Any]]
    windows: dict[str, list[float]]


def _crossings(t: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Times of the sign changes of x (linear interpolation)."""
    s = np.signbit(x)
    idx = np.flatnonzero(s[1:] != s[:-1])
    if len(idx) == 0:
        return np.zeros(0)
    x0, x1 = x[idx], x[idx + 1]
    frac = np.where(x1 != x0, x0 / (x0 - x1), 0.5)
    return t[idx] + frac * (t[idx + 1] - t[idx])


def _cycle(
    t: NDArray[np.float64], x: NDArray[np.float64], amp_min: float, st: VerdictSettings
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
    if channel in _ANGLES:
        return f"{math.degrees(v):.3g} deg"
    return f"{v:.3g}" if _UNITS[channel] == "-" else f"{v:.3g} {_UNITS[channel]}"


def _finding(
    verdict: str,
    kind: str,
    channel: str,
    value: float,
    limit: float,
    unit: str,
    note: str,
    badness: float,
    **more: float,
) -> dict[str, Any]:
    return {
        "verdict": verdict,
        "kind": kind,
        "channel": channel,
        "value": float(value),
        "limit": float(limit),
        "unit": unit,
        **{k: float(v) for k, v in more.items()},
        "_note": note,
        "_bad": float(badness),
    }


def _detrended_rms(t: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    p = np.polyfit(t - t[0], x, 1)
    return _rms(x - np.polyval(p, t - t[0]))


def _rms(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(x**2))) if len(x) else 0.0


def _signals(traj: Any) -> dict[str, NDArray[np.float64]]:
    """Tracking errors and attitudes, by channel name."""
    out = {}
    for ch in CHANNELS:
        y, ref = channel_series(traj, ch)
        out[ch] = ref - y
    for nm, i in _ATTITUDES.items():
        out[nm] = traj.x[:, i]
    return out


def _limit_cycles(
    traj: Any, sig: dict[str, NDArray[np.float64]], wc: NDArray[np.bool_], st: VerdictSettings
) -> list[dict[str, Any]]:
    tw = traj.t[wc]
    out = []
    span = np.where(traj.u_max - traj.u_min > 0, traj.u_max - traj.u_min, 1.0)
    series = [(ch, x[wc], st.amplitude.get(ch, st.attitude_amplitude)) for ch, x in sig.items()]
    series += [(nm, traj.u[wc, i], st.input_amplitude * span[i]) for i, nm in enumerate(INPUT_NAMES)]
    for ch, x, amp_min in series:
        cyc = _cycle(tw, x, amp_min, st)
        if cyc is not None and not (ch in INPUT_NAMES and 2.0 / cyc[0] > st.chatter_hz):  # faster: chattering
            out.append(_finding("limit cycle", "cycle", ch, cyc[1], amp_min, _UNITS[ch],
                                f"{ch} cycles: period {cyc[0]:.3g} s, amplitude {_fmt(ch, cyc[1])}", cyc[1] / amp_min,
                                period_s=cyc[0]))  # fmt: skip
    return out


def _actuators(traj: Any, t0: float, st: VerdictSettings) -> list[dict[str, Any]]:
    """Chattering and saturation findings over the final window [t0, end]."""
    sat = saturation(traj, since=t0)
    w = traj.t >= t0
    tw = traj.t[w]
    span = np.where(traj.u_max - traj.u_min > 0, traj.u_max - traj.u_min, 1.0)
    out = []
    for i, nm in enumerate(INPUT_NAMES):
        rev = reversal_rate(tw, traj.u[w, i], st.chatter_hysteresis * span[i])
        rate_share, pos_share = sat[nm]["rate"], sat[nm]["position"]
        if rev > st.chatter_hz:
            out.append(_finding("chattering", "reversals", nm, rev, st.chatter_hz, "1/s",
                                f"{nm} chatters: {rev:.3g} reversals/s (limit {st.chatter_hz:g}), on its rate limit "
                                f"{100 * rate_share:.0f} % of the final window", rev / st.chatter_hz,
                                rate_share=rate_share))  # fmt: skip
        elif rate_share > st.chatter_rate_share and rev > 0.5 * st.chatter_hz:
            out.append(_finding("chattering", "rate limit", nm, rate_share, st.chatter_rate_share, "-",
                                f"{nm} chatters on its rate limit {100 * rate_share:.0f} % of the final window "
                                f"({rev:.3g} reversals/s)", rate_share / st.chatter_rate_share,
                                reversals_hz=rev))  # fmt: skip
        elif rate_share > st.saturation_share:
            out.append(_finding("saturated", "rate limit", nm, rate_share, st.saturation_share, "-",
                                f"{nm} on its rate limit {100 * rate_share:.0f} % of the final window",
                                rate_share / st.saturation_share))  # fmt: skip
        if pos_share > st.saturation_share:
            out.append(_finding("saturated", "position limit", nm, pos_share, st.saturation_share, "-",
                                f"{nm} on its limit {100 * pos_share:.0f} % of the final window",
                                pos_share / st.saturation_share))  # fmt: skip
    return out


def _step_end(traj: Any) -> float:
    """End of the last commanded change [s] (the run's start without one)."""
    ref = getattr(traj, "reference", None)
    steps = getattr(ref, "steps", ()) if ref is not None else ()
    return max((s.time + s.ramp for s in steps), default=float(traj.t[0]))


def _damping(
    traj: Any, sig: dict[str, NDArray[np.float64]], t_seg: float, t0: float, st: VerdictSettings
) -> list[dict[str, Any]]:
    seg = traj.t >= t_seg
    w = traj.t >= t0
    out = []
    for ch, x in sig.items():
        floor = st.mode_noise_factor * (_detrended_rms(traj.t[w], x[w]) if np.count_nonzero(w) > 2 else 0.0)
        amp_min = max(st.amplitude.get(ch, st.attitude_amplitude), floor)
        best = None
        for m in damped_modes(traj.t[seg], x[seg]):
            if m.amplitude < amp_min or m.zeta >= st.zeta_min:
                continue
            wd = m.wn * math.sqrt(max(1.0 - m.zeta**2, 0.0))
            seen = ringing(traj.t[seg], x[seg], wd, amp_min)  # the ringing must be visible, peak after peak
            if seen is not None and seen[0] < st.zeta_min and (best is None or seen[0] < best[0]):
                best = (seen[0], m.wn, seen[1], seen[2])
        if best is not None:
            zeta, wn, n_half, peak = best
            out.append(_finding("lightly damped", "damping", ch, zeta, st.zeta_min, "-",
                                f"{ch} lightly damped: zeta {zeta:.2g} at {wn:.3g} rad/s over {n_half} half cycles, "
                                f"first peak {_fmt(ch, peak)} (limit {st.zeta_min:g})",
                                (st.zeta_min - zeta) / st.zeta_min + 1.0, wn=wn, amplitude=peak,
                                half_cycles=n_half))  # fmt: skip
    return out


def _settling(
    traj: Any, sig: dict[str, NDArray[np.float64]], t0: float, t_noise: float, t_step: float, st: VerdictSettings
) -> list[dict[str, Any]]:
    out = []
    w = traj.t >= t0
    span_s = float(traj.t[-1] - t0)
    if t0 < t_step:
        after = max(float(traj.t[-1]) - t_step, 0.0)
        why = (f"the run ends {after:.3g} s after the commanded change (at t = {t_step:.3g} s), less than the "
               f"{st.window_min:g} s final window" if float(traj.t[-1]) > t_step else
               f"the run ends at t = {float(traj.t[-1]):.3g} s, before the commanded change at t = {t_step:.3g} s")
        out.append(_finding("not settled", "too short", "run", after, st.window_min, "s", why, 10.0))
    va = max(float(np.mean(traj.y[:, Obs.VA])), 1.0)
    for ch, ref_idx in CHANNELS.items():
        e = sig[ch]
        step = traj.reference.step_of(ref_idx) if getattr(traj, "reference", None) is not None else None
        band = max(st.settle_floor[ch], st.settle_fraction * abs(step[1]) if step else 0.0)
        d = drift_test(traj.t, e, t0, t_noise)
        if abs(d.mean) > band + d.mean_margin:
            out.append(_finding("not settled", "offset", ch, d.mean, band + d.mean_margin, _UNITS[ch],
                                f"{ch} off its reference: mean error {_fmt(ch, d.mean)} over the final {span_s:.0f} s "
                                f"(band {_fmt(ch, band)} + {_fmt(ch, d.mean_margin)} of wander)",
                                abs(d.mean) / (band + d.mean_margin), band=band, scatter=d.scatter))  # fmt: skip
        if abs(d.trend) > band + d.trend_margin:
            out.append(_finding("not settled", "trend", ch, d.trend, band + d.trend_margin, _UNITS[ch],
                                f"{ch} still moving: trend {_fmt(ch, d.trend)} over the final {span_s:.0f} s "
                                f"(band {_fmt(ch, band)} + {_fmt(ch, d.trend_margin)} of wander)",
                                abs(d.trend) / (band + d.trend_margin), band=band, scatter=d.scatter))  # fmt: skip
        gust = _rms(traj.wind[:, _GUST[ch]]) if getattr(traj, "wind", None) is not None else 0.0
        allow = st.wander_allowance[ch] * (gust / va if ch == "course" else gust)
        rms = _rms(e[w])
        if rms > band + allow:
            out.append(_finding("not settled", "wander", ch, rms, band + allow, _UNITS[ch],
                                f"{ch} wanders: RMS error {_fmt(ch, rms)} over the final {span_s:.0f} s (band "
                                f"{_fmt(ch, band)} + {_fmt(ch, allow)} for turbulence)", rms / (band + allow),
                                band=band))  # fmt: skip
    return out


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
    st = settings
    t = traj.t
    dur = float(t[-1] - t[0])
    tw = min(dur, max(st.window_min, st.window_fraction * dur))
    t0 = float(t[-1] - tw)
    tc0 = float(t[-1] - min(dur, max(st.cycle_window_min, st.cycle_window_fraction * dur)))
    t_step = _step_end(traj)
    if t0 < t_step and float(t[-1]) - t_step >= st.window_min:  # judge only what follows the commanded change
        t0, tw = t_step, float(t[-1]) - t_step
    t_noise = max(float(t[0]), min(t0, float(t[-1] - st.noise_windows * tw)))
    windows = {"window_s": [t0, float(t[-1])], "cycle_window_s": [tc0, float(t[-1])],
               "noise_window_s": [t_noise, float(t[-1])]}  # fmt: skip
    found: list[dict[str, Any]] = []
    if traj.diverged:
        found.append(_finding("diverged", "diverged", "run", float(t[-1]), dur, "s",
                              f"diverged at t = {t[-1]:.1f} s: {traj.reason}", 1.0))  # fmt: skip
        found[-1]["reason"] = traj.reason
    else:
        sig = _signals(traj)
        found += _limit_cycles(traj, sig, t >= tc0, st)
        found += _actuators(traj, t0, st)
        found += _damping(traj, sig, min(t_step, t0), t0, st)
        found += _settling(traj, sig, t0, t_noise, t_step, st)
    rank = {v: i for i, v in enumerate(VERDICTS)}
    found.sort(key=lambda f: (rank[f["verdict"]], -f["_bad"]))
    notes = [f.pop("_note") for f in found]
    for f in found:
        f.pop("_bad")
    if not found:
        return Verdict("settled", "every channel within its band over the final window", [], windows)
    others = list(dict.fromkeys(f"{f['channel']} {f['verdict']}" for f in found[1:]))
    detail = notes[0] + (f"; also {', '.join(others)}" if others else "")
    return Verdict(found[0]["verdict"], detail, found, windows)


@dataclass(frozen=True)
class VerdictTally:
    """The verdicts of one case flown over several seeds.

    Attributes
    ----------
    verdict : str
        The majority verdict (a tie goes to the worse verdict, in the order of :data:`VERDICTS`; ``error``,
        a run that raised, is worse than any).
    count : int
        Runs with that verdict.
    n : int
        Runs.
    counts : dict of str to int
        Runs per verdict, worst first.
    """

    verdict: str
    count: int
    n: int
    counts: dict[str, int]

    @property
    def label(self) -> str:
        """``"settled 5/5"``, ``"not settled 2/5"``; the bare verdict for a single run."""
        return self.verdict if self.n == 1 else f"{self.verdict} {self.count}/{self.n}"

    def to_json(self) -> dict[str, Any]:
        """``verdict``, ``count``, ``n``, ``counts`` and ``label``."""
        return {"verdict": self.verdict, "count": self.count, "n": self.n, "counts": dict(self.counts),
                "label": self.label}  # fmt: skip


def _rank(verdict: str) -> int:
    return -1 if verdict not in VERDICTS else VERDICTS.index(verdict)


def tally(verdicts: Iterable[str]) -> VerdictTally:
    """Majority verdict of the runs of one case (e.g. one per turbulence seed), with its count.

    Parameters
    ----------
    verdicts : iterable of str
        One verdict per run (:data:`VERDICTS` or ``error``).

    Returns
    -------
    VerdictTally

    Raises
    ------
    ValueError
        No verdicts, or an unknown one.
    """
    c = Counter(verdicts)
    if not c:
        raise ValueError("tally needs at least one verdict")
    if unknown := set(c) - set(VERDICTS) - {"error"}:
        raise ValueError(f"unknown verdicts {sorted(unknown)}; valid: {', '.join(VERDICTS)}, error")
    order = sorted(c, key=lambda v: (-c[v], _rank(v)))
    return VerdictTally(order[0], c[order[0]], sum(c.values()), {v: c[v] for v in sorted(c, key=_rank)})
