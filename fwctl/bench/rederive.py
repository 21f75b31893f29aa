"""``fwctl bench --sections rederive``: each shipped design's derivation re-run (``fwctl tune --rederive``, issue 21:
"``fwctl tune`` re-derives each ... in <= 60 s on 2 cores"), its CPU and wall time, evaluations and agreement with the
shipped values.

Every design of the three aircraft whose ``[design.<controller>]`` states a derivation
(:mod:`fwctl.design.tuning.derivation`), in this process; ``--quick``: the cheapest one only (the Aerosonde MPC).
The CPU time is that of this process over the whole tuning (trim, the perturbed aircraft, search, final analysis),
the wall time of an unloaded machine; the wall time beside it is this sitting's.
"""

from __future__ import annotations

from typing import Any

from fwctl.bench.registry import Section

__all__ = ["SECTION", "TARGET_S", "DESIGNS", "bench_rederive", "format_rederive"]

#: Issue 21's bound on one re-derivation [s] (2 cores; compared with the CPU time of the one process).
TARGET_S = 60.0
#: The designs tried, in order (those without a derivation are reported as such).
DESIGNS = tuple((a, c) for a in ("aerosonde", "cessna172", "x8") for c in ("pid", "lqr", "mpc"))


def bench_rederive(quick: bool = False) -> list[dict[str, Any]]:
    """Re-run every derivation (module docstring).

    Returns
    -------
    list of dict
        Per design: ``aircraft``, ``controller``, and either ``derivation: None`` (none stated) or
        ``cpu_seconds``, ``wall_seconds`` [s], ``evaluations``, ``stopped``, ``max_relative_difference`` [-],
        ``rtol`` [-], ``agrees``, ``hard_passed`` and ``hard_of`` (hard requirements met after, of).
    """
    from fwctl.design.tuning.derivation import DerivationError, rederive
    from fwctl.model.params import load_aircraft

    rows: list[dict[str, Any]] = []
    for name, ctrl in DESIGNS[2:3] if quick else DESIGNS:
        ac = load_aircraft(name)
        try:
            rep, agreement = rederive(ac, ctrl)
        except DerivationError as exc:
            rows.append({"aircraft": name, "controller": ctrl, "derivation": None, "reason": str(exc)})
            continue
        hard = [r for r in rep.rows() if r["hard"]]
        rows.append({"aircraft": name, "controller": ctrl, "derivation": True, "cpu_seconds": rep.cpu_seconds,
                     "wall_seconds": rep.seconds, "evaluations": rep.search.evaluations,
                     "stopped": rep.search.stopped,
                     "max_relative_difference": max(agreement.relative.values()), "rtol": agreement.rtol,
                     "agrees": agreement.agrees, "hard_passed": sum(r["pass_after"] for r in hard),
                     "hard_of": len(hard)})  # fmt: skip
    return rows


def format_rederive(rows: list[dict[str, Any]]) -> list[str]:
    """Lines of the section's table."""
    lines = [f"fwctl tune --rederive (target <= {TARGET_S:.0f} s per design on 2 cores; CPU time of the process):"]
    for r in rows:
        head = f"  {r['aircraft']:10s} {r['controller']:4s}"
        if r["derivation"] is None:
            lines.append(f"{head} no derivation stated")
            continue
        lines.append(f"{head} {r['cpu_seconds']:6.1f} s CPU ({r['wall_seconds']:6.1f} s wall), "
                     f"{r['evaluations']:4d} evaluations ({r['stopped']}), shipped values "
                     f"{'agree' if r['agrees'] else 'DO NOT agree'} (max rel. diff. "
                     f"{r['max_relative_difference']:.1e}, tol {r['rtol']:g}), hard goals "
                     f"{r['hard_passed']}/{r['hard_of']}")  # fmt: skip
    return lines


SECTION = Section("rederive", "each shipped design re-derived by fwctl tune --rederive: time, agreement",
                  lambda o: bench_rederive(o.quick), format_rederive)  # fmt: skip
