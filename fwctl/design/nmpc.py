"""Nonlinear MPC by real-time iteration (SQP-RTI): one Gauss-Newton SQP step per sample on OSQP.

The problem (multiple shooting on the one 6-DOF model, cost, constraints, integral states) is defined in
:mod:`fwctl.design.nmpc_problem`. Each sample is split in two phases:

Preparation (after the input is sent, before the next state arrives)
    One CasADi call (``Function.map`` over the N shooting nodes of the stage linearization compiled to
    C, plus the terminal node) returns, at the shifted previous solution, the
    successor states, the dynamics Jacobians, the Gauss-Newton Hessian blocks and gradients, the
    reference sensitivities and the linearized soft constraints, all in one buffer. Their nonzeros are
    scattered into the QP's fixed sparsity pattern (built once: the CSC positions of every entry are
    computed at setup), the Gauss-Newton blocks get a Levenberg-Marquardt term
    (``NMPCSettings.regularization``) and OSQP's matrices are updated in place (``update_data_mat``,
    which re-runs OSQP's Ruiz equilibration if enabled and refactorizes the KKT matrix: the largest cost of
    a sample; with the NMPC's 2 scaling iterations ~0.18 ms here, with OSQP's 10 0.32 ms, see
    :func:`fwctl.design.registry.nmpc_settings`; in the exported C step ~250 us of thread CPU time at a load of 10,
    the factorization of the 988 x 988 KKT matrix most of it, see :mod:`fwctl.export.nmpc`; measured before the
    servo model, whose seven servo states make it 1282 x 1282).
Feedback (when the state arrives)
    The measured state enters the initial-value rows; the change of the (clipped) reference and of
    the input target since the preparation is applied exactly (the cost and the integrator dynamics
    are affine in them); OSQP solves, warm-started from the previous primal / dual solution shifted
    one stage (the QP is in deviations from the shifted trajectory, so the primal guess is the free
    response of the linearized dynamics to the gap of the initial state, computed by a compiled
    function: median QP iterations on the Aerosonde course step 6 instead of 9 with the gap alone). The
    first input of the updated plan is applied, and the plan is shifted for the next preparation. With
    ``NMPCSettings.delay_compensation`` the measured state is first propagated one shooting interval under
    the command already issued (a loop that applies each command one sample late).

QP solver (``NMPCSettings.qp_solver``): ``"osqp"`` (default) as above; ``"daqp"`` condenses the same QP over the
inputs and solves it by DAQP (:mod:`fwctl.design.nmpc_condensed`): the condensed matrices and DAQP's factorization
in the preparation, the vectors and the solve (warm-started from the last working set) in the feedback. Its
solution comes back in the sparse QP's layout (states reconstructed, slacks the soft rows' violations) and is taken
over and shifted as OSQP's; it has no duals (OSQP's dual warm start is not used), and a DAQP failure is a failed
solve (the fallback below) with a status ``"daqp: <cause> (exitflag <flag>)"``.

Servos (``NMPCSettings.servo_model``): the shooting state carries the aircraft's servo states
(:mod:`fwctl.design.nmpc_problem`). The observation has none: the controller predicts them from the commands
that act, exactly over each sample (the command just issued, or with ``delay_compensation`` the one issued a
sample before, which the loop applies now), as the linear MPC's servo predictor does; the delay compensation
then propagates them with the airframe through one shooting interval.

Fallback (as the linear MPC's, :class:`fwctl.design.mpc.PlanFallback`): a QP that OSQP does not solve
(or a non-finite linearization) never raises; the controller applies the remainder of the last good
plan, then the LQR law of the linear MPC's augmented model at the design trim, and counts every such
step in ``stats()["fallbacks"]``. After a failed preparation the trajectory is re-initialized at the
measured state.

The stage functions are compiled to C once per stage definition and cached on disk
(:func:`fwctl.model.compile.compile_functions`, about 8-10 s of gcc the first time, then milliseconds to
load in any process), and the built problems per process, so a comparison or a Monte-Carlo worker builds
each aircraft's controller once.
Controllers pickle by their design inputs and rebuild (from the cache) when unpickled.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import osqp
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.design.linear_common import checked_step_inputs, conditional_integrate, state_deviation, tracking_errors
from fwctl.design.lqr import saturate
from fwctl.design.mpc import PlanFallback
from fwctl.design.mpc_qp import MPCPlan
from fwctl.design.nmpc_condensed import CondensedRTI
from fwctl.design.nmpc_problem import (
    NP,
    NP_AFF,
    PREP_OUTPUTS,
    PROBLEM_CACHE,
    NMPCProblem,
    NMPCSettings,
    dyn_function,
    prep_function,
    problem_key,
    stage_param,
    warm_function,
    wind_from_observation,
)
from fwctl.design.nmpc_qp import QPLayout, rti_pattern, shift_index
from fwctl.model.compile import compiler
from fwctl.model.dynamics import Model
from fwctl.model.state import Obs, X
from fwctl.model.trim import TrimPoint

__all__ = ["RTISolver", "NMPCController", "NMPCSettings"]

FloatArray = NDArray[np.float64]
_INF = 1e30
_SOLVED, _SOLVED_INACCURATE = 1, 2
_PA = slice(NP - NP_AFF, NP)


class RTISolver(PlanFallback):
    """SQP-RTI on OSQP for one :class:`~fwctl.design.nmpc_problem.NMPCProblem`.

    Parameters
    ----------
    prob : NMPCProblem
        The problem.
    prep : casadi.Function
        The (compiled) preparation function of :func:`~fwctl.design.nmpc_problem.prep_function`.
    warm : casadi.Function
        The (compiled) warm-start propagation of :func:`~fwctl.design.nmpc_problem.warm_function`.

    Attributes
    ----------
    last_info : dict
        ``status``, ``iter``, ``prep_time``, ``feedback_time`` [s], ``fallback`` (bool), ``fallback_kind``.
    prep_times, feedback_times : list of float
        Wall time of every preparation / feedback phase [s].
    """

    def __init__(self, prob: NMPCProblem, prep: ca.Function, warm: ca.Function) -> None:
        self.prob = prob
        self.settings = prob.settings
        self.N = prob.N
        self.aug = prob.aug
        L = self.lay = QPLayout(prob.N, prob.nz, prob.nu, prob.ns)
        N, nz, nu = L.N, L.nz, L.nu
        u0 = self.aug.u0
        self.lo_u, self.hi_u, self.rate_step = prob.u_min - u0, prob.u_max - u0, prob.rate_step
        # --- compiled preparation function through the buffer interface
        self._fn = prep
        self._buf, self._eval = prep.buffer()
        self._Z = np.zeros(nz * (N + 1))
        self._U = np.zeros(nu * N)
        self._p = np.zeros(NP)
        for i, a in enumerate((self._Z, self._U, self._p)):
            self._buf.set_arg(i, memoryview(a))
        # all outputs in one contiguous buffer (one finiteness check; each QP block one slice of it)
        sizes = [prep.nnz_out(i) for i in range(prep.n_out())]
        off = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self._obuf = np.zeros(int(off[-1]))
        self._sl = {name: slice(int(off[i]), int(off[i + 1])) for i, name in enumerate(PREP_OUTPUTS)}
        for i in range(prep.n_out()):
            self._buf.set_res(i, memoryview(self._obuf[off[i]: off[i + 1]]))
        self.Zb = self._Z.reshape(N + 1, nz)  # row k = shooting state k (column-major (nz, N+1))
        self.Ub = self._U.reshape(N, nu)
        self._warm_fn = warm
        self._build_qp()
        # the warm start's free response, computed by a compiled function into the primal warm start
        self._xw = np.zeros(L.n)
        self._gap = np.zeros(nz)
        self._wbuf, self._weval = warm.buffer()
        for i, a in enumerate((self._obuf[self._sl["Ja"]], self._defect.reshape(-1), self._gap)):
            self._wbuf.set_arg(i, memoryview(a))
        self._wbuf.set_res(0, memoryview(self._xw[: L.iu]))
        self._init_fallback()
        self._pending: tuple[Any, ...] | None = None  # the last feedback's solution, taken over by _commit
        self._no_z, self._no_s = np.zeros((0, L.nz)), np.zeros((0, L.ns))
        self.prep_times: list[float] = []
        self.feedback_times: list[float] = []
        self.last_info: dict[str, Any] = {}
        self._ready = False

    # -- QP pattern -------------------------------------------------------------------------------------
    def _build_qp(self) -> None:
        prob, L = self.prob, self.lay
        N, nz, nu, ns = L.N, L.nz, L.nu, L.ns
        st = self.settings
        pat = rti_pattern(prob, L, st.soft.weight_l2)
        self.P, self.A, self._P_dyn, self._A_dyn = pat.P, pat.A, pat.P_dyn, pat.A_dyn
        self._P_diag = pat.P_diag  # diagonal of the Gauss-Newton blocks (regularized: mu k / N on node k's)
        self._lm = 1.0 + float(st.regularization) * pat.P_diag_node / N
        self._P_val, self._A_val = self.P.data.copy(), self.A.data.copy()
        # constant parts of the vectors
        self._q = np.zeros(L.n)
        self._q[L.is_:] = st.soft.weight_l1
        self._l = np.zeros(L.m)
        self._u = np.zeros(L.m)
        self._l[L.ish: L.isl], self._u[L.isl: L.iss] = -_INF, _INF
        self._l[L.iss:], self._u[L.iss:] = 0.0, _INF
        s_lo, s_hi = prob.soft_bounds()  # nodes 1..N; OSQP's infinity where a node has no bank bound
        s_lo, s_hi = np.maximum(s_lo, -_INF).ravel(), np.minimum(s_hi, _INF).ravel()
        mg = st.osqp.bound_margin
        self._mg = mg
        self._rs = prob.rate_step - mg
        if np.any(prob.u_max - prob.u_min <= 2 * mg) or np.any(self._rs <= 0.0):
            raise ValueError("OSQPSettings.bound_margin is too large for the actuator limits")
        # dF/dp (constant: -dt on the integrator rows), for the reference update in the feedback phase
        self._dF_dpa = prob.dF_dpa
        sh = shift_index
        self.shift_y = np.concatenate([sh(L.ieq, N + 1, nz), sh(L.iin, N, nu), sh(L.irate, N, nu), sh(L.ish, N, ns),
                                       sh(L.isl, N, ns), sh(L.iss, N, ns)])
        self._prob: Any = None  # set up at the first preparation, so that OSQP scales real data
        self._raw: Any = None  # the OSQP extension object (osqp >= 1.0), used directly when it exists
        self._defect = np.zeros((N, nz))  # of the shifted trajectory (warm start's drift in the feedback)
        # where the preparation's outputs go: P (Hessian blocks, one slice), A (gathered), q and the bounds
        sl, nS = self._sl, prob.sp_S.nnz()
        self._sl_P = slice(sl["H"].start, sl["HN"].stop)
        self._sl_g = slice(sl["g"].start, sl["gN"].stop)
        self._sl_Gp = slice(sl["Gp"].start, sl["GpN"].stop)
        self._sl_soft = slice(sl["soft"].start + ns, sl["softN"].stop)  # soft values of z_1 .. z_N
        gs = np.arange(sl["Gs"].start + nS, sl["GsN"].stop)
        self._A_dst = np.concatenate([self._A_dyn[k] for k in ("A", "B", "Gh", "Gl")])
        self._A_src = np.concatenate([np.arange(sl["Ja"].start, sl["Jb"].stop), gs, gs])  # Ja, Jb adjacent
        # input block of the cost (constant): gradient at the trajectory = Mu U - R u_ss (tiled) - Rd u_prev (stage 0)
        self._Mu = pat.Mu
        self._umin_t = np.tile(prob.u_min + mg, N)
        self._umax_t = np.tile(prob.u_max - mg, N)
        self._rs_t = np.tile(self._rs, N)
        self._shi_t = s_hi
        self._slo_t = s_lo
        self._rate = np.zeros(N * nu)
        self._p_prep = np.zeros(NP)
        self._uss_prep = np.zeros(nu)
        self._y = np.zeros(L.m)
        self._s_bar = np.zeros((N, ns))
        self._cqp: CondensedRTI | None = None  # NMPCSettings.qp_solver == "daqp": the condensed QP on DAQP
        if st.qp_solver == "daqp":
            soft = (s_hi < _INF) | (s_lo > -_INF)
            self._cqp = CondensedRTI(L, self.P, self.A, self._Mu, soft, st.soft.weight_l1, st.soft.weight_l2,
                                     warm=self._warm_fn, ja=self._obuf[self._sl["Ja"]])

    # -- runtime ----------------------------------------------------------------------------------------
    def reset(self, z_init: FloatArray, u_init: FloatArray) -> None:
        """Start from a constant trajectory at ``z_init`` (nz,) with inputs ``u_init`` (nu,) (absolute)."""
        if self.settings.osqp.adaptive_rho and self._prob is not None:
            self._prob.update_settings(rho=float(self.settings.osqp.rho))
        self.Zb[:] = z_init
        self.Ub[:] = u_init
        self._s_bar[:] = 0.0
        self._y[:] = 0.0
        if self._cqp is not None:
            self._cqp.reset()
        self._ready = False
        self._pending = None
        self._init_fallback()
        self.prep_times = []
        self.feedback_times = []
        self.last_info = {}

    def prepare(self, p: FloatArray, u_ss: FloatArray, u_prev: FloatArray, shift: bool = False) -> bool:
        """Linearize at the current (shifted) trajectory and update the QP; False on a non-finite result.

        Parameters
        ----------
        p : ndarray, shape (NP,)
            Stage parameters (wind, references, targets) expected at the next sample.
        u_ss : ndarray, shape (nu,)
            Input target [rad, -].
        u_prev : ndarray, shape (nu,)
            The input being applied now (anchor of the first rate constraint).
        shift : bool
            First take over the last feedback's solution (trajectory, plan check and projection, duals)
            and shift it one stage (:meth:`shift`): the bookkeeping the feedback leaves for after the input
            is sent, timed here.
        """
        t0 = time.perf_counter()
        self._commit()
        if shift:
            self.shift()
        L, prob, o = self.lay, self.prob, self._obuf
        N, nz, nu = L.N, L.nz, L.nu
        self._p[:] = p
        self._eval()
        self._ready = ok = math.isfinite(float(o.sum()))  # any NaN / inf (or overflow) in any output
        if not ok:
            self.prep_times.append(time.perf_counter() - t0)
            return False
        Pd, Ad = self._P_val, self._A_val
        Pd[self._P_dyn] = o[self._sl_P]
        Pd[self._P_diag] *= self._lm
        Ad[self._A_dst] = o[self._A_src]
        q, lo, hi, U = self._q, self._l, self._u, self._U
        q[: L.iu] = o[self._sl_g]
        qu = q[L.iu: L.is_]
        np.matmul(self._Mu, U, out=qu)
        qu -= np.tile(u_ss * prob.R, N)
        qu[:nu] -= prob.Rd * u_prev
        rate = self._rate
        rate[:nu] = U[:nu] - u_prev
        np.subtract(U[nu:], U[:-nu], out=rate[nu:])
        # defects of the shifted trajectory (also the warm start's drift in the feedback phase)
        defect = self._defect.reshape(-1)
        np.subtract(o[self._sl["F"]], self._Z[nz:], out=defect)
        np.negative(defect, out=lo[nz: L.iin])
        hi[nz: L.iin] = lo[nz: L.iin]
        np.subtract(self._umin_t, U, out=lo[L.iin: L.irate])
        np.subtract(self._umax_t, U, out=hi[L.iin: L.irate])
        np.subtract(-self._rs_t, rate, out=lo[L.irate: L.ish])
        np.subtract(self._rs_t, rate, out=hi[L.irate: L.ish])
        sv = o[self._sl_soft]
        np.subtract(self._shi_t, sv, out=hi[L.ish: L.isl])
        np.subtract(self._slo_t, sv, out=lo[L.isl: L.iss])
        self._Gp = o[self._sl_Gp].reshape(N + 1, NP_AFF, nz)
        self._p_prep[:] = p
        self._uss_prep[:] = u_ss
        if self._cqp is not None:  # the condensed QP's matrices (the vectors follow in the feedback)
            self._ready = self._cqp.prepare(Pd, Ad)
            self.prep_times.append(time.perf_counter() - t0)
            return self._ready
        try:
            if self._prob is None:
                self.P.data[:] = Pd
                self.A.data[:] = Ad
                self._prob = osqp.OSQP()
                self._prob.setup(self.P, q, self.A, lo, hi, **self.settings.osqp.as_kwargs())
                raw = getattr(self._prob, "_solver", None)
                names = ("update_data_vec", "update_data_mat", "warm_start", "solve", "info", "solution")
                self._raw = raw if all(hasattr(raw, a) for a in names) else None
            elif self._raw is not None:
                try:
                    self._raw.update_data_mat(P_x=Pd, P_i=None, A_x=Ad, A_i=None)
                except (AttributeError, TypeError):  # private API changed: public API from now on
                    self._raw = None
                    self._prob.update(Px=Pd, Ax=Ad)
            else:
                self._prob.update(Px=Pd, Ax=Ad)
        except ValueError:
            self._ready = False
        self.prep_times.append(time.perf_counter() - t0)
        return self._ready

    def feedback(self, z_meas: FloatArray, p: FloatArray, u_ss: FloatArray, z_lin: FloatArray,
                 r_lin: FloatArray, du_prev: FloatArray) -> MPCPlan:
        """Insert the measured state, solve the QP and return the first move (deviation from the design trim).

        The returned :class:`~fwctl.design.mpc_qp.MPCPlan` of a solved QP holds the first move only (``u``
        of shape (1, nu), within the hard limits; empty ``z`` and ``slack``): the full plan is taken over,
        checked and projected at the next :meth:`prepare` (then ``last_plan``). A fallback returns the whole
        fallback plan.

        Parameters
        ----------
        z_meas : ndarray, shape (nz,)
            Measured shooting state (psi unwrapped to the predicted one) and integrators.
        p : ndarray, shape (NP,)
            Stage parameters now (references after the clip, targets); the change since the
            preparation is applied exactly.
        u_ss : ndarray, shape (nu,)
            Input target now.
        z_lin, r_lin, du_prev : ndarray
            The linear MPC's augmented state, reference and previous input deviation (for the LQR
            fallback of :class:`~fwctl.design.mpc.PlanFallback`).
        """
        t0 = time.perf_counter()
        L, N, nz, nu = self.lay, self.lay.N, self.lay.nz, self.lay.nu
        x = None  # the QP's solution (None: failed)
        status, iters = "not prepared", 0
        if self._ready:
            dp = p[_PA] - self._p_prep[_PA]
            dp[1] = math.remainder(dp[1], 2.0 * math.pi)
            q = self._q.copy()
            lo, hi = self._l.copy(), self._u.copy()
            if dp.any():  # the reference (or its steady state) moved since the preparation
                q[: L.iu] += np.matmul(dp, self._Gp).reshape(-1)
                dF = self._dF_dpa @ dp
                lo[nz: L.iin].reshape(N, nz)[:] -= dF
                hi[nz: L.iin].reshape(N, nz)[:] -= dF
            duss = u_ss - self._uss_prep
            if duss.any():
                q[L.iu: L.is_].reshape(N, nu)[:] -= duss * self.prob.R
            gap = z_meas - self.Zb[0]
            lo[:nz] = hi[:nz] = -gap
        if self._ready and self._cqp is not None:
            x, status, iters = self._cqp.solve(q, lo, hi)
        elif self._ready:
            xw = self._xw  # z_k+1 = A_k z_k + defect_k from z_0 = gap, inputs unchanged, slacks as planned
            self._gap[:] = gap
            self._weval()
            xw[L.is_:] = self._s_bar.ravel()
            try:
                info, xs, ys = self._solve(q, lo, hi, xw)
                status, iters = str(info.status), int(info.iter)
                sv = int(info.status_val)
                accepted = sv == _SOLVED or (sv == _SOLVED_INACCURATE and self.settings.osqp.accept_inaccurate)
                if accepted and np.isfinite(xs).all():
                    x = np.array(xs)
                    self.inaccurate += int(sv == _SOLVED_INACCURATE)
            except ValueError as exc:  # OSQP rejected the data: treat as a failed solve
                status = f"error: {exc}"
        if x is not None:
            # the first move now, as the plan's projection onto the hard limits makes it (clipped to the
            # position bounds and the rate bounds about du_prev); the rest waits for the next preparation
            prev = np.minimum(np.maximum(du_prev, self.lo_u), self.hi_u)
            u0 = self.Ub[0] + x[L.iu: L.iu + nu] - self.aug.u0
            u0 = np.minimum(np.maximum(u0, np.maximum(self.lo_u, prev - self.rate_step)),
                            np.minimum(self.hi_u, prev + self.rate_step))
            self._pending = (x, None if self._cqp is not None else np.array(ys), z_lin, r_lin, du_prev)
            plan = MPCPlan(u=u0[None, :], z=self._no_z, slack=self._no_s, fallback="none")
        else:
            plan = self._finish(False, self.Ub - self.aug.u0, self.Zb.copy(), self._s_bar.copy(), z_lin, r_lin,
                                du_prev)
            # the applied fallback plan becomes the trajectory's inputs; the states restart at the measurement
            self.Ub[:] = self.aug.u0 + plan.u
            if not self._ready:
                self.Zb[:] = z_meas
            self._y[:] = 0.0
        self.iters.append(iters)
        dt_fb = time.perf_counter() - t0
        self.feedback_times.append(dt_fb)
        self.solve_times.append(dt_fb)
        self.last_info = {"status": status, "iter": iters, "feedback_time": dt_fb,
                          "prep_time": self.prep_times[-1] if self.prep_times else 0.0,
                          "fallback": plan.fallback != "none", "fallback_kind": plan.fallback}
        return plan

    def _commit(self) -> None:
        """Take over the last accepted QP solution: trajectory, plan (checked and projected onto the hard
        limits, :class:`~fwctl.design.mpc.PlanFallback`: ``last_plan``, the shifted-plan fallback) and the
        duals shifted for the next warm start."""
        if self._pending is None:
            return
        x, ys, z_lin, r_lin, du_prev = self._pending
        self._pending = None
        L, N, nz, nu = self.lay, self.lay.N, self.lay.nz, self.lay.nu
        self.Zb[:] += x[: L.iu].reshape(N + 1, nz)
        self.Ub[:] += x[L.iu: L.is_].reshape(N, nu)
        self._s_bar[:] = x[L.is_:].reshape(N, -1)
        plan = self._finish(True, self.Ub - self.aug.u0, self.Zb.copy(), self._s_bar.copy(), z_lin, r_lin, du_prev)
        self.Ub[:] = self.aug.u0 + plan.u  # projected onto the hard limits if needed
        if ys is not None:  # (the DAQP path has no duals: OSQP's dual warm start only)
            self._y = ys[self.shift_y]

    def _solve(self, q: FloatArray, lo: FloatArray, hi: FloatArray, xw: FloatArray) -> tuple[Any, Any, Any]:
        """Update the vectors, warm-start and solve; returns (info, x, y).

        Through the OSQP extension object when it exists (skips the wrapper's checks and copies, as the
        linear MPC does), else through the public API.
        """
        raw, warm = self._raw, self.settings.osqp.warm_start
        if raw is not None:
            try:  # the infinite bounds are exactly -+_INF (never shifted), within OSQP's range
                raw.update_data_vec(q=q, l=lo, u=hi)
                if warm:
                    raw.warm_start(xw, self._y)
                raw.solve()
                sol = raw.solution
                return raw.info, sol.x, sol.y
            except (AttributeError, TypeError):
                self._raw = None
        self._prob.update(q=q, l=lo, u=hi)
        if warm:
            self._prob.warm_start(x=xw, y=self._y)
        res = self._prob.solve(raise_error=False)
        return res.info, res.x, res.y

    def shift(self) -> None:
        """Shift the trajectory one stage (last state and input repeated) for the next preparation."""
        self.Zb[:-1] = self.Zb[1:].copy()
        self.Ub[:-1] = self.Ub[1:].copy()
        self._s_bar[:-1] = self._s_bar[1:].copy()

    def timing_stats(self) -> dict[str, Any]:
        """Median / p99 of the preparation, feedback and total times [s], and the QP iterations."""
        pt = np.array(self.prep_times[1:] or [0.0])
        ft = np.array(self.feedback_times[1:] or [0.0])
        n = min(len(pt), len(ft))
        tot = pt[:n] + ft[:n]
        return {"rti_prep_median_s": float(np.median(pt)), "rti_feedback_median_s": float(np.median(ft)),
                "rti_total_median_s": float(np.median(tot)), "rti_total_p99_s": float(np.percentile(tot, 99))}


@dataclass
class _NMPCRuntime:
    xi: FloatArray
    u_prev: FloatArray
    wind: FloatArray
    w: FloatArray  # predicted servo states (absolute; NMPCProblem.ni entries)
    steps: int = 0


class NMPCController:
    """Nonlinear MPC as a :class:`~fwctl.design.protocol.Controller` (``name = "nmpc"``, SQP-RTI on OSQP).

    Parameters
    ----------
    model : Model
        The aircraft's model.
    lin : LinearModel-like
        Linearization at ``tp`` (terminal weight, fallback LQR law).
    tp : TrimPoint
        Design trim (initial trajectory).
    settings : NMPCSettings
        Problem and solver settings.
    airspeed_filter : AirspeedFilterSettings, optional
        The complementary airspeed filter shared with PID, LQR and MPC (:mod:`fwctl.design.airspeed_filter`),
        default its default settings. Enabled, its filtered airspeed is the fed-back one and (with
        ``NMPCSettings.wind_estimate``) its estimate of the air mass the prediction's steady wind, so the
        predicted airspeed at the first node is the filtered airspeed and gusts faster than the filter's
        crossover are fed back through neither. ``omega=inf`` disables it: raw airspeed, and the NMPC's own
        wind estimate (low-pass of time constant ``NMPCSettings.wind_tau``). The body velocities stay
        ground-relative (the prediction carries the wind explicitly).

    Notes
    -----
    Per sample: the airspeed is filtered, the measured tracking errors are clipped
    (:class:`~fwctl.design.linear_settings.ErrorLimits`) and turned into the references of the prediction,
    the wind estimate is updated, the feedback phase solves, the input is saturated to the hard limits, the
    integrators integrate the measured errors (integration zone and conditional integration, as the linear
    MPC), and the preparation phase for the next sample runs before ``step`` returns.
    """

    name = "nmpc"

    def __init__(self, model: Model, lin: Any, tp: TrimPoint, settings: NMPCSettings, *,
                 airspeed_filter: AirspeedFilterSettings | None = None) -> None:
        self._args = (model, lin, tp, settings)
        self._asf = airspeed_filter
        self.settings = settings
        self.dt = float(self.settings.dt)
        self.airspeed_filter = AirspeedFilter(self.dt, airspeed_filter)
        self.model, self.lin, self.tp = model, lin, tp
        self.solver = self._make_solver()
        self.prob: NMPCProblem = self.solver.prob
        self.aug = self.prob.aug
        self.x0 = np.asarray(lin.x0, dtype=float).copy()
        self.u0 = np.asarray(lin.u0, dtype=float).copy()
        self._si = list(self.prob.states)
        self._ipsi = self._si.index(int(X.PSI))
        self._w0 = self.prob.servo_rest @ self.u0
        self._lim = self.settings.limits.arrays()
        if self.settings.delay_compensation:  # the shooting interval, compiled, through its buffer interface
            nz = self.prob.nz
            self._zd, self._ud, self._pd, self._zn = np.zeros(nz), np.zeros(self.prob.nu), np.zeros(NP), np.zeros(nz)
            self._dbuf, self._deval = dyn_function(self.prob, bool(self.settings.jit and compiler())).buffer()
            for i, a in enumerate((self._zd, self._ud, self._pd)):
                self._dbuf.set_arg(i, memoryview(a))
            self._dbuf.set_res(0, memoryview(self._zn))
        self._s = self._fresh()
        self.reset()

    def _make_solver(self) -> Any:
        key = "rti:" + problem_key(self.model, self.lin, self.tp, self.settings)
        jit = bool(self.settings.jit and compiler() is not None)
        hit = PROBLEM_CACHE.get(key + str(jit))
        if hit is None:
            prob = NMPCProblem(self.model, self.lin, self.tp, self.settings)
            hit = PROBLEM_CACHE[key + str(jit)] = (prob, prep_function(prob, jit), warm_function(prob, jit))
        return RTISolver(*hit)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle the design inputs only (the model by its parameters; no compiled function, no solver)."""
        model, lin, tp, settings = self._args
        return {"aircraft": model.aircraft, "opts": model.opts, "lin": lin, "tp": tp, "settings": settings,
                "airspeed_filter": self._asf}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild from the design inputs (compiled functions from the process cache or compiled anew)."""
        model = Model(state["aircraft"], state["opts"])
        self.__init__(model, state["lin"], state["tp"], state["settings"],  # type: ignore[misc]
                      airspeed_filter=state.get("airspeed_filter"))

    def _fresh(self) -> _NMPCRuntime:
        wind = np.array(self.settings.steady_wind)
        tp_wind = np.asarray(getattr(self.tp, "wind", np.zeros(3)), dtype=float)
        if self.settings.wind_estimate and np.any(tp_wind):
            wind = tp_wind.copy()  # a run that starts at a trim in wind starts with that wind estimated
        return _NMPCRuntime(xi=np.zeros(len(self.prob.tracked)), u_prev=self.u0.copy(), wind=wind,
                            w=self.prob.servo_rest @ self.u0)

    @property
    def last_info(self) -> dict[str, Any]:
        """Solver information of the last step (see :attr:`RTISolver.last_info`)."""
        return self.solver.last_info

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators, wind estimate, airspeed filter, warm start and counters; restart the trajectory at
        the trim."""
        self.airspeed_filter.reset()
        self._s = self._fresh()
        z_init = self.prob.shooting_state(self.x0[self._si], self._s.w, np.zeros(len(self.prob.tracked)))
        self.solver.reset(z_init, self.u0)
        self._p = self._params(np.array([-self.x0[X.PD], self.x0[X.PSI], self.tp.Va, 0.0]))
        self._prepare()

    def _params(self, ref_eff: FloatArray) -> FloatArray:
        xss, self._u_ss = self.prob.target(float(ref_eff[2]))
        return stage_param(self._s.wind, ref_eff, xss)

    def _prepare(self, shift: bool = False) -> None:
        self.solver.prepare(self._p, self._u_ss, self._s.u_prev, shift=shift)

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        y, ref = checked_step_inputs(y, ref)
        s, a, st, asf = self._s, self.aug, self.settings, self.airspeed_filter
        if asf.settings.enabled:
            y = asf.apply(y)  # filtered airspeed (ground-relative body velocities: the prediction has the wind)
        if st.wind_estimate:
            if asf.settings.enabled:  # one estimate of the air mass for the fed-back and the predicted airspeed
                s.wind = asf.wind
            else:
                k = 1.0 - math.exp(-self.dt / st.wind_tau)
                s.wind = s.wind + k * (wind_from_observation(y) - s.wind)
        tracked = a.sub.tracked
        e_raw = tracking_errors(y, ref, tracked)
        e = st.error_limits.clip(e_raw, tracked)
        y_t = np.array([-y[Obs.PD], y[Obs.CHI], y[Obs.VA], y[Obs.BETA]])
        ref_eff = ref[:4].copy()  # Ref order is the errors' order (altitude, course, airspeed, sideslip)
        it = self.prob.it
        ref_eff[it] = y_t[it] - e  # the clipped errors' references; an untracked sideslip keeps its reference
        p = self._params(ref_eff)
        z_pred = self.solver.Zb[0]
        z_meas = self.prob.shooting_state(y[self._si], s.w, s.xi)
        ipsi = self._ipsi
        z_meas[ipsi] = z_pred[ipsi] + math.remainder(z_meas[ipsi] - z_pred[ipsi], 2.0 * math.pi)
        if st.delay_compensation:  # the state when this sample's command will act: one interval under u_prev
            self._zd[:], self._ud[:], self._pd[:] = z_meas, s.u_prev, p
            self._deval()
            z_meas = self._zn.copy()
        # the linear MPC's coordinates, for the LQR fallback
        # (the servo states as deviations from their rest at the trim input)
        dxs = np.concatenate([state_deviation(y, self.x0)[self._si], s.w - self._w0])
        du_prev = s.u_prev - a.u0
        r_lin = a.Ct @ dxs + a.Dt @ du_prev - e
        plan = self.solver.feedback(z_meas, p, self._u_ss, np.concatenate([dxs, s.xi]), r_lin, du_prev)
        u_cmd = a.u0 + plan.u[0]
        u, sign = saturate(u_cmd, s.u_prev, st.limits, self.dt)
        lo, hi, rate = self._lim
        tol = 2.0 * st.osqp.bound_margin + 1e-6
        at_hi = u_cmd >= np.minimum(hi, s.u_prev + rate * self.dt) - tol
        at_lo = u_cmd <= np.maximum(lo, s.u_prev - rate * self.dt) + tol
        sign = np.where(sign != 0.0, sign, np.where(at_hi, 1.0, np.where(at_lo, -1.0, 0.0)))
        s.xi = conditional_integrate(s.xi, st.error_limits.integrable(e_raw, tracked), self.dt, a.K[:, a.nx:], sign)
        if self.prob.ni:  # the servo predictor, driven by the command that acts over the next sample
            s.w = self.prob.servo_Ad @ s.w + self.prob.servo_Bd @ (s.u_prev if st.delay_compensation else u)
        s.u_prev = u
        s.steps += 1
        self._p = p
        self._prepare(shift=True)
        return u.copy()

    def stats(self) -> dict[str, Any]:
        """``{"fallbacks", "solves", "iters_median", ..., "rti_prep_median_s", ...}``."""
        out = self.solver.solver_stats()
        out.update(self.solver.timing_stats())
        out["steps"] = self._s.steps
        return out

