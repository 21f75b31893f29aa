"""The truth pass-through estimator and the Obs vector of a true state and wind."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.estimation.protocol import Truth
from fwctl.estimation.sensors import Measurement
from fwctl.model.dynamics import air_data
from fwctl.model.frames import NUMPY, rotation_body_to_ned, wrap_pi
from fwctl.model.state import NOBS, NW, NX, Obs, X

__all__ = ["TruthEstimator", "obs_vector", "obs_errors"]


def obs_vector(x: NDArray, wind: NDArray) -> NDArray[np.float64]:
    """Observation vector (Obs layout, shape (16,)) of state ``x`` (12,) in wind ``wind`` (6,) [m/s].

    Va, alpha, beta are relative to the air mass (steady wind and gusts); chi = atan2(pe_dot, pn_dot) is
    the ground-referenced course, wrapped to (-pi, pi]. The heading psi is wrapped to (-pi, pi] too (the
    plant's psi is not), as in every estimator's output.
    """
    x = np.asarray(x, dtype=float)
    wind = np.asarray(wind, dtype=float)
    if x.shape != (NX,) or wind.shape != (NW,):
        raise ValueError(f"x and wind must have shapes (12,) and (6,), got {x.shape} and {wind.shape}")
    xl, wl = x.tolist(), wind.tolist()  # Python floats index and multiply faster than numpy scalars (same bits)
    Va, alpha, beta, _ = air_data(xl, wl, NUMPY)
    R = rotation_body_to_ned(xl[X.PHI], xl[X.THETA], xl[X.PSI])
    vn = R[0][0] * xl[X.U] + R[0][1] * xl[X.V] + R[0][2] * xl[X.W]
    ve = R[1][0] * xl[X.U] + R[1][1] * xl[X.V] + R[1][2] * xl[X.W]
    y = np.empty(NOBS)
    y[:NX] = x
    y[Obs.PSI] = wrap_pi(x[X.PSI])
    y[Obs.VA], y[Obs.ALPHA], y[Obs.BETA] = Va, alpha, beta
    y[Obs.CHI] = math.atan2(ve, vn)
    return y


def obs_errors(y_hat: NDArray, x_true: NDArray, wind_true: NDArray) -> dict[str, float]:
    """Errors (estimate minus truth) of an Obs vector: phi, theta, psi, chi [rad], pn, pe, h [m], Va [m/s]."""
    y = obs_vector(x_true, wind_true)
    return {
        "phi": wrap_pi(y_hat[Obs.PHI] - y[Obs.PHI]),
        "theta": wrap_pi(y_hat[Obs.THETA] - y[Obs.THETA]),
        "psi": wrap_pi(y_hat[Obs.PSI] - y[Obs.PSI]),
        "chi": wrap_pi(y_hat[Obs.CHI] - y[Obs.CHI]),
        "pn": float(y_hat[Obs.PN] - y[Obs.PN]),
        "pe": float(y_hat[Obs.PE] - y[Obs.PE]),
        "h": float(-(y_hat[Obs.PD] - y[Obs.PD])),
        "Va": float(y_hat[Obs.VA] - y[Obs.VA]),
    }


class TruthEstimator:
    """Perfect state knowledge: returns the exact Obs vector of the true state and wind.

    Parameters
    ----------
    dt : float
        Step period [s] (the IMU period), > 0.

    Notes
    -----
    Needs ``truth=Truth(x, wind)`` in every :meth:`step` (``uses_truth`` is ``True``); ignores the
    measurement. Its NEES and errors are zero by construction.
    """

    name = "truth"
    uses_truth = True

    def __init__(self, dt: float = 0.01) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        self.dt = float(dt)
        self._steps = 0
        self._y = np.zeros(NOBS)

    def reset(self, x0: NDArray, u0: NDArray, t0: float = 0.0) -> None:
        """Forget the step count; ``x0`` (12,) gives the estimate until the first step (zero wind)."""
        self._steps = 0
        self._y = obs_vector(np.asarray(x0, dtype=float), np.zeros(NW))

    def step(self, t: float, meas: Measurement, u: NDArray, *, truth: Truth | None = None) -> NDArray[np.float64]:
        """Return the Obs vector (16,) of ``truth``; raises ``ValueError`` without it."""
        if truth is None:
            raise ValueError("TruthEstimator.step needs truth=Truth(x_true, wind_true)")
        self._steps += 1
        self._y = obs_vector(truth.x, truth.wind)
        return self._y.copy()

    def nees(self, x_true: NDArray, wind_true: NDArray) -> float:
        """Zero: the truth has no estimation error."""
        return 0.0

    def errors(self, x_true: NDArray, wind_true: NDArray) -> dict[str, float]:
        """Errors of the last returned vector against (x_true, wind_true) (zero at the same instant)."""
        return obs_errors(self._y, x_true, wind_true)

    def stats(self) -> dict[str, Any]:
        """Number of steps."""
        return {"steps": self._steps}
