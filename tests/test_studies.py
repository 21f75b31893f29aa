"""Typed study results (fwctl.studies): their fields, their to_json documents and their bad-input errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fwctl.studies.montecarlo import MonteCarloCampaign, MonteCarloSummary
from fwctl.studies.robustness import MarginStats


def test_margin_stats_against_numpy():
    vals = [3.0, 1.0, math.nan, 2.0, math.inf, 5.0]
    s = MarginStats.of(4.0, vals, worst_is_max=False)
    fin = np.array([3.0, 1.0, 2.0, 5.0])  # NaN dropped; percentiles over the finite values
    assert s.nominal == 4.0 and s.worst == 1.0
    assert (s.p05, s.median, s.p95) == (np.percentile(fin, 5), np.median(fin), np.percentile(fin, 95))
    assert MarginStats.of(1.0, vals, worst_is_max=True).worst == math.inf  # Ms: the largest is the worst
    empty = MarginStats.of(2.0, [math.nan], worst_is_max=False)
    assert empty.nominal == 2.0 and all(math.isnan(v) for v in (empty.worst, empty.p05, empty.median, empty.p95))
    assert empty.to_json() == {"nominal": 2.0, "worst": None, "p05": None, "median": None, "p95": None}
    with pytest.raises(AttributeError):
        s.worst = 0.0  # frozen


def test_montecarlo_summary_document():
    c = MonteCarloCampaign(aircraft="aerosonde", scenario="altitude-step", controllers=("pid", "lqr"), runs=2,
                           seed=7, spread=0.1, perturbed=("aero", "mass"), wind=None, estimator="truth",
                           scheduler="local", n_run_now=2, n_skipped=0, duration_s=1.5,
                           start={"Va": 25.0, "altitude": 100.0, "gamma": 0.0})  # fmt: skip
    groups = {"pid": {"n_runs": 2, "divergence_rate": 0.0, "metrics": {}, "verdicts": {"settled": 2}}}
    doc = MonteCarloSummary(n_records=2, n_ok=2, n_error=0, groups=groups, campaign=c).to_json()
    assert list(doc) == ["n_records", "n_ok", "n_error", "groups", "campaign"]
    assert doc["campaign"]["controllers"] == ["pid", "lqr"] and doc["campaign"]["perturbed"] == ["aero", "mass"]
    assert list(doc["campaign"]) == ["aircraft", "scenario", "controllers", "runs", "seed", "spread", "perturbed",
                                     "wind", "estimator", "scheduler", "n_run_now", "n_skipped", "duration_s",
                                     "start"]  # fmt: skip
    assert json.loads(json.dumps(doc)) == doc


def test_gym_study_is_every_controllers_summary():
    from fwctl.gym.testset import load_test_set
    from fwctl.studies.gym import run_gym_study

    with pytest.raises(ValueError, match="at least one controller"):
        run_gym_study(())
    study = run_gym_study(("gym-pid",), load_test_set()[:1])
    assert study.scenarios == 1 and [r.controller for r in study.results] == ["gym-pid"]
    doc = study.to_json()
    assert len(doc) == 1 and doc[0]["controller"] == "gym-pid" and doc[0]["scenarios"] == 1
    assert doc[0]["per_scenario"][0]["termination"] == study.results[0].episodes[0].termination


def test_compare_honours_a_scenario_files_turbulence_and_name(tmp_path):
    """A scenario file that states its turbulence is flown in that one only (as gust-rejection in moderate), a calm
    one at every --turbulence level; the report names a file by the ``name`` it states, not by its path."""
    import dataclasses

    from fwctl.studies.compare import CompareConfig, case_seeds, cases, scenario_label

    f = tmp_path / "sub" / "gusty.toml"
    f.parent.mkdir()
    f.write_text('name = "my-gusts"\nduration = 5.0\n[wind]\nturbulence = "severe"\n')
    cfg = CompareConfig(aircraft=("aerosonde",), controllers=("pid",), scenarios=(str(f), "altitude-step",
                        "gust-rejection"), estimators=("truth",), turbulence=("none", "light"), seeds=1)  # fmt: skip
    winds = {}
    for _, sc, _, wind, _ in cases(cfg):
        winds.setdefault(sc, []).append(wind)
    assert winds == {str(f): ["severe"], "altitude-step": ["none", "light"], "gust-rejection": ["moderate"]}
    # with 3 seeds every turbulent case flies 3 times (seeds 0-2), the calm one once
    three = dataclasses.replace(cfg, seeds=3)
    assert [(c[1], c[3], s) for c, s in zip(cases(three), case_seeds(three), strict=True)][3:7] == [
        ("altitude-step", "none", 0), ("altitude-step", "light", 0), ("altitude-step", "light", 1),
        ("altitude-step", "light", 2)]
    assert scenario_label(str(f)) == "my-gusts" and scenario_label("course-step") == "course-step"


def test_the_robustness_study_skips_a_factory_that_cannot_build_and_says_why(tmp_path):
    """A user's factory that raises is left out of the robustness section, with its reason, instead of ending the
    main job (issue 23); the built-in designs are still analysed."""
    from fwctl.studies.robustness import robustness_study

    f = tmp_path / "broken.py"
    f.write_text("def make(ac, tp, lin):\n    raise RuntimeError('design failed')\n")
    study = robustness_study("aerosonde", ("lqr", f"{f}:make"), runs=0, linear_scenarios=())
    assert list(study.analyses) == ["lqr"]
    assert "raised RuntimeError: design failed" in study.failed[f"{f}:make"]
    assert study.to_json()["failed"] == dict(study.failed)
