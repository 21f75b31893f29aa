"""The fixed-wing-gym section of the comparison report: one table and one figure for every controller.

:func:`gym_table` formats the benchmark rows (Markdown), :func:`plot_gym` draws the figure (median and
90th-percentile absolute errors over the 100 scenarios against time, and the share of scenarios finished
by each time), :func:`gym_section` flies every controller and returns the report lines.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fwctl.gym.benchmark import GymResult, run_benchmark  # noqa: E402
from fwctl.gym.controllers import GYM_CONTROLLERS, make_gym_controller  # noqa: E402
from fwctl.gym.published import published_row  # noqa: E402
from fwctl.gym.testset import load_test_set  # noqa: E402
from fwctl.gym.turbulence import LEVELS  # noqa: E402
from fwctl.model.params import load_aircraft  # noqa: E402

__all__ = ["GYM_HEADING", "gym_section", "gym_table", "plot_gym"]

#: Heading of the report section (the comparison's contents link to it).
GYM_HEADING = "External benchmark: fixed-wing-gym attitude control (Skywalker X8)"


def _f(v: Any, digits: int = 3) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


def gym_table(rows: Sequence[dict[str, Any]], levels: bool = False) -> list[str]:
    """Markdown table of ``fwctl gym --json`` documents (one row each), the benchmark's columns.

    With ``levels`` a second column names each row's wind level (``turbulence``).
    """
    lv_head, lv_rule = ("| turbulence ", "---|") if levels else ("", "")
    head = (f"| controller {lv_head}| success % (roll / pitch / Va / all) | rise time [s] (roll / pitch / Va) | "
            "settling time [s] (roll / pitch / Va / all) | overshoot % (roll / pitch / Va) | control variation |")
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


def plot_gym(results: Sequence[GymResult], path: str | Path) -> Path:
    """Median (solid) and 90th-percentile (dashed) |error| over the scenarios vs time, and finished share.

    An episode's error is held at its last value after it ends (success ends an episode in band).
    """
    path = Path(path)
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    labels = (("roll", "|roll error| [deg]", 180 / math.pi), ("pitch", "|pitch error| [deg]", 180 / math.pi),
              ("Va", "|airspeed error| [m/s]", 1.0))  # fmt: skip
    for res in results:
        K = max(ep.steps for ep in res.episodes) + 1
        t = np.arange(K) * res.dt
        E = np.full((len(res.episodes), K, 3), np.nan)
        for i, ep in enumerate(res.episodes):
            E[i, : ep.steps + 1] = np.abs(ep.errors)
            E[i, ep.steps + 1:] = np.abs(ep.errors[-1])
        for j, (ax, (_, ylab, sc)) in enumerate(zip(axes.flat[:3], labels, strict=True)):
            (line,) = ax.plot(t, np.median(E[:, :, j], axis=0) * sc, label=res.controller)
            ax.plot(t, np.percentile(E[:, :, j], 90, axis=0) * sc, "--", color=line.get_color(), lw=0.8)
            ax.set_ylabel(ylab)
        done = np.array([ep.steps for ep in res.episodes if ep.termination == "success"])
        axes[1, 1].plot(t, [100.0 * np.mean(done <= k) * len(done) / len(res.episodes) for k in range(K)],
                        label=res.controller)  # fmt: skip
    bands = (5.0, 5.0, 2.0)
    for ax, b in zip(axes.flat[:3], bands, strict=True):
        ax.axhline(b, color="k", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[1, 1].set_ylabel("scenarios ended in success [%]")
    axes[1, 1].grid(True, alpha=0.3)
    axes[1, 1].legend()
    axes[0, 0].legend(title="median (solid), 90th pct (dashed)")
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    n = len(results[0].episodes) if results else 0
    fig.suptitle(f"fixed-wing-gym attitude benchmark, Skywalker X8, {n} scenarios (dotted: goal bands)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def gym_section(out_dir: str | Path, controllers: Sequence[str] = GYM_CONTROLLERS, levels: Sequence[str] = LEVELS,
                n_scenarios: int | None = None) -> list[str]:  # fmt: skip
    """Fly every controller through each level's test set; write ``gym.json`` and ``figures/gym.png``.

    Parameters
    ----------
    out_dir : str or Path
        Report directory.
    controllers : sequence of str
        Names of :data:`~fwctl.gym.controllers.GYM_CONTROLLERS`.
    levels : sequence of str
        Wind levels (:data:`~fwctl.gym.turbulence.LEVELS`), each with its shipped 100 scenarios.
    n_scenarios : int, optional
        Fly only the first n scenarios of each level (default: all).

    Returns
    -------
    list of str
        The Markdown lines of the report section.
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    ac = load_aircraft("x8")
    results: list[GymResult] = []
    for c in controllers:
        ctrl = make_gym_controller(c, ac)  # designed once, flown on every level
        for lv in levels:
            results.append(run_benchmark(c, load_test_set(level=lv)[:n_scenarios], ac, turbulence=lv, ctrl=ctrl))
    docs = [r.summary() for r in results]
    (out / "gym.json").write_text(json.dumps(docs, indent=1))
    calm = [r for r in results if r.turbulence == "none"]
    plot_gym(calm or results, out / "figures" / "gym.png")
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
