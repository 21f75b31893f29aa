"""The goals' values on the linear closed loop of one design, the worst over several aircraft, and their score.

Values are computed as :func:`fwctl.design.analysis.report.analyze` computes its requirements (same sampled-data
loop, computation delay, frequency grid, margin definitions and bandwidth of the damping goal), so that the
margins, ``Ms`` and the damping ``fwctl tune`` reports equal those ``fwctl analyze`` gives for the same design:

* margins at each break point, loop at a time with the others closed (one interconnection broken at every point,
  closed again at all but one, as :func:`fwctl.design.analysis.sensitivity.requirement_values` does);
* ``Ms``, ``Mt`` and the simultaneous disk margin from the loop broken at all actuator inputs;
* the closed-loop poles' continuous equivalents ``s = log(z) / dt``: the largest real part, and the lowest damping
  of the oscillatory poles up to the highest gain crossover of the loops (``analyze``'s bandwidth);
* crossover windows: the highest and lowest gain crossover of each loop; the separation of a cascade is the
  inner loop's highest crossover over the outer loop's;
* step responses of the closed loop from each reference (``altitude_ref``, ``course_ref``, ``airspeed_ref``) to its
  output (``h``, ``chi``, ``va``), the sizes of ``[requirements.steps]``: overshoot [%], 2 % settling time [s]
  (the horizon when it does not settle within it), and the peak rate of each actuator command over its rate limit.
  The first :data:`FAST_S` seconds are simulated at every sample, the rest of the horizon at
  :data:`SLOW_DT` (the settling time's resolution there); the rates are taken from the first part.

Score (:func:`score`): each goal ``f = 1 + (value - limit) / scale`` for ``<=`` (mirrored for ``>=``; the phase
margin in magnitude), clipped below at 0, met at ``f <= 1``; the objective is ``HARD_WEIGHT sum max(0, f - HARD_AT)``
over the hard goals plus the largest ``f`` of the soft goals (minimized: MATLAB's ``systune`` formulation, with the
hard goals as exact penalties) plus ``SOFT_SUM sum max(0, f - 1)`` over the soft goals. An unstable closed loop
scores :data:`UNSTABLE` plus its largest real part.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from fwctl.design.analysis.loops import ACTUATORS, close_all_but, loop_model
from fwctl.design.analysis.margins import (
    classical_margins,
    disk_margin,
    freqresp,
    frequency_grid,
    sensitivity_peaks,
    simultaneous_disk_margin,
)
from fwctl.design.envelope import envelope
from fwctl.design.tuning.requirements import CASCADES, CHANNELS, KINDS, Goal, Requirements

__all__ = ["Plant", "Evaluation", "Evaluator", "loop_values", "goal_score", "goal_passed", "score", "FAST_S",
           "SLOW_DT", "HARD_WEIGHT", "HARD_AT", "SOFT_SUM", "UNSTABLE", "settling_time", "overshoot"]  # fmt: skip

#: Step responses: simulated at every sample for this long [s] ...
FAST_S = 5.0
#: ... then at this period [s].
SLOW_DT = 0.05
#: Weight of a hard goal's violation in the objective [-].
HARD_WEIGHT = 100.0
#: A hard goal is penalized above this score (a little inside its limit, so that the tuned design keeps it) [-].
HARD_AT = 0.995
#: Weight of the sum of the soft goals' violations beside their maximum (so that goals below the worst one are
#: still pushed inside their limits) [-].
SOFT_SUM = 0.1
#: Objective of an unstable closed loop (above any stable design's) [-].
UNSTABLE = 1.0e4
_MARGIN_KINDS = ("gain_margin_upper_db", "gain_margin_lower_db", "phase_margin_deg", "disk_gain_margin_db",
                 "crossover_max_rad_s", "crossover_min_rad_s")  # fmt: skip


@dataclass(frozen=True)
class Plant:
    """One aircraft the design flies: the nominal one or a perturbed one.

    Attributes
    ----------
    label : str
        ``"nominal"`` or the perturbation's run id.
    ac : Aircraft
        The aircraft (its actuator dynamics enter the loop).
    lin : LinearModel
        Its linearization at the design condition.
    condition : tuple of float, optional
        For a scheduled design flown at a point of its grid (``fwctl tune --scheduled``): the airspeed [m/s] and
        altitude [m] of ``lin``, where the design is frozen (``ctrl.frozen(va, altitude)``) before it is evaluated.
    """

    label: str
    ac: Any
    lin: Any
    condition: tuple[float, float] | None = None


@dataclass(frozen=True)
class Evaluation:
    """The goals' values of one design.

    Attributes
    ----------
    values : dict of str to float
        Goal name -> worst value over the plants [canonical unit].
    worst : dict of str to str
        Goal name -> label of the plant giving it.
    nominal : dict of str to float
        Goal name -> value on the nominal plant.
    stable : bool
        Closed loop stable on every plant.
    per_plant : tuple of (dict, bool)
        The values and stability on each plant evaluated, in order.
    """

    values: dict[str, float]
    worst: dict[str, str]
    nominal: dict[str, float]
    stable: bool
    per_plant: tuple[tuple[dict[str, float], bool], ...] = ()


def overshoot(y: np.ndarray) -> float:
    """Overshoot [%] of a unit-step response ``y`` (normalized by the step)."""
    return float(max(0.0, np.max(y) - 1.0) * 100.0) if y.size else math.nan


def settling_time(t: np.ndarray, y: np.ndarray, band: float = 0.02) -> float:
    """2 % settling time [s] of a unit-step response sampled at ``t`` [s]: the first time after which ``y`` stays in
    ``1 +- band``; the horizon ``t[-1]`` plus one sample when it leaves the band at the end."""
    out = np.flatnonzero(np.abs(y - 1.0) > band)
    if out.size == 0:
        return 0.0
    k = int(out[-1])
    if k == len(t) - 1:
        return float(t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    return float(t[k + 1])


def _steps(cl: control.StateSpace, dt: float, channels: dict[str, tuple[float, float]], acts: Sequence[str],
           rate_max: dict[str, float]) -> dict[str, float]:  # fmt: skip
    """Overshoot, settling time and actuator-rate fractions of the reference steps (module docstring)."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (cl.A, cl.B, cl.C, cl.D))
    ins, outs = list(cl.input_labels), list(cl.output_labels)
    chans = [c for c in channels if CHANNELS[c][0] in ins]
    out: dict[str, float] = {}
    if not chans:
        return out
    Br = B[:, [ins.index(CHANNELS[c][0]) for c in chans]] * np.array([channels[c][0] for c in chans])
    rows = [outs.index(CHANNELS[c][1]) for c in chans]
    arows = [outs.index(a) for a in acts]
    Dr = D[:, [ins.index(CHANNELS[c][0]) for c in chans]] * np.array([channels[c][0] for c in chans])
    horizon = max(channels[c][1] for c in chans)
    n_fast = int(round(min(FAST_S, horizon) / dt))
    K = max(1, int(round(SLOW_DT / dt)))
    n_slow = max(0, int(math.ceil((horizon - n_fast * dt) / (K * dt))))
    X = np.zeros((A.shape[0], len(chans)))
    Csel = C[rows + arows]
    Dsel = Dr[rows + arows]
    fast = np.empty((n_fast + 1, len(rows) + len(arows), len(chans)))
    fast[0] = Dsel
    X = _advance(A, Br, X, n_fast, Csel, Dsel, fast[1:])
    AK = np.linalg.matrix_power(A, K)
    GK = np.zeros_like(Br)
    Ai = np.eye(A.shape[0])
    for _ in range(K):
        GK += Ai @ Br
        Ai = A @ Ai
    slow = np.empty((n_slow, len(rows), len(chans)))
    _advance(AK, GK, X, n_slow, C[rows], Dr[rows], slow)
    t = np.concatenate([np.arange(n_fast + 1) * dt, n_fast * dt + (np.arange(n_slow) + 1) * K * dt])
    for j, c in enumerate(chans):
        amp = channels[c][0]
        y = np.concatenate([fast[:, j, j], slow[:, j, j]]) / amp
        keep = t <= channels[c][1] + 1e-9
        out[f"overshoot_percent {c}"] = overshoot(y[keep])
        out[f"settling_time_s {c}"] = settling_time(t[keep], y[keep])
    for i, a in enumerate(acts):
        r = np.max(np.abs(np.diff(fast[:, len(rows) + i, :], axis=0))) / dt if n_fast else 0.0
        lim = rate_max.get(a, math.inf)
        out[f"actuator_rate_fraction {a}"] = float(r / lim) if math.isfinite(lim) and lim > 0 else 0.0
    return out


#: Samples a step response is advanced by per matrix product in :func:`_advance`.
_CHUNK = 16


def _advance(A: np.ndarray, G: np.ndarray, X: np.ndarray, n: int, C: np.ndarray, D: np.ndarray, out: np.ndarray
             ) -> np.ndarray:  # fmt: skip
    """``X[k+1] = A X[k] + G`` for ``n`` samples, ``out[k] = C X[k+1] + D``; returns the last state.

    :data:`_CHUNK` samples at a time: with ``A^j`` and ``G_j = sum_{i<j} A^i G`` (j = 1 .. chunk) precomputed, the
    states of a whole chunk are one batched product ``A^j X + G_j`` (the same recursion, unrolled).
    """
    if n <= 0:
        return X
    m = min(_CHUNK, n)
    powers = np.empty((m,) + A.shape)
    sums = np.empty((m,) + G.shape)
    P, S = A.copy(), G.copy()
    for j in range(m):
        powers[j], sums[j] = P, S
        P, S = A @ P, A @ S + G
    k = 0
    while k < n:
        c = min(m, n - k)
        Xs = powers[:c] @ X + sums[:c]  # (c, nx, cols): the states after 1 .. c samples
        out[k : k + c] = C @ Xs + D
        X = Xs[-1]
        k += c
    return X


def loop_values(ctrl: Any, plant: Plant, goals: Sequence[Goal], *, compute_delay: bool, n_freq: int = 400,
                steps: dict[str, float] | None = None) -> tuple[dict[str, float], bool]:  # fmt: skip
    """The values of ``goals`` (expanded: each at its point) for ``ctrl`` flying ``plant``.

    Parameters
    ----------
    ctrl : PIDController, LQRController or MPCController
        The design.
    plant : Plant
        The aircraft flown.
    goals : sequence of Goal
        Expanded goals (:meth:`~fwctl.design.tuning.requirements.Requirements.expand`).
    compute_delay : bool
        One sample of computation delay at the actuator inputs (as ``analyze --compute-delay``).
    n_freq : int
        Frequency grid size (``analyze``'s 400 by default).
    steps : dict of str to float
        Step size per channel [m, rad, m/s].

    Returns
    -------
    values : dict of str to float
        Goal name -> value [canonical unit] (the phase margin signed, as ``analyze`` reports it).
    stable : bool
        Whether the closed loop is stable.
    """
    if plant.condition is not None and hasattr(ctrl, "frozen"):  # a scheduled LQR: its design at that point
        ctrl = ctrl.frozen(*plant.condition)
    lm = loop_model(ctrl, plant.lin, compute_delay=compute_delay, ac=plant.ac)
    w = frequency_grid(lm.dt, n=n_freq)
    acts = list(lm.actuators)
    pts = acts + [p for p in lm.loops if p not in ACTUATORS]
    H = lm.opened(pts)
    n = len(pts)
    HA, HB, HC, HD = (np.asarray(m, dtype=float) for m in (H.A, H.B, H.C, H.D))
    ev = np.linalg.eigvals(HA + HB @ np.linalg.solve(np.eye(n) - HD, HC))
    stable = bool(np.max(np.abs(ev)) < 1.0)

    def broken_at(keep: list[int]) -> control.StateSpace:
        return close_all_but(H, keep)

    kinds = {g.kind for g in goals}
    need = {g.at for g in goals if g.kind in _MARGIN_KINDS} | ({p for p in pts} if kinds & {
        "closed_loop_damping", "crossover_separation"} else set()) | (
        {p for g in goals if g.kind == "crossover_separation" for p in (g.at, CASCADES[g.at])})  # fmt: skip
    loops = {p: broken_at([pts.index(p)]) for p in pts if p in need}
    responses = {p: freqresp(L, w)[:, 0, 0] for p, L in loops.items()}  # once per loop: margins and disk margin
    margins = {p: classical_margins(L, w, closed_loop_stable=stable, response=responses[p]) for p, L in loops.items()}
    vals: dict[str, float] = {}
    if kinds & {"Ms", "Mt", "simultaneous_disk_gain_margin_db"}:
        Lsys = broken_at(list(range(len(acts))))
        Lw = freqresp(Lsys, w)
        vals["Ms"], vals["Mt"] = sensitivity_peaks(Lw, Lsys, w)[:2]
        if "simultaneous_disk_gain_margin_db" in kinds:
            vals["simultaneous_disk_gain_margin_db"] = simultaneous_disk_margin(Lw, Lsys, w).gain_db
    vals["closed_loop_max_real"] = float(np.max(np.log(np.maximum(np.abs(ev), 1e-300)))) / lm.dt
    if "closed_loop_damping" in kinds:
        wc = [x for p in pts for x in margins[p].gain_crossovers]
        wb = max(wc) if wc else math.pi / lm.dt
        z = ev[(ev.imag >= -1e-12) & (np.abs(ev) > 1e-12)].astype(complex)
        s = np.log(z) / lm.dt
        osc = s[(np.abs(s.imag) > 1e-9) & (np.abs(s) <= wb * (1.0 + 1e-9))]
        vals["closed_loop_damping"] = float(np.min(-osc.real / np.abs(osc))) if osc.size else 1.0
    for g in goals:
        if g.kind in ("gain_margin_upper_db", "gain_margin_lower_db", "phase_margin_deg"):
            vals[g.name] = float(getattr(margins[g.at], g.kind))
        elif g.kind == "disk_gain_margin_db":
            vals[g.name] = float(disk_margin(loops[g.at], w, responses[g.at]).gain_db)
        elif g.kind in ("crossover_max_rad_s", "crossover_min_rad_s"):
            gc = margins[g.at].gain_crossovers
            vals[g.name] = (max(gc) if g.kind == "crossover_max_rad_s" else min(gc)) if gc else math.nan
        elif g.kind == "crossover_separation":
            inner, outer = margins[CASCADES[g.at]].gain_crossovers, margins[g.at].gain_crossovers
            vals[g.name] = max(inner) / max(outer) if inner and outer else math.nan
    step_goals = [g for g in goals if KINDS[g.kind].points in ("reference",) or g.kind == "actuator_rate_fraction"]
    if step_goals and stable:
        limits = {g.at: g.limit for g in goals if g.kind == "settling_time_s"}
        rates = any(g.kind == "actuator_rate_fraction" for g in goals)
        chans = {c: (float((steps or {})[c]), float(min(max(2.0 * limits.get(c, 15.0), 10.0), 120.0)))
                 for c in CHANNELS if rates or any(g.at == c for g in step_goals)}  # fmt: skip
        lim = envelope(plant.ac).actuators.rate_max
        rate_max = {a: float(lim[ACTUATORS.index(a)]) for a in acts}
        vals.update(_steps(lm.closed(), lm.dt, chans, acts, rate_max))
    for g in goals:
        vals.setdefault(g.name, vals.get(g.kind, math.nan))
    return {g.name: vals[g.name] for g in goals}, stable


def goal_score(goal: Goal, value: float, stable: bool = True) -> float:
    """Normalized score of one goal (module docstring): met at <= 1, clipped below at 0.

    A NaN value (a crossover goal of a loop without crossover, a step goal of an unstable loop) scores 0 for the
    crossover goals and 2 otherwise.
    """
    kind = KINDS[goal.kind]
    if math.isnan(value):
        return 0.0 if goal.kind.startswith("crossover_") else 2.0
    v = abs(value) if goal.kind == "phase_margin_deg" else value
    if kind.sense == ">=":
        f = 1.0 + (goal.limit - v) / kind.scale if math.isfinite(v) or v < 0 else 0.0
    else:
        f = 1.0 + (v - goal.limit) / kind.scale if math.isfinite(v) or v > 0 else 0.0
    if not math.isfinite(f):
        f = 1e3
    if not stable and goal.kind != "closed_loop_max_real":
        f = max(f, 2.0)
    return max(0.0, f)


def goal_passed(goal: Goal, value: float, stable: bool) -> bool:
    """Whether a goal holds, as ``fwctl analyze`` judges its requirements: the phase margin in magnitude, the
    stability goal strictly (``max real < limit``), every other goal only for a stable closed loop; a crossover
    goal of a loop without crossover holds."""
    if goal.kind == "closed_loop_max_real":
        return bool(value < goal.limit)
    if math.isnan(value):
        return stable and goal.kind.startswith("crossover_")
    v = abs(value) if goal.kind == "phase_margin_deg" else value
    ok = v >= goal.limit if KINDS[goal.kind].sense == ">=" else v <= goal.limit
    return bool(stable and ok)


def score(goals: Sequence[Goal], values: dict[str, float], stable: bool) -> float:
    """The objective of a design (module docstring)."""
    if not stable:
        return UNSTABLE + max(0.0, values.get("closed_loop_max_real", 0.0))
    hard = sum(max(0.0, goal_score(g, values[g.name]) - HARD_AT) for g in goals if g.hard)
    soft = [goal_score(g, values[g.name]) for g in goals if not g.hard]
    spread = SOFT_SUM * sum(max(0.0, f - 1.0) for f in soft)
    return HARD_WEIGHT * hard + (max(soft) if soft else 0.0) + spread


class Evaluator:
    """The goals' values of a design over the plants: the worst value of each goal.

    Parameters
    ----------
    plants : sequence of Plant
        The nominal aircraft first, then any perturbed ones.
    requirements : Requirements
        The merged requirements.
    points : dict of str to tuple of str
        The design's points per class (for :meth:`Requirements.expand`).
    compute_delay : bool
        One sample of computation delay at the actuator inputs.
    n_freq : int
        Frequency grid size.
    """

    def __init__(self, plants: Sequence[Plant], requirements: Requirements, points: dict[str, tuple[str, ...]], *,
                 compute_delay: bool, n_freq: int = 400) -> None:  # fmt: skip
        if not plants:
            raise ValueError("no plant to evaluate on")
        self.plants = tuple(plants)
        self.requirements = requirements
        self.goals = requirements.expand(points)
        self.compute_delay = bool(compute_delay)
        self.n_freq = int(n_freq)

    def __call__(self, ctrl: Any, every: bool = False) -> Evaluation:
        """Evaluate ``ctrl`` on every plant (stopping at the first unstable one unless ``every``)."""
        worst: dict[str, float] = {}
        where: dict[str, str] = {}
        nominal: dict[str, float] = {}
        stable = True
        per: list[tuple[dict[str, float], bool]] = []
        for k, p in enumerate(self.plants):
            vals, ok = loop_values(ctrl, p, self.goals, compute_delay=self.compute_delay, n_freq=self.n_freq,
                                   steps=self.requirements.steps)  # fmt: skip
            stable = stable and ok
            per.append((vals, ok))
            if k == 0:
                nominal = vals
            for g in self.goals:
                v = vals[g.name]
                if g.name not in worst or goal_score(g, v, ok) > goal_score(g, worst[g.name]):
                    worst[g.name], where[g.name] = v, p.label
            if not ok and not every:  # an unstable member: the others cannot make the design acceptable
                break
        return Evaluation(worst, where, nominal, stable, tuple(per))
