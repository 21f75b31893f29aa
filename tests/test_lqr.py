"""LQR design and runtime on the seed 001 Cessna 172 linear model (docs/seed-notes.md section 3.7)."""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from conftest import shipped_aircraft, trim_ref

from fwctl.design.airspeed_filter import AirspeedFilter
from fwctl.design.envelope import envelope
from fwctl.design.linear_common import (
    LinearPlant,
    LinearSimulator,
    augment,
    c2d_zoh,
    checked_step_inputs,
    conditional_integrate,
    ignorable_states,
    load_seed001_plant,
    state_deviation,
    subsystem,
    tracking_errors,
    wrap_pi,
)
from fwctl.design.linear_settings import ActuatorLimits, BrysonWeights, ErrorLimits
from fwctl.design.lqr import LQRController, block_law, design_lqr, lqr_errors, saturate
from fwctl.design.protocol import NREF, Controller, Ref
from fwctl.model.state import NOBS, NX, Ctrl, Obs, X

TABLE = Path(__file__).parent / "reference" / "cessna172_seed001_AB.toml"
DT = 0.05
ENV = envelope(shipped_aircraft("cessna172"))  # the seed table is the Cessna 172: its file's limits


@pytest.fixture(scope="module")
def cessna() -> LinearPlant:
    return load_seed001_plant(TABLE)



class ReferenceLQR:
    """The LQR runtime law of fwctl.design.lqr before it became one CasADi expression (commit ee0fa2d), kept here
    in numpy as the independent reference of the compiled law: same design, same operations, plain Python state,
    and the predictor of a design's servo and command-memory states (``w[k+1] = Ai w[k] + Bi du[k]`` with the
    command issued). ``integrate`` replaces the conditional integration (the windup test)."""

    name = "lqr-reference"

    def __init__(self, gains, airspeed_filter=None, integrate=conditional_integrate):
        self.gains, self.dt, self.integrate = gains, gains.dt, integrate
        self.filt = AirspeedFilter(gains.dt, airspeed_filter)
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        g = self.gains
        self.xi = [np.zeros(b.nt) for b in g.blocks]
        self.w = [np.zeros(b.ni) for b in g.blocks]
        self.u_prev, self.phi_c, self.phi_off, self.chi_int = g.u0.copy(), g.course.phi_trim, 0.0, 0.0
        self.counts = {"steps": 0, "saturated_steps": 0, "bank_limited_steps": 0}
        self.filt.reset()

    def stats(self):
        return dict(self.counts)

    def step(self, t, y, ref):
        y, ref = checked_step_inputs(y, ref)
        y = self.filt.apply(y, velocity=True)
        g = self.gains
        dx = state_deviation(y, g.x0)
        u_cmd = g.u0.copy()
        errs = []
        e_chi = float(tracking_errors(y, ref, ("course",))[0])
        phi_c, bank_sat = g.course.command(e_chi, self.phi_c, g.dt, self.chi_int)
        self.chi_int = g.course.integrate(e_chi, self.chi_int, bank_sat, g.dt)
        self.phi_c = phi_c
        self.counts["bank_limited_steps"] += int(bank_sat)
        phi, theta = float(y[Obs.PHI]), float(y[Obs.THETA])
        phi_dot = float(y[Obs.P]) + (float(y[Obs.Q]) * math.sin(phi) + float(y[Obs.R]) * math.cos(phi)) * math.tan(
            theta)
        self.phi_off = g.course.protect(phi, phi_dot, self.phi_off, g.dt)
        phi_c -= self.phi_off
        for j, b in enumerate(g.blocks):
            ui = list(b.sub.inputs)
            e_raw = lqr_errors(y, ref, phi_c, b.sub.tracked)
            e = g.error_limits.clip(e_raw, b.sub.tracked)
            errs.append(g.error_limits.integrable(e_raw, b.sub.tracked))
            u_cmd[ui] = b.u0 + block_law(b, dx, self.xi[j], e, self.u_prev[ui] - b.u0, self.w[j])
        u, sign = saturate(u_cmd, self.u_prev, g.limits, g.dt)
        for j, b in enumerate(g.blocks):
            self.xi[j] = self.integrate(self.xi[j], errs[j], g.dt, b.K[:, b.nx:], sign[list(b.sub.inputs)])
            self.w[j] = b.Ai @ self.w[j] + b.Bi @ (u[list(b.sub.inputs)] - b.u0)
        self.counts["steps"] += 1
        self.counts["saturated_steps"] += int(np.any(sign != 0.0))
        self.u_prev = u
        return u.copy()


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


def _climb(cessna, dh: float, steps: int, ctrl=None):
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ctrl = ctrl or LQRController(design_lqr(cessna, DT, envelope=ENV))
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += dh
    ys, us = run(ctrl, sim, ref, steps)
    return ctrl, ref, ys, us


def test_antiwindup_prevents_integrator_windup_in_a_saturating_climb(cessna):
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

    # the reference law with plain integration (the compiled law equals the reference with conditional integration:
    # test_compiled_law_flies_as_the_reference_law)
    plain = ReferenceLQR(design_lqr(cessna, DT, envelope=ENV), integrate=lambda xi, e, dt, Ki, sign: xi + dt * e)
    _, _, ys_w, _ = _climb(cessna, 150.0, int(150.0 / DT), plain)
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
    from fwctl.design.linear_common import augment, subsystem
    from fwctl.design.linear_settings import BrysonWeights
    from fwctl.model.linearize import linearize

    lin = linearize(aerosonde_model, trim_25ms)
    for model in ("full", "lat"):
        aug = augment(lin, 0.05, subsystem(lin, model), BrysonWeights.for_airspeed(25.0, course=0.1))
        assert np.array_equal(aug.Q, aug.Q.T)
        assert np.max(np.abs(np.linalg.eigvals(aug.Ad - aug.Bd @ aug.K))) < 1.0


# -- the compiled law (fwctl/design/lqr_law.py) against the reference law ------------------------------------------
def _close(a, b, tol=1e-12):
    """Equal to ``tol`` relative to max(1, |a|): the compiled law sums the matrix products in column order where
    numpy's BLAS (dgemv) may group and fuse them differently (measured: within a few ulps)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = max(1.0, float(np.max(np.abs(a))) if a.size else 1.0)
    assert float(np.max(np.abs(a - b), initial=0.0)) <= tol * scale


def _linear_case(cessna, name: str):
    """(reference offsets, per-step disturbance, airspeed bias, duration [s]) of the linear-plant runs."""
    d = np.zeros(NX)
    d[X.U], d[X.W] = -0.05 * DT, 0.05 * DT
    return {"climb-saturating": ({Ref.ALTITUDE: 150.0}, None, 0.0, 60.0),
            "course-90-bank-limited": ({Ref.COURSE: math.radians(90.0)}, None, 0.0, 60.0),
            "disturbed-biased": ({Ref.ALTITUDE: 15.0, Ref.AIRSPEED: 2.0, Ref.SIDESLIP: 0.05}, d, 1.5, 40.0),
            "descent-course-back": ({Ref.ALTITUDE: -40.0, Ref.COURSE: math.radians(-170.0)}, None, 0.0, 60.0),
            }[name]  # fmt: skip


@pytest.mark.parametrize("structure", ["split", "full"])
@pytest.mark.parametrize("case", ["climb-saturating", "course-90-bank-limited", "disturbed-biased",
                                  "descent-course-back"])  # fmt: skip
def test_compiled_law_flies_as_the_reference_law_on_the_linear_plant(cessna, structure, case):
    g = design_lqr(cessna, DT, envelope=ENV, structure=structure)
    offsets, dist, bias, duration = _linear_case(cessna, case)
    runs = []
    for ctrl in (ReferenceLQR(g), LQRController(g), LQRController(g, compiled=False)):
        sim = LinearSimulator(cessna, DT)
        sim.reset()
        ref = trim_ref(sim)
        for k, v in offsets.items():
            ref[k] = wrap_pi(ref[k] + v) if k == Ref.COURSE else ref[k] + v
        us, ys = [], []
        for k in range(int(duration / DT)):
            y = sim.observe()
            y[Obs.VA] += bias
            u = ctrl.step(k * DT, y, ref)
            sim.step(u)
            if dist is not None:
                sim.dx = sim.dx + dist
            us.append(u)
            ys.append(y)
        runs.append((np.array(us), np.array(ys), ctrl.stats()))
    (u_ref, y_ref, st_ref), (u_c, y_c, st_c), (u_i, y_i, st_i) = runs
    _close(u_ref, u_c)
    _close(y_ref, y_c)
    assert st_ref == st_c == st_i
    # compiled C and CasADi's interpreter run the same operations: equal to the last bits here (1e-15 relative)
    _close(u_c, u_i, 1e-15)
    if case == "climb-saturating":
        assert st_c["saturated_steps"] > 0
    if case == "course-90-bank-limited":
        assert st_c["bank_limited_steps"] > 0


@pytest.mark.parametrize(("aircraft", "scen", "wind"), [("aerosonde", "altitude-step", "moderate"),
                                                         ("cessna172", "climbing-turn", "light"),
                                                         ("x8", "course-step", None)])  # fmt: skip
def test_compiled_law_flies_as_the_reference_law_in_the_harness(aircraft, scen, wind):
    # the nonlinear plant in turbulence (the airspeed filter's wind estimate and relative velocity), the X8's
    # design without rudder (a block without the rudder input and the sideslip output)
    from fwctl.design.registry import make_controller
    from fwctl.sim.harness import run as fly
    from fwctl.sim.scenario import standard_scenario

    ac = shipped_aircraft(aircraft)
    sc = standard_scenario(scen, ac, wind=wind, seed=3, duration=25.0)
    ctrl = make_controller("lqr", ac, sc.trim)
    ta = fly(sc, ctrl)
    tb = fly(sc, ReferenceLQR(ctrl.gains))
    assert ta.reason == tb.reason and len(ta.t) == len(tb.t)
    for f in ("u_cmd", "x", "y"):
        _close(getattr(ta, f), getattr(tb, f))
    assert ta.controller_stats == tb.controller_stats


def test_compiled_law_state_survives_pickle_and_reset(cessna):
    import copy
    import pickle

    g = design_lqr(cessna, DT, envelope=ENV)
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    ref = trim_ref(sim)
    ref[Ref.ALTITUDE] += 30.0
    ctrl = LQRController(g)
    run(ctrl, sim, ref, 40)
    twins = [pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)]
    y = sim.observe()
    u = ctrl.step(2.0, y, ref)
    for tw in twins:
        np.testing.assert_array_equal(tw.step(2.0, y, ref), u)  # a copy continues identically (same bits)
    # a step that raises leaves the state as it was
    sv = ctrl.state_vector
    bad = y.copy()
    bad[Obs.Q] = float("inf")
    with pytest.raises(ValueError, match="non-finite"):
        ctrl.step(2.05, bad, ref)
    np.testing.assert_array_equal(ctrl.state_vector, sv)
    # lists and other float types are accepted (copied), wrong lengths rejected with the layout named
    np.testing.assert_array_equal(ctrl.step(2.05, y.tolist(), list(ref)), twins[0].step(2.05, y, ref))
    with pytest.raises(ValueError, match="Obs layout"):
        ctrl.step(2.1, np.zeros(NOBS + 1), ref)


def test_law_jacobians_are_the_linear_lqr_block(cessna):
    # the AD Jacobians of the law's expression at trim against the hand-derived linear block of the analysis
    # (fwctl.design.analysis.blocks.lqr_block) of the longitudinal block, airspeed filter off: the same
    # small-signal law (its D, C and the integrators' B and A), 1e-10 (algebra on gains of order 1e2)
    from fwctl.design import lqr_law
    from fwctl.design.airspeed_filter import AirspeedFilterSettings
    from fwctl.design.analysis.blocks import lqr_block

    g = design_lqr(cessna, DT, envelope=ENV)
    ctrl = LQRController(g, airspeed_filter=AirspeedFilterSettings(omega=math.inf))
    sim = LinearSimulator(cessna, DT)
    sim.reset()
    names = lqr_law.state_layout(ctrl.shape)
    jac = lqr_law.law_jacobians(g, ctrl.airspeed_filter, lqr_law.initial_state(g), sim.observe(), trim_ref(sim))
    lon = g.blocks[0]
    blk = lqr_block(lon, "lon")
    A, B, C, D = (np.asarray(m) for m in (blk.A, blk.B, blk.C, blk.D))
    col = {"pd": ("y", Obs.PD), "u": ("y", Obs.U), "w": ("y", Obs.W), "theta": ("y", Obs.THETA), "q": ("y", Obs.Q),
           "va": ("y", Obs.VA), "altitude_ref": ("ref", Ref.ALTITUDE), "airspeed_ref": ("ref", Ref.AIRSPEED)}
    assert set(col) == set(blk.input_labels)
    xi = [names.index(f"xi0_{t}") for t in lon.sub.tracked]
    assert blk.state_labels == [f"int_{t}" for t in lon.sub.tracked]
    rows = [int(i) for i in lon.sub.inputs]
    for c_blk, label in enumerate(blk.input_labels):
        src, k = col[label]
        np.testing.assert_allclose(jac[f"du_d{src}"][rows, k], D[:, c_blk], atol=1e-10, err_msg=label)
        np.testing.assert_allclose(jac[f"ds_d{src}"][xi, k], B[:, c_blk], atol=1e-10, err_msg=label)
    np.testing.assert_allclose(jac["du_ds"][np.ix_(rows, xi)], C, atol=1e-10)
    np.testing.assert_allclose(jac["ds_ds"][np.ix_(xi, xi)], A, atol=1e-10)
