"""Linear analysis of the designs (fwctl.design.analysis): the linear loops equal the runtime controllers,
margins cross-checked against python-control and in closed loop, the MPC's unconstrained equivalent against
its QP, the mu bound against exact cases."""

from __future__ import annotations

import dataclasses
import json
import math

import control
import numpy as np
import pytest

from fwctl.design.analysis.blocks import mpc_affine_law
from fwctl.design.analysis.gains import gain_tables
from fwctl.design.analysis.loops import (
    ACTUATORS,
    MEASURED,
    REFERENCES,
    close_siso,
    loop_model,
    plant_system,
)
from fwctl.design.analysis.margins import (
    classical_margins,
    disk_margin,
    freqresp,
    frequency_grid,
    mu_upper_bound,
)
from fwctl.design.analysis.report import REQUIREMENTS, analyze
from fwctl.design.linear_common import trim_air_data
from fwctl.design.mpc import LinearMPC, MPCController
from fwctl.design.registry import make_controller
from fwctl.model.linearize import linearize
from fwctl.model.state import INPUT_NAMES, NOBS, OBS_NAMES
from fwctl.model.trim import trim

DESIGNS = ("pid", "lqr", "mpc")


@pytest.fixture(scope="session")
def lin_25(aerosonde_model, trim_25ms):
    return linearize(aerosonde_model, trim_25ms)


@pytest.fixture(scope="session")
def designs(aerosonde, aerosonde_model, trim_25ms, lin_25):
    return {c: make_controller(c, aerosonde, trim_25ms, model=aerosonde_model, lin=lin_25) for c in DESIGNS}


@pytest.fixture(scope="session")
def analyses(aerosonde, lin_25, designs):
    return {c: analyze(aerosonde, lin_25, designs[c]) for c in DESIGNS}


def _tight(settings):
    """OSQP settings tight enough that the QP solution is exact to ~1e-9 (for comparisons with the KKT law)."""
    return dataclasses.replace(settings, osqp=dataclasses.replace(
        settings.osqp, eps_abs=1e-10, eps_rel=1e-10, max_iter=50000, polish=True, check_termination=1,
        adaptive_rho_interval=0))  # fmt: skip


# -- the linear loop is the runtime controller ----------------------------------------------------------------
@pytest.mark.parametrize("name", DESIGNS + ("mpc-lon",))
def test_linear_controller_equals_runtime_for_small_signals(aerosonde, aerosonde_model, name):
    """Climbing right turn (so the Euler-rate linearization of the PID is exercised): the controller blocks of the
    loop model give the runtime controller's inputs to ~second order in 2e-4 perturbations."""
    tp = trim(aerosonde_model, 25.0, gamma=0.05, R=200.0, altitude=100.0)
    lin = linearize(aerosonde_model, tp)
    if name == "mpc-lon":  # longitudinal MPC beside the lateral LQR and its course loop
        ctrl = make_controller("mpc", aerosonde, tp, model=aerosonde_model, lin=lin, mpc_model="lon")
    else:
        ctrl = make_controller(name, aerosonde, tp, model=aerosonde_model, lin=lin)
    if name.startswith("mpc"):
        ctrl = MPCController(lin, _tight(ctrl.settings))
    blocks = list(loop_model(ctrl, lin).blocks)
    ins = [s for s in MEASURED if any(s in b.input_labels for b in blocks)]
    refs = [r for r in REFERENCES if any(r in b.input_labels for b in blocks)]
    K = control.interconnect(blocks, inplist=ins + refs, outlist=list(ACTUATORS), check_unused=False,
                             warn_duplicate=False)  # fmt: skip
    ad = trim_air_data(tp.x)
    y0 = np.concatenate([tp.x, [ad["va"], ad["alpha"], ad["beta"], ad["chi"]]])
    ref0 = np.array([-tp.x[2], ad["chi"], ad["va"], ad["beta"]])
    rng = np.random.default_rng(3)
    n = 40 if not name.startswith("mpc") else 12
    dy = rng.normal(size=(n, NOBS)) * 2e-4
    dr = rng.normal(size=(n, 4)) * 2e-4
    ctrl.reset()
    # at trim first: the PID starts its filters from the first observation, and the airspeed filter averages
    # over its start-up time (time-varying) before it becomes the LTI low-pass the analysis models
    n0 = int(math.ceil(ctrl.airspeed_filter.settings.init_time / ctrl.dt)) + 2
    for k in range(n0):
        ctrl.step(k * ctrl.dt, y0, ref0)
    u_rt = np.array([ctrl.step((n0 + k) * ctrl.dt, y0 + dy[k], ref0 + dr[k]) - tp.u for k in range(n)])
    v = np.hstack([dy[:, [OBS_NAMES.index(s) for s in ins]], dr[:, [REFERENCES.index(r) for r in refs]]])
    x = np.zeros(K.nstates)
    u_lin = []
    for k in range(n):
        u_lin.append(K.C @ x + K.D @ v[k])
        x = K.A @ x + K.B @ v[k]
    scale = np.abs(u_rt).max()
    assert scale > 1e-4
    # second-order terms in the 2e-4 perturbations: the PID's Euler-rate feedback, the airspeed filter's rotations
    # and norm (every design); the MPC adds its solver tolerance
    tol = 2e-7
    np.testing.assert_allclose(np.array(u_lin), u_rt, atol=tol)


def test_loops_at_a_time_equal_interconnect_broken_at_one_point(analyses):
    an = analyses["pid"]
    lm = an.model
    w = an.omega[::20]
    for bp in ("delta_e", "phi_c"):
        direct = freqresp(lm.loop_transfer([bp]), w)
        np.testing.assert_allclose(freqresp(an.loop(bp).L, w), direct, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", DESIGNS)
def test_every_break_point_closes_to_the_same_loop(analyses, name):
    """Breaking at any signal (actuator, measurement, cascade command) and closing it again gives the closed loop."""
    from scipy.optimize import linear_sum_assignment

    lm = analyses[name].model
    ref = np.linalg.eigvals(lm.closed().A)
    for bp in lm.break_points:
        H = lm.opened([bp])
        ev = np.linalg.eigvals(close_siso(H, 1.0))
        assert ev.shape == ref.shape, bp
        # matched one to one (the identical servos of the three surfaces repeat eigenvalues: no sort pairs them)
        i, j = linear_sum_assignment(np.abs(ev[:, None] - ref[None, :]))
        np.testing.assert_allclose(ev[i], ref[j], atol=1e-8, err_msg=bp)


def test_bad_break_point_and_controller_are_named(analyses, lin_25):
    with pytest.raises(ValueError, match="cannot break the lqr loop at \\['nonsense'\\]"):
        analyses["lqr"].model.opened(["nonsense"])
    with pytest.raises(TypeError, match="no linear model for a object"):
        loop_model(object(), lin_25)
    with pytest.raises(ValueError, match="delay of delta_e must be finite and >= 0"):
        plant_system(lin_25, 0.02, {"delta_e": -0.1})
    with pytest.raises(ValueError, match="unknown actuator input 'elevator'"):
        plant_system(lin_25, 0.02, {"elevator": 0.1})


def test_integer_sample_delay_is_a_pure_shift(lin_25):
    dt = 0.02
    w = frequency_grid(dt, 50)
    G = freqresp(plant_system(lin_25, dt), w)
    Gd = freqresp(plant_system(lin_25, dt, {"delta_e": 2 * dt}), w)
    np.testing.assert_allclose(Gd[:, :, 0], G[:, :, 0] * np.exp(-2j * w * dt)[:, None], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(Gd[:, :, 1:], G[:, :, 1:], rtol=1e-8, atol=1e-12)


# -- margins cross-checked --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", DESIGNS)
def test_margins_agree_with_python_control(analyses, name):
    """Every crossover python-control finds on the loop's frequency response (its FRD method, same grid) is one of
    ours, with the same margin (to its linear interpolation between grid points); ours adds only the phase
    crossover at the Nyquist frequency, where the discrete L is real (outside the open grid).

    python-control's default (polynomial) method is not usable on these loops: on the 20-30-state discrete loops it
    reports hundreds of spurious crossovers (e.g. gm 0.01 dB at 27 rad/s for the PID's elevator loop)."""
    an = analyses[name]
    for lr in an.loops:
        gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(lr.L, an.omega), returnall=True)
        m = lr.margins
        assert len(wgc) == len(m.gain_crossovers), lr.break_point
        for w_c, p in zip(wgc, pm, strict=True):
            j = int(np.argmin(np.abs(np.array(m.gain_crossovers) - w_c)))
            assert m.gain_crossovers[j] == pytest.approx(w_c, rel=1e-3), lr.break_point
            ph = np.degrees(np.angle(freqresp(lr.L, np.array([m.gain_crossovers[j]]))[0, 0, 0])) % 360 - 180
            assert ph == pytest.approx(p, abs=0.05), lr.break_point
        assert m.phase_margin_deg == pytest.approx(pm[np.argmin(np.abs(pm))], abs=0.05), lr.break_point
        # the reported gain margin is python-control's closest to 0 dB (or the Nyquist crossover's, if closer)
        pc_db = [20 * math.log10(g) for g in gm]
        if pc_db and m.phase_crossover_rad_s < 0.999 * math.pi / an.dt:
            assert m.gain_margin_db == pytest.approx(min(pc_db, key=abs), abs=0.05), lr.break_point
        assert m.crossover_rad_s == pytest.approx(wgc[np.argmin(np.abs(pm))], rel=1e-3), lr.break_point
        ours = [w for w in m.phase_crossovers if w < 0.999 * math.pi / an.dt]
        assert len(ours) == len(wpc), lr.break_point
        for w_p, g in zip(wpc, gm, strict=True):
            assert min(abs(w - w_p) for w in ours) < 2e-3 * w_p, lr.break_point
            gl = abs(freqresp(lr.L, np.array([min(ours, key=lambda w: abs(w - w_p))]))[0, 0, 0])
            assert -20 * math.log10(gl) == pytest.approx(20 * math.log10(g), abs=0.05), lr.break_point
        for w in m.phase_crossovers:
            if w >= 0.999 * math.pi / an.dt:
                L_ny = complex(freqresp(lr.L, np.array([math.pi / an.dt]))[0, 0, 0])
                assert L_ny.real < 0 and abs(L_ny.imag) < 1e-9 * abs(L_ny)


@pytest.mark.parametrize("name", DESIGNS)
def test_disk_margins_agree_with_python_control(analyses, name):
    an = analyses[name]
    for lr in an.loops:
        alpha, dgm, dpm = control.disk_margins(lr.L, an.omega, skew=0.0)
        d = disk_margin(lr.L, an.omega, refine=False)  # on the grid: python-control's
        assert d.alpha == pytest.approx(alpha, rel=1e-9)
        assert d.gain_db == pytest.approx(dgm, rel=1e-9)
        assert d.phase_deg == pytest.approx(dpm, rel=1e-9)
        assert lr.disk.alpha <= alpha * (1 + 1e-12)  # refined between grid points: the worst frequency is worse


@pytest.mark.parametrize("name", DESIGNS)
def test_gain_margin_gain_puts_a_pole_on_the_unit_circle_at_the_phase_crossover(analyses, name):
    an = analyses[name]
    checked = 0
    for lr in an.loops:
        m = lr.margins
        if not math.isfinite(m.gain_margin_db):
            continue
        Acl = close_siso(-lr.L, 10 ** (m.gain_margin_db / 20))
        z = np.linalg.eigvals(Acl)
        k = int(np.argmax(np.abs(z)))
        assert abs(z[k]) == pytest.approx(1.0, abs=1e-6), lr.break_point
        assert abs(np.angle(z[k])) / an.dt == pytest.approx(m.phase_crossover_rad_s, rel=1e-5), lr.break_point
        checked += 1
    assert checked >= 1


def test_gain_margin_gain_oscillates_at_the_phase_crossover_in_simulation(analyses):
    """The PID's elevator loop with its gain margin's gain: a sustained oscillation at the phase-crossover frequency
    (linear closed loop simulated from a perturbed state; frequency from the zero crossings of the last 20 s)."""
    an = analyses["pid"]
    lr = an.loop("delta_e")
    m = lr.margins
    H = -lr.L
    g = 10 ** (m.gain_margin_db / 20)
    Acl = close_siso(H, g)
    Ccl = H.C / (1.0 - g * float(H.D[0, 0]))
    x = np.random.default_rng(0).normal(size=Acl.shape[0])
    n = int(60.0 / an.dt)
    y = np.empty(n)
    for k in range(n):
        y[k] = (Ccl @ x)[0]
        x = Acl @ x
    tail = y[-int(20.0 / an.dt):]
    tail = tail - tail.mean()
    crossings = np.flatnonzero(np.sign(tail[:-1]) != np.sign(tail[1:]))
    w_osc = math.pi * (len(crossings) - 1) / ((crossings[-1] - crossings[0]) * an.dt)
    assert w_osc == pytest.approx(m.phase_crossover_rad_s, rel=0.02)
    amp = np.abs(tail).max()
    assert np.abs(y[-int(40.0 / an.dt):-int(20.0 / an.dt)] - y[-int(40.0 / an.dt):-int(20.0 / an.dt)].mean()
                  ).max() == pytest.approx(amp, rel=0.05)  # neither growing nor decaying


@pytest.mark.parametrize("name", DESIGNS)
def test_delay_margin_bounds_the_stable_delays(analyses, designs, lin_25, aerosonde, name):
    """Exact sampled-data transport delay at each actuator input (modified z-transform, see plant_system):
    0.99x the delay margin keeps the loop stable, 1.01x destabilizes it (the margin is right to 1 %), on every
    actuator loop with a finite delay margin (at least one per design)."""
    an = analyses[name]
    checked = []
    for lr in an.loops:
        if lr.break_point not in ACTUATORS or not math.isfinite(lr.margins.delay_margin_s):
            continue
        tau = lr.margins.delay_margin_s
        rho = []
        for f in (0.99, 1.01):
            lm = loop_model(designs[name], lin_25, delays={lr.break_point: f * tau}, ac=aerosonde)
            rho.append(np.max(np.abs(np.linalg.eigvals(lm.closed().A))))
        assert rho[0] < 1.0 < rho[1], (lr.break_point, tau, rho)
        checked.append(lr.break_point)
    assert len(checked) >= 2, checked


def _multi_crossover_loops() -> dict[str, control.TransferFunction]:
    s = control.tf("s")
    return {
        "conditionally stable": 20 * (s + 1) ** 2 / (s**3 * (s / 10 + 1) ** 2),
        "three gain crossovers": 3 / (s + 1) ** 3 * (s**2 + 0.4 * s + 4) / (s**2 + 0.05 * s + 4),
        "two phase crossovers of both signs": 2 * (s**2 + 0.1 * s + 9) / ((s + 0.3) * (s**2 + 0.02 * s + 4) * (s + 2)),
    }


@pytest.mark.parametrize("which", list(_multi_crossover_loops()))
def test_the_crossover_choice_on_loops_with_several_crossings(which):
    """On loops with two or three crossovers of a kind, the reported gain margin is the one closest to 0 dB, the
    phase margin the one smallest in magnitude, and the delay margin the smallest over every gain crossover, as
    python-control's stability_margins (polynomial method, exact on these small rational loops) gives them."""
    tf = _multi_crossover_loops()[which]
    L = control.ss(tf)
    m = classical_margins(L, np.logspace(-3, 2, 3000))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(tf, returnall=True)
    keep_p, keep_g = np.asarray(wpc) < 100.0, np.asarray(wgc) < 100.0  # within the grid (root-finding noise beyond)
    gm, wpc, pm, wgc = np.asarray(gm)[keep_p], np.asarray(wpc)[keep_p], np.asarray(pm)[keep_g], np.asarray(wgc)[keep_g]
    assert len(m.phase_crossovers) == len(wpc) and len(m.gain_crossovers) == len(wgc)
    assert len(wpc) + len(wgc) >= 3
    db = [20 * math.log10(g) for g in gm]
    assert m.gain_margin_db == pytest.approx(min(db, key=abs), abs=1e-6)
    assert m.phase_crossover_rad_s == pytest.approx(wpc[int(np.argmin(np.abs(db)))], rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(pm[int(np.argmin(np.abs(pm)))], abs=1e-6)
    stable = bool(np.all(np.linalg.eigvals(control.feedback(L, 1).A).real < 0))
    delays = [math.radians(p % 360.0) / w for p, w in zip(pm, wgc, strict=True)]
    assert m.delay_margin_s == pytest.approx(min(delays) if stable else 0.0, rel=1e-6)


# -- mu, disk margins, sensitivities ------------------------------------------------------------------------------
def test_mu_upper_bound_on_exact_cases():
    rng = np.random.default_rng(1)
    # diagonal: mu = max |m_ii|
    d = rng.normal(size=(5, 4)) + 1j * rng.normal(size=(5, 4))
    D = np.array([np.diag(r) for r in d])
    np.testing.assert_allclose(mu_upper_bound(D), np.abs(d).max(axis=1), rtol=1e-6)
    # rank one u v^H: mu = sum |u_i| |v_i| for complex scalar blocks (Packard & Doyle 1993)
    u = rng.normal(size=(6, 4)) + 1j * rng.normal(size=(6, 4))
    v = rng.normal(size=(6, 4)) + 1j * rng.normal(size=(6, 4))
    R = u[:, :, None] * v.conj()[:, None, :]
    np.testing.assert_allclose(mu_upper_bound(R, refine=6), np.sum(np.abs(u) * np.abs(v), axis=1), rtol=1e-3)
    # general: spectral radius <= bound <= sigma_max
    M = rng.normal(size=(20, 4, 4)) + 1j * rng.normal(size=(20, 4, 4))
    ub = mu_upper_bound(M)
    assert np.all(ub >= np.abs(np.linalg.eigvals(M)).max(axis=1) - 1e-12)
    assert np.all(ub <= np.linalg.svd(M, compute_uv=False)[:, 0] + 1e-12)
    with pytest.raises(ValueError, match="shape"):
        mu_upper_bound(np.zeros((3, 2, 3)))


@pytest.mark.parametrize("name", DESIGNS)
def test_simultaneous_disk_margin_within_loop_at_a_time(analyses, name):
    an = analyses[name]
    alphas = [lr.disk.alpha for lr in an.loops if lr.break_point in ACTUATORS]
    assert 0 < an.simultaneous.alpha <= min(alphas) + 1e-9
    assert an.Ms >= max(lr.Ms for lr in an.loops if lr.break_point in ACTUATORS) - 1e-9


@pytest.mark.parametrize("name", DESIGNS)
def test_requirements_are_the_fixed_ones_and_judged_by_value(analyses, name):
    an = analyses[name]
    assert REQUIREMENTS["gain_margin_upper_db"][0] == 6.0 and REQUIREMENTS["gain_margin_lower_db"][0] == -6.0
    assert REQUIREMENTS["phase_margin_deg"][0] == 45.0 and REQUIREMENTS["Ms"][0] == 2.0
    names = [r.name for r in an.requirements]
    for a in ACTUATORS:
        for key in ("gain_margin_upper_db", "gain_margin_lower_db", "phase_margin_deg"):
            assert f"{key} {a}" in names
    for r in an.requirements:
        if r.name.startswith("gain_margin_upper_db"):
            assert r.passed == (an.stable and r.value >= 6.0)
            assert r.value == an.loop(r.at).margins.gain_margin_upper_db
        elif r.name.startswith("gain_margin_lower_db"):
            assert r.passed == (an.stable and r.value <= -6.0)
            assert r.value == an.loop(r.at).margins.gain_margin_lower_db
        elif r.name.startswith("phase_margin_deg"):
            assert r.passed == (an.stable and abs(r.value) >= 45.0)
        elif r.name == "Ms":
            assert r.passed == (r.value <= 2.0) and r.value == an.Ms
    doc = json.loads(json.dumps(an.as_dict()))
    assert set(doc) >= {"aircraft", "controller", "condition", "loops", "simultaneous_disk_margin", "Ms", "Mt",
                        "closed_loop_poles", "requirements", "actuator_model"}
    assert set(doc["loops"][0]) >= {"break_point", "gain_margin_db", "gain_margin_upper_db", "gain_margin_lower_db",
                                    "phase_margin_deg", "delay_margin_s", "crossover_rad_s", "disk_margin"}
    assert set(doc["loops"][0]["disk_margin"]) == {"alpha", "gain_db", "phase_deg"}
    assert set(doc["closed_loop_poles"][0]) == {"mode", "real", "imag", "wn", "zeta"}
    assert set(doc["requirements"][0]) == {"name", "value", "limit", "unit", "pass"}


@pytest.mark.parametrize("name", DESIGNS)
def test_poles_are_the_closed_loop_eigenvalues(analyses, name):
    an = analyses[name]
    z = np.linalg.eigvals(an.model.closed().A)
    z = z[(z.imag >= -1e-12) & (np.abs(z) > 1e-12)]
    zp = np.array([np.exp(complex(p.real, p.imag) * an.dt) for p in an.poles])
    for zi in z:
        assert np.min(np.abs(zp - zi)) < 1e-9
    assert len(zp) == len(z)
    classical = [p.mode for p in an.poles if p.mode in ("short_period", "phugoid", "roll", "spiral", "dutch_roll")]
    assert len(classical) == len(set(classical))
    # with the Aerosonde's elevator servo (40 rad/s) in the PID's loop the short period mixes with it and is labelled
    # "pitch/actuator cascade" (its zeta 0.41 at 26 rad/s); the LQR and MPC keep a short period of their own
    pitch = [p.mode for p in an.poles if p.mode == "short_period" or p.mode.startswith("pitch/actuator")]
    assert pitch and "roll" in classical


def test_gain_tables_are_labelled_with_the_design_gains(designs):
    lqr = designs["lqr"]
    tabs = gain_tables(lqr)
    lon = next(t for t in tabs if "lon" in t.name)
    blk = next(b for b in lqr.gains.blocks if b.sub.name == "lon")
    assert lon.rows == ("delta_e", "delta_t")
    assert lon.columns[-2:] == ("int_altitude", "int_airspeed")
    np.testing.assert_array_equal(lon.values, blk.K)
    pid = gain_tables(designs["pid"])[0]
    assert pid.values[pid.rows.index("kp_theta (pitch)"), 0] == designs["pid"].gains.kp_theta
    assert "kp_theta (pitch)" in str(pid)
    mpc = gain_tables(designs["mpc"])
    assert [t.name.split()[-1] for t in mpc] == ["Fz", "Fr", "Fp"]
    json.dumps([t.as_dict() for t in tabs + mpc])


# -- the MPC's unconstrained equivalent ------------------------------------------------------------------------
def test_mpc_unconstrained_equivalent_equals_the_qp_first_move(designs, lin_25):
    """100 random near-trim states with no active constraint: the affine law equals OSQP's first move to solver
    tolerance (eps 1e-10 and polishing here, so 1e-7 on inputs of order 1e-2)."""
    base = designs["mpc"]
    mpc = LinearMPC(lin_25, _tight(base.settings))
    law = mpc_affine_law(mpc)
    a, qp = mpc.aug, mpc.qp
    rng = np.random.default_rng(7)
    x_scale = np.array([{"pd": 2.0, "u": 0.5, "v": 0.3, "w": 0.3, "phi": 0.03, "theta": 0.02, "psi": 0.03,
                         "p": 0.02, "q": 0.02, "r": 0.02}[n] for n in (lin_25.state_names[i] for i in a.sub.states)])
    accepted, tried = 0, 0
    errs = []
    while accepted < 100 and tried < 300:
        tried += 1
        z0 = np.concatenate([rng.normal(size=a.nm) * x_scale * 0.2, rng.normal(size=a.ni) * 2e-3,  # servo states
                             rng.normal(size=a.nt) * 0.05])  # fmt: skip
        r = rng.normal(size=a.nt) * np.array([0.5, 0.005, 0.1, 0.002])
        du_prev = rng.normal(size=a.nu) * 2e-3
        plan = mpc.solve(z0, r, du_prev)
        assert mpc.last_info["status"] == "solved"
        u = plan.u
        d = np.diff(np.vstack([du_prev, u]), axis=0)
        free = (np.all(u > qp.lo_u + 1e-3) and np.all(u < qp.hi_u - 1e-3)
                and np.all(np.abs(d) < qp.rate_step - 1e-3) and np.all(plan.slack < 1e-9))  # fmt: skip
        if not free:
            continue
        accepted += 1
        errs.append(np.abs(plan.u[0] - law(z0, r, du_prev)).max())
    assert accepted == 100, f"only {accepted} of {tried} draws had no active constraint"
    assert max(errs) < 1e-7
    assert np.abs(law.f0).max() < 1e-12


@pytest.mark.parametrize("name", DESIGNS)
def test_disk_margins_guarantee_the_gains_they_promise(analyses, name):
    """The balanced disk of size alpha contains the real gains [g_min, g_max]: every input's gain scaled to 0.99 g_max
    or 1.01 g_min simultaneously (simultaneous disk) or one input's alone (its own disk) keeps the loop stable."""
    an = analyses[name]
    lm = an.model
    H = lm.opened(list(ACTUATORS))
    A, B, C, D = (np.asarray(m) for m in (H.A, H.B, H.C, H.D))

    def stable(g):
        G = np.diag(g)
        Acl = A + B @ G @ np.linalg.solve(np.eye(len(g)) - D @ G, C)
        return np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0

    def bounds(alpha):
        return (1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2) if alpha < 2 else np.inf

    g_min, g_max = bounds(an.simultaneous.alpha)
    assert stable(np.full(4, 1.01 * g_min)) and stable(np.full(4, 0.99 * g_max))
    for i, a in enumerate(ACTUATORS):
        lo, hi = bounds(an.loop(a).disk.alpha)
        for k in (1.01 * lo, min(0.99 * hi, 1e6)):
            g = np.ones(4)
            g[i] = k
            assert stable(g), (a, k)


def test_mpc_block_with_delay_compensation_equals_the_runtime_law(aerosonde, aerosonde_model, trim_25ms, lin_25):
    """The comparison's MPC predicts one sample ahead under the command already issued: its linear block (with
    ``delay_compensation``) simulated on the same small deviations gives the runtime's commands, two samples from
    reset (the second one through the integrators and the previous-input memory), to solver tolerance (tight OSQP,
    no active constraint, raw airspeed: the filter's block is checked elsewhere)."""
    from fwctl.design.airspeed_filter import AirspeedFilterSettings
    from fwctl.design.analysis.blocks import mpc_block
    from fwctl.model.state import Obs
    from fwctl.sim.plant import observation

    base = make_controller("mpc", aerosonde, trim_25ms, model=aerosonde_model, lin=lin_25)
    settings = dataclasses.replace(_tight(base.settings), delay_compensation=True)
    ctrl = MPCController(lin_25, settings, airspeed_filter=AirspeedFilterSettings(omega=math.inf))
    blk = mpc_block(ctrl.mpc, delay_compensation=True)
    plain = mpc_block(ctrl.mpc)
    tp = trim_25ms
    w0 = np.zeros(6)
    y0 = observation(aerosonde_model, tp.x, w0)
    ref0 = np.array([-tp.x[2], y0[Obs.CHI], tp.Va, 0.0])
    rng = np.random.default_rng(5)
    ctrl.reset()
    x_blk = np.zeros(blk.nstates)
    for _ in range(2):
        x = tp.x.copy()
        x[2:12] += rng.normal(size=10) * np.array([0.3, 0.2, 0.05, 0.05, 0.005, 0.004, 0.005, 0.003, 0.003, 0.003])
        y = observation(aerosonde_model, x, w0)
        ref = ref0 + np.array([0.5, 0.004, 0.1, 0.0])
        du_run = ctrl.step(0.0, y, ref) - tp.u
        dev = {n: y[getattr(Obs, n.upper())] - y0[getattr(Obs, n.upper())] for n in MEASURED}
        dev |= dict(zip(REFERENCES, ref - ref0, strict=True))
        v = np.array([dev[n] for n in blk.input_labels])
        du_blk = np.asarray(blk.C) @ x_blk + np.asarray(blk.D) @ v
        x_blk = np.asarray(blk.A) @ x_blk + np.asarray(blk.B) @ v
        order = [list(INPUT_NAMES).index(o) for o in blk.output_labels]
        assert np.abs(du_blk - du_run[order]).max() < 1e-7
        assert ctrl.mpc.last_info["status"] == "solved"
    assert np.abs(np.asarray(plain.D) - np.asarray(blk.D)).max() > 1e-3  # the compensation changes the law


# -- the PID's blocks and the airspeed filter's block: automatic differentiation of the one law ----------------
#: (aircraft, airspeed [m/s], turn radius [m]) of the operating points: level flight and a climbing turn (the
#: Euler-rate feedback and the filter's rotation linearized away from wings level).
BLOCK_TRIMS = (("aerosonde", 25.0, 200.0), ("cessna172", 55.0, 600.0), ("x8", 18.0, 150.0))


def _block_trims():
    from fwctl.model.dynamics import Model
    from fwctl.model.params import load_aircraft

    for name, va, radius in BLOCK_TRIMS:
        ac = load_aircraft(name)
        m = Model(ac)
        yield name, ac, trim(m, va, altitude=100.0)
        yield name, ac, trim(m, va, gamma=0.05, R=radius, altitude=100.0)


def _same_block(ad, hand):
    """Labels equal; A, B, C, D equal to 1e-9 relative to the matrix's largest entry (at least 1)."""
    assert (ad.state_labels, ad.input_labels, ad.output_labels, ad.dt, ad.name) == (
        hand.state_labels, hand.input_labels, hand.output_labels, hand.dt, hand.name)  # fmt: skip
    for m in "ABCD":
        a, h = getattr(ad, m), getattr(hand, m)
        assert a.shape == h.shape
        assert float(np.max(np.abs(a - h), initial=0.0)) <= 1e-9 * max(1.0, float(np.max(np.abs(h), initial=0.0)))


def test_pid_blocks_equal_the_hand_linearization():
    # The blocks by automatic differentiation of the law (fwctl.design.pid_law) against the hand linearization the
    # analysis used before (tests/pid_reference.py), for both rudder modes, with and without prefilters, at two
    # sample periods, level and in a climbing turn, on the three aircraft: equal to 1e-9 (measured: ~1e-16).
    from pid_reference import ReferencePID, pid_blocks_reference

    from fwctl.design.analysis.blocks import pid_blocks
    from fwctl.design.pid import PIDController
    from fwctl.design.pid_design import PIDDesign, design_pid

    n = 0
    for _, ac, tp in _block_trims():
        for design, dt in ((PIDDesign(), 0.01), (PIDDesign(rudder="sideslip"), 0.02), (PIDDesign(prefilter=False,
                           rudder="sideslip"), 0.01), (PIDDesign(prefilter=False), 0.05)):  # fmt: skip
            g = design_pid(ac, tp, design)
            ad = pid_blocks(PIDController(ac, tp, g, dt), tp.x)
            hand = pid_blocks_reference(ReferencePID(ac, tp, g, dt), tp.x)
            for a, h in zip(ad, hand, strict=True):
                _same_block(a, h)
                n += 1
    assert n == 2 * 4 * 2 * len(BLOCK_TRIMS)


def test_airspeed_filter_block_equals_the_hand_linearization():
    # the filter's block by automatic differentiation of filter_step against its hand linearization
    from pid_reference import ReferenceAirspeedFilter, airspeed_filter_block_reference

    from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
    from fwctl.design.analysis.blocks import airspeed_filter_block

    for _, _, tp in _block_trims():
        for settings, dt in ((AirspeedFilterSettings(), 0.01), (AirspeedFilterSettings(omega=0.3), 0.05)):
            for velocity in (False, True):
                ad = airspeed_filter_block(AirspeedFilter(dt, settings), tp.x, velocity)
                hand = airspeed_filter_block_reference(ReferenceAirspeedFilter(dt, settings), tp.x, velocity)
                _same_block(ad, hand)
