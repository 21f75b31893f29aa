"""The protocol every fwctl state estimator satisfies, and the truth record the harness may pass it.

An estimator is reset at the initial (trim) state, then stepped once per IMU period by the closed-loop
harness with that instant's :class:`~fwctl.estimation.sensors.Measurement` and the inputs applied over the
step that just ended. It returns the observation vector a controller consumes, in the
:class:`fwctl.model.state.Obs` layout (12 states, then airspeed, alpha, beta and course).

Timing contract: at ``t_k`` the harness has advanced the plant from ``t_{k-1}`` to ``t_k`` with inputs
``u_{k-1}``, sampled the sensors at ``t_k`` (with ``xdot`` evaluated at ``x(t_k)`` and ``u_{k-1}``, since
``u_k`` is not known yet), and calls ``step(t_k, meas_k, u_{k-1})``. The first call may be at ``t0``
itself, in which case the estimator only updates with the measurement.

Truth. Only the :class:`~fwctl.estimation.truth.TruthEstimator` needs the true state and wind; every
estimator accepts them through the keyword-only ``truth`` argument of :meth:`Estimator.step` and reports
whether it reads them in :attr:`Estimator.uses_truth`, so a harness can always pass
``truth=Truth(x, wind)`` (cheap: two references) and a real estimator provably ignores it.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from fwctl.estimation.sensors import Measurement

__all__ = ["Estimator", "Truth"]


class Truth(NamedTuple):
    """True state and wind at one instant (for the truth estimator and for error metrics).

    Attributes
    ----------
    x : ndarray, shape (12,)
        True state in the X layout.
    wind : ndarray, shape (6,)
        True wind in the Wind layout (steady NED and body gusts) [m/s].
    """

    x: NDArray[np.float64]
    wind: NDArray[np.float64]


@runtime_checkable
class Estimator(Protocol):
    """Protocol shared by the EKFs and the truth pass-through.

    Attributes
    ----------
    name : str
        Short name used in reports (``"ekf"``, ``"ekf-filterpy"``, ``"truth"``).
    dt : float
        Propagation period [s] (the IMU period).
    uses_truth : bool
        Whether :meth:`step` reads its ``truth`` argument.
    """

    name: str
    dt: float
    uses_truth: bool

    def reset(self, x0: NDArray[np.float64], u0: NDArray[np.float64], t0: float = 0.0) -> None:
        """Initialise at state ``x0`` (12,) with inputs ``u0`` (4,) at time ``t0`` [s], with the initial covariance."""

    def step(
        self, t: float, meas: Measurement, u: NDArray[np.float64], *, truth: Truth | None = None
    ) -> NDArray[np.float64]:
        """Propagate to ``t`` [s] with inputs ``u`` (4,), update with ``meas``; return the Obs estimate (16,)."""

    def nees(self, x_true: NDArray[np.float64], wind_true: NDArray[np.float64]) -> float:
        """Normalized estimation error squared of the estimator's own state (angles wrapped)."""

    def errors(self, x_true: NDArray[np.float64], wind_true: NDArray[np.float64]) -> dict[str, float]:
        """Estimate minus truth for phi, theta, psi, chi [rad], pn, pe, h [m] and Va [m/s] (angles wrapped)."""

    def stats(self) -> dict[str, Any]:
        """Estimator-specific counters (updates, mean NIS...); may be empty."""
