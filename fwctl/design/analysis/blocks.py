"""The controller blocks of :mod:`fwctl.design.analysis.loops`: each design's law as an exact linear difference
equation at its sample period, with named signals (deviations from trim, SI units and radians).

* :func:`pid_blocks`: the PID cascade (outer and inner loops) in its altitude hold zone, small-signal.
* :func:`lqr_block`, :func:`course_block`: an LQR block with its integrators; the outer course loop.
* :func:`mpc_affine_law`, :func:`mpc_block`: the MPC's exact unconstrained equivalent and its block.
* :func:`airspeed_filter_block`: the complementary airspeed filter the designs read the airspeed through.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilter
from fwctl.design.linear_common import AugmentedModel
from fwctl.design.lqr import CourseLoop
from fwctl.design.mpc import LinearMPC
from fwctl.design.pid import PIDController
from fwctl.model.state import INPUT_NAMES, STATE_NAMES, X

__all__ = ["AffineLaw", "pid_blocks", "lqr_block", "course_block", "airspeed_filter_block", "mpc_affine_law",
           "mpc_block", "reading_filtered"]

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

    def system(self, nxt: Mapping[str, FloatArray], out: Mapping[str, FloatArray], dt: float,
               name: str) -> control.StateSpace:
        ns = len(self.states)
        if set(nxt) != set(self.states):
            raise RuntimeError(f"internal error: {name}: next-state equations {sorted(nxt)} != states")
        M = np.array([nxt[s] for s in self.states]).reshape(ns, self.width)
        O = np.array([out[o] for o in out]).reshape(len(out), self.width)  # noqa: E741
        return control.ss(M[:, :ns], M[:, ns:], O[:, :ns], O[:, ns:], dt, states=list(self.states),
                          inputs=list(self.inputs), outputs=list(out), name=name)  # fmt: skip


# -- PID -----------------------------------------------------------------------------------------------------
def pid_blocks(ctrl: PIDController, x_op: FloatArray) -> tuple[control.StateSpace, control.StateSpace]:
    """The PID cascade as two linear blocks: ``outer`` (course, altitude, airspeed) and ``inner`` (attitude).

    Parameters
    ----------
    ctrl : PIDController
        The runtime controller (its gains, sample period and filter coefficients).
    x_op : ndarray, shape (12,)
        Operating point of the plant (trim state): the Euler-rate feedback ``phi_dot``, ``theta_dot`` is
        linearized about its attitude and rates.

    Returns
    -------
    outer, inner : control.StateSpace
        ``outer``: inputs ``course_ref, altitude_ref, airspeed_ref, chi, pd, va``, outputs ``phi_c, theta_c,
        delta_t``; ``inner``: inputs ``phi_c, theta_c, phi, theta, p, q, r`` (and ``sideslip_ref, beta`` with
        the sideslip rudder loop), outputs ``delta_e, delta_a, delta_r``.

    Notes
    -----
    The hold zone of the altitude state machine (altitude with pitch, airspeed with throttle), every clip,
    slew limit and conditional integration inactive. The update order of :meth:`PIDController.step` is kept:
    prefilters and integrators are advanced before they are used, which gives the direct feedthrough terms.
    """
    g, dt = ctrl.gains, ctrl.dt
    co = ctrl.discrete_coefficients()
    pre = co["prefilter"]
    # outer loops
    E = _Eqs(("pre_chi", "int_chi", "pre_h", "int_h", "pre_va", "int_va"),
             ("course_ref", "altitude_ref", "airspeed_ref", "chi", "pd", "va"))  # fmt: skip
    nxt: dict[str, FloatArray] = {}
    chi_f = (1 - pre["course"]) * E.x("pre_chi") + pre["course"] * E.u("course_ref")
    e_chi = chi_f - E.u("chi")
    i_chi = E.x("int_chi") + dt * e_chi
    h_f = (1 - pre["altitude"]) * E.x("pre_h") + pre["altitude"] * E.u("altitude_ref")
    e_h = h_f + E.u("pd")  # h = -pd
    i_h = E.x("int_h") + dt * e_h
    va_f = (1 - pre["airspeed_throttle"]) * E.x("pre_va") + pre["airspeed_throttle"] * E.u("airspeed_ref")
    e_v = va_f - E.u("va")
    i_v = E.x("int_va") + dt * e_v
    nxt.update(pre_chi=chi_f, int_chi=i_chi, pre_h=h_f, int_h=i_h, pre_va=va_f, int_va=i_v)
    out = {"phi_c": g.kp_chi * e_chi + g.ki_chi * i_chi, "theta_c": g.kp_h * e_h + g.ki_h * i_h,
           "delta_t": g.kp_V * e_v + g.ki_V * i_v}  # fmt: skip
    outer = E.system(nxt, out, dt, "outer")
    # inner loops
    yaw = co["yaw_damper"]
    st = ("int_phi", "phi_m", "phi_m_dot") + (("washout_r",) if yaw else ("pre_beta", "int_beta"))
    ins = ("phi_c", "theta_c", "phi", "theta", "p", "q", "r") + (() if yaw else ("sideslip_ref", "beta"))
    E = _Eqs(st, ins)
    phi0, th0 = float(x_op[X.PHI]), float(x_op[X.THETA])
    q0, r0 = float(x_op[X.Q]), float(x_op[X.R])
    sf, cf, tt = math.sin(phi0), math.cos(phi0), math.tan(th0)
    phi_dot = (E.u("p") + sf * tt * E.u("q") + cf * tt * E.u("r") + (q0 * cf - r0 * sf) * tt * E.u("phi")
               + (q0 * sf + r0 * cf) / math.cos(th0) ** 2 * E.u("theta"))  # fmt: skip
    theta_dot = cf * E.u("q") - sf * E.u("r") - (q0 * sf + r0 * cf) * E.u("phi")
    cand = E.x("int_phi") + dt * (E.x("phi_m") - E.u("phi"))
    d_a = g.kp_phi * (E.u("phi_c") - E.u("phi")) - g.kd_phi * phi_dot + g.ki_phi * cand
    m = co["roll_model"]
    nxt = {"int_phi": cand,
           "phi_m": m[0] * E.x("phi_m") + m[1] * E.x("phi_m_dot") + m[4] * E.u("phi_c"),
           "phi_m_dot": m[2] * E.x("phi_m") + m[3] * E.x("phi_m_dot") + m[5] * E.u("phi_c")}  # fmt: skip
    d_e = g.kp_theta * (E.u("theta_c") - E.u("theta")) - g.kd_theta * theta_dot
    if yaw:
        a = co["washout"]
        r_lp = E.x("washout_r") + a * (E.u("r") - E.x("washout_r"))
        nxt["washout_r"] = r_lp
        d_r = g.k_ari * d_a + g.k_r * (E.u("r") - r_lp)
    else:
        b = pre["sideslip"]
        beta_f = (1 - b) * E.x("pre_beta") + b * E.u("sideslip_ref")
        e_b = beta_f - E.u("beta")
        i_b = E.x("int_beta") + dt * e_b
        nxt.update(pre_beta=beta_f, int_beta=i_b)
        d_r = g.k_ari * d_a + g.kp_beta * e_b + g.ki_beta * i_b
    inner = E.system(nxt, {"delta_e": d_e, "delta_a": d_a, "delta_r": d_r}, dt, "inner")
    return outer, inner


# -- LQR and MPC ---------------------------------------------------------------------------------------------
def _block_inputs(aug: AugmentedModel) -> tuple[str, ...]:
    names = [STATE_NAMES[i] for i in aug.sub.states]
    for t in aug.sub.tracked:
        sig = _TRACKED_SIGNAL[t][0]
        if sig not in names:
            names.append(sig)
    return tuple(names) + tuple(_TRACKED_SIGNAL[t][2] for t in aug.sub.tracked)


def _block_rows(E: _Eqs, aug: AugmentedModel) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rows of dxs (nx), the tracking errors e (nt) and r_model = Ct dxs - e (nt) in a block's equations."""
    if np.any(aug.Dt):
        raise ValueError("the analysis needs tracked outputs without input feedthrough (Dt = 0)")
    dxs = np.array([E.u(STATE_NAMES[i]) for i in aug.sub.states])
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
        States ``int_<tracked>``; inputs the block's measured states, the tracked signals and
        ``<tracked>_ref``; outputs the block's actuator inputs.
    """
    E = _Eqs(tuple(f"int_{t}" for t in aug.sub.tracked), _block_inputs(aug))
    dxs, e, r_model = _block_rows(E, aug)
    xu = aug.T @ r_model
    xi = np.array([E.x(f"int_{t}") for t in aug.sub.tracked])
    du = xu[aug.nx:] - aug.K[:, : aug.nx] @ (dxs - xu[: aug.nx]) - aug.K[:, aug.nx:] @ xi
    nxt = {f"int_{t}": xi[j] + aug.dt * e[j] for j, t in enumerate(aug.sub.tracked)}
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


def airspeed_filter_block(filt: AirspeedFilter, x_op: FloatArray, velocity: bool,
                          name: str = "airspeed_filter") -> control.StateSpace:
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
    The filter after its start-up averaging (the first ``init_time`` seconds after a reset use a running
    mean: time-varying), with ``w_f += a (w_m - w_f)``, ``a = 1 - exp(-omega dt)``, ``w_m = R (v_b - v_air)``
    and the outputs ``v_rel = v_b - R^T w_f``, ``va_f = |v_rel|``, all to first order about the operating point
    (where ``w_m = w_f = 0``, so the attitude enters only at second order).
    """
    from fwctl.design.linear_common import trim_air_data

    a = 1.0 - math.exp(-filt.settings.omega * filt.dt)
    phi, th, psi = (float(x_op[i]) for i in (X.PHI, X.THETA, X.PSI))
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    R = np.array([[ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
                  [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
                  [-st, sf * ct, cf * ct]])  # body -> NED  # fmt: skip
    ad = trim_air_data(np.asarray(x_op, dtype=float))
    va, al, be = ad["va"], ad["alpha"], ad["beta"]
    ca, sa, cb, sb = math.cos(al), math.sin(al), math.cos(be), math.sin(be)
    J = np.array([[ca * cb, -va * sa * cb, -va * ca * sb], [sb, 0.0, va * cb], [sa * cb, va * ca * cb, -va * sa * sb]])
    E = _Eqs(("wind_n", "wind_e", "wind_d"), ("u", "v", "w", "va", "alpha", "beta"))
    vb = np.array([E.u("u"), E.u("v"), E.u("w")])
    w_m = R @ (vb - J @ np.array([E.u("va"), E.u("alpha"), E.u("beta")]))
    wf = np.array([E.x(n) for n in E.states])
    wf_new = (1.0 - a) * wf + a * w_m
    v_rel = vb - R.T @ wf_new
    v0 = np.asarray(x_op, dtype=float)[[X.U, X.V, X.W]]
    out = {"va_f": (v0 / np.linalg.norm(v0)) @ v_rel}
    if velocity:
        out.update(u_f=v_rel[0], v_f=v_rel[1], w_f=v_rel[2])
    return E.system(dict(zip(E.states, wf_new, strict=True)), out, filt.dt, name)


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


def mpc_affine_law(mpc: LinearMPC) -> AffineLaw:
    """The exact unconstrained equivalent of an MPC's QP, from the QP matrices the solver is given.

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
    F = sol[iu: iu + nu]
    return AffineLaw(Fz=F[:, :nz], Fr=F[:, nz: nz + nt], Fp=F[:, nz + nt: nv], f0=F[:, nv])


def mpc_block(mpc: LinearMPC, law: AffineLaw | None = None, name: str = "mpc", *,
              delay_compensation: bool = False) -> control.StateSpace:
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
    E = _Eqs(tuple(f"int_{t}" for t in a.sub.tracked) + prev, _block_inputs(a))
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
    return E.system(nxt, {INPUT_NAMES[i]: du[j] for j, i in enumerate(a.sub.inputs)}, a.dt, name)
