"""The requirements ``fwctl tune`` designs to: goal kinds, their TOML file with units, and the merge of the shipped
defaults, the aircraft file's ``[requirements]`` table and a user's file.

A requirements file holds one ``[requirements]`` table. Each goal is a sub-table named ``"<kind>"`` (every point of
its kind) or ``"<kind> <point>"`` (one point; it replaces the generic goal there) with the keys ``limit``
(number), ``unit`` (one of the kind's :data:`UNITS`), ``hard`` (bool, default false) and ``enabled`` (bool,
default true; false drops the goal). ``[requirements.steps]`` gives the step sizes of the step-response and
actuator-rate goals, ``<channel> = { value = ..., unit = "..." }``. Later files override earlier ones goal by goal.

Goal kinds (:data:`KINDS`): the sense (``>=`` or ``<=``), the canonical unit (SI, radians inside the code; margins
in dB and degrees as ``fwctl analyze`` names them), the points (``margin``: every actuator input and cascade break
point; ``actuator``: the actuator inputs; ``cascade``: the cascade commands ``phi_c``, ``theta_c``;
``reference``: the reference channels; ``""``: one global value) and a scale [canonical unit] that normalizes
the violation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.model.errors import DataFileError, read_toml
from fwctl.model.state import INPUT_NAMES

__all__ = ["KINDS", "UNITS", "CHANNELS", "CASCADES", "GoalKind", "Goal", "Requirements", "RequirementsFileError",
           "load_requirements", "parse_requirements"]  # fmt: skip


class RequirementsFileError(DataFileError):
    """A requirements file (or an aircraft file's ``[requirements]`` table) is malformed."""


@dataclass(frozen=True)
class GoalKind:
    """One kind of goal.

    Attributes
    ----------
    sense : str
        ``">="`` (the value must reach the limit) or ``"<="``; the phase margin counts in magnitude.
    unit : str
        Canonical unit of its value and limit.
    points : str
        ``"margin"``, ``"actuator"``, ``"cascade"``, ``"reference"`` or ``""`` (module docstring).
    scale : float
        Normalization of the violation [canonical unit]: the score of a goal is
        ``1 + (value - limit) / scale`` for ``<=`` (``1 + (limit - value) / scale`` for ``>=``), met at <= 1.
    text : str
        What it is, in words.
    """

    sense: str
    unit: str
    points: str
    scale: float
    text: str


#: Goal kinds.
KINDS: dict[str, GoalKind] = {
    "gain_margin_upper_db": GoalKind(">=", "dB", "margin", 6.0, "gain-increase margin, loop at a time"),
    "gain_margin_lower_db": GoalKind("<=", "dB", "margin", 6.0, "gain-reduction margin, loop at a time"),
    "phase_margin_deg": GoalKind(">=", "deg", "margin", 45.0, "phase margin (in magnitude), loop at a time"),
    "disk_gain_margin_db": GoalKind(">=", "dB", "margin", 6.0, "balanced disk gain margin, loop at a time"),
    "simultaneous_disk_gain_margin_db": GoalKind(">=", "dB", "", 4.0,
                                                 "balanced disk gain margin, simultaneous at the actuator inputs"),
    "Ms": GoalKind("<=", "-", "", 1.0, "peak of sigma_max(S) at the actuator inputs"),
    "Mt": GoalKind("<=", "-", "", 1.0, "peak of sigma_max(T) at the actuator inputs"),
    "closed_loop_max_real": GoalKind("<=", "1/s", "", 0.1, "largest real part of the closed-loop poles"),
    "closed_loop_damping": GoalKind(">=", "-", "", 0.35,
                                    "lowest damping of the oscillatory closed-loop poles inside the bandwidth"),
    "crossover_max_rad_s": GoalKind("<=", "rad/s", "margin", 8.0, "highest gain crossover of the loop"),
    "crossover_min_rad_s": GoalKind(">=", "rad/s", "margin", 1.0, "lowest gain crossover of the loop"),
    "crossover_separation": GoalKind(">=", "-", "cascade", 2.0,
                                     "inner loop's crossover over the cascade's outer loop's"),
    "overshoot_percent": GoalKind("<=", "%", "reference", 10.0, "overshoot of the step response"),
    "settling_time_s": GoalKind("<=", "s", "reference", 10.0, "2 % settling time of the step response"),
    "actuator_rate_fraction": GoalKind("<=", "-", "actuator", 1.0,
                                       "peak actuator rate in the steps over its rate limit"),
}  # fmt: skip

#: Accepted units of each canonical unit: unit -> factor to the canonical unit (value_canonical = factor value).
UNITS: dict[str, dict[str, float]] = {
    "dB": {"dB": 1.0},
    "deg": {"deg": 1.0, "rad": 180.0 / math.pi},
    "-": {"-": 1.0, "%": 0.01},
    "1/s": {"1/s": 1.0},
    "rad/s": {"rad/s": 1.0, "Hz": 2.0 * math.pi, "deg/s": math.pi / 180.0},
    "%": {"%": 1.0, "-": 100.0},
    "s": {"s": 1.0, "ms": 1e-3, "min": 60.0},
}

#: Reference channels: name -> (reference input, tracked output, canonical unit of its step, accepted units).
CHANNELS: dict[str, tuple[str, str, str, dict[str, float]]] = {
    "altitude": ("altitude_ref", "h", "m", {"m": 1.0, "ft": 0.3048}),
    "course": ("course_ref", "chi", "rad", {"rad": 1.0, "deg": math.pi / 180.0}),
    "airspeed": ("airspeed_ref", "va", "m/s", {"m/s": 1.0, "kn": 1852.0 / 3600.0}),
}

#: Cascade commands and the inner loop (actuator input) each drives.
CASCADES: dict[str, str] = {"phi_c": "delta_a", "theta_c": "delta_e"}

_POINTS = {"margin": INPUT_NAMES + tuple(CASCADES), "actuator": INPUT_NAMES, "cascade": tuple(CASCADES),
           "reference": tuple(CHANNELS), "": ()}  # fmt: skip
_KEYS = ("limit", "unit", "hard", "enabled")


@dataclass(frozen=True)
class Goal:
    """One goal of a requirements set (generic: ``at == ""`` for a kind with points; or at one point).

    Attributes
    ----------
    kind : str
        A :data:`KINDS` key.
    at : str
        Point, or ``""``.
    limit : float
        Limit [canonical unit of the kind].
    unit : str
        The unit the file gave (values are reported in it).
    hard : bool
        Must hold (else: minimized).
    source : str
        The file the goal came from.
    """

    kind: str
    at: str
    limit: float
    unit: str
    hard: bool
    source: str = ""

    @property
    def name(self) -> str:
        """``"<kind>"`` or ``"<kind> <point>"`` (as ``fwctl analyze`` names its requirements)."""
        return f"{self.kind} {self.at}" if self.at else self.kind

    @property
    def factor(self) -> float:
        """Factor from the given unit to the canonical one."""
        return UNITS[KINDS[self.kind].unit][self.unit]

    def shown(self, value: float) -> float:
        """A value [canonical unit] in the goal's unit."""
        return value / self.factor

    def at_point(self, point: str) -> Goal:
        """This generic goal at one point."""
        return Goal(self.kind, point, self.limit, self.unit, self.hard, self.source)


@dataclass(frozen=True)
class Requirements:
    """A merged requirements set.

    Attributes
    ----------
    goals : tuple of Goal
        Enabled goals, generic and per point.
    steps : dict of str to float
        Step size per reference channel [m, rad, m/s].
    sources : tuple of str
        The files merged, in order.
    """

    goals: tuple[Goal, ...]
    steps: dict[str, float]
    sources: tuple[str, ...]

    def expand(self, points: dict[str, tuple[str, ...]]) -> tuple[Goal, ...]:
        """The goals at the points a design has.

        Parameters
        ----------
        points : dict of str to tuple of str
            Point class (``"margin"``, ``"actuator"``, ``"cascade"``, ``"reference"``) -> the design's points.

        Returns
        -------
        tuple of Goal
            Every goal with a point: a per-point goal where one is given, the generic goal elsewhere; goals at points
            the design lacks (e.g. ``theta_c`` for an LQR) are left out.
        """
        out: list[Goal] = []
        specific = {(g.kind, g.at): g for g in self.goals if g.at}
        for g in self.goals:
            kind = KINDS[g.kind]
            if not kind.points:
                out.append(g)
            elif not g.at:
                out += [specific.get((g.kind, p), g.at_point(p)) for p in points.get(kind.points, ())]
        generic = {g.kind for g in self.goals if not g.at}
        for (k, p), g in specific.items():  # a per-point goal without a generic one
            if k not in generic and p in points.get(KINDS[k].points, ()):
                out.append(g)
        return tuple(out)


def _goal(source: str, name: str, table: Any) -> Goal | None:
    where = f"requirements.{name}"
    parts = name.split()
    if not parts or len(parts) > 2 or parts[0] not in KINDS:
        raise RequirementsFileError(source, where, f"unknown goal {name!r}; a goal is named '<kind>' or "
                                    f"'<kind> <point>' with kind one of {', '.join(KINDS)}")  # fmt: skip
    kind = KINDS[parts[0]]
    at = parts[1] if len(parts) == 2 else ""
    valid_points = _POINTS[kind.points]
    if at and at not in valid_points:
        raise RequirementsFileError(
            source,
            where,
            f"unknown point {at!r} for {parts[0]}"
            + (f"; valid: {', '.join(valid_points)}" if valid_points else ": it is one global value"),
        )
    if not isinstance(table, dict):
        raise RequirementsFileError(source, where, "must be a table with limit, unit and hard")
    if extra := sorted(set(table) - set(_KEYS)):
        raise RequirementsFileError(source, f"{where}.{extra[0]}", f"unknown key (valid keys: {', '.join(_KEYS)})")
    enabled = table.get("enabled", True)
    hard = table.get("hard", False)
    for key, v in (("enabled", enabled), ("hard", hard)):
        if not isinstance(v, bool):
            raise RequirementsFileError(source, f"{where}.{key}", f"must be true or false, got {v!r}")
    if not enabled:
        return None
    limit, unit = table.get("limit"), table.get("unit")
    if isinstance(limit, bool) or not isinstance(limit, int | float) or not math.isfinite(limit):
        raise RequirementsFileError(source, f"{where}.limit", f"must be a finite number, got {limit!r}")
    units = UNITS[kind.unit]
    if unit not in units:
        raise RequirementsFileError(source, f"{where}.unit", f"bad unit {unit!r} for {parts[0]} (valid: "
                                    f"{', '.join(units)})")  # fmt: skip
    return Goal(parts[0], at, float(limit) * units[unit], unit, hard, source)


def _steps(source: str, raw: Any) -> dict[str, float]:
    if not isinstance(raw, dict):
        raise RequirementsFileError(source, "requirements.steps", "must be a table of <channel> = {value, unit}")
    out = {}
    for ch, spec in raw.items():
        where = f"requirements.steps.{ch}"
        if ch not in CHANNELS:
            raise RequirementsFileError(source, where, f"unknown channel (valid: {', '.join(CHANNELS)})")
        units = CHANNELS[ch][3]
        if not isinstance(spec, dict) or set(spec) != {"value", "unit"}:
            raise RequirementsFileError(source, where, 'must be { value = <number>, unit = "<unit>" }')
        v, u = spec["value"], spec["unit"]
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
            raise RequirementsFileError(source, f"{where}.value", f"must be a positive number, got {v!r}")
        if u not in units:
            raise RequirementsFileError(source, f"{where}.unit", f"bad unit {u!r} (valid: {', '.join(units)})")
        out[ch] = float(v) * units[u]
    return out


def parse_requirements(raw: Any, source: str) -> tuple[dict[str, Goal | None], dict[str, float]]:
    """Parse one ``[requirements]`` table.

    Parameters
    ----------
    raw : dict
        The table's contents.
    source : str
        Its file (in messages).

    Returns
    -------
    goals : dict of str to Goal or None
        Goal name -> goal (None: disabled).
    steps : dict of str to float
        Step sizes given [m, rad, m/s].

    Raises
    ------
    RequirementsFileError
        Naming the file and the goal or key: an unknown goal kind or point, a missing or bad limit, a bad unit, an
        unknown key.
    """
    if not isinstance(raw, dict):
        raise RequirementsFileError(source, "requirements", "must be a table of goals")
    goals: dict[str, Goal | None] = {}
    steps: dict[str, float] = {}
    for name, table in raw.items():
        if name == "steps":
            steps = _steps(source, table)
        else:
            goals[" ".join(name.split())] = _goal(source, name, table)
    return goals, steps


def _file_table(path: Path | Any, source: str, key_required: bool) -> Any:
    raw = read_toml(path, source, RequirementsFileError)
    extra = sorted(set(raw) - {"requirements"}) if key_required else []
    if extra:
        raise RequirementsFileError(source, extra[0], "unknown table (a requirements file holds [requirements])")
    if key_required and "requirements" not in raw:
        raise RequirementsFileError(source, "requirements", "missing table")
    return raw.get("requirements")


def load_requirements(ac: Any = None, path: str | Path | None = None) -> Requirements:
    """The requirements of a design: the shipped defaults, then the aircraft file's ``[requirements]``, then a file.

    Parameters
    ----------
    ac : Aircraft, optional
        The aircraft; its file (``ac.source``, a shipped name or a path) is read again for the optional
        ``[requirements]`` table (the aircraft loader accepts the table and leaves it to this module).
    path : str or Path, optional
        A user's requirements file.

    Raises
    ------
    RequirementsFileError
        For a malformed table (see :func:`parse_requirements`) or an unreadable file.
    """
    layers: list[tuple[Any, str]] = [(_file_table(resources.files("fwctl") / "data" / "requirements.toml",
                                                  "requirements.toml", True), "requirements.toml")]  # fmt: skip
    if ac is not None:
        src = str(getattr(ac, "source", ""))
        ship = resources.files("fwctl") / "data" / src
        if src.endswith(".toml") and "/" not in src and "\\" not in src and ship.is_file():
            table = _file_table(ship, src, False)
        elif src and Path(src).is_file():
            table = _file_table(Path(src), src, False)
        else:
            table = None
        if table is not None:
            layers.append((table, src))
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise RequirementsFileError(str(path), "file", "no such requirements file")
        layers.append((_file_table(p, str(path), True), str(path)))
    goals: dict[str, Goal | None] = {}
    steps: dict[str, float] = {}
    for raw, src in layers:
        g, s = parse_requirements(raw, src)
        goals.update(g)
        steps.update(s)
    missing = [c for c in CHANNELS if c not in steps]
    if missing:
        raise RequirementsFileError(layers[0][1], "requirements.steps", f"no step size for {missing}")
    return Requirements(tuple(g for g in goals.values() if g is not None), steps, tuple(s for _, s in layers))
