"""``fwctl compare`` (the comparison report, the main job) and ``fwctl montecarlo`` (campaigns on Dask)."""

from __future__ import annotations

import argparse
from typing import Any

from fwctl.cli.common import ESTIMATORS, CLIError, Command, check_name, names

__all__ = ["COMMANDS", "cmd_compare", "table_compare", "cmd_montecarlo", "table_montecarlo"]


def _add_compare(sub: Any) -> None:
    p = sub.add_parser("compare", help="fly every controller through every standard scenario; write a report")
    p.add_argument("--aircraft", default=None, help="aircraft name or path (default: aerosonde and cessna172)")
    p.add_argument("--out", default="reports/compare", metavar="DIR", help="output folder (default reports/compare)")
    p.add_argument("--controllers", default="pid,lqr,mpc", help="comma-separated controller names")
    p.add_argument("--scenarios", default=None, help="comma-separated scenario names (default: all)")
    p.add_argument("--estimators", default="truth,ekf", help="comma-separated: truth, ekf")
    p.add_argument("--turbulence", default="none,light", help="comma-separated turbulence levels for the steps")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true")


def cmd_compare(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl compare``: fly the comparison matrix and write the report."""
    import time

    from fwctl.design.registry import CONTROLLERS
    from fwctl.model.wind import LEVELS
    from fwctl.reports.compare import CompareConfig, run_comparison, write_report
    from fwctl.sim.scenario import SCENARIOS

    cfg = CompareConfig(
        aircraft=(args.aircraft,) if args.aircraft else ("aerosonde", "cessna172"),
        controllers=names(args.controllers, CONTROLLERS, "controller", "compare"),
        scenarios=names(args.scenarios, SCENARIOS, "scenario", "compare") if args.scenarios else SCENARIOS,
        estimators=names(args.estimators, ESTIMATORS, "estimator", "compare"),
        turbulence=names(args.turbulence, LEVELS, "wind level", "compare"),
        seed=args.seed,
    )
    t0 = time.perf_counter()
    records = run_comparison(cfg, args.out, progress=not args.no_progress)
    path = write_report(records, cfg, args.out, time.perf_counter() - t0)
    return {"report": str(path), "results": str(path.parent / "results.json"), "runs": len(records),
            "diverged": sum(r["diverged"] for r in records)}  # fmt: skip


def table_compare(d: dict[str, Any]) -> str:
    """One line naming the files :func:`cmd_compare` wrote."""
    return f"wrote {d['report']} and {d['results']}: {d['runs']} runs, {d['diverged']} diverged or failed"




def _add_montecarlo(sub: Any) -> None:
    p = sub.add_parser("montecarlo", help="Monte-Carlo campaign on Dask (perturbed aircraft, gust seeds)")
    p.add_argument("--aircraft", required=True)
    p.add_argument("--controllers", default="pid,lqr,mpc", help="comma-separated controller names")
    p.add_argument("--scenario", required=True)
    p.add_argument("--runs", type=int, required=True)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing Dask scheduler (default: a LocalCluster on this machine)")  # fmt: skip
    p.add_argument("--workers", type=int, default=2, help="local workers when no scheduler is given")
    p.add_argument("--out", default="reports/montecarlo", metavar="DIR")
    p.add_argument("--wind", default=None, help="turbulence level (default: the scenario's)")
    p.add_argument("--estimator", default="truth", help="truth or ekf")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (run i uses a spawned stream)")
    p.add_argument("--spread", type=float, default=0.10, help="relative parameter spread (default 0.10)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true")


def cmd_montecarlo(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl montecarlo``: run or resume a campaign; returns its summary."""
    from fwctl.design.registry import CONTROLLERS
    from fwctl.model.params import load_aircraft
    from fwctl.model.wind import LEVELS
    from fwctl.reports.montecarlo import run_montecarlo
    from fwctl.sim.scenario import SCENARIOS

    ctrls = names(args.controllers, CONTROLLERS, "controller", "montecarlo")
    check_name(args.scenario, SCENARIOS, "scenario", "montecarlo")
    check_name(args.wind, LEVELS, "wind level", "montecarlo")
    check_name(args.estimator, ESTIMATORS, "estimator", "montecarlo")
    if args.runs < 1:
        raise CLIError("fwctl montecarlo: --runs must be >= 1")
    load_aircraft(args.aircraft)  # fail fast on a bad file
    s = run_montecarlo(args.aircraft, ctrls, args.scenario, args.runs, args.out, scheduler=args.scheduler,
                       n_workers=args.workers, wind=args.wind, seed=args.seed, spread=args.spread,
                       estimator=args.estimator, progress=not args.no_progress)  # fmt: skip
    s["report"] = f"{args.out}/report.md"
    return s


def table_montecarlo(d: dict[str, Any]) -> str:
    """Readable summary of :func:`cmd_montecarlo`'s result."""
    lines = [f"campaign {d['campaign']['aircraft']} / {d['campaign']['scenario']}: {d['n_records']} runs "
             f"({d['n_error']} errors), report {d['report']}"]  # fmt: skip
    for name, g in d["groups"].items():
        alt = g["metrics"].get("altitude_rms_error", {})
        lines.append(f"  {name:10s} divergence rate {g['divergence_rate']:.3f}  altitude RMS mean "
                     f"{alt.get('mean', float('nan')):.3g} m, p95 {alt.get('p95', float('nan')):.3g} m")  # fmt: skip
    return "\n".join(lines)


COMMANDS: dict[str, Command] = {
    "compare": Command(_add_compare, cmd_compare, table_compare),
    "montecarlo": Command(_add_montecarlo, cmd_montecarlo, table_montecarlo),
}
