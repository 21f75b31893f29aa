"""The plant of the closed loop: the nonlinear 6-DOF model plus actuators, in one compiled step.

Actuators apply, in this order each plant step: an optional first-order lag on the command, the rate
limits, then the deflection and throttle limits of the aircraft file. One compiled CasADi function built
from the one model does a whole plant step: it moves the actuators toward the command, integrates the RK4
step with the new positions, and returns the next observation (states, airspeed, alpha, beta, course), the
state derivative (for the accelerometers) and an envelope flag (non-finite state, ground, low airspeed,
alpha, bank, pitch beyond the thresholds given as parameters). It is evaluated through CasADi's buffer
interface on two alternating record vectors (:data:`REC`), so a step costs one call and no allocation.
An aircraft whose actuators have states of their own (``[actuators] surface_model = "second_order"``, the
X8: elevons, second-order servos) carries them in the record (``REC.XA``) and is stepped by
:meth:`fwctl.model.actuators.ActuatedModel.step_expr` (mixing, 10 RK4 sub-steps of airframe and actuators).
Both steps are JIT-compiled once per model and process (not cached on disk, unlike the EKF: a Monte-Carlo
campaign flies a new perturbed model every run); without a C compiler CasADi's interpreter evaluates the same
functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.model.actuators import NA, ActuatedModel, effective_inputs, has_actuator_states
from fwctl.model.dynamics import Model, jit_available, jit_options, outputs, rk4_expr
from fwctl.model.frames import CASADI
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, NW, NX, Obs, X

__all__ = ["Actuators", "Envelope", "Plant", "observation", "REC", "NREC"]


class REC:
    """Slices of the plant's record vector: one row of a run, the plant's state between two steps.

    Row k holds ``x_k``, ``y_k`` (Obs layout), ``xdot_k = f(x_k, u_{k-1}, w_k)``, the envelope flag of
    ``y_k``, the actuator positions ``u_{k-1}`` held over the step that ended at k, and the command
    ``u_cmd_{k-1}`` that moved them, and the actuator states (:class:`~fwctl.model.actuators.Act` layout) of
    an aircraft that has them (zero otherwise).
    """

    X = slice(0, NX)
    Y = slice(NX, NX + NOBS)
    XDOT = slice(NX + NOBS, 2 * NX + NOBS)
    FLAG = 2 * NX + NOBS
    U = slice(2 * NX + NOBS + 1, 2 * NX + NOBS + 1 + NU)
    U_CMD = slice(2 * NX + NOBS + 1 + NU, 2 * NX + NOBS + 1 + 2 * NU)
    XA = slice(2 * NX + NOBS + 1 + 2 * NU, 2 * NX + NOBS + 1 + 2 * NU + NA)


_NREC_BASE = 2 * NX + NOBS + 1 + 2 * NU  #: the part of a record the plant without actuator states reads
NREC = _NREC_BASE + NA  #: length of a record vector
_NP = 3 * NU + 2 + 1 + 5  #: parameters: dt, lag factor, rate steps, limits, NaN probe, envelope


@dataclass(frozen=True)
class Actuators:
    """Actuator limits and dynamics, in the Ctrl layout.

    Attributes
    ----------
    u_min, u_max : tuple of 4 float
        Position limits [rad, -].
    rate_max : tuple of 4 float
        Rate limits [rad/s, 1/s].
    lag : float
        First-order lag time constant [s]; 0 for none.
    """

    u_min: tuple[float, ...]
    u_max: tuple[float, ...]
    rate_max: tuple[float, ...]
    lag: float = 0.0

    def __post_init__(self) -> None:
        if self.lag < 0:
            raise ValueError(f"actuator lag must be >= 0 s, got {self.lag}")
        if any(lo >= hi for lo, hi in zip(self.u_min, self.u_max, strict=True)):
            raise ValueError("actuator limits inverted")

    @classmethod
    def from_aircraft(cls, ac: Aircraft, lag: float = 0.0) -> Actuators:
        """Limits of an aircraft file, with an optional lag [s].

        Raises
        ------
        ValueError
            A lag for an aircraft whose actuators have states of their own (their dynamics are the file's).
        """
        if has_actuator_states(ac) and lag > 0:
            raise ValueError(f"{ac.name}: its actuator dynamics come from its [actuators] section; "
                             f"a first-order lag ({lag} s) cannot be added")  # fmt: skip
        lim = ac.limits
        return cls(tuple(lim.u_min.tolist()), tuple(lim.u_max.tolist()), tuple(lim.rate_max.tolist()), lag)


@dataclass(frozen=True)
class Envelope:
    """Thresholds of the plant's envelope flag (a state outside them ends a closed-loop run).

    Attributes
    ----------
    min_altitude : float
        Ground [m].
    min_airspeed : float
        Stall airspeed [m/s].
    max_alpha : float
        Stall angle of attack [rad].
    max_bank, max_pitch : float
        Attitude limits (absolute values) [rad].

    Notes
    -----
    The default flags only a non-finite state.
    """

    min_altitude: float = -math.inf
    min_airspeed: float = -math.inf
    max_alpha: float = math.inf
    max_bank: float = math.inf
    max_pitch: float = math.inf

    def violation(self, y: list[float]) -> str:
        """Why the observation ``y`` (Obs layout, list of floats) is outside the envelope ("" if inside)."""
        if not math.isfinite(math.fsum(y)):
            return "non-finite state"
        if -y[X.PD] < self.min_altitude:
            return "ground contact"
        if y[Obs.VA] < self.min_airspeed:
            return f"stall: airspeed {y[Obs.VA]:.1f} m/s"
        if y[Obs.ALPHA] > self.max_alpha:
            return f"stall: alpha {math.degrees(y[Obs.ALPHA]):.1f} deg"
        if abs(y[X.PHI]) > self.max_bank:
            return f"attitude: bank {math.degrees(y[X.PHI]):.0f} deg"
        if abs(y[X.THETA]) > self.max_pitch:
            return f"attitude: pitch {math.degrees(y[X.THETA]):.0f} deg"
        return ""


def _actuator_expr(u: Any, cmd: Any, lag: Any, dmax: Any, lo: Any, hi: Any) -> Any:
    """New actuator positions (CasADi): lag toward the command, rate limit, position limit (NaN propagates)."""
    out = []
    for i in range(NU):
        d = (cmd[i] - u[i]) * lag
        d = ca.if_else(d > dmax[i], dmax[i], ca.if_else(d < -dmax[i], -dmax[i], d))
        v = u[i] + d
        out.append(ca.if_else(v < lo[i], lo[i], ca.if_else(v > hi[i], hi[i], v)))
    return ca.vertcat(*out)


def _envelope_expr(y: Any, p: Any) -> Any:
    """Envelope flag (CasADi): 0 inside; 1-5 for the first violated threshold; NaN if y is not finite."""
    probe = ca.sum1(y) * p[0]  # p[0] = 0: NaN for a NaN or infinite entry, 0 otherwise
    tests = (-y[X.PD] < p[1], y[Obs.VA] < p[2], y[Obs.ALPHA] > p[3], ca.fabs(y[X.PHI]) > p[4],
             ca.fabs(y[X.THETA]) > p[5])  # fmt: skip
    flag = ca.SX(0.0)
    for code in range(len(tests), 0, -1):
        flag = ca.if_else(tests[code - 1], float(code), flag)
    return probe + flag


def _obs_expr(model: Model, x: Any, w: Any) -> Any:
    yfull = outputs(model.aircraft, x, w, CASADI)
    return ca.vertcat(yfull[:NX], yfull[16], yfull[12], yfull[13], yfull[15])  # Obs layout


def _split_params(p: Any) -> tuple[Any, Any, Any, Any, Any, Any]:
    return p[0], p[1], p[2 : 2 + NU], p[2 + NU : 2 + 2 * NU], p[2 + 2 * NU : 2 + 3 * NU], p[2 + 3 * NU :]


def _plant_function(model: Model) -> ca.Function:
    """``(rec_k, u_cmd, [w_k, w_k+1], params) -> rec_k+1``, compiled once per model (see :class:`REC`)."""
    cache = model._fn_cache
    key = ("plant_record", 0)
    if key not in cache:
        rec, cmd = ca.SX.sym("rec", _NREC_BASE), ca.SX.sym("u_cmd", NU)
        ww, p = ca.SX.sym("ww", 2 * NW), ca.SX.sym("p", _NP)
        dt, lag, dmax, lo, hi, env = _split_params(p)
        x, w, w1 = rec[REC.X], ww[:NW], ww[NW:]
        u = _actuator_expr(rec[REC.U], cmd, lag, dmax, lo, hi)
        xn = rk4_expr(model.f, x, u, w, dt)
        y = _obs_expr(model, xn, w1)
        out = ca.vertcat(xn, y, model.f(xn, u, w1), _envelope_expr(y, env), u, cmd)
        # JIT-compiled in memory (~0.5 s once per model and process), not cached on disk like the EKF: a
        # Monte-Carlo campaign flies a new perturbed model every run, and would leave one library per run.
        opts = jit_options() if jit_available() else {}
        cache[key] = ca.Function("plant_step", [rec, cmd, ww, p], [out], opts)
    return cache[key]


def _actuated_plant_function(model: Model) -> ca.Function:
    """The record step of an aircraft with actuator states (JIT-compiled once per model and process)."""
    cache = model._fn_cache
    key = ("plant_record_actuated", 0)
    if key not in cache:
        am = ActuatedModel(model.aircraft, opts=model.opts)
        rec, cmd = ca.MX.sym("rec", NREC), ca.MX.sym("u_cmd", NU)
        ww, p = ca.MX.sym("ww", 2 * NW), ca.MX.sym("p", _NP)
        xn, xan, u = am.step_expr(rec[REC.X], rec[REC.XA], cmd, ww[:NW], p[0])
        # the mixing's clips (fmin / fmax) would turn a NaN command into a limit: the NaN probe (0) carries a
        # non-finite command into the state, which ends the run as "non-finite state", as the default actuators do
        probe = ca.sum1(cmd) * p[2 + 3 * NU]
        xn, xan = xn + probe, xan + probe
        xs, us, ws, ps = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("w", NW), ca.SX.sym("p", _NP)
        y = _obs_expr(model, xs, ws)
        post = ca.Function("plant_post", [xs, us, ws, ps],
                           [ca.vertcat(y, model.f(xs, us, ws), _envelope_expr(y, _split_params(ps)[5]))])  # fmt: skip
        out = ca.vertcat(xn, post(xn, u, ww[NW:], p), u, cmd, xan)
        cache[key] = ca.Function("plant_step_actuated", [rec, cmd, ww, p], [out],
                                 jit_options() if jit_available() else {})  # fmt: skip
    return cache[key]


def _actuator_function(model: Model) -> ca.Function:
    """``(u, u_cmd, params) -> u_new``: the actuator law alone (interpreted; for :meth:`Plant.actuate`)."""
    cache = model._fn_cache
    key = ("actuators", 0)
    if key not in cache:
        u, cmd, p = ca.SX.sym("u", NU), ca.SX.sym("u_cmd", NU), ca.SX.sym("p", _NP)
        _, lag, dmax, lo, hi, _ = _split_params(p)
        cache[key] = ca.Function("actuators", [u, cmd, p], [_actuator_expr(u, cmd, lag, dmax, lo, hi)])
    return cache[key]


def observation(model: Model, x: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Exact observation vector (Obs layout, (16,)) of a state and wind."""
    y = np.asarray(model.h(x, w)).ravel()
    return np.concatenate([y[:NX], [y[16], y[12], y[13], y[15]]])


class Plant:
    """Nonlinear model + actuators, stepped with fixed-step RK4.

    Parameters
    ----------
    model : Model
        The aircraft model.
    actuators : Actuators
        Limits and lag.
    dt : float
        Plant step [s].
    envelope : Envelope, optional
        Thresholds of :attr:`flag`; default: flag only a non-finite state.

    Notes
    -----
    The state lives in two alternating record vectors (:data:`REC` layout): :meth:`advance` evaluates the
    compiled step from the current one into the other and swaps them. :attr:`x`, :attr:`y`, :attr:`xdot`
    and :attr:`u` are views of the current record (valid until the next step writes into it).
    The closed-loop harness drives the same buffers through :meth:`kernel` without the method calls.
    """

    def __init__(self, model: Model, actuators: Actuators, dt: float, envelope: Envelope | None = None) -> None:
        self.model = model
        self.act = actuators
        self.dt = float(dt)
        env = envelope or Envelope()
        lag = 1.0 - math.exp(-self.dt / actuators.lag) if actuators.lag > 0 else 1.0
        self._p = np.array([self.dt, lag, *(r * self.dt for r in actuators.rate_max), *actuators.u_min,
                            *actuators.u_max, 0.0, env.min_altitude, env.min_airspeed, env.max_alpha,
                            env.max_bank, env.max_pitch])  # fmt: skip
        self.envelope = env
        self._actuated = has_actuator_states(model.aircraft)
        self._fn = _actuated_plant_function(model) if self._actuated else _plant_function(model)
        self._am = ActuatedModel(model.aircraft, opts=model.opts) if self._actuated else None
        n = NREC if self._actuated else _NREC_BASE
        self._recs = (np.zeros(NREC), np.zeros(NREC))
        self.u_cmd = np.zeros(NU)  #: command buffer read by the next step
        self.ww = np.zeros(2 * NW)  #: wind over the next step and at its end
        self._evals = []
        for src, dst in ((0, 1), (1, 0)):
            buf, ev = self._fn.buffer()
            buf.set_arg(0, memoryview(self._recs[src][:n]))
            buf.set_arg(1, memoryview(self.u_cmd))
            buf.set_arg(2, memoryview(self.ww))
            buf.set_arg(3, memoryview(self._p))
            buf.set_res(0, memoryview(self._recs[dst][:n]))
            self._evals.append((buf, ev))
        self._views = tuple({name: r[getattr(REC, name)] for name in ("X", "Y", "XDOT", "U", "U_CMD")} | {"rec": r}
                            for r in self._recs)  # fmt: skip
        self._cur = 0

    # -- state views ---------------------------------------------------------------------------------
    @property
    def record(self) -> NDArray[np.float64]:
        """The current record vector (NREC,), :data:`REC` layout."""
        return self._recs[self._cur]

    @property
    def x(self) -> NDArray[np.float64]:
        """State (12,)."""
        return self._views[self._cur]["X"]

    @property
    def y(self) -> NDArray[np.float64]:
        """Observation (16,), Obs layout."""
        return self._views[self._cur]["Y"]

    @property
    def xdot(self) -> NDArray[np.float64]:
        """State derivative (12,) at the current state with the inputs of the step that ended here."""
        return self._views[self._cur]["XDOT"]

    @property
    def u(self) -> NDArray[np.float64]:
        """Actuator positions (4,)."""
        return self._views[self._cur]["U"]

    @property
    def flag(self) -> float:
        """Envelope flag of the current observation: 0 inside, 1-5 outside, NaN if not finite."""
        return float(self._recs[self._cur][REC.FLAG])

    # -- stepping ------------------------------------------------------------------------------------
    def reset(self, x0: NDArray[np.float64], u0: NDArray[np.float64], w0: NDArray[np.float64]) -> None:
        """Start at state x0 with actuators at rest at u0 (clipped to the limits) in wind w0."""
        self._cur = 0
        r = self._recs[0]
        r[REC.X] = x0
        if self._am is not None:  # the physical actuators (e.g. elevons) at rest at u0
            r[REC.XA] = self._am.initial_state(u0)
            r[REC.U] = np.array(effective_inputs(self.model.aircraft, r[REC.XA][:4]), dtype=float)
        else:
            r[REC.XA] = 0.0
            r[REC.U] = np.clip(u0, self.act.u_min, self.act.u_max)
        r[REC.U_CMD] = r[REC.U]
        r[REC.Y] = observation(self.model, r[REC.X], w0)
        r[REC.XDOT] = self.model.xdot(r[REC.X], r[REC.U], w0)
        r[REC.FLAG] = 0.0 if not self.envelope.violation(r[REC.Y].tolist()) else 1.0
        self.u_cmd[:] = r[REC.U]

    def advance(self, u_cmd: NDArray[np.float64], w: NDArray[np.float64], w_next: NDArray[np.float64]) -> None:
        """One plant step: move the actuators toward ``u_cmd``, then integrate in wind ``w`` -> ``w_next``."""
        self.u_cmd[:] = u_cmd
        self.ww[:NW] = w
        self.ww[NW:] = w_next
        self._evals[self._cur][1]()
        self._cur ^= 1

    def actuate(self, u_cmd: NDArray[np.float64]) -> None:
        """Move the actuators one step toward a command (lag, rate limit, position limit) without integrating.

        Raises
        ------
        ValueError
            For an aircraft with actuator states (they move with the airframe, in :meth:`advance` only).
        """
        if self._actuated:
            raise ValueError(f"{self.model.aircraft.name}: its actuator states move with the airframe; use advance()")
        u = self.u
        u[:] = np.asarray(_actuator_function(self.model)(u, np.asarray(u_cmd, dtype=float), self._p)).ravel()

    def step(self, w: NDArray[np.float64], w_next: NDArray[np.float64]) -> None:
        """Integrate one RK4 step with the current actuator positions; updates x, y (observation), xdot."""
        self.advance(self.u, w, w_next)

    def kernel(self) -> tuple[tuple[Any, Any], tuple[NDArray[np.float64], NDArray[np.float64]], int]:
        """``((eval_from_0, eval_from_1), (record_0, record_1), current)`` for a loop that swaps them itself."""
        return (self._evals[0][1], self._evals[1][1]), self._recs, self._cur
