"""One tuning of one design: the aircraft at its design trim, the plants (nominal, then perturbed), the
requirements, the search and the result (``fwctl tune``).

The starting design is the one ``fwctl analyze`` analyses (:func:`fwctl.design.registry.make_controller` with the
aircraft file's ``[design.<controller>]`` choices); its linearization and trim are computed once, and so are the
perturbed aircraft's of ``robust`` (drawn as :func:`fwctl.studies.campaign_run.draw_specs` draws a Monte-Carlo
campaign's: run ``i`` here is run ``i`` of a campaign with the same seed and spread; a perturbed aircraft that
cannot be trimmed at the condition is left out and counted). With more than :data:`SEARCH_PLANTS` of them, the
search evaluates the nominal aircraft and the :data:`SEARCH_PLANTS` perturbed ones whose objective is worst for the
starting design (an active set; the reported values are the worst over all). Each evaluation re-makes only the
controller and its linear loop, on a grid of :data:`SEARCH_FREQUENCIES`. The "before" and "after" values are those
of the full analysis grid (``analyze``'s 400 frequencies); with ``robust`` they are the worst over the nominal and
the perturbed aircraft.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fwctl.design.analysis.loops import ACTUATORS
from fwctl.design.tuning.objective import Evaluation, Evaluator, Plant, goal_passed, goal_score, score
from fwctl.design.tuning.optimizer import TuneResult, tune
from fwctl.design.tuning.parameters import TUNABLE, Parameter, build, settings_of, tunable_parameters
from fwctl.design.tuning.requirements import CASCADES, CHANNELS, Goal, Requirements, load_requirements

__all__ = [
    "TuneReport",
    "tune_design",
    "perturbed_plants",
    "ROBUST_SPREAD",
    "ROBUST_SEED",
    "SEARCH_FREQUENCIES",
    "SEARCH_PLANTS",
]

#: Relative spread of the perturbations of ``robust`` (the Monte-Carlo default) [-].
ROBUST_SPREAD = 0.10
#: Seed of the perturbations of ``robust``.
ROBUST_SEED = 0
#: Perturbed aircraft the search evaluates with ``robust``: those with the worst objective for the starting design
#: (the before and after values are the worst over all of them).
SEARCH_PLANTS = 3
#: Frequency grid of the search (the margins and peaks are refined off the grid by root finding and Brent's method,
#: so a coarser grid finds the same values unless a feature falls between two points; before and after are
#: evaluated on analyze's 400 points).
SEARCH_FREQUENCIES = 200


@dataclass(frozen=True)
class TuneReport:
    """The result of :func:`tune_design`.

    Attributes
    ----------
    aircraft, controller : str
        Names.
    parameters : tuple of Parameter
        The candidate parameters (start values and bounds).
    after : dict of str to float
        Their tuned values [their units].
    active : tuple of str
        The parameters searched (the others change no goal).
    goals : tuple of Goal
        The goals at the design's points.
    before, tuned : Evaluation
        The goals' values of the starting and of the tuned design.
    search : TuneResult
        The optimizer's record.
    seconds : float
        Wall time of the whole tuning [s] (trim, linearizations, search, final analysis).
    cpu_seconds : float
        CPU time of this process over the same span [s] (the wall time on a machine shared with other jobs is
        longer).
    robust : int
        Perturbed aircraft asked for.
    plants : int
        Aircraft the goals were evaluated on (nominal and perturbed that trimmed).
    compute_delay : bool
        One sample of computation delay in the loop.
    sources : tuple of str
        Requirement files merged.
    design_sections : dict
        The ``[design.<controller>]`` table of the tuned design (for ``--out``).
    """

    aircraft: str
    controller: str
    parameters: tuple[Parameter, ...]
    after: dict[str, float]
    active: tuple[str, ...]
    goals: tuple[Goal, ...]
    before: Evaluation
    tuned: Evaluation
    search: TuneResult
    seconds: float
    cpu_seconds: float
    robust: int
    plants: int
    compute_delay: bool
    sources: tuple[str, ...]
    design_sections: dict[str, dict[str, Any]] = field(default_factory=dict)

    def rows(self) -> list[dict[str, Any]]:
        """The ``requirements`` entries: values in each goal's unit."""
        out = []
        for g in self.goals:
            vb, va = self.before.values[g.name], self.tuned.values[g.name]
            out.append({"name": g.name, "limit": g.shown(g.limit), "unit": g.unit, "hard": g.hard,
                        "before": _num(g.shown(vb)), "after": _num(g.shown(va)),
                        "pass_before": goal_passed(g, vb, self.before.stable),
                        "pass_after": goal_passed(g, va, self.tuned.stable)})  # fmt: skip
        return out

    def binding(self) -> Goal | None:
        """The goal that binds the tuned design: the failing hard goal with the highest score, else the failing soft
        goal with the highest score; None when every goal passes."""
        failing = [g for g in self.goals if not goal_passed(g, self.tuned.values[g.name], self.tuned.stable)]
        if not failing:
            return None
        return max(failing, key=lambda g: (g.hard, goal_score(g, self.tuned.values[g.name], self.tuned.stable)))

    def message(self) -> str:
        """One line: every requirement met, or the binding goal with its value and limit."""
        g = self.binding()
        n = sum(goal_passed(x, self.tuned.values[x.name], self.tuned.stable) for x in self.goals)
        if g is None:
            return f"all {len(self.goals)} requirements met"
        v = self.tuned.values[g.name]
        unit = "" if g.unit == "-" else f" {g.unit}"
        return (f"{len(self.goals) - n} of {len(self.goals)} requirements not met; the binding goal is {g.name} "
                f"({'hard' if g.hard else 'soft'}): {g.shown(v):.4g}{unit}, limit {g.shown(g.limit):.4g}{unit}"
                + (f" (worst on {self.tuned.worst[g.name]})" if self.robust else ""))  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        """The ``fwctl tune --json`` document."""
        doc: dict[str, Any] = {
            "aircraft": self.aircraft, "controller": self.controller,
            "parameters": {p.name: {"before": p.value, "after": self.after[p.name], "unit": p.unit,
                                    "active": p.name in self.active, "lower": p.lower, "upper": p.upper}
                           for p in self.parameters},
            "requirements": self.rows(),
            "evaluations": self.search.evaluations, "seconds": self.seconds, "cpu_seconds": self.cpu_seconds,
            "objective": {"before": self.search.objective_start, "after": self.search.objective},
            "stopped": self.search.stopped, "restarts": self.search.restarts,
            "compute_delay": self.compute_delay, "requirement_files": list(self.sources),
            "passed": {"before": sum(r["pass_before"] for r in self.rows()),
                       "after": sum(r["pass_after"] for r in self.rows()), "of": len(self.goals)},
            "binding": None if self.binding() is None else self.binding().name,  # type: ignore[union-attr]
            "message": self.message(),
        }  # fmt: skip
        if self.robust:
            doc["worst_case"] = {
                "perturbed": self.robust, "evaluated_on": self.plants, "spread": ROBUST_SPREAD, "seed": ROBUST_SEED,
                "trim_failures": self.robust + 1 - self.plants,
                "requirements": {g.name: {"nominal_before": _num(g.shown(self.before.nominal[g.name])),
                                          "nominal_after": _num(g.shown(self.tuned.nominal[g.name])),
                                          "worst_before": _num(g.shown(self.before.values[g.name])),
                                          "worst_after": _num(g.shown(self.tuned.values[g.name])),
                                          "worst_on_before": self.before.worst[g.name],
                                          "worst_on_after": self.tuned.worst[g.name]} for g in self.goals},
            }  # fmt: skip
        return doc


def _num(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def perturbed_plants(ac: Any, tp: Any, n: int, seed: int = ROBUST_SEED, spread: float = ROBUST_SPREAD
                     ) -> list[Plant]:  # fmt: skip
    """The perturbed aircraft of a Monte-Carlo draw at the condition of ``tp``, linearized (module docstring).

    Parameters
    ----------
    ac : Aircraft
        Nominal aircraft.
    tp : TrimPoint
        Design trim (airspeed [m/s], flight-path angle [rad], altitude [m]).
    n : int
        Perturbed aircraft drawn (>= 0).
    seed : int
        Campaign seed.
    spread : float
        Relative spread [-] (:func:`fwctl.model.perturb.perturbation`).
    """
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.perturb import aero_fields, perturbation, perturbed_aircraft
    from fwctl.model.trim import TrimError, trim

    draw = perturbation(spread, aero_fields(ac))
    out = []
    for i, child in enumerate(np.random.SeedSequence(int(seed)).spawn(int(n))):
        rng = np.random.default_rng(child)
        rng.integers(0, 2**63, dtype=np.int64)  # the run's gust seed, drawn first as a campaign draws it
        params = draw(rng)
        try:
            pac = perturbed_aircraft(ac, params)
            m = Model(pac)
            ptp = trim(m, tp.Va, gamma=tp.gamma, R=tp.R, altitude=tp.altitude)
        except (TrimError, ValueError):
            continue
        out.append(Plant(f"run{i:06d}", pac, linearize(m, ptp)))
    return out


def _points(lm: Any) -> dict[str, tuple[str, ...]]:
    acts = tuple(lm.actuators)
    cascades = tuple(p for p in lm.loops if p not in ACTUATORS and p in CASCADES)
    return {"margin": acts + cascades, "actuator": acts, "cascade": cascades, "reference": tuple(CHANNELS)}


def tune_design(
    ac: Any,
    controller: str,
    *,
    requirements: Requirements | None = None,
    robust: int = 0,
    compute_delay: bool = False,
    va: float | None = None,
    altitude: float | None = None,
    gamma: float = 0.0,
    max_evaluations: int = 400,
    max_seconds: float = 45.0,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    only: Sequence[str] | None = None,
    scheduled: bool = False,
) -> TuneReport:
    """Tune a built-in design of ``ac`` to its requirements (module docstring).

    Parameters
    ----------
    ac : Aircraft
        Aircraft (its ``[design.<controller>]`` choices are the starting design).
    controller : {"pid", "lqr", "mpc"}
        The design.
    requirements : Requirements, optional
        Default :func:`~fwctl.design.tuning.requirements.load_requirements` of ``ac``.
    robust : int
        Perturbed aircraft the goals must also hold on (0: the nominal one only).
    compute_delay : bool
        One sample of computation delay in the loop, and the MPC compensating it (as ``fwctl compare`` flies).
    va, altitude : float, optional
        Design airspeed [m/s] and altitude [m]; default the aircraft file's ``[cruise]``.
    gamma : float
        Design flight-path angle [rad].
    max_evaluations : int
        Evaluation budget of the search.
    max_seconds : float
        Time budget of the search [s], in CPU time of this process (:func:`fwctl.design.tuning.optimizer.tune`).
    seed : int
        Seed of the search's restarts.
    progress : callable, optional
        Receives progress lines.
    only : sequence of str, optional
        Tune only these parameters (the others stay as they are); default every candidate.
    scheduled : bool
        Tune the scheduled design (``make_controller(..., scheduled=True)``) over its grid: the goals must hold at
        every point of the aircraft's ``[design.schedule]`` grid (:func:`fwctl.design.schedule.schedule_grid`), the
        design flown there (the PID scaled at that airspeed, the LQR designed there with the tuned weights); the
        design condition first.

    Raises
    ------
    ValueError
        An unknown controller, a negative ``robust``, a name of ``only`` that is no candidate parameter.
    """
    from fwctl.design.analysis.loops import loop_model
    from fwctl.design.registry import make_controller
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.trim import trim

    if controller not in TUNABLE:
        raise ValueError(f"fwctl tune tunes {', '.join(TUNABLE)}, not {controller!r}")
    if isinstance(robust, bool) or not isinstance(robust, int) or robust < 0:
        raise ValueError(f"robust must be a non-negative number of perturbed aircraft, got {robust!r}")
    say = progress or (lambda s: None)
    t0, c0 = time.perf_counter(), time.process_time()
    req = requirements if requirements is not None else load_requirements(ac)
    model = Model(ac)
    tp = trim(
        model,
        ac.cruise.Va if va is None else va,
        gamma=gamma,
        altitude=ac.cruise.altitude if altitude is None else altitude,
    )
    lin = linearize(model, tp)
    dlin = lin  # the LQR / MPC are designed on it, as fwctl analyze designs them
    ctrl0 = make_controller(controller, ac, tp, model=model, lin=lin, delay_compensation=compute_delay,
                            **({"scheduled": True} if scheduled else {}))  # fmt: skip
    here = (float(tp.Va), float(tp.altitude)) if scheduled else None
    plants = [Plant("nominal", ac, lin, here)]
    if scheduled:
        from fwctl.design.registry import grid_trim
        from fwctl.design.schedule import schedule_grid

        for v, h in schedule_grid(ac).points:
            if (v, h) != here:
                plants.append(Plant(f"grid va {v:g} m/s, h {h:g} m", ac, linearize(model, grid_trim(ac, model, v, h)),
                                    (v, h)))  # fmt: skip
    if robust:
        say(f"trimming and linearizing {robust} perturbed aircraft")
        plants += perturbed_plants(ac, tp, robust)
    lm = loop_model(ctrl0, lin, compute_delay=compute_delay, ac=ac)
    ev = Evaluator(plants, req, _points(lm), compute_delay=compute_delay)  # analyze's grid: before and after
    goals = ev.goals
    settings = settings_of(ctrl0, ac, tp)
    params = tunable_parameters(settings)
    if only is not None:
        valid = [p.name for p in params]
        if bad := [n for n in only if n not in valid]:
            raise ValueError(f"unknown parameter(s) {bad} of the {controller}; valid: {', '.join(valid)}")
        params = tuple(p for p in params if p.name in only)

    def objective(values: dict[str, float]) -> tuple[float, Any]:
        e = search(build(ctrl0, ac, tp, dlin, values))
        sig = [e.values[g.name] for g in goals] + [float(e.stable)]
        return score(goals, e.values, e.stable), np.array(sig, dtype=float)

    def signature(values: dict[str, float]) -> Any:
        blocks = loop_model(build(ctrl0, ac, tp, dlin, values), lin, compute_delay=compute_delay, ac=ac).blocks
        return np.concatenate([np.ravel(np.asarray(m, dtype=float)) for b in blocks for m in (b.A, b.B, b.C, b.D)])

    before = ev(ctrl0, every=True)
    searched = plants
    if len(plants) > 1 + SEARCH_PLANTS:  # the search on the nominal and the perturbed aircraft worst at the start
        scores = [score(goals, vals, ok) for vals, ok in before.per_plant[1:]]
        ranked = [plants[1 + i] for i in np.argsort(scores, kind="stable")[::-1]]
        searched = [plants[0], *ranked[:SEARCH_PLANTS]]
        say(
            f"searching on the nominal aircraft and the {SEARCH_PLANTS} perturbed ones worst at the start: "
            + ", ".join(p.label for p in searched[1:])
        )
    search = Evaluator(searched, req, _points(lm), compute_delay=compute_delay, n_freq=SEARCH_FREQUENCIES)
    say(
        f"{ac.name} {controller}: {len(goals)} goals, {len(params)} candidate parameters, {len(plants)} aircraft; "
        f"{sum(goal_passed(g, before.values[g.name], before.stable) for g in goals)} goals met at the start"
    )
    res = tune(
        objective,
        params,
        max_evaluations=max_evaluations,
        max_seconds=max_seconds,
        seed=seed,
        progress=say,
        signature=signature,
    )
    tuned_ctrl = build(ctrl0, ac, tp, dlin, res.values)
    after = ev(tuned_ctrl)
    if score(goals, after.values, after.stable) > score(goals, before.values, before.stable):  # keep the better
        res = TuneResult({p.name: p.value for p in params}, res.objective_start, res.objective_start, res.active,
                         res.evaluations, res.seconds, res.restarts, res.stopped)  # fmt: skip
        after = before
    choices = dict(ac.design.for_controller(controller))
    choices.update({k: v for k, v in res.values.items() if k in res.active})
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    say(f"{res.evaluations} evaluations in {seconds:.1f} s ({cpu:.1f} s CPU; {res.stopped})")
    return TuneReport(aircraft=ac.name, controller=controller, parameters=params, after=res.values,
                      active=res.active, goals=goals, before=before, tuned=after, search=res, seconds=seconds,
                      cpu_seconds=cpu, robust=robust, plants=len(plants), compute_delay=compute_delay,
                      sources=req.sources, design_sections={controller: choices})  # fmt: skip
