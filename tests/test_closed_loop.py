"""Closed-loop acceptance on the nonlinear plant: every controller through every standard scenario, on true
state and on EKF estimates, calm and turbulent, with the figures reached recorded in the assertions.

Tolerances are loose where the physics sets them (turbulence) and tight where the design must deliver
(steady-state errors with integral action, actuator limits).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.protocol import Ref
from fwctl.model.frames import wrap_pi
from fwctl.model.state import Obs, X
from fwctl.sim.runner import fly_scenario
from fwctl.sim.scenario import SCENARIOS, standard_scenario

AIRCRAFT = ("aerosonde", "cessna172")
CONTROLLERS = ("pid", "lqr", "mpc")


@functools.cache
def _ac(name):
    return shipped_aircraft(name)


@functools.cache
def flight(ac, scenario, controller, estimator="truth", wind=None, steady=(0.0, 0.0, 0.0)):
    sc = standard_scenario(scenario, _ac(ac), wind=wind, seed=3, steady_wind=steady)
    return fly_scenario(sc, controller, estimator)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_step_scenarios_meet_the_specification(ac, controller):
    """Altitude +20 m: 2 % band, overshoot < 10 %; course +90 deg settles with the bank within its limit (+1 deg
    for the roll transient); airspeed step settles; climbing turn settles in both channels.
    Reached (calm air): altitude overshoot 0-8.6 %, course settles in 5.8-23 s, max bank <= limit + 0.4 deg."""
    lim = _ac(ac).limits
    alt = flight(ac, "altitude-step", controller)
    assert not alt.trajectory.diverged
    a = alt.metrics["altitude"]
    assert a["settling_time"] is not None and a["overshoot"] < 0.10
    crs = flight(ac, "course-step", controller)
    assert not crs.trajectory.diverged
    assert crs.metrics["course"]["settling_time"] is not None
    assert crs.metrics["max_bank"] <= lim.phi_max + math.radians(1.0)
    spd = flight(ac, "airspeed-step", controller)
    assert not spd.trajectory.diverged and spd.metrics["airspeed"]["settling_time"] is not None
    ct = flight(ac, "climbing-turn", controller)
    assert not ct.trajectory.diverged
    assert ct.metrics["altitude"]["settling_time"] is not None and ct.metrics["course"]["settling_time"] is not None
    if controller == "mpc":  # no QP fallback on the standard set (the gust rejection's in the test below)
        for r in (alt, crs, spd, ct):
            assert r.metrics["controller_fallbacks"] == 0, (ac, r.scenario.name)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_gust_rejection_under_moderate_turbulence(ac, controller):
    """Hold the trim through moderate Dryden turbulence: altitude RMS within 3 m and course RMS within 5 deg.
    Reached: altitude 0.6-2.2 m, course 0.1-3.9 deg RMS."""
    r = flight(ac, "gust-rejection", controller)
    assert not r.trajectory.diverged
    assert r.metrics["altitude"]["rms_error"] < 3.0
    assert r.metrics["course"]["rms_error"] < math.radians(5.0)
    if controller == "mpc":
        assert r.metrics["controller_fallbacks"] == 0, ac


@pytest.mark.parametrize("controller", ("lqr", "mpc"))
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_linear_controllers_respect_actuator_and_rate_limits(ac, controller):
    """Zero actuator-limit and rate-limit violations in the commands themselves (the plant would clip them
    anyway, so we check what the controller asks for), on the most demanding scenario."""
    tr = flight(ac, "climbing-turn", controller).trajectory
    lim = _ac(ac).limits
    cmd = tr.u_cmd
    assert np.all(cmd >= lim.u_min - 1e-9) and np.all(cmd <= lim.u_max + 1e-9)
    dt_c = {"lqr": 0.02, "mpc": 0.05}[controller]
    step = int(round(dt_c / 0.01))
    du = np.abs(np.diff(cmd[::step], axis=0))
    assert np.all(du <= lim.rate_max * dt_c + 1e-6)


@pytest.mark.parametrize("controller", ("lqr", "mpc", "pid"))
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_steady_state_error_vanishes_in_a_constant_crosswind(ac, controller):
    """A constant 5 m/s wind from the west (a crosswind on the initial northbound course, a headwind after the
    90 deg turn): altitude, course and airspeed errors at the end of the climbing turn within 0.1 m, 0.2 deg and
    0.05 m/s. Integral action / offset-free tracking, on the nonlinear plant."""
    r = flight(ac, "climbing-turn", controller, steady=(0.0, 5.0, 0.0))
    assert not r.trajectory.diverged
    m = r.metrics
    assert abs(m["altitude"]["steady_state_error"]) < 0.1
    assert abs(m["course"]["steady_state_error"]) < math.radians(0.2)
    assert abs(m["airspeed"]["steady_state_error"]) < 0.05
    # the wind really is there: ground speed (|u, v, w|, ground-relative) differs from airspeed by ~5 m/s
    y = r.trajectory.y
    vg = float(np.linalg.norm(y[-1, Obs.U : Obs.W + 1]))
    assert abs(vg - y[-1, Obs.VA]) > 3.0


@pytest.mark.parametrize("controller", (*CONTROLLERS, "nmpc"))
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_a_steady_crosswind_run_starts_in_equilibrium(ac, controller):
    """5 m/s crosswind, constant references, 30 s: altitude within 0.1 m and course within 0.2 deg all the
    time (the run starts from the trim in that air mass, crabbed 11.5 / 5.2 deg). Reached: at most 3e-5 m
    and 5e-5 deg (MPC; PID and LQR ~1e-7), NMPC 0.015 m and 0.03 deg. From the still-air trim (beta =
    -11.3 / -5.2 deg at t = 0) the PID, LQR and MPC runs strayed by 0.03-2.4 m and 0.2-10 deg."""
    sc = standard_scenario("gust-rejection", _ac(ac), wind="none", duration=30.0, steady_wind=(0.0, 5.0, 0.0))
    tr = fly_scenario(sc, controller).trajectory
    assert not tr.diverged and tr.t[-1] == pytest.approx(30.0)
    assert abs(tr.y[0, Obs.BETA]) < 1e-9 and abs(sc.trim.crab) > math.radians(5.0)
    assert np.max(np.abs(-tr.x[:, X.PD] - tr.ref[:, Ref.ALTITUDE])) < 0.1
    assert np.max(np.abs(wrap_pi(tr.y[:, Obs.CHI] - tr.ref[:, Ref.COURSE]))) < math.radians(0.2)


@pytest.mark.parametrize("scenario", ("course-step", "climbing-turn"))
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_ekf_accuracy_on_a_seeded_pid_flight(ac, scenario):
    """Issue figures: roll and pitch RMS < 1 deg, heading and course < 3 deg, horizontal position < 3 m.
    Reached (seed 3, calm air): roll/pitch 0.15-0.26 deg, heading/course 0.04-0.12 deg, position 0.1-0.2 m."""
    r = flight(ac, scenario, "pid", "ekf")
    assert not r.trajectory.diverged
    e = r.metrics["estimation"]
    assert e["phi"] < math.radians(1.0) and e["theta"] < math.radians(1.0)
    assert e["psi"] < math.radians(3.0) and e["chi"] < math.radians(3.0)
    assert math.hypot(e["pn"], e["pe"]) < 3.0


#: Measured conservatism of the EKF in the harness's calm-air runs: the seed-averaged time-mean NEES is
#: 7.5 for 17 dof (0.44 x dof; PID course-step, 20 s, seeds 0-5, both aircraft, EKF fed the commanded
#: inputs; 7.3-7.5 when it was fed the true actuator positions), because the
#: true plant has none of the process noise the filter assumes (0.5 m/s/sqrt(s) on the velocities, 0.1
#: rad/s/sqrt(s) on the rates) and no gusts while the filter's gust states keep their 1 m/s prior. In
#: moderate turbulence the same average is 11.1-12.9 (seeds 0-3). The lower end of the band is widened
#: by this factor; the upper end (overconfidence, the failure that hides wrong estimates) is not.
NEES_CONSERVATISM = 0.5
NEES_SEEDS = (0, 1, 2, 3)


@pytest.mark.parametrize("ac", AIRCRAFT)
def test_ekf_nees_is_consistent_in_the_harness(ac):
    """The filter's time-averaged NEES in the harness's own runs, averaged over seeds, lies within the
    95 % chi-square band of an M-run average of a 17-dof NEES (the time average of correlated samples
    varies less than one sample, so the band is conservative), its lower end times the documented
    conservatism factor (measured: 7.5 against a band of [5.9, 23.2] for M = 4; in these runs the
    filter starts at the true trim and zero wind, so the first-order update scores about the same, 8.2)."""
    from scipy.stats import chi2

    from fwctl.estimation.ekf import NEES_DOF

    means = []
    for seed in NEES_SEEDS:
        sc = standard_scenario("course-step", _ac(ac), seed=seed, duration=15.0)
        tr = fly_scenario(sc, "pid", "ekf").trajectory
        assert not tr.diverged and tr.nees is not None
        means.append(float(np.mean(tr.nees)))
    M = len(means)
    lo = NEES_CONSERVATISM * chi2.ppf(0.025, NEES_DOF * M) / M
    hi = chi2.ppf(0.975, NEES_DOF * M) / M
    assert lo <= float(np.mean(means)) <= hi, (means, lo, hi)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("ac", AIRCRAFT)
def test_every_controller_flies_every_scenario_on_ekf_estimates(ac, controller):
    """On EKF estimates in turbulence (light; the gust rejection's moderate), the harder half of the comparison's EKF
    runs: calm-air EKF flights are in the comparison itself and in ``test_ekf_accuracy_on_a_seeded_pid_flight``."""
    for sc in SCENARIOS:
        w = "moderate" if sc == "gust-rejection" else "light"
        r = flight(ac, sc, controller, "ekf", w)
        assert not r.trajectory.diverged, (sc, r.trajectory.reason)
