"""The MPC problem definition: settings, the sparse QP of :mod:`fwctl.design.mpc` and plan projection.

Shared by the OSQP controller (:mod:`fwctl.design.mpc`) and its cvxpy twin
(:mod:`fwctl.design.mpc_cvxpy`), so that both solve the same problem. See :mod:`fwctl.design.mpc` for the
decision vector, cost and constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from fwctl.design.envelope import Envelope
from fwctl.design.linear_common import AugmentedModel, LinearSystemLike
from fwctl.design.linear_settings import ActuatorLimits, BrysonWeights, ErrorLimits
from fwctl.design.servo_model import ServoDynamics
from fwctl.model.state import X

FloatArray = NDArray[np.float64]

_INF = 1e30  # OSQP_INFTY: bounds at or beyond it are treated as infinite
_NO_TIME_LIMIT = 1e10  # OSQP >= 1.0 default time_limit [s]: no limit


@dataclass(frozen=True)
class OSQPSettings:
    """Explicit OSQP settings of :class:`fwctl.design.mpc.LinearMPC` (OSQP >= 1.0 names in :meth:`as_kwargs`).

    Attributes
    ----------
    eps_abs, eps_rel : float
        Absolute / relative termination tolerances (primal and dual residuals).
    max_iter : int
        Iteration cap (a solve that hits it is used if ``solved inaccurate`` and ``accept_inaccurate``,
        else it triggers the fallback). With the defaults the closed-loop solves of the standard
        scenarios need at most ~90 iterations, so the cap only bounds the work of a pathological solve
        (400 iterations ~ 7-11 ms).
    time_limit : float or None
        Wall-clock cap per solve [s]; None (default): no cap, the work is bounded by ``max_iter`` alone.
        A wall-clock cap makes the result depend on the machine's load: on a shared machine the process
        is occasionally descheduled for 20-120 ms (measured: a solve stopped at the cap after 1 ADMM
        iteration), which turns a 0.2 ms solve into a fallback and makes closed-loop runs
        irreproducible. Set it for a hard real-time budget.
    check_termination : int
        Check the termination criteria every this many iterations. OSQP's default 25 hides the
        benefit of warm starting (a warm solve still costs 25 iterations). Warm solves away from a
        reference change converge in 2-4 iterations, so 3 lets most of them stop at 3: on the
        closed-loop transients (full model, N = 30) the median solve took 0.14 / 0.19 ms (Cessna /
        Aerosonde) instead of 0.19 / 0.24 ms with 5, first moves within 2.4e-3 / 3.4e-3 of the exact
        solution (5: 6.6e-3 / 1.7e-3).
    check_dualgap : bool
        Also require the duality gap to be within the tolerances (OSQP >= 1.0 default: True). False
        keeps the classic primal / dual residual criteria. With the gap check, closed-loop solves of
        the standard scenarios took up to 400 iterations (gust rejection; p99 85 on the Cessna)
        instead of at most ~90 (p99 30).
    polish : bool
        Solution polishing (exact active set; slower).
    adaptive_rho : bool
        Adapt the ADMM step size every ``adaptive_rho_interval`` iterations (so only solves longer
        than that can change it). A change refactorizes the KKT matrix (~0.07 ms here) and carries over
        to the following solves; :meth:`~fwctl.design.mpc.LinearMPC.reset` restores ``rho``. Needed for
        hard problems far from the warm start: a 15 deg violation of the soft bank limit takes 140
        iterations with it and ~1000 with the fixed rho = 0.1.
    adaptive_rho_interval : int
        Iterations between rho updates (fixed, for deterministic iteration counts; 0 = OSQP's
        time-based heuristic).
    adaptive_rho_tolerance : float
        Adapt rho only when OSQP's estimate differs from the current value by at least this factor (OSQP's
        default 5). The NMPC takes 2 (:func:`fwctl.design.registry.nmpc_settings`).
    rho : float
        Initial ADMM step size, for OSQP's scaled problem. Measured on the closed-loop transients and
        the standard scenarios of both aircraft (full model, N = 30): 0.07-0.12 are best as a fixed
        value; 0.3 (the previous default) needs 2-3x the iterations in the tail (p99), 0.05 and below
        hit slow solves (125-400 iterations) on the Cessna.
    sigma : float
        ADMM primal regularization.
    alpha : float
        ADMM over-relaxation in (0, 2). 1.4 needed ~20 % fewer iterations than OSQP's 1.6 (and a
        shorter tail) on the same transients; 1.8 twice as many.
    scaling : int
        Ruiz equilibration iterations (0 is much worse: solves hit ``max_iter``; 3-25 give the same
        iterations).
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
    time_limit: float | None = None
    check_termination: int = 3
    check_dualgap: bool = False
    polish: bool = False
    adaptive_rho: bool = True
    adaptive_rho_interval: int = 25
    adaptive_rho_tolerance: float = 5.0
    rho: float = 0.1
    sigma: float = 1e-6
    alpha: float = 1.4
    scaling: int = 10
    warm_start: bool = True
    bound_margin: float = 2e-4
    accept_inaccurate: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bound_margin) and self.bound_margin >= 0.0):
            raise ValueError(f"OSQPSettings.bound_margin must be finite and >= 0, got {self.bound_margin}")
        names = ("eps_abs", "eps_rel", "rho", "sigma") + (() if self.time_limit is None else ("time_limit",))
        for name in names:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"OSQPSettings.{name} must be a positive finite number, got {v!r}")
        if not 0.0 < self.alpha < 2.0:
            raise ValueError(f"OSQPSettings.alpha must be in (0, 2), got {self.alpha}")
        for name in ("max_iter", "check_termination"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"OSQPSettings.{name} must be >= 1")
        if not (math.isfinite(self.adaptive_rho_tolerance) and self.adaptive_rho_tolerance >= 1.0):
            raise ValueError(f"OSQPSettings.adaptive_rho_tolerance must be >= 1, got {self.adaptive_rho_tolerance}")
        if self.adaptive_rho_interval < 0 or self.scaling < 0:
            raise ValueError("OSQPSettings.adaptive_rho_interval and scaling must be >= 0")

    def as_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``osqp.OSQP.setup``."""
        return {
            "eps_abs": float(self.eps_abs), "eps_rel": float(self.eps_rel), "max_iter": int(self.max_iter),
            "time_limit": _NO_TIME_LIMIT if self.time_limit is None else float(self.time_limit),
            "check_termination": int(self.check_termination), "check_dualgap": bool(self.check_dualgap),
            "polishing": bool(self.polish), "adaptive_rho": bool(self.adaptive_rho),
            "adaptive_rho_interval": int(self.adaptive_rho_interval),
            "adaptive_rho_tolerance": float(self.adaptive_rho_tolerance), "rho": float(self.rho),
            "sigma": float(self.sigma), "alpha": float(self.alpha), "scaling": int(self.scaling),
            "warm_starting": bool(self.warm_start), "verbose": False,
        }

    def solver_kwargs(self) -> dict[str, Any]:
        """Alias of :meth:`as_kwargs` (settings passed to ``osqp.OSQP.setup``)."""
        return self.as_kwargs()


@dataclass(frozen=True)
class SoftConstraints:
    """Soft (slack-penalized) bounds on bank angle and angle of attack (absolute values).

    The bounds have no default: they are the aircraft's envelope (:meth:`from_envelope`). The exact (l1)
    penalty makes the slack zero whenever the hard-bounded problem is feasible and the penalty exceeds the
    constraint's multiplier, so the bounds act as hard ones in practice (in the envelope tests of every
    scenario, calm, in crosswind and in light turbulence, the bank stays within 1 deg of ``phi_max``).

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

    phi_max: float
    alpha_min: float
    alpha_max: float
    weight_l1: float = 1.0e3
    weight_l2: float = 1.0e3

    def __post_init__(self) -> None:
        if not self.phi_max > 0.0:
            raise ValueError("SoftConstraints.phi_max must be positive")
        if not self.alpha_min < self.alpha_max:
            raise ValueError("SoftConstraints.alpha_min must be below alpha_max")
        if not (self.weight_l1 >= 0.0 and self.weight_l2 > 0.0):
            raise ValueError("SoftConstraints: weight_l1 must be >= 0 and weight_l2 > 0")

    @classmethod
    def from_envelope(cls, env: Envelope, phi_backoff: float = math.radians(1.0), **weights: float
                      ) -> SoftConstraints:
        """The envelope's bank limit and alpha band, with the default (or given) slack weights.

        ``phi_backoff`` [rad] tightens the bank bound for the linear prediction's error on the nonlinear
        plant (constraint back-off): without it the Aerosonde's climbing turn in a 5 m/s crosswind reached
        46.1 deg against its 45 deg limit.
        """
        if not 0.0 <= phi_backoff < env.phi_max:
            raise ValueError(f"phi_backoff must be in [0, phi_max), got {phi_backoff!r}")
        return cls(phi_max=env.phi_max - phi_backoff, alpha_min=env.alpha_min, alpha_max=env.alpha_max, **weights)


#: The QP backends of the linear MPC (:attr:`MPCSettings.qp_solver`).
QP_SOLVERS: tuple[str, ...] = ("osqp", "daqp")


@dataclass(frozen=True)
class MPCSettings:
    """Problem settings shared by the OSQP and cvxpy MPC.

    Attributes
    ----------
    model : {"lon", "lat", "full", "attitude"}
        Prediction model (``"attitude"``: the attitude-command model under TECS,
        :func:`fwctl.design.linear_common.attitude_subsystem`: pitch, course and sideslip tracked, the throttle
        passed through).
    N : int
        Horizon [samples].
    dt : float
        Sample period [s] (20-50 Hz typical).
    weights : BrysonWeights
        Maximum deviations (state, tracking, integral, input, input rate); required (keyword), e.g.
        ``BrysonWeights.for_airspeed(Va_trim)``.
    limits : ActuatorLimits
        Hard input position and rate limits (absolute); required (keyword), the envelope's actuators.
    soft : SoftConstraints
        Soft state / output bounds; required (keyword), ``SoftConstraints.from_envelope(env)``.
    osqp : OSQPSettings
        Settings of the OSQP solver (``qp_solver = "osqp"``; the bound margin also tightens DAQP's bounds: the
        same problem).
    qp_solver : {"osqp", "daqp"}
        QP backend: ``"osqp"`` the sparse QP by OSQP (ADMM, warm-started with the shifted previous solution),
        ``"daqp"`` the condensed QP (states eliminated, :mod:`fwctl.design.mpc_condensed`) by DAQP (dual
        active-set, warm-started with its working set). DAQP solves to its primal tolerance (first moves within
        1e-6 of a 1e-10 reference on the recorded constrained steps, where OSQP at eps 1e-3 is off by up to
        5e-2 rad); its dense Hessian grows as ``(N (nu + ns))^2``: beyond
        :data:`fwctl.design.mpc.DAQP_MAX_VARIABLES` condensed variables (N > 100 for the full model) the MPC
        keeps the sparse OSQP path (``LinearMPC.qp_backend`` says which one solves).
    error_limits : ErrorLimits
        Clip of the measured tracking errors before they enter the reference (bounded manoeuvres on
        large steps, where the linear prediction degrades) and integration zone of the integrators.
        Default: 10 m, 15 deg, 5 m/s. A 30 deg course clip turned faster on the nonlinear Aerosonde
        (settling 9 s instead of 12 s) but overshot more on the Cessna (11 % instead of 3 %) and its
        solves after a course step took up to 150 ADMM iterations instead of ~50-100.
    delay_compensation : bool
        The command computed at a sample acts from the next sample on (one sample of computation delay,
        ``compute_delay`` of :func:`fwctl.sim.harness.run`): predict (with the augmented linear model) from the state
        one sample ahead under the command already issued, so that the plan's first input is the one that
        acts next. Set by the comparison from its own ``compute_delay`` (:mod:`fwctl.studies.compare`);
        default off (no delay).
    servo : ServoDynamics, optional
        The servos of the aircraft (:func:`fwctl.design.servo_model.servo_dynamics`): the prediction model has
        their states, which the controller predicts from the commands that act (it cannot measure them).
    """

    model: str = "full"
    N: int = 30
    dt: float = 0.05
    weights: BrysonWeights = field(kw_only=True)
    limits: ActuatorLimits = field(kw_only=True)
    soft: SoftConstraints = field(kw_only=True)
    osqp: OSQPSettings = field(default_factory=OSQPSettings)
    error_limits: ErrorLimits = field(default_factory=lambda: ErrorLimits(course=math.radians(15.0)))
    delay_compensation: bool = False
    qp_solver: str = "daqp"
    servo: ServoDynamics | None = None

    def __post_init__(self) -> None:
        if self.model not in ("lon", "lat", "full", "attitude"):
            raise ValueError(f"MPCSettings.model must be 'lon', 'lat', 'full' or 'attitude', got {self.model!r}")
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"MPCSettings.qp_solver must be one of {', '.join(QP_SOLVERS)}, got {self.qp_solver!r}")
        if int(self.N) < 1:
            raise ValueError(f"MPCSettings.N must be >= 1, got {self.N}")
        if not self.dt > 0.0:
            raise ValueError(f"MPCSettings.dt must be positive, got {self.dt}")
        for name, cls in (("weights", BrysonWeights), ("limits", ActuatorLimits), ("soft", SoftConstraints)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"MPCSettings.{name} must be a {cls.__name__}, got {getattr(self, name)!r}")

    @classmethod
    def from_envelope(cls, env: Envelope, weights: BrysonWeights, **kw: Any) -> MPCSettings:
        """Settings whose hard and soft limits are the envelope's (actuators, bank, alpha band)."""
        return cls(weights=weights, limits=env.actuators, soft=SoftConstraints.from_envelope(env), **kw)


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
            g[: aug.nm] = c[si]
            y0 = getattr(lin, "y0", None)  # trim outputs (air-relative alpha, also in a steady wind)
            alpha0 = float(y0[names.index("alpha")]) if y0 is not None else math.atan2(x0[X.W], x0[X.U])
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
    if aug.ni:  # with servo states the first move barely reaches z_1: its soft bounds off (fwctl.design.mpc)
        u0v[ish : ish + ns], l0[isl : isl + ns] = _INF, -_INF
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


def first_move_gain(aug: AugmentedModel, N: int) -> FloatArray:
    """Gain of the MPC's unconstrained first move, input-rate weight ``Rd`` included.

    The unconstrained MPC problem (see :mod:`fwctl.design.mpc`) is a finite-horizon LQR problem in the
    extended state ``w = (z - z_ss, du_prev - du_ss)`` with input ``v = du - du_ss``::

        w+ = [[Ad, 0], [0, 0]] w + [Bd; I] v
        stage cost  |z|_Q^2 + |v|_R^2 + |v - du_prev|_Rd^2,  terminal cost  |z_N|_P^2

    i.e. state weight ``blkdiag(Q, Rd)``, input weight ``R + Rd`` and cross weight ``[0; -Rd]``. The
    backward Riccati recursion over the ``N`` stages from the terminal weight ``blkdiag(P, 0)`` gives the
    first-stage gain ``K0``: ``du_0 = du_ss - K0 [z - z_ss; du_prev - du_ss]`` is the MPC's first move
    whenever no constraint is active. With ``Rd = 0`` it reduces to the LQR gain ``[K, 0]`` of
    :func:`~fwctl.design.linear_common.augment` (``P`` is the fixed point of the recursion); with the
    default rate weights it differs from it (and from the infinite-horizon LQR with ``Rd``, which does
    not see the terminal weight) by far more than the solver tolerance.

    Parameters
    ----------
    aug : AugmentedModel
        The MPC's prediction model and weights.
    N : int
        Horizon [samples].

    Returns
    -------
    ndarray, shape (nu, nz + nu)
    """
    nz, nu = aug.nz, aug.nu
    A = np.zeros((nz + nu, nz + nu))
    A[:nz, :nz] = aug.Ad
    B = np.vstack([aug.Bd, np.eye(nu)])
    Qw = np.zeros((nz + nu, nz + nu))
    Qw[:nz, :nz], Qw[nz:, nz:] = aug.Q, aug.Rd
    Nw = np.vstack([np.zeros((nz, nu)), -aug.Rd])
    Rw = aug.R + aug.Rd
    Pk = np.zeros((nz + nu, nz + nu))
    Pk[:nz, :nz] = aug.P
    K = np.zeros((nu, nz + nu))
    for _ in range(int(N)):
        BtP = B.T @ Pk
        K = np.linalg.solve(Rw + BtP @ B, BtP @ A + Nw.T)
        Pk = Qw + A.T @ Pk @ A - (A.T @ Pk @ B + Nw) @ K
        Pk = 0.5 * (Pk + Pk.T)
    return K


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


__all__ = ["QP_SOLVERS", "MPCPlan", "MPCSettings", "OSQPSettings", "QPData", "SoftConstraints", "build_qp",
           "first_move_gain", "plan_violation", "project_plan", "soft_rows"]
