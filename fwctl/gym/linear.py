"""Attitude-level LQR and MPC (OSQP) for the fixed-wing-gym protocol, designed on one linearization.

The design model is the aircraft linearized at a wings-level trim (:func:`fwctl.model.linearize.linearize`)
restricted to the states that matter at attitude level, dx = (u, v, w, phi, theta, p, q, r) (position and
heading enter nothing in calm air at constant density), with the inputs (elevator, aileron, throttle)
and the tracked outputs (roll, pitch, airspeed), discretized exactly (zero-order hold) and augmented with
the integrals of the three tracking errors, z = (dx, xi), xi+ = xi + dt (y_t - r). The model's (u, v, w) are
the air-relative body velocity (in the calm air of the linearization the same as the ground-relative one):
in the wind sets the controllers take them from the observed airspeed, alpha and beta,
(Va cos(alpha) cos(beta), Va sin(beta), Va sin(alpha) cos(beta)), not from the body velocity, which
differs from them by the wind (up to 23 m/s). Weights follow
Bryson's rule (:class:`AttitudeWeights`). The steady state (dx_ss, du_ss) of a target r is the linear
model's, so that both controllers regulate z - z_ss, du - du_ss:

``lqr``
    du = du_ss - K (z - z_ss), K the discrete LQR gain, inputs clipped to their limits, conditional
    integration (:func:`fwctl.design.linear_common.conditional_integrate`) against windup.
``mpc``
    The same cost over a horizon of N steps with the Riccati matrix P as terminal weight, the input limits
    and, for elevons, the limits of each elevon (surface_min <= delta_e -+ delta_a <= surface_max) as hard
    constraints; a sparse QP built once and solved by OSQP with warm starts (only l and u change per
    solve), re-solved every ``dt_mpc`` and held in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import control
import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from fwctl.design.linear_common import c2d_zoh, conditional_integrate
from fwctl.model.linearize import linearize
from fwctl.model.params import Aircraft
from fwctl.model.state import Ctrl, Obs, X
from fwctl.model.trim import TrimPoint

__all__ = ["AttitudeDesign", "AttitudeLQR", "AttitudeMPC", "AttitudeWeights", "design_attitude"]

FloatArray = NDArray[np.float64]
STATES = (X.U, X.V, X.W, X.PHI, X.THETA, X.P, X.Q, X.R)
INPUTS = (Ctrl.ELEVATOR, Ctrl.AILERON, Ctrl.THROTTLE)
TRACKED = ("roll", "pitch", "Va")
_RHO = 0.1  #: OSQP's initial ADMM step (its default), restored at every reset


@dataclass(frozen=True)
class AttitudeWeights:
    """Maximum acceptable deviations (Bryson: weight 1 / max^2) of the attitude-level designs.

    Attributes
    ----------
    u, v, w : float
        Body velocity deviations [m/s].
    p, q, r : float
        Body rate deviations [rad/s].
    roll, pitch, Va : float
        Tracking errors [rad, rad, m/s].
    roll_int, pitch_int, Va_int : float
        Their integrals [rad s, rad s, m].
    delta_e, delta_a, delta_t : float
        Input deviations [rad, rad, -].
    """

    u: float = 4.0
    v: float = 2.0
    w: float = 2.0
    p: float = 1.5
    q: float = 1.0
    r: float = 1.0
    roll: float = 0.15
    pitch: float = 0.1
    Va: float = 1.5
    roll_int: float = 0.3
    pitch_int: float = 0.2
    Va_int: float = 3.0
    delta_e: float = 0.2
    delta_a: float = 0.2
    delta_t: float = 0.3

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int | float) or math.isnan(v) or v <= 0:
                raise ValueError(f"AttitudeWeights.{f.name} must be a positive number or inf, got {v!r}")

    @staticmethod
    def _w(dev: float) -> float:
        return 0.0 if math.isinf(dev) else 1.0 / dev**2


@dataclass(frozen=True)
class AttitudeDesign:
    """A discrete augmented attitude model with its LQR solution (from :func:`design_attitude`).

    Attributes
    ----------
    dt : float
        Sample period [s].
    Ad, Bd : ndarray, shapes (11, 11), (11, 3)
        Augmented discrete model of z = (dx (8), xi (3)) and du (3).
    Ct : ndarray, shape (3, 8)
        Tracked outputs (roll, pitch, Va) of dx.
    Q, R, P, K : ndarray
        Weights, Riccati solution and LQR gain (du = -K z about the target).
    T : ndarray, shape (11, 3)
        Steady state (dx_ss, du_ss) = T r of a target deviation r.
    x0, u0 : ndarray, shapes (8,), (3,)
        Trim states and inputs.
    y0 : ndarray, shape (3,)
        Trim roll, pitch [rad] and airspeed [m/s].
    u_min, u_max : ndarray, shape (3,)
        Absolute input limits.
    elevon : tuple of 2 float or None
        Elevon position limits [rad] if the aircraft has elevons.
    weights : AttitudeWeights
        The weights.
    """

    dt: float
    Ad: FloatArray
    Bd: FloatArray
    Ct: FloatArray
    Q: FloatArray
    R: FloatArray
    P: FloatArray
    K: FloatArray
    T: FloatArray
    x0: FloatArray
    u0: FloatArray
    y0: FloatArray
    u_min: FloatArray
    u_max: FloatArray
    elevon: tuple[float, float] | None
    weights: AttitudeWeights = field(default_factory=AttitudeWeights)

    @property
    def nx(self) -> int:
        """Number of model states (8)."""
        return len(STATES)

    def target(self, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(z_ss (11,), du_ss (3,)) of a target deviation r = (roll, pitch, Va) - trim."""
        xu = self.T @ r
        return np.concatenate([xu[: self.nx], np.zeros(3)]), xu[self.nx :]


def design_attitude(ac: Aircraft, tp: TrimPoint, dt: float = 0.01,
                    weights: AttitudeWeights = AttitudeWeights()) -> AttitudeDesign:  # fmt: skip
    """Linearize at ``tp``, discretize at ``dt`` [s], augment with integrators and solve the DARE.

    Raises
    ------
    ValueError
        If the targets cannot be held in steady state or the Riccati equation has no stabilizing solution.
    """
    if not dt > 0:
        raise ValueError(f"dt must be > 0 s, got {dt}")
    lin = linearize(ac, tp)
    si, ui = np.array(STATES), np.array(INPUTS)
    A, B = lin.A[np.ix_(si, si)], lin.B[np.ix_(si, ui)]
    Ad, Bd = c2d_zoh(A, B, dt)
    iva = lin.output_names.index("va")
    Ct = np.vstack([np.eye(12)[X.PHI], np.eye(12)[X.THETA], lin.C[iva]])[:, si]
    nx, nt, nu = len(si), 3, len(ui)
    Aa = np.block([[Ad, np.zeros((nx, nt))], [dt * Ct, np.eye(nt)]])
    Ba = np.vstack([Bd, np.zeros((nt, nu))])
    wt = weights
    W = AttitudeWeights._w
    Qx = np.diag([W(wt.u), W(wt.v), W(wt.w), 0.0, 0.0, W(wt.p), W(wt.q), W(wt.r)])
    Qx += Ct.T @ np.diag([W(wt.roll), W(wt.pitch), W(wt.Va)]) @ Ct
    Q = np.zeros((nx + nt, nx + nt))
    Q[:nx, :nx] = Qx
    Q[nx:, nx:] = np.diag([W(wt.roll_int), W(wt.pitch_int), W(wt.Va_int)])
    R = np.diag([W(wt.delta_e), W(wt.delta_a), W(wt.delta_t)])
    M = np.block([[Ad - np.eye(nx), Bd], [Ct, np.zeros((nt, nu))]])
    rhs = np.vstack([np.zeros((nx, nt)), np.eye(nt)])
    T, *_ = np.linalg.lstsq(M, rhs, rcond=None)
    if not np.allclose(M @ T, rhs, atol=1e-8):
        raise ValueError(f"{ac.name}: roll, pitch and airspeed cannot be held independently in steady state")
    try:
        K, P, _ = control.dlqr(Aa, Ba, Q, R)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ValueError(f"{ac.name}: the discrete Riccati equation has no stabilizing solution ({exc})") from exc
    act = ac.actuators
    elevon = (act.surface_min, act.surface_max) if act is not None and act.mixing == "elevon" else None
    y0 = np.array([tp.x[X.PHI], tp.x[X.THETA], tp.Va])
    return AttitudeDesign(dt=float(dt), Ad=Aa, Bd=Ba, Ct=Ct, Q=Q, R=R, P=np.asarray(P), K=np.asarray(K), T=T,
                          x0=tp.x[si].copy(), u0=tp.u[ui].copy(), y0=y0, u_min=ac.limits.u_min[ui],
                          u_max=ac.limits.u_max[ui], elevon=elevon, weights=weights)  # fmt: skip


def _errors(y: FloatArray, ref: FloatArray) -> FloatArray:
    """Tracking errors y_t - r: roll (wrapped to (-pi, pi]), pitch [rad], airspeed [m/s]."""
    e_phi = math.remainder(float(y[Obs.PHI]) - float(ref[0]), 2.0 * math.pi)
    return np.array([e_phi, float(y[Obs.THETA]) - float(ref[1]), float(y[Obs.VA]) - float(ref[2])])


def _to_full(du: FloatArray, rudder: float = 0.0) -> FloatArray:
    return np.array([du[0], du[1], rudder, du[2]])


@dataclass(slots=True)
class _LinState:
    xi: FloatArray = field(default_factory=lambda: np.zeros(3))
    k: int = 0
    u: FloatArray = field(default_factory=lambda: np.zeros(4))


class AttitudeLQR:
    """Discrete LQR with integral action tracking roll, pitch and airspeed (module docstring).

    Parameters
    ----------
    design : AttitudeDesign
        From :func:`design_attitude` (its ``dt`` must equal the controller's).
    dt : float
        Sample period [s].
    """

    kind = "attitude"  #: follows roll / pitch / airspeed targets (fwctl gym), not altitude / course

    def __init__(self, design: AttitudeDesign, dt: float = 0.01) -> None:
        if abs(design.dt - dt) > 1e-12:
            raise ValueError(f"the LQR was designed at dt = {design.dt} s, not {dt} s")
        self.design, self.dt, self.name = design, float(dt), "lqr"
        self._s = _LinState()

    def reset(self, t0: float = 0.0) -> None:
        """Zero the integrators."""
        self._s = _LinState()

    def _state(self, y: FloatArray, ref: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        d = self.design
        y = np.asarray(y, dtype=float)
        dx = y[list(STATES)] - d.x0
        va, ca_, sa = float(y[Obs.VA]), math.cos(float(y[Obs.ALPHA])), math.sin(float(y[Obs.ALPHA]))
        cb, sb = math.cos(float(y[Obs.BETA])), math.sin(float(y[Obs.BETA]))
        dx[:3] = np.array([va * ca_ * cb, va * sb, va * sa * cb]) - d.x0[:3]  # air-relative (module docstring)
        dx[3] = math.remainder(dx[3], 2.0 * math.pi)
        r = np.array([math.remainder(float(ref[0]) - d.y0[0], 2.0 * math.pi), ref[1] - d.y0[1], ref[2] - d.y0[2]])
        return dx, r, _errors(y, ref)

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Command (Ctrl layout) for observation y (Obs layout) and target ref = (roll, pitch, Va)."""
        d, s = self.design, self._s
        dx, r, e = self._state(y, ref)
        z_ss, du_ss = d.target(r)
        z = np.concatenate([dx, s.xi])
        u = d.u0 + du_ss - d.K @ (z - z_ss)
        uc = np.clip(u, d.u_min, d.u_max)
        sat = np.sign(u - uc)
        s.xi = conditional_integrate(s.xi, e, self.dt, d.K[:, d.nx :], sat)
        return _to_full(uc)

    def stats(self) -> dict[str, Any]:
        """No counters."""
        return {}


class AttitudeMPC(AttitudeLQR):
    """OSQP MPC on the attitude design (module docstring); re-solved every ``dt_mpc``, held in between.

    Parameters
    ----------
    design : AttitudeDesign
        Prediction model (its ``dt`` is the MPC sample period ``dt_mpc``).
    N : int
        Horizon [samples].
    dt : float
        Protocol step [s] at which :meth:`step` is called (``design.dt`` must be a whole multiple).
    """

    def __init__(self, design: AttitudeDesign, N: int = 25, dt: float = 0.01) -> None:
        ratio = design.dt / dt
        if int(N) < 1 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"need N >= 1 and a design dt ({design.dt} s) that is a multiple of dt ({dt} s)")
        self.design, self.dt, self.name = design, float(dt), "mpc"
        self.N, self._every = int(N), int(round(ratio))
        self._s = _LinState()
        self._build()
        self.fallbacks = 0
        self.solves = 0
        self.last_info: dict[str, Any] = {}

    def _build(self) -> None:
        d, N = self.design, self.N
        nz, nu = d.Ad.shape[0], d.Bd.shape[1]
        self._nz, self._nu = nz, nu
        Pq = sp.block_diag([sp.kron(sp.eye(N), sp.csc_matrix(d.Q)), sp.csc_matrix(d.P),
                            sp.kron(sp.eye(N), sp.csc_matrix(d.R))], format="csc")  # fmt: skip
        # dynamics: -w_0 = -w_meas; w_{k+1} - Ad w_k - Bd v_k = 0
        Ax = sp.kron(sp.eye(N + 1), -sp.eye(nz)) + sp.kron(sp.eye(N + 1, k=-1), sp.csc_matrix(d.Ad))
        Bu = sp.kron(sp.vstack([sp.csc_matrix((1, N)), sp.eye(N)]), sp.csc_matrix(d.Bd))
        Aeq = sp.hstack([Ax, Bu])
        rows = [np.eye(nu)]
        if d.elevon is not None:  # each elevon: delta_e - delta_a (right), delta_e + delta_a (left)
            rows.append(np.array([[1.0, -1.0, 0.0], [1.0, 1.0, 0.0]]))
        G = np.vstack(rows)
        self._G = G
        Aineq = sp.hstack([sp.csc_matrix((N * G.shape[0], (N + 1) * nz)), sp.kron(sp.eye(N), sp.csc_matrix(G))])
        A = sp.vstack([Aeq, Aineq], format="csc")
        self._neq = (N + 1) * nz
        n = A.shape[0]
        self._nvar = A.shape[1]
        self._l, self._u = np.zeros(n), np.zeros(n)
        self._prob = osqp.OSQP()
        self._prob.setup(Pq, np.zeros(Pq.shape[0]), A, self._l, self._u, verbose=False, rho=_RHO, eps_abs=1e-5,
                         eps_rel=1e-5, max_iter=4000, polishing=False, warm_starting=True)  # fmt: skip

    def reset(self, t0: float = 0.0) -> None:
        """Zero the integrators and the hold, cold-start the solver (episodes do not depend on their order);
        the factorized QP is kept."""
        self._s = _LinState()
        self._prob.update_settings(rho=_RHO)  # OSQP keeps an adapted rho across solves: restore the set one
        self._prob.warm_start(x=np.zeros(self._nvar), y=np.zeros(self._l.size))

    def _bounds(self, du_ss: FloatArray) -> tuple[FloatArray, FloatArray]:
        d = self.design
        ulo, uhi = d.u_min - d.u0 - du_ss, d.u_max - d.u0 - du_ss
        lo, hi = [ulo], [uhi]
        if d.elevon is not None:
            base = self._G[3:] @ (d.u0 + du_ss)
            lo.append(d.elevon[0] - base)
            hi.append(d.elevon[1] - base)
        return np.concatenate(lo), np.concatenate(hi)

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Command (Ctrl layout); a new plan every ``dt_mpc``, the last command held in between."""
        s = self._s
        if s.k % self._every:
            s.k += 1
            return s.u.copy()
        s.k += 1
        d, N, nz = self.design, self.N, self._nz
        dx, r, e = self._state(y, ref)
        z_ss, du_ss = d.target(r)
        w0 = np.concatenate([dx, s.xi]) - z_ss
        lo, hi = self._bounds(du_ss)
        self._l[:nz], self._u[:nz] = -w0, -w0
        self._l[self._neq :], self._u[self._neq :] = np.tile(lo, N), np.tile(hi, N)
        self._prob.update(l=self._l, u=self._u)
        res = self._prob.solve(raise_error=False)
        self.solves += 1
        ok = res.info.status in ("solved", "solved inaccurate") and res.x is not None and np.all(np.isfinite(res.x))
        self.last_info = {"status": res.info.status, "iter": res.info.iter}
        if ok:
            v0 = res.x[(N + 1) * nz : (N + 1) * nz + self._nu]
            u = d.u0 + du_ss + v0
        else:  # fall back on the LQR law
            self.fallbacks += 1
            u = d.u0 + du_ss - d.K @ w0
        uc = np.clip(u, d.u_min, d.u_max)
        s.xi = conditional_integrate(s.xi, e, d.dt, d.K[:, d.nx :], np.sign(u - uc))
        s.u = _to_full(uc)
        return s.u.copy()

    def stats(self) -> dict[str, Any]:
        """``solves`` and ``fallbacks`` (solves that fell back on the LQR law)."""
        return {"solves": self.solves, "fallbacks": self.fallbacks}
