"""Model sub-commands of ``fwctl``: ``trim``, ``linearize`` and ``modes`` at one flight condition.

They import only the model, so they start without loading the closed-loop harness.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from fwctl.cli.common import CLIError, Command, add_command, aircraft_flags, condition_flags

__all__ = ["COMMANDS", "cmd_trim", "cmd_linearize", "cmd_modes", "table_trim", "table_linearize", "table_modes"]


def _condition_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ignore-limits", action="store_true",
                   help="return the equilibrium even if it exceeds an actuator or alpha limit (reported in "
                        "limits_exceeded and on stderr)")  # fmt: skip


def check_gamma_deg(gamma_deg: float | None, command: str) -> float | None:
    """``--gamma`` [deg] in radians, or a :class:`CLIError` in degrees (the unit the user typed)."""
    if gamma_deg is None:
        return None
    if not (math.isfinite(gamma_deg) and abs(gamma_deg) < 90.0):
        shown = f"{gamma_deg:g}" if math.isfinite(gamma_deg) else "a non-finite value"
        raise CLIError(f"fwctl {command}: --gamma must be within (-90, 90) deg, got {shown}")
    return math.radians(gamma_deg)


def _load(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from fwctl.model.dynamics import Model
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    gamma = check_gamma_deg(args.gamma, args.command)
    ac = load_aircraft(args.aircraft)
    R = math.inf if args.radius is None else args.radius
    model = Model(ac)
    tp = trim(model, args.va, gamma=gamma, R=R, altitude=args.altitude, enforce_limits=not args.ignore_limits)
    exceeded = tp.limits_exceeded(ac)
    if exceeded:
        print(f"fwctl {args.command}: warning: the equilibrium exceeds {_exceeded_text(exceeded)} "
              "(--ignore-limits)", file=sys.stderr)  # fmt: skip
    return ac, model, tp


def _exceeded_text(ex: dict[str, float]) -> str:
    return ", ".join(f"{k} by {100 * v:.3g} %" if k == "delta_t" else f"{k} by {math.degrees(v):.3g} deg"
                     for k, v in ex.items())  # fmt: skip


def _condition(tp: Any) -> dict[str, Any]:
    return {"Va": tp.Va, "gamma": tp.gamma, "radius": None if math.isinf(tp.R) else tp.R, "altitude": tp.altitude}


def _trim_doc(tp: Any) -> dict[str, Any]:
    from fwctl.model.state import INPUT_NAMES, STATE_NAMES

    return {"condition": _condition(tp), "states": dict(zip(STATE_NAMES, map(float, tp.x), strict=True)),
            "inputs": dict(zip(INPUT_NAMES, map(float, tp.u), strict=True)), "alpha": tp.alpha, "beta": tp.beta,
            "residual": tp.residual}  # fmt: skip


def cmd_trim(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl trim``: the trim as the JSON contract's dict."""
    from fwctl.model.state import INPUT_NAMES, STATE_NAMES

    ac, _, tp = _load(args)
    return {
        "aircraft": ac.name,
        "condition": _condition(tp),
        "states": dict(zip(STATE_NAMES, map(float, tp.x), strict=True)),
        "inputs": dict(zip(INPUT_NAMES, map(float, tp.u), strict=True)),
        "alpha": tp.alpha,
        "beta": tp.beta,
        "residual": tp.residual,
        "iterations": tp.iterations,
        "limits_exceeded": tp.limits_exceeded(ac),
    }


def cmd_linearize(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl linearize``: full, lon and lat matrices, outputs and transfer-function coefficients."""
    from fwctl.model.linearize import LAT_INPUTS, LAT_STATES, LON_INPUTS, LON_STATES, linearize
    from fwctl.model.transfer import tf_coefficients

    ac, model, tp = _load(args)
    lin = linearize(model, tp)
    A_lon, B_lon = lin.lon_matrices
    A_lat, B_lat = lin.lat_matrices
    return {
        "aircraft": ac.name,
        "condition": _condition(tp),
        "states": list(lin.state_names),
        "inputs": list(lin.input_names),
        "A": lin.A.tolist(),
        "B": lin.B.tolist(),
        "outputs": list(lin.output_names),
        "C": lin.C.tolist(),
        "D": lin.D.tolist(),
        "lon": {"states": list(LON_STATES), "inputs": list(LON_INPUTS), "A": A_lon.tolist(), "B": B_lon.tolist()},
        "lat": {"states": list(LAT_STATES), "inputs": list(LAT_INPUTS), "A": A_lat.tolist(), "B": B_lat.tolist()},
        "transfer_functions": tf_coefficients(ac, tp).as_dict(),
        "trim": _trim_doc(tp),
        "limits_exceeded": tp.limits_exceeded(ac),
    }


def cmd_modes(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl modes``: the five classical modes with their flying-qualities levels."""
    from fwctl.model.linearize import linearize
    from fwctl.model.modes import modes

    ac, model, tp = _load(args)
    md = modes(ac, linearize(model, tp))
    return {
        "aircraft": ac.name,
        "condition": _condition(tp),
        "flying_qualities": {"class": ac.flying_qualities_class, "category": ac.flight_phase_category},
        "modes": [m.as_dict() for m in md],
        "limits_exceeded": tp.limits_exceeded(ac),
    }


# -- tables ------------------------------------------------------------------------------------------------
def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


#: How the text tables show each state and input: (unit, factor from SI / radians).
_SHOW = {**{k: ("m", 1.0) for k in ("pn", "pe", "pd")}, **{k: ("m/s", 1.0) for k in ("u", "v", "w")},
         **{k: ("deg", 180 / math.pi) for k in ("phi", "theta", "psi", "delta_e", "delta_a", "delta_r")},
         **{k: ("deg/s", 180 / math.pi) for k in ("p", "q", "r")}, "delta_t": ("%", 100.0)}  # fmt: skip


def _shown(k: str, v: float) -> str:
    unit, f = _SHOW[k]
    return f"  {k:8s} {'0' if abs(v) < 1e-12 else f'{v * f:.6g}'} {unit}"


def _g4(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def table_trim(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_trim`'s result (degrees, degrees per second and percent)."""
    c = d["condition"]
    lines = [f"{d['aircraft']}: trim at Va = {c['Va']:g} m/s, gamma = {math.degrees(c['gamma']):g} deg, "
             f"R = {c['radius'] if c['radius'] is not None else 'inf'} m, h = {c['altitude']:g} m"]  # fmt: skip
    lines += [_shown(k, v) for k, v in d["states"].items()]
    lines += [_shown(k, v) for k, v in d["inputs"].items()]
    lines += [f"  alpha    {round(math.degrees(d['alpha']), 4) + 0.0:.4f} deg",
              f"  beta     {round(math.degrees(d['beta']), 4) + 0.0:.4f} deg",
              f"  residual {d['residual']:.2e} ({d['iterations']} Newton iterations)"]  # fmt: skip
    if d.get("limits_exceeded"):
        lines.append(f"  exceeds  {_exceeded_text(d['limits_exceeded'])} (--ignore-limits)")
    return "\n".join(lines)


def _matrix(name: str, rows: list[str], cols: list[str], M: list[list[float]]) -> list[str]:
    """A matrix as text; entries below 1e-12 of its largest entry (round-off of zeros) print as 0."""
    tiny = 1e-12 * max((abs(v) for row in M for v in row), default=0.0)
    out = [f"{name}:", "         " + "".join(f"{c:>11s}" for c in cols)]
    out += [f"  {r:7s}" + "".join(f"{'0' if abs(v) <= tiny else f'{v:.4g}':>11s}" for v in row)
            for r, row in zip(rows, M, strict=True)]  # fmt: skip
    return out


def table_linearize(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_linearize`'s result."""
    c = d["condition"]
    lines = [f"{d['aircraft']}: linear models at Va = {c['Va']:g} m/s, gamma = {math.degrees(c['gamma']):g} deg, "
             f"R = {c['radius'] if c['radius'] is not None else 'inf'} m, h = {c['altitude']:g} m"]  # fmt: skip
    for key in ("lon", "lat"):
        sub = d[key]
        lines += _matrix(f"A_{key}", sub["states"], sub["states"], sub["A"])
        lines += _matrix(f"B_{key}", sub["states"], sub["inputs"], sub["B"])
    lines.append("transfer-function coefficients:")
    lines += [f"  {k:9s} {_fmt(v)}" for k, v in d["transfer_functions"].items()]
    return "\n".join(lines)


def table_modes(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_modes`'s result.

    Oscillatory modes show damping and period; real modes a time constant when stable and a time to double
    amplitude (``T2[s]``) when unstable (their damping ratio, +-1, says nothing and is not shown).
    """
    fq = d["flying_qualities"]
    c = d["condition"]
    head = (f"  {'mode':12s} {'eigenvalue':>24s} {'wn':>8s} {'zeta':>7s} {'tau[s]':>8s} {'T[s]':>7s} "
            f"{'T2[s]':>7s} level")  # fmt: skip
    lines = [f"{d['aircraft']}: modes at Va = {c['Va']:g} m/s, h = {c['altitude']:g} m (MIL-F-8785C class "
             f"{fq['class']}, category {fq['category']})", head]  # fmt: skip
    for m in d["modes"]:
        re, im = m["eigenvalue"]
        ev = f"{re:.4f}{'+' if im >= 0 else '-'}{abs(im):.4f}j"
        osc = m["period"] is not None
        zeta = f"{m['zeta']:.3f}" if osc else "-"
        tau = _g4(m["time_constant"]) if not osc and re < 0 else "-"
        lines.append(f"  {m['name']:12s} {ev:>24s} {m['wn']:8.4f} {zeta:>7s} {tau:>8s} "
                     f"{_g4(m['period']):>7s} {_g4(m['t_double']):>7s} {m['level']}")  # fmt: skip
    return "\n".join(lines)


def _adder(name: str, helptext: str) -> Any:
    def add(sub: Any) -> None:
        parents = (aircraft_flags(), condition_flags(va_required=True, gamma_default=0.0, radius=True, what="trim"))
        _condition_flags(add_command(sub, name, helptext, *parents))

    return add


COMMANDS: dict[str, Command] = {
    "trim": Command(_adder("trim", "trim the aircraft for airspeed, flight-path angle and turn radius"),
                    cmd_trim, table_trim),
    "linearize": Command(_adder("linearize", "linear models and transfer-function coefficients at a trim"),
                         cmd_linearize, table_linearize),
    "modes": Command(_adder("modes", "dynamic modes and flying-qualities levels at a trim"), cmd_modes, table_modes),
}  # fmt: skip
