"""Linear MPC on OSQP: sparse QP built once, vector updates and shifted warm starts each step.

Prediction model: the augmented ZOH model of :func:`fwctl.design.linear_common.augment`, i.e. the
selected states ("lon", "lat" or "full") plus integrators of the tracked-output errors (the
offset-free mechanism: integral states in the prediction model, fed each step with the *measured*
error, so that any converged closed loop has zero tracking error, also on the nonlinear plant and
under constant wind). Decision vector, with ``z = (dx_sub, xi)``::

    x = [z_0 ... z_N, du_0 ... du_{N-1}, s_1 ... s_N]

Cost (times 1/2)::

    sum_{k<N} |z_k - z_ss|_Q^2 + |du_k - du_ss|_R^2 + |du_k - du_{k-1}|_Rd^2  +  |z_N - z_ss|_P^2
    + sum_k w_l2 |s_k|^2 + 2 w_l1 1's_k

``Q`` holds the Bryson state weights plus ``Ct' Qy Ct`` (tracking error) and the integral weights,
``P`` is the DARE solution of the same augmented system (so without active constraints and with
``Rd = 0`` the first move equals the LQR law), ``(z_ss, du_ss)`` the steady-state target of the
reference. Constraints: dynamics (equalities), input bounds and input-rate bounds (hard, with
``du_{-1}`` the previously applied input), and soft bounds on bank angle and angle of attack
``lo - s_k <= G z_k <= hi + s_k``, ``s_k >= 0``.

Per step only ``q``, ``l``, ``u`` change (one ``update`` call, affine maps precomputed as dense
matrices) and the solver is warm-started from the previous primal / dual solution shifted by one stage.

Fallback (never raises on a failed solve): if OSQP does not return ``solved`` (or ``solved
inaccurate``, accepted by default: see :class:`OSQPSettings`) -- max-iter, time limit, infeasible,
non-finite -- the controller applies the remainder of the last good plan (shifted by the
number of steps since it was computed, projected onto the current rate / position limits) while it
lasts, then the LQR law of the same augmented model (``du = du_ss - K (z - z_ss)``), saturated.
Every such step is counted in ``stats()["fallbacks"]``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from fwctl.design.linear_common import (
    ActuatorLimits,
    AugmentedModel,
    BrysonWeights,
    ErrorLimits,
    LinearSystemLike,
    augment,
    conditional_integrate,
    state_deviation,
    subsystem,
    tracking_errors,
)
from fwctl.design.lqr import block_law, saturate
from fwctl.model.state import NU, NX, X

FloatArray = NDArray[np.float64]
_SOLVED = 1  # OSQP_SOLVED status value
_SOLVED_INACCURATE = 2  # OSQP_SOLVED_INACCURATE: residuals within 10x eps when max_iter / time limit hit
_INF = 1e30  # OSQP_INFTY: bounds at or beyond it are treated as infinite


@dataclass(frozen=True)
class OSQPSettings:
    """Explicit OSQP settings used by :class:`LinearMPC` (OSQP >= 1.0 names in :meth:`as_kwargs`).

    Attributes
    ----------
    eps_abs, eps_rel : float
        Absolute / relative termination tolerances.
    max_iter : int
        Iteration cap (a solve that hits it triggers the fallback).
    time_limit : float
        Wall-clock cap per solve [s].
    check_termination : int
        Check the termination criteria every this many iterations. OSQP's default 25 hides the
        benefit of warm starting (a warm solve still costs 25 iterations).
    polish : bool
        Solution polishing (exact active set; slower).
    adaptive_rho : bool
        Adapt the ADMM step size.
    adaptive_rho_interval : int
        Iterations between rho updates (fixed, for deterministic iteration counts; 0 = OSQP's
        time-based heuristic).
    rho, sigma, alpha : float
        ADMM parameters.
    scaling : int
        Ruiz equilibration iterations.
    warm_start : bool
        Warm-start each solve from the shifted previous solution (False: cold start from zero).
    bound_margin : float
        The hard input-position and input-rate bounds of the QP are tightened by this amount [rad, -]
        so that the ADMM solution (feasible only to ``~eps``) respects the true limits; any remaining
        violation is removed by an exact projection of the plan. Part of the problem definition (the
        cvxpy twin uses the same margin).
    accept_inaccurate : bool
        Use a ``solved inaccurate`` result (OSQP stopped at ``max_iter`` / ``time_limit`` with residuals
        within 10x the tolerances) instead of falling back; counted in ``stats()["inaccurate"]``. Its
        plan is projected onto the hard limits like any other. False: only ``solved`` is accepted.
    """

    eps_abs: float = 1e-3
    eps_rel: float = 1e-3
    max_iter: int = 400
    time_limit: float = 0.02
    check_termination: int = 5
    polish: bool = False
    adaptive_rho: bool = True
    adaptive_rho_interval: int = 25
    rho: float = 0.3
    sigma: float = 1e-6
    alpha: float = 1.6
    scaling: int = 10
    warm_start: bool = True
    bound_margin: float = 2e-4
    accept_inaccurate: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bound_margin) and self.bound_margin >= 0.0):
            raise ValueError(f"OSQPSettings.bound_margin must be finite and >= 0, got {self.bound_margin}")
        for name in ("eps_abs", "eps_rel", "time_limit", "rho", "sigma"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"OSQPSettings.{name} must be a positive finite number, got {v!r}")
        if not 0.0 < self.alpha < 2.0:
            raise ValueError(f"OSQPSettings.alpha must be in (0, 2), got {self.alpha}")
        for name in ("max_iter", "check_termination"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"OSQPSettings.{name} must be >= 1")
        if self.adaptive_rho_interval < 0 or self.scaling < 0:
            raise ValueError("OSQPSettings.adaptive_rho_interval and scaling must be >= 0")

    def as_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``osqp.OSQP.setup``."""
        return {
            "eps_abs": float(self.eps_abs), "eps_rel": float(self.eps_rel), "max_iter": int(self.max_iter),
            "time_limit": float(self.time_limit), "check_termination": int(self.check_termination),
            "polishing": bool(self.polish), "adaptive_rho": bool(self.adaptive_rho),
            "adaptive_rho_interval": int(self.adaptive_rho_interval), "rho": float(self.rho),
            "sigma": float(self.sigma), "alpha": float(self.alpha), "scaling": int(self.scaling),
            "warm_starting": bool(self.warm_start), "verbose": False,
        }

    def solver_kwargs(self) -> dict[str, Any]:
        """Alias of :meth:`as_kwargs` (settings passed to ``osqp.OSQP.setup``)."""
        return self.as_kwargs()


@dataclass(frozen=True)
class SoftConstraints:
    """Soft (slack-penalized) bounds on bank angle and angle of attack (absolute values).

    Attributes
    ----------
    phi_max : float
        Bank-angle bound ``|phi| <= phi_max`` [rad].
    alpha_min, alpha_max : float
        Angle-of-attack bounds [rad] (uses the model's ``"alpha"`` output row).
    weight_l1 : float
        Linear slack penalty (exact-penalty part) [cost / rad].
    weight_l2 : float
        Quadratic slack penalty [cost / rad^2].
    """

    phi_max: float = math.radians(45.0)
    alpha_min: float = math.radians(-5.0)
    alpha_max: float = math.radians(12.0)
    weight_l1: float = 1.0e3
    weight_l2: float = 1.0e3

    def __post_init__(self) -> None:
        if not self.phi_max > 0.0:
            raise ValueError("SoftConstraints.phi_max must be positive")
        if not self.alpha_min < self.alpha_max:
            raise ValueError("SoftConstraints.alpha_min must be below alpha_max")
        if not (self.weight_l1 >= 0.0 and self.weight_l2 > 0.0):
            raise ValueError("SoftConstraints: weight_l1 must be >= 0 and weight_l2 > 0")


@dataclass(frozen=True)
class MPCSettings:
    """Problem settings shared by the OSQP and cvxpy MPC.

    Attributes
    ----------
    model : {"lon", "lat", "full"}
        Prediction model.
    N : int
        Horizon [samples].
    dt : float
        Sample period [s] (20-50 Hz typical).
    weights : BrysonWeights
        Maximum deviations (state, tracking, integral, input, input rate).
    limits : ActuatorLimits
        Hard input position and rate limits (absolute).
    soft : SoftConstraints
        Soft state / output bounds.
    osqp : OSQPSettings
        Solver settings.
    error_limits : ErrorLimits
        Clip of the measured tracking errors before they enter the reference (bounded manoeuvres on
        large steps, where the linear prediction degrades) and integration zone of the integrators.
    """

    model: str = "full"
    N: int = 30
    dt: float = 0.05
    weights: BrysonWeights = field(default_factory=lambda: BrysonWeights.for_airspeed(62.3866))
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    soft: SoftConstraints = field(default_factory=SoftConstraints)
    osqp: OSQPSettings = field(default_factory=OSQPSettings)
    error_limits: ErrorLimits = field(default_factory=lambda: ErrorLimits(course=math.radians(30.0)))

    def __post_init__(self) -> None:
        if self.model not in ("lon", "lat", "full"):
            raise ValueError(f"MPCSettings.model must be 'lon', 'lat' or 'full', got {self.model!r}")
        if int(self.N) < 1:
            raise ValueError(f"MPCSettings.N must be >= 1, got {self.N}")
        if not self.dt > 0.0:
            raise ValueError(f"MPCSettings.dt must be positive, got {self.dt}")


@dataclass(frozen=True)
class MPCPlan:
    """One MPC solution.

    Attributes
    ----------
    u : ndarray, shape (N, nu)
        Planned input deviations from trim (the first row is applied).
    z : ndarray, shape (N + 1, nz)
        Predicted augmented states (NaN on a fallback step).
    slack : ndarray, shape (N, ns)
        Soft-constraint slacks (NaN on a fallback step).
    fallback : str
        ``"none"``, ``"shifted"`` (previous plan) or ``"lqr"``.
    """

    u: FloatArray
    z: FloatArray
    slack: FloatArray
    fallback: str


@dataclass(frozen=True)
class QPData:
    """The MPC quadratic program ``min 1/2 x'Px + q'x  s.t.  l <= Ax <= u`` and its affine data maps.

    ``q = q0 + Mq @ (r, du_prev)``, ``l = l0 + Ml @ (z0, r, du_prev)``, ``u = u0 + Mu @ (z0, r, du_prev)``.
    """

    P: sp.csc_matrix
    A: sp.csc_matrix
    q0: FloatArray
    Mq: FloatArray
    l0: FloatArray
    u0: FloatArray
    Ml: FloatArray
    Mu: FloatArray
    G: FloatArray
    g_lo: FloatArray
    g_hi: FloatArray
    lo_u: FloatArray
    hi_u: FloatArray
    rate_step: FloatArray
    shift_x: NDArray[np.intp]
    shift_y: NDArray[np.intp]

    @property
    def n(self) -> int:
        return self.P.shape[0]

    @property
    def m(self) -> int:
        return self.A.shape[0]


def soft_rows(lin: LinearSystemLike, aug: AugmentedModel, soft: SoftConstraints
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Soft-constraint rows ``G`` (ns, nz) and deviation bounds (lo, hi) for the subsystem."""
    si = list(aug.sub.states)
    x0 = np.asarray(lin.x0, dtype=float)
    rows, lo, hi = [], [], []
    if int(X.PHI) in si:
        g = np.zeros(aug.nz)
        g[si.index(int(X.PHI))] = 1.0
        rows.append(g)
        lo.append(-soft.phi_max - x0[X.PHI])
        hi.append(soft.phi_max - x0[X.PHI])
    names = tuple(lin.output_names)
    if "alpha" in names:
        c = np.asarray(lin.C, dtype=float)[names.index("alpha")]
        if np.any(c[si]) and not np.any(np.delete(c, si)):
            g = np.zeros(aug.nz)
            g[: aug.nx] = c[si]
            alpha0 = math.atan2(x0[X.W], x0[X.U])
            rows.append(g)
            lo.append(soft.alpha_min - alpha0)
            hi.append(soft.alpha_max - alpha0)
    return np.array(rows).reshape(len(rows), aug.nz), np.array(lo), np.array(hi)


def _stage_shift(start: int, nstage: int, width: int) -> NDArray[np.intp]:
    """Indices that move stage k+1 into stage k (last stage kept) for a block of nstage stages."""
    src = np.minimum(np.arange(nstage) + 1, nstage - 1)
    return (start + src[:, None] * width + np.arange(width)[None, :]).ravel()


def _prune(M: sp.csc_matrix, rel: float = 1e-12) -> sp.csc_matrix:
    """Drop numerically-zero entries (e.g. round-off of the DARE or expm) to keep the KKT factor sparse."""
    M = M.tocsc(copy=True)
    M.data[np.abs(M.data) <= rel * np.abs(M.data).max()] = 0.0
    M.eliminate_zeros()
    M.sort_indices()
    return M


def build_qp(lin: LinearSystemLike, aug: AugmentedModel, settings: MPCSettings) -> QPData:
    """Assemble the sparse MPC QP (see module docstring) and the affine maps of its data vectors."""
    N, nz, nu, nt = int(settings.N), aug.nz, aug.nu, aug.nt
    ui = list(aug.sub.inputs)
    G, g_lo, g_hi = soft_rows(lin, aug, settings.soft)
    ns = G.shape[0]
    nZ, nU, nS = (N + 1) * nz, N * nu, N * ns
    n = nZ + nU + nS
    iz, iu, is_ = 0, nZ, nZ + nU
    Q, R, Rd, Pf = aug.Q, aug.R, aug.Rd, aug.P

    # --- cost
    Pz = sp.block_diag([sp.kron(sp.eye(N), Q), Pf])
    Drate = sp.eye(N) - sp.eye(N, k=-1)  # (u_k - u_{k-1}), with u_{-1} = du_prev moved into q / l / u
    Pu = sp.kron(sp.eye(N), R) + sp.kron(Drate.T @ Drate, Rd)
    Ps = settings.soft.weight_l2 * sp.eye(nS)
    P = _prune(sp.triu(sp.block_diag([Pz, Pu, Ps]), format="csc"))

    # q = q0 + Mq @ [r; du_prev]: z_ss and du_ss are linear in r
    Tz = np.vstack([aug.T[: aug.nx], np.zeros((nt, nt))])  # z_ss = Tz r
    Tu = aug.T[aug.nx:]  # du_ss = Tu r
    q0 = np.zeros(n)
    q0[is_:] = settings.soft.weight_l1
    Mq = np.zeros((n, nt + nu))
    for k in range(N):
        Mq[iz + k * nz: iz + (k + 1) * nz, :nt] = -Q @ Tz
        Mq[iu + k * nu: iu + (k + 1) * nu, :nt] = -R @ Tu
    Mq[iz + N * nz: iz + (N + 1) * nz, :nt] = -Pf @ Tz
    Mq[iu: iu + nu, nt:] = -Rd

    # --- constraints
    Ad, Bd = sp.csc_matrix(aug.Ad), sp.csc_matrix(aug.Bd)
    Sx = sp.kron(sp.eye(N + 1, k=-1), Ad) - sp.eye(nZ)
    Su = sp.kron(sp.vstack([sp.csc_matrix((1, N)), sp.eye(N)]), Bd)
    Aeq = sp.hstack([Sx, Su, sp.csc_matrix((nZ, nS))])
    Ain = sp.hstack([sp.csc_matrix((nU, nZ)), sp.eye(nU), sp.csc_matrix((nU, nS))])
    Arate = sp.hstack([sp.csc_matrix((nU, nZ)), sp.kron(Drate, sp.eye(nu)), sp.csc_matrix((nU, nS))])
    Gz = sp.kron(sp.hstack([sp.csc_matrix((N, 1)), sp.eye(N)]), sp.csc_matrix(G))  # acts on z_1..z_N
    Is = sp.eye(nS)
    Asoft_hi = sp.hstack([Gz, sp.csc_matrix((nS, nU)), -Is])
    Asoft_lo = sp.hstack([Gz, sp.csc_matrix((nS, nU)), Is])
    Aslack = sp.hstack([sp.csc_matrix((nS, nZ + nU)), Is])
    A = _prune(sp.vstack([Aeq, Ain, Arate, Asoft_hi, Asoft_lo, Aslack], format="csc"))
    m = A.shape[0]
    ieq, iin, irate = 0, nZ, nZ + nU
    ish, isl, iss = nZ + 2 * nU, nZ + 2 * nU + nS, nZ + 2 * nU + 2 * nS

    u_min, u_max, rate = settings.limits.arrays()
    lo_u, hi_u = u_min[ui] - aug.u0, u_max[ui] - aug.u0
    rate_step = np.minimum(rate[ui] * settings.dt, _INF)
    mg = settings.osqp.bound_margin
    if np.any(hi_u - lo_u <= 2.0 * mg) or np.any(rate_step <= mg):
        raise ValueError("OSQPSettings.bound_margin is too large for the actuator limits")
    l0, u0v = np.zeros(m), np.zeros(m)
    l0[iin:irate], u0v[iin:irate] = np.tile(lo_u + mg, N), np.tile(hi_u - mg, N)
    l0[irate:ish], u0v[irate:ish] = np.tile(-(rate_step - mg), N), np.tile(rate_step - mg, N)
    l0[ish:isl], u0v[ish:isl] = -_INF, np.tile(g_hi, N)
    l0[isl:iss], u0v[isl:iss] = np.tile(g_lo, N), _INF
    l0[iss:], u0v[iss:] = 0.0, _INF
    # data vector v = [z0 (nz); r (nt); du_prev (nu)]
    nv = nz + nt + nu
    Mb = np.zeros((m, nv))
    Mb[ieq: ieq + nz, :nz] = -np.eye(nz)  # -z_0 = -z_init
    for k in range(N):  # A z_k + B u_k - z_{k+1} = -E r
        Mb[ieq + (k + 1) * nz: ieq + (k + 2) * nz, nz: nz + nt] = -aug.E
    Mb[irate: irate + nu, nz + nt:] = np.eye(nu)  # u_0 - u_prev within +-rate*dt
    Ml, Mu = Mb.copy(), Mb.copy()
    Ml[iss:], Mu[iss:] = 0.0, 0.0

    shift_x = np.concatenate([_stage_shift(iz, N + 1, nz), _stage_shift(iu, N, nu),
                              _stage_shift(is_, N, ns)]).astype(np.intp)
    shift_y = np.concatenate([_stage_shift(ieq, N + 1, nz), _stage_shift(iin, N, nu),
                              _stage_shift(irate, N, nu), _stage_shift(ish, N, ns),
                              _stage_shift(isl, N, ns), _stage_shift(iss, N, ns)]).astype(np.intp)
    return QPData(P=P, A=A, q0=q0, Mq=Mq, l0=l0, u0=u0v, Ml=Ml, Mu=Mu, G=G, g_lo=g_lo, g_hi=g_hi,
                  lo_u=lo_u, hi_u=hi_u, rate_step=rate_step, shift_x=shift_x, shift_y=shift_y)


def project_plan(u_plan: FloatArray, du_prev: FloatArray, lo: FloatArray, hi: FloatArray,
                 step: FloatArray) -> FloatArray:
    """Project a plan (N, nu) onto the position bounds and the rate bounds relative to ``du_prev``.

    Sequential clipping: ``u_k`` is clipped to ``[lo, hi]`` intersected with ``u_{k-1} +- step``
    (non-empty because ``u_{k-1}`` lies in ``[lo, hi]``), so the result satisfies every bound exactly.
    """
    out = np.empty_like(u_plan)
    prev = np.minimum(np.maximum(du_prev, lo), hi)
    for k in range(u_plan.shape[0]):
        prev = np.minimum(np.maximum(u_plan[k], np.maximum(lo, prev - step)), np.minimum(hi, prev + step))
        out[k] = prev
    return out


def plan_violation(u_plan: FloatArray, du_prev: FloatArray, lo: FloatArray, hi: FloatArray,
                   step: FloatArray) -> float:
    """Largest violation of the position / rate bounds by a plan (0 if feasible)."""
    d = u_plan.copy()
    d[0] -= du_prev
    d[1:] -= u_plan[:-1]
    return max(float((u_plan - hi).max()), float((lo - u_plan).max()), float((np.abs(d) - step).max()), 0.0)


class PlanFallback:
    """Shared fallback logic (shifted last good plan, then LQR) of the OSQP and cvxpy MPC."""

    aug: AugmentedModel
    N: int
    lo_u: FloatArray
    hi_u: FloatArray
    rate_step: FloatArray

    def _init_fallback(self) -> None:
        self._good_u: FloatArray | None = None
        self.last_plan: MPCPlan | None = None
        self._age = 0
        self.fallbacks = 0
        self.inaccurate = 0
        self.solves = 0
        self.iters: list[int] = []
        self.solve_times: list[float] = []

    def _finish(self, ok: bool, u_raw: FloatArray, z_raw: FloatArray, s_raw: FloatArray, z0: FloatArray,
                r: FloatArray, du_prev: FloatArray) -> MPCPlan:
        self.last_plan = plan = self._plan(ok, u_raw, z_raw, s_raw, z0, r, du_prev)
        return plan

    def _plan(self, ok: bool, u_raw: FloatArray, z_raw: FloatArray, s_raw: FloatArray, z0: FloatArray,
              r: FloatArray, du_prev: FloatArray) -> MPCPlan:
        self.solves += 1
        if ok:
            u_plan = u_raw
            if plan_violation(u_plan, du_prev, self.lo_u, self.hi_u, self.rate_step) > 0.0:
                u_plan = project_plan(u_plan, du_prev, self.lo_u, self.hi_u, self.rate_step)
            self._good_u, self._age = u_plan, 0
            return MPCPlan(u=u_plan, z=z_raw, slack=s_raw, fallback="none")
        self.fallbacks += 1
        self._age += 1
        nan_z = np.full_like(z_raw, np.nan)
        nan_s = np.full_like(s_raw, np.nan)
        if self._good_u is not None and self._age < self.N:
            rest = self._good_u[self._age:]
            pad = np.repeat(rest[-1:], self._age, axis=0)
            u_plan = project_plan(np.vstack([rest, pad]), du_prev, self.lo_u, self.hi_u, self.rate_step)
            return MPCPlan(u=u_plan, z=nan_z, slack=nan_s, fallback="shifted")
        zss, duss = self.aug.target(r)
        du = duss - self.aug.K @ (z0 - zss)
        u_plan = project_plan(np.repeat(du[None, :], self.N, axis=0), du_prev, self.lo_u, self.hi_u,
                              self.rate_step)
        return MPCPlan(u=u_plan, z=nan_z, slack=nan_s, fallback="lqr")

    def solver_stats(self) -> dict[str, Any]:
        """Counters: fallbacks, accepted inaccurate solves, solves, median / max iterations, median / p99
        solve time [s]."""
        it = np.array(self.iters) if self.iters else np.zeros(1)
        st = np.array(self.solve_times) if self.solve_times else np.zeros(1)
        return {"fallbacks": self.fallbacks, "inaccurate": self.inaccurate, "solves": self.solves,
                "iters_median": float(np.median(it)),
                "iters_max": int(np.max(it)), "solve_time_median_s": float(np.median(st)),
                "solve_time_p99_s": float(np.percentile(st, 99))}


class LinearMPC(PlanFallback):
    """OSQP linear MPC of one subsystem: build once, then :meth:`solve` per step.

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim.
    settings : MPCSettings
        Model, horizon, weights, limits, soft constraints and OSQP settings.

    Attributes
    ----------
    aug : AugmentedModel
        The prediction model (with DARE terminal weight and LQR gain).
    qp : QPData
        The QP matrices and data maps.
    last_info : dict
        ``status``, ``status_val``, ``iter``, ``solve_time`` (OSQP run time [s]), ``wall_time`` [s] of the
        whole :meth:`solve` call, ``fallback`` (bool) and ``fallback_kind``.
    """

    def __init__(self, lin: LinearSystemLike, settings: MPCSettings) -> None:
        self.settings = settings
        self.N = int(settings.N)
        self.aug = augment(lin, settings.dt, subsystem(lin, settings.model), settings.weights)
        self.qp = build_qp(lin, self.aug, settings)
        self.lo_u, self.hi_u, self.rate_step = self.qp.lo_u, self.qp.hi_u, self.qp.rate_step
        qp = self.qp
        nz, nu = self.aug.nz, self.aug.nu
        self._iu = (self.N + 1) * nz
        self._is = self._iu + self.N * nu
        self._v = np.zeros(nz + self.aug.nt + nu)
        self._zN = slice(self.N * nz, (self.N + 1) * nz)  # terminal state in x, terminal dynamics rows in y
        self._uL = slice(self._is - nu, self._is)
        self._yN = self._zN
        # warm-start correction for the gap d between the measured z0 and the previous prediction z_1
        # (e.g. integrators frozen by the anti-windup, model mismatch): z_k += Ad^k d keeps the shifted
        # guess dynamically feasible (inputs unchanged). Measured on the closed-loop transient of the
        # Cessna (full, N=30): median warm iterations 20 -> 5; correcting the inputs with the LQR
        # sensitivity as well was worse (20), correcting the dynamics multipliers made no difference.
        pw = [np.eye(nz)]
        for _ in range(self.N):
            pw.append(self.aug.Ad @ pw[-1])
        self._corr_z = np.vstack(pw)
        a = self.aug
        Acl = a.Ad - a.Bd @ a.K
        pw = [np.eye(nz)]
        for _ in range(self.N):
            pw.append(Acl @ pw[-1])
        self._cl_z = np.vstack(pw)
        self._cl_u = np.vstack([-a.K @ p_ for p_ in pw[: self.N]])
        self._cl_y = np.vstack([a.P @ p_ for p_ in pw])
        self._q = qp.q0.copy()
        self._l = qp.l0.copy()
        self._u = qp.u0.copy()
        self._prob = osqp.OSQP()
        self._prob.setup(qp.P, self._q, qp.A, self._l, self._u, **settings.osqp.as_kwargs())
        raw = getattr(self._prob, "_solver", None)
        self._solver = raw if all(hasattr(raw, a) for a in ("update_data_vec", "warm_start", "solve",
                                                                 "info", "solution")) else None
        self._x_prev: FloatArray | None = None
        self._y_prev: FloatArray | None = None
        self._init_fallback()
        self.last_info: dict[str, Any] = {}

    def update_solver_settings(self, osqp_settings: OSQPSettings) -> None:
        """Change the solver settings that OSQP allows to change after setup (not scaling / adaptive rho).

        Raises
        ------
        ValueError
            If ``scaling``, ``adaptive_rho``, ``adaptive_rho_interval`` or ``bound_margin`` differ (they
            need a new setup: build a new :class:`LinearMPC`).
        """
        old = self.settings.osqp
        for name in ("scaling", "adaptive_rho", "adaptive_rho_interval", "bound_margin"):
            if getattr(old, name) != getattr(osqp_settings, name):
                raise ValueError(f"OSQPSettings.{name} cannot change after setup; build a new LinearMPC")
        kw = osqp_settings.as_kwargs()
        for name in ("scaling", "adaptive_rho", "adaptive_rho_interval", "verbose"):
            kw.pop(name)
        self._prob.update_settings(**kw)
        self.settings = replace(self.settings, osqp=osqp_settings)

    def reset(self) -> None:
        """Forget the warm start, the last good plan and the counters."""
        self._x_prev = None
        self._y_prev = None
        self._init_fallback()
        self.last_info = {}

    def _shifted_guess(self, z0: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Previous primal / dual solution shifted one stage, with a consistent tail and start.

        The last input is repeated, the new terminal state is the successor of the old one under it
        and the new terminal dynamics multiplier is ``P (z_N - z_ss)`` (stationarity of the terminal
        cost). A plain duplicate of the terminal stage leaves a large dual residual on z_N (the
        terminal weight is the largest cost), which costs ~10 extra ADMM iterations. The predicted
        states are then moved by the free response ``Ad^k (z0 - z_1_predicted)``.
        """
        qp, a = self.qp, self.aug
        assert self._x_prev is not None and self._y_prev is not None
        xw = self._x_prev[qp.shift_x]
        yw = self._y_prev[qp.shift_y]
        zss, _ = a.target(r)
        zN_new = a.Ad @ self._x_prev[self._zN] + a.Bd @ xw[self._uL] + a.E @ r
        xw[self._zN] = zN_new
        yw[self._yN] = a.P @ (zN_new - zss)
        xw[: self._iu] += self._corr_z @ (z0 - xw[: a.nz])
        return xw, yw

    def _lqr_guess(self, z0: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """First-solve guess: the unconstrained LQR rollout ``z_k - z_ss = Acl^k (z0 - z_ss)``.

        Dynamics multipliers ``P (z_k - z_ss)``, inputs ``du_ss - K (z_k - z_ss)``, slacks zero with
        their ``s >= 0`` multipliers at ``-w_l1`` (stationarity with inactive soft bounds), other
        inequality multipliers zero.
        """
        zss, duss = self.aug.target(r)
        dz = self._cl_z @ (z0 - zss)
        xw = np.zeros(self.qp.n)
        yw = np.zeros(self.qp.m)
        xw[: self._iu] = dz + np.tile(zss, self.N + 1)
        xw[self._iu: self._is] = self._cl_u @ (z0 - zss) + np.tile(duss, self.N)
        yw[: self._iu] = self._cl_y @ (z0 - zss)
        yw[self.qp.m - (self.qp.n - self._is):] = -self.settings.soft.weight_l1  # s >= 0 active at s = 0
        return xw, yw

    def solve(self, z0: FloatArray, r: FloatArray, du_prev: FloatArray) -> MPCPlan:
        """Solve the MPC problem (or fall back; never raises on a solver failure).

        Parameters
        ----------
        z0 : ndarray, shape (nz,)
            Current augmented state ``(dx_sub, xi)``: state deviation from trim of the subsystem states
            [SI, rad] and integrator states.
        r : ndarray, shape (nt,)
            Reference of the tracked outputs, as deviations of the model outputs from trim.
        du_prev : ndarray, shape (nu,)
            Previously applied input deviation from trim (rate-constraint anchor).

        Returns
        -------
        MPCPlan
        """
        t_start = time.perf_counter()
        nz, nt = self.aug.nz, self.aug.nt
        v = self._v
        v[:nz] = z0
        v[nz: nz + nt] = r
        v[nz + nt:] = du_prev
        if not np.all(np.isfinite(v)):
            raise ValueError("LinearMPC.solve: non-finite state, reference or previous input")
        qp = self.qp
        np.add(qp.q0, qp.Mq @ v[nz:], out=self._q)
        np.add(qp.l0, qp.Ml @ v, out=self._l)
        np.add(qp.u0, qp.Mu @ v, out=self._u)
        solver = self._solver
        warm = self.settings.osqp.warm_start
        if warm:
            xw, yw = self._shifted_guess(z0, r) if self._x_prev is not None else self._lqr_guess(z0, r)
        if solver is not None:  # osqp >= 1.0 extension object: same calls without the wrapper's copies
            solver.update_data_vec(q=self._q, l=self._l, u=self._u)
            if warm:
                solver.warm_start(xw, yw)
            solver.solve()
            info, sol = solver.info, solver.solution
            x, y = sol.x, sol.y
        else:
            prob = self._prob
            prob.update(q=self._q, l=self._l, u=self._u)
            if warm:
                prob.warm_start(x=xw, y=yw)
            res = prob.solve(raise_error=False)
            info, x, y = res.info, res.x, res.y
        status_val = int(info.status_val)
        accepted = status_val == _SOLVED or (status_val == _SOLVED_INACCURATE
                                             and self.settings.osqp.accept_inaccurate)
        ok = accepted and bool(np.isfinite(x).all())
        self.inaccurate += int(ok and status_val == _SOLVED_INACCURATE)
        if ok:
            self._x_prev, self._y_prev = x, y
        self.iters.append(int(info.iter))
        self.solve_times.append(float(info.run_time))
        N, nu = self.N, self.aug.nu
        plan = self._finish(ok, x[self._iu: self._is].reshape(N, nu), x[: self._iu].reshape(N + 1, nz),
                            x[self._is:].reshape(N, -1), z0, r, du_prev)
        self.last_info = {"status": info.status, "status_val": int(info.status_val), "iter": int(info.iter),
                          "solve_time": float(info.run_time), "wall_time": time.perf_counter() - t_start,
                          "fallback": plan.fallback != "none", "fallback_kind": plan.fallback}
        return plan


@dataclass
class _MPCRuntime:
    xi: FloatArray
    xi_aux: FloatArray
    u_prev: FloatArray
    steps: int = 0


class MPCController:
    """MPC as a :class:`~fwctl.design.protocol.Controller` (``name = "mpc"``).

    With ``model = "lon"`` (``"lat"``) the other axis is flown by the LQR of
    :mod:`fwctl.design.lqr`; with ``"full"`` the MPC commands all four inputs.

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim.
    settings : MPCSettings, optional
        Problem and solver settings.
    mpc : object, optional
        A pre-built solver with the :class:`LinearMPC` interface (used by the cvxpy twin).
    """

    name = "mpc"

    def __init__(self, lin: LinearSystemLike, settings: MPCSettings | None = None, mpc: Any = None) -> None:
        self.settings = settings or MPCSettings()
        self.dt = float(self.settings.dt)
        self.mpc = mpc if mpc is not None else LinearMPC(lin, self.settings)
        self.aug: AugmentedModel = self.mpc.aug
        self.x0 = np.asarray(lin.x0, dtype=float).copy()
        self.u0 = np.asarray(lin.u0, dtype=float).copy()
        self.aux: AugmentedModel | None = None
        self.error_limits = ErrorLimits()  # for the LQR of the axis the MPC does not fly (lon / lat)
        if self.settings.model != "full":
            other = "lat" if self.settings.model == "lon" else "lon"
            self.aux = augment(lin, self.dt, subsystem(lin, other), self.settings.weights)
        self._s = self._fresh()

    def _fresh(self) -> _MPCRuntime:
        return _MPCRuntime(xi=np.zeros(self.aug.nt), xi_aux=np.zeros(0 if self.aux is None else self.aux.nt),
                           u_prev=self.u0.copy())

    @property
    def last_info(self) -> dict[str, Any]:
        """Solver information of the last step (see :attr:`LinearMPC.last_info`)."""
        return self.mpc.last_info

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators, warm start and counters; the rate limits start from the trim input."""
        self.mpc.reset()
        self._s = self._fresh()

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        y = np.asarray(y, dtype=float)
        ref = np.asarray(ref, dtype=float)
        if y.shape[0] < NX + 4 or ref.shape[0] < 4:
            raise ValueError(f"y needs the Obs layout (16,) and ref the Ref layout (4,); got {y.shape}, "
                             f"{ref.shape}")
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(ref))):
            raise ValueError("non-finite observation or reference")
        s, a = self._s, self.aug
        dx = state_deviation(y, self.x0)
        ui = list(a.sub.inputs)
        du_prev = s.u_prev[ui] - a.u0
        el = self.settings.error_limits
        e_raw = tracking_errors(y, ref, a.sub.tracked)
        e = el.clip(e_raw, a.sub.tracked)
        dxs = dx[list(a.sub.states)]
        r_model = a.Ct @ dxs + a.Dt @ du_prev - e
        plan = self.mpc.solve(np.concatenate([dxs, s.xi]), r_model, du_prev)
        u_cmd = self.u0.copy()
        u_cmd[ui] = a.u0 + plan.u[0]
        if self.aux is not None:
            ua = list(self.aux.sub.inputs)
            e_aux_raw = tracking_errors(y, ref, self.aux.sub.tracked)
            e_aux = self.error_limits.clip(e_aux_raw, self.aux.sub.tracked)
            u_cmd[ua] = self.aux.u0 + block_law(self.aux, dx, s.xi_aux, e_aux, s.u_prev[ua] - self.aux.u0)
        u, sign = saturate(u_cmd, s.u_prev, self.settings.limits, self.dt)
        # saturation side of the MPC inputs: at (or beyond) a position or rate bound
        lo, hi, rate = self.settings.limits.arrays()
        tol = 2.0 * self.settings.osqp.bound_margin + 1e-6  # the QP bounds are tightened by the margin
        at_hi = u_cmd >= np.minimum(hi, s.u_prev + rate * self.dt) - tol
        at_lo = u_cmd <= np.maximum(lo, s.u_prev - rate * self.dt) + tol
        sign = np.where(sign != 0.0, sign, np.where(at_hi, 1.0, np.where(at_lo, -1.0, 0.0)))
        s.xi = conditional_integrate(s.xi, el.integrable(e_raw, a.sub.tracked), self.dt, a.K[:, a.nx:],
                                     sign[ui])
        if self.aux is not None:
            aux = self.aux
            s.xi_aux = conditional_integrate(s.xi_aux, self.error_limits.integrable(e_aux_raw, aux.sub.tracked),
                                             self.dt, aux.K[:, aux.nx:], sign[list(aux.sub.inputs)])
        s.u_prev = u
        s.steps += 1
        return u.copy()

    def stats(self) -> dict[str, Any]:
        """``{"fallbacks", "solves", "iters_median", "iters_max", "solve_time_median_s", ...}``."""
        out = self.mpc.solver_stats()
        out["steps"] = self._s.steps
        return out


__all__ = ["LinearMPC", "MPCController", "MPCPlan", "MPCSettings", "NU", "OSQPSettings", "QPData",
           "SoftConstraints", "build_qp", "plan_violation", "project_plan", "soft_rows"]
