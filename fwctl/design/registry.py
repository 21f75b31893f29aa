"""Build any of the toolkit's controllers for an aircraft at a trim, by name.

``pid`` (successive loop closure on the seed 002 transfer functions, 100 Hz), ``lqr`` (discrete LQR with
integral action, 50 Hz), ``mpc`` (linear MPC on OSQP, full coupled model, 20 Hz) and ``mpc-cvxpy`` (the same
problem in cvxpy).

In a steady wind the linear controllers (LQR, MPC) are designed on :func:`design_model`: the still-air
Jacobians of the trim's air-relative equilibrium, about the trim's own operating point. The wind is a
disturbance for the design (offset-free tracking removes it), the gains do not depend on the heading,
and a run that starts at the trim starts with zero deviations, i.e. in equilibrium.
"""

from __future__ import annotations

import math
from typing import Any

from fwctl.design.plugin import is_factory_spec, make_user_controller
from fwctl.design.protocol import Controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel, linearize
from fwctl.model.params import Aircraft
from fwctl.model.trim import TrimPoint

__all__ = ["CONTROLLERS", "DEFAULT_DT", "design_model", "make_controller", "actuator_limits", "mpc_settings"]

CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc", "mpc-cvxpy")

#: Default sample periods [s].
DEFAULT_DT = {"pid": 0.01, "lqr": 0.02, "mpc": 0.05, "mpc-cvxpy": 0.05}


def design_model(model: Model, tp: TrimPoint) -> LinearModel:
    """The linear model the LQR and MPC are designed on for a trim ``tp`` (in still air: ``linearize``).

    For a trim in a steady wind: the Jacobians of the same air-relative equilibrium in still air (same
    airspeed, air-relative flight-path angle, radius, altitude, sideslip) with the operating point
    (``x0``, ``u0``, the state part of ``y0``) and ``trim`` of ``tp`` itself. The true Jacobian in the wind
    (:func:`~fwctl.model.linearize.linearize` of ``tp``) couples the heading to the body velocities through
    the rotating body-axis wind, which holds near the trim heading only: an LQR designed on it after a 90 deg
    turn in a 5 m/s crosswind kept a 13 deg course error; the still-air Jacobians are heading-invariant.

    Parameters
    ----------
    model : Model
        The aircraft model.
    tp : TrimPoint
        The design trim (any wind).

    Returns
    -------
    LinearModel
    """
    import dataclasses

    import numpy as np

    if not np.any(tp.wind):
        return linearize(model, tp)
    from fwctl.model.trim import trim

    still = linearize(model, trim(model, tp.Va, tp.gamma, tp.R, tp.altitude, tp.beta))
    y0 = still.y0.copy()
    y0[: tp.x.size] = tp.x
    return dataclasses.replace(still, x0=tp.x.copy(), u0=tp.u.copy(), y0=y0, trim=tp)


def actuator_limits(ac: Aircraft) -> Any:
    """The aircraft file's actuator limits as the linear controllers' ``ActuatorLimits``."""
    from fwctl.design.linear_common import ActuatorLimits

    lim = ac.limits
    return ActuatorLimits(tuple(lim.u_min.tolist()), tuple(lim.u_max.tolist()), tuple(lim.rate_max.tolist()))


def mpc_settings(ac: Aircraft, lin: LinearModel, dt: float, N: int, model: str) -> Any:
    """The ``MPCSettings`` that ``make_controller("mpc", ...)`` uses for ``ac`` linearized as ``lin``.

    Parameters
    ----------
    ac : Aircraft
        Aircraft (actuator limits, bank limit phi_max [rad], stall angle alpha_max [rad]).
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
    from fwctl.design.mpc import MPCSettings, SoftConstraints

    soft = SoftConstraints(phi_max=ac.limits.phi_max, alpha_max=min(ac.aero.alpha_max, math.radians(14.0)))
    return MPCSettings(model=model, N=N, dt=dt, weights=BrysonWeights.for_airspeed(lin.trim.Va),
                       limits=actuator_limits(ac), soft=soft)  # fmt: skip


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
    airspeed_filter: Any = None,
) -> Controller:
    """A controller designed for ``ac`` at trim ``tp``.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`, or a user's factory as ``module:Factory`` / ``path/to/file.py:Factory``
        (:mod:`fwctl.design.plugin`; it gets the aircraft, the trim and the linearization).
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
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed feedback filter of PID, LQR and MPC (:mod:`fwctl.design.airspeed_filter`); default its
        default settings, ``AirspeedFilterSettings(omega=math.inf)`` feeds the raw airspeed back.

    Raises
    ------
    ValueError
        Unknown controller name (the message lists the valid names); for a ``module:Factory`` name,
        :class:`~fwctl.design.plugin.ControllerSpecError` (a ValueError) when it cannot be imported or built or
        does not satisfy the protocol.
    """
    if is_factory_spec(name):
        return make_user_controller(name, ac, tp, lin if lin is not None else design_model(model or Model(ac), tp))
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    dt = DEFAULT_DT[name] if dt is None else dt
    if name == "pid":
        from fwctl.design.pid import PIDController, design_pid

        return PIDController(ac, tp, design_pid(ac, tp), dt=dt, airspeed_filter=airspeed_filter)
    if lin is None:
        lin = design_model(model or Model(ac), tp)
    if name == "lqr":
        from fwctl.design.linear_common import BrysonWeights
        from fwctl.design.lqr import LQRController, design_lqr

        w = BrysonWeights.for_airspeed(tp.Va)
        return LQRController(design_lqr(lin, dt=dt, weights=w, limits=actuator_limits(ac)),
                             airspeed_filter=airspeed_filter)
    settings = mpc_settings(ac, lin, dt, N, mpc_model)
    if name == "mpc":
        from fwctl.design.mpc import MPCController

        return MPCController(lin, settings, airspeed_filter=airspeed_filter)
    from fwctl.design.mpc_cvxpy import CvxpyMPCController

    return CvxpyMPCController(lin, settings, airspeed_filter=airspeed_filter)
