"""The nonlinear MPC problem: settings, multiple-shooting stage functions and the steady-state targets.

Shared by the real-time-iteration controller (:mod:`fwctl.design.nmpc`, SQP-RTI on OSQP) and the
converged reference (:mod:`fwctl.design.nmpc_ipopt`, IPOPT), so that both solve the same problem.

Prediction model
    Multiple shooting over the 6-DOF model of :mod:`fwctl.model.dynamics`: one shooting interval is
    ``substeps`` RK4 steps (:func:`fwctl.model.dynamics.rk4_expr` of ``Model.f``, the plant's step) of
    the full 12-state model with the inputs held. The shooting state is the linear MPC's ``"full"``
    augmented state ``z = (x_sub, xi)``: the 10 states that act on the dynamics or the tracked outputs
    (pn and pe are ignorable on a flat earth, as in :func:`fwctl.design.linear_common.subsystem`) plus
    four integrators of the tracked-output errors. With ``NMPCSettings.servo_model`` the aircraft's servo states
    (absolute positions [rad, -] and surface rates divided by omega0, :mod:`fwctl.design.servo_model`) follow the
    10, ``z = (x_sub, x_servo, xi)``, the inputs are the servo commands: within a shooting interval the servos
    are integrated exactly (they are linear) and the airframe's RK4 stages see their positions at the stage times.
Offset-free tracking: integral states
    ``xi[k+1] = xi[k] + dt e(x_k)`` with ``e = (h - h_r, wrap(chi - chi_r), Va - Va_r, beta - beta_r)``,
    fed each sample with the *measured* error (conditional integration and integration zone as the
    linear MPC). With them any converged closed loop has zero tracking error in steady state, under
    model mismatch (estimator errors, unmodelled gusts) as well.
Wind
    A steady NED wind in the prediction: the setting ``steady_wind`` or, with ``wind_estimate``, the
    air mass estimated from the observation (ground velocity minus air velocity from Va, alpha, beta): the
    shared airspeed filter's estimate (:mod:`fwctl.design.airspeed_filter`, the controller's default), or
    without that filter a low-pass with time constant ``wind_tau``.
Cost (Gauss-Newton least squares, the nonlinear counterpart of the linear MPC's cost)
    Stage: Bryson weights on the air-relative body velocity, attitude and rates about the steady state
    of the (clipped) reference, on the tracking errors and on the integrators, on ``u - u_ss`` and on
    the input increments. Terminal: the DARE solution ``P`` of the linear MPC's augmented model on the
    deviation ``delta(z_N)`` from that steady state (altitude and heading deviations expressed through
    the tracking errors, so that the quadratic form is invariant to the reference). Soft constraints:
    bank ``|phi| <= phi_max`` (from node ``bank_bound_from`` on, see :class:`NMPCSettings`) and
    ``alpha_min <= alpha <= alpha_max`` with an L1 + L2 slack penalty.
    Hard constraints: input position and rate limits.
Steady-state targets
    Trims of the one model (level, wings-level) over the aircraft's airspeed envelope at the design
    altitude, interpolated in airspeed: ``u_ss``, air-relative ``(u_r, w_r)`` and ``theta``.
Parameter vector ``p`` of every stage (:data:`NP` entries)
    ``(w_n, w_e, w_d, h_r, chi_r, Va_r, beta_r, ur_ss, wr_ss, theta_ss)``. Cost, constraints and
    integrator dynamics are affine in the last 7 entries with constant slopes, so a change of the
    reference after the preparation phase is applied exactly by a vector update.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import measured_wind
from fwctl.design.linear_common import TRACKED, AugmentedModel, augment, c2d_zoh, subsystem
from fwctl.design.linear_settings import ActuatorLimits, BrysonWeights, ErrorLimits
from fwctl.design.mpc_qp import OSQPSettings, SoftConstraints
from fwctl.design.servo_model import ServoDynamics, servo_dynamics
from fwctl.model.compile import compiled_or_interpreted
from fwctl.model.dynamics import Model, air_data, rk4_expr
from fwctl.model.frames import CASADI, mat_vec, rotation_body_to_ned
from fwctl.model.state import NU, NW, NX, X
from fwctl.model.trim import TrimError, TrimPoint, trim

__all__ = ["NMPCSettings", "NMPCProblem", "NMPC_QP_SOLVERS", "NP", "PROBLEM_CACHE", "NP_AFF", "PREP_OUTPUTS",
           "dyn_function", "prep_function", "problem_key", "stage_functions", "stage_param", "warm_function",
           "wind_from_observation"]

FloatArray = NDArray[np.float64]

NP = 10  #: stage parameters: steady wind (3), references (4), steady-state air velocity and pitch (3)
NP_AFF = 7  #: the trailing parameters that enter affinely (references and targets)
_IW = slice(0, 3)
#: The values of ``NMPCSettings.qp_solver``.
NMPC_QP_SOLVERS: tuple[str, ...] = ("osqp", "daqp")
#: Built problems and compiled functions per process, by content key (see :func:`problem_key`).
PROBLEM_CACHE: dict[str, Any] = {}


@dataclass(frozen=True)
class NMPCSettings:
    """Settings of the nonlinear MPC (RTI and IPOPT alike).

    Attributes
    ----------
    N : int
        Horizon [samples].
    dt : float
        Sample period = shooting interval [s].
    substeps : int
        RK4 steps per shooting interval (1: one RK4 step of ``dt``).
    weights : BrysonWeights
        Maximum deviations (states, tracking errors, integrals, inputs, input rates), as the linear MPC.
    limits : ActuatorLimits
        Hard input position and rate limits (absolute).
    soft : SoftConstraints
        Soft bank and angle-of-attack bounds and their slack penalties.
    error_limits : ErrorLimits
        Clip of the measured tracking errors before they enter the reference, and integration zone of
        the integrators (as the linear MPC).
    osqp : OSQPSettings
        Solver settings of the RTI's QP.
    regularization : float
        Levenberg-Marquardt factor ``mu`` of the RTI [-]: the diagonal of the Gauss-Newton Hessian block of
        shooting node k is multiplied by ``1 + mu k / N`` (Marquardt's scaling, invariant to the states'
        units; nothing on the measured first node, ``mu`` on the terminal one). This is a proximal term on
        the SQP step; it leaves the converged solution unchanged and only shortens the steps. Without it
        (0), a large residual that persists along the horizon (the throttle-limited airspeed step, the
        bank-limited climbing turn) made the one-step iteration oscillate from sample to sample (period two,
        the plan's last node swinging by up to 26 m/s in w): the Gauss-Newton Hessian leaves out the
        multiplier-weighted curvature of the dynamics, which such residuals make large. RTI alone, not
        IPOPT, uses it. Measured on the Cessna with the default weights (calm, true state, 12 s): the last
        node's w jumped by 19 / 10 m/s from one sample to the next in the airspeed step with a uniform 0.3 /
        0.7, by 10 m/s with this ramp at 0.7, by at most 0.05 m/s with the ramp at 1.0 and 1.5 (climbing
        turn: ramp 0.7 already 0.07). Whole airspeed step: altitude RMS 0.80 m without, 0.20 m with the ramp at 1.5,
        IPOPT 0.22 m. The price is a slower plan after a reference step (Aerosonde course step, N = 10:
        largest course difference to IPOPT 0.58 deg without, 1.78 / 2.33 deg with the ramp at 1.0 / 1.5).
        With the former Cessna weights (w = 6.6 m/s) the margin at 1.5 was thin: in the Cessna airspeed step
        of ``tests/test_nmpc.py`` (6 s) the last node's
        w swings by 8.9-9.0 m/s again with the QPs solved more accurately (OSQP eps 1e-4 or 1e-5) or scaled
        otherwise (Ruiz iterations 0, 1 or 3 instead of the NMPC's 2), 0.004 m/s only with the NMPC's OSQP
        settings; at 2.0 (2.5, 3, 6 alike) it stays below 0.005 m/s with eps 1e-5 and with 1 Ruiz iteration.
        With 2.0 the Aerosonde's course step (N = 10) came within 2.93 deg of IPOPT's (1 Ruiz iteration).
        The smallest ramp that stops the swing depends on the weights: the Gauss-Newton curvature (and the
        Marquardt term, proportional to it) of the swinging direction against the missing one. Cessna
        airspeed step, 12 s, largest last-node w jump at ramp 0.6 / 0.7 / 1.0 / 1.2 / 1.5 / 2.0: shipped
        weights (w = 4.5 m/s) - / - / 12.6 / 0.005 / 0.009 / - m/s; with w = 3 m/s 12.9 / 0.014 / - / - / 0.005
        / - m/s; with w = 6.6 m/s (the default scaled to 55 m/s) - / 18.8 / 15.9 / 14.0 / 0.004 / - m/s; with
        w = 6.6 m/s and rate_e 3 rad/s - / - / - / - / 8.9 / 0.015 m/s. At IPOPT's converged solution (4 s)
        the full-step Gauss-Newton iteration, reduced to the active constraints' null space, has its most
        negative eigenvalue at -3.4 without the ramp (the period two), -0.60 / -0.20 / -0.08 at 0.7 / 1.2 /
        1.5 (w = 6.6 m/s): the swing at 1.2 is not that of the converged solution's local iteration but of
        the RTI's own trajectory (switched from 1.5 to 1.2 at 6 s of the step it grows within ~1 s).
    wind_estimate : bool
        Predict with the wind estimated from the observation (else with ``steady_wind``).
    wind_tau : float
        Time constant of the wind estimate's low-pass filter [s] (used when the controller's airspeed
        filter is disabled; otherwise the filter's estimate is the prediction's wind).
    steady_wind : tuple of 3 float
        Steady NED wind [m/s] assumed in the prediction when ``wind_estimate`` is False, and the
        initial value of the estimate.
    jit : bool
        Compile the stage linearization to C (disk-cached) when a C compiler is available.
    delay_compensation : bool
        The command computed at a sample acts from the next sample on (one sample of computation delay,
        ``compute_delay`` of :func:`fwctl.sim.harness.run`): predict (one shooting interval, integrators
        too) from the state one sample ahead under the command already issued, so that the plan's first
        input is the one that acts next. Set by the comparison from its own ``compute_delay``
        (:mod:`fwctl.studies.compare`); default off (no delay).
    bank_bound_from : int
        First shooting node (1..N) on which the soft bank bound ``|phi| <= phi_max`` applies (the angle-of-
        attack bounds apply on nodes 1..N). The bank has relative degree two in the aileron (``phi' ~ p``,
        ``p' ~ L_da da``): the inputs move node k's bank by only ``~k^2 L_da da dt^2 / 2`` beyond what the first
        node's state (measured or, with ``delay_compensation``, predicted) fixes, so a bound on the first nodes
        is nearly uncontrollable and the exact penalty buys tenths of a degree there with large aileron moves.
        Measured on the Cessna's climbing turn riding its 30 deg bound (one sample of computation delay,
        compensated, calm; roll rate peak to peak and bank over 8-12 s): bound from node 1, node 1's predicted
        bank overshot it by 0.1-0.4 deg, its multiplier sat on the exact penalty (1000: infeasible), the QP
        answered with 5 deg aileron steps (OSQP at its iteration limit), a 9.4 rad/s roll oscillation (verdict
        "lightly damped", zeta 0.048), 19.3 deg/s, bank 28.6-30.5 deg, one fallback; more accurate QPs made it
        worse (the problem's, not the solver's); from node 2, node 2's multiplier still switched between 0 and
        ~80 from sample to sample, 3.9 deg/s, 29.8-30.1 deg; from node 3 (default) 0.28 deg/s, 30.02-30.05 deg;
        from node 4 0.34 deg/s, 30.12-30.17 deg.
    servo_model : bool
        Predict through the aircraft's servos (its ``[actuators]`` section,
        :func:`fwctl.design.servo_model.servo_dynamics`, the small-signal dynamics the LQR and the linear MPC design
        on): the servo states follow the airframe's in the shooting state, driven by the commanded inputs, and the
        controller predicts their current values from the commands it issued (the observation has none). False, or
        an aircraft whose actuators have no states: the airframe alone, its inputs acting at once. Measured over the
        five standard scenarios, calm and light turbulence, one sample of computation delay compensated (all
        settled either way): the Cessna's bank at roll-in (course step, climbing turn; soft bound 30 deg) 30.02-30.12
        deg with, 33.8-34.6 deg without (the plan had predicted 30.0); the longest QP 105-123 OSQP iterations with,
        342-400 without (median 3 either way); settling times within 0.5 s of each other; the Aerosonde's bank
        peaks 0.3-0.6 deg lower. The price: 21 instead of 14 shooting states, the Python step's median CPU time
        ~1.3-1.6x (Cessna climbing turn 2.8-3.3 against 1.9-2.2 ms of thread CPU at a load of 8).
    qp_solver : str
        The RTI's QP solver (one of :data:`NMPC_QP_SOLVERS`): ``"osqp"`` (default; the sparse QP, the exported C
        NMPC's) or ``"daqp"`` (the QP condensed over the inputs and solved by DAQP, warm-started from the last
        working set, :mod:`fwctl.design.nmpc_condensed`; the ``osqp`` settings' ``bound_margin`` still applies).
    """

    N: int = 20
    dt: float = 0.05
    substeps: int = 1
    weights: BrysonWeights = field(kw_only=True)
    limits: ActuatorLimits = field(kw_only=True)
    soft: SoftConstraints = field(kw_only=True)
    error_limits: ErrorLimits = field(default_factory=lambda: ErrorLimits(course=math.radians(15.0)))
    osqp: OSQPSettings = field(default_factory=OSQPSettings)
    regularization: float = 1.5
    wind_estimate: bool = True
    wind_tau: float = 2.0
    steady_wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    jit: bool = True
    delay_compensation: bool = False
    bank_bound_from: int = 3
    servo_model: bool = True
    qp_solver: str = "osqp"

    def __post_init__(self) -> None:
        if self.qp_solver not in NMPC_QP_SOLVERS:
            raise ValueError(f"NMPCSettings.qp_solver must be one of {', '.join(NMPC_QP_SOLVERS)}, "
                             f"got {self.qp_solver!r}")
        if int(self.N) < 2:
            raise ValueError(f"NMPCSettings.N must be >= 2, got {self.N}")
        if not 1 <= int(self.bank_bound_from) <= int(self.N):
            raise ValueError(f"NMPCSettings.bank_bound_from must be in 1..N = {self.N}, got {self.bank_bound_from}")
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"NMPCSettings.dt must be positive, got {self.dt}")
        if not (math.isfinite(self.regularization) and self.regularization >= 0.0):
            raise ValueError(f"NMPCSettings.regularization must be finite and >= 0, got {self.regularization}")
        if int(self.substeps) < 1:
            raise ValueError(f"NMPCSettings.substeps must be >= 1, got {self.substeps}")
        if not (math.isfinite(self.wind_tau) and self.wind_tau > 0.0):
            raise ValueError(f"NMPCSettings.wind_tau must be positive, got {self.wind_tau}")
        w = tuple(float(v) for v in self.steady_wind)
        if len(w) != 3 or not all(math.isfinite(v) for v in w):
            raise ValueError(f"NMPCSettings.steady_wind needs 3 finite values [m/s], got {self.steady_wind}")
        object.__setattr__(self, "steady_wind", w)


def wind_from_observation(y: FloatArray) -> FloatArray:
    """Steady NED wind [m/s] implied by an observation (Obs layout): ground minus air velocity.

    The airspeed filter's measurement (:func:`fwctl.design.airspeed_filter.measured_wind`), as an array.
    """
    return np.array(measured_wind([float(v) for v in y]), dtype=float)


class NMPCProblem:
    """The symbolic problem of one aircraft at one design trim: stage functions, weights, targets.

    Parameters
    ----------
    model : Model
        The aircraft's model (the one dynamics definition).
    lin : LinearModel-like
        Linearization at the design trim (for the terminal weight and the fallback LQR law).
    tp : TrimPoint
        Design trim.
    settings : NMPCSettings
        Horizon, weights, limits.

    Attributes
    ----------
    aug : AugmentedModel
        The linear MPC's augmented model at the design trim (states, DARE ``P``, LQR gain ``K``).
    states : tuple of int
        Indices (X layout) of the shooting states.
    nx, nz, nu, ns : int
        Airframe shooting states, augmented states, inputs, soft constraints per stage.
    servo : ServoDynamics or None
        The servos of the prediction (``NMPCSettings.servo_model``), None without.
    ni : int
        Servo states of the shooting state (after the ``nx`` airframe ones; 0 without servo model).
    servo_rest : ndarray, shape (ni, nu)
        Servo state at rest under a constant command ``c``: ``servo_rest @ c`` (positions ``c``, rates 0).
    servo_Ad, servo_Bd : ndarray, shapes (ni, ni), (ni, nu)
        The servos over one sample (exact), the controller's predictor of their current state.
    """

    def __init__(self, model: Model, lin: Any, tp: TrimPoint, settings: NMPCSettings) -> None:
        self.model = model
        self.lin = lin
        self.settings = settings
        self.tp = tp
        self.N = int(settings.N)
        self.dt = float(settings.dt)
        sub = subsystem(lin, "full")
        # the shooting problem has every input (NU): a rudder without effect (a flying wing) stays in it, held
        # by its input weight, while its sideslip is not tracked (``subsystem`` drops both)
        sub = dataclasses.replace(sub, inputs=tuple(range(NU)))
        self.servo: ServoDynamics | None = servo_dynamics(model.aircraft) if settings.servo_model else None
        self.aug: AugmentedModel = augment(lin, self.dt, sub, settings.weights, servo=self.servo)
        self.states = tuple(self.aug.sub.states)
        self.nx = len(self.states)
        self.ni = self.aug.ni
        if self.servo is not None and self.ni:
            As, Bs, _, _, _ = self.servo.continuous(tuple(range(NU)))
            self._servo_AB = (As, Bs)
            self.servo_rest = -np.linalg.solve(As, Bs)
            self.servo_Ad, self.servo_Bd = c2d_zoh(As, Bs, self.dt)
        else:
            self._servo_AB = None
            self.servo_rest = np.zeros((0, NU))
            self.servo_Ad, self.servo_Bd = np.zeros((0, 0)), np.zeros((0, NU))
        #: tracked outputs (``TRACKED`` order; a flying wing without rudder has no sideslip) and their rows in
        #: the four errors of :meth:`_errors`
        self.tracked = tuple(self.aug.sub.tracked)
        self.it = np.array([TRACKED.index(n) for n in self.tracked], dtype=np.intp)
        self.nz = self.nx + self.ni + len(self.tracked)
        self.nu = NU
        self.ns = 2
        w = settings.weights
        self.wx = np.sqrt(w.state_weights()[list(self.states)])
        self.wy = np.sqrt(w.output_weights(self.aug.sub.tracked))
        self.wi = np.sqrt(w.integral_weights(self.aug.sub.tracked))
        self.R = w.input_weights()
        self.Rd = w.rate_weights(self.dt)
        P = 0.5 * (self.aug.P + self.aug.P.T)
        # (with servo states: their deviation from their rest at the trim input, see _deviation)
        self.L = np.linalg.cholesky(P + 1e-12 * np.eye(self.nz) * np.trace(P))
        u_min, u_max, rate = settings.limits.arrays()
        self.u_min, self.u_max, self.rate_step = u_min, u_max, rate * self.dt
        self._build_targets(tp)
        self._build_functions()

    def shooting_state(self, x_sub: FloatArray, x_servo: FloatArray, xi: FloatArray) -> FloatArray:
        """The shooting state ``(x_sub, x_servo, xi)`` (nz,) of airframe states, servo states (ni) and integrators."""
        return np.concatenate([x_sub, x_servo, xi]).astype(float)

    # -- steady-state targets ---------------------------------------------------------------------------
    def _build_targets(self, tp: TrimPoint) -> None:
        lim = self.model.aircraft.limits
        rows = []
        for va in np.linspace(lim.Va_min, lim.Va_max, 12):
            try:
                t = trim(self.model, float(va), altitude=tp.altitude, enforce_limits=False)
            except TrimError:
                continue
            Va, al, be, (ur, vr, wr) = air_data(t.x, np.zeros(NW))
            rows.append([float(va), ur, wr, t.x[X.THETA], *t.u])
        Va0, al0, be0, (ur0, vr0, wr0) = air_data(tp.x, tp.wind6)  # the trim may be in a steady wind
        rows.append([float(tp.Va), ur0, wr0, tp.x[X.THETA], *tp.u])
        tab = np.array(sorted(rows))
        _, keep = np.unique(np.round(tab[:, 0], 9), return_index=True)
        self.target_table = tab[keep]

    def target(self, va_ref: float) -> tuple[FloatArray, FloatArray]:
        """Steady level flight at ``va_ref`` [m/s]: ``((ur, wr, theta), u_ss)`` interpolated in the trims.

        ``u_ss`` is clipped to the input limits (trims beyond them are kept in the table, unenforced).
        """
        tab = self.target_table
        va = tab[:, 0]
        i = min(max(int(np.searchsorted(va, va_ref)) - 1, 0), len(va) - 2)
        w = min(max((va_ref - va[i]) / (va[i + 1] - va[i]), 0.0), 1.0)  # linear, held beyond the table
        vals = (1.0 - w) * tab[i, 1:] + w * tab[i + 1, 1:]
        return vals[:3], np.minimum(np.maximum(vals[3:], self.u_min), self.u_max)

    def soft_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper soft bounds ``(N, ns)`` of shooting nodes 1..N (rows: nodes; columns: bank [rad],
        angle of attack [rad]); the bank's are infinite on the nodes before ``NMPCSettings.bank_bound_from``."""
        sl, N = self.settings.soft, self.N
        lo = np.tile([-sl.phi_max, sl.alpha_min], (N, 1))
        hi = np.tile([sl.phi_max, sl.alpha_max], (N, 1))
        k = int(self.settings.bank_bound_from) - 1  # rows of nodes 1 .. bank_bound_from - 1
        lo[:k, 0], hi[:k, 0] = -np.inf, np.inf
        return lo, hi

    # -- symbolic functions -----------------------------------------------------------------------------
    def _x12(self, z: Any) -> Any:
        x = [0.0] * NX
        for j, i in enumerate(self.states):
            x[i] = z[j]
        return ca.vertcat(*x)

    def _errors(self, x12: Any, p: Any) -> tuple[Any, Any, Any, Any]:
        """Tracking errors (4), alpha, beta and the air-relative body velocity of a state."""
        wind = ca.vertcat(p[_IW], 0.0, 0.0, 0.0)
        Va, alpha, beta, (ur, vr, wr) = air_data(x12, wind, CASADI)
        R = rotation_body_to_ned(x12[X.PHI], x12[X.THETA], x12[X.PSI], CASADI)
        vn, ve, _ = mat_vec(R, (x12[X.U], x12[X.V], x12[X.W]))
        c = p[4]
        e_chi = ca.atan2(ve * ca.cos(c) - vn * ca.sin(c), vn * ca.cos(c) + ve * ca.sin(c))
        e = ca.vertcat(-x12[X.PD] - p[3], e_chi, Va - p[5], beta - p[6])
        return e, alpha, beta, ca.vertcat(ur, vr, wr)

    def _deviation(self, z: Any, p: Any) -> tuple[Any, Any, Any]:
        """Deviation ``delta`` (nz) from the reference's steady state (the servo states' from their rest at the
        trim), the errors and alpha."""
        x12 = self._x12(z)
        e, alpha, beta, vr = self._errors(x12, p)
        d = []
        for i in self.states:
            if i == X.PD:
                d.append(-e[0])
            elif i == X.PSI:
                d.append(e[1] - (beta - p[6]))
            elif i == X.U:
                d.append(vr[0] - p[7])
            elif i == X.V:
                d.append(vr[1])
            elif i == X.W:
                d.append(vr[2] - p[8])
            elif i == X.THETA:
                d.append(x12[i] - p[9])
            else:
                d.append(x12[i])
        # the servo states: from their rest at the trim input (the reference's steady input u_ss is no stage
        # parameter; minimized out of the terminal cost instead, the Schur complement of P, the Cessna's throttle lag
        # let the airspeed wander by 0.4 m/s RMS on the climbing turn)
        d += [z[self.nx + j] - v for j, v in enumerate(self.servo_rest @ self.tp.u)]
        return ca.vertcat(*d, z[self.nx + self.ni:]), e, alpha

    def _build_functions(self) -> None:
        nz, nu, nx, ni = self.nz, self.nu, self.nx, self.ni
        z, u, p = ca.SX.sym("z", nz), ca.SX.sym("u", nu), ca.SX.sym("p", NP)
        x12 = self._x12(z)
        wind = ca.vertcat(p[_IW], 0.0, 0.0, 0.0)
        h = self.dt / int(self.settings.substeps)
        xn = x12
        xs = z[nx : nx + ni]
        if self._servo_AB is None:
            for _ in range(int(self.settings.substeps)):
                xn = rk4_expr(self.model.f, xn, u, wind, h)
        else:  # servos exact (linear), the airframe's RK4 stages at their positions at the stage times
            As, Bs = self._servo_AB
            _, _, Cs, Ds, _ = self.servo.continuous(tuple(range(NU)))  # type: ignore[union-attr]
            Eh, Gh = c2d_zoh(As, Bs, h / 2.0)
            E1, G1 = c2d_zoh(As, Bs, h)
            f = self.model.f
            for _ in range(int(self.settings.substeps)):
                u0_ = ca.mtimes(Cs, xs) + ca.mtimes(Ds, u)
                xs_h = ca.mtimes(Eh, xs) + ca.mtimes(Gh, u)
                uh = ca.mtimes(Cs, xs_h) + ca.mtimes(Ds, u)
                xs = ca.mtimes(E1, xs) + ca.mtimes(G1, u)
                u1 = ca.mtimes(Cs, xs) + ca.mtimes(Ds, u)
                k1 = f(xn, u0_, wind)
                k2 = f(xn + h / 2 * k1, uh, wind)
                k3 = f(xn + h / 2 * k2, uh, wind)
                k4 = f(xn + h * k3, u1, wind)
                xn = xn + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        delta, e, alpha = self._deviation(z, p)
        e = ca.vertcat(*[e[int(i)] for i in self.it])  # the tracked errors
        xi = z[nx + ni:]
        xi_next = xi + self.dt * e
        F = ca.vertcat(*[xn[i] for i in self.states], xs, xi_next)
        rho = ca.vertcat(self.wx * delta[:nx], self.wy * e, self.wi * xi)
        soft = ca.vertcat(z[self.states.index(int(X.PHI))], alpha)
        rho_N = ca.mtimes(self.L.T, delta)
        # exact (NLP) functions, shared with IPOPT
        self.f_dyn = ca.Function("nmpc_dyn", [z, u, p], [F], ["z", "u", "p"], ["z_next"])
        self.f_res = ca.Function("nmpc_res", [z, p], [rho, soft], ["z", "p"], ["rho", "soft"])
        self.f_res_N = ca.Function("nmpc_res_N", [z, p], [rho_N, soft], ["z", "p"], ["rho", "soft"])
        # Gauss-Newton linearizations for the RTI
        pa = p[NP - NP_AFF:]
        out = []
        for r_ in (rho, rho_N):
            J = ca.jacobian(r_, z)
            H = ca.triu(ca.mtimes(J.T, J))
            g = ca.mtimes(J.T, r_)
            Gp = ca.mtimes(J.T, ca.jacobian(r_, pa))
            out.append((H, g, Gp))
        Jsoft = ca.jacobian(soft, z)
        self.sp_A = ca.jacobian(F, z).sparsity()
        self.sp_B = ca.jacobian(F, u).sparsity()
        self.sp_H = out[0][0].sparsity()  # stage Gauss-Newton block (sparser than the terminal one)
        self.sp_HN = out[1][0].sparsity()
        self.sp_S = Jsoft.sparsity()
        # constant (-dt on the integrator rows): the references enter the dynamics affinely
        z_trim = self.shooting_state(self.tp.x[list(self.states)], self.servo_rest @ self.tp.u,
                                     np.zeros(len(self.tracked)))
        p_trim = np.concatenate([np.zeros(3), [self.tp.altitude, 0.0, self.tp.Va, 0.0], self.target(self.tp.Va)[0]])
        self.dF_dpa = ca.Function("dfp", [z, u, p], [ca.jacobian(F, pa)])(z_trim, self.tp.u, p_trim).full()
        if not np.all(np.isfinite(self.dF_dpa)):
            raise ValueError("the reference sensitivity of the dynamics is not finite at the trim")

        def nz_of(M: Any, sp: ca.Sparsity) -> Any:
            M = ca.project(M, sp) if M.sparsity() != sp else M
            return ca.vertcat(*M.nonzeros()) if sp.nnz() else ca.SX(0, 1)

        H, g, Gp = out[0]
        stage = ca.Function(
            "nmpc_stage", [z, u, p],
            [ca.densify(F), nz_of(ca.jacobian(F, z), self.sp_A), nz_of(ca.jacobian(F, u), self.sp_B),
             nz_of(H, self.sp_H), ca.densify(g), ca.vec(ca.densify(Gp)), ca.densify(soft), nz_of(Jsoft, self.sp_S)])
        HN, gN, GpN = out[1]
        term = ca.Function("nmpc_term", [z, p], [nz_of(HN, self.sp_HN), ca.densify(gN), ca.vec(ca.densify(GpN)),
                                                  ca.densify(soft), nz_of(Jsoft, self.sp_S)])
        self.stage_lin = stage
        self.term_lin = term


def problem_key(model: Model, lin: Any, tp: TrimPoint, settings: Any) -> str:
    """Content hash of what compiled functions depend on (aircraft, trim, linearization, settings)."""
    h = hashlib.sha256()
    h.update(repr(model.aircraft).encode())
    h.update(repr(model.opts).encode())
    h.update(repr(settings).encode())
    for a in (tp.x, tp.u, lin.A, lin.B, lin.C, lin.D):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def stage_functions(prob: NMPCProblem, jit: bool) -> tuple[ca.Function, ca.Function]:
    """The stage and terminal linearization functions, compiled to C.

    Compiled once per stage definition (aircraft, trim, dt, weights: not the horizon) into a shared
    library cached on disk by content (:func:`fwctl.model.compile.compile_functions`, the cache of the
    plant and the EKF), so a second process (a Dask worker, a test session) loads it in milliseconds;
    without a C compiler the CasADi virtual machine evaluates them (about 5x slower).
    """
    st = prob.settings
    stage_def = (st.dt, st.substeps, st.weights, st.servo_model)
    key = "stage:" + problem_key(prob.model, prob.lin, prob.tp, stage_def) + str(jit)
    if key not in PROBLEM_CACHE:
        fns = [prob.stage_lin, prob.term_lin]
        if jit:
            fns = compiled_or_interpreted(fns, what="the NMPC's stage linearization")
        PROBLEM_CACHE[key] = tuple(fns)
    return PROBLEM_CACHE[key]


#: Outputs of :func:`prep_function`, in order: the Gauss-Newton Hessian blocks, gradients, reference
#: sensitivities, soft-constraint values and Jacobians of the N stages followed by the terminal node's, then
#: the stages' successors and dynamics Jacobians (grouped so that each QP block is one contiguous slice).
PREP_OUTPUTS: tuple[str, ...] = ("H", "HN", "g", "gN", "Gp", "GpN", "soft", "softN", "Gs", "GsN", "F", "Ja", "Jb")


def prep_function(prob: NMPCProblem, jit: bool) -> ca.Function:
    """``(Z (nz, N+1), U (nu, N), p (NP)) -> PREP_OUTPUTS`` (one call: the stages mapped, then the terminal node)."""
    stage, term = stage_functions(prob, jit)
    N = prob.N
    Z, U, P = ca.MX.sym("Z", prob.nz, N + 1), ca.MX.sym("U", prob.nu, N), ca.MX.sym("p", NP)
    F, Ja, Jb, H, g, Gp, soft, Gs = stage.map(N)(Z[:, :N], U, ca.repmat(P, 1, N))
    HN, gN, GpN, softN, GsN = term(Z[:, N], P)
    return ca.Function("nmpc_prep", [Z, U, P], [H, HN, g, gN, Gp, GpN, soft, softN, Gs, GsN, F, Ja, Jb],
                       ["Z", "U", "p"], list(PREP_OUTPUTS))


def dyn_function(prob: NMPCProblem, jit: bool) -> ca.Function:
    """The shooting interval ``(z, u, p) -> z_next`` (:attr:`NMPCProblem.f_dyn`), compiled to C (disk-cached)."""
    st = prob.settings
    stage_def = (st.dt, st.substeps, st.weights, st.servo_model)
    key = "dyn:" + problem_key(prob.model, prob.lin, prob.tp, stage_def) + str(jit)
    if key not in PROBLEM_CACHE:
        fn = prob.f_dyn
        if jit:
            fn = compiled_or_interpreted([fn], what="the NMPC's shooting interval")[0]
        PROBLEM_CACHE[key] = fn
    return PROBLEM_CACHE[key]


def warm_function(prob: NMPCProblem, jit: bool) -> ca.Function:
    """``(Ja (nnz(dF/dz) N), defect (nz N), gap (nz)) -> z (nz (N+1))``: the free response of the linearized
    dynamics, ``z_0 = gap``, ``z_{k+1} = A_k z_k + defect_k`` (the RTI's primal warm start), compiled to C.

    ``Ja`` holds the nonzeros of every stage's ``dF/dz`` as :func:`prep_function` returns them. In numpy the
    same recursion is 20 small matrix products a sample (~45 us of call overhead at N = 20).
    """
    N, nz, spA = prob.N, prob.nz, prob.sp_A
    key = f"warm:{N}:{nz}:" + hashlib.sha256(spA.serialize().encode()).hexdigest() + str(jit)
    if key not in PROBLEM_CACHE:
        na = spA.nnz()
        ja, d, gap = ca.SX.sym("ja", na * N), ca.SX.sym("d", nz * N), ca.SX.sym("gap", nz)
        z, out = gap, [gap]
        for k in range(N):
            z = ca.mtimes(ca.SX(spA, ja[k * na: (k + 1) * na]), z) + d[k * nz: (k + 1) * nz]
            out.append(z)
        fn = ca.Function("nmpc_warm", [ja, d, gap], [ca.vertcat(*out)], ["ja", "defect", "gap"], ["z"])
        if jit:
            fn = compiled_or_interpreted([fn], what="the NMPC's warm start")[0]
        PROBLEM_CACHE[key] = fn
    return PROBLEM_CACHE[key]


def stage_param(wind: FloatArray, ref_eff: FloatArray, xss: FloatArray) -> FloatArray:
    """Stage parameter vector (NP,) from wind (3) [m/s], references (4) and targets (ur, wr, theta)."""
    return np.concatenate([wind, ref_eff, xss]).astype(float)
