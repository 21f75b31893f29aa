"""The error raised for a malformed aircraft file (shared by every reader of an aircraft file's tables)."""

from __future__ import annotations

__all__ = ["AircraftFileError"]


class AircraftFileError(ValueError):
    """An aircraft file is malformed: unknown or missing key, wrong type, or non-physical value.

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
