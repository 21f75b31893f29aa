"""Show the dynamic modes in the simulator: excite each in the nonlinear model beside the linear prediction.

Seed 002 (docs/seed-notes.md 4.12): the short period and phugoid are "induced by impulse on elevator"; roll, spiral and
dutch roll by "doublet on aileron or rudder". :func:`excite` applies such an input on top of the trim, simulates the
nonlinear model (RK4) and the linear model (exact zero-order-hold discretization) with the same inputs,
and returns both responses as deviations from the trim trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel
from fwctl.model.state import Ctrl, X

__all__ = ["Excitation", "ModeResponse", "EXCITATIONS", "excite", "input_signal"]


@dataclass(frozen=True, slots=True)
class Excitation:
    """An input pulse or doublet on one channel.

    Attributes
    ----------
    channel : int
        Input index (:class:`~fwctl.model.state.Ctrl`).
    amplitude : float
        Deflection [rad] (or throttle fraction).
    width : float
        Pulse width [s]; a doublet is +amplitude for ``width`` then -amplitude for ``width``.
    doublet : bool
        Doublet rather than a single pulse.
    duration : float
        Simulated time [s].
    """

    channel: int
    amplitude: float
    width: float
    doublet: bool
    duration: float


#: Default excitation per mode (small enough that the linear prediction holds).
EXCITATIONS: dict[str, Excitation] = {
    "short_period": Excitation(Ctrl.ELEVATOR, np.radians(2.0), 0.2, False, 5.0),
    "phugoid": Excitation(Ctrl.ELEVATOR, np.radians(2.0), 1.0, False, 25.0),
    "roll": Excitation(Ctrl.AILERON, np.radians(2.0), 0.5, True, 5.0),
    "dutch_roll": Excitation(Ctrl.RUDDER, np.radians(3.0), 0.5, True, 15.0),
    "spiral": Excitation(Ctrl.AILERON, np.radians(1.0), 1.0, True, 30.0),
}


@dataclass(frozen=True)
class ModeResponse:
    """Nonlinear response beside the linear prediction.

    Attributes
    ----------
    mode : str
        Mode name.
    t : ndarray, shape (n,)
        Time [s].
    du : ndarray, shape (n, 4)
        Input deviations from trim.
    dx_nonlinear, dx_linear : ndarray, shape (n, 12)
        State deviations from the trim trajectory (positions relative to the trim's steady motion).
    """

    mode: str
    t: NDArray[np.float64]
    du: NDArray[np.float64]
    dx_nonlinear: NDArray[np.float64]
    dx_linear: NDArray[np.float64]


def input_signal(exc: Excitation, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Input deviations (n, 4) of an excitation, starting at t = 0.5 s."""
    du = np.zeros((len(t), 4))
    t0 = 0.5
    on = (t >= t0) & (t < t0 + exc.width)
    du[on, exc.channel] = exc.amplitude
    if exc.doublet:
        du[(t >= t0 + exc.width) & (t < t0 + 2 * exc.width), exc.channel] = -exc.amplitude
    return du


def excite(model: Model, lin: LinearModel, mode: str, dt: float = 0.01, exc: Excitation | None = None) -> ModeResponse:
    """Excite a mode in the nonlinear model and in the linear model from the same trim.

    Parameters
    ----------
    model : Model
        Nonlinear model.
    lin : LinearModel
        Linearization at the trim to start from.
    mode : str
        One of :data:`EXCITATIONS`' keys.
    dt : float
        Step [s].
    exc : Excitation, optional
        Override the default excitation.
    """
    if mode not in EXCITATIONS and exc is None:
        raise ValueError(f"unknown mode {mode!r}; valid: {', '.join(EXCITATIONS)}")
    exc = exc or EXCITATIONS[mode]
    n = int(round(exc.duration / dt))
    t = np.arange(n + 1) * dt
    du = input_signal(exc, t)
    tp = lin.trim
    U = tp.u + du[:-1]
    Xn = model.simulate(tp.x, U, dt)
    X0 = model.simulate(tp.x, np.tile(tp.u, (n, 1)), dt)  # the unexcited trim trajectory
    dxn = Xn - X0
    dxn[:, X.PHI : X.PSI + 1] = (dxn[:, X.PHI : X.PSI + 1] + np.pi) % (2 * np.pi) - np.pi
    # exact ZOH discretization of the linear model
    nx, nu = lin.A.shape[0], lin.B.shape[1]
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx], M[:nx, nx:] = lin.A * dt, lin.B * dt
    E = scipy.linalg.expm(M)
    Ad, Bd = E[:nx, :nx], E[:nx, nx:]
    dxl = np.zeros((n + 1, nx))
    for k in range(n):
        dxl[k + 1] = Ad @ dxl[k] + Bd @ du[k]
    return ModeResponse(mode=mode, t=t, du=du, dx_nonlinear=dxn, dx_linear=dxl)
