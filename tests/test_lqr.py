"""LQR design and runtime on the seed 001 Cessna 172 linear model (docs/seed-notes.md section 3.7)."""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from conftest import trim_ref

from fwctl.design.envelope import envelope
from fwctl.design.linear_common import (
    ActuatorLimits,
    BrysonWeights,
    ErrorLimits,
    LinearPlant,
    LinearSimulator,
    augment,
    c2d_zoh,
    conditional_integrate,
    ignorable_states,
    load_seed001_plant,
    state_deviation,
    subsystem,
    tracking_errors,
    wrap_pi,
)
from fwctl.design.lqr import LQRController, design_lqr
from fwctl.design.protocol import NREF, Controller, Ref
from fwctl.model.params import load_aircraft
from fwctl.model.state import NOBS, NX, Ctrl, Obs, X

TABLE = Path(__file__).parent / "reference" / "cessna172_seed001_AB.toml"
DT = 0.05
ENV = envelope(load_aircraft("cessna172"))  # the seed table is the Cessna 172: its file's limits


@pytest.fixture(scope="module")
def cessna() -> LinearPlant:
    return load_seed001_plant(TABLE)



def run(ctrl, sim: LinearSimulator, ref: np.ndarray, steps: int):
    ys, us = [], []
    for k in range(steps):
        y = sim.observe()
        u = ctrl.step(k * ctrl.dt, y, ref)
        sim.step(u)
        ys.append(y)
        us.append(u)
    return np.array(ys), np.array(us)


def test_seed_table_is_permuted_to_fwctl_layout(cessna):
    # exact transcription of the printed entries (eq 138), tolerance 1e-12 (pure data movement)
    A, B = cessna.A, cessna.B
    expected = {(X.PD, X.W): 1.0, (X.PD, X.THETA): -62.39, (X.PE, X.PSI): 62.39, (X.U, X.THETA): -9.807,
                (X.V, X.R): -61.8, (X.W, X.Q): 60.9, (X.Q, X.W): -0.2494, (X.P, X.P): -11.57,
                (X.THETA, X.Q): 1.0, (X.PSI, X.R): 1.0}
    for (i, j), v in expected.items():
        assert A[i, j] == pytest.approx(v, abs=1e-12)
    assert B[X.Q, Ctrl.ELEVATOR] == pytest.approx(-33.99, abs=1e-12)  # positive elevator: nose down
    assert B[X.V, Ctrl.RUDDER] == pytest.approx(5.953, abs=1e-12)  # positive rudder: +side force
    assert B[X.R, Ctrl.RUDDER] < 0.0  # ... and a negative yawing moment
    assert B[X.U, Ctrl.THROTTLE] > 0.0
    assert cessna.x0[X.PD] == -1524.0 and cessna.x0[X.U] == pytest.approx(62.3866)
    assert ignorable_states(cessna) == (int(X.PN), int(X.PE))


def test_c2d_zoh_matches_python_control(cessna):
    # the same exact ZOH computed two ways; 1e-10 covers expm round-off
    Ad, Bd = c2d_zoh(cessna.A, cessna.B, DT)
    sysd = control.c2d(control.ss(cessna.A, cessna.B, np.eye(NX), 0), DT, method="zoh")
    np.testing.assert_allclose(Ad, sysd.A, atol=1e-10)
    np.testing.assert_allclose(Bd, sysd.B, atol=1e-10)


@pytest.mark.parametrize("structure", ["split", "full"])
@pytest.mark.parametrize("dt", [0.02, 0.05])
def test_closed_loop_poles_inside_unit_circle(cessna, structure, dt):
    g = design_lqr(cessna, dt, envelope=ENV, structure=structure)
    poles = g.closed_loop_poles()
    assert np.all(np.abs(poles) < 1.0 - 1e-6)
    # the augmented model has the integrators: nz = nx + nt per block
    assert sum(b.nz for b in g.blocks) == poles.size


def test_riccati_gain_matches_scipy(cessna):
    # control.dlqr vs scipy's DARE on the same augmented lon model; 1e-8 relative covers the solvers' round-off
    import scipy.linalg

    aug = augment(cessna, DT, subsystem(cessna, "lon"), BrysonWeights.for_airspeed(62.3866))
    P = scipy.linalg.solve_discrete_are(aug.Ad, aug.Bd, aug.Q, aug.R)
    K = np.linalg.solve(aug.R + aug.Bd.T @ P @ aug.Bd, aug.Bd.T @ P @ aug.Ad)
    np.testing.assert_allclose(aug.K, K, rtol=1e-8, atol=1e-10)


def test_altitude_and_airspeed_steps_track_without_offset(cessna):
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 15.0
    ref[Ref.AIRSPEED] += 2.0
    ys, us = run(ctrl, sim, ref, int(120.0 / DT))
    # sign checks in the first second: nose-up elevator (negative), more throttle, the aircraft pitches up
    first = slice(0, int(1.0 / DT))
    assert us[first, Ctrl.ELEVATOR].min() < cessna.u0[Ctrl.ELEVATOR]
    assert us[first, Ctrl.THROTTLE].max() > cessna.u0[Ctrl.THROTTLE]
    assert ys[first, Obs.THETA].max() > 0.0
    # integral action: zero steady-state error. The slowest closed-loop pole is ~0.995 per step
    # (tau ~ 10 s), so after 120 s the residual of a 15 m / 2 m/s step is well below 1 cm / 1 cm/s.
    assert -ys[-1, Obs.PD] == pytest.approx(ref[Ref.ALTITUDE], abs=0.01)
    assert ys[-1, Obs.VA] == pytest.approx(ref[Ref.AIRSPEED], abs=0.01)
    assert np.all(us >= np.array(ENV.actuators.u_min) - 1e-12)
    assert np.all(us <= np.array(ENV.actuators.u_max) + 1e-12)


def test_course_step_banks_into_the_turn_and_settles(cessna):
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    ref = trim_ref(sim)
    ref[Ref.COURSE] = wrap_pi(ref[Ref.COURSE] + math.radians(20.0))
    ys, _ = run(ctrl, sim, ref, int(90.0 / DT))
    assert ys[: int(3.0 / DT), Obs.PHI].max() > math.radians(5.0)  # right turn: right bank
    assert ys[-1, Obs.CHI] == pytest.approx(ref[Ref.COURSE], abs=1e-3)  # rad; same slow-pole argument
    assert ys[-1, Obs.BETA] == pytest.approx(0.0, abs=1e-4)


def test_offset_free_under_constant_disturbance_and_airspeed_bias(cessna):
    # a constant force disturbance (e.g. a model error in drag) and a constant airspeed offset of the
    # measurement (steady headwind component) must not leave a steady-state tracking error
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    ref = trim_ref(sim)
    d = np.zeros(NX)
    d[X.U], d[X.W] = -0.05 * DT, 0.05 * DT  # [m/s per step]
    for k in range(int(150.0 / DT)):
        y = sim.observe()
        y[Obs.VA] += 1.5
        u = ctrl.step(k * DT, y, ref)
        sim.step(u)
        sim.dx = sim.dx + d
    y = sim.observe()
    assert -y[Obs.PD] == pytest.approx(ref[Ref.ALTITUDE], abs=0.02)
    assert y[Obs.VA] + 1.5 == pytest.approx(ref[Ref.AIRSPEED], abs=0.02)


def test_course_error_is_wrapped():
    y = np.zeros(NOBS)
    y[Obs.CHI] = math.radians(-179.0)
    ref = np.zeros(NREF)
    ref[Ref.COURSE] = math.radians(179.0)
    e = tracking_errors(y, ref, ("course",))
    assert e[0] == pytest.approx(math.radians(2.0), abs=1e-12)
    dx = state_deviation(np.r_[np.zeros(6), 0.0, 0.0, math.radians(181.0), np.zeros(3)], np.zeros(NX))
    assert dx[X.PSI] == pytest.approx(math.radians(-179.0), abs=1e-12)
    assert wrap_pi(math.pi) == pytest.approx(math.pi) and wrap_pi(-math.pi) == pytest.approx(math.pi)


def test_conditional_integration_blocks_only_windup():
    Ki = np.array([[2.0, 0.0], [0.0, -1.0]])
    xi = np.zeros(2)
    e = np.array([1.0, 1.0])
    # input 0 at its lower limit: du0 = -2 * dxi0 < 0 pushes further down -> frozen; integrator 1 free
    out = conditional_integrate(xi, e, 0.1, Ki, np.array([-1.0, 0.0]))
    np.testing.assert_allclose(out, [0.0, 0.1], atol=1e-15)
    # same input at its upper limit: integrating moves it back -> allowed
    out = conditional_integrate(xi, e, 0.1, Ki, np.array([1.0, 0.0]))
    np.testing.assert_allclose(out, [0.1, 0.1], atol=1e-15)


def _climb(cessna, dh: float, steps: int):
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += dh
    ys, us = run(ctrl, sim, ref, steps)
    return ctrl, ref, ys, us


def test_antiwindup_prevents_integrator_windup_in_a_saturating_climb(cessna, monkeypatch):
    # a 150 m step saturates the throttle for ~20 s. With conditional integration the loop settles
    # (the remaining ~60 m overshoot is the zoom climb of the proportional part, trading ~15 m/s of
    # airspeed, which happens in the first 3 s); with plain integration it winds up and diverges by
    # kilometres (measured 12.8 km). Bounds: settled within 1 cm after 150 s, and the windup case
    # overshoots at least 10x more.
    ctrl, ref, ys, us = _climb(cessna, 150.0, int(150.0 / DT))
    assert ctrl.stats()["saturated_steps"] > int(5.0 / DT)
    over_aw = (-ys[:, Obs.PD]).max() - ref[Ref.ALTITUDE]
    assert -ys[-1, Obs.PD] == pytest.approx(ref[Ref.ALTITUDE], abs=0.01)
    rate = np.abs(np.diff(np.vstack([cessna.u0, us]), axis=0)) / DT
    assert np.all(rate <= np.array(ENV.actuators.rate_max) + 1e-9)

    import fwctl.design.lqr as lqr_mod

    monkeypatch.setattr(lqr_mod, "conditional_integrate", lambda xi, e, dt, Ki, sign: xi + dt * e)
    _, _, ys_w, _ = _climb(cessna, 150.0, int(150.0 / DT))
    over_windup = (-ys_w[:, Obs.PD]).max() - ref[Ref.ALTITUDE]
    assert over_windup > 10.0 * over_aw


def test_controller_protocol_and_reset(cessna):
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    assert isinstance(ctrl, Controller) and ctrl.name == "lqr" and ctrl.dt == DT
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 10.0
    u_first = ctrl.step(0.0, sim.observe(), ref)
    run(ctrl, sim, ref, 20)
    ctrl.reset()
    assert all(np.all(x == 0.0) for x in ctrl.integrators)
    sim.reset()
    np.testing.assert_allclose(ctrl.step(0.0, sim.observe(), ref), u_first, atol=1e-14)
    # at trim with a trim reference the output is the trim input (1e-12: pure algebra)
    ctrl.reset()
    np.testing.assert_allclose(ctrl.step(0.0, sim.observe(), trim_ref(sim)), cessna.u0, atol=1e-12)


def test_bad_inputs_raise(cessna):
    with pytest.raises(ValueError):
        design_lqr(cessna, 0.0, envelope=ENV)
    with pytest.raises(ValueError):
        design_lqr(cessna, DT, envelope=ENV, structure="diagonal")
    with pytest.raises(ValueError):
        BrysonWeights(u=-1.0)
    with pytest.raises(ValueError):
        BrysonWeights(delta_e=float("nan"))
    with pytest.raises(ValueError):
        ActuatorLimits(u_min=(0.0, 0.0, 0.0), u_max=ENV.actuators.u_max, rate_max=ENV.actuators.rate_max)
    with pytest.raises(ValueError):
        ActuatorLimits(u_min=(0.1, -0.1, -0.1, 0.0), u_max=(0.0, 0.1, 0.1, 1.0), rate_max=ENV.actuators.rate_max)
    with pytest.raises(ValueError):
        LinearPlant(A=np.zeros((3, 3)), B=cessna.B, C=cessna.C, D=cessna.D, x0=cessna.x0, u0=cessna.u0)
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    y = np.zeros(NOBS)
    y[Obs.VA] = float("nan")
    with pytest.raises(ValueError):
        ctrl.step(0.0, y, np.zeros(NREF))
    with pytest.raises(ValueError):
        ctrl.step(0.0, np.zeros(5), np.zeros(NREF))
    no_va = LinearPlant(A=cessna.A, B=cessna.B, C=cessna.C[:12], D=cessna.D[:12], x0=cessna.x0, u0=cessna.u0,
                        output_names=tuple(cessna.output_names[:12]))
    with pytest.raises(ValueError, match="no output"):
        design_lqr(no_va, DT, envelope=ENV)
    with pytest.raises(TypeError):
        design_lqr(cessna, DT)  # no envelope: the limits must be given
    with pytest.raises(TypeError):
        ActuatorLimits()  # no aircraft-specific default limits


def test_error_limits_clip_and_integration_zone():
    lim = ErrorLimits(altitude=10.0, course=0.2, airspeed=5.0)
    e = np.array([30.0, -0.1])
    np.testing.assert_allclose(lim.clip(e, ("altitude", "course")), [10.0, -0.1], atol=0.0)
    np.testing.assert_allclose(lim.integrable(e, ("altitude", "course")), [0.0, -0.1], atol=0.0)
    with pytest.raises(ValueError):
        ErrorLimits(course=0.0)


def test_large_course_step_turns_at_bounded_bank(cessna):
    # a 90 deg course step: the course loop's bank command saturates at the envelope's phi_max (30 deg),
    # the inner bank loop holds it within 1 deg, the turn completes without overshoot beyond 5 % and the
    # integrators do not wind up
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ctrl = LQRController(design_lqr(cessna, DT, envelope=ENV))
    ref = trim_ref(sim)
    ref[Ref.COURSE] = wrap_pi(ref[Ref.COURSE] + math.radians(90.0))
    ys, _ = run(ctrl, sim, ref, int(80.0 / DT))
    bank = np.abs(ys[:, Obs.PHI]).max()
    assert ENV.phi_max - math.radians(1.0) < bank <= ENV.phi_max + math.radians(1.0)  # uses, not exceeds, it
    assert ctrl.stats()["bank_limited_steps"] > int(5.0 / DT)
    over = (wrap_pi(ys[:, Obs.CHI] - ys[0, Obs.CHI])).max() / math.radians(90.0) - 1.0
    assert over < 0.05
    assert ys[-1, Obs.CHI] == pytest.approx(ref[Ref.COURSE], abs=1e-3)


def test_augment_accepts_weights_whose_output_term_is_asymmetric_at_round_off(aerosonde_model, trim_25ms):
    """``Ct' W Ct`` of the tracked outputs is symmetric only to round-off for some weights, and python-control's dlqr
    refuses an asymmetric Q: a course deviation of 0.1 rad made the Aerosonde's full and lateral designs fail (the
    X8's Q was 2.8e-17 off symmetric). The state weight is symmetrized; the default weights' Q is exactly symmetric,
    so every default design is unchanged bit for bit."""
    from fwctl.design.linear_common import BrysonWeights, augment, subsystem
    from fwctl.model.linearize import linearize

    lin = linearize(aerosonde_model, trim_25ms)
    for model in ("full", "lat"):
        aug = augment(lin, 0.05, subsystem(lin, model), BrysonWeights.for_airspeed(25.0, course=0.1))
        assert np.array_equal(aug.Q, aug.Q.T)
        assert np.max(np.abs(np.linalg.eigvals(aug.Ad - aug.Bd @ aug.K))) < 1.0
