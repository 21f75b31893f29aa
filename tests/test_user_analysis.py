"""A user's own controller in the linear analysis (``fwctl analyze``, the robustness section) and in the gym."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import control
import numpy as np
import pytest

from fwctl.cli import main
from fwctl.design.analysis.loops import user_blocks
from fwctl.design.analysis.report import analyze
from fwctl.design.plugin import ControllerSpecError
from fwctl.model.linearize import linearize
from fwctl.model.trim import trim

HERE = Path(__file__).parent
SPEC = f"{HERE / 'user_controllers.py'}:make_state_feedback"


def _user(aerosonde):
    import importlib.util

    spec = importlib.util.spec_from_file_location("user_controllers_under_test", HERE / "user_controllers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    tp = trim(aerosonde, 25.0, altitude=100.0)
    lin = linearize(aerosonde, tp)
    return mod, tp, lin


def test_user_state_feedback_closed_loop_poles_match_an_independent_computation(aerosonde):
    # the independent computation closes the loop on the airframe alone: the Aerosonde without its servos
    aerosonde = dataclasses.replace(aerosonde, actuators=None)
    mod, tp, lin = _user(aerosonde)
    ctrl = mod.make_state_feedback(aerosonde, tp, lin)
    an = analyze(aerosonde, lin, ctrl, name="user")
    # independent: scipy's ZOH discretization and the user's own K, eig(Ad - Bd K); the analysis builds the loop
    # from fwctl's plant_system and control.interconnect by signal name
    Ad, Bd, K = mod.regulator_design(lin, ctrl.dt)
    ref = np.linalg.eigvals(Ad - Bd @ K)
    got = np.linalg.eigvals(an.model.closed().A)
    assert len(got) == len(ref) == 10
    assert max(np.min(np.abs(got - r)) for r in ref) < 1e-9
    assert an.stable and max(abs(ref)) < 1.0
    assert [lr.break_point for lr in an.loops] == ["delta_e", "delta_a", "delta_r", "delta_t"]
    # one input broken, the others closed: the loop gain at delta_t is -(-K) (zI - Acl_others)^-1 B at that input
    j = 3
    others = [i for i in range(4) if i != j]
    Ao = Ad - Bd[:, others] @ K[others]
    L = control.ss(Ao, Bd[:, [j]], K[[j]], 0.0, ctrl.dt)
    w = np.array([0.1, 1.0, 10.0])
    np.testing.assert_allclose(an.loop("delta_t").L(np.exp(1j * w * ctrl.dt)).ravel(),
                               L(np.exp(1j * w * ctrl.dt)).ravel(), rtol=1e-9)  # fmt: skip
    (table,) = an.gains
    assert table.name == "state_feedback feedthrough D" and table.rows == mod.ACTUATORS
    np.testing.assert_array_equal(table.values, -K)


def test_user_blocks_errors_name_the_problem(aerosonde):
    mod, tp, lin = _user(aerosonde)
    ctrl = mod.make_state_feedback(aerosonde, tp, lin)
    good = ctrl.linear_blocks(lin.x0)

    class Bad(mod.StateFeedback):
        def __init__(self, blocks):
            self.dt, self.name, self._b = ctrl.dt, "bad", blocks

        def linear_blocks(self, x_op):
            return self._b

    D = np.asarray(good.D)
    cases = [
        (control.ss([], [], [], D, 0.05, inputs=list(mod.STATES), outputs=list(mod.ACTUATORS)), "dt"),
        (control.ss([], [], [], D, ctrl.dt, inputs=list(mod.STATES[:-1]) + ["gyro_z"], outputs=list(mod.ACTUATORS)),
         "gyro_z"),
        (control.ss([], [], [], D, ctrl.dt, inputs=list(mod.STATES), outputs=["a", "b", "c", "d"]),
         "no actuator input"),
        (np.eye(2), "not a control.StateSpace"),
        ((good, good), "more than one block"),
    ]
    for blocks, words in cases:
        with pytest.raises(ValueError, match=words):
            user_blocks(Bad(blocks), lin.x0)


def test_cli_analyze_takes_a_user_controller_and_refuses_one_without_a_linear_model(capsys):
    assert main(["analyze", "--aircraft", "aerosonde", "--controller", SPEC, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["stable"] and [lp["break_point"] for lp in d["loops"]] == ["delta_e", "delta_a", "delta_r", "delta_t"]
    assert all(lp["gain_margin_db"] is None or lp["gain_margin_db"] > 0 for lp in d["loops"])
    assert d["gains"][0]["name"] == "state_feedback feedthrough D"
    no_lin = SPEC.replace("make_state_feedback", "make_no_linear_model")
    assert main(["analyze", "--aircraft", "aerosonde", "--controller", no_lin]) == 2
    assert "linear_blocks" in capsys.readouterr().err
    assert main(["analyze", "--aircraft", "aerosonde", "--controller", "nmpc"]) == 2
    assert "module:Factory" in capsys.readouterr().err


def test_robustness_keeps_user_designs_with_a_linear_model(aerosonde):
    from fwctl.studies.robustness import analysable_designs, design_point

    dp = design_point(aerosonde)
    no_lin = SPEC.replace("make_state_feedback", "make_no_linear_model")
    got = analysable_designs(["lqr", SPEC, no_lin, "nmpc"], aerosonde, dp)
    assert list(got) == ["lqr", SPEC]


def test_gym_flies_a_user_factory_like_the_built_in_it_returns(x8, tmp_path, capsys):
    from fwctl.gym.benchmark import run_benchmark
    from fwctl.gym.testset import load_test_set

    scenarios = load_test_set()[:2]
    spec = f"{HERE / 'user_controllers.py'}:make_attitude_pid"
    mine, built_in = run_benchmark(spec, scenarios, x8), run_benchmark("pid", scenarios, x8)
    for a, b in zip(mine.episodes, built_in.episodes, strict=True):
        np.testing.assert_array_equal(a.commands, b.commands)
    assert json.dumps(mine.row, sort_keys=True) == json.dumps(built_in.row, sort_keys=True)  # NaN rows print alike
    assert mine.controller == spec
    small = tmp_path / "small.json"
    doc = json.loads((HERE.parent / "fwctl" / "data" / "gym_test_set.json").read_text())
    doc["scenarios"] = doc["scenarios"][:1]
    small.write_text(json.dumps(doc))
    assert main(["gym", "--controller", spec, "--test-set", str(small), "--json", "--out", str(tmp_path)]) == 0
    assert json.loads(capsys.readouterr().out)["scenarios"] == 1
    assert (tmp_path / "gym_user_controllers-make_attitude_pid.json").is_file()
    with pytest.raises(ControllerSpecError, match="no reset"):
        run_benchmark(spec.replace("make_attitude_pid", "make_nothing"), scenarios, x8)
