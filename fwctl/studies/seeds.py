"""A comparison case flown over several turbulence seeds: one record per case with the median of every metric,
its range, and the majority verdict with its count (:func:`fwctl.sim.verdict.tally`).

A verdict on one seed of turbulence is a sample; the comparison flies each turbulent case with N seeds
(calm cases are deterministic and fly once) and reports, per case, the median and the range (min-max) over the
seeds of every numeric metric, and the verdict most seeds got with its count (``"settled 5/5"``). The
rankings use the medians. A metric that is ``None`` on some seeds (a channel that never settled) takes the
median of the seeds where it is defined when most are, and is ``None`` otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from fwctl.sim.verdict import tally

__all__ = ["CASE_KEYS", "case_records", "seeds_of"]

#: The fields that name a case (its runs differ only by their seed).
CASE_KEYS: tuple[str, ...] = ("aircraft", "scenario", "estimator", "wind", "controller")


def seeds_of(wind: str, seed: int, n_seeds: int) -> tuple[int, ...]:
    """The seeds a case flies: ``seed .. seed + n_seeds - 1`` in turbulence, ``seed`` alone in calm air.

    Parameters
    ----------
    wind : str
        Turbulence level (``"none"``: calm).
    seed : int
        First seed.
    n_seeds : int
        Seeds of a turbulent case (>= 1).

    Returns
    -------
    tuple of int
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int) or n_seeds < 1:
        raise ValueError(f"the number of seeds must be an int >= 1, got {n_seeds!r}")
    return (seed,) if wind == "none" else tuple(range(seed, seed + n_seeds))


def _numeric(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _merge(values: list[Any]) -> tuple[Any, Any]:
    """(median, [min, max]) of one metric over the seeds; nested dicts merge key by key."""
    first = values[0]
    if isinstance(first, dict):
        med, rng = {}, {}
        for k in first:
            med[k], r = _merge([v.get(k) if isinstance(v, dict) else None for v in values])
            if r is not None:
                rng[k] = r
        return med, rng or None
    if not any(_numeric(v) for v in values):
        return first, None  # strings, flags, None: the first seed's
    nums = [float(v) for v in values if _numeric(v)]
    if 2 * len(nums) <= len(values) and len(nums) < len(values):  # undefined on half the seeds or more
        return None, ([min(nums), max(nums)] if nums else None)
    return float(np.median(nums)), ([min(nums), max(nums)] if len(values) > 1 else None)


def case_records(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per case: median metrics, their range, the majority verdict; in the order of first appearance.

    Parameters
    ----------
    records : sequence of dict
        Run records (``aircraft``, ``scenario``, ``estimator``, ``wind``, ``controller``, ``seed``,
        ``verdict``, ``verdict_detail``, ``diverged``, ``metrics``).

    Returns
    -------
    list of dict
        Per case: the case's names, ``seeds`` (list), ``n_runs``, ``verdict`` (majority), ``verdict_count``,
        ``verdict_label`` (``"settled 5/5"``; the bare verdict for one run), ``verdict_counts``, ``diverged``
        (any run), ``verdict_detail`` (that of the first run with the majority verdict), ``metrics`` (medians)
        and ``metrics_range`` (``[min, max]`` per numeric metric, same nesting; empty for one run).
    """
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault(tuple(r[k] for k in CASE_KEYS), []).append(r)
    out = []
    for key, runs in groups.items():
        t = tally(r.get("verdict") or ("diverged" if r.get("diverged") else "error") for r in runs)
        rep = (
            next(r for r in runs if r.get("verdict") == t.verdict)
            if any(r.get("verdict") == t.verdict for r in runs)
            else runs[0]
        )
        flown = [r["metrics"] for r in runs if r.get("metrics")]
        med, rng = _merge(flown) if flown else ({}, None)
        rec = dict(zip(CASE_KEYS, key, strict=True))
        rec.update(
            seeds=[r.get("seed") for r in runs],
            n_runs=len(runs),
            verdict=t.verdict,
            verdict_count=t.count,
            verdict_label=t.label,
            verdict_counts=t.counts,
            diverged=any(r.get("diverged") for r in runs),
            verdict_detail=rep.get("verdict_detail", ""),
            metrics=med,
            metrics_range=rng or {},
        )
        for k in ("start", "error", "reason"):
            if k in rep:
                rec[k] = rep[k]
        out.append(rec)
    return out
