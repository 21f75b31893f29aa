"""An output folder that is never half-written nor mixed: a report is written into a staging folder beside its
target and replaces the target whole at the end.

``with staged_output(target) as tmp:`` refuses a target that exists, is not empty and is not a previous fwctl
report (it holds :data:`MARKER`, or the ``report.md`` and ``results.json`` of a report written before the marker
existed); everything is written under ``tmp``; when the block ends normally the old target is removed and
``tmp`` renamed to it (a rename on the same file system), and when it raises (an error, Ctrl-C) ``tmp`` is
removed and the target is left exactly as it was. Nothing of an older report can be referenced by a new one.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

__all__ = ["MARKER", "OutputFolderError", "is_previous_report", "staged_output"]

#: The file that marks a folder as a report fwctl wrote (and may replace).
MARKER = ".fwctl-report"


class OutputFolderError(ValueError):
    """The output folder exists, is not empty and is not a previous fwctl report: it is not replaced."""


def is_previous_report(folder: Path) -> bool:
    """Whether ``folder`` is a report fwctl wrote (its marker, or a report.md beside a results.json)."""
    return (folder / MARKER).is_file() or ((folder / "report.md").is_file() and (folder / "results.json").is_file())


@contextlib.contextmanager
def staged_output(target: str | Path) -> Iterator[Path]:
    """A staging folder whose content replaces ``target`` when the block succeeds (see the module docstring).

    Raises
    ------
    OutputFolderError
        Before anything is written, if ``target`` is a file, or a non-empty folder that is not a previous report.
    """
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise OutputFolderError(f"{target} is a file, not a folder")
    if target.is_dir() and any(target.iterdir()) and not is_previous_report(target):
        raise OutputFolderError(f"{target} is not empty and holds no fwctl report: choose an empty or new folder "
                                "(a previous report there is replaced whole)")  # fmt: skip
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = target.parent / f".{target.name}.partial-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    try:
        yield staging
        (staging / MARKER).write_text("written by fwctl; the folder is replaced whole by the next report\n")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old = target.parent / f".{target.name}.old-{os.getpid()}"
    if target.exists():
        target.rename(old)
    staging.rename(target)
    shutil.rmtree(old, ignore_errors=True)
