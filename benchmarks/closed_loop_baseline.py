"""Per-step figures of the PID closed loop (aerosonde altitude step, 60 s at 100 Hz) for any fwctl checkout.

``PYTHONPATH=CHECKOUT python benchmarks/closed_loop_baseline.py [REPEAT] [--raw-airspeed]`` prints one JSON line:
the minimum and median per step of the PID run (``total``), of the same run with the trim inputs held (``hold``: plant +
harness) and of the compiled plant step alone (``plant_step``), in microseconds, wall clock and (``*_cpu_*``) CPU
time of the thread (what other processes on a shared machine disturb least), and the load average. It runs
on the code before issue 16 (commit 976e0d6, a ``Plant`` with ``_eval``) as on the current one (``kernel()``),
so the two can be measured alternately in one sitting; ``fwctl.bench.closed_loop.BASELINE_976E0D6`` holds the
figures of 976e0d6 measured this way.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys
import time

import numpy as np

from fwctl.design.registry import make_controller
from fwctl.model.params import load_aircraft
from fwctl.sim import plant as plant_module
from fwctl.sim.harness import model_for, run
from fwctl.sim.scenario import standard_scenario


class Hold:
    """Holds the trim inputs."""

    name, dt = "hold", 0.01

    def __init__(self, u: np.ndarray) -> None:
        self.u = u

    def reset(self, t0: float = 0.0) -> None:
        """Nothing to clear."""

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """The trim inputs."""
        return self.u

    def stats(self) -> dict:
        """No counters."""
        return {}


def main(repeat: int, raw_airspeed: bool = False) -> dict[str, float]:
    """Measure; returns the figures [us per step]. ``raw_airspeed``: the PID without issue 11's airspeed filter
    (the control law of 976e0d6, for a like-for-like comparison)."""
    ac = load_aircraft("aerosonde")
    sc = standard_scenario("altitude-step", ac, duration=60.0)
    m = model_for(ac)
    extra = {}
    if raw_airspeed:
        from fwctl.design.airspeed_filter import AirspeedFilterSettings

        extra = {"airspeed_filter": AirspeedFilterSettings(omega=math.inf)}
    pid, hold = make_controller("pid", ac, sc.trim, model=m, **extra), Hold(sc.trim.u.copy())
    run(sc, pid)
    run(sc, hold)
    n = sc.n_steps
    p = plant_module.Plant(m, plant_module.Actuators.from_aircraft(ac), sc.dt)
    p.reset(sc.trim.x, sc.trim.u, np.zeros(6))
    ev = p._eval if hasattr(p, "_eval") else p.kernel()[0][0]

    def plant_alone() -> None:
        for _ in range(n):
            ev()

    out: dict[str, list[float]] = {"total": [], "hold": [], "plant_step": []}
    cpu: dict[str, list[float]] = {k: [] for k in out}
    for _ in range(repeat):
        for name, fn in (("total", lambda: run(sc, pid)), ("hold", lambda: run(sc, hold)), ("plant_step", plant_alone)):
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            c1, t1 = time.thread_time(), time.perf_counter()
            out[name].append((t1 - t0) / n * 1e6)
            cpu[name].append((c1 - c0) / n * 1e6)
    res = {f"{k}_min_us": min(v) for k, v in out.items()}
    res |= {f"{k}_median_us": statistics.median(v) for k, v in out.items()}
    res |= {f"{k}_cpu_min_us": min(v) for k, v in cpu.items()}  # CPU time of this thread: robust to other load
    return {k: round(v, 3) for k, v in res.items()} | {"load": round(os.getloadavg()[0], 2)}


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 15, "--raw-airspeed" in sys.argv)))
