"""The PID cascade designed on the loops it closes (fwctl.design.pid_loops, ``[design.pid] method = "closed-loop"``).

* every shipped PID design (the aircraft files' ``[design.pid]``, their servos) passes every requirement of
  ``fwctl analyze`` with one sample of computation delay;
* each outer loop crosses over at most the inner closed loop's bandwidth divided by the stated separation, measured
  on the analysis's own loops (not the design's numbers);
* anti-windup: an integrator stops while the surface it drives sits on a position or rate limit (the law with the
  freeze removed winds, and these tests then fail);
* the Cessna PID flown on EKF estimates in calm air keeps its throttle off the rate limit (<= 5 % of the run; 53 %
  before the throttle low-pass and the derivative roll-off);
* the design says which method it is (and the textbook one stays available).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.analysis.report import analyze
from fwctl.design.pid import PIDController
from fwctl.design.pid_design import PIDDesign, design_pid, pid_design_for
from fwctl.design.pid_loops import servo_bandwidth
from fwctl.design.protocol import Ref
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.state import Obs
from fwctl.model.trim import trim
from fwctl.sim.plant import observation

AIRCRAFT = ("aerosonde", "cessna172", "x8")


@pytest.fixture(scope="module", params=AIRCRAFT)
def shipped(request):
    """(aircraft, trim, linearization, controller, analysis) of the shipped PID design at cruise."""
    ac = shipped_aircraft(request.param)
    m = Model(ac)
    tp = trim(m, ac.cruise.Va, altitude=ac.cruise.altitude)
    lin = linearize(m, tp)
    ctrl = PIDController(ac, tp, design_pid(ac, tp), dt=0.01, compiled=False)
    return ac, tp, lin, ctrl, analyze(ac, lin, ctrl, name="pid", compute_delay=True)


def test_shipped_design_passes_analyze_with_servos_and_delay(shipped):
    # Before this design (the textbook gains, same servos and delay) the Aerosonde failed at delta_e (PM 15.8 deg),
    # delta_a (28.9), theta_c (7.8, GM+ 3.9 dB), Ms 3.81 and the pitch/altitude pole (zeta 0.069); the Cessna at
    # delta_a, theta_c, Ms 2.87; the X8 at delta_a, phi_c, theta_c and three poles.
    ac, _, _, ctrl, an = shipped
    assert an.actuator_model != "none" and "second-order surface servos" in an.actuator_model
    assert an.compute_delay and an.stable
    failing = [(r.name, r.value) for r in an.requirements if not r.passed]
    assert not failing, failing
    assert ctrl.gains.method == "closed-loop" and ctrl.gains.design.method == "closed-loop"
    assert an.gains[0].name == "pid gains (closed-loop design)"  # the report says which design is flown
    # every break point of the cascade is judged, the rudderless X8 has no rudder loop
    judged = {r.name.split()[-1] for r in an.requirements if r.name.startswith("phase_margin_deg")}
    assert {"delta_e", "delta_a", "delta_t", "phi_c", "theta_c"} <= judged


def test_outer_loops_are_separated_from_the_inner_closed_loops(shipped):
    # The outer crossovers measured by the analysis (loop at a time, everything else closed) against the -3 dB
    # bandwidth of the inner closed loop they command (theta / theta_c, phi / phi_c, servo and delay included),
    # also measured here on the analysis's closed loop: at most bandwidth / separation (10 % for the coupling of
    # the other loops), and at most a third of the inner loop's own measured crossover.
    import control

    from fwctl.design.analysis.loops import loop_model

    ac, tp, lin, ctrl, an = shipped
    g, d = ctrl.gains, ctrl.gains.design
    inner_only = replace(g, kp_h=0.0, ki_h=0.0, kd_h=0.0, kp_chi=0.0, ki_chi=0.0)
    cl = loop_model(PIDController(ac, tp, inner_only, dt=0.01, compiled=False), lin, compute_delay=True,
                    ac=ac).closed()  # fmt: skip
    w = np.logspace(-2, 2, 2000)

    def bandwidth(inp: str, out: str) -> float:
        # the -3 dB frequency; with inner_bandwidth = "lag-bounded" (the Cessna) at least that of 90 deg phase lag
        sub = cl[cl.output_labels.index(out), cl.input_labels.index(inp)]
        resp = control.frequency_response(sub, w).complex.ravel()
        mag = np.abs(resp)
        w_db = float(w[np.nonzero(mag < mag[0] / math.sqrt(2.0))[0][0]])
        if d.inner_bandwidth != "lag-bounded":
            return w_db
        lag = np.unwrap(np.angle(resp))
        return max(w_db, float(w[np.nonzero(lag[0] - lag >= 0.5 * math.pi)[0][0]]))

    wc = {lr.break_point: lr.margins.gain_crossovers for lr in an.loops}
    for outer, inner, (inp, out) in (("theta_c", "delta_e", ("d_theta_c", "theta")),
                                     ("phi_c", "delta_a", ("d_phi_c", "phi"))):  # fmt: skip
        wb = bandwidth(inp, out)
        w_inner = max(wc[inner])
        assert max(wc[outer]) <= 1.1 * wb / d.separation, (outer, wc[outer], wb)
        assert max(wc[outer]) <= w_inner / 3.0, (outer, wc[outer], w_inner)
    # the design states what it sized the loops on
    assert g.wc["h"] <= min(g.wb["theta"], g.wc["theta"]) / d.separation * (1 + 1e-9)
    assert g.wc["chi"] <= min(g.wb["phi"], g.wc["phi"]) / d.separation * (1 + 1e-9)


def test_closed_loop_design_has_damping_and_filters(shipped):
    # the altitude loop has vertical-speed damping or the phase it needs without it, derivative paths and the
    # throttle are filtered with stated corners, and no closed-loop pole inside the bandwidth rings
    # (the Aerosonde's textbook pitch/altitude pole: zeta 0.069 at 2.18 rad/s)
    ac, _, _, ctrl, an = shipped
    g = ctrl.gains
    assert g.kd_h >= 0.0 and 0 < g.w_rolloff < math.pi / ctrl.dt and 0 < g.w_throttle < g.w_rolloff
    # the roll-off corner: rolloff x the inner crossover ceiling (servo bandwidth / servo_separation)
    w_cap = servo_bandwidth(ac, ctrl.dt) / g.design.servo_separation
    assert g.w_rolloff == pytest.approx(g.design.rolloff * w_cap, rel=1e-12)
    assert max(g.wc["theta"], g.wc["phi"]) <= w_cap * (1 + 1e-9)
    co = ctrl.discrete_coefficients()
    assert co["rolloff"] < 1.0 and co["throttle"] < 1.0
    wb = an.bandwidth_rad_s
    assert all(p.zeta >= 0.35 for p in an.poles if p.imag > 1e-9 and p.wn <= wb)


def test_textbook_method_stays_available():
    # the seeds' formulas as a design option: no filters, no vertical-speed damping, the reduced model's K_theta_DC
    ac = shipped_aircraft("aerosonde")
    tp = trim(ac, 25.0, altitude=100.0)
    # the 0.39 is that of the textbook pitch gain with the default 10 deg pitch error (the Aerosonde ships 12)
    tb = design_pid(ac, tp, replace(pid_design_for(ac), method="textbook", e_theta_max=math.radians(10.0)))
    cl = design_pid(ac, tp)
    assert tb.method == "textbook" and cl.method == "closed-loop"
    assert tb.kd_h == 0.0 and math.isinf(tb.w_rolloff) and math.isinf(tb.w_throttle) and not tb.wc
    assert tb.K_theta_DC == pytest.approx(0.39, abs=0.02)  # alpha ~ theta: the altitude loop ~2.5x too hot
    assert cl.K_theta_DC == pytest.approx(1.0, abs=0.05)  # the closed pitch loop's measured DC gain
    with pytest.raises(ValueError, match="method"):
        PIDDesign(method="successive")


def _phase_margins(an) -> dict[str, float]:
    """Break point -> |phase margin| [deg] of an analysis (loop at a time, every other loop closed)."""
    return {lr.break_point: abs(lr.margins.phase_margin_deg) for lr in an.loops}


def test_inner_loops_keep_pm_cascade_with_the_outer_loops_closed(shipped):
    # pm_cascade is the margin the pitch and roll loops keep once the altitude and course loops are closed (the
    # outer crossovers are lowered until they do): measured by the analysis, within its grid's 1 deg. The Cessna
    # (54.9 deg, derived by fwctl tune --rederive; the hand design had 56) and the X8 (58 deg) ship more than the
    # default 50 deg for their perturbed aircraft' spread: with the old fixed 50 deg the Cessna kept 50.3 deg at
    # delta_e and lost 9 deg of it on its CG-aft aircraft.
    ac, _, _, ctrl, an = shipped
    d = ctrl.gains.design
    pm = _phase_margins(an)
    assert min(pm["delta_e"], pm["delta_a"]) >= math.degrees(d.pm_cascade) - 1.0, (pm, math.degrees(d.pm_cascade))
    expected = {"aerosonde": 50.0, "cessna172": 54.91, "x8": 58.0}[ac.name]
    assert math.degrees(d.pm_cascade) == pytest.approx(expected, abs=0.01)
    with pytest.raises(ValueError, match="pm_cascade"):
        PIDDesign(pm_cascade=math.radians(95.0))


def test_throttle_sized_on_the_closed_altitude_loop_keeps_its_margin():
    # throttle_design = "altitude-loop": the throttle PI meets pm_outer (55 deg) at its crossover on the airspeed's
    # response with the altitude loop closed, so the analysis (every other loop closed) finds that margin at
    # delta_t; the same Cessna design with the PI sized with the altitude loop open ("pitch-loop") keeps 26 deg there
    # (its zero near the crossover; the cascade's slowing of the throttle loop, to 0.05 rad/s, does not mend it) and
    # puts the elevator-to-throttle coupling of the input sensitivity at Ms 2.47 (measured; 1.82 sized on it).
    ac = shipped_aircraft("cessna172")
    m = Model(ac)
    tp = trim(m, ac.cruise.Va, altitude=ac.cruise.altitude)
    lin = linearize(m, tp)
    d = pid_design_for(ac)
    assert d.throttle_design == "altitude-loop"
    out = {}
    for choice in ("altitude-loop", "pitch-loop"):
        g = design_pid(ac, tp, replace(d, throttle_design=choice))
        an = analyze(ac, lin, PIDController(ac, tp, g, dt=0.01, compiled=False), name="pid", compute_delay=True)
        out[choice] = (_phase_margins(an)["delta_t"], an.Ms, g)
    pm_alt, ms_alt, g_alt = out["altitude-loop"]
    pm_pitch, ms_pitch, _ = out["pitch-loop"]
    assert pm_alt == pytest.approx(math.degrees(d.pm_outer), abs=1.0)
    assert g_alt.wc["V"] == pytest.approx(d.wn_V, rel=1e-12)  # not slowed: the margin is met at the crossover
    assert pm_pitch < pm_alt - 8.0 and ms_pitch > 2.0 > ms_alt, (pm_pitch, ms_pitch, ms_alt)
    with pytest.raises(ValueError, match="throttle_design"):
        PIDDesign(throttle_design="altitude")


# -- anti-windup ---------------------------------------------------------------------------------------------------
def _controller_at_trim(name: str, **design):
    ac = shipped_aircraft(name)
    m = Model(ac)
    tp = trim(m, ac.cruise.Va, altitude=ac.cruise.altitude)
    ctrl = PIDController(ac, tp, design_pid(ac, tp, replace(pid_design_for(ac), **design)), dt=0.01)
    y = observation(m, tp.x, np.zeros(6))
    ref = np.array([tp.altitude, y[Obs.CHI], tp.Va, 0.0])
    return ac, tp, ctrl, y, ref


def test_altitude_integrator_stops_while_the_elevator_sits_on_its_limit():
    # 5 m below the command (inside the hold zone) with the nose held 25 deg down: the pitch loop puts the elevator
    # on its nose-up limit, and the altitude integrator, which would drive it further, holds; once the nose is
    # released (trim attitude: the elevator leaves the limit, at its rate limit) it integrates again.
    ac, tp, ctrl, y, ref = _controller_at_trim("aerosonde")
    ref[Ref.ALTITUDE] += 5.0
    y_down = y.copy()
    y_down[Obs.THETA] = tp.theta - math.radians(25.0)
    integ = []
    for _ in range(50):
        u = ctrl.step(0.0, y_down, ref)
        integ.append(ctrl.state.I_h)
    lo_e = float(ac.limits.u_min[0])
    assert u[0] == pytest.approx(lo_e) and ctrl.state.lim[0] == -1  # nose up: the elevator's negative limit
    # frozen: without the freeze it grows by e_h dt per sample, the prefiltered error rising towards 5 m
    assert ctrl.state.h_f - tp.altitude > 0.1 and max(integ[2:]) - min(integ[2:]) == 0.0
    for _ in range(20):
        ctrl.step(0.0, y, ref)
    assert ctrl.state.lim[0] == 0 and ctrl.state.I_h > integ[-1] + 0.02  # free again (measured: +0.064 m s)


def test_throttle_integrator_stops_while_the_throttle_sits_on_its_rate_limit():
    # A 1 m/s airspeed error (the command stays inside the throttle's position limits): the throttle command outruns
    # the Cessna's 0.5 1/s rate limit (0.005 per sample) and the throttle integrator holds while it does; the
    # modelled throttle follows at the rate limit. (The textbook design: the closed-loop design's throttle low-pass
    # keeps its command within the rate limit, as it should.)
    ac, tp, ctrl, y, ref = _controller_at_trim("cessna172", method="textbook")
    y_slow = y.copy()
    y_slow[Obs.VA] -= 1.0
    ctrl.step(0.0, y, ref)
    frozen = []
    for _ in range(30):
        ctrl.step(0.0, y_slow, ref)
        st = ctrl.state
        frozen.append((st.lim[3], st.I_V))
    on_limit = [i for lim, i in frozen if lim == 1]
    assert len(on_limit) >= 10 and max(on_limit) - min(on_limit) == 0.0
    act = ctrl.state.act[3]
    assert act == pytest.approx(tp.u[3] + 30 * float(ac.limits.throttle_rate_max) * 0.01, abs=0.006)


def test_roll_integrator_stops_while_the_aileron_sits_on_its_rate_limit():
    # a 5 deg bank error steps the aileron command past its rate limit (not its position limit): the roll integrator
    # holds that sample
    ac, tp, ctrl, y, ref = _controller_at_trim("aerosonde")
    ctrl.step(0.0, y, ref)
    y_bank = y.copy()
    y_bank[Obs.PHI] = tp.phi - math.radians(5.0)
    i0 = ctrl.state.I_phi
    u = ctrl.step(0.0, y_bank, ref)
    assert ac.limits.u_min[1] < u[1] < ac.limits.u_max[1]
    assert ctrl.state.lim[1] == 1 and ctrl.state.I_phi == i0


# -- flight --------------------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_cessna_pid_on_ekf_keeps_its_throttle_off_the_rate_limit():
    # Calm air, EKF estimates, one sample of computation delay, the altitude step (the case the issue measured:
    # 53 % of the run on the throttle's rate limit, verdict "chattering"). Measured now: 0.0 %, settled.
    from fwctl.sim.runner import fly

    ac = shipped_aircraft("cessna172")
    f = fly(ac, "pid", "altitude-step", wind="none", estimator="ekf", compute_delay=True)
    s = f.summary()
    assert s["metrics"]["saturation"]["delta_t"]["rate"] <= 0.05
    assert s["verdict"] == "settled", s.get("verdict_detail")


def test_loop_shaping_frequency_responses_equal_a_dense_solve_per_frequency(shipped):
    # the closed-loop design's responses (the analysis's modal / Schur evaluation on the one-input subsystem) are
    # those of a dense solve of (zI - A) x = b at every frequency, to rounding: the speed-up changes no gain
    from fwctl.design.analysis.loops import loop_model
    from fwctl.design.pid_loops import frequency_responses

    ac, _, lin, ctrl, _ = shipped
    cl = loop_model(ctrl, lin, compute_delay=True, ac=ac).closed()
    w = np.logspace(-2.0, math.log10(0.98 * math.pi / cl.dt), 500)
    outs = ("theta", "q", "h", "va")
    got = frequency_responses(cl, "d_delta_e", outs, w)
    i = cl.input_labels.index("d_delta_e")
    A, b = np.asarray(cl.A), np.asarray(cl.B)[:, i]
    for o in outs:
        r = cl.output_labels.index(o)
        c, d = np.asarray(cl.C)[r], float(np.asarray(cl.D)[r, i])
        dense = np.array([c @ np.linalg.solve(np.exp(1j * wk * cl.dt) * np.eye(len(A)) - A, b) + d for wk in w])
        np.testing.assert_allclose(got[o], dense, rtol=1e-9, atol=1e-12 * np.abs(dense).max())
