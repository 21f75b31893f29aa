"""The Control Anticipation Parameter (CAP) of a trim and its MIL-STD-1797A level.

CAP is the ratio of the initial pitch acceleration to the steady normal load factor that follows an elevator step
(Bihrle's parameter, the short-period frequency requirement of MIL-F-8785C 3.2.2.1.1 and MIL-STD-1797A 4.2.1.2):

    CAP = omega_sp^2 / (n/alpha),    n/alpha = q_bar S C_L_alpha / (m g)    [g/rad],

with ``q_bar = rho Va^2 / 2`` the dynamic pressure at the trim and ``C_L_alpha`` the lift-curve slope of the
aircraft's static lift model at the trim angle of attack (:func:`lift_slope`: the file's ``CL_alpha`` for the
linear ``derivative`` model and wherever the stall blend of ``beard_mclain`` / ``pyfly`` is inactive; the local
slope of the blended curve close to stall). CAP is in (rad/s^2) per g, i.e. 1 / (g s^2) with the radian implied;
``omega_sp`` is the short-period natural frequency [rad/s] of :func:`fwctl.model.modes.modes`.

Level boundaries (:data:`CAP_BOUNDS`, MIL-STD-1797A 4.2.1.2, the CAP bands that accompany the short-period damping
bands; the same numbers for every aircraft class in Categories A and B, those of Classes I, II-C and IV in
Category C): Level 1 and Level 2 are the closed bands below; a CAP outside the Level-2 band is reported as level 3
(this module states no Level-3 CAP limit). The CAP level judges the frequency alone: the short-period damping has
its own MIL-F-8785C level in :func:`fwctl.model.modes.flying_quality_level`, and the minimum ``omega_sp`` and
``n/alpha`` of Categories A and C are not checked here.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca

from fwctl.model import aero
from fwctl.model.frames import CASADI
from fwctl.model.params import FQ_CATEGORIES, Aircraft

__all__ = ["CAP_BOUNDS", "cap", "cap_level", "lift_slope", "n_per_alpha"]

#: MIL-STD-1797A CAP bands per flight-phase category: ((Level 1 low, high), (Level 2 low, high)) [1/(g s^2)].
CAP_BOUNDS: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "A": ((0.28, 3.6), (0.16, 10.0)),
    "B": ((0.085, 3.6), (0.038, 10.0)),
    "C": ((0.16, 3.6), (0.05, 10.0)),
}


@lru_cache(maxsize=16)
def _slope_fn(ac: Aircraft) -> ca.Function:
    a = ca.SX.sym("alpha")
    CL, _ = aero.lift_drag_coefficients(ac, a, CASADI)
    return ca.Function("dCL_dalpha", [a], [ca.jacobian(CL, a)])


def lift_slope(ac: Aircraft, alpha: float) -> float:
    """Lift-curve slope dC_L/dalpha [1/rad] of the aircraft's static lift model at ``alpha`` [rad].

    The exact derivative (CasADi AD) of :func:`fwctl.model.aero.lift_drag_coefficients`; the elevator, pitch-rate
    and alpha-dot lift terms are not part of it.
    """
    return float(_slope_fn(ac)(alpha))


def n_per_alpha(ac: Aircraft, Va: float, altitude: float, alpha: float) -> float:
    """Normal load factor per angle of attack n/alpha = q_bar S C_L_alpha / (m g) [g/rad].

    Parameters
    ----------
    ac : Aircraft
        The aircraft (its mass, wing area, atmosphere and lift model).
    Va : float
        Airspeed [m/s].
    altitude : float
        Altitude [m] (the density of the aircraft's atmosphere model).
    alpha : float
        Trim angle of attack [rad], where :func:`lift_slope` is taken.
    """
    rho = float(aero.density(ac, altitude))
    qbar = 0.5 * rho * Va * Va
    return qbar * ac.geometry.S * lift_slope(ac, alpha) / (ac.mass.m * ac.mass.g)


def cap(omega_sp: float, n_alpha: float) -> float:
    """CAP = omega_sp^2 / (n/alpha) [1/(g s^2)] from the short-period frequency [rad/s] and n/alpha [g/rad].

    Raises
    ------
    ValueError
        If ``n_alpha`` is not positive (no lift increase with alpha: CAP is undefined).
    """
    if not (math.isfinite(n_alpha) and n_alpha > 0.0):
        raise ValueError(f"n/alpha must be positive for a CAP, got {n_alpha:g} g/rad")
    return omega_sp * omega_sp / n_alpha


def cap_level(value: float, category: str) -> int:
    """MIL-STD-1797A level of a CAP value [1/(g s^2)] in flight-phase category ``category`` (A, B or C).

    Returns 1 inside the Level-1 band of :data:`CAP_BOUNDS`, 2 inside the Level-2 band, 3 outside both (also for
    a non-finite value).
    """
    if category not in FQ_CATEGORIES:
        raise ValueError(f"unknown flight-phase category {category!r}; valid: {', '.join(FQ_CATEGORIES)}")
    (l1_lo, l1_hi), (l2_lo, l2_hi) = CAP_BOUNDS[category]
    if not math.isfinite(value):
        return 3
    if l1_lo <= value <= l1_hi:
        return 1
    if l2_lo <= value <= l2_hi:
        return 2
    return 3
