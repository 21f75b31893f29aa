"""The PID cascade's control law, written once over ``ops`` for :class:`~fwctl.design.pid.PIDController`.

:func:`pid_step` and :func:`pid_attitude` are one sample of :meth:`PIDController.step` and of
:meth:`PIDController.step_attitude`: ``(s, y, ref[, att], c) -> (u, s', flag)`` for the state ``s``
(:data:`STATE` names), the observation ``y`` (Obs layout), the reference ``ref`` (Ref layout), the attitude
command ``att = (phi_c, theta_c)`` [rad] and the constants ``c`` (:data:`CONSTS` names: gains, trim
feed-forward, limits, filter coefficients and the mode switches). ``flag`` is 0, or NaN when the observation or
the reference (or the attitude command) has a NaN or an infinite entry (a sum multiplied by the constant
``zero``, which CasADi cannot fold away). They are built from :func:`observe` (the airspeed filter,
:func:`fwctl.design.airspeed_filter.filter_step`, and the start values), :func:`outer_loops` (course loop and
altitude state machine) and :func:`inner_loops` (roll, pitch and rudder loops, saturation counters).

The law is written as in :mod:`fwctl.model.dynamics`: over an ``ops`` namespace (:data:`~fwctl.model.frames.CASADI`
traces it with symbols, :data:`~fwctl.model.frames.SCALAR` evaluates it on floats), with every branch an
``ops.if_else`` selection. From this one expression come

* the compiled step: :func:`pid_functions` traces it into two CasADi functions, compiled to C once and cached on
  disk (:func:`fwctl.model.compile.compile_functions`); because every aircraft- and design-dependent number is a
  parameter, they serve every aircraft and design, and a process loads them in milliseconds;
* the interpreted step: the same functions evaluated by CasADi's virtual machine (no C compiler, or
  ``PIDController(..., compiled=False)``);
* the linear blocks of the analysis: CasADi Jacobians of :func:`outer_loops` and :func:`inner_loops` at the
  operating point (:func:`fwctl.design.analysis.blocks.pid_blocks`).

``tests/pid_reference.py`` keeps the law written as Python statements, the reference the tests fly this one
against (closed-loop runs of every zone, both rudder modes, saturations and the attitude mode: identical to the
last bit, tolerance 1e-12), and the blocks linearized by hand (equal to 1e-9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import casadi as ca

from fwctl.design.airspeed_filter import filter_step
from fwctl.design.schedule import hat_weights
from fwctl.model.compile import compiled_or_interpreted
from fwctl.model.frames import CASADI
from fwctl.model.state import NOBS

__all__ = ["STATE", "CONSTS", "NS", "NC", "SCALED_GAINS", "SCHEDULE_STATES", "SHARED", "INTERPOLATED", "PIDState",
           "observe", "outer_loops", "inner_loops", "airspeed_scaling", "pid_step", "pid_attitude", "pid_functions",
           "roll_loop_denominator", "scheduled_constant_layout", "schedule_constants",
           "scheduled_functions"]  # fmt: skip

#: Entries of the state vector ``s``: the fields of :class:`PIDState` (counters and the
#: zone as floats; ``sat_*`` and ``zone_*`` are the lists ``sat`` and ``zone_steps``), then the airspeed
#: filter's wind estimate (north, east, down) [m/s] and its sample count, the roll-off-filtered body rates ``p_f,
#: q_f, r_f`` [rad/s] the derivative paths read, the modelled surface positions ``act_*`` (each command followed at
#: the actuator's rate limit) and the limit flags ``lim_*`` of the last sample (+1 on an upper position or rate
#: limit, -1 on a lower one, 0 free) the outer integrators stop on.
STATE: tuple[str, ...] = (
    "first", "I_phi", "phi_m", "phi_m_dot", "I_chi", "I_beta", "I_h", "I_V2", "I_V", "chi_f", "beta_f", "h_f",
    "Va_f", "r_lp", "zone", "phi_c", "theta_c", "delta_t", "steps", "zone_changes", "sat_e", "sat_a", "sat_r",
    "sat_t", "zone_descend", "zone_hold", "zone_climb", "phi_c_sat", "theta_c_sat", "wind_n", "wind_e", "wind_d",
    "va_samples", "p_f", "q_f", "r_f", "act_e", "act_a", "act_r", "act_t", "lim_e", "lim_a", "lim_r", "lim_t",
)  # fmt: skip
#: Entries of the constants vector ``c``: gains, trim feed-forward (``ff_*``; angles [rad]), actuator limits,
#: attitude limits and bank slew per sample, the hold band, the prefilter blend factors ``a_*``, the sample
#: period, the roll reference model ``m0..m5``, the rudder mode (1: yaw damper), the washout factor, the
#: airspeed filter (1: on, its blend factor and start-up sample count), ``zero`` (must be 0.0: the NaN probe), the
#: vertical-speed damping ``kd_h`` [rad s/m], the blend factors of the derivative roll-off ``a_d`` and of the
#: throttle low-pass ``a_t`` (1.0: off), the actuator rate limits per sample ``du_*`` [rad, -], the trim's vertical
#: speed ``ff_hdot`` [m/s] (the damping acts on the deviation from it), the turn's bank feed-forward ``ff_bank``
#: [rad] added to the course loop's bank command (0 but when a path-following guidance sets it between samples:
#: :meth:`PIDController.set_bank_feedforward <fwctl.design.pid.PIDController.set_bank_feedforward>`) and the airspeed
#: scheduling (:func:`airspeed_scaling`): per surface ``sched_e``, ``sched_a``, ``sched_r`` (1: its loop scaled, 0:
#: not; all 0: the unscheduled law), the design airspeed ``va_trim`` [m/s] and the airspeed band ``va_lo``, ``va_hi``
#: [m/s] the scheduling airspeed is clipped to, and the climb-rate feed-forward to the throttle ``ff_t_hdot``
#: [1/(m/s)]: the throttle per metre per second of the prefiltered altitude reference's rate in the hold zone (0:
#: none, the law without it to the last bit; :mod:`fwctl.design.climb_feedforward`).
CONSTS: tuple[str, ...] = (
    "kp_chi", "ki_chi", "kp_h", "ki_h", "kp_V2", "ki_V2", "kp_V", "ki_V", "kp_phi", "kd_phi", "ki_phi", "kp_theta",
    "kd_theta", "k_ari", "k_r", "kp_beta", "ki_beta", "ff_e", "ff_a", "ff_r", "ff_t", "ff_phi", "ff_theta",
    "lo_e", "lo_a", "lo_r", "lo_t", "hi_e", "hi_a", "hi_r", "hi_t", "phi_max", "theta_max", "dphi", "h_hold",
    "a_chi", "a_beta", "a_h", "a_V2", "a_V", "dt", "m0", "m1", "m2", "m3", "m4", "m5", "yaw_damper", "a_wo",
    "va_filter", "va_a", "va_n_avg", "zero", "kd_h", "a_d", "a_t", "du_e", "du_a", "du_r", "du_t", "ff_hdot",
    "ff_bank", "sched_e", "sched_a", "sched_r", "va_trim", "va_lo", "va_hi", "ff_t_hdot",
)  # fmt: skip
NS, NC = len(STATE), len(CONSTS)
#: The gain-table law's extra states (after :data:`STATE`): the low-passed scheduling airspeed [m/s] and altitude [m].
SCHEDULE_STATES: tuple[str, ...] = ("sched_va", "sched_h")
#: The constants every point of a gain table shares (limits, sample period, mode switches, the airspeed filter, the
#: NaN probe, the guidance's bank feed-forward, the airspeed scaling's switches and band); the others
#: (:data:`INTERPOLATED`: gains, trim feed-forward, filter and reference-model coefficients) are the table's.
SHARED: tuple[str, ...] = (
    "lo_e", "lo_a", "lo_r", "lo_t", "hi_e", "hi_a", "hi_r", "hi_t", "du_e", "du_a", "du_r", "du_t", "phi_max",
    "theta_max", "dphi", "h_hold", "dt", "yaw_damper", "va_filter", "va_a", "va_n_avg", "zero", "ff_bank", "sched_e",
    "sched_a", "sched_r", "va_trim", "va_lo", "va_hi",
)  # fmt: skip
#: The constants a gain table interpolates between its design points (:data:`CONSTS` order).
INTERPOLATED: tuple[str, ...] = tuple(k for k in CONSTS if k not in SHARED)


@dataclass(slots=True)
class PIDState:
    """The runtime state of :class:`~fwctl.design.pid.PIDController`, readable (its ``state`` property).

    The law keeps it as a vector (:data:`STATE`); this is its named copy.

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
        The airspeed filter's wind estimate (north, east, down) [m/s] (the state vector's ``wind_*``).
    p_f, q_f, r_f : float
        Body rates through the derivative roll-off [rad/s].
    act : list of 4 float
        Modelled surface positions [rad, -]: each command followed at the actuator's rate limit.
    lim : list of 4 int
        Limit flags of the last sample per input (+1 upper position or rate limit, -1 lower, 0 free).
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
    p_f: float = 0.0
    q_f: float = 0.0
    r_f: float = 0.0
    act: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    lim: list[int] = field(default_factory=lambda: [0, 0, 0, 0])


_TWO_PI = 6.283185307179586  # 2.0 * math.pi
_PI = 3.141592653589793
Dict = dict[str, Any]


def _max(a: Any, b: Any, ops: SimpleNamespace) -> Any:
    """Python's ``max(a, b)``: ``b`` if ``b > a`` else ``a``."""
    return ops.if_else(b > a, b, a)


def _min(a: Any, b: Any, ops: SimpleNamespace) -> Any:
    """Python's ``min(a, b)``: ``b`` if ``b < a`` else ``a``."""
    return ops.if_else(b < a, b, a)


def _wrap(a: Any, ops: SimpleNamespace) -> Any:
    """An angle [rad] wrapped to (-pi, pi]: the IEEE remainder by 2 pi, moved from -pi to +pi."""
    a = ops.remainder(a, _TWO_PI)
    return ops.if_else(a <= -_PI, a + _TWO_PI, a)


def _pi(ff: Any, kp: Any, ki: Any, e: Any, integ: Any, dt: Any, lo: Any, hi: Any,
        ops: SimpleNamespace) -> tuple[Any, Any]:  # fmt: skip
    """PI with output clamping and conditional integration: (output, new integrator)."""
    sel = ops.if_else
    cand = integ + e * dt
    v = ff + kp * e + ki * cand
    above, below = v > hi, v < lo
    out = sel(above, hi, sel(below, lo, v))
    kie = ki * e
    new = sel(above, sel(kie > 0, integ, cand), sel(below, sel(kie < 0, integ, cand), cand))
    return out, new


def _limit_flag(u: Any, act: Any, lo: Any, hi: Any, du: Any, ops: SimpleNamespace) -> Any:
    """+1 when the raw command ``u`` is at or above ``hi`` or rises faster than the rate limit ``du`` per sample from
    the modelled surface ``act``, -1 likewise downwards, else 0: the surface sits on a limit."""
    sel, lor = ops.if_else, ops.logic_or
    return sel(lor(u >= hi, u - act > du), 1.0, sel(lor(u <= lo, act - u > du), -1.0, 0.0))


def _freeze(integ: Any, cand: Any, lim: Any, push: Any, ops: SimpleNamespace) -> Any:
    """Anti-windup: the integrator stays at ``integ`` when its increment moves its surface (``push``: the increment's
    effect on the surface, signed) further into the limit ``lim`` (+1 / -1), else it advances to ``cand``."""
    return ops.if_else(lim * push > 0.0, integ, cand)


def _bumpless(target: Any, ff: Any, kp: Any, ki: Any, e: Any, lo: Any, hi: Any, ops: SimpleNamespace) -> Any:
    """Integrator value that makes ``ff + kp e + ki I`` equal the clamped target (0 for ``ki == 0``)."""
    off = ki == 0.0
    num = _min(_max(target, lo, ops), hi, ops) - ff - kp * e
    return ops.if_else(off, 0.0, num / ops.if_else(off, 1.0, ki))


def _probe(values: Any, zero: Any) -> Any:
    """NaN if any value is NaN or infinite (or their sum overflows), else 0: their sum times ``zero``."""
    acc = values[0]
    for v in values[1:]:
        acc = acc + v
    return acc * zero


def observe(s: Dict, y: Any, c: Dict, ops: SimpleNamespace = CASADI) -> tuple[Dict, list[Any]]:
    """The airspeed filter (if on) and, on the first sample after a reset, the start values.

    Parameters
    ----------
    s : dict
        State (:data:`STATE` names).
    y : sequence, shape (NOBS,)
        Observation (Obs layout).
    c : dict
        Constants (:data:`CONSTS` names).
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.CASADI` or :data:`~fwctl.model.frames.SCALAR`.

    Returns
    -------
    s : dict
        A new state with the filter advanced and the filters started.
    y : list
        The observation the loops read (its airspeed filtered when the filter is on).
    """
    sel = ops.if_else
    on = c["va_filter"] == 1.0
    wind = (s["wind_n"], s["wind_e"], s["wind_d"])
    va_f, w1, n1, _ = filter_step(y, wind, s["va_samples"], c["va_a"], c["va_n_avg"], ops)
    y = list(y)
    y[12] = sel(on, va_f, y[12])
    s = dict(s)
    s["wind_n"], s["wind_e"], s["wind_d"] = (sel(on, a, b) for a, b in zip(w1, wind, strict=True))
    s["va_samples"] = sel(on, n1, s["va_samples"])
    first = s["first"] == 1.0
    start = {"chi_f": y[15], "beta_f": y[14], "h_f": -y[2], "Va_f": y[12], "r_lp": y[11], "phi_m": y[6],
             "phi_m_dot": 0.0, "phi_c": y[6], "theta_c": c["ff_theta"], "delta_t": c["ff_t"], "first": 0.0,
             "p_f": y[9], "q_f": y[10], "r_f": y[11], "act_e": c["ff_e"], "act_a": c["ff_a"], "act_r": c["ff_r"],
             "act_t": c["ff_t"], "lim_e": 0.0, "lim_a": 0.0, "lim_r": 0.0, "lim_t": 0.0}  # fmt: skip
    for k, v in start.items():
        s[k] = sel(first, v, s[k])
    return s, y


def outer_loops(s: Dict, y: Any, ref: Any, c: Dict, ops: SimpleNamespace = CASADI) -> tuple[Any, Any, Any]:
    """Course loop and altitude state machine: ``(phi_c, theta_c, delta_t)``; advances ``s`` in place.

    Parameters
    ----------
    s : dict
        State (:data:`STATE` names), updated in place.
    y : sequence, shape (NOBS,)
        Observation the loops read (after :func:`observe`).
    ref : sequence, shape (NREF,)
        Reference (Ref layout): altitude [m], course [rad], airspeed [m/s], sideslip [rad].
    c : dict
        Constants (:data:`CONSTS` names).
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.CASADI` or :data:`~fwctl.model.frames.SCALAR`.

    Returns
    -------
    phi_c, theta_c : float or SX
        Bank and pitch commands [rad] (absolute).
    delta_t : float or SX
        Throttle [-].

    Notes
    -----
    More than ``h_hold`` below the altitude command (climb zone): full throttle and airspeed with pitch; more
    than ``h_hold`` above (descend zone): minimum throttle and airspeed with pitch; otherwise (hold zone)
    altitude with pitch and airspeed with throttle. A zone change back-calculates the new integrator so that
    the commands stay continuous (bumpless). The altitude loop is damped by the kinematic vertical speed
    ``h_dot = u sin(theta) - (v sin(phi) + w cos(phi)) cos(theta)`` (``theta_c -= kd_h (h_dot - h_dot*)``, ``h_dot*``
    the trim's); in the hold zone the throttle's feed-forward is the trim's plus ``ff_t_hdot`` times the rate of the
    prefiltered altitude reference (``(h_f' - h_f) / dt``: a climb's throttle, fed forward; it acts on the reference
    alone, so the loops' margins are unchanged); the course loop's bank command is ``phi* + ff_bank + kp_chi e_chi +
    ki_chi int(e_chi)`` (``ff_bank``: a path's turn, fed forward by the guidance; 0 otherwise); the throttle passes a
    first-order low-pass (blend factor ``a_t``). Anti-windup: besides the conditional integration at the attitude and
    throttle limits, the course integrator stops while the aileron sat on a position or rate limit in the last
    sample, the altitude and airspeed-with-pitch integrators while the elevator did, in the direction that would
    drive the surface further into it; the throttle integrator while the throttle command sits on its rate limit.
    """
    sel, lor, land = ops.if_else, ops.logic_or, ops.logic_and
    h_c, chi_c, va_c = ref[0], ref[1], ref[2]
    pm, tm, dt, lo_t, hi_t = c["phi_max"], c["theta_max"], c["dt"], c["lo_t"], c["hi_t"]
    # course -> roll command
    chi_f = s["chi_f"] = _wrap(s["chi_f"] + c["a_chi"] * _wrap(chi_c - s["chi_f"], ops), ops)
    e = _wrap(chi_f - y[15], ops)
    i_chi0 = s["I_chi"]
    phi_c, i_chi = _pi(c["ff_phi"] + c["ff_bank"], c["kp_chi"], c["ki_chi"], e, i_chi0, dt, -pm, pm, ops)
    s["I_chi"] = _freeze(i_chi0, i_chi, s["lim_a"], c["ki_chi"] * c["kp_phi"] * e, ops)
    s["phi_c_sat"] = s["phi_c_sat"] + sel(lor(phi_c == pm, phi_c == -pm), 1.0, 0.0)
    dphi = c["dphi"]
    phi_c = s["phi_c"] = s["phi_c"] + _min(_max(phi_c - s["phi_c"], -dphi, ops), dphi, ops)
    # altitude state machine -> pitch command and throttle
    h, va = -y[2], y[12]
    e_h = h_c - h
    zone = sel(e_h > c["h_hold"], 1.0, sel(e_h < -c["h_hold"], -1.0, 0.0))
    changed = zone != s["zone"]
    s["zone_changes"] = s["zone_changes"] + sel(changed, 1.0, 0.0)
    enter_hold = land(changed, zone == 0.0)
    leave_hold = land(land(changed, zone != 0.0), s["zone"] == 0.0)
    th_ff, dt_ff = c["ff_theta"], c["ff_t"]
    phi, theta = y[6], y[7]
    h_dot = y[3] * ops.sin(theta) - (y[4] * ops.sin(phi) + y[5] * ops.cos(phi)) * ops.cos(theta)
    th_ff_h = th_ff - c["kd_h"] * (h_dot - c["ff_hdot"])  # vertical-speed damping of the altitude loop
    h_f = sel(enter_hold, h, s["h_f"])
    h_f_hold = h_f + c["a_h"] * (h_c - h_f)  # the hold zone's prefiltered altitude reference
    dt_ff_h = dt_ff + c["ff_t_hdot"] * ((h_f_hold - h_f) / dt)  # climb-rate feed-forward: the throttle its rate needs
    i_h = sel(enter_hold, _bumpless(s["theta_c"], th_ff_h, c["kp_h"], c["ki_h"], 0.0, -tm, tm, ops), s["I_h"])
    i_v = sel(enter_hold, _bumpless(s["delta_t"], dt_ff_h, c["kp_V"], c["ki_V"], s["Va_f"] - va, lo_t, hi_t, ops),
              s["I_V"])  # fmt: skip
    i_v2 = sel(leave_hold, _bumpless(s["theta_c"], th_ff, c["kp_V2"], c["ki_V2"], s["Va_f"] - va, -tm, tm, ops),
               s["I_V2"])  # fmt: skip
    s["zone"] = zone
    for name, z in (("zone_descend", -1.0), ("zone_hold", 0.0), ("zone_climb", 1.0)):
        s[name] = s[name] + sel(zone == z, 1.0, 0.0)
    hold = zone == 0.0
    # hold zone: altitude with pitch, airspeed with throttle
    va_f_hold = s["Va_f"] + c["a_V"] * (va_c - s["Va_f"])
    e_h_hold = h_f_hold - h
    th_hold, i_h_hold = _pi(th_ff_h, c["kp_h"], c["ki_h"], e_h_hold, i_h, dt, -tm, tm, ops)
    i_h_hold = _freeze(i_h, i_h_hold, s["lim_e"], c["ki_h"] * c["kp_theta"] * e_h_hold, ops)
    e_v_hold = va_f_hold - va
    dt_hold, i_v_hold = _pi(dt_ff_h, c["kp_V"], c["ki_V"], e_v_hold, i_v, dt, lo_t, hi_t, ops)
    # climb / descend zone: airspeed with pitch, throttle on its stop
    va_f_other = s["Va_f"] + c["a_V2"] * (va_c - s["Va_f"])
    e_v_other = va_f_other - va
    th_other, i_v2_other = _pi(th_ff, c["kp_V2"], c["ki_V2"], e_v_other, i_v2, dt, -tm, tm, ops)
    i_v2_other = _freeze(i_v2, i_v2_other, s["lim_e"], c["ki_V2"] * c["kp_theta"] * e_v_other, ops)
    dt_other = sel(zone == 1.0, hi_t, lo_t)
    s["h_f"] = sel(hold, h_f_hold, h)
    s["Va_f"] = sel(hold, va_f_hold, va_f_other)
    theta_c = sel(hold, th_hold, th_other)
    d_t = s["delta_t"] + c["a_t"] * (sel(hold, dt_hold, dt_other) - s["delta_t"])  # throttle low-pass
    # the throttle integrator stops while the throttle command outruns the throttle's rate limit
    lim_t = _limit_flag(d_t, s["act_t"], -math.inf, math.inf, c["du_t"], ops)
    i_v_hold = _freeze(i_v, i_v_hold, lim_t, c["ki_V"] * e_v_hold, ops)
    s["I_h"] = sel(hold, i_h_hold, i_h)
    s["I_V"] = sel(hold, i_v_hold, i_v)
    s["I_V2"] = sel(hold, i_v2, i_v2_other)
    s["theta_c_sat"] = s["theta_c_sat"] + sel(lor(theta_c == tm, theta_c == -tm), 1.0, 0.0)
    s["theta_c"], s["delta_t"] = theta_c, d_t
    return phi_c, theta_c, d_t


#: The inner-loop gains the airspeed scheduling scales by ``(va_trim / V)^2`` (:func:`airspeed_scaling`), per surface
#: (its switch ``sched_<surface>``): every gain from an attitude, rate or sideslip error to that surface (not
#: ``k_ari``, a ratio of two surfaces); its trim deflection ``ff_<surface>`` is scaled by ``va_trim / V``.
SCALED_GAINS: dict[str, tuple[str, ...]] = {"e": ("kp_theta", "kd_theta"), "a": ("kp_phi", "kd_phi", "ki_phi"),
                                            "r": ("k_r", "kp_beta", "ki_beta")}  # fmt: skip


def airspeed_scaling(va: Any, c: Dict, ops: SimpleNamespace = CASADI) -> tuple[Any, Any]:
    """The airspeed scaling of the inner loops, as PX4's and ArduPilot's rate controllers scale theirs:
    ``(k, k^2)`` with ``k = va_trim / clip(va, va_lo, va_hi)``.

    Parameters
    ----------
    va : float or SX
        The airspeed the loops read [m/s] (the airspeed filter's output when the filter is on).
    c : dict
        Constants (:data:`CONSTS` names): ``va_trim``, ``va_lo``, ``va_hi`` [m/s].
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.CASADI` or :data:`~fwctl.model.frames.SCALAR`.

    Returns
    -------
    k, k2 : float or SX
        The feed-forward factor ``k`` (the trim surface deflections ``ff_e``, ``ff_a``, ``ff_r``) and the gain
        factor ``k^2`` (:data:`SCALED_GAINS`) [-]. :func:`inner_loops` applies them to the surfaces whose
        ``sched_<surface>`` is 1, exactly 1.0 to the others (the unscheduled law's numbers, to the last bit).

    Notes
    -----
    A surface's moment grows with the dynamic pressure, ``V^2``: the gains scaled by ``(V*/V)^2`` keep the loop
    gain of the design airspeed ``V*`` (PX4 ``FixedwingRateControl``: ``_airspeed_scaling = trim / airspeed``, the
    rate PID's output times its square, the feed-forward times it; ArduPilot ``get_speed_scaler``). The clip to
    the airspeed band bounds the gains near stall and at a failed airspeed sensor.
    """
    k = c["va_trim"] / _min(_max(va, c["va_lo"], ops), c["va_hi"], ops)
    return k, k * k


def inner_loops(s: Dict, y: Any, phi_c: Any, theta_c: Any, d_t: Any, beta_c: Any, c: Dict,
                ops: SimpleNamespace = CASADI) -> list[Any]:  # fmt: skip
    """Roll, pitch and rudder loops and the saturation counters: the inputs (Ctrl layout); advances ``s`` in place.

    Parameters
    ----------
    s : dict
        State (:data:`STATE` names), updated in place.
    y : sequence, shape (NOBS,)
        Observation the loops read (after :func:`observe`).
    phi_c, theta_c : float or SX
        Bank and pitch commands [rad].
    d_t : float or SX
        Throttle of the outer loops [-] (passed through, counted when on a limit).
    beta_c : float or SX
        Sideslip command [rad] (the sideslip rudder loop).
    c : dict
        Constants (:data:`CONSTS` names).
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.CASADI` or :data:`~fwctl.model.frames.SCALAR`.

    Returns
    -------
    list of 4
        Elevator, aileron, rudder [rad] and throttle [-], clipped to the actuator limits.

    Notes
    -----
    The derivative terms use the Euler-angle rates of the body rates passed through a first-order roll-off
    (blend factor ``a_d``; 1: none), as does the yaw damper. The roll integrator acts on the error to the roll
    reference model; while the aileron sits on a position limit, or its command outruns the rate limit in the
    direction the integrator drives, it is frozen and the model re-synchronised to the aircraft. The rudder is the
    yaw damper (washout) or the sideslip PI, plus the aileron-rudder interconnect; the sideslip integrator stops
    while the rudder sits on a rate limit. Each input's modelled surface ``act_*`` follows its command at the rate
    limit, and ``lim_*`` keeps this sample's limit flags for the outer loops' integrators. With ``sched_<surface>``
    on, that surface's gains (:data:`SCALED_GAINS`) and trim deflection are scaled by the airspeed
    (:func:`airspeed_scaling` of ``y[Obs.VA]``).
    """
    sel, lor = ops.if_else, ops.logic_or
    dt = c["dt"]
    k_ff, k2 = airspeed_scaling(y[12], c, ops)
    c = dict(c)
    for srf, gains in SCALED_GAINS.items():  # off: factors of exactly 1.0
        on = c[f"sched_{srf}"] == 1.0
        f1, f2 = sel(on, k_ff, 1.0), sel(on, k2, 1.0)
        c |= {k: c[k] * f2 for k in gains} | {f"ff_{srf}": c[f"ff_{srf}"] * f1}
    lo_e, lo_a, lo_r, lo_t, hi_e, hi_a, hi_r, hi_t = (c[k] for k in ("lo_e", "lo_a", "lo_r", "lo_t", "hi_e", "hi_a",
                                                                     "hi_r", "hi_t"))  # fmt: skip
    phi, theta = y[6], y[7]
    a_d = c["a_d"]
    p = s["p_f"] = s["p_f"] + a_d * (y[9] - s["p_f"])  # derivative roll-off
    q = s["q_f"] = s["q_f"] + a_d * (y[10] - s["q_f"])
    r = s["r_f"] = s["r_f"] + a_d * (y[11] - s["r_f"])
    sf, cf = ops.sin(phi), ops.cos(phi)
    phi_dot = p + (q * sf + r * cf) * ops.tan(theta)
    theta_dot = q * cf - r * sf
    # roll: PD on the command, integrator on the error to the reference model, conditional integration
    e_i = s["phi_m"] - phi
    cand = s["I_phi"] + e_i * dt
    ff_a = c["ff_a"]
    d_a = ff_a + c["kp_phi"] * (phi_c - phi) - c["kd_phi"] * phi_dot + c["ki_phi"] * cand
    lim_a = _limit_flag(d_a, s["act_a"], lo_a, hi_a, c["du_a"], ops)
    above = d_a > hi_a
    sat = lor(lor(above, d_a < lo_a), lim_a * c["ki_phi"] * e_i > 0.0)
    d_a = sel(lor(above, d_a < lo_a), sel(above, hi_a, lo_a), d_a)
    pm, pmd = sel(sat, phi, s["phi_m"]), sel(sat, phi_dot, s["phi_m_dot"])
    s["I_phi"] = sel(sat, s["I_phi"], cand)
    s["phi_m"] = c["m0"] * pm + c["m1"] * pmd + c["m4"] * phi_c
    s["phi_m_dot"] = c["m2"] * pm + c["m3"] * pmd + c["m5"] * phi_c
    d_e = c["ff_e"] + c["kp_theta"] * (theta_c - theta) - c["kd_theta"] * theta_dot
    ff_r = c["ff_r"] + c["k_ari"] * (d_a - ff_a)  # aileron-rudder interconnect
    yaw = c["yaw_damper"] == 1.0
    r_lp = s["r_lp"] + c["a_wo"] * (r - s["r_lp"])
    d_r_yaw = ff_r + c["k_r"] * (r - r_lp)
    beta_f = s["beta_f"] + c["a_beta"] * (beta_c - s["beta_f"])
    e_b = beta_f - y[14]
    d_r_beta, i_beta = _pi(ff_r, c["kp_beta"], c["ki_beta"], e_b, s["I_beta"], dt, lo_r, hi_r, ops)
    lim_r = _limit_flag(d_r_beta, s["act_r"], -math.inf, math.inf, c["du_r"], ops)
    i_beta = _freeze(s["I_beta"], i_beta, lim_r, c["ki_beta"] * e_b, ops)
    s["r_lp"] = sel(yaw, r_lp, s["r_lp"])
    s["beta_f"] = sel(yaw, s["beta_f"], beta_f)
    s["I_beta"] = sel(yaw, s["I_beta"], i_beta)
    d_r = sel(yaw, d_r_yaw, d_r_beta)
    s["steps"] = s["steps"] + 1.0
    lims = {"e": _limit_flag(d_e, s["act_e"], lo_e, hi_e, c["du_e"], ops), "a": lim_a,
            "r": _limit_flag(d_r, s["act_r"], lo_r, hi_r, c["du_r"], ops),
            "t": _limit_flag(d_t, s["act_t"], lo_t, hi_t, c["du_t"], ops)}  # fmt: skip
    s["sat_e"] = s["sat_e"] + sel(lor(d_e > hi_e, d_e < lo_e), 1.0, 0.0)
    d_e = sel(d_e > hi_e, hi_e, sel(d_e < lo_e, lo_e, d_e))
    s["sat_a"] = s["sat_a"] + sel(lor(d_a >= hi_a, d_a <= lo_a), 1.0, 0.0)
    sat_r = lor(d_r >= hi_r, d_r <= lo_r)
    s["sat_r"] = s["sat_r"] + sel(sat_r, 1.0, 0.0)
    d_r = sel(sat_r, _min(_max(d_r, lo_r, ops), hi_r, ops), d_r)
    s["sat_t"] = s["sat_t"] + sel(lor(d_t >= hi_t, d_t <= lo_t), 1.0, 0.0)
    for k, u in zip("eart", (d_e, d_a, d_r, d_t), strict=True):  # the modelled surfaces and this sample's flags
        du = c[f"du_{k}"]
        s[f"act_{k}"] = s[f"act_{k}"] + _min(_max(u - s[f"act_{k}"], -du, ops), du, ops)
        s[f"lim_{k}"] = lims[k]
    return [d_e, d_a, d_r, d_t]


def pid_step(s: Dict, y: Any, ref: Any, c: Dict, ops: SimpleNamespace = CASADI) -> tuple[list[Any], Dict, Any]:
    """One sample of :meth:`PIDController.step <fwctl.design.pid.PIDController.step>`: ``(u, s', flag)``.

    Parameters
    ----------
    s : dict
        State (:data:`STATE` names; not modified).
    y : sequence, shape (NOBS,)
        Observation (Obs layout).
    ref : sequence, shape (NREF,)
        Reference (Ref layout).
    c : dict
        Constants (:data:`CONSTS` names).
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.CASADI` or :data:`~fwctl.model.frames.SCALAR`.

    Returns
    -------
    u : list of 4
        Inputs (Ctrl layout).
    s : dict
        Next state.
    flag : float or SX
        0, or NaN for a NaN or infinite entry of ``y`` or ``ref``.
    """
    s, yl = observe(s, y, c, ops)
    phi_c, theta_c, d_t = outer_loops(s, yl, ref, c, ops)
    u = inner_loops(s, yl, phi_c, theta_c, d_t, ref[3], c, ops)
    return u, s, _probe(y, c["zero"]) + _probe(ref, c["zero"])


def pid_attitude(s: Dict, y: Any, ref: Any, att: Any, c: Dict,
                 ops: SimpleNamespace = CASADI) -> tuple[list[Any], Dict, Any]:  # fmt: skip
    """One sample of :meth:`PIDController.step_attitude <fwctl.design.pid.PIDController.step_attitude>`.

    The course and altitude loops are bypassed: the attitude command ``att = (phi_c, theta_c)`` [rad] is clipped
    to the attitude limits and the throttle holds ``ref[Ref.AIRSPEED]`` as in the hold zone. Parameters and
    returns as :func:`pid_step` (``flag`` also covers ``att``).
    """
    s, yl = observe(s, y, c, ops)
    s["Va_f"] = s["Va_f"] + c["a_V"] * (ref[2] - s["Va_f"])
    d_t, s["I_V"] = _pi(c["ff_t"], c["kp_V"], c["ki_V"], s["Va_f"] - yl[12], s["I_V"], c["dt"], c["lo_t"], c["hi_t"],
                        ops)  # fmt: skip
    pm, tm = c["phi_max"], c["theta_max"]
    u = inner_loops(s, yl, _min(_max(att[0], -pm, ops), pm, ops), _min(_max(att[1], -tm, ops), tm, ops), d_t, ref[3],
                    c, ops)  # fmt: skip
    return u, s, _probe(y, c["zero"]) + _probe([*ref, att[0], att[1]], c["zero"])


def roll_loop_denominator(g: Any) -> list[float]:
    """Denominator ``[1, a_phi1 + a_phi2 kd_phi, a_phi2 kp_phi]`` of the designed roll loop ``phi / phi_c`` of
    :class:`~fwctl.design.pid_design.PIDGains` ``g``.

    The law's roll reference model (``phi_m``, ``phi_m_dot``; :class:`fwctl.design.pid.PIDController`
    discretizes it) is this loop.
    """
    k = g.tf
    return [1.0, k.a_phi1 + k.a_phi2 * g.kd_phi, k.a_phi2 * g.kp_phi]


def _build() -> tuple[ca.Function, ca.Function]:
    sv, yv, rv, av, cv = (ca.SX.sym(n, k) for n, k in (("s", NS), ("y", NOBS), ("ref", 4), ("att", 2), ("c", NC)))
    c = {k: cv[i] for i, k in enumerate(CONSTS)}
    s0 = {k: sv[i] for i, k in enumerate(STATE)}
    y, ref, att = [yv[i] for i in range(NOBS)], [rv[i] for i in range(4)], [av[0], av[1]]
    u, s, flag = pid_step(s0, y, ref, c)
    step = ca.Function("pid_step", [sv, yv, rv, cv], [ca.vertcat(*u), ca.vertcat(*(s[k] for k in STATE)), flag],
                       ["s", "y", "ref", "c"], ["u", "s_next", "flag"])  # fmt: skip
    u, s, flag = pid_attitude(s0, y, ref, att, c)
    att_fn = ca.Function("pid_attitude", [sv, yv, rv, av, cv], [ca.vertcat(*u), ca.vertcat(*(s[k] for k in STATE)),
                         flag], ["s", "y", "ref", "att", "c"], ["u", "s_next", "flag"])  # fmt: skip
    return step, att_fn


_FUNCTIONS: dict[bool, tuple[ca.Function, ca.Function]] = {}


def pid_functions(compiled: bool = True) -> tuple[ca.Function, ca.Function]:
    """``(pid_step, pid_attitude)`` as CasADi functions, traced once per process from :func:`pid_step` and
    :func:`pid_attitude` (``s``, ``y``, ``ref``, ``att`` and ``c`` vectors in the :data:`STATE`, Obs, Ref and
    :data:`CONSTS` layouts); ``compiled``: the C libraries of the disk cache, else the interpreted functions.

    Without a C compiler (:class:`~fwctl.model.compile.CompileError`) the interpreted functions are returned:
    the same law, evaluated by CasADi's virtual machine.
    """
    if compiled not in _FUNCTIONS:
        fns = _FUNCTIONS.get(False) or _build()
        _FUNCTIONS[False] = fns
        if compiled:
            _FUNCTIONS[True] = tuple(compiled_or_interpreted(list(fns), "the PID control law"))  # type: ignore[assignment]
    return _FUNCTIONS[compiled]


# -- the gain table ------------------------------------------------------------------------------------------------
def scheduled_constant_layout(n_va: int, n_h: int) -> tuple[str, ...]:
    """Names of the gain-table law's constants: :data:`CONSTS` (the shared ones read from here), the grid ``va_<i>``
    [m/s] and ``alt_<j>`` [m], the scheduling low-pass blend factor ``a_sched``, then per design point ``p``
    (airspeed outermost) its :data:`INTERPOLATED` constants as ``g{p}_<name>``."""
    names = [*CONSTS, *(f"va_{i}" for i in range(n_va)), *(f"alt_{j}" for j in range(n_h)), "a_sched"]
    for p in range(n_va * n_h):
        names += [f"g{p}_{k}" for k in INTERPOLATED]
    return tuple(names)


def schedule_constants(s: Dict, y: Any, c: Dict, table: Any, va_grid: Any, h_grid: Any, a: Any,
                       ops: SimpleNamespace = CASADI) -> Dict:  # fmt: skip
    """Advance the scheduling variables in ``s`` (in place) and interpolate the gain table there.

    Parameters
    ----------
    s : dict
        State (:data:`STATE` and :data:`SCHEDULE_STATES` names; ``first`` as it was before :func:`observe`).
    y : sequence, shape (NOBS,)
        The observation the loops read (after the airspeed filter).
    c : dict
        Constants (:data:`CONSTS` names; the shared ones are kept).
    table : sequence of sequences
        Per design point (airspeed outermost), its :data:`INTERPOLATED` constants.
    va_grid, h_grid : sequence
        The design airspeeds [m/s] and altitudes [m], increasing.
    a : float or SX
        Blend factor of the scheduling low-pass per sample, ``1 - exp(-dt / tau)`` [-].
    ops : SimpleNamespace
        :data:`~fwctl.model.frames.CASADI` or :data:`~fwctl.model.frames.SCALAR`.

    Returns
    -------
    dict
        ``c`` with the :data:`INTERPOLATED` constants the bilinear interpolation of the table at the new scheduling
        airspeed and altitude (:func:`fwctl.design.schedule.hat_weights`, held at the grid's edge outside it),
        summed in point order. On the first sample after a reset the scheduling variables start at the measured
        airspeed and altitude, then follow ``x += a (measured - x)``.
    """
    sel = ops.if_else
    first = s["first"] == 1.0
    for k, m in (("sched_va", y[12]), ("sched_h", -y[2])):
        s[k] = sel(first, m, s[k] + a * (m - s[k]))
    w = [p * q for p in hat_weights(s["sched_va"], va_grid, ops) for q in hat_weights(s["sched_h"], h_grid, ops)]
    c = dict(c)
    for k, name in enumerate(INTERPOLATED):
        acc = w[0] * table[0][k]
        for p in range(1, len(w)):
            acc = acc + w[p] * table[p][k]
        c[name] = acc
    return c


def _scheduled(s0: Dict, y: Any, c0: Dict, table: Any, grids: Any, a: Any,
               ops: SimpleNamespace) -> tuple[Dict, Any, Dict]:  # fmt: skip
    """The airspeed filter, the scheduling variables and the table at them, the start values: ``(s, y, c)``."""
    _, yl = observe(s0, y, c0, ops)  # the filtered airspeed (the filter's constants are shared)
    s = dict(s0)
    c = schedule_constants(s, yl, c0, table, *grids, a, ops)
    s, yl = observe(s, y, c, ops)  # the start values of the interpolated trim
    return s, yl, c


def _build_scheduled(n_va: int, n_h: int) -> tuple[ca.Function, ca.Function]:
    names = scheduled_constant_layout(n_va, n_h)
    ns, ni, npt = NS + len(SCHEDULE_STATES), len(INTERPOLATED), n_va * n_h
    sv, yv, rv, av, cv = (ca.SX.sym(n, k) for n, k in (("s", ns), ("y", NOBS), ("ref", 4), ("att", 2),
                                                        ("c", len(names))))  # fmt: skip
    c0 = {k: cv[i] for i, k in enumerate(CONSTS)}
    va_g = [cv[NC + i] for i in range(n_va)]
    h_g = [cv[NC + n_va + j] for j in range(n_h)]
    a = cv[NC + n_va + n_h]
    off = NC + n_va + n_h + 1
    table = [[cv[off + p * ni + k] for k in range(ni)] for p in range(npt)]
    keys = STATE + SCHEDULE_STATES
    y, ref, att = [yv[i] for i in range(NOBS)], [rv[i] for i in range(4)], [av[0], av[1]]
    fns = []
    for attitude in (False, True):
        s0 = {k: sv[i] for i, k in enumerate(keys)}
        s, yl, c = _scheduled(s0, y, c0, table, (va_g, h_g), a, CASADI)
        if attitude:
            s["Va_f"] = s["Va_f"] + c["a_V"] * (ref[2] - s["Va_f"])
            d_t, s["I_V"] = _pi(c["ff_t"], c["kp_V"], c["ki_V"], s["Va_f"] - yl[12], s["I_V"], c["dt"], c["lo_t"],
                                c["hi_t"], CASADI)  # fmt: skip
            pm, tm = c["phi_max"], c["theta_max"]
            u = inner_loops(s, yl, _min(_max(att[0], -pm, CASADI), pm, CASADI),
                            _min(_max(att[1], -tm, CASADI), tm, CASADI), d_t, ref[3], c)  # fmt: skip
            flag = _probe(y, c["zero"]) + _probe([*ref, att[0], att[1]], c["zero"])
            fns.append(ca.Function("pid_scheduled_attitude", [sv, yv, rv, av, cv],
                                   [ca.vertcat(*u), ca.vertcat(*(s[k] for k in keys)), flag],
                                   ["s", "y", "ref", "att", "c"], ["u", "s_next", "flag"]))  # fmt: skip
        else:
            phi_c, theta_c, d_t = outer_loops(s, yl, ref, c)
            u = inner_loops(s, yl, phi_c, theta_c, d_t, ref[3], c)
            flag = _probe(y, c["zero"]) + _probe(ref, c["zero"])
            fns.append(ca.Function("pid_scheduled_step", [sv, yv, rv, cv],
                                   [ca.vertcat(*u), ca.vertcat(*(s[k] for k in keys)), flag],
                                   ["s", "y", "ref", "c"], ["u", "s_next", "flag"]))  # fmt: skip
    return fns[0], fns[1]


_SCHEDULED: dict[tuple[int, int, bool], tuple[ca.Function, ca.Function]] = {}


def scheduled_functions(n_va: int, n_h: int, compiled: bool = True) -> tuple[ca.Function, ca.Function]:
    """``(pid_scheduled_step, pid_scheduled_attitude)``: :func:`pid_functions` with the :data:`INTERPOLATED`
    constants interpolated on an ``n_va`` x ``n_h`` gain table at the low-passed airspeed and altitude
    (:func:`schedule_constants`; state :data:`STATE` + :data:`SCHEDULE_STATES`, constants
    :func:`scheduled_constant_layout`), traced once per process and grid size; ``compiled`` as
    :func:`pid_functions`."""
    key = (int(n_va), int(n_h), bool(compiled))
    if key not in _SCHEDULED:
        fns = _SCHEDULED.get((*key[:2], False)) or _build_scheduled(*key[:2])
        _SCHEDULED[(*key[:2], False)] = fns
        if compiled:
            _SCHEDULED[key] = tuple(compiled_or_interpreted(list(fns), "the scheduled PID control law"))  # type: ignore[assignment]
    return _SCHEDULED[key]
