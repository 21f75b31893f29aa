"""Trim: seed 001's trimmed condition (docs/seed-notes.md section 3.6), equilibria, turns, climbs, an envelope sweep."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import load_reference

from fwctl.model.aero import density
from fwctl.model.dynamics import Model
from fwctl.model.state import Ctrl, X
from fwctl.model.trim import RESIDUAL_TOL, TrimError, trim


def test_cessna_seed_trim_reproduces_eq_127(cessna_seed, cessna):
    """Seed 001 eq 127: u0 = (-0.0032115, 0, 0, 0.6792) at 62.3866 m/s, 1524 m, with alpha = theta = 0.

    The printed table was made with negated drag slopes (docs/seed-notes.md section 6.2): the variant reproduces it;
    tolerance: half a unit of the last printed digit.
    """
    ref = load_reference("seed001_cessna172.toml")["trim"]
    tp = trim(cessna_seed, ref["Va"], altitude=ref["altitude"])
    assert tp.u[Ctrl.ELEVATOR] == pytest.approx(float(ref["delta_e"]), abs=5e-8)
    assert tp.u[Ctrl.THROTTLE] == pytest.approx(float(ref["delta_t"]), abs=5e-5)
    assert tp.u[Ctrl.AILERON] == 0.0 and tp.u[Ctrl.RUDDER] == 0.0
    # 62.3866 m/s is the speed at which the aircraft trims at alpha = 0 (printed to 4 decimals: |alpha| ~ 1e-7)
    assert abs(tp.alpha) < 1e-6 and abs(tp.theta) < 1e-6
    assert float(density(cessna, 1524.0)) == pytest.approx(float(ref["rho"]), abs=5e-5)
    assert tp.residual <= RESIDUAL_TOL


def test_cessna_physical_trim(cessna):
    """docs/seed-notes.md section 6.2: with eq 101 as printed (drag rising with alpha and elevator) the trim is
    delta_e = -0.0031648, delta_t = 0.67085 (quoted to 5 significant digits)."""
    ref = load_reference("seed001_cessna172.toml")["physical"]
    tp = trim(cessna, 62.3866, altitude=1524.0)
    assert tp.u[Ctrl.ELEVATOR] == pytest.approx(ref["delta_e"], abs=5e-8)
    assert tp.u[Ctrl.THROTTLE] == pytest.approx(ref["delta_t"], abs=5e-6)


def test_cg_offset_moments_matter(cessna_seed):
    """docs/seed-notes.md section 6.2: without the CG-offset moments (eqs 116-118) the trim elevator is ~ -0.0125."""
    import dataclasses

    geo = dataclasses.replace(cessna_seed.geometry, cg_mac=0.25, z_cg=0.0)
    tp = trim(dataclasses.replace(cessna_seed, geometry=geo), 62.3866, altitude=1524.0)
    assert tp.u[Ctrl.ELEVATOR] == pytest.approx(-0.0125, abs=5e-4)


def test_linear_thrust_law_gives_half_throttle(cessna_seed):
    """docs/seed-notes.md section 6.2: the linear thrust law, eq 119, trims near delta_t = 0.50 instead of 0.6792."""
    import dataclasses

    ac = dataclasses.replace(cessna_seed, propulsion=dataclasses.replace(cessna_seed.propulsion, type="thrust_linear"))
    tp = trim(ac, 62.3866, altitude=1524.0)
    assert tp.u[Ctrl.THROTTLE] == pytest.approx(0.50, abs=0.01)


@pytest.mark.parametrize(
    ("name", "Va", "gamma", "R", "alt"),
    [
        ("aerosonde", 25.0, 0.0, math.inf, 100.0),
        ("aerosonde", 25.0, math.radians(5), 200.0, 100.0),
        ("aerosonde", 20.0, math.radians(-3), -150.0, 100.0),
        ("cessna172", 62.3866, 0.0, math.inf, 1524.0),
        ("cessna172", 55.0, 0.0, -800.0, 1000.0),
    ],
)
def test_trim_is_an_equilibrium_and_flies_the_requested_path(request, name, Va, gamma, R, alt):
    """Simulated 30 s from the trim (RK4, 100 Hz), Va and gamma hold and a turn flies a circle of radius R.

    Tolerances: the trim residual is 1e-9, so drift comes from RK4 error and from slowly unstable modes
    (Aerosonde spiral, time to double ~8 s): we bound it loosely enough for those (Va within 0.05 m/s, gamma
    within 0.1 deg, radius within 0.5 %). Climbs are checked on the constant-density Aerosonde: in the ISA a
    climbing trim is an equilibrium only at its own altitude (the density falls ~1 % per 100 m).
    """
    m = Model(request.getfixturevalue("aerosonde" if name == "aerosonde" else "cessna"))
    tp = trim(m, Va, gamma=gamma, R=R, altitude=alt)
    assert tp.residual <= RESIDUAL_TOL
    assert tp.iterations < 20
    n, dt = 3000, 0.01
    Xs = m.simulate(tp.x, np.tile(tp.u, (n, 1)), dt)
    Y = np.array([np.asarray(m.h(x, np.zeros(6))).ravel() for x in Xs[::50]])
    assert np.max(np.abs(Y[:, 16] - Va)) < 0.05
    assert np.max(np.abs(Y[:, 14] - gamma)) < math.radians(0.1)
    if math.isfinite(R):
        pn, pe = Xs[:, X.PN], Xs[:, X.PE]
        # centre of the circle: to the right of the initial velocity for R > 0
        chi0 = Y[0, 15]
        cn, ce = -R * math.sin(chi0), R * math.cos(chi0)
        radius = np.hypot(pn - cn, pe - ce)
        np.testing.assert_allclose(radius, abs(R), rtol=5e-3)
        # right-hand orbit: psi increases for R > 0
        assert np.sign(tp.psi_dot) == np.sign(R)
        assert tp.psi_dot == pytest.approx(Va * math.cos(gamma) / R, rel=1e-9)


def test_left_and_right_turns_mirror(aerosonde_model):
    r = trim(aerosonde_model, 22.0, R=120.0)
    left = trim(aerosonde_model, 22.0, R=-120.0)
    assert left.phi == pytest.approx(-r.phi, abs=0.02)  # propeller torque breaks the symmetry slightly
    assert r.phi > 0 and left.phi < 0


@pytest.mark.parametrize(
    ("name", "kwargs", "limit"),
    [
        ("aerosonde", dict(Va=8.0), "stall"),
        ("aerosonde", dict(Va=25.0, gamma=0.4), "throttle_max"),
        ("aerosonde", dict(Va=40.0), "throttle_max"),
        ("aerosonde", dict(Va=25.0, R=10.0), "bank"),
        ("aerosonde", dict(Va=17.0, R=150.0), "elevator"),
        ("cessna172", dict(Va=62.0, gamma=-0.2, altitude=1000.0), "throttle_min"),
        ("cessna172", dict(Va=62.0, gamma=0.2, altitude=1000.0), "throttle_max"),
        ("cessna172", dict(Va=20.0, altitude=1000.0), "stall"),
        ("aerosonde", dict(Va=-3.0), "request"),
    ],
)
def test_infeasible_requests_raise_trim_error(request, name, kwargs, limit):
    m = request.getfixturevalue("aerosonde_model" if name == "aerosonde" else "cessna_model")
    with pytest.raises(TrimError) as ei:
        trim(m, **kwargs)
    assert ei.value.limit == limit
    assert "limit: " + limit in str(ei.value)


def test_seed_project_trim_needs_more_than_full_elevator(aerosonde_model):
    """Seed 002's project (docs/seed-notes.md section 4.13): 17 m/s on a 150 m orbit. With the 2025 parameters the trim
    needs delta_e = -0.438 rad, just beyond the 25 deg (0.4363 rad) limit: it is reported, not hidden."""
    tp = trim(aerosonde_model, 17.0, R=150.0, enforce_limits=False)
    assert tp.saturated(aerosonde_model.aircraft) == ["delta_e"]
    assert tp.u[Ctrl.ELEVATOR] == pytest.approx(-0.438, abs=1e-3)
    assert tp.residual <= RESIDUAL_TOL


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_envelope_sweep_converges_or_raises(request, name):
    """Every point of a sweep (Va near stall to max, gamma +-10 deg, turns down to the tightest radius both ways)
    either converges to 1e-9 with inputs within limits and alpha below alpha_max, or raises TrimError."""
    m = request.getfixturevalue("aerosonde_model" if name == "aerosonde" else "cessna_model")
    ac = m.aircraft
    alt = 100.0 if name == "aerosonde" else 1500.0
    ok = fail = 0
    for Va in np.linspace(0.8 * ac.limits.Va_min, ac.limits.Va_max * 1.1, 7):
        for gamma in np.radians([-10, -5, 0, 5, 10]):
            for R in (math.inf, 4 * Va**2 / 9.81, Va**2 / 9.81, -Va**2 / 9.81, 0.3 * Va**2 / 9.81):
                try:
                    tp = trim(m, float(Va), gamma=float(gamma), R=float(R), altitude=alt)
                except TrimError as exc:
                    assert exc.limit in {"stall", "throttle_max", "throttle_min", "elevator", "aileron", "rudder",
                                         "bank", "convergence"}  # fmt: skip
                    fail += 1
                    continue
                ok += 1
                f = m.xdot(tp.x, tp.u)
                assert np.max(np.abs(f[3:6])) < 1e-8 and np.max(np.abs(f[9:12])) < 1e-8
                assert np.all(tp.u >= ac.limits.u_min - 1e-12) and np.all(tp.u <= ac.limits.u_max + 1e-12)
                assert tp.alpha <= ac.aero.alpha_max
                assert np.hypot(np.hypot(tp.x[3], tp.x[4]), tp.x[5]) == pytest.approx(Va, rel=1e-9)
    assert ok > 20 and fail > 5


@pytest.mark.parametrize("wind", [(0.0, 5.0, 0.0), (-5.0, 0.0, 0.0), (3.0, -4.0, 0.5)])
def test_trim_in_a_steady_wind_is_the_air_mass_equilibrium(aerosonde_model, trim_25ms, wind):
    """Air-relative trim unchanged by the wind (same Va, alpha, beta, attitude but heading, inputs); heading
    crabbed so that the ground course is the requested one; ground-relative position rates = air + wind;
    the one model in that wind is at rest (1e-9: the trim tolerance)."""
    from fwctl.model.dynamics import air_data
    from fwctl.model.frames import rotation_body_to_ned

    tp = trim(aerosonde_model, 25.0, altitude=100.0, wind=wind, course=0.0)
    w6 = np.concatenate([wind, np.zeros(3)])
    assert tp.residual <= RESIDUAL_TOL
    xd = aerosonde_model.xdot(tp.x, tp.u, w6)
    np.testing.assert_allclose(xd[[X.U, X.V, X.W, X.PHI, X.THETA, X.PSI, X.P, X.Q, X.R]], 0.0, atol=RESIDUAL_TOL)
    np.testing.assert_allclose(tp.xdot, xd, atol=1e-12)
    va, alpha, beta, _ = air_data(tp.x, w6)
    assert abs(va - 25.0) < 1e-9 and abs(alpha - trim_25ms.alpha) < 1e-9 and abs(beta) < 1e-9
    np.testing.assert_allclose(tp.u, trim_25ms.u, atol=1e-12)
    assert tp.x[X.PHI] == trim_25ms.x[X.PHI] and tp.x[X.THETA] == trim_25ms.x[X.THETA]
    # ground course 0, heading = -crab; position rates: the air-relative velocity plus the wind
    assert abs(tp.course) < 1e-12 and abs(tp.xdot[X.PE]) < 1e-9
    Rm = np.array(rotation_body_to_ned(tp.x[X.PHI], tp.x[X.THETA], tp.x[X.PSI]))
    v_air_ned = Rm @ (tp.x[[X.U, X.V, X.W]] - Rm.T @ np.asarray(wind))
    np.testing.assert_allclose(tp.xdot[[X.PN, X.PE, X.PD]], v_air_ned + np.asarray(wind), atol=1e-12)
    # the wind triangle closes: the air-relative track points upwind by asin(crosswind / Vh) (course 0,
    # so the crosswind is the east wind); the crab angle is course minus heading
    vh = math.hypot(v_air_ned[0], v_air_ned[1])
    assert abs(vh * math.sin(-math.atan2(v_air_ned[1], v_air_ned[0])) - wind[1]) < 1e-9
    assert abs(tp.crab + tp.x[X.PSI]) < 1e-12
    if wind == (0.0, 5.0, 0.0):  # 5 m/s crosswind at 25 m/s: crab asin(5 / Vh) = 11.54 deg
        assert abs(math.degrees(tp.crab) - 11.54) < 0.01
    if wind == (-5.0, 0.0, 0.0):  # 5 m/s headwind: ground speed Vh - 5, no crab (2.7e-5 rad: the trim bank)
        assert abs(tp.xdot[X.PN] - (vh - 5.0)) < 1e-9 and abs(tp.crab) < 1e-4
    # air-relative climb: the vertical wind sinks the ground path (gamma is air-relative)
    assert abs(-tp.xdot[X.PD] - (25.0 * math.sin(tp.gamma) - wind[2])) < 1e-9


def test_trim_in_wind_rejects_what_is_no_equilibrium(aerosonde_model):
    with pytest.raises(TrimError, match="turn") as e:  # a steady turn in a horizontal wind
        trim(aerosonde_model, 25.0, R=300.0, altitude=100.0, wind=(0.0, 5.0, 0.0))
    assert e.value.limit == "request"
    with pytest.raises(TrimError, match="crosswind") as e:
        trim(aerosonde_model, 25.0, altitude=100.0, wind=(0.0, 30.0, 0.0), course=0.0)
    assert e.value.limit == "request"
    with pytest.raises(TrimError, match="headwind"):
        trim(aerosonde_model, 25.0, altitude=100.0, wind=(-30.0, 0.0, 0.0), course=0.0)
    with pytest.raises(TrimError, match="wind must be 3 finite"):
        trim(aerosonde_model, 25.0, altitude=100.0, wind=(0.0, math.nan, 0.0))
    # a vertical wind alone does not rotate with the heading: a turn in it is an equilibrium
    tp = trim(aerosonde_model, 25.0, R=300.0, altitude=100.0, wind=(0.0, 0.0, 1.0))
    assert tp.residual <= RESIDUAL_TOL


def test_linearization_in_a_steady_wind_matches_finite_differences(aerosonde_model):
    """In a crosswind the heading enters the dynamics (the body-axis wind rotates with psi): the linear
    model of a wind trim is taken in that wind (central differences of the one model, 1e-6)."""
    from fwctl.model.linearize import linearize

    wind = (0.0, 5.0, 0.0)
    tp = trim(aerosonde_model, 25.0, altitude=100.0, wind=wind, course=0.0)
    lin = linearize(aerosonde_model, tp)
    w6 = np.concatenate([wind, np.zeros(3)])
    h = 1e-6
    for j in (X.U, X.V, X.PSI):
        dx = np.zeros(12)
        dx[j] = h
        fd = (aerosonde_model.xdot(tp.x + dx, tp.u, w6) - aerosonde_model.xdot(tp.x - dx, tp.u, w6)) / (2 * h)
        np.testing.assert_allclose(lin.A[:, j], fd, atol=1e-6)
    assert np.abs(lin.A[[X.U, X.V], X.PSI]).max() > 0.1  # the wind term is there
    assert abs(lin.y0[lin.output_names.index("va")] - 25.0) < 1e-9  # outputs in the wind too
    assert abs(lin.y0[lin.output_names.index("chi")]) < 1e-9
