"""Metrics: pure functions of a :class:`~fwctl.sim.harness.Trajectory`.

Per tracked channel (altitude [m], course [rad], airspeed [m/s]): rise time (10-90 % of the commanded
change) [s], overshoot (fraction of the change), 2 % settling time (from the step; the band is 2 % of the
change) [s], steady-state error (mean error over the last 10 % of the run, at least 2 s) and RMS tracking
error. Then control effort, saturation (measured from outside the controller, the same code for every
controller: :func:`saturation`), envelope use (:func:`envelope_use`), controller compute time per step
(median, p99), and the divergence flag and reason.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.protocol import Ref
from fwctl.model.frames import wrap_pi
from fwctl.model.state import Obs, X

__all__ = ["channel_series", "step_metrics", "compute_metrics", "rise_time", "overshoot", "settling_time",
           "saturation", "envelope_use", "total_variation", "input_rates", "SATURATION_BAND", "INPUT_NAMES"]

CHANNELS = {"altitude": Ref.ALTITUDE, "course": Ref.COURSE, "airspeed": Ref.AIRSPEED}
INPUT_NAMES: tuple[str, ...] = ("delta_e", "delta_a", "delta_r", "delta_t")
#: An input counts as saturated within this fraction of its span from a limit (position span
#: ``u_max - u_min``; rate span ``2 rate_max``, i.e. ``|rate| >= 0.99 rate_max``).
SATURATION_BAND = 0.005


def input_rates(traj: Any) -> NDArray[np.float64]:
    """Rates of the applied inputs between samples, shape (n - 1, 4) [rad/s, 1/s]."""
    dt = np.diff(traj.t)
    if len(dt) == 0:
        return np.zeros((0, traj.u.shape[1]))
    return np.diff(traj.u, axis=0) / dt[:, None]


def _position_saturated(traj: Any, band: float) -> NDArray[np.bool_]:
    span = traj.u_max - traj.u_min
    tol = band * span
    return (traj.u <= traj.u_min + tol) | (traj.u >= traj.u_max - tol)


def _rate_saturated(traj: Any, band: float) -> NDArray[np.bool_]:
    rate_max = getattr(traj, "rate_max", None)
    rates = input_rates(traj)
    if rate_max is None or len(rates) == 0:
        return np.zeros((len(rates), traj.u.shape[1]), dtype=bool)
    rmax = np.asarray(rate_max, dtype=float)
    lim = np.where(np.isfinite(rmax), rmax - band * 2.0 * rmax, np.inf)
    return np.abs(rates) >= lim


def saturation(traj: Any, band: float = SATURATION_BAND, since: float | None = None) -> dict[str, dict[str, float]]:
    """Fractions of time each input spends on a position or rate limit, per input and in total.

    Measured on the applied (actuator) inputs of the trajectory, so the same for every controller
    whatever margins it keeps internally.

    Parameters
    ----------
    traj : Trajectory
        The run (``u``, ``u_min``, ``u_max``, ``rate_max``, ``t``).
    band : float
        Fraction of the span counted as "on the limit" (default 0.5 %).
    since : float, optional
        Only count samples at or after this time [s] (e.g. the final window of a run).

    Returns
    -------
    dict
        ``{"delta_e": {"position", "rate"}, ..., "total": {"position", "rate"}}``: fractions of time
        in [0, 1]; ``total`` is the fraction of time at least one input is saturated.
    """
    pos = _position_saturated(traj, band)
    rate = _rate_saturated(traj, band)
    keep = np.ones(len(traj.t), dtype=bool) if since is None else traj.t >= since
    pos = pos[keep]
    rate = rate[keep[1:]] if len(rate) else rate

    def frac(a: NDArray[np.bool_]) -> float:
        return float(np.mean(a)) if a.size else 0.0

    out = {nm: {"position": frac(pos[:, i]), "rate": frac(rate[:, i]) if len(rate) else 0.0}
           for i, nm in enumerate(INPUT_NAMES)}
    out["total"] = {"position": frac(np.any(pos, axis=1)) if len(pos) else 0.0,
                    "rate": frac(np.any(rate, axis=1)) if len(rate) else 0.0}
    return out


def total_variation(traj: Any) -> dict[str, float]:
    """Total variation of each applied input per second of flight, in spans per second [1/s].

    ``sum |u[k+1] - u[k]| / (u_max - u_min) / duration``: 0 for a constant input; a smoothness measure
    that grows with chattering and oscillation.
    """
    dur = float(traj.t[-1] - traj.t[0]) if len(traj.t) > 1 else 0.0
    span = np.where(traj.u_max - traj.u_min > 0, traj.u_max - traj.u_min, 1.0)
    tv = np.sum(np.abs(np.diff(traj.u, axis=0)), axis=0) / span / dur if dur > 0 else np.zeros(len(span))
    return {nm: float(tv[i]) for i, nm in enumerate(INPUT_NAMES)}


def envelope_use(traj: Any) -> dict[str, float]:
    """Peak bank ``phi_max_used`` = max |phi| and peak angle of attack ``alpha_max_used`` = max alpha [rad]."""
    return {"phi_max_used": float(np.max(np.abs(traj.x[:, X.PHI]))),
            "alpha_max_used": float(np.max(traj.y[:, Obs.ALPHA]))}


def channel_series(traj: Any, name: str) -> tuple[NDArray, NDArray]:
    """(response, reference) time series of a tracked channel; course error is wrapped."""
    if name == "altitude":
        return -traj.x[:, X.PD], traj.ref[:, Ref.ALTITUDE]
    if name == "course":
        ref = traj.ref[:, Ref.COURSE]
        chi = traj.y[:, Obs.CHI]
        return ref - wrap_pi(ref - chi), ref  # unwrapped around the reference
    if name == "airspeed":
        return traj.y[:, Obs.VA], traj.ref[:, Ref.AIRSPEED]
    if name == "sideslip":
        return traj.y[:, Obs.BETA], traj.ref[:, Ref.SIDESLIP]
    raise ValueError(f"unknown channel {name!r}")


def rise_time(t: NDArray, y: NDArray, y0: float, step: float, t_step: float) -> float | None:
    """10-90 % rise time [s] of the response y to a step of ``step`` from y0 at t_step; None if not reached."""
    frac = (y - y0) / step
    after = t >= t_step
    i10 = np.flatnonzero(after & (frac >= 0.1))
    i90 = np.flatnonzero(after & (frac >= 0.9))
    if len(i10) == 0 or len(i90) == 0:
        return None
    return float(t[i90[0]] - t[i10[0]])


def overshoot(y: NDArray, y0: float, step: float, t: NDArray, t_step: float) -> float:
    """Peak overshoot beyond the commanded change, as a fraction of it (0 if none)."""
    frac = (y[t >= t_step] - y0) / step
    return float(max(0.0, np.max(frac) - 1.0)) if len(frac) else 0.0


def settling_time(t: NDArray, err: NDArray, band: float, t_step: float) -> float | None:
    """Time from t_step after which |err| stays within ``band``; None if it never settles."""
    outside = np.flatnonzero((np.abs(err) > band) & (t >= t_step))
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - t_step)


def _tail(t: NDArray) -> NDArray[np.bool_]:
    span = max(2.0, 0.1 * (t[-1] - t[0]))
    return t >= t[-1] - span


def step_metrics(traj: Any, name: str) -> dict[str, float | None]:
    """Rise time, overshoot, settling time, steady-state and RMS error of one channel.

    The step metrics (rise time, overshoot, settling time) are None for a channel without a step, and for a step
    scheduled at or after the last sample of the run (cut off by a shorter run, or by a divergence before it).
    """
    y, ref = channel_series(traj, name)
    t = traj.t
    err = ref - y
    out: dict[str, float | None] = {
        "rise_time": None,
        "overshoot": None,
        "settling_time": None,
        "steady_state_error": float(np.mean(err[_tail(t)])) if len(t) > 1 else float("nan"),
        "rms_error": float(np.sqrt(np.mean(err**2))),
    }
    st = traj.reference.step_of(CHANNELS[name]) if traj.reference is not None else None
    if st is not None and st[1] != 0 and st[0] < t[-1]:  # a step after the end of the run never happened: None
        t_step, delta = st
        y0 = float(ref[0])
        out["rise_time"] = rise_time(t, y, y0, delta, t_step)
        out["overshoot"] = overshoot(y, y0, delta, t, t_step)
        out["settling_time"] = settling_time(t, err, 0.02 * abs(delta), t_step)
    return out


def compute_metrics(traj: Any) -> dict[str, Any]:
    """All metrics of a run, in the CLI's JSON layout (times in s, overshoot as a fraction, angles in rad)."""
    out: dict[str, Any] = {name: step_metrics(traj, name) for name in CHANNELS}
    span = np.where(traj.u_max - traj.u_min > 0, traj.u_max - traj.u_min, 1.0)
    du = (traj.u - traj.u_trim) / span
    out["control_effort"] = float(np.mean(np.sum(du**2, axis=1)))
    out["saturation"] = saturation(traj)
    out["saturation_fraction"] = out["saturation"]["total"]["position"]  # the same figure, kept for old readers
    out["envelope"] = envelope_use(traj)
    out["total_variation"] = total_variation(traj)
    ct = traj.compute_time
    out["compute_time_median_s"] = float(np.median(ct)) if len(ct) else float("nan")
    out["compute_time_p99_s"] = float(np.percentile(ct, 99)) if len(ct) else float("nan")
    et = getattr(traj, "estimator_compute_time", np.zeros(0))
    if len(et):  # beside the controller's: the estimator's wall time per step [s]
        out["estimator_compute_time_median_s"] = float(np.median(et))
        out["estimator_compute_time_p99_s"] = float(np.percentile(et, 99))
    beta = traj.y[:, Obs.BETA]
    out["sideslip_rms"] = float(np.sqrt(np.mean(beta**2)))
    out["max_bank"] = float(np.max(np.abs(traj.x[:, X.PHI])))
    out["duration_flown"] = float(traj.t[-1])
    for k, v in traj.controller_stats.items():
        if isinstance(v, int | float | bool | str):
            out[f"controller_{k}"] = v
    if traj.est_errors:
        est = {k: float(np.sqrt(np.mean(np.asarray(v) ** 2))) for k, v in traj.est_errors.items()}
        if traj.nees is not None:
            est["nees_mean"] = float(np.mean(traj.nees))
        out["estimation"] = est
    return _clean(out)


def _clean(d: dict[str, Any]) -> dict[str, Any]:
    """Replace NaN with None so the JSON is standard."""
    for k, v in d.items():
        if isinstance(v, dict):
            _clean(v)
        elif isinstance(v, float) and math.isnan(v):
            d[k] = None
    return d
