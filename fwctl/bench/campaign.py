"""``fwctl bench --sections campaign``: Monte-Carlo throughput on 1 and 2 local Dask workers."""

from __future__ import annotations

from typing import Any

__all__ = ["bench_campaign", "bench_compare_mix", "compare_mix_cases", "compare_task", "synthetic_throughput"]


def bench_campaign(quick: bool = False) -> dict[str, Any]:
    """Runs per second of a real campaign (PID, 10 s altitude step per run) on 1 and 2 local workers."""
    import functools

    from fwctl.model.params import load_aircraft
    from fwctl.model.perturb import aero_fields, perturbation
    from fwctl.studies.campaign import measure_throughput
    from fwctl.studies.campaign_run import draw_specs
    from fwctl.studies.montecarlo import montecarlo_task

    n = 6 if quick else 16
    specs = draw_specs(n, 0, perturbation(0.1, aero_fields(load_aircraft("aerosonde"))))
    task = functools.partial(montecarlo_task, aircraft="aerosonde", scenario="altitude-step", controllers=("pid",),
                             wind="light")  # fmt: skip
    one = measure_throughput(task, specs, 1)
    two = measure_throughput(task, specs, 2)
    return {"task": "aerosonde altitude-step, pid, light turbulence (40 s flight + trim + compile per run)",
            "runs": n, "runs_per_s_1_worker": one, "runs_per_s_2_workers": two, "speedup_2_vs_1": two / one,
            "compare": bench_compare_mix(quick)}


def compare_mix_cases(quick: bool = False) -> list[tuple[str, str, str, str, str]]:
    """The comparison's run mix on one aircraft: every controller on true state and on EKF estimates.

    Aerosonde, light turbulence, PID / LQR / MPC x truth / EKF x the altitude and course steps (the course step
    only with ``quick``): 12 runs (6).
    """
    scenarios = ("course-step",) if quick else ("altitude-step", "course-step")
    return [("aerosonde", sc, est, "light", ctrl) for est in ("ekf", "truth") for sc in scenarios
            for ctrl in ("pid", "lqr", "mpc")]  # fmt: skip


def compare_task(spec: Any, *, duration: float) -> dict[str, Any]:
    """One comparison run as a campaign task: ``spec.params["case"]`` is the case; returns its record."""
    from fwctl.studies.compare import Settings, fly_case

    rec, _, _ = fly_case(tuple(spec.params["case"]), Settings(seed=spec.seed, duration=duration, save_runs=False))
    if "error" in rec:
        raise RuntimeError(rec["error"])
    return rec


def bench_compare_mix(quick: bool = False, duration: float = 20.0) -> dict[str, Any]:
    """Runs per second of the comparison's run mix (:func:`compare_mix_cases`, ``duration`` s each) on 1 and
    2 local workers, and the scaling ratio (target >= 1.8).

    Each worker first flies one EKF run (warm-up, not timed: imports, the EKF's and the plant's compiled
    functions, loaded from the disk cache), as in a comparison where they are paid once per worker.
    ``synthetic_speedup_2_vs_1``, measured right after on a task of fixed CPU cost
    (:func:`synthetic_throughput`), is what the machine gives two workers at that moment: on a shared machine
    it is the ceiling of ``speedup_2_vs_1``.
    """
    import functools
    import os

    from fwctl.studies.campaign import measure_throughput
    from fwctl.studies.campaign_run import RunSpec

    cases = compare_mix_cases(quick)
    specs = [RunSpec(run_id=f"case{i:03d}", seed=1, params={"case": list(c)}) for i, c in enumerate(cases)]
    task = functools.partial(compare_task, duration=duration)
    one = measure_throughput(task, specs, 1)
    two = measure_throughput(task, specs, 2)
    control = synthetic_throughput(runs=8, cpu_s=0.1, repeat=1)["speedup_2w"]
    return {"task": f"comparison mix: aerosonde, light turbulence, pid/lqr/mpc x truth/ekf, {duration:g} s per run",
            "runs": len(specs), "runs_per_s_1_worker": one, "runs_per_s_2_workers": two, "speedup_2_vs_1": two / one,
            "synthetic_speedup_2_vs_1": control, "load": os.getloadavg()[0]}





def synthetic_throughput(runs: int = 40, cpu_s: float = 0.05, repeat: int = 3) -> dict[str, Any]:
    """Dask overhead and scaling on a task of known cost: :func:`fwctl.studies.campaign.synthetic_task`.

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

    from fwctl.studies.campaign import measure_throughput, synthetic_task
    from fwctl.studies.campaign_run import draw_specs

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
