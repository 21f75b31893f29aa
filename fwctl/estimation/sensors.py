"""Sensor models of a small fixed-wing aircraft (Beard & McLain, *Small Unmanned Aircraft*, ch. 7).

:class:`SensorSuite` turns the true state, its derivative and the wind into one :class:`Measurement` per
IMU period: rate gyros, accelerometers, a static-pressure (barometric) altitude, the differential pressure
of a pitot tube, a magnetometer heading and, at its own slower rate, a GPS fix with first-order
Gauss-Markov position errors. Every random draw comes from the ``numpy.random.Generator`` passed in.

Notes
-----
Sign conventions (NED inertial frame, FRD body frame, ZYX Euler angles):

* Gyros measure the body rates, ``y_gyro = (p, q, r) + b_gyro + eta`` (B&M eq. 7.1-7.3).
* Accelerometers measure the specific force at the CG in body axes: the inertial acceleration minus
  gravity. The body velocity (u, v, w) is the inertial velocity in body axes, so the inertial
  acceleration in body axes is ``a_b = d(v_b)/dt + omega x v_b``, and gravity in body axes is
  ``g_b = R_b^n^T (0, 0, g) = g (-sin(theta), cos(theta) sin(phi), cos(theta) cos(phi))``. Hence
  (B&M eq. 7.4-7.6)::

      y_ax = u_dot + q w - r v + g sin(theta)
      y_ay = v_dot + r u - p w - g cos(theta) sin(phi)
      y_az = w_dot + p v - q u - g cos(theta) cos(phi)

  In level unaccelerated flight the accelerometer reads (0, 0, -g): it feels the lift pushing up,
  which is -z in FRD axes.
* The static-pressure sensor is modelled as in B&M eq. 7.8, ``p = rho g h + beta + eta``, and reported
  already converted to a barometric altitude ``h_baro = h + (beta + eta) / (rho g)`` with ``rho`` the
  aircraft's air density at the true altitude (constant or ISA per the aircraft file).
* The differential pressure is ``dp = rho Va^2 / 2 + beta + eta`` (B&M eq. 7.9) with ``Va`` the airspeed
  relative to the air mass (steady wind plus gusts); the measurement also carries the airspeed
  ``sqrt(2 max(dp, 0) / rho(h_baro))`` for consumers that want it directly.
* The magnetometer is modelled as a heading sensor: ``y_mag = wrap(psi - declination + beta + eta)``,
  the magnetic heading; the declination is the angle of magnetic north east of true north.
* GPS (B&M sec. 7.5): ``y = (pn + nu_n, pe + nu_e, h + nu_h, Vg + eta_Vg, chi + eta_chi)`` with
  ``Vg`` the horizontal ground speed, ``chi`` the course, ``std(eta_chi) = gps_vg_std / Vg`` and the
  position errors first-order Gauss-Markov, ``nu[n+1] = exp(-k Ts) nu[n] + eta[n]``.

  B&M specify ``std(eta) = 0.21, 0.21, 0.40`` m at their GPS period of 1 s. Here those values are the
  driving-noise stds at the reference period ``gps_gm_ref_period`` (1 s) and the process is discretized
  exactly at the actual GPS period ``Ts``: ``var(eta) = s^2 (1 - exp(-2 k Ts))`` with the stationary
  variance ``s^2 = std^2 / (1 - exp(-2 k T_ref))``, so the error statistics do not depend on the GPS
  rate (at 1 Hz it is exactly B&M's recursion). The errors start at zero at :meth:`SensorSuite.reset`,
  as in B&M's simulator, and then grow like a random walk (about ``0.21 sqrt(t / 1 s)`` m) towards the
  stationary std of about 4.9 m horizontally.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model import aero
from fwctl.model.dynamics import air_data
from fwctl.model.frames import NUMPY, rotation_body_to_ned, wrap_pi
from fwctl.model.params import Aircraft
from fwctl.model.sensor_params import DEFAULT_SENSORS, SensorParams, gps_gm_stationary_std
from fwctl.model.state import NW, NX, X

__all__ = [
    "DEFAULT_SENSORS",
    "GpsSample",
    "Measurement",
    "SensorParams",
    "SensorSuite",
    "gps_gm_stationary_std",
    "specific_force",
]

@dataclass(frozen=True, slots=True)
class GpsSample:
    """One GPS fix.

    Attributes
    ----------
    north, east : float
        Position [m] (NED, relative to the origin of the run).
    altitude : float
        Altitude h = -pd [m].
    ground_speed : float
        Horizontal ground speed [m/s].
    course : float
        Course over ground [rad], wrapped to (-pi, pi].
    """

    north: float
    east: float
    altitude: float
    ground_speed: float
    course: float

    def as_array(self) -> NDArray[np.float64]:
        """(north, east, altitude, ground_speed, course), shape (5,)."""
        return np.array([self.north, self.east, self.altitude, self.ground_speed, self.course])


@dataclass(frozen=True, slots=True)
class Measurement:
    """All sensor outputs at one IMU instant.

    Attributes
    ----------
    t : float
        Time [s].
    gyro : ndarray, shape (3,)
        Body rates (p, q, r) [rad/s].
    accel : ndarray, shape (3,)
        Specific force in body axes [m/s^2] (reads (0, 0, -g) in level flight).
    altitude : float
        Barometric (static-pressure) altitude [m].
    diff_pressure : float
        Pitot differential pressure [Pa].
    airspeed : float
        Airspeed [m/s] converted from ``diff_pressure`` with the density at ``altitude``.
    heading : float
        Magnetic heading [rad], wrapped to (-pi, pi].
    gps : GpsSample or None
        A new GPS fix if one is due at ``t``, else ``None``.
    """

    t: float
    gyro: NDArray[np.float64]
    accel: NDArray[np.float64]
    altitude: float
    diff_pressure: float
    airspeed: float
    heading: float
    gps: GpsSample | None = None

    def imu_vector(self) -> NDArray[np.float64]:
        """(gyro (3), accel (3), altitude, diff_pressure, heading), shape (9,): the EKF's IMU/air-data vector."""
        return np.array([*self.gyro, *self.accel, self.altitude, self.diff_pressure, self.heading])


def specific_force(x: NDArray, xdot: NDArray, g: float) -> NDArray[np.float64]:
    """Specific force in body axes [m/s^2], shape (3,): inertial acceleration minus gravity.

    Parameters
    ----------
    x : ndarray, shape (12,)
        State.
    xdot : ndarray, shape (12,)
        State derivative at the same instant.
    g : float
        Gravitational acceleration [m/s^2].
    """
    u, v, w = x[X.U], x[X.V], x[X.W]
    p, q, r = x[X.P], x[X.Q], x[X.R]
    st, ct = math.sin(x[X.THETA]), math.cos(x[X.THETA])
    sf, cf = math.sin(x[X.PHI]), math.cos(x[X.PHI])
    return np.array(
        [
            xdot[X.U] + q * w - r * v + g * st,
            xdot[X.V] + r * u - p * w - g * ct * sf,
            xdot[X.W] + p * v - q * u - g * ct * cf,
        ]
    )


@dataclass(slots=True)
class _SuiteState:
    gyro_bias: NDArray[np.float64]
    accel_bias: NDArray[np.float64]
    static_bias: float
    diff_bias: float
    heading_bias: float
    gps_error: NDArray[np.float64]  # (north, east, altitude) Gauss-Markov errors [m]
    last_gps_index: int
    last_gps_t: float
    last_t: float


class SensorSuite:
    """Sensor models of one aircraft.

    Parameters
    ----------
    ac : Aircraft
        Aircraft (its gravity and atmosphere are used).
    params : SensorParams
        Noise, bias and rate parameters.
    rng : numpy.random.Generator
        Source of every random draw (seeded by the scenario).

    Notes
    -----
    A GPS fix is due at ``t`` when ``floor(t gps_rate + 1e-9)`` exceeds the index of the last fix, so the
    fixes fall on the multiples of the GPS period (t = 0 included) whatever the call sequence; during
    ``params.gps_outage`` no fix is delivered, and the Gauss-Markov errors are propagated exactly over the
    time elapsed since the previous fix when the next one is drawn.
    """

    def __init__(self, ac: Aircraft, params: SensorParams, rng: np.random.Generator) -> None:
        if not isinstance(params, SensorParams):
            raise TypeError(f"params must be SensorParams, got {type(params).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.aircraft = ac
        self.params = params
        self.rng = rng
        self._gm_stat = gps_gm_stationary_std(params)
        self._s = self._fresh_state()

    def _fresh_state(self) -> _SuiteState:
        p, rng = self.params, self.rng
        return _SuiteState(
            gyro_bias=p.gyro_bias_std * rng.standard_normal(3),
            accel_bias=p.accel_bias_std * rng.standard_normal(3),
            static_bias=p.static_pressure_bias_std * float(rng.standard_normal()),
            diff_bias=p.diff_pressure_bias_std * float(rng.standard_normal()),
            heading_bias=p.heading_bias_std * float(rng.standard_normal()),
            gps_error=np.zeros(3),
            last_gps_index=-1,
            last_gps_t=math.nan,
            last_t=math.nan,
        )

    def reset(self) -> None:
        """Draw new constant biases from the generator and zero the GPS errors and the GPS schedule."""
        self._s = self._fresh_state()

    @property
    def gps_error(self) -> NDArray[np.float64]:
        """Current Gauss-Markov GPS position errors (north, east, altitude) [m], shape (3,) (a copy)."""
        return self._s.gps_error.copy()

    @property
    def biases(self) -> dict[str, Any]:
        """Current sensor biases (copies), for diagnostics."""
        s = self._s
        return {
            "gyro": s.gyro_bias.copy(),
            "accel": s.accel_bias.copy(),
            "static_pressure": s.static_bias,
            "diff_pressure": s.diff_bias,
            "heading": s.heading_bias,
        }

    def gps_due(self, t: float) -> bool:
        """Whether a GPS fix would be delivered at ``t`` [s] (without drawing it)."""
        t0, t1 = self.params.gps_outage
        return math.floor(t * self.params.gps_rate + 1e-9) > self._s.last_gps_index and not t0 <= t < t1

    def measure(self, t: float, x: NDArray, xdot: NDArray, wind: NDArray) -> Measurement:
        """Sample every sensor at time ``t``.

        Parameters
        ----------
        t : float
            Time [s]; calls must be in non-decreasing time order.
        x : ndarray, shape (12,)
            True state.
        xdot : ndarray, shape (12,)
            True state derivative at ``t`` (with the inputs in effect at ``t``).
        wind : ndarray, shape (6,)
            True wind: steady NED (wn, we, wd) and body gusts (ug, vg, wg) [m/s].

        Returns
        -------
        Measurement

        Raises
        ------
        ValueError
            On wrong shapes, non-finite inputs or time going backwards.
        """
        x = np.asarray(x, dtype=float)
        xdot = np.asarray(xdot, dtype=float)
        wind = np.asarray(wind, dtype=float)
        if x.shape != (NX,) or xdot.shape != (NX,) or wind.shape != (NW,):
            raise ValueError(
                f"x, xdot, wind must have shapes (12,), (12,), (6,); got {x.shape}, {xdot.shape}, {wind.shape}"
            )
        if not (np.isfinite(x).all() and np.isfinite(xdot).all() and np.isfinite(wind).all()):
            raise ValueError(f"non-finite state, derivative or wind at t = {t}")
        s, p, rng = self._s, self.params, self.rng
        if t < s.last_t:
            raise ValueError(f"measure called with t = {t} after t = {s.last_t}: time must not go backwards")
        if math.isfinite(s.last_t) and t > s.last_t:
            dt = t - s.last_t
            if p.gyro_bias_walk_std > 0:
                s.gyro_bias = s.gyro_bias + p.gyro_bias_walk_std * math.sqrt(dt) * rng.standard_normal(3)
            if p.accel_bias_walk_std > 0:
                s.accel_bias = s.accel_bias + p.accel_bias_walk_std * math.sqrt(dt) * rng.standard_normal(3)
        s.last_t = t
        g = self.aircraft.mass.g
        h = -x[X.PD]
        rho = float(aero.density(self.aircraft, h))
        e = rng.standard_normal(9)
        gyro = x[X.P : X.R + 1] + s.gyro_bias + p.gyro_std * e[0:3]
        accel = specific_force(x, xdot, g) + s.accel_bias + p.accel_std * e[3:6]
        h_baro = h + (s.static_bias + p.static_pressure_std * e[6]) / (rho * g)
        Va = float(air_data(x.tolist(), wind.tolist(), NUMPY)[0])  # Python floats: faster, the same bits
        dp = 0.5 * rho * Va * Va + s.diff_bias + p.diff_pressure_std * e[7]
        rho_baro = float(aero.density(self.aircraft, h_baro))
        airspeed = math.sqrt(2.0 * max(dp, 0.0) / rho_baro)
        heading = wrap_pi(x[X.PSI] - p.declination + s.heading_bias + p.heading_std * e[8])
        gps = self._gps(t, x) if self.gps_due(t) else None
        return Measurement(float(t), gyro, accel, float(h_baro), float(dp), airspeed, heading, gps)

    def _gps(self, t: float, x: NDArray) -> GpsSample:
        s, p, rng = self._s, self.params, self.rng
        elapsed = p.gps_dt if not math.isfinite(s.last_gps_t) else t - s.last_gps_t
        a = math.exp(-p.gps_gm_rate * elapsed)
        drive = self._gm_stat * math.sqrt(-math.expm1(-2.0 * p.gps_gm_rate * elapsed))
        s.gps_error = a * s.gps_error + drive * rng.standard_normal(3)
        s.last_gps_index = math.floor(t * p.gps_rate + 1e-9)
        s.last_gps_t = t
        R = rotation_body_to_ned(x[X.PHI], x[X.THETA], x[X.PSI])
        vb = (x[X.U], x[X.V], x[X.W])
        vn = R[0][0] * vb[0] + R[0][1] * vb[1] + R[0][2] * vb[2]
        ve = R[1][0] * vb[0] + R[1][1] * vb[1] + R[1][2] * vb[2]
        Vg = math.hypot(vn, ve)
        e = rng.standard_normal(2)
        course_std = p.gps_vg_std / max(Vg, 1e-3)
        return GpsSample(
            north=float(x[X.PN] + s.gps_error[0]),
            east=float(x[X.PE] + s.gps_error[1]),
            altitude=float(-x[X.PD] + s.gps_error[2]),
            ground_speed=float(Vg + p.gps_vg_std * e[0]),
            course=wrap_pi(math.atan2(ve, vn) + course_std * e[1]),
        )
