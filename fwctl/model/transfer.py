"""The transfer functions of seed 002 (Beard & McLain ch. 5; docs/seed-notes.md sections 4.5-4.10) at a trim.

Coefficients follow the seed's derivations, with its known errata corrected (see
docs/seed-notes.md section 6.3): the pitch bracket carries rho Va^2 c S / (2 Jy) throughout, and the airspeed
coefficient a_V1 uses the linear drag law C_D0 + C_D_alpha alpha (not "-C_D(alpha) - C_D_alpha alpha").
For the ``derivative`` aerodynamic model, the stability-axis C_l and C_n are rotated to body axes at the
trim alpha before the Gamma weighting (seed 001 eqs 109, 111); CG-offset moments are not part of these
reduced-order models. ``Cm_q_length = "span"`` (PyFly's quirk) makes a_theta1 use the span.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import casadi as ca
import control

from fwctl.model import aero
from fwctl.model.frames import CASADI
from fwctl.model.params import Aircraft
from fwctl.model.state import Ctrl
from fwctl.model.trim import TrimPoint

__all__ = ["TFCoefficients", "tf_coefficients", "transfer_functions", "body_lateral_derivatives"]


@dataclass(frozen=True, slots=True)
class TFCoefficients:
    """Coefficients of the seed 002 transfer functions (docs/seed-notes.md sections 4.5-4.10; SI, radians).

    ``a_phi1`` [1/s], ``a_phi2`` [1/s^2]; ``a_beta1`` [1/s], ``a_beta2`` [1/s]; ``a_theta1`` [1/s],
    ``a_theta2`` [1/s^2], ``a_theta3`` [1/s^2]; ``a_V1`` [1/s], ``a_V2`` [m/s^2], ``a_V3`` [m/s^2];
    ``Va`` [m/s] and ``g`` [m/s^2] for the course and altitude integrators.
    """

    a_phi1: float
    a_phi2: float
    a_beta1: float
    a_beta2: float
    a_theta1: float
    a_theta2: float
    a_theta3: float
    a_V1: float
    a_V2: float
    a_V3: float
    Va: float
    g: float

    def as_dict(self) -> dict[str, float]:
        """The coefficients as a plain dict."""
        return asdict(self)


def body_lateral_derivatives(ac: Aircraft, alpha: float) -> dict[str, float]:
    """Body-axis C_l and C_n derivatives (suffixes 0, beta, p, r, delta_a, delta_r) at angle of attack alpha."""
    a = ac.aero
    sfx = ("0", "_beta", "_p", "_r", "_delta_a", "_delta_r")
    out: dict[str, float] = {}
    for s in sfx:
        Cl, Cn = getattr(a, f"Cl{s}"), getattr(a, f"Cn{s}")
        if ac.aero_model == "derivative":
            Cl, Cn = Cl * math.cos(alpha) - Cn * math.sin(alpha), Cn * math.cos(alpha) + Cl * math.sin(alpha)
        out[f"Cl{s}"], out[f"Cn{s}"] = Cl, Cn
    return out


def _thrust_partials(ac: Aircraft, Va: float, rho: float, dt: float) -> tuple[float, float]:
    """dT_x/dVa [N s/m] and dT_x/d(delta_t) [N] of the thrust component along body x, by AD."""
    v, d = ca.SX.sym("v"), ca.SX.sym("d")
    T, _ = aero.thrust_torque(ac, v, rho, d, CASADI)
    if ac.propulsion.type in ("thrust_linear", "thrust_nonlinear"):
        T = T * math.cos(ac.propulsion.alpha_F)
    fn = ca.Function("dT", [v, d], [ca.gradient(T, v), ca.gradient(T, d)])
    dv, dd = fn(Va, dt)
    return float(dv), float(dd)


def tf_coefficients(ac: Aircraft, tp: TrimPoint) -> TFCoefficients:
    """Transfer-function coefficients at a trim (docs/seed-notes.md sections 4.5-4.10, Beard & McLain eqs 5.23-5.31)."""
    Va, alpha, beta = tp.Va, tp.alpha, tp.beta
    rho = float(aero.density(ac, tp.altitude))
    S, b, c = ac.geometry.S, ac.geometry.b, ac.geometry.c
    m, Jy, g = ac.mass.m, ac.mass.Jy, ac.mass.g
    _, _, _, G3, G4, *_ = ac.mass.gammas
    lat = body_lateral_derivatives(ac, alpha)
    Cp_p = G3 * lat["Cl_p"] + G4 * lat["Cn_p"]
    Cp_da = G3 * lat["Cl_delta_a"] + G4 * lat["Cn_delta_a"]
    a = ac.aero
    qbar_b = 0.5 * rho * Va**2 * S * b
    pitch = rho * Va**2 * c * S / (2 * Jy)
    dTdV, dTdt = _thrust_partials(ac, Va, rho, float(tp.u[Ctrl.THROTTLE]))
    de = float(tp.u[Ctrl.ELEVATOR])
    return TFCoefficients(
        a_phi1=-qbar_b * Cp_p * b / (2 * Va),
        a_phi2=qbar_b * Cp_da,
        a_beta1=-rho * Va * S * a.CY_beta / (2 * m * math.cos(beta)),
        a_beta2=rho * Va * S * a.CY_delta_r / (2 * m * math.cos(beta)),
        a_theta1=-pitch * a.Cm_q * (b if a.Cm_q_length == "span" else c) / (2 * Va),
        a_theta2=-pitch * a.Cm_alpha,
        a_theta3=pitch * a.Cm_delta_e,
        a_V1=rho * Va * S / m * (a.CD0 + a.CD_alpha * alpha + a.CD_delta_e * de) - dTdV / m,
        a_V2=dTdt / m,
        a_V3=g * math.cos(tp.theta - alpha),
        Va=Va,
        g=g,
    )


def transfer_functions(ac: Aircraft, tp: TrimPoint) -> dict[str, control.TransferFunction]:
    """The transfer functions of docs/seed-notes.md sections 4.5-4.10 at a trim, keyed ``"phi/delta_a"``, ``"chi/phi"``,
    ``"beta/delta_r"``, ``"theta/delta_e"``, ``"h/theta"``, ``"Va/delta_t"``, ``"Va/theta"``."""
    k = tf_coefficients(ac, tp)
    s = control.tf("s")
    tfs = {
        "phi/delta_a": k.a_phi2 / (s * (s + k.a_phi1)),
        "chi/phi": (k.g / k.Va) / s,
        "beta/delta_r": k.a_beta2 / (s + k.a_beta1),
        "theta/delta_e": k.a_theta3 / (s**2 + k.a_theta1 * s + k.a_theta2),
        "h/theta": k.Va / s,
        "Va/delta_t": k.a_V2 / (s + k.a_V1),
        "Va/theta": -k.a_V3 / (s + k.a_V1),
    }
    for name, tf in tfs.items():
        out, inp = name.split("/")
        tf.input_labels, tf.output_labels = [inp], [out]
    return tfs
