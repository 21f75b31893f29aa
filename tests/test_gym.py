"""The fixed-wing-gym protocol: metrics on hand-made series, the stepping order, the test set, controllers.

Definitions: docs/x8.md sections 7-10.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fwctl.gym.controllers import make_gym_controller
from fwctl.gym.metrics import aggregate, control_variation, episode_metrics, overshoot, rise_time, settling_time
from fwctl.gym.pid import GymPID
from fwctl.gym.protocol import GymProtocol, airspeed_target_update, goal_status, run_episode, tracking_errors
from fwctl.gym.testset import AttitudeScenario, GymDataError, load_test_set
from fwctl.model.state import Obs, X
from fwctl.model.trim import trim

DATA = Path(__file__).parents[1] / "fwctl" / "data"


# -- metrics on hand-made series --------------------------------------------------------------------------
def test_settling_time_is_the_end_of_the_first_full_window():
    g = np.array([0, 1, 1, 0, 1, 1, 1, 1, 0], dtype=bool)
    assert settling_time(g, streak=3) == 6.0  # window 4..6
    assert settling_time(g, streak=4) == 7.0  # window 4..7
    assert math.isnan(settling_time(g, streak=5))  # no 5-step window
    assert settling_time(np.ones(4, dtype=bool), streak=4) == 3.0


def test_rise_time_uses_the_first_crossings_of_90_and_10_percent():
    e = np.array([1.0, 0.95, 0.85, 0.5, 0.2, 0.05, 0.02, -0.01])
    assert rise_time(e) == 4.0 - 1.0  # |E| falls below 0.9 after k = 1, below 0.1 after k = 4
    assert math.isnan(rise_time(np.array([1.0, 0.8, 0.5, 0.3])))  # never below 10 %
    assert rise_time(-e) == 3.0  # on |E|


def test_overshoot_is_the_opposite_extreme_over_the_initial_error():
    assert overshoot(np.array([2.0, 1.0, -0.5, -0.2, 0.0])) == pytest.approx(0.25)
    assert overshoot(np.array([-4.0, -1.0, 1.0, 0.5])) == pytest.approx(0.25)
    assert math.isnan(overshoot(np.array([2.0, 1.0, 0.1])))  # no sign change
    assert math.isnan(overshoot(np.array([0.0, 1.0])))  # no initial error


def test_control_variation_is_the_mean_absolute_rate():
    c = np.array([[0.0, 0.0, 0.5], [0.1, -0.1, 0.5], [0.1, 0.1, 0.4]])  # K = 3
    # (0.1 + 0 + 0.1 + 0.2 + 0 + 0.1) / (3 * 0.01 * 2)
    assert control_variation(c, 0.01) == pytest.approx(0.5 / 0.06)


def test_episode_metrics_and_the_aggregate_row_ignore_nans():
    E = np.array([[0.2, 0.1, 3.0], [0.1, 0.05, 2.0], [0.01, -0.01, 1.0], [0.0, 0.0, 0.5]])
    G = np.array([[0, 0, 0], [1, 1, 1], [1, 1, 1], [1, 1, 1]], dtype=bool)
    C = np.zeros((3, 3))
    m = episode_metrics(E, G, C, 0.01, streak=3)
    assert m["success"] == {"roll": True, "pitch": True, "Va": True, "all": True}
    assert m["settling_time"] == {"roll": 3.0, "pitch": 3.0, "Va": 3.0, "all": 3.0}
    assert m["rise_time"]["roll"] == 1.0 and math.isnan(m["rise_time"]["Va"])
    # roll reaches exactly 0: sign(0) != sign(E_0), so the benchmark's formula gives 0, not NaN
    assert m["overshoot"]["roll"] == 0.0 and m["overshoot"]["pitch"] == pytest.approx(0.1)
    assert math.isnan(m["overshoot"]["Va"])
    failed = episode_metrics(E, np.zeros_like(G), C, 0.01, streak=3)
    row = aggregate([m, failed], 0.01)
    assert row["success_pct"] == {"roll": 50.0, "pitch": 50.0, "Va": 50.0, "all": 50.0}
    assert row["settling_time_s"]["all"] == pytest.approx(0.03)  # only the successful episode
    assert row["overshoot_pct"]["pitch"] == pytest.approx(10.0) and math.isnan(row["overshoot_pct"]["Va"])
    assert row["rise_time_s"]["roll"] == pytest.approx(0.01)


# -- targets and errors -----------------------------------------------------------------------------------
def test_airspeed_schedule_compensate():
    dt = 0.01
    th = math.radians(-10.0)  # descent: va_end = 28.434 + 40.0841 * 0.1745 = 35.43
    assert airspeed_target_update(20.0, th, 1, dt) == pytest.approx(20.0 + (7.0 * -th - 0.25) * dt)
    v = 34.0  # above 0.95 va_end: slope 7 (1 - V / (1.5 va_end))
    va_end = 28.434 - 40.0841 * th
    assert airspeed_target_update(v, th, 1, dt) == pytest.approx(v + (7 * (1 - v / (1.5 * va_end)) * -th - 0.25) * dt)
    assert airspeed_target_update(40.0, th, 1, dt) == pytest.approx(40.0 - 0.25 * dt)  # above va_end: slope 0
    th = math.radians(10.0)  # climb: va_end = 26.27 - 41.2529 * 0.1745 = 19.07
    va_end = 26.27 - 41.2529 * th
    assert airspeed_target_update(25.0, th, 10, dt) == pytest.approx(25.0 + (va_end - 25.0) / 150.0)
    assert airspeed_target_update(25.0, th, 750, dt) == pytest.approx(va_end)
    assert airspeed_target_update(18.0, th, 10, dt) == 18.0  # below va_end: unchanged
    assert airspeed_target_update(18.0, 0.0, 10, dt) == 18.0  # level: unchanged


def test_errors_and_goal_bands():
    y = np.zeros(16)
    y[Obs.PHI], y[Obs.THETA], y[Obs.VA] = math.radians(179.0), 0.1, 20.0
    e = tracking_errors(y, np.array([math.radians(-179.0), 0.2, 21.5]))
    np.testing.assert_allclose(e, [math.radians(-2.0), 0.1, 1.5], atol=1e-12)  # roll wrapped, phi - phi_ref
    assert goal_status(y, np.array([math.radians(-179.0), 0.2, 21.5]), GymProtocol().bounds).tolist() == [
        True, False, True]


# -- stepping order and termination -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def climb_scenario(x8):
    """Start at the 22 m/s trim with a 10 deg pitch target: the airspeed target moves every step."""
    tp = trim(x8, 22.0)
    return AttitudeScenario(index=0, x0=tp.x.copy(), target=(0.0, math.radians(10.0), 21.0))


def test_goal_uses_the_old_target_and_error_the_new(x8, climb_scenario):
    ep = run_episode(x8, climb_scenario, GymPID(), GymProtocol(max_steps=40))
    assert ep.termination == "timeout" and ep.steps == 40
    assert len(ep.errors) == len(ep.goals) == 41 and len(ep.commands) == 40
    assert not np.allclose(ep.targets[1:, 2], ep.targets[:-1, 2])  # the airspeed target moves
    for k in range(40):
        y = np.zeros(16)
        y[Obs.PHI], y[Obs.THETA] = ep.x[k + 1, X.PHI], ep.x[k + 1, X.THETA]
        y[Obs.VA] = np.linalg.norm(ep.x[k + 1, 3:6])
        np.testing.assert_allclose(ep.errors[k + 1], tracking_errors(y, ep.targets[k + 1]), atol=1e-12)
        old = np.abs(tracking_errors(y, ep.targets[k])) <= np.asarray(GymProtocol().bounds)
        assert ep.goals[k + 1].tolist() == old.tolist()
    # the target of step k + 1 is the k + 1-th update of the schedule
    V = 21.0
    for k in range(1, 41):
        V = airspeed_target_update(V, math.radians(10.0), k, 0.01)
        assert ep.targets[k, 2] == pytest.approx(V, abs=1e-12)


def test_success_after_the_streak_and_failure_on_the_constraint(x8):
    tp = trim(x8, 22.0)
    on_target = AttitudeScenario(index=1, x0=tp.x.copy(), target=(tp.phi, tp.theta, 22.0))
    ep = run_episode(x8, on_target, GymPID(), GymProtocol(streak=5, max_steps=40))
    assert ep.termination == "success" and ep.steps == 5  # G_0 .. G_5 in band, k >= streak
    x0 = tp.x.copy()
    x0[X.P] = 7.0  # beyond 360 deg/s; the roll damping brings it below within the step: caught at a sub-step
    ep = run_episode(x8, AttitudeScenario(index=2, x0=x0, target=(0.0, 0.0, 22.0)), GymPID())
    # the failed step counts (PyFly's steps_count), its command is recorded, its end state is not kept
    assert ep.termination == "failure" and ep.steps == 1 and "body rate" in ep.reason
    assert len(ep.commands) == 1 and len(ep.errors) == len(ep.x) == 1


# -- test set ---------------------------------------------------------------------------------------------
def test_shipped_test_set_is_the_benchmarks():
    """docs/x8.md sections 7-8: the target grid, the 40 / 40 / 20 split of the pitch targets, the ranges."""
    sc = load_test_set()
    assert len(sc) == 100
    assert {s.target[0] for s in sc} <= {math.radians(a) for a in (-15, -10, -5, 0, 5, 10, 15)}
    assert {round(math.degrees(s.target[1]), 9) for s in sc} <= {-10.0, -5.0, 0.0, 5.0, 10.0}
    th = np.array([s.target[1] for s in sc])
    assert (np.sum(th <= math.radians(-2.5)), np.sum(th >= math.radians(5.0))) == (40, 40)
    va = np.array([np.linalg.norm(s.x0[3:6]) for s in sc])
    assert 17.0 - 1e-9 <= va.min() and va.max() <= 28.0 + 1e-9
    assert np.abs([s.x0[X.PHI] for s in sc]).max() <= math.radians(60.0) + 1e-12
    doc = json.loads((DATA / "gym_test_set.json").read_text())
    assert "MIT License" in doc["license"] and "eivindeb" in doc["license"]


def test_npy_needs_allow_pickle_and_bad_files_are_named(tmp_path):
    p = tmp_path / "set.npy"
    np.save(p, np.zeros(3))
    with pytest.raises(GymDataError, match="pickle"):
        load_test_set(p)
    bad = tmp_path / "set.json"
    doc = json.loads((DATA / "gym_test_set.json").read_text())
    doc["scenarios"][3]["state"]["Va"] = 99.0
    bad.write_text(json.dumps(doc))
    with pytest.raises(GymDataError, match="scenario 3: state.Va"):
        load_test_set(bad)
    with pytest.raises(GymDataError, match="no such"):
        load_test_set(tmp_path / "missing.json")
    with pytest.raises(GymDataError, match="format"):
        load_test_set(tmp_path.joinpath("x.txt").resolve() if (tmp_path / "x.txt").write_text("") == 0 else bad)


def test_csv_round_trip(tmp_path):
    sc = load_test_set()[:3]
    doc = json.loads((DATA / "gym_test_set.json").read_text())
    from fwctl.gym.testset import STATE_KEYS, TARGET_KEYS

    lines = ["# test", ",".join([*STATE_KEYS, *("target_" + k for k in TARGET_KEYS)])]
    for rec in doc["scenarios"][:3]:
        lines.append(",".join(repr(rec["state"][k]) for k in STATE_KEYS) + ","
                     + ",".join(repr(rec["target"][k]) for k in TARGET_KEYS))  # fmt: skip
    p = tmp_path / "set.csv"
    p.write_text("\n".join(lines) + "\n")
    got = load_test_set(p)
    assert all(np.array_equal(a.x0, b.x0) and a.target == b.target for a, b in zip(got, sc, strict=True))


# -- controllers ------------------------------------------------------------------------------------------
def test_gym_pid_succeeds_on_a_handful_of_scenarios(x8, gym_pid_episode):
    ep0, _ = gym_pid_episode
    eps = [ep0] + [run_episode(x8, s, GymPID()) for s in load_test_set()[25::25]]
    for ep in eps:
        assert ep.termination == "success", (ep.index, ep.termination)
        m = episode_metrics(ep.errors, ep.goals, ep.commands, 0.01)
        assert m["success"]["all"] and m["settling_time"]["all"] == ep.steps
        assert 0.05 < m["control_variation"] < 1.0  # rad/s: a few tenths for this PID
    # the recorded commands are the mixed, clipped ones: never beyond the effective limits
    cmds = np.vstack([ep.commands for ep in eps])
    assert cmds[:, 0].min() >= x8.limits.delta_e_min - 1e-15 and cmds[:, 2].max() <= 1.0


@pytest.mark.parametrize("name", ["pid", "lqr", "mpc"])
def test_fwctl_attitude_controllers_fly_a_scenario(x8, name):
    ctrl = make_gym_controller(name, x8)
    ep = run_episode(x8, load_test_set()[40], ctrl)
    assert ep.termination == "success", (name, ep.termination, ep.errors[-1])


def test_unknown_gym_controller_is_named(x8):
    with pytest.raises(ValueError, match="valid: gym-pid, pid, lqr, mpc"):
        make_gym_controller("pidd", x8)


# -- CLI and report -----------------------------------------------------------------------------------------
def _small_set(tmp_path, n=2):
    doc = json.loads((DATA / "gym_test_set.json").read_text())
    doc["scenarios"] = doc["scenarios"][:n]
    p = tmp_path / "small.json"
    p.write_text(json.dumps(doc))
    return p


def test_cli_gym_json_contract(tmp_path, capsys):
    from fwctl.cli import main

    out = tmp_path / "out"
    assert main(["gym", "--controller", "gym-pid", "--test-set", str(_small_set(tmp_path)), "--json",
                 "--out", str(out)]) == 0  # fmt: skip
    d = json.loads(capsys.readouterr().out)
    assert set(d) == {"controller", "turbulence", "dryden", "scenarios", "success_pct", "rise_time_s",
                      "settling_time_s", "overshoot_pct", "control_variation", "per_scenario"}  # fmt: skip
    assert d["controller"] == "gym-pid" and d["scenarios"] == 2 and d["turbulence"] == "none"
    assert set(d["success_pct"]) == {"roll", "pitch", "Va", "all"} and d["success_pct"]["all"] == 100.0
    s = d["per_scenario"][1]
    assert set(s) == {"index", "termination", "steps", "success", "rise_time_s", "settling_time_s", "overshoot",
                      "control_variation"}  # fmt: skip
    assert s["index"] == 1 and s["termination"] == "success" and s["settling_time_s"]["all"] == s["steps"] * 0.01
    assert json.loads((out / "gym_gym-pid.json").read_text()) == d
    # the figure written shows the curves of the same benchmark (the pixels of its lines, not the file's size)
    from figcheck import assert_png_shows_lines

    from fwctl.gym.benchmark import run_benchmark
    from fwctl.gym.testset import load_test_set
    from fwctl.plotting.gym import plot_gym

    fig = plot_gym([run_benchmark("gym-pid", load_test_set(_small_set(tmp_path)))])
    assert assert_png_shows_lines(fig, out / "gym_gym-pid.png", min_lines=2) >= 2


def test_cli_gym_turbulence_flies_the_levels_gusts(tmp_path, capsys):
    """A subset of the severe set keeps its indices (and so its gusts): scenario 16 ends on the rate constraint."""
    from fwctl.cli import main

    doc = json.loads((DATA / "gym_test_set_severe.json").read_text())
    doc["scenarios"] = [doc["scenarios"][16], doc["scenarios"][5]]
    p = tmp_path / "severe.json"
    p.write_text(json.dumps(doc))
    assert main(["gym", "--controller", "gym-pid", "--turbulence", "severe", "--test-set", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["turbulence"] == "severe" and [s["index"] for s in d["per_scenario"]] == [16, 5]
    assert [s["termination"] for s in d["per_scenario"]] == ["failure", "success"]
    assert d["per_scenario"][0]["steps"] == 36 and d["success_pct"]["all"] == 50.0
    assert main(["gym", "--controller", "gym-pid", "--turbulence", "severe", "--test-set", str(p), "--dryden",
                 "intended"]) == 0  # fmt: skip
    assert "severe turbulence (intended Dryden arguments, not the benchmark's)" in capsys.readouterr().out
    assert main(["gym", "--controller", "gym-pid", "--turbulence", "gale"]) == 2
    assert "invalid choice: 'gale'" in capsys.readouterr().err


def test_cli_gym_errors(tmp_path, capsys):
    from fwctl.cli import main

    assert main(["gym", "--controller", "pi"]) == 2
    assert "valid: gym-pid, pid, lqr, mpc" in capsys.readouterr().err
    p = tmp_path / "set.npy"
    np.save(p, np.zeros(2))
    assert main(["gym", "--controller", "gym-pid", "--test-set", str(p)]) == 2
    err = capsys.readouterr().err
    assert "--allow-pickle" in err and len(err.strip().splitlines()) == 1


def test_report_section_writes_table_and_figure(tmp_path):
    """Four rows per controller (calm, light, moderate, severe) and the published PID rows beside them."""
    from fwctl.reports.gym import gym_section

    lines = gym_section(tmp_path, ("gym-pid", "pid"), n_scenarios=2)
    assert lines[0].startswith("## External benchmark")
    rows = [ln for ln in lines if ln.startswith(("| gym-pid |", "| pid |", "| published PID |"))]
    assert [ln.split(" | ")[:2] for ln in rows] == [
        [f"| {c}", lv] for c in ("gym-pid", "pid", "published PID") for lv in ("none", "light", "moderate", "severe")]
    assert rows[-1].startswith("| published PID | severe | 98 / 98 / 94 / 83 | 0.683 / 0.557 / 0.642 |")
    text = "\n".join(lines)
    assert "noise differs" in text and "dt = 1500 s, b = 0.01 m, h = 2.1 m" in text
    docs = json.loads((tmp_path / "gym.json").read_text())
    assert [(d["controller"], d["turbulence"], d["scenarios"]) for d in docs][:4] == [
        ("gym-pid", lv, 2) for lv in ("none", "light", "moderate", "severe")]
    assert (tmp_path / "figures" / "gym.png").stat().st_size > 10_000


def test_report_table_lists_every_controller(x8):
    from fwctl.gym.benchmark import run_benchmark
    from fwctl.reports.gym import gym_table

    sc = load_test_set()[:1]
    rows = [run_benchmark(c, sc, x8).summary() for c in ("gym-pid", "lqr")]
    lines = gym_table(rows)
    assert len(lines) == 4 and lines[2].startswith("| gym-pid | 100 / 100 / 100 / 100 |") and "| lqr |" in lines[3]


def test_mpc_episodes_do_not_depend_on_their_order(x8):
    """reset() cold-starts OSQP and restores its rho: an episode flies the same after another one."""
    ctrl = make_gym_controller("mpc", x8)
    sc = load_test_set()
    first = run_episode(x8, sc[40], ctrl)
    run_episode(x8, sc[3], ctrl)
    again = run_episode(x8, sc[40], ctrl)
    assert first.steps == again.steps
    np.testing.assert_array_equal(first.x, again.x)
