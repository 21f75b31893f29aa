"""Mission files: waypoints, orbits, the path kind, the wind and the start, in TOML (issue 25).

The five shipped missions are in ``fwctl/data/missions/`` (:data:`MISSIONS`); ``fwctl mission --mission
FILE`` reads a user's. Format (SI units; the keys of the issue's contract first, then optional ones)::

    name = "rectangle-fillets"     # default: the file name without .toml
    description = "..."            # optional
    path = "fillets"               # between waypoints: "lines", "fillets" or "dubins" (default "lines")
    radius = 120.0                 # fillet / Dubins radius [m]; default: from the bank limit (min_turn_radius)
    duration = 200.0               # optional time limit [s]; default from the path length and the airspeed

    [start]
    va = 25.0                      # [m/s]; default the aircraft file's [cruise]
    altitude = 100.0               # [m]; default the aircraft file's [cruise]

    [[waypoint]]                   # flown in order from the first, which is the start (none, or >= 2)
    n = 0.0                        # north [m]
    e = 0.0                        # east [m]
    altitude = 100.0               # [m]
    airspeed = 25.0                # optional [m/s]: from this waypoint's leg on

    [[orbit]]                      # flown after the last waypoint, in order
    center_n = 0.0                 # [m]
    center_e = 0.0                 # [m]
    radius = 150.0                 # [m]
    altitude = 100.0               # [m]
    direction = "cw"               # "cw" or "ccw"
    turns = 2.0                    # full turns, counted from the orbit's capture
    airspeed = 25.0                # optional [m/s]

    [wind]                         # as in scenario files (fwctl.sim.scenario_file): turbulence, steady, gust
    turbulence = "light"
    steady = [0.0, 5.0, 0.0]       # NED [m/s]

A mission without waypoints starts on its first orbit (at the circle's south point, on its tangent). A
mission ends when its last waypoint is reached or its last orbit flown. Every error is a
:class:`MissionFileError` naming the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.guidance import PATH_KINDS, Orbit, Waypoint
from fwctl.model.errors import DataFileError
from fwctl.model.params import Aircraft
from fwctl.model.wind import DiscreteGust
from fwctl.sim.scenario_file import ScenarioFileError, parse_scenario

__all__ = ["MISSIONS", "MissionFileError", "MissionSpec", "load_mission", "parse_mission", "read_mission"]

#: Names of the shipped missions (``fwctl/data/missions/<name>.toml``).
MISSIONS: tuple[str, ...] = ("rectangle-fillets", "dubins-tour", "orbit-steady-wind", "line-crosswind",
                             "line-strong-headwind")  # fmt: skip

_TOP = {"name", "description", "path", "radius", "duration", "start", "waypoint", "orbit", "wind"}
_START = {"va", "altitude"}
_WAYPOINT_REQ, _WAYPOINT_OPT = {"n", "e", "altitude"}, {"airspeed"}
_ORBIT_REQ, _ORBIT_OPT = {"center_n", "center_e", "radius", "altitude", "direction", "turns"}, {"airspeed"}
_DIRECTIONS = {"cw": 1, "ccw": -1}


class MissionFileError(DataFileError):
    """A mission file is malformed or asks for something impossible (names the file and the field)."""


@dataclass(frozen=True)
class MissionSpec:
    """A parsed, validated mission (SI units, radians).

    Attributes
    ----------
    name, description, source : str
        Mission name, one line on it, the file it came from.
    path : str
        Path kind between waypoints (:data:`fwctl.guidance.PATH_KINDS`).
    radius : float or None
        Fillet / Dubins radius [m]; None: from the bank limit.
    duration : float or None
        Time limit [s]; None: from the path length.
    start_va, start_altitude : float or None
        The ``[start]`` values [m/s, m]; None: the aircraft file's cruise.
    waypoints : tuple of Waypoint
    orbits : tuple of Orbit
    turbulence : str
        Dryden level.
    steady_wind : tuple of 3 float
        Steady NED wind [m/s].
    gusts : tuple of DiscreteGust
    """

    name: str
    description: str
    source: str
    path: str
    radius: float | None
    duration: float | None
    start_va: float | None
    start_altitude: float | None
    waypoints: tuple[Waypoint, ...]
    orbits: tuple[Orbit, ...]
    turbulence: str
    steady_wind: tuple[float, float, float]
    gusts: tuple[DiscreteGust, ...]


def read_mission(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The parsed TOML of a shipped mission (by name) or of a file (by path), and its source name.

    Raises
    ------
    MissionFileError
        Neither a shipped name nor an existing file, or invalid TOML.
    """
    s = str(name_or_path)
    if s in MISSIONS:
        text = (resources.files("fwctl") / "data" / "missions" / f"{s}.toml").read_text(encoding="utf-8")
        src = f"{s}.toml"
    else:
        p = Path(s)
        if not p.is_file():
            raise MissionFileError(s, "file", f"no such mission file (shipped missions: {', '.join(MISSIONS)})")
        text, src = p.read_text(encoding="utf-8"), str(p)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionFileError(src, "toml", f"invalid TOML: {exc}") from None
    raw.setdefault("name", Path(src).stem)
    return raw, src


def _num(src: str, fld: str, v: Any, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise MissionFileError(src, fld, f"must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise MissionFileError(src, fld, f"must be > 0, got {v!r}")
    return float(v)


def _entries(src: str, raw: Mapping[str, Any], key: str, req: set[str], opt: set[str]) -> list[dict[str, Any]]:
    items = raw.get(key, [])
    if not isinstance(items, list):
        raise MissionFileError(src, key, f"must be an array of tables ([[{key}]])")
    out = []
    for i, e in enumerate(items):
        fld = f"{key}[{i}]"
        if not isinstance(e, dict):
            raise MissionFileError(src, fld, f"must be a table ([[{key}]])")
        if extra := sorted(e.keys() - req - opt):
            raise MissionFileError(src, f"{fld}.{extra[0]}", f"unknown key (valid: {', '.join(sorted(req | opt))})")
        for k in sorted(req):
            if k not in e:
                raise MissionFileError(src, f"{fld}.{k}", "missing key")
        out.append(e)
    return out


def parse_mission(raw: Mapping[str, Any], ac: Aircraft, source: str = "<dict>") -> MissionSpec:
    """Validate a parsed mission file for an aircraft.

    Raises
    ------
    MissionFileError
        Naming ``source`` and the offending field.
    """
    src = source
    if extra := sorted(raw.keys() - _TOP):
        raise MissionFileError(src, extra[0], f"unknown key (valid: {', '.join(sorted(_TOP))})")
    name = raw.get("name", "mission")
    if not isinstance(name, str) or not name:
        raise MissionFileError(src, "name", f"must be a non-empty string, got {name!r}")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise MissionFileError(src, "description", f"must be a string, got {desc!r}")
    path = raw.get("path", "lines")
    if path not in PATH_KINDS:
        raise MissionFileError(src, "path", f"must be one of {', '.join(PATH_KINDS)}, got {path!r}")
    radius = _num(src, "radius", raw["radius"], positive=True) if "radius" in raw else None
    duration = _num(src, "duration", raw["duration"], positive=True) if "duration" in raw else None
    st = raw.get("start", {})
    if not isinstance(st, dict):
        raise MissionFileError(src, "start", "must be a table")
    if extra := sorted(st.keys() - _START):
        raise MissionFileError(src, f"start.{extra[0]}", f"unknown key (valid: {', '.join(sorted(_START))})")
    va = _num(src, "start.va", st["va"], positive=True) if "va" in st else None
    if va is not None and not ac.limits.Va_min <= va <= ac.limits.Va_max:
        raise MissionFileError(src, "start.va", f"{va:g} m/s is outside {ac.name}'s airspeed band "
                               f"[{ac.limits.Va_min:g}, {ac.limits.Va_max:g}] m/s")  # fmt: skip
    alt = _num(src, "start.altitude", st["altitude"], positive=True) if "altitude" in st else None
    wps = []
    for i, e in enumerate(_entries(src, raw, "waypoint", _WAYPOINT_REQ, _WAYPOINT_OPT)):
        fld = f"waypoint[{i}]"
        spd = math.nan
        if "airspeed" in e:
            spd = _num(src, f"{fld}.airspeed", e["airspeed"], positive=True)
            if not ac.limits.Va_min <= spd <= ac.limits.Va_max:
                raise MissionFileError(src, f"{fld}.airspeed", f"{spd:g} m/s is outside {ac.name}'s airspeed band "
                                       f"[{ac.limits.Va_min:g}, {ac.limits.Va_max:g}] m/s")  # fmt: skip
        wps.append(Waypoint(_num(src, f"{fld}.n", e["n"]), _num(src, f"{fld}.e", e["e"]),
                            _num(src, f"{fld}.altitude", e["altitude"], positive=True), spd))  # fmt: skip
    if len(wps) == 1:
        raise MissionFileError(src, "waypoint", "a waypoint path needs at least two waypoints (the first is the start)")
    for i, (a, b) in enumerate(zip(wps, wps[1:], strict=False)):
        if math.hypot(b.n - a.n, b.e - a.e) < 1.0:
            raise MissionFileError(src, f"waypoint[{i + 1}]", f"within 1 m of waypoint[{i}]")
    orbits = []
    for i, e in enumerate(_entries(src, raw, "orbit", _ORBIT_REQ, _ORBIT_OPT)):
        fld = f"orbit[{i}]"
        d = e["direction"]
        if d not in _DIRECTIONS:
            raise MissionFileError(src, f"{fld}.direction", f'must be "cw" or "ccw", got {d!r}')
        spd = _num(src, f"{fld}.airspeed", e["airspeed"], positive=True) if "airspeed" in e else math.nan
        orbits.append(Orbit(_num(src, f"{fld}.center_n", e["center_n"]), _num(src, f"{fld}.center_e", e["center_e"]),
                            _num(src, f"{fld}.radius", e["radius"], positive=True),
                            _num(src, f"{fld}.altitude", e["altitude"], positive=True), _DIRECTIONS[d],
                            _num(src, f"{fld}.turns", e["turns"], positive=True), spd))  # fmt: skip
    if not wps and not orbits:
        raise MissionFileError(src, "waypoint", "a mission needs waypoints ([[waypoint]]) or an orbit ([[orbit]])")
    try:  # the [wind] table is the scenario files' (same keys, same checks, same field names)
        spec = parse_scenario({"wind": raw.get("wind", {})}, ac, src)
    except ScenarioFileError as exc:
        raise MissionFileError(src, exc.field, str(exc).split("] ", 1)[-1]) from None
    return MissionSpec(name=name, description=desc, source=src, path=path, radius=radius, duration=duration,
                       start_va=va, start_altitude=alt, waypoints=tuple(wps), orbits=tuple(orbits),
                       turbulence=spec.turbulence, steady_wind=spec.steady_wind, gusts=spec.gusts)  # fmt: skip


def load_mission(name_or_path: str | Path, ac: Aircraft) -> MissionSpec:
    """Read and validate a shipped mission (by name) or a mission file (by path) for an aircraft."""
    raw, src = read_mission(name_or_path)
    return parse_mission(raw, ac, src)
