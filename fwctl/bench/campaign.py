"""``fwctl bench --sections campaign``: Monte-Carlo throughput on 1 and 2 local Dask workers."""

from __future__ import annotations

from typing import Any

__all__ = ["bench_campaign", "synthetic_throughput"]


def bench_campaign(quick: bool = False) -> dict[str, Any]:
    """Runs per second of a real campaign (PID, 10 s altitude step per run) on 1 and 2 local workers."""
    import functools

    from fwctl.model.params import load_aircraft
    from fwctl.reports.montecarlo import aero_fields, montecarlo_task, perturbation
    from fwctl.sim.campaign import draw_specs, measure_throughput

    n = 6 if quick else 16
    specs = draw_specs(n, 0, perturbation(0.1, aero_fields(load_aircraft("aerosonde"))))
    task = functools.partial(montecarlo_task, aircraft="aerosonde", scenario="altitude-step", controllers=("pid",),
                             wind="light")  # fmt: skip
    one = measure_throughput(task, specs, 1)
    two = measure_throughput(task, specs, 2)
    return {"task": "aerosonde altitude-step, pid, light turbulence (40 s flight + trim + compile per run)",
            "runs": n, "runs_per_s_1_worker": one, "runs_per_s_2_workers": two, "speedup_2_vs_1": two / one}





def synthetic_throughput(runs: int = 40, cpu_s: float = 0.05, repeat: int = 3) -> dict[str, Any]:
    """Dask overhead and scaling on a task of known cost: :func:`fwctl.sim.campaign.synthetic_task`.

    The baseline, measured in the same call, is a serial loop calling the task directly (no Dask).

    Parameters
    ----------
    runs : int
        Runs per measurement.
    cpu_s : float
        CPU time each run burns [s].
    repeat : int
        Repetitions; medians are reported.

    Returns
    -------
    dict
        ``rates`` (runs/s per repetition for ``serial``, ``1 worker``, ``2 workers``), their ``median``,
        ``efficiency_1w`` = 1 worker / serial (1.0 = no Dask overhead) and ``speedup_2w`` = 2 / 1 workers.
    """
    import statistics
    import time

    from fwctl.sim.campaign import draw_specs, measure_throughput, synthetic_task

    specs = draw_specs(runs, 0, lambda rng: {"cpu_s": cpu_s})

    def serial() -> float:
        t0 = time.perf_counter()
        for spec in specs:
            synthetic_task(spec)
        return len(specs) / (time.perf_counter() - t0)

    rates: dict[str, list[float]] = {"serial": [], "1 worker": [], "2 workers": []}
    for _ in range(repeat):
        rates["serial"].append(serial())
        rates["1 worker"].append(measure_throughput(synthetic_task, specs, n_workers=1))
        rates["2 workers"].append(measure_throughput(synthetic_task, specs, n_workers=2))
    med = {k: statistics.median(v) for k, v in rates.items()}
    return {"runs": runs, "cpu_s": cpu_s, "repeat": repeat, "rates": rates, "median": med,
            "efficiency_1w": med["1 worker"] / med["serial"], "speedup_2w": med["2 workers"] / med["1 worker"]}
