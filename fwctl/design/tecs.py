"""Total energy control (TECS) as the longitudinal outer loop, over the pitch loop of the PID, LQR or MPC (issue 25).

The structure of PX4's ``src/lib/tecs`` and ArduPilot's ``AP_TECS`` (Lambregts' total energy control),
written from the energy equations. With the specific energies ``E_p = g h`` and ``E_k = V^2 / 2``:

* height and speed errors become rate set-points: ``hdot_sp = (h_sp - h) / tau_h + hdot_ff``, clipped to
  ``[-sink_max, climb_max]``, and ``Vdot_sp = (V_sp - V) / tau_v``, clipped to the accelerations the climb
  and glide energy rates give at constant height, ``g sin(gamma_climb)`` and ``g sin(gamma_glide)`` (so an
  airspeed step follows a first-order response of time constant ``tau_v`` while the throttle has authority);
* the specific total energy rate ``Edot = g hdot + V Vdot`` drives the throttle: a feed-forward from the
  set-point, ``delta_t = ff(Edot_sp)``, plus a PI on ``(Edot_sp - Edot) / (g V)``, whose integrator
  stops while the throttle is on a stop in the error's direction;
* the specific energy balance rate ``Bdot = w_h g hdot - w_v V Vdot`` (speed weight ``w = w_v`` in [0, 2],
  ``w_h = 2 - w``) drives the pitch command: ``theta_c = theta_trim + Bdot_sp / (g V) + PI on
  (Bdot_sp - Bdot) / (g V)`` (the proportional gain split between the error's height and speed parts), the
  integrator frozen while the command is on its limit;
* underspeed protection: below ``(1 + underspeed_margin) Va_min`` the speed weight slides to 2 (pitch
  holds speed only), the throttle to full and the climb set-point to zero; the speed set-point itself is
  kept within ``[(1 + underspeed_margin) Va_min, Va_max]``.

What the model gives that PX4 and ArduPilot ask their users for (:func:`energy_limits`): the climb limit
is the full-throttle steady climb rate and the sink limit the idle glide's sink rate at the design airspeed
and altitude (trims at fixed throttle, found by bisection on the flight-path angle), and the throttle
feed-forward interpolates between the idle glide (``delta_t = 0``), the level trim and the full-throttle
climb as a function of the normalized energy rate ``Edot_sp / (g V)``. The set-points use
``climb_fraction`` / ``sink_fraction`` of these limits so that the throttle keeps authority for the loop.

:class:`TECSController` flies any :class:`~fwctl.design.pid.PIDController` this way: the PID's attitude
mode (``step_attitude``) gets the bank from a course PI (the PID's course gains) and the pitch from TECS,
and the throttle comes from TECS. The airspeed and its rate are those of the shared complementary filter
(:mod:`fwctl.design.airspeed_filter`): gusts faster than its crossover do not enter the energy rates.

:class:`TECSAttitudeController` flies the LQR and the linear MPC this way, through their attitude-command designs
(``make_controller(..., longitudinal="attitude")``, ``step_pitch``): the longitudinal model is the pitch attitude
and rate, as the PID's pitch loop (:data:`fwctl.design.linear_common.LON_PITCH` for the LQR's block,
:func:`fwctl.design.linear_common.attitude_subsystem` for the MPC's coupled model; why not the speed and w: there),
the pitch tracked with an integrator, designed on the same servo- and delay-augmented plant and limits as their
default designs; TECS's throttle passes through their compiled laws' position and rate limits. Their own lateral
loops fly the course. Cessna gust rejection in moderate turbulence (applied throttle on a stop / altitude RMS): PID
8.4 % / 1.61 m, LQR 8.0 % / 1.52 m, MPC 8.0 % / 1.52 m (their own longitudinal loops: 1.9 % / 2.64 m, 17.0 % /
1.75 m, 22.5 % / 2.67 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from fwctl.design.airspeed_filter import AirspeedFilter
from fwctl.design.envelope import envelope
from fwctl.design.protocol import Ref
from fwctl.model.errors import AircraftFileError
from fwctl.model.frames import mat_vec, rotation_body_to_ned
from fwctl.model.params import Aircraft
from fwctl.model.state import Ctrl, Obs
from fwctl.model.trim import TrimError, TrimPoint, trim

__all__ = [
    "EnergyLimits",
    "TECS",
    "TECS_CONTROLLERS",
    "TECSAttitudeController",
    "TECSController",
    "TECSSettings",
    "energy_limits",
    "make_tecs_controller",
    "make_tecs_lqr",
    "make_tecs_lqr_delayed",
    "make_tecs_mpc",
    "make_tecs_mpc_delayed",
    "tecs_settings",
]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class TECSSettings:
    """TECS gains and limits (SI units; the aircraft file's ``[design.tecs]`` may set any field).

    Attributes
    ----------
    tau_h : float
        Height-error time constant [s].
    tau_v : float
        Speed time constant [s]: the first-order response of an airspeed step.
    speed_weight : float
        Weight of the speed in the energy balance, in [0, 2] (1: balanced; 2: pitch holds speed only).
    k_throttle : float
        Throttle proportional gain on the normalized energy-rate error, in units of the feed-forward's
        slope about the trim [-].
    ki_throttle : float
        Throttle integral gain, same units [1/s].
    k_pitch : float
        Pitch proportional gain on the height part of the normalized balance-rate error [rad].
    k_pitch_speed : float
        Pitch proportional gain on its speed part [rad] (lower: pitch acts on the measured acceleration
        through gravity at once, so a high gain there oscillates when the speed weight is high).
    ki_pitch : float
        Pitch integral gain [rad/s].
    climb_fraction, sink_fraction : float
        Fractions of the full-throttle climb rate and of the idle sink rate the height-rate set-point may use.
    hrate_ff : float
        Gain of the height-rate feed-forward of a moving altitude reference [-] (a step is no rate).
    underspeed_margin : float
        Underspeed protection acts below ``(1 + margin) Va_min`` and is complete at ``Va_min`` [-].
    vdot_tau : float
        Time constant of the low-pass on the airspeed rate [s].
    """

    tau_h: float = 2.5
    tau_v: float = 5.0
    speed_weight: float = 0.25
    k_throttle: float = 0.5
    ki_throttle: float = 0.1
    k_pitch: float = 1.0
    k_pitch_speed: float = 0.2
    ki_pitch: float = 0.5
    climb_fraction: float = 0.8
    sink_fraction: float = 0.8
    hrate_ff: float = 1.0
    underspeed_margin: float = 0.15
    vdot_tau: float = 0.3

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ValueError(f"TECSSettings.{f.name} must be a finite number >= 0, got {v!r}")
        for k in ("tau_h", "tau_v", "vdot_tau"):
            if getattr(self, k) <= 0:
                raise ValueError(f"TECSSettings.{k} must be > 0 s, got {getattr(self, k)!r}")
        if not 0 <= self.speed_weight <= 2:
            raise ValueError(f"TECSSettings.speed_weight must be within [0, 2], got {self.speed_weight!r}")
        for k in ("climb_fraction", "sink_fraction"):
            if not 0 < getattr(self, k) <= 1:
                raise ValueError(f"TECSSettings.{k} must be within (0, 1], got {getattr(self, k)!r}")


def tecs_settings(ac: Aircraft) -> TECSSettings:
    """The TECS settings of an aircraft: the defaults with its file's ``[design.tecs]`` choices.

    Raises
    ------
    AircraftFileError
        A key of ``[design.tecs]`` that is not a :class:`TECSSettings` field (the message lists them), or a value
        :class:`TECSSettings` rejects (naming the field).
    """
    choices = ac.design.for_controller("tecs")
    names = {f.name for f in fields(TECSSettings)}
    if bad := sorted(set(choices) - names):
        raise AircraftFileError(ac.source, f"design.tecs.{bad[0]}",
                                f"unknown TECS setting (valid: {', '.join(sorted(names))})")  # fmt: skip
    try:
        return TECSSettings(**choices)
    except ValueError as exc:
        key = str(exc).split(" ", 1)[0].removeprefix("TECSSettings.")
        raise AircraftFileError(ac.source, f"design.tecs.{key}", str(exc)) from None


@dataclass(frozen=True, slots=True)
class EnergyLimits:
    """What the aircraft's trims give TECS at one airspeed and altitude.

    Attributes
    ----------
    Va, altitude : float
        Where they were computed [m/s, m].
    gamma_climb, gamma_glide : float
        Flight-path angle of the full-throttle steady climb and of the idle glide [rad] (the glide's < 0).
    climb_rate, sink_rate : float
        ``Va sin(gamma_climb)`` and ``-Va sin(gamma_glide)`` [m/s] (both > 0).
    throttle_trim, throttle_min, throttle_max : float
        Level-trim throttle and the throttle range [-].
    throttle_climb, throttle_glide : float
        Throttle of the two trims [-]: the range's ends, or the steepest descent's throttle where the idle glide
        has no trim.
    va_grid, throttle_level : tuple of float
        The level-flight trim throttle over the airspeed band (the feed-forward at the speed set-point).
    """

    Va: float
    altitude: float
    gamma_climb: float
    gamma_glide: float
    climb_rate: float
    sink_rate: float
    throttle_trim: float
    throttle_min: float
    throttle_max: float
    throttle_climb: float
    throttle_glide: float
    va_grid: tuple[float, ...] = ()
    throttle_level: tuple[float, ...] = ()

    def level_throttle(self, va: float) -> float:
        """Level-flight trim throttle at airspeed ``va`` [m/s] (interpolated on ``va_grid``; the design trim's
        throttle without a grid)."""
        if not self.va_grid:
            return self.throttle_trim
        return float(np.interp(va, self.va_grid, self.throttle_level))

    def throttle_ff(self, gamma_e: float, va: float | None = None) -> float:
        """Throttle for a normalized energy rate ``gamma_e = Edot / (g V)`` [-] at airspeed ``va`` [m/s] (default
        the design airspeed): piecewise linear through the idle glide (``gamma_glide``), the level trim at ``va``
        (0) and the full-throttle climb (``gamma_climb``), with the design airspeed's slopes, clipped."""
        t0 = self.throttle_trim if va is None else self.level_throttle(va)
        if gamma_e >= 0.0:
            d = t0 + (self.throttle_climb - self.throttle_trim) * gamma_e / self.gamma_climb
        else:
            d = t0 + (self.throttle_trim - self.throttle_glide) * gamma_e / -self.gamma_glide
        return min(max(d, self.throttle_min), self.throttle_max)

    @property
    def slope(self) -> float:
        """The feed-forward's slope about the trim [throttle per unit gamma_e] (the smaller of its two sides)."""
        return min((self.throttle_climb - self.throttle_trim) / self.gamma_climb,
                   (self.throttle_trim - self.throttle_glide) / -self.gamma_glide)  # fmt: skip


def _gamma_at_throttle(ac: Aircraft, Va: float, altitude: float, target: float) -> tuple[float, float]:
    """(flight-path angle [rad], throttle) of the steady wings-level trim whose throttle is ``target``.

    Walks away from level flight in steps of 0.02 rad until the trim's throttle crosses ``target``, then bisects.
    Where the trim stops converging first (a propulsion model without a solution near idle: the Aerosonde's
    motor below about 23 % throttle at 25 m/s), the steepest converged trim is returned with its throttle.
    """

    def thr(g: float) -> float | None:
        try:
            return float(trim(ac, Va, g, altitude=altitude, enforce_limits=False).u[Ctrl.THROTTLE])
        except TrimError:
            return None

    f0 = thr(0.0)
    if f0 is None:
        raise ValueError(f"{ac.name}: no level trim at {Va:g} m/s, {altitude:g} m")
    up = f0 < target
    step = 0.02 if up else -0.02
    a, fa, b = 0.0, f0, step
    while True:
        if abs(b) > 0.8:
            raise ValueError(f"{ac.name}: no steady flight-path angle within +-0.8 rad gives throttle {target:g} at "
                             f"{Va:g} m/s, {altitude:g} m")  # fmt: skip
        fb = thr(b)
        if fb is None or (fb >= target) == up:
            break
        a, fa, b = b, fb, b + step
    for _ in range(40):  # a: converged on this side of the target; b: beyond it, or not converged
        mid = 0.5 * (a + b)
        fm = thr(mid)
        if fm is None or (fm >= target) == up:
            b = mid
        else:
            a, fa = mid, fm
        if abs(b - a) < 1e-7:
            break
    if fb is None:
        return a, fa
    return 0.5 * (a + b), target


_LIMITS: dict[tuple[str, float, float], EnergyLimits] = {}


def energy_limits(ac: Aircraft, Va: float, altitude: float) -> EnergyLimits:
    """The full-throttle climb, the idle glide and the level trim of ``ac`` at ``Va`` [m/s] and ``altitude`` [m].

    Computed with :func:`fwctl.model.trim.trim` (actuator limits not enforced on the way, only the throttle is
    fixed); cached per aircraft, airspeed and altitude.
    """
    key = (ac.name, round(float(Va), 6), round(float(altitude), 3))
    hit = _LIMITS.get(key)
    if hit is not None:
        return hit
    lim = ac.limits
    t_min, t_max = float(lim.u_min[Ctrl.THROTTLE]), float(lim.u_max[Ctrl.THROTTLE])
    g_climb, t_climb = _gamma_at_throttle(ac, Va, altitude, t_max)
    g_glide, t_glide = _gamma_at_throttle(ac, Va, altitude, t_min)
    t_trim = float(trim(ac, Va, 0.0, altitude=altitude, enforce_limits=False).u[Ctrl.THROTTLE])
    grid, level = [], []
    for v in np.linspace(lim.Va_min, lim.Va_max, 9):  # the level-flight throttle over the airspeed band
        try:
            level.append(float(trim(ac, float(v), 0.0, altitude=altitude, enforce_limits=False).u[Ctrl.THROTTLE]))
            grid.append(float(v))
        except TrimError:
            continue
    out = EnergyLimits(Va=float(Va), altitude=float(altitude), gamma_climb=g_climb, gamma_glide=g_glide,
                       climb_rate=Va * math.sin(g_climb), sink_rate=-Va * math.sin(g_glide), throttle_trim=t_trim,
                       throttle_min=t_min, throttle_max=t_max, throttle_climb=t_climb,
                       throttle_glide=t_glide, va_grid=tuple(grid), throttle_level=tuple(level))  # fmt: skip
    _LIMITS[key] = out
    return out


class TECS:
    """The TECS law: pitch command and throttle for altitude and airspeed set-points.

    Parameters
    ----------
    ac : Aircraft
        The aircraft (envelope, trims).
    tp : TrimPoint
        Design trim (airspeed, altitude, trim pitch).
    settings : TECSSettings
    dt : float
        Sample period [s].

    Attributes
    ----------
    phi_max : float
        The envelope's bank limit [rad] (for the course loop of :class:`TECSController`).
    limits : EnergyLimits
        The trims' climb and sink limits and throttle feed-forward.
    last : dict
        The last sample's internals (set-points, energy rates, underspeed ratio), for tests and logs.
    """

    def __init__(self, ac: Aircraft, tp: TrimPoint, settings: TECSSettings = TECSSettings(), dt: float = 0.01) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive sample period [s], got {dt!r}")
        self.settings = settings
        self.dt = float(dt)
        self.g = float(ac.mass.g)
        env = envelope(ac)
        self.va_min, self.theta_max, self.phi_max = float(env.Va_min), float(env.theta_max), float(env.phi_max)
        self.va_max = float(env.Va_max)
        self.theta_trim = float(tp.theta) - float(tp.gamma)  # pitch of level flight at the trim's alpha
        self.limits = energy_limits(ac, tp.Va, tp.altitude)
        self.airspeed_filter = AirspeedFilter(self.dt)
        self._a_vdot = 1.0 - math.exp(-self.dt / settings.vdot_tau)
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        """Clear the integrators and filters."""
        self.airspeed_filter.reset()
        self._i_thr = 0.0
        self._i_pitch = 0.0
        self._v_prev = math.nan
        self._vdot = 0.0
        self._h_sp_prev = math.nan
        self.last: dict[str, float] = {}

    def step(self, t: float, y: NDArray[np.float64], h_sp: float, v_sp: float) -> tuple[float, float]:
        """(pitch command [rad], throttle [-]) for altitude ``h_sp`` [m] and airspeed ``v_sp`` [m/s] set-points.

        Parameters
        ----------
        t : float
            Time [s].
        y : ndarray, shape (NOBS,)
            Observation (:class:`~fwctl.model.state.Obs` layout).
        h_sp, v_sp : float
            Set-points.
        """
        s, lim, g, dt = self.settings, self.limits, self.g, self.dt
        yl = y.tolist() if isinstance(y, np.ndarray) else list(y)
        V = max(self.airspeed_filter.update(yl), 1.0)
        if math.isnan(self._v_prev):
            self._v_prev = V
        self._vdot += self._a_vdot * ((V - self._v_prev) / dt - self._vdot)
        self._v_prev = V
        Rm = rotation_body_to_ned(yl[Obs.PHI], yl[Obs.THETA], yl[Obs.PSI])
        hdot = -mat_vec(Rm, (yl[Obs.U], yl[Obs.V], yl[Obs.W]))[2]
        h = -yl[Obs.PD]
        # underspeed: 0 above (1 + margin) Va_min, 1 at Va_min; the speed set-point is kept above that band
        v_prot = (1.0 + s.underspeed_margin) * self.va_min
        v_sp = min(max(v_sp, v_prot), self.va_max)
        under = min(max((v_prot - V) / max(v_prot - self.va_min, 1e-6), 0.0), 1.0)
        climb = s.climb_fraction * lim.climb_rate * (1.0 - under)
        sink = s.sink_fraction * lim.sink_rate
        ff = 0.0
        if not math.isnan(self._h_sp_prev):
            r = (h_sp - self._h_sp_prev) / dt
            if -sink <= r <= climb:  # a moving reference (a ramp); a step is no rate
                ff = s.hrate_ff * r
        self._h_sp_prev = h_sp
        hdot_sp = min(max((h_sp - h) / s.tau_h + ff, -sink), climb)
        # the speed-rate set-point within what the energy allows at constant height: the full-throttle climb's
        # and the idle glide's energy rates spent on speed, g sin(gamma)
        vdot_sp = min(max((v_sp - V) / s.tau_v, g * math.sin(lim.gamma_glide)), g * math.sin(lim.gamma_climb))
        gv = g * V
        # normalized energy rates (dimensionless, "flight-path angle" units)
        e_sp = hdot_sp / V + vdot_sp / g
        e = hdot / V + self._vdot / g
        w_v = s.speed_weight + under * (2.0 - s.speed_weight)
        w_h = 2.0 - w_v
        b_sp = (w_h * g * hdot_sp - w_v * V * vdot_sp) / gv
        b = (w_h * g * hdot - w_v * V * self._vdot) / gv
        # throttle: feed-forward + PI on the total energy rate error
        k = lim.slope
        err_e = e_sp - e
        cand = self._i_thr + s.ki_throttle * k * err_e * dt
        thr = lim.throttle_ff(e_sp, v_sp) + s.k_throttle * k * err_e + cand
        lo, hi = lim.throttle_min, lim.throttle_max
        if thr > hi:
            thr = hi
            if err_e < 0:
                self._i_thr = cand
        elif thr < lo:
            thr = lo
            if err_e > 0:
                self._i_thr = cand
        else:
            self._i_thr = cand
        thr = thr + under * (hi - thr)
        # pitch: feed-forward of the balance rate set-point + PI on its error
        err_b = b_sp - b
        err_hp = w_h * (hdot_sp - hdot) / V  # the balance error's height and speed parts (err_b = err_hp + err_vp)
        err_vp = -w_v * (vdot_sp - self._vdot) / g
        cand = self._i_pitch + s.ki_pitch * err_b * dt
        theta = self.theta_trim + b_sp / max(w_h, 1.0) + s.k_pitch * err_hp + s.k_pitch_speed * err_vp + cand
        tm = self.theta_max
        if theta > tm:
            theta = tm
            if err_b < 0:
                self._i_pitch = cand
        elif theta < -tm:
            theta = -tm
            if err_b > 0:
                self._i_pitch = cand
        else:
            self._i_pitch = cand
        self.last = {"hdot_sp": hdot_sp, "vdot_sp": vdot_sp, "hdot": hdot, "vdot": self._vdot, "V": V,
                     "underspeed": under, "e_sp": e_sp, "e": e, "b_sp": b_sp, "b": b}  # fmt: skip
        return theta, thr


def _wrap(a: float) -> float:
    a = math.remainder(a, _TWO_PI)
    return a + _TWO_PI if a <= -math.pi else a


class TECSController:
    """A :class:`~fwctl.design.protocol.Controller`: TECS pitch and throttle, a course PI for the bank, through
    the attitude mode of a PID (``step_attitude``).

    Parameters
    ----------
    pid : PIDController
        Its inner loops (roll, pitch, yaw damper) fly the attitude commands; its course gains close the course loop.
    tecs : TECS
    """

    def __init__(self, pid: Any, tecs: TECS) -> None:
        if not hasattr(pid, "step_attitude"):
            raise ValueError(f"TECS needs a controller with an attitude-command mode (step_attitude: the PID), got "
                             f"{getattr(pid, 'name', type(pid).__name__)!r}")  # fmt: skip
        if abs(pid.dt - tecs.dt) > 1e-12:
            raise ValueError(f"TECS dt {tecs.dt} s differs from the PID's {pid.dt} s")
        self.pid, self.tecs = pid, tecs
        self.dt = float(pid.dt)
        self.name = f"{pid.name}+tecs"
        g = pid.gains
        self._kp, self._ki = float(g.kp_chi), float(g.ki_chi)
        self._phi_max = tecs.phi_max
        self._ff_bank = 0.0
        self.reset()

    def set_course_prefilter(self, on: bool) -> None:
        """Accepted for a path-following guidance (:class:`fwctl.sim.mission.MissionController`): TECS's course
        loop has no reference prefilter, so there is nothing to bypass."""

    def set_bank_feedforward(self, phi: float) -> None:
        """The turn's bank [rad] added to the course loop's bank command (a path-following guidance sets it each
        sample: :func:`fwctl.guidance.bank_feedforward`), as the PID's ``ff_bank``.

        Raises
        ------
        ValueError
            If ``phi`` is not finite.
        """
        phi = float(phi)
        if not math.isfinite(phi):
            raise ValueError(f"the bank feed-forward must be finite, got {phi!r} rad")
        self._ff_bank = phi

    def reset(self, t0: float = 0.0) -> None:
        """Reset the PID, TECS and the course integrator."""
        self.pid.reset(t0)
        self.tecs.reset(t0)
        self._i_chi = 0.0
        self._steps = 0
        self._thr_stop = 0
        self._under = 0

    def stats(self) -> dict[str, Any]:
        """The PID's counters, the fraction of samples with the TECS throttle on a stop and with the underspeed
        protection acting."""
        out = dict(self.pid.stats())
        out["tecs_throttle_on_stop"] = self._thr_stop / max(self._steps, 1)
        out["tecs_underspeed"] = self._under / max(self._steps, 1)
        return out

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inputs (NU,) for observation ``y`` and reference ``ref`` (altitude, course, airspeed, sideslip)."""
        e = _wrap(float(ref[Ref.COURSE]) - float(y[Obs.CHI]))
        cand = self._i_chi + e * self.dt
        phi_c = self._ff_bank + self._kp * e + self._ki * cand
        pm = self._phi_max
        if -pm < phi_c < pm:
            self._i_chi = cand
        phi_c = min(max(phi_c, -pm), pm)
        theta_c, thr = self.tecs.step(t, y, float(ref[Ref.ALTITUDE]), float(ref[Ref.AIRSPEED]))
        u = self.pid.step_attitude(t, y, phi_c, theta_c, ref)
        u[Ctrl.THROTTLE] = thr
        self._steps += 1
        lim = self.tecs.limits
        self._thr_stop += thr <= lim.throttle_min or thr >= lim.throttle_max
        self._under += self.tecs.last["underspeed"] > 0.0
        return u


class TECSAttitudeController:
    """A :class:`~fwctl.design.protocol.Controller`: TECS pitch and throttle into the attitude-command mode of the
    LQR or the linear MPC (``step_pitch``); their own lateral loops fly the course.

    The inner design tracks the pitch command with the elevator on the pitch attitude and rate
    (:data:`fwctl.design.linear_common.LON_PITCH`, :func:`fwctl.design.linear_common.attitude_subsystem`), on the
    same servo- and delay-augmented model as its default design, and passes TECS's throttle through its position and
    rate limits; course and sideslip are its default mode's (the LQR's bank-limited course loop, the MPC's course
    tracking). ``--longitudinal tecs`` thus changes only the longitudinal axis.

    Parameters
    ----------
    inner : LQRController or MPCController
        The attitude-command design (``make_controller(..., longitudinal="attitude")``).
    tecs : TECS
    """

    def __init__(self, inner: Any, tecs: TECS) -> None:
        if not (hasattr(inner, "step_pitch") and (getattr(inner, "attitude", False)
                                                  or getattr(getattr(inner, "gains", None), "attitude", False))):
            raise ValueError(f"TECS needs an attitude-command design (step_pitch: the LQR or MPC built with "
                             f"longitudinal='attitude'), got {getattr(inner, 'name', type(inner).__name__)!r}")
        if abs(inner.dt - tecs.dt) > 1e-12:
            raise ValueError(f"TECS dt {tecs.dt} s differs from the inner controller's {inner.dt} s")
        self.inner, self.tecs = inner, tecs
        self.dt = float(inner.dt)
        self.name = f"{inner.name}+tecs"
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        """Reset the inner controller and TECS."""
        self.inner.reset(t0)
        self.tecs.reset(t0)
        self._steps = 0
        self._thr_stop = 0
        self._under = 0

    def stats(self) -> dict[str, Any]:
        """The inner controller's counters, the fraction of samples with the throttle on a stop and with the
        underspeed protection acting."""
        out = dict(self.inner.stats())
        out["tecs_throttle_on_stop"] = self._thr_stop / max(self._steps, 1)
        out["tecs_underspeed"] = self._under / max(self._steps, 1)
        return out

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inputs (NU,) for observation ``y`` and reference ``ref`` (altitude, course, airspeed, sideslip)."""
        theta_c, thr = self.tecs.step(t, y, float(ref[Ref.ALTITUDE]), float(ref[Ref.AIRSPEED]))
        u = self.inner.step_pitch(t, y, ref, theta_c, thr)
        self._steps += 1
        lim = self.tecs.limits
        self._thr_stop += thr <= lim.throttle_min or thr >= lim.throttle_max
        self._under += self.tecs.last["underspeed"] > 0.0
        return u


#: The controllers TECS flies (``--longitudinal tecs``).
TECS_CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc")


def make_tecs_controller(ac: Aircraft, tp: TrimPoint, lin: Any = None, *, dt: float | None = None,
                         controller: str = "pid", model: Any = None, delay_compensation: bool = False
                         ) -> TECSController | TECSAttitudeController:  # fmt: skip
    """``controller`` (designed at ``tp`` with the aircraft file's ``[design.<controller>]``) under TECS
    (``[design.tecs]``): the PID through its attitude mode, the LQR and MPC through their attitude-command designs.

    The signature is a controller factory's (``factory(aircraft, trim, lin)``); ``lin`` is unused (the linear
    designs use :func:`fwctl.design.registry.design_model` of the trim, as without TECS). ``dt`` defaults to the
    controller's (:data:`fwctl.design.registry.DEFAULT_DT`); ``model`` (a :class:`fwctl.model.dynamics.Model`)
    and ``delay_compensation`` are passed to :func:`fwctl.design.registry.make_controller`.

    Raises
    ------
    ValueError
        For a controller not in :data:`TECS_CONTROLLERS` (the message lists them).
    """
    from fwctl.design.registry import DEFAULT_DT, make_controller

    if controller not in TECS_CONTROLLERS:
        raise ValueError(f"TECS flies the pitch loop of {', '.join(TECS_CONTROLLERS)}; {controller!r} has no "
                         "attitude-command mode")  # fmt: skip
    dt = DEFAULT_DT[controller] if dt is None else float(dt)
    law = TECS(ac, tp, tecs_settings(ac), dt=dt)
    if controller == "pid":
        from fwctl.design.pid import PIDController
        from fwctl.design.pid_design import design_pid

        return TECSController(PIDController(ac, tp, design_pid(ac, tp, dt=dt), dt=dt), law)
    inner = make_controller(controller, ac, tp, model=model, dt=dt, longitudinal="attitude",
                            delay_compensation=delay_compensation)  # fmt: skip
    return TECSAttitudeController(inner, law)


def make_tecs_lqr(ac: Aircraft, tp: TrimPoint, lin: Any = None) -> TECSAttitudeController:
    """The LQR under TECS (a controller factory: :func:`make_tecs_controller` with ``controller="lqr"``)."""
    return cast(TECSAttitudeController, make_tecs_controller(ac, tp, lin, controller="lqr"))


def make_tecs_mpc(ac: Aircraft, tp: TrimPoint, lin: Any = None) -> TECSAttitudeController:
    """The linear MPC under TECS (a controller factory: :func:`make_tecs_controller` with ``controller="mpc"``)."""
    return cast(TECSAttitudeController, make_tecs_controller(ac, tp, lin, controller="mpc"))


def make_tecs_lqr_delayed(ac: Aircraft, tp: TrimPoint, lin: Any = None) -> TECSAttitudeController:
    """:func:`make_tecs_lqr` designed for one sample of computation delay (``delay_compensation=True``: what the
    comparison flies with its computation delay)."""
    return cast(TECSAttitudeController, make_tecs_controller(ac, tp, lin, controller="lqr", delay_compensation=True))


def make_tecs_mpc_delayed(ac: Aircraft, tp: TrimPoint, lin: Any = None) -> TECSAttitudeController:
    """:func:`make_tecs_mpc` predicting one sample ahead (``delay_compensation=True``: what the comparison flies
    with its computation delay)."""
    return cast(TECSAttitudeController, make_tecs_controller(ac, tp, lin, controller="mpc", delay_compensation=True))
