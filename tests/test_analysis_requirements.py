"""``fwctl analyze`` says what to do (issue 21): upper and lower gain margins, the cascade break points among the
requirements, refined sensitivity peaks, lightly damped and uniquely labelled closed-loop poles, and the design
parameters each failing requirement is most sensitive to. References: python-control's stability_margins on the
same loops, analytic peaks of a second-order loop, the eigen-decomposition of the closed loop, re-designs."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg

from fwctl.design.analysis.loops import ACTUATORS
from fwctl.design.analysis.margins import classical_margins, disk_margin, refine_peak, sensitivity_peaks
from fwctl.design.analysis.poles import DAMPING_MIN, participation
from fwctl.design.analysis.report import analyze
from fwctl.design.analysis.sensitivity import redesign, requirement_values, sensitivities
from fwctl.design.registry import make_controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.params import load_aircraft
from fwctl.model.trim import trim

DESIGNS = ("pid", "lqr", "mpc")


@pytest.fixture(scope="module")
def lin(aerosonde_model, trim_25ms):
    return linearize(aerosonde_model, trim_25ms)


@pytest.fixture(scope="module")
def ctrls(aerosonde, aerosonde_model, trim_25ms, lin):
    # the PID is the textbook design (PIDDesign method "textbook"): the failing requirements these tests read are
    # its own (the shipped closed-loop design passes them all: tests/test_pid_closed_loop.py)
    from dataclasses import replace

    from fwctl.design.pid import PIDController
    from fwctl.design.pid_design import design_pid, pid_design_for

    out = {c: make_controller(c, aerosonde, trim_25ms, model=aerosonde_model, lin=lin) for c in DESIGNS if c != "pid"}
    # the textbook pitch-error saturation (10 deg) and separation (4), not the shipped robust design's 12 deg and 3.3
    textbook = replace(pid_design_for(aerosonde), method="textbook", e_theta_max=math.radians(10.0), separation=4.0)
    return {"pid": PIDController(aerosonde, trim_25ms, design_pid(aerosonde, trim_25ms, textbook))} | out


@pytest.fixture(scope="module")
def ans(aerosonde, lin, ctrls):
    return {c: analyze(aerosonde, lin, ctrls[c]) for c in DESIGNS}


def _upper_lower(gm: list[float]) -> tuple[float, float]:
    db = [20 * math.log10(g) for g in gm]
    return min((x for x in db if x > 0), default=math.inf), max((x for x in db if x < 0), default=-math.inf)


# -- 1. upper and lower gain margins -------------------------------------------------------------------------------
def test_upper_and_lower_gain_margins_of_a_conditionally_stable_loop():
    """Exact on a small rational loop (python-control's polynomial method): both sides exist, and the gains
    just inside them keep the closed loop stable, just outside destabilize it."""
    s = control.tf("s")
    tf = 5 * (s + 1) ** 2 / (s**3 * (s / 30 + 1) ** 3)  # phase -270 -> -90 -> -360: crosses -180 twice
    L = control.ss(tf)
    m = classical_margins(L, np.logspace(-3, 2, 3000))
    gm, *_ = control.stability_margins(tf, returnall=True)
    up, lo = _upper_lower(list(gm))
    assert math.isfinite(up) and math.isfinite(lo)
    assert m.gain_margin_upper_db == pytest.approx(up, abs=1e-6)
    assert m.gain_margin_lower_db == pytest.approx(lo, abs=1e-6)
    assert m.gain_margin_db in (m.gain_margin_upper_db, m.gain_margin_lower_db)
    for db, stable in ((m.gain_margin_upper_db - 0.1, True), (m.gain_margin_upper_db + 0.1, False),
                       (m.gain_margin_lower_db + 0.1, True), (m.gain_margin_lower_db - 0.1, False)):  # fmt: skip
        cl = control.feedback(10 ** (db / 20) * L, 1)
        assert bool(np.all(np.linalg.eigvals(cl.A).real < 0)) == stable, db


@pytest.mark.parametrize("name", DESIGNS)
def test_upper_and_lower_margins_agree_with_python_control_on_every_loop(ans, name):
    """python-control's stability_margins (FRD of the same loop on the same grid, every phase crossover) gives
    the same upper (smallest > 0 dB) and lower (largest < 0 dB) gain margins, to its interpolation."""
    an = ans[name]
    nyquist = math.pi / an.dt
    both = 0
    for lr in an.loops:
        m = lr.margins
        gm, *_ = control.stability_margins(control.frd(lr.L, an.omega), returnall=True)
        gm = list(gm)
        L_ny = complex(control.frequency_response(lr.L, [nyquist]).complex.ravel()[0])
        if L_ny.real < 0 and abs(L_ny.imag) < 1e-9 * abs(L_ny):  # z = -1, outside python-control's open grid
            gm.append(1 / abs(L_ny))
        up, lo = _upper_lower(gm)
        for ours, ref in ((m.gain_margin_upper_db, up), (m.gain_margin_lower_db, lo)):
            if math.isinf(ref):
                assert ours == ref, lr.break_point
            else:
                assert ours == pytest.approx(ref, abs=0.05), lr.break_point
        both += math.isfinite(up) and math.isfinite(lo)
    if name == "pid":
        assert both >= 2  # the PID's elevator and aileron loops are conditionally stable (both sides exist)


# -- 2. every cascade break point among the requirements ---------------------------------------------------------
@pytest.mark.parametrize(("name", "cascade"), [("pid", ("phi_c", "theta_c")), ("lqr", ("phi_c",)),
                                                ("mpc", ())])  # fmt: skip
def test_cascade_break_points_carry_the_margin_requirements(ans, name, cascade):
    an = ans[name]
    req = {r.name: r for r in an.requirements}
    for bp in ACTUATORS + cascade:
        m = an.loop(bp).margins
        assert req[f"phase_margin_deg {bp}"].value == m.phase_margin_deg
        assert req[f"phase_margin_deg {bp}"].passed == (abs(m.phase_margin_deg) >= 45.0)
        assert req[f"gain_margin_upper_db {bp}"].value == m.gain_margin_upper_db
        assert req[f"gain_margin_lower_db {bp}"].value == m.gain_margin_lower_db
    if name == "pid":  # the altitude cascade: 8.3 deg at theta_c (6.9 with the file's servos), a failing requirement
        r = req["phase_margin_deg theta_c"]
        assert not r.passed and r.value == pytest.approx(6.9, abs=0.5)


# -- 3. refined peaks -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.075, 0.2])
def test_refined_peaks_of_a_lightly_damped_loop_are_analytic(zeta):
    """L = wn^2 / (s (s + 2 zeta wn)): T is the standard second-order system, Mt = 1 / (2 zeta sqrt(1 - zeta^2))
    (exact); Ms against the maximum of |S|^2 = x (x + 4 zeta^2) / ((1 - x)^2 + 4 zeta^2 x), x = (w / wn)^2,
    found from its derivative's roots (a quadratic in x). The 400-point grid reads both low; refined: 1e-4."""
    w = np.logspace(-3, 2, 400)
    wn = math.sqrt(w[300] * w[301])  # between two grid points: the grid's worst case
    L = control.ss(control.tf([wn**2], [1, 2 * zeta * wn, 0]))
    Lw = control.frequency_response(L, w).complex.reshape(-1, 1, 1)
    Ms_grid, Mt_grid, _, _ = sensitivity_peaks(Lw)
    Ms, Mt, _, _ = sensitivity_peaks(Lw, L, w)
    mt = 1 / (2 * zeta * math.sqrt(1 - zeta**2))
    # d/dx of N/D = 0 with N = x^2 + 4 z^2 x, D = x^2 + (4 z^2 - 2) x + 1: N' D - N D' = 0 is (with a = 4 z^2)
    # (2x + a)(x^2 + (a - 2)x + 1) - (x^2 + a x)(2x + a - 2) = -2x^2 + 2x + a... expanded by numpy to be safe
    a = 4 * zeta**2
    N, D = np.poly1d([1, a, 0]), np.poly1d([1, a - 2, 1])
    x = [r.real for r in (N.deriv() * D - N * D.deriv()).roots if abs(r.imag) < 1e-12 and r.real > 0]
    ms = max(math.sqrt(N(r) / D(r)) for r in x)
    assert Mt == pytest.approx(mt, rel=1e-4) and Ms == pytest.approx(ms, rel=1e-4)
    if zeta < 0.1:
        assert Mt_grid < mt * (1 - 1e-3)  # the grid alone misses the peak (what the refinement is for)


def test_refine_peak_takes_the_higher_of_two_peaks_and_the_disk_margin_its_worst_frequency():
    w = np.logspace(-1, 1, 60)

    def f(x):
        return 1 / np.abs(1 - (x / 1.0) ** 2 + 0.02j * x) + 0.9 / np.abs(1 - (x / 3.0) ** 2 + 0.01j * x)

    peak, w_pk = refine_peak(f, w)
    dense = np.logspace(-1, 1, 2_000_001)
    assert peak == pytest.approx(f(dense).max(), rel=1e-6)
    assert w_pk == pytest.approx(dense[np.argmax(f(dense))], rel=1e-5)
    L = control.ss(control.tf([4.0], [1, 0.3, 0]))
    jw = 1j * dense  # L(jw) = 4 / ((jw)^2 + 0.3 jw) evaluated directly on the dense grid (python-control's state-space
    Ljw = 4.0 / (jw * jw + 0.3 * jw)  # frequency response of 2e6 points took ~2 min of the suite for the same values)
    assert Ljw[::200_000] == pytest.approx(control.frequency_response(L, dense[::200_000]).complex, rel=1e-12)
    alpha_ref = 1 / np.max(np.abs(1 / (1 + Ljw) - 0.5))
    assert disk_margin(L, w).alpha == pytest.approx(alpha_ref, rel=1e-6)


# -- 4. lightly damped closed-loop poles, labels -----------------------------------------------------------------
@pytest.mark.parametrize("name", DESIGNS)
def test_every_lightly_damped_pole_in_band_is_a_failing_requirement(ans, name):
    """From scipy's eigenvalues of the closed loop (independent of the analysis' numpy eig): each oscillatory
    pole up to the bandwidth is one damping requirement, failing exactly when zeta < 0.35, named by its label."""
    an = ans[name]
    z = scipy.linalg.eigvals(np.asarray(an.model.closed().A))
    z = z[(z.imag > 1e-12) & (np.abs(z) > 1e-12)]
    s = np.log(z) / an.dt
    wb = max(x for lr in an.loops for x in lr.margins.gain_crossovers)
    assert an.bandwidth_rad_s == pytest.approx(wb)
    in_band = s[np.abs(s) <= wb * (1 + 1e-9)]
    reqs = [r for r in an.requirements if r.key == "closed_loop_damping"]
    assert len(reqs) == len(in_band) and len(reqs) >= 1
    for si in in_band:
        r = min(reqs, key=lambda r: abs(r.pole - si))
        assert r.pole == pytest.approx(si, rel=1e-9)
        zeta = -si.real / abs(si)
        assert r.value == pytest.approx(zeta, rel=1e-9) and r.frequency_rad_s == pytest.approx(abs(si), rel=1e-9)
        assert r.passed == (zeta >= DAMPING_MIN) and r.name == f"closed_loop_damping {r.at}"
    labels = [p.mode for p in an.poles]
    assert len(labels) == len(set(labels))


def test_the_pid_altitude_cascade_pole_is_flagged_and_named_for_what_moves(ans):
    an = ans["pid"]
    p = min(an.poles, key=lambda p: abs(p.wn - 2.17))
    # zeta 0.075 without servos; 0.063 with the aircraft file's 40 rad/s servos
    assert p.wn == pytest.approx(2.17, abs=0.05) and p.zeta == pytest.approx(0.063, abs=0.01)
    assert p.mode == "pitch/altitude cascade"  # not "phugoid": the open-loop phugoid is at 0.5 rad/s
    r = next(r for r in an.requirements if r.key == "closed_loop_damping" and r.at == p.mode)
    assert not r.passed and r.frequency_rad_s == pytest.approx(p.wn)
    phug = [q for q in an.poles if q.mode == "phugoid"]
    assert all(0.25 < q.wn < 1.0 for q in phug)


def test_participation_factors_against_left_and_right_eigenvectors():
    """p_kj = |v_kj w_jk| from scipy's left / right eigenvectors (w_j^H A = lam_j w_j^H, normalized w_j^H v_j = 1)."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    lam, P, _ = participation(A)
    ev, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    for j, lj in enumerate(lam):
        k = int(np.argmin(np.abs(ev - lj)))
        v, wl = vr[:, k], vl[:, k]
        p = np.abs(v * wl.conj() / np.vdot(wl, v))
        np.testing.assert_allclose(P[:, j], p / p.sum(), rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(P.sum(axis=0), 1.0)


# -- 5. sensitivities ----------------------------------------------------------------------------------------------
def test_requirement_values_reproduce_the_analysis(ans, aerosonde, lin, ctrls):
    """The partial re-analysis of the sensitivities gives the analysis' own values for the analysed design."""
    for name in ("pid", "lqr"):
        an = ans[name]
        reqs = [r for r in an.requirements if math.isfinite(r.value)]
        vals = requirement_values(an, aerosonde, lin, ctrls[name], reqs)
        for r, v in zip(reqs, vals, strict=True):
            assert v == pytest.approx(r.value, rel=1e-7, abs=1e-9), (name, r.name)


def test_sensitivities_point_the_way_and_are_derivatives(ans, aerosonde, lin, ctrls, trim_25ms):
    """Every failing requirement of the Aerosonde PID gets three parameters; the top one's derivative matches a
    central difference with another step (10 %); moving it 10 % the stated way improves the requirement, the
    other way worsens it (both re-designed and re-analysed by ``analyze`` itself). Its time is not asserted here (a
    stopwatch in a unit test trips on a loaded machine: 10.4 s once against a 10 s bound); ``fwctl bench --sections
    analysis`` measures it."""
    an, ctrl = ans["pid"], ctrls["pid"]
    out = sensitivities(an, aerosonde, lin, ctrl)
    failing = [r for r in out.requirements if not r.passed]
    assert failing and all(len(r.sensitive_to) == 3 for r in failing)
    assert all(r.sensitive_to == () for r in out.requirements if r.passed)
    r = next(r for r in failing if r.name == "phase_margin_deg theta_c")
    top = r.sensitive_to[0]
    assert abs(top.per_10_percent) >= max(abs(x.per_10_percent) for x in r.sensitive_to[1:])
    value = getattr(ctrl.gains.design, top.parameter)
    assert top.value == value and top.unit.startswith("deg/")

    def theta_c_pm(v):
        other = redesign(ctrl, aerosonde, trim_25ms, lin, {top.parameter: v})
        return analyze(aerosonde, lin, other, labels=False).loop("theta_c").margins.phase_margin_deg

    h = 0.003 * value
    central = (theta_c_pm(value + h) - theta_c_pm(value - h)) / (2 * h)
    assert top.derivative == pytest.approx(central, rel=0.1)
    sign = 1 if top.direction == "raise" else -1
    assert abs(theta_c_pm(value * (1 + sign * 0.1))) > abs(r.value) > abs(theta_c_pm(value * (1 - sign * 0.1)))
    doc = out.as_dict()
    d = next(x for x in doc["requirements"] if x["name"] == r.name)
    assert [x["parameter"] for x in d["sensitive_to"]] == [x.parameter for x in r.sensitive_to]
    assert set(d["sensitive_to"][0]) >= {"parameter", "derivative", "unit"}


def test_lqr_sensitivities_use_its_bryson_weights(aerosonde, lin, ctrls, trim_25ms):
    """A failing requirement of the LQR (a tightened limit makes one fail) names Bryson weights, and a weight
    re-design at the nominal value reproduces the analysed gains (checked inside, else RuntimeError)."""
    an = analyze(aerosonde, lin, ctrls["lqr"], labels=False)
    r = next(r for r in an.requirements if r.name == "phase_margin_deg delta_a")
    an = dataclasses.replace(an, requirements=tuple(dataclasses.replace(x, passed=False) if x is r else x
                                                    for x in an.requirements))  # fmt: skip
    out = sensitivities(an, aerosonde, lin, ctrls["lqr"])
    got = next(x for x in out.requirements if x.name == r.name).sensitive_to
    from fwctl.design.analysis.sensitivity import BRYSON_UNITS

    assert len(got) == 3 and all(x.parameter in BRYSON_UNITS and not x.parameter.startswith("rate_") for x in got)


# -- 6. the actuator model -----------------------------------------------------------------------------------------
def test_the_actuator_model_is_named():
    ac = load_aircraft("x8")
    model = Model(ac)
    tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
    lx = linearize(model, tp)
    an = analyze(ac, lx, make_controller("lqr", ac, tp, model=model, lin=lx), labels=False)
    assert an.actuator_model.startswith("second-order surface servos (omega0 100 rad/s, zeta 1.71")
    assert any(lab.startswith("plant_act_") for lab in an.model.closed().state_labels)
    assert an.as_dict()["actuator_model"] == an.actuator_model
