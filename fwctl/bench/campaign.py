"""``fwctl bench --sections campaign``: Monte-Carlo and comparison throughput on 1 and 2 local Dask workers.

Each mix is timed on a fresh local cluster of 1, then 2 workers (:func:`measure_mix`), with the CPU time the
workers and their child processes spent per run, and right after on a task of fixed CPU cost
(:func:`synthetic_throughput`): what the machine gave two workers at that moment, the ceiling of the mix's
speed-up on a shared machine. ``cpu_scaling`` (CPU per run on 1 worker over CPU per run on 2) is what the code
itself decides: 1.0 when a second worker adds no work per run, whatever the load.

Found while measuring (a 2-core machine shared with other jobs, load 13-21): the Monte-Carlo mix's wall-clock
speed-up follows the machine, not the code (a fixed-cost CPU task scaled 1.01x in the same minutes; 1.14-1.90x
for the mix in earlier sittings), and each Monte-Carlo run JIT-compiles its perturbed aircraft's plant with the
C compiler (0.5 s of a child process's CPU, 1.4-2.7 s of wall time with the process start-ups and files; the run
with the plant interpreted took 0.44 s, same metrics): the compile, not the flight, is the run's cost.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from fwctl.bench.registry import Section

__all__ = ["SECTION", "bench_campaign", "bench_compare_mix", "compare_mix_cases", "compare_task", "format_campaign",
           "measure_mix", "synthetic_throughput"]  # fmt: skip


def _cpu_now() -> float:
    """CPU time of this process and of its waited-for children [s] (a worker's share, children = compilers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def measure_mix(task: Callable[[Any], Mapping[str, Any]], specs: Sequence[Any], n_workers: int) -> dict[str, float]:
    """Throughput of a campaign task on a fresh local cluster and the workers' CPU time per run.

    As :func:`fwctl.studies.campaign.measure_throughput` (cluster start-up and one warm-up run per worker not timed),
    plus the CPU time of every worker process and its children over the timed window.

    Parameters
    ----------
    task : callable
        ``task(spec) -> dict``.
    specs : sequence of RunSpec
        The runs.
    n_workers : int
        Local worker processes.

    Returns
    -------
    dict
        ``runs_per_s`` [1/s] and ``cpu_s_per_run`` [s].

    Raises
    ------
    RuntimeError
        If a run fails.
    """
    from fwctl.studies.campaign import open_client
    from fwctl.studies.campaign_run import execute_run

    token = f"{os.getpid()}-{time.monotonic_ns()}"
    with open_client(None, n_workers) as client:
        client.wait_for_workers(n_workers, timeout=120)
        warm = [client.submit(execute_run, specs[0], task, key=f"warmup-{token}-{i}", workers=[a], pure=False)
                for i, a in enumerate(client.nthreads())]  # fmt: skip
        client.gather(warm)
        c0 = client.run(_cpu_now)
        t0 = time.perf_counter()
        futs = client.map(execute_run, specs, key=[f"mix-{s.run_id}-{token}" for s in specs], pure=False, task=task)
        records = client.gather(futs)
        elapsed = time.perf_counter() - t0
        c1 = client.run(_cpu_now)
    failed = [r for r in records if r["status"] != "ok"]
    if failed:
        raise RuntimeError(f"{len(failed)} run(s) failed during the measurement: {failed[0]['error']}")
    cpu = sum(c1[w] - c0[w] for w in c1)
    return {"runs_per_s": len(specs) / elapsed, "cpu_s_per_run": cpu / len(specs)}


def _mix_result(task: Callable[[Any], Mapping[str, Any]], specs: Sequence[Any], label: str) -> dict[str, Any]:
    one = measure_mix(task, specs, 1)
    two = measure_mix(task, specs, 2)
    control = synthetic_throughput(runs=8, cpu_s=0.1, repeat=1)["speedup_2w"]
    speedup = two["runs_per_s"] / one["runs_per_s"]
    return {"task": label, "runs": len(specs), "runs_per_s_1_worker": one["runs_per_s"],
            "runs_per_s_2_workers": two["runs_per_s"], "speedup_2_vs_1": speedup,
            "cpu_s_per_run_1_worker": one["cpu_s_per_run"], "cpu_s_per_run_2_workers": two["cpu_s_per_run"],
            "cpu_scaling": one["cpu_s_per_run"] / two["cpu_s_per_run"], "synthetic_speedup_2_vs_1": control,
            "speedup_over_synthetic": speedup / control, "load": os.getloadavg()[0]}  # fmt: skip


def bench_campaign(quick: bool = False) -> dict[str, Any]:
    """The Monte-Carlo mix (PID, 40 s altitude step per run on a perturbed Aerosonde) and the comparison mix.

    Returns
    -------
    dict
        The Monte-Carlo mix's ``task``, ``runs``, ``runs_per_s_1_worker``, ``runs_per_s_2_workers``,
        ``speedup_2_vs_1``, ``cpu_s_per_run_1_worker``, ``cpu_s_per_run_2_workers`` [s], ``cpu_scaling``,
        ``synthetic_speedup_2_vs_1``, ``speedup_over_synthetic``, ``load``; and ``compare``: the same fields
        for the comparison mix (:func:`bench_compare_mix`).
    """
    import functools

    from fwctl.model.params import load_aircraft
    from fwctl.model.perturb import aero_fields, perturbation
    from fwctl.studies.campaign_run import draw_specs
    from fwctl.studies.montecarlo import montecarlo_task

    n = 6 if quick else 16
    specs = draw_specs(n, 0, perturbation(0.1, aero_fields(load_aircraft("aerosonde"))))
    task = functools.partial(montecarlo_task, aircraft="aerosonde", scenario="altitude-step", controllers=("pid",),
                             wind="light")  # fmt: skip
    out = _mix_result(task, specs, "aerosonde altitude-step, pid, light turbulence (40 s flight + trim + compile "
                                   "per run)")  # fmt: skip
    return {**out, "compare": bench_compare_mix(quick)}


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
    2 local workers, the scaling ratio (target >= 1.8) and the fields of :func:`bench_campaign`.

    Each worker first flies one EKF run (warm-up, not timed: imports, the EKF's and the plant's compiled
    functions, loaded from the disk cache), as in a comparison where they are paid once per worker.
    """
    import functools

    from fwctl.studies.campaign_run import RunSpec

    cases = compare_mix_cases(quick)
    specs = [RunSpec(run_id=f"case{i:03d}", seed=1, params={"case": list(c)}) for i, c in enumerate(cases)]
    task = functools.partial(compare_task, duration=duration)
    return _mix_result(task, specs, f"comparison mix: aerosonde, light turbulence, pid/lqr/mpc x truth/ekf, "
                                    f"{duration:g} s per run")  # fmt: skip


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
    return {
        "runs": runs,
        "cpu_s": cpu_s,
        "repeat": repeat,
        "rates": rates,
        "median": med,
        "efficiency_1w": med["1 worker"] / med["serial"],
        "speedup_2w": med["2 workers"] / med["1 worker"],
    }


def format_campaign(c: dict[str, Any]) -> list[str]:
    """Lines of the ``campaign`` section."""

    def line(m: dict[str, Any], name: str) -> str:
        return (f"{name} ({m['task']}, {m['runs']} runs): {m['runs_per_s_1_worker']:.2f} runs/s on 1 worker, "
                f"{m['runs_per_s_2_workers']:.2f} on 2 ({m['speedup_2_vs_1']:.2f}x; target >= 1.8x); a fixed-cost "
                f"task {m['synthetic_speedup_2_vs_1']:.2f}x in the same sitting (load {m['load']:.1f}); CPU per run "
                f"{m['cpu_s_per_run_1_worker']:.2f} s on 1 worker, {m['cpu_s_per_run_2_workers']:.2f} on 2 "
                f"({m['cpu_scaling']:.2f}x)")  # fmt: skip

    return [line(c, "campaign"), *([line(c["compare"], "compare")] if "compare" in c else [])]


SECTION = Section("campaign", "Monte-Carlo and comparison runs per second on 1 and 2 local Dask workers",
                  lambda o: bench_campaign(o.quick), format_campaign)  # fmt: skip
