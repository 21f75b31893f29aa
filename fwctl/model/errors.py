"""Errors raised for a malformed data file: the aircraft file here, the scenario file in :mod:`fwctl.sim`."""

from __future__ import annotations

__all__ = ["DataFileError", "AircraftFileError"]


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
