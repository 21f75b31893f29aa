"""Monte-Carlo campaigns: every run draws a gust seed and a perturbed aircraft (recorded with the run) and flies
every listed controller on that same draw; executed on Dask (:mod:`fwctl.studies.campaign`).

The perturbation model (aero, mass, inertia, CG) is :mod:`fwctl.model.perturb`'s. The controllers are designed on
the *nominal* aircraft (they do not know the perturbation); the run starts from the perturbed aircraft's own trim
at the nominal airspeed and altitude, so every controller starts from the same equilibrium of the true plant.
The summary is rendered by :func:`fwctl.reports.montecarlo.write_montecarlo_report`.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwctl.model.params import Aircraft, load_aircraft
from fwctl.model.perturb import PERTURBED_GROUPS, aero_fields, check_groups, perturbation, perturbed_aircraft
from fwctl.model.trim import trim
from fwctl.sim.runner import start_condition
from fwctl.sim.scenario import DEFAULT_SEED, NO_OVERRIDE, ReferenceAfterEndWarning, StartOverride, load_scenario
from fwctl.studies.campaign import run_campaign
from fwctl.studies.campaign_run import RunSpec, draw_specs
from fwctl.studies.campaign_store import load_results, summarize

__all__ = [
    "MonteCarloCampaign",
    "MonteCarloSummary",
    "add_verdict_counts",
    "model_cache_clear",
    "montecarlo_task",
    "run_montecarlo",
]


@dataclass(frozen=True)
class MonteCarloCampaign:
    """What a campaign flew and how this call ran it.

    Attributes
    ----------
    aircraft, scenario : str
        Aircraft and scenario (names or files).
    controllers : tuple of str
        The controllers flown on every draw.
    runs, seed : int
        Number of draws and the campaign seed.
    spread : float
        Relative perturbation half-width [-].
    perturbed : tuple of str
        Perturbation groups (:data:`fwctl.model.perturb.PERTURBED_GROUPS`).
    wind : str or None
        Turbulence level (None: the scenario's).
    estimator : str
        ``truth`` or ``ekf``.
    scheduler : str
        ``local`` or the scheduler's address.
    n_run_now, n_skipped : int
        Runs flown by this call, and runs found already recorded.
    duration_s : float
        Wall time of this call [s].
    start : dict
        Start condition of the nominal aircraft (:func:`fwctl.sim.runner.start_condition`).
    """

    aircraft: str
    scenario: str
    controllers: tuple[str, ...]
    runs: int
    seed: int
    spread: float
    perturbed: tuple[str, ...]
    wind: str | None
    estimator: str
    scheduler: str
    n_run_now: int
    n_skipped: int
    duration_s: float
    start: Mapping[str, Any]

    def to_json(self) -> dict[str, Any]:
        """The ``campaign`` entry of ``summary.json``."""
        d = dataclasses.asdict(self)
        d.update(controllers=list(self.controllers), perturbed=list(self.perturbed), start=dict(self.start))
        return d


@dataclass(frozen=True)
class MonteCarloSummary:
    """The result of :func:`run_montecarlo`: the campaign's records aggregated per controller.

    Attributes
    ----------
    n_records, n_ok, n_error : int
        Records in the campaign's file, and how many of them are results and errors.
    groups : dict
        Per controller: :func:`fwctl.studies.campaign_store.summarize`'s group (runs, divergence rate, metric
        statistics) with its ``verdicts`` counts (:func:`add_verdict_counts`).
    campaign : MonteCarloCampaign
        What was flown.
    """

    n_records: int
    n_ok: int
    n_error: int
    groups: Mapping[str, Mapping[str, Any]]
    campaign: MonteCarloCampaign

    def to_json(self) -> dict[str, Any]:
        """The ``summary.json`` document (NaN statistics stay NaN, as ``json.dumps`` writes them)."""
        groups = {k: dict(v) for k, v in self.groups.items()}
        return {"n_records": self.n_records, "n_ok": self.n_ok, "n_error": self.n_error, "groups": groups,
                "campaign": self.campaign.to_json()}  # fmt: skip


@functools.lru_cache(maxsize=8)
def _nominal(aircraft: str) -> Aircraft:
    return load_aircraft(aircraft)


def montecarlo_task(
    spec: RunSpec,
    *,
    aircraft: str,
    scenario: str,
    controllers: tuple[str, ...],
    wind: str | None,
    estimator: str = "truth",
    start: StartOverride = NO_OVERRIDE,
    save_dir: str | None = None,
    scheduled: bool = False,
) -> dict[str, Any]:
    """One campaign run: fly every controller on this run's perturbed aircraft and gust seed.

    Parameters
    ----------
    spec : RunSpec
        The draw (gust seed and perturbation factors).
    aircraft : str
        Aircraft name or file.
    scenario : str
        Standard scenario name or scenario file path.
    controllers : tuple of str
        Controller names or ``module:Factory`` references (imported on the worker).
    wind : str or None
        Turbulence level (None: the scenario's).
    estimator : str
        ``truth`` or ``ekf``.
    start : StartOverride
        Start-condition values (None fields: the scenario's, then the aircraft's cruise condition).
    save_dir : str, optional
        Campaign folder: each run is saved as ``runs/<run_id>_<controller>.npz`` there, named by ``run_file``.
    scheduled : bool
        Fly the scheduled designs (``scheduled`` of :func:`fwctl.design.registry.make_controller`).

    Returns
    -------
    dict
        ``{"controllers": {name: {metric: value, ..., "diverged": bool, "reason": str, "run_file": str}}}``.
    """
    from fwctl.design.registry import make_controller
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.metrics import compute_metrics
    from fwctl.sim.verdict import judge

    nominal = _nominal(aircraft)
    true_ac = perturbed_aircraft(nominal, spec.params)
    sc_nom = load_scenario(scenario, nominal, wind=wind, seed=spec.seed, start=start)
    tp0 = sc_nom.trim
    tp_true = trim(
        model_for(true_ac), tp0.Va, gamma=tp0.gamma, altitude=tp0.altitude, wind=tp0.wind, course=tp0.course
    )  # the perturbed aircraft's equilibrium in the scenario's air; one compile per run
    sc = dataclasses.replace(sc_nom, aircraft=true_ac, trim=tp_true)
    out: dict[str, Any] = {}
    for name in controllers:
        ctrl = make_controller(name, nominal, sc_nom.trim, model=model_for(nominal),
                               **({"scheduled": True} if scheduled else {}))  # fmt: skip
        est = sens = None
        if estimator == "ekf":
            from fwctl.sim.estimator import make_estimator

            est, sens = make_estimator(nominal, sc)  # the filter believes the nominal aircraft
        tr = run(sc, ctrl, estimator=est, sensors=sens)
        m = compute_metrics(tr)
        v = judge(tr)
        flat: dict[str, Any] = {"diverged": tr.diverged, "reason": tr.reason, "verdict": v.verdict,
                                "verdict_detail": v.detail}  # fmt: skip
        for ch in ("altitude", "course", "airspeed"):
            for k, v in m[ch].items():
                flat[f"{ch}_{k}"] = v
        for k in ("control_effort", "saturation_fraction", "compute_time_median_s", "compute_time_p99_s"):
            flat[k] = m[k]
        flat["saturation_rate_fraction"] = m["saturation"]["total"]["rate"]
        flat.update(m["envelope"])
        if save_dir is not None:
            from fwctl.sim.runs import save_run, slug

            rel = f"runs/{spec.run_id}_{slug(name)}.npz"
            save_run(Path(save_dir) / rel, tr, run_id=spec.run_id, seed=spec.seed, params=spec.params,
                     estimator=estimator, wind=wind, metrics=flat)  # fmt: skip
            flat["run_file"] = rel
        out[name] = flat
    model_cache_clear(true_ac)
    return {"controllers": out}


def model_cache_clear(ac: Aircraft) -> None:
    """Drop a perturbed aircraft's compiled model (one per run) from the harness cache."""
    from fwctl.sim.harness import forget_model

    forget_model(ac)


def run_montecarlo(
    aircraft: str,
    controllers: tuple[str, ...],
    scenario: str,
    runs: int,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    n_workers: int = 2,
    wind: str | None = None,
    seed: int = DEFAULT_SEED,
    spread: float = 0.10,
    estimator: str = "truth",
    progress: bool = True,
    start: StartOverride = NO_OVERRIDE,
    save_runs: bool = True,
    perturb: Sequence[str] = PERTURBED_GROUPS,
    scheduled: bool = False,
) -> MonteCarloSummary:
    """Run (or resume) a campaign; returns its summary (:func:`fwctl.reports.montecarlo.write_montecarlo_report`
    writes ``summary.json``, ``report.md`` and the histograms from it).

    Each run's time series are saved in ``out_dir/runs`` (``save_runs``) and named in ``results.jsonl``
    (``run_file`` of each controller's result); the start condition of the nominal aircraft is in the
    summary's ``campaign.start``, what was perturbed in ``campaign.perturbed`` (``perturb``: groups among
    :data:`PERTURBED_GROUPS`). ``scheduled``: fly the scheduled designs.
    """
    ac = load_aircraft(aircraft)
    specs = draw_specs(runs, seed, perturbation(spread, aero_fields(ac), perturb))
    with warnings.catch_warnings():  # a 1 s check of the file and the start, not a flight: its late steps are fine
        warnings.simplefilter("ignore", ReferenceAfterEndWarning)
        sc0 = load_scenario(scenario, ac, wind=wind, seed=seed, duration=1.0, start=start)  # fail fast, and the start
    save_dir = str(Path(out_dir).resolve()) if save_runs else None
    task = functools.partial(montecarlo_task, aircraft=aircraft, scenario=scenario, controllers=tuple(controllers),
                             wind=wind, estimator=estimator, start=start, save_dir=save_dir,
                             **({"scheduled": True} if scheduled else {}))  # fmt: skip
    cs = run_campaign(specs, task, out_dir, scheduler=scheduler, n_workers=n_workers, progress=progress, retries=0)
    results = load_results(out_dir)
    summary = add_verdict_counts(summarize(results), results)
    campaign = MonteCarloCampaign(aircraft=aircraft, scenario=scenario, controllers=tuple(controllers), runs=runs,
                                  seed=seed, spread=spread, perturbed=check_groups(perturb), wind=wind,
                                  estimator=estimator, scheduler=cs.scheduler, n_run_now=cs.n_run,
                                  n_skipped=cs.n_skipped, duration_s=cs.duration_s,
                                  start=start_condition(sc0))  # fmt: skip
    return MonteCarloSummary(
        n_records=summary["n_records"],
        n_ok=summary["n_ok"],
        n_error=summary["n_error"],
        groups=summary["groups"],
        campaign=campaign,
    )


def add_verdict_counts(summary: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    """Add ``verdicts`` (``{verdict: count}``, every verdict of :data:`fwctl.sim.verdict.VERDICTS`) and
    ``verdict`` (the majority with its count, :func:`fwctl.sim.verdict.tally`, as in the comparison) to each group."""
    from fwctl.sim.verdict import VERDICTS, tally

    for name, g in summary["groups"].items():
        counts = dict.fromkeys(VERDICTS, 0)
        for r in results:
            row = r["result"]["controllers"].get(name) if r.get("status") == "ok" else None
            if row is not None:
                v = row.get("verdict") or ("diverged" if row.get("diverged") else None)
                if v in counts:
                    counts[v] += 1
        g["verdicts"] = counts
        if sum(counts.values()):
            g["verdict"] = tally(v for v, n in counts.items() for _ in range(n)).to_json()
    return summary
