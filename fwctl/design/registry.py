"""Build any of the toolkit's controllers for an aircraft at a trim, by name.

Every controller gets the same authority: the aircraft's :func:`~fwctl.design.envelope.envelope`
(re-exported here), i.e. the bank limit, the alpha band and the actuator limits of its file.

``pid`` (successive loop closure on the seed 002 transfer functions, 100 Hz), ``lqr`` (discrete LQR with
integral action, 50 Hz), ``mpc`` (linear MPC on OSQP, full coupled model, 20 Hz) and ``mpc-cvxpy`` (the same
problem in cvxpy).
"""

from __future__ import annotations

from typing import Any

from fwctl.design.envelope import envelope
from fwctl.design.protocol import Controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel, linearize
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimPoint

__all__ = ["CONTROLLERS", "DEFAULT_DT", "make_controller", "actuator_limits", "mpc_settings", "envelope"]

CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc", "mpc-cvxpy")

#: Default sample periods [s].
DEFAULT_DT = {"pid": 0.01, "lqr": 0.02, "mpc": 0.05, "mpc-cvxpy": 0.05}


def actuator_limits(ac: Aircraft) -> Any:
    """The aircraft file's actuator limits as the linear controllers' ``ActuatorLimits`` (the envelope's)."""
    return envelope(ac).actuators


def mpc_settings(ac: Aircraft, lin: LinearModel, dt: float, N: int, model: str) -> Any:
    """The ``MPCSettings`` that ``make_controller("mpc", ...)`` uses for ``ac`` linearized as ``lin``.

    Parameters
    ----------
    ac : Aircraft
        Aircraft: its envelope (actuator limits, bank limit phi_max [rad], alpha band [rad]).
    lin : LinearModel
        Linearization (its trim airspeed [m/s] scales the Bryson weights).
    dt : float
        Sample period [s].
    N : int
        Horizon [samples].
    model : {"full", "lon", "lat"}
        Prediction model.
    """
    from fwctl.design.linear_common import BrysonWeights
    from fwctl.design.mpc import MPCSettings

    return MPCSettings.from_envelope(envelope(ac), BrysonWeights.for_airspeed(lin.trim.Va), model=model, N=N, dt=dt)


def make_controller(
    name: str,
    ac: Aircraft,
    tp: TrimPoint,
    *,
    model: Model | None = None,
    lin: LinearModel | None = None,
    dt: float | None = None,
    N: int = 30,
    mpc_model: str = "full",
) -> Controller:
    """A controller designed for ``ac`` at trim ``tp``.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    ac : Aircraft
        Aircraft.
    tp : TrimPoint
        Design trim (the linear controllers regulate deviations from it).
    model, lin : optional
        A model / linearization to reuse.
    dt : float, optional
        Sample period [s]; default per controller (:data:`DEFAULT_DT`).
    N : int
        MPC horizon.
    mpc_model : str
        MPC prediction model: ``"full"``, ``"lon"`` or ``"lat"``.

    Raises
    ------
    ValueError
        Unknown controller name (the message lists the valid names).
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    dt = DEFAULT_DT[name] if dt is None else dt
    if name == "pid":
        from fwctl.design.pid import PIDController, design_pid

        return PIDController(ac, tp, design_pid(ac, tp), dt=dt)
    if lin is None:
        lin = linearize(model or Model(ac), tp)
    if name == "lqr":
        from fwctl.design.linear_common import BrysonWeights
        from fwctl.design.lqr import LQRController, design_lqr

        w = BrysonWeights.for_airspeed(tp.Va)
        return LQRController(design_lqr(lin, dt=dt, weights=w, envelope=envelope(ac)))
    settings = mpc_settings(ac, lin, dt, N, mpc_model)
    if name == "mpc":
        from fwctl.design.mpc import MPCController

        return MPCController(lin, settings)
    from fwctl.design.mpc_cvxpy import CvxpyMPCController

    return CvxpyMPCController(lin, settings)
