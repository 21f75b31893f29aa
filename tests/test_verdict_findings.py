"""Verdicts of controllers built to fail one way each: chatter, a ringing attitude, a wandering channel, a short
run (fwctl.sim.verdict); and the same verdict for the same flight whichever command flies it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.design.registry import make_controller
from fwctl.model.state import Ctrl, Obs
from fwctl.sim.harness import model_for
from fwctl.sim.runner import fly
from fwctl.sim.verdict import VERDICTS


class Wrapped:
    """A shipped controller whose command is altered by ``alter(t, y, u) -> u`` (a controller built to fail)."""

    def __init__(self, inner, alter, name):
        self.inner, self.alter, self.dt, self.name = inner, alter, inner.dt, name

    def reset(self, t0=0.0):
        self.inner.reset(t0)
        reset = getattr(self.alter, "reset", None)
        if reset is not None:
            reset()

    def step(self, t, y, ref):
        return self.alter(t, y, np.array(self.inner.step(t, y, ref), dtype=float))

    def stats(self):
        return self.inner.stats()


def wrapped(base, alter, name):
    def factory(ac, trim, lin):
        return Wrapped(make_controller(base, ac, trim, model=model_for(ac)), alter, name)

    factory.__name__ = name
    return factory


class RudderDither:
    """+-3 deg added to the rudder, reversed every controller sample: a two-sample chatter."""

    def __init__(self):
        self.reset()

    def reset(self):
        self.sign = 1.0

    def __call__(self, t, y, u):
        self.sign = -self.sign
        u[Ctrl.RUDDER] += math.radians(3.0) * self.sign
        return u


class PitchRateInversion:
    """Subtracts a pitch-rate feedback from the elevator: the short period loses its damping."""

    def __init__(self, k_q):
        self.k_q = k_q

    def __call__(self, t, y, u):
        u[Ctrl.ELEVATOR] -= self.k_q * y[Obs.Q]
        return u


class ClimbRelay:
    """+-3 deg added to the elevator, pushing the way the aircraft climbs or sinks, switching at most every 0.5 s."""

    def __init__(self, amp_deg=3.0):
        self.amp = math.radians(amp_deg)
        self.reset()

    def reset(self):
        self.sign, self.t_last = 1.0, -1.0

    def __call__(self, t, y, u):
        climbing = y[Obs.THETA] - y[Obs.ALPHA] > 0.0
        s = -1.0 if climbing else 1.0  # climbing: more nose-up elevator (delta_e < 0)
        if s != self.sign and t - self.t_last >= 0.5:
            self.sign, self.t_last = s, t
        u[Ctrl.ELEVATOR] += self.amp * self.sign
        return u


class TelegraphRelay:
    """+-2 deg added to the elevator, switching sign after a random dwell of 0.5-1.5 s (irregular by design)."""

    def __init__(self, seed=3):
        self.seed = seed
        self.reset()

    def reset(self):
        self.rng = np.random.default_rng(self.seed)
        self.sign, self.t_next = 1.0, 0.0

    def __call__(self, t, y, u):
        if t >= self.t_next:
            self.sign = -self.sign
            self.t_next = t + self.rng.uniform(0.5, 1.5)
        u[Ctrl.ELEVATOR] += math.radians(2.0) * self.sign
        return u


def channels(v, verdict=None):
    return {f["channel"] for f in v.evidence if verdict is None or f["verdict"] == verdict}


def test_evidence_entries_have_the_documented_keys(aerosonde_rate_limited):
    # the default rate-limited actuators: the Aerosonde's 40 rad/s servos would filter the injected dither
    aerosonde = aerosonde_rate_limited
    v = fly(aerosonde, wrapped("lqr", RudderDither(), "lqr_chatter"), "altitude-step", duration=20.0).verdict
    assert v.verdict in VERDICTS and v.evidence
    for f in v.evidence:
        assert {"verdict", "kind", "channel", "value", "limit", "unit"} <= set(f)
        assert f["verdict"] in VERDICTS and math.isfinite(f["value"]) and math.isfinite(f["limit"])
    ranks = [VERDICTS.index(f["verdict"]) for f in v.evidence]
    assert ranks == sorted(ranks)  # worst first


def test_a_chattering_rudder_is_chattering(aerosonde_rate_limited):
    # the default rate-limited actuators: the Aerosonde's 40 rad/s servos would filter the injected dither
    aerosonde = aerosonde_rate_limited
    # the unaltered LQR is settled on this run (test_lqr_is_settled_in_calm_air below)
    v = fly(aerosonde, wrapped("lqr", RudderDither(), "lqr_chatter"), "altitude-step").verdict
    assert v.verdict == "chattering", v.detail
    f = v.evidence[0]
    assert f["channel"] == "delta_r" and f["kind"] in ("reversals", "rate limit") and f["value"] > f["limit"]


def test_a_ringing_pitch_is_lightly_damped(aerosonde_rate_limited):
    # the default rate-limited actuators: the Aerosonde's 40 rad/s servos would filter the injected dither
    aerosonde = aerosonde_rate_limited
    v = fly(aerosonde, wrapped("lqr", PitchRateInversion(0.38), "lqr_ringing"), "altitude-step").verdict
    # 0.38 rad/(rad/s) leaves the short period at zeta ~ 0.01 (0.4 makes it a limit cycle, 0.35 is settled)
    assert v.verdict == "lightly damped", v.detail
    damped = [f for f in v.evidence if f["kind"] == "damping"]
    assert "theta" in {f["channel"] for f in damped}, v.evidence
    assert all(f["value"] < f["limit"] == 0.1 and f["half_cycles"] >= 5 for f in damped)


def test_an_elevator_relay_keeps_the_altitude_wandering(aerosonde):
    # measured: altitude RMS error 0.91 m over the final 10 s (2.5 m peak to peak) against the fixed 0.5 m band
    v = fly(aerosonde, wrapped("lqr", ClimbRelay(), "lqr_relay"), "altitude-step").verdict
    assert v.verdict != "settled", v.detail
    assert "altitude" in channels(v), v.evidence
    wander = [f for f in v.evidence if f["kind"] == "wander" and f["channel"] == "altitude"]
    assert wander and wander[0]["limit"] == pytest.approx(0.5)  # calm air: the band alone, not the run's spread


def test_an_irregular_relay_the_lqr_rejects_stays_settled(aerosonde):
    # +-2 deg random telegraph: the LQR holds the altitude within 0.2 m RMS (0.74 m peak to peak), inside 0.5 m
    v = fly(aerosonde, wrapped("lqr", TelegraphRelay(), "lqr_telegraph"), "altitude-step").verdict
    assert v.verdict == "settled", v.detail


def test_lqr_is_settled_in_calm_air(aerosonde):
    v = fly(aerosonde, "lqr", "altitude-step").verdict
    assert v.verdict == "settled" and v.evidence == [], v.detail


def test_a_run_shorter_than_its_step_is_not_settled(aerosonde):
    # 3 s of a 20 m climb: about 15 m still to go; the final window starts before the step
    v = fly(aerosonde, "lqr", "altitude-step", duration=3.0).verdict
    assert v.verdict != "settled", v.detail  # the throttle is also on its limit: "saturated" comes first
    kinds = {f["kind"] for f in v.evidence}
    assert "too short" in kinds and "altitude" in channels(v, "not settled")


@pytest.mark.parametrize("compute_delay", [False, True])
def test_two_sample_chatter_is_chattering_with_or_without_compute_delay(aerosonde_rate_limited, compute_delay):
    aerosonde = aerosonde_rate_limited  # the default actuators (the servos would filter the two-sample dither)
    # a chatter at two samples' period is "chattering", not a limit cycle of period 2 dt (nor settled)
    v = fly(
        aerosonde, wrapped("lqr", RudderDither(), "lqr_chatter"), "altitude-step", compute_delay=compute_delay
    ).verdict
    assert v.verdict == "chattering", v.detail
    assert v.evidence[0]["channel"] == "delta_r"
    assert not [f for f in v.evidence if f["verdict"] == "limit cycle" and f["channel"] == "delta_r"]


def test_the_same_flight_gets_the_same_verdict_in_simulate_and_compare(aerosonde):
    # issue 22: the rudder chatter that simulate and compare judged differently; the comparison flies with one
    # sample of computation delay, so simulate does too here
    from fwctl.studies.compare import Settings, fly_case

    rec, _, _ = fly_case(("aerosonde", "course-step", "truth", "light", "lqr"), Settings(seed=2, compute_delay=True))
    sim = fly(aerosonde, "lqr", "course-step", wind="light", seed=2, compute_delay=True).summary()
    # the LQR designed without servos chattered its rudder here; the servo-aware design (issue 21) flies it settled,
    # and both judge it alike
    assert rec["verdict"] == sim["verdict"] == "settled" and rec["verdict_detail"] == sim["verdict_detail"]
