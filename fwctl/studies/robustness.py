"""Robustness of the designs: margins on the Monte-Carlo perturbation set, and the linear prediction beside the
nonlinear flight.

* :func:`perturbed_margins`: each design is made on the *nominal* aircraft at its design trim; each perturbed
  aircraft of a Monte-Carlo campaign (:func:`fwctl.model.perturb.perturbation`: aerodynamic derivatives,
  mass, mass distribution (inertia) and CG position, by up to +-``spread``, drawn by
  :func:`fwctl.studies.campaign_run.draw_specs` from the same seed, so run ``i`` here is run ``i`` of
  ``fwctl montecarlo --seed S``) is trimmed at the same airspeed and altitude and linearized there, and the
  nominal design is analysed on it (:func:`fwctl.design.analysis.analyze`): margins per actuator input,
  simultaneous disk margin, Ms, stability; summarized as nominal, worst, 5 / 50 / 95 % and the fraction of
  draws meeting every requirement.
* :func:`linear_vs_nonlinear`: the linear closed loop's response to a scenario's reference steps (the loop model of
  :mod:`fwctl.design.analysis.loops`, simulated at the controller's sample period) beside the nonlinear 6-DOF flight
  of the same design through the same scenario, with the difference per channel.

The comparison report's section that renders them is :func:`fwctl.reports.robustness.robustness_section`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.analysis.loops import ACTUATORS, is_analysable, loop_model
from fwctl.design.analysis.report import Analysis, analyze
from fwctl.design.plugin import ControllerSpecError, is_factory_spec
from fwctl.design.protocol import Ref
from fwctl.design.registry import make_controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel, linearize
from fwctl.model.params import Aircraft, load_aircraft
from fwctl.model.perturb import PERTURBED_GROUPS, aero_fields, perturbation, perturbed_aircraft, perturbed_names
from fwctl.model.state import Obs, X
from fwctl.model.trim import TrimError, TrimPoint, trim
from fwctl.studies.campaign_run import draw_specs

__all__ = [
    "ANALYZABLE",
    "ChannelPrediction",
    "ControllerMargins",
    "DesignPoint",
    "LinearVsNonlinear",
    "MarginStats",
    "PerturbedMargins",
    "RobustnessStudy",
    "analysable_designs",
    "design_point",
    "jsonable",
    "linear_vs_nonlinear",
    "margin_row",
    "perturbed_margins",
    "robustness_study",
]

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


def design_point(
    ac: Aircraft, va: float | None = None, altitude: float | None = None, gamma: float | None = None
) -> DesignPoint:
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


@dataclass(frozen=True)
class MarginStats:
    """One robustness metric over the perturbed set (in the metric's unit; ``inf`` for an unbounded margin).

    Attributes
    ----------
    nominal : float
        On the nominal aircraft.
    worst : float
        Smallest over the draws (largest for ``Ms``); NaN without a draw.
    p05, median, p95 : float
        Percentiles over the draws' finite values (over all when none is finite).
    """

    nominal: float
    worst: float
    p05: float
    median: float
    p95: float

    @classmethod
    def of(cls, nominal: float, vals: Sequence[float], worst_is_max: bool) -> MarginStats:
        """The statistics of ``vals`` (NaNs left out) beside the nominal value."""
        v = np.array([x for x in vals if not math.isnan(x)], dtype=float)
        fin = v[np.isfinite(v)] if np.any(np.isfinite(v)) else v
        if not len(v):
            return cls(nominal, math.nan, math.nan, math.nan, math.nan)
        worst = float(np.max(v) if worst_is_max else np.min(v))
        return cls(nominal, worst, float(np.percentile(fin, 5)), float(np.median(fin)), float(np.percentile(fin, 95)))

    def to_json(self) -> dict[str, float | None]:
        """``{nominal, worst, p05, median, p95}`` (non-finite values as None)."""
        return jsonable(dataclasses.asdict(self))


@dataclass(frozen=True)
class ControllerMargins:
    """The margins of one nominal design over the perturbed set.

    Attributes
    ----------
    nominal : dict
        :func:`margin_row` on the nominal aircraft.
    runs : tuple of dict
        One row per draw: ``run_id`` and :func:`margin_row`, or ``run_id`` and ``error`` (trim or aircraft).
    summary : dict of str to MarginStats
        Per robustness metric (simultaneous disk margin, Ms, smallest |GM| / |PM|, smallest delay margin).
    stable_fraction, requirements_fraction : float
        Share of the analysed draws with a stable loop / meeting every requirement [-] (NaN without one).
    trim_failures : int
        Draws that could not be analysed.
    """

    nominal: Mapping[str, Any]
    runs: tuple[Mapping[str, Any], ...]
    summary: Mapping[str, MarginStats]
    stable_fraction: float
    requirements_fraction: float
    trim_failures: int

    def to_json(self) -> dict[str, Any]:
        """The JSON document (``summary`` as :meth:`MarginStats.to_json`; non-finite values as None)."""
        return jsonable({"nominal": dict(self.nominal), "runs": [dict(r) for r in self.runs],
                         "summary": {k: dataclasses.asdict(v) for k, v in self.summary.items()},
                         "stable_fraction": self.stable_fraction, "requirements_fraction": self.requirements_fraction,
                         "trim_failures": self.trim_failures})  # fmt: skip


@dataclass(frozen=True)
class PerturbedMargins:
    """The result of :func:`perturbed_margins`.

    Attributes
    ----------
    aircraft : str
        The nominal aircraft's name.
    condition : dict
        Design condition: ``Va`` [m/s], ``altitude`` [m], ``gamma`` [rad].
    runs, seed : int
        Number of draws and their seed.
    spread : float
        Relative perturbation half-width [-].
    compute_delay : bool
        Analysed with one controller sample of computation delay.
    perturbed : tuple of str
        The keys each draw perturbs (:func:`fwctl.model.perturb.perturbed_names`).
    controllers : dict of str to ControllerMargins
        Per analysed design, in the order asked.
    """

    aircraft: str
    condition: Mapping[str, float]
    runs: int
    seed: int
    spread: float
    compute_delay: bool
    perturbed: tuple[str, ...]
    controllers: Mapping[str, ControllerMargins]

    def to_json(self) -> dict[str, Any]:
        """The ``robustness_<aircraft>.json`` document (strict JSON: non-finite values as None)."""
        return jsonable({"aircraft": self.aircraft, "condition": dict(self.condition), "runs": self.runs,
                         "seed": self.seed, "spread": self.spread, "compute_delay": self.compute_delay,
                         "perturbed": list(self.perturbed),
                         "controllers": {c: m.to_json() for c, m in self.controllers.items()}})  # fmt: skip


def analysable_designs(
    controllers: Sequence[str], ac: Aircraft, dp: DesignPoint, *, delay_compensation: bool = False,
    failed: dict[str, str] | None = None,
) -> dict[str, Any]:
    """The designs of ``controllers`` that have a linear model, built at the design point, in their order.

    ``delay_compensation`` builds the MPC as the comparison flies it with its computation delay (predicting one
    sample ahead, ``make_controller(..., delay_compensation=True)``).

    Built-in names among :data:`ANALYZABLE` are always analysable; a user's ``module:Factory`` is built and kept
    if its controller has a ``linear_blocks`` method (:class:`~fwctl.design.protocol.LinearizableController`).
    Other names (``nmpc``, ``mpc-cvxpy``, ...) are left out without being built. A user's factory that cannot be
    built (it raises, or its result is no controller) is left out too, with the reason in ``failed`` when given
    (otherwise its :class:`~fwctl.design.plugin.ControllerSpecError` is raised).
    """
    out: dict[str, Any] = {}
    for c in controllers:
        if c in ANALYZABLE or is_factory_spec(c):
            try:
                ctrl = make_controller(c, ac, dp.trim, model=dp.model, lin=dp.lin,
                                       delay_compensation=delay_compensation)  # fmt: skip
            except ControllerSpecError as exc:
                if failed is None:
                    raise
                failed[c] = str(exc)
                continue
            if is_analysable(ctrl):
                out[c] = ctrl
    return out


def perturbed_margins(
    aircraft: str | Aircraft,
    controllers: Sequence[str] = ANALYZABLE,
    runs: int = 20,
    *,
    seed: int = 0,
    spread: float = 0.10,
    va: float | None = None,
    altitude: float | None = None,
    gamma: float | None = None,
    compute_delay: bool = False,
    perturb: Sequence[str] = PERTURBED_GROUPS,
    designs: Mapping[str, Any] | None = None,
) -> PerturbedMargins:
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
        Relative perturbation half-width [-] (:func:`fwctl.model.perturb.perturbation`).
    va, altitude, gamma : float, optional
        Design condition [m/s, m, rad]; default the aircraft's cruise condition, level.
    compute_delay : bool
        Analyse with one controller sample of computation delay (as the comparison flies).
    perturb : sequence of str
        What is perturbed (:data:`fwctl.model.perturb.PERTURBED_GROUPS`: aero, mass, inertia, cg).
    designs : mapping of str to controller, optional
        The designs of ``controllers`` already built at this design point (:func:`analysable_designs` with
        ``delay_compensation=compute_delay``); default: built here.

    Returns
    -------
    PerturbedMargins
        Per design: the nominal row, one row per draw (:func:`margin_row`, or the trim error), the summary per
        metric and the shares of stable draws and of draws meeting every requirement.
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
    per: dict[str, ControllerMargins] = {}
    for c in names:
        ok = [r for r in rows[c] if "error" not in r]
        per[c] = ControllerMargins(
            nominal=nominal[c], runs=tuple(rows[c]),
            summary={k: MarginStats.of(nominal[c][k], [r[k] for r in ok], worst_is_max=(k == "Ms")) for k in _METRICS},
            stable_fraction=(sum(r["stable"] for r in ok) / len(ok)) if ok else math.nan,
            requirements_fraction=(sum(r["meets_requirements"] for r in ok) / len(ok)) if ok else math.nan,
            trim_failures=len(rows[c]) - len(ok),
        )  # fmt: skip
    return PerturbedMargins(aircraft=ac.name, condition={"Va": dp.trim.Va, "altitude": dp.trim.altitude,
                                                         "gamma": dp.trim.gamma},
                            runs=runs, seed=seed, spread=spread, compute_delay=compute_delay,
                            perturbed=tuple(perturbed_names(fields, perturb)), controllers=per)  # fmt: skip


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


# -- linear prediction beside the nonlinear flight ---------------------------------------------------------
@dataclass(frozen=True)
class ChannelPrediction:
    """One channel of :func:`linear_vs_nonlinear`, at the controller's samples (absolute values, SI: m, rad, m/s).

    Attributes
    ----------
    nonlinear, linear, reference : ndarray, shape (K,)
        The flown response, the linear closed loop's prediction and the reference.
    rms_difference, max_difference : float
        RMS and largest |linear - nonlinear| over the run.
    step : float or None
        The reference step's size (None: the channel has no step).
    """

    nonlinear: NDArray[np.float64]
    linear: NDArray[np.float64]
    reference: NDArray[np.float64]
    rms_difference: float
    max_difference: float
    step: float | None


@dataclass(frozen=True)
class LinearVsNonlinear:
    """The result of :func:`linear_vs_nonlinear`.

    Attributes
    ----------
    aircraft, controller, scenario : str
        What was flown.
    t : ndarray, shape (K,)
        Controller sample times [s].
    diverged : bool
        The nonlinear flight diverged.
    channels : dict of str to ChannelPrediction
        ``altitude``, ``course`` and ``airspeed``.
    """

    aircraft: str
    controller: str
    scenario: str
    t: NDArray[np.float64]
    diverged: bool
    channels: Mapping[str, ChannelPrediction]

    def to_json(self) -> dict[str, Any]:
        """The result as strict JSON (arrays as lists, non-finite values as None)."""
        return jsonable({"aircraft": self.aircraft, "controller": self.controller, "scenario": self.scenario,
                         "t": self.t, "diverged": self.diverged,
                         "channels": {k: dataclasses.asdict(v) for k, v in self.channels.items()}})  # fmt: skip


_CHANNELS = {"altitude": ("h", Ref.ALTITUDE), "course": ("chi", Ref.COURSE), "airspeed": ("va", Ref.AIRSPEED)}


def linear_vs_nonlinear(
    ac: Aircraft,
    controller: str,
    scenario: str = "altitude-step",
    *,
    duration: float | None = None,
    compute_delay: bool = False,
    start: Any = None,
) -> LinearVsNonlinear:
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
    LinearVsNonlinear
        Per channel the flown and the predicted response at the controller's samples, and their difference
        (linear minus nonlinear).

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
    chans: dict[str, ChannelPrediction] = {}
    for name, (sig, ref_idx) in _CHANNELS.items():
        y_nl, ref = channel_series(tr, name)
        y_nl, ref = y_nl[::k], ref[::k]
        y_lin = y0[sig] + Y[:, outs.index(sig)]
        d = y_lin - y_nl
        step = sc.reference.step_of(ref_idx)
        chans[name] = ChannelPrediction(nonlinear=y_nl, linear=y_lin, reference=ref,
                                        rms_difference=float(np.sqrt(np.mean(d**2))),
                                        max_difference=float(np.max(np.abs(d))),
                                        step=None if step is None else float(step[1]))  # fmt: skip
    return LinearVsNonlinear(aircraft=ac.name, controller=controller, scenario=sc.name, t=t,
                             diverged=bool(tr.diverged), channels=chans)  # fmt: skip


# -- the robustness study of one aircraft (the comparison report's section) ------------------------------------
@dataclass(frozen=True)
class RobustnessStudy:
    """Everything the robustness section of one aircraft shows (:func:`robustness_study`).

    Attributes
    ----------
    aircraft : str
        The aircraft as given (name or file; the figures' file names come from it).
    aircraft_name : str
        Its name.
    condition : dict
        Design trim: ``Va`` [m/s], ``altitude`` [m], ``gamma`` [rad].
    compute_delay : bool
        Analysed (and flown) with one controller sample of computation delay.
    analyses : dict of str to Analysis
        The nominal linear analysis of each design with a linear model, in the order asked.
    skipped : tuple of str
        The controllers without a linear model (not analysed).
    perturbed : PerturbedMargins or None
        Margins on the perturbed set (None: no draws asked, or no design to analyse).
    linear : dict of (str, str) to LinearVsNonlinear
        The linear prediction beside the flight per (controller, scenario as given), in the order flown.
    failed : dict of str to str
        A user's controller whose factory could not build it, with the reason (left out of the section).
    """

    aircraft: str
    aircraft_name: str
    condition: Mapping[str, float]
    compute_delay: bool
    analyses: Mapping[str, Analysis]
    skipped: tuple[str, ...]
    perturbed: PerturbedMargins | None
    linear: Mapping[tuple[str, str], LinearVsNonlinear]
    failed: Mapping[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The study as strict JSON (analyses as ``fwctl analyze --json`` documents)."""
        return jsonable({"aircraft": self.aircraft_name, "condition": dict(self.condition),
                         "compute_delay": self.compute_delay,
                         "analyses": {c: an.as_dict() for c, an in self.analyses.items()},
                         "skipped": list(self.skipped), "failed": dict(self.failed),
                         "perturbed": None if self.perturbed is None else self.perturbed.to_json(),
                         "linear": [r.to_json() for r in self.linear.values()]})  # fmt: skip


def robustness_study(aircraft: str, controllers: Sequence[str], *, runs: int = 20, seed: int = 0,
                     va: float | None = None, altitude: float | None = None, gamma: float | None = None,
                     compute_delay: bool = False, linear_scenarios: Sequence[str] = (),
                     start: Any = None) -> RobustnessStudy:  # fmt: skip
    """The robustness of the designs of one aircraft: nominal analyses, the perturbed set, the linear prediction.

    Parameters
    ----------
    aircraft : str
        Aircraft name or path.
    controllers : sequence of str
        The controllers (those without a linear model are listed in ``skipped``).
    runs : int
        Perturbed aircraft (:func:`perturbed_margins`; 0: nominal only).
    seed : int
        Their draw's seed.
    va, altitude, gamma : float, optional
        Design condition [m/s, m, rad] (the runs' start condition); default the aircraft's cruise, level.
    compute_delay : bool
        Analyse and fly with one controller sample of computation delay (as the comparison's runs fly).
    linear_scenarios : sequence of str
        Scenarios of the linear prediction beside the flight (:func:`linear_vs_nonlinear`, calm air), per design.
    start : StartOverride, optional
        Start condition overrides of those flights.

    Returns
    -------
    RobustnessStudy
        The results.
    """
    ac = load_aircraft(aircraft)
    dp = design_point(ac, va, altitude, gamma)
    failed: dict[str, str] = {}
    designs = analysable_designs(controllers, ac, dp, delay_compensation=compute_delay, failed=failed)
    analyses = {c: analyze(ac, dp.lin, ctrl, name=c, compute_delay=compute_delay) for c, ctrl in designs.items()}
    perturbed = None
    if runs > 0 and designs:
        perturbed = perturbed_margins(ac, list(designs), runs, seed=seed, va=dp.trim.Va, altitude=dp.trim.altitude,
                                      gamma=dp.trim.gamma, compute_delay=compute_delay, designs=designs)  # fmt: skip
    linear = {(c, sc): linear_vs_nonlinear(ac, c, sc, compute_delay=compute_delay, start=start)
              for c in designs for sc in linear_scenarios}  # fmt: skip
    return RobustnessStudy(aircraft=aircraft, aircraft_name=ac.name,
                           condition={"Va": dp.trim.Va, "altitude": dp.trim.altitude, "gamma": dp.trim.gamma},
                           compute_delay=compute_delay, analyses=analyses,
                           skipped=tuple(c for c in controllers if c not in designs and c not in failed),
                           perturbed=perturbed, linear=linear, failed=failed)  # fmt: skip
