"""Benchmark section ``gym``: the 100 fixed-wing-gym scenarios flown by the benchmark PID (target < 60 s).

Measured in one process: the plant compilation (once), then ``repeat`` passes over the test set, each timed
as a whole; the median pass and, as a baseline measured in the same run, the time of the plant steps alone
(the compiled X8 step with actuator states called the same number of times), so that the ratio says what
the protocol loop (controller, goal and error bookkeeping, target schedule, metrics) adds to the plant.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from fwctl.bench.registry import Section
from fwctl.gym.benchmark import run_benchmark
from fwctl.gym.protocol import GymProtocol, actuated_model
from fwctl.gym.testset import load_test_set
from fwctl.model.params import load_aircraft

__all__ = ["SECTION", "TARGET_S", "bench_gym", "format_gym_bench"]

#: The issue's target for the 100 scenarios with gym-pid [s].
TARGET_S = 60.0


def bench_gym(quick: bool = False, controller: str = "gym-pid") -> dict[str, Any]:
    """Time the test set with ``controller``: medians over passes, and the plant-only baseline.

    Returns
    -------
    dict
        ``controller``, ``scenarios``, ``steps`` (all episodes), ``compile_s``, ``pass_s`` (every pass),
        ``median_s``, ``per_step_us``, ``plant_per_step_us`` (baseline), ``ratio_vs_plant``,
        ``success_pct`` (all channels, the issue asks 100 for gym-pid), ``target_s`` and ``within_target``.
    """
    ac = load_aircraft("x8")
    sc = load_test_set()
    t0 = time.perf_counter()
    model = actuated_model(ac, GymProtocol().n_sub)
    fn = model.step_fn
    compile_s = time.perf_counter() - t0
    passes, steps, success = [], 0, float("nan")
    for _ in range(1 if quick else 3):
        res = run_benchmark(controller, sc, ac)
        passes.append(res.wall_time)
        steps = sum(ep.steps for ep in res.episodes)
        success = res.row["success_pct"]["all"]
    buf, ev = fn.buffer()
    x, xa, cmd, w, dt = sc[0].x0.copy(), np.zeros(7), np.array([0.0, 0.0, 0.0, 0.5]), np.zeros(6), np.array([0.01])
    outs = [np.zeros(12), np.zeros(7), np.zeros(4), np.zeros(16), np.zeros(2)]
    for i, a in enumerate((x, xa, cmd, w, dt)):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate(outs):
        buf.set_res(i, memoryview(a))
    n = min(steps, 20000)
    t0 = time.perf_counter()
    for _ in range(n):
        ev()
    plant_us = (time.perf_counter() - t0) / n * 1e6
    med = statistics.median(passes)
    per_step = med / steps * 1e6
    return {"controller": controller, "scenarios": len(sc), "steps": steps, "compile_s": compile_s,
            "pass_s": passes, "median_s": med, "per_step_us": per_step, "plant_per_step_us": plant_us,
            "ratio_vs_plant": per_step / plant_us, "success_pct": success, "target_s": TARGET_S,
            "within_target": med < TARGET_S}  # fmt: skip


def format_gym_bench(d: dict[str, Any]) -> str:
    """One line of :func:`bench_gym`'s result."""
    return (f"fixed-wing-gym ({d['controller']}, {d['scenarios']} scenarios, {d['success_pct']:.0f} % success, "
            f"{d['steps']} steps): median "
            f"{d['median_s']:.2f} s (target < {d['target_s']:.0f} s), {d['per_step_us']:.1f} us a step = "
            f"{d['ratio_vs_plant']:.2f}x the plant step alone ({d['plant_per_step_us']:.1f} us); "
            f"plant compilation {d['compile_s']:.1f} s")  # fmt: skip


SECTION = Section("gym", "the 100 fixed-wing-gym scenarios flown by the benchmark PID, against the plant alone",
                  lambda o: bench_gym(o.quick), lambda d: [format_gym_bench(d)])  # fmt: skip
