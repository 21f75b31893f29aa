"""The fixed-wing-gym metrics and their aggregation, exactly as docs/x8.md section 10 defines them.

Per episode (``FixedWingAircraft.get_metric``), from the errors E_0 .. E_K, the goal flags G_0 .. G_K and
the recorded commands c_0 .. c_{K-1}:

* success[x]: some i >= 99 has G^x_{i-99} .. G^x_i all true; settling_time[x] the smallest such i
  (steps, NaN if none; the *end* of the first 100-step window), settling_time[all] = K;
* rise_time[x]: k_end - k_start with k_end the first k in [0, K-1] where |E| falls below 10 % of
  |E_0| (|E_k| >= lo, |E_k+1| < lo) and k_start the first where it falls below 90 %; NaN if either is missing;
* overshoot[x]: |m / E_0| with m the extreme error on the other side (min if E_0 > 0, else max) when it
  has the opposite sign, else NaN;
* control_variation: sum over the three commands and k = 1 .. K-1 of |c_k - c_{k-1}|, over 3 dt (K - 1).

Aggregate row (``evaluate_controller.print_results``): success % is the mean over all episodes; every
other entry the mean over the episodes that succeeded in all channels, NaNs ignored; times x dt in
seconds, overshoot x 100 in percent.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CHANNELS",
    "aggregate",
    "control_variation",
    "episode_metrics",
    "overshoot",
    "rise_time",
    "settling_time",
]

#: The benchmark's channel names (also the JSON keys), in the order of the error / goal columns.
CHANNELS = ("roll", "pitch", "Va")


def settling_time(goal: NDArray[np.bool_], streak: int = 100) -> float:
    """Smallest i >= streak - 1 with goal[i - streak + 1 .. i] all true [steps]; NaN if none.

    Parameters
    ----------
    goal : ndarray of bool, shape (K + 1,)
        In-band flags G_0 .. G_K of one channel (or of all channels together).
    streak : int
        Window length [steps].
    """
    g = np.asarray(goal, dtype=bool)
    run = 0
    for i, v in enumerate(g):
        run = run + 1 if v else 0
        if run >= streak:
            return float(i)
    return math.nan


def rise_time(err: NDArray[np.float64]) -> float:
    """10-90 % rise time of |error| [steps] (k_end - k_start, see the module docstring); NaN if undefined.

    Parameters
    ----------
    err : ndarray, shape (K + 1,)
        E_0 .. E_K of one channel.
    """
    a = np.abs(np.asarray(err, dtype=float))
    lo, hi = 0.1 * a[0], 0.9 * a[0]

    def first_crossing(level: float) -> int | None:
        idx = np.flatnonzero((a[:-1] >= level) & (a[1:] < level))
        return int(idx[0]) if idx.size else None

    k_end, k_start = first_crossing(lo), first_crossing(hi)
    if k_end is None or k_start is None:
        return math.nan
    return float(k_end - k_start)


def overshoot(err: NDArray[np.float64]) -> float:
    """Overshoot as a fraction of the initial error [-]; NaN when the error never changes sign.

    Parameters
    ----------
    err : ndarray, shape (K + 1,)
        E_0 .. E_K of one channel.

    Notes
    -----
    For E_0 = 0 exactly the benchmark's formula divides by zero; it is reported as NaN here (it has no
    initial error to overshoot). No scenario of the shipped test set starts exactly on target.
    """
    e = np.asarray(err, dtype=float)
    e0 = e[0]
    if e0 == 0.0:
        return math.nan
    m = float(e.min()) if e0 > 0 else float(e.max())
    if np.sign(m) != np.sign(e0):
        return abs(m / e0)
    return math.nan


def control_variation(commands: NDArray[np.float64], dt: float) -> float:
    """Mean absolute command rate over the episode and the three commands [rad/s, 1/s].

    Parameters
    ----------
    commands : ndarray, shape (K, 3)
        Recorded commands c_0 .. c_{K-1} (elevator, aileron [rad], throttle [-]).
    dt : float
        Step [s].
    """
    c = np.asarray(commands, dtype=float)
    K = c.shape[0]
    if K < 2:
        return math.nan
    return float(np.abs(np.diff(c, axis=0)).sum() / (c.shape[1] * dt * (K - 1)))


def episode_metrics(errors: NDArray[np.float64], goals: NDArray[np.bool_], commands: NDArray[np.float64],
                    dt: float, streak: int = 100) -> dict[str, Any]:  # fmt: skip
    """All metrics of one episode, in steps and fractions (``get_metric``).

    Parameters
    ----------
    errors : ndarray, shape (K + 1, 3)
        E_0 .. E_K, columns :data:`CHANNELS`.
    goals : ndarray of bool, shape (K + 1, 3)
        G_0 .. G_K.
    commands : ndarray, shape (K, 3)
        Recorded commands.
    dt : float
        Step [s].
    streak : int
        Success window [steps].

    Returns
    -------
    dict
        ``success`` {roll, pitch, Va, all} (bool), ``settling_time`` {roll, pitch, Va, all} [steps],
        ``rise_time`` {roll, pitch, Va} [steps], ``overshoot`` {roll, pitch, Va} [-],
        ``control_variation`` [rad/s].
    """
    E, G = np.asarray(errors, dtype=float), np.asarray(goals, dtype=bool)
    K = E.shape[0] - 1
    settle = {ch: settling_time(G[:, j], streak) for j, ch in enumerate(CHANNELS)}
    settle["all"] = settling_time(G.all(axis=1), streak)
    success = {ch: not math.isnan(v) for ch, v in settle.items()}
    if success["all"]:
        settle["all"] = float(K)
    return {
        "success": success,
        "settling_time": settle,
        "rise_time": {ch: rise_time(E[:, j]) for j, ch in enumerate(CHANNELS)},
        "overshoot": {ch: overshoot(E[:, j]) for j, ch in enumerate(CHANNELS)},
        "control_variation": control_variation(commands, dt),
    }


def _nanmean(v: list[float]) -> float:
    a = np.asarray(v, dtype=float)
    if a.size == 0 or np.all(np.isnan(a)):
        return math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(np.nanmean(a))


def aggregate(per_episode: list[dict[str, Any]], dt: float) -> dict[str, Any]:
    """The benchmark's table row from per-episode metrics (:func:`episode_metrics`).

    Returns
    -------
    dict
        ``success_pct`` {roll, pitch, Va, all} [%] over all episodes; over the episodes with
        success[all], NaNs ignored: ``rise_time_s`` {roll, pitch, Va} [s], ``settling_time_s``
        {roll, pitch, Va, all} [s], ``overshoot_pct`` {roll, pitch, Va} [%], ``control_variation``
        [rad/s]. NaN where no episode defines the entry.
    """
    n = len(per_episode)
    if n == 0:
        raise ValueError("aggregate needs at least one episode")
    keys = (*CHANNELS, "all")
    ok = [m for m in per_episode if m["success"]["all"]]
    return {
        "success_pct": {k: 100.0 * sum(bool(m["success"][k]) for m in per_episode) / n for k in keys},
        "rise_time_s": {k: _nanmean([m["rise_time"][k] for m in ok]) * dt for k in CHANNELS},
        "settling_time_s": {k: _nanmean([m["settling_time"][k] for m in ok]) * dt for k in keys},
        "overshoot_pct": {k: _nanmean([m["overshoot"][k] for m in ok]) * 100.0 for k in CHANNELS},
        "control_variation": _nanmean([m["control_variation"] for m in ok]),
    }
