"""The closed-loop harness: flies any controller through a scenario and records the run.

The plant integrates at the scenario's step (RK4, default 100 Hz); the controller runs at its own sample
period, which must be a whole multiple of the plant step; the estimator (if any) runs at the plant step
(its IMU rate). Inputs are held between controller samples. A run that diverges (non-finite state,
ground contact, stall, attitude beyond limits) ends early with its reason; everything recorded up to that
point is kept.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.protocol import Controller
from fwctl.estimation.protocol import Truth
from fwctl.model.dynamics import Model
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, NX, Obs, X
from fwctl.model.wind import wind_series
from fwctl.sim.plant import Actuators, Plant
from fwctl.sim.scenario import Reference, Scenario

__all__ = ["Trajectory", "run", "DivergenceLimits", "model_for"]


@dataclass(frozen=True)
class DivergenceLimits:
    """When a run is declared diverged.

    Attributes
    ----------
    alpha_margin : float
        Stall: alpha beyond the aircraft's stall-blend angle (or alpha_max + margin) [rad].
    phi_max, theta_max : float
        Attitude limits [rad].
    min_altitude : float
        Ground [m].
    min_airspeed_factor : float
        Airspeed below this fraction of the aircraft's Va_min is a stall [-].
    """

    alpha_margin: float = math.radians(5.0)
    phi_max: float = math.radians(85.0)
    theta_max: float = math.radians(75.0)
    min_altitude: float = 0.0
    min_airspeed_factor: float = 0.6


@dataclass
class Trajectory:
    """Named time series of one run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    x : ndarray, shape (n, 12)
        True state.
    y : ndarray, shape (n, 16)
        True observation (Obs layout): the states plus Va, alpha, beta, chi.
    u : ndarray, shape (n, 4)
        Applied (actuator) inputs; row k is held over [t_k, t_k+1).
    u_cmd : ndarray, shape (n, 4)
        Controller commands.
    ref : ndarray, shape (n, 4)
        References (Ref layout).
    wind : ndarray, shape (n, 6)
        Wind.
    yhat : ndarray or None, shape (n, 16)
        The observation the controller saw (estimate), if an estimator was used.
    compute_time : ndarray
        Controller step wall times [s].
    diverged : bool
        Whether the run ended early.
    reason : str
        Why it diverged ("" otherwise).
    scenario, controller, aircraft : str
        Names.
    u_trim : ndarray, shape (4,)
        Trim inputs of the initial condition.
    u_min, u_max : ndarray, shape (4,)
        Actuator limits.
    rate_max : ndarray or None, shape (4,)
        Actuator rate limits [rad/s, 1/s] (None: unknown, no rate saturation measured).
    reference : Reference
        The scenario's reference profile (for step metrics).
    controller_stats : dict
        Controller counters (e.g. MPC fallbacks).
    estimator_stats : dict
        Estimator counters if an estimator was used.
    nees : ndarray or None
        Normalized estimation error squared per step.
    est_errors : dict
        Estimation error time series per estimated quantity.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    u_cmd: NDArray[np.float64]
    ref: NDArray[np.float64]
    wind: NDArray[np.float64]
    yhat: NDArray[np.float64] | None
    compute_time: NDArray[np.float64]
    diverged: bool
    reason: str
    scenario: str
    controller: str
    aircraft: str
    u_trim: NDArray[np.float64]
    u_min: NDArray[np.float64]
    u_max: NDArray[np.float64]
    reference: Reference | None = None
    rate_max: NDArray[np.float64] | None = None
    controller_stats: dict[str, Any] = field(default_factory=dict)
    estimator_stats: dict[str, Any] = field(default_factory=dict)
    nees: NDArray[np.float64] | None = None
    est_errors: dict[str, NDArray[np.float64]] = field(default_factory=dict)


_MODELS: dict[int, tuple[Aircraft, Model]] = {}


def model_for(ac: Aircraft) -> Model:
    """A compiled model per aircraft, reused across runs (compilation costs ~0.3 s)."""
    key = id(ac)
    hit = _MODELS.get(key)
    if hit is None or hit[0] is not ac:
        hit = (ac, Model(ac))
        _MODELS[key] = hit
    return hit[1]


def _divergence(ac: Aircraft, y: list[float], lim: DivergenceLimits) -> str:
    """Why a run must stop, from the observation as a list of floats ("" if it is healthy)."""
    if not math.isfinite(math.fsum(y)):
        return "non-finite state"
    if -y[X.PD] < lim.min_altitude:
        return "ground contact"
    if y[Obs.VA] < lim.min_airspeed_factor * ac.limits.Va_min:
        return f"stall: airspeed {y[Obs.VA]:.1f} m/s"
    if y[Obs.ALPHA] > ac.aero.alpha_max + lim.alpha_margin:
        return f"stall: alpha {math.degrees(y[Obs.ALPHA]):.1f} deg"
    if abs(y[X.PHI]) > lim.phi_max:
        return f"attitude: bank {math.degrees(y[X.PHI]):.0f} deg"
    if abs(y[X.THETA]) > lim.theta_max:
        return f"attitude: pitch {math.degrees(y[X.THETA]):.0f} deg"
    return ""


def run(
    scenario: Scenario,
    controller: Controller,
    estimator: Any | None = None,
    sensors: Any | None = None,
    limits: DivergenceLimits = DivergenceLimits(),
) -> Trajectory:
    """Fly ``controller`` through ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The run.
    controller : Controller
        Any object satisfying :class:`~fwctl.design.protocol.Controller`.
    estimator : optional
        An estimator (``fwctl.estimation``): its output replaces the true observation fed to the
        controller. Requires ``sensors``.
    sensors : optional
        A sensor suite producing measurements from the true state.
    limits : DivergenceLimits
        When to stop a run as diverged.

    Returns
    -------
    Trajectory
    """
    ac = scenario.aircraft
    model = model_for(ac)
    dt = scenario.dt
    ratio = controller.dt / dt
    k_ctrl = int(round(ratio))
    if k_ctrl < 1 or abs(ratio - k_ctrl) > 1e-9:
        raise ValueError(f"controller dt {controller.dt} s is not a whole multiple of the plant step {dt} s")
    if estimator is not None and sensors is None:
        raise ValueError("an estimator needs a sensor suite")
    n = scenario.n_steps
    t = np.arange(n + 1) * dt
    tp = scenario.trim
    W = wind_series(scenario.wind, t, tp.Va)
    R = scenario.reference.sample(t)
    plant = Plant(model, Actuators.from_aircraft(ac, scenario.actuator_lag), dt)
    plant.reset(tp.x, tp.u, W[0])
    controller.reset(0.0)
    if estimator is not None:
        estimator.reset(tp.x, tp.u, 0.0)
        sensors.reset()
    Xs = np.empty((n + 1, NX))
    Ys = np.empty((n + 1, NOBS))
    Us = np.empty((n + 1, NU))
    Uc = np.empty((n + 1, NU))
    Yh = np.empty((n + 1, NOBS)) if estimator is not None else None
    nees = np.empty(n + 1) if estimator is not None else None
    errs: dict[str, list[float]] = {}
    ctimes: list[float] = []
    u_cmd = tp.u.copy()
    reason = ""
    last = n
    perf = time.perf_counter
    for k in range(n + 1):
        Xs[k] = plant.x
        Ys[k] = plant.y
        if estimator is not None:
            meas = sensors.measure(t[k], plant.x, plant.xdot, W[k])
            try:
                obs = estimator.step(t[k], meas, plant.u, truth=Truth(plant.x, W[k]))
            except (FloatingPointError, ValueError) as exc:
                reason = f"estimator failed: {exc}"
                last = k - 1
                break
            Yh[k] = obs  # type: ignore[index]
            nees[k] = estimator.nees(plant.x, W[k])  # type: ignore[index]
            for key, val in estimator.errors(plant.x, W[k]).items():
                errs.setdefault(key, []).append(val)
        else:
            obs = plant.y
        if k % k_ctrl == 0:
            t0 = perf()
            u_cmd = controller.step(t[k], obs, R[k])
            ctimes.append(perf() - t0)
        Uc[k] = u_cmd
        reason = _divergence(ac, plant.y.tolist(), limits)
        if reason:
            last = k
            Us[k] = plant.u
            break
        plant.actuate(u_cmd)
        Us[k] = plant.u
        if k < n:
            plant.step(W[k], W[k + 1])
    m = last + 1
    if m < 1:
        raise RuntimeError(f"run ended before its first step: {reason}")
    return Trajectory(
        t=t[:m], x=Xs[:m], y=Ys[:m], u=Us[:m], u_cmd=Uc[:m], ref=R[:m], wind=W[:m],
        yhat=None if Yh is None else Yh[:m], compute_time=np.asarray(ctimes),
        diverged=bool(reason), reason=reason, scenario=scenario.name,
        controller=getattr(controller, "name", type(controller).__name__), aircraft=ac.name,
        u_trim=tp.u.copy(), u_min=ac.limits.u_min, u_max=ac.limits.u_max,
        reference=scenario.reference, rate_max=ac.limits.rate_max,
        controller_stats=dict(controller.stats()) if hasattr(controller, "stats") else {},
        estimator_stats=dict(estimator.stats()) if estimator is not None else {},
        nees=None if nees is None else nees[:m],
        est_errors={k_: np.asarray(v) for k_, v in errs.items()},
    )  # fmt: skip
