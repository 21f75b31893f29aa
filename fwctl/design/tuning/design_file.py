"""Design files: the ``[design.<controller>]`` tables ``fwctl tune --out`` writes and ``--design FILE`` reads, and
the aircraft file with them merged in.

A design file holds one ``[design]`` table with the sub-tables the aircraft files use (``[design.pid]``:
:class:`~fwctl.design.pid_design.PIDDesign` fields; ``[design.lqr]``, ``[design.mpc]``:
:class:`~fwctl.design.linear_settings.BrysonWeights` fields; ``[design.tecs]``), scalar values, SI units and
radians, and optionally a ``[tune]`` table of what produced it (ignored when read). Merged over an aircraft file,
its keys replace the aircraft's key by key (:func:`merged_aircraft_text`); the aircraft loader then checks them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from fwctl.model.errors import DataFileError, read_toml
from fwctl.model.params import BUILTIN, DESIGN_SECTIONS

__all__ = ["DesignFileError", "read_design_file", "toml_text", "design_file_text", "merged_aircraft_text",
           "aircraft_document"]  # fmt: skip


class DesignFileError(DataFileError):
    """A design file is malformed."""


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write a {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() and k.isascii() else json.dumps(k)


def toml_text(doc: dict[str, Any], prefix: str = "") -> str:
    """A TOML document of nested tables with scalar, list and inline values (the aircraft files' subset)."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            name = f"{prefix}.{_key(k)}" if prefix else _key(k)
            inner = toml_text(v, name)
            if any(not isinstance(x, dict) for x in v.values()) or not v:
                lines += ["", f"[{name}]"]
            lines.append(inner)
    return "\n".join(x for x in lines if x is not None).strip("\n") + "\n"


def read_design_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """The ``[design.<controller>]`` tables of a design file.

    Raises
    ------
    DesignFileError
        A missing or unreadable file, no ``[design]`` table, an unknown table or controller, a non-scalar value.
    """
    src = str(path)
    p = Path(path)
    if not p.is_file():
        raise DesignFileError(src, "file", "no such design file")
    raw = read_toml(p, src, DesignFileError)
    if extra := sorted(set(raw) - {"design", "tune"}):
        raise DesignFileError(src, extra[0], "unknown table (a design file holds [design.<controller>] and [tune])")
    design = raw.get("design")
    if not isinstance(design, dict) or not design:
        raise DesignFileError(src, "design", "missing: a design file holds [design.<controller>] tables")
    out: dict[str, dict[str, Any]] = {}
    for ctrl, table in design.items():
        if ctrl not in DESIGN_SECTIONS:
            raise DesignFileError(src, f"design.{ctrl}", f"unknown controller (valid: {', '.join(DESIGN_SECTIONS)})")
        if not isinstance(table, dict):
            raise DesignFileError(src, f"design.{ctrl}", "must be a table")
        for k, v in table.items():
            grid = ctrl == "schedule" and isinstance(v, list)  # [design.schedule]'s grids: lists of numbers
            if grid and not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v):
                raise DesignFileError(src, f"design.{ctrl}.{k}", "must be a list of numbers")
            if isinstance(v, dict) or (isinstance(v, list) and not grid):
                raise DesignFileError(src, f"design.{ctrl}.{k}", "must be a number, a string or true/false")
        out[ctrl] = dict(table)
    return out


def design_file_text(sections: dict[str, dict[str, Any]], tune: dict[str, Any] | None = None,
                     comments: tuple[str, ...] = ()) -> str:  # fmt: skip
    """The text of a design file: comment lines, the ``[tune]`` table, then ``[design.<controller>]`` tables."""
    head = "".join(f"# {c}\n" for c in comments)
    doc: dict[str, Any] = {}
    if tune:
        doc["tune"] = tune
    doc["design"] = sections
    return head + toml_text(doc)


def aircraft_document(aircraft: str) -> tuple[dict[str, Any], str]:
    """The parsed TOML of an aircraft (a shipped name or a path, as :func:`fwctl.model.params.load_aircraft` takes)
    and its name in messages."""
    from importlib import resources

    from fwctl.model.errors import AircraftFileError

    if aircraft in BUILTIN:
        return read_toml(resources.files("fwctl") / "data" / f"{aircraft}.toml", f"{aircraft}.toml",
                         AircraftFileError), f"{aircraft}.toml"  # fmt: skip
    p = Path(aircraft)
    if not p.is_file():
        raise AircraftFileError(aircraft, "file", f"no such aircraft file (built-in names: {', '.join(BUILTIN)})")
    return read_toml(p, aircraft, AircraftFileError), aircraft


def merged_aircraft_text(aircraft: str, sections: dict[str, dict[str, Any]], design_source: str = "") -> str:
    """The aircraft file's TOML with a design file's ``[design.<controller>]`` keys merged over its own.

    Parameters
    ----------
    aircraft : str
        Shipped name or path.
    sections : dict
        :func:`read_design_file`'s tables.
    design_source : str
        The design file (named in a comment).
    """
    raw, src = aircraft_document(aircraft)
    design = {k: dict(v) for k, v in raw.get("design", {}).items()} if isinstance(raw.get("design"), dict) else {}
    for ctrl, table in sections.items():
        design.setdefault(ctrl, {}).update(table)
    raw = dict(raw)
    raw["design"] = design
    return f"# {src} with the design of {design_source or 'a design file'} merged in (fwctl --design)\n" + toml_text(
        raw
    )
