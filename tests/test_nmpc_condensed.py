"""The NMPC's QP condensed and solved by DAQP (``NMPCSettings.qp_solver="daqp"``, :mod:`fwctl.design.nmpc_condensed`).

(1) On QPs of the running NMPC (the Cessna climbing turn riding its soft bank bound, the Aerosonde course step), the
DAQP path's first move against Clarabel at 1e-10 on the same sparse QP; the reconstructed states satisfy the sparse
QP's dynamics rows. (2) Closed loop, the standard scenarios of both aircraft: the same verdicts as the OSQP NMPC and
commands within a stated bound of its. (3) A bad setting is a ValueError. (4) A DAQP failure goes through the RTI's
fallback (shifted plan, then the unconstrained first move) with a status naming the cause.
"""

from __future__ import annotations

import dataclasses
import pickle

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp

from fwctl.design.nmpc import NMPCController
from fwctl.design.nmpc_problem import NMPCSettings
from fwctl.design.registry import make_controller
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import run
from fwctl.sim.plant import observation
from fwctl.sim.scenario import SCENARIOS, standard_scenario
from fwctl.sim.verdict import judge

INF = 1e30  # the RTI's infinity
#: First-move error of the DAQP path against the 1e-10 reference [rad or throttle fraction]: measured max 5.7e-6
#: (Cessna climbing turn, 10 s, every 4th QP; the Aerosonde course step 2.3e-13); the probe's 2.6e-5 over 1284 QPs.
FIRST_MOVE_TOL = 1e-4
#: Closed loop, largest command difference to the OSQP NMPC (its QPs solved to eps 1e-3, first moves off the
#: reference by up to 3.2e-3), 10 s of each standard scenario: measured 1.45e-2 (the Cessna's throttle in the altitude
#: step), the other channels and cases 1e-16 to 1.3e-2.
COMMAND_TOL = 0.03


def daqp_twin(ctrl: NMPCController) -> NMPCController:
    """The same NMPC design with the condensed QP on DAQP."""
    st = dataclasses.replace(ctrl.settings, qp_solver="daqp")
    return NMPCController(ctrl.model, ctrl.lin, ctrl.tp, st, airspeed_filter=ctrl._asf)


def reference(P: sp.csc_matrix, A: sp.csc_matrix, q, lo, hi) -> tuple[np.ndarray, float]:
    """Clarabel (tolerances 1e-10) on ``min 1/2 x'Px + q'x, lo <= Ax <= hi`` (P upper triangle): x and the cost."""
    eq = lo == hi
    fh, fl = ~eq & (hi < INF), ~eq & (lo > -INF)
    Ac = sp.vstack([A[eq], A[fh], -A[fl]]).tocsc()
    b = np.concatenate([hi[eq], hi[fh], -lo[fl]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(fh.sum() + fl.sum()))]
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = s.tol_ktratio = 1e-10
    sol = clarabel.DefaultSolver(P, q, Ac, b, cones, s).solve()
    assert "Solved" in str(sol.status), sol.status
    return np.array(sol.x), float(sol.obj_val)


def recorded_qps(aircraft: str, scenario: str, duration: float,
                 primal_tol: float | None = None) -> tuple[NMPCController, list]:
    """Fly the DAQP NMPC and keep every QP (sparse data) with the DAQP path's solution."""
    ac = load_aircraft(aircraft)
    sc = standard_scenario(scenario, ac, duration=duration)
    ctrl = daqp_twin(make_controller("nmpc", ac, sc.trim))  # type: ignore[arg-type]
    rti = ctrl.solver
    cqp = rti._cqp
    if primal_tol is not None:
        cqp.settings["primal_tol"] = primal_tol
    solve, rec = cqp.solve, []

    def recording(q, lo, hi):
        out = solve(q, lo, hi)
        rec.append((rti._P_val.copy(), rti._A_val.copy(), q.copy(), lo.copy(), hi.copy(), out))
        return out

    cqp.solve = recording
    tr = run(sc, ctrl)
    assert not tr.diverged
    return ctrl, rec


#: (aircraft, scenario, duration [s], DAQP's primal tolerance (None: its default 1e-6), first-move tolerance, cost
#: tolerance). At DAQP's default the soft rows hold to 1e-6, so the slacks differ from the reference's by up to 1e-6
#: and the cost by up to w1 = 1000 times that (measured 9.5e-4, slacks 9.6e-7, first moves 8.8e-6); at 1e-9 the
#: condensed problem is the sparse one to round-off (measured: cost 5e-12, first moves 1.6e-9).
CASES = [("cessna172", "climbing-turn", 6.0, None, FIRST_MOVE_TOL, 2e-3),
         ("aerosonde", "course-step", 4.0, None, FIRST_MOVE_TOL, 2e-3),
         ("cessna172", "climbing-turn", 6.0, 1e-9, 1e-7, 1e-8)]


@pytest.mark.parametrize("aircraft, scenario, duration, primal_tol, fm_tol, cost_tol", CASES)
def test_condensed_daqp_first_move_matches_a_tight_reference(aircraft, scenario, duration, primal_tol, fm_tol,
                                                              cost_tol):
    ctrl, rec = recorded_qps(aircraft, scenario, duration, primal_tol)
    rti = ctrl.solver
    L = rti.lay
    fu = slice(L.iu, L.iu + L.nu)
    errs, active, iters = [], 0, []
    for Pd, Ad, q, lo, hi, (x, status, it) in rec[::3]:
        assert x is not None, status
        P = sp.csc_matrix((Pd, rti.P.indices, rti.P.indptr), shape=rti.P.shape)
        A = sp.csc_matrix((Ad, rti.A.indices, rti.A.indptr), shape=rti.A.shape)
        xr, obj = reference(P, A, q, lo, hi)
        errs.append(np.abs(x[fu] - xr[fu]).max())
        iters.append(it)
        # the reconstructed states satisfy the sparse QP's dynamics rows (initial value, A_k z_k + B_k u_k - z_k+1)
        r = A[: L.iin] @ x
        assert np.abs(r - lo[: L.iin]).max() <= 1e-9 * (1.0 + np.abs(lo[: L.iin]).max())
        # and the whole solution (states, inputs, slacks) has the reference's cost
        cost = 0.5 * x @ (P @ x + sp.triu(P, 1).T @ x) + q @ x
        assert -1e-8 * (1.0 + abs(obj)) <= cost - obj <= cost_tol, (cost, obj)
        Ax = A @ xr
        active += bool(np.any(xr[L.is_:] > 1e-6) or np.any(np.minimum(Ax - lo, hi - Ax)[L.iin: L.ish] < 1e-7))
    assert max(errs) <= fm_tol, max(errs)
    assert np.median(errs) <= 1e-8
    if aircraft == "cessna172":  # constrained steps among the checked ones (bank bound, rate limits)
        assert active >= 5, active


def test_daqp_nmpc_flies_the_standard_scenarios_as_the_osqp_nmpc():
    for aircraft in ("aerosonde", "cessna172"):
        ac = load_aircraft(aircraft)
        for name in SCENARIOS:
            sc = standard_scenario(name, ac, duration=10.0)
            osqp_nmpc = make_controller("nmpc", ac, sc.trim)
            daqp_nmpc = daqp_twin(osqp_nmpc)  # type: ignore[arg-type]
            a, b = run(sc, osqp_nmpc), run(sc, daqp_nmpc)
            assert a.reason == b.reason and len(a.t) == len(b.t), (aircraft, name)
            assert judge(a).verdict == judge(b).verdict, (aircraft, name, judge(a).detail, judge(b).detail)
            du = np.abs(np.asarray(a.u_cmd) - np.asarray(b.u_cmd)).max()
            assert du <= COMMAND_TOL, (aircraft, name, du)
            assert daqp_nmpc.stats()["fallbacks"] == 0, (aircraft, name)


def test_bad_qp_solver_is_a_value_error():
    ac = load_aircraft("aerosonde")
    st = make_controller("nmpc", ac, standard_scenario("course-step", ac, duration=1.0).trim).settings
    with pytest.raises(ValueError, match="qp_solver must be one of osqp, daqp, got 'qpoases'"):
        dataclasses.replace(st, qp_solver="qpoases")
    assert NMPCSettings.__dataclass_fields__["qp_solver"].default == "osqp"


def test_daqp_failure_flies_the_fallbacks_with_its_status():
    ac = load_aircraft("aerosonde")
    sc = standard_scenario("course-step", ac, duration=1.0)
    ctrl = daqp_twin(make_controller("nmpc", ac, sc.trim))  # type: ignore[arg-type]
    tp = sc.trim
    y = observation(ctrl.model, tp.x, np.zeros(6))
    ref = np.array([tp.altitude + 10.0, 0.2, tp.Va, 0.0])
    for i in range(3):
        ctrl.step(0.05 * i, y, ref)
        assert ctrl.last_info["status"] == "solved" and not ctrl.last_info["fallback"]
    cqp = ctrl.solver._cqp
    cqp.settings["iter_limit"] = 0  # DAQP stops before its first iteration: every solve fails
    cqp.reset()
    N = ctrl.settings.N
    kinds = []
    for i in range(N + 2):
        u = ctrl.step(0.05 * (3 + i), y, ref)
        assert np.all(np.isfinite(u))
        assert ctrl.last_info["status"] == "daqp: iteration limit (exitflag -4)"
        kinds.append(ctrl.last_info["fallback_kind"])
    # the remainder of the last good plan for N - 1 samples, then the unconstrained first move
    assert kinds == ["shifted"] * (N - 1) + ["lqr"] * 3
    assert ctrl.stats()["fallbacks"] == N + 2
    del cqp.settings["iter_limit"]
    cqp.reset()
    ctrl.step(0.05 * (N + 5), y, ref)
    assert ctrl.last_info["status"] == "solved"


@pytest.mark.parametrize("shift", [0.05, 0.2])
def test_violated_soft_rows_carry_the_nmpcs_slack_penalties(shift):
    # the recorded QPs mostly hold the soft rows exactly (the L1 penalty is exact), so the slacks' weights are checked
    # here: the last prepared QP with the soft bounds moved by `shift` [rad] into the planned trajectory (slacks of
    # that size, the quadratic penalty 1 / 2 w2 s^2 a few percent of the linear one at 0.05, ~10 % at 0.2)
    ctrl, _ = recorded_qps("cessna172", "climbing-turn", 3.0, primal_tol=1e-9)
    rti = ctrl.solver
    L = rti.lay
    q, lo, hi = rti._q.copy(), rti._l.copy(), rti._u.copy()  # the preparation's vectors: gap 0
    fin = hi[L.ish: L.isl] < INF
    hi[L.ish: L.isl][fin] -= shift
    fin = lo[L.isl: L.iss] > -INF
    lo[L.isl: L.iss][fin] += shift
    x, status, _ = rti._cqp.solve(q, lo, hi)
    assert x is not None, status
    P = sp.csc_matrix((rti._P_val, rti.P.indices, rti.P.indptr), shape=rti.P.shape)
    A = sp.csc_matrix((rti._A_val, rti.A.indices, rti.A.indptr), shape=rti.A.shape)
    xr, obj = reference(P, A, q, lo, hi)
    assert xr[L.is_:].max() > 0.5 * shift  # slacks of the size of the shift
    assert np.abs(x[L.is_:] - xr[L.is_:]).max() <= 1e-7
    assert np.abs(x[L.iu: L.is_] - xr[L.iu: L.is_]).max() <= 1e-7


def test_daqp_nmpc_repeats_after_reset_and_pickles():
    # the working set is forgotten at reset (a run after a reset repeats the first), and qp_solver survives a pickle
    ac = load_aircraft("cessna172")
    sc = standard_scenario("climbing-turn", ac, duration=4.0)
    ctrl = daqp_twin(make_controller("nmpc", ac, sc.trim))  # type: ignore[arg-type]
    first, second = run(sc, ctrl), run(sc, ctrl)
    twin = pickle.loads(pickle.dumps(ctrl))
    assert twin.settings.qp_solver == "daqp"
    third = run(sc, twin)
    assert np.array_equal(np.asarray(first.u_cmd), np.asarray(second.u_cmd))
    assert np.array_equal(np.asarray(first.u_cmd), np.asarray(third.u_cmd))
