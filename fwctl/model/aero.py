"""Aerodynamic and propulsive forces and moments, written once for numpy floats and CasADi symbols.

Two aerodynamic models (``Aircraft.aero_model``):

``beard_mclain``
    Beard & McLain ch. 4: stall-blended lift, quadratic drag polar, lift and drag in the stability frame
    rotated to body axes by alpha, body-axis lateral coefficients.
``derivative``
    Seed 001 section 4: lift and drag linear in alpha (eqs 100-101), stability-axis C_l and C_n rotated to
    body axes (eqs 109, 111), CG-offset moments (eqs 116-118).
``pyfly``
    ``beard_mclain`` with the stall blending also applied to the drag (induced drag attached, flat-plate
    ``2 |sin(alpha)|^3`` stalled) and the pitching moment (``Cm_fp sign(alpha) sin(alpha)^2`` stalled), as
    the PyFly simulator computes them (docs/x8.md section 3; the models: docs/conventions.md section 5).

Optional terms of every model (zero by default): ``CD_beta1 beta + CD_beta2 beta^2 + CD_delta_e2 delta_e^2``
in the drag coefficient. Options: ``Cm_q_length`` (``"chord"`` or PyFly's ``"span"``) and ``force_axes``
(``"stability"`` or PyFly's ``"pyfly"`` rotation of ``(-D, Y, -L)``), see :func:`forces_moments`.

Propulsion (``Propulsion.type``): ``motor_prop`` (Beard & McLain 2nd ed. motor/propeller balance),
``kmotor`` (1st ed. law), ``kmotor_vd`` (PyFly's discharge-velocity law with propeller torque),
``thrust_linear`` and ``thrust_nonlinear`` (seed 001 eqs 119-122).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

from fwctl.model.atmosphere import STANDARD_ATMOSPHERE
from fwctl.model.params import Aircraft


def density(ac: Aircraft, h: Any) -> Any:
    """Air density [kg/m^3] at altitude ``h`` [m] for the aircraft's atmosphere model."""
    if ac.atmosphere.model == "constant":
        return ac.atmosphere.rho
    return STANDARD_ATMOSPHERE.density(h)


def altitude_range(ac: Aircraft) -> tuple[float, float]:
    """Altitude range [m] in which the aircraft's atmosphere model is meaningful.

    The ISA's numeric range, [-500, 20000] m, for every atmosphere model: a constant-density atmosphere is
    altitude independent but no more meaningful below -500 m or in the stratosphere above 20 km.
    """
    del ac  # the same range for every model today; kept per aircraft for models with another range
    return STANDARD_ATMOSPHERE.h_min, STANDARD_ATMOSPHERE.h_max


def check_altitude(ac: Aircraft, h: float) -> None:
    """Raise ``ValueError`` if altitude ``h`` [m] is not finite or outside :func:`altitude_range`."""
    lo, hi = altitude_range(ac)
    if not (math.isfinite(h) and lo <= h <= hi):
        shown = f"{h:g} m" if math.isfinite(h) else "a non-finite value"
        raise ValueError(
            f"{ac.name}: altitude {shown} is outside the range of its {ac.atmosphere.model!r} atmosphere "
            f"[{lo:g}, {hi:g}] m"
        )


def stall_blend(alpha: Any, M: float, alpha0: float, ops: SimpleNamespace) -> Any:
    """Blending function sigma(alpha) in [0, 1] of Beard & McLain eq. 4.10 (0 attached, 1 stalled)."""
    e1 = ops.exp(-M * (alpha - alpha0))
    e2 = ops.exp(M * (alpha + alpha0))
    return (1 + e1 + e2) / ((1 + e1) * (1 + e2))


def lift_drag_coefficients(ac: Aircraft, alpha: Any, ops: SimpleNamespace) -> tuple[Any, Any]:
    """Static lift and drag coefficients C_L(alpha), C_D(alpha) [-] of the aircraft's model."""
    a = ac.aero
    lin = a.CL0 + a.CL_alpha * alpha
    if ac.aero_model in ("beard_mclain", "pyfly"):
        sigma = stall_blend(alpha, a.stall_M, a.stall_alpha0, ops)
        sa, ca_ = ops.sin(alpha), ops.cos(alpha)
        CL = (1 - sigma) * lin + sigma * (2 * ops.sign(alpha) * sa * sa * ca_)
        induced = lin * lin / (math.pi * ac.geometry.e * ac.geometry.AR)
        if ac.aero_model == "pyfly":
            return CL, a.CD_p + (1 - sigma) * induced + sigma * (2 * ops.sign(alpha) * sa * sa * sa)
        return CL, a.CD_p + induced
    return lin, a.CD0 + a.CD_alpha * alpha


def pitch_coefficient(ac: Aircraft, alpha: Any, ops: SimpleNamespace) -> Any:
    """Static pitching-moment coefficient C_m(alpha) [-]: linear, or stall-blended for ``pyfly``."""
    a = ac.aero
    lin = a.Cm0 + a.Cm_alpha * alpha
    if ac.aero_model != "pyfly":
        return lin
    sigma = stall_blend(alpha, a.stall_M, a.stall_alpha0, ops)
    sa = ops.sin(alpha)
    return (1 - sigma) * lin + sigma * (a.Cm_fp * ops.sign(alpha) * sa * sa)


def thrust_torque(ac: Aircraft, Va: Any, rho: Any, delta_t: Any, ops: SimpleNamespace) -> tuple[Any, Any]:
    """Propeller thrust T [N] (magnitude along the thrust line) and reaction torque Q [N m].

    The torque is zero for the thrust-law models and ``kmotor``; for ``motor_prop`` and ``kmotor_vd`` it
    enters the rolling moment as -Q.
    """
    p = ac.propulsion
    if p.type == "motor_prop":
        D = p.D_prop
        V_in = p.V_max * delta_t
        a = rho * D**5 * p.C_Q0 / (2 * math.pi) ** 2
        b = rho * D**4 * p.C_Q1 * Va / (2 * math.pi) + p.KQ * p.KV / p.R_motor
        c = rho * D**3 * p.C_Q2 * Va * Va - p.KQ * V_in / p.R_motor + p.KQ * p.i0
        omega = (-b + ops.sqrt(b * b - 4 * a * c)) / (2 * a)
        J = 2 * math.pi * Va / (omega * D)
        CT = p.C_T2 * J * J + p.C_T1 * J + p.C_T0
        CQ = p.C_Q2 * J * J + p.C_Q1 * J + p.C_Q0
        n = omega / (2 * math.pi)
        return rho * n * n * D**4 * CT, rho * n * n * D**5 * CQ
    if p.type == "kmotor":
        return 0.5 * rho * p.S_prop * p.C_prop * ((p.k_motor * delta_t) ** 2 - Va * Va), 0.0
    if p.type == "kmotor_vd":
        Vd = Va + delta_t * (p.k_motor - Va)
        omega = p.k_Omega * delta_t
        return 0.5 * rho * p.S_prop * p.C_prop * Vd * (Vd - Va), p.k_T_P * omega * omega
    T = delta_t * p.T_max
    if p.type == "thrust_nonlinear":
        T = T * (Va / p.v_ref) ** p.n_v * (rho / p.rho_ref) ** p.n_rho
    return T, 0.0


def forces_moments(
    ac: Aircraft,
    rates: tuple[Any, Any, Any],
    air: tuple[Any, Any, Any],
    rho: Any,
    u: Any,
    alphadot: Any,
    ops: SimpleNamespace,
) -> tuple[tuple[Any, Any, Any], tuple[Any, Any, Any]]:
    """Aerodynamic plus propulsive forces [N] and moments [N m] in body axes (gravity excluded).

    Parameters
    ----------
    rates : (p, q, r)
        Body angular rates [rad/s].
    air : (Va, alpha, beta)
        Airspeed [m/s], angle of attack and sideslip [rad] relative to the air mass.
    rho : float or symbol
        Air density [kg/m^3].
    u : sequence of 4
        Inputs (delta_e, delta_a, delta_r [rad], delta_t [-]).
    alphadot : float or symbol
        Rate of change of alpha [rad/s] (0 unless the alpha-dot terms are included).

    Notes
    -----
    ``force_axes = "pyfly"`` reproduces PyFly's force rotation (a quirk of that simulator, kept as an
    explicit option): ``[Fx, Fy, Fz] = R [-D, Y, -L]`` with
    ``R = [[ca cb, ca sb, -sa], [-sb, cb, 0], [sa cb, sa sb, ca]]`` (``ca = cos(alpha)``, ``sb = sin(beta)``),
    PyFly's Euler body-from-vehicle matrix at (phi, theta, psi) = (0, alpha, beta); all three of lift,
    side force and drag are rotated (the standard form rotates lift and drag by alpha only and takes the
    side force in body axes). At beta = 0 both agree.
    """
    a, geo = ac.aero, ac.geometry
    p, q, r = rates
    Va, alpha, beta = air
    de, da, dr, dt = u[0], u[1], u[2], u[3]
    qbar = 0.5 * rho * Va * Va
    c2v, b2v = geo.c / (2 * Va), geo.b / (2 * Va)
    CL_s, CD_s = lift_drag_coefficients(ac, alpha, ops)
    CL = CL_s + a.CL_q * c2v * q + a.CL_delta_e * de + a.CL_alphadot * c2v * alphadot
    CD = CD_s + a.CD_q * c2v * q + a.CD_delta_e * de
    # Optional terms, added only when present so that the standard forms stay bit-for-bit unchanged.
    if a.CD_beta1 != 0.0 or a.CD_beta2 != 0.0:
        CD = CD + a.CD_beta1 * beta + a.CD_beta2 * beta * beta
    if a.CD_delta_e2 != 0.0:
        CD = CD + a.CD_delta_e2 * de * de
    sa, ca_ = ops.sin(alpha), ops.cos(alpha)
    CY = a.CY0 + a.CY_beta * beta + a.CY_p * b2v * p + a.CY_r * b2v * r + a.CY_delta_a * da + a.CY_delta_r * dr
    if a.force_axes == "pyfly":
        sb, cb = ops.sin(beta), ops.cos(beta)
        CX = -CD * ca_ * cb + CY * ca_ * sb + CL * sa
        CZ = -CD * sa * cb + CY * sa * sb - CL * ca_
        CY = CD * sb + CY * cb
    else:
        CX = -CD * ca_ + CL * sa
        CZ = -CD * sa - CL * ca_
    Cl = a.Cl0 + a.Cl_beta * beta + a.Cl_p * b2v * p + a.Cl_r * b2v * r + a.Cl_delta_a * da + a.Cl_delta_r * dr
    Cn = a.Cn0 + a.Cn_beta * beta + a.Cn_p * b2v * p + a.Cn_r * b2v * r + a.Cn_delta_a * da + a.Cn_delta_r * dr
    q_len = b2v if a.Cm_q_length == "span" else c2v  # "span": PyFly's quirk, b / (2 Va) for the pitch rate
    Cm = pitch_coefficient(ac, alpha, ops) + a.Cm_q * q_len * q + a.Cm_delta_e * de + a.Cm_alphadot * c2v * alphadot
    if ac.aero_model == "derivative":
        # docs/conventions.md section 5.3 (seed 001 eqs 109, 111): stability-axis C_l and C_n rotated to body axes.
        Cl, Cn = Cl * ca_ - Cn * sa, Cn * ca_ + Cl * sa
    Fx, Fy, Fz = qbar * geo.S * CX, qbar * geo.S * CY, qbar * geo.S * CZ
    # docs/conventions.md section 5.6: the aero reference point is at (c (cg_mac - 0.25), -y_cg, z_cg) from the CG.
    dx = geo.c * (geo.cg_mac - 0.25)
    Mx = qbar * geo.S * geo.b * Cl - Fy * geo.z_cg - Fz * geo.y_cg
    My = qbar * geo.S * geo.c * Cm + Fx * geo.z_cg - Fz * dx
    Mz = qbar * geo.S * geo.b * Cn + Fx * geo.y_cg + Fy * dx
    T, Q = thrust_torque(ac, Va, rho, dt, ops)
    prop = ac.propulsion
    if prop.type in ("thrust_linear", "thrust_nonlinear"):
        cF, sF = math.cos(prop.alpha_F), math.sin(prop.alpha_F)
        # docs/conventions.md section 6.4 (seed 001 eqs 121-122, its sign: +T sin(alpha_F) along body z).
        Fx = Fx + T * cF
        Fz = Fz + T * sF
        My = My + T * cF * prop.Z_F - T * sF * prop.X_F
    else:
        Fx = Fx + T
        Mx = Mx - Q
    return (Fx, Fy, Fz), (Mx, My, Mz)
