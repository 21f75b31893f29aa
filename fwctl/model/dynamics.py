"""The 6-DOF equations of motion, written once.

:func:`derivatives` is the single definition of ``xdot = f(x, u, wind)``. It evaluates on numpy floats with
``ops=NUMPY`` and traces with CasADi symbols with ``ops=CASADI``; :class:`Model` compiles the traced
expression (and an RK4 step built from it) into CasADi functions that serve simulation, trim,
linearization, MPC prediction and EKF Jacobians alike.

State ``x`` (12,) in the :class:`~fwctl.model.state.X` layout, input ``u`` (4,) in the
:class:`~fwctl.model.state.Ctrl` layout, wind ``w`` (6,) in the :class:`~fwctl.model.state.Wind` layout:
steady wind in NED [m/s] plus gusts in body axes [m/s]. The body velocities (u, v, w) are the inertial
(ground-relative) velocity expressed in body axes (Beard & McLain ch. 3); airspeed, alpha and beta are
relative to the air mass.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.model import aero
from fwctl.model.frames import CASADI, NUMPY, mat_t_vec, mat_vec, rotation_body_to_ned
from fwctl.model.params import Aircraft
from fwctl.model.state import NU, NW, NX

__all__ = ["Model", "air_data", "derivatives", "outputs", "Options"]


@dataclass(frozen=True, slots=True)
class Options:
    """Model options.

    Attributes
    ----------
    alphadot : bool
        Include the C_L_alphadot and C_m_alphadot terms. Off by default (docs/conventions.md section 5.7).
        The forces are affine in alpha-dot, so the implicit equation is solved in closed form.
    forces : bool
        Include gravity, aerodynamic and propulsive forces and moments. ``False`` gives seed 000's
        "unified model without forces" (torque-free rigid body), used for conservation tests.
    """

    alphadot: bool = False
    forces: bool = True


def air_data(x: Any, wind: Any, ops: SimpleNamespace = NUMPY) -> tuple[Any, Any, Any, tuple[Any, Any, Any]]:
    """Airspeed [m/s], alpha [rad], beta [rad] and the air-relative body velocity (ur, vr, wr) [m/s].

    alpha = atan2(w_r, u_r), beta = asin(v_r / Va) (seed 001 eq 99's atan2(v, V) is a typo with the same
    slope at v = 0; docs/seed-notes.md section 6.2).
    """
    R = rotation_body_to_ned(x[6], x[7], x[8], ops)
    wb = mat_t_vec(R, (wind[0], wind[1], wind[2]))
    ur = x[3] - wb[0] - wind[3]
    vr = x[4] - wb[1] - wind[4]
    wr = x[5] - wb[2] - wind[5]
    Va = ops.sqrt(ur * ur + vr * vr + wr * wr)
    return Va, ops.atan2(wr, ur), ops.asin(vr / Va), (ur, vr, wr)


def _rigid_body(
    ac: Aircraft, x: Any, F: tuple[Any, Any, Any], M: tuple[Any, Any, Any], ops: SimpleNamespace
) -> list[Any]:
    """Kinematics and rigid-body dynamics for body forces F [N] and moments M [N m] (gravity included in F)."""
    u, v, w = x[3], x[4], x[5]
    phi, theta, psi = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    R = rotation_body_to_ned(phi, theta, psi, ops)
    pn_dot, pe_dot, pd_dot = mat_vec(R, (u, v, w))
    m = ac.mass.m
    u_dot = r * v - q * w + F[0] / m
    v_dot = p * w - r * u + F[1] / m
    w_dot = q * u - p * v + F[2] / m
    sf, cf = ops.sin(phi), ops.cos(phi)
    tt, ct = ops.tan(theta), ops.cos(theta)
    phi_dot = p + (q * sf + r * cf) * tt
    theta_dot = q * cf - r * sf
    psi_dot = (q * sf + r * cf) / ct
    _, G1, G2, G3, G4, G5, G6, G7, G8 = ac.mass.gammas
    p_dot = G1 * p * q - G2 * q * r + G3 * M[0] + G4 * M[2]
    q_dot = G5 * p * r - G6 * (p * p - r * r) + M[1] / ac.mass.Jy
    r_dot = G7 * p * q - G1 * q * r + G4 * M[0] + G8 * M[2]
    return [pn_dot, pe_dot, pd_dot, u_dot, v_dot, w_dot, phi_dot, theta_dot, psi_dot, p_dot, q_dot, r_dot]


def _xdot_given_alphadot(ac: Aircraft, x: Any, u: Any, wind: Any, alphadot: Any, opts: Options, ops: Any) -> list:
    if not opts.forces:
        return _rigid_body(ac, x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ops)
    Va, alpha, beta, _ = air_data(x, wind, ops)
    rho = aero.density(ac, -x[2])
    (Fx, Fy, Fz), M = aero.forces_moments(ac, (x[9], x[10], x[11]), (Va, alpha, beta), rho, u, alphadot, ops)
    mg = ac.mass.m * ac.mass.g
    st, ct = ops.sin(x[7]), ops.cos(x[7])
    sf, cf = ops.sin(x[6]), ops.cos(x[6])
    F = (Fx - mg * st, Fy + mg * ct * sf, Fz + mg * ct * cf)
    return _rigid_body(ac, x, F, M, ops)


def derivatives(
    ac: Aircraft, x: Any, u: Any, wind: Any = None, opts: Options = Options(), ops: SimpleNamespace = NUMPY
) -> Any:
    """State derivative xdot = f(x, u, wind), shape (12,).

    Parameters
    ----------
    ac : Aircraft
        Parameter set.
    x : array-like or casadi symbol, shape (12,)
        State in the X layout.
    u : array-like or casadi symbol, shape (4,)
        Inputs (delta_e, delta_a, delta_r [rad], delta_t [-]).
    wind : array-like or casadi symbol, shape (6,), optional
        Steady NED wind and body gusts [m/s]; zero if omitted.
    opts : Options
        Model options (alpha-dot terms, force-free model).
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.NUMPY` or :data:`~fwctl.model.frames.CASADI`.

    Notes
    -----
    With the alpha-dot terms, xdot is affine in alpha-dot, xdot = xdot_0 + alphadot * d, and
    alphadot = (u_r w_dot - w_r u_dot) / (u_r^2 + w_r^2) is affine in xdot, so
    alphadot = a_0 / (1 - a_1) exactly (the rotation of a steady wind into body axes is neglected in the
    derivative of the relative velocity; gusts are treated as frozen over a step).
    """
    if wind is None:
        wind = [0.0] * NW
    if not (opts.forces and opts.alphadot):
        return ops.stack(_xdot_given_alphadot(ac, x, u, wind, 0.0, opts, ops))
    f0 = _xdot_given_alphadot(ac, x, u, wind, 0.0, opts, ops)
    f1 = _xdot_given_alphadot(ac, x, u, wind, 1.0, opts, ops)
    _, _, _, (ur, _, wr) = air_data(x, wind, ops)
    den = ur * ur + wr * wr
    a0 = (ur * f0[5] - wr * f0[3]) / den
    a1 = (ur * (f1[5] - f0[5]) - wr * (f1[3] - f0[3])) / den
    ad = a0 / (1 - a1)
    return ops.stack([f0[i] + ad * (f1[i] - f0[i]) for i in range(NX)])


def outputs(ac: Aircraft, x: Any, wind: Any = None, ops: SimpleNamespace = NUMPY) -> Any:
    """Seed 001 output vector (docs/conventions.md section 2.5), shape (18,): states, alpha, beta, gamma, chi, Va, rho.

    gamma = atan2(-pd_dot, horizontal ground speed) and chi = atan2(pe_dot, pn_dot) are ground-referenced;
    Va, alpha and beta are air-relative; rho [kg/m^3] at the current altitude.
    """
    if wind is None:
        wind = [0.0] * NW
    Va, alpha, beta, _ = air_data(x, wind, ops)
    R = rotation_body_to_ned(x[6], x[7], x[8], ops)
    vn, ve, vd = mat_vec(R, (x[3], x[4], x[5]))
    gamma = ops.atan2(-vd, ops.sqrt(vn * vn + ve * ve))
    chi = ops.atan2(ve, vn)
    rho = aero.density(ac, -x[2])
    return ops.stack([x[i] for i in range(NX)] + [alpha, beta, gamma, chi, Va, rho])


def rk4_expr(f: ca.Function, x: Any, u: Any, w: Any, dt: Any) -> Any:
    """One classic Runge-Kutta 4 step of ``f(x, u, w)`` with inputs and wind held over the step."""
    k1 = f(x, u, w)
    k2 = f(x + dt / 2 * k1, u, w)
    k3 = f(x + dt / 2 * k2, u, w)
    k4 = f(x + dt * k3, u, w)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@dataclass(frozen=True)
class Model:
    """Compiled CasADi functions of one aircraft's dynamics.

    Attributes
    ----------
    aircraft : Aircraft
        The parameter set.
    opts : Options
        Model options.

    Notes
    -----
    Every function is built from the one symbolic expression of :func:`derivatives`. Functions are
    created lazily and cached per instance; calling them with numpy arrays costs a few microseconds.
    """

    aircraft: Aircraft
    opts: Options = field(default_factory=Options)

    @cached_property
    def _sym(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        x, u, w = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("w", NW)
        return x, u, w, derivatives(self.aircraft, x, u, w, self.opts, CASADI)

    @cached_property
    def _fn_cache(self) -> dict[tuple[str, int], ca.Function]:
        return {}

    @cached_property
    def f(self) -> ca.Function:
        """CasADi function ``f(x, u, w) -> xdot``."""
        x, u, w, xdot = self._sym
        return ca.Function("f", [x, u, w], [xdot], ["x", "u", "w"], ["xdot"])

    @cached_property
    def jac(self) -> ca.Function:
        """CasADi function ``(x, u, w) -> (xdot, A, B)`` with A = df/dx (12x12), B = df/du (12x4)."""
        x, u, w, xdot = self._sym
        return ca.Function(
            "f_jac", [x, u, w], [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, u)], ["x", "u", "w"], ["xdot", "A", "B"]
        )

    @cached_property
    def h(self) -> ca.Function:
        """CasADi function ``(x, w) -> y`` of the 18 seed outputs, see :func:`outputs`."""
        x, _, w, _ = self._sym
        return ca.Function("h", [x, w], [outputs(self.aircraft, x, w, CASADI)], ["x", "w"], ["y"])

    @cached_property
    def h_jac(self) -> ca.Function:
        """CasADi function ``(x, w) -> (y, C)`` with C = dy/dx (18x12) in the wind w (6,)."""
        x, _, w, _ = self._sym
        y = outputs(self.aircraft, x, w, CASADI)
        return ca.Function("h_jac", [x, w], [y, ca.jacobian(y, x)], ["x", "w"], ["y", "C"])

    @cached_property
    def rk4(self) -> ca.Function:
        """CasADi function ``(x, u, w, dt) -> x_next``: one RK4 step [dt in s]."""
        x, u, w, _ = self._sym
        dt = ca.SX.sym("dt")
        return ca.Function("rk4", [x, u, w, dt], [rk4_expr(self.f, x, u, w, dt)], ["x", "u", "w", "dt"], ["xn"])

    def simulator(self, n_steps: int, jit: bool | None = None) -> ca.Function:
        """Batched RK4 (CasADi ``mapaccum``): ``(x0, U (4, n), W (6, n), dt) -> X (12, n)``.

        Column k of the result is the state after step k + 1, with U[:, k] and W[:, k] held over step k.
        With ``jit`` (default: when a C compiler is available) the RK4 step is compiled to machine code by
        CasADi's JIT (about 2.5x faster than the SX virtual machine); otherwise it is interpreted.
        """
        return _simulator_fn(self, int(n_steps), jit_available() if jit is None else jit)

    # -- numeric conveniences -------------------------------------------------------------------------
    def xdot(self, x: NDArray, u: NDArray, w: NDArray | None = None) -> NDArray[np.float64]:
        """Numeric f(x, u, w), shape (12,)."""
        return np.asarray(self.f(x, u, _zero_w() if w is None else w)).ravel()

    def step(self, x: NDArray, u: NDArray, dt: float, w: NDArray | None = None) -> NDArray[np.float64]:
        """Numeric RK4 step of ``dt`` [s], shape (12,)."""
        return np.asarray(self.rk4(x, u, _zero_w() if w is None else w, dt)).ravel()

    def simulate(
        self, x0: NDArray, U: NDArray, dt: float, W: NDArray | None = None
    ) -> NDArray[np.float64]:
        """Open-loop RK4 simulation.

        Parameters
        ----------
        x0 : ndarray, shape (12,)
            Initial state.
        U : ndarray, shape (n, 4)
            Inputs per step (zero-order hold).
        dt : float
            Step [s].
        W : ndarray, shape (n, 6), optional
            Wind per step; zero if omitted.

        Returns
        -------
        ndarray, shape (n + 1, 12)
            States at t = 0, dt, ..., n dt.
        """
        U = np.atleast_2d(np.asarray(U, dtype=float))
        n = U.shape[0]
        W = np.zeros((n, NW)) if W is None else np.asarray(W, dtype=float)
        X = np.asarray(self.simulator(n)(x0, U.T, W.T, dt)).T
        return np.vstack([np.asarray(x0, dtype=float)[None, :], X])


def _zero_w() -> NDArray[np.float64]:
    return np.zeros(NW)


def jit_options() -> dict[str, Any]:
    """CasADi options to JIT-compile a function with the system C compiler.

    The generated source and objects go to a private temporary directory (never the working directory);
    CasADi removes them when the function is unloaded.
    """
    d = os.path.join(tempfile.gettempdir(), f"fwctl-jit-{os.getuid() if hasattr(os, 'getuid') else 0}")
    os.makedirs(d, exist_ok=True)
    shell = {"flags": ["-O2"], "verbose": False, "directory": d + os.sep}
    return {"jit": True, "compiler": "shell", "jit_options": shell}


def jit_available() -> bool:
    """Whether CasADi can JIT-compile here (a working C compiler); checked once per process."""
    global _JIT_OK
    if _JIT_OK is None:
        try:
            x = ca.SX.sym("x")
            f = ca.Function("jit_probe", [x], [2 * x], jit_options())
            _JIT_OK = float(f(1.5)) == 3.0
        except Exception:  # noqa: BLE001 - any failure means: no JIT, use the interpreter
            _JIT_OK = False
    return _JIT_OK


_JIT_OK: bool | None = None


def _simulator_fn(model: Model, n_steps: int, jit: bool) -> ca.Function:
    cache = model._fn_cache
    key = ("simjit" if jit else "sim", n_steps)
    if key not in cache:
        x, u, w = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("w", NW)
        dt = ca.SX.sym("dt")
        step = ca.Function(
            "rk4_acc", [x, ca.vertcat(u, w, dt)], [rk4_expr(model.f, x, u, w, dt)], jit_options() if jit else {}
        )
        acc = step.mapaccum("sim", n_steps)
        X0, U, W, DT = ca.MX.sym("x0", NX), ca.MX.sym("U", NU, n_steps), ca.MX.sym("W", NW, n_steps), ca.MX.sym("dt")
        out = acc(X0, ca.vertcat(U, W, ca.repmat(DT, 1, n_steps)))
        cache[key] = ca.Function("simulate", [X0, U, W, DT], [out], ["x0", "U", "W", "dt"], ["X"])
    return cache[key]
