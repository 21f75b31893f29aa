"""Shared pieces of the linear designs (LQR and MPC): plant interface, subsystems, augmentation, simulator.

The weights and limits (``BrysonWeights``, ``ActuatorLimits``, ``ErrorLimits``) live in
:mod:`fwctl.design.linear_settings`.

Both :mod:`fwctl.design.lqr` and :mod:`fwctl.design.mpc` work on the same *augmented* discrete-time
model of a subsystem ("lon", "lat" or "full") of a linearization about trim:

* the ZOH discretization of the selected states / inputs of the continuous Jacobians ``(A, B)``;
* integrator states of the tracked-output errors, ``xi[k+1] = xi[k] + dt * (y_t[k] - r)`` with
  ``y_t = C_t dx + D_t du`` (forward-Euler sum of the error, which gives zero steady-state error);
* Bryson's-rule weights and the discrete algebraic Riccati solution (via :func:`control.dlqr`).

The linear model is duck-typed: anything with attributes ``A`` (12, 12), ``B`` (12, 4), ``C`` (ny, 12),
``D`` (ny, 4), ``x0`` (12,), ``u0`` (4,) and ``output_names`` (ny names, containing ``"pd"``, ``"va"``,
``"beta"`` and ``"chi"``) works, e.g. :class:`fwctl.model.linearize.LinearModel` or :class:`LinearPlant`.

Tracked outputs and their reference / observation indices:

============  ===================  ==============  ==============
tracked       model row            reference       observation
============  ===================  ==============  ==============
altitude      ``-C["pd"]``         Ref.ALTITUDE    ``-y[Obs.PD]``
course        ``C["chi"]``         Ref.COURSE      ``y[Obs.CHI]``
airspeed      ``C["va"]``          Ref.AIRSPEED    ``y[Obs.VA]``
sideslip      ``C["beta"]``        Ref.SIDESLIP    ``y[Obs.BETA]``
bank          ``C["phi"]``         (LQR's course   ``y[Obs.PHI]``
                                   loop command)
pitch         ``C["theta"]``       ``ref[4]``      ``y[Obs.THETA]``
                                   (TECS)
============  ===================  ==============  ==============

The attitude-command designs flown under TECS (:mod:`fwctl.design.tecs`) track the pitch instead of altitude and
airspeed, and pass TECS's throttle through: their reference is the Ref layout extended by the pitch command [rad]
and the throttle [-] (:data:`ATTITUDE_REF`, :data:`NREF_ATTITUDE` entries). Their longitudinal model
(:data:`LON_PITCH`, :func:`attitude_subsystem`) is the pitch attitude and rate (theta, q), as the PID's pitch
loop: it leaves out the altitude and the forward speed, which TECS manages through the pitch and the throttle (a
design that fed them back would fight the energy loop), and the vertical velocity w, whose equilibrium depends on
the speed the model lacks (with w the LQR's optimum fed the angle of attack back nose-up, 0.1 rad of elevator per
m/s of w on the Aerosonde, relaxing its static stability). Measured in the moderate gust rejection (altitude RMS,
LQR / MPC): Aerosonde 0.69 / 0.72 m on (theta, q), 0.61 / 0.60 m on (w, theta, q); Cessna 1.52 / 1.52 m and
1.52 / 1.51 m (the PID: 0.77 and 1.61 m).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fwctl.design.linear_settings import BrysonWeights
from fwctl.design.protocol import Ref
from fwctl.design.servo_model import ServoDynamics
from fwctl.model.frames import wrap_pi
from fwctl.model.state import INPUT_NAMES, NOBS, NU, NX, OUTPUT_NAMES, Ctrl, Obs, X

__all__ = [
    "TRACKED",
    "TRACKED_REF",
    "LinearSystemLike",
    "LinearPlant",
    "air_data_rows",
    "load_seed001_plant",
    "without_dead_rudder",
    "Subsystem",
    "LON",
    "LAT",
    "LON_PITCH",
    "ATTITUDE_REF",
    "NREF_ATTITUDE",
    "attitude_subsystem",
    "tracked_rows",
    "ignorable_states",
    "subsystem",
    "c2d_zoh",
    "AugmentedModel",
    "augment",
    "state_deviation",
    "tracking_errors",
    "conditional_integrate",
    "LinearSimulator",
    "trim_air_data",
    "checked_step_inputs",
    "load_step_inputs",
]

FloatArray = NDArray[np.float64]

TRACKED: tuple[str, ...] = ("altitude", "course", "airspeed", "sideslip")
#: Reference index of each tracked output.
TRACKED_REF: dict[str, int] = {
    "altitude": int(Ref.ALTITUDE),
    "course": int(Ref.COURSE),
    "airspeed": int(Ref.AIRSPEED),
    "sideslip": int(Ref.SIDESLIP),
}
_ANGLE_STATES = (int(X.PHI), int(X.THETA), int(X.PSI))
#: Indices of the pitch command [rad] and the throttle [-] in the reference of an attitude-command design.
ATTITUDE_REF: dict[str, int] = {"pitch": 4, "throttle": 5}
#: Length of that reference (the Ref layout, then the pitch command and the throttle).
NREF_ATTITUDE = 6


class LinearSystemLike(Protocol):
    """Duck-typed linear model about trim (the fields of ``fwctl.model.linearize.LinearModel``)."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    x0: FloatArray
    u0: FloatArray
    output_names: tuple[str, ...]


@dataclass(frozen=True)
class LinearPlant:
    """Minimal linear model about trim (same fields as ``fwctl.model.linearize.LinearModel``).

    Attributes
    ----------
    A : ndarray, shape (NX, NX)
        Continuous-time state Jacobian [1/s] in the :class:`~fwctl.model.state.X` layout.
    B : ndarray, shape (NX, NU)
        Continuous-time input Jacobian in the :class:`~fwctl.model.state.Ctrl` layout.
    C : ndarray, shape (ny, NX)
        Output Jacobian, rows named by ``output_names``.
    D : ndarray, shape (ny, NU)
        Output feedthrough.
    x0 : ndarray, shape (NX,)
        Trim state.
    u0 : ndarray, shape (NU,)
        Trim input.
    output_names : tuple of str
        Name of each output row.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    x0: FloatArray
    u0: FloatArray
    output_names: tuple[str, ...] = OUTPUT_NAMES

    def __post_init__(self) -> None:
        for name, shape in (("A", (NX, NX)), ("B", (NX, NU)), ("x0", (NX,)), ("u0", (NU,))):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise ValueError(f"LinearPlant.{name} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, name, arr)
        C = np.asarray(self.C, dtype=float)
        D = np.asarray(self.D, dtype=float)
        ny = len(self.output_names)
        if C.shape != (ny, NX) or D.shape != (ny, NU):
            raise ValueError(f"C, D must be ({ny}, {NX}) and ({ny}, {NU}), got {C.shape} and {D.shape}")
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)
        for name in ("A", "B", "C", "D", "x0", "u0"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"LinearPlant.{name} has non-finite entries")


def air_data_rows(x0: FloatArray) -> dict[str, FloatArray]:
    """Output rows (1, NX) of alpha, beta, gamma, chi and Va linearized about a wings-level, no-wind trim.

    Parameters
    ----------
    x0 : ndarray, shape (NX,)
        Trim state; only u, v, w, theta, psi are used.

    Returns
    -------
    dict of str to ndarray, shape (NX,)
        ``alpha = atan2(w, u)``, ``beta = asin(v / Va)``, ``gamma = theta - alpha``,
        ``chi = psi + beta`` (valid for small bank), ``va = |(u, v, w)|``.
    """
    u, v, w = float(x0[X.U]), float(x0[X.V]), float(x0[X.W])
    va = math.sqrt(u * u + v * v + w * w)
    if va <= 0.0:
        raise ValueError("trim airspeed must be positive")
    rows = {k: np.zeros(NX) for k in ("alpha", "beta", "gamma", "chi", "va")}
    den = u * u + w * w
    rows["alpha"][X.U], rows["alpha"][X.W] = -w / den, u / den
    rows["va"][[X.U, X.V, X.W]] = np.array([u, v, w]) / va
    c = 1.0 / (va * math.sqrt(max(1.0 - (v / va) ** 2, 1e-12)))
    rows["beta"][[X.U, X.V, X.W]] = c * (np.array([0.0, 1.0, 0.0]) - v * np.array([u, v, w]) / va**2)
    rows["gamma"][X.THETA] = 1.0
    rows["gamma"] -= rows["alpha"]
    rows["chi"][X.PSI] = 1.0
    rows["chi"] += rows["beta"]
    return rows


def load_seed001_plant(path: Path | str) -> LinearPlant:
    """Build the Cessna 172 linear plant from seed 001's A / B (docs/seed-notes.md section 3.7, in the tests' table).

    The table's state order (x, y, z, phi, theta, psi, u, v, w, p, q, r) is permuted to the fwctl
    :class:`~fwctl.model.state.X` layout; the output matrix is built for ``OUTPUT_NAMES`` with the 12 states
    followed by the air-data rows of :func:`air_data_rows` and a zero density row.

    Parameters
    ----------
    path : path-like
        TOML file with ``[meta] x0, u0`` and ``[matrices] A, B`` in the seed order.
    """
    raw = tomllib.loads(Path(path).read_text())
    seed_order = ("pn", "pe", "pd", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
    perm = np.array([seed_order.index(name) for name in (m.name.lower() for m in X)])
    A_seed = np.asarray(raw["matrices"]["A"], dtype=float)
    B_seed = np.asarray(raw["matrices"]["B"], dtype=float)
    x0 = np.asarray(raw["meta"]["x0"], dtype=float)[perm]
    rows = air_data_rows(x0)
    C = np.vstack([np.eye(NX)] + [rows[k][None, :] for k in ("alpha", "beta", "gamma", "chi", "va")]
                  + [np.zeros((1, NX))])
    return LinearPlant(A=A_seed[np.ix_(perm, perm)], B=B_seed[perm, :], C=C, D=np.zeros((C.shape[0], NU)),
                       x0=x0, u0=np.asarray(raw["meta"]["u0"], dtype=float), output_names=OUTPUT_NAMES)


@dataclass(frozen=True)
class Subsystem:
    """Selected states, inputs and tracked outputs of a decoupled (or the full) design."""

    name: str
    states: tuple[int, ...]
    inputs: tuple[int, ...]
    tracked: tuple[str, ...]


LON = Subsystem("lon", (int(X.PD), int(X.U), int(X.W), int(X.THETA), int(X.Q)),
                (int(Ctrl.ELEVATOR), int(Ctrl.THROTTLE)), ("altitude", "airspeed"))
LAT = Subsystem("lat", (int(X.V), int(X.PHI), int(X.PSI), int(X.P), int(X.R)),
                (int(Ctrl.AILERON), int(Ctrl.RUDDER)), ("course", "sideslip"))
#: The attitude-command longitudinal block (under TECS): the pitch attitude and rate (theta, q), the elevator, the
#: pitch tracked; the throttle is TECS's, passed through (module docstring: why not w and u).
LON_PITCH = Subsystem("lon_pitch", (int(X.THETA), int(X.Q)), (int(Ctrl.ELEVATOR),), ("pitch",))


def attitude_subsystem(lin: LinearSystemLike) -> Subsystem:
    """The coupled attitude-command selection (the MPC under TECS): every state but pn, pe, the altitude, the forward
    and the vertical velocity (as :data:`LON_PITCH`); elevator, aileron and rudder; pitch, course and sideslip tracked
    (:func:`without_dead_rudder`). Without w the model has no angle of attack: the MPC's soft alpha bound
    (:func:`fwctl.design.mpc_qp.soft_rows`) is left out, as the PID has none; TECS's pitch limit and underspeed
    protection bound the manoeuvre."""
    drop = set(ignorable_states(lin)) | {int(X.PD), int(X.U), int(X.W)}
    states = tuple(i for i in range(NX) if i not in drop)
    sub = Subsystem("attitude", states, (int(Ctrl.ELEVATOR), int(Ctrl.AILERON), int(Ctrl.RUDDER)),
                    ("pitch", "course", "sideslip"))  # fmt: skip
    return without_dead_rudder(lin, sub)


def tracked_rows(lin: LinearSystemLike, tracked: tuple[str, ...]) -> tuple[FloatArray, FloatArray]:
    """Rows of C and D (full state / input width) for the tracked outputs (see module table)."""
    names = tuple(lin.output_names)
    src = {"altitude": ("pd", -1.0), "course": ("chi", 1.0), "airspeed": ("va", 1.0),
           "sideslip": ("beta", 1.0), "bank": ("phi", 1.0), "pitch": ("theta", 1.0)}
    Cr, Dr = [], []
    for t in tracked:
        if t not in src:
            raise ValueError(f"unknown tracked output {t!r}; choose from {TRACKED + ('bank', 'pitch')}")
        row, sign = src[t]
        if row not in names:
            raise ValueError(f"the linear model has no output {row!r} (needed to track {t})")
        i = names.index(row)
        Cr.append(sign * np.asarray(lin.C, dtype=float)[i])
        Dr.append(sign * np.asarray(lin.D, dtype=float)[i])
    return np.array(Cr), np.array(Dr)


def ignorable_states(lin: LinearSystemLike) -> tuple[int, ...]:
    """States with an all-zero A column that no tracked output reads (pn, pe for a flat-earth model)."""
    C_t, _ = tracked_rows(lin, TRACKED)
    A = np.asarray(lin.A, dtype=float)
    return tuple(i for i in range(NX) if not np.any(A[:, i]) and not np.any(C_t[:, i]))


def subsystem(lin: LinearSystemLike, model: str) -> Subsystem:
    """The ``"lon"``, ``"lat"``, ``"full"`` (all non-ignorable states, all inputs) or ``"attitude"``
    (:func:`attitude_subsystem`) selection.

    Without a rudder (its column of B is zero, e.g. a flying wing) the rudder is dropped from the inputs and
    the sideslip from the tracked outputs (:func:`without_dead_rudder`).
    """
    if model == "lon":
        sub = LON
    elif model == "lat":
        sub = LAT
    elif model == "full":
        ign = ignorable_states(lin)
        sub = Subsystem("full", tuple(i for i in range(NX) if i not in ign), tuple(range(NU)), TRACKED)
    elif model == "attitude":
        return attitude_subsystem(lin)
    else:
        raise ValueError(f"unknown model {model!r}; choose 'lon', 'lat', 'full' or 'attitude'")
    return without_dead_rudder(lin, sub)


def without_dead_rudder(lin: LinearSystemLike, sub: Subsystem) -> Subsystem:
    """``sub`` without the rudder input and the sideslip output when the rudder has no effect (zero B column).

    An aircraft without rudder (a flying wing such as the X8) cannot hold a sideslip at will; designing
    for it would make the steady-state target map singular.
    """
    r = int(Ctrl.RUDDER)
    if r not in sub.inputs or np.any(np.asarray(lin.B, dtype=float)[:, r]):
        return sub
    return Subsystem(sub.name, sub.states, tuple(i for i in sub.inputs if i != r),
                     tuple(t for t in sub.tracked if t != "sideslip"))  # fmt: skip


def c2d_zoh(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretization via the matrix exponential of ``[[A, B], [0, 0]] dt``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Continuous state matrix [1/s].
    B : ndarray, shape (n, m)
        Continuous input matrix.
    dt : float
        Sample period [s].

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n, m)
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class AugmentedModel:
    """Discrete augmented model ``z = (dx, xi)`` of one subsystem, its weights and Riccati solution.

    ``dx`` is the deviation of the subsystem's ``nm`` measured states followed by its ``ni`` internal states
    (servos, command memory; :attr:`internal`), ``nx = nm + ni``.

    Attributes
    ----------
    sub : Subsystem
        The selection (state / input indices in the full layouts and the tracked outputs).
    dt : float
        Sample period [s].
    Ad : ndarray, shape (nz, nz)
        Augmented discrete state matrix, ``nz = nx + nt``.
    Bd : ndarray, shape (nz, nu)
        Augmented discrete input matrix.
    E : ndarray, shape (nz, nt)
        Reference input: ``z[k+1] = Ad z[k] + Bd du[k] + E r`` (``E = [0; -dt I]``).
    Ct, Dt : ndarray, shapes (nt, nx), (nt, nu)
        Tracked outputs ``y_t = Ct dx + Dt du`` (deviations; the internal states' columns are zero).
    Q : ndarray, shape (nz, nz)
        State weight (states, ``Ct' Qy Ct`` and integrals).
    R : ndarray, shape (nu, nu)
        Input weight.
    Rd : ndarray, shape (nu, nu)
        Input-increment weight (MPC only).
    P : ndarray, shape (nz, nz)
        Discrete Riccati solution (terminal cost).
    K : ndarray, shape (nu, nz)
        LQR gain, ``du = du_ss - K (z - z_ss)``.
    T : ndarray, shape (nx + nu, nt)
        Steady-state target map ``(dx_ss, du_ss) = T r``.
    x0, u0 : ndarray, shapes (nm,), (nu,)
        Trim values of the selected (measured) states and inputs.
    internal : tuple of str
        Names of the model's internal states, after the ``nm`` measured ones in ``dx``: the servo states and
        the command memory of the computation delay (:func:`augment`); the controller predicts them with the
        model's own rows (:attr:`Ai`, :attr:`Bi`) from the commands it issues. Empty without servo and delay.
    """

    sub: Subsystem
    dt: float
    Ad: FloatArray
    Bd: FloatArray
    E: FloatArray
    Ct: FloatArray
    Dt: FloatArray
    Q: FloatArray
    R: FloatArray
    Rd: FloatArray
    P: FloatArray
    K: FloatArray
    T: FloatArray
    x0: FloatArray
    u0: FloatArray
    internal: tuple[str, ...] = ()

    @property
    def nm(self) -> int:
        """Number of measured states (``sub.states``)."""
        return len(self.sub.states)

    @property
    def ni(self) -> int:
        """Number of internal (predicted) states."""
        return len(self.internal)

    @property
    def nx(self) -> int:
        """Number of model states: measured, then internal."""
        return len(self.sub.states) + len(self.internal)

    @property
    def Ai(self) -> FloatArray:
        """Predictor of the internal states, ``w[k+1] = Ai w[k] + Bi du[k]``: their rows of ``Ad``, (ni, ni)."""
        return self.Ad[self.nm : self.nx, self.nm : self.nx]

    @property
    def Bi(self) -> FloatArray:
        """Their rows of ``Bd``, (ni, nu)."""
        return self.Bd[self.nm : self.nx]

    @property
    def nu(self) -> int:
        return len(self.sub.inputs)

    @property
    def nt(self) -> int:
        return len(self.sub.tracked)

    @property
    def nz(self) -> int:
        return self.nx + self.nt

    def target(self, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Augmented steady state ``z_ss = (dx_ss, 0)`` and input ``du_ss`` for reference deviation r."""
        xu = self.T @ r
        return np.concatenate([xu[: self.nx], np.zeros(self.nt)]), xu[self.nx:]


def augment(lin: LinearSystemLike, dt: float, sub: Subsystem, weights: BrysonWeights, *,
            servo: ServoDynamics | None = None, delay: bool = False) -> AugmentedModel:
    """Discretize, augment with output-error integrators, weight and solve the DARE for one subsystem.

    With ``servo`` the model's inputs are the servo commands (the servo states follow the measured states in
    ``dx``); with ``delay`` each command acts one sample late (``u_applied[k] = u_cmd[k - 1]``: one memory
    state ``pending_<input>`` per input, as the harness's ``compute_delay`` flies it). These internal states are
    not weighted; the controller predicts them (:attr:`AugmentedModel.Ai`).

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim.
    dt : float
        Controller sample period [s].
    sub : Subsystem
        States, inputs and tracked outputs to design for.
    weights : BrysonWeights
        Maximum acceptable deviations.
    servo : ServoDynamics, optional
        Servo dynamics of the inputs (:mod:`fwctl.design.servo_model`); None: the inputs act directly.
    delay : bool
        One sample of computation delay on every input.

    Raises
    ------
    ValueError
        If the tracked outputs cannot all be held at arbitrary values in steady state, or the Riccati
        equation has no stabilizing solution.
    """
    si, ui = np.array(sub.states), np.array(sub.inputs)
    A = np.asarray(lin.A, dtype=float)[np.ix_(si, si)]
    B = np.asarray(lin.B, dtype=float)[np.ix_(si, ui)]
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("the linear model has non-finite A or B entries")
    nm, nu = len(si), len(ui)
    internal: list[str] = []
    if servo is not None:  # x' = A x + B (Cs xs + Ds c), xs' = As xs + Bs c
        As, Bs, Cs, Ds, names = servo.continuous(tuple(sub.inputs))
        ns = As.shape[0]
        A = np.block([[A, B @ Cs], [np.zeros((ns, nm)), As]])
        B = np.vstack([B @ Ds, Bs])
        internal += names
    Ad, Bd = c2d_zoh(A, B, dt)
    if delay:  # the model input is held one sample in the memory states before it acts
        n = Ad.shape[0]
        Ad = np.block([[Ad, Bd], [np.zeros((nu, n + nu))]])
        Bd = np.vstack([np.zeros((n, nu)), np.eye(nu)])
        internal += [f"pending_{INPUT_NAMES[i]}" for i in ui]
    C_full, D_full = tracked_rows(lin, sub.tracked)
    Ct = np.hstack([C_full[:, si], np.zeros((len(sub.tracked), len(internal)))])
    Dt = D_full[:, ui]
    nx, nt = nm + len(internal), len(sub.tracked)
    nz = nx + nt
    Aa = np.zeros((nz, nz))
    Aa[:nx, :nx] = Ad
    Aa[nx:, :nx] = dt * Ct
    Aa[nx:, nx:] = np.eye(nt)
    Ba = np.vstack([Bd, dt * Dt])
    E = np.vstack([np.zeros((nx, nt)), -dt * np.eye(nt)])

    Qx = np.diag(np.concatenate([weights.state_weights()[si], np.zeros(len(internal))]))
    Qx = Qx + Ct.T @ np.diag(weights.output_weights(sub.tracked)) @ Ct
    Qx = 0.5 * (Qx + Qx.T)  # Ct' W Ct is symmetric only to round-off for some weights; dlqr insists on symmetry
    Q = np.zeros((nz, nz))
    Q[:nx, :nx] = Qx
    Q[nx:, nx:] = np.diag(weights.integral_weights(sub.tracked))
    R = np.diag(weights.input_weights()[ui])
    Rd = np.diag(weights.rate_weights(dt)[ui])
    if np.any(np.diag(R) <= 0.0):
        raise ValueError("every input needs a finite Bryson deviation (R must be positive definite)")

    M = np.block([[Ad - np.eye(nx), Bd], [Ct, Dt]])
    rhs = np.vstack([np.zeros((nx, nt)), np.eye(nt)])
    T, *_ = np.linalg.lstsq(M, rhs, rcond=None)
    if not np.allclose(M @ T, rhs, atol=1e-8):
        raise ValueError(f"{sub.name}: the tracked outputs {sub.tracked} cannot be held independently "
                         "in steady state with the selected inputs")
    try:
        K, P, _ = control.dlqr(Aa, Ba, Q, R)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ValueError(f"{sub.name}: the discrete Riccati equation has no stabilizing solution "
                         f"({exc})") from exc
    x0 = np.asarray(lin.x0, dtype=float)[si]
    u0 = np.asarray(lin.u0, dtype=float)[ui]
    return AugmentedModel(sub=sub, dt=float(dt), Ad=Aa, Bd=Ba, E=E, Ct=Ct, Dt=Dt, Q=Q, R=R, Rd=Rd,
                          P=np.asarray(P), K=np.asarray(K), T=T, x0=x0, u0=u0, internal=tuple(internal))


def state_deviation(y: FloatArray, x0: FloatArray) -> FloatArray:
    """State deviation ``y[:NX] - x0`` (NX,), with the Euler-angle deviations wrapped to (-pi, pi]."""
    dx = np.asarray(y[:NX], dtype=float) - x0
    dx[list(_ANGLE_STATES)] = wrap_pi(dx[list(_ANGLE_STATES)])
    return dx


def tracking_errors(y: FloatArray, ref: FloatArray, tracked: tuple[str, ...]) -> FloatArray:
    """Measured tracking errors ``e = y_t - ref`` (course error wrapped to (-pi, pi]).

    Parameters
    ----------
    y : ndarray, shape (NOBS,)
        Observation in the :class:`~fwctl.model.state.Obs` layout.
    ref : ndarray, shape (NREF,) or (NREF_ATTITUDE,)
        Absolute reference in the :class:`~fwctl.design.protocol.Ref` layout [m, rad, m/s, rad] (then the pitch
        command [rad] and the throttle for ``"pitch"``: :data:`ATTITUDE_REF`).
    tracked : tuple of str
        Which tracked outputs, in order.
    """
    out = np.empty(len(tracked))
    for j, t in enumerate(tracked):
        if t == "pitch":
            out[j] = wrap_pi(float(y[Obs.THETA]) - float(ref[ATTITUDE_REF["pitch"]]))
            continue
        r = float(ref[TRACKED_REF[t]])
        if t == "altitude":
            out[j] = -float(y[Obs.PD]) - r
        elif t == "airspeed":
            out[j] = float(y[Obs.VA]) - r
        elif t == "course":
            out[j] = wrap_pi(float(y[Obs.CHI]) - r)
        else:
            out[j] = float(y[Obs.BETA]) - r
    return out


def conditional_integrate(xi: FloatArray, e: FloatArray, dt: float, Ki: FloatArray,
                          sat_sign: FloatArray) -> FloatArray:
    """Anti-windup by conditional integration of the tracking-error integrators.

    Component j integrates ``xi_j += dt e_j`` unless an input i that is saturated (``sat_sign[i]`` = +1 at
    its upper, -1 at its lower limit, 0 free) would be pushed further into saturation by the integral
    term of the linear law ``du = -Ki xi``, i.e. unless ``sat_sign[i] * (-Ki[i, j] dt e_j) > 0``.

    Parameters
    ----------
    xi : ndarray, shape (nt,)
        Integrator states [output unit * s].
    e : ndarray, shape (nt,)
        Tracking errors ``y - r``.
    dt : float
        Sample period [s].
    Ki : ndarray, shape (nu, nt)
        Integral part of the LQR gain.
    sat_sign : ndarray, shape (nu,)
        Saturation side of each input.
    """
    step = dt * e
    push = sat_sign[:, None] * (-Ki * step[None, :])
    blocked = np.any(push > 0.0, axis=0)
    return xi + np.where(blocked, 0.0, step)


class LinearSimulator:
    """Exact (ZOH) discrete simulation of the full 12-state linear plant, observed in the Obs layout.

    Used by tests and benchmarks as a fast stand-in for the nonlinear plant. Air data are the
    linearized outputs about the trim values of :func:`trim_air_data` (no wind).

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linear model about trim.
    dt : float
        Sample period [s].
    """

    def __init__(self, lin: LinearSystemLike, dt: float) -> None:
        self.x0 = np.asarray(lin.x0, dtype=float)
        self.u0 = np.asarray(lin.u0, dtype=float)
        self.Ad, self.Bd = c2d_zoh(np.asarray(lin.A, dtype=float), np.asarray(lin.B, dtype=float), dt)
        names = tuple(lin.output_names)
        C, D = np.asarray(lin.C, dtype=float), np.asarray(lin.D, dtype=float)
        self._rows = {k: (C[names.index(k)], D[names.index(k)]) for k in ("va", "alpha", "beta", "chi")}
        self._y0 = trim_air_data(self.x0)
        self.dx = np.zeros(NX)
        self.du = np.zeros(NU)

    def reset(self, dx0: FloatArray | None = None) -> None:
        """Start from trim plus ``dx0`` (NX,)."""
        self.dx = np.zeros(NX) if dx0 is None else np.asarray(dx0, dtype=float).copy()
        self.du = np.zeros(NU)

    def observe(self) -> FloatArray:
        """Observation (NOBS,) of the current state (states, Va, alpha, beta, chi)."""
        y = np.empty(NX + 4)
        y[:NX] = self.x0 + self.dx
        for k, idx in (("va", Obs.VA), ("alpha", Obs.ALPHA), ("beta", Obs.BETA), ("chi", Obs.CHI)):
            c, d = self._rows[k]
            y[idx] = self._y0[k] + c @ self.dx + d @ self.du
        y[[Obs.PHI, Obs.THETA, Obs.PSI, Obs.CHI]] = wrap_pi(y[[Obs.PHI, Obs.THETA, Obs.PSI, Obs.CHI]])
        return y

    def step(self, u: FloatArray) -> None:
        """Advance one sample with absolute input ``u`` (NU,) held constant."""
        self.du = np.asarray(u, dtype=float) - self.u0
        self.dx = self.Ad @ self.dx + self.Bd @ self.du


def trim_air_data(x0: FloatArray) -> dict[str, float]:
    """Trim airspeed [m/s], alpha, beta and course [rad] of a no-wind trim state x0 (NX,)."""
    u, v, w = float(x0[X.U]), float(x0[X.V]), float(x0[X.W])
    va = math.sqrt(u * u + v * v + w * w)
    beta = math.asin(v / va)
    return {"va": va, "alpha": math.atan2(w, u), "beta": beta, "chi": float(wrap_pi(float(x0[X.PSI]) + beta))}


def load_step_inputs(y: Any, ref: Any, y_mv: memoryview, r_mv: memoryview, yb: FloatArray, rb: FloatArray) -> None:
    """Copy a step's observation and reference into a compiled law's input buffers ``yb`` (NOBS,) and ``rb`` (4,),
    or (NREF_ATTITUDE,) for an attitude-command law, through their memoryviews ``y_mv``, ``r_mv`` (a memcpy for
    float64 vectors of those lengths); anything else is converted and checked by :func:`checked_step_inputs` first.

    Raises
    ------
    ValueError
        On a wrong shape or a non-finite value (of an input that needed converting).
    """
    try:
        y_mv[:] = memoryview(y)
        r_mv[:] = memoryview(ref)
    except (TypeError, ValueError):
        yc, rc = checked_step_inputs(y, ref)
        if yc.shape != (NOBS,) or rc.shape != rb.shape:
            raise ValueError(f"y needs the Obs layout ({NOBS},) and ref the layout {rb.shape} of the law (the Ref "
                             f"layout (4,), an attitude-command law's ({NREF_ATTITUDE},)); got {yc.shape}, "
                             f"{rc.shape}") from None  # fmt: skip
        yb[:] = yc
        rb[:] = rc


def checked_step_inputs(y: Any, ref: Any) -> tuple[FloatArray, FloatArray]:
    """Validate a controller step's observation (Obs layout, (16,)) and reference (Ref layout, (4,)).

    Raises
    ------
    ValueError
        On a wrong shape or a non-finite value.
    """
    y = np.asarray(y, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if y.ndim != 1 or ref.ndim != 1 or y.shape[0] < NX + 4 or ref.shape[0] < 4:
        raise ValueError(f"y needs the Obs layout (16,) and ref the Ref layout (4,); got {y.shape}, {ref.shape}")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(ref))):
        raise ValueError("non-finite observation or reference")
    return y, ref
