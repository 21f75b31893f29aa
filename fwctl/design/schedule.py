"""The design grid of the scheduled designs: the aircraft file's ``[design.schedule]`` and its interpolation weights.

A scheduled design (``--scheduled``; :func:`fwctl.design.registry.make_controller`) is designed at the points of a
grid of airspeed x altitude and flies the design of its current condition: the LQR interpolates its gains and trim
linearly between the grid points (:mod:`fwctl.design.schedule_lqr`), reading a first-order filtered airspeed and
altitude (time constant ``tau``); the PID is designed at every grid point too and interpolates its law's constants
the same way (a gain table, :mod:`fwctl.design.schedule_pid`; ``pid = "table"``, the default) or, with ``pid =
"scaling"``, scales its cruise design's inner loops by the airspeed (PX4 / ArduPilot style,
:func:`fwctl.design.pid_law.airspeed_scaling`; no grid).

``[design.schedule]`` of the aircraft file (every key optional)::

    [design.schedule]
    va = [18.0, 21.0, 25.0, 30.0]     # design airspeeds [m/s], increasing
    altitude = [100.0, 1000.0]        # design altitudes [m], increasing
    tau = 1.0                         # time constant of the scheduling variables' low-pass [s]
    pid = "table"                     # the scheduled PID: "table" (gain table) or "scaling" (airspeed scaling)
    climb_feedforward = true          # with pid = "table": the climb-rate feed-forward to the throttle at every point
    scale_elevator = true             # with pid = "scaling": the airspeed scaling of each surface's loop
    scale_aileron = true
    scale_rudder = true

Defaults: ``va`` the cruise airspeed times (0.72, 0.86, 1, 1.2), ``altitude`` the cruise altitude alone, ``tau`` 1 s,
the gain table with its climb-rate feed-forward (:mod:`fwctl.design.climb_feedforward`), every surface scaled.

:func:`hat_weights` are the interpolation weights the law computes (written once over ``ops``: the compiled law
traces them, :meth:`fwctl.design.schedule_lqr.ScheduledLQRGains.at` evaluates them on floats).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from fwctl.model.errors import AircraftFileError
from fwctl.model.frames import SCALAR
from fwctl.model.params import Aircraft

__all__ = ["DEFAULT_VA_FACTORS", "PID_SCHEDULES", "SURFACES", "ScheduleGrid", "hat_weights", "schedule_grid"]

#: Default design airspeeds as multiples of the cruise airspeed [-].
DEFAULT_VA_FACTORS = (0.72, 0.86, 1.0, 1.2)
#: The surfaces whose PID loops the airspeed scaling may scale (``scale_<surface>``).
SURFACES = ("elevator", "aileron", "rudder")
#: The scheduled PID's kinds (``pid``): a gain table over the grid, or the cruise design scaled by the airspeed.
PID_SCHEDULES = ("table", "scaling")
_KEYS = ("va", "altitude", "tau", "pid", "climb_feedforward", *(f"scale_{s}" for s in SURFACES))


@dataclass(frozen=True)
class ScheduleGrid:
    """The design grid of a scheduled design.

    Attributes
    ----------
    va : tuple of float
        Design airspeeds [m/s], strictly increasing, > 0.
    altitude : tuple of float
        Design altitudes [m], strictly increasing.
    tau : float
        Time constant of the first-order low-pass of the scheduling airspeed and altitude [s], > 0.
    pid_surfaces : tuple of str
        With ``pid = "scaling"``: the surfaces whose PID loops are scaled by the airspeed (among :data:`SURFACES`).
    pid : str
        The scheduled PID (:data:`PID_SCHEDULES`): ``"table"`` (designed at every grid point, interpolated) or
        ``"scaling"`` (the cruise design's inner loops scaled by the airspeed).
    pid_climb_feedforward : bool
        With ``pid = "table"``: each point's law feeds the climb rate of its altitude reference forward to the
        throttle (:func:`fwctl.design.climb_feedforward.climb_throttle_gain` at that point; default on).
    """

    va: tuple[float, ...]
    altitude: tuple[float, ...]
    tau: float = 1.0
    pid_surfaces: tuple[str, ...] = SURFACES
    pid: str = "table"
    pid_climb_feedforward: bool = True

    def __post_init__(self) -> None:
        for name in ("va", "altitude"):
            v = getattr(self, name)
            if not v or any(not math.isfinite(e) for e in v) or any(b <= a for a, b in zip(v, v[1:], strict=False)):
                raise ValueError(f"ScheduleGrid.{name} must be a non-empty list of finite numbers, strictly "
                                 f"increasing, got {list(v)}")  # fmt: skip
        if self.va[0] <= 0.0:
            raise ValueError(f"ScheduleGrid.va must be positive airspeeds [m/s], got {list(self.va)}")
        if not (math.isfinite(self.tau) and self.tau > 0.0):
            raise ValueError(f"ScheduleGrid.tau must be a positive time constant [s], got {self.tau!r}")
        if self.pid not in PID_SCHEDULES:
            raise ValueError(f"ScheduleGrid.pid must be one of {', '.join(PID_SCHEDULES)}, got {self.pid!r}")
        if bad := [s for s in self.pid_surfaces if s not in SURFACES]:
            raise ValueError(f"ScheduleGrid.pid_surfaces: unknown surface(s) {bad}; valid: {', '.join(SURFACES)}")

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """The grid points ``(va, altitude)``, airspeed outermost (the order of the law's gain table)."""
        return tuple((v, h) for v in self.va for h in self.altitude)

    def midpoints(self) -> tuple[tuple[float, float], ...]:
        """The midpoints between neighbouring design points (in airspeed, in altitude and of each cell)."""
        vm = [(a + b) / 2.0 for a, b in zip(self.va, self.va[1:], strict=False)]
        hm = [(a + b) / 2.0 for a, b in zip(self.altitude, self.altitude[1:], strict=False)]
        out = [(v, h) for v in vm for h in self.altitude] + [(v, h) for v in self.va for h in hm]
        return tuple(out + [(v, h) for v in vm for h in hm])


def schedule_grid(ac: Aircraft) -> ScheduleGrid:
    """The design grid of ``ac``: its file's ``[design.schedule]``, defaults for the keys it omits.

    Parameters
    ----------
    ac : Aircraft
        The aircraft (its ``design`` choices and ``[cruise]`` condition).

    Returns
    -------
    ScheduleGrid

    Raises
    ------
    AircraftFileError
        Naming the file and the field ``design.schedule.<key>``: an unknown key, a grid that is not a list of
        increasing numbers (an airspeed not positive), a ``tau`` that is not a positive number, a ``pid`` that is
        not one of :data:`PID_SCHEDULES`, a ``scale_<surface>`` or ``climb_feedforward`` that is not true or false.
    """
    table = ac.design.for_controller("schedule")
    for k in table:
        if k not in _KEYS:
            raise AircraftFileError(ac.source, f"design.schedule.{k}", f"unknown key (valid keys: {', '.join(_KEYS)})")
    va0, h0 = float(ac.cruise.Va), float(ac.cruise.altitude)
    kw: dict[str, Any] = {"va": tuple(f * va0 for f in DEFAULT_VA_FACTORS), "altitude": (h0,), "tau": 1.0}
    for k in ("va", "altitude"):
        if k in table:
            v = table[k]
            if isinstance(v, int | float) and not isinstance(v, bool):
                v = (float(v),)
            if not isinstance(v, tuple):
                raise AircraftFileError(ac.source, f"design.schedule.{k}", f"must be a list of numbers, got {v!r}")
            kw[k] = v
    if "tau" in table:
        if isinstance(table["tau"], bool | str | tuple):
            raise AircraftFileError(ac.source, "design.schedule.tau", f"must be a number [s], got {table['tau']!r}")
        kw["tau"] = float(table["tau"])
    if "pid" in table:
        if table["pid"] not in PID_SCHEDULES:
            raise AircraftFileError(ac.source, "design.schedule.pid", f"must be one of {', '.join(PID_SCHEDULES)}, "
                                    f"got {table['pid']!r}")  # fmt: skip
        kw["pid"] = table["pid"]
    for s in SURFACES:
        v = table.get(f"scale_{s}", True)
        if not isinstance(v, bool):
            raise AircraftFileError(ac.source, f"design.schedule.scale_{s}", f"must be true or false, got {v!r}")
    kw["pid_surfaces"] = tuple(s for s in SURFACES if table.get(f"scale_{s}", True))
    kw["pid_climb_feedforward"] = table.get("climb_feedforward", True)
    if not isinstance(kw["pid_climb_feedforward"], bool):
        raise AircraftFileError(ac.source, "design.schedule.climb_feedforward",
                                f"must be true or false, got {kw['pid_climb_feedforward']!r}")  # fmt: skip
    try:
        return ScheduleGrid(**kw)
    except ValueError as exc:
        field = next((k for k in _KEYS if f"ScheduleGrid.{k} " in str(exc)), "va")
        raise AircraftFileError(ac.source, f"design.schedule.{field}", str(exc)) from None


def hat_weights(x: Any, grid: Any, ops: SimpleNamespace = SCALAR) -> list[Any]:
    """Weights of linear interpolation at ``x`` on the increasing ``grid`` (clamped to its ends).

    Parameters
    ----------
    x : float or SX
        The scheduling variable (same unit as ``grid``).
    grid : sequence of float or SX
        The grid points, strictly increasing.
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.SCALAR` (default) or :data:`~fwctl.model.frames.CASADI`.

    Returns
    -------
    list
        One weight per grid point, each in [0, 1], summing to 1: with ``t_i = clip((x - g_i) / (g_{i+1} - g_i), 0,
        1)``, ``w_0 = 1 - t_0``, ``w_i = t_{i-1} - t_i``, ``w_{n-1} = t_{n-2}``. At a grid point its weight is
        exactly 1 and the others exactly 0; between two points the two neighbours' weights are the linear
        interpolation's, the others 0; outside the grid the end point's weight is 1.
    """
    n = len(grid)
    if n == 1:
        return [1.0]
    sel = ops.if_else
    t = []
    for a, b in zip(grid[:-1], grid[1:], strict=True):
        r = (x - a) / (b - a)
        t.append(sel(r < 0.0, 0.0, sel(r > 1.0, 1.0, r)))
    return [1.0 - t[0], *(t[i - 1] - t[i] for i in range(1, n - 1)), t[-1]]
