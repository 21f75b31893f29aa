"""The fixed-wing-gym benchmark study: every controller through the attitude test sets (:func:`run_gym_study`).

The result, :class:`GymStudy`, holds each controller's :class:`~fwctl.gym.benchmark.GymResult` (episodes and
metrics); its :meth:`~GymStudy.to_json` is the list of ``fwctl gym --json`` documents that the comparison report
writes as ``gym.json``. Rendering (table, figure) is :mod:`fwctl.reports.gym`'s and :mod:`fwctl.plotting.gym`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fwctl.gym.benchmark import GymResult, run_benchmark
from fwctl.gym.controllers import GYM_CONTROLLERS, make_gym_controller
from fwctl.gym.testset import AttitudeScenario, load_test_set
from fwctl.gym.turbulence import LEVELS
from fwctl.model.params import load_aircraft

__all__ = ["GymStudy", "run_gym_study"]


@dataclass(frozen=True)
class GymStudy:
    """Every controller's benchmark result on each wind level.

    Attributes
    ----------
    results : tuple of GymResult
        One per controller and level, controllers in the order asked, each with its levels in order
        (:attr:`GymResult.turbulence` names the level).
    """

    results: tuple[GymResult, ...]

    @property
    def scenarios(self) -> int:
        """Number of scenarios flown by each controller (0 without results)."""
        return len(self.results[0].episodes) if self.results else 0

    def to_json(self) -> list[dict[str, Any]]:
        """The ``fwctl gym --json`` document of each controller (:meth:`GymResult.summary`), in order."""
        return [r.summary() for r in self.results]


def run_gym_study(controllers: Sequence[str] = GYM_CONTROLLERS,
                  scenarios: Sequence[AttitudeScenario] | None = None, levels: Sequence[str] = ("none",),
                  n_scenarios: int | None = None) -> GymStudy:  # fmt: skip
    """Fly every controller through the test set of each level (each controller designed once).

    Parameters
    ----------
    controllers : sequence of str
        Names of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS` (or a user's ``module:Factory``).
    scenarios : sequence of AttitudeScenario, optional
        Flown on every level (in their own steady winds, with the level's gusts of their indices). Default:
        each level's shipped 100 (:func:`fwctl.gym.testset.load_test_set`).
    levels : sequence of str
        Wind levels (:data:`~fwctl.gym.turbulence.LEVELS`); default calm air only.
    n_scenarios : int, optional
        Only the first n scenarios of each level.

    Returns
    -------
    GymStudy
        The results, controllers in the order of ``controllers``, each with its levels.

    Raises
    ------
    ValueError
        If no controller or level is given, or a level is unknown.
    """
    if not controllers or not levels:
        raise ValueError("run_gym_study needs at least one controller and one level")
    if bad := [lv for lv in levels if lv not in LEVELS]:
        raise ValueError(f"unknown turbulence level(s) {bad}; valid: {', '.join(LEVELS)}")
    ac = load_aircraft("x8")
    results = []
    for c in controllers:
        ctrl = make_gym_controller(c, ac)
        for lv in levels:
            sc = list(scenarios) if scenarios is not None else load_test_set(level=lv)
            results.append(run_benchmark(c, sc[:n_scenarios], ac, turbulence=lv, ctrl=ctrl))
    return GymStudy(tuple(results))
