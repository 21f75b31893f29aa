"""Robustness of the designs: margins on the Monte-Carlo perturbation set, and the linear prediction beside the
nonlinear flight.

* :func:`perturbed_margins`: each design is made on the *nominal* aircraft at its design trim; each perturbed
  aircraft of a Monte-Carlo campaign (:func:`fwctl.reports.montecarlo.perturbation`: aerodynamic derivatives,
  mass, mass distribution (inertia) and CG position, by up to +-``spread``, drawn by
  :func:`fwctl.sim.campaign.draw_specs` from the same seed, so run ``i`` here is run ``i`` of
  ``fwctl montecarlo --seed S``) is trimmed at the same airspeed and altitude and linearized there, and the
  nominal design is analysed on it (:func:`fwctl.design.analysis.analyze`): margins per actuator input,
  simultaneous disk margin, Ms, stability; summarized as nominal, worst, 5 / 50 / 95 % and the fraction of
  draws meeting every requirement.
* :func:`linear_vs_nonlinear`: the linear closed loop's response to a scenario's reference steps (the loop model of
  :mod:`fwctl.design.analysis.loops`, simulated at the controller's sample period) beside the nonlinear 6-DOF flight
  of the same design through the same scenario, with the difference per channel.
* :func:`robustness_section`: the section the comparison report adds per aircraft (nominal margins table, one Bode
  and one Nyquist figure per controller, the perturbed-set summary).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.design.analysis.loops import ACTUATORS, is_analysable, loop_model
from fwctl.design.analysis.report import Analysis, analyze
from fwctl.design.plugin import is_factory_spec
from fwctl.design.protocol import Ref
from fwctl.design.registry import make_controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel, linearize
from fwctl.model.params import Aircraft, load_aircraft
from fwctl.model.state import Obs, X
from fwctl.model.trim import TrimError, TrimPoint, trim
from fwctl.reports.montecarlo import PERTURBED_GROUPS, aero_fields, perturbation, perturbed_aircraft, perturbed_names
from fwctl.sim.campaign import draw_specs

__all__ = ["ANALYZABLE", "DesignPoint", "analysable_designs", "design_point", "jsonable", "margin_row",
           "perturbed_margins",
           "robustness_table", "plot_robustness", "linear_vs_nonlinear", "plot_linear_vs_nonlinear",
           "robustness_section", "write_robustness_report", "linear_vs_flown_lines"]

#: Controllers with a linear model.
ANALYZABLE: tuple[str, ...] = ("pid", "lqr", "mpc")
_METRICS = ("simultaneous_gain_db", "simultaneous_phase_deg", "Ms", "min_abs_gain_margin_db",
            "min_abs_phase_margin_deg", "min_delay_margin_s")  # fmt: skip


@dataclass(frozen=True)
class DesignPoint:
    """An aircraft at its design trim.

    Attributes
    ----------
    aircraft : Aircraft
        The (nominal) aircraft.
    model : Model
        Its model.
    trim : TrimPoint
        Design trim.
    lin : LinearModel
        Linearization there.
    """

    aircraft: Aircraft
    model: Model
    trim: TrimPoint
    lin: LinearModel


def design_point(ac: Aircraft, va: float | None = None, altitude: float | None = None,
                 gamma: float | None = None) -> DesignPoint:
    """Trim and linearize an aircraft at a condition (default: its file's cruise condition, level flight).

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    va : float, optional
        Airspeed [m/s].
    altitude : float, optional
        Altitude [m].
    gamma : float, optional
        Flight-path angle [rad].
    """
    model = Model(ac)
    tp = trim(model, ac.cruise.Va if va is None else va, gamma=0.0 if gamma is None else gamma,
              altitude=ac.cruise.altitude if altitude is None else altitude)  # fmt: skip
    return DesignPoint(ac, model, tp, linearize(model, tp))


def margin_row(an: Analysis) -> dict[str, Any]:
    """The robustness figures of one analysis as a flat JSON-friendly dict.

    Parameters
    ----------
    an : Analysis
        An analysis (loops at the actuator inputs).

    Returns
    -------
    dict
        ``stable``, ``Ms``, ``simultaneous_alpha`` / ``_gain_db`` / ``_phase_deg``, ``min_abs_gain_margin_db``
        (smallest |GM| over the actuator inputs), ``min_abs_phase_margin_deg`` (smallest |PM|),
        ``min_delay_margin_s``,
        ``meets_requirements`` and ``loops`` (per input: ``gain_margin_db``, ``phase_margin_deg``,
        ``delay_margin_s``, ``disk_alpha``). Unbounded margins are ``inf``.
    """
    acts = [lr for lr in an.loops if lr.break_point in ACTUATORS]
    return {
        "stable": an.stable, "Ms": an.Ms, "simultaneous_alpha": an.simultaneous.alpha,
        "simultaneous_gain_db": an.simultaneous.gain_db, "simultaneous_phase_deg": an.simultaneous.phase_deg,
        "min_abs_gain_margin_db": min(abs(lr.margins.gain_margin_db) for lr in acts),
        "min_abs_phase_margin_deg": min(abs(lr.margins.phase_margin_deg) for lr in acts),
        "min_delay_margin_s": min(lr.margins.delay_margin_s for lr in acts),
        "meets_requirements": not an.failed(),
        "loops": {lr.break_point: {"gain_margin_db": lr.margins.gain_margin_db,
                                   "phase_margin_deg": lr.margins.phase_margin_deg,
                                   "delay_margin_s": lr.margins.delay_margin_s, "disk_alpha": lr.disk.alpha}
                  for lr in acts},
    }  # fmt: skip


def _stats(nominal: float, vals: list[float], worst_is_max: bool) -> dict[str, float]:
    v = np.array([x for x in vals if not math.isnan(x)], dtype=float)
    fin = v[np.isfinite(v)] if np.any(np.isfinite(v)) else v
    if not len(v):
        return {"nominal": nominal, "worst": math.nan, "p05": math.nan, "median": math.nan, "p95": math.nan}
    worst = float(np.max(v) if worst_is_max else np.min(v))
    return {"nominal": nominal, "worst": worst, "p05": float(np.percentile(fin, 5)),
            "median": float(np.median(fin)), "p95": float(np.percentile(fin, 95))}  # fmt: skip


def analysable_designs(controllers: Sequence[str], ac: Aircraft, dp: DesignPoint, *,
                       delay_compensation: bool = False) -> dict[str, Any]:
    """The designs of ``controllers`` that have a linear model, built at the design point, in their order.

    ``delay_compensation`` builds the MPC as the comparison flies it with its computation delay (predicting one
    sample ahead, ``make_controller(..., delay_compensation=True)``).

    Built-in names among :data:`ANALYZABLE` are always analysable; a user's ``module:Factory`` is built and kept
    if its controller has a ``linear_blocks`` method (:class:`~fwctl.design.protocol.LinearizableController`).
    Other names (``nmpc``, ``mpc-cvxpy``, ...) are left out without being built.
    """
    out: dict[str, Any] = {}
    for c in controllers:
        if c in ANALYZABLE or is_factory_spec(c):
            ctrl = make_controller(c, ac, dp.trim, model=dp.model, lin=dp.lin, delay_compensation=delay_compensation)
            if is_analysable(ctrl):
                out[c] = ctrl
    return out


def perturbed_margins(aircraft: str | Aircraft, controllers: Sequence[str] = ANALYZABLE, runs: int = 20, *,
                      seed: int = 0, spread: float = 0.10, va: float | None = None, altitude: float | None = None,
                      gamma: float | None = None, compute_delay: bool = False,
                      perturb: Sequence[str] = PERTURBED_GROUPS,
                      designs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Margins of the nominal designs on each perturbed aircraft of a Monte-Carlo draw.

    Parameters
    ----------
    aircraft : str or Aircraft
        Built-in name, path, or the nominal aircraft.
    controllers : sequence of str
        Designs: names among :data:`ANALYZABLE` or a user's ``module:Factory`` with a linear model (others are
        skipped, see :func:`analysable_designs`).
    runs : int
        Number of perturbed aircraft.
    seed : int
        Campaign seed (the draws equal ``fwctl montecarlo``'s with this seed and spread).
    spread : float
        Relative perturbation half-width [-] (:func:`fwctl.reports.montecarlo.perturbation`).
    va, altitude, gamma : float, optional
        Design condition [m/s, m, rad]; default the aircraft's cruise condition, level.
    compute_delay : bool
        Analyse with one controller sample of computation delay (as the comparison flies).
    perturb : sequence of str
        What is perturbed (:data:`fwctl.reports.montecarlo.PERTURBED_GROUPS`: aero, mass, inertia, cg).
    designs : mapping of str to controller, optional
        The designs of ``controllers`` already built at this design point (:func:`analysable_designs` with
        ``delay_compensation=compute_delay``); default: built here.

    Returns
    -------
    dict
        ``{"aircraft", "condition", "runs", "seed", "spread", "perturbed": [fields], "controllers": {name:
        {"nominal": row, "runs": [row with run_id / trim error], "summary": {metric: {nominal, worst, p05,
        median, p95}}, "stable_fraction", "requirements_fraction"}}}`` with rows of :func:`margin_row`.
    """
    ac = load_aircraft(aircraft) if isinstance(aircraft, str) else aircraft
    dp = design_point(ac, va, altitude, gamma)
    if designs is None:
        designs = analysable_designs(controllers, ac, dp, delay_compensation=compute_delay)
    names = list(designs)
    nominal = {c: margin_row(analyze(ac, dp.lin, designs[c], labels=False, name=c, compute_delay=compute_delay))
               for c in names}  # fmt: skip
    fields = aero_fields(ac)
    specs = draw_specs(runs, seed, perturbation(spread, fields, perturb))
    rows: dict[str, list[dict[str, Any]]] = {c: [] for c in names}
    for spec in specs:
        try:
            true_ac = perturbed_aircraft(ac, spec.params)
            m = Model(true_ac)
            tp = trim(m, dp.trim.Va, gamma=dp.trim.gamma, altitude=dp.trim.altitude)
        except (TrimError, ValueError) as exc:  # a perturbed aircraft that cannot fly the condition
            for c in names:
                what = "trim" if isinstance(exc, TrimError) else "aircraft"
                rows[c].append({"run_id": spec.run_id, "error": f"{what}: {exc}"})
            continue
        lin = linearize(m, tp)
        for c in names:
            an = analyze(true_ac, lin, designs[c], labels=False, name=c, compute_delay=compute_delay)
            rows[c].append({"run_id": spec.run_id, **margin_row(an)})
    out: dict[str, Any] = {"aircraft": ac.name, "condition": {"Va": dp.trim.Va, "altitude": dp.trim.altitude,
                                                              "gamma": dp.trim.gamma},
                           "runs": runs, "seed": seed, "spread": spread, "compute_delay": compute_delay,
                           "perturbed": perturbed_names(fields, perturb),
                           "controllers": {}}  # fmt: skip
    for c in names:
        ok = [r for r in rows[c] if "error" not in r]
        summ = {k: _stats(nominal[c][k], [r[k] for r in ok], worst_is_max=(k == "Ms")) for k in _METRICS}
        out["controllers"][c] = {
            "nominal": nominal[c], "runs": rows[c], "summary": summ,
            "stable_fraction": (sum(r["stable"] for r in ok) / len(ok)) if ok else math.nan,
            "requirements_fraction": (sum(r["meets_requirements"] for r in ok) / len(ok)) if ok else math.nan,
            "trim_failures": len(rows[c]) - len(ok),
        }  # fmt: skip
    return out


def jsonable(obj: Any) -> Any:
    """A copy of ``obj`` for strict JSON: non-finite floats as None, numpy values as Python ones."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _g(v: float, fmt: str = ".3g") -> str:
    return "inf" if math.isinf(v) else ("-" if math.isnan(v) else format(v, fmt))


_NON_AERO = ("mass", "inertia_Sx", "inertia_Sy", "inertia_Sz", "cg_mac_shift")


def robustness_table(result: dict[str, Any]) -> list[str]:
    """Markdown table of :func:`perturbed_margins`: per controller and metric, nominal / worst / 5-50-95 %."""
    per = result["perturbed"]
    what = [w for w, on in (("every aerodynamic derivative", any(k not in _NON_AERO for k in per)),
                            ("the mass", "mass" in per), ("the inertia (mass distribution)", "inertia_Sx" in per))
            if on]  # fmt: skip
    sp = 100 * result["spread"]
    cg = f", the CG within +-{sp / 2:.1f} % of the MAC" if "cg_mac_shift" in per else ""
    lines = [f"{result['runs']} perturbed aircraft ({', '.join(what) or 'nothing'} within +-{sp:.0f} %{cg}, seed "
             f"{result['seed']}, the Monte-Carlo campaign's draws), designs made on the nominal aircraft.", "",
             "| controller | metric | nominal | worst | 5 % | median | 95 % |", "|---|---|---|---|---|---|---|"]
    for c, r in result["controllers"].items():
        for k, s in r["summary"].items():
            lines.append(f"| {c} | {k} | {_g(s['nominal'])} | {_g(s['worst'])} | {_g(s['p05'])} | "
                         f"{_g(s['median'])} | {_g(s['p95'])} |")  # fmt: skip
        lines.append(f"| {c} | stable / meets every requirement | - | {_g(r['stable_fraction'], '.0%')} / "
                     f"{_g(r['requirements_fraction'], '.0%')} of the draws (trim failures {r['trim_failures']}) "
                     "| | | |")  # fmt: skip
    return lines


def plot_robustness(result: dict[str, Any], path: str | Path) -> Path:
    """Histograms over the perturbed set: simultaneous disk gain margin, Ms, smallest phase margin.

    Parameters
    ----------
    result : dict
        :func:`perturbed_margins`'s result.
    path : str or Path
        PNG file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    panels = (("simultaneous_gain_db", "simultaneous disk gain margin [dB]", None),
              ("Ms", "Ms (input sensitivity peak) [-]", 2.0),
              ("min_abs_phase_margin_deg", "smallest |phase margin| over the inputs [deg]", 45.0))  # fmt: skip
    for ax, (key, label, limit) in zip(axes, panels, strict=True):
        vals = {c: [x[key] for x in r["runs"] if "error" not in x and math.isfinite(x[key])]
                for c, r in result["controllers"].items()}  # fmt: skip
        pooled = [v for vs in vals.values() for v in vs]
        bins = np.histogram_bin_edges(pooled, bins=40) if pooled else 10
        for i, (c, r) in enumerate(result["controllers"].items()):
            if vals[c]:
                ax.hist(vals[c], bins=bins, alpha=0.6, color=f"C{i}", label=c)
            ax.axvline(r["nominal"][key], color=f"C{i}", ls="--", lw=1)
        if limit is not None:
            ax.axvline(limit, color="r", ls=":", lw=1.2, label="requirement")
        ax.set_xlabel(label)
        ax.set_ylabel("perturbed aircraft")
        ax.legend(fontsize=8)
    fig.suptitle(f"{result['aircraft']}: margins of the nominal designs on {result['runs']} perturbed aircraft "
                 "(dashed: nominal)", fontsize=10)  # fmt: skip
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# -- linear prediction beside the nonlinear flight ---------------------------------------------------------
_CHANNELS = {"altitude": ("h", Ref.ALTITUDE), "course": ("chi", Ref.COURSE), "airspeed": ("va", Ref.AIRSPEED)}


def linear_vs_nonlinear(ac: Aircraft, controller: str, scenario: str = "altitude-step", *,
                        duration: float | None = None, compute_delay: bool = False,
                        start: Any = None) -> dict[str, Any]:
    """The linear closed loop's prediction of a scenario beside the nonlinear flight of the same design.

    Parameters
    ----------
    ac : Aircraft
        Aircraft.
    controller : str
        One of :data:`ANALYZABLE`, or a user's ``module:Factory`` whose controller has ``linear_blocks``.
    scenario : str
        Standard scenario name or scenario file (calm air is flown: the linear loop has no turbulence input).
    duration : float, optional
        Override of the scenario's duration [s].
    compute_delay : bool
        Fly and analyse with one controller sample of computation delay (the MPC then compensates it, as in
        the comparison).
    start : StartOverride, optional
        Start condition overrides (``--va``, ``--altitude``, ``--gamma``), as the comparison's runs.

    Returns
    -------
    dict
        ``{"aircraft", "controller", "scenario", "t" (controller samples [s]), "channels": {name: {"nonlinear",
        "linear", "reference" (absolute values), "rms_difference", "max_difference", "step"}}}``; the difference is
        linear minus nonlinear at the controller's samples.

    Raises
    ------
    ValueError
        For a controller without a linear model.
    """
    from fwctl.sim.metrics import channel_series
    from fwctl.sim.runner import fly_scenario
    from fwctl.sim.scenario import NO_OVERRIDE, load_scenario

    if controller not in ANALYZABLE and not is_factory_spec(controller):
        raise ValueError(f"no linear model for controller {controller!r}; valid: {', '.join(ANALYZABLE)} or a "
                         "module:Factory with linear_blocks")  # fmt: skip
    sc = load_scenario(scenario, ac, wind="none", duration=duration, start=NO_OVERRIDE if start is None else start)
    tp = sc.trim
    model = Model(ac)
    lin = linearize(model, tp)
    ctrl = make_controller(controller, ac, tp, model=model, lin=lin, delay_compensation=compute_delay)
    if not is_analysable(ctrl):
        raise ValueError(f"no linear model for controller {controller!r}: it has no linear_blocks method")
    design = {} if is_factory_spec(controller) else {"delay_compensation": compute_delay}
    res = fly_scenario(sc, controller, compute_delay=compute_delay, **design)  # as the comparison flies it
    tr = res.trajectory
    cl = loop_model(ctrl, lin, compute_delay=compute_delay, ac=ac).closed()
    k = int(round(ctrl.dt / sc.dt))
    t = tr.t[::k]
    R = sc.reference.sample(t)
    R0 = np.asarray(sc.reference.base, dtype=float)
    ins = list(cl.input_labels)
    U = np.zeros((len(t), len(ins)))
    for ref_name, ref_idx in (("altitude_ref", Ref.ALTITUDE), ("course_ref", Ref.COURSE),
                              ("airspeed_ref", Ref.AIRSPEED), ("sideslip_ref", Ref.SIDESLIP)):  # fmt: skip
        if ref_name in ins:
            U[:, ins.index(ref_name)] = R[:, ref_idx] - R0[ref_idx]
    A, B, C, D = (np.asarray(m) for m in (cl.A, cl.B, cl.C, cl.D))
    x = np.zeros(A.shape[0])
    Y = np.empty((len(t), C.shape[0]))
    for i in range(len(t)):
        Y[i] = C @ x + D @ U[i]
        x = A @ x + B @ U[i]
    outs = list(cl.output_labels)
    y0 = {"h": -float(tp.x[X.PD]), "chi": float(tr.y[0, Obs.CHI]), "va": float(tp.Va)}
    chans: dict[str, Any] = {}
    for name, (sig, ref_idx) in _CHANNELS.items():
        y_nl, ref = channel_series(tr, name)
        y_nl, ref = y_nl[::k], ref[::k]
        y_lin = y0[sig] + Y[:, outs.index(sig)]
        d = y_lin - y_nl
        step = sc.reference.step_of(ref_idx)
        chans[name] = {"nonlinear": y_nl, "linear": y_lin, "reference": ref,
                       "rms_difference": float(np.sqrt(np.mean(d**2))), "max_difference": float(np.max(np.abs(d))),
                       "step": None if step is None else step[1]}  # fmt: skip
    return {"aircraft": ac.name, "controller": controller, "scenario": sc.name, "t": t, "diverged": tr.diverged,
            "channels": chans}  # fmt: skip


def plot_linear_vs_nonlinear(result: dict[str, Any], path: str | Path) -> Path:
    """The channels of :func:`linear_vs_nonlinear`: nonlinear flight, linear prediction, reference.

    Parameters
    ----------
    result : dict
        :func:`linear_vs_nonlinear`'s result.
    path : str or Path
        PNG file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    units = {"altitude": ("h [m]", 1.0), "course": ("chi [deg]", 180 / math.pi), "airspeed": ("Va [m/s]", 1.0)}
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    t = result["t"]
    for ax, (name, ch) in zip(axes, result["channels"].items(), strict=True):
        lab, s = units[name]
        ax.plot(t, ch["nonlinear"] * s, label="nonlinear 6-DOF flight")
        ax.plot(t, ch["linear"] * s, "--", label="linear closed loop")
        ax.plot(t, ch["reference"] * s, "k:", lw=1, label="reference")
        ax.set_ylabel(lab)
        ax.set_title(f"{name}: linear - nonlinear RMS {ch['rms_difference'] * s:.3g}, max "
                     f"{ch['max_difference'] * s:.3g} {lab.split('[')[1].rstrip(']')}", fontsize=9)  # fmt: skip
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{result['aircraft']} / {result['controller']} / {result['scenario']}: linear prediction and "
                 "nonlinear flight", fontsize=10)  # fmt: skip
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# -- the comparison report's section ----------------------------------------------------------------------------
def robustness_section(aircraft: str, controllers: Sequence[str], out_dir: str | Path, *, runs: int = 20,
                       seed: int = 0, va: float | None = None, altitude: float | None = None,
                       gamma: float | None = None, compute_delay: bool = False,
                       linear_scenarios: Sequence[str] = (), start: Any = None) -> list[str]:
    """Markdown lines of the comparison report's robustness section for one aircraft (figures written).

    Parameters
    ----------
    aircraft : str
        Aircraft name or path.
    controllers : sequence of str
        The report's controllers (those without a linear model are listed as not analysed).
    out_dir : str or Path
        Report directory (figures into ``figures/``, the numbers into ``robustness_<aircraft>.json``).
    runs : int
        Perturbed aircraft for the worst case (0: nominal only).
    seed : int
        Their draw's seed.
    va, altitude, gamma : float, optional
        Design condition [m/s, m, rad] (the runs' start condition).
    compute_delay : bool
        Analyse with one controller sample of computation delay (as the comparison's runs fly).
    linear_scenarios : sequence of str
        Scenarios for the linear prediction beside the flight (:func:`linear_vs_flown_lines`; the first gets
        figures); empty: none.
    start : StartOverride, optional
        The runs' start condition overrides (for those flights).
    """
    from fwctl.plotting.analysis import plot_bode, plot_nyquist
    from fwctl.plotting.figure import save_figure
    from fwctl.sim.runs import slug

    out = Path(out_dir)
    ac = load_aircraft(aircraft)
    dp = design_point(ac, va, altitude, gamma)
    designs = analysable_designs(controllers, ac, dp, delay_compensation=compute_delay)
    names = list(designs)
    md = [f"### robustness ({ac.name})", "",
          f"Linear analysis at the design trim (Va {dp.trim.Va:g} m/s, h {dp.trim.altitude:g} m), each loop broken at "
          "an actuator input with the others closed ("
          + ("`fwctl analyze --compute-delay`: one controller sample of computation delay, as the runs fly"
             if compute_delay else "`fwctl analyze`")
          + "); requirements |GM| >= 6 dB, |PM| >= 45 deg per input (MIL-F-9490D) and Ms <= 2.", "",
          "| controller | input | GM [dB] | PM [deg] | delay margin [s] | crossover [rad/s] | disk GM [dB] | "
          "disk PM [deg] |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    analyses = {}
    for c, ctrl in designs.items():
        an = analyses[c] = analyze(ac, dp.lin, ctrl, name=c, compute_delay=compute_delay)
        for lr in an.loops:
            m = lr.margins
            md.append(f"| {c} | {lr.break_point} | {_g(m.gain_margin_db)} | {_g(m.phase_margin_deg)} | "
                      f"{_g(m.delay_margin_s)} | {_g(m.crossover_rad_s)} | {_g(lr.disk.gain_db)} | "
                      f"{_g(lr.disk.phase_deg)} |")  # fmt: skip
    md += [""]
    for c, an in analyses.items():
        fails = ", ".join(f"{r.name} {r.value:.3g} (limit {r.limit:g})" for r in an.failed()) or "none"
        md.append(f"- {c}: simultaneous disk margin +-{_g(an.simultaneous.gain_db)} dB / "
                  f"+-{_g(an.simultaneous.phase_deg)} deg, Ms {an.Ms:.2f}, Mt {an.Mt:.2f}; requirements missed: "
                  f"{fails}.")  # fmt: skip
    skipped = [c for c in controllers if c not in designs]
    if skipped:
        md.append(f"- not analysed (no linear model): {', '.join(skipped)}.")
    md.append("")
    for c, an in analyses.items():
        stem = f"robustness_{slug(aircraft)}_{slug(c)}"
        save_figure(plot_bode(an), out / "figures" / f"{stem}_bode.png")
        save_figure(plot_nyquist(an), out / "figures" / f"{stem}_nyquist.png")
        md += [f"![{ac.name} {c} Bode](figures/{stem}_bode.png)",
               f"![{ac.name} {c} Nyquist](figures/{stem}_nyquist.png)"]
    md.append("")
    if runs > 0 and names:
        res = perturbed_margins(ac, names, runs, seed=seed, va=dp.trim.Va, altitude=dp.trim.altitude,
                                gamma=dp.trim.gamma, compute_delay=compute_delay, designs=designs)  # fmt: skip
        (out / f"robustness_{slug(aircraft)}.json").write_text(json.dumps(jsonable(res), indent=1))
        fig = f"figures/robustness_{slug(aircraft)}_perturbed.png"
        plot_robustness(res, out / fig)
        md += robustness_table(res) + ["", f"![{ac.name} perturbed margins]({fig})", ""]
    if linear_scenarios and names:
        md += [f"#### linear prediction beside the nonlinear flight ({ac.name})", ""]
        md += linear_vs_flown_lines(ac, names, linear_scenarios, out, compute_delay=compute_delay, start=start,
                                    figures=linear_scenarios[:1])  # fmt: skip
    return md


def linear_vs_flown_lines(ac: Aircraft, controllers: Sequence[str], scenarios: Sequence[str], out_dir: str | Path, *,
                          compute_delay: bool = False, start: Any = None,
                          figures: Sequence[str] | None = None) -> list[str]:
    """Markdown lines: the linear closed loop's prediction beside the nonlinear flight, per design and scenario.

    Parameters
    ----------
    ac : Aircraft
        Aircraft.
    controllers : sequence of str
        Designs with a linear model (:func:`analysable_designs`' names).
    scenarios : sequence of str
        Scenarios (names or files) flown in calm air.
    out_dir : str or Path
        Report directory (figures into ``figures/``).
    compute_delay : bool
        Fly and analyse with one controller sample of computation delay.
    start : StartOverride, optional
        Start condition overrides.
    figures : sequence of str, optional
        Scenarios that also get a figure per design (default: all).
    """
    from fwctl.sim.runs import slug

    out = Path(out_dir)
    md = ["The linear closed loop (the loop model `fwctl analyze` uses"
          + (", with the runs' computation delay" if compute_delay else "")
          + ") driven by the scenario's reference, against the nonlinear 6-DOF flight of the same design in calm "
          "air; the difference is linear minus nonlinear at the controller's samples. Where it is large, the linear "
          "analysis no longer describes the flight (saturations, error clips, the bank limit, the altitude state "
          "machine, large-angle kinematics).", "",
          "| controller | scenario | channel | step | RMS difference | max difference |",
          "|---|---|---|---|---|---|"]  # fmt: skip
    figs = []
    units = {"altitude": ("m", 1.0), "course": ("deg", 180 / math.pi), "airspeed": ("m/s", 1.0)}
    for c in controllers:
        for sc in scenarios:
            r = linear_vs_nonlinear(ac, c, sc, compute_delay=compute_delay, start=start)
            for ch, v in r["channels"].items():
                if v["step"] is None:
                    continue
                u, k = units[ch]
                md.append(f"| {c} | {r['scenario']} | {ch} | {_g(v['step'] * k)} {u} | {_g(v['rms_difference'] * k)} "
                          f"{u} | {_g(v['max_difference'] * k)} {u} |")  # fmt: skip
            if figures is None or sc in figures:
                fig = f"figures/linear_vs_nonlinear_{slug(ac.name)}_{slug(c)}_{slug(sc)}.png"
                plot_linear_vs_nonlinear(r, out / fig)
                figs.append(f"![{ac.name} {c} {sc}: linear prediction and flight]({fig})")
    return md + [""] + figs + [""]


def write_robustness_report(aircraft: str, out_dir: str | Path, *, runs: int = 50, seed: int = 0,
                            controllers: Sequence[str] = ANALYZABLE,
                            scenarios: Sequence[str] = ("altitude-step", "course-step", "airspeed-step")) -> Path:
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
        Designs (among :data:`ANALYZABLE`).
    scenarios : sequence of str
        Scenarios (names or files) flown for the linear-versus-nonlinear comparison, in calm air.

    Returns
    -------
    Path
        ``report.md``.
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    md = [f"# Robustness of the designs: {aircraft}", ""]
    md += robustness_section(aircraft, controllers, out, runs=runs, seed=seed)
    ac = load_aircraft(aircraft)
    md += ["### linear prediction beside the nonlinear flight", ""]
    md += linear_vs_flown_lines(ac, list(analysable_designs(controllers, ac, design_point(ac))), scenarios, out)
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
