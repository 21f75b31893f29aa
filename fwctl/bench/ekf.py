"""Timing of one EKF step (predict + IMU update, and the GPS update when a fix is present).

:func:`measure_ekf_step` records a seeded sensor sequence once (a steady turn with wind), then replays
it through each filter and reports the median wall time per step, with ratios against the filterpy
reference measured in the same run (ratios are robust on a noisy shared machine; absolute times are
not). ``fwctl bench --sections ekf`` (both aircraft) runs it with BLAS on one thread, for representative numbers.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from fwctl.bench.registry import BenchOptions, Section
from fwctl.estimation.ekf import EKF, EKFSettings
from fwctl.estimation.ekf_reference import FilterpyEKF
from fwctl.estimation.sensors import Measurement, SensorParams, SensorSuite
from fwctl.model.dynamics import Model
from fwctl.model.params import load_aircraft
from fwctl.model.trim import trim

__all__ = ["SECTION", "format_ekf", "measure_ekf_step", "record_sequence"]

_CASES = {"aerosonde": (25.0, 100.0, 300.0), "cessna172": (62.3866, 1524.0, 1000.0)}


def record_sequence(
    model: Model, Va: float, altitude: float, R: float, n_steps: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, list[Measurement]]:
    """Simulate a steady turn in a 3 m/s wind at 100 Hz and sample the sensors.

    Returns
    -------
    x0 : ndarray, shape (12,)
        Initial (trim) state.
    u0 : ndarray, shape (4,)
        Trim inputs (held).
    meas : list of Measurement
        One per step, at t = k * 0.01 s for k = 0..n_steps-1.
    """
    tp = trim(model, Va, R=R, altitude=altitude)
    sp = SensorParams()
    suite = SensorSuite(model.aircraft, sp, np.random.default_rng(seed))
    wind = np.array([3.0, -1.0, 0.0, 0.0, 0.0, 0.0])
    x = tp.x.copy()
    meas = []
    for k in range(n_steps):
        if k:
            x = model.step(x, tp.u, sp.imu_dt, wind)
        meas.append(suite.measure(k * sp.imu_dt, x, model.xdot(x, tp.u, wind), wind))
    return tp.x.copy(), tp.u.copy(), meas


def _time_steps(est: Any, x0: np.ndarray, u0: np.ndarray, meas: list[Measurement]) -> np.ndarray:
    est.reset(x0, u0, meas[0].t)
    out = np.empty(len(meas))
    clock = time.perf_counter_ns
    for k, m in enumerate(meas):
        t0 = clock()
        est.step(m.t, m, u0)
        out[k] = clock() - t0
    return out * 1e-3


def measure_ekf_step(
    aircraft: str = "aerosonde", n_steps: int = 1000, rounds: int = 3, seed: int = 0, compiled: bool = True
) -> dict[str, Any]:
    """Median wall time [us] of one filter step for the filterpy reference and the fused EKF backends.

    Parameters
    ----------
    aircraft : str
        ``"aerosonde"`` or ``"cessna172"``.
    n_steps : int
        Steps per round (100 Hz; a GPS fix every 20th step).
    rounds : int
        Rounds; the filters alternate within each round so that machine load affects them alike.
    seed : int
        Sensor-noise seed.
    compiled : bool
        Include the compiled backend (needs a C compiler; the first build takes a few seconds).

    Returns
    -------
    dict
        ``median_us`` and ``mean_us`` per filter, ``ratio_vs_filterpy`` (baseline median / median),
        ``n_steps``, ``rounds``, ``aircraft``.
    """
    if aircraft not in _CASES:
        raise ValueError(f"aircraft must be one of {sorted(_CASES)}, got {aircraft!r}")
    if n_steps < 2 or rounds < 1:
        raise ValueError(f"need n_steps >= 2 and rounds >= 1, got {n_steps}, {rounds}")
    model = Model(load_aircraft(aircraft))
    Va, alt, R = _CASES[aircraft]
    x0, u0, meas = record_sequence(model, Va, alt, R, n_steps, seed)
    filters: dict[str, Any] = {
        "filterpy": FilterpyEKF(model),
        "sx": EKF(model, settings=EKFSettings(backend="sx")),
    }
    if compiled:
        filters["compiled"] = EKF(model, settings=EKFSettings(backend="compiled"))
    samples: dict[str, list[np.ndarray]] = {k: [] for k in filters}
    for _ in range(rounds):
        for name, est in filters.items():
            samples[name].append(_time_steps(est, x0, u0, meas))
    med = {k: float(np.median(np.concatenate(v))) for k, v in samples.items()}
    mean = {k: float(np.mean(np.concatenate(v))) for k, v in samples.items()}
    base = med["filterpy"]
    return {
        "aircraft": aircraft,
        "n_steps": n_steps,
        "rounds": rounds,
        "median_us": med,
        "mean_us": mean,
        "ratio_vs_filterpy": {k: base / v if v > 0 else math.inf for k, v in med.items()},
    }


def _run(opts: BenchOptions) -> dict[str, Any]:
    n, rounds = (300, 2) if opts.quick else (1000, 3)
    return {a: measure_ekf_step(a, n_steps=n, rounds=rounds) for a in ("aerosonde", "cessna172")}


def format_ekf(d: dict[str, Any]) -> list[str]:
    """Lines of the ``ekf`` section: the median per filter and its speed-up on filterpy, per aircraft."""
    lines = ["EKF predict + update per IMU step (median):"]
    for a, e in d.items():
        med, ratio = e["median_us"], e["ratio_vs_filterpy"]
        lines.append(f"  {a}: " + ", ".join(f"{k} {v:.1f} us ({ratio[k]:.1f}x filterpy)" for k, v in med.items()))
    return lines


SECTION = Section("ekf", "EKF predict + update per IMU step against the filterpy reference (both aircraft)", _run,
                  format_ekf)  # fmt: skip
