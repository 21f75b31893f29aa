"""NMPC speed benchmark: SQP-RTI (preparation, feedback) against the converged IPOPT NMPC, same closed loops.

Each aircraft flies the transients of the standard step scenarios (altitude, course, airspeed, climbing
turn) on the nonlinear plant with the RTI controller (``make_controller("nmpc")``), and the first
``t_ipopt`` seconds of the same transients with the IPOPT controller (``make_controller("nmpc-ipopt")``,
same problem, tolerance 1e-8), one scenario after the other in the same run. (Stepping IPOPT in lockstep
inside the RTI's loop was tried first: IPOPT's working set evicts the RTI's from the caches and made the RTI
steps that follow an IPOPT solve 2-4x slower.) Times are wall-clock per phase from the solvers' own records
[s]; the first sample of each run (OSQP setup, IPOPT cold start) is excluded. The JIT compilation of the
RTI's stage function happens once per aircraft before the timed samples and is not timed. With
``BenchOptions.cpu_time`` every phase is timed in process CPU time instead (:func:`cpu_clock`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.bench.registry import BenchOptions, Section
from fwctl.design.registry import make_controller
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import model_for, run
from fwctl.sim.scenario import standard_scenario

__all__ = ["BENCH_SCENARIOS", "QP_SOLVER_SCENARIO", "SECTION", "bench_nmpc", "cpu_clock", "format_nmpc", "nmpc_rows",
           "qp_solver_rows", "transient_timings"]

FloatArray = NDArray[np.float64]

BENCH_SCENARIOS: tuple[str, ...] = ("altitude-step", "course-step", "airspeed-step", "climbing-turn")
#: The flight of :func:`qp_solver_rows` (the NMPC with each ``NMPCSettings.qp_solver``).
QP_SOLVER_SCENARIO = "climbing-turn"


def transient_timings(
    aircraft: str, scenarios: tuple[str, ...], duration: float, t_ipopt: float, N: int = 20
) -> dict[str, Any]:
    """Per-sample times of the RTI and of IPOPT on closed-loop transients of one aircraft.

    Parameters
    ----------
    aircraft : str
        Aircraft name.
    scenarios : tuple of str
        Standard scenarios to fly.
    duration : float
        Flight per scenario [s].
    t_ipopt : float
        The IPOPT controller flies the first ``t_ipopt`` seconds of each scenario [s].
    N : int
        Horizon [samples].

    Returns
    -------
    dict
        ``prep``, ``feedback``, ``total``, ``ipopt`` (arrays of wall times [s]), ``iters`` (QP iterations),
        ``fallbacks`` (RTI fallback steps), ``diverged`` (scenario names that diverged).
    """
    ac = load_aircraft(aircraft)
    model = model_for(ac)
    prep: list[float] = []
    fb: list[float] = []
    tot: list[float] = []
    ip: list[float] = []
    iters: list[int] = []
    fallbacks, diverged = 0, []
    for name in scenarios:
        sc = standard_scenario(name, ac, duration=duration)
        rti = make_controller("nmpc", ac, sc.trim, model=model, N=N)
        tr = run(sc, rti)
        if tr.diverged:
            diverged.append(name)
        s = rti.solver  # type: ignore[attr-defined]
        pt, ft = np.array(s.prep_times[1:]), np.array(s.feedback_times[1:])
        n = min(len(pt), len(ft))
        prep += pt[:n].tolist()
        fb += ft[:n].tolist()
        tot += (pt[:n] + ft[:n]).tolist()
        iters += s.iters[1:]
        fallbacks += int(rti.stats()["fallbacks"])
        ipopt = make_controller("nmpc-ipopt", ac, sc.trim, model=model, N=N)
        tr = run(standard_scenario(name, ac, duration=t_ipopt), ipopt)
        if tr.diverged:
            diverged.append(name + " (ipopt)")
        ip += ipopt.solver.solve_times[1:]  # type: ignore[attr-defined]
    return {
        "prep": np.array(prep),
        "feedback": np.array(fb),
        "total": np.array(tot),
        "ipopt": np.array(ip),
        "iters": np.array(iters),
        "fallbacks": fallbacks,
        "diverged": diverged,
    }


def nmpc_rows(
    aircraft: tuple[str, ...] = ("aerosonde", "cessna172"),
    quick: bool = False,
    N: int = 20,
    scenarios: tuple[str, ...] = BENCH_SCENARIOS,
    duration: float | None = None,
    t_ipopt: float | None = None,
) -> list[dict[str, Any]]:
    """The ``nmpc`` section: one row per aircraft with the issue's fields.

    ``rti_total`` is preparation + feedback of the same sample; ``ratio`` is the median IPOPT solve over
    the median RTI total, measured in the same run.

    Parameters
    ----------
    aircraft : tuple of str
        Aircraft names.
    quick : bool
        Shorter transients: 6 s of RTI and 1.5 s of IPOPT per scenario (else 12 s and 3 s).
    N : int
        Horizon [samples].
    scenarios : tuple of str
        Standard scenarios flown.
    duration, t_ipopt : float, optional
        Override the RTI / IPOPT flight per scenario [s].
    """
    dur, t_ip = (6.0, 1.5) if quick else (12.0, 3.0)
    dur = dur if duration is None else duration
    t_ip = t_ip if t_ipopt is None else t_ipopt
    rows = []
    for a in aircraft:
        t = transient_timings(a, scenarios, dur, t_ip, N)
        tot_med = float(np.median(t["total"]))
        ip_med = float(np.median(t["ipopt"]))
        rows.append({"aircraft": a, "N": int(N), "rti_prep_median_s": float(np.median(t["prep"])),
                     "rti_feedback_median_s": float(np.median(t["feedback"])), "rti_total_median_s": tot_med,
                     "rti_total_p99_s": float(np.percentile(t["total"], 99)), "ipopt_median_s": ip_med,
                     "ratio": ip_med / tot_med, "qp_iters_median": float(np.median(t["iters"])),
                     "fallbacks": int(t["fallbacks"])})  # fmt: skip
        if t["diverged"]:
            raise RuntimeError(f"{a}: NMPC diverged in {', '.join(t['diverged'])} during the benchmark")
    return rows


def qp_solver_rows(
    aircraft: tuple[str, ...] = ("aerosonde", "cessna172"),
    duration: float = 20.0,
    qp_solvers: tuple[str, ...] = ("osqp", "daqp"),
) -> list[dict[str, Any]]:
    """The Python NMPC step with each ``NMPCSettings.qp_solver``, one after the other on the same flight.

    Each aircraft flies :data:`QP_SOLVER_SCENARIO` for ``duration`` [s] with the registry's NMPC, once per QP solver
    (:mod:`fwctl.design.nmpc_condensed` for ``"daqp"``). ``step`` is the controller's whole ``step`` call (feedback,
    bookkeeping and the next preparation), timed around it; ``rti_total`` the RTI's preparation + feedback of the same
    sample; the first sample (solver setup) excluded.

    Returns
    -------
    list of dict
        One row per aircraft and solver: ``aircraft``, ``qp_solver``, ``scenario``, ``duration_s``,
        ``step_median_s``, ``step_p99_s``, ``rti_total_median_s``, ``qp_iters_median``, ``qp_iters_max``,
        ``fallbacks``.
    """
    import dataclasses

    from fwctl.design.nmpc import NMPCController

    rows = []
    for a in aircraft:
        ac = load_aircraft(a)
        model = model_for(ac)
        sc = standard_scenario(QP_SOLVER_SCENARIO, ac, duration=duration)
        base = make_controller("nmpc", ac, sc.trim, model=model)
        for qs in qp_solvers:
            st = dataclasses.replace(base.settings, qp_solver=qs)  # type: ignore[attr-defined]
            ctrl = NMPCController(base.model, base.lin, base.tp, st)  # type: ignore[attr-defined]  # (as the registry's)
            times: list[float] = []
            step = ctrl.step

            def timed(t: float, y: FloatArray, ref: FloatArray, step: Any = step, times: list[float] = times) -> Any:
                t0 = time.perf_counter()
                u = step(t, y, ref)
                times.append(time.perf_counter() - t0)
                return u

            ctrl.step = timed  # type: ignore[method-assign]
            tr = run(sc, ctrl)
            if tr.diverged:
                raise RuntimeError(f"{a}: the NMPC ({qs}) diverged in {QP_SOLVER_SCENARIO} during the benchmark")
            st = ctrl.stats()
            ts = np.array(times[1:])
            rows.append({"aircraft": a, "qp_solver": qs, "scenario": QP_SOLVER_SCENARIO, "duration_s": float(duration),
                         "step_median_s": float(np.median(ts)), "step_p99_s": float(np.percentile(ts, 99)),
                         "rti_total_median_s": float(st["rti_total_median_s"]),
                         "qp_iters_median": float(st["iters_median"]), "qp_iters_max": int(st["iters_max"]),
                         "fallbacks": int(st["fallbacks"])})  # fmt: skip
    return rows


@contextlib.contextmanager
def cpu_clock() -> Iterator[None]:
    """Within the block, ``time.perf_counter`` is ``time.process_time`` (the process's CPU time) [s].

    The NMPC solvers read ``time.perf_counter`` when they record a phase; this swaps the clock they read for the
    block's duration and restores it after, also on an error.
    """
    wall = time.perf_counter
    time.perf_counter = time.process_time
    try:
        yield
    finally:
        time.perf_counter = wall


def bench_nmpc(quick: bool = False, cpu_time: bool = False) -> list[dict[str, Any]]:
    """``fwctl bench --sections nmpc``: :func:`nmpc_rows` for both aircraft, then :func:`qp_solver_rows` (20 s of the
    climbing turn, 6 s with ``quick``), in wall or process CPU time.

    Each row gets ``clock``: ``"wall"`` or ``"process CPU"``; the rows of :func:`qp_solver_rows` have ``qp_solver``.
    """
    with cpu_clock() if cpu_time else contextlib.nullcontext():
        rows = nmpc_rows(quick=quick)
        rows += qp_solver_rows(duration=6.0 if quick else 20.0)
    return [{**r, "clock": "process CPU" if cpu_time else "wall"} for r in rows]


def format_nmpc(rows: list[dict[str, Any]]) -> list[str]:
    """Table lines of the ``nmpc`` section."""
    clock = rows[0].get("clock", "wall") if rows else "wall"
    qs_rows = [r for r in rows if "qp_solver" in r]
    rows = [r for r in rows if "qp_solver" not in r]
    lines = [f"NMPC per sample (SQP-RTI on OSQP vs converged IPOPT, closed-loop transients; {clock} time):",
             f"  {'aircraft':10s} {'N':>3s} {'prep med':>9s} {'fb med':>9s} {'total med':>10s} {'total p99':>10s} "
             f"{'ipopt med':>10s} {'ratio':>6s} {'qp it':>6s} {'fallb.':>6s}"]  # fmt: skip
    for r in rows:
        lines.append(f"  {r['aircraft']:10s} {r['N']:3d} {r['rti_prep_median_s'] * 1e3:7.3f}ms "
                     f"{r['rti_feedback_median_s'] * 1e3:7.3f}ms {r['rti_total_median_s'] * 1e3:8.3f}ms "
                     f"{r['rti_total_p99_s'] * 1e3:8.3f}ms {r['ipopt_median_s'] * 1e3:8.1f}ms {r['ratio']:6.0f} "
                     f"{r['qp_iters_median']:6.0f} {r['fallbacks']:6d}")  # fmt: skip
    if qs_rows:
        r0 = qs_rows[0]
        lines += [f"NMPC step by QP solver ({r0['scenario']}, {r0['duration_s']:.0f} s; {clock} time):",
                  f"  {'aircraft':10s} {'solver':6s} {'step med':>9s} {'step p99':>9s} {'rti med':>9s} "
                  f"{'qp it':>6s} {'it max':>6s} {'fallb.':>6s}"]  # fmt: skip
        for r in qs_rows:
            lines.append(f"  {r['aircraft']:10s} {r['qp_solver']:6s} {r['step_median_s'] * 1e3:7.3f}ms "
                         f"{r['step_p99_s'] * 1e3:7.3f}ms {r['rti_total_median_s'] * 1e3:7.3f}ms "
                         f"{r['qp_iters_median']:6.0f} {r['qp_iters_max']:6d} {r['fallbacks']:6d}")  # fmt: skip
    return lines


def _run(opts: BenchOptions) -> list[dict[str, Any]]:
    return bench_nmpc(opts.quick, opts.cpu_time)


SECTION = Section("nmpc", "SQP-RTI preparation / feedback against the converged IPOPT NMPC (both aircraft)", _run,
                  format_nmpc)  # fmt: skip
