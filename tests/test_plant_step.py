"""The compiled plant step (actuators + RK4 + observation + envelope flag) and the harness loop around it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from closed_loop_reference import reference_runs
from conftest import shipped_aircraft

from fwctl.model.state import NU, NW, Obs, X
from fwctl.sim.harness import DivergenceLimits, envelope
from fwctl.sim.plant import Actuators, Envelope, Plant, observation

REFERENCE = Path(__file__).parent / "reference" / "closed_loop_976e0d6.npz"


def test_runs_match_the_recorded_harness():
    """Every sample of three seeded runs (turbulence, actuator lag, a multi-rate schedule, a divergence) matches
    the one recorded with the harness before the compiled plant step (commit 976e0d6).

    The recording was made on another CPU: FMA contraction and another libm change the last bits (8.5e-26 on a
    state that is zero to round-off was seen on an AMD EPYC), so the comparison is at a stated tolerance,
    relative 1e-9 and absolute 1e-9 (SI units, radians), far below any physical effect and far above round-off
    carried through 60 s of flight. The divergence reason and the run lengths must be the same exactly."""
    ref = np.load(REFERENCE)
    new = reference_runs()
    assert sorted(new) == sorted(ref.files)
    for key in ref.files:
        if ref[key].dtype.kind == "U":
            assert str(new[key]) == str(ref[key]), key
        else:
            assert new[key].shape == ref[key].shape, key
            np.testing.assert_allclose(new[key], ref[key], rtol=1e-9, atol=1e-9, err_msg=key)
    assert str(ref["2_reason"]).startswith("attitude")


def test_advance_equals_the_model_rk4_step(aerosonde_rate_limited_model, trim_25ms):
    """One plant step with the trim inputs held is the model's RK4 step, its observation and its derivative (the
    default rate-limited actuators: the airframe without its [actuators] servos)."""
    aerosonde_model = aerosonde_rate_limited_model
    p = Plant(aerosonde_model, Actuators.from_aircraft(aerosonde_model.aircraft), 0.01)
    w0, w1 = np.array([1.0, -2.0, 0.0, 0.3, 0.1, -0.2]), np.array([1.1, -2.0, 0.1, 0.2, 0.0, -0.1])
    p.reset(trim_25ms.x, trim_25ms.u, w0)
    p.advance(trim_25ms.u, w0, w1)
    xn = aerosonde_model.step(trim_25ms.x, trim_25ms.u, 0.01, w0)
    np.testing.assert_allclose(p.x, xn, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(p.y, observation(aerosonde_model, xn, w1), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(p.xdot, aerosonde_model.xdot(xn, trim_25ms.u, w1), rtol=1e-12, atol=1e-10)
    np.testing.assert_array_equal(p.u, trim_25ms.u)
    assert p.flag == 0.0
    p.step(w1, w1)  # the older two-call API: actuate() then step() integrates with the current positions
    p.actuate(trim_25ms.u + 0.01)
    assert np.all(np.abs(p.u - trim_25ms.u) > 0)


@pytest.mark.parametrize(
    "index, value, reason",
    [
        (X.PD, 1.0, "ground contact"),
        (Obs.VA, 5.0, "stall: airspeed"),
        (Obs.ALPHA, 0.6, "stall: alpha"),
        (X.PHI, -1.6, "attitude: bank"),
        (X.THETA, 1.4, "attitude: pitch"),
        (X.U, math.nan, "non-finite state"),
        (X.Q, math.inf, "non-finite state"),
    ],
)
def test_envelope_flag_agrees_with_the_reason(aerosonde, aerosonde_model, trim_25ms, index, value, reason):
    """The compiled flag (set on the observation after a step) is non-zero exactly when the Python check
    names a reason, for each threshold and for non-finite states."""
    env = envelope(aerosonde, DivergenceLimits())
    p = Plant(aerosonde_model, Actuators.from_aircraft(aerosonde), 0.01, env)
    p.reset(trim_25ms.x, trim_25ms.u, np.zeros(NW))
    assert p.flag == 0.0 and env.violation(p.y.tolist()) == ""
    x = trim_25ms.x.copy()
    if index == Obs.VA:  # air data are reached through the state: airspeed through u, alpha through w
        x[X.U], x[X.W] = value, 0.0
    elif index == Obs.ALPHA:
        x[X.W] = x[X.U] * math.tan(value)
    else:
        x[index] = value
    p.reset(x, trim_25ms.u, np.zeros(NW))
    p.advance(trim_25ms.u, np.zeros(NW), np.zeros(NW))
    flag = p.flag
    assert env.violation(p.y.tolist()).startswith(reason)
    assert flag != 0.0 or math.isnan(flag)
    if reason == "non-finite state":
        assert math.isnan(flag)


def test_controller_output_of_the_wrong_shape_is_named(aerosonde):
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import standard_scenario

    class Three:
        name, dt = "three", 0.01

        def reset(self, t0=0.0):
            pass

        def step(self, t, y, ref):
            return np.zeros(3)

    with pytest.raises(ValueError, match=r"controller 'three': step\(\) must return an array of shape \(4,\)"):
        run(standard_scenario("altitude-step", aerosonde, duration=1.0), Three())
    with pytest.raises(ValueError, match="lag"):
        Actuators((-1.0,) * NU, (1.0,) * NU, (1.0,) * NU, lag=-0.1)
    assert Envelope().violation([0.0] * 16) == ""


def test_wrap_pi_scalar_path_equals_the_array_path():
    """The float fast path of wrap_pi gives the array path's bits (signs of zero included), NaN for NaN/inf."""
    from fwctl.model.frames import wrap_pi

    rng = np.random.default_rng(0)
    a = np.concatenate([rng.uniform(-50, 50, 20000), rng.uniform(-1e6, 1e6, 5000),
                        [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 1e300,
                         np.nextafter(math.pi, 4), np.nextafter(-math.pi, -4)]])  # fmt: skip
    vec = wrap_pi(a)
    scalar = np.array([wrap_pi(float(v)) for v in a])
    assert np.array_equal(vec, scalar) and np.array_equal(np.signbit(vec), np.signbit(scalar))
    assert math.isnan(wrap_pi(math.nan)) and math.isnan(wrap_pi(math.inf))


def test_a_non_finite_state_ends_the_run_before_the_controller_sees_it(aerosonde):
    """A NaN command makes the next state NaN: the run ends as diverged ("non-finite state") at that step, the
    strict controller (which raises on a non-finite observation, like the PID) is not called with it."""
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import standard_scenario

    class Strict:
        name, dt = "strict", 0.01

        def __init__(self, u):
            self.u, self.seen = u, 0

        def reset(self, t0=0.0):
            pass

        def step(self, t, y, ref):
            if not np.all(np.isfinite(y)):
                raise ValueError("the observation contains NaN or inf")
            self.seen += 1
            return self.u if t < 0.5 else np.full(NU, math.nan)

    sc = standard_scenario("altitude-step", aerosonde, duration=2.0)
    c = Strict(sc.trim.u.copy())
    tr = run(sc, c)
    assert tr.diverged and tr.reason == "non-finite state"
    assert len(tr.t) == 52 and c.seen == 51  # the NaN command at step 50, the NaN state at step 51
    assert np.all(np.isfinite(tr.x[:51])) and not np.all(np.isfinite(tr.x[51]))


@pytest.mark.parametrize("delay", [False, True])
def test_the_loop_without_estimator_equals_the_general_loop(aerosonde, monkeypatch, delay):
    """The harness's second loop (true state, controller at the plant rate) records what its general loop
    records, bit for bit: the PID in turbulence and in still air, a run ending on the envelope (the flagged last
    step goes back to the general loop), a non-finite state, with and without the computation delay."""
    from fwctl.bench.closed_loop import HoldTrim
    from fwctl.design.registry import make_controller
    from fwctl.sim import harness
    from fwctl.sim.scenario import standard_scenario

    class Kick(HoldTrim):  # trim inputs, then a full-deflection aileron (ends on the bank limit), or NaN
        def __init__(self, u, dt, bad):
            super().__init__(u, dt)
            self.bad = bad

        def step(self, t, y, ref):
            if t < 0.3:
                return self.u
            return np.full(NU, math.nan) if self.bad else self.u + np.array([0.0, 0.5, 0.0, 0.0])

    runs = []
    for fast in (True, False):
        monkeypatch.setattr(harness, "_FAST_LOOP", fast)
        out = []
        for wind, ctrl in (("moderate", "pid"), (None, "pid"), (None, "kick"), (None, "nan")):
            sc = standard_scenario("climbing-turn", aerosonde, wind=wind, seed=2, duration=3.0)
            c = (make_controller("pid", aerosonde, sc.trim) if ctrl == "pid" else
                 Kick(sc.trim.u.copy(), 0.01, ctrl == "nan"))  # fmt: skip
            out.append(harness.run(sc, c, compute_delay=delay))
        runs.append(out)
    for a, b in zip(*runs, strict=True):
        assert a.reason == b.reason and len(a.t) == len(b.t) and len(a.compute_time) == len(b.compute_time)
        for f in ("x", "y", "u", "u_cmd", "ref", "wind"):
            assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
        assert a.controller_stats == b.controller_stats
    assert [r.reason.split(":")[0] for r in runs[0]] == ["", "", "attitude", "non-finite state"]


@pytest.mark.perf
def test_harness_overhead_ratio():
    """The harness's own cost per step (a do-nothing controller's run minus the plant step) against the plant
    step, both measured here (thread CPU-time minima). Measured on the shared 2-core machine: 1.2-1.5x (target
    of issue 16: < 1.5x); the gate of 3 leaves room for load and still catches per-step work added to the loop."""
    import time

    from fwctl.bench.closed_loop import HoldTrim
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.scenario import standard_scenario

    ac = shipped_aircraft("aerosonde")
    sc = standard_scenario("altitude-step", ac, duration=30.0)
    hold = HoldTrim(sc.trim.u.copy(), 0.01)
    run(sc, hold)
    p = Plant(model_for(ac), Actuators.from_aircraft(ac), sc.dt)
    p.reset(sc.trim.x, sc.trim.u, np.zeros(NW))
    ev = p.kernel()[0][0]
    best, step = math.inf, math.inf
    for _ in range(5):
        c0 = time.thread_time()
        for _ in range(sc.n_steps):
            ev()
        step = min(step, (time.thread_time() - c0) / sc.n_steps)
        c0 = time.thread_time()
        run(sc, hold)
        best = min(best, (time.thread_time() - c0) / sc.n_steps)
    assert (best - step) / step < 3.0
