"""Fly one controller through a fixed-wing-gym test set and build the benchmark's table row.

:func:`run_benchmark` returns a :class:`GymResult` for one wind level (``none``, ``light``, ``moderate``,
``severe``: the level's shipped scenarios with their steady winds and the gusts of
:func:`fwctl.gym.turbulence.gust_series`); :func:`run_levels` flies several levels. :meth:`GymResult.summary`
is the JSON document of ``fwctl gym`` (``controller``, ``turbulence``, ``dryden``, ``scenarios``, ``success_pct``,
``rise_time_s``, ``settling_time_s``, ``overshoot_pct``, ``control_variation``, ``per_scenario``), with NaN
written as ``null``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwctl.gym.controllers import make_gym_controller
from fwctl.gym.metrics import CHANNELS, aggregate, episode_metrics
from fwctl.gym.protocol import Episode, GymProtocol, gust_plant, run_episode
from fwctl.gym.testset import AttitudeScenario, load_test_set
from fwctl.gym.turbulence import LEVELS, gust_series
from fwctl.model.params import Aircraft, load_aircraft

__all__ = ["GymResult", "run_benchmark", "run_levels", "clean", "load_scenarios"]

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
    turbulence : str
        Wind level flown (one of :data:`~fwctl.gym.turbulence.LEVELS`).
    dryden : str
        Gust model: ``"pyfly"`` (the benchmark's) or ``"intended"`` (see :func:`run_benchmark`).
    """

    controller: str
    episodes: list[Episode]
    metrics: list[dict[str, Any]]
    row: dict[str, Any]
    dt: float
    wall_time: float
    stats: dict[str, Any] = field(default_factory=dict)
    turbulence: str = "none"
    dryden: str = "pyfly"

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
        return clean({"controller": self.controller, "turbulence": self.turbulence, "dryden": self.dryden,
                      "scenarios": len(self.episodes), **self.row, "per_scenario": per})  # fmt: skip


def run_benchmark(controller: str, scenarios: list[AttitudeScenario] | None = None, ac: Aircraft | None = None,
                  protocol: GymProtocol = _PROTOCOL, turbulence: str = "none", dryden: str = "pyfly",
                  ctrl: Any = None) -> GymResult:  # fmt: skip
    """Fly ``controller`` (a name of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS`) through every scenario.

    Parameters
    ----------
    controller : str
        Controller name, or a user's ``module:Factory`` (see :func:`~fwctl.gym.controllers.make_gym_controller`).
    scenarios : list of AttitudeScenario, optional
        Default: the shipped test set of the level (:func:`~fwctl.gym.testset.load_test_set`). Each flies in
        its own steady wind.
    ac : Aircraft, optional
        Default: the shipped ``x8``.
    protocol : GymProtocol
        Timing and bands (default: the benchmark's).
    turbulence : str
        Wind level (:data:`~fwctl.gym.turbulence.LEVELS`): which shipped set is the default and which gusts
        are flown (scenario ``s`` gets the noise of index ``s.index``; none for ``none``).
    dryden : str
        ``"pyfly"`` (the benchmark: PyFly's Dryden with its shifted arguments) or ``"intended"`` (the
        arguments PyFly meant; not the benchmark), see :func:`~fwctl.gym.turbulence.gust_series`.
    ctrl : AttitudeController, optional
        An already built controller to fly instead of building ``controller`` (reset before each episode).
    """
    if turbulence not in LEVELS:
        raise ValueError(f"unknown turbulence level {turbulence!r}; valid: {', '.join(LEVELS)}")
    ac = load_aircraft("x8") if ac is None else ac
    scenarios = load_test_set(level=turbulence) if scenarios is None else scenarios
    ctrl = make_gym_controller(controller, ac, dt=protocol.dt) if ctrl is None else ctrl
    gust_plant(ac, protocol.n_sub).step_fn  # compile before timing  # noqa: B018
    n = protocol.max_steps
    before = dict(ctrl.stats()) if hasattr(ctrl, "stats") else {}
    t0 = time.perf_counter()
    episodes = []
    for s in scenarios:
        g = None if turbulence == "none" else gust_series(turbulence, s.index, dryden, n)
        episodes.append(run_episode(ac, s, ctrl, protocol, g))
    wall = time.perf_counter() - t0
    metrics = [episode_metrics(ep.errors, ep.goals, ep.commands, protocol.dt, protocol.streak) for ep in episodes]
    stats = dict(ctrl.stats()) if hasattr(ctrl, "stats") else {}
    stats = {
        k: v - before[k] if isinstance(v, int | float) and isinstance(before.get(k), int | float) else v
        for k, v in stats.items()
    }  # this run's counts when the controller flew before
    return GymResult(controller, episodes, metrics, aggregate(metrics, protocol.dt), protocol.dt, wall, stats,
                     turbulence, dryden)  # fmt: skip


def run_levels(controller: str, levels: tuple[str, ...] = LEVELS, ac: Aircraft | None = None,
               protocol: GymProtocol = _PROTOCOL, dryden: str = "pyfly") -> dict[str, GymResult]:  # fmt: skip
    """:func:`run_benchmark` on each level's shipped set, the controller designed once; results by level."""
    ac = load_aircraft("x8") if ac is None else ac
    ctrl = make_gym_controller(controller, ac, dt=protocol.dt)
    return {lv: run_benchmark(controller, None, ac, protocol, lv, dryden, ctrl) for lv in levels}


def load_scenarios(path: str | Path | None, allow_pickle: bool = False, level: str = "none"
                   ) -> list[AttitudeScenario]:  # fmt: skip
    """The test set at ``path`` (JSON / CSV; ``.npy`` only with ``allow_pickle``) or the shipped one of ``level``."""
    return load_test_set(path, level=level, allow_pickle=allow_pickle)
