"""``fwctl bench``: every performance figure of the toolkit measured in one run, BLAS pinned to one thread.

One module per section: ``model`` (:mod:`fwctl.bench.model`: dynamics, RK4, 60 s of flight, trim,
linearization), ``closed_loop`` (:mod:`fwctl.bench.closed_loop`: 60 s at 100 Hz with the PID: plant,
controller and total per step, real-time factor), ``lqr`` (:mod:`fwctl.bench.lqr`: the LQR step),
``mpc`` (:mod:`fwctl.bench.mpc`: OSQP MPC against its
cvxpy twin, lon / lat / full at N = 10, 30, 50), ``mpc_backends`` (:mod:`fwctl.bench.mpc_backends`: the MPC's QP
backends OSQP and DAQP on recorded QPs against a 1e-10 reference, and the MPC step with each), ``export``
(:mod:`fwctl.bench.export`: the exported C controllers' step, timed in C), ``ekf`` (:mod:`fwctl.bench.ekf`:
predict + update per IMU step), ``campaign`` (:mod:`fwctl.bench.campaign`: Monte-Carlo throughput on 1 and 2
local workers),
``nmpc`` (:mod:`fwctl.bench.nmpc`: SQP-RTI preparation / feedback against the converged IPOPT NMPC on
closed-loop transients, both aircraft), ``gym`` (:mod:`fwctl.bench.gym`: the 100 fixed-wing-gym
scenarios with the benchmark PID) and ``analysis`` (:mod:`fwctl.bench.analysis`: the linear analysis of the
three designs at one trim). The scripts under ``benchmarks/`` are thin wrappers over these modules.
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__all__ = ["SECTIONS", "run_bench", "format_bench"]

SECTIONS = ("model", "closed_loop", "lqr", "mpc", "mpc_backends", "export", "ekf", "campaign", "nmpc", "gym",
            "analysis")


def run_bench(sections: tuple[str, ...] = SECTIONS, quick: bool = False) -> dict[str, Any]:
    """Measure the requested sections; returns the ``fwctl bench --json`` document."""
    out: dict[str, Any] = {}
    if "model" in sections:
        from fwctl.bench.model import run_model_bench

        out["model"] = {a: run_model_bench(a, quick=quick) for a in ("aerosonde", "cessna172")}
    if "closed_loop" in sections:
        from fwctl.bench.closed_loop import bench_closed_loop

        out["closed_loop"] = bench_closed_loop(repeat=3 if quick else 7)
    if "lqr" in sections:
        from fwctl.bench.lqr import bench_lqr

        out["lqr"] = bench_lqr(quick)
    if "mpc" in sections:
        from fwctl.bench.mpc import bench_mpc

        out["mpc"] = bench_mpc(quick)
    if "mpc_backends" in sections:
        from fwctl.bench.mpc_backends import bench_mpc_backends

        out["mpc_backends"] = bench_mpc_backends(quick)
    if "export" in sections:
        from fwctl.bench.export import bench_export

        out["export"] = bench_export(quick)
    if "ekf" in sections:
        from fwctl.bench.ekf import measure_ekf_step

        out["ekf"] = {a: measure_ekf_step(a, n_steps=300 if quick else 1000, rounds=2 if quick else 3)
                      for a in ("aerosonde", "cessna172")}  # fmt: skip
    if "campaign" in sections:
        from fwctl.bench.campaign import bench_campaign

        out["campaign"] = bench_campaign(quick)
    if "nmpc" in sections:
        from fwctl.bench.nmpc import bench_nmpc

        out["nmpc"] = bench_nmpc(quick)
    if "gym" in sections:
        from fwctl.bench.gym import bench_gym

        out["gym"] = bench_gym(quick)
    if "analysis" in sections:
        from fwctl.bench.analysis import bench_analysis

        out["analysis"] = bench_analysis(quick)
    return out



def format_bench(d: dict[str, Any]) -> str:
    """Readable tables of :func:`run_bench`'s document."""
    from fwctl.bench.model import format_model_bench

    lines: list[str] = []
    for res in d.get("model", {}).values():
        lines += [format_model_bench(res), ""]
    if "closed_loop" in d:
        c = d["closed_loop"]
        lines += [f"closed loop ({c['aircraft']}, PID, 60 s at 100 Hz): {c['total_s'] * 1e3:.1f} ms "
                  f"({c['realtime_factor']:.0f}x real time); per step {c['per_step_total_s'] * 1e6:.1f} us = "
                  f"plant + harness {c['per_step_plant_harness_s'] * 1e6:.1f} us + PID "
                  f"{c['pid_step_median_s'] * 1e6:.1f} us (median)"]  # fmt: skip
        if "plant_step_s" in c:
            lines += [f"  fastest run {c['per_step_total_min_s'] * 1e6:.2f} us a step ({c['realtime_factor_max']:.0f}x "
                      f"real time); plant step alone {c['plant_step_s'] * 1e6:.2f} us, harness "
                      f"{c['harness_overhead_s'] * 1e6:.2f} us ({c['harness_overhead_ratio']:.2f}x the plant step); "
                      f"load {c['load']:.1f}"]  # fmt: skip
        if "pid_compiled_speedup" in c:
            lines += [f"  PID law compiled {c['pid_step_median_s'] * 1e6:.2f} us a step, in Python "
                      f"{c['pid_step_python_median_s'] * 1e6:.2f} us ({c['pid_compiled_speedup']:.1f}x, medians); "
                      f"closed loop {c['per_step_total_min_s'] * 1e6:.2f} vs "
                      f"{c['per_step_total_python_law_min_s'] * 1e6:.2f} us a step "
                      f"({c['closed_loop_compiled_speedup']:.2f}x)"]  # fmt: skip
        if "speedup_vs_976e0d6" in c:
            b = c["baseline"]
            lines += [f"  vs 976e0d6 ({b['per_step_total_s'] * 1e6:.2f} us a step, plant step "
                      f"{b['plant_step_s'] * 1e6:.2f} us, load {b['load']:.1f}): {c['speedup_vs_976e0d6']:.2f}x faster "
                      f"({c['speedup_vs_976e0d6_normalized']:.2f}x in plant steps); with 976e0d6's control law "
                      f"(no airspeed filter) {c['per_step_total_same_law_min_s'] * 1e6:.2f} us, "
                      f"{c['speedup_vs_976e0d6_same_law']:.2f}x"]  # fmt: skip
        lines.append("")
    if "lqr" in d:
        from fwctl.bench.lqr import format_lqr

        lines += format_lqr(d["lqr"]) + [""]
    if "mpc" in d:
        lines.append("MPC per-step solve (OSQP vs cvxpy, same problem):")
        lines.append(f"  {'model':5s} {'N':>3s} {'osqp med':>10s} {'osqp p99':>10s} {'cvxpy med':>10s} {'ratio':>7s} "
                     f"{'warm it':>8s} {'cold it':>8s}")  # fmt: skip
        for r in d["mpc"]:
            lines.append(f"  {r['model']:5s} {r['N']:3d} {r['osqp_median_s'] * 1e3:8.3f}ms "
                         f"{r['osqp_p99_s'] * 1e3:8.3f}ms {r['cvxpy_median_s'] * 1e3:8.3f}ms {r['ratio']:7.1f} "
                         f"{r['warm_iters_median']:8.0f} {r['cold_iters_median']:8.0f}")  # fmt: skip
        lines.append("")
    if "mpc_backends" in d:
        from fwctl.bench.mpc_backends import format_mpc_backends

        lines += format_mpc_backends(d["mpc_backends"]) + [""]
    if "export" in d:
        from fwctl.bench.export import format_export

        lines += format_export(d["export"]) + [""]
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
        if "compare" in c:
            m = c["compare"]
            lines += [f"compare ({m['task']}, {m['runs']} runs): {m['runs_per_s_1_worker']:.2f} runs/s on 1 worker, "
                      f"{m['runs_per_s_2_workers']:.2f} on 2 ({m['speedup_2_vs_1']:.2f}x; target >= 1.8x); "
                      f"a fixed-cost task scaled {m['synthetic_speedup_2_vs_1']:.2f}x in the same sitting (load "
                      f"{m['load']:.1f})"]  # fmt: skip
    if "nmpc" in d:
        from fwctl.bench.nmpc import format_nmpc

        lines += [""] + format_nmpc(d["nmpc"])
    if "gym" in d:
        from fwctl.bench.gym import format_gym_bench

        lines += ["", format_gym_bench(d["gym"])]
    if "analysis" in d:
        from fwctl.bench.analysis import format_analysis

        lines += [""] + format_analysis(d["analysis"])
    return "\n".join(lines)
