"""``fwctl simulate``: fly one controller through one scenario and print its metrics."""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from typing import Any

from fwctl.cli.common import (
    ESTIMATORS,
    CLIError,
    Command,
    add_command,
    aircraft_flags,
    apply_design,
    check_name,
    check_scheduled,
    condition_flags,
    design_flags,
    scheduled_flag,
)

__all__ = ["COMMANDS", "cmd_simulate", "table_simulate"]


def turbulence_flag(p: Any, helptext: str) -> None:
    """``--turbulence`` (``--wind`` kept as its alias) on one destination, ``wind``."""
    p.add_argument("--turbulence", "--wind", dest="wind", default=None, metavar="LEVEL", help=helptext)


def start_override(args: argparse.Namespace) -> Any:
    """The :class:`~fwctl.sim.scenario_file.StartOverride` of the start flags."""
    from fwctl.cli.model import check_gamma_deg
    from fwctl.sim.scenario_file import StartOverride

    cmd = f"fwctl {args.command}"
    if args.va is not None and not (math.isfinite(args.va) and args.va > 0):
        raise CLIError(f"{cmd}: --va must be a finite airspeed > 0 m/s, got {args.va:g}")
    if args.altitude is not None and not math.isfinite(args.altitude):
        raise CLIError(f"{cmd}: --altitude must be a finite altitude [m], got {args.altitude:g}")
    wind = getattr(args, "steady_wind", None)
    if wind is not None and not all(math.isfinite(w) for w in wind):
        raise CLIError(f"{cmd}: --steady-wind must be 3 finite numbers (north, east, down) [m/s], got "
                       f"{' '.join(f'{w:g}' for w in wind)}")  # fmt: skip
    if args.altitude is not None:
        from fwctl.model.params import ALTITUDE_RANGE

        lo, hi = ALTITUDE_RANGE
        if not lo <= args.altitude <= hi:
            raise CLIError(f"{cmd}: --altitude {args.altitude:g} m is outside the atmosphere's range "
                           f"[{lo:g}, {hi:g}] m")  # fmt: skip
    return StartOverride(args.va, args.altitude, check_gamma_deg(args.gamma, args.command))


def check_controller_name(value: str, command: str, valid: tuple[str, ...] | None = None) -> None:
    """A built-in controller name (of ``valid``, default :data:`fwctl.design.registry.CONTROLLERS`) or a
    ``module:Factory`` / ``file.py:Factory`` reference whose factory can be imported."""
    from fwctl.design.plugin import ControllerSpecError, is_factory_spec, load_factory
    from fwctl.design.registry import CONTROLLERS

    if not is_factory_spec(value):
        check_name(value, (CONTROLLERS if valid is None else valid) + ("module:Factory",), "controller", command)
        return
    try:
        load_factory(value)  # fail before any run is flown (compare and montecarlo would record it per run)
    except ControllerSpecError as exc:
        raise CLIError(f"fwctl {command}: {exc}") from None


def check_scenario_name(value: str, command: str) -> None:
    """A standard scenario name or the path of an existing scenario file."""
    from pathlib import Path

    from fwctl.sim.scenario_file import SHIPPED_SCENARIOS

    if value not in SHIPPED_SCENARIOS and not Path(value).is_file():
        raise CLIError(f"fwctl {command}: unknown scenario {value!r}; valid: {', '.join(SHIPPED_SCENARIOS)} or the "
                       "path of a scenario file (.toml)")  # fmt: skip


def _add_simulate(sub: Any) -> None:
    from fwctl.sim.scenario import DEFAULT_SEED

    p = add_command(sub, "simulate", "fly a controller through a scenario and score it", aircraft_flags(),
                    condition_flags(), design_flags())  # fmt: skip
    p.add_argument("--controller", required=True,
                   help="pid, lqr, mpc, mpc-cvxpy, nmpc, nmpc-ipopt, or your own as module:Factory or "
                        "path/to/file.py:Factory (a callable factory(aircraft, trim, lin) returning a "
                        "Controller)")  # fmt: skip
    p.add_argument("--scenario", required=True,
                   help="altitude-step, course-step, airspeed-step, climbing-turn, gust-rejection (the standard "
                        "five), airspeed-sweep, long-climb (across the envelope), or the path of a scenario file "
                        "(.toml)")  # fmt: skip
    turbulence_flag(p, "turbulence: none, light, moderate or severe (default: the scenario's)")
    p.add_argument("--steady-wind", type=float, nargs=3, default=None, metavar=("WN", "WE", "WD"),
                   help="steady NED wind [m/s] (default: the scenario's, none for the standard ones)")  # fmt: skip
    p.add_argument("--estimator", default="truth", help="truth or ekf")
    p.add_argument("--longitudinal", default="default",
                   help="longitudinal outer loop: default (the controller's own) or tecs (total energy control "
                        "over the pitch loop of pid, lqr or mpc)")  # fmt: skip
    p.add_argument("--compute-delay", action="store_true",
                   help="apply each command one controller sample late (computation delay; default: none)")
    p.add_argument("--delay-compensation", action="store_true",
                   help="with --compute-delay: the MPC and NMPC predict from the state one sample ahead under the "
                        "command already issued, as in fwctl compare (default: off)")  # fmt: skip
    scheduled_flag(p)
    p.add_argument("--estimator-inputs", default="commanded", choices=("commanded", "actuator"),
                   help="what the EKF propagates with: the commanded inputs (default, as an autopilot) or the "
                        "plant's true actuator positions")  # fmt: skip
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"turbulence and sensor seed (default {DEFAULT_SEED})")  # fmt: skip
    p.add_argument("--duration", type=float, default=None, metavar="S")
    p.add_argument("--plot", default=None, metavar="FILE.png")
    p.add_argument("--save", default=None, metavar="FILE",
                   help="save every time series and the metadata of the run: FILE.npz, or FILE.csv (one flat "
                        "table); read back with fwctl.sim.load_run")  # fmt: skip


def cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl simulate``: one closed-loop run; the JSON contract of the harness issue."""
    from fwctl.model.params import load_aircraft
    from fwctl.model.wind import LEVELS
    from fwctl.sim.runner import fly_scenario
    from fwctl.sim.scenario import ReferenceAfterEndWarning, load_scenario

    check_controller_name(args.controller, "simulate")
    check_scenario_name(args.scenario, "simulate")
    apply_design(args, "simulate")
    check_name(args.wind, LEVELS, "wind level")
    check_name(args.estimator, ESTIMATORS, "estimator")
    check_name(args.longitudinal, ("default", "tecs"), "longitudinal loop")
    if args.longitudinal == "tecs" and args.controller not in ("pid", "lqr", "mpc"):
        raise CLIError("fwctl simulate: --longitudinal tecs drives the pitch loop of an attitude-command mode (pid, "
                       f"lqr, mpc); {args.controller!r} has none: use --controller pid, lqr or mpc")  # fmt: skip
    if args.save and not args.save.endswith((".npz", ".csv")):
        raise CLIError(f"fwctl simulate: --save needs a .npz or .csv file name, got {args.save!r}")
    start = start_override(args)
    ac = load_aircraft(args.aircraft)
    steady = None if args.steady_wind is None else tuple(args.steady_wind)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReferenceAfterEndWarning)
        sc = load_scenario(args.scenario, ac, wind=args.wind, seed=args.seed, duration=args.duration,
                           steady_wind=steady, start=start)  # fmt: skip
    for w in caught:
        if issubclass(w.category, ReferenceAfterEndWarning):
            print(f"fwctl simulate: warning: {w.message} (--duration {args.duration:g})", file=sys.stderr)
    delay = bool(getattr(args, "compute_delay", False))
    compensate = bool(getattr(args, "delay_compensation", False))
    if compensate and not delay:
        raise CLIError("fwctl simulate: --delay-compensation needs --compute-delay (there is no delay to compensate)")
    controller: Any = args.controller
    if args.longitudinal == "tecs":
        from functools import partial

        from fwctl.design.tecs import make_tecs_controller

        controller = partial(make_tecs_controller, controller=args.controller, delay_compensation=compensate)
    scheduled = check_scheduled(args, [args.controller])
    if scheduled and args.longitudinal == "tecs":
        raise CLIError("fwctl simulate: --scheduled has no TECS design; drop --longitudinal tecs or --scheduled")
    res = fly_scenario(sc, controller, args.estimator, compute_delay=delay,
                       estimator_inputs=getattr(args, "estimator_inputs", "commanded"),
                       **({"delay_compensation": True} if compensate else {}),
                       **({"scheduled": True} if scheduled else {}))
    stats = res.trajectory.controller_stats
    if "fault" in stats:  # a user controller failed: the run ended there (its status says so); say why on stderr
        print(f"fwctl simulate: {stats['fault']}", file=sys.stderr)
        if getattr(args, "traceback", False) and "fault_traceback" in stats:
            print(stats["fault_traceback"].rstrip("\n"), file=sys.stderr)
    if args.plot:
        from fwctl.plotting.figure import save_figure, use_file_backend
        from fwctl.plotting.runs import plot_runs

        use_file_backend()
        save_figure(plot_runs([res.trajectory]), args.plot)
        print(f"fwctl simulate: wrote {args.plot}", file=sys.stderr)
    out = res.summary()
    if args.save:
        from fwctl.sim.runs import save_run

        save_run(args.save, res.trajectory, **run_meta(out))
        out["saved"] = args.save
        print(f"fwctl simulate: wrote {args.save}", file=sys.stderr)
    return out


def run_meta(summary: dict[str, Any]) -> dict[str, Any]:
    """The metadata a saved run carries, from a run's summary."""
    keep = ("estimator", "wind", "seed", "start", "scenario_file", "metrics")
    return {k: summary[k] for k in keep if k in summary}


def table_simulate(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_simulate`'s result (degrees and percent; the JSON is SI and radians)."""

    m = d["metrics"]
    deg = 180.0 / math.pi
    head = (f"  {'channel':9s} {'rise[s]':>8s} {'overshoot':>9s} {'settle[s]':>9s} {'ss err':>9s} {'rms err':>9s}"
            "  (overshoot in %; errors in m, deg, m/s)")  # fmt: skip
    lines = [f"{d['aircraft']} / {d['controller']} / {d['scenario']} (estimator {d['estimator']}, "
             f"turbulence {d['wind']}): {d['verdict']} ({d['verdict_detail']})"]  # fmt: skip
    if "start" in d:
        st = d["start"]
        turn = "" if st["radius"] is None else f", R = {st['radius']:g} m"
        lines.append(f"  start: Va = {st['Va']:g} m/s, h = {st['altitude']:g} m, gamma = "
                     f"{math.degrees(st['gamma']):g} deg{turn} ({st['source']})")  # fmt: skip
        if "crab" in st:
            w = ", ".join(f"{v:g}" for v in st["wind"])
            hdg, crs, crab = (round(math.degrees(st[k]), 2) + 0.0 for k in ("heading", "course", "crab"))
            lines.append(f"  trimmed in the steady wind ({w}) m/s NED: heading {hdg:.2f} deg, course {crs:.2f} deg, "
                         f"crab {crab:.2f} deg")
    lines.append(head)
    for ch in ("altitude", "course", "airspeed"):
        c = m[ch]
        scale = {"rise_time": 1.0, "overshoot": 100.0, "settling_time": 1.0,
                 "steady_state_error": deg if ch == "course" else 1.0, "rms_error": deg if ch == "course" else 1.0}
        f = [("-" if c[k] is None else f"{c[k] * scale[k]:.3g}") for k in scale]  # fmt: skip
        lines.append(f"  {ch:9s} {f[0]:>8s} {f[1]:>9s} {f[2]:>9s} {f[3]:>9s} {f[4]:>9s}")
    sat, env = m["saturation"], m["envelope"]
    per = ", ".join(f"{k} {100 * v['position']:.1f}/{100 * v['rate']:.1f}" for k, v in sat.items() if k != "total")
    lines.append(f"  saturated (position/rate, % of the time): total {100 * sat['total']['position']:.1f}/"
                 f"{100 * sat['total']['rate']:.1f}; {per}")
    lines.append(f"  envelope used: bank {math.degrees(env['phi_max_used']):.1f} deg, "
                 f"alpha {math.degrees(env['alpha_max_used']):.1f} deg")
    est_t = (f"; estimator step median {m['estimator_compute_time_median_s'] * 1e6:.1f} us, p99 "
             f"{m['estimator_compute_time_p99_s'] * 1e6:.1f} us" if "estimator_compute_time_median_s" in m else "")
    delay = ", computation delay 1 controller sample" if d.get("compute_delay") else ""
    lines.append(f"  control effort {m['control_effort']:.4g}, controller step median "
                 f"{m['compute_time_median_s'] * 1e6:.1f} us, p99 {m['compute_time_p99_s'] * 1e6:.1f} us{est_t}{delay}")
    if "estimation" in m:
        e = m["estimation"]
        ang = {"phi", "theta", "psi", "chi", "alpha", "beta"}
        unit = {**{k: " deg" for k in ang}, "pn": " m", "pe": " m", "h": " m", "Va": " m/s"}
        lines.append("  estimation RMS: " + ", ".join(f"{k} {v * (deg if k in ang else 1.0):.3g}{unit.get(k, '')}"
                                                      for k, v in e.items()))  # fmt: skip
    if d.get("saved"):
        lines.append(f"  saved {d['saved']}")
    return "\n".join(lines)


COMMANDS: dict[str, Command] = {"simulate": Command(_add_simulate, cmd_simulate, table_simulate)}
