"""Fly one controller through a fixed-wing-gym test set and build the benchmark's table row.

:func:`run_benchmark` returns a :class:`GymResult`; :meth:`GymResult.summary` is the JSON document of
``fwctl gym`` (``controller``, ``scenarios``, ``success_pct``, ``rise_time_s``, ``settling_time_s``,
``overshoot_pct``, ``control_variation``, ``per_scenario``), with NaN written as ``null``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwctl.gym.controllers import make_gym_controller
from fwctl.gym.metrics import CHANNELS, aggregate, episode_metrics
from fwctl.gym.protocol import Episode, GymProtocol, actuated_model, run_episode
from fwctl.gym.testset import AttitudeScenario, load_test_set
from fwctl.model.params import Aircraft, load_aircraft

__all__ = ["GymResult", "run_benchmark", "clean", "load_scenarios"]

_PROTOCOL = GymProtocol()


def clean(v: Any) -> Any:
    """NaN -> None recursively (JSON has no NaN); numpy scalars -> Python numbers."""
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [clean(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, str):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class GymResult:
    """The episodes, their metrics and the aggregate row of one controller on one test set.

    Attributes
    ----------
    controller : str
        Controller name.
    episodes : list of Episode
        One per scenario.
    metrics : list of dict
        :func:`~fwctl.gym.metrics.episode_metrics` per episode (steps, fractions).
    row : dict
        :func:`~fwctl.gym.metrics.aggregate` (seconds, percent).
    dt : float
        Step [s].
    wall_time : float
        Time to fly every scenario [s] (the controller design and the plant compilation excluded).
    stats : dict
        Controller counters summed over the episodes.
    """

    controller: str
    episodes: list[Episode]
    metrics: list[dict[str, Any]]
    row: dict[str, Any]
    dt: float
    wall_time: float
    stats: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The ``fwctl gym --json`` document (times in s, overshoot per scenario as a fraction, NaN -> null)."""
        per = []
        for ep, m in zip(self.episodes, self.metrics, strict=True):
            per.append({
                "index": ep.index,
                "termination": ep.termination,
                "steps": ep.steps,
                "success": m["success"],
                "rise_time_s": {k: m["rise_time"][k] * self.dt for k in CHANNELS},
                "settling_time_s": {k: v * self.dt for k, v in m["settling_time"].items()},
                "overshoot": m["overshoot"],
                "control_variation": m["control_variation"],
            })  # fmt: skip
        return clean({"controller": self.controller, "scenarios": len(self.episodes), **self.row,
                      "per_scenario": per})  # fmt: skip


def run_benchmark(controller: str, scenarios: list[AttitudeScenario] | None = None, ac: Aircraft | None = None,
                  protocol: GymProtocol = _PROTOCOL) -> GymResult:  # fmt: skip
    """Fly ``controller`` (a name of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS`) through every scenario.

    Parameters
    ----------
    controller : str
        Controller name, or a user's ``module:Factory`` (see :func:`~fwctl.gym.controllers.make_gym_controller`).
    scenarios : list of AttitudeScenario, optional
        Default: the shipped test set (:func:`~fwctl.gym.testset.load_test_set`).
    ac : Aircraft, optional
        Default: the shipped ``x8``.
    protocol : GymProtocol
        Timing and bands (default: the benchmark's).
    """
    ac = load_aircraft("x8") if ac is None else ac
    scenarios = load_test_set() if scenarios is None else scenarios
    ctrl = make_gym_controller(controller, ac, dt=protocol.dt)
    actuated_model(ac, protocol.n_sub).step_fn  # compile before timing  # noqa: B018
    t0 = time.perf_counter()
    episodes = [run_episode(ac, s, ctrl, protocol) for s in scenarios]
    wall = time.perf_counter() - t0
    metrics = [episode_metrics(ep.errors, ep.goals, ep.commands, protocol.dt, protocol.streak) for ep in episodes]
    stats = dict(ctrl.stats()) if hasattr(ctrl, "stats") else {}
    return GymResult(controller, episodes, metrics, aggregate(metrics, protocol.dt), protocol.dt, wall, stats)


def load_scenarios(path: str | Path | None, allow_pickle: bool = False) -> list[AttitudeScenario]:
    """The test set at ``path`` (JSON / CSV; ``.npy`` only with ``allow_pickle``) or the shipped one."""
    return load_test_set(path, allow_pickle=allow_pickle)
