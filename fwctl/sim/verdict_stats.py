"""Signal statistics behind the verdicts (:mod:`fwctl.sim.verdict`): a drift test for correlated samples,
damped modes of a response (matrix pencil), and input reversals.

Drift of a correlated signal. In turbulence a tracking error wanders: its samples are correlated over seconds
(measured on the Cessna 172 in light turbulence, 600 s runs: 1/e correlation times 1.6-4.9 s for the altitude,
course and airspeed errors of the PID and the MPC, against 4.8-10.8 s for the gusts themselves), so a 15 s
window holds only a few independent samples and its least-squares trend and mean scatter by several standard
deviations of the window's own spread; a smooth stationary signal over a window shorter than its correlation
time looks like a ramp, and nothing *inside* the window tells the two apart. :func:`drift_test` therefore
measures the wander on a longer record (the noise window, at least twice the final window): the standard
deviation ``s`` of the linearly detrended error there, and calls a mean or a trend over the final window
significant only when it exceeds ``z_mean s`` or ``z_trend s``. The factors were calibrated on stationary
Gauss-Markov signals (first- and second-order) with 1/e correlation times up to a third of the final window:
``z_trend = 5`` and ``z_mean = 3`` keep the false "drifting" rate at or below 5 % (at most 4 % measured;
``tests/test_verdict_calibration.py`` measures it on 400 seeds per case). A pure ramp has no detrended spread,
so a creep in calm air is significant at any size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Drift", "DampedMode", "drift_test", "damped_modes", "ringing", "reversal_rate", "Z_MEAN", "Z_TREND"]

#: Significance factors of :func:`drift_test` (module notes).
Z_MEAN = 3.0
Z_TREND = 5.0


@dataclass(frozen=True)
class Drift:
    """Mean and trend of a signal over a final window, with the wander they are judged against.

    Attributes
    ----------
    mean : float
        Mean over the final window [signal unit].
    trend : float
        Least-squares slope times the final window's length: the change over the window [signal unit].
    scatter : float
        Standard deviation of the linearly detrended signal over the noise window [signal unit].
    mean_margin, trend_margin : float
        ``Z_MEAN scatter`` and ``Z_TREND scatter``: how far beyond the band a mean or a trend must reach to
        count [signal unit].
    """

    mean: float
    trend: float
    scatter: float
    mean_margin: float
    trend_margin: float


def _detrended_std(t: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    if len(t) < 3:
        return 0.0
    tc = t - t.mean()
    den = float(tc @ tc)
    slope = float(tc @ (x - x.mean())) / den if den > 0 else 0.0
    return float(np.std(x - x.mean() - slope * tc))


def drift_test(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    t_final: float,
    t_noise: float,
    z_mean: float = Z_MEAN,
    z_trend: float = Z_TREND,
) -> Drift:
    """Mean and trend of ``x`` over ``t >= t_final``, judged against its wander over ``t >= t_noise``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time [s], increasing.
    x : ndarray, shape (n,)
        Signal (e.g. a tracking error).
    t_final : float
        Start of the final window [s].
    t_noise : float
        Start of the noise window [s] (at most ``t_final``).
    z_mean, z_trend : float
        Significance factors (module notes).

    Returns
    -------
    Drift
    """
    if t_noise > t_final:
        raise ValueError(f"the noise window must contain the final window: t_noise {t_noise} > t_final {t_final}")
    w = t >= t_final
    tw, xw = t[w], x[w]
    mean = float(np.mean(xw)) if len(xw) else 0.0
    trend = 0.0
    if len(tw) > 2:
        tc = tw - tw.mean()
        trend = float(tc @ (xw - mean)) / float(tc @ tc) * float(tw[-1] - tw[0])
    n = t >= t_noise
    s = _detrended_std(t[n], x[n])
    return Drift(mean, trend, s, z_mean * s, z_trend * s)


@dataclass(frozen=True)
class DampedMode:
    """One oscillatory mode of a response.

    Attributes
    ----------
    wn : float
        Natural frequency [rad/s].
    zeta : float
        Damping ratio [-] (negative: growing).
    amplitude : float
        Amplitude at the start of the analysed segment [signal unit].
    share : float
        Share of the detrended segment's energy this mode reproduces on its own [-].
    """

    wn: float
    zeta: float
    amplitude: float
    share: float


def damped_modes(
    t: NDArray[np.float64], x: NDArray[np.float64], order: int = 8, dt_fit: float = 0.05, w_min: float = 0.3
) -> list[DampedMode]:
    """Oscillatory modes of a sampled response, by the matrix-pencil method (Hua & Sarkar 1990).

    The segment is resampled every ``dt_fit`` (linear interpolation) and its mean removed; a Hankel matrix of
    pencil parameter ``L = N / 3`` (at most 100) is truncated to its ``order`` leading right singular vectors
    (eigenvectors of its Gram matrix), whose pencil gives the poles ``z_i``; the amplitudes are the
    least-squares fit of the ``z_i^k``. Only complex pairs with a damped natural frequency between ``w_min`` and
    half the resampled Nyquist frequency are returned.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time [s], increasing.
    x : ndarray, shape (n,)
        Response.
    order : int
        Model order (number of poles, real or complex).
    dt_fit : float
        Resampling period [s].
    w_min : float
        Slowest damped frequency returned [rad/s].

    Returns
    -------
    list of DampedMode
        Sorted by decreasing amplitude.
    """
    if len(t) < 4 or t[-1] - t[0] < 20 * dt_fit:
        return []
    tf = np.arange(t[0], t[-1], dt_fit)
    y = np.interp(tf, t, x)
    y = y - y.mean()
    energy = float(y @ y)
    n = len(y)
    L = min(n // 3, 100)
    if energy <= 0.0 or L <= order:
        return []
    Y = np.ascontiguousarray(np.lib.stride_tricks.sliding_window_view(y, L + 1))  # (n - L, L + 1) Hankel
    ev, vecs = np.linalg.eigh(Y.T @ Y)  # right singular vectors, singular values squared (ascending)
    ev, vecs = ev[::-1], vecs[:, ::-1]
    m = min(order, int(np.sum(ev > 1e-18 * ev[0])))
    if m < 2:
        return []
    v = vecs[:, :m]  # (L + 1, m)
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    z = z[np.abs(z) > 1e-12]
    basis = np.vander(z, n, increasing=True).T  # (n, m): z_i ** k
    c, *_ = np.linalg.lstsq(basis, y.astype(complex), rcond=None)
    out = []
    for j, (zi, ci) in enumerate(zip(z, c, strict=True)):
        if zi.imag <= 0.0:
            continue
        s = np.log(zi) / dt_fit
        wd = abs(s.imag)
        if not w_min <= wd <= 0.5 * math.pi / dt_fit:
            continue
        wn = abs(s)
        part = 2.0 * np.real(ci * basis[:, j])
        out.append(DampedMode(float(wn), float(-s.real / wn), float(2.0 * abs(ci)), float(part @ part) / energy))
    return sorted(out, key=lambda md: -md.amplitude)


def ringing(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    wd: float,
    amp_min: float,
    min_half_cycles: int = 5,
    max_period_cv: float = 0.25,
) -> tuple[float, int, float] | None:
    """Damping ratio of a visible ringing at ``wd``, by the logarithmic decrement of its peaks.

    The signal is band-passed around ``wd`` (second-order Butterworth from ``wd / 2`` to ``2 wd``, forward and
    backward); the peaks between its zero crossings, from the first on, must keep alternating at half periods
    within ``max_period_cv`` of ``pi / wd`` and at least ``amp_min`` for ``min_half_cycles`` half cycles. The
    damping ratio follows from the mean logarithmic decrement per half cycle ``d``:
    ``zeta = d / sqrt(pi^2 + d^2)``. A transient that is not a ringing (a saturated plateau, a single
    overshoot) leaves too few such half cycles and returns None.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time [s], uniformly sampled.
    x : ndarray, shape (n,)
        Response.
    wd : float
        Damped frequency of the candidate mode [rad/s].
    amp_min : float
        Smallest peak counted [signal unit].
    min_half_cycles : int
        Consecutive half cycles needed.
    max_period_cv : float
        Largest relative deviation of a half period from ``pi / wd`` [-].

    Returns
    -------
    tuple (zeta, half cycles, first peak) or None
    """
    from scipy.signal import butter, filtfilt

    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    nyq = math.pi / dt if dt > 0 else 0.0
    if dt <= 0 or 2.0 * wd >= 0.9 * nyq or len(t) < 30:
        return None
    b, a = butter(2, [0.5 * wd / nyq, 2.0 * wd / nyq], btype="band")
    y = filtfilt(b, a, x - np.mean(x))
    z = np.flatnonzero(np.signbit(y[1:]) != np.signbit(y[:-1]))
    best: list[float] = []
    run: list[float] = []
    half = math.pi / wd
    for i0, i1 in zip(z[:-1], z[1:], strict=True):
        peak = float(np.max(np.abs(y[i0 : i1 + 1])))
        ok = abs((t[i1] - t[i0]) - half) <= max_period_cv * half and peak >= amp_min
        run = run + [peak] if ok else []
        if len(run) > len(best):
            best = run
    if len(best) < min_half_cycles:
        return None
    d = float(np.mean(np.log(np.asarray(best[:-1]) / np.asarray(best[1:]))))
    return d / math.sqrt(math.pi**2 + d**2), len(best), best[0]


def reversal_rate(t: NDArray[np.float64], u: NDArray[np.float64], hysteresis: float) -> float:
    """Direction reversals per second of a signal, counting only swings larger than ``hysteresis``.

    A reversal is counted when the signal retreats by more than ``hysteresis`` from its running extreme
    (a Schmitt-trigger turning-point count), so sensor-noise dither below the hysteresis is not counted.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time [s].
    u : ndarray, shape (n,)
        Signal (e.g. an actuator position).
    hysteresis : float
        Smallest swing counted [signal unit], positive.

    Returns
    -------
    float
        Reversals per second [1/s].
    """
    if hysteresis <= 0.0:
        raise ValueError(f"hysteresis must be positive, got {hysteresis!r}")
    if len(u) < 3 or t[-1] <= t[0]:
        return 0.0
    count, direction, hi, lo = 0, 0, float(u[0]), float(u[0])
    for v in u[1:].tolist():
        hi, lo = max(hi, v) if direction >= 0 else hi, min(lo, v) if direction <= 0 else lo
        if direction >= 0 and hi - v > hysteresis:  # turned down
            count += direction > 0
            direction, lo = -1, v
        elif direction <= 0 and v - lo > hysteresis:  # turned up
            count += direction < 0
            direction, hi = 1, v
    return count / float(t[-1] - t[0])
