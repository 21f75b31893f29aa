"""The small protocol every fwctl controller satisfies.

A controller is reset at a trim point, then stepped at its own fixed sample period ``dt`` by the
closed-loop harness. It sees the (true or estimated) observation vector in the
:class:`fwctl.model.state.Obs` layout (the 12 states followed by airspeed, alpha, beta and course) and a
reference vector in the :class:`Ref` layout, and returns the 4 inputs in the :class:`fwctl.model.state.Ctrl`
layout (absolute values, not deviations from trim).
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray


class Ref(IntEnum):
    """Index of each commanded quantity in the reference vector."""

    ALTITUDE = 0  #: commanded altitude h [m]
    COURSE = 1  #: commanded course chi [rad]
    AIRSPEED = 2  #: commanded true airspeed Va [m/s]
    SIDESLIP = 3  #: commanded sideslip beta [rad]


NREF = len(Ref)
REF_NAMES: tuple[str, ...] = ("altitude", "course", "airspeed", "sideslip")


@runtime_checkable
class Controller(Protocol):
    """Protocol shared by PID, LQR and MPC controllers.

    Attributes
    ----------
    dt : float
        Sample period [s].
    name : str
        Short name used in reports (``"pid"``, ``"lqr"``, ``"mpc"``...).
    """

    dt: float
    name: str

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators, filters and warm starts; the next step starts from trim."""

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the inputs, shape (NU,), for observation ``y`` (NOBS,) and reference ``ref`` (NREF,) at t [s]."""

    def stats(self) -> dict[str, Any]:
        """Controller-specific counters for the metrics (e.g. MPC fallbacks); may be empty."""


@runtime_checkable
class BufferedController(Controller, Protocol):
    """A :class:`Controller` that can also write its inputs into a buffer of the caller (no array per sample).

    The closed-loop harness calls :meth:`step_into` with its command buffer instead of :meth:`step` when a
    controller has it (runs on the true state, controller at the plant rate); fwctl's PID does.
    """

    def step_into(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64], out: NDArray[np.float64]) -> None:
        """As :meth:`Controller.step`, writing the inputs into ``out`` (a C-contiguous float64 array (NU,)).

        ``out`` holds the inputs after a normal return; its content is undefined after an exception.
        """


@runtime_checkable
class LinearizableController(Controller, Protocol):
    """A :class:`Controller` that also gives its small-signal law, so that ``fwctl analyze`` can close it.

    fwctl's PID, LQR and MPC have their linear models in :mod:`fwctl.design.analysis`; a user's controller
    (``module:Factory``) joins the linear analysis (margins, sensitivities, poles, the robustness section) by
    providing :meth:`linear_blocks`.
    """

    def linear_blocks(self, x_op: NDArray[np.float64]) -> Any:
        """The controller's linear law about the operating state ``x_op`` (12,) [SI units, rad].

        Returns
        -------
        control.StateSpace or tuple of control.StateSpace
            Discrete-time blocks with sample period :attr:`dt` [s] and named signals, all deviations from
            trim: inputs among the measured outputs (``pd, u, v, w, phi, theta, psi, p, q, r, va, alpha,
            beta, chi``), the references (``altitude_ref, course_ref, airspeed_ref, sideslip_ref``) and the
            outputs of the controller's other blocks; outputs among the actuator inputs (``delta_e,
            delta_a, delta_r, delta_t``; one not produced stays at trim) and signals read by its other blocks
            (cascade points, which the analysis can also break).
        """
