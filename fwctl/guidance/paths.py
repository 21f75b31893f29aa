"""Path segments for lateral guidance: straight lines and circular arcs in the north-east plane.

A path is a sequence of :class:`Line` and :class:`Arc` segments. Guidance laws see a segment only through
:meth:`Line.local` / :meth:`Arc.local`, which return the aircraft's :class:`PathPoint`: the closest point on
the segment's carrier (infinite line or full circle), the path course there, the signed curvature and the
signed cross-track error. A segment ends when the aircraft crosses its end half-plane (:class:`HalfPlane`,
Beard & McLain sec. 11.1): the plane through the end point with the path tangent there as its normal.

Conventions: positions are (north, east) [m]; courses are measured from north, clockwise positive
[rad]; the cross-track error ``e`` is positive when the aircraft is to the right of the path (looking
along it); the curvature is positive for a right-hand (clockwise from above) turn. An arc's
``direction`` is ``+1`` clockwise and ``-1`` counter-clockwise (Beard & McLain's lambda).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwctl.model.frames import wrap_pi

__all__ = ["Arc", "HalfPlane", "Line", "PathPoint", "Segment", "course_of"]


def course_of(dn: float, de: float) -> float:
    """Course [rad] of a north-east vector (dn, de) [m or m/s], in (-pi, pi]."""
    return math.atan2(de, dn)


@dataclass(frozen=True, slots=True)
class PathPoint:
    """The aircraft's position relative to the path, as every guidance law reads it.

    Attributes
    ----------
    e : float
        Signed cross-track error [m], positive right of the path.
    chi_p : float
        Path course at the closest point [rad].
    kappa : float
        Signed path curvature [1/m] (positive: right-hand turn; 0 on a line).
    n, e_closest : float
        The closest point on the path (north, east) [m].
    radius : float
        The arc radius [m] (``inf`` on a line).
    """

    e: float
    chi_p: float
    kappa: float
    n: float
    e_closest: float
    radius: float = math.inf


@dataclass(frozen=True, slots=True)
class HalfPlane:
    """The half-plane ``{p : (p - r) . q >= 0}`` through point ``r`` with normal ``q`` (unit).

    Attributes
    ----------
    rn, re : float
        A point of the boundary (north, east) [m].
    qn, qe : float
        Unit normal pointing into the half-plane.
    """

    rn: float
    re: float
    qn: float
    qe: float

    def __post_init__(self) -> None:
        if not abs(math.hypot(self.qn, self.qe) - 1.0) < 1e-9:
            raise ValueError(f"HalfPlane normal must be a unit vector, got ({self.qn!r}, {self.qe!r})")

    def contains(self, pn: float, pe: float) -> bool:
        """Whether (pn, pe) [m] is in the half-plane (Beard & McLain eq. 11.1)."""
        return (pn - self.rn) * self.qn + (pe - self.re) * self.qe >= 0.0


@dataclass(frozen=True, slots=True)
class Line:
    """Straight segment from ``(rn, re)`` along course ``chi`` [rad], ending at the half-plane ``end``.

    Attributes
    ----------
    rn, re : float
        Start point (north, east) [m].
    chi : float
        Course of the line [rad].
    end : HalfPlane or None
        Where the segment ends (None: never, an infinite line).
    altitude : float
        Commanded altitude along the segment [m].
    """

    rn: float
    re: float
    chi: float
    end: HalfPlane | None = None
    altitude: float = 0.0

    kind = "line"

    def local(self, pn: float, pe: float) -> PathPoint:
        """The aircraft at (pn, pe) [m] relative to the line (Beard & McLain eq. 10.2)."""
        c, s = math.cos(self.chi), math.sin(self.chi)
        dn, de = pn - self.rn, pe - self.re
        along = dn * c + de * s
        e = -dn * s + de * c
        return PathPoint(e=e, chi_p=self.chi, kappa=0.0, n=self.rn + along * c, e_closest=self.re + along * s)

    def done(self, pn: float, pe: float) -> bool:
        """Whether the aircraft has crossed the end half-plane."""
        return self.end is not None and self.end.contains(pn, pe)


@dataclass(frozen=True, slots=True)
class Arc:
    """Circular arc about ``(cn, ce)`` of radius ``radius`` flown in ``direction``; ``sweep`` radians long.

    Attributes
    ----------
    cn, ce : float
        Centre (north, east) [m].
    radius : float
        Radius [m] (> 0).
    direction : int
        ``+1`` clockwise, ``-1`` counter-clockwise (seen from above).
    sweep : float
        Angle to fly around the centre [rad] (> 0; ``inf``: a loiter that never ends). It is counted from the
        aircraft's bearing from the centre when the segment starts (:meth:`swept`), so that an arc of more
        than half a turn does not end early on its half-plane (Beard & McLain sec. 11.2.2).
    altitude : float
        Commanded altitude [m].
    end : HalfPlane or None
        The half-plane at the arc's end point (a fillet or a Dubins arc); None: the arc ends on its sweep.
    """

    cn: float
    ce: float
    radius: float
    direction: int
    sweep: float
    altitude: float = 0.0
    end: HalfPlane | None = None

    kind = "orbit"

    def __post_init__(self) -> None:
        if not (self.radius > 0 and math.isfinite(self.radius)):
            raise ValueError(f"Arc.radius must be > 0 m, got {self.radius!r}")
        if self.direction not in (1, -1):
            raise ValueError(f"Arc.direction must be +1 (cw) or -1 (ccw), got {self.direction!r}")
        if not self.sweep > 0:
            raise ValueError(f"Arc.sweep must be > 0 rad, got {self.sweep!r}")

    def bearing(self, pn: float, pe: float) -> float:
        """Bearing of (pn, pe) from the centre [rad] (Beard & McLain's varphi)."""
        return math.atan2(pe - self.ce, pn - self.cn)

    def local(self, pn: float, pe: float) -> PathPoint:
        """The aircraft at (pn, pe) [m] relative to the circle (its closest point and tangent)."""
        dn, de = pn - self.cn, pe - self.ce
        d = math.hypot(dn, de)
        phi = math.atan2(de, dn) if d > 0 else 0.0
        lam = self.direction
        return PathPoint(e=lam * (self.radius - d), chi_p=wrap_pi(phi + lam * math.pi / 2), kappa=lam / self.radius,
                         n=self.cn + self.radius * math.cos(phi), e_closest=self.ce + self.radius * math.sin(phi),
                         radius=self.radius)  # fmt: skip

    def swept(self, start_bearing: float, previous: float, pn: float, pe: float) -> float:
        """The angle flown around the centre so far [rad], unwrapped from ``previous`` (>= 0 in the direction).

        Parameters
        ----------
        start_bearing : float
            Bearing from the centre when the segment started [rad] (unused once ``previous`` is set; kept so
            that the first call needs no special case).
        previous : float
            The swept angle at the last call [rad] (0 at the start).
        pn, pe : float
            Position [m].
        """
        now = self.direction * wrap_pi(self.bearing(pn, pe) - start_bearing)
        # unwrap: the nearest angle to previous that is congruent with now
        return previous + float(wrap_pi(now - previous))

    def done(self, swept: float, pn: float, pe: float) -> bool:
        """Whether the arc is flown: its end half-plane crossed within the last quarter turn of its sweep, or
        (without one) ``swept`` [rad] reached ``sweep``."""
        if self.end is None:
            return swept >= self.sweep
        return swept >= self.sweep - math.pi / 2 and self.end.contains(pn, pe)


#: A path segment.
Segment = Line | Arc
