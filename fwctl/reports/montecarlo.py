"""The report of a Monte-Carlo campaign (:func:`fwctl.studies.montecarlo.run_montecarlo`'s summary): ``summary.json``,
``report.md`` and a histogram per metric and controller."""

from __future__ import annotations

import json
from pathlib import Path

from fwctl.plotting.figure import save_figure
from fwctl.plotting.montecarlo import plot_metric_histogram
from fwctl.studies.campaign_store import load_results
from fwctl.studies.montecarlo import MonteCarloSummary

__all__ = ["write_montecarlo_report"]


_HIST = ("altitude_rms_error", "course_rms_error", "airspeed_rms_error", "control_effort")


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
          f"perturbs every aerodynamic derivative and the mass by up to +-{100 * c.spread:.0f} % and draws its "
          f"own gust seed (turbulence: {c.wind or 'scenario default'}, estimator {c.estimator}); "
          f"scheduler {c.scheduler}.", "",
          "Verdicts of the runs (counts):", "",
          "| controller | runs | " + " | ".join(VERDICTS) + " |", "|" + "|".join(["---"] * (2 + len(VERDICTS))) + "|",
          *(f"| {name} | {g['n_runs']} | " + " | ".join(str(g.get("verdicts", {}).get(v, "-")) for v in VERDICTS)
            + " |" for name, g in summary.groups.items()), "",
          "| controller | runs | divergence rate | metric | mean | p95 | std |",
          "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, g in summary.groups.items():
        for metric in _HIST:
            st = g["metrics"].get(metric)
            if st is None:
                continue
            md.append(f"| {name} | {g['n_runs']} | {g['divergence_rate']:.3f} | {metric} | {st['mean']:.4g} | "
                      f"{st['p95']:.4g} | {st['std']:.4g} |")  # fmt: skip
    md.append("")
    (out / "figures").mkdir(exist_ok=True)
    for metric in _HIST:
        fig = plot_metric_histogram(results, list(summary.groups), metric)
        save_figure(fig, out / "figures" / f"hist_{metric}.png", dpi=80)
        md.append(f"![{metric}](figures/hist_{metric}.png)")
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
