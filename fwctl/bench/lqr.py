"""``fwctl bench --sections lqr``: the LQR step (its law compiled from one CasADi expression) on both aircraft."""

from __future__ import annotations

import statistics
import time
from typing import Any

from fwctl.bench.registry import Section

__all__ = ["SECTION", "bench_lqr", "format_lqr"]

#: The numpy LQR step before its law became one compiled expression (commit ee0fa2d), as the issue measured it in
#: the comparison's compute row: 66-70 us a step.
BEFORE_US = (66.0, 70.0)


def _step_times(ctrl: Any, y: Any, ref: Any, n: int, rounds: int) -> list[float]:
    """Per-call times [s] of thread CPU time: the mean of ``n`` calls, ``rounds`` times."""
    ctrl.reset()
    out = []
    for _ in range(rounds):
        t0 = time.thread_time()
        for _ in range(n):
            ctrl.step(0.0, y, ref)
        out.append((time.thread_time() - t0) / n)
    return out


def bench_lqr(quick: bool = False) -> list[dict[str, Any]]:
    """The LQR step on the standard trim of each aircraft, compiled and interpreted (CasADi's VM, the fallback).

    Returns
    -------
    list of dict
        Per aircraft: ``step_median_s``, ``step_min_s`` (compiled) and ``interpreted_median_s``, over rounds of
        2000 (quick: 500) steps at the trim observation with a 20 m altitude step commanded.
    """
    import numpy as np

    from fwctl.design.linear_common import trim_air_data
    from fwctl.design.registry import make_controller
    from fwctl.model.params import load_aircraft
    from fwctl.sim.scenario import standard_scenario

    n, rounds = (500, 5) if quick else (2000, 9)
    out = []
    for name in ("aerosonde", "cessna172"):
        ac = load_aircraft(name)
        sc = standard_scenario("altitude-step", ac)
        x0 = np.asarray(sc.trim.x, dtype=float)
        air = trim_air_data(x0)
        y = np.concatenate([x0, [air["va"], air["alpha"], air["beta"], air["chi"]]])
        ref = np.array(sc.reference.base, dtype=float)
        ref[0] += 20.0
        row: dict[str, Any] = {"aircraft": name}
        for compiled in (True, False):
            ctrl = make_controller("lqr", ac, sc.trim)
            if not compiled:
                ctrl = type(ctrl)(ctrl.gains, compiled=False)
            ts = _step_times(ctrl, y, ref, n, rounds)
            key = "step" if compiled else "interpreted"
            row[f"{key}_median_s"] = statistics.median(ts)
            row[f"{key}_min_s"] = min(ts)
        out.append(row)
    return out


def format_lqr(rows: list[dict[str, Any]]) -> list[str]:
    """Lines of the section's table."""
    lines = [f"LQR step (law compiled from one CasADi expression; before: {BEFORE_US[0]:.0f}-{BEFORE_US[1]:.0f} us "
             "in numpy; target <= 5 us):"]  # fmt: skip
    for r in rows:
        lines.append(f"  {r['aircraft']:10s} compiled {r['step_median_s'] * 1e6:6.2f} us (median), "
                     f"interpreted {r['interpreted_median_s'] * 1e6:6.2f} us")  # fmt: skip
    return lines


SECTION = Section("lqr", "the LQR step (its law compiled from one CasADi expression) and its interpreted fallback",
                  lambda o: bench_lqr(o.quick), format_lqr)  # fmt: skip
