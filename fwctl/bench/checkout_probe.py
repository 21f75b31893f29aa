"""Per-step figures of the PID closed loop for any fwctl checkout, run as a script in a subprocess.

:func:`fwctl.bench.closed_loop.compare_checkouts` runs this file's source (``python -c``) with
``PYTHONPATH`` set to a checkout, alternately for that checkout and for the running code, so that two versions
are measured in one sitting. It therefore imports only names that fwctl has had since before issue 16 (commit
976e0d6: a ``Plant`` with ``_eval``; later ones have ``kernel()``) and holds its own do-nothing controller.

Measured (Aerosonde altitude step, 60 s at 100 Hz, after a warm-up run): per step of the PID run (``total``),
of the same run with the trim inputs held (``hold``: plant + harness) and of the compiled plant step alone
(``plant_step``), in microseconds, as minima and medians over ``repeat`` repetitions of the wall clock and
(``*_cpu_*``) of the CPU time of the thread, which other processes on a shared machine disturb least; and the
load average, and which fwctl was measured. ``--raw-airspeed``: the PID without issue 11's airspeed filter
(the control law of 976e0d6).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys
import time
from typing import Any

__all__ = ["measure"]


class _Hold:
    """Holds the trim inputs (a do-nothing controller)."""

    name, dt = "hold", 0.01

    def __init__(self, u: Any) -> None:
        self.u = u

    def reset(self, t0: float = 0.0) -> None:
        """Nothing to clear."""

    def step(self, t: float, y: Any, ref: Any) -> Any:
        """The trim inputs."""
        return self.u

    def stats(self) -> dict[str, Any]:
        """No counters."""
        return {}


def measure(repeat: int = 15, raw_airspeed: bool = False) -> dict[str, Any]:
    """The figures [us per step] of the fwctl that is imported (see the module's docstring).

    Parameters
    ----------
    repeat : int
        Repetitions of each of the three runs (interleaved).
    raw_airspeed : bool
        Fly the PID without the airspeed filter (needs a checkout that has one).

    Returns
    -------
    dict
        ``{total,hold,plant_step}_{min,median}_us``, ``{total,hold,plant_step}_cpu_min_us``, ``load`` and
        ``source`` (the folder of the fwctl package measured).
    """
    import numpy as np

    from fwctl.design.registry import make_controller
    from fwctl.model.params import load_aircraft
    from fwctl.sim import plant as plant_module
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft("aerosonde")
    sc = standard_scenario("altitude-step", ac, duration=60.0)
    m = model_for(ac)
    extra = {}
    if raw_airspeed:
        from fwctl.design.airspeed_filter import AirspeedFilterSettings

        extra = {"airspeed_filter": AirspeedFilterSettings(omega=math.inf)}
    pid, hold = make_controller("pid", ac, sc.trim, model=m, **extra), _Hold(sc.trim.u.copy())
    run(sc, pid)
    run(sc, hold)
    n = sc.n_steps
    p = plant_module.Plant(m, plant_module.Actuators.from_aircraft(ac), sc.dt)
    p.reset(sc.trim.x, sc.trim.u, np.zeros(6))
    ev = p._eval if hasattr(p, "_eval") else p.kernel()[0][0]

    def plant_alone() -> None:
        for _ in range(n):
            ev()

    wall: dict[str, list[float]] = {"total": [], "hold": [], "plant_step": []}
    cpu: dict[str, list[float]] = {k: [] for k in wall}
    for _ in range(repeat):
        for name, fn in (("total", lambda: run(sc, pid)), ("hold", lambda: run(sc, hold)), ("plant_step", plant_alone)):
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            c1, t1 = time.thread_time(), time.perf_counter()
            wall[name].append((t1 - t0) / n * 1e6)
            cpu[name].append((c1 - c0) / n * 1e6)
    res = {f"{k}_min_us": min(v) for k, v in wall.items()}
    res |= {f"{k}_median_us": statistics.median(v) for k, v in wall.items()}
    res |= {f"{k}_cpu_min_us": min(v) for k, v in cpu.items()}
    import fwctl

    source = os.path.dirname(os.path.abspath(fwctl.__file__))
    return {k: round(v, 3) for k, v in res.items()} | {"load": round(os.getloadavg()[0], 2), "source": source}


if __name__ == "__main__":
    print(json.dumps(measure(int(sys.argv[1]) if len(sys.argv) > 1 else 15, "--raw-airspeed" in sys.argv)))
