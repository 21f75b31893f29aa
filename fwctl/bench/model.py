"""Benchmarks of the flight model: dynamics evaluation, RK4 step, 60 s of flight, trim, linearization.

The ``model`` section of ``fwctl bench`` (both shipped aircraft). Each figure is the median of repeated timings in
this process; ratios compare against baselines measured in the same run (the numpy evaluation of the same
dynamics, the interpreted CasADi simulator).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from fwctl.bench.registry import BenchOptions, Section
from fwctl.model.dynamics import Model, derivatives, jit_available
from fwctl.model.frames import NUMPY
from fwctl.model.linearize import linearize
from fwctl.model.params import load_aircraft
from fwctl.model.trim import trim

__all__ = ["SECTION", "format_model_bench", "median_time", "run_model_bench"]


def median_time(fn: Callable[[], Any], repeat: int, inner: int = 1) -> float:
    """Median over ``repeat`` timings of ``inner`` calls, per call [s]."""
    fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner)
    return statistics.median(samples)


def run_model_bench(aircraft: str = "aerosonde", quick: bool = False) -> dict[str, Any]:
    """Time the model's numeric paths; returns medians [s] and real-time factors."""
    ac = load_aircraft(aircraft)
    m = Model(ac)
    Va = 25.0 if aircraft == "aerosonde" else 62.3866
    alt = 100.0 if aircraft == "aerosonde" else 1524.0
    tp = trim(m, Va, altitude=alt)
    x, u, w = tp.x, tp.u, np.zeros(6)
    r = 5 if quick else 15
    n = 6000
    U = np.tile(u, (n, 1))
    buf_x = np.zeros(12)
    buf, ev = m.rk4.buffer()
    dt_arr = np.array([0.01])
    for i, a in enumerate((x, u, w, dt_arr)):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(buf_x))
    out: dict[str, Any] = {"aircraft": aircraft, "jit": jit_available()}
    out["dynamics_numpy_s"] = median_time(lambda: derivatives(ac, x, u, w, ops=NUMPY), r, 200)
    out["dynamics_casadi_s"] = median_time(lambda: m.f(x, u, w), r, 200)
    out["rk4_step_s"] = median_time(lambda: m.rk4(x, u, w, 0.01), r, 200)
    out["rk4_step_buffer_s"] = median_time(ev, r, 2000)
    out["flight_60s_100hz_s"] = median_time(lambda: m.simulate(x, U, 0.01), r)
    sim_vm = m.simulator(n, jit=False)
    Wz = np.zeros((6, n))
    out["flight_60s_100hz_interpreted_s"] = median_time(lambda: sim_vm(x, U.T, Wz, 0.01), r)
    out["realtime_factor"] = 60.0 / out["flight_60s_100hz_s"]
    out["trim_s"] = median_time(lambda: trim(m, Va, gamma=0.02, R=4 * Va**2 / 9.81, altitude=alt), r, 10)
    out["linearize_s"] = median_time(lambda: linearize(m, tp), r, 20)
    out["casadi_vs_numpy_ratio"] = out["dynamics_numpy_s"] / out["dynamics_casadi_s"]
    return out


def format_model_bench(d: dict[str, Any]) -> str:
    """A readable table of :func:`run_model_bench`'s result."""
    us = 1e6
    return "\n".join(
        [
            f"model benchmark ({d['aircraft']}, JIT {'on' if d['jit'] else 'off'}), medians:",
            f"  dynamics, numpy            {d['dynamics_numpy_s'] * us:9.1f} us",
            f"  dynamics, CasADi call      {d['dynamics_casadi_s'] * us:9.1f} us",
            f"  RK4 step, CasADi call      {d['rk4_step_s'] * us:9.1f} us",
            f"  RK4 step, CasADi buffer    {d['rk4_step_buffer_s'] * us:9.2f} us",
            f"  60 s at 100 Hz (mapaccum)  {d['flight_60s_100hz_s'] * 1e3:9.2f} ms"
            f"  ({d['realtime_factor']:.0f}x real time)",
            f"  60 s, interpreted SX       {d['flight_60s_100hz_interpreted_s'] * 1e3:9.2f} ms",
            f"  trim (climbing turn)       {d['trim_s'] * 1e3:9.3f} ms",
            f"  linearization              {d['linearize_s'] * 1e3:9.3f} ms",
        ]
    )


def _run(opts: BenchOptions) -> dict[str, Any]:
    return {a: run_model_bench(a, quick=opts.quick) for a in ("aerosonde", "cessna172")}


def _format(d: dict[str, Any]) -> list[str]:
    lines: list[str] = []
    for res in d.values():
        lines += [*format_model_bench(res).splitlines(), ""]
    return lines[:-1]


SECTION = Section("model", "dynamics, RK4 step, 60 s of flight, trim, linearization (both aircraft)", _run, _format)
