"""Linear MPC on OSQP: agreement with the cvxpy twin, constraints, soft constraints, fallback, tracking."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import shipped_aircraft, trim_ref

from fwctl.design.envelope import envelope
from fwctl.design.linear_common import LinearPlant, LinearSimulator, load_seed001_plant, wrap_pi
from fwctl.design.linear_settings import BrysonWeights
from fwctl.design.mpc import LinearMPC, MPCController, MPCSettings, OSQPSettings, SoftConstraints, plan_violation
from fwctl.design.mpc_cvxpy import CvxpyMPC, CvxpyMPCController
from fwctl.design.protocol import Controller, Ref
from fwctl.model.state import NX, Ctrl, Obs, X

TABLE = Path(__file__).parent / "reference" / "cessna172_seed001_AB.toml"
TIGHT = OSQPSettings(eps_abs=1e-9, eps_rel=1e-9, polish=True, max_iter=200000, time_limit=30.0,
                     check_termination=25)
#: reference-deviation scale per tracked output for the random problems: altitude [m], course [rad], ...
REF_SCALE = {"altitude": 40.0, "course": 0.8, "airspeed": 6.0, "sideslip": 0.05}


#: the seed table is the Cessna 172: its file's envelope, weights at the table's trim airspeed
ENV = envelope(shipped_aircraft("cessna172"))
ENV_SOFT = SoftConstraints.from_envelope(ENV)


def settings(**kw) -> MPCSettings:
    """MPCSettings with the Cessna's envelope and weights unless given."""
    base = {"weights": BrysonWeights.for_airspeed(62.3866), "limits": ENV.actuators, "soft": ENV_SOFT}
    return MPCSettings(**{**base, **kw})


@pytest.fixture(scope="module")
def cessna() -> LinearPlant:
    return load_seed001_plant(TABLE)


def random_problem(rng: np.random.Generator, mpc: LinearMPC):
    a = mpc.aug
    z0 = np.zeros(a.nz)
    z0[: a.nx] = rng.normal(0.0, 0.05, a.nx)
    z0[a.nx:] = rng.normal(0.0, 2.0, a.nt)
    r = rng.normal(0.0, 1.0, a.nt) * np.array([REF_SCALE[t] for t in a.sub.tracked])
    du_prev = rng.uniform(mpc.lo_u, mpc.hi_u) * 0.5
    return z0, r, du_prev



@pytest.mark.parametrize("model", ["lon", "lat", "full"])
def test_osqp_plan_equals_cvxpy_plan(cessna, model):
    st = settings(model=model, N=15, osqp=TIGHT)
    osqp_mpc = LinearMPC(cessna, st)
    twin = CvxpyMPC(cessna, st)
    assert twin.problem.is_dcp(dpp=True)
    rng = np.random.default_rng(20261212)
    active = 0
    for _ in range(6):
        z0, r, du_prev = random_problem(rng, osqp_mpc)
        p1 = osqp_mpc.solve(z0, r, du_prev)
        p2 = twin.solve(z0, r, du_prev)
        assert p1.fallback == "none" and p2.fallback == "none"
        # both solved to ~1e-9; 1e-4 rad (or throttle fraction) is the agreement the design asks for
        np.testing.assert_allclose(p1.u[0], p2.u[0], atol=1e-4)
        np.testing.assert_allclose(p1.u, p2.u, atol=1e-4)
        np.testing.assert_allclose(p1.z, p2.z, atol=1e-3 * max(1.0, np.abs(p2.z).max()))
        margin = st.osqp.bound_margin + 1e-7
        active += int(np.any(p2.u >= osqp_mpc.hi_u - margin) or np.any(p2.u <= osqp_mpc.lo_u + margin)
                      or np.any(np.abs(np.diff(np.vstack([du_prev, p2.u]), axis=0)) >= osqp_mpc.rate_step
                                - margin))
    assert active >= 2, "the random problems should exercise active input / rate constraints"


def test_unconstrained_first_move_equals_lqr(cessna):
    # with no rate penalty and no active constraint, the DARE terminal cost makes the finite-horizon
    # MPC equal to the infinite-horizon LQR of the same augmented model (1e-6: solver tolerance)
    w = dataclasses.replace(BrysonWeights.for_airspeed(62.3866), rate_e=math.inf, rate_a=math.inf,
                            rate_r=math.inf, rate_t=math.inf)
    st = settings(model="full", N=20, weights=w, osqp=TIGHT)
    mpc = LinearMPC(cessna, st)
    a = mpc.aug
    z0 = np.zeros(a.nz)
    z0[: a.nx] = 1e-4
    r = np.array([0.1, 0.002, 0.02, 0.0])
    plan = mpc.solve(z0, r, np.zeros(a.nu))
    zss, duss = a.target(r)
    lqr = duss - a.K @ (z0 - zss)
    assert np.all(np.abs(lqr) < 0.5 * mpc.rate_step)  # no constraint active
    np.testing.assert_allclose(plan.u[0], lqr, atol=1e-7)
    # without a rate weight the fallback's first-move gain is the LQR gain (1e-8: Riccati fixed point)
    np.testing.assert_allclose(mpc.K_first, np.hstack([a.K, np.zeros((a.nu, a.nu))]), atol=1e-8)


def _unconstrained_first_move(mpc: LinearMPC, z0, r, du_prev):
    """Exact first move of the MPC QP without its inequality rows (a sparse KKT solve, no ADMM tolerance)."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    qp, a = mpc.qp, mpc.aug
    d = mpc._M @ np.concatenate([z0, r, du_prev])
    q, l_ = qp.q0 + d[: qp.n], qp.l0 + d[qp.n: qp.n + qp.m]
    neq = (mpc.N + 1) * a.nz
    Aeq = qp.A[:neq]
    P = qp.P + sps.triu(qp.P, 1).T
    sol = spla.spsolve(sps.bmat([[P, Aeq.T], [Aeq, None]], format="csc"), np.concatenate([-q, l_[:neq]]))
    return sol[neq: neq + a.nu]


@pytest.mark.parametrize("model", ["lon", "full"])
def test_lqr_fallback_is_the_mpc_first_move_with_rate_weight(cessna, model):
    # review defect: the fallback used the LQR gain K, which ignores the input-rate weight Rd (its first
    # move was 3-8x the MPC's); the fallback gain is the first-stage gain of the same problem with Rd
    st = settings(model=model, N=30, qp_solver="osqp")  # OSQP's max_iter forces the failed solve
    mpc = LinearMPC(cessna, st)
    a = mpc.aug
    rng = np.random.default_rng(11)
    for _ in range(3):
        z0 = np.zeros(a.nz)
        z0[: a.nx] = rng.normal(0.0, 1e-4, a.nx)
        r = rng.normal(0.0, 1e-3, a.nt)
        du_prev = rng.normal(0.0, 1e-3, a.nu)
        exact = _unconstrained_first_move(mpc, z0, r, du_prev)
        zss, duss = a.target(r)
        law = duss - mpc.K_first @ np.concatenate([z0 - zss, du_prev - duss])
        scale = np.abs(exact).max()
        np.testing.assert_allclose(law, exact, rtol=0, atol=1e-6 * scale)  # ~6 digits (KKT round-off)
        plain = duss - a.K @ (z0 - zss)
        assert np.abs(plain - exact).max() > 0.2 * scale  # the old law is far off: the test can fail
    # the fallback applies exactly that law: force it from a cold start (no previous plan to shift)
    z0 = np.zeros(a.nz)
    z0[: a.nx] = 1e-4
    r, du_prev = np.full(a.nt, 1e-3), np.zeros(a.nu)
    cold = dataclasses.replace(st.osqp, max_iter=1, accept_inaccurate=False, warm_start=False)
    mpc = LinearMPC(cessna, dataclasses.replace(st, osqp=cold))
    plan = mpc.solve(z0, r, du_prev)
    assert plan.fallback == "lqr"
    np.testing.assert_allclose(plan.u[0], _unconstrained_first_move(mpc, z0, r, du_prev), rtol=1e-6, atol=1e-12)


def test_closed_loop_plans_never_violate_hard_constraints(cessna):
    st = settings(model="full", N=30)
    ctrl = MPCController(cessna, st)
    sim = LinearSimulator(cessna, st.dt)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 60.0
    ref[Ref.COURSE] = wrap_pi(ref[Ref.COURSE] + math.radians(90.0))
    ref[Ref.AIRSPEED] += 5.0
    lo, hi, rate = st.limits.arrays()
    u_prev = cessna.u0.copy()
    mpc = ctrl.mpc
    saturated = 0
    for k in range(int(20.0 / st.dt)):
        y = sim.observe()
        du_prev = u_prev - cessna.u0
        u = ctrl.step(k * st.dt, y, ref)
        plan = mpc.last_plan
        # the plan is projected if the ADMM solution is off by more than the bound margin; 1e-12 is
        # the rounding of (prev + step) - prev
        assert plan_violation(plan.u, du_prev, mpc.lo_u, mpc.hi_u, mpc.rate_step) <= 1e-12
        assert np.all(u >= lo) and np.all(u <= hi)
        assert np.all(np.abs(u - u_prev) <= rate * st.dt + 1e-12)
        saturated += int(np.any(u >= hi - 1e-3) or np.any(np.abs(u - u_prev) >= rate * st.dt - 1e-3))
        u_prev = u
        sim.step(u)
    assert saturated > 10  # the manoeuvre does drive inputs to their limits
    assert ctrl.stats()["fallbacks"] == 0


def test_soft_bank_limit_relaxes_instead_of_infeasible(cessna):
    # start banked at 60 deg with a 45 deg soft limit: no input sequence can satisfy the limit at
    # k = 1, so a hard constraint would be infeasible; the soft one is violated with a positive slack
    st = settings(model="lat", N=20, soft=dataclasses.replace(ENV_SOFT, phi_max=math.radians(45.0)))
    mpc = LinearMPC(cessna, st)
    a = mpc.aug
    z0 = np.zeros(a.nz)
    z0[list(a.sub.states).index(int(X.PHI))] = math.radians(60.0)
    plan = mpc.solve(z0, np.zeros(a.nt), np.zeros(a.nu))
    assert mpc.last_info["status"] == "solved" and plan.fallback == "none"
    assert plan.slack[0, 0] > math.radians(10.0)
    phi_pred = plan.z[:, list(a.sub.states).index(int(X.PHI))]
    assert phi_pred[-1] < math.radians(45.0)  # and the bank is brought back within the limit
    # the slack covers exactly the excess bank angle: s_k = max(|phi_k| - phi_max, 0) (1e-3 rad: eps)
    np.testing.assert_allclose(plan.slack[:, 0], np.maximum(np.abs(phi_pred[1:]) - math.radians(45.0), 0.0),
                               atol=1e-3)


def test_soft_alpha_band_is_a_row_of_the_qp(cessna):
    """A 60 m climb asks for far more angle of attack than a band 2 deg above trim: the QP's alpha row holds the
    predicted alpha (the model's alpha output row) down, its slack covers exactly the excess, and without the band
    (40 deg) the same climb plans twice the angle."""
    alpha0 = math.atan2(cessna.x0[X.W], cessna.x0[X.U])  # trim alpha [rad] (no y0 on the seed plant)
    c = np.asarray(cessna.C)[list(cessna.output_names).index("alpha")]
    peaks = []
    for alpha_max in (alpha0 + math.radians(2.0), math.radians(40.0)):
        mpc = LinearMPC(cessna, settings(model="lon", N=30, soft=dataclasses.replace(ENV_SOFT, alpha_max=alpha_max)))
        a = mpc.aug
        r = np.zeros(a.nt)
        r[list(a.sub.tracked).index("altitude")] = 60.0
        plan = mpc.solve(np.zeros(a.nz), r, np.zeros(a.nu))
        assert mpc.last_info["status"] == "solved" and plan.fallback == "none"
        alpha = alpha0 + plan.z[:, : a.nx] @ c[list(a.sub.states)]
        assert plan.slack.shape == (30, 1)  # the alpha row (no bank row in the longitudinal model)
        np.testing.assert_allclose(plan.slack[:, 0], np.maximum(alpha[1:] - alpha_max, 0.0), atol=1e-6)
        peaks.append(float(alpha.max()))
    assert peaks[0] > math.radians(2.0) and peaks[1] > 2.0 * peaks[0]  # the band binds, and it is what holds alpha


def test_failed_solve_falls_back_and_is_counted(cessna):
    st = settings(model="full", N=20, qp_solver="osqp")  # OSQP's max_iter forces the failed solve
    mpc = LinearMPC(cessna, st)
    a = mpc.aug
    z0, r, du = np.zeros(a.nz), np.array([10.0, 0.3, 2.0, 0.0]), np.zeros(a.nu)
    good = mpc.solve(z0, r, du)
    assert good.fallback == "none"
    mpc.update_solver_settings(dataclasses.replace(st.osqp, max_iter=1, accept_inaccurate=False))
    kinds = []
    du_prev = good.u[0]
    for _ in range(st.N + 2):
        plan = mpc.solve(z0, r, du_prev)
        kinds.append(plan.fallback)
        assert mpc.last_info["fallback"] and mpc.last_info["status"] != "solved"
        # 1e-12: (prev + step) - prev may differ from step by one rounding error
        assert plan_violation(plan.u, du_prev, mpc.lo_u, mpc.hi_u, mpc.rate_step) <= 1e-12
        du_prev = plan.u[0]
    # the shifted previous plan first (while it lasts: N - 1 steps), then the LQR law
    assert kinds[: st.N - 1] == ["shifted"] * (st.N - 1) and kinds[st.N - 1:] == ["lqr"] * 3
    stats = mpc.solver_stats()
    assert stats["fallbacks"] == st.N + 2 and stats["solves"] == st.N + 3


def test_controller_fallback_from_cold_never_raises(cessna):
    # accept_inaccurate=False: one ADMM iteration from the LQR guess is often already "solved
    # inaccurate" (residuals within 10x eps), which would (by default) be accepted
    st = settings(model="full", N=10, osqp=OSQPSettings(max_iter=1, accept_inaccurate=False), qp_solver="osqp")
    ctrl = MPCController(cessna, st)
    sim = LinearSimulator(cessna, st.dt)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 10.0
    for k in range(40):
        sim.step(ctrl.step(k * st.dt, sim.observe(), ref))
    s = ctrl.stats()
    assert s["fallbacks"] == 40 and s["solves"] == 40 and s["inaccurate"] == 0
    assert -sim.observe()[Obs.PD] > ref[Ref.ALTITUDE] - 10.0  # the LQR fallback climbs


@pytest.mark.parametrize("model", ["lon", "lat", "full"])
def test_mpc_tracks_steps_without_offset_under_disturbance(cessna, model):
    # constant force disturbance plus a constant airspeed offset (steady headwind) on the linear plant;
    # integral states in the prediction model remove the steady-state error. Tolerances: the slowest
    # closed-loop mode has tau ~ 10 s, 120 s leaves < 1 cm (or 1e-3 rad) of the step.
    st = settings(model=model, N=20)
    ctrl = MPCController(cessna, st)
    assert isinstance(ctrl, Controller) and ctrl.name == "mpc"
    sim = LinearSimulator(cessna, st.dt)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 20.0
    ref[Ref.AIRSPEED] += 2.0
    ref[Ref.COURSE] = wrap_pi(ref[Ref.COURSE] + math.radians(25.0))
    d = np.zeros(NX)
    d[X.U], d[X.V] = -0.04 * st.dt, 0.03 * st.dt
    phi_max = 0.0
    for k in range(int(120.0 / st.dt)):
        y = sim.observe()
        y[Obs.VA] += 1.0
        u = ctrl.step(k * st.dt, y, ref)
        sim.step(u)
        sim.dx = sim.dx + d
        phi_max = max(phi_max, abs(y[Obs.PHI]))
    y = sim.observe()
    assert -y[Obs.PD] == pytest.approx(ref[Ref.ALTITUDE], abs=0.01)
    assert y[Obs.VA] + 1.0 == pytest.approx(ref[Ref.AIRSPEED], abs=0.01)
    assert y[Obs.CHI] == pytest.approx(ref[Ref.COURSE], abs=1e-3)
    if model != "lon":  # with "lon" the lateral axis is flown by the LQR, which has no bank limit
        assert phi_max < st.soft.phi_max + math.radians(2.0)  # soft bank limit (2 deg: slack allowance)
    assert ctrl.stats()["fallbacks"] == 0


def test_altitude_step_signs(cessna):
    st = settings(model="full", N=30)
    ctrl = MPCController(cessna, st)
    sim = LinearSimulator(cessna, st.dt)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 20.0
    u = ctrl.step(0.0, sim.observe(), ref)
    assert u[Ctrl.ELEVATOR] < cessna.u0[Ctrl.ELEVATOR]  # trailing edge up: nose up
    assert u[Ctrl.THROTTLE] > cessna.u0[Ctrl.THROTTLE]


def test_cvxpy_controller_matches_osqp_controller(cessna):
    st = settings(model="lon", N=10, osqp=TIGHT)
    c1, c2 = MPCController(cessna, st), CvxpyMPCController(cessna, st)
    assert c2.name == "mpc-cvxpy" and isinstance(c2, Controller)
    sims = [LinearSimulator(cessna, st.dt), LinearSimulator(cessna, st.dt)]
    for s in sims:
        s.reset()
    ref = trim_ref(sims[0])
    ref[Ref.ALTITUDE] += 10.0
    for k in range(30):
        u1 = c1.step(k * st.dt, sims[0].observe(), ref)
        u2 = c2.step(k * st.dt, sims[1].observe(), ref)
        np.testing.assert_allclose(u1, u2, atol=1e-4)  # same problem, both solved to ~1e-9
        sims[0].step(u1)
        sims[1].step(u2)


def test_reset_restores_first_step(cessna):
    st = settings(model="full", N=15)
    ctrl = MPCController(cessna, st)
    sim = LinearSimulator(cessna, st.dt)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.COURSE] += 0.2
    u_first = ctrl.step(0.0, sim.observe(), ref)
    for k in range(10):
        sim.step(ctrl.step(k * st.dt, sim.observe(), ref))
    ctrl.reset()
    sim.reset()
    np.testing.assert_allclose(ctrl.step(0.0, sim.observe(), ref), u_first, atol=1e-3)  # eps 1e-3 solves
    assert ctrl.stats()["solves"] == 1


def test_reset_restores_an_adapted_rho(cessna):
    # a solve far from its start (15 deg beyond the soft bank limit) adapts rho; OSQP keeps the adapted
    # value, so without the restore the same problem after reset() takes another path (measured 138
    # iterations, then 108 with a plan 9e-3 rad away)
    st = settings(model="lat", N=20, soft=dataclasses.replace(ENV_SOFT, phi_max=math.radians(45.0)))
    mpc = LinearMPC(cessna, st)
    a = mpc.aug
    z0 = np.zeros(a.nz)
    z0[list(a.sub.states).index(int(X.PHI))] = math.radians(60.0)
    first = mpc.solve(z0, np.zeros(a.nt), np.zeros(a.nu))
    iters = mpc.last_info["iter"]
    assert iters > st.osqp.adaptive_rho_interval  # long enough for rho to adapt
    mpc.reset()
    again = mpc.solve(z0, np.zeros(a.nt), np.zeros(a.nu))
    assert mpc.last_info["iter"] == iters
    np.testing.assert_array_equal(again.u, first.u)  # same deterministic computation


def test_private_solver_path_falls_back_to_public_api(cessna):
    # the per-step path uses OSQP's private extension object; if its API changes, the public one takes
    # over and gives the same plans (same solver calls: bit-identical)
    st = settings(model="full", N=15, qp_solver="osqp")  # the OSQP extension object
    fast, safe = LinearMPC(cessna, st), LinearMPC(cessna, st)
    safe._solver = object()  # an extension object without the expected methods
    rng = np.random.default_rng(7)
    for _ in range(3):
        z0, r, du_prev = random_problem(rng, fast)
        np.testing.assert_array_equal(fast.solve(z0, r, du_prev).u, safe.solve(z0, r, du_prev).u)
        assert fast.last_info["iter"] == safe.last_info["iter"]
    assert safe._solver is None and fast._solver is not None


class _RenamedInfo:
    """An OSQP extension object whose ``info`` lost its ``status_val`` field (a changed private API)."""

    def __init__(self, solver):
        self._s = solver

    def __getattr__(self, name):
        return getattr(self._s, name)

    @property
    def info(self):
        real = self._s.info
        return type("Info", (), {"status": real.status, "iter": real.iter, "run_time": real.run_time})()


def test_changed_private_info_falls_back_to_public_api(cessna):
    # review defect: the read of info.status_val sat outside the private-path guard, so a changed OSQP
    # interface raised AttributeError out of solve() instead of switching to the public API
    st = settings(model="full", N=15, qp_solver="osqp")  # the OSQP extension object
    ref_mpc, mpc = LinearMPC(cessna, st), LinearMPC(cessna, st)
    assert mpc._solver is not None
    mpc._solver = _RenamedInfo(mpc._solver)
    z0, r, du_prev = random_problem(np.random.default_rng(3), mpc)
    plan = mpc.solve(z0, r, du_prev)  # must not raise
    assert mpc._solver is None and plan.fallback == "none"
    assert mpc.last_info["status"] == "solved"
    # the aborted private solve ran (and may have adapted rho), so the public re-solve is not bit-identical;
    # both are eps = 1e-3 solves of the same QP (first moves within ~3e-3 of the exact one, see the bench)
    np.testing.assert_allclose(plan.u[0], ref_mpc.solve(z0, r, du_prev).u[0], atol=1e-2)
    mpc.solve(z0, r, du_prev)  # and it keeps working on the public path
    assert mpc.last_info["status"] == "solved"


def test_bench_row_for_an_aircraft_with_accuracy():
    from fwctl.bench.mpc import run_mpc_bench

    rows = run_mpc_bench(models=("lon",), horizons=(10,), steps=40, cvxpy_steps=3, aircraft="aerosonde",
                         repeats=2, accuracy=True)
    (r,) = rows
    assert r["aircraft"] == "aerosonde" and r["passes"] == 2 and r["steps"] == 40 and r["fallbacks"] == 0
    assert r["warm_iters_median"] <= r["warm_iters_p99"] <= r["warm_iters_max"]
    assert 0.0 <= r["first_move_err_median"] <= r["first_move_err_p99"] <= r["first_move_err_max"]
    # eps = 1e-3 solves: measured first moves within 3.4e-3 of the reference on the transients (the
    # dual tolerance is relative to |q| ~ 1e3); 1e-2 would flag a wrong reference or a broken replay
    assert r["first_move_err_max"] < 1e-2


def test_osqp_settings_mapping():
    kw = OSQPSettings().as_kwargs()
    assert kw["time_limit"] >= 1e9  # None: OSQP's "no limit" (1e10 s), the work bounded by max_iter
    assert kw["check_dualgap"] is False and kw["polishing"] is False
    assert OSQPSettings(time_limit=0.01).as_kwargs()["time_limit"] == 0.01
    with pytest.raises(ValueError):
        OSQPSettings(time_limit=-1.0)
    with pytest.raises(ValueError):
        OSQPSettings(time_limit=math.nan)


def test_bad_settings_raise(cessna):
    with pytest.raises(ValueError):
        settings(N=0)
    with pytest.raises(ValueError):
        settings(model="roll")
    with pytest.raises(ValueError):
        settings(dt=-0.1)
    with pytest.raises(ValueError):
        OSQPSettings(eps_abs=-1e-3)
    with pytest.raises(ValueError):
        OSQPSettings(check_termination=0)
    with pytest.raises(ValueError):
        OSQPSettings(alpha=2.5)
    with pytest.raises(ValueError):
        SoftConstraints(phi_max=0.5, alpha_min=0.3, alpha_max=0.1)
    with pytest.raises(TypeError):
        MPCSettings(model="full", N=10)  # no weights, limits or soft bounds: they must be given
    with pytest.raises(ValueError):
        MPCSettings(weights=BrysonWeights(), limits=ENV.actuators, soft=ENV)
    mpc = LinearMPC(cessna, settings(model="lon", N=5))
    with pytest.raises(ValueError):
        mpc.solve(np.full(mpc.aug.nz, np.nan), np.zeros(mpc.aug.nt), np.zeros(mpc.aug.nu))
    with pytest.raises(ValueError):
        mpc.update_solver_settings(dataclasses.replace(mpc.settings.osqp, scaling=3))
    with pytest.raises(ValueError):  # OSQP would silently keep the old sigma
        mpc.update_solver_settings(dataclasses.replace(mpc.settings.osqp, sigma=1e-4))
    with pytest.raises(ValueError):
        CvxpyMPC(cessna, settings(model="lon", N=5), solver="GUROBI")


@pytest.mark.parametrize(("aircraft", "scen", "wind"), [("cessna172", "climbing-turn", None),
                                                         ("aerosonde", "altitude-step", "moderate"),
                                                         ("x8", "course-step", "light")])  # fmt: skip
def test_compiled_work_around_the_qp_flies_as_the_numpy_step(aircraft, scen, wind):
    # fwctl/design/mpc_law.py (airspeed filter, deviations, errors, data vector; saturation, its side, conditional
    # integration) against the numpy step in the harness: the X8 without rudder, turbulence (the filter), the
    # Cessna's saturated climbing turn. The expression sums its products in column order where numpy's BLAS may
    # group them differently (1e-16), and the closed loop through the QP carries that along: 1e-10 relative
    # (measured 7e-14 on the inputs, 3e-13 m on the positions)
    from fwctl.design.registry import design_model, mpc_settings
    from fwctl.model.dynamics import Model
    from fwctl.sim.harness import run as fly
    from fwctl.sim.scenario import standard_scenario

    ac = shipped_aircraft(aircraft)
    sc = standard_scenario(scen, ac, wind=wind, duration=20.0, seed=2)
    lin = design_model(Model(ac), sc.trim)
    st = mpc_settings(ac, lin, 0.05, 30, "full")
    fast, ref = MPCController(lin, st), MPCController(lin, st, compiled=False)
    assert fast.compiled and not ref.compiled
    ta, tb = fly(sc, fast), fly(sc, ref)
    assert ta.reason == tb.reason and len(ta.t) == len(tb.t)
    for f in ("u_cmd", "x"):
        a, b = getattr(ta, f), getattr(tb, f)
        assert np.max(np.abs(a - b)) <= 1e-10 * max(1.0, float(np.max(np.abs(a)))), f
    assert ta.controller_stats["steps"] == tb.controller_stats["steps"]
    # a second run after the reset: the same again; a non-finite input raises and leaves the state as it was
    tc = fly(sc, fast)
    np.testing.assert_array_equal(tc.u_cmd, ta.u_cmd)
    y = np.zeros(16)
    y[Obs.Q] = float("nan")
    sv = fast._S[fast._cur].copy()
    with pytest.raises(ValueError):
        fast.step(0.0, y, np.zeros(4))
    np.testing.assert_array_equal(fast._S[fast._cur], sv)
