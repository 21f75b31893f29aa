"""The comparison's ranking: per-criterion tables of the run records, rankings, dominance, radar scores.

No single score: each criterion ranks the controllers on its own (:data:`CRITERIA`, every one "lower is
better"), a controller is named the winner of an aircraft only if it is at least as good as every other on
every criterion (:func:`dominant`); otherwise :func:`fwctl.reports.compare_summary.tradeoff_sentence` says who
leads where. The criteria
are aggregated over the same set of runs for every controller (all scenarios, estimators and turbulence
levels of that aircraft): a controller with a failed run ranks last on every criterion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["CRITERIA", "Criterion", "criteria_table", "dominant", "radar_scores", "rankings", "verdict_matrix"]


_DEG = 180.0 / math.pi


def _mean(vals: list[float]) -> float:
    return float(np.mean(vals)) if vals else math.nan


def _scaled(v: float | None, k: float) -> list[float]:
    """``[k * v]``, or no value when the metric is absent (a run that ended before it could be measured)."""
    return [] if v is None else [k * v]


def _settle(r: dict[str, Any]) -> list[float]:
    """Settling times [s] of the run's step channels (an unsettled channel counts the run's duration)."""
    m = r["metrics"]
    out = []
    for ch in ("altitude", "course", "airspeed"):
        if m[ch]["overshoot"] is not None:  # the channel has a step
            st = m[ch]["settling_time"]
            out.append(m.get("duration_flown", 0.0) if st is None else st)
    return out


def _overshoot(r: dict[str, Any]) -> list[float]:
    m = r["metrics"]
    return [100.0 * m[ch]["overshoot"] for ch in ("altitude", "course", "airspeed") if m[ch]["overshoot"] is not None]


@dataclass(frozen=True)
class Criterion:
    """One ranking criterion: a per-run value (a list of them, averaged) aggregated over the runs.

    Attributes
    ----------
    key, label, unit : str
        Name in ``results.json``, words for the report, unit.
    short : str
        A few words for the trade-off sentence and the radar chart.
    group : str
        tracking, smoothness, effort, saturation, envelope or compute.
    value : callable
        ``value(record) -> list of float`` (empty: the run does not contribute).
    agg : str
        ``"mean"`` or ``"max"`` over the runs.
    """

    key: str
    label: str
    unit: str
    short: str
    group: str
    value: Callable[[dict[str, Any]], list[float]]
    agg: str = "mean"


CRITERIA: tuple[Criterion, ...] = (
    Criterion("settling_time", "settling time (mean over step channels)", "s", "settling time", "tracking", _settle),
    Criterion("overshoot", "overshoot (mean over step channels)", "%", "overshoot", "tracking", _overshoot),
    Criterion(
        "altitude_rms",
        "altitude RMS error",
        "m",
        "altitude RMS",
        "tracking",
        lambda r: _scaled(r["metrics"]["altitude"]["rms_error"], 1.0),
    ),
    Criterion(
        "course_rms",
        "course RMS error",
        "deg",
        "course RMS",
        "tracking",
        lambda r: _scaled(r["metrics"]["course"]["rms_error"], _DEG),
    ),
    Criterion(
        "airspeed_rms",
        "airspeed RMS error",
        "m/s",
        "airspeed RMS",
        "tracking",
        lambda r: _scaled(r["metrics"]["airspeed"]["rms_error"], 1.0),
    ),
    Criterion(
        "total_variation",
        "input total variation (sum of the 4 inputs)",
        "spans/s",
        "input variation",
        "smoothness",
        lambda r: [sum(r["metrics"]["total_variation"].values())],
    ),
    Criterion(
        "oscillating",
        "runs in a limit cycle",
        "%",
        "limit cycles",
        "smoothness",
        lambda r: [100.0 * (r.get("verdict") == "limit cycle")],
    ),
    Criterion(
        "control_effort", "control effort", "-", "control effort", "effort",
        lambda r: _scaled(r["metrics"]["control_effort"], 1.0),
    ),
    Criterion(
        "saturation",
        "time on a position limit",
        "%",
        "position saturation",
        "saturation",
        lambda r: [100.0 * r["metrics"]["saturation"]["total"]["position"]],
    ),
    Criterion(
        "rate_saturation",
        "time on a rate limit",
        "%",
        "rate saturation",
        "saturation",
        lambda r: [100.0 * r["metrics"]["saturation"]["total"]["rate"]],
    ),
    Criterion(
        "peak_bank",
        "peak bank (max over runs)",
        "deg",
        "peak bank",
        "envelope",
        lambda r: _scaled(r["metrics"]["envelope"]["phi_max_used"], _DEG),
        "max",
    ),
    Criterion(
        "peak_alpha",
        "peak angle of attack (max over runs)",
        "deg",
        "peak alpha",
        "envelope",
        lambda r: _scaled(r["metrics"]["envelope"]["alpha_max_used"], _DEG),
        "max",
    ),
    Criterion(
        "compute_time",
        "controller step, median over runs",
        "us",
        "compute time",
        "compute",
        lambda r: _scaled(r["metrics"]["compute_time_median_s"], 1e6),
    ),
)


def _runs(records: list[dict[str, Any]], ac: str) -> list[dict[str, Any]]:
    return [r for r in records if r["aircraft"] == ac]


def criteria_table(records: list[dict[str, Any]], ac: str, controllers: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """``{criterion key: {controller: value}}`` for aircraft ``ac``; ``inf`` for a controller with a failed run."""
    out: dict[str, dict[str, float]] = {}
    runs = _runs(records, ac)
    for c in CRITERIA:
        row: dict[str, float] = {}
        for ctrl in controllers:
            rs = [r for r in runs if r["controller"] == ctrl]
            if not rs or any(not r["metrics"] for r in rs):
                row[ctrl] = math.inf
                continue
            vals = [v for r in rs for v in c.value(r) if v is not None and math.isfinite(v)]
            if any(r["diverged"] for r in rs) and c.group != "compute":
                row[ctrl] = math.inf
            elif c.agg == "max":
                row[ctrl] = float(max(vals)) if vals else math.nan
            else:
                row[ctrl] = _mean(vals)
        out[c.key] = row
    return out


def rankings(table: dict[str, dict[str, float]], rel_tol: float = 0.02) -> dict[str, list[list[str]]]:
    """Per criterion, the controllers from best to worst, grouped where within ``rel_tol`` of each other (ties)."""
    out: dict[str, list[list[str]]] = {}
    for key, row in table.items():
        order = sorted(row, key=lambda c: (math.isnan(row[c]), row[c]))
        groups: list[list[str]] = []
        for c in order:
            if groups and _tie(row[groups[-1][0]], row[c], rel_tol):
                groups[-1].append(c)
            else:
                groups.append([c])
        out[key] = groups
    return out


def _tie(a: float, b: float, rel_tol: float) -> bool:
    if math.isinf(a) and math.isinf(b):
        return True
    if not (math.isfinite(a) and math.isfinite(b)):
        return False
    return abs(a - b) <= rel_tol * max(abs(a), abs(b)) + 1e-12


def dominant(table: dict[str, dict[str, float]], rel_tol: float = 0.02) -> str | None:
    """The controller at least as good as every other on every criterion (within ``rel_tol``), or None."""
    ctrls = list(next(iter(table.values())))
    for c in ctrls:
        if all(all(v[c] <= v[o] or _tie(v[c], v[o], rel_tol) for o in ctrls) for v in table.values()):
            return c
    return None


def verdict_matrix(
    records: list[dict[str, Any]], ac: str, controllers: tuple[str, ...], scenarios: tuple[str, ...]
) -> tuple[list[str], list[tuple[str, list[dict[str, Any] | None]]]]:
    """Columns ``scenario / estimator / turbulence`` and one row per controller of the run records (or None)."""
    runs = _runs(records, ac)
    cols: list[tuple[str, str, str]] = []
    for r in runs:
        key = (r["scenario"], r["estimator"], r["wind"])
        if key not in cols:
            cols.append(key)
    cols.sort(key=lambda k: (scenarios.index(k[0]) if k[0] in scenarios else len(scenarios), k[1], k[2]))
    rows = []
    for ctrl in controllers:
        by = {(r["scenario"], r["estimator"], r["wind"]): r for r in runs if r["controller"] == ctrl}
        rows.append((ctrl, [by.get(k) for k in cols]))
    return [f"{s} / {e} / {w}" for s, e, w in cols], rows


def radar_scores(table: dict[str, dict[str, float]]) -> dict[str, list[float]]:
    """Per controller, each criterion as ``(best + d) / (value + d)`` in (0, 1]: 1 for the best controller, 0.5
    for one twice as bad (``d`` = 5 % of the largest value, so that a best of 0 does not send the rest to 0);
    0 for a failed run."""
    ctrls = list(next(iter(table.values())))
    out: dict[str, list[float]] = {c: [] for c in ctrls}
    for c in CRITERIA:
        row = table[c.key]
        fin = [abs(v) for v in row.values() if math.isfinite(v)]
        best = min((row[k] for k in ctrls if math.isfinite(row[k])), default=math.nan)
        d = 0.05 * max(fin, default=0.0) + 1e-12
        for k in ctrls:
            v = row[k]
            out[k].append(float((best + d) / (v + d)) if math.isfinite(v) and math.isfinite(best) else 0.0)
    return out
