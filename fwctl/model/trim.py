"""Trim: solve f(x*, u*) = xdot* for an airspeed, flight-path angle and turn radius (docs/conventions.md section 9.1).

The unknowns are z = (u, v, w, phi, theta, p, q, r, delta_e, delta_a, delta_r, delta_t); the twelve
equations are u_dot = v_dot = w_dot = p_dot = q_dot = r_dot = 0, phi_dot = theta_dot = 0,
psi_dot = Va cos(gamma) / R, h_dot = Va sin(gamma), |V| = Va and v = Va sin(beta) (for an aircraft without
rudder, ``[actuators] rudder = false``, the last one is delta_r = 0 and the sideslip is free). They are solved by a
damped Newton iteration with the exact Jacobian (CasADi AD of the one model) from a physics-based initial
guess. A solution that violates a physical or actuator limit raises :class:`TrimError`, unless the
caller asks for it anyway (``enforce_limits=False``); :meth:`TrimPoint.limits_exceeded` then says which
limits it exceeds and by how much.

Trim in a steady wind (``wind``, NED [m/s]). The states u, v, w of the model are the ground-relative
velocity in body axes; airspeed, alpha, beta and the flight-path angle ``gamma`` of a trim request are
air-relative. In a steady wind and wings level (p = q = r = 0) the forces depend on the air-relative
velocity only and the transport terms vanish, so the air-relative equilibrium is the still-air one: the
trim solves it as above, turns the aircraft to the requested ground ``course`` (the heading then differs
from the course by the crab angle), adds the wind to the body velocity and re-evaluates the one model in
that wind (accelerations, rates, airspeed, climb rate and course are the reported residual). The
ground-relative position rates (``xdot[PN:PD]``) include the wind. A steady turn in a horizontal wind is
no equilibrium of these states (the body-axis wind rotates with the heading) and raises
:class:`TrimError`; in a vertical wind it is one (the body-axis wind is parallel to the turn rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.model import aero
from fwctl.model.atmosphere import mach
from fwctl.model.dynamics import Model, air_data
from fwctl.model.frames import NUMPY, mat_t_vec, mat_vec, rotation_body_to_ned, wrap_pi
from fwctl.model.params import Aircraft
from fwctl.model.state import INPUT_NAMES, NW, X

__all__ = ["TrimError", "TrimPoint", "sideslip_request", "trim"]

RESIDUAL_TOL = 1e-9  #: max-norm of the trim equations accepted as converged
_MAX_BANK = math.radians(80.0)  #: beyond this bank angle a turn is reported as too tight
_HINT = " (to get this equilibrium anyway: enforce_limits=False, or --ignore-limits on the command line)"
#: Highest Mach number of a trim request: the aerodynamic model is incompressible (no Mach effects).
MACH_MAX = 0.6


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
        Trim state (pn = pe = 0; psi = 0 unless a course was requested; u, v, w ground-relative).
    u : ndarray, shape (4,)
        Trim inputs.
    xdot : ndarray, shape (12,)
        f(x, u, wind) at the trim (position rates ground-relative, wind included).
    alpha, beta : float
        Angle of attack and sideslip [rad] (air-relative).
    residual : float
        Max-norm of the trim equations.
    iterations : int
        Newton iterations used.
    wind : ndarray, shape (3,)
        Steady NED wind [m/s] the trim was computed in (zero: still air).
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
    wind: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    @property
    def wind6(self) -> NDArray[np.float64]:
        """The trim's wind in the model's Wind layout (steady NED, zero gusts), shape (6,)."""
        return np.concatenate([np.asarray(self.wind, dtype=float), np.zeros(3)])

    @property
    def course(self) -> float:
        """Ground course chi = atan2(pe_dot, pn_dot) [rad]."""
        return float(math.atan2(self.xdot[X.PE], self.xdot[X.PN]))

    @property
    def crab(self) -> float:
        """Crab angle: ground course minus heading, wrapped to (-pi, pi] [rad] (sideslip included)."""
        return float(wrap_pi(self.course - float(self.x[X.PSI])))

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
            + (f"wind ({', '.join(f'{w:g}' for w in self.wind)}) m/s NED, course {math.degrees(self.course):.4g} "
               f"deg, heading {math.degrees(float(self.x[X.PSI])):.4g} deg; " if np.any(self.wind) else "")
            + f"residual {self.residual:.2e} in {self.iterations} iterations)"
        )


@lru_cache(maxsize=16)
def _residual_fn(model: Model) -> ca.Function:
    z = ca.SX.sym("z", 12)
    prm = ca.SX.sym("prm", 5)  # Va, gamma, 1/R, beta, altitude
    Va, gamma, Rinv, beta, alt = (prm[i] for i in range(5))
    x = ca.vertcat(0, 0, -alt, z[0], z[1], z[2], z[3], z[4], 0, z[5], z[6], z[7])
    u = z[8:12]
    xdot = model.f(x, u, ca.DM.zeros(NW))
    act = model.aircraft.actuators
    side = z[10] if act is not None and not act.rudder else z[1] - Va * ca.sin(beta)
    res = ca.vertcat(
        xdot[X.U], xdot[X.V], xdot[X.W], xdot[X.P], xdot[X.Q], xdot[X.R],
        xdot[X.PHI], xdot[X.THETA],
        xdot[X.PSI] - Va * ca.cos(gamma) * Rinv,
        -xdot[X.PD] - Va * ca.sin(gamma),
        ca.sqrt(z[0] ** 2 + z[1] ** 2 + z[2] ** 2) - Va,
        side,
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
    wind: tuple[float, float, float] | NDArray[np.float64] = (0.0, 0.0, 0.0),
    course: float | None = None,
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
        Sideslip [rad]; 0 is a coordinated trim. An aircraft without rudder cannot choose its sideslip:
        it must be 0 (the trim then solves for the sideslip with the rudder held at 0).
    max_iter : int
        Newton iteration cap.
    enforce_limits : bool
        Raise :class:`TrimError` when the trim violates an actuator or angle-of-attack limit. ``False``
        returns such an equilibrium (convergence, bank and finiteness are always checked) so that it can be
        studied; :meth:`TrimPoint.limits_exceeded` reports what it exceeds and by how much.
    wind : array-like, shape (3,)
        Steady wind (north, east, down) [m/s] of the air mass the aircraft flies in (see the module
        docstring); ``Va``, ``gamma`` and ``beta`` are relative to it.
    course : float, optional
        Ground course [rad] of a wings-level trim; the heading is chosen to fly it (crabbing into a
        crosswind). Default: heading 0 (the course then differs from it by the crab angle).

    Returns
    -------
    TrimPoint

    Raises
    ------
    TrimError
        If the request is infeasible (below stall, beyond full throttle, a turn too tight, surfaces
        saturated, a turn or a course request in a horizontal wind no slower than the airspeed) or the
        iteration does not reach :data:`RESIDUAL_TOL`.
    """
    model = ac if isinstance(ac, Model) else _default_model(ac)
    air = model.aircraft
    w_ned = np.asarray(wind, dtype=float).reshape(-1)
    if w_ned.shape != (3,) or not np.all(np.isfinite(w_ned)):
        raise TrimError("request", f"wind must be 3 finite numbers (north, east, down) [m/s], got {wind!r}")
    if course is not None and not math.isfinite(course):
        raise TrimError("request", f"course must be a finite angle [rad], got {_num(course)}")
    if not math.isinf(R) and (course is not None or np.hypot(w_ned[0], w_ned[1]) > 0.0):
        raise TrimError("request", "a steady turn has no fixed course and, in a horizontal wind, is no equilibrium "
                        "of the ground-relative state: trim wings level (R = inf) for a course or a wind")
    if not (math.isfinite(Va) and Va > 0):
        raise TrimError("request", f"airspeed must be a finite positive number [m/s], got {_num(Va)}")
    for nm, ang in (("gamma", gamma), ("beta", beta)):
        if not abs(ang) < math.pi / 2:
            shown = f"{ang:g} rad ({math.degrees(ang):.1f} deg)" if math.isfinite(ang) else _num(ang)
            raise TrimError("request", f"{nm} must be within (-pi/2, pi/2) rad = (-90, 90) deg, got {shown}")
    if air.actuators is not None and not air.actuators.rudder and beta != 0.0:
        raise TrimError("request", f"{air.name} has no rudder: its trim sideslip follows from the trim, beta must be 0")
    if R == 0 or math.isnan(R):
        raise TrimError("request", f"turn radius must be non-zero [m], got {_num(R)}")
    if altitude is None:
        altitude = air.cruise.altitude
    try:
        aero.check_altitude(air, altitude)
    except ValueError as exc:
        raise TrimError("request", str(exc)) from None
    m_req = float(mach(Va, altitude))  # the ISA's speed of sound, whatever the density model
    if m_req > MACH_MAX:
        raise TrimError("request", f"{air.name}: airspeed {Va:g} m/s is Mach {m_req:.2f} at {altitude:g} m, beyond "
                        f"the incompressible aerodynamic model (Mach <= {MACH_MAX:g})")  # fmt: skip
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
            if not (exc.limit == "bank" and Rinv == 0.0):  # a wings-level request: the iterate's bank is no cause
                hint = f"; its best iterate violates a limit: {exc}".replace(_HINT, "")
        raise TrimError(
            "convergence",
            f"trim of {air.name} at Va={Va} m/s, gamma={math.degrees(gamma):.2f} deg, R={R} m did not converge{hint}",
            best_res,
        )
    _check_limits(air, x, u, float(alpha), best_res, enforce_limits)
    w6 = np.concatenate([w_ned, np.zeros(3)])
    if course is not None or np.any(w_ned):
        x = _in_wind(air.name, x, w_ned, 0.0 if course is None else float(course), course is not None)
        best_res = max(best_res, _wind_residual(model, x, u, w6, Va, gamma, Rinv, course))
        if best_res > RESIDUAL_TOL:  # the wings-level argument failed: a model change broke it
            raise TrimError("convergence", f"trim of {air.name} in the wind {w_ned.tolist()} m/s is off", best_res)
    return TrimPoint(
        aircraft=air.name, Va=float(Va), gamma=float(gamma), R=float(R), altitude=float(altitude),
        x=x, u=u, xdot=model.xdot(x, u, w6), alpha=float(alpha), beta=float(beta_s),
        residual=best_res, iterations=it, wind=w_ned.copy(),
    )  # fmt: skip


def sideslip_request(ac: Aircraft | Model, tp: TrimPoint) -> float:
    """The ``beta`` argument that re-trims ``tp`` at another wind or condition [rad]: its sideslip, or 0 for an
    aircraft without a rudder (whose trim sideslip is a result of the trim, not a request :func:`trim` accepts)."""
    air = ac.aircraft if isinstance(ac, Model) else ac
    return 0.0 if air.actuators is not None and not air.actuators.rudder else float(tp.beta)


def _in_wind(name: str, x_air: NDArray, w_ned: NDArray, course: float, turn: bool) -> NDArray:
    """The wings-level still-air trim state x_air flown in the steady wind w_ned (3,) [m/s].

    With ``turn`` the heading is chosen so that the ground velocity points along ``course`` [rad]:
    the air-relative velocity's horizontal direction ``psi + eta`` (eta from alpha, beta and theta)
    must satisfy ``Vh sin(course - psi - eta) = we cos(course) - wn sin(course)`` (no cross-track
    ground speed), with a positive along-track ground speed. Otherwise the heading stays 0. The body
    velocity becomes ground-relative: ``v_b = v_air + R^T w``.
    """
    x = x_air.copy()
    v_air = (float(x[X.U]), float(x[X.V]), float(x[X.W]))
    if turn:
        vn, ve, _ = mat_vec(rotation_body_to_ned(float(x[X.PHI]), float(x[X.THETA]), 0.0), v_air)
        vh, eta = math.hypot(vn, ve), math.atan2(ve, vn)
        cross = w_ned[1] * math.cos(course) - w_ned[0] * math.sin(course)
        if abs(cross) >= vh:
            raise TrimError("request", f"{name}: a crosswind of {abs(cross):.3g} m/s is not below the horizontal "
                            f"airspeed {vh:.3g} m/s: course {math.degrees(course):.1f} deg cannot be held")
        delta = math.asin(cross / vh)
        along = vh * math.cos(delta) + w_ned[0] * math.cos(course) + w_ned[1] * math.sin(course)
        if along <= 0.0:
            raise TrimError("request", f"{name}: the headwind exceeds the airspeed: no progress along course "
                            f"{math.degrees(course):.1f} deg")
        x[X.PSI] = wrap_pi(course - delta - eta)
    Rm = rotation_body_to_ned(float(x[X.PHI]), float(x[X.THETA]), float(x[X.PSI]))
    wb = mat_t_vec(Rm, (float(w_ned[0]), float(w_ned[1]), float(w_ned[2])))
    x[X.U], x[X.V], x[X.W] = v_air[0] + wb[0], v_air[1] + wb[1], v_air[2] + wb[2]
    return x


def _wind_residual(model: Model, x: NDArray, u: NDArray, w6: NDArray, Va: float, gamma: float, Rinv: float,
                   course: float | None) -> float:
    """Max-norm of the trim equations evaluated with the one model in the wind w6 (6,)."""
    xd = model.xdot(x, u, w6)
    va, _, _, _ = air_data(x, w6, NUMPY)
    res = [float(xd[i]) for i in (X.U, X.V, X.W, X.PHI, X.THETA, X.P, X.Q, X.R)]
    res.append(float(xd[X.PSI]) - Va * math.cos(gamma) * Rinv)
    res.append(float(va) - Va)
    res.append(-float(xd[X.PD]) - (Va * math.sin(gamma) - float(w6[2])))  # ground climb rate = air + wind
    if course is not None:
        res.append(math.sin(math.atan2(float(xd[X.PE]), float(xd[X.PN])) - course))
    return float(np.max(np.abs(res)))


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
