"""One call to fly a named controller through a named scenario: what the CLI, the reports and the
Monte-Carlo campaigns share."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from fwctl.design.registry import make_controller
from fwctl.model.params import Aircraft
from fwctl.sim.harness import Trajectory, model_for, run
from fwctl.sim.metrics import compute_metrics
from fwctl.sim.scenario import Scenario, standard_scenario
from fwctl.sim.verdict import Verdict, judge

__all__ = ["FlightResult", "fly", "fly_scenario"]


@dataclass
class FlightResult:
    """A run, its metrics and its verdict (:func:`fwctl.sim.verdict.judge`, computed on construction)."""

    scenario: Scenario
    controller: str
    estimator: str
    trajectory: Trajectory
    metrics: dict[str, Any]
    verdict: Verdict = field(init=False)

    def __post_init__(self) -> None:
        self.verdict = judge(self.trajectory)

    def summary(self) -> dict[str, Any]:
        """The CLI's JSON layout."""
        tr = self.trajectory
        return {
            "scenario": self.scenario.name,
            "controller": self.controller,
            "aircraft": tr.aircraft,
            "estimator": self.estimator,
            "wind": _wind_name(self.scenario),
            "seed": self.scenario.seed,
            "diverged": tr.diverged,
            "reason": tr.reason or None,
            "verdict": self.verdict.verdict,
            "verdict_detail": self.verdict.detail,
            "verdict_evidence": self.verdict.evidence,
            "metrics": self.metrics,
        }


def _wind_name(sc: Scenario) -> str:
    from fwctl.model.wind import LEVELS, dryden_params

    for lvl in LEVELS:
        if dryden_params(lvl, sc.trim.altitude) == sc.wind.turbulence:
            return lvl
    return "custom"


def fly_scenario(sc: Scenario, controller: str, estimator: str = "truth", **design: Any) -> FlightResult:
    """Fly a controller (by name) through a scenario, on true state or on EKF estimates."""
    ac = sc.aircraft
    ctrl = make_controller(controller, ac, sc.trim, model=model_for(ac), **design)
    est = sens = None
    if estimator == "ekf":
        from fwctl.sim.estimator import make_estimator

        est, sens = make_estimator(ac, sc)
    elif estimator != "truth":
        raise ValueError(f"unknown estimator {estimator!r}; valid: truth, ekf")
    tr = run(sc, ctrl, estimator=est, sensors=sens)
    return FlightResult(sc, controller, estimator, tr, compute_metrics(tr))


def fly(
    ac: Aircraft,
    controller: str,
    scenario: str,
    *,
    wind: str | None = None,
    seed: int = 0,
    duration: float | None = None,
    estimator: str = "truth",
    steady_wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> FlightResult:
    """Fly a named controller through a named standard scenario."""
    sc = standard_scenario(scenario, ac, wind=wind, seed=seed, duration=duration, steady_wind=steady_wind)
    return fly_scenario(sc, controller, estimator)
