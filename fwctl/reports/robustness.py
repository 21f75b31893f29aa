"""The robustness section of the comparison report, and a standalone robustness report: rendering of
:class:`fwctl.studies.robustness.RobustnessStudy` (figures from :mod:`fwctl.plotting.robustness` and
:mod:`fwctl.plotting.analysis`).

* :func:`robustness_table`: the perturbed-set summary as a Markdown table;
* :func:`robustness_section`: the section the comparison report adds per aircraft (nominal margins table, one Bode
  and one Nyquist figure per controller, the perturbed-set summary, the linear prediction beside the flight);
* :func:`linear_vs_flown_lines`: the linear prediction beside the flight, per design and scenario;
* :func:`write_robustness_report`: a standalone report of one aircraft.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path

from fwctl.plotting.analysis import plot_bode, plot_nyquist
from fwctl.plotting.figure import save_figure
from fwctl.plotting.robustness import plot_linear_vs_nonlinear, plot_robustness
from fwctl.sim.runs import slug
from fwctl.studies.robustness import ANALYZABLE, PerturbedMargins, RobustnessStudy, robustness_study

__all__ = ["linear_vs_flown_lines", "robustness_section", "robustness_table", "write_robustness_report"]


def _g(v: float, fmt: str = ".3g") -> str:
    return "inf" if math.isinf(v) else ("-" if math.isnan(v) else format(v, fmt))


_NON_AERO = ("mass", "inertia_Sx", "inertia_Sy", "inertia_Sz", "cg_mac_shift")


def robustness_table(result: PerturbedMargins) -> list[str]:
    """Markdown table of :func:`~fwctl.studies.robustness.perturbed_margins`: per controller and metric, nominal /
    worst / 5-50-95 %."""
    per = result.perturbed
    what = [w for w, on in (("every aerodynamic derivative", any(k not in _NON_AERO for k in per)),
                            ("the mass", "mass" in per), ("the inertia (mass distribution)", "inertia_Sx" in per))
            if on]  # fmt: skip
    sp = 100 * result.spread
    cg = f", the CG within +-{sp / 2:.1f} % of the MAC" if "cg_mac_shift" in per else ""
    lines = [
        f"{result.runs} perturbed aircraft ({', '.join(what) or 'nothing'} within +-{sp:.0f} %{cg}, seed "
        f"{result.seed}, the Monte-Carlo campaign's draws), designs made on the nominal aircraft.",
        "",
        "| controller | metric | nominal | worst | 5 % | median | 95 % |",
        "|---|---|---|---|---|---|---|",
    ]
    for c, r in result.controllers.items():
        for k, s in r.summary.items():
            lines.append(f"| {c} | {k} | {_g(s.nominal)} | {_g(s.worst)} | {_g(s.p05)} | {_g(s.median)} | "
                         f"{_g(s.p95)} |")  # fmt: skip
        lines.append(f"| {c} | stable / meets every requirement | - | {_g(r.stable_fraction, '.0%')} / "
                     f"{_g(r.requirements_fraction, '.0%')} of the draws (trim failures {r.trim_failures}) "
                     "| | | |")  # fmt: skip
    return lines


def robustness_section(study: RobustnessStudy, out_dir: str | Path) -> list[str]:
    """Markdown lines of the comparison report's robustness section for one aircraft (figures and
    ``robustness_<aircraft>.json`` written).

    Parameters
    ----------
    study : RobustnessStudy
        :func:`fwctl.studies.robustness.robustness_study`'s result.
    out_dir : str or Path
        Report directory (figures into ``figures/``, the perturbed set's numbers into
        ``robustness_<aircraft>.json``).

    Returns
    -------
    list of str
        The lines; the linear prediction beside the flight has figures for the first of its scenarios.
    """
    out = Path(out_dir)
    name, cond = study.aircraft_name, study.condition
    md = [f"### robustness ({name})", "",
          f"Linear analysis at the design trim (Va {cond['Va']:g} m/s, h {cond['altitude']:g} m), each loop broken at "
          "an actuator input with the others closed ("
          + ("`fwctl analyze --compute-delay`: one controller sample of computation delay, as the runs fly"
             if study.compute_delay else "`fwctl analyze`")
          + "); requirements (those of `fwctl analyze`): upper and lower gain margins of 6 dB and a 45 deg phase "
          "margin at every actuator input and every cascade point (MIL-F-9490D), Ms <= 2, and every closed-loop "
          "pole inside the bandwidth damped at zeta >= 0.35.", "",
          "| controller | input | GM [dB] | PM [deg] | delay margin [s] | crossover [rad/s] | disk GM [dB] | "
          "disk PM [deg] |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for c, an in study.analyses.items():
        for lr in an.loops:
            m = lr.margins
            md.append(f"| {c} | {lr.break_point} | {_g(m.gain_margin_db)} | {_g(m.phase_margin_deg)} | "
                      f"{_g(m.delay_margin_s)} | {_g(m.crossover_rad_s)} | {_g(lr.disk.gain_db)} | "
                      f"{_g(lr.disk.phase_deg)} |")  # fmt: skip
    md += [""]
    for c, an in study.analyses.items():
        fails = ", ".join(f"{r.name} {r.value:.3g} (limit {r.limit:g})" for r in an.failed()) or "none"
        md.append(f"- {c}: simultaneous disk margin +-{_g(an.simultaneous.gain_db)} dB / "
                  f"+-{_g(an.simultaneous.phase_deg)} deg, Ms {an.Ms:.2f}, Mt {an.Mt:.2f}; requirements missed: "
                  f"{fails}.")  # fmt: skip
    if study.skipped:
        md.append(f"- not analysed (no linear model): {', '.join(study.skipped)}.")
    for c, why in study.failed.items():
        md.append(f"- not analysed (its factory could not build it): {c}: {why}")
    md.append("")
    for c, an in study.analyses.items():
        stem = f"robustness_{slug(study.aircraft)}_{slug(c)}"
        save_figure(plot_bode(an), out / "figures" / f"{stem}_bode.png")
        save_figure(plot_nyquist(an), out / "figures" / f"{stem}_nyquist.png")
        md += [f"![{name} {c} Bode](figures/{stem}_bode.png)", f"![{name} {c} Nyquist](figures/{stem}_nyquist.png)"]
    md.append("")
    if study.perturbed is not None:
        res = study.perturbed
        (out / f"robustness_{slug(study.aircraft)}.json").write_text(json.dumps(res.to_json(), indent=1))
        fig = f"figures/robustness_{slug(study.aircraft)}_perturbed.png"
        save_figure(plot_robustness(res), out / fig)
        md += robustness_table(res) + ["", f"![{name} perturbed margins]({fig})", ""]
    if study.linear:
        first = next(iter(study.linear))[1]
        md += [f"#### linear prediction beside the nonlinear flight ({name})", ""]
        md += linear_vs_flown_lines(study, out, figures=(first,))
    return md


def linear_vs_flown_lines(study: RobustnessStudy, out_dir: str | Path, *,
                          figures: Sequence[str] | None = None) -> list[str]:  # fmt: skip
    """Markdown lines: the linear closed loop's prediction beside the nonlinear flight, per design and scenario.

    Parameters
    ----------
    study : RobustnessStudy
        The study (its ``linear`` results).
    out_dir : str or Path
        Report directory (figures into ``figures/``).
    figures : sequence of str, optional
        Scenarios (as given to the study) that also get a figure per design (default: all).
    """
    out = Path(out_dir)
    md = ["The linear closed loop (the loop model `fwctl analyze` uses"
          + (", with the runs' computation delay" if study.compute_delay else "")
          + ") driven by the scenario's reference, against the nonlinear 6-DOF flight of the same design in calm "
          "air; the difference is linear minus nonlinear at the controller's samples. Where it is large, the linear "
          "analysis no longer describes the flight (saturations, error clips, the bank limit, the altitude state "
          "machine, large-angle kinematics).", "",
          "| controller | scenario | channel | step | RMS difference | max difference |",
          "|---|---|---|---|---|---|"]  # fmt: skip
    figs = []
    units = {"altitude": ("m", 1.0), "course": ("deg", 180 / math.pi), "airspeed": ("m/s", 1.0)}
    name = study.aircraft_name
    for (c, sc), r in study.linear.items():
        for ch, v in r.channels.items():
            if v.step is None:
                continue
            u, k = units[ch]
            md.append(f"| {c} | {r.scenario} | {ch} | {_g(v.step * k)} {u} | {_g(v.rms_difference * k)} "
                      f"{u} | {_g(v.max_difference * k)} {u} |")  # fmt: skip
        if figures is None or sc in figures:
            fig = f"figures/linear_vs_nonlinear_{slug(name)}_{slug(c)}_{slug(sc)}.png"
            save_figure(plot_linear_vs_nonlinear(r), out / fig)
            figs.append(f"![{name} {c} {sc}: linear prediction and flight]({fig})")
    return md + [""] + figs + [""]


def write_robustness_report(
    aircraft: str,
    out_dir: str | Path,
    *,
    runs: int = 50,
    seed: int = 0,
    controllers: Sequence[str] = ANALYZABLE,
    scenarios: Sequence[str] = ("altitude-step", "course-step", "airspeed-step"),
) -> Path:
    """A standalone robustness report: the comparison's section, plus the linear prediction beside the flight.

    Parameters
    ----------
    aircraft : str
        Aircraft name or path.
    out_dir : str or Path
        Output folder (``report.md``, ``robustness_<aircraft>.json``, ``figures/``).
    runs : int
        Perturbed aircraft.
    seed : int
        Their draw's seed.
    controllers : sequence of str
        Designs (among :data:`~fwctl.studies.robustness.ANALYZABLE`).
    scenarios : sequence of str
        Scenarios (names or files) flown for the linear-versus-nonlinear comparison, in calm air.

    Returns
    -------
    Path
        ``report.md``.
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    study = robustness_study(aircraft, controllers, runs=runs, seed=seed, linear_scenarios=scenarios)
    md = [f"# Robustness of the designs: {aircraft}", ""]
    md += robustness_section(dataclasses.replace(study, linear={}), out)
    md += ["### linear prediction beside the nonlinear flight", ""]
    md += linear_vs_flown_lines(study, out)
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
