"""The plant of the closed loop: the nonlinear 6-DOF model plus actuators.

Actuators apply, in this order each plant step: an optional first-order lag on the command, the rate
limits, then the deflection and throttle limits of the aircraft file. The RK4 step, the observation
vector (states, airspeed, alpha, beta, course) and the state derivative (for the accelerometers) come out
of one compiled CasADi function built from the one model, evaluated through CasADi's buffer interface
(about 2-3 microseconds a call).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.model.dynamics import Model, jit_available, jit_options, outputs, rk4_expr
from fwctl.model.frames import CASADI
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, NW, NX

__all__ = ["Actuators", "Plant", "observation"]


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
        """Limits of an aircraft file, with an optional lag [s]."""
        lim = ac.limits
        return cls(tuple(lim.u_min.tolist()), tuple(lim.u_max.tolist()), tuple(lim.rate_max.tolist()), lag)


def _plant_function(model: Model) -> ca.Function:
    """``(x, u, w, w_next, dt) -> (x_next, y_next, xdot_next)`` compiled once per model."""
    cache = model._fn_cache
    key = ("plant", 0)
    if key not in cache:
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        w, w1 = ca.SX.sym("w", NW), ca.SX.sym("w1", NW)
        dt = ca.SX.sym("dt")
        xn = rk4_expr(model.f, x, u, w, dt)
        yfull = outputs(model.aircraft, xn, w1, CASADI)
        y = ca.vertcat(yfull[:NX], yfull[16], yfull[12], yfull[13], yfull[15])  # Obs layout
        xd = model.f(xn, u, w1)
        opts = jit_options() if jit_available() else {}
        cache[key] = ca.Function("plant_step", [x, u, w, w1, dt], [xn, y, xd], opts)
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
    """

    def __init__(self, model: Model, actuators: Actuators, dt: float) -> None:
        self.model = model
        self.act = actuators
        self.dt = float(dt)
        self._fn = _plant_function(model)
        self._buf, self._eval = self._fn.buffer()
        self.x = np.zeros(NX)
        self.u = np.zeros(NU)
        self.w = np.zeros(NW)
        self.w_next = np.zeros(NW)
        self.y = np.zeros(NOBS)
        self.xdot = np.zeros(NX)
        self._dt_arr = np.array([self.dt])
        self._x_next = np.zeros(NX)
        b = self._buf
        b.set_arg(0, memoryview(self.x))
        b.set_arg(1, memoryview(self.u))
        b.set_arg(2, memoryview(self.w))
        b.set_arg(3, memoryview(self.w_next))
        b.set_arg(4, memoryview(self._dt_arr))
        b.set_res(0, memoryview(self._x_next))
        b.set_res(1, memoryview(self.y))
        b.set_res(2, memoryview(self.xdot))
        self._lag = 1.0 - math.exp(-self.dt / actuators.lag) if actuators.lag > 0 else 1.0
        self._lo = list(actuators.u_min)
        self._hi = list(actuators.u_max)
        self._dmax = [r * self.dt for r in actuators.rate_max]
        self._ul = [0.0] * NU

    def reset(self, x0: NDArray[np.float64], u0: NDArray[np.float64], w0: NDArray[np.float64]) -> None:
        """Start at state x0 with actuators at u0 (clipped to the limits) in wind w0."""
        self.x[:] = x0
        self.u[:] = np.clip(u0, self._lo, self._hi)
        self._ul = self.u.tolist()
        self.w[:] = w0
        self.y[:] = observation(self.model, self.x, self.w)
        self.xdot[:] = self.model.xdot(self.x, self.u, self.w)

    def actuate(self, u_cmd: NDArray[np.float64]) -> None:
        """Move the actuators one step toward a command: lag, rate limit, position limit."""
        cmd = u_cmd.tolist() if isinstance(u_cmd, np.ndarray) else list(u_cmd)
        out = self._ul
        lag, dmax, lo, hi = self._lag, self._dmax, self._lo, self._hi
        for i in range(NU):
            cur = out[i]
            d = (cmd[i] - cur) * lag
            dm = dmax[i]
            d = dm if d > dm else (-dm if d < -dm else d)
            v = cur + d
            out[i] = lo[i] if v < lo[i] else (hi[i] if v > hi[i] else v)
        self.u[:] = out

    def step(self, w: NDArray[np.float64], w_next: NDArray[np.float64]) -> None:
        """Integrate one RK4 step with the current actuator positions; updates x, y (observation), xdot."""
        self.w[:] = w
        self.w_next[:] = w_next
        self._eval()
        self.x[:] = self._x_next
