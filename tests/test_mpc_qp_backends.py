"""The linear MPC's QP backends on recorded QPs (tests/reference/mpc_qps.csv) against a 1e-10 reference.

The recording holds 202 QPs of closed-loop runs of the full-model MPC at N = 30 (the Cessna's climbing turn, the
Aerosonde's altitude step in moderate turbulence: :func:`fwctl.bench.mpc_backends.write_recording`) as their data
vectors, with the first moves Clarabel finds at tol 1e-10 and whether an input, rate or soft bound is active. The
default backend (DAQP on the condensed QP) must give first moves within 1e-4 [rad or throttle fraction] of the
reference on every recorded step (the issue's bound for the default is 1e-3; measured: 1.2e-5 at most on 1400
replayed QPs, `fwctl bench --sections mpc_backends`, DAQP's primal tolerance being 1e-6).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.bench.mpc_backends import mpc_for, qp_fingerprint, read_recording
from fwctl.design.mpc_qp import MPCSettings

RECORDING = Path(__file__).parent / "reference" / "mpc_qps.csv"


@pytest.fixture(scope="module")
def recording():
    return read_recording(RECORDING)


@pytest.fixture(scope="module", params=["cessna172", "aerosonde"])
def case(request, recording):
    fps, rows = recording
    name = request.param
    scenario = {"cessna172": "climbing-turn", "aerosonde": "altitude-step"}[name]
    ctrl, _ = mpc_for(name, scenario, MPCSettings.__dataclass_fields__["qp_solver"].default)
    if qp_fingerprint(ctrl.mpc) != pytest.approx(fps[name], rel=1e-9):
        pytest.fail(f"{RECORDING.name} was recorded on another {name} MPC design: regenerate it with "
                    "fwctl.bench.mpc_backends.write_recording")  # fmt: skip
    return name, ctrl, rows[name]


def _replay(mpc, v):
    nz, nt = mpc.aug.nz, mpc.aug.nt
    return mpc.solve(v[:nz], v[nz : nz + nt], v[nz + nt :])


def test_default_backend_is_daqp_and_its_first_moves_are_exact(case):
    name, ctrl, rec = case
    assert ctrl.settings.qp_solver == "daqp"
    mpc = ctrl.mpc
    mpc.reset()
    err = []
    for v, u_ref in zip(rec["v"], rec["u_ref"], strict=True):
        plan = _replay(mpc, v)
        assert plan.fallback == "none"
        err.append(np.max(np.abs(plan.u[0] - u_ref)))
    err = np.array(err)
    assert err.max() <= 1e-4, (name, err.max())
    if name == "cessna172":  # the recording has constrained steps (throttle on its stop, rates, bank)
        assert rec["constrained"].sum() >= 30 and err[rec["constrained"]].max() <= 1e-4
    # the QP's own solution met every hard bound: nothing was projected
    assert mpc.projections == 0 and mpc.solves == len(rec["v"])


def test_condensed_plan_states_follow_the_prediction_model(case):
    # the reconstructed states z = F w + Zv v + Z0 satisfy z_{k+1} = Ad z_k + Bd du_k + E r, z_0 = z0 (1e-9:
    # triangular solves on states of order 1-100)
    _, ctrl, rec = case
    mpc, a = ctrl.mpc, ctrl.mpc.aug
    mpc.reset()
    for v in rec["v"][::10]:
        plan = _replay(mpc, v)
        z0, r = v[: a.nz], v[a.nz : a.nz + a.nt]
        np.testing.assert_allclose(plan.z[0], z0, atol=1e-9)
        pred = plan.z[:-1] @ a.Ad.T + plan.u @ a.Bd.T + a.E @ r
        np.testing.assert_allclose(plan.z[1:], pred, atol=1e-9 * max(1.0, np.abs(plan.z).max()))


def test_osqp_backend_solves_the_same_problem(case):
    # the sparse OSQP path on the same QPs: same problem, ADMM accuracy (eps 1e-3 with its bound margin)
    name, ctrl, rec = case
    scenario = {"cessna172": "climbing-turn", "aerosonde": "altitude-step"}[name]
    osqp_ctrl, _ = mpc_for(name, scenario, "osqp")
    m = osqp_ctrl.mpc
    err = [np.max(np.abs(_replay(m, v).u[0] - u)) for v, u in zip(rec["v"], rec["u_ref"], strict=True)]
    assert np.median(err) < 1e-2


def test_dropped_rate_rows_are_caught_before_any_projection(case, monkeypatch):
    # issue 24: the plan's hard bounds are checked on the QP's own solution. A QP built without its input-rate
    # rows (bounds opened to +-1e30) plans moves faster than the rate limit: every such plan is counted as
    # projected with its violation, and the applied plan is the projection (it meets the rate limit)
    import fwctl.design.mpc as mpc_mod
    from fwctl.design.mpc import LinearMPC

    name, ctrl, rec = case
    build = mpc_mod.build_qp

    def without_rates(lin, aug, settings):
        qp = build(lin, aug, settings)
        N, nz, nu = settings.N, aug.nz, aug.nu
        rate = slice((N + 1) * nz + N * nu, (N + 1) * nz + 2 * N * nu)
        l0, u0 = qp.l0.copy(), qp.u0.copy()
        l0[rate], u0[rate] = -1e30, 1e30
        return dataclasses.replace(qp, l0=l0, u0=u0)

    monkeypatch.setattr(mpc_mod, "build_qp", without_rates)
    from fwctl.design.registry import design_model
    from fwctl.model.dynamics import Model
    from fwctl.sim.scenario import standard_scenario

    ac = shipped_aircraft(name)
    scenario = {"cessna172": "climbing-turn", "aerosonde": "altitude-step"}[name]
    lin = design_model(Model(ac), standard_scenario(scenario, ac).trim)
    broken = LinearMPC(lin, ctrl.settings)
    nz = broken.aug.nz
    for v in rec["v"][::4]:
        v = v.copy()
        v[nz] -= 30.0  # the altitude reference moved by 30 m: fast moves planned
        plan = _replay(broken, v)
        du_prev = v[-broken.aug.nu :]
        steps = np.abs(np.diff(np.vstack([du_prev, plan.u]), axis=0))
        assert np.all(steps <= broken.rate_step + 1e-12)
    assert broken.projections > 0 and broken.max_violation > 1e-3


def test_long_horizons_keep_the_sparse_osqp_path(case):
    # the condensed Hessian is dense: beyond DAQP_MAX_VARIABLES condensed variables the sparse path solves
    from fwctl.design.mpc import DAQP_MAX_VARIABLES, LinearMPC
    from fwctl.design.registry import design_model
    from fwctl.model.dynamics import Model
    from fwctl.sim.scenario import standard_scenario

    name, ctrl, _ = case
    ac = shipped_aircraft(name)
    lin = design_model(Model(ac), standard_scenario("altitude-step", ac).trim)
    per_stage = ctrl.mpc.aug.nu + ctrl.mpc.qp.G.shape[0]
    n_long = DAQP_MAX_VARIABLES // per_stage + 1
    long_mpc = LinearMPC(lin, dataclasses.replace(ctrl.settings, N=n_long))
    assert ctrl.mpc.qp_backend == "daqp" and long_mpc.qp_backend == "osqp"
    a = long_mpc.aug
    plan = long_mpc.solve(np.zeros(a.nz), np.zeros(a.nt), np.zeros(a.nu))
    assert plan.fallback == "none" and plan.u.shape == (n_long, a.nu)
