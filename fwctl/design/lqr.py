"""Discrete LQR with output-error integrators (lon + lat, or one coupled design).

Design (:func:`design_lqr`) and runtime (:class:`LQRController`) are split. Each block ("lon": states
pd, u, w, theta, q / inputs delta_e, delta_t / tracked altitude, airspeed; "lat": v, phi, psi, p, r /
delta_a, delta_r / course, sideslip; or "full") is the ZOH-discretized model augmented with
integrators of the tracked-output errors, weighted by Bryson's rule and solved with
:func:`control.dlqr` (see :mod:`fwctl.design.linear_common`).

Runtime law per block, in deviations from trim::

    e       = clip(y_t(measured) - ref)           (course error wrapped to (-pi, pi], ErrorLimits)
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

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.design.linear_common import (
    LAT,
    LON,
    ActuatorLimits,
    AugmentedModel,
    BrysonWeights,
    ErrorLimits,
    LinearSystemLike,
    augment,
    checked_step_inputs,
    conditional_integrate,
    state_deviation,
    subsystem,
    tracking_errors,
)

FloatArray = NDArray[np.float64]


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
    error_limits : ErrorLimits
        Clip of the tracking errors (bounded manoeuvres on large steps).
    """

    blocks: tuple[AugmentedModel, ...]
    x0: FloatArray
    u0: FloatArray
    limits: ActuatorLimits
    dt: float
    error_limits: ErrorLimits = field(default_factory=ErrorLimits)

    def closed_loop_poles(self) -> FloatArray:
        """Eigenvalues of ``Ad - Bd K`` of every block (discrete, unconstrained), concatenated."""
        return np.concatenate([np.linalg.eigvals(b.Ad - b.Bd @ b.K) for b in self.blocks])


def design_lqr(lin: LinearSystemLike, dt: float = 0.05, weights: BrysonWeights | None = None,
               limits: ActuatorLimits | None = None, structure: str = "split",
               error_limits: ErrorLimits | None = None) -> LQRGains:
    """Design the discrete LQR with integral action.

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim (A, B, C, D, x0, u0, output_names).
    dt : float
        Controller sample period [s].
    weights : BrysonWeights, optional
        Maximum deviations; default ``BrysonWeights.for_airspeed(Va_trim)``.
    limits : ActuatorLimits, optional
        Actuator limits; default ``ActuatorLimits()`` (+-25 deg surfaces, throttle [0, 1]).
    structure : {"split", "full"}
        Decoupled longitudinal + lateral designs, or one coupled design.
    error_limits : ErrorLimits, optional
        Clip of the tracking errors; default ``ErrorLimits()`` (10 m, 12 deg, 5 m/s).

    Returns
    -------
    LQRGains

    Raises
    ------
    ValueError
        On a bad ``structure`` or ``dt``, or if a Riccati equation has no stabilizing solution.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    x0 = np.asarray(lin.x0, dtype=float)
    u0 = np.asarray(lin.u0, dtype=float)
    if weights is None:
        weights = BrysonWeights.for_airspeed(float(np.linalg.norm(x0[3:6])))
    if structure == "split":
        subs = (LON, LAT)
    elif structure == "full":
        subs = (subsystem(lin, "full"),)
    else:
        raise ValueError(f"unknown structure {structure!r}; choose 'split' or 'full'")
    blocks = tuple(augment(lin, dt, s, weights) for s in subs)
    return LQRGains(blocks=blocks, x0=x0.copy(), u0=u0.copy(), limits=limits or ActuatorLimits(),
                    dt=float(dt), error_limits=error_limits or ErrorLimits())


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
        return _LQRRuntime(xi=[np.zeros(b.nt) for b in self.gains.blocks], u_prev=self.gains.u0.copy())

    def reset(self, t0: float = 0.0) -> None:
        """Clear the integrators and the airspeed filter; the rate limiter starts from the trim input."""
        self._s = self._fresh()
        self.airspeed_filter.reset()
        self._s.t_last = float(t0)

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) [rad, -] for observation ``y`` (NOBS,) and absolute reference ``ref`` (NREF,)."""
        y, ref = checked_step_inputs(y, ref)
        y = self.airspeed_filter.apply(y)  # the airspeed output sees the complementary-filtered airspeed
        g, s = self.gains, self._s
        dx = state_deviation(y, g.x0)
        u_cmd = g.u0.copy()
        errs = []
        for j, b in enumerate(g.blocks):
            ui = list(b.sub.inputs)
            e_raw = tracking_errors(y, ref, b.sub.tracked)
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
        """``{"steps", "saturated_steps"}`` since the last reset."""
        return {"steps": self._s.steps, "saturated_steps": self._s.saturated_steps}

    @property
    def integrators(self) -> tuple[FloatArray, ...]:
        """Copies of the integrator states of each block."""
        return tuple(x.copy() for x in self._s.xi)


__all__ = ["LQRController", "LQRGains", "block_law", "design_lqr", "saturate"]
