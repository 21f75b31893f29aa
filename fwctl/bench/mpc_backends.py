"""``fwctl bench --sections mpc_backends``: the linear MPC's QP backends (OSQP sparse, DAQP condensed) compared.

The QPs of closed-loop runs of the linear MPC (full model, N = 30: the Cessna's climbing turn and the Aerosonde's
altitude step in moderate turbulence) are recorded as their data vectors ``v = (z0, r, du_prev)``
(:func:`record_qps`), solved to 1e-10 by Clarabel (an interior-point solver; :func:`reference_first_moves`) and
replayed through each backend in one sitting (:func:`replay`): the first-move error against the reference on the
constrained steps (an input, rate or soft bound active in the reference solution) and the time per QP. The
closed-loop step of the MPC with each backend is measured in the same run (:func:`bench_mpc_backends`).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.bench.registry import Section

__all__ = [
    "bench_mpc_backends",
    "format_mpc_backends",
    "qp_fingerprint",
    "read_recording",
    "record_qps",
    "reference_first_moves",
    "replay",
    "write_recording",
]

FloatArray = NDArray[np.float64]
#: The recorded runs: (aircraft, scenario, turbulence, duration [s]).
RUNS = (("cessna172", "climbing-turn", None, 40.0), ("aerosonde", "altitude-step", "moderate", 30.0))


def mpc_for(aircraft: str, scenario: str, qp_solver: str = "osqp") -> tuple[Any, Any]:
    """The standard linear MPC (full model, N = 30) of ``aircraft`` at the trim of ``scenario``, and the scenario."""
    from fwctl.design.mpc import MPCController
    from fwctl.design.registry import design_model, mpc_settings
    from fwctl.model.dynamics import Model
    from fwctl.model.params import load_aircraft
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft(aircraft)
    sc = standard_scenario(scenario, ac)
    lin = design_model(Model(ac), sc.trim)
    st = dataclasses.replace(mpc_settings(ac, lin, 0.05, 30, "full"), qp_solver=qp_solver)
    return MPCController(lin, st), sc


def record_qps(aircraft: str, scenario: str, wind: str | None, duration: float) -> tuple[Any, FloatArray]:
    """Fly the MPC (OSQP backend) through a scenario; the controller and the data vectors of its QPs (n, nv)."""
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import with_wind

    ctrl, sc = mpc_for(aircraft, scenario)
    sc = dataclasses.replace(sc, duration=duration)
    if wind:
        sc = with_wind(sc, wind)
    vs: list[FloatArray] = []
    mpc = ctrl.mpc
    solve = mpc.solve

    def recording(z0: FloatArray, r: FloatArray, du_prev: FloatArray) -> Any:
        vs.append(np.concatenate([z0, r, du_prev]))
        return solve(z0, r, du_prev)

    mpc.solve = recording
    try:
        run(sc, ctrl)
    finally:
        del mpc.solve
    return ctrl, np.array(vs)


def _sparse_data(mpc: Any, v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    qp, nz = mpc.qp, mpc.aug.nz
    q = qp.q0 + qp.Mq @ v[nz:]
    return q, qp.l0 + qp.Ml @ v, qp.u0 + qp.Mu @ v


def reference_first_moves(mpc: Any, vs: FloatArray, tol: float = 1e-10) -> tuple[FloatArray, NDArray[np.bool_]]:
    """First moves (n, nu) of the sparse QPs solved by Clarabel to ``tol``, and whether each is constrained.

    A step is constrained when an input or rate bound is within 1e-6 of active, or a soft constraint's slack is
    above 1e-6, in the reference solution.
    """
    import clarabel
    import scipy.sparse as sp

    qp = mpc.qp
    P = sp.triu(qp.P, format="csc")
    A = sp.csc_matrix(qp.A)
    eq = np.flatnonzero(qp.l0 == qp.u0)
    eq = eq[np.all(qp.Ml[eq] == qp.Mu[eq], axis=1)]
    ineq = np.setdiff1d(np.arange(qp.m), eq)
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = tol
    st.max_iter = 200
    iu, nu = mpc._iu, mpc.aug.nu
    nslack = qp.n - mpc._is
    out, constrained = [], []
    for v in vs:
        q, lo, hi = _sparse_data(mpc, v)
        # A_eq x = b; A_in x <= hi; -A_in x <= -lo (infinite sides dropped)
        up = ineq[np.isfinite(hi[ineq]) & (hi[ineq] < 1e19)]
        dn = ineq[np.isfinite(lo[ineq]) & (lo[ineq] > -1e19)]
        Ac = sp.vstack([A[eq], A[up], -A[dn]], format="csc")
        b = np.concatenate([lo[eq], hi[up], -lo[dn]])
        cones = [clarabel.ZeroConeT(len(eq)), clarabel.NonnegativeConeT(len(up) + len(dn))]
        sol = clarabel.DefaultSolver(P, q, Ac, b, cones, st).solve()
        x = np.asarray(sol.x)
        out.append(x[iu : iu + nu])
        ax = A @ x
        rows = ineq[ineq < qp.m - nslack]  # not the slacks' own s >= 0 rows (active whenever a slack is 0)
        act = (np.abs(ax[rows] - hi[rows]) < 1e-6) | (np.abs(ax[rows] - lo[rows]) < 1e-6)
        constrained.append(bool(np.any(act)))
    return np.array(out), np.array(constrained)


def replay(mpc_osqp: Any, mpc_daqp: Any, vs: FloatArray) -> dict[str, dict[str, FloatArray]]:
    """Solve the recorded QPs in order with each backend (warm starts carried along as in the closed loop).

    Returns
    -------
    dict
        Per backend ``{"first_move": (n, nu), "time_s": (n,)}`` (thread CPU time of :meth:`LinearMPC.solve`).
    """
    out = {}
    for name, ctrl in (("osqp", mpc_osqp), ("daqp", mpc_daqp)):
        m = ctrl.mpc
        m.reset()
        nz, nt = m.aug.nz, m.aug.nt
        u, ts = [], []
        for v in vs:
            t0 = time.thread_time()
            plan = m.solve(v[:nz], v[nz : nz + nt], v[nz + nt :])
            ts.append(time.thread_time() - t0)
            u.append(plan.u[0])
        out[name] = {"first_move": np.array(u), "time_s": np.array(ts)}
    return out


def bench_mpc_backends(quick: bool = False) -> list[dict[str, Any]]:
    """Per recorded run and backend: QP time (median, p99) and first-move error on the constrained steps (max,
    median) against Clarabel at 1e-10, and the closed-loop MPC step (median, p99)."""
    from fwctl.sim.harness import run

    rows = []
    for aircraft, scenario, wind, duration in RUNS:
        ctrl, vs = record_qps(aircraft, scenario, wind, 15.0 if quick else duration)
        ref, constrained = reference_first_moves(ctrl.mpc, vs)
        ctrl_d, sc = mpc_for(aircraft, scenario, "daqp")
        res = replay(ctrl, ctrl_d, vs)
        for name, c in (("osqp", ctrl), ("daqp", ctrl_d)):
            err = np.max(np.abs(res[name]["first_move"] - ref), axis=1)[constrained]
            ts = res[name]["time_s"]
            steps: list[float] = []

            class _Timed:  # noqa: B023 (defined and used within one iteration)
                name, dt = "mpc", c.dt

                def reset(self, t0: float = 0.0, c: Any = c) -> None:
                    c.reset(t0)

                def step(self, t: float, y: Any, r: Any, c: Any = c, steps: list[float] = steps) -> Any:
                    t0 = time.thread_time()
                    u = c.step(t, y, r)
                    steps.append(time.thread_time() - t0)
                    return u

                def stats(self, c: Any = c) -> dict[str, Any]:
                    return c.stats()

            run(dataclasses.replace(sc, duration=10.0 if quick else 30.0), _Timed())
            rows.append({"aircraft": aircraft, "scenario": scenario, "backend": name, "qps": int(len(vs)),
                         "constrained": int(constrained.sum()), "qp_median_s": float(np.median(ts)),
                         "qp_p99_s": float(np.percentile(ts, 99)),
                         "first_move_err_max": float(err.max()) if err.size else 0.0,
                         "first_move_err_median": float(np.median(err)) if err.size else 0.0,
                         "step_median_s": statistics.median(steps),
                         "step_p99_s": float(np.percentile(steps, 99))})  # fmt: skip
    return rows


def format_mpc_backends(rows: list[dict[str, Any]]) -> list[str]:
    """Lines of the section's table."""
    lines = ["MPC QP backends (full model, N = 30; recorded QPs replayed, first-move error on the constrained steps "
             "against Clarabel at 1e-10 [rad or throttle fraction]; closed-loop MPC step):",
             f"  {'aircraft':10s} {'backend':7s} {'QPs':>4s} {'constr':>6s} {'QP med':>9s} {'QP p99':>9s} "
             f"{'err max':>9s} {'err med':>9s} {'step med':>9s} {'step p99':>9s}"]  # fmt: skip
    for r in rows:
        lines.append(f"  {r['aircraft']:10s} {r['backend']:7s} {r['qps']:4d} {r['constrained']:6d} "
                     f"{r['qp_median_s'] * 1e6:7.0f}us {r['qp_p99_s'] * 1e6:7.0f}us {r['first_move_err_max']:9.1e} "
                     f"{r['first_move_err_median']:9.1e} {r['step_median_s'] * 1e6:7.0f}us "
                     f"{r['step_p99_s'] * 1e6:7.0f}us")  # fmt: skip
    return lines


#: Every how many steps a QP of each run goes into the shipped recording (101 + 101 QPs).
_EVERY = {"cessna172": 8, "aerosonde": 6}


def qp_fingerprint(mpc: Any) -> float:
    """A number that changes with the QP's matrices (the sum of the absolute entries of P, A and the data maps):
    the recording's reference is valid for the QP it was solved on."""
    qp = mpc.qp
    bounds = np.concatenate([qp.l0, qp.u0])
    finite = bounds[np.abs(bounds) < 1e19]  # not the infinite sides (1e30)
    return float(sum(np.abs(m).sum() for m in (qp.P.data, qp.A.data, qp.Mq, qp.Ml, qp.Mu, finite)))


def write_recording(path: Any) -> None:
    """Record the runs of :data:`RUNS`, keep every :data:`_EVERY`-th QP, solve them by Clarabel at 1e-10 and write
    ``path`` (CSV: aircraft, step, constrained, the data vector ``v0..`` and the reference first move ``u0..``;
    the header holds the provenance and each design's :func:`qp_fingerprint`)."""
    import clarabel

    lines, header = [], []
    for aircraft, scenario, wind, duration in RUNS:
        ctrl, vs = record_qps(aircraft, scenario, wind, duration)
        idx = np.arange(0, len(vs), _EVERY[aircraft])
        vs = np.array([[float(f"{x:.10g}") for x in v] for v in vs[idx]])  # what the file holds
        ref, constrained = reference_first_moves(ctrl.mpc, vs)
        header.append(f"# fingerprint {aircraft} {qp_fingerprint(ctrl.mpc):.15g}")
        for k, v, u, c in zip(idx, vs, ref, constrained, strict=True):
            lines.append(",".join([aircraft, str(int(k)), str(int(c))] + [f"{x:.10g}" for x in v]
                                  + [f"{x:.15g}" for x in u]))  # fmt: skip
    nv, nu = len(vs[0]), len(ref[0])
    head = [f"# QPs of the linear MPC (full model, N = 30) recorded by fwctl.bench.mpc_backends.write_recording "
            f"({time.strftime('%Y-%m-%d', time.gmtime())}): runs {RUNS}; reference first moves by Clarabel "
            f"{clarabel.__version__} at tol 1e-10 on the data vectors as written (10 digits)", *header,
            "aircraft,step,constrained," + ",".join(f"v{i}" for i in range(nv)) + "," +
            ",".join(f"u{i}" for i in range(nu))]  # fmt: skip
    from pathlib import Path

    Path(path).write_text("\n".join(head + lines) + "\n")


def read_recording(path: Any) -> tuple[dict[str, float], dict[str, dict[str, Any]]]:
    """Fingerprints and, per aircraft, ``{"step", "constrained", "v", "u_ref"}`` arrays of a recording."""
    from pathlib import Path

    fps: dict[str, float] = {}
    rows: dict[str, list[list[str]]] = {}
    cols: list[str] = []
    for line in Path(path).read_text().splitlines():
        if line.startswith("# fingerprint"):
            _, _, name, val = line.split()
            fps[name] = float(val)
        elif line.startswith("aircraft,"):
            cols = line.split(",")
        elif line and not line.startswith("#"):
            rows.setdefault(line.split(",", 1)[0], []).append(line.split(","))
    nv = sum(c.startswith("v") for c in cols)
    out = {}
    for name, rs in rows.items():
        a = np.array([[float(x) for x in r[1:]] for r in rs])
        out[name] = {"step": a[:, 0].astype(int), "constrained": a[:, 1] == 1.0, "v": a[:, 2 : 2 + nv],
                     "u_ref": a[:, 2 + nv :]}  # fmt: skip
    return fps, out


SECTION = Section("mpc_backends", "the MPC's QP backends (OSQP sparse, DAQP condensed) on recorded QPs against a "
                  "1e-10 reference, and the MPC step with each", lambda o: bench_mpc_backends(o.quick),
                  format_mpc_backends)  # fmt: skip
