"""The linear MPC (``fwctl export --controller mpc``) as C: its CasADi pre- and post-processing, its condensed QP
as constant data and DAQP's C sources.

One step of :meth:`fwctl.design.mpc.MPCController.step` (the compiled path: full model, no delay compensation, the
DAQP backend) is, in order:

1. ``mpc_pre(s, y, ref, c) -> (v, e_raw, s_mid, flag)`` (:mod:`fwctl.design.mpc_law`, a CasADi expression:
   exported by ``casadi.CodeGenerator``): the airspeed filter, the state deviation, the clipped tracking errors,
   the servo prediction and the QP data vector ``v = (z0, r, du_prev)``;
2. the condensed QP's data (:class:`fwctl.design.mpc_condensed.DaqpQP`): ``f = f0 + Mf v`` and the general rows'
   bounds ``c_lo/hi = c0 + Mc v`` clipped to DAQP's infinity -- an affine map of ``v`` written as one constant
   sparse matrix (rows compressed) and a loop;
3. DAQP on the condensed QP: the workspace set up once in ``fwctl_init`` (``H`` and the rows ``C`` as constant
   data), then per step ``daqp_update_ldp`` of ``f`` and the bounds and ``daqp_solve``, warm-started from the
   working set of the last solve, as the Python ``daqp.Model`` does; DAQP's own C sources (the ``daqp`` package
   0.11.0, MIT licence, :data:`DAQP_DIR`) are copied into the export;
4. the plan logic of :class:`fwctl.design.mpc.PlanFallback` in C: the QP's plan checked against the hard position
   and rate limits and projected onto them when it violates one; on a failed solve the remainder of the last good
   plan (projected) while it lasts, else the unconstrained first move ``du = L v`` (the MPC's own first-move gain,
   :func:`fwctl.design.mpc_qp.first_move_gain`, and the steady-state target folded into one constant matrix),
   and a cold start of DAQP's working set at the next solve (the Python ``DaqpQP.reset``);
5. ``mpc_post(s_mid, e_raw, du0, c) -> (u, s_next)``: saturation, conditional integration, the servo predictor.

``fwctl_step`` returns 0 on a solved QP, 1 when the shifted last plan was applied and 2 for the unconstrained first
move (the Python controller counts both in ``stats()["fallbacks"]``).
"""

from __future__ import annotations

import hashlib
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.export.c_source import MAKEFILE_LIBRARIES
from fwctl.export.c_source import c_array as _array
from fwctl.export.c_source import c_ints as _ints
from fwctl.export.c_source import renamed as _renamed

__all__ = ["DAQP_DIR", "DAQP_VERSION", "MPCExport", "first_move_map", "mpc_export", "mpc_source", "write_mpc"]

FloatArray = NDArray[np.float64]
#: DAQP's C sources shipped with fwctl (``src/*.c``, ``include/*.h``, ``LICENSE``).
DAQP_DIR = Path(__file__).parent / "daqp"
#: The DAQP release those sources are from (the ``daqp`` package the Python MPC solves with).
DAQP_VERSION = "0.11.0"
_DAQP_INF = 1e30


@dataclass(frozen=True)
class MPCExport:
    """What the C MPC needs of a designed :class:`~fwctl.design.mpc.MPCController`.

    Attributes
    ----------
    pre, post : casadi.Function
        ``fwctl_mpc_pre`` and ``fwctl_mpc_post`` (the expressions of :mod:`fwctl.design.mpc_law`).
    consts, s0 : ndarray
        Their constants vector and the state after ``fwctl_init``.
    keep : tuple of int
        State entries ``fwctl_reset`` keeps (the airspeed filter's wind).
    state_names : tuple of str
    dt : float
        Sample period [s].
    H, A : ndarray
        The condensed Hessian (nw, nw) and general rows (nc, nw), row-major.
    w_lo, w_hi : ndarray, shape (nw,)
        Simple bounds of the condensed variables, clipped to DAQP's infinity.
    b0 : ndarray, shape (nw + 2 nc,)
    Mp, Mj : ndarray of int
    Mx : ndarray
        The data map ``d = M v + b0`` (rows: ``f``, lower then upper bounds of the general rows), ``M`` in
        compressed rows.
    L : ndarray, shape (nu, nv)
        Unconstrained first move ``du = L v`` (fallback).
    lo_u, hi_u, rate_step : ndarray, shape (nu,)
        Hard position bounds and rate step of the plan (deviations from trim) [rad, -].
    N, nz, nt, nu : int
        Horizon and the dimensions of ``v = (z0 (nz), r (nt), du_prev (nu))``.
    """

    pre: ca.Function
    post: ca.Function
    consts: FloatArray
    s0: FloatArray
    keep: tuple[int, ...]
    state_names: tuple[str, ...]
    dt: float
    H: FloatArray
    A: FloatArray
    w_lo: FloatArray
    w_hi: FloatArray
    b0: FloatArray
    Mp: NDArray[np.intp]
    Mj: NDArray[np.intp]
    Mx: FloatArray
    L: FloatArray
    lo_u: FloatArray
    hi_u: FloatArray
    rate_step: FloatArray
    N: int
    nz: int
    nt: int
    nu: int

    @property
    def nw(self) -> int:
        return self.H.shape[0]

    @property
    def nc(self) -> int:
        return self.A.shape[0]

    @property
    def nv(self) -> int:
        return self.nz + self.nt + self.nu


def first_move_map(aug: Any, N: int) -> FloatArray:
    """The unconstrained first move of the plan fallback as one matrix: ``du = L v``, ``v = (z0, r, du_prev)``.

    :class:`fwctl.design.mpc.PlanFallback`'s last fallback ``du = du_ss - K0 [z0 - z_ss; du_prev - du_ss]`` with
    ``(z_ss, du_ss) = aug.target(r)`` and ``K0`` of :func:`fwctl.design.mpc_qp.first_move_gain`, folded into
    ``L`` (nu, nz + nt + nu) (shared by the MPC and NMPC exports).
    """
    from fwctl.design.mpc_qp import first_move_gain

    nz, nt = aug.nz, aug.nt
    K0 = first_move_gain(aug, N)
    Kz, Kp = K0[:, :nz], K0[:, nz:]
    Tz = np.vstack([aug.T[: aug.nx], np.zeros((nt, nt))])
    Tu = aug.T[aug.nx :]
    return np.hstack([-Kz, Tu + Kz @ Tz + Kp @ Tu, -Kp])


def mpc_export(ctrl: Any) -> MPCExport:
    """The data of :class:`MPCExport` for a designed MPC controller.

    Raises
    ------
    ValueError
        If the controller does not run the compiled step on DAQP (a model other than ``"full"``, delay
        compensation, or the OSQP backend): those are not exported.
    """
    from fwctl.design import mpc_law
    mpc = ctrl.mpc
    if not getattr(ctrl, "compiled", False) or getattr(mpc, "qp_backend", None) != "daqp" or mpc._daqp is None:
        raise ValueError("the mpc export needs the full prediction model without delay compensation on the DAQP "
                         "backend (MPCSettings(model='full', qp_solver='daqp'))")  # fmt: skip
    if mpc._daqp._settings:
        raise ValueError(f"the mpc export solves with DAQP's default settings; this MPC sets {mpc._daqp._settings}")
    a = ctrl.aug
    tracked = tuple(a.sub.tracked)
    pre, post = mpc_law.mpc_functions(tuple(a.sub.states), tuple(a.sub.inputs), tracked, compiled=False, ni=a.ni)
    names = mpc_law.state_layout(tracked, a.ni)
    s0 = np.zeros(len(names))
    s0[a.nt : a.nt + 4] = ctrl.u0
    dq = mpc._daqp
    c = dq.cqp
    M = np.vstack([c.Mf, c.Mc_lo, c.Mc_hi])
    b0 = np.concatenate([c.f0, c.c_lo0, c.c_hi0])
    rows = [np.flatnonzero(M[i]) for i in range(M.shape[0])]
    Mp = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.intp)
    Mj = np.concatenate(rows).astype(np.intp) if rows else np.zeros(0, dtype=np.intp)
    Mx = np.concatenate([M[i, r] for i, r in enumerate(rows)]) if rows else np.zeros(0)
    nz, nt, nu = a.nz, a.nt, a.nu
    L = first_move_map(a, int(mpc.N))
    return MPCExport(
        pre=_renamed(pre, "fwctl_mpc_pre"), post=_renamed(post, "fwctl_mpc_post"), consts=mpc_law.constants(ctrl),
        s0=s0, keep=tuple(names.index(k) for k in ("wind_n", "wind_e", "wind_d")), state_names=tuple(names),
        dt=float(ctrl.dt), H=np.ascontiguousarray(c.H), A=np.ascontiguousarray(c.C),
        w_lo=np.clip(c.w_lo, -_DAQP_INF, _DAQP_INF), w_hi=np.clip(c.w_hi, -_DAQP_INF, _DAQP_INF), b0=b0, Mp=Mp,
        Mj=Mj, Mx=Mx, L=L, lo_u=np.asarray(mpc.lo_u, float), hi_u=np.asarray(mpc.hi_u, float),
        rate_step=np.asarray(mpc.rate_step, float), N=int(mpc.N), nz=nz, nt=nt, nu=nu)  # fmt: skip


_SOURCE = """/* fwctl exported controller: mpc for {aircraft} (design {hash}). Generated by fwctl export.
 * One step: fwctl_mpc_pre (CasADi) -> the condensed QP's data (constant affine map) -> DAQP -> the plan logic
 * (projection onto the hard limits, fallbacks) -> fwctl_mpc_post (CasADi). See fwctl.export.mpc. */
#include <math.h>
#include <string.h>

#include "fwctl_controller.h"
#include "fwctl_law.h"
#include "api.h"
#include "utils.h"

#define NS {ns}
#define NC {nc}
#define NV {nv}
#define NZ {nz}
#define NT {nt}
#define NUM {num}
#define NH {N}
#define NW {nw}
#define NCON {ncon}
#define ND (NW + 2 * NCON)
#define QP_INF 1e30

/* the design: constants of pre- and post-processing, the state after fwctl_init */
static const double fwctl_c[NC] = {{
    {consts}
}};
static const double fwctl_s0[NS] = {{
    {s0}
}};
static const int fwctl_keep[{nkeep}] = {{{keep}}};  /* kept by fwctl_reset: the airspeed filter's wind */

/* the condensed QP: min 1/2 W'HW + f'W  s.t.  w_lo <= W <= w_hi, c_lo <= A W <= c_hi (row-major) */
static const double qp_H[NW * NW] = {{
    {H}
}};
static const double qp_A[NCON * NW] = {{
    {A}
}};
static const double qp_wlo[NW] = {{
    {w_lo}
}};
static const double qp_whi[NW] = {{
    {w_hi}
}};
/* its data d = M v + b0: f (NW), c_lo (NCON), c_hi (NCON); M in compressed rows */
static const double qp_b0[ND] = {{
    {b0}
}};
static const int qp_Mp[ND + 1] = {{
    {Mp}
}};
static const int qp_Mj[{nnz}] = {{
    {Mj}
}};
static const double qp_Mx[{nnz}] = {{
    {Mx}
}};
/* fallback: the unconstrained first move du = L v; the plan's hard limits (deviations from trim) */
static const double mpc_L[NUM * NV] = {{
    {L}
}};
static const double mpc_lo[NUM] = {{{lo_u}}};
static const double mpc_hi[NUM] = {{{hi_u}}};
static const double mpc_step[NUM] = {{{rate_step}}};

/* runtime memory, static (DAQP's workspace is allocated once, by fwctl_init) */
static double fwctl_s[2][NS];
static int fwctl_cur;
static double fwctl_v[NV], fwctl_e[NT], fwctl_mid[NS], fwctl_flag, fwctl_du[NUM], fwctl_u[FWCTL_NU];
static const casadi_real *fwctl_arg[{sz_arg}];
static casadi_real *fwctl_res[{sz_res}];
static casadi_int fwctl_iw[{sz_iw}];
static casadi_real fwctl_w[{sz_w}];
static double qp_f[NW], qp_bu[NW + NCON], qp_bl[NW + NCON], qp_x[NW], qp_lam[NW + NCON];
static int qp_sense[NW + NCON]; /* all zero: inequalities, none active (DAQP keeps its own working set) */
static DAQPWorkspace qp_work;
static DAQPProblem qp_prob;
static int qp_ready; /* 1: set up, -1: DAQP's setup failed */
static double mpc_good[NH * NUM]; /* the last good plan */
static int mpc_have_good, mpc_age;
#ifdef FWCTL_QP_FAIL_PERIOD
static long qp_solves;
#endif

static double clip_inf(double x) {{ return x < -QP_INF ? -QP_INF : (x > QP_INF ? QP_INF : x); }}

static void qp_data(const double *v) {{
    int i, k;
    for (i = 0; i < ND; ++i) {{
        double d = 0.0;
        for (k = qp_Mp[i]; k < qp_Mp[i + 1]; ++k) d += qp_Mx[k] * v[qp_Mj[k]];
        d += qp_b0[i];
        if (i < NW) qp_f[i] = d;
        else if (i < NW + NCON) qp_bl[i] = clip_inf(d);
        else qp_bu[i - NCON] = clip_inf(d);
    }}
}}

/* a cold start of the working set: the LDP formed again from the current data with no constraint active */
static void qp_cold(void) {{
    memset(qp_sense, 0, sizeof qp_sense);
    qp_prob.sense = qp_sense;
    daqp_update_ldp(DAQP_UPDATE_Rinv | DAQP_UPDATE_M | DAQP_UPDATE_v | DAQP_UPDATE_d | DAQP_UPDATE_sense, &qp_work,
                    &qp_prob);
}}

static void plan_reset(void) {{
    mpc_have_good = 0;
    mpc_age = 0;
}}

void fwctl_init(void) {{
    int i;
    memcpy(fwctl_s[0], fwctl_s0, sizeof fwctl_s0);
    fwctl_cur = 0;
    plan_reset();
    if (qp_ready) {{
        qp_cold();
        return;
    }}
    for (i = 0; i < NW; ++i) {{
        qp_f[i] = qp_b0[i];
        qp_bl[i] = qp_wlo[i];
        qp_bu[i] = qp_whi[i];
    }}
    for (i = 0; i < NCON; ++i) {{
        qp_bl[NW + i] = clip_inf(qp_b0[NW + i]);
        qp_bu[NW + i] = clip_inf(qp_b0[NW + NCON + i]);
    }}
    qp_prob.n = NW;
    qp_prob.m = NW + NCON;
    qp_prob.ms = NW;
    qp_prob.H = (c_float *)qp_H;
    qp_prob.f = qp_f;
    qp_prob.A = (c_float *)qp_A;
    qp_prob.bupper = qp_bu;
    qp_prob.blower = qp_bl;
    qp_prob.sense = qp_sense;
    qp_prob.break_points = NULL;
    qp_prob.nh = 0;
    qp_prob.problem_type = 0;
    allocate_daqp_settings(&qp_work); /* DAQP's default settings, as the Python daqp.Model */
    qp_ready = setup_daqp_main(&qp_prob, &qp_work, NULL, 0) > 0 ? 1 : -1;
}}

void fwctl_reset(double t0) {{
    double kept[{nkeep}];
    int i;
    (void)t0;
    for (i = 0; i < {nkeep}; ++i) kept[i] = fwctl_s[fwctl_cur][fwctl_keep[i]];
    memcpy(fwctl_s[fwctl_cur], fwctl_s0, sizeof fwctl_s0);
    for (i = 0; i < {nkeep}; ++i) fwctl_s[fwctl_cur][fwctl_keep[i]] = kept[i];
    plan_reset();
    if (qp_ready > 0) qp_cold();
}}

static double fmax2(double a, double b) {{ return a > b ? a : b; }}
static double fmin2(double a, double b) {{ return a < b ? a : b; }}

/* the first move du0 from the QP's solution (ok) or the fallbacks; 0, 1 (shifted plan) or 2 (unconstrained) */
static int plan(int ok, const double *v) {{
    const double *du_prev = v + NZ + NT;
    int i, k;
    if (ok) {{
        double viol = 0.0;
        for (k = 0; k < NH; ++k)
            for (i = 0; i < NUM; ++i) {{
                double x = qp_x[k * NUM + i], d = x - (k ? qp_x[(k - 1) * NUM + i] : du_prev[i]);
                viol = fmax2(viol, fmax2(fmax2(x - mpc_hi[i], mpc_lo[i] - x), fabs(d) - mpc_step[i]));
            }}
        if (viol > 0.0) {{ /* project onto the position and rate bounds (sequential clipping) */
            for (i = 0; i < NUM; ++i) {{
                double prev = fmin2(fmax2(du_prev[i], mpc_lo[i]), mpc_hi[i]);
                for (k = 0; k < NH; ++k) {{
                    prev = fmin2(fmax2(qp_x[k * NUM + i], fmax2(mpc_lo[i], prev - mpc_step[i])),
                                 fmin2(mpc_hi[i], prev + mpc_step[i]));
                    mpc_good[k * NUM + i] = prev;
                }}
            }}
        }} else {{
            memcpy(mpc_good, qp_x, sizeof mpc_good);
        }}
        mpc_have_good = 1;
        mpc_age = 0;
        memcpy(fwctl_du, mpc_good, sizeof fwctl_du);
        return 0;
    }}
    ++mpc_age;
    if (mpc_have_good && mpc_age < NH) {{
        for (i = 0; i < NUM; ++i) {{
            double prev = fmin2(fmax2(du_prev[i], mpc_lo[i]), mpc_hi[i]);
            fwctl_du[i] = fmin2(fmax2(mpc_good[mpc_age * NUM + i], fmax2(mpc_lo[i], prev - mpc_step[i])),
                                fmin2(mpc_hi[i], prev + mpc_step[i]));
        }}
        return 1;
    }}
    for (i = 0; i < NUM; ++i) {{
        double du = 0.0, prev = fmin2(fmax2(du_prev[i], mpc_lo[i]), mpc_hi[i]);
        for (k = 0; k < NV; ++k) du += mpc_L[i * NV + k] * v[k];
        fwctl_du[i] = fmin2(fmax2(du, fmax2(mpc_lo[i], prev - mpc_step[i])), fmin2(mpc_hi[i], prev + mpc_step[i]));
    }}
    return 2;
}}

int fwctl_step(double t, const double *y, const double *r, double *u) {{
    int nxt = fwctl_cur ^ 1, ok, i, rc;
    DAQPResult res;
    (void)t;
    if (qp_ready <= 0) return -2;
    fwctl_arg[0] = fwctl_s[fwctl_cur];
    fwctl_arg[1] = y;
    fwctl_arg[2] = r;
    fwctl_arg[3] = fwctl_c;
    fwctl_res[0] = fwctl_v;
    fwctl_res[1] = fwctl_e;
    fwctl_res[2] = fwctl_mid;
    fwctl_res[3] = &fwctl_flag;
    if (fwctl_mpc_pre(fwctl_arg, fwctl_res, fwctl_iw, fwctl_w, 0)) return -2;
    if (fwctl_flag != 0.0) return -1; /* NaN probe: a non-finite input */
    qp_data(fwctl_v);
    daqp_update_ldp(DAQP_UPDATE_v | DAQP_UPDATE_d, &qp_work, &qp_prob);
    memset(&res, 0, sizeof res);
    res.x = qp_x;
    res.lam = qp_lam;
    daqp_solve(&res, &qp_work);
#ifdef FWCTL_QP_FAIL_PERIOD /* fault injection (tests): the n-th solve since fwctl_init fails if n % PERIOD >= FROM */
    if (qp_solves++ % FWCTL_QP_FAIL_PERIOD >= FWCTL_QP_FAIL_FROM) res.exitflag = -4;
#endif
    ok = res.exitflag > 0;
    for (i = 0; ok && i < NW; ++i) ok = isfinite(qp_x[i]);
    rc = plan(ok, fwctl_v);
    if (!ok) qp_cold(); /* a failed solve leaves the working set undefined: start the next one cold */
    fwctl_arg[0] = fwctl_mid;
    fwctl_arg[1] = fwctl_e;
    fwctl_arg[2] = fwctl_du;
    fwctl_arg[3] = fwctl_c;
    fwctl_res[0] = fwctl_u;
    fwctl_res[1] = fwctl_s[nxt];
    if (fwctl_mpc_post(fwctl_arg, fwctl_res, fwctl_iw, fwctl_w, 0)) return -2;
    fwctl_cur = nxt;
    memcpy(u, fwctl_u, sizeof fwctl_u);
    return rc;
}}
"""


def mpc_source(ex: MPCExport, fmt: dict[str, Any], sizes: dict[str, int]) -> str:
    """``fwctl_controller.c`` of the MPC export (``fmt``: aircraft and hash; ``sizes``: the generated functions'
    work arrays)."""
    return _SOURCE.format(
        **fmt, **sizes, ns=len(ex.s0), nc=len(ex.consts), nv=ex.nv, nz=ex.nz, nt=ex.nt, num=ex.nu, N=ex.N, nw=ex.nw,
        ncon=ex.nc, consts=_array(ex.consts), s0=_array(ex.s0), nkeep=len(ex.keep),
        keep=", ".join(str(i) for i in ex.keep), H=_array(ex.H), A=_array(ex.A), w_lo=_array(ex.w_lo),
        w_hi=_array(ex.w_hi), b0=_array(ex.b0), Mp=_ints(ex.Mp), Mj=_ints(ex.Mj), Mx=_array(ex.Mx),
        nnz=max(len(ex.Mx), 1), L=_array(ex.L), lo_u=_array(ex.lo_u), hi_u=_array(ex.hi_u),
        rate_step=_array(ex.rate_step))  # fmt: skip


_MAKEFILE = """# fwctl exported controller (mpc): static and shared library (make; make clean), DAQP's sources in daqp/
CC ?= cc
CFLAGS ?= -O2
# DAQP: the flags its Python package (the twin's solver) is built with, and loop unrolling (9 % off the MPC step);
# for the build machine's processor add -march=native (a third off again)
DAQP_CFLAGS ?= -O3 -fassociative-math -fno-signed-zeros -fno-trapping-math -funroll-loops
ALL_CFLAGS = -std=c99 -fPIC -Wall -Idaqp/include
DAQP_OBJ = {daqp_obj}
OBJ = fwctl_controller.o fwctl_law.o $(DAQP_OBJ)

all: libfwctl_controller.a libfwctl_controller.so

fwctl_controller.o fwctl_law.o: %.o: %.c fwctl_controller.h fwctl_law.h
\t$(CC) $(ALL_CFLAGS) $(CFLAGS) -c $< -o $@

$(DAQP_OBJ): %.o: %.c
\t$(CC) $(ALL_CFLAGS) $(DAQP_CFLAGS) -c $< -o $@

""" + MAKEFILE_LIBRARIES


def _daqp_settings() -> dict[str, float]:
    """DAQP's default settings (those of the Python ``daqp.Model`` the MPC solves with), for ``export.json``."""
    try:
        import daqp
    except ImportError:  # the export does not need the Python package; the C sources carry the same defaults
        return {}
    return {k: float(v) for k, v in daqp.Model().settings.items()}


def write_mpc(outdir: Path, ctrl: Any, fmt: dict[str, Any], header: str) -> dict[str, Any]:
    """Write the MPC export into ``outdir``: generated functions, ``fwctl_controller.[ch]``, DAQP's sources in
    ``daqp/`` and the Makefile; what :func:`fwctl.export.generate.export_controller` puts in ``export.json``."""
    ex = mpc_export(ctrl)
    cg = ca.CodeGenerator("fwctl_law.c", {"with_header": True})
    cg.add(ex.pre)
    cg.add(ex.post)
    cg.generate(str(outdir) + "/")
    fns = (ex.pre, ex.post)
    sizes = {k: max(max(getattr(f, k)() for f in fns), 1) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    h = hashlib.sha256()
    for arr in (ex.consts, ex.s0, ex.H, ex.A, ex.w_lo, ex.w_hi, ex.b0, ex.Mx, ex.L, ex.lo_u, ex.hi_u, ex.rate_step):
        h.update(np.ascontiguousarray(arr, dtype="<f8").tobytes())
    for arr in (ex.Mp, ex.Mj):
        h.update(np.ascontiguousarray(arr, dtype="<i8").tobytes())
    h.update((outdir / "fwctl_law.c").read_bytes())
    digest = h.hexdigest()
    note = "sets the initial state and allocates the QP solver's workspace, once; no allocation after"
    fmt = {**fmt, "hash": digest[:16], "dt": ex.dt, "init_note": note}
    (outdir / "fwctl_controller.h").write_text(header.format(**fmt))
    (outdir / "fwctl_controller.c").write_text(mpc_source(ex, fmt, sizes))
    dst = outdir / "daqp"
    for sub in ("src", "include"):
        (dst / sub).mkdir(parents=True, exist_ok=True)
    srcs = sorted((DAQP_DIR / "src").glob("*.c"))
    for f in [*srcs, *sorted((DAQP_DIR / "include").glob("*.h"))]:
        shutil.copyfile(f, dst / f.parent.name / f.name)
    shutil.copyfile(DAQP_DIR / "LICENSE", dst / "LICENSE")
    daqp_src = [f"daqp/src/{f.name}" for f in srcs]
    (outdir / "Makefile").write_text(_MAKEFILE.format(daqp_obj=" ".join(s[:-2] + ".o" for s in daqp_src)))
    ns, nw, nc = len(ex.s0), ex.nw, ex.nc
    data = len(ex.consts) + ns + ex.H.size + ex.A.size + 2 * nw + len(ex.b0) + len(ex.Mx) + ex.L.size + 3 * ex.nu
    work = 2 * ns + ex.nv + ex.nt + ns + 1 + ex.nu + 4 + sizes["sz_w"] + 3 * nw + 2 * (nw + nc) + ex.N * ex.nu
    doubles = data + work
    ints = len(ex.Mp) + len(ex.Mj) + len(ex.keep) + (nw + nc) + 4 + sizes["sz_iw"] * 2
    static = 8 * doubles + 4 * ints + 8 * (sizes["sz_arg"] + sizes["sz_res"])
    files = ("fwctl_controller.h", "fwctl_controller.c", "fwctl_law.c", "fwctl_law.h", "Makefile", "daqp/LICENSE",
             *daqp_src, *(f"daqp/include/{f.name}" for f in sorted((DAQP_DIR / "include").glob("*.h"))))  # fmt: skip
    extra = {"qp": {"solver": f"DAQP {DAQP_VERSION} (C sources in daqp/, MIT licence)",
                    "problem": "condensed (states eliminated): min 1/2 W'HW + f(v)'W, simple bounds on W, general rows "
                               "with bounds affine in v", "variables": nw, "general_rows": nc, "horizon": ex.N,
                    "settings": _daqp_settings(),
                    "data_vector": f"v = (z0 ({ex.nz}), r ({ex.nt}), du_prev ({ex.nu}))"}}  # fmt: skip
    return {"digest": digest, "dt": ex.dt, "static": static, "state": ex.state_names, "extra": extra,
            "sources": ["fwctl_controller.c", "fwctl_law.c", *daqp_src], "include_dirs": ["daqp/include"],
            "dynamic": "once, in fwctl_init (DAQP's workspace); none in fwctl_reset or fwctl_step",
            "files": files}  # fmt: skip
