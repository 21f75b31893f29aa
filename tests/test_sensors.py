"""Sensor models (Beard & McLain ch. 7): signs, noise statistics, GPS schedule and Gauss-Markov errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.estimation.sensors import SensorParams, SensorSuite, gps_gm_stationary_std, specific_force
from fwctl.model import aero
from fwctl.model.dynamics import Model, air_data
from fwctl.model.frames import NUMPY
from fwctl.model.params import AircraftFileError
from fwctl.model.state import NW, X
from fwctl.model.trim import trim

ZERO_NOISE = SensorParams(
    gyro_std=0.0, accel_std=0.0, static_pressure_std=0.0, diff_pressure_std=0.0, heading_std=0.0,
    gps_n_std=0.0, gps_e_std=0.0, gps_h_std=0.0, gps_vg_std=0.0,
)  # fmt: skip


@pytest.fixture(scope="module")
def aerosonde():
    return shipped_aircraft("aerosonde")


@pytest.fixture(scope="module")
def cessna():
    return shipped_aircraft("cessna172")


@pytest.fixture(scope="module")
def level(aerosonde):
    return trim(Model(aerosonde), 25.0)


@pytest.fixture(scope="module")
def turn(aerosonde):
    return trim(Model(aerosonde), 25.0, R=300.0)


def test_accelerometer_reads_minus_g_in_level_flight(aerosonde, level):
    # Sign check: lift pushes up (-z in FRD), so an unaccelerated accelerometer at zero pitch and roll
    # reads (0, 0, -g) (1e-12: algebra). At the trim (pitch = alpha = 2.8 deg, a small roll trim from the
    # propeller torque) it reads -g_body = g (sin th, -cos th sin ph, -cos th cos ph); tolerance 1e-6 m/s^2
    # because the trim residual (xdot) enters the reading directly.
    g = aerosonde.mass.g
    suite = SensorSuite(aerosonde, ZERO_NOISE, np.random.default_rng(0))
    x = level.x.copy()
    x[X.PHI] = x[X.THETA] = 0.0
    m = suite.measure(0.0, x, np.zeros(12), np.zeros(NW))
    np.testing.assert_allclose(m.accel, [0.0, 0.0, -g], atol=1e-12)
    m = suite.measure(0.01, level.x, level.xdot, np.zeros(NW))
    th, ph = level.x[X.THETA], level.x[X.PHI]
    expected = g * np.array([math.sin(th), -math.cos(th) * math.sin(ph), -math.cos(th) * math.cos(ph)])
    np.testing.assert_allclose(m.accel, expected, atol=1e-6)
    assert m.accel[0] > 0.4  # nose-up pitch: gravity's reaction has a forward component


def test_accelerometer_in_turn_has_centripetal_magnitude(aerosonde, turn):
    # Independent physics: in a steady level turn the specific force is centripetal minus gravity,
    # |f| = sqrt((V psi_dot)^2 + g^2), and lies in the body x-z plane for a coordinated turn (beta = 0,
    # CY_p = CY_r = 0 for the Aerosonde; the trim aileron/rudder side force leaves 0.027 m/s^2, bound 0.05).
    suite = SensorSuite(aerosonde, ZERO_NOISE, np.random.default_rng(0))
    m = suite.measure(0.0, turn.x, turn.xdot, np.zeros(NW))
    g = aerosonde.mass.g
    expected = math.hypot(turn.Va * turn.psi_dot, g)
    assert np.linalg.norm(m.accel) == pytest.approx(expected, rel=1e-6)
    assert abs(m.accel[1]) < 0.05
    assert m.accel[2] < -g  # load factor > 1 in a turn


def test_gyro_reads_body_rates(aerosonde, turn):
    # Gyros measure (p, q, r) exactly without noise (1e-15: a copy).
    suite = SensorSuite(aerosonde, ZERO_NOISE, np.random.default_rng(0))
    m = suite.measure(0.0, turn.x, turn.xdot, np.zeros(NW))
    np.testing.assert_allclose(m.gyro, turn.x[X.P : X.R + 1], rtol=0, atol=1e-15)
    assert abs(turn.x[X.R]) > 0.05  # the turn has a real yaw rate to read


def test_specific_force_formula_matches_rigid_body_forces(aerosonde, level):
    # specific_force = (F_aero + F_thrust) / m: removing gravity from the model's xdot. With a pitch-up
    # perturbation the state is not trimmed, so every term of the formula is exercised (1e-9: algebra).
    model = Model(aerosonde)
    x = level.x.copy()
    x[X.THETA] += 0.1
    x[X.PHI] += 0.2
    x[X.Q] += 0.05
    xdot = model.xdot(x, level.u)
    f0 = specific_force(x, xdot, aerosonde.mass.g)
    no_grav = dataclasses.replace(aerosonde, mass=dataclasses.replace(aerosonde.mass, g=0.0))
    xd0 = Model(no_grav).xdot(x, level.u)  # xdot without gravity: kinematic terms + aero/thrust
    f1 = specific_force(x, xd0, 0.0)
    np.testing.assert_allclose(f0, f1, atol=1e-9)


def test_air_data_and_baro_without_noise(cessna):
    # Pitot dp = rho Va^2 / 2 with Va relative to the air (steady wind and gusts); baro altitude = h.
    # ISA at 1524 m: rho = 1.0557 kg/m^3 (seed eq 128). Tolerances 1e-9: algebra.
    tp = trim(Model(cessna), 62.3866, altitude=1524.0)
    wind = np.array([3.0, -2.0, 0.0, 1.0, 0.5, -0.3])
    suite = SensorSuite(cessna, ZERO_NOISE, np.random.default_rng(0))
    m = suite.measure(0.0, tp.x, tp.xdot, wind)
    Va = float(air_data(tp.x, wind, NUMPY)[0])
    rho = float(aero.density(cessna, 1524.0))
    assert rho == pytest.approx(1.0557, abs=2e-4)
    assert m.diff_pressure == pytest.approx(0.5 * rho * Va * Va, rel=1e-12)
    assert m.airspeed == pytest.approx(Va, rel=1e-9)
    assert m.altitude == pytest.approx(1524.0, abs=1e-9)
    assert Va != pytest.approx(62.3866, abs=0.1)  # the gusts really change the airspeed


def test_gps_course_and_speed_without_noise(aerosonde, level):
    # Rotated level trim in a crosswind: course = atan2(ve, vn) of the ground velocity, not psi.
    x = level.x.copy()
    x[X.PSI] = 1.0
    x[X.PHI] = 0.0  # wings level: the body velocity (u, 0, w) then points along psi horizontally
    suite = SensorSuite(aerosonde, ZERO_NOISE, np.random.default_rng(0))
    g = suite.measure(0.0, x, level.xdot, np.zeros(NW)).gps
    assert g is not None
    u, w, th = x[X.U], x[X.W], x[X.THETA]
    v_h = u * math.cos(th) + w * math.sin(th)  # horizontal speed of the wings-level body velocity
    assert g.ground_speed == pytest.approx(v_h, rel=1e-12)
    assert g.course == pytest.approx(1.0, abs=1e-12)
    assert (g.north, g.east, g.altitude) == (x[X.PN], x[X.PE], -x[X.PD])


def test_gps_course_is_the_ground_track_not_the_heading(aerosonde):
    """Crabbed into a 6 m/s crosswind on course 0.3 rad, with the body velocity carrying a sideslip: the GPS course
    is the ground track, 0.3 rad, while the heading differs from it by the crab angle; the ground speed is the
    horizontal speed of the kinematic equations (pn_dot, pe_dot of the model, an independent path)."""
    tp = trim(aerosonde, 25.0, wind=(0.0, 6.0, 0.0), course=0.3, beta=0.05)
    assert abs(tp.x[X.PSI] - 0.3) > 0.1 and abs(tp.x[X.V]) > 0.5  # heading is not the course; sideslip
    w = np.concatenate([tp.wind, np.zeros(3)])
    xdot = Model(aerosonde).xdot(tp.x, tp.u, w)
    g = SensorSuite(aerosonde, ZERO_NOISE, np.random.default_rng(0)).measure(0.0, tp.x, xdot, w).gps
    assert g.course == pytest.approx(0.3, abs=1e-9)
    assert g.course == pytest.approx(math.atan2(xdot[X.PE], xdot[X.PN]), abs=1e-12)
    assert g.ground_speed == pytest.approx(math.hypot(xdot[X.PN], xdot[X.PE]), rel=1e-12)


def test_noise_std_matches_parameters(cessna):
    # 4000 samples: the sample std has a relative standard error 1/sqrt(2N) = 1.1 %; tolerance 5 % (4.5 sigma).
    p = SensorParams()
    tp = trim(Model(cessna), 62.3866, altitude=1524.0)
    suite = SensorSuite(cessna, p, np.random.default_rng(1))
    n = 4000
    ms = [suite.measure(k * 0.01, tp.x, tp.xdot, np.zeros(NW)) for k in range(n)]
    gyro = np.array([m.gyro for m in ms])
    acc = np.array([m.accel for m in ms])
    rho = float(aero.density(cessna, 1524.0))
    g = cessna.mass.g
    checks = {
        "gyro": (gyro.std(axis=0), p.gyro_std),
        "accel": (acc.std(axis=0), p.accel_std),
        "baro": (np.std([m.altitude for m in ms]), p.static_pressure_std / (rho * g)),
        "dp": (np.std([m.diff_pressure for m in ms]), p.diff_pressure_std),
        "heading": (np.std([m.heading for m in ms]), p.heading_std),
    }
    for name, (got, want) in checks.items():
        np.testing.assert_allclose(got, want, rtol=0.05, err_msg=name)
    # B&M values: 0.13 deg/s, 0.0025 g, 0.3 deg; baro std about 1 m at 1524 m.
    assert p.gyro_std == pytest.approx(math.radians(0.13))
    assert p.static_pressure_std / (rho * g) == pytest.approx(0.97, abs=0.01)
    # means: white noise around the truth (no bias by default): |mean| < 5 std / sqrt(n)
    assert np.all(np.abs(gyro.mean(axis=0) - tp.x[X.P : X.R + 1]) < 5 * p.gyro_std / math.sqrt(n))


def test_gps_rate_and_schedule(aerosonde, level):
    # 10 s at 100 Hz: fixes at t = 0, 0.2, ..., 10.0 (51 fixes); at 1 Hz GPS, 11 fixes; irregular IMU
    # rates (here 30 Hz) still give one fix per GPS period, at the first IMU sample at or after it.
    for gps_rate, imu_dt, n_fix in ((5.0, 0.01, 51), (1.0, 0.01, 11), (5.0, 1 / 30, 51)):
        suite = SensorSuite(aerosonde, SensorParams(gps_rate=gps_rate), np.random.default_rng(0))
        ts = [k * imu_dt for k in range(int(round(10.0 / imu_dt)) + 1)]
        times = [t for t in ts if suite.measure(t, level.x, level.xdot, np.zeros(NW)).gps is not None]
        assert len(times) == n_fix
        gaps = np.diff(times)
        assert np.all(gaps >= 1 / gps_rate - imu_dt - 1e-9) and np.all(gaps <= 1 / gps_rate + imu_dt + 1e-9)


def test_gps_outage(aerosonde, level):
    # No fix for 2 <= t < 4 s; fixes before and after, and the first one after the outage is at t = 4.0.
    suite = SensorSuite(aerosonde, SensorParams(gps_outage=(2.0, 4.0)), np.random.default_rng(0))
    times = [k * 0.01 for k in range(601)]
    fixes = [t for t in times if suite.measure(t, level.x, level.xdot, np.zeros(NW)).gps is not None]
    assert not any(2.0 <= t < 4.0 for t in fixes)
    assert fixes[fixes.index(1.8) + 1] == pytest.approx(4.0)
    assert len(fixes) == 31 - 10


def _gps_errors(ac, x, xdot, params, n, seed):
    suite = SensorSuite(ac, params, np.random.default_rng(seed))
    dt = params.gps_dt
    err = np.empty((n, 3))
    for k in range(n):
        g = suite.measure(k * dt, x, xdot, np.zeros(NW)).gps
        err[k] = (g.north - x[X.PN], g.east - x[X.PE], g.altitude + x[X.PD])
    return err


def test_gps_gauss_markov_correlation_and_stationary_std(aerosonde, level):
    # A fast process (k = 0.5 1/s, tau = 2 s) so that 20000 fixes at 5 Hz span 2000 correlation times.
    # AR(1) coefficient exp(-k Ts) = 0.905: its standard error sqrt((1 - a^2) / N) = 0.003; tol 0.015.
    # Stationary std: relative standard error about sqrt((1 + a) / (1 - a) / (2 N)) = 2 %; tol 8 %.
    p = SensorParams(gps_gm_rate=0.5)
    err = _gps_errors(aerosonde, level.x, level.xdot, p, 20000, seed=3)[2000:]  # drop the start from zero
    a_expected = math.exp(-0.5 * p.gps_dt)
    for i in range(3):
        e = err[:, i]
        a_hat = float(e[1:] @ e[:-1] / (e[:-1] @ e[:-1]))
        assert a_hat == pytest.approx(a_expected, abs=0.015)
    np.testing.assert_allclose(err.std(axis=0), gps_gm_stationary_std(p), rtol=0.08)


def test_gps_default_matches_beard_mclain_recursion_at_1hz(aerosonde, level):
    # At B&M's 1 s period the driving noise std is exactly 0.21 / 0.21 / 0.40 m: the increments
    # nu[n+1] - nu[n] = (a - 1) nu[n] + eta with a - 1 = -9e-4, so their std is the driving std
    # (bias below 0.1 % over 3000 fixes); sampling error of the std 1.3 %; tolerance 5 %.
    p = SensorParams(gps_rate=1.0)
    err = _gps_errors(aerosonde, level.x, level.xdot, p, 3000, seed=4)
    np.testing.assert_allclose(np.diff(err, axis=0).std(axis=0), [0.21, 0.21, 0.40], rtol=0.05)
    # rate independence: at 5 Hz the increments over 1 s (every 5th fix) have the same std
    err5 = _gps_errors(aerosonde, level.x, level.xdot, SensorParams(gps_rate=5.0), 15000, seed=5)[::5]
    np.testing.assert_allclose(np.diff(err5, axis=0).std(axis=0), [0.21, 0.21, 0.40], rtol=0.05)
    assert gps_gm_stationary_std(p)[0] == pytest.approx(0.21 / math.sqrt(1 - math.exp(-2 / 1100)), rel=1e-12)


def test_constant_bias_drawn_at_reset(aerosonde, level):
    # gyro_bias_std = 0.01 rad/s: the mean over 2000 samples is the bias to within 5 gyro_std / sqrt(2000).
    p = SensorParams(gyro_bias_std=0.01)
    suite = SensorSuite(aerosonde, p, np.random.default_rng(7))
    b = suite.biases["gyro"]
    assert np.all(np.abs(b) > 0) and np.max(np.abs(b)) > 1e-3
    mean = np.mean([suite.measure(k * 0.01, level.x, level.xdot, np.zeros(NW)).gyro for k in range(2000)], axis=0)
    np.testing.assert_allclose(mean - level.x[X.P : X.R + 1], b, atol=5 * p.gyro_std / math.sqrt(2000))
    suite.reset()
    assert not np.allclose(suite.biases["gyro"], b)


def test_seeded_reproducibility(aerosonde, level):
    def run(seed):
        s = SensorSuite(aerosonde, SensorParams(), np.random.default_rng(seed))
        return [s.measure(k * 0.01, level.x, level.xdot, np.zeros(NW)) for k in range(50)]

    a, b, c = run(11), run(11), run(12)
    assert all(np.array_equal(ma.accel, mb.accel) and ma.gps == mb.gps for ma, mb in zip(a, b, strict=True))
    assert not np.array_equal(a[0].accel, c[0].accel)


def test_from_dict_rejects_unknown_keys_and_bad_values():
    p = SensorParams.from_dict({"gyro_std": 0.001, "gps_outage": [10.0, 30.0]}, "x.toml")
    assert p.gyro_std == 0.001 and p.gps_outage == (10.0, 30.0)
    with pytest.raises(AircraftFileError, match=r"x\.toml.*sensors\.gyro_sdt.*unknown key"):
        SensorParams.from_dict({"gyro_sdt": 0.001}, "x.toml")
    with pytest.raises(AircraftFileError, match=r"sensors\.accel_std"):
        SensorParams.from_dict({"accel_std": -1.0}, "x.toml")
    with pytest.raises(ValueError, match="gps_rate"):
        SensorParams(gps_rate=0.0)
    with pytest.raises(ValueError, match="gps_outage"):
        SensorParams(gps_outage=(5.0, 1.0))
    with pytest.raises(ValueError, match="must be a number"):
        SensorParams(gyro_std="0.1")  # type: ignore[arg-type]


def test_measure_rejects_bad_input(aerosonde, level):
    suite = SensorSuite(aerosonde, SensorParams(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="shapes"):
        suite.measure(0.0, level.x[:6], level.xdot, np.zeros(NW))
    bad = level.x.copy()
    bad[X.U] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        suite.measure(0.0, bad, level.xdot, np.zeros(NW))
    suite.measure(1.0, level.x, level.xdot, np.zeros(NW))
    with pytest.raises(ValueError, match="backwards"):
        suite.measure(0.5, level.x, level.xdot, np.zeros(NW))
    with pytest.raises(TypeError, match="Generator"):
        SensorSuite(aerosonde, SensorParams(), 0)  # type: ignore[arg-type]
