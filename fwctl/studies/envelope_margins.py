"""Margins of a fixed design across the envelope (``fwctl envelope --controller``, issue 26 item 3).

A design is made once, at the aircraft's cruise condition (the file's ``[cruise]`` airspeed and altitude, level
flight: the design every other command flies), and analysed at every grid point of the envelope map
(:mod:`fwctl.studies.envelope_map`; not :mod:`fwctl.design.envelope`) with
:func:`fwctl.design.analysis.report.analyze` on the aircraft linearized at that point: the loop the cruise
design would close there. Per point: whether the design meets every requirement of ``fwctl analyze`` (margins
at the actuator inputs and the cascade break points, Ms, closed-loop damping, stability), which ones it misses,
the worst disk margin over the actuator loops (``min_disk_alpha``), the simultaneous disk margin, Ms and the
smallest classical gain and phase margins. A grid point whose trim is infeasible
(:func:`fwctl.studies.envelope_map.map_point`) is not analysed: no closed loop flies there.

With ``local=True`` the controller is instead designed anew at every grid point and analysed there: the
frozen-point limit of a design scheduled on the grid (a gain table at its own points), beside which the fixed
cruise design is judged; where the local design passes and the cruise design fails, scheduling would help.

The points are analysed in ``workers`` processes (forked: each inherits the design and the model).
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from fwctl.design.analysis.loops import ACTUATORS
from fwctl.design.analysis.report import analyze
from fwctl.design.registry import make_controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimError, trim

__all__ = ["ANALYZABLE", "EnvelopeMargins", "MarginPoint", "envelope_margins", "margin_point", "linearized_point"]

#: Built-in controllers with a linear model.
ANALYZABLE = ("pid", "lqr", "mpc")


@dataclass(frozen=True)
class MarginPoint:
    """The cruise design analysed at one grid point.

    Attributes
    ----------
    va, altitude, gamma : float
        Airspeed [m/s], altitude [m], flight-path angle [rad].
    design_point : bool
        The grid point is the design condition.
    analysed : bool
        The trim there is feasible and the analysis ran.
    requirements_pass : bool or None
        Every requirement met (None when not analysed).
    failed : tuple of str
        The requirements missed.
    stable : bool or None
        Closed-loop stability.
    min_disk_alpha : float or None
        Smallest disk margin alpha [-] over the actuator loops (loop at a time).
    simultaneous_alpha : float or None
        Disk margin alpha [-] for simultaneous variations at every actuator input.
    Ms : float or None
        Input sensitivity peak [-].
    min_abs_gain_margin_db, min_abs_phase_margin_deg : float or None
        Smallest |gain margin| [dB] and |phase margin| [deg] over the actuator loops (``inf`` if unbounded).
    note : str
        Why the point was not analysed.
    """

    va: float
    altitude: float
    gamma: float
    design_point: bool
    analysed: bool
    requirements_pass: bool | None = None
    failed: tuple[str, ...] = ()
    stable: bool | None = None
    min_disk_alpha: float | None = None
    simultaneous_alpha: float | None = None
    Ms: float | None = None
    min_abs_gain_margin_db: float | None = None
    min_abs_phase_margin_deg: float | None = None
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (an unbounded margin as None)."""

        def num(v: float | None) -> float | None:
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "va": self.va, "altitude": self.altitude, "gamma": self.gamma, "design_point": self.design_point,
            "analysed": self.analysed, "requirements_pass": self.requirements_pass, "failed": list(self.failed),
            "stable": self.stable, "min_disk_alpha": num(self.min_disk_alpha),
            "simultaneous_alpha": num(self.simultaneous_alpha), "Ms": num(self.Ms),
            "min_abs_gain_margin_db": num(self.min_abs_gain_margin_db),
            "min_abs_phase_margin_deg": num(self.min_abs_phase_margin_deg), "note": self.note,
        }  # fmt: skip


@dataclass(frozen=True)
class EnvelopeMargins:
    """One design's margins over the grid.

    Attributes
    ----------
    aircraft, controller : str
        Names.
    design : dict or None
        The design condition ``{"va" [m/s], "altitude" [m], "gamma" [rad]}``; None for designs made at every grid
        point (``local``).
    va, altitude, gamma : tuple of float
        The grid (as :class:`~fwctl.studies.envelope_map.EnvelopeMap`).
    points : tuple of MarginPoint
        Altitude outermost, then flight-path angle, airspeed innermost.
    compute_delay : bool
        Analysed with one sample of computation delay at the actuators.
    """

    aircraft: str
    controller: str
    design: dict[str, float] | None
    va: tuple[float, ...]
    altitude: tuple[float, ...]
    gamma: tuple[float, ...]
    points: tuple[MarginPoint, ...]
    compute_delay: bool = False

    def to_json(self) -> dict[str, Any]:
        """The ``margins`` entry of ``fwctl envelope --controller C --json`` (SI units, radians)."""
        analysed = [p for p in self.points if p.analysed]
        return {
            "controller": self.controller,
            "design": "local" if self.design is None else "cruise",
            "design_point": None if self.design is None else dict(self.design),
            "compute_delay": self.compute_delay,
            "analysed": len(analysed),
            "passed": sum(bool(p.requirements_pass) for p in analysed),
            "points": [p.as_dict() for p in self.points],
        }


def margin_point(ac: Aircraft, model: Model, ctrl: Any, name: str, va: float, altitude: float, gamma: float,
                 design: tuple[float, float, float] | None, compute_delay: bool = False, *,
                 linearized: tuple[Any, Any] | None = None) -> MarginPoint:  # fmt: skip
    """Analyse the design ``ctrl`` (None: a design of ``name`` made here) on the aircraft linearized at one
    condition.

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    model : Model
        Its model.
    ctrl : controller or None
        The design (made at ``design``); None designs controller ``name`` at this condition (a local design).
    name : str
        Its name in the analysis (and the controller designed when ``ctrl`` is None).
    va : float
        Airspeed [m/s].
    altitude : float
        Altitude [m].
    gamma : float
        Flight-path angle [rad].
    design : tuple of float or None
        The design condition (va [m/s], altitude [m], gamma [rad]); None for a local design.
    compute_delay : bool
        Analyse with one controller sample of computation delay at the actuators (``fwctl analyze
        --compute-delay``), a local MPC designed to compensate it.
    linearized : tuple, optional
        The trim at this condition and its linearization (:func:`linearized_point`) if already computed (several
        designs analysed at one point share them); a :class:`~fwctl.model.trim.TrimError` in their place: the point
        is infeasible.
    """
    at_design = design is None or (va, altitude, gamma) == tuple(design)
    got = linearized_point(model, va, altitude, gamma) if linearized is None else linearized
    if isinstance(got, TrimError):
        return MarginPoint(va, altitude, gamma, at_design, False, note=f"no feasible trim: {got}")
    tp, lin = got
    if ctrl is None:
        ctrl = make_controller(name, ac, tp, model=model, lin=lin, delay_compensation=compute_delay)
    an = analyze(ac, lin, ctrl, labels=False, name=name, compute_delay=compute_delay, detail="margins")
    acts = [lr for lr in an.loops if lr.break_point in ACTUATORS]
    return MarginPoint(
        va, altitude, gamma, at_design, True, requirements_pass=not an.failed(),
        failed=tuple(r.name for r in an.failed()), stable=an.stable,
        min_disk_alpha=min(lr.disk.alpha for lr in acts), simultaneous_alpha=an.simultaneous.alpha, Ms=an.Ms,
        min_abs_gain_margin_db=min(abs(lr.margins.gain_margin_db) for lr in acts),
        min_abs_phase_margin_deg=min(abs(lr.margins.phase_margin_deg) for lr in acts),
    )  # fmt: skip


def linearized_point(model: Model, va: float, altitude: float, gamma: float) -> tuple[Any, Any] | TrimError:
    """The trim at one condition and its linearization, or the :class:`~fwctl.model.trim.TrimError` that says why
    there is none (airspeed [m/s], altitude [m], flight-path angle [rad])."""
    try:
        tp = trim(model, va, gamma=gamma, altitude=altitude)
    except TrimError as exc:
        return exc
    return tp, linearize(model, tp)


#: What a forked worker analyses with: (aircraft, model, design, name, design condition), set before the fork.
_SHARED: dict[str, Any] = {}


def _work(cond: tuple[float, float, float]) -> MarginPoint:
    s = _SHARED
    return margin_point(s["ac"], s["model"], s["ctrl"], s["name"], *cond, s["design"], s["compute_delay"])


def envelope_margins(
    ac: Aircraft,
    controller: str,
    va: Sequence[float],
    altitude: Sequence[float],
    gamma: Sequence[float],
    *,
    model: Model | None = None,
    workers: int | None = None,
    compute_delay: bool = False,
    local: bool = False,
) -> EnvelopeMargins:
    """The cruise design of ``controller`` analysed at every point of the grid va x altitude x gamma.

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    controller : str
        One of :data:`ANALYZABLE`.
    va : sequence of float
        Airspeeds [m/s].
    altitude : sequence of float
        Altitudes [m].
    gamma : sequence of float
        Flight-path angles [rad].
    model : Model, optional
        The aircraft's model (default: built).
    workers : int, optional
        Processes (default: the CPUs available, at most 4; 1 analyses in this process).
    compute_delay : bool
        One controller sample of computation delay at the actuators, and the MPC designed to compensate it, as
        ``fwctl analyze --compute-delay`` (and ``fwctl compare``) fly.
    local : bool
        Design the controller anew at every grid point instead of once at cruise: the frozen-point limit of a
        design scheduled on the grid (what a gain table gives at its own points), beside which the fixed cruise
        design is judged.

    Raises
    ------
    ValueError
        An unknown controller.
    """
    if controller not in ANALYZABLE:
        raise ValueError(f"unknown controller {controller!r} for the envelope margins; valid: {', '.join(ANALYZABLE)}")
    model = Model(ac) if model is None else model
    cruise = (float(ac.cruise.Va), float(ac.cruise.altitude), 0.0)
    design: tuple[float, float, float] | None = None if local else cruise
    ctrl = None
    if not local:
        tp = trim(model, cruise[0], gamma=cruise[2], altitude=cruise[1])
        ctrl = make_controller(controller, ac, tp, model=model, lin=linearize(model, tp),
                               delay_compensation=compute_delay)  # fmt: skip
    conds = [(float(v), float(h), float(g)) for h in altitude for g in gamma for v in va]
    n = min(len(os.sched_getaffinity(0)), 4) if workers is None else max(1, int(workers))
    if n == 1 or len(conds) < 4 or "fork" not in multiprocessing.get_all_start_methods():
        points = [margin_point(ac, model, ctrl, controller, *c, design, compute_delay) for c in conds]
    else:
        _SHARED.update(ac=ac, model=model, ctrl=ctrl, name=controller, design=design, compute_delay=compute_delay)
        try:
            ctx = multiprocessing.get_context("fork")
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
                points = list(pool.map(_work, conds, chunksize=max(1, len(conds) // (4 * n))))
        finally:
            _SHARED.clear()
    return EnvelopeMargins(
        ac.name, controller, None if design is None else {"va": design[0], "altitude": design[1], "gamma": design[2]},
        tuple(float(v) for v in va), tuple(float(h) for h in altitude), tuple(float(g) for g in gamma),
        tuple(points), compute_delay,
    )  # fmt: skip
