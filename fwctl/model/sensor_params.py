"""Sensor hardware parameters of an aircraft: noise, bias and rates of its IMU, air data, compass and GPS.

Plain data read from the aircraft file's optional ``[sensors]`` table; the sensor models and the
estimators (:mod:`fwctl.estimation`) read it. It lives with the aircraft parameters because it describes the
aircraft's hardware, not an estimator, so that the model never imports the estimation package.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.errors import AircraftFileError

__all__ = ["DEFAULT_SENSORS", "SensorParams", "gps_gm_stationary_std"]

_G_REF = 9.81  #: [m/s^2] the "g" of the accelerometer noise spec (B&M: 0.0025 g)


@dataclass(frozen=True, slots=True)
class SensorParams:
    """Noise, bias and rate parameters of the sensor suite (defaults: Beard & McLain ch. 7).

    Attributes
    ----------
    imu_rate : float
        Rate of the gyros, accelerometers and air-data sensors [Hz]; the harness calls
        :meth:`SensorSuite.measure` at this rate (default 100 Hz, the plant step).
    gyro_std : float
        Gyro white noise [rad/s] (0.13 deg/s).
    gyro_bias_std : float
        Std of the constant gyro bias drawn per axis at reset [rad/s] (0: calibrated out).
    gyro_bias_walk_std : float
        Random-walk intensity of the gyro bias [rad/s/sqrt(s)].
    accel_std : float
        Accelerometer white noise [m/s^2] (0.0025 g).
    accel_bias_std, accel_bias_walk_std : float
        Constant bias std [m/s^2] and random-walk intensity [m/s^2/sqrt(s)] of the accelerometers.
    static_pressure_std : float
        Static-pressure white noise [Pa] (0.01 kPa).
    static_pressure_bias_std : float
        Std of the constant static-pressure bias drawn at reset [Pa].
    diff_pressure_std : float
        Differential-pressure white noise [Pa] (0.002 kPa).
    diff_pressure_bias_std : float
        Std of the constant differential-pressure bias drawn at reset [Pa].
    heading_std : float
        Magnetometer heading white noise [rad] (0.3 deg).
    heading_bias_std : float
        Std of the constant heading bias drawn at reset [rad].
    declination : float
        Magnetic declination [rad], positive when magnetic north lies east of true north.
    gps_rate : float
        GPS rate [Hz] (default 5 Hz).
    gps_gm_rate : float
        Inverse time constant k of the GPS Gauss-Markov position errors [1/s] (1/1100).
    gps_n_std, gps_e_std, gps_h_std : float
        Gauss-Markov driving-noise stds of the north, east and altitude errors [m] at the reference
        period ``gps_gm_ref_period`` (0.21, 0.21, 0.40 m at 1 s).
    gps_gm_ref_period : float
        Sample period [s] at which the ``gps_*_std`` driving noises are specified (B&M: 1 s).
    gps_vg_std : float
        Ground-speed white noise [m/s] (0.05); the course noise is ``gps_vg_std / Vg`` [rad].
    gps_outage : tuple of 2 float
        ``(t_start, t_end)`` [s]: no GPS fix is delivered for ``t_start <= t < t_end``. The default
        ``(inf, inf)`` is an empty interval (no outage).
    """

    imu_rate: float = 100.0
    gyro_std: float = math.radians(0.13)
    gyro_bias_std: float = 0.0
    gyro_bias_walk_std: float = 0.0
    accel_std: float = 0.0025 * _G_REF
    accel_bias_std: float = 0.0
    accel_bias_walk_std: float = 0.0
    static_pressure_std: float = 10.0
    static_pressure_bias_std: float = 0.0
    diff_pressure_std: float = 2.0
    diff_pressure_bias_std: float = 0.0
    heading_std: float = math.radians(0.3)
    heading_bias_std: float = 0.0
    declination: float = 0.0
    gps_rate: float = 5.0
    gps_gm_rate: float = 1.0 / 1100.0
    gps_n_std: float = 0.21
    gps_e_std: float = 0.21
    gps_h_std: float = 0.40
    gps_gm_ref_period: float = 1.0
    gps_vg_std: float = 0.05
    gps_outage: tuple[float, float] = (math.inf, math.inf)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "gps_outage":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"SensorParams.{f.name} must be a number, got {v!r}")
            if f.name == "declination":
                if not math.isfinite(v):
                    raise ValueError(f"SensorParams.declination must be finite, got {v!r}")
            elif f.name.endswith("_std"):
                if not (math.isfinite(v) and v >= 0.0):
                    raise ValueError(f"SensorParams.{f.name} must be finite and >= 0, got {v!r}")
            elif not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"SensorParams.{f.name} must be finite and > 0, got {v!r}")
        out = self.gps_outage
        if not (isinstance(out, tuple | list) and len(out) == 2):
            raise ValueError(f"SensorParams.gps_outage must be a pair (t_start, t_end) [s], got {out!r}")
        t0, t1 = out
        if any(isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v) for v in out) or t1 < t0:
            raise ValueError(f"SensorParams.gps_outage must satisfy t_start <= t_end, got {out!r}")
        object.__setattr__(self, "gps_outage", (float(t0), float(t1)))

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<dict>") -> SensorParams:
        """Build from a parsed ``[sensors]`` table, rejecting unknown keys.

        Parameters
        ----------
        d : dict
            Field names to values (SI units and radians; ``gps_outage`` a two-element list).
        source : str
            File name used in error messages.

        Returns
        -------
        SensorParams

        Raises
        ------
        AircraftFileError
            On an unknown key or an invalid value (a ``ValueError`` naming ``source`` and the key).
        """
        if not isinstance(d, dict):
            raise AircraftFileError(source, "sensors", "must be a table")
        names = {f.name for f in fields(cls)}
        if extra := sorted(d.keys() - names):
            valid = ", ".join(sorted(names))
            raise AircraftFileError(source, f"sensors.{extra[0]}", f"unknown key (valid keys: {valid})")
        kw = dict(d)
        if isinstance(kw.get("gps_outage"), list):
            kw["gps_outage"] = tuple(kw["gps_outage"])
        try:
            return cls(**kw)
        except ValueError as exc:
            key = str(exc).split()[0].removeprefix("SensorParams.")
            raise AircraftFileError(source, f"sensors.{key}", str(exc)) from None

    @property
    def imu_dt(self) -> float:
        """IMU period [s]."""
        return 1.0 / self.imu_rate

    @property
    def gps_dt(self) -> float:
        """GPS period [s]."""
        return 1.0 / self.gps_rate

    @property
    def gps_stationary_std(self) -> NDArray[np.float64]:
        """Stationary std of the (north, east, altitude) Gauss-Markov GPS errors [m], shape (3,)."""
        return gps_gm_stationary_std(self)


#: The default (Beard & McLain ch. 7) sensor parameters.
DEFAULT_SENSORS = SensorParams()


def gps_gm_stationary_std(p: SensorParams) -> NDArray[np.float64]:
    """Stationary std (north, east, altitude) [m] of the GPS Gauss-Markov errors, shape (3,).

    ``s = std / sqrt(1 - exp(-2 k T_ref))`` for the driving-noise stds ``std`` at ``T_ref``.
    """
    den = -math.expm1(-2.0 * p.gps_gm_rate * p.gps_gm_ref_period)
    return np.array([p.gps_n_std, p.gps_e_std, p.gps_h_std]) / math.sqrt(den)
