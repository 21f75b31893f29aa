"""Lateral derivatives from vertical-tail geometry (docs/seed-notes.md section 2.4, eqs 64-66).

    C_Y_beta  = (q_vt / q) (1 + d sigma / d beta) eta_vt (S_vt / S) C_Y_beta_vt            (eq 65)
    C_n_beta  = -(q_vt / q) eta_vt (S_vt l_vt / (S b)) C_Y_beta_vt                          (eq 66)
    C_l_beta  =  (q_vt / q) eta_vt (S_vt z_vt / (S b)) C_Y_beta_vt

The sidewash gradient is neglected, as the seed allows. Departures from the seed: eq 66 omits the
dynamic-pressure ratio that eq 65 carries; it is applied to both, since the tail's force scales with its own
dynamic pressure. The rolling-moment share (the seed's "and C_l_beta") follows from the same side force acting
at height z_vt above the body x axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fwctl.model.params import Aircraft

__all__ = ["VerticalTail", "TailDerivatives", "tail_derivatives", "tail_report", "TAIL_FILLED"]

#: The aero keys an aircraft file may leave out when it has a ``[vertical_tail]`` section.
TAIL_FILLED = ("CY_beta", "Cn_beta", "Cl_beta")


@dataclass(frozen=True, slots=True)
class VerticalTail:
    """Vertical-tail geometry for the tail-derived lateral derivatives (docs/conventions.md section 5.8).

    Attributes
    ----------
    S_vt : float
        Vertical-tail area [m^2].
    l_vt : float
        Distance from the CG to the tail's centre of pressure, along body x [m].
    z_vt : float
        Height of the tail's centre of pressure above the body x axis [m] (for its rolling moment).
    eta_vt : float
        Tail efficiency [-].
    q_ratio : float
        Dynamic-pressure ratio q_vt / q [-].
    CY_beta_vt : float
        Side-force slope of the tail on its own area [1/rad] (negative).
    """

    S_vt: float
    l_vt: float
    z_vt: float
    eta_vt: float
    q_ratio: float
    CY_beta_vt: float


@dataclass(frozen=True, slots=True)
class TailDerivatives:
    """The vertical tail's contributions [1/rad]."""

    CY_beta: float
    Cn_beta: float
    Cl_beta: float


def tail_derivatives(vt: VerticalTail, S: float, b: float) -> TailDerivatives:
    """Tail-derived C_Y_beta, C_n_beta, C_l_beta for wing area S [m^2] and span b [m]."""
    k = vt.q_ratio * vt.eta_vt * vt.CY_beta_vt
    return TailDerivatives(
        CY_beta=k * vt.S_vt / S,
        Cn_beta=-k * vt.S_vt * vt.l_vt / (S * b),
        Cl_beta=k * vt.S_vt * vt.z_vt / (S * b),
    )


def tail_report(ac: Aircraft) -> dict[str, dict[str, float]] | None:
    """Tabulated beside tail-derived values, or None when the aircraft has no vertical-tail data."""
    if ac.vertical_tail is None:
        return None
    d = tail_derivatives(ac.vertical_tail, ac.geometry.S, ac.geometry.b)
    return {k: {"tabulated": getattr(ac.aero, k), "tail_derived": getattr(d, k)} for k in TAIL_FILLED}
