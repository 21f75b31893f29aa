"""The linear MPC's work around its QP as two compiled CasADi functions (full or attitude model, no delay
compensation).

The attitude-command law (model ``"attitude"``, under TECS) reads the reference extended by the pitch command and
the throttle (:data:`fwctl.design.linear_common.ATTITUDE_REF`) and passes the throttle through the same limits.

With servo states in the prediction model, ``mpc_post`` also propagates their prediction from the command issued.

:func:`mpc_functions` gives ``mpc_pre(s, y, ref, c) -> (v, e_raw, s_mid, flag)`` and
``mpc_post(s_mid, e_raw, du0, c) -> (u, s_next)``: what :meth:`fwctl.design.mpc.MPCController.step` does before
and after :meth:`fwctl.design.mpc.LinearMPC.solve` -- the airspeed filter (its one definition,
:func:`fwctl.design.airspeed_filter.filter_step`), the state deviation with wrapped angles, the clipped tracking
errors, the model reference ``r = Ct dx + Dt du_prev - e`` and the data vector ``v = (z0, r, du_prev)``; then,
for the plan's first move ``du0``, the position and rate saturation, the saturation side of each input (also at
a bound within the QP's margin) and the conditional integration. The state vector ``s`` (:func:`state_layout`)
holds the integrators, the previous input and the filter's wind estimate and sample count; the constants ``c``
(:func:`constants`) the trim, limits, error limits, ``Ct``, ``Dt``, the integral gains and the filter
coefficients. The expressions follow the numpy step operation for operation (the matrix products as sums in
column order), so both agree to round-off: ``tests/test_mpc.py`` flies both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from fwctl.design.linear_common import ATTITUDE_REF, NREF_ATTITUDE
from fwctl.design.lqr_law import _airspeed_filter, _dot, _error, _max, _min, _sel, _wrap_pi
from fwctl.model.compile import compiled_or_interpreted
from fwctl.model.state import NOBS, NU, NX

if TYPE_CHECKING:
    from fwctl.design.mpc import MPCController

__all__ = ["constant_layout", "constants", "mpc_functions", "state_layout"]

FloatArray = NDArray[np.float64]
_ANGLES = (6, 7, 8)


def _attitude(tracked: tuple[str, ...]) -> bool:
    """Whether the law is the attitude-command one (under TECS): its reference has the pitch command and the
    throttle after the Ref layout (:data:`fwctl.design.linear_common.ATTITUDE_REF`)."""
    return "pitch" in tracked


def state_layout(tracked: tuple[str, ...], ni: int = 0) -> tuple[str, ...]:
    """Entries of the state vector: integrators ``xi_<tracked>``, ``u_prev_*`` (4), the airspeed filter's wind
    ``wind_n``, ``wind_e``, ``wind_d`` [m/s] and its sample count ``va_samples``, then the ``ni`` predicted servo
    states ``w_<k>`` of the prediction model (:attr:`fwctl.design.linear_common.AugmentedModel.internal`); an
    attitude-command law (``"pitch"`` tracked) last carries the reference's throttle ``throttle_cmd`` from
    ``mpc_pre`` to ``mpc_post``."""
    extra = ("throttle_cmd",) if _attitude(tracked) else ()
    return (*(f"xi_{t}" for t in tracked), *(f"u_prev_{i}" for i in range(NU)), "wind_n", "wind_e", "wind_d",
            "va_samples", *(f"w_{k}" for k in range(ni)), *extra)  # fmt: skip


def constant_layout(nx: int, nu: int, tracked: tuple[str, ...], ni: int = 0) -> tuple[str, ...]:
    """Entries of the constants vector: ``x0_*`` (12), ``u0_*``, ``lo_*``, ``hi_*``, ``rate_dt_*`` (4 each),
    ``elim_<tracked>``, ``Ct_r_c`` (nt x nx, nx the model's states: measured and servo), ``Dt_r_c`` (nt x nu),
    ``Ki_r_c`` (nu x nt) of the model's ``nu`` inputs, ``dt``, ``tol``, the filter's ``va_filter``, ``va_a``,
    ``va_n_avg`` and ``zero``, then the servo predictor ``Ai_r_c`` (ni x ni) and ``Bi_r_c`` (ni x nu)."""
    nt = len(tracked)
    names = [f"x0_{i}" for i in range(NX)]
    for k in ("u0", "lo", "hi", "rate_dt"):
        names += [f"{k}_{i}" for i in range(NU)]
    names += [f"elim_{t}" for t in tracked]
    names += [f"Ct_{r}_{c}" for r in range(nt) for c in range(nx)]
    names += [f"Dt_{r}_{c}" for r in range(nt) for c in range(nu)]
    names += [f"Ki_{r}_{c}" for r in range(nu) for c in range(nt)]
    names += ["dt", "tol", "va_filter", "va_a", "va_n_avg", "zero"]
    names += [f"Ai_{r}_{c}" for r in range(ni) for c in range(ni)]
    names += [f"Bi_{r}_{c}" for r in range(ni) for c in range(nu)]
    return tuple(names)


def constants(ctrl: MPCController) -> FloatArray:
    """The constants vector of a full-model :class:`~fwctl.design.mpc.MPCController`."""
    a, f = ctrl.aug, ctrl.airspeed_filter
    parts = [ctrl.x0, ctrl.u0, ctrl._lo, ctrl._hi, ctrl._rate_dt, ctrl._elim, a.Ct.ravel(), a.Dt.ravel(),
             ctrl._Ki.ravel(), np.array([ctrl.dt, ctrl._bound_tol, float(f.settings.enabled), f.blend,
                                         float(f.startup_samples), 0.0]), a.Ai.ravel(), a.Bi.ravel()]  # fmt: skip
    return np.concatenate([np.asarray(p, dtype=float) for p in parts])


def _build(states: tuple[int, ...], inputs: tuple[int, ...], tracked: tuple[str, ...], ni: int = 0
           ) -> tuple[ca.Function, ca.Function]:  # fmt: skip
    nx, nu, nt = len(states) + ni, len(inputs), len(tracked)
    sn, cn = state_layout(tracked, ni), constant_layout(nx, nu, tracked, ni)
    attitude = _attitude(tracked)
    nref = NREF_ATTITUDE if attitude else 4
    sv, yv, rv = ca.SX.sym("s", len(sn)), ca.SX.sym("y", NOBS), ca.SX.sym("ref", nref)
    cv = ca.SX.sym("c", len(cn))
    c = {k: cv[i] for i, k in enumerate(cn)}
    s = {k: sv[i] for i, k in enumerate(sn)}
    y0, ref = [yv[i] for i in range(NOBS)], [rv[i] for i in range(nref)]
    flag = (_dot([1.0] * NOBS, y0) + _dot([1.0] * nref, ref)) * c["zero"]
    if attitude:
        s["throttle_cmd"] = ref[ATTITUDE_REF["throttle"]]
    y = _airspeed_filter(y0, s, c)
    dx = [y[i] - c[f"x0_{i}"] for i in range(NX)]
    for i in _ANGLES:
        dx[i] = _wrap_pi(dx[i])
    du_prev = [s[f"u_prev_{i}"] - c[f"u0_{i}"] for i in inputs]
    e_raw = [_error(t, y, ref, 0.0) for t in tracked]
    e = [_min(_max(v, -c[f"elim_{t}"]), c[f"elim_{t}"]) for v, t in zip(e_raw, tracked, strict=True)]
    dxs = [dx[i] for i in states] + [s[f"w_{k}"] for k in range(ni)]
    r_model = [_dot([c[f"Ct_{r}_{k}"] for k in range(nx)], dxs) + _dot([c[f"Dt_{r}_{k}"] for k in range(nu)], du_prev)
               - e[r] for r in range(nt)]  # fmt: skip
    xi = [s[f"xi_{t}"] for t in tracked]
    v = ca.vertcat(*dxs, *xi, *r_model, *du_prev)
    s_mid = ca.vertcat(*(s[k] for k in sn))
    pre = ca.Function("mpc_pre", [sv, yv, rv, cv], [v, ca.vertcat(*e_raw), s_mid, flag],
                      ["s", "y", "ref", "c"], ["v", "e_raw", "s_mid", "flag"])  # fmt: skip
    # after the QP: the first move du0 (deviation from trim) of the plan
    sm, ev, dv = ca.SX.sym("s_mid", len(sn)), ca.SX.sym("e_raw", nt), ca.SX.sym("du0", nu)
    s = {k: sm[i] for i, k in enumerate(sn)}
    u_prev = [s[f"u_prev_{i}"] for i in range(NU)]
    u, sign = [], []
    for i in range(NU):
        u_cmd = c[f"u0_{i}"] + dv[inputs.index(i)] if i in inputs else c[f"u0_{i}"]
        if attitude and i not in inputs:  # the throttle of the attitude-command law: the reference's
            u_cmd = s["throttle_cmd"]
        lo = _max(c[f"lo_{i}"], u_prev[i] - c[f"rate_dt_{i}"])
        hi = _min(c[f"hi_{i}"], u_prev[i] + c[f"rate_dt_{i}"])
        ui = _min(_max(u_cmd, lo), hi)
        side = _sel(u_cmd >= hi - c["tol"], 1.0, _sel(u_cmd <= lo + c["tol"], -1.0, 0.0))
        sign.append(_sel(u_cmd > ui + 1e-12, 1.0, _sel(u_cmd < ui - 1e-12, -1.0, side)))
        u.append(ui)
    for k, t in enumerate(tracked):
        integ = _sel(ca.fabs(ev[k]) <= c[f"elim_{t}"], ev[k], 0.0)
        step = c["dt"] * integ
        blocked = 0.0
        for r, i in enumerate(inputs):
            blocked = ca.logic_or(blocked, sign[i] * (-c[f"Ki_{r}_{k}"] * step) > 0.0)
        s[f"xi_{t}"] = _sel(blocked, s[f"xi_{t}"], s[f"xi_{t}"] + step)
    if ni:  # the servo predictor, driven by the command issued (it acts over the next sample)
        w = [s[f"w_{k}"] for k in range(ni)]
        du = [u[i] - c[f"u0_{i}"] for i in inputs]
        for k in range(ni):
            s[f"w_{k}"] = (_dot([c[f"Ai_{k}_{j}"] for j in range(ni)], w)
                           + _dot([c[f"Bi_{k}_{j}"] for j in range(nu)], du))  # fmt: skip
    for i in range(NU):
        s[f"u_prev_{i}"] = u[i]
    post = ca.Function("mpc_post", [sm, ev, dv, cv], [ca.vertcat(*u), ca.vertcat(*(s[k] for k in sn))],
                       ["s_mid", "e_raw", "du0", "c"], ["u", "s_next"])  # fmt: skip
    return pre, post


_FUNCTIONS: dict[tuple[Any, ...], tuple[ca.Function, ca.Function]] = {}


def mpc_functions(states: tuple[int, ...], inputs: tuple[int, ...], tracked: tuple[str, ...], compiled: bool = True,
                  ni: int = 0) -> tuple[ca.Function, ca.Function]:  # fmt: skip
    """``(mpc_pre, mpc_post)`` for a full model with these (measured) states, inputs, tracked outputs and ``ni``
    predicted servo states, built once per process; ``compiled``: the C libraries of the disk cache (CasADi's
    interpreter without a C compiler)."""
    key = (tuple(states), tuple(inputs), tuple(tracked), int(ni), bool(compiled))
    if key not in _FUNCTIONS:
        base = (*key[:4], False)
        fns = _FUNCTIONS.get(base) or _build(key[0], key[1], key[2], key[3])
        _FUNCTIONS[base] = fns
        if compiled:
            _FUNCTIONS[key] = tuple(compiled_or_interpreted(list(fns), "the MPC's pre- and post-processing"))  # type: ignore[assignment]
    return _FUNCTIONS[key]
