"""``fwctl bench --sections closed_loop``: 60 s of PID closed loop at 100 Hz against the plant alone.

The speed-ups are taken on a baseline measured on earlier code, shipped as data
(``fwctl/bench/baselines/closed_loop.json``, :func:`load_baseline`); with ``--baseline-checkout DIR`` the section
also measures a checkout of that code alternately with the running one in the same sitting
(:func:`compare_checkouts`, :mod:`fwctl.bench.checkout_probe`), which is how the baseline was measured.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.bench.registry import BenchOptions, Section

__all__ = ["SECTION", "HoldTrim", "bench_closed_loop", "compare_checkouts", "format_closed_loop", "load_baseline",
           "plant_step_time"]  # fmt: skip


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


def load_baseline(name: str = "closed_loop") -> dict[str, Any]:
    """A baseline shipped in ``fwctl/bench/baselines/<name>.json``: figures measured on earlier code.

    Returns
    -------
    dict
        ``commit`` (the code measured), ``per_step_total_s``, ``per_step_plant_harness_s``, ``plant_step_s`` [s of
        thread CPU time per step], ``clock``, ``load`` (load average), ``measured`` (UTC) and ``description``.
    """
    text = resources.files("fwctl.bench").joinpath("baselines", f"{name}.json").read_text()
    return dict(json.loads(text))


def plant_step_time(aircraft: str = "aerosonde", n: int = 6000, repeat: int = 5) -> float:
    """Minimum over ``repeat`` loops of ``n`` calls of the compiled plant step alone [s of thread CPU time per call]."""
    import numpy as np

    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import model_for
    from fwctl.sim.plant import Actuators, Plant
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft(aircraft)
    sc = standard_scenario("altitude-step", ac)
    p = Plant(model_for(ac), Actuators.from_aircraft(ac), sc.dt)
    p.reset(sc.trim.x, sc.trim.u, np.zeros(6))
    evals, _, _ = p.kernel()
    ev = evals[0]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.thread_time()
        for _ in range(n):
            ev()
        best = min(best, (time.thread_time() - t0) / n)
    return best


def bench_closed_loop(aircraft: str = "aerosonde", repeat: int = 5) -> dict[str, Any]:
    """60 s of the altitude step at 100 Hz with the PID, against the same run with a do-nothing controller.

    Returns wall-clock medians (``total_s``, ``per_step_*``) and, robust to the load of a shared machine,
    minima of the thread's CPU time (``*_min_s``, ``realtime_factor_max``); the compiled plant step alone
    (``plant_step_s``, CPU time); the harness's own cost per step (``harness_overhead_s``: the do-nothing run
    minus the plant step; ``harness_overhead_ratio`` to the plant step, target < 1.5); and the speed-up on the
    shipped baseline (:func:`load_baseline`, in ``baseline``: ``speedup_vs_baseline``, CPU time against CPU time,
    and ``speedup_vs_baseline_normalized``, both sides counted in plant steps). The PID as shipped runs the
    airspeed filter that the baseline's code did not have; ``speedup_vs_baseline_same_law`` times the PID
    without it (the baseline's control law, ``per_step_total_same_law_min_s``). The PID runs its law compiled
    (:mod:`fwctl.design.pid_law`); the same run with the Python law (``compiled=False``, the reference) gives
    ``per_step_total_python_law_min_s``, ``pid_step_python_median_s`` and the ratios ``pid_compiled_speedup``
    (controller step, medians) and ``closed_loop_compiled_speedup`` (whole closed loop, CPU-time minima), all
    measured in the same run.
    """
    import math

    from fwctl.design.airspeed_filter import AirspeedFilterSettings
    from fwctl.design.pid import PIDController
    from fwctl.design.registry import make_controller
    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.scenario import standard_scenario

    ac = load_aircraft(aircraft)
    sc = standard_scenario("altitude-step", ac, duration=60.0)
    pid = make_controller("pid", ac, sc.trim, model=model_for(ac))
    raw = make_controller("pid", ac, sc.trim, model=model_for(ac), airspeed_filter=AirspeedFilterSettings(math.inf))
    py = PIDController(ac, sc.trim, pid.gains, pid.dt, airspeed_filter=pid.airspeed_filter.settings, compiled=False)
    hold = HoldTrim(sc.trim.u.copy(), 0.01)
    run(sc, pid)
    run(sc, hold)
    run(sc, raw)
    run(sc, py)
    totals, plants, ctrl, cpu_totals, cpu_plants, cpu_raw, steps = [], [], [], [], [], [], []
    cpu_py, ctrl_py = [], []
    for _ in range(repeat):
        steps.append(plant_step_time(aircraft, sc.n_steps, repeat=3))  # interleaved: the same machine state
        c0 = time.thread_time()
        run(sc, raw)
        cpu_raw.append(time.thread_time() - c0)
        c0 = time.thread_time()
        tr = run(sc, py)
        cpu_py.append(time.thread_time() - c0)
        ctrl_py.append(float(statistics.median(tr.compute_time)))
        t0, c0 = time.perf_counter(), time.thread_time()
        tr = run(sc, pid)
        c1, t1 = time.thread_time(), time.perf_counter()
        totals.append(t1 - t0)
        cpu_totals.append(c1 - c0)
        ctrl.append(float(statistics.median(tr.compute_time)))
        t0, c0 = time.perf_counter(), time.thread_time()
        run(sc, hold)
        c1, t1 = time.thread_time(), time.perf_counter()
        plants.append(t1 - t0)
        cpu_plants.append(c1 - c0)
    n = sc.n_steps
    step = min(steps)
    total, plant = statistics.median(totals), statistics.median(plants)
    total_min, plant_min = min(cpu_totals) / n, min(cpu_plants) / n
    out = {"aircraft": aircraft, "duration_s": 60.0, "rate_hz": 100.0, "total_s": total,
           "realtime_factor": 60.0 / total, "per_step_total_s": total / n, "per_step_plant_harness_s": plant / n,
           "pid_step_median_s": statistics.median(ctrl), "plant_only_realtime_factor": 60.0 / plant,
           "per_step_total_min_s": total_min, "per_step_plant_harness_min_s": plant_min,
           "realtime_factor_max": 60.0 / (total_min * n), "plant_step_s": step,
           "harness_overhead_s": plant_min - step, "harness_overhead_ratio": (plant_min - step) / step,
           "per_step_total_python_law_min_s": min(cpu_py) / n, "pid_step_python_median_s": statistics.median(ctrl_py),
           "load": os.getloadavg()[0]}  # fmt: skip
    out["pid_compiled_speedup"] = out["pid_step_python_median_s"] / out["pid_step_median_s"]
    out["closed_loop_compiled_speedup"] = out["per_step_total_python_law_min_s"] / total_min
    b = load_baseline()
    out["baseline"] = b
    out["speedup_vs_baseline"] = b["per_step_total_s"] / total_min
    out["speedup_vs_baseline_normalized"] = (b["per_step_total_s"] / b["plant_step_s"]) / (total_min / step)
    out["per_step_total_same_law_min_s"] = raw_min = min(cpu_raw) / n
    out["speedup_vs_baseline_same_law"] = b["per_step_total_s"] / raw_min
    return out


def compare_checkouts(checkout: str | Path, rounds: int = 4, repeat: int = 15) -> dict[str, Any]:
    """The closed loop of another fwctl checkout and of the running code, measured alternately in one sitting.

    Each round runs :mod:`fwctl.bench.checkout_probe` in a subprocess, first with ``PYTHONPATH`` at
    ``checkout``, then at the running code's source root (and the running code a third time without its airspeed
    filter, the baseline's control law). Figures are thread CPU-time minima over ``repeat`` repetitions [us].

    Parameters
    ----------
    checkout : str or Path
        A source checkout of fwctl (the folder that holds ``fwctl/``).
    rounds : int
        Alternations.
    repeat : int
        Repetitions of each run inside a probe.

    Raises
    ------
    ValueError
        If ``checkout`` has no ``fwctl/`` folder.
    RuntimeError
        If a probe fails or measured another fwctl than the one asked for.

    Returns
    -------
    dict
        ``checkout``, ``rounds`` (the probes' outputs: ``baseline``, ``current``, ``current_same_law`` per round),
        and the ranges over rounds ``{baseline,current,current_same_law}_total_cpu_min_us`` ``[min, max]``,
        ``speedup_range`` (baseline total / current total, the round's own pair) and
        ``harness_over_plant_step`` ranges ((hold - plant step) / plant step) for both.
    """
    src = resources.files("fwctl.bench").joinpath("checkout_probe.py").read_text()
    here = Path(__file__).resolve().parents[2]

    def probe(root: Path, *args: str) -> dict[str, Any]:
        env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
        with tempfile.TemporaryDirectory() as cwd:
            r = subprocess.run([sys.executable, "-c", src, str(repeat), *args], env=env, cwd=cwd,
                               capture_output=True, text=True, check=False)  # fmt: skip
        if r.returncode != 0:
            tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"closed-loop probe failed on {root}: {tail}")
        out = dict(json.loads(r.stdout.strip().splitlines()[-1]))
        if Path(out["source"]).resolve() != root / "fwctl":
            raise RuntimeError(f"closed-loop probe of {root} measured the fwctl in {out['source']}")
        return out

    root = Path(checkout).resolve()
    if not (root / "fwctl").is_dir():
        raise ValueError(f"{root}: not a source checkout of fwctl (no fwctl/ in it)")
    runs = [{"baseline": probe(root), "current": probe(here), "current_same_law": probe(here, "--raw-airspeed")}
            for _ in range(max(1, int(rounds)))]  # fmt: skip

    def span(values: list[float]) -> list[float]:
        return [min(values), max(values)]

    out: dict[str, Any] = {"checkout": str(root), "rounds": runs}
    for k in ("baseline", "current", "current_same_law"):
        out[f"{k}_total_cpu_min_us"] = span([r[k]["total_cpu_min_us"] for r in runs])
    out["speedup_range"] = span([r["baseline"]["total_cpu_min_us"] / r["current"]["total_cpu_min_us"] for r in runs])
    for k in ("baseline", "current"):
        out[f"{k}_harness_over_plant_step"] = span(
            [(r[k]["hold_cpu_min_us"] - r[k]["plant_step_cpu_min_us"]) / r[k]["plant_step_cpu_min_us"] for r in runs]
        )
    return out


def _run(opts: BenchOptions) -> dict[str, Any]:
    out = bench_closed_loop(repeat=3 if opts.quick else 7)
    if opts.baseline_checkout is not None:
        out["checkouts"] = compare_checkouts(opts.baseline_checkout, rounds=2 if opts.quick else 4,
                                             repeat=5 if opts.quick else 15)  # fmt: skip
    return out


def format_closed_loop(c: dict[str, Any]) -> list[str]:
    """Readable lines of the ``closed_loop`` section."""
    us = 1e6
    b = c["baseline"]
    lines = [f"closed loop ({c['aircraft']}, PID, 60 s at 100 Hz): {c['total_s'] * 1e3:.1f} ms "
             f"({c['realtime_factor']:.0f}x real time); per step {c['per_step_total_s'] * us:.1f} us = "
             f"plant + harness {c['per_step_plant_harness_s'] * us:.1f} us + PID "
             f"{c['pid_step_median_s'] * us:.1f} us (median)",
             f"  fastest run {c['per_step_total_min_s'] * us:.2f} us a step ({c['realtime_factor_max']:.0f}x "
             f"real time); plant step alone {c['plant_step_s'] * us:.2f} us, harness "
             f"{c['harness_overhead_s'] * us:.2f} us ({c['harness_overhead_ratio']:.2f}x the plant step); "
             f"load {c['load']:.1f}",
             f"  PID law compiled {c['pid_step_median_s'] * us:.2f} us a step, in Python "
             f"{c['pid_step_python_median_s'] * us:.2f} us ({c['pid_compiled_speedup']:.1f}x, medians); "
             f"closed loop {c['per_step_total_min_s'] * us:.2f} vs "
             f"{c['per_step_total_python_law_min_s'] * us:.2f} us a step "
             f"({c['closed_loop_compiled_speedup']:.2f}x)",
             f"  vs {b['commit']} (baseline file: {b['per_step_total_s'] * us:.2f} us a step, plant step "
             f"{b['plant_step_s'] * us:.2f} us, load {b['load']:.1f}): {c['speedup_vs_baseline']:.2f}x faster "
             f"({c['speedup_vs_baseline_normalized']:.2f}x in plant steps); with {b['commit']}'s control law "
             f"(no airspeed filter) {c['per_step_total_same_law_min_s'] * us:.2f} us, "
             f"{c['speedup_vs_baseline_same_law']:.2f}x"]  # fmt: skip
    if "checkouts" in c:
        k = c["checkouts"]

        def rng(v: list[float], fmt: str = ".2f") -> str:
            return f"{v[0]:{fmt}}-{v[1]:{fmt}}"

        lines += [f"  measured alternately with {k['checkout']} ({len(k['rounds'])} rounds, thread CPU-time minima): "
                  f"{rng(k['baseline_total_cpu_min_us'])} us a step against {rng(k['current_total_cpu_min_us'])} "
                  f"({rng(k['current_same_law_total_cpu_min_us'])} without the airspeed filter): "
                  f"{rng(k['speedup_range'])}x faster; harness {rng(k['baseline_harness_over_plant_step'])}x vs "
                  f"{rng(k['current_harness_over_plant_step'])}x the plant step"]  # fmt: skip
    return lines


SECTION = Section("closed_loop", "60 s of PID closed loop at 100 Hz: plant, harness, PID law, real-time factor",
                  _run, format_closed_loop)  # fmt: skip
