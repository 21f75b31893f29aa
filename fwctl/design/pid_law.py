"""The PID cascade's control law as one compiled CasADi function, for :class:`~fwctl.design.pid.PIDController`.

:func:`pid_functions` gives ``pid_step(s, y, ref, c) -> (u, s', flag)`` and
``pid_attitude(s, y, ref, att, c) -> (u, s', flag)``: one sample of :meth:`PIDController.step` and of
:meth:`PIDController.step_attitude` for the state vector ``s`` (:data:`STATE` layout), the observation ``y``
(Obs layout), the reference ``ref`` (Ref layout), the attitude command ``att = (phi_c, theta_c)`` [rad] and
the constants ``c`` (:data:`CONSTS` layout: gains, trim feed-forward, limits, filter coefficients and the
mode switches). ``flag`` is 0, or NaN when the observation or the reference (or the attitude command) has a
NaN or an infinite entry (a sum multiplied by the constant ``zero``, which CasADi cannot fold away).

The expressions repeat the Python law of :mod:`fwctl.design.pid` operation for operation, in the same order
(branches become ``if_else`` selections; comparisons, clamps and the course wrap are the same IEEE
operations), so that both give the same numbers: ``tests/test_pid_compiled.py`` flies both through full
closed-loop runs. Because every aircraft- and design-dependent number is a parameter, the two functions do not
depend on the aircraft or the gains: they are compiled to C once and cached on disk
(:func:`fwctl.model.compile.compile_functions`), and a process loads them in milliseconds. Without a C
compiler CasADi's interpreter evaluates the same functions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from fwctl.model.compile import compiled_or_interpreted
from fwctl.model.state import NOBS

__all__ = ["STATE", "CONSTS", "NS", "NC", "PIDState", "pid_functions"]

#: Entries of the state vector ``s``: the fields of :class:`~fwctl.design.pid.PIDState` (counters and the
#: zone as floats; ``sat_*`` and ``zone_*`` are the lists ``sat`` and ``zone_steps``), then the airspeed
#: filter's wind estimate (north, east, down) [m/s] and its sample count.
STATE: tuple[str, ...] = (
    "first", "I_phi", "phi_m", "phi_m_dot", "I_chi", "I_beta", "I_h", "I_V2", "I_V", "chi_f", "beta_f", "h_f",
    "Va_f", "r_lp", "zone", "phi_c", "theta_c", "delta_t", "steps", "zone_changes", "sat_e", "sat_a", "sat_r",
    "sat_t", "zone_descend", "zone_hold", "zone_climb", "phi_c_sat", "theta_c_sat", "wind_n", "wind_e", "wind_d",
    "va_samples",
)  # fmt: skip
#: Entries of the constants vector ``c``: gains, trim feed-forward (``ff_*``; angles [rad]), actuator limits,
#: attitude limits and bank slew per sample, the hold band, the prefilter blend factors ``a_*``, the sample
#: period, the roll reference model ``m0..m5``, the rudder mode (1: yaw damper), the washout factor, the
#: airspeed filter (1: on, its blend factor and start-up sample count) and ``zero`` (must be 0.0: the NaN probe).
CONSTS: tuple[str, ...] = (
    "kp_chi", "ki_chi", "kp_h", "ki_h", "kp_V2", "ki_V2", "kp_V", "ki_V", "kp_phi", "kd_phi", "ki_phi", "kp_theta",
    "kd_theta", "k_ari", "k_r", "kp_beta", "ki_beta", "ff_e", "ff_a", "ff_r", "ff_t", "ff_phi", "ff_theta",
    "lo_e", "lo_a", "lo_r", "lo_t", "hi_e", "hi_a", "hi_r", "hi_t", "phi_max", "theta_max", "dphi", "h_hold",
    "a_chi", "a_beta", "a_h", "a_V2", "a_V", "dt", "m0", "m1", "m2", "m3", "m4", "m5", "yaw_damper", "a_wo",
    "va_filter", "va_a", "va_n_avg", "zero",
)  # fmt: skip
NS, NC = len(STATE), len(CONSTS)

@dataclass(slots=True)
class PIDState:
    """All mutable runtime state of :class:`~fwctl.design.pid.PIDController` (its ``state`` property gives a copy).

    Attributes
    ----------
    first : bool
        No observation since the last reset (the filters start at the next one).
    I_phi, I_chi, I_beta, I_h, I_V2, I_V : float
        Integrators of the roll, course, sideslip, altitude, airspeed-with-pitch and airspeed-with-throttle
        loops [rad s, rad s, rad s, m s, m, m].
    phi_m, phi_m_dot : float
        Roll reference model: bank [rad] and bank rate [rad/s].
    chi_f, beta_f, h_f, Va_f : float
        Prefiltered course [rad], sideslip [rad], altitude [m] and airspeed [m/s] commands.
    r_lp : float
        Low-passed yaw rate of the washout [rad/s].
    zone : int
        Altitude zone (-1 descend, 0 hold, 1 climb).
    phi_c, theta_c, delta_t : float
        Last bank and pitch commands [rad] and throttle [-] of the outer loops.
    steps, zone_changes : int
        Samples and zone changes since the reset.
    sat : list of 4 int
        Samples with each input (Ctrl layout) on a limit.
    zone_steps : list of 3 int
        Samples in the descend, hold and climb zones.
    phi_c_sat, theta_c_sat : int
        Samples with the course or altitude loop's command on its attitude limit.
    wind : tuple of 3 float
        The airspeed filter's wind estimate (north, east, down) [m/s] (filled in by
        ``PIDController.state``; the Python law keeps it in ``PIDController.airspeed_filter``).
    """

    first: bool = True
    I_phi: float = 0.0
    phi_m: float = 0.0
    phi_m_dot: float = 0.0
    I_chi: float = 0.0
    I_beta: float = 0.0
    I_h: float = 0.0
    I_V2: float = 0.0
    I_V: float = 0.0
    chi_f: float = 0.0
    beta_f: float = 0.0
    h_f: float = 0.0
    Va_f: float = 0.0
    r_lp: float = 0.0
    zone: int = 0
    phi_c: float = 0.0
    theta_c: float = 0.0
    delta_t: float = 0.0
    steps: int = 0
    zone_changes: int = 0
    sat: list[int] = field(default_factory=lambda: [0, 0, 0, 0])
    zone_steps: list[int] = field(default_factory=lambda: [0, 0, 0])  # descend, hold, climb
    phi_c_sat: int = 0
    theta_c_sat: int = 0
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)


_TWO_PI = 6.283185307179586  # 2.0 * math.pi, as in the Python law
_PI = 3.141592653589793


def _sel(c: Any, a: Any, b: Any) -> Any:
    return ca.if_else(c, a, b)


def _max(a: Any, b: Any) -> Any:
    """Python's ``max(a, b)``: ``b`` if ``b > a`` else ``a``."""
    return _sel(b > a, b, a)


def _min(a: Any, b: Any) -> Any:
    """Python's ``min(a, b)``: ``b`` if ``b < a`` else ``a``."""
    return _sel(b < a, b, a)


def _wrap(a: Any) -> Any:
    """``math.remainder(a, 2 pi)`` moved from -pi to +pi (the Python law's ``_wrap``)."""
    a = ca.remainder(a, _TWO_PI)
    return _sel(a <= -_PI, a + _TWO_PI, a)


def _pi(ff: Any, kp: Any, ki: Any, e: Any, integ: Any, dt: Any, lo: Any, hi: Any) -> tuple[Any, Any]:
    """PI with output clamping and conditional integration (the Python law's ``_pi``)."""
    cand = integ + e * dt
    v = ff + kp * e + ki * cand
    above, below = v > hi, v < lo
    out = _sel(above, hi, _sel(below, lo, v))
    kie = ki * e
    new = _sel(above, _sel(kie > 0, integ, cand), _sel(below, _sel(kie < 0, integ, cand), cand))
    return out, new


def _bumpless(target: Any, ff: Any, kp: Any, ki: Any, e: Any, lo: Any, hi: Any) -> Any:
    """Integrator value that makes ``ff + kp e + ki I`` equal the clamped target (0 for ``ki == 0``)."""
    return _sel(ki == 0.0, 0.0, (_min(_max(target, lo), hi) - ff - kp * e) / ki)


def _airspeed_filter(y: list[Any], w: list[Any], n: Any, c: dict[str, Any]) -> tuple[Any, list[Any], Any]:
    """One sample of :meth:`fwctl.design.airspeed_filter.AirspeedFilter.update`: (Va_f, new wind, new count).

    The same operations as the Python filter (which the LQR, the MPC and the Python PID law run), checked equal
    by the closed-loop runs of ``tests/test_pid_compiled.py`` with the filter on.
    """
    u, v, wb, phi, theta, psi, va, al, be = y[3], y[4], y[5], y[6], y[7], y[8], y[12], y[13], y[14]
    cf, sf, ct, st = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    cb = ca.cos(be)
    du, dv, dw = u - va * ca.cos(al) * cb, v - va * ca.sin(be), wb - va * ca.sin(al) * cb
    r10, r11, r12 = sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct
    r20, r21, r22 = cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct
    r00, r01, r02 = ct * cp, ct * sp, -st
    wn = r00 * du + r10 * dv + r20 * dw
    we = r01 * du + r11 * dv + r21 * dw
    wd = r02 * du + r12 * dv + r22 * dw
    n1 = n + 1.0
    a = _sel(n1 <= c["va_n_avg"], 1.0 / n1, c["va_a"])
    fn, fe, fd = w[0] + a * (wn - w[0]), w[1] + a * (we - w[1]), w[2] + a * (wd - w[2])
    ur = u - (r00 * fn + r01 * fe + r02 * fd)
    vr = v - (r10 * fn + r11 * fe + r12 * fd)
    wr = wb - (r20 * fn + r21 * fe + r22 * fd)
    return ca.sqrt(ur * ur + vr * vr + wr * wr), [fn, fe, fd], n1


def _probe(values: list[Any], zero: Any) -> Any:
    """NaN if any value is NaN or infinite (or their sum overflows), else 0: Python's ``sum`` times ``zero``."""
    acc = values[0]
    for v in values[1:]:
        acc = acc + v
    return acc * zero


def _observe(s: dict[str, Any], y: list[Any], c: dict[str, Any]) -> tuple[dict[str, Any], list[Any]]:
    """The law's ``_obs``: airspeed filter (if on), then the start values on the first sample."""
    on = c["va_filter"] == 1.0
    va_f, w1, n1 = _airspeed_filter(y, [s["wind_n"], s["wind_e"], s["wind_d"]], s["va_samples"], c)
    y = list(y)
    y[12] = _sel(on, va_f, y[12])
    s = dict(s)
    s["wind_n"], s["wind_e"], s["wind_d"] = (_sel(on, a, b) for a, b in zip(w1, (s["wind_n"], s["wind_e"],
                                                                                  s["wind_d"]), strict=True))
    s["va_samples"] = _sel(on, n1, s["va_samples"])
    first = s["first"] == 1.0
    start = {"chi_f": y[15], "beta_f": y[14], "h_f": -y[2], "Va_f": y[12], "r_lp": y[11], "phi_m": y[6],
             "phi_m_dot": 0.0, "phi_c": y[6], "theta_c": c["ff_theta"], "delta_t": c["ff_t"], "first": 0.0}  # fmt: skip
    for k, v in start.items():
        s[k] = _sel(first, v, s[k])
    return s, y


def _outer(s: dict[str, Any], y: list[Any], ref: list[Any], c: dict[str, Any]) -> tuple[Any, Any, Any]:
    """Course loop and altitude state machine (updates ``s``): (phi_c, theta_c, delta_t)."""
    h_c, chi_c, va_c = ref[0], ref[1], ref[2]
    pm, tm, dt, lo_t, hi_t = c["phi_max"], c["theta_max"], c["dt"], c["lo_t"], c["hi_t"]
    # course -> roll command
    chi_f = s["chi_f"] = _wrap(s["chi_f"] + c["a_chi"] * _wrap(chi_c - s["chi_f"]))
    e = _wrap(chi_f - y[15])
    phi_c, s["I_chi"] = _pi(c["ff_phi"], c["kp_chi"], c["ki_chi"], e, s["I_chi"], dt, -pm, pm)
    s["phi_c_sat"] = s["phi_c_sat"] + _sel(ca.logic_or(phi_c == pm, phi_c == -pm), 1.0, 0.0)
    dphi = c["dphi"]
    phi_c = s["phi_c"] = s["phi_c"] + _min(_max(phi_c - s["phi_c"], -dphi), dphi)
    # altitude state machine -> pitch command and throttle
    h, va = -y[2], y[12]
    e_h = h_c - h
    zone = _sel(e_h > c["h_hold"], 1.0, _sel(e_h < -c["h_hold"], -1.0, 0.0))
    changed = zone != s["zone"]
    s["zone_changes"] = s["zone_changes"] + _sel(changed, 1.0, 0.0)
    enter_hold = ca.logic_and(changed, zone == 0.0)
    leave_hold = ca.logic_and(ca.logic_and(changed, zone != 0.0), s["zone"] == 0.0)
    th_ff, dt_ff = c["ff_theta"], c["ff_t"]
    h_f = _sel(enter_hold, h, s["h_f"])
    i_h = _sel(enter_hold, _bumpless(s["theta_c"], th_ff, c["kp_h"], c["ki_h"], 0.0, -tm, tm), s["I_h"])
    i_v = _sel(enter_hold, _bumpless(s["delta_t"], dt_ff, c["kp_V"], c["ki_V"], s["Va_f"] - va, lo_t, hi_t), s["I_V"])
    i_v2 = _sel(leave_hold, _bumpless(s["theta_c"], th_ff, c["kp_V2"], c["ki_V2"], s["Va_f"] - va, -tm, tm),
                s["I_V2"])  # fmt: skip
    s["zone"] = zone
    for name, z in (("zone_descend", -1.0), ("zone_hold", 0.0), ("zone_climb", 1.0)):
        s[name] = s[name] + _sel(zone == z, 1.0, 0.0)
    hold = zone == 0.0
    # hold zone: altitude with pitch, airspeed with throttle
    h_f_hold = h_f + c["a_h"] * (h_c - h_f)
    va_f_hold = s["Va_f"] + c["a_V"] * (va_c - s["Va_f"])
    th_hold, i_h_hold = _pi(th_ff, c["kp_h"], c["ki_h"], h_f_hold - h, i_h, dt, -tm, tm)
    dt_hold, i_v_hold = _pi(dt_ff, c["kp_V"], c["ki_V"], va_f_hold - va, i_v, dt, lo_t, hi_t)
    # climb / descend zone: airspeed with pitch, throttle on its stop
    va_f_other = s["Va_f"] + c["a_V2"] * (va_c - s["Va_f"])
    th_other, i_v2_other = _pi(th_ff, c["kp_V2"], c["ki_V2"], va_f_other - va, i_v2, dt, -tm, tm)
    dt_other = _sel(zone == 1.0, hi_t, lo_t)
    s["h_f"] = _sel(hold, h_f_hold, h)
    s["Va_f"] = _sel(hold, va_f_hold, va_f_other)
    theta_c = _sel(hold, th_hold, th_other)
    d_t = _sel(hold, dt_hold, dt_other)
    s["I_h"] = _sel(hold, i_h_hold, i_h)
    s["I_V"] = _sel(hold, i_v_hold, i_v)
    s["I_V2"] = _sel(hold, i_v2, i_v2_other)
    s["theta_c_sat"] = s["theta_c_sat"] + _sel(ca.logic_or(theta_c == tm, theta_c == -tm), 1.0, 0.0)
    s["theta_c"], s["delta_t"] = theta_c, d_t
    return phi_c, theta_c, d_t


def _inner(s: dict[str, Any], y: list[Any], phi_c: Any, theta_c: Any, d_t: Any, beta_c: Any,
           c: dict[str, Any]) -> list[Any]:  # fmt: skip
    """Roll, pitch and rudder loops and the saturation counters (updates ``s``): the inputs (Ctrl layout)."""
    dt = c["dt"]
    lo_e, lo_a, lo_r, lo_t, hi_e, hi_a, hi_r, hi_t = (c[k] for k in ("lo_e", "lo_a", "lo_r", "lo_t", "hi_e", "hi_a",
                                                                     "hi_r", "hi_t"))  # fmt: skip
    phi, theta, p, q, r = y[6], y[7], y[9], y[10], y[11]
    sf, cf = ca.sin(phi), ca.cos(phi)
    phi_dot = p + (q * sf + r * cf) * ca.tan(theta)
    theta_dot = q * cf - r * sf
    # roll: PD on the command, integrator on the error to the reference model, conditional integration
    e_i = s["phi_m"] - phi
    cand = s["I_phi"] + e_i * dt
    ff_a = c["ff_a"]
    d_a = ff_a + c["kp_phi"] * (phi_c - phi) - c["kd_phi"] * phi_dot + c["ki_phi"] * cand
    above = d_a > hi_a
    sat = ca.logic_or(above, d_a < lo_a)
    d_a = _sel(sat, _sel(above, hi_a, lo_a), d_a)
    pm, pmd = _sel(sat, phi, s["phi_m"]), _sel(sat, phi_dot, s["phi_m_dot"])
    s["I_phi"] = _sel(sat, s["I_phi"], cand)
    s["phi_m"] = c["m0"] * pm + c["m1"] * pmd + c["m4"] * phi_c
    s["phi_m_dot"] = c["m2"] * pm + c["m3"] * pmd + c["m5"] * phi_c
    d_e = c["ff_e"] + c["kp_theta"] * (theta_c - theta) - c["kd_theta"] * theta_dot
    ff_r = c["ff_r"] + c["k_ari"] * (d_a - ff_a)  # aileron-rudder interconnect
    yaw = c["yaw_damper"] == 1.0
    r_lp = s["r_lp"] + c["a_wo"] * (r - s["r_lp"])
    d_r_yaw = ff_r + c["k_r"] * (r - r_lp)
    beta_f = s["beta_f"] + c["a_beta"] * (beta_c - s["beta_f"])
    d_r_beta, i_beta = _pi(ff_r, c["kp_beta"], c["ki_beta"], beta_f - y[14], s["I_beta"], dt, lo_r, hi_r)
    s["r_lp"] = _sel(yaw, r_lp, s["r_lp"])
    s["beta_f"] = _sel(yaw, s["beta_f"], beta_f)
    s["I_beta"] = _sel(yaw, s["I_beta"], i_beta)
    d_r = _sel(yaw, d_r_yaw, d_r_beta)
    s["steps"] = s["steps"] + 1.0
    one = lambda cond: _sel(cond, 1.0, 0.0)  # noqa: E731
    s["sat_e"] = s["sat_e"] + one(ca.logic_or(d_e > hi_e, d_e < lo_e))
    d_e = _sel(d_e > hi_e, hi_e, _sel(d_e < lo_e, lo_e, d_e))
    s["sat_a"] = s["sat_a"] + one(ca.logic_or(d_a >= hi_a, d_a <= lo_a))
    sat_r = ca.logic_or(d_r >= hi_r, d_r <= lo_r)
    s["sat_r"] = s["sat_r"] + one(sat_r)
    d_r = _sel(sat_r, _min(_max(d_r, lo_r), hi_r), d_r)
    s["sat_t"] = s["sat_t"] + one(ca.logic_or(d_t >= hi_t, d_t <= lo_t))
    return [d_e, d_a, d_r, d_t]


def _build() -> tuple[ca.Function, ca.Function]:
    sv, yv, rv, av, cv = (ca.SX.sym(n, k) for n, k in (("s", NS), ("y", NOBS), ("ref", 4), ("att", 2), ("c", NC)))
    c = {k: cv[i] for i, k in enumerate(CONSTS)}
    y, ref = [yv[i] for i in range(NOBS)], [rv[i] for i in range(4)]

    def state(d: dict[str, Any]) -> Any:
        return ca.vertcat(*(d[k] for k in STATE))

    # course and altitude mode (PIDController.step)
    s, yl = _observe({k: sv[i] for i, k in enumerate(STATE)}, y, c)
    phi_c, theta_c, d_t = _outer(s, yl, ref, c)
    u = _inner(s, yl, phi_c, theta_c, d_t, ref[3], c)
    flag = _probe(y, c["zero"]) + _probe(ref, c["zero"])
    step = ca.Function("pid_step", [sv, yv, rv, cv], [ca.vertcat(*u), state(s), flag],
                       ["s", "y", "ref", "c"], ["u", "s_next", "flag"])  # fmt: skip
    # attitude mode (PIDController.step_attitude): throttle holds the airspeed as in the hold zone
    s, yl = _observe({k: sv[i] for i, k in enumerate(STATE)}, y, c)
    s["Va_f"] = s["Va_f"] + c["a_V"] * (ref[2] - s["Va_f"])
    d_t, s["I_V"] = _pi(c["ff_t"], c["kp_V"], c["ki_V"], s["Va_f"] - yl[12], s["I_V"], c["dt"], c["lo_t"], c["hi_t"])
    pm, tm = c["phi_max"], c["theta_max"]
    u = _inner(s, yl, _min(_max(av[0], -pm), pm), _min(_max(av[1], -tm), tm), d_t, ref[3], c)
    flag = _probe(y, c["zero"]) + _probe([*ref, av[0], av[1]], c["zero"])
    att = ca.Function("pid_attitude", [sv, yv, rv, av, cv], [ca.vertcat(*u), state(s), flag],
                      ["s", "y", "ref", "att", "c"], ["u", "s_next", "flag"])  # fmt: skip
    return step, att


_FUNCTIONS: dict[bool, tuple[ca.Function, ca.Function]] = {}


def pid_functions(compiled: bool = True) -> tuple[ca.Function, ca.Function]:
    """``(pid_step, pid_attitude)``, built once per process; ``compiled``: the C libraries of the disk cache.

    Without a C compiler (:class:`~fwctl.model.compile.CompileError`) the interpreted functions are returned:
    the same law, evaluated by CasADi's virtual machine.
    """
    if compiled not in _FUNCTIONS:
        fns = _FUNCTIONS.get(False) or _build()
        _FUNCTIONS[False] = fns
        if compiled:
            _FUNCTIONS[True] = tuple(compiled_or_interpreted(list(fns), "the PID control law"))  # type: ignore[assignment]
    return _FUNCTIONS[compiled]
