"""The linear MPC scheduled on a grid of airspeed x altitude: the prediction model and weights of the nearest grid
point, switched bumplessly.

:class:`ScheduledMPCController` holds one :class:`~fwctl.design.mpc.MPCController` per point of a
:class:`~fwctl.design.schedule.ScheduleGrid` (each designed at its own straight-and-level still-air trim with that
airspeed's weights: its prediction model, trim, Bryson weights and QP) and flies the one of the grid point nearest
to the current condition: the airspeed and altitude of the observation through a first-order low-pass of time
constant ``tau`` (started at the first sample after a reset). The active point changes only when the condition is
nearer to another point by more than :data:`HYSTERESIS` of the grid spacing (distances in grid spacings), so that a
condition between two points does not chatter between them.

Bumpless switching: the new point's controller takes the old one's state (previous input, integrators, which
integrate the same tracking errors, airspeed-filter wind and sample count, servo prediction), and for
:data:`FADE_TIME` after a switch both fly on, each on its own state, the input blended linearly from the old one's
(at the switch) to the new one's: the input is a convex combination of two continuous commands, it does not jump
(the next switch waits for the blend's end).
(Tried and dropped: choosing the new integrators so that its unconstrained law repeats the last input, which, the
throttle on its limit in the Aerosonde's 18 -> 30 m/s step, wound the altitude integrator up to 40 m s and lost
48 m; an offset of the first sample's jump fading in 1 s, which left the new MPC's own 4-sample approach to its
command, 3.4 deg of elevator in one sample.)

The prediction model is a grid point's, not an interpolation (a QP's matrices are not interpolated: each point's
problem is set up once and only its vectors change per sample, as the fixed MPC's).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.mpc import MPCController
from fwctl.design.schedule import ScheduleGrid

__all__ = ["FADE_TIME", "HYSTERESIS", "ScheduledMPCController", "design_scheduled_mpc"]

FloatArray = NDArray[np.float64]

#: A switch needs the condition nearer to another point by this fraction of the grid spacing [-].
HYSTERESIS = 0.1
#: Duration of the blend from the old point's MPC to the new one's after a switch [s].
FADE_TIME = 1.0


def _spacing(v: Sequence[float]) -> float:
    """The smallest step of a grid axis (inf for one value: that axis does not decide)."""
    return float(np.min(np.diff(v))) if len(v) > 1 else math.inf


class ScheduledMPCController:
    """The MPC of the nearest grid point, switched bumplessly (Controller protocol, ``name = "mpc"``).

    Parameters
    ----------
    grid : ScheduleGrid
        The design grid.
    designs : sequence of MPCController
        One per :attr:`ScheduleGrid.points` entry (airspeed outermost), full prediction model, one sample period.
    va, altitude : float
        The design condition [m/s, m] (the start trim): the point active after a reset until the first sample.

    Raises
    ------
    ValueError
        Designs that do not match the grid, have another model than ``"full"`` or differ in sample period.
    """

    name = "mpc"

    def __init__(self, grid: ScheduleGrid, designs: Sequence[MPCController], va: float, altitude: float) -> None:
        if len(designs) != len(grid.points):
            raise ValueError(f"ScheduledMPCController: {len(designs)} designs for {len(grid.points)} grid points")
        if any(d.settings.model != "full" for d in designs) or len({d.dt for d in designs}) != 1:
            raise ValueError("ScheduledMPCController needs full-model MPCs, all at one sample period")
        self.grid = grid
        self.designs = tuple(designs)
        self.dt = self.designs[0].dt
        self.design_condition = (float(va), float(altitude))
        self._scale = (_spacing(grid.va), _spacing(grid.altitude))
        self._a = 1.0 - math.exp(-self.dt / grid.tau)
        self._n_blend = max(1, round(FADE_TIME / self.dt))
        self.reset()

    # -- scheduling ----------------------------------------------------------------------------------------------
    def _distances(self, va: float, h: float) -> FloatArray:
        sv, sh = self._scale
        return np.array([math.hypot((va - v) / sv, (h - a) / sh) for v, a in self.grid.points])

    def nearest(self, va: float, altitude: float) -> int:
        """Index of the grid point nearest to airspeed ``va`` [m/s] and ``altitude`` [m] (in grid spacings)."""
        return int(np.argmin(self._distances(va, altitude)))

    def frozen(self, va: float, altitude: float) -> MPCController:
        """The design flown at airspeed ``va`` [m/s] and altitude [m] (away from a switch): the nearest point's."""
        return self.designs[self.nearest(va, altitude)]

    @property
    def active(self) -> int:
        """Index of the active grid point."""
        return self._k

    @property
    def scheduling(self) -> tuple[float, float]:
        """The scheduling airspeed [m/s] and altitude [m] (the low-passed measurements)."""
        return self._sched

    @property
    def switches(self) -> int:
        """Switches since the last reset."""
        return self._switches

    # -- Controller protocol -------------------------------------------------------------------------------------
    @property
    def last_info(self) -> dict[str, Any]:
        """The active MPC's solver information of the last step."""
        return self.designs[self._k].last_info

    @property
    def airspeed_filter(self) -> Any:
        """The airspeed filter's settings and coefficients (every point's are the same)."""
        return self.designs[self._k].airspeed_filter

    def reset(self, t0: float = 0.0) -> None:
        """Every point's MPC reset; the design condition's point active, the scheduling restarted."""
        for d in self.designs:
            d.reset(t0)
        self._k = self.nearest(*self.design_condition)
        self._sched = self.design_condition
        self._first = True
        self._switches = 0
        self._blend: tuple[int, int] | None = None  # (the point switched from, samples since the switch)

    def _hand_over(self, new: MPCController, old: MPCController) -> None:
        """Hand ``old``'s state to ``new``: previous input, integrators (the integrals of the same tracking errors),
        airspeed-filter wind and sample count, servo prediction."""
        if new.compiled:
            new._S[new._cur][:] = old._S[old._cur]
        else:
            new._s = copy.deepcopy(old._s)
            new.airspeed_filter = copy.deepcopy(old.airspeed_filter)
        new.mpc.reset()  # its warm start belongs to its own last solve

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        meas = (float(y[12]), float(-y[2]))
        if not all(math.isfinite(m) for m in meas):
            return self.designs[self._k].step(t, y, ref)  # the active law raises on the non-finite input
        if self._first:
            self._sched, self._first = meas, False
        else:
            self._sched = tuple(s + self._a * (m - s) for s, m in zip(self._sched, meas, strict=True))
        d = self._distances(*self._sched)
        k = int(np.argmin(d))
        if k != self._k and d[k] < d[self._k] - HYSTERESIS and self._blend is None:  # (not during a blend)
            self._hand_over(self.designs[k], self.designs[self._k])
            self._blend = (self._k, 0)  # the old point flies on beside the new one while the blend lasts
            self._k = k
            self._switches += 1
        u = self.designs[self._k].step(t, y, ref)
        if self._blend is not None:
            old, i = self._blend
            beta = i / self._n_blend
            u = (1.0 - beta) * self.designs[old].step(t, y, ref) + beta * u
            self._blend = (old, i + 1) if i + 1 < self._n_blend else None
        return u

    def stats(self) -> dict[str, Any]:
        """The active MPC's statistics, the active point and the switches."""
        out = dict(self.designs[self._k].stats())
        v, h = self.grid.points[self._k]
        out |= {"active_va": v, "active_altitude": h, "switches": self._switches}
        return out


def design_scheduled_mpc(grid: ScheduleGrid, design_at: Callable[[float, float], MPCController], va: float,
                         altitude: float) -> ScheduledMPCController:  # fmt: skip
    """The MPC designed at every grid point (``design_at(va, altitude)``, the fixed MPC's recipe there), scheduled."""
    return ScheduledMPCController(grid, [design_at(v, h) for v, h in grid.points], va, altitude)
