"""Calibration of the verdict's drift test on stationary correlated signals, and its seed-stability on real runs
(fwctl.sim.verdict_stats.drift_test, fwctl.sim.verdict).

A stationary signal has no drift: a run whose error is stationary wander must not be called "not settled"
(offset or trend) more than 5 % of the time. The synthetic signals are sampled Gauss-Markov processes of first
and second order (the shapes of the Dryden filters and of a closed loop's smoothing), at 1/e correlation times
up to a third of the final window (the Cessna's closed-loop errors in light turbulence: 1.6-4.9 s, against a
15 s final window), over a noise window twice the final window, 400 seeds per case.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from fwctl.sim.verdict_stats import Z_MEAN, Z_TREND, drift_test

DT = 0.02  # [s]
N_SEEDS = 400
#: 1/e correlation time of each process per unit pole time constant (first order: 1; double pole: 2.146).
ONE_OVER_E = {1: 1.0, 2: 2.146}


def gauss_markov(rng, order, tau, duration, m):
    """m stationary unit-variance samples of a Gauss-Markov process of the given order, shape (m, n)."""
    n = int(round(duration / DT)) + 1
    burn = int(10 * order * tau / DT) + 10
    a = math.exp(-DT / tau)
    y = rng.normal(size=(m, n + burn))
    for _ in range(order):
        y = lfilter([1.0], [1.0, -a], y, axis=1)
    y = y[:, burn:]
    return y / y.std(axis=1, keepdims=True).mean()


def false_rate(rng, order, tau_1e, t_final, z_mean=Z_MEAN, z_trend=Z_TREND):
    Y = gauss_markov(rng, order, tau_1e / ONE_OVER_E[order], 2.0 * t_final, N_SEEDS)
    t = np.arange(Y.shape[1]) * DT
    flagged = 0
    for y in Y:
        d = drift_test(t, y, t[-1] - t_final, 0.0, z_mean, z_trend)
        flagged += abs(d.mean) > d.mean_margin or abs(d.trend) > d.trend_margin
    return flagged / N_SEEDS


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("t_final", [10.0, 22.5])
def test_stationary_wander_is_rarely_called_a_drift(order, t_final):
    rng = np.random.default_rng(int(10 * t_final) + order)
    rate = false_rate(rng, order, t_final / 3.0, t_final)
    assert rate <= 0.05, f"false drift rate {rate:.3f} for order {order}, 1/e time {t_final / 3:.1f} s"


def test_the_old_three_sigma_test_would_fail_the_same_signals():
    # the window's own spread, 3 sigma: a smooth wander of 1/e time a third of the window reads as a trend
    rng = np.random.default_rng(7)
    Y = gauss_markov(rng, 2, 5.0 / ONE_OVER_E[2], 30.0, N_SEEDS)
    t = np.arange(Y.shape[1]) * DT
    w = t >= t[-1] - 15.0
    tw = t[w] - t[w][0]
    trends = np.array([np.polyfit(tw, y[w], 1)[0] * tw[-1] for y in Y])
    spread = np.array([np.std(y[w]) for y in Y])
    assert np.mean(np.abs(trends) > 3.0 * spread) > 0.1  # what issue 22 measured: a coin flip on some seeds
    assert false_rate(np.random.default_rng(7), 2, 5.0, 15.0) <= 0.05


def test_a_creep_is_a_drift_and_a_step_offset_is_an_offset():
    t = np.arange(0.0, 30.0 + 1e-9, DT)
    ramp = drift_test(t, 0.1 * t, 15.0, 0.0)  # 1.5 per 15 s, no noise
    assert ramp.trend == pytest.approx(1.5, rel=1e-9) and ramp.scatter < 1e-9
    rng = np.random.default_rng(1)
    noisy = 3.0 + 0.2 * gauss_markov(rng, 1, 1.0, 30.0, 1)[0]
    d = drift_test(t, noisy, 15.0, 0.0)
    assert abs(d.mean - 3.0) < 0.2 and abs(d.mean) > d.mean_margin
    with pytest.raises(ValueError, match="noise window"):
        drift_test(t, noisy, 10.0, 15.0)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pid", "lqr", "mpc", "nmpc"])
def test_cessna_altitude_step_light_turbulence_verdict_is_seed_stable(cessna, controller):
    # issue 22's done-when: seeds 0-7, the same verdict on at least 7 of the 8
    from collections import Counter

    from fwctl.sim.runner import fly

    verdicts = Counter(fly(cessna, controller, "altitude-step", wind="light", seed=s).verdict.verdict
                       for s in range(8))  # fmt: skip
    assert verdicts.most_common(1)[0][1] >= 7, verdicts
