"""The converged nonlinear MPC: the problem of :mod:`fwctl.design.nmpc_problem` solved to convergence by IPOPT.

The accuracy reference and the speed baseline of the real-time iteration (:mod:`fwctl.design.nmpc`):
the same multiple-shooting NLP (same stage functions, cost, hard and soft constraints, integral states,
wind, steady-state targets), solved each sample by IPOPT through CasADi's ``nlpsol`` with the exact
Hessian of the Lagrangian (the MX graph of the mapped stage functions expanded to SX), tolerance
``tol`` (default 1e-8), warm-started from the previous solution shifted one stage (primal only). A
solve that IPOPT does not report as successful falls back exactly like the RTI (shifted last good
plan, then the LQR law), counted in ``stats()["fallbacks"]``.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.design.mpc import PlanFallback
from fwctl.design.mpc_qp import MPCPlan
from fwctl.design.nmpc import NMPCController
from fwctl.design.nmpc_problem import NP, PROBLEM_CACHE, NMPCProblem, problem_key

__all__ = ["IpoptSolver", "IpoptNMPCController", "build_nlp"]

FloatArray = NDArray[np.float64]


def build_nlp(prob: NMPCProblem, tol: float = 1e-8, max_iter: int = 200) -> ca.Function:
    """The IPOPT solver of the NMPC's NLP.

    Decision vector ``w = (vec Z (nz, N+1), vec U (nu, N), vec S (ns, N))``, parameters
    ``(z_meas (nz), u_prev (nu), p (NP), u_ss (nu))``. Constraint vector: initial value, dynamics,
    input increments (bounded by ``rate_max dt``), soft upper rows, soft lower rows.
    """
    N, nz, nu, ns = prob.N, prob.nz, prob.nu, prob.ns
    st = prob.settings
    Z, U, S = ca.MX.sym("Z", nz, N + 1), ca.MX.sym("U", nu, N), ca.MX.sym("S", ns, N)
    zm, up, p, uss = ca.MX.sym("zm", nz), ca.MX.sym("up", nu), ca.MX.sym("p", NP), ca.MX.sym("uss", nu)
    Pm = ca.repmat(p, 1, N)
    Fz = prob.f_dyn.map(N)(Z[:, :N], U, Pm)
    rho, soft = prob.f_res.map(N)(Z[:, :N], Pm)
    rhoN, softN = prob.f_res_N(Z[:, N], p)
    dU = U - ca.horzcat(up, U[:, :-1])
    R, Rd = ca.DM(prob.R), ca.DM(prob.Rd)
    du = U - ca.repmat(uss, 1, N)
    f = 0.5 * (ca.sumsqr(rho) + ca.sumsqr(rhoN)) + 0.5 * ca.sum2(ca.sum1(du * du * ca.repmat(R, 1, N)))
    f += 0.5 * ca.sum2(ca.sum1(dU * dU * ca.repmat(Rd, 1, N)))
    f += 0.5 * st.soft.weight_l2 * ca.sumsqr(S) + st.soft.weight_l1 * ca.sum2(ca.sum1(S))
    sv = ca.horzcat(soft[:, 1:], softN)
    g = ca.vertcat(Z[:, 0] - zm, ca.vec(Fz - Z[:, 1:]), ca.vec(dU), ca.vec(sv - S), ca.vec(sv + S))
    w = ca.vertcat(ca.vec(Z), ca.vec(U), ca.vec(S))
    nlp = {"x": w, "p": ca.vertcat(zm, up, p, uss), "f": f, "g": g}
    opts = {"expand": True, "print_time": False,
            "ipopt": {"print_level": 0, "sb": "yes", "tol": float(tol), "max_iter": int(max_iter)}}
    return ca.nlpsol("nmpc_ipopt", "ipopt", nlp, opts)


class IpoptSolver(PlanFallback):
    """Converged NMPC solve per sample, with the interface of :class:`fwctl.design.nmpc.RTISolver`.

    Attributes
    ----------
    solve_times : list of float
        Wall time of every IPOPT solve [s].
    last_info : dict
        ``status``, ``iter``, ``solve_time`` [s], ``fallback``, ``fallback_kind``.
    """

    def __init__(self, prob: NMPCProblem, nlp: ca.Function) -> None:
        self.prob = prob
        self.settings = prob.settings
        self.N = prob.N
        self.aug = prob.aug
        N, nz, nu, ns = prob.N, prob.nz, prob.nu, prob.ns
        u0 = self.aug.u0
        self.lo_u, self.hi_u, self.rate_step = prob.u_min - u0, prob.u_max - u0, prob.rate_step
        self.nlp = nlp
        self.Zb = np.zeros((N + 1, nz))
        self.Ub = np.zeros((N, nu))
        self.Sb = np.zeros((N, ns))
        inf = np.inf
        self._lbx = np.concatenate([np.full(nz * (N + 1), -inf), np.tile(prob.u_min, N), np.zeros(ns * N)])
        self._ubx = np.concatenate([np.full(nz * (N + 1), inf), np.tile(prob.u_max, N), np.full(ns * N, inf)])
        s_lo, s_hi = (b.ravel() for b in prob.soft_bounds())
        neq = nz * (N + 1)
        self._lbg = np.concatenate([np.zeros(neq), np.tile(-prob.rate_step, N), np.full(ns * N, -inf), s_lo])
        self._ubg = np.concatenate([np.zeros(neq), np.tile(prob.rate_step, N), s_hi,
                                    np.full(ns * N, inf)])
        self._init_fallback()
        self.last_info: dict[str, Any] = {}

    def reset(self, z_init: FloatArray, u_init: FloatArray) -> None:
        """Start from a constant trajectory at ``z_init`` with inputs ``u_init`` (absolute)."""
        self.Zb[:] = z_init
        self.Ub[:] = u_init
        self.Sb[:] = 0.0
        self._init_fallback()
        self.last_info = {}
        self._u_prev = np.array(u_init, dtype=float)

    def prepare(self, p: FloatArray, u_ss: FloatArray, u_prev: FloatArray, shift: bool = False) -> bool:
        """Nothing to prepare for a converged solve: shifts the last solution (the next warm start) if
        ``shift`` and remembers the applied input (rate anchor)."""
        if shift:
            self.shift()
        self._u_prev = np.array(u_prev, dtype=float)
        return True

    def feedback(self, z_meas: FloatArray, p: FloatArray, u_ss: FloatArray, z_lin: FloatArray,
                 r_lin: FloatArray, du_prev: FloatArray) -> MPCPlan:
        """Solve the NLP to convergence from the measured state (see :meth:`RTISolver.feedback`)."""
        t0 = time.perf_counter()
        N, nz, nu = self.N, self.prob.nz, self.prob.nu
        w0 = np.concatenate([self.Zb.ravel(), self.Ub.ravel(), self.Sb.ravel()])
        w0[:nz] = z_meas
        par = np.concatenate([z_meas, self._u_prev, p, u_ss])
        status, iters, ok = "error", 0, False
        try:
            sol = self.nlp(x0=w0, p=par, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
            stats = self.nlp.stats()
            status, iters = str(stats.get("return_status", "")), int(stats.get("iter_count", 0))
            w = np.asarray(sol["x"]).ravel()
            ok = bool(stats.get("success", False)) and bool(np.isfinite(w).all())
        except RuntimeError as exc:  # CasADi raises on evaluation errors: treat as a failed solve
            status = f"error: {exc}"
        if ok:
            iu, is_ = nz * (N + 1), nz * (N + 1) + nu * N
            self.Zb[:] = w[:iu].reshape(N + 1, nz)
            self.Ub[:] = w[iu:is_].reshape(N, nu)
            self.Sb[:] = w[is_:].reshape(N, -1)
        plan = self._finish(ok, self.Ub - self.aug.u0, self.Zb.copy(), self.Sb.copy(), z_lin, r_lin, du_prev)
        self.Ub[:] = self.aug.u0 + plan.u
        if not ok:
            self.Zb[:] = z_meas
        dt = time.perf_counter() - t0
        self.iters.append(iters)
        self.solve_times.append(dt)
        self.last_info = {"status": status, "iter": iters, "solve_time": dt, "fallback": plan.fallback != "none",
                          "fallback_kind": plan.fallback}
        return plan

    def shift(self) -> None:
        """Shift the solution one stage (last state and input repeated) as the next initial guess."""
        self.Zb[:-1] = self.Zb[1:].copy()
        self.Ub[:-1] = self.Ub[1:].copy()
        self.Sb[:-1] = self.Sb[1:].copy()

    def timing_stats(self) -> dict[str, Any]:
        """Median / p99 IPOPT solve wall time [s] (first solve excluded)."""
        t = np.array(self.solve_times[1:] or [0.0])
        return {"ipopt_median_s": float(np.median(t)), "ipopt_p99_s": float(np.percentile(t, 99))}


class IpoptNMPCController(NMPCController):
    """The converged NMPC as a :class:`~fwctl.design.protocol.Controller` (``name = "nmpc-ipopt"``).

    Same parameters and per-sample logic as :class:`~fwctl.design.nmpc.NMPCController`; the solver is
    :class:`IpoptSolver`.
    """

    name = "nmpc-ipopt"

    def _make_solver(self) -> Any:
        key = "ipopt:" + problem_key(self.model, self.lin, self.tp, self.settings)
        hit = PROBLEM_CACHE.get(key)
        if hit is None:
            prob = NMPCProblem(self.model, self.lin, self.tp, self.settings)
            hit = PROBLEM_CACHE[key] = (prob, build_nlp(prob))
        return IpoptSolver(*hit)
