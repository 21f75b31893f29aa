"""Full-state extended Kalman filter on the aircraft's own 6-DOF model.

Why a full-state EKF rather than Beard & McLain's cascade. The cascade (an attitude EKF driven by the
gyros and a position/wind EKF driven by GPS) is model-free, which makes it robust to a wrong airframe, but
its accelerometer update assumes unaccelerated flight (it is biased in every turn and pull-up) and it
does not estimate the body velocities, alpha or beta that the controllers in this toolkit consume. Here
the plant model *is* known (the same :class:`~fwctl.model.dynamics.Model` simulates it), so the filter
propagates the 12 states with that model and the applied inputs, and updates them with every sensor:
gyros, accelerometers (the model's specific force, so turns and pull-ups are not errors), barometric
altitude, differential pressure, magnetic heading and GPS. The filter state (20,) adds the steady
horizontal wind, three body-axis gust states (first-order Gauss-Markov, a one-pole stand-in for the
Dryden spectra) and the three GPS Gauss-Markov position errors (:class:`~fwctl.estimation.ekf_model.E`).
The gust states let the filter explain the accelerations and pitot readings that turbulence causes;
remaining model errors (thrust, aerodynamics) enter as process noise on the velocities and rates.

Jacobians. ``F`` and every ``H`` are CasADi automatic differentiation of the one model
(:func:`fwctl.model.dynamics.derivatives` traced with ``ops=CASADI``), see
:mod:`fwctl.estimation.ekf_model`; nothing is hand-derived. ``F = I + A dt + (A dt)^2 / 2`` with
``A = df/dx`` at the prior; the state itself is propagated with the plant's RK4.

Two implementations of exactly the same filter:

* :class:`EKF` (``"ekf"``), the fast path: the whole predict and each whole update are one fused CasADi
  SX function each (Cholesky solve of the innovation covariance, Joseph form), evaluated through
  CasADi's buffer API on preallocated numpy arrays, compiled to C when a compiler is available
  (:mod:`fwctl.model.compile`).
* :class:`~fwctl.estimation.ekf_reference.FilterpyEKF` (``"ekf-filterpy"``), the reference:
  ``filterpy.kalman.ExtendedKalmanFilter`` with ``predict_x`` overridden by the RK4 step, ``F`` and
  ``H`` from per-step CasADi calls with numpy arguments, filterpy's Joseph-form ``update`` and a
  wrapping ``residual`` for the angles. filterpy is used as is (rather than its building blocks)
  because its ``update`` already is the Joseph form with a residual hook, which makes it an
  independent check of the fused path; its (n, 1) column vectors stay inside the class.

Both propagate at the IMU rate, update with the IMU/air-data vector every step and with GPS whenever a
fix is present (a GPS outage simply means no GPS updates: the GPS-error states and the position drift
grow in the covariance and collapse again when fixes return), wrap the heading and course residuals and
the heading state with :func:`~fwctl.model.frames.wrap_pi`, and symmetrize ``P``. :class:`EKF` can
also iterate the IMU/air-data update (``EKFSettings.imu_iterations``, iterated EKF).

Consistency and the second-order term. The accelerometers (0.025 m/s^2) pin the air-relative velocity
``v_b - R(phi, theta, psi)^T w - gusts`` to millimetres per second at every step, and that expression is
bilinear in the attitude and the steady wind. Linearized at the estimate, the EKF ignores the product of
the attitude error and the wind error (about 0.035 rad x 3 m/s = 0.1 m/s with the default initial
covariance, i.e. tens of the accelerometers' standard deviations). The wind is not observable from one
IMU sample (only the wind-plus-gust sum is), so relinearizing (the iterated EKF) cannot remove the term,
and the filter becomes confidently wrong about the wind/gust split and the attitude: on a matched
Monte-Carlo (truth driven by exactly the filter's noise models, initial errors drawn from the default
``P0``) the first-order filter's average NEES (17 dof) is ~600 over the first 2 s and still ~64 at
10-20 s. The second-order update (``EKFSettings.second_order``, default) adds the covariance of that
curvature term to the innovation covariance, which removes the overconfidence: average NEES 17.2
(M = 32 runs, after 2 s) and 17.5 over the first 2 s. The rest of the filter was checked on the same
Monte-Carlo and is consistent: ``F = I + A dt + (A dt)^2 / 2`` vs the plant's RK4 and the discrete
process noise ``Qd = Qc dt`` (the truth adds exactly that noise after each RK4 step) leave no visible
bias; with a small initial covariance (where the bilinear term is negligible) the first-order filter's
per-state ``e^2 / P`` are 0.75-1.2 with M = 128 (the "roll 1.55" of an 8-run Monte-Carlo was sampling
noise: the roll error is correlated over the whole run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.estimation.ekf_model import (
    NE,
    NZ_GPS,
    NZ_IMU,
    E,
    fused_steps,
)
from fwctl.estimation.protocol import Truth
from fwctl.estimation.sensors import DEFAULT_SENSORS, Measurement, SensorParams, gps_gm_stationary_std
from fwctl.estimation.truth import obs_errors
from fwctl.model.compile import CompileError, compiler
from fwctl.model.dynamics import Model
from fwctl.model.frames import wrap_pi
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, NX
from fwctl.model.wind import DrydenParams

__all__ = [
    "BACKENDS",
    "DEFAULT_SETTINGS",
    "EKF",
    "EKFSettings",
    "NEES_DOF",
    "check_initial_state",
    "counter_stats",
    "filter_parameters",
    "nees",
]

BACKENDS = ("auto", "compiled", "sx")
#: Degrees of freedom of :meth:`EKF.nees`: 12 aircraft states, 2 steady-wind and 3 gust states.
NEES_DOF = NX + 5
_ANGLES = (E.PHI, E.THETA, E.PSI)


@dataclass(frozen=True, slots=True)
class EKFSettings:
    """Tuning of the full-state EKF.

    Process noise is continuous white noise on each state's derivative; its discrete covariance over a
    step ``dt`` is ``std^2 dt``.

    Attributes
    ----------
    position_noise_std : float
        On pn, pe, pd [m/sqrt(s)].
    velocity_noise_std : float
        On u, v, w [m/s/sqrt(s)] (unmodelled forces: gusts, thrust and drag errors).
    angle_noise_std : float
        On phi, theta, psi [rad/sqrt(s)].
    rate_noise_std : float
        On p, q, r [rad/s/sqrt(s)] (unmodelled moments).
    wind_noise_std : float
        Random walk of the steady wind (wn, we) [m/s/sqrt(s)].
    gust_std : float
        Stationary std of each body-axis gust state [m/s] (Dryden "light" is about 1 m/s).
    gust_length : float
        Correlation length L of the gust states [m]; their correlation time is L / Va.
    position0_std, velocity0_std, angle0_std, rate0_std, wind0_std, gps_error0_std : float
        Initial standard deviations [m, m/s, rad, rad/s, m/s, m] of :meth:`EKF.reset` (the gust states
        start with ``gust_std``).
    gps_position_floor_std : float
        White noise assumed on the GPS north/east/altitude on top of the modelled Gauss-Markov error [m]
        (keeps the innovation covariance well conditioned).
    imu_iterations : int
        Iterations of the IMU/air-data update: 1 is the EKF; 2 or more is the iterated EKF, which
        relinearizes the very precise accelerometer model at the posterior (see
        :func:`fwctl.estimation.ekf_model._update`). Costs about 3 us per extra iteration. It does not
        cure the start-up overconfidence (the wind is not observable within one update): on the matched
        Monte-Carlo of the tests (default P0, M = 32) the first-order filter's average NEES after 2 s is
        24.6 with 2 iterations (97.5 with 1; 3 or 5 iterations: no better), and with ``second_order``
        2 iterations give 18.2 against 17.2 for 1, so 1 stays the default.
    second_order : bool
        Add the second-order terms of the IMU/air-data model to its update (Gaussian second-order
        filter, :func:`fwctl.estimation.ekf_model._second_order`): the expected curvature term shifts the
        predicted measurement and its covariance ``tr(Z_i P Z_j P) / 2`` is added to the innovation
        covariance. Without it the filter is overconfident (NEES ~6x its 17 dof after 20 s) when
        started with the default initial covariance; see the module docstring. Costs about 9 us.
    backend : str
        ``"compiled"`` (C via the system compiler), ``"sx"`` (CasADi's SX virtual machine, about 8x
        slower) or ``"auto"`` (compiled if a compiler is found and compiles, else SX).
    """

    position_noise_std: float = 0.05
    velocity_noise_std: float = 0.5
    angle_noise_std: float = 0.002
    rate_noise_std: float = 0.1
    wind_noise_std: float = 0.05
    gust_std: float = 1.0
    gust_length: float = 200.0
    position0_std: float = 1.0
    velocity0_std: float = 0.5
    angle0_std: float = math.radians(2.0)
    rate0_std: float = math.radians(1.0)
    wind0_std: float = 3.0
    gps_error0_std: float = 0.5
    gps_position_floor_std: float = 0.05
    imu_iterations: int = 1
    second_order: bool = True
    backend: str = "auto"

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "backend":
                if v not in BACKENDS:
                    raise ValueError(f"EKFSettings.backend must be one of {BACKENDS}, got {v!r}")
                continue
            if f.name == "second_order":
                if not isinstance(v, bool):
                    raise ValueError(f"EKFSettings.second_order must be a bool, got {v!r}")
                continue
            if f.name == "imu_iterations":
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise ValueError(f"EKFSettings.imu_iterations must be an integer >= 1, got {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"EKFSettings.{f.name} must be a finite number > 0, got {v!r}")

    @classmethod
    def for_turbulence(cls, dryden: DrydenParams, **overrides: Any) -> EKFSettings:
        """Settings whose gust states match a Dryden turbulence setting.

        Parameters
        ----------
        dryden : DrydenParams
            The expected turbulence (e.g. ``fwctl.model.wind.dryden_params("light", altitude)``);
            ``gust_std`` becomes its largest intensity and ``gust_length`` its ``L_u``. Without
            turbulence (all intensities zero) the defaults are kept.
        **overrides
            Any other field.

        Returns
        -------
        EKFSettings
        """
        kw: dict[str, Any] = {}
        sigma = max(dryden.sigma_u, dryden.sigma_v, dryden.sigma_w)
        if sigma > 0:
            kw = {"gust_std": float(sigma), "gust_length": float(dryden.L_u)}
        kw.update(overrides)
        return cls(**kw)

    def process_intensities(self) -> NDArray[np.float64]:
        """Continuous process-noise variances per second of the 12 aircraft and 2 wind states, shape (14,)."""
        blocks = (
            (self.position_noise_std, 3), (self.velocity_noise_std, 3), (self.angle_noise_std, 3),
            (self.rate_noise_std, 3), (self.wind_noise_std, 2),
        )  # fmt: skip
        return np.concatenate([np.full(n, s * s) for s, n in blocks])

    def initial_std(self) -> NDArray[np.float64]:
        """Initial standard deviations of the 20 filter states, shape (20,)."""
        blocks = (
            (self.position0_std, 3), (self.velocity0_std, 3), (self.angle0_std, 3), (self.rate0_std, 3),
            (self.wind0_std, 2), (self.gust_std, 3), (self.gps_error0_std, 3),
        )  # fmt: skip
        return np.concatenate([np.full(n, s) for s, n in blocks])


DEFAULT_SETTINGS = EKFSettings()


def filter_parameters(sensors: SensorParams, settings: EKFSettings) -> tuple[NDArray, NDArray, NDArray]:
    """(prm_pred, prm_imu, prm_gps) numeric parameter vectors of the fused functions (dt set per step)."""
    stat = gps_gm_stationary_std(sensors)
    pp = np.concatenate(
        [[sensors.imu_dt], settings.process_intensities(), [sensors.gps_gm_rate], stat * stat,
         [settings.gust_std**2, settings.gust_length]]
    )  # fmt: skip
    s = sensors
    pi = np.array(
        [s.gyro_std**2, s.accel_std**2, s.static_pressure_std**2, s.diff_pressure_std**2, s.heading_std**2,
         s.declination]
    )  # fmt: skip
    fl = settings.gps_position_floor_std**2
    pg = np.array([fl, fl, s.gps_vg_std**2])
    return pp, pi, pg


def check_initial_state(x0: NDArray, u0: NDArray) -> tuple[NDArray, NDArray]:
    """The initial state (12,) and inputs (4,) as float arrays; ``ValueError`` if a shape is wrong or a value is
    not finite."""
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    if x0.shape != (NX,) or u0.shape != (NU,):
        raise ValueError(f"x0 and u0 must have shapes (12,) and (4,), got {x0.shape} and {u0.shape}")
    if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(u0))):
        raise ValueError("x0 and u0 must be finite")
    return x0, u0


def nees(x: NDArray, P: NDArray, x_true: NDArray, wind_true: NDArray) -> float:
    """Normalized estimation error squared of the first :data:`NEES_DOF` filter states (12 aircraft states,
    horizontal steady wind, gust velocities) against the truth, angles wrapped [dimensionless]."""
    w = np.asarray(wind_true, dtype=float)
    e = x[:NEES_DOF] - np.concatenate([np.asarray(x_true, dtype=float), w[:2], w[3:6]])
    for i in _ANGLES:
        e[i] = wrap_pi(e[i])
    L = np.linalg.cholesky(P[:NEES_DOF, :NEES_DOF])
    v = np.linalg.solve(L, e)
    return float(v @ v)


class EKF:
    """Fast full-state EKF (fused CasADi steps); satisfies :class:`~fwctl.estimation.protocol.Estimator`.

    Parameters
    ----------
    ac : Aircraft or Model
        The aircraft (a default :class:`Model` is built) or the model the plant uses.
    sensors : SensorParams
        The sensor specification (noise variances for R, GPS Gauss-Markov model, declination, IMU rate).
    settings : EKFSettings
        Process noise, initial covariance and backend.

    Attributes
    ----------
    name : str
        ``"ekf"``.
    dt : float
        Propagation period [s] (``sensors.imu_dt``).
    backend : str
        The backend in use, ``"compiled"`` or ``"sx"``.

    Notes
    -----
    :meth:`step` does not copy the state between the fused calls: each reads and writes preallocated
    arrays (two alternating buffers), so a step costs about 28 us compiled with the second-order term
    (19 us without; medians on the 2-core dev machine, same run); about 120 us on the SX virtual machine
    without it, 280 us for the filterpy reference. After an
    exception in :meth:`step` the filter must be :meth:`reset`.

    The aircraft parameters are constants in the traced expressions, so every distinct aircraft costs
    one trace and, compiled, one C build (about 17 s with the second-order update, then cached on disk):
    give the filter the nominal model, not a per-run perturbed one.
    """

    uses_truth = False

    def __init__(
        self,
        ac: Aircraft | Model,
        sensors: SensorParams = DEFAULT_SENSORS,
        settings: EKFSettings = DEFAULT_SETTINGS,
        *,
        name: str = "ekf",
    ) -> None:
        self.model = ac if isinstance(ac, Model) else Model(ac)
        self.sensors = sensors
        self.settings = settings
        self.name = name
        self.dt = sensors.imu_dt
        predict, upd_imu, upd_gps = self._steps(settings.backend)
        self._pp, self._pi, self._pg = filter_parameters(sensors, settings)
        self._xa, self._xb = np.zeros(NE), np.zeros(NE)
        self._Pa, self._Pb = np.zeros((NE, NE)), np.zeros((NE, NE))
        self._u = np.zeros(NU)
        self._zi, self._zg = np.zeros(NZ_IMU), np.zeros(NZ_GPS)
        self._yi, self._yg = np.zeros(NZ_IMU), np.zeros(NZ_GPS)
        self._nisi, self._nisg = np.zeros(1), np.zeros(1)
        self._obs = np.zeros(NOBS)
        self._keep: list[Any] = []
        self._ev_pred = self._bind(predict, (self._xa, self._Pa, self._u, self._pp), (self._xb, self._Pb))
        self._ev_imu = self._bind(
            upd_imu,
            (self._xb, self._Pb, self._u, self._zi, self._pi),
            (self._xa, self._Pa, self._yi, self._nisi, self._obs),
        )
        self._ev_gps = self._bind(
            upd_gps, (self._xa, self._Pa, self._zg, self._pg), (self._xb, self._Pb, self._yg, self._nisg, self._obs)
        )  # fmt: skip
        self._t = 0.0
        self._counts = np.zeros(4)  # steps, gps updates, sum NIS imu, sum NIS gps

    def _steps(self, backend: str) -> tuple[Any, Any, Any]:
        it, so = self.settings.imu_iterations, self.settings.second_order
        if backend == "compiled" or (backend == "auto" and compiler() is not None):
            try:
                steps = fused_steps(self.model, True, it, so)
                self.backend = "compiled"
                return steps
            except CompileError:
                if backend == "compiled":
                    raise
        self.backend = "sx"
        return fused_steps(self.model, False, it, so)

    def initial_covariance(self) -> NDArray[np.float64]:
        """Initial covariance of :meth:`reset`, shape (20, 20) (diagonal)."""
        return np.diag(self.settings.initial_std() ** 2)

    def reset(self, x0: NDArray, u0: NDArray, t0: float = 0.0, *, wind0: tuple[float, float] = (0.0, 0.0)) -> None:
        """Initialise at state ``x0`` (12,) with inputs ``u0`` (4,) at ``t0`` [s], wind ``wind0`` (wn, we) [m/s]."""
        x0, u0 = check_initial_state(x0, u0)
        self._xa[:NX] = x0
        self._xa[E.WN], self._xa[E.WE] = wind0
        self._xa[E.BN :] = 0.0
        self._xa[E.PSI] = wrap_pi(self._xa[E.PSI])
        self._Pa[:] = self.initial_covariance()
        self._u[:] = u0
        self._t = float(t0)
        self._counts[:] = 0.0

    def step(self, t: float, meas: Measurement, u: NDArray, *, truth: Truth | None = None) -> NDArray[np.float64]:
        """Propagate from the previous step to ``t`` [s] with inputs ``u`` (4,), then update with ``meas``.

        Parameters
        ----------
        t : float
            Time of the measurement [s], not before the previous step (equal: update only).
        meas : Measurement
            Sensor outputs at ``t``; its GPS fix, if any, is fused after the IMU/air-data vector.
        u : ndarray, shape (4,)
            Inputs applied over the step that just ended (also used by the accelerometer model).
        truth : Truth, optional
            Ignored (``uses_truth`` is False).

        Returns
        -------
        ndarray, shape (16,)
            The posterior in the Obs layout (air data and course from the estimated wind).

        Raises
        ------
        ValueError
            If ``t`` is before the previous step, or the measurement or inputs are not finite.
        FloatingPointError
            If the filter diverged (non-finite posterior).
        """
        dt = t - self._t
        if dt < 0:
            raise ValueError(f"EKF.step: t = {t} is before the previous step at {self._t}")
        self._u[:] = u
        zi = self._zi
        zi[0:3] = meas.gyro
        zi[3:6] = meas.accel
        zi[6], zi[7], zi[8] = meas.altitude, meas.diff_pressure, meas.heading
        if not (np.isfinite(zi).all() and np.isfinite(self._u).all()):
            raise ValueError(f"EKF.step: non-finite measurement or inputs at t = {t}")
        if dt > 0:
            self._pp[0] = dt
            self._ev_pred()
        else:
            self._xb[:] = self._xa
            self._Pb[:] = self._Pa
        self._ev_imu()
        c = self._counts
        c[0] += 1
        c[2] += self._nisi[0]
        if meas.gps is not None:
            g = meas.gps
            zg = self._zg
            zg[0], zg[1], zg[2], zg[3], zg[4] = g.north, g.east, g.altitude, g.ground_speed, g.course
            if not np.isfinite(zg).all():
                raise ValueError(f"EKF.step: non-finite GPS fix at t = {t}")
            self._ev_gps()
            self._xa[:] = self._xb
            self._Pa[:] = self._Pb
            c[1] += 1
            c[3] += self._nisg[0]
        if not math.isfinite(c[2] + c[3]):
            raise FloatingPointError(f"EKF diverged at t = {t} (non-finite innovation statistic)")
        self._t = float(t)
        return self._obs.copy()

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickle / deepcopy support: rebuild the (cached) functions and buffers, copy the filter state."""
        state = {
            "x": self._xa.copy(), "P": self._Pa.copy(), "u": self._u.copy(), "obs": self._obs.copy(),
            "t": self._t, "counts": self._counts.copy(),
        }  # fmt: skip
        args = (self.model.aircraft, self.model.opts, self.sensors, self.settings, self.name, state)
        return (_rebuild_ekf, args)

    def _bind(self, f: Any, args: tuple[NDArray, ...], res: tuple[NDArray, ...]) -> Any:
        """Bind preallocated arrays to a CasADi function's buffers; returns the zero-argument evaluator."""
        buf, ev = f.buffer()
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(res):
            buf.set_res(i, memoryview(a))
        self._keep.append(buf)
        return ev

    # -- diagnostics -----------------------------------------------------------------------------------
    @property
    def x(self) -> NDArray[np.float64]:
        """Filter state (20,) in the E layout (a copy)."""
        return self._xa.copy()

    @property
    def P(self) -> NDArray[np.float64]:  # noqa: N802 - the covariance keeps its usual symbol
        """Filter covariance (20, 20) (a copy)."""
        return self._Pa.copy()

    @property
    def obs(self) -> NDArray[np.float64]:
        """Last returned estimate (16,) in the Obs layout (a copy)."""
        return self._obs.copy()

    @property
    def innovation_imu(self) -> NDArray[np.float64]:
        """Last IMU/air-data innovation (9,) (heading wrapped)."""
        return self._yi.copy()

    def nees(self, x_true: NDArray, wind_true: NDArray) -> float:
        """NEES of the 12 aircraft states, the steady wind and the gusts (17 dof; GPS errors marginalized).

        Parameters
        ----------
        x_true : ndarray, shape (12,)
            True state.
        wind_true : ndarray, shape (6,)
            True wind; its steady (wn, we) and body gusts (ug, vg, wg) are compared with the wind and gust
            states (a true vertical steady wind wd has no filter state and is ignored).
        """
        return nees(self._xa, self._Pa, x_true, wind_true)

    def errors(self, x_true: NDArray, wind_true: NDArray) -> dict[str, float]:
        """Estimate minus truth: phi, theta, psi, chi [rad], pn, pe, h [m], Va [m/s] (angles wrapped)."""
        return obs_errors(self._obs, x_true, wind_true)

    def stats(self) -> dict[str, Any]:
        """Steps, GPS updates, mean NIS of the IMU (9 dof) and GPS (5 dof) updates, backend."""
        return counter_stats(self._counts, self.backend)


def _rebuild_ekf(
    aircraft: Aircraft, opts: Any, sensors: SensorParams, settings: EKFSettings, name: str, state: dict[str, Any]
) -> EKF:
    ekf = EKF(Model(aircraft, opts), sensors, settings, name=name)
    ekf._xa[:], ekf._Pa[:], ekf._u[:], ekf._obs[:] = state["x"], state["P"], state["u"], state["obs"]
    ekf._t = state["t"]
    ekf._counts[:] = state["counts"]
    return ekf


def counter_stats(counts: NDArray, backend: str) -> dict[str, Any]:
    """Filter counters (steps, GPS updates, summed NIS of the IMU and GPS updates) as the ``stats()`` dict."""
    n, ng, si, sg = counts
    return {
        "steps": int(n),
        "gps_updates": int(ng),
        "nis_imu_mean": si / n if n else math.nan,
        "nis_gps_mean": sg / ng if ng else math.nan,
        "backend": backend,
    }
