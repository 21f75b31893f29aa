"""Tests of the PID cascade autopilot (fwctl.design.pid): design algebra, gain signs, runtime contract and
closed-loop behaviour on the nonlinear 6-DOF model of both aircraft.

The closed loop is a minimal fixed-step loop written here (the shared harness is not used yet): RK4 plant
``Model(ac).step(x, u, 0.01)`` with the inputs clipped to the actuator limits (no rate limits), the
observation built from the true state with no wind, and the controller at 100 Hz.

Sign conventions checked against the model (fwctl/model/state.py), and where the code departs from seed 000
section 8 (docs/seed-notes.md sections 2.8 and 6.4):

* roll: the seed's ``delta_a = kp E - kd D`` (D the difference of the error) is positive rate feedback for
  a constant command, because D = -phi_dot. The controller uses Beard & McLain's ``kp E - kd phi_dot``
  (= kp E + kd D). kp_phi takes the sign of a_phi2: positive for the Aerosonde; NEGATIVE for the Cessna,
  whose data file has Cl_delta_a = -0.178, i.e. positive aileron rolls it LEFT, contrary to the
  state.py convention (reported to the integrator; the design follows the data).
* sideslip: positive rudder gives a positive side force and a negative yawing moment, both raising beta,
  so a_beta2 > 0 and the stabilizing law is ``delta_r = +kp E + ki I`` with kp, ki > 0, not the seed's
  ``-kp E - ki I`` (which equals Beard & McLain's ``-kp beta - ki int(beta)`` only for beta_c = 0 and
  gains of the opposite convention).
* pitch: positive elevator is nose down (a_theta3 < 0), so kp_theta, kd_theta < 0 and the seed's
  ``delta_e = kp E + kd D`` is kept (D = -theta_dot).
"""

from __future__ import annotations

import copy
import math
import timeit
from dataclasses import replace

import control
import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.pid import PIDController
from fwctl.design.pid_design import (
    PIDDesign,
    PIDDesignError,
    PIDGains,
    design_pid,
    predicted_response,
)
from fwctl.design.protocol import NREF, Controller, Ref
from fwctl.model.dynamics import Model
from fwctl.model.frames import rotation_body_to_ned
from fwctl.model.state import NOBS, NU, Obs
from fwctl.model.transfer import body_lateral_derivatives, tf_coefficients
from fwctl.model.trim import trim

DT = 0.01  # [s] controller and plant step
TRIMS = {"aerosonde": (25.0, 100.0), "cessna172": (62.3866, 1524.0)}  # (Va [m/s], altitude [m])
# The design algebra and the closed-loop checks here are those of the textbook successive loop closure (the seeds'
# formulas, ``method = "textbook"``); the default closed-loop design is tested in tests/test_pid_closed_loop.py.
DEFAULT = PIDDesign(method="textbook")
SIDESLIP = PIDDesign(rudder="sideslip", method="textbook")
AIRSPEED_STEP = {"aerosonde": 5.0, "cessna172": 10.0}  # [m/s]


@pytest.fixture(scope="module", params=sorted(TRIMS))
def plant(request):
    name = request.param
    ac = shipped_aircraft(name)
    Va, h = TRIMS[name]
    tp = trim(ac, Va, altitude=h)
    return name, ac, tp, Model(ac)


def observe(x: np.ndarray) -> np.ndarray:
    """Obs vector from the true state with no wind: air data from (u, v, w), course from the NED velocity."""
    u, v, w = x[3], x[4], x[5]
    Va = math.sqrt(u * u + v * v + w * w)
    R = np.array(rotation_body_to_ned(x[6], x[7], x[8]), dtype=float)
    vn, ve, _ = R @ x[3:6]
    return np.concatenate([x, [Va, math.atan2(w, u), math.asin(v / Va), math.atan2(ve, vn)]])


def simulate(plant, ref, T, design=DEFAULT, attitude=None):
    """Closed loop for T [s]; ``ref(t)`` gives the Ref vector, ``attitude(t)`` (phi_c, theta_c) bypasses the
    course and altitude loops. Returns t (n+1,), Y (n+1, NOBS), U (n, NU) and the controller."""
    _, ac, tp, model = plant
    ctrl = PIDController(ac, tp, design_pid(ac, tp, design), DT)
    lo, hi = ac.limits.u_min, ac.limits.u_max
    n = int(round(T / DT))
    Y, U = np.empty((n + 1, NOBS)), np.empty((n, NU))
    x = tp.x.copy()
    Y[0] = observe(x)
    for k in range(n):
        t = k * DT
        if attitude is None:
            u = ctrl.step(t, Y[k], ref(t))
        else:
            u = ctrl.step_attitude(t, Y[k], *attitude(t), ref(t))
        U[k] = np.clip(u, lo, hi)
        x = model.step(x, U[k], DT)
        Y[k + 1] = observe(x)
    return np.arange(n + 1) * DT, Y, U, ctrl


def trim_ref(tp, **kw):
    r = np.array([tp.altitude, 0.0, tp.Va, 0.0])
    for k, v in kw.items():
        r[Ref[k.upper()]] = v
    return lambda t: r


def settling_time(t, y, target, band):
    """Last time |y - target| > band [s] (0 if never)."""
    out = np.nonzero(np.abs(y - target) > band)[0]
    return float(t[out[-1]]) if out.size else 0.0


def rise_time(t, y, y0, yf):
    """10-90 % rise time [s] from y0 to yf (first crossings)."""
    yn = np.maximum.accumulate((y - y0) / (yf - y0))
    return float(np.interp(0.9, yn, t) - np.interp(0.1, yn, t))


# -- design ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kw",
    [{"zeta_phi": 0.0}, {"zeta_h": 2.5}, {"W_chi": 1.0}, {"W_h": math.inf}, {"e_phi_max": -0.1},
     {"h_hold": 0.0}, {"wn_V": math.nan}, {"rudder": "aileron"}, {"phi_rate_max": 0.0}],
)  # fmt: skip
def test_design_rejects_bad_settings(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        PIDDesign(**kw)


def test_design_algebra(plant):
    # The design formulas of Beard & McLain ch. 6 hold exactly (1e-12: algebra only).
    _, ac, tp, _ = plant
    d = DEFAULT
    g = design_pid(ac, tp, d)
    k = tf_coefficients(ac, tp)
    assert g.tf == k
    np.testing.assert_allclose(g.kp_phi * k.a_phi2, g.wn_phi**2, rtol=1e-12)
    np.testing.assert_allclose(abs(g.kp_phi), (ac.limits.delta_a_max - abs(tp.u[1])) / d.e_phi_max, rtol=1e-12)
    np.testing.assert_allclose(g.wn_chi, g.wn_phi / d.W_chi, rtol=1e-12)
    np.testing.assert_allclose(g.kp_chi, 2 * d.zeta_chi * g.wn_chi * k.Va / k.g, rtol=1e-12)
    np.testing.assert_allclose(g.ki_chi, g.wn_chi**2 * k.Va / k.g, rtol=1e-12)
    np.testing.assert_allclose(k.a_theta2 + g.kp_theta * k.a_theta3, g.wn_theta**2, rtol=1e-12)
    np.testing.assert_allclose(g.K_theta_DC, g.kp_theta * k.a_theta3 / g.wn_theta**2, rtol=1e-12)
    np.testing.assert_allclose(g.kp_h * g.K_theta_DC * k.Va, 2 * d.zeta_h * g.wn_theta / d.W_h, rtol=1e-12)
    np.testing.assert_allclose(g.ki_V * k.a_V2, d.wn_V**2, rtol=1e-12)
    pr = predicted_response(g)
    # Pitch: kd_theta is not clamped for these trims, so the closed loop has exactly the designed damping.
    assert pr["pitch"].zeta == pytest.approx(d.zeta_theta, rel=1e-12)
    assert pr["pitch"].wn == pytest.approx(g.wn_theta, rel=1e-12)
    # Roll: both aircraft have a_phi1 > 2 zeta wn_phi, so kd_phi is clamped to 0 and the realized damping
    # a_phi1 / (2 wn_phi) exceeds the request; the prediction reports the gains actually used.
    assert g.kd_phi == 0.0
    assert pr["roll"].zeta == pytest.approx(k.a_phi1 / (2 * g.wn_phi), rel=1e-12) and pr["roll"].zeta > d.zeta_phi
    for name, resp in pr.items():
        assert all(p.real < 0 for p in resp.poles), name
        assert resp.dc_gain == pytest.approx(g.K_theta_DC if name == "pitch" else 1.0, rel=1e-9), name
        assert 0 < resp.rise_time < 20, name
    # With the zero-cancelling prefilters the outer loops are plain 2nd-order responses; their rise times
    # agree with python-control's step_info of wn^2 / (s^2 + 2 zeta wn s + wn^2) (1 %: its time grid).
    for name, wn, zeta in (("altitude", g.wn_h, d.zeta_h), ("pitch", g.wn_theta, d.zeta_theta)):
        info = control.step_info(control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2]), T=np.linspace(0, 30 / wn, 30001))
        assert pr[name].rise_time == pytest.approx(info["RiseTime"], rel=0.01), name
        assert pr[name].overshoot == pytest.approx(info["Overshoot"] / 100, abs=1e-3), name


def test_gain_signs(plant):
    name, ac, tp, _ = plant
    g = design_pid(ac, tp, SIDESLIP)
    k = g.tf
    # Every gain carries the sign of its plant coefficient (see the module docstring for the Cessna aileron).
    assert np.sign(g.kp_phi) == np.sign(k.a_phi2) == (1 if name == "aerosonde" else -1)
    assert np.sign(g.ki_phi) == np.sign(k.a_phi2)
    assert k.a_beta2 > 0 and g.kp_beta > 0 and g.ki_beta > 0  # +rudder -> +beta
    # The interconnect cancels the aileron's yawing moment: Cn_delta_a delta_a + Cn_delta_r k_ari delta_a = 0
    # (both aircraft have Cn_delta_a, Cn_delta_r < 0, so k_ari < 0; 1e-12: algebra).
    lat = body_lateral_derivatives(ac, tp.alpha)
    assert g.k_ari < 0 and lat["Cn_delta_a"] + lat["Cn_delta_r"] * g.k_ari == pytest.approx(0.0, abs=1e-12)
    assert k.a_theta3 < 0 and g.kp_theta < 0 and g.kd_theta < 0  # +elevator -> nose down
    assert g.kp_chi > 0 and g.ki_chi > 0  # right bank turns right
    assert g.kp_h > 0 and g.ki_h > 0  # below the command -> pitch up
    assert g.kp_V2 < 0 and g.ki_V2 < 0  # too slow -> pitch down
    assert g.kp_V > 0 and g.ki_V > 0  # too slow -> more throttle
    assert 0 < g.K_theta_DC < 1
    yd = design_pid(ac, tp, DEFAULT)  # the default rudder loop is the yaw damper
    g = design_pid(ac, tp, SIDESLIP)
    # Positive rudder yaws the nose left, so the damper feeds +r to +rudder, and it damps the Dutch roll
    # beyond the open-loop value (linear lateral model; the 0.5 target is reached for both aircraft).
    assert yd.k_r > 0
    zeta_open = -g.dutch_roll[0].real / abs(g.dutch_roll[0])
    zeta_yd = -yd.dutch_roll[0].real / abs(yd.dutch_roll[0])
    assert zeta_open < 0.3 and zeta_yd >= 0.5


def test_design_rejects_uncontrollable_trim(plant):
    _, ac, tp, _ = plant
    no_aileron = replace(ac, aero=replace(ac.aero, Cl_delta_a=0.0, Cn_delta_a=0.0))
    with pytest.raises(PIDDesignError, match="a_phi2"):
        design_pid(no_aileron, tp)


# -- runtime contract --------------------------------------------------------------------------------------


def test_controller_contract(plant):
    _, ac, tp, _ = plant
    ctrl = PIDController(ac, tp, design_pid(ac, tp))
    assert isinstance(ctrl, Controller) and ctrl.name == "pid" and ctrl.dt == DT
    assert isinstance(ctrl.gains, PIDGains)
    y = observe(tp.x)
    # The trim course is not exactly 0: the Aerosonde trims with a small bank (propeller torque), which
    # turns its velocity by ~1e-5 rad; the trim reference is the trim's own course.
    ref = np.array([tp.altitude, y[Obs.CHI], tp.Va, 0.0])
    assert len(ref) == NREF
    # At trim with the trim reference every error and Euler rate is zero: the output is the trim input
    # (1e-9: the trim's p, q, r and the observation's round-off are ~1e-12).
    u = ctrl.step(0.0, y, ref)
    assert u.shape == (NU,)
    np.testing.assert_allclose(u, tp.u, atol=1e-9)
    # The returned array is a copy.
    u[:] = 0
    np.testing.assert_allclose(ctrl.step(DT, y, ref), tp.u, atol=1e-9)
    # Non-finite input raises before any state is touched.
    with pytest.raises(ValueError, match="observation contains NaN"):
        ctrl.step(0.0, np.where(np.arange(NOBS) == Obs.VA, np.nan, y), ref)
    with pytest.raises(ValueError, match="reference contains NaN"):
        ctrl.step(0.0, y, np.array([np.inf, 0.0, tp.Va, 0.0]))
    with pytest.raises(ValueError, match="16 elements"):
        ctrl.step(0.0, y[:12], ref)
    with pytest.raises(ValueError, match="dt"):
        PIDController(ac, tp, design_pid(ac, tp), dt=0.0)
    st = ctrl.stats()
    assert st["steps"] == 2 and st["zone"] == "hold" and st["zone_hold"] == 1.0
    np.testing.assert_allclose(ctrl.step(2 * DT, y, ref), tp.u, atol=1e-9)


def test_course_error_wraps_the_short_way(plant):
    _, ac, tp, _ = plant
    g = design_pid(ac, tp)
    ctrl = PIDController(ac, tp, g)
    y = observe(tp.x)
    y[Obs.CHI] = math.radians(-179.0)
    # From -179 deg to +179 deg the short way is 2 deg to the LEFT: negative bank, so aileron of sign
    # -sign(kp_phi) relative to trim.
    u = ctrl.step(0.0, y, np.array([tp.altitude, math.radians(179.0), tp.Va, 0.0]))
    assert np.sign(u[1] - tp.u[1]) == -np.sign(g.kp_phi)
    assert ctrl.state.phi_c < 0


def test_reset_reproduces_run(plant):
    _, ac, tp, _ = plant
    ctrl = PIDController(ac, tp, design_pid(ac, tp))
    y = observe(tp.x)
    ref = np.array([tp.altitude + 30.0, 1.0, tp.Va + 2.0, 0.0])
    first = [ctrl.step(k * DT, y, ref) for k in range(50)]
    ctrl.reset()
    again = [ctrl.step(k * DT, y, ref) for k in range(50)]
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_deepcopy_snapshots_state(plant):
    # All mutable state lives in one private dataclass: a deepcopy mid-run continues identically.
    _, ac, tp, _ = plant
    ctrl = PIDController(ac, tp, design_pid(ac, tp))
    y = observe(tp.x)
    ref = np.array([tp.altitude + 40.0, -2.0, tp.Va - 1.0, 0.0])
    for k in range(30):
        ctrl.step(k * DT, y, ref)
    snap = copy.deepcopy(ctrl)
    a = [ctrl.step(k * DT, y, ref) for k in range(30, 60)]
    b = [snap.step(k * DT, y, ref) for k in range(30, 60)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    assert snap.stats() == ctrl.stats()


@pytest.mark.perf
def test_step_cost_ratio(plant):
    # Gate on a ratio measured in the same run: one controller step against one np.clip of the 4 inputs
    # (the cheapest numpy call a harness makes per step). Measured: 3.5 us per step, ratio ~2.5 on the
    # shared 2-core machine; the gate of 6 leaves room for noise and still catches a numpy-heavy rewrite.
    _, ac, tp, _ = plant
    ctrl = PIDController(ac, tp, design_pid(ac, tp))
    y, ref = observe(tp.x), np.array([tp.altitude + 5.0, 0.3, tp.Va + 1.0, 0.0])
    lo, hi, u = ac.limits.u_min, ac.limits.u_max, np.zeros(4)
    n = 5000
    t_pid = min(timeit.repeat(lambda: ctrl.step(0.0, y, ref), number=n, repeat=5))
    t_clip = min(timeit.repeat(lambda: np.clip(u, lo, hi), number=n, repeat=5))
    assert t_pid / t_clip < 6.0


# -- closed loop on the nonlinear model --------------------------------------------------------------------


def test_altitude_step(plant):
    # +20 m stays inside the hold zone (h_hold = 25 m): altitude with pitch, airspeed with throttle.
    # Measured: Aerosonde overshoot 0.45 m (2.3 %), 2 % band from 13.0 s, airspeed within 22.5-26.1 m/s;
    # Cessna overshoot < 0.01 m, 2 % band from 7.4 s, airspeed within 60.9-62.5 m/s.
    _, ac, tp, _ = plant
    h_c = tp.altitude + 20.0
    t, Y, _, ctrl = simulate(plant, trim_ref(tp, altitude=h_c), 40.0)
    h = -Y[:, Obs.PD]
    assert h.max() - h_c < 0.10 * 20.0
    assert settling_time(t, h, h_c, 0.02 * 20.0) < 20.0
    assert np.abs(Y[:, Obs.VA] - tp.Va).max() < 0.15 * tp.Va  # the throttle loop holds the speed meanwhile
    assert ctrl.stats()["zone_hold"] == 1.0


def test_course_step_with_sideslip_hold(plant):
    # +90 deg course change with the seed's sideslip hold on the rudder (calm air). Measured: Aerosonde
    # course overshoot 3.0 deg, 2 % band from 5.5 s, max bank 45.35 deg (limit 45), max |beta| 1.04 deg;
    # Cessna overshoot 0.4 deg, 2 % band from 17.5 s, max bank 30.40 deg (limit 30), max |beta| 1.02 deg.
    name, ac, tp, _ = plant
    chi_c = math.pi / 2
    t, Y, _, ctrl = simulate(plant, trim_ref(tp, course=chi_c), 30.0, design=SIDESLIP)
    chi, phi, beta = Y[:, Obs.CHI], Y[:, Obs.PHI], Y[:, Obs.BETA]
    assert settling_time(t, chi, chi_c, 0.02 * chi_c) < 25.0
    assert chi.max() - chi_c < math.radians(5.0)
    # The bank command is limited to phi_max; the aircraft's bank exceeds it only by the roll loop's
    # transient under sideslip coupling, allowed 1 deg here.
    assert np.abs(phi).max() < ac.limits.phi_max + math.radians(1.0)
    assert ctrl.stats()["sat_phi_c"] > 0.05  # the turn was flown at the bank limit (a saturating command)
    # Sideslip: a transient at roll-in and roll-out, near zero in the rest of the turn (from one predicted
    # sideslip rise time + 1 s after the roll-in: Aerosonde 3.0 s, Cessna 7.3 s). Measured there: 0.12 deg
    # (Aerosonde), 0.01 deg (Cessna).
    assert np.abs(beta).max() < math.radians(2.0)
    t_ss = predicted_response(ctrl.gains)["sideslip"].rise_time + 1.0
    turning = (t > t_ss) & (np.abs(chi - chi_c) > math.radians(20.0))
    assert turning.sum() > 50 and np.abs(beta[turning]).max() < math.radians(0.5)
    assert np.abs(-Y[:, Obs.PD] - tp.altitude).max() < 2.0  # altitude held through the turn


def test_course_step(plant):
    # Default rudder loop (yaw damper + aileron-rudder interconnect); without sideslip feedback beta is
    # larger than with the sideslip hold. Measured: course overshoot 3.2 / 0.5 deg, 2 % band from 5.8 /
    # 17.6 s (Aerosonde / Cessna); max |beta| 3.0 / 3.1 deg; max bank 45.10 / 30.26 deg (limits 45 / 30).
    # Without the interconnect the Cessna's roll-in yaw (Cn_delta_a = -0.053) takes it to 31.8 deg.
    _, ac, tp, _ = plant
    chi_c = math.pi / 2
    t, Y, _, _ = simulate(plant, trim_ref(tp, course=chi_c), 30.0)
    assert settling_time(t, Y[:, Obs.CHI], chi_c, 0.02 * chi_c) < 25.0
    assert Y[:, Obs.CHI].max() - chi_c < math.radians(6.0)
    # The bank command is limited to phi_max; the aircraft's bank exceeds it only by the roll loop's
    # transient under sideslip coupling, allowed 1 deg here.
    assert np.abs(Y[:, Obs.PHI]).max() < ac.limits.phi_max + math.radians(1.0)
    assert np.abs(Y[:, Obs.BETA]).max() < math.radians(5.0)


def test_airspeed_step(plant):
    # Aerosonde +5 m/s: 2 % band (of the step) from 9.9 s, no overshoot. Cessna +10 m/s: the new trim
    # needs 99.4 % throttle, so the throttle saturates (62 % of 120 s) and the approach is set by the drag
    # (time constant ~20 s): 2 % band from 70.9 s. A saturating command, so this also checks that the
    # throttle integrator does not wind up: overshoot 0.000 m/s for both.
    name, ac, tp, _ = plant
    dV = AIRSPEED_STEP[name]
    T = 30.0 if name == "aerosonde" else 120.0
    t, Y, _, _ = simulate(plant, trim_ref(tp, airspeed=tp.Va + dV), T)
    Va = Y[:, Obs.VA]
    assert settling_time(t, Va, tp.Va + dV, 0.02 * dV) < T - 10.0
    assert Va.max() - (tp.Va + dV) < 0.05 * dV
    assert np.abs(-Y[:, Obs.PD] - tp.altitude).max() < 2.0


def test_inner_loop_rise_times(plant):
    # Small attitude steps through step_attitude (course and altitude loops bypassed). The predicted 10-90 %
    # rise times are those of the 2nd-order designs; pitch rises to the predicted DC gain K_theta_DC of its
    # proportional loop (the aircraft later keeps rising as the flight path bends, beyond that model).
    # Measured: roll 0.185 s vs 0.224 s predicted (Aerosonde), 0.347 vs 0.358 s (Cessna);
    # pitch 0.152 vs 0.167 s (Aerosonde), 0.186 vs 0.204 s (Cessna). Tolerance 30 % (brief): the
    # reduced-order models neglect the sideslip and airspeed couplings.
    _, ac, tp, _ = plant
    g = design_pid(ac, tp, DEFAULT)
    pr = predicted_response(g)
    step = math.radians(5.0)
    ref = trim_ref(tp)
    t, Y, _, _ = simulate(plant, ref, 2.0, attitude=lambda t: (tp.phi + step, tp.theta))
    assert rise_time(t, Y[:, Obs.PHI], tp.phi, tp.phi + step) == pytest.approx(pr["roll"].rise_time, rel=0.3)
    t, Y, _, _ = simulate(plant, ref, 2.0, attitude=lambda t: (tp.phi, tp.theta + step))
    th_final = tp.theta + g.K_theta_DC * step
    assert rise_time(t, Y[:, Obs.THETA], tp.theta, th_final) == pytest.approx(pr["pitch"].rise_time, rel=0.3)


@pytest.mark.parametrize("dh", [100.0, -100.0])
def test_altitude_state_machine_anti_windup(plant, dh):
    # A 100 m change crosses the climb (descend) zone: full (idle) throttle, airspeed with pitch, then the
    # bumpless switch to the hold zone. The throttle sits at its limit for a long stretch, a saturating
    # command whose integrators must not wind up. Measured: Aerosonde overshoot 0.24 m / 0.21 m, 2 % band
    # from 16.6 s / 14.6 s; Cessna overshoot < 0.01 m, 2 % band from 30.4 s / 17.5 s.
    _, ac, tp, _ = plant
    h_c = tp.altitude + dh
    t, Y, _, ctrl = simulate(plant, trim_ref(tp, altitude=h_c), 45.0)
    h = -Y[:, Obs.PD]
    st = ctrl.stats()
    assert st["zone_climb" if dh > 0 else "zone_descend"] > 0.1 and st["zone_changes"] == 1 + 1
    assert st["zone"] == "hold" and st["sat_delta_t"] > 0.1
    overshoot = float(np.max(np.sign(dh) * (h - h_c)))  # [m] past the command, in the direction of travel
    assert overshoot < 0.03 * abs(dh)
    assert settling_time(t, h, h_c, 0.02 * abs(dh)) < 40.0
    assert Y[:, Obs.VA].min() > ac.limits.Va_min  # airspeed with pitch protects the speed while climbing


def test_gust_rejection_through_harness(plant):
    # The shared harness (actuator rate limits, moderate Dryden turbulence, seed 0). Measured with the
    # default yaw damper: max bank 6.6 deg (Aerosonde) / 2.0 deg (Cessna), max |beta| 4.1 / 3.9 deg, max
    # altitude error 1.4 / 5.3 m. With the sideslip hold instead, the gusty beta drives the rate-limited
    # rudder: the Aerosonde banks to 56 deg with beta 37 deg (and without the interconnect the Cessna
    # stalls at 12.9 s), which is why the yaw damper is the default.
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import standard_scenario

    _, ac, _, _ = plant
    sc = standard_scenario("gust-rejection", ac)
    tr = run(sc, PIDController(ac, sc.trim, design_pid(ac, sc.trim), DT))
    assert not tr.diverged
    assert np.abs(tr.x[:, Obs.PHI]).max() < math.radians(12.0)
    assert np.abs(tr.y[:, Obs.BETA]).max() < math.radians(8.0)
    assert np.abs(-tr.x[:, Obs.PD] - tr.ref[:, Ref.ALTITUDE]).max() < 8.0


def test_the_design_in_a_steady_wind_is_the_still_air_design():
    """A steady wind leaves the air-relative dynamics unchanged, so the gains designed at a trim in a 4 m/s
    crosswind equal those at the still-air trim (the crosswind's lateral sub-model once merged spiral and heading
    into a slow oscillatory pair and put the yaw damper at its sweep limit, k_r = 10 instead of 0.11)."""
    ac = shipped_aircraft("aerosonde")
    still = design_pid(ac, trim(ac, 25.0))
    for w in ((0.0, 4.0, 0.0), (3.0, 5.0, 0.0), (0.0, -4.0, 0.0)):
        windy = design_pid(ac, trim(ac, 25.0, wind=w, course=0.0))
        assert windy.k_r == pytest.approx(still.k_r, rel=1e-6), w
        assert windy.kp_phi == pytest.approx(still.kp_phi, rel=1e-6)
        assert windy.kp_h == pytest.approx(still.kp_h, rel=1e-6)


@pytest.mark.parametrize("heading_deg", [0, 90, 180, 270])
def test_no_actuator_chatters_in_a_10_mps_steady_wind(heading_deg):
    """Constant references in a 10 m/s steady wind from four directions, 20 s, calm air: no actuator sits on its
    rate limit more than 5 % of the run (the rudder once chattered at two samples' period, 96 % of the time)."""
    from fwctl.sim.runner import fly

    ac = shipped_aircraft("aerosonde")
    a = math.radians(heading_deg)
    w = (10.0 * math.cos(a), 10.0 * math.sin(a), 0.0)
    f = fly(ac, "pid", "gust-rejection", wind="none", steady_wind=w, duration=20.0)
    sat = f.summary()["metrics"]["saturation"]
    worst = max(v["rate"] for k, v in sat.items() if k != "total")
    assert worst <= 0.05, (w, {k: v["rate"] for k, v in sat.items()})
