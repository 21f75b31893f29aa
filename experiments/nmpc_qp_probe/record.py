"""Record the QPs of the real NMPC (SQP-RTI) in closed loop, with a tight reference solution, for the C probe.

Flies :class:`fwctl.design.nmpc.NMPCController` (the registry's design, ``make_controller("nmpc", ...)``) through
standard scenarios and, at every feedback phase, takes the QP that OSQP is about to solve (the matrices after the
preparation, the vectors after the feedback's update) apart into its stages:

    min  sum_k=0..N (1/2 z_k' Q_k z_k + qz_k' z_k) + 1/2 u' Mu u + qu' u + sum (w1 s + 1/2 w2 s^2)
    s.t. z_0 = gap,  z_k+1 = A_k z_k + B_k u_k + c_k,  u_lo <= u <= u_hi,  r_lo <= D u <= r_hi,
         lo_k - s_k <= S_k z_k <= hi_k + s_k (k = 1..N),  s >= 0

(deviations from the shifted trajectory; ``D u`` the input increments, the first from the input now; ``Mu`` the
constant input block). The pieces are checked to rebuild OSQP's P, A, q, l, u exactly. Each QP is then solved by
Clarabel (interior point, tolerances 1e-10) as the reference, cross-checked on every 8th QP by OSQP polished at
eps 1e-9.

The binary file (little-endian, :func:`write_qps`) is what ``probe.c`` reads; see ``README.md``.

Usage::

    PYTHONPATH=. python experiments/nmpc_qp_probe/record.py --out build/nmpc_qps.bin [--duration 16]
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import clarabel
import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from fwctl.design.registry import make_controller
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import run
from fwctl.sim.scenario import standard_scenario

FloatArray = NDArray[np.float64]
MAGIC = 0x4E4D5051  # "NMPQ"
VERSION = 2
INF = 1e30  # OSQP's and DAQP's infinity in the NMPC's QP
CHECK_EVERY = 8
CASES = (
    ("aerosonde", "climbing-turn"),
    ("aerosonde", "course-step"),
    ("cessna172", "climbing-turn"),
    ("cessna172", "course-step"),
)


@dataclass
class StageQP:
    """One recorded QP in stage form (see the module docstring); shapes with N, nz, nu, ns of the NMPC."""

    gap: FloatArray  # (nz,)
    Q: FloatArray  # (N+1, nz, nz), symmetric
    qz: FloatArray  # (N+1, nz)
    A: FloatArray  # (N, nz, nz)
    B: FloatArray  # (N, nz, nu)
    c: FloatArray  # (N, nz)
    qu: FloatArray  # (N nu,)
    u_lo: FloatArray  # (N nu,)
    u_hi: FloatArray
    r_lo: FloatArray  # (N nu,)
    r_hi: FloatArray
    S: FloatArray  # (N, ns, nz), soft rows of nodes 1..N
    s_lo: FloatArray  # (N, ns), -INF where a node has no bound
    s_hi: FloatArray
    osqp_u: FloatArray  # (N nu,), the NMPC's own solution (its OSQP settings, warm-started)
    osqp_iter: int
    ref_u: FloatArray = None  # type: ignore[assignment]  # (N nu,), the reference solution
    ref_s: FloatArray = None  # type: ignore[assignment]  # (N, ns)
    ref_obj: float = 0.0
    check_u: FloatArray = None  # type: ignore[assignment]  # OSQP at eps 1e-9, polished


def split_qp(
    rti: Any, P_data: FloatArray, A_data: FloatArray, q: FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[StageQP, sp.csc_matrix, sp.csc_matrix]:
    """The stage form of the RTI's QP (the layout of :class:`fwctl.design.nmpc_qp.QPLayout`), checked to rebuild it."""
    L = rti.lay
    N, nz, nu, ns = L.N, L.nz, L.nu, L.ns
    P = sp.csc_matrix((P_data.copy(), rti.P.indices, rti.P.indptr), shape=rti.P.shape)  # copies: the RTI reuses
    A = sp.csc_matrix((A_data.copy(), rti.A.indices, rti.A.indptr), shape=rti.A.shape)  # its buffers
    Pf = (P + sp.triu(P, 1).T).toarray()
    Af = A.toarray()
    zs = [slice(k * nz, (k + 1) * nz) for k in range(N + 1)]
    us = [slice(L.iu + k * nu, L.iu + (k + 1) * nu) for k in range(N)]
    rows = [slice(L.ieq + (k + 1) * nz, L.ieq + (k + 2) * nz) for k in range(N)]
    e = lo[L.ieq : L.iin]
    if np.any(e != hi[L.ieq : L.iin]):
        raise RuntimeError("the dynamics rows are not equalities")
    qp = StageQP(
        gap=-e[:nz].copy(),
        Q=np.array([Pf[s, s] for s in zs]),
        qz=np.array([q[s] for s in zs]),
        A=np.array([Af[rows[k], zs[k]] for k in range(N)]),
        B=np.array([Af[rows[k], us[k]] for k in range(N)]),
        c=-e[nz:].reshape(N, nz).copy(),
        qu=q[L.iu : L.is_].copy(),
        u_lo=lo[L.iin : L.irate].copy(),
        u_hi=hi[L.iin : L.irate].copy(),
        r_lo=lo[L.irate : L.ish].copy(),
        r_hi=hi[L.irate : L.ish].copy(),
        S=np.array([Af[L.ish + k * ns : L.ish + (k + 1) * ns, zs[k + 1]] for k in range(N)]),
        s_lo=lo[L.isl : L.iss].reshape(N, ns).copy(),
        s_hi=hi[L.ish : L.isl].reshape(N, ns).copy(),
        osqp_u=np.zeros(N * nu),
        osqp_iter=0,
    )
    # the pieces rebuild OSQP's data exactly (nothing of the QP is left out of the stage form)
    P2, A2, q2, lo2, hi2 = assemble(qp, rti.P.shape[0], rti._Mu, float(P_data[-1]), float(q[-1]), L)
    if (
        abs(P2 - Pf).max() > 0
        or abs(A2 - Af).max() > 0
        or abs(q2 - q).max() > 0
        or abs(lo2 - lo).max() > 0
        or abs(hi2 - hi).max() > 0
    ):
        raise RuntimeError("the stage form does not rebuild the recorded QP")
    return qp, P, A


def assemble(
    qp: StageQP, n: int, Mu: FloatArray, w2: float, w1: float, L: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The full OSQP data (P symmetric, dense) of a stage QP in the RTI's layout."""
    N, nz, nu, ns = L.N, L.nz, L.nu, L.ns
    P = np.zeros((n, n))
    q = np.zeros(n)
    for k in range(N + 1):
        P[k * nz : (k + 1) * nz, k * nz : (k + 1) * nz] = qp.Q[k]
        q[k * nz : (k + 1) * nz] = qp.qz[k]
    P[L.iu : L.is_, L.iu : L.is_] = Mu
    q[L.iu : L.is_] = qp.qu
    P[np.arange(L.is_, n), np.arange(L.is_, n)] = w2
    q[L.is_ :] = w1
    A = np.zeros((L.m, n))
    lo, hi = np.zeros(L.m), np.zeros(L.m)
    A[:nz, :nz] = -np.eye(nz)
    lo[:nz] = hi[:nz] = -qp.gap
    for k in range(N):
        r = (k + 1) * nz
        A[r : r + nz, k * nz : (k + 1) * nz] = qp.A[k]
        A[r : r + nz, L.iu + k * nu : L.iu + (k + 1) * nu] = qp.B[k]
        A[r : r + nz, r : r + nz] = -np.eye(nz)
        lo[r : r + nz] = hi[r : r + nz] = -qp.c[k]
        A[L.ish + k * ns : L.ish + (k + 1) * ns, r : r + nz] = qp.S[k]
        A[L.isl + k * ns : L.isl + (k + 1) * ns, r : r + nz] = qp.S[k]
    iu = np.arange(N * nu)
    A[L.iin + iu, L.iu + iu] = 1.0
    A[L.irate + iu, L.iu + iu] = 1.0
    A[L.irate + iu[nu:], L.iu + iu[:-nu]] = -1.0
    js = np.arange(N * ns)
    A[L.ish + js, L.is_ + js] = -1.0
    A[L.isl + js, L.is_ + js] = 1.0
    A[L.iss + js, L.is_ + js] = 1.0
    lo[L.iin : L.irate], hi[L.iin : L.irate] = qp.u_lo, qp.u_hi
    lo[L.irate : L.ish], hi[L.irate : L.ish] = qp.r_lo, qp.r_hi
    lo[L.ish : L.isl], hi[L.ish : L.isl] = -INF, qp.s_hi.ravel()
    lo[L.isl : L.iss], hi[L.isl : L.iss] = qp.s_lo.ravel(), INF
    lo[L.iss :], hi[L.iss :] = 0.0, INF
    return P, A, q, lo, hi


def reference(
    P: sp.csc_matrix, A: sp.csc_matrix, q: FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, float]:
    """Clarabel's solution (tolerances 1e-10) of ``min 1/2 x'Px + q'x, lo <= Ax <= hi`` (P upper triangle)."""
    eq = lo == hi
    fin_hi = ~eq & (hi < INF)
    fin_lo = ~eq & (lo > -INF)
    Ac = sp.vstack([A[eq], A[fin_hi], -A[fin_lo]]).tocsc()
    b = np.concatenate([hi[eq], hi[fin_hi], -lo[fin_lo]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(fin_hi.sum() + fin_lo.sum()))]
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = s.tol_ktratio = 1e-10
    s.max_iter = 200
    sol = clarabel.DefaultSolver(sp.triu(P).tocsc(), q, Ac, b, cones, s).solve()
    if str(sol.status) not in ("Solved", "SolverStatus.Solved"):
        raise RuntimeError(f"the reference solve failed: {sol.status}")
    return np.array(sol.x), float(sol.obj_val)


def tight_osqp(P: sp.csc_matrix, A: sp.csc_matrix, q: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """OSQP at eps 1e-9, polished (the second opinion on the reference); NaN where it does not solve in 20,000
    iterations."""
    m = osqp.OSQP()
    m.setup(sp.triu(P).tocsc(), q, A, lo, hi, eps_abs=1e-9, eps_rel=1e-9, max_iter=20000, polishing=True, verbose=False)
    res = m.solve(raise_error=False)
    return np.array(res.x) if int(res.info.status_val) == 1 else np.full(P.shape[0], np.nan)


def record_case(aircraft: str, scenario: str, duration: float, seed: int) -> tuple[list[StageQP], dict[str, Any]]:
    """Fly the NMPC through one scenario and return its QPs (in order) and the constant data."""
    ac = load_aircraft(aircraft)
    sc = standard_scenario(scenario, ac, seed=seed, duration=duration)
    ctrl = make_controller("nmpc", ac, sc.trim)
    rti = ctrl.solver
    solve = rti._solve
    qps: list[tuple[StageQP, Any]] = []

    def recorded(q: FloatArray, lo: FloatArray, hi: FloatArray, xw: FloatArray) -> tuple[Any, Any, Any]:
        qp, P, A = split_qp(rti, rti._P_val, rti._A_val, q, lo, hi)
        info, x, y = solve(q, lo, hi, xw)
        L = rti.lay
        qp.osqp_u = np.array(x[L.iu : L.is_])
        qp.osqp_iter = int(info.iter)
        qps.append((qp, (P, A, q.copy(), lo.copy(), hi.copy())))
        return info, x, y

    rti._solve = recorded
    run(sc, ctrl)
    L = rti.lay
    out = []
    for i, (qp, (P, A, q, lo, hi)) in enumerate(qps):
        x, obj = reference(P, A, q, lo, hi)
        qp.ref_u, qp.ref_s, qp.ref_obj = x[L.iu : L.is_], x[L.is_ :].reshape(L.N, L.ns), obj
        # the second opinion on every CHECK_EVERY-th QP (OSQP at 1e-9 takes up to seconds in Python on the hard ones)
        qp.check_u = tight_osqp(P, A, q, lo, hi)[L.iu : L.is_] if i % CHECK_EVERY == 0 else np.full(L.N * L.nu, np.nan)
        out.append(qp)
    const = {
        "N": L.N,
        "nz": L.nz,
        "nu": L.nu,
        "ns": L.ns,
        "Mu": rti._Mu,
        "w1": rti.settings.soft.weight_l1,
        "w2": rti.settings.soft.weight_l2,
    }
    return out, const


def linearization_time(aircraft: str, reps: int = 2000) -> tuple[float, float]:
    """Median and p99 [s] of the NMPC's preparation function (CasADi-generated C, the export's linearization) at
    the trim, through its buffer interface (the call as the RTI makes it)."""
    ac = load_aircraft(aircraft)
    sc = standard_scenario("course-step", ac, duration=1.0)
    rti = make_controller("nmpc", ac, sc.trim).solver
    t = np.empty(reps)
    for i in range(reps):
        t0 = time.perf_counter()
        rti._eval()
        t[i] = time.perf_counter() - t0
    return float(np.median(t)), float(np.percentile(t, 99))


def write_qps(path: Path, cases: list[tuple[int, list[StageQP], dict[str, Any]]]) -> int:
    """Write the QPs: header (int32 magic, version, N, nz, nu, ns, count of QPs, count of cases), per case its
    constants (float64 Mu, w1, w2: the input weights are the aircraft's), then per QP the case index (int32), the
    OSQP iterations (int32), the float64 arrays in the order of :class:`StageQP` and the reference's objective."""
    fields = (
        "gap",
        "Q",
        "qz",
        "A",
        "B",
        "c",
        "qu",
        "u_lo",
        "u_hi",
        "r_lo",
        "r_hi",
        "S",
        "s_lo",
        "s_hi",
        "osqp_u",
        "ref_u",
        "ref_s",
        "check_u",
    )
    n = sum(len(q) for _, q, _ in cases)
    c0 = cases[0][2]
    if sorted(ci for ci, _, _ in cases) != list(range(len(cases))):
        raise ValueError("the cases must be numbered 0 .. count - 1")
    with open(path, "wb") as f:
        f.write(struct.pack("<8i", MAGIC, VERSION, c0["N"], c0["nz"], c0["nu"], c0["ns"], n, len(cases)))
        for _, _, const in sorted(cases, key=lambda c: c[0]):
            f.write(np.ascontiguousarray(const["Mu"], dtype="<f8").tobytes())
            f.write(struct.pack("<2d", const["w1"], const["w2"]))
        for ci, qps, _ in cases:
            for qp in qps:
                f.write(struct.pack("<2i", ci, qp.osqp_iter))
                for name in fields:
                    a = np.clip(np.asarray(getattr(qp, name), dtype=float), -INF, INF)
                    f.write(np.ascontiguousarray(a, dtype="<f8").tobytes())
                f.write(struct.pack("<d", qp.ref_obj))
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="binary file of the recorded QPs")
    ap.add_argument("--duration", type=float, default=16.0, help="seconds of each scenario [s]")
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cases = []
    for ci, (aircraft, scenario) in enumerate(CASES):
        t0 = time.perf_counter()
        qps, const = record_case(aircraft, scenario, args.duration, args.seed)
        du = np.array([abs(q.check_u - q.ref_u).max() for q in qps[::CHECK_EVERY]])
        fm = np.array([abs(q.osqp_u[:4] - q.ref_u[:4]).max() for q in qps])
        print(
            f"case {ci} {aircraft} {scenario}: {len(qps)} QPs ({time.perf_counter() - t0:.0f} s); reference vs "
            f"OSQP 1e-9: max {np.nanmax(du):.1e} ({np.isnan(du).sum()} of {du.size} unsolved); NMPC's OSQP first "
            f"move vs reference: median {np.median(fm):.1e}, max {fm.max():.1e}; OSQP iterations median "
            f"{np.median([q.osqp_iter for q in qps]):.0f}",
            flush=True,
        )
        cases.append((ci, qps, const))
        n = write_qps(args.out, cases)  # after every case: a cut-off run leaves the cases so far
        print(f"wrote {n} QPs to {args.out}", flush=True)
    for aircraft in ("aerosonde", "cessna172"):
        med, p99 = linearization_time(aircraft)
        print(f"linearization (prep function, {aircraft}): median {med * 1e6:.0f} us, p99 {p99 * 1e6:.0f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
