"""``fwctl mission``: fly a mission (waypoints, orbits) with a guidance law around an inner controller."""

from __future__ import annotations

import argparse
import math
from typing import Any

from fwctl.cli.common import ESTIMATORS, CLIError, Command, add_command, aircraft_flags, announce, check_name

__all__ = ["COMMANDS", "cmd_mission", "table_mission"]


def _add_mission(sub: Any) -> None:
    from fwctl.sim.mission_file import MISSIONS

    p = add_command(sub, "mission", "fly a mission: a path manager and a guidance law around an inner controller",
                    aircraft_flags())  # fmt: skip
    p.add_argument(
        "--controller",
        required=True,
        help="inner controller: pid, lqr, mpc, mpc-cvxpy, nmpc, nmpc-ipopt or module:Factory",
    )
    p.add_argument("--mission", required=True, help=f"{', '.join(MISSIONS)}, or the path of a mission file (.toml)")
    p.add_argument("--guidance", default="npfg", help="lateral guidance: vf, l1 or npfg (default npfg)")
    p.add_argument(
        "--longitudinal",
        default="default",
        help="longitudinal outer loop: default (the controller's own) or tecs (over the pitch loop of pid, lqr or "
        "mpc)",
    )
    p.add_argument("--estimator", default="truth", help="truth or ekf")
    p.add_argument(
        "--steady-wind",
        type=float,
        nargs=3,
        default=None,
        metavar=("WN", "WE", "WD"),
        help="steady NED wind [m/s] (default: the mission file's)",
    )
    p.add_argument(
        "--turbulence",
        default=None,
        metavar="LEVEL",
        help="none, light, moderate or severe (default: the mission file's)",
    )
    p.add_argument("--seed", type=int, default=0, help="turbulence and sensor seed (default 0)")
    p.add_argument("--save", default=None, metavar="FILE", help="save the run: FILE.npz or FILE.csv")
    p.add_argument(
        "--plot",
        default=None,
        metavar="DIR",
        help="write ground_track.png (north-east, path and wind), altitude.png and airspeed.png",
    )


def cmd_mission(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl mission``: the JSON layout of issue 25."""
    from pathlib import Path

    from fwctl.cli.simulate import check_controller_name
    from fwctl.guidance import GUIDANCE_LAWS
    from fwctl.model.params import load_aircraft
    from fwctl.model.wind import LEVELS
    from fwctl.sim.mission import LONGITUDINAL, fly_mission
    from fwctl.sim.mission_file import MISSIONS, load_mission

    check_controller_name(args.controller, "mission")
    check_name(args.guidance, GUIDANCE_LAWS, "guidance law", "mission")
    check_name(args.longitudinal, LONGITUDINAL, "longitudinal loop", "mission")
    check_name(args.estimator, ESTIMATORS, "estimator", "mission")
    check_name(args.turbulence, LEVELS, "turbulence level", "mission")
    if args.mission not in MISSIONS and not Path(args.mission).is_file():
        raise CLIError(f"fwctl mission: unknown mission {args.mission!r}; valid: {', '.join(MISSIONS)} or the path "
                       "of a mission file (.toml)")  # fmt: skip
    if args.save and not args.save.endswith((".npz", ".csv")):
        raise CLIError(f"fwctl mission: --save needs a .npz or .csv file name, got {args.save!r}")
    if args.longitudinal == "tecs" and args.controller not in ("pid", "lqr", "mpc"):
        raise CLIError("fwctl mission: --longitudinal tecs drives the pitch loop of an attitude-command mode (pid, "
                       f"lqr, mpc); {args.controller!r} has none: use --controller pid, lqr or mpc")  # fmt: skip
    ac = load_aircraft(args.aircraft)
    spec = load_mission(args.mission, ac)
    res = fly_mission(ac, args.controller, spec, guidance=args.guidance, longitudinal=args.longitudinal,
                      estimator=args.estimator, turbulence=args.turbulence, seed=args.seed,
                      steady_wind=None if args.steady_wind is None else tuple(args.steady_wind))  # fmt: skip
    out = res.to_json()
    if args.plot:
        from fwctl.plotting.figure import use_file_backend
        from fwctl.plotting.mission import mission_figures

        use_file_backend()
        out["plots"] = [str(p) for p in mission_figures(res, args.plot)]
        for f in out["plots"]:
            announce("mission", f)
    if args.save:
        from fwctl.sim.runs import save_run

        save_run(args.save, res.trajectory, estimator=args.estimator, seed=args.seed)
        out["saved"] = args.save
        announce("mission", args.save)
    return out


def table_mission(d: dict[str, Any]) -> str:
    """Readable summary of :func:`cmd_mission`'s result."""

    def f(v: Any, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    m = d["metrics"]
    lines = [f"{d['aircraft']} / {d['controller']} / {d['guidance']} ({d['longitudinal']} longitudinal) / "
             f"{d['mission']}: {d['verdict']} ({m['verdict_detail']})",
             f"  waypoints {d['waypoints_reached']}/{d['waypoints_total']}, orbits {m['orbits_flown']}/"
             f"{m['orbits_total']}, {d['duration_s']:.1f} s; wind {m['wind_steady_ned_mps']} m/s NED, turbulence "
             f"{m['turbulence']}",
             f"  cross-track RMS {f(d['cross_track_rms_m'], '.2f')} m, max {f(d['cross_track_max_m'], '.2f')} m; "
             f"altitude RMS {f(d['altitude_rms_m'], '.2f')} m; airspeed RMS {f(d['airspeed_rms_mps'], '.2f')} m/s",
             f"  ground speed min {d['ground_speed_min_mps']:.1f} m/s; airspeed {m['airspeed_min_mps']:.1f}-"
             f"{m['airspeed_max_mps']:.1f} m/s; bearing feasibility min {f(d['bearing_feasibility_min'], '.2f')}; "
             f"throttle on a stop {100 * m['throttle_on_stop_fraction']:.1f} %; peak bank "
             f"{math.degrees(m['envelope']['phi_max_used']):.1f} deg",
             "  leg kind         xt RMS[m]  xt max[m]  time[s]"]  # fmt: skip
    for leg in d["legs"]:
        lines.append(f"  {leg['index']:3d} {leg['kind']:12s} {f(leg['cross_track_rms_m'], '9.2f')}  "
                     f"{f(leg['cross_track_max_m'], '9.2f')}  {leg['duration_s']:7.1f}")  # fmt: skip
    for p in d.get("plots", []):
        lines.append(f"  wrote {p}")
    if d.get("saved"):
        lines.append(f"  saved {d['saved']}")
    return "\n".join(lines)


COMMANDS: dict[str, Command] = {"mission": Command(_add_mission, cmd_mission, table_mission)}
