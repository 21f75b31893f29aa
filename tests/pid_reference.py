"""The PID cascade's law as plain Python, and its linearization by hand: the references of the tests.

The law itself is written once, over ``ops``, in :mod:`fwctl.design.pid_law` (the compiled step, the interpreted
fallback and, by automatic differentiation, the analysis's linear blocks all come from it). This module keeps,
for the tests only, the independent formulations it replaced, so that the tests can prove the one expression
equal to them:

* :class:`ReferencePID`: the cascade written as Python statements (branches, ``math`` functions), with the
  constructor that derives its per-sample constants (prefilter poles, washout, the roll reference model's
  zero-order-hold discretization) on its own; it flies through the harness like any controller;
* :class:`ReferenceAirspeedFilter`: the complementary airspeed filter written out element by element (its own
  rotation matrix), the filter the Python law reads the airspeed through;
* :func:`pid_blocks_reference`, :func:`airspeed_filter_block_reference`: the analysis blocks linearized by hand.

They are the formulations of fwctl before the law was written once (commit ee0fa2d), unchanged but for the
names; the compiled law gave the same trajectories as :class:`ReferencePID` to the last bit.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from fwctl.design.airspeed_filter import AirspeedFilterSettings
from fwctl.design.envelope import envelope
from fwctl.design.linear_common import trim_air_data
from fwctl.design.pid_design import PIDGains
from fwctl.design.pid_law import PIDState
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, Ctrl, X
from fwctl.model.trim import TrimPoint

FloatArray = NDArray[np.float64]
ZONE_NAMES = {-1: "descend", 0: "hold", 1: "climb"}


def _roll_den(g: PIDGains) -> list[float]:
    k = g.tf
    return [1.0, k.a_phi1 + k.a_phi2 * g.kd_phi, k.a_phi2 * g.kp_phi]


def _pi(ff: float, kp: float, ki: float, e: float, integ: float, dt: float, lo: float, hi: float) -> tuple:
    """PI with output clamping and conditional integration: returns (output, new integrator)."""
    cand = integ + e * dt
    v = ff + kp * e + ki * cand
    if v > hi:
        return hi, (integ if ki * e > 0 else cand)
    if v < lo:
        return lo, (integ if ki * e < 0 else cand)
    return v, cand


def _limit_flag(u: float, act: float, lo: float, hi: float, du: float) -> float:
    """+1 on an upper position or rate limit of the modelled surface ``act``, -1 on a lower one, else 0."""
    if u >= hi or u - act > du:
        return 1.0
    if u <= lo or act - u > du:
        return -1.0
    return 0.0


def _freeze(integ: float, cand: float, lim: float, push: float) -> float:
    """Anti-windup: keep ``integ`` while its increment drives the surface further into the limit ``lim``."""
    return integ if lim * push > 0.0 else cand


def _bumpless(target: float, ff: float, kp: float, ki: float, e: float, lo: float, hi: float) -> float:
    """Integrator value that makes ff + kp e + ki I equal target (clamped to the output range)."""
    if ki == 0.0:
        return 0.0
    return (min(max(target, lo), hi) - ff - kp * e) / ki


_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    a = math.remainder(a, _TWO_PI)
    return a + _TWO_PI if a <= -math.pi else a


class ReferenceAirspeedFilter:
    """The complementary airspeed filter as it was written before :func:`fwctl.design.airspeed_filter.filter_step`.

    Parameters
    ----------
    dt : float
        Sample period [s].
    settings : AirspeedFilterSettings, optional
        Crossover and start-up time.
    """

    def __init__(self, dt: float, settings: AirspeedFilterSettings | None = None) -> None:
        self.settings = settings or AirspeedFilterSettings()
        self.dt = float(dt)
        om = self.settings.omega
        self._a = 1.0 if not math.isfinite(om) else 1.0 - math.exp(-om * self.dt)
        self._n_avg = max(1, min(int(round(1.0 / self._a)), int(round(self.settings.init_time / self.dt))))
        self._w = [0.0, 0.0, 0.0]
        self._v_rel = (0.0, 0.0, 0.0)
        self._n = 0

    def reset(self) -> None:
        """Forget the wind estimate (the next sample overwrites it)."""
        self._n = 0

    @property
    def blend(self) -> float:
        """Blend factor of the wind low-pass after the start-up [-]."""
        return self._a

    @property
    def startup_samples(self) -> int:
        """Samples of the start-up running mean [-]."""
        return self._n_avg

    @property
    def wind(self) -> FloatArray:
        """Wind estimate (north, east, down) [m/s]."""
        return np.array(self._w)

    @property
    def relative_velocity(self) -> tuple[float, float, float]:
        """Body velocity relative to the filtered air mass [m/s] of the last update."""
        return self._v_rel

    def update(self, y: FloatArray | list[float]) -> float:
        """Advance the filter by one sample with observation ``y`` (Obs layout, (16,)); filtered Va [m/s]."""
        _, _, _, u, v, w, phi, theta, psi, _, _, _, va, al, be = y[:15]
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        cb = math.cos(be)
        # body velocity minus air-relative velocity (the total wind in body axes), then both to NED
        du, dv, dw = u - va * math.cos(al) * cb, v - va * math.sin(be), w - va * math.sin(al) * cb
        r10, r11, r12 = sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct  # row 2 of R^T (body y in NED)
        r20, r21, r22 = cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct  # row 3 of R^T (body z in NED)
        r00, r01, r02 = ct * cp, ct * sp, -st  # row 1 of R^T (body x in NED)
        wn = r00 * du + r10 * dv + r20 * dw
        we = r01 * du + r11 * dv + r21 * dw
        wd = r02 * du + r12 * dv + r22 * dw
        wf = self._w
        self._n += 1
        a = 1.0 / self._n if self._n <= self._n_avg else self._a  # running mean over the start-up time
        fn, fe, fd = wf[0] + a * (wn - wf[0]), wf[1] + a * (we - wf[1]), wf[2] + a * (wd - wf[2])
        wf[0], wf[1], wf[2] = fn, fe, fd
        # velocity relative to the filtered air mass, in body axes: v_b - R^T w_f (its norm is Va_f)
        ur = u - (r00 * fn + r01 * fe + r02 * fd)
        vr = v - (r10 * fn + r11 * fe + r12 * fd)
        wr = w - (r20 * fn + r21 * fe + r22 * fd)
        self._v_rel = (ur, vr, wr)
        return math.sqrt(ur * ur + vr * vr + wr * wr)


class ReferencePID:
    """The PID cascade's runtime law in Python statements (the formulation the one expression replaced).

    Parameters
    ----------
    ac : Aircraft
        Aircraft (actuator and attitude-command limits).
    tp : TrimPoint
        Trim whose inputs, pitch and roll are fed forward.
    gains : PIDGains
        Designed gains.
    dt : float
        Sample period [s].
    airspeed_filter : AirspeedFilterSettings, optional
        The airspeed filter's settings (default its defaults).

    Notes
    -----
    ``step``, ``step_attitude``, ``reset``, ``state`` and ``stats`` as :class:`fwctl.design.pid.PIDController`.
    """

    name = "pid-reference"

    def __init__(self, ac: Aircraft, tp: TrimPoint, gains: PIDGains, dt: float = 0.01, *,
                 airspeed_filter: AirspeedFilterSettings | None = None) -> None:  # fmt: skip
        self.dt = float(dt)
        self.gains = gains
        env, g, dsg = envelope(ac), gains, gains.design  # the authority every controller gets
        u0 = [float(v) for v in tp.u]
        self._umin = [float(v) for v in env.actuators.u_min]
        self._umax = [float(v) for v in env.actuators.u_max]
        self._ff = (u0[Ctrl.ELEVATOR], u0[Ctrl.AILERON], u0[Ctrl.RUDDER], u0[Ctrl.THROTTLE],
                    float(tp.x[X.PHI]), float(tp.x[X.THETA]))  # fmt: skip

        def pole(kp: float, ki: float) -> float:  # prefilter blend factor for the PI zero ki / kp
            if not dsg.prefilter or kp == 0.0 or ki / kp <= 0:
                return 1.0
            return 1.0 - math.exp(-ki / kp * self.dt)

        self._pre = (pole(g.kp_chi, g.ki_chi), pole(g.kp_beta, g.ki_beta), pole(g.kp_h, g.ki_h),
                     pole(g.kp_V2, g.ki_V2), pole(g.kp_V, g.ki_V))  # fmt: skip
        self._a_wo = 1.0 - math.exp(-g.p_wo * self.dt)
        self._a_d = 1.0 if not math.isfinite(g.w_rolloff) else 1.0 - math.exp(-g.w_rolloff * self.dt)
        self._a_t = 1.0 if not math.isfinite(g.w_throttle) else 1.0 - math.exp(-g.w_throttle * self.dt)
        self._du = [float(r) * self.dt for r in env.actuators.rate_max]
        x = [float(v) for v in tp.x]
        self._hdot = x[X.U] * math.sin(x[X.THETA]) - (x[X.V] * math.sin(x[X.PHI]) + x[X.W] * math.cos(x[X.PHI])) * (
            math.cos(x[X.THETA]))  # fmt: skip
        den = _roll_den(g)  # roll reference model, exact zero-order-hold discretization
        Ac = np.array([[0.0, 1.0], [-den[2], -den[1]]])
        Md = expm(np.block([[Ac, np.array([[0.0], [den[2]]])], [np.zeros((1, 3))]]) * self.dt)
        self._roll_model = tuple(float(v) for v in (Md[0, 0], Md[0, 1], Md[1, 0], Md[1, 1], Md[0, 2], Md[1, 2]))
        self._yaw_damper = dsg.rudder == "yaw_damper"
        self._dphi_max = dsg.phi_rate_max * self.dt
        self._phi_max, self._theta_max = float(env.phi_max), float(env.theta_max)
        self._h_hold = float(dsg.h_hold)
        self._s = PIDState()
        self.airspeed_filter = ReferenceAirspeedFilter(self.dt, airspeed_filter)
        self._va_filter = self.airspeed_filter.settings.enabled
        self._pack()

    def _pack(self) -> None:
        """Constants of :meth:`step` in one tuple, unpacked at once per step (no attribute look-ups per term)."""
        g = self.gains
        self._k_outer = (g.kp_chi, g.ki_chi, g.kp_h, g.ki_h, g.kp_V2, g.ki_V2, g.kp_V, g.ki_V, self._ff[4],
                         self._ff[5], self._ff[3], self._umin[3], self._umax[3], self._phi_max, self._theta_max,
                         self._dphi_max, self._h_hold, self._pre[0], self._pre[2], self._pre[3], self._pre[4],
                         self.dt)  # fmt: skip
        self._k_inner = (g.kp_phi, g.kd_phi, g.ki_phi, g.kp_theta, g.kd_theta, g.k_ari, g.k_r, g.kp_beta,
                         g.ki_beta, self._ff[0], self._ff[1], self._ff[2], self._umin[0], self._umin[1],
                         self._umin[2], self._umin[3], self._umax[0], self._umax[1], self._umax[2], self._umax[3],
                         self._roll_model, self._yaw_damper, self._a_wo, self._pre[1], self.dt)  # fmt: skip

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators, filters, zone and counters (the airspeed filter restarts its start-up average)."""
        self.airspeed_filter.reset()
        self._s = PIDState()

    @property
    def state(self) -> PIDState:
        """A copy of the runtime state, with the airspeed filter's wind estimate."""
        st = copy.deepcopy(self._s)
        st.wind = tuple(self.airspeed_filter.wind.tolist())  # type: ignore[assignment]
        return st

    def discrete_coefficients(self) -> dict:
        """Prefilter blend factors, washout factor, roll reference model and rudder mode (as the analysis reads)."""
        keys = ("course", "sideslip", "altitude", "airspeed_pitch", "airspeed_throttle")
        return {"prefilter": dict(zip(keys, self._pre, strict=True)), "washout": self._a_wo,
                "roll_model": self._roll_model, "yaw_damper": self._yaw_damper, "rolloff": self._a_d,
                "throttle": self._a_t}  # fmt: skip

    def stats(self) -> dict[str, Any]:
        """Step count, saturation fractions per input, command-limit fractions and altitude-zone usage."""
        s = self._s
        n = max(s.steps, 1)
        out: dict[str, Any] = {"steps": s.steps, "zone_changes": s.zone_changes, "zone": ZONE_NAMES[s.zone]}
        for i, nm in enumerate(("delta_e", "delta_a", "delta_r", "delta_t")):
            out[f"sat_{nm}"] = s.sat[i] / n
        out["sat_phi_c"], out["sat_theta_c"] = s.phi_c_sat / n, s.theta_c_sat / n
        for z, nm in ((-1, "descend"), (0, "hold"), (1, "climb")):
            out[f"zone_{nm}"] = s.zone_steps[z + 1] / n
        return out

    def _start(self, yl: list[float]) -> None:
        s = self._s
        s.first = False
        s.chi_f, s.beta_f, s.h_f, s.Va_f, s.r_lp = yl[15], yl[14], -yl[2], yl[12], yl[11]
        s.phi_m, s.phi_m_dot, s.phi_c = yl[6], 0.0, yl[6]
        s.theta_c, s.delta_t = self._ff[5], self._ff[3]
        s.p_f, s.q_f, s.r_f = yl[9], yl[10], yl[11]
        s.act, s.lim = [self._ff[0], self._ff[1], self._ff[2], self._ff[3]], [0, 0, 0, 0]

    def _obs(self, y: FloatArray) -> list[float]:
        yl = y.tolist() if isinstance(y, np.ndarray) else [float(v) for v in y]
        if len(yl) != NOBS:
            raise ValueError(f"observation must have {NOBS} elements (Obs layout), got {len(yl)}")
        if not math.isfinite(sum(yl)):
            raise ValueError("the observation contains NaN or inf")
        if self._va_filter:  # the airspeed loops see the complementary-filtered airspeed
            yl[12] = self.airspeed_filter.update(yl)
        if self._s.first:
            self._start(yl)
        return yl

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """Inputs (NU,) for observation ``y`` (NOBS,) and reference ``ref`` (NREF,) at time ``t`` [s]."""
        return self._step_py(y, ref)

    def step_attitude(self, t: float, y: FloatArray, phi_c: float, theta_c: float, ref: FloatArray) -> FloatArray:
        """Attitude-hold mode: inputs (NU,) for bank ``phi_c`` [rad] and pitch ``theta_c`` [rad] commands."""
        return self._step_attitude_py(y, phi_c, theta_c, ref)

    def _step_py(self, y: FloatArray, ref: FloatArray) -> FloatArray:
        """:meth:`step` in Python: the reference law."""
        yl = self._obs(y)
        h_c, chi_c, Va_c, beta_c = rl = ref.tolist() if isinstance(ref, np.ndarray) else list(ref)
        if not math.isfinite(sum(rl)):
            raise ValueError("the reference contains NaN or inf")
        s, g = self._s, self.gains
        (kp_chi, ki_chi, kp_h, ki_h, kp_V2, ki_V2, kp_V, ki_V, phi_ff, th_ff, dt_ff, lo_t, hi_t, pm, tm, dphi,
         h_hold, a_chi, a_h, a_V2, a_V, dt) = self._k_outer  # fmt: skip
        # course -> roll command
        s.chi_f = chi_f = _wrap(s.chi_f + a_chi * _wrap(chi_c - s.chi_f))
        e = _wrap(chi_f - yl[15])
        phi_c, i_chi = _pi(phi_ff, kp_chi, ki_chi, e, s.I_chi, dt, -pm, pm)
        s.I_chi = _freeze(s.I_chi, i_chi, s.lim[1], ki_chi * g.kp_phi * e)
        if phi_c == pm or phi_c == -pm:
            s.phi_c_sat += 1
        phi_c = s.phi_c = s.phi_c + min(max(phi_c - s.phi_c, -dphi), dphi)
        # altitude state machine -> pitch command and throttle
        h, Va = -yl[2], yl[12]
        phi, theta = yl[6], yl[7]
        h_dot = yl[3] * math.sin(theta) - (yl[4] * math.sin(phi) + yl[5] * math.cos(phi)) * math.cos(theta)
        th_ff_h = th_ff - g.kd_h * (h_dot - self._hdot)  # vertical-speed damping
        e_h = h_c - h
        zone = 1 if e_h > h_hold else (-1 if e_h < -h_hold else 0)
        if zone != s.zone:
            s.zone_changes += 1
            if zone == 0:  # entering hold: altitude filter from here, bumpless pitch and throttle integrators
                s.h_f = h
                s.I_h = _bumpless(s.theta_c, th_ff_h, kp_h, ki_h, 0.0, -tm, tm)
                s.I_V = _bumpless(s.delta_t, dt_ff, kp_V, ki_V, s.Va_f - Va, lo_t, hi_t)
            elif s.zone == 0:  # leaving hold: airspeed-with-pitch takes over the pitch command
                s.I_V2 = _bumpless(s.theta_c, th_ff, kp_V2, ki_V2, s.Va_f - Va, -tm, tm)
            s.zone = zone
        s.zone_steps[zone + 1] += 1
        if zone == 0:
            s.h_f = h_f = s.h_f + a_h * (h_c - s.h_f)
            s.Va_f = Va_f = s.Va_f + a_V * (Va_c - s.Va_f)
            e_h = h_f - h
            theta_c, i_h = _pi(th_ff_h, kp_h, ki_h, e_h, s.I_h, dt, -tm, tm)
            s.I_h = _freeze(s.I_h, i_h, s.lim[0], ki_h * g.kp_theta * e_h)
            d_raw, i_v = _pi(dt_ff, kp_V, ki_V, Va_f - Va, s.I_V, dt, lo_t, hi_t)
            d_t = s.delta_t + self._a_t * (d_raw - s.delta_t)  # throttle low-pass
            lim_t = _limit_flag(d_t, s.act[3], -math.inf, math.inf, self._du[3])
            s.I_V = _freeze(s.I_V, i_v, lim_t, ki_V * (Va_f - Va))
        else:
            s.h_f = h
            s.Va_f = Va_f = s.Va_f + a_V2 * (Va_c - s.Va_f)
            e_v = Va_f - Va
            theta_c, i_v2 = _pi(th_ff, kp_V2, ki_V2, e_v, s.I_V2, dt, -tm, tm)
            s.I_V2 = _freeze(s.I_V2, i_v2, s.lim[0], ki_V2 * g.kp_theta * e_v)
            d_t = s.delta_t + self._a_t * ((hi_t if zone == 1 else lo_t) - s.delta_t)
        if theta_c == tm or theta_c == -tm:
            s.theta_c_sat += 1
        s.theta_c, s.delta_t = theta_c, d_t
        return self._inner(yl, phi_c, theta_c, d_t, beta_c)

    def _step_attitude_py(self, y: FloatArray, phi_c: float, theta_c: float,
                          ref: FloatArray) -> FloatArray:  # fmt: skip
        """:meth:`step_attitude` in Python: the reference law."""
        yl = self._obs(y)
        _, _, Va_c, beta_c = rl = ref.tolist() if isinstance(ref, np.ndarray) else list(ref)
        if not math.isfinite(sum(rl) + phi_c + theta_c):
            raise ValueError("the reference or the attitude command contains NaN or inf")
        s, g = self._s, self.gains
        s.Va_f += self._pre[4] * (Va_c - s.Va_f)
        d_t, s.I_V = _pi(self._ff[3], g.kp_V, g.ki_V, s.Va_f - yl[12], s.I_V, self.dt, self._umin[3], self._umax[3])
        pm, tm = self._phi_max, self._theta_max
        return self._inner(yl, min(max(phi_c, -pm), pm), min(max(theta_c, -tm), tm), d_t, beta_c)

    def _inner(self, yl: list[float], phi_c: float, theta_c: float, d_t: float, beta_c: float) -> FloatArray:
        s = self._s
        (kp_phi, kd_phi, ki_phi, kp_theta, kd_theta, k_ari, k_r, kp_beta, ki_beta, ff_e, ff_a, ff_r0, lo_e, lo_a,
         lo_r, lo_t, hi_e, hi_a, hi_r, hi_t, m, yaw_damper, a_wo, a_beta, dt) = self._k_inner  # fmt: skip
        phi, theta = yl[6], yl[7]
        a_d, du = self._a_d, self._du
        p = s.p_f = s.p_f + a_d * (yl[9] - s.p_f)  # derivative roll-off
        q = s.q_f = s.q_f + a_d * (yl[10] - s.q_f)
        r = s.r_f = s.r_f + a_d * (yl[11] - s.r_f)
        sf, cf = math.sin(phi), math.cos(phi)
        phi_dot = p + (q * sf + r * cf) * math.tan(theta)
        theta_dot = q * cf - r * sf
        # roll: PD on the command, integrator on the error to the reference model, conditional integration
        e_i = s.phi_m - phi
        cand = s.I_phi + e_i * dt
        d_a = ff_a + kp_phi * (phi_c - phi) - kd_phi * phi_dot + ki_phi * cand
        lim_a = _limit_flag(d_a, s.act[1], lo_a, hi_a, du[1])
        if d_a > hi_a or d_a < lo_a or lim_a * ki_phi * e_i > 0.0:  # on a limit: freeze, re-sync the model
            if d_a > hi_a or d_a < lo_a:
                d_a = hi_a if d_a > hi_a else lo_a
            pm, pmd = phi, phi_dot
        else:
            s.I_phi = cand
            pm, pmd = s.phi_m, s.phi_m_dot
        s.phi_m, s.phi_m_dot = m[0] * pm + m[1] * pmd + m[4] * phi_c, m[2] * pm + m[3] * pmd + m[5] * phi_c
        d_e = ff_e + kp_theta * (theta_c - theta) - kd_theta * theta_dot
        ff_r = ff_r0 + k_ari * (d_a - ff_a)  # aileron-rudder interconnect
        if yaw_damper:
            s.r_lp = r_lp = s.r_lp + a_wo * (r - s.r_lp)
            d_r = ff_r + k_r * (r - r_lp)
        else:
            s.beta_f = beta_f = s.beta_f + a_beta * (beta_c - s.beta_f)
            e_b = beta_f - yl[14]
            d_r, i_beta = _pi(ff_r, kp_beta, ki_beta, e_b, s.I_beta, dt, lo_r, hi_r)
            s.I_beta = _freeze(s.I_beta, i_beta, _limit_flag(d_r, s.act[2], -math.inf, math.inf, du[2]), ki_beta * e_b)
        s.steps += 1
        lims = [_limit_flag(d_e, s.act[0], lo_e, hi_e, du[0]), lim_a, _limit_flag(d_r, s.act[2], lo_r, hi_r, du[2]),
                _limit_flag(d_t, s.act[3], lo_t, hi_t, du[3])]  # fmt: skip
        sat = s.sat
        if d_e > hi_e:
            d_e, sat[0] = hi_e, sat[0] + 1
        elif d_e < lo_e:
            d_e, sat[0] = lo_e, sat[0] + 1
        if d_a >= hi_a or d_a <= lo_a:
            sat[1] += 1
        if d_r >= hi_r or d_r <= lo_r:
            d_r, sat[2] = min(max(d_r, lo_r), hi_r), sat[2] + 1
        if d_t >= hi_t or d_t <= lo_t:
            sat[3] += 1
        for i, u in enumerate((d_e, d_a, d_r, d_t)):  # the modelled surfaces, this sample's limit flags
            s.act[i] = s.act[i] + min(max(u - s.act[i], -du[i]), du[i])
        s.lim = [int(v) for v in lims]
        return np.array((d_e, d_a, d_r, d_t))


# -- the analysis blocks linearized by hand --------------------------------------------------------------------
class Eqs:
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


def pid_blocks_reference(ctrl: ReferencePID, x_op: FloatArray) -> tuple[control.StateSpace, control.StateSpace]:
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
        ``outer``: inputs ``course_ref, altitude_ref, airspeed_ref, chi, pd, va`` and ``u, v, w, phi, theta`` (the
        vertical-speed damping), outputs ``phi_c, theta_c, delta_t`` (states: also the throttle low-pass when it is
        on); ``inner``: inputs ``phi_c, theta_c, phi, theta, p, q, r`` (and ``sideslip_ref, beta`` with the sideslip
        rudder loop), outputs ``delta_e, delta_a, delta_r`` (states: also the derivative roll-off when it is on).

    Notes
    -----
    The hold zone of the altitude state machine (altitude with pitch, airspeed with throttle), every clip,
    slew limit and conditional integration inactive. The update order of :meth:`PIDController.step` is kept:
    prefilters and integrators are advanced before they are used, which gives the direct feedthrough terms.
    """
    g, dt = ctrl.gains, ctrl.dt
    co = ctrl.discrete_coefficients()
    pre = co["prefilter"]
    # outer loops (the throttle low-pass a state when it is on)
    lp_t = co["throttle"] < 1.0
    E = Eqs(("pre_chi", "int_chi", "pre_h", "int_h", "pre_va", "int_va") + (("lp_throttle",) if lp_t else ()),
            ("course_ref", "altitude_ref", "airspeed_ref", "chi", "pd", "va", "u", "v", "w", "phi",
             "theta"))  # fmt: skip
    nxt: dict[str, FloatArray] = {}
    x = np.asarray(x_op, dtype=float)
    u0, v0, w0, ph0, th0 = (float(x[i]) for i in (X.U, X.V, X.W, X.PHI, X.THETA))
    sf0, cf0, st0, ct0 = math.sin(ph0), math.cos(ph0), math.sin(th0), math.cos(th0)
    h_dot = (st0 * E.u("u") - sf0 * ct0 * E.u("v") - cf0 * ct0 * E.u("w")
             + (u0 * ct0 + (v0 * sf0 + w0 * cf0) * st0) * E.u("theta")
             - (v0 * cf0 - w0 * sf0) * ct0 * E.u("phi"))  # fmt: skip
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
    d_t = g.kp_V * e_v + g.ki_V * i_v
    if lp_t:
        a = co["throttle"]
        d_t = (1 - a) * E.x("lp_throttle") + a * d_t
        nxt["lp_throttle"] = d_t
    out = {"phi_c": g.kp_chi * e_chi + g.ki_chi * i_chi, "theta_c": g.kp_h * e_h + g.ki_h * i_h - g.kd_h * h_dot,
           "delta_t": d_t}  # fmt: skip
    outer = E.system(nxt, out, dt, "outer")
    # inner loops
    yaw = co["yaw_damper"]
    ro = co["rolloff"] < 1.0
    st = (("int_phi", "phi_m", "phi_m_dot") + (("washout_r",) if yaw else ("pre_beta", "int_beta"))
          + (("rolloff_p", "rolloff_q", "rolloff_r") if ro else ()))  # fmt: skip
    ins = ("phi_c", "theta_c", "phi", "theta", "p", "q", "r") + (() if yaw else ("sideslip_ref", "beta"))
    E = Eqs(st, ins)
    nxt = {}
    rates = {}
    for k in "pqr":  # the derivative roll-off of the body rates
        rates[k] = E.u(k)
        if ro:
            a = co["rolloff"]
            rates[k] = nxt[f"rolloff_{k}"] = (1 - a) * E.x(f"rolloff_{k}") + a * E.u(k)
    phi0, th0 = float(x_op[X.PHI]), float(x_op[X.THETA])
    q0, r0 = float(x_op[X.Q]), float(x_op[X.R])
    sf, cf, tt = math.sin(phi0), math.cos(phi0), math.tan(th0)
    phi_dot = (rates["p"] + sf * tt * rates["q"] + cf * tt * rates["r"] + (q0 * cf - r0 * sf) * tt * E.u("phi")
               + (q0 * sf + r0 * cf) / math.cos(th0) ** 2 * E.u("theta"))  # fmt: skip
    theta_dot = cf * rates["q"] - sf * rates["r"] - (q0 * sf + r0 * cf) * E.u("phi")
    cand = E.x("int_phi") + dt * (E.x("phi_m") - E.u("phi"))
    d_a = g.kp_phi * (E.u("phi_c") - E.u("phi")) - g.kd_phi * phi_dot + g.ki_phi * cand
    m = co["roll_model"]
    nxt.update({"int_phi": cand,
                "phi_m": m[0] * E.x("phi_m") + m[1] * E.x("phi_m_dot") + m[4] * E.u("phi_c"),
                "phi_m_dot": m[2] * E.x("phi_m") + m[3] * E.x("phi_m_dot") + m[5] * E.u("phi_c")})  # fmt: skip
    d_e = g.kp_theta * (E.u("theta_c") - E.u("theta")) - g.kd_theta * theta_dot
    if yaw:
        a = co["washout"]
        r_lp = E.x("washout_r") + a * (rates["r"] - E.x("washout_r"))
        nxt["washout_r"] = r_lp
        d_r = g.k_ari * d_a + g.k_r * (rates["r"] - r_lp)
    else:
        b = pre["sideslip"]
        beta_f = (1 - b) * E.x("pre_beta") + b * E.u("sideslip_ref")
        e_b = beta_f - E.u("beta")
        i_b = E.x("int_beta") + dt * e_b
        nxt.update(pre_beta=beta_f, int_beta=i_b)
        d_r = g.k_ari * d_a + g.kp_beta * e_b + g.ki_beta * i_b
    inner = E.system(nxt, {"delta_e": d_e, "delta_a": d_a, "delta_r": d_r}, dt, "inner")
    return outer, inner


def airspeed_filter_block_reference(
    filt: ReferenceAirspeedFilter, x_op: FloatArray, velocity: bool, name: str = "airspeed_filter"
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
    The filter after its start-up averaging (the first ``init_time`` seconds after a reset use a running
    mean: time-varying), with ``w_f += a (w_m - w_f)``, ``a = 1 - exp(-omega dt)``, ``w_m = R (v_b - v_air)``
    and the outputs ``v_rel = v_b - R^T w_f``, ``va_f = |v_rel|``, all to first order about the operating point
    (where ``w_m = w_f = 0``, so the attitude enters only at second order).
    """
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
    E = Eqs(("wind_n", "wind_e", "wind_d"), ("u", "v", "w", "va", "alpha", "beta"))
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
