"""The PID cascade sized on the loops it closes (``[design.pid] method = "closed-loop"``, the default).

:func:`closed_loop_design` takes the textbook gains of :func:`fwctl.design.pid_design.design_pid` (the seeds'
successive loop closure on the reduced transfer functions) as its starting point and re-sizes every loop on the
sampled linear loop the runtime law actually closes: fwctl's linearization of the aircraft, its servo models
(:mod:`fwctl.model.actuators`, the aircraft file's ``[actuators]``), the one sample of computation delay and the
law's own blocks (:func:`fwctl.design.analysis.loops.loop_model`, the Jacobians of :mod:`fwctl.design.pid_law`).

1. Derivative roll-off: the rate feedback reads the body rates through a first-order low-pass of corner
   ``w_rolloff = rolloff * w_cap``, with ``w_cap = w_servo / servo_separation`` the inner-loop crossover ceiling
   and ``w_servo`` the servo's bandwidth (its natural frequency; for an overdamped servo its slow pole).
2. Inner loops (pitch at ``delta_e``, roll at ``delta_a``, every other loop open but the yaw damper): on the
   frequency responses of the plant with servo and delay, the PD (pitch) and PID (roll, its integrator zero at
   ``wc / W_i_phi``) gains that put the crossover at ``wc`` with the phase margin ``pm_inner`` are solved exactly at
   each frequency; ``wc`` is the highest frequency up to ``w_cap`` whose gains have the plant's sign, do not exceed
   the textbook proportional gain (the actuator-headroom rule ``kp = delta_max / e_max``) and keep the gain margin
   ``gm_inner`` (default a factor 2, 6 dB) on both sides of every phase crossover.
3. Inner bandwidths: the -3 dB bandwidths ``wb`` of the closed inner loops ``theta / theta_c`` and ``phi / phi_c``
   (``inner_bandwidth = "lag-bounded"``: at least the frequency of their 90 deg phase lag).
4. Outer loops on those closed inner loops (the yaw damper and the airspeed-with-throttle loop closed):
   altitude at ``theta_c``: PI plus vertical-speed damping, crossover ``wb_theta / separation``, phase margin
   ``pm_outer``, PI zero at ``wc / W_i_outer`` (the damping is set to 0 when the margin needs none); course at
   ``phi_c``: PI, crossover ``wb_phi / separation``, zero at ``wc / W_i_outer``. Airspeed with pitch (the climb
   and descend zones, outside the analysed hold zone): the textbook formula with the closed pitch loop's measured
   DC gain in place of the reduced model's ``K_theta_DC``. Airspeed with throttle: a PI at the crossover ``wn_V``
   with the phase margin ``pm_outer`` behind a first-order low-pass of corner ``w_throttle = throttle_corner * wn_V``,
   sized on the airspeed's response to the throttle with the pitch loop holding the attitude
   (``throttle_design = "pitch-loop"``) or with the altitude and course loops closed as designed
   (``"altitude-loop"``, re-sized whenever they are lowered).
5. The cascade: while the margin at ``delta_e`` or ``delta_a`` with every loop closed is below ``pm_cascade``, the
   altitude or course crossover is lowered by 15 %; while that at ``delta_t`` is below 47 deg, the throttle's.

The bandwidth separation is thus stated (``PIDDesign.separation``) and checked on the result: ``PIDGains.wc`` holds
the crossovers designed, ``PIDGains.wb`` the inner bandwidths they were sized on.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from fwctl.design.pid_design import PIDGains
    from fwctl.model.params import Aircraft
    from fwctl.model.trim import TrimPoint

__all__ = ["closed_loop_design", "servo_bandwidth", "frequency_responses", "linearized", "LoopShapingError"]

ComplexArray = NDArray[np.complex128]
#: Every feedback gain of the cascade: set to 0 to open the loops a design step does not close.
_FEEDBACK = ("kp_phi", "kd_phi", "ki_phi", "k_ari", "kp_chi", "ki_chi", "kp_beta", "ki_beta", "k_r", "kp_theta",
             "kd_theta", "kp_h", "ki_h", "kd_h", "kp_V2", "ki_V2", "kp_V", "ki_V")  # fmt: skip
_ITERATIONS = 8  # re-sizings of the inner loops on their true margins
_PM_SLACK = math.radians(3.0)  # a true inner margin this much below pm_inner re-sizes the loop [rad]
_PM_THROTTLE = math.radians(47.0)  # the throttle loop's margin with the altitude loop closed [rad]


def _phase_margin(L: ComplexArray) -> float:
    """Phase margin [rad] of a loop sampled on a grid at its last gain crossover (pi without one)."""
    above = np.nonzero(np.abs(L) >= 1.0)[0]
    if len(above) == 0 or above[-1] == len(L) - 1:
        return math.pi if len(above) == 0 else -math.pi
    k = above[-1]
    return float(abs(np.angle(-L[k])))


class LoopShapingError(ValueError):
    """No inner-loop crossover meets the margins (:func:`~fwctl.design.pid_design.design_pid` raises it as a
    :class:`~fwctl.design.pid_design.PIDDesignError`)."""


_LINEARIZED: dict[tuple[Any, bytes, bytes, bytes], Any] = {}


def linearized(ac: Aircraft, tp: TrimPoint) -> Any:
    """:func:`fwctl.model.linearize.linearize` of the aircraft at the trim, computed once per aircraft and trim state
    (the design re-made for other design choices, as ``fwctl tune`` does, re-uses it)."""
    from fwctl.model.linearize import linearize

    key = (ac, np.asarray(tp.x).tobytes(), np.asarray(tp.u).tobytes(), np.asarray(tp.wind).tobytes())
    if key not in _LINEARIZED:
        if len(_LINEARIZED) >= 16:
            _LINEARIZED.pop(next(iter(_LINEARIZED)))
        _LINEARIZED[key] = linearize(ac, tp)
    return _LINEARIZED[key]


def servo_bandwidth(ac: Aircraft, dt: float) -> float:
    """The surface servo's bandwidth [rad/s]: its natural frequency ``omega0`` (``zeta <= 1``), or its slow pole
    ``omega0 (zeta - sqrt(zeta^2 - 1))`` when overdamped; without a servo model the Nyquist frequency ``pi / dt``."""
    act = ac.actuators
    if act is None or act.surface_model != "second_order":
        return math.pi / dt
    z = float(act.zeta)
    return float(act.omega0) * (z - math.sqrt(z * z - 1.0) if z > 1.0 else 1.0)


def frequency_responses(sys: Any, inp: str, outs: tuple[str, ...], w: NDArray[np.float64]) -> dict[str, ComplexArray]:
    """Frequency responses ``out / inp`` of a discrete ``control.StateSpace`` at ``w`` [rad/s] (``z = e^{j w dt}``).

    Evaluated by :func:`fwctl.design.analysis.margins.freqresp` (the modal form, or the complex Schur form with one
    back substitution over the whole grid and a step of iterative refinement) on the one-input subsystem: the same
    values as a dense solve per frequency to rounding, ~10x faster on the 30-40-state loops of the design.
    """
    import control

    from fwctl.design.analysis.margins import freqresp

    i = sys.input_labels.index(inp)
    rows = [sys.output_labels.index(o) for o in outs]
    sub = control.StateSpace(np.asarray(sys.A), np.asarray(sys.B)[:, [i]], np.asarray(sys.C)[rows],
                             np.asarray(sys.D)[np.ix_(rows, [i])], sys.dt)  # fmt: skip
    R = freqresp(sub, np.asarray(w, dtype=float))[:, :, 0]
    return {o: R[:, k] for k, o in enumerate(outs)}


def _loop(ac: Aircraft, tp: TrimPoint, lin: Any, g: PIDGains, dt: float) -> Any:
    """The sampled linear loop of the runtime law with gains ``g``: servo and one sample of delay included."""
    from fwctl.design.analysis.loops import loop_model
    from fwctl.design.pid import PIDController

    return loop_model(PIDController(ac, tp, g, dt=dt, compiled=False), lin, compute_delay=True, ac=ac)


def _margins_ok(L: ComplexArray, gm: float = 2.0) -> bool:
    """Whether every phase crossover of the loop ``L`` (sampled on a grid) keeps the gain the factor ``gm`` [-] (2:
    6 dB) away from 1."""
    ang = np.angle(-L)  # 0 at the -180 deg crossing
    cross = np.nonzero((np.sign(ang[:-1]) != np.sign(ang[1:])) & (np.abs(ang[:-1]) < 1.5) & (np.abs(ang[1:]) < 1.5))[0]
    for k in cross:
        m = 0.5 * (abs(L[k]) + abs(L[k + 1]))
        if 1.0 / gm < m < gm:
            return False
    return True


def _two_gain(w: NDArray[np.float64], Pa: ComplexArray, Pb: ComplexArray, k: int, pm: float) -> tuple[float, float]:
    """Gains ``(ka, kb)`` with ``L = ka Pa + kb Pb`` crossing over at ``w[k]`` with phase margin ``pm`` [rad]."""
    T = -np.exp(1j * pm)
    M = np.array([[Pa[k].real, Pb[k].real], [Pa[k].imag, Pb[k].imag]])
    try:
        ka, kb = np.linalg.solve(M, [T.real, T.imag])
    except np.linalg.LinAlgError:
        return math.nan, math.nan
    return float(ka), float(kb)


def _inner(w: NDArray[np.float64], P: ComplexArray, Pd: ComplexArray, integ: ComplexArray | None, zi: float,
           sign: float, kp_max: float, w_cap: float, pm: float, gm: float = 2.0
           ) -> tuple[float, float, float]:  # fmt: skip
    """``(kp, kd, wc)``: the highest crossover ``wc <= w_cap`` of ``L = kp (1 + zi wc I) P + kd Pd`` (``I`` the
    discrete integrator ``dt / (1 - z^-1)``, ``zi wc`` the integrator zero; ``integ=None``: PD) with phase margin
    ``pm``, gains of sign ``sign``, ``|kp| <= kp_max`` and the gain margin factor ``gm`` [-] (2: 6 dB) at every phase
    crossover."""
    best = (math.nan, math.nan, math.nan)
    for k in range(len(w)):
        if w[k] > w_cap:
            break
        Pa = P if integ is None else P * (1.0 + zi * w[k] * integ)
        # the rate gain that gives exactly pm, or none when the plant's own phase leaves more than pm
        for kp, kd in (_two_gain(w, Pa, Pd, k, pm), (sign / abs(Pa[k]), 0.0)):
            if not (sign * kp > 0 and sign * kd >= 0 and abs(kp) <= kp_max):
                continue
            L = kp * Pa + kd * Pd
            if math.pi + float(np.angle(L[k])) < pm - 1e-6 and kd == 0.0:
                continue
            if np.any(np.abs(L[k + 1 :]) > 1.0 + 1e-9) or not _margins_ok(L, gm):  # one crossover, gm both sides
                continue
            best = (float(kp), float(kd), float(w[k]))
            break
    return best


def _servo_lag(ac: Aircraft, tau: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """``(A, b, c, d)`` of a first-order Pade delay ``tau`` [s] in series with the surface servo (second order, or
    none): ``x' = A x + b u``, surface ``c x + d u``."""
    act = ac.actuators
    # (1 - s tau / 2) / (1 + s tau / 2) = -1 + (4 / tau) / (s + 2 / tau):
    # x_d' = -(2 / tau) x_d + u, y = (4 / tau) x_d - u
    if act is None or act.surface_model != "second_order":
        return np.array([[-2.0 / tau]]), np.array([1.0]), np.array([4.0 / tau]), -1.0
    w0, z = float(act.omega0), float(act.zeta)
    # servo x_s'' = w0^2 (y - x_s) - 2 z w0 x_s'
    A = np.array([[-2.0 / tau, 0.0, 0.0], [0.0, 0.0, 1.0], [w0 * w0 * 4.0 / tau, -w0 * w0, -2.0 * z * w0]])
    return A, np.array([1.0, 0.0, -w0 * w0]), np.array([0.0, 1.0, 0.0]), 0.0


def _yaw_damper(ac: Aircraft, lin: Any, d: Any, k0: float, w_roll: float, dt: float) -> float:
    """Yaw-damper gain [s] by a root-locus sweep on the lateral model with the rudder servo, the computation and
    hold delay (``1.5 dt``, first-order Pade), the roll-off and the washout: the smallest gain of the sign of ``k0``
    giving the Dutch roll ``zeta_dutch_roll`` while every other pole keeps that damping, else the gain of the best
    Dutch-roll damping among those."""
    A, B = lin.lat_matrices  # (v, p, r, phi, psi), (delta_a, delta_r)
    As, bs, cs, ds = _servo_lag(ac, 1.5 * dt)
    ns, p_wo = len(bs), 1.0 / d.tau_washout
    n = 5 + ns + 2  # plant, delay and servo, roll-off r_f, washout r_lp
    i_f, i_w = 5 + ns, 6 + ns
    M0 = np.zeros((n, n))
    M0[:5, :5] = A
    M0[:5, 5 : 5 + ns] = np.outer(B[:, 1], cs)
    M0[5 : 5 + ns, 5 : 5 + ns] = As
    M0[i_f, 2], M0[i_f, i_f] = w_roll, -w_roll
    M0[i_w, i_f], M0[i_w, i_w] = p_wo, -p_wo
    g = np.zeros(n)  # the command k (r_f - r_lp) per unit gain
    g[i_f], g[i_w] = 1.0, -1.0
    dutch0 = max((x for x in np.linalg.eigvals(A) if x.imag > 1e-6), key=lambda x: x.imag, default=None)
    if dutch0 is None:
        return float(k0)
    best = (-math.inf, k0)
    for mag in np.logspace(-3, 1, 161):
        k = math.copysign(mag, k0)
        M = M0.copy()
        M[5 : 5 + ns] += k * np.outer(bs, g)
        M[:5] += k * ds * np.outer(B[:, 1], g)
        e = np.linalg.eigvals(M)
        osc = [x for x in e if x.imag > 1e-6]
        if not osc:
            break
        dr = min(osc, key=lambda x: abs(x - dutch0) / abs(dutch0))  # the Dutch roll: nearest the open-loop one
        z = -dr.real / abs(dr)
        others = min((-x.real / abs(x) for x in osc if x is not dr), default=1.0)
        if others < min(z, d.zeta_dutch_roll):
            break
        if z > best[0] + 1e-9:
            best = (z, k)
        if z >= d.zeta_dutch_roll:
            return float(k)
    return float(best[1])


def _siso(lm: Any, point: str, w: NDArray[np.float64]) -> ComplexArray:
    """The loop transfer of ``lm`` broken at ``point`` (every other loop closed), sampled at ``w`` [rad/s]."""
    L = lm.loop_transfer([point])
    return frequency_responses(L, L.input_labels[0], (L.output_labels[0],), w)[L.output_labels[0]]


def _bandwidth(w: NDArray[np.float64], T: ComplexArray, lag_bounded: bool = False) -> float:
    """The -3 dB bandwidth [rad/s] of a closed loop (relative to its low-frequency gain); ``lag_bounded``: or the
    frequency where its phase lag reaches 90 deg when that is higher.

    A PD loop without integrator (the pitch loop) tracks with a gain plateau below 1 between its low-frequency
    gain and its crossover; where that plateau sits near -3 dB, the -3 dB frequency jumps between the plateau's
    start and its end for a few per cent of gain (the Cessna's pitch loop at 55 m/s: 2.4 rad/s at 3000 m against
    7.4 rad/s at 1524 m, of one crossover, 6.1 rad/s). The plateau is a gain error, not lag: the frequency of 90 deg
    lag (a second-order loop's natural frequency) bounds the bandwidth from below without the jump
    (``PIDDesign.inner_bandwidth = "lag-bounded"``).
    """
    m = np.abs(T)
    below = np.nonzero(m < m[0] / math.sqrt(2.0))[0]
    w_db = float(w[below[0]]) if len(below) else float(w[-1])
    if not lag_bounded:
        return w_db
    ph = np.unwrap(np.angle(T))
    late = np.nonzero(ph[0] - ph >= 0.5 * math.pi)[0]
    return max(w_db, float(w[late[0]]) if len(late) else float(w[-1]))


def closed_loop_design(ac: Aircraft, tp: TrimPoint, g: PIDGains, dt: float) -> PIDGains:
    """The cascade re-sized on the loops it closes (module docstring), from the textbook gains ``g``.

    Parameters
    ----------
    ac : Aircraft
        The aircraft (its servo models and limits).
    tp : TrimPoint
        The trim designed at (still air).
    g : PIDGains
        The textbook gains of the same trim and design (:func:`fwctl.design.pid_design.design_pid`).
    dt : float
        Sample period [s] of the controller (one sample of computation delay is part of every loop).

    Returns
    -------
    PIDGains
        ``method = "closed-loop"``, with the crossovers ``wc`` and inner bandwidths ``wb`` it was sized on.

    Raises
    ------
    LoopShapingError
        When no crossover up to the servo ceiling meets the phase and gain margins of an inner loop.
    """
    d = g.design
    lin = linearized(ac, tp)
    w = np.logspace(-2.0, math.log10(0.98 * math.pi / dt), 500)
    w_cap = servo_bandwidth(ac, dt) / d.servo_separation
    w_roll = d.rolloff * w_cap
    w_thr = d.throttle_corner * d.wn_V
    base = dataclasses.replace(g, **dict.fromkeys(_FEEDBACK, 0.0), w_rolloff=w_roll, w_throttle=w_thr,
                               method="closed-loop")  # fmt: skip
    a_d = 1.0 - math.exp(-w_roll * dt)
    z1 = np.exp(-1j * w * dt)  # z^-1
    F = a_d / (1.0 - (1.0 - a_d) * z1)  # the roll-off
    integ = dt / (1.0 - z1)  # the law's integrator (it adds e dt before it is used)
    phi0, th0 = float(tp.x[6]), float(tp.x[7])
    # 2. inner loops on the plant with servo and delay (the yaw damper closed for the roll loop)
    k_r = g.k_r if g.k_r == 0.0 else _yaw_damper(ac, lin, d, g.k_r, w_roll, dt)

    def inner_loops() -> tuple[PIDGains, Any, float, float]:
        yd = dataclasses.replace(base, k_r=k_r)
        cl = _loop(ac, tp, lin, yd, dt).closed()
        pe = frequency_responses(cl, "d_delta_e", ("theta", "q", "r"), w)
        pa = frequency_responses(cl, "d_delta_a", ("phi", "p", "q", "r"), w)
        th_dot = math.cos(phi0) * pe["q"] - math.sin(phi0) * pe["r"]
        ph_dot = pa["p"] + math.tan(th0) * (math.sin(phi0) * pa["q"] + math.cos(phi0) * pa["r"])
        caps = {"theta": w_cap, "phi": w_cap}
        for _ in range(_ITERATIONS):  # re-size a loop whose true margin (interconnect, coupling) falls short
            kp_th, kd_th, wc_th = _inner(w, pe["theta"], F * th_dot, None, 0.0, math.copysign(1.0, g.kp_theta),
                                         abs(g.kp_theta), caps["theta"], d.pm_inner, d.gm_inner)  # fmt: skip
            kp_ph, kd_ph, wc_ph = _inner(w, pa["phi"], F * ph_dot, integ, 1.0 / d.W_i_phi,
                                         math.copysign(1.0, g.kp_phi), abs(g.kp_phi), caps["phi"],
                                         d.pm_inner, d.gm_inner)  # fmt: skip
            for name, v in (("pitch (delta_e)", wc_th), ("roll (delta_a)", wc_ph)):
                if not math.isfinite(v):
                    raise LoopShapingError(f"closed-loop design: no crossover of the {name} loop up to {w_cap:.3g} "
                                         f"rad/s meets the {math.degrees(d.pm_inner):.0f} deg phase margin and "
                                         f"{20.0 * math.log10(d.gm_inner):.3g} dB gain margins")  # fmt: skip
            inner = dataclasses.replace(yd, kp_theta=kp_th, kd_theta=kd_th, kp_phi=kp_ph, kd_phi=kd_ph,
                                        ki_phi=kp_ph * wc_ph / d.W_i_phi, k_ari=g.k_ari, kp_beta=g.kp_beta,
                                        ki_beta=g.ki_beta)  # fmt: skip
            lm = _loop(ac, tp, lin, inner, dt)
            short = False
            for key, point, wc in (("theta", "delta_e", wc_th), ("phi", "delta_a", wc_ph)):
                if _phase_margin(_siso(lm, point, w)) < d.pm_inner - _PM_SLACK:
                    caps[key], short = 0.85 * wc, True
            if not short:
                break
        return inner, lm, wc_th, wc_ph

    inner, lm, wc_th, wc_ph = inner_loops()
    # airspeed with throttle: PI at the crossover wn_V with the phase margin pm_outer, on the airspeed response to the
    # throttle through its servo, the delay and the throttle low-pass (the pitch loop holding the attitude)
    a_t = 1.0 - math.exp(-w_thr * dt)
    Ft = a_t / (1.0 - (1.0 - a_t) * z1)
    Gv = frequency_responses(lm.closed(), "d_delta_t", ("va",), w)["va"] * Ft

    def throttle(wc: float) -> tuple[float, float]:
        k = int(np.searchsorted(w, wc))
        kp, ki = _two_gain(w, Gv, Gv * integ, k, d.pm_outer)
        if not (kp >= 0 and ki > 0):  # the plant's phase leaves more than pm_outer: integral zero at wc / W_i_outer
            kp = 1.0 / abs(Gv[k] * (1.0 + wc / d.W_i_outer * integ[k]))
            ki = kp * wc / d.W_i_outer
        return float(kp), float(ki)

    wc_V = d.wn_V
    kp_V, ki_V = throttle(wc_V)
    inner = dataclasses.replace(inner, kp_V=kp_V, ki_V=ki_V)
    lm = _loop(ac, tp, lin, inner, dt)
    # 3. the closed inner loops and 4. the outer loops sized on them
    cl = lm.closed()
    rt = frequency_responses(cl, "d_theta_c", ("theta", "h", "u", "v", "w", "phi"), w)
    rp = frequency_responses(cl, "d_phi_c", ("phi", "chi"), w)
    lag = d.inner_bandwidth == "lag-bounded"
    wb_th, wb_ph = _bandwidth(w, rt["theta"], lag), _bandwidth(w, rp["phi"], lag)
    # altitude: PI + vertical-speed damping on h_dot = u sin(theta) - (v sin(phi) + w cos(phi)) cos(theta)
    x = tp.x
    u0, v0, w0 = float(x[3]), float(x[4]), float(x[5])
    sf, cf, st, ct = math.sin(phi0), math.cos(phi0), math.sin(th0), math.cos(th0)
    h_dot = (st * rt["u"] - ct * (sf * rt["v"] + cf * rt["w"]) + (u0 * ct + (v0 * sf + w0 * cf) * st) * rt["theta"]
             - ct * (v0 * cf - w0 * sf) * rt["phi"])  # fmt: skip

    def altitude(wc: float) -> tuple[float, float, float]:
        k = int(np.searchsorted(w, wc))
        Ph = rt["h"] * (1.0 + wc / d.W_i_outer * integ)
        kp, kd = _two_gain(w, Ph, h_dot, k, d.pm_outer)
        if not (kp > 0 and kd >= 0):
            kp, kd = 1.0 / abs(Ph[k]), 0.0
        return float(kp), float(kp * wc / d.W_i_outer), float(kd)

    wc_h = min(wb_th, wc_th) / d.separation
    kp_h, ki_h, kd_h = altitude(wc_h)

    def course(wc: float) -> tuple[float, float]:
        k = int(np.searchsorted(w, wc))
        kp = 1.0 / abs(rp["chi"][k] * (1.0 + wc / d.W_i_outer * integ[k]))
        return float(kp), float(kp * wc / d.W_i_outer)

    wc_chi = min(wb_ph, wc_ph) / d.separation
    kp_chi, ki_chi = course(wc_chi)
    outer = dataclasses.replace(inner, kp_h=kp_h, ki_h=ki_h, kd_h=kd_h, kp_chi=kp_chi, ki_chi=ki_chi)

    def throttle_on_outer(o: PIDGains) -> None:  # the airspeed's response to the throttle with the altitude loop closed
        nonlocal Gv
        cl_o = _loop(ac, tp, lin, dataclasses.replace(o, kp_V=0.0, ki_V=0.0), dt).closed()
        Gv = frequency_responses(cl_o, "d_delta_t", ("va",), w)["va"] * Ft

    if d.throttle_design == "altitude-loop":
        throttle_on_outer(outer)
        kp_V, ki_V = throttle(wc_V)
        outer = dataclasses.replace(outer, kp_V=kp_V, ki_V=ki_V)
    for _ in range(_ITERATIONS):  # a loop slowed while the loops it couples with cost a loop its margin
        lm = _loop(ac, tp, lin, outer, dt)
        short = False
        for point in ("delta_a", "delta_e", "delta_t"):
            if _phase_margin(_siso(lm, point, w)) >= (d.pm_cascade if point != "delta_t" else _PM_THROTTLE):
                continue
            short = True
            if point == "delta_a":  # the course loop separated further from the roll loop
                wc_chi *= 0.85
                kp_chi, ki_chi = course(wc_chi)
            elif point == "delta_e":  # the altitude loop from the pitch loop
                wc_h *= 0.85
                kp_h, ki_h, kd_h = altitude(wc_h)
            else:  # the airspeed loop slowed where it couples with the altitude loop
                wc_V *= 0.85
                kp_V, ki_V = throttle(wc_V)
        if not short:
            break
        outer = dataclasses.replace(outer, kp_h=kp_h, ki_h=ki_h, kd_h=kd_h, kp_chi=kp_chi, ki_chi=ki_chi, kp_V=kp_V,
                                    ki_V=ki_V)  # fmt: skip
        if d.throttle_design == "altitude-loop":  # re-sized on the altitude loop as it now is
            throttle_on_outer(outer)
            kp_V, ki_V = throttle(wc_V)
            outer = dataclasses.replace(outer, kp_V=kp_V, ki_V=ki_V)
    # airspeed with pitch: the textbook formula on the closed pitch loop's DC gain
    K = float(abs(rt["theta"][0]))
    kp_V2 = (g.tf.a_V1 - 2 * d.zeta_V2 * g.wn_V2) / (K * g.tf.a_V3)
    ki_V2 = -(g.wn_V2**2) / (K * g.tf.a_V3)
    return dataclasses.replace(
        outer, kp_V2=kp_V2, ki_V2=ki_V2, K_theta_DC=K,
        wc={"theta": wc_th, "phi": wc_ph, "h": float(wc_h), "chi": float(wc_chi), "V": float(wc_V)},
        wb={"theta": wb_th, "phi": wb_ph},
    )  # fmt: skip
