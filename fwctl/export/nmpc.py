"""The nonlinear MPC (``fwctl export --controller nmpc``) as C: its CasADi linearization, pre- and
post-processing, the RTI's bookkeeping around the QP and OSQP's generated code.

One step of :meth:`fwctl.design.nmpc.NMPCController.step` (SQP-RTI on OSQP, no delay compensation) is, in order:

1. ``fwctl_nmpc_pre(s, y, ref, c) -> (z_meas, wind, ref_eff, v, e_raw, s_mid, flag)``
   (:func:`fwctl.design.nmpc_law.pre_function`, a
   CasADi expression exported by ``casadi.CodeGenerator``): the airspeed filter (its one definition,
   :func:`fwctl.design.airspeed_filter.filter_step`), the wind of the prediction, the clipped tracking errors and
   the references they give, the measured shooting state and the linear MPC's data vector ``v = (z0, r, du_prev)``
   of the fallback; in C the steady-state target (the trim table interpolated in airspeed,
   :meth:`fwctl.design.nmpc_problem.NMPCProblem.target`), the stage parameters and the heading unwrapped to the
   prediction's;
2. the feedback phase of :meth:`fwctl.design.nmpc.RTISolver.feedback` in C: the change of the references since the
   preparation applied to the QP's vectors, the initial-value rows, the warm start (the free response, the generated
   ``fwctl_nmpc_warm`` = :func:`fwctl.design.nmpc_problem.warm_function`), OSQP's solve and the first move clipped to
   the hard limits; on a failed solve the fallbacks of :class:`fwctl.design.mpc.PlanFallback` (the shifted last
   plan, then the unconstrained first move ``du = L v``, :func:`fwctl.export.mpc.first_move_map`);
3. ``mpc_post`` of the linear MPC (:mod:`fwctl.design.mpc_law`, the same saturation, saturation sides and
   conditional integration as the NMPC's step);
4. the preparation phase of :meth:`fwctl.design.nmpc.RTISolver.prepare` for the next sample in C: the last solution
   taken over (the plan checked and projected onto the hard limits), the trajectory shifted, the linearization --
   the generated ``fwctl_nmpc_prep``, the Python NMPC's :func:`fwctl.design.nmpc_problem.prep_function` (one model:
   the stages of the 6-DOF model's RK4 step and their Gauss-Newton blocks) -- scattered into the QP's fixed
   sparsity pattern (:func:`fwctl.design.nmpc_qp.rti_pattern`, positions as constant data) and OSQP's matrices
   updated (``osqp_update_data_mat``: Ruiz equilibration and the KKT factorization again).

The QP solver is the Python NMPC's own: OSQP, from the code its Python package generates (``OSQP.codegen`` with
``parameters="matrices"``, embedded mode 2: the workspace as static data, matrices updatable, no allocation at
all), set up as the Python controller sets it up, with its settings. Both twins run the same OSQP release on the
same sparse QP and the same call sequence (update, warm start, solve), so they agree to round-off while OSQP takes
the same iterations; a solve that stops one termination check (3 iterations) earlier or later moves the first
move by up to OSQP's tolerance (``eps_abs = eps_rel = 1e-3``; ``tests/test_export_nmpc.py``).

Why OSQP and not DAQP on the condensed QP (the linear MPC's export solver), measured on 400 recorded QPs of the
Python NMPC (climbing turn, N = 20; states eliminated: 120 variables, 160 general rows; one sitting, machine load
8-10): the condensed Hessian changes every sample, so DAQP sets up (factorizes) anew each time -- 0.80 ms at the
median before its first iteration, 1.13 / 1.27 ms with the solve (Aerosonde / Cessna, cold) -- while OSQP's warm
solve took 0.16 ms on the Aerosonde (3 iterations) and 5.4 ms on the Cessna (48 iterations at the median), and the
condensing itself would come on top. DAQP would win only where OSQP needs many iterations, and it would change the
Python NMPC's QP solutions (first moves off OSQP's by up to 3.6e-2, OSQP's inexactness), a redesign of the NMPC rather
than its export; so the export keeps the Python NMPC's solver, and the twins are the same controller.

Where the C step goes (issue 27's target: <= 300 us median). ``fwctl bench --sections export`` (climbing turn, 30 s) at
a load of 0.2: median 459 / 1212 us (Aerosonde / Cessna). Each phase timed in thread CPU time inside the step (mean over
the run, a load of 10, so somewhat above the idle machine's): the linearization ``fwctl_nmpc_prep`` 102 / 130 us, OSQP's
matrix update 250 / 298 us (Ruiz equilibration and the numeric LDL' factorization of the 988 x 988 KKT matrix: 11,271
nonzeros in L, ~226,000 multiply-adds), the solve 176 / 2544 us (3.8 / 63 ADMM iterations at the mean, 40-46 us each:
two triangular solves over L and the products with A, A' and P). The preparation alone (~370 us) is above the target,
whatever the iterations: OSQP on this sparse QP cannot meet it at N = 20 on this machine; that needs a solver exploiting
the stage structure with dense block kernels or a smaller QP (the same export at N = 10: 233 / 776 us, load 5). A timing
probe of a dense Riccati recursion of this structure (N = 20, 14 states, 4 inputs; plain C loops, best of 2000 at a load
of 10): 44-51 us a factorization and 6-7 us a solve at -O3 / -O2 (25 / 5 us with -march=native), against QDLDL's ~170 us
and ~22 us (perf, mean over the bench run at low load: the factorization, and the triangular solves of one ADMM
iteration) -- the work of one OSQP-like iteration on the stage structure, not a QP solver. One Ruiz iteration instead of
two (with the RTI's regularization raised to 2.0, which that needs, see :func:`fwctl.design.registry.nmpc_settings`)
took the Cessna to 0.68-0.70 ms (from 1.9-2.1 ms in the same sitting at a load of 9; its QP iterations median 42-60 ->
9) and the Aerosonde from 0.46 to 0.44 ms, but is not the default: the Cessna's closed loops (course step, climbing
turn) then amplify round-off (1e-14 on the observations -> 0.1-0.2 rad in the commands after 6-11 s), so this export and
its Python twin part by 0.24 rad (``tests/test_export_nmpc.py``).

``fwctl_step`` returns 0 on a solved QP, 1 when the shifted last plan was applied and 2 for the unconstrained first
move (the Python controller counts both in ``stats()["fallbacks"]``).
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.export.c_source import MAKEFILE_LIBRARIES, c_array, c_ints, renamed
from fwctl.export.mpc import first_move_map

__all__ = ["NMPCExport", "OSQP_VERSION", "nmpc_export", "write_nmpc"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
_INF = 1e30


def _osqp_version() -> str:
    try:
        import osqp
    except ImportError:  # pragma: no cover - osqp is a dependency of the NMPC
        return "unknown"
    return str(getattr(osqp, "__version__", "unknown"))


#: The OSQP release whose generated code the export carries (the Python NMPC's solver).
OSQP_VERSION = _osqp_version()


@dataclass(frozen=True)
class NMPCExport:
    """What the C NMPC needs of a designed :class:`~fwctl.design.nmpc.NMPCController`.

    Attributes
    ----------
    functions : tuple of casadi.Function
        ``fwctl_nmpc_pre``, ``fwctl_nmpc_prep``, ``fwctl_nmpc_warm``, ``fwctl_nmpc_post``.
    consts, s0 : ndarray
        The constants of pre- and post-processing and the state after ``fwctl_init``.
    keep : tuple of int
        State entries ``fwctl_reset`` keeps (the airspeed filter's wind, when it is on).
    state_names : tuple of str
    ints, reals : dict of str to ndarray
        The QP's pattern maps and the RTI's constant data, by their C names (see :data:`_SOURCE`).
    dims : dict of str to int
        ``N``, ``NZ``, ``NT``, ``NS``, ``NPV`` (stage parameters), ``NPA``, ``QN``, ``QM`` (QP variables and rows) ...
    osqp : Any
        The Python controller's ``osqp.OSQP`` object, set up (its code is generated into the export).
    settings : dict
        OSQP's settings (``OSQPSettings.as_kwargs``).
    dt : float
        Sample period [s].
    """

    functions: tuple[ca.Function, ...]
    consts: FloatArray
    s0: FloatArray
    keep: tuple[int, ...]
    state_names: tuple[str, ...]
    ints: dict[str, IntArray]
    reals: dict[str, FloatArray]
    dims: dict[str, int]
    osqp: Any
    settings: dict[str, Any]
    dt: float


def nmpc_export(ctrl: Any) -> NMPCExport:
    """The data of :class:`NMPCExport` for a designed (and freshly reset) NMPC controller.

    Raises
    ------
    ValueError
        If the controller compensates a computation delay, solves its QPs with another solver than OSQP, does
        not warm-start OSQP, or its OSQP has no code generation: those are not exported.
    """
    from fwctl.design.mpc_law import mpc_functions, state_layout
    from fwctl.design.nmpc_law import pre_function
    from fwctl.design.nmpc_problem import NP, NP_AFF, PREP_OUTPUTS, prep_function, warm_function
    from fwctl.model.state import NU, X

    st, solver, prob = ctrl.settings, ctrl.solver, ctrl.prob
    if st.delay_compensation:
        raise ValueError("the nmpc export has no delay compensation (NMPCSettings.delay_compensation=False)")
    if st.qp_solver != "osqp":
        raise ValueError(f"the nmpc export solves its QPs with OSQP (NMPCSettings.qp_solver='osqp'), not "
                         f"{st.qp_solver!r}: the C twin of a {st.qp_solver} NMPC would fly another solver")
    if not st.osqp.warm_start or st.osqp.time_limit is not None or st.osqp.polish:
        raise ValueError("the nmpc export needs OSQP warm-started, without a time limit and without polishing")
    if solver._prob is None or not hasattr(solver._prob, "codegen"):
        raise ValueError("the nmpc export needs OSQP >= 1.0 with code generation, set up by the controller")
    L, a = solver.lay, prob.aug
    N, nz, nu, ns = L.N, L.nz, L.nu, L.ns
    tracked = tuple(prob.tracked)
    states = tuple(int(i) for i in prob.states)
    nt = len(tracked)
    filt = ctrl.airspeed_filter
    filter_on = bool(filt.settings.enabled)
    wind_mode = ("filter" if filter_on else "lowpass") if st.wind_estimate else "steady"
    ni = int(prob.ni)
    pre = pre_function(states, tracked, tuple(int(i) for i in prob.it), wind_mode, filter_on, ni)
    post = renamed(mpc_functions(states, tuple(range(NU)), tracked, compiled=False, ni=ni)[1], "fwctl_nmpc_post")
    prep = renamed(prep_function(prob, False), "fwctl_nmpc_prep")
    warm = renamed(warm_function(prob, False), "fwctl_nmpc_warm")
    lo, hi, rate = st.limits.arrays()
    elim = np.array([getattr(st.error_limits, t) for t in tracked], dtype=float)
    tol = 2.0 * st.osqp.bound_margin + 1e-6
    consts = np.concatenate([np.asarray(v, dtype=float).ravel() for v in (
        ctrl.x0, a.u0, lo, hi, rate * ctrl.dt, elim, a.Ct, a.Dt, a.K[:, a.nx:],
        [ctrl.dt, tol, float(filter_on), filt.blend, float(filt.startup_samples), 0.0], prob.servo_Ad, prob.servo_Bd,
        [1.0 - math.exp(-ctrl.dt / st.wind_tau)], st.steady_wind, prob.servo_rest @ ctrl.u0)])  # fmt: skip
    names = state_layout(tracked, ni)
    if consts.size != pre.size1_in(3) or len(names) != pre.size1_in(0):
        raise RuntimeError("internal error: the nmpc export's constants or state do not match fwctl_nmpc_pre's layout")
    s0 = np.zeros(len(names))
    s0[nt : nt + NU] = ctrl.u0
    fresh = ctrl._fresh()
    if not filter_on:  # the NMPC's own estimate (or the steady wind) restarts at the design's wind on a reset
        s0[nt + NU : nt + NU + 3] = fresh.wind
    keep = tuple(names.index(k) for k in ("wind_n", "wind_e", "wind_d")) if filter_on else ()
    # the RTI's data: pattern maps (positions in OSQP's CSC data), constant parts, bounds
    sl = solver._sl
    off = {name: int(sl[name].start) for name in PREP_OUTPUTS}
    n_out = int(sl[PREP_OUTPUTS[-1]].stop)
    Mu = np.asarray(solver._Mu, dtype=float)
    rows = [np.flatnonzero(Mu[i]) for i in range(Mu.shape[0])]
    p_init = np.asarray(ctrl._p, dtype=float)
    u_ss_init = np.asarray(ctrl._u_ss, dtype=float)
    z_init = prob.shooting_state(ctrl.x0[list(states)], prob.servo_rest @ ctrl.u0, np.zeros(nt))
    ints = {
        "rti_P_dyn": solver._P_dyn, "rti_P_diag": solver._P_diag, "rti_A_dst": solver._A_dst,
        "rti_A_src": solver._A_src, "rti_shift_y": solver.shift_y,
        "rti_Mu_p": np.concatenate([[0], np.cumsum([len(r) for r in rows])]), "rti_Mu_j": np.concatenate(rows),
    }  # fmt: skip
    reals = {
        "rti_P0": solver._P_val, "rti_A0": solver._A_val, "rti_lm": solver._lm, "rti_q0": solver._q,
        "rti_l0": solver._l, "rti_u0": solver._u, "rti_Mu_x": np.concatenate([Mu[i, r] for i, r in enumerate(rows)]),
        "rti_R": prob.R, "rti_Rd": prob.Rd, "rti_umin": prob.u_min + solver._mg, "rti_umax": prob.u_max - solver._mg,
        "rti_rs": solver._rs, "rti_slo": solver._slo_t, "rti_shi": solver._shi_t, "rti_dF": prob.dF_dpa,
        "rti_lo_u": solver.lo_u, "rti_hi_u": solver.hi_u, "rti_step": solver.rate_step, "rti_aug_u0": a.u0,
        "rti_Lfb": first_move_map(a, N), "rti_table": prob.target_table, "rti_umin_t": prob.u_min,
        "rti_umax_t": prob.u_max, "rti_z_init": z_init, "rti_p_init": p_init, "rti_uss_init": u_ss_init,
        "rti_u_init": ctrl.u0,
    }  # fmt: skip
    if not np.all(np.isfinite(reals["rti_Lfb"])):
        raise ValueError("the NMPC's unconstrained first move is not finite")
    reals = {k: np.ascontiguousarray(v, dtype=float) for k, v in reals.items()}
    ints = {k: np.ascontiguousarray(v, dtype=np.intp) for k, v in ints.items()}
    dims = {
        "N": N, "NZ": nz, "NT": nt, "NSOFT": ns, "NPV": NP, "NPA": NP_AFF, "QN": L.n, "QM": L.m, "IU": L.iu,
        "IS": L.is_, "IIN": L.iin, "IRATE": L.irate, "ISH": L.ish, "ISL": L.isl, "ISS": L.iss,
        "NNZP": int(solver.P.nnz), "NNZA": int(solver.A.nnz), "NOUT": n_out, "NV": nz + nt + nu,
        "NTAB": int(prob.target_table.shape[0]), "IPSI": states.index(int(X.PSI)), "NPDYN": len(solver._P_dyn),
        "NPDIAG": len(solver._P_diag), "NADYN": len(solver._A_dst), "NMU": int(ints["rti_Mu_p"][-1]),
        "O_P": int(solver._sl_P.start), "O_G": int(solver._sl_g.start), "O_GP": int(solver._sl_Gp.start),
        "O_SOFT": int(solver._sl_soft.start), "O_F": off["F"], "O_JA": off["Ja"],
        "ACCEPT_INACCURATE": int(bool(st.osqp.accept_inaccurate)),
    }  # fmt: skip
    return NMPCExport(functions=(pre, prep, warm, post), consts=consts, s0=s0, keep=keep, state_names=tuple(names),
                      ints=ints, reals=reals, dims=dims, osqp=solver._prob, settings=st.osqp.as_kwargs(),
                      dt=float(ctrl.dt))  # fmt: skip


_SOURCE = """/* fwctl exported controller: nmpc for {aircraft} (design {hash}). Generated by fwctl export.
 * One step (SQP-RTI): fwctl_nmpc_pre (CasADi) -> the feedback phase (the QP's vectors, the warm start
 * fwctl_nmpc_warm, OSQP) -> fwctl_nmpc_post (CasADi) -> the preparation of the next sample (the plan taken over and
 * shifted, the linearization fwctl_nmpc_prep scattered into OSQP's matrices). See fwctl.export.nmpc. */
#include <math.h>
#include <string.h>

#include "fwctl_controller.h"
#include "fwctl_law.h"
#include "osqp.h"
#include "fwctl_workspace.h"

#define NS {ns}
#define NC {nc}
#define NUM 4
{defines}
#define NCOL (1 + 3 + NUM)
#define TWO_PI 6.283185307179586

/* the design: constants of pre- and post-processing, the state after fwctl_init */
static const double fwctl_c[NC] = {{
    {consts}
}};
static const double fwctl_s0[NS] = {{
    {s0}
}};
static const int fwctl_keep[{nkeep_arr}] = {{{keep}}};  /* kept by fwctl_reset: the airspeed filter's wind */
static const int rti_oo[{nout}] = {{{oo}}};  /* offsets of fwctl_nmpc_prep's outputs in rti_o */

/* the RTI's constant data: positions of the linearization's values in OSQP's CSC data, constant parts, bounds */
{data}

/* runtime memory, all static (OSQP's workspace is static data of fwctl_workspace.c) */
static double fwctl_s[2][NS];
static int fwctl_cur;
static double st_zm[NZ], st_wind[3], st_ref[4], st_v[NV], st_e[NT], st_mid[NS], st_flag, st_du[NUM], st_u[NUM];
static double st_p[NPV], st_uss[NUM], st_xss[3];
static const casadi_real *fwctl_arg[{sz_arg}];
static casadi_real *fwctl_res[{sz_res}];
static casadi_int fwctl_iw[{sz_iw}];
static casadi_real fwctl_w[{sz_w}];
static double rti_Z[(N + 1) * NZ], rti_U[N * NUM], rti_sbar[N * NSOFT], rti_y[QM], rti_xw[QN], rti_defect[N * NZ];
static double rti_gap[NZ], rti_o[NOUT], rti_Pd[NNZP], rti_Ad[NNZA], rti_q[QN], rti_l[QM], rti_u[QM];
static double fb_q[QN], fb_l[QM], fb_u[QM], rti_rate[N * NUM], rti_pprep[NPV], rti_ussprep[NUM];
static double pend_x[QN], pend_y[QM], pend_duprev[NUM], plan_good[N * NUM], plan_tmp[N * NUM];
static int pend, rti_ready, have_good, plan_age;
#ifdef FWCTL_QP_FAIL_PERIOD
static long qp_solves;
#endif

static double fmax2(double a, double b) {{ return b > a ? b : a; }}
static double fmin2(double a, double b) {{ return b < a ? b : a; }}

/* NMPCProblem.target: steady level flight at va [m/s], interpolated in the trim table (held beyond it) */
static void target(double va, double *xss, double *uss) {{
    int idx = 0, i, j;
    double w;
    while (idx < NTAB && rti_table[idx * NCOL] < va) ++idx; /* numpy.searchsorted (left) */
    i = idx - 1;
    if (i > NTAB - 2) i = NTAB - 2;
    if (i < 0) i = 0;
    w = (va - rti_table[i * NCOL]) / (rti_table[(i + 1) * NCOL] - rti_table[i * NCOL]);
    w = fmin2(fmax2(w, 0.0), 1.0);
    for (j = 0; j < 3 + NUM; ++j) {{
        double v = (1.0 - w) * rti_table[i * NCOL + 1 + j] + w * rti_table[(i + 1) * NCOL + 1 + j];
        if (j < 3) xss[j] = v;
        else uss[j - 3] = fmin2(fmax2(v, rti_umin_t[j - 3]), rti_umax_t[j - 3]);
    }}
}}

/* PlanFallback: the plan's largest violation of the hard limits, its projection onto them (sequential clipping) */
static double plan_violation(const double *up, const double *du_prev) {{
    double viol = 0.0;
    int k, i;
    for (k = 0; k < N; ++k)
        for (i = 0; i < NUM; ++i) {{
            double x = up[k * NUM + i], d = x - (k ? up[(k - 1) * NUM + i] : du_prev[i]);
            viol = fmax2(viol, fmax2(fmax2(x - rti_hi_u[i], rti_lo_u[i] - x), fabs(d) - rti_step[i]));
        }}
    return viol;
}}

static void project(const double *up, const double *du_prev, double *out) {{
    int k, i;
    for (i = 0; i < NUM; ++i) {{
        double prev = fmin2(fmax2(du_prev[i], rti_lo_u[i]), rti_hi_u[i]);
        for (k = 0; k < N; ++k) {{
            prev = fmin2(fmax2(up[k * NUM + i], fmax2(rti_lo_u[i], prev - rti_step[i])),
                         fmin2(rti_hi_u[i], prev + rti_step[i]));
            out[k * NUM + i] = prev;
        }}
    }}
}}

/* a failed solve: the shifted last good plan (1) while it lasts, else the unconstrained first move (2), projected */
static int fallback(const double *v, const double *du_prev) {{
    int k, i, j;
    ++plan_age;
    if (have_good && plan_age < N) {{
        for (k = 0; k < N; ++k) {{
            int src = k + plan_age < N ? k + plan_age : N - 1;
            for (i = 0; i < NUM; ++i) plan_tmp[k * NUM + i] = plan_good[src * NUM + i];
        }}
        project(plan_tmp, du_prev, plan_tmp);
        return 1;
    }}
    for (i = 0; i < NUM; ++i) {{
        double du = 0.0;
        for (j = 0; j < NV; ++j) du += rti_Lfb[i * NV + j] * v[j];
        for (k = 0; k < N; ++k) plan_tmp[k * NUM + i] = du;
    }}
    project(plan_tmp, du_prev, plan_tmp);
    return 2;
}}

/* RTISolver._commit: the last accepted solution becomes the trajectory, its plan checked and projected */
static void commit(void) {{
    int i;
    if (!pend) return;
    pend = 0;
    for (i = 0; i < IU; ++i) rti_Z[i] += pend_x[i];
    for (i = 0; i < N * NUM; ++i) rti_U[i] += pend_x[IU + i];
    for (i = 0; i < N * NSOFT; ++i) rti_sbar[i] = pend_x[IS + i];
    for (i = 0; i < N * NUM; ++i) plan_tmp[i] = rti_U[i] - rti_aug_u0[i % NUM];
    if (plan_violation(plan_tmp, pend_duprev) > 0.0) project(plan_tmp, pend_duprev, plan_good);
    else memcpy(plan_good, plan_tmp, sizeof plan_good);
    have_good = 1;
    plan_age = 0;
    for (i = 0; i < N * NUM; ++i) rti_U[i] = rti_aug_u0[i % NUM] + plan_good[i];
    for (i = 0; i < QM; ++i) rti_y[i] = pend_y[rti_shift_y[i]];
}}

/* RTISolver.prepare: linearize at the (shifted) trajectory and update OSQP's matrices; 1 when ready */
static int prepare(const double *p, const double *uss, const double *u_prev, int shift) {{
    int i, j, k;
    double sum = 0.0;
    commit();
    if (shift) {{
        memmove(rti_Z, rti_Z + NZ, sizeof(double) * N * NZ);
        memmove(rti_U, rti_U + NUM, sizeof(double) * (N - 1) * NUM);
        memmove(rti_sbar, rti_sbar + NSOFT, sizeof(double) * (N - 1) * NSOFT);
    }}
    fwctl_arg[0] = rti_Z;
    fwctl_arg[1] = rti_U;
    fwctl_arg[2] = p;
    for (i = 0; i < {nout}; ++i) fwctl_res[i] = rti_o + rti_oo[i];
    rti_ready = 0;
    if (fwctl_nmpc_prep(fwctl_arg, fwctl_res, fwctl_iw, fwctl_w, 0)) return 0;
    for (i = 0; i < NOUT; ++i) sum += rti_o[i];
    if (!isfinite(sum)) return 0; /* a NaN / inf in the linearization */
    for (i = 0; i < NPDYN; ++i) rti_Pd[rti_P_dyn[i]] = rti_o[O_P + i];
    for (i = 0; i < NPDIAG; ++i) rti_Pd[rti_P_diag[i]] *= rti_lm[i];
    for (i = 0; i < NADYN; ++i) rti_Ad[rti_A_dst[i]] = rti_o[rti_A_src[i]];
    for (i = 0; i < IU; ++i) rti_q[i] = rti_o[O_G + i];
    for (i = 0; i < N * NUM; ++i) {{ /* the input block of the gradient: Mu U - R u_ss (tiled) - Rd u_prev */
        double acc = 0.0;
        for (k = rti_Mu_p[i]; k < rti_Mu_p[i + 1]; ++k) acc += rti_Mu_x[k] * rti_U[rti_Mu_j[k]];
        acc -= uss[i % NUM] * rti_R[i % NUM];
        if (i < NUM) acc -= rti_Rd[i] * u_prev[i];
        rti_q[IU + i] = acc;
    }}
    for (i = 0; i < N * NUM; ++i) rti_rate[i] = rti_U[i] - (i < NUM ? u_prev[i] : rti_U[i - NUM]);
    for (i = 0; i < N * NZ; ++i) {{
        rti_defect[i] = rti_o[O_F + i] - rti_Z[NZ + i];
        rti_l[NZ + i] = -rti_defect[i];
        rti_u[NZ + i] = rti_l[NZ + i];
    }}
    for (i = 0; i < N * NUM; ++i) {{
        j = i % NUM;
        rti_l[IIN + i] = rti_umin[j] - rti_U[i];
        rti_u[IIN + i] = rti_umax[j] - rti_U[i];
        rti_l[IRATE + i] = -rti_rs[j] - rti_rate[i];
        rti_u[IRATE + i] = rti_rs[j] - rti_rate[i];
    }}
    for (i = 0; i < N * NSOFT; ++i) {{
        rti_u[ISH + i] = rti_shi[i] - rti_o[O_SOFT + i];
        rti_l[ISL + i] = rti_slo[i] - rti_o[O_SOFT + i];
    }}
    memcpy(rti_pprep, p, sizeof rti_pprep);
    memcpy(rti_ussprep, uss, sizeof rti_ussprep);
    rti_ready = osqp_update_data_mat(&fwctl_solver, rti_Pd, OSQP_NULL, NNZP, rti_Ad, OSQP_NULL, NNZA) == 0;
    return rti_ready;
}}

/* RTISolver.feedback: the measured state in, OSQP's solve, the first move du0 (deviation from trim) */
static int feedback(const double *zm, const double *p, const double *uss, const double *v) {{
    const double *du_prev = v + NZ + NT;
    int i, k, a, ok = 0, rc;
    if (rti_ready) {{
        double dp[NPA], duss[NUM];
        int moved = 0, dmoved = 0;
        OSQPInt sv;
        for (a = 0; a < NPA; ++a) {{
            dp[a] = p[NPV - NPA + a] - rti_pprep[NPV - NPA + a];
            if (a == 1) dp[a] = remainder(dp[a], TWO_PI);
            moved |= dp[a] != 0.0;
        }}
        memcpy(fb_q, rti_q, sizeof fb_q);
        memcpy(fb_l, rti_l, sizeof fb_l);
        memcpy(fb_u, rti_u, sizeof fb_u);
        if (moved) {{ /* the references (or their steady state) moved since the preparation: applied exactly */
            const double *Gp = rti_o + O_GP;
            for (k = 0; k <= N; ++k)
                for (i = 0; i < NZ; ++i) {{
                    double acc = 0.0;
                    for (a = 0; a < NPA; ++a) acc += dp[a] * Gp[(k * NPA + a) * NZ + i];
                    fb_q[k * NZ + i] += acc;
                }}
            for (i = 0; i < NZ; ++i) {{
                double dF = 0.0;
                for (a = 0; a < NPA; ++a) dF += rti_dF[i * NPA + a] * dp[a];
                for (k = 0; k < N; ++k) {{
                    fb_l[NZ + k * NZ + i] -= dF;
                    fb_u[NZ + k * NZ + i] -= dF;
                }}
            }}
        }}
        for (i = 0; i < NUM; ++i) {{
            duss[i] = uss[i] - rti_ussprep[i];
            dmoved |= duss[i] != 0.0;
        }}
        if (dmoved)
            for (k = 0; k < N; ++k)
                for (i = 0; i < NUM; ++i) fb_q[IU + k * NUM + i] -= duss[i] * rti_R[i];
        for (i = 0; i < NZ; ++i) {{
            rti_gap[i] = zm[i] - rti_Z[i];
            fb_l[i] = fb_u[i] = -rti_gap[i];
        }}
        fwctl_arg[0] = rti_o + O_JA; /* the warm start: the free response of the gap, slacks as planned */
        fwctl_arg[1] = rti_defect;
        fwctl_arg[2] = rti_gap;
        fwctl_res[0] = rti_xw;
        if (fwctl_nmpc_warm(fwctl_arg, fwctl_res, fwctl_iw, fwctl_w, 0)) return -2;
        memcpy(rti_xw + IS, rti_sbar, sizeof rti_sbar);
        if (osqp_update_data_vec(&fwctl_solver, fb_q, fb_l, fb_u) == 0) {{
            osqp_warm_start(&fwctl_solver, rti_xw, rti_y);
            osqp_solve(&fwctl_solver);
            sv = fwctl_solver.info->status_val;
            ok = sv == OSQP_SOLVED || (ACCEPT_INACCURATE && sv == OSQP_SOLVED_INACCURATE);
#ifdef FWCTL_QP_FAIL_PERIOD /* fault injection (tests): the n-th solve since fwctl_init fails if n % PERIOD >= FROM */
            if (qp_solves++ % FWCTL_QP_FAIL_PERIOD >= FWCTL_QP_FAIL_FROM) ok = 0;
#endif
            for (i = 0; ok && i < QN; ++i) ok = isfinite(fwctl_solver.solution->x[i]);
        }}
    }}
    if (ok) {{
        const double *x = fwctl_solver.solution->x;
        for (i = 0; i < NUM; ++i) {{
            double prev = fmin2(fmax2(du_prev[i], rti_lo_u[i]), rti_hi_u[i]);
            double u0 = rti_U[i] + x[IU + i] - rti_aug_u0[i];
            st_du[i] = fmin2(fmax2(u0, fmax2(rti_lo_u[i], prev - rti_step[i])), fmin2(rti_hi_u[i], prev + rti_step[i]));
        }}
        memcpy(pend_x, x, sizeof pend_x);
        memcpy(pend_y, fwctl_solver.solution->y, sizeof pend_y);
        memcpy(pend_duprev, du_prev, sizeof pend_duprev);
        pend = 1;
        return 0;
    }}
    rc = fallback(v, du_prev);
    for (i = 0; i < N * NUM; ++i) rti_U[i] = rti_aug_u0[i % NUM] + plan_tmp[i];
    if (!rti_ready)
        for (k = 0; k <= N; ++k) memcpy(rti_Z + k * NZ, zm, sizeof(double) * NZ);
    memset(rti_y, 0, sizeof rti_y);
    memcpy(st_du, plan_tmp, sizeof st_du);
    return rc;
}}

/* RTISolver.reset and the first preparation (NMPCController.reset) */
static void restart(void) {{
    int k;
    if (ADAPTIVE_RHO) osqp_update_rho(&fwctl_solver, QP_RHO);
    for (k = 0; k <= N; ++k) memcpy(rti_Z + k * NZ, rti_z_init, sizeof(double) * NZ);
    for (k = 0; k < N; ++k) memcpy(rti_U + k * NUM, rti_u_init, sizeof(double) * NUM);
    memset(rti_sbar, 0, sizeof rti_sbar);
    memset(rti_y, 0, sizeof rti_y);
    memset(rti_xw, 0, sizeof rti_xw);
    memcpy(rti_Pd, rti_P0, sizeof rti_Pd);
    memcpy(rti_Ad, rti_A0, sizeof rti_Ad);
    memcpy(rti_q, rti_q0, sizeof rti_q);
    memcpy(rti_l, rti_l0, sizeof rti_l);
    memcpy(rti_u, rti_u0, sizeof rti_u);
    pend = 0;
    have_good = 0;
    plan_age = 0;
    prepare(rti_p_init, rti_uss_init, rti_u_init, 0);
}}

void fwctl_init(void) {{
    memcpy(fwctl_s[0], fwctl_s0, sizeof fwctl_s0);
    fwctl_cur = 0;
    restart();
}}

void fwctl_reset(double t0) {{
    double kept[{nkeep_arr}];
    int i;
    (void)t0;
    for (i = 0; i < {nkeep}; ++i) kept[i] = fwctl_s[fwctl_cur][fwctl_keep[i]];
    memcpy(fwctl_s[fwctl_cur], fwctl_s0, sizeof fwctl_s0);
    for (i = 0; i < {nkeep}; ++i) fwctl_s[fwctl_cur][fwctl_keep[i]] = kept[i];
    restart();
}}

int fwctl_step(double t, const double *y, const double *r, double *u) {{
    int nxt = fwctl_cur ^ 1, rc;
    (void)t;
    fwctl_arg[0] = fwctl_s[fwctl_cur];
    fwctl_arg[1] = y;
    fwctl_arg[2] = r;
    fwctl_arg[3] = fwctl_c;
    fwctl_res[0] = st_zm;
    fwctl_res[1] = st_wind;
    fwctl_res[2] = st_ref;
    fwctl_res[3] = st_v;
    fwctl_res[4] = st_e;
    fwctl_res[5] = st_mid;
    fwctl_res[6] = &st_flag;
    if (fwctl_nmpc_pre(fwctl_arg, fwctl_res, fwctl_iw, fwctl_w, 0)) return -2;
    if (st_flag != 0.0) return -1; /* NaN probe: a non-finite input */
    target(st_ref[2], st_xss, st_uss);
    memcpy(st_p, st_wind, sizeof st_wind);
    memcpy(st_p + 3, st_ref, sizeof st_ref);
    memcpy(st_p + 7, st_xss, sizeof st_xss);
    st_zm[IPSI] = rti_Z[IPSI] + remainder(st_zm[IPSI] - rti_Z[IPSI], TWO_PI); /* heading unwrapped to the plan's */
    rc = feedback(st_zm, st_p, st_uss, st_v);
    if (rc < 0) return rc;
    fwctl_arg[0] = st_mid;
    fwctl_arg[1] = st_e;
    fwctl_arg[2] = st_du;
    fwctl_arg[3] = fwctl_c;
    fwctl_res[0] = st_u;
    fwctl_res[1] = fwctl_s[nxt];
    if (fwctl_nmpc_post(fwctl_arg, fwctl_res, fwctl_iw, fwctl_w, 0)) return -2;
    fwctl_cur = nxt;
    prepare(st_p, st_uss, st_u, 1); /* the next sample's preparation (a failure falls back at the next step) */
    memcpy(u, st_u, sizeof st_u);
    return rc;
}}
"""

_MAKEFILE = """# fwctl exported controller (nmpc): static and shared library (make; make clean); OSQP's code in osqp/
CC ?= cc
CFLAGS ?= -O2
# the generated functions (the 6-DOF model's linearization: 30,000 lines) at the Python NMPC's own flags
# (fwctl.model.compile): half the compile time of -O2
LAW_CFLAGS ?= -O1
# OSQP: its generated workspace (static data) and sources, at the optimization of its Python package's build
OSQP_CFLAGS ?= -O3
INC = -Iosqp -Iosqp/inc/public -Iosqp/inc/private
ALL_CFLAGS = -std=c99 -fPIC -Wall $(INC)
OSQP_OBJ = {osqp_obj}
OBJ = fwctl_controller.o fwctl_law.o $(OSQP_OBJ)

all: libfwctl_controller.a libfwctl_controller.so

fwctl_controller.o: fwctl_controller.c fwctl_controller.h fwctl_law.h
\t$(CC) $(ALL_CFLAGS) $(CFLAGS) -c $< -o $@

fwctl_law.o: fwctl_law.c fwctl_law.h
\t$(CC) $(ALL_CFLAGS) $(LAW_CFLAGS) -c $< -o $@

$(OSQP_OBJ): %.o: %.c
\t$(CC) -std=c99 -fPIC $(INC) $(OSQP_CFLAGS) -c $< -o $@

""" + MAKEFILE_LIBRARIES


def _osqp_license() -> str | None:
    """OSQP's licence text from its installed distribution (Apache-2.0), if it is there."""
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution("osqp")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        return None
    for f in dist.files or ():
        if f.name.upper().startswith("LICENSE"):
            return str(f.read_text())
    return None


def _static_bytes_of_workspace(path: Path) -> int:
    """Bytes of the arrays OSQP's generated workspace declares (``OSQPFloat`` 8, ``OSQPInt`` 4 each)."""
    text = path.read_text()
    n = 0
    for kind, size in re.findall(r"^OSQP(Float|Int)\s+\w+\[(\d+)\]", text, flags=re.M):
        n += int(size) * (8 if kind == "Float" else 4)
    return n


def write_nmpc(outdir: Path, ctrl: Any, fmt: dict[str, Any], header: str) -> dict[str, Any]:
    """Write the NMPC export into ``outdir``: generated functions, ``fwctl_controller.[ch]``, OSQP's generated code
    in ``osqp/`` and the Makefile; what :func:`fwctl.export.generate.export_controller` puts in ``export.json``."""
    ex = nmpc_export(ctrl)
    cg = ca.CodeGenerator("fwctl_law.c", {"with_header": True})
    for f in ex.functions:
        cg.add(f)
    cg.generate(str(outdir) + "/")
    sizes = {k: max(max(getattr(f, k)() for f in ex.functions), 1) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    # OSQP's code, generated from the controller's own (set up) solver: sources, workspace, configuration
    qdir = outdir / "osqp"
    if qdir.exists():
        shutil.rmtree(qdir)
    ex.osqp.codegen(str(qdir), parameters="matrices", extension_name=None, force_rewrite=True, prefix="fwctl_")
    for f in ("Makefile", "emosqp.c"):
        (qdir / f).unlink(missing_ok=True)
    lic = _osqp_license()
    if lic is not None:
        (qdir / "LICENSE").write_text(lic)
    d = ex.dims
    h = hashlib.sha256()
    for arr in (ex.consts, ex.s0, *ex.reals.values()):
        h.update(np.ascontiguousarray(arr, dtype="<f8").tobytes())
    for arr in ex.ints.values():
        h.update(np.ascontiguousarray(arr, dtype="<i8").tobytes())
    h.update(repr(sorted(ex.settings.items())).encode())
    h.update((outdir / "fwctl_law.c").read_bytes())
    digest = h.hexdigest()
    note = "sets the initial state and prepares the first QP; no allocation anywhere (OSQP's workspace is static)"
    fmt = {**fmt, "hash": digest[:16], "dt": ex.dt, "init_note": note}
    (outdir / "fwctl_controller.h").write_text(header.format(**fmt))
    defines = {**d, "ADAPTIVE_RHO": int(bool(ex.settings["adaptive_rho"])), "QP_RHO": float(ex.settings["rho"])}
    data = [f"static const int {k}[{max(len(v), 1)}] = {{\n    {c_ints(v)}\n}};" for k, v in ex.ints.items()]
    data += [f"static const double {k}[{max(v.size, 1)}] = {{\n    {c_array(v)}\n}};" for k, v in ex.reals.items()]
    from fwctl.design.nmpc_problem import PREP_OUTPUTS

    sl = ctrl.solver._sl
    src = _SOURCE.format(
        **fmt, **sizes, ns=len(ex.s0), nc=len(ex.consts), consts=c_array(ex.consts), s0=c_array(ex.s0),
        nkeep=len(ex.keep), nkeep_arr=max(len(ex.keep), 1), keep=", ".join(str(i) for i in ex.keep) or "0",
        nout=len(PREP_OUTPUTS), oo=", ".join(str(int(sl[k].start)) for k in PREP_OUTPUTS),
        defines="\n".join(f"#define {k} {v!r}" for k, v in defines.items()), data="\n".join(data))  # fmt: skip
    (outdir / "fwctl_controller.c").write_text(src)
    osqp_src = sorted(f"osqp/src/{f.name}" for f in (qdir / "src").glob("*.c")) + ["osqp/fwctl_workspace.c"]
    (outdir / "Makefile").write_text(_MAKEFILE.format(osqp_obj=" ".join(s[:-2] + ".o" for s in osqp_src)))
    # static memory: the constant data, the runtime buffers, the work arrays and OSQP's workspace
    ns, n, m = len(ex.s0), d["QN"], d["QM"]
    consts = len(ex.consts) + ns + sum(v.size for v in ex.reals.values())
    N, nz, nu = d["N"], d["NZ"], 4
    work = (2 * ns + nz + 3 + 4 + d["NV"] + d["NT"] + ns + 1 + 2 * nu + d["NPV"] + nu + 3 + sizes["sz_w"]
            + (N + 1) * nz + N * nu + N * d["NSOFT"] + 3 * m + 3 * n + N * nz + nz + d["NOUT"] + d["NNZP"] + d["NNZA"]
            + 3 * m + N * nu + d["NPV"] + nu + nu + 3 * N * nu)  # fmt: skip
    ints = sum(v.size for v in ex.ints.values()) + len(PREP_OUTPUTS) + len(ex.keep) + 5
    static = 8 * (consts + work) + 4 * ints + 8 * (sizes["sz_iw"] + sizes["sz_arg"] + sizes["sz_res"])
    static += _static_bytes_of_workspace(qdir / "fwctl_workspace.c")
    headers = sorted(str(f.relative_to(outdir)) for f in qdir.rglob("*.h"))
    files = ("fwctl_controller.h", "fwctl_controller.c", "fwctl_law.c", "fwctl_law.h", "Makefile", *osqp_src,
             *headers, *(("osqp/LICENSE",) if lic is not None else ()))  # fmt: skip
    settings = {k: (v if isinstance(v, bool | int | str) else float(v)) for k, v in ex.settings.items()}
    settings.pop("time_limit", None)  # no clock in the embedded code (the Python NMPC sets none either)
    extra = {"qp": {"solver": f"OSQP {OSQP_VERSION} (code generated by its Python package, embedded mode 2: matrices "
                              "updatable; sources in osqp/, Apache-2.0 licence)",
                    "problem": "the SQP-RTI's sparse multiple-shooting QP (one Gauss-Newton step a sample): states, "
                               "inputs and soft-constraint slacks of every stage",
                    "variables": n, "rows": m, "nnz_P": d["NNZP"], "nnz_A": d["NNZA"], "horizon": N,
                    "settings": settings}}  # fmt: skip
    return {"digest": digest, "dt": ex.dt, "static": static, "state": ex.state_names, "extra": extra,
            "sources": ["fwctl_controller.c", "fwctl_law.c", *osqp_src],
            "include_dirs": ["osqp", "osqp/inc/public", "osqp/inc/private"],
            "dynamic": "none (OSQP's workspace is static data; fwctl_init and fwctl_reset prepare the first QP)",
            "files": files}  # fmt: skip
