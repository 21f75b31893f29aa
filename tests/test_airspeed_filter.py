"""The complementary airspeed filter shared by PID, LQR and MPC (fwctl/design/airspeed_filter.py)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.model.frames import rotation_body_to_ned
from fwctl.model.state import NOBS, Ctrl, Obs
from fwctl.sim.runner import fly_scenario
from fwctl.sim.scenario import standard_scenario

RAW = AirspeedFilterSettings(omega=math.inf)


def _obs(psi: float, v_air_body: np.ndarray, wind_ned: np.ndarray, theta: float = 0.03) -> list[float]:
    """Observation of an aircraft with attitude (0, theta, psi), air-relative body velocity and NED wind."""
    R = np.array(rotation_body_to_ned(0.0, theta, psi))
    vb = v_air_body + R.T @ wind_ned
    y = np.zeros(NOBS)
    y[Obs.THETA], y[Obs.PSI] = theta, psi
    y[Obs.U : Obs.W + 1] = vb
    va = float(np.linalg.norm(v_air_body))
    y[Obs.VA], y[Obs.ALPHA], y[Obs.BETA] = va, math.atan2(v_air_body[2], v_air_body[0]), math.asin(v_air_body[1] / va)
    return y.tolist()


def test_steady_wind_and_turns_pass_exactly():
    # a full turn in a 6 m/s wind: the body-axis wind rotates, the NED wind does not: no error (1e-9)
    f = AirspeedFilter(0.01)
    v_air = np.array([24.9, 0.3, 1.5])
    for k in range(3000):
        va = f.update(_obs(2 * math.pi * k / 3000, v_air, np.array([3.0, -5.0, 0.4])))
        assert abs(va - np.linalg.norm(v_air)) < 1e-9


def test_own_acceleration_passes_without_lag_and_gusts_are_removed():
    dt, om = 0.01, 0.05
    f = AirspeedFilter(dt, AirspeedFilterSettings(omega=om))
    w0 = np.array([2.0, 1.0, 0.0])
    err_acc, gust_out = 0.0, []
    for k in range(16000):
        t = k * dt
        speed = 25.0 + min(t, 5.0)  # the aircraft accelerates at 1 m/s^2 for 5 s (pitot and inertial agree)
        gust = np.array([1.0, 0.0, 0.0]) * math.sin(1.0 * t) if t > 20.0 else np.zeros(3)  # 1 m/s at 1 rad/s
        # a gust along the body x axis (attitude 0): the air-relative speed changes, the inertial one does not
        va = f.update(_obs(0.0, np.array([speed, 0.0, 1.0]) - gust, w0 + gust, theta=0.0))
        if t <= 20.0:
            err_acc = max(err_acc, abs(va - math.hypot(speed, 1.0)))
        elif t > 100.0:  # after the filter's own transient (time constant 1 / om = 20 s)
            gust_out.append(va - math.hypot(30.0, 1.0))
    assert err_acc < 1e-9  # the aircraft's own speed change: exact at every sample
    # first-order complementary split: a gust at w passes with |H| = om / sqrt(om^2 + w^2) = 0.05 (5 %: the
    # transient's remainder)
    amp = (max(gust_out) - min(gust_out)) / 2
    assert abs(amp - om / math.hypot(om, 1.0)) < 0.05 * 0.05
    assert f.settings.enabled and not RAW.enabled


def test_start_up_average_and_bad_settings():
    # a wrong first sample (an estimator still converging) is averaged out over init_time, not 1 / omega
    dt = 0.01
    f = AirspeedFilter(dt)
    v_air, wind = np.array([25.0, 0.0, 1.0]), np.zeros(3)
    f.update(_obs(0.0, v_air, np.array([0.3, 0.0, 0.0])))  # first sample: a 0.3 m/s wind error
    for _ in range(int(2.0 / dt)):
        va = f.update(_obs(0.0, v_air, wind))
    assert abs(va - np.linalg.norm(v_air)) < 0.3 / 150  # ~1/200 of the error left after 2 s
    with pytest.raises(ValueError):
        AirspeedFilterSettings(omega=0.0)
    with pytest.raises(ValueError):
        AirspeedFilterSettings(init_time=-1.0)
    with pytest.raises(ValueError):
        AirspeedFilter(0.0)
    y = np.array(_obs(0.0, v_air, wind))
    np.testing.assert_array_equal(AirspeedFilter(dt, RAW).apply(y), y)  # disabled: the raw observation


@functools.cache
def _run(ac: str, scenario: str, controller: str, omega: float, vertical: bool = True):
    sc = standard_scenario(scenario, shipped_aircraft(ac), seed=0)
    if not vertical:
        sc = dataclasses.replace(
            sc, wind=dataclasses.replace(sc.wind, turbulence=dataclasses.replace(sc.wind.turbulence, sigma_w=0.0))
        )
    return fly_scenario(sc, controller, airspeed_filter=AirspeedFilterSettings(omega=omega))


def _on_stop(r, field: str = "u") -> float:
    th = getattr(r.trajectory, field)[:, Ctrl.THROTTLE]
    return float(np.mean((th <= 1e-3) | (th >= 1.0 - 1e-3)))  # 1e-3: the MPC's QP bounds are tightened


@pytest.mark.parametrize("controller", ("pid", "lqr", "mpc"))
def test_filter_takes_the_throttle_off_its_stops_in_horizontal_gusts(controller):
    """Cessna, moderate turbulence without its vertical gusts, 90 s: the throttle command within 1e-3 of a stop
    50 / 15 / 23 % of the time with the raw airspeed (PID / LQR / MPC), 0 % filtered (the throttle itself, behind
    the engine's 0.5 s lag of [actuators], touches a stop 3 / 0 / 3 % of the time raw, never filtered; before the
    servos were flown it was 26 / 12 / 10 % raw). With the vertical gusts (throttle, before the servos) 49 / 39 /
    33 % raw and 31 / 19 / 19 % filtered: the rest is the throttle the altitude hold needs (see the next test),
    which no airspeed filter removes."""
    raw = _on_stop(_run("cessna172", "gust-rejection", controller, math.inf, vertical=False), "u_cmd")
    filt = _on_stop(_run("cessna172", "gust-rejection", controller, 0.05, vertical=False), "u_cmd")
    if controller == "pid":  # the closed-loop PID's own throttle low-pass and its 0.2 rad/s airspeed loop (the
        assert raw <= 0.01 and filt <= 0.01  # Cessna's [design.pid]) keep even the raw command off the stops: 0 %
    else:
        assert raw > 0.05 and filt <= 0.01


@pytest.mark.parametrize("controller", ("pid", "lqr", "mpc"))
def test_airspeed_step_metrics_are_kept(controller):
    """The aircraft's own speed change passes the filter without lag: the airspeed-step metrics on the true
    state are within 20 % of the raw-airspeed ones (measured: equal to 3 digits), on both aircraft; the
    Aerosonde's moderate-turbulence run keeps the throttle off its stops (raw: LQR 3.7 %)."""
    for ac in ("aerosonde", "cessna172"):
        raw = _run(ac, "airspeed-step", controller, math.inf).metrics["airspeed"]
        filt = _run(ac, "airspeed-step", controller, 0.05).metrics["airspeed"]
        for k in ("rise_time", "settling_time", "rms_error"):
            assert filt[k] <= 1.2 * raw[k] + 1e-9, (ac, k, raw[k], filt[k])
    assert _on_stop(_run("aerosonde", "gust-rejection", controller, 0.05)) <= 0.01


def test_holding_the_cessna_in_its_moderate_vertical_gusts_needs_the_throttle_stops():
    """Why the Cessna's gust-rejection throttle stays on a stop 16-31 % of the time even filtered: holding
    altitude and airspeed in a steady draft takes full throttle above a 4.8 m/s downdraft and idle beyond a
    4.6 m/s updraft (trims at the air-relative climb that cancels it), and in this run (seed 0, sigma_w = 3
    m/s, L_w = 533 m) the vertical gust is beyond those 17.8 % of the time (Gaussian: 11.7 %). Any controller
    that holds the references spends at least about that long on a stop; no airspeed filter changes it."""
    from fwctl.model.trim import trim
    from fwctl.model.wind import wind_series

    ac = shipped_aircraft("cessna172")
    sc = standard_scenario("gust-rejection", ac, seed=0)

    def throttle(w):
        return trim(ac, sc.trim.Va, gamma=math.asin(w / sc.trim.Va), altitude=sc.trim.altitude, enforce_limits=False).u[
            Ctrl.THROTTLE
        ]

    assert throttle(4.8) >= 1.0 > throttle(4.7) and throttle(-4.6) <= 0.0 < throttle(-4.5)
    t = np.arange(sc.n_steps + 1) * sc.dt
    wg = wind_series(sc.wind, t, sc.trim.Va)[:, 5]  # body-z gust, positive down
    beyond = float(np.mean((wg > 4.8) | (wg < -4.6)))
    assert 0.15 < beyond < 0.20


@pytest.mark.parametrize(("omega", "init_time"), [(0.05, 2.0), (0.3, 0.0), (0.05, 0.5)])
def test_the_one_expression_equals_the_written_out_filter(omega, init_time):
    # AirspeedFilter runs filter_step (over the frames' rotation, on floats); tests/pid_reference.py keeps the
    # filter written out element by element with its own rotation matrix. Random attitudes, air data and winds,
    # a reset half-way (the start-up average again): the same airspeed, wind and relative velocity to 1e-12
    # (relative; measured: identical bits).
    from pid_reference import ReferenceAirspeedFilter

    settings = AirspeedFilterSettings(omega=omega, init_time=init_time)
    f, ref = AirspeedFilter(0.01, settings), ReferenceAirspeedFilter(0.01, settings)
    rng = np.random.default_rng(11)
    scale = np.r_[np.ones(3), 25.0, 2.0, 2.0, 0.6, 0.3, 3.0, 0.2 * np.ones(3), 25.0, 0.1, 0.05, 3.0]
    for k in range(400):
        y = (rng.normal(size=NOBS) * scale).tolist()
        if k == 200:
            f.reset()
            ref.reset()
        a, b = f.update(y), ref.update(y)
        assert abs(a - b) <= 1e-12 * abs(b)
        np.testing.assert_allclose(f.wind, ref.wind, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.relative_velocity, ref.relative_velocity, rtol=1e-12, atol=1e-12)
    assert f.startup_samples == ref.startup_samples and f.blend == ref.blend
