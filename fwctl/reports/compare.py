"""Controller comparison: every controller through every standard scenario, on true state and on EKF
estimates, with and without turbulence; writes ``report.md``, ``report.html``, the figures and
``results.json``."""

from __future__ import annotations

import html
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwctl.sim.runs import slug
from fwctl.sim.scenario import DEFAULT_SEED, SCENARIOS

__all__ = ["CompareConfig", "run_comparison", "write_report"]


@dataclass(frozen=True)
class CompareConfig:
    """What the comparison flies.

    Attributes
    ----------
    aircraft : tuple of str
        Aircraft names or paths.
    controllers : tuple of str
        Controller names, or ``module:Factory`` / ``file.py:Factory`` references to a user's controller.
    scenarios : tuple of str
        Standard scenario names or paths of scenario files.
    estimators : tuple of str
        ``truth`` and/or ``ekf``.
    turbulence : tuple of str
        Turbulence levels for the step scenarios (``gust-rejection`` always flies in moderate turbulence).
    seed : int
        Seed of turbulence and sensors.
    va, altitude, gamma : float or None
        Start airspeed [m/s], altitude [m] and flight-path angle [rad] of every run; None: the scenario's
        ``[start]``, then the aircraft file's ``[cruise]`` (level flight).
    save_runs : bool
        Save every run's time series as ``runs/<case>.npz`` beside ``results.json`` (``run_file`` in each record).
    duration : float, optional
        Flight time of every run [s]; default each scenario's.
    robustness_runs : int
        Perturbed aircraft of the robustness section's worst case (:mod:`fwctl.reports.robustness`; 0: nominal
        margins only).
    compute_delay : bool
        Fly with one controller sample of computation delay (:func:`fwctl.sim.harness.run`; default on, and
        the report says so).
    """

    aircraft: tuple[str, ...] = ("aerosonde", "cessna172")
    controllers: tuple[str, ...] = ("pid", "lqr", "mpc", "nmpc")
    scenarios: tuple[str, ...] = SCENARIOS
    estimators: tuple[str, ...] = ("truth", "ekf")
    turbulence: tuple[str, ...] = ("none", "light")
    seed: int = DEFAULT_SEED
    va: float | None = None
    altitude: float | None = None
    gamma: float | None = None
    save_runs: bool = True
    duration: float | None = None
    robustness_runs: int = 20
    compute_delay: bool = True


def _cases(cfg: CompareConfig) -> list[tuple[str, str, str, str, str]]:
    out = []
    for ac, sc, est in itertools.product(cfg.aircraft, cfg.scenarios, cfg.estimators):
        winds = ("moderate",) if sc == "gust-rejection" else cfg.turbulence
        for wind, ctrl in itertools.product(winds, cfg.controllers):
            out.append((ac, sc, est, wind, ctrl))
    return out


def run_comparison(
    cfg: CompareConfig, out_dir: str | Path, progress: bool = True, *, n_workers: int = 2,
    scheduler: str | None = None,
) -> list[dict[str, Any]]:
    """Fly the comparison matrix, write figures (and the runs' time series), return one record per run.

    The runs are independent tasks on Dask (:mod:`fwctl.reports.compare_runs`): a ``LocalCluster`` of
    ``n_workers`` processes, or the existing ``scheduler``; ``n_workers=0`` flies them in this process. The
    records come in the matrix order whatever order the runs finish in. A run that raises (e.g. a controller
    design failure) is recorded with its error; the others go on.
    """
    from fwctl.reports.compare_runs import Settings, fly_comparison

    settings = Settings(seed=cfg.seed, va=cfg.va, altitude=cfg.altitude, gamma=cfg.gamma, duration=cfg.duration,
                        save_runs=cfg.save_runs, compute_delay=cfg.compute_delay)  # fmt: skip
    return fly_comparison(_cases(cfg), out_dir, settings, progress=progress, n_workers=n_workers,
                          scheduler=scheduler)  # fmt: skip


def start_lines(records: list[dict[str, Any]], ac: str) -> dict[str, str]:
    """The start condition of each scenario flown by aircraft ``ac``, in words (degrees), from the records."""
    out: dict[str, str] = {}
    for r in records:
        st = r.get("start")
        if r["aircraft"] != ac or st is None or r["scenario"] in out:
            continue
        turn = "" if st["radius"] is None else f", R = {st['radius']:g} m"
        out[r["scenario"]] = (f"Va = {st['Va']:g} m/s, h = {st['altitude']:g} m, gamma = "
                              f"{math.degrees(st['gamma']):g} deg{turn} ({st['source']})")  # fmt: skip
    return out


def _f(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v * scale:.{digits}g}"


def _table(records: list[dict[str, Any]], ac: str, sc: str) -> list[str]:
    head = ("| controller | estimator | turbulence | diverged | alt. settle [s] | alt. overshoot [%] | "
            "course settle [s] | course overshoot [%] | airspeed settle [s] | alt. RMS [m] | course RMS [deg] | "
            "airspeed RMS [m/s] | effort | saturated [%] | step median [us] | step p99 [us] |")  # fmt: skip
    lines = [head, "|" + "|".join(["---"] * 16) + "|"]
    for r in records:
        if r["aircraft"] != ac or r["scenario"] != sc:
            continue
        m = r["metrics"]
        if not m:
            lines.append(f"| {r['controller']} | {r['estimator']} | {r['wind']} | error: {r.get('error', '')} |"
                         + " - |" * 12)  # fmt: skip
            continue
        a, c, v = m["altitude"], m["course"], m["airspeed"]
        lines.append(
            f"| {r['controller']} | {r['estimator']} | {r['wind']} | "
            f"{'**' + (r['reason'] or 'yes') + '**' if r['diverged'] else 'no'} | "
            f"{_f(a['settling_time'])} | {_f(a['overshoot'], 100)} | {_f(c['settling_time'])} | "
            f"{_f(c['overshoot'], 100)} | {_f(v['settling_time'])} | {_f(a['rms_error'])} | "
            f"{_f(c['rms_error'], 180 / math.pi)} | {_f(v['rms_error'])} | {_f(m['control_effort'])} | "
            f"{_f(m['saturation_fraction'], 100)} | {_f(m['compute_time_median_s'], 1e6)} | "
            f"{_f(m['compute_time_p99_s'], 1e6)} |"
        )
    return lines


def _verdict(records: list[dict[str, Any]], ac: str) -> str:
    """Who wins the climbing turn (truth, no turbulence): lowest summed normalized RMS error, no divergence."""
    rows = [r for r in records if r["aircraft"] == ac and r["scenario"] == "climbing-turn"
            and r["estimator"] == "truth" and r["wind"] == "none" and r["metrics"]]  # fmt: skip
    if not rows:
        return ""
    def score(r: dict[str, Any]) -> float:
        m = r["metrics"]
        return m["altitude"]["rms_error"] / 10.0 + m["course"]["rms_error"] / math.radians(10.0) + (
            1e3 if r["diverged"] else 0.0)
    ranked = sorted(rows, key=score)
    parts = [f"{r['controller']} (score {score(r):.2f}{', diverged' if r['diverged'] else ''})" for r in ranked]
    return (f"Climbing turn, true state, calm air: ranking by altitude RMS / 10 m + course RMS / 10 deg: "
            f"{' < '.join(parts)}. Winner: **{ranked[0]['controller']}**.")


def write_report(records: list[dict[str, Any]], cfg: CompareConfig, out_dir: str | Path, elapsed: float,
                 gym_controllers: tuple[str, ...] = ()) -> Path:  # fmt: skip
    """Write ``report.md``, ``report.html`` and ``results.json``; returns the Markdown path.

    ``gym_controllers`` (names of :data:`fwctl.gym.controllers.GYM_CONTROLLERS`) adds the fixed-wing-gym
    section (:func:`fwctl.reports.gym.gym_section`: flies them, writes ``gym.json`` and ``figures/gym.png``).
    """
    out = Path(out_dir)
    (out / "results.json").write_text(json.dumps({"config": cfg.__dict__, "runs": records}, indent=1))
    n_div = sum(r["diverged"] for r in records)
    md = [
        "# fwctl controller comparison",
        "",
        f"{len(records)} runs: aircraft {', '.join(cfg.aircraft)}; controllers {', '.join(cfg.controllers)}; "
        f"estimators {', '.join(cfg.estimators)}; turbulence {', '.join(cfg.turbulence)} (gust-rejection: "
        f"moderate); seed {cfg.seed}. Wall time {elapsed:.0f} s. Diverged or failed runs: {n_div}.",
        "",
        "Metrics: 2 % settling time from the step, overshoot as a percentage of the step, RMS tracking error over "
        "the whole run, control effort = mean squared input deviation from trim normalized by each actuator's "
        "range, saturation = fraction of time any actuator sits on a position limit, controller compute time per "
        "step (wall clock, this machine). Every number is in `results.json`.",
        "",
        _harness_line(cfg),
        "",
    ]
    for ac in cfg.aircraft:
        md += [f"## {ac}", "", *(f"Start ({sc}): {line}." for sc, line in start_lines(records, ac).items()),
               "", _verdict(records, ac), ""]
        for sc in cfg.scenarios:
            md += [f"### {sc}", ""] + _table(records, ac, sc) + [""]
            for est in cfg.estimators:
                for wind in (("moderate",) if sc == "gust-rejection" else cfg.turbulence):
                    fig = f"figures/{slug(ac)}_{slug(sc)}_{est}_{wind}.png"
                    if (out / fig).exists():
                        md.append(f"![{ac} {sc} {est} {wind}]({fig})")
            md.append("")
        md += _robustness(ac, cfg, out)
    if gym_controllers:
        from fwctl.reports.gym import gym_section

        md += gym_section(out, gym_controllers)
    text = "\n".join(md)
    path = out / "report.md"
    path.write_text(text)
    (out / "report.html").write_text(_html(text))
    return path


def _harness_line(cfg: CompareConfig) -> str:
    """How the harness flew the runs (computation delay, what the EKF is fed, the airspeed feedback)."""
    from fwctl.design.registry import DEFAULT_DT

    delay = (("Computation delay: on; each command acts one controller sample after the observation it was "
              "computed from (" + ", ".join(f"{c} {1e3 * DEFAULT_DT[c]:g} ms" for c in cfg.controllers
                                              if c in DEFAULT_DT) + ").")
             if cfg.compute_delay else "Computation delay: off (commands act at the instant of their observation).")
    return (f"Harness: {delay} The EKF propagates with the commanded inputs (not the true actuator positions); "
            "its compute time per step is in `results.json` (`estimator_compute_time_*`). PID, LQR and MPC feed "
            "back the complementary-filtered airspeed (`fwctl.design.airspeed_filter`).")


def _robustness(ac: str, cfg: CompareConfig, out: Path) -> list[str]:
    """The robustness section of one aircraft (issue 13; built in :mod:`fwctl.reports.robustness`)."""
    from fwctl.reports.robustness import robustness_section

    return robustness_section(ac, cfg.controllers, out, runs=cfg.robustness_runs, va=cfg.va, altitude=cfg.altitude,
                              gamma=cfg.gamma)  # fmt: skip


def _html(md: str) -> str:
    """A small Markdown-to-HTML conversion (headings, tables, images, paragraphs) for the report."""
    body: list[str] = []
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                body.append("<table>")
                in_table = True
            tag = "th" if body[-1] == "<table>" else "td"
            body.append("<tr>" + "".join(f"<{tag}>{html.escape(c).replace('**', '')}</{tag}>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.startswith("!["):
            alt, src = line[2:].split("](")
            body.append(f'<img alt="{html.escape(alt)}" src="{html.escape(src.rstrip(")"))}" width="900">')
        elif line.strip():
            body.append(f"<p>{html.escape(line).replace('**', '')}</p>")
    if in_table:
        body.append("</table>")
    style = "body{font-family:sans-serif;max-width:1400px;margin:auto}table{border-collapse:collapse;font-size:12px}" \
            "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
    return f"<!doctype html><html><head><meta charset='utf-8'><title>fwctl comparison</title><style>{style}" \
           f"</style></head><body>{''.join(body)}</body></html>"
