"""Trim: solve f(x*, u*) = xdot* for a given airspeed, flight-path angle and turn radius (seed 002).

The unknowns are z = (u, v, w, phi, theta, p, q, r, delta_e, delta_a, delta_r, delta_t); the twelve
equations are u_dot = v_dot = w_dot = p_dot = q_dot = r_dot = 0, phi_dot = theta_dot = 0,
psi_dot = Va cos(gamma) / R, h_dot = Va sin(gamma), |V| = Va and v = Va sin(beta). They are solved by a
damped Newton iteration with the exact Jacobian (CasADi AD of the one model) from a physics-based initial
guess. A solution that violates a physical or actuator limit raises :class:`TrimError`, unless the
caller asks for it anyway (``enforce_limits=False``); :meth:`TrimPoint.limits_exceeded` then says which
limits it exceeds and by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.model import aero
from fwctl.model.dynamics import Model, air_data
from fwctl.model.frames import NUMPY
from fwctl.model.params import Aircraft
from fwctl.model.state import INPUT_NAMES, NW, X

__all__ = ["TrimError", "TrimPoint", "trim"]

RESIDUAL_TOL = 1e-9  #: max-norm of the trim equations accepted as converged
_MAX_BANK = math.radians(80.0)  #: beyond this bank angle a turn is reported as too tight
_HINT = " (enforce_limits=False, --ignore-limits on the command line, returns this equilibrium anyway)"


class TrimError(RuntimeError):
    """A trim request is infeasible or did not converge.

    Attributes
    ----------
    limit : str
        The limit that was hit: ``"stall"``, ``"throttle_max"``, ``"throttle_min"``, ``"elevator"``,
        ``"aileron"``, ``"rudder"``, ``"bank"``, ``"convergence"`` or ``"request"``.
    residual : float
        Best residual (max-norm of the trim equations) found.
    """

    def __init__(self, limit: str, message: str, residual: float = float("nan")) -> None:
        self.limit = limit
        self.residual = residual
        tail = f"; best residual {residual:.3g}" if math.isfinite(residual) else ""
        super().__init__(f"{message} (limit: {limit}{tail})")


@dataclass(frozen=True, repr=False)
class TrimPoint:
    """A converged trim.

    Attributes
    ----------
    aircraft : str
        Aircraft name.
    Va : float
        Airspeed [m/s].
    gamma : float
        Flight-path angle [rad].
    R : float
        Turn radius [m]; ``inf`` for wings level, > 0 right-hand orbit, < 0 left-hand.
    altitude : float
        Altitude [m].
    x : ndarray, shape (12,)
        Trim state (pn = pe = psi = 0).
    u : ndarray, shape (4,)
        Trim inputs.
    xdot : ndarray, shape (12,)
        f(x, u) at the trim.
    alpha, beta : float
        Angle of attack and sideslip [rad].
    residual : float
        Max-norm of the trim equations.
    iterations : int
        Newton iterations used.
    """

    aircraft: str
    Va: float
    gamma: float
    R: float
    altitude: float
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    xdot: NDArray[np.float64]
    alpha: float
    beta: float
    residual: float
    iterations: int

    @property
    def phi(self) -> float:
        """Bank angle [rad]."""
        return float(self.x[X.PHI])

    @property
    def theta(self) -> float:
        """Pitch angle [rad]."""
        return float(self.x[X.THETA])

    def saturated(self, ac: Aircraft) -> list[str]:
        """Names of the inputs outside the aircraft's actuator limits (empty for a feasible trim)."""
        lim = ac.limits
        names = ("delta_e", "delta_a", "delta_r", "delta_t")
        return [n for i, n in enumerate(names) if not lim.u_min[i] - 1e-12 <= self.u[i] <= lim.u_max[i] + 1e-12]

    def limits_exceeded(self, ac: Aircraft) -> dict[str, float]:
        """The limits this trim exceeds and by how much (empty for a feasible trim).

        Parameters
        ----------
        ac : Aircraft
            The aircraft whose limits apply.

        Returns
        -------
        dict
            ``{name: excess}`` for ``delta_e``, ``delta_a``, ``delta_r`` [rad], ``delta_t`` [-] beyond their
            position limits and ``alpha`` [rad] beyond ``alpha_max``; each excess is positive.
        """
        lim = ac.limits
        out: dict[str, float] = {}
        for i, n in enumerate(INPUT_NAMES):
            over = max(float(lim.u_min[i] - self.u[i]), float(self.u[i] - lim.u_max[i]))
            if over > 1e-12:
                out[n] = over
        if self.alpha > ac.aero.alpha_max + 1e-12:
            out["alpha"] = self.alpha - ac.aero.alpha_max
        return out

    @property
    def psi_dot(self) -> float:
        """Turn rate [rad/s]."""
        return float(self.xdot[X.PSI])

    def __repr__(self) -> str:
        R = "inf" if math.isinf(self.R) else f"{self.R:g}"
        u = ", ".join(f"{n}={v:.5g}" for n, v in zip(INPUT_NAMES, self.u, strict=True))
        return (
            f"TrimPoint({self.aircraft}: Va={self.Va:g} m/s, gamma={math.degrees(self.gamma):g} deg, R={R} m, "
            f"h={self.altitude:g} m; alpha={math.degrees(self.alpha):.4g} deg, beta={math.degrees(self.beta):.4g} "
            f"deg, phi={math.degrees(self.phi):.4g} deg, theta={math.degrees(self.theta):.4g} deg; {u}; "
            f"residual {self.residual:.2e} in {self.iterations} iterations)"
        )


@lru_cache(maxsize=16)
def _residual_fn(model: Model) -> ca.Function:
    z = ca.SX.sym("z", 12)
    prm = ca.SX.sym("prm", 5)  # Va, gamma, 1/R, beta, altitude
    Va, gamma, Rinv, beta, alt = (prm[i] for i in range(5))
    x = ca.vertcat(0, 0, -alt, z[0], z[1], z[2], z[3], z[4], 0, z[5], z[6], z[7])
    u = z[8:12]
    xdot = model.f(x, u, ca.DM.zeros(NW))
    res = ca.vertcat(
        xdot[X.U], xdot[X.V], xdot[X.W], xdot[X.P], xdot[X.Q], xdot[X.R],
        xdot[X.PHI], xdot[X.THETA],
        xdot[X.PSI] - Va * ca.cos(gamma) * Rinv,
        -xdot[X.PD] - Va * ca.sin(gamma),
        ca.sqrt(z[0] ** 2 + z[1] ** 2 + z[2] ** 2) - Va,
        z[1] - Va * ca.sin(beta),
    )  # fmt: skip
    return ca.Function("trim_res", [z, prm], [res, ca.jacobian(res, z)])


def _initial_guess(ac: Aircraft, Va: float, gamma: float, Rinv: float, beta: float, alt: float) -> NDArray:
    """Physics-based start: coordinated bank, lift = weight / cos(phi), C_m = 0, thrust = drag + climb."""
    g, m = ac.mass.g, ac.mass.m
    phi = math.atan(Va**2 * math.cos(gamma) * Rinv / g)
    rho = float(aero.density(ac, alt))
    qS = 0.5 * rho * Va**2 * ac.geometry.S
    a = ac.aero
    CL_req = m * g * math.cos(gamma) / (math.cos(phi) * qS)
    alpha = float(np.clip((CL_req - a.CL0) / a.CL_alpha, -a.alpha_max, a.alpha_max))
    de = float(np.clip(-(a.Cm0 + a.Cm_alpha * alpha) / a.Cm_delta_e, ac.limits.delta_e_min, ac.limits.delta_e_max))
    _, CD = aero.lift_drag_coefficients(ac, alpha, NUMPY)
    need = qS * (CD + a.CD_delta_e * de) + m * g * math.sin(gamma)
    lo, hi = 0.0, 1.0
    for _ in range(40):  # bisection on thrust(delta_t) = drag + weight component
        mid = 0.5 * (lo + hi)
        T, _ = aero.thrust_torque(ac, Va, rho, mid, NUMPY)
        lo, hi = (mid, hi) if T < need else (lo, mid)
    dt = 0.5 * (lo + hi)
    theta = alpha + gamma
    psid = Va * math.cos(gamma) * Rinv
    p, q, r = -psid * math.sin(theta), psid * math.sin(phi) * math.cos(theta), psid * math.cos(phi) * math.cos(theta)
    u = Va * math.cos(alpha) * math.cos(beta)
    v = Va * math.sin(beta)
    w = Va * math.sin(alpha) * math.cos(beta)
    return np.array([u, v, w, phi, theta, p, q, r, de, 0.0, 0.0, dt])


def trim(
    ac: Aircraft | Model,
    Va: float,
    gamma: float = 0.0,
    R: float = math.inf,
    altitude: float | None = None,
    beta: float = 0.0,
    *,
    max_iter: int = 50,
    enforce_limits: bool = True,
) -> TrimPoint:
    """Trim for airspeed, flight-path angle and turn radius.

    Parameters
    ----------
    ac : Aircraft or Model
        Aircraft (a :class:`Model` with default options is built) or a model.
    Va : float
        Airspeed [m/s], > 0.
    gamma : float
        Flight-path angle [rad], positive climbing.
    R : float
        Turn radius [m]; ``inf`` wings level, > 0 right-hand (clockwise from above) orbit, < 0 left-hand.
    altitude : float, optional
        Altitude h = -pd [m], within the aircraft's atmosphere range (:func:`fwctl.model.aero.altitude_range`);
        default the aircraft file's cruise altitude (``ac.cruise.altitude``), as on the command line.
    beta : float
        Sideslip [rad]; 0 is a coordinated trim.
    max_iter : int
        Newton iteration cap.
    enforce_limits : bool
        Raise :class:`TrimError` when the trim violates an actuator or angle-of-attack limit. ``False``
        returns such an equilibrium (convergence, bank and finiteness are always checked) so that it can be
        studied; :meth:`TrimPoint.limits_exceeded` reports what it exceeds and by how much.

    Returns
    -------
    TrimPoint

    Raises
    ------
    TrimError
        If the request is infeasible (below stall, beyond full throttle, a turn too tight, surfaces
        saturated) or the iteration does not reach :data:`RESIDUAL_TOL`.
    """
    model = ac if isinstance(ac, Model) else _default_model(ac)
    air = model.aircraft
    if not (math.isfinite(Va) and Va > 0):
        raise TrimError("request", f"airspeed must be a finite positive number [m/s], got {_num(Va)}")
    for nm, ang in (("gamma", gamma), ("beta", beta)):
        if not abs(ang) < math.pi / 2:
            shown = f"{ang:g} rad ({math.degrees(ang):.1f} deg)" if math.isfinite(ang) else _num(ang)
            raise TrimError("request", f"{nm} must be within (-pi/2, pi/2) rad = (-90, 90) deg, got {shown}")
    if R == 0 or math.isnan(R):
        raise TrimError("request", f"turn radius must be non-zero [m], got {_num(R)}")
    if altitude is None:
        altitude = air.cruise.altitude
    try:
        aero.check_altitude(air, altitude)
    except ValueError as exc:
        raise TrimError("request", str(exc)) from None
    Rinv = 0.0 if math.isinf(R) else 1.0 / R
    bank = math.atan(Va**2 * math.cos(gamma) * abs(Rinv) / air.mass.g)
    if bank > _MAX_BANK:
        raise TrimError(
            "bank", f"{air.name}: turn too tight: R = {R} m at {Va} m/s needs a bank of {math.degrees(bank):.1f} deg"
        )
    prm = np.array([Va, gamma, Rinv, beta, altitude])
    fn = _residual_fn(model)
    z = _initial_guess(air, Va, gamma, Rinv, beta, altitude)
    best_z, best_res, it = z, math.inf, 0

    def evaluate(zz: NDArray) -> tuple[NDArray, NDArray, float]:
        r_, J_ = fn(zz, prm)
        rr = np.asarray(r_).ravel()
        return rr, np.asarray(J_), float(np.max(np.abs(rr))) if np.all(np.isfinite(rr)) else math.inf

    r, J, nr = evaluate(z)
    for it in range(1, max_iter + 1):  # noqa: B007
        if nr < best_res:
            best_z, best_res = z, nr
        if nr <= RESIDUAL_TOL:
            break
        try:
            dz = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            dz = np.linalg.lstsq(J, -r, rcond=None)[0]
        step = 1.0
        for _ in range(30):  # backtracking on the residual norm
            z_new = z + step * dz
            r_new, J_new, n_new = evaluate(z_new)
            if n_new < nr * (1 - 1e-4 * step) or n_new <= RESIDUAL_TOL:
                break
            step *= 0.5
        else:
            break
        z, r, J, nr = z_new, r_new, J_new, n_new
    if nr < best_res:
        best_z, best_res = z, nr
    z = best_z
    x = np.array([0, 0, -altitude, z[0], z[1], z[2], z[3], z[4], 0, z[5], z[6], z[7]], dtype=float)
    u = np.array(z[8:12], dtype=float)
    _, alpha, beta_s, _ = air_data(x, np.zeros(NW), NUMPY)
    if best_res > RESIDUAL_TOL:
        hint = ""
        try:
            _check_limits(air, x, u, float(alpha), best_res, True)
        except TrimError as exc:
            hint = f"; its best iterate violates a limit: {exc}".replace(_HINT, "")
        raise TrimError(
            "convergence",
            f"trim of {air.name} at Va={Va} m/s, gamma={math.degrees(gamma):.2f} deg, R={R} m did not converge{hint}",
            best_res,
        )
    _check_limits(air, x, u, float(alpha), best_res, enforce_limits)
    return TrimPoint(
        aircraft=air.name, Va=float(Va), gamma=float(gamma), R=float(R), altitude=float(altitude),
        x=x, u=u, xdot=model.xdot(x, u), alpha=float(alpha), beta=float(beta_s),
        residual=best_res, iterations=it,
    )  # fmt: skip


def _num(v: float) -> str:
    """A number as the user would read it in a message (no bare 'nan')."""
    return f"{v:g}" if math.isfinite(v) else "a non-finite value"


@lru_cache(maxsize=16)
def _default_model(ac: Aircraft) -> Model:
    return Model(ac)


def _check_limits(ac: Aircraft, x: NDArray, u: NDArray, alpha: float, res: float, enforce: bool) -> None:
    lim = ac.limits
    if not np.all(np.isfinite(x)) or not np.all(np.isfinite(u)):
        raise TrimError("convergence", f"trim of {ac.name} diverged to non-finite values", res)
    hint = _HINT
    if enforce and alpha > ac.aero.alpha_max:
        raise TrimError(
            "stall",
            f"{ac.name}: trim needs alpha = {math.degrees(alpha):.1f} deg > alpha_max = "
            f"{math.degrees(ac.aero.alpha_max):.1f} deg (below stall speed or turn too tight){hint}",
            res,
        )
    if abs(x[X.PHI]) > _MAX_BANK:
        raise TrimError("bank", f"{ac.name}: turn too tight, bank {math.degrees(x[X.PHI]):.1f} deg", res)
    if not enforce:
        return
    names = ("elevator", "aileron", "rudder")
    for i, nm in enumerate(names):
        if not lim.u_min[i] - 1e-12 <= u[i] <= lim.u_max[i] + 1e-12:
            lo, hi = math.degrees(lim.u_min[i]), math.degrees(lim.u_max[i])
            raise TrimError(
                nm, f"{ac.name}: trim {nm} {math.degrees(u[i]):.2f} deg outside [{lo:.2f}, {hi:.2f}] deg{hint}", res
            )
    if u[3] > lim.delta_t_max + 1e-12:
        raise TrimError(
            "throttle_max", f"{ac.name}: trim needs throttle {100 * u[3]:.1f} % > {100 * lim.delta_t_max:g} % (full)"
            f"{hint}", res)  # fmt: skip
    if u[3] < lim.delta_t_min - 1e-12:
        raise TrimError(
            "throttle_min", f"{ac.name}: trim needs throttle {100 * u[3]:.1f} % < {100 * lim.delta_t_min:g} % (idle)"
            f"{hint}", res)  # fmt: skip
