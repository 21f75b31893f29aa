"""The LQR's runtime law as one CasADi expression: the Python step (compiled), its Jacobians and its C export.

:func:`lqr_function` gives ``lqr_step(s, y, ref, c) -> (u, s_next, flag)``: one sample of
:meth:`fwctl.design.lqr.LQRController.step` for the state vector ``s`` (:func:`state_layout`), the observation
``y`` (Obs layout, (16,)), the absolute reference ``ref`` (Ref layout, (4,); (6,) for an attitude-command law:
:class:`LawShape`) and the constants ``c``
(:func:`constants` of the gains: trim, limits, course loop, error limits, the airspeed filter and each block's
``K``, ``T``, ``Ct``, ``Dt``). ``flag`` is 0, or NaN when ``y`` or ``ref`` has a NaN or an infinite entry (a sum
multiplied by the constant ``zero``, which CasADi cannot fold away).

The law is the one documented in :mod:`fwctl.design.lqr` (airspeed filter, course loop with its bank-limit
protection, per-block steady-state target and gain, position and rate saturation, conditional integration),
written once here: the controller evaluates it compiled to C (:func:`fwctl.model.compile.compiled_or_interpreted`,
CasADi's virtual machine without a compiler), ``fwctl export`` generates its C source, and
:func:`law_jacobians` differentiates it. Branches are ``if_else`` selections, ``min`` / ``max`` are Python's
(the first argument unless the second is strictly smaller / larger), the angle wrap is
:func:`fwctl.model.frames.wrap_pi`'s ``pi - (pi - a) mod 2 pi`` with the floor modulo built from ``fmod``, and the
matrix products are sums in column order.

Because every design-dependent number is a parameter, the function depends only on the blocks' structure (their
states, inputs and tracked outputs): one compiled library serves every aircraft and design of that structure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import filter_step
from fwctl.design.linear_common import ATTITUDE_REF, NREF_ATTITUDE
from fwctl.design.schedule import hat_weights
from fwctl.model.compile import compiled_or_interpreted
from fwctl.model.frames import CASADI
from fwctl.model.state import NOBS, NU, NX

if TYPE_CHECKING:
    from fwctl.design.airspeed_filter import AirspeedFilter
    from fwctl.design.lqr import LQRGains

__all__ = ["BlockShape", "LawShape", "SCHEDULE_STATES", "constants", "interpolated_names", "law_jacobians", "law_shape",
           "lqr_function", "scheduled_constant_layout", "scheduled_function", "scheduled_state_layout",
           "state_layout"]  # fmt: skip

FloatArray = NDArray[np.float64]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
# observation / reference indices (Obs and Ref layouts)
_PD, _U, _V, _W, _PHI, _THETA, _PSI, _P, _Q, _R, _VA, _AL, _BE, _CHI = 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15
_REF = {"altitude": 0, "course": 1, "airspeed": 2, "sideslip": 3}
_ANGLES = (6, 7, 8)


@dataclass(frozen=True)
class BlockShape:
    """Structure of one LQR block: selected (measured) states and inputs (indices in the X / Ctrl layouts), tracked
    outputs, and the number ``ni`` of internal states the law predicts (servos, command memory)."""

    states: tuple[int, ...]
    inputs: tuple[int, ...]
    tracked: tuple[str, ...]
    ni: int = 0

    @property
    def nm(self) -> int:
        return len(self.states)

    @property
    def nx(self) -> int:
        return len(self.states) + self.ni

    @property
    def nu(self) -> int:
        return len(self.inputs)

    @property
    def nt(self) -> int:
        return len(self.tracked)


@dataclass(frozen=True)
class LawShape:
    """Structure of the whole law: its blocks (the function depends on nothing else).

    An attitude-command law (a block tracks ``"pitch"``: :data:`fwctl.design.linear_common.LON_PITCH`, under TECS)
    reads the reference extended by the pitch command [rad] and the throttle [-] (``nref = 6``,
    :data:`fwctl.design.linear_common.ATTITUDE_REF`); an input no block commands (the throttle) is then the
    reference's throttle, saturated and counted as the others.
    """

    blocks: tuple[BlockShape, ...]

    @property
    def attitude(self) -> bool:
        """Whether this is an attitude-command law."""
        return any("pitch" in b.tracked for b in self.blocks)

    @property
    def nref(self) -> int:
        """Length of the reference vector: 4 (the Ref layout), 6 for an attitude-command law."""
        return NREF_ATTITUDE if self.attitude else 4


def law_shape(gains: LQRGains) -> LawShape:
    """The structure of a design's law."""
    return LawShape(tuple(BlockShape(tuple(b.sub.states), tuple(b.sub.inputs), tuple(b.sub.tracked), b.ni)
                          for b in gains.blocks))  # fmt: skip


#: Scalar constants of the law, in order, before the per-block matrices (see :func:`constant_layout`).
_SCALARS: tuple[str, ...] = (
    "dt", "w_chi", "k_turn", "phi_trim", "phi_max", "w_bank", "phi_rate_max", "zone", "ki_chi",
    "va_filter", "va_a", "va_n_avg", "zero",
)  # fmt: skip


def constant_layout(shape: LawShape) -> tuple[str, ...]:
    """Names of the entries of the constants vector ``c``: scalars, ``x0_*`` (12), ``u0_*`` / ``lo_*`` /
    ``hi_*`` / ``rate_*`` (4 each), then per block ``j``: ``elim{j}_*`` (nt), ``K{j}_r_c`` (nu x nz),
    ``T{j}_r_c`` ((nx + nu) x nt), ``Ct{j}_r_c`` (nt x nx), ``Dt{j}_r_c`` (nt x nu), and the predictor of its
    internal states ``Ai{j}_r_c`` (ni x ni), ``Bi{j}_r_c`` (ni x nu), row-major."""
    names = list(_SCALARS)
    names += [f"x0_{i}" for i in range(NX)]
    for k in ("u0", "lo", "hi", "rate"):
        names += [f"{k}_{i}" for i in range(NU)]
    for j, b in enumerate(shape.blocks):
        names += [f"elim{j}_{t}" for t in b.tracked]
        for m, (nr, nc) in (("K", (b.nu, b.nx + b.nt)), ("T", (b.nx + b.nu, b.nt)), ("Ct", (b.nt, b.nx)),
                            ("Dt", (b.nt, b.nu)), ("Ai", (b.ni, b.ni)), ("Bi", (b.ni, b.nu))):  # fmt: skip
            names += [f"{m}{j}_{r}_{c}" for r in range(nr) for c in range(nc)]
    return tuple(names)


def state_layout(shape: LawShape) -> tuple[str, ...]:
    """Names of the entries of the state vector ``s``: each block's integrators ``xi{j}_<tracked>``, the previous
    inputs ``u_prev_*`` (4), the course loop's ``phi_c``, ``phi_off``, ``chi_int`` [rad, rad, rad s], the counters
    ``steps``, ``saturated_steps``, ``bank_limited_steps`` and the airspeed filter's wind estimate
    ``wind_n``, ``wind_e``, ``wind_d`` [m/s] with its sample count ``va_samples``, and each block's predicted
    internal states ``w{j}_<k>`` (servo positions and rates, commands in flight; deviations from trim)."""
    names = [f"xi{j}_{t}" for j, b in enumerate(shape.blocks) for t in b.tracked]
    names += [f"u_prev_{i}" for i in range(NU)]
    names += ["phi_c", "phi_off", "chi_int", "steps", "saturated_steps", "bank_limited_steps",
              "wind_n", "wind_e", "wind_d", "va_samples"]  # fmt: skip
    names += [f"w{j}_{k}" for j, b in enumerate(shape.blocks) for k in range(b.ni)]
    return tuple(names)


#: Constants every design point of a schedule shares (sample period, limits, airspeed filter, the NaN probe): the
#: scheduled law takes them from its base design; ``ki_chi`` follows from the interpolated ``w_chi``.
_SHARED: tuple[str, ...] = ("dt", "phi_max", "zone", "va_filter", "va_a", "va_n_avg", "zero", "ki_chi")
_SHARED_PREFIXES = ("lo_", "hi_", "rate_", "elim")
#: The scheduled law's extra states: the low-passed scheduling airspeed [m/s] and altitude [m].
SCHEDULE_STATES: tuple[str, ...] = ("sched_va", "sched_h")


def interpolated_names(shape: LawShape) -> tuple[str, ...]:
    """The constants (:func:`constant_layout` names) the scheduled law interpolates between its design points:
    trim, course loop and every block matrix (all but the shared ones)."""
    return tuple(n for n in constant_layout(shape) if n not in _SHARED and not n.startswith(_SHARED_PREFIXES))


def scheduled_state_layout(shape: LawShape) -> tuple[str, ...]:
    """:func:`state_layout` and the scheduling variables :data:`SCHEDULE_STATES`."""
    return state_layout(shape) + SCHEDULE_STATES


def scheduled_constant_layout(shape: LawShape, n_va: int, n_h: int) -> tuple[str, ...]:
    """Names of the scheduled law's constants: the base design's :func:`constant_layout`, the grid ``va_<i>``
    [m/s] and ``alt_<j>`` [m], the scheduling low-pass blend factor ``a_sched``, then the gain table: per design
    point ``p`` (airspeed outermost) its :func:`interpolated_names` as ``g{p}_<name>``."""
    names = list(constant_layout(shape)) + [f"va_{i}" for i in range(n_va)] + [f"alt_{j}" for j in range(n_h)]
    names.append("a_sched")
    interp = interpolated_names(shape)
    for p in range(n_va * n_h):
        names += [f"g{p}_{n}" for n in interp]
    return tuple(names)


def constants(gains: LQRGains, airspeed_filter: AirspeedFilter) -> FloatArray:
    """The constants vector ``c`` (:func:`constant_layout`) of a design and its airspeed filter."""
    g, f, cl = gains, airspeed_filter, gains.course
    lo, hi, rate = g.limits.arrays()
    val = [g.dt, cl.w_chi, cl.k_turn, cl.phi_trim, cl.phi_max, cl.w_bank, cl.phi_rate_max, cl.zone, cl.ki,
           float(f.settings.enabled), f.blend, float(f.startup_samples), 0.0]  # fmt: skip
    parts = [np.array(val, dtype=float), g.x0, g.u0, lo, hi, rate]
    for b in g.blocks:
        parts.append(np.array([getattr(g.error_limits, t) for t in b.sub.tracked], dtype=float))
        parts += [np.asarray(m, dtype=float).ravel() for m in (b.K, b.T, b.Ct, b.Dt, b.Ai, b.Bi)]
    out = np.concatenate(parts)
    if out.size != len(constant_layout(law_shape(g))):
        raise ValueError("the LQR design's matrices do not match its blocks' structure")
    return out


def initial_state(gains: LQRGains) -> FloatArray:
    """State vector after a reset: zero integrators, the trim input as the previous input, ``phi_c`` at trim."""
    shape = law_shape(gains)
    names = state_layout(shape)
    s = np.zeros(len(names))
    i = names.index("u_prev_0")
    s[i : i + NU] = gains.u0
    s[names.index("phi_c")] = gains.course.phi_trim
    return s


# -- the expression ----------------------------------------------------------------------------------------------
def _sel(c: Any, a: Any, b: Any) -> Any:
    return ca.if_else(c, a, b)


def _max(a: Any, b: Any) -> Any:
    """Python's ``max(a, b)`` (and numpy's ``maximum`` on numbers): ``b`` if ``b > a`` else ``a``."""
    return _sel(b > a, b, a)


def _min(a: Any, b: Any) -> Any:
    """Python's ``min(a, b)``: ``b`` if ``b < a`` else ``a``."""
    return _sel(b < a, b, a)


def _wrap_pi(a: Any) -> Any:
    """:func:`fwctl.model.frames.wrap_pi`: ``a`` inside (-pi, pi], else ``pi - (pi - a) mod 2 pi`` (floor modulo)."""
    m = ca.fmod(_PI - a, _TWO_PI)
    m = _sel(m < 0.0, m + _TWO_PI, m)
    inside = ca.logic_and(a > -_PI, a <= _PI)
    return _sel(inside, a, _PI - m)


def _dot(row: list[Any], v: list[Any]) -> Any:
    """``row . v`` summed in index order."""
    acc = row[0] * v[0]
    for a, b in zip(row[1:], v[1:], strict=True):
        acc = acc + a * b
    return acc


def _airspeed_filter(y: list[Any], s: dict[str, Any], c: dict[str, Any]) -> list[Any]:
    """:meth:`fwctl.design.airspeed_filter.AirspeedFilter.apply` with ``velocity=True`` (updates ``s``): ``y`` with
    the filtered airspeed and the body velocity relative to the filtered air mass, when the filter is on (the
    filter's one definition, :func:`fwctl.design.airspeed_filter.filter_step`, traced)."""
    wind = (s["wind_n"], s["wind_e"], s["wind_d"])
    va_f, wf, n1, v_rel = filter_step(y, wind, s["va_samples"], c["va_a"], c["va_n_avg"], CASADI)
    on = c["va_filter"] == 1.0
    for k, new in (("wind_n", wf[0]), ("wind_e", wf[1]), ("wind_d", wf[2]), ("va_samples", n1)):
        s[k] = _sel(on, new, s[k])
    y = list(y)
    for i, new in ((_VA, va_f), (_U, v_rel[0]), (_V, v_rel[1]), (_W, v_rel[2])):
        y[i] = _sel(on, new, y[i])
    return y


def _course(y: list[Any], ref: list[Any], s: dict[str, Any], c: dict[str, Any]) -> Any:
    """Course loop, its integral and the bank-limit protection (:class:`fwctl.design.lqr.CourseLoop`; updates
    ``s``): the bank command the blocks track [rad]."""
    dt, pm = c["dt"], c["phi_max"]
    e_chi = _wrap_pi(y[_CHI] - ref[_REF["course"]])
    phi_c = c["phi_trim"] - (c["w_chi"] * e_chi + c["ki_chi"] * s["chi_int"]) / c["k_turn"]
    sat = ca.fabs(phi_c) >= pm
    phi_c = _min(_max(phi_c, -pm), pm)
    step = c["phi_rate_max"] * dt
    phi_c = _min(_max(phi_c, s["phi_c"] - step), s["phi_c"] + step)
    s["chi_int"] = _sel(ca.logic_and(ca.fabs(e_chi) <= c["zone"], ca.logic_not(sat)), s["chi_int"] + e_chi * dt,
                        s["chi_int"])  # fmt: skip
    s["phi_c"] = phi_c
    s["bank_limited_steps"] = s["bank_limited_steps"] + _sel(sat, 1.0, 0.0)
    phi, theta = y[_PHI], y[_THETA]
    phi_dot = y[_P] + (y[_Q] * ca.sin(phi) + y[_R] * ca.cos(phi)) * ca.tan(theta)
    pred = phi + phi_dot / c["w_bank"]
    over = ca.fabs(pred) - pm
    grow = _sel(over > 0.0, ca.copysign(over, pred) * c["w_bank"] * dt, 0.0)
    s["phi_off"] = (s["phi_off"] + grow) * _max(0.0, 1.0 - c["w_chi"] * dt)
    return phi_c - s["phi_off"]


def _error(t: str, y: list[Any], ref: list[Any], phi_c: Any) -> Any:
    """Tracking error ``y_t - ref`` (:func:`fwctl.design.lqr.lqr_errors`)."""
    if t == "bank":
        return _wrap_pi(y[_PHI] - phi_c)
    if t == "altitude":
        return -y[_PD] - ref[0]
    if t == "airspeed":
        return y[_VA] - ref[2]
    if t == "course":
        return _wrap_pi(y[_CHI] - ref[1])
    if t == "sideslip":
        return y[_BE] - ref[3]
    if t == "pitch":
        return _wrap_pi(y[_THETA] - ref[ATTITUDE_REF["pitch"]])
    raise ValueError(f"unknown tracked output {t!r}")


def _matrix(c: dict[str, Any], name: str, nr: int, nc: int) -> list[list[Any]]:
    return [[c[f"{name}_{r}_{k}"] for k in range(nc)] for r in range(nr)]


def _schedule(y: list[Any], s: dict[str, Any], c: dict[str, Any], cv: Any, shape: LawShape, n_va: int,
              n_h: int) -> dict[str, Any]:  # fmt: skip
    """The scheduled law's constants at this sample (updates ``s``): the scheduling airspeed (the airspeed filter's
    output) and altitude low-passed (started at the first sample after a reset), and every
    :func:`interpolated_names` constant interpolated linearly in both on the grid (clamped at its ends)."""
    base = len(constant_layout(shape))
    va_g = [cv[base + i] for i in range(n_va)]
    h_g = [cv[base + n_va + j] for j in range(n_h)]
    a = cv[base + n_va + n_h]
    off = base + n_va + n_h + 1
    first = s["steps"] == 0.0
    meas = {"sched_va": y[_VA], "sched_h": -y[_PD]}
    for k, m in meas.items():
        s[k] = _sel(first, m, s[k] + a * (m - s[k]))
    wv, wh = hat_weights(s["sched_va"], va_g, CASADI), hat_weights(s["sched_h"], h_g, CASADI)
    w = [p * q for p in wv for q in wh]
    names = interpolated_names(shape)
    n = len(names)
    c = dict(c)
    for k, name in enumerate(names):
        acc = w[0] * cv[off + k]
        for p in range(1, len(w)):
            acc = acc + w[p] * cv[off + p * n + k]
        c[name] = acc
    c["ki_chi"] = c["w_chi"] * c["w_chi"] / 4.0  # CourseLoop.ki of the interpolated course bandwidth
    return c


def _law(sv: Any, yv: Any, rv: Any, cv: Any, shape: LawShape,
         schedule: tuple[int, int] | None = None) -> tuple[list[Any], Any, Any]:  # fmt: skip
    """The expressions of one sample: inputs (Ctrl layout), next state vector, NaN flag; ``schedule``: the grid
    size ``(n_va, n_h)`` of the scheduled law (its constants interpolated at the current condition)."""
    cn = constant_layout(shape)
    sn = state_layout(shape) if schedule is None else scheduled_state_layout(shape)
    c = {k: cv[i] for i, k in enumerate(cn)}
    s = {k: sv[i] for i, k in enumerate(sn)}
    y0, ref = [yv[i] for i in range(NOBS)], [rv[i] for i in range(shape.nref)]
    flag = (_dot([1.0] * NOBS, y0) + _dot([1.0] * shape.nref, ref)) * c["zero"]
    y = _airspeed_filter(y0, s, c)
    if schedule is not None:
        c = _schedule(y, s, c, cv, shape, *schedule)
    dx = [y[i] - c[f"x0_{i}"] for i in range(NX)]
    for i in _ANGLES:
        dx[i] = _wrap_pi(dx[i])
    phi_c = _course(y, ref, s, c)
    u_prev = [s[f"u_prev_{i}"] for i in range(NU)]
    u_cmd = [c[f"u0_{i}"] for i in range(NU)]
    if shape.attitude:  # the inputs no block commands (the throttle): the reference's, passed through
        mine = {i for b in shape.blocks for i in b.inputs}
        for i in range(NU):
            if i not in mine:
                u_cmd[i] = ref[ATTITUDE_REF["throttle"]]
    integrable = []
    for j, b in enumerate(shape.blocks):
        lim = [c[f"elim{j}_{t}"] for t in b.tracked]
        e_raw = [_error(t, y, ref, phi_c) for t in b.tracked]
        e = [_min(_max(v, -m), m) for v, m in zip(e_raw, lim, strict=True)]
        integrable.append([_sel(ca.fabs(v) <= m, v, 0.0) for v, m in zip(e_raw, lim, strict=True)])
        dxs = [dx[i] for i in b.states] + [s[f"w{j}_{k}"] for k in range(b.ni)]
        u0b = [c[f"u0_{i}"] for i in b.inputs]
        du_prev = [u_prev[i] - u0 for i, u0 in zip(b.inputs, u0b, strict=True)]
        Ct, Dt = _matrix(c, f"Ct{j}", b.nt, b.nx), _matrix(c, f"Dt{j}", b.nt, b.nu)
        r_model = [_dot(Ct[r], dxs) + _dot(Dt[r], du_prev) - e[r] for r in range(b.nt)]
        T = _matrix(c, f"T{j}", b.nx + b.nu, b.nt)
        xu = [_dot(T[r], r_model) for r in range(b.nx + b.nu)]
        z_dev = [dxs[i] - xu[i] for i in range(b.nx)] + [s[f"xi{j}_{t}"] for t in b.tracked]
        K = _matrix(c, f"K{j}", b.nu, b.nx + b.nt)
        for r, i in enumerate(b.inputs):
            u_cmd[i] = u0b[r] + (xu[b.nx + r] - _dot(K[r], z_dev))
    # position and rate saturation (fwctl.design.lqr.saturate)
    u, sign = [], []
    for i in range(NU):
        lo = _max(c[f"lo_{i}"], u_prev[i] - c[f"rate_{i}"] * c["dt"])
        hi = _min(c[f"hi_{i}"], u_prev[i] + c[f"rate_{i}"] * c["dt"])
        ui = _min(_max(u_cmd[i], lo), hi)
        u.append(ui)
        sign.append(_sel(u_cmd[i] > ui + 1e-12, 1.0, _sel(u_cmd[i] < ui - 1e-12, -1.0, 0.0)))
    # conditional integration (fwctl.design.linear_common.conditional_integrate)
    for j, b in enumerate(shape.blocks):
        K = _matrix(c, f"K{j}", b.nu, b.nx + b.nt)
        for k, t in enumerate(b.tracked):
            step = c["dt"] * integrable[j][k]
            blocked = 0.0
            for r, i in enumerate(b.inputs):
                blocked = ca.logic_or(blocked, sign[i] * (-K[r][b.nx + k] * step) > 0.0)
            xi = s[f"xi{j}_{t}"]
            s[f"xi{j}_{t}"] = _sel(blocked, xi, xi + step)
    s["steps"] = s["steps"] + 1.0
    any_sat = ca.logic_or(ca.logic_or(sign[0] != 0.0, sign[1] != 0.0), ca.logic_or(sign[2] != 0.0, sign[3] != 0.0))
    s["saturated_steps"] = s["saturated_steps"] + _sel(any_sat, 1.0, 0.0)
    for i in range(NU):
        s[f"u_prev_{i}"] = u[i]
    # the predictor of the internal states, driven by the command issued (fwctl.design.linear_common.AugmentedModel)
    for j, b in enumerate(shape.blocks):
        if b.ni:
            w = [s[f"w{j}_{k}"] for k in range(b.ni)]
            du = [u[i] - c[f"u0_{i}"] for i in b.inputs]
            Ai, Bi = _matrix(c, f"Ai{j}", b.ni, b.ni), _matrix(c, f"Bi{j}", b.ni, b.nu)
            for k in range(b.ni):
                s[f"w{j}_{k}"] = _dot(Ai[k], w) + _dot(Bi[k], du)
    return u, ca.vertcat(*(s[k] for k in sn)), flag


def _symbols(shape: LawShape) -> tuple[Any, Any, Any, Any]:
    return (ca.SX.sym("s", len(state_layout(shape))), ca.SX.sym("y", NOBS), ca.SX.sym("ref", shape.nref),
            ca.SX.sym("c", len(constant_layout(shape))))  # fmt: skip


def _build(shape: LawShape) -> ca.Function:
    sv, yv, rv, cv = _symbols(shape)
    u, s_next, flag = _law(sv, yv, rv, cv, shape)
    return ca.Function("lqr_step", [sv, yv, rv, cv], [ca.vertcat(*u), s_next, flag],
                       ["s", "y", "ref", "c"], ["u", "s_next", "flag"])  # fmt: skip


_FUNCTIONS: dict[tuple[LawShape, bool], ca.Function] = {}
_SCHEDULED: dict[tuple[LawShape, int, int, bool], ca.Function] = {}


def scheduled_function(shape: LawShape, n_va: int, n_h: int, compiled: bool = True) -> ca.Function:
    """``lqr_scheduled(s, y, ref, c) -> (u, s_next, flag)``: the law with its constants interpolated on an
    ``n_va`` x ``n_h`` grid (state :func:`scheduled_state_layout`, constants :func:`scheduled_constant_layout`),
    built once per process and structure; ``compiled`` as :func:`lqr_function`."""
    key = (shape, int(n_va), int(n_h), bool(compiled))
    if key not in _SCHEDULED:
        fn = _SCHEDULED.get((*key[:3], False))
        if fn is None:
            sv = ca.SX.sym("s", len(scheduled_state_layout(shape)))
            cv = ca.SX.sym("c", len(scheduled_constant_layout(shape, n_va, n_h)))
            yv, rv = ca.SX.sym("y", NOBS), ca.SX.sym("ref", 4)
            u, s_next, flag = _law(sv, yv, rv, cv, shape, (int(n_va), int(n_h)))
            fn = ca.Function("lqr_scheduled", [sv, yv, rv, cv], [ca.vertcat(*u), s_next, flag],
                             ["s", "y", "ref", "c"], ["u", "s_next", "flag"])  # fmt: skip
            _SCHEDULED[(*key[:3], False)] = fn
        if compiled:
            fn = compiled_or_interpreted([fn], "the scheduled LQR control law")[0]
        _SCHEDULED[key] = fn
    return _SCHEDULED[key]


def lqr_function(shape: LawShape, compiled: bool = True) -> ca.Function:
    """``lqr_step(s, y, ref, c) -> (u, s_next, flag)`` for the structure ``shape``, built once per process;
    ``compiled``: the C library of the disk cache (CasADi's interpreter when there is no C compiler)."""
    key = (shape, bool(compiled))
    if key not in _FUNCTIONS:
        fn = _FUNCTIONS.get((shape, False)) or _build(shape)
        _FUNCTIONS[(shape, False)] = fn
        if compiled:
            _FUNCTIONS[key] = compiled_or_interpreted([fn], "the LQR control law")[0]
    return _FUNCTIONS[key]


def law_jacobians(
    gains: LQRGains, airspeed_filter: AirspeedFilter, s: FloatArray, y: FloatArray, ref: FloatArray
) -> dict[str, FloatArray]:
    """Jacobians of one sample of the law at ``(s, y, ref)``, by automatic differentiation of the same expression.

    Returns
    -------
    dict
        ``"du_ds"``, ``"du_dy"``, ``"du_dref"`` (NU rows) and ``"ds_ds"``, ``"ds_dy"``, ``"ds_dref"``
        (state-vector rows): the discrete small-signal law about that point (away from the selections' switching
        points, where the law is piecewise smooth).
    """
    shape = law_shape(gains)
    sv, yv, rv, cv = _symbols(shape)
    u, s_next, _ = _law(sv, yv, rv, cv, shape)
    u = ca.vertcat(*u)
    outs = [ca.jacobian(u, sv), ca.jacobian(u, yv), ca.jacobian(u, rv), ca.jacobian(s_next, sv),
            ca.jacobian(s_next, yv), ca.jacobian(s_next, rv)]  # fmt: skip
    fn = ca.Function("lqr_jac", [sv, yv, rv, cv], outs)
    vals = fn(s, y, ref, constants(gains, airspeed_filter))
    keys = ("du_ds", "du_dy", "du_dref", "ds_ds", "ds_dy", "ds_dref")
    return {k: np.array(v.full()) for k, v in zip(keys, vals, strict=True)}
