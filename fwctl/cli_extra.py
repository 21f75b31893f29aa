"""Closed-loop sub-commands of the ``fwctl`` CLI: ``simulate`` (and the benchmark / report commands).

Kept apart from :mod:`fwctl.cli` so that the model commands start without importing the harness.
"""

from __future__ import annotations

import argparse
from typing import Any

from fwctl.cli import _EXTENSIONS, COMMANDS, CLIError

ESTIMATORS = ("truth", "ekf")


def _add_simulate(sub: Any) -> None:
    p = sub.add_parser("simulate", help="fly a controller through a scenario and score it")
    p.add_argument("--aircraft", required=True, help="built-in name or path to a TOML file")
    p.add_argument("--controller", required=True, help="pid, lqr, mpc or mpc-cvxpy")
    p.add_argument("--scenario", required=True,
                   help="altitude-step, course-step, airspeed-step, climbing-turn or gust-rejection")  # fmt: skip
    p.add_argument("--wind", default=None, help="turbulence: none, light, moderate or severe")
    p.add_argument("--steady-wind", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("WN", "WE", "WD"),
                   help="steady NED wind [m/s]")  # fmt: skip
    p.add_argument("--estimator", default="truth", help="truth or ekf")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=None, metavar="S")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", default=None, metavar="FILE.png")


def _check(value: str | None, valid: tuple[str, ...], what: str, command: str = "simulate") -> None:
    """Raise CLIError naming the valid choices when ``value`` is not one of them (None passes)."""
    if value is not None and value not in valid:
        raise CLIError(f"fwctl {command}: unknown {what} {value!r}; valid: {', '.join(valid)}")


def _names(csv: str, valid: tuple[str, ...], what: str, command: str) -> tuple[str, ...]:
    """A comma-separated list of names, each checked by :func:`_check`."""
    out = tuple(x.strip() for x in csv.split(",") if x.strip())
    for x in out:
        _check(x, valid, what, command)
    return out


def cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl simulate``: one closed-loop run; the JSON contract of the harness issue."""
    from fwctl.design.registry import CONTROLLERS
    from fwctl.model.params import load_aircraft
    from fwctl.model.wind import LEVELS
    from fwctl.sim.runner import fly
    from fwctl.sim.scenario import SCENARIOS

    _check(args.controller, CONTROLLERS, "controller")
    _check(args.scenario, SCENARIOS, "scenario")
    _check(args.wind, LEVELS, "wind level")
    _check(args.estimator, ESTIMATORS, "estimator")
    ac = load_aircraft(args.aircraft)
    res = fly(ac, args.controller, args.scenario, wind=args.wind, seed=args.seed, duration=args.duration,
              estimator=args.estimator, steady_wind=tuple(args.steady_wind))  # fmt: skip
    if args.plot:
        from fwctl.plot import plot_runs

        plot_runs([res.trajectory], args.plot)
    return res.summary()


def table_simulate(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_simulate`'s result."""
    m = d["metrics"]
    head = f"  {'channel':9s} {'rise[s]':>8s} {'overshoot':>9s} {'settle[s]':>9s} {'ss err':>9s} {'rms err':>9s}"
    lines = [f"{d['aircraft']} / {d['controller']} / {d['scenario']} (estimator {d['estimator']}, "
             f"wind {d['wind']}): {'DIVERGED: ' + d['reason'] if d['diverged'] else 'ok'}", head]  # fmt: skip
    for ch in ("altitude", "course", "airspeed"):
        c = m[ch]
        f = [("-" if c[k] is None else f"{c[k]:.3g}") for k in
             ("rise_time", "overshoot", "settling_time", "steady_state_error", "rms_error")]  # fmt: skip
        lines.append(f"  {ch:9s} {f[0]:>8s} {f[1]:>9s} {f[2]:>9s} {f[3]:>9s} {f[4]:>9s}")
    lines.append(f"  control effort {m['control_effort']:.4g}, saturated {100 * m['saturation_fraction']:.1f} % "
                 f"of the time, controller step median {m['compute_time_median_s'] * 1e6:.1f} us, "
                 f"p99 {m['compute_time_p99_s'] * 1e6:.1f} us")  # fmt: skip
    if "estimation" in m:
        e = m["estimation"]
        lines.append("  estimation RMS: " + ", ".join(f"{k} {v:.3g}" for k, v in e.items()))
    return "\n".join(lines)


_EXTENSIONS.append(_add_simulate)
COMMANDS["simulate"] = (cmd_simulate, table_simulate)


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
        controllers=_names(args.controllers, CONTROLLERS, "controller", "compare"),
        scenarios=_names(args.scenarios, SCENARIOS, "scenario", "compare") if args.scenarios else SCENARIOS,
        estimators=_names(args.estimators, ESTIMATORS, "estimator", "compare"),
        turbulence=_names(args.turbulence, LEVELS, "wind level", "compare"),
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


_EXTENSIONS.append(_add_compare)
COMMANDS["compare"] = (cmd_compare, table_compare)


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

    ctrls = _names(args.controllers, CONTROLLERS, "controller", "montecarlo")
    _check(args.scenario, SCENARIOS, "scenario", "montecarlo")
    _check(args.wind, LEVELS, "wind level", "montecarlo")
    _check(args.estimator, ESTIMATORS, "estimator", "montecarlo")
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


_EXTENSIONS.append(_add_montecarlo)
COMMANDS["montecarlo"] = (cmd_montecarlo, table_montecarlo)


def _add_bench(sub: Any) -> None:
    from fwctl.bench import SECTIONS

    p = sub.add_parser("bench", help="performance figures: model, closed loop, MPC, EKF, campaign")
    p.add_argument("--sections", default=",".join(SECTIONS), help=f"comma-separated subset of {', '.join(SECTIONS)}")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--json", action="store_true")


def cmd_bench(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl bench``: the requested benchmark sections."""
    from fwctl.bench import SECTIONS, run_bench

    secs = _names(args.sections, SECTIONS, "bench section", "bench")
    return run_bench(secs, quick=args.quick)


def _table_bench(d: dict[str, Any]) -> str:
    from fwctl.bench import format_bench

    return format_bench(d)


_EXTENSIONS.append(_add_bench)
COMMANDS["bench"] = (cmd_bench, _table_bench)
