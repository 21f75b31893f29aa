"""The fixed-wing-gym section of the comparison report: one table and one figure for every controller.

:func:`gym_table` formats the benchmark rows (Markdown), :func:`gym_section` runs the study
(:func:`fwctl.studies.gym.run_gym_study`), writes ``gym.json`` and the figure (:func:`fwctl.plotting.gym.plot_gym`)
and returns the report lines.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fwctl.gym.controllers import GYM_CONTROLLERS
from fwctl.gym.testset import AttitudeScenario
from fwctl.plotting.figure import save_figure
from fwctl.plotting.gym import plot_gym
from fwctl.studies.gym import run_gym_study

__all__ = ["GYM_HEADING", "gym_section", "gym_table"]

#: Heading of the report section (the comparison's contents link to it).
GYM_HEADING = "External benchmark: fixed-wing-gym attitude control (Skywalker X8)"


def _f(v: Any, digits: int = 3) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


def gym_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Markdown table of ``fwctl gym --json`` documents (one row per controller), the benchmark's columns."""
    head = ("| controller | success % (roll / pitch / Va / all) | rise time [s] (roll / pitch / Va) | "
            "settling time [s] (roll / pitch / Va / all) | overshoot % (roll / pitch / Va) | control variation |")
    lines = [head, "|---|---|---|---|---|---|"]
    for d in rows:
        s, r, t, o = d["success_pct"], d["rise_time_s"], d["settling_time_s"], d["overshoot_pct"]
        lines.append(
            f"| {d['controller']} | {' / '.join(_f(s[k], 4) for k in ('roll', 'pitch', 'Va', 'all'))} | "
            f"{' / '.join(_f(r[k]) for k in ('roll', 'pitch', 'Va'))} | "
            f"{' / '.join(_f(t[k]) for k in ('roll', 'pitch', 'Va', 'all'))} | "
            f"{' / '.join(_f(o[k]) for k in ('roll', 'pitch', 'Va'))} | {_f(d['control_variation'])} |"
        )
    return lines


def gym_section(out_dir: str | Path, controllers: Sequence[str] = GYM_CONTROLLERS,
                scenarios: Sequence[AttitudeScenario] | None = None) -> list[str]:  # fmt: skip
    """Fly every controller through the test set; write ``gym.json`` and ``figures/gym.png``.

    Parameters
    ----------
    out_dir : str or Path
        Report directory.
    controllers : sequence of str
        Names of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS`.
    scenarios : sequence of AttitudeScenario, optional
        Default: the shipped 100 (:func:`fwctl.gym.testset.load_test_set`).

    Returns
    -------
    list of str
        The Markdown lines of the report section.
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    study = run_gym_study(controllers, scenarios)
    docs = study.to_json()
    (out / "gym.json").write_text(json.dumps(docs, indent=1))
    save_figure(plot_gym(study.results), out / "figures" / "gym.png")
    return [
        f"## {GYM_HEADING}",
        "",
        f"{docs[0]['scenarios']} no-turbulence scenarios of fixed-wing-gym (Bohn et al., ICUAS 2019) from "
        "random attitudes, rates and airspeeds to roll / pitch / airspeed targets, on the X8 model of PyFly, with "
        "the benchmark's timing, termination (100 steps in band, 15 s time-out) and metrics. `gym-pid` is the "
        "benchmark's own PID; `pid`, `lqr` and `mpc` are fwctl's, designed on the X8 trimmed at 22 m/s. Means over "
        "the successful scenarios, NaNs ignored (overshoot over those that overshoot). Every number is in `gym.json`.",
        "",
        *gym_table(docs),
        "",
        "![fixed-wing-gym](figures/gym.png)",
        "",
    ]
