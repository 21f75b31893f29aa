"""What every ``fwctl`` sub-command shares: the error type, the name checks and the command record."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CLIError",
    "Command",
    "ESTIMATORS",
    "add_command",
    "aircraft_flags",
    "announce",
    "check_name",
    "check_scheduled",
    "condition_flags",
    "design_flags",
    "apply_design",
    "json_default",
    "merged_source_names",
    "names",
    "output_flags",
    "scheduled_flag",
]

#: The aircraft files :func:`apply_design` wrote (a temporary path) and how a message names each instead: the user's
#: design file and the aircraft it was merged into (see :func:`merged_source_names`).
MERGED_SOURCES: dict[str, str] = {}

#: Estimators a closed-loop command accepts.
ESTIMATORS = ("truth", "ekf")


class CLIError(Exception):
    """An error reported as one line on stderr with exit code 2."""


@dataclass(frozen=True)
class Command:
    """One sub-command.

    Attributes
    ----------
    add : callable
        ``add(subparsers)`` adds the sub-command's parser and flags.
    run : callable
        ``run(args) -> dict``: the JSON document of the command (SI units, radians).
    table : callable
        ``table(doc) -> str``: the readable text printed without ``--json``.
    """

    add: Callable[[Any], None]
    run: Callable[[argparse.Namespace], dict[str, Any]]
    table: Callable[[dict[str, Any]], str]


def output_flags() -> argparse.ArgumentParser:
    """The parent parser of the flags every sub-command takes: ``--json`` and ``--traceback``.

    ``--traceback`` is also a flag of ``fwctl`` itself (before the sub-command); on a sub-command its default is
    suppressed so that it never overrides the global one.
    """
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians) instead of a table")
    p.add_argument("--traceback", action="store_true", default=argparse.SUPPRESS,
                   help="on an error, print its full traceback after the one-line message")  # fmt: skip
    return p


def aircraft_flags(required: bool = True, helptext: str | None = None) -> argparse.ArgumentParser:
    """The parent parser of ``--aircraft`` (a built-in name or the path of a TOML file)."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--aircraft", required=required,
                   help=helptext or "built-in name (aerosonde, cessna172, x8) or path to a TOML file")  # fmt: skip
    return p


def condition_flags(
    *, va_required: bool = False, gamma_default: float | None = None, radius: bool = False, what: str = "start",
    ranges: bool = False,
) -> argparse.ArgumentParser:
    """The parent parser of a flight condition: ``--va`` [m/s], ``--altitude`` [m], ``--gamma`` [deg] and, with
    ``radius``, ``--radius`` [m].

    Parameters
    ----------
    va_required : bool
        ``--va`` must be given (the model commands); otherwise it defaults to the scenario's, then the aircraft
        file's ``[cruise]`` airspeed.
    gamma_default : float or None
        Default flight-path angle [deg] (None: the scenario's, then 0).
    radius : bool
        Add ``--radius`` (turn radius [m]; > 0 right-hand, < 0 left-hand; omitted: wings level).
    what : str
        The condition's name in the help texts ("start", "design", "trim").
    ranges : bool
        ``--va`` and ``--altitude`` may also be ``MIN:MAX:N`` ranges (``fwctl analyze --envelope``): kept as text,
        the command parses them.
    """
    p = argparse.ArgumentParser(add_help=False)
    if ranges:
        p.add_argument("--va", default=None, metavar="M_PER_S|MIN:MAX:N",
                       help=f"{what} airspeed [m/s] (default: the aircraft file's [cruise]); with --envelope the "
                            "airspeeds MIN:MAX:N (default: the [design.schedule] grid's)")  # fmt: skip
        p.add_argument("--altitude", default=None, metavar="M|MIN:MAX:N",
                       help=f"{what} altitude [m] (default: the aircraft file's [cruise]); with --envelope the "
                            "altitudes MIN:MAX:N (default: the [design.schedule] grid's)")  # fmt: skip
    elif va_required:
        p.add_argument("--va", type=float, required=True, metavar="M_PER_S", help=f"{what} airspeed [m/s]")
    else:
        p.add_argument("--va", type=float, default=None, metavar="M_PER_S",
                       help=f"{what} airspeed [m/s] (default: the scenario file's [start], then the aircraft file's "
                            "[cruise]: aerosonde 25, cessna172 55)")  # fmt: skip
    if not ranges:
        p.add_argument("--altitude", type=float, default=None, metavar="M",
                       help=f"{what} altitude [m] (default: the aircraft file's [cruise] altitude: aerosonde 100, "
                            "cessna172 1524)")  # fmt: skip
    dflt = "the scenario's, then 0" if gamma_default is None else f"{gamma_default:g}"
    p.add_argument("--gamma", type=float, default=gamma_default, metavar="DEG",
                   help=f"{what} flight-path angle [deg], within (-90, 90) (default {dflt})")  # fmt: skip
    if radius:
        p.add_argument("--radius", type=float, default=None, metavar="M",
                       help="turn radius [m]; > 0 right-hand, < 0 left-hand; omitted: wings level")  # fmt: skip
    return p


def design_flags() -> argparse.ArgumentParser:
    """The parent parser of ``--design FILE``: a design file (``[design.pid]``, ``[design.lqr]``, ``[design.mpc]``
    tables, as ``fwctl tune --out`` writes) merged over the aircraft file's own design choices."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--design", default=None, metavar="FILE",
                   help="design file ([design.pid], [design.lqr], [design.mpc] tables, e.g. written by fwctl tune "
                        "--out) whose keys replace the aircraft file's [design.<controller>] keys")  # fmt: skip
    return p


def apply_design(args: argparse.Namespace, command: str, default_aircraft: str | None = None) -> None:
    """With ``--design FILE``: point ``args.aircraft`` at the aircraft file with the design merged in.

    The merged file is written to a temporary folder removed when the process exits, named as the aircraft
    (``<dir>/aerosonde.toml``), so that every path that loads the aircraft by name (Dask workers included) flies
    the design.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed flags (``design``, ``aircraft``).
    command : str
        The sub-command (in messages).
    default_aircraft : str, optional
        The aircraft when the command has no ``--aircraft`` (e.g. ``gym``: ``x8``).

    Raises
    ------
    CLIError
        A malformed design file, or no single aircraft to merge it into.
    """
    if not getattr(args, "design", None):
        return
    import atexit
    import shutil
    import tempfile
    from pathlib import Path

    from fwctl.design.tuning.design_file import merged_aircraft_text, read_design_file
    from fwctl.model.errors import DataFileError

    aircraft = getattr(args, "aircraft", None) or default_aircraft
    if not aircraft:
        raise CLIError(f"fwctl {command}: --design needs one --aircraft to merge the design into")
    try:
        text = merged_aircraft_text(aircraft, read_design_file(args.design), str(args.design))
    except DataFileError as exc:
        raise CLIError(f"fwctl {command}: {exc}") from None
    folder = Path(tempfile.mkdtemp(prefix="fwctl_design_"))
    atexit.register(shutil.rmtree, folder, True)
    path = folder / f"{Path(aircraft).stem}.toml"
    path.write_text(text, encoding="utf-8")
    MERGED_SOURCES[str(path)] = f"{args.design} (design file, merged over {aircraft})"
    args.aircraft = str(path)


def merged_source_names(message: str) -> str:
    """``message`` with every temporary merged aircraft file of :func:`apply_design` named as the user knows it.

    An error in a ``[design.*]`` key of a ``--design`` file is found when the merged aircraft file is loaded, so
    it names the temporary file; the user wrote the design file (``"<temporary folder>/aerosonde.toml:
    [design.pid.bogus] unknown key"`` becomes ``"mine.toml (design file, merged over aerosonde): [design.pid.bogus]
    unknown key"``).
    """
    for path, name in MERGED_SOURCES.items():
        message = message.replace(path, name)
    return message


def add_command(sub: Any, name: str, helptext: str, *parents: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add sub-command ``name`` with the shared flags (:func:`output_flags`) and any other parent parsers."""
    return sub.add_parser(name, help=helptext, parents=[output_flags(), *parents])


def announce(command: str, path: Any) -> None:
    """Name a file or folder the command wrote, on stderr (stdout stays the table or the JSON)."""
    import sys

    print(f"fwctl {command}: wrote {path}", file=sys.stderr)


def check_name(value: str | None, valid: tuple[str, ...], what: str, command: str = "simulate") -> None:
    """Raise :class:`CLIError` naming the valid choices when ``value`` is not one of them (None passes)."""
    if value is not None and value not in valid:
        raise CLIError(f"fwctl {command}: unknown {what} {value!r}; valid: {', '.join(valid)}")


def names(csv: str, valid: tuple[str, ...], what: str, command: str) -> tuple[str, ...]:
    """A comma-separated list of names, each checked by :func:`check_name`."""
    out = tuple(x.strip() for x in csv.split(",") if x.strip())
    for x in out:
        check_name(x, valid, what, command)
    return out


def json_default(o: Any) -> Any:
    """``json.dump`` hook: numpy arrays and scalars as plain lists and numbers."""
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.floating | np.integer):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def scheduled_flag(p: argparse.ArgumentParser) -> None:
    """Add ``--scheduled``: the scheduled designs (:data:`fwctl.design.registry.SCHEDULED`)."""
    p.add_argument("--scheduled", action="store_true",
                   help="fly the scheduled designs: the PID's inner loops scaled by the airspeed ((V*/V)^2, PX4 "
                        "style), the LQR designed on the aircraft file's [design.schedule] grid of airspeed x "
                        "altitude and interpolated (pid, lqr)")  # fmt: skip


def check_scheduled(args: argparse.Namespace, controllers: Any) -> bool:
    """Whether ``--scheduled`` is set; a :class:`CLIError` when one of ``controllers`` has no scheduled design."""
    from fwctl.design.registry import SCHEDULED

    if not getattr(args, "scheduled", False):
        return False
    bad = [c for c in controllers if c not in SCHEDULED]
    if bad:
        raise CLIError(f"fwctl {args.command}: --scheduled: no scheduled design of {', '.join(map(repr, bad))} "
                       f"(scheduled: {', '.join(SCHEDULED)})")  # fmt: skip
    return True
