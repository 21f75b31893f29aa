"""Every design as a linear discrete-time system with named signals, closed around the linear aircraft.

The controllers run at their own sample period ``dt`` with the inputs held between samples (zero-order
hold), which is what the harness flies; so the loop is analysed exactly as sampled data: the aircraft is the
ZOH discretization of the linearization (:func:`plant_system`) at the controller's ``dt`` and the controller is
its exact linear difference equation at the same ``dt``. Frequencies are in rad/s up to the Nyquist
frequency ``pi / dt``.

Signals (deviations from trim, SI units and radians): the actuator inputs ``delta_e, delta_a, delta_r,
delta_t``; the measured outputs :data:`MEASURED` (the observation the controllers read: states, airspeed,
alpha, beta, course; altitude as ``pd``); the references :data:`REFERENCES` (deviations of the commanded
altitude, course, airspeed, sideslip); for the PID cascade the inner-loop commands ``phi_c`` and
``theta_c``. :class:`LoopModel` keeps the plant and the controller blocks apart and joins them by signal name
(the system ``control.interconnect`` gives, computed in closed form from the blocks' matrices side by side: a
test checks the two agree), so that the loop can be broken at any of these signals (:meth:`LoopModel.opened`).

Controllers (written in :mod:`fwctl.design.analysis.blocks`; each reads the airspeed through its
complementary filter, :func:`airspeed_filter_block`, when the filter is on: the default):

* PID (:func:`pid_blocks`): the cascade of :mod:`fwctl.design.pid` in its altitude *hold* zone, without the
  saturations, the bank-command slew limit and the conditional integration (the small-signal law). The
  Euler-rate terms of the derivative feedback are linearized about the operating point.
* LQR (:func:`lqr_block`, :func:`course_block`): per block, ``du = du_ss - K ([dx; xi] - [dx_ss; 0])`` with
  ``(dx_ss, du_ss) = T r_model`` and ``xi[k+1] = xi[k] + dt e`` (:mod:`fwctl.design.lqr`), error clips
  inactive; the lateral block tracks the bank command ``phi_c`` of the outer course loop (a cascade point).
* MPC (:func:`mpc_affine_law`, :func:`mpc_block`): the exact unconstrained equivalent of the QP: with no
  inequality active (and the soft-constraint slacks at zero) the QP of :func:`fwctl.design.mpc_qp.build_qp` is
  an equality-constrained QP whose solution is affine in its data ``(z0, r, du_prev)``, obtained here by one
  sparse KKT factorization of that same QP. Its first move ``du_0 = Fz z0 + Fr r + Fp du_prev`` is the
  control law; ``du_prev`` (the rate penalty's anchor) is a controller state.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fwctl.design.analysis.blocks import (
    airspeed_filter_block,
    course_block,
    lqr_block,
    mpc_block,
    pid_blocks,
    reading_filtered,
)
from fwctl.design.linear_common import LinearSystemLike, c2d_zoh
from fwctl.design.lqr import LQRController
from fwctl.design.mpc import MPCController
from fwctl.design.pid import PIDController
from fwctl.model.state import INPUT_NAMES, STATE_NAMES

__all__ = [
    "ACTUATORS",
    "MEASURED",
    "REFERENCES",
    "PLANT_STATES",
    "LoopModel",
    "plant_system",
    "actuator_linearization",
    "loop_model",
    "is_analysable",
    "user_blocks",
    "close_siso",
    "close_all_but",
]

FloatArray = NDArray[np.float64]

ACTUATORS: tuple[str, ...] = INPUT_NAMES
#: Measured outputs fed to the controllers (the Obs layout without pn, pe, which no controller reads).
MEASURED: tuple[str, ...] = ("pd", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r", "va", "alpha", "beta", "chi")
REFERENCES: tuple[str, ...] = ("altitude_ref", "course_ref", "airspeed_ref", "sideslip_ref")
#: Plant states of the analysis (pn and pe are ignorable: no force or moment depends on them).
PLANT_STATES: tuple[str, ...] = tuple(n for n in STATE_NAMES if n not in ("pn", "pe"))
# -- the plant ---------------------------------------------------------------------------------------------
def _gamma(A: FloatArray, B: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
    """(e^{A t}, int_0^t e^{A s} ds B) by one matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * t, B * t
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


@functools.lru_cache(maxsize=64)
def _actuated_jacobians(ac: Any) -> Any:
    """CasADi ``(x, xa, cmd) -> (d rhs / d(x, xa), d rhs / d cmd)`` of an aircraft with actuator states, built once per
    aircraft (a frozen, hashable :class:`~fwctl.model.params.Aircraft`: the perturbed aircraft of a robustness study
    each get theirs)."""
    import casadi as ca

    from fwctl.model.actuators import Act, ActuatedModel, mix_commands
    from fwctl.model.frames import CASADI

    am = ActuatedModel(ac)
    x, xa, cmd = ca.SX.sym("x", 12), ca.SX.sym("xa", len(Act)), ca.SX.sym("cmd", 4)
    act = ca.vertcat(*mix_commands(ac, [cmd[i] for i in range(4)], CASADI))
    rhs = am.f(x, xa, act, ca.DM.zeros(6))
    z = ca.vertcat(x, xa)
    return ca.Function("actuated_jacobians", [x, xa, cmd], [ca.jacobian(rhs, z), ca.jacobian(rhs, cmd)])


def actuator_linearization(ac: Any, lin: LinearSystemLike) -> tuple[FloatArray, FloatArray, tuple[str, ...]]:
    """Continuous linearization of an aircraft with actuator states (:mod:`fwctl.model.actuators`) about a trim.

    Parameters
    ----------
    ac : Aircraft
        Aircraft whose ``[actuators]`` have states (second-order surfaces, e.g. the X8's elevons).
    lin : LinearSystemLike
        The airframe's linearization (its trim state ``x0`` and inputs ``u0``).

    Returns
    -------
    A : ndarray, shape (12 + na, 12 + na)
        Jacobian of :func:`fwctl.model.actuators.actuated_derivatives` w.r.t. (airframe, actuator) states.
    B : ndarray, shape (12 + na, 4)
        Jacobian w.r.t. the commands (Ctrl layout: through the mixing of :func:`~fwctl.model.actuators.mix_commands`).
    names : tuple of str
        Names of the na actuator states, ``act_s0`` ... (:class:`fwctl.model.actuators.Act`, lower case; the
        rudder's two are left out when the aircraft has none).
    """
    from fwctl.model.actuators import Act, ActuatedModel

    am = ActuatedModel(ac)
    jac = _actuated_jacobians(ac)
    u0 = np.asarray(lin.u0, dtype=float)
    A, B = (np.asarray(m) for m in jac(np.asarray(lin.x0, dtype=float), am.initial_state(u0), u0))
    acts = list(Act)
    if not am.aircraft.actuators.rudder:  # no rudder: S2 is pinned at 0 (limits 0, 0) and drives nothing
        acts = [m for m in acts if m not in (Act.S2, Act.S2_RATE)]
    keep = list(range(12)) + [12 + int(m) for m in acts]
    return A[np.ix_(keep, keep)], B[keep], tuple(f"act_{m.name.lower()}" for m in acts)


def plant_system(lin: LinearSystemLike, dt: float, delays: Mapping[str, float] | None = None,
                 actuators: tuple[FloatArray, FloatArray, tuple[str, ...]] | None = None) -> control.StateSpace:
    """The linear aircraft, ZOH-discretized at the controller's sample period, with named signals.

    Parameters
    ----------
    lin : LinearSystemLike
        Continuous linearization (A (12, 12), B (12, 4), C, D, output_names with the air-data rows).
    dt : float
        Sample period [s].
    delays : mapping of str to float, optional
        Transport delay [s] (>= 0) in front of actuator inputs, e.g. ``{"delta_e": 0.03}``. The delayed
        zero-order-hold signal is discretized exactly (modified z-transform: a delay of ``(m + f) dt`` splits
        the input matrix into ``Gamma((1 - f) dt)`` on ``u[k - m]`` and ``e^{A (1 - f) dt} Gamma(f dt)`` on
        ``u[k - m - 1]``, with the past inputs as extra states), so the sampled loop with the delay is exact.
    actuators : tuple, optional
        :func:`actuator_linearization` of an aircraft whose actuators have states: the plant then has them too
        (its inputs are the commands, before the actuator dynamics).

    Returns
    -------
    control.StateSpace
        Discrete system ``"plant"``: inputs :data:`ACTUATORS`; outputs :data:`MEASURED` and ``h`` (altitude
        deviation, ``-pd``); states :data:`PLANT_STATES` (then the delay buffers ``<input>_k-1`` ...).

    Raises
    ------
    ValueError
        On a bad ``dt``, an unknown input name or a negative / non-finite delay.
    """
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive sample period [s], got {dt!r}")
    keep = [STATE_NAMES.index(n) for n in PLANT_STATES]
    plant_states = list(PLANT_STATES)
    if actuators is None:
        A = np.asarray(lin.A, dtype=float)[np.ix_(keep, keep)]
        B = np.asarray(lin.B, dtype=float)[keep]
    else:
        Aa, Ba, act_names = actuators
        ka = keep + list(range(12, 12 + len(act_names)))
        A, B = np.asarray(Aa, dtype=float)[np.ix_(ka, ka)], np.asarray(Ba, dtype=float)[ka]
        plant_states += list(act_names)
    names = tuple(lin.output_names)
    missing = [n for n in MEASURED if n not in names]
    if missing:
        raise ValueError(f"the linear model has no output(s) {missing}")
    C = np.asarray(lin.C, dtype=float)
    dropped = [STATE_NAMES.index(n) for n in ("pn", "pe")]
    rows = np.array([C[names.index(n)] for n in MEASURED])
    if np.any(rows[:, dropped]):
        raise ValueError("a measured output depends on pn or pe; the analysis drops them")
    Cy = np.vstack([rows[:, keep], -rows[MEASURED.index("pd"), keep]])
    Cy = np.hstack([Cy, np.zeros((Cy.shape[0], len(plant_states) - len(keep)))])
    Ad, Bd = c2d_zoh(A, B, dt)
    n = len(plant_states)
    delays = dict(delays or {})
    for k, tau in delays.items():
        if k not in ACTUATORS:
            raise ValueError(f"unknown actuator input {k!r} for a delay; valid: {', '.join(ACTUATORS)}")
        if not (math.isfinite(tau) and tau >= 0.0):
            raise ValueError(f"delay of {k} must be finite and >= 0 [s], got {tau!r}")
    states = list(plant_states)
    B_now = np.zeros((n, len(ACTUATORS)))
    extra: list[tuple[int, int, FloatArray, FloatArray]] = []  # (input, m, Gamma1, Gamma0)
    for j, name in enumerate(ACTUATORS):
        tau = delays.get(name, 0.0)
        if tau == 0.0:
            B_now[:, j] = Bd[:, j]
            continue
        m = int(math.floor(tau / dt + 1e-12))
        f = tau / dt - m
        _, g1 = _gamma(A, B[:, [j]], (1.0 - f) * dt)
        _, g0f = _gamma(A, B[:, [j]], f * dt)
        e_rest, _ = _gamma(A, B[:, [j]], (1.0 - f) * dt)
        extra.append((j, m, g1[:, 0], (e_rest @ g0f)[:, 0]))
        states += [f"{name}_k-{i}" for i in range(1, m + 2)]
    nt = len(states)
    Af = np.zeros((nt, nt))
    Bf = np.zeros((nt, len(ACTUATORS)))
    Af[:n, :n] = Ad
    Bf[:n] = B_now
    pos = n
    for j, m, g1, g0 in extra:
        # buffer b_i = u[k - i], i = 1 .. m + 1
        Bf[pos, j] = 1.0
        for i in range(1, m + 1):
            Af[pos + i, pos + i - 1] = 1.0
        if m == 0:
            Bf[:n, j] += g1
        else:
            Af[:n, pos + m - 1] += g1
        Af[:n, pos + m] += g0
        pos += m + 1
    Cf = np.hstack([Cy, np.zeros((Cy.shape[0], nt - n))])
    return control.ss(Af, Bf, Cf, np.zeros((Cf.shape[0], len(ACTUATORS))), dt,
                      inputs=list(ACTUATORS), outputs=list(MEASURED) + ["h"], states=states, name="plant")  # fmt: skip


class _IdentityCache:
    """Values derived from an object, kept while it lives: keyed by its identity (a linearization holds arrays and
    is not hashable), dropped when it is garbage-collected."""

    def __init__(self) -> None:
        self._entries: dict[int, tuple[weakref.ref[Any], dict[Any, Any]]] = {}

    def _drop(self, k: int, ref: weakref.ref[Any]) -> None:
        if k in self._entries and self._entries[k][0] is ref:
            del self._entries[k]

    def get(self, obj: Any, key: Any, make: Any) -> Any:
        """``make()`` for ``(obj, key)``, computed once while ``obj`` lives (every call if it cannot be referenced
        weakly)."""
        k = id(obj)
        entry = self._entries.get(k)
        if entry is None or entry[0]() is not obj:
            try:
                ref = weakref.ref(obj, lambda r, k=k: self._drop(k, r))
            except TypeError:
                return make()
            entry = self._entries[k] = (ref, {})
        if key not in entry[1]:
            entry[1][key] = make()
        return entry[1][key]


_PLANTS = _IdentityCache()


def _plant(lin: LinearSystemLike, dt: float, delays: Mapping[str, float] | None, ac: Any) -> control.StateSpace:
    """:func:`plant_system` with the aircraft's actuator dynamics, built once per linearization, sample period,
    delays and aircraft (a tuning re-closes the loop around the same plants at every evaluation; the fixed and the
    scheduled design of an envelope point share theirs)."""
    from fwctl.model.actuators import has_actuator_states

    def make() -> control.StateSpace:
        act = actuator_linearization(ac, lin) if ac is not None and has_actuator_states(ac) else None
        return plant_system(lin, dt, delays, act)

    try:
        key = (float(dt), tuple(sorted((delays or {}).items())), ac)
        hash(key)
    except TypeError:  # an unhashable aircraft-like object: no caching
        return make()
    return _PLANTS.get(lin, key, make)


# -- the loop ------------------------------------------------------------------------------------------------
def close_siso(H: control.StateSpace, k: float = 1.0) -> FloatArray:
    """State matrix of a SISO opened loop ``w = H v`` closed with ``v = k w`` (positive feedback through k).

    Parameters
    ----------
    H : control.StateSpace
        Opened loop from the receivers' side ``v`` to the producer's side ``w`` of one signal.
    k : float
        Gain inserted at the break point [-] (1 closes the nominal loop).
    """
    d = float(H.D[0, 0])
    if abs(1.0 - k * d) < 1e-12:
        raise ValueError("the loop with this gain has an algebraic loop (1 - k D = 0)")
    return H.A + k * H.B @ H.C / (1.0 - k * d)


def close_all_but(H: control.StateSpace, keep: Sequence[int], name: str | None = None) -> control.StateSpace:
    """The loop transfer at the channels ``keep`` of an opened loop ``w = H v``, every other channel closed again.

    Parameters
    ----------
    H : control.StateSpace
        Loop broken at n points (:meth:`LoopModel.opened`: n inputs, n outputs, input i and output i the two sides
        of point i).
    keep : sequence of int
        The channels left open.
    name : str, optional
        System name.

    Returns
    -------
    control.StateSpace
        ``L = -H_kk`` with ``v_c = w_c`` on the other channels c (unit positive feedback: the nominal connection),
        in closed form: ``y_c = (I - D_cc)^-1 (C_c x + D_ck v_k)``. The same system as
        ``-control.feedback(H, diag(mask), sign=1)`` restricted to ``keep``, without python-control's general
        interconnection.

    Raises
    ------
    ValueError
        When closing the other channels forms an algebraic loop (``I - D_cc`` singular).
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (H.A, H.B, H.C, H.D))
    k = list(keep)
    c = [i for i in range(D.shape[0]) if i not in k]
    Ak, Bk, Ck, Dk = A, B[:, k], C[k], D[np.ix_(k, k)]
    if c:
        try:
            # y_c = G [x; v_k]
            G = np.linalg.solve(np.eye(len(c)) - D[np.ix_(c, c)], np.hstack([C[c], D[np.ix_(c, k)]]))
        except np.linalg.LinAlgError:
            raise ValueError(f"closing the loops at channels {c} forms an algebraic loop") from None
        Gx, Gv = G[:, : A.shape[0]], G[:, A.shape[0] :]
        Ak = A + B[:, c] @ Gx
        Bk = Bk + B[:, c] @ Gv
        Ck = Ck + D[np.ix_(k, c)] @ Gx
        Dk = Dk + D[np.ix_(k, c)] @ Gv
    labels = [H.input_labels[i] for i in k]
    return control.ss(Ak, Bk, -Ck, -Dk, H.dt, inputs=labels, outputs=[H.output_labels[i] for i in k],
                      states=list(H.state_labels), **({"name": name} if name else {}))  # fmt: skip


@dataclass(frozen=True)
class _Stacked:
    """The systems of a loop side by side: block-diagonal matrices and where each named signal sits."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    inputs: dict[tuple[str, str], int]
    outputs: dict[tuple[str, str], int]
    states: tuple[str, ...]


def _stack(systems: Sequence[control.StateSpace]) -> _Stacked:
    A = scipy.linalg.block_diag(*[np.asarray(s.A, dtype=float) for s in systems])
    B = scipy.linalg.block_diag(*[np.asarray(s.B, dtype=float).reshape(s.nstates, s.ninputs) for s in systems])
    C = scipy.linalg.block_diag(*[np.asarray(s.C, dtype=float).reshape(s.noutputs, s.nstates) for s in systems])
    D = scipy.linalg.block_diag(*[np.asarray(s.D, dtype=float) for s in systems])
    ins: dict[tuple[str, str], int] = {}
    outs: dict[tuple[str, str], int] = {}
    states: list[str] = []
    for s in systems:
        for lab in s.input_labels:
            ins[(s.name, lab)] = len(ins)
        for lab in s.output_labels:
            outs[(s.name, lab)] = len(outs)
        states += [f"{s.name}_{lab}" for lab in s.state_labels]  # control.interconnect's names
    n = len(states)
    return _Stacked(A.reshape(n, n), B.reshape(n, len(ins)), C.reshape(len(outs), n), D.reshape(len(outs), len(ins)),
                    ins, outs, tuple(states))  # fmt: skip


@dataclass(frozen=True)
class LoopModel:
    """A design and the linear aircraft as named-signal blocks, joined by signal name.

    Attributes
    ----------
    controller : str
        ``"pid"``, ``"lqr"`` or ``"mpc"``.
    dt : float
        Sample period [s] of the loop.
    plant : control.StateSpace
        :func:`plant_system` at ``dt``.
    blocks : tuple of control.StateSpace
        The controller's blocks (e.g. PID ``outer`` and ``inner``; LQR ``lon`` and ``lat``).
    loops : tuple of str
        Default break points of the analysis: the actuator inputs, then the cascade commands (PID ``phi_c``,
        ``theta_c``; LQR ``phi_c``); points the design does not drive are dropped.
    """

    controller: str
    dt: float
    plant: control.StateSpace
    blocks: tuple[control.StateSpace, ...]
    loops: tuple[str, ...]
    _wiring: dict[str, tuple[str, tuple[str, ...]]] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        systems = (self.plant,) + self.blocks
        producers: dict[str, str] = {}
        receivers: dict[str, list[str]] = {}
        for s in systems:
            for o in s.output_labels:
                if o in producers:
                    raise ValueError(f"signal {o!r} is produced by both {producers[o]} and {s.name}")
                producers[o] = s.name
            for i in s.input_labels:
                receivers.setdefault(i, []).append(s.name)
        for sig, rec in receivers.items():
            held = sig in ACTUATORS and rec == [self.plant.name]  # an input the design does not use: at trim
            if sig not in producers and sig not in REFERENCES and not held:
                raise ValueError(f"signal {sig!r} read by {rec} has no producer")
            self._wiring[sig] = (producers.get(sig, ""), tuple(rec))
        object.__setattr__(self, "loops", tuple(p for p in self.loops if p in self.break_points))

    @property
    def systems(self) -> tuple[control.StateSpace, ...]:
        """Plant and controller blocks."""
        return (self.plant,) + self.blocks

    @property
    def actuators(self) -> tuple[str, ...]:
        """The actuator inputs the design commands (an input it does not use, e.g. a rudder the aircraft lacks,
        stays at its trim value and is no break point)."""
        return tuple(a for a in ACTUATORS if a in self.break_points)

    @property
    def break_points(self) -> tuple[str, ...]:
        """Every signal the loop can be broken at (produced by one block and read by another)."""
        return tuple(s for s, (p, r) in self._wiring.items() if p and r)

    def _check(self, points: Sequence[str]) -> None:
        bad = [p for p in points if p not in self.break_points]
        if bad:
            raise ValueError(f"cannot break the {self.controller} loop at {bad}; valid: {', '.join(self.break_points)}")

    def connections(self, opened: Sequence[str]) -> list[list[str]]:
        """The ``connections`` argument of ``control.interconnect`` that joins :attr:`systems` except at ``opened``
        (``[reader.signal, producer.signal]`` pairs: the reference the closed-form joins are tested against)."""
        return [[f"{r}.{s}", f"{p}.{s}"] for s, (p, rec) in self._wiring.items() if p and s not in opened
                for r in rec]  # fmt: skip

    def opened(self, points: Sequence[str]) -> control.StateSpace:
        """The loop broken at ``points``: inputs drive the readers of each signal, outputs are its producers.

        Parameters
        ----------
        points : sequence of str
            Signals to break (any of :attr:`break_points`: actuator inputs, measured outputs, PID commands).

        Returns
        -------
        control.StateSpace
            ``w = H v`` with inputs and outputs named by the points; the loop transfer is ``L = -H`` (negative
            feedback convention: the closed loop is ``v = w``).
        """
        points = list(points)
        self._check(points)
        return self._interconnect(points, [[(r, p) for r in self._wiring[p][1]] for p in points], points,
                                  [(self._wiring[p][0], p) for p in points], points, f"{self.controller}_opened")

    @functools.cached_property
    def _stacked(self) -> _Stacked:
        return _stack(self.systems)

    def _interconnect(self, opened: Sequence[str], inplist: Sequence[Sequence[tuple[str, str]]],
                      inputs: Sequence[str], outlist: Sequence[tuple[str, str]], outputs: Sequence[str], name: str
                      ) -> control.StateSpace:  # fmt: skip
        """The systems joined by signal name except at ``opened``: what ``control.interconnect`` gives for these
        linear blocks (its state names ``<system>_<state>``, in the systems' order), in closed form.

        Every connected input reads its producer's output (``u = K y + Bv v``); with ``y = C x + D u`` the outputs
        are ``y = (I - D K)^-1 (C x + D Bv v)``, the external inputs ``v`` drive the readers of ``inplist`` and
        the outputs are the producers' signals of ``outlist``.
        """
        st = self._stacked
        K = np.zeros((len(st.inputs), len(st.outputs)))
        for sig, (prod, rec) in self._wiring.items():
            if prod and sig not in opened:
                for r in rec:
                    K[st.inputs[(r, sig)], st.outputs[(prod, sig)]] = 1.0
        Bv = np.zeros((len(st.inputs), len(inputs)))
        for j, dests in enumerate(inplist):
            for d in dests:
                Bv[st.inputs[d], j] = 1.0
        E = np.eye(len(st.outputs)) - st.D @ K
        try:
            G = np.linalg.solve(E, np.hstack([st.C, st.D @ Bv]))  # y = G [x; v]
        except np.linalg.LinAlgError:
            raise ValueError(f"the {self.controller} loop has an algebraic loop (I - D K singular)") from None
        Gx, Gv = G[:, : st.A.shape[0]], G[:, st.A.shape[0] :]
        rows = [st.outputs[o] for o in outlist]
        return control.ss(st.A + st.B @ K @ Gx, st.B @ (Bv + K @ Gv), Gx[rows], Gv[rows], self.dt,
                          inputs=list(inputs), outputs=list(outputs), states=list(st.states), name=name)  # fmt: skip

    def loop_transfer(self, points: Sequence[str]) -> control.StateSpace:
        """Loop transfer ``L = -H`` broken at ``points`` (SISO for one point, square MIMO for several)."""
        return -self.opened(points)

    def loops_at_a_time(self, points: Sequence[str]) -> dict[str, control.StateSpace]:
        """The SISO loop transfer at each of ``points`` with every other loop closed.

        One interconnection broken at all ``points`` (``w = H v``) is closed again at all but one point
        (``v_j = w_j``, :func:`close_all_but`), which gives the same loops as :meth:`loop_transfer` of each point
        alone at a fraction of the cost.
        """
        points = list(points)
        H = self.opened(points)
        return {p: close_all_but(H, [i], name=f"{self.controller}_{p}") for i, p in enumerate(points)}

    def closed(self) -> control.StateSpace:
        """The closed loop: inputs :data:`REFERENCES` (those the design reads) and ``d_<s>`` additive at each
        break point's readers; outputs every produced signal (and ``h``)."""
        refs = [r for r in REFERENCES if r in self._wiring]
        bps = list(self.break_points)
        outs = [s for s in self._output_signals()]
        return self._interconnect((), [[(r, s) for r in self._wiring[s][1]] for s in refs + bps],
                                  refs + [f"d_{s}" for s in bps], [(self._producer(s), s) for s in outs], outs,
                                  f"{self.controller}_closed")

    def _output_signals(self) -> list[str]:
        return [o for s in self.systems for o in s.output_labels]

    def _producer(self, sig: str) -> str:
        for s in self.systems:
            if sig in s.output_labels:
                return s.name
        raise ValueError(f"no block produces {sig!r}")


def is_analysable(ctrl: Any) -> bool:
    """Whether :func:`loop_model` can build the linear loop of ``ctrl`` (fwctl's PID, LQR, MPC, or a
    :class:`~fwctl.design.protocol.LinearizableController`)."""
    return isinstance(ctrl, PIDController | LQRController | MPCController) or callable(
        getattr(ctrl, "linear_blocks", None))


def user_blocks(ctrl: Any, x_op: FloatArray) -> tuple[tuple[control.StateSpace, ...], tuple[str, ...]]:
    """The checked blocks of a user's :class:`~fwctl.design.protocol.LinearizableController` and its cascade points.

    Parameters
    ----------
    ctrl : LinearizableController
        The controller.
    x_op : ndarray, shape (12,)
        Operating state [SI units, rad] passed to its ``linear_blocks``.

    Returns
    -------
    blocks : tuple of control.StateSpace
        Its blocks, each named (``<controller name>`` or ``<controller name>_<k>`` when unnamed).
    internal : tuple of str
        Signals one of its blocks produces and another reads (break points besides the actuator inputs).

    Raises
    ------
    ValueError
        Naming the block and the problem: not a discrete ``control.StateSpace`` at ``ctrl.dt``, an input that is
        no measured output, reference or other block's output, an output that is neither an actuator input nor
        read by another block, a signal produced twice, or no actuator input driven at all.
    """
    got = ctrl.linear_blocks(np.asarray(x_op, dtype=float))
    raw = (got,) if isinstance(got, control.StateSpace) else tuple(got)
    who = f"{type(ctrl).__name__}.linear_blocks"
    blocks = []
    for k, b in enumerate(raw):
        if not isinstance(b, control.StateSpace):
            raise ValueError(f"{who}: block {k} is a {type(b).__name__}, not a control.StateSpace")
        if not b.isdtime(strict=True) or b.dt is True or abs(float(b.dt) - float(ctrl.dt)) > 1e-12:
            raise ValueError(f"{who}: block {k} must be discrete with dt = the controller's {ctrl.dt} s, got dt "
                             f"{b.dt!r}")  # fmt: skip
        if not np.all(np.isfinite(np.concatenate([np.ravel(m) for m in (b.A, b.B, b.C, b.D)]))):
            raise ValueError(f"{who}: block {k} has non-finite matrices")
        name = b.name if not b.name.startswith("sys[") else (ctrl.name if len(raw) == 1 else f"{ctrl.name}_{k}")
        blocks.append(b if b.name == name else control.ss(b.A, b.B, b.C, b.D, b.dt, name=name,
                                                          inputs=b.input_labels, outputs=b.output_labels,
                                                          states=b.state_labels))  # fmt: skip
    produced = [o for b in blocks for o in b.output_labels]
    read = {i for b in blocks for i in b.input_labels}
    for b in blocks:
        bad_in = [i for i in b.input_labels if i not in MEASURED and i not in REFERENCES and i not in produced]
        bad_out = [o for o in b.output_labels if o not in ACTUATORS and o not in read]
        if bad_in or bad_out:
            raise ValueError(f"{who}: block {b.name!r} " + "; ".join(
                ([f"reads unknown signals {bad_in} (valid: {', '.join(MEASURED + REFERENCES)} or another block's "
                  "output)"] if bad_in else []) +
                ([f"writes signals {bad_out} that are no actuator input ({', '.join(ACTUATORS)}) and that no other "
                  "block reads"] if bad_out else [])))  # fmt: skip
    twice = sorted({o for o in produced if produced.count(o) > 1})
    if twice:
        raise ValueError(f"{who}: signals {twice} are produced by more than one block")
    if not any(o in ACTUATORS for o in produced):
        raise ValueError(f"{who}: no block drives an actuator input ({', '.join(ACTUATORS)})")
    internal = tuple(o for o in produced if o not in ACTUATORS)
    return tuple(blocks), internal


def loop_model(ctrl: Any, lin: LinearSystemLike, delays: Mapping[str, float] | None = None, *,
               compute_delay: bool = False, ac: Any = None) -> LoopModel:
    """The linear loop of a runtime controller around a linearization.

    Parameters
    ----------
    ctrl : PIDController, LQRController, MPCController or LinearizableController
        The design (as :func:`fwctl.design.registry.make_controller` builds it), or a user's controller with a
        ``linear_blocks(x_op)`` method (:class:`~fwctl.design.protocol.LinearizableController`).
    lin : LinearSystemLike
        Linearization of the aircraft flown (it may differ from the one the design was made on: robustness).
    delays : mapping of str to float, optional
        Transport delays [s] at actuator inputs (see :func:`plant_system`).
    compute_delay : bool
        One controller sample of computation delay at every actuator input, as the harness's ``compute_delay``
        flies it (each command acts from the next sample on; added to ``delays``).
    ac : Aircraft, optional
        The aircraft linearized as ``lin``: if its actuators have states (second-order surfaces), the plant
        includes their linear dynamics (:func:`actuator_linearization`), as the harness flies them.

    Raises
    ------
    TypeError
        For a controller type without a linear model here.
    ValueError
        For a user's blocks that are not discrete at the controller's ``dt`` or read or write unknown signals.
    """
    if not is_analysable(ctrl):
        raise TypeError(f"no linear model for a {type(ctrl).__name__}; analysable: PIDController, LQRController, "
                        "MPCController and any controller with a linear_blocks(x_op) method "
                        "(fwctl.design.protocol.LinearizableController)")  # fmt: skip
    if compute_delay:
        delays = {a: float((delays or {}).get(a, 0.0)) + ctrl.dt for a in ACTUATORS}
    plant = _plant(lin, ctrl.dt, delays, ac)
    x_op = np.asarray(lin.x0, dtype=float)
    filt = getattr(ctrl, "airspeed_filter", None)
    filtered = filt is not None and filt.settings.enabled
    if not isinstance(ctrl, PIDController | LQRController | MPCController):  # a user's LinearizableController
        blocks, internal = user_blocks(ctrl, x_op)
        return LoopModel(ctrl.name, ctrl.dt, plant, blocks, ACTUATORS + internal)
    if isinstance(ctrl, PIDController):
        blocks: tuple[control.StateSpace, ...] = pid_blocks(ctrl, x_op)
        loops = ACTUATORS + ("phi_c", "theta_c")
    elif isinstance(ctrl, LQRController):
        blocks = tuple(lqr_block(b, b.sub.name) for b in ctrl.gains.blocks)
        blocks += (course_block(ctrl.gains.course, ctrl.dt),)
        loops = ACTUATORS + ("phi_c",)
    else:
        blocks = (mpc_block(ctrl.mpc, delay_compensation=ctrl.settings.delay_compensation),)
        if ctrl.aux is not None:
            blocks += (lqr_block(ctrl.aux, "aux"),)
        if ctrl.course is not None:
            blocks += (course_block(ctrl.course, ctrl.dt, integral=False),)
        loops = ACTUATORS + (("phi_c",) if ctrl.course is not None else ())
    if filtered:  # the PID reads the filtered airspeed; the LQR and MPC also the air-mass-relative velocity
        velocity = not isinstance(ctrl, PIDController)
        names = {"va": "va_f"} | ({"u": "u_f", "v": "v_f", "w": "w_f"} if velocity else {})
        blocks = tuple(reading_filtered(b, names) for b in blocks) + (airspeed_filter_block(filt, x_op, velocity),)
    return LoopModel(ctrl.name, ctrl.dt, plant, blocks, loops)
