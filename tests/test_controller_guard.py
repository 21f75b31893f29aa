"""A user controller is guarded at every call, not only the first (issue 23): a fault at any step ends that run
with a reason naming the controller, the simulated time and the cause, and nothing else breaks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.cli import main
from fwctl.design.guard import ControllerFault, GuardedController
from fwctl.design.plugin import ControllerSpecError, load_factory
from fwctl.sim.runner import fly

#: A trim-holding controller that misbehaves at its N-th call as MODE says (written to a file per test).
CONTROLLER = '''
import sys, time
import numpy as np

MODE, N = {mode!r}, {n}


class Faulty:
    name = "faulty"
    dt = 0.02

    def __init__(self, tp):
        self.u = tp.u.copy()

    def reset(self, t0=0.0):
        self.calls = 0

    def step(self, t, y, ref):
        self.calls += 1
        if self.calls == N:
            if MODE == "shape":
                return self.u[:3]
            if MODE == "raise":
                raise RuntimeError("boom")
            if MODE == "nan":
                return self.u * np.nan
            if MODE == "exit":
                sys.exit(0)
            if MODE == "sleep":
                time.sleep(0.3)
        if MODE == "print":
            print("hello from step", self.calls)
        return self.u.copy()

    def stats(self):
        return {{"calls": self.calls}}


def make(ac, tp, lin):
    if MODE == "factory-exit":
        sys.exit(3)
    if MODE == "print":
        print("hello from the factory")
    return Faulty(tp)
'''


def _spec(tmp_path, mode: str, n: int = 50) -> str:
    f = tmp_path / f"faulty_{mode.replace('-', '_')}.py"
    f.write_text(CONTROLLER.format(mode=mode, n=n))
    return f"{f}:make"


@pytest.fixture(scope="module")
def aerosonde():
    return shipped_aircraft("aerosonde")


@pytest.mark.parametrize(
    ("mode", "cause"),
    [("shape", "must return an array of shape (4,)"), ("raise", "raised RuntimeError: boom"),
     ("nan", "returned non-finite inputs"), ("exit", "called sys.exit(0)")],
)  # fmt: skip
def test_a_late_fault_ends_the_run_with_its_cause(tmp_path, aerosonde, mode, cause):
    res = fly(aerosonde, _spec(tmp_path, mode, n=50), "altitude-step", duration=3.0)
    tr = res.trajectory
    assert tr.diverged and tr.reason.startswith("controller fault: controller 'faulty' at t = 0.980 s"), tr.reason
    assert cause in tr.reason and "non-finite state" not in tr.reason
    assert abs(tr.t[-1] - 0.98) < 1e-9  # the run keeps everything flown up to the failing call
    assert np.all(np.isfinite(tr.x)) and np.all(np.isfinite(tr.u_cmd))
    assert tr.controller_stats["calls"] == 50 and "fault" in tr.controller_stats


def test_the_fault_keeps_the_users_traceback(tmp_path, aerosonde):
    tr = fly(aerosonde, _spec(tmp_path, "raise"), "altitude-step", duration=2.0).trajectory
    tb = tr.controller_stats["fault_traceback"]
    assert 'raise RuntimeError("boom")' in tb and "faulty_raise.py" in tb


def test_simulate_shows_the_users_traceback_with_the_flag(tmp_path, capsys):
    argv = ["simulate", "--aircraft", "aerosonde", "--controller", _spec(tmp_path, "raise"), "--scenario",
            "altitude-step", "--duration", "2", "--json"]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["verdict"] == "diverged" and "boom" in doc["verdict_detail"]
    assert "boom" in err and "Traceback" not in err
    assert main([*argv, "--traceback"]) == 0
    assert 'raise RuntimeError("boom")' in capsys.readouterr().err


def test_a_step_beyond_the_wall_clock_budget_ends_the_run(tmp_path, aerosonde):
    from fwctl.design.plugin import make_user_controller
    from fwctl.model.linearize import linearize
    from fwctl.model.trim import trim

    tp = trim(aerosonde, 25.0)
    ctrl = make_user_controller(_spec(tmp_path, "sleep", n=10), aerosonde, tp, linearize(aerosonde, tp),
                                step_budget_s=0.1)  # fmt: skip
    ctrl.reset(0.0)
    for k in range(9):
        ctrl.step(k * 0.02, np.zeros(16), np.zeros(4))
    with pytest.raises(ControllerFault, match=r"at t = 0.180 s: step\(\) took 0.3\d* s, beyond the budget of 0.1 s"):
        ctrl.step(0.18, np.zeros(16), np.zeros(4))


def test_prints_are_kept_off_stdout_so_json_stays_json(tmp_path, capsys):
    argv = ["simulate", "--aircraft", "aerosonde", "--controller", _spec(tmp_path, "print"), "--scenario",
            "altitude-step", "--duration", "0.5", "--json"]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["controller"].endswith(":make")
    assert "hello from the factory" in err and "hello from step 1" in err and "hello" not in out


def test_a_factory_calling_sys_exit_is_an_error_not_an_exit(tmp_path, capsys):
    argv = ["simulate", "--aircraft", "aerosonde", "--controller", _spec(tmp_path, "factory-exit"), "--scenario",
            "altitude-step", "--duration", "2"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "called sys.exit(3)" in err and len(err.splitlines()) == 1


def test_a_path_that_is_not_a_module_nor_a_file_is_named():
    with pytest.raises(ControllerSpecError, match="neither a module name .* nor a Python file"):
        load_factory("../../etc/passwd:Factory")


def test_the_guard_hides_step_into_and_forwards_the_rest():
    class Inner:
        name, dt = "inner", 0.01

        def reset(self, t0=0.0):
            pass

        def step(self, t, y, ref):
            return np.zeros(4)

        def step_into(self, t, y, ref, out):
            out[:] = 1.0

        def stats(self):
            return {}

        def linear_blocks(self, x_op):
            return "blocks"

    g = GuardedController(Inner())
    assert g.dt == 0.01 and g.name == "inner" and g.linear_blocks(None) == "blocks"
    assert not hasattr(g, "step_into")
    with pytest.raises(ValueError, match="step_budget_s"):
        GuardedController(Inner(), step_budget_s=0.0)


def test_each_command_checks_the_kind_of_controller(tmp_path, capsys):
    """``simulate`` flies tracking controllers (altitude / course / airspeed), ``gym`` attitude controllers, which
    must say ``kind = "attitude"``: a controller of the other kind is a clear error, not a silent 11 % success."""
    root = Path(__file__).parent
    att = f"{root / 'user_controllers.py'}:make_attitude_pid"
    err_argv = ["simulate", "--aircraft", "x8", "--controller", att, "--scenario", "altitude-step", "--duration", "1"]
    assert main(err_argv) == 2
    err = capsys.readouterr().err
    assert "declares kind = 'attitude'" in err and "flies tracking controllers" in err
    tracking = f"{root / 'user_controllers.py'}:make_state_feedback"
    from fwctl.design.plugin import check_controller
    from fwctl.gym.controllers import make_gym_controller

    no_kind = "declares no kind .* flies attitude controllers.*kind = \"attitude\""
    with pytest.raises(ControllerSpecError, match=no_kind):
        make_gym_controller(tracking, shipped_aircraft("x8"))

    class Odd:
        name, dt, kind = "odd", 0.01, "rate"

        def reset(self, t0=0.0):
            pass

        def step(self, t, y, ref):
            return np.zeros(4)

        def stats(self):
            return {}

    with pytest.raises(ControllerSpecError, match="has kind 'rate'; kind must be one of tracking, attitude"):
        check_controller(Odd(), "'odd'")
