"""The fixed-wing-gym benchmark study: every controller through the attitude test set (:func:`run_gym_study`).

The result, :class:`GymStudy`, holds each controller's :class:`~fwctl.gym.benchmark.GymResult` (episodes and
metrics); its :meth:`~GymStudy.to_json` is the list of ``fwctl gym --json`` documents that the comparison report
writes as ``gym.json``. Rendering (table, figure) is :mod:`fwctl.reports.gym`'s and :mod:`fwctl.plotting.gym`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fwctl.gym.benchmark import GymResult, run_benchmark
from fwctl.gym.controllers import GYM_CONTROLLERS
from fwctl.gym.testset import AttitudeScenario

__all__ = ["GymStudy", "run_gym_study"]


@dataclass(frozen=True)
class GymStudy:
    """Every controller's benchmark result on one test set.

    Attributes
    ----------
    results : tuple of GymResult
        One per controller, in the order asked.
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
                  scenarios: Sequence[AttitudeScenario] | None = None) -> GymStudy:  # fmt: skip
    """Fly every controller through the test set.

    Parameters
    ----------
    controllers : sequence of str
        Names of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS` (or a user's ``module:Factory``).
    scenarios : sequence of AttitudeScenario, optional
        Default: the shipped 100 (:func:`fwctl.gym.testset.load_test_set`).

    Returns
    -------
    GymStudy
        The results, in the order of ``controllers``.

    Raises
    ------
    ValueError
        If no controller is given.
    """
    if not controllers:
        raise ValueError("run_gym_study needs at least one controller")
    sc = list(scenarios) if scenarios is not None else None
    return GymStudy(tuple(run_benchmark(c, sc) for c in controllers))
