"""Nonlinear MPC (SQP-RTI on OSQP) and its converged IPOPT reference on the nonlinear plant.

One JIT compilation per session (Aerosonde, N = 20); closed loops are short (a few seconds of flight at
20 Hz), the IPOPT reference costs ~0.1-0.4 s a sample here.
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.nmpc import NMPCController
from fwctl.design.nmpc_ipopt import IpoptNMPCController
from fwctl.design.nmpc_problem import NMPCSettings, wind_from_observation
from fwctl.design.protocol import Controller, Ref
from fwctl.design.registry import make_controller, nmpc_settings
from fwctl.model.linearize import linearize
from fwctl.model.state import NOBS, NU, Obs, X
from fwctl.sim.harness import model_for, run
from fwctl.sim.plant import observation
from fwctl.sim.scenario import standard_scenario


@pytest.fixture(scope="module")
def design(aerosonde):
    sc = standard_scenario("course-step", aerosonde)
    model = model_for(aerosonde)
    lin = linearize(model, sc.trim)
    return aerosonde, sc.trim, model, lin


@pytest.fixture(scope="module")
def rti(design):
    ac, tp, model, lin = design
    return make_controller("nmpc", ac, tp, model=model, lin=lin)


def _run(ac, scenario, duration, ctrl):
    sc = standard_scenario(scenario, ac, duration=duration)
    ctrl.reset()
    return run(sc, ctrl)


@pytest.fixture(scope="module")
def pairs(design):
    """RTI and IPOPT closed loops on two scenarios (course step 3 s, airspeed step 2.5 s), N = 10 (the
    compiled stage function is the same for every horizon; IPOPT costs ~linearly in N)."""
    ac, tp, model, lin = design
    st = nmpc_settings(ac, lin, 0.05, 10)
    rti, ipopt = NMPCController(model, lin, tp, st), IpoptNMPCController(model, lin, tp, st)
    out = {}
    for scenario, dur in (("course-step", 3.0), ("airspeed-step", 2.5)):
        out[scenario] = (_run(ac, scenario, dur, rti), _run(ac, scenario, dur, ipopt))
        out[scenario + "-stats"] = (rti.stats(), ipopt.stats())
    return out


def test_protocol_and_registry(rti, design):
    ac, tp, model, lin = design
    assert isinstance(rti, Controller) and rti.name == "nmpc" and rti.dt == 0.05
    assert rti.settings.N == 20
    st = nmpc_settings(ac, lin, 0.05, 20)
    # the envelope of the aircraft file, as the linear MPC's settings
    assert st.soft.phi_max == ac.limits.phi_max
    assert st.limits.u_max == tuple(ac.limits.u_max.tolist())
    with pytest.raises(ValueError, match="mpc_model"):
        make_controller("nmpc", ac, tp, model=model, lin=lin, mpc_model="lon")
    with pytest.raises(ValueError, match="N must be >= 2"):
        NMPCSettings(N=1, weights=st.weights, limits=st.limits, soft=st.soft)
    with pytest.raises(TypeError):
        NMPCSettings(N=20)  # no aircraft-specific default weights, limits or soft bounds
    with pytest.raises(ValueError, match="non-finite"):
        rti.step(0.0, np.full(NOBS, np.nan), np.zeros(4))


def test_rti_stays_close_to_converged_ipopt(pairs):
    """RTI (one Gauss-Newton QP a sample) vs IPOPT to tol 1e-8, same problem, same plant, N = 10.

    Measured (Aerosonde, course clip 22.5 deg, regularization 1.5, OSQP scaling 2): course step (3 s): course
    within 2.33 deg, altitude 0.076 m, airspeed 0.011 m/s, inputs 0.027; airspeed step (2.5 s): course 0.012
    deg, altitude 0.027 m, airspeed 0.016 m/s, inputs 0.008. Bounds: 1.3x (course) to 2-9x these (deterministic
    runs: no solver time limit). Without the regularization the course step stayed within 0.58 deg: it slows
    the plan after a step (see ``test_regularization_stops_the_period_two_iteration``)."""
    for scenario in ("course-step", "airspeed-step"):
        a, b = pairs[scenario]
        assert not a.diverged and not b.diverged
        n = min(len(a.t), len(b.t))
        assert n == len(a.t)
        dy = np.abs(a.y[:n] - b.y[:n])
        assert dy[:, Obs.CHI].max() < math.radians(3.0), scenario
        assert dy[:, X.PD].max() < 0.2, scenario
        assert dy[:, Obs.VA].max() < 0.1, scenario
        assert np.abs(a.u[:n] - b.u[:n]).max() < 0.05, scenario
        sa, sb = pairs[scenario + "-stats"]
        assert sa["fallbacks"] == 0 and sb["fallbacks"] == 0
    # the course step really turns (more than 10 deg in 2 s) and the airspeed step accelerates
    a, _ = pairs["course-step"]
    assert a.y[-1, Obs.CHI] > math.radians(10.0)
    a, _ = pairs["airspeed-step"]
    assert a.y[-1, Obs.VA] > a.y[0, Obs.VA] + 1.0


def test_limits_respected_in_closed_loop(pairs, design):
    ac = design[0]
    lo, hi, rate = ac.limits.u_min, ac.limits.u_max, ac.limits.rate_max
    for scenario in ("course-step", "airspeed-step"):
        tr, _ = pairs[scenario]
        u = tr.u_cmd[::5]  # one command per controller sample (plant at 100 Hz, controller at 20 Hz)
        assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)
        assert np.all(np.abs(np.diff(u, axis=0)) <= rate * 0.05 + 1e-9)
    tr, _ = pairs["course-step"]
    assert np.abs(tr.x[:, X.PHI]).max() <= ac.limits.phi_max + math.radians(1.0)


def test_failed_qp_falls_back_and_is_counted(design):
    """An OSQP that never converges (1 iteration, inaccurate results refused): no exception, LQR law, counted."""
    ac, tp, model, lin = design
    st = nmpc_settings(ac, lin, 0.05, 20)
    bad = dataclasses.replace(st, osqp=dataclasses.replace(st.osqp, max_iter=1, accept_inaccurate=False))
    ctrl = NMPCController(model, lin, tp, bad)
    y = observation(model, tp.x, np.zeros(6))
    ref = np.array([tp.altitude + 10.0, 0.2, tp.Va, 0.0])
    u_prev = tp.u
    for _ in range(5):
        u = ctrl.step(0.0, y, ref)
        assert u.shape == (NU,) and np.all(np.isfinite(u))
        assert np.all(np.abs(u - u_prev) <= ac.limits.rate_max * 0.05 + 1e-12)
        u_prev = u
    s = ctrl.stats()
    assert s["fallbacks"] == 5 and s["solves"] == 5
    assert ctrl.last_info["fallback_kind"] == "lqr"


def test_failed_preparation_is_a_fallback_not_an_exception(rti, design):
    """A non-finite linearization (a trajectory at zero airspeed) is a fallback step, not a crash."""
    _, tp, model, _ = design
    rti.reset()
    rti.solver.Zb[:] = 0.0  # airspeed 0: alpha / beta are NaN
    rti._prepare()
    y = observation(model, tp.x, np.zeros(6))
    u = rti.step(0.0, y, np.array([tp.altitude, 0.0, tp.Va, 0.0]))
    assert np.all(np.isfinite(u)) and rti.stats()["fallbacks"] == 1
    u = rti.step(0.05, y, np.array([tp.altitude, 0.0, tp.Va, 0.0]))  # re-initialized at the measurement
    assert rti.stats()["fallbacks"] == 1 and rti.last_info["fallback_kind"] == "none"
    rti.reset()


def test_pickle_round_trip_gives_the_same_steps(rti, design):
    _, tp, model, _ = design
    y = observation(model, tp.x, np.zeros(6))
    ref = np.zeros(4)
    ref[Ref.ALTITUDE], ref[Ref.COURSE], ref[Ref.AIRSPEED] = tp.altitude + 5.0, 0.3, tp.Va
    rti.reset()
    clone = pickle.loads(pickle.dumps(rti))
    assert isinstance(clone, NMPCController) and clone.name == "nmpc"
    for k in range(3):
        np.testing.assert_allclose(clone.step(0.05 * k, y, ref), rti.step(0.05 * k, y, ref), atol=1e-9)
    ip = pickle.loads(pickle.dumps(IpoptNMPCController(*rti._args)))
    assert ip.name == "nmpc-ipopt"
    rti.reset()


def test_wind_from_observation_inverts_air_data(design):
    _, tp, model, _ = design
    w = np.array([3.0, -4.0, 0.5, 0.0, 0.0, 0.0])
    x = tp.x.copy()
    x[X.PHI], x[X.PSI] = 0.2, 1.0
    y = observation(model, x, w)
    np.testing.assert_allclose(wind_from_observation(y), w[:3], atol=1e-10)


def test_offset_free_in_a_steady_crosswind(aerosonde):
    """Altitude +20 m in a 5 m/s crosswind, from the trim in that air mass: the wind estimate (prediction) and
    the integral states (offset) hold course and airspeed. Measured: altitude error after 20 s 1 mm, course
    within 0.27 deg throughout, airspeed error 0.2 mm/s."""
    from fwctl.sim.runner import fly

    tr = fly(aerosonde, "nmpc", "altitude-step", steady_wind=(0.0, 5.0, 0.0), duration=20.0).trajectory
    assert not tr.diverged and tr.controller_stats["fallbacks"] == 0
    assert abs(tr.ref[-1, Ref.ALTITUDE] + tr.y[-1, X.PD]) < 0.05
    e_chi = np.angle(np.exp(1j * (tr.y[:, Obs.CHI] - tr.ref[:, Ref.COURSE])))
    assert np.abs(e_chi).max() < math.radians(1.0)
    assert abs(tr.y[-1, Obs.VA] - tr.ref[-1, Ref.AIRSPEED]) < 0.02


def test_airspeed_is_fed_back_through_the_shared_filter(design):
    """A pitot gust (+3 m/s of airspeed for 1 s, the inertial velocity unchanged) after 2 s of trim. The NMPC
    predicts the airspeed from the inertial velocity and its estimate of the air mass, so the gust enters only
    through that estimate: with the shared complementary filter (the default, as PID, LQR and MPC) the filter's
    (crossover 0.05 rad/s), with the raw airspeed (``omega=inf``) the NMPC's own 2 s low-pass, which follows the
    gust 8x as far and cuts the throttle."""
    from fwctl.design.airspeed_filter import AirspeedFilterSettings

    ac, tp, model, lin = design
    y0 = observation(model, tp.x, np.zeros(6))
    ref = np.array([tp.altitude, tp.x[X.PSI], tp.Va, 0.0])
    y = y0.copy()
    y[Obs.VA] += 3.0
    dthr, dwind = {}, {}
    for name, asf in (("filtered", None), ("raw", AirspeedFilterSettings(omega=math.inf))):
        ctrl = make_controller("nmpc", ac, tp, model=model, lin=lin, airspeed_filter=asf)
        for k in range(40):
            u_trim = ctrl.step(0.05 * k, y0, ref)
        for k in range(20):
            u = ctrl.step(2.0 + 0.05 * k, y, ref)
        dthr[name] = u[3] - u_trim[3]
        dwind[name] = float(np.linalg.norm(ctrl._s.wind))
        if asf is None:  # one estimate of the air mass: the filter's is the prediction's
            np.testing.assert_allclose(ctrl._s.wind, ctrl.airspeed_filter.wind, atol=0.0)
    # wind estimates measured 1.18 and 0.146 m/s (3 (1 - exp(-1 / 2)) and about 3 (1 - exp(-0.05)))
    assert 1.0 < dwind["raw"] < 1.3 and dwind["filtered"] < 0.2
    assert dthr["raw"] < -0.05  # measured -0.180
    assert abs(dthr["filtered"]) < 0.2 * abs(dthr["raw"])  # measured -0.010


@pytest.mark.parametrize("name", ("nmpc", "mpc"))
def test_delay_compensation_predicts_one_sample_ahead(design, name):
    """In a loop that applies each command one sample late (the comparison's ``compute_delay``), predicting from
    the state one sample ahead under the command already issued keeps altitude and airspeed close to the
    undelayed loop's (Aerosonde course step, 5 s). Measured max differences to the undelayed loop without / with
    the compensation: NMPC altitude 0.095 / 0.016 m, airspeed 0.020 / 0.0023 m/s; MPC 0.121 / 0.028 m,
    0.029 / 0.011 m/s before the servos; with the Aerosonde's servos in the MPC's prediction and its shipped
    [design.mpc] weights 0.122 / 0.043 m, 0.031 / 0.016 m/s (the airspeed difference halved: bound 0.6 for the MPC);
    with the pitch-rate weight of its derivation (2.5 rad/s, fwctl tune --rederive) 0.119 / 0.051 m, 0.030 / 0.017 m/s
    (bound 0.5 on the altitude for the MPC). (The course lags the undelayed loop's by the delay either way: 0.4 / 2.6
    deg.)"""
    ac, tp, model, lin = design
    sc = standard_scenario("course-step", ac, duration=5.0)
    ref = run(sc, make_controller(name, ac, tp, model=model, lin=lin))
    err = {}
    for dc in (False, True):
        ctrl = make_controller(name, ac, tp, model=model, lin=lin, delay_compensation=dc)
        assert ctrl.settings.delay_compensation is dc
        tr = run(sc, ctrl, compute_delay=True)
        assert not tr.diverged and ctrl.stats()["fallbacks"] == 0
        d = np.abs(tr.y - ref.y)
        err[dc] = (d[:, X.PD].max(), d[:, Obs.VA].max())
    k_h, k_va = (0.5, 0.6) if name == "mpc" else (0.4, 0.5)
    assert err[True][0] < k_h * err[False][0] and err[True][1] < k_va * err[False][1], err


def test_the_comparison_tells_the_predictive_controllers_of_its_delay(monkeypatch):
    from fwctl.studies import compare as compare_runs

    seen = []

    def fake(sc, ctrl, est, **kw):
        seen.append(kw)
        raise RuntimeError("not flown")

    monkeypatch.setattr(compare_runs, "fly_scenario", fake)
    for delay in (True, False):
        rec, _, _ = compare_runs.fly_case(("aerosonde", "course-step", "truth", "none", "nmpc"),
                                          compare_runs.Settings(compute_delay=delay))
        assert rec["verdict"] == "error"
    assert seen == [{"compute_delay": True, "delay_compensation": True},
                    {"compute_delay": False, "delay_compensation": False}]


def test_regularization_stops_the_period_two_iteration():
    """Cessna airspeed step (+10 m/s, the throttle at its stop: a residual the inputs cannot remove), 6 s. Without
    the Levenberg-Marquardt term the one-step iteration swings between two plans from sample to sample (the
    last node's w jumped by up to 26.4 m/s between consecutive samples after 3 s); with the default (ramp to
    1.5) by at most 0.004 m/s (the Cessna's weights with w = 4.5 m/s; the swing starts below a ramp of 1.2)."""

    ac = shipped_aircraft("cessna172")
    model = model_for(ac)
    sc = standard_scenario("airspeed-step", ac, duration=6.0)
    lin = linearize(model, sc.trim)
    jumps = {}
    for reg in (0.0, None):
        st = nmpc_settings(ac, lin, 0.05, 20)
        st = st if reg is None else dataclasses.replace(st, regularization=reg)
        ctrl = NMPCController(model, lin, sc.trim, st)
        w_last = []
        prepare = ctrl.solver.prepare

        def recording(*args, prepare=prepare, ctrl=ctrl, w_last=w_last, **kw):
            ok = prepare(*args, **kw)
            w_last.append(ctrl.solver.Zb[-1, ctrl.prob.states.index(int(X.W))])
            return ok

        ctrl.solver.prepare = recording
        tr = run(sc, ctrl)
        assert not tr.diverged and ctrl.stats()["fallbacks"] == 0
        jumps[reg] = float(np.abs(np.diff(w_last[60:])).max())
    assert jumps[0.0] > 5.0 and jumps[None] < 0.5, jumps


def test_simulate_delay_compensation_flag(capsys):
    """``fwctl simulate --compute-delay --delay-compensation`` flies the compensating MPC; the flag alone is an
    error that names the missing ``--compute-delay``."""
    import json

    from fwctl.cli import main

    base = ["simulate", "--aircraft", "aerosonde", "--controller", "mpc", "--scenario", "course-step",
            "--duration", "2", "--json"]
    assert main([*base, "--delay-compensation"]) == 2
    assert "--delay-compensation needs --compute-delay" in capsys.readouterr().err
    out = {}
    for extra in ((), ("--delay-compensation",)):
        assert main([*base, "--compute-delay", *extra]) == 0
        out[extra] = json.loads(capsys.readouterr().out)
    assert out[()]["compute_delay"] and out[("--delay-compensation",)]["compute_delay"]
    assert out[()]["metrics"]["control_effort"] != out[("--delay-compensation",)]["metrics"]["control_effort"]


def test_bank_bound_starts_at_node_three(design):
    """The first nodes' bank is nearly fixed by the first node's state (relative degree two in the aileron): the
    soft bank bound starts at node 3 (the alpha bounds at node 1)."""
    ac, tp, model, lin = design
    st = nmpc_settings(ac, lin, 0.05, 10)
    assert st.bank_bound_from == 3
    ctrl = NMPCController(model, lin, tp, st)
    lo, hi = ctrl.prob.soft_bounds()
    assert lo.shape == hi.shape == (10, 2)
    assert np.all(np.isinf(hi[:2, 0])) and np.all(np.isinf(lo[:2, 0])) and np.all(np.isfinite(hi[2:, 0]))
    assert np.allclose(hi[2:, 0], ac.limits.phi_max) and np.allclose(lo[2:, 0], -ac.limits.phi_max)
    assert np.all(np.isfinite(lo[:, 1])) and np.all(np.isfinite(hi[:, 1]))  # alpha on every node
    for bad in (0, 11):
        with pytest.raises(ValueError, match="bank_bound_from"):
            dataclasses.replace(st, bank_bound_from=bad)


def test_no_roll_jitter_riding_the_bank_bound():
    """Cessna climbing turn at its 30 deg bank bound, one sample of computation delay, compensated (as the
    comparison flies it), 12 s. With the bound on node 1 as well (``bank_bound_from=1``) the exact penalty traded
    tenths of a degree of node 1's nearly input-independent bank for 5 deg aileron steps: the roll rate
    jittered by 19.3 deg/s peak to peak over 8-12 s (bank 28.6-30.5 deg); from node 3 on (default) by 0.28 deg/s
    (30.02-30.05 deg). Measured with the airframe-only prediction (``servo_model=False``, pinned here); with the servo
    model the node-1 bound no longer jitters either (0.43 / 0.42 deg/s from node 1 / 3)."""

    ac = shipped_aircraft("cessna172")
    model = model_for(ac)
    sc = standard_scenario("climbing-turn", ac, duration=12.0)
    lin = linearize(model, sc.trim)
    p2p, bank = {}, {}
    for first in (1, 3):
        st = dataclasses.replace(nmpc_settings(ac, lin, 0.05, 20), delay_compensation=True, bank_bound_from=first,
                                 servo_model=False)
        ctrl = NMPCController(model, lin, sc.trim, st)
        tr = run(sc, ctrl, compute_delay=True)
        assert not tr.diverged and (first == 1 or ctrl.stats()["fallbacks"] == 0)  # 1: one fallback
        w = tr.t >= 8.0
        p2p[first] = math.degrees(np.ptp(tr.x[w, X.P]))
        bank[first] = math.degrees(np.abs(tr.x[w, X.PHI]).max())
    assert p2p[1] > 8.0 and p2p[3] < 1.0, p2p
    assert bank[3] <= math.degrees(ac.limits.phi_max) + 1.0, bank


def test_servo_model_predicts_the_plant_with_servos(cessna):
    """With ``servo_model`` the shooting interval predicts the plant that flies the Cessna's servos (second-order
    surfaces, omega0 25 rad/s, throttle lag 0.5 s): eight shooting intervals (0.4 s) of an elevator step, an aileron
    doublet and a throttle step from the trim, small enough to stay off the surface rate limit (linear servos), against
    the harness's actuated plant (10 ms steps, 10 RK4 sub-steps each). Measured largest error over the nodes relative to
    the largest response: bank 0.04 %, roll rate 0.07 %, pitch rate 0.08 %, w 0.16 %; the airframe alone (the inputs
    acting at once) 38 %, 62 %, 37 %, 28 %."""
    from fwctl.design.nmpc_problem import NMPCProblem, stage_param
    from fwctl.model.actuators import ActuatedModel

    sc = standard_scenario("climbing-turn", cessna)
    tp, model = sc.trim, model_for(cessna)
    lin = linearize(model, tp)
    plant = ActuatedModel(cessna)
    dt, n = 0.05, 8
    cmds = [tp.u + np.array([-0.03 if k < 4 else 0.0, 0.02 if k < 3 else -0.01, 0.0, 0.2]) for k in range(n)]
    x, xa = tp.x.copy(), plant.initial_state(tp.u)
    xs = [x]
    for c in cmds:
        for _ in range(5):
            x, xa, _ = plant.step(x, xa, c, dt / 5)
        xs.append(x)
    truth = np.array(xs)
    chans = (X.PHI, X.P, X.Q, X.W)
    rel = {}
    for servo in (False, True):
        st = dataclasses.replace(nmpc_settings(cessna, lin, dt, 20), servo_model=servo)
        prob = NMPCProblem(model, lin, tp, st)
        assert prob.ni == (7 if servo else 0)  # three surfaces (position, rate) and the throttle
        p = stage_param(np.zeros(3), np.array([tp.altitude, 0.0, tp.Va, 0.0]), prob.target(tp.Va)[0])
        z = prob.shooting_state(tp.x[list(prob.states)], prob.servo_rest @ tp.u, np.zeros(len(prob.tracked)))
        zs = [z]
        for c in cmds:
            z = np.asarray(prob.f_dyn(z, c, p)).ravel()
            zs.append(z)
        zs = np.array(zs)
        rel[servo] = {int(i): float(np.abs(zs[:, prob.states.index(int(i))] - truth[:, i]).max()
                                    / np.abs(truth[:, i] - tp.x[i]).max()) for i in chans}  # fmt: skip
    assert all(v < 0.01 for v in rel[True].values()), rel
    assert all(v > 0.2 for v in rel[False].values()), rel


def test_servo_model_predicts_the_servo_states_from_the_commands(cessna):
    """The controller's servo states (not observed) follow the plant's actuator states: Cessna climbing turn, 4 s,
    one sample of computation delay compensated, servo model on; the predicted surface positions against the
    plant's (the applied inputs of the recorded run): median error 0.001-0.003 deg; largest 0.57 deg at the roll-in
    (1.1-1.6 s), where the plant's servos run into their 60 deg/s rate limit, which the linear predictor leaves out (as
    the LQR's and the linear MPC's do). Predicted from the command just issued instead of the one acting (wrong under
    the delay): median 0.008-0.23 deg."""
    sc = standard_scenario("climbing-turn", cessna, duration=4.0)
    model = model_for(cessna)
    lin = linearize(model, sc.trim)
    st = dataclasses.replace(nmpc_settings(cessna, lin, 0.05, 20), servo_model=True, delay_compensation=True)
    ctrl = NMPCController(model, lin, sc.trim, st)
    seen = []
    step = ctrl.step

    def spy(t, y, ref):
        seen.append((t, ctrl._s.w.copy()))
        return step(t, y, ref)

    ctrl.step = spy
    tr = run(sc, ctrl, compute_delay=True)
    assert not tr.diverged and ctrl.stats()["fallbacks"] == 0
    t_pred = np.array([s[0] for s in seen])
    w = np.array([s[1] for s in seen])
    pos = [0, 2, 4]  # servo_delta_e, servo_delta_a, servo_delta_r (position, rate / omega0 each), then the throttle
    i = np.searchsorted(tr.t, t_pred - 1e-9)
    assert np.allclose(tr.t[i], t_pred, atol=1e-9)
    err = np.abs(w[:, pos] - tr.u[i, :3])
    assert np.degrees(np.median(err, axis=0)).max() < 0.01, np.degrees(np.median(err, axis=0))
    assert np.degrees(err.max()) < 1.0, np.degrees(err.max(axis=0))
    assert np.median(np.abs(w[:, 6] - tr.u[i, 3])) < 2e-3  # 5.9e-4 measured (the throttle's 0.5 /s rate limit)
