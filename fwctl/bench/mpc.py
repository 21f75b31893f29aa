"""MPC speed benchmark: OSQP (warm / cold) versus the cvxpy twin on one closed-loop transient.

:func:`record_transient` flies the linear plant in closed loop with the OSQP MPC through a step of
the references and records the sequence of problems ``(z0, r, du_prev)``; :func:`replay` solves that
same sequence with any solver object (``LinearMPC`` warm or cold, ``CvxpyMPC``) and returns the wall
times and iterations, so that every solver sees identical problems. :func:`run_mpc_bench` tabulates
this over models and horizons, for an explicit plant or an aircraft at its scenario trim
(:func:`aircraft_plant`), optionally with the first-move accuracy against reference solves
(:func:`first_move_errors`). Times are wall-clock per ``solve`` call including the Python update
path [s]; ``fwctl bench`` runs them with BLAS on one thread, for stable numbers.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.bench.registry import Section
from fwctl.design.linear_common import LinearSimulator, LinearSystemLike
from fwctl.design.mpc import LinearMPC, MPCController, MPCSettings, OSQPSettings
from fwctl.design.protocol import NREF, Ref
from fwctl.model.state import Obs

__all__ = ["REFERENCE_OSQP", "SECTION", "STEPS", "aircraft_plant", "bench_mpc", "bench_one", "default_settings",
           "first_move_errors", "format_mpc", "record_transient", "replay", "replay_lockstep",
           "run_mpc_bench"]  # fmt: skip

FloatArray = NDArray[np.float64]

#: Reference step per model: altitude [m], course [rad], airspeed [m/s], sideslip [rad] increments.
STEPS: dict[str, tuple[float, float, float, float]] = {
    "lon": (20.0, 0.0, 3.0, 0.0),
    "lat": (0.0, math.radians(30.0), 0.0, 0.0),
    "full": (20.0, math.radians(30.0), 3.0, 0.0),
}


def default_settings(lin: LinearSystemLike) -> MPCSettings:
    """MPC settings for a Cessna table (docs/seed-notes.md section 3.7): its envelope, weights at its airspeed."""
    from fwctl.design.envelope import envelope
    from fwctl.design.linear_settings import BrysonWeights
    from fwctl.model.params import load_aircraft

    va = float(np.linalg.norm(np.asarray(lin.x0, dtype=float)[3:6]))
    return MPCSettings.from_envelope(envelope(load_aircraft("cessna172")), BrysonWeights.for_airspeed(va),
                                     qp_solver="osqp")  # this section measures the OSQP path (DAQP: mpc_backends)


#: Tolerances of the reference solve that the plans' accuracy is measured against (cold, polished; on the
#: Cessna transients its first moves were within ~1e-6 of solves to 1e-8, at a sixth of the cost).
REFERENCE_OSQP = OSQPSettings(
    eps_abs=1e-6, eps_rel=1e-6, polish=True, max_iter=100000, check_termination=25, warm_start=False
)


def aircraft_plant(aircraft: str, N: int = 30, model: str = "full") -> tuple[LinearSystemLike, MPCSettings]:
    """Linearization of an aircraft at the standard scenarios' trim and the controller registry's MPC settings.

    Parameters
    ----------
    aircraft : str
        Aircraft name (``"aerosonde"``, ``"cessna172"``, ...).
    N : int
        Horizon [samples].
    model : {"lon", "lat", "full"}
        Prediction model.

    Returns
    -------
    lin : LinearModel
        Linearization at :func:`fwctl.sim.scenario.scenario_trim_condition` (airspeed [m/s], altitude [m]).
    settings : MPCSettings
        What ``make_controller("mpc", ...)`` uses (20 Hz, the aircraft's limits and soft bounds).
    """
    from fwctl.design.registry import DEFAULT_DT, mpc_settings
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim
    from fwctl.sim.scenario import scenario_trim_condition

    ac = load_aircraft(aircraft)
    m = Model(ac)
    va, alt = scenario_trim_condition(ac)
    lin = linearize(m, trim(m, va, altitude=alt))
    # this section measures the OSQP path (DAQP: fwctl.bench.mpc_backends)
    return lin, dataclasses.replace(mpc_settings(ac, lin, DEFAULT_DT["mpc"], N, model), qp_solver="osqp")


def first_move_errors(
    lin: LinearSystemLike,
    settings: MPCSettings,
    problems: list[tuple[FloatArray, FloatArray, FloatArray]],
    u_first: FloatArray,
) -> FloatArray:
    """Largest deviation [rad, -] of each first move from a cold, polished solve to 1e-6 (:data:`REFERENCE_OSQP`).

    Parameters
    ----------
    lin, settings
        The plant and MPC settings the first moves were computed with (the solver settings are replaced).
    problems : list of (z0, r, du_prev)
        The recorded problems.
    u_first : ndarray, shape (len(problems), nu)
        The first moves to check.
    """
    ref = LinearMPC(
        lin,
        dataclasses.replace(
            settings, osqp=dataclasses.replace(REFERENCE_OSQP, bound_margin=settings.osqp.bound_margin)
        ),
    )
    exact = np.array([ref.solve(*p).u[0] for p in problems])
    return np.abs(np.asarray(u_first) - exact).max(axis=1)


class _Recorder:
    """Wraps a LinearMPC and records every (z0, r, du_prev) it is asked to solve."""

    def __init__(self, mpc: LinearMPC) -> None:
        self._mpc = mpc
        self.aug = mpc.aug
        self.problems: list[tuple[FloatArray, FloatArray, FloatArray]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._mpc, name)

    def solve(self, z0: FloatArray, r: FloatArray, du_prev: FloatArray) -> Any:
        self.problems.append((z0.copy(), r.copy(), du_prev.copy()))
        return self._mpc.solve(z0, r, du_prev)


def record_transient(
    lin: LinearSystemLike,
    settings: MPCSettings,
    steps: int,
    step_ref: tuple[float, float, float, float] | None = None,
    t_step: float = 0.5,
) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """Closed-loop run of the linear plant with the OSQP MPC; returns the solved problems in order.

    Parameters
    ----------
    lin : LinearSystemLike
        Linear plant (also the prediction model).
    settings : MPCSettings
        MPC settings (model, horizon, ...).
    steps : int
        Number of controller steps.
    step_ref : tuple of 4 float, optional
        Reference increments (altitude [m], course [rad], airspeed [m/s], sideslip [rad]) applied at
        ``t_step``; default :data:`STEPS` of the model.
    t_step : float
        Time of the reference step [s].
    """
    if steps < 1:
        raise ValueError("steps must be >= 1")
    rec = _Recorder(LinearMPC(lin, settings))
    ctrl = MPCController(lin, settings, mpc=rec)
    sim = LinearSimulator(lin, settings.dt)
    sim.reset()
    y = sim.observe()
    ref0 = np.zeros(NREF)
    ref0[Ref.ALTITUDE], ref0[Ref.COURSE] = -y[Obs.PD], y[Obs.CHI]
    ref0[Ref.AIRSPEED], ref0[Ref.SIDESLIP] = y[Obs.VA], y[Obs.BETA]
    inc = np.array(step_ref if step_ref is not None else STEPS[settings.model])
    for k in range(steps):
        t = k * settings.dt
        ref = ref0 + (inc if t >= t_step else 0.0)
        sim.step(ctrl.step(t, sim.observe(), ref))
    return rec.problems


def replay(
    solver: Any, problems: list[tuple[FloatArray, FloatArray, FloatArray]], first_moves: list[Any] | None = None
) -> tuple[FloatArray, FloatArray, int]:
    """Solve a recorded problem sequence; return (wall times [s], iterations, fallbacks).

    ``first_moves``, if given, receives the first move ``plan.u[0]`` of every solve.
    """
    solver.reset()
    times = np.empty(len(problems))
    iters = np.empty(len(problems))
    for k, (z0, r, du_prev) in enumerate(problems):
        t0 = time.perf_counter()
        plan = solver.solve(z0, r, du_prev)
        times[k] = time.perf_counter() - t0
        iters[k] = solver.last_info["iter"]
        if first_moves is not None:
            first_moves.append(plan.u[0].copy())
    return times, iters, int(solver.fallbacks)


def replay_lockstep(
    solvers: list[Any], problems: list[tuple[FloatArray, FloatArray, FloatArray]]
) -> list[tuple[FloatArray, FloatArray, int]]:
    """Like :func:`replay` for several solvers, alternating between them problem by problem.

    Interleaving makes a burst of load on a shared machine hit every solver alike, which keeps the
    ratios of their median times stable.
    """
    for s in solvers:
        s.reset()
    times = np.empty((len(solvers), len(problems)))
    iters = np.empty((len(solvers), len(problems)))
    for k, (z0, r, du_prev) in enumerate(problems):
        for j, s in enumerate(solvers):
            t0 = time.perf_counter()
            s.solve(z0, r, du_prev)
            times[j, k] = time.perf_counter() - t0
            iters[j, k] = s.last_info["iter"]
    return [(times[j], iters[j], int(s.fallbacks)) for j, s in enumerate(solvers)]


def bench_one(
    lin: LinearSystemLike,
    model: str,
    N: int,
    steps: int,
    cvxpy_steps: int | None,
    base: MPCSettings | None = None,
    cvxpy_solver: str = "OSQP",
    repeats: int = 3,
    accuracy: bool = False,
) -> dict[str, Any]:
    """One benchmark row (see :func:`run_mpc_bench`)."""
    from fwctl.design.mpc_cvxpy import CvxpyMPC  # cvxpy import is slow; only when benchmarking

    base = base or default_settings(lin)
    st = dataclasses.replace(base, model=model, N=N)
    problems = record_transient(lin, st, steps)
    warm = LinearMPC(lin, st)
    cold = LinearMPC(lin, dataclasses.replace(st, osqp=dataclasses.replace(st.osqp, warm_start=False)))
    moves: list[Any] = []
    tw, iw, fw = replay(warm, problems, moves)
    inaccurate = int(warm.inaccurate)
    # further passes solve the same problems with the same iterations (reset restores an adapted rho);
    # the median over passes of each pass's median / p99 is what a load burst on a shared machine
    # hardly moves (one burst during a 300-solve pass can set that pass's p99 by itself)
    passes = [tw] + [replay(warm, problems)[0] for _ in range(max(1, int(repeats)) - 1)]
    tc, ic, _ = replay(cold, problems)
    o = st.osqp
    opts = (
        {"eps_abs": o.eps_abs, "eps_rel": o.eps_rel, "max_iter": o.max_iter, "polishing": o.polish}
        if cvxpy_solver == "OSQP"
        else None
    )
    cv = CvxpyMPC(lin, st, solver=cvxpy_solver, solver_options=opts)
    sub = problems if cvxpy_steps is None else problems[: max(1, min(cvxpy_steps, len(problems)))]
    replay(cv, sub[:1])  # first solve includes cvxpy's one-off compilation; not a per-step cost
    (to, _, _), (tx, _, _) = replay_lockstep([LinearMPC(lin, st), cv], sub)
    return {
        "model": model,
        "N": N,
        "osqp_median_s": float(np.median([np.median(t) for t in passes])),
        "osqp_p99_s": float(np.median([np.percentile(t, 99) for t in passes])),
        "cvxpy_median_s": float(np.median(tx)),
        "ratio": float(np.median(tx)) / float(np.median(to)),
        "osqp_lockstep_median_s": float(np.median(to)),
        "warm_iters_median": float(np.median(iw)),
        "cold_iters_median": float(np.median(ic)),
        "cold_median_s": float(np.median(tc)),
        "fallbacks": fw,
        "n_var": warm.qp.n,
        "n_con": warm.qp.m,
        "steps": len(problems),
        "cvxpy_steps": len(sub),
        "cvxpy_solver": cvxpy_solver,
        "osqp_p99_first_pass_s": float(np.percentile(tw, 99)),
        "passes": len(passes),
        "warm_iters_p99": float(np.percentile(iw, 99)),
        "warm_iters_max": int(np.max(iw)),
        "inaccurate": inaccurate,
        **_accuracy(lin, st, problems, moves, accuracy),
    }


def _accuracy(
    lin: LinearSystemLike,
    st: MPCSettings,
    problems: list[tuple[FloatArray, FloatArray, FloatArray]],
    moves: list[Any],
    enabled: bool,
) -> dict[str, float]:
    if not enabled:
        return {}
    err = first_move_errors(lin, st, problems, np.array(moves))
    return {
        "first_move_err_median": float(np.median(err)),
        "first_move_err_p99": float(np.percentile(err, 99)),
        "first_move_err_max": float(np.max(err)),
    }


def run_mpc_bench(
    models: tuple[str, ...] = ("lon", "lat", "full"),
    horizons: tuple[int, ...] = (10, 30, 50),
    steps: int = 300,
    cvxpy_steps: int | None = None,
    lin: LinearSystemLike | None = None,
    settings: MPCSettings | None = None,
    cvxpy_solver: str = "OSQP",
    aircraft: str | None = None,
    repeats: int = 3,
    accuracy: bool = False,
) -> list[dict[str, Any]]:
    """Benchmark the OSQP MPC against the cvxpy twin on a closed-loop transient of the linear plant.

    Parameters
    ----------
    models : tuple of str
        Prediction models ("lon", "lat", "full").
    horizons : tuple of int
        Horizons N [samples].
    steps : int
        Closed-loop steps per (model, N) [samples at ``settings.dt``].
    cvxpy_steps : int, optional
        How many of those problems (the first ones) the cvxpy twin solves; default all.
    lin : LinearSystemLike, optional
        Linear plant; default the linearization of ``aircraft`` (the Cessna 172 if neither is given).
    settings : MPCSettings, optional
        Base settings (model and N are overridden per row); default the registry's settings of
        ``aircraft``, else (an explicit plant alone) :func:`default_settings`.
    cvxpy_solver : {"OSQP", "CLARABEL"}
        Solver behind cvxpy; with "OSQP" it gets the same tolerances, so the ratio measures the
        modelling-layer overhead a cvxpy user pays.
    aircraft : str, optional
        Benchmark this aircraft at the standard scenarios' trim (:func:`aircraft_plant`); ``"cessna172"`` when
        neither ``lin`` nor ``aircraft`` is given.
    repeats : int
        Passes of the warm OSQP replay (identical problems and iterations); ``osqp_median_s`` and
        ``osqp_p99_s`` are the medians over passes of each pass's median / p99, ``osqp_p99_first_pass_s``
        the p99 of the first pass alone (what ``osqp_p99_s`` was before; one load burst can set it).
    accuracy : bool
        Also measure the first moves of the warm replay against reference solves
        (:func:`first_move_errors`; fields ``first_move_err_median / _p99 / _max`` [rad, -]); costs
        ~1-5 s per row.

    Returns
    -------
    list of dict
        One row per (model, N): ``model, N, osqp_median_s, osqp_p99_s, cvxpy_median_s, ratio,
        warm_iters_median, cold_iters_median`` plus ``cold_median_s, fallbacks, n_var, n_con, steps,
        cvxpy_steps, cvxpy_solver, osqp_p99_first_pass_s, passes, warm_iters_p99, warm_iters_max,
        inaccurate``, the accuracy fields if requested and ``aircraft`` (None for an explicit plant). OSQP
        times and iterations are over all ``steps`` problems; the ratio is cvxpy median / OSQP median over the
        first ``cvxpy_steps`` problems solved in lockstep (:func:`replay_lockstep`), ``cvxpy_median_s`` over
        the same subset.
    """
    if lin is None and aircraft is None:
        aircraft = "cessna172"
    if aircraft is not None:
        lin_ac, st_ac = aircraft_plant(aircraft)
        lin = lin if lin is not None else lin_ac
        settings = settings if settings is not None else st_ac
    return [
        {
            **bench_one(lin, m, int(n), steps, cvxpy_steps, settings, cvxpy_solver, repeats, accuracy),
            "aircraft": aircraft,
        }
        for m in models
        for n in horizons
    ]


def bench_mpc(quick: bool = False) -> list[dict[str, Any]]:
    """OSQP vs cvxpy on the real Cessna linearization at the scenario trim, closed-loop transient.

    ``ratio`` compares medians over the same problems solved in lockstep (``osqp_lockstep_median_s``).
    """
    from fwctl.design.registry import mpc_settings
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    ac = load_aircraft("cessna172")
    m = Model(ac)
    lin = linearize(m, trim(m, 55.0, altitude=1524.0))
    settings = mpc_settings(ac, lin, 0.05, 30, "full")
    return run_mpc_bench(lin=lin, settings=settings, steps=80 if quick else 300, cvxpy_steps=None)


def format_mpc(rows: list[dict[str, Any]]) -> list[str]:
    """Table lines of the ``mpc`` section."""
    lines = ["MPC per-step solve (OSQP vs cvxpy, same problem):",
             f"  {'model':5s} {'N':>3s} {'osqp med':>10s} {'osqp p99':>10s} {'cvxpy med':>10s} {'ratio':>7s} "
             f"{'warm it':>8s} {'cold it':>8s}"]  # fmt: skip
    for r in rows:
        lines.append(f"  {r['model']:5s} {r['N']:3d} {r['osqp_median_s'] * 1e3:8.3f}ms "
                     f"{r['osqp_p99_s'] * 1e3:8.3f}ms {r['cvxpy_median_s'] * 1e3:8.3f}ms {r['ratio']:7.1f} "
                     f"{r['warm_iters_median']:8.0f} {r['cold_iters_median']:8.0f}")  # fmt: skip
    return lines


SECTION = Section("mpc", "OSQP MPC against its cvxpy twin on the Cessna linearization, lon / lat / full x N",
                  lambda o: bench_mpc(o.quick), format_mpc)  # fmt: skip
