"""The path manager: waypoint paths (lines, fillets, Dubins) and orbits as segments, and their switching.

:func:`build_path` turns waypoints and orbits into :class:`Leg` s (Beard & McLain ch. 11):

* ``"lines"``: straight lines from waypoint to waypoint, each ending on the half-plane through its end
  waypoint whose normal bisects the incoming and outgoing directions (Algorithm 5);
* ``"fillets"``: the lines joined by circular fillets of radius ``R`` tangent to both legs; a line ends at
  the fillet's entry, the fillet at its exit (Algorithm 6);
* ``"dubins"``: between each pair of waypoints the shortest of the four Dubins paths (right/left turn,
  straight line, right/left turn) of radius ``R``, with the course at each interior waypoint along the
  bisector of its two legs, at the first along the first leg and at the last along the last leg
  (Algorithms 7-8; the tangent geometry is derived in :func:`dubins`).

Orbits follow the waypoints, in order: each is flown ``turns`` times, counted from its capture (the aircraft
within ``capture`` of the circle). :class:`PathManager` steps through the legs with half-plane switching and
records when each waypoint is reached: a waypoint is reached when the leg that ends on it is done (the first
waypoint is the start, reached at t = 0). The minimum turn radius follows from the bank limit,
:func:`min_turn_radius`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from fwctl.guidance.paths import Arc, HalfPlane, Line, PathPoint, Segment, course_of

__all__ = ["Leg", "Orbit", "PATH_KINDS", "PathManager", "Waypoint", "build_path", "dubins", "min_turn_radius"]

#: Path kinds between waypoints.
PATH_KINDS: tuple[str, ...] = ("lines", "fillets", "dubins")

_TWO_PI = 2.0 * math.pi


def min_turn_radius(
    va: float, phi_max: float, wind_speed: float = 0.0, *, g: float = 9.81, bank_fraction: float = 0.8
) -> float:
    """The smallest turn radius [m] flown within a fraction of the bank limit at the highest ground speed.

    ``R = (va + wind_speed)^2 / (g tan(bank_fraction phi_max))``: a coordinated turn at ground speed
    ``Vg`` on radius ``R`` needs ``tan(phi) = Vg^2 / (g R)`` (Beard & McLain eq. 11.4 with the wind's
    worst case); ``bank_fraction`` keeps bank authority for the path-following corrections.

    Parameters
    ----------
    va : float
        Airspeed [m/s].
    phi_max : float
        Bank limit [rad] (the envelope's ``phi_max``).
    wind_speed : float
        Horizontal wind speed [m/s].
    g : float
        Gravity [m/s^2].
    bank_fraction : float
        Fraction of ``phi_max`` the nominal turn may use, in (0, 1].
    """
    if not (va > 0 and 0 < phi_max < math.pi / 2 and wind_speed >= 0 and 0 < bank_fraction <= 1):
        raise ValueError(f"min_turn_radius needs va > 0, 0 < phi_max < pi/2, wind_speed >= 0 and 0 < bank_fraction"
                         f" <= 1, got {va!r}, {phi_max!r}, {wind_speed!r}, {bank_fraction!r}")  # fmt: skip
    return (va + wind_speed) ** 2 / (g * math.tan(bank_fraction * phi_max))


@dataclass(frozen=True, slots=True)
class Waypoint:
    """A waypoint: north, east [m], altitude [m] and optional airspeed [m/s] (NaN: keep the current one)."""

    n: float
    e: float
    altitude: float
    airspeed: float = math.nan


@dataclass(frozen=True, slots=True)
class Orbit:
    """An orbit: centre (north, east) [m], radius [m], altitude [m], direction (+1 cw, -1 ccw), turns [-]."""

    center_n: float
    center_e: float
    radius: float
    altitude: float
    direction: int
    turns: float
    airspeed: float = math.nan


@dataclass(frozen=True, slots=True)
class Leg:
    """One segment of the mission and what it means.

    Attributes
    ----------
    segment : Line or Arc
        The geometry.
    kind : str
        ``"line"``, ``"fillet"``, ``"dubins_arc"``, ``"dubins_line"`` or ``"orbit"``.
    waypoint : int
        Index of the waypoint reached when the leg is done (-1: none).
    airspeed : float
        Airspeed reference on the leg [m/s].
    altitude : float
        Altitude reference on the leg [m].
    capture : float
        For an orbit: the distance from the circle [m] within which its turns start to count (0 otherwise).
    """

    segment: Segment
    kind: str
    waypoint: int
    airspeed: float
    altitude: float
    capture: float = 0.0


def _unit(dn: float, de: float, what: str) -> tuple[float, float]:
    d = math.hypot(dn, de)
    if not d > 1e-9:
        raise ValueError(f"{what}: two consecutive points coincide")
    return dn / d, de / d


def _u(angle: float) -> tuple[float, float]:
    return math.cos(angle), math.sin(angle)


def dubins(
    ps: tuple[float, float], chi_s: float, pe: tuple[float, float], chi_e: float, R: float
) -> tuple[float, list[tuple[str, Segment]]]:
    """The shortest Dubins path from (ps, chi_s) to (pe, chi_e) with turns of radius R.

    Each candidate (start turn ``ls``, end turn ``le`` in {+1 cw, -1 ccw}) has circles centred at
    ``c = p + R u(chi + l pi/2)`` (``u(a) = (cos a, sin a)``). The straight part leaves the start circle on
    course ``psi`` from the bearing ``psi - ls pi/2`` and joins the end circle at the bearing
    ``psi - le pi/2``: for ``ls = le`` this forces ``psi = theta``, the course from centre to centre; for
    ``ls != le`` (crossing tangent, needs ``|ce - cs| >= 2R``) the normal component ``2R`` gives
    ``psi = theta + ls asin(2R / |ce - cs|)``. The length is ``R (sweep_s + sweep_e) + |z2 - z1|``.

    Parameters
    ----------
    ps, pe : tuple of 2 float
        Start and end positions (north, east) [m].
    chi_s, chi_e : float
        Start and end courses [rad].
    R : float
        Turn radius [m].

    Returns
    -------
    length : float
        Path length [m].
    segments : list of (kind, segment)
        The arcs and the line (zero-length arcs left out), each with its end half-plane.
    """
    best: tuple[float, list[tuple[str, Segment]]] | None = None
    for ls in (1, -1):
        for le in (1, -1):
            cs = (ps[0] + R * math.cos(chi_s + ls * math.pi / 2), ps[1] + R * math.sin(chi_s + ls * math.pi / 2))
            ce = (pe[0] + R * math.cos(chi_e + le * math.pi / 2), pe[1] + R * math.sin(chi_e + le * math.pi / 2))
            ell = math.hypot(ce[0] - cs[0], ce[1] - cs[1])
            theta = math.atan2(ce[1] - cs[1], ce[0] - cs[0]) if ell > 1e-9 else chi_s
            if ls == le:
                psi = theta
            elif ell >= 2 * R:
                psi = theta + ls * math.asin(2 * R / ell)
            else:
                continue
            b1 = psi - ls * math.pi / 2
            b2 = psi - le * math.pi / 2
            z1 = (cs[0] + R * math.cos(b1), cs[1] + R * math.sin(b1))
            z2 = (ce[0] + R * math.cos(b2), ce[1] + R * math.sin(b2))
            sweep_s = (ls * (psi - chi_s)) % _TWO_PI
            sweep_e = (le * (chi_e - psi)) % _TWO_PI
            straight = math.hypot(z2[0] - z1[0], z2[1] - z1[1])
            length = R * (sweep_s + sweep_e) + straight
            if best is not None and length >= best[0]:
                continue
            q = _u(psi)
            segs: list[tuple[str, Segment]] = []
            if sweep_s > 1e-6:
                segs.append(("dubins_arc", Arc(cs[0], cs[1], R, ls, sweep_s, end=HalfPlane(z1[0], z1[1], *q))))
            if straight > 1e-6:
                segs.append(("dubins_line", Line(z1[0], z1[1], psi, end=HalfPlane(z2[0], z2[1], *q))))
            if sweep_e > 1e-6:
                segs.append(("dubins_arc", Arc(ce[0], ce[1], R, le, sweep_e,
                                               end=HalfPlane(pe[0], pe[1], *_u(chi_e)))))  # fmt: skip
            best = (length, segs)
    if best is None:  # pragma: no cover - the two same-direction candidates always exist
        raise ValueError("no Dubins path")
    return best


def _with_altitude(seg: Segment, h: float) -> Segment:
    if isinstance(seg, Line):
        return Line(seg.rn, seg.re, seg.chi, seg.end, h)
    return Arc(seg.cn, seg.ce, seg.radius, seg.direction, seg.sweep, h, seg.end)


def build_path(
    waypoints: Sequence[Waypoint], orbits: Sequence[Orbit], kind: str, radius: float, airspeed: float
) -> tuple[Leg, ...]:
    """The legs of a mission: the waypoint path of ``kind``, then the orbits.

    Parameters
    ----------
    waypoints : sequence of Waypoint
        Flown in order from the first (the start); none, or at least two.
    orbits : sequence of Orbit
        Flown after the last waypoint, in order.
    kind : str
        One of :data:`PATH_KINDS`.
    radius : float
        Fillet or Dubins turn radius [m].
    airspeed : float
        Airspeed [m/s] until a waypoint gives another.

    Returns
    -------
    tuple of Leg

    Raises
    ------
    ValueError
        An unknown kind, a single waypoint, coincident consecutive waypoints, or a fillet that does not fit
        between its two legs (the message names the waypoint).
    """
    if kind not in PATH_KINDS:
        raise ValueError(f"unknown path kind {kind!r}; valid: {', '.join(PATH_KINDS)}")
    if not (radius > 0 and math.isfinite(radius)):
        raise ValueError(f"the turn radius must be > 0 m, got {radius!r}")
    if len(waypoints) == 1:
        raise ValueError("a waypoint path needs at least two waypoints (the first is the start)")
    legs: list[Leg] = []
    w = list(waypoints)
    va = airspeed
    speeds = []
    for wp in w[1:]:
        va = wp.airspeed if math.isfinite(wp.airspeed) else va
        speeds.append(va)
    q = [
        _unit(b.n - a.n, b.e - a.e, f"waypoints {i} and {i + 1}")
        for i, (a, b) in enumerate(zip(w, w[1:], strict=False))
    ]
    n = len(w)
    if kind == "lines":
        for i in range(1, n):
            qi = q[i - 1]
            nrm = qi if i == n - 1 else _unit(qi[0] + q[i][0], qi[1] + q[i][1], f"waypoint {i} (a reversal)")
            line = Line(w[i - 1].n, w[i - 1].e, course_of(*qi), HalfPlane(w[i].n, w[i].e, *nrm), w[i].altitude)
            legs.append(Leg(line, "line", i, speeds[i - 1], w[i].altitude))
    elif kind == "fillets":
        start = (w[0].n, w[0].e) if n else (0.0, 0.0)
        for i in range(1, n):
            qa = q[i - 1]
            h, va_i = w[i].altitude, speeds[i - 1]
            if i == n - 1:
                legs.append(Leg(Line(start[0], start[1], course_of(*qa), HalfPlane(w[i].n, w[i].e, *qa), h),
                                "line", i, va_i, h))  # fmt: skip
                break
            qb = q[i]
            cosr = max(-1.0, min(1.0, -(qa[0] * qb[0] + qa[1] * qb[1])))
            rho = math.acos(cosr)  # the angle between the legs at the waypoint
            if rho > math.pi - 1e-6:  # collinear: no fillet
                legs.append(Leg(Line(start[0], start[1], course_of(*qa), HalfPlane(w[i].n, w[i].e, *qa), h),
                                "line", i, va_i, h))  # fmt: skip
                start = (w[i].n, w[i].e)
                continue
            if rho < 1e-6:
                raise ValueError(f"waypoint {i}: the path reverses (no fillet can join the two legs)")
            d = radius / math.tan(rho / 2)
            la = math.hypot(w[i].n - start[0], w[i].e - start[1])
            lb = math.hypot(w[i + 1].n - w[i].n, w[i + 1].e - w[i].e)
            if d > la or d > lb:
                raise ValueError(f"waypoint {i}: a fillet of radius {radius:g} m needs {d:.1f} m of each leg, the legs"
                                 f" are {la:.1f} m and {lb:.1f} m long (smaller radius or longer legs)")  # fmt: skip
            z1 = (w[i].n - d * qa[0], w[i].e - d * qa[1])
            z2 = (w[i].n + d * qb[0], w[i].e + d * qb[1])
            dq = _unit(qa[0] - qb[0], qa[1] - qb[1], f"waypoint {i}")
            c = (w[i].n - radius / math.sin(rho / 2) * dq[0], w[i].e - radius / math.sin(rho / 2) * dq[1])
            lam = 1 if qa[0] * qb[1] - qa[1] * qb[0] > 0 else -1
            legs.append(Leg(Line(start[0], start[1], course_of(*qa), HalfPlane(z1[0], z1[1], *qa), h), "line", -1,
                            va_i, h))  # fmt: skip
            arc = Arc(c[0], c[1], radius, lam, math.pi - rho, h, HalfPlane(z2[0], z2[1], *qb))
            legs.append(Leg(arc, "fillet", i, va_i, h))
            start = z2
    else:
        chis = []
        for i in range(n):
            if i == 0:
                chis.append(course_of(*q[0]))
            elif i == n - 1:
                chis.append(course_of(*q[-1]))
            else:
                chis.append(course_of(q[i - 1][0] + q[i][0], q[i - 1][1] + q[i][1]))
        for i in range(1, n):
            _, segs = dubins((w[i - 1].n, w[i - 1].e), chis[i - 1], (w[i].n, w[i].e), chis[i], radius)
            for j, (k, seg) in enumerate(segs):
                last = j == len(segs) - 1
                legs.append(Leg(_with_altitude(seg, w[i].altitude), k, i if last else -1, speeds[i - 1],
                                w[i].altitude))  # fmt: skip
    for o in orbits:
        va = o.airspeed if math.isfinite(o.airspeed) else va
        arc = Arc(o.center_n, o.center_e, o.radius, o.direction, _TWO_PI * o.turns, o.altitude)
        legs.append(Leg(arc, "orbit", -1, va, o.altitude, capture=max(0.2 * o.radius, 20.0)))
    if not legs:
        raise ValueError("a mission needs waypoints or an orbit")
    return tuple(legs)


class PathManager:
    """Steps through the legs of a mission, switching on half-planes (and on an orbit's turns).

    Parameters
    ----------
    legs : sequence of Leg
        From :func:`build_path`.

    Attributes
    ----------
    index : int
        The current leg.
    finished : bool
        Whether the last leg is done (the manager then stays on it: a line continues straight, an orbit
        goes on turning).
    reached : dict
        Waypoint index -> time it was reached [s] (waypoint 0 at the start).
    leg_times : list of float
        Start time of each leg begun so far [s].
    """

    def __init__(self, legs: Sequence[Leg]) -> None:
        if not legs:
            raise ValueError("PathManager needs at least one leg")
        self.legs = tuple(legs)
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        """Back to the first leg at time t0 [s]."""
        self.index = 0
        self.finished = False
        self.reached: dict[int, float] = {0: t0}
        self.leg_times: list[float] = [t0]
        self._start_bearing = math.nan
        self._swept = 0.0

    @property
    def leg(self) -> Leg:
        """The current leg."""
        return self.legs[self.index]

    def _arc_progress(self, arc: Arc, leg: Leg, pn: float, pe: float) -> None:
        if math.isnan(self._start_bearing):
            if leg.capture > 0 and abs(math.hypot(pn - arc.cn, pe - arc.ce) - arc.radius) > leg.capture:
                return  # not captured yet: the turns do not count
            self._start_bearing, self._swept = arc.bearing(pn, pe), 0.0
            return
        self._swept = arc.swept(self._start_bearing, self._swept, pn, pe)

    def update(self, t: float, pn: float, pe: float) -> tuple[Leg, PathPoint]:
        """Advance past every leg whose end the aircraft at (pn, pe) [m] has crossed; the current leg and the
        aircraft relative to it."""
        while not self.finished:
            leg = self.leg
            seg = leg.segment
            if isinstance(seg, Arc):
                self._arc_progress(seg, leg, pn, pe)
                done = not math.isnan(self._start_bearing) and seg.done(self._swept, pn, pe)
            else:
                done = seg.done(pn, pe)
            if not done:
                break
            if leg.waypoint >= 0:
                self.reached.setdefault(leg.waypoint, t)
            if self.index == len(self.legs) - 1:
                self.finished = True
                break
            self.index += 1
            self.leg_times.append(t)
            self._start_bearing, self._swept = math.nan, 0.0
        leg = self.leg
        return leg, leg.segment.local(pn, pe)

    @property
    def captured(self) -> bool:
        """Whether the current leg counts: always for lines and arcs, for an orbit once it is captured."""
        return self.leg.capture == 0.0 or not math.isnan(self._start_bearing)

    @property
    def swept(self) -> float:
        """The angle flown on the current arc since it started (or its orbit was captured) [rad]."""
        return self._swept
