"""Build any of the toolkit's controllers for an aircraft at a trim, by name.

Every controller gets the same authority: the aircraft's :func:`~fwctl.design.envelope.envelope`
(of :mod:`fwctl.design.envelope`), i.e. the bank limit, the alpha band and the actuator limits of its file.

``pid`` (successive loop closure, docs/seed-notes.md section 5; 100 Hz), ``lqr`` (discrete LQR with
integral action, 50 Hz), ``mpc`` (linear MPC on OSQP, full coupled model, 20 Hz), ``mpc-cvxpy`` (the same
problem in cvxpy), ``nmpc`` (nonlinear MPC on the 6-DOF model by real-time iteration on OSQP, 20 Hz, N = 20)
and ``nmpc-ipopt`` (the same nonlinear problem solved to convergence by IPOPT each sample).

In a steady wind the linear controllers (LQR, MPC) are designed on :func:`design_model`: the still-air
Jacobians of the trim's air-relative equilibrium, about the trim's attitude, heading and air-relative
velocity, and they feed back the velocity relative to the filtered air mass
(:mod:`fwctl.design.airspeed_filter`). The wind is then no state deviation on any heading, the gains do not
depend on the heading, and a run that starts at the trim starts in equilibrium.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from fwctl.design.envelope import envelope
from fwctl.design.plugin import is_factory_spec, make_user_controller
from fwctl.design.protocol import Controller
from fwctl.design.schedule import schedule_grid
from fwctl.model.dynamics import Model
from fwctl.model.linearize import LinearModel, linearize
from fwctl.model.params import Aircraft
from fwctl.model.state import X
from fwctl.model.trim import TrimPoint

__all__ = ["CONTROLLERS", "DEFAULT_DT", "DEFAULT_N", "SCHEDULED", "design_model", "grid_trim", "make_controller",
           "actuator_limits", "linear_weights", "mpc_settings", "nmpc_settings"]

CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc", "mpc-cvxpy", "nmpc", "nmpc-ipopt")

#: The controllers with a scheduled design (``make_controller(..., scheduled=True)``, ``--scheduled``).
SCHEDULED: tuple[str, ...] = ("pid", "lqr", "mpc")

#: Default sample periods [s].
DEFAULT_DT = {"pid": 0.01, "lqr": 0.02, "mpc": 0.05, "mpc-cvxpy": 0.05, "nmpc": 0.05, "nmpc-ipopt": 0.05}

#: Default horizons [samples] of the predictive controllers.
DEFAULT_N = {"mpc": 30, "mpc-cvxpy": 30, "nmpc": 20, "nmpc-ipopt": 20}


def design_model(model: Model, tp: TrimPoint) -> LinearModel:
    """The linear model the LQR and MPC are designed on for a trim ``tp`` (in still air: ``linearize``).

    For a trim in a steady wind: the Jacobians of the same air-relative equilibrium in still air (same
    airspeed, air-relative flight-path angle, radius, altitude, sideslip) about the operating point of
    ``tp`` (attitude, heading, altitude, ``u0``, ``trim``) with its air-relative body velocity: the LQR and
    MPC feed back the velocity relative to the (filtered) air mass, :mod:`fwctl.design.airspeed_filter`.
    The true Jacobian in the wind (:func:`~fwctl.model.linearize.linearize` of ``tp``) couples the heading
    to the ground-relative body velocities through the rotating body-axis wind, which holds near the trim
    heading only: an LQR designed on it kept a 13 deg course error after a 90 deg turn in a 5 m/s
    crosswind; the still-air Jacobians are heading-invariant.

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
    import numpy as np

    if not np.any(tp.wind):
        return linearize(model, tp)
    from fwctl.model.trim import sideslip_request, trim

    still = linearize(model, trim(model, tp.Va, tp.gamma, tp.R, tp.altitude, sideslip_request(model, tp)))
    x0 = tp.x.copy()
    x0[X.U: X.W + 1] = still.x0[X.U: X.W + 1]  # air-relative body velocity (what the controllers feed back)
    y0 = still.y0.copy()
    y0[: x0.size] = x0
    return dataclasses.replace(still, x0=x0, u0=tp.u.copy(), y0=y0, trim=tp)


def actuator_limits(ac: Aircraft) -> Any:
    """The aircraft file's actuator limits as the linear controllers' ``ActuatorLimits`` (the envelope's)."""
    return envelope(ac).actuators


def linear_weights(ac: Aircraft, controller: str, va: float) -> Any:
    """The ``BrysonWeights`` of the LQR or MPC of ``ac`` designed at airspeed ``va`` [m/s]:
    ``BrysonWeights.for_airspeed(va)`` with the fields the aircraft file's ``[design.<controller>]`` sets (maximum
    deviations, SI units and rad); ``course_separation`` of ``[design.lqr]`` is the LQR's own, not a weight.

    Parameters
    ----------
    ac : Aircraft
        Aircraft (its ``design`` choices).
    controller : {"lqr", "mpc"}
        Whose choices (the NMPC shares the MPC's).
    va : float
        Design airspeed [m/s].

    Raises
    ------
    AircraftFileError
        Naming the file and the ``design.<controller>.<field>`` that is no ``BrysonWeights`` field (nor the LQR's
        ``course_separation``) or has a bad value.
    """
    from fwctl.design.linear_settings import BrysonWeights
    from fwctl.model.errors import AircraftFileError

    table = ac.design.for_controller(controller)
    own = {"course_separation"} if controller == "lqr" else set()
    kw = {k: v for k, v in table.items() if k not in own}
    valid = {f.name for f in dataclasses.fields(BrysonWeights)}
    for k, v in kw.items():
        if k not in valid:
            extra = " and course_separation" if controller == "lqr" else ""
            raise AircraftFileError(ac.source, f"design.{controller}.{k}",
                                    f"unknown key (valid keys: {', '.join(sorted(valid))}{extra})")  # fmt: skip
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise AircraftFileError(ac.source, f"design.{controller}.{k}", f"must be a number, got {v!r}")
    kw = {k: float(v) for k, v in kw.items()}  # a TOML integer (delta_a = 1) is a number too
    try:
        return BrysonWeights.for_airspeed(float(va), **kw)
    except ValueError as exc:
        field = next((k for k in kw if f"BrysonWeights.{k} " in str(exc)), next(iter(kw), ""))
        raise AircraftFileError(ac.source, f"design.{controller}.{field}", str(exc)) from None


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
    from fwctl.design.linear_settings import ErrorLimits
    from fwctl.design.mpc import MPCSettings, OSQPSettings
    from fwctl.design.servo_model import servo_dynamics

    env = envelope(ac)
    weights = linear_weights(ac, "mpc", lin.trim.Va)
    # the course-error clip is half the bank limit, so that a large course step asks for about the full bank:
    # Aerosonde (45 deg) 22.5 deg: peak bank 40.7 deg in the course step, settling 9.4 s, overshoot 2.9 %
    # (with the former 15 deg: 26.9 deg, 11.9 s, 2.2 %); Cessna (30 deg) 15 deg as before (it reached 30.0 deg)
    servo = servo_dynamics(ac)
    # with servo states the first move acts on the cost only through the servo: OSQP's ADMM at eps 1e-3 left the
    # first moves 1.7e-2 rad (median) off the exact ones on the recorded Cessna QPs (tests/test_mpc_qp_backends.py),
    # at 1e-4 4e-4 rad; the tolerance of OSQP only (the default DAQP backend solves to its primal tolerance)
    osqp = OSQPSettings(eps_abs=1e-4, eps_rel=1e-4) if servo is not None else OSQPSettings()
    return MPCSettings.from_envelope(env, weights, model=model, N=N, dt=dt, servo=servo, osqp=osqp,
                                     error_limits=ErrorLimits(course=env.phi_max / 2.0))  # fmt: skip


def nmpc_settings(ac: Aircraft, lin: LinearModel, dt: float, N: int) -> Any:
    """The NMPC's settings: the weights, limits, error clip and soft envelope of :func:`mpc_settings` (the bank
    bound without the linear MPC's back-off: the nonlinear prediction needs none).

    Parameters
    ----------
    ac : Aircraft
        Aircraft.
    lin : LinearModel
        Linearization at the design trim.
    dt : float
        Sample period [s].
    N : int
        Horizon [samples].
    """
    from fwctl.design.mpc import OSQPSettings, SoftConstraints
    from fwctl.design.nmpc_problem import NMPCSettings

    ms = mpc_settings(ac, lin, dt, N, "full")
    soft = SoftConstraints.from_envelope(envelope(ac), phi_backoff=0.0)  # the nonlinear prediction needs no back-off
    # OSQP re-runs its Ruiz equilibration at every matrix update (every sample of the RTI, never in the linear MPC): 2
    # iterations instead of 10 took the update of the NMPC's QP (N = 20) from 0.32 to ~0.18 ms with the same closed
    # loops (regularization 0.3 then; Cessna course / airspeed step: altitude RMS 0.178 / 0.103 m vs 0.179 / 0.103 m, QP
    # iterations p90 9); 1 iteration lengthened the tail (max 51 / 138 vs 18 / 66).
    # Measured on 240 recorded QPs of the Cessna climbing turn (first moves against a 1e-8 solve): median 60 / p90 327
    # iterations, first-move error median 9.6e-4, max 3.6e-2. rho adapted at a 2x (not 5x) mismatch every 10
    # iterations: 45 / 207; no equilibration (scaling 0): 12 / 102 (C step 2.5 -> 0.8 ms) -- but the first made that
    # test's Cessna airspeed-step runs fall back (4 steps), the second swing between two plans again
    # (tests/test_nmpc.py::test_regularization_stops_the_period_two_iteration), so neither is the default.
    # 1 iteration re-measured at regularization 1.5 (closed loops of every standard scenario, 25 s, seed 5; QP
    # iterations median / p90, scaling 2 -> 1): Cessna climbing turn 42 / 252 -> 9 / 84, course step 60 / 222 -> 9 / 75,
    # the rest 3-6 either way, no fallback; the exported C step on the Cessna 1.9-2.1 -> 0.68-0.70 ms (load 9). Not the
    # default, for two reasons: the period-two swing comes back (8.9 m/s; raising the regularization to 2.0 stops it),
    # and then the Cessna's course step and climbing turn amplify round-off (1e-14 relative on the observations ->
    # 0.07-0.23 rad in the commands after 6-11 s with 1 iteration at regularization 1.75, 2 or 3, 0.01-0.12 even with 2
    # iterations at 2.0; < 4e-4 with these settings), so the exported C twin parts from the Python one
    # (tests/test_export_nmpc.py: 0.24 rad). With the QPs solved to eps 1e-5 the same perturbation stays at 4e-4 /
    # 1.3e-3 (regularization 1.5 / 2.0; Cessna course step) -- the amplification is the inexact QPs' (their iteration
    # counts jump with round-off) more than the plant's -- but OSQP then takes 500-630 iterations at the median.
    # See fwctl.export.nmpc for where the C step goes.
    # First moves of these settings against a 1e-9 (polished) solve of the same QPs, closed loop (climbing turn, 25 s,
    # seed 5) [rad, -]: Cessna median 1.7e-3, p90 3.3e-3, p99 2.0e-2, max 3.6e-2; Aerosonde median 5.9e-7, p99
    # 1.1e-3, max 1.4e-3.
    osqp = dataclasses.replace(OSQPSettings(), scaling=2)  # the default tolerance (the linear MPC's may be tighter)
    return NMPCSettings(N=N, dt=dt, weights=ms.weights, limits=ms.limits, soft=soft, osqp=osqp,
                        error_limits=ms.error_limits)


def grid_trim(ac: Aircraft, model: Model, va: float, altitude: float) -> TrimPoint:
    """The straight-and-level still-air trim of a design-grid point (airspeed ``va`` [m/s], ``altitude`` [m]).

    Raises
    ------
    AircraftFileError
        Naming the file and ``design.schedule.va`` when the trim there is infeasible.
    """
    from fwctl.model.errors import AircraftFileError
    from fwctl.model.trim import TrimError, trim

    try:
        return trim(model, float(va), altitude=float(altitude))
    except TrimError as exc:
        raise AircraftFileError(ac.source, "design.schedule.va", f"no feasible trim at the grid point va = {va:g} m/s, "
                                f"altitude = {altitude:g} m: {exc}") from None  # fmt: skip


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
    airspeed_filter: Any = None,
    delay_compensation: bool = False,
    scheduled: bool = False,
    longitudinal: str = "default",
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
    N : int, optional
        Horizon of the predictive controllers; default per controller (:data:`DEFAULT_N`).
    mpc_model : str
        MPC prediction model: ``"full"``, ``"lon"`` or ``"lat"``.
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed feedback filter of PID, LQR, MPC and NMPC (:mod:`fwctl.design.airspeed_filter`); default its
        default settings, ``AirspeedFilterSettings(omega=math.inf)`` feeds the raw airspeed back.
    delay_compensation : bool
        For a loop that applies each command one sample late: the predictive controllers (MPC, NMPC) predict
        from the state one sample ahead under the command already issued (``delay_compensation`` of
        ``MPCSettings`` / ``NMPCSettings``), the LQR is designed on the model with that delay (``delay`` of
        :func:`fwctl.design.lqr.design_lqr`); the PID ignores it.
    scheduled : bool
        The scheduled design (:data:`SCHEDULED`): the PID designed at every point of the aircraft file's
        ``[design.schedule]`` grid to ``fwctl analyze``'s requirements and interpolated (a gain table,
        :mod:`fwctl.design.schedule_pid`; with ``pid = "scaling"`` there: the cruise design with its inner loops
        scaled by the airspeed, :func:`fwctl.design.pid_law.airspeed_scaling`), the LQR designed at every point of
        that grid (:func:`fwctl.design.schedule.schedule_grid`) and interpolated
        (:mod:`fwctl.design.schedule_lqr`), its frozen design at ``tp`` as its :attr:`gains`; the MPC designed at
        every grid point, the nearest point's flown and switched bumplessly (:mod:`fwctl.design.schedule_mpc`).
    longitudinal : {"default", "attitude"}
        ``"attitude"``: the attitude-command design that TECS flies (:mod:`fwctl.design.tecs`): the LQR with its
        pitch-tracking longitudinal block (``design_lqr(..., longitudinal="attitude")``), the MPC on the attitude
        prediction model (``mpc_model="attitude"``), the PID as designed (its attitude mode is ``step_attitude``).
        Not for the NMPC, a user's factory or a scheduled design.

    Raises
    ------
    ValueError
        Unknown controller name (the message lists the valid names), ``scheduled`` for a controller without a
        scheduled design; for a ``module:Factory`` name,
        :class:`~fwctl.design.plugin.ControllerSpecError` (a ValueError) when it cannot be imported or built or
        does not satisfy the protocol.
    """
    if scheduled and name not in SCHEDULED:
        raise ValueError(f"controller {name!r} has no scheduled design (--scheduled); scheduled: "
                         f"{', '.join(SCHEDULED)}")  # fmt: skip
    if longitudinal not in ("default", "attitude"):
        raise ValueError(f"unknown longitudinal design {longitudinal!r}; valid: default, attitude")
    attitude = longitudinal == "attitude"
    if attitude and (scheduled or name not in ("pid", "lqr", "mpc")):
        raise ValueError(f"controller {name!r}{' (scheduled)' if scheduled else ''} has no attitude-command design "
                         "(TECS flies pid, lqr and mpc)")  # fmt: skip
    if attitude and name == "mpc":
        mpc_model = "attitude"
    if is_factory_spec(name):
        return make_user_controller(name, ac, tp, lin if lin is not None else linearize(model or Model(ac), tp))
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    dt = DEFAULT_DT[name] if dt is None else dt
    if name == "pid":
        from fwctl.design.pid import PIDController
        from fwctl.design.pid_design import design_pid

        grid = schedule_grid(ac) if scheduled else None
        if grid is not None and grid.pid == "table":  # designed at every grid point, its constants interpolated
            from fwctl.design.pid_design import pid_design_for
            from fwctl.design.schedule_pid import ScheduledPIDController, design_table

            table = design_table(ac, model or Model(ac), grid, dt, pid_design_for(ac), grid_trim, airspeed_filter)
            return ScheduledPIDController(ac, tp, table, airspeed_filter=airspeed_filter)
        scaled = grid.pid_surfaces if grid is not None else ()
        return PIDController(ac, tp, design_pid(ac, tp, dt=dt), dt=dt, airspeed_filter=airspeed_filter,
                             scheduled=scheduled, scaled_surfaces=scaled)  # fmt: skip
    if lin is None:
        lin = design_model(model or Model(ac), tp)
    if name == "lqr":
        from fwctl.design.lqr import LQRController, design_lqr
        from fwctl.design.servo_model import servo_dynamics

        sep = float(ac.design.for_controller("lqr").get("course_separation", 6.0))

        def design_on(lin_p: LinearModel, va: float, changes: dict[str, float] | None = None) -> Any:
            w = dataclasses.replace(linear_weights(ac, "lqr", va), **(changes or {}))  # this aircraft's LQR on lin_p
            return design_lqr(lin_p, dt=dt, weights=w, envelope=envelope(ac), course_separation=sep,
                              servo=servo_dynamics(ac), delay=bool(delay_compensation), longitudinal=longitudinal)

        if scheduled:
            from fwctl.design.schedule_lqr import ScheduledLQRController, design_scheduled_lqr

            m = model or Model(ac)
            lins: dict[tuple[float, float], LinearModel] = {}

            def lin_at(v: float, h: float) -> LinearModel:
                if (v, h) not in lins:
                    lins[(v, h)] = linearize(m, grid_trim(ac, m, v, h))
                return lins[(v, h)]

            sched = design_scheduled_lqr(schedule_grid(ac), lambda v, h: design_on(lin_at(v, h), v),
                                         lambda v, h, ch: design_on(lin_at(v, h), v, ch))  # fmt: skip
            return ScheduledLQRController(sched, tp.Va, tp.altitude, airspeed_filter=airspeed_filter)
        return LQRController(design_on(lin, tp.Va), airspeed_filter=airspeed_filter)
    N = DEFAULT_N[name] if N is None else N
    if name in ("nmpc", "nmpc-ipopt"):
        if mpc_model != "full":
            raise ValueError(f"{name} predicts with the full model; mpc_model must be 'full', got {mpc_model!r}")
        nst = dataclasses.replace(nmpc_settings(ac, lin, dt, N), delay_compensation=bool(delay_compensation))
        if name == "nmpc":
            from fwctl.design.nmpc import NMPCController

            return NMPCController(model or Model(ac), lin, tp, nst, airspeed_filter=airspeed_filter)
        from fwctl.design.nmpc_ipopt import IpoptNMPCController

        return IpoptNMPCController(model or Model(ac), lin, tp, nst, airspeed_filter=airspeed_filter)
    if scheduled:  # the MPC of the nearest [design.schedule] grid point, switched bumplessly
        from fwctl.design.mpc import MPCController
        from fwctl.design.schedule_mpc import design_scheduled_mpc

        if mpc_model != "full":
            raise ValueError(f"the scheduled MPC predicts with the full model; mpc_model must be 'full', got "
                             f"{mpc_model!r}")  # fmt: skip
        m = model or Model(ac)

        def mpc_at(v: float, h: float) -> Any:
            lin_p = linearize(m, grid_trim(ac, m, v, h))
            st = dataclasses.replace(mpc_settings(ac, lin_p, dt, N, "full"),
                                     delay_compensation=bool(delay_compensation))
            return MPCController(lin_p, st, airspeed_filter=airspeed_filter)

        return design_scheduled_mpc(schedule_grid(ac), mpc_at, tp.Va, tp.altitude)
    settings = dataclasses.replace(mpc_settings(ac, lin, dt, N, mpc_model), delay_compensation=bool(delay_compensation))
    if name == "mpc":
        from fwctl.design.mpc import MPCController

        return MPCController(lin, settings, airspeed_filter=airspeed_filter)
    from fwctl.design.mpc_cvxpy import CvxpyMPCController

    return CvxpyMPCController(lin, settings, airspeed_filter=airspeed_filter)
