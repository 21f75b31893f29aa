"""Scenarios: frozen data describing one closed-loop run.

A scenario holds the aircraft, the initial trim, the reference profile, the wind, the duration, the plant
step and the seed. :func:`standard_scenario` builds the standard set: ``altitude-step``, ``course-step``,
``airspeed-step``, ``climbing-turn`` and ``gust-rejection``; users build their own with :class:`Scenario`
and :class:`Reference`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from fwctl.design.protocol import NREF, Ref
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimPoint, trim
from fwctl.model.wind import LEVELS, WindField

__all__ = ["Step", "Reference", "Scenario", "SCENARIOS", "standard_scenario", "scenario_trim_condition",
           "trim_in_wind", "with_wind"]


@dataclass(frozen=True, slots=True)
class Step:
    """A step of ``delta`` on reference channel ``channel`` (:class:`Ref`) at time ``time`` [s].

    ``ramp`` [s] > 0 turns the step into a linear ramp of that duration (0 is a pure step).
    """

    channel: int
    time: float
    delta: float
    ramp: float = 0.0


@dataclass(frozen=True, slots=True)
class Reference:
    """Piecewise reference: base values (altitude [m], course [rad], airspeed [m/s], sideslip [rad]) plus steps."""

    base: tuple[float, float, float, float]
    steps: tuple[Step, ...] = ()

    def __post_init__(self) -> None:
        if len(self.base) != NREF:
            raise ValueError(f"Reference.base needs {NREF} values (altitude, course, airspeed, sideslip)")
        for s in self.steps:
            if not 0 <= s.channel < NREF:
                raise ValueError(f"Step.channel must be in [0, {NREF}), got {s.channel}")
            if s.ramp < 0:
                raise ValueError(f"Step.ramp must be >= 0, got {s.ramp}")

    def sample(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Reference values at times ``t`` (n,), shape (n, 4)."""
        t = np.asarray(t, dtype=float)
        out = np.tile(np.asarray(self.base, dtype=float), (len(t), 1))
        for s in self.steps:
            if s.ramp > 0:
                frac = np.clip((t - s.time) / s.ramp, 0.0, 1.0)
            else:
                frac = (t >= s.time).astype(float)
            out[:, s.channel] += s.delta * frac
        return out

    def step_of(self, channel: int) -> tuple[float, float] | None:
        """(start time [s], total change) of the commanded change on a channel, or None if it has none."""
        steps = [s for s in self.steps if s.channel == channel]
        if not steps:
            return None
        return min(s.time for s in steps), sum(s.delta for s in steps)


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run's frozen description.

    Attributes
    ----------
    name : str
        Scenario name.
    aircraft : Aircraft
        Parameter set.
    trim : TrimPoint
        Initial condition (the run starts exactly at this trim).
    reference : Reference
        Commanded altitude, course, airspeed and sideslip over time.
    wind : WindField
        Steady wind, turbulence and gusts (with their seed).
    duration : float
        Simulated time [s].
    dt : float
        Plant integration step [s] (RK4).
    seed : int
        Seed of every random draw of the run (turbulence, sensors).
    actuator_lag : float
        Time constant of a first-order actuator lag [s] (0: none).
    """

    name: str
    aircraft: Aircraft
    trim: TrimPoint
    reference: Reference
    wind: WindField = field(default_factory=WindField)
    duration: float = 40.0
    dt: float = 0.01
    seed: int = 0
    actuator_lag: float = 0.0

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise ValueError(f"Scenario.duration must be > 0 s, got {self.duration}")
        if not 0 < self.dt <= 0.05:
            raise ValueError(f"Scenario.dt must be in (0, 0.05] s, got {self.dt}")
        if self.actuator_lag < 0:
            raise ValueError(f"Scenario.actuator_lag must be >= 0 s, got {self.actuator_lag}")

    @property
    def n_steps(self) -> int:
        """Number of plant steps."""
        return int(round(self.duration / self.dt))


#: Names of the standard scenarios.
SCENARIOS: tuple[str, ...] = ("altitude-step", "course-step", "airspeed-step", "climbing-turn", "gust-rejection")


def scenario_trim_condition(ac: Aircraft) -> tuple[float, float]:
    """(airspeed [m/s], altitude [m]) the standard scenarios start from.

    Aerosonde: 25 m/s at 100 m (its cruise). Cessna: 55 m/s at 1524 m, so that the +10 m/s airspeed step
    stays within full throttle (at 62.4 m/s the +10 m/s step would need 103 % throttle).
    """
    if ac.name == "aerosonde":
        return 25.0, 100.0
    if ac.name == "cessna172":
        return 55.0, 1524.0
    Va = 0.5 * (ac.limits.Va_min + ac.limits.Va_max)
    return Va, 100.0 if ac.atmosphere.model == "constant" else 1000.0


def standard_scenario(
    name: str,
    ac: Aircraft,
    wind: str | None = None,
    seed: int = 0,
    duration: float | None = None,
    steady_wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Scenario:
    """Build one of :data:`SCENARIOS` for an aircraft.

    Parameters
    ----------
    name : str
        Scenario name.
    ac : Aircraft
        Aircraft.
    wind : str, optional
        Turbulence level (``none``, ``light``, ``moderate``, ``severe``); default ``none``, except
        ``moderate`` for ``gust-rejection``.
    seed : int
        Seed of the turbulence and the sensors.
    duration : float, optional
        Override the scenario's duration [s].
    steady_wind : tuple of 3 float
        Steady NED wind [m/s]. The run starts from the trim in that air mass: air-relative trim at the
        scenario's airspeed, heading crabbed so that the ground course is the commanded one, and level
        over the ground (a vertical wind ``wd`` gives the air-relative flight-path angle
        ``asin(wd / Va)``).

    Raises
    ------
    ValueError
        Unknown scenario or wind level (the message lists the valid names).
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS)}")
    if wind is not None and wind not in LEVELS:
        raise ValueError(f"unknown wind level {wind!r}; valid: {', '.join(LEVELS)}")
    Va, alt = scenario_trim_condition(ac)
    chi0 = 0.0
    if any(steady_wind):  # level over the ground on the commanded course, in that air mass
        tp = trim(ac, Va, math.asin(float(steady_wind[2]) / Va), altitude=alt, wind=steady_wind, course=chi0)
    else:
        tp = trim(ac, Va, altitude=alt)
    big = ac.name == "cessna172"
    dVa = 10.0 if big else 5.0
    dur = {"altitude-step": 40.0, "course-step": 40.0, "airspeed-step": 40.0, "climbing-turn": 60.0,
           "gust-rejection": 60.0}[name] * (1.5 if big else 1.0)  # fmt: skip
    t0 = 1.0
    steps: tuple[Step, ...]
    if name == "altitude-step":
        steps = (Step(Ref.ALTITUDE, t0, 20.0),)
    elif name == "course-step":
        steps = (Step(Ref.COURSE, t0, math.radians(90.0)),)
    elif name == "airspeed-step":
        steps = (Step(Ref.AIRSPEED, t0, dVa),)
    elif name == "climbing-turn":
        steps = (Step(Ref.ALTITUDE, t0, 50.0 if big else 30.0), Step(Ref.COURSE, t0, math.radians(90.0)))
    else:
        steps = ()
    level = wind if wind is not None else ("moderate" if name == "gust-rejection" else "none")
    ref = Reference(base=(alt, chi0, Va, 0.0), steps=steps)
    wf = WindField.from_level(level, alt, steady_ned=steady_wind, seed=seed)
    return Scenario(name=name, aircraft=ac, trim=tp, reference=ref, wind=wf, duration=duration or dur, seed=seed)


def trim_in_wind(tp: TrimPoint, ac: Aircraft,
                 steady_ned: tuple[float, float, float] | NDArray[np.float64]) -> TrimPoint:
    """The trim ``tp`` re-solved in a steady NED wind [m/s] (``tp`` itself if that is its wind already).

    Same airspeed, turn radius, altitude and sideslip (air-relative) and the same ground climb rate (the
    air-relative flight-path angle absorbs a change of the vertical wind); a wings-level trim keeps its
    ground course and crabs into the wind. A turning trim in a horizontal wind raises
    :class:`~fwctl.model.trim.TrimError` (no equilibrium).
    """
    w = np.asarray(steady_ned, dtype=float)
    if np.array_equal(w, np.asarray(tp.wind, dtype=float)):
        return tp
    course = tp.course if math.isinf(tp.R) else None
    climb = tp.Va * math.sin(tp.gamma) - float(tp.wind[2])  # ground climb rate [m/s]
    gamma = math.asin(max(-1.0, min(1.0, (climb + float(w[2])) / tp.Va)))
    return trim(ac, tp.Va, gamma, tp.R, tp.altitude, tp.beta, wind=w, course=course)


def with_wind(sc: Scenario, level: str, steady_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Scenario:
    """A copy of a scenario with another turbulence level and steady wind; it starts from the trim in that
    steady wind (:func:`trim_in_wind`)."""
    alt = sc.trim.altitude
    return replace(sc, trim=trim_in_wind(sc.trim, sc.aircraft, steady_ned),
                   wind=WindField.from_level(level, alt, steady_ned=steady_ned, seed=sc.seed))
