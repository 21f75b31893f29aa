"""Lateral path-following laws behind one interface: vector field, L1 and NPFG.

Every law maps the aircraft's position relative to the path (:class:`~fwctl.guidance.paths.PathPoint`),
its ground velocity, the wind and the airspeed to a :class:`GuidanceCommand`: a course command for the
inner loops (PID, LQR and MPC track a course reference, :class:`fwctl.design.protocol.Ref`), a course-rate
feed-forward [rad/s] and, for NPFG, an airspeed reference and the bearing feasibility.

* :class:`VectorField` (Beard & McLain ch. 10): a course field about the path, eq. 10.8 for lines
  ``chi_c = chi_q - chi_inf (2 / pi) atan(k_line e)`` and eq. 10.14 for orbits
  ``chi_c = gamma + lambda (pi / 2 + atan(k_orbit (d - rho) / rho))`` (written here with the local
  cross-track error ``e = lambda (rho - d)``: ``chi_c = chi_p - atan(k_orbit e / rho)``).
* :class:`L1` (Park, Deyst & How, AIAA GNC 2004): a reference point on the path at the distance ``L1``
  from the aircraft, the lateral acceleration ``a = 2 Vg^2 sin(eta) / L1`` towards it (``eta``: the angle
  from the ground velocity to the line of sight), ``L1 = zeta T Vg / pi`` (the period / damping form of
  ArduPilot's ``AP_L1_Control``). On a circle the law needs no feed-forward: the chord's angle gives
  ``a = Vg^2 / R`` (Park et al. sec. III).
* :class:`NPFG` (Stastny & Siegwart, "Nonlinear path following guidance for fixed-wing UAVs in strong
  winds", IROS 2019 / PX4's ``npfg``): a bearing ``b`` that turns from the path normal to the tangent as
  the normalized track error falls (look-ahead angle ``theta_l = pi/2 (1 - e_n)^2``), the bearing's
  feasibility in the wind (1 when the airspeed beats the wind component that matters by a buffer, 0 when
  it does not beat it), an air-velocity reference that puts the ground velocity on ``b`` when feasible and
  heads into the wind (least run-away) when not, blended by the feasibility, and an airspeed reference
  raised to keep a minimum ground speed along ``b``. Its course command is air-mass relative (the direction
  of the air-velocity reference, ``GuidanceCommand.air_relative``): a ground course cannot be held by a
  course loop when the wind exceeds the airspeed (two headings give each ground course, one of them unstable).

Every law's ``course_rate`` is also the turn the inner loops feed forward: :func:`bank_feedforward` turns it into
the bank of the coordinated turn (``tan(phi) = a / g``, ``a`` the lateral acceleration of the air velocity), which
the PID adds to its course loop's bank command while the guidance drives the course (the course loop's integrator
then corrects only the residue; on an orbit in still air ``phi = atan(Vg^2 / (g R))``).

L1 and NPFG produce a lateral acceleration or a heading directly; :class:`L1` turns its acceleration into
a course command by integrating the course rate ``a / Vg`` it asks for, the command kept within
``course_window`` of the measured course (anti-windup when the bank limit holds the turn back).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from fwctl.guidance.paths import PathPoint
from fwctl.model.frames import wrap_pi

__all__ = ["GUIDANCE_LAWS", "GuidanceCommand", "L1", "L1Settings", "LateralGuidance", "NPFG", "NPFGSettings",
           "VectorField", "VectorFieldSettings", "bank_feedforward", "bearing_feasibility",
           "make_guidance"]  # fmt: skip

#: Names of the guidance laws (``--guidance``).
GUIDANCE_LAWS: tuple[str, ...] = ("vf", "l1", "npfg")


@dataclass(frozen=True, slots=True)
class GuidanceCommand:
    """What a guidance law asks of the inner loops at one sample.

    Attributes
    ----------
    course : float
        Course command [rad]: ground course, or the air-mass-relative course (direction of the air
        velocity) when ``air_relative``.
    course_rate : float
        Course-rate feed-forward [rad/s] (the path's curvature times the ground speed, or the law's own rate),
        of the ground course, or of the air-mass-relative course when ``air_relative``
        (:func:`bank_feedforward` turns it into a bank).
    air_relative : bool
        Whether ``course`` is the air-mass-relative course.
    airspeed : float
        Airspeed reference [m/s]; NaN: the mission's airspeed.
    feasibility : float
        Bearing feasibility in [0, 1] (NPFG); NaN for laws without it.
    """

    course: float
    course_rate: float = 0.0
    air_relative: bool = False
    airspeed: float = math.nan
    feasibility: float = math.nan


@runtime_checkable
class LateralGuidance(Protocol):
    """The interface of every lateral guidance law."""

    name: str

    def reset(self) -> None:
        """Forget the law's state (a new path, or a new run)."""

    def command(
        self,
        pp: PathPoint,
        pn: float,
        pe: float,
        vn: float,
        ve: float,
        wn: float,
        we: float,
        va: float,
        chi: float,
        dt: float,
    ) -> GuidanceCommand:
        """The command at one sample.

        Parameters
        ----------
        pp : PathPoint
            The aircraft relative to the current segment.
        pn, pe : float
            Position [m].
        vn, ve : float
            Ground velocity [m/s].
        wn, we : float
            Horizontal wind estimate [m/s] (NED).
        va : float
            Airspeed [m/s].
        chi : float
            Measured ground course [rad].
        dt : float
            Sample period [s].
        """


def _positive(cls: str, **values: float) -> None:
    for k, v in values.items():
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"{cls}.{k} must be a positive finite number, got {v!r}")


@dataclass(frozen=True, slots=True)
class VectorFieldSettings:
    """Vector-field gains (Beard & McLain ch. 10).

    Attributes
    ----------
    chi_inf : float
        Course offset far from a line [rad] (0 < chi_inf <= pi/2).
    k_line : float
        Transition gain of the line field [1/m].
    k_orbit : float
        Transition gain of the orbit field [-].
    """

    chi_inf: float = math.radians(60.0)
    k_line: float = 0.025
    k_orbit: float = 2.0

    def __post_init__(self) -> None:
        _positive("VectorFieldSettings", k_line=self.k_line, k_orbit=self.k_orbit)
        if not 0 < self.chi_inf <= math.pi / 2:
            raise ValueError(f"VectorFieldSettings.chi_inf must be within (0, pi/2] rad, got {self.chi_inf!r}")


class VectorField:
    """Beard & McLain's straight-line and orbit vector fields (course commands, no state)."""

    name = "vf"

    def __init__(self, settings: VectorFieldSettings = VectorFieldSettings()) -> None:
        self.settings = settings

    def reset(self) -> None:
        """No state."""

    def command(
        self,
        pp: PathPoint,
        pn: float,
        pe: float,
        vn: float,
        ve: float,
        wn: float,
        we: float,
        va: float,
        chi: float,
        dt: float,
    ) -> GuidanceCommand:
        """Course from the field at the aircraft (see :meth:`LateralGuidance.command`)."""
        s = self.settings
        vg = math.hypot(vn, ve)
        if pp.kappa == 0.0:
            return GuidanceCommand(wrap_pi(pp.chi_p - s.chi_inf * (2.0 / math.pi) * math.atan(s.k_line * pp.e)))
        return GuidanceCommand(wrap_pi(pp.chi_p - math.atan(s.k_orbit * pp.e / pp.radius)), course_rate=pp.kappa * vg)


@dataclass(frozen=True, slots=True)
class L1Settings:
    """L1 guidance settings (Park, Deyst & How; ArduPilot's period / damping form).

    Attributes
    ----------
    period : float
        Period of the closed path-following loop [s].
    damping : float
        Its damping ratio [-].
    course_window : float
        Largest difference kept between the integrated course command and the measured course [rad].
    """

    period: float = 20.0
    damping: float = 0.75
    course_window: float = math.radians(45.0)

    def __post_init__(self) -> None:
        _positive("L1Settings", period=self.period, damping=self.damping, course_window=self.course_window)


class L1:
    """L1 nonlinear guidance; its lateral acceleration becomes a course command by integration."""

    name = "l1"

    def __init__(self, settings: L1Settings = L1Settings()) -> None:
        self.settings = settings
        self._chi_c = math.nan

    def reset(self) -> None:
        """Forget the integrated course command (the next call starts from the measured course)."""
        self._chi_c = math.nan

    def distance(self, vg: float) -> float:
        """The L1 distance [m] at ground speed ``vg`` [m/s]: ``zeta T vg / pi``."""
        return self.settings.damping * self.settings.period * vg / math.pi

    def reference_point(self, pp: PathPoint, pn: float, pe: float, L: float) -> tuple[float, float]:
        """The point on the path at distance ``L`` [m] ahead of the aircraft (the closest point if none is)."""
        if pp.kappa == 0.0:
            c, s = math.cos(pp.chi_p), math.sin(pp.chi_p)
            ahead = math.sqrt(max(L * L - pp.e * pp.e, 0.0))
            return pp.n + ahead * c, pp.e_closest + ahead * s
        R = pp.radius
        lam = 1.0 if pp.kappa > 0 else -1.0
        cn = pp.n - R * math.cos(pp.chi_p - lam * math.pi / 2)  # the centre, from the closest point
        ce = pp.e_closest - R * math.sin(pp.chi_p - lam * math.pi / 2)
        d = math.hypot(pn - cn, pe - ce)
        if d < 1e-9 or not abs(d - R) < L < d + R:  # no intersection of the two circles
            return pp.n, pp.e_closest
        # intersection of |p - x| = L and |c - x| = R: angle at the centre between the aircraft and x
        cosb = (d * d + R * R - L * L) / (2.0 * d * R)
        beta = math.acos(max(-1.0, min(1.0, cosb)))
        phi = math.atan2(pe - ce, pn - cn) + lam * beta  # ahead in the direction of flight
        return cn + R * math.cos(phi), ce + R * math.sin(phi)

    def command(
        self,
        pp: PathPoint,
        pn: float,
        pe: float,
        vn: float,
        ve: float,
        wn: float,
        we: float,
        va: float,
        chi: float,
        dt: float,
    ) -> GuidanceCommand:
        """Course command from the L1 acceleration (see :meth:`LateralGuidance.command`)."""
        s = self.settings
        vg = max(math.hypot(vn, ve), 1.0)
        L = self.distance(vg)
        if pp.kappa != 0.0:
            L = min(L, 1.9 * pp.radius)  # a chord of the circle must exist
        rn, re = self.reference_point(pp, pn, pe, L)
        eta = wrap_pi(math.atan2(re - pe, rn - pn) - math.atan2(ve, vn))
        eta = max(-math.pi / 2, min(math.pi / 2, eta))  # beyond 90 deg: the largest turn towards the point
        a = 2.0 * vg * vg * math.sin(eta) / L
        rate = a / vg
        if math.isnan(self._chi_c):
            self._chi_c = chi
        c = wrap_pi(self._chi_c + rate * dt)
        off = wrap_pi(c - chi)
        if abs(off) > s.course_window:
            c = wrap_pi(chi + math.copysign(s.course_window, off))
        self._chi_c = c
        return GuidanceCommand(c, course_rate=rate)


@dataclass(frozen=True, slots=True)
class NPFGSettings:
    """NPFG settings (Stastny & Siegwart 2019).

    Attributes
    ----------
    period : float
        Path-convergence period [s]: the track-error bound is ``vg period / 2``, so that the linear gain
        about the path is ``pi vg / e_b = 2 pi / period`` [rad/s].
    min_ground_speed : float
        Ground speed to keep along the bearing [m/s]; the airspeed reference is raised for it.
    wind_buffer : float
        Airspeed margin over the wind below which the bearing's feasibility falls from 1 to 0 [m/s].
    va_max : float
        Ceiling of the raised airspeed reference [m/s] (the envelope's ``Va_max``).
    min_bound : float
        Smallest track-error bound [m] (at low ground speed).
    """

    period: float = 15.0
    min_ground_speed: float = 5.0
    wind_buffer: float = 1.5
    va_max: float = math.inf
    min_bound: float = 10.0

    def __post_init__(self) -> None:
        _positive("NPFGSettings", period=self.period, wind_buffer=self.wind_buffer, min_bound=self.min_bound)
        if not self.va_max > 0:
            raise ValueError(f"NPFGSettings.va_max must be > 0 m/s (inf: no ceiling), got {self.va_max!r}")
        if not (math.isfinite(self.min_ground_speed) and self.min_ground_speed >= 0):
            raise ValueError(f"NPFGSettings.min_ground_speed must be >= 0 m/s, got {self.min_ground_speed!r}")


def bearing_feasibility(bn: float, be: float, wn: float, we: float, va: float, buffer: float) -> float:
    """Whether bearing (bn, be) (unit) can be flown at airspeed ``va`` [m/s] in wind (wn, we) [m/s]: in [0, 1].

    Making progress along the bearing needs ``va`` above the crosswind ``|w x b|``, and above the whole wind
    speed when the wind has a component against the bearing (``w . b < 0``). The feasibility is 1 when that
    wind figure is at least ``buffer`` below ``va``, 0 at or above ``va``, and a cos^2 ramp in between
    (Stastny & Siegwart's continuous feasibility function).
    """
    along = wn * bn + we * be
    cross = abs(wn * be - we * bn)
    w = math.hypot(wn, we) if along < 0.0 else cross
    if w <= va - buffer:
        return 1.0
    if w >= va:
        return 0.0
    return math.cos(0.5 * math.pi * (w - (va - buffer)) / buffer) ** 2


class NPFG:
    """Nonlinear path following guidance with bearing feasibility and a minimum ground speed."""

    name = "npfg"

    def __init__(self, settings: NPFGSettings = NPFGSettings()) -> None:
        self.settings = settings

    def reset(self) -> None:
        """No state."""

    def track_error_bound(self, vg: float) -> float:
        """The track-error bound [m] at ground speed ``vg`` [m/s]."""
        return max(self.settings.min_bound, 0.5 * vg * self.settings.period)

    def bearing(self, pp: PathPoint, vg: float) -> tuple[float, float]:
        """The unit bearing vector (north, east): from the path normal far away to the tangent on the path."""
        en = min(abs(pp.e) / self.track_error_bound(vg), 1.0)
        theta = 0.5 * math.pi * (1.0 - en) ** 2  # look-ahead angle
        tn, te = math.cos(pp.chi_p), math.sin(pp.chi_p)
        sgn = 1.0 if pp.e > 0 else -1.0  # the right normal is (-te, tn); towards the path: -sign(e) times it
        nn, ne = sgn * te, -sgn * tn
        return math.sin(theta) * tn + math.cos(theta) * nn, math.sin(theta) * te + math.cos(theta) * ne

    def command(
        self,
        pp: PathPoint,
        pn: float,
        pe: float,
        vn: float,
        ve: float,
        wn: float,
        we: float,
        va: float,
        chi: float,
        dt: float,
    ) -> GuidanceCommand:
        """Air-relative course, airspeed and feasibility (see :meth:`LateralGuidance.command`)."""
        s = self.settings
        vg = math.hypot(vn, ve)
        bn, be = self.bearing(pp, max(vg, 1.0))
        va = max(va, 1e-3)
        feas = bearing_feasibility(bn, be, wn, we, va, s.wind_buffer)
        along = wn * bn + we * be
        cn, ce = wn - along * bn, we - along * be  # crosswind vector (w minus its component along b)
        cross2 = cn * cn + ce * ce
        k = math.sqrt(max(va * va - cross2, 0.0))
        fn, fe = k * bn - cn, k * be - ce  # air velocity that puts the ground velocity on b
        wmag = math.hypot(wn, we)
        inn, ine = (-wn / wmag * va, -we / wmag * va) if wmag > 1e-9 else (va * bn, va * be)  # into the wind
        an, ae = feas * fn + (1.0 - feas) * inn, feas * fe + (1.0 - feas) * ine
        if math.hypot(an, ae) < 1e-9:
            an, ae = bn, be
        # airspeed to keep min_ground_speed along b: sqrt(Va^2 - w_cross^2) + w_along >= Vg_min
        need = s.min_ground_speed - along
        va_ref = math.sqrt(need * need + cross2) if need > 0 else 0.0
        # the air-relative course turns at a_lat / Va, and the path's curvature asks a_lat = kappa Vg^2
        rate = pp.kappa * vg * vg / va
        return GuidanceCommand(math.atan2(ae, an), course_rate=rate, air_relative=True,
                               airspeed=min(va_ref, s.va_max), feasibility=feas)  # fmt: skip


def bank_feedforward(
    cmd: GuidanceCommand, vn: float, ve: float, an: float, ae: float, *, g: float = 9.81, min_cos: float = 0.5
) -> float:
    """The bank [rad] of the coordinated turn that turns the course at ``cmd.course_rate``.

    In a steady wind the ground velocity turns with the air velocity, whose lateral acceleration is
    ``a = Va psi_dot = g tan(phi)`` (``Va`` the horizontal airspeed). An air-relative command turns the air velocity
    itself: ``a = Va chi_dot``. A ground course turns by the part of ``a`` normal to the ground velocity:
    ``Vg chi_dot = a cos(chi - chi_a)``, ``chi - chi_a`` the crab angle (on an orbit of radius ``R``, Beard &
    McLain's feed-forward ``phi = atan(Vg^2 / (g R cos(chi - psi)))``); the cosine is kept above ``min_cos`` (a crab
    beyond 60 deg in a wind near the airspeed would ask for any bank).

    Parameters
    ----------
    cmd : GuidanceCommand
        The guidance command (its ``course_rate`` [rad/s] and ``air_relative``).
    vn, ve : float
        Ground velocity, north and east [m/s].
    an, ae : float
        Air velocity, north and east [m/s].
    g : float
        Gravitational acceleration [m/s^2].
    min_cos : float
        Smallest cosine of the crab angle used [-] (0 < min_cos <= 1).

    Returns
    -------
    float
        Bank angle [rad], in (-pi/2, pi/2) (the inner loops clip it to their bank limit).

    Raises
    ------
    ValueError
        ``min_cos`` outside (0, 1].
    """
    if not 0.0 < min_cos <= 1.0:
        raise ValueError(f"bank_feedforward: min_cos must be within (0, 1], got {min_cos!r}")
    va = math.hypot(an, ae)
    if cmd.air_relative:
        a = va * cmd.course_rate
    else:
        vg = math.hypot(vn, ve)
        cos = (vn * an + ve * ae) / (vg * va) if vg * va > 1e-9 else 1.0
        a = vg * cmd.course_rate / max(cos, min_cos)
    return math.atan(a / g)


def make_guidance(name: str, *, va_max: float = math.inf) -> LateralGuidance:
    """A guidance law by name (:data:`GUIDANCE_LAWS`) with its default settings.

    Parameters
    ----------
    name : str
        ``vf``, ``l1`` or ``npfg``.
    va_max : float
        Ceiling of NPFG's airspeed reference [m/s] (the envelope's ``Va_max``).

    Raises
    ------
    ValueError
        An unknown name (the message lists the valid ones).
    """
    if name == "vf":
        return VectorField()
    if name == "l1":
        return L1()
    if name == "npfg":
        return NPFG(NPFGSettings(va_max=va_max))
    raise ValueError(f"unknown guidance law {name!r}; valid: {', '.join(GUIDANCE_LAWS)}")
