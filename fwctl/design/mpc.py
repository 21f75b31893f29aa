"""Linear MPC: the QP built once, its data vectors updated and the solver warm-started each step.

Two QP backends (:attr:`~fwctl.design.mpc_qp.MPCSettings.qp_solver`): ``"daqp"`` (the default) the condensed QP
(states eliminated, :mod:`fwctl.design.mpc_condensed`) by DAQP, a dual active-set solver warm-started with its
working set, exact to its primal tolerance; ``"osqp"`` the sparse QP below by OSQP (ADMM) with shifted warm
starts, for long horizons where the condensed Hessian grows too large. Chosen by measurement
(``fwctl bench --sections mpc_backends``): on recorded QPs of the full model at N = 30 DAQP took 0.3-0.6x OSQP's
time and its first moves were within 1.2e-5 of a 1e-10 reference, OSQP's (eps 1e-3) up to 5.4e-2 rad off.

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
``lo - s_k <= G z_k <= hi + s_k``, ``s_k >= 0`` (k = 1 .. N; from k = 2 on when the model has servo states,
:mod:`fwctl.design.servo_model`).

With servo states the prediction model's inputs are the servo commands and the controller predicts the servo
states from the commands that act (``MPCController``: the observation has no servo position). The first move
then reaches the bank of ``z_1`` only through the servo and the roll dynamics (a third-order lag over one
sample): the exact l1 penalty of a soft bound at ``z_1``, which the move can barely change, made the QP switch
the bound's activity every sample on the Cessna's climbing turn at its bank limit (aileron pulses of 1.3 deg
every 0.35 s, iterations median 6 instead of 1, a closed loop sensitive to round-off); without the ``z_1`` bound
the command holds still at the limit and the bank stays within 0.1 deg of the back-off.

Per step only ``q``, ``l``, ``u`` change (one ``update`` call; their affine maps precomputed as one dense
matrix) and the solver is warm-started from the previous primal / dual solution shifted by one stage.

Solver settings (:class:`OSQPSettings`) were chosen on the closed-loop transients and the standard
scenarios of both aircraft: initial rho 0.1 with a fixed adaptation interval, over-relaxation 1.4, no
duality-gap termination check, termination checked every 3 iterations, no wall-clock cap. Against the
former rho 0.3 / alpha 1.6 / duality-gap check / every 5 iterations this cut the p99 solve time on the
bench transients (full model, N = 30) from 1.3 to 0.5 ms (Cessna) and 0.74 to 0.5 ms (Aerosonde), the
median from 0.19 to 0.15 ms and 0.26 to 0.19 ms, and the longest closed-loop solves of the standard
scenarios from 255-260 ADMM iterations to 27-69. The solver tolerance is unchanged (1e-3); the
duality-gap check had made most solves more accurate than it (median first-move error 2e-5 against
1e-3 now, on the Cessna transient) at the price of those long solves.

Fallback (never raises on a failed solve): if OSQP does not return ``solved`` (or ``solved
inaccurate``, accepted by default: see :class:`OSQPSettings`) -- max-iter, time limit (if set),
infeasible, non-finite -- the controller applies the remainder of the last good plan (shifted by the
number of steps since it was computed, projected onto the current rate / position limits) while it
lasts, then the linear law of the same problem, i.e. the MPC's own unconstrained first move
(``du = du_ss - K0 [z - z_ss; du_prev - du_ss]``, :func:`~fwctl.design.mpc_qp.first_move_gain`, input-rate
weight ``Rd`` and terminal weight included), projected onto the limits. Every such step is counted in
``stats()["fallbacks"]``. (The plain LQR gain ``K`` of the augmented model ignores ``Rd``: its first move
from a state deviation was 3-8x the MPC's.)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
import osqp
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.design.linear_common import (
    ATTITUDE_REF,
    LON,
    NREF_ATTITUDE,
    AugmentedModel,
    LinearSystemLike,
    augment,
    checked_step_inputs,
    conditional_integrate,
    load_step_inputs,
    state_deviation,
    subsystem,
    tracking_errors,
)
from fwctl.design.linear_settings import ErrorLimits
from fwctl.design.lqr import LAT_BANK, CourseLoop, block_law, course_loop, lqr_errors
from fwctl.design.mpc_condensed import DaqpQP, condense
from fwctl.design.mpc_qp import (
    MPCPlan,
    MPCSettings,
    OSQPSettings,
    QPData,
    SoftConstraints,
    build_qp,
    first_move_gain,
    plan_violation,
    project_plan,
    soft_rows,
)
from fwctl.model.state import NOBS, NU, Ctrl

FloatArray = NDArray[np.float64]
_SOLVED = 1  # OSQP_SOLVED status value
_SOLVED_INACCURATE = 2  # OSQP_SOLVED_INACCURATE: residuals within 10x eps when max_iter / time limit hit


#: Largest condensed QP (variables ``N (nu + ns)``) solved by DAQP; beyond it ``qp_solver = "daqp"`` uses the
#: sparse OSQP path (the full model has 6 variables a stage: N <= 100).
DAQP_MAX_VARIABLES = 600


@dataclass(frozen=True, slots=True)
class _SolveResult:
    """What :class:`LinearMPC` reads of one OSQP solve (plain Python values and the solution arrays)."""

    status: str
    status_val: int
    iter: int
    run_time: float
    x: FloatArray
    y: FloatArray


def _read_result(info: Any, x: Any, y: Any) -> _SolveResult:
    """Read the fields of an OSQP ``info`` object and the primal / dual solution (raises on a changed API)."""
    return _SolveResult(status=str(info.status), status_val=int(info.status_val), iter=int(info.iter),
                        run_time=float(info.run_time), x=np.asarray(x, dtype=float),
                        y=np.asarray(y, dtype=float))


class PlanFallback:
    """Shared fallback logic (shifted last good plan, then LQR) of the OSQP and cvxpy MPC."""

    aug: AugmentedModel
    N: int
    lo_u: FloatArray
    hi_u: FloatArray
    rate_step: FloatArray

    @cached_property
    def K_first(self) -> FloatArray:
        """Gain (nu, nz + nu) of the unconstrained first move (:func:`~fwctl.design.mpc_qp.first_move_gain`)."""
        return first_move_gain(self.aug, self.N)

    def _init_fallback(self) -> None:
        self._good_u: FloatArray | None = None
        self.last_plan: MPCPlan | None = None
        self._age = 0
        self.fallbacks = 0
        self.projections = 0
        self.max_violation = 0.0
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
            # the constraints checked on the QP's own solution, before any projection (counted)
            viol = plan_violation(u_plan, du_prev, self.lo_u, self.hi_u, self.rate_step)
            if viol > 0.0:
                self.projections += 1
                self.max_violation = max(self.max_violation, viol)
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
        du = duss - self.K_first @ np.concatenate([z0 - zss, du_prev - duss])
        u_plan = project_plan(np.repeat(du[None, :], self.N, axis=0), du_prev, self.lo_u, self.hi_u,
                              self.rate_step)
        return MPCPlan(u=u_plan, z=nan_z, slack=nan_s, fallback="lqr")

    def solver_stats(self) -> dict[str, Any]:
        """Counters: fallbacks, accepted inaccurate solves, solves, plans projected onto the hard limits (the QP's
        solution violated a position or rate bound) and their largest violation, median / max iterations,
        median / p99 solve time [s]."""
        it = np.array(self.iters) if self.iters else np.zeros(1)
        st = np.array(self.solve_times) if self.solve_times else np.zeros(1)
        return {"fallbacks": self.fallbacks, "inaccurate": self.inaccurate, "solves": self.solves,
                "projections": self.projections, "max_violation": self.max_violation,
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

    Notes
    -----
    The per-step path calls the OSQP extension object behind ``osqp.OSQP`` (``update_data_vec``,
    ``warm_start``, ``solve``, ``info``, ``solution``) directly when it exists (osqp >= 1.0), which skips
    the Python wrapper's argument checks, copies and result namespace: measured 20-25 us per step
    (11 %: median 0.162 vs 0.181 ms Cessna, 0.211 vs 0.236 ms Aerosonde, full model, N = 30, same
    iterations). If that object is missing or its calls, or the reads of its ``info`` fields, fail with
    ``AttributeError`` / ``TypeError`` / ``ValueError`` (a changed private API), the solver switches for
    good to the public ``update`` / ``warm_start`` / ``solve``, which do the same solver calls.

    Warm start: the previous primal / dual solution shifted one stage, the tail made consistent
    (repeated last input, propagated terminal state, terminal multiplier ``P (z_N - z_ss)``) and the
    states moved by the free response of the gap between the measured ``z0`` and the predicted
    ``z_1``, plus the unconstrained (LQR) response to the change of the reference since the last
    solve. The first solve starts from the unconstrained LQR rollout.
    """

    def __init__(self, lin: LinearSystemLike, settings: MPCSettings) -> None:
        self.settings = settings
        self.N = int(settings.N)
        self.aug = augment(lin, settings.dt, subsystem(lin, settings.model), settings.weights, servo=settings.servo)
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
        # unconstrained sensitivity of the plan to a reference change dr (LQR about the moved target)
        Tz = np.vstack([a.T[: a.nx], np.zeros((a.nt, a.nt))])
        Tu = a.T[a.nx:]
        self._dr_z = np.vstack([(np.eye(nz) - p_) @ Tz for p_ in pw])
        self._dr_u = np.vstack([Tu + a.K @ p_ @ Tz for p_ in pw[: self.N]])
        self._dr_y = np.vstack([-a.P @ p_ @ Tz for p_ in pw])
        self._q = qp.q0.copy()
        self._l = qp.l0.copy()
        self._u = qp.u0.copy()
        # the three data maps as one matrix product per step (l and u share their map: one block)
        Mq_full = np.hstack([np.zeros((qp.n, nz)), qp.Mq])  # q depends on (r, du_prev) only
        self._shared_lu = bool(np.array_equal(qp.Ml, qp.Mu))
        self._M = np.vstack([Mq_full, qp.Ml] if self._shared_lu else [Mq_full, qp.Ml, qp.Mu])
        self._d = np.empty(self._M.shape[0])
        self._daqp: DaqpQP | None = None
        self._solver: Any = None
        n_condensed = qp.n - (self.N + 1) * nz
        #: The backend in use: ``settings.qp_solver``, except ``"osqp"`` for a condensed QP of more than
        #: :data:`DAQP_MAX_VARIABLES` variables (its dense Hessian; the sparse path scales with the horizon).
        self.qp_backend = "daqp" if settings.qp_solver == "daqp" and n_condensed <= DAQP_MAX_VARIABLES else "osqp"
        if self.qp_backend == "daqp":  # condensed QP, DAQP workspace (no OSQP setup)
            self._daqp = DaqpQP(condense(qp, nz, self.N))
        else:
            self._prob = osqp.OSQP()
            self._prob.setup(qp.P, self._q, qp.A, self._l, self._u, **settings.osqp.as_kwargs())
            raw = getattr(self._prob, "_solver", None)
            self._solver = raw if all(hasattr(raw, a) for a in ("update_data_vec", "warm_start", "solve",
                                                                     "info", "solution")) else None
        self._x_prev: FloatArray | None = None
        self._y_prev: FloatArray | None = None
        self._r_prev = np.zeros(self.aug.nt)
        self._init_fallback()
        self.last_info: dict[str, Any] = {}

    def update_solver_settings(self, osqp_settings: OSQPSettings) -> None:
        """Change the solver settings that OSQP allows to change after setup (not scaling / adaptive rho).

        A new ``rho`` refactorizes the KKT matrix.

        Raises
        ------
        ValueError
            If ``scaling``, ``adaptive_rho``, ``adaptive_rho_interval``, ``adaptive_rho_tolerance``, ``sigma`` or
            ``bound_margin`` differ (they need a new setup: build a new :class:`LinearMPC`; OSQP ignores a new sigma).
        """
        if self._daqp is not None:
            raise ValueError("update_solver_settings changes OSQP's settings; this MPC solves with DAQP")
        old = self.settings.osqp
        for name in ("scaling", "adaptive_rho", "adaptive_rho_interval", "adaptive_rho_tolerance", "sigma",
                     "bound_margin"):
            if getattr(old, name) != getattr(osqp_settings, name):
                raise ValueError(f"OSQPSettings.{name} cannot change after setup; build a new LinearMPC")
        kw = osqp_settings.as_kwargs()
        for name in ("scaling", "adaptive_rho", "adaptive_rho_interval", "adaptive_rho_tolerance", "sigma", "verbose"):
            kw.pop(name)
        self._prob.update_settings(**kw)
        self.settings = replace(self.settings, osqp=osqp_settings)

    def reset(self) -> None:
        """Forget the warm start, the last good plan and the counters (and an adapted rho)."""
        if self._daqp is not None:
            self._daqp.reset()
        elif self.settings.osqp.adaptive_rho:  # OSQP keeps an adapted rho across solves: restore the set one
            self._prob.update_settings(rho=float(self.settings.osqp.rho))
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
        if self._x_prev is None or self._y_prev is None:
            raise RuntimeError("internal error: no previous solution to shift")
        xw = self._x_prev[qp.shift_x]
        yw = self._y_prev[qp.shift_y]
        zss, _ = a.target(r)
        zN_new = a.Ad @ self._x_prev[self._zN] + a.Bd @ xw[self._uL] + a.E @ r
        xw[self._zN] = zN_new
        yw[self._yN] = a.P @ (zN_new - zss)
        xw[: self._iu] += self._corr_z @ (z0 - xw[: a.nz])
        dr = r - self._r_prev
        if np.any(np.abs(dr) > 1e-9):
            xw[: self._iu] += self._dr_z @ dr
            xw[self._iu: self._is] += self._dr_u @ dr
            yw[: self._iu] += self._dr_y @ dr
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

    def _solve_private(self, solver: Any, xw: FloatArray | None, yw: FloatArray | None) -> _SolveResult:
        """One solve through the OSQP extension object.

        Every access to the extension object, including the read of its ``info`` fields, happens here,
        inside the caller's guard: a changed private interface (a renamed field, a new return type)
        raises ``AttributeError`` / ``TypeError`` / ``ValueError`` from this method, never from the
        caller.
        """
        solver.update_data_vec(q=self._q, l=self._l, u=self._u)
        if xw is not None:
            solver.warm_start(xw, yw)
        solver.solve()
        sol = solver.solution
        return _read_result(solver.info, sol.x, sol.y)

    def _solve_public(self, xw: FloatArray | None, yw: FloatArray | None) -> _SolveResult:
        """One solve through the public ``osqp.OSQP`` API."""
        prob = self._prob
        prob.update(q=self._q, l=self._l, u=self._u)
        if xw is not None:
            prob.warm_start(x=xw, y=yw)
        res = prob.solve(raise_error=False)
        return _read_result(res.info, res.x, res.y)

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
        if not np.isfinite(v).all():
            raise ValueError("LinearMPC.solve: non-finite state, reference or previous input")
        if self._daqp is not None:
            return self._solve_daqp(v, z0, r, du_prev, t_start)
        qp = self.qp
        d, n, m = self._d, qp.n, qp.m
        np.matmul(self._M, v, out=d)
        np.add(qp.q0, d[:n], out=self._q)
        np.add(qp.l0, d[n: n + m], out=self._l)
        np.add(qp.u0, d[n: n + m] if self._shared_lu else d[n + m:], out=self._u)
        solver = self._solver
        warm = self.settings.osqp.warm_start
        xw_: FloatArray | None = None
        yw_: FloatArray | None = None
        if warm:
            xw_, yw_ = self._shifted_guess(z0, r) if self._x_prev is not None else self._lqr_guess(z0, r)
        if solver is not None:  # osqp >= 1.0 extension object: same calls without the wrapper's copies
            try:
                res = self._solve_private(solver, xw_, yw_)
            except (AttributeError, TypeError, ValueError):  # private API changed: public one from now on
                self._solver = None
                res = self._solve_public(xw_, yw_)
        else:
            res = self._solve_public(xw_, yw_)
        status_val, x, y = res.status_val, res.x, res.y
        accepted = status_val == _SOLVED or (status_val == _SOLVED_INACCURATE
                                             and self.settings.osqp.accept_inaccurate)
        ok = accepted and bool(np.isfinite(x).all())
        self.inaccurate += int(ok and status_val == _SOLVED_INACCURATE)
        if ok:
            self._x_prev, self._y_prev = x, y
            self._r_prev = np.array(r, dtype=float)
        self.iters.append(res.iter)
        self.solve_times.append(res.run_time)
        N, nu = self.N, self.aug.nu
        plan = self._finish(ok, x[self._iu: self._is].reshape(N, nu), x[: self._iu].reshape(N + 1, nz),
                            x[self._is:].reshape(N, -1), z0, r, du_prev)
        self.last_info = {"status": res.status, "status_val": status_val, "iter": res.iter,
                          "solve_time": res.run_time, "wall_time": time.perf_counter() - t_start,
                          "fallback": plan.fallback != "none", "fallback_kind": plan.fallback}
        return plan


    def _solve_daqp(self, v: FloatArray, z0: FloatArray, r: FloatArray, du_prev: FloatArray,
                    t_start: float) -> MPCPlan:  # fmt: skip
        """:meth:`solve` on the condensed QP by DAQP (warm-started from its last working set)."""
        dq = self._daqp
        if dq is None:
            raise RuntimeError("internal error: _solve_daqp without a DAQP workspace")
        res = dq.solve(v)
        ok = res.exitflag > 0 and bool(np.isfinite(res.w).all())
        self.iters.append(res.iterations)
        self.solve_times.append(res.solve_time)
        N, nu, nz = self.N, self.aug.nu, self.aug.nz
        nU = N * nu
        plan = self._finish(ok, res.w[:nU].reshape(N, nu), res.z.reshape(N + 1, nz), res.w[nU:].reshape(N, -1),
                            z0, r, du_prev)  # fmt: skip
        if not ok:  # a failed solve leaves DAQP's working set undefined: start the next one cold
            dq.reset()
        self.last_info = {"status": DAQP_STATUS.get(res.exitflag, f"daqp exit flag {res.exitflag}"),
                          "status_val": res.exitflag, "iter": res.iterations, "solve_time": res.solve_time,
                          "wall_time": time.perf_counter() - t_start, "fallback": plan.fallback != "none",
                          "fallback_kind": plan.fallback}  # fmt: skip
        return plan


#: DAQP's exit flags (https://darnstrom.github.io/daqp/parameters).
DAQP_STATUS = {1: "solved", 2: "solved (soft constraints relaxed)", -1: "primal infeasible", -2: "cycling",
               -3: "unbounded", -4: "iteration limit", -5: "nonconvex", -6: "overdetermined initial active set"}


@dataclass
class _MPCRuntime:
    xi: FloatArray
    xi_aux: FloatArray
    u_prev: FloatArray
    w: FloatArray  # predicted servo states of the prediction model (AugmentedModel.internal)
    steps: int = 0
    phi_c: float = 0.0  # bank command of the lateral LQR's course loop (model "lon")


class MPCController:
    """MPC as a :class:`~fwctl.design.protocol.Controller` (``name = "mpc"``).

    With ``model = "lon"`` (``"lat"``) the other axis is flown by the LQR of
    :mod:`fwctl.design.lqr`; with ``"full"`` the MPC commands all four inputs.

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim.
    settings : MPCSettings
        Problem and solver settings (limits from the envelope: :meth:`MPCSettings.from_envelope`).
    mpc : object, optional
        A pre-built solver with the :class:`LinearMPC` interface (used by the cvxpy twin).
    """

    name = "mpc"

    def __init__(self, lin: LinearSystemLike, settings: MPCSettings, mpc: Any = None, *,
                 airspeed_filter: AirspeedFilterSettings | None = None, compiled: bool = True) -> None:
        self.settings = settings
        self.dt = float(self.settings.dt)
        self.airspeed_filter = AirspeedFilter(self.dt, airspeed_filter)
        self.mpc = mpc if mpc is not None else LinearMPC(lin, self.settings)
        self.aug: AugmentedModel = self.mpc.aug
        self.x0 = np.asarray(lin.x0, dtype=float).copy()
        self.u0 = np.asarray(lin.u0, dtype=float).copy()
        self.aux: AugmentedModel | None = None
        self.course: CourseLoop | None = None  # bank-limited course loop of the lateral LQR (model "lon")
        self.error_limits = ErrorLimits()  # for the LQR of the axis the MPC does not fly (lon / lat)
        if self.settings.model in ("lon", "lat"):
            sub = LAT_BANK if self.settings.model == "lon" else LON
            self.aux = augment(lin, self.dt, sub, self.settings.weights)
            if sub is LAT_BANK:
                self.course = course_loop(self.aux, self.x0, self.settings.soft.phi_max)
        # per-step constants, computed once (the step's operations are unchanged)
        a = self.aug
        self._ui, self._si = list(a.sub.inputs), list(a.sub.states)
        self._lo, self._hi, rate = self.settings.limits.arrays()
        self._rate_dt = rate * self.dt
        self._elim = np.array([getattr(self.settings.error_limits, t) for t in a.sub.tracked])
        self._elim_neg = -self._elim
        self._Ki = a.K[:, a.nx:]
        self._bound_tol = 2.0 * self.settings.osqp.bound_margin + 1e-6  # the QP bounds are tightened by the margin
        self._s = self._fresh()
        #: Whether the work around the QP runs as the compiled functions of :mod:`fwctl.design.mpc_law` (the full or
        #: attitude model without delay compensation; otherwise, or with ``compiled=False``, the numpy step).
        self.compiled = (bool(compiled) and self.settings.model in ("full", "attitude")
                         and not self.settings.delay_compensation)  # fmt: skip
        #: Whether this is the attitude-command MPC (model ``"attitude"``, under TECS: :meth:`step_pitch`).
        self.attitude = self.settings.model == "attitude"
        if self.compiled:
            self._bind_law()

    def _bind_law(self) -> None:
        """Buffers of the compiled pre- and post-processing: two alternating state vectors and the vectors
        between them and the QP."""
        from fwctl.design import mpc_law

        a = self.aug
        tracked = tuple(a.sub.tracked)
        pre, post = mpc_law.mpc_functions(tuple(a.sub.states), tuple(a.sub.inputs), tracked, ni=a.ni)
        self._law_names = mpc_law.state_layout(tracked, a.ni)
        n = len(self._law_names)
        self._S = (np.zeros(n), np.zeros(n))
        self._S[0][a.nt : a.nt + NU] = self.u0
        self._cur = 0
        self._yb, self._rb = np.zeros(NOBS), np.zeros(NREF_ATTITUDE if self.attitude else 4)
        self._vb = np.zeros(a.nz + a.nt + a.nu)
        self._eb, self._mb, self._fb = np.zeros(a.nt), np.zeros(n), np.zeros(1)
        self._db, self._ub = np.zeros(a.nu), np.zeros(NU)
        self._cb = mpc_law.constants(self)
        self._y_mv, self._r_mv, self._flag = memoryview(self._yb), memoryview(self._rb), memoryview(self._fb)
        self._law_bufs: list[Any] = []
        pre_ev, post_ev = [], []
        for src in (0, 1):
            buf, ev = pre.buffer()
            for i, arr in enumerate((self._S[src], self._yb, self._rb, self._cb)):
                buf.set_arg(i, memoryview(arr))
            for i, arr in enumerate((self._vb, self._eb, self._mb, self._fb)):
                buf.set_res(i, memoryview(arr))
            pbuf, pev = post.buffer()
            for i, arr in enumerate((self._mb, self._eb, self._db, self._cb)):
                pbuf.set_arg(i, memoryview(arr))
            for i, arr in enumerate((self._ub, self._S[src ^ 1])):
                pbuf.set_res(i, memoryview(arr))
            self._law_bufs += [buf, pbuf]
            pre_ev.append(ev)
            post_ev.append(pev)
        self._pre_ev, self._post_ev = tuple(pre_ev), tuple(post_ev)

    def _fresh(self) -> _MPCRuntime:
        return _MPCRuntime(xi=np.zeros(self.aug.nt), xi_aux=np.zeros(0 if self.aux is None else self.aux.nt),
                           u_prev=self.u0.copy(), w=np.zeros(self.aug.ni),
                           phi_c=self.course.phi_trim if self.course else 0.0)  # fmt: skip

    @property
    def last_info(self) -> dict[str, Any]:
        """Solver information of the last step (see :attr:`LinearMPC.last_info`)."""
        return self.mpc.last_info

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators, warm start, counters and the airspeed filter; the rate limits start from the trim
        input."""
        self.mpc.reset()
        self.airspeed_filter.reset()
        self._s = self._fresh()
        if self.compiled:  # integrators and previous input cleared; the filter restarts (its wind overwritten)
            cur = self._S[self._cur]
            nt = self.aug.nt
            cur[:nt] = 0.0
            cur[nt : nt + NU] = self.u0
            cur[self._law_names.index("va_samples")] = 0.0
            i = self._law_names.index("va_samples") + 1
            cur[i : i + self.aug.ni] = 0.0  # the servo prediction at rest

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        if self.compiled:
            return self._step_law(y, ref)
        return self._step_numpy(y, ref)

    def _step_law(self, y: FloatArray, ref: FloatArray) -> FloatArray:
        """:meth:`step` with the compiled pre- and post-processing around the QP."""
        load_step_inputs(y, ref, self._y_mv, self._r_mv, self._yb, self._rb)
        i = self._cur
        self._pre_ev[i]()
        if self._flag[0] != 0.0:  # NaN: a non-finite input (the state is left as it was)
            checked_step_inputs(self._yb, self._rb)
        a, v = self.aug, self._vb
        plan = self.mpc.solve(v[: a.nz], v[a.nz : a.nz + a.nt], v[a.nz + a.nt :])
        self._db[:] = plan.u[0]
        self._post_ev[i]()
        self._cur = i ^ 1
        self._s.steps += 1
        return self._ub.copy()

    def _step_numpy(self, y: FloatArray, ref: FloatArray) -> FloatArray:
        """:meth:`step` in numpy (the lon / lat models with their LQR axis, delay compensation, the reference)."""
        y, ref = checked_step_inputs(y, ref)
        y = self.airspeed_filter.apply(y, velocity=True)  # filtered airspeed, velocity relative to the air mass
        s, a = self._s, self.aug
        dx = state_deviation(y, self.x0)
        ui, u_prev = self._ui, s.u_prev
        du_prev = u_prev[ui] - a.u0
        e_raw = tracking_errors(y, ref, a.sub.tracked)
        e = np.clip(e_raw, self._elim_neg, self._elim)  # ErrorLimits.clip
        dxs = np.concatenate([dx[self._si], s.w])  # measured states, then the predicted servo states
        r_model = a.Ct @ dxs + a.Dt @ du_prev - e
        z0 = np.concatenate([dxs, s.xi])
        if self.settings.delay_compensation:  # one sample ahead, under the command already issued
            z0 = a.Ad @ z0 + a.Bd @ du_prev + a.E @ r_model
        plan = self.mpc.solve(z0, r_model, du_prev)
        u_cmd = self.u0.copy()
        if self.attitude:  # the throttle: the reference's (TECS's), passed through the limits below
            u_cmd[Ctrl.THROTTLE] = float(ref[ATTITUDE_REF["throttle"]])
        u_cmd[ui] = a.u0 + plan.u[0]
        if self.aux is not None:
            ua = list(self.aux.sub.inputs)
            phi_c = 0.0
            if self.course is not None:
                e_chi = float(tracking_errors(y, ref, ("course",))[0])
                phi_c = s.phi_c = self.course.command(e_chi, s.phi_c, self.dt)[0]
            e_aux_raw = lqr_errors(y, ref, phi_c, self.aux.sub.tracked)
            e_aux = self.error_limits.clip(e_aux_raw, self.aux.sub.tracked)
            u_cmd[ua] = self.aux.u0 + block_law(self.aux, dx, s.xi_aux, e_aux, u_prev[ua] - self.aux.u0)
        # position and rate saturation (fwctl.design.lqr.saturate), then the saturation side of the MPC inputs:
        # at (or beyond) a position or rate bound
        lo_eff = np.maximum(self._lo, u_prev - self._rate_dt)
        hi_eff = np.minimum(self._hi, u_prev + self._rate_dt)
        u = np.minimum(np.maximum(u_cmd, lo_eff), hi_eff)
        tol = self._bound_tol
        side = np.where(u_cmd >= hi_eff - tol, 1.0, np.where(u_cmd <= lo_eff + tol, -1.0, 0.0))
        sign = np.where(u_cmd > u + 1e-12, 1.0, np.where(u_cmd < u - 1e-12, -1.0, side))
        integ = np.where(np.abs(e_raw) <= self._elim, e_raw, 0.0)  # ErrorLimits.integrable
        s.xi = conditional_integrate(s.xi, integ, self.dt, self._Ki, sign[ui])
        if self.aux is not None:
            aux = self.aux
            s.xi_aux = conditional_integrate(s.xi_aux, self.error_limits.integrable(e_aux_raw, aux.sub.tracked),
                                             self.dt, aux.K[:, aux.nx:], sign[list(aux.sub.inputs)])
        if a.ni:  # the servo predictor, driven by the command that acts over the next sample
            s.w = a.Ai @ s.w + a.Bi @ (du_prev if self.settings.delay_compensation else u[ui] - a.u0)
        s.u_prev = u
        s.steps += 1
        return u.copy()

    def step_pitch(self, t: float, y: FloatArray, ref: FloatArray, theta_c: float, throttle: float) -> FloatArray:
        """Attitude-command mode (model ``"attitude"``, under TECS): inputs (NU,) for the pitch command ``theta_c``
        [rad] and the throttle ``throttle`` [-] (passed through the position and rate limits); course and sideslip
        track ``ref`` (Ref layout) as in the full model.

        Raises
        ------
        ValueError
            If the prediction model is not ``"attitude"``, or on a non-finite input.
        """
        if not self.attitude:
            raise ValueError(f"step_pitch needs the attitude-command MPC (model 'attitude'), not "
                             f"{self.settings.model!r}")  # fmt: skip
        ext = np.empty(NREF_ATTITUDE)
        ext[:4] = np.asarray(ref, dtype=float)[:4]
        ext[ATTITUDE_REF["pitch"]], ext[ATTITUDE_REF["throttle"]] = theta_c, throttle
        return self.step(t, y, ext)

    def stats(self) -> dict[str, Any]:
        """``{"fallbacks", "solves", "iters_median", "iters_max", "solve_time_median_s", ...}``."""
        out = self.mpc.solver_stats()
        out["steps"] = self._s.steps
        return out


__all__ = ["DAQP_MAX_VARIABLES", "DAQP_STATUS", "LinearMPC", "MPCController", "MPCPlan", "MPCSettings", "OSQPSettings",
           "PlanFallback", "QPData", "SoftConstraints", "build_qp", "plan_violation", "project_plan", "soft_rows"]
