"""Scenario files: a closed-loop run described in TOML, loaded for any aircraft.

The five standard scenarios are shipped as such files (``fwctl/data/scenarios/*.toml``); a user's file is
loaded the same way (``fwctl simulate --scenario my_run.toml``). Format (every key but ``[[reference]]``
entries is optional; units are SI except the keys ending in ``_deg``, which are degrees)::

    name = "climb-and-turn"        # default: the file name without .toml
    description = "..."
    duration = 60.0                # simulated time [s] (default 40)
    dt = 0.01                      # plant step [s] (default 0.01)
    actuator_lag = 0.0             # first-order actuator time constant [s] (default 0: none)

    [start]                        # each key defaults to the aircraft file's [cruise]
    airspeed = 25.0                # [m/s]
    altitude = 100.0               # [m]
    gamma_deg = 0.0                # flight-path angle [deg]

    [wind]
    turbulence = "none"            # none, light, moderate or severe (Dryden presets)
    steady = [0.0, 0.0, 0.0]       # steady wind, NED [m/s]

    [[wind.gust]]                  # any number of 1-cosine gusts
    start = 10.0                   # onset [s]
    duration = 2.0                 # [s]
    amplitude = [0.0, 0.0, 3.0]    # peak [m/s]
    frame = "body"                 # "body" (ug, vg, wg) or "ned" (added to the steady wind)

    [[reference]]                  # any number of entries, added on top of the start condition
    channel = "altitude"           # altitude [m], airspeed [m/s], course [deg], sideslip [deg]
    kind = "step"                  # step, ramp, sequence, climb_rate or flight_path_angle
    time = 1.0                     # when it starts [s]
    delta = 20.0                   # change; delta_deg for course and sideslip

    [aircraft.cessna172]           # overrides for one aircraft, by its file's name: top-level keys replace
    duration = 90.0                # the file's, tables ([start], [wind]) are merged key by key, and a
                                   # reference list replaces the whole list

Reference kinds: ``step`` (``time``, ``delta``), ``ramp`` (``time``, ``delta``, ``duration`` [s]),
``sequence`` (``times`` [s] and ``values``: offsets from the start value held from each time, optional
``ramp`` [s] per change), ``climb_rate`` (altitude only: ``time``, ``rate`` [m/s], optional ``until`` [s],
default the end of the run) and ``flight_path_angle`` (altitude only: ``time``, ``gamma_deg``, optional
``until``; the climb rate is the commanded airspeed at ``time`` times sin(gamma)). For ``course`` and
``sideslip`` the keys are ``delta_deg`` and ``values_deg``.

A start that climbs (``gamma_deg``) or a start from a turning trim makes the altitude (course) reference
follow that steady climb (turn) for the whole run, so that the start is an equilibrium of the closed loop.
Every error is a :class:`ScenarioFileError` naming the file and the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.design.protocol import REF_NAMES, Ref
from fwctl.model.aero import check_altitude
from fwctl.model.errors import DataFileError, read_toml
from fwctl.model.params import Aircraft
from fwctl.model.wind import LEVELS, DiscreteGust

__all__ = ["ENVELOPE_SCENARIOS", "SCENARIOS", "SHIPPED_SCENARIOS", "ScenarioFileError", "ScenarioSpec", "StartOverride",
           "parse_scenario", "read_scenario"]

#: Names of the standard scenarios (shipped as ``fwctl/data/scenarios/<name>.toml``).
SCENARIOS: tuple[str, ...] = ("altitude-step", "course-step", "airspeed-step", "climbing-turn", "gust-rejection")
#: Scenarios across the envelope, shipped beside the standard ones but not flown by default.
ENVELOPE_SCENARIOS: tuple[str, ...] = ("airspeed-sweep", "long-climb")
#: Every scenario loadable by name.
SHIPPED_SCENARIOS: tuple[str, ...] = SCENARIOS + ENVELOPE_SCENARIOS

#: Most plant samples in one run (its time series are held in memory: about 0.5 kB a sample).
MAX_RUN_SAMPLES = 1_000_000
#: One reference change: (channel (Ref index), start time [s], change [m, rad, m/s], ramp duration [s]).
StepTuple = tuple[int, float, float, float]

_TOP = {"name", "description", "duration", "dt", "actuator_lag", "start", "wind", "reference", "aircraft"}
_START = {"airspeed", "altitude", "gamma_deg"}
_WIND = {"turbulence", "steady", "gust"}
_GUST = {"start", "duration", "amplitude", "frame"}
_KINDS = {
    "step": ({"time"}, set()),
    "ramp": ({"time", "duration"}, set()),
    "sequence": ({"times"}, {"ramp"}),
    "climb_rate": ({"time", "rate"}, {"until"}),
    "flight_path_angle": ({"time", "gamma_deg"}, {"until"}),
}
_ANGLE = {"course", "sideslip"}


class ScenarioFileError(DataFileError):
    """A scenario file is malformed or asks for something impossible.

    Attributes
    ----------
    source : str
        The file (or ``"<dict>"``).
    field : str
        Dotted name of the offending field, e.g. ``"reference[2].delta_deg"``.
    """


@dataclass(frozen=True, slots=True)
class StartOverride:
    """Start-condition values given by the caller (command-line flags); each overrides the file and cruise.

    Attributes
    ----------
    Va : float or None
        Airspeed [m/s]; None: not given.
    altitude : float or None
        Altitude [m]; None: not given.
    gamma : float or None
        Flight-path angle [rad]; None: not given.
    """

    Va: float | None = None
    altitude: float | None = None
    gamma: float | None = None


@dataclass(frozen=True, slots=True)
class ScenarioSpec:
    """A parsed, validated scenario file for one aircraft (its overrides applied); SI units and radians.

    Attributes
    ----------
    name, description, source : str
        Scenario name, one-line description, file it came from.
    duration, dt, actuator_lag : float
        Simulated time, plant step and actuator time constant [s].
    start_va, start_altitude, start_gamma : float or None
        The file's ``[start]`` values [m/s, m, rad]; None where the file gives none.
    turbulence : str
        Dryden level.
    steady_wind : tuple of 3 float
        Steady NED wind [m/s].
    gusts : tuple of DiscreteGust
        1-cosine gusts.
    commands : tuple of dict
        The validated ``[[reference]]`` entries, resolved to steps by :meth:`steps`.
    """

    name: str
    description: str
    source: str
    duration: float
    dt: float
    actuator_lag: float
    start_va: float | None
    start_altitude: float | None
    start_gamma: float | None
    turbulence: str
    steady_wind: tuple[float, float, float]
    gusts: tuple[DiscreteGust, ...]
    commands: tuple[dict[str, Any], ...]

    def steps(self, base: tuple[float, float, float, float], duration: float) -> list[StepTuple]:
        """The reference changes of the commands, given the start values ``base`` and the run length [s].

        A ``flight_path_angle`` command climbs at the commanded airspeed at its start time times sin(gamma).
        """
        out: list[StepTuple] = []
        for c in self.commands:
            kind, ch = c["kind"], c["channel"]
            if kind in ("step", "ramp"):
                out.append((ch, c["time"], c["delta"], c.get("duration", 0.0)))
            elif kind == "sequence":
                prev = 0.0
                for t, v in zip(c["times"], c["values"], strict=True):
                    out.append((ch, t, v - prev, c["ramp"]))
                    prev = v
            else:
                t0, until = c["time"], c.get("until", duration)
                if until <= t0:
                    raise ScenarioFileError(self.source, f"{c['field']}.until",
                                            f"must be after time = {t0:g} s, got {until:g} (run length {duration:g} s)")
                rate = c.get("rate")
                if rate is None:
                    rate = _value_at(base, out, Ref.AIRSPEED, t0) * math.sin(c["gamma"])
                out.append((Ref.ALTITUDE, t0, rate * (until - t0), until - t0))
        return out


def _value_at(base: tuple[float, ...], steps: list[StepTuple], channel: int, t: float) -> float:
    v = base[channel]
    for ch, t0, delta, ramp in steps:
        if ch == channel:
            v += delta * (min(max((t - t0) / ramp, 0.0), 1.0) if ramp > 0 else float(t >= t0))
    return v


def read_scenario(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The parsed TOML of a shipped scenario (by name) or of a file (by path), and its source name.

    Raises
    ------
    ScenarioFileError
        If it is neither a shipped name nor an existing file, or is not valid TOML.
    """
    s = str(name_or_path)
    if s in SHIPPED_SCENARIOS:
        ref = resources.files("fwctl") / "data" / "scenarios" / f"{s}.toml"
        src = f"{s}.toml"
        raw = read_toml(ref, src, ScenarioFileError)
    else:
        path = Path(s)
        if not path.is_file():
            raise ScenarioFileError(s, "file",
                                    f"no such scenario file (shipped scenarios: {', '.join(SHIPPED_SCENARIOS)})")
        src = str(path)
        raw = read_toml(path, src, ScenarioFileError)
    raw.setdefault("name", Path(src).stem)
    return raw, src


def _merge(src: str, raw: Mapping[str, Any], ac_name: str) -> dict[str, Any]:
    over_all = raw.get("aircraft", {})
    if not isinstance(over_all, dict):
        raise ScenarioFileError(src, "aircraft", "must be a table of per-aircraft overrides")
    out = {k: v for k, v in raw.items() if k != "aircraft"}
    over = over_all.get(ac_name, {})
    if not isinstance(over, dict):
        raise ScenarioFileError(src, f"aircraft.{ac_name}", "must be a table")
    for k, v in over.items():
        if k not in _TOP - {"aircraft"}:
            raise ScenarioFileError(src, f"aircraft.{ac_name}.{k}", f"unknown key (valid: {_valid(_TOP)})")
        if k in ("start", "wind") and isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def _valid(keys: set[str]) -> str:
    return ", ".join(sorted(keys))


def _num(src: str, fld: str, v: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioFileError(src, fld, f"must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise ScenarioFileError(src, fld, f"must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise ScenarioFileError(src, fld, f"must be >= 0, got {v!r}")
    return float(v)


def _table(src: str, fld: str, v: Any, keys: set[str]) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ScenarioFileError(src, fld, "must be a table")
    if extra := sorted(v.keys() - keys):
        raise ScenarioFileError(src, f"{fld}.{extra[0]}", f"unknown key (valid: {_valid(keys)})")
    return v


def _gust(src: str, i: int, g: Any) -> DiscreteGust:
    fld = f"wind.gust[{i}]"
    g = _table(src, fld, g, _GUST)
    for k in ("start", "duration", "amplitude"):
        if k not in g:
            raise ScenarioFileError(src, f"{fld}.{k}", "missing key")
    amp = g["amplitude"]
    if not isinstance(amp, list) or len(amp) != 3:
        raise ScenarioFileError(src, f"{fld}.amplitude", f"must be a list of 3 numbers [m/s], got {amp!r}")
    try:
        return DiscreteGust(_num(src, f"{fld}.start", g["start"], nonneg=True),
                            _num(src, f"{fld}.duration", g["duration"], positive=True),
                            tuple(_num(src, f"{fld}.amplitude[{j}]", v) for j, v in enumerate(amp)),  # type: ignore[arg-type]
                            g.get("frame", "body"))  # fmt: skip
    except ValueError as exc:
        if isinstance(exc, ScenarioFileError):
            raise
        raise ScenarioFileError(src, f"{fld}.frame", str(exc)) from None


def _command(src: str, i: int, e: Any) -> dict[str, Any]:
    """One validated ``[[reference]]`` entry in SI units and radians."""
    fld = f"reference[{i}]"
    if not isinstance(e, dict):
        raise ScenarioFileError(src, fld, "must be a table ([[reference]])")
    kind = e.get("kind", "step")
    if kind not in _KINDS:
        raise ScenarioFileError(src, f"{fld}.kind", f"unknown kind {kind!r} (valid: {_valid(set(_KINDS))})")
    climb = kind in ("climb_rate", "flight_path_angle")
    channel = e.get("channel", "altitude" if climb else None)
    if channel not in REF_NAMES:
        raise ScenarioFileError(src, f"{fld}.channel", f"must be one of {', '.join(REF_NAMES)}, got {channel!r}")
    if climb and channel != "altitude":
        raise ScenarioFileError(src, f"{fld}.channel", f"a {kind} command acts on altitude, got {channel!r}")
    angle = channel in _ANGLE
    dkey, vkey = ("delta_deg", "values_deg") if angle else ("delta", "values")
    required, optional = _KINDS[kind]
    required = set(required) | ({dkey} if kind in ("step", "ramp") else {vkey} if kind == "sequence" else set())
    allowed = required | optional | {"kind", "channel"}
    for k in e:
        if k not in allowed:
            hint = ""
            if k in ("delta", "values") and angle:
                hint = f"; {channel} is an angle: give {k}_deg"
            elif k in ("delta_deg", "values_deg") and not angle:
                hint = f"; {channel} is not an angle: give {k[:-4]}"
            raise ScenarioFileError(src, f"{fld}.{k}", f"unknown key for a {kind} on {channel} "
                                    f"(valid: {_valid(allowed)}){hint}")  # fmt: skip
    for k in sorted(required):
        if k not in e:
            raise ScenarioFileError(src, f"{fld}.{k}", f"missing key for a {kind} on {channel}")
    scale = math.pi / 180.0 if angle else 1.0
    out: dict[str, Any] = {"kind": kind, "channel": REF_NAMES.index(channel), "field": fld}
    if kind == "sequence":
        times, values = e["times"], e[vkey]
        if not isinstance(times, list) or not isinstance(values, list) or len(times) != len(values) or not times:
            raise ScenarioFileError(src, f"{fld}.times", f"times and {vkey} must be lists of the same, non-zero length")
        ts = [_num(src, f"{fld}.times[{j}]", t, nonneg=True) for j, t in enumerate(times)]
        if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
            raise ScenarioFileError(src, f"{fld}.times", f"must increase strictly, got {times}")
        out.update(times=ts, values=[_num(src, f"{fld}.{vkey}[{j}]", v) * scale for j, v in enumerate(values)],
                   ramp=_num(src, f"{fld}.ramp", e.get("ramp", 0.0), nonneg=True))  # fmt: skip
        return out
    out["time"] = _num(src, f"{fld}.time", e["time"], nonneg=True)
    if kind in ("step", "ramp"):
        out["delta"] = _num(src, f"{fld}.{dkey}", e[dkey]) * scale
        if kind == "ramp":
            out["duration"] = _num(src, f"{fld}.duration", e["duration"], positive=True)
        return out
    if "until" in e:
        out["until"] = _num(src, f"{fld}.until", e["until"], positive=True)
        if out["until"] <= out["time"]:
            raise ScenarioFileError(src, f"{fld}.until", f"must be after time = {out['time']:g} s, got {e['until']}")
    if kind == "climb_rate":
        out["rate"] = _num(src, f"{fld}.rate", e["rate"])
    else:
        g = _num(src, f"{fld}.gamma_deg", e["gamma_deg"])
        if not abs(g) < 90.0:
            raise ScenarioFileError(src, f"{fld}.gamma_deg", f"must be within (-90, 90) deg, got {g:g}")
        out["gamma"] = math.radians(g)
    return out


def parse_scenario(raw: Mapping[str, Any], ac: Aircraft, source: str = "<dict>") -> ScenarioSpec:
    """Validate a parsed scenario file for an aircraft (its ``[aircraft.<name>]`` overrides applied).

    Raises
    ------
    ScenarioFileError
        Naming ``source`` and the offending field.
    """
    src = source
    if extra := sorted(raw.keys() - _TOP):
        raise ScenarioFileError(src, extra[0], f"unknown key (valid: {_valid(_TOP)})")
    d = _merge(src, raw, ac.name)
    name = d.get("name", "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioFileError(src, "name", f"must be a non-empty string, got {name!r}")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioFileError(src, "description", f"must be a string, got {desc!r}")
    dt = _num(src, "dt", d.get("dt", 0.01), positive=True)
    if dt > 0.05:
        raise ScenarioFileError(src, "dt", f"must be within (0, 0.05] s, got {dt:g}")
    st = _table(src, "start", d.get("start", {}), _START)
    w = _table(src, "wind", d.get("wind", {}), _WIND)
    h = _num(src, "start.altitude", st["altitude"]) if "altitude" in st else None
    if h is not None:
        try:
            check_altitude(ac, h)
        except ValueError as exc:
            raise ScenarioFileError(src, "start.altitude", str(exc)) from None
    g = _num(src, "start.gamma_deg", st["gamma_deg"]) if "gamma_deg" in st else None
    if g is not None and not abs(g) < 90.0:
        raise ScenarioFileError(src, "start.gamma_deg", f"must be within (-90, 90) deg, got {g:g}")
    level = w.get("turbulence", "none")
    if level not in LEVELS:
        raise ScenarioFileError(src, "wind.turbulence", f"unknown level {level!r} (valid: {', '.join(LEVELS)})")
    sw = w.get("steady", [0.0, 0.0, 0.0])
    if not isinstance(sw, list) or len(sw) != 3:
        raise ScenarioFileError(src, "wind.steady", f"must be a list of 3 numbers (NED m/s), got {sw!r}")
    refs = d.get("reference", [])
    if not isinstance(refs, list):
        raise ScenarioFileError(src, "reference", "must be an array of tables ([[reference]])")
    gusts = w.get("gust", [])
    if not isinstance(gusts, list):
        raise ScenarioFileError(src, "wind.gust", "must be an array of tables ([[wind.gust]])")
    duration = _num(src, "duration", d.get("duration", 40.0), positive=True)
    commands = tuple(_command(src, i, e) for i, e in enumerate(refs))
    for i, c in enumerate(commands):  # a reference change after the end of the run would never be flown
        times = c["times"] if "times" in c else [c["time"]] if "time" in c else []
        if times and max(times) >= duration:
            key = "times" if "times" in c else "time"
            raise ScenarioFileError(src, f"reference[{i}].{key}", f"{max(times):g} s is not before the end of the run "
                                    f"(duration = {duration:g} s): the change would never be flown")  # fmt: skip
    if duration / dt > MAX_RUN_SAMPLES:
        raise ScenarioFileError(src, "duration", f"{duration:g} s at dt = {dt:g} s is {duration / dt:.3g} samples; a "
                                f"run holds at most {MAX_RUN_SAMPLES:.0e} ({MAX_RUN_SAMPLES * dt:g} s at this dt)")
    return ScenarioSpec(
        name=name, description=desc, source=src,
        duration=duration, dt=dt,
        actuator_lag=_num(src, "actuator_lag", d.get("actuator_lag", 0.0), nonneg=True),
        start_va=_num(src, "start.airspeed", st["airspeed"], positive=True) if "airspeed" in st else None,
        start_altitude=h, start_gamma=None if g is None else math.radians(g), turbulence=level,
        steady_wind=tuple(_num(src, f"wind.steady[{j}]", v) for j, v in enumerate(sw)),  # type: ignore[arg-type]
        gusts=tuple(_gust(src, i, g) for i, g in enumerate(gusts)),
        commands=commands,
    )  # fmt: skip
