"""The MPC problem of :mod:`fwctl.design.mpc` written in cvxpy (reference twin and speed baseline).

Same decision variables, cost, constraints (including the bound margin of
:class:`~fwctl.design.mpc.OSQPSettings`) and fallback as :class:`~fwctl.design.mpc.LinearMPC`; the
per-step data (current augmented state ``z0``, reference ``r`` and previous input ``du_prev``) are
``cp.Parameter`` objects entering affinely, so the problem is DPP-compliant and cvxpy caches its
canonicalization. Solved with Clarabel (default, tight tolerances) or OSQP.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilterSettings
from fwctl.design.linear_common import LinearSystemLike, augment, subsystem
from fwctl.design.mpc import MPCController, PlanFallback
from fwctl.design.mpc_qp import MPCPlan, MPCSettings, build_qp

FloatArray = NDArray[np.float64]

#: Tight default solver options (the cross-check against OSQP needs ~1e-6 accurate plans).
CLARABEL_TIGHT: dict[str, Any] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10,
                                  "tol_ktratio": 1e-8, "max_iter": 200}
OSQP_TIGHT: dict[str, Any] = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200000, "polishing": True}


def _sqrt_psd(M: FloatArray) -> FloatArray:
    """Factor L with ``M = L L'`` for a symmetric positive semi-definite M (eigen-decomposition)."""
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


class CvxpyMPC(PlanFallback):
    """cvxpy formulation of the :class:`~fwctl.design.mpc.LinearMPC` problem (same :meth:`solve` API).

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim.
    settings : MPCSettings
        Same settings as the OSQP MPC (its ``osqp.bound_margin`` is part of the problem).
    solver : {"CLARABEL", "OSQP"}
        cvxpy solver.
    solver_options : dict, optional
        Options passed to ``problem.solve``; default :data:`CLARABEL_TIGHT` or :data:`OSQP_TIGHT`.
    """

    def __init__(self, lin: LinearSystemLike, settings: MPCSettings, solver: str = "CLARABEL",
                 solver_options: dict[str, Any] | None = None) -> None:
        if solver not in ("CLARABEL", "OSQP"):
            raise ValueError(f"solver must be 'CLARABEL' or 'OSQP', got {solver!r}")
        self.settings = settings
        self.solver = solver
        self.solver_options = dict(solver_options if solver_options is not None else
                                   (CLARABEL_TIGHT if solver == "CLARABEL" else OSQP_TIGHT))
        self.N = N = int(settings.N)
        self.aug = a = augment(lin, settings.dt, subsystem(lin, settings.model), settings.weights,
                               servo=settings.servo)
        qp = build_qp(lin, a, settings)
        self.lo_u, self.hi_u, self.rate_step = qp.lo_u, qp.hi_u, qp.rate_step
        nz, nu, nt = a.nz, a.nu, a.nt
        ns = qp.G.shape[0]
        mg = settings.osqp.bound_margin
        Tz = np.vstack([a.T[: a.nx], np.zeros((nt, nt))])
        Tu = a.T[a.nx:]

        self.z0 = cp.Parameter(nz, name="z0")
        self.r = cp.Parameter(nt, name="r")
        self.du_prev = cp.Parameter(nu, name="du_prev")
        self.Z = cp.Variable((N + 1, nz), name="Z")
        self.U = cp.Variable((N, nu), name="U")
        self.S = cp.Variable((N, max(ns, 1)), name="S")
        Z, U, S = self.Z, self.U, self.S
        ones = np.ones((N, 1))
        zss_row = cp.reshape(Tz @ self.r, (1, nz), order="C")
        uss_row = cp.reshape(Tu @ self.r, (1, nu), order="C")
        Er_row = cp.reshape(a.E @ self.r, (1, nz), order="C")
        dup_row = cp.reshape(self.du_prev, (1, nu), order="C")

        dU = cp.vstack([U[0:1] - dup_row, U[1:] - U[:-1]]) if N > 1 else U[0:1] - dup_row
        cost = (cp.sum_squares((Z[:N] - ones @ zss_row) @ _sqrt_psd(a.Q))
                + cp.sum_squares((Z[N:N + 1] - zss_row) @ _sqrt_psd(a.P))
                + cp.sum_squares((U - ones @ uss_row) @ _sqrt_psd(a.R))
                + cp.sum_squares(dU @ _sqrt_psd(a.Rd)))
        cons = [Z[0] == self.z0,
                Z[1:] == Z[:-1] @ a.Ad.T + U @ a.Bd.T + ones @ Er_row,
                U >= np.tile(self.lo_u + mg, (N, 1)), U <= np.tile(self.hi_u - mg, (N, 1)),
                cp.abs(dU) <= np.tile(self.rate_step - mg, (N, 1))]
        if ns > 0:
            GZ = Z[1:] @ qp.G.T
            cost = cost + settings.soft.weight_l2 * cp.sum_squares(S)
            cons += [GZ - S <= np.tile(qp.g_hi, (N, 1)), GZ + S >= np.tile(qp.g_lo, (N, 1)), S >= 0]
            obj = 0.5 * cost + settings.soft.weight_l1 * cp.sum(S)
        else:
            cons += [S == 0]
            obj = 0.5 * cost
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        if not self.problem.is_dcp(dpp=True):
            raise RuntimeError("internal error: the cvxpy MPC problem is not DPP")
        self._ns = ns
        self._init_fallback()
        self.last_info: dict[str, Any] = {}

    def reset(self) -> None:
        """Forget the last good plan and the counters."""
        self._init_fallback()
        self.last_info = {}

    def solve(self, z0: FloatArray, r: FloatArray, du_prev: FloatArray) -> MPCPlan:
        """Solve (or fall back); arguments as :meth:`fwctl.design.mpc.LinearMPC.solve`.

        ``last_info["solve_time"]`` is the wall time of ``problem.solve`` (parameter canonicalization,
        solver setup and solve), which is what a cvxpy user pays per step.
        """
        t0 = time.perf_counter()
        vals = [np.asarray(v, dtype=float) for v in (z0, r, du_prev)]
        if not all(np.all(np.isfinite(v)) for v in vals):
            raise ValueError("CvxpyMPC.solve: non-finite state, reference or previous input")
        self.z0.value, self.r.value, self.du_prev.value = vals
        status = "error"
        try:
            with warnings.catch_warnings():  # an inaccurate solve is reported through the status
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=self.solver, warm_start=True, **self.solver_options)
            status = str(self.problem.status)
        except cp.error.SolverError:
            status = "solver_error"
        t_solve = time.perf_counter() - t0
        ok = status == cp.OPTIMAL and self.U.value is not None
        N, a = self.N, self.aug
        if ok:
            u_raw, z_raw = np.array(self.U.value), np.array(self.Z.value)
            s_raw = np.array(self.S.value)[:, : self._ns]
        else:
            u_raw, z_raw, s_raw = np.zeros((N, a.nu)), np.zeros((N + 1, a.nz)), np.zeros((N, self._ns))
        stats = self.problem.solver_stats
        iters = int(stats.num_iters) if (ok and stats is not None and stats.num_iters is not None) else -1
        self.iters.append(iters)
        self.solve_times.append(t_solve)
        plan = self._finish(ok, u_raw, z_raw, s_raw, vals[0], vals[1], vals[2])
        self.last_info = {"status": status, "status_val": int(ok), "iter": iters, "solve_time": t_solve,
                          "wall_time": time.perf_counter() - t0, "fallback": plan.fallback != "none",
                          "fallback_kind": plan.fallback}
        return plan


class CvxpyMPCController(MPCController):
    """:class:`~fwctl.design.mpc.MPCController` solving with :class:`CvxpyMPC` (``name = "mpc-cvxpy"``)."""

    name = "mpc-cvxpy"

    def __init__(self, lin: LinearSystemLike, settings: MPCSettings, solver: str = "CLARABEL",
                 solver_options: dict[str, Any] | None = None, *,
                 airspeed_filter: AirspeedFilterSettings | None = None) -> None:
        super().__init__(lin, settings, mpc=CvxpyMPC(lin, settings, solver=solver, solver_options=solver_options),
                         airspeed_filter=airspeed_filter)


__all__ = ["CLARABEL_TIGHT", "OSQP_TIGHT", "CvxpyMPC", "CvxpyMPCController"]
