"""fwctl's own controllers at attitude level, for the fixed-wing-gym protocol, and a registry by name.

All are designed on the aircraft linearized at one trim inside the scenario range (default: the X8 at
22 m/s, the middle of the benchmark's 14-31 m/s airspeed targets) and track roll, pitch and airspeed:

``pid``
    The inner loops of fwctl's successive loop closure (:func:`fwctl.design.pid_design.design_pid`: roll
    and pitch attitude hold from docs/seed-notes.md section 4, airspeed with throttle), with the trim
    inputs fed forward, the pitch command scaled by 1 / K_DC (the pitch loop's DC gain), and integrators
    with conditional integration (anti-windup) on roll, pitch and airspeed.
``lqr``, ``mpc``
    Discrete LQR and OSQP MPC with integral action on the full linear model, see :mod:`fwctl.gym.linear`.
``gym-pid``
    The benchmark's own PID (:mod:`fwctl.gym.pid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.pid_design import PIDDesign, PIDGains, design_pid
from fwctl.gym.pid import GymPID
from fwctl.model.params import Aircraft
from fwctl.model.state import Ctrl, Obs
from fwctl.model.trim import TrimPoint, trim

__all__ = ["GYM_CONTROLLERS", "AttitudePID", "AttitudePIDSettings", "DESIGN_VA", "design_trim", "make_gym_controller"]

#: Controller names of ``fwctl gym --controller``.
GYM_CONTROLLERS = ("gym-pid", "pid", "lqr", "mpc")
#: Design airspeed [m/s]: the middle of the test set's airspeed targets (14.0-30.8 m/s).
DESIGN_VA = 22.0


def design_trim(ac: Aircraft, Va: float = DESIGN_VA) -> TrimPoint:
    """Wings-level trim the attitude controllers are designed at (altitude irrelevant: constant density)."""
    return trim(ac, Va, altitude=100.0)


@dataclass(frozen=True, slots=True)
class AttitudePIDSettings:
    """Settings of the attitude-level PID.

    Attributes
    ----------
    design : PIDDesign
        Successive-loop-closure choices (roll, pitch, airspeed-with-throttle loops are used). Default:
        fwctl's defaults with the roll and pitch damping ratios raised to 2.0 and 1.5, which gives the
        X8 loops a rate feedback (kd_phi = 0.17 s, kd_theta = -0.33 s at 22 m/s). With the defaults
        (0.8, 0.707) the X8's strong natural roll and pitch damping (a_phi1 = 37 1/s,
        a_theta1 = 29 1/s) sets both derivative gains to 0, and on 20 scenarios (every 5th) two end
        in a sustained roll-pitch oscillation through the rate-limited elevons (time-out).
    W_i_theta : float
        Pitch integrator: ki_theta = kp_theta wn_theta / W_i_theta [-] (> 1).
    dc_compensation : bool
        Scale the pitch command's deviation from trim by 1 / K_DC so that the proportional pitch loop
        reaches the command (the integrator removes what the linear model misses).
    """

    design: PIDDesign = field(default_factory=lambda: PIDDesign(zeta_phi=2.0, zeta_theta=1.5, method="textbook"))
    W_i_theta: float = 10.0
    dc_compensation: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.W_i_theta, int | float) and 1 < self.W_i_theta < math.inf):
            raise ValueError(f"AttitudePIDSettings.W_i_theta must be a finite number > 1, got {self.W_i_theta!r}")


@dataclass(slots=True)
class _PIDState:
    I_phi: float = 0.0
    I_theta: float = 0.0
    I_V: float = 0.0


def _pi_out(ff: float, p: float, ki: float, integ: float, e: float, dt: float, lo: float, hi: float
            ) -> tuple[float, float]:  # fmt: skip
    """Output clipped to [lo, hi] and the integrator, integrated only if that does not deepen a saturation."""
    cand = integ + e * dt
    v = ff + p + ki * cand
    if v > hi:
        return hi, (integ if ki * e > 0 else cand)
    if v < lo:
        return lo, (integ if ki * e < 0 else cand)
    return v, cand


class AttitudePID:
    """Roll, pitch and airspeed hold from fwctl's successive loop closure (module docstring).

    Parameters
    ----------
    ac : Aircraft
        Aircraft (limits).
    tp : TrimPoint
        Design trim (its inputs are fed forward).
    settings : AttitudePIDSettings
        Design settings.
    dt : float
        Sample period [s].

    Notes
    -----
    Laws (angles in rad, ``*`` trim values, Euler rates from the body rates)::

        delta_a = delta_a* + kp_phi (phi_c - phi) - kd_phi phi_dot + ki_phi int(phi_c - phi)
        delta_e = delta_e* + kp_theta (theta* + (theta_c - theta*) / K_DC - theta) - kd_theta theta_dot
                  + ki_theta int(theta_c - theta)
        delta_t = delta_t* + kp_V (Va_c - Va) + ki_V int(Va_c - Va)

    The rudder stays at its trim value (0 for the X8, which has none).
    """

    kind = "attitude"  #: follows roll / pitch / airspeed targets (fwctl gym), not altitude / course

    def __init__(self, ac: Aircraft, tp: TrimPoint, settings: AttitudePIDSettings = AttitudePIDSettings(),
                 dt: float = 0.01) -> None:  # fmt: skip
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.dt, self.name = float(dt), "pid"
        self.settings = settings
        self.gains: PIDGains = design_pid(ac, tp, settings.design)
        g = self.gains
        self.ki_theta = g.kp_theta * g.wn_theta / settings.W_i_theta
        self._kdc = g.K_theta_DC if settings.dc_compensation else 1.0
        self._u0 = tp.u.copy()
        self._theta0 = tp.theta
        self._lo, self._hi = ac.limits.u_min, ac.limits.u_max
        self._s = _PIDState()

    def reset(self, t0: float = 0.0) -> None:
        """Zero the integrators."""
        self._s = _PIDState()

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Command (Ctrl layout) for observation y (Obs layout) and target ref = (roll, pitch, Va)."""
        g, s, dt, u0 = self.gains, self._s, self.dt, self._u0
        phi, theta, p, q, r = (float(y[i]) for i in (Obs.PHI, Obs.THETA, Obs.P, Obs.Q, Obs.R))
        sf, cf = math.sin(phi), math.cos(phi)
        phi_dot = p + (q * sf + r * cf) * math.tan(theta)
        theta_dot = q * cf - r * sf
        e_phi = float(ref[0]) - phi
        e_theta = float(ref[1]) - theta
        e_V = float(ref[2]) - float(y[Obs.VA])
        lo, hi = self._lo, self._hi
        i = Ctrl.AILERON
        da, s.I_phi = _pi_out(u0[i], g.kp_phi * e_phi - g.kd_phi * phi_dot, g.ki_phi, s.I_phi, e_phi, dt, lo[i], hi[i])
        theta_c = self._theta0 + (float(ref[1]) - self._theta0) / self._kdc
        i = Ctrl.ELEVATOR
        pe = g.kp_theta * (theta_c - theta) - g.kd_theta * theta_dot
        de, s.I_theta = _pi_out(u0[i], pe, self.ki_theta, s.I_theta, e_theta, dt, lo[i], hi[i])
        i = Ctrl.THROTTLE
        dthr, s.I_V = _pi_out(u0[i], g.kp_V * e_V, g.ki_V, s.I_V, e_V, dt, lo[i], hi[i])
        return np.array([de, da, u0[Ctrl.RUDDER], dthr])

    def stats(self) -> dict[str, Any]:
        """No counters."""
        return {}


def make_gym_controller(name: str, ac: Aircraft, tp: TrimPoint | None = None, dt: float = 0.01) -> Any:
    """A controller for the benchmark, designed at ``tp`` (default :func:`design_trim`).

    Parameters
    ----------
    name : str
        One of :data:`GYM_CONTROLLERS`, or a user's ``module:Factory`` / ``path/to/file.py:Factory``:
        ``factory(aircraft, trim, lin)`` (the design trim and its linearization) returning an
        :class:`~fwctl.gym.protocol.AttitudeController` (``dt``, ``name``, ``reset``, ``step``; ``stats``
        optional).
    ac : Aircraft
        The aircraft flown (the X8).
    tp : TrimPoint, optional
        Design trim.
    dt : float
        Control step [s] of the built-in designs.

    Raises
    ------
    ValueError
        Unknown controller name (the message lists the valid names).
    ControllerSpecError
        A user's factory that cannot be imported, raises, or returns no attitude controller.
    """
    from fwctl.design.plugin import is_factory_spec, make_user_controller

    if is_factory_spec(name):
        from fwctl.model.linearize import linearize

        tp = design_trim(ac) if tp is None else tp
        return make_user_controller(
            name,
            ac,
            tp,
            linearize(ac, tp),
            methods=("reset", "step"),
            protocol="attitude-controller protocol (fwctl.gym.protocol.AttitudeController)",
            kind="attitude",
        )
    if name not in GYM_CONTROLLERS:
        raise ValueError(f"unknown gym controller {name!r}; valid: {', '.join(GYM_CONTROLLERS)} or module:Factory")
    if name == "gym-pid":
        return GymPID()
    tp = design_trim(ac) if tp is None else tp
    if name == "pid":
        return AttitudePID(ac, tp, dt=dt)
    from fwctl.gym.linear import AttitudeLQR, AttitudeMPC, design_attitude

    if name == "lqr":
        return AttitudeLQR(design_attitude(ac, tp, dt=dt), dt=dt)
    return AttitudeMPC(design_attitude(ac, tp, dt=2 * dt), dt=dt)
