"""``fwctl envelope``: the trim and flying-qualities map over airspeed x altitude x flight-path angle.

The computation is :func:`fwctl.studies.envelope_map.envelope_map` (not :mod:`fwctl.design.envelope`, the limits
every controller is given); the figures :func:`fwctl.plotting.envelope_map.save_envelope_figures`.
"""

from __future__ import annotations

import argparse
import math
import re
from typing import Any

from fwctl.cli.common import CLIError, Command, add_command, aircraft_flags, announce

__all__ = ["COMMANDS", "MAX_GRID", "MAX_POINTS", "cmd_envelope", "parse_list", "parse_range", "table_envelope"]

#: Most values on one axis of the grid, and most grid points in all (a few milliseconds each, more with margins).
MAX_POINTS = 500
MAX_GRID = 20000


def parse_range(text: str | None, flag: str, unit: str) -> tuple[float, ...] | None:
    """``MIN:MAX:N`` (N evenly spaced values, MIN and MAX included) or one value, as floats; None passes.

    Raises
    ------
    CLIError
        Not numbers, ``MIN > MAX``, ``N`` not an integer >= 1, or ``N = 1`` with ``MIN != MAX``.
    """
    if text is None:
        return None
    parts = text.split(":")
    err = f"fwctl envelope: {flag} must be MIN:MAX:N ({unit}; N values from MIN to MAX) or one value"
    if len(parts) not in (1, 3):
        raise CLIError(f"{err}, got {text!r}")
    try:
        nums = [float(x) for x in parts[:2]]
    except ValueError:
        raise CLIError(f"{err}, got {text!r}") from None
    if not all(math.isfinite(v) for v in nums):
        raise CLIError(f"{err}, got the non-finite {text!r}")
    if len(parts) == 1:
        return (nums[0],)
    lo, hi = nums
    try:
        n = int(parts[2])
    except ValueError:
        raise CLIError(f"fwctl envelope: {flag}: N must be an integer >= 1, got {parts[2]!r}") from None
    if n < 1:
        raise CLIError(f"fwctl envelope: {flag}: N must be an integer >= 1, got {n}")
    if n > MAX_POINTS:
        raise CLIError(f"fwctl envelope: {flag}: N = {n} is more than {MAX_POINTS} values on one axis")
    if lo > hi:
        raise CLIError(f"fwctl envelope: {flag}: MIN {lo:g} is above MAX {hi:g} {unit}")
    if n == 1 and lo != hi:
        raise CLIError(f"fwctl envelope: {flag}: N = 1 needs MIN = MAX (or give one value), got {text!r}")
    if n == 1:
        return (lo,)
    return tuple(lo + (hi - lo) * i / (n - 1) for i in range(n))


def parse_list(text: str | None, flag: str) -> tuple[float, ...] | None:
    """A comma-separated list of numbers; None passes. Raises :class:`CLIError` on a non-number or an empty list."""
    if text is None:
        return None
    try:
        out = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise CLIError(f"fwctl envelope: {flag} must be comma-separated numbers, got {text!r}") from None
    if not out:
        raise CLIError(f"fwctl envelope: {flag} is empty")
    if len(out) > MAX_POINTS:
        raise CLIError(f"fwctl envelope: {flag} has {len(out)} values, more than {MAX_POINTS}")
    return out


def _controllers(text: str | None) -> tuple[str, ...]:
    from fwctl.cli.common import names
    from fwctl.studies.envelope_margins import ANALYZABLE

    if text is None:
        return ()
    out = names(text, ANALYZABLE, "controller", "envelope")
    if not out:
        raise CLIError(f"fwctl envelope: --controller is empty; valid: {', '.join(ANALYZABLE)}")
    return out


def _add(sub: Any) -> None:
    p = add_command(sub, "envelope", "trim feasibility, modes, CAP and speed / climb boundaries over airspeed x "
                    "altitude x flight-path angle", aircraft_flags())  # fmt: skip
    p.add_argument("--va", default=None, metavar="MIN:MAX:N",
                   help="airspeeds [m/s]: N evenly spaced from MIN to MAX, or one value (default: 12 from 90 %% of "
                        "the lower of the file's Va_min and the lowest stall speed found to 105 %% of the higher of "
                        "Va_max and the highest top speed)")  # fmt: skip
    p.add_argument("--altitude", default=None, metavar="MIN:MAX:N",
                   help="altitudes [m]: MIN:MAX:N or one value (default: 5 from 0 to twice the cruise altitude, at "
                        "least 1000 m; the cruise altitude alone for a constant-density atmosphere)")  # fmt: skip
    p.add_argument("--gamma-deg", default=None, metavar="LIST",
                   help="comma-separated flight-path angles [deg] within (-90, 90) (default: 0; -6,-3,0,3,6 for a "
                        "constant-density atmosphere)")  # fmt: skip
    p.add_argument(
        "--controller",
        default=None,
        metavar="NAMES",
        help="comma-separated pid, lqr, mpc: analyse each one's design made at cruise at every trimmed grid "
        "point (the requirements of fwctl analyze, the worst disk margin, Ms) and map its margins",
    )
    p.add_argument(
        "--local-designs",
        action="store_true",
        help="with --controller: also design each controller anew at every grid point and analyse it there "
        "(the frozen-point limit of a design scheduled on the grid), beside the cruise design",
    )
    p.add_argument("--compute-delay", action="store_true",
                   help="with --controller: one controller sample of computation delay at the actuators, and the MPC "
                        "compensating it (as fwctl analyze --compute-delay and fwctl compare)")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes of the margin analyses (default: the CPUs available, at most 4)")  # fmt: skip
    # a range may start with a minus sign (--altitude -500:2000:6): read it as a value, not as an unknown option
    p._negative_number_matcher = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[\d.]+(?:e[-+]?\d+)?:")
    p.add_argument(
        "--plot",
        default=None,
        metavar="DIR",
        help="write the heat maps here (feasibility, throttle, short-period, Dutch-roll and CAP levels)",
    )


def cmd_envelope(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl envelope``: the map as the JSON contract's dict (SI units, radians)."""
    from fwctl.model.dynamics import Model
    from fwctl.model.params import load_aircraft
    from fwctl.studies.envelope_map import envelope_map

    va = parse_range(args.va, "--va", "m/s")
    alt = parse_range(args.altitude, "--altitude", "m")
    gam_deg = parse_list(args.gamma_deg, "--gamma-deg")
    if va is not None and min(va) <= 0.0:
        raise CLIError(f"fwctl envelope: --va: airspeeds must be positive [m/s], got {min(va):g}")
    if gam_deg is not None and not all(abs(g) < 90.0 for g in gam_deg):
        raise CLIError(f"fwctl envelope: --gamma-deg: flight-path angles must be within (-90, 90) deg, got "
                       f"{args.gamma_deg!r}")  # fmt: skip
    sizes = [len(x) for x in (va, alt, gam_deg) if x is not None]
    if math.prod(sizes) > MAX_GRID:
        raise CLIError(f"fwctl envelope: the grid has {math.prod(sizes)} points, more than {MAX_GRID}")
    ctrls = _controllers(args.controller)
    if (args.local_designs or args.compute_delay or args.workers is not None) and not ctrls:
        raise CLIError("fwctl envelope: --local-designs, --compute-delay and --workers need --controller")
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"fwctl envelope: --workers must be >= 1, got {args.workers}")
    ac = load_aircraft(args.aircraft)
    gam = None if gam_deg is None else tuple(math.radians(g) for g in gam_deg)
    try:
        model = Model(ac)
        emap = envelope_map(model, va=va, altitude=alt, gamma=gam)
    except ValueError as exc:
        raise CLIError(f"fwctl envelope: {exc}") from None
    out = emap.to_json()
    margins = []
    if ctrls:
        from fwctl.studies.envelope_margins import envelope_margins

        margins = [envelope_margins(ac, c, emap.va, emap.altitude, emap.gamma, model=model, workers=args.workers,
                                    compute_delay=args.compute_delay)
                   for c in ctrls]  # fmt: skip
        out["margins"] = {m.controller: m.to_json() for m in margins}
        if args.local_designs:
            local = [envelope_margins(ac, c, emap.va, emap.altitude, emap.gamma, model=model, workers=args.workers,
                                      compute_delay=args.compute_delay, local=True) for c in ctrls]  # fmt: skip
            out["local_margins"] = {m.controller: m.to_json() for m in local}
            margins += local
    if args.plot:
        from fwctl.plotting.envelope_map import save_envelope_figures, save_margin_figure
        from fwctl.plotting.figure import use_file_backend

        use_file_backend()
        figs = save_envelope_figures(emap, args.plot) + [save_margin_figure(m, args.plot) for m in margins]
        out["figures"] = [str(p) for p in figs]
        for f in out["figures"]:
            announce("envelope", f)
    return out


def _opt(v: float | None, fmt: str, scale: float = 1.0) -> str:
    """``v * scale`` in ``fmt``; None as ``-`` in the same width."""
    if v is None:
        width = re.match(r"\d*", fmt).group()
        return format("-", f">{width}" if width else "")
    return format(v * scale, fmt)


_SHORT = {"delta_e": "elev", "delta_a": "ail", "delta_r": "rud", "delta_t": "thr", "alpha": "alpha",
          "convergence": "no-trim", "request": "request"}  # fmt: skip


def _lim(name: str | None) -> str:
    return "-" if name is None else _SHORT.get(name, name)


def _limits(p: dict[str, Any]) -> str:
    if p["feasible"]:
        return "ok"
    return ",".join(_lim(k) for k in p["limits_exceeded"])


def table_envelope(d: dict[str, Any]) -> str:
    """Readable tables of :func:`cmd_envelope`'s result: the boundaries per altitude, then one row per grid point
    (degrees and percent; levels MIL-F-8785C for the modes, MIL-STD-1797A for CAP)."""
    fq = d["flying_qualities"]
    b = d["boundaries"]
    lines = [f"{d['aircraft']}: envelope map (class {fq['class']}, category {fq['category']}; boundaries in level "
             f"flight to {d['tolerances']['va']:g} m/s)",
             f"  {'h[m]':>7s} {'stall[m/s]':>10s} {'by':>6s} {'max[m/s]':>9s} {'by':>6s} {'climb[m/s]':>10s} "
             f"{'at[m/s]':>8s} {'sink[m/s]':>9s} {'at[m/s]':>8s}"]  # fmt: skip
    for i, h in enumerate(b["altitude"]):
        lines.append(f"  {h:7.0f} {_opt(b['stall_va'][i], '10.2f')} {_lim(b['stall_limit'][i]):>6s} "
                     f"{_opt(b['max_va'][i], '9.2f')} {_lim(b['max_va_limit'][i]):>6s} "
                     f"{_opt(b['max_climb_rate'][i], '10.2f')} {_opt(b['best_climb_va'][i], '8.2f')} "
                     f"{_opt(b['min_sink_rate'][i], '9.2f')} {_opt(b['min_sink_va'][i], '8.2f')}"
                     + (f"  ({b['note'][i]})" if b["note"][i] else ""))  # fmt: skip
    lines.append(f"  {'Va':>5s} {'h[m]':>6s} {'gam':>5s} {'trim':>9s} {'alpha':>6s} {'elev':>6s} {'thr%':>6s} "
                 f"{'sp wn':>6s} {'zeta':>5s} L {'dr wn':>6s} {'zeta':>5s} L ph ro spi {'CAP':>6s} L")  # fmt: skip
    for p in d["points"]:
        m = p["modes"]

        def lvl(name: str, m: dict[str, Any] = m) -> str:
            return str(m[name]["level"]) if name in m else "-"

        def pair(name: str, m: dict[str, Any] = m) -> str:
            return f"{m[name]['wn']:6.2f} {m[name]['zeta']:5.2f}" if name in m else f"{'-':>6s} {'-':>5s}"

        lines.append(f"  {p['va']:5.1f} {p['altitude']:6.0f} {math.degrees(p['gamma']):5.1f} {_limits(p):>9s} "
                     f"{_opt(p['alpha'], '6.2f', 180 / math.pi)} {_opt(p['delta_e'], '6.2f', 180 / math.pi)} "
                     f"{_opt(p['delta_t'], '6.1f', 100.0)} {pair('short_period')} {lvl('short_period')} "
                     f"{pair('dutch_roll')} {lvl('dutch_roll')} {lvl('phugoid'):>2s} {lvl('roll'):>2s} "
                     f"{lvl('spiral'):>3s} {_opt(p['cap'], '6.3f')} {p['cap_level'] or '-'}")  # fmt: skip
    lines.append("  (trim: ok, or the limits the equilibrium exceeds; angles in deg; modes and CAP of an infeasible "
                 "trim describe the equilibrium beyond its limit)")  # fmt: skip
    for c, m in d.get("margins", {}).items():
        lines += _margin_table(c, m, d["grid"])
    for c, m in d.get("local_margins", {}).items():
        lines += _margin_table(c, m, d["grid"])
    for f in d.get("figures", []):
        lines.append(f"  figure: {f}")
    return "\n".join(lines)


def _margin_table(controller: str, m: dict[str, Any], grid: dict[str, Any]) -> list[str]:
    """One row per altitude and flight-path angle, one column per airspeed: the worst disk margin, ``!`` when a
    requirement fails, ``-`` where no trim is feasible, ``*`` at the design point."""
    dp = m["design_point"]
    where = (
        "designed at each grid point"
        if dp is None
        else f"design at cruise (Va = {dp['va']:g} m/s, h = {dp['altitude']:g} m)"
    )
    out = [f"{controller}: {where}, analysed at "
           f"{m['analysed']} trimmed points, {m['passed']} meet every requirement; smallest disk margin alpha "
           "(! misses a requirement, * design point, - no feasible trim)",
           f"  {'h[m]':>6s} {'gam':>5s} " + " ".join(f"{v:>6.1f}" for v in grid["va"])]  # fmt: skip
    pts = iter(m["points"])
    for h in grid["altitude"]:
        for g in grid["gamma"]:
            cells = []
            for _ in grid["va"]:
                p = next(pts)
                if not p["analysed"]:
                    cells.append(f"{'-':>6s}")
                    continue
                star = p["design_point"] and dp is not None  # a local design is made at every point: no star
                mark = ("*" if star else "") + ("" if p["requirements_pass"] else "!")
                a = p["min_disk_alpha"]
                cells.append(f"{(f'{a:.2f}' if a is not None else 'inf') + mark:>6s}")
            out.append(f"  {h:6.0f} {math.degrees(g):5.1f} " + " ".join(cells))
    return out


COMMANDS: dict[str, Command] = {"envelope": Command(_add, cmd_envelope, table_envelope)}
