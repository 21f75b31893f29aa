"""Saturation measured from outside the controller, and the verdict of a run (fwctl.sim.metrics, fwctl.sim.verdict)."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from fwctl.model.state import NOBS, NU, NX, Ctrl, Obs, X
from fwctl.sim.metrics import compute_metrics, saturation
from fwctl.sim.runner import fly
from fwctl.sim.verdict import VerdictSettings, judge, tally

U_MIN = np.array([-0.4363, -0.4363, -0.4363, 0.0])
U_MAX = np.array([0.4363, 0.4363, 0.4363, 1.0])
RATE = np.array([3.4907, 3.4907, 3.4907, 2.0])


def synthetic(t, alt_err=None, u=None, diverged=False):
    """A Trajectory-like record at 25 m/s and 100 m: altitude error alt_err(t), inputs u (n, 4)."""
    n = len(t)
    x = np.zeros((n, NX))
    y = np.zeros((n, NOBS))
    x[:, X.PD] = -100.0 + (0.0 if alt_err is None else alt_err)  # h = 100 - err: error ref - h = err
    y[:, Obs.VA] = 25.0
    ref = np.zeros((n, 4))
    ref[:, 0], ref[:, 2] = 100.0, 25.0
    u = np.tile([0.0, 0.0, 0.0, 0.5], (n, 1)) if u is None else u
    return SimpleNamespace(
        t=t,
        x=x,
        y=y,
        u=u,
        u_cmd=u,
        ref=ref,
        u_min=U_MIN,
        u_max=U_MAX,
        rate_max=RATE,
        u_trim=np.array([0.0, 0.0, 0.0, 0.5]),
        reference=None,
        diverged=diverged,
        reason="ground contact" if diverged else "",
        compute_time=np.zeros(1),
        controller_stats={},
        est_errors={},
        nees=None,
    )


T = np.arange(0.0, 60.0 + 1e-9, 0.01)


def test_throttle_near_its_limit_counts_as_saturated():
    # the case: a throttle at >= 0.999 for 90 % of the run (an MPC keeps its bounds 2e-4 inside the
    # limits) is saturated 90 % of the time: 0.5 % of the span is the band, whatever the controller's margin
    u = np.tile([0.0, 0.0, 0.0, 0.6], (len(T), 1))
    u[: int(0.9 * len(T)), Ctrl.THROTTLE] = 0.9992
    sat = saturation(synthetic(T, u=u))
    assert sat["delta_t"]["position"] == pytest.approx(0.9, abs=1e-3)
    assert sat["total"]["position"] == pytest.approx(0.9, abs=1e-3)
    assert sat["delta_e"]["position"] == 0.0 and sat["delta_e"]["rate"] == 0.0
    m = compute_metrics(synthetic(T, u=u))
    assert m["saturation_fraction"] == m["saturation"]["total"]["position"]
    assert set(m["saturation"]) == {"delta_e", "delta_a", "delta_r", "delta_t", "total"}
    # 0.99 of the limit is not within 0.5 % of the span (0.995) -> not saturated
    u[:, Ctrl.THROTTLE] = 0.99
    assert saturation(synthetic(T, u=u))["delta_t"]["position"] == 0.0


def test_rate_saturation_per_input_and_total():
    u = np.tile([0.0, 0.0, 0.0, 0.5], (len(T), 1))
    k = int(0.1 / 0.01)  # the elevator slews at its rate limit for 0.1 s (10 intervals of 6000)
    u[1 : k + 1, Ctrl.ELEVATOR] = RATE[0] * 0.01 * np.arange(1, k + 1)
    u[k + 1 :, Ctrl.ELEVATOR] = u[k, Ctrl.ELEVATOR]
    sat = saturation(synthetic(T, u=u))
    assert sat["delta_e"]["rate"] == pytest.approx(k / (len(T) - 1), rel=1e-9)
    assert sat["total"]["rate"] == sat["delta_e"]["rate"] and sat["delta_t"]["rate"] == 0.0


def test_synthetic_verdicts():
    # sustained 4 s oscillation of 1.5 m in altitude: a limit cycle with its period and amplitude
    v = judge(synthetic(T, alt_err=1.5 * np.sin(2 * np.pi * T / 4.0)))
    assert v.verdict == "limit cycle" and v.evidence[0]["channel"] == "altitude"
    assert v.evidence[0]["period_s"] == pytest.approx(4.0, rel=0.03)
    assert v.evidence[0]["value"] == pytest.approx(1.5, rel=0.05) and v.evidence[0]["unit"] == "m"
    # the same oscillation decaying with a 3 s time constant (zeta = 0.21): settled
    assert judge(synthetic(T, alt_err=5.0 * np.exp(-T / 3.0) * np.sin(2 * np.pi * T / 4.0))).verdict == "settled"
    # decaying with a 15 s time constant (zeta = 1 / (15 * 2 pi / 4) = 0.042): lightly damped, zeta measured
    v = judge(synthetic(T, alt_err=5.0 * np.exp(-T / 15.0) * np.sin(2 * np.pi * T / 4.0)))
    assert v.verdict == "lightly damped" and v.evidence[0]["channel"] == "altitude", v.detail
    assert v.evidence[0]["value"] == pytest.approx(4.0 / (15.0 * 2 * np.pi), rel=0.1)
    assert v.evidence[0]["wn"] == pytest.approx(2 * np.pi / 4.0, rel=0.02)
    # broadband noise of the same RMS (e.g. turbulence): not a cycle
    rng = np.random.default_rng(0)
    noise = np.convolve(rng.normal(0.0, 1.0, len(T)), np.ones(50) / 50, mode="same") * 8.0
    assert judge(synthetic(T, alt_err=noise)).verdict != "limit cycle"
    # a creep of 2 m over the final 15 s: not settled
    v = judge(synthetic(T, alt_err=np.where(T > 45.0, (T - 45.0) * 2.0 / 15.0, 0.0)))
    assert v.verdict == "not settled" and v.evidence[0]["channel"] == "altitude"
    assert "trend" in {f["kind"] for f in v.evidence}
    # throttle pinned at full for the last 20 s: saturated, naming the input
    u = np.tile([0.0, 0.0, 0.0, 0.5], (len(T), 1))
    u[T >= 40.0, Ctrl.THROTTLE] = 1.0
    v = judge(synthetic(T, u=u))
    assert v.verdict == "saturated" and v.evidence[0]["channel"] == "delta_t" and v.evidence[0]["value"] > 0.99
    assert v.evidence[0]["kind"] == "position limit"
    # the elevator slewing at 98 % of its rate limit, reversing every 0.08 s for the last 20 s: 12.5 reversals
    # a second against the 10 / s limit, chattering
    u = np.tile([0.0, 0.0, 0.0, 0.5], (len(T), 1))
    tri = np.abs(((T - 40.0) / 0.08) % 2.0 - 1.0) * RATE[0] * 0.08 * 0.98  # triangle at 98 % of the rate limit
    u[T >= 40.0, Ctrl.ELEVATOR] = tri[T >= 40.0]
    v = judge(synthetic(T, u=u))
    assert v.verdict == "chattering" and v.evidence[0]["channel"] == "delta_e", v.detail
    assert v.evidence[0]["value"] > v.evidence[0]["limit"]
    v = judge(synthetic(T[:100], diverged=True))
    assert v.verdict == "diverged" and "ground contact" in v.detail and v.evidence[0]["kind"] == "diverged"
    with pytest.raises(ValueError):
        VerdictSettings(min_crossings=1)
    assert NU == 4


def test_heavier_aerosonde_pid_altitude_step_is_a_limit_cycle(aerosonde):
    # the case, built from the shipped file: 30 % more mass, PID altitude step. The altitude swings
    # with a ~3 s period to the end of the run (measured: period 3.3 s, amplitude 1.3 m); the old CLI said "ok"
    # The seeds' textbook cascade (the shipped closed-loop PID settles here: test_pid_closed_loop.py), on the servos.
    textbook = dataclasses.replace(aerosonde, design=dataclasses.replace(aerosonde.design,
                                                                  pid=(("method", "textbook"),)))
    heavy = dataclasses.replace(textbook, mass=dataclasses.replace(textbook.mass, m=textbook.mass.m * 1.3))
    res = fly(heavy, "pid", "altitude-step")
    v = res.verdict
    assert v.verdict == "limit cycle", v.detail
    cycles = [f for f in v.evidence if f["verdict"] == "limit cycle"]
    assert {f["channel"] for f in cycles} >= {"altitude"}
    alt = next(f for f in cycles if f["channel"] == "altitude")
    assert 2.0 < alt["period_s"] < 5.0 and alt["value"] > 0.5
    s = res.summary()
    assert s["verdict"] == "limit cycle" and "period" in s["verdict_detail"]
    assert s["verdict_evidence"] == v.evidence and "window_s" in s["verdict_windows"]


def test_aerosonde_pid_pitch_ringing_is_lightly_damped(aerosonde):
    # the case: the shipped PID's pitch rings at 2.18 rad/s with zeta ~ 0.07 after the altitude step
    # (measured here: zeta 0.083 at 2.2 rad/s over 10 half cycles, first peak 11.6 deg; on the 40 rad/s servos 0.062 at
    # 2.23 rad/s over 13); it used to be "settled". That PID is now the seeds' textbook cascade: the shipped
    # closed-loop design settles (test_pid_closed_loop.py)
    textbook = dataclasses.replace(aerosonde, design=dataclasses.replace(aerosonde.design,
                                                                  pid=(("method", "textbook"),)))
    res = fly(textbook, "pid", "altitude-step")
    v = res.verdict
    assert v.verdict == "lightly damped", v.detail
    theta = next(f for f in v.evidence if f["channel"] == "theta")
    assert theta["kind"] == "damping" and 0.04 < theta["value"] < 0.1 and theta["wn"] == pytest.approx(2.2, rel=0.1)
    env = res.metrics["envelope"]
    assert env["phi_max_used"] < math.radians(1.0) and 0.0 < env["alpha_max_used"] < aerosonde.aero.alpha_max


def test_tally_gives_the_majority_with_its_count_and_ties_to_the_worse():
    t = tally(["settled"] * 3 + ["not settled"] * 2)
    assert (t.verdict, t.count, t.n, t.label) == ("settled", 3, 5, "settled 3/5")
    assert t.counts == {"not settled": 2, "settled": 3}  # worst first
    assert tally(["settled", "chattering"]).verdict == "chattering"  # a tie: the worse
    assert tally(["error", "settled"]).verdict == "error"
    assert tally(["saturated"]).label == "saturated"  # one run: no count
    assert tally(["lightly damped"] * 4 + ["settled"]).to_json()["label"] == "lightly damped 4/5"
    with pytest.raises(ValueError, match="unknown verdicts"):
        tally(["ok"])
    with pytest.raises(ValueError, match="at least one"):
        tally([])
