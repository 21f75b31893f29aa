"""``fwctl bench``: every performance figure of the toolkit measured in one run, BLAS pinned to one thread.

Sections: ``model`` (dynamics, RK4, 60 s of flight, trim, linearization), ``closed_loop`` (60 s at 100 Hz with
the PID: plant, controller and total per step, real-time factor), ``mpc`` (OSQP MPC against its cvxpy twin,
lon / lat / full at N = 10, 30, 50), ``ekf`` (predict + update per IMU step) and ``campaign`` (Monte-Carlo
throughput on 1 and 2 local workers).
"""

from __future__ import annotations

import os
import statistics
import time
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

SECTIONS = ("model", "closed_loop", "mpc", "ekf", "campaign")


class _Hold:
    """Holds the trim inputs: the plant-only baseline of the closed-loop benchmark."""

    name = "hold"

    def __init__(self, u: Any, dt: float) -> None:
        self.u, self.dt = u, dt

    def reset(self, t0: float = 0.0) -> None:
        pass

    def step(self, t: float, y: Any, ref: Any) -> Any:
        return self.u

    def stats(self) -> dict[str, Any]:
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
    hold = _Hold(sc.trim.u.copy(), 0.01)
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


def bench_mpc(quick: bool = False) -> list[dict[str, Any]]:
    """OSQP vs cvxpy on the real Cessna linearization at the scenario trim, closed-loop transient.

    ``ratio`` compares medians over the same problems solved in lockstep (``osqp_lockstep_median_s``).
    """
    from fwctl.design.mpc_bench import run_mpc_bench
    from fwctl.design.registry import _mpc_settings
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    ac = load_aircraft("cessna172")
    m = Model(ac)
    lin = linearize(m, trim(m, 55.0, altitude=1524.0))
    settings = _mpc_settings(ac, lin, 0.05, 30, "full")
    return run_mpc_bench(lin=lin, settings=settings, steps=80 if quick else 300, cvxpy_steps=None)


def bench_campaign(quick: bool = False) -> dict[str, Any]:
    """Runs per second of a real campaign (PID, 10 s altitude step per run) on 1 and 2 local workers."""
    import functools

    from fwctl.model.params import load_aircraft
    from fwctl.reports.montecarlo import _aero_fields, montecarlo_task, perturbation
    from fwctl.sim.campaign import draw_specs, measure_throughput

    n = 6 if quick else 16
    specs = draw_specs(n, 0, perturbation(0.1, _aero_fields(load_aircraft("aerosonde"))))
    task = functools.partial(montecarlo_task, aircraft="aerosonde", scenario="altitude-step", controllers=("pid",),
                             wind="light")  # fmt: skip
    one = measure_throughput(task, specs, 1)
    two = measure_throughput(task, specs, 2)
    return {"task": "aerosonde altitude-step, pid, light turbulence (40 s flight + trim + compile per run)",
            "runs": n, "runs_per_s_1_worker": one, "runs_per_s_2_workers": two, "speedup_2_vs_1": two / one}


def run_bench(sections: tuple[str, ...] = SECTIONS, quick: bool = False) -> dict[str, Any]:
    """Measure the requested sections; returns the ``fwctl bench --json`` document."""
    out: dict[str, Any] = {}
    if "model" in sections:
        from fwctl.bench_model import run_model_bench

        out["model"] = {a: run_model_bench(a, quick=quick) for a in ("aerosonde", "cessna172")}
    if "closed_loop" in sections:
        out["closed_loop"] = bench_closed_loop(repeat=3 if quick else 7)
    if "mpc" in sections:
        out["mpc"] = bench_mpc(quick)
    if "ekf" in sections:
        from fwctl.estimation.bench import measure_ekf_step

        out["ekf"] = {a: measure_ekf_step(a, n_steps=300 if quick else 1000, rounds=2 if quick else 3)
                      for a in ("aerosonde", "cessna172")}  # fmt: skip
    if "campaign" in sections:
        out["campaign"] = bench_campaign(quick)
    return out


def format_bench(d: dict[str, Any]) -> str:
    """Readable tables of :func:`run_bench`'s document."""
    from fwctl.bench_model import format_model_bench

    lines: list[str] = []
    for res in d.get("model", {}).values():
        lines += [format_model_bench(res), ""]
    if "closed_loop" in d:
        c = d["closed_loop"]
        lines += [f"closed loop ({c['aircraft']}, PID, 60 s at 100 Hz): {c['total_s'] * 1e3:.1f} ms "
                  f"({c['realtime_factor']:.0f}x real time); per step {c['per_step_total_s'] * 1e6:.1f} us = "
                  f"plant + harness {c['per_step_plant_harness_s'] * 1e6:.1f} us + PID "
                  f"{c['pid_step_median_s'] * 1e6:.1f} us (median)", ""]  # fmt: skip
    if "mpc" in d:
        lines.append("MPC per-step solve (OSQP vs cvxpy, same problem):")
        lines.append(f"  {'model':5s} {'N':>3s} {'osqp med':>10s} {'osqp p99':>10s} {'cvxpy med':>10s} {'ratio':>7s} "
                     f"{'warm it':>8s} {'cold it':>8s}")  # fmt: skip
        for r in d["mpc"]:
            lines.append(f"  {r['model']:5s} {r['N']:3d} {r['osqp_median_s'] * 1e3:8.3f}ms "
                         f"{r['osqp_p99_s'] * 1e3:8.3f}ms {r['cvxpy_median_s'] * 1e3:8.3f}ms {r['ratio']:7.1f} "
                         f"{r['warm_iters_median']:8.0f} {r['cold_iters_median']:8.0f}")  # fmt: skip
        lines.append("")
    if "ekf" in d:
        lines.append("EKF predict + update per IMU step (median):")
        for a, e in d["ekf"].items():
            med, ratio = e["median_us"], e["ratio_vs_filterpy"]
            lines.append(f"  {a}: " + ", ".join(f"{k} {v:.1f} us ({ratio[k]:.1f}x filterpy)" for k, v in med.items()))
        lines.append("")
    if "campaign" in d:
        c = d["campaign"]
        lines += [f"campaign ({c['task']}): {c['runs_per_s_1_worker']:.2f} runs/s on 1 worker, "
                  f"{c['runs_per_s_2_workers']:.2f} on 2 ({c['speedup_2_vs_1']:.2f}x)"]  # fmt: skip
    return "\n".join(lines)
