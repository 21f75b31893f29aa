"""The report of a Monte-Carlo campaign (:func:`fwctl.studies.montecarlo.run_montecarlo`'s summary): ``summary.json``,
``report.md`` and a histogram per metric and controller."""

from __future__ import annotations

import json
import math
from pathlib import Path

from fwctl.plotting.figure import save_figure
from fwctl.plotting.montecarlo import plot_metric_histogram
from fwctl.studies.campaign_store import load_results
from fwctl.studies.montecarlo import MonteCarloSummary

__all__ = ["perturbation_words", "write_montecarlo_report"]


_HIST = ("altitude_rms_error", "course_rms_error", "airspeed_rms_error", "control_effort")
#: Unit of each metric as the table shows it, and the factor from the SI / radian value in ``summary.json``.
_UNITS = {"altitude_rms_error": ("m", 1.0), "course_rms_error": ("deg", 180.0 / math.pi),
          "airspeed_rms_error": ("m/s", 1.0), "control_effort": ("-", 1.0)}  # fmt: skip
#: What each perturbation group of fwctl.model.perturb changes, in words.
_GROUP_WORDS = {"aero": "every aerodynamic derivative", "mass": "the mass",
                "inertia": "the mass distribution (its second moments Sx, Sy, Sz)", "cg": "the CG along the chord"}


def perturbation_words(perturbed: tuple[str, ...] | list[str], spread: float) -> str:
    """The sentence part saying what a campaign's runs perturb, from its ``--perturb`` groups and spread."""
    scaled = [_GROUP_WORDS[g] for g in perturbed if g != "cg"]
    parts = []
    if scaled:
        parts.append(f"{', '.join(scaled[:-1]) + ' and ' if len(scaled) > 1 else ''}{scaled[-1]} by up to "
                     f"+-{100 * spread:.0f} %")  # fmt: skip
    if "cg" in perturbed:
        parts.append(f"moves the CG by up to +-{50 * spread:.0f} % of the mean aerodynamic chord")
    return "; ".join(parts) if parts else "nothing (nominal aircraft)"


def write_montecarlo_report(out_dir: str | Path, summary: MonteCarloSummary) -> Path:
    """``summary.json``, ``report.md`` and histograms per metric and controller; returns the path of
    ``report.md``."""
    from fwctl.sim.verdict import VERDICTS

    out = Path(out_dir)
    (out / "summary.json").write_text(json.dumps(summary.to_json(), indent=1, default=float))
    results = [r for r in load_results(out) if r["status"] == "ok"]
    c = summary.campaign
    md = [f"# Monte-Carlo campaign: {c.aircraft} / {c.scenario}", "",
          f"{summary.n_records} runs recorded ({summary.n_ok} ok, {summary.n_error} errors); each run "
          f"perturbs {perturbation_words(tuple(c.perturbed), c.spread)} and draws its own gust seed "
          f"(turbulence: {c.wind or 'scenario default'}, estimator {c.estimator}); "
          f"scheduler {c.scheduler}.", "",
          "Verdicts of the runs (counts):", "",
          "| controller | runs | verdict | " + " | ".join(VERDICTS) + " |",
          "|" + "|".join(["---"] * (3 + len(VERDICTS))) + "|",
          *(f"| {name} | {g['n_runs']} | {g.get('verdict', {}).get('label', '-')} | "
            + " | ".join(str(g.get("verdicts", {}).get(v, "-")) for v in VERDICTS)
            + " |" for name, g in summary.groups.items()), "",
          "| controller | runs | divergence rate | metric | unit | mean | p95 | std |",
          "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, g in summary.groups.items():
        for metric in _HIST:
            st = g["metrics"].get(metric)
            if st is None:
                continue
            unit, k = _UNITS[metric]
            md.append(f"| {name} | {g['n_runs']} | {g['divergence_rate']:.3f} | {metric} | {unit} | "
                      f"{k * st['mean']:.4g} | {k * st['p95']:.4g} | {k * st['std']:.4g} |")  # fmt: skip
    md.append("")
    (out / "figures").mkdir(exist_ok=True)
    for metric in _HIST:
        fig = plot_metric_histogram(results, list(summary.groups), metric)
        save_figure(fig, out / "figures" / f"hist_{metric}.png", dpi=80)
        md.append(f"![{metric}](figures/hist_{metric}.png)")
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
