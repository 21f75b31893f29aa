"""Margins of a scheduled design and of the fixed cruise design side by side across the envelope (``fwctl analyze
--envelope``, issue 26 item 3).

The fixed design is made once at the aircraft's ``[cruise]`` condition (level flight); the scheduled one
(:func:`fwctl.design.registry.make_controller` with ``scheduled=True``) is made there too and flown as its
schedule gives it at each condition: the PID's gain table and the LQR frozen at their interpolated designs
(:meth:`fwctl.design.schedule_pid.ScheduledPIDController.frozen`,
:meth:`fwctl.design.schedule_lqr.ScheduledLQRController.frozen`; the PID with ``pid = "scaling"``: its inner loops
scaled at that airspeed), the MPC as the nearest grid point's design. Both are analysed with
:func:`fwctl.studies.envelope_margins.margin_point` on the aircraft linearized at every point of a grid and at
every midpoint between the scheduled design's grid points (:meth:`fwctl.design.schedule.ScheduleGrid.midpoints`).
A controller without a scheduled design is analysed fixed only.

The points are analysed in ``workers`` processes (forked: each inherits the designs and the model).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from fwctl.design.registry import SCHEDULED, make_controller
from fwctl.design.schedule import ScheduleGrid, schedule_grid
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.params import Aircraft
from fwctl.model.trim import trim
from fwctl.studies.envelope_margins import EnvelopeMargins, MarginPoint, linearized_point, margin_point

__all__ = ["ScheduleMargins", "SchedulePoint", "schedule_margins"]


def _brief(p: MarginPoint) -> dict[str, Any]:
    d = p.as_dict()
    return {k: d[k] for k in ("analysed", "requirements_pass", "failed", "min_disk_alpha", "Ms", "note")}


@dataclass(frozen=True)
class SchedulePoint:
    """One condition analysed.

    Attributes
    ----------
    va, altitude : float
        Airspeed [m/s] and altitude [m].
    design_point : bool
        A point of the scheduled design's grid (for the PID's airspeed scaling, which needs no grid, and a fixed-only
        controller: the cruise condition).
    midpoint : bool
        A midpoint between design points.
    scheduled : MarginPoint or None
        The scheduled design there (None for a controller without one).
    fixed : MarginPoint
        The fixed cruise design there.
    """

    va: float
    altitude: float
    design_point: bool
    midpoint: bool
    scheduled: MarginPoint | None
    fixed: MarginPoint

    def to_json(self) -> dict[str, Any]:
        """``{"va", "altitude", "design_point", "midpoint", "requirements_pass", "min_disk_alpha", "Ms", "failed",
        "analysed", "note"}`` of the scheduled design (of the fixed one for a fixed-only controller) and ``"fixed"``:
        the fixed cruise design's beside it."""
        main = self.scheduled if self.scheduled is not None else self.fixed
        out: dict[str, Any] = {"va": self.va, "altitude": self.altitude, "design_point": self.design_point,
                               "midpoint": self.midpoint} | _brief(main)  # fmt: skip
        if self.scheduled is not None:
            out["fixed"] = {"design_point": self.fixed.design_point} | _brief(self.fixed)
        return out


@dataclass(frozen=True)
class ScheduleMargins:
    """The scheduled and the fixed design over the envelope.

    Attributes
    ----------
    aircraft, controller : str
        Names.
    grid : ScheduleGrid or None
        The scheduled design's grid (None: a fixed-only controller).
    cruise : tuple of float
        The fixed design's condition (airspeed [m/s], altitude [m]).
    points : tuple of SchedulePoint
        The grid points (altitude outermost, airspeed innermost), then the midpoints.
    va, altitude : tuple of float
        The grid's axes [m/s, m].
    compute_delay : bool
        Analysed with one sample of computation delay.
    """

    aircraft: str
    controller: str
    grid: ScheduleGrid | None
    cruise: tuple[float, float]
    points: tuple[SchedulePoint, ...]
    va: tuple[float, ...] = ()
    altitude: tuple[float, ...] = ()
    compute_delay: bool = False

    def envelope_margins(self) -> tuple[EnvelopeMargins, ...]:
        """The grid points (not the midpoints) as :class:`~fwctl.studies.envelope_margins.EnvelopeMargins` (level
        flight): the fixed design's, then the scheduled one's (controller ``<name>-scheduled``), for the margin maps
        of :func:`fwctl.plotting.envelope_map.save_margin_figure`."""
        grid = self.points[: len(self.va) * len(self.altitude)]
        design = {"va": self.cruise[0], "altitude": self.cruise[1], "gamma": 0.0}
        out = [EnvelopeMargins(self.aircraft, self.controller, design, self.va, self.altitude, (0.0,),
                               tuple(p.fixed for p in grid), self.compute_delay)]  # fmt: skip
        if self.grid is not None:
            out.append(EnvelopeMargins(self.aircraft, f"{self.controller}-scheduled", design, self.va, self.altitude,
                                       (0.0,), tuple(p.scheduled for p in grid if p.scheduled is not None),
                                       self.compute_delay))  # fmt: skip
        return tuple(out)

    def to_json(self) -> dict[str, Any]:
        """The ``envelope`` summary of ``fwctl analyze --envelope --json`` (its ``points`` are separate)."""
        ok = [p for p in self.points if p.fixed.analysed]
        out: dict[str, Any] = {
            "controller": self.controller, "scheduled": self.grid is not None,
            "fixed_design_point": {"va": self.cruise[0], "altitude": self.cruise[1]}, "analysed": len(ok),
            "passed_fixed": sum(bool(p.fixed.requirements_pass) for p in ok), "compute_delay": self.compute_delay,
        }  # fmt: skip
        if self.grid is not None:
            out["design_grid"] = {"va": list(self.grid.va), "altitude": list(self.grid.altitude), "tau": self.grid.tau}
            out["passed_scheduled"] = sum(bool(p.scheduled and p.scheduled.requirements_pass) for p in ok)
        return out


#: What a forked worker analyses with, set before the fork.
_SHARED: dict[str, Any] = {}


def _point(ac: Aircraft, model: Model, name: str, fixed: Any, sched: Any, va: float, h: float,
           design: tuple[float, float, float], compute_delay: bool
           ) -> tuple[MarginPoint | None, MarginPoint]:  # fmt: skip
    here = linearized_point(model, va, h, 0.0)  # one trim, linearization and plant for both designs
    b = margin_point(ac, model, fixed, name, va, h, 0.0, design, compute_delay, linearized=here)
    if sched is None:
        return None, b
    ctrl = sched.frozen(va, h) if hasattr(sched, "frozen") else sched
    return margin_point(ac, model, ctrl, name, va, h, 0.0, design, compute_delay, linearized=here), b


def _work(cond: tuple[float, float]) -> tuple[MarginPoint | None, MarginPoint]:
    s = _SHARED
    return _point(s["ac"], s["model"], s["name"], s["fixed"], s["sched"], *cond, s["design"], s["compute_delay"])


def schedule_margins(
    ac: Aircraft,
    controller: str,
    va: Sequence[float] | None = None,
    altitude: Sequence[float] | None = None,
    *,
    model: Model | None = None,
    workers: int | None = None,
    compute_delay: bool = False,
    midpoints: bool = True,
) -> ScheduleMargins:
    """The scheduled and the fixed cruise design of ``controller`` analysed over va x altitude and the midpoints.

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    controller : str
        ``pid``, ``lqr``, ``mpc`` (both designs) or another controller (fixed only).
    va, altitude : sequence of float, optional
        The grid [m/s, m]; default the scheduled design's grid (for the MPC, the default one of
        :func:`fwctl.design.schedule.schedule_grid`).
    model : Model, optional
        The aircraft's model.
    workers : int, optional
        Processes (default the CPUs available, at most 4; 1: this process).
    compute_delay : bool
        One sample of computation delay at the actuators (the MPC compensating it).
    midpoints : bool
        Also analyse the midpoints between the design grid's points (default); False: the grid alone.
    """
    model = Model(ac) if model is None else model
    grid = schedule_grid(ac)
    cruise = (float(ac.cruise.Va), float(ac.cruise.altitude))
    tp = trim(model, cruise[0], altitude=cruise[1])
    fixed = make_controller(controller, ac, tp, model=model, lin=linearize(model, tp), delay_compensation=compute_delay)
    sched = None
    n = min(len(os.sched_getaffinity(0)), 4) if workers is None else max(1, int(workers))
    if controller == "pid" and grid.pid == "table":  # the gain table's points designed in parallel (then cached)
        from fwctl.design.pid_design import pid_design_for
        from fwctl.design.registry import DEFAULT_DT, grid_trim
        from fwctl.design.schedule_pid import design_table

        design_table(ac, model, grid, DEFAULT_DT["pid"], pid_design_for(ac), grid_trim, workers=n)
    if controller in SCHEDULED:
        sched = make_controller(controller, ac, tp, model=model, delay_compensation=compute_delay, scheduled=True)
    vas = tuple(float(v) for v in (grid.va if va is None else va))
    alts = tuple(float(h) for h in (grid.altitude if altitude is None else altitude))
    conds = [(v, h) for h in alts for v in vas]
    mids = [c for c in grid.midpoints() if c not in conds] if midpoints else []
    design = (*cruise, 0.0)
    everything = conds + mids
    if n == 1 or len(everything) < 4 or "fork" not in multiprocessing.get_all_start_methods():
        res = [_point(ac, model, controller, fixed, sched, v, h, design, compute_delay) for v, h in everything]
    else:
        _SHARED.update(ac=ac, model=model, name=controller, fixed=fixed, sched=sched, design=design,
                       compute_delay=compute_delay)  # fmt: skip
        try:
            with ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("fork")) as pool:
                res = list(pool.map(_work, everything, chunksize=max(1, len(everything) // (4 * n))))
        finally:
            _SHARED.clear()
    on_grid = set(grid.points) if hasattr(sched, "frozen") else {cruise}  # the PID's scaling has no grid
    points = tuple(SchedulePoint(v, h, (v, h) in on_grid, k >= len(conds), s, f)
                   for k, ((v, h), (s, f)) in enumerate(zip(everything, res, strict=True)))  # fmt: skip
    return ScheduleMargins(
        ac.name, controller, grid if sched is not None else None, cruise, points, vas, alts, compute_delay
    )
