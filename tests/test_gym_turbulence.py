"""The fixed-wing-gym benchmark in wind: test sets, PyFly's gust series, the steady wind's rotation, constraints.

References: docs/x8.md section 13 (13.2 test sets and noise, 13.3 wind in
the equations of motion, 13.4 the gust generator and its closed form, 13.1 the +-360 deg/s constraint).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.gym.benchmark import run_benchmark
from fwctl.gym.pid import GymPID
from fwctl.gym.protocol import GymProtocol, run_episode
from fwctl.gym.testset import load_test_set
from fwctl.gym.turbulence import PyFlyDryden, gust_series, turbulence_noise
from fwctl.model.state import X

LEVELS = ("light", "moderate", "severe")
SEEDS = {"light": 1000, "moderate": 2000, "severe": 3000}
WIND = {"light": 7.0, "moderate": 15.0, "severe": 23.0}


# -- test sets ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("level", LEVELS)
def test_wind_sets_keep_the_calm_sets_attitudes_and_targets(level):
    """13.2: scenario by scenario the initial roll / pitch and the roll / pitch targets are the calm set's;
    |wind| = 7 / 15 / 23 m/s with the vertical part down (PyFly's draw)."""
    calm, windy = load_test_set(), load_test_set(level=level)
    assert len(windy) == 100 and [s.index for s in windy] == list(range(100))
    for a, b in zip(calm, windy, strict=True):
        assert (a.x0[X.PHI], a.x0[X.THETA], a.target[:2]) == (b.x0[X.PHI], b.x0[X.THETA], b.target[:2])
        assert np.linalg.norm(b.wind) == pytest.approx(WIND[level], abs=1e-12) and b.wind[2] >= 0.0
        assert a.wind == (0.0, 0.0, 0.0)


def test_shipped_wind_sets_carry_the_mit_attribution():
    import json
    from importlib import resources

    for level in LEVELS:
        doc = json.loads((resources.files("fwctl") / "data" / f"gym_test_set_{level}.json").read_text())
        assert "MIT License" in doc["license"] and "eivindeb" in doc["license"]
        assert "RandomState(S + i)" in doc["about"] and str(SEEDS[level]) in doc["about"]


# -- gust noise and series ----------------------------------------------------------------------------------
def test_noise_is_the_documented_formula():
    n = turbulence_noise("moderate", 17)
    assert n.shape == (4, 1500)
    np.testing.assert_array_equal(n, np.random.RandomState(2017).standard_normal(size=(4, 1500)))
    with pytest.raises(ValueError, match="valid: light, moderate, severe"):
        turbulence_noise("none", 0)
    with pytest.raises(ValueError, match="index"):
        turbulence_noise("light", -1)


def _closed_form_gains(level):
    """G(0) and G'(0) of the six filters from 13.4's formulas (dt = 1500 s, b = 0.01 m, h = 2.1 m), written
    out here independently of fwctl.gym.turbulence."""
    ft, kn = 3.281, 0.5144
    h, b, V = 2.1 * ft, 0.01 * ft, 25.0 * ft
    W20 = {"light": 15.0, "moderate": 30.0, "severe": 45.0}[level] * kn * ft
    s_w = 0.1 * W20
    s_u = s_w / (0.177 + 0.000823 * h) ** 0.4
    L_u = h / (0.177 + 0.000823 * h) ** 1.2
    assert L_u == pytest.approx(52.9936, abs=1e-4)  # as printed in 13.4
    L_w = h
    K_u = s_u * math.sqrt(2 * L_u / (math.pi * V))
    K_v = s_u * math.sqrt(L_u / (math.pi * V))
    K_w = s_w * math.sqrt(L_w / (math.pi * V))
    T_u, T_v1, T_v2, T_w1, T_w2 = L_u / V, math.sqrt(3) * L_u / V, L_u / V, math.sqrt(3) * L_w / V, L_w / V
    K_p = s_w * math.sqrt(0.8 / V) * (math.pi / (4 * b)) ** (1 / 6) / L_w ** (1 / 3)
    T_p = 4 * b / (math.pi * V)
    c = 1 / ft
    G0 = [c * K_u, c * K_v, c * K_w, K_p, 0.0, 0.0]
    G1 = [-c * K_u * T_u, c * K_v * (T_v1 - 2 * T_v2), c * K_w * (T_w1 - 2 * T_w2), -K_p * T_p, -K_w / V, K_v / V]
    return np.array(G0), np.array(G1)


# 13.4's table (light; moderate = 2x, severe = 3x): G(0) and G'(0) of u, v, w, p, q, r
_TABLE_G0 = [0.976794896, 0.690698295, 0.126170239, 0.223053525, 0.0, 0.0]
_TABLE_G1 = [-0.631074188, -0.1195688, -0.00283980595, -0.000113600227, -0.00504680956, 0.0276279318]


@pytest.mark.parametrize("level", LEVELS)
def test_gust_series_is_the_closed_form_sample_by_sample(level):
    """13.4: y_0 = 0, y_k = G(0) u_k + G'(0) / Delta (u_k - u_{k-1}), u = sqrt(pi / 1500) n, Delta = 1500^2 / 1499,
    rows u <- n0, v <- n1, w <- n2, p <- n3, q <- n1, r <- n2: PyFly's lsim route agrees with it to <= 4.6e-16."""
    G0, G1 = _closed_form_gains(level)
    scale = {"light": 1, "moderate": 2, "severe": 3}[level]
    np.testing.assert_allclose(G0, scale * np.array(_TABLE_G0), rtol=5e-9, atol=0)
    np.testing.assert_allclose(G1, scale * np.array(_TABLE_G1), rtol=5e-8, atol=0)
    index = 42
    n = np.random.RandomState(SEEDS[level] + index).standard_normal(size=(4, 1500))
    u = math.sqrt(math.pi / 1500.0) * n[[0, 1, 2, 3, 1, 2]]
    delta = 1500.0**2 / 1499.0
    ref = np.zeros((1500, 6))
    ref[1:] = (G0[:, None] * u[:, 1:] + G1[:, None] / delta * (u[:, 1:] - u[:, :-1])).T
    got = gust_series(level, index)
    assert got.shape == (1500, 6) and np.all(got[0] == 0.0)
    np.testing.assert_allclose(got, ref, rtol=0, atol=2e-15)
    # the stds of 13.4's table (light: 0.0447 / 0.0316 / 0.0058 m/s, 0.0102 rad/s), to the sampling spread
    np.testing.assert_allclose(got[:, :4].std(axis=0), scale * np.array([0.0447, 0.0316, 0.0058, 0.0102]),
                               rtol=0.06)  # fmt: skip


def test_the_intended_dryden_is_an_option_not_the_benchmark():
    """The arguments PyFly meant (dt 0.01 s, b 2.1 m, h 100 m) give gusts ~25x larger (13.4, for orientation)."""
    shifted, intended = gust_series("light", 3), gust_series("light", 3, dryden="intended")
    assert PyFlyDryden.as_pyfly_runs("light") == PyFlyDryden("light", dt=1500.0, b=0.01, h=2.1)
    assert intended[:, 0].std() > 5 * shifted[:, 0].std()
    assert np.all(gust_series("none", 3) == 0.0)
    with pytest.raises(ValueError, match="valid: pyfly"):
        gust_series("light", 3, dryden="milf8785")


# -- steady wind in the equations: NED -> body on the first step ----------------------------------------------
def _R_nb(phi, theta, psi):
    """13.3's Euler form of PyFly's NED -> body rotation, written out."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi),
                              math.sin(psi))  # fmt: skip
    return np.array([[ct * cp, ct * sp, -st],
                     [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
                     [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct]])  # fmt: skip


@pytest.mark.parametrize("level", LEVELS)
def test_first_step_air_data_rotate_the_steady_wind_into_body_axes(x8, level):
    """E_0 and E_1 of every scenario: Va_0 is the stored (PyFly's) airspeed, to 1e-12 m/s, and Va_1 that of
    x_1 with the wind rotated by R_nb at x_1's attitude (gust sample 0 = 0). The transposed matrix would move
    the initial airspeeds by up to 11 / 22 / 30 m/s (13.7): the check below is that sensitive."""
    import json
    from importlib import resources

    recs = json.loads((resources.files("fwctl") / "data" / f"gym_test_set_{level}.json").read_text())["scenarios"]
    one = GymProtocol(max_steps=1)
    worst_transposed = 0.0
    for sc, rec in zip(load_test_set(level=level), recs, strict=True):
        ep = run_episode(x8, sc, GymPID(), one, gust_series(level, sc.index, n=1))
        va0 = sc.target[2] - ep.errors[0, 2]
        assert va0 == pytest.approx(rec["state"]["Va"], abs=1e-12)
        w = np.array(sc.wind)
        x1 = ep.x[1]
        vr = x1[[X.U, X.V, X.W]] - _R_nb(x1[X.PHI], x1[X.THETA], x1[X.PSI]) @ w
        assert ep.targets[1, 2] - ep.errors[1, 2] == pytest.approx(np.linalg.norm(vr), abs=1e-12)
        R0 = _R_nb(sc.x0[X.PHI], sc.x0[X.THETA], sc.x0[X.PSI])
        wrong = np.linalg.norm(sc.x0[[X.U, X.V, X.W]] - R0.T @ w)
        worst_transposed = max(worst_transposed, abs(wrong - rec["state"]["Va"]))
    assert worst_transposed > {"light": 10.0, "moderate": 20.0, "severe": 28.0}[level]


# -- constraint terminations --------------------------------------------------------------------------------
def test_severe_rate_constraint_ends_episodes_at_pyflys_steps(x8):
    """13.1: with +-360 deg/s two severe episodes of the benchmark PID end on the body-rate constraint, at the
    steps PyFly ends them (36 and 23, the failed step counted as PyFly's steps_count); +-720 deg/s (the
    package default of fixed-wing-gym) would let them go on."""
    sc = load_test_set(level="severe")
    for i, steps in ((16, 36), (34, 23)):
        g = gust_series("severe", i)
        ep = run_episode(x8, sc[i], GymPID(), GymProtocol(), g)
        assert (ep.termination, ep.steps) == ("failure", steps) and "body rate" in ep.reason
        assert len(ep.commands) == steps and len(ep.errors) == steps  # the failed step's state is not kept
        loose = run_episode(x8, sc[i], GymPID(), GymProtocol(rate_limit=4 * math.pi), g)
        assert loose.steps > steps + 10


def test_gusts_are_validated(x8):
    sc = load_test_set(level="light")[0]
    with pytest.raises(ValueError, match="gusts must be"):
        run_episode(x8, sc, GymPID(), GymProtocol(), np.zeros((10, 6)))
    with pytest.raises(ValueError, match="unknown turbulence level"):
        run_benchmark("gym-pid", [sc], x8, turbulence="gale")


# -- the plant in wind ----------------------------------------------------------------------------------------
def test_gust_plant_in_calm_air_is_the_actuated_step_bit_for_bit(x8):
    from fwctl.gym.plant import GustPlant
    from fwctl.gym.protocol import actuated_model

    rng = np.random.default_rng(5)
    sc = load_test_set()[7]
    xa = np.array([0.05, -0.1, 0.0, 0.3, 0.5, -0.4, 0.0])
    cmd = np.array([0.1, -0.2, 0.0, 0.6])
    ref = actuated_model(x8).step_fn(sc.x0, xa, cmd, np.zeros(6), 0.01)
    got = GustPlant(x8).step_fn(sc.x0, xa, cmd, np.zeros(9), 0.01)
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    w6 = np.concatenate([rng.normal(0, 5, 3), rng.normal(0, 0.1, 3)])  # steady wind and linear gust: fwctl's path
    ref = actuated_model(x8).step_fn(sc.x0, xa, cmd, w6, 0.01)
    got = GustPlant(x8).step_fn(sc.x0, xa, cmd, np.concatenate([w6, np.zeros(3)]), 0.01)
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_angular_gust_enters_only_the_aerodynamic_rate_terms(x8):
    """13.3: the aerodynamics see p - p_g, q - q_g, r - r_g; kinematics and gyroscopic terms the body rates.
    Reference: test_x8's independent PyFly force model (docs/x8.md section 3) evaluated at the shifted rates,
    with the rigid-body rate terms (Beard & McLain) put back to the body rates."""
    import casadi as ca

    from fwctl.gym.plant import gust_derivatives
    from fwctl.model.actuators import effective_inputs, mix_commands
    from tests.test_x8 import _pyfly_forces

    rng = np.random.default_rng(11)
    x = load_test_set()[3].x0.copy()
    x[[X.P, X.Q, X.R]] = rng.uniform(-1, 1, 3)
    xa = np.array([0.05, -0.1, 0.0, 0.3, 0.0, 0.0, 0.0])
    g = np.array([0.4, -0.3, 0.2])  # large angular gust [rad/s] so that every rate term shows
    zs, cs, ws = ca.SX.sym("z", 19), ca.SX.sym("c", 4), ca.SX.sym("w", 9)
    f = ca.Function("f", [zs, cs, ws], [gust_derivatives(x8, zs[:12], zs[12:], cs, ws)])
    c = np.array(mix_commands(x8, np.array([0.0, 0.0, 0.0, 0.5])), dtype=float)
    got = np.asarray(f(np.concatenate([x, xa]), c, np.concatenate([np.zeros(6), g]))).ravel()
    u = np.array(effective_inputs(x8, xa[:4]), dtype=float)
    xs = x.copy()
    xs[[X.P, X.Q, X.R]] -= g
    ref = _pyfly_forces(x8, xs, u)  # (u, v, w)', (p, q, r)' with every rate term at the shifted rates

    def rigid(p, q, r, uu, vv, ww):
        _, G1, G2, _, _, G5, G6, G7, _ = x8.mass.gammas
        acc = [r * vv - q * ww, p * ww - r * uu, q * uu - p * vv]
        return np.array([*acc, G1 * p * q - G2 * q * r, G5 * p * r - G6 * (p * p - r * r), G7 * p * q - G1 * q * r])

    vel = x[[X.U, X.V, X.W]]
    ref += rigid(*x[[X.P, X.Q, X.R]], *vel) - rigid(*xs[[X.P, X.Q, X.R]], *vel)
    np.testing.assert_allclose(got[[X.U, X.V, X.W, X.P, X.Q, X.R]], ref, rtol=1e-10, atol=1e-10)
    calm = np.asarray(f(np.concatenate([x, xa]), c, np.zeros(9))).ravel()
    assert np.max(np.abs(got[[X.P, X.Q, X.R]] - calm[[X.P, X.Q, X.R]])) > 1.0  # the gust matters at this size


def test_every_controller_kind_flies_the_wind_levels(x8):
    """fwctl's controllers and a user's file.py:Factory on the severe set: a scenario the benchmark PID settles."""
    from pathlib import Path

    from fwctl.studies.gym import run_gym_study

    spec = f"{Path(__file__).parent / 'user_controllers.py'}:make_attitude_pid"
    study = run_gym_study(("lqr", spec), load_test_set(level="severe")[5:6], levels=("light", "severe"))
    assert [(r.controller, r.turbulence) for r in study.results] == [
        ("lqr", "light"), ("lqr", "severe"), (spec, "light"), (spec, "severe")]  # fmt: skip
    assert all(r.episodes[0].termination == "success" and r.episodes[0].index == 5 for r in study.results)
    with pytest.raises(ValueError, match="unknown turbulence level"):
        run_gym_study(("lqr",), levels=("gale",))
