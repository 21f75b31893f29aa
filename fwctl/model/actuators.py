"""Actuator dynamics with states of their own: elevon mixing and second-order surfaces.

The airframe keeps its 12-state layout (:mod:`fwctl.model.state`); an aircraft whose ``[actuators]``
section asks for ``surface_model = "second_order"`` (the Skywalker X8 of the fixed-wing-gym benchmark) adds
seven actuator states in the :class:`Act` layout, integrated together with the airframe by
:func:`actuated_derivatives`, the one augmented right-hand side: it feeds the effective surfaces of
:func:`effective_inputs` to the one airframe model :func:`fwctl.model.dynamics.derivatives`.

Commands arrive in the :class:`~fwctl.model.state.Ctrl` layout (elevator, aileron, rudder, throttle).
:func:`mix_commands` turns them into the commands of the physical surfaces (with elevons: right
``delta_e - delta_a``, left ``delta_e + delta_a``, each clipped to the surface limits); the surfaces follow

    d(delta)/dt = clip(delta_dot, +-rate_max),
    d(delta_dot)/dt = omega0^2 (delta_c - clip(delta)) - 2 zeta omega0 clip(delta_dot),

the throttle ``d(delta_t)/dt = (delta_t,c - delta_t) / tau``; the stored states are clipped to their limits
at the end of every step (PyFly's actuator, docs/x8.md section 4). With
omega0 = 100 rad/s and zeta = 1.71 the surface poles are -32.3 and -309.7 rad/s: explicit RK4 over a 10 ms
plant step would be unstable (h lambda = -3.1 < -2.785), so :class:`ActuatedModel` integrates each plant
step with ``n_sub`` RK4 sub-steps (default 10, h lambda = -0.31, where RK4's amplification matches
exp(h lambda) to 2e-5).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.model.actuator_spec import ActuatorSpec
from fwctl.model.dynamics import Model, Options, air_data, derivatives, jit_available, jit_options, outputs
from fwctl.model.frames import CASADI, NUMPY
from fwctl.model.params import Aircraft
from fwctl.model.state import NU, NW, NX, X

__all__ = [
    "Act",
    "NA",
    "ActuatedModel",
    "actuated_derivatives",
    "actuator_spec",
    "commanded_inputs",
    "effective_inputs",
    "has_actuator_states",
    "mix_commands",
]


class Act(IntEnum):
    """Index of each actuator state (surfaces are elevons right/left for ``mixing = "elevon"``)."""

    S0 = 0  #: elevator, or right elevon [rad]
    S1 = 1  #: aileron, or left elevon [rad]
    S2 = 2  #: rudder [rad] (held at 0 without a rudder)
    THROTTLE = 3  #: throttle [-]
    S0_RATE = 4  #: rate of S0 [rad/s]
    S1_RATE = 5  #: rate of S1 [rad/s]
    S2_RATE = 6  #: rate of S2 [rad/s]


NA = len(Act)
_DEFAULT_OPTIONS = Options()


def actuator_spec(ac: Aircraft) -> ActuatorSpec:
    """The aircraft's ``[actuators]`` section, or the defaults (direct surfaces, rate-limited)."""
    return ac.actuators if ac.actuators is not None else ActuatorSpec()


def has_actuator_states(ac: Aircraft) -> bool:
    """Whether the aircraft's actuators have states of their own (second-order surfaces)."""
    return actuator_spec(ac).surface_model == "second_order"


def _clip(v: Any, lo: float, hi: float, ops: SimpleNamespace) -> Any:
    return ops.fmin(ops.fmax(v, lo), hi)


def surface_limits(ac: Aircraft) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Position limits (lower, upper) of the three physical surfaces S0, S1, S2 [rad]."""
    spec, lim = actuator_spec(ac), ac.limits
    r_lo, r_hi = (lim.delta_r_min, lim.delta_r_max) if spec.rudder else (0.0, 0.0)
    if spec.mixing == "elevon":
        return (spec.surface_min, spec.surface_min, r_lo), (spec.surface_max, spec.surface_max, r_hi)
    return (lim.delta_e_min, lim.delta_a_min, r_lo), (lim.delta_e_max, lim.delta_a_max, r_hi)


def mix_commands(ac: Aircraft, cmd: Any, ops: SimpleNamespace = NUMPY) -> list[Any]:
    """Commands of the physical actuators (S0, S1, S2, throttle), clipped to their limits.

    Parameters
    ----------
    ac : Aircraft
        Aircraft (its ``[actuators]`` mixing and limits).
    cmd : sequence of 4
        Commanded elevator, aileron, rudder [rad] and throttle [-] (Ctrl layout).
    ops : SimpleNamespace
        NUMPY or CASADI.
    """
    spec, lim = actuator_spec(ac), ac.limits
    lo, hi = surface_limits(ac)
    if spec.mixing == "elevon":
        s = [cmd[0] - cmd[1], cmd[0] + cmd[1]]
    else:
        s = [cmd[0], cmd[1]]
    s.append(cmd[2] if spec.rudder else 0.0)
    out = [_clip(s[i], lo[i], hi[i], ops) for i in range(3)]
    out.append(_clip(cmd[3], lim.delta_t_min, lim.delta_t_max, ops))
    return out


def effective_inputs(ac: Aircraft, surfaces: Any, ops: SimpleNamespace = NUMPY) -> list[Any]:
    """Effective (elevator, aileron, rudder, throttle) of surface positions (S0, S1, S2, throttle).

    With elevons: elevator = (right + left) / 2 and aileron = (left - right) / 2, each clipped to the
    elevator / aileron limits of the aircraft file; positions are clipped to their limits first.
    """
    spec, lim = actuator_spec(ac), ac.limits
    lo, hi = surface_limits(ac)
    s = [_clip(surfaces[i], lo[i], hi[i], ops) for i in range(3)]
    if spec.mixing == "elevon":
        de, da = 0.5 * (s[0] + s[1]), 0.5 * (s[1] - s[0])
    else:
        de, da = s[0], s[1]
    return [
        _clip(de, lim.delta_e_min, lim.delta_e_max, ops),
        _clip(da, lim.delta_a_min, lim.delta_a_max, ops),
        s[2],
        _clip(surfaces[3], lim.delta_t_min, lim.delta_t_max, ops),
    ]


def commanded_inputs(ac: Aircraft, cmd: Any) -> NDArray[np.float64]:
    """The effective inputs a command asks for (mixed, clipped, un-mixed), shape (4,).

    This is what fixed-wing-gym records as the elevator / aileron / throttle command (docs/x8.md
    section 4.1): e.g. elevator -30 deg with aileron +30 deg on the X8 gives elevator -15 deg and aileron
    +15 deg, because the right elevon saturates at -30 deg.
    """
    return np.array(effective_inputs(ac, mix_commands(ac, cmd)), dtype=float)


def actuator_derivatives(ac: Aircraft, xa: Any, act_cmd: Any, ops: SimpleNamespace = NUMPY) -> list[Any]:
    """Derivative of the actuator state (:class:`Act` layout) for actuator commands (S0, S1, S2, throttle).

    Rates and positions are clipped before use (the stored states may lie outside their limits within
    a step; :meth:`ActuatedModel.step` clips them at its end).
    """
    spec = actuator_spec(ac)
    lo, hi = surface_limits(ac)
    rmax = ac.limits.surface_rate_max
    w0, z = spec.omega0, spec.zeta
    pos_dot, rate_dot = [], []
    for i in range(3):
        rate = _clip(xa[Act.S0_RATE + i], -rmax, rmax, ops)
        pos = _clip(xa[Act.S0 + i], lo[i], hi[i], ops)
        pos_dot.append(rate)
        rate_dot.append(w0 * w0 * (act_cmd[i] - pos) - 2.0 * z * w0 * rate)
    thr = _clip(xa[Act.THROTTLE], ac.limits.delta_t_min, ac.limits.delta_t_max, ops)
    thr_dot = (act_cmd[3] - thr) / spec.throttle_tau if spec.throttle_tau > 0 else 0.0 * thr
    return [*pos_dot, thr_dot, *rate_dot]


def actuated_derivatives(
    ac: Aircraft, x: Any, xa: Any, act_cmd: Any, wind: Any = None, opts: Options = _DEFAULT_OPTIONS,
    ops: SimpleNamespace = NUMPY,
) -> Any:
    """The augmented right-hand side: (xdot (12,), xa_dot (7,)) stacked, shape (19,).

    Parameters
    ----------
    ac : Aircraft
        Aircraft with second-order actuators.
    x : array-like or casadi symbol, shape (12,)
        Airframe state (X layout).
    xa : array-like or casadi symbol, shape (7,)
        Actuator state (Act layout).
    act_cmd : sequence of 4
        Actuator commands (S0, S1, S2, throttle), see :func:`mix_commands`.
    wind : array-like, shape (6,), optional
        Wind (Wind layout); zero if omitted.
    opts : Options
        Airframe model options.
    ops : SimpleNamespace
        NUMPY or CASADI.
    """
    u = effective_inputs(ac, [xa[Act.S0], xa[Act.S1], xa[Act.S2], xa[Act.THROTTLE]], ops)
    if ops is CASADI:
        u = ca.vertcat(*u)
    xdot = derivatives(ac, x, u, wind, opts, ops)
    xa_dot = actuator_derivatives(ac, xa, act_cmd, ops)
    if ops is CASADI:
        return ca.vertcat(xdot, *xa_dot)
    return np.concatenate([xdot, np.array([float(v) for v in xa_dot])])


def _clip_states(ac: Aircraft, xa: Any) -> Any:
    lo, hi = surface_limits(ac)
    rmax, lim = ac.limits.surface_rate_max, ac.limits
    out = [_clip(xa[i], lo[i], hi[i], CASADI) for i in range(3)]
    out.append(_clip(xa[Act.THROTTLE], lim.delta_t_min, lim.delta_t_max, CASADI))
    out += [_clip(xa[Act.S0_RATE + i], -rmax, rmax, CASADI) for i in range(3)]
    return ca.vertcat(*out)


@dataclass(frozen=True)
class ActuatedModel:
    """The airframe plus its actuator states, stepped with RK4 sub-steps (compiled CasADi).

    Attributes
    ----------
    aircraft : Aircraft
        Aircraft with ``surface_model = "second_order"``.
    n_sub : int
        RK4 sub-steps per plant step (10 at a 10 ms step keeps h lambda = -0.31 for the -310 rad/s pole).
    opts : Options
        Airframe model options.
    """

    aircraft: Aircraft
    n_sub: int = 10
    opts: Options = field(default_factory=Options)

    def __post_init__(self) -> None:
        if not has_actuator_states(self.aircraft):
            raise ValueError(f"{self.aircraft.name}: its actuators have no states (surface_model is not second_order)")
        if not (isinstance(self.n_sub, int) and self.n_sub >= 1):
            raise ValueError(f"ActuatedModel.n_sub must be an integer >= 1, got {self.n_sub!r}")

    @cached_property
    def airframe(self) -> Model:
        """The 12-state airframe model (trim, linearization)."""
        return Model(self.aircraft, self.opts)

    @cached_property
    def f(self) -> ca.Function:
        """CasADi ``(x (12), xa (7), c (4), w (6)) -> xdot (19)`` of :func:`actuated_derivatives`."""
        x, xa = ca.SX.sym("x", NX), ca.SX.sym("xa", NA)
        c, w = ca.SX.sym("c", NU), ca.SX.sym("w", NW)
        rhs = actuated_derivatives(self.aircraft, x, xa, c, w, self.opts, CASADI)
        return ca.Function("f_act", [x, xa, c, w], [rhs], ["x", "xa", "c", "w"], ["xdot"])

    @cached_property
    def _pieces(self) -> tuple[ca.Function, ca.Function]:
        """(one RK4 sub-step ``(z, c, w, h) -> z_next`` of z = (x, xa), the mixing ``cmd -> c``), uncompiled."""
        ac = self.aircraft
        z, c, w, h = ca.SX.sym("z", NX + NA), ca.SX.sym("c", NU), ca.SX.sym("w", NW), ca.SX.sym("h")

        def fz(zz: ca.SX) -> ca.SX:
            return self.f(zz[:NX], zz[NX:], c, w)

        k1 = fz(z)
        k2 = fz(z + h / 2 * k1)
        k3 = fz(z + h / 2 * k2)
        k4 = fz(z + h * k3)
        sub = ca.Function("act_substep", [z, c, w, h], [z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        cmd = ca.SX.sym("cmd", NU)
        mix = ca.Function("act_mix", [cmd], [ca.vertcat(*mix_commands(ac, cmd, CASADI))])
        return sub, mix

    def step_expr(self, x: ca.MX, xa: ca.MX, cmd: ca.MX, w: ca.MX, dt: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
        """Symbolic plant step (MX): (x_next (12), xa_next (7, clipped), effective inputs u (4) of xa_next).

        The command (Ctrl layout) is mixed and held over the step, the wind ``w`` (6) is held, and the step
        ``dt`` [s] is split into ``n_sub`` RK4 sub-steps.
        """
        return self._step_and_peaks(x, xa, cmd, w, dt)[:3]  # type: ignore[return-value]

    def _step_and_peaks(self, x: ca.MX, xa: ca.MX, cmd: ca.MX, w: ca.MX, dt: ca.MX) -> tuple[ca.MX, ...]:
        """:meth:`step_expr` and the largest |p|, |q|, |r| [rad/s] and airspeed [m/s] at the sub-step ends."""
        sub, mix = self._pieces
        z, c = ca.vertcat(x, xa), mix(cmd)
        zs, ws = ca.SX.sym("z", NX + NA), ca.SX.sym("w", NW)
        va, _, _, _ = air_data(zs[:NX], ws, CASADI)
        peak = ca.Function("act_peak", [zs, ws], [ca.vertcat(ca.mmax(ca.fabs(zs[X.P:X.R + 1])), va)])
        peaks = None
        for _ in range(self.n_sub):
            z = sub(z, c, w, dt / self.n_sub)
            pk = peak(z, w)
            peaks = pk if peaks is None else ca.fmax(peaks, pk)
        xs, xas = ca.SX.sym("x", NX), ca.SX.sym("xa", NA)
        xac = _clip_states(self.aircraft, xas)
        ue = ca.vertcat(*effective_inputs(self.aircraft, [xac[0], xac[1], xac[2], xac[3]], CASADI))
        post = ca.Function("act_clip", [xs, xas], [xs, xac, ue])
        return (*post(z[:NX], z[NX:]), peaks)

    @cached_property
    def step_fn(self) -> ca.Function:
        """CasADi ``(x, xa, cmd (Ctrl layout), w, dt) -> (x_next, xa_next, u_eff_next, y_next, peaks)``.

        ``y_next`` is the observation (Obs layout, (16,)) of ``x_next`` in the wind ``w``; ``peaks`` (2,) the
        largest body rate max(|p|, |q|, |r|) [rad/s] and airspeed [m/s] at the ends of the sub-steps (for
        constraint checks within a step, as PyFly makes them at its integrator stages). The RK4 sub-step
        is generated once and called ``n_sub`` times from the step, which is compiled (JIT, when a C
        compiler is available); compiling the unrolled step instead takes ~3x longer for the same run time.
        """
        ac = self.aircraft
        X0, XA, CMD = ca.MX.sym("x", NX), ca.MX.sym("xa", NA), ca.MX.sym("cmd", NU)
        W, DT = ca.MX.sym("w", NW), ca.MX.sym("dt")
        xn, xan, ue, peaks = self._step_and_peaks(X0, XA, CMD, W, DT)
        xs, ws = ca.SX.sym("x", NX), ca.SX.sym("w", NW)
        yf = outputs(ac, xs, ws, CASADI)
        obs = ca.Function("act_obs", [xs, ws], [ca.vertcat(yf[:NX], yf[16], yf[12], yf[13], yf[15])])  # Obs layout
        jit = jit_options() if jit_available() else {}
        return ca.Function("actuated_step", [X0, XA, CMD, W, DT], [xn, xan, ue, obs(xn, W), peaks], jit)

    def initial_state(self, u0: NDArray) -> NDArray[np.float64]:
        """Actuator state (Act layout) at rest at the inputs ``u0`` (Ctrl layout): mixed, clipped, rates 0."""
        s = mix_commands(self.aircraft, np.asarray(u0, dtype=float))
        return np.array([float(s[0]), float(s[1]), float(s[2]), float(s[3]), 0.0, 0.0, 0.0])

    def xdot(self, x: NDArray, xa: NDArray, cmd: NDArray, w: NDArray | None = None) -> NDArray[np.float64]:
        """Numeric augmented derivative for a command in the Ctrl layout, shape (19,)."""
        c = mix_commands(self.aircraft, cmd)
        return np.asarray(self.f(x, xa, c, np.zeros(NW) if w is None else w)).ravel()

    def step(
        self, x: NDArray, xa: NDArray, cmd: NDArray, dt: float, w: NDArray | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """One plant step of ``dt`` [s] with the command held: (x_next (12,), xa_next (7,), u_eff (4,))."""
        xn, xan, ue, _, _ = self.step_fn(x, xa, cmd, np.zeros(NW) if w is None else w, dt)
        return np.asarray(xn).ravel(), np.asarray(xan).ravel(), np.asarray(ue).ravel()
