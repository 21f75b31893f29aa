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
from fwctl.gym.published import published_row
from fwctl.gym.testset import AttitudeScenario
from fwctl.gym.turbulence import LEVELS
from fwctl.plotting.figure import save_figure
from fwctl.plotting.gym import plot_gym
from fwctl.studies.gym import run_gym_study

__all__ = ["GYM_HEADING", "gym_section", "gym_table"]

#: Heading of the report section (the comparison's contents link to it).
GYM_HEADING = "External benchmark: fixed-wing-gym attitude control (Skywalker X8)"


def _f(v: Any, digits: int = 3) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


def gym_table(rows: Sequence[dict[str, Any]], levels: bool = False) -> list[str]:
    """Markdown table of ``fwctl gym --json`` documents (one row each), the benchmark's columns.

    With ``levels`` a second column names each row's wind level (``turbulence``).
    """
    lv_head, lv_rule = ("| turbulence ", "---|") if levels else ("", "")
    head = (
        f"| controller {lv_head}| success % (roll / pitch / Va / all) | rise time [s] (roll / pitch / Va) | "
        "settling time [s] (roll / pitch / Va / all) | overshoot % (roll / pitch / Va) | control variation |"
    )
    lines = [head, "|---|" + lv_rule + "---|---|---|---|---|"]
    for d in rows:
        s, r, t, o = d["success_pct"], d["rise_time_s"], d["settling_time_s"], d["overshoot_pct"]
        lv = f" {d.get('turbulence', 'none')} |" if levels else ""
        lines.append(
            f"| {d['controller']} |{lv} {' / '.join(_f(s[k], 4) for k in ('roll', 'pitch', 'Va', 'all'))} | "
            f"{' / '.join(_f(r[k]) for k in ('roll', 'pitch', 'Va'))} | "
            f"{' / '.join(_f(t[k]) for k in ('roll', 'pitch', 'Va', 'all'))} | "
            f"{' / '.join(_f(o[k]) for k in ('roll', 'pitch', 'Va'))} | {_f(d['control_variation'])} |"
        )
    return lines


def gym_section(out_dir: str | Path, controllers: Sequence[str] = GYM_CONTROLLERS,
                scenarios: Sequence[AttitudeScenario] | None = None, levels: Sequence[str] = LEVELS,
                n_scenarios: int | None = None) -> list[str]:  # fmt: skip
    """Fly every controller through each level's test set; write ``gym.json`` and ``figures/gym.png`` (calm air).

    Parameters
    ----------
    out_dir : str or Path
        Report directory.
    controllers : sequence of str
        Names of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS`.
    scenarios : sequence of AttitudeScenario, optional
        Default: each level's shipped 100 (:func:`fwctl.gym.testset.load_test_set`).
    levels : sequence of str
        Wind levels (:data:`~fwctl.gym.turbulence.LEVELS`).
    n_scenarios : int, optional
        Only the first n scenarios of each level.

    Returns
    -------
    list of str
        The Markdown lines of the report section.
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    study = run_gym_study(controllers, scenarios, levels, n_scenarios)
    docs = study.to_json()
    (out / "gym.json").write_text(json.dumps(docs, indent=1))
    calm = tuple(r for r in study.results if r.turbulence == "none")
    save_figure(plot_gym(calm or study.results), out / "figures" / "gym.png")
    return [
        f"## {GYM_HEADING}",
        "",
        f"{docs[0]['scenarios']} scenarios per level of fixed-wing-gym (Bohn et al., ICUAS 2019) from random "
        "attitudes, rates and airspeeds to roll / pitch / airspeed targets, on the X8 model of PyFly, with the "
        "benchmark's timing, termination (100 steps in band, 15 s time-out, +-360 deg/s body-rate and 70 m/s "
        "airspeed constraints) and metrics; in calm air and in the light, moderate and severe sets (steady winds "
        "of 7, 15, 23 m/s with PyFly's gusts). The gusts are PyFly's \"Dryden\" model as the benchmark runs it: "
        "its constructor arguments are shifted (model dt = 1500 s, b = 0.01 m, h = 2.1 m), which makes them "
        "nearly white and small (a few cm/s, <= 0.03 rad/s in roll); fwctl reproduces that shift for this "
        "benchmark only (its own Dryden turbulence is the standard one). Their noise is "
        "`RandomState(S + i).standard_normal((4, 1500))`, S = 1000 / 2000 / 3000 for scenario i. `gym-pid` is the "
        "benchmark's own PID; `pid`, `lqr` and `mpc` are fwctl's, designed on the X8 trimmed at 22 m/s. Means over "
        "the successful scenarios, NaNs ignored (overshoot over those that overshoot). Every number is in `gym.json`.",
        "",
        *gym_table(docs, levels=True),
        "",
        "The benchmark PID's published rows (fixed-wing-gym README, PyFly 21f5b5c; overshoot rounded to whole "
        "percent, no settling time of all). **Their noise differs**: the published turbulence rows were flown on "
        "noise arrays that are lost, so `gym-pid` above can agree with them only in aggregate, not scenario by "
        "scenario; the calm row's control variation carries the published script's stale first reference "
        "(docs/x8.md section 12).",
        "",
        *gym_table([published_row(lv) for lv in levels], levels=True),
        "",
        "![fixed-wing-gym](figures/gym.png)",
        "",
    ]
