"""One call to fly a named controller through a named scenario: what the CLI, the reports and the
Monte-Carlo campaigns share."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwctl.design.plugin import check_controller
from fwctl.design.registry import make_controller
from fwctl.model.linearize import linearize
from fwctl.model.params import Aircraft
from fwctl.model.state import X
from fwctl.model.trim import TrimPoint
from fwctl.sim.harness import Trajectory, model_for, run
from fwctl.sim.metrics import compute_metrics
from fwctl.sim.scenario import DEFAULT_SEED, Scenario, StartOverride, load_scenario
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
            "verdict_windows": self.verdict.windows,
            "metrics": self.metrics,
            "compute_delay": tr.compute_delay,
            "estimator_inputs": tr.estimator_inputs if self.estimator != "truth" else None,
            "start": start_condition(self.scenario),
            "scenario_file": self.scenario.source or None,
        }


def start_condition(sc: Scenario) -> dict[str, Any]:
    """The start condition of a scenario in the JSON layout (SI units, radians) and where it came from."""
    tp = sc.trim
    out = {"Va": tp.Va, "altitude": tp.altitude, "gamma": tp.gamma, "radius": None if math.isinf(tp.R) else tp.R,
           "source": sc.start_note}  # fmt: skip
    if any(float(w) != 0.0 for w in tp.wind):  # trimmed in a steady wind: heading and course differ by the crab
        out.update(wind=[float(w) for w in tp.wind], heading=float(tp.x[X.PSI]), course=tp.course, crab=tp.crab)
    return out


def _wind_name(sc: Scenario) -> str:
    from fwctl.model.wind import LEVELS, dryden_params

    for lvl in LEVELS:
        if dryden_params(lvl, sc.trim.altitude) == sc.wind.turbulence:
            return lvl
    return "custom"


#: A controller: a name (``pid``, ``lqr``, ...), a ``module:Factory`` string, or a factory callable
#: ``factory(aircraft, trim, lin) -> Controller``.
ControllerRef = str | Callable[..., Any]


def fly_scenario(sc: Scenario, controller: ControllerRef, estimator: str = "truth", *, compute_delay: bool = False,
                 estimator_inputs: str = "commanded", **design: Any) -> FlightResult:
    """Fly a controller through a scenario, on true state or on EKF estimates.

    Parameters
    ----------
    sc : Scenario
        The run.
    controller : str or callable
        A controller name of :data:`fwctl.design.registry.CONTROLLERS`, a ``module:Factory`` or
        ``file.py:Factory`` string, or a factory ``factory(aircraft, trim, lin) -> Controller``.
    estimator : str
        ``truth`` or ``ekf``.
    compute_delay : bool
        One controller sample of computation delay (:func:`~fwctl.sim.harness.run`).
    estimator_inputs : str
        ``"commanded"`` (default) or ``"actuator"``: what the estimator propagates with.
    **design
        Keyword arguments of :func:`~fwctl.design.registry.make_controller` (named controllers only).

    Returns
    -------
    FlightResult
    """
    ac = sc.aircraft
    if callable(controller):
        name = getattr(controller, "__name__", type(controller).__name__)
        ctrl = check_controller(controller(ac, sc.trim, linearize(model_for(ac), sc.trim)), name)
        label = getattr(ctrl, "name", name)
    else:
        ctrl = make_controller(controller, ac, sc.trim, model=model_for(ac), **design)
        label = controller
    est = sens = None
    if estimator == "ekf":
        from fwctl.sim.estimator import make_estimator

        est, sens = make_estimator(ac, sc)
    elif estimator != "truth":
        raise ValueError(f"unknown estimator {estimator!r}; valid: truth, ekf")
    tr = run(sc, ctrl, estimator=est, sensors=sens, compute_delay=compute_delay, estimator_inputs=estimator_inputs)
    return FlightResult(sc, label, estimator, tr, compute_metrics(tr))


def fly(
    ac: Aircraft,
    controller: ControllerRef,
    scenario: str | Path | Scenario,
    *,
    wind: str | None = None,
    seed: int = DEFAULT_SEED,
    duration: float | None = None,
    estimator: str = "truth",
    steady_wind: tuple[float, float, float] | None = None,
    trim: TrimPoint | None = None,
    va: float | None = None,
    altitude: float | None = None,
    gamma: float | None = None,
    compute_delay: bool = False,
    estimator_inputs: str = "commanded",
) -> FlightResult:
    """Fly a controller through a scenario: a standard name, a scenario file, or a :class:`Scenario`.

    Parameters
    ----------
    ac : Aircraft
        Aircraft.
    controller : str or callable
        As :func:`fly_scenario`.
    scenario : str, Path or Scenario
        A name of :data:`~fwctl.sim.scenario.SCENARIOS`, the path of a scenario file, or a built scenario
        (then ``wind``, ``seed``, ``duration``, ``steady_wind`` and the start arguments must be left unset).
    wind : str, optional
        Turbulence level; default the scenario file's.
    seed : int
        Seed of the turbulence and the sensors.
    duration : float, optional
        Simulated time [s]; default the scenario file's.
    estimator : str
        ``truth`` or ``ekf``.
    steady_wind : tuple of 3 float, optional
        Steady NED wind [m/s]; default the scenario file's.
    trim : TrimPoint, optional
        Start exactly at this trim (and design the controller there); a climbing or turning trim makes the
        altitude or course reference follow it.
    va, altitude, gamma : float, optional
        Start airspeed [m/s], altitude [m] and flight-path angle [rad] (instead of ``trim``); each defaults to
        the scenario file's ``[start]``, then to the aircraft's cruise condition (``ac.cruise``), level.
    compute_delay, estimator_inputs
        Harness realism options, as :func:`fly_scenario`.

    Returns
    -------
    FlightResult
    """
    realism = {"compute_delay": compute_delay, "estimator_inputs": estimator_inputs}
    if isinstance(scenario, Scenario):
        given = [k for k, v in (("wind", wind), ("duration", duration), ("steady_wind", steady_wind), ("trim", trim),
                                ("va", va), ("altitude", altitude), ("gamma", gamma)) if v is not None]  # fmt: skip
        if given or seed != 0:
            raise ValueError(f"fly() with a Scenario object takes its settings from it; got {given or ['seed']}")
        return fly_scenario(scenario, controller, estimator, **realism)
    if trim is not None and any(v is not None for v in (va, altitude, gamma)):
        raise ValueError("fly() takes either a trim or start values (va, altitude, gamma), not both")
    sc = load_scenario(scenario, ac, wind=wind, seed=seed, duration=duration, steady_wind=steady_wind,
                       start=StartOverride(va, altitude, gamma), start_trim=trim)  # fmt: skip
    return fly_scenario(sc, controller, estimator, **realism)
