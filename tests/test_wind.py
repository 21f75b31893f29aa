"""Tests of the Dryden turbulence, discrete gusts and the wind-field series."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import scipy.linalg
from scipy.signal import welch

from fwctl.model.state import NW, Wind
from fwctl.model.wind import (
    LEVELS,
    DiscreteGust,
    DrydenGust,
    DrydenParams,
    WindField,
    dryden_params,
    one_minus_cosine,
    wind_series,
)

VA = 25.0  # [m/s] filter airspeed used throughout


def phi_u(omega: np.ndarray, p: DrydenParams, va: float) -> np.ndarray:
    """Analytic Dryden longitudinal PSD (Beard & McLain eq. 4.11), one-sided in omega [rad/s]."""
    return p.sigma_u**2 * (2.0 * p.L_u / (math.pi * va)) / (1.0 + (p.L_u * omega / va) ** 2)


def phi_vw(omega: np.ndarray, sigma: float, length: float, va: float) -> np.ndarray:
    """Analytic Dryden lateral/vertical PSD, one-sided in omega [rad/s]."""
    x = length * omega / va
    return sigma**2 * (length / (math.pi * va)) * (1.0 + 3.0 * x**2) / (1.0 + x**2) ** 2


# ----- presets -------------------------------------------------------------------------------------


def test_presets_as_tabulated() -> None:
    # Beard & McLain table 4.1, low altitude (50 m) and medium altitude (600 m).
    assert dryden_params("light", 50.0) == DrydenParams(200.0, 200.0, 50.0, 1.06, 1.06, 0.7)
    assert dryden_params("moderate", 50.0) == DrydenParams(200.0, 200.0, 50.0, 2.12, 2.12, 1.4)
    assert dryden_params("light", 600.0) == DrydenParams(533.0, 533.0, 533.0, 1.5, 1.5, 1.5)
    assert dryden_params("moderate", 600.0) == DrydenParams(533.0, 533.0, 533.0, 3.0, 3.0, 3.0)
    assert dryden_params("none", 50.0).is_zero and dryden_params("none", 600.0).is_zero


def test_severe_presets_follow_milspec() -> None:
    # Low altitude: sigma_w = 0.1 W20, W20 = 45 kt; sigma_u = sigma_w / (0.177 + 0.000823 h_ft)^0.4 at 50 m.
    low = dryden_params("severe", 50.0)
    sigma_w = 0.1 * 45.0 * 1852.0 / 3600.0
    assert low.sigma_w == pytest.approx(sigma_w, rel=1e-12)
    assert low.sigma_u == pytest.approx(sigma_w / (0.177 + 0.000823 * 50.0 / 0.3048) ** 0.4, rel=1e-12)
    assert low.sigma_v == low.sigma_u
    # Medium altitude: MIL-F-8785C fig. 7, 1e-5 curve interpolated at 1969 ft: 18.2 ft/s = 5.55 m/s.
    med = dryden_params("severe", 600.0)
    assert med.sigma_u == med.sigma_v == med.sigma_w == pytest.approx(5.545, abs=0.005)
    # Severe exceeds moderate on every axis in both bands.
    for h in (50.0, 600.0):
        sev, mod = dryden_params("severe", h), dryden_params("moderate", h)
        assert sev.sigma_u > mod.sigma_u and sev.sigma_v > mod.sigma_v and sev.sigma_w > mod.sigma_w


def test_band_switch() -> None:
    assert dryden_params("light", 299.0).L_w == 50.0
    assert dryden_params("light", 300.0).L_w == 533.0
    assert dryden_params("Light", 1500.0) == dryden_params("light", 600.0)


def test_unknown_level_lists_valid_names() -> None:
    with pytest.raises(ValueError) as err:
        dryden_params("extreme", 100.0)
    for name in LEVELS:
        assert name in str(err.value)


def test_bad_params_raise() -> None:
    with pytest.raises(ValueError, match="L_u"):
        DrydenParams(0.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="sigma_w"):
        DrydenParams(1.0, 1.0, 1.0, 1.0, 1.0, -0.1)
    with pytest.raises(ValueError, match="finite"):
        DrydenParams(1.0, float("nan"), 1.0, 1.0, 1.0, 1.0)
    p = dryden_params("light", 50.0)
    with pytest.raises(ValueError, match="Va"):
        DrydenGust(p, 0.0, 0.01, np.random.default_rng(0))
    with pytest.raises(ValueError, match="dt"):
        DrydenGust(p, VA, -0.01, np.random.default_rng(0))
    with pytest.raises(TypeError, match="Generator"):
        DrydenGust(p, VA, 0.01, 42)  # type: ignore[arg-type]


# ----- discrete model algebra ----------------------------------------------------------------------


@pytest.mark.parametrize("level,alt", [("light", 50.0), ("moderate", 600.0), ("severe", 50.0)])
@pytest.mark.parametrize("dt", [0.002, 0.05, 1.0])
def test_discrete_model_is_exact(level: str, alt: float, dt: float) -> None:
    p = dryden_params(level, alt)
    g = DrydenGust(p, VA, dt, np.random.default_rng(0))
    P = g.P_stationary
    # Stationary covariance of the exact discretisation solves the discrete Lyapunov equation and
    # reproduces sigma^2 on each axis (algebra: 1e-10 relative covers expm and Lyapunov rounding).
    np.testing.assert_allclose(g.Ad @ P @ g.Ad.T + g.Qd, P, rtol=1e-10, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(
        np.diag(g.C @ P @ g.C.T), [p.sigma_u**2, p.sigma_v**2, p.sigma_w**2], rtol=1e-10
    )
    # Ad is expm(A dt) of the cascade realisation (closed form vs scipy's expm: 1e-12).
    for sl, length in ((slice(1, 3), p.L_v), (slice(3, 5), p.L_w)):
        a = VA / length
        np.testing.assert_allclose(
            g.Ad[sl, sl], scipy.linalg.expm(np.array([[-a, 0.0], [1.0, -a]]) * dt), rtol=1e-12, atol=1e-15
        )


def test_transfer_function_matches_dryden_psd() -> None:
    # |C (j w I - A)^-1 B|^2 * intensity(pi) / pi == Phi(w): the continuous realisation is B&M's H(s),
    # and the pi-intensity noise makes the one-sided Phi integrate to sigma^2 (algebra: 1e-12).
    p = dryden_params("moderate", 50.0)
    w = np.array([0.01, 0.1, 0.5, 2.0])
    a_u = VA / p.L_u
    h_u = p.sigma_u * np.sqrt(2 * VA / (math.pi * p.L_u)) / (1j * w + a_u)
    np.testing.assert_allclose(np.abs(h_u) ** 2, phi_u(w, p, VA), rtol=1e-12)
    a_v = VA / p.L_v
    h_v = (
        p.sigma_v * np.sqrt(3 * VA / (math.pi * p.L_v)) * (1j * w + a_v / math.sqrt(3)) / (1j * w + a_v) ** 2
    )
    np.testing.assert_allclose(np.abs(h_v) ** 2, phi_vw(w, p.sigma_v, p.L_v, VA), rtol=1e-12)


# ----- statistics ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_series() -> tuple[DrydenParams, float, np.ndarray]:
    p = dryden_params("moderate", 50.0)
    dt = 0.1
    x = DrydenGust(p, VA, dt, np.random.default_rng(2024)).sample(1_000_000)  # 1e5 s of turbulence
    return p, dt, x


def test_sample_std_matches_sigma(long_series: tuple[DrydenParams, float, np.ndarray]) -> None:
    p, _, x = long_series
    # Finite sample: the correlation time L/Va is 8 s (u, v) and 2 s (w); over 1e5 s the relative
    # standard error of the sample std is about sqrt(L/Va / (2 T)) <= 0.7 %, so 5 % is > 7 standard errors.
    np.testing.assert_allclose(x.std(axis=0), [p.sigma_u, p.sigma_v, p.sigma_w], rtol=0.05)
    np.testing.assert_allclose(x.mean(axis=0), 0.0, atol=0.05 * max(p.sigma_u, p.sigma_w))


def test_medium_altitude_std() -> None:
    p = dryden_params("light", 600.0)
    x = DrydenGust(p, VA, 0.2, np.random.default_rng(7)).sample(1_000_000)  # 2e5 s
    # L/Va = 21 s: relative standard error ~ sqrt(21 / 4e5) = 0.7 %; 5 % tolerance.
    np.testing.assert_allclose(x.std(axis=0), [1.5, 1.5, 1.5], rtol=0.05)


def test_empirical_psd_matches_dryden(long_series: tuple[DrydenParams, float, np.ndarray]) -> None:
    p, dt, x = long_series
    f, pxx = welch(x, fs=1.0 / dt, nperseg=2**14, axis=0)  # ~120 averaged segments, df = 6e-4 Hz
    # welch gives a one-sided PSD per Hz: S(f) = 2 pi Phi(2 pi f) since sigma^2 = int_0^inf Phi d omega.
    analytic = [
        2 * math.pi * phi_u(2 * math.pi * f, p, VA),
        2 * math.pi * phi_vw(2 * math.pi * f, p.sigma_v, p.L_v, VA),
        2 * math.pi * phi_vw(2 * math.pi * f, p.sigma_w, p.L_w, VA),
    ]
    # Low frequencies around and above the break frequency Va/(2 pi L) = 0.02 Hz (u, v), 0.08 Hz (w),
    # each averaged over the bins within a factor 1.5 (14 bins at 0.01 Hz, 410 at 0.3 Hz).
    for fc in (0.01, 0.03, 0.1, 0.3):
        band = (f > fc / 1.5) & (f < fc * 1.5)
        for axis in range(3):
            ratio = pxx[band, axis].mean() / analytic[axis][band].mean()
            # Finite-sample estimate: over 20 seeds the ratio's mean is within 1 % of 1 (Hann leakage and
            # aliasing at fs = 10 Hz are negligible) and its spread is <= 4 % at 0.01 Hz, <= 2 % above.
            # 15 % is ~4 spreads and still catches a wrong scale (1/pi, 2 pi) or a wrong corner.
            assert ratio == pytest.approx(1.0, abs=0.15), (fc, axis, ratio)


def test_stationary_from_the_first_sample() -> None:
    # Initial state drawn from the stationary covariance: the first sample over many independent resets
    # has std sigma (2000 draws: relative standard error 1.6 %, tolerance 8 %).
    p = dryden_params("moderate", 50.0)
    g = DrydenGust(p, VA, 0.01, np.random.default_rng(11))
    first = np.empty((2000, 3))
    for i in range(first.shape[0]):
        g.reset()
        first[i] = g.step()
    np.testing.assert_allclose(first.std(axis=0), [p.sigma_u, p.sigma_v, p.sigma_w], rtol=0.08)


# ----- determinism and API -------------------------------------------------------------------------


def test_seed_determinism() -> None:
    p = dryden_params("light", 50.0)
    a = DrydenGust(p, VA, 0.01, np.random.default_rng(3)).sample(500)
    b = DrydenGust(p, VA, 0.01, np.random.default_rng(3)).sample(500)
    c = DrydenGust(p, VA, 0.01, np.random.default_rng(4)).sample(500)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a - c).max(axis=0) > 0.01)


def test_sample_equals_repeated_step() -> None:
    p = dryden_params("severe", 600.0)
    g1 = DrydenGust(p, VA, 0.02, np.random.default_rng(9))
    g2 = DrydenGust(p, VA, 0.02, np.random.default_rng(9))
    batch = np.vstack([g1.sample(300), g1.sample(0), g1.sample(200)])
    steps = np.array([g2.step() for _ in range(500)])
    # lfilter recursion vs 5x5 matrix products: same arithmetic up to rounding (1e-12 relative to sigma).
    np.testing.assert_allclose(batch, steps, rtol=0, atol=1e-12 * p.sigma_u)
    assert batch.shape == (500, 3)
    with pytest.raises(ValueError, match="non-negative"):
        g1.sample(-1)


def test_zero_intensity_gives_exact_zeros() -> None:
    g = DrydenGust(dryden_params("none", 50.0), VA, 0.01, np.random.default_rng(0))
    np.testing.assert_array_equal(g.sample(100), np.zeros((100, 3)))
    np.testing.assert_array_equal(g.step(), np.zeros(3))


# ----- discrete gust -------------------------------------------------------------------------------


def test_one_minus_cosine() -> None:
    amp = np.array([0.0, 3.0, -5.0])
    # Exact peak at mid-window (cos(pi) = -1 in floating point) and exact zeros outside.
    np.testing.assert_allclose(one_minus_cosine(12.0, 10.0, 4.0, amp), amp, rtol=1e-15)
    assert one_minus_cosine(12.0, 10.0, 4.0, 2.5) == pytest.approx(2.5, rel=1e-15)
    t = np.array([0.0, 9.999, 14.001, 100.0])
    np.testing.assert_array_equal(one_minus_cosine(t, 10.0, 4.0, amp), np.zeros((4, 3)))
    assert one_minus_cosine(10.0, 10.0, 4.0, 1.0) == 0.0
    assert one_minus_cosine(14.0, 10.0, 4.0, 1.0) == pytest.approx(0.0, abs=1e-15)
    # Quarter window: 0.5 (1 - cos(pi/2)) = 0.5.
    assert one_minus_cosine(11.0, 10.0, 4.0, 2.0) == pytest.approx(1.0, rel=1e-12)
    with pytest.raises(ValueError, match="duration"):
        one_minus_cosine(0.0, 0.0, 0.0, 1.0)


# ----- wind field series ---------------------------------------------------------------------------


def test_zero_wind_field_is_exact_zeros() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    w = wind_series(WindField(), t, VA)
    assert w.shape == (t.size, NW)
    np.testing.assert_array_equal(w, np.zeros((t.size, NW)))
    np.testing.assert_array_equal(wind_series(WindField.from_level("none", 600.0), t, VA), 0.0)


def test_wind_series_layout() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    gust_b = DiscreteGust(start=5.0, duration=2.0, amplitude=(0.0, 0.0, 4.0), frame="body")
    gust_n = DiscreteGust(start=10.0, duration=4.0, amplitude=(1.0, -2.0, 0.0), frame="ned")
    field = WindField(steady_ned=(3.0, -1.0, 0.5), gusts=(gust_b, gust_n))
    w = wind_series(field, t, VA)
    k_b = int(round(6.0 / 0.01))
    k_n = int(round(12.0 / 0.01))
    np.testing.assert_allclose(w[k_b, Wind.WG], 4.0, rtol=1e-12)
    np.testing.assert_allclose(w[k_n, [Wind.WN, Wind.WE, Wind.WD]], [4.0, -3.0, 0.5], rtol=1e-12)
    np.testing.assert_array_equal(w[0], [3.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(w[:, [Wind.UG, Wind.VG]], 0.0)


def test_wind_series_turbulence_seeded() -> None:
    t = np.arange(0.0, 60.0, 0.01)
    field = WindField.from_level("moderate", 100.0, steady_ned=(2.0, 0.0, 0.0), seed=5)
    w1, w2 = wind_series(field, t, VA), wind_series(field, t, VA)
    np.testing.assert_array_equal(w1, w2)
    np.testing.assert_array_equal(w1[:, Wind.WN], 2.0)
    # The gust columns are exactly the DrydenGust series of the same seed and sample period.
    ref = DrydenGust(field.turbulence, VA, 0.01, np.random.default_rng(5)).sample(t.size)
    np.testing.assert_allclose(w1[:, Wind.UG :], ref, rtol=0, atol=1e-12)
    other = wind_series(WindField.from_level("moderate", 100.0, seed=6), t, VA)
    assert np.abs(other[:, Wind.UG :] - w1[:, Wind.UG :]).max() > 0.1


def test_wind_series_bad_input() -> None:
    field = WindField.from_level("light", 100.0)
    with pytest.raises(ValueError, match="uniformly"):
        wind_series(field, np.array([0.0, 0.01, 0.03]), VA)
    with pytest.raises(ValueError, match="increasing"):
        wind_series(field, np.array([0.0, 0.0, 0.01]), VA)
    with pytest.raises(ValueError, match="Va"):
        wind_series(field, np.array([0.0, 0.01]), -1.0)
    with pytest.raises(ValueError, match="steady_ned"):
        WindField(steady_ned=(1.0, 2.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="frame"):
        DiscreteGust(0.0, 1.0, (1.0, 0.0, 0.0), frame="wind")
    with pytest.raises(ValueError, match="seed"):
        WindField(seed=-1)


# ----- performance ---------------------------------------------------------------------------------


def _median_time(fn, repeat: int) -> float:  # noqa: ANN001
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


@pytest.mark.perf
def test_sample_is_much_faster_than_step_loop() -> None:
    g = DrydenGust(dryden_params("moderate", 50.0), VA, 0.01, np.random.default_rng(0))
    n = 6000
    t_batch = _median_time(lambda: g.sample(n), 15)
    t_loop = _median_time(lambda: [g.step() for _ in range(n)], 3)
    ratio = t_loop / t_batch
    print(f"\nDryden 6000 samples: sample() {t_batch * 1e3:.3f} ms, step loop {t_loop * 1e3:.2f} ms")
    print(f"ratio loop/sample: {ratio:.0f}")
    # Ratio gate (robust on a shared machine): the vectorised path is ~40x faster than the loop when
    # measured; 8x still leaves it far under the 10 ms budget (the loop itself costs ~20 ms).
    assert ratio > 8.0
