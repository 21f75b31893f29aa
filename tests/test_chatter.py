"""No shipped design chatters in a steady wind (issue 21: "in steady winds of up to 10 m/s from any direction, no
actuator sits on its rate limit more than 5 % of a calm run").

Each shipped design (the aircraft files' ``[design.*]``, their servos, one sample of computation delay and, for the
MPC and NMPC, the delay compensation, as ``fwctl compare`` flies them) holds constant references for 30 s in a
steady wind, no turbulence, from the trim in that air mass. A trimmed run without excitation sits at the trim to
1e-15 (a lightly damped fast mode would show only through rounding), so each run gets one small 1-cosine gust, 2 m/s
on every body axis for 1 s at t = 1 s: it excites every mode and ends long before the run does. The fraction of
samples on which each applied actuator moves at its rate limit (:func:`fwctl.sim.metrics.saturation`, the harness's
own measure) must stay <= 5 %; the run must not diverge, nor be judged chattering or a limit cycle.

Measured on the shipped designs: 0.0 on every actuator, aircraft, controller and direction (the largest surface
rate in a 10 m/s wind with an 8 m/s gust is 2.0 rad/s of the 3.5 rad/s limit, the Aerosonde LQR's rudder). The
test can fail: the PID's loops designed on the trim in the crosswind instead of the still-air one (the bug behind
the issue's chattering rudder; both re-trims of ``pid_design`` removed) hold the Aerosonde's rudder on its rate limit
70 % of the run in a 10 m/s wind towards 90 deg (four Aerosonde PID cases fail); the LQR designed on the Jacobian of
the trim in the wind (``design_model`` bypassed) diverges in four of the eight 10 m/s directions. The X8 cases also
guard the rudderless re-trim (:func:`fwctl.model.trim.sideslip_request`): every X8 controller failed to build in a
steady wind (``TrimError``: its trim sideslip, 2e-4 rad, was passed back to ``trim`` as a request).

Directions: eight at 10 m/s (every 45 deg, so head-, tail-, cross- and quartering winds both ways) and four at
4 m/s (where the issue saw the PID rudder chatter from 1 m/s). The NMPC flies the four cardinal 10 m/s directions
only (1.5 s a run against 0.1-0.7 s); it is not flown on the X8, whose NMPC does not build (a shape error in
``nmpc_problem``, on main too).
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from conftest import shipped_aircraft

from fwctl.model.wind import DiscreteGust
from fwctl.sim.metrics import INPUT_NAMES, saturation
from fwctl.sim.runner import fly_scenario
from fwctl.sim.scenario import load_scenario

AIRCRAFT = ("aerosonde", "cessna172", "x8")
DURATION = 30.0  # [s]
RATE_LIMIT_FRACTION = 0.05  # the bound
NUDGE = DiscreteGust(start=1.0, duration=1.0, amplitude=(2.0, 2.0, 2.0))  # [s], [s], [m/s] body axes
WINDS = [(10.0, d) for d in range(0, 360, 45)] + [(4.0, d) for d in range(0, 360, 90)]  # ([m/s], [deg] toward)
CARDINAL = [(10.0, d) for d in range(0, 360, 90)]

CASES = [(a, c, w) for a in AIRCRAFT for c in ("pid", "lqr", "mpc") for w in WINDS]
CASES += [(a, "nmpc", w) for a in AIRCRAFT if a != "x8" for w in CARDINAL]


def steady_wind(speed: float, toward_deg: float) -> tuple[float, float, float]:
    """A horizontal NED wind of ``speed`` [m/s] blowing towards ``toward_deg`` [deg] (0 north, 90 east)."""
    a = math.radians(toward_deg)
    return (speed * math.cos(a), speed * math.sin(a), 0.0)


@pytest.fixture(scope="module")
def aircraft():
    return {a: shipped_aircraft(a) for a in AIRCRAFT}


@pytest.mark.parametrize(("name", "controller", "wind"), CASES, ids=[f"{a}-{c}-{w[0]:g}mps-{w[1]}deg"
                                                                      for a, c, w in CASES])  # fmt: skip
def test_no_actuator_sits_on_its_rate_limit_in_a_steady_wind(aircraft, name, controller, wind):
    w = steady_wind(*wind)
    sc = load_scenario("gust-rejection", aircraft[name], wind="none", duration=DURATION, steady_wind=w)
    sc = dataclasses.replace(sc, wind=dataclasses.replace(sc.wind, gusts=(NUDGE,)))
    design = {} if controller == "pid" else {"delay_compensation": True}
    f = fly_scenario(sc, controller, compute_delay=True, **design)
    assert not f.trajectory.diverged, (w, f.trajectory.reason)
    sat = saturation(f.trajectory)
    rates = {nm: sat[nm]["rate"] for nm in INPUT_NAMES}
    assert max(rates.values()) <= RATE_LIMIT_FRACTION, (w, rates)
    assert f.verdict.verdict not in ("chattering", "limit cycle"), (w, f.verdict.detail)
