"""Monte-Carlo campaigns: every run draws a gust seed and a perturbed aircraft (recorded with the run) and flies
every listed controller on that same draw; executed on Dask (:mod:`fwctl.sim.campaign`), summarized with
histograms.

What is perturbed (:data:`PERTURBED_GROUPS`, each on by default; ``fwctl montecarlo --perturb``), with the
relative spread ``s`` (default 0.10):

* ``aero``: every aerodynamic derivative, times a uniform factor in [1 - s, 1 + s];
* ``mass``: the mass, times such a factor (payload at the CG: the inertia is the next group's);
* ``inertia``: the mass *distribution*: the second moments ``Sx = int x^2 dm``, ``Sy``, ``Sz`` each times such a
  factor (``Jx = Sy + Sz``, ``Jy = Sx + Sz``, ``Jz = Sx + Sy``; ``Jxz = int x z dm`` times
  ``sqrt(fx fz)``), i.e. the body stretched along each axis, so a rigid body stays one (the triangle
  inequality holds for any draw, which independent factors on Jx, Jy, Jz would break);
* ``cg``: the CG along the chord, ``cg_mac`` plus a uniform shift in [-s/2, +s/2] of the MAC (+-5 % MAC at
  the default spread), which moves the aerodynamic reference point and so the static margin (seed 001
  eqs 116-118, docs/conventions.md section 5.6).

The draws are made in that order, after the gust seed, so the aero and mass factors of a run equal those of
campaigns made before the inertia and CG groups existed.

The controllers are designed on the *nominal* aircraft (they do not know the perturbation); the run starts
from the perturbed aircraft's own trim at the nominal airspeed and altitude, so every controller starts
from the same equilibrium of the true plant.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.model.params import Aircraft, MassProperties, load_aircraft, validate
from fwctl.model.trim import trim
from fwctl.sim.campaign import RunSpec, draw_specs, run_campaign
from fwctl.sim.campaign_store import load_results, summarize
from fwctl.sim.runner import start_condition
from fwctl.sim.scenario import DEFAULT_SEED, NO_OVERRIDE, StartOverride, load_scenario

__all__ = ["PERTURBED_GROUPS", "aero_fields", "perturbation", "perturbed_aircraft", "perturbed_inertia",
           "perturbed_names", "montecarlo_task", "run_montecarlo",
           "write_montecarlo_report", "add_verdict_counts"]


def aero_fields(ac: Aircraft) -> tuple[str, ...]:
    """Aerodynamic fields perturbed: every numeric derivative (the stall-blend shape, alpha_max and the string
    options such as ``Cm_q_length`` are left alone)."""
    return tuple(f.name for f in dataclasses.fields(ac.aero) if f.name not in ("stall_M", "stall_alpha0", "alpha_max")
                 and isinstance(getattr(ac.aero, f.name), float))  # fmt: skip


#: What a draw can perturb, in the order of the draws (module docstring).
PERTURBED_GROUPS: tuple[str, ...] = ("aero", "mass", "inertia", "cg")
#: Draw keys of the inertia group: factors of the second moments Sx, Sy, Sz of the mass distribution [-].
INERTIA_KEYS: tuple[str, ...] = ("inertia_Sx", "inertia_Sy", "inertia_Sz")
#: Draw key of the CG group: the shift of ``cg_mac`` [fraction of the MAC].
CG_KEY = "cg_mac_shift"


def _check_groups(groups: Sequence[str]) -> tuple[str, ...]:
    bad = [g for g in groups if g not in PERTURBED_GROUPS]
    if bad:
        raise ValueError(f"unknown perturbation group(s) {bad}; valid: {', '.join(PERTURBED_GROUPS)}")
    return tuple(g for g in PERTURBED_GROUPS if g in groups)


def perturbed_names(fields: Sequence[str], groups: Sequence[str] = PERTURBED_GROUPS) -> list[str]:
    """The keys a draw of :func:`perturbation` holds: aero fields, ``mass``, :data:`INERTIA_KEYS`, ``cg_mac_shift``."""
    g = _check_groups(groups)
    return ((list(fields) if "aero" in g else []) + (["mass"] if "mass" in g else [])
            + (list(INERTIA_KEYS) if "inertia" in g else []) + ([CG_KEY] if "cg" in g else []))  # fmt: skip


def perturbation(spread: float = 0.10, fields: Sequence[str] = (), groups: Sequence[str] = PERTURBED_GROUPS) -> Any:
    """A ``perturb(rng) -> dict`` drawing one run's perturbation (module docstring).

    Parameters
    ----------
    spread : float
        Relative half-width ``s`` [-] of the factors (in [0, 1)); the CG shift's half-width is ``s / 2`` of the MAC.
    fields : sequence of str
        The aerodynamic fields to perturb (:func:`aero_fields`).
    groups : sequence of str
        Among :data:`PERTURBED_GROUPS`.

    Raises
    ------
    ValueError
        An unknown group or a spread outside [0, 1).
    """
    if not (isinstance(spread, int | float) and 0.0 <= spread < 1.0):
        raise ValueError(f"spread must be within [0, 1), got {spread!r}")
    names = perturbed_names(fields, groups)

    def perturb(rng: np.random.Generator) -> dict[str, float]:
        return {n: float(rng.uniform(-spread / 2, spread / 2) if n == CG_KEY else rng.uniform(1 - spread, 1 + spread))
                for n in names}  # fmt: skip

    return perturb


def perturbed_inertia(mass: MassProperties, fx: float, fy: float, fz: float) -> MassProperties:
    """The inertia of the mass distribution stretched so that its second moments ``Sx, Sy, Sz`` scale by the factors.

    ``Sx = (Jy + Jz - Jx) / 2`` etc. are the second moments of the mass about the body axes' planes; the new
    inertia is ``Jx = fy Sy + fz Sz``, ``Jy = fx Sx + fz Sz``, ``Jz = fx Sx + fy Sy`` and ``Jxz`` times
    ``sqrt(fx fz)`` (coordinates x, z stretched by ``sqrt(fx)``, ``sqrt(fz)``). The mass is unchanged.
    """
    Sx = 0.5 * (mass.Jy + mass.Jz - mass.Jx)
    Sy = 0.5 * (mass.Jx + mass.Jz - mass.Jy)
    Sz = 0.5 * (mass.Jx + mass.Jy - mass.Jz)
    return dataclasses.replace(mass, Jx=fy * Sy + fz * Sz, Jy=fx * Sx + fz * Sz, Jz=fx * Sx + fy * Sy,
                               Jxz=mass.Jxz * math.sqrt(fx * fz))  # fmt: skip


def perturbed_aircraft(ac: Aircraft, factors: dict[str, float]) -> Aircraft:
    """The aircraft with one draw of :func:`perturbation` applied (keys absent are left nominal).

    Raises
    ------
    AircraftFileError
        If the perturbed aircraft is not physically meaningful (e.g. a CG shifted off the chord), naming the field.
    """
    aero_keys = {k: v for k, v in factors.items() if k != "mass" and k != CG_KEY and k not in INERTIA_KEYS}
    aero = dataclasses.replace(ac.aero, **{k: getattr(ac.aero, k) * v for k, v in aero_keys.items()})
    mass = dataclasses.replace(ac.mass, m=ac.mass.m * factors.get("mass", 1.0))
    if any(k in factors for k in INERTIA_KEYS):
        mass = perturbed_inertia(mass, *(factors.get(k, 1.0) for k in INERTIA_KEYS))
    geo = ac.geometry
    if CG_KEY in factors:
        geo = dataclasses.replace(geo, cg_mac=geo.cg_mac + factors[CG_KEY])
    out = dataclasses.replace(ac, aero=aero, mass=mass, geometry=geo)
    validate(out)
    return out


@functools.lru_cache(maxsize=8)
def _nominal(aircraft: str) -> Aircraft:
    return load_aircraft(aircraft)


def montecarlo_task(
    spec: RunSpec, *, aircraft: str, scenario: str, controllers: tuple[str, ...], wind: str | None,
    estimator: str = "truth", start: StartOverride = NO_OVERRIDE, save_dir: str | None = None,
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
    tp_true = trim(model_for(true_ac), tp0.Va, gamma=tp0.gamma, altitude=tp0.altitude, wind=tp0.wind,
                   course=tp0.course)  # the perturbed aircraft's equilibrium in the scenario's air; one compile per run
    sc = dataclasses.replace(sc_nom, aircraft=true_ac, trim=tp_true)
    out: dict[str, Any] = {}
    for name in controllers:
        ctrl = make_controller(name, nominal, sc_nom.trim, model=model_for(nominal))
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
    from fwctl.sim import harness

    harness._MODELS.pop(id(ac), None)


def run_montecarlo(
    aircraft: str, controllers: tuple[str, ...], scenario: str, runs: int, out_dir: str | Path, *,
    scheduler: str | None = None, n_workers: int = 2, wind: str | None = None, seed: int = DEFAULT_SEED,
    spread: float = 0.10, estimator: str = "truth", progress: bool = True, start: StartOverride = NO_OVERRIDE,
    save_runs: bool = True, perturb: Sequence[str] = PERTURBED_GROUPS,
) -> dict[str, Any]:
    """Run (or resume) a campaign and write its report; returns the summary.

    Each run's time series are saved in ``out_dir/runs`` (``save_runs``) and named in ``results.jsonl``
    (``run_file`` of each controller's result); the start condition of the nominal aircraft is in the
    summary's ``campaign.start``, what was perturbed in ``campaign.perturbed`` (``perturb``: groups among
    :data:`PERTURBED_GROUPS`).
    """
    ac = load_aircraft(aircraft)
    specs = draw_specs(runs, seed, perturbation(spread, aero_fields(ac), perturb))
    sc0 = load_scenario(scenario, ac, wind=wind, seed=seed, duration=1.0, start=start)  # fail fast, and the start
    save_dir = str(Path(out_dir).resolve()) if save_runs else None
    task = functools.partial(montecarlo_task, aircraft=aircraft, scenario=scenario, controllers=tuple(controllers),
                             wind=wind, estimator=estimator, start=start, save_dir=save_dir)  # fmt: skip
    cs = run_campaign(specs, task, out_dir, scheduler=scheduler, n_workers=n_workers, progress=progress, retries=0)
    summary = summarize(load_results(out_dir))
    add_verdict_counts(summary, load_results(out_dir))
    summary["campaign"] = {"aircraft": aircraft, "scenario": scenario, "controllers": list(controllers),
                           "runs": runs, "seed": seed, "spread": spread, "perturbed": list(_check_groups(perturb)),
                           "wind": wind, "estimator": estimator,
                           "scheduler": cs.scheduler, "n_run_now": cs.n_run, "n_skipped": cs.n_skipped,
                           "duration_s": cs.duration_s, "start": start_condition(sc0)}  # fmt: skip
    write_montecarlo_report(out_dir, summary)
    return summary


def add_verdict_counts(summary: dict[str, Any], results: list[dict[str, Any]]) -> dict[str, Any]:
    """Add ``verdicts`` (``{verdict: count}``, every verdict of :data:`fwctl.sim.verdict.VERDICTS`) to each group."""
    from fwctl.sim.verdict import VERDICTS

    for name, g in summary["groups"].items():
        counts = dict.fromkeys(VERDICTS, 0)
        for r in results:
            row = r["result"]["controllers"].get(name) if r.get("status") == "ok" else None
            if row is not None:
                v = row.get("verdict") or ("diverged" if row.get("diverged") else None)
                if v in counts:
                    counts[v] += 1
        g["verdicts"] = counts
    return summary


_HIST = ("altitude_rms_error", "course_rms_error", "airspeed_rms_error", "control_effort")


def write_montecarlo_report(out_dir: str | Path, summary: dict[str, Any]) -> Path:
    """``summary.json``, ``report.md`` and histograms per metric and controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fwctl.sim.verdict import VERDICTS

    out = Path(out_dir)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    results = [r for r in load_results(out) if r["status"] == "ok"]
    c = summary["campaign"]
    md = [f"# Monte-Carlo campaign: {c['aircraft']} / {c['scenario']}", "",
          f"{summary['n_records']} runs recorded ({summary['n_ok']} ok, {summary['n_error']} errors); each run "
          f"perturbs every aerodynamic derivative and the mass by up to +-{100 * c['spread']:.0f} % and draws its "
          f"own gust seed (turbulence: {c['wind'] or 'scenario default'}, estimator {c['estimator']}); "
          f"scheduler {c['scheduler']}.", "",
          "Verdicts of the runs (counts):", "",
          "| controller | runs | " + " | ".join(VERDICTS) + " |", "|" + "|".join(["---"] * (2 + len(VERDICTS))) + "|",
          *(f"| {name} | {g['n_runs']} | " + " | ".join(str(g.get("verdicts", {}).get(v, "-")) for v in VERDICTS)
            + " |" for name, g in summary["groups"].items()), "",
          "| controller | runs | divergence rate | metric | mean | p95 | std |",
          "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, g in summary["groups"].items():
        for metric in _HIST:
            st = g["metrics"].get(metric)
            if st is None:
                continue
            md.append(f"| {name} | {g['n_runs']} | {g['divergence_rate']:.3f} | {metric} | {st['mean']:.4g} | "
                      f"{st['p95']:.4g} | {st['std']:.4g} |")  # fmt: skip
    md.append("")
    (out / "figures").mkdir(exist_ok=True)
    for metric in _HIST:
        fig, ax = plt.subplots(figsize=(7, 4))
        for name in summary["groups"]:
            rows = [r["result"]["controllers"][name] for r in results if name in r["result"]["controllers"]]
            vals = [row.get(metric) for row in rows if not row["diverged"]]
            vals = [v for v in vals if v is not None and math.isfinite(v)]
            if vals:
                ax.hist(vals, bins=20, alpha=0.5, label=name)
        ax.set_xlabel(metric)
        ax.set_ylabel("runs")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "figures" / f"hist_{metric}.png", dpi=80)
        plt.close(fig)
        md.append(f"![{metric}](figures/hist_{metric}.png)")
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
