"""Equations of motion: one definition, evaluated numerically and symbolically, checked against invariants."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fwctl.model.dynamics import Model, Options, air_data, derivatives
from fwctl.model.frames import CASADI, NUMPY, euler_to_quaternion, quaternion_to_euler, rotation_body_to_ned, wrap_pi
from fwctl.model.params import load_aircraft
from fwctl.model.state import NW, X

AIRCRAFT = ["aerosonde", "cessna172"]


def envelope_state(ac, d):
    """A state inside the flight envelope from hypothesis draws."""
    Va = d.draw(st.floats(ac.limits.Va_min, ac.limits.Va_max))
    alpha = d.draw(st.floats(-0.2, 0.25))
    beta = d.draw(st.floats(-0.2, 0.2))
    x = np.zeros(12)
    x[X.PN], x[X.PE] = d.draw(st.floats(-1e4, 1e4)), d.draw(st.floats(-1e4, 1e4))
    x[X.PD] = -d.draw(st.floats(0.0, 5000.0))
    x[X.U] = Va * np.cos(alpha) * np.cos(beta)
    x[X.V] = Va * np.sin(beta)
    x[X.W] = Va * np.sin(alpha) * np.cos(beta)
    x[X.PHI] = d.draw(st.floats(-1.2, 1.2))
    x[X.THETA] = d.draw(st.floats(-1.2, 1.2))
    x[X.PSI] = d.draw(st.floats(-np.pi, np.pi))
    for i in (X.P, X.Q, X.R):
        x[i] = d.draw(st.floats(-2.0, 2.0))
    lim = ac.limits
    u = np.array([d.draw(st.floats(lo, hi)) for lo, hi in zip(lim.u_min, lim.u_max, strict=True)])
    w = np.array([d.draw(st.floats(-8.0, 8.0)) for _ in range(NW)])
    return x, u, w


@pytest.fixture(scope="module")
def models():
    return {n: Model(load_aircraft(n)) for n in AIRCRAFT}


@settings(max_examples=80, deadline=None)
@given(name=st.sampled_from(AIRCRAFT), data=st.data())
def test_numeric_equals_symbolic_and_finite(models, name, data):
    """numpy evaluation of the one definition == the CasADi-compiled one (1e-10: round-off only)."""
    m = models[name]
    x, u, w = envelope_state(m.aircraft, data)
    f_np = derivatives(m.aircraft, x, u, w, ops=NUMPY)
    f_ca = m.xdot(x, u, w)
    assert np.all(np.isfinite(f_ca))
    np.testing.assert_allclose(f_ca, f_np, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", AIRCRAFT)
@pytest.mark.parametrize("alphadot", [False, True])
def test_ad_jacobian_equals_central_differences(name, alphadot):
    """AD Jacobian == central finite differences; relative 1e-6 (FD truncation ~h^2, round-off ~eps/h)."""
    m = Model(load_aircraft(name), Options(alphadot=alphadot))
    rng = np.random.default_rng(3)
    x = np.array([10, -5, -800, 0.9, 0.05, 0.08, 0.2, 0.1, 0.3, 0.1, -0.05, 0.08])
    x[3:6] *= 1.3 * m.aircraft.limits.Va_min
    u = np.array([-0.05, 0.02, -0.01, 0.6])
    w = rng.normal(size=6)
    _, A, B = m.jac(x, u, w)
    A, B = np.asarray(A), np.asarray(B)
    for J, base, arg in ((A, x, 0), (B, u, 1)):
        fd = np.zeros_like(J)
        for j in range(len(base)):
            h = 1e-6 * max(1.0, abs(base[j]))
            e = np.zeros(len(base))
            e[j] = h
            args_p = [x, u, w]
            args_m = [x, u, w]
            args_p[arg], args_m[arg] = base + e, base - e
            fd[:, j] = (m.xdot(*args_p) - m.xdot(*args_m)) / (2 * h)
        scale = np.maximum(np.abs(J), 1.0)
        assert np.max(np.abs(J - fd) / scale) < 1e-6


def test_zero_wind_equals_no_wind_exactly(models):
    m = models["aerosonde"]
    x = np.array([0, 0, -100, 24.0, 1.0, 2.0, 0.1, 0.05, 0.3, 0.01, 0.02, 0.03])
    u = np.array([-0.1, 0.01, 0.0, 0.7])
    assert np.array_equal(m.xdot(x, u, np.zeros(6)), m.xdot(x, u))
    assert np.array_equal(derivatives(m.aircraft, x, u, None, ops=NUMPY), derivatives(m.aircraft, x, u, np.zeros(6)))


def test_air_data_relative_to_air_mass():
    """A steady wind equal to the ground velocity leaves no airspeed; a head wind adds to it."""
    x = np.zeros(12)
    x[X.U] = 20.0
    x[X.PSI] = 0.3  # heading; the body velocity points along psi
    wn, we = 20.0 * np.cos(0.3), 20.0 * np.sin(0.3)
    Va, _, _, _ = air_data(x, np.array([wn, we, 0, 0, 0, 0]), NUMPY)
    assert Va == pytest.approx(0.0, abs=1e-12)
    Va, alpha, beta, _ = air_data(x, np.array([-5 * np.cos(0.3), -5 * np.sin(0.3), 0, 0, 0, 0]), NUMPY)
    assert Va == pytest.approx(25.0) and alpha == pytest.approx(0.0, abs=1e-12)
    # A body gust from the right (vg < 0 is air moving toward -y) gives positive sideslip.
    Va, alpha, beta, _ = air_data(x, np.array([0, 0, 0, 0, -2.0, 0]), NUMPY)
    assert beta == pytest.approx(np.arcsin(2.0 / np.hypot(20.0, 2.0)))


def test_beta_is_asin_not_atan2():
    """Seed 001 eq 99 prints beta = atan2(v, V_TAS), a typo: beta = asin(v / V) (docs/seed-notes.md section 6.2)."""
    x = np.zeros(12)
    x[X.U], x[X.V] = 20.0, 8.0
    _, _, beta, _ = air_data(x, np.zeros(6), NUMPY)
    assert beta == pytest.approx(np.arcsin(8.0 / np.hypot(20.0, 8.0)), rel=1e-14)
    assert abs(beta - np.arctan2(8.0, np.hypot(20.0, 8.0))) > 1e-3


@pytest.mark.parametrize("name", AIRCRAFT)
def test_rk4_matches_solve_ivp(models, name, request):
    """Fixed-step RK4 at 100 Hz vs DOP853 at rtol 1e-11 over 5 s of a manoeuvre: RK4 global error O(dt^4)."""
    m = models[name]
    ac = m.aircraft
    Va = 1.3 * ac.limits.Va_min
    x0 = np.array([0, 0, -500, Va, 0.5, 1.0, 0.05, 0.05, 0, 0.05, 0.02, 0.01])
    u = np.array([-0.03, 0.02, 0.01, 0.6])
    dt, n = 0.01, 500
    X_rk4 = m.simulate(x0, np.tile(u, (n, 1)), dt)
    sol = solve_ivp(lambda t, x: m.xdot(x, u), (0, n * dt), x0, method="DOP853", rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(X_rk4[-1], sol.y[:, -1], rtol=1e-6, atol=1e-5)
    # the per-step function and the batched mapaccum simulator agree to round-off
    xs = x0.copy()
    for _ in range(n):
        xs = m.step(xs, u, dt)
    np.testing.assert_allclose(xs, X_rk4[-1], rtol=1e-12, atol=1e-9)


def _energy_momentum(ac, x):
    J = ac.mass.inertia
    w = x[9:12]
    v = x[3:6]
    return 0.5 * ac.mass.m * v @ v + 0.5 * w @ J @ w, np.linalg.norm(J @ w)


@pytest.mark.parametrize("name", AIRCRAFT)
def test_force_free_rigid_body_conserves_energy_and_momentum(name):
    """Seed 000 section 6 (unified model without forces): kinetic energy and |H| stay constant.

    With dt = 0.01 s and rates ~1 rad/s, RK4's local error ~ (omega dt)^5 gives drift ~1e-9 relative over 2000
    steps; halving dt must shrink the drift by ~2^4 (fourth order). Seed 000's printed force-free r-dot
    (Gamma_7 p q - Gamma_1 q r) is used as corrected in docs/seed-notes.md section 6.1.
    """
    ac = load_aircraft(name)
    m = Model(ac, Options(forces=False))
    x0 = np.array([0, 0, -100, 20.0, 1.0, -2.0, 0.1, 0.2, 0.3, 1.0, -0.7, 0.5])
    E0, H0 = _energy_momentum(ac, x0)
    drifts = []
    for dt, n in ((0.02, 1000), (0.01, 2000)):
        X_ = m.simulate(x0, np.zeros((n, 4)), dt)
        E, H = np.array([_energy_momentum(ac, x) for x in X_]).T
        drifts.append(max(np.max(np.abs(E / E0 - 1)), np.max(np.abs(H / H0 - 1))))
    assert drifts[1] < 1e-7
    assert drifts[0] / drifts[1] > 8  # ~16 for a fourth-order method


def test_alphadot_closed_form_solves_the_implicit_equation():
    """With alpha-dot terms the returned xdot satisfies alphadot = (u w_dot - w u_dot)/(u^2 + w^2) used inside."""
    ac = load_aircraft("cessna172")
    m0, m1 = Model(ac), Model(ac, Options(alphadot=True))
    x = np.array([0, 0, -1524, 60.0, 0, 5.0, 0, 0.08, 0, 0, 0.05, 0])
    u = np.array([-0.05, 0, 0, 0.6])
    f0, f1 = m0.xdot(x, u), m1.xdot(x, u)
    ad = (x[X.U] * f1[X.W] - x[X.W] * f1[X.U]) / (x[X.U] ** 2 + x[X.W] ** 2)
    # evaluate the explicit model at that alpha-dot and check it reproduces f1
    xs, us = ca.SX.sym("x", 12), ca.SX.sym("u", 4)
    from fwctl.model.dynamics import _xdot_given_alphadot

    fx = ca.Function("fx", [xs, us], [ca.vertcat(*_xdot_given_alphadot(ac, xs, us, [0.0] * 6, ad, Options(), CASADI))])
    np.testing.assert_allclose(np.asarray(fx(x, u)).ravel(), f1, rtol=1e-12, atol=1e-12)
    assert abs(f1[X.Q] - f0[X.Q]) > 1e-4  # C_m_alphadot = -7.27 matters


def test_wrap_pi_properties():
    a = np.linspace(-20, 20, 2001)
    w = wrap_pi(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert wrap_pi(np.pi) == pytest.approx(np.pi) and wrap_pi(-np.pi) == pytest.approx(np.pi)
    assert wrap_pi(0.3) == 0.3


@settings(max_examples=100, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_quaternion_round_trip_and_rotation(phi, theta, psi):
    q = euler_to_quaternion(phi, theta, psi)
    np.testing.assert_allclose(quaternion_to_euler(q), (phi, theta, psi), atol=1e-9)
    R = np.array(rotation_body_to_ned(phi, theta, psi, NUMPY))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_kinematics_match_seed_001_eqs_55_57():
    """Navigation equations against seed 001 eqs 55-57 written out term by term (seed 000 eq 50's v coefficient
    is sin(phi) sin(theta) sin(psi) + cos(phi) cos(psi), as docs/seed-notes.md section 6.1 notes)."""
    phi, th, psi, u, v, w = 0.3, -0.2, 1.1, 30.0, 2.0, -1.5
    s, c = np.sin, np.cos
    xd = w * (s(phi) * s(psi) + c(phi) * c(psi) * s(th)) - v * (c(phi) * s(psi) - c(psi) * s(phi) * s(th)) + u * c(
        psi
    ) * c(th)
    yd = v * (c(phi) * c(psi) + s(phi) * s(psi) * s(th)) - w * (c(psi) * s(phi) - c(phi) * s(psi) * s(th)) + u * c(
        th
    ) * s(psi)
    zd = w * c(phi) * c(th) - u * s(th) + v * c(th) * s(phi)
    R = np.array(rotation_body_to_ned(phi, th, psi, NUMPY))
    np.testing.assert_allclose(R @ [u, v, w], [xd, yd, zd], rtol=1e-13)
