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
from fwctl.gym.controllers import GYM_CONTROLLERS  # noqa: E402
from fwctl.gym.testset import AttitudeScenario  # noqa: E402

__all__ = ["GYM_HEADING", "gym_section", "gym_table", "plot_gym"]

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
    sc = list(scenarios) if scenarios is not None else None
    results = [run_benchmark(c, sc) for c in controllers]
    docs = [r.summary() for r in results]
    (out / "gym.json").write_text(json.dumps(docs, indent=1))
    plot_gym(results, out / "figures" / "gym.png")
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
