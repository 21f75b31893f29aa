"""The nonlinear MPC's work before its QP as one CasADi function (for the C export, :mod:`fwctl.export.nmpc`).

:func:`pre_function` gives ``fwctl_nmpc_pre(s, y, ref, c) -> (z_meas, wind, ref_eff, v, e_raw, s_mid, flag)``:
what :meth:`fwctl.design.nmpc.NMPCController.step` does before :meth:`fwctl.design.nmpc.RTISolver.feedback` -- the
airspeed filter (its one definition, :func:`fwctl.design.airspeed_filter.filter_step`), the prediction's wind, the
clipped tracking errors and the references they give, the measured shooting state and the linear MPC's data vector
of the fallback -- operation for operation, so both agree to round-off (``tests/test_export_nmpc.py`` flies both).
After the QP the NMPC's step is the linear MPC's ``mpc_post`` (:mod:`fwctl.design.mpc_law`: saturation, saturation
sides, conditional integration), which reads the same state and constants vectors.
"""

from __future__ import annotations

import casadi as ca

from fwctl.design.lqr_law import _dot, _error, _max, _min, _wrap_pi

__all__ = ["EXTRA_CONSTANTS", "pre_function"]

#: Entries of the constants vector after those of :func:`fwctl.design.mpc_law.constant_layout`: the low-pass gain
#: of the NMPC's own wind estimate (airspeed filter off) and the steady wind of the prediction [m/s].
EXTRA_CONSTANTS: tuple[str, ...] = ("wind_k", "steady_n", "steady_e", "steady_d")


def pre_function(states: tuple[int, ...], tracked: tuple[str, ...], it: tuple[int, ...], wind_mode: str,
                 filter_on: bool, ni: int = 0) -> ca.Function:  # fmt: skip
    """``fwctl_nmpc_pre(s, y, ref, c) -> (z_meas, wind, ref_eff, v, e_raw, s_mid, flag)``: the NMPC's step before
    its QP, as :meth:`fwctl.design.nmpc.NMPCController.step` computes it.

    Parameters
    ----------
    states : tuple of int
        Shooting states (X layout).
    tracked : tuple of str
        Tracked outputs; ``it`` their rows in ``(altitude, course, airspeed, sideslip)``.
    it : tuple of int
    wind_mode : {"filter", "lowpass", "steady"}
        The prediction's wind: the airspeed filter's estimate, the NMPC's own low-pass of the measured wind
        (``wind_k``), or the constant ``steady_*``.
    filter_on : bool
        The airspeed filter is enabled (its airspeed is the fed-back one).
    ni : int
        Servo states of the prediction (``NMPCSettings.servo_model``): the state carries their prediction ``w_k`` as
        deviations from their rest at the trim input, the constants that rest ``w0_k`` after :data:`EXTRA_CONSTANTS`
        (the shooting state holds them absolute, ``w0_k + w_k``), ``mpc_post`` with ``ni`` propagates them.

    Notes
    -----
    The state ``s`` has the layout of :func:`fwctl.design.mpc_law.state_layout` (integrators, previous input, the
    wind, the filter's sample count); the constants ``c`` that of :func:`fwctl.design.mpc_law.constant_layout`
    followed by :data:`EXTRA_CONSTANTS`, so that ``mpc_post`` reads the same vector.
    """
    from fwctl.design.airspeed_filter import filter_step, measured_wind
    from fwctl.design.mpc_law import constant_layout, state_layout
    from fwctl.model.frames import CASADI
    from fwctl.model.state import NOBS, NU, NX, Obs

    if wind_mode not in ("filter", "lowpass", "steady"):
        raise ValueError(f"unknown wind mode {wind_mode!r}")
    nm, nt = len(states), len(tracked)
    nx = nm + ni
    sn = state_layout(tracked, ni)
    cn = (*constant_layout(nx, NU, tracked, ni), *EXTRA_CONSTANTS, *(f"w0_{k}" for k in range(ni)))
    sv, yv, rv, cv = ca.SX.sym("s", len(sn)), ca.SX.sym("y", NOBS), ca.SX.sym("ref", 4), ca.SX.sym("c", len(cn))
    c = {k: cv[i] for i, k in enumerate(cn)}
    s = {k: sv[i] for i, k in enumerate(sn)}
    y0, ref = [yv[i] for i in range(NOBS)], [rv[i] for i in range(4)]
    flag = (_dot([1.0] * NOBS, y0) + _dot([1.0] * 4, ref)) * c["zero"]
    y = list(y0)
    wk = ("wind_n", "wind_e", "wind_d")
    if filter_on:  # AirspeedFilter.apply: the airspeed filtered, the (ground-relative) velocities kept
        va_f, wf, n1, _ = filter_step(y0, tuple(s[k] for k in wk), s["va_samples"], c["va_a"], c["va_n_avg"], CASADI)
        for k, new in zip(wk, wf, strict=True):
            s[k] = new
        s["va_samples"] = n1
        y[Obs.VA] = va_f
    if wind_mode == "filter":
        wind = [s[k] for k in wk]
    elif wind_mode == "lowpass":
        wm = measured_wind(y, CASADI)
        for j, k in enumerate(wk):
            s[k] = s[k] + c["wind_k"] * (wm[j] - s[k])
        wind = [s[k] for k in wk]
    else:
        wind = [c["steady_n"], c["steady_e"], c["steady_d"]]
    e_raw = [_error(t, y, ref, 0.0) for t in tracked]
    e = [_min(_max(v, -c[f"elim_{t}"]), c[f"elim_{t}"]) for v, t in zip(e_raw, tracked, strict=True)]
    y_t = [-y[Obs.PD], y[Obs.CHI], y[Obs.VA], y[Obs.BETA]]
    ref_eff = list(ref)
    for j, i in enumerate(it):
        ref_eff[i] = y_t[i] - e[j]
    xi = [s[f"xi_{t}"] for t in tracked]
    w = [s[f"w_{k}"] for k in range(ni)]
    z_meas = [y[i] for i in states] + [c[f"w0_{k}"] + w[k] for k in range(ni)] + xi
    dx = [y[i] - c[f"x0_{i}"] for i in range(NX)]
    for i in (Obs.PHI, Obs.THETA, Obs.PSI):
        dx[i] = _wrap_pi(dx[i])
    dxs = [dx[i] for i in states] + w
    du_prev = [s[f"u_prev_{i}"] - c[f"u0_{i}"] for i in range(NU)]
    r_lin = [_dot([c[f"Ct_{r}_{k}"] for k in range(nx)], dxs) + _dot([c[f"Dt_{r}_{k}"] for k in range(NU)], du_prev)
             - e[r] for r in range(nt)]  # fmt: skip
    v = ca.vertcat(*dxs, *xi, *r_lin, *du_prev)
    return ca.Function("fwctl_nmpc_pre", [sv, yv, rv, cv],
                       [ca.vertcat(*z_meas), ca.vertcat(*wind), ca.vertcat(*ref_eff), v, ca.vertcat(*e_raw),
                        ca.vertcat(*(s[k] for k in sn)), flag],
                       ["s", "y", "ref", "c"],
                       ["z_meas", "wind", "ref_eff", "v", "e_raw", "s_mid", "flag"])  # fmt: skip
