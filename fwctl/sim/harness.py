"""The closed-loop harness: flies any controller through a scenario and records the run.

The plant integrates at the scenario's step (RK4, default 100 Hz); the controller runs at its own sample
period, which must be a whole multiple of the plant step; the estimator (if any) runs at the plant step
(its IMU rate). Inputs are held between controller samples. A run that diverges (non-finite state,
ground contact, stall, attitude beyond limits) ends early with its reason; everything recorded up to that
point is kept.

The loop is built for speed (issue 16): the plant's compiled step moves the actuators, integrates and flags
a state outside the divergence envelope in one call, on two alternating record vectors; a step of the loop
copies the wind (in turbulence) and the command in and the new record out, and everything else is prepared
once per run. A controller with ``step_into`` (:class:`~fwctl.design.protocol.BufferedController`, e.g. the
compiled PID) writes its command into the plant's command buffer itself, so a PID step allocates nothing.
``tests/closed_loop_reference.py`` holds seeded runs that must stay identical bit for bit.

Realism options (issue 11), both stated in what a run reports: ``compute_delay`` applies each command one
controller sample after the observation it was computed from (the controller's computation takes its
sample period; off by default, on in the comparison report), and ``estimator_inputs`` chooses what the
estimator propagates with: ``"commanded"`` (default), the commands the autopilot sent over the step that
just ended, as a real autopilot knows them, or ``"actuator"``, the plant's true actuator positions
(after lag, rate and position limits), which a real autopilot does not measure. The estimator's compute
time per step is recorded beside the controller's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.guard import ControllerFault
from fwctl.design.protocol import Controller
from fwctl.estimation.protocol import Truth
from fwctl.model.dynamics import Model
from fwctl.model.params import Aircraft
from fwctl.model.state import NOBS, NU, NW
from fwctl.model.wind import wind_series
from fwctl.sim.plant import NREC, REC, Actuators, Envelope, Plant
from fwctl.sim.scenario import Reference, Scenario

__all__ = ["ESTIMATOR_INPUTS", "Trajectory", "run", "DivergenceLimits", "model_for", "forget_model", "envelope"]


@dataclass(frozen=True)
class DivergenceLimits:
    """When a run is declared diverged.

    Attributes
    ----------
    alpha_margin : float
        Stall: alpha beyond the aircraft's stall-blend angle (or alpha_max + margin) [rad].
    phi_max, theta_max : float
        Attitude limits [rad].
    min_altitude : float
        Ground [m].
    min_airspeed_factor : float
        Airspeed below this fraction of the aircraft's Va_min is a stall [-].
    """

    alpha_margin: float = math.radians(5.0)
    phi_max: float = math.radians(85.0)
    theta_max: float = math.radians(75.0)
    min_altitude: float = 0.0
    min_airspeed_factor: float = 0.6


@dataclass
class Trajectory:
    """Named time series of one run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    x : ndarray, shape (n, 12)
        True state.
    y : ndarray, shape (n, 16)
        True observation (Obs layout): the states plus Va, alpha, beta, chi.
    u : ndarray, shape (n, 4)
        Applied (actuator) inputs; row k is held over [t_k, t_k+1).
    u_cmd : ndarray, shape (n, 4)
        Controller commands.
    ref : ndarray, shape (n, 4)
        References (Ref layout).
    wind : ndarray, shape (n, 6)
        Wind.
    yhat : ndarray or None, shape (n, 16)
        The observation the controller saw (estimate), if an estimator was used.
    compute_time : ndarray
        Controller step wall times [s].
    estimator_compute_time : ndarray
        Estimator step wall times [s] (empty without an estimator).
    compute_delay : bool
        Whether each command was applied one controller sample late (see :func:`run`).
    estimator_inputs : str
        What the estimator propagated with: ``"commanded"`` or ``"actuator"``.
    diverged : bool
        Whether the run ended early.
    reason : str
        Why it diverged ("" otherwise).
    scenario, controller, aircraft : str
        Names.
    u_trim : ndarray, shape (4,)
        Trim inputs of the initial condition.
    u_min, u_max : ndarray, shape (4,)
        Actuator limits.
    rate_max : ndarray or None, shape (4,)
        Actuator rate limits [rad/s, 1/s] (None: unknown, no rate saturation measured).
    reference : Reference
        The scenario's reference profile (for step metrics).
    controller_stats : dict
        Controller counters (e.g. MPC fallbacks).
    estimator_stats : dict
        Estimator counters if an estimator was used.
    nees : ndarray or None
        Normalized estimation error squared per step.
    est_errors : dict
        Estimation error time series per estimated quantity.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    u_cmd: NDArray[np.float64]
    ref: NDArray[np.float64]
    wind: NDArray[np.float64]
    yhat: NDArray[np.float64] | None
    compute_time: NDArray[np.float64]
    diverged: bool
    reason: str
    scenario: str
    controller: str
    aircraft: str
    u_trim: NDArray[np.float64]
    u_min: NDArray[np.float64]
    u_max: NDArray[np.float64]
    reference: Reference | None = None
    rate_max: NDArray[np.float64] | None = None
    controller_stats: dict[str, Any] = field(default_factory=dict)
    estimator_stats: dict[str, Any] = field(default_factory=dict)
    nees: NDArray[np.float64] | None = None
    est_errors: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    estimator_compute_time: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    compute_delay: bool = False
    estimator_inputs: str = "commanded"


#: What the estimator may be fed with (see :func:`run`).
ESTIMATOR_INPUTS: tuple[str, ...] = ("commanded", "actuator")

_MODELS: dict[int, tuple[Aircraft, Model]] = {}
_FAST_LOOP = True  #: whether :func:`run` may use its loop without estimator (False: the general loop; for tests)


def model_for(ac: Aircraft) -> Model:
    """A compiled model per aircraft, reused across runs (compilation costs ~0.3 s)."""
    key = id(ac)
    hit = _MODELS.get(key)
    if hit is None or hit[0] is not ac:
        hit = (ac, Model(ac))
        _MODELS[key] = hit
    return hit[1]


def forget_model(ac: Aircraft) -> None:
    """Drop ``ac``'s compiled model from :func:`model_for`'s cache (a perturbed aircraft flown once)."""
    hit = _MODELS.get(id(ac))
    if hit is not None and hit[0] is ac:
        del _MODELS[id(ac)]


def _held_rows(R: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The rows of R as arrays, one object per run of equal rows (no view made per step while a reference holds)."""
    n = R.shape[0]
    starts = np.flatnonzero(np.r_[True, np.any(R[1:] != R[:-1], axis=1)]).tolist()
    out: list[NDArray[np.float64]] = []
    for a, b in zip(starts, starts[1:] + [n], strict=True):
        out += [R[a]] * (b - a)
    return out


def envelope(ac: Aircraft, lim: DivergenceLimits) -> Envelope:
    """The plant envelope of an aircraft under divergence limits (thresholds computed once per run)."""
    return Envelope(min_altitude=lim.min_altitude, min_airspeed=lim.min_airspeed_factor * ac.limits.Va_min,
                    max_alpha=ac.aero.alpha_max + lim.alpha_margin, max_bank=lim.phi_max, max_pitch=lim.theta_max)


def _checked_first_output(controller: Controller, u: Any) -> NDArray[np.float64]:
    """The first controller output as a float array of shape (NU,), or a ValueError naming the controller."""
    name = getattr(controller, "name", type(controller).__name__)
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"controller {name!r}: step() must return {NU} inputs (delta_e, delta_a, delta_r, "
                         f"delta_t), got {type(u).__name__}") from None  # fmt: skip
    if arr.shape != (NU,):
        raise ValueError(f"controller {name!r}: step() must return an array of shape ({NU},) (delta_e, delta_a, "
                         f"delta_r, delta_t), got shape {arr.shape}")  # fmt: skip
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"controller {name!r}: step() returned non-finite inputs at t = 0")
    return arr


def run(
    scenario: Scenario,
    controller: Controller,
    estimator: Any | None = None,
    sensors: Any | None = None,
    limits: DivergenceLimits = DivergenceLimits(),
    *,
    compute_delay: bool = False,
    estimator_inputs: str = "commanded",
) -> Trajectory:
    """Fly ``controller`` through ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The run.
    controller : Controller
        Any object satisfying :class:`~fwctl.design.protocol.Controller`.
    estimator : optional
        An estimator (``fwctl.estimation``): its output replaces the true observation fed to the
        controller. Requires ``sensors``.
    sensors : optional
        A sensor suite producing measurements from the true state.
    limits : DivergenceLimits
        When to stop a run as diverged.
    compute_delay : bool
        Apply each command from the next controller sample on (one sample of computation delay, as an
        autopilot that computes during its sample period); the first sample applies the trim input.
        False: the command acts at the instant of the observation (zero computation time).
    estimator_inputs : {"commanded", "actuator"}
        Inputs the estimator propagates with over the step that just ended: the commands in effect
        (default, what an autopilot knows) or the plant's true actuator positions.

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        A controller period that is not a whole multiple of the plant step, an estimator without sensors,
        or an unknown ``estimator_inputs``.
    """
    ac = scenario.aircraft
    model = model_for(ac)
    dt = scenario.dt
    ratio = controller.dt / dt
    k_ctrl = int(round(ratio))
    if k_ctrl < 1 or abs(ratio - k_ctrl) > 1e-9:
        raise ValueError(f"controller dt {controller.dt} s is not a whole multiple of the plant step {dt} s")
    if estimator is not None and sensors is None:
        raise ValueError("an estimator needs a sensor suite")
    if estimator_inputs not in ESTIMATOR_INPUTS:
        raise ValueError(f"unknown estimator_inputs {estimator_inputs!r}; valid: {', '.join(ESTIMATOR_INPUTS)}")
    n = scenario.n_steps
    t = np.arange(n + 1) * dt
    tp = scenario.trim
    W = wind_series(scenario.wind, t, tp.Va)
    R = scenario.reference.sample(t)
    env = envelope(ac, limits)
    plant = Plant(model, Actuators.from_aircraft(ac, scenario.actuator_lag), dt, env)
    plant.reset(tp.x, tp.u, W[0])
    controller.reset(0.0)
    if estimator is not None:
        estimator.reset(tp.x, tp.u, 0.0)
        sensors.reset()
    # Everything per step is prepared here: the loop below makes one compiled call, copies the wind and
    # the command in and the new record out, and looks nothing up by name.
    evals, recs, cur = plant.kernel()
    if cur != 0:
        raise RuntimeError("Plant.reset must leave the first record current")
    views = [(r[REC.X], r[REC.Y], r[REC.XDOT], r[REC.U]) for r in recs]
    ys = [r[REC.Y] for r in recs]
    WW = np.empty((n + 1, 2 * NW))  # wind over step k and at its end (the extra last step holds W[n])
    WW[:, :NW] = W
    WW[:n, NW:] = W[1:]
    WW[n, NW:] = W[n]
    rows = np.empty((n + 2, NREC))  # row k: the record at step k (REC layout); row k + 1 carries u_k
    rows[0] = recs[0]
    # memoryviews copy a small vector about twice as fast as numpy's __setitem__
    rec_mv = [memoryview(r) for r in recs]
    rows_mv, wind_mv, ww_mv = memoryview(rows.reshape(-1)), memoryview(WW.reshape(-1)), memoryview(plant.ww)
    u_cmd_in = plant.u_cmd
    u_cmd_mv = memoryview(u_cmd_in)
    Yh = np.empty((n + 1, NOBS)) if estimator is not None else None
    nees = np.empty(n + 1) if estimator is not None else None
    errs: dict[str, list[float]] = {}
    ctimes: list[float] = []
    etimes: list[float] = []
    timed = ctimes.append
    commanded = estimator_inputs == "commanded"
    pending = np.array(u_cmd_in, dtype=float) if compute_delay else None  # computed, applied next sample
    step = controller.step
    tk, Rk = t.tolist(), _held_rows(R)
    flag_at, nw2 = REC.FLAG, 2 * NW
    reason = ""
    last = n
    perf = time.perf_counter
    windy = not bool((WW == WW[0]).all())  # in still air the wind buffer is filled once
    ww_mv[:] = wind_mv[0:nw2]
    pend_mv = memoryview(pending) if pending is not None else None
    out, out_mv = (u_cmd_in, u_cmd_mv) if pending is None else (pending, pend_mv)  # where the second loop copies u
    last_u: Any = out  # the controller's last output (no controller returns the harness's own buffer)
    last_mv: memoryview | None = None
    into = getattr(controller, "step_into", None)
    # The general loop does every step of a run with an estimator or several plant steps per controller sample,
    # and of any run its first sample (the output is checked) and its flagged last step. The other steps of a
    # run on the true state with the controller at the plant rate go through the second loop: the same steps
    # without the estimator, the sample-rate test and the first-output check, one test of the flag.
    fast = _FAST_LOOP and estimator is None and k_ctrl == 1
    start, end, stop = 0, 1 if fast else n + 1, False
    k = 0
    try:
        while True:
            for k in range(start, end):
                i = k & 1
                flag = rec_mv[i][flag_at]  # the plant's flag of the state at step k: 0 inside the envelope
                if flag != flag:  # NaN: a non-finite state ends the run before the estimator or the controller sees it
                    reason, last, stop = "non-finite state", k, True
                    rows[k + 1, REC.U] = views[i][3]
                    rows[k + 1, REC.U_CMD] = u_cmd_in
                    break
                if estimator is not None:
                    x, y, xdot, u = views[i]
                    meas = sensors.measure(t[k], x, xdot, W[k])
                    try:
                        te = perf()
                        obs = estimator.step(t[k], meas, u_cmd_in if commanded else u, truth=Truth(x, W[k]))
                        etimes.append(perf() - te)
                    except (FloatingPointError, ValueError) as exc:
                        reason, last, stop = f"estimator failed: {exc}", k - 1, True
                        break
                    Yh[k] = obs  # type: ignore[index]
                    nees[k] = estimator.nees(x, W[k])  # type: ignore[index]
                    for key, val in estimator.errors(x, W[k]).items():
                        errs.setdefault(key, []).append(val)
                else:
                    obs = ys[i]
                if k % k_ctrl == 0:
                    t0 = perf()
                    u_new = step(tk[k], obs, Rk[k])
                    timed(perf() - t0)
                    if k == 0:
                        u_new = _checked_first_output(controller, u_new)
                    if pending is not None:  # one sample of computation delay: apply the previous sample's command
                        u_cmd_in[:] = pending
                        pending[:] = u_new
                    else:
                        try:  # a float64 array (every fwctl controller): one memcpy
                            u_cmd_mv[:] = memoryview(u_new)
                        except (TypeError, ValueError):  # a list, another dtype, a strided view: numpy converts
                            u_cmd_in[:] = u_new
                if flag:  # outside the envelope: the controller's command of this step is recorded, then the run ends
                    reason, last, stop = env.violation(ys[i].tolist()), k, True
                    rows[k + 1, REC.U] = views[i][3]
                    rows[k + 1, REC.U_CMD] = u_cmd_in
                    break
                o = k * nw2
                ww_mv[:] = wind_mv[o : o + nw2]
                evals[i]()
                o = (k + 1) * NREC
                rows_mv[o : o + NREC] = rec_mv[i ^ 1]
            if stop or end > n:
                break
            for k in range(end, n + 1):  # true state, controller at the plant rate: the same steps, fewer branches
                i = k & 1
                if rec_mv[i][flag_at]:  # NaN (truthy) or outside the envelope: this step is the general loop's
                    break
                if pend_mv is not None:  # the previous sample's command now, this one at the next sample
                    u_cmd_mv[:] = pend_mv
                if into is not None:  # the controller writes into the command buffer (a BufferedController)
                    t0 = perf()
                    into(tk[k], ys[i], Rk[k], out)
                    timed(perf() - t0)
                else:
                    t0 = perf()
                    u_new = step(tk[k], ys[i], Rk[k])
                    timed(perf() - t0)
                    if u_new is not last_u:  # a new array: one memcpy through its memoryview
                        last_u = u_new
                        try:
                            last_mv = memoryview(u_new)
                            out_mv[:] = last_mv
                        except (TypeError, ValueError):  # a list, another dtype or shape: numpy converts (or names it)
                            last_mv = None
                            out[:] = u_new
                    elif last_mv is not None:  # the same array as at the last sample (its memoryview reads its values)
                        out_mv[:] = last_mv
                    else:
                        out[:] = u_new
                if windy:
                    o = k * nw2
                    ww_mv[:] = wind_mv[o : o + nw2]
                evals[i]()
                o = (k + 1) * NREC
                rows_mv[o : o + NREC] = rec_mv[i ^ 1]
            else:
                break
            start, end = k, k + 1
    except ControllerFault as fault:  # a user controller failed (fwctl.design.guard): the run ends here, named
        i = k & 1
        reason, last = f"controller fault: {fault}", k
        rows[k + 1, REC.U] = views[i][3]
        rows[k + 1, REC.U_CMD] = u_cmd_in
    m = last + 1
    if m < 1:
        raise RuntimeError(f"run ended before its first step: {reason}")
    Xs, Ys = np.ascontiguousarray(rows[:m, REC.X]), np.ascontiguousarray(rows[:m, REC.Y])
    Us, Uc = np.ascontiguousarray(rows[1 : m + 1, REC.U]), np.ascontiguousarray(rows[1 : m + 1, REC.U_CMD])
    return Trajectory(
        t=t[:m], x=Xs[:m], y=Ys[:m], u=Us[:m], u_cmd=Uc[:m], ref=R[:m], wind=W[:m],
        yhat=None if Yh is None else Yh[:m], compute_time=np.asarray(ctimes),
        diverged=bool(reason), reason=reason, scenario=scenario.name,
        controller=getattr(controller, "name", type(controller).__name__), aircraft=ac.name,
        u_trim=tp.u.copy(), u_min=ac.limits.u_min, u_max=ac.limits.u_max,
        reference=scenario.reference, rate_max=ac.limits.rate_max,
        controller_stats=dict(controller.stats()) if hasattr(controller, "stats") else {},
        estimator_stats=dict(estimator.stats()) if estimator is not None else {},
        nees=None if nees is None else nees[:m],
        est_errors={k_: np.asarray(v) for k_, v in errs.items()},
        estimator_compute_time=np.asarray(etimes), compute_delay=bool(compute_delay),
        estimator_inputs=estimator_inputs,
    )  # fmt: skip
