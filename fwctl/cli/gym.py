"""``fwctl gym``: the fixed-wing-gym attitude benchmark (Skywalker X8, 100 scenarios), one controller and level."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from fwctl.cli.common import CLIError, Command, add_command, announce, apply_design, design_flags

__all__ = ["COMMANDS", "cmd_gym", "table_gym"]


def _add_gym(sub: Any) -> None:
    p = add_command(sub, "gym", "fixed-wing-gym attitude benchmark on the Skywalker X8", design_flags())
    p.add_argument(
        "--controller",
        required=True,
        help="gym-pid (the benchmark's PID), pid, lqr, mpc, or module:Factory / file.py:Factory for your "
        "own attitude controller: factory(aircraft, trim, lin) -> object with dt, name, reset(t0), "
        "step(t, y, ref) where ref = (roll [rad], pitch [rad], airspeed [m/s])",
    )
    p.add_argument(
        "--turbulence",
        default="none",
        choices=("none", "light", "moderate", "severe"),
        help="wind level: the level's 100 scenarios with their steady winds (7 / 15 / 23 m/s) and the "
        "benchmark's gusts (noise RandomState(S + i), S = 1000 / 2000 / 3000); default none",
    )
    p.add_argument(
        "--dryden",
        default="pyfly",
        choices=("pyfly", "intended"),
        help="gust model: pyfly = PyFly's Dryden as the benchmark runs it (constructor arguments shifted: "
        "dt 1500 s, b 0.01 m, h 2.1 m; default), intended = the arguments PyFly meant (not the "
        "benchmark)",
    )
    p.add_argument(
        "--test-set",
        default=None,
        metavar="FILE",
        help="scenarios as JSON or CSV (default: the shipped 100 of the level); .npy only with "
        "--allow-pickle; scenario i flies the level's gusts of index i",
    )
    p.add_argument("--allow-pickle", action="store_true",
                   help="accept a .npy test set (a pickle: loading it runs code; trusted files only)")  # fmt: skip
    p.add_argument("--out", default=None, metavar="DIR", help="write gym_<controller>.json and a figure here")


def cmd_gym(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl gym``: fly the controller through the test set; the issue's JSON contract."""
    from fwctl.cli.simulate import check_controller_name
    from fwctl.gym.benchmark import run_benchmark
    from fwctl.gym.controllers import GYM_CONTROLLERS
    from fwctl.gym.testset import GymDataError, load_test_set
    from fwctl.sim.runs import slug

    check_controller_name(args.controller, "gym", GYM_CONTROLLERS)
    try:
        scenarios = load_test_set(args.test_set, level=args.turbulence, allow_pickle=args.allow_pickle)
    except GymDataError as exc:
        raise CLIError(f"fwctl gym: {exc}") from None
    ac = None
    if args.design:
        from fwctl.model.params import load_aircraft

        apply_design(args, "gym", default_aircraft="x8")
        ac = load_aircraft(args.aircraft)
        if ":" not in args.controller:
            import sys

            print(f"fwctl gym: note: the benchmark's attitude {args.controller} has its own design settings; the "
                  "design file reaches a module:Factory controller through the aircraft", file=sys.stderr)  # fmt: skip
    res = run_benchmark(args.controller, scenarios, ac, turbulence=args.turbulence, dryden=args.dryden)
    doc = res.summary()
    if args.out:
        from fwctl.plotting.figure import save_figure, use_file_backend
        from fwctl.plotting.gym import plot_gym

        use_file_backend()
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        name = slug(args.controller) + ("" if args.turbulence == "none" else f"_{args.turbulence}")
        (out / f"gym_{name}.json").write_text(json.dumps(doc, indent=1))
        save_figure(plot_gym([res]), out / f"gym_{name}.png")
        for f in (out / f"gym_{name}.json", out / f"gym_{name}.png"):
            announce("gym", f)
    return doc


def table_gym(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_gym`'s result."""
    from fwctl.reports.gym import gym_table

    ends: dict[str, int] = {}
    for s in d["per_scenario"]:
        ends[s["termination"]] = ends.get(s["termination"], 0) + 1
    wind = "" if d.get("turbulence", "none") == "none" else f", {d['turbulence']} turbulence"
    if wind and d.get("dryden", "pyfly") != "pyfly":
        wind += f" ({d['dryden']} Dryden arguments, not the benchmark's)"
    lines = [f"fixed-wing-gym, x8{wind}, {d['controller']}: {d['scenarios']} scenarios ("
             + ", ".join(f"{n} {k}" for k, n in sorted(ends.items())) + ")", *gym_table([d])]  # fmt: skip
    return "\n".join(lines)


COMMANDS: dict[str, Command] = {"gym": Command(_add_gym, cmd_gym, table_gym)}
