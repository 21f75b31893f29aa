"""Build any of the toolkit's controllers for an aircraft at a trim, by name.

``pid`` (successive loop closure on the seed 002 transfer functions, 100 Hz), ``lqr`` (discrete LQR with
integral action, 50 Hz), ``mpc`` (linear MPC on OSQP, full coupled model, 20 Hz), ``mpc-cvxpy`` (the same
problem in cvxpy), ``nmpc`` (nonlinear MPC on the 6-DOF model by real-time iteration on OSQP, 20 Hz, N = 20)
and ``nmpc-ipopt`` (the same nonlinear problem solved to convergence by IPOPT each sample).
"""

from __future__ import annotations

import math
from typing import Any

from fwctl.design.protocol import Controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel, linearize
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimPoint

__all__ = ["CONTROLLERS", "DEFAULT_DT", "DEFAULT_N", "make_controller", "actuator_limits", "nmpc_settings"]

CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc", "mpc-cvxpy", "nmpc", "nmpc-ipopt")

#: Default sample periods [s].
DEFAULT_DT = {"pid": 0.01, "lqr": 0.02, "mpc": 0.05, "mpc-cvxpy": 0.05, "nmpc": 0.05, "nmpc-ipopt": 0.05}

#: Default horizons [samples] of the predictive controllers.
DEFAULT_N = {"mpc": 30, "mpc-cvxpy": 30, "nmpc": 20, "nmpc-ipopt": 20}


def actuator_limits(ac: Aircraft) -> Any:
    """The aircraft file's actuator limits as the linear controllers' ``ActuatorLimits``."""
    from fwctl.design.linear_common import ActuatorLimits

    lim = ac.limits
    return ActuatorLimits(tuple(lim.u_min.tolist()), tuple(lim.u_max.tolist()), tuple(lim.rate_max.tolist()))


def _mpc_settings(ac: Aircraft, lin: LinearModel, dt: float, N: int, model: str) -> Any:
    from fwctl.design.linear_common import BrysonWeights
    from fwctl.design.mpc import MPCSettings, SoftConstraints

    soft = SoftConstraints(phi_max=ac.limits.phi_max, alpha_max=min(ac.aero.alpha_max, math.radians(14.0)))
    return MPCSettings(model=model, N=N, dt=dt, weights=BrysonWeights.for_airspeed(lin.trim.Va),
                       limits=actuator_limits(ac), soft=soft)  # fmt: skip


def nmpc_settings(ac: Aircraft, lin: LinearModel, dt: float, N: int) -> Any:
    """The NMPC's settings: weights, limits, soft envelope and error clip of the linear MPC's settings."""
    from fwctl.design.nmpc_problem import NMPCSettings

    ms = _mpc_settings(ac, lin, dt, N, "full")
    return NMPCSettings(N=N, dt=dt, weights=ms.weights, limits=ms.limits, soft=ms.soft,
                        error_limits=ms.error_limits, osqp=ms.osqp)  # fmt: skip


def make_controller(
    name: str,
    ac: Aircraft,
    tp: TrimPoint,
    *,
    model: Model | None = None,
    lin: LinearModel | None = None,
    dt: float | None = None,
    N: int | None = None,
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
    N : int, optional
        Horizon of the predictive controllers; default per controller (:data:`DEFAULT_N`).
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
        return LQRController(design_lqr(lin, dt=dt, weights=w, limits=actuator_limits(ac)))
    N = DEFAULT_N[name] if N is None else N
    if name in ("nmpc", "nmpc-ipopt"):
        if mpc_model != "full":
            raise ValueError(f"{name} predicts with the full model; mpc_model must be 'full', got {mpc_model!r}")
        nst = nmpc_settings(ac, lin, dt, N)
        if name == "nmpc":
            from fwctl.design.nmpc import NMPCController

            return NMPCController(model or Model(ac), lin, tp, nst)
        from fwctl.design.nmpc_ipopt import IpoptNMPCController

        return IpoptNMPCController(model or Model(ac), lin, tp, nst)
    settings = _mpc_settings(ac, lin, dt, N, mpc_model)
    if name == "mpc":
        from fwctl.design.mpc import MPCController

        return MPCController(lin, settings)
    from fwctl.design.mpc_cvxpy import CvxpyMPCController

    return CvxpyMPCController(lin, settings)
