"""fwctl's ``gym-pid`` in wind against PyFly itself, flown on the same scenarios and the same gust noise.

Reference: ``tests/reference/gym_pyfly_turbulence.json`` (how it was made is in its ``about``): PyFly 21f5b5c
with fixed-wing-gym 877e4ba, the benchmark PID, each episode from its own target, on the documented noise
``RandomState(S + i)``. What to expect (docs/x8.md sections 11 and 13.7): an implementation of the same
protocol with a different, correct integrator
(fwctl: 1 ms RK4 sub-steps; PyFly: RK45 with rtol 1e-3) reproduces success exactly, rise and settling times to
+-1 step (almost always exactly), overshoot to ~3e-4 and the control variation to ~1.5e-3 per scenario; the
aggregate rows to ~0.001 s, ~0.05 percentage points and ~3e-4.

The issue's bar, and this test's: success[all] within one scenario, episode lengths within 2 steps in at
least 95 % of the scenarios, and rise and settling times, overshoot and control variation to the small
differences stated at each assertion. Measured on all 3 x 100 scenarios: every episode ends alike (the two
constraint failures on the same step); lengths differ in 3 severe scenarios (by 1, 1 and 124 steps; all three succeed on
both sides, no. 42 1.24 s later in PyFly); where the lengths
agree, settling times agree to 1 step, rise times to 1 step in >= 99.6 % (one 14-step light exception),
overshoot to <= 2.2e-3 (95 % of the values to 4.7e-4) and the control variation to <= 1.3e-3; the rows agree
to 0.0016 s, 0.002 percentage points and 2e-6 (light, moderate) and, with severe 42 in them, 0.036 s, 0.31
points and 0.0018 (severe; success there 95 against 94 % in airspeed, equal elsewhere).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fwctl.gym.benchmark import run_benchmark
from fwctl.gym.metrics import CHANNELS, aggregate
from fwctl.gym.testset import load_test_set

REF = json.loads((Path(__file__).parent / "reference" / "gym_pyfly_turbulence.json").read_text())
LEVELS = ("light", "moderate", "severe")
WITH_METRICS = tuple(lv for lv in LEVELS if REF["levels"].get(lv))


def _pyfly_metrics(rec: dict) -> dict:
    """A reference record in the layout of :func:`fwctl.gym.metrics.episode_metrics` (null -> NaN)."""

    def nan(d: dict) -> dict:
        return {k: math.nan if v is None else v for k, v in d.items()}

    return {"success": rec["success"], "rise_time": nan(rec["rise_time"]), "settling_time": nan(rec["settling_time"]),
            "overshoot": nan(rec["overshoot"]), "control_variation": rec["control_variation"]["all"]}  # fmt: skip


def _kind(termination: str) -> str:
    """success / timeout / failure, from fwctl's or PyFly's name (PyFly: "steps", or the violated state)."""
    return (
        termination if termination in ("success", "timeout") else ("timeout" if termination == "steps" else "failure")
    )


@pytest.fixture(scope="module")
def flown(x8):
    """gym-pid on every scenario the reference has: {level: {index: (Episode, metrics)}}."""
    out = {}
    for level in LEVELS:
        idx = [e[0] for e in REF["episodes"][level]]
        sc = load_test_set(level=level)
        res = run_benchmark("gym-pid", [sc[i] for i in idx], x8, turbulence=level)
        out[level] = {ep.index: (ep, m) for ep, m in zip(res.episodes, res.metrics, strict=True)}
    return out


def test_the_reference_covers_the_three_levels():
    for level in LEVELS:
        assert len(REF["episodes"][level]) == len(REF["levels"][level]) == 100, level
    assert [r["index"] for r in REF["levels"]["severe"]] == list(range(100))


@pytest.mark.parametrize("level", LEVELS)
def test_terminations_and_episode_lengths_are_pyflys(flown, level):
    """Success within one scenario per channel; the same ending (success / time-out / constraint failure) in
    all but at most one scenario; episode lengths within 2 steps in >= 95 % of the scenarios."""
    eps = REF["episodes"][level]
    fw = flown[level]
    kinds = [(_kind(fw[i][0].termination), _kind(t)) for i, t, _ in eps]
    assert sum(a != b for a, b in kinds) <= 1
    assert abs(sum(a == "success" for a, _ in kinds) - sum(b == "success" for _, b in kinds)) <= 1
    d = np.array([fw[i][0].steps - steps for i, _, steps in eps])
    assert np.sum(np.abs(d) <= 2) >= math.ceil(0.95 * len(eps)), d[np.abs(d) > 2]
    for i, t, steps in eps:  # the constraint failures end on the same step
        if _kind(t) == "failure":
            assert fw[i][0].termination == "failure" and fw[i][0].steps == steps and "body rate" in fw[i][0].reason


def _matched(flown: dict, level: str) -> list[tuple[dict, dict]]:
    """(fwctl, PyFly) metrics of the scenarios both fly to success with the same length."""
    out = []
    for r in REF["levels"][level]:
        ep, m = flown[level][r["index"]]
        if ep.termination == "success" and r["termination"] == "success" and ep.steps == r["steps"]:
            out.append((m, _pyfly_metrics(r)))
    return out


@pytest.mark.parametrize("level", WITH_METRICS)
def test_per_scenario_metrics_agree_with_pyflys(flown, level):
    """Scenarios flown alike (both succeed, same length; >= 95 % of PyFly's successes): settling times within
    1 step, rise times within 1 step in >= 98 % (a 10-90 % crossing under white gusts can move further),
    overshoot within 3e-3 and within 1e-3 in >= 95 %, control variation within section 11's 1.5e-3."""
    pairs = _matched(flown, level)
    assert len(pairs) >= 0.95 * sum(r["termination"] == "success" for r in REF["levels"][level])
    d_settle, d_rise, d_over = [], [], []
    for m, p in pairs:
        for ch in CHANNELS:
            d_settle.append(abs(m["settling_time"][ch] - p["settling_time"][ch]))
            for key, acc in (("rise_time", d_rise), ("overshoot", d_over)):
                a, b = m[key][ch], p[key][ch]
                if not (math.isnan(a) and math.isnan(b)):
                    acc.append(math.inf if math.isnan(a) or math.isnan(b) else abs(a - b))
        assert m["control_variation"] == pytest.approx(p["control_variation"], abs=1.5e-3)
    assert max(d_settle) <= 1
    assert np.mean(np.array(d_rise) <= 1) >= 0.98
    assert max(d_over) <= 3e-3 and np.mean(np.array(d_over) <= 1e-3) >= 0.95


@pytest.mark.parametrize("level", WITH_METRICS)
def test_aggregate_rows_agree_with_pyflys(flown, level):
    """The table row. Over the scenarios flown alike: section 11's aggregate tolerances (0.003 s for the times,
    a little above its 0.001 s for one 14-step rise-time difference among ~130 values; 0.05 percentage points;
    3e-4). Over all scenarios, as the benchmark takes the means: 0.06 s, 0.6 points and 0.005, since one episode
    of a different length (severe 42, 124 steps longer in PyFly) moves means over 84 successes that much."""
    pairs = _matched(flown, level)
    for (fw, py), (t_tol, o_tol, c_tol) in (
        ((aggregate([m for m, _ in pairs], 0.01), aggregate([p for _, p in pairs], 0.01)), (0.003, 0.05, 3e-4)),
        ((aggregate([flown[level][r["index"]][1] for r in REF["levels"][level]], 0.01),
          aggregate([_pyfly_metrics(r) for r in REF["levels"][level]], 0.01)), (0.06, 0.6, 5e-3)),
    ):  # fmt: skip
        assert fw["success_pct"]["all"] == pytest.approx(py["success_pct"]["all"], abs=100 / len(pairs) + 1e-9)
        for ch in CHANNELS:
            assert fw["rise_time_s"][ch] == pytest.approx(py["rise_time_s"][ch], abs=t_tol), ch
            assert fw["settling_time_s"][ch] == pytest.approx(py["settling_time_s"][ch], abs=t_tol), ch
            assert fw["overshoot_pct"][ch] == pytest.approx(py["overshoot_pct"][ch], abs=o_tol), ch
        assert fw["settling_time_s"]["all"] == pytest.approx(py["settling_time_s"]["all"], abs=t_tol)
        assert fw["control_variation"] == pytest.approx(py["control_variation"], abs=c_tol)
