"""The flight envelope every controller is given, read from the aircraft file.

One :class:`Envelope` per aircraft (:func:`envelope`) holds the bank, pitch and angle-of-attack limits, the
airspeed band and the actuator position and rate limits. Every controller of :mod:`fwctl.design` takes its
authority from it, so that a comparison flies them with the same limits:

* PID: bank command saturated at ``phi_max`` and pitch command at ``theta_max`` (hard);
* LQR: the course loop's bank command saturated at ``phi_max`` (hard, see :mod:`fwctl.design.lqr`);
* MPC: soft bounds on ``|phi| <= phi_max`` and ``alpha_min <= alpha <= alpha_max`` with an exact (l1)
  penalty large enough that the slack stays unused in the standard scenarios;
* all: actuator commands within the position and rate limits.

A controller built without an aircraft (e.g. on a linear plant from a table) must be given an envelope:
no design default is specific to one aircraft.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from fwctl.design.linear_settings import ActuatorLimits

__all__ = ["Envelope", "envelope"]


@dataclass(frozen=True)
class Envelope:
    """Flight-envelope and actuator limits shared by every controller (SI units, radians).

    Attributes
    ----------
    actuators : ActuatorLimits
        Actuator position and rate limits (:class:`~fwctl.model.state.Ctrl` layout).
    phi_max : float
        Bank limit ``|phi| <= phi_max`` [rad].
    theta_max : float
        Pitch-command limit ``|theta_c| <= theta_max`` [rad].
    alpha_min, alpha_max : float
        Angle-of-attack band [rad].
    Va_min, Va_max : float
        Airspeed band [m/s].
    """

    actuators: ActuatorLimits
    phi_max: float
    theta_max: float
    alpha_min: float
    alpha_max: float
    Va_min: float
    Va_max: float

    def __post_init__(self) -> None:
        if not isinstance(self.actuators, ActuatorLimits):
            raise ValueError(f"Envelope.actuators must be an ActuatorLimits, got {type(self.actuators).__name__}")
        for name in ("phi_max", "theta_max"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < v < math.pi / 2):
                raise ValueError(f"Envelope.{name} must be within (0, pi/2) rad, got {v!r}")
        if not (-math.pi / 2 < self.alpha_min < self.alpha_max < math.pi / 2):
            raise ValueError(f"Envelope: need -pi/2 < alpha_min < alpha_max < pi/2, got "
                             f"{self.alpha_min!r}, {self.alpha_max!r}")
        if not (0.0 < self.Va_min < self.Va_max < math.inf):
            raise ValueError(f"Envelope: need 0 < Va_min < Va_max < inf, got {self.Va_min!r}, {self.Va_max!r}")

    @classmethod
    def from_aircraft(cls, ac: Any) -> Envelope:
        """The envelope of an :class:`~fwctl.model.params.Aircraft` (its ``[limits]`` and ``aero.alpha_max``).

        The file gives the stall-side limit ``alpha_max``; the negative limit is taken symmetric,
        ``alpha_min = -alpha_max`` (the lift model's range of validity).
        """
        lim = ac.limits
        act = ActuatorLimits.from_airframe_limits(lim)
        a = float(ac.aero.alpha_max)
        return cls(actuators=act, phi_max=float(lim.phi_max), theta_max=float(lim.theta_max), alpha_min=-a,
                   alpha_max=a, Va_min=float(lim.Va_min), Va_max=float(lim.Va_max))


def envelope(ac: Any) -> Envelope:
    """The :class:`Envelope` of aircraft ``ac`` (the one place every controller takes its limits from).

    Parameters
    ----------
    ac : Aircraft
        The aircraft (``fwctl.model.params.Aircraft``).

    Returns
    -------
    Envelope
    """
    return Envelope.from_aircraft(ac)
