"""TECS over the LQR and the linear MPC (issue 25): their attitude-command designs, and PX4's TECS closed-loop test
ideas on the 6-DOF model as for the PID (tests/test_tecs.py).

* the attitude-command laws: the pitch tracked, the throttle passed through the same position and rate limits,
  the compiled MPC pre/post-processing equal to its numpy step, a default design refused by ``step_pitch``;
* +-50 m altitude steps end within 0.5 m (both aircraft);
* an airspeed step follows the first-order response of the speed time constant ``tau_v``;
* a descent beyond the idle sink rate holds the airspeed at idle throttle;
* underspeed recovery, and a climb command beyond the climb capability, without stall;
* Cessna gust rejection in moderate turbulence: throttle on a stop <= 10 % of the time, altitude RMS <= 2.5 m;
  the Aerosonde's within 1.5 m.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.envelope import envelope
from fwctl.design.protocol import Ref
from fwctl.design.registry import make_controller
from fwctl.design.tecs import TECSAttitudeController, energy_limits, make_tecs_controller, tecs_settings
from fwctl.model.state import Ctrl, Obs
from fwctl.model.trim import trim
from fwctl.sim.harness import model_for, run
from fwctl.sim.metrics import saturation
from fwctl.sim.scenario import Reference, Step, standard_scenario

LINEAR = ("lqr", "mpc")


@pytest.fixture(scope="module")
def cessna():
    return shipped_aircraft("cessna172")


def _fly(ac, controller, steps, duration=60.0, *, va=None, settings=None):
    sc = standard_scenario("altitude-step", ac, duration=duration, va=va)
    sc = replace(sc, reference=Reference(base=sc.reference.base, steps=tuple(steps)))
    c = make_tecs_controller(ac, sc.trim, controller=controller, model=model_for(ac))
    if settings is not None:
        c.tecs.settings = settings
    return sc, c, run(sc, c)


class _PitchStep:
    """The attitude-command design flown directly: pitch ``theta0 + dtheta`` from t = 1 s, a fixed throttle."""

    def __init__(self, inner, theta0, dtheta, throttle):
        self.inner, self.dt, self.name = inner, inner.dt, inner.name
        self.theta0, self.dtheta, self.throttle = theta0, dtheta, throttle

    def reset(self, t0=0.0):
        self.inner.reset(t0)

    def stats(self):
        return self.inner.stats()

    def step(self, t, y, ref):
        return self.inner.step_pitch(t, y, ref, self.theta0 + (self.dtheta if t >= 1.0 else 0.0), self.throttle)


@pytest.mark.parametrize("name", LINEAR)
def test_attitude_design_tracks_the_pitch_and_passes_the_throttle(cessna, name):
    """A +3 deg pitch step with the throttle held at 0.8 on the Cessna: the pitch within 0.1 deg after 5 s (the
    integrator), the throttle command exactly the one given (once its rate limit has brought it from the trim), the
    altitude and airspeed left to the physics (it climbs: no altitude or speed loop is hidden in the design)."""
    tp = trim(cessna, 55.0, altitude=1524.0)
    inner = make_controller(name, cessna, tp, model=model_for(cessna), longitudinal="attitude")
    assert (inner.gains.attitude if name == "lqr" else inner.attitude) is True
    th0 = float(tp.theta)
    sc = standard_scenario("altitude-step", cessna, duration=12.0)
    sc = replace(sc, reference=Reference(base=sc.reference.base))
    tr = run(sc, _PitchStep(inner, th0, np.radians(3.0), 0.8))
    late = tr.t > 6.0
    assert np.abs(tr.y[late, Obs.THETA] - (th0 + np.radians(3.0))).max() < np.radians(0.1)
    assert np.all(tr.u_cmd[tr.t > 2.0, Ctrl.THROTTLE] == pytest.approx(0.8, abs=1e-12))  # after the rate limit
    assert -tr.x[-1, 2] - tp.altitude > 10.0  # the pitch-up climbs: nothing holds the altitude


@pytest.mark.parametrize("name", LINEAR)
def test_attitude_throttle_within_the_limits(cessna, name):
    """A throttle beyond the stops is clipped and rate-limited by the law as every other input."""
    tp = trim(cessna, 55.0, altitude=1524.0)
    inner = make_controller(name, cessna, tp, model=model_for(cessna), longitudinal="attitude")
    y = np.concatenate([tp.x, [tp.Va, tp.alpha, tp.beta, float(tp.x[8])]])
    ref = np.array([tp.altitude, float(tp.x[8]), tp.Va, 0.0])
    rate = envelope(cessna).actuators.rate_max[Ctrl.THROTTLE]
    u = inner.step_pitch(0.0, y, ref, float(tp.theta), 5.0)
    assert u[Ctrl.THROTTLE] == pytest.approx(min(1.0, tp.u[Ctrl.THROTTLE] + rate * inner.dt))
    for k in range(1, 200):
        u = inner.step_pitch(k * inner.dt, y, ref, float(tp.theta), 5.0)
    assert u[Ctrl.THROTTLE] == pytest.approx(1.0)


def test_attitude_modes_refuse_the_default_designs(cessna):
    tp = trim(cessna, 55.0, altitude=1524.0)
    y = np.concatenate([tp.x, [tp.Va, tp.alpha, tp.beta, 0.0]])
    for name in LINEAR:
        c = make_controller(name, cessna, tp, model=model_for(cessna))
        with pytest.raises(ValueError, match="attitude-command"):
            c.step_pitch(0.0, y, np.zeros(4), 0.0, 0.5)
        with pytest.raises(ValueError, match="attitude-command design"):
            TECSAttitudeController(c, make_tecs_controller(cessna, tp).tecs)
    with pytest.raises(ValueError, match="no attitude-command design"):
        make_controller("nmpc", cessna, tp, longitudinal="attitude")
    with pytest.raises(ValueError, match="has no attitude-command mode"):
        make_tecs_controller(cessna, tp, controller="nmpc")


def test_mpc_attitude_compiled_equals_numpy(cessna):
    """The attitude MPC's compiled pre/post-processing and its numpy step agree to round-off over a TECS climb."""
    sc = standard_scenario("altitude-step", cessna, duration=8.0)
    c = make_tecs_controller(cessna, sc.trim, controller="mpc", model=model_for(cessna))
    assert c.inner.compiled
    tr = run(sc, c)
    ref = make_tecs_controller(cessna, sc.trim, controller="mpc", model=model_for(cessna))
    ref.inner.compiled = False
    ref.reset()
    for k in range(0, len(tr.t), 5):  # the controller's samples (20 Hz on the 100 Hz record)
        u = ref.step(float(tr.t[k]), tr.y[k], tr.ref[k])
        np.testing.assert_allclose(u, tr.u_cmd[k], atol=1e-9)


@pytest.mark.parametrize("aircraft", ["aerosonde", "cessna172"])
@pytest.mark.parametrize("name", LINEAR)
@pytest.mark.parametrize("dh", [50.0, -50.0])
def test_altitude_steps_end_within_half_a_metre(aircraft, name, dh):
    ac = shipped_aircraft(aircraft)
    sc, _, tr = _fly(ac, name, [Step(Ref.ALTITUDE, 1.0, dh)])
    assert not tr.diverged
    assert abs(-tr.x[-1, 2] - (sc.trim.altitude + dh)) <= 0.5


@pytest.mark.parametrize("aircraft, tol", [("cessna172", 0.12), ("aerosonde", 0.25)])
@pytest.mark.parametrize("name", LINEAR)
def test_airspeed_step_is_first_order(aircraft, tol, name):
    """Deviation from V0 + dV (1 - exp(-t / tau_v)) at most ``tol`` of the step. Measured: Cessna LQR 10.6 %, MPC
    10.3 % (the PID 4.1 %: the linear laws hold the throttle command to the envelope's 0.5 /s rate limit, as in their
    default mode, and the engine's 0.5 s lag follows; the PID's command jumps and only the engine lags), Aerosonde
    LQR 19.8 %, MPC 19.3 % (the PID 18.9 %)."""
    ac = shipped_aircraft(aircraft)
    dv = 3.0
    sc, c, tr = _fly(ac, name, [Step(Ref.AIRSPEED, 1.0, dv)], duration=40.0)
    tau = c.tecs.settings.tau_v
    model = sc.trim.Va + dv * (1.0 - np.exp(-np.clip(tr.t - 1.0, 0.0, None) / tau))
    assert np.abs(tr.y[:, 12] - model).max() <= tol * dv
    assert abs(tr.y[-1, 12] - (sc.trim.Va + dv)) <= 0.05 * dv


@pytest.mark.parametrize("name", LINEAR)
def test_idle_descent_holds_airspeed(cessna, name):
    st = replace(tecs_settings(cessna), sink_fraction=1.0)
    sc, c, tr = _fly(cessna, name, [Step(Ref.ALTITUDE, 1.0, -300.0)], duration=60.0, settings=st)
    lim = c.tecs.limits
    sel = (tr.t > 10) & (tr.t < 50)
    assert (tr.u[sel, Ctrl.THROTTLE] <= lim.throttle_min + 0.03).mean() > 0.9
    assert np.abs(tr.y[sel, 12] - sc.trim.Va).max() < 1.5
    hdot = -np.gradient(tr.x[:, 2], tr.t)[sel]
    assert np.mean(hdot) == pytest.approx(-lim.sink_rate, rel=0.1)


@pytest.mark.parametrize("name", LINEAR)
def test_underspeed_recovery(cessna, name):
    env = envelope(cessna)
    va0 = 1.02 * env.Va_min
    sc, c, tr = _fly(cessna, name, [Step(Ref.AIRSPEED, 1.0, 55.0 - va0), Step(Ref.ALTITUDE, 1.0, 50.0)],
                     duration=90.0, va=va0)  # fmt: skip
    va = tr.y[:, 12]
    assert not tr.diverged
    assert c.stats()["tecs_underspeed"] > 0.0
    assert va.min() > env.Va_min
    assert abs(va[-1] - 55.0) < 0.5
    assert abs(-tr.x[-1, 2] - (sc.trim.altitude + 50.0)) < 1.0
    early = tr.t < 3.0
    assert tr.u_cmd[early, Ctrl.THROTTLE][-1] == pytest.approx(1.0)
    assert -tr.x[early, 2].max() < sc.trim.altitude + 2.0


@pytest.mark.parametrize("name", LINEAR)
def test_climb_beyond_capability_without_stall(cessna, name):
    """An altitude reference climbing at twice the full-throttle climb rate for 40 s (all of the climb allowed)."""
    lim = energy_limits(cessna, 55.0, 1524.0)
    st = replace(tecs_settings(cessna), climb_fraction=1.0)
    sc, _, tr = _fly(cessna, name, [Step(Ref.ALTITUDE, 1.0, 2.0 * lim.climb_rate * 40.0, ramp=40.0)], duration=60.0,
                     settings=st)  # fmt: skip
    assert not tr.diverged
    assert tr.y[:, 12].min() > envelope(cessna).Va_min
    assert np.max(-tr.x[:, 2]) - sc.trim.altitude > 0.5 * lim.climb_rate * 40.0


@pytest.mark.parametrize("name", LINEAR)
def test_cessna_gust_rejection(cessna, name):
    """Measured on the applied throttle: LQR 8.0 % of the time on a stop, altitude RMS 1.52 m; MPC 8.0 %, 1.52 m (the
    PID 8.4 %, 1.61 m). The throttle is TECS's and works: its command's standard deviation 0.30 (a throttle left at
    the trim would pass the two figures: the pitch alone holds the altitude)."""
    sc = standard_scenario("gust-rejection", cessna)
    tr = run(sc, make_tecs_controller(cessna, sc.trim, controller=name, model=model_for(cessna)))
    assert not tr.diverged
    assert np.std(tr.u_cmd[:, Ctrl.THROTTLE]) > 0.2
    assert saturation(tr)["delta_t"]["position"] <= 0.10
    assert float(np.sqrt(np.mean((-tr.x[:, 2] - tr.ref[:, 0]) ** 2))) <= 2.5


@pytest.mark.slow
@pytest.mark.parametrize("name", LINEAR)
def test_mission_with_tecs(name):
    """A 1 km line in the shipped crosswind and light turbulence (the Aerosonde, NPFG) with TECS over the LQR and
    MPC: completed, on the line, and the altitude held better than 1 m RMS (measured on the whole shipped line: LQR
    0.33 m, MPC 0.35 m; their default loops 0.37 / 0.46 m)."""
    from fwctl.guidance import Waypoint
    from fwctl.sim.mission import fly_mission
    from fwctl.sim.mission_file import load_mission

    ac = shipped_aircraft("aerosonde")
    spec = load_mission("line-crosswind", ac)
    spec = replace(spec, waypoints=(spec.waypoints[0], Waypoint(1000.0, 0.0, 100.0)))
    j = fly_mission(ac, name, spec, guidance="npfg", longitudinal="tecs").to_json()
    assert j["verdict"] == "completed" and j["longitudinal"] == "tecs"
    assert j["cross_track_rms_m"] <= 1.0 and j["altitude_rms_m"] <= 1.0


@pytest.mark.parametrize("name", LINEAR)
def test_aerosonde_gust_rejection(name):
    """The Aerosonde in its moderate gust rejection: altitude RMS measured 0.69 m (LQR), 0.72 m (MPC), the PID's
    0.77 m. A design on (w, theta, q) with a pitch-error clip of 0.04 rad (ErrorLimits.pitch; its integrators stop
    outside the clip) ran away here (pitch 30 deg, airspeed down to 15 m/s, 3.6 and 5.3 m RMS): this test failed."""
    ac = shipped_aircraft("aerosonde")
    sc = standard_scenario("gust-rejection", ac)
    tr = run(sc, make_tecs_controller(ac, sc.trim, controller=name, model=model_for(ac)))
    assert not tr.diverged
    assert float(np.sqrt(np.mean((-tr.x[:, 2] - tr.ref[:, 0]) ** 2))) <= 1.5
    assert np.degrees(np.max(tr.x[:, 7])) < 20.0 and tr.y[:, 12].min() > 0.8 * sc.trim.Va
