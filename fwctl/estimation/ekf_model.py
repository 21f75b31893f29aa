"""CasADi expressions of the full-state EKF: process model, measurement models and fused filter steps.

Everything here is traced from the one model, :func:`fwctl.model.dynamics.derivatives` with
``ops=CASADI``; every Jacobian is CasADi automatic differentiation of those expressions.

Filter state (20,), the :class:`E` layout: the 12 aircraft states (X layout), the steady horizontal wind
(wn, we) [m/s] (random walk), the body-axis gusts (ug, vg, wg) [m/s] (first-order Gauss-Markov with
correlation time L / Va, a one-pole stand-in for the Dryden spectra), and the GPS Gauss-Markov position
errors (bn, be, bh) [m] (the same first-order Gauss-Markov process as
:class:`~fwctl.estimation.sensors.SensorSuite`, continuous rate ``k``; modelling them as states keeps the
position covariance honest, since the GPS error is a slowly varying bias, not white noise).

Two sets of CasADi functions are built from the same expressions:

* building blocks (``fx``, ``hx_imu``, ``hx_gps``, ``obs``, ``second_imu``) returning predictions,
  Jacobians, noise diagonals and the second-order terms of the IMU/air-data model, for the filterpy
  reference filter;
* fused steps (``predict``, ``update_imu``, ``update_gps``): the whole predict (RK4 propagation, its
  Jacobian and ``F P F' + Q``) and each whole update (innovation with wrapped angles, Cholesky solve of
  the innovation covariance, Joseph-form covariance, NIS, the Obs vector of the posterior) as one SX
  function each, which the fast :class:`~fwctl.estimation.ekf.EKF` evaluates through CasADi's buffer API,
  optionally compiled to C (:mod:`fwctl.model.compile`).

Parameter vectors (numeric, so one compiled function serves any noise setting):

* ``prm_pred`` (21,): ``dt`` [s], the 14 continuous process-noise intensities of the aircraft and wind
  states (variance per second), the GPS Gauss-Markov rate ``k`` [1/s], its 3 stationary variances
  [m^2], the stationary gust variance [m^2/s^2] and the gust correlation length L [m].
* ``prm_imu`` (6,): gyro, accelerometer, static-pressure [Pa^2], differential-pressure [Pa^2] and heading
  variances, and the magnetic declination [rad].
* ``prm_gps`` (3,): white position variance floor (north/east, altitude) [m^2] and ground-speed variance.
"""

from __future__ import annotations

from enum import IntEnum
from functools import lru_cache
from typing import Any

import casadi as ca

from fwctl.model import aero
from fwctl.model.compile import compile_functions
from fwctl.model.dynamics import Model, air_data, derivatives
from fwctl.model.frames import CASADI, rotation_body_to_ned
from fwctl.model.state import NU, NX, X

__all__ = ["E", "NE", "NZ_GPS", "NZ_IMU", "IMU_ANGLE_INDEX", "GPS_ANGLE_INDEX", "Functions", "functions", "fused_steps"]


class E(IntEnum):
    """Index of each element of the EKF state vector."""

    PN = 0
    PE = 1
    PD = 2
    U = 3
    V = 4
    W = 5
    PHI = 6
    THETA = 7
    PSI = 8
    P = 9
    Q = 10
    R = 11
    WN = 12  #: steady wind north [m/s]
    WE = 13  #: steady wind east [m/s]
    UG = 14  #: gust along body x [m/s]
    VG = 15  #: gust along body y [m/s]
    WG = 16  #: gust along body z [m/s]
    BN = 17  #: GPS north error [m]
    BE = 18  #: GPS east error [m]
    BH = 19  #: GPS altitude error [m]


NE = len(E)
NZ_IMU = 9  #: gyro (3), accel (3), baro altitude, differential pressure, heading
NZ_GPS = 5  #: north, east, altitude, ground speed, course
NPRM_PRED = 1 + 14 + 1 + 3 + 2
NPRM_IMU = 6
NPRM_GPS = 3
IMU_ANGLE_INDEX = (8,)  #: heading residual is wrapped
GPS_ANGLE_INDEX = (4,)  #: course residual is wrapped


def _wind6(x: Any) -> list[Any]:
    return [x[E.WN], x[E.WE], 0.0, x[E.UG], x[E.VG], x[E.WG]]


def _wrap(a: Any) -> Any:
    return ca.atan2(ca.sin(a), ca.cos(a))


def _gust_rate(x: Any, gust_length: Any) -> Any:
    """Inverse correlation time Va / L [1/s] of the first-order Gauss-Markov gust states."""
    return air_data(x[:NX], _wind6(x), CASADI)[0] / gust_length


def _continuous(model: Model, x: ca.SX, u: ca.SX, k_gm: Any, gust_length: Any) -> ca.SX:
    xd = derivatives(model.aircraft, x[:NX], u, _wind6(x), model.opts, CASADI)
    k_g = _gust_rate(x, gust_length)
    return ca.vertcat(xd, 0.0, 0.0, -k_g * x[E.UG : E.WG + 1], -k_gm * x[E.BN : E.BH + 1])


def _process(model: Model, x: ca.SX, u: ca.SX, prm: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(x_next, F, Qd): RK4 step, F = I + A dt + (A dt)^2 / 2 with A = df/dx by AD, diagonal Qd."""
    dt, qc, k = prm[0], prm[1:15], prm[15]
    stat = prm[16:19]
    gust_var, gust_length = prm[19], prm[20]

    def f(xx: ca.SX) -> ca.SX:
        return _continuous(model, xx, u, k, gust_length)

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    Ad = ca.jacobian(k1, x) * dt
    F = ca.SX.eye(NE) + Ad + 0.5 * ca.mtimes(Ad, Ad)
    k_g = _gust_rate(x, gust_length)
    qd = ca.vertcat(qc * dt, ca.repmat(gust_var * -ca.expm1(-2.0 * k_g * dt), 3, 1), stat * -ca.expm1(-2.0 * k * dt))
    return xn, F, qd


def _specific_force(model: Model, x: ca.SX, u: ca.SX) -> list[Any]:
    ac = model.aircraft
    xd = derivatives(ac, x[:NX], u, _wind6(x), model.opts, CASADI)
    uu, vv, ww = x[E.U], x[E.V], x[E.W]
    p, q, r = x[E.P], x[E.Q], x[E.R]
    g = ac.mass.g
    st, ct = ca.sin(x[E.THETA]), ca.cos(x[E.THETA])
    sf, cf = ca.sin(x[E.PHI]), ca.cos(x[E.PHI])
    return [
        xd[X.U] + q * ww - r * vv + g * st,
        xd[X.V] + r * uu - p * ww - g * ct * sf,
        xd[X.W] + p * vv - q * uu - g * ct * cf,
    ]


def _h_imu(model: Model, x: ca.SX, u: ca.SX, prm: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Predicted IMU/air-data vector (9,) and its noise variances (9,)."""
    ac = model.aircraft
    h = -x[E.PD]
    rho = aero.density(ac, h)
    Va = air_data(x[:NX], _wind6(x), CASADI)[0]
    z = ca.vertcat(
        x[E.P], x[E.Q], x[E.R], *_specific_force(model, x, u), h, 0.5 * rho * Va * Va, x[E.PSI] - prm[5]
    )
    rg = rho * ac.mass.g
    rd = ca.vertcat(prm[0], prm[0], prm[0], prm[1], prm[1], prm[1], prm[2] / (rg * rg), prm[3], prm[4])
    return z, rd


def _ground_velocity(x: ca.SX) -> tuple[Any, Any]:
    R = rotation_body_to_ned(x[E.PHI], x[E.THETA], x[E.PSI], CASADI)
    vb = (x[E.U], x[E.V], x[E.W])
    vn = R[0][0] * vb[0] + R[0][1] * vb[1] + R[0][2] * vb[2]
    ve = R[1][0] * vb[0] + R[1][1] * vb[1] + R[1][2] * vb[2]
    return vn, ve


def _h_gps(x: ca.SX, prm: ca.SX, vg_std_sq: Any) -> tuple[ca.SX, ca.SX]:
    """Predicted GPS vector (5,) and its noise variances (5,)."""
    vn, ve = _ground_velocity(x)
    Vg = ca.sqrt(vn * vn + ve * ve)
    z = ca.vertcat(x[E.PN] + x[E.BN], x[E.PE] + x[E.BE], -x[E.PD] + x[E.BH], Vg, ca.atan2(ve, vn))
    vgf = ca.fmax(Vg, 1.0)
    rd = ca.vertcat(prm[0], prm[0], prm[1], vg_std_sq, vg_std_sq / (vgf * vgf))
    return z, rd


def _obs(x: ca.SX) -> ca.SX:
    Va, alpha, beta, _ = air_data(x[:NX], _wind6(x), CASADI)
    vn, ve = _ground_velocity(x)
    states = [x[i] for i in range(NX)]
    states[X.PSI] = _wrap(x[E.PSI])
    return ca.vertcat(*states, Va, alpha, beta, ca.atan2(ve, vn))


# -- fused linear algebra ------------------------------------------------------------------------------


def _symmetric(M: ca.SX) -> ca.SX:
    """Symmetric matrix from the upper triangle of M (the lower triangle of M is never evaluated)."""
    return ca.triu(M, True) + ca.triu(M, False).T


def _cholesky(S: ca.SX) -> list[list[Any]]:
    m = S.shape[0]
    L: list[list[Any]] = [[0.0] * m for _ in range(m)]
    for j in range(m):
        d = S[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(d)
        for i in range(j + 1, m):
            s = S[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))
            L[i][j] = s / L[j][j]
    return L


def _forward(L: list[list[Any]], b: list[Any]) -> list[Any]:
    y: list[Any] = []
    for i in range(len(b)):
        y.append((b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i])
    return y


def _backward(L: list[list[Any]], y: list[Any]) -> list[Any]:
    m = len(y)
    x: list[Any] = [0.0] * m
    for i in reversed(range(m)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, m)), ca.SX(0))) / L[i][i]
    return x


def _gain(P: ca.SX, H: ca.SX, rd: ca.SX, S2: ca.SX | None = None) -> tuple[ca.SX, list[list[Any]]]:
    """Kalman gain K = P H' S^-1 (Cholesky solve) and the Cholesky factor of S = H P H' + diag(rd) [+ S2]."""
    m = H.shape[0]
    HP = ca.mtimes(H, P)  # (m, n)
    S = ca.mtimes(HP, H.T) + ca.diag(rd)
    if S2 is not None:
        S = S + S2
    L = _cholesky(0.5 * (S + S.T))
    cols = [ca.vertcat(*_backward(L, _forward(L, [HP[i, j] for i in range(m)]))) for j in range(NE)]
    return ca.horzcat(*cols).T, L  # K^T = S^{-1} H P, column by column of H P


def _second_order(z: ca.SX, x: ca.SX, P: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Second-order terms of a measurement ``z(x)`` under ``x ~ N(xhat, P)``: mean shift and covariance.

    With the Hessians ``Z_i`` of each component, ``E[z_i] = z_i(xhat) + tr(Z_i P) / 2`` and the
    second-order term adds ``tr(Z_i P Z_j P) / 2`` to the innovation covariance (the Gaussian
    second-order filter, Bar-Shalom, Li & Kirubarajan 2001, sec. 10.3.2). Components that are linear in
    ``x`` have structurally zero Hessians and cost nothing.
    """
    m = z.shape[0]
    ZP = []
    for i in range(m):
        Zi = ca.hessian(z[i], x)[0]
        ZP.append(None if Zi.nnz() == 0 else ca.mtimes(Zi, P))
    mean = ca.vertcat(*[ca.SX(0) if A is None else 0.5 * ca.trace(A) for A in ZP])
    S2 = ca.SX.zeros(m, m)
    for i in range(m):
        for j in range(i, m):
            if ZP[i] is None or ZP[j] is None:
                continue
            v = 0.5 * ca.sum1(ca.sum2(ZP[i] * ZP[j].T))  # tr(Z_i P Z_j P) / 2
            S2[i, j] = v
            S2[j, i] = v
    return mean, S2


def _update(
    x: ca.SX, P: ca.SX, z: ca.SX, h: Any, angles: tuple[int, ...], iterations: int = 1, second: Any = None
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Joseph-form EKF update; returns (x_post, P_post, innovation, NIS).

    ``h(x) -> (zhat, H, rd)``. With ``iterations > 1`` it is the iterated EKF (Gauss-Newton on the
    posterior): ``x_{i+1} = x + K_i (z - h(x_i) - H_i (x - x_i))`` with ``K_i``, ``H_i`` at ``x_i``, and the
    Joseph form with the last gain. The innovation and NIS returned are those of the prior (first
    iteration), whose chi-square distribution does not depend on the iterations. ``second(x, P) ->
    (mean shift, S2)`` (see :func:`_second_order`), evaluated at the prior, adds the second-order terms
    (S2 enters the Joseph form as measurement noise).
    """
    xi = x
    y0 = nis = K = H = rd = None
    dz, S2 = (None, None) if second is None else second(x, P)
    for it in range(iterations):
        zhat, H, rd = h(xi)
        y = z - zhat
        if dz is not None:
            y = y - dz
        for i in angles:
            y[i] = _wrap(y[i])
        K, L = _gain(P, H, rd, S2)
        if it == 0:
            y0 = y
            v = _forward(L, [y[i] for i in range(y.shape[0])])
            nis = sum((vi * vi for vi in v), ca.SX(0))
        else:
            y = y - ca.mtimes(H, x - xi)
        xi = x + ca.mtimes(K, y)
    xp = ca.SX(xi)
    xp[E.PSI] = _wrap(xp[E.PSI])
    G = ca.SX.eye(NE) - ca.mtimes(K, H)
    KR = ca.mtimes(K * ca.repmat(rd.T, NE, 1), K.T)
    if S2 is not None:
        KR = KR + ca.mtimes(ca.mtimes(K, S2), K.T)
    Pp = _symmetric(ca.mtimes(ca.mtimes(G, P), G.T) + KR)
    return xp, Pp, y0, nis


class Functions:
    """The CasADi (SX) functions of the EKF of one model (see the module docstring).

    Parameters
    ----------
    model : Model
        The compiled model whose expressions are traced.
    imu_iterations : int
        Iterations of the IMU/air-data update (1: EKF; more: iterated EKF).
    second_order : bool
        Add the second-order terms of the IMU/air-data model to its update (:func:`_second_order`).
    """

    def __init__(self, model: Model, imu_iterations: int = 1, second_order: bool = False) -> None:
        if isinstance(imu_iterations, bool) or not isinstance(imu_iterations, int) or imu_iterations < 1:
            raise ValueError(f"imu_iterations must be an integer >= 1, got {imu_iterations!r}")
        self.model = model
        self.imu_iterations = imu_iterations
        x = ca.SX.sym("x", NE)
        u = ca.SX.sym("u", NU)
        P = ca.SX.sym("P", NE, NE)
        pp = ca.SX.sym("prm_pred", NPRM_PRED)
        pi = ca.SX.sym("prm_imu", NPRM_IMU)
        pg = ca.SX.sym("prm_gps", NPRM_GPS)
        zi = ca.SX.sym("z_imu", NZ_IMU)
        zg = ca.SX.sym("z_gps", NZ_GPS)
        xn, F, qd = _process(model, x, u, pp)
        hi, ri = _h_imu(model, x, u, pi)
        Hi = ca.jacobian(hi, x)
        hg, rg = _h_gps(x, pg, pg[2])
        Hg = ca.jacobian(hg, x)
        obs = _obs(x)
        # building blocks, called with numpy arguments by the filterpy reference filter
        self.fx = ca.Function("ekf_fx", [x, u, pp], [xn, F, qd], ["x", "u", "prm"], ["xn", "F", "qd"])
        self.hx_imu = ca.Function("ekf_hx_imu", [x, u, pi], [hi, Hi, ri], ["x", "u", "prm"], ["z", "H", "rd"])
        self.hx_gps = ca.Function("ekf_hx_gps", [x, pg], [hg, Hg, rg], ["x", "prm"], ["z", "H", "rd"])
        self.obs = ca.Function("ekf_obs", [x], [obs], ["x"], ["y"])
        dz, S2 = _second_order(hi, x, P)
        self.second_imu = ca.Function(
            "ekf_second_imu", [x, u, P, pi], [dz, S2], ["x", "u", "P", "prm"], ["dz", "S2"]
        )  # fmt: skip
        # fused steps
        Pn = _symmetric(ca.mtimes(ca.mtimes(F, P), F.T) + ca.diag(qd))
        self.predict = ca.Function("ekf_predict", [x, P, u, pp], [xn, Pn], ["x", "P", "u", "prm"], ["xn", "Pn"])
        hx_imu, hx_gps = self.hx_imu, self.hx_gps
        second_imu = self.second_imu
        second = (lambda xx, PP: second_imu(xx, u, PP, pi)) if second_order else None
        xi, Pi, yi, nisi = _update(
            x, P, zi, lambda xx: hx_imu(xx, u, pi), IMU_ANGLE_INDEX, imu_iterations, second
        )
        self.update_imu = ca.Function(
            "ekf_update_imu", [x, P, u, zi, pi], [xi, Pi, yi, nisi, ca.substitute(obs, x, xi)],
            ["x", "P", "u", "z", "prm"], ["xp", "Pp", "y", "nis", "obs"],
        )  # fmt: skip
        xg, Pg, yg, nisg = _update(x, P, zg, lambda xx: hx_gps(xx, pg), GPS_ANGLE_INDEX)
        self.update_gps = ca.Function(
            "ekf_update_gps", [x, P, zg, pg], [xg, Pg, yg, nisg, ca.substitute(obs, x, xg)],
            ["x", "P", "z", "prm"], ["xp", "Pp", "y", "nis", "obs"],
        )  # fmt: skip


@lru_cache(maxsize=8)
def functions(model: Model, imu_iterations: int = 1, second_order: bool = False) -> Functions:
    """Cached :class:`Functions` of ``model``."""
    return Functions(model, imu_iterations, second_order)


@lru_cache(maxsize=8)
def fused_steps(
    model: Model, compiled: bool, imu_iterations: int = 1, second_order: bool = False
) -> tuple[ca.Function, ca.Function, ca.Function]:
    """(predict, update_imu, update_gps) of ``model``: SX, or compiled to C (cached on disk and per process).

    Raises
    ------
    CompileError
        If ``compiled`` and no compiler is available or compilation fails.
    """
    fn = functions(model, imu_iterations, second_order)
    steps = [fn.predict, fn.update_imu, fn.update_gps]
    if compiled:
        steps = compile_functions(steps, f"the EKF of {model.aircraft.name}")
    return steps[0], steps[1], steps[2]
