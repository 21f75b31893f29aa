"""``fwctl compare`` (the comparison report, the main job) and ``fwctl montecarlo`` (campaigns on Dask)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from fwctl.cli.common import (
    ESTIMATORS,
    CLIError,
    Command,
    add_command,
    aircraft_flags,
    announce,
    apply_design,
    check_name,
    check_scheduled,
    condition_flags,
    design_flags,
    names,
    scheduled_flag,
)
from fwctl.cli.simulate import check_controller_name, check_scenario_name, start_override, turbulence_flag

__all__ = ["COMMANDS", "cmd_compare", "table_compare", "cmd_montecarlo", "table_montecarlo"]


#: The controller reference of the PID under TECS (``--longitudinal tecs``): a factory the Dask workers import.
TECS_FACTORY = "fwctl.design.tecs:make_tecs_controller"
#: The factory of each controller TECS flies (``--longitudinal tecs``; the runs are labelled with it).
TECS_FACTORIES: dict[str, str] = {"pid": TECS_FACTORY, "lqr": "fwctl.design.tecs:make_tecs_lqr",
                                  "mpc": "fwctl.design.tecs:make_tecs_mpc"}  # fmt: skip
#: The same, designed for one sample of computation delay (the comparison's default ``compute_delay``), as the
#: comparison tells the named LQR and MPC (``delay_compensation``); the PID ignores the delay.
TECS_DELAYED_FACTORIES: dict[str, str] = {"pid": TECS_FACTORY, "lqr": "fwctl.design.tecs:make_tecs_lqr_delayed",
                                          "mpc": "fwctl.design.tecs:make_tecs_mpc_delayed"}  # fmt: skip


def _controllers(csv: str, command: str, longitudinal: str = "default", delayed: bool = False) -> tuple[str, ...]:
    out = tuple(x.strip() for x in csv.split(",") if x.strip())
    for x in out:
        check_controller_name(x, command)
    check_name(longitudinal, ("default", "tecs"), "longitudinal loop", command)
    if longitudinal == "tecs":
        bad = [x for x in out if x not in TECS_FACTORIES]
        if bad:
            raise CLIError(f"fwctl {command}: --longitudinal tecs drives the pitch loop of an attitude-command mode "
                           f"(pid, lqr, mpc); {bad[0]!r} has none: use --controllers from pid,lqr,mpc")  # fmt: skip
        return tuple((TECS_DELAYED_FACTORIES if delayed else TECS_FACTORIES)[x] for x in out)
    return out


def _longitudinal_flag(p: Any) -> None:
    p.add_argument("--longitudinal", default="default",
                   help="longitudinal outer loop: default (each controller's own) or tecs (total energy control "
                        "over the pitch loop of pid, lqr or mpc; runs labelled with their factories, "
                        + TECS_FACTORY + " for the PID)")  # fmt: skip


def _add_compare(sub: Any) -> None:
    from fwctl.sim.scenario import DEFAULT_SEED

    p = add_command(sub, "compare", "fly every controller through every standard scenario; write a report",
                    aircraft_flags(False, "aircraft name or path (default: aerosonde and cessna172)"),
                    condition_flags(), design_flags())  # fmt: skip
    p.add_argument("--out", default="reports/compare", metavar="DIR", help="output folder (default reports/compare)")
    p.add_argument("--controllers", default="pid,lqr,mpc,nmpc",
                   help="comma-separated controller names or module:Factory / file.py:Factory references")
    p.add_argument("--scenarios", default=None,
                   help="comma-separated scenario names or scenario file paths (default: the five standard ones)")
    p.add_argument("--estimators", default="truth,ekf", help="comma-separated: truth, ekf")
    p.add_argument("--turbulence", "--wind", dest="turbulence", default="none,light", metavar="LEVELS",
                   help="comma-separated turbulence levels for the steps")  # fmt: skip
    p.add_argument("--no-save-runs", action="store_true", help="do not save every run's time series under DIR/runs")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"turbulence and sensor seed (default {DEFAULT_SEED}; the first of --seeds)")  # fmt: skip
    p.add_argument("--seeds", type=int, default=5, metavar="N",
                   help="seeds of each turbulent case, --seed .. --seed + N - 1 (default 5; calm cases fly once); "
                        "the report gives medians, ranges and the majority verdict with its count")  # fmt: skip
    p.add_argument("--workers", type=int, default=2,
                   help="local Dask workers when no scheduler is given (default 2; 0: fly in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing Dask scheduler (default: a LocalCluster on this machine)")
    p.add_argument("--duration", type=float, default=None,
                   help="flight time of every run [s] (default: each scenario's)")
    p.add_argument("--robustness-runs", type=int, default=20, metavar="N",
                   help="perturbed aircraft in the robustness section (default 20; 0: nominal margins only)")
    p.add_argument("--linear-scenarios", default="altitude-step,course-step", metavar="SCENARIOS",
                   help="scenarios of the robustness section's linear prediction beside the nonlinear flight, per "
                        "design with a linear model, in calm air (default altitude-step,course-step; none: skip)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-compute-delay", action="store_true",
                   help="fly without the one-sample computation delay (the report says which)")
    p.add_argument("--no-gym", action="store_true",
                   help="skip the fixed-wing-gym section (flown by default unless --aircraft names another aircraft)")
    _longitudinal_flag(p)
    scheduled_flag(p)
    p.add_argument("--missions", default=None, metavar="NAMES",
                   help="add the missions section: 'all' or comma-separated shipped missions, flown by every guidance "
                        "law with each of the controllers (pid, lqr, mpc, nmpc among them) on the Aerosonde, calm "
                        "and turbulent, in this process (default: none)")  # fmt: skip


def cmd_compare(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl compare``: fly the comparison matrix and write the report."""
    apply_design(args, "compare")
    from fwctl.model.wind import LEVELS
    from fwctl.plotting.figure import use_file_backend
    from fwctl.reports.compare import write_report
    from fwctl.sim.scenario import SCENARIOS
    from fwctl.studies.compare import CompareConfig, robustness_studies, run_comparison

    scenarios = tuple(x.strip() for x in args.scenarios.split(",") if x.strip()) if args.scenarios else SCENARIOS
    for sc in scenarios:
        check_scenario_name(sc, "compare")
    st = start_override(args)
    lin_sc = () if args.linear_scenarios.strip() == "none" else tuple(
        x.strip() for x in args.linear_scenarios.split(",") if x.strip())
    for sc in lin_sc:
        check_scenario_name(sc, "compare")
    cfg = CompareConfig(
        aircraft=(args.aircraft,) if args.aircraft else ("aerosonde", "cessna172"),
        controllers=_controllers(args.controllers, "compare", getattr(args, "longitudinal", "default"),
                                 delayed=not getattr(args, "no_compute_delay", False)),
        scenarios=scenarios,
        estimators=names(args.estimators, ESTIMATORS, "estimator", "compare"),
        turbulence=names(args.turbulence, LEVELS, "wind level", "compare"),
        seed=args.seed, seeds=max(args.seeds, 1), va=st.Va, altitude=st.altitude, gamma=st.gamma,
        save_runs=not args.no_save_runs,
        duration=args.duration, robustness_runs=args.robustness_runs,
        compute_delay=not getattr(args, "no_compute_delay", False), linear_scenarios=lin_sc,
        scheduled=check_scheduled(args, _controllers(args.controllers, "compare", getattr(args, "longitudinal",
                                                                                          "default"))),
    )  # fmt: skip
    if args.robustness_runs < 0:
        raise CLIError("fwctl compare: --robustness-runs must be >= 0")
    if args.seeds < 1:
        raise CLIError("fwctl compare: --seeds must be >= 1")
    if args.workers < 0:
        raise CLIError("fwctl compare: --workers must be >= 0")
    if args.duration is not None and not args.duration > 0:
        raise CLIError("fwctl compare: --duration must be > 0 s")
    use_file_backend()
    from fwctl.gym.controllers import GYM_CONTROLLERS
    from fwctl.reports.outdir import OutputFolderError, staged_output

    gym = () if args.no_gym or args.aircraft not in (None, "x8") else GYM_CONTROLLERS
    mission_names: tuple[str, ...] = ()
    if getattr(args, "missions", None):
        from fwctl.sim.mission_file import MISSIONS

        mission_names = MISSIONS if args.missions == "all" else tuple(
            x.strip() for x in args.missions.split(",") if x.strip())  # fmt: skip
        for m in mission_names:
            check_name(m, MISSIONS, "mission", "compare")
    try:
        with staged_output(args.out) as tmp:  # the report replaces --out whole, or --out is left as it was
            comparison = run_comparison(cfg, tmp, progress=not args.no_progress, n_workers=args.workers,
                                        scheduler=args.scheduler)  # fmt: skip
            missions = None
            if mission_names:
                from fwctl.guidance import GUIDANCE_LAWS
                from fwctl.studies.missions import run_missions

                inner = tuple(c for c in cfg.controllers if c in ("pid", "lqr", "mpc", "nmpc"))
                missions = run_missions("aerosonde", inner or ("pid",), GUIDANCE_LAWS, mission_names, seed=args.seed)
            written = write_report(comparison, robustness_studies(cfg), tmp, gym_controllers=gym, missions=missions)
    except OutputFolderError as exc:
        raise CLIError(f"fwctl compare: --out {exc}") from None
    records = comparison.records
    path = Path(args.out) / written.relative_to(tmp)
    announce("compare", args.out)
    from fwctl.reports.compare import start_lines

    verdicts = comparison.verdict_counts()
    return {"report": str(path), "results": str(path.parent / "results.json"), "runs": len(records),
            "diverged": sum(r["diverged"] for r in records), "verdicts": verdicts,
            "start": {ac: start_lines(records, ac) for ac in cfg.aircraft},
            "run_files": sum("run_file" in r for r in records)}  # fmt: skip


def table_compare(d: dict[str, Any]) -> str:
    """The files :func:`cmd_compare` wrote and the start condition of every aircraft and scenario."""
    lines = [f"wrote {d['report']} and {d['results']}: {d['runs']} runs, {d['diverged']} diverged or failed, "
             f"{d.get('run_files', 0)} runs saved under runs/"]  # fmt: skip
    if d.get("verdicts"):
        lines.append("  verdicts: " + ", ".join(f"{n} {k}" for k, n in d["verdicts"].items()))
    for ac, per in d.get("start", {}).items():
        for sc, line in per.items():
            lines.append(f"  {ac} {sc} start: {line}")
    return "\n".join(lines)




def _add_montecarlo(sub: Any) -> None:
    from fwctl.sim.scenario import DEFAULT_SEED

    p = add_command(sub, "montecarlo", "Monte-Carlo campaign on Dask (perturbed aircraft, gust seeds)",
                    aircraft_flags(), condition_flags(), design_flags())  # fmt: skip
    p.add_argument("--controllers", default="pid,lqr,mpc",
                   help="comma-separated controller names or module:Factory / file.py:Factory references (a module "
                        "must be importable by the Dask workers; a file path works on this machine)")  # fmt: skip
    p.add_argument("--scenario", required=True, help="a standard scenario name or the path of a scenario file")
    p.add_argument("--runs", type=int, required=True)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing Dask scheduler (default: a LocalCluster on this machine)")  # fmt: skip
    p.add_argument("--workers", type=int, default=2, help="local workers when no scheduler is given")
    p.add_argument("--out", default="reports/montecarlo", metavar="DIR")
    turbulence_flag(p, "turbulence level (default: the scenario's)")
    p.add_argument("--no-save-runs", action="store_true", help="do not save every run's time series under DIR/runs")
    p.add_argument("--estimator", default="truth", help="truth or ekf")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"campaign seed (run i uses a spawned stream; default {DEFAULT_SEED})")  # fmt: skip
    p.add_argument("--spread", type=float, default=0.10,
                   help="relative parameter spread (default 0.10; the CG moves within +-spread/2 of the MAC)")
    p.add_argument("--perturb", default="aero,mass,inertia,cg", metavar="GROUPS",
                   help="what each run perturbs, comma-separated among aero (every aerodynamic derivative), mass, "
                        "inertia (the mass distribution's second moments) and cg (along the chord); default all")
    p.add_argument("--no-progress", action="store_true")
    _longitudinal_flag(p)
    scheduled_flag(p)


def cmd_montecarlo(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl montecarlo``: run or resume a campaign; returns its summary."""
    apply_design(args, "montecarlo")
    from fwctl.model.params import load_aircraft
    from fwctl.model.perturb import PERTURBED_GROUPS
    from fwctl.model.wind import LEVELS
    from fwctl.plotting.figure import use_file_backend
    from fwctl.reports.montecarlo import write_montecarlo_report
    from fwctl.studies.montecarlo import run_montecarlo

    ctrls = _controllers(args.controllers, "montecarlo", getattr(args, "longitudinal", "default"))
    check_scenario_name(args.scenario, "montecarlo")
    check_name(args.wind, LEVELS, "wind level", "montecarlo")
    check_name(args.estimator, ESTIMATORS, "estimator", "montecarlo")
    if args.runs < 1:
        raise CLIError("fwctl montecarlo: --runs must be >= 1")
    perturb = names(args.perturb, PERTURBED_GROUPS, "perturbation group", "montecarlo")
    if not perturb:
        raise CLIError(f"fwctl montecarlo: --perturb needs at least one of {', '.join(PERTURBED_GROUPS)}")
    if not 0.0 <= args.spread < 1.0:
        raise CLIError(f"fwctl montecarlo: --spread must be within [0, 1), got {args.spread:g}")
    load_aircraft(args.aircraft)  # fail fast on a bad file
    s = run_montecarlo(args.aircraft, ctrls, args.scenario, args.runs, args.out, scheduler=args.scheduler,
                       n_workers=args.workers, wind=args.wind, seed=args.seed, spread=args.spread,
                       estimator=args.estimator, progress=not args.no_progress, start=start_override(args),
                       save_runs=not args.no_save_runs, perturb=perturb,
                       **({"scheduled": True} if check_scheduled(args, ctrls) else {}))  # fmt: skip
    use_file_backend()
    announce("montecarlo", write_montecarlo_report(args.out, s))
    return {**s.to_json(), "report": f"{args.out}/report.md"}


def table_montecarlo(d: dict[str, Any]) -> str:
    """Readable summary of :func:`cmd_montecarlo`'s result."""
    import math

    c = d["campaign"]
    lines = [f"campaign {c['aircraft']} / {c['scenario']}: {d['n_records']} runs ({d['n_error']} errors), report "
             f"{d['report']}"]  # fmt: skip
    if "start" in c:
        st = c["start"]
        lines.append(f"  start (nominal aircraft): Va = {st['Va']:g} m/s, h = {st['altitude']:g} m, gamma = "
                     f"{math.degrees(st['gamma']):g} deg ({st['source']})")  # fmt: skip
    for name, g in d["groups"].items():
        alt = g["metrics"].get("altitude_rms_error", {})
        verdicts = ", ".join(f"{n} {k}" for k, n in g.get("verdicts", {}).items() if n)
        lines.append(f"  {name:10s} divergence rate {g['divergence_rate']:.3f}  altitude RMS mean "
                     f"{alt.get('mean', float('nan')):.3g} m, p95 {alt.get('p95', float('nan')):.3g} m; "
                     f"verdicts: {verdicts or '-'}")  # fmt: skip
    return "\n".join(lines)


COMMANDS: dict[str, Command] = {
    "compare": Command(_add_compare, cmd_compare, table_compare),
    "montecarlo": Command(_add_montecarlo, cmd_montecarlo, table_montecarlo),
}
