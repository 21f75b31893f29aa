"""Scenarios: frozen data describing one closed-loop run.

A scenario holds the aircraft, the initial trim, the reference profile, the wind, the duration, the plant
step and the seed. :func:`standard_scenario` builds the standard set: ``altitude-step``, ``course-step``,
``airspeed-step``, ``climbing-turn`` and ``gust-rejection``, each loaded from its scenario file in
``fwctl/data/scenarios`` (format: :mod:`fwctl.sim.scenario_file`); users write their own files or build a
:class:`Scenario` and :class:`Reference` directly.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fwctl.design.protocol import NREF, Ref
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimError, TrimPoint, sideslip_request, trim
from fwctl.model.wind import LEVELS, WindField
from fwctl.sim.scenario_file import (
    MAX_RUN_SAMPLES,
    SCENARIOS,
    ScenarioFileError,
    ScenarioSpec,
    StartOverride,
    parse_scenario,
    read_scenario,
)

#: The seed every command and function uses unless told otherwise.
DEFAULT_SEED = 0

#: No start-condition override: the file's [start], then the aircraft's cruise condition.
NO_OVERRIDE = StartOverride()

__all__ = ["DEFAULT_SEED", "NO_OVERRIDE", "ReferenceAfterEndWarning", "StartConditionError", "Step", "Reference",
           "Scenario", "SCENARIOS", "StartOverride", "load_scenario", "scenario_from_spec", "standard_scenario",
           "scenario_trim_condition", "start_reference", "trim_in_wind", "with_wind"]  # fmt: skip


class ReferenceAfterEndWarning(UserWarning):
    """A reference change comes after the end of a run shortened below its scenario's duration."""


class StartConditionError(ValueError):
    """The start condition given as arguments (not read from the scenario file) cannot be trimmed."""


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
    """Piecewise reference: base values (altitude [m], course [rad], airspeed [m/s], sideslip [rad]) plus steps.

    ``follow`` holds ramps that keep a climbing or turning start in equilibrium (see :func:`start_reference`):
    they are part of the reference but not commanded changes, so :meth:`step_of` leaves them out.
    """

    base: tuple[float, float, float, float]
    steps: tuple[Step, ...] = ()
    follow: tuple[Step, ...] = ()

    def __post_init__(self) -> None:
        if len(self.base) != NREF:
            raise ValueError(f"Reference.base needs {NREF} values (altitude, course, airspeed, sideslip)")
        for s in self.steps + self.follow:
            if not 0 <= s.channel < NREF:
                raise ValueError(f"Step.channel must be in [0, {NREF}), got {s.channel}")
            if s.ramp < 0:
                raise ValueError(f"Step.ramp must be >= 0, got {s.ramp}")

    def sample(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Reference values at times ``t`` (n,), shape (n, 4)."""
        t = np.asarray(t, dtype=float)
        out = np.tile(np.asarray(self.base, dtype=float), (len(t), 1))
        for s in self.steps + self.follow:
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
    description : str
        One line on what the run does.
    source : str
        The scenario file it was loaded from ("" if built in code).
    start_note : str
        Where the start condition came from (command line, scenario file, aircraft file's cruise).
    """

    name: str
    aircraft: Aircraft
    trim: TrimPoint
    reference: Reference
    wind: WindField = field(default_factory=WindField)
    duration: float = 40.0
    dt: float = 0.01
    seed: int = DEFAULT_SEED
    actuator_lag: float = 0.0
    description: str = ""
    source: str = ""
    start_note: str = ""

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise ValueError(f"Scenario.duration must be > 0 s, got {self.duration}")
        if not 0 < self.dt <= 0.05:
            raise ValueError(f"Scenario.dt must be in (0, 0.05] s, got {self.dt}")
        if self.actuator_lag < 0:
            raise ValueError(f"Scenario.actuator_lag must be >= 0 s, got {self.actuator_lag}")

    def start_line(self) -> str:
        """The start condition in words (degrees): what every command prints."""
        tp = self.trim
        turn = "" if math.isinf(tp.R) else f", R = {tp.R:g} m"
        where = f" ({self.start_note})" if self.start_note else ""
        return (f"start: Va = {tp.Va:g} m/s, h = {tp.altitude:g} m, gamma = {math.degrees(tp.gamma):g} deg"
                f"{turn}{where}")  # fmt: skip

    @property
    def n_steps(self) -> int:
        """Number of plant steps."""
        return int(round(self.duration / self.dt))


def scenario_trim_condition(ac: Aircraft) -> tuple[float, float]:
    """(airspeed [m/s], altitude [m]) the standard scenarios start from: the aircraft file's ``[cruise]``.

    Aerosonde: 25 m/s at 100 m (its cruise). Cessna: 55 m/s at 1524 m, so that the +10 m/s airspeed step
    stays within full throttle (at 62.4 m/s the +10 m/s step would need 103 % throttle).
    """
    return ac.cruise.Va, ac.cruise.altitude


def standard_scenario(
    name: str,
    ac: Aircraft,
    wind: str | None = None,
    seed: int = DEFAULT_SEED,
    duration: float | None = None,
    steady_wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    *,
    va: float | None = None,
    altitude: float | None = None,
    gamma: float | None = None,
) -> Scenario:
    """Build one of :data:`SCENARIOS` for an aircraft, from its file in ``fwctl/data/scenarios``.

    Parameters
    ----------
    name : str
        Scenario name.
    ac : Aircraft
        Aircraft.
    wind : str, optional
        Turbulence level (``none``, ``light``, ``moderate``, ``severe``); default the file's: ``none``,
        except ``moderate`` for ``gust-rejection``.
    seed : int
        Seed of the turbulence and the sensors.
    duration : float, optional
        Override the scenario's duration [s].
    steady_wind : tuple of 3 float
        Steady NED wind [m/s]. The run starts from the trim in that air mass: air-relative trim, heading
        crabbed so that the ground course is the commanded one, flight path over the ground as requested
        (level by default; a vertical wind ``wd`` changes the air-relative flight-path angle).
    va, altitude, gamma : float, optional
        Start airspeed [m/s], altitude [m] and flight-path angle [rad]; default the aircraft's cruise
        condition (``ac.cruise``), level.

    Raises
    ------
    ValueError
        Unknown scenario or wind level (the message lists the valid names).
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS)}")
    if wind is not None and wind not in LEVELS:
        raise ValueError(f"unknown wind level {wind!r}; valid: {', '.join(LEVELS)}")
    return load_scenario(name, ac, wind=wind, seed=seed, duration=duration, steady_wind=tuple(steady_wind),
                         start=StartOverride(va, altitude, gamma))  # fmt: skip


def start_reference(tp: TrimPoint, duration: float) -> tuple[tuple[float, float, float, float], tuple[Step, ...]]:
    """References that hold a trim: base values and the ramps of its steady climb and turn.

    Parameters
    ----------
    tp : TrimPoint
        Start trim (course 0 at t = 0).
    duration : float
        Run length [s].

    Returns
    -------
    base : tuple of 4 float
        (altitude [m], course [rad], airspeed [m/s], sideslip [rad]).
    steps : tuple of Step
        An altitude ramp at Va sin(gamma) and a course ramp at the trim's turn rate over the whole run
        (none for a level, straight trim).
    """
    base = (tp.altitude, 0.0, tp.Va, 0.0)
    steps = []
    hdot = tp.Va * math.sin(tp.gamma) - float(tp.wind[2])  # over the ground: gamma is air-relative
    if hdot != 0.0:
        steps.append(Step(Ref.ALTITUDE, 0.0, hdot * duration, ramp=duration))
    if not math.isinf(tp.R):
        steps.append(Step(Ref.COURSE, 0.0, tp.psi_dot * duration, ramp=duration))
    return base, tuple(steps)


def load_scenario(
    name_or_path: str | Path,
    ac: Aircraft,
    *,
    wind: str | None = None,
    seed: int = DEFAULT_SEED,
    duration: float | None = None,
    steady_wind: tuple[float, float, float] | None = None,
    start: StartOverride = NO_OVERRIDE,
    start_trim: TrimPoint | None = None,
) -> Scenario:
    """Load a scenario file (or a standard scenario by name) for an aircraft.

    Parameters
    ----------
    name_or_path : str or Path
        One of :data:`SCENARIOS` or the path of a TOML file (format: :mod:`fwctl.sim.scenario_file`).
    ac : Aircraft
        The aircraft.
    wind : str, optional
        Turbulence level overriding the file's ``[wind] turbulence``.
    seed : int
        Seed of the turbulence and the sensors.
    duration : float, optional
        Simulated time [s] overriding the file's.
    steady_wind : tuple of 3 float, optional
        Steady NED wind [m/s] overriding the file's.
    start : StartOverride
        Start-condition values overriding the file's ``[start]`` and the aircraft's cruise condition.
    start_trim : TrimPoint, optional
        Start exactly at this trim (overrides ``start`` and the file's ``[start]``); a climbing or turning
        trim makes the altitude or course reference follow it.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioFileError
        Naming the file and the field: unknown key, wrong type, impossible value, or a start condition the
        aircraft cannot trim at.
    """
    raw, src = read_scenario(name_or_path)
    spec = parse_scenario(raw, ac, src)
    return scenario_from_spec(spec, ac, wind=wind, seed=seed, duration=duration, steady_wind=steady_wind,
                              start=start, start_trim=start_trim)  # fmt: skip


def scenario_from_spec(
    spec: ScenarioSpec,
    ac: Aircraft,
    *,
    wind: str | None = None,
    seed: int = DEFAULT_SEED,
    duration: float | None = None,
    steady_wind: tuple[float, float, float] | None = None,
    start: StartOverride = NO_OVERRIDE,
    start_trim: TrimPoint | None = None,
) -> Scenario:
    """The :class:`Scenario` of a parsed scenario file (arguments as :func:`load_scenario`)."""
    src = spec.source
    if wind is not None and wind not in LEVELS:
        raise ValueError(f"unknown wind level {wind!r}; valid: {', '.join(LEVELS)}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration:g}")
    dur = spec.duration if duration is None else float(duration)
    if dur / spec.dt > MAX_RUN_SAMPLES:
        raise ValueError(f"duration {dur:g} s at dt = {spec.dt:g} s is {dur / spec.dt:.3g} samples; a run holds at "
                         f"most {MAX_RUN_SAMPLES:.0e} ({MAX_RUN_SAMPLES * spec.dt:g} s)")  # fmt: skip
    sw = spec.steady_wind if steady_wind is None else tuple(steady_wind)
    if start_trim is not None:
        if start_trim.aircraft != ac.name:
            raise ValueError(f"the start trim is of {start_trim.aircraft}, not of {ac.name}")
        try:
            tp = trim_in_wind(start_trim, ac, sw)
        except TrimError as exc:
            raise ScenarioFileError(src, "start", f"cannot start {ac.name} there: {exc}") from None
        note = "given trim" if tp is start_trim else "given trim, re-trimmed in the steady wind"
    else:
        cr = ac.cruise
        Va = next(v for v in (start.Va, spec.start_va, cr.Va) if v is not None)
        alt = next(v for v in (start.altitude, spec.start_altitude, cr.altitude) if v is not None)
        gamma = next(v for v in (start.gamma, spec.start_gamma, 0.0) if v is not None)
        try:
            if any(sw):  # in that air mass: the ground path of gamma, on course 0 (crabbed)
                gamma_air = math.asin(max(-1.0, min(1.0, math.sin(gamma) + float(sw[2]) / Va)))
                tp = trim(ac, Va, gamma=gamma_air, altitude=alt, wind=sw, course=0.0)
            else:
                tp = trim(ac, Va, gamma=gamma, altitude=alt)
        except TrimError as exc:
            given = [f"{k} {v:g}" for k, v in (("--va", start.Va), ("--altitude", start.altitude)) if v is not None]
            if start.gamma is not None:
                given.append(f"--gamma {math.degrees(start.gamma):g}")
            if steady_wind is not None and any(steady_wind):
                given.append("--steady-wind " + " ".join(f"{w:g}" for w in steady_wind))
            if given:  # the user's start, not the file's: name what they gave
                raise StartConditionError(f"cannot start {ac.name} at {', '.join(given)} (start of {spec.name}): {exc}"
                                          ) from None  # fmt: skip
            raise ScenarioFileError(src, "start", f"cannot start {ac.name} there: {exc}") from None
        note = _start_note(ac, start, spec)
    base, ramps = start_reference(tp, dur)
    steps = tuple(Step(*st) for st in spec.steps(base, dur))
    late = sorted({st.time for st in steps if st.time >= dur})
    if late:  # only a shortened run gets here: a file's own late change is a ScenarioFileError
        warnings.warn(f"{spec.name}: reference change(s) at {', '.join(f'{t:g}' for t in late)} s come at or after the "
                      f"end of the {dur:g} s run and are not flown; their metrics are absent",
                      ReferenceAfterEndWarning, stacklevel=2)  # fmt: skip
    level = spec.turbulence if wind is None else wind
    wf = WindField.from_level(level, tp.altitude, steady_ned=sw, seed=seed, gusts=spec.gusts)  # type: ignore[arg-type]
    ref = Reference(base=base, steps=steps, follow=ramps)
    return Scenario(name=spec.name, aircraft=ac, trim=tp, reference=ref, wind=wf, duration=dur, dt=spec.dt,
                    seed=seed, actuator_lag=spec.actuator_lag,
                    description=spec.description, source=src, start_note=note)  # fmt: skip


def _start_note(ac: Aircraft, start: StartOverride, spec: ScenarioSpec) -> str:
    """Where the start condition came from, for the printed start line."""
    parts = []
    cli = {k for k, v in (("Va", start.Va), ("altitude", start.altitude), ("gamma", start.gamma)) if v is not None}
    fil = {k for k, v in (("Va", spec.start_va), ("altitude", spec.start_altitude), ("gamma", spec.start_gamma))
           if v is not None} - cli  # fmt: skip
    if cli:
        parts.append("command line")
    if fil:
        parts.append("scenario file")
    if not {"Va", "altitude"} <= cli | fil:
        parts.append(f"{ac.source} [cruise]" if ac.cruise.stated else
                     f"{ac.source} has no [cruise]: mid-envelope airspeed")  # fmt: skip
    return ", ".join(parts)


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
    return trim(ac, tp.Va, gamma, tp.R, tp.altitude, sideslip_request(ac, tp), wind=w, course=course)


def with_wind(sc: Scenario, level: str, steady_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Scenario:
    """A copy of a scenario with another turbulence level and steady wind; it starts from the trim in that
    steady wind (:func:`trim_in_wind`)."""
    alt = sc.trim.altitude
    return replace(sc, trim=trim_in_wind(sc.trim, sc.aircraft, steady_ned),
                   wind=WindField.from_level(level, alt, steady_ned=steady_ned, seed=sc.seed))
