"""Tune a design to its requirements: multi-start bounded Nelder-Mead on log-parameters (scipy).

The search variables are ``x_i = log(p_i / p0_i)``, bounded by each parameter's search range
(:mod:`fwctl.design.tuning.parameters`). The objective is :func:`fwctl.design.tuning.objective.score`: exact
penalties on the hard goals plus the worst soft goal, a nonsmooth function that a simplex method handles without
gradients. Steps:

1. evaluate the starting design;
2. probe each parameter once (a factor ``e^PROBE``): a parameter that changes no goal's value (or, cheaper, none
   of the controller's linear matrices) is *inactive* (a large-signal setting, a weight the controller does not
   use) and stays as it is;
3. Nelder-Mead (``scipy.optimize.minimize``, ``method="Nelder-Mead"``, adaptive, with bounds) from the best
   point so far, restarted from the best point with a fresh simplex of smaller size and random signs (seeded)
   while a restart still improves the objective, until the evaluation or time budget is spent.

A design the parameters cannot make (the settings' validation, a loop the successive-loop closure cannot close)
scores :data:`REJECTED`. Every evaluation is cached by its rounded ``x``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

from fwctl.design.tuning.parameters import Parameter

__all__ = ["TuneResult", "tune", "PROBE", "REJECTED", "STEP"]

#: Log-step of the activity probe [-] (a factor 1.22).
PROBE = 0.2
#: Objective of a design that cannot be made [-].
REJECTED = 1.0e6
#: Initial simplex size of the first start, in log-parameter [-] (a factor 1.65).
STEP = 0.5


class _Budget(Exception):
    """The evaluation or time budget is spent."""


@dataclass(frozen=True)
class TuneResult:
    """The best design found.

    Attributes
    ----------
    values : dict of str to float
        Parameter -> best value [its unit] (every parameter, inactive ones at their start value).
    objective, objective_start : float
        Objective of the best and of the starting design [-].
    active : tuple of str
        The parameters searched.
    evaluations : int
        Objective evaluations (designs made and analysed), including the probes.
    seconds : float
        Wall time [s].
    restarts : int
        Nelder-Mead starts run.
    stopped : str
        Why it stopped: ``"converged"``, ``"evaluations"`` or ``"seconds"``.
    """

    values: dict[str, float]
    objective: float
    objective_start: float
    active: tuple[str, ...]
    evaluations: int
    seconds: float
    restarts: int
    stopped: str


def _signature(signature: Callable[[dict[str, float]], Any], values: dict[str, float]) -> Any:
    try:
        return np.asarray(signature(values), dtype=float)
    except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
        return None


def tune(objective: Callable[[dict[str, float]], tuple[float, Any]], params: Sequence[Parameter], *,
         max_evaluations: int = 400, max_seconds: float = 45.0, seed: int = 0,
         progress: Callable[[str], None] | None = None, tol: float = 1e-4,
         signature: Callable[[dict[str, float]], Any] | None = None) -> TuneResult:  # fmt: skip
    """Minimize ``objective`` over the parameters (module docstring).

    Parameters
    ----------
    objective : callable
        ``objective(values) -> (J, signature)``: the objective of the design with these parameter values [their
        units], and any array-like that changes whenever a goal's value changes (the activity probe compares
        it); it raises ``ValueError`` for a design that cannot be made.
    params : sequence of Parameter
        The candidate parameters with their start values and bounds.
    max_evaluations : int
        Evaluation budget (>= 1).
    max_seconds : float
        Time budget [s] (> 0) in CPU time of this process (the wall time on an unloaded machine; on a machine shared
        with other jobs the wall time is longer, the evaluations the same); the running evaluation completes.
    seed : int
        Seed of the restarts' random simplex signs.
    progress : callable, optional
        Receives one line per improvement and per restart.
    tol : float
        A restart that improves the objective by less than this (relative) ends the search [-].
    signature : callable, optional
        ``signature(values) -> array-like``: a cheaper stand-in for the objective's signature in the activity probe
        (e.g. the controller's linear matrices: a parameter that changes none of them changes no goal); the probes
        then cost no evaluation.

    Raises
    ------
    ValueError
        On an empty parameter list or a bad budget.
    """
    if not params:
        raise ValueError("no parameter to tune")
    if max_evaluations < 1 or not max_seconds > 0:
        raise ValueError(f"budgets must be positive, got {max_evaluations} evaluations, {max_seconds} s")
    say = progress or (lambda s: None)
    t0, c0 = time.perf_counter(), time.process_time()
    p0 = np.array([p.value for p in params])
    lo = np.log(np.array([p.lower for p in params]) / p0)
    hi = np.log(np.array([p.upper for p in params]) / p0)
    names = [p.name for p in params]
    cache: dict[tuple[int, ...], tuple[float, Any]] = {}
    best = {"J": math.inf, "x": np.zeros(len(params)), "n": 0}
    stop = {"why": "converged"}

    def values_of(x: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(names, p0 * np.exp(np.clip(x, lo, hi)), strict=True)}

    def full(x: np.ndarray) -> tuple[float, Any]:
        x = np.clip(x, lo, hi)
        key = tuple(np.round(x * 1e6).astype(int))
        if key in cache:
            return cache[key]
        if best["n"] >= max_evaluations:
            stop["why"] = "evaluations"
            raise _Budget
        if time.process_time() - c0 > max_seconds:
            stop["why"] = "seconds"
            raise _Budget
        best["n"] += 1
        try:
            out = objective(values_of(x))
        except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
            out = (REJECTED, None)
        cache[key] = out
        if out[0] < best["J"] - 1e-12:
            if math.isfinite(best["J"]):
                say(f"evaluation {best['n']}: objective {out[0]:.4g}")
            best["J"], best["x"] = out[0], x.copy()
        return out

    active = list(range(len(params)))
    J0 = math.inf
    restarts = 0
    try:
        J0, sig0 = full(np.zeros(len(params)))
        say(f"start: objective {J0:.4g}")
        if signature is not None:
            sig0 = _signature(signature, values_of(np.zeros(len(params))))
        active = []
        for i in range(len(params)):
            x = np.zeros(len(params))
            x[i] = PROBE if hi[i] >= PROBE else -PROBE
            sig = full(x)[1] if signature is None else _signature(signature, values_of(x))
            if sig0 is None or sig is None or not np.allclose(np.asarray(sig, dtype=float), np.asarray(
                    sig0, dtype=float), rtol=1e-9, atol=1e-12, equal_nan=True):  # fmt: skip
                active.append(i)
        say(f"{len(active)} of {len(params)} parameters active: {', '.join(names[i] for i in active)}")
        rng = np.random.default_rng(seed)
        step = STEP
        while active:
            base = best["x"].copy()
            J_before = best["J"]

            def sub(z: np.ndarray, base: np.ndarray = base) -> float:
                x = base.copy()
                x[active] = z
                return full(x)[0]

            z0 = base[active]
            signs = rng.choice([-1.0, 1.0], size=len(active))
            simplex = np.vstack([z0] + [z0 + step * signs[k] * np.eye(len(active))[k] for k in range(len(active))])
            simplex = np.clip(simplex, lo[active], hi[active])
            restarts += 1
            say(f"start {restarts}: simplex {step:.3g} in log-parameters, objective {J_before:.4g}")
            scipy.optimize.minimize(sub, z0, method="Nelder-Mead", bounds=list(zip(lo[active], hi[active],
                                                                                    strict=True)),
                                    options={"initial_simplex": simplex, "adaptive": True, "xatol": 1e-4,
                                             "fatol": 1e-7, "maxfev": 10**9})  # fmt: skip
            if J_before - best["J"] <= tol * max(1.0, abs(J_before)):
                break
            step = max(0.05, 0.6 * step)
    except _Budget:
        pass
    return TuneResult(values=values_of(best["x"]), objective=float(best["J"]), objective_start=float(J0),
                      active=tuple(names[i] for i in active), evaluations=int(best["n"]),
                      seconds=time.perf_counter() - t0, restarts=restarts, stopped=stop["why"])  # fmt: skip
