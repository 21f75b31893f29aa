"""The fixed-wing-gym closed loop: timing, goal and error evaluation, airspeed schedule and termination.

Everything follows docs/x8.md sections 5, 8 and 9. Per step k = 0, 1, ...:

1. the controller reads the state at t = k dt and the target T_k and returns u_k (held over the step);
2. the plant (:class:`~fwctl.gym.plant.GustPlant`: airframe plus elevon and throttle actuators, in the
   scenario's steady wind and gust sample k, both held over the step) integrates over [k dt, (k+1) dt];
3. with the new state x_{k+1}: the constraint check (|p|, |q|, |r| > 360 deg/s or Va > 70 m/s at any
   sub-step end of the step: failure, the failed step counted in the episode length as PyFly's
   ``steps_count`` counts it; PyFly checks at its integrator stages),
   the goal status G_{k+1} against the **old** target T_k, the termination test (success after 100
   consecutive in-band steps, time-out at 1500 steps), the target update to T_{k+1}
   (:func:`airspeed_target_update`), and the tracking error E_{k+1} against the **new** target.

At reset G_0 and E_0 come from x_0 and T_0. Errors: roll wrap(phi - phi_ref) into [-pi, pi) (the
benchmark's sign), pitch theta_ref - theta, airspeed Va_ref - Va. The airspeed (and alpha, beta) the
controller and the errors see after step k is relative to the steady wind and gust sample k
(docs/x8.md section 13.3); at reset, sample 0 is 0 and only the steady wind enters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from fwctl.gym.plant import NG, GustPlant
from fwctl.gym.testset import AttitudeScenario
from fwctl.model.actuators import NA, ActuatedModel, commanded_inputs
from fwctl.model.dynamics import outputs
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NW, NX, Ctrl, Obs

__all__ = [
    "AttitudeController",
    "Episode",
    "GymProtocol",
    "TERMINATIONS",
    "airspeed_target_update",
    "goal_status",
    "observe",
    "run_episode",
    "tracking_errors",
]

#: How an episode can end.
TERMINATIONS = ("success", "timeout", "failure")
#: The three channels of errors, goals and recorded commands, in order.
CHANNELS = ("roll", "pitch", "Va")


@dataclass(frozen=True)
class GymProtocol:
    """Timing, bands and limits of the benchmark (defaults: exactly docs/x8.md).

    Attributes
    ----------
    dt : float
        Control and plant step [s].
    max_steps : int
        Time-out [steps].
    streak : int
        Consecutive in-band steps that end an episode as a success [steps].
    bounds : tuple of 3 float
        Goal bands: roll [rad], pitch [rad], airspeed [m/s].
    rate_limit : float
        Body-rate constraint [rad/s] (failure beyond).
    va_limit : float
        Airspeed constraint [m/s] (failure beyond).
    n_sub : int
        RK4 sub-steps of the plant per step (see :class:`~fwctl.model.actuators.ActuatedModel`).
    """

    dt: float = 0.01
    max_steps: int = 1500
    streak: int = 100
    bounds: tuple[float, float, float] = (math.radians(5.0), math.radians(5.0), 2.0)
    rate_limit: float = 2.0 * math.pi
    va_limit: float = 70.0
    n_sub: int = 10

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f"GymProtocol.dt must be > 0 s, got {self.dt}")
        if not (self.streak >= 1 and self.max_steps >= 1):
            raise ValueError(f"GymProtocol needs streak >= 1 and max_steps >= 1, got {self.streak}, {self.max_steps}")
        if len(self.bounds) != 3 or any(not b > 0 for b in self.bounds):
            raise ValueError(f"GymProtocol.bounds needs 3 positive bands, got {self.bounds}")


@runtime_checkable
class AttitudeController(Protocol):
    """A controller on the benchmark: reads the observation and the attitude / airspeed target.

    ``step(y, ref)`` gets the observation (Obs layout, (16,): the 12 states plus Va, alpha, beta, chi)
    and the target ``ref`` = (roll [rad], pitch [rad], airspeed [m/s]) and returns the command in the
    Ctrl layout (elevator, aileron, rudder [rad], throttle [-]). It is called every ``dt`` = 0.01 s.
    """

    dt: float
    name: str

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators and warm starts."""

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Command (Ctrl layout, (4,)) for observation y (16,) and target ref (3,) at time t [s]."""


def airspeed_target_update(V: float, theta_r: float, k: int, dt: float) -> float:
    """Airspeed target after step k (k = 1, 2, ...): fixed-wing-gym's "compensate" schedule.

    Parameters
    ----------
    V : float
        Current airspeed target [m/s].
    theta_r : float
        The constant pitch target [rad].
    k : int
        Number of steps taken.
    dt : float
        Step [s].

    Returns
    -------
    float
        New airspeed target [m/s]: a descent (theta_r <= -2.5 deg) lets it grow toward
        28.434 - 40.0841 theta_r, a climb (theta_r >= 5 deg) brings it down to 26.27 - 41.2529 theta_r
        (1/150 of the gap a step, the rest at once at step 750); otherwise unchanged.
    """
    if theta_r <= math.radians(-2.5):
        va_end = 28.434 - 40.0841 * theta_r
        if V <= va_end:
            slope = 7.0 * max(0.0, 1.0 if V < 0.95 * va_end else 1.0 - V / (1.5 * va_end))
        else:
            slope = 0.0
        return V + (slope * (-theta_r) - 0.25) * dt
    if theta_r >= math.radians(5.0):
        va_end = 26.27 - 41.2529 * theta_r
        if V > va_end:
            return V + (va_end - V) / 150.0 if k < 750 else va_end
    return V


def tracking_errors(y: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """Errors (roll wrap(phi - phi_ref) in [-pi, pi), pitch theta_ref - theta, Va_ref - Va), shape (3,)."""
    e_phi = (float(y[Obs.PHI]) - float(target[0]) + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([e_phi, float(target[1]) - float(y[Obs.THETA]), float(target[2]) - float(y[Obs.VA])])


def goal_status(y: NDArray[np.float64], target: NDArray[np.float64], bounds: tuple[float, float, float]
                ) -> NDArray[np.bool_]:  # fmt: skip
    """In-band flags (roll, pitch, Va), shape (3,): |error| <= bound."""
    return np.abs(tracking_errors(y, target)) <= np.asarray(bounds)


def observe(ac: Aircraft, x: NDArray[np.float64], wind: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Observation vector (Obs layout, (16,)) of an airframe state in a wind (Wind layout, (6,); default calm)."""
    yf = outputs(ac, x, np.zeros(NW) if wind is None else np.asarray(wind, dtype=float)[:NW])
    return np.concatenate([yf[:NX], [yf[16], yf[12], yf[13], yf[15]]])


@dataclass
class Episode:
    """One flown scenario, with the series the metrics read.

    Attributes
    ----------
    index : int
        Scenario index.
    termination : str
        One of :data:`TERMINATIONS`.
    steps : int
        Episode length K [steps]; after a failure it counts the failed step, whose end state is not kept,
        so that the series below then have one row fewer (errors, goals, x, u, targets: K rows).
    errors : ndarray, shape (K + 1, 3)
        E_0 .. E_K (roll, pitch, Va) [rad, rad, m/s].
    goals : ndarray, shape (K + 1, 3)
        G_0 .. G_K (roll, pitch, Va) in-band flags.
    commands : ndarray, shape (K, 3)
        Recorded commands (elevator, aileron [rad], throttle [-]), protocol section 4.1.
    x : ndarray, shape (K + 1, 12)
        Airframe states.
    u : ndarray, shape (K + 1, 4)
        Effective inputs (Ctrl layout) of the actuators.
    targets : ndarray, shape (K + 1, 3)
        Targets T_0 .. T_K.
    reason : str
        Why a failure ended ("" otherwise).
    controller_stats : dict
        Controller counters (e.g. MPC fallbacks).
    """

    index: int
    termination: str
    steps: int
    errors: NDArray[np.float64]
    goals: NDArray[np.bool_]
    commands: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    targets: NDArray[np.float64]
    reason: str = ""
    controller_stats: dict[str, Any] = field(default_factory=dict)


class _Plant:
    """The compiled benchmark step through CasADi's buffer interface (a few microseconds a call)."""

    def __init__(self, model: GustPlant, dt: float) -> None:
        self.x, self.xa = np.zeros(NX), np.zeros(NA)
        self.cmd, self.w, self.dt = np.zeros(4), np.zeros(NG), np.array([dt])
        self.xn, self.xan, self.u, self.y = np.zeros(NX), np.zeros(NA), np.zeros(4), np.zeros(NOBS)
        self.peaks = np.zeros(2)
        self._buf, self._eval = model.step_fn.buffer()
        for i, a in enumerate((self.x, self.xa, self.cmd, self.w, self.dt)):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self.xn, self.xan, self.u, self.y, self.peaks)):
            self._buf.set_res(i, memoryview(a))

    def step(self, cmd: NDArray[np.float64]) -> None:
        self.cmd[:] = cmd
        self._eval()
        self.x[:] = self.xn
        self.xa[:] = self.xan


_MODELS: dict[tuple[Aircraft, int], ActuatedModel] = {}
_PLANTS: dict[tuple[Aircraft, int], GustPlant] = {}


def actuated_model(ac: Aircraft, n_sub: int = 10) -> ActuatedModel:
    """A compiled :class:`ActuatedModel` per aircraft (by value: equal parameter sets share it) and sub-step
    count, reused across episodes and benchmark runs."""
    key = (ac, n_sub)
    if key not in _MODELS:
        _MODELS[key] = ActuatedModel(ac, n_sub=n_sub)
    return _MODELS[key]


def gust_plant(ac: Aircraft, n_sub: int = 10) -> GustPlant:
    """The benchmark's compiled :class:`~fwctl.gym.plant.GustPlant` per aircraft and sub-step count (shared)."""
    key = (ac, n_sub)
    if key not in _PLANTS:
        _PLANTS[key] = GustPlant(ac, n_sub=n_sub)
    return _PLANTS[key]


def run_episode(ac: Aircraft, scenario: AttitudeScenario, controller: AttitudeController,
                protocol: GymProtocol = GymProtocol(), gusts: NDArray[np.float64] | None = None
                ) -> Episode:  # fmt: skip
    """Fly one scenario with the benchmark's timing and termination rules (module docstring).

    Parameters
    ----------
    ac : Aircraft
        The aircraft (the X8).
    scenario : AttitudeScenario
        Initial state, targets and steady wind.
    controller : AttitudeController
        The controller (reset at the start).
    protocol : GymProtocol
        Timing, bands and limits.
    gusts : ndarray, shape (>= max_steps, 6), optional
        Gust sample k held over step k: (u_g, v_g, w_g) [m/s], (p_g, q_g, r_g) [rad/s], body axes
        (:func:`fwctl.gym.turbulence.gust_series`); none if omitted.

    Raises
    ------
    ValueError
        If the controller's sample period is not the protocol's step, it returns a non-finite command, or
        the gust series is too short or not finite.
    """
    if abs(controller.dt - protocol.dt) > 1e-12:
        raise ValueError(f"the protocol steps the controller every {protocol.dt} s, got controller dt {controller.dt}")
    dt, K_max, bounds = protocol.dt, protocol.max_steps, protocol.bounds
    if gusts is not None:
        gusts = np.asarray(gusts, dtype=float)
        if gusts.ndim != 2 or gusts.shape[1] != 6 or gusts.shape[0] < K_max or not np.all(np.isfinite(gusts)):
            raise ValueError(f"gusts must be a finite array of shape (>= {K_max}, 6), got {gusts.shape}")
    plant = _Plant(gust_plant(ac, protocol.n_sub), dt)
    plant.x[:] = scenario.x0
    plant.dt[0] = dt
    plant.w[:3] = scenario.wind
    T = np.array(scenario.target, dtype=float)
    theta_r = float(T[1])
    y = observe(ac, plant.x, plant.w)  # gust sample 0 is 0 in the benchmark: the steady wind alone
    E, G, C = [tracking_errors(y, T)], [goal_status(y, T, bounds)], []
    Xs, Us, Ts = [plant.x.copy()], [plant.u.copy()], [T.copy()]
    controller.reset(0.0)
    streak = int(bool(G[0].all()))
    termination, reason, k = "timeout", "", 0
    while True:
        u = np.asarray(controller.step(k * dt, y, T.copy()), dtype=float)
        if u.shape != (4,) or not np.all(np.isfinite(u)):
            raise ValueError(f"controller {controller.name!r} returned {u!r} at step {k}: need 4 finite inputs")
        rec = commanded_inputs(ac, u)
        if gusts is not None:
            plant.w[3:6], plant.w[NW:] = gusts[k, :3], gusts[k, 3:]
        plant.step(u)
        y = plant.y.copy()
        rate, va = float(plant.peaks[0]), float(plant.peaks[1])  # largest within the step (sub-step ends)
        C.append(rec[[Ctrl.ELEVATOR, Ctrl.AILERON, Ctrl.THROTTLE]])
        k += 1
        if not np.all(np.isfinite(y)) or not rate <= protocol.rate_limit or not va <= protocol.va_limit:
            termination = "failure"  # the failed step counts (PyFly's steps_count); its state is not kept
            reason = "non-finite state" if not np.all(np.isfinite(y)) else (
                f"constraint: body rate {math.degrees(rate):.0f} deg/s" if not rate <= protocol.rate_limit
                else f"constraint: airspeed {va:.1f} m/s")  # fmt: skip
            break
        g = goal_status(y, T, bounds)  # against the old target T_k
        streak = streak + 1 if g.all() else 0
        G.append(g)
        done = k >= protocol.streak and streak >= protocol.streak
        T[2] = airspeed_target_update(float(T[2]), theta_r, k, dt)
        E.append(tracking_errors(y, T))  # against the new target T_{k+1}
        Xs.append(plant.x.copy())
        Us.append(plant.u.copy())
        Ts.append(T.copy())
        if done:
            termination = "success"
            break
        if k >= K_max:
            break
    stats = dict(controller.stats()) if hasattr(controller, "stats") else {}
    return Episode(index=scenario.index, termination=termination, steps=k, errors=np.array(E),
                   goals=np.array(G, dtype=bool), commands=np.array(C).reshape(-1, 3), x=np.array(Xs),
                   u=np.array(Us), targets=np.array(Ts), reason=reason, controller_stats=stats)  # fmt: skip
