"""The optional ``[actuators]`` table of an aircraft file: surface layout (elevons, rudder) and servo dynamics.

Plain data, validated by :func:`validate_actuators` when the aircraft is loaded; the dynamics it describes
are :mod:`fwctl.model.actuators`. Without the table an aircraft has one surface per input channel, moved by
the plant with the rate and position limits of its ``[limits]``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["MIXINGS", "SURFACE_MODELS", "ActuatorSpec", "validate_actuators"]

MIXINGS = ("direct", "elevon")
SURFACE_MODELS = ("rate_limited", "second_order")


@dataclass(frozen=True, slots=True)
class ActuatorSpec:
    """Actuator layout and dynamics of the optional ``[actuators]`` section.

    Without the section an aircraft has the default actuators: one surface per Ctrl channel, moved by
    the plant with its rate and position limits (``Limits``).

    Attributes
    ----------
    mixing : str
        ``"direct"`` (one surface per channel) or ``"elevon"``: two elevons, right = delta_e - delta_a and
        left = delta_e + delta_a, from which the effective elevator (right + left) / 2 and aileron
        (left - right) / 2 follow.
    rudder : bool
        Whether the aircraft has a rudder; without one the rudder input is held at 0 (and trim frees the
        sideslip instead).
    surface_model : str
        ``"rate_limited"`` (the plant's rate and position limits) or ``"second_order"``:
        ``ddot(delta) = omega0^2 (delta_c - delta) - 2 zeta omega0 dot(delta)`` with the rate limit
        ``Limits.surface_rate_max`` [rad/s] and the position limits ``surface_min`` .. ``surface_max``.
    omega0 : float
        Natural frequency of the second-order surface actuator [rad/s].
    zeta : float
        Its damping ratio [-].
    surface_min, surface_max : float
        Position limits of each (elevon) surface [rad].
    throttle_tau : float
        Time constant of the first-order throttle lag [s] (0: none).
    """

    mixing: str = "direct"
    rudder: bool = True
    surface_model: str = "rate_limited"
    omega0: float = 0.0
    zeta: float = 0.0
    surface_min: float = 0.0
    surface_max: float = 0.0
    throttle_tau: float = 0.0



def validate_actuators(act: ActuatorSpec, bad: Callable[[str, str], Exception]) -> None:
    """Raise ``bad(field, message)`` for the first non-physical or unknown value of an ``[actuators]`` table."""
    if act.mixing not in MIXINGS:
        raise bad("actuators.mixing", f"{act.mixing!r} is not one of {MIXINGS}")
    if act.surface_model not in SURFACE_MODELS:
        raise bad("actuators.surface_model", f"{act.surface_model!r} is not one of {SURFACE_MODELS}")
    if act.throttle_tau < 0:
        raise bad("actuators.throttle_tau", f"must be >= 0 s, got {act.throttle_tau}")
    if act.surface_model == "second_order":
        for k in ("omega0", "zeta"):
            if getattr(act, k) <= 0:
                raise bad(f"actuators.{k}", f"must be > 0 for a second-order actuator, got {getattr(act, k)}")
        if act.surface_min >= act.surface_max:
            raise bad("actuators.surface_max", f"inverted limits: min {act.surface_min} >= max {act.surface_max}")
