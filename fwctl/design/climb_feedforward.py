"""The climb-rate feed-forward to the throttle: the throttle a steady climb needs per metre per second.

A climb at the vertical speed ``h_dot`` at constant airspeed needs the extra power ``m g h_dot``: the trims climbing
and descending at the same airspeed differ in throttle, about linearly in ``h_dot`` (Cessna 172 at 55 m/s and 3000 m:
0.368, 0.488, 0.608 at -1, 0, +1 m/s, `fwctl trim --gamma`). The PID's airspeed-with-throttle loop otherwise
finds that throttle through its integrator, whose slow unwinding after a level-off (a time constant of ~150 s
with the Cessna's slow airspeed loops at 3000 m) leaves the airspeed off its command long after the climb.
:func:`climb_throttle_gain` is that slope, ``d(delta_t) / d(h_dot)`` [1/(m/s)], from the trims at ``+-h_dot``;
the PID law (:func:`fwctl.design.pid_law.outer_loops`, constant ``ff_t_hdot``) multiplies it by the rate of its
prefiltered altitude reference in the hold zone. Fed forward from the reference, it leaves the loops' margins as
they were.
"""

from __future__ import annotations

import math

from fwctl.model.dynamics import Model
from fwctl.model.state import Ctrl
from fwctl.model.trim import TrimError, trim

__all__ = ["DEFAULT_HDOT", "climb_throttle_gain"]

#: The vertical speed of the trims the slope is taken between [m/s] (the slope is about constant over the climb
#: rates a cruise airspeed holds: the Cessna's 0.120 at +-1 m/s, 0.120 at +-3 m/s at 55 m/s and 3000 m).
DEFAULT_HDOT = 1.0


def climb_throttle_gain(model: Model, va: float, altitude: float, hdot: float = DEFAULT_HDOT) -> float:
    """The throttle per vertical speed of the steady climb at airspeed ``va`` and altitude ``altitude``.

    Parameters
    ----------
    model : Model
        The aircraft's model.
    va : float
        Airspeed [m/s], > 0.
    altitude : float
        Altitude [m].
    hdot : float
        The vertical speed of the climbing and descending trims [m/s], ``0 < hdot < va``.

    Returns
    -------
    float
        ``d(delta_t) / d(h_dot)`` [1/(m/s)]: the central difference of the throttles of the wings-level still-air
        trims at ``+hdot`` and ``-hdot`` (flight-path angles ``+-asin(hdot / va)``), solved beyond the actuator
        and attitude limits if need be (the slope of the equilibrium, not a command); one-sided with the level
        trim where one of them does not solve; 0.0 where neither does.

    Raises
    ------
    ValueError
        ``va`` not positive or ``hdot`` not within ``(0, va)``.
    """
    va, altitude, hdot = float(va), float(altitude), float(hdot)
    if not (math.isfinite(va) and va > 0.0):
        raise ValueError(f"climb_throttle_gain: va must be a positive airspeed [m/s], got {va!r}")
    if not (math.isfinite(hdot) and 0.0 < hdot < va):
        raise ValueError(f"climb_throttle_gain: hdot must be a vertical speed in (0, va) [m/s], got {hdot!r}")

    def throttle(h_dot: float) -> float | None:
        try:
            tp = trim(model, va, gamma=math.asin(h_dot / va), altitude=altitude, enforce_limits=False)
        except TrimError:
            return None
        return float(tp.u[Ctrl.THROTTLE])

    up, down = throttle(hdot), throttle(-hdot)
    if up is not None and down is not None:
        return (up - down) / (2.0 * hdot)
    level = throttle(0.0)
    if level is None:
        return 0.0
    if up is not None:
        return (up - level) / hdot
    if down is not None:
        return (level - down) / hdot
    return 0.0
