"""The X8's LQR rides out moderate turbulence (gust-rejection, one sample of computation delay, as ``fwctl compare``
flies it): no run of 30 seeds departs, and the bank stays within 20 deg.

Measured before the fix: 7 of the first 20 seeds rolled past 85 deg (the harness's divergence limit). The suspect
was the law's servo predictor, which knows no elevon position or rate limit; but the elevons reached their limits
only in the last 0.4-0.7 s of each of those runs, after the bank had passed 65 deg, and never moved at their rate
limit. The cause was the bank-error clip of the LQR law (``ErrorLimits.bank``, then 0.1 rad): it capped the bank
term of the aileron command at K_phi 0.1 rad (6.3 deg of aileron) while the sideslip feedback and the bank integral,
not capped, grew past it in the gusts (the integral to 0.58 rad s, 0.04 rad of aileron against the bank). With the
clip at 0.2 rad and the X8's ``[design.lqr]`` bank 0.05 rad and roll rate 0.5 rad/s: 0 of 30 depart, the largest
bank is 8 deg (PID 6 deg, MPC 33 deg). Either change alone leaves departures (the clip alone: seeds 4 and 22; the
weights alone: seed 22, and 82 deg on seed 4), which is what this test catches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.model.state import X
from fwctl.sim.runner import fly_scenario
from fwctl.sim.scenario import load_scenario

SEEDS = range(30)
MAX_BANK = math.radians(20.0)  # [rad]; measured 8 deg at most


@pytest.fixture(scope="module")
def x8():
    return shipped_aircraft("x8")


def test_x8_lqr_rides_out_moderate_turbulence(x8):
    worst = {}
    for seed in SEEDS:
        sc = load_scenario("gust-rejection", x8, wind="moderate", seed=seed)
        f = fly_scenario(sc, "lqr", compute_delay=True, delay_compensation=True)
        tr = f.trajectory
        assert not tr.diverged, (seed, tr.reason)
        worst[seed] = float(np.abs(tr.x[:, X.PHI]).max())
    over = {s: round(math.degrees(v), 1) for s, v in worst.items() if v > MAX_BANK}
    assert not over, f"bank beyond {math.degrees(MAX_BANK):g} deg [deg] by seed: {over}"
