"""The servos and the computation delay as the linear designs (LQR, MPC) model them.

The harness flies the servos of an aircraft file's ``[actuators]`` section (:mod:`fwctl.model.actuators`:
second-order surfaces ``ddot(delta) = omega0^2 (delta_c - delta) - 2 zeta omega0 dot(delta)``, a first-order
throttle lag ``tau``) and, with ``compute_delay``, applies each command one controller sample late. The linear
designs put both into their design model (:func:`fwctl.design.linear_common.augment`): per selected input a
servo with the small-signal dynamics above (position and rate limits left out; with elevon mixing the effective
elevator and aileron follow the same second-order dynamics as each elevon, the mixing being linear), and one
sample of command memory per input when the loop applies the command late. The observation has no servo
position (:class:`fwctl.model.state.Obs`): the controllers predict these states from the commands they issued
(a model-based predictor in the law, the design model's own rows for them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.state import INPUT_NAMES, Ctrl

__all__ = ["ServoDynamics", "servo_dynamics"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ServoDynamics:
    """Linear servo dynamics of the surfaces and the throttle.

    Attributes
    ----------
    omega0 : float
        Natural frequency of each surface servo [rad/s]; ``inf``: the surface follows its command at once.
    zeta : float
        Damping ratio of each surface servo [-].
    throttle_tau : float
        Time constant of the throttle lag [s]; 0: none.
    """

    omega0: float
    zeta: float
    throttle_tau: float = 0.0

    def __post_init__(self) -> None:
        if not self.omega0 > 0.0:
            raise ValueError(f"ServoDynamics.omega0 must be > 0 rad/s (inf: no servo), got {self.omega0!r}")
        if not (self.zeta > 0.0 and np.isfinite(self.zeta)):
            raise ValueError(f"ServoDynamics.zeta must be a positive damping ratio, got {self.zeta!r}")
        if not (self.throttle_tau >= 0.0 and np.isfinite(self.throttle_tau)):
            raise ValueError(f"ServoDynamics.throttle_tau must be >= 0 s, got {self.throttle_tau!r}")

    def continuous(self, inputs: tuple[int, ...]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                                           tuple[str, ...]]:  # fmt: skip
        """The servos of the selected inputs as one continuous system ``xs' = As xs + Bs c``, ``u = Cs xs + Ds c``.

        Parameters
        ----------
        inputs : tuple of int
            Ctrl indices of the inputs (commands ``c`` and positions ``u`` in this order).

        Returns
        -------
        As, Bs, Cs, Ds : ndarray
            Shapes (ns, ns), (ns, nu), (nu, ns), (nu, nu); a surface has the states (position [rad], rate divided
            by omega0 [rad]), a lagged throttle its position [-]; an input without dynamics passes through ``Ds``.
        names : tuple of str
            State names, ``servo_<input>`` and ``servo_rate_<input>``.
        """
        blocks: list[tuple[int, FloatArray, FloatArray, tuple[str, ...]]] = []
        for j, i in enumerate(inputs):
            name = INPUT_NAMES[i]
            if i == int(Ctrl.THROTTLE):
                if self.throttle_tau > 0.0:
                    t = self.throttle_tau
                    blocks.append((j, np.array([[-1.0 / t]]), np.array([[1.0 / t]]), (f"servo_{name}",)))
            elif np.isfinite(self.omega0):
                w, z = self.omega0, self.zeta
                # states (position, rate / omega0): balanced entries (omega0, not omega0^2) for the QP solvers
                blocks.append((j, np.array([[0.0, w], [-w, -2.0 * z * w]]), np.array([[0.0], [w]]),
                               (f"servo_{name}", f"servo_rate_{name}")))  # fmt: skip
        nu = len(inputs)
        ns = sum(b[1].shape[0] for b in blocks)
        As, Bs, Cs, Ds = np.zeros((ns, ns)), np.zeros((ns, nu)), np.zeros((nu, ns)), np.eye(nu)
        names: list[str] = []
        k = 0
        for j, a, b, nm in blocks:
            n = a.shape[0]
            As[k : k + n, k : k + n] = a
            Bs[k : k + n, j] = b[:, 0]
            Cs[j, k] = 1.0
            Ds[j, j] = 0.0
            names += nm
            k += n
        return As, Bs, Cs, Ds, tuple(names)


def servo_dynamics(ac: Any) -> ServoDynamics | None:
    """The servos of an aircraft file's ``[actuators]`` section, or None when its actuators have no states of their
    own (the rate-limited default: the design models no servo)."""
    from fwctl.model.actuators import actuator_spec, has_actuator_states

    if ac is None or not has_actuator_states(ac):
        return None
    a = actuator_spec(ac)
    return ServoDynamics(omega0=float(a.omega0), zeta=float(a.zeta), throttle_tau=float(a.throttle_tau))
