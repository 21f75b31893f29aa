"""Flying a mission in the closed-loop harness: path manager + lateral guidance around any inner controller.

:class:`MissionController` satisfies the :class:`~fwctl.design.protocol.Controller` protocol, so the harness
(:func:`fwctl.sim.harness.run`) flies it unchanged: each sample it reads the position, the ground and air
velocities and the wind from the observation, advances the :class:`~fwctl.guidance.PathManager`, asks the
guidance law for a course command and steps the inner controller (PID, LQR, MPC, NMPC or a user's) with
the references of :class:`~fwctl.design.protocol.Ref`: the leg's altitude, the course command and the leg's
airspeed (raised by NPFG for its minimum ground speed). Three adaptations to course-tracking inner loops:

* the PID's course channel (a controller with ``set_course_prefilter`` and ``set_bank_feedforward``): its course
  prefilter, sized for a pilot's course steps (a few seconds of lag), is bypassed, since the guidance closes its
  own loop around the course command, and the turn is fed forward as a bank
  (:func:`fwctl.guidance.bank_feedforward` of the law's course rate);
* a course lead: the inner loop's course lag on a turning path is fed forward, ``chi_ref = chi_c + tau
  chi_dot_ff`` (``tau``: the time constant of a PID's course prefilter left on, which a type-2 course loop
  otherwise lags a course ramp by; 0 with the prefilter bypassed and for other controllers);
* an air-relative command (NPFG): the observation's course is replaced by the air-mass-relative course
  (the direction of the ground velocity minus the low-passed wind estimate, so that gusts do not enter it)
  and the reference is NPFG's; a ground course cannot be held by a course loop once the wind exceeds the
  airspeed.

With ``longitudinal="tecs"`` the inner controller is :class:`fwctl.design.tecs.TECSController`: pitch and
throttle from TECS, the PID in its attitude-command mode (``step_attitude``), the bank from a course PI with
the PID's gains; or :class:`fwctl.design.tecs.TECSAttitudeController`: the LQR or MPC in its attitude-command
design (``step_pitch``), the course flown by its own lateral loops.

:func:`fly_mission` builds the start trim (on the first leg, in the mission's steady wind), the scenario
and the controllers, flies the mission, and scores it (:class:`MissionResult`): cross-track RMS and maximum
per leg (true position; an orbit from its capture on), waypoints reached, ground speed minimum, NPFG's
bearing feasibility minimum, altitude and airspeed RMS. Verdicts: ``completed`` (the last waypoint reached
or the last orbit flown), ``incomplete`` (the time limit came first) or ``diverged`` (the harness stopped
the run: stall, ground, attitude; with the reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.envelope import envelope
from fwctl.design.protocol import Ref
from fwctl.design.registry import make_controller
from fwctl.guidance import Arc, GuidanceCommand, LateralGuidance, Leg, PathManager, build_path, make_guidance
from fwctl.guidance import bank_feedforward as _bank_feedforward
from fwctl.guidance import min_turn_radius as _min_radius
from fwctl.model.frames import mat_t_vec, mat_vec, rotation_body_to_ned
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, Obs, X
from fwctl.model.trim import TrimError, TrimPoint, trim
from fwctl.model.wind import WindField
from fwctl.sim.harness import Trajectory, model_for, run
from fwctl.sim.metrics import envelope_use, saturation
from fwctl.sim.mission_file import MissionFileError, MissionSpec, load_mission
from fwctl.sim.scenario import Reference, Scenario

__all__ = ["LONGITUDINAL", "MissionController", "MissionResult", "fly_mission", "mission_radius"]

#: Longitudinal outer loops (``--longitudinal``).
LONGITUDINAL: tuple[str, ...] = ("default", "tecs")

_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    a = math.remainder(a, _TWO_PI)
    return a + _TWO_PI if a <= -math.pi else a


def course_lead(controller: Any) -> float:
    """The course lead [s] fed forward for ``controller``: the time constant of the PID's course prefilter.

    A controller without ``discrete_coefficients`` (LQR, MPC, a user's) gets 0.
    """
    coef = getattr(controller, "discrete_coefficients", None)
    if coef is None:
        return 0.0
    a = float(coef()["prefilter"]["course"])
    if not 0.0 < a < 1.0:
        return 0.0
    return -float(controller.dt) / math.log(1.0 - a)


@dataclass
class _Log:
    t: list[float] = field(default_factory=list)
    leg: list[int] = field(default_factory=list)
    course: list[float] = field(default_factory=list)
    altitude: list[float] = field(default_factory=list)
    airspeed: list[float] = field(default_factory=list)
    feasibility: list[float] = field(default_factory=list)
    wind_n: list[float] = field(default_factory=list)
    wind_e: list[float] = field(default_factory=list)
    captured: list[bool] = field(default_factory=list)


class MissionController:
    """Path manager + guidance + inner controller, as one :class:`~fwctl.design.protocol.Controller`.

    Parameters
    ----------
    inner : Controller
        The inner controller (tracks altitude, course and airspeed references).
    legs : sequence of Leg
        The mission's legs (:func:`fwctl.guidance.build_path`).
    guidance : LateralGuidance
        The lateral law.
    va_max : float
        Ceiling of the airspeed reference [m/s].
    lead : float, optional
        Course lead [s] (default :func:`course_lead` of ``inner``, after the bypass of its course prefilter).
    course_prefilter : bool
        Keep the PID's course prefilter and fly without the bank feed-forward (the inner loop as designed for
        course steps; default ``False``: bypassed, the turn fed forward). The PID ``inner`` is switched in place.
    g : float
        Gravitational acceleration [m/s^2] of the bank feed-forward.
    wind_tau : float
        Time constant of the low-pass on the wind estimated from the observation [s].

    Attributes
    ----------
    manager : PathManager
    log : _Log
        Per sample: time, leg, the references sent, NPFG's feasibility, the wind estimate.
    finished_at : float
        Time the mission ended [s] (NaN while it goes on).
    """

    def __init__(
        self,
        inner: Any,
        legs: Any,
        guidance: LateralGuidance,
        *,
        va_max: float,
        lead: float | None = None,
        wind_tau: float = 3.0,
        longitudinal: Any = None,
        course_prefilter: bool = False,
        g: float = 9.81,
    ) -> None:
        self.inner = inner
        self.dt = float(inner.dt)
        self.name = f"{getattr(inner, 'name', type(inner).__name__)}+{guidance.name}"
        self.manager = PathManager(legs)
        self.guidance = guidance
        self.va_max = float(va_max)
        self._feedforward = not course_prefilter and all(
            hasattr(inner, k) for k in ("set_course_prefilter", "set_bank_feedforward"))  # fmt: skip
        if self._feedforward:
            inner.set_course_prefilter(False)
        self._g = float(g)
        self.lead = course_lead(inner) if lead is None else float(lead)
        self._a_wind = 1.0 - math.exp(-self.dt / wind_tau)
        self.reset(0.0)

    def reset(self, t0: float = 0.0) -> None:
        """Restart the mission at its first leg; reset the inner controller and the guidance."""
        self.inner.reset(t0)
        self.guidance.reset()
        self.manager.reset(t0)
        self.log = _Log()
        self.finished_at = math.nan
        self._wind: tuple[float, float] | None = None
        self._ref = np.zeros(4)
        self._y = np.zeros(NOBS)

    def stats(self) -> dict[str, Any]:
        """The inner controller's counters, and the waypoints reached."""
        out = dict(self.inner.stats()) if hasattr(self.inner, "stats") else {}
        out["waypoints_reached"] = len(self.manager.reached)
        return out

    def _velocities(self, y: NDArray[np.float64]) -> tuple[float, float, float, float]:
        """Ground and air velocity, north and east [m/s], from the observation."""
        Rm = rotation_body_to_ned(float(y[Obs.PHI]), float(y[Obs.THETA]), float(y[Obs.PSI]))
        vn, ve, _ = mat_vec(Rm, (float(y[Obs.U]), float(y[Obs.V]), float(y[Obs.W])))
        va, al, be = float(y[Obs.VA]), float(y[Obs.ALPHA]), float(y[Obs.BETA])
        ca, cb = math.cos(al), math.cos(be)
        an, ae, _ = mat_vec(Rm, (va * ca * cb, va * math.sin(be), va * math.sin(al) * cb))
        return vn, ve, an, ae

    def references(self, t: float, y: NDArray[np.float64]) -> tuple[NDArray[np.float64], GuidanceCommand, bool]:
        """The inner references (Ref layout) at one sample, the guidance command, and whether the observation's
        course must be the air-relative one."""
        pn, pe = float(y[Obs.PN]), float(y[Obs.PE])
        vn, ve, an, ae = self._velocities(y)
        wn, we = vn - an, ve - ae
        if self._wind is None:
            self._wind = (wn, we)
        else:
            a = self._a_wind
            self._wind = (self._wind[0] + a * (wn - self._wind[0]), self._wind[1] + a * (we - self._wind[1]))
        wnf, wef = self._wind
        was_finished = self.manager.finished
        leg, pp = self.manager.update(t, pn, pe)
        if self.manager.finished and not was_finished:
            self.finished_at = t
        va = float(y[Obs.VA])
        cmd = self.guidance.command(pp, pn, pe, vn, ve, wnf, wef, va, float(y[Obs.CHI]), self.dt)
        if self._feedforward:
            self.inner.set_bank_feedforward(_bank_feedforward(cmd, vn, ve, an, ae, g=self._g))
        va_ref = leg.airspeed
        if math.isfinite(cmd.airspeed):
            va_ref = max(va_ref, cmd.airspeed)
        va_ref = min(va_ref, self.va_max)
        r = self._ref
        r[Ref.ALTITUDE] = leg.altitude
        r[Ref.COURSE] = _wrap(cmd.course + self.lead * cmd.course_rate)
        r[Ref.AIRSPEED] = va_ref
        r[Ref.SIDESLIP] = 0.0
        lg = self.log
        lg.t.append(t)
        lg.leg.append(self.manager.index)
        lg.course.append(float(r[Ref.COURSE]))
        lg.altitude.append(leg.altitude)
        lg.airspeed.append(va_ref)
        lg.feasibility.append(cmd.feasibility)
        lg.wind_n.append(wnf)
        lg.wind_e.append(wef)
        lg.captured.append(self.manager.captured)
        if cmd.air_relative:
            self._y[:] = y
            self._y[Obs.CHI] = math.atan2(ve - wef, vn - wnf)  # air course against the low-passed wind
            return r, cmd, True
        return r, cmd, False

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inputs (NU,) for observation ``y`` (NOBS,); the harness's ``ref`` is ignored (the mission sets them)."""
        r, cmd, air = self.references(t, y)
        return self.inner.step(t, self._y if air else y, r)


def mission_radius(spec: MissionSpec, ac: Aircraft, va: float) -> float:
    """The fillet / Dubins radius [m]: the file's, else :func:`fwctl.guidance.min_turn_radius` at ``va`` in the
    mission's horizontal steady wind with the envelope's bank limit."""
    if spec.radius is not None:
        return spec.radius
    w = math.hypot(spec.steady_wind[0], spec.steady_wind[1])
    return _min_radius(va, envelope(ac).phi_max, w, g=ac.mass.g)


def _check_radii(spec: MissionSpec, ac: Aircraft, va: float) -> None:
    """A turn radius the aircraft cannot fly within its bank limit at the highest ground speed is an error naming
    the field (:func:`fwctl.guidance.min_turn_radius` with the whole bank limit)."""
    w = math.hypot(spec.steady_wind[0], spec.steady_wind[1])
    phi_max = envelope(ac).phi_max
    checks = [("radius", spec.radius, va)] if spec.radius is not None and spec.waypoints else []
    speeds = [wp.airspeed for wp in spec.waypoints if math.isfinite(wp.airspeed)]
    if checks and speeds:
        checks = [("radius", spec.radius, max([va, *speeds]))]
    checks += [(f"orbit[{i}].radius", o.radius, o.airspeed if math.isfinite(o.airspeed) else va)
               for i, o in enumerate(spec.orbits)]  # fmt: skip
    for fld, r, v in checks:
        r_min = _min_radius(v, phi_max, w, g=ac.mass.g, bank_fraction=1.0)
        if r is not None and r < r_min:
            raise MissionFileError(
                spec.source,
                fld,
                f"{r:g} m is below {ac.name}'s smallest turn radius {r_min:.0f} m "
                f"at {v:g} m/s in a {w:g} m/s wind (bank limit {math.degrees(phi_max):.0f} deg)",
            )


def _leg_length(leg: Leg, prev: tuple[float, float]) -> tuple[float, tuple[float, float]]:
    seg = leg.segment
    if isinstance(seg, Arc):
        return seg.radius * seg.sweep, prev
    end = (seg.end.rn, seg.end.re) if seg.end is not None else prev
    return math.hypot(end[0] - prev[0], end[1] - prev[1]), end


def _start_pose(spec: MissionSpec, legs: tuple[Leg, ...]) -> tuple[float, float, float]:
    """(north, east [m], course [rad]) of the start: the first waypoint on the first leg, or on the first orbit."""
    if spec.waypoints:
        w = spec.waypoints[0]
        return w.n, w.e, legs[0].segment.local(w.n, w.e).chi_p
    o = spec.orbits[0]
    n, e = o.center_n - o.radius, o.center_e  # the circle's south point, on its tangent
    return n, e, _wrap(math.pi + o.direction * math.pi / 2)


def start_trim(
    ac: Aircraft, va: float, altitude: float, wind: tuple[float, float, float], course: float, n: float, e: float
) -> TrimPoint:
    """The wings-level trim at ``va`` [m/s] and ``altitude`` [m] at (n, e) [m] on ``course`` [rad] in ``wind``.

    When the wind makes the course impossible to hold (a headwind or crosswind beyond the airspeed), the
    still-air trim is turned to head into the wind instead (the air-relative equilibrium is the same; the
    body velocity becomes ground-relative by adding the wind).
    """
    try:
        tp = trim(ac, va, altitude=altitude, wind=wind, course=course) if any(wind) else trim(
            ac, va, altitude=altitude)  # fmt: skip
        if not any(wind):
            tp = _turned(tp, course, wind)
    except TrimError:
        still = trim(ac, va, altitude=altitude)
        tp = _turned(still, math.atan2(-wind[1], -wind[0]), wind)
    x = tp.x.copy()
    x[X.PN], x[X.PE] = n, e
    return replace(tp, x=x)


def _turned(tp: TrimPoint, heading: float, wind: tuple[float, float, float]) -> TrimPoint:
    """A still-air wings-level trim turned to ``heading`` [rad] and flown in the steady ``wind`` [m/s]."""
    x = tp.x.copy()
    va_body = (float(x[X.U]), float(x[X.V]), float(x[X.W]))
    x[X.PSI] = heading
    Rm = rotation_body_to_ned(float(x[X.PHI]), float(x[X.THETA]), heading)
    wb = mat_t_vec(Rm, (float(wind[0]), float(wind[1]), float(wind[2])))
    x[X.U], x[X.V], x[X.W] = va_body[0] + wb[0], va_body[1] + wb[1], va_body[2] + wb[2]
    vn, ve, vd = mat_vec(Rm, (float(x[X.U]), float(x[X.V]), float(x[X.W])))
    xdot = tp.xdot.copy()
    xdot[X.PN], xdot[X.PE], xdot[X.PD] = vn, ve, vd
    return replace(tp, x=x, xdot=xdot, wind=np.asarray(wind, dtype=float))


@dataclass
class MissionResult:
    """A flown mission and its scores (SI units).

    Attributes
    ----------
    spec : MissionSpec
    aircraft, controller, guidance, longitudinal, estimator : str
    trajectory : Trajectory
        The run up to the mission's end (its ``ref`` the references the mission sent).
    legs : tuple of Leg
    manager_reached : dict
        Waypoint -> time reached [s].
    verdict, verdict_detail : str
    scores : dict
        The JSON layout of ``fwctl mission`` (see :meth:`to_json`).
    cross_track : ndarray
        True cross-track error per trajectory sample [m].
    leg_index : ndarray of int
        The leg flown at each trajectory sample.
    """

    spec: MissionSpec
    aircraft: str
    controller: str
    guidance: str
    longitudinal: str
    estimator: str
    trajectory: Trajectory
    legs: tuple[Leg, ...]
    verdict: str
    verdict_detail: str
    scores: dict[str, Any]
    cross_track: NDArray[np.float64]
    leg_index: NDArray[np.int64]

    def to_json(self) -> dict[str, Any]:
        """The ``fwctl mission --json`` layout (NaN as None)."""
        return _clean({"aircraft": self.aircraft, "controller": self.controller, "guidance": self.guidance,
                       "longitudinal": self.longitudinal, "mission": self.spec.name, "verdict": self.verdict,
                       **self.scores})  # fmt: skip


def _clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _rms(a: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(a**2))) if len(a) else math.nan


def fly_mission(
    ac: Aircraft,
    controller: str,
    mission: str | MissionSpec,
    *,
    guidance: str = "npfg",
    longitudinal: str = "default",
    estimator: str = "truth",
    steady_wind: tuple[float, float, float] | None = None,
    turbulence: str | None = None,
    seed: int = 0,
    duration: float | None = None,
) -> MissionResult:
    """Fly a mission (a shipped name, a file, or a parsed :class:`MissionSpec`) and score it.

    Parameters
    ----------
    ac : Aircraft
        Aircraft.
    controller : str
        Inner controller: a name of :data:`fwctl.design.registry.CONTROLLERS` or ``module:Factory``.
    mission : str or MissionSpec
        Mission name (:data:`fwctl.sim.mission_file.MISSIONS`), file, or spec.
    guidance : str
        ``vf``, ``l1`` or ``npfg``.
    longitudinal : str
        ``default`` (the inner controller's altitude and airspeed loops) or ``tecs``.
    estimator : str
        ``truth`` or ``ekf``.
    steady_wind : tuple of 3 float, optional
        Steady NED wind [m/s] overriding the file's.
    turbulence : str, optional
        Dryden level overriding the file's.
    seed : int
        Seed of the turbulence and the sensors.
    duration : float, optional
        Time limit [s] overriding the file's (default: 1.5x the path length at the expected ground speed,
        plus 30 s).

    Returns
    -------
    MissionResult
    """
    spec = mission if isinstance(mission, MissionSpec) else load_mission(mission, ac)
    if longitudinal not in LONGITUDINAL:
        raise ValueError(f"unknown longitudinal loop {longitudinal!r}; valid: {', '.join(LONGITUDINAL)}")
    env = envelope(ac)
    va = spec.start_va if spec.start_va is not None else ac.cruise.Va
    alt = spec.start_altitude if spec.start_altitude is not None else ac.cruise.altitude
    sw = tuple(float(v) for v in (spec.steady_wind if steady_wind is None else steady_wind))
    level = spec.turbulence if turbulence is None else turbulence
    spec = replace(spec, steady_wind=sw, turbulence=level)  # type: ignore[arg-type]
    _check_radii(spec, ac, va)
    legs = build_path(spec.waypoints, spec.orbits, spec.path, mission_radius(spec, ac, va), va)
    n0, e0, chi0 = _start_pose(spec, legs)
    tp = start_trim(ac, va, alt, sw, chi0, n0, e0)  # type: ignore[arg-type]
    if duration is None:
        duration = spec.duration
    if duration is None:
        total, prev = 0.0, (n0, e0)
        for leg in legs:
            ln, prev = _leg_length(leg, prev)
            total += ln
        vg = max(va - math.hypot(sw[0], sw[1]), 0.4 * va)
        duration = 1.5 * total / vg + 30.0
    wf = WindField.from_level(level, alt, steady_ned=sw, seed=seed, gusts=spec.gusts)  # type: ignore[arg-type]
    sc = Scenario(name=spec.name, aircraft=ac, trim=tp, reference=Reference(base=(alt, chi0, va, 0.0)), wind=wf,
                  duration=float(duration), seed=seed, description=spec.description, source=spec.source,
                  start_note="mission file")  # fmt: skip
    # designed at the still-air trim of the start condition (the same air-relative equilibrium): a design
    # linearized at the trim in a crosswind gets other gains (the PID's yaw damper: k_r 10 instead of 0.11 for
    # the Aerosonde in a 3 m/s east wind), though the aircraft's air-relative dynamics are the same
    tp_design = trim(ac, va, altitude=alt)
    if longitudinal == "tecs":
        from fwctl.design.tecs import TECS_CONTROLLERS, make_tecs_controller

        if controller not in TECS_CONTROLLERS:
            raise ValueError(f"--longitudinal tecs drives the pitch loop of an attitude-command mode "
                             f"({', '.join(TECS_CONTROLLERS)}), not {controller!r}")  # fmt: skip
        inner: Any = make_tecs_controller(ac, tp_design, controller=controller, model=model_for(ac))
    else:
        inner = make_controller(controller, ac, tp_design, model=model_for(ac))
    law = make_guidance(guidance, va_max=env.Va_max)
    mc = MissionController(inner, legs, law, va_max=env.Va_max, g=ac.mass.g)
    est = sens = None
    if estimator == "ekf":
        from fwctl.sim.estimator import make_estimator

        est, sens = make_estimator(ac, sc)
    elif estimator != "truth":
        raise ValueError(f"unknown estimator {estimator!r}; valid: truth, ekf")
    tr = run(sc, mc, estimator=est, sensors=sens)
    return _score(spec, ac, controller, guidance, longitudinal, estimator, tr, mc, legs)


def _score(
    spec: MissionSpec,
    ac: Aircraft,
    controller: str,
    guidance: str,
    longitudinal: str,
    estimator: str,
    tr: Trajectory,
    mc: MissionController,
    legs: tuple[Leg, ...],
) -> MissionResult:
    lg = mc.log
    lt = np.asarray(lg.t)
    finished = math.isfinite(mc.finished_at)
    t_end = mc.finished_at if finished else float(tr.t[-1])
    m = int(np.searchsorted(tr.t, t_end, side="right"))
    m = max(m, 1)
    idx = np.clip(np.searchsorted(lt, tr.t[:m], side="right") - 1, 0, len(lt) - 1)
    leg_i = np.asarray(lg.leg, dtype=np.int64)[idx]
    ref = np.column_stack([np.asarray(lg.altitude)[idx], np.asarray(lg.course)[idx], np.asarray(lg.airspeed)[idx],
                           np.zeros(m)])  # fmt: skip
    trc = replace(
        tr,
        t=tr.t[:m],
        x=tr.x[:m],
        y=tr.y[:m],
        u=tr.u[:m],
        u_cmd=tr.u_cmd[:m],
        ref=ref,
        wind=tr.wind[:m],
        yhat=None if tr.yhat is None else tr.yhat[:m],
        nees=None if tr.nees is None else tr.nees[:m],
    )
    x = trc.x
    xt = np.array([legs[k].segment.local(float(x[i, X.PN]), float(x[i, X.PE])).e for i, k in enumerate(leg_i)])
    captured = np.asarray(lg.captured, dtype=bool)[idx]
    legs_out = []
    for k in range(int(leg_i.max()) + 1 if len(leg_i) else 0):
        sel = (leg_i == k) & captured
        in_leg = leg_i == k
        if not in_leg.any():
            continue
        e = xt[sel]
        legs_out.append({"index": k, "kind": legs[k].kind, "cross_track_rms_m": _rms(e),
                         "cross_track_max_m": float(np.max(np.abs(e))) if len(e) else math.nan,
                         "duration_s": float(np.ptp(trc.t[in_leg])) + float(tr.t[1] - tr.t[0])})  # fmt: skip
    ok = captured
    h = -x[:, X.PD]
    vg = np.array([math.hypot(*mat_vec(rotation_body_to_ned(*x[i, [X.PHI, X.THETA, X.PSI]]),
                                        tuple(x[i, [X.U, X.V, X.W]]))[:2]) for i in range(m)])  # fmt: skip
    feas = np.asarray(lg.feasibility)
    feas_min = float(np.nanmin(feas)) if np.isfinite(feas).any() else math.nan
    n_wp = len(spec.waypoints)
    reached = sum(1 for w in mc.manager.reached if w < n_wp) if n_wp else 0
    sat = saturation(trc)
    if tr.diverged and (not finished or tr.t[-1] <= t_end):
        verdict, detail = "diverged", f"diverged at t = {tr.t[-1]:.1f} s: {tr.reason}"
    elif finished:
        verdict, detail = "completed", f"mission completed in {t_end:.1f} s"
    else:
        verdict, detail = "incomplete", (f"time limit {tr.t[-1]:.0f} s reached on leg {mc.manager.index} "
                                         f"({legs[mc.manager.index].kind})")  # fmt: skip
    scores = {
        "cross_track_rms_m": _rms(xt[ok]),
        "cross_track_max_m": float(np.max(np.abs(xt[ok]))) if ok.any() else math.nan,
        "altitude_rms_m": _rms(h - ref[:, 0]),
        "airspeed_rms_mps": _rms(trc.y[:, Obs.VA] - ref[:, 2]),
        "waypoints_reached": reached,
        "waypoints_total": n_wp,
        "duration_s": float(t_end),
        "ground_speed_min_mps": float(np.min(vg)),
        "bearing_feasibility_min": feas_min if guidance == "npfg" else None,
        "legs": legs_out,
        "metrics": {
            "verdict_detail": detail,
            "estimator": estimator,
            "orbits_flown": int(
                sum(
                    1
                    for k in range(len(legs))
                    if legs[k].kind == "orbit" and (k < mc.manager.index or (k == mc.manager.index and finished))
                )
            ),  # fmt: skip
            "orbits_total": len(spec.orbits),
            "saturation": sat,
            "throttle_on_stop_fraction": sat["delta_t"]["position"],
            "envelope": envelope_use(trc),
            "airspeed_min_mps": float(np.min(trc.y[:, Obs.VA])),
            "airspeed_max_mps": float(np.max(trc.y[:, Obs.VA])),
            "course_lead_s": mc.lead,
            "wind_steady_ned_mps": list(spec.steady_wind),
            "turbulence": spec.turbulence,
            "diverged": tr.diverged,
            "reason": tr.reason or None,
        },
    }
    return MissionResult(spec=spec, aircraft=ac.name, controller=controller, guidance=guidance,
                         longitudinal=longitudinal, estimator=estimator, trajectory=trc, legs=legs, verdict=verdict,
                         verdict_detail=detail, scores=scores, cross_track=xt, leg_index=leg_i)  # fmt: skip
