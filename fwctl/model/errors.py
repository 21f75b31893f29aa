"""Errors raised for a malformed data file (the aircraft file here, the scenario file in :mod:`fwctl.sim`) and the
one reader of every TOML data file, :func:`read_toml`, whose every failure names the file."""

from __future__ import annotations

import tomllib
from typing import Any, Protocol

__all__ = ["DataFileError", "AircraftFileError", "MAX_DATA_FILE_BYTES", "read_toml"]

#: Largest data file read [bytes]: an aircraft, scenario, mission or requirements file is a few kB.
MAX_DATA_FILE_BYTES = 4 * 1024 * 1024


class _Readable(Protocol):
    def read_bytes(self) -> bytes: ...


class DataFileError(ValueError):
    """A data file is malformed; the message names the file and the offending field.

    Attributes
    ----------
    source : str
        The file (or ``"<dict>"``) the error was found in.
    field : str
        Dotted name of the offending field, e.g. ``"mass.m"``.
    """

    def __init__(self, source: str, field_name: str, message: str) -> None:
        self.source = source
        self.field = field_name
        super().__init__(f"{source}: [{field_name}] {message}")


class AircraftFileError(DataFileError):
    """An aircraft file is malformed: unknown or missing key, wrong type, or non-physical value."""


def read_toml(path: _Readable, source: str, error: type[DataFileError] = DataFileError) -> dict[str, Any]:
    """The parsed TOML of a data file; every failure is an ``error`` naming ``source``.

    Parameters
    ----------
    path : Path or importlib.resources Traversable
        The file (anything with ``read_bytes()``).
    source : str
        How the file is named in messages (its path, or the shipped file's name).
    error : type
        The :class:`DataFileError` subclass to raise (``AircraftFileError``, ``ScenarioFileError``, ...).

    Raises
    ------
    DataFileError
        ``[file]`` when it cannot be read, is larger than :data:`MAX_DATA_FILE_BYTES` or is not UTF-8 (with the
        line and column of the first undecodable byte); ``[toml]`` when it is not valid TOML (with TOML's line
        and column).
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(source, "file", f"cannot be read: {exc.strerror or exc}") from None
    if len(data) > MAX_DATA_FILE_BYTES:
        raise error(source, "file", f"is {len(data)} bytes; a data file is at most {MAX_DATA_FILE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise error(source, "file", f"is not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column {col} "
                    "(save it as UTF-8)") from None  # fmt: skip
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(source, "toml", f"invalid TOML: {exc}") from None
