"""The LQR scheduled on a grid of airspeed x altitude: designed at every grid point, gains and trim interpolated.

:func:`design_scheduled_lqr` designs the LQR of :mod:`fwctl.design.lqr` at every point of a
:class:`~fwctl.design.schedule.ScheduleGrid` (each at its own straight-and-level still-air trim, with that
airspeed's Bryson weights); :class:`ScheduledLQRController` flies them as one law
(:func:`fwctl.design.lqr_law.scheduled_function`, compiled as the fixed LQR's): at each sample the airspeed filter's
airspeed and the altitude pass a first-order low-pass of time constant ``tau`` (the scheduling variables, started
at the first sample after a reset) and every design-dependent constant (trim state and input, course loop, each
block's ``K``, ``T``, ``Ct``, ``Dt`` and servo predictor) is interpolated linearly in both on the grid (bilinear
in a cell, held at the grid's edge outside it); the sample period, the limits and the airspeed filter are the
points' common ones.

Frozen at one condition the scheduled law is an ordinary LQR (:meth:`ScheduledLQRGains.at`): the analysis of the
scheduled design at a point is the analysis of that LQR (the scheduling variables' own slow dynamics, and the
derivative of the interpolated trim along them, are left out, as in the usual frozen-point analysis of a gain
schedule).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design import lqr_law
from fwctl.design.airspeed_filter import AirspeedFilterSettings
from fwctl.design.lqr import CourseLoop, LQRController, LQRGains
from fwctl.design.schedule import ScheduleGrid, hat_weights

__all__ = ["ScheduledLQRController", "ScheduledLQRGains", "design_scheduled_lqr"]

FloatArray = NDArray[np.float64]
_BLOCK_ARRAYS = ("Ad", "Bd", "E", "Ct", "Dt", "Q", "R", "Rd", "P", "K", "T", "x0", "u0")
_COURSE = ("w_chi", "k_turn", "phi_trim", "w_bank", "phi_rate_max")


def _mix(w: Sequence[float], arrays: Sequence[Any]) -> Any:
    """``sum_p w_p a_p`` summed in point order (as the law sums)."""
    acc = w[0] * np.asarray(arrays[0], dtype=float)
    for wp, a in zip(w[1:], arrays[1:], strict=True):
        acc = acc + wp * np.asarray(a, dtype=float)
    return acc


@dataclass(frozen=True)
class ScheduledLQRGains:
    """The LQR designs at the points of a grid.

    Attributes
    ----------
    grid : ScheduleGrid
        The design grid (airspeeds [m/s], altitudes [m], scheduling time constant [s]).
    designs : tuple of LQRGains
        One design per :attr:`ScheduleGrid.points` entry (airspeed outermost), all of one structure.
    redesign : callable, optional
        ``redesign(va, altitude, changes) -> LQRGains``: the point's design with some weights changed
        (:meth:`ScheduledLQRController.redesigned`, ``fwctl tune --scheduled``).
    """

    grid: ScheduleGrid
    designs: tuple[LQRGains, ...]
    redesign: Callable[[float, float, dict[str, float]], LQRGains] | None = field(default=None, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        """Picklable state: the re-design recipe (a closure over the aircraft's model) is left out."""
        return dict(self.__dict__) | {"redesign": None}

    def __post_init__(self) -> None:
        if len(self.designs) != len(self.grid.points):
            raise ValueError(f"ScheduledLQRGains: {len(self.designs)} designs for {len(self.grid.points)} grid points")
        shapes = {lqr_law.law_shape(g) for g in self.designs}
        if len(shapes) != 1:
            raise ValueError("ScheduledLQRGains: the grid's LQR designs differ in structure (states, inputs, "
                             "tracked outputs): they cannot be interpolated")  # fmt: skip
        if len({g.dt for g in self.designs}) != 1:
            raise ValueError("ScheduledLQRGains: the grid's designs have different sample periods")

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return self.designs[0].dt

    def weights(self, va: float, altitude: float) -> list[float]:
        """The interpolation weight of each design point at airspeed ``va`` [m/s] and altitude ``altitude`` [m]."""
        wv, wh = hat_weights(float(va), self.grid.va), hat_weights(float(altitude), self.grid.altitude)
        return [p * q for p in wv for q in wh]

    def at(self, va: float, altitude: float) -> LQRGains:
        """The scheduled design frozen at airspeed ``va`` [m/s] and altitude ``altitude`` [m]: an :class:`LQRGains`
        whose matrices, trim and course loop are the interpolation the scheduled law flies there (at a grid point:
        that point's design, exactly)."""
        w = self.weights(va, altitude)
        g0 = self.designs[0]
        blocks = []
        for j, b in enumerate(g0.blocks):
            kw = {k: _mix(w, [getattr(g.blocks[j], k) for g in self.designs]) for k in _BLOCK_ARRAYS}
            blocks.append(dataclasses.replace(b, **kw))
        course = {k: float(_mix(w, [getattr(g.course, k) for g in self.designs])) for k in _COURSE}
        weights = None if any(g.weights is None for g in self.designs) else self._nearest(va, altitude).weights
        return dataclasses.replace(
            g0, blocks=tuple(blocks), x0=_mix(w, [g.x0 for g in self.designs]),
            u0=_mix(w, [g.u0 for g in self.designs]),
            course=CourseLoop(phi_max=g0.course.phi_max, zone=g0.course.zone, **course), weights=weights,
        )  # fmt: skip

    def _nearest(self, va: float, altitude: float) -> LQRGains:
        w = self.weights(va, altitude)
        return self.designs[int(np.argmax(w))]

    def constants(self, airspeed_filter: Any) -> FloatArray:
        """The scheduled law's constants vector (:func:`fwctl.design.lqr_law.scheduled_constant_layout`)."""
        shape = lqr_law.law_shape(self.designs[0])
        names = lqr_law.constant_layout(shape)
        interp = [names.index(n) for n in lqr_law.interpolated_names(shape)]
        a = 1.0 - math.exp(-self.dt / self.grid.tau)
        parts = [lqr_law.constants(self.designs[0], airspeed_filter), np.array(self.grid.va),
                 np.array(self.grid.altitude), np.array([a])]  # fmt: skip
        parts += [lqr_law.constants(g, airspeed_filter)[interp] for g in self.designs]
        out = np.concatenate(parts)
        if out.size != len(lqr_law.scheduled_constant_layout(shape, len(self.grid.va), len(self.grid.altitude))):
            raise ValueError("the scheduled LQR's constants do not match its layout")
        return out


def design_scheduled_lqr(grid: ScheduleGrid, design_at: Callable[[float, float], LQRGains],
                         redesign: Callable[[float, float, dict[str, float]], LQRGains] | None = None
                         ) -> ScheduledLQRGains:  # fmt: skip
    """The LQR designed at every grid point.

    Parameters
    ----------
    grid : ScheduleGrid
        The design grid.
    design_at : callable
        ``design_at(va, altitude) -> LQRGains``: the design at airspeed ``va`` [m/s] and altitude [m]
        (:func:`fwctl.design.registry.make_controller` passes the fixed LQR's recipe at that point's trim).
    redesign : callable, optional
        ``redesign(va, altitude, changes) -> LQRGains``: that design with the ``BrysonWeights`` fields ``changes``
        set (what ``fwctl tune --scheduled`` varies).

    Returns
    -------
    ScheduledLQRGains
    """
    return ScheduledLQRGains(grid, tuple(design_at(v, h) for v, h in grid.points), redesign)


class ScheduledLQRController(LQRController):
    """The scheduled LQR at runtime (Controller protocol, ``name = "lqr"``): :class:`LQRController` flying the
    scheduled law.

    Parameters
    ----------
    schedule : ScheduledLQRGains
        The grid's designs.
    va, altitude : float
        The design condition [m/s, m] (the start trim): :attr:`gains` is the schedule frozen there (what the
        analysis of this controller analyses; :meth:`frozen` gives it at any condition).
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed feedback filter (default its defaults).
    compiled : bool
        Evaluate the compiled C library of the law (default) or CasADi's interpreter.
    """

    def __init__(self, schedule: ScheduledLQRGains, va: float, altitude: float, *,
                 airspeed_filter: AirspeedFilterSettings | None = None, compiled: bool = True) -> None:  # fmt: skip
        self.schedule = schedule
        self.design_condition = (float(va), float(altitude))
        super().__init__(schedule.at(va, altitude), airspeed_filter=airspeed_filter, compiled=compiled)
        self._names = lqr_law.scheduled_state_layout(self.shape)

    def _initial_state(self) -> FloatArray:
        """The fixed law's reset state, then the scheduling variables (started by the first sample)."""
        return np.concatenate([lqr_law.initial_state(self.gains), np.array(self.design_condition)])

    def _law(self) -> tuple[Any, FloatArray]:
        g = self.schedule.grid
        return (lqr_law.scheduled_function(self.shape, len(g.va), len(g.altitude), self.compiled),
                self.schedule.constants(self.airspeed_filter))  # fmt: skip

    def frozen(self, va: float, altitude: float) -> LQRController:
        """The scheduled design frozen at airspeed ``va`` [m/s] and altitude [m]: an :class:`LQRController`."""
        return LQRController(self.schedule.at(va, altitude), airspeed_filter=self.airspeed_filter.settings,
                             compiled=self.compiled)  # fmt: skip

    def redesigned(self, changes: dict[str, float]) -> ScheduledLQRController:
        """The schedule re-made at every grid point with the ``BrysonWeights`` fields ``changes`` set (the same
        values at every point), as this controller.

        Raises
        ------
        ValueError
            When the schedule was made without a ``redesign`` recipe.
        """
        s = self.schedule
        if s.redesign is None:
            raise ValueError("this scheduled LQR was made without a re-design recipe (design_scheduled_lqr(redesign=))")
        new = ScheduledLQRGains(s.grid, tuple(s.redesign(v, h, dict(changes)) for v, h in s.grid.points), s.redesign)
        return ScheduledLQRController(new, *self.design_condition, airspeed_filter=self.airspeed_filter.settings,
                                      compiled=self.compiled)  # fmt: skip

    @property
    def scheduling(self) -> tuple[float, float]:
        """The current scheduling airspeed [m/s] and altitude [m] (the low-passed measurements)."""
        return self._value("sched_va"), self._value("sched_h")
