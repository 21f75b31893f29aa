"""The benchmark's plant: the actuated X8 in a steady wind with PyFly's linear and angular gusts.

docs/x8.md section 13.3. The wind input of one step has nine entries
(:data:`NG`): the steady wind (north, east, down) [m/s], the linear gust (u_g, v_g, w_g) [m/s] added in body
axes without rotation, and the angular gust (p_g, q_g, r_g) [rad/s]. The first six are fwctl's wind layout
(:class:`~fwctl.model.state.Wind`, read by :func:`fwctl.model.dynamics.air_data`: air-relative velocity
``(u, v, w) - R_nb w_ned - g_lin``); the angular gust is the benchmark's: the aerodynamic *rate* terms see
``p - p_g, q - q_g, r - r_g`` while kinematics and gyroscopic terms use the body rates. Since those terms are
linear in the rates, the angular gust adds

    dF, dM = forces_moments(rates - g_ang) - forces_moments(rates)

to the forces and moments of :func:`fwctl.model.actuators.actuated_derivatives` (the same Va, alpha, beta and
effective surfaces), i.e. dF / m to (u, v, w)' and Gamma_3 dl + Gamma_4 dn, dm / Jy, Gamma_4 dl + Gamma_8 dn to
(p, q, r)'. With a zero angular gust dF, dM are exactly 0 and the step is bit for bit the calm-air one.
The step is :class:`~fwctl.model.actuators.ActuatedModel`'s (``n_sub`` RK4 sub-steps, command and wind held,
actuator states clipped at the end, body-rate and airspeed peaks at the sub-step ends).
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import casadi as ca

from fwctl.model import aero
from fwctl.model.actuators import (
    NA,
    Act,
    ActuatedModel,
    actuated_derivatives,
    effective_inputs,
    mix_commands,
    surface_limits,
)
from fwctl.model.dynamics import air_data, jit_available, jit_options, outputs
from fwctl.model.frames import CASADI
from fwctl.model.params import Aircraft
from fwctl.model.state import NU, NW, NX, X

__all__ = ["NG", "GustPlant", "gust_derivatives"]

#: Wind entries of one benchmark step: steady NED (3), linear gust (3, body), angular gust (3, body).
NG = NW + 3


def gust_derivatives(ac: Aircraft, x: Any, xa: Any, act_cmd: Any, wind: Any) -> Any:
    """Augmented right-hand side (19,) in the benchmark's wind (CasADi symbols; module docstring).

    Parameters
    ----------
    ac : Aircraft
        Aircraft with second-order actuators.
    x, xa : casadi.SX
        Airframe (12) and actuator (7) states.
    act_cmd : sequence of 4
        Actuator commands (S0, S1, S2, throttle).
    wind : casadi.SX, shape (9,)
        Steady NED wind, linear gust (body) [m/s], angular gust (body) [rad/s].
    """
    w6 = wind[:NW]
    base = actuated_derivatives(ac, x, xa, act_cmd, w6, ops=CASADI)
    u = ca.vertcat(*effective_inputs(ac, [xa[Act.S0], xa[Act.S1], xa[Act.S2], xa[Act.THROTTLE]], CASADI))
    Va, alpha, beta, _ = air_data(x, w6, CASADI)
    rho = aero.density(ac, -x[X.PD])
    p, q, r = x[X.P], x[X.Q], x[X.R]
    air = (Va, alpha, beta)
    F1, M1 = aero.forces_moments(ac, (p - wind[NW], q - wind[NW + 1], r - wind[NW + 2]), air, rho, u, 0.0, CASADI)
    F0, M0 = aero.forces_moments(ac, (p, q, r), air, rho, u, 0.0, CASADI)
    dF = [F1[i] - F0[i] for i in range(3)]
    dl, dm, dn = (M1[i] - M0[i] for i in range(3))
    _, _, _, G3, G4, _, _, _, G8 = ac.mass.gammas
    m = ac.mass.m
    add = [0.0] * (NX + NA)
    add[X.U], add[X.V], add[X.W] = dF[0] / m, dF[1] / m, dF[2] / m
    add[X.P], add[X.Q], add[X.R] = G3 * dl + G4 * dn, dm / ac.mass.Jy, G4 * dl + G8 * dn
    return base + ca.vertcat(*add)


class GustPlant:
    """The compiled benchmark step ``(x, xa, cmd, wind (9), dt) -> (x_next, xa_next, u_eff, y, peaks)``.

    Outputs as :attr:`ActuatedModel.step_fn`'s: ``y`` the observation (Obs layout, (16,)) of ``x_next`` in the
    step's wind and linear gust (the benchmark's air data at the end of step k use gust sample k), ``peaks``
    the largest max(|p|, |q|, |r|) [rad/s] and airspeed [m/s] at the sub-step ends.

    Parameters
    ----------
    ac : Aircraft
        Aircraft with second-order actuators (the X8).
    n_sub : int
        RK4 sub-steps per step.
    """

    def __init__(self, ac: Aircraft, n_sub: int = 10) -> None:
        self.model = ActuatedModel(ac, n_sub=n_sub)  # validates the aircraft and n_sub
        self.aircraft, self.n_sub = ac, n_sub

    @cached_property
    def step_fn(self) -> ca.Function:
        """The compiled step (JIT when a C compiler is available; see the class docstring)."""
        ac = self.aircraft
        z, c, w, h = ca.SX.sym("z", NX + NA), ca.SX.sym("c", NU), ca.SX.sym("w", NG), ca.SX.sym("h")

        def fz(zz: ca.SX) -> ca.SX:
            return gust_derivatives(ac, zz[:NX], zz[NX:], c, w)

        k1 = fz(z)
        k2 = fz(z + h / 2 * k1)
        k3 = fz(z + h / 2 * k2)
        k4 = fz(z + h * k3)
        zn = ca.cse(z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        sub = ca.Function("gust_substep", [z, c, w, h], [zn])
        va, _, _, _ = air_data(z[:NX], w[:NW], CASADI)
        peak = ca.Function("gust_peak", [z, w], [ca.vertcat(ca.mmax(ca.fabs(z[X.P : X.R + 1])), va)])
        cmd = ca.SX.sym("cmd", NU)
        mix = ca.Function("gust_mix", [cmd], [ca.vertcat(*mix_commands(ac, cmd, CASADI))])
        xs, xas = ca.SX.sym("x", NX), ca.SX.sym("xa", NA)
        lo, hi = surface_limits(ac)
        rmax, lim = ac.limits.surface_rate_max, ac.limits
        xac = ca.vertcat(*[ca.fmin(ca.fmax(xas[i], lo[i]), hi[i]) for i in range(3)],
                         ca.fmin(ca.fmax(xas[Act.THROTTLE], lim.delta_t_min), lim.delta_t_max),
                         *[ca.fmin(ca.fmax(xas[Act.S0_RATE + i], -rmax), rmax) for i in range(3)])  # fmt: skip
        ue = ca.vertcat(*effective_inputs(ac, [xac[0], xac[1], xac[2], xac[3]], CASADI))
        yf = outputs(ac, xs, w[:NW], CASADI)
        obs = ca.vertcat(yf[:NX], yf[16], yf[12], yf[13], yf[15])  # Obs layout
        post = ca.Function("gust_post", [xs, xas, w], [xac, ue, obs])
        X0, XA, CMD = ca.MX.sym("x", NX), ca.MX.sym("xa", NA), ca.MX.sym("cmd", NU)
        W, DT = ca.MX.sym("w", NG), ca.MX.sym("dt")
        zz, cc = ca.vertcat(X0, XA), mix(CMD)
        peaks = None
        for _ in range(self.n_sub):
            zz = sub(zz, cc, W, DT / self.n_sub)
            pk = peak(zz, W)
            peaks = pk if peaks is None else ca.fmax(peaks, pk)
        xn = zz[:NX]
        xan, uen, yn = post(xn, zz[NX:], W)
        jit = jit_options() if jit_available() else {}
        return ca.Function("gust_step", [X0, XA, CMD, W, DT], [xn, xan, uen, yn, peaks], jit)
