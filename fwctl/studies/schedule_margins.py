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

The points are analysed in two sets of ``workers`` forked processes: the first, forked as soon as the fixed design
exists, analyses it (after designing the points of a gain table that is not cached yet); the second, forked once
this process has made the scheduled design meanwhile, analyses that one. Each analysis refines only what a point
reports (``analyze(..., detail="margins")``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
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


#: What the forked workers analyse with, set before each fork (the scheduled design only before the second pool's).
_SHARED: dict[str, Any] = {}


def _point(ac: Aircraft, model: Model, name: str, ctrl: Any, va: float, h: float, design: tuple[float, float, float],
           compute_delay: bool, scheduled: bool) -> MarginPoint:  # fmt: skip
    """One design at one condition: the fixed one, or the scheduled one frozen there."""
    here = linearized_point(model, va, h, 0.0)
    if scheduled and hasattr(ctrl, "frozen") and not isinstance(here, Exception):
        ctrl = ctrl.frozen(va, h)
    return margin_point(ac, model, ctrl, name, va, h, 0.0, design, compute_delay, linearized=here)


def _work(task: tuple[str, Any]) -> Any:
    """A worker's task: ``("table", k)`` a gain-table point's design, ``("fixed" | "scheduled", (va, h))`` an
    analysis."""
    kind, arg = task
    s = _SHARED
    if kind == "table":
        return s["table"].point(arg)
    return _point(s["ac"], s["model"], s["name"], s[kind], *arg, s["design"], s["compute_delay"], kind == "scheduled")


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
    meanwhile: Callable[[Any, Any], Any] | None = None,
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
    meanwhile : callable, optional
        ``meanwhile(fixed, scheduled)``, called in this process with the two designs (``scheduled`` None for a
        controller without one) once every analysis is under way: work of the caller's (``fwctl analyze``'s own
        analysis at cruise) done while the workers analyse.

    Notes
    -----
    The fixed design is made first and the workers analysing it are forked at once; with the gain-table PID
    whose table is not cached, the table's points are designed first in the same processes
    (:class:`fwctl.design.schedule_pid.TableDesign`). Meanwhile this process makes the scheduled design (from the
    table), then forks a second set of workers for its analyses. Every task is handed out one at a time, so no
    worker idles while another has a queue. The points' trims and linearizations are made in the worker analysing
    them (about 2 ms each).
    """
    model = Model(ac) if model is None else model
    grid = schedule_grid(ac)
    cruise = (float(ac.cruise.Va), float(ac.cruise.altitude))
    tp = trim(model, cruise[0], altitude=cruise[1])
    fixed = make_controller(controller, ac, tp, model=model, lin=linearize(model, tp), delay_compensation=compute_delay)
    n = min(len(os.sched_getaffinity(0)), 4) if workers is None else max(1, int(workers))
    vas = tuple(float(v) for v in (grid.va if va is None else va))
    alts = tuple(float(h) for h in (grid.altitude if altitude is None else altitude))
    conds = [(v, h) for h in alts for v in vas]
    mids = [c for c in grid.midpoints() if c not in conds] if midpoints else []
    design = (*cruise, 0.0)
    everything = conds + mids
    table = None
    if controller == "pid" and grid.pid == "table":  # the gain table's points, designed in the workers if not cached
        from fwctl.design.pid_design import pid_design_for
        from fwctl.design.registry import DEFAULT_DT, grid_trim
        from fwctl.design.schedule_pid import TableDesign

        table = TableDesign(ac, model, grid, DEFAULT_DT["pid"], pid_design_for(ac), grid_trim)
        if table.cached() is not None:
            table = None

    def scheduled_design() -> Any:
        if controller not in SCHEDULED:
            return None
        return make_controller(controller, ac, tp, model=model, delay_compensation=compute_delay, scheduled=True)

    fork = "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon
    if n == 1 or len(everything) < 4 or not fork:
        if table is not None:
            table.finish([table.point(k) for k in range(len(grid.points))])
        sched = scheduled_design()
        if meanwhile is not None:
            meanwhile(fixed, sched)
        fx = [_point(ac, model, controller, fixed, v, h, design, compute_delay, False) for v, h in everything]
        sc = [None if sched is None else _point(ac, model, controller, sched, v, h, design, compute_delay, True)
              for v, h in everything]  # fmt: skip
    else:
        sched, fx, sc = _in_workers(n, everything, table, scheduled_design, meanwhile,
                                    dict(ac=ac, model=model, name=controller, fixed=fixed, design=design,
                                         compute_delay=compute_delay))  # fmt: skip
    on_grid = set(grid.points) if hasattr(sched, "frozen") else {cruise}  # the PID's scaling has no grid
    points = tuple(SchedulePoint(v, h, (v, h) in on_grid, k >= len(conds), s, f)
                   for k, ((v, h), s, f) in enumerate(zip(everything, sc, fx, strict=True)))  # fmt: skip
    return ScheduleMargins(
        ac.name, controller, grid if sched is not None else None, cruise, points, vas, alts, compute_delay
    )


def _in_workers(n: int, conds: list[tuple[float, float]], table: Any, scheduled_design: Callable[[], Any],
                meanwhile: Callable[[Any, Any], Any] | None, shared: dict[str, Any]
                ) -> tuple[Any, list[MarginPoint], list[MarginPoint | None]]:  # fmt: skip
    """:func:`schedule_margins`'s work in two sets of ``n`` forked workers: the first (forked with the fixed design)
    designs the missing gain table's points, then analyses the fixed design; the second (forked once this process
    has made the scheduled design) analyses the scheduled one."""
    ctx = multiprocessing.get_context("fork")
    pools: list[ProcessPoolExecutor] = []
    try:
        _SHARED.update(shared, table=table)
        first = ProcessPoolExecutor(max_workers=n, mp_context=ctx)
        pools.append(first)
        table_jobs = [] if table is None else [first.submit(_work, ("table", k)) for k in range(len(table.grid.points))]
        fixed_jobs = [first.submit(_work, ("fixed", c)) for c in conds]
        if table is not None:
            table.finish([f.result() for f in table_jobs])
        sched = scheduled_design()
        sched_jobs: list[Any] = []
        if sched is not None:
            _SHARED["scheduled"] = sched
            second = ProcessPoolExecutor(max_workers=n, mp_context=ctx)
            pools.append(second)
            sched_jobs = [second.submit(_work, ("scheduled", c)) for c in conds]
        if meanwhile is not None:
            meanwhile(shared["fixed"], sched)
        fx = [f.result() for f in fixed_jobs]
        sc = [f.result() for f in sched_jobs] if sched_jobs else [None] * len(conds)
    except BaseException:
        for p in pools:
            p.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        _SHARED.clear()
    for p in pools:
        p.shutdown()
    return sched, fx, sc
