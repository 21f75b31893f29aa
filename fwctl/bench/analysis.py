"""``fwctl bench --sections analysis``: the linear analysis of the three designs at one trim (target < 1 s).

Per aircraft at its cruise trim: the median wall time of :func:`fwctl.design.analysis.analyze` for the PID,
LQR and MPC designs (the loops joined in closed form, margins and disk margins at every break point, the
simultaneous disk margin, S / T peaks, labelled poles and gain tables), their sum against the 1 s target, and,
measured in the same run for scale, the median time to make each design (``make_controller``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from fwctl.bench.registry import Section

__all__ = ["SECTION", "TARGET_S", "bench_analysis", "format_analysis"]

_DESIGNS = ("pid", "lqr", "mpc")
TARGET_S = 1.0


def bench_analysis(quick: bool = False, aircraft: tuple[str, ...] = ("aerosonde", "cessna172")) -> list[dict[str, Any]]:
    """Median times [s] of designing and of analysing each design, per aircraft.

    Parameters
    ----------
    quick : bool
        3 repetitions instead of 7.
    aircraft : tuple of str
        Aircraft to measure (each at its cruise trim).

    Returns
    -------
    list of dict
        ``{"aircraft", "Va", "altitude", "design_median_s": {name: s}, "analysis_median_s": {name: s},
        "analysis_total_median_s", "target_s", "ratio_to_target", "sensitivities_textbook_pid_median_s",
        "sensitivities_textbook_pid_failing"}``: the last two time :func:`~fwctl.design.analysis.sensitivity.
        sensitivities` on the textbook PID (``method = "textbook"``), whose failing requirements it ranks.
    """
    from dataclasses import replace

    from fwctl.design.analysis.report import analyze
    from fwctl.design.analysis.sensitivity import sensitivities
    from fwctl.design.pid import PIDController
    from fwctl.design.pid_design import design_pid, pid_design_for
    from fwctl.design.registry import make_controller
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    reps = 3 if quick else 7
    rows = []
    for name in aircraft:
        ac = load_aircraft(name)
        model = Model(ac)
        tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
        lin = linearize(model, tp)
        design_t: dict[str, list[float]] = {c: [] for c in _DESIGNS}
        ctrls = {}
        for c in _DESIGNS:
            for _ in range(reps):
                t0 = time.perf_counter()
                ctrls[c] = make_controller(c, ac, tp, model=model, lin=lin)
                design_t[c].append(time.perf_counter() - t0)
            analyze(ac, lin, ctrls[c])  # warm-up (imports, caches)
        an_t: dict[str, list[float]] = {c: [] for c in _DESIGNS}
        totals = []
        for _ in range(reps):
            tot = 0.0
            for c in _DESIGNS:
                t0 = time.perf_counter()
                analyze(ac, lin, ctrls[c])
                dt = time.perf_counter() - t0
                an_t[c].append(dt)
                tot += dt
            totals.append(tot)
        total = float(np.median(totals))
        # the design sensitivities of the failing requirements (fwctl analyze's default), on the textbook PID,
        # which fails some (the shipped designs fail none, so their sensitivities cost nothing)
        textbook = PIDController(ac, tp, design_pid(ac, tp, replace(pid_design_for(ac), method="textbook")))
        an_textbook = analyze(ac, lin, textbook)
        sens_t = []
        for _ in range(reps):
            t0 = time.perf_counter()
            out = sensitivities(an_textbook, ac, lin, textbook)
            sens_t.append(time.perf_counter() - t0)
        failing = sum(not r.passed for r in out.requirements)
        rows.append(
            {
                "aircraft": name,
                "Va": tp.Va,
                "altitude": tp.altitude,
                "design_median_s": {c: float(np.median(v)) for c, v in design_t.items()},
                "analysis_median_s": {c: float(np.median(v)) for c, v in an_t.items()},
                "analysis_total_median_s": total,
                "target_s": TARGET_S,
                "ratio_to_target": total / TARGET_S,
                "sensitivities_textbook_pid_median_s": float(np.median(sens_t)),
                "sensitivities_textbook_pid_failing": failing,
            }
        )
    return rows


def format_analysis(rows: list[dict[str, Any]]) -> list[str]:
    """Readable lines of :func:`bench_analysis`'s rows."""
    lines = ["linear analysis of the three designs at the cruise trim (median, ms):"]
    for r in rows:
        a, d = r["analysis_median_s"], r["design_median_s"]
        lines.append(
            f"  {r['aircraft']}: analysis "
            + ", ".join(f"{c} {a[c] * 1e3:.0f}" for c in a)
            + f"; total {r['analysis_total_median_s'] * 1e3:.0f} ms ({r['ratio_to_target']:.2f}x the "
            f"{r['target_s']:g} s target); design " + ", ".join(f"{c} {d[c] * 1e3:.0f}" for c in d)
        )
        lines.append(f"    sensitivities of the textbook PID's {r['sensitivities_textbook_pid_failing']} failing "
                     f"requirements: {r['sensitivities_textbook_pid_median_s']:.2f} s")
    return lines


SECTION = Section("analysis", "the linear analysis of the PID, LQR and MPC designs at the cruise trim (both aircraft)",
                  lambda o: bench_analysis(o.quick), format_analysis)  # fmt: skip
