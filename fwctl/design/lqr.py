"""Discrete LQR with output-error integrators (lon + lat, or one coupled design), and a bank-limited course loop.

Design (:func:`design_lqr`) and runtime (:class:`LQRController`) are split. Each block ("lon": states
pd, u, w, theta, q / inputs delta_e, delta_t / tracked altitude, airspeed; "lat": v, phi, p, r /
delta_a, delta_r / tracked bank, sideslip; or "full": every state but pn, pe, psi / all inputs / altitude,
bank, airspeed, sideslip) is the ZOH-discretized model augmented with integrators of the tracked-output
errors, weighted by Bryson's rule and solved with :func:`control.dlqr` (see
:mod:`fwctl.design.linear_common`).

Course is flown by an outer loop that commands the bank the LQR tracks, saturated at the envelope's
bank limit (a hard limit on the command; the inner loop's overshoot of it is small)::

    phi_c = clip(phi* - (w_chi e_chi + w_chi^2 / 4 int(e_chi)) / k_turn, -phi_max, phi_max)    e_chi = chi - chi_c
    (then slew-rate limited to phi_rate_max = phi_max w_bank / 4, and lowered by the integral of any
    excess over phi_max of the bank predicted 1 / w_bank ahead: :meth:`CourseLoop.protect`)

``k_turn`` [rad/s per rad] is the steady turn rate per radian of bank of the linear model (from the
block's steady-state target map), so that with an ideal bank loop the course error decays as
``exp(-w_chi t)``; ``w_chi`` is the inner bank loop's bandwidth (``2.3 / t90`` of its step response)
divided by ``course_separation``.

Runtime law per block, in deviations from trim::

    e       = clip(y_t(measured) - ref)           (ErrorLimits; the bank reference is phi_c)
    r_model = Ct dx + Dt du_prev - e               (reference expressed in the model's outputs)
    (dx_ss, du_ss) = T r_model                     (steady-state target)
    du      = du_ss - K ([dx; xi] - [dx_ss; 0])
    xi     += dt e_int                             (e_int = e inside the ErrorLimits, else 0;
                                                   conditional integration, see below)

On the linear plant ``r_model`` equals the reference deviation; on the nonlinear plant the measured
minus modelled output difference (e.g. airspeed vs. u under wind) shifts the target, and the
integrators remove the remaining steady-state error.

The runtime law is written once, as a CasADi expression (:mod:`fwctl.design.lqr_law`): the step evaluates it
compiled to C (1.6 us), ``fwctl export`` generates its C source, and its Jacobians are the linear law.

Servos and delay: with ``servo`` (the aircraft file's ``[actuators]``, :mod:`fwctl.design.servo_model`) each
block is designed on the airframe driven through its servos, and with ``delay`` on one sample of computation
delay (the command acts from the next sample on, as the harness's ``compute_delay`` flies it; the registry sets it
from ``delay_compensation``). The observation has no servo position: the law predicts these internal states
``w`` from the commands it issues, ``w[k+1] = Ai w[k] + Bi (u[k] - u0)`` (the design model's own rows), and feeds
them back with the measured states.

Anti-windup: conditional integration (:func:`fwctl.design.linear_common.conditional_integrate`): an
integrator component is frozen while an input that its gain drives is saturated (position or rate) in
the direction the integration would push it further.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design import lqr_law
from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.design.envelope import Envelope
from fwctl.design.linear_common import (
    ATTITUDE_REF,
    LON,
    LON_PITCH,
    NREF_ATTITUDE,
    AugmentedModel,
    LinearSystemLike,
    Subsystem,
    augment,
    checked_step_inputs,
    ignorable_states,
    load_step_inputs,
    tracking_errors,
    without_dead_rudder,
)
from fwctl.design.linear_settings import ActuatorLimits, BrysonWeights, ErrorLimits
from fwctl.design.servo_model import ServoDynamics
from fwctl.model.frames import wrap_pi
from fwctl.model.state import NOBS, NU, NX, Ctrl, Obs, X

FloatArray = NDArray[np.float64]

#: The lateral block of the LQR: bank and sideslip tracked (the course loop commands the bank).
LAT_BANK = Subsystem("lat", (int(X.V), int(X.PHI), int(X.P), int(X.R)), (int(Ctrl.AILERON), int(Ctrl.RUDDER)),
                     ("bank", "sideslip"))


def full_bank_subsystem(lin: LinearSystemLike) -> Subsystem:
    """The coupled design's selection: every state but pn, pe and psi, all inputs, bank tracked for course.

    Raises
    ------
    ValueError
        If another state's dynamics depend on psi (the heading cannot then be left out).
    """
    drop = set(ignorable_states(lin)) | {int(X.PSI)}
    states = tuple(i for i in range(NX) if i not in drop)
    if np.any(np.asarray(lin.A, dtype=float)[np.ix_(states, [int(X.PSI)])]):
        raise ValueError("the linear model's dynamics depend on psi: the bank-tracking design needs them not to")
    return Subsystem("full", states, tuple(range(4)), ("altitude", "bank", "airspeed", "sideslip"))


@dataclass(frozen=True)
class CourseLoop:
    """Outer course loop of the LQR: a bank command saturated at the bank limit.

    Attributes
    ----------
    w_chi : float
        Course bandwidth [rad/s] (course error time constant ``1 / w_chi`` with an ideal bank loop).
    k_turn : float
        Steady turn rate per radian of bank deviation of the linear model [1/s].
    phi_trim : float
        Trim bank [rad] (the command's centre).
    phi_max : float
        Bank limit [rad]: ``|phi_c| <= phi_max``.
    w_bank : float
        Bandwidth of the inner bank loop it was derived from [rad/s].
    phi_rate_max : float
        Slew-rate limit of the bank command [rad/s]: ``phi_max w_bank / 4`` (full bank in about four
        time constants of the bank loop), so that a roll-in to the limit does not overshoot it.
    zone : float
        Course errors [rad] within which the course integrator integrates (5 deg): it removes the slow
        steady-state course error of the sideslip loop's transient in a steady crosswind.
    """

    w_chi: float
    k_turn: float
    phi_trim: float
    phi_max: float
    w_bank: float
    phi_rate_max: float
    zone: float = math.radians(5.0)

    @property
    def ki(self) -> float:
        """Integral gain of the course loop [1/s^2]: ``w_chi^2 / 4`` (a double pole at ``-w_chi / 2``)."""
        return self.w_chi**2 / 4.0

    def integrate(self, e_chi: float, integ: float, limited: bool, dt: float) -> float:
        """The course-error integral [rad s] after ``dt`` [s]: it integrates only within ``zone`` of the
        target and while the bank command is not on its limit (no windup during a turn)."""
        return integ + e_chi * dt if (abs(e_chi) <= self.zone and not limited) else integ

    def command(self, e_chi: float, phi_prev: float, dt: float, integ: float = 0.0) -> tuple[float, bool]:
        """Bank command [rad] for course error ``e_chi = chi - chi_c`` [rad] and its integral ``integ``
        [rad s], slewed from the previous command ``phi_prev`` [rad] over ``dt`` [s]; and whether the bank
        limit clipped it."""
        phi_c = self.phi_trim - (self.w_chi * e_chi + self.ki * integ) / self.k_turn
        sat = abs(phi_c) >= self.phi_max
        phi_c = min(max(phi_c, -self.phi_max), self.phi_max)
        step = self.phi_rate_max * dt
        return min(max(phi_c, phi_prev - step), phi_prev + step), sat

    def protect(self, phi: float, phi_dot: float, off: float, dt: float) -> float:
        """Bank-limit protection: the offset [rad] subtracted from the bank command, updated over ``dt`` [s].

        The offset integrates, at the bank loop's bandwidth ``w_bank``, the excess over ``phi_max`` of the
        bank predicted one bank-loop time constant ahead, ``phi + phi_dot / w_bank`` [rad, rad/s] (so it
        brakes a roll-in before the limit and removes the inner loop's steady error on the nonlinear plant,
        in a turn or in wind), and decays at the course bandwidth ``w_chi``. At equilibrium on the limit the
        predicted excess is ``off w_chi / w_bank``: a sixth of the correction with the default separation.
        """
        pred = phi + phi_dot / self.w_bank
        over = abs(pred) - self.phi_max
        grow = math.copysign(over, pred) * self.w_bank * dt if over > 0.0 else 0.0
        return (off + grow) * max(0.0, 1.0 - self.w_chi * dt)


def _bank_column(aug: AugmentedModel) -> int:
    return aug.sub.tracked.index("bank")


def course_loop(aug: AugmentedModel, x0: FloatArray, phi_max: float, separation: float = 6.0) -> CourseLoop:
    """Derive the bank-limited course loop from the block that tracks the bank.

    Parameters
    ----------
    aug : AugmentedModel
        A block whose tracked outputs include ``"bank"``.
    x0 : ndarray, shape (NX,)
        Trim state.
    phi_max : float
        Bank limit [rad].
    separation : float
        Bandwidth ratio bank loop / course loop [-].

    Raises
    ------
    ValueError
        If the model does not turn when it banks, or the bank loop is too slow to measure.
    """
    j = _bank_column(aug)
    si = list(aug.sub.states)
    unit = np.zeros(aug.nt)
    unit[j] = 1.0
    xu = aug.T @ unit
    phi0, th0 = float(x0[X.PHI]), float(x0[X.THETA])
    q_ss = xu[si.index(int(X.Q))] if int(X.Q) in si else 0.0
    k_turn = float((q_ss * math.sin(phi0) + xu[si.index(int(X.R))] * math.cos(phi0)) / math.cos(th0))
    if not abs(k_turn) > 1e-9:
        raise ValueError("the linear model does not turn when it banks (k_turn = 0): no course loop")
    # inner bank-loop step response on the linear model: z+ = Ad z + Bd du + E r, du = du_ss - K (z - z_ss)
    zss, duss = aug.target(unit)
    Acl = aug.Ad - aug.Bd @ aug.K
    off = aug.Bd @ (duss + aug.K @ zss) + aug.E @ unit
    z = np.zeros(aug.nz)
    ip = si.index(int(X.PHI))
    t90 = math.inf
    for k in range(1, int(60.0 / aug.dt)):
        z = Acl @ z + off
        if z[ip] >= 0.9:
            t90 = k * aug.dt
            break
    if not math.isfinite(t90):
        raise ValueError("the LQR bank loop does not reach 90 % of a bank step within 60 s")
    w_bank = 2.3 / t90
    return CourseLoop(w_chi=w_bank / separation, k_turn=k_turn, phi_trim=phi0, phi_max=float(phi_max),
                      w_bank=w_bank, phi_rate_max=float(phi_max) * w_bank / 4.0)


@dataclass(frozen=True)
class LQRGains:
    """Frozen result of :func:`design_lqr`.

    Attributes
    ----------
    blocks : tuple of AugmentedModel
        ("lon", "lat") or ("full",) designs; their inputs partition the 4 inputs.
    x0 : ndarray, shape (NX,)
        Trim state.
    u0 : ndarray, shape (NU,)
        Trim input.
    limits : ActuatorLimits
        Actuator position and rate limits applied by the runtime controller.
    dt : float
        Sample period [s].
    course : CourseLoop
        The bank-limited outer course loop.
    envelope : Envelope
        The envelope the design was given.
    error_limits : ErrorLimits
        Clip of the tracking errors (bounded manoeuvres on large steps).
    weights : BrysonWeights, optional
        The weights it was designed with.
    servo : ServoDynamics, optional
        The servos it was designed on.
    delay : bool
        Whether it was designed for one sample of computation delay.
    course_separation : float
        Bandwidth ratio bank loop / course loop it was designed with [-].
    """

    blocks: tuple[AugmentedModel, ...]
    x0: FloatArray
    u0: FloatArray
    limits: ActuatorLimits
    dt: float
    course: CourseLoop
    envelope: Envelope
    error_limits: ErrorLimits = field(default_factory=ErrorLimits)
    weights: BrysonWeights | None = None
    servo: ServoDynamics | None = None
    delay: bool = False
    course_separation: float = 6.0

    @property
    def attitude(self) -> bool:
        """Whether this is the attitude-command design (its longitudinal block tracks the pitch: under TECS)."""
        return any("pitch" in b.sub.tracked for b in self.blocks)

    def closed_loop_poles(self) -> FloatArray:
        """Eigenvalues of ``Ad - Bd K`` of every block (discrete, unconstrained), concatenated."""
        return np.concatenate([np.linalg.eigvals(b.Ad - b.Bd @ b.K) for b in self.blocks])


def design_lqr(lin: LinearSystemLike, dt: float = 0.05, weights: BrysonWeights | None = None, *,
               envelope: Envelope, structure: str = "split", error_limits: ErrorLimits | None = None,
               course_separation: float = 6.0, servo: ServoDynamics | None = None,
               delay: bool = False, longitudinal: str = "default") -> LQRGains:
    """Design the discrete LQR with integral action and its bank-limited course loop.

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim (A, B, C, D, x0, u0, output_names).
    dt : float
        Controller sample period [s].
    weights : BrysonWeights, optional
        Maximum deviations; default ``BrysonWeights.for_airspeed(Va_trim)``.
    envelope : Envelope
        Bank limit and actuator limits (:func:`fwctl.design.envelope.envelope` of the aircraft); required.
    structure : {"split", "full"}
        Decoupled longitudinal + lateral designs, or one coupled design.
    error_limits : ErrorLimits, optional
        Clip of the tracking errors; default ``ErrorLimits()`` (10 m, 5 m/s; the course error is not
        clipped: the bank limit bounds the turn).
    course_separation : float
        Bandwidth ratio inner bank loop / outer course loop [-], > 1.
    servo : ServoDynamics, optional
        The servos the harness flies (:func:`fwctl.design.servo_model.servo_dynamics` of the aircraft): designed
        on, and predicted by the law from its own commands.
    delay : bool
        Design for one sample of computation delay (each command acts from the next sample on, the harness's
        ``compute_delay``); the law remembers the command in flight.
    longitudinal : {"default", "attitude"}
        The longitudinal block: altitude and airspeed tracked with elevator and throttle (:data:`LON`), or the
        attitude-command block under TECS (:data:`~fwctl.design.linear_common.LON_PITCH`: the pitch tracked with the
        elevator on the pitch attitude and rate, the throttle passed through; ``structure="split"`` only).

    Returns
    -------
    LQRGains

    Raises
    ------
    ValueError
        On a bad ``structure``, ``dt`` or envelope, or if a Riccati equation has no stabilizing solution.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    if not isinstance(envelope, Envelope):
        raise ValueError(f"design_lqr needs an Envelope (fwctl.design.envelope.envelope(aircraft)), got {envelope!r}")
    if not course_separation > 1.0:
        raise ValueError(f"course_separation must be > 1, got {course_separation}")
    x0 = np.asarray(lin.x0, dtype=float)
    u0 = np.asarray(lin.u0, dtype=float)
    if weights is None:
        weights = BrysonWeights.for_airspeed(float(np.linalg.norm(x0[3:6])))
    if longitudinal not in ("default", "attitude"):
        raise ValueError(f"unknown longitudinal design {longitudinal!r}; choose 'default' or 'attitude'")
    if longitudinal == "attitude" and structure != "split":
        raise ValueError("the attitude-command LQR (under TECS) is a split design; use structure='split'")
    if structure == "split":
        subs: tuple[Subsystem, ...] = (LON if longitudinal == "default" else LON_PITCH, LAT_BANK)
    elif structure == "full":
        subs = (full_bank_subsystem(lin),)
    else:
        raise ValueError(f"unknown structure {structure!r}; choose 'split' or 'full'")
    blocks = tuple(augment(lin, dt, without_dead_rudder(lin, s), weights, servo=servo, delay=delay) for s in subs)
    course = course_loop(blocks[-1], x0, envelope.phi_max, course_separation)
    return LQRGains(blocks=blocks, x0=x0.copy(), u0=u0.copy(), limits=envelope.actuators, dt=float(dt),
                    course=course, envelope=envelope, error_limits=error_limits or ErrorLimits(), weights=weights,
                    servo=servo, delay=bool(delay), course_separation=float(course_separation))


def lqr_errors(y: FloatArray, ref: FloatArray, phi_c: float, tracked: tuple[str, ...]) -> FloatArray:
    """Tracking errors ``y_t - ref`` of a block; the bank error is measured against the command phi_c [rad]."""
    out = np.empty(len(tracked))
    for j, t in enumerate(tracked):
        out[j] = wrap_pi(float(y[Obs.PHI]) - phi_c) if t == "bank" else tracking_errors(y, ref, (t,))[0]
    return out


def block_law(aug: AugmentedModel, dx: FloatArray, xi: FloatArray, e: FloatArray,
              du_prev: FloatArray, w: FloatArray | None = None) -> FloatArray:
    """Unconstrained LQR input deviation of one block.

    Parameters
    ----------
    aug : AugmentedModel
        The block's design.
    dx : ndarray, shape (NX,)
        Full state deviation from trim.
    xi : ndarray, shape (nt,)
        Integrator states.
    e : ndarray, shape (nt,)
        Measured tracking errors ``y_t - ref``.
    du_prev : ndarray, shape (nu,)
        Previously applied input deviation of the block's inputs.
    w : ndarray, shape (ni,), optional
        Predicted internal states (servos, command memory: ``aug.internal``); zero if omitted.
    """
    w = np.zeros(aug.ni) if w is None else np.asarray(w, dtype=float)
    dxs = np.concatenate([dx[list(aug.sub.states)], w])
    r_model = aug.Ct @ dxs + aug.Dt @ du_prev - e
    zss, duss = aug.target(r_model)
    z = np.concatenate([dxs, xi])
    return duss - aug.K @ (z - zss)


def saturate(u_cmd: FloatArray, u_prev: FloatArray, limits: ActuatorLimits, dt: float
             ) -> tuple[FloatArray, FloatArray]:
    """Clip absolute inputs to position and rate limits; return (u, saturation side +1 / -1 / 0)."""
    lo, hi, rate = limits.arrays()
    lo_eff = np.maximum(lo, u_prev - rate * dt)
    hi_eff = np.minimum(hi, u_prev + rate * dt)
    u = np.minimum(np.maximum(u_cmd, lo_eff), hi_eff)
    sign = np.where(u_cmd > u + 1e-12, 1.0, np.where(u_cmd < u - 1e-12, -1.0, 0.0))
    return u, sign


class LQRController:
    """Runtime LQR (Controller protocol, ``name = "lqr"``).

    The law (module docstring) is evaluated by one compiled CasADi function, :func:`fwctl.design.lqr_law.lqr_function`
    (CasADi's interpreter when there is no C compiler): a step is the function call on the controller's own
    buffers. Its state (integrators, previous input, course loop, counters, the airspeed filter's wind) is one
    vector, swapped between two buffers so that a step that raises leaves it as it was.

    Parameters
    ----------
    gains : LQRGains
        Result of :func:`design_lqr`.
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed feedback filter (:mod:`fwctl.design.airspeed_filter`); default its default settings.
    compiled : bool
        Evaluate the compiled C library of the law (default) or CasADi's interpreter (the same operations).
    """

    name = "lqr"

    def __init__(self, gains: LQRGains, *, airspeed_filter: AirspeedFilterSettings | None = None,
                 compiled: bool = True) -> None:  # fmt: skip
        self.gains = gains
        self.dt = gains.dt
        #: The filter's settings and coefficients (its state lives in the law's state vector).
        self.airspeed_filter = AirspeedFilter(self.dt, airspeed_filter)
        self.compiled = bool(compiled)
        self.shape = lqr_law.law_shape(gains)
        self._names = lqr_law.state_layout(self.shape)
        self._bind(self._initial_state())
        self._t_last = 0.0

    def _initial_state(self) -> FloatArray:
        """The law's state vector after a reset (:func:`fwctl.design.lqr_law.initial_state`)."""
        return lqr_law.initial_state(self.gains)

    def _law(self) -> tuple[Any, FloatArray]:
        """The law's CasADi function and its constants vector."""
        return lqr_law.lqr_function(self.shape, self.compiled), lqr_law.constants(self.gains, self.airspeed_filter)

    def _bind(self, sv: FloatArray) -> None:
        """Buffers of the compiled law: two alternating state vectors (``sv`` current), y, ref, u, flag, c."""
        fn, self._cb = self._law()
        self._S = (sv.copy(), np.zeros_like(sv))
        self._cur = 0
        self._yb, self._rb = np.zeros(NOBS), np.zeros(self.shape.nref)
        self._ub, self._fb = np.zeros(NU), np.zeros(1)
        self._y_mv, self._r_mv, self._flag = memoryview(self._yb), memoryview(self._rb), memoryview(self._fb)
        self._bufs, evs = [], []
        for src in (0, 1):
            buf, ev = fn.buffer()
            for i, arr in enumerate((self._S[src], self._yb, self._rb, self._cb)):
                buf.set_arg(i, memoryview(arr))
            for i, arr in enumerate((self._ub, self._S[src ^ 1], self._fb)):
                buf.set_res(i, memoryview(arr))
            self._bufs.append(buf)
            evs.append(ev)
        self._ev = tuple(evs)

    _RUNTIME = frozenset(("_S", "_cur", "_yb", "_rb", "_ub", "_fb", "_cb", "_y_mv", "_r_mv", "_flag", "_bufs",
                          "_ev"))  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        """Picklable state (the compiled law's buffers are rebuilt by :meth:`__setstate__`)."""
        d = {k: v for k, v in self.__dict__.items() if k not in self._RUNTIME}
        d["_state_vector"] = self._S[self._cur].copy()
        return d

    def __setstate__(self, d: dict[str, Any]) -> None:
        """Restore from :meth:`__getstate__` (a copy continues the run identically)."""
        d = dict(d)
        sv = d.pop("_state_vector")
        self.__dict__.update(d)
        self._bind(sv)

    @property
    def state_vector(self) -> FloatArray:
        """A copy of the law's state vector (:func:`fwctl.design.lqr_law.state_layout` order)."""
        return self._S[self._cur].copy()

    def _value(self, name: str) -> float:
        return float(self._S[self._cur][self._names.index(name)])

    def reset(self, t0: float = 0.0) -> None:
        """Clear the integrators and the airspeed filter; the rate limiter starts from the trim input.

        The airspeed filter restarts its start-up average (its wind estimate is overwritten by the first sample).
        """
        cur = self._S[self._cur]
        new = self._initial_state()
        for k in ("wind_n", "wind_e", "wind_d"):  # as AirspeedFilter.reset, which keeps the estimate
            i = self._names.index(k)
            new[i] = cur[i]
        cur[:] = new
        self._t_last = float(t0)

    def _load(self, y: Any, ref: Any) -> None:
        """Copy the observation and the reference into the law's buffers (a memcpy for float64 vectors)."""
        load_step_inputs(y, ref, self._y_mv, self._r_mv, self._yb, self._rb)

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        self.step_into(t, y, ref, self._ub)
        return self._ub.copy()

    def step_into(self, t: float, y: FloatArray, ref: FloatArray, out: FloatArray) -> None:
        """:meth:`step`, writing the inputs into ``out`` ((NU,) float array)."""
        self._load(y, ref)
        i = self._cur
        self._ev[i]()
        if self._flag[0] != 0.0:  # NaN: a non-finite input (the state is left as it was)
            checked_step_inputs(self._yb, self._rb)
        self._cur = i ^ 1
        self._t_last = t
        if out is not self._ub:
            out[:] = self._ub

    def step_pitch(self, t: float, y: FloatArray, ref: FloatArray, theta_c: float, throttle: float) -> FloatArray:
        """Attitude-command mode (the design of ``longitudinal="attitude"``, under TECS): inputs (NU,) for the pitch
        command ``theta_c`` [rad] and the throttle ``throttle`` [-] (passed through the law's position and rate
        limits); the course, bank and sideslip loops fly ``ref`` (Ref layout) as in the default mode.

        Raises
        ------
        ValueError
            If the design is not the attitude-command one (it has no pitch loop to command), or on a non-finite
            input.
        """
        if not self.shape.attitude:
            raise ValueError("step_pitch needs the attitude-command LQR (design_lqr(..., longitudinal='attitude'))")
        ext = np.empty(NREF_ATTITUDE)
        ext[:4] = np.asarray(ref, dtype=float)[:4]
        ext[ATTITUDE_REF["pitch"]], ext[ATTITUDE_REF["throttle"]] = theta_c, throttle
        return self.step(t, y, ext)

    def stats(self) -> dict[str, Any]:
        """``{"steps", "saturated_steps", "bank_limited_steps"}`` since the last reset."""
        return {k: int(self._value(k)) for k in ("steps", "saturated_steps", "bank_limited_steps")}

    @property
    def integrators(self) -> tuple[FloatArray, ...]:
        """Copies of the integrator states of each block."""
        sv = self._S[self._cur]
        out, i = [], 0
        for b in self.gains.blocks:
            out.append(sv[i : i + b.nt].copy())
            i += b.nt
        return tuple(out)


__all__ = ["LAT_BANK", "CourseLoop", "LQRController", "LQRGains", "block_law", "course_loop", "design_lqr",
           "full_bank_subsystem", "lqr_errors", "saturate"]
