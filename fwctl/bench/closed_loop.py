"""``fwctl bench --sections closed_loop``: 60 s of PID closed loop at 100 Hz against the plant alone."""

from __future__ import annotations

import statistics
import time
from typing import Any

__all__ = ["HoldTrim", "bench_closed_loop"]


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


def bench_closed_loop(aircraft: str = "aerosonde", repeat: int = 5) -> dict[str, Any]:
    """60 s of the altitude step at 100 Hz with the PID, against the same run with a do-nothing controller."""
    from fwctl.design.registry import make_controller
    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft(aircraft)
    sc = standard_scenario("altitude-step", ac, duration=60.0)
    pid = make_controller("pid", ac, sc.trim, model=model_for(ac))
    hold = HoldTrim(sc.trim.u.copy(), 0.01)
    run(sc, pid)
    totals, plants, ctrl = [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        tr = run(sc, pid)
        totals.append(time.perf_counter() - t0)
        ctrl.append(float(statistics.median(tr.compute_time)))
        t0 = time.perf_counter()
        run(sc, hold)
        plants.append(time.perf_counter() - t0)
    n = sc.n_steps
    total, plant = statistics.median(totals), statistics.median(plants)
    return {"aircraft": aircraft, "duration_s": 60.0, "rate_hz": 100.0, "total_s": total,
            "realtime_factor": 60.0 / total, "per_step_total_s": total / n, "per_step_plant_harness_s": plant / n,
            "pid_step_median_s": statistics.median(ctrl), "plant_only_realtime_factor": 60.0 / plant}  # fmt: skip



