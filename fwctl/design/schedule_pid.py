"""The PID cascade scheduled as a gain table: designed at every grid point, its law's constants interpolated.

:func:`design_scheduled_pid` designs the PID cascade of :func:`fwctl.design.pid_design.design_pid` (the closed-loop
method of :mod:`fwctl.design.pid_loops` by default) at every point of a :class:`~fwctl.design.schedule.ScheduleGrid`,
each at its own straight-and-level still-air trim. A point whose design misses a requirement of ``fwctl analyze``
(:data:`fwctl.design.analysis.report.REQUIREMENTS`, analysed with the aircraft's servos and one sample of computation
delay, as the comparison flies) is re-designed with the more conservative choices of :data:`BACKOFF`, tried in
order, until one passes (:func:`design_point`); the point keeps the first that passes (or the one closest to passing).
Each point's law also feeds the climb rate of its altitude reference forward to the throttle, at the slope of that
point's climbing and descending trims (:func:`with_climb_feedforward`; ``[design.schedule] climb_feedforward``).
:func:`design_table` designs the whole table, in forked processes if asked, and keeps it in a disk cache keyed by
the hash of everything it depends on (:mod:`fwctl.design.table_cache`): a later process reads it in milliseconds.

:class:`ScheduledPIDController` flies the table as one law (:func:`fwctl.design.pid_law.scheduled_functions`,
compiled as the fixed PID's): at each sample the airspeed filter's airspeed and the altitude pass a first-order
low-pass of time constant ``tau`` (the scheduling variables, started at the measurement on the first sample after a
reset) and every design-dependent constant of the law (:data:`~fwctl.design.pid_law.INTERPOLATED`: gains, trim
feed-forward, prefilter, roll-off, washout and roll reference-model coefficients) is interpolated bilinearly on the
grid (held at its edge outside it). The integrators hold error integrals and the interpolated constants move only
as fast as the low-passed condition: the commands stay continuous across the table (bumpless).

Frozen at one condition the law is an ordinary PID whose constants are the interpolation there
(:meth:`ScheduledPIDGains.constants_at`, :meth:`ScheduledPIDController.frozen`): the analysis of the scheduled design
at a point is that PID's (the scheduling variables' own slow dynamics left out, as for the scheduled LQR).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design import pid_law
from fwctl.design.airspeed_filter import AirspeedFilterSettings
from fwctl.design.climb_feedforward import climb_throttle_gain
from fwctl.design.pid import PIDController
from fwctl.design.pid_design import PIDDesign, PIDDesignError, PIDGains, design_pid
from fwctl.design.schedule import ScheduleGrid, hat_weights
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimPoint

__all__ = ["BACKOFF", "FrozenPIDController", "PointDesign", "ScheduledPIDController", "ScheduledPIDGains",
           "TableDesign", "design_point", "design_scheduled_pid", "design_table", "violation",
           "with_climb_feedforward"]  # fmt: skip

FloatArray = NDArray[np.float64]

#: The re-designs tried at a grid point whose design misses a requirement, in order: factors on
#: :class:`~fwctl.design.pid_design.PIDDesign` fields (the aircraft's own choices times these). Slower airspeed loop
#: (``wn_V``: its coupling with the altitude loop through the phugoid), more pitch gain per error (``e_theta_max``:
#: the elevator headroom near stall), more gain margin in the inner loops (``gm_inner``), a weaker aileron-rudder
#: interconnect (``ari_fraction``), more phase margin in the inner loops (``pm_inner``), and their combinations.
BACKOFF: tuple[dict[str, float], ...] = (
    {"wn_V": 0.5},
    {"ari_fraction": 0.5},
    {"gm_inner": 1.25},
    {"e_theta_max": 0.5},
    {"e_theta_max": 0.3},
    {"wn_V": 0.5, "ari_fraction": 0.5},
    {"wn_V": 0.5, "gm_inner": 1.25},
    {"wn_V": 0.5, "pm_inner": 1.1},
    {"gm_inner": 1.25, "ari_fraction": 0.5},
    {"e_theta_max": 0.3, "wn_V": 0.5},
    {"wn_V": 0.25, "gm_inner": 1.25, "ari_fraction": 0.5},
)

_INTERPOLATED_GAINS = ("kp_phi", "kd_phi", "ki_phi", "k_ari", "kp_chi", "ki_chi", "kp_beta", "ki_beta", "k_r", "p_wo",
                       "kp_theta", "kd_theta", "K_theta_DC", "kp_h", "ki_h", "kp_V2", "ki_V2", "kp_V", "ki_V", "kd_h",
                       "w_rolloff", "w_throttle")  # fmt: skip


def violation(failed: Sequence[Any]) -> float:
    """How far a design misses its requirements: the sum over the failed ones (``Requirement``: ``value``, ``limit``)
    of ``|value - limit| / |limit|`` (1 for a limit of 0 or a value that is not finite) [-]; 0 when all pass."""
    out = 0.0
    for r in failed:
        v, lim = float(r.value), float(r.limit)
        if not math.isfinite(v) or lim == 0.0:
            out += 1.0
        else:
            out += abs(abs(v) - abs(lim)) / abs(lim)
    return out


@dataclass(frozen=True)
class PointDesign:
    """The design of one grid point.

    Attributes
    ----------
    va, altitude : float
        The point [m/s, m].
    gains : PIDGains
        The gains designed there.
    constants : dict
        The law's constants of that design at that point's trim (:data:`fwctl.design.pid_law.CONSTS` names).
    changes : dict
        The :data:`BACKOFF` factors the design was made with (empty: the aircraft's own choices).
    requirements_pass : bool
        Whether the design meets ``fwctl analyze``'s requirements there (with servos and the computation delay).
    failed : tuple of str
        The requirements it misses there.
    """

    va: float
    altitude: float
    gains: PIDGains
    constants: dict[str, float]
    changes: dict[str, float]
    requirements_pass: bool
    failed: tuple[str, ...] = ()


def _changed(base: PIDDesign, factors: dict[str, float]) -> PIDDesign:
    return dataclasses.replace(base, **{k: getattr(base, k) * f for k, f in factors.items()})


def design_point(ac: Aircraft, tp: TrimPoint, lin: Any, dt: float, base: PIDDesign,
                 airspeed_filter: AirspeedFilterSettings | None = None,
                 backoff: Sequence[dict[str, float]] | None = None) -> PointDesign:  # fmt: skip
    """The PID designed at one trim to ``fwctl analyze``'s requirements.

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    tp : TrimPoint
        The grid point's trim.
    lin : LinearModel
        Its linearization (the analysis's plant).
    dt : float
        Sample period [s].
    base : PIDDesign
        The aircraft's design choices.
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed filter the law flies (its constants are the table's shared ones).
    backoff : sequence of dict, optional
        The re-designs tried in order when ``base`` misses a requirement (default :data:`BACKOFF`).

    Returns
    -------
    PointDesign
        The first design that passes (analysed with the servos and one sample of computation delay), else the one
        of least :func:`violation`.
    """
    from fwctl.design.analysis.report import analyze

    backoff = BACKOFF if backoff is None else tuple(backoff)
    key = _key(ac, tp, dt, base, airspeed_filter, backoff)
    if key in _POINTS:  # an analysis and a flight of one process design the same table once
        return _POINTS[key]
    if len(_POINTS) >= 64:
        _POINTS.pop(next(iter(_POINTS)))
    _POINTS[key] = _design_point(ac, tp, lin, dt, base, airspeed_filter, backoff, analyze)
    return _POINTS[key]


_POINTS: dict[tuple, PointDesign] = {}


def _key(ac: Aircraft, tp: TrimPoint, dt: float, base: PIDDesign, airspeed_filter: Any,
         backoff: Sequence[dict[str, float]]) -> tuple:  # fmt: skip
    """The cache key of a point's design."""
    return (ac, np.asarray(tp.x).tobytes(), np.asarray(tp.u).tobytes(), float(dt), base, airspeed_filter,
            tuple(tuple(sorted(f.items())) for f in backoff))  # fmt: skip


def _design_point(ac: Aircraft, tp: TrimPoint, lin: Any, dt: float, base: PIDDesign,
                  airspeed_filter: AirspeedFilterSettings | None, backoff: Sequence[dict[str, float]],
                  analyze: Callable[..., Any]) -> PointDesign:  # fmt: skip
    best: tuple[float, PointDesign] | None = None
    for factors in ({}, *backoff):
        try:
            g = design_pid(ac, tp, _changed(base, factors), dt=dt)
        except PIDDesignError:
            continue
        ctrl = PIDController(ac, tp, g, dt, airspeed_filter=airspeed_filter, compiled=False)
        failed = analyze(ac, lin, ctrl, labels=False, name="pid", compute_delay=True, detail="requirements").failed()
        pd = PointDesign(float(tp.Va), float(tp.altitude), g, ctrl.law_constants(), dict(factors), not failed,
                         tuple(r.name for r in failed))  # fmt: skip
        if not failed:
            return pd
        score = violation(failed)
        if best is None or score < best[0]:
            best = (score, pd)
    if best is None:
        raise PIDDesignError(f"no PID design at va = {tp.Va:g} m/s, altitude = {tp.altitude:g} m: every re-design "
                             "failed")  # fmt: skip
    return best[1]


@dataclass(frozen=True)
class ScheduledPIDGains:
    """The PID designs at the points of a grid (the gain table).

    Attributes
    ----------
    grid : ScheduleGrid
        The design grid (airspeeds [m/s], altitudes [m], scheduling time constant [s]).
    points : tuple of PointDesign
        One design per :attr:`ScheduleGrid.points` entry (airspeed outermost), all of one sample period and rudder
        mode.
    """

    grid: ScheduleGrid
    points: tuple[PointDesign, ...]

    def __post_init__(self) -> None:
        if len(self.points) != len(self.grid.points):
            raise ValueError(f"ScheduledPIDGains: {len(self.points)} designs for {len(self.grid.points)} grid points")
        for k in ("dt", "yaw_damper"):
            if len({p.constants[k] for p in self.points}) != 1:
                raise ValueError(f"ScheduledPIDGains: the grid's designs differ in {k}: they cannot be interpolated")

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return float(self.points[0].constants["dt"])

    def weights(self, va: float, altitude: float) -> list[float]:
        """The interpolation weight of each design point at airspeed ``va`` [m/s] and altitude ``altitude`` [m]."""
        wv, wh = hat_weights(float(va), self.grid.va), hat_weights(float(altitude), self.grid.altitude)
        return [p * q for p in wv for q in wh]

    def constants_at(self, va: float, altitude: float) -> dict[str, float]:
        """The law's constants frozen at airspeed ``va`` [m/s] and altitude [m]: the shared ones of the first point,
        the :data:`~fwctl.design.pid_law.INTERPOLATED` ones interpolated as the law does (at a grid point: that
        point's, exactly)."""
        w = self.weights(va, altitude)
        out = dict(self.points[0].constants)
        for k in pid_law.INTERPOLATED:
            acc = w[0] * self.points[0].constants[k]
            for wp, p in zip(w[1:], self.points[1:], strict=True):
                acc = acc + wp * p.constants[k]
            out[k] = float(acc)
        return out

    def gains_at(self, va: float, altitude: float) -> PIDGains:
        """The gains frozen at airspeed ``va`` [m/s] and altitude [m]: every gain and corner interpolated, the
        structure (design choices, transfer-function coefficients, crossovers) of the nearest point."""
        w = self.weights(va, altitude)
        near = self.points[int(np.argmax(w))].gains
        kw = {k: float(sum(wp * getattr(p.gains, k) for wp, p in zip(w, self.points, strict=True)))
              for k in _INTERPOLATED_GAINS}  # fmt: skip
        return dataclasses.replace(near, **kw)

    def table(self) -> FloatArray:
        """The gain table, shape (points, len(INTERPOLATED)): each point's interpolated constants."""
        return np.array([[p.constants[k] for k in pid_law.INTERPOLATED] for p in self.points], dtype=float)

    def passed(self) -> int:
        """How many grid points' designs meet the requirements there."""
        return sum(p.requirements_pass for p in self.points)


def design_scheduled_pid(grid: ScheduleGrid, design_at: Callable[[float, float], PointDesign]) -> ScheduledPIDGains:
    """The PID designed at every grid point.

    Parameters
    ----------
    grid : ScheduleGrid
        The design grid.
    design_at : callable
        ``design_at(va, altitude) -> PointDesign``: the design at airspeed ``va`` [m/s] and altitude [m]
        (:func:`fwctl.design.registry.make_controller` passes :func:`design_point` at that point's trim).

    Returns
    -------
    ScheduledPIDGains
    """
    return ScheduledPIDGains(grid, tuple(design_at(v, h) for v, h in grid.points))


#: What a forked worker of :func:`design_table` designs with (``job``: a :class:`TableDesign`), set before the fork.
_SHARED: dict[str, Any] = {}


def _table_point(k: int) -> PointDesign:
    return _SHARED["job"].point(k)


def with_climb_feedforward(pd: PointDesign, model: Any) -> PointDesign:
    """``pd`` with its law's climb-rate feed-forward to the throttle (constant ``ff_t_hdot`` [1/(m/s)],
    :func:`fwctl.design.climb_feedforward.climb_throttle_gain` at the point's airspeed and altitude)."""
    ff = climb_throttle_gain(model, pd.va, pd.altitude)
    return dataclasses.replace(pd, constants=pd.constants | {"ff_t_hdot": ff})


@dataclass(frozen=True, eq=False)
class TableDesign:
    """The design of one gain table taken apart, for a caller that spreads its points over its own workers.

    :func:`design_table` is :meth:`cached`, then :meth:`point` at every grid point, then :meth:`finish`; a caller
    with its own processes (:func:`fwctl.studies.schedule_margins.schedule_margins`, which designs the points
    beside its analyses of the fixed design) runs :meth:`point` in processes forked from this one and
    :meth:`finish` here, with the same table, disk cache and in-process caches as a result.

    Attributes
    ----------
    ac, model, grid, dt, base, trim_at, airspeed_filter
        As :func:`design_table`.
    """

    ac: Aircraft
    model: Any
    grid: ScheduleGrid
    dt: float
    base: PIDDesign
    trim_at: Callable[[Aircraft, Any, float, float], TrimPoint]
    airspeed_filter: AirspeedFilterSettings | None = None

    @functools.cached_property
    def key(self) -> str:
        """The table's key in the disk cache (:func:`fwctl.design.table_cache.table_key`)."""
        from fwctl.design import table_cache

        return table_cache.table_key(self.ac, self.model.opts, self.grid, float(self.dt), self.base,
                                     self.airspeed_filter, BACKOFF,
                                     f"{self.trim_at.__module__}.{self.trim_at.__qualname__}")  # fmt: skip

    def cached(self) -> ScheduledPIDGains | None:
        """The table from this process's memory or the disk cache (kept in memory), or None."""
        from fwctl.design import table_cache

        if self.key in _TABLES:
            return _TABLES[self.key]
        table = table_cache.load(self.key, ScheduledPIDGains, self.grid)
        if table is not None:
            self._remember(table)
        return table

    def point(self, k: int) -> PointDesign:
        """The design at grid point ``k`` (of :attr:`ScheduleGrid.points`), at its trim, with the climb feed-forward
        where the grid asks for it."""
        v, h = self.grid.points[k]
        tp = self.trim_at(self.ac, self.model, v, h)
        from fwctl.model.linearize import linearize

        pd = design_point(self.ac, tp, linearize(self.model, tp), self.dt, self.base, self.airspeed_filter)
        return with_climb_feedforward(pd, self.model) if self.grid.pid_climb_feedforward else pd

    def finish(self, points: Sequence[PointDesign], store: bool = True) -> ScheduledPIDGains:
        """The table of the points' designs (one per grid point, in order; designed in other processes): kept in
        this process's caches (as :func:`design_point` keys its points) and, with ``store``, in the disk cache."""
        from fwctl.design import table_cache

        for (v, h), pd in zip(self.grid.points, points, strict=True):
            raw = dataclasses.replace(pd, constants=pd.constants | {"ff_t_hdot": 0.0})  # design_point's own
            tp = self.trim_at(self.ac, self.model, v, h)
            _POINTS[_key(self.ac, tp, self.dt, self.base, self.airspeed_filter, BACKOFF)] = raw
        table = ScheduledPIDGains(self.grid, tuple(points))
        if store:
            table_cache.store(self.key, table)
            self._remember(table)
        return table

    def _remember(self, table: ScheduledPIDGains) -> None:
        if len(_TABLES) >= 8:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[self.key] = table


def design_table(ac: Aircraft, model: Any, grid: ScheduleGrid, dt: float, base: PIDDesign,
                 trim_at: Callable[[Aircraft, Any, float, float], TrimPoint],
                 airspeed_filter: AirspeedFilterSettings | None = None,
                 workers: int = 1, cache: bool = True) -> ScheduledPIDGains:  # fmt: skip
    """:func:`design_point` at every grid point (with :func:`with_climb_feedforward` where the grid asks for it).

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    model : Model
        Its model.
    grid : ScheduleGrid
        The design grid.
    dt : float
        Sample period [s].
    base : PIDDesign
        The aircraft's design choices.
    trim_at : callable
        ``trim_at(ac, model, va, altitude) -> TrimPoint``: a grid point's trim
        (:func:`fwctl.design.registry.grid_trim`).
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed filter.
    workers : int
        Processes designing the points (forked; 1, or no fork available, or inside a daemonic process such as a
        Dask worker: this process). The points' designs are kept in this process's cache either way, so that a
        :func:`fwctl.design.registry.make_controller` that follows designs nothing again.
    cache : bool
        Read the table from the disk cache and write it there (:mod:`fwctl.design.table_cache`, keyed by the
        hash of every argument but ``workers``, the model's options and the code; default) and keep it in this
        process; ``False``: design it (:func:`design_point`'s cache of this process still serves).

    Returns
    -------
    ScheduledPIDGains
    """
    if not cache:
        return _design_table(ac, model, grid, dt, base, trim_at, airspeed_filter, workers)
    job = TableDesign(ac, model, grid, dt, base, trim_at, airspeed_filter)
    table = job.cached()
    if table is None:
        table = _design_table(ac, model, grid, dt, base, trim_at, airspeed_filter, workers)
        from fwctl.design import table_cache

        table_cache.store(job.key, table)
        job._remember(table)
    return table


#: This process's tables, by :func:`fwctl.design.table_cache.table_key` (a flight after an analysis reads nothing).
_TABLES: dict[str, ScheduledPIDGains] = {}


def _design_table(ac: Aircraft, model: Any, grid: ScheduleGrid, dt: float, base: PIDDesign,
                  trim_at: Callable[[Aircraft, Any, float, float], TrimPoint],
                  airspeed_filter: AirspeedFilterSettings | None, workers: int) -> ScheduledPIDGains:  # fmt: skip
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    job = TableDesign(ac, model, grid, dt, base, trim_at, airspeed_filter)
    idx = range(len(grid.points))
    fork = "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon
    if workers <= 1 or not fork or len(idx) < 2:
        return ScheduledPIDGains(grid, tuple(job.point(k) for k in idx))
    _SHARED.update(job=job)
    try:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=min(workers, len(idx)), mp_context=ctx) as ex:
            pts = list(ex.map(_table_point, idx))
    finally:
        _SHARED.clear()
    return job.finish(pts, store=False)


class FrozenPIDController(PIDController):
    """A PID flying given law constants (the gain table frozen at one condition): a :class:`PIDController`.

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    tp : TrimPoint
        A trim (its limits; the trim feed-forward is the constants').
    gains : PIDGains
        The gains the constants were interpolated with (gain tables of the analysis).
    constants : dict
        The law's constants (:data:`fwctl.design.pid_law.CONSTS` names).
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed filter.
    compiled : bool
        As :class:`PIDController`.
    """

    def __init__(self, ac: Aircraft, tp: TrimPoint, gains: PIDGains, constants: dict[str, float], *,
                 airspeed_filter: AirspeedFilterSettings | None = None, compiled: bool = True) -> None:  # fmt: skip
        self._frozen = {k: float(constants[k]) for k in pid_law.CONSTS}
        super().__init__(ac, tp, gains, self._frozen["dt"], airspeed_filter=airspeed_filter, compiled=compiled)
        c = self._frozen  # the coefficients the law flies, as the controller states them
        self._pre = tuple(c[f"a_{k}"] for k in ("chi", "beta", "h", "V2", "V"))
        self._a_chi_design = self._pre[0]
        self._a_wo, self._a_d, self._a_t = c["a_wo"], c["a_d"], c["a_t"]
        self._roll_model = tuple(c[f"m{i}"] for i in range(6))
        self._cb[:] = self._constants_vector()

    def law_constants(self) -> dict[str, float]:
        """The frozen constants, with the current course prefilter and bank feed-forward."""
        return self._frozen | {"a_chi": float(self._pre[0]), "ff_bank": float(self._ff_bank)}


class ScheduledPIDController(FrozenPIDController):
    """The gain-table PID at runtime (Controller protocol, ``name = "pid"``).

    Parameters
    ----------
    ac : Aircraft
        The aircraft.
    tp : TrimPoint
        The design condition (the start trim): :meth:`law_constants` and :attr:`gains` are the table frozen there
        (what the analysis of this controller analyses; :meth:`frozen` gives it at any condition).
    schedule : ScheduledPIDGains
        The grid's designs.
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed feedback filter (default its defaults).
    compiled : bool
        Evaluate the compiled C library of the law (default) or CasADi's interpreter.
    """

    _gain_table = True

    def __init__(self, ac: Aircraft, tp: TrimPoint, schedule: ScheduledPIDGains, *,
                 airspeed_filter: AirspeedFilterSettings | None = None, compiled: bool = True) -> None:  # fmt: skip
        self.schedule = schedule
        self.design_condition = (float(tp.Va), float(tp.altitude))
        self._ac, self._tp = ac, tp
        c = schedule.constants_at(*self.design_condition)
        super().__init__(ac, tp, schedule.gains_at(*self.design_condition), c, airspeed_filter=airspeed_filter,
                         compiled=compiled)  # fmt: skip

    def _functions(self) -> tuple[Any, Any]:
        g = self.schedule.grid
        return pid_law.scheduled_functions(len(g.va), len(g.altitude), self.compiled)

    def _constants_vector(self) -> FloatArray:
        """The gain-table law's constants (:func:`fwctl.design.pid_law.scheduled_constant_layout`)."""
        g, s = self.schedule.grid, self.schedule
        c = self.law_constants()
        base = np.array([c[k] for k in pid_law.CONSTS])
        a = 1.0 - math.exp(-s.dt / g.tau)
        table = s.table()
        if self._pre[0] == 1.0 and self._a_chi_design != 1.0:  # the course prefilter off at every point
            table[:, pid_law.INTERPOLATED.index("a_chi")] = 1.0
        out = np.concatenate([base, np.array(g.va), np.array(g.altitude), np.array([a]), table.ravel()])
        if out.size != len(pid_law.scheduled_constant_layout(len(g.va), len(g.altitude))):
            raise ValueError("the scheduled PID's constants do not match its layout")
        return out

    def set_course_prefilter(self, on: bool) -> None:
        """:meth:`PIDController.set_course_prefilter` at every point of the table."""
        self._pre = (self._a_chi_design if on else 1.0, *self._pre[1:])
        self._cb[:] = self._constants_vector()

    def frozen(self, va: float, altitude: float) -> FrozenPIDController:
        """The gain table frozen at airspeed ``va`` [m/s] and altitude [m]: an ordinary PID (:class:`PIDController`)
        flying the interpolated constants."""
        s = self.schedule
        return FrozenPIDController(self._ac, self._tp, s.gains_at(va, altitude), s.constants_at(va, altitude),
                                   airspeed_filter=self.airspeed_filter.settings, compiled=self.compiled)  # fmt: skip

    @property
    def scheduling(self) -> tuple[float, float]:
        """The current scheduling airspeed [m/s] and altitude [m] (the low-passed measurements)."""
        v = self._S[self._cur]
        return float(v[pid_law.NS]), float(v[pid_law.NS + 1])
