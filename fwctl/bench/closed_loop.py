"""``fwctl bench --sections closed_loop``: 60 s of PID closed loop at 100 Hz against the plant alone."""

from __future__ import annotations

import statistics
import time
from typing import Any

__all__ = ["BASELINE_976E0D6", "HoldTrim", "bench_closed_loop", "plant_step_time"]


class HoldTrim:
    """Holds the trim inputs: the plant-only baseline of the closed-loop benchmark.

    Parameters
    ----------
    u : ndarray, shape (NU,)
        Inputs to hold (Ctrl layout) [rad, -].
    dt : float
        Sample period [s].
    """

    name = "hold"

    def __init__(self, u: Any, dt: float) -> None:
        self.u, self.dt = u, dt

    def reset(self, t0: float = 0.0) -> None:
        """Nothing to reset."""

    def step(self, t: float, y: Any, ref: Any) -> Any:
        """The held inputs, whatever the observation."""
        return self.u

    def stats(self) -> dict[str, Any]:
        """No counters."""
        return {}


#: The closed loop before issue 16 (commit 976e0d6: Python actuators and divergence checks around a compiled
#: RK4 + observation step, the PID law in Python) on the 2-core dev machine, measured with
#: ``benchmarks/closed_loop_baseline.py`` alternately with the new code (4 rounds, 2026-12-15 10:50 UTC): the
#: fastest of the 4 runs of 976e0d6, each the minimum over 15 repetitions of the CPU time of the measuring thread
#: (other agents were loading the machine, load average in ``load``; the 4 runs gave 8.91-9.28 us a step).
#: ``plant_step_s`` is that code's compiled plant step alone, measured in the same process: the ratio
#: ``per_step_total_s / plant_step_s`` compares sittings.
BASELINE_976E0D6: dict[str, Any] = {
    "commit": "976e0d6",
    "per_step_total_s": 8.911e-6,
    "per_step_plant_harness_s": 4.972e-6,
    "plant_step_s": 0.562e-6,
    "clock": "thread CPU time",
    "load": 2.01,
    "measured": "2026-12-15T10:50Z",
}


def plant_step_time(aircraft: str = "aerosonde", n: int = 6000, repeat: int = 5) -> float:
    """Minimum over ``repeat`` loops of ``n`` calls of the compiled plant step alone [s of thread CPU time per call]."""
    import numpy as np

    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import model_for
    from fwctl.sim.plant import Actuators, Plant
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft(aircraft)
    sc = standard_scenario("altitude-step", ac)
    p = Plant(model_for(ac), Actuators.from_aircraft(ac), sc.dt)
    p.reset(sc.trim.x, sc.trim.u, np.zeros(6))
    evals, _, _ = p.kernel()
    ev = evals[0]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.thread_time()
        for _ in range(n):
            ev()
        best = min(best, (time.thread_time() - t0) / n)
    return best


def bench_closed_loop(aircraft: str = "aerosonde", repeat: int = 5) -> dict[str, Any]:
    """60 s of the altitude step at 100 Hz with the PID, against the same run with a do-nothing controller.

    Returns wall-clock medians (``total_s``, ``per_step_*``) and, robust to the load of a shared machine,
    minima of the thread's CPU time (``*_min_s``, ``realtime_factor_max``); the compiled plant step alone
    (``plant_step_s``, CPU time); the harness's own cost per step (``harness_overhead_s``: the do-nothing run
    minus the plant step; ``harness_overhead_ratio`` to the plant step, target < 1.5); and the speed-up on
    :data:`BASELINE_976E0D6` (``speedup_vs_976e0d6``, CPU time against CPU time, and
    ``speedup_vs_976e0d6_normalized``, both sides counted in plant steps). The PID as shipped runs the airspeed
    filter that 976e0d6's did not have; ``speedup_vs_976e0d6_same_law`` times the PID without it (the control
    law of 976e0d6, ``per_step_total_same_law_min_s``). The PID runs its law compiled (:mod:`fwctl.design.pid_law`);
    the same run with the Python law (``compiled=False``, the reference) gives ``per_step_total_python_law_min_s``,
    ``pid_step_python_median_s`` and the ratios ``pid_compiled_speedup`` (controller step, medians) and
    ``closed_loop_compiled_speedup`` (whole closed loop, CPU-time minima), all measured in the same run.
    """
    import math
    import os

    from fwctl.design.airspeed_filter import AirspeedFilterSettings
    from fwctl.design.pid import PIDController
    from fwctl.design.registry import make_controller
    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft(aircraft)
    sc = standard_scenario("altitude-step", ac, duration=60.0)
    pid = make_controller("pid", ac, sc.trim, model=model_for(ac))
    raw = make_controller("pid", ac, sc.trim, model=model_for(ac), airspeed_filter=AirspeedFilterSettings(math.inf))
    py = PIDController(ac, sc.trim, pid.gains, pid.dt, airspeed_filter=pid.airspeed_filter.settings, compiled=False)
    hold = HoldTrim(sc.trim.u.copy(), 0.01)
    run(sc, pid)
    run(sc, hold)
    run(sc, raw)
    run(sc, py)
    totals, plants, ctrl, cpu_totals, cpu_plants, cpu_raw, steps = [], [], [], [], [], [], []
    cpu_py, ctrl_py = [], []
    for _ in range(repeat):
        steps.append(plant_step_time(aircraft, sc.n_steps, repeat=3))  # interleaved: the same machine state
        c0 = time.thread_time()
        run(sc, raw)
        cpu_raw.append(time.thread_time() - c0)
        c0 = time.thread_time()
        tr = run(sc, py)
        cpu_py.append(time.thread_time() - c0)
        ctrl_py.append(float(statistics.median(tr.compute_time)))
        t0, c0 = time.perf_counter(), time.thread_time()
        tr = run(sc, pid)
        c1, t1 = time.thread_time(), time.perf_counter()
        totals.append(t1 - t0)
        cpu_totals.append(c1 - c0)
        ctrl.append(float(statistics.median(tr.compute_time)))
        t0, c0 = time.perf_counter(), time.thread_time()
        run(sc, hold)
        c1, t1 = time.thread_time(), time.perf_counter()
        plants.append(t1 - t0)
        cpu_plants.append(c1 - c0)
    n = sc.n_steps
    step = min(steps)
    total, plant = statistics.median(totals), statistics.median(plants)
    total_min, plant_min = min(cpu_totals) / n, min(cpu_plants) / n
    out = {"aircraft": aircraft, "duration_s": 60.0, "rate_hz": 100.0, "total_s": total,
           "realtime_factor": 60.0 / total, "per_step_total_s": total / n, "per_step_plant_harness_s": plant / n,
           "pid_step_median_s": statistics.median(ctrl), "plant_only_realtime_factor": 60.0 / plant,
           "per_step_total_min_s": total_min, "per_step_plant_harness_min_s": plant_min,
           "realtime_factor_max": 60.0 / (total_min * n), "plant_step_s": step,
           "harness_overhead_s": plant_min - step, "harness_overhead_ratio": (plant_min - step) / step,
           "per_step_total_python_law_min_s": min(cpu_py) / n, "pid_step_python_median_s": statistics.median(ctrl_py),
           "load": os.getloadavg()[0]}  # fmt: skip
    out["pid_compiled_speedup"] = out["pid_step_python_median_s"] / out["pid_step_median_s"]
    out["closed_loop_compiled_speedup"] = out["per_step_total_python_law_min_s"] / total_min
    b = BASELINE_976E0D6
    if b["per_step_total_s"] > 0:
        out["baseline"] = dict(b)
        out["speedup_vs_976e0d6"] = b["per_step_total_s"] / total_min
        out["speedup_vs_976e0d6_normalized"] = (b["per_step_total_s"] / b["plant_step_s"]) / (total_min / step)
        out["per_step_total_same_law_min_s"] = raw_min = min(cpu_raw) / n
        out["speedup_vs_976e0d6_same_law"] = b["per_step_total_s"] / raw_min
    return out
