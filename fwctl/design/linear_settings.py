"""Settings of the linear designs (LQR and MPC): Bryson's-rule weights, actuator limits, error limits.

Frozen dataclasses that validate themselves on construction (``ValueError``): :class:`BrysonWeights` (maximum
acceptable deviations, turned into the diagonal weights of :func:`fwctl.design.linear_common.augment` and of the
MPC), :class:`ActuatorLimits` (position and rate limits in the :class:`~fwctl.model.state.Ctrl` layout) and
:class:`ErrorLimits` (clip and integration zone of the tracking errors fed to the LQR laws); this module is their one
import path (:mod:`fwctl.design.linear_common` holds the model-level helpers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.state import NU, X

__all__ = ["ActuatorLimits", "BrysonWeights", "ErrorLimits"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ActuatorLimits:
    """Actuator position and rate limits (absolute values, :class:`~fwctl.model.state.Ctrl` layout).

    No defaults: the limits come from the aircraft file (:func:`fwctl.design.envelope.envelope`) or are
    given explicitly.

    Attributes
    ----------
    u_min, u_max : tuple of 4 float
        Lower / upper position limits: surfaces [rad], throttle [-].
    rate_max : tuple of 4 float
        Maximum rate of change: surfaces [rad/s], throttle [1/s]; ``inf`` disables a rate limit.
    """

    u_min: tuple[float, ...]
    u_max: tuple[float, ...]
    rate_max: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("u_min", "u_max", "rate_max"):
            val = tuple(float(v) for v in getattr(self, name))
            if len(val) != NU:
                raise ValueError(f"ActuatorLimits.{name} needs {NU} entries, got {len(val)}")
            if any(math.isnan(v) for v in val):
                raise ValueError(f"ActuatorLimits.{name} has NaN entries")
            object.__setattr__(self, name, val)
        if any(lo >= hi for lo, hi in zip(self.u_min, self.u_max, strict=True)):
            raise ValueError("ActuatorLimits: every u_min must be below its u_max")
        if any(r <= 0.0 for r in self.rate_max):
            raise ValueError("ActuatorLimits: rate_max must be positive (use inf for no limit)")

    def arrays(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(u_min, u_max, rate_max)`` as float arrays of shape (NU,)."""
        return np.array(self.u_min), np.array(self.u_max), np.array(self.rate_max)

    @classmethod
    def from_airframe_limits(cls, lim: Any) -> ActuatorLimits:
        """Build from an aircraft file's ``[limits]`` (``delta_e_min`` ... ``delta_t_max`` [rad, -] and the
        ``surface_rate_max`` [rad/s], ``throttle_rate_max`` [1/s] rate limits)."""
        names = ("delta_e", "delta_a", "delta_r", "delta_t")
        lo = tuple(float(getattr(lim, f"{n}_min")) for n in names)
        hi = tuple(float(getattr(lim, f"{n}_max")) for n in names)
        s = float(lim.surface_rate_max)
        return cls(u_min=lo, u_max=hi, rate_max=(s, s, s, float(lim.throttle_rate_max)))


_STATE_NAMES = tuple(m.name.lower() for m in X)
_VEL_FIELDS = ("u", "v", "w", "airspeed", "airspeed_int")


@dataclass(frozen=True)
class BrysonWeights:
    """Maximum acceptable deviations (Bryson's rule: weight = 1 / max^2); ``inf`` means no weight.

    The defaults suit a small UAV at ~25 m/s as well as a light aircraft (Cessna 172 at 62 m/s);
    :meth:`for_airspeed` scales the velocity-like entries with the trim airspeed.

    Attributes
    ----------
    pd, u, v, w, phi, theta, psi, p, q, r : float
        State deviations from trim [m, m/s, rad, rad/s]; ``pd`` and ``psi`` default to ``inf`` because
        altitude and course are penalised as tracked outputs.
    altitude, course, airspeed, sideslip, bank, pitch : float
        Tracking errors [m, rad, m/s, rad, rad, rad] (bank: the LQR's inner lateral loop; pitch: the attitude-command
        designs under TECS, :data:`fwctl.design.linear_common.LON_PITCH`). ``pitch = 0.04``, ``pitch_int = 0.05``:
        a 3 deg pitch step at trim throttle reaches 90 % in 0.44 / 0.44 s (Cessna LQR / MPC; Aerosonde 0.71 / 0.97
        s) with 8-10 % overshoot (the PID's attitude mode: 1.2 / 1.35 s); a weaker integral (0.08) left 0.2 deg of the
        Aerosonde MPC's step after 9 s and doubled its altitude RMS in the gust rejection under TECS (1.38 m).
    altitude_int, course_int, airspeed_int, sideslip_int, bank_int, pitch_int : float
        Integrals of the tracking errors [m s, rad s, m, rad s, rad s, rad s].
    delta_e, delta_a, delta_r, delta_t : float
        Input deviations from the steady-state input [rad, -].
    rate_e, rate_a, rate_r, rate_t : float
        Input rates for the MPC increment penalty [rad/s, 1/s] (weight ``1 / (rate * dt)^2``).
    """

    pd: float = math.inf
    u: float = 5.0
    v: float = 3.0
    w: float = 3.0
    phi: float = 0.6
    theta: float = 0.3
    psi: float = math.inf
    p: float = 1.0
    q: float = 0.5
    r: float = 0.5
    altitude: float = 5.0
    course: float = 0.25
    airspeed: float = 2.0
    sideslip: float = 0.05
    bank: float = 0.1
    pitch: float = 0.04
    altitude_int: float = 10.0
    course_int: float = 1.0
    airspeed_int: float = 3.0
    sideslip_int: float = 0.5
    bank_int: float = 3.0
    pitch_int: float = 0.05
    delta_e: float = 0.15
    delta_a: float = 0.2
    delta_r: float = 0.2
    delta_t: float = 0.3
    rate_e: float = 1.0
    rate_a: float = 1.0
    rate_r: float = 1.0
    rate_t: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int | float) or math.isnan(v) or v <= 0.0:
                raise ValueError(f"BrysonWeights.{f.name} must be a positive number or inf, got {v!r}")

    @classmethod
    def for_airspeed(cls, va: float, va_ref: float = 25.0, **overrides: float) -> BrysonWeights:
        """Defaults with velocity-like deviations scaled by ``va / va_ref`` [m/s / m/s]."""
        if not va > 0.0 or not va_ref > 0.0:
            raise ValueError("airspeeds must be positive")
        base = cls()
        scaled = {k: getattr(base, k) * va / va_ref for k in _VEL_FIELDS}
        scaled.update(overrides)
        return cls(**scaled)

    @staticmethod
    def _w(dev: float) -> float:
        return 0.0 if math.isinf(dev) else 1.0 / dev**2

    def state_weights(self) -> FloatArray:
        """Diagonal state weights, shape (NX,); pn and pe get no weight."""
        return np.array([self._w(getattr(self, n, math.inf)) for n in _STATE_NAMES])

    def output_weights(self, tracked: tuple[str, ...]) -> FloatArray:
        """Diagonal tracking-error weights for the given tracked outputs."""
        return np.array([self._w(getattr(self, n)) for n in tracked])

    def integral_weights(self, tracked: tuple[str, ...]) -> FloatArray:
        """Diagonal integral-state weights for the given tracked outputs."""
        return np.array([self._w(getattr(self, n + "_int")) for n in tracked])

    def input_weights(self) -> FloatArray:
        """Diagonal input weights, shape (NU,)."""
        return np.array([self._w(getattr(self, n)) for n in ("delta_e", "delta_a", "delta_r", "delta_t")])

    def rate_weights(self, dt: float) -> FloatArray:
        """Diagonal input-increment weights ``1 / (rate * dt)^2``, shape (NU,); dt [s]."""
        return np.array([self._w(getattr(self, n) * dt) for n in ("rate_e", "rate_a", "rate_r", "rate_t")])


@dataclass(frozen=True)
class ErrorLimits:
    """Clip of the tracking errors fed to the LQR laws (limits the commanded manoeuvre on big steps).

    A 90 deg course step would otherwise command a bank far beyond the airframe's limits; with the
    clip the aircraft turns at a bounded bank, and the integrators only integrate errors within the
    limits (so they do not wind up during a long manoeuvre). Small errors, hence steady-state
    accuracy, are untouched.

    Attributes
    ----------
    altitude : float
        [m]
    course : float
        [rad]
    airspeed : float
        [m/s]
    sideslip : float
        [rad]
    bank : float
        [rad] (the bank error of the LQR's inner lateral loop, see :mod:`fwctl.design.lqr`). 0.2: at 0.1 the clip
        capped the bank term of the aileron command below what the uncapped sideslip feedback and bank integral
        reach in moderate turbulence, and the X8 rolled past 85 deg in 7 of 20 seeds (tests/test_chatter_x8_gusts.py);
        the course loop bounds the bank command and its rate in any case. Course steps settle sooner (Aerosonde
        7.0 -> 5.1 s, overshoot 5.4 -> 0.5 %).
    pitch : float
        [rad] (the pitch error of the attitude-command designs under TECS). 0.2: a -20 deg pitch step reaches 90 % in
        0.8-1.4 s (LQR, MPC, both aircraft); with 0.04 rad the integrators stopped outside the zone and the MPC held
        -6.8 deg of it (and 4 deg against TECS's -30 deg in the strong headwind mission); unclipped, the Cessna LQR
        diverged in TECS's +50 m step.
    """

    altitude: float = 10.0
    course: float = math.radians(12.0)
    airspeed: float = 5.0
    sideslip: float = math.inf
    bank: float = 0.2
    pitch: float = 0.2

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int | float) or math.isnan(v) or v <= 0.0:
                raise ValueError(f"ErrorLimits.{f.name} must be a positive number or inf, got {v!r}")

    def clip(self, e: FloatArray, tracked: tuple[str, ...]) -> FloatArray:
        """Errors e (nt,) of the ``tracked`` outputs clipped to +- their limits."""
        lim = np.array([getattr(self, t) for t in tracked])
        return np.clip(e, -lim, lim)

    def integrable(self, e: FloatArray, tracked: tuple[str, ...]) -> FloatArray:
        """Errors to integrate: e where ``|e|`` is within its limit, else 0 (integration zone).

        Integrating even the clipped error during a long manoeuvre (a 90 deg turn takes ~10 s)
        winds the integrators up and overshoots; the integrators are only needed near the target.
        """
        lim = np.array([getattr(self, t) for t in tracked])
        return np.where(np.abs(e) <= lim, e, 0.0)
