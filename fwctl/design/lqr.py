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

from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.design.envelope import Envelope
from fwctl.design.linear_common import (
    LON,
    AugmentedModel,
    BrysonWeights,
    ErrorLimits,
    LinearSystemLike,
    Subsystem,
    augment,
    checked_step_inputs,
    conditional_integrate,
    ignorable_states,
    state_deviation,
    tracking_errors,
    without_dead_rudder,
)
from fwctl.design.linear_settings import ActuatorLimits
from fwctl.model.frames import wrap_pi
from fwctl.model.state import NX, Ctrl, Obs, X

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
    """

    blocks: tuple[AugmentedModel, ...]
    x0: FloatArray
    u0: FloatArray
    limits: ActuatorLimits
    dt: float
    course: CourseLoop
    envelope: Envelope
    error_limits: ErrorLimits = field(default_factory=ErrorLimits)

    def closed_loop_poles(self) -> FloatArray:
        """Eigenvalues of ``Ad - Bd K`` of every block (discrete, unconstrained), concatenated."""
        return np.concatenate([np.linalg.eigvals(b.Ad - b.Bd @ b.K) for b in self.blocks])


def design_lqr(lin: LinearSystemLike, dt: float = 0.05, weights: BrysonWeights | None = None, *,
               envelope: Envelope, structure: str = "split", error_limits: ErrorLimits | None = None,
               course_separation: float = 6.0) -> LQRGains:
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
    if structure == "split":
        subs: tuple[Subsystem, ...] = (LON, LAT_BANK)
    elif structure == "full":
        subs = (full_bank_subsystem(lin),)
    else:
        raise ValueError(f"unknown structure {structure!r}; choose 'split' or 'full'")
    blocks = tuple(augment(lin, dt, without_dead_rudder(lin, s), weights) for s in subs)
    course = course_loop(blocks[-1], x0, envelope.phi_max, course_separation)
    return LQRGains(blocks=blocks, x0=x0.copy(), u0=u0.copy(), limits=envelope.actuators, dt=float(dt),
                    course=course, envelope=envelope, error_limits=error_limits or ErrorLimits())


def lqr_errors(y: FloatArray, ref: FloatArray, phi_c: float, tracked: tuple[str, ...]) -> FloatArray:
    """Tracking errors ``y_t - ref`` of a block; the bank error is measured against the command phi_c [rad]."""
    out = np.empty(len(tracked))
    for j, t in enumerate(tracked):
        out[j] = wrap_pi(float(y[Obs.PHI]) - phi_c) if t == "bank" else tracking_errors(y, ref, (t,))[0]
    return out


def block_law(aug: AugmentedModel, dx: FloatArray, xi: FloatArray, e: FloatArray,
              du_prev: FloatArray) -> FloatArray:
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
    """
    dxs = dx[list(aug.sub.states)]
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


@dataclass
class _LQRRuntime:
    xi: list[FloatArray]
    u_prev: FloatArray
    steps: int = 0
    saturated_steps: int = 0
    bank_limited_steps: int = 0
    phi_c: float = 0.0
    phi_off: float = 0.0
    chi_int: float = 0.0
    t_last: float = field(default=0.0)


class LQRController:
    """Runtime LQR (Controller protocol, ``name = "lqr"``).

    Parameters
    ----------
    gains : LQRGains
        Result of :func:`design_lqr`.
    """

    name = "lqr"

    def __init__(self, gains: LQRGains, *, airspeed_filter: AirspeedFilterSettings | None = None) -> None:
        self.gains = gains
        self.dt = gains.dt
        self.airspeed_filter = AirspeedFilter(self.dt, airspeed_filter)
        self._s = self._fresh()

    def _fresh(self) -> _LQRRuntime:
        g = self.gains
        return _LQRRuntime(xi=[np.zeros(b.nt) for b in g.blocks], u_prev=g.u0.copy(), phi_c=g.course.phi_trim)

    def reset(self, t0: float = 0.0) -> None:
        """Clear the integrators and the airspeed filter; the rate limiter starts from the trim input."""
        self._s = self._fresh()
        self.airspeed_filter.reset()
        self._s.t_last = float(t0)

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        y, ref = checked_step_inputs(y, ref)
        y = self.airspeed_filter.apply(y, velocity=True)  # filtered airspeed, velocity relative to the air mass
        g, s = self.gains, self._s
        dx = state_deviation(y, g.x0)
        u_cmd = g.u0.copy()
        errs = []
        e_chi = float(tracking_errors(y, ref, ("course",))[0])
        phi_c, bank_sat = g.course.command(e_chi, s.phi_c, g.dt, s.chi_int)
        s.chi_int = g.course.integrate(e_chi, s.chi_int, bank_sat, g.dt)
        s.phi_c = phi_c
        s.bank_limited_steps += int(bank_sat)
        phi, theta = float(y[Obs.PHI]), float(y[Obs.THETA])
        phi_dot = float(y[Obs.P]) + (float(y[Obs.Q]) * math.sin(phi) + float(y[Obs.R]) * math.cos(phi)) * math.tan(
            theta)
        s.phi_off = g.course.protect(phi, phi_dot, s.phi_off, g.dt)
        phi_c -= s.phi_off
        for j, b in enumerate(g.blocks):
            ui = list(b.sub.inputs)
            e_raw = lqr_errors(y, ref, phi_c, b.sub.tracked)
            e = g.error_limits.clip(e_raw, b.sub.tracked)
            errs.append(g.error_limits.integrable(e_raw, b.sub.tracked))
            u_cmd[ui] = b.u0 + block_law(b, dx, s.xi[j], e, s.u_prev[ui] - b.u0)
        u, sign = saturate(u_cmd, s.u_prev, g.limits, g.dt)
        for j, b in enumerate(g.blocks):
            s.xi[j] = conditional_integrate(s.xi[j], errs[j], g.dt, b.K[:, b.nx:], sign[list(b.sub.inputs)])
        s.steps += 1
        s.saturated_steps += int(np.any(sign != 0.0))
        s.u_prev = u
        s.t_last = float(t)
        return u.copy()

    def stats(self) -> dict[str, Any]:
        """``{"steps", "saturated_steps", "bank_limited_steps"}`` since the last reset."""
        s = self._s
        return {"steps": s.steps, "saturated_steps": s.saturated_steps, "bank_limited_steps": s.bank_limited_steps}

    @property
    def integrators(self) -> tuple[FloatArray, ...]:
        """Copies of the integrator states of each block."""
        return tuple(x.copy() for x in self._s.xi)


__all__ = ["LAT_BANK", "CourseLoop", "LQRController", "LQRGains", "block_law", "course_loop", "design_lqr",
           "full_bank_subsystem", "lqr_errors", "saturate"]
