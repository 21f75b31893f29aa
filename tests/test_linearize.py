"""Linearization against seed 001's printed model (docs/seed-notes.md section 3.7), the transfer functions, modes."""

from __future__ import annotations

import math
from decimal import Decimal

import control
import numpy as np
import pytest
from conftest import load_reference

from fwctl.model.excite import EXCITATIONS, excite
from fwctl.model.linearize import LAT_STATES, LON_STATES, linearize
from fwctl.model.modes import flying_quality_level, modes
from fwctl.model.state import OUTPUT_NAMES, STATE_NAMES, Ctrl, X
from fwctl.model.transfer import tf_coefficients, transfer_functions
from fwctl.model.trim import trim


def printed_tolerance(s: str) -> float:
    """Half a unit in the last printed digit; printed zeros get the table's finest resolution (5e-5)."""
    d = Decimal(s)
    if d == 0:
        return 5e-5
    return 0.5 * 10.0 ** d.as_tuple().exponent


@pytest.fixture(scope="module")
def seed_lin(cessna_seed):
    tp = trim(cessna_seed, 62.3866, altitude=1524.0)
    return linearize(cessna_seed, tp)


def _perm(order):
    return [STATE_NAMES.index(n) for n in order]


def test_seed_001_A_and_B_every_entry(seed_lin):
    """Seed 001 eqs 134/135, every printed entry within its printed rounding, on the negated-drag variant.

    Exception (docs/seed-notes.md section 6.2): the altitude column du/dz, dw/dz implies a density gradient ~2.25x
    the ISA one (-0.0001, -0.0022 where the ISA gives -2.5e-5, -9.8e-4); checked separately below.
    The printed state order is (x, y, z, phi, theta, psi, u, v, w, p, q, r), not eq 78's.
    """
    ref = load_reference("seed001_cessna172.toml")["linear"]
    P = _perm(ref["order"])
    A = seed_lin.A[np.ix_(P, P)]
    B = seed_lin.B[P]
    checked = 0
    for i, row in enumerate(ref["A"]):
        for j, s in enumerate(row):
            if ref["order"][j] == "pd" and ref["order"][i] in ("u", "w"):
                continue
            assert abs(A[i, j] - float(s)) <= printed_tolerance(s), (ref["order"][i], ref["order"][j], A[i, j], s)
            checked += 1
    for i, row in enumerate(ref["B"]):
        for j, s in enumerate(row):
            assert abs(B[i, j] - float(s)) <= printed_tolerance(s), (ref["order"][i], j, B[i, j], s)
            checked += 1
    assert checked == 144 - 2 + 48


def test_seed_001_altitude_column_is_the_documented_exception(seed_lin):
    i_u, i_w, i_pd = X.U, X.W, X.PD
    assert seed_lin.A[i_u, i_pd] == pytest.approx(-2.5e-5, abs=0.5e-5)
    assert seed_lin.A[i_w, i_pd] == pytest.approx(-9.8e-4, abs=0.5e-4)
    # the printed values are ~2.25 times these (and rho itself is right: 1.0557)
    assert 1.9 < -0.0022 / seed_lin.A[i_w, i_pd] < 2.6


def test_seed_001_output_rows(seed_lin):
    """C rows of eq 136 for alpha, beta, gamma, chi, Va; the density row is the same documented exception."""
    ref = load_reference("seed001_cessna172.toml")["linear"]
    P = _perm(ref["order"])
    for name, row in ref["C"].items():
        mine = seed_lin.output_row(name)[P]
        if name == "rho":
            assert mine[2] == pytest.approx(1.05e-4, rel=0.02)  # ISA d(rho)/dz; printed 0.0002
            continue
        for j, s in enumerate(row):
            assert abs(mine[j] - float(s)) <= printed_tolerance(s), (name, j)
    np.testing.assert_array_equal(seed_lin.C[:12], np.eye(12))
    assert seed_lin.y0[OUTPUT_NAMES.index("rho")] == pytest.approx(1.0557, abs=5e-5)
    assert seed_lin.D.shape == (18, 4) and not seed_lin.D.any()


def test_physical_drag_changes_exactly_four_entries(cessna):
    """docs/seed-notes.md section 6.2: with eq 101 as printed, du/dw = 0.091, du/d(de) = -1.910, dq/dw = -0.265,
    dq/d(de) = -34.42, and every other entry keeps its printed value."""
    ref = load_reference("seed001_cessna172.toml")
    lin = linearize(cessna, trim(cessna, 62.3866, altitude=1524.0))
    phys = ref["physical"]
    for val, key in (
        (lin.A[X.U, X.W], "du_dw"),
        (lin.B[X.U, Ctrl.ELEVATOR], "du_ddelta_e"),
        (lin.A[X.Q, X.W], "dq_dw"),
        (lin.B[X.Q, Ctrl.ELEVATOR], "dq_ddelta_e"),
    ):
        assert abs(val - float(phys[key])) <= printed_tolerance(phys[key]), key
    printed = ref["linear"]
    P = _perm(printed["order"])
    A, B = lin.A[np.ix_(P, P)], lin.B[P]
    changed = set()
    for i, row in enumerate(printed["A"]):
        for j, s in enumerate(row):
            if abs(A[i, j] - float(s)) > printed_tolerance(s):
                changed.add(("A", printed["order"][i], printed["order"][j]))
    for i, row in enumerate(printed["B"]):
        for j, s in enumerate(row):
            if abs(B[i, j] - float(s)) > printed_tolerance(s):
                changed.add(("B", printed["order"][i], j))
    named = {("A", "u", "w"), ("A", "q", "w"), ("B", "u", 0), ("B", "q", 0)}
    altitude = {("A", "u", "pd"), ("A", "w", "pd")}
    assert named <= changed
    # docs/seed-notes.md section 6.4: beyond the four entries of its section 6.2, du/du changes too, because the
    # physical trim's throttle (0.67085 vs 0.6792) and elevator change the thrust and drag speed derivatives:
    # -0.04716 here against the printed -0.0477 (1 %).
    assert lin.A[X.U, X.U] == pytest.approx(-0.04716, abs=5e-5)
    # The remaining differences come from the physical trim's alpha = -5e-6 rad (w* = -3e-4 m/s, printed as 0).
    for kind, row, col in changed - named - altitude - {("A", "u", "u")}:
        i, j = STATE_NAMES.index(row), (STATE_NAMES.index(col) if kind == "A" else col)
        val = lin.A[i, j] if kind == "A" else lin.B[i, j]
        assert abs(val) < 1e-3, (kind, row, col, val)
    assert abs(lin.trim.alpha) < 1e-5


def test_decoupled_models_and_forms(trim_25ms, aerosonde):
    lin = linearize(aerosonde, trim_25ms)
    assert lin.lon.state_labels == list(LON_STATES) and lin.lat.state_labels == list(LAT_STATES)
    assert lin.lon.input_labels == ["delta_e", "delta_t"] and lin.lat.input_labels == ["delta_a", "delta_r"]
    assert lin.full.nstates == 12 and lin.full.noutputs == 18
    A_lon = lin.lon.A
    cf = np.cos(trim_25ms.phi)  # the trim banks ~0.03 deg against the propeller torque
    # seed 002 structure (docs/seed-notes.md 4.11): h row = (sin th, -cos th, 0, u cos th + w sin th, 0), theta row = q
    th, u, w = trim_25ms.theta, trim_25ms.x[X.U], trim_25ms.x[X.W]
    np.testing.assert_allclose(
        A_lon[4], [np.sin(th), -cf * np.cos(th), 0, u * np.cos(th) + cf * w * np.sin(th), 0], rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(A_lon[3], [0, 0, cf, 0, 0], atol=1e-12)
    # alpha form: same eigenvalues (similarity transform), alpha column scaled by Va cos(alpha)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(lin.lon_alpha.A)),
                               np.sort_complex(np.linalg.eigvals(A_lon)), rtol=1e-9)  # fmt: skip
    Va, al = trim_25ms.Va, trim_25ms.alpha
    assert lin.lon_alpha.A[0, 1] == pytest.approx(A_lon[0, 1] * Va * np.cos(al))
    assert lin.lat_beta.A[1, 0] == pytest.approx(lin.lat.A[1, 0] * Va * np.cos(trim_25ms.beta))
    # docs/seed-notes.md section 6.1 erratum: d(psi-dot)/d(phi) = (q cos phi - r sin phi) sec theta (zero wings level)
    assert lin.lat.A[4, 3] == pytest.approx(0.0, abs=1e-12)


def test_turning_trim_lateral_erratum(aerosonde_model):
    """In a turn, d(psi-dot)/d(phi) = (q* cos phi* - r* sin phi*) sec theta* (docs/seed-notes.md section 6.1),
    and the phi row carries -r* sin(phi*) tan(theta*): the AD Jacobian gives the corrected entries."""
    tp = trim(aerosonde_model, 22.0, gamma=0.05, R=150.0)
    lin = linearize(aerosonde_model, tp)
    phi, th = tp.phi, tp.theta
    q, r = tp.x[X.Q], tp.x[X.R]
    assert lin.lat.A[4, 3] == pytest.approx((q * np.cos(phi) - r * np.sin(phi)) / np.cos(th), rel=1e-9)
    assert lin.lat.A[3, 3] == pytest.approx((q * np.cos(phi) - r * np.sin(phi)) * np.tan(th), rel=1e-9)


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_linear_model_matches_nonlinear_for_small_steps(request, name):
    """Elevator and aileron steps of 0.5 deg for 1.5 s: linear prediction within 5 % of the peak deviation."""
    m = request.getfixturevalue("aerosonde_model" if name == "aerosonde" else "cessna_model")
    tp = request.getfixturevalue("trim_25ms" if name == "aerosonde" else "trim_cessna")
    lin = linearize(m, tp)
    from fwctl.model.excite import Excitation

    for ch, states in ((Ctrl.ELEVATOR, (X.U, X.W, X.Q, X.THETA)), (Ctrl.AILERON, (X.V, X.P, X.R, X.PHI))):
        exc = Excitation(ch, np.radians(0.5), 1.5, False, 2.0)
        resp = excite(m, lin, "step", exc=exc)
        for s in states:
            peak = np.max(np.abs(resp.dx_nonlinear[:, s]))
            err = np.max(np.abs(resp.dx_nonlinear[:, s] - resp.dx_linear[:, s]))
            assert err <= 0.05 * peak + 1e-9, (name, int(ch), STATE_NAMES[s], err, peak)


def test_tf_coefficients_equal_jacobian_entries(trim_25ms, aerosonde):
    """At wings-level trim the docs/seed-notes.md section 4 coefficients are AD Jacobian entries (q* = 0, Cm* = 0)."""
    lin = linearize(aerosonde, trim_25ms)
    k = tf_coefficients(aerosonde, trim_25ms)
    A, B = lin.A, lin.B
    Va, al = trim_25ms.Va, trim_25ms.alpha
    assert k.a_phi1 == pytest.approx(-A[X.P, X.P], rel=1e-9)
    assert k.a_phi2 == pytest.approx(B[X.P, Ctrl.AILERON], rel=1e-9)
    assert k.a_theta1 == pytest.approx(-A[X.Q, X.Q], rel=1e-9)
    assert k.a_theta2 == pytest.approx(-A[X.Q, X.W] * Va / np.cos(al), rel=1e-9)
    assert k.a_theta3 == pytest.approx(B[X.Q, Ctrl.ELEVATOR], rel=1e-9)
    assert k.a_beta1 == pytest.approx(-A[X.V, X.V], rel=1e-9)
    assert k.a_beta2 == pytest.approx(B[X.V, Ctrl.RUDDER] / Va, rel=1e-9)
    assert k.a_V3 == pytest.approx(aerosonde.mass.g * np.cos(trim_25ms.theta - al))
    # Beard & McLain's published Aerosonde values at 25 m/s (MAVSim, this parameter set): a_phi1 22.63,
    # a_phi2 130.88, a_theta1 5.29, a_theta2 99.95, a_theta3 -36.11 (printed to 2 decimals).
    assert (k.a_phi1, k.a_phi2) == (pytest.approx(22.63, abs=0.005), pytest.approx(130.88, abs=0.005))
    assert (k.a_theta1, k.a_theta2, k.a_theta3) == (
        pytest.approx(5.29, abs=0.005), pytest.approx(99.95, abs=0.005), pytest.approx(-36.11, abs=0.005)
    )  # fmt: skip


def test_airspeed_coefficients_against_jacobian(cessna_seed):
    """a_V2 = (1/m) dT/d(delta_t) along x: B[u, delta_t] at the alpha = 0 trim of docs/seed-notes.md section 3.6."""
    tp = trim(cessna_seed, 62.3866, altitude=1524.0)
    lin = linearize(cessna_seed, tp)
    k = tf_coefficients(cessna_seed, tp)
    assert k.a_V2 == pytest.approx(lin.B[X.U, Ctrl.THROTTLE], rel=1e-9)
    assert k.a_V2 == pytest.approx(1.462, abs=5e-4)  # du/d(delta_t) of docs/seed-notes.md section 3.7


def test_transfer_function_objects(trim_25ms, aerosonde):
    tfs = transfer_functions(aerosonde, trim_25ms)
    assert set(tfs) == {"phi/delta_a", "chi/phi", "beta/delta_r", "theta/delta_e", "h/theta", "Va/delta_t", "Va/theta"}
    k = tf_coefficients(aerosonde, trim_25ms)
    np.testing.assert_allclose(sorted(control.poles(tfs["phi/delta_a"]).real), [-k.a_phi1, 0.0], atol=1e-9)
    assert control.dcgain(tfs["Va/delta_t"]) == pytest.approx(k.a_V2 / k.a_V1)
    assert control.dcgain(tfs["theta/delta_e"]) == pytest.approx(k.a_theta3 / k.a_theta2)


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_modes_identified_from_eigenvectors(request, name):
    m = request.getfixturevalue("aerosonde_model" if name == "aerosonde" else "cessna_model")
    tp = request.getfixturevalue("trim_25ms" if name == "aerosonde" else "trim_cessna")
    lin = linearize(m, tp)
    md = {x.name: x for x in modes(m.aircraft, lin)}
    assert list(md) == ["short_period", "phugoid", "roll", "spiral", "dutch_roll"]
    eig_lon = np.linalg.eigvals(lin.lon.A[:4, :4])
    eig_lat = np.linalg.eigvals(lin.lat.A[:4, :4])
    for n in ("short_period", "phugoid"):
        assert np.min(np.abs(eig_lon - md[n].eigenvalue)) < 1e-9
    for n in ("roll", "spiral", "dutch_roll"):
        assert np.min(np.abs(eig_lat - md[n].eigenvalue)) < 1e-9
    # physics of the classical modes: short period faster than phugoid; roll the fastest lateral mode
    assert md["short_period"].wn > 5 * md["phugoid"].wn
    assert abs(md["roll"].eigenvalue.real) > abs(md["spiral"].eigenvalue.real)
    assert md["dutch_roll"].period is not None and md["roll"].time_constant > 0
    # phugoid period ~ pi sqrt(2) Va / g (Lanchester's approximation), within 30 %
    assert md["phugoid"].period == pytest.approx(np.pi * np.sqrt(2) * tp.Va / 9.81, rel=0.3)
    sp, ph = md["short_period"].eigenvector, md["phugoid"].eigenvector
    assert abs(sp[1]) / abs(sp[0]) > abs(ph[1]) / abs(ph[0])  # short period: alpha (w) content over u


@pytest.mark.parametrize("order", ["reversed", "rolled"])
def test_mode_identification_not_sort_order(trim_25ms, aerosonde, monkeypatch, order):
    """Permuting nothing but the order in which eig() returns the eigenpairs must not change which eigenvalue
    gets which name: eig is wrapped to return its pairs reversed (or rotated by one), and every mode keeps its
    eigenvalue."""
    lin = linearize(aerosonde, trim_25ms)
    ref = {m.name: m.eigenvalue for m in modes(aerosonde, lin)}
    assert ref["roll"].real < -10 and ref["spiral"].real > -1  # Aerosonde: fast roll, near-neutral spiral
    eig = np.linalg.eig

    def permuted(a):
        lam, v = eig(a)
        idx = np.arange(lam.size)[::-1] if order == "reversed" else np.roll(np.arange(lam.size), 1)
        return lam[idx], v[:, idx]

    monkeypatch.setattr(np.linalg, "eig", permuted)
    got = {m.name: m.eigenvalue for m in modes(aerosonde, lin)}
    assert got.keys() == ref.keys()
    for name, lam in ref.items():  # a conjugate pair may come back as its other member: compare |imag|
        assert got[name].real == pytest.approx(lam.real, rel=1e-12) and abs(got[name].imag) == pytest.approx(
            abs(lam.imag), rel=1e-12, abs=1e-12
        ), name


def _printed_blocks(patch=None):
    """Seed 001's printed A (eq 134, docs/seed-notes.md section 3.7; tests/reference/seed001_cessna172.toml) as
    its longitudinal (u, w, q, theta) and lateral (v, p, r, phi) blocks, each with the half-unit rounding of every
    printed entry; ``patch`` replaces entries: {(row, col): (value, tolerance)}."""
    ref = load_reference("seed001_cessna172.toml")["linear"]
    order = ref["order"]
    out = []
    for names in (("u", "w", "q", "theta"), ("v", "p", "r", "phi")):
        A = np.array([[float(ref["A"][order.index(r)][order.index(c)]) for c in names] for r in names])
        tol = np.array([[printed_tolerance(ref["A"][order.index(r)][order.index(c)]) for c in names] for r in names])
        for (r, c), (v, t) in (patch or {}).items():
            if r in names:
                A[names.index(r), names.index(c)], tol[names.index(r), names.index(c)] = v, t
        out.append((A, tol))
    return out


def _eigs_with_bounds(A, tol):
    """Eigenvalues of ``A`` (numpy) and, per eigenvalue, the first-order bound of its change when each entry moves
    by up to ``tol``: sum_ij |y_i x_j| tol_ij / |y^H x| (left and right eigenvectors y, x)."""
    lam, X_ = np.linalg.eig(A)
    Y = np.linalg.inv(X_).conj().T  # columns: left eigenvectors with y_k^H x_k = 1
    return [(lam[k], float(np.sum(np.abs(np.outer(Y[:, k], X_[:, k])) * tol))) for k in range(len(lam))]


def _reference_modes(A_lon, tol_lon, A_lat, tol_lat):
    """{mode: (eigenvalue, bound)} from the printed blocks: the faster lon pair is the short period, the slower the
    phugoid; the fast real lat root the roll, the slow one the spiral, the pair the Dutch roll."""
    lon = sorted([e for e in _eigs_with_bounds(A_lon, tol_lon) if e[0].imag > 0], key=lambda e: abs(e[0]))
    lat = _eigs_with_bounds(A_lat, tol_lat)
    real = sorted([e for e in lat if abs(e[0].imag) < 1e-9], key=lambda e: abs(e[0]))
    pair = [e for e in lat if e[0].imag > 1e-9]
    assert len(lon) == 2 and len(real) == 2 and len(pair) == 1
    return {"phugoid": lon[0], "short_period": lon[1], "spiral": real[0], "roll": real[1], "dutch_roll": pair[0]}


@pytest.mark.parametrize("variant", ["seed-table", "physical"])
def test_cessna_modes_against_the_printed_model(cessna, cessna_seed, variant):
    """Cessna 172 at seed 001's trim (1524 m, 62.3866 m/s): every mode's eigenvalue against numpy's eigenvalues of
    seed 001's printed A (eq 134; lon block u, w, q, theta and lat block v, p, r, phi), within the first-order
    bound of what the printed rounding (half a unit in the last digit of each entry) can move them.

    * ``seed-table``: the negated-drag variant the table was printed from (conftest ``seed_table_variant``);
    * ``physical``: the shipped aircraft; the printed table with the physical entries of docs/seed-notes.md section
      6.2 (du/dw = 0.091, dq/dw = -0.265, to their printed digits) and du/du = -0.04716 (section 6.4: the physical
      trim's throttle; the printed -0.0477 differs by 5.4e-4, taken as that entry's tolerance).

    Reference values (seed table): short period -3.304 +- 3.844j (wn 5.07, zeta 0.65), phugoid -0.0253 +- 0.1728j,
    roll -11.59, spiral -0.01096 (stable), Dutch roll -0.641 +- 3.041j (wn 3.11, zeta 0.21); all level 1. The bounds
    are 0.1 % (short period) to 8 % (spiral) of each eigenvalue's modulus; the differences measured are 3 % to 60 %
    of their bounds (largest: the physical short period, 3.1e-3 against 8.5e-3)."""
    if variant == "seed-table":
        ac, patch = cessna_seed, None
    else:
        phys = load_reference("seed001_cessna172.toml")["physical"]
        ac = cessna
        patch = {("u", "w"): (float(phys["du_dw"]), printed_tolerance(phys["du_dw"])),
                 ("q", "w"): (float(phys["dq_dw"]), printed_tolerance(phys["dq_dw"])),
                 ("u", "u"): (-0.04716, abs(-0.0477 + 0.04716))}  # fmt: skip
    (A_lon, t_lon), (A_lat, t_lat) = _printed_blocks(patch)
    ref = _reference_modes(A_lon, t_lon, A_lat, t_lat)
    md = {m.name: m for m in modes(ac, linearize(ac, trim(ac, 62.3866, altitude=1524.0)))}
    assert set(md) == set(ref)
    for name, (lam, bound) in ref.items():
        got = md[name].eigenvalue
        assert abs(got.real - lam.real) + abs(abs(got.imag) - abs(lam.imag)) <= bound, (name, got, lam, bound)
        assert bound < 0.08 * abs(lam), (name, bound)  # the rounding leaves the reference sharp enough to test
    assert md["spiral"].eigenvalue.real < 0 and md["spiral"].level == 1
    assert all(m.level == 1 for m in md.values())


def test_flying_quality_levels_at_boundaries():
    def d(lam):
        lam = complex(lam)
        return {"eigenvalue": lam, "wn": abs(lam), "zeta": -lam.real / abs(lam)}

    # short period, category B: level 1 for 0.30 <= zeta <= 2
    assert flying_quality_level("short_period", d(-0.31 * 5 + 5j * math.sqrt(1 - 0.31**2)), "I", "B") == 1
    assert flying_quality_level("short_period", d(-0.25 * 5 + 5j * math.sqrt(1 - 0.25**2)), "I", "B") == 2
    assert flying_quality_level("short_period", d(-0.1 * 5 + 5j * math.sqrt(1 - 0.01)), "I", "B") == 4
    assert flying_quality_level("phugoid", d(-0.01 + 0.2j), "I", "B") == 1  # zeta 0.05 >= 0.04
    assert flying_quality_level("phugoid", d(-0.005 + 0.2j), "I", "B") == 2
    assert flying_quality_level("roll", d(-1 / 1.2), "I", "B") == 1
    assert flying_quality_level("roll", d(-1 / 1.2), "I", "A") == 2
    assert flying_quality_level("spiral", d(math.log(2) / 10.0), "I", "B") == 2  # T2 = 10 s < 20 s
    assert flying_quality_level("spiral", d(math.log(2) / 25.0), "I", "B") == 1
    assert flying_quality_level("dutch_roll", d(-0.2 + 1.0j), "I", "B") == 1
    assert flying_quality_level("dutch_roll", d(-0.06 + 1.0j), "I", "B") == 2
    assert flying_quality_level("dutch_roll", d(-0.03 + 1.0j), "I", "B") == 3  # zeta wn = 0.03 < 0.05


@pytest.mark.parametrize("mode", list(EXCITATIONS))
def test_modes_shown_in_the_simulator(trim_25ms, aerosonde_model, mode):
    """Each mode's excitation: the nonlinear response follows the linear prediction (20 % of the peak for the
    slow modes over long horizons, where the spiral divergence and the phugoid amplify model differences)."""
    lin = linearize(aerosonde_model, trim_25ms)
    r = excite(aerosonde_model, lin, mode)
    idx = {"short_period": X.Q, "phugoid": X.U, "roll": X.P, "dutch_roll": X.R, "spiral": X.PHI}[mode]
    peak = np.max(np.abs(r.dx_nonlinear[:, idx]))
    err = np.max(np.abs(r.dx_nonlinear[:, idx] - r.dx_linear[:, idx]))
    assert peak > 0
    assert err < 0.2 * peak, (mode, err, peak)


#: Beard & McLain's Aerosonde (docs/aerosonde.md section 2), typed here from the published table, not read from
#: the aircraft file: the lateral derivatives below are computed from these numbers alone.
_BM_AEROSONDE = {
    "rho": 1.2682, "S": 0.55, "b": 2.8956, "m": 11.0, "Jx": 0.8244, "Jz": 1.759, "Jxz": 0.1204,
    "CY_beta": -0.98, "CY_p": 0.0, "CY_r": 0.0,
    "Cl_beta": -0.13, "Cl_p": -0.51, "Cl_r": 0.25, "Cn_beta": 0.073, "Cn_p": 0.069, "Cn_r": -0.095,
}  # fmt: skip


def test_aerosonde_lateral_derivatives_equal_beard_mclain_table_5_2(aerosonde, trim_25ms):
    """The lateral state-space entries of the wings-level 25 m/s trim (Y_v, Y_p, Y_r, L_v, L_p, L_r, N_v, N_p, N_r)
    equal Beard & McLain's Table 5.2 expressions evaluated with the published coefficients (v* = p* = q* = r* = 0
    at this trim, so the trim-rate terms vanish): a 5 % change of any lateral derivative in the aircraft file, or
    an error in the model's lateral moments, fails here. The AD Jacobian is exact; tolerance 1e-9 relative."""
    p = _BM_AEROSONDE
    tp = trim_25ms
    A = linearize(aerosonde, tp).A
    u, w, Va = tp.x[X.U], tp.x[X.W], tp.Va
    gam = p["Jx"] * p["Jz"] - p["Jxz"] ** 2
    g3, g4, g8 = p["Jz"] / gam, p["Jxz"] / gam, p["Jx"] / gam

    def cp(k):
        return g3 * p[f"Cl_{k}"] + g4 * p[f"Cn_{k}"]

    def cr(k):
        return g4 * p[f"Cl_{k}"] + g8 * p[f"Cn_{k}"]

    qS, b = 0.5 * p["rho"] * Va * p["S"], p["b"]  # rho Va S / 2
    expected = {
        (X.V, X.V): p["rho"] * Va * p["S"] * p["CY_beta"] / (2 * p["m"]),
        (X.V, X.P): w + p["rho"] * Va * p["S"] * b * p["CY_p"] / (4 * p["m"]),
        (X.V, X.R): -u + p["rho"] * Va * p["S"] * b * p["CY_r"] / (4 * p["m"]),
        (X.P, X.V): qS * b * cp("beta"),
        (X.P, X.P): qS * b * b * cp("p") / 2,
        (X.P, X.R): qS * b * b * cp("r") / 2,
        (X.R, X.V): qS * b * cr("beta"),
        (X.R, X.P): qS * b * b * cr("p") / 2,
        (X.R, X.R): qS * b * b * cr("r") / 2,
    }
    assert abs(tp.x[X.V]) < 1e-12 and abs(tp.x[X.Q]) < 1e-12
    for (i, j), val in expected.items():
        assert A[i, j] == pytest.approx(val, rel=1e-9, abs=1e-12), (X(i).name, X(j).name)
