"""What every ``fwctl`` sub-command shares: the error type, the name checks and the command record."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["CLIError", "Command", "ESTIMATORS", "check_name", "names", "json_default"]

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
