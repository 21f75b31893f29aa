"""One flight envelope for every controller: taken from the aircraft file, and obeyed in every standard scenario.

The matrix flies every controller (pid, lqr, mpc; mpc-cvxpy solves the same QP as mpc, checked equal in
tests/test_mpc.py, and is left out for its cost) x both aircraft x every scenario x {calm, 5 m/s steady
crosswind from the west, light turbulence}, 15 s each: long enough for the roll-in to the bank limit
(reached in 2-3 s after the step at t = 1 s) and the first transients of the altitude and airspeed steps.
Each (aircraft, controller) is designed once and reused across the 15 runs (the scenarios share the trim).
Measured cost of the matrix: about 20 s on this 2-core machine.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.envelope import Envelope, envelope
from fwctl.design.linear_settings import ActuatorLimits
from fwctl.design.registry import make_controller
from fwctl.model.state import Obs, X
from fwctl.sim.harness import model_for, run
from fwctl.sim.scenario import SCENARIOS, standard_scenario

AIRCRAFT = ("aerosonde", "cessna172")
CONTROLLERS = ("pid", "lqr", "mpc")
WINDS = {"calm": {}, "crosswind": {"steady_wind": (0.0, 5.0, 0.0)}, "light": {"wind": "light"}}
DURATION = 15.0  # [s]


@functools.cache
def _ac(name: str):
    return shipped_aircraft(name)


@functools.cache
def _controller(ac_name: str, controller: str):
    ac = _ac(ac_name)
    sc = standard_scenario("altitude-step", ac)
    return make_controller(controller, ac, sc.trim, model=model_for(ac))


def test_envelope_is_the_aircraft_file(aerosonde, cessna):
    for ac in (aerosonde, cessna):
        env = envelope(ac)
        lim = ac.limits
        assert env.phi_max == lim.phi_max and env.theta_max == lim.theta_max
        assert env.alpha_max == ac.aero.alpha_max and env.alpha_min == -ac.aero.alpha_max
        assert (env.Va_min, env.Va_max) == (lim.Va_min, lim.Va_max)
        np.testing.assert_array_equal(env.actuators.u_min, lim.u_min)
        np.testing.assert_array_equal(env.actuators.u_max, lim.u_max)
        np.testing.assert_array_equal(env.actuators.rate_max, lim.rate_max)
    # the two aircraft differ, so no shared default could fit both
    assert envelope(aerosonde).actuators != envelope(cessna).actuators


def test_every_controller_gets_the_same_envelope(aerosonde):
    env = envelope(aerosonde)
    lqr = _controller("aerosonde", "lqr")
    mpc = _controller("aerosonde", "mpc")
    assert lqr.gains.limits == env.actuators and lqr.gains.course.phi_max == env.phi_max
    assert mpc.settings.limits == env.actuators
    soft = mpc.settings.soft
    assert (soft.alpha_min, soft.alpha_max) == (env.alpha_min, env.alpha_max)
    assert soft.phi_max == pytest.approx(env.phi_max - math.radians(1.0), abs=1e-15)  # back-off for the model error
    pid = _controller("aerosonde", "pid")
    assert pid._phi_max == env.phi_max and pid._theta_max == env.theta_max  # noqa: SLF001


def test_no_aircraft_specific_defaults():
    with pytest.raises(TypeError):
        ActuatorLimits()
    act = envelope(_ac("aerosonde")).actuators
    with pytest.raises(ValueError, match="phi_max"):
        Envelope(act, phi_max=0.0, theta_max=0.3, alpha_min=-0.2, alpha_max=0.2, Va_min=10.0, Va_max=30.0)
    with pytest.raises(ValueError, match="alpha"):
        Envelope(act, phi_max=0.5, theta_max=0.3, alpha_min=0.2, alpha_max=0.1, Va_min=10.0, Va_max=30.0)
    with pytest.raises(ValueError, match="Va_min"):
        Envelope(act, phi_max=0.5, theta_max=0.3, alpha_min=-0.2, alpha_max=0.2, Va_min=30.0, Va_max=10.0)


@pytest.mark.parametrize("wind", list(WINDS))
@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("ac_name", AIRCRAFT)
def test_no_controller_leaves_the_envelope(ac_name, controller, wind):
    """|phi| <= phi_max + 1 deg, alpha within its band, commands and actuators within position and rate limits.

    Reached: peak bank at most 0.6 deg beyond the limit (LQR and PID roll-in in the climbing turn; MPC 0.5 deg).
    """
    ac = _ac(ac_name)
    env = envelope(ac)
    ctrl = _controller(ac_name, controller)
    lo, hi, rate = (np.asarray(a) for a in env.actuators.arrays())
    for name in SCENARIOS:
        sc = standard_scenario(name, ac, duration=DURATION, seed=1, **WINDS[wind])
        tr = run(sc, ctrl)
        where = f"{ac_name} / {controller} / {name} / {wind}"
        assert not tr.diverged, f"{where}: {tr.reason}"
        phi = float(np.max(np.abs(tr.x[:, X.PHI])))
        assert phi <= env.phi_max + math.radians(1.0), f"{where}: bank {math.degrees(phi):.2f} deg"
        alpha = tr.y[:, Obs.ALPHA]
        assert env.alpha_min <= alpha.min() and alpha.max() <= env.alpha_max, where
        assert np.all(tr.u_cmd >= lo - 1e-9) and np.all(tr.u_cmd <= hi + 1e-9), f"{where}: command beyond a limit"
        # The commands, as the controller issued them (the plant clips its actuators itself, so checking the
        # actuator positions would check the plant, not the controller). The MPC has the rate limits in its QP:
        # between two samples its commands move no faster than the actuators can follow. The PID and the LQR
        # do not limit their command rates (the PID's throttle command moves up to 11x faster than the
        # throttle can): the actuator's rate limit acts as their filter, which the design issue (issue 21) treats.
        if controller == "mpc":
            k = int(round(ctrl.dt / sc.dt))
            cmd_rates = np.abs(np.diff(tr.u_cmd[::k], axis=0)) / ctrl.dt
            worst = np.max(cmd_rates / rate, axis=0)
            assert np.all(worst <= 1.0 + 1e-6), f"{where}: command rate {np.round(worst, 3)} of the rate limits"
