"""Controller comparison: every controller through every standard scenario, on true state and on EKF
estimates, with and without turbulence; writes ``report.md``, ``report.html``, the figures and
``results.json``."""

from __future__ import annotations

import html
import itertools
import json
import math
import re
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
        Seed of turbulence and sensors (the first of a turbulent case's seeds).
    seeds : int
        Seeds of each turbulent case, ``seed .. seed + seeds - 1`` (calm cases are deterministic and fly
        once); the report gives each case's medians, ranges and majority verdict
        (:func:`fwctl.reports.compare_seeds.case_records`), ``results.json`` every run with its ``seed``.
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
    linear_scenarios : tuple of str
        Scenarios of the robustness section's linear prediction beside the flight, per design with a linear model
        (:func:`fwctl.reports.robustness.linear_vs_flown_lines`; the first gets figures); empty: none.
    """

    aircraft: tuple[str, ...] = ("aerosonde", "cessna172")
    controllers: tuple[str, ...] = ("pid", "lqr", "mpc", "nmpc")
    scenarios: tuple[str, ...] = SCENARIOS
    estimators: tuple[str, ...] = ("truth", "ekf")
    turbulence: tuple[str, ...] = ("none", "light")
    seed: int = DEFAULT_SEED
    seeds: int = 5
    va: float | None = None
    altitude: float | None = None
    gamma: float | None = None
    save_runs: bool = True
    duration: float | None = None
    robustness_runs: int = 20
    compute_delay: bool = True
    linear_scenarios: tuple[str, ...] = ("altitude-step", "course-step")


def _cases(cfg: CompareConfig) -> tuple[list[tuple[str, str, str, str, str]], list[int]]:
    """The runs of the matrix and their seeds: each turbulent case once per seed, consecutively."""
    from fwctl.reports.compare_seeds import seeds_of

    out, seeds = [], []
    for ac, sc, est in itertools.product(cfg.aircraft, cfg.scenarios, cfg.estimators):
        winds = ("moderate",) if sc == "gust-rejection" else cfg.turbulence
        for wind, ctrl in itertools.product(winds, cfg.controllers):
            for s in seeds_of(wind, cfg.seed, cfg.seeds):
                out.append((ac, sc, est, wind, ctrl))
                seeds.append(s)
    return out, seeds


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
    cases, seeds = _cases(cfg)
    return fly_comparison(cases, out_dir, settings, seeds=seeds, progress=progress, n_workers=n_workers,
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


def _fr(m: dict[str, Any], rng: dict[str, Any], path: tuple[str, ...], scale: float = 1.0, digits: int = 3) -> str:
    """The median of a metric over a case's seeds, with its range (min-max) when there are several."""
    v: Any = m
    r: Any = rng
    for k in path:
        v = v.get(k) if isinstance(v, dict) else None
        r = r.get(k) if isinstance(r, dict) else None
    cell = _f(v, scale, digits)
    if isinstance(r, list) and r[0] != r[1]:
        cell += f" ({_f(r[0], scale, 2)}-{_f(r[1], scale, 2)})"
    return cell


def _settle_cell(m: dict[str, Any], rng: dict[str, Any] | None = None) -> str:
    return " / ".join(_fr(m, rng or {}, (ch, "settling_time")) if m[ch]["overshoot"] is not None else "-"
                      for ch in ("altitude", "course", "airspeed"))  # fmt: skip


def _table(records: list[dict[str, Any]], ac: str, sc: str) -> list[str]:
    head = ("| controller | estimator | turbulence | verdict | settle alt / crs / spd [s] | overshoot alt / crs [%] "
            "| RMS alt [m] / crs [deg] / spd [m/s] | on limit pos / rate [%] | peak bank [deg] | step [us] |")
    lines = [head, "|" + "|".join(["---"] * 10) + "|"]
    for r in records:
        if r["aircraft"] != ac or r["scenario"] != sc:
            continue
        m = r["metrics"]
        if not m:
            lines.append(f"| {r['controller']} | {r['estimator']} | {r['wind']} | error | {r.get('error', '')} |"
                         + " - |" * 5)  # fmt: skip
            continue
        g = r.get("metrics_range") or {}
        deg = 180 / math.pi
        lines.append(
            f"| {r['controller']} | {r['estimator']} | {r['wind']} | {r.get('verdict_label', r.get('verdict', '-'))} | "
            f"{_settle_cell(m, g)} | {_fr(m, g, ('altitude', 'overshoot'), 100)} / "
            f"{_fr(m, g, ('course', 'overshoot'), 100)} | {_fr(m, g, ('altitude', 'rms_error'))} / "
            f"{_fr(m, g, ('course', 'rms_error'), deg)} / {_fr(m, g, ('airspeed', 'rms_error'))} | "
            f"{_fr(m, g, ('saturation', 'total', 'position'), 100, 2)} / "
            f"{_fr(m, g, ('saturation', 'total', 'rate'), 100, 2)} | {_fr(m, g, ('envelope', 'phi_max_used'), deg)} | "
            f"{_fr(m, g, ('compute_time_median_s',), 1e6)} |"
        )
    details = [f"- {r['controller']} / {r['estimator']} / {r['wind']}: {r.get('verdict_label', r['verdict'])}: "
               f"{r['verdict_detail']}" for r in records
               if r["aircraft"] == ac and r["scenario"] == sc and r.get("verdict") != "settled"]  # fmt: skip
    return lines + ([""] + details if details else [])


def _hid(text: str) -> str:
    """The HTML id of a heading (and of the links to it)."""
    return re.sub(r"[^a-z0-9.]+", "-", text.lower()).strip("-")


def _anchor(*parts: str) -> str:
    if parts and parts[0] == "robustness":
        return _hid(f"robustness ({parts[1]})")
    return _hid(": ".join(parts))


def _summary(records: list[dict[str, Any]], cfg: CompareConfig, out: Path, gym: bool = False) -> list[str]:
    """The report's opening: verdict matrix, per-criterion ranking, winner or trade-off, radar charts, contents."""
    from fwctl.reports.compare_summary import CRITERIA, criteria_table, plot_radar, rankings, tradeoff_sentence

    ctrls = tuple(cfg.controllers)
    toc = ["Contents:", ""]
    for a in cfg.aircraft:
        toc.append(f"- [{a}](#{_anchor(a)}): " + ", ".join(f"[{sc}](#{_anchor(a, sc)})" for sc in cfg.scenarios)
                  + f", [robustness](#{_anchor('robustness', a)})")
    if gym:
        from fwctl.reports.gym import GYM_HEADING

        toc.append(f"- [fixed-wing-gym on the X8](#{_hid(GYM_HEADING)})")
    md = [*toc, "", "## Summary", "", "<!--row-->", "### Verdict matrix", ""]
    # verdict matrix: one row per scenario / estimator / turbulence, one column per aircraft x controller
    keys: list[tuple[str, str, str]] = []
    for r in records:
        k = (r["scenario"], r["estimator"], r["wind"])
        if k not in keys:
            keys.append(k)
    by = {(r["aircraft"], r["scenario"], r["estimator"], r["wind"], r["controller"]): r for r in records}
    md += ["Verdict of every case (colour in the HTML report): settled, not settled (off its band, still moving or "
           "wandering at the end), lightly damped (a ringing with damping ratio below 0.1), saturated (an input on "
           "a position or rate limit more than 20 % of the final window), chattering (an actuator reversing fast "
           "or on its rate limit), limit cycle (sustained oscillation), diverged. A turbulent case flies "
           f"{cfg.seeds} seeds: its verdict is the majority, with its count (`settled {cfg.seeds}/{cfg.seeds}`), "
           "and its numbers are medians (range in the tables). Details under each scenario's table.",
           ""]  # fmt: skip
    head = "| scenario | estimator | turbulence | " + " | ".join(f"{a} {c}" for a in cfg.aircraft for c in ctrls) + " |"
    md += [head, "|" + "|".join(["---"] * (3 + len(cfg.aircraft) * len(ctrls))) + "|"]
    for sc, est, wind in keys:
        cells = [by[(a, sc, est, wind, c)].get("verdict_label", by[(a, sc, est, wind, c)].get("verdict", "-"))
                 if (a, sc, est, wind, c) in by else "-" for a in cfg.aircraft for c in ctrls]  # fmt: skip
        md.append(f"| [{sc}](#{_anchor(cfg.aircraft[0], sc)}) | {est} | {wind} | " + " | ".join(cells) + " |")
    md += ["<!--next-->", "### Ranking per criterion", "",
           "Each criterion ranks the controllers on its own (lower is better; `=` marks values within 2 %), over the "
           "same runs for every controller (all scenarios, estimators and turbulence levels of the aircraft). A "
           "winner is named only where one controller is at least as good on every criterion.", ""]  # fmt: skip
    tables = {a: criteria_table(records, a, ctrls) for a in cfg.aircraft}
    ranks = {a: rankings(tables[a]) for a in cfg.aircraft}
    md += ["| criterion | group | " + " | ".join(cfg.aircraft) + " |", "|" + "|".join(["---"] * (2 + len(cfg.aircraft)))
           + "|"]  # fmt: skip
    for c in CRITERIA:
        cells = []
        for a in cfg.aircraft:
            row = tables[a][c.key]
            cells.append(" < ".join(" = ".join(f"{k} {_f(row[k])}" for k in grp) for grp in ranks[a][c.key]))
        md.append(f"| {c.label} [{c.unit}] | {c.group} | " + " | ".join(cells) + " |")
    md.append("")
    for a in cfg.aircraft:
        md += [f"**{a}**: {tradeoff_sentence(tables[a], ranks[a])}", ""]
    for a in cfg.aircraft:
        fig = f"figures/{slug(a)}_radar.png"
        plot_radar(tables[a], a, out / fig)
        md.append(f"![{a} criteria radar]({fig})")
    md += ["<!--/row-->", ""]
    return md + [""]


def write_report(records: list[dict[str, Any]], cfg: CompareConfig, out_dir: str | Path, elapsed: float,
                 gym_controllers: tuple[str, ...] = ()) -> Path:  # fmt: skip
    """Write ``report.md``, ``report.html`` and ``results.json``; returns the Markdown path.

    ``gym_controllers`` (names of :data:`fwctl.gym.controllers.GYM_CONTROLLERS`) adds the fixed-wing-gym
    section (:func:`fwctl.reports.gym.gym_section`: flies them, writes ``gym.json`` and ``figures/gym.png``).
    """
    from fwctl.reports.compare_seeds import case_records

    out = Path(out_dir)
    (out / "results.json").write_text(json.dumps({"config": cfg.__dict__, "runs": records}, indent=1))
    n_div = sum(r["diverged"] for r in records)
    runs, records = records, case_records(records)  # the report: one record per case (medians, majority)
    md = [
        "# fwctl controller comparison",
        "",
        f"{len(runs)} runs ({len(records)} cases): aircraft {', '.join(cfg.aircraft)}; controllers "
        f"{', '.join(cfg.controllers)}; estimators {', '.join(cfg.estimators)}; turbulence "
        f"{', '.join(cfg.turbulence)} (gust-rejection: moderate); seeds {cfg.seed}-{cfg.seed + cfg.seeds - 1} "
        f"in turbulence, {cfg.seed} in calm air. Wall time {elapsed:.0f} s. Diverged or failed runs: {n_div}. Every "
        "controller flies with the same envelope, the aircraft file's (bank, alpha, actuator limits).",
        "",
        *_summary(records, cfg, out, gym=bool(gym_controllers)),
        "## Metrics",
        "",
        "2 % settling time from the step, overshoot as a percentage of the step, RMS tracking error over the whole "
        "run, control effort = mean squared input deviation from trim normalized by each actuator's range, "
        "'on limit' = fraction of time any actuator is within 0.5 % of its span from a position limit (pos) or "
        "of its rate limit (rate), measured on the actuators (the same code for every controller), peak bank, "
        "controller compute time per step (median, wall clock, this machine). Every number is in `results.json`.",
        "",
        _harness_line(cfg),
        "",
    ]
    for ac in cfg.aircraft:
        starts: dict[str, list[str]] = {}
        for sc, line in start_lines(records, ac).items():
            starts.setdefault(line, []).append(sc)
        md += [f"## {ac}", "", *(f"Start ({', '.join(scs)}): {line}." for line, scs in starts.items()), ""]
        for sc in cfg.scenarios:
            md += [f"### {ac}: {sc}", ""] + _table(records, ac, sc) + [""]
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
    if cfg.compute_delay and any(c in ("mpc", "mpc-cvxpy", "nmpc", "nmpc-ipopt") for c in cfg.controllers):
        delay += (" The MPC and NMPC know of it and predict from the state one sample ahead under the command "
                  "already issued (`delay_compensation`; so does the MPC of the robustness section's linear loops).")
    return (f"Harness: {delay} The EKF propagates with the commanded inputs (not the true actuator positions); "
            "its compute time per step is in `results.json` (`estimator_compute_time_*`). PID, LQR, MPC and NMPC "
            "feed back the complementary-filtered airspeed (`fwctl.design.airspeed_filter`).")


def _robustness(ac: str, cfg: CompareConfig, out: Path) -> list[str]:
    """The robustness section of one aircraft (issue 13; built in :mod:`fwctl.reports.robustness`)."""
    from fwctl.reports.robustness import robustness_section
    from fwctl.sim.scenario import StartOverride

    return robustness_section(ac, cfg.controllers, out, runs=cfg.robustness_runs, va=cfg.va, altitude=cfg.altitude,
                              gamma=cfg.gamma, compute_delay=cfg.compute_delay, linear_scenarios=cfg.linear_scenarios,
                              start=StartOverride(cfg.va, cfg.altitude, cfg.gamma))  # fmt: skip


#: Layout markers of the Markdown (HTML comments there): a row of side-by-side blocks.
_BLOCKS = {"<!--row-->": '<div class="row"><div>', "<!--next-->": "</div><div>", "<!--/row-->": "</div></div>"}
_LINK = re.compile(r"\[([^\]]+)\]\(#([^)]+)\)")


def _inline(text: str) -> str:
    """Escaped text with ``**bold**`` and ``[text](#anchor)`` links."""
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    return _LINK.sub(r'<a href="#\2">\1</a>', t)


def _cell(tag: str, text: str) -> str:
    from fwctl.reports.compare_summary import VERDICT_COLOURS

    colour = VERDICT_COLOURS.get(text.strip())
    style = f' class="v" style="background:{colour}"' if colour else ""
    return f"<{tag}{style}>{_inline(text)}</{tag}>"


def _html(md: str) -> str:
    """A small Markdown-to-HTML conversion for the report: headings with ids, tables with verdict cells coloured,
    links, lists, and the figures of a section as a gallery of thumbnails (click for the full size)."""
    body: list[str] = []
    mode = ""  # "table", "list", "gallery" or ""

    def close() -> None:
        nonlocal mode
        body.append({"table": "</table>", "list": "</ul>", "gallery": "</div>"}.get(mode, ""))
        mode = ""

    for line in md.splitlines():
        if line in _BLOCKS:
            close()
            body.append(_BLOCKS[line])
            continue
        kind = ("table" if line.startswith("|") else "list" if line.startswith("- ") else
                "gallery" if line.startswith("![") else "")  # fmt: skip
        if kind != mode:
            close()
            if kind:
                body.append({"table": "<table>", "list": "<ul>", "gallery": '<div class="gallery">'}[kind])
                mode = kind
        if kind == "table":
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            tag = "th" if body[-1] == "<table>" else "td"
            body.append("<tr>" + "".join(_cell(tag, c) for c in cells) + "</tr>")
        elif kind == "list":
            body.append(f"<li>{_inline(line[2:])}</li>")
        elif kind == "gallery":
            alt, src = line[2:].split("](")
            src = html.escape(src.rstrip(")"))
            body.append(f'<a href="{src}"><img alt="{html.escape(alt)}" title="{html.escape(alt)}" src="{src}"></a>')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            text = line.lstrip("# ")
            body.append(f'<h{level} id="{_hid(text)}">{html.escape(text)}</h{level}>')
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    close()
    style = ("body{font-family:sans-serif;max-width:1400px;margin:auto;padding:0 12px}"
             "table{border-collapse:collapse;font-size:12px;margin:6px 0}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;white-space:nowrap}th{background:#eee}"
             "td.v{text-align:center}"
             ".gallery img{width:440px;margin:2px;border:1px solid #ddd}"
             ".row{display:flex;flex-wrap:wrap;gap:28px;align-items:flex-start}.row h3{margin-top:0}"
             "h2{border-bottom:2px solid #888;margin-top:28px}a{color:#1a5fb4}")  # fmt: skip
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>fwctl comparison</title><style>{style}"
            f"</style></head><body>{''.join(body)}</body></html>")
