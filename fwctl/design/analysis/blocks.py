"""The controller blocks of :mod:`fwctl.design.analysis.loops`: each design's law as an exact linear difference
equation at its sample period, with named signals (deviations from trim, SI units and radians).

* :func:`pid_blocks`: the PID cascade (outer and inner loops) in its altitude hold zone, small-signal.
* :func:`lqr_block`, :func:`course_block`: an LQR block with its integrators; the outer course loop.
* :func:`mpc_affine_law`, :func:`mpc_block`: the MPC's exact unconstrained equivalent and its block.
* :func:`airspeed_filter_block`: the complementary airspeed filter the designs read the airspeed through.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilter, filter_step
from fwctl.design.linear_common import AugmentedModel, trim_air_data
from fwctl.design.lqr import CourseLoop
from fwctl.design.mpc import LinearMPC
from fwctl.design.pid import PIDController
from fwctl.design.pid_law import CONSTS, NC, NS, STATE, inner_loops, outer_loops
from fwctl.design.protocol import Ref
from fwctl.model.frames import CASADI, SCALAR, mat_vec, rotation_body_to_ned
from fwctl.model.state import INPUT_NAMES, NOBS, STATE_NAMES, Obs, X

__all__ = [
    "AffineLaw",
    "pid_blocks",
    "lqr_block",
    "course_block",
    "airspeed_filter_block",
    "mpc_affine_law",
    "mpc_block",
    "reading_filtered",
]

FloatArray = NDArray[np.float64]

#: Tracked output -> (measured signal, sign, reference input): the bank is tracked against the course loop's phi_c.
_TRACKED_SIGNAL = {"altitude": ("pd", -1.0, "altitude_ref"), "course": ("chi", 1.0, "course_ref"),
                   "airspeed": ("va", 1.0, "airspeed_ref"), "sideslip": ("beta", 1.0, "sideslip_ref"),
                   "bank": ("phi", 1.0, "phi_c")}  # fmt: skip


# -- a small writer of difference equations over named states and inputs -----------------------------------
class _Eqs:
    """Rows ``[states | inputs]`` of a discrete system written as named equations."""

    def __init__(self, states: Sequence[str], inputs: Sequence[str]) -> None:
        self.states, self.inputs = tuple(states), tuple(inputs)
        self.width = len(self.states) + len(self.inputs)

    def x(self, name: str) -> FloatArray:
        v = np.zeros(self.width)
        v[self.states.index(name)] = 1.0
        return v

    def u(self, name: str) -> FloatArray:
        v = np.zeros(self.width)
        v[len(self.states) + self.inputs.index(name)] = 1.0
        return v

    def zero(self) -> FloatArray:
        return np.zeros(self.width)

    def system(
        self, nxt: Mapping[str, FloatArray], out: Mapping[str, FloatArray], dt: float, name: str
    ) -> control.StateSpace:
        ns = len(self.states)
        if set(nxt) != set(self.states):
            raise RuntimeError(f"internal error: {name}: next-state equations {sorted(nxt)} != states")
        M = np.array([nxt[s] for s in self.states]).reshape(ns, self.width)
        O = np.array([out[o] for o in out]).reshape(len(out), self.width)  # noqa: E741
        return control.ss(M[:, :ns], M[:, ns:], O[:, :ns], O[:, ns:], dt, states=list(self.states),
                          inputs=list(self.inputs), outputs=list(out), name=name)  # fmt: skip


# -- PID: the law's Jacobians at the operating point ----------------------------------------------------------
#: Outer block: state name -> law state; input name -> (argument, index) of :func:`fwctl.design.pid_law.outer_loops`.
_OUTER_STATES = {"pre_chi": "chi_f", "int_chi": "I_chi", "pre_h": "h_f", "int_h": "I_h", "pre_va": "Va_f",
                 "int_va": "I_V"}  # fmt: skip
_OUTER_INPUTS = {
    "course_ref": ("ref", Ref.COURSE),
    "altitude_ref": ("ref", Ref.ALTITUDE),
    "airspeed_ref": ("ref", Ref.AIRSPEED),
    "chi": ("y", Obs.CHI),
    "pd": ("y", Obs.PD),
    "va": ("y", Obs.VA),
    "u": ("y", Obs.U),  # the vertical-speed damping's kinematic h_dot
    "v": ("y", Obs.V),
    "w": ("y", Obs.W),
    "phi": ("y", Obs.PHI),
    "theta": ("y", Obs.THETA),
}
#: Filter states present only when their filter is on (blend factor < 1): the throttle low-pass (outer), the
#: derivative roll-off of the body rates (inner).
_THROTTLE_STATES = {"lp_throttle": "delta_t"}
_ROLLOFF_STATES = {"rolloff_p": "p_f", "rolloff_q": "q_f", "rolloff_r": "r_f"}
_OUTER_OUTPUTS = ("phi_c", "theta_c", "delta_t")
#: Inner block (the rudder loop's states and inputs by mode); ``cmd`` = (phi_c, theta_c, delta_t, beta_c).
_INNER_STATES = {"int_phi": "I_phi", "phi_m": "phi_m", "phi_m_dot": "phi_m_dot"}
_RUDDER_STATES = {True: {"washout_r": "r_lp"}, False: {"pre_beta": "beta_f", "int_beta": "I_beta"}}
_INNER_INPUTS = {"phi_c": ("cmd", 0), "theta_c": ("cmd", 1), "phi": ("y", Obs.PHI), "theta": ("y", Obs.THETA),
                 "p": ("y", Obs.P), "q": ("y", Obs.Q), "r": ("y", Obs.R)}  # fmt: skip
_RUDDER_INPUTS = {True: {}, False: {"sideslip_ref": ("cmd", 3), "beta": ("y", Obs.BETA)}}
_INNER_OUTPUTS = ("delta_e", "delta_a", "delta_r")
#: Constants that bound the law (clips, slew limit, hold band): lifted to +-inf for the small-signal blocks.
_UNBOUNDED = {"lo_e": -math.inf, "lo_a": -math.inf, "lo_r": -math.inf, "lo_t": -math.inf, "hi_e": math.inf,
              "hi_a": math.inf, "hi_r": math.inf, "hi_t": math.inf, "phi_max": math.inf, "theta_max": math.inf,
              "dphi": math.inf, "h_hold": math.inf, "du_e": math.inf, "du_a": math.inf, "du_r": math.inf,
              "du_t": math.inf}  # fmt: skip


@functools.cache
def _pid_jacobians() -> tuple[ca.Function, ca.Function]:
    """``outer(s, y, ref, c)`` and ``inner(s, y, cmd, c)``: the Jacobians ``d(s', out) / d(s, y, ref|cmd)`` of
    :func:`fwctl.design.pid_law.outer_loops` and :func:`~fwctl.design.pid_law.inner_loops` (built once)."""
    sv, yv, rv, mv, cv = (ca.SX.sym(n, k) for n, k in (("s", NS), ("y", NOBS), ("ref", 4), ("cmd", 4), ("c", NC)))
    c = {k: cv[i] for i, k in enumerate(CONSTS)}
    y = [yv[i] for i in range(NOBS)]
    s = {k: sv[i] for i, k in enumerate(STATE)}
    out = outer_loops(s, y, [rv[i] for i in range(4)], c, CASADI)
    J = ca.jacobian(ca.vertcat(*(s[k] for k in STATE), *out), ca.vertcat(sv, yv, rv))
    outer = ca.Function("pid_outer_jacobian", [sv, yv, rv, cv], [J])
    s = {k: sv[i] for i, k in enumerate(STATE)}
    u = inner_loops(s, y, mv[0], mv[1], mv[2], mv[3], c, CASADI)
    J = ca.jacobian(ca.vertcat(*(s[k] for k in STATE), *u), ca.vertcat(sv, yv, mv))
    return outer, ca.Function("pid_inner_jacobian", [sv, yv, mv, cv], [J])


def _linear_block(
    J: FloatArray,
    states: Mapping[str, str],
    inputs: Mapping[str, tuple[str, int]],
    outputs: Sequence[str],
    args: Sequence[tuple[str, int]],
    dt: float,
    name: str,
) -> control.StateSpace:
    """The block of rows ``(s', out)`` and columns ``(s, *args)`` of a law Jacobian, for the named states and inputs.

    Every column left out (the law's other states and inputs) must be zero in the block's rows: what the block
    leaves out does not act on it at the operating point.
    """
    cols = {("s", i): i for i in range(NS)}
    off = NS
    for arg, n in args:
        cols |= {(arg, i): off + i for i in range(n)}
        off += n
    rows = [STATE.index(k) for k in states.values()] + [NS + i for i in range(len(outputs))]
    xc = [STATE.index(k) for k in states.values()]
    uc = [cols[a] for a in inputs.values()]
    Jb = J[rows]
    rest = np.delete(Jb, xc + uc, axis=1)
    if np.any(np.abs(rest) > 1e-12 * max(1.0, float(np.max(np.abs(Jb))))):
        raise RuntimeError(f"internal error: the PID law's {name} loops depend on signals their block leaves out")
    ns = len(states)
    return control.ss(Jb[:ns, xc], Jb[:ns, uc], Jb[ns:, xc], Jb[ns:, uc], dt, states=list(states),
                      inputs=list(inputs), outputs=list(outputs), name=name)  # fmt: skip


def pid_blocks(ctrl: PIDController, x_op: FloatArray) -> tuple[control.StateSpace, control.StateSpace]:
    """The PID cascade as two linear blocks: ``outer`` (course, altitude, airspeed) and ``inner`` (attitude).

    Parameters
    ----------
    ctrl : PIDController
        The runtime controller (its law's constants: gains, sample period and filter coefficients).
    x_op : ndarray, shape (12,)
        Operating point of the plant (trim state): the Euler-rate feedback ``phi_dot``, ``theta_dot`` is
        linearized about its attitude and rates.

    Returns
    -------
    outer, inner : control.StateSpace
        ``outer``: inputs ``course_ref, altitude_ref, airspeed_ref, chi, pd, va`` and ``u, v, w, phi, theta`` (the
        vertical-speed damping), outputs ``phi_c, theta_c, delta_t`` (states: also the throttle low-pass when it is
        on); ``inner``: inputs ``phi_c, theta_c, phi, theta, p, q, r`` (and ``sideslip_ref, beta`` with the sideslip
        rudder loop; ``va`` with the airspeed scheduling), outputs ``delta_e, delta_a, delta_r`` (states: also the
        derivative roll-off when it is on).

    Notes
    -----
    The Jacobians of the law itself (:func:`fwctl.design.pid_law.outer_loops` and
    :func:`~fwctl.design.pid_law.inner_loops`, by CasADi's automatic differentiation) at the operating point:
    the hold zone of the altitude state machine (altitude with pitch, airspeed with throttle) with every clip,
    slew limit and conditional integration inactive (their bounds lifted to infinity), the filters at their
    commands, the integrators at zero. The update order of :meth:`PIDController.step` is the law's: prefilters
    and integrators are advanced before they are used, which gives the direct feedthrough terms.
    """
    c = ctrl.law_constants() | _UNBOUNDED
    x = np.asarray(x_op, dtype=float)
    ad = trim_air_data(x)
    vn, ve, _ = mat_vec(rotation_body_to_ned(x[X.PHI], x[X.THETA], x[X.PSI], SCALAR), (x[X.U], x[X.V], x[X.W]))
    chi = math.atan2(ve, vn)
    y = np.concatenate([x, [ad["va"], ad["alpha"], ad["beta"], chi]])
    ref = [-x[X.PD], chi, ad["va"], ad["beta"]]
    s = dict.fromkeys(STATE, 0.0) | {"chi_f": chi, "h_f": -x[X.PD], "Va_f": ad["va"], "beta_f": ad["beta"],
                                     "r_lp": x[X.R], "phi_m": x[X.PHI], "phi_c": c["ff_phi"],
                                     "theta_c": c["ff_theta"], "delta_t": c["ff_t"], "p_f": x[X.P], "q_f": x[X.Q],
                                     "r_f": x[X.R], "act_e": c["ff_e"], "act_a": c["ff_a"], "act_r": c["ff_r"],
                                     "act_t": c["ff_t"]}  # fmt: skip
    sv, cv = [s[k] for k in STATE], [c[k] for k in CONSTS]
    f_outer, f_inner = _pid_jacobians()
    J = np.array(f_outer(sv, y, ref, cv))
    outer_states = _OUTER_STATES | (_THROTTLE_STATES if c["a_t"] < 1.0 else {})
    outer = _linear_block(J, outer_states, _OUTER_INPUTS, _OUTER_OUTPUTS, (("y", NOBS), ("ref", 4)), ctrl.dt, "outer")
    yaw = c["yaw_damper"] == 1.0
    J = np.array(f_inner(sv, y, [x[X.PHI], x[X.THETA], c["ff_t"], ad["beta"]], cv))
    inner_states = _INNER_STATES | _RUDDER_STATES[yaw] | (_ROLLOFF_STATES if c["a_d"] < 1.0 else {})
    scaled = any(c[f"sched_{s}"] == 1.0 for s in "ear")
    sched = {"va": ("y", Obs.VA)} if scaled else {}  # the airspeed scaling reads the airspeed
    inner = _linear_block(J, inner_states, _INNER_INPUTS | _RUDDER_INPUTS[yaw] | sched, _INNER_OUTPUTS,
                          (("y", NOBS), ("cmd", 4)), ctrl.dt, "inner")  # fmt: skip
    return outer, inner


# -- LQR and MPC ---------------------------------------------------------------------------------------------
def _block_inputs(aug: AugmentedModel) -> tuple[str, ...]:
    names = [STATE_NAMES[i] for i in aug.sub.states]
    for t in aug.sub.tracked:
        sig = _TRACKED_SIGNAL[t][0]
        if sig not in names:
            names.append(sig)
    return tuple(names) + tuple(_TRACKED_SIGNAL[t][2] for t in aug.sub.tracked)


def _internal_states(aug: AugmentedModel) -> tuple[str, ...]:
    """The block's states that predict the model's internal states (servos, command memory): ``pred_<name>``."""
    return tuple(f"pred_{n}" for n in aug.internal)


def _block_rows(E: _Eqs, aug: AugmentedModel) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rows of dxs (nx: the measured states, then the predicted internal ones), the tracking errors e (nt) and
    r_model = Ct dxs - e (nt) in a block's equations."""
    if np.any(aug.Dt):
        raise ValueError("the analysis needs tracked outputs without input feedthrough (Dt = 0)")
    dxs = np.array([E.u(STATE_NAMES[i]) for i in aug.sub.states] + [E.x(n) for n in _internal_states(aug)])
    dxs = dxs.reshape(aug.nx, E.width)
    e = np.array([_TRACKED_SIGNAL[t][1] * E.u(_TRACKED_SIGNAL[t][0]) - E.u(_TRACKED_SIGNAL[t][2])
                  for t in aug.sub.tracked])  # fmt: skip
    return dxs, e, aug.Ct @ dxs - e


def lqr_block(aug: AugmentedModel, name: str = "lqr") -> control.StateSpace:
    """One LQR block (:func:`fwctl.design.lqr.block_law` with its integrators) as a linear system.

    Parameters
    ----------
    aug : AugmentedModel
        The block's design (its ``K``, ``T``, ``Ct`` and ``dt``).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        States ``int_<tracked>`` and the predictor ``pred_<internal>`` of the servo and command-memory states
        (``w[k+1] = Ai w[k] + Bi du[k]``); inputs the block's measured states, the tracked signals and
        ``<tracked>_ref``; outputs the block's actuator inputs.
    """
    pred = _internal_states(aug)
    E = _Eqs(tuple(f"int_{t}" for t in aug.sub.tracked) + pred, _block_inputs(aug))
    dxs, e, r_model = _block_rows(E, aug)
    xu = aug.T @ r_model
    xi = np.array([E.x(f"int_{t}") for t in aug.sub.tracked])
    du = xu[aug.nx :] - aug.K[:, : aug.nx] @ (dxs - xu[: aug.nx]) - aug.K[:, aug.nx :] @ xi
    nxt = {f"int_{t}": xi[j] + aug.dt * e[j] for j, t in enumerate(aug.sub.tracked)}
    if pred:
        w = dxs[aug.nm :]
        nxt.update({p: row for p, row in zip(pred, aug.Ai @ w + aug.Bi @ du, strict=True)})
    return E.system(nxt, {INPUT_NAMES[i]: du[j] for j, i in enumerate(aug.sub.inputs)}, aug.dt, name)


def course_block(course: CourseLoop, dt: float, integral: bool = True, name: str = "course") -> control.StateSpace:
    """The LQR's outer course loop (:class:`fwctl.design.lqr.CourseLoop`) as a linear block.

    Parameters
    ----------
    course : CourseLoop
        The design's course loop.
    dt : float
        Sample period [s].
    integral : bool
        Whether the runtime feeds the course-error integral (the LQR does; the lateral LQR beside a
        longitudinal MPC does not).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        Inputs ``chi, course_ref``; output ``phi_c = -(w_chi e + ki I) / k_turn`` (deviation from the trim bank)
        with ``e = chi - course_ref`` and, if ``integral``, the state ``int_chi`` (``I[k+1] = I[k] + dt e``; the
        command uses the integral before the update, as :meth:`fwctl.design.lqr.LQRController.step`). The
        bank-limit clip, the slew-rate limit, the 5 deg integration zone and the bank-limit protection (an offset
        that only grows beyond the limit) are inactive for small signals.
    """
    E = _Eqs(("int_chi",) if integral else (), ("chi", "course_ref"))
    e = E.u("chi") - E.u("course_ref")
    cmd = course.w_chi * e + (course.ki * E.x("int_chi") if integral else 0.0)
    nxt = {"int_chi": E.x("int_chi") + dt * e} if integral else {}
    return E.system(nxt, {"phi_c": -cmd / course.k_turn}, dt, name)


def airspeed_filter_block(
    filt: AirspeedFilter, x_op: FloatArray, velocity: bool, name: str = "airspeed_filter"
) -> control.StateSpace:
    """The complementary airspeed filter (:mod:`fwctl.design.airspeed_filter`) linearized about still air.

    Parameters
    ----------
    filt : AirspeedFilter
        The controller's filter (its sample period and crossover ``omega``).
    x_op : ndarray, shape (12,)
        Operating point (a still-air trim: the measured wind is zero there).
    velocity : bool
        Also output the body velocity relative to the filtered air mass (what the LQR and MPC feed back).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        States ``wind_n, wind_e, wind_d`` (the low-passed wind estimate [m/s]); inputs ``u, v, w, va, alpha,
        beta``; outputs ``va_f`` (and ``u_f, v_f, w_f``).

    Notes
    -----
    The Jacobians of :func:`fwctl.design.airspeed_filter.filter_step` itself (automatic differentiation) about
    the operating point with a zero wind estimate, after the start-up averaging (the first ``init_time`` seconds
    after a reset use a running mean: time-varying): ``w_f += a (w_m - w_f)``, ``a = 1 - exp(-omega dt)``,
    ``w_m = R (v_b - v_air)``, outputs ``v_rel = v_b - R^T w_f`` and ``va_f = |v_rel|``. The attitude is held at
    the operating point (where ``w_m = w_f = 0`` it enters only at second order).
    """
    x = np.asarray(x_op, dtype=float)
    ad = trim_air_data(x)
    y = np.concatenate([x, [ad["va"], ad["alpha"], ad["beta"], 0.0]])
    J = np.array(_filter_jacobian()(np.zeros(3), y, filt.blend))
    cols = [0, 1, 2] + [3 + i for i in (Obs.U, Obs.V, Obs.W, Obs.VA, Obs.ALPHA, Obs.BETA)]
    rows = list(range(7 if velocity else 4))
    M = J[np.ix_(rows, cols)]
    outputs = ["va_f"] + (["u_f", "v_f", "w_f"] if velocity else [])
    return control.ss(M[:3, :3], M[:3, 3:], M[3:, :3], M[3:, 3:], filt.dt, states=["wind_n", "wind_e", "wind_d"],
                      inputs=["u", "v", "w", "va", "alpha", "beta"], outputs=outputs, name=name)  # fmt: skip


@functools.cache
def _filter_jacobian() -> ca.Function:
    """``J(w, y, a)``: the Jacobian ``d(w_f', va_f, v_rel) / d(w, y)`` of one sample of
    :func:`fwctl.design.airspeed_filter.filter_step` after its start-up (blend factor ``a``; built once)."""
    wv, yv, av = ca.SX.sym("w", 3), ca.SX.sym("y", NOBS), ca.SX.sym("a")
    va_f, wf, _, v_rel = filter_step([yv[i] for i in range(NOBS)], [wv[0], wv[1], wv[2]], 1.0, av, 0.0, CASADI)
    J = ca.jacobian(ca.vertcat(*wf, va_f, *v_rel), ca.vertcat(wv, yv))
    return ca.Function("airspeed_filter_jacobian", [wv, yv, av], [J])


def reading_filtered(sys: control.StateSpace, names: Mapping[str, str]) -> control.StateSpace:
    """The same block with its inputs renamed (e.g. ``va`` -> ``va_f``: it reads the filter's output).

    Parameters
    ----------
    sys : control.StateSpace
        A block.
    names : mapping of str to str
        Old input name -> new input name.
    """
    return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, states=list(sys.state_labels),
                      inputs=[names.get(n, n) for n in sys.input_labels], outputs=list(sys.output_labels),
                      name=sys.name)  # fmt: skip


@dataclass(frozen=True)
class AffineLaw:
    """The MPC's first move with no inequality active: ``du_0 = Fz z0 + Fr r + Fp du_prev + f0``.

    Attributes
    ----------
    Fz : ndarray, shape (nu, nz)
        Gain on the augmented state ``z0 = (dx_sub, xi)``.
    Fr : ndarray, shape (nu, nt)
        Gain on the reference of the tracked outputs (model-output deviations).
    Fp : ndarray, shape (nu, nu)
        Gain on the previously applied input deviation (the rate penalty's anchor).
    f0 : ndarray, shape (nu,)
        Constant term (zero for the toolkit's QP: no linear cost on states or inputs).
    """

    Fz: FloatArray
    Fr: FloatArray
    Fp: FloatArray
    f0: FloatArray

    def __call__(self, z0: FloatArray, r: FloatArray, du_prev: FloatArray) -> FloatArray:
        """First move ``du_0`` (nu,) for augmented state z0 (nz,), reference r (nt,), previous input (nu,)."""
        return self.Fz @ z0 + self.Fr @ r + self.Fp @ du_prev + self.f0


#: The affine law of each MPC (weakly keyed by the controller, with the QP data and augmentation it was made from):
#: an analysis needs it twice and an envelope of analyses of one design once per point.
_LAWS: weakref.WeakKeyDictionary[Any, tuple[Any, Any, AffineLaw]] = weakref.WeakKeyDictionary()


def mpc_affine_law(mpc: LinearMPC) -> AffineLaw:
    """The exact unconstrained equivalent of an MPC's QP, from the QP matrices the solver is given (made once per
    MPC and QP: the sparse factorization below is a third of an MPC analysis).

    Parameters
    ----------
    mpc : LinearMPC
        The OSQP MPC (its :class:`~fwctl.design.mpc_qp.QPData`).

    Returns
    -------
    AffineLaw

    Notes
    -----
    Keeps the equality rows (``l == u``: initial state and dynamics), fixes the soft-constraint slacks at
    zero (their ``s >= 0`` bound is active whenever the soft bounds are satisfied) and drops every other
    inequality; the KKT system of what remains is factorized once (sparse LU) and solved for the affine
    maps of the data vector ``(z0, r, du_prev)``.
    """
    got = _LAWS.get(mpc)
    if got is not None and got[0] is mpc.qp and got[1] is mpc.aug:
        return got[2]
    law = _affine_law(mpc)
    _LAWS[mpc] = (mpc.qp, mpc.aug, law)
    return law


def _affine_law(mpc: LinearMPC) -> AffineLaw:
    qp, a = mpc.qp, mpc.aug
    N, nz, nu, nt = mpc.N, a.nz, a.nu, a.nt
    n_keep = (N + 1) * nz + N * nu
    P = sp.csc_matrix(qp.P)
    P = (P + P.T - sp.diags(P.diagonal())).tocsc()[:n_keep, :n_keep]
    eq = np.flatnonzero((qp.l0 == qp.u0) & np.all(qp.Ml == qp.Mu, axis=1))
    A = sp.csr_matrix(qp.A)[eq]
    if A[:, n_keep:].nnz:
        raise ValueError("an equality row of the MPC QP involves the slacks; no unconstrained equivalent")
    A = A[:, :n_keep].tocsc()
    kkt = sp.bmat([[P, A.T], [A, None]], format="csc")
    nv = nz + nt + nu
    rhs = np.zeros((kkt.shape[0], nv + 1))
    rhs[:n_keep, nz:nv] = -qp.Mq[:n_keep]
    rhs[:n_keep, nv] = -qp.q0[:n_keep]
    rhs[n_keep:, :nv] = qp.Ml[eq]
    rhs[n_keep:, nv] = qp.l0[eq]
    sol = spla.splu(kkt).solve(rhs)
    iu = (N + 1) * nz
    F = sol[iu : iu + nu]
    return AffineLaw(Fz=F[:, :nz], Fr=F[:, nz : nz + nt], Fp=F[:, nz + nt : nv], f0=F[:, nv])


def mpc_block(
    mpc: LinearMPC, law: AffineLaw | None = None, name: str = "mpc", *, delay_compensation: bool = False
) -> control.StateSpace:
    """The MPC's unconstrained equivalent with its integrators and previous-input memory as a linear system.

    Parameters
    ----------
    mpc : LinearMPC
        The OSQP MPC.
    law : AffineLaw, optional
        Its unconstrained law (computed if omitted).
    name : str
        System name.
    delay_compensation : bool
        The runtime's ``MPCSettings.delay_compensation``: the law acts on the augmented state predicted one
        sample ahead under the command already issued, ``Ad z0 + Bd du_prev + E r``
        (:meth:`fwctl.design.mpc.MPCController.step`), with ``du_prev`` the previous output (the memory state
        ``prev_<input>``).

    Returns
    -------
    control.StateSpace
        States ``int_<tracked>`` and ``prev_<input>``; inputs as :func:`lqr_block`; outputs the MPC's inputs.
    """
    a = mpc.aug
    law = law or mpc_affine_law(mpc)
    prev = tuple(f"prev_{INPUT_NAMES[i]}" for i in a.sub.inputs)
    pred = _internal_states(a)
    E = _Eqs(tuple(f"int_{t}" for t in a.sub.tracked) + prev + pred, _block_inputs(a))
    dxs, e, r_model = _block_rows(E, a)
    xi = np.array([E.x(f"int_{t}") for t in a.sub.tracked])
    up = np.array([E.x(p) for p in prev])
    z0 = np.vstack([dxs, xi])
    if delay_compensation:
        z0 = a.Ad @ z0 + a.Bd @ up + a.E @ r_model
    du = law.Fz @ z0 + law.Fr @ r_model + law.Fp @ up
    if np.any(np.abs(law.f0) > 1e-9):
        raise ValueError(f"the MPC's unconstrained law has a constant term {law.f0}; not a linear controller")
    nxt = {f"int_{t}": xi[j] + a.dt * e[j] for j, t in enumerate(a.sub.tracked)}
    nxt.update({p: du[j] for j, p in enumerate(prev)})
    if pred:  # the servo predictor, driven by the command that acts next (the previous one with the delay)
        w = dxs[a.nm :]
        nxt.update({p: row for p, row in zip(pred, a.Ai @ w + a.Bi @ (up if delay_compensation else du),
                                             strict=True)})  # fmt: skip
    return E.system(nxt, {INPUT_NAMES[i]: du[j] for j, i in enumerate(a.sub.inputs)}, a.dt, name)
