"""``fwctl tune``: tune a built-in design to requirements on its linear closed loop (:mod:`fwctl.design.tuning`)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from fwctl.cli.common import (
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
    scheduled_flag,
)

__all__ = ["COMMANDS", "cmd_tune", "table_tune"]


def _add_tune(sub: Any) -> None:
    from fwctl.design.tuning.parameters import TUNABLE

    p = add_command(sub, "tune", "tune a design to requirements on its linear closed loop (margins, Ms / Mt, damping, "
                    "crossovers, step responses, actuator rates)", aircraft_flags(),
                    condition_flags(gamma_default=0.0, what="design"), design_flags())  # fmt: skip
    p.add_argument("--controller", required=True, metavar="|".join(TUNABLE), help="the design to tune")
    p.add_argument(
        "--requirements",
        default=None,
        metavar="FILE",
        help="requirements file ([requirements.<goal>] tables with limit, unit, hard) merged over the "
        "shipped defaults (fwctl/data/requirements.toml) and the aircraft file's [requirements]",
    )
    p.add_argument("--robust", type=int, default=0, metavar="N",
                   help="the goals must also hold on N Monte-Carlo-perturbed aircraft (spread 0.1, seed 0: the "
                        "montecarlo draws); values are the worst over them")  # fmt: skip
    p.add_argument("--compute-delay", action="store_true",
                   help="one controller sample of computation delay at the actuators, and the MPC compensating it (as "
                        "fwctl compare flies)")  # fmt: skip
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE.toml",
        help="write the tuned design as a design file ([design.<controller>]) for --design FILE",
    )
    p.add_argument(
        "--max-evaluations", type=int, default=400, metavar="N", help="evaluation budget of the search (default 400)"
    )
    p.add_argument("--max-seconds", type=float, default=45.0, metavar="S",
                   help="time budget of the search [s] in CPU time of the process, the wall time on an unloaded "
                        "machine (default 45; trim, linearizations and the final analysis come on top)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the search's restarts (default 0)")
    p.add_argument("--parameters", default=None, metavar="NAMES",
                   help="comma-separated parameters to tune (default: every candidate field of the design settings: "
                        "PIDDesign for pid, BrysonWeights for lqr and mpc)")  # fmt: skip
    p.add_argument("--rederive", action="store_true",
                   help="run the derivation the aircraft file states for this design "
                        "([design.<controller>.derivation]: start point, tuned parameters, --robust, --compute-delay, "
                        "evaluation budget, seed) and report whether the result agrees with the shipped values (JSON "
                        "'derivation')")  # fmt: skip
    scheduled_flag(p)


def _progress(line: str) -> None:
    print(f"fwctl tune: {line}", file=sys.stderr, flush=True)


def _rederive(args: argparse.Namespace, progress: Any) -> tuple[dict[str, Any], Any]:
    """``fwctl tune --rederive``: the tuning document with its ``derivation`` entry."""
    from fwctl.design.tuning.derivation import command_line, load_derivation, rederive
    from fwctl.model.errors import DataFileError
    from fwctl.model.params import load_aircraft

    given = [f for f, on in (("--parameters", args.parameters), ("--robust", args.robust),
                             ("--requirements", args.requirements), ("--design", args.design),
                             ("--scheduled", args.scheduled), ("--va", args.va), ("--altitude", args.altitude),
                             ("--gamma", args.gamma), ("--seed", args.seed),
                             ("--max-evaluations", args.max_evaluations != 400)) if on]  # fmt: skip
    if given:
        raise CLIError(f"fwctl tune: --rederive runs the aircraft file's derivation; it takes no {', '.join(given)}")
    try:
        ac = load_aircraft(args.aircraft)
        d = load_derivation(ac, args.controller)
        if args.compute_delay and not d.compute_delay:
            raise CLIError(f"fwctl tune: the derivation of the {args.controller} of {ac.name} has no computation "
                           "delay (compute_delay = false): --compute-delay contradicts it")  # fmt: skip
        progress(f"re-deriving: {command_line(ac, d)} (from the start design of the derivation)")
        rep, agreement = rederive(ac, args.controller, progress=progress)
    except DataFileError as exc:
        raise CLIError(f"fwctl tune: {exc}") from None
    doc = rep.to_json()
    doc["derivation"] = {"parameters": list(d.parameters), "start": {p.name: p.value for p in rep.parameters},
                         "robust": d.robust, "compute_delay": d.compute_delay, "seed": d.seed,
                         "max_evaluations": d.max_evaluations, "command": command_line(ac, d),
                         **agreement.to_json()}  # fmt: skip
    worst = max(agreement.relative, key=agreement.relative.get)  # type: ignore[arg-type]
    progress(
        f"derived values {'agree' if agreement.agrees else 'DO NOT agree'} with the shipped ones (largest "
        f"relative difference {agreement.relative[worst]:.2e} at {worst}, tolerance {agreement.rtol:g})"
    )
    return doc, rep


def cmd_tune(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl tune``: the tuning document (SI units except where a goal's unit says otherwise)."""
    from fwctl.design.tuning.parameters import TUNABLE
    from fwctl.design.tuning.requirements import load_requirements
    from fwctl.design.tuning.session import tune_design
    from fwctl.model.errors import DataFileError
    from fwctl.model.params import load_aircraft

    check_name(args.controller, TUNABLE, "controller", "tune")
    if args.robust < 0:
        raise CLIError(f"fwctl tune: --robust must be >= 0, got {args.robust}")
    if args.max_evaluations < 1 or not args.max_seconds > 0:
        raise CLIError("fwctl tune: --max-evaluations and --max-seconds must be positive")
    if args.out and Path(args.out).suffix != ".toml":
        raise CLIError(f"fwctl tune: --out must name a .toml file, got {args.out!r}")
    if args.rederive:
        doc, rep = _rederive(args, _progress)
        return _finish(args, doc, rep)
    apply_design(args, "tune")
    try:
        ac = load_aircraft(args.aircraft)
        req = load_requirements(ac, args.requirements)
    except DataFileError as exc:
        raise CLIError(f"fwctl tune: {exc}") from None

    progress = _progress
    only = [x.strip() for x in args.parameters.split(",") if x.strip()] if args.parameters else None
    scheduled = check_scheduled(args, [args.controller])
    try:
        rep = tune_design(ac, args.controller, requirements=req, robust=args.robust,
                          compute_delay=args.compute_delay, va=args.va, altitude=args.altitude,
                          gamma=math.radians(args.gamma), max_evaluations=args.max_evaluations,
                          max_seconds=args.max_seconds, seed=args.seed, progress=progress, only=only,
                          **({"scheduled": True} if scheduled else {}))  # fmt: skip
    except DataFileError as exc:  # the aircraft's design choices (e.g. an unknown [design.lqr] key)
        raise CLIError(f"fwctl tune: {exc}") from None
    except ValueError as exc:
        if "unknown parameter" in str(exc):
            raise CLIError(f"fwctl tune: {exc}") from None
        raise
    doc = rep.to_json()
    if scheduled:  # the goals held over the design grid (the design condition first)
        from fwctl.design.schedule import schedule_grid

        doc["scheduled"] = {"grid": [{"va": v, "altitude": h} for v, h in schedule_grid(ac).points]}
    return _finish(args, doc, rep)


def _finish(args: argparse.Namespace, doc: dict[str, Any], rep: Any) -> dict[str, Any]:
    """The closing message on stderr and the ``--out`` design file."""
    from fwctl.design.tuning.design_file import design_file_text

    _progress(doc["message"])
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        p = doc["passed"]
        meta = {"aircraft": rep.aircraft, "controller": rep.controller, "compute_delay": rep.compute_delay,
                "robust": rep.robust, "requirements": list(rep.sources), "passed_before": p["before"],
                "passed_after": p["after"], "of": p["of"], "message": doc["message"]}  # fmt: skip
        out.write_text(design_file_text(rep.design_sections, meta, (
            f"fwctl tune --aircraft {rep.aircraft} --controller {rep.controller}: the tuned design; use it with "
            "--design FILE (simulate, compare, montecarlo, analyze, gym)",)), encoding="utf-8")  # fmt: skip
        announce("tune", out)
        doc["out"] = str(out)
    return doc


def _v(x: Any) -> str:
    return "inf" if x is None else f"{x:.4g}"


def table_tune(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_tune`'s result."""
    p = d["passed"]
    lines = [f"{d['aircraft']} / {d['controller']}: {p['before']} -> {p['after']} of {p['of']} requirements met, "
             f"{d['evaluations']} evaluations in {d['seconds']:.1f} s ({d['stopped']}); {d['message']}",
             "  parameters (tuned ones):"]  # fmt: skip
    for name, x in d["parameters"].items():
        if x["active"]:
            lines.append(f"    {name:18s} {x['before']:10.4g} -> {x['after']:10.4g}  {x['unit']}")
    w = max((len(r["name"]) for r in d["requirements"]), default=10)
    lines.append("  requirements:")
    for r in d["requirements"]:
        unit = "" if r["unit"] == "-" else f" {r['unit']}"
        lines.append(f"    {'H' if r['hard'] else 's'} {r['name']:{w}s} {_v(r['before']):>9s} "
                     f"{'pass' if r['pass_before'] else 'FAIL'} -> {_v(r['after']):>9s} "
                     f"{'pass' if r['pass_after'] else 'FAIL'}  (limit {r['limit']:g}{unit})")  # fmt: skip
    if dv := d.get("derivation"):
        verdict = "agree" if dv["agrees"] else "DO NOT agree"
        lines.append(f"  derivation ({dv['command']}): the shipped values {verdict} (largest relative difference "
                     f"{dv['max_relative_difference']:.2e}, tolerance {dv['rtol']:g})")  # fmt: skip
    if d.get("out"):
        lines.append(f"  design file: {d['out']}")
    return "\n".join(lines)


COMMANDS: dict[str, Command] = {"tune": Command(_add_tune, cmd_tune, table_tune)}
