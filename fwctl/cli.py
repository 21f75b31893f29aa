"""The ``fwctl`` command line.

Every command prints JSON on stdout with ``--json`` (SI units, radians) and a readable table otherwise.
Any error exits with code 2 and one line on stderr that names the problem; no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["main"]


class CLIError(Exception):
    """An error reported as one line on stderr with exit code 2."""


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


COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], dict[str, Any]], Callable[[dict[str, Any]], str]]] = {
    "trim": (cmd_trim, table_trim),
    "linearize": (cmd_linearize, table_linearize),
    "modes": (cmd_modes, table_modes),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        raise CLIError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command (errors raise :class:`CLIError`)."""
    p = _Parser(prog="fwctl", description="Design and compare fixed-wing flight controllers.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, helptext in (("trim", "trim the aircraft for airspeed, flight-path angle and turn radius"),
                           ("linearize", "linear models and transfer-function coefficients at a trim"),
                           ("modes", "dynamic modes and flying-qualities levels at a trim")):  # fmt: skip
        _condition_flags(sub.add_parser(name, help=helptext))
    for extra in _EXTENSIONS:
        extra(sub)
    return p


#: Hooks that add sub-commands (simulate, bench, compare, montecarlo) registered by their modules.
_EXTENSIONS: list[Callable[[Any], None]] = []


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fwctl`` console script; returns the exit code."""
    from fwctl import cli_extra  # noqa: F401  (registers the closed-loop commands)

    try:
        args = build_parser().parse_args(argv)
        fn, table = COMMANDS[args.command]
        out = fn(args)
        if getattr(args, "json", False):
            json.dump(out, sys.stdout, indent=2, default=_json_default)
            sys.stdout.write("\n")
        else:
            print(table(out))
        return 0
    except CLIError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the contract: one line on stderr, exit 2
        name = type(exc).__name__
        print(f"fwctl: {name}: {exc}".splitlines()[0], file=sys.stderr)
        return 2


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.floating | np.integer):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


if __name__ == "__main__":
    sys.exit(main())
