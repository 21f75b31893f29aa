"""The fixed-wing-gym benchmark PID (PyFly's ``pid_controller.py``), exactly as docs/x8.md section 9.

100 Hz, no noise, no delay; integrators start at 0, integrate-then-use, no anti-windup, no angle
wrapping; the gains of ``x8_params.json`` (``pid_controller``)::

    eV = Va - Va_ref;  ephi = phi - phi_ref;  etheta = theta - theta_ref;   I += dt e   (each)
    delta_t = clip(-(k_p_V eV + k_i_V IV), 0, 1)
    delta_a = clip(-(k_p_phi ephi + k_i_phi Iphi + k_d_phi p), -30 deg, 30 deg)
    delta_e = clip(-(k_p_theta etheta + k_i_theta Itheta + k_d_theta q), -30 deg, 35 deg)

The rudder output is 0 (the X8 has none); the yaw rate is not used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.state import Obs

__all__ = ["GymPID", "GymPIDGains"]


@dataclass(frozen=True, slots=True)
class GymPIDGains:
    """Gains and output limits of the benchmark PID (defaults: PyFly's, ``x8_params.json``).

    Attributes
    ----------
    k_p_V, k_i_V : float
        Airspeed to throttle [1/(m/s)], [1/m].
    k_p_phi, k_i_phi, k_d_phi : float
        Roll to aileron [-], [1/s], [s].
    k_p_theta, k_i_theta, k_d_theta : float
        Pitch to elevator [-], [1/s], [s] (negative: positive elevator is nose down).
    delta_a_min, delta_a_max, delta_e_min, delta_e_max : float
        Output limits [rad].
    throttle_min, throttle_max : float
        Throttle limits [-].
    dt : float
        Sample period [s].
    """

    k_p_V: float = 0.5
    k_i_V: float = 0.1
    k_p_phi: float = 1.0
    k_i_phi: float = 0.0
    k_d_phi: float = 0.5
    k_p_theta: float = -4.0
    k_i_theta: float = -0.75
    k_d_theta: float = -0.1
    delta_a_min: float = -math.radians(30.0)
    delta_a_max: float = math.radians(30.0)
    delta_e_min: float = -math.radians(30.0)
    delta_e_max: float = math.radians(35.0)
    throttle_min: float = 0.0
    throttle_max: float = 1.0
    dt: float = 0.01

    def __post_init__(self) -> None:
        for name in ("delta_a", "delta_e", "throttle"):
            if not getattr(self, f"{name}_min") < getattr(self, f"{name}_max"):
                raise ValueError(f"GymPIDGains: {name}_min must be below {name}_max")
        if not self.dt > 0:
            raise ValueError(f"GymPIDGains.dt must be > 0 s, got {self.dt}")


@dataclass(slots=True)
class _State:
    I_V: float = 0.0
    I_phi: float = 0.0
    I_theta: float = 0.0


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


@dataclass
class GymPID:
    """The benchmark PID as an :class:`~fwctl.gym.protocol.AttitudeController`.

    Parameters
    ----------
    gains : GymPIDGains
        Gains and limits.
    """

    kind = "attitude"  #: follows roll / pitch / airspeed targets (fwctl gym), not altitude / course

    gains: GymPIDGains = field(default_factory=GymPIDGains)
    name: str = "gym-pid"
    _s: _State = field(default_factory=_State, repr=False)

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return self.gains.dt

    def reset(self, t0: float = 0.0) -> None:
        """Zero the integrators."""
        self._s = _State()

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Command (elevator, aileron, rudder = 0 [rad], throttle [-]) for observation y and target ref."""
        g, s, dt = self.gains, self._s, self.gains.dt
        e_V = float(y[Obs.VA]) - float(ref[2])
        e_phi = float(y[Obs.PHI]) - float(ref[0])
        e_theta = float(y[Obs.THETA]) - float(ref[1])
        s.I_V += dt * e_V
        s.I_phi += dt * e_phi
        s.I_theta += dt * e_theta
        thr = _clip(-(g.k_p_V * e_V + g.k_i_V * s.I_V), g.throttle_min, g.throttle_max)
        da = _clip(-(g.k_p_phi * e_phi + g.k_i_phi * s.I_phi + g.k_d_phi * float(y[Obs.P])),
                   g.delta_a_min, g.delta_a_max)  # fmt: skip
        de = _clip(-(g.k_p_theta * e_theta + g.k_i_theta * s.I_theta + g.k_d_theta * float(y[Obs.Q])),
                   g.delta_e_min, g.delta_e_max)  # fmt: skip
        return np.array([de, da, 0.0, thr])

    def stats(self) -> dict[str, Any]:
        """No counters."""
        return {}
