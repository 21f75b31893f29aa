"""Model sub-commands of ``fwctl``: ``trim``, ``linearize`` and ``modes`` at one flight condition.

They import only the model, so they start without loading the closed-loop harness.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from fwctl.cli.common import Command

__all__ = ["COMMANDS", "cmd_trim", "cmd_linearize", "cmd_modes", "table_trim", "table_linearize", "table_modes"]


def _condition_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--aircraft", required=True, help="built-in name (aerosonde, cessna172) or path to a TOML file")
    p.add_argument("--va", type=float, required=True, metavar="M_PER_S", help="airspeed [m/s]")
    p.add_argument("--gamma", type=float, default=0.0, metavar="DEG", help="flight-path angle [deg] (default 0)")
    p.add_argument("--radius", type=float, default=None, metavar="M",
                   help="turn radius [m]; > 0 right-hand, < 0 left-hand; omitted: wings level")  # fmt: skip
    p.add_argument("--altitude", type=float, default=None, metavar="M",
                   help="altitude [m] (default 100 for constant-density aircraft, 1524 otherwise)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _load(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from fwctl.model.dynamics import Model
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    ac = load_aircraft(args.aircraft)
    alt = args.altitude
    if alt is None:
        alt = 100.0 if ac.atmosphere.model == "constant" else 1524.0
    R = math.inf if args.radius is None else args.radius
    model = Model(ac)
    tp = trim(model, args.va, gamma=math.radians(args.gamma), R=R, altitude=alt)
    return ac, model, tp


def _condition(tp: Any) -> dict[str, Any]:
    return {"Va": tp.Va, "gamma": tp.gamma, "radius": None if math.isinf(tp.R) else tp.R, "altitude": tp.altitude}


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
    }


# -- tables ------------------------------------------------------------------------------------------------
def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def table_trim(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_trim`'s result."""
    c = d["condition"]
    lines = [f"{d['aircraft']}: trim at Va = {c['Va']:g} m/s, gamma = {math.degrees(c['gamma']):g} deg, "
             f"R = {c['radius'] if c['radius'] is not None else 'inf'} m, h = {c['altitude']:g} m"]  # fmt: skip
    lines += [f"  {k:8s} {_fmt(v)}" for k, v in d["states"].items()]
    lines += [f"  {k:8s} {_fmt(v)}" for k, v in d["inputs"].items()]
    lines += [f"  alpha    {math.degrees(d['alpha']):.4f} deg", f"  beta     {math.degrees(d['beta']):.4f} deg",
              f"  residual {d['residual']:.2e} ({d['iterations']} Newton iterations)"]  # fmt: skip
    return "\n".join(lines)


def _matrix(name: str, rows: list[str], cols: list[str], M: list[list[float]]) -> list[str]:
    out = [f"{name}:", "         " + "".join(f"{c:>11s}" for c in cols)]
    out += [f"  {r:7s}" + "".join(f"{v:11.4g}" for v in row) for r, row in zip(rows, M, strict=True)]
    return out


def table_linearize(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_linearize`'s result."""
    lines = [f"{d['aircraft']}: linear models"]
    for key in ("lon", "lat"):
        sub = d[key]
        lines += _matrix(f"A_{key}", sub["states"], sub["states"], sub["A"])
        lines += _matrix(f"B_{key}", sub["states"], sub["inputs"], sub["B"])
    lines.append("transfer-function coefficients:")
    lines += [f"  {k:9s} {_fmt(v)}" for k, v in d["transfer_functions"].items()]
    return "\n".join(lines)


def table_modes(d: dict[str, Any]) -> str:
    """Readable table of :func:`cmd_modes`'s result."""
    fq = d["flying_qualities"]
    head = f"  {'mode':12s} {'eigenvalue':>24s} {'wn':>8s} {'zeta':>7s} {'tau[s]':>8s} {'T[s]':>7s} level"
    lines = [f"{d['aircraft']}: modes (MIL-F-8785C class {fq['class']}, category {fq['category']})", head]
    for m in d["modes"]:
        re, im = m["eigenvalue"]
        ev = f"{re:.4f}{'+' if im >= 0 else '-'}{abs(im):.4f}j"
        lines.append(f"  {m['name']:12s} {ev:>24s} {m['wn']:8.4f} {m['zeta']:7.3f} {_fmt(m['time_constant']):>8s} "
                     f"{_fmt(m['period']):>7s} {m['level']}")  # fmt: skip
    return "\n".join(lines)


def _adder(name: str, helptext: str) -> Any:
    def add(sub: Any) -> None:
        _condition_flags(sub.add_parser(name, help=helptext))

    return add


COMMANDS: dict[str, Command] = {
    "trim": Command(_adder("trim", "trim the aircraft for airspeed, flight-path angle and turn radius"),
                    cmd_trim, table_trim),
    "linearize": Command(_adder("linearize", "linear models and transfer-function coefficients at a trim"),
                         cmd_linearize, table_linearize),
    "modes": Command(_adder("modes", "dynamic modes and flying-qualities levels at a trim"), cmd_modes, table_modes),
}  # fmt: skip
