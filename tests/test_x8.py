"""The Skywalker X8 of the fixed-wing-gym benchmark: PyFly's force model, elevon actuators, integration.

References: docs/x8.md sections 2-4 (its Gamma values are printed there), and a
tight-tolerance ``scipy.integrate.solve_ivp`` of the same augmented model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import shipped_aircraft
from scipy.integrate import solve_ivp

from fwctl.gym.protocol import actuated_model
from fwctl.model.actuators import (
    NA,
    Act,
    ActuatedModel,
    actuated_derivatives,
    actuator_derivatives,
    commanded_inputs,
    mix_commands,
    surface_limits,
)
from fwctl.model.dynamics import derivatives
from fwctl.model.params import AircraftFileError, aircraft_from_dict
from fwctl.model.state import X
from fwctl.model.trim import TrimError, trim


def test_inertia_gammas_are_the_protocols(x8):
    # docs/x8.md section 2: Gamma = 0.20958671, Gamma_1..8 as printed (to 6 decimals: half a unit of the last)
    ref = (0.20958671, 8.646389, 7.151279, 4.202557, 4.457821, -2.045828, 5.489424, 10.373662, 5.863921)
    np.testing.assert_allclose(x8.mass.gammas, ref, rtol=0, atol=5.01e-7)


def _pyfly_forces(ac, x, u):
    """Protocol section 3 written out independently of fwctl.model.aero (body accelerations, rate derivatives)."""
    a, geo, pr = ac.aero, ac.geometry, ac.propulsion
    uu, vv, ww = x[X.U], x[X.V], x[X.W]
    p, q, r = x[X.P], x[X.Q], x[X.R]
    phi, th = x[X.PHI], x[X.THETA]
    Va = math.sqrt(uu * uu + vv * vv + ww * ww)
    al, be = math.atan2(ww, uu), math.asin(vv / Va)
    de, da, dt = u[0], u[1], u[3]
    M, a0 = a.stall_M, a.stall_alpha0
    sig = (1 + math.exp(-M * (al - a0)) + math.exp(M * (al + a0))) / (
        (1 + math.exp(-M * (al - a0))) * (1 + math.exp(M * (al + a0)))
    )
    lin = a.CL0 + a.CL_alpha * al
    CL = (1 - sig) * lin + sig * 2 * math.copysign(1, al) * math.sin(al) ** 2 * math.cos(al)
    ar = geo.b**2 / geo.S
    CD = a.CD_p + (1 - sig) * lin**2 / (math.pi * geo.e * ar) + sig * 2 * abs(math.sin(al)) ** 3
    Cm = (1 - sig) * (a.Cm0 + a.Cm_alpha * al) + sig * a.Cm_fp * math.copysign(1, al) * math.sin(al) ** 2
    qS = 0.5 * 1.225 * Va**2 * geo.S
    L = qS * (CL + a.CL_q * geo.c / (2 * Va) * q + a.CL_delta_e * de)
    D = qS * (CD + a.CD_beta1 * be + a.CD_beta2 * be**2 + a.CD_q * geo.c / (2 * Va) * q + a.CD_delta_e2 * de**2)
    m_ = qS * geo.c * (Cm + a.Cm_q * geo.b / (2 * Va) * q + a.Cm_delta_e * de)  # quirk: b
    b2 = geo.b / (2 * Va)
    Y = qS * (a.CY_beta * be + a.CY_p * b2 * p + a.CY_r * b2 * r + a.CY_delta_a * da)
    l_ = qS * geo.b * (a.Cl_beta * be + a.Cl_p * b2 * p + a.Cl_r * b2 * r + a.Cl_delta_a * da)
    n_ = qS * geo.b * (a.Cn_beta * be + a.Cn_p * b2 * p + a.Cn_r * b2 * r + a.Cn_delta_a * da)
    ca, sa, cb, sb = math.cos(al), math.sin(al), math.cos(be), math.sin(be)
    R = np.array([[ca * cb, ca * sb, -sa], [-sb, cb, 0.0], [sa * cb, sa * sb, ca]])
    F = R @ np.array([-D, Y, -L])
    mg = ac.mass.m * ac.mass.g
    F += mg * np.array([-math.sin(th), math.cos(th) * math.sin(phi), math.cos(th) * math.cos(phi)])
    Vd = Va + dt * (pr.k_motor - Va)
    F[0] += 0.5 * 1.225 * pr.S_prop * pr.C_prop * Vd * (Vd - Va)
    l_ -= pr.k_T_P * (pr.k_Omega * dt) ** 2
    m = ac.mass.m
    acc = [r * vv - q * ww + F[0] / m, p * ww - r * uu + F[1] / m, q * uu - p * vv + F[2] / m]
    G, G1, G2, G3, G4, G5, G6, G7, G8 = ac.mass.gammas
    rates = [G1 * p * q - G2 * q * r + G3 * l_ + G4 * n_, G5 * p * r - G6 * (p * p - r * r) + m_ / ac.mass.Jy,
             G7 * p * q - G1 * q * r + G4 * l_ + G8 * n_]  # fmt: skip
    return np.array(acc + rates)


@pytest.mark.parametrize("seed", range(6))
def test_forces_and_moments_are_pyflys(x8, seed):
    """u, v, w and p, q, r derivatives against docs/x8.md section 3, quirks included, up to deep stall."""
    rng = np.random.default_rng(seed)
    Va = rng.uniform(12, 32)
    alpha = rng.uniform(-0.35, 0.45)  # across the stall blend (a_0 = 0.267)
    beta = rng.uniform(-0.3, 0.3)
    x = np.zeros(12)
    ca, cb = math.cos(alpha), math.cos(beta)
    x[X.U], x[X.V], x[X.W] = Va * ca * cb, Va * math.sin(beta), Va * math.sin(alpha) * cb
    x[X.PHI], x[X.THETA] = rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)
    x[X.P], x[X.Q], x[X.R] = rng.uniform(-1.5, 1.5, 3)
    u = np.array([rng.uniform(-0.5, 0.6), rng.uniform(-0.5, 0.5), 0.0, rng.uniform(0, 1)])
    got = derivatives(x8, x, u)[[X.U, X.V, X.W, X.P, X.Q, X.R]]
    np.testing.assert_allclose(got, _pyfly_forces(x8, x, u), rtol=1e-11, atol=1e-11)


def test_standard_aircraft_keep_the_standard_forms(aerosonde, cessna):
    for ac in (aerosonde, cessna):
        a = ac.aero
        assert (a.CD_beta1, a.CD_beta2, a.CD_delta_e2, a.Cm_fp) == (0.0, 0.0, 0.0, 0.0)
        assert (a.Cm_q_length, a.force_axes, ac.mass.inertia_check) == ("chord", "stability", "rigid_body")
        # direct surfaces with a rudder; second-order servos (issue 21), not the X8's elevons
        act = ac.actuators
        assert (act.mixing, act.rudder, act.surface_model) == ("direct", True, "second_order")


def test_x8_inertia_needs_the_explicit_option(x8):
    import dataclasses
    import tomllib
    from importlib import resources

    raw = tomllib.loads((resources.files("fwctl") / "data" / "x8.toml").read_text())
    del raw["mass"]["inertia_check"]
    with pytest.raises(AircraftFileError, match="triangle inequality"):
        aircraft_from_dict(raw)
    raw["mass"]["inertia_check"] = "positive_definite"
    raw["aero"]["Cm_q_length"] = "wingspan"
    with pytest.raises(AircraftFileError, match="Cm_q_length"):
        aircraft_from_dict(raw)
    raw["aero"]["Cm_q_length"] = "span"
    for key, bad, msg in (
        ("mixing", "canard", "actuators.mixing"),
        ("rudder", "no", "true or false"),
        ("zeta", 0.0, "actuators.zeta"),
        ("surface_max", -1.0, "actuators.surface_max"),
    ):
        good = raw["actuators"][key]
        raw["actuators"][key] = bad
        with pytest.raises(AircraftFileError, match=msg):
            aircraft_from_dict(raw)
        raw["actuators"][key] = good
    assert aircraft_from_dict(raw).actuators == x8.actuators
    assert dataclasses.replace(x8).actuators.rudder is False


def _pyfly_level_trim(ac, Va):
    """Straight level trim at ``Va`` [m/s], every rate zero, solved here on :func:`_pyfly_forces` (the protocol's
    equations written out in this file). Without a rudder the propeller torque is held by the ailerons, whose
    adverse yaw only a sideslip can balance: unknowns alpha, beta, phi, theta, elevator, aileron, throttle;
    equations the six body accelerations and a zero climb rate."""
    from scipy.optimize import fsolve

    def res(z):
        al, be, phi, th, de, da, dt = z
        x = np.zeros(12)
        x[X.U], x[X.V], x[X.W] = Va * math.cos(al) * math.cos(be), Va * math.sin(be), Va * math.sin(al) * math.cos(be)
        x[X.PHI], x[X.THETA] = phi, th
        d = _pyfly_forces(ac, x, np.array([de, da, 0.0, dt]))
        climb = x[X.U] * math.sin(th) - (x[X.V] * math.sin(phi) + x[X.W] * math.cos(phi)) * math.cos(th)
        return [*d, climb]

    z, _, ok, msg = fsolve(res, [0.03, 0.0, 0.0, 0.03, 0.0, 0.0, 0.3], xtol=1e-13, full_output=True)
    assert np.max(np.abs(res(z))) < 1e-10, msg
    return z


def test_trim_at_18_m_s(x8):
    """fwctl's trim against the level trim solved independently on PyFly's equations (docs/x8.md section 3, written
    out in :func:`_pyfly_forces`), to the residual's precision: alpha 1.73959 deg, elevator 0.045099 rad, throttle
    0.270844, and the small lateral trim the missing rudder leaves (beta 0.0110 deg, phi -0.0075 deg, aileron
    0.00161 rad) at sea-level density, as the protocol's."""
    tp = trim(x8, 18.0, altitude=0.0)
    assert tp.residual < 1e-9
    assert tp.u[2] == 0.0  # no rudder: the trim frees the sideslip instead
    assert abs(tp.beta) < math.radians(0.1)
    al, be, phi, th, de, da, dt = _pyfly_level_trim(x8, 18.0)
    np.testing.assert_allclose([tp.alpha, tp.u[0], tp.u[3], tp.x[X.THETA]], [al, de, dt, th], rtol=1e-6)
    np.testing.assert_allclose([tp.beta, tp.x[X.PHI], tp.u[1]], [be, phi, da], rtol=1e-5, atol=1e-10)
    with pytest.raises(TrimError, match="no rudder"):
        trim(x8, 18.0, beta=0.01)


def test_elevon_mixing_and_recorded_commands(x8):
    # docs/x8.md section 4.1: delta_e = -30 deg, delta_a = +30 deg -> right -30 (clipped from -60), left 0,
    # recorded / effective elevator -15 deg and aileron +15 deg
    cmd = np.radians([-30.0, 30.0, 5.0, 0.0])
    cmd[3] = 1.4
    er, el, rud, thr = mix_commands(x8, cmd)
    assert (math.degrees(er), math.degrees(el), rud, thr) == pytest.approx((-30.0, 0.0, 0.0, 1.0))
    rec = commanded_inputs(x8, cmd)
    np.testing.assert_allclose(np.degrees(rec[:2]), [-15.0, 15.0], atol=1e-12)
    assert rec[2] == 0.0 and rec[3] == 1.0


def test_augmented_numpy_and_casadi_agree(x8):
    model = ActuatedModel(x8)
    rng = np.random.default_rng(3)
    x = trim(x8, 20.0).x + rng.normal(0, 0.05, 12)
    xa = np.array([0.1, -0.2, 0.0, 0.4, 5.0, -1.0, 0.0])  # rates beyond the limit: clipped in the RHS
    cmd = np.array([0.05, 0.1, 0.0, 0.5])
    num = actuated_derivatives(x8, x, xa, mix_commands(x8, cmd))
    np.testing.assert_allclose(model.xdot(x, xa, cmd), num, rtol=1e-12, atol=1e-12)
    assert num[12 + Act.S0] == pytest.approx(x8.limits.surface_rate_max)


def _rk4_actuator(ac, n_sub, steps=100, dt=0.01):
    """The actuator alone, explicit RK4 with n_sub sub-steps per 10 ms step, command held at 0.05 rad."""
    lo, hi = surface_limits(ac)
    rmax = ac.limits.surface_rate_max
    xa = np.zeros(NA)
    c = [0.05, 0.05, 0.0, 0.0]
    f = lambda z: np.array(actuator_derivatives(ac, z, c), dtype=float)  # noqa: E731
    rates = []
    for _ in range(steps):
        h = dt / n_sub
        for _ in range(n_sub):
            k1 = f(xa)
            k2 = f(xa + h / 2 * k1)
            k3 = f(xa + h / 2 * k2)
            k4 = f(xa + h * k3)
            xa = xa + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xa[:3] = np.clip(xa[:3], lo, hi)
        xa[4:] = np.clip(xa[4:], -rmax, rmax)
        rates.append(xa[Act.S0_RATE])
    return xa, np.array(rates)


def test_one_rk4_step_per_10_ms_is_unstable_for_the_elevon_pole(x8):
    """h lambda = -3.1 is outside RK4's stability interval: the elevon never settles; 10 sub-steps do."""
    xa, rates = _rk4_actuator(x8, 1)
    assert np.max(np.abs(rates[-20:])) > 1.0  # a sustained, rate-limited oscillation
    xa, rates = _rk4_actuator(x8, 10)
    assert xa[Act.S0] == pytest.approx(0.05, abs=1e-9) and np.max(np.abs(rates[-20:])) < 1e-6


def test_plant_step_agrees_with_tight_solve_ivp(x8, gym_pid_episode):
    """Scenario 0 under the benchmark PID, its commands replayed for 0.8 s (the violent, rate-limited start).

    Reference: DOP853 with rtol = atol = 1e-10 over each 10 ms step of the same augmented model, commands
    held, actuator states clipped at the end of every step. The 1 ms RK4 sub-steps agree to within
    1e-4 rad in attitude, 2e-3 m/s in velocity and 1e-4 rad in the elevons (measured 5.6e-5, 8.0e-4,
    4.8e-5); the error is set by the rate-limit switches inside sub-steps (kinks of the right-hand side).
    PyFly's own integration (RK45, rtol 1e-3) is looser than this (docs/x8.md section 11).
    """
    ep, cmds = gym_pid_episode
    model = actuated_model(x8)
    lo, hi = surface_limits(x8)
    rmax = x8.limits.surface_rate_max
    n = 80
    x, xa = ep.x[0].copy(), np.zeros(NA)
    worst = np.zeros(12 + NA)
    xs = ep.x[0].copy()
    xas = np.zeros(NA)
    for k in range(n):
        c = np.array(mix_commands(x8, cmds[k]), dtype=float)
        sol = solve_ivp(lambda t, z, c=c: np.asarray(model.f(z[:12], z[12:], c, np.zeros(6))).ravel(),
                        (0.0, 0.01), np.concatenate([x, xa]), method="DOP853", rtol=1e-10, atol=1e-10)  # fmt: skip
        z = sol.y[:, -1]
        x, xa = z[:12], z[12:].copy()
        xa[:3] = np.clip(xa[:3], lo, hi)
        xa[3] = min(max(xa[3], 0.0), 1.0)
        xa[4:] = np.clip(xa[4:], -rmax, rmax)
        xs, xas, _ = model.step(xs, xas, cmds[k], 0.01)
        worst = np.maximum(worst, np.abs(np.concatenate([xs - x, xas - xa])))
    assert worst[[X.PHI, X.THETA, X.PSI]].max() < 1e-4
    assert worst[[X.U, X.V, X.W]].max() < 2e-3
    assert worst[12:15].max() < 1e-4


def test_x8_flies_a_standard_scenario_through_the_harness(x8):
    """The closed-loop harness's plant carries the actuator states: the same step as ActuatedModel's."""
    from fwctl.sim.runner import fly

    res = fly(x8, "pid", "altitude-step", duration=15.0)
    tr = res.trajectory
    assert not tr.diverged
    assert abs(-tr.x[-1, X.PD] - (res.scenario.reference.base[0] + 20.0)) < 1.0  # the +20 m step, within 1 m
    model = actuated_model(x8)
    x, xa = tr.x[0].copy(), model.initial_state(tr.u_trim)
    for k in range(200):
        x, xa, u = model.step(x, xa, tr.u_cmd[k], 0.01)
        np.testing.assert_allclose(x, tr.x[k + 1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u, tr.u[k], rtol=1e-12, atol=1e-12)  # u[k]: the positions at the end of step k


def test_x8_file_pid_choices_fly_the_course_step_the_default_design_stalls_in():
    """x8.toml's [design.pid] (zeta_phi 2, zeta_theta 1.5: rate feedback the default design clamps to 0 on the
    X8's strong natural damping): the 90 deg course step, flown as the comparison flies it (one sample of
    computation delay), settles; with fwctl's default textbook design the same run stalled (airspeed 7.2 m/s at 13.2 s);
    since the anti-windup stops the integrators on the elevons' rate limits it no longer stalls but does not settle
    (airspeed down to 12.5 m/s, the throttle on its limit half of the final window).
    The file also sets the closed-loop method's roll crossover (servo_separation, e_phi_max: the Dutch-roll damping
    without a rudder)."""
    import dataclasses

    from fwctl.model.params import DesignChoices
    from fwctl.sim.runner import fly

    x8 = shipped_aircraft("x8")
    assert x8.design.for_controller("pid") == {"zeta_phi": 2.0, "zeta_theta": 1.5, "servo_separation": 2.70918,
                                               "e_phi_max": 0.17, "pm_inner": 1.13, "pm_cascade": 1.0123,
                                               "rolloff": 8.0, "W_i_phi": 15.0, "e_theta_max": 0.2618,
                                               "throttle_design": "altitude-loop", "phi_rate_max": 0.5,
                                               "pm_outer": 0.96, "wn_V": 0.6}  # fmt: skip
    res = fly(x8, "pid", "course-step", compute_delay=True)
    # since issue 22 the verdict saw its bank swinging +47 / -26 / +26 / -20 deg after the turn ("lightly damped");
    # the design robust on the perturbed aircraft, its bank command slewed at 0.5 rad/s, settles
    assert res.verdict.verdict == "settled", res.verdict.detail
    default = fly(dataclasses.replace(x8, design=DesignChoices(pid=(("method", "textbook"),))), "pid", "course-step",
                  compute_delay=True, duration=16.0)  # fmt: skip
    assert default.verdict.verdict not in ("settled", "lightly damped"), default.verdict.detail


def test_x8_nmpc_flies_without_a_rudder(x8):
    """The NMPC on a flying wing: its shooting problem keeps all four inputs (the dead rudder held at trim by its
    input weight) but tracks no sideslip, like the linear designs (``subsystem`` drops it). It used to fail to
    build (a 14-state terminal weight against the 13 of the augmented model without the sideslip integrator)."""
    from fwctl.model.state import Ctrl
    from fwctl.sim.runner import fly

    res = fly(x8, "nmpc", "course-step", compute_delay=True, duration=25.0)
    assert not res.trajectory.diverged
    assert res.verdict.verdict == "settled", res.verdict.detail
    tr = res.trajectory
    np.testing.assert_allclose(tr.u_cmd[:, Ctrl.RUDDER], tr.u_cmd[0, Ctrl.RUDDER], atol=1e-9)  # the rudder idles
