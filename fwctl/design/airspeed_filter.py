"""Airspeed feedback that turbulence does not slam: a complementary filter shared by PID, LQR and MPC.

The airspeed loops (PID throttle and airspeed-with-pitch loops, the airspeed output of the LQR and MPC)
regulate the aircraft's energy relative to the air mass. Turbulence changes the measured airspeed by
several m/s within seconds (Dryden "moderate" at 1524 m: sigma_u = 3 m/s, correlation time L_u / Va ~ 10 s)
while the aircraft's own speed hardly changes: fed back raw, the gusts drive the throttle from stop to
stop. The filter separates the two by their origin rather than by a low-pass on the airspeed (which would
lag the aircraft's own speed changes as much as the gusts):

* the total wind is measured each sample as ``w_m = v_ned - v_air_ned``: the inertial velocity
  ``v_ned = R(phi, theta, psi) (u, v, w)`` (GPS/INS: the observed body velocities are ground-relative)
  minus the air-relative velocity from the air data, ``v_air_ned = R Va (cos a cos b, sin b, sin a cos b)``;
* the wind estimate follows it through a first-order low-pass of crossover ``omega`` [rad/s]:
  ``w_f += a (w_m - w_f)`` with ``a = 1 - exp(-omega dt)``; during the first ``init_time`` after a reset
  ``a = 1 / n`` (n-th sample), i.e. the running mean, so that an error of the first samples (an estimator
  still converging: 0.3 m/s at t = 0 on the EKF) does not linger for ``1 / omega`` seconds;
* the filtered airspeed is the inertial velocity relative to that wind, ``Va_f = |v_ned - w_f|``.

Seen from the airspeed, this is a complementary filter of the pitot airspeed (below ``omega``) and the
inertially measured speed change (above ``omega``; the integral of the longitudinal acceleration, here
read as the change of the observed inertial velocity): the aircraft's own accelerations pass without lag
at every frequency, gusts faster than ``omega`` are removed, and a steady wind, slow gusts and a sensor
bias are followed with time constant ``1 / omega``. The filter starts at the first observation after
:meth:`AirspeedFilter.reset` (no start-up transient) and only needs the observation vector, so it works
on the true state and on the estimator's output alike.

The LQR and MPC also feed back the body velocity relative to that filtered air mass, ``v_b - R^T w_f``,
instead of the ground-relative ``v_b``: their design model is the still-air linearization about the
air-relative trim (:func:`fwctl.design.registry.design_model`), so that a steady wind is no state
deviation on any heading (with ``v_b`` the wind appears as a velocity deviation that rotates with the
heading and that the integrators must absorb after every turn).

What it cannot remove: the throttle the altitude hold needs in vertical gusts. In the Cessna's moderate
turbulence (sigma_w = 3 m/s, L_w = 533 m, trim throttle 49 %) holding altitude and airspeed in a steady
draft takes full throttle beyond a 4.8 m/s downdraft and idle beyond a 4.6 m/s updraft; in the
gust-rejection run (seed 0) the vertical gust is beyond those 17.8 % of the time. With the horizontal gusts
alone the filter takes the throttle off its stops entirely (PID 26 -> 0 %, LQR 12 -> 0 %, MPC 10 -> 0 %),
with all of them it brings 49 / 39 / 33 % down to 31 / 19 / 19 % (true state; within 0.1 % of the range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.frames import SCALAR, mat_t_vec, mat_vec, rotation_body_to_ned
from fwctl.model.state import Obs

__all__ = ["AirspeedFilter", "AirspeedFilterSettings", "filter_step", "measured_wind"]

FloatArray = NDArray[np.float64]
Vec3 = tuple[Any, Any, Any]


def measured_wind(y: Any, ops: SimpleNamespace = SCALAR) -> Vec3:
    """Total wind (north, east, down) [m/s] one observation measures: ``v_ned - v_air_ned``.

    The inertial velocity ``R (u, v, w)`` minus the air-relative velocity from the air data,
    ``R Va (cos a cos b, sin b, sin a cos b)`` (the inverse of :func:`fwctl.model.dynamics.air_data`): the
    measurement :func:`filter_step` low-passes, and the steady wind the NMPC's prediction assumes.

    Parameters
    ----------
    y : sequence, shape (NOBS,)
        Observation (:class:`~fwctl.model.state.Obs` layout).
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.SCALAR` (floats) or :data:`~fwctl.model.frames.CASADI` (symbols).

    Returns
    -------
    tuple of 3
        The measured wind (north, east, down) [m/s].
    """
    return _wind_in_ned(y, ops)[0]


def _wind_in_ned(y: Any, ops: SimpleNamespace) -> tuple[Vec3, list[list[Any]]]:
    """:func:`measured_wind` and the body-to-NED rotation it used."""
    u, v, w, va, al, be = y[3], y[4], y[5], y[12], y[13], y[14]  # Obs.U, V, W, VA, ALPHA, BETA
    R = rotation_body_to_ned(y[6], y[7], y[8], ops)  # Obs.PHI, THETA, PSI
    cos, sin = ops.cos, ops.sin
    cb = cos(be)
    # body velocity minus air-relative velocity (the total wind in body axes), then to NED
    return mat_vec(R, (u - va * cos(al) * cb, v - va * sin(be), w - va * sin(al) * cb)), R


def filter_step(y: Any, wind: Any, n: Any, blend: Any, n_avg: Any,
                ops: SimpleNamespace = SCALAR) -> tuple[Any, Vec3, Any, Vec3]:  # fmt: skip
    """One sample of the complementary airspeed filter: the filter's only definition.

    :class:`AirspeedFilter` evaluates it on floats (``ops=SCALAR``; the LQR, MPC and NMPC read their airspeed
    through that object), the PID law traces it with CasADi symbols inside its compiled step
    (:mod:`fwctl.design.pid_law`), and the analysis linearizes it by automatic differentiation
    (:func:`fwctl.design.analysis.blocks.airspeed_filter_block`).

    Parameters
    ----------
    y : sequence, shape (NOBS,)
        Observation (:class:`~fwctl.model.state.Obs` layout): body velocities [m/s], Euler angles [rad] and
        the air data (airspeed [m/s], alpha and beta [rad]) are read.
    wind : sequence of 3
        Current wind estimate (north, east, down) [m/s].
    n : int or float
        Samples since the last reset [-] (0 after a reset: the next sample initializes the estimate).
    blend : float
        Blend factor ``a = 1 - exp(-omega dt)`` of the low-pass after the start-up [-] (1: raw airspeed).
    n_avg : int or float
        Start-up samples averaged (``a = 1 / n`` for the n-th sample up to this count) [-].
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.SCALAR` (floats) or :data:`~fwctl.model.frames.CASADI` (symbols).

    Returns
    -------
    va_f : float or SX
        Filtered airspeed ``|v_b - R^T w_f|`` [m/s].
    wind : tuple of 3
        New wind estimate ``w_f`` (north, east, down) [m/s].
    n : int or float
        ``n + 1``.
    v_rel : tuple of 3
        Body velocity relative to the filtered air mass ``v_b - R^T w_f`` [m/s].
    """
    wm, R = _wind_in_ned(y, ops)
    u, v, w = y[3], y[4], y[5]  # Obs.U, V, W
    n1 = n + 1
    a = ops.if_else(n1 <= n_avg, 1.0 / n1, blend)  # running mean over the start-up time
    # the first sample takes the measurement itself: w + 1 (wm - w) is wm only to round-off, through which the
    # estimate of before a reset (which keeps it) would leak into the run after it (1e-16 on the MPC's z0); from
    # the zero estimate of a new controller both are wm exactly
    first = n1 <= 1
    wf = tuple(ops.if_else(first, wm[i], wind[i] + a * (wm[i] - wind[i])) for i in range(3))
    # velocity relative to the filtered air mass, in body axes: v_b - R^T w_f (its norm is Va_f)
    wb = mat_t_vec(R, wf)
    v_rel = (u - wb[0], v - wb[1], w - wb[2])
    return ops.sqrt(v_rel[0] * v_rel[0] + v_rel[1] * v_rel[1] + v_rel[2] * v_rel[2]), wf, n1, v_rel


@dataclass(frozen=True)
class AirspeedFilterSettings:
    """Settings of :class:`AirspeedFilter`.

    Attributes
    ----------
    omega : float
        Crossover frequency [rad/s] of the wind estimate; ``inf`` disables the filter (raw airspeed fed
        back). Chosen from closed-loop runs of both aircraft in moderate turbulence: 0.2 rad/s left the
        Cessna LQR's throttle on a stop 28 % of the time, 0.05 15 %, 0.02 12 % (raw: 39 %); below 0.05
        the gain is small and a change of the steady wind takes longer than 20 s to be followed.
    init_time : float
        Start-up averaging time [s] (see the module docstring); 0: the first sample initializes the wind.
        On the EKF's airspeed-step runs initializing from the first sample left the true airspeed 0.3 m/s
        off for ~20 s (Aerosonde LQR settling 34 s instead of 3 s); averaging over the whole ``1 / omega``
        instead let more of the first seconds' gusts through (Cessna PID throttle on a stop 36 % instead
        of 29 % on the true state).
    """

    omega: float = 0.05
    init_time: float = 2.0

    def __post_init__(self) -> None:
        if not (isinstance(self.omega, int | float) and self.omega > 0.0 and not math.isnan(self.omega)):
            raise ValueError(f"AirspeedFilterSettings.omega must be > 0 rad/s (inf: no filter), got {self.omega!r}")
        if not (isinstance(self.init_time, int | float) and math.isfinite(self.init_time) and self.init_time >= 0):
            raise ValueError(f"AirspeedFilterSettings.init_time must be >= 0 s, got {self.init_time!r}")

    @property
    def enabled(self) -> bool:
        """Whether the filter changes the airspeed (``omega`` finite)."""
        return math.isfinite(self.omega)


class AirspeedFilter:
    """Complementary airspeed filter (see the module docstring).

    Parameters
    ----------
    dt : float
        Sample period [s] of :meth:`apply`.
    settings : AirspeedFilterSettings
        Crossover frequency.
    """

    def __init__(self, dt: float, settings: AirspeedFilterSettings | None = None) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite sample period [s], got {dt!r}")
        self.settings = settings or AirspeedFilterSettings()
        self.dt = float(dt)
        om = self.settings.omega
        self._a = 1.0 if not math.isfinite(om) else 1.0 - math.exp(-om * self.dt)
        self._n_avg = max(1, min(int(round(1.0 / self._a)), int(round(self.settings.init_time / self.dt))))
        self._w = [0.0, 0.0, 0.0]
        self._v_rel = (0.0, 0.0, 0.0)
        self._n = 0

    def reset(self) -> None:
        """Forget the wind estimate; the next observation initializes it."""
        self._n = 0

    @property
    def blend(self) -> float:
        """Blend factor ``a = 1 - exp(-omega dt)`` of the wind low-pass after the start-up [-] (1 when disabled)."""
        return self._a

    @property
    def startup_samples(self) -> int:
        """Samples averaged at the start (``a = 1 / n`` for the n-th sample up to this count) [-]."""
        return self._n_avg

    @property
    def wind(self) -> FloatArray:
        """Current low-passed wind estimate (north, east, down) [m/s] (a copy)."""
        return np.array(self._w)

    def update(self, y: FloatArray | list[float]) -> float:
        """Advance the filter by one sample with observation ``y`` (Obs layout, (16,)); filtered Va [m/s]."""
        va_f, w, self._n, self._v_rel = filter_step(y, self._w, self._n, self._a, self._n_avg, SCALAR)
        self._w = list(w)
        return va_f  # type: ignore[no-any-return]

    @property
    def relative_velocity(self) -> tuple[float, float, float]:
        """Body velocity relative to the filtered air mass ``v_b - R^T w_f`` [m/s] of the last update."""
        return self._v_rel

    def apply(self, y: FloatArray, *, velocity: bool = False) -> FloatArray:
        """Advance by one sample; a copy of ``y`` with its airspeed (``Obs.VA``) filtered.

        With ``velocity`` the body velocities (``Obs.U:Obs.W``) become the velocity relative to the
        filtered air mass, ``v_b - R^T w_f`` (what the LQR and MPC regulate: a steady wind then is no
        state deviation on any heading, and gusts faster than ``omega`` do not enter it either). A disabled
        filter returns ``y`` unchanged (ground-relative velocities, raw airspeed).
        """
        out = np.array(y, dtype=float)
        if self.settings.enabled:
            out[Obs.VA] = self.update(out.tolist())
            if velocity:
                out[Obs.U], out[Obs.V], out[Obs.W] = self._v_rel
        return out
