"""Successive-loop-closure PID autopilot (docs/seed-notes.md sections 2.8, 5 and 6.4; Beard & McLain ch. 6).

Design (:func:`~fwctl.design.pid_design.design_pid` and :class:`~fwctl.design.pid_design.PIDDesign`, in
:mod:`fwctl.design.pid_design`) and runtime (:class:`PIDController`, this module) are split. The gains follow from
the seed 002 transfer-function coefficients at a trim (:func:`fwctl.model.transfer.tf_coefficients`), so the same
``PIDDesign`` settings tune any aircraft at any trim. The runtime law is written once, over ``ops``, in
:mod:`fwctl.design.pid_law`; this module derives its per-sample constants from the gains and runs it as one
compiled CasADi function (the default; without a C compiler, or with ``compiled=False``, the same function
interpreted by CasADi).

Loops (all angles in radians, deviations ``*`` from trim fed forward)::

    roll       delta_a = delta_a* + kp_phi (phi_c - phi) - kd_phi phi_dot + ki_phi int(phi_m - phi)
    course     phi_c   = phi* + kp_chi e_chi + ki_chi int(e_chi),      e_chi wrapped to (-pi, pi]
    yaw damper delta_r = delta_r* + k_ari (delta_a - delta_a*) + k_r (r - r_lowpass)    (washout, default)
    sideslip   delta_r = delta_r* + k_ari (delta_a - delta_a*) + kp_beta e_beta + ki_beta int(e_beta)
    pitch      delta_e = delta_e* + kp_theta (theta_c - theta) - kd_theta theta_dot
    altitude   theta_c = theta* + kp_h e_h + ki_h int(e_h) - kd_h h_dot        (h_dot: kinematic vertical speed)
    V (pitch)  theta_c = theta* + kp_V2 e_V + ki_V2 int(e_V)
    V (thr.)   delta_t = LP_t[delta_t* + kp_V e_V + ki_V int(e_V)]

The derivative paths (``phi_dot``, ``theta_dot`` and the yaw damper's ``r``) read the body rates through a
first-order roll-off of corner ``w_rolloff`` and the throttle passes a first-order low-pass ``LP_t`` of corner
``w_throttle`` (:class:`~fwctl.design.pid_design.PIDGains`; ``inf``: none, as in the textbook design). Every
integrator stops while the surface it drives sits on a position or rate limit (the law models each surface as
its command followed at the actuator's rate limit).

The altitude state machine of Beard & McLain (fig. 6.21, without the take-off zone): more than
``h_hold`` below the command (climb zone) full throttle and airspeed with pitch; more than ``h_hold``
above (descend zone) minimum throttle and airspeed with pitch; otherwise (hold zone) altitude with pitch
and airspeed with throttle. Zone changes are bumpless (the new integrator is back-calculated so that the
commands stay continuous); ``h_hold = inf`` gives the hold zone everywhere.

Notes
-----
Sign conventions (see :mod:`fwctl.model.state`): every gain takes the sign of its plant coefficient,
so the laws above hold for any sign of the control derivatives. Two laws depart from the seed's text:

* roll: the seed writes ``delta_a = kp E - kd D`` with ``D`` the difference of the error ``E``. For a
  constant command ``D = -phi_dot``, so ``-kd D = +kd phi_dot`` would be positive rate feedback. The
  law here is Beard & McLain's ``-kd phi_dot`` (eq. 6.6), i.e. ``kp E + kd D``.
* sideslip: the seed writes ``delta_r = -kp E - ki I``. Positive rudder gives a positive side force
  (and a negative yawing moment), both of which raise beta, so ``a_beta2 > 0``; with the gains of
  Beard & McLain (2nd ed. eq. 6.15), which carry the sign of ``a_beta2``, the stabilizing law is
  ``+kp E + ki I`` (it reduces to their ``-kp beta - ki int(beta)`` for ``beta_c = 0``).

The pitch law ``kp E + kd D`` of the seed is kept (with ``D = -theta_dot``); its gains are negative
because ``a_theta3 < 0`` (positive elevator is nose down). The derivative terms use the Euler-angle
rates computed from the measured body rates (``phi_dot = p + (q sin phi + r cos phi) tan theta``,
``theta_dot = q cos phi - r sin phi``): they are the variables of the seed 002 transfer functions, do
not kick on command steps (unlike the seed's error difference), and vanish in a steady turn (unlike q).

The roll integrator acts on the error to a reference model of the designed roll loop (so it trims out
steady rolling moments without changing the command response); while the aileron saturates the integrator
is frozen and the model re-synchronised to the aircraft. The bank command from the course loop is
slew-rate limited (``phi_rate_max``). The yaw-damper gain comes from a root-locus sweep on the linear
lateral model with the washout but without the interconnect and the roll loop.

Outer PI loops are two-degree-of-freedom: their command passes a first-order prefilter whose pole
equals the PI zero ``ki / kp``, so the predicted command responses are pure second-order ones with the
design's damping (no zero-induced overshoot). ``PIDDesign(prefilter=False)`` gives the plain PI loops. A path
guidance, which closes its own loop around smooth course commands, turns the course prefilter alone off
(:meth:`PIDController.set_course_prefilter`) and feeds the turn's bank forward
(:meth:`PIDController.set_bank_feedforward`).
The derivative gains are clamped to zero when the plant's own damping already exceeds the design's
(large ``a_phi1``); :func:`predicted_response` reports the poles of the gains actually used.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from fwctl.design import pid_law
from fwctl.design.airspeed_filter import AirspeedFilter, AirspeedFilterSettings
from fwctl.design.envelope import envelope
from fwctl.design.pid_law import PIDState, roll_loop_denominator
from fwctl.design.schedule import SURFACES
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, Ctrl, X
from fwctl.model.trim import TrimPoint

if TYPE_CHECKING:
    from fwctl.design.pid_design import PIDGains

__all__ = ["PIDController", "ZONE_NAMES"]

#: Names of the altitude zones of :attr:`PIDState.zone <fwctl.design.pid_law.PIDState.zone>`.
ZONE_NAMES = {-1: "descend", 0: "hold", 1: "climb"}


class PIDController:
    """Runtime cascade autopilot with the gains of :func:`~fwctl.design.pid_design.design_pid` (a ``Controller``).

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
        The complementary airspeed filter of the airspeed loops (default its defaults; ``omega = inf``: raw
        airspeed).
    compiled : bool
        Run the law (:mod:`fwctl.design.pid_law`) as compiled C (default; CasADi's interpreter when there is no
        C compiler); ``False``: interpreted by CasADi (no compilation; the same numbers, a few times slower).
    scheduled : bool
        Scale the inner loops by the airspeed as PX4 and ArduPilot do (:func:`fwctl.design.pid_law.airspeed_scaling`):
        their gains by ``(V*/V)^2`` and the trim surface deflections by ``V*/V``, ``V*`` the trim airspeed of ``tp``
        [m/s] and ``V`` the filtered airspeed clipped to the envelope's band ``[Va_min, Va_max]``. Off (default),
        the law is the unscheduled one, to the last bit.
    scaled_surfaces : tuple of str
        With ``scheduled``, the surfaces whose loops are scaled, among ``"elevator"``, ``"aileron"``, ``"rudder"``
        (default all three).
    climb_feedforward : float
        The climb-rate feed-forward to the throttle, ``d(delta_t) / d(h_dot)`` [1/(m/s)]
        (:func:`fwctl.design.climb_feedforward.climb_throttle_gain`): in the altitude-hold zone the throttle's
        feed-forward grows by it times the rate of the prefiltered altitude reference. 0 (default): none, the law
        without it to the last bit (the scheduled gain table, :mod:`fwctl.design.schedule_pid`, flies it at every
        point).

    Notes
    -----
    ``step(t, y, ref)`` takes ``y`` (NOBS,) in the :class:`~fwctl.model.state.Obs` layout and ``ref``
    (NREF,) in the :class:`~fwctl.design.protocol.Ref` layout (altitude [m], course [rad], airspeed
    [m/s], sideslip [rad]) and returns absolute inputs (NU,) clipped to the actuator limits. Filters
    start at the first observation after :meth:`reset`. Actuator rate limits are not applied here.

    The law keeps the state in a vector (:data:`fwctl.design.pid_law.STATE`); :attr:`state` is a readable
    copy. Controllers deepcopy and pickle (a copy continues identically).
    """

    name = "pid"

    def __init__(
        self,
        ac: Aircraft,
        tp: TrimPoint,
        gains: PIDGains,
        dt: float = 0.01,
        *,
        airspeed_filter: AirspeedFilterSettings | None = None,
        compiled: bool = True,
        scheduled: bool = False,
        scaled_surfaces: tuple[str, ...] = SURFACES,
        climb_feedforward: float = 0.0,
    ) -> None:
        if not (isinstance(climb_feedforward, int | float) and math.isfinite(climb_feedforward)):
            raise ValueError(f"climb_feedforward must be a finite throttle per vertical speed [1/(m/s)], got "
                             f"{climb_feedforward!r}")  # fmt: skip
        self._ff_t_hdot = float(climb_feedforward)
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite sample period [s], got {dt!r}")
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
        self._a_chi_design = self._pre[0]  # the course prefilter as designed (set_course_prefilter restores it)
        self._ff_bank = 0.0  # the turn's bank feed-forward [rad] (set_bank_feedforward)
        self._a_wo = 1.0 - math.exp(-g.p_wo * self.dt)

        def low_pass(w: float) -> float:  # blend factor of a first-order low-pass of corner w [rad/s] (inf: none)
            return 1.0 if not math.isfinite(w) else 1.0 - math.exp(-w * self.dt)

        self._a_d, self._a_t = low_pass(g.w_rolloff), low_pass(g.w_throttle)
        self._du = tuple(float(r) * self.dt for r in env.actuators.rate_max)  # rate limits per sample
        x = [float(v) for v in tp.x]  # the trim's kinematic vertical speed (the altitude damping's reference)
        self._hdot = x[X.U] * math.sin(x[X.THETA]) - (x[X.V] * math.sin(x[X.PHI]) + x[X.W] * math.cos(x[X.PHI])) * (
            math.cos(x[X.THETA]))  # fmt: skip
        den = roll_loop_denominator(g)  # roll reference model, exact zero-order-hold discretization
        Ac = np.array([[0.0, 1.0], [-den[2], -den[1]]])
        Md = expm(np.block([[Ac, np.array([[0.0], [den[2]]])], [np.zeros((1, 3))]]) * self.dt)
        self._roll_model = tuple(float(v) for v in (Md[0, 0], Md[0, 1], Md[1, 0], Md[1, 1], Md[0, 2], Md[1, 2]))
        self._yaw_damper = dsg.rudder == "yaw_damper"
        self._dphi_max = dsg.phi_rate_max * self.dt
        self._phi_max, self._theta_max = float(env.phi_max), float(env.theta_max)
        self._h_hold = float(dsg.h_hold)
        if bad := [s for s in scaled_surfaces if s not in SURFACES]:
            raise ValueError(f"scaled_surfaces: unknown surface(s) {bad}; valid: {', '.join(SURFACES)}")
        self.scheduled = bool(scheduled)
        self.scaled_surfaces = tuple(s for s in SURFACES if s in scaled_surfaces) if self.scheduled else ()
        self._sched = (*(float(s in self.scaled_surfaces) for s in SURFACES), float(tp.Va), float(env.Va_min),
                       float(env.Va_max))  # fmt: skip
        self.airspeed_filter = AirspeedFilter(self.dt, airspeed_filter)  # its settings and coefficients
        self._va_filter = self.airspeed_filter.settings.enabled
        self.compiled = bool(compiled)
        self._bind(None)

    # -- the law: constants, buffers, state vector -----------------------------------------------------
    def law_constants(self) -> dict[str, float]:
        """The constants of the law (:data:`fwctl.design.pid_law.CONSTS` names): gains, trim feed-forward [rad],
        actuator and attitude limits, filter coefficients and mode switches, as :mod:`fwctl.design.pid_law`
        reads them (the analysis linearizes the law at them)."""
        g, f = self.gains, self.airspeed_filter
        val = {"ff_e": self._ff[0], "ff_a": self._ff[1], "ff_r": self._ff[2], "ff_t": self._ff[3],
               "ff_phi": self._ff[4], "ff_theta": self._ff[5], "phi_max": self._phi_max, "theta_max": self._theta_max,
               "dphi": self._dphi_max, "h_hold": self._h_hold, "dt": self.dt, "a_wo": self._a_wo,
               "yaw_damper": float(self._yaw_damper), "va_filter": float(self._va_filter), "va_a": f.blend,
               "va_n_avg": float(f.startup_samples), "zero": 0.0, "a_d": self._a_d, "a_t": self._a_t,
               "ff_hdot": self._hdot, "ff_bank": self._ff_bank, "ff_t_hdot": self._ff_t_hdot}  # fmt: skip
        val |= dict(zip(("sched_e", "sched_a", "sched_r", "va_trim", "va_lo", "va_hi"), self._sched, strict=True))
        val |= {f"du_{k}": v for k, v in zip("eart", self._du, strict=True)}
        val |= {f"lo_{k}": v for k, v in zip("eart", self._umin, strict=True)}
        val |= {f"hi_{k}": v for k, v in zip("eart", self._umax, strict=True)}
        val |= {f"a_{k}": v for k, v in zip(("chi", "beta", "h", "V2", "V"), self._pre, strict=True)}
        val |= {f"m{i}": v for i, v in enumerate(self._roll_model)}
        return {k: float(val[k]) if k in val else float(getattr(g, k)) for k in pid_law.CONSTS}

    def _bind(self, sv: NDArray[np.float64] | None) -> None:
        """Buffers of the law's functions: two alternating state vectors (``sv`` or a fresh one current)."""
        step_fn, att_fn = self._functions()
        self._cb = self._constants_vector()
        ns = pid_law.NS + len(pid_law.SCHEDULE_STATES) * self._gain_table
        self._S = (np.zeros(ns), np.zeros(ns))
        self._cur = 0
        self._yb, self._rb, self._ab = np.zeros(NOBS), np.zeros(4), np.zeros(2)
        self._ub, self._fb = np.zeros(NU), np.zeros(1)
        self._i_ff_bank = pid_law.CONSTS.index("ff_bank")
        self._flag = memoryview(self._fb)
        self._evals: list[list[Any]] = [[], []]
        for fn, ins, evals in ((step_fn, (self._yb, self._rb), self._evals[0]),
                               (att_fn, (self._yb, self._rb, self._ab), self._evals[1])):  # fmt: skip
            for src in (0, 1):
                buf, ev = fn.buffer()
                for i, arr in enumerate((self._S[src], *ins, self._cb)):
                    buf.set_arg(i, memoryview(arr))
                for i, arr in enumerate((self._ub, self._S[src ^ 1], self._fb)):
                    buf.set_res(i, memoryview(arr))
                evals.append((buf, ev))
        self._step_ev = (self._evals[0][0][1], self._evals[0][1][1])
        self._bound: list[list[Any]] = [[self._yb, self._rb, self._ub], [self._yb, self._rb, self._ub]]  # y, ref, u
        self._seen: list[list[Any]] = [[None, None], [None, None]]  # the inputs of the last call per parity
        self._y_mv, self._r_mv = memoryview(self._yb), memoryview(self._rb)
        self._att_ev = (self._evals[1][0][1], self._evals[1][1][1])
        if sv is None:
            self._S[0][pid_law.STATE.index("first")] = 1.0
        else:
            self._S[0][:] = sv

    #: Whether the law is the gain table's (:mod:`fwctl.design.schedule_pid`: its state has the scheduling variables).
    _gain_table = False

    def _functions(self) -> tuple[Any, Any]:
        """The law's ``(step, attitude)`` functions (:func:`fwctl.design.pid_law.pid_functions`)."""
        return pid_law.pid_functions(self.compiled)

    def _constants_vector(self) -> NDArray[np.float64]:
        """The law's constants vector (:data:`fwctl.design.pid_law.CONSTS` layout)."""
        c = self.law_constants()
        return np.array([c[k] for k in pid_law.CONSTS])

    _RUNTIME = frozenset(("_S", "_cur", "_yb", "_rb", "_ab", "_ub", "_fb", "_cb", "_flag",
                          "_evals", "_step_ev", "_att_ev", "_bound", "_seen", "_y_mv",
                          "_r_mv"))  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        """Picklable state (the law's buffers are rebuilt by :meth:`__setstate__`)."""
        d = {k: v for k, v in self.__dict__.items() if k not in self._RUNTIME}
        d["_state_vector"] = self._S[self._cur].copy()
        return d

    def __setstate__(self, d: dict[str, Any]) -> None:
        """Restore from :meth:`__getstate__` (a copy continues the run identically)."""
        d = dict(d)
        sv = d.pop("_state_vector", None)
        self.__dict__.update(d)
        self._bind(sv)

    def state_vector(self) -> NDArray[np.float64]:
        """A copy of the law's state vector (:data:`fwctl.design.pid_law.STATE` layout, shape (NS,); a gain table's
        adds :data:`~fwctl.design.pid_law.SCHEDULE_STATES`)."""
        return self._S[self._cur].copy()

    @property
    def state(self) -> PIDState:
        """A copy of the runtime state (integrators, filters, zone, counters, the airspeed filter's wind)."""
        v = dict(zip(pid_law.STATE, self._S[self._cur][: pid_law.NS].tolist(), strict=True))
        ints = ("zone", "steps", "zone_changes", "phi_c_sat", "theta_c_sat")
        four = {"act": [v[f"act_{k}"] for k in "eart"], "lim": [int(v[f"lim_{k}"]) for k in "eart"]}
        kw = {k: (int(v[k]) if k in ints else v[k]) for k in PIDState.__dataclass_fields__ if k in v}
        return PIDState(**(kw | {"first": v["first"] == 1.0,
                                 "sat": [int(v[k]) for k in ("sat_e", "sat_a", "sat_r", "sat_t")],
                                 "zone_steps": [int(v[k]) for k in ("zone_descend", "zone_hold", "zone_climb")],
                                 "wind": (v["wind_n"], v["wind_e"], v["wind_d"])} | four))  # fmt: skip

    def reset(self, t0: float = 0.0) -> None:
        """Clear integrators, filters, zone and counters; the next step starts from trim.

        The airspeed filter restarts its start-up average (its wind estimate is overwritten by the first sample).
        """
        old = self._S[self._cur]
        new = np.zeros(old.size)
        for k in ("wind_n", "wind_e", "wind_d"):  # as AirspeedFilter.reset, which keeps the estimate
            i = pid_law.STATE.index(k)
            new[i] = old[i]
        new[pid_law.STATE.index("first")] = 1.0
        old[:] = new

    # -- path-following guidance: the course channel ----------------------------------------------------
    def set_course_prefilter(self, on: bool) -> None:
        """Pass course commands through the zero-cancelling course prefilter (``on``, as designed) or not.

        The prefilter (pole at the course PI's zero ``ki_chi / kp_chi``, a few seconds) shapes a pilot's course
        *step* into the design's second-order response. A path-following guidance closes its own loop around the
        course command, which is smooth; the prefilter's lag inside that loop costs cross-track error, so the
        guidance turns it off (:class:`fwctl.sim.mission.MissionController`) and feeds the turn forward instead
        (:meth:`set_bank_feedforward`). The other channels' prefilters are unchanged. Takes effect at the next step.
        """
        a = self._a_chi_design if on else 1.0
        self._pre = (a, *self._pre[1:])
        self._cb[pid_law.CONSTS.index("a_chi")] = a

    def set_bank_feedforward(self, phi: float) -> None:
        """Feed the bank ``phi`` [rad] of a path's turn forward into the course loop from the next step on.

        The course loop's bank command becomes ``phi* + phi + kp_chi e_chi + ki_chi int(e_chi)`` (clipped to the
        bank limit and slew-limited as before); 0 (the default, and the design's) gives the plain course loop.

        Raises
        ------
        ValueError
            ``phi`` is not a finite number.
        """
        if not (isinstance(phi, int | float) and math.isfinite(phi)):
            raise ValueError(f"the bank feed-forward must be a finite angle [rad], got {phi!r}")
        self._ff_bank = float(phi)
        self._cb[self._i_ff_bank] = self._ff_bank

    def discrete_coefficients(self) -> dict[str, Any]:
        """The per-sample filter coefficients the runtime applies (among :meth:`law_constants`), by role.

        Returns
        -------
        dict
            ``prefilter``: blend factors ``a`` (``f += a (command - f)`` each sample) of the course,
            sideslip, altitude, airspeed-with-pitch and airspeed-with-throttle command prefilters (1.0 when a
            prefilter is off); ``washout``: the yaw-damper low-pass blend factor; ``roll_model``: the exact
            ZOH discretization ``(m00, m01, m10, m11, b0, b1)`` of the roll reference model
            ``(phi_m, phi_m_dot)``; ``yaw_damper``: whether the rudder loop is the yaw damper; ``rolloff`` and
            ``throttle``: the blend factors of the derivative roll-off and the throttle low-pass (1.0: off).
        """
        keys = ("course", "sideslip", "altitude", "airspeed_pitch", "airspeed_throttle")
        return {"prefilter": dict(zip(keys, self._pre, strict=True)), "washout": self._a_wo,
                "roll_model": self._roll_model, "yaw_damper": self._yaw_damper, "rolloff": self._a_d,
                "throttle": self._a_t}  # fmt: skip

    def stats(self) -> dict[str, Any]:
        """Step count, saturation fractions per input, command-limit fractions and altitude-zone usage."""
        s = self.state
        n = max(s.steps, 1)
        out: dict[str, Any] = {"steps": s.steps, "zone_changes": s.zone_changes, "zone": ZONE_NAMES[s.zone]}
        for i, nm in enumerate(("delta_e", "delta_a", "delta_r", "delta_t")):
            out[f"sat_{nm}"] = s.sat[i] / n
        out["sat_phi_c"], out["sat_theta_c"] = s.phi_c_sat / n, s.theta_c_sat / n
        for z, nm in ((-1, "descend"), (0, "hold"), (1, "climb")):
            out[f"zone_{nm}"] = s.zone_steps[z + 1] / n
        return out

    # -- runtime ---------------------------------------------------------------------------------------
    @staticmethod
    def _copy_in(v: Any, own: NDArray[np.float64], what: str) -> None:
        """Copy an input vector of any sequence type into the compiled law's buffer ``own``."""
        vl = v.tolist() if isinstance(v, np.ndarray) else [float(e) for e in v]
        if len(vl) != len(own):
            raise ValueError(f"{what} must have {len(own)} elements, got {len(vl)}")
        own[:] = vl

    def _load(self, y: Any, ref: Any) -> None:
        """Copy an observation and a reference into the compiled law's own input buffers."""
        self._copy_in(y, self._yb, "observation (Obs layout)")
        self._copy_in(ref, self._rb, "reference (Ref layout)")

    def _inputs(self, i: int, y: Any, ref: Any) -> None:
        """Make the compiled step of state parity ``i`` read ``y`` and ``ref``: in place, or copied in.

        An input passed again as the same object (the harness passes its two record views and the reference row
        held until the reference changes) that is a C-contiguous float64 vector is read in place from then on:
        a step then copies nothing. Any other input (a new array per call, as an estimator's output, a list) is
        copied into the controller's own buffer at each call (a memcpy for a float64 vector).
        """
        bound = self._bound[i]
        if y is not bound[0]:
            self._rebind(i, 0, y, self._yb, self._y_mv, NOBS, "observation (Obs layout)")
        if ref is not bound[1]:
            self._rebind(i, 1, ref, self._rb, self._r_mv, 4, "reference (Ref layout)")

    def _rebind(
        self, i: int, slot: int, v: Any, own: NDArray[np.float64], own_mv: memoryview, n: int, what: str
    ) -> None:
        """Input ``slot`` (0 observation, 1 reference) of the parity-``i`` step, for an object not bound to it: a
        float64 vector seen in the previous call is bound in place (~1 us, once); anything else is copied into
        the controller's own buffer ``own``, which is then what the step reads."""
        bound, seen, arg = self._bound[i], self._seen[i], slot + 1
        if v is seen[slot] and self._vector(v, n):
            self._evals[0][i][0].set_arg(arg, memoryview(v))
            bound[slot] = v
            return
        if bound[slot] is not own:
            self._evals[0][i][0].set_arg(arg, memoryview(own))
            bound[slot] = own
        seen[slot] = v
        try:
            own_mv[:] = memoryview(v)
        except (TypeError, ValueError):
            self._copy_in(v, own, what)

    @staticmethod
    def _vector(v: Any, n: int) -> bool:
        """Whether ``v`` can be read in place: a C-contiguous float64 array of shape (n,)."""
        return type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (n,) and v.flags.c_contiguous

    def _nonfinite(self, y: Any, what: str) -> ValueError:
        """The error of a NaN/inf input found by the compiled law (the observation is named first)."""
        yl = y.tolist() if isinstance(y, np.ndarray) else [float(v) for v in y]
        if not math.isfinite(sum(yl)):
            return ValueError("the observation contains NaN or inf")
        return ValueError(f"the {what} contains NaN or inf")

    def step(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """Inputs (NU,) for observation ``y`` (NOBS,) and reference ``ref`` (NREF,) at time ``t`` [s]."""
        i = self._cur
        b = self._bound[i]
        if y is not b[0] or ref is not b[1]:  # the harness passes the same two arrays run-long: nothing to do
            self._inputs(i, y, ref)
        if b[2] is not self._ub:
            self._output(i, self._ub)
        self._step_ev[i]()
        if self._flag[0]:  # NaN: a non-finite input (the state is left as it was)
            raise self._nonfinite(y, "reference")
        self._cur = i ^ 1
        return self._ub.copy()

    def step_into(self, t: float, y: NDArray[np.float64], ref: NDArray[np.float64], out: NDArray[np.float64]) -> None:
        """:meth:`step`, writing the inputs into ``out`` (C-contiguous float64, (NU,)) instead of a new array.

        The law writes into ``out`` directly (the harness passes its command buffer: no copy, no
        allocation); ``out`` is undefined after an exception.
        """
        i = self._cur
        b = self._bound[i]
        if y is not b[0] or ref is not b[1]:
            self._inputs(i, y, ref)
        if out is not b[2]:
            self._output(i, out)
        self._step_ev[i]()
        if self._flag[0]:
            raise self._nonfinite(y, "reference")
        self._cur = i ^ 1

    def _output(self, i: int, out: Any) -> None:
        """Make the compiled step of state parity ``i`` write its inputs into ``out`` (~1 us, once per buffer)."""
        if not (self._vector(out, NU) and out.flags.writeable):
            raise ValueError(f"step_into needs a writeable C-contiguous float64 array of shape ({NU},) for the "
                             f"inputs, got {type(out).__name__} {getattr(out, 'shape', '')}")  # fmt: skip
        self._evals[0][i][0].set_res(0, memoryview(out))
        self._bound[i][2] = out

    def step_attitude(
        self, t: float, y: NDArray[np.float64], phi_c: float, theta_c: float, ref: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Attitude-hold mode: inputs (NU,) for bank ``phi_c`` [rad] and pitch ``theta_c`` [rad] commands.

        The course and altitude loops are bypassed; throttle holds ``ref[Ref.AIRSPEED]`` and the rudder
        loop ``ref[Ref.SIDESLIP]`` as in the hold zone. The commands are clipped to the attitude limits
        but not slew-limited, so that the inner loops respond as designed (see :func:`predicted_response`).
        """
        self._load(y, ref)
        self._ab[0], self._ab[1] = phi_c, theta_c
        i = self._cur
        self._att_ev[i]()
        if self._flag[0]:
            raise self._nonfinite(y, "reference or the attitude command")
        self._cur = i ^ 1
        return self._ub.copy()
