"""``fwctl analyze``: margins, sensitivities, closed-loop poles and gains of one design at one trim."""

from __future__ import annotations

import argparse
import math
from typing import Any

from fwctl.cli.common import (
    CLIError,
    Command,
    add_command,
    aircraft_flags,
    announce,
    apply_design,
    check_scheduled,
    condition_flags,
    design_flags,
    scheduled_flag,
)

__all__ = ["COMMANDS", "ANALYZABLE", "cmd_analyze", "table_analyze"]

#: Controllers with a linear model (the cvxpy twin is the same problem as ``mpc``).
ANALYZABLE = ("pid", "lqr", "mpc")


def _add_analyze(sub: Any) -> None:
    p = add_command(sub, "analyze", "stability margins, sensitivities, closed-loop poles and gains of a design",
                    aircraft_flags(), condition_flags(gamma_default=0.0, radius=True, what="design", ranges=True),
                    design_flags())  # fmt: skip
    p.add_argument("--controller", required=True,
                   help="pid, lqr, mpc, or module:Factory / file.py:Factory for your own controller with a "
                        "linear_blocks(x_op) method (fwctl.design.protocol.LinearizableController)")
    p.add_argument("--break-at", default=None, metavar="SIGNALS",
                   help="comma-separated break points (default: the actuator inputs and the cascade commands); any "
                        "actuator input, measured output (theta, q, va, chi, ...) or cascade command (phi_c, theta_c)")
    p.add_argument("--compute-delay", action="store_true",
                   help="one controller sample of computation delay at the actuators, and the MPC compensating it (as "
                        "fwctl compare flies)")
    p.add_argument("--no-sensitivity", action="store_true",
                   help="skip the design-parameter sensitivities of the failing requirements (a re-design and partial "
                        "re-analysis per parameter, a few seconds)")  # fmt: skip
    p.add_argument("--plot", default=None, metavar="DIR", help="write Bode, Nyquist, S/T and pole-map figures here")
    scheduled_flag(p)
    p.add_argument("--envelope", action="store_true",
                   help="also analyse across the envelope: at every point of the --va x --altitude grid (MIN:MAX:N; "
                        "default the [design.schedule] grid) and every midpoint between the scheduled design's grid "
                        "points, the scheduled design (pid, lqr) and the fixed cruise design side by side ('points')")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="with --envelope: processes analysing the points (default: the CPUs, at most 4)")
    p.epilog = ("With --scheduled the design is the scheduled one made at the aircraft's [cruise] condition and "
                "analysed at --va / --altitude (default: cruise): the PID scaled at that airspeed, the LQR's "
                "interpolated gains frozen there (no sensitivities).")


def cmd_analyze(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl analyze``: the analysis document (SI units, radians; margins in dB and degrees as named)."""
    from fwctl.cli.simulate import check_controller_name
    from fwctl.design.analysis.loops import is_analysable
    from fwctl.design.analysis.report import analyze
    from fwctl.design.registry import make_controller
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    check_controller_name(args.controller, "analyze", ANALYZABLE)
    apply_design(args, "analyze")
    ac = load_aircraft(args.aircraft)
    va_grid = alt_grid = None
    if args.envelope:
        va_grid, alt_grid = _ranges(args)
        va, alt = ac.cruise.Va, ac.cruise.altitude  # the document's own analysis: at cruise
    else:
        va = ac.cruise.Va if args.va is None else _number(args.va, "--va")
        alt = ac.cruise.altitude if args.altitude is None else _number(args.altitude, "--altitude")
    model = Model(ac)
    R = math.inf if args.radius is None else args.radius
    tp = trim(model, va, gamma=math.radians(args.gamma), R=R, altitude=alt)
    lin = linearize(model, tp)
    scheduled = check_scheduled(args, [args.controller])
    loops = tuple(x.strip() for x in args.break_at.split(",") if x.strip()) if args.break_at else None
    if args.envelope and args.workers is not None and args.workers < 1:
        raise CLIError(f"fwctl analyze: --workers must be >= 1, got {args.workers}")

    def own(ctrl: Any) -> Any:
        """The document's own analysis of ``ctrl`` at (va, alt), with the sensitivities of a fixed design."""
        if not is_analysable(ctrl):
            raise CLIError(f"fwctl analyze: controller {args.controller!r} ({type(ctrl).__name__}) has no linear "
                           "model: give it a linear_blocks(x_op) method returning its discrete control.StateSpace "
                           "blocks (fwctl.design.protocol.LinearizableController)")  # fmt: skip
        an = analyze(ac, lin, ctrl, name=args.controller, loops=loops, compute_delay=args.compute_delay)
        if not args.no_sensitivity and not scheduled:  # the sensitivities re-design the fixed design
            from fwctl.design.analysis.sensitivity import sensitivities

            an = sensitivities(an, ac, lin, ctrl)
        return an

    if not args.envelope:
        if scheduled:  # designed at cruise, analysed at the stated condition
            tp_d = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
            ctrl = make_controller(args.controller, ac, tp_d, model=model, delay_compensation=args.compute_delay,
                                   scheduled=True)  # fmt: skip
            if hasattr(ctrl, "frozen"):
                ctrl = ctrl.frozen(va, alt)
        else:
            ctrl = make_controller(args.controller, ac, tp, model=model, lin=lin,
                                   delay_compensation=args.compute_delay)  # fmt: skip
        an = own(ctrl)
        out = an.as_dict()
    else:  # the envelope's designs are the document's (made at cruise, level flight), analysed while it runs
        import time

        from fwctl.studies.schedule_margins import schedule_margins

        got: dict[str, Any] = {}

        def meanwhile(fixed: Any, sched: Any) -> None:
            ctrl = fixed
            if scheduled:
                ctrl = sched.frozen(va, alt) if hasattr(sched, "frozen") else sched
            got["an"] = own(ctrl)

        t0 = time.perf_counter()
        sm = schedule_margins(ac, args.controller, va_grid, alt_grid, model=model, workers=args.workers,
                              compute_delay=args.compute_delay, meanwhile=meanwhile)  # fmt: skip
        an = got["an"]
        out = an.as_dict()
        out["envelope"] = sm.to_json() | {"seconds": time.perf_counter() - t0}
        out["points"] = [p.to_json() for p in sm.points]
        if args.plot:  # the margin maps of the grid, fixed and scheduled
            from fwctl.plotting.envelope_map import save_margin_figure
            from fwctl.plotting.figure import use_file_backend

            use_file_backend()
            out["envelope"]["figures"] = [str(save_margin_figure(m, args.plot)) for m in sm.envelope_margins()]
            for f in out["envelope"]["figures"]:
                announce("analyze", f)
    if scheduled:
        out["scheduled"] = {"design_point": {"va": float(ac.cruise.Va), "altitude": float(ac.cruise.altitude)},
                            "analysed_at": {"va": float(va), "altitude": float(alt)}}  # fmt: skip
    if args.plot:
        from fwctl.plotting.analysis import save_analysis_figures
        from fwctl.plotting.figure import use_file_backend

        use_file_backend()
        out["figures"] = [str(p) for p in save_analysis_figures(an, args.plot)]
        for f in out["figures"]:
            announce("analyze", f)
    return out


def _number(text: str, flag: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise CLIError(f"fwctl analyze: {flag} must be a number (a MIN:MAX:N range needs --envelope), got "
                       f"{text!r}") from None  # fmt: skip


def _ranges(args: argparse.Namespace) -> tuple[tuple[float, ...] | None, tuple[float, ...] | None]:
    """The ``--envelope`` grid of ``--va`` [m/s] and ``--altitude`` [m] (None: the design grid's)."""
    from fwctl.cli.envelope_map import parse_range

    try:
        va = parse_range(args.va, "--va", "m/s")
        alt = parse_range(args.altitude, "--altitude", "m")
    except CLIError as exc:
        raise CLIError(str(exc).replace("fwctl envelope:", "fwctl analyze:", 1)) from None
    if va is not None and min(va) <= 0.0:
        raise CLIError(f"fwctl analyze: --va: airspeeds must be positive [m/s], got {min(va):g}")
    if args.radius is not None or args.gamma != 0.0:
        raise CLIError("fwctl analyze: --envelope analyses level flight; drop --gamma and --radius")
    return va, alt


def _f(v: Any, fmt: str) -> str:
    return "inf" if v is None else format(v, fmt)


def _req_what(r: dict[str, Any]) -> str:
    return r["name"] + (f" at {r['frequency_rad_s']:.3g} rad/s" if "frequency_rad_s" in r else "")


def _req_line(r: dict[str, Any], width: int) -> list[str]:
    value = _f(r["value"], "9.3f") if r["value"] is not None else ("-inf" if r["limit"] < 0 else "inf").rjust(9)
    unit = f" {r['unit']}" if r.get("unit", "-") != "-" else ""
    out = [f"    {'pass' if r['pass'] else 'FAIL'}  {_req_what(r):{width}s} {value}  (limit {r['limit']:g}{unit})"]
    for x in r.get("sensitive_to", []):
        out.append(f"          {x['direction']} {x['parameter']} (now {x['value']:.4g}): d/d{x['parameter']} "
                   f"{x['derivative']:+.4g} {x['unit']}, {x['per_10_percent']:+.3g}{unit} per +10 %")
    return out


def table_analyze(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_analyze`'s result."""
    c = d["condition"]
    lines = [f"{d['aircraft']} / {d['controller']} at Va {c['Va']:g} m/s, h {c['altitude']:g} m, gamma "
             f"{math.degrees(c['gamma']):g} deg (sampled at {d['dt']:g} s"
             f"{', one sample of computation delay' if d.get('compute_delay') else ''}; actuator model: "
             f"{d.get('actuator_model', 'none')}): closed loop {'stable' if d['stable'] else 'UNSTABLE'}",
             "  GM+ = gain-increase margin, GM- = gain-reduction margin (how far the loop gain may rise / fall), "
             "from every phase crossover",
             f"  {'broken at':9s} {'GM+[dB]':>7s} {'GM-[dB]':>7s} {'PM[deg]':>7s} {'DM[s]':>7s} {'wc[r/s]':>7s} "
             f"{'disk a':>6s} {'dGM[dB]':>7s} {'dPM[deg]':>8s} {'Ms':>5s}"]  # fmt: skip
    for lp in d["loops"]:
        dm = lp["disk_margin"]
        lower = lp.get("gain_margin_lower_db")
        lines.append(f"  {lp['break_point']:9s} {_f(lp.get('gain_margin_upper_db'), '7.2f')} "
                     f"{'-inf' if lower is None else format(lower, '.2f'):>7s} "
                     f"{_f(lp['phase_margin_deg'], '7.1f')} {_f(lp['delay_margin_s'], '7.3f')} "
                     f"{_f(lp['crossover_rad_s'], '7.3g')} "
                     f"{_f(dm['alpha'], '6.3f')} {_f(dm['gain_db'], '7.2f')} {_f(dm['phase_deg'], '8.1f')} "
                     f"{lp['Ms']:5.2f}")  # fmt: skip
    s = d["simultaneous_disk_margin"]
    lines.append(f"  simultaneous disk margin at the actuator inputs: alpha {_f(s['alpha'], '.3f')} "
                 f"(+-{_f(s['gain_db'], '.2f')} dB, +-{_f(s['phase_deg'], '.1f')} deg); Ms {d['Ms']:.2f}, "
                 f"Mt {d['Mt']:.2f}")  # fmt: skip
    bw = d.get("bandwidth_rad_s")
    lines.append("  requirements: GM+ >= 6 dB, GM- <= -6 dB, |PM| >= 45 deg at each actuator input and cascade break "
                 "point (MIL-F-9490D);")
    lines.append(f"  Ms <= 2; damping >= 0.35 (MIL-F-8785C short period) of the closed-loop poles up to "
                 f"{_f(bw, '.3g')} rad/s; under a")  # fmt: skip
    lines.append("  failing one, the design parameters it is most sensitive to (finite differences of re-designs):")
    width = max((len(_req_what(r)) for r in d["requirements"]), default=10)
    for r in d["requirements"]:
        lines.extend(_req_line(r, width))
    lines.append("  closed-loop poles (continuous-time equivalents, one per conjugate pair):")
    mw = max((len(p["mode"]) for p in d["closed_loop_poles"]), default=4)
    lines.append(f"    {'mode':{mw}s} {'real':>9s} {'imag':>8s} {'wn':>7s} {'zeta':>6s}")
    for p in d["closed_loop_poles"]:
        lines.append(f"    {p['mode']:{mw}s} {p['real']:9.4f} {p['imag']:8.4f} {p['wn']:7.3f} {p['zeta']:6.3f}")
    for t in d.get("gains", []):
        lines.append(f"  {t['name']}:")
        cols = t["columns"]
        w = max(9, *(len(x) + 1 for x in cols))
        rw = max(len(r) for r in t["rows"]) + 2
        lines.append(" " * (rw + 2) + "".join(f"{x:>{w}s}" for x in cols) + ("  unit" if t["units"] else ""))
        for i, r in enumerate(t["rows"]):
            unit = f"  {t['units'][i]}" if t["units"] else ""
            lines.append(f"    {r:<{rw}s}" + "".join(f"{v:>{w}.4g}" for v in t["values"][i]) + unit)
    if d.get("figures"):
        lines.append("  figures: " + ", ".join(d["figures"]))
    if "points" in d:
        lines.extend(_envelope_lines(d))
    return "\n".join(lines)


def _envelope_lines(d: dict[str, Any]) -> list[str]:
    """The ``--envelope`` section of the table: per point, the scheduled design and the fixed one side by side."""
    e = d["envelope"]
    fp = e["fixed_design_point"]
    head = (f"  across the envelope ({e['analysed']} conditions in {e['seconds']:.1f} s): fixed design (at "
            f"{fp['va']:g} m/s, {fp['altitude']:g} m) passes {e['passed_fixed']}")
    if e["scheduled"]:
        head += f", scheduled design passes {e['passed_scheduled']}"
    out = [head, f"    {'va[m/s]':>8s} {'h[m]':>7s} {'point':>6s}  {'scheduled':22s}  fixed" if e["scheduled"] else
           f"    {'va[m/s]':>8s} {'h[m]':>7s} {'point':>6s}  fixed"]  # fmt: skip

    def one(p: dict[str, Any]) -> str:
        if not p["analysed"]:
            return "not analysed".ljust(22)
        ok = "pass" if p["requirements_pass"] else "FAIL"
        return f"{ok} Ms {_f(p['Ms'], '.2f')} dm {_f(p['min_disk_alpha'], '.2f')}".ljust(22)

    for p in d["points"]:
        kind = "design" if p["design_point"] else ("mid" if p["midpoint"] else "")
        both = [p] + ([p["fixed"]] if "fixed" in p else [])
        missed = "; ".join(", ".join(x["failed"]) for x in both if x["analysed"] and not x["requirements_pass"])
        cols = "  ".join(one(x) for x in both) + (f"  missed: {missed}" if missed else "")
        out.append(f"    {p['va']:8.2f} {p['altitude']:7.0f} {kind:>6s}  {cols.rstrip()}")
    return out


COMMANDS: dict[str, Command] = {"analyze": Command(_add_analyze, cmd_analyze, table_analyze)}
