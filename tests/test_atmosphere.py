"""Tests of the ISA model (seed 001 section 3 with docs/seed-notes.md section 6.2) and the airspeed conversions."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwctl.model.atmosphere import (
    ISA,
    Atmosphere,
    ConstantDensity,
    cas_from_tas,
    mach,
    tas_from_cas,
)

ATM = ISA()


def test_sea_level_density() -> None:
    # 1.225 is the standard value with R = 287.053; the seed's R = 287 shifts it by 1.8e-4 relative.
    assert ATM.density(0.0) == pytest.approx(1.225, rel=3e-4)


def test_density_at_5000_ft_matches_seed() -> None:
    # Seed 001 eq 128 (docs/seed-notes.md section 3.6): rho(1524 m) = 1.0557 (4 digits), half a unit in the last place.
    assert ATM.density(1524.0) == pytest.approx(1.0557, abs=5e-5)


def test_tropopause_temperature() -> None:
    # 288.15 - 0.0065 * 11000 = 216.65 exactly in decimal; 1e-9 covers binary rounding.
    assert ATM.temperature(11000.0) == pytest.approx(216.65, abs=1e-9)
    assert ATM.temperature(18000.0) == pytest.approx(216.65, abs=1e-9)


def test_seed_printed_exponent_is_a_typo() -> None:
    # Seed eq 89 prints P = P0 (T/T0)^(-gamma/(gamma-1)): with T < T0 that exceeds P0 at 1524 m, i.e.
    # pressure would rise with altitude. The physical exponent -g/(k R) (about +5.256) makes it fall.
    t = ATM.temperature(1524.0)
    printed = ATM.P0 * (t / ATM.T0) ** (-ATM.gamma / (ATM.gamma - 1.0))
    assert printed > ATM.P0
    assert ATM.pressure(1524.0) < ATM.P0
    assert ATM.pressure_exponent == pytest.approx(ATM.g / (0.0065 * 287.0), rel=1e-12)


def test_continuity_at_tropopause() -> None:
    # Both sides 1e-6 m from 11 km: the true change is |dP/dh| * 2e-6 m ~ 3e-10 relative, below 1e-9.
    for f in (ATM.pressure, ATM.density):
        below, above = f(11000.0 - 1e-6), f(11000.0 + 1e-6)
        assert above == pytest.approx(below, rel=1e-9)


def test_isothermal_layer_formula() -> None:
    # Independent evaluation of P11 exp(-g (h - 11000) / (R T11)) (algebra: 1e-12).
    h = 15000.0
    t11 = 288.15 - 0.0065 * 11000.0
    p11 = 101325.0 * (t11 / 288.15) ** (9.80665 / (0.0065 * 287.0))
    expected = p11 * math.exp(-9.80665 * (h - 11000.0) / (287.0 * t11))
    assert ATM.pressure(h) == pytest.approx(expected, rel=1e-12)
    assert ATM.P11 == pytest.approx(p11, rel=1e-12)


def test_standard_table_values() -> None:
    # US/ICAO standard atmosphere: P(11 km) = 22632 Pa, P(20 km) = 5474.9 Pa. The seed's R = 287 (not
    # 287.053) changes the exponent by 1.8e-4 relative, moving these by up to about 1e-3.
    assert ATM.pressure(11000.0) == pytest.approx(22632.0, rel=1.5e-3)
    assert ATM.pressure(20000.0) == pytest.approx(5474.9, rel=2e-3)
    assert ATM.speed_of_sound(0.0) == pytest.approx(340.29, rel=2e-4)


@settings(max_examples=200, deadline=None)
@given(
    h1=st.floats(min_value=0.0, max_value=20000.0),
    h2=st.floats(min_value=0.0, max_value=20000.0),
)
def test_pressure_strictly_decreasing(h1: float, h2: float) -> None:
    lo, hi = min(h1, h2), max(h1, h2)
    # Below 1e-3 m apart the difference can drown in rounding (|dP/dh| >= 0.3 Pa/m everywhere here).
    if hi - lo > 1e-3:
        assert ATM.pressure(lo) > ATM.pressure(hi)
        assert ATM.density(lo) > ATM.density(hi)


def test_array_input_matches_scalar() -> None:
    h = np.array([-400.0, 0.0, 1524.0, 11000.0, 16000.0, 20000.0])
    # numpy's vectorised exp/pow may differ from the scalar ones by an ulp: 1e-15 relative.
    np.testing.assert_allclose(ATM.density(h), [ATM.density(float(v)) for v in h], rtol=1e-15)
    assert isinstance(ATM.density(100.0), float)


@pytest.mark.parametrize("h", [-500.1, 20000.1, -1e4, 3e4])
def test_out_of_range_raises(h: float) -> None:
    with pytest.raises(ValueError, match=r"\[-500, 20000\]"):
        ATM.density(h)
    with pytest.raises(ValueError, match=r"\[-500, 20000\]"):
        ATM.pressure(np.array([0.0, h]))


def test_non_finite_altitude_raises() -> None:
    with pytest.raises(ValueError, match="finite"):
        ATM.temperature(float("nan"))


def test_bad_constants_raise() -> None:
    with pytest.raises(ValueError, match="lapse_rate"):
        ISA(lapse_rate=0.0065)
    with pytest.raises(ValueError, match="gamma"):
        ISA(gamma=1.0)
    with pytest.raises(ValueError, match="R"):
        ISA(R=-1.0)


def test_cas_equals_tas_at_sea_level() -> None:
    # At sea level P = P0 and a = a0 so eqs 95-96 invert exactly; 1e-9 covers the powers' rounding.
    for v in (5.0, 25.0, 62.3866, 150.0):
        assert cas_from_tas(v, 0.0) == pytest.approx(v, rel=1e-9)


def test_cas_below_tas_at_altitude() -> None:
    v = np.array([20.0, 62.3866, 120.0])
    for h in (500.0, 1524.0, 8000.0, 15000.0):
        assert np.all(cas_from_tas(v, h) < v)


def test_cas_close_to_eas_at_low_mach() -> None:
    # At low Mach CAS ~ EAS = TAS sqrt(rho/rho0); the compressibility correction at M = 0.18 is < 0.1 %.
    v, h = 62.3866, 1524.0
    eas = v * math.sqrt(ATM.density(h) / ATM.rho0)
    assert cas_from_tas(v, h) == pytest.approx(eas, rel=1e-3)


@pytest.mark.parametrize("h", [0.0, 1524.0, 11000.0, 19000.0])
def test_tas_cas_round_trip(h: float) -> None:
    v = np.array([0.01, 1.0, 25.9, 62.3866, 120.0, 250.0])
    # Closed-form inverse written with expm1/log1p: only a few ulps of rounding remain (1e-12).
    np.testing.assert_allclose(tas_from_cas(cas_from_tas(v, h), h), v, rtol=1e-12)


def test_mach() -> None:
    assert mach(ATM.a0, 0.0) == pytest.approx(1.0, rel=1e-12)
    assert mach(100.0, 11000.0) == pytest.approx(100.0 / math.sqrt(1.4 * 287.0 * 216.65), rel=1e-12)


def test_supersonic_and_negative_speeds_raise() -> None:
    with pytest.raises(ValueError, match="subsonic"):
        cas_from_tas(400.0, 0.0)
    with pytest.raises(ValueError, match="non-negative"):
        cas_from_tas(-1.0, 0.0)
    with pytest.raises(ValueError, match="non-negative"):
        tas_from_cas(-1.0, 0.0)


def test_casadi_path_equals_numpy_path() -> None:
    h = ca.SX.sym("h")
    v = ca.SX.sym("v")
    funcs = ca.Function(
        "atm",
        [h, v],
        [
            ATM.density(h),
            ATM.pressure(h),
            ATM.temperature(h),
            ATM.speed_of_sound(h),
            mach(v, h),
            cas_from_tas(v, h),
            tas_from_cas(v, h),
        ],
    )
    for hv in (-300.0, 0.0, 1524.0, 10999.0, 11000.0, 11001.0, 17000.0, 20000.0):
        sym = [float(out) for out in funcs(hv, 62.3866)]
        num = [
            ATM.density(hv),
            ATM.pressure(hv),
            ATM.temperature(hv),
            ATM.speed_of_sound(hv),
            mach(62.3866, hv),
            cas_from_tas(62.3866, hv),
            tas_from_cas(62.3866, hv),
        ]
        # Same operations in a different evaluator: agreement to a few ulps (1e-12 relative).
        np.testing.assert_allclose(sym, num, rtol=1e-12)


def test_casadi_mx_path() -> None:
    h = ca.MX.sym("h")
    f = ca.Function("rho", [h], [ATM.density(h), cas_from_tas(62.3866, h)])
    for hv in (1524.0, 15000.0):
        rho, cas = (float(v) for v in f(hv))
        # Same formulas, MX evaluator: a few ulps (1e-12 relative).
        assert rho == pytest.approx(ATM.density(hv), rel=1e-12)
        assert cas == pytest.approx(cas_from_tas(62.3866, hv), rel=1e-12)


def test_casadi_density_gradient_matches_finite_difference() -> None:
    h = ca.SX.sym("h")
    drho = ca.Function("drho", [h], [ca.jacobian(ATM.density(h), h)])
    for hv in (0.0, 1524.0, 15000.0):
        fd = (ATM.density(hv + 0.5) - ATM.density(hv - 0.5)) / 1.0
        # Central difference with a 0.5 m step: truncation error rho''' d^2 / 6 ~ 1e-10 relative,
        # 1e-6 is the house AD-vs-FD tolerance.
        assert float(drho(hv)) == pytest.approx(fd, rel=1e-6)
    # The ISA density gradient at 5000 ft is about -1.0e-4 kg/m^4.
    assert float(drho(1524.0)) == pytest.approx(-1.0e-4, rel=0.05)


def test_constant_density() -> None:
    atm = ConstantDensity(1.2682)
    assert isinstance(atm, Atmosphere) and isinstance(ATM, Atmosphere)
    assert atm.density(0.0) == 1.2682
    np.testing.assert_array_equal(atm.density(np.array([-500.0, 1000.0, 20000.0])), [1.2682] * 3)
    for h_bad in (-20000.0, 30000.0):  # altitude independent, but not meaningful outside the ISA range
        with pytest.raises(ValueError, match=r"\[-500, 20000\]"):
            atm.density(h_bad)
    assert atm.temperature(5000.0) == ATM.T0
    assert atm.pressure(5000.0) == ATM.P0
    assert atm.speed_of_sound(5000.0) == pytest.approx(ATM.a0, rel=1e-15)
    # Sea-level P and T at every altitude: CAS equals TAS everywhere (to rounding).
    assert cas_from_tas(30.0, 2000.0, atm) == pytest.approx(30.0, rel=1e-9)
    h = ca.SX.sym("h")
    assert float(ca.Function("r", [h], [atm.density(h)])(123.0)) == 1.2682
    with pytest.raises(ValueError, match="rho"):
        ConstantDensity(0.0)
    with pytest.raises(ValueError, match="rho"):
        ConstantDensity(float("nan"))
