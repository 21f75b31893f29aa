"""Trim and flying-qualities maps over the flight envelope (``fwctl envelope``).

Not :mod:`fwctl.design.envelope` (the limits every controller is given): this module maps where the aircraft can
trim and how it flies there, on a grid of airspeed x altitude x flight-path angle (:func:`envelope_map`).

At every grid point (:func:`map_point`) the aircraft is trimmed wings level (:func:`fwctl.model.trim.trim` with
``enforce_limits=False``, the same Newton iteration as ``fwctl trim``): a converged trim that needs more than an
actuator position limit or ``alpha_max`` is *infeasible*, and :meth:`~fwctl.model.trim.TrimPoint.limits_exceeded`
names what it exceeds and by how much; a trim that does not converge (below the lift peak, beyond the
incompressible model's Mach limit) is infeasible with the :class:`~fwctl.model.trim.TrimError`'s limit named
(``"convergence"``, ``"request"``) and no excess. Every converged trim is linearized there and its five modes
identified with their MIL-F-8785C levels (:func:`fwctl.model.modes.modes`, as ``fwctl modes``), and its Control
Anticipation Parameter computed with its MIL-STD-1797A level (:mod:`fwctl.model.flying_qualities`): for an
infeasible trim they describe the equilibrium beyond the limit and are reported as such.

Per altitude (:func:`altitude_boundaries`, level flight):

* ``stall_va`` and ``max_va``, the lowest and highest airspeed of a feasible level trim: a scan of
  :data:`SCAN_POINTS` speeds from 0.25 to 3 times the cruise airspeed (at most Mach 0.95 :data:`MACH_MAX`) finds
  the outermost feasible speeds, and a bisection between each and its infeasible neighbour narrows the boundary
  to :data:`VA_TOL`: the reported speed is feasible, the speed ``VA_TOL`` beyond it is not; the limit that stops
  the trim beyond it is named (``stall_limit``, ``max_va_limit``). A boundary outside the scan is ``None``.
* ``max_climb_rate``: the largest climb rate ``Va sin(gamma)`` [m/s] at full throttle (``delta_t_max``): at each
  airspeed the flight-path angle of a trim at full throttle is found by Brent's method on ``delta_t(gamma)`` (to
  :data:`GAMMA_TOL`), and the airspeed between ``stall_va`` and ``max_va`` that maximises the climb rate by
  bounded Brent minimisation (to :data:`VA_TOL`); a speed whose full-throttle trim exceeds another limit does not
  count.
* ``min_sink_rate``: likewise the smallest sink rate ``-Va sin(gamma)`` [m/s] at idle (``delta_t_min``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, minimize_scalar

from fwctl.model import aero
from fwctl.model.atmosphere import mach
from fwctl.model.dynamics import Model
from fwctl.model.flying_qualities import cap, cap_level, n_per_alpha
from fwctl.model.linearize import linearize
from fwctl.model.modes import modes
from fwctl.model.params import Aircraft
from fwctl.model.trim import MACH_MAX, TrimError, TrimPoint, trim

__all__ = [
    "GAMMA_TOL",
    "MODE_NAMES",
    "SCAN_POINTS",
    "VA_TOL",
    "AltitudeBoundaries",
    "EnvelopeMap",
    "MapPoint",
    "ModeLevel",
    "altitude_boundaries",
    "check_grid",
    "default_altitudes",
    "default_gammas",
    "default_speeds",
    "envelope_map",
    "map_point",
]

VA_TOL = 0.01  #: [m/s] width of the final bracket of the airspeed bisections and of the climb / sink optimisations
GAMMA_TOL = 1e-7  #: [rad] tolerance of the flight-path angle at full throttle or idle
SCAN_POINTS = 32  #: airspeeds of the coarse scan before each boundary bisection
MODE_NAMES = ("short_period", "phugoid", "roll", "spiral", "dutch_roll")
#: Default number of airspeeds of the map.
DEFAULT_VA_POINTS = 12
#: Default flight-path angles [deg] of an aircraft whose atmosphere has a constant density (its altitude changes
#: nothing, so the map's second axis is the flight-path angle).
CONSTANT_DENSITY_GAMMAS_DEG = (-6.0, -3.0, 0.0, 3.0, 6.0)


@dataclass(frozen=True, slots=True)
class ModeLevel:
    """One mode at one grid point: natural frequency ``wn`` [rad/s], damping ``zeta`` [-], MIL-F-8785C ``level``."""

    wn: float
    zeta: float
    level: int


@dataclass(frozen=True)
class MapPoint:
    """The trim and flying qualities at one grid point.

    Attributes
    ----------
    va, altitude, gamma : float
        Airspeed [m/s], altitude [m], flight-path angle [rad].
    feasible : bool
        The trim converged and exceeds no limit.
    limits_exceeded : dict
        ``{limit: excess}``: ``delta_e``, ``delta_a``, ``delta_r`` [rad], ``delta_t`` [-] and ``alpha`` [rad] by
        how much the equilibrium exceeds them; for a trim that did not converge the
        :class:`~fwctl.model.trim.TrimError` limit with excess ``None``. Empty when feasible.
    alpha, delta_e, delta_t : float or None
        Trim angle of attack [rad], elevator [rad], throttle [-] (None without a converged trim).
    modes : dict
        ``{mode name: ModeLevel}`` of the five modes (empty without a trim or when the modes cannot be identified).
    cap : float or None
        Control Anticipation Parameter [1/(g s^2)].
    cap_level : int or None
        Its MIL-STD-1797A level.
    n_alpha : float or None
        n/alpha [g/rad] the CAP is computed with.
    note : str
        Why a trim, its modes or its CAP are missing (empty otherwise).
    """

    va: float
    altitude: float
    gamma: float
    feasible: bool
    limits_exceeded: Mapping[str, float | None]
    alpha: float | None
    delta_e: float | None
    delta_t: float | None
    modes: Mapping[str, ModeLevel] = field(default_factory=dict)
    cap: float | None = None
    cap_level: int | None = None
    n_alpha: float | None = None
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly dict of the contract's fields (SI units, radians)."""
        return {
            "va": self.va, "altitude": self.altitude, "gamma": self.gamma, "feasible": self.feasible,
            "limits_exceeded": dict(self.limits_exceeded), "alpha": self.alpha, "delta_e": self.delta_e,
            "delta_t": self.delta_t,
            "modes": {k: {"wn": m.wn, "zeta": m.zeta, "level": m.level} for k, m in self.modes.items()},
            "cap": self.cap, "cap_level": self.cap_level, "n_alpha": self.n_alpha, "note": self.note,
        }  # fmt: skip


@dataclass(frozen=True)
class AltitudeBoundaries:
    """The level-flight speed boundaries and the climb and sink capability at one altitude.

    Attributes
    ----------
    altitude : float
        Altitude [m].
    stall_va, max_va : float or None
        Lowest and highest airspeed of a feasible level trim [m/s] (feasible; ``VA_TOL`` beyond is not).
    stall_limit, max_va_limit : str or None
        The limit exceeded just beyond each.
    max_climb_rate, best_climb_va, max_climb_gamma : float or None
        Largest climb rate at full throttle [m/s], the airspeed [m/s] and flight-path angle [rad] it is flown at.
    min_sink_rate, min_sink_va, min_sink_gamma : float or None
        Smallest sink rate at idle [m/s] (positive descending), its airspeed [m/s] and flight-path angle [rad].
    note : str
        What could not be found and why (empty when every field is set).
    """

    altitude: float
    stall_va: float | None = None
    stall_limit: str | None = None
    max_va: float | None = None
    max_va_limit: str | None = None
    max_climb_rate: float | None = None
    best_climb_va: float | None = None
    max_climb_gamma: float | None = None
    min_sink_rate: float | None = None
    min_sink_va: float | None = None
    min_sink_gamma: float | None = None
    note: str = ""


#: The boundary fields of the JSON document, in order (each a list over the altitudes).
BOUNDARY_FIELDS = ("altitude", "stall_va", "stall_limit", "max_va", "max_va_limit", "max_climb_rate", "best_climb_va",
                   "max_climb_gamma", "min_sink_rate", "min_sink_va", "min_sink_gamma", "note")  # fmt: skip


@dataclass(frozen=True)
class EnvelopeMap:
    """The map: grid, points and per-altitude boundaries.

    Attributes
    ----------
    aircraft : str
        Aircraft name.
    fq_class, category : str
        MIL-F-8785C class and flight-phase category the levels are judged in.
    va, altitude, gamma : tuple of float
        The grid's airspeeds [m/s], altitudes [m] and flight-path angles [rad].
    points : tuple of MapPoint
        One per grid point, altitude outermost, then flight-path angle, airspeed innermost.
    boundaries : tuple of AltitudeBoundaries
        One per altitude of the grid.
    throttle_range : tuple of float
        The aircraft's idle and full throttle (``delta_t_min``, ``delta_t_max``) [-].
    """

    aircraft: str
    fq_class: str
    category: str
    va: tuple[float, ...]
    altitude: tuple[float, ...]
    gamma: tuple[float, ...]
    points: tuple[MapPoint, ...]
    boundaries: tuple[AltitudeBoundaries, ...]
    throttle_range: tuple[float, float] = (0.0, 1.0)

    def point(self, va: float, altitude: float, gamma: float = 0.0) -> MapPoint:
        """The grid point at airspeed ``va`` [m/s], ``altitude`` [m] and ``gamma`` [rad] (exact grid values)."""
        for p in self.points:
            if p.va == va and p.altitude == altitude and p.gamma == gamma:
                return p
        raise KeyError(f"no grid point at va={va:g} m/s, altitude={altitude:g} m, gamma={gamma:g} rad")

    def grid(self, value: Any) -> NDArray[np.float64]:
        """``value(point)`` on the grid, shape (n_altitude, n_gamma, n_va); ``None`` becomes NaN."""
        vals = [value(p) for p in self.points]
        arr = np.array([np.nan if v is None else float(v) for v in vals], dtype=float)
        return arr.reshape(len(self.altitude), len(self.gamma), len(self.va))

    def to_json(self) -> dict[str, Any]:
        """The ``fwctl envelope --json`` document (SI units, radians)."""
        return {
            "aircraft": self.aircraft,
            "flying_qualities": {"class": self.fq_class, "category": self.category},
            "grid": {"va": list(self.va), "altitude": list(self.altitude), "gamma": list(self.gamma)},
            "tolerances": {"va": VA_TOL, "gamma": GAMMA_TOL},
            "points": [p.as_dict() for p in self.points],
            "boundaries": {k: [getattr(b, k) for b in self.boundaries] for k in BOUNDARY_FIELDS},
        }


# -- one grid point ------------------------------------------------------------------------------------------------
def _trim(model: Model, va: float, altitude: float, gamma: float) -> tuple[TrimPoint | None, dict[str, Any], str]:
    """(trim or None, limits exceeded, note) of a wings-level trim."""
    try:
        tp = trim(model, va, gamma=gamma, altitude=altitude, enforce_limits=False)
    except TrimError as exc:
        return None, {exc.limit: None}, str(exc)
    return tp, tp.limits_exceeded(model.aircraft), ""


def map_point(model: Model, va: float, altitude: float, gamma: float = 0.0) -> MapPoint:
    """Trim, feasibility, modes and CAP at one condition.

    Parameters
    ----------
    model : Model
        The aircraft's model.
    va : float
        Airspeed [m/s].
    altitude : float
        Altitude [m].
    gamma : float
        Flight-path angle [rad].
    """
    ac = model.aircraft
    tp, exceeded, note = _trim(model, va, altitude, gamma)
    if tp is None:
        return MapPoint(va, altitude, gamma, False, exceeded, None, None, None, note=note)
    base = {"va": va, "altitude": altitude, "gamma": gamma, "feasible": not exceeded, "limits_exceeded": exceeded,
            "alpha": tp.alpha, "delta_e": float(tp.u[0]), "delta_t": float(tp.u[3])}  # fmt: skip
    try:
        md = modes(ac, linearize(model, tp))
    except ValueError as exc:
        return MapPoint(**base, note=f"modes: {exc}")
    levels = {m.name: ModeLevel(m.wn, m.zeta, m.level) for m in md}
    na = n_per_alpha(ac, va, altitude, tp.alpha)
    if not na > 0.0:
        return MapPoint(**base, modes=levels, n_alpha=na, note=f"no CAP: n/alpha = {na:.3g} g/rad is not positive")
    c = cap(levels["short_period"].wn, na)
    return MapPoint(**base, modes=levels, cap=c, cap_level=cap_level(c, ac.flight_phase_category), n_alpha=na)


# -- boundaries ----------------------------------------------------------------------------------------------------
def _feasible(model: Model, va: float, altitude: float, gamma: float = 0.0) -> tuple[bool, str | None]:
    """(feasible, first limit exceeded) of a level trim."""
    _, exceeded, _ = _trim(model, va, altitude, gamma)
    return not exceeded, next(iter(exceeded), None)


def _scan(ac: Aircraft, altitude: float) -> NDArray[np.float64]:
    """The airspeeds of the coarse scan [m/s]: 0.25 to 3 cruise airspeeds, below Mach 0.95 MACH_MAX."""
    sound = 1.0 / float(mach(1.0, altitude))
    hi = min(3.0 * ac.cruise.Va, 0.95 * MACH_MAX * sound)
    return np.linspace(0.25 * ac.cruise.Va, hi, SCAN_POINTS)


def _bisect(model: Model, altitude: float, good: float, bad: float, limit: str | None) -> tuple[float, str | None]:
    """Narrow a (feasible, infeasible) airspeed bracket to VA_TOL; (feasible end, limit at the infeasible end)."""
    while abs(bad - good) > VA_TOL:
        mid = 0.5 * (good + bad)
        ok, lim = _feasible(model, mid, altitude)
        if ok:
            good = mid
        else:
            bad, limit = mid, lim
    return good, limit


def _gamma_at_throttle(model: Model, va: float, altitude: float, throttle: float, up: bool) -> float | None:
    """Flight-path angle [rad] of the trim at airspeed ``va`` with throttle ``throttle`` (None if no such feasible
    trim: the level trim is already beyond it, the bracket was not found, or the trim exceeds another limit)."""

    def excess(g: float) -> float:
        tp, _, _ = _trim(model, va, altitude, g)
        if tp is None:
            raise TrimError("convergence", "no trim")
        return float(tp.u[3]) - throttle

    try:
        f0 = excess(0.0)
        if (f0 > 0.0) if up else (f0 < 0.0):
            return None
        prev, step = 0.0, 0.05
        while True:
            g = step if up else -step
            fg = excess(g)
            if (fg > 0.0) if up else (fg < 0.0):
                break
            prev, step = g, 2.0 * step
            if step > 1.4:
                return None
        lo, hi = (prev, g) if up else (g, prev)
        root = float(brentq(excess, lo, hi, xtol=GAMMA_TOL))
    except TrimError:
        return None
    tp, exceeded, _ = _trim(model, va, altitude, root)
    others = [k for k in exceeded if k != "delta_t"]  # the throttle is at its limit to GAMMA_TOL
    return None if tp is None or others else root


def _best_rate(
    model: Model, altitude: float, lo: float, hi: float, throttle: float, up: bool
) -> tuple[float | None, float | None, float | None]:
    """(best rate [m/s], its airspeed [m/s], its gamma [rad]) of the climb (``up``) or sink at ``throttle``."""
    found: dict[float, float] = {}

    def cost(va: float) -> float:  # -climb rate = sink rate: the climb maximises the one, the glide minimises the other
        g = _gamma_at_throttle(model, va, altitude, throttle, up)
        if g is None:
            return 1e6  # not attainable at this airspeed
        found[va] = g
        return -va * math.sin(g)

    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": VA_TOL})
    va = float(res.x)
    if va not in found:
        return None, None, None
    g = found[va]
    return (va * math.sin(g) if up else -va * math.sin(g)), va, g


def altitude_boundaries(model: Model, altitude: float) -> AltitudeBoundaries:
    """Stall and top speed of level flight, best climb at full throttle and least sink at idle at one altitude.

    Parameters
    ----------
    model : Model
        The aircraft's model.
    altitude : float
        Altitude [m].
    """
    ac = model.aircraft
    speeds = _scan(ac, altitude)
    scan = [_feasible(model, float(v), altitude) for v in speeds]
    ok = [i for i, (f, _) in enumerate(scan) if f]
    if not ok:
        return AltitudeBoundaries(
            altitude, note=f"no feasible level trim between {speeds[0]:.4g} and {speeds[-1]:.4g} m/s"
        )
    i0, i1 = ok[0], ok[-1]
    stall = (None, None) if i0 == 0 else _bisect(model, altitude, float(speeds[i0]), float(speeds[i0 - 1]),
                                                 scan[i0 - 1][1])  # fmt: skip
    top = (None, None) if i1 == len(speeds) - 1 else _bisect(model, altitude, float(speeds[i1]),
                                                             float(speeds[i1 + 1]), scan[i1 + 1][1])  # fmt: skip
    lo = float(speeds[i0]) if stall[0] is None else stall[0]
    hi = float(speeds[i1]) if top[0] is None else top[0]
    lim = ac.limits
    climb = _best_rate(model, altitude, lo, hi, lim.delta_t_max, True)
    sink = _best_rate(model, altitude, lo, hi, lim.delta_t_min, False)
    ends = (("stall speed below", stall[0], speeds[0]), ("top speed above", top[0], speeds[-1]))
    notes = [f"{what} the scan's {v:.4g} m/s: not found" for what, b, v in ends if b is None]
    notes += [f"no feasible trim at {what} ({100 * t:g} % throttle) between {lo:.4g} and {hi:.4g} m/s"
              for what, r, t in (("full throttle", climb, lim.delta_t_max), ("idle", sink, lim.delta_t_min))
              if r[0] is None]  # fmt: skip
    return AltitudeBoundaries(altitude, stall[0], stall[1], top[0], top[1], *climb, *sink, note="; ".join(notes))


# -- the grid ------------------------------------------------------------------------------------------------------
def default_altitudes(ac: Aircraft) -> tuple[float, ...]:
    """Default altitudes [m]: the cruise altitude alone for a constant-density atmosphere (altitude changes nothing);
    otherwise five from sea level to twice the cruise altitude (at least 1000 m)."""
    if ac.atmosphere.model == "constant":
        return (float(ac.cruise.altitude),)
    top = max(2.0 * ac.cruise.altitude, 1000.0)
    return tuple(float(h) for h in np.linspace(0.0, top, 5))


def default_gammas(ac: Aircraft) -> tuple[float, ...]:
    """Default flight-path angles [rad]: level only for an ISA aircraft (its map is airspeed x altitude), and
    :data:`CONSTANT_DENSITY_GAMMAS_DEG` for a constant-density one (airspeed x flight-path angle)."""
    if ac.atmosphere.model == "constant":
        return tuple(math.radians(g) for g in CONSTANT_DENSITY_GAMMAS_DEG)
    return (0.0,)


def default_speeds(ac: Aircraft, boundaries: Sequence[AltitudeBoundaries]) -> tuple[float, ...]:
    """Default airspeeds [m/s]: :data:`DEFAULT_VA_POINTS` from 90 % of the lowest stall speed (or of the file's
    ``Va_min``, whichever is lower) to 105 % of the highest top speed (or of ``Va_max``), rounded to 0.5 m/s."""
    stalls = [b.stall_va for b in boundaries if b.stall_va is not None]
    tops = [b.max_va for b in boundaries if b.max_va is not None]
    lo = 0.9 * min([ac.limits.Va_min, *stalls])
    hi = 1.05 * max([ac.limits.Va_max, *tops])
    lo, hi = math.floor(2.0 * lo) / 2.0, math.ceil(2.0 * hi) / 2.0
    return tuple(float(v) for v in np.linspace(lo, hi, DEFAULT_VA_POINTS))


def check_grid(ac: Aircraft, va: Sequence[float], altitude: Sequence[float], gamma: Sequence[float]) -> None:
    """Raise ``ValueError`` naming the axis and value of an empty axis, a non-positive or non-finite airspeed, an
    altitude outside the atmosphere's range or a flight-path angle outside (-pi/2, pi/2)."""
    for name, axis in (("va", va), ("altitude", altitude), ("gamma", gamma)):
        if len(axis) == 0:
            raise ValueError(f"the {name} axis of the envelope map is empty")
    for v in va:
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"airspeed must be a finite positive number [m/s], got {v:g}")
    for h in altitude:
        aero.check_altitude(ac, h)
    for g in gamma:
        if not (math.isfinite(g) and abs(g) < math.pi / 2):
            raise ValueError(f"flight-path angle must be within (-90, 90) deg, got {math.degrees(g):g} deg")


def envelope_map(
    ac: Aircraft | Model,
    va: Sequence[float] | None = None,
    altitude: Sequence[float] | None = None,
    gamma: Sequence[float] | None = None,
) -> EnvelopeMap:
    """The trim and flying-qualities map of an aircraft over airspeed x altitude x flight-path angle.

    Parameters
    ----------
    ac : Aircraft or Model
        The aircraft (a :class:`~fwctl.model.dynamics.Model` with default options is built) or its model.
    va : sequence of float, optional
        Airspeeds [m/s]; default :func:`default_speeds` (spanning the boundaries found).
    altitude : sequence of float, optional
        Altitudes [m]; default :func:`default_altitudes`. The boundaries are computed at each.
    gamma : sequence of float, optional
        Flight-path angles [rad]; default :func:`default_gammas`.

    Returns
    -------
    EnvelopeMap

    Raises
    ------
    ValueError
        A grid axis that is empty or out of range (:func:`check_grid`).
    """
    model = ac if isinstance(ac, Model) else Model(ac)
    air = model.aircraft
    alts = tuple(float(h) for h in (default_altitudes(air) if altitude is None else altitude))
    gams = tuple(float(g) for g in (default_gammas(air) if gamma is None else gamma))
    check_grid(air, va if va is not None else (1.0,), alts, gams)
    bounds = tuple(altitude_boundaries(model, h) for h in alts)
    speeds = tuple(float(v) for v in (default_speeds(air, bounds) if va is None else va))
    check_grid(air, speeds, alts, gams)
    points = tuple(map_point(model, v, h, g) for h in alts for g in gams for v in speeds)
    return EnvelopeMap(air.name, air.flying_qualities_class, air.flight_phase_category, speeds, alts, gams, points,
                       bounds)  # fmt: skip
