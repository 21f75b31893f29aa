"""``fwctl simulate``: fly one controller through one scenario and print its metrics."""

from __future__ import annotations

import argparse
import math
from typing import Any

from fwctl.cli.common import ESTIMATORS, Command, check_name

__all__ = ["COMMANDS", "cmd_simulate", "table_simulate"]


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


def cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl simulate``: one closed-loop run; the JSON contract of the harness issue."""
    from fwctl.design.registry import CONTROLLERS
    from fwctl.model.params import load_aircraft
    from fwctl.model.wind import LEVELS
    from fwctl.sim.runner import fly
    from fwctl.sim.scenario import SCENARIOS

    check_name(args.controller, CONTROLLERS, "controller")
    check_name(args.scenario, SCENARIOS, "scenario")
    check_name(args.wind, LEVELS, "wind level")
    check_name(args.estimator, ESTIMATORS, "estimator")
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
             f"wind {d['wind']}): {d['verdict']} ({d['verdict_detail']})", head]  # fmt: skip
    for ch in ("altitude", "course", "airspeed"):
        c = m[ch]
        f = [("-" if c[k] is None else f"{c[k]:.3g}") for k in
             ("rise_time", "overshoot", "settling_time", "steady_state_error", "rms_error")]  # fmt: skip
        lines.append(f"  {ch:9s} {f[0]:>8s} {f[1]:>9s} {f[2]:>9s} {f[3]:>9s} {f[4]:>9s}")
    sat, env = m["saturation"], m["envelope"]
    per = ", ".join(f"{k} {100 * v['position']:.1f}/{100 * v['rate']:.1f}" for k, v in sat.items() if k != "total")
    lines.append(f"  saturated (position/rate, % of the time): total {100 * sat['total']['position']:.1f}/"
                 f"{100 * sat['total']['rate']:.1f}; {per}")
    lines.append(f"  envelope used: bank {math.degrees(env['phi_max_used']):.1f} deg, "
                 f"alpha {math.degrees(env['alpha_max_used']):.1f} deg")
    lines.append(f"  control effort {m['control_effort']:.4g}, controller step median "
                 f"{m['compute_time_median_s'] * 1e6:.1f} us, p99 {m['compute_time_p99_s'] * 1e6:.1f} us")
    if "estimation" in m:
        e = m["estimation"]
        lines.append("  estimation RMS: " + ", ".join(f"{k} {v:.3g}" for k, v in e.items()))
    return "\n".join(lines)



COMMANDS: dict[str, Command] = {"simulate": Command(_add_simulate, cmd_simulate, table_simulate)}
