"""Design of the successive-loop-closure PID autopilot (docs/seed-notes.md section 5, Beard & McLain ch. 6).

:func:`design_pid` turns the seed 002 transfer-function coefficients at a trim
(:func:`fwctl.model.transfer.tf_coefficients`) and the aircraft-independent :class:`PIDDesign` settings
into frozen :class:`PIDGains`; :func:`predicted_response` gives the closed-loop poles, damping and step
response of every loop as designed (:class:`LoopResponse`). The control laws that apply the gains, and
their sign conventions, are described in :mod:`fwctl.design.pid`, whose runtime
:class:`~fwctl.design.pid.PIDController` consumes the gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from fwctl.design.envelope import envelope
from fwctl.design.pid_law import roll_loop_denominator
from fwctl.model.linearize import LinearModel
from fwctl.model.params import Aircraft
from fwctl.model.state import Ctrl
from fwctl.model.transfer import TFCoefficients, body_lateral_derivatives, tf_coefficients
from fwctl.model.trim import TrimPoint, sideslip_request, trim

__all__ = [
    "PIDDesign",
    "PIDDesignError",
    "PIDGains",
    "LoopResponse",
    "design_pid",
    "pid_design_for",
    "predicted_response",
    "roll_loop_denominator",
    "RUDDER_MODES",
    "METHODS",
    "INNER_BANDWIDTHS",
    "THROTTLE_DESIGNS",
]

RUDDER_MODES = ("sideslip", "yaw_damper")
#: Design methods: ``"closed-loop"`` (each loop sized on the loops it closes, servo and delay included: the
#: default) and ``"textbook"`` (the seeds' successive-loop-closure formulas on the reduced transfer functions).
METHODS = ("closed-loop", "textbook")
#: The inner closed loops' bandwidths the closed-loop method separates the outer loops from
#: (:attr:`PIDDesign.inner_bandwidth`).
INNER_BANDWIDTHS = ("-3dB", "lag-bounded")
#: The loop the closed-loop method sizes the airspeed-with-throttle PI on (:attr:`PIDDesign.throttle_design`).
THROTTLE_DESIGNS = ("pitch-loop", "altitude-loop")


class PIDDesignError(ValueError):
    """The trim's transfer functions cannot be closed by the requested loops (zero or ill-signed gain)."""


@dataclass(frozen=True, slots=True)
class PIDDesign:
    """Design choices of the successive loop closure (aircraft-independent defaults).

    Attributes
    ----------
    e_phi_max : float
        Roll error [rad] that saturates the aileron: kp_phi = delta_a_max / e_phi_max (B&M eq. 6.8).
    zeta_phi : float
        Roll-loop damping ratio [-].
    W_i_phi : float
        Roll integrator: ki_phi = kp_phi wn_phi / W_i_phi [-]. It integrates the error to the designed
        second-order response phi_m (a reference model driven by phi_c), so it removes the steady bank
        error of spiral and yaw-rate moments in turns without changing the nominal command response.
    phi_rate_max : float
        Slew-rate limit of the bank command from the course loop [rad/s]; keeps large course changes
        from saturating the aileron (which would wind the roll reference model ahead of the aircraft).
    W_chi : float
        Bandwidth separation roll / course [-]: wn_chi = wn_phi / W_chi.
    zeta_chi : float
        Course-loop damping ratio [-].
    rudder : str
        ``"yaw_damper"`` (washed-out yaw-rate feedback, the default, as in Beard & McLain's 2nd edition)
        or ``"sideslip"`` (the seed's PI sideslip hold). The sideslip hold coordinates turns better in
        calm air but feeds the gust-driven air-relative beta to the rudder: in moderate turbulence with
        the harness's rate limits it saturates the rudder and loses the aircraft (Cessna), while the
        yaw damper keeps the bank within a few degrees.
    interconnect : bool
        Aileron-rudder interconnect: feed ``k_ari (delta_a - delta_a*)`` forward to the rudder with
        ``k_ari = -C_n_delta_a / C_n_delta_r`` (body axes at the trim alpha), cancelling the aileron's
        yawing moment. It keeps the Cessna (C_n_delta_a = -0.053) within its bank limit at roll-in.
    ari_fraction : float
        Fraction of that cancelling gain the interconnect feeds [-] (1: full cancellation; less keeps the
        aileron-rudder coupling of the input sensitivity down where the full gain is large).
    e_beta_max : float
        Sideslip error [rad] that saturates the rudder: kp_beta = delta_r_max / e_beta_max.
    zeta_beta : float
        Sideslip-loop damping ratio [-].
    zeta_dutch_roll : float
        Yaw damper: target Dutch-roll damping ratio [-] on the linear lateral model.
    tau_washout : float
        Yaw damper washout time constant [s].
    e_theta_max : float
        Pitch error [rad] that saturates the elevator: kp_theta = delta_e_max / e_theta_max.
    zeta_theta : float
        Pitch-loop damping ratio [-].
    W_h, W_V2 : float
        Bandwidth separations pitch / altitude and pitch / airspeed-with-pitch [-].
    zeta_h, zeta_V2 : float
        Damping ratios of the altitude and airspeed-with-pitch loops [-].
    wn_V : float
        Natural frequency of the airspeed-with-throttle loop [rad/s].
    zeta_V : float
        Its damping ratio [-].
    h_hold : float
        Half width of the altitude hold zone [m]; ``inf`` disables the climb and descend zones.
    prefilter : bool
        Pass the outer-loop commands through the zero-cancelling first-order prefilters.
    method : str
        ``"closed-loop"`` (default) or ``"textbook"``: see :func:`design_pid`.
    separation : float
        Closed-loop method: bandwidth separation [-] of each outer loop from the inner loop it closes: the outer
        crossover is the inner closed loop's -3 dB bandwidth divided by ``separation``.
    servo_separation : float
        Closed-loop method: the inner (pitch and roll) crossovers stay below the servo's natural frequency divided by
        this [-] (no servo model: the sample rate's Nyquist frequency divided by it).
    pm_inner, pm_outer : float
        Closed-loop method: phase margins [rad] the pitch and roll loops and the altitude loop are designed to.
    pm_cascade : float
        Closed-loop method: the phase margin [rad] the pitch and roll loops keep with every outer loop closed: the
        altitude and course crossovers are lowered until the margins at ``delta_e`` and ``delta_a`` reach it (45 deg
        required; the default 50 deg leaves 5 deg for the plant's spread, more is needed where the perturbed
        aircraft's inner-loop margins spread further, e.g. the X8's roll loop on its near-singular inertia).
    gm_inner : float
        Closed-loop method: the gain margin factor [-] (> 1; 2: 6 dB) the pitch and roll loops keep on both sides of
        every phase crossover.
    W_i_outer : float
        Closed-loop method: the outer PI zeros (altitude, course) sit at the crossover divided by this [-].
    rolloff : float
        Closed-loop method: corner of the derivative roll-off, times the inner crossover [-] (the corner is stated
        in :attr:`PIDGains.w_rolloff`).
    throttle_corner : float
        Closed-loop method: corner of the throttle low-pass, times the airspeed loop's natural frequency ``wn_V``
        [-] (stated in :attr:`PIDGains.w_throttle`).
    inner_bandwidth : str
        Closed-loop method: the inner closed loops' bandwidth the outer crossovers are separated from:
        ``"-3dB"`` (default) or ``"lag-bounded"`` (the -3 dB frequency or, when higher, the frequency of 90 deg phase
        lag: a PD pitch loop's gain plateau near -3 dB makes the -3 dB frequency alone jump, see
        :func:`fwctl.design.pid_loops.closed_loop_design`).
    throttle_design : str
        Closed-loop method: the airspeed's response to the throttle the throttle PI is sized on: ``"pitch-loop"``
        (default: the pitch loop holding the attitude, the altitude loop open) or ``"altitude-loop"`` (the altitude
        and course loops closed as designed, re-sized as they are lowered). Where the elevator moves the airspeed
        strongly (the Cessna) the altitude loop's pitch changes are most of that response: a PI sized without them
        puts its zero too near the crossover and costs the throttle loop its margin in the cascade.
    """

    e_phi_max: float = math.radians(20.0)
    zeta_phi: float = 0.8
    W_i_phi: float = 10.0
    phi_rate_max: float = 1.0
    W_chi: float = 8.0
    zeta_chi: float = 0.9
    rudder: str = "yaw_damper"
    interconnect: bool = True
    ari_fraction: float = 1.0
    e_beta_max: float = math.radians(5.0)
    zeta_beta: float = 0.707
    zeta_dutch_roll: float = 0.5
    tau_washout: float = 2.0
    e_theta_max: float = math.radians(10.0)
    zeta_theta: float = 0.707
    W_h: float = 15.0
    zeta_h: float = 0.9
    W_V2: float = 15.0
    zeta_V2: float = 0.9
    wn_V: float = 0.5
    zeta_V: float = 0.9
    h_hold: float = 25.0
    prefilter: bool = True
    method: str = "closed-loop"
    separation: float = 4.0
    servo_separation: float = 4.0
    pm_inner: float = math.radians(55.0)
    pm_outer: float = math.radians(60.0)
    pm_cascade: float = math.radians(50.0)
    gm_inner: float = 2.0
    W_i_outer: float = 5.0
    rolloff: float = 4.0
    throttle_corner: float = 4.0
    inner_bandwidth: str = "-3dB"
    throttle_design: str = "pitch-loop"

    def __post_init__(self) -> None:
        positive = ("e_phi_max", "phi_rate_max", "e_beta_max", "e_theta_max", "tau_washout", "wn_V", "h_hold",
                    "rolloff", "throttle_corner", "ari_fraction")  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and not math.isnan(v)):
                raise ValueError(f"PIDDesign.{name} must be a positive number, got {v!r}")
        for name in ("zeta_phi", "zeta_chi", "zeta_beta", "zeta_dutch_roll", "zeta_theta", "zeta_h", "zeta_V2",
                     "zeta_V"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 < v <= 2):
                raise ValueError(f"PIDDesign.{name} must be a damping ratio in (0, 2], got {v!r}")
        for name in ("W_i_phi", "W_chi", "W_h", "W_V2", "separation", "servo_separation", "W_i_outer"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 1 < v < math.inf):
                raise ValueError(f"PIDDesign.{name} must be a finite bandwidth separation > 1, got {v!r}")
        if self.rudder not in RUDDER_MODES:
            raise ValueError(f"PIDDesign.rudder must be one of {RUDDER_MODES}, got {self.rudder!r}")
        if self.inner_bandwidth not in INNER_BANDWIDTHS:
            raise ValueError(f"PIDDesign.inner_bandwidth must be one of {INNER_BANDWIDTHS}, got "
                             f"{self.inner_bandwidth!r}")  # fmt: skip
        if self.throttle_design not in THROTTLE_DESIGNS:
            raise ValueError(f"PIDDesign.throttle_design must be one of {THROTTLE_DESIGNS}, got "
                             f"{self.throttle_design!r}")  # fmt: skip
        if self.method not in METHODS:
            raise ValueError(f"PIDDesign.method must be one of {METHODS}, got {self.method!r}")
        if not (isinstance(self.gm_inner, int | float) and 1 < self.gm_inner < math.inf):
            raise ValueError(f"PIDDesign.gm_inner must be a finite gain margin factor > 1, got {self.gm_inner!r}")
        for name in ("pm_inner", "pm_outer", "pm_cascade"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 < v < math.pi / 2):
                raise ValueError(f"PIDDesign.{name} must be a phase margin in (0, pi/2) rad, got {v!r}")


@dataclass(frozen=True, slots=True)
class PIDGains:
    """Frozen result of :func:`design_pid`.

    Gains in SI units and radians: ``kp_phi`` [-], ``kd_phi`` [s], ``ki_phi`` [1/s];
    ``k_ari`` [-] (aileron-rudder interconnect); ``kp_chi`` [-], ``ki_chi`` [1/s];
    ``kp_beta`` [-], ``ki_beta`` [1/s]; ``k_r`` [s], ``p_wo`` [1/s]; ``kp_theta`` [-], ``kd_theta`` [s];
    ``kp_h`` [rad/m], ``ki_h`` [rad/(m s)]; ``kp_V2`` [rad s/m], ``ki_V2`` [rad/m]; ``kp_V`` [s/m],
    ``ki_V`` [1/m]. ``K_theta_DC`` [-] is the DC gain of the pitch loop; ``wn_*`` [rad/s] the design
    natural frequencies; ``dutch_roll`` the Dutch-roll poles [1/s] of the linear lateral model with the
    rudder loop closed (yaw damper) or open (sideslip mode); ``tf`` the coefficients designed from.
    ``kd_h`` [rad s/m] is the altitude loop's vertical-speed damping, ``w_rolloff`` [rad/s] the corner of the
    derivative paths' first-order roll-off and ``w_throttle`` [rad/s] that of the throttle low-pass (``inf``: none);
    ``method`` the design method flown (:data:`METHODS`). The closed-loop method also states what it sized the
    loops on: ``wc`` the designed crossovers [rad/s] (``"theta"``, ``"phi"``: inner loops at ``delta_e``,
    ``delta_a``; ``"h"``, ``"chi"``: outer loops at ``theta_c``, ``phi_c``) and ``wb`` the -3 dB bandwidths [rad/s]
    of the closed inner loops ``theta / theta_c`` and ``phi / phi_c`` (servo and delay included); empty for the
    textbook method.
    """

    kp_phi: float
    kd_phi: float
    ki_phi: float
    k_ari: float
    kp_chi: float
    ki_chi: float
    kp_beta: float
    ki_beta: float
    k_r: float
    p_wo: float
    kp_theta: float
    kd_theta: float
    K_theta_DC: float
    kp_h: float
    ki_h: float
    kp_V2: float
    ki_V2: float
    kp_V: float
    ki_V: float
    wn_phi: float
    wn_chi: float
    wn_beta: float
    wn_theta: float
    wn_h: float
    wn_V2: float
    wn_V: float
    dutch_roll: tuple[complex, complex]
    tf: TFCoefficients
    design: PIDDesign
    kd_h: float = 0.0
    w_rolloff: float = math.inf
    w_throttle: float = math.inf
    method: str = "textbook"
    wc: dict[str, float] = field(default_factory=dict)
    wb: dict[str, float] = field(default_factory=dict)


def _sign(v: float, what: str) -> float:
    if not (math.isfinite(v) and v != 0.0):
        raise PIDDesignError(f"{what} is {v}: the loop has no control authority at this trim")
    return 1.0 if v > 0 else -1.0


def _headroom(ac: Aircraft, tp: TrimPoint, i: int) -> float:
    act, u = envelope(ac).actuators, float(tp.u[i])
    room = min(float(act.u_max[i]) - u, u - float(act.u_min[i]))
    if room <= 0:
        raise PIDDesignError(f"trim input {i} ({u:.4g}) leaves no actuator headroom within the limits")
    return room


def _complex_damping(eigs: NDArray[np.complex128]) -> tuple[float, complex]:
    """Smallest damping ratio among the oscillatory eigenvalues and that eigenvalue (1.0, 0 if none)."""
    osc = [e for e in eigs if abs(e.imag) > 1e-6]
    if not osc:
        return 1.0, 0j
    e = min(osc, key=lambda z: -z.real / abs(z))
    return -e.real / abs(e), complex(e.real, abs(e.imag))


def _yaw_damper(ac: Aircraft, tp: TrimPoint, d: PIDDesign) -> tuple[float, float, tuple[complex, complex]]:
    """k_r by a root-locus sweep on the linear lateral model: the smallest gain giving zeta_dutch_roll."""
    A, B = _lin(ac, tp).lat_matrices  # (v, p, r, phi, psi), (delta_a, delta_r)
    b = B[:, 1]
    p_wo = 1.0 / d.tau_washout
    sgn = -_sign(float(b[2]), "d(r_dot)/d(delta_r)")  # rudder must oppose the yaw rate
    er = np.zeros(5)
    er[2] = 1.0

    def closed(k: float) -> NDArray[np.float64]:
        top = np.hstack([A + k * np.outer(b, er), -k * b[:, None]])
        bottom = np.hstack([p_wo * er, [-p_wo]])
        return np.vstack([top, bottom])

    best = (-1.0, 0.0, 0j)
    for mag in np.logspace(-3, 1, 161):
        zeta, pole = _complex_damping(np.linalg.eigvals(closed(sgn * mag)))
        if zeta > best[0] + 1e-9:
            best = (zeta, sgn * mag, pole)
        if zeta >= d.zeta_dutch_roll:
            best = (zeta, sgn * mag, pole)
            break
    _, k_r, pole = best
    return float(k_r), p_wo, (pole, pole.conjugate())


def _sideslip_gains(ac: Aircraft, tp: TrimPoint, k: TFCoefficients, d: PIDDesign) -> tuple[float, float, float]:
    s_beta = _sign(k.a_beta2, "a_beta2")
    kp_beta = s_beta * _headroom(ac, tp, Ctrl.RUDDER) / d.e_beta_max
    wn_beta = (k.a_beta1 + k.a_beta2 * kp_beta) / (2 * d.zeta_beta)
    if wn_beta <= 0:
        raise PIDDesignError(f"sideslip loop: a_beta1 + a_beta2 kp_beta = {2 * d.zeta_beta * wn_beta:.3g} <= 0")
    return kp_beta, wn_beta**2 / k.a_beta2, wn_beta


def pid_design_for(ac: Aircraft) -> PIDDesign:
    """The :class:`PIDDesign` of an aircraft: the defaults with its file's ``[design.pid]`` choices applied.

    Raises
    ------
    AircraftFileError
        Naming the file and the ``design.pid.<field>`` that is no :class:`PIDDesign` field or has a bad value.
    """
    import dataclasses

    from fwctl.model.errors import AircraftFileError

    kw = ac.design.for_controller("pid")
    valid = {f.name for f in dataclasses.fields(PIDDesign)}
    for k in kw:
        if k not in valid:
            raise AircraftFileError(
                ac.source, f"design.pid.{k}", f"unknown key (valid keys: {', '.join(sorted(valid))})"
            )
    try:
        return PIDDesign(**kw)
    except ValueError as exc:
        field = next((k for k in kw if f"PIDDesign.{k} " in str(exc)), next(iter(kw), ""))
        raise AircraftFileError(ac.source, f"design.pid.{field}", str(exc)) from None


def design_pid(ac: Aircraft, tp: TrimPoint, design: PIDDesign | None = None, dt: float = 0.01) -> PIDGains:
    """Gains of every loop at a trim: the textbook successive loop closure, or (default) sized on the closed loops.

    Parameters
    ----------
    ac : Aircraft
        The aircraft (limits give the actuator headroom).
    tp : TrimPoint
        Trim to design at (wings level or turning; its Va is used as the ground speed Vg).
    design : PIDDesign, optional
        Design choices; default :func:`pid_design_for` (fwctl's defaults with the aircraft file's ``[design.pid]``).
    dt : float
        Sample period [s] of the controller the closed-loop method designs for (its one sample of computation
        delay is part of the loops it closes).

    Returns
    -------
    PIDGains

    Raises
    ------
    PIDDesignError
        If a transfer-function gain is zero, a trim input has no headroom, or the pitch loop is unstable.

    Notes
    -----
    ``method = "textbook"``: the seeds' successive loop closure (Beard & McLain sections 6.3-6.5) on the reduced
    transfer functions, below. ``method = "closed-loop"`` (default): :func:`closed_loop_design`, which starts from
    these gains and re-sizes each loop on the sampled linear loop it actually closes.

    Textbook formulas: roll: kp = sgn(a_phi2) da_max / e_phi_max, wn_phi = sqrt(kp a_phi2),
    kd = (2 zeta wn - a_phi1) / a_phi2,
    ki = kp wn_phi / W_i_phi;
    course: wn = wn_phi / W_chi, kp = 2 zeta wn Vg / g, ki = wn^2 Vg / g; sideslip (2nd ed. 6.15):
    kp = sgn(a_beta2) dr_max / e_beta_max, wn = (a_beta1 + a_beta2 kp) / (2 zeta), ki = wn^2 / a_beta2;
    pitch: kp = sgn(a_theta3) de_max / e_theta_max, wn^2 = a_theta2 + kp a_theta3,
    kd = (2 zeta wn - a_theta1) / a_theta3, K_DC = kp a_theta3 / wn^2; altitude: wn = wn_theta / W_h,
    kp = 2 zeta wn / (K_DC Va), ki = wn^2 / (K_DC Va); airspeed with pitch: wn = wn_theta / W_V2,
    kp = (a_V1 - 2 zeta wn) / (K_DC a_V3), ki = -wn^2 / (K_DC a_V3); airspeed with throttle:
    kp = (2 zeta wn_V - a_V1) / a_V2, ki = wn_V^2 / a_V2. The actuator maxima are the headroom from trim.
    Derivative gains (and kp_V) that would oppose the plant's own damping are clamped to zero. An
    aircraft without rudder (``[actuators] rudder = false``) gets no sideslip loop and no yaw damper
    (their gains are 0).
    """
    d = pid_design_for(ac) if design is None else design
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite sample period [s], got {dt!r}")
    g = _textbook(ac, tp, d)
    if d.method == "textbook":
        return g
    from fwctl.design.pid_loops import LoopShapingError, closed_loop_design  # loop shaping on the analysis's loop

    tp = _still_air(ac, tp)
    key = (ac, np.asarray(tp.x).tobytes(), np.asarray(tp.u).tobytes(), d, float(dt))
    if key not in _CLOSED_LOOP:  # a few seconds of loop shaping per aircraft, trim, design and sample period
        if len(_CLOSED_LOOP) >= 64:
            _CLOSED_LOOP.pop(next(iter(_CLOSED_LOOP)))
        try:
            _CLOSED_LOOP[key] = closed_loop_design(ac, tp, g, dt)
        except LoopShapingError as exc:
            raise PIDDesignError(str(exc)) from None
    return _CLOSED_LOOP[key]


_CLOSED_LOOP: dict[tuple, PIDGains] = {}


def _still_air(ac: Aircraft, tp: TrimPoint) -> TrimPoint:
    """The trim at the same air-relative condition in still air (the loops are designed there: :func:`_textbook`)."""
    if np.any(np.asarray(tp.wind) != 0.0):
        return trim(ac, tp.Va, tp.gamma, tp.R, tp.altitude, sideslip_request(ac, tp), enforce_limits=False)
    return tp


def _lin(ac: Aircraft, tp: TrimPoint) -> LinearModel:
    """The linearization at the trim (:func:`fwctl.design.pid_loops.linearized`: once per aircraft and trim)."""
    from fwctl.design.pid_loops import linearized  # computed once per aircraft and trim

    return linearized(ac, tp)


def _textbook(ac: Aircraft, tp: TrimPoint, d: PIDDesign) -> PIDGains:
    """The successive-loop-closure gains of :func:`design_pid` (``method = "textbook"``)."""
    if np.any(np.asarray(tp.wind) != 0.0):
        # A steady wind leaves the air-relative dynamics unchanged, but the lateral sub-model of a trim in a
        # crosswind couples the heading into the ground-relative side velocity: its spiral and heading modes merge
        # into a slow oscillatory pair that the yaw-damper root locus tried to damp (k_r at its sweep limit, 10,
        # instead of 0.11 for the Aerosonde in a 3 m/s crosswind: a chattering rudder). The loops are designed at
        # the same air-relative condition in still air; the trim inputs are the same.
        tp = trim(ac, tp.Va, tp.gamma, tp.R, tp.altitude, sideslip_request(ac, tp), enforce_limits=False)
    k = tf_coefficients(ac, tp)
    # roll
    s_phi = _sign(k.a_phi2, "a_phi2")
    kp_phi = s_phi * _headroom(ac, tp, Ctrl.AILERON) / d.e_phi_max
    wn_phi = math.sqrt(kp_phi * k.a_phi2)
    kd_phi = (2 * d.zeta_phi * wn_phi - k.a_phi1) / k.a_phi2
    kd_phi = kd_phi if kd_phi * s_phi > 0 else 0.0
    ki_phi = kp_phi * wn_phi / d.W_i_phi
    lat = body_lateral_derivatives(ac, tp.alpha)
    ari = d.interconnect and lat["Cn_delta_r"] != 0
    k_ari = -d.ari_fraction * lat["Cn_delta_a"] / lat["Cn_delta_r"] if ari else 0.0
    # course, with the trim airspeed as ground speed (no wind at design)
    wn_chi = wn_phi / d.W_chi
    kp_chi = 2 * d.zeta_chi * wn_chi * k.Va / k.g
    ki_chi = wn_chi**2 * k.Va / k.g
    # sideslip and yaw damping
    if ac.actuators is not None and not ac.actuators.rudder:
        # no rudder (a flying wing): no sideslip loop and no yaw damper; report the open-loop Dutch roll
        kp_beta = ki_beta = wn_beta = k_r = 0.0
        p_wo = 1.0 / d.tau_washout
        A, _ = _lin(ac, tp).lat_matrices
        _, pole = _complex_damping(np.linalg.eigvals(A))
        dutch = (pole, pole.conjugate())
    elif d.rudder == "yaw_damper":
        kp_beta, ki_beta, wn_beta = _sideslip_gains(ac, tp, k, d)
        k_r, p_wo, dutch = _yaw_damper(ac, tp, d)
    else:
        kp_beta, ki_beta, wn_beta = _sideslip_gains(ac, tp, k, d)
        k_r, p_wo = 0.0, 1.0 / d.tau_washout
        A, _ = _lin(ac, tp).lat_matrices
        _, pole = _complex_damping(np.linalg.eigvals(A))
        dutch = (pole, pole.conjugate())
    # pitch
    s_th = _sign(k.a_theta3, "a_theta3")
    kp_theta = s_th * _headroom(ac, tp, Ctrl.ELEVATOR) / d.e_theta_max
    wn2 = k.a_theta2 + kp_theta * k.a_theta3
    if wn2 <= 0:
        raise PIDDesignError(f"pitch loop: a_theta2 + kp_theta a_theta3 = {wn2:.3g} <= 0 (statically unstable)")
    wn_theta = math.sqrt(wn2)
    kd_theta = (2 * d.zeta_theta * wn_theta - k.a_theta1) / k.a_theta3
    kd_theta = kd_theta if kd_theta * s_th > 0 else 0.0
    K = kp_theta * k.a_theta3 / wn2
    # altitude
    wn_h = wn_theta / d.W_h
    kp_h = 2 * d.zeta_h * wn_h / (K * k.Va)
    ki_h = wn_h**2 / (K * k.Va)
    # airspeed with pitch
    _sign(k.a_V3, "a_V3")
    wn_V2 = wn_theta / d.W_V2
    kp_V2 = (k.a_V1 - 2 * d.zeta_V2 * wn_V2) / (K * k.a_V3)
    ki_V2 = -(wn_V2**2) / (K * k.a_V3)
    # airspeed with throttle
    if not k.a_V2 > 0:
        raise PIDDesignError(f"a_V2 = {k.a_V2:.3g}: thrust does not increase with throttle at this trim")
    kp_V = max((2 * d.zeta_V * d.wn_V - k.a_V1) / k.a_V2, 0.0)
    ki_V = d.wn_V**2 / k.a_V2
    return PIDGains(
        kp_phi=kp_phi, kd_phi=kd_phi, ki_phi=ki_phi, k_ari=k_ari, kp_chi=kp_chi, ki_chi=ki_chi,
        kp_beta=kp_beta, ki_beta=ki_beta,
        k_r=k_r, p_wo=p_wo, kp_theta=kp_theta, kd_theta=kd_theta, K_theta_DC=K, kp_h=kp_h, ki_h=ki_h,
        kp_V2=kp_V2, ki_V2=ki_V2, kp_V=kp_V, ki_V=ki_V, wn_phi=wn_phi, wn_chi=wn_chi, wn_beta=wn_beta,
        wn_theta=wn_theta, wn_h=wn_h, wn_V2=wn_V2, wn_V=d.wn_V, dutch_roll=dutch, tf=k, design=d,
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class LoopResponse:
    """Predicted closed-loop response of one loop (its reduced-order model, inner loops ideal).

    Attributes
    ----------
    poles : tuple of complex
        Closed-loop poles [1/s] of the command response (prefilter and roll reference model excluded).
    wn : float
        Natural frequency [rad/s].
    zeta : float
        Damping ratio [-].
    dc_gain : float
        Steady-state output per unit command [-].
    rise_time : float
        10-90 % rise time of the command step response [s] (relative to its final value).
    overshoot : float
        Peak overshoot of the command step response, fraction of the final value [-].
    """

    poles: tuple[complex, ...]
    wn: float
    zeta: float
    dc_gain: float
    rise_time: float
    overshoot: float


def _loop_response(num: list[float], den: list[float]) -> LoopResponse:
    poles = tuple(complex(p) for p in np.roots(den))
    wn = math.sqrt(abs(den[2] / den[0]))  # the leading quadratic s^2 + den1 s + den2 (the 2nd-order design)
    zeta = den[1] / (2 * wn * den[0])
    dc = num[-1] / den[-1]
    slow = min(-p.real for p in poles)
    t = np.linspace(0.0, 25.0 / slow, 40001)
    _, y = signal.step((num, den), T=t)
    yn = y / dc
    t10 = float(np.interp(0.1, np.maximum.accumulate(yn), t))
    t90 = float(np.interp(0.9, np.maximum.accumulate(yn), t))
    return LoopResponse(poles, wn, zeta, dc, t90 - t10, max(float(yn.max()) - 1.0, 0.0))


def predicted_response(gains: PIDGains) -> dict[str, LoopResponse]:
    """Closed-loop poles, natural frequencies and step rise times of every loop as designed.

    Keys: ``"roll"`` (phi / phi_c), ``"pitch"`` (theta / theta_c), ``"sideslip"`` (beta / beta_c),
    ``"course"`` (chi / chi_c with ideal roll), ``"altitude"`` (h / h_c with the pitch loop as its DC
    gain), ``"airspeed_pitch"`` and ``"airspeed_throttle"`` (Va / Va_c). Outer loops include the
    zero-cancelling prefilter when the design uses it. The pitch and roll loops are exactly the
    2nd-order designs (no zero; the roll integrator only sees the error to its reference model).
    """
    g, k = gains, gains.tf
    pre = g.design.prefilter

    def pi_loop(b: float, kp: float, ki: float, a: float) -> LoopResponse:
        # plant b / (s + a) under PI (kp, ki): den s^2 + (a + b kp) s + b ki; the prefilter cancels the zero
        num = [b * ki] if pre else [b * kp, b * ki]
        return _loop_response(num, [1.0, a + b * kp, b * ki])

    K = g.K_theta_DC
    return {
        "roll": _loop_response([k.a_phi2 * g.kp_phi], roll_loop_denominator(g)),
        "pitch": _loop_response(
            [k.a_theta3 * g.kp_theta], [1.0, k.a_theta1 + k.a_theta3 * g.kd_theta, k.a_theta2 + k.a_theta3 * g.kp_theta]
        ),
        "sideslip": pi_loop(k.a_beta2, g.kp_beta, g.ki_beta, k.a_beta1),
        "course": pi_loop(k.g / k.Va, g.kp_chi, g.ki_chi, 0.0),
        "altitude": pi_loop(K * k.Va, g.kp_h, g.ki_h, 0.0),
        "airspeed_pitch": pi_loop(-K * k.a_V3, g.kp_V2, g.ki_V2, k.a_V1),
        "airspeed_throttle": pi_loop(k.a_V2, g.kp_V, g.ki_V, k.a_V1),
    }
