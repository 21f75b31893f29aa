"""Closed-loop harness: multi-rate timing, actuators, divergence handling, metrics on known responses."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from fwctl.design.protocol import Controller, Ref
from fwctl.model.state import Ctrl, Obs, X
from fwctl.sim.harness import run
from fwctl.sim.metrics import compute_metrics, overshoot, rise_time, settling_time, step_metrics
from fwctl.sim.plant import Actuators, Plant
from fwctl.sim.scenario import SCENARIOS, Reference, Step, standard_scenario


class Hold:
    """Holds fixed inputs; counts its calls."""

    name = "hold"

    def __init__(self, u, dt=0.01):
        self.u, self.dt, self.calls = np.asarray(u, float), dt, 0

    def reset(self, t0=0.0):
        self.calls = 0

    def step(self, t, y, ref):
        self.calls += 1
        return self.u

    def stats(self):
        return {"calls": self.calls}


def test_the_protocol_checks_its_members():
    """The runtime-checkable protocol accepts an object with every member and rejects one without ``step``."""

    class NoStep:
        name, dt = "nostep", 0.01

        def reset(self, t0=0.0):
            pass

        def stats(self):
            return {}

    assert isinstance(Hold(np.zeros(4)), Controller)
    assert not isinstance(NoStep(), Controller)


def test_trim_hold_stays_put(cessna):
    """From trim with the trim inputs held and no wind, the Cessna (all modes stable) keeps Va, h and course."""
    sc = standard_scenario("altitude-step", cessna, duration=20.0)
    tr = run(sc, Hold(sc.trim.u))
    assert not tr.diverged
    assert np.max(np.abs(tr.y[:, Obs.VA] - sc.trim.Va)) < 1e-6
    assert np.max(np.abs(-tr.x[:, X.PD] - sc.trim.altitude)) < 1e-4
    assert np.max(np.abs(tr.y[:, Obs.CHI])) < 1e-6


def test_multirate_controller_calls(aerosonde):
    sc = standard_scenario("course-step", aerosonde, duration=2.0)
    c = Hold(sc.trim.u, dt=0.05)
    tr = run(sc, c)
    assert c.calls == 2.0 / 0.05 + 1
    assert len(tr.compute_time) == c.calls
    # commands are held between samples: with a command that changes at every sample, the recorded command
    # is constant over each 5 plant steps of a 0.05 s sample and changes at each sample
    ramp = Ramp(sc.trim.u, dt=0.05)
    de = run(sc, ramp).u_cmd[:, Ctrl.ELEVATOR] - sc.trim.u[Ctrl.ELEVATOR]
    blocks = de[: 40 * 5].reshape(40, 5)
    np.testing.assert_array_equal(blocks, blocks[:, :1].repeat(5, axis=1))
    np.testing.assert_allclose(blocks[:, 0], 1e-4 * np.arange(40), atol=1e-15)
    with pytest.raises(ValueError, match="whole multiple"):
        run(sc, Hold(sc.trim.u, dt=0.015))


def test_actuator_limits_rates_and_lag(aerosonde_rate_limited, aerosonde_rate_limited_model):
    """The default actuators (an airframe without [actuators] servos): rate and position limits, first-order lag."""
    aerosonde, aerosonde_model = aerosonde_rate_limited, aerosonde_rate_limited_model
    act = Actuators.from_aircraft(aerosonde, lag=0.05)
    p = Plant(aerosonde_model, act, 0.01)
    tp = SimpleNamespace(x=np.array([0, 0, -100, 25.0, 0, 1.2, 0, 0.05, 0, 0, 0, 0]))
    p.reset(tp.x, np.array([0.0, 0.0, 0.0, 0.5]), np.zeros(6))
    cmd = np.array([1.0, -1.0, 0.2, 2.0])  # beyond every limit
    prev = p.u.copy()
    for _ in range(200):
        p.actuate(cmd)
        assert np.all(np.abs(p.u - prev) <= np.asarray(act.rate_max) * 0.01 + 1e-12)
        assert np.all(p.u >= aerosonde.limits.u_min) and np.all(p.u <= aerosonde.limits.u_max)
        prev = p.u.copy()
    np.testing.assert_allclose(p.u, [aerosonde.limits.delta_e_max, aerosonde.limits.delta_a_min, 0.2, 1.0], atol=1e-6)
    # first-order lag without rate limiting: after one time constant, 63 % of a small step
    act2 = Actuators((-1,) * 4, (1,) * 4, (100.0,) * 4, lag=0.1)
    p2 = Plant(aerosonde_model, act2, 0.01)
    p2.reset(tp.x, np.zeros(4), np.zeros(6))
    for _ in range(10):
        p2.actuate(np.full(4, 0.1))
    assert p2.u[0] == pytest.approx(0.1 * (1 - math.exp(-1.0)), rel=1e-9)


def test_divergence_ends_the_run_with_a_reason(aerosonde):
    sc = standard_scenario("altitude-step", aerosonde, duration=30.0)
    u = sc.trim.u.copy()
    u[Ctrl.ELEVATOR] = aerosonde.limits.delta_e_max  # full nose-down: dives into the ground
    tr = run(sc, Hold(u))
    assert tr.diverged and tr.reason
    assert tr.t[-1] < 30.0
    n = len(tr.t)
    assert tr.x.shape == (n, 12) and tr.u.shape == (n, 4) and tr.y.shape == (n, 16)
    assert np.all(np.isfinite(tr.x))
    m = compute_metrics(tr)
    assert m["duration_flown"] == pytest.approx(tr.t[-1])


def test_zero_wind_scenario_equals_no_wind(aerosonde):
    sc = standard_scenario("course-step", aerosonde, wind="none", duration=3.0)
    assert not np.any(run(sc, Hold(sc.trim.u)).wind)


def test_standard_scenarios_and_errors(aerosonde, cessna):
    for name in SCENARIOS:
        for ac in (aerosonde, cessna):
            sc = standard_scenario(name, ac)
            assert sc.duration > 0 and sc.trim.residual <= 1e-9
    assert standard_scenario("gust-rejection", aerosonde).wind.turbulence.sigma_u > 0
    with pytest.raises(ValueError, match="valid: altitude-step, course-step"):
        standard_scenario("loop", aerosonde)
    with pytest.raises(ValueError, match="valid: none, light, moderate, severe"):
        standard_scenario("course-step", aerosonde, wind="hurricane")


def _second_order(zeta, wn, t, t0=1.0):
    from scipy.signal import lti, step

    s = lti([wn**2], [1, 2 * zeta * wn, wn**2])
    tt = t[t >= t0] - t0
    _, y = step(s, T=tt)
    out = np.zeros_like(t)
    out[t >= t0] = y
    return out


def test_metrics_on_a_known_second_order_response():
    """zeta = 0.5, wn = 2: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 16.30 %, 2 % settling ~ 4/(zeta wn)
    (the exact envelope crossing is 3.7-4.1 s), 10-90 % rise time 0.82 s (1.64 / wn for zeta 0.5)."""
    t = np.arange(0, 20, 0.001)
    y = 20.0 * _second_order(0.5, 2.0, t)
    assert overshoot(y, 0.0, 20.0, t, 1.0) == pytest.approx(math.exp(-math.pi * 0.5 / math.sqrt(0.75)), rel=1e-3)
    assert rise_time(t, y, 0.0, 20.0, 1.0) == pytest.approx(1.64 / 2.0, rel=0.01)
    ts = settling_time(t, 20.0 - y, 0.4, 1.0)
    assert 3.0 < ts < 4.2
    assert settling_time(t, np.where(t > 19, 5.0, 0.0), 0.4, 1.0) is None  # never settles


def test_step_metrics_on_a_synthetic_trajectory():
    t = np.arange(0, 30, 0.01)
    h = 100 + 20 * _second_order(0.7, 1.0, t)
    x = np.zeros((len(t), 12))
    x[:, X.PD] = -h
    y = np.zeros((len(t), 16))
    y[:, :12] = x
    y[:, Obs.VA] = 25.0
    ref = Reference(base=(100.0, 0.0, 25.0, 0.0), steps=(Step(Ref.ALTITUDE, 1.0, 20.0),))
    tr = SimpleNamespace(t=t, x=x, y=y, ref=ref.sample(t), reference=ref)
    m = step_metrics(tr, "altitude")
    assert m["overshoot"] == pytest.approx(math.exp(-math.pi * 0.7 / math.sqrt(1 - 0.49)), rel=1e-2)
    assert abs(m["steady_state_error"]) < 1e-3
    c = step_metrics(tr, "course")
    assert c["rise_time"] is None and c["rms_error"] == 0.0


def test_course_error_is_wrapped():
    t = np.arange(0, 2, 0.01)
    x = np.zeros((len(t), 12))
    y = np.zeros((len(t), 16))
    y[:, Obs.CHI] = math.pi - 0.01  # flying at +179.4 deg
    ref = Reference(base=(0.0, -math.pi + 0.01, 20.0, 0.0))
    tr = SimpleNamespace(t=t, x=x, y=y, ref=ref.sample(t), reference=ref)
    assert step_metrics(tr, "course")["rms_error"] == pytest.approx(0.02, abs=1e-9)


def test_scenario_validation(aerosonde):
    sc = standard_scenario("course-step", aerosonde)
    with pytest.raises(ValueError, match="duration"):
        replace(sc, duration=-1.0)
    with pytest.raises(ValueError, match="channel"):
        Reference(base=(0, 0, 0, 0), steps=(Step(7, 1.0, 1.0),))


def test_plot_writes_png(tmp_path, aerosonde):
    """The run figure holds the trajectory (each response and input against the trajectory's own arrays, in the
    axes' units) and the PNG written shows those curves where they must be (tests/figcheck.py); a blank PNG or one
    of another run fails."""
    from figcheck import assert_png_shows_lines, drawn_fraction, solid_lines

    from fwctl.plotting.figure import save_figure
    from fwctl.plotting.runs import plot_runs

    sc = standard_scenario("course-step", aerosonde, duration=2.0)
    u = sc.trim.u.copy()
    u[Ctrl.AILERON] += 0.04  # a roll that moves the course, bank and sideslip curves (through the 40 rad/s servo)
    tr = run(sc, Hold(u))
    fig = plot_runs([tr])
    ax = np.array(fig.axes).reshape(5, 2)
    deg = 180.0 / math.pi
    expect = {(0, 0): -tr.x[:, X.PD], (2, 0): tr.y[:, Obs.VA], (3, 0): deg * tr.y[:, Obs.BETA],
              (4, 0): deg * tr.x[:, X.PHI], (0, 1): deg * tr.u[:, 0], (1, 1): deg * tr.u[:, 1],
              (2, 1): deg * tr.u[:, 2], (3, 1): tr.u[:, 3], (4, 1): deg * tr.y[:, Obs.ALPHA]}  # fmt: skip
    for (i, j), y in expect.items():
        line = ax[i, j].get_lines()[0]
        np.testing.assert_allclose(line.get_xdata(), tr.t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(line.get_ydata(), y, rtol=1e-12, atol=1e-12)
    chi = ax[1, 0].get_lines()[0].get_ydata() / deg
    np.testing.assert_allclose(np.cos(chi), np.cos(tr.y[:, Obs.CHI]), atol=1e-12)  # course, unwrapped
    ref = ax[1, 0].get_lines()[1]
    assert ref.get_linestyle() == "--" and np.allclose(ref.get_ydata(), deg * tr.ref[:, Ref.COURSE])
    assert np.ptp(deg * tr.x[:, X.PHI]) > 1.0  # the bank curve is no flat line
    p = save_figure(fig, tmp_path / "r.png")
    assert assert_png_shows_lines(fig, p) == 10
    other = run(sc, Hold(sc.trim.u))  # wings level: another bank curve
    q = save_figure(plot_runs([other]), tmp_path / "other.png")
    bank = next(ln for a, ln in solid_lines(fig) if a is ax[4, 0])
    assert drawn_fraction(fig, q, ax[4, 0], bank) < 0.5


class Ramp(Hold):
    """Returns the trim plus a ramp on the elevator: sample k commands ``u0 + k * 1e-4`` (to see the delay)."""

    def step(self, t, y, ref):
        self.calls += 1
        out = self.u.copy()
        out[Ctrl.ELEVATOR] += 1e-4 * (self.calls - 1)
        return out


def test_compute_delay_applies_each_command_one_controller_sample_late(aerosonde):
    sc = standard_scenario("course-step", aerosonde, duration=1.0)
    now = run(sc, Ramp(sc.trim.u, dt=0.05))
    late = run(sc, Ramp(sc.trim.u, dt=0.05), compute_delay=True)
    assert not now.compute_delay and late.compute_delay
    k = np.arange(0, len(now.t), 5)  # controller samples (50 ms at the 10 ms plant step)
    # without delay the command of sample j acts from sample j; with it, from sample j + 1 (trim first)
    np.testing.assert_allclose(now.u_cmd[k, Ctrl.ELEVATOR] - sc.trim.u[0], 1e-4 * np.arange(len(k)), atol=1e-15)
    np.testing.assert_allclose(late.u_cmd[k[1:], Ctrl.ELEVATOR], now.u_cmd[k[:-1], Ctrl.ELEVATOR], atol=1e-15)
    assert late.u_cmd[0, Ctrl.ELEVATOR] == now.u_cmd[0, Ctrl.ELEVATOR] == sc.trim.u[0]
    np.testing.assert_array_equal(late.u_cmd[1:5], late.u_cmd[:1].repeat(4, axis=0))  # held between samples


class RecordingTruth:
    """The truth estimator, recording the inputs the harness feeds it and taking a measurable time."""

    name, dt, uses_truth = "truth", 0.01, True

    def __init__(self):
        from fwctl.estimation import TruthEstimator

        self.inner, self.u = TruthEstimator(0.01), []

    def reset(self, x0, u0, t0=0.0):
        self.inner.reset(x0, u0, t0)
        self.u = []

    def step(self, t, meas, u, *, truth=None):
        self.u.append(np.array(u, dtype=float))
        return self.inner.step(t, meas, u, truth=truth)

    def nees(self, x, w):
        return 0.0

    def errors(self, x, w):
        return self.inner.errors(x, w)

    def stats(self):
        return {}


def test_estimator_gets_the_commanded_inputs_and_its_time_is_reported(aerosonde):
    """An autopilot knows what it commanded, not where the actuators are: with a command step larger than
    one rate-limited plant step the two differ, and the estimator sees the commands (default) or, on
    request, the true actuator positions. Its compute time is recorded beside the controller's."""
    from fwctl.estimation import SensorSuite
    from fwctl.model.sensor_params import SensorParams

    sc = standard_scenario("course-step", aerosonde, duration=0.5)
    u_big = sc.trim.u.copy()
    u_big[Ctrl.ELEVATOR] += 0.2  # beyond one 10 ms step of the elevator rate limit
    for inputs in ("commanded", "actuator"):
        est = RecordingTruth()
        sens = SensorSuite(aerosonde, SensorParams(), np.random.default_rng(0))
        tr = run(sc, Hold(u_big, dt=0.05), estimator=est, sensors=sens, estimator_inputs=inputs)
        fed = np.array(est.u)
        # step k propagates over [t_{k-1}, t_k): the command in effect then, or the actuators' positions
        expect = tr.u_cmd[:-1] if inputs == "commanded" else tr.u[:-1]
        np.testing.assert_array_equal(fed[1:], expect)
        assert tr.estimator_inputs == inputs
        assert len(tr.estimator_compute_time) == len(tr.t) and np.all(tr.estimator_compute_time > 0)
        m = compute_metrics(tr)
        assert 0 < m["estimator_compute_time_median_s"] <= m["estimator_compute_time_p99_s"]
    assert np.abs(tr.u_cmd[:-1] - tr.u[:-1]).max() > 0.1  # commands and actuator positions do differ
    with pytest.raises(ValueError, match="estimator_inputs"):
        run(sc, Hold(u_big), estimator=est, sensors=sens, estimator_inputs="true")
