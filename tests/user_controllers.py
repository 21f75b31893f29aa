"""A user's own controllers, as ``tests/user_controllers.py:Factory`` on the command line (not a test module).

* :class:`StateFeedback`: a discrete LQR regulator ``u = u* - K (x - x*)`` on the ten non-ignorable states,
  designed here with scipy alone (ZOH discretization by ``scipy.signal.cont2discrete``, gain from
  ``scipy.linalg.solve_discrete_are``), with its linear law for ``fwctl analyze`` (``linear_blocks``).
* :class:`NoLinearModel`: the same controller without ``linear_blocks`` (``fwctl analyze`` must refuse it).
* :func:`make_attitude_pid`: fwctl's own attitude PID for the gym, built through a user factory.
"""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.linalg
import scipy.signal

from fwctl.model.state import STATE_NAMES

#: The states the regulator feeds back (pn, pe are ignorable) and the actuator inputs, by the analysis' names.
STATES = ("pd", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
ACTUATORS = ("delta_e", "delta_a", "delta_r", "delta_t")


def regulator_design(lin, dt: float):
    """(Ad, Bd, K) of the discrete LQR on the ZOH discretization of ``lin`` restricted to :data:`STATES`."""
    keep = [STATE_NAMES.index(n) for n in STATES]
    A, B = np.asarray(lin.A)[np.ix_(keep, keep)], np.asarray(lin.B)[keep]
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(len(keep)), np.zeros((len(keep), 4))), dt, method="zoh")
    Q = np.diag([1.0, 0.1, 0.1, 0.1, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0])
    R = np.diag([100.0, 100.0, 100.0, 10.0])
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    return Ad, Bd, K


class NoLinearModel:
    """Holds the trim with state feedback; satisfies the Controller protocol but gives no linear model."""

    name = "state-feedback"

    def __init__(self, ac, tp, lin, dt: float = 0.02) -> None:
        self.dt = dt
        self.keep = [STATE_NAMES.index(n) for n in STATES]
        self.x0, self.u0 = np.asarray(tp.x, dtype=float)[self.keep], np.asarray(tp.u, dtype=float)
        self.lo, self.hi = ac.limits.u_min, ac.limits.u_max
        self.K = regulator_design(lin, dt)[2]

    def reset(self, t0: float = 0.0) -> None:
        pass

    def step(self, t, y, ref):
        dx = np.asarray(y, dtype=float)[self.keep] - self.x0
        dx[STATES.index("psi")] = math.remainder(dx[STATES.index("psi")], 2 * math.pi)
        return np.clip(self.u0 - self.K @ dx, self.lo, self.hi)

    def stats(self):
        return {}


class StateFeedback(NoLinearModel):
    """:class:`NoLinearModel` with its small-signal law: one static block ``du = -K dx``."""

    def linear_blocks(self, x_op):
        return control.ss(np.zeros((0, 0)), np.zeros((0, len(STATES))), np.zeros((4, 0)), -self.K, self.dt,
                          inputs=list(STATES), outputs=list(ACTUATORS), name="state_feedback")  # fmt: skip


def make_state_feedback(ac, tp, lin):
    return StateFeedback(ac, tp, lin)


def make_no_linear_model(ac, tp, lin):
    return NoLinearModel(ac, tp, lin)


def make_attitude_pid(ac, tp, lin):
    from fwctl.gym.controllers import AttitudePID

    return AttitudePID(ac, tp, dt=0.01)


def make_nothing(ac, tp, lin):
    return object()
