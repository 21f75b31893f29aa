"""The controller comparison's report: ``report.md``, ``report.html`` and ``results.json`` from the records of
:func:`fwctl.studies.compare.run_comparison` (a :class:`~fwctl.studies.compare.Comparison`; it flies the runs and
renders the runs' figures)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fwctl.reports.compare_summary import VERDICT_COLOURS, tradeoff_sentence, write_radar
from fwctl.reports.design_changes import DESIGN_CHANGES_HEADING, design_changes_section
from fwctl.reports.envelope import ENVELOPE_HEADING, envelope_section
from fwctl.reports.html import heading_id, markdown_to_html
from fwctl.reports.robustness import robustness_section
from fwctl.sim.runs import slug
from fwctl.studies.compare import CompareConfig, Comparison, scenario_label, scenario_turbulence
from fwctl.studies.ranking import CRITERIA, criteria_table, rankings
from fwctl.studies.robustness import RobustnessStudy

__all__ = ["start_lines", "write_report"]


def start_lines(records: Sequence[dict[str, Any]], ac: str) -> dict[str, str]:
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
    lo, hi = (_f(r[0], scale, digits), _f(r[1], scale, digits)) if isinstance(r, list) else ("", "")
    return cell + (f" ({lo}-{hi})" if lo != hi else "")


def _settle_cell(m: dict[str, Any], rng: dict[str, Any] | None = None) -> str:
    return " / ".join(_fr(m, rng or {}, (ch, "settling_time")) if m[ch]["overshoot"] is not None else "-"
                      for ch in ("altitude", "course", "airspeed"))  # fmt: skip


def _table(records: list[dict[str, Any]], ac: str, sc: str) -> list[str]:
    head = (
        "| controller | estimator | turbulence | verdict | settle alt / crs / spd [s] | overshoot alt / crs [%] "
        "| RMS alt [m] / crs [deg] / spd [m/s] | on limit pos / rate [%] | peak bank [deg] | step [us] |"
    )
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


def _anchor(*parts: str) -> str:
    if parts and parts[0] == "robustness":
        return heading_id(f"robustness ({parts[1]})")
    return heading_id(": ".join(parts))


def _summary(records: list[dict[str, Any]], cfg: CompareConfig, out: Path, gym: bool = False,
             envelope: bool = False) -> list[str]:  # fmt: skip
    """The report's opening: verdict matrix, per-criterion ranking, winner or trade-off, radar charts, contents."""
    ctrls = tuple(cfg.controllers)
    label = {sc: scenario_label(sc) for sc in cfg.scenarios}
    toc = ["Contents:", ""]
    for a in cfg.aircraft:
        toc.append(
            f"- [{a}](#{_anchor(a)}): "
            + ", ".join(f"[{label[sc]}](#{_anchor(a, label[sc])})" for sc in cfg.scenarios)
            + f", [robustness](#{_anchor('robustness', a)})"
            + f", [what the designs moved](#{heading_id(f'{a}: {DESIGN_CHANGES_HEADING}')})"
            + (f", [across the envelope](#{heading_id(f'{a}: {ENVELOPE_HEADING}')})" if envelope else "")
        )
    if gym:
        from fwctl.reports.gym import GYM_HEADING

        toc.append(f"- [fixed-wing-gym on the X8](#{heading_id(GYM_HEADING)})")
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
        md.append(f"| [{label.get(sc, sc)}](#{_anchor(cfg.aircraft[0], label.get(sc, sc))}) | {est} | {wind} | "
                  + " | ".join(cells) + " |")  # fmt: skip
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
        write_radar(tables[a], a, out / fig)
        md.append(f"![{a} criteria radar]({fig})")
    md += ["<!--/row-->", ""]
    return md + [""]


def _actuator_words(aircraft: Sequence[str]) -> str:
    """``aerosonde: second-order surface servos (...); cessna172: ...``: what every controller's commands go
    through on each aircraft (:func:`fwctl.design.analysis.report.actuator_model`)."""
    from fwctl.design.analysis.report import actuator_model
    from fwctl.model.params import load_aircraft

    words = {a: actuator_model(load_aircraft(a)) for a in aircraft}
    return "; ".join(f"{a}: {w if w != 'none' else 'no servo dynamics, its rate and position limits'}"
                     for a, w in words.items())  # fmt: skip


def write_report(comparison: Comparison, robustness: Mapping[str, RobustnessStudy], out_dir: str | Path,
                 gym_controllers: tuple[str, ...] = (), missions: Any = None,
                 envelope: bool = True) -> Path:  # fmt: skip
    """Write ``report.md``, ``report.html`` and ``results.json`` of a comparison; returns the Markdown path.

    ``robustness`` holds the robustness study of every aircraft (:func:`fwctl.studies.compare.robustness_studies`),
    rendered by :func:`fwctl.reports.robustness.robustness_section`.

    ``gym_controllers`` (names of :data:`fwctl.gym.controllers.GYM_CONTROLLERS`) adds the fixed-wing-gym
    section (:func:`fwctl.reports.gym.gym_section`: flies them, writes ``gym.json`` and ``figures/gym.png``).

    Per aircraft, :func:`fwctl.reports.design_changes.design_changes_section` sets each shipped design beside its
    textbook starting point (linear analyses only); with ``envelope`` (default),
    :func:`fwctl.reports.envelope.envelope_section` sets each scheduled design beside its fixed cruise design over
    the aircraft file's design grid and its midpoints (linear analyses only), showing where the fixed design fails.

    ``missions`` (a :class:`fwctl.studies.missions.MissionStudy`) adds the missions section
    (:func:`fwctl.reports.missions.missions_section`) and writes ``missions.json``.
    """
    from fwctl.model.params import load_aircraft
    from fwctl.studies.seeds import case_records

    records, cfg, elapsed = list(comparison.records), comparison.config, comparison.elapsed_s
    label = {sc: scenario_label(sc) for sc in cfg.scenarios}
    out = Path(out_dir)
    (out / "results.json").write_text(json.dumps(comparison.to_json(), indent=1))
    n_div = sum(r["diverged"] for r in records)
    runs, records = records, case_records(records)  # the report: one record per case (medians, majority)
    md = [
        "# fwctl controller comparison",
        "",
        f"{len(runs)} runs ({len(records)} cases): aircraft {', '.join(cfg.aircraft)}; controllers "
        f"{', '.join(cfg.controllers)}; estimators {', '.join(cfg.estimators)}; turbulence "
        f"{', '.join(cfg.turbulence)} (a scenario that states its own, as gust-rejection's moderate, in that one); "
        f"{_seeds_words(cfg)}. Wall time "
        f"{elapsed:.0f} s. Diverged or failed runs: {n_div}. Every "
        "controller flies with the same envelope, the aircraft file's (bank, alpha, actuator limits), and through "
        f"the same actuators, the aircraft file's ({_actuator_words(cfg.aircraft)}).",
        "",
        *_summary(records, cfg, out, gym=bool(gym_controllers), envelope=envelope),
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
            starts.setdefault(line, []).append(label.get(sc, sc))
        md += [f"## {ac}", "", *(f"Start ({', '.join(scs)}): {line}." for line, scs in starts.items()), ""]
        for sc in cfg.scenarios:
            md += [f"### {ac}: {label[sc]}", ""] + _table(records, ac, sc) + [""]
            for est in cfg.estimators:
                for wind in scenario_turbulence(sc, cfg.turbulence):
                    fig = f"figures/{slug(ac)}_{slug(sc)}_{est}_{wind}.png"
                    if (out / fig).exists():
                        md.append(f"![{ac} {sc} {est} {wind}]({fig})")
            md.append("")
        md += robustness_section(robustness[ac], out)
        md += design_changes_section([load_aircraft(ac)], cfg.controllers, compute_delay=cfg.compute_delay,
                                     heading=f"{ac}: {DESIGN_CHANGES_HEADING}") + [""]  # fmt: skip
        if envelope:
            md += envelope_section([load_aircraft(ac)], cfg.controllers, compute_delay=cfg.compute_delay,
                                   heading=f"{ac}: {ENVELOPE_HEADING}") + [""]  # fmt: skip
    if gym_controllers:
        from fwctl.reports.gym import gym_section

        md += gym_section(out, gym_controllers)
    if missions is not None:
        from fwctl.reports.missions import missions_section

        (out / "missions.json").write_text(json.dumps(missions.to_json(), indent=1))
        md += missions_section(missions)
    text = "\n".join(md)
    path = out / "report.md"
    path.write_text(text)
    (out / "report.html").write_text(markdown_to_html(text, "fwctl comparison", VERDICT_COLOURS))
    return path


def _seeds_words(cfg: CompareConfig) -> str:
    if cfg.seeds == 1:
        return f"seed {cfg.seed}"
    return f"seeds {cfg.seed}-{cfg.seed + cfg.seeds - 1} in turbulence, {cfg.seed} in calm air"


def _harness_line(cfg: CompareConfig) -> str:
    """How the harness flew the runs (computation delay, what the EKF is fed, the airspeed feedback)."""
    from fwctl.design.registry import DEFAULT_DT

    delay = (
        (
            "Computation delay: on; each command acts one controller sample after the observation it was "
            "computed from ("
            + ", ".join(f"{c} {1e3 * DEFAULT_DT[c]:g} ms" for c in cfg.controllers if c in DEFAULT_DT)
            + ")."
        )
        if cfg.compute_delay
        else "Computation delay: off (commands act at the instant of their observation)."
    )
    if cfg.compute_delay and any(c in ("mpc", "mpc-cvxpy", "nmpc", "nmpc-ipopt") for c in cfg.controllers):
        delay += (
            " The MPC and NMPC know of it and predict from the state one sample ahead under the command "
            "already issued (`delay_compensation`; so does the MPC of the robustness section's linear loops)."
        )
    return (
        f"Harness: {delay} The EKF propagates with the commanded inputs (not the true actuator positions); "
        "its compute time per step is in `results.json` (`estimator_compute_time_*`). PID, LQR, MPC and NMPC "
        "feed back the complementary-filtered airspeed (`fwctl.design.airspeed_filter`)."
    )
