"""Saved runs (.npz and .csv round trips), fly() with a start trim or values, and user controllers named as
module:Factory (protocol errors)."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import fwctl.sim
from fwctl.design.plugin import ControllerSpecError
from fwctl.model.trim import trim
from fwctl.sim.runner import fly
from fwctl.sim.runs import FORMAT, RunFileError, load_run_metadata, save_run


@pytest.fixture(scope="module")
def short_run(aerosonde):
    return fly(aerosonde, "pid", "altitude-step", duration=3.0, seed=4)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_save_and_load_round_trip(tmp_path, short_run, suffix):
    tr = short_run.trajectory
    p = save_run(tmp_path / f"run{suffix}", tr, exact=True, seed=4, estimator="truth", controller_dt=0.01)
    back = fwctl.sim.load_run(p)
    for k in ("t", "x", "y", "u", "u_cmd", "ref", "wind", "u_trim", "u_min", "u_max", "compute_time"):
        np.testing.assert_array_equal(getattr(back, k), getattr(tr, k), err_msg=k)
    assert (back.aircraft, back.controller, back.scenario, back.diverged) == ("aerosonde", "pid", "altitude-step",
                                                                             False)
    assert back.reference == tr.reference
    md = load_run_metadata(p)
    assert md["seed"] == 4 and md["versions"]["fwctl"] and md["format"] == FORMAT


def test_load_run_errors(tmp_path):
    (tmp_path / "x.npz").write_bytes(b"")
    with pytest.raises(RunFileError, match="no such run file"):
        fwctl.sim.load_run(tmp_path / "missing.npz")
    (tmp_path / "x.csv").write_text("t\n0\n")
    with pytest.raises(RunFileError, match="not an fwctl run"):
        fwctl.sim.load_run(tmp_path / "x.csv")
    with pytest.raises(RunFileError, match="suffix"):
        save_run(tmp_path / "x.txt", None)  # type: ignore[arg-type]


def test_fly_starts_from_the_given_trim_or_values(aerosonde, tmp_path):
    tp = trim(aerosonde, 22.0, gamma=0.03, altitude=200.0)
    res = fly(aerosonde, "lqr", "altitude-step", duration=2.0, trim=tp)
    tr = res.trajectory
    np.testing.assert_array_equal(tr.x[0], tp.x)
    # the reference follows the start climb, then adds the +20 m step
    assert tr.ref[-1, 0] == pytest.approx(200.0 + 22.0 * math.sin(0.03) * 2.0 + 20.0, rel=1e-9)
    assert res.summary()["start"]["Va"] == 22.0 and res.summary()["start"]["source"] == "given trim"
    # the climb that holds the start is not a commanded change: the step metrics see only the +20 m
    assert tr.reference.step_of(0) == (1.0, 20.0) and len(tr.reference.follow) == 1
    back = fwctl.sim.load_run(save_run(tmp_path / "climb.npz", tr))
    assert back.reference == tr.reference
    res2 = fly(aerosonde, "pid", "course-step", duration=1.0, va=20.0, altitude=150.0)
    assert (res2.scenario.trim.Va, res2.scenario.trim.altitude) == (20.0, 150.0)
    with pytest.raises(ValueError, match="either a trim or start values"):
        fly(aerosonde, "pid", "course-step", trim=tp, va=20.0)


BAD = textwrap.dedent('''
    class NoStep:
        dt = 0.02
        name = "nostep"
        def reset(self, t0=0.0): pass
        def stats(self): return {}
    class WrongShape(NoStep):
        def step(self, t, y, ref): return [0.0, 0.0]
    def no_step(ac, tp, lin): return NoStep()
    def wrong_shape(ac, tp, lin): return WrongShape()
    def raises(ac, tp, lin): raise RuntimeError("design failed")
''')


def test_user_controller_protocol_errors(tmp_path, aerosonde):
    f = tmp_path / "bad_ctrl.py"
    f.write_text(BAD)
    with pytest.raises(ControllerSpecError, match=r"does not satisfy the Controller protocol.*no step\(\) method"):
        fly(aerosonde, f"{f}:no_step", "altitude-step", duration=1.0)
    # A wrong output is checked at every call (fwctl.design.guard): at the first one too, it ends the run with
    # its cause as the run's status (test_controller_guard.py has the later calls).
    tr = fly(aerosonde, f"{f}:wrong_shape", "altitude-step", duration=1.0).trajectory
    assert tr.diverged and "at t = 0.000 s" in tr.reason and "shape (4,)" in tr.reason and "got shape (2,)" in tr.reason
    with pytest.raises(ControllerSpecError, match="raised RuntimeError: design failed"):
        fly(aerosonde, f"{f}:raises", "altitude-step", duration=1.0)
    with pytest.raises(ControllerSpecError, match="has no attribute 'nothing'"):
        fly(aerosonde, f"{f}:nothing", "altitude-step", duration=1.0)
    with pytest.raises(ControllerSpecError, match="cannot import module 'no_such_module_xyz'"):
        fly(aerosonde, "no_such_module_xyz:F", "altitude-step", duration=1.0)
