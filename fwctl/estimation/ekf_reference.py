"""The filterpy reference implementation of the full-state EKF (see :mod:`fwctl.estimation.ekf`).

``filterpy.kalman.ExtendedKalmanFilter`` with ``predict_x`` overridden by the model's RK4 step, ``F`` and
``H`` from per-step CasADi calls with numpy arguments, filterpy's Joseph-form ``update`` and a wrapping
``residual`` for the angles. It is the independent check of the fused :class:`~fwctl.estimation.ekf.EKF`
(the same filter to rounding) and the baseline of the step benchmark. filterpy's (n, 1) column vectors
stay inside the class.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import NDArray

from fwctl.estimation.ekf import (
    DEFAULT_SETTINGS,
    EKFSettings,
    check_initial_state,
    counter_stats,
    filter_parameters,
    nees,
)
from fwctl.estimation.ekf_model import GPS_ANGLE_INDEX, IMU_ANGLE_INDEX, NE, NZ_IMU, E, functions
from fwctl.estimation.protocol import Truth
from fwctl.estimation.sensors import DEFAULT_SENSORS, Measurement, SensorParams
from fwctl.estimation.truth import obs_errors
from fwctl.model.dynamics import Model
from fwctl.model.frames import wrap_pi
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, NX

__all__ = ["FilterpyEKF"]


class _ModelEKF(ExtendedKalmanFilter):  # type: ignore[misc]
    """filterpy EKF whose state prediction is the model's RK4 step (computed with F before predict)."""

    x_next: NDArray[np.float64]

    def predict_x(self, u: Any = 0) -> None:
        self.x = self.x_next


def _wrapping_residual(angles: tuple[int, ...]) -> Any:
    def residual(a: NDArray, b: NDArray) -> NDArray:
        y = a - b
        for i in angles:
            y[i] = wrap_pi(y[i])
        return y

    return residual


class FilterpyEKF:
    """The same filter as :class:`EKF` on ``filterpy.kalman.ExtendedKalmanFilter`` (reference and baseline).

    Parameters are those of :class:`EKF`; the backend setting is ignored (the building blocks run on the
    SX virtual machine with numpy arguments, one CasADi call each for ``F``, ``H_imu``, ``H_gps`` and Obs),
    and ``imu_iterations`` must be 1 (filterpy's EKF has no iterated update). With
    ``settings.second_order`` (the default) the IMU/air-data update adds the second-order terms of the
    ``second_imu`` building block: the mean shift to the predicted measurement and ``S2`` to filterpy's
    ``R`` (so its Joseph form carries ``K S2 K'`` as the fused update does).
    """

    uses_truth = False

    def __init__(
        self,
        ac: Aircraft | Model,
        sensors: SensorParams = DEFAULT_SENSORS,
        settings: EKFSettings = DEFAULT_SETTINGS,
        *,
        name: str = "ekf-filterpy",
    ) -> None:
        if settings.imu_iterations != 1:
            raise ValueError("FilterpyEKF supports imu_iterations = 1 only (filterpy has no iterated EKF)")
        self.model = ac if isinstance(ac, Model) else Model(ac)
        self.sensors = sensors
        self.settings = settings
        self.name = name
        self.dt = sensors.imu_dt
        self._fn = functions(self.model)
        self._pp, self._pi, self._pg = filter_parameters(sensors, settings)
        self._kf = _ModelEKF(NE, NZ_IMU, NU)
        self._res_imu = _wrapping_residual(IMU_ANGLE_INDEX)
        self._res_gps = _wrapping_residual(GPS_ANGLE_INDEX)
        self._u = np.zeros(NU)
        self._obs = np.zeros(NOBS)
        self._t = 0.0
        self._counts = np.zeros(4)

    def initial_covariance(self) -> NDArray[np.float64]:
        """Initial covariance of :meth:`reset`, shape (20, 20)."""
        return np.diag(self.settings.initial_std() ** 2)

    def reset(self, x0: NDArray, u0: NDArray, t0: float = 0.0, *, wind0: tuple[float, float] = (0.0, 0.0)) -> None:
        """Initialise at ``x0`` (12,), inputs ``u0`` (4,), time ``t0`` [s] and wind ``wind0`` (wn, we) [m/s]."""
        x0, u0 = check_initial_state(x0, u0)
        x = np.zeros(NE)
        x[:NX] = x0
        x[E.WN], x[E.WE] = wind0
        x[E.PSI] = wrap_pi(x[E.PSI])
        self._kf.x = x.reshape(-1, 1)
        self._kf.P = self.initial_covariance()
        self._u = u0.copy()
        self._t = float(t0)
        self._counts[:] = 0.0

    def _update(self, z: NDArray, zhat: Any, H: Any, rd: Any, residual: Any, second: Any = None) -> float:
        kf = self._kf
        Hm, zc, R = np.asarray(H), np.asarray(zhat), np.diag(np.asarray(rd).ravel())
        if second is not None:  # second-order terms: mean shift of zhat, S2 added as measurement noise
            zc = zc + np.asarray(second[0])
            R = R + np.asarray(second[1])
        kf.update(z.reshape(-1, 1), lambda _x: Hm, lambda _x: zc, R=R, residual=residual)
        kf.x[E.PSI, 0] = wrap_pi(kf.x[E.PSI, 0])
        kf.P = 0.5 * (kf.P + kf.P.T)
        y = kf.y.ravel()
        return float(y @ kf.SI @ y)

    def step(self, t: float, meas: Measurement, u: NDArray, *, truth: Truth | None = None) -> NDArray[np.float64]:
        """As :meth:`EKF.step`."""
        dt = t - self._t
        if dt < 0:
            raise ValueError(f"FilterpyEKF.step: t = {t} is before the previous step at {self._t}")
        kf = self._kf
        u = np.asarray(u, dtype=float)
        if dt > 0:
            self._pp[0] = dt
            xn, F, qd = self._fn.fx(kf.x.ravel(), u, self._pp)
            kf.x_next = np.asarray(xn)
            kf.F = np.asarray(F)
            kf.Q = np.diag(np.asarray(qd).ravel())
            kf.predict()
            kf.P = 0.5 * (kf.P + kf.P.T)
        z = meas.imu_vector()
        if not (np.isfinite(z).all() and np.isfinite(u).all()):
            raise ValueError(f"FilterpyEKF.step: non-finite measurement or inputs at t = {t}")
        zhat, H, rd = self._fn.hx_imu(kf.x.ravel(), u, self._pi)
        c = self._counts
        c[0] += 1
        second = self._fn.second_imu(kf.x.ravel(), u, kf.P, self._pi) if self.settings.second_order else None
        c[2] += self._update(z, zhat, H, rd, self._res_imu, second)
        if meas.gps is not None:
            zg = meas.gps.as_array()
            zhat, H, rd = self._fn.hx_gps(kf.x.ravel(), self._pg)
            c[1] += 1
            c[3] += self._update(zg, zhat, H, rd, self._res_gps)
        if not np.isfinite(kf.x).all():
            raise FloatingPointError(f"FilterpyEKF diverged at t = {t}")
        self._obs = np.asarray(self._fn.obs(kf.x.ravel())).ravel()
        self._t = float(t)
        return self._obs.copy()

    @property
    def x(self) -> NDArray[np.float64]:
        """Filter state (20,) (a copy)."""
        return self._kf.x.ravel().copy()

    @property
    def P(self) -> NDArray[np.float64]:  # noqa: N802
        """Filter covariance (20, 20) (a copy)."""
        return np.array(self._kf.P)

    def nees(self, x_true: NDArray, wind_true: NDArray) -> float:
        """As :meth:`EKF.nees`."""
        return nees(self._kf.x.ravel(), self._kf.P, x_true, wind_true)

    def errors(self, x_true: NDArray, wind_true: NDArray) -> dict[str, float]:
        """As :meth:`EKF.errors`."""
        return obs_errors(self._obs, x_true, wind_true)

    def stats(self) -> dict[str, Any]:
        """As :meth:`EKF.stats` (backend ``"filterpy"``)."""
        return counter_stats(self._counts, "filterpy")

