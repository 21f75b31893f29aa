"""Full-state EKF: accuracy on seeded flights, chi-square consistency, GPS outage, Joseph form, equivalence.

Every flight is the model itself (``Model.step``, RK4 at 100 Hz) from a trim, sampled by the
:class:`SensorSuite`, with the inputs known to the filter (open loop: trim inputs plus doublets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.stats import chi2

from fwctl.bench.ekf import measure_ekf_step, record_sequence
from fwctl.estimation import EKF, EKFSettings, Estimator, FilterpyEKF, SensorParams, SensorSuite, Truth
from fwctl.estimation.ekf import NEES_DOF
from fwctl.estimation.ekf_model import NE, functions
from fwctl.estimation.truth import TruthEstimator, obs_vector
from fwctl.model.dynamics import Model, air_data
from fwctl.model.frames import NUMPY, rotation_body_to_ned
from fwctl.model.params import load_aircraft
from fwctl.model.state import NOBS, NW, NX, Ctrl, Obs, X
from fwctl.model.trim import trim
from fwctl.model.wind import WindField, wind_series

DT = 0.01
ERR_KEYS = ("phi", "theta", "psi", "chi", "pn", "pe", "h", "Va")


@pytest.fixture(scope="module")
def models():
    return {name: Model(load_aircraft(name)) for name in ("aerosonde", "cessna172")}


@dataclass
class Flight:
    t: np.ndarray  # (n,)
    err: dict[str, np.ndarray]  # estimate minus truth per ERR_KEYS
    psi_true: np.ndarray
    sigma_h: np.ndarray  # horizontal position std from P [m]
    min_eig: np.ndarray  # smallest eigenvalue of P, sampled every 0.5 s
    symmetric: bool
    stats: dict


def _doublets(t: float, u0: np.ndarray) -> np.ndarray:
    u = u0.copy()
    u[Ctrl.ELEVATOR] += 0.03 * (5 <= t < 6) - 0.03 * (6 <= t < 7)
    u[Ctrl.AILERON] += 0.02 * (10 <= t < 11) - 0.02 * (11 <= t < 12)
    return u


DEFAULT_SENSORS = SensorParams()
DEFAULT_SETTINGS = EKFSettings()


def fly(model, Va, alt, R, T, seed, *, level="none", steady=(4.0, -3.0, 0.0), doublets=False, psi0=0.0,
        sensors=DEFAULT_SENSORS, settings=DEFAULT_SETTINGS) -> Flight:  # fmt: skip
    """Open-loop flight from a trim flown in the steady wind (the trim's air-relative velocity plus the wind).

    The truth does not depend on the filter (open loop, the inputs a function of time), so it is computed first,
    in one call: ``Model.rk4`` accumulated over the run (CasADi ``mapaccum``) and ``Model.f`` mapped over its
    samples, the same functions as ``Model.step`` / ``Model.xdot`` called step by step (the same numbers).
    """
    tp = trim(model, Va, R=R, altitude=alt)
    n = int(round(T / DT)) + 1
    t = np.arange(n) * DT
    W = wind_series(WindField.from_level(level, alt, steady_ned=steady, seed=seed), t, Va)
    suite = SensorSuite(model.aircraft, sensors, np.random.default_rng(seed))
    ekf = EKF(model, sensors, settings)
    x = tp.x.copy()
    x[X.PSI] = psi0
    Rb = rotation_body_to_ned(x[X.PHI], x[X.THETA], x[X.PSI])
    x[X.U : X.W + 1] += np.array(Rb).T @ np.asarray(steady)  # steady flight relative to the air mass
    # U[k]: the input in effect at sample k, applied over the step that ended there (the trim's at k = 0)
    U = np.array([tp.u] + [_doublets(tk, tp.u) if doublets else tp.u for tk in t[:-1]])
    Xs = np.empty((n, NX))
    Xs[0] = x
    Xs[1:] = np.asarray(model.rk4.mapaccum(n - 1)(x, U[1:].T, W[:-1].T, np.full((1, n - 1), DT))).T
    Xd = np.asarray(model.f.map(n)(Xs.T, U.T, W.T)).T.copy()
    ekf.reset(x, U[0])  # the filter starts at the true state but does not know the wind
    err = {k: np.empty(n) for k in ERR_KEYS}
    psi, sig, eig, sym = np.empty(n), np.empty(n), [], True
    for k in range(n):
        x = Xs[k]
        meas = suite.measure(t[k], x, Xd[k], W[k])
        ekf.step(t[k], meas, U[k])
        for key, v in ekf.errors(x, W[k]).items():
            err[key][k] = v
        psi[k] = x[X.PSI]
        P = ekf.P
        sig[k] = math.sqrt(P[0, 0] + P[1, 1])
        if k % 50 == 0:
            eig.append(np.linalg.eigvalsh(P)[0])
            sym = sym and bool(np.array_equal(P, P.T))
    return Flight(t, err, psi, sig, np.array(eig), sym, ekf.stats())


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


CASES = {
    # id: (aircraft, Va, altitude, R, doublets)
    "aerosonde-level-doublets": ("aerosonde", 25.0, 100.0, math.inf, True),
    "aerosonde-turn-R300": ("aerosonde", 25.0, 100.0, 300.0, False),
    "cessna-level-doublets": ("cessna172", 62.3866, 1524.0, math.inf, True),
    "cessna-turn-R1000": ("cessna172", 62.3866, 1524.0, 1000.0, False),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_accuracy_in_steady_wind(models, case):
    # 60 s, steady wind (4, -3) m/s unknown to the filter at start, seed 1. Reached (RMS over the run,
    # second-order update): roll 0.05-0.08 deg, pitch 0.05-0.07 deg, heading 0.04 deg, course 0.05-0.11
    # deg, horizontal position 0.12-0.20 m, Va 0.03-0.04 m/s (first-order before: roll up to 0.23, pitch
    # up to 0.17 deg; the model is exact, so the filter's dead reckoning is good).
    # Bounds from the brief: 1 deg, 1 deg, 3 deg, 3 deg, 3 m; Va 0.5 m/s.
    name, Va, alt, R, doublets = CASES[case]
    psi0 = 3.0 if case == "aerosonde-turn-R300" else 0.0
    f = fly(models[name], Va, alt, R, 60.0, seed=1, doublets=doublets, psi0=psi0)
    e = f.err
    assert math.degrees(rms(e["phi"])) < 1.0
    assert math.degrees(rms(e["theta"])) < 1.0
    assert math.degrees(rms(e["psi"])) < 3.0
    assert math.degrees(rms(e["chi"])) < 3.0
    assert rms(np.hypot(e["pn"], e["pe"])) < 3.0
    assert rms(e["Va"]) < 0.5
    assert f.stats["gps_updates"] == 301
    if case == "aerosonde-turn-R300":
        # starting at psi = 3 rad, the orbit passes psi = pi at t = 1.7 s, where the filter's wrapped
        # heading jumps to -pi (the plant's psi is not wrapped): the wrapped heading error stays small
        assert f.psi_true.max() > np.pi
        assert math.degrees(np.max(np.abs(e["psi"]))) < 1.0


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_accuracy_in_light_turbulence(models, name):
    # Dryden "light" turbulence plus the steady wind, level flight with doublets, 60 s, seed 2. The gust
    # states are tuned to the Dryden band of the altitude (low: L = 200 m, sigma ~1 m/s; medium: L = 533 m,
    # sigma 1.5 m/s). Reached (RMS over the run, second-order update): Aerosonde roll 0.17, pitch 0.12
    # deg; Cessna roll 0.31, pitch 0.22 deg (after 10 s: 0.08-0.15 deg); heading 0.04, course 0.08-0.22
    # deg; position 0.2-0.3 m. First-order before: Aerosonde 0.31 / 0.52, Cessna 0.70 / 0.22 deg, the
    # first ~10 s dominated by the start-up overconfidence while the wind/gust split converges.
    # Bounds: 1 deg attitude, 3 deg heading/course, 3 m position.
    if name == "aerosonde":
        Va, alt, st = 25.0, 100.0, EKFSettings(gust_length=200.0, gust_std=1.0)
    else:
        Va, alt, st = 62.3866, 1524.0, EKFSettings(gust_length=533.0, gust_std=1.5)
    f = fly(models[name], Va, alt, math.inf, 60.0, seed=2, level="light", doublets=True, settings=st)
    e = f.err
    assert math.degrees(rms(e["phi"])) < 1.0
    assert math.degrees(rms(e["theta"])) < 1.0
    assert math.degrees(rms(e["psi"])) < 3.0
    assert math.degrees(rms(e["chi"])) < 3.0
    assert rms(np.hypot(e["pn"], e["pe"])) < 3.0


@pytest.fixture(scope="module")
def outage_flight(models):
    # Aerosonde in light turbulence and a (4, -3) m/s wind, no GPS for 20 <= t < 40 s, 60 s, seed 5.
    sp = SensorParams(gps_outage=(20.0, 40.0))
    return fly(models["aerosonde"], 25.0, 100.0, math.inf, 60.0, seed=5, level="light", sensors=sp)


def test_gps_outage_degrades_gracefully_and_recovers(outage_flight):
    # Reached (seed 5): before the outage |err| <= 0.36 m with sigma 0.73 m; during it the error grows to
    # 7.5 m while sigma grows to 17.7 m (error/sigma <= 1.1); from 5 s after GPS returns |err| <= 2.5 m
    # (the GPS's own Gauss-Markov error, which the filter cannot separate from the drift accumulated
    # during the outage) with sigma 1.5 m. Roll error during the outage <= 0.23 deg.
    f = outage_flight
    horiz = np.hypot(f.err["pn"], f.err["pe"])
    before = f.t < 20.0
    during = (f.t >= 20.0) & (f.t < 40.0)
    after = f.t >= 45.0
    assert f.stats["gps_updates"] == 201  # 0..19.8 s and 40..60 s at 5 Hz
    assert horiz[during].max() > 3 * horiz[before].max()  # the error really grows without GPS
    assert f.sigma_h[during].max() > 5 * f.sigma_h[before].max()  # and the filter knows it
    # bounded and consistent: never beyond 3 sigma of the filter's own covariance, never beyond 30 m
    assert np.all(horiz[during] < 3 * f.sigma_h[during])
    assert horiz[during].max() < 30.0
    # recovery within 5 s of the GPS's return
    assert horiz[after].max() < 4.0
    assert f.sigma_h[after].max() < 2.0
    # attitude is not affected by the outage (gyros, accelerometers and air data still update it)
    assert math.degrees(np.max(np.abs(f.err["phi"][during]))) < 2.0


def test_joseph_form_keeps_covariance_symmetric_positive_definite(outage_flight):
    # Sampled every 0.5 s over the outage flight: P is exactly symmetric (the fused update assembles it
    # from its upper triangle) and its smallest eigenvalue stays positive. Reached: min eig 6.8e-7
    # (std 8e-4 in some combination of body rates after a gyro update).
    f = outage_flight
    assert f.symmetric
    assert np.all(f.min_eig > 0)


def _stated_intensities(settings):
    """The process-noise variances per second of the 12 states and the 2 wind states, computed here from the
    settings' stated standard deviations (not by the filter's own ``process_intensities()``), so that the truth's
    noise is drawn independently of the code under test: a wrong Q in the filter moves the NEES."""
    stds = [settings.position_noise_std] * 3 + [settings.velocity_noise_std] * 3 + [settings.angle_noise_std] * 3
    stds += [settings.rate_noise_std] * 3 + [settings.wind_noise_std] * 2
    return np.square(np.array(stds))


def _matched_monte_carlo(model, settings, M, T, seed0=100, truth_settings=None):
    """NEES of M seeded runs of a matched model: (t, nees (M, n) 17 dof, attitude (phi, theta) NEES (M, n)).

    The truth gets the noise models the settings state (``truth_settings``, default the filter's): additive
    white noise with intensities from :func:`_stated_intensities` on the 12 states after each RK4 step,
    random-walk steady wind, first-order Gauss-Markov gusts with the stated sigma and L / Va; the initial
    errors of the 12 states, the wind and the gusts are drawn from the filter's P0 (the default one: 0.5 m/s,
    2 deg, 3 m/s wind, 1 m/s gusts). Aerosonde in a 300 m turn.

    The M runs advance side by side: one call of the model's RK4 step (and of f, for the accelerometers)
    mapped over the M truths per time step instead of M calls of ``Model.step`` / ``Model.xdot`` (the same
    CasADi function evaluated column by column: the same numbers). Each run keeps its own random streams
    (truth seed0 + run, sensors seed0 + 900 + run), drawn in the order of a run flown alone.
    """
    tp = trim(model, 25.0, R=300.0)
    sp = SensorParams()
    qc = _stated_intensities(settings if truth_settings is None else truth_settings)
    n = int(round(T / DT)) + 1
    nees, att = np.empty((M, n)), np.empty((M, n))
    rk4, f = model.rk4.map(M), model.f.map(M)
    u = tp.u
    U = np.repeat(u[:, None], M, axis=1)
    rngs = [np.random.default_rng(seed0 + run) for run in range(M)]
    suites = [SensorSuite(model.aircraft, sp, np.random.default_rng(seed0 + 900 + run)) for run in range(M)]
    ekfs = [EKF(model, sp, settings) for _ in range(M)]
    xs, ws = [tp.x.copy() for _ in range(M)], [np.zeros(NW) for _ in range(M)]
    for run in range(M):
        e0 = np.sqrt(np.diag(ekfs[run].initial_covariance())) * rngs[run].standard_normal(NE)
        ws[run][0:2], ws[run][3:6] = e0[12:14], e0[14:17]
        ekfs[run].reset(xs[run] + e0[:12], u)
    for k in range(n):
        if k:
            Xn = np.asarray(rk4(np.column_stack(xs), U, np.column_stack(ws), DT))
            for run in range(M):
                rng, w = rngs[run], ws[run]
                x = xs[run] = Xn[:, run] + np.sqrt(qc[:12] * DT) * rng.standard_normal(12)
                w[0:2] += np.sqrt(qc[12:14] * DT) * rng.standard_normal(2)
                kg = float(air_data(x, w, NUMPY)[0]) / settings.gust_length
                w[3:6] = math.exp(-kg * DT) * w[3:6] + settings.gust_std * math.sqrt(-math.expm1(-2 * kg * DT)) * (
                    rng.standard_normal(3)
                )
        Xd = np.asarray(f(np.column_stack(xs), U, np.column_stack(ws))).T.copy()  # row r: xdot of run r
        for run in range(M):
            ekf, x, w = ekfs[run], xs[run], ws[run]
            ekf.step(k * DT, suites[run].measure(k * DT, x, Xd[run], w), u)
            nees[run, k] = ekf.nees(x, w)
            e = ekf.x[X.PHI : X.THETA + 1] - x[X.PHI : X.THETA + 1]
            att[run, k] = e @ np.linalg.solve(ekf.P[X.PHI : X.THETA + 1, X.PHI : X.THETA + 1], e)
    return np.arange(n) * DT, nees, att


def test_nees_within_chi_square_bounds(models):
    # Standard NEES test (Bar-Shalom, Li & Kirubarajan 2001, sec. 5.4) on a matched model with the
    # default P0, M = 24 seeded runs of 20 s, NEES sampled every 0.1 s after a 2 s burn-in (181
    # instants). Per instant, M * ANEES ~ chi2(n M) for a consistent filter, n = 17 (12 states, wind,
    # gusts) or 2 (phi, theta): the two-sided 95 % band is chi2.ppf([0.025, 0.975], n M) / M, i.e.
    # [14.75, 19.41] and [1.28, 2.88].
    # (1) 17 dof: fraction of instants inside the band, expected 95 %. The instants are correlated (slow
    #     wind, gust and attitude errors), so the fraction from one seed set scatters: for this filter,
    #     over 2000 random 24-run subsets of a 128-run Monte-Carlo, median 92 %, 5th percentile 72 %.
    #     Threshold 0.85, a stated margin below 95 %. Reached with these seeds: 97.2 % (mean 17.11).
    # (2) Time average of the ANEES inside the same band, for 17 dof and for the attitude, treating each
    #     run as ONE independent sample (effective sample count M, conservative: the samples of one run
    #     are correlated over seconds, so chi2(n M K) / (M K) for K instants would be far too narrow).
    #     Over the random subsets the 24-run 17-dof time average ranges 15.1-17.7 (1-99 %), slightly
    #     below 17: the GPS-error states start at 0.5 m in P0 while the simulated GPS errors start at
    #     zero, and the GPS floor noise is not simulated, so position is conservatively modelled (pn, pe:
    #     e^2 / P ~ 0.3). Reached: 17.11 and attitude 2.59 (band [1.28, 2.88]).
    #     The attitude's per-instant fraction is not asserted: with 2 dof and errors correlated over the
    #     whole run, one run of 24 with a sustained 2.7-sigma roll error (runs 2 and 4 here: time averages
    #     7.7 and 6.6) moves the ANEES by 0.3; reached 69 % of instants in the band (bootstrap median
    #     100 %, 5th percentile 78 %). Over the 128 runs the attitude ANEES is 2.09 (roll e^2 / P 1.07-1.16
    #     after 2 s: about 10 % overconfident in roll, a residual of the first-order propagation).
    # Before the second-order update (the same Monte-Carlo, first-order EKF): time average ~97 (M = 64)
    # and 0 % of instants in the band; see test_first_order_filter_is_overconfident_with_default_p0.
    model = models["aerosonde"]
    M = 24
    t, nees, att = _matched_monte_carlo(model, EKFSettings(), M, 20.0)
    keep = (t >= 2.0 - 1e-9) & (np.arange(t.size) % 10 == 0)
    for dof, data in ((NEES_DOF, nees), (2, att)):
        anees = data[:, keep].mean(axis=0)
        lo, hi = chi2.ppf([0.025, 0.975], dof * M) / M
        avg = float(anees.mean())
        assert lo < avg < hi, f"{dof} dof: time-averaged ANEES {avg:.2f} outside [{lo:.2f}, {hi:.2f}]"
        if dof == NEES_DOF:
            inside = float(np.mean((anees > lo) & (anees < hi)))
            assert inside >= 0.85, f"{inside:.1%} of instants in [{lo:.2f}, {hi:.2f}] (mean {avg:.2f})"


def test_a_wrong_process_noise_moves_nees_out_of_its_band(models):
    """The NEES test sees a wrong Q: the filter assumes process noise 4x the truth's (intensities, i.e. its
    standard deviations doubled) or a quarter of it, on the same matched Monte-Carlo (M = 8, 8 s, NEES after
    2 s). Reached: matched 14.8, Q x4 12.5 (below) and Q / 4 29.9 (above) the 95 % band of chi2(17 M) / M,
    [13.2, 21.3]. The seeds are fixed; the margins (0.7 and 8.6) are far beyond a change of CPU."""
    model = models["aerosonde"]
    M = 8
    lo, hi = chi2.ppf([0.025, 0.975], NEES_DOF * M) / M
    base = EKFSettings()
    names = ("position_noise_std", "velocity_noise_std", "angle_noise_std", "rate_noise_std", "wind_noise_std")
    out = {}
    for k in (1.0, 2.0, 0.5):
        filt = replace(base, **{n: getattr(base, n) * k for n in names})
        t, nees, _ = _matched_monte_carlo(model, filt, M, 8.0, seed0=700, truth_settings=base)
        out[k] = float(nees[:, t >= 2.0 - 1e-9].mean())
    assert lo < out[1.0] < hi, out
    assert out[2.0] < lo and out[0.5] > hi, out


def test_first_order_filter_is_overconfident_with_default_p0(models):
    # The cause of the start-up overconfidence, and that the test above can fail: the accelerometers pin
    # the air-relative velocity v_b - R(attitude)^T wind - gusts (bilinear in attitude and wind) far
    # more precisely than the product of the attitude and wind errors; the first-order EKF ignores that
    # product. Same matched Monte-Carlo, M = 8, 5 s: reached ANEES (17 dof, 2-5 s) ~190 first-order vs
    # ~17 second-order. Gate: first-order above the 95 % band of chi2(17 M) / M, second-order inside.
    model = models["aerosonde"]
    M = 8
    lo, hi = chi2.ppf([0.025, 0.975], NEES_DOF * M) / M
    out = {}
    for so in (False, True):
        t, nees, _ = _matched_monte_carlo(model, EKFSettings(second_order=so), M, 5.0, seed0=500)
        out[so] = float(nees[:, t >= 2.0 - 1e-9].mean())
    assert out[False] > hi, out
    assert lo < out[True] < hi, out


def test_fast_filter_matches_filterpy_reference(models):
    # Same filter, three implementations: fused SX, fused compiled C, and filterpy's
    # ExtendedKalmanFilter with per-step CasADi Jacobians. 3 s of a turn in wind with an initial error
    # (16 GPS updates), default settings (second-order IMU update). Reached: max difference 2e-14 in the
    # Obs vector, 5e-14 in the state, 2e-15 in P (first-order, before: 6e-13, 2e-13, 1e-14).
    # Tolerance 1e-9:
    # Cholesky solve vs filterpy's explicit inverse differ by rounding, amplified by S's condition number.
    model = models["aerosonde"]
    tp = trim(model, 25.0, R=300.0)
    sp = SensorParams()
    filters = [EKF(model, sp, EKFSettings(backend="sx")), EKF(model, sp, EKFSettings(backend="compiled")),
               FilterpyEKF(model, sp)]  # fmt: skip
    suite = SensorSuite(model.aircraft, sp, np.random.default_rng(3))
    w = np.array([2.0, 1.0, 0.0, 0.3, 0.0, -0.2])
    x = tp.x.copy()
    x0 = x.copy()
    x0[X.PHI] += 0.03
    x0[X.PN] += 1.0
    for f in filters:
        f.reset(x0, tp.u)
    for k in range(301):
        if k:
            x = model.step(x, tp.u, DT, w)
        m = suite.measure(k * DT, x, model.xdot(x, tp.u, w), w)
        ys = [f.step(k * DT, m, tp.u) for f in filters]
        for y in ys[:2]:
            np.testing.assert_allclose(y, ys[2], rtol=0, atol=1e-9)
    for f in filters[:2]:
        np.testing.assert_allclose(f.P, filters[2].P, rtol=0, atol=1e-9)
        np.testing.assert_allclose(f.x, filters[2].x, rtol=0, atol=1e-9)
    assert [f.stats()["gps_updates"] for f in filters] == [16, 16, 16]
    assert filters[1].stats()["backend"] == "compiled" and filters[2].stats()["backend"] == "filterpy"


def test_jacobians_are_ad_of_the_model(models):
    # H_imu, H_gps from CasADi AD vs central differences of the same measurement functions (step 1e-6,
    # truncation ~1e-10, rounding ~1e-8 relative to the largest entry: tolerance 1e-6 of that scale).
    model = models["aerosonde"]
    fn = functions(model)
    tp = trim(model, 25.0, R=300.0)
    x = np.zeros(NE)
    x[:12] = tp.x
    x[12:17] = (2.0, -1.0, 0.3, 0.2, -0.1)
    pi = np.array([1e-5, 6e-4, 100.0, 4.0, 3e-5, 0.1])
    pg = np.array([0.0025, 0.0025, 0.0025])
    pp = np.concatenate([[DT], np.full(14, 1e-3), [1 / 1100], [20.0, 20.0, 80.0], [1.0, 200.0]])

    def fd(f, xc, h=1e-6):
        cols = []
        for i in range(NE):
            d = np.zeros(NE)
            d[i] = h
            cols.append((np.asarray(f(xc + d)).ravel() - np.asarray(f(xc - d)).ravel()) / (2 * h))
        return np.array(cols).T

    H = np.asarray(fn.hx_imu(x, tp.u, pi)[1])
    np.testing.assert_allclose(H, fd(lambda xx: fn.hx_imu(xx, tp.u, pi)[0], x), rtol=0, atol=1e-6 * np.abs(H).max())
    Hg = np.asarray(fn.hx_gps(x, pg)[1])
    np.testing.assert_allclose(Hg, fd(lambda xx: fn.hx_gps(xx, pg)[0], x), rtol=0, atol=1e-6 * np.abs(Hg).max())
    # F = I + A dt + (A dt)^2 / 2 with A the model's own AD Jacobian: at zero gust the aircraft block of
    # F is exactly that series of Model.jac's A (1e-12: the same expressions, different code path).
    x0 = x.copy()
    x0[14:17] = 0.0
    F = np.asarray(fn.fx(x0, tp.u, pp)[1])
    A = np.asarray(model.jac(tp.x, tp.u, np.array([2.0, -1.0, 0.0, 0.0, 0.0, 0.0]))[1])
    Ad = A * DT
    np.testing.assert_allclose(F[:12, :12], np.eye(12) + Ad + Ad @ Ad / 2, rtol=0, atol=1e-12)
    # and F is the Jacobian of the RK4 step to O(dt^2): the neglected (dA/dx f) dt^2 / 2 terms are
    # ~1e-3 here (position rows in a turn), so tolerance 3e-3 (vs entries up to 1 and A dt up to 0.25).
    Ffd = fd(lambda xx: fn.fx(xx, tp.u, pp)[0], x)
    np.testing.assert_allclose(np.asarray(fn.fx(x, tp.u, pp)[1]), Ffd, rtol=0, atol=3e-3)


def test_protocol_conformance_and_truth_estimator(models):
    ekf = EKF(models["aerosonde"])
    assert isinstance(ekf, Estimator) and isinstance(FilterpyEKF(models["aerosonde"]), Estimator)
    tr = TruthEstimator(DT)
    assert isinstance(tr, Estimator) and tr.uses_truth and not ekf.uses_truth
    tp = trim(models["aerosonde"], 25.0, R=300.0)
    wind = np.array([3.0, -1.0, 0.0, 0.5, 0.0, 0.2])
    suite = SensorSuite(models["aerosonde"].aircraft, SensorParams(), np.random.default_rng(0))
    m = suite.measure(0.0, tp.x, tp.xdot, wind)
    tr.reset(tp.x, tp.u)
    y = tr.step(0.0, m, tp.u, truth=Truth(tp.x, wind))
    assert y.shape == (NOBS,)
    np.testing.assert_array_equal(y, obs_vector(tp.x, wind))
    Va, alpha, beta, _ = air_data(tp.x, wind, NUMPY)
    assert (y[Obs.VA], y[Obs.ALPHA], y[Obs.BETA]) == (Va, alpha, beta)
    assert tr.nees(tp.x, wind) == 0.0 and all(v == 0.0 for v in tr.errors(tp.x, wind).values())
    with pytest.raises(ValueError, match="truth"):
        tr.step(0.01, m, tp.u)
    x4 = tp.x.copy()
    x4[X.PSI] = 4.0  # every estimator reports psi wrapped to (-pi, pi]
    assert tr.step(0.01, m, tp.u, truth=Truth(x4, wind))[Obs.PSI] == pytest.approx(4.0 - 2 * math.pi, abs=1e-15)
    # the EKF's step ignores truth and returns the Obs layout; errors() has the documented keys
    ekf.reset(tp.x, tp.u)
    y = ekf.step(0.0, m, tp.u, truth=Truth(tp.x, wind))
    assert y.shape == (NOBS,) and set(ekf.errors(tp.x, wind)) == set(ERR_KEYS)


def test_bad_input_raises(models):
    ekf = EKF(models["aerosonde"])
    tp = trim(models["aerosonde"], 25.0)
    suite = SensorSuite(models["aerosonde"].aircraft, SensorParams(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="shapes"):
        ekf.reset(tp.x[:6], tp.u)
    ekf.reset(tp.x, tp.u, t0=1.0)
    m = suite.measure(0.5, tp.x, tp.xdot, np.zeros(NW))
    with pytest.raises(ValueError, match="before the previous step"):
        ekf.step(0.5, m, tp.u)
    u_bad = tp.u.copy()
    u_bad[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ekf.step(1.01, m, u_bad)
    with pytest.raises(ValueError, match="backend"):
        EKFSettings(backend="gpu")
    with pytest.raises(ValueError, match="velocity_noise_std"):
        EKFSettings(velocity_noise_std=-1.0)
    with pytest.raises(ValueError, match="second_order"):
        EKFSettings(second_order=1)


@pytest.mark.perf
def test_compiled_step_is_much_faster_than_filterpy():
    # Performance gate on ratios measured in the same run (robust on a shared machine). Reached on the
    # 2-core dev machine: filterpy ~280 us, SX ~120 us, compiled ~17 us per step (ratio ~17; target of
    # the brief <= 50 us) before the second-order update (default since); with it compiled ~28 us vs
    # 19 us without, same run. Gate: compiled at least 5x faster than filterpy, SX not slower than it.
    r = measure_ekf_step("aerosonde", n_steps=300, rounds=2)
    assert r["ratio_vs_filterpy"]["compiled"] > 5.0
    assert r["ratio_vs_filterpy"]["sx"] > 1.0


def test_record_sequence_is_seeded(models):
    a = record_sequence(models["aerosonde"], 25.0, 100.0, 300.0, 30, seed=4)[2]
    b = record_sequence(models["aerosonde"], 25.0, 100.0, 300.0, 30, seed=4)[2]
    assert all(np.array_equal(p.accel, q.accel) for p, q in zip(a, b, strict=True))


def test_deepcopy_and_pickle_snapshot_the_filter(models):
    # A snapshot continues exactly like the original (same functions, same state): equal to the bit.
    import copy
    import pickle

    model = models["aerosonde"]
    x0, u0, meas = record_sequence(model, 25.0, 100.0, 300.0, 40, seed=6)
    ekf = EKF(model)
    ekf.reset(x0, u0)
    for m in meas[:20]:
        ekf.step(m.t, m, u0)
    snaps = [copy.deepcopy(ekf), pickle.loads(pickle.dumps(ekf))]
    for m in meas[20:]:
        y = ekf.step(m.t, m, u0)
        for s in snaps:
            np.testing.assert_array_equal(s.step(m.t, m, u0), y)
    assert snaps[0].stats() == ekf.stats()


def test_settings_for_turbulence():
    from fwctl.model.wind import NO_TURBULENCE, dryden_params

    st = EKFSettings.for_turbulence(dryden_params("light", 1524.0), backend="sx")
    assert (st.gust_std, st.gust_length, st.backend) == (1.5, 533.0, "sx")  # B&M table 4.1, medium altitude
    assert EKFSettings.for_turbulence(NO_TURBULENCE) == EKFSettings()


def test_iterated_update_reduces_first_update_overconfidence(models):
    # Default P0 (0.5 m/s, 2 deg, 3 m/s wind, 1 m/s gusts) and initial errors drawn from it: the first
    # update with the precise accelerometers (0.025 m/s^2 against prior spreads of metres per second
    # squared) is strongly nonlinear. NEES after that first update, averaged over 16 draws: reached
    # 5800 for the EKF, 310 with 2 iterations (17 would be consistent). Over a 20 s run the average
    # NEES stays ~35 (EKF) vs ~26 (iterated): the iterated update helps, it does not cure the
    # large-error start (see test_nees_within_chi_square_bounds). Gate: at most half of the EKF's.
    model = models["aerosonde"]
    tp = trim(model, 25.0, R=300.0)
    sp = SensorParams()
    out = {}
    for it in (1, 2):
        ekf = EKF(model, sp, EKFSettings(imu_iterations=it, second_order=False, backend="sx"))
        vals = []
        for run in range(16):
            rng = np.random.default_rng(300 + run)
            e0 = np.sqrt(np.diag(ekf.initial_covariance())) * rng.standard_normal(NE)
            w = np.zeros(NW)
            w[0:2], w[3:6] = e0[12:14], e0[14:17]
            suite = SensorSuite(model.aircraft, sp, np.random.default_rng(run))
            ekf.reset(tp.x + e0[:12], tp.u)
            ekf.step(0.0, suite.measure(0.0, tp.x, model.xdot(tp.x, tp.u, w), w), tp.u)
            vals.append(ekf.nees(tp.x, w))
        out[it] = float(np.mean(vals))
    assert out[2] < 0.5 * out[1]
    with pytest.raises(ValueError, match="imu_iterations"):
        FilterpyEKF(model, sp, EKFSettings(imu_iterations=2))
    with pytest.raises(ValueError, match="imu_iterations"):
        EKFSettings(imu_iterations=0)
